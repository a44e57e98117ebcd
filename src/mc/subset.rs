//! Subset simulation on the plant: the batch driver between a study's subset spec
//! (`[[spec]] … estimate = "subset"`, a [`SubsetSpec`]) and the estimator of
//! [`crate::stats::subset`] (which takes the plain [`SubsetConfig`] built from it).
//!
//! The estimator works in standard-normal space; a point `u` (one coordinate per varying
//! plant parameter, in [`PARAMS`] order) becomes the plant whose parameter `j` is
//! `F_j⁻¹(Φ(u_j))` ([`Dist::from_standard_normal`](crate::study::dist::Dist)), fixed
//! parameters keep their values. Each call of the estimator (level 0, then one per chain
//! step) is **one batched run on the backend**, cut into runs of at most `max_batch`
//! plants (the chains do not depend on the cut). The response of a plant is the spec's
//! metric; a diverged plant (or a missing metric) is `+∞`, so it fails every threshold,
//! as in plain Monte Carlo.
//!
//! With measurement noise, every chain state draws its noise afresh (keyed by the state's
//! evaluation index, see [`run_subset`]): the estimate is the probability over the
//! parameters and the noise together, the same quantity plain Monte Carlo with noise
//! estimates.
//!
//! After the estimate, the design point found (the failing plant of the last level with
//! the largest prior density) is replayed in f64 on the CPU, like the worst cases.

use crate::model::PlantSpec;
use crate::sim::{run_single, Backend, SimError};
use crate::stats::subset::{subset_simulation, SubsetConfig, SubsetError, SubsetEstimate};
use crate::stats::{quantile_sorted, summarize};
use crate::study::{Study, PARAMS};
use serde::Serialize;
use std::collections::HashMap;
use std::sync::Arc;

/// Domain tag of the subset chains' noise seeds.
const TAG_SUBSET_NOISE: u64 = 11;

/// A parameter among the failing plants of the last level, beside its prior.
#[derive(Debug, Clone, Serialize)]
pub struct FailingParameter {
    pub parameter: String,
    /// Prior 5 %, 50 %, 95 % quantiles.
    pub prior: [f64; 3],
    /// 5 %, 50 %, 95 % quantiles over the failing plants (`None` with none).
    pub failing: Option<[f64; 3]>,
    /// Mean over the failing plants expressed as a prior quantile `F(mean)`.
    pub failing_mean_quantile: Option<f64>,
}

/// The most likely failing plant found, replayed in f64.
#[derive(Debug, Clone, Serialize)]
pub struct DesignPoint {
    /// `|u|`: its distance from the origin in standard-normal space (a reliability index).
    pub beta: f64,
    pub parameters: Vec<(String, f64)>,
    /// The spec's metric in the batch run (`None` if it diverged there).
    pub batch_value: Option<f64>,
    /// The spec's metric of the f64 CPU replay (`None` if the replay diverged).
    pub replay_value: Option<f64>,
    pub replay_diverged: bool,
}

/// The subset-simulation result of one spec under one controller (in `summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct SubsetResult {
    pub spec: String,
    pub metric: String,
    pub max: f64,
    pub controller: String,
    pub config: SubsetConfig,
    /// The parameters of the standard-normal space, in order.
    pub parameters: Vec<String>,
    /// The estimate (probability, CoV, interval, plant runs, levels), flattened into
    /// this record in `summary.json`.
    #[serde(flatten)]
    pub estimate: SubsetEstimate,
    /// Plain Monte Carlo plants for the same CoV: `(1 − P)/(P δ²)`.
    pub plain_mc_equivalent: Option<f64>,
    pub failing_plants: usize,
    pub failing_parameters: Vec<FailingParameter>,
    pub design_point: Option<DesignPoint>,
    pub seconds: f64,
    pub backend: String,
}

/// The plant-parameter row of a standard-normal point over the varying parameters.
pub fn row_of(study: &Study, varying: &[usize], u: &[f64]) -> Vec<f64> {
    let mut row: Vec<f64> = study.dists.iter().map(|d| d.inverse_cdf(0.5)).collect();
    for (k, &j) in varying.iter().enumerate() {
        row[j] = study.dists[j].from_standard_normal(u[k]);
    }
    row
}

