//! The study file: TOML as typed (`raw`, serde, unknown keys rejected) and the
//! validated [`Study`] built from it, which cannot hold an invalid value.
//!
//! Every error is one line that names the field and, where the file has it, the line:
//! `study.toml:12: plant.m1: must be a finite number > 0 (got -0.8)`.
//!
//! Layout (see `studies/paper-nominal.toml` for every field, commented):
//! `[sim]` horizon, step, controller mode; `[reference]` the task-space path; `[model]`
//! what the controller believes (Table 2 by default); `[plant]` the real robots: each
//! perturbable parameter a number or a distribution (unset = the model's value, or the
//! paper's disturbance and no friction); `[controller]` the law and its gains;
//! `[[compare]]` variants of the controller run on the same plants; `[monte_carlo]`
//! sample count, seed, method; `[[spec]]` thresholds that define a failure; `[report]`;
//! `[sensitivity]` the Saltelli design of a Sobol-index study.
//!
//! This module holds the validated types and what a study computes from them (plants,
//! batches, the sample matrix); `raw` the serde types as typed; `validate` the checks
//! of each table, in the order the first error of a bad file is reported
//! ([`Study::from_toml`]); `resolved` the resolved TOML writer
//! ([`Study::resolved_toml`]).

mod raw;
mod resolved;
mod validate;
mod warnings;

use super::dist::Dist;
use super::sample::{sample_matrix, Method};
use super::sensitivity::SobolSpec;
use super::sobol::count_warning;
use crate::control::{ControllerKind, GainSpec};
use crate::model::digital::{DigitalSpec, VelocityEstimate, MAX_DELAY};
use crate::model::kinematics::{CosinePath, Geometry, Reference, Trajectory};
use crate::model::{ArmParams, Gravity, Loads, PlantSpec, ToneSpec, MAX_TONES};
use crate::sim::stability::{check_step, fast_mode, StepCheck};
use crate::sim::{Batch, Bounds, ControllerSpec, Mode};
use crate::stats::subset::SubsetConfig;
use std::sync::Arc;

/// A study-file error: one line naming the field (and the line of the file when known).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{field}: {message}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
pub struct StudyError {
    pub line: Option<usize>,
    pub field: String,
    pub message: String,
}

impl StudyError {
    fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        StudyError {
            line: None,
            field: field.into(),
            message: message.into(),
        }
    }
    fn at(mut self, line: Option<usize>) -> Self {
        if self.line.is_none() {
            self.line = line;
        }
        self
    }
}

