//! The tune study file: a robustness study (every section of [`Study`]) plus a `[tune]`
//! section, parsed into a validated [`TuneStudy`].
//!
//! The common part is parsed by [`Study::from_toml`] itself: the `[tune]` tables are
//! blanked out of the source line by line (so line numbers in the study's own errors stay
//! those of the file), and the result is checked to be the original document minus `tune`
//! (if a file spells `tune` in a way the line filter does not see, e.g. as dotted keys,
//! the document is re-serialized without it instead). Errors are one [`StudyError`] line
//! naming the field: `line 40: tune.space.A: min 200 must be < max 100`.
//!
//! ```toml
//! [tune]
//! rounds = 3                 # 1 = the Latin hypercube only
//! candidates = 256           # round 1 (Latin hypercube over the space)
//! refine_candidates = 64     # each later round (default candidates / 2)
//! keep = 0.125               # elite fraction that defines the next round's box
//! validation_seed = 9001     # fresh plants, never seen by the search (≠ monte_carlo.seed)
//! validation_samples = 1000  # default: monte_carlo.samples
//! objective = { metric = "task.pos.max", statistic = "p95" }   # mean | p50 | p95 | max | failure
//!
//! [tune.space]               # absent = the base [controller] gain
//! lambda = { min = 5, max = 40, scale = "log" }   # Λ, both joints
//! A = { min = 50, max = 600, scale = "log" }      # A, both joints
//! sigma = 0.02                                    # a number: fixed for every candidate
//!
//! [[tune.constraint]]
//! metric = "tv"
//! statistic = "p95"
//! max = 500
//!
//! [[tune.constraint]]
//! no_diverged = true
//! ```
//!
//! The parsing itself is in `parse`: the study part, and the `[tune]` table part by part.

mod parse;

#[cfg(test)]
mod tests;

use crate::control::GainSpec;
use crate::study::{Study, StudyError};
use serde::Serialize;

/// The searchable gains: (key in `[tune.space]`, what it sets, unit).
///
/// Λ and A are searched as one value applied to both joints (the two joints keep equal
/// gains, as in the paper); `centre_scale` multiplies the base `[controller]` centres;
/// `theta0` is the magnitude of the initial consequents `θ0 · [−1, −½, 0, ½, 1]` (both
/// joints).
pub const DIMS: &[(&str, &str, &str)] = &[
    ("lambda", "Λ, both joints", "1/s"),
    ("A", "A, both joints", "N·m·s/rad"),
    ("gamma", "robust adaptation rate γ", ""),
    ("eps", "robust boundary ε", ""),
    ("eta", "fuzzy adaptation rate η", ""),
    ("mu0", "initial robust estimate μ̂(0)", ""),
    ("centre_scale", "factor on the base fuzzy centres", ""),
    ("sigma", "fuzzy set width σ", "rad/s"),
    (
        "theta0",
        "initial consequent magnitude: θ0·[−1, −½, 0, ½, 1]",
        "N·m",
    ),
    ("K", "switching gain K of smc-fixed, both joints", "N·m"),
    ("dead_zone", "adaptation dead zone s₀ on ‖s‖", "rad/s"),
    ("leakage", "σ-modification leakage σ", "1/s"),
    ("mu_max", "projection bound of μ̂", ""),
    ("theta_max", "projection bound of |θ|", "N·m"),
    (
        "vel_cutoff",
        "velocity low-pass cut-off of every plant (plant.velocity = \"difference\")",
        "Hz",
    ),
];

/// Whether the law `kind` uses the gain of dimension `name` (a searched gain the law
/// ignores would spend the search on nothing).
pub fn law_uses(kind: crate::control::ControllerKind, name: &str) -> bool {
    match name {
        "lambda" | "A" | "vel_cutoff" => true,
        "K" => kind == crate::control::ControllerKind::SmcFixed,
        "gamma" | "eps" | "mu0" | "mu_max" => kind.uses_robust(),
        _ => kind.uses_fuzzy(),
    }
}

/// The antisymmetric pattern of the initial consequents NM..PM.
pub const THETA_PATTERN: [f64; 5] = [-1.0, -0.5, 0.0, 0.5, 1.0];

