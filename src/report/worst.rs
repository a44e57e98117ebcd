//! The report section on each spec's worst plant and the diverged plants, as a
//! list of [`Piece`]s the study report renders (like the Sobol and subset sections).
//!
//! Every number comes from the summary (`summary.controllers[].spec_worst`, `diverged_ids`)
//! or from the f64 replay (`worst_replay[].worst[]`: its `labels` and `divergence`), and
//! the median plant's parameters from the study's distributions.

use super::format::{mval_u, num, pass_when, run_id, threshold};
pub use crate::render::doc::Piece;
use crate::results::replay::{CaseReplay, ControllerReplay};
use crate::results::summary::{ControllerSummary, ReplayPick, DIVERGED_LABEL};
use crate::results::units::param_unit;
use crate::sim::diverge::{Divergence, ERROR, RATE};
use crate::study::{Study, PARAMS};

/// What failed at a divergence, in the report's units: "joint 2 error |e₂| = 2.003 mrad
/// above its bound 2 mrad".
pub fn divergence_text(d: &Divergence) -> String {
    let sub = |j: usize| if j == 1 { "₁" } else { "₂" };
    match (d.joint, d.check, d.value, d.bound) {
        (Some(j), ERROR, Some(v), Some(b)) => {
            let m = format!("joint{j}.pos.max");
            format!(
                "joint {j} error |e{}| = {} above its bound {}",
                sub(j),
                mval_u(&m, v.abs()),
                threshold(&m, b)
            )
        }
        (Some(j), RATE, Some(v), Some(b)) => {
            let m = format!("joint{j}.vel.max");
            format!(
                "joint {j} error rate |ė{}| = {} above its bound {}",
                sub(j),
                mval_u(&m, v.abs()),
                threshold(&m, b)
            )
        }
        _ => "the state or the torque became non-finite (the step does not say which component)"
            .into(),
    }
}

fn param_head(p: &str) -> String {
    match param_unit(p) {
        "" => format!("`{p}`"),
        u => format!("`{p}` ({u})"),
    }
}

/// The varying parameters of the picked plants `shown` (sample, column head) against the
/// median plant's (every distribution at its median).
fn parameters(study: &Study, cs: &ControllerSummary, shown: &[(usize, String)]) -> Vec<Piece> {
    let mut out = Vec::new();
    if !shown.is_empty() {
        let median: Vec<f64> = study.dists.iter().map(|d| d.inverse_cdf(0.5)).collect();
        let mut head = vec!["parameter".to_string(), "median plant".into()];
        head.extend(shown.iter().map(|(_, h)| h.clone()));
        let rows: Vec<Vec<String>> = study
            .varying()
            .iter()
            .map(|&j| {
                let name = PARAMS[j].0;
                let mut row = vec![param_head(name), num(median[j])];
                row.extend(shown.iter().map(|&(i, _)| {
                    cs.replay
                        .iter()
                        .find(|p| p.sample == i)
                        .and_then(|p| p.parameters.iter().find(|(q, _)| q == name))
                        .map_or("n/a".into(), |(_, v)| num(*v))
                }));
                row
            })
            .collect();
        if !rows.is_empty() {
            out.push(Piece::Para(
                "Their parameters against the median plant's (every distribution at its median):"
                    .into(),
            ));
            out.push(Piece::Table { head, rows });
        }
    }
    out
}

