//! The study file as typed: the serde types of each table (unknown keys rejected),
//! before any check.

use crate::control::NSETS;
use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawStudy {
    pub(super) name: Option<String>,
    pub(super) description: Option<String>,
    pub(super) sim: Spanned<RawSim>,
    pub(super) reference: Option<Spanned<RawPath>>,
    pub(super) model: Option<Spanned<RawModel>>,
    pub(super) plant: Option<BTreeMap<String, Spanned<toml::Value>>>,
    pub(super) controller: Spanned<RawController>,
    pub(super) compare: Option<Vec<Spanned<RawController>>>,
    pub(super) monte_carlo: Option<Spanned<RawMc>>,
    pub(super) spec: Option<Vec<Spanned<RawSpecLine>>>,
    pub(super) report: Option<Spanned<RawReport>>,
    // Variance-based sensitivity (Sobol indices).
    pub(super) sensitivity: Option<Spanned<RawSensitivity>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSim {
    pub(super) horizon: f64,
    pub(super) dt: f64,
    pub(super) mode: Option<String>,
    pub(super) control_rate: Option<f64>,
    pub(super) divergence_error: Option<f64>,
    pub(super) divergence_rate: Option<f64>,
    pub(super) singularity_threshold: Option<f64>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPath {
    pub(super) cx: Option<f64>,
    pub(super) ax: Option<f64>,
    pub(super) wx: Option<f64>,
    pub(super) phx: Option<f64>,
    pub(super) cy: Option<f64>,
    pub(super) ay: Option<f64>,
    pub(super) wy: Option<f64>,
    pub(super) phy: Option<f64>,
    // ---- The user's own paths (see `scenario.rs`).
    pub(super) kind: Option<String>,
    pub(super) points: Option<Vec<Vec<f64>>>,
    pub(super) move_time: Option<toml::Value>,
    pub(super) dwell: Option<toml::Value>,
    pub(super) file: Option<String>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub(super) struct RawModel {
    pub(super) m1: Option<f64>,
    pub(super) m2: Option<f64>,
    pub(super) l1: Option<f64>,
    pub(super) l2: Option<f64>,
    pub(super) s1: Option<f64>,
    pub(super) s2: Option<f64>,
    pub(super) I1: Option<f64>,
    pub(super) I2: Option<f64>,
    pub(super) g: Option<f64>,
    pub(super) gravity: Option<String>,
}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub(super) struct RawController {
    pub(super) name: Option<String>,
    pub(super) kind: Option<String>,
    pub(super) lambda: Option<[f64; 2]>,
    pub(super) A: Option<[f64; 2]>,
    pub(super) K: Option<[f64; 2]>,
    pub(super) centres: Option<[f64; NSETS]>,
    pub(super) sigma: Option<f64>,
    pub(super) theta0: Option<toml::Value>,
    pub(super) eta: Option<f64>,
    pub(super) gamma: Option<f64>,
    pub(super) eps: Option<f64>,
    pub(super) mu0: Option<f64>,
    pub(super) dead_zone: Option<f64>,
    pub(super) leakage: Option<f64>,
    pub(super) mu_max: Option<f64>,
    pub(super) theta_max: Option<f64>,
    // The velocity-estimator settings this controller is built with (replacing the plants').
    pub(super) vel_cutoff: Option<f64>,
    pub(super) vel_bandwidth: Option<f64>,
    pub(super) vel_alpha: Option<f64>,
    pub(super) vel_beta: Option<f64>,
    pub(super) vel_lipschitz: Option<f64>,
    pub(super) velocity: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMc {
    pub(super) samples: Option<i64>,
    pub(super) seed: Option<i64>,
    pub(super) method: Option<String>,
    pub(super) noise_replicates: Option<i64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSpecLine {
    pub(super) metric: String,
    // Either bound or both (a spec with neither is an error).
    pub(super) min: Option<f64>,
    pub(super) max: Option<f64>,
    pub(super) label: Option<String>,
    // The failure probability its user accepts, and the confidence of the verdict.
    pub(super) max_probability: Option<f64>,
    pub(super) confidence: Option<f64>,
    // Subset simulation of this spec's failure probability.
    pub(super) estimate: Option<String>,
    pub(super) p0: Option<f64>,
    pub(super) samples_per_level: Option<i64>,
    pub(super) max_levels: Option<i64>,
    pub(super) seed: Option<i64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawReport {
    pub(super) headline: Option<String>,
    pub(super) worst: Option<i64>,
    pub(super) trace_every: Option<i64>,
}

/// `[sensitivity]` as typed in the study file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSensitivity {
    pub(super) method: Option<String>,
    pub(super) base: Option<i64>,
    pub(super) resamples: Option<i64>,
}