/// How a range is sampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    Linear,
    Log,
}

/// One searchable gain: fixed, or a range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Axis {
    Fixed { value: f64 },
    Range { min: f64, max: f64, scale: Scale },
}

impl Axis {
    /// Where `v` lies in a range, in `[0, 1]` on the axis' own scale (`None` for a fixed
    /// axis).
    pub fn unit_of(&self, v: f64) -> Option<f64> {
        match *self {
            Axis::Fixed { .. } => None,
            Axis::Range { min, max, scale } => Some(match scale {
                Scale::Linear => (v - min) / (max - min),
                Scale::Log => (v.ln() - min.ln()) / (max.ln() - min.ln()),
            }),
        }
    }

    /// The value at `u ∈ [0, 1]` (a fixed axis ignores `u`).
    pub fn at(&self, u: f64) -> f64 {
        match *self {
            Axis::Fixed { value } => value,
            Axis::Range { min, max, scale } => {
                let u = u.clamp(0.0, 1.0);
                match scale {
                    Scale::Linear => min + u * (max - min),
                    Scale::Log => (min.ln() + u * (max.ln() - min.ln())).exp().clamp(min, max),
                }
            }
        }
    }

    /// The unit coordinate of `x` (inverse of [`Axis::at`]; 0 for a fixed axis).
    pub fn unit(&self, x: f64) -> f64 {
        match *self {
            Axis::Fixed { .. } => 0.0,
            Axis::Range { min, max, scale } => match scale {
                Scale::Linear => (x - min) / (max - min),
                Scale::Log => (x.ln() - min.ln()) / (max.ln() - min.ln()),
            },
        }
    }

    pub fn is_range(&self) -> bool {
        matches!(self, Axis::Range { .. })
    }
}

/// One entry of the search space.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Dim {
    pub name: &'static str,
    pub axis: Axis,
}

/// The search space: the entries of `[tune.space]` in [`DIMS`] order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Space {
    pub dims: Vec<Dim>,
}

/// How close to a search bound, as a fraction of the range on its scale, a winner gets a
/// warning that the optimum may lie beyond the bound.
pub const EDGE: f64 = 0.02;

impl Space {
    /// The searched dimensions in which the point `x` lies within [`EDGE`] of a bound, each
    /// as a warning that names the dimension and the bound.
    pub fn edge_warnings(&self, x: &[f64]) -> Vec<String> {
        self.dims
            .iter()
            .zip(x)
            .filter_map(|(d, &v)| {
                let u = d.axis.unit_of(v)?;
                let Axis::Range { min, max, .. } = d.axis else {
                    return None;
                };
                let (side, bound) = if u <= EDGE {
                    ("min", min)
                } else if u >= 1.0 - EDGE {
                    ("max", max)
                } else {
                    return None;
                };
                Some(format!(
                    "the winner's {} = {v:.4} lies within {:.0} % of the search bound {side} = {bound}: the optimum may lie beyond it; widen tune.space.{}",
                    d.name,
                    EDGE * 100.0,
                    d.name
                ))
            })
            .collect()
    }

    /// The velocity low-pass cut-off of a candidate at `x`, Hz, when the space holds one (it
    /// then replaces every plant's `vel_cutoff`).
    pub fn vel_cutoff(&self, x: &[f64]) -> Option<f64> {
        self.dims
            .iter()
            .zip(x)
            .find(|(d, _)| d.name == "vel_cutoff")
            .map(|(_, &v)| v)
    }

    /// Indices of the searched (range) dimensions.
    pub fn searched(&self) -> Vec<usize> {
        (0..self.dims.len())
            .filter(|&d| self.dims[d].axis.is_range())
            .collect()
    }

