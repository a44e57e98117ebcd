//! The section "As built" of the reproduction: afsmc and smc-fixed K = 15 as digital
//! controllers, ideal and with `studies/digital.toml`'s actuators and sensors (the runs are
//! [`crate::mc::reproduce::digital_runs`]): its figure, table, verdict, `summary.json` entry
//! and console lines.

use super::figures::{col, times};
use super::{diverged_note, h2, num, ratio, sig, step_check_note, table};
use crate::mc::reproduce::{
    digital_controllers, sampled_study, DigitalRun, DigitalRuns, DIGITAL_CONTROLLERS, DIGITAL_RATES,
};
use crate::render::doc::Block;
use crate::render::plot::{Figure, Panel, Series, Style};
use crate::sim::TracePoint;
use crate::study::{NamedController, Study};
use serde_json::{json, Map, Value};
use std::fmt::Write as _;

/// The figure of the "As built" section (applied torque at the first of [`DIGITAL_RATES`]).
pub const DIGITAL_FIGURE_STEM: &str = "fig_digital_torque";

/// What the "As built" section adds to the report: its blocks, its `summary.json` entry,
/// its console lines, and its figure ([`DIGITAL_FIGURE_STEM`]; none when no run was traced).
pub struct DigitalSection {
    pub blocks: Vec<Block>,
    pub json: Value,
    pub console: String,
    pub figure: Option<Figure>,
}

/// The run of `name` at `rate`, ideal or as built.
fn find<'a>(runs: &'a [DigitalRun], rate: f64, built: bool, name: &str) -> Option<&'a DigitalRun> {
    runs.iter()
        .find(|r| r.rate == rate && r.built == built && r.ctrl.name == name)
}

/// How a run senses its state.
fn sensing(built: bool) -> &'static str {
    if built {
        "as built"
    } else {
        "ideal"
    }
}

/// The section "As built" of the runs `dr` of the controllers `ctrls` on `study`.
pub fn digital_section(
    study: &Study,
    ctrls: &[NamedController],
    dr: &DigitalRuns,
) -> DigitalSection {
    let setting = &dr.setting;
    let runs = &dr.runs;
    let skipped: Vec<String> = dr
        .skipped
        .iter()
        .map(|(rate, e)| format!("{} Hz not run: {e}", num(*rate)))
        .collect();
    let figure = digital_figure(study, runs);

    // The table and the verdict.
    let mut md: Vec<Block> = Vec::new();
    h2(
        &mut md,
        "As built: a digital controller on real sensors",
        "as-built",
    );
    md.push(Block::P(format!(
        "The paper's afsmc and smc-fixed K = 15 on the nominal plant as a digital controller, \
         ideal (exact state, unlimited actuator) and **as built** with the actuators and sensors \
         of `studies/digital.toml`: {}. The noise is keyed by this study's seed (sample 0). \
         Every control update is traced; metrics are computed at every plant step.",
        setting.digital_summary()
    )));
    if !skipped.is_empty() {
        md.push(Block::List(skipped.clone()));
    }
    md.push(digital_table(runs));
    let mut holds_json = Map::new();
    md.push(Block::P(digital_verdict(runs, &mut holds_json)));
    if let Some(b) = slow_rate_note(study, ctrls, runs, &mut holds_json) {
        md.push(b);
    }
    md.push(Block::Fig(DIGITAL_FIGURE_STEM.into()));

    let json = json!({
        "setting": setting.digital_summary(),
        "rates_hz": DIGITAL_RATES,
        "skipped": skipped,
        "runs": runs.iter().map(|r| {
            let mut m = Map::new();
            for (name, v) in r.metrics.all() {
                m.insert(name.to_string(), json!(v));
            }
            json!({
                "controller": r.ctrl.name,
                "rate_hz": r.rate,
                "sensing": sensing(r.built),
                "metrics": Value::Object(m),
                "diverged": r.metrics.diverged,
                "diverged_at": r.metrics.diverged_at,
            })
        }).collect::<Vec<_>>(),
        "chattering_claim_holds": Value::Object(holds_json),
        "figure": DIGITAL_FIGURE_STEM,
    });
    DigitalSection {
        blocks: md,
        json,
        console: digital_console(runs),
        figure,
    }
}

