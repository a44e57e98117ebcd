//! `summary.json`: `{"schema", "study_toml", "summary", "worst_replay", "nulls",
//! "provenance"}` — the [`StudySummary`], the f64 replay of the picked plants and the
//! provenance. **`null`** marks a statistic that does not exist (see [`NULLS_NOTE`]); no
//! number in the file is NaN or infinite ([`non_finite`] lists the values that would be
//! written as `null`, for the log).

use super::provenance::Provenance;
use super::replay::ControllerReplay;
use super::summary::{StudySummary, SUMMARY_SCHEMA};
use serde::Serialize;

/// What `null` means in `summary.json` (written into the file as `"nulls"`).
pub const NULLS_NOTE: &str = "null marks a statistic that does not exist (no non-diverged plant, \
fewer than 3 pairs for a correlation or 2 for a paired difference, the step-size self-check when skipped, the divergence of a replay that did not diverge, a single value for a \
mean's interval (its note says so), a constant input); \
no number in this file is NaN or infinite";

#[derive(Serialize)]
struct SummaryFile<'a> {
    schema: &'static str,
    study_toml: &'a str,
    summary: &'a StudySummary,
    worst_replay: &'a [ControllerReplay],
    nulls: &'static str,
    // Which afsmc, when, where, how.
    provenance: &'a Provenance,
}

/// Paths of the non-finite numbers of a summary (they would be written as `null`).
pub fn non_finite(summary: &StudySummary) -> Vec<String> {
    let mut bad = Vec::new();
    let mut chk = |path: String, v: f64| {
        if !v.is_finite() {
            bad.push(path);
        }
    };
    chk("seconds".into(), summary.seconds);
    for cs in &summary.controllers {
        let c = &cs.name;
        for m in &cs.metrics {
            if let Some(s) = &m.summary {
                let vals = [
                    s.mean, s.sd, s.min, s.p1, s.p5, s.p25, s.p50, s.p75, s.p95, s.p99, s.max,
                ];
                let ci = s.mean_ci95.unwrap_or([0.0; 2]);
                let vals = vals.iter().chain(&ci).copied();
                for v in vals {
                    chk(format!("{c}.metrics.{}", m.metric), v);
                }
            }
        }
        for sp in &cs.specs {
            for (k, b) in [("min", sp.min), ("max", sp.max)] {
                if let Some(b) = b {
                    chk(format!("{c}.specs.{}.{k}", sp.label), b);
                }
            }
            if let Some(p) = &sp.probability {
                for v in [p.p_hat, p.lo, p.hi] {
                    chk(format!("{c}.specs.{}.probability", sp.label), v);
                }
            }
        }
        for s in &cs.sensitivities {
            if let Some(r) = &s.correlation {
                for v in [r.rho, r.p_value] {
                    chk(format!("{c}.sensitivities.{}.{}", s.parameter, s.metric), v);
                }
            }
        }
        for w in &cs.worst {
            chk(format!("{c}.worst.{}.value", w.sample), w.value);
            for (p, v) in &w.parameters {
                chk(format!("{c}.worst.{}.{p}", w.sample), *v);
            }
        }
        // Each spec's worst plant.
        for w in &cs.spec_worst {
            for (k, v) in [("value", w.value), ("excess", w.excess)] {
                chk(format!("{c}.spec_worst.{}.{k}", w.label), v);
            }
        }
    }
    for cmp in &summary.comparisons {
        if let Some(x) = &cmp.difference {
            for v in [
                x.mean,
                x.sd,
                x.ci95[0],
                x.ci95[1],
                x.p_value,
                x.frac_first_smaller,
            ] {
                chk(format!("comparisons.{}-{}.{}", cmp.a, cmp.b, cmp.metric), v);
            }
        }
    }
    bad.dedup();
    bad
}

/// The text of `summary.json`.
pub fn summary_json(
    study_toml: &str,
    summary: &StudySummary,
    replays: &[ControllerReplay],
    provenance: &Provenance,
) -> anyhow::Result<String> {
    let file = SummaryFile {
        schema: SUMMARY_SCHEMA,
        study_toml,
        summary,
        worst_replay: replays,
        nulls: NULLS_NOTE,
        provenance,
    };
    Ok(serde_json::to_string_pretty(&file)? + "\n")
}