    /// The gains of a candidate: `x[d]` is the value of `dims[d]`; unset gains stay `base`.
    pub fn gains(&self, base: &GainSpec, x: &[f64]) -> GainSpec {
        let mut g = *base;
        for (dim, &v) in self.dims.iter().zip(x) {
            match dim.name {
                "lambda" => g.lambda = [v, v],
                "A" => g.a = [v, v],
                "gamma" => g.gamma = v,
                "eps" => g.eps = v,
                "eta" => g.eta = v,
                "mu0" => g.mu0 = v,
                "centre_scale" => g.centres = base.centres.map(|c| c * v),
                "sigma" => g.sigma = v,
                "theta0" => g.theta0 = [THETA_PATTERN.map(|p| p * v); 2],
                "K" => g.k = [v, v],
                "dead_zone" => g.dead_zone = v,
                "leakage" => g.leakage = v,
                "mu_max" => g.mu_max = v,
                "theta_max" => g.theta_max = v,
                // Not a gain: the plants' sensor setting ([`Space::vel_cutoff`]).
                "vel_cutoff" => {}
                other => unreachable!("unknown dimension {other}"),
            }
        }
        g
    }

    /// The base gains' value of every dimension (`centre_scale` = 1; `theta0` = the
    /// largest |θ0| of the base consequents).
    pub fn base_point(&self, base: &GainSpec) -> Vec<f64> {
        self.dims
            .iter()
            .map(|d| match d.name {
                "lambda" => base.lambda[0],
                "A" => base.a[0],
                "gamma" => base.gamma,
                "eps" => base.eps,
                "eta" => base.eta,
                "mu0" => base.mu0,
                "centre_scale" => 1.0,
                "sigma" => base.sigma,
                "theta0" => base
                    .theta0
                    .iter()
                    .flatten()
                    .fold(0.0f64, |m, x| m.max(x.abs())),
                "K" => base.k[0],
                "dead_zone" => base.dead_zone,
                "leakage" => base.leakage,
                "mu_max" => base.mu_max,
                "theta_max" => base.theta_max,
                _ => f64::NAN,
            })
            .collect()
    }
}

/// The statistic of a metric over the plants. A diverged plant counts as +∞ for every
/// metric (so a diverged plant can never make a statistic look better) and as a failure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Statistic {
    Mean,
    P50,
    P95,
    Max,
    /// Fraction of plants with `metric > threshold` or diverged.
    Failure,
}

impl Statistic {
    pub fn name(&self) -> &'static str {
        match self {
            Statistic::Mean => "mean",
            Statistic::P50 => "p50",
            Statistic::P95 => "p95",
            Statistic::Max => "max",
            Statistic::Failure => "failure",
        }
    }
}

/// A metric reduced by a statistic.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Criterion {
    pub metric: String,
    pub statistic: Statistic,
    /// The spec threshold of a `failure` statistic.
    pub threshold: Option<f64>,
}

impl Criterion {
    pub fn label(&self) -> String {
        match (self.statistic, self.threshold) {
            (Statistic::Failure, Some(t)) => format!("P({} > {t})", self.metric),
            _ => format!("{}({})", self.statistic.name(), self.metric),
        }
    }
}

/// A constraint a candidate must meet on the search plants.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Constraint {
    /// `criterion ≤ max`.
    Max { criterion: Criterion, max: f64 },
    /// No search plant may diverge.
    NoDiverged,
}

impl Constraint {
    pub fn label(&self) -> String {
        match self {
            Constraint::Max { criterion, max } => format!("{} ≤ {max}", criterion.label()),
            Constraint::NoDiverged => "no plant diverged".into(),
        }
    }
}

/// The validated `[tune]` section.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneSettings {
    pub space: Space,
    pub objective: Criterion,
    pub constraints: Vec<Constraint>,
    pub rounds: usize,
    pub candidates: usize,
    pub refine_candidates: usize,
    pub keep: f64,
    pub validation_seed: u64,
    pub validation_samples: usize,
}

/// A tune study: the robustness study the candidates run on, and how to search.
#[derive(Debug, Clone)]
pub struct TuneStudy {
    /// The base study (its `[controller]` is the base gains, the paper's by default).
    pub study: Study,
    pub tune: TuneSettings,
    /// The study document without `[tune]`, for writing `tuned.toml`.
    pub base_doc: toml::Table,
}

/// Largest number of (candidate, plant) runs in one round.
pub const MAX_ROUND_RUNS: usize = 20_000_000;

