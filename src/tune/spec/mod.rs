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
//! optimizer = "lhs"          # "lhs" (elite-box refinement) | "cmaes" (CMA-ES generations)
//! rounds = 3                 # 1 = the Latin hypercube only
//! candidates = 256           # round 1 (Latin hypercube over the space)
//! refine_candidates = 64     # each later round (default candidates / 2); CMA-ES's λ
//! keep = 0.125               # elite fraction that defines the next round's box (lhs)
//! validation_seed = 9001     # fresh plants, never seen by the search (≠ monte_carlo.seed)
//! validation_samples = 1000  # default: monte_carlo.samples
//! objective = { metric = "task.pos.max", statistic = "p95" }   # mean | p50 | p95 | max | failure
//!
//! [tune.space]               # absent = the base [controller] gain
//! lambda = { min = 5, max = 40, scale = "log" }   # Λ, both joints
//! A = { min = 50, max = 600, scale = "log" }      # A, both joints
//! sigma = 0.02                                    # a number: fixed for every candidate
//! control_rate = [2000, 5000, 10000]              # sampled mode: rates that divide 1/dt, Hz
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

mod edit;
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
        "velocity",
        "velocity estimate of every plant: a list of plant.velocity names to choose from",
        "",
    ),
    (
        "vel_cutoff",
        "velocity low-pass cut-off of every plant (plant.velocity = \"difference\")",
        "Hz",
    ),
    (
        "vel_bandwidth",
        "velocity tracker bandwidth of every plant (plant.velocity = \"alpha-beta\" or \"observer\")",
        "Hz",
    ),
    (
        "vel_lipschitz",
        "Levant differentiator's L of every plant (plant.velocity = \"levant\")",
        "rad/s²",
    ),
    (
        "control_rate",
        "control rate of the digital controller (sim.mode = \"sampled\"): a list of rates, or { min, max } for every rate between that divides the plant rate 1/dt",
        "Hz",
    ),
];

/// The dimension that chooses the digital controller's rate ([`Space::control_rate`]): not a
/// gain and not a plant setting, it sets the period of the candidate's batch.
pub const RATE_DIM: &str = "control_rate";

/// The dimensions that are not gains but the plants' velocity-estimator settings
/// (`model::digital::DigitalSpec::set`): a candidate's value replaces every plant's.
pub const SENSOR_DIMS: &[&str] = &["velocity", "vel_cutoff", "vel_bandwidth", "vel_lipschitz"];