/// The section: each spec's worst plant (value against the bound, parameters against the
/// median plant's) and the first diverged plants (when, and which joint left which bound).
pub fn section(
    study: &Study,
    cs: &ControllerSummary,
    replay: Option<&ControllerReplay>,
    sl: &str,
) -> Vec<Piece> {
    let mut out = Vec::new();
    let find = |i: usize, r: usize| -> Option<&CaseReplay> {
        replay.and_then(|rp| {
            rp.worst
                .iter()
                .find(|w| w.sample == Some(i) && w.replicate == r)
        })
    };
    let id = |i: usize, r: usize| run_id(i, r, cs.replicates);
    // The plants whose parameters are shown: each spec's worst, then the diverged ones.
    let mut shown: Vec<(usize, String)> = Vec::new();

    if !study.specs.is_empty() {
        out.push(Piece::Heading(
            4,
            "Worst plant of each spec".into(),
            format!("{sl}-spec-worst"),
        ));
        if cs.spec_worst.is_empty() {
            out.push(Piece::Para(
                "No spec has a worst plant to show: no non-diverged plant has a finite value of its metric."
                    .into(),
            ));
        } else {
            let rows = cs
                .spec_worst
                .iter()
                .map(|w| {
                    let spec = study.specs.iter().find(|s| s.label == w.label);
                    let bound = spec.map_or("n/a".into(), |s| pass_when(&s.metric, s.min, s.max));
                    let replayed = match find(w.sample, w.replicate) {
                        Some(r) if r.diverged => "diverged in the replay".into(),
                        Some(_) => "yes".into(),
                        None => "no".into(),
                    };
                    if !shown.iter().any(|(i, _)| *i == w.sample) {
                        shown.push((w.sample, format!("sample {}", w.sample)));
                    }
                    vec![
                        w.label.clone(),
                        bound,
                        id(w.sample, w.replicate),
                        mval_u(&w.metric, w.value),
                        format!("{:+.3}", w.excess),
                        if w.fails { "fails" } else { "passes" }.into(),
                        replayed,
                    ]
                })
                .collect();
            out.push(Piece::Para(
                "Over the non-diverged plants, the plant that comes closest to failing each spec, or fails it by the most: the largest value for an upper bound, the smallest for a lower bound, the larger violation relative to its bound for both. *Excess* is how far past the nearer bound the value lies, relative to that bound (negative: the margin left). Diverged plants fail every spec and are listed below.".into(),
            ));
            out.push(Piece::Table {
                head: vec![
                    "spec".into(),
                    "passes when".into(),
                    "sample".into(),
                    "value (batch)".into(),
                    "excess".into(),
                    "verdict".into(),
                    "replayed".into(),
                ],
                rows,
            });
            out.extend(parameters(study, cs, &std::mem::take(&mut shown)));
        }
    }

    out.push(Piece::Heading(
        4,
        "Diverged plants".into(),
        format!("{sl}-diverged"),
    ));
    let div: Vec<(&ReplayPick, Option<&CaseReplay>)> = cs
        .replay
        .iter()
        .filter(|p| p.labels.iter().any(|l| l == DIVERGED_LABEL))
        .map(|p| (p, find(p.sample, p.replicate)))
        .collect();
    if cs.diverged == 0 {
        out.push(Piece::Para(format!(
            "No plant diverged under {} (bounds: |e| ≤ {}, |ė| ≤ {}).",
            cs.name,
            threshold("joint1.pos.max", study.sim.bounds.e_max),
            threshold("joint1.vel.max", study.sim.bounds.ed_max)
        )));
    } else {
        out.push(Piece::Para(format!(
            "{} of {} {} diverged under {} (all their sample ids: `diverged_ids` in summary.json). {}",
            cs.diverged,
            cs.samples * cs.replicates,
            if cs.replicates > 1 { "runs" } else { "plants" },
            cs.name,
            if div.is_empty() {
                "None is replayed (the study's `report.worst` is 0).".to_string()
            } else {
                format!(
                    "The first {} by sample id, replayed up to their divergence (the traces end at the last finite sample before it):",
                    div.len()
                )
            }
        )));
        if !div.is_empty() {
            let rows = div
                .iter()
                .map(|&(p, r)| {
                    shown.push((p.sample, format!("sample {}", p.sample)));
                    let batch_t = p
                        .diverged_at
                        .map_or("n/a".into(), |t| format!("{} s", num(t)));
                    let (step, t, what) = match r.and_then(|r| r.divergence.as_ref()) {
                        Some(d) => (
                            d.step.to_string(),
                            format!("{} s", num(d.t)),
                            divergence_text(d),
                        ),
                        None => (
                            "n/a".into(),
                            "n/a".into(),
                            match r {
                                Some(_) => "the replay did not diverge (the batch run did)".into(),
                                None => "not replayed".into(),
                            },
                        ),
                    };
                    vec![id(p.sample, p.replicate), batch_t, step, t, what]
                })
                .collect();
            out.push(Piece::Table {
                head: vec![
                    "sample".into(),
                    "diverged at (batch)".into(),
                    "step (replay)".into(),
                    "t (replay)".into(),
                    "what left its bound (replay)".into(),
                ],
                rows,
            });
            out.extend(parameters(study, cs, &shown));
            out.push(Piece::Figure(format!("{sl}-diverged")));
        }
    }

    out
}
