//! Sobol indices of a `[sensitivity] method = "sobol"` study.
//!
//! The study's sample matrix is its Saltelli design ([`crate::study::sobol`]), so
//! [`super::run_study`] runs every matrix in one batch per controller on the backend, like
//! any other study. This module splits each controller's records back into `f_A`, `f_B` and
//! `f_AB⁽ⁱ⁾` per key metric and hands them to [`crate::stats::sobol::sobol_indices`].
//!
//! A base row with a diverged plant in any of its `d + 2` matrices has no value for the
//! estimators: the whole base row is left out, counted and reported
//! ([`ControllerSobol::excluded`]), never averaged in.
//!
//! With noise replicates, a design row's value is its plant mean over the replicates, so
//! the indices are those of the parameters on the noise-averaged metric; the noise's own
//! share of a run's variance is the summary's variance split.

use super::{key_metrics, RunData};
use crate::rng::key;
use crate::stats::sobol::{sobol_indices, SobolIndices};
use crate::study::sobol::{design_index, Matrix};
use crate::study::{Study, PARAMS};
use serde::Serialize;

/// Confidence level of the bootstrap intervals.
pub const LEVEL: f64 = 0.95;
/// Domain tag of the bootstrap seeds.
const TAG_BOOT: u64 = 4;

/// The indices of one metric under one controller (`None`: too few base rows left, or the
/// metric does not vary).
#[derive(Debug, Clone, Serialize)]
pub struct MetricSobol {
    pub metric: String,
    pub indices: Option<SobolIndices>,
}

/// One controller's indices.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerSobol {
    pub name: String,
    /// Base rows left out because a plant of the row diverged.
    pub excluded: usize,
    pub metrics: Vec<MetricSobol>,
}

/// Everything `summary.json` holds about the Sobol indices.
#[derive(Debug, Clone, Serialize)]
pub struct SobolSummary {
    /// N, the base rows of the design; the design ran `N·(d + 2)` plants.
    pub base: usize,
    pub plants: usize,
    pub resamples: usize,
    pub level: f64,
    pub interval: &'static str,
    /// The varying parameters, in the order of every `indices` list.
    pub parameters: Vec<String>,
    pub controllers: Vec<ControllerSobol>,
}

/// The Sobol indices of a run of a `[sensitivity]` study (`None` for any other study, or
/// a run whose rows are not the study's design).
/// The samples of a Saltelli design that are independent draws of the joint distribution:
/// the rows of matrices A and B (in design order), 2N of the N·(d + 2). The A_B^(i) rows
/// repeat all but one column of their base row's A, so counting them as further plants
/// would narrow every interval as if the design held N·(d + 2) independent robots. `None`
/// when the run is not a Saltelli design.
pub fn independent_samples(study: &Study, run: &dyn RunData) -> Option<Vec<usize>> {
    let spec = study.sensitivity.as_ref()?;
    let d = study.varying().len();
    if d == 0 || run.samples() != spec.base * (d + 2) {
        return None;
    }
    let mut out: Vec<usize> = (0..spec.base)
        .flat_map(|k| [design_index(Matrix::A, k, d), design_index(Matrix::B, k, d)])
        .collect();
    out.sort_unstable();
    Some(out)
}

/// The samples of a Saltelli design grouped by base row: row `k`'s `A`, `A_B^(i)` and `B`
/// (`d + 2` contiguous samples). A block, not a row, is an independent draw: the clusters of
/// the means' intervals. `None` when the run is not a Saltelli design.
pub fn design_blocks(study: &Study, run: &dyn RunData) -> Option<Vec<Vec<usize>>> {
    independent_samples(study, run)?;
    let d = study.varying().len();
    let n = study.sensitivity.as_ref()?.base;
    Some(
        (0..n)
            .map(|k| (design_index(Matrix::A, k, d)..=design_index(Matrix::B, k, d)).collect())
            .collect(),
    )
}

pub fn sobol_summary(study: &Study, run: &dyn RunData) -> Option<SobolSummary> {
    let spec = study.sensitivity.as_ref()?;
    let varying = study.varying();
    let d = varying.len();
    let n = spec.base;
    if run.samples() != n * (d + 2) {
        return None;
    }
    let keys = key_metrics(&study.headline);
    let controllers = study
        .controllers
        .iter()
        .enumerate()
        .map(|(ci, c)| {
            // The d + 2 design rows of base row k are contiguous (A first, B last).
            let rows_of = |k: usize| design_index(Matrix::A, k, d)..=design_index(Matrix::B, k, d);
            let kept: Vec<usize> = (0..n)
                .filter(|&k| rows_of(k).all(|r| !run.sample_diverged(ci, r)))
                .collect();
            let metrics = keys
                .iter()
                .enumerate()
                .map(|(mi, m)| {
                    let col = |mat: Matrix| -> Vec<f64> {
                        kept.iter()
                            .map(|&k| {
                                run.plant_mean(ci, design_index(mat, k, d), m)
                                    .unwrap_or(f64::NAN)
                            })
                            .collect()
                    };
                    let fab: Vec<Vec<f64>> = (0..d).map(|i| col(Matrix::AB(i))).collect();
                    let seed = key(&[TAG_BOOT, study.seed, ci as u64, mi as u64]);
                    MetricSobol {
                        metric: m.clone(),
                        indices: sobol_indices(
                            &col(Matrix::A),
                            &col(Matrix::B),
                            &fab,
                            spec.resamples,
                            LEVEL,
                            seed,
                        ),
                    }
                })
                .collect();
            ControllerSobol {
                name: c.name.clone(),
                excluded: n - kept.len(),
                metrics,
            }
        })
        .collect();
    Some(SobolSummary {
        base: n,
        plants: run.runs(),
        resamples: spec.resamples,
        level: LEVEL,
        interval: "percentile bootstrap over the base rows",
        parameters: varying.iter().map(|&j| PARAMS[j].0.to_string()).collect(),
        controllers,
    })
}

/// The `matrix` and `base` cells of `samples.csv` for design row `r` of a study with `d`
/// varying parameters.
pub fn csv_cells(r: usize, d: usize) -> String {
    let (m, k) = crate::study::sobol::design_row(r, d);
    format!("{m},{k}")
}
