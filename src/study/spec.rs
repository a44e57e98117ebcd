//! The study file: TOML as typed ([`RawStudy`], serde, unknown keys rejected) and the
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
//! sample count, seed, method; `[[spec]]` thresholds that define a failure; `[report]`.

use super::dist::Dist;
use super::sample::{sample_matrix, Method};
use super::scenario;
use crate::control::{ControllerKind, GainSpec, NSETS};
use crate::model::digital::{DigitalSpec, VelocityEstimate, MAX_DELAY};
use crate::model::kinematics::{CosinePath, Geometry, Reference, Trajectory};
use crate::model::{ArmParams, Gravity, Loads, PlantSpec, ToneSpec, MAX_TONES, NEVER};
use crate::sim::metrics::METRIC_NAMES;
use crate::sim::stability::{check_step, fast_mode, StepCheck};
use crate::sim::{Batch, Bounds, ControllerSpec, Mode};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::sync::Arc;
use toml::Spanned;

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

// ---------------------------------------------------------------- raw spec (as typed)

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStudy {
    name: Option<String>,
    description: Option<String>,
    sim: Spanned<RawSim>,
    reference: Option<Spanned<RawPath>>,
    model: Option<Spanned<RawModel>>,
    plant: Option<BTreeMap<String, Spanned<toml::Value>>>,
    controller: Spanned<RawController>,
    compare: Option<Vec<Spanned<RawController>>>,
    monte_carlo: Option<Spanned<RawMc>>,
    spec: Option<Vec<Spanned<RawSpecLine>>>,
    report: Option<Spanned<RawReport>>,
    // issue 14: variance-based sensitivity (Sobol indices).
    sensitivity: Option<Spanned<super::sobol::RawSensitivity>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSim {
    horizon: f64,
    dt: f64,
    mode: Option<String>,
    control_rate: Option<f64>,
    divergence_error: Option<f64>,
    divergence_rate: Option<f64>,
    singularity_threshold: Option<f64>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawPath {
    cx: Option<f64>,
    ax: Option<f64>,
    wx: Option<f64>,
    phx: Option<f64>,
    cy: Option<f64>,
    ay: Option<f64>,
    wy: Option<f64>,
    phy: Option<f64>,
    // ---- issue 13: the user's own paths (see `scenario.rs`).
    kind: Option<String>,
    points: Option<Vec<Vec<f64>>>,
    move_time: Option<toml::Value>,
    dwell: Option<toml::Value>,
    file: Option<String>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct RawModel {
    m1: Option<f64>,
    m2: Option<f64>,
    l1: Option<f64>,
    l2: Option<f64>,
    s1: Option<f64>,
    s2: Option<f64>,
    I1: Option<f64>,
    I2: Option<f64>,
    g: Option<f64>,
    gravity: Option<String>,
}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct RawController {
    name: Option<String>,
    kind: Option<String>,
    lambda: Option<[f64; 2]>,
    A: Option<[f64; 2]>,
    K: Option<[f64; 2]>,
    centres: Option<[f64; NSETS]>,
    sigma: Option<f64>,
    theta0: Option<toml::Value>,
    eta: Option<f64>,
    gamma: Option<f64>,
    eps: Option<f64>,
    mu0: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMc {
    samples: Option<i64>,
    seed: Option<i64>,
    method: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpecLine {
    metric: String,
    // issue 10: either bound or both (a spec with neither is an error).
    min: Option<f64>,
    max: Option<f64>,
    label: Option<String>,
    // issue 15: subset simulation of this spec's failure probability.
    estimate: Option<String>,
    p0: Option<f64>,
    samples_per_level: Option<i64>,
    max_levels: Option<i64>,
    seed: Option<i64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawReport {
    headline: Option<String>,
    worst: Option<i64>,
    trace_every: Option<i64>,
}

// ---------------------------------------------------------------- validated study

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
    // --- The digital implementation (issue 11, model/digital.rs); 0 = off.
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
    // ---- issue 13: loads (model/loads.rs).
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
];

/// The digital parameters that need a digital controller (`sim.mode = "sampled"`).
const SAMPLED_ONLY: &[&str] = &[
    "rate_max1",
    "rate_max2",
    "counts1",
    "counts2",
    "noise_q1",
    "noise_q2",
    "noise_qd1",
    "noise_qd2",
    "vel_cutoff",
    "delay",
];

/// Plant keys that are not distributions.
const PLANT_SCALARS: &[&str] = &["coulomb_vs", "gravity", "velocity", "tones"];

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
}

/// A failure threshold on a metric: the plant fails when `metric > max` (or diverges).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SpecLine {
    pub metric: String,
    /// Lower bound (issue 10): the spec passes when `metric ≥ min`; `None` = unbounded below.
    pub min: Option<f64>,
    /// Upper bound: the spec passes when `metric ≤ max`; `None` = unbounded above. At least
    /// one of `min`/`max` is set, and `min ≤ max` when both are.
    pub max: Option<f64>,
    pub label: String,
    /// `estimate = "subset"`: also estimate this spec's failure probability by subset
    /// simulation (`stats::subset`, driven by `mc::subset`) with these settings.
    pub subset: Option<crate::stats::subset::SubsetConfig>,
}

impl SpecLine {
    /// Whether a plant with this metric value fails the spec (issue 10): `None` (a diverged
    /// plant, or no value) and NaN fail every spec; otherwise below `min` or above `max`.
    pub fn fails(&self, v: Option<f64>) -> bool {
        match v {
            Some(x) if !x.is_nan() => {
                self.min.is_some_and(|m| x < m) || self.max.is_some_and(|m| x > m)
            }
            _ => true,
        }
    }

    /// How far `x` lies past the spec's bounds, relative to each bound (issue 10): the larger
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
    /// The controller's velocity source (issue 11; `plant.velocity`).
    pub velocity: VelocityEstimate,
    pub controllers: Vec<NamedController>,
    pub samples: usize,
    pub seed: u64,
    pub method: Method,
    pub specs: Vec<SpecLine>,
    pub headline: String,
    pub worst: usize,
    pub trace_every: u64,
    // ---- issue 13: scenarios.
    /// The path the reference follows (`Trajectory::Cosine(path)` by default).
    pub trajectory: Trajectory,
    /// The multi-tone load's spectrum (`[plant] tones`), if any.
    pub tones: Option<ToneSpec>,
    // issue 14: `[sensitivity] method = "sobol"`: the run is the Saltelli design.
    pub sensitivity: Option<super::sobol::SobolSpec>,
}

/// Largest number of RK4 steps a study may ask for (the shared reference table holds
/// `2·steps + 1` samples).
pub const MAX_STEPS: u64 = 20_000_000;
/// Largest sample count.
pub const MAX_SAMPLES: usize = 10_000_000;

/// The `[table]` (or `[[table]]`) whose body holds byte `offset` of `src`; `None` at the top
/// level.
fn table_at(src: &str, offset: usize) -> Option<String> {
    let before = &src[..offset.min(src.len())];
    before.lines().rev().find_map(|l| {
        let l = l.trim();
        let name = l.strip_prefix("[[").and_then(|r| r.split("]]").next());
        let name = name.or_else(|| l.strip_prefix('[').and_then(|r| r.split(']').next()));
        name.map(|n| n.trim().to_string())
    })
}

/// The line of `key = …` inside `[table]`, for errors about a value (not the table header).
fn key_line(src: &str, table: &str, key: &str) -> Option<usize> {
    let mut inside = false;
    for (i, l) in src.lines().enumerate() {
        let t = l.trim();
        if t.starts_with('[') {
            inside = table_at(&format!("{t}\n"), t.len() + 1).as_deref() == Some(table);
            continue;
        }
        if inside {
            let k = t.split('=').next().unwrap_or("").trim().trim_matches('"');
            if t.contains('=') && k == key {
                return Some(i + 1);
            }
        }
    }
    None
}

fn line_of(src: &str, offset: usize) -> usize {
    src[..offset.min(src.len())].matches('\n').count() + 1
}

fn finite_pos(field: &str, v: f64) -> Result<f64, StudyError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(StudyError::new(
            field,
            format!("must be a finite number > 0 (got {v})"),
        ))
    }
}

fn parse_gravity(field: &str, s: &str) -> Result<Gravity, StudyError> {
    match s {
        "physical" => Ok(Gravity::Physical),
        "paper-eq31" => Ok(Gravity::PaperEq31),
        _ => Err(StudyError::new(
            field,
            format!("unknown gravity '{s}' (expected \"physical\" or \"paper-eq31\")"),
        )),
    }
}

impl Study {
    /// Parse and validate a study from its TOML text.
    pub fn from_toml(src: &str) -> Result<Study, StudyError> {
        Study::from_toml_in(src, None)
    }

    /// [`Study::from_toml`] for a file in `dir`: files the study names (a waypoint CSV) are
    /// read relative to it (to the working directory when `None`).
    pub fn from_toml_in(src: &str, dir: Option<&std::path::Path>) -> Result<Study, StudyError> {
        let raw: RawStudy = toml::from_str(src).map_err(|e| {
            let line = e.span().map(|s| line_of(src, s.start));
            let msg = e.message().replace('\n', " ");
            // Name the table the error is in (`sim.horizn`, not `study`).
            let table = e.span().and_then(|s| table_at(src, s.start));
            let key = msg
                .strip_prefix("unknown field `")
                .and_then(|r| r.split('`').next());
            let field = match (&table, key) {
                (Some(t), Some(k)) => format!("{t}.{k}"),
                (Some(t), None) => t.clone(),
                (None, Some(k)) => k.to_string(),
                (None, None) => "study".into(),
            };
            StudyError {
                line,
                field,
                message: msg.trim().to_string(),
            }
        })?;
        Study::from_raw(raw, src, dir)
    }

    /// Read, parse and validate a study file; errors carry the file name.
    pub fn from_file(path: &std::path::Path) -> Result<Study, String> {
        let src = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        Study::from_toml_in(&src, path.parent()).map_err(|e| format!("{}: {e}", path.display()))
    }

    fn from_raw(
        raw: RawStudy,
        src: &str,
        dir: Option<&std::path::Path>,
    ) -> Result<Study, StudyError> {
        let span_line = |s: std::ops::Range<usize>| Some(line_of(src, s.start));

        // [sim]
        let sim_line = span_line(raw.sim.span());
        let rs = raw.sim.into_inner();
        let sim = (|| {
            let horizon = finite_pos("sim.horizon", rs.horizon)?;
            let dt = finite_pos("sim.dt", rs.dt)?;
            if dt > horizon {
                return Err(StudyError::new(
                    "sim.dt",
                    format!("step {dt} s is longer than the horizon {horizon} s"),
                ));
            }
            let steps_f = (horizon / dt).round();
            if steps_f > MAX_STEPS as f64 {
                return Err(StudyError::new(
                    "sim.dt",
                    format!("horizon/dt = {steps_f:.3e} steps exceeds the limit of {MAX_STEPS}"),
                ));
            }
            let steps = steps_f as u64;
            let mode_s = rs.mode.as_deref().unwrap_or("continuous");
            let (mode, control_rate) = match mode_s {
                "continuous" => {
                    if rs.control_rate.is_some() {
                        return Err(StudyError::new(
                            "sim.control_rate",
                            "only meaningful with mode = \"sampled\"",
                        ));
                    }
                    (Mode::Continuous, None)
                }
                "sampled" => {
                    let rate = rs.control_rate.ok_or_else(|| {
                        StudyError::new("sim.control_rate", "mode = \"sampled\" needs a control rate in Hz")
                    })?;
                    let rate = finite_pos("sim.control_rate", rate)?;
                    let every = 1.0 / (rate * dt);
                    let n = every.round();
                    if n < 1.0 || (every - n).abs() > 1e-6 * n {
                        return Err(StudyError::new(
                            "sim.control_rate",
                            format!(
                                "{rate} Hz must divide the plant rate 1/dt = {} Hz (control period an integer number of steps)",
                                1.0 / dt
                            ),
                        ));
                    }
                    (Mode::Sampled { every: n as u32 }, Some(rate))
                }
                other => {
                    return Err(StudyError::new(
                        "sim.mode",
                        format!("unknown mode '{other}' (expected \"continuous\" or \"sampled\")"),
                    ))
                }
            };
            let bounds = Bounds {
                e_max: finite_pos("sim.divergence_error", rs.divergence_error.unwrap_or(1.0))?,
                ed_max: finite_pos("sim.divergence_rate", rs.divergence_rate.unwrap_or(100.0))?,
            };
            let th = rs.singularity_threshold.unwrap_or(0.05);
            if !(th.is_finite() && (0.0..1.0).contains(&th)) {
                return Err(StudyError::new(
                    "sim.singularity_threshold",
                    format!("must be in [0, 1) (got {th})"),
                ));
            }
            Ok(SimSettings {
                horizon,
                dt,
                steps,
                mode,
                control_rate,
                bounds,
                singularity_threshold: th,
            })
        })()
        .map_err(|e| {
            // The line of the offending key (`dt = 0`), else the [sim] header's.
            let key = e.field.strip_prefix("sim.").unwrap_or("");
            let line = key_line(src, "sim", key).or(sim_line);
            e.at(line)
        })?;

        // [reference]
        let (ref_line, rp) = match raw.reference {
            Some(r) => (span_line(r.span()), r.into_inner()),
            None => (None, RawPath::default()),
        };
        let p0 = CosinePath::paper();
        let path = CosinePath {
            cx: rp.cx.unwrap_or(p0.cx),
            ax: rp.ax.unwrap_or(p0.ax),
            wx: rp.wx.unwrap_or(p0.wx),
            phx: rp.phx.unwrap_or(p0.phx),
            cy: rp.cy.unwrap_or(p0.cy),
            ay: rp.ay.unwrap_or(p0.ay),
            wy: rp.wy.unwrap_or(p0.wy),
            phy: rp.phy.unwrap_or(p0.phy),
        };
        for (n, v) in [
            ("cx", path.cx),
            ("ax", path.ax),
            ("wx", path.wx),
            ("phx", path.phx),
            ("cy", path.cy),
            ("ay", path.ay),
            ("wy", path.wy),
            ("phy", path.phy),
        ] {
            if !v.is_finite() {
                return Err(StudyError::new(
                    format!("reference.{n}"),
                    format!("must be finite (got {v})"),
                ));
            }
        }

        // [model]
        let (model_line, rm) = match raw.model {
            Some(m) => (span_line(m.span()), m.into_inner()),
            None => (None, RawModel::default()),
        };
        let a0 = ArmParams::paper();
        let model = ArmParams {
            m1: rm.m1.unwrap_or(a0.m1),
            m2: rm.m2.unwrap_or(a0.m2),
            l1: rm.l1.unwrap_or(a0.l1),
            l2: rm.l2.unwrap_or(a0.l2),
            s1: rm.s1.unwrap_or(a0.s1),
            s2: rm.s2.unwrap_or(a0.s2),
            i1: rm.I1.unwrap_or(a0.i1),
            i2: rm.I2.unwrap_or(a0.i2),
            g: rm.g.unwrap_or(a0.g),
            payload: 0.0,
            gravity: match &rm.gravity {
                Some(s) => parse_gravity("model.gravity", s).map_err(|e| e.at(model_line))?,
                None => Gravity::Physical,
            },
        };
        model
            .validate("model")
            .map_err(|m| StudyError {
                line: model_line,
                field: String::new(),
                message: m,
            })
            .map_err(split_field)?;
        let geometry = Geometry {
            l1: model.l1,
            l2: model.l2,
        };
        let trajectory = scenario::trajectory(
            &scenario::PathKeys {
                kind: rp.kind.as_deref(),
                cosine_set: [
                    ("cx", rp.cx.is_some()),
                    ("ax", rp.ax.is_some()),
                    ("wx", rp.wx.is_some()),
                    ("phx", rp.phx.is_some()),
                    ("cy", rp.cy.is_some()),
                    ("ay", rp.ay.is_some()),
                    ("wy", rp.wy.is_some()),
                    ("phy", rp.phy.is_some()),
                ],
                points: rp.points.as_deref(),
                move_time: rp.move_time.as_ref(),
                dwell: rp.dwell.as_ref(),
                file: rp.file.as_deref(),
            },
            path,
            &geometry,
            dir,
        )
        .map_err(|(f, m)| StudyError::new(f, m).at(ref_line))?;

        // [plant]
        let paper = PlantSpec::paper();
        let nominal = |name: &str| -> f64 {
            match name {
                "m1" => model.m1,
                "m2" => model.m2,
                "s1" => model.s1,
                "s2" => model.s2,
                "I1" => model.i1,
                "I2" => model.i2,
                "dist_amp1" => paper.dist_amp[0],
                "dist_amp2" => paper.dist_amp[1],
                "dist_freq1" => paper.dist_freq[0],
                "dist_freq2" => paper.dist_freq[1],
                "step_time" | "pick_time" | "drop_time" => NEVER,
                _ => 0.0,
            }
        };
        let mut plant = raw.plant.unwrap_or_default();
        let mut dists = Vec::with_capacity(PARAMS.len());
        for (name, _, _) in PARAMS {
            let field = format!("plant.{name}");
            let nom = nominal(name);
            let d = match plant.remove(*name) {
                None => Dist::Fixed(nom),
                Some(v) => {
                    let line = span_line(v.span());
                    let d = Dist::from_toml(v.get_ref(), Some(nom), &field)
                        .map_err(|e| StudyError::new(e.field, e.message).at(line))?;
                    plant_range(name, &d, &field).map_err(|e| e.at(line))?;
                    if SAMPLED_ONLY.contains(name)
                        && sim.mode == Mode::Continuous
                        && !(d.is_fixed() && d.inverse_cdf(0.5) == 0.0)
                    {
                        return Err(StudyError::new(
                            field,
                            "a digital-controller effect: only meaningful with sim.mode = \"sampled\"",
                        )
                        .at(line));
                    }
                    d
                }
            };
            dists.push(d);
        }
        let mut coulomb_vs = paper.coulomb_vs;
        let mut plant_gravity = model.gravity;
        let mut velocity = VelocityEstimate::Exact;
        let mut tones = None;
        for key in PLANT_SCALARS {
            if let Some(v) = plant.remove(*key) {
                let line = span_line(v.span());
                let field = format!("plant.{key}");
                match (*key, v.get_ref()) {
                    ("coulomb_vs", toml::Value::Float(x)) => {
                        coulomb_vs = finite_pos(&field, *x).map_err(|e| e.at(line))?
                    }
                    ("coulomb_vs", toml::Value::Integer(x)) => {
                        coulomb_vs = finite_pos(&field, *x as f64).map_err(|e| e.at(line))?
                    }
                    ("gravity", toml::Value::String(s)) => {
                        plant_gravity = parse_gravity(&field, s).map_err(|e| e.at(line))?
                    }
                    ("velocity", toml::Value::String(s)) => {
                        velocity = parse_velocity(&field, s, sim.mode).map_err(|e| e.at(line))?
                    }
                    ("tones", v) => {
                        tones = Some(
                            scenario::tone_spec(v, &field)
                                .map_err(|(f, m)| StudyError::new(f, m).at(line))?,
                        )
                    }
                    _ => {
                        return Err(StudyError::new(
                            field,
                            "wrong type (a number for coulomb_vs, a string for gravity and velocity, a table for tones)",
                        )
                        .at(line))
                    }
                }
            }
        }
        if let Some((k, v)) = plant.into_iter().next() {
            let names: Vec<&str> = PARAMS
                .iter()
                .map(|p| p.0)
                .chain(PLANT_SCALARS.iter().copied())
                .collect();
            return Err(StudyError::new(
                format!("plant.{k}"),
                format!("unknown key (expected one of {})", names.join(", ")),
            )
            .at(span_line(v.span())));
        }

        check_digital(&dists, velocity)?;

        // [controller] and [[compare]]
        let base_line = span_line(raw.controller.span());
        let base = raw.controller.into_inner();
        let mut controllers = vec![];
        let base_named =
            build_controller(&base, None, "controller").map_err(|e| e.at(base_line))?;
        match raw.compare {
            None => controllers.push(base_named),
            Some(list) => {
                if list.is_empty() {
                    return Err(StudyError::new("compare", "empty list of controllers"));
                }
                for (i, v) in list.into_iter().enumerate() {
                    let line = span_line(v.span());
                    let c = build_controller(v.get_ref(), Some(&base), &format!("compare[{i}]"))
                        .map_err(|e| e.at(line))?;
                    if controllers
                        .iter()
                        .any(|o: &NamedController| o.name == c.name)
                    {
                        return Err(StudyError::new(
                            format!("compare[{i}].name"),
                            format!("duplicate controller name '{}'", c.name),
                        )
                        .at(line));
                    }
                    controllers.push(c);
                }
            }
        }

        // [monte_carlo]
        let mc_given = super::sobol::McGiven {
            samples: raw
                .monte_carlo
                .as_ref()
                .is_some_and(|m| m.get_ref().samples.is_some()),
            method: raw
                .monte_carlo
                .as_ref()
                .and_then(|m| m.get_ref().method.clone()),
        };
        let (mc_line, mc) = match raw.monte_carlo {
            Some(m) => (span_line(m.span()), Some(m.into_inner())),
            None => (None, None),
        };
        let (samples, seed, method) = match mc {
            None => (1usize, 1u64, Method::Random),
            Some(m) => {
                let samples = m.samples.unwrap_or(1000);
                if samples < 1 || samples as u64 > MAX_SAMPLES as u64 {
                    return Err(StudyError::new(
                        "monte_carlo.samples",
                        format!("must be in 1..={MAX_SAMPLES} (got {samples})"),
                    )
                    .at(mc_line));
                }
                let seed = m.seed.unwrap_or(1);
                if seed < 0 {
                    return Err(StudyError::new(
                        "monte_carlo.seed",
                        format!("must be ≥ 0 (got {seed})"),
                    )
                    .at(mc_line));
                }
                let method = match m.method.as_deref().unwrap_or("random") {
                    "random" => Method::Random,
                    "lhs" | "latin-hypercube" => Method::LatinHypercube,
                    "sobol" => Method::Sobol,
                    other => {
                        return Err(StudyError::new(
                            "monte_carlo.method",
                            format!(
                            "unknown method '{other}' (expected \"random\", \"lhs\" or \"sobol\")"
                        ),
                        )
                        .at(mc_line))
                    }
                };
                (samples as usize, seed as u64, method)
            }
        };

        // [[spec]]
        let mut specs = vec![];
        for (i, s) in raw.spec.unwrap_or_default().into_iter().enumerate() {
            let line = span_line(s.span());
            let s = s.into_inner();
            check_metric(&format!("spec[{i}].metric"), &s.metric).map_err(|e| e.at(line))?;
            let bound = |k: &str, v: Option<f64>| -> Result<(), StudyError> {
                match v {
                    Some(x) if !x.is_finite() => Err(StudyError::new(
                        format!("spec[{i}].{k}"),
                        format!("must be a finite number (got {x})"),
                    )
                    .at(line)),
                    _ => Ok(()),
                }
            };
            bound("min", s.min)?;
            bound("max", s.max)?;
            match (s.min, s.max) {
                (None, None) => {
                    return Err(StudyError::new(
                        format!("spec[{i}].max"),
                        "missing: a spec needs a bound, `max = …` (pass when ≤), `min = …` (pass when ≥) or both",
                    )
                    .at(line))
                }
                (_, Some(mx)) if mx < 0.0 => {
                    return Err(StudyError::new(
                        format!("spec[{i}].max"),
                        format!("must be a finite number ≥ 0 (got {mx})"),
                    )
                    .at(line))
                }
                (Some(mn), Some(mx)) if mn > mx => {
                    return Err(StudyError::new(
                        format!("spec[{i}].min"),
                        format!("must be ≤ spec[{i}].max (got min = {mn} > max = {mx})"),
                    )
                    .at(line))
                }
                _ => {}
            }
            let subset = subset_settings(i, &s, seed, dists.iter().any(|d| !d.is_fixed()))
                .map_err(|e| e.at(line))?;
            let label = s.label.unwrap_or_else(|| match (s.min, s.max) {
                (Some(mn), Some(mx)) => format!("{mn} ≤ {} ≤ {mx}", s.metric),
                (Some(mn), None) => format!("{} ≥ {mn}", s.metric),
                (None, mx) => format!(
                    "{} ≤ {}",
                    s.metric,
                    mx.map_or(String::new(), |m| m.to_string())
                ),
            });
            specs.push(SpecLine {
                label,
                metric: s.metric,
                min: s.min,
                max: s.max,
                subset,
            });
        }

        // [report]
        let (rep_line, rep) = match raw.report {
            Some(r) => (span_line(r.span()), Some(r.into_inner())),
            None => (None, None),
        };
        let headline = rep
            .as_ref()
            .and_then(|r| r.headline.clone())
            .unwrap_or_else(|| "task.pos.max".into());
        check_metric("report.headline", &headline).map_err(|e| e.at(rep_line))?;
        let worst = rep.as_ref().and_then(|r| r.worst).unwrap_or(3);
        if !(0..=100).contains(&worst) {
            return Err(StudyError::new(
                "report.worst",
                format!("must be in 0..=100 (got {worst})"),
            )
            .at(rep_line));
        }
        let trace_every = rep.as_ref().and_then(|r| r.trace_every).unwrap_or(10);
        if trace_every < 1 {
            return Err(StudyError::new(
                "report.trace_every",
                format!("must be ≥ 1 (got {trace_every})"),
            )
            .at(rep_line));
        }

        // [sensitivity] (issue 14): replaces the sample count and method by the design's.
        let (sensitivity, samples, method) = match raw.sensitivity {
            None => (None, samples, method),
            Some(v) => {
                let line = span_line(v.span());
                let spec = super::sobol::SobolSpec::from_raw(v.into_inner(), &dists, mc_given)
                    .map_err(|e| e.at(line))?;
                let n = spec.design_size(&dists);
                (Some(spec), n, Method::Sobol)
            }
        };
        if method == Method::Sobol && sensitivity.is_none() {
            let d = dists.iter().filter(|d| !d.is_fixed()).count();
            if d > super::sobol::MAX_DIMS {
                return Err(StudyError::new(
                    "monte_carlo.method",
                    format!(
                        "\"sobol\" has {} dimensions; {d} parameters vary",
                        super::sobol::MAX_DIMS
                    ),
                )
                .at(mc_line));
            }
        }

        let study = Study {
            name: raw.name.unwrap_or_else(|| "study".into()),
            description: raw.description.unwrap_or_default(),
            sim,
            path,
            model,
            dists,
            coulomb_vs,
            plant_gravity,
            velocity,
            controllers,
            samples,
            seed,
            method,
            specs,
            headline,
            worst: worst as usize,
            trace_every: trace_every as u64,
            trajectory,
            tones,
            sensitivity,
        };
        for name in ["tone_rms1", "tone_rms2"] {
            let j = PARAMS
                .iter()
                .position(|p| p.0 == name)
                .expect("known param");
            if study.tones.is_none() && !matches!(study.dists[j], Dist::Fixed(x) if x == 0.0) {
                return Err(StudyError::new(
                    format!("plant.{name}"),
                    "needs a spectrum: [plant] tones = { count = …, band = [lo, hi] }",
                ));
            }
        }
        // Step-size safety, with the study's own gains, on the model plant.
        for c in &study.controllers {
            if let StepCheck::Error(m) = study.step_check(c, &study.model) {
                let m = m.trim_start_matches("sim.dt: ");
                return Err(
                    StudyError::new("sim.dt", format!("{m} [controller '{}']", c.name))
                        .at(sim_line),
                );
            }
        }
        // The reference must be followable over the whole horizon.
        study
            .reference()
            .map_err(|e| StudyError::new("reference", e.to_string()))?;
        Ok(study)
    }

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
        // issue 14: a [sensitivity] study's rows are (a prefix of) its Saltelli design.
        if let Some(sp) = &self.sensitivity {
            return sp.design(&self.dists, n, self.seed);
        }
        sample_matrix(&self.dists, n, self.seed, self.method)
    }

    /// The plant of sample `i` (its global index: the multi-tone phases are a function of
    /// the seed and `i`) from its row of the sample matrix.
    pub fn plant(&self, i: usize, row: &[f64]) -> PlantSpec {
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
                l1: self.model.l1,
                l2: self.model.l2,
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
                delay: v("delay").round().clamp(0.0, MAX_DELAY as f64) as u32,
                noise_key: crate::sim::noise::key(self.seed, i as u64),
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

    /// The study written back as TOML with every value resolved (defaults filled in), so a
    /// run can be repeated exactly.
    pub fn resolved_toml(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let f2 = |x: [f64; 2]| format!("[{:?}, {:?}]", x[0], x[1]);
        let f5 = |x: [f64; NSETS]| {
            format!(
                "[{}]",
                x.iter()
                    .map(|v| format!("{v:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        let _ = writeln!(s, "# Resolved study: every default filled in.");
        let _ = writeln!(s, "name = {:?}", self.name);
        let _ = writeln!(s, "description = {:?}\n", self.description);
        let _ = writeln!(
            s,
            "[sim]\nhorizon = {:?}\ndt = {:?}",
            self.sim.horizon, self.sim.dt
        );
        match self.sim.mode {
            Mode::Continuous => {
                let _ = writeln!(s, "mode = \"continuous\"");
            }
            Mode::Sampled { .. } => {
                let _ = writeln!(
                    s,
                    "mode = \"sampled\"\ncontrol_rate = {:?}",
                    self.sim.control_rate.unwrap_or(0.0)
                );
            }
        }
        let _ = writeln!(
            s,
            "divergence_error = {:?}\ndivergence_rate = {:?}\nsingularity_threshold = {:?}\n",
            self.sim.bounds.e_max, self.sim.bounds.ed_max, self.sim.singularity_threshold
        );
        match &self.trajectory {
            Trajectory::Cosine(p) => {
                let _ = writeln!(
                    s,
                    "[reference]\ncx = {:?}\nax = {:?}\nwx = {:?}\nphx = {:?}\ncy = {:?}\nay = {:?}\nwy = {:?}\nphy = {:?}\n",
                    p.cx, p.ax, p.wx, p.phx, p.cy, p.ay, p.wy, p.phy
                );
            }
            t => {
                let _ = writeln!(s, "{}", scenario::resolved_reference(t));
            }
        }
        let m = &self.model;
        let _ = writeln!(
            s,
            "[model]\nm1 = {:?}\nm2 = {:?}\nl1 = {:?}\nl2 = {:?}\ns1 = {:?}\ns2 = {:?}\nI1 = {:?}\nI2 = {:?}\ng = {:?}\ngravity = \"{}\"\n",
            m.m1, m.m2, m.l1, m.l2, m.s1, m.s2, m.i1, m.i2, m.g, gravity_name(m.gravity)
        );
        let _ = writeln!(s, "[plant]");
        for (j, (name, what, unit)) in PARAMS.iter().enumerate() {
            let _ = writeln!(s, "{name} = {}    # {what}, {unit}", self.dists[j]);
        }
        let _ = writeln!(
            s,
            "coulomb_vs = {:?}\ngravity = \"{}\"",
            self.coulomb_vs,
            gravity_name(self.plant_gravity)
        );
        if self.velocity == VelocityEstimate::Difference {
            let _ = writeln!(s, "velocity = \"difference\"");
        }
        if let Some(t) = &self.tones {
            let _ = writeln!(
                s,
                "tones = {{ count = {}, band = [{:?}, {:?}], slope = {:?} }}",
                t.count, t.band[0], t.band[1], t.slope
            );
        }
        let _ = writeln!(s);
        let write_ctrl = |s: &mut String, c: &NamedController| {
            let g = &c.gains;
            let _ = writeln!(
                s,
                "name = {:?}\nkind = \"{}\"\nlambda = {}\nA = {}\nK = {}\ncentres = {}\nsigma = {:?}\ntheta0 = [{}, {}]\neta = {:?}\ngamma = {:?}\neps = {:?}\nmu0 = {:?}\n",
                c.name,
                c.kind,
                f2(g.lambda),
                f2(g.a),
                f2(g.k),
                f5(g.centres),
                g.sigma,
                f5(g.theta0[0]),
                f5(g.theta0[1]),
                g.eta,
                g.gamma,
                g.eps,
                g.mu0
            );
        };
        let _ = writeln!(s, "[controller]");
        write_ctrl(&mut s, &self.controllers[0]);
        if self.controllers.len() > 1 {
            for c in &self.controllers {
                let _ = writeln!(s, "[[compare]]");
                write_ctrl(&mut s, c);
            }
        }
        let method = self.method.to_string();
        match &self.sensitivity {
            None => {
                let _ = writeln!(
                    s,
                    "[monte_carlo]\nsamples = {}\nseed = {}\nmethod = \"{method}\"\n",
                    self.samples, self.seed
                );
            }
            Some(sp) => {
                let _ = writeln!(s, "[monte_carlo]\nseed = {}\n\n{}", self.seed, sp.to_toml());
            }
        }
        for sp in &self.specs {
            let _ = writeln!(s, "[[spec]]\nmetric = {:?}", sp.metric);
            // issue 10: either bound or both.
            for (k, b) in [("min", sp.min), ("max", sp.max)] {
                if let Some(b) = b {
                    let _ = writeln!(s, "{k} = {b:?}");
                }
            }
            let _ = writeln!(s, "label = {:?}", sp.label);
            if let Some(c) = &sp.subset {
                let _ = writeln!(
                    s,
                    "estimate = \"subset\"\np0 = {:?}\nsamples_per_level = {}\nmax_levels = {}\nseed = {}",
                    c.p0, c.samples_per_level, c.max_levels, c.seed
                );
            }
            s.push('\n');
        }
        let _ = writeln!(
            s,
            "[report]\nheadline = {:?}\nworst = {}\ntrace_every = {}",
            self.headline, self.worst, self.trace_every
        );
        s
    }
}

/// The subset-simulation settings of `[[spec]]` number `i` (issue 15): `None` for plain
/// Monte Carlo; the seed defaults to the study's.
fn subset_settings(
    i: usize,
    s: &RawSpecLine,
    study_seed: u64,
    any_varying: bool,
) -> Result<Option<crate::stats::subset::SubsetConfig>, StudyError> {
    let f = |k: &str| format!("spec[{i}].{k}");
    match s.estimate.as_deref().unwrap_or("mc") {
        "mc" => {
            for (k, set) in [
                ("p0", s.p0.is_some()),
                ("samples_per_level", s.samples_per_level.is_some()),
                ("max_levels", s.max_levels.is_some()),
                ("seed", s.seed.is_some()),
            ] {
                if set {
                    return Err(StudyError::new(
                        f(k),
                        "only meaningful with estimate = \"subset\"",
                    ));
                }
            }
            Ok(None)
        }
        "subset" => {
            // The limit state of `stats::subset` is `metric > max` (issue 10: no lower bound).
            if s.min.is_some() {
                return Err(StudyError::new(
                    f("min"),
                    "not supported with estimate = \"subset\" (subset simulation is defined on an upper bound, `max`)",
                ));
            }
            if !any_varying {
                return Err(StudyError::new(
                    f("estimate"),
                    "subset simulation needs at least one distributed [plant] parameter (every one is fixed, so there is no CDF to map to standard normals)",
                ));
            }
            let count = |k: &str, v: Option<i64>, def: i64| -> Result<usize, StudyError> {
                let v = v.unwrap_or(def);
                usize::try_from(v)
                    .map_err(|_| StudyError::new(f(k), format!("must be ≥ 0 (got {v})")))
            };
            let seed = match s.seed {
                None => study_seed,
                Some(v) => u64::try_from(v)
                    .map_err(|_| StudyError::new(f("seed"), format!("must be ≥ 0 (got {v})")))?,
            };
            let c = crate::stats::subset::SubsetConfig {
                p0: s.p0.unwrap_or(0.1),
                samples_per_level: count("samples_per_level", s.samples_per_level, 1000)?,
                max_levels: count("max_levels", s.max_levels, 10)?,
                seed,
            };
            if c.samples_per_level > MAX_SAMPLES {
                return Err(StudyError::new(
                    f("samples_per_level"),
                    format!("must be ≤ {MAX_SAMPLES} (got {})", c.samples_per_level),
                ));
            }
            c.validate().map_err(|m| {
                let (k, m) = m.split_once(": ").unwrap_or(("estimate", &m));
                StudyError::new(f(k), m.to_string())
            })?;
            Ok(Some(c))
        }
        other => Err(StudyError::new(
            f("estimate"),
            format!("unknown estimate '{other}' (expected \"mc\" or \"subset\")"),
        )),
    }
}

fn gravity_name(g: Gravity) -> &'static str {
    match g {
        Gravity::Physical => "physical",
        Gravity::PaperEq31 => "paper-eq31",
    }
}

/// `ArmParams::validate` returns "field: message"; split it into a StudyError.
fn split_field(e: StudyError) -> StudyError {
    match e.message.split_once(": ") {
        Some((f, m)) => StudyError {
            line: e.line,
            field: f.to_string(),
            message: m.to_string(),
        },
        None => e,
    }
}

fn check_metric(field: &str, name: &str) -> Result<(), StudyError> {
    if METRIC_NAMES.contains(&name) {
        Ok(())
    } else {
        Err(StudyError::new(
            field,
            crate::sim::metrics::unknown_metric_message(name),
        ))
    }
}

fn parse_velocity(field: &str, s: &str, mode: Mode) -> Result<VelocityEstimate, StudyError> {
    let v = match s {
        "exact" => VelocityEstimate::Exact,
        "difference" => VelocityEstimate::Difference,
        _ => {
            return Err(StudyError::new(
                field,
                format!("unknown velocity '{s}' (expected \"exact\" or \"difference\")"),
            ))
        }
    };
    if v == VelocityEstimate::Difference && mode == Mode::Continuous {
        return Err(StudyError::new(
            field,
            "a differenced velocity needs a digital controller: only meaningful with sim.mode = \"sampled\"",
        ));
    }
    Ok(v)
}

/// The digital parameters that depend on each other (issue 11).
fn check_digital(dists: &[Dist], velocity: VelocityEstimate) -> Result<(), StudyError> {
    let d = |name: &str| &dists[PARAMS.iter().position(|p| p.0 == name).expect("known")];
    let zero = |x: &Dist| x.is_fixed() && x.inverse_cdf(0.5) == 0.0;
    if velocity != VelocityEstimate::Difference && !zero(d("vel_cutoff")) {
        return Err(StudyError::new(
            "plant.vel_cutoff",
            "filters the differenced velocity: needs plant.velocity = \"difference\"",
        ));
    }
    if velocity == VelocityEstimate::Difference {
        for n in ["noise_qd1", "noise_qd2"] {
            if !zero(d(n)) {
                return Err(StudyError::new(
                    format!("plant.{n}"),
                    "noise on a measured velocity; with velocity = \"difference\" put the noise on the positions (noise_q)",
                ));
            }
        }
    }
    Ok(())
}

/// The physical range of each perturbable parameter.
fn plant_range(name: &str, d: &Dist, field: &str) -> Result<(), StudyError> {
    let r = match name {
        "m1" | "m2" | "s1" | "s2" | "I1" | "I2" => {
            d.validate_range(field, 0.0, f64::INFINITY, false)
        }
        "payload" | "viscous1" | "viscous2" | "coulomb1" | "coulomb2" | "dist_amp1"
        | "dist_amp2" | "dist_freq1" | "dist_freq2" => {
            d.validate_range(field, 0.0, f64::INFINITY, true)
        }
        "e0_1" | "e0_2" => d.validate_range(field, -0.5, 0.5, true),
        "tau_max1" | "tau_max2" | "rate_max1" | "rate_max2" | "noise_q1" | "noise_q2"
        | "noise_qd1" | "noise_qd2" | "vel_cutoff" => {
            d.validate_range(field, 0.0, f64::INFINITY, true)
        }
        "counts1" | "counts2" if d.is_fixed() && d.inverse_cdf(0.5) == 0.0 => Ok(()),
        "counts1" | "counts2" => d.validate_range(field, 1.0, f64::INFINITY, true),
        "delay" => d.validate_range(field, 0.0, MAX_DELAY as f64, true),
        "step_time" | "payload_carried" | "pick_time" | "drop_time" | "tone_rms1" | "tone_rms2" => {
            d.validate_range(field, 0.0, f64::INFINITY, true)
        }
        _ => d.validate_range(field, f64::MIN, f64::MAX, true),
    };
    r.map_err(|e| StudyError::new(e.field, e.message))
}

fn build_controller(
    c: &RawController,
    base: Option<&RawController>,
    prefix: &str,
) -> Result<NamedController, StudyError> {
    let pick = |get: &dyn Fn(&RawController) -> Option<f64>| get(c).or_else(|| base.and_then(get));
    let kind_s = c
        .kind
        .clone()
        .or_else(|| base.and_then(|b| b.kind.clone()))
        .ok_or_else(|| {
            StudyError::new(
                format!("{prefix}.kind"),
                "missing field (smc-fixed, smc-fuzzy or afsmc)",
            )
        })?;
    let kind: ControllerKind = kind_s
        .parse()
        .map_err(|m: String| StudyError::new(format!("{prefix}.kind"), m))?;
    let d = GainSpec::paper_defaults();
    let arr2 = |get: &dyn Fn(&RawController) -> Option<[f64; 2]>, def| {
        get(c).or_else(|| base.and_then(get)).unwrap_or(def)
    };
    let theta_v = c
        .theta0
        .clone()
        .or_else(|| base.and_then(|b| b.theta0.clone()));
    let theta0 = match theta_v {
        None => d.theta0,
        Some(v) => parse_theta0(&v).map_err(|m| StudyError::new(format!("{prefix}.theta0"), m))?,
    };
    let gains = GainSpec {
        lambda: arr2(&|r| r.lambda, d.lambda),
        a: arr2(&|r| r.A, d.a),
        k: arr2(&|r| r.K, d.k),
        centres: c
            .centres
            .or(base.and_then(|b| b.centres))
            .unwrap_or(d.centres),
        sigma: pick(&|r| r.sigma).unwrap_or(d.sigma),
        theta0,
        eta: pick(&|r| r.eta).unwrap_or(d.eta),
        gamma: pick(&|r| r.gamma).unwrap_or(d.gamma),
        eps: pick(&|r| r.eps).unwrap_or(d.eps),
        mu0: pick(&|r| r.mu0).unwrap_or(d.mu0),
    };
    gains
        .validate(prefix)
        .map_err(|m| split_field(StudyError::new("", m)))?;
    let name = c.name.clone().unwrap_or_else(|| match kind {
        ControllerKind::SmcFixed => format!("smc-fixed K={}", gains.k[0]),
        _ => kind.name().to_string(),
    });
    Ok(NamedController { name, kind, gains })
}

/// `theta0 = [5 numbers]` (both joints) or `[[5], [5]]` (per joint).
fn parse_theta0(v: &toml::Value) -> Result<[[f64; NSETS]; 2], String> {
    let num = |x: &toml::Value| match x {
        toml::Value::Float(f) => Ok(*f),
        toml::Value::Integer(i) => Ok(*i as f64),
        _ => Err("expected numbers".to_string()),
    };
    let row = |x: &toml::Value| -> Result<[f64; NSETS], String> {
        let a = x.as_array().ok_or("expected an array of 5 numbers")?;
        if a.len() != NSETS {
            return Err(format!("expected 5 consequents NM..PM (got {})", a.len()));
        }
        let mut r = [0.0; NSETS];
        for (i, e) in a.iter().enumerate() {
            r[i] = num(e)?;
        }
        Ok(r)
    };
    let a = v
        .as_array()
        .ok_or("expected [5 numbers] or [[5 numbers], [5 numbers]]")?;
    if a.len() == 2 && a.iter().all(|x| x.is_array()) {
        Ok([row(&a[0])?, row(&a[1])?])
    } else {
        let r = row(v)?;
        Ok([r, r])
    }
}