/// A rate in Hz for a reader: up to three decimals, without trailing zeros (10000, 3333.333).
pub fn hz(x: f64) -> String {
    let s = format!("{x:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A candidate's velocity-estimator settings, `(name, value)` (empty: the plants' own).
pub type Sensor = Vec<(&'static str, f64)>;

/// Whether the law `kind` uses the gain of dimension `name` (a searched gain the law
/// ignores would spend the search on nothing).
pub fn law_uses(kind: crate::control::ControllerKind, name: &str) -> bool {
    match name {
        "lambda" | "A" => true,
        n if SENSOR_DIMS.contains(&n) || n == RATE_DIM => true,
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
    Fixed {
        value: f64,
    },
    Range {
        min: f64,
        max: f64,
        scale: Scale,
    },
    /// One of `count` options (`Space::velocity`): the value is the option's index, the unit
    /// interval cut into `count` equal parts.
    Choice {
        count: usize,
    },
}

impl Axis {
    /// Where `v` lies in a range, in `[0, 1]` on the axis' own scale (`None` for a fixed
    /// axis).
    pub fn unit_of(&self, v: f64) -> Option<f64> {
        match *self {
            Axis::Fixed { .. } | Axis::Choice { .. } => None,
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
            Axis::Choice { count } => {
                ((u.clamp(0.0, 1.0) * count as f64).floor()).min(count as f64 - 1.0)
            }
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
            Axis::Choice { count } => (x + 0.5) / count as f64,
            Axis::Range { min, max, scale } => match scale {
                Scale::Linear => (x - min) / (max - min),
                Scale::Log => (x.ln() - min.ln()) / (max.ln() - min.ln()),
            },
        }
    }

    pub fn is_range(&self) -> bool {
        matches!(self, Axis::Range { .. } | Axis::Choice { .. })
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
    /// The velocity estimates a `velocity` dimension chooses from (empty without one).
    pub velocity: Vec<crate::model::digital::VelocityEstimate>,
    /// The control rates, Hz, a `control_rate` dimension chooses from (empty without one),
    /// each a divisor of the plant rate, fastest first.
    pub control_rate: Vec<f64>,
}

/// How close to a search bound, as a fraction of the range on its scale, a winner gets a
/// warning that the optimum may lie beyond the bound.
pub const EDGE: f64 = 0.02;

impl Space {
    /// The searched dimensions in which the point `x` lies within [`EDGE`] of a bound, each
    /// as a warning that names the dimension and the bound.
    pub fn edge_warnings(&self, x: &[f64]) -> Vec<String> {
        let sensor = self.sensor(x);
        self.dims
            .iter()
            .zip(x)
            // A setting of an estimate the point does not choose does not matter.
            .filter(|(d, _)| !SENSOR_DIMS.contains(&d.name) || sensor.iter().any(|s| s.0 == d.name))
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

    /// The velocity-estimator settings of a candidate at `x` ([`SENSOR_DIMS`] in the space:
    /// each replaces every plant's).
    ///
    /// A `velocity` dimension gives `("velocity", code)` (its option's
    /// `VelocityEstimate::code`) first, and the settings that estimate does not read are left
    /// out.
    pub fn sensor(&self, x: &[f64]) -> Sensor {
        let kind = self
            .dims
            .iter()
            .zip(x)
            .find(|(d, _)| d.name == "velocity")
            .map(|(_, &v)| self.velocity_option(v));
        let reads = kind.map(|velocity| crate::model::digital::DigitalSpec {
            velocity,
            ..Default::default()
        });
        let mut out: Sensor = kind.map(|k| ("velocity", k.code())).into_iter().collect();
        out.extend(
            self.dims
                .iter()
                .zip(x)
                .filter(|(d, _)| {
                    SENSOR_DIMS.contains(&d.name)
                        && d.name != "velocity"
                        && reads.as_ref().is_none_or(|r| r.uses(d.name))
                })
                .map(|(d, &v)| (d.name, v)),
        );
        if let Some((_, &v)) = self.dims.iter().zip(x).find(|(d, _)| d.name == RATE_DIM) {
            out.push((RATE_DIM, self.rate_option(v)));
        }
        out
    }

    /// The rate, Hz, of a `control_rate` dimension's value (an index into
    /// [`Self::control_rate`]).
    fn rate_option(&self, v: f64) -> f64 {
        self.control_rate[(v.max(0.0) as usize).min(self.control_rate.len() - 1)]
    }

    /// Dimension `d`'s value at `x` as a number in its unit: the rate in Hz for
    /// `control_rate`, else `x[d]` (a `velocity` choice stays its index into
    /// [`Self::velocity`]).
    pub fn value(&self, d: usize, x: &[f64]) -> f64 {
        if self.dims[d].name == RATE_DIM && !self.control_rate.is_empty() {
            self.rate_option(x[d])
        } else {
            x[d]
        }
    }

    /// The estimate of a `velocity` dimension's value (an index into [`Self::velocity`]).
    fn velocity_option(&self, v: f64) -> crate::model::digital::VelocityEstimate {
        self.velocity[(v.max(0.0) as usize).min(self.velocity.len() - 1)]
    }

    /// Dimension `d`'s value at `x` for a reader: the estimate's name for `velocity`, "—"
    /// for a setting the chosen estimate does not read, else the number.
    pub fn show(&self, d: usize, x: &[f64], num: &dyn Fn(f64) -> String) -> String {
        let name = self.dims[d].name;
        if name == RATE_DIM {
            hz(self.value(d, x))
        } else if self.velocity.is_empty() || !SENSOR_DIMS.contains(&name) {
            num(x[d])
        } else if name == "velocity" {
            self.velocity_option(x[d]).name().to_string()
        } else if self.sensor(x).iter().any(|(k, _)| *k == name) {
            num(x[d])
        } else {
            "—".into()
        }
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
                // Not gains: the plants' sensor settings and the control rate
                // ([`Space::sensor`]).
                n if SENSOR_DIMS.contains(&n) || n == RATE_DIM => {}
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

/// How the rounds after the first draw their candidates (`tune.optimizer`); round 1 is
/// always a Latin hypercube of `candidates` points over the whole space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Optimizer {
    /// Elite-box refinement: a Latin hypercube in the padded bounding box of the best `keep`
    /// fraction so far ([`crate::tune::search`]).
    Lhs,
    /// CMA-ES ([`crate::tune::cmaes`]): one generation of λ = `refine_candidates` per round,
    /// started at round 1's best candidate with σ0 = [`SIGMA0`](crate::tune::cmaes::SIGMA0).
    Cmaes,
}

impl Optimizer {
    pub fn name(&self) -> &'static str {
        match self {
            Optimizer::Lhs => "lhs",
            Optimizer::Cmaes => "cmaes",
        }
    }
}

/// The validated `[tune]` section.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneSettings {
    pub space: Space,
    pub objective: Criterion,
    pub constraints: Vec<Constraint>,
    pub optimizer: Optimizer,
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
    /// The study file's own document (comments and layout kept) without `[tune]`, for
    /// writing `tuned.toml`.
    pub base_doc: toml_edit::DocumentMut,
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
            optimizer,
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
        let optimizer = parse::optimizer(optimizer, rounds, refine_candidates, tune_line)?;

        Ok(TuneStudy {
            study,
            tune: TuneSettings {
                space,
                objective,
                constraints,
                optimizer,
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

    /// The base study with `gains` in `[controller]` (named `name`), the `sensor` settings
    /// (a tuned velocity estimator's, [`Space::sensor`]) in `[plant]`, and no `[tune]`: a ready-to-run study
    /// file, `header` on top as `#` lines. It is the study file's own text with only those
    /// values changed: the `[controller]` keys whose value differs from the base gains (bit
    /// for bit) are rewritten in place or appended, an adaptation option turned off is
    /// removed, and every comment, blank line and key order of the file is kept. Numbers are
    /// written in Rust's shortest round-trip form (`.0` on an integral float).
    pub fn study_toml_with(
        &self,
        name: &str,
        gains: &GainSpec,
        sensor: &[(&str, f64)],
        header: &str,
    ) -> String {
        let mut doc = self.base_doc.clone();
        // A searched control rate is the [sim] table's (sampled mode, so it exists).
        if let Some(&(_, rate)) = sensor.iter().find(|s| s.0 == RATE_DIM) {
            let was = self
                .study
                .sim
                .control_rate
                .map_or(String::new(), |r| format!(" (the study's: {} Hz)", hz(r)));
            edit::set_noted(
                &mut doc,
                "sim",
                RATE_DIM,
                edit::float(rate),
                &format!("Hz: the tuned control rate{was}"),
            );
        }
        let sensor: Vec<(&str, f64)> = sensor.iter().copied().filter(|s| s.0 != RATE_DIM).collect();
        let sensor = &sensor[..];
        if doc.get("plant").is_some() {
            let mut d = crate::model::digital::DigitalSpec {
                velocity: self.study.velocity,
                ..Default::default()
            };
            for &(k, v) in sensor {
                if k == "velocity" {
                    d.velocity = crate::model::digital::VelocityEstimate::of_code(v);
                    edit::set(&mut doc, "plant", k, d.velocity.name().into());
                } else {
                    edit::set(&mut doc, "plant", k, edit::float(v));
                }
            }
            // A switched estimate: the plants' settings it does not read go.
            for (k, _) in d.estimator_settings() {
                if !d.uses(k) && !sensor.iter().any(|s| s.0 == k) {
                    edit::remove(&mut doc, "plant", k);
                }
            }
        }
        edit::set(&mut doc, "controller", "name", name.into());
        let base = &self.study.controllers[0].gains;
        for (key, v) in edit::changed_gains(gains, base) {
            match v {
                Some(v) => edit::set(&mut doc, "controller", key, v),
                None => edit::remove(&mut doc, "controller", key),
            }
        }
        let mut s = String::new();
        for l in header.lines() {
            s.push_str("# ");
            s.push_str(l);
            s.push('\n');
        }
        s.push('\n');
        s.push_str(&doc.to_string());
        s
    }
}
