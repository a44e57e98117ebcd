//! Monte Carlo robustness studies: sample the plants of a [`Study`] and run every
//! controller on the same plants (common random numbers), a whole study ([`run_study`]) or a
//! slice of its design ([`run_range`]: a shard, a checkpoint chunk), into a [`StudyRun`];
//! the drivers of the Sobol design ([`sobol`]), of subset simulation ([`subset`]) and of the
//! step-size self-check ([`step_check`]). The summary of a run (statistics, specs,
//! sensitivities, worst cases) is the results layer's: `results::summary::summarize`.
//!
//! Randomness is resolved here, before any backend runs (sample `i` is a function of
//! `(seed, i)`); backends are pure functions of the batch.

pub mod reproduce;
pub mod step_check;
// What the statistics read of a run, and the compact store of a large one.
pub mod store;

pub use store::{RunData, StoredRun};

use crate::model::PlantSpec;
use crate::sim::{Backend, Metrics, SimError};
use crate::study::sample::{sample_row, Method};
use crate::study::Study;
use std::ops::Range;
use std::sync::Arc;

// The batched model at parameter rows the caller gives (`afsmc simulate`).
pub mod simulate;
// Sobol indices of a [sensitivity] study.
pub mod sobol;
// Subset simulation of rare failures (`[[spec]] estimate = "subset"`).
pub mod subset;

/// The raw outcome of a study: the sample matrix and, per controller, one record per run.
///
/// A *run* is one (sample, replicate): with `[monte_carlo] noise_replicates = R` every sample
/// runs `R` times with the same parameters and independent measurement noise. Runs are
/// sample-major: run `k` is sample `k / R`, replicate `k % R` (without replicates, run `k`
/// is sample `k`).
#[derive(Debug, Clone)]
pub struct StudyRun {
    /// One row of the sample matrix per sample.
    pub rows: Vec<Vec<f64>>,
    /// Runs per sample (≥ 1).
    pub replicates: usize,
    /// One plant per run (the replicates of a sample differ only by their noise key).
    pub plants: Vec<PlantSpec>,
    /// `records[c][k]`: controller `c`, run `k`.
    pub records: Vec<Vec<Metrics>>,
    pub backend: String,
    pub seconds: f64,
}

impl StudyRun {
    /// Samples (rows of the design).
    pub fn samples(&self) -> usize {
        self.rows.len()
    }

    /// Runs per controller: samples × replicates.
    pub fn runs(&self) -> usize {
        self.rows.len() * self.replicates
    }

    /// The sample of run `k`.
    pub fn sample_of(&self, k: usize) -> usize {
        k / self.replicates
    }

    /// The replicate of run `k`.
    pub fn replicate_of(&self, k: usize) -> usize {
        k % self.replicates
    }

    /// The runs of sample `i`.
    pub fn runs_of(&self, i: usize) -> Range<usize> {
        i * self.replicates..(i + 1) * self.replicates
    }

    /// The sampled parameters of run `k`.
    pub fn row_of_run(&self, k: usize) -> &[f64] {
        &self.rows[self.sample_of(k)]
    }

    /// Controller `ci`'s values of `metric` on sample `i` ([`RunData::replicate_values`]).
    pub fn replicate_values(&self, ci: usize, i: usize, metric: &str) -> Vec<f64> {
        RunData::replicate_values(self, ci, i, metric)
    }

    /// The plant mean of `metric` under controller `ci` on sample `i`
    /// ([`RunData::plant_mean`]).
    pub fn plant_mean(&self, ci: usize, i: usize, metric: &str) -> Option<f64> {
        RunData::plant_mean(self, ci, i, metric)
    }

    /// True when some replicate of sample `i` diverged under controller `ci`.
    pub fn sample_diverged(&self, ci: usize, i: usize) -> bool {
        RunData::sample_diverged(self, ci, i)
    }
}