/// The perturbable plant parameters, in the fixed column order of the sample matrix.
/// (name, what it is, unit)
pub const PARAMS: &[(&str, &str, &str)] = &[
    ("m1", "link 1 mass", "kg"),
    ("m2", "link 2 mass", "kg"),
    ("s1", "link 1 joint-to-COM distance", "m"),
    ("s2", "link 2 joint-to-COM distance", "m"),
    ("I1", "link 1 inertia about its COM", "kg·m²"),
    ("I2", "link 2 inertia about its COM", "kg·m²"),
    ("payload", "tip payload", "kg"),
    ("viscous1", "joint 1 viscous friction", "N·m·s/rad"),
    ("viscous2", "joint 2 viscous friction", "N·m·s/rad"),
    ("coulomb1", "joint 1 Coulomb friction", "N·m"),
    ("coulomb2", "joint 2 Coulomb friction", "N·m"),
    ("dist_amp1", "joint 1 disturbance amplitude", "N·m"),
    ("dist_amp2", "joint 2 disturbance amplitude", "N·m"),
    ("dist_freq1", "joint 1 disturbance frequency", "Hz"),
    ("dist_freq2", "joint 2 disturbance frequency", "Hz"),
    ("dist_phase1", "joint 1 disturbance phase", "cycles"),
    ("dist_phase2", "joint 2 disturbance phase", "cycles"),
    ("e0_1", "joint 1 initial offset", "rad"),
    ("e0_2", "joint 2 initial offset", "rad"),
    // --- The digital implementation (model/digital.rs); 0 = off.
    ("tau_max1", "joint 1 torque limit (0: none)", "N·m"),
    ("tau_max2", "joint 2 torque limit (0: none)", "N·m"),
    (
        "rate_max1",
        "joint 1 torque rate limit (0: none; sampled)",
        "N·m/s",
    ),
    (
        "rate_max2",
        "joint 2 torque rate limit (0: none; sampled)",
        "N·m/s",
    ),
    (
        "counts1",
        "joint 1 encoder counts per revolution (0: exact; sampled)",
        "counts",
    ),
    (
        "counts2",
        "joint 2 encoder counts per revolution (0: exact; sampled)",
        "counts",
    ),
    ("noise_q1", "joint 1 position noise σ (sampled)", "rad"),
    ("noise_q2", "joint 2 position noise σ (sampled)", "rad"),
    (
        "noise_qd1",
        "joint 1 velocity noise σ (sampled, velocity = exact)",
        "rad/s",
    ),
    (
        "noise_qd2",
        "joint 2 velocity noise σ (sampled, velocity = exact)",
        "rad/s",
    ),
    (
        "vel_cutoff",
        "velocity low-pass cut-off (0: none; velocity = difference)",
        "Hz",
    ),
    (
        "delay",
        "computation delay (rounded; sampled)",
        "control periods",
    ),
    // ---- Loads (model/loads.rs).
    ("bias1", "joint 1 constant load", "N·m"),
    ("bias2", "joint 2 constant load", "N·m"),
    ("step_load1", "joint 1 step load", "N·m"),
    ("step_load2", "joint 2 step load", "N·m"),
    ("step_time", "step load switch-on time", "s"),
    ("payload_carried", "payload carried from pick to drop", "kg"),
    ("pick_time", "payload pick-up time", "s"),
    ("drop_time", "payload drop time", "s"),
    ("tone_rms1", "joint 1 multi-tone load RMS", "N·m"),
    ("tone_rms2", "joint 2 multi-tone load RMS", "N·m"),
    // ---- The velocity trackers (model/digital.rs); last, so the columns before keep their
    // sample streams, and left out of the resolved study while unset.
    (
        "vel_bandwidth",
        "velocity tracker bandwidth (velocity = alpha-beta, observer)",
        "Hz",
    ),
    (
        "vel_alpha",
        "alpha-beta position gain α (velocity = alpha-beta)",
        "1",
    ),
    (
        "vel_beta",
        "alpha-beta velocity gain β (0: the Kalman β of α)",
        "1",
    ),
    (
        "vel_lipschitz",
        "Levant differentiator's bound on |q̈| (velocity = levant)",
        "rad/s²",
    ),
    // ---- The real robot's link lengths (a calibration error: its dynamics and the true
    // tip); the controller keeps the [model]'s. Last, for the same reason as the trackers;
    // left out of the resolved study while at the model's value.
    ("l1", "link 1 length of the real robot", "m"),
    ("l2", "link 2 length of the real robot", "m"),
];

/// The entries of [`PARAMS`] that the resolved study writes only when set (added after
/// studies were fingerprinted: a study without them keeps its fingerprint).
pub const OPTIONAL_PARAMS: &[&str] = &[
    "vel_bandwidth",
    "vel_alpha",
    "vel_beta",
    "vel_lipschitz",
    "l1",
    "l2",
];

/// Simulation settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SimSettings {
    pub horizon: f64,
    pub dt: f64,
    pub steps: u64,
    pub mode: Mode,
    /// Control rate of the digital controller, Hz (sampled mode).
    pub control_rate: Option<f64>,
    pub bounds: Bounds,
    pub singularity_threshold: f64,
}

/// One controller of the study.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NamedController {
    pub name: String,
    pub kind: ControllerKind,
    pub gains: GainSpec,
    /// The velocity-estimator settings this controller is built with, `(name, value)`: each
    /// replaces every plant's for this controller's runs (`[[compare]] vel_bandwidth = …`,
    /// so two designs tuned with their own estimator run on the same plants and noise).
    pub sensor: Vec<(&'static str, f64)>,
}

/// The confidence of a spec's verdict unless `[[spec]] confidence` says otherwise.
pub const DEFAULT_CONFIDENCE: f64 = 0.95;

