//! What the reproduction records and prints: `summary.json` (every metric of every run, the
//! paper's Table 3 and ours, the firing strengths, the verdicts, the "As built" entry) and
//! the console summary.

use super::chattering::Verdict;
use super::fuzzy::Firing;
use super::table3::{table3_json, table3_ours, PAPER_TABLE3};
use super::{diverged_note, sig, FIGURE_STEMS, SCHEMA, SET_NAMES};
use crate::mc::reproduce::{Run, RunMode};
use crate::results::provenance::Provenance;
use crate::study::Study;
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::path::Path;

fn metrics_json(r: &Run) -> Value {
    let mut m = Map::new();
    for (name, v) in r.metrics.all() {
        m.insert(name.to_string(), json!(v));
    }
    json!({
        "controller": r.ctrl.name,
        "kind": r.ctrl.kind.name(),
        "K": r.ctrl.gains.k,
        "mode": r.mode.name(),
        "metrics": Value::Object(m),
        "theta": r.metrics.theta,
        "mu": r.metrics.mu,
        "diverged": r.metrics.diverged,
        "diverged_at": r.metrics.diverged_at,
        "steps": r.metrics.steps,
        "detail": serde_json::to_value(&r.metrics).unwrap_or(Value::Null),
    })
}

/// The document of `summary.json`: the runs of `study` (sampled at `control_rate_hz`, every
/// `every` plant steps), the firing strengths `fire` of the afsmc run, the chattering
/// `verdicts` and the "As built" entry `as_built`.
#[allow(clippy::too_many_arguments)]
pub fn summary_json(
    study: &Study,
    control_rate_hz: f64,
    every: u32,
    runs: &[Run],
    fire: &Firing,
    verdicts: &[(RunMode, Verdict)],
    provenance: &Provenance,
    as_built: &Value,
) -> Value {
    let af = &runs[0];
    json!({
        "provenance": provenance,
        "schema": SCHEMA,
        "study": study.name,
        "dt": study.sim.dt,
        "horizon": study.sim.horizon,
        "steps": study.sim.steps,
        "trace_every": study.trace_every,
        "control_rate_hz": control_rate_hz,
        "sampled_every": every,
        "runs": runs.iter().map(metrics_json).collect::<Vec<_>>(),
        "paper_table3": {
            "note": "as printed; the x and y position rows are identical (suspicious); velocity printed as mm, read as mm/s",
            "values": table3_json(&PAPER_TABLE3),
        },
        "table3_ours": table3_json(&table3_ours(&af.metrics)),
        "fuzzy_firing": {
            "sets": SET_NAMES,
            "mean_xi": fire.mean,
            "max_xi": fire.max,
        },
        "chattering_claim_holds": {
            "continuous": verdicts[0].1.holds,
            "sampled": verdicts[1].1.holds,
        },
        "figures": FIGURE_STEMS,
        "as_built": as_built,
        "resolved_toml": study.resolved_toml(),
    })
}

/// The console summary of the runs (`ctrls` controllers, the report written to `out`), the
/// "As built" section's lines `digital_console`, and the verdicts.
pub fn console_summary(
    study: &Study,
    ctrls: usize,
    out: &Path,
    runs: &[Run],
    digital_console: &str,
    verdicts: &[(RunMode, Verdict)],
) -> String {
    let af = &runs[0];
    let mut c = String::new();
    let t3 = table3_ours(&af.metrics);
    let _ = writeln!(
        c,
        "reproduce: {} controllers × 2 modes on the nominal plant, {} s at dt = {} s; report in {}",
        ctrls,
        sig(study.sim.horizon, 3),
        sig(study.sim.dt, 3),
        out.join("report.html").display()
    );
    let _ = writeln!(
        c,
        "  afsmc task position max x/y = {} / {} mm (paper 0.0889 / 0.0889), velocity RMS x/y = {} / {} mm/s (paper 0.1146 / 0.5227){}",
        sig(t3[0][0][0], 3),
        sig(t3[1][0][0], 3),
        sig(t3[0][1][2], 3),
        sig(t3[1][1][2], 3),
        if af.metrics.diverged { " [diverged]" } else { "" }
    );
    for r in runs {
        let _ = writeln!(
            c,
            "  {:<16} {:<10} TV τ1/τ2 = {} / {} N·m/s{}",
            r.ctrl.name,
            r.mode.name(),
            sig(r.metrics.joint[0].tv, 3),
            sig(r.metrics.joint[1].tv, 3),
            if r.metrics.diverged {
                format!(" ({})", diverged_note(&r.metrics))
            } else {
                String::new()
            }
        );
    }
    c.push_str(digital_console);
    for (m, v) in verdicts {
        let _ = writeln!(
            c,
            "  chattering claim ({}): {}",
            m.name(),
            if v.holds {
                "holds"
            } else {
                "does not fully hold (see report)"
            }
        );
    }
    c
}