/// The figure: applied (held) torque at the first rate, one panel per joint and sensing,
/// over the first second at most (10⁴ points a second per series already make a band).
fn digital_figure(study: &Study, runs: &[DigitalRun]) -> Option<Figure> {
    let rate = DIGITAL_RATES[0];
    let shown = study.sim.horizon.min(1.0);
    let window = |tr: &[TracePoint]| -> usize { tr.partition_point(|p| p.t <= shown + 1e-12) };
    let mut panels = Vec::new();
    for i in 0..2 {
        for built in [false, true] {
            let mut p = Panel::new(
                format!(
                    "τ{} of link {}, {} Hz, {}",
                    i + 1,
                    i + 1,
                    num(rate),
                    sensing(built)
                ),
                "time t [s]",
                format!("τ{} [N·m]", i + 1),
            );
            // smc-fixed first, so that afsmc's narrower band is drawn on top of it.
            for name in DIGITAL_CONTROLLERS.iter().rev() {
                if let Some(r) = find(runs, rate, built, name) {
                    let note = if r.metrics.diverged {
                        format!(", {}", diverged_note(&r.metrics))
                    } else {
                        String::new()
                    };
                    // Points, as in Figs. 5–8: a line through thousands of reversals spikes.
                    let tr = &r.trace[..window(&r.trace)];
                    p.series.push(Series::new(
                        format!("{name}{note}"),
                        times(tr),
                        col(tr, |x| x.tau[i]),
                        Style::Points,
                    ));
                }
            }
            panels.push(p);
        }
    }
    if !panels.iter().any(|p| !p.series.is_empty()) {
        return None;
    }
    let mut fig = Figure::new(
        format!(
            "Applied torque at {} Hz, ideal sampled vs as built (every control update, first {} s)",
            num(rate),
            sig(shown, 3)
        ),
        panels,
        2,
    );
    fig.width = 1600;
    fig.height = 110 + 340 * 2;
    Some(fig)
}

/// The table of the runs: peak task error, RMS torque, TV and time at the torque limit.
fn digital_table(runs: &[DigitalRun]) -> Block {
    let mut rows = Vec::new();
    for r in runs {
        let m = &r.metrics;
        let g = |n: &str| m.get(n).unwrap_or(f64::NAN);
        // A diverged run's metrics cover only the time before divergence: not shown.
        let cells = if m.diverged {
            ["—".to_string(), "—".into(), "—".into(), "—".into()]
        } else {
            [
                sig(g("task.pos.max") * 1e3, 3),
                sig(g("tau.rms"), 3),
                sig(g("tv"), 3),
                format!("{} %", sig(g("sat") * 100.0, 3)),
            ]
        };
        let [c0, c1, c2, c3] = cells;
        rows.push(vec![
            format!("{} Hz", num(r.rate)),
            r.ctrl.name.clone(),
            sensing(r.built).into(),
            c0,
            c1,
            c2,
            c3,
            diverged_note(m),
        ]);
    }
    table(
        &[
            "rate",
            "controller",
            "sensing",
            "peak task error [mm]",
            "RMS torque [N·m]",
            "TV τ1 + τ2 [N·m/s]",
            "time at the torque limit",
            "diverged",
        ],
        rows,
    )
}