/// A failure threshold on a metric: the plant fails when `metric > max` (or diverges).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SpecLine {
    pub metric: String,
    /// Lower bound: the spec passes when `metric ≥ min`; `None` = unbounded below.
    pub min: Option<f64>,
    /// Upper bound: the spec passes when `metric ≤ max`; `None` = unbounded above. At least
    /// one of `min`/`max` is set, and `min ≤ max` when both are.
    pub max: Option<f64>,
    pub label: String,
    /// The failure probability its user accepts: the verdict is PASS when the interval of
    /// P(fail) at `confidence` lies at or below it (`stats::verdict`); `None`: no verdict.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_probability: Option<f64>,
    /// The two-sided confidence of the verdict's interval (default 0.95).
    pub confidence: f64,
    /// `estimate = "subset"`: also estimate this spec's failure probability by subset
    /// simulation (`stats::subset`, driven by `mc::subset`) with these settings.
    pub subset: Option<SubsetSpec>,
}

impl SpecLine {
    /// Whether a plant with this metric value fails the spec: `None` (a diverged
    /// plant, or no value) and NaN fail every spec; otherwise below `min` or above `max`.
    pub fn fails(&self, v: Option<f64>) -> bool {
        match v {
            Some(x) if !x.is_nan() => {
                self.min.is_some_and(|m| x < m) || self.max.is_some_and(|m| x > m)
            }
            _ => true,
        }
    }

    /// How far `x` lies past the spec's bounds, relative to each bound: the larger
    /// of `(x − max)/|max|` and `(min − x)/|min|` over the bounds that exist (a bound of 0
    /// counts in absolute terms). Positive exactly when [`SpecLine::fails`] for a finite
    /// `x`; negative inside the bounds (its margin). The worst plant of a spec is the one
    /// with the largest excess: the largest value for `max`, the smallest for `min`.
    pub fn excess(&self, x: f64) -> f64 {
        let rel = |d: f64, b: f64| if b == 0.0 { d } else { d / b.abs() };
        let over = self.max.map(|b| rel(x - b, b));
        let under = self.min.map(|b| rel(b - x, b));
        match (over, under) {
            (Some(a), Some(b)) => a.max(b),
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => f64::NAN,
        }
    }
}

/// The subset-simulation settings of a `[[spec]] … estimate = "subset"` line (validated;
/// `mc::subset` hands them to the estimator as a `stats::subset::SubsetConfig`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SubsetSpec {
    /// Conditional probability of each intermediate level, in `(0, 0.5]`.
    pub p0: f64,
    /// Samples per level `N` (`N·p0` must be a whole number ≥ 1 of chains).
    pub samples_per_level: usize,
    /// Most levels (level 0 included) before giving up.
    pub max_levels: usize,
    pub seed: u64,
}

impl SubsetSpec {
    /// The estimator's plain configuration. The study checks its settings with the
    /// estimator's own rule ([`SubsetConfig::validate`]) when it is read, so that a bad
    /// `[[spec]]` fails there, naming its field.
    pub fn config(&self) -> SubsetConfig {
        SubsetConfig {
            p0: self.p0,
            samples_per_level: self.samples_per_level,
            max_levels: self.max_levels,
            seed: self.seed,
        }
    }
}

/// The validated study.
#[derive(Debug, Clone)]
pub struct Study {
    pub name: String,
    pub description: String,
    pub sim: SimSettings,
    /// The cosine family's parameters (what `trajectory` is when `[reference] kind` is
    /// `"cosine"`, the default; the paper's values otherwise).
    pub path: CosinePath,
    /// What the controller believes.
    pub model: ArmParams,
    /// One distribution per entry of [`PARAMS`].
    pub dists: Vec<Dist>,
    pub coulomb_vs: f64,
    pub plant_gravity: Gravity,
    /// The controller's velocity source (`plant.velocity`).
    pub velocity: VelocityEstimate,
    pub controllers: Vec<NamedController>,
    pub samples: usize,
    pub seed: u64,
    pub method: Method,
    /// Noise realizations per plant (`[monte_carlo] noise_replicates`, ≥ 1): each plant runs
    /// this many times, with the same parameters and independent measurement-noise streams.
    pub replicates: usize,
    pub specs: Vec<SpecLine>,
    pub headline: String,
    pub worst: usize,
    pub trace_every: u64,
    // ---- Scenarios.
    /// The path the reference follows (`Trajectory::Cosine(path)` by default).
    pub trajectory: Trajectory,
    /// The multi-tone load's spectrum (`[plant] tones`), if any.
    pub tones: Option<ToneSpec>,
    /// `[sensitivity] method = "sobol"`: the run is the Saltelli design.
    pub sensitivity: Option<SobolSpec>,
}

