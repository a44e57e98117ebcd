//! The chattering of the five controllers: the total variation of the applied torque, the
//! verdict on the paper's claim, what the step boundaries see, and the control rate a
//! digital controller needs.

use super::{diverged_note, h2, num, ratio, sig, table};
use crate::control::ControllerKind;
use crate::mc::reproduce::{Run, RunMode, PAPER_K};
use crate::render::doc::Block;
use crate::sim::Metrics;
use crate::study::Study;

/// The chattering verdict, per mode, computed from the total variations.
pub struct Verdict {
    pub text: String,
    pub holds: bool,
}

/// The chattering verdict of the runs in `mode`: chattering grows with K, and the adaptive
/// law's torque varies less than every fixed-gain one.
pub fn chattering_verdict(runs: &[Run], mode: RunMode) -> Verdict {
    let get = |n: &str| {
        runs.iter()
            .find(|r| r.mode == mode && r.ctrl.name == n)
            .map(|r| &r.metrics)
    };
    let fixed: Vec<&Metrics> = PAPER_K
        .iter()
        .filter_map(|k| get(&format!("smc-fixed K={k}")))
        .collect();
    let (Some(af), Some(fz)) = (get("afsmc"), get("smc-fuzzy")) else {
        return Verdict {
            text: "not evaluated (runs missing)".into(),
            holds: false,
        };
    };
    if fixed.len() != PAPER_K.len() {
        return Verdict {
            text: "not evaluated (runs missing)".into(),
            holds: false,
        };
    }
    let any_div = af.diverged || fz.diverged || fixed.iter().any(|m| m.diverged);
    let mut parts = Vec::new();
    let mut grows_all = true;
    let mut smooth_all = true;
    for i in 0..2 {
        let tv: Vec<f64> = fixed.iter().map(|m| m.joint[i].tv).collect();
        let grows = tv.windows(2).all(|w| w[1] > w[0]);
        grows_all &= grows;
        let min_fixed = tv.iter().copied().fold(f64::INFINITY, f64::min);
        let a = af.joint[i].tv;
        let smooth = a < min_fixed;
        smooth_all &= smooth;
        let kstr: Vec<String> = PAPER_K
            .iter()
            .zip(&tv)
            .map(|(k, v)| format!("K = {k}: {}", sig(*v, 3)))
            .collect();
        parts.push(format!(
            "joint {}: smc-fixed TV {} N·m/s, which {}; afsmc {} N·m/s, {} the smallest fixed-K \
             value (K = 2 has {}× afsmc's, K = 100 {}×); smc-fuzzy {} N·m/s",
            i + 1,
            kstr.join(", "),
            if grows {
                "grows with K"
            } else {
                "does not grow monotonically with K"
            },
            sig(a, 3),
            if smooth { "below" } else { "not below" },
            sig(ratio(tv[0], a), 3),
            sig(ratio(tv[2], a), 3),
            sig(fz.joint[i].tv, 3),
        ));
    }
    let holds = grows_all && smooth_all && !any_div;
    let head = if any_div {
        "**Not decidable in full: at least one run diverged** (its TV covers only the time before divergence)."
            .to_string()
    } else if holds {
        "**The paper's claim holds here**: chattering grows with K on both joints, and the \
         adaptive law's torque varies less than every fixed-gain one."
            .to_string()
    } else if grows_all {
        "**The claim holds only in part**: chattering grows with K, but the adaptive law's torque \
         does not vary less than every fixed-gain one."
            .to_string()
    } else if smooth_all {
        "**The claim holds only in part**: the adaptive law's torque varies less than every \
         fixed-gain one, but chattering does not grow monotonically with K."
            .to_string()
    } else {
        "**The claim does not hold here**: chattering does not grow monotonically with K and \
         the adaptive law's torque is not the smoothest."
            .to_string()
    };
    Verdict {
        text: format!("{head} In numbers — {}.", parts.join("; ")),
        holds,
    }
}

