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

use crate::control::GainSpec;
use crate::sim::metrics::METRIC_NAMES;
use crate::study::{Study, StudyError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use toml::Spanned;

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
];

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

impl Space {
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

// ---------------------------------------------------------------- raw (as typed)

#[derive(Deserialize)]
struct TuneOnly {
    tune: Option<Spanned<RawTune>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTune {
    space: Option<BTreeMap<String, Spanned<toml::Value>>>,
    objective: Option<Spanned<RawCriterion>>,
    constraint: Option<Vec<Spanned<RawConstraint>>>,
    rounds: Option<i64>,
    candidates: Option<i64>,
    refine_candidates: Option<i64>,
    keep: Option<f64>,
    validation_seed: Option<i64>,
    validation_samples: Option<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCriterion {
    metric: String,
    statistic: String,
    threshold: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConstraint {
    metric: Option<String>,
    statistic: Option<String>,
    threshold: Option<f64>,
    max: Option<f64>,
    no_diverged: Option<bool>,
}

fn err(field: impl Into<String>, message: impl Into<String>, line: Option<usize>) -> StudyError {
    StudyError {
        line,
        field: field.into(),
        message: message.into(),
    }
}

fn line_of(src: &str, offset: usize) -> usize {
    src[..offset.min(src.len())].matches('\n').count() + 1
}

/// The name of a table header line (`[a.b]` or `[[a.b]]`), if the line is one.
fn header_name(line: &str) -> Option<String> {
    let t = line.trim_start();
    let inner = t.strip_prefix("[[").or_else(|| t.strip_prefix('['))?;
    let end = inner.find(']')?;
    Some(inner[..end].trim().replace(' ', ""))
}

/// The source with every line of a `[tune…]` table replaced by an empty line.
fn blank_tune(src: &str) -> String {
    let mut out = String::with_capacity(src.len());
    let mut in_tune = false;
    for line in src.split_inclusive('\n') {
        if let Some(name) = header_name(line) {
            // Only real headers (a bare key path) switch tables; array rows like `[1, 2],`
            // inside a multi-line value are not keys.
            if name
                .chars()
                .all(|c| c.is_alphanumeric() || "._-\"'".contains(c))
                && !name.is_empty()
            {
                in_tune = name == "tune" || name.starts_with("tune.");
            }
        }
        if in_tune {
            if line.ends_with('\n') {
                out.push('\n');
            }
        } else {
            out.push_str(line);
        }
    }
    out
}

fn num_field(field: &str, v: &toml::Value, line: Option<usize>) -> Result<f64, StudyError> {
    let x = match v {
        toml::Value::Float(f) => *f,
        toml::Value::Integer(i) => *i as f64,
        _ => return Err(err(field, "expected a number", line)),
    };
    if !x.is_finite() {
        return Err(err(field, format!("must be finite (got {x})"), line));
    }
    Ok(x)
}

/// The lowest value each dimension may take: (bound, inclusive).
fn dim_floor(name: &str) -> (f64, bool) {
    match name {
        "gamma" | "eta" | "mu0" | "theta0" => (0.0, true),
        _ => (0.0, false),
    }
}

fn check_floor(
    field: &str,
    name: &str,
    x: f64,
    what: &str,
    line: Option<usize>,
) -> Result<(), StudyError> {
    let (lo, inclusive) = dim_floor(name);
    let ok = if inclusive { x >= lo } else { x > lo };
    if ok {
        Ok(())
    } else {
        let rel = if inclusive { "≥" } else { ">" };
        Err(err(
            field,
            format!("{what}must be {rel} {lo} (got {x})"),
            line,
        ))
    }
}

fn parse_axis(
    name: &'static str,
    v: &toml::Value,
    line: Option<usize>,
) -> Result<Axis, StudyError> {
    let field = format!("tune.space.{name}");
    match v {
        toml::Value::Float(_) | toml::Value::Integer(_) => {
            let x = num_field(&field, v, line)?;
            check_floor(&field, name, x, "", line)?;
            Ok(Axis::Fixed { value: x })
        }
        toml::Value::Table(t) => {
            for k in t.keys() {
                if !["min", "max", "scale"].contains(&k.as_str()) {
                    return Err(err(
                        &field,
                        format!("unknown key '{k}' (expected min, max, scale)"),
                        line,
                    ));
                }
            }
            let get = |k: &str| -> Result<f64, StudyError> {
                let v = t
                    .get(k)
                    .ok_or_else(|| err(&field, format!("missing '{k}' (a range is {{ min = …, max = …, scale = \"linear\" | \"log\" }})"), line))?;
                num_field(&format!("{field}.{k}"), v, line)
            };
            let (min, max) = (get("min")?, get("max")?);
            let scale = match t.get("scale") {
                None => Scale::Linear,
                Some(toml::Value::String(s)) if s == "linear" => Scale::Linear,
                Some(toml::Value::String(s)) if s == "log" => Scale::Log,
                Some(other) => {
                    return Err(err(
                        format!("{field}.scale"),
                        format!("unknown scale {other} (expected \"linear\" or \"log\")"),
                        line,
                    ))
                }
            };
            if min >= max {
                return Err(err(&field, format!("min {min} must be < max {max}"), line));
            }
            if scale == Scale::Log && min <= 0.0 {
                return Err(err(
                    &field,
                    format!("log scale needs min > 0 (got min {min})"),
                    line,
                ));
            }
            check_floor(&field, name, min, "min ", line)?;
            Ok(Axis::Range { min, max, scale })
        }
        _ => Err(err(
            &field,
            "expected a number (fixed) or { min = …, max = …, scale = \"linear\" | \"log\" }",
            line,
        )),
    }
}

fn parse_statistic(field: &str, s: &str, line: Option<usize>) -> Result<Statistic, StudyError> {
    Ok(match s {
        "mean" => Statistic::Mean,
        "p50" | "median" => Statistic::P50,
        "p95" => Statistic::P95,
        "max" => Statistic::Max,
        "failure" => Statistic::Failure,
        other => {
            return Err(err(
                field,
                format!("unknown statistic '{other}' (expected mean, p50, p95, max or failure)"),
                line,
            ))
        }
    })
}

fn parse_criterion(
    prefix: &str,
    metric: &str,
    statistic: &str,
    threshold: Option<f64>,
    study: &Study,
    line: Option<usize>,
) -> Result<Criterion, StudyError> {
    if !METRIC_NAMES.contains(&metric) {
        return Err(err(
            format!("{prefix}.metric"),
            crate::sim::metrics::unknown_metric_message(metric),
            line,
        ));
    }
    let statistic = parse_statistic(&format!("{prefix}.statistic"), statistic, line)?;
    let threshold = match (statistic, threshold) {
        (Statistic::Failure, Some(t)) => {
            if !t.is_finite() || t < 0.0 {
                return Err(err(
                    format!("{prefix}.threshold"),
                    format!("must be a finite number ≥ 0 (got {t})"),
                    line,
                ));
            }
            Some(t)
        }
        (Statistic::Failure, None) => Some(
            study
                .specs
                .iter()
                // An upper-bound-only spec: the objective's threshold is an upper bound.
                .find(|s| s.metric == metric && s.min.is_none())
                .and_then(|s| s.max)
                .ok_or_else(|| {
                    err(
                        format!("{prefix}.threshold"),
                        format!(
                            "statistic \"failure\" needs a threshold (or a [[spec]] on {metric} with `max` and no `min`)"
                        ),
                        line,
                    )
                })?,
        ),
        (_, Some(_)) => {
            return Err(err(
                format!("{prefix}.threshold"),
                "only meaningful with statistic = \"failure\"",
                line,
            ))
        }
        (_, None) => None,
    };
    Ok(Criterion {
        metric: metric.to_string(),
        statistic,
        threshold,
    })
}

fn int_in(
    field: &str,
    v: Option<i64>,
    default: i64,
    lo: i64,
    hi: i64,
    line: Option<usize>,
) -> Result<i64, StudyError> {
    let x = v.unwrap_or(default);
    if x < lo || x > hi {
        return Err(err(
            field,
            format!("must be in {lo}..={hi} (got {x})"),
            line,
        ));
    }
    Ok(x)
}

/// A waypoint file named by the base study becomes inline `points` in the documents written
/// from it (tuned.toml lives elsewhere and must not depend on the study's directory).
fn inline_waypoints(doc: &mut toml::Table, study: &Study) {
    use crate::model::kinematics::Trajectory;
    let Some(toml::Value::Table(r)) = doc.get_mut("reference") else {
        return;
    };
    if let (Some(_), Trajectory::Waypoints(sp) | Trajectory::JointWaypoints(sp)) =
        (r.remove("file"), &study.trajectory)
    {
        let rows =
            sp.t.iter()
                .zip(&sp.y)
                .map(|(t, y)| {
                    toml::Value::Array(vec![
                        toml::Value::Float(*t),
                        toml::Value::Float(y[0]),
                        toml::Value::Float(y[1]),
                    ])
                })
                .collect();
        r.insert("points".into(), toml::Value::Array(rows));
    }
}

impl TuneStudy {
    /// Parse and validate a tune study from its TOML text.
    pub fn from_toml(src: &str) -> Result<TuneStudy, StudyError> {
        TuneStudy::from_toml_in(src, None)
    }

    /// [`TuneStudy::from_toml`] for a file in `dir` (a waypoint file is read relative to it).
    pub fn from_toml_in(src: &str, dir: Option<&std::path::Path>) -> Result<TuneStudy, StudyError> {
        let mut doc: toml::Table = toml::from_str(src).map_err(|e| {
            let line = e.span().map(|s| line_of(src, s.start));
            err(
                "study",
                e.message().replace('\n', " ").trim().to_string(),
                line,
            )
        })?;
        let only: TuneOnly = toml::from_str(src).map_err(|e| {
            let line = e.span().map(|s| line_of(src, s.start));
            err(
                "tune",
                e.message().replace('\n', " ").trim().to_string(),
                line,
            )
        })?;
        doc.remove("tune");
        // The common part, parsed by the study parser with the file's own line numbers.
        let blanked = blank_tune(src);
        let base_src = match toml::from_str::<toml::Table>(&blanked) {
            Ok(t) if t == doc => blanked,
            _ => toml::to_string(&doc).map_err(|e| err("study", e.to_string(), None))?,
        };
        let study = Study::from_toml_in(&base_src, dir)?;
        inline_waypoints(&mut doc, &study);

        let tune_sp = only.tune.ok_or_else(|| {
            err(
                "tune",
                "missing section: a tune study needs [tune] with a space and an objective",
                None,
            )
        })?;
        let tune_line = Some(line_of(src, tune_sp.span().start));
        let raw = tune_sp.into_inner();

        if study.controllers.len() > 1 {
            return Err(err(
                "compare",
                "a tune study tunes [controller] alone (remove [[compare]]; the report compares the winner with [controller])",
                None,
            ));
        }

        // [tune.space]
        let mut space_raw = raw.space.unwrap_or_default();
        let mut dims = vec![];
        for (name, _, _) in DIMS {
            if let Some(v) = space_raw.remove(*name) {
                let line = Some(line_of(src, v.span().start));
                dims.push(Dim {
                    name,
                    axis: parse_axis(name, v.get_ref(), line)?,
                });
            }
        }
        if let Some((k, v)) = space_raw.into_iter().next() {
            let names: Vec<&str> = DIMS.iter().map(|d| d.0).collect();
            return Err(err(
                format!("tune.space.{k}"),
                format!("unknown gain (expected one of {})", names.join(", ")),
                Some(line_of(src, v.span().start)),
            ));
        }
        let space = Space { dims };
        if space.searched().is_empty() {
            return Err(err(
                "tune.space",
                "nothing to search: give at least one gain a { min, max } range",
                tune_line,
            ));
        }
        // Every corner of the space must give valid gains (e.g. centres stay increasing).
        let base = study.controllers[0].gains;
        for corner in [0.0, 1.0] {
            let x: Vec<f64> = space.dims.iter().map(|d| d.axis.at(corner)).collect();
            space.gains(&base, &x).validate("tune.space").map_err(|m| {
                match m.split_once(": ") {
                    Some((f, msg)) => err(f, msg, tune_line),
                    None => err("tune.space", m, tune_line),
                }
            })?;
        }

        // objective
        let obj = raw.objective.ok_or_else(|| {
            err(
                "tune.objective",
                "missing (e.g. objective = { metric = \"task.pos.max\", statistic = \"p95\" })",
                tune_line,
            )
        })?;
        let obj_line = Some(line_of(src, obj.span().start));
        let o = obj.into_inner();
        let objective = parse_criterion(
            "tune.objective",
            &o.metric,
            &o.statistic,
            o.threshold,
            &study,
            obj_line,
        )?;

        // [[tune.constraint]]
        let mut constraints = vec![];
        for (i, c) in raw.constraint.unwrap_or_default().into_iter().enumerate() {
            let line = Some(line_of(src, c.span().start));
            let c = c.into_inner();
            let prefix = format!("tune.constraint[{i}]");
            match (c.no_diverged, &c.metric) {
                (Some(_), Some(_)) => {
                    return Err(err(
                        &prefix,
                        "give either no_diverged = true or metric/statistic/max, not both",
                        line,
                    ))
                }
                (Some(nd), None) => {
                    if c.statistic.is_some() || c.max.is_some() || c.threshold.is_some() {
                        return Err(err(
                            &prefix,
                            "no_diverged takes no statistic, max or threshold",
                            line,
                        ));
                    }
                    if nd {
                        constraints.push(Constraint::NoDiverged);
                    }
                }
                (None, Some(metric)) => {
                    let stat = c.statistic.as_deref().ok_or_else(|| {
                        err(
                            format!("{prefix}.statistic"),
                            "missing (mean, p50, p95, max or failure)",
                            line,
                        )
                    })?;
                    let criterion =
                        parse_criterion(&prefix, metric, stat, c.threshold, &study, line)?;
                    let max = c
                        .max
                        .ok_or_else(|| err(format!("{prefix}.max"), "missing", line))?;
                    if !max.is_finite() || max < 0.0 {
                        return Err(err(
                            format!("{prefix}.max"),
                            format!("must be a finite number ≥ 0 (got {max})"),
                            line,
                        ));
                    }
                    if criterion.statistic == Statistic::Failure && max > 1.0 {
                        return Err(err(
                            format!("{prefix}.max"),
                            format!("a failure probability bound must be in [0, 1] (got {max})"),
                            line,
                        ));
                    }
                    constraints.push(Constraint::Max { criterion, max });
                }
                (None, None) => {
                    return Err(err(
                        &prefix,
                        "expected { metric, statistic, max } or { no_diverged = true }",
                        line,
                    ))
                }
            }
        }

        let rounds = int_in("tune.rounds", raw.rounds, 3, 1, 50, tune_line)? as usize;
        let candidates = int_in(
            "tune.candidates",
            raw.candidates,
            256,
            2,
            1_000_000,
            tune_line,
        )? as usize;
        let refine_candidates = int_in(
            "tune.refine_candidates",
            raw.refine_candidates,
            (candidates as i64 / 2).max(2),
            1,
            1_000_000,
            tune_line,
        )? as usize;
        for (f, n) in [
            ("tune.candidates", candidates),
            ("tune.refine_candidates", refine_candidates),
        ] {
            if n.saturating_mul(study.samples) > MAX_ROUND_RUNS {
                return Err(err(
                    f,
                    format!(
                        "{n} candidates × {} plants = {} runs in one batch exceeds the limit of {MAX_ROUND_RUNS}",
                        study.samples,
                        n.saturating_mul(study.samples)
                    ),
                    tune_line,
                ));
            }
        }
        let keep = raw.keep.unwrap_or(0.125);
        if !(keep.is_finite() && keep > 0.0 && keep < 1.0) {
            return Err(err(
                "tune.keep",
                format!("must be in (0, 1) (got {keep})"),
                tune_line,
            ));
        }
        let vseed = raw.validation_seed.unwrap_or(study.seed as i64 + 1);
        if vseed < 0 {
            return Err(err(
                "tune.validation_seed",
                format!("must be ≥ 0 (got {vseed})"),
                tune_line,
            ));
        }
        if vseed as u64 == study.seed {
            return Err(err(
                "tune.validation_seed",
                format!("must differ from monte_carlo.seed {} (validation needs plants the search never saw)", study.seed),
                tune_line,
            ));
        }
        let validation_samples = int_in(
            "tune.validation_samples",
            raw.validation_samples,
            study.samples as i64,
            2,
            10_000_000,
            tune_line,
        )? as usize;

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
                validation_seed: vseed as u64,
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
    pub fn study_toml_with(&self, name: &str, gains: &GainSpec, header: &str) -> String {
        use toml::Value;
        let mut doc = self.base_doc.clone();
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

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) const BASE: &str = r#"
name = "t"
[sim]
horizon = 0.1
dt = 1e-4
[plant]
m1 = { pct = 20 }
[controller]
kind = "afsmc"
[monte_carlo]
samples = 4
seed = 3
[[spec]]
metric = "task.pos.max"
max = 5e-4
"#;

    fn parse(tune: &str) -> Result<TuneStudy, StudyError> {
        TuneStudy::from_toml(&format!("{BASE}{tune}"))
    }

    const OK: &str = r#"
[tune]
objective = { metric = "task.pos.max", statistic = "p95" }
[tune.space]
A = { min = 20, max = 300 }
lambda = { min = 5, max = 20, scale = "log" }
sigma = 0.03
[[tune.constraint]]
metric = "tv"
statistic = "p95"
max = 500
[[tune.constraint]]
no_diverged = true
"#;

    #[test]
    fn parses_a_full_section() {
        let t = parse(OK).unwrap();
        assert_eq!(t.tune.space.dims.len(), 3);
        assert_eq!(t.tune.space.dims[0].name, "lambda");
        assert_eq!(t.tune.space.searched(), vec![0, 1]);
        assert_eq!(t.tune.constraints.len(), 2);
        assert_eq!(t.tune.rounds, 3);
        assert_eq!(t.tune.validation_seed, 4);
        assert_eq!(t.study.samples, 4);
        assert!(!t.base_doc.contains_key("tune"));
        let g = t
            .tune
            .space
            .gains(&t.study.controllers[0].gains, &[10.0, 100.0, 0.03]);
        assert_eq!(g.a, [100.0, 100.0]);
        assert_eq!(g.lambda, [10.0, 10.0]);
        assert_eq!(g.sigma, 0.03);
    }

    #[test]
    fn log_axis_round_trips() {
        let a = Axis::Range {
            min: 1.0,
            max: 100.0,
            scale: Scale::Log,
        };
        assert!((a.at(0.5) - 10.0).abs() < 1e-9);
        assert!((a.unit(10.0) - 0.5).abs() < 1e-12);
    }

    fn msg(tune: &str) -> String {
        let e = parse(tune).unwrap_err().to_string();
        assert!(!e.contains('\n'), "multi-line error: {e}");
        e
    }

    #[test]
    fn errors_are_one_line_and_name_the_field() {
        let obj = "[tune]\nobjective = { metric = \"task.pos.max\", statistic = \"p95\" }\n[tune.space]\n";
        let e = msg(&format!("{obj}A = {{ min = 200, max = 100 }}\n"));
        assert!(e.contains("tune.space.A: min 200 must be < max 100"), "{e}");
        let e = msg(&format!("{obj}A = {{ min = 100, max = 100 }}\n"));
        assert!(e.contains("tune.space.A: min 100 must be < max 100"), "{e}");
        let e = msg(&format!(
            "{obj}mu0 = {{ min = 0, max = 1, scale = \"log\" }}\n"
        ));
        assert!(e.contains("tune.space.mu0: log scale needs min > 0"), "{e}");
        let e = msg(&format!("{obj}A = {{ min = -5, max = 100 }}\n"));
        assert!(e.contains("tune.space.A: min must be > 0"), "{e}");
        let e = msg(&format!("{obj}Q = {{ min = 1, max = 2 }}\n"));
        assert!(e.contains("tune.space.Q: unknown gain"), "{e}");
        let e = msg(&format!("{obj}A = {{ min = 1, max = 2, step = 1 }}\n"));
        assert!(e.contains("tune.space.A: unknown key 'step'"), "{e}");
        let e = msg(&format!(
            "{obj}A = {{ min = 1, max = 2, scale = \"cubic\" }}\n"
        ));
        assert!(e.contains("tune.space.A.scale: unknown scale"), "{e}");
        let e = msg("[tune]\nobjective = { metric = \"nope\", statistic = \"p95\" }\n[tune.space]\nA = { min = 1, max = 2 }\n");
        assert!(
            e.contains("tune.objective.metric: unknown metric 'nope'"),
            "{e}"
        );
        let e = msg("[tune]\nobjective = { metric = \"tv\", statistic = \"p99\" }\n[tune.space]\nA = { min = 1, max = 2 }\n");
        assert!(
            e.contains("tune.objective.statistic: unknown statistic 'p99'"),
            "{e}"
        );
        let e = msg("[tune]\nobjective = { metric = \"tv\", statistic = \"failure\" }\n[tune.space]\nA = { min = 1, max = 2 }\n");
        assert!(e.contains("tune.objective.threshold"), "{e}");
        let e = msg(&format!("{obj}A = {{ min = 1, max = 2 }}\n[[tune.constraint]]\nmetric = \"tv\"\nstatistic = \"p95\"\nmax = 1\nno_diverged = true\n"));
        assert!(e.contains("tune.constraint[0]"), "{e}");
        let e = msg(&format!("[tune]\nfoo = 1\n{}", &obj[7..]));
        assert!(
            e.starts_with("line ") && e.contains("tune:") && e.contains("foo"),
            "{e}"
        );
        let e = msg(&format!("{obj}sigma = 0.02\n"));
        assert!(e.contains("tune.space: nothing to search"), "{e}");
        let e = msg("[tune]\nvalidation_seed = 3\nobjective = { metric = \"tv\", statistic = \"p95\" }\n[tune.space]\nA = { min = 1, max = 2 }\n");
        assert!(e.contains("tune.validation_seed: must differ"), "{e}");
        let e = parse("").unwrap_err().to_string();
        assert!(e.contains("tune: missing section"), "{e}");
    }

    #[test]
    fn line_numbers_of_the_study_part_are_the_files() {
        let src = format!("{}{OK}", BASE.replace("dt = 1e-4", "dt = -1"));
        let e = TuneStudy::from_toml(&src).unwrap_err();
        assert_eq!(e.field, "sim.dt");
        // The study parser points at the offending `dt` line: its line in the tune file.
        assert_eq!(e.line, Some(line_of(&src, src.find("dt = -1").unwrap())));
        let tune = format!(
            "{}\n[tune.space]\nA = {{ min = 3, max = 1 }}\n",
            &OK[..OK.find("[tune.space]").unwrap()]
        );
        let full = format!("{BASE}{tune}");
        let line = line_of(&full, full.find("A = { min = 3").unwrap());
        let e = msg(&tune);
        assert!(
            e.starts_with(&format!("line {line}: ")),
            "{e} (expected line {line})"
        );
    }

    #[test]
    fn failure_threshold_defaults_to_the_spec() {
        let t = parse("[tune]\nobjective = { metric = \"task.pos.max\", statistic = \"failure\" }\n[tune.space]\nA = { min = 20, max = 300 }\n").unwrap();
        assert_eq!(t.tune.objective.threshold, Some(5e-4));
    }
}