/// Largest number of RK4 steps a study may ask for (the shared reference table holds
/// `2·steps + 1` samples).
pub const MAX_STEPS: u64 = 20_000_000;
/// Largest sample count (and largest number of runs per controller, samples × replicates).
pub const MAX_SAMPLES: usize = 10_000_000;
/// Largest `noise_replicates`.
pub const MAX_REPLICATES: usize = 1024;

impl Study {
    /// The step check for one controller on one arm (warnings are for the caller to show).
    pub fn step_check(&self, c: &NamedController, arm: &ArmParams) -> StepCheck {
        let fm = fast_mode(c.kind, &c.gains, arm);
        let period = match self.sim.mode {
            Mode::Continuous => None,
            Mode::Sampled { every } => Some(every as f64 * self.sim.dt),
        };
        check_step(&fm, self.sim.dt, period, "sim.dt")
    }

    /// The same study at half the step (and the same control rate), for step-size checks.
    pub fn halved_step(&self) -> Study {
        let mut s = self.clone();
        s.sim.dt *= 0.5;
        s.sim.steps *= 2;
        if let Mode::Sampled { every } = s.sim.mode {
            s.sim.mode = Mode::Sampled { every: every * 2 };
        }
        s
    }

    /// The link lengths the reference and the task-space errors use.
    pub fn geometry(&self) -> Geometry {
        Geometry {
            l1: self.model.l1,
            l2: self.model.l2,
        }
    }

    /// The shared joint reference at every half step.
    pub fn reference(&self) -> Result<Reference, crate::model::kinematics::KinematicsError> {
        Reference::build(
            &self.geometry(),
            &self.trajectory,
            self.sim.dt,
            self.sim.steps,
            self.sim.singularity_threshold,
        )
    }

    /// The sample matrix (row = sample, column = [`PARAMS`]) for `n` samples.
    pub fn sample_matrix(&self, n: usize) -> Vec<Vec<f64>> {
        // A [sensitivity] study's rows are (a prefix of) its Saltelli design.
        if let Some(sp) = &self.sensitivity {
            return sp.design(&self.dists, n, self.seed);
        }
        sample_matrix(&self.dists, n, self.seed, self.method)
    }

    /// The plant of sample `i` (its global index: the multi-tone phases are a function of
    /// the seed and `i`) from its row of the sample matrix, with the noise streams of its
    /// replicate 0.
    pub fn plant(&self, i: usize, row: &[f64]) -> PlantSpec {
        let key = crate::sim::noise::key(self.seed, i as u64);
        self.plant_with_noise_key(i, row, key)
    }

    /// The plants of sample `i`'s runs, one per noise replicate (`[monte_carlo]
    /// noise_replicates`): the same plant, each with its own measurement-noise key
    /// ([`crate::sim::noise::replicate_key`]; replicate 0's is [`Self::plant`]'s).
    pub fn run_plants(&self, i: usize, row: &[f64]) -> Vec<PlantSpec> {
        let p = self.plant(i, row);
        (0..self.replicates.max(1))
            .map(|r| {
                let mut q = p;
                q.digital.noise_key =
                    crate::sim::noise::replicate_key(self.seed, i as u64, r as u64);
                q
            })
            .collect()
    }

