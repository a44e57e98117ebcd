//! The f64 replays of a run's picked plants: the median plant and every controller's picks
//! (the headline's worst cases, each spec's worst plant, the first diverged plants) rerun on
//! the CPU with traces, a diverged replay located. They feed summary.json's `worst_replay`
//! and the report's worst-case tables and figures.

use crate::mc::StudyRun;
use crate::results::replay::{CaseReplay, ControllerReplay};
use crate::results::summary::StudySummary;
use crate::sim::{run_single, TracePoint};
use crate::study::Study;
use anyhow::Context;
use rayon::prelude::*;
use std::sync::Arc;

/// Largest number of points kept in one replay trace (the trace step is raised to fit).
pub const MAX_TRACE_POINTS: u64 = 50_000;

fn finite_opt(x: Option<f64>) -> Option<f64> {
    x.filter(|v| v.is_finite())
}

/// Replay the median plant and the summary's picks of every controller
/// ([`ControllerSummary::replay`](crate::results::summary::ControllerSummary::replay): the
/// headline's worst cases, each spec's worst plant, the first diverged plants) in f64 on the
/// CPU, with traces (in parallel over the cases). A replay that diverges is located
/// ([`crate::sim::diverge::divergence`], one more run up to the divergence) and its trace
/// ends before its first non-finite point.
pub fn replay_worst(
    study: &Study,
    run: &StudyRun,
    summary: &StudySummary,
) -> anyhow::Result<Vec<ControllerReplay>> {
    let reference = Arc::new(
        study
            .reference()
            .context("building the reference for the replay")?,
    );
    let every = study
        .trace_every
        .max(study.sim.steps.div_ceil(MAX_TRACE_POINTS))
        .max(1);
    let headline = study.headline.as_str();
    // (controller, sample or None for the median plant, batch value, labels)
    type Job<'a> = (usize, Option<usize>, Option<f64>, &'a [String]);
    let mut jobs: Vec<Job> = Vec::new();
    for (ci, cs) in summary.controllers.iter().enumerate() {
        jobs.push((ci, None, None, &[]));
        for p in &cs.replay {
            let r = &run.records[ci][p.sample];
            let batch_value = if r.diverged { None } else { r.get(headline) };
            jobs.push((ci, Some(p.sample), batch_value, &p.labels));
        }
    }
    let nominal = study.nominal_plant();
    let results: Vec<CaseReplay> = jobs
        .par_iter()
        .map(|&(ci, sample, batch_value, labels)| {
            let plant = match sample {
                Some(i) => run.plants[i],
                None => nominal,
            };
            let batch = study.batch(&study.controllers[ci], vec![plant], reference.clone());
            let (m, mut trace) = run_single::<f64>(&batch, 0, Some(every));
            trace.truncate(finite_prefix(&trace));
            let divergence = if m.diverged {
                crate::sim::diverge::divergence::<f64>(&batch, 0)
            } else {
                None
            };
            let replay_value = if m.diverged {
                None
            } else {
                finite_opt(m.get(headline))
            };
            let rel_diff = match (replay_value, finite_opt(batch_value)) {
                (Some(r), Some(b)) => {
                    let d = (r - b).abs();
                    finite_opt(Some(if d == 0.0 {
                        0.0
                    } else {
                        d / r.abs().max(b.abs())
                    }))
                }
                _ => None,
            };
            CaseReplay {
                sample,
                batch_value: finite_opt(batch_value),
                replay_value,
                rel_diff,
                diverged: m.diverged,
                diverged_at: finite_opt(m.diverged_at),
                trace,
                labels: labels.to_vec(),
                divergence,
            }
        })
        .collect();
    let mut out: Vec<ControllerReplay> = Vec::new();
    for ((ci, sample, _, _), r) in jobs.iter().zip(results) {
        if sample.is_none() {
            out.push(ControllerReplay {
                controller: study.controllers[*ci].name.clone(),
                median_plant: r,
                worst: Vec::new(),
            });
        } else {
            out.last_mut().expect("median plant first").worst.push(r);
        }
    }
    Ok(out)
}

/// The length of the leading part of `trace` in which every value is finite.
fn finite_prefix(trace: &[TracePoint]) -> usize {
    let finite = |p: &TracePoint| {
        let pairs = [
            p.q, p.q_ref, p.qd, p.qd_ref, p.e, p.ed, p.tau, p.s, p.k, p.tau_r,
        ];
        let sets = p.xi.iter().chain(&p.theta).flatten();
        [p.t, p.mu, p.x[0], p.x[1], p.x_ref[0], p.x_ref[1]]
            .iter()
            .chain(pairs.iter().flatten())
            .chain(sets)
            .all(|v| v.is_finite())
    };
    trace.iter().position(|p| !finite(p)).unwrap_or(trace.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::study::tests::{run, TWO};

    #[test]
    fn a_trace_is_cut_before_its_first_non_finite_point() {
        let (study, run, summary) = run(TWO);
        let replays = replay_worst(&study, &run, &summary).unwrap();
        let tr = &replays[0].median_plant.trace;
        assert!(tr.len() > 10);
        assert_eq!(finite_prefix(tr), tr.len());
        let mut bad = tr.clone();
        bad[7].tau[1] = f64::INFINITY;
        bad[9].e[0] = f64::NAN;
        assert_eq!(finite_prefix(&bad), 7);
        bad[3].theta[1][4] = f64::NAN;
        assert_eq!(finite_prefix(&bad), 3);
    }
}