/// Progress of a run: plant-steps done out of a total.
pub type Progress<'a> = &'a (dyn Fn(u64, u64) + Sync);

/// Run a study's `n` samples under every controller on `backend`.
pub fn run_study(
    study: &Study,
    n: usize,
    backend: &dyn Backend,
    progress: Progress,
) -> Result<StudyRun, SimError> {
    run_range(study, n, 0..n, backend, progress)
}

/// Run samples `range` of a study of `n` samples (a shard, or a checkpoint chunk) under
/// every controller on `backend`. The rows are those of the whole `n`-sample design (see
/// [`rows_in`]), so the records equal the same rows of [`run_study`]`(n)`.
/// `StudyRun` indices are relative to `range.start`.
pub fn run_range(
    study: &Study,
    n: usize,
    range: std::ops::Range<usize>,
    backend: &dyn Backend,
    progress: Progress,
) -> Result<StudyRun, SimError> {
    // A [sensitivity] study runs its whole Saltelli design.
    if let Some(sp) = &study.sensitivity {
        let size = sp.design_size(&study.dists);
        if n != size {
            return Err(SimError::Invalid(format!(
                "samples: a [sensitivity] study runs its Saltelli design of N·(d + 2) = {size} plants (got {n}); change sensitivity.base instead"
            )));
        }
    }
    let first = range.start;
    let rows = rows_in(study, n, range);
    run_rows(study, first, rows, backend, progress)
}

/// Run the given rows of the sample matrix (sample ids `first`, `first + 1`, … : they key
/// the measurement noise and the multi-tone phases) under every controller on `backend`.
pub fn run_rows(
    study: &Study,
    first: usize,
    rows: Vec<Vec<f64>>,
    backend: &dyn Backend,
    progress: Progress,
) -> Result<StudyRun, SimError> {
    let t0 = std::time::Instant::now();
    let reps = study.replicates.max(1);
    // Sample ids are global (first + i), so keyed noise does not depend on the split.
    let mut plants: Vec<PlantSpec> = Vec::with_capacity(rows.len() * reps);
    for (i, r) in rows.iter().enumerate() {
        let runs = study.run_plants(first + i, r);
        runs[0]
            .validate(&format!("sample {}", first + i))
            .map_err(SimError::Invalid)?;
        plants.extend(runs);
    }
    let reference = Arc::new(
        study
            .reference()
            .map_err(|e| SimError::Invalid(e.to_string()))?,
    );
    let per = plants.len() as u64 * study.sim.steps;
    let total = per * study.controllers.len() as u64;
    let mut records = Vec::new();
    for (ci, c) in study.controllers.iter().enumerate() {
        let batch = study.batch(c, plants.clone(), reference.clone());
        let base = ci as u64 * per;
        let m = backend.run(&batch, &|d| progress(base + d, total))?;
        records.push(m);
    }
    Ok(StudyRun {
        rows,
        replicates: reps,
        plants,
        records,
        backend: backend.name(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The rows `range` of the study's `n`-sample design (see the module docs).
pub fn rows_in(study: &Study, n: usize, range: Range<usize>) -> Vec<Vec<f64>> {
    match study.method {
        Method::Random => range
            .map(|i| sample_row(&study.dists, i, study.seed))
            .collect(),
        // Every other design is a function of (seed, n) as a whole.
        _ => {
            let mut all = study.sample_matrix(n);
            all.truncate(range.end);
            all.drain(..range.start);
            all
        }
    }
}

/// Metrics the sensitivity analysis and the comparisons look at, besides the headline
/// (the summary's and the Sobol design's).
pub const KEY_METRICS: &[&str] = &[
    "task.pos.max",
    "task.pos.rms",
    "task.vel.rms",
    "tau.rms",
    "tv",
];

pub(crate) fn key_metrics(headline: &str) -> Vec<String> {
    let mut v = vec![headline.to_string()];
    for m in KEY_METRICS {
        if *m != headline {
            v.push(m.to_string());
        }
    }
    v
}
