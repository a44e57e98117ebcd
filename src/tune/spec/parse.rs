//! Parsing a tune study: the study part by the study parser (with the file's own line
//! numbers), then the `[tune]` table part by part — the space, the objective, the
//! constraints, the search budget and the validation.

use super::{
    Axis, Constraint, Criterion, Dim, Optimizer, Scale, Space, Statistic, DIMS, MAX_ROUND_RUNS,
};
use crate::sim::metrics::METRIC_NAMES;
use crate::study::{Study, StudyError};
use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

// ---------------------------------------------------------------- raw (as typed)

#[derive(Deserialize)]
struct TuneOnly {
    tune: Option<Spanned<RawTune>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTune {
    pub(super) space: Option<BTreeMap<String, Spanned<toml::Value>>>,
    pub(super) objective: Option<Spanned<RawCriterion>>,
    pub(super) constraint: Option<Vec<Spanned<RawConstraint>>>,
    pub(super) optimizer: Option<String>,
    pub(super) rounds: Option<i64>,
    pub(super) candidates: Option<i64>,
    pub(super) refine_candidates: Option<i64>,
    pub(super) keep: Option<f64>,
    pub(super) validation_seed: Option<i64>,
    pub(super) validation_samples: Option<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCriterion {
    metric: String,
    statistic: String,
    threshold: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawConstraint {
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

pub(super) fn line_of(src: &str, offset: usize) -> usize {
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
        "gamma" | "eta" | "mu0" | "theta0" | "dead_zone" | "leakage" | "mu_max" | "theta_max"
        | "vel_cutoff" => (0.0, true),
        // vel_bandwidth, vel_lipschitz: > 0 like the gains.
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

/// The study part of a tune study and its `[tune]` table: the study (parsed by the study
/// parser), the document without `[tune]` (waypoint files inlined; the file's own text,
/// comments and layout kept: [`super::edit::base_document`]), the raw `[tune]` table and the
/// line of its header.
#[allow(clippy::type_complexity)]
pub(super) fn study_part(
    src: &str,
    dir: Option<&std::path::Path>,
) -> Result<(Study, toml_edit::DocumentMut, RawTune, Option<usize>), StudyError> {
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
    let doc = super::edit::base_document(src, &study).map_err(|m| err("study", m, None))?;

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
    Ok((study, doc, raw, tune_line))
}

/// `tune.space.velocity = ["difference", "observer", …]`: the estimates to choose from, each
/// once, each a sampled-mode one.
fn velocity_choices(
    v: &toml::Value,
    study: &Study,
    line: Option<usize>,
) -> Result<Vec<crate::model::digital::VelocityEstimate>, StudyError> {
    use crate::model::digital::{SwitchProblem, VelocityEstimate};
    let field = "tune.space.velocity";
    let names = VelocityEstimate::names();
    let Some(list) = v.as_array().filter(|a| !a.is_empty()) else {
        return Err(err(
            field,
            format!("a list of velocity estimates to choose from (of {names})"),
            line,
        ));
    };
    let mut kinds = vec![];
    for x in list {
        let k = x
            .as_str()
            .and_then(VelocityEstimate::of_name)
            .ok_or_else(|| {
                err(
                    field,
                    format!("unknown velocity {x} (expected one of {names})"),
                    line,
                )
            })?;
        if kinds.contains(&k) {
            return Err(err(
                field,
                format!("\"{}\" is listed twice", k.name()),
                line,
            ));
        }
        if k != VelocityEstimate::Exact && study.sim.mode == crate::sim::Mode::Continuous {
            return Err(err(
                field,
                "velocity estimates need sim.mode = \"sampled\"",
                line,
            ));
        }
        // Whatever settings come along, a tachometer cannot replace a position-based estimate.
        if k.switch_problem(study.velocity, &|_| true) == Some(SwitchProblem::Exact) {
            return Err(err(
                field,
                "\"exact\" (a tachometer) reads noise_qd, which plants with a position-based estimate cannot carry: leave it out",
                line,
            ));
        }
        kinds.push(k);
    }
    Ok(kinds)
}

/// `tune.space.control_rate = [2000, 5000, 10000]` or `{ min = 1000, max = 10000 }`: the
/// control rates to choose from, Hz, fastest first. Each keeps the control period a whole
/// number of plant steps (the plant step stays `sim.dt`): a listed rate must divide `1/dt`,
/// a range takes every rate `1/(k·dt)` in it.
fn rate_choices(
    v: &toml::Value,
    study: &Study,
    line: Option<usize>,
) -> Result<Vec<f64>, StudyError> {
    let field = format!("tune.space.{}", super::RATE_DIM);
    if study.sim.mode == crate::sim::Mode::Continuous {
        return Err(err(
            &field,
            "a control rate needs sim.mode = \"sampled\" (the continuous loop has none)",
            line,
        ));
    }
    let dt = study.sim.dt;
    let plant = 1.0 / dt;
    let mut rates = match v {
        toml::Value::Array(xs) => {
            let mut out: Vec<f64> = vec![];
            for (i, x) in xs.iter().enumerate() {
                let r = num_field(&format!("{field}[{i}]"), x, line)?;
                let every = 1.0 / (r * dt);
                let n = every.round();
                if !(r.is_finite() && r > 0.0) || n < 1.0 || (every - n).abs() > 1e-6 * n {
                    return Err(err(
                        format!("{field}[{i}]"),
                        format!(
                            "{r} Hz must divide the plant rate 1/dt = {plant} Hz (the control period is a whole number of plant steps; e.g. {}, {}, {} Hz)",
                            plant,
                            plant / 2.0,
                            plant / 10.0
                        ),
                        line,
                    ));
                }
                let r = plant / n;
                if out.contains(&r) {
                    return Err(err(&field, format!("{r} Hz is listed twice"), line));
                }
                out.push(r);
            }
            out
        }
        toml::Value::Table(t) => {
            for k in t.keys() {
                if !["min", "max"].contains(&k.as_str()) {
                    return Err(err(
                        &field,
                        format!("unknown key '{k}' (expected min, max: every rate between that divides 1/dt)"),
                        line,
                    ));
                }
            }
            let get = |k: &str| -> Result<f64, StudyError> {
                let v = t.get(k).ok_or_else(|| {
                    err(
                        &field,
                        format!("missing '{k}' (a range is {{ min = …, max = … }}, Hz)"),
                        line,
                    )
                })?;
                let x = num_field(&format!("{field}.{k}"), v, line)?;
                if x.is_finite() && x > 0.0 {
                    Ok(x)
                } else {
                    Err(err(
                        format!("{field}.{k}"),
                        format!("must be a rate in Hz > 0 (got {x})"),
                        line,
                    ))
                }
            };
            let (min, max) = (get("min")?, get("max")?);
            if min >= max {
                return Err(err(&field, format!("min {min} must be < max {max}"), line));
            }
            // Every period of k plant steps with min ≤ 1/(k·dt) ≤ max (a hair of slack for
            // rates written in decimal).
            let k_lo = (plant / max * (1.0 - 1e-9)).ceil().max(1.0) as u64;
            let k_hi = (plant / min * (1.0 + 1e-9)).floor() as u64;
            (k_lo..=k_hi).map(|k| plant / k as f64).collect()
        }
        other => {
            return Err(err(
                &field,
                format!("expected a list of rates in Hz or {{ min, max }} (got {other})"),
                line,
            ))
        }
    };
    if rates.is_empty() {
        return Err(err(
            &field,
            format!("no rate to choose from: no rate in the range divides the plant rate 1/dt = {plant} Hz"),
            line,
        ));
    }
    rates.sort_by(|a, b| b.total_cmp(a));
    Ok(rates)
}

/// `[tune.space]`: the searched and fixed gains; every corner of the space gives valid gains.
pub(super) fn space(
    src: &str,
    study: &Study,
    space: Option<BTreeMap<String, Spanned<toml::Value>>>,
    tune_line: Option<usize>,
) -> Result<Space, StudyError> {
    use crate::model::digital::{DigitalSpec, VelocityEstimate};
    let mut space_raw = space.unwrap_or_default();
    let mut dims = vec![];
    let kind = study.controllers[0].kind;
    // The estimates the candidates may have: the plants' own, or a `velocity` list.
    let mut kinds = vec![study.velocity];
    let mut velocity_line = None;
    let mut control_rate = vec![];
    for (name, what, _) in DIMS {
        if let Some(v) = space_raw.remove(*name) {
            let line = Some(line_of(src, v.span().start));
            if *name == super::RATE_DIM {
                control_rate = rate_choices(v.get_ref(), study, line)?;
                dims.push(Dim {
                    name,
                    axis: if control_rate.len() > 1 {
                        Axis::Choice {
                            count: control_rate.len(),
                        }
                    } else {
                        Axis::Fixed { value: 0.0 }
                    },
                });
                continue;
            }
            if *name == "velocity" {
                kinds = velocity_choices(v.get_ref(), study, line)?;
                velocity_line = line;
                dims.push(Dim {
                    name,
                    axis: if kinds.len() > 1 {
                        Axis::Choice { count: kinds.len() }
                    } else {
                        Axis::Fixed { value: 0.0 }
                    },
                });
                continue;
            }
            let read_by = |k: &VelocityEstimate| {
                DigitalSpec {
                    velocity: *k,
                    ..Default::default()
                }
                .uses(name)
            };
            if super::SENSOR_DIMS.contains(name) && !kinds.iter().any(read_by) {
                let names: Vec<&str> = kinds.iter().map(|k| k.name()).collect();
                return Err(err(
                    format!("tune.space.{name}"),
                    format!(
                        "needs plant.{} (velocity = \"{}\" does not read it)",
                        crate::model::digital::users_of(name),
                        names.join("\", \"")
                    ),
                    line,
                ));
            }
            if study.controllers[0].sensor.iter().any(|(k, _)| k == name) {
                return Err(err(
                    format!("tune.space.{name}"),
                    format!("[controller] sets {name}, which would override every candidate's: remove it there to search it"),
                    line,
                ));
            }
            if !super::law_uses(kind, name) {
                let used: Vec<&str> = DIMS
                    .iter()
                    .map(|d| d.0)
                    .filter(|d| super::law_uses(kind, d))
                    .collect();
                return Err(err(
                    format!("tune.space.{name}"),
                    format!(
                        "the [controller] law '{kind}' does not use {what}: remove it (this law's gains: {})",
                        used.join(", ")
                    ),
                    line,
                ));
            }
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
    use crate::model::digital::SwitchProblem;
    // Each estimate a candidate may switch to needs its setting searched (the plants carry
    // only their own estimate's).
    for k in &kinds {
        let searched = |n: &str| dims.iter().any(|d| d.name == n);
        if let Some(SwitchProblem::Needs(r)) = k.switch_problem(study.velocity, &searched) {
            return Err(err(
                "tune.space.velocity",
                format!(
                    "\"{}\" needs tune.space.{r} (the plants' velocity = \"{}\" has none)",
                    k.name(),
                    study.velocity.name()
                ),
                velocity_line,
            ));
        }
    }
    let velocity = if dims.iter().any(|d| d.name == "velocity") {
        kinds
    } else {
        vec![]
    };
    let space = Space {
        dims,
        velocity,
        control_rate,
    };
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
        space
            .gains(&base, &x)
            .validate("tune.space")
            .map_err(|m| match m.split_once(": ") {
                Some((f, msg)) => err(f, msg, tune_line),
                None => err("tune.space", m, tune_line),
            })?;
    }
    Ok(space)
}

/// `tune.objective`: the criterion to minimise.
pub(super) fn objective(
    src: &str,
    study: &Study,
    objective: Option<Spanned<RawCriterion>>,
    tune_line: Option<usize>,
) -> Result<Criterion, StudyError> {
    let obj = objective.ok_or_else(|| {
        err(
            "tune.objective",
            "missing (e.g. objective = { metric = \"task.pos.max\", statistic = \"p95\" })",
            tune_line,
        )
    })?;
    let obj_line = Some(line_of(src, obj.span().start));
    let o = obj.into_inner();
    parse_criterion(
        "tune.objective",
        &o.metric,
        &o.statistic,
        o.threshold,
        study,
        obj_line,
    )
}

/// `[[tune.constraint]]`: every constraint, in the file's order.
pub(super) fn constraints(
    src: &str,
    study: &Study,
    constraint: Option<Vec<Spanned<RawConstraint>>>,
) -> Result<Vec<Constraint>, StudyError> {
    let mut constraints = vec![];
    for (i, c) in constraint.unwrap_or_default().into_iter().enumerate() {
        let line = Some(line_of(src, c.span().start));
        let c = c.into_inner();
        let prefix = format!("tune.constraint[{i}]");
        if let Some(c) = constraint_of(&prefix, &c, study, line)? {
            constraints.push(c);
        }
    }
    Ok(constraints)
}

/// One `[[tune.constraint]]` (`prefix` names it): `None` for `no_diverged = false`.
fn constraint_of(
    prefix: &str,
    c: &RawConstraint,
    study: &Study,
    line: Option<usize>,
) -> Result<Option<Constraint>, StudyError> {
    match (c.no_diverged, &c.metric) {
        (Some(_), Some(_)) => {
            return Err(err(
                prefix,
                "give either no_diverged = true or metric/statistic/max, not both",
                line,
            ))
        }
        (Some(nd), None) => {
            if c.statistic.is_some() || c.max.is_some() || c.threshold.is_some() {
                return Err(err(
                    prefix,
                    "no_diverged takes no statistic, max or threshold",
                    line,
                ));
            }
            if nd {
                return Ok(Some(Constraint::NoDiverged));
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
            let criterion = parse_criterion(prefix, metric, stat, c.threshold, study, line)?;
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
            return Ok(Some(Constraint::Max { criterion, max }));
        }
        (None, None) => {
            return Err(err(
                prefix,
                "expected { metric, statistic, max } or { no_diverged = true }",
                line,
            ))
        }
    }
    Ok(None)
}

/// The search budget: `tune.rounds`, `tune.candidates`, `tune.refine_candidates` (each round
/// within [`MAX_ROUND_RUNS`]) and `tune.keep`.
pub(super) fn budget(
    study: &Study,
    rounds: Option<i64>,
    candidates: Option<i64>,
    refine_candidates: Option<i64>,
    keep: Option<f64>,
    tune_line: Option<usize>,
) -> Result<(usize, usize, usize, f64), StudyError> {
    let rounds = int_in("tune.rounds", rounds, 3, 1, 50, tune_line)? as usize;
    let candidates = int_in("tune.candidates", candidates, 256, 2, 1_000_000, tune_line)? as usize;
    let refine_candidates = int_in(
        "tune.refine_candidates",
        refine_candidates,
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
    let keep = keep.unwrap_or(0.125);
    if !(keep.is_finite() && keep > 0.0 && keep < 1.0) {
        return Err(err(
            "tune.keep",
            format!("must be in (0, 1) (got {keep})"),
            tune_line,
        ));
    }
    Ok((rounds, candidates, refine_candidates, keep))
}

/// The validation: `tune.validation_seed` (≥ 0, not the search's seed) and
/// `tune.validation_samples`.
pub(super) fn validation(
    study: &Study,
    validation_seed: Option<i64>,
    validation_samples: Option<i64>,
    tune_line: Option<usize>,
) -> Result<(u64, usize), StudyError> {
    let vseed = validation_seed.unwrap_or(study.seed as i64 + 1);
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
        validation_samples,
        study.samples as i64,
        2,
        10_000_000,
        tune_line,
    )? as usize;
    Ok((vseed as u64, validation_samples))
}

/// `tune.optimizer`: "lhs" (the default) or "cmaes" (whose generations of
/// `refine_candidates` offspring need at least two to rank).
pub(super) fn optimizer(
    optimizer: Option<String>,
    rounds: usize,
    refine_candidates: usize,
    tune_line: Option<usize>,
) -> Result<Optimizer, StudyError> {
    let o = match optimizer.as_deref() {
        None | Some("lhs") => Optimizer::Lhs,
        Some("cmaes") => Optimizer::Cmaes,
        Some(other) => {
            return Err(err(
                "tune.optimizer",
                format!("unknown optimizer '{other}' (expected \"lhs\" or \"cmaes\")"),
                tune_line,
            ))
        }
    };
    if o == Optimizer::Cmaes && rounds > 1 && refine_candidates < 2 {
        return Err(err(
            "tune.refine_candidates",
            format!("CMA-ES ranks λ = refine_candidates offspring per generation: needs at least 2 (got {refine_candidates})"),
            tune_line,
        ));
    }
    Ok(o)
}