/// The section "Chattering".
pub(super) fn chattering_section(
    d: &mut Vec<Block>,
    study: &Study,
    rate: f64,
    cont: &[&Run],
    samp: &[&Run],
    verdicts: &[(RunMode, Verdict)],
) {
    h2(
        d,
        "Chattering: total variation of the applied torque",
        "chattering",
    );
    d.push(Block::P(format!(
        "TV = Σ_k |τ(k) − τ(k−1)| / T, in N·m/s, of the torque actually applied: the RK4-weighted \
         torque of each step in continuous mode (the boundary value alone would hide sign \
         alternations inside the RK4 stages), the held torque of the digital controller in \
         sampled mode ({} Hz). A smooth torque that only follows the reference has a TV of the \
         order of its mean |dτ/dt|; chattering adds to it.",
        sig(rate, 4)
    )));
    let rows = cont
        .iter()
        .map(|r| {
            let sm = samp.iter().find(|x| x.ctrl.name == r.ctrl.name);
            let (a, b, note) = match sm {
                Some(x) => (
                    sig(x.metrics.joint[0].tv, 3),
                    sig(x.metrics.joint[1].tv, 3),
                    diverged_note(&x.metrics),
                ),
                None => ("–".into(), "–".into(), "–".into()),
            };
            vec![
                r.ctrl.name.clone(),
                sig(r.metrics.joint[0].tv, 3),
                sig(r.metrics.joint[1].tv, 3),
                a,
                b,
                if note == "no" {
                    "bounded".to_string()
                } else {
                    note
                },
            ]
        })
        .collect();
    let (tv1, tv2) = (
        format!("TV τ₁ sampled {} Hz", sig(rate, 4)),
        format!("TV τ₂ sampled {} Hz", sig(rate, 4)),
    );
    d.push(table(
        &[
            "controller",
            "TV τ₁ continuous",
            "TV τ₂ continuous",
            &tv1,
            &tv2,
            "sampled run",
        ],
        rows,
    ));
    d.push(Block::P(
        "The paper's claim (Figs. 5–8): with a fixed gain the input chatters, more so the larger \
         K; the fuzzy adaptive gain keeps it smooth."
            .into(),
    ));
    d.push(Block::List(
        verdicts
            .iter()
            .map(|(mode, v)| {
                let label = match mode {
                    RunMode::Continuous => "Continuous mode".to_string(),
                    RunMode::Sampled => format!("Sampled mode at {} Hz", sig(rate, 4)),
                };
                format!("{label}: {}", v.text)
            })
            .collect(),
    ));
    boundary_table(d, study, cont);
    control_rate_note(d, study, rate, cont);
}

/// What the step boundaries see in continuous mode: the sign of s and the switching term
/// there, and the fixed-gain runs whose chattering hides inside the RK4 stages.
fn boundary_table(d: &mut Vec<Block>, study: &Study, cont: &[&Run]) {
    // What the step boundaries see: the sign of s and the switching term there.
    d.push(Block::P(format!(
        "What the step boundaries see in continuous mode (from the trace, one sample per {} steps): \
         the share of samples in which s_i has its majority sign, and the mean switching term k_i \
         at the boundary, against the mean of |τ_i| actually applied.",
        study.trace_every
    )));
    let mut hidden = Vec::new();
    let mut rows = Vec::new();
    for r in cont {
        let n = r.trace.len().max(1) as f64;
        let share = |i: usize| {
            let pos = r.trace.iter().filter(|p| p.s[i] > 0.0).count() as f64 / n;
            pos.max(1.0 - pos)
        };
        let kbar = |i: usize| r.trace.iter().map(|p| p.k[i]).sum::<f64>() / n;
        rows.push(vec![
            r.ctrl.name.clone(),
            sig(share(0), 3),
            sig(share(1), 3),
            sig(kbar(0), 3),
            sig(kbar(1), 3),
            sig(r.metrics.joint[0].tau.mean, 3),
            sig(r.metrics.joint[1].tau.mean, 3),
        ]);
        if r.ctrl.kind == ControllerKind::SmcFixed {
            for i in 0..2 {
                if share(i) > 0.9 && kbar(i).abs() > 0.9 * r.ctrl.gains.k[i] {
                    hidden.push(format!(
                        "{} joint {} (s_{} has one sign in {} % of the boundary samples, mean k = {} N·m)",
                        r.ctrl.name,
                        i + 1,
                        i + 1,
                        sig(share(i) * 100.0, 3),
                        sig(kbar(i), 3)
                    ));
                }
            }
        }
    }
    d.push(table(
        &[
            "controller",
            "majority-sign share s₁",
            "majority-sign share s₂",
            "mean boundary k₁ [N·m]",
            "mean boundary k₂ [N·m]",
            "mean |τ₁| applied [N·m]",
            "mean |τ₂| applied [N·m]",
        ],
        rows,
    ));
    d.push(Block::P(if hidden.is_empty() {
        "No fixed-gain run keeps one sign of s at the step boundaries: the continuous-mode TV \
         is not masked by sign alternation inside the RK4 stages."
            .into()
    } else {
        format!(
            "**Chattering hidden inside the RK4 stages**: {}. There the switching term at the \
             step boundaries is ≈ ±K throughout, yet the torque RK4 applies stays near the smooth \
             torque: sgn(s) alternates between the stages of each step (a stage-level limit \
             cycle), and the weighted average cancels most of −K·sgn(s). The \
             continuous-mode TV of these runs therefore understates their chattering, and their \
             tracking is that of a controller without the switching term; the sampled mode \
             (torque held over a control period) is the honest measure.",
            hidden.join("; ")
        )
    }));
}

/// The control rate a digital controller of these five needs (T_c·λ_fast ≤ 2).
fn control_rate_note(d: &mut Vec<Block>, study: &Study, rate: f64, cont: &[&Run]) {
    let worst = cont
        .iter()
        .map(|r| crate::sim::stability::fast_mode(r.ctrl.kind, &r.ctrl.gains, &study.model).rate)
        .fold(0.0f64, f64::max);
    d.push(Block::P(format!(
        "A digital controller needs T_c·λ_fast ≤ 2 to be stable: with the largest λ_fast of these \
         five controllers ({} 1/s, nominal model) that is a control rate of at least {} Hz; this \
         report's sampled runs use {} Hz (T_c·λ_fast = {}).",
        sig(worst, 3),
        sig(worst / 2.0, 3),
        num(rate),
        sig(worst / rate, 3)
    )));
}