/// Run the subset simulation of spec `si` under controller `ci` of `study`.
pub fn run_subset(
    study: &Study,
    si: usize,
    ci: usize,
    backend: &dyn Backend,
    max_batch: usize,
) -> Result<SubsetResult, SimError> {
    let t0 = std::time::Instant::now();
    let spec = &study.specs[si];
    let cfg = spec.subset.map(|s| s.config()).ok_or_else(|| {
        SimError::Invalid(format!("spec[{si}]: not a subset spec (estimate = \"mc\")"))
    })?;
    // Validation refuses `min` and requires `max` on a subset spec.
    let max = match (spec.min, spec.max) {
        (None, Some(m)) => m,
        _ => {
            return Err(SimError::Invalid(format!(
                "spec[{si}]: subset simulation needs an upper bound `max` and no `min`"
            )))
        }
    };
    let c = &study.controllers[ci];
    let varying = study.varying();
    let reference = Arc::new(
        study
            .reference()
            .map_err(|e| SimError::Invalid(e.to_string()))?,
    );
    let max_batch = max_batch.max(1);
    // The chains move the sampled parameters; the measurement noise of every chain state is
    // drawn afresh, keyed by the state's evaluation index: an independence proposal from
    // the noise's prior, whose Metropolis–Hastings ratio is 1, so the chains sample the
    // parameters and the noise jointly given failure, and the estimate is the failure
    // probability over both (not conditional on one noise realization). The multi-tone
    // phases, a load scenario, stay those of sample 0.
    let noise_seed = crate::rng::key(&[TAG_SUBSET_NOISE, study.seed, si as u64]);
    let mut keys: HashMap<Vec<u64>, u32> = HashMap::new();
    let noisy = study.has_noise();
    let mut evaluated: u64 = 0;
    let mut eval = |u: &[Vec<f64>]| -> Result<Vec<f64>, SimError> {
        let mut plants: Vec<PlantSpec> = Vec::with_capacity(u.len());
        for p in u {
            let key = crate::sim::noise::key(noise_seed, evaluated);
            evaluated += 1;
            if noisy {
                keys.insert(p.iter().map(|x| x.to_bits()).collect(), key);
            }
            let plant = study.plant_with_noise_key(0, &row_of(study, &varying, p), key);
            plant.validate("subset sample").map_err(SimError::Invalid)?;
            plants.push(plant);
        }
        let mut y = Vec::with_capacity(plants.len());
        for chunk in plants.chunks(max_batch) {
            let batch = study.batch(c, chunk.to_vec(), reference.clone());
            for m in backend.run(&batch, &|_| {})? {
                y.push(if m.diverged {
                    f64::INFINITY
                } else {
                    m.get(&spec.metric).unwrap_or(f64::INFINITY)
                });
            }
        }
        Ok(y)
    };
    let est: SubsetEstimate =
        subset_simulation(varying.len(), max, &cfg, &mut eval).map_err(|e| match e {
            SubsetError::Config(m) => SimError::Invalid(format!("spec[{si}]: {m}")),
            SubsetError::Eval(e) => e,
        })?;

    // The failure region: each parameter's quantiles among the failing plants vs prior.
    let failing_parameters = varying
        .iter()
        .enumerate()
        .map(|(k, &j)| {
            let d = &study.dists[j];
            let mut xs: Vec<f64> = est
                .failing
                .iter()
                .map(|u| d.from_standard_normal(u[k]))
                .collect();
            xs.sort_by(f64::total_cmp);
            let q = |p: f64| quantile_sorted(&xs, p);
            let failing = match (q(0.05), q(0.5), q(0.95)) {
                (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                _ => None,
            };
            FailingParameter {
                parameter: PARAMS[j].0.to_string(),
                prior: [d.inverse_cdf(0.05), d.inverse_cdf(0.5), d.inverse_cdf(0.95)],
                failing,
                failing_mean_quantile: summarize(&xs).map(|s| d.cdf(s.mean)),
            }
        })
        .collect();

    // The design point, replayed in f64 on the CPU with the noise it was evaluated with.
    let design_point = est.design_point.as_ref().map(|(u, y)| {
        let row = row_of(study, &varying, u);
        let bits: Vec<u64> = u.iter().map(|x| x.to_bits()).collect();
        let key = keys
            .get(&bits)
            .copied()
            .unwrap_or_else(|| crate::sim::noise::key(study.seed, 0));
        let plant = study.plant_with_noise_key(0, &row, key);
        let batch = study.batch(c, vec![plant], reference.clone());
        let (m, _) = run_single::<f64>(&batch, 0, None);
        DesignPoint {
            beta: u.iter().map(|x| x * x).sum::<f64>().sqrt(),
            parameters: varying
                .iter()
                .map(|&j| (PARAMS[j].0.to_string(), row[j]))
                .collect(),
            batch_value: y.is_finite().then_some(*y),
            replay_value: if m.diverged {
                None
            } else {
                m.get(&spec.metric).filter(|v| v.is_finite())
            },
            replay_diverged: m.diverged,
        }
    });
    let plain_mc_equivalent = match est.cov {
        Some(d) if d > 0.0 && est.probability > 0.0 => {
            Some((1.0 - est.probability) / (est.probability * d * d))
        }
        _ => None,
    };
    Ok(SubsetResult {
        spec: spec.label.clone(),
        metric: spec.metric.clone(),
        max,
        controller: c.name.clone(),
        config: cfg,
        parameters: varying.iter().map(|&j| PARAMS[j].0.to_string()).collect(),
        plain_mc_equivalent,
        failing_plants: est.failing.len(),
        failing_parameters,
        design_point,
        seconds: t0.elapsed().as_secs_f64(),
        backend: backend.name(),
        estimate: est,
    })
}

/// Every subset spec of the study under every controller, in (spec, controller) order.
/// `log` gets one line per finished estimate.
pub fn run_all(
    study: &Study,
    backend: &dyn Backend,
    max_batch: usize,
    log: &dyn Fn(&str),
) -> Result<Vec<SubsetResult>, SimError> {
    let mut out = Vec::new();
    for (si, s) in study.specs.iter().enumerate() {
        if s.subset.is_none() {
            continue;
        }
        for ci in 0..study.controllers.len() {
            let r = run_subset(study, si, ci, backend, max_batch)?;
            log(&format!(
                "subset simulation of '{}' under {}: P = {:.3e}, CoV {}, {} runs, {:.1} s",
                r.spec,
                r.controller,
                r.estimate.probability,
                r.estimate.cov.map_or("n/a".into(), |c| format!("{c:.2}")),
                r.estimate.runs,
                r.seconds
            ));
            out.push(r);
        }
    }
    Ok(out)
}