impl TuneStudy {
    /// Parse and validate a tune study from its TOML text.
    pub fn from_toml(src: &str) -> Result<TuneStudy, StudyError> {
        TuneStudy::from_toml_in(src, None)
    }

    /// [`TuneStudy::from_toml`] for a file in `dir` (a waypoint file is read relative to it).
    pub fn from_toml_in(src: &str, dir: Option<&std::path::Path>) -> Result<TuneStudy, StudyError> {
        let (study, doc, raw, tune_line) = parse::study_part(src, dir)?;
        let parse::RawTune {
            space,
            objective,
            constraint,
            rounds,
            candidates,
            refine_candidates,
            keep,
            validation_seed,
            validation_samples,
        } = raw;
        let space = parse::space(src, &study, space, tune_line)?;
        let objective = parse::objective(src, &study, objective, tune_line)?;
        let constraints = parse::constraints(src, &study, constraint)?;
        let (rounds, candidates, refine_candidates, keep) = parse::budget(
            &study,
            rounds,
            candidates,
            refine_candidates,
            keep,
            tune_line,
        )?;
        let (vseed, validation_samples) =
            parse::validation(&study, validation_seed, validation_samples, tune_line)?;

        Ok(TuneStudy {
            study,
            tune: TuneSettings {
                space,
                objective,
                constraints,
                rounds,
                candidates,
                refine_candidates,
                keep,
                validation_seed: vseed,
                validation_samples,
            },
            base_doc: doc,
        })
    }

    /// Read, parse and validate a tune study file; errors carry the file name.
    pub fn from_file(path: &std::path::Path) -> Result<TuneStudy, String> {
        let src = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        TuneStudy::from_toml_in(&src, path.parent()).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The base study with `gains` in `[controller]` (named `name`) and no `[tune]`: a
    /// ready-to-run study file. Comments of the original are not kept.
    pub fn study_toml_with(
        &self,
        name: &str,
        gains: &GainSpec,
        vel_cutoff: Option<f64>,
        header: &str,
    ) -> String {
        use toml::Value;
        let mut doc = self.base_doc.clone();
        if let (Some(v), Some(Value::Table(plant))) = (vel_cutoff, doc.get_mut("plant")) {
            plant.insert("vel_cutoff".into(), Value::Float(v));
        }
        let mut ctrl = match doc.remove("controller") {
            Some(Value::Table(t)) => t,
            _ => toml::Table::new(),
        };
        let f = Value::Float;
        let arr = |xs: &[f64]| Value::Array(xs.iter().map(|&x| f(x)).collect());
        ctrl.insert("name".into(), Value::String(name.into()));
        ctrl.insert(
            "kind".into(),
            Value::String(self.study.controllers[0].kind.name().into()),
        );
        ctrl.insert("lambda".into(), arr(&gains.lambda));
        ctrl.insert("A".into(), arr(&gains.a));
        ctrl.insert("K".into(), arr(&gains.k));
        ctrl.insert("centres".into(), arr(&gains.centres));
        ctrl.insert("sigma".into(), f(gains.sigma));
        ctrl.insert(
            "theta0".into(),
            Value::Array(vec![arr(&gains.theta0[0]), arr(&gains.theta0[1])]),
        );
        ctrl.insert("eta".into(), f(gains.eta));
        ctrl.insert("gamma".into(), f(gains.gamma));
        ctrl.insert("eps".into(), f(gains.eps));
        ctrl.insert("mu0".into(), f(gains.mu0));
        // The adaptation options: set ones written, unset ones left out (or removed).
        for (k, v) in gains.adaptation_options() {
            if v != 0.0 {
                ctrl.insert(k.into(), f(v));
            } else {
                ctrl.remove(k);
            }
        }
        doc.insert("controller".into(), Value::Table(ctrl));
        let body = toml::to_string(&doc).unwrap_or_default();
        let mut s = String::new();
        for l in header.lines() {
            s.push_str("# ");
            s.push_str(l);
            s.push('\n');
        }
        s.push('\n');
        s.push_str(&body);
        s
    }
}