    /// The plant of sample `i` from its row, with the measurement-noise key `noise_key`
    /// (subset simulation keys each chain state's noise by the state).
    pub fn plant_with_noise_key(&self, i: usize, row: &[f64], noise_key: u32) -> PlantSpec {
        let v = |name: &str| {
            row[PARAMS
                .iter()
                .position(|p| p.0 == name)
                .expect("known param")]
        };
        PlantSpec {
            arm: ArmParams {
                m1: v("m1"),
                m2: v("m2"),
                l1: v("l1"),
                l2: v("l2"),
                s1: v("s1"),
                s2: v("s2"),
                i1: v("I1"),
                i2: v("I2"),
                g: self.model.g,
                payload: v("payload"),
                gravity: self.plant_gravity,
            },
            viscous: [v("viscous1"), v("viscous2")],
            coulomb: [v("coulomb1"), v("coulomb2")],
            coulomb_vs: self.coulomb_vs,
            dist_amp: [v("dist_amp1"), v("dist_amp2")],
            dist_freq: [v("dist_freq1"), v("dist_freq2")],
            dist_phase: [v("dist_phase1"), v("dist_phase2")],
            e0: [v("e0_1"), v("e0_2")],
            ed0: [0.0, 0.0],
            digital: DigitalSpec {
                tau_max: [v("tau_max1"), v("tau_max2")],
                rate_max: [v("rate_max1"), v("rate_max2")],
                counts: [v("counts1"), v("counts2")],
                noise_q: [v("noise_q1"), v("noise_q2")],
                noise_qd: [v("noise_qd1"), v("noise_qd2")],
                velocity: self.velocity,
                vel_cutoff: v("vel_cutoff"),
                vel_bandwidth: v("vel_bandwidth"),
                vel_alpha: v("vel_alpha"),
                vel_beta: v("vel_beta"),
                vel_lipschitz: v("vel_lipschitz"),
                delay: v("delay").round().clamp(0.0, MAX_DELAY as f64) as u32,
                noise_key,
            },
            loads: Loads {
                bias: [v("bias1"), v("bias2")],
                step_load: [v("step_load1"), v("step_load2")],
                step_time: v("step_time"),
                carried: v("payload_carried"),
                pick_time: v("pick_time"),
                drop_time: v("drop_time"),
                tone_rms: [v("tone_rms1"), v("tone_rms2")],
                tones: self.tones,
                tone_phase: match self.tones {
                    None => [[0.0; MAX_TONES]; 2],
                    Some(t) => std::array::from_fn(|j| {
                        std::array::from_fn(|k| {
                            if k < t.count {
                                super::sample::tone_phase(self.seed, i, j, k)
                            } else {
                                0.0
                            }
                        })
                    }),
                },
            },
        }
    }

    /// The nominal plant: every distribution at its fixed value or median-ish centre
    /// (the inverse CDF at 1/2), with the multi-tone phases of sample 0.
    pub fn nominal_plant(&self) -> PlantSpec {
        let row: Vec<f64> = self.dists.iter().map(|d| d.inverse_cdf(0.5)).collect();
        self.plant(0, &row)
    }

    /// Indices of the parameters that actually vary.
    pub fn varying(&self) -> Vec<usize> {
        (0..PARAMS.len())
            .filter(|&j| !self.dists[j].is_fixed())
            .collect()
    }

    /// A batch of the given plants under controller `c` (one gain set for all).
    pub fn batch(
        &self,
        c: &NamedController,
        plants: Vec<PlantSpec>,
        reference: Arc<Reference>,
    ) -> Batch {
        let mut plants = plants;
        for p in &mut plants {
            for &(name, v) in &c.sensor {
                p.digital.set(name, v);
            }
            if c.sensor.iter().any(|s| s.0 == "velocity") {
                p.digital.clear_unread();
            }
        }
        Batch {
            kind: c.kind,
            mode: self.sim.mode,
            dt: self.sim.dt,
            steps: self.sim.steps,
            geometry: self.geometry(),
            reference,
            plants,
            controllers: vec![ControllerSpec {
                gains: c.gains,
                model: self.model,
            }],
            bounds: self.sim.bounds,
        }
    }
}

/// The sampling warning of a study run with `n` samples, if any (a Sobol design or sample
/// whose point count is not a power of two).
pub fn sampling_warning(study: &Study, n: usize) -> Option<String> {
    match &study.sensitivity {
        Some(sp) => sp.warning(),
        None if study.method == Method::Sobol => count_warning("monte_carlo.samples", n),
        None => None,
    }
}
