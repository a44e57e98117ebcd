//! The step-size self-check: rerun a few of a study's samples in f64 at its `dt` and at
//! `dt/2` and compare the headline metrics. Every `afsmc run` performs it (its result goes
//! into the report, `summary.json` and, when a headline metric has not converged, a console
//! warning); `afsmc check-step` prints the whole table; `reproduce` uses it too.

use crate::model::kinematics::Reference;
use crate::sim::{run_single, Metrics};
use crate::study::{NamedController, Study};
use anyhow::{anyhow, bail};
use rayon::prelude::*;
use serde::Serialize;
use std::sync::Arc;

/// The headline metrics of the step-size self-check.
pub const CHECK_METRICS: [&str; 7] = [
    "task.pos.max",
    "task.pos.rms",
    "task.vel.rms",
    "joint1.pos.max",
    "joint2.pos.max",
    "tau.rms",
    "tv",
];

/// The largest relative change between `dt` and `dt/2` that counts as converged.
pub const STEP_TOL: f64 = 1e-3;

/// How many samples `afsmc run` checks by default.
pub const RUN_SAMPLES: usize = 2;

/// One headline metric of the step-size self-check: the worst relative change over the
/// samples between the study's `dt` (`at_dt`) and `dt/2` (`at_half`), for one controller.
/// A diverged run gives `rel = ∞` and says so in `metric`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckRow {
    pub controller: String,
    pub metric: String,
    pub at_dt: f64,
    pub at_half: f64,
    pub rel: f64,
}

fn run_all(
    study: &Study,
    c: &NamedController,
    plants: &[crate::model::PlantSpec],
    r: Arc<Reference>,
) -> anyhow::Result<Vec<Metrics>> {
    let batch = study.batch(c, plants.to_vec(), r);
    batch.check().map_err(|e| anyhow!("{}: {e}", c.name))?;
    Ok((0..plants.len())
        .into_par_iter()
        .map(|i| run_single::<f64>(&batch, i, None).0)
        .collect())
}

/// The step-size self-check: the first `samples` plants of the study's sampling, every
/// controller of the study, in f64 at the study's `dt` and at `dt/2`; for each metric of
/// [`CHECK_METRICS`] the worst relative change over the samples.
pub fn check_step(study: &Study, samples: usize) -> anyhow::Result<Vec<CheckRow>> {
    check_step_metrics(study, samples, &CHECK_METRICS)
}

/// [`check_step`] on the given metrics (names of `Metrics::get`).
pub fn check_step_metrics(
    study: &Study,
    samples: usize,
    metrics: &[&str],
) -> anyhow::Result<Vec<CheckRow>> {
    if samples == 0 {
        bail!("check_step: need at least one sample");
    }
    let rows = study.sample_matrix(samples);
    let plants: Vec<_> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| study.plant(i, r))
        .collect();
    let half = study.halved_step();
    let r_dt = Arc::new(study.reference().map_err(|e| anyhow!("reference: {e}"))?);
    let r_half = Arc::new(
        half.reference()
            .map_err(|e| anyhow!("reference at dt/2: {e}"))?,
    );
    let mut out = Vec::new();
    for c in &study.controllers {
        let a = run_all(study, c, &plants, r_dt.clone())?;
        let b = run_all(&half, c, &plants, r_half.clone())?;
        for &name in metrics {
            let mut worst: Option<CheckRow> = None;
            for (i, (ma, mb)) in a.iter().zip(&b).enumerate() {
                let va = ma.get(name).unwrap_or(f64::NAN);
                let vb = mb.get(name).unwrap_or(f64::NAN);
                if ma.diverged || mb.diverged {
                    let which = match (ma.diverged, mb.diverged) {
                        (true, true) => "at dt and dt/2",
                        (true, false) => "at dt",
                        _ => "at dt/2",
                    };
                    let t = ma.diverged_at.or(mb.diverged_at).unwrap_or(f64::NAN);
                    worst = Some(CheckRow {
                        controller: c.name.clone(),
                        metric: format!("{name} [DIVERGED {which}, sample {i}, t = {t:.4} s]"),
                        at_dt: va,
                        at_half: vb,
                        rel: f64::INFINITY,
                    });
                    break;
                }
                let scale = va.abs().max(vb.abs());
                let rel = if scale == 0.0 {
                    0.0
                } else if va.is_finite() && vb.is_finite() {
                    (va - vb).abs() / scale
                } else {
                    f64::INFINITY
                };
                if worst
                    .as_ref()
                    .is_none_or(|w| rel > w.rel || (rel.is_nan() && !w.rel.is_nan()))
                {
                    worst = Some(CheckRow {
                        controller: c.name.clone(),
                        metric: if samples > 1 {
                            format!("{name} (worst: sample {i})")
                        } else {
                            name.to_string()
                        },
                        at_dt: va,
                        at_half: vb,
                        rel,
                    });
                }
            }
            out.extend(worst);
        }
    }
    Ok(out)
}

/// The self-check's result as a run reports it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SelfCheck {
    /// Samples checked (the first ones of the study's sampling).
    pub samples: usize,
    /// The study's step, s; the check compares it with `dt/2`.
    pub dt: f64,
    /// Largest relative change that counts as converged ([`STEP_TOL`]).
    pub tolerance: f64,
    /// Every controller's worst relative change per metric: [`CHECK_METRICS`], the study's
    /// headline and every spec's metric.
    pub rows: Vec<CheckRow>,
    /// Every row within the tolerance.
    pub converged: bool,
    /// The rows that are not within the tolerance on the headline or a spec's metric: what
    /// a reader of the report relies on (a console warning each).
    pub not_converged: Vec<CheckRow>,
}

impl SelfCheck {
    /// The largest relative change over the rows of `controller` (every row: `None`); a
    /// row that cannot be compared (NaN) counts as ∞.
    pub fn worst(&self, controller: Option<&str>) -> f64 {
        self.rows
            .iter()
            .filter(|r| controller.is_none_or(|c| r.controller == c))
            .map(|r| if r.rel.is_nan() { f64::INFINITY } else { r.rel })
            .fold(0.0, f64::max)
    }
}

/// Run the self-check on the first `samples` samples of `study` (see [`check_step_metrics`]).
pub fn self_check(study: &Study, samples: usize) -> anyhow::Result<SelfCheck> {
    let mut metrics: Vec<&str> = CHECK_METRICS.to_vec();
    let mut key: Vec<&str> = vec![study.headline.as_str()];
    key.extend(study.specs.iter().map(|s| s.metric.as_str()));
    for m in &key {
        if !metrics.contains(m) {
            metrics.push(m);
        }
    }
    let rows = check_step_metrics(study, samples, &metrics)?;
    // NaN counts as not converged.
    let bad = |r: &CheckRow| r.rel.is_nan() || r.rel > STEP_TOL;
    let not_converged = rows
        .iter()
        .filter(|r| bad(r) && key.iter().any(|m| r.metric.split(' ').next() == Some(*m)))
        .cloned()
        .collect();
    Ok(SelfCheck {
        samples,
        dt: study.sim.dt,
        tolerance: STEP_TOL,
        converged: !rows.iter().any(bad),
        rows,
        not_converged,
    })
}