/// The verdict on the paper's chattering claim at the first rate, ideal and as built; records
/// it in `holds_json`.
fn digital_verdict(runs: &[DigitalRun], holds_json: &mut Map<String, Value>) -> String {
    let claim = |rate: f64, built: bool| -> Option<(f64, f64)> {
        let a = find(runs, rate, built, DIGITAL_CONTROLLERS[0])?;
        let b = find(runs, rate, built, DIGITAL_CONTROLLERS[1])?;
        (!a.metrics.diverged && !b.metrics.diverged).then(|| {
            (
                a.metrics.get("tv").unwrap_or(f64::NAN),
                b.metrics.get("tv").unwrap_or(f64::NAN),
            )
        })
    };
    let hi = DIGITAL_RATES[0];
    match (claim(hi, false), claim(hi, true)) {
        (Some((ia, ib)), Some((ba, bb))) => {
            let holds = ba < bb;
            holds_json.insert("ideal".into(), json!(ia < ib));
            holds_json.insert("as_built".into(), json!(holds));
            format!(
                "**Under realistic sensing the paper's chattering claim {}** at {} Hz: as built, \
                 afsmc's torque varies {} N·m/s against smc-fixed K = 15's {} N·m/s ({}× its \
                 value), where with ideal sensing it was {} against {} N·m/s ({}×).",
                if holds { "holds" } else { "does not hold" },
                num(hi),
                sig(ba, 3),
                sig(bb, 3),
                sig(ratio(ba, bb), 3),
                sig(ia, 3),
                sig(ib, 3),
                sig(ratio(ia, ib), 3),
            )
        }
        _ => format!(
            "**The chattering claim is not decidable at {} Hz here**: a run diverged or was not run.",
            num(hi)
        ),
    }
}

/// The runs at the second rate: how many diverged, how hard the bounded ones lean on the
/// torque limit, and the study's step check there; records the count in `holds_json`.
fn slow_rate_note(
    study: &Study,
    ctrls: &[NamedController],
    runs: &[DigitalRun],
    holds_json: &mut Map<String, Value>,
) -> Option<Block> {
    let lo = DIGITAL_RATES[1];
    let slow: Vec<&DigitalRun> = runs.iter().filter(|r| r.rate == lo).collect();
    if slow.is_empty() {
        return None;
    }
    let div: Vec<String> = slow
        .iter()
        .filter(|r| r.metrics.diverged)
        .map(|r| {
            format!(
                "{} {} ({})",
                r.ctrl.name,
                sensing(r.built),
                diverged_note(&r.metrics)
            )
        })
        .collect();
    let note = step_check_note(
        &sampled_study(study, lo)
            .map(|s| s.0)
            .unwrap_or_else(|_| study.clone()),
        digital_controllers(ctrls)
            .first()
            .copied()
            .unwrap_or(&ctrls[0]),
    );
    // The runs that stay bounded: how hard they lean on the torque limit, and where.
    let bounded: Vec<String> = slow
        .iter()
        .filter(|r| !r.metrics.diverged)
        .map(|r| {
            let g = |n: &str| r.metrics.get(n).unwrap_or(f64::NAN);
            format!(
                "{} {} stays bounded, at the torque limit {} % of the time, with a peak \
                 task error of {} mm",
                r.ctrl.name,
                sensing(r.built),
                sig(g("sat") * 100.0, 3),
                sig(g("task.pos.max") * 1e3, 3)
            )
        })
        .collect();
    let b = Block::P(format!(
        "At {} Hz {} of the {} runs diverged{}{}{}",
        num(lo),
        div.len(),
        slow.len(),
        if div.is_empty() {
            ".".to_string()
        } else {
            format!(": {}.", div.join("; "))
        },
        if bounded.is_empty() {
            String::new()
        } else {
            format!(" {}.", bounded.join("; "))
        },
        note.map(|n| format!(" The study's step check: {n}"))
            .unwrap_or_default()
    ));
    holds_json.insert(format!("diverged_at_{}hz", num(lo)), json!(div.len()));
    Some(b)
}

/// The console lines of the runs, one per run.
fn digital_console(runs: &[DigitalRun]) -> String {
    let mut console = String::new();
    for r in runs {
        let _ = writeln!(
            console,
            "  as built: {:<16} {:>6} Hz {:<8} {}",
            r.ctrl.name,
            num(r.rate),
            sensing(r.built),
            if r.metrics.diverged {
                diverged_note(&r.metrics)
            } else {
                format!(
                    "TV = {} N·m/s, at the torque limit {} % of the time",
                    sig(r.metrics.get("tv").unwrap_or(f64::NAN), 3),
                    sig(r.metrics.get("sat").unwrap_or(f64::NAN) * 100.0, 3)
                )
            }
        );
    }
    console
}
