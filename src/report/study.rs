//! The report of a Monte Carlo study (`afsmc run` output).
//!
//! [`write_all`] writes, into one output folder and each file atomically (temp file, then
//! rename), in this order, so that a run interrupted half-way leaves complete files only:
//!
//! 1. `study.resolved.toml`: the study with every default filled in (re-runnable as is);
//! 2. `samples.csv`: one row per (controller, sample): parameters and every metric;
//! 3. `summary.json`: `{"schema", "study_toml", "summary", "worst_replay", "nulls"}` —
//!    the [`StudySummary`] and the f64 replay of the worst cases. **`null`** marks a
//!    statistic that does not exist (no plant survived, fewer than 3 pairs, a constant
//!    input); no number in the file is NaN or infinite (any non-finite value that would
//!    reach it is written as `null` and reported through the log);
//! 4. `figures/*.png` and `figures/*.svg`;
//! 5. `report.md` and `report.html` (one self-contained file: inline CSS, every figure an
//!    inline SVG, no external resource).
//!
//! Both reports are rendered from one document model, so they say the same thing. Every
//! number in them comes from the summary (or, for the replay check, from the replay).
//!
//! Units in the reports: task-space errors in mm and mm/s, joint errors in mrad and
//! mrad/s, torques in N·m, torque variation in N·m/s (the JSON and CSV keep SI units).

use crate::atomic::write_atomic_str;
use crate::mc::{self, ControllerSummary, StudyRun, StudySummary, KEY_METRICS};
// The document model and its two renderers (shared with reproduce and tune).
use crate::render::doc::{push_pieces, render_html, render_md, Block, FigOut};
use crate::render::plot::{self, Figure, Panel, Series, Style};
use crate::results::provenance::Provenance;
use crate::sim::diverge::Divergence;
use crate::sim::{run_single, Mode, TracePoint};
use crate::study::{Study, PARAMS};
use anyhow::Context;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

/// Largest number of points kept in one replay trace (the trace step is raised to fit).
pub const MAX_TRACE_POINTS: u64 = 50_000;

/// What `null` means in `summary.json` (written into the file as `"nulls"`).
pub const NULLS_NOTE: &str = "null marks a statistic that does not exist (no non-diverged plant, \
fewer than 3 pairs for a correlation or 2 for a paired difference, the step-size self-check when skipped, the divergence of a replay that did not diverge, a single value for a \
mean's interval (its note says so), a constant input); \
no number in this file is NaN or infinite";

// ------------------------------------------------------------------------ worst-case replay

/// One plant replayed in f64 on the CPU with a full trace.
#[derive(Debug, Clone, Serialize)]
pub struct CaseReplay {
    /// Sample id (row of `samples.csv`); `None` for the median plant.
    pub sample: Option<usize>,
    /// The headline metric of the batch run (`None` for the median plant).
    pub batch_value: Option<f64>,
    /// The headline metric of the f64 replay (`None` if the replay diverged).
    pub replay_value: Option<f64>,
    /// `|replay − batch| / |replay|` (0 when both are 0).
    pub rel_diff: Option<f64>,
    pub diverged: bool,
    pub diverged_at: Option<f64>,
    /// The trace, up to the divergence for a diverged replay (cut before its first
    /// non-finite point, so every value in it is finite).
    #[serde(skip)]
    pub trace: Vec<TracePoint>,
    // issue 10: why the plant is replayed, and where its replay diverged.
    /// Why this plant is replayed: `"headline"`, `"spec: <label>"` for each spec it is the
    /// worst plant of, `"diverged"` (one of the first diverged plants); empty for the median
    /// plant.
    pub labels: Vec<String>,
    /// Where and why the f64 replay diverged (step, time, joint, check); `None` when it
    /// did not.
    pub divergence: Option<Divergence>,
}

/// The replays of one controller: the median plant (every distribution at its median, which
/// is not the paper's nominal robot when a distribution is not centred on it) and its worst
/// cases.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerReplay {
    pub controller: String,
    pub median_plant: CaseReplay,
    pub worst: Vec<CaseReplay>,
}

fn finite_opt(x: Option<f64>) -> Option<f64> {
    x.filter(|v| v.is_finite())
}

/// Replay the median plant and the summary's picks of every controller
/// ([`ControllerSummary::replay`]: the headline's worst cases, each spec's worst plant, the
/// first diverged plants) in f64 on the CPU, with traces (in parallel over the cases). A
/// replay that diverges is located ([`crate::sim::diverge::divergence`], one more run up to
/// the divergence) and its trace ends before its first non-finite point.
pub fn replay_worst(
    study: &Study,
    run: &StudyRun,
    summary: &StudySummary,
) -> anyhow::Result<Vec<ControllerReplay>> {
    let reference = Arc::new(
        study
            .reference()
            .context("building the reference for the replay")?,
    );
    let every = study
        .trace_every
        .max(study.sim.steps.div_ceil(MAX_TRACE_POINTS))
        .max(1);
    let headline = study.headline.as_str();
    // (controller, sample or None for the median plant, batch value, labels)
    type Job<'a> = (usize, Option<usize>, Option<f64>, &'a [String]);
    let mut jobs: Vec<Job> = Vec::new();
    for (ci, cs) in summary.controllers.iter().enumerate() {
        jobs.push((ci, None, None, &[]));
        for p in &cs.replay {
            let r = &run.records[ci][p.sample];
            let batch_value = if r.diverged { None } else { r.get(headline) };
            jobs.push((ci, Some(p.sample), batch_value, &p.labels));
        }
    }
    let nominal = study.nominal_plant();
    let results: Vec<CaseReplay> = jobs
        .par_iter()
        .map(|&(ci, sample, batch_value, labels)| {
            let plant = match sample {
                Some(i) => run.plants[i],
                None => nominal,
            };
            let batch = study.batch(&study.controllers[ci], vec![plant], reference.clone());
            let (m, mut trace) = run_single::<f64>(&batch, 0, Some(every));
            trace.truncate(finite_prefix(&trace));
            let divergence = if m.diverged {
                crate::sim::diverge::divergence::<f64>(&batch, 0)
            } else {
                None
            };
            let replay_value = if m.diverged {
                None
            } else {
                finite_opt(m.get(headline))
            };
            let rel_diff = match (replay_value, finite_opt(batch_value)) {
                (Some(r), Some(b)) => {
                    let d = (r - b).abs();
                    finite_opt(Some(if d == 0.0 {
                        0.0
                    } else {
                        d / r.abs().max(b.abs())
                    }))
                }
                _ => None,
            };
            CaseReplay {
                sample,
                batch_value: finite_opt(batch_value),
                replay_value,
                rel_diff,
                diverged: m.diverged,
                diverged_at: finite_opt(m.diverged_at),
                trace,
                labels: labels.to_vec(),
                divergence,
            }
        })
        .collect();
    let mut out: Vec<ControllerReplay> = Vec::new();
    for ((ci, sample, _, _), r) in jobs.iter().zip(results) {
        if sample.is_none() {
            out.push(ControllerReplay {
                controller: study.controllers[*ci].name.clone(),
                median_plant: r,
                worst: Vec::new(),
            });
        } else {
            out.last_mut().expect("median plant first").worst.push(r);
        }
    }
    Ok(out)
}

/// The length of the leading part of `trace` in which every value is finite.
fn finite_prefix(trace: &[TracePoint]) -> usize {
    let finite = |p: &TracePoint| {
        let pairs = [
            p.q, p.q_ref, p.qd, p.qd_ref, p.e, p.ed, p.tau, p.s, p.k, p.tau_r,
        ];
        let sets = p.xi.iter().chain(&p.theta).flatten();
        [p.t, p.mu, p.x[0], p.x[1], p.x_ref[0], p.x_ref[1]]
            .iter()
            .chain(pairs.iter().flatten())
            .chain(sets)
            .all(|v| v.is_finite())
    };
    trace.iter().position(|p| !finite(p)).unwrap_or(trace.len())
}

// ------------------------------------------------------------------------ units and numbers

/// Display scale and unit of a metric (SI value × scale = displayed value).
pub fn metric_unit(metric: &str) -> (f64, &'static str) {
    let task = metric.starts_with("task.");
    let joint = metric.starts_with("joint");
    if metric == "mu" {
        (1.0, "")
    } else if task && metric.contains(".pos.") {
        (1e3, "mm")
    } else if task && metric.contains(".vel.") {
        (1e3, "mm/s")
    } else if joint && metric.contains(".pos.") {
        (1e3, "mrad")
    } else if joint && metric.contains(".vel.") {
        (1e3, "mrad/s")
    } else if metric.ends_with("tv") {
        (1.0, "N·m/s")
    } else if metric.contains("tau") {
        (1.0, "N·m")
    } else {
        (1.0, "")
    }
}

/// A short description of a metric, e.g. "peak task-space position error".
pub fn metric_description(metric: &str) -> String {
    fn stat(s: &str) -> &str {
        match s {
            "max" => "peak",
            "mean" => "mean",
            "rms" => "RMS",
            other => other,
        }
    }
    fn qty(s: &str) -> &str {
        match s {
            "pos" => "position error",
            "vel" => "velocity error",
            "tau" => "torque",
            other => other,
        }
    }
    let parts: Vec<&str> = metric.split('.').collect();
    match parts.as_slice() {
        ["task", q, s] => format!("{} task-space {}", stat(s), qty(q)),
        ["task", axis, q, s] => format!("{} task-space {axis} {}", stat(s), qty(q)),
        ["tau", "max"] => "peak torque (either joint)".into(),
        ["tau", "rms"] => "RMS torque (both joints)".into(),
        ["tv"] => "torque variation per second, both joints (chattering)".into(),
        ["mu"] => "final adaptive robust gain μ̂".into(),
        [j, "tv"] => format!(
            "joint {} torque variation per second (chattering)",
            j.trim_start_matches("joint")
        ),
        [j, q, s] => format!(
            "{} joint {} {}",
            stat(s),
            j.trim_start_matches("joint"),
            qty(q)
        ),
        _ => metric.to_string(),
    }
}

fn with_unit(metric: &str) -> String {
    match metric_unit(metric).1 {
        "" => metric.to_string(),
        u => format!("{metric} ({u})"),
    }
}

/// About four significant digits; "n/a" when not finite.
pub(crate) fn num(x: f64) -> String {
    if !x.is_finite() {
        return "n/a".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(1e-3..1e6).contains(&a) {
        return format!("{x:.3e}");
    }
    let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    format!("{x:.decimals$}")
}

/// A metric value in its display unit (number only).
fn mval(metric: &str, x: f64) -> String {
    num(x * metric_unit(metric).0)
}

/// A metric value with its unit (in the report's display unit: mm, mrad, N·m, …).
pub fn mval_u(metric: &str, x: f64) -> String {
    match metric_unit(metric).1 {
        "" => mval(metric, x),
        u => format!("{} {u}", mval(metric, x)),
    }
}

/// `num` without trailing zeros ("0.5000" → "0.5", "1.000e-4" → "1e-4").
fn trim_num(s: String) -> String {
    let (mant, exp) = match s.find('e') {
        Some(i) => (s[..i].to_string(), s[i..].to_string()),
        None => (s.clone(), String::new()),
    };
    if !mant.contains('.') {
        return s;
    }
    let m = mant.trim_end_matches('0').trim_end_matches('.');
    format!("{m}{exp}")
}

/// A configuration value (horizon, step, threshold, distribution bound): up to six
/// significant digits, no trailing zeros.
fn plain(x: f64) -> String {
    if !x.is_finite() {
        return "n/a".into();
    }
    let r: f64 = format!("{x:.5e}").parse().unwrap_or(x);
    if r != 0.0 && !(1e-4..1e9).contains(&r.abs()) {
        format!("{r:e}")
    } else {
        format!("{r}")
    }
}

/// Every number in a text (e.g. a distribution's TOML form) written with [`plain`].
fn tidy_numbers(s: &str) -> String {
    let mut out = String::new();
    let mut tok = String::new();
    let flush = |tok: &mut String, out: &mut String| {
        match tok.parse::<f64>() {
            Ok(v) if tok.chars().any(|c| c.is_ascii_digit()) => out.push_str(&plain(v)),
            _ => out.push_str(tok),
        }
        tok.clear();
    };
    for c in s.chars() {
        if c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '+' | '-') {
            tok.push(c);
        } else {
            flush(&mut tok, &mut out);
            out.push(c);
        }
    }
    flush(&mut tok, &mut out);
    out
}

/// A spec threshold in the display unit.
pub(crate) fn threshold(metric: &str, x: f64) -> String {
    let v = plain(x * metric_unit(metric).0);
    match metric_unit(metric).1 {
        "" => v,
        u => format!("{v} {u}"),
    }
}

fn pct(p: f64) -> String {
    format!("{} %", trim_num(num(100.0 * p)))
}

/// "p = 0.0013" or "p < 0.0001".
fn p_is(p: f64) -> String {
    let v = pval(p);
    if v.starts_with('<') {
        format!("p {v}")
    } else {
        format!("p = {v}")
    }
}

/// A p-value as the reports print it: 4 decimals, `< 0.0001` below that.
pub fn pval(p: f64) -> String {
    if !p.is_finite() {
        "n/a".into()
    } else if p < 1e-4 {
        "< 0.0001".into()
    } else {
        format!("{p:.4}")
    }
}

/// (what, unit) of a perturbable parameter, empty for an unknown name.
fn param_info(name: &str) -> (&'static str, &'static str) {
    PARAMS
        .iter()
        .find(|p| p.0 == name)
        .map(|p| (p.1, p.2))
        .unwrap_or(("", ""))
}

pub(crate) fn param_unit(name: &str) -> &'static str {
    param_info(name).1
}

fn param_what(name: &str) -> &'static str {
    param_info(name).0
}

fn mode_text(study: &Study) -> String {
    match study.sim.mode {
        Mode::Continuous => "continuous (the law inside every RK4 stage)".into(),
        Mode::Sampled { every } => {
            format!(
            "sampled: digital controller at {} Hz (every {every} steps), torque held in between",
            plain(study.sim.control_rate.unwrap_or(1.0 / (every as f64 * study.sim.dt)))
        )
        }
    }
}

/// The metrics of the per-controller table: headline, key metrics, peak torque, spec metrics.
fn table_metrics(study: &Study) -> Vec<String> {
    let mut v: Vec<String> = vec![study.headline.clone()];
    let more = KEY_METRICS
        .iter()
        .map(|s| s.to_string())
        .chain(std::iter::once("tau.max".to_string()))
        .chain(study.specs.iter().map(|s| s.metric.clone()));
    for m in more {
        if !v.contains(&m) {
            v.push(m);
        }
    }
    v
}

fn slug(ci: usize, name: &str) -> String {
    let mut s = format!("c{ci}-");
    let mut dash = false;
    for ch in name.chars() {
        if ch.is_ascii_alphanumeric() {
            s.push(ch.to_ascii_lowercase());
            dash = false;
        } else if !dash {
            s.push('-');
            dash = true;
        }
    }
    s.trim_end_matches('-').to_string()
}

/// Non-diverged sample ids of controller `ci` and their values of `metric` (SI).
fn alive_values(run: &StudyRun, ci: usize, metric: &str) -> (Vec<usize>, Vec<f64>) {
    let mut ids = Vec::new();
    let mut vals = Vec::new();
    for (i, r) in run.records[ci].iter().enumerate() {
        if !r.diverged {
            if let Some(v) = r.get(metric).filter(|v| v.is_finite()) {
                ids.push(i);
                vals.push(v);
            }
        }
    }
    (ids, vals)
}

// ------------------------------------------------------------------------ console

/// What a reader must know before trusting the numbers: a discontinuous law run in
/// continuous mode (its chattering and torque are understated), and the step-size
/// self-check (a headline or spec metric that changes by more than the tolerance at dt/2, or
/// the check not performed). One line each; the report puts them at its top and the console
/// summary prints them as warnings.
pub fn trust_warnings(study: &Study, summary: &StudySummary) -> Vec<String> {
    let mut w = Vec::new();
    if matches!(study.sim.mode, Mode::Continuous) {
        for c in study
            .controllers
            .iter()
            .filter(|c| c.kind.is_discontinuous())
        {
            w.push(format!(
                "{} ({}) has a discontinuous law (K·sgn(s)) and runs in continuous mode: the RK4-weighted torque hides its switching inside each step, so its chattering (tv) and torque figures are understated. Run it in sampled mode (sim.mode = \"sampled\" with a control_rate) to see what a digital controller applies.",
                c.name,
                c.kind.name()
            ));
        }
    }
    match &summary.step_check {
        None => w.push(
            "The step-size self-check was not performed (--step-check 0): nothing here says the step dt is small enough.".into(),
        ),
        Some(sc) => {
            for r in &sc.not_converged {
                let change = if r.rel.is_finite() {
                    format!("changes by {:.1e} (relative)", r.rel)
                } else {
                    "cannot be compared".into()
                };
                w.push(format!(
                    "Step-size self-check: {} `{}` {change} between dt = {} s and dt/2 on {} sample(s), beyond the tolerance {:.0e}: reduce sim.dt before trusting it.",
                    r.controller,
                    r.metric,
                    plain(sc.dt),
                    sc.samples,
                    sc.tolerance
                ));
            }
        }
    }
    w
}

/// One line on the step-size self-check for the report and console.
fn step_check_line(summary: &StudySummary) -> String {
    match &summary.step_check {
        None => "not performed".into(),
        Some(sc) => {
            let worst = sc.rows.iter().map(|r| r.rel).fold(0.0_f64, |a, b| {
                if b.is_nan() {
                    f64::INFINITY
                } else {
                    a.max(b)
                }
            });
            format!(
                "{}: largest relative change of {} metric(s) × {} controller(s) between dt = {} s and dt/2 is {:.1e} on {} sample(s) in f64 (tolerance {:.0e})",
                if sc.converged { "converged" } else { "NOT converged" },
                sc.rows.len() / summary.controllers.len().max(1),
                summary.controllers.len(),
                plain(sc.dt),
                worst,
                sc.samples,
                sc.tolerance
            )
        }
    }
}

/// A few lines for the terminal: per controller the headline p50/p95/max, the diverged
/// count, each spec's failure probability with its 95 % interval.
pub fn console_summary(study: &Study, summary: &StudySummary) -> String {
    let mut s = String::new();
    let h = &study.headline;
    let _ = writeln!(
        s,
        "{}: {} samples, {} controller(s), {} in {:.1} s",
        summary.study,
        summary.samples,
        summary.controllers.len(),
        summary.backend,
        summary.seconds
    );
    let _ = writeln!(s, "  step-size self-check: {}", step_check_line(summary));
    for cs in &summary.controllers {
        let hs = cs
            .metrics
            .iter()
            .find(|m| &m.metric == h)
            .and_then(|m| m.summary.as_ref());
        let stats = match hs {
            Some(x) => format!(
                "{h} p50 {}, p95 {}, max {}",
                mval_u(h, x.p50),
                mval_u(h, x.p95),
                mval_u(h, x.max)
            ),
            None => format!("{h}: no statistics (no plant survived)"),
        };
        let _ = writeln!(
            s,
            "  {} [{}]: {stats}; diverged {}/{}",
            cs.name, cs.kind, cs.diverged, cs.samples
        );
        for sp in &cs.specs {
            let p = match &sp.probability {
                Some(p) => format!("P(fail) = {} [{}, {}]", pct(p.p_hat), pct(p.lo), pct(p.hi)),
                None => "P(fail) = n/a".into(),
            };
            let _ = writeln!(
                s,
                "    {}: {p} ({}/{} failed)",
                sp.label, sp.failures, cs.samples
            );
        }
    }
    for w in trust_warnings(study, summary) {
        let _ = writeln!(s, "  warning: {w}");
    }
    s
}

// ------------------------------------------------------------------------ figures

struct FigPlan {
    stem: String,
    caption: String,
    figure: Figure,
}

fn spec_lines(study: &Study, metric: &str) -> Vec<(f64, String)> {
    let scale = metric_unit(metric).0;
    study
        .specs
        .iter()
        .filter(|s| s.metric == metric)
        .flat_map(|s| {
            [s.min, s.max]
                .into_iter()
                .flatten()
                .map(|b| (b * scale, s.label.clone()))
        })
        .collect()
}

/// A spec's pass condition in the report's units (issue 10: `min`, `max` or both).
pub(crate) fn pass_when(metric: &str, min: Option<f64>, max: Option<f64>) -> String {
    match (min, max) {
        (Some(a), Some(b)) => format!(
            "{} ≤ `{metric}` ≤ {}",
            threshold(metric, a),
            threshold(metric, b)
        ),
        (Some(a), None) => format!("`{metric}` ≥ {}", threshold(metric, a)),
        (None, Some(b)) => format!("`{metric}` ≤ {}", threshold(metric, b)),
        (None, None) => format!("`{metric}` (no bound)"),
    }
}

fn bins(n: usize) -> usize {
    ((n as f64).sqrt().ceil() as usize).clamp(5, 40)
}

fn scaled(metric: &str, v: &[f64]) -> Vec<f64> {
    let k = metric_unit(metric).0;
    v.iter().map(|x| x * k).collect()
}

fn plan_figures(
    study: &Study,
    run: &StudyRun,
    summary: &StudySummary,
    replays: &[ControllerReplay],
) -> Vec<FigPlan> {
    let h = study.headline.as_str();
    let hl = with_unit(h);
    let mut plans = Vec::new();
    for (ci, cs) in summary.controllers.iter().enumerate() {
        let sl = slug(ci, &cs.name);
        let (ids, hv) = alive_values(run, ci, h);
        if hv.is_empty() {
            continue;
        }
        let hvs = scaled(h, &hv);
        // Headline histogram and ECDF with the spec thresholds.
        let mut hist = plot::histogram_panel("Histogram", &hl, &hvs, bins(hvs.len()), None);
        hist.vlines = spec_lines(study, h);
        let mut ecdf = plot::ecdf_panel("Empirical CDF", &hl, &hvs, None);
        ecdf.vlines = spec_lines(study, h);
        let mut f = Figure::new(
            format!("{}: {}", cs.name, metric_description(h)),
            vec![hist, ecdf],
            2,
        );
        f.width = 1400;
        f.height = 560;
        // The caption explains dashed lines only where the figure has some.
        let dashed = if spec_lines(study, h).is_empty() {
            ""
        } else {
            " (dashed: spec thresholds on this metric)"
        };
        plans.push(FigPlan {
            stem: format!("{sl}-headline"),
            caption: format!(
                "{}: distribution of {h} over the {} non-diverged plants{dashed}.",
                cs.name,
                hv.len()
            ),
            figure: f,
        });
        // Key metric histograms.
        let panels: Vec<Panel> = ["task.pos.rms", "tau.rms", "tv"]
            .iter()
            .map(|m| {
                let (_, v) = alive_values(run, ci, m);
                let mut p = plot::histogram_panel(
                    &metric_description(m),
                    &with_unit(m),
                    &scaled(m, &v),
                    bins(v.len()),
                    None,
                );
                p.vlines = spec_lines(study, m);
                p
            })
            .collect();
        let mut f = Figure::new(format!("{}: key metrics", cs.name), panels, 3);
        f.width = 1500;
        f.height = 500;
        plans.push(FigPlan {
            stem: format!("{sl}-metrics"),
            caption: format!(
                "{}: histograms of task.pos.rms, tau.rms and tv over the non-diverged plants.",
                cs.name
            ),
            figure: f,
        });
        // Sensitivity: tornado and the top-2 scatter.
        let sens: Vec<(String, f64)> = cs
            .sensitivities
            .iter()
            .filter(|s| s.metric == h)
            .map(|s| {
                (
                    s.parameter.clone(),
                    s.correlation.as_ref().map_or(f64::NAN, |c| c.rho),
                )
            })
            .collect();
        if !sens.is_empty() {
            let mut f = Figure::new(
                format!(
                    "{}: Spearman ρ of each parameter vs {h} (phases: circular–linear R ≥ 0)",
                    cs.name
                ),
                vec![plot::tornado_panel("", &sens)],
                1,
            );
            f.width = 1000;
            f.height = (220 + 45 * sens.len() as u32).clamp(320, 1600);
            plans.push(FigPlan {
                stem: format!("{sl}-sensitivity"),
                caption: format!(
                    "{}: rank correlation of each varying parameter with {h} (blue: larger parameter, larger {h}).",
                    cs.name
                ),
                figure: f,
            });
            let mut order: Vec<&(String, f64)> = sens.iter().collect();
            order.sort_by(|a, b| {
                let ka = if a.1.is_finite() { a.1.abs() } else { -1.0 };
                let kb = if b.1.is_finite() { b.1.abs() } else { -1.0 };
                kb.total_cmp(&ka)
            });
            let panels: Vec<Panel> = order
                .iter()
                .take(2)
                .map(|(p, rho)| {
                    let j = PARAMS.iter().position(|q| q.0 == p).unwrap_or(0);
                    let xs: Vec<f64> = ids.iter().map(|&i| run.rows[i][j]).collect();
                    let unit = param_unit(p);
                    scatter_panel_titled(
                        &format!("{p} (ρ = {})", num(*rho)),
                        &if unit.is_empty() {
                            p.clone()
                        } else {
                            format!("{p} ({unit})")
                        },
                        &hl,
                        &xs,
                        &hvs,
                    )
                })
                .collect();
            let cols = panels.len();
            let mut f = Figure::new(
                format!("{}: {h} vs the strongest parameters", cs.name),
                panels,
                cols,
            );
            f.width = 700 * cols as u32;
            f.height = 560;
            plans.push(FigPlan {
                stem: format!("{sl}-scatter"),
                caption: format!("{}: {h} against the (up to) two parameters with the largest |ρ|, one point per non-diverged plant.", cs.name),
                figure: f,
            });
        }
        // Worst-case traces against the median plant; the replays that diverged apart, up
        // to their divergence (issue 10).
        if let Some(rp) = replays.get(ci) {
            let (div, ok): (Vec<&CaseReplay>, Vec<&CaseReplay>) =
                rp.worst.iter().partition(|w| w.diverged);
            // A plant that diverged in its first step has no trace to draw.
            let div: Vec<&CaseReplay> = div.into_iter().filter(|w| w.trace.len() > 1).collect();
            if !ok.is_empty() {
                plans.push(FigPlan {
                    stem: format!("{sl}-worst"),
                    caption: format!(
                        "{}: f64 replays of {} plants, the worst by {h} and each spec's worst (solid), and the median plant (every distribution at its median; dashed).",
                        cs.name,
                        ok.len()
                    ),
                    figure: worst_figure(
                        &format!("{}: worst cases vs the median plant", cs.name),
                        &rp.median_plant,
                        &ok,
                    ),
                });
            }
            if !div.is_empty() {
                plans.push(FigPlan {
                    stem: format!("{sl}-diverged"),
                    caption: format!(
                        "{}: f64 replays of {} diverged plants up to their divergence (solid; each trace ends at its last finite sample before the step that left the bounds) and the median plant (dashed).",
                        cs.name,
                        div.len()
                    ),
                    figure: worst_figure(
                        &format!("{}: diverged plants vs the median plant", cs.name),
                        &rp.median_plant,
                        &div,
                    ),
                });
            }
        }
    }
    // Several controllers: overlaid ECDF and the paired differences.
    if summary.controllers.len() > 1 {
        let mut p = Panel::new(format!("Empirical CDF of {h}"), hl.clone(), "fraction ≤ x");
        for (ci, cs) in summary.controllers.iter().enumerate() {
            let (_, v) = alive_values(run, ci, h);
            let ecdf = plot::ecdf_panel("", "", &scaled(h, &v), None);
            for s in ecdf.series {
                p.series
                    .push(Series::new(cs.name.clone(), s.xs, s.ys, Style::Step));
            }
        }
        p.vlines = spec_lines(study, h);
        if !p.series.is_empty() {
            let mut f = Figure::new(format!("{h}: all controllers"), vec![p], 1);
            f.width = 1000;
            f.height = 640;
            plans.push(FigPlan {
                stem: "compare-ecdf".into(),
                caption: format!("Empirical CDF of {h} of every controller over its non-diverged plants (same plants for all)."),
                figure: f,
            });
        }
        let mut panels = Vec::new();
        let a = 0;
        for b in 1..summary.controllers.len() {
            let (na, nb) = (&summary.controllers[a].name, &summary.controllers[b].name);
            let mut xa = Vec::new();
            let mut xb = Vec::new();
            for i in 0..run.rows.len() {
                let (ra, rb) = (&run.records[a][i], &run.records[b][i]);
                if ra.diverged || rb.diverged {
                    continue;
                }
                if let (Some(va), Some(vb)) = (ra.get(h), rb.get(h)) {
                    if va.is_finite() && vb.is_finite() {
                        xa.push(va * metric_unit(h).0);
                        xb.push(vb * metric_unit(h).0);
                    }
                }
            }
            if xa.is_empty() {
                continue;
            }
            let d: Vec<f64> = xa.iter().zip(&xb).map(|(x, y)| x - y).collect();
            let mean = d.iter().sum::<f64>() / d.len() as f64;
            let mut hp = plot::histogram_panel(
                &format!("{na} − {nb}, per plant"),
                &format!("difference of {hl}"),
                &d,
                bins(d.len()),
                None,
            );
            hp.vlines = vec![(0.0, "0".into()), (mean, "mean".into())];
            let lo = xa.iter().chain(&xb).copied().fold(f64::INFINITY, f64::min);
            let hi = xa
                .iter()
                .chain(&xb)
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            let mut sp = Panel::new(
                format!("{na} vs {nb}"),
                format!("{nb}: {hl}"),
                format!("{na}: {hl}"),
            );
            sp.series.push(Series::new("plants", xb, xa, Style::Points));
            sp.series.push(Series::new(
                "equal",
                vec![lo, hi],
                vec![lo, hi],
                Style::Dashed,
            ));
            panels.push(hp);
            panels.push(sp);
        }
        if !panels.is_empty() {
            let rows = panels.len() / 2;
            let mut f = Figure::new(
                format!("Paired differences of {h} (same plants)"),
                panels,
                2,
            );
            f.width = 1400;
            f.height = (520 * rows as u32).min(8000);
            plans.push(FigPlan {
                stem: "compare-paired".into(),
                caption: format!(
                    "Paired differences of {h} on the plants where neither controller diverged: negative differences and points below the dashed line favour the first controller."
                ),
                figure: f,
            });
        }
    }
    // issue 14: the Sobol section's figures.
    if let Some(sb) = &summary.sobol {
        for (ci, cs) in summary.controllers.iter().enumerate() {
            for f in super::sobol::figures(sb, ci, &slug(ci, &cs.name)) {
                plans.push(FigPlan {
                    stem: f.stem,
                    caption: f.caption,
                    figure: f.figure,
                });
            }
        }
    }
    plans
}

fn scatter_panel_titled(title: &str, x: &str, y: &str, xs: &[f64], ys: &[f64]) -> Panel {
    plot::scatter_panel(title, x, y, xs, ys)
}

/// The legend label of a replayed plant: its sample id and why it is shown.
fn case_label(w: &CaseReplay) -> String {
    let specs = w.labels.iter().filter(|l| l.starts_with("spec: ")).count();
    let mut tags: Vec<String> = Vec::new();
    if w.labels.iter().any(|l| l == mc::HEADLINE_LABEL) {
        tags.push("headline".into());
    }
    match specs {
        0 => {}
        1 => tags.push("spec".into()),
        n => tags.push(format!("{n} specs")),
    }
    // A replay that diverged says so (its line ends early), the median plant's too.
    if w.diverged || w.labels.iter().any(|l| l == mc::DIVERGED_LABEL) {
        tags.push("diverged".into());
    }
    let name = match w.sample {
        Some(i) => format!("sample {i}"),
        None => "median plant".into(),
    };
    if tags.is_empty() {
        name
    } else {
        format!("{name} ({})", tags.join(", "))
    }
}

/// Traces of replayed plants (solid) against the median plant (dashed): the task-space
/// error, both joint errors and torques, and the norm of the sliding variables.
fn worst_figure(title: &str, median: &CaseReplay, cases: &[&CaseReplay]) -> Figure {
    let mut panels = vec![
        Panel::new("task-space position error |Δx|", "t (s)", "mm"),
        Panel::new("joint 1 error e₁", "t (s)", "mrad"),
        Panel::new("joint 2 error e₂", "t (s)", "mrad"),
        Panel::new("joint 1 torque τ₁", "t (s)", "N·m"),
        Panel::new("joint 2 torque τ₂", "t (s)", "N·m"),
        Panel::new("sliding variables |s| = ‖(s₁, s₂)‖", "t (s)", "mrad/s"),
    ];
    let mut add = |label: String, tr: &[TracePoint], style: Style| {
        let t: Vec<f64> = tr.iter().map(|p| p.t).collect();
        let cols: [Vec<f64>; 6] = [
            tr.iter()
                .map(|p| 1e3 * (p.x[0] - p.x_ref[0]).hypot(p.x[1] - p.x_ref[1]))
                .collect(),
            tr.iter().map(|p| 1e3 * p.e[0]).collect(),
            tr.iter().map(|p| 1e3 * p.e[1]).collect(),
            tr.iter().map(|p| p.tau[0]).collect(),
            tr.iter().map(|p| p.tau[1]).collect(),
            tr.iter().map(|p| 1e3 * p.s[0].hypot(p.s[1])).collect(),
        ];
        for (panel, ys) in panels.iter_mut().zip(cols) {
            panel
                .series
                .push(Series::new(label.clone(), t.clone(), ys, style.clone()));
        }
    };
    add(case_label(median), &median.trace, Style::Dashed);
    for w in cases {
        add(case_label(w), &w.trace, Style::Line);
    }
    let mut f = Figure::new(title, panels, 3);
    f.width = 1500;
    f.height = 900;
    // One legend above the grid: a legend inside each panel needs room above the data
    // (every corner of a trace panel holds data), which doubled the y ranges.
    f.shared_legend = true;
    f
}

fn render_figures(plans: Vec<FigPlan>, dir: &Path) -> Vec<(String, FigOut)> {
    plans
        .into_par_iter()
        .map(|p| {
            let stem = dir.join(&p.stem);
            let res = plot::save(&p.figure, &stem)
                .map_err(|e| e.to_string())
                .and_then(|()| {
                    let mut name = stem.as_os_str().to_owned();
                    name.push(".svg");
                    std::fs::read_to_string(std::path::PathBuf::from(name))
                        .map_err(|e| e.to_string())
                });
            let (svg, error) = match res {
                Ok(s) => (Some(s), None),
                Err(e) => (None, Some(e)),
            };
            (
                p.stem,
                FigOut {
                    caption: p.caption,
                    svg,
                    error,
                },
            )
        })
        .collect()
}

// ------------------------------------------------------------------------ the document

fn how_to_read() -> Vec<String> {
    vec![
        "Every sample is one perturbed two-link arm, its parameters drawn from the distributions listed under *What was run*; every controller ran on the same plants, so comparisons are paired.".into(),
        "A plant *diverged* when a joint error or error rate left the divergence bounds or the state became non-finite. Diverged plants are excluded from every statistic and counted as failures of every spec.".into(),
        "Metric tables: the mean with its 95 % confidence interval (Student t), the standard deviation and percentiles over the non-diverged plants, in mm, mm/s, mrad, N·m and N·m/s. With a single non-diverged plant no interval exists (one value has no variance estimate): the table says \"no interval: n = 1\" and summary.json has null with a note.".into(),
        "Specs: a plant fails a spec when its metric exceeds the threshold (or it diverged). The failure probability is failures / samples with its exact 95 % Clopper–Pearson interval, which stays valid with zero failures (the upper bound is then what the sample size can vouch for).".into(),
        "Sensitivity: Spearman's rank correlation ρ of each varying parameter with a metric, in [−1, 1]; ρ > 0 means plants with a larger parameter tend to have a larger metric. A disturbance phase is cyclic (phase 0.99 lies next to 0.01), so it gets Mardia's circular–linear correlation R in [0, 1] instead (written R = …; no sign, p-value from n·R² ~ χ²₂). \"Significant\" is p < 0.05, not corrected for the number of parameters tested.".into(),
        "Worst cases: the plants with the largest headline metric, replayed in f64 on the CPU with full traces; the relative difference to the batch value checks the batch backend (f32 batches agree to about 1e-5). Each spec's worst plant (closest to failing it, or failing it by the most) and the first diverged plants are replayed too; a diverged plant's trace ends at its last finite sample, and the report says at which step, and which joint left its bound.".into(),
        "Paired comparison: the difference first − other on each plant where neither diverged; a negative mean difference and a fraction above 50 % favour the first controller.".into(),
    ]
}

fn plant_section(toml: &str) -> String {
    let start = toml.find("\n[plant]").map(|i| i + 1).unwrap_or(0);
    let rest = &toml[start..];
    let end = rest[1..].find("\n[").map(|i| i + 1).unwrap_or(rest.len());
    rest[..end].trim_end().to_string()
}

fn build_doc(
    study: &Study,
    summary: &StudySummary,
    replays: &[ControllerReplay],
    figs: &HashMap<String, FigOut>,
    toml: &str,
    provenance: &Provenance,
) -> Vec<Block> {
    let h = summary.headline.as_str();
    let mut d: Vec<Block> = Vec::new();
    let fig = |d: &mut Vec<Block>, stem: String| {
        if figs.contains_key(&stem) {
            d.push(Block::Fig(stem));
        }
    };
    d.push(Block::H(
        1,
        format!("Robustness study: {}", summary.study),
        "top".into(),
    ));
    if !study.description.is_empty() {
        d.push(Block::P(study.description.clone()));
    }
    for w in trust_warnings(study, summary) {
        d.push(Block::Note(format!("Warning: {w}")));
    }
    d.push(Block::H(
        2,
        "How to read this report".into(),
        "how-to-read".into(),
    ));
    d.push(Block::List(how_to_read()));

    // What was run.
    d.push(Block::H(2, "What was run".into(), "run".into()));
    let ctrl_list = summary
        .controllers
        .iter()
        .map(|c| format!("{} ({})", c.name, c.kind))
        .collect::<Vec<_>>()
        .join(", ");
    let b = &study.sim.bounds;
    let rows = vec![
        vec!["study".into(), summary.study.clone()],
        vec!["samples".into(), summary.samples.to_string()],
        vec!["seed".into(), summary.seed.to_string()],
        vec!["sampling method".into(), summary.method.clone()],
        vec!["backend".into(), summary.backend.clone()],
        vec!["wall time".into(), format!("{} s", num(summary.seconds))],
        vec!["horizon".into(), format!("{} s", plain(study.sim.horizon))],
        vec![
            "step dt".into(),
            format!("{} s ({} RK4 steps)", plain(study.sim.dt), study.sim.steps),
        ],
        vec!["controller mode".into(), mode_text(study)],
        vec!["step-size self-check".into(), step_check_line(summary)],
        vec![
            "divergence bounds".into(),
            format!(
                "|e| > {} rad or |ė| > {} rad/s",
                plain(b.e_max),
                plain(b.ed_max)
            ),
        ],
        vec!["controllers".into(), ctrl_list],
        vec![
            "headline metric".into(),
            format!("`{h}`: {}", metric_description(h)),
        ],
        vec![
            "worst cases replayed".into(),
            format!(
                "{} per controller by the headline metric, each spec's worst plant and the first {} diverged plants",
                study.worst, study.worst
            ),
        ],
        // issue 11: the actuator and sensor stage.
        vec!["digital implementation".into(), study.digital_summary()],
    ];
    let mut rows = rows;
    rows.extend(provenance.rows().into_iter().map(|(k, v)| vec![k, v]));
    d.push(Block::Table {
        head: vec!["".into(), "".into()],
        rows,
    });
    if let Some(sc) = &summary.step_check {
        d.push(Block::H(
            3,
            "Step-size self-check".into(),
            "step-check".into(),
        ));
        d.push(Block::P(format!(
            "The first {} sample(s) rerun in f64 on the CPU at dt = {} s and at dt/2; per controller and metric the largest relative change |a − b| / max(|a|, |b|) over those samples. Converged when every change is ≤ {:.0e}: {}.",
            sc.samples,
            plain(sc.dt),
            sc.tolerance,
            if sc.converged { "yes" } else { "*no*" }
        )));
        let rows = sc
            .rows
            .iter()
            .map(|r| {
                vec![
                    r.controller.clone(),
                    format!("`{}`", r.metric),
                    num(r.at_dt),
                    num(r.at_half),
                    if r.rel.is_finite() {
                        format!("{:.1e}", r.rel)
                    } else {
                        "∞".into()
                    },
                ]
            })
            .collect();
        d.push(Block::Table {
            head: [
                "controller",
                "metric (SI units)",
                "at dt",
                "at dt/2",
                "rel. change",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        });
    }
    d.push(Block::H(
        3,
        "Varying plant parameters".into(),
        "parameters".into(),
    ));
    if summary.varying_parameters.is_empty() {
        d.push(Block::Note(
            "No plant parameter varies: every sample is the same plant.".into(),
        ));
    } else {
        let rows = summary
            .varying_parameters
            .iter()
            .map(|p| {
                let j = PARAMS.iter().position(|q| q.0 == p).unwrap_or(0);
                vec![
                    format!("`{p}`"),
                    param_what(p).to_string(),
                    param_unit(p).to_string(),
                    tidy_numbers(&format!("{}", study.dists[j])),
                ]
            })
            .collect();
        d.push(Block::Table {
            head: vec![
                "parameter".into(),
                "what".into(),
                "unit".into(),
                "distribution".into(),
            ],
            rows,
        });
    }
    d.push(Block::P(
        "The plant section of the resolved study (fixed parameters included; the whole file is study.resolved.toml):".into(),
    ));
    d.push(Block::Code(plant_section(toml)));

    // Per controller.
    for (ci, cs) in summary.controllers.iter().enumerate() {
        controller_section(&mut d, study, summary, cs, ci, replays.get(ci), &fig);
    }

    // Comparisons.
    if !summary.comparisons.is_empty() {
        d.push(Block::H(2, "Paired comparison".into(), "comparison".into()));
        d.push(Block::P(format!(
            "Differences first − other on the plants where neither controller diverged ({} is the first controller).",
            summary.controllers[0].name
        )));
        let mut rows = Vec::new();
        for c in &summary.comparisons {
            let (mean, ci, p, frac, n) = match &c.difference {
                Some(x) => (
                    mval(&c.metric, x.mean),
                    format!(
                        "[{}, {}]",
                        mval(&c.metric, x.ci95[0]),
                        mval(&c.metric, x.ci95[1])
                    ),
                    pval(x.p_value),
                    pct(x.frac_first_smaller),
                    x.n.to_string(),
                ),
                None => (
                    "n/a".into(),
                    "n/a".into(),
                    "n/a".into(),
                    "n/a".into(),
                    "< 2".into(),
                ),
            };
            rows.push(vec![
                format!("{} − {}", c.a, c.b),
                format!("`{}`", c.metric),
                metric_unit(&c.metric).1.to_string(),
                n,
                mean,
                ci,
                p,
                frac,
            ]);
        }
        d.push(Block::Table {
            head: vec![
                "a − b".into(),
                "metric".into(),
                "unit".into(),
                "pairs".into(),
                "mean difference".into(),
                "95 % CI".into(),
                "p (paired t)".into(),
                "plants where a is lower".into(),
            ],
            rows,
        });
        for c in summary.comparisons.iter().filter(|c| c.metric == h) {
            d.push(Block::P(comparison_sentence(c)));
        }
        fig(&mut d, "compare-ecdf".into());
        fig(&mut d, "compare-paired".into());
    }

    // issue 15: the subset-simulation section (self-contained, report/subset.rs).
    push_pieces(
        &mut d,
        crate::report::subset::section(&summary.subset),
        &fig,
    );

    // Figures that could not be rendered.
    let mut failed: Vec<String> = figs
        .iter()
        .filter_map(|(k, f)| f.error.as_ref().map(|e| format!("{k}: {e}")))
        .collect();
    if !failed.is_empty() {
        failed.sort();
        d.push(Block::H(
            2,
            "Figures that could not be rendered".into(),
            "figure-errors".into(),
        ));
        d.push(Block::List(failed));
    }

    d.push(Block::H(
        2,
        "Appendix: the resolved study".into(),
        "appendix".into(),
    ));
    d.push(Block::Details(
        "study.resolved.toml".into(),
        toml.to_string(),
    ));
    d
}

fn comparison_sentence(c: &mc::Comparison) -> String {
    let m = &c.metric;
    match &c.difference {
        None => format!(
            "{} and {} cannot be compared on `{m}`: fewer than 2 plants where neither diverged.",
            c.a, c.b
        ),
        Some(x) => {
            let sig = if x.ci95[0] > 0.0 || x.ci95[1] < 0.0 {
                "the 95 % interval excludes zero"
            } else {
                "the 95 % interval includes zero"
            };
            format!(
                "{} has a lower `{m}` than {} on {} of the same {} plants (neither diverged){}; mean difference {} − {} = {} [{}, {}] (95 % CI), {}, {sig}.",
                c.a,
                c.b,
                pct(x.frac_first_smaller),
                x.n,
                if x.frac_first_smaller < 0.5 {
                    format!(", i.e. {} is lower or equal on {}", c.b, pct(1.0 - x.frac_first_smaller))
                } else {
                    String::new()
                },
                c.a,
                c.b,
                mval_u(m, x.mean),
                mval(m, x.ci95[0]),
                mval(m, x.ci95[1]),
                p_is(x.p_value)
            )
        }
    }
}

fn controller_section(
    d: &mut Vec<Block>,
    study: &Study,
    summary: &StudySummary,
    cs: &ControllerSummary,
    ci: usize,
    replay: Option<&ControllerReplay>,
    fig: &dyn Fn(&mut Vec<Block>, String),
) {
    let h = summary.headline.as_str();
    let sl = slug(ci, &cs.name);
    let n = cs.samples;
    d.push(Block::H(
        2,
        format!("Controller {} ({})", cs.name, cs.kind),
        sl.clone(),
    ));
    let all_diverged = n > 0 && cs.diverged == n;
    if all_diverged {
        d.push(Block::Note(format!(
            "Every plant diverged ({} of {n}): there are no statistics to show, and every spec failed on every plant.",
            cs.diverged
        )));
    } else if cs.diverged > 0 {
        let shown: Vec<String> = cs
            .diverged_ids
            .iter()
            .take(20)
            .map(|i| i.to_string())
            .collect();
        let more = if cs.diverged_ids.len() > 20 {
            ", …"
        } else {
            ""
        };
        d.push(Block::Note(format!(
            "{} of {n} plants diverged (samples {}{more}). Diverged plants are excluded from the statistics below and counted as failures of every spec.",
            cs.diverged,
            shown.join(", ")
        )));
    } else {
        d.push(Block::P(format!(
            "No plant diverged (0 of {n}). (A diverged plant would be excluded from the statistics and counted as a failure of every spec.)"
        )));
    }

    // Key metrics.
    if !all_diverged {
        d.push(Block::H(3, "Key metrics".into(), format!("{sl}-metrics")));
        let mut rows = Vec::new();
        for m in table_metrics(study) {
            let unit = metric_unit(&m).1.to_string();
            let s = cs
                .metrics
                .iter()
                .find(|x| x.metric == m)
                .and_then(|x| x.summary.as_ref());
            let mut row = vec![format!("`{m}`"), metric_description(&m), unit];
            match s {
                Some(s) => {
                    row.push(s.n.to_string());
                    row.push(match s.mean_ci95 {
                        Some(ci) => format!(
                            "{} [{}, {}]",
                            mval(&m, s.mean),
                            mval(&m, ci[0]),
                            mval(&m, ci[1])
                        ),
                        None => format!("{} (no interval: n = 1)", mval(&m, s.mean)),
                    });
                    // One value has no spread estimate: no sd either (summary.json keeps 0).
                    row.push(if s.n < 2 {
                        "n/a".into()
                    } else {
                        mval(&m, s.sd)
                    });
                    for v in [s.p5, s.p50, s.p95, s.p99, s.max] {
                        row.push(mval(&m, v));
                    }
                }
                None => row.extend(std::iter::repeat_n("n/a".to_string(), 8)),
            }
            rows.push(row);
        }
        d.push(Block::Table {
            head: [
                "metric",
                "what",
                "unit",
                "n",
                "mean [95 % CI]",
                "sd",
                "p5",
                "p50",
                "p95",
                "p99",
                "max",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect(),
            rows,
        });
    }

    // Specs.
    d.push(Block::H(3, "Specs".into(), format!("{sl}-specs")));
    if cs.specs.is_empty() {
        d.push(Block::P("The study defines no spec.".into()));
    } else {
        let rows = cs
            .specs
            .iter()
            .map(|sp| {
                let (p, int) = match &sp.probability {
                    Some(p) => (pct(p.p_hat), format!("[{}, {}]", pct(p.lo), pct(p.hi))),
                    None => ("n/a".into(), "n/a".into()),
                };
                vec![
                    sp.label.clone(),
                    pass_when(&sp.metric, sp.min, sp.max),
                    format!("{} / {n}", sp.failures),
                    p,
                    int,
                ]
            })
            .collect();
        d.push(Block::Table {
            head: vec![
                "spec".into(),
                "pass when".into(),
                "failures / samples".into(),
                "failure probability".into(),
                "95 % CI (Clopper–Pearson)".into(),
            ],
            rows,
        });
        for sp in &cs.specs {
            if let (0, Some(p)) = (sp.failures, &sp.probability) {
                d.push(Block::P(format!(
                    "No failure of \"{}\" in {n} plants: its failure probability is below {} with 95 % confidence.",
                    sp.label,
                    pct(p.hi)
                )));
            }
        }
    }
    if all_diverged {
        if let Some(t) = replay.and_then(|r| r.median_plant.diverged_at) {
            d.push(Block::P(format!(
                "The median plant (every distribution at its median) diverges too under {}, at t = {} s (f64 replay).",
                cs.name,
                num(t)
            )));
        }
        return;
    }
    fig(d, format!("{sl}-headline"));
    fig(d, format!("{sl}-metrics"));

    // Sensitivity.
    d.push(Block::H(
        3,
        "What drives the error: sensitivity".into(),
        format!("{sl}-sensitivity"),
    ));
    let mut sens: Vec<&mc::Sensitivity> =
        cs.sensitivities.iter().filter(|s| s.metric == h).collect();
    if sens.is_empty() {
        d.push(Block::P(
            "No plant parameter varies, so there is no sensitivity to rank.".into(),
        ));
    } else {
        let key = |s: &mc::Sensitivity| s.correlation.as_ref().map_or(-1.0, |c| c.rho.abs());
        sens.sort_by(|a, b| key(b).total_cmp(&key(a)));
        let rows = sens
            .iter()
            .enumerate()
            .map(|(r, s)| match &s.correlation {
                Some(c) => vec![
                    (r + 1).to_string(),
                    format!("`{}`", s.parameter),
                    corr_cell(s, c, 3),
                    pval(c.p_value),
                    if c.p_value < 0.05 { "yes" } else { "no" }.into(),
                ],
                None => vec![
                    (r + 1).to_string(),
                    format!("`{}`", s.parameter),
                    "n/a".into(),
                    "n/a".into(),
                    "n/a".into(),
                ],
            })
            .collect();
        d.push(Block::P(format!(
            "Spearman rank correlation ρ of each varying parameter with `{h}`, strongest first (a phase is cyclic, so a rank of it means nothing: phases get Mardia's circular–linear correlation R in [0, 1] instead, which has no sign):"
        )));
        d.push(Block::Table {
            head: vec![
                "rank".into(),
                "parameter".into(),
                "ρ (R: phase)".into(),
                "p".into(),
                "significant at 5 %".into(),
            ],
            rows,
        });
        let top = sens
            .first()
            .and_then(|s| s.correlation.as_ref().map(|c| (s, c)));
        d.push(Block::P(match top {
            Some((s, c)) if c.p_value < 0.05 && s.measure == mc::CIRCULAR_LINEAR => format!(
                "The strongest driver of `{h}` is the phase `{}` (circular–linear R = {:.3}, {}): `{h}` depends on where in its cycle the phase lies.",
                s.parameter,
                c.rho,
                p_is(c.p_value),
            ),
            Some((s, c)) if c.p_value < 0.05 => format!(
                "The strongest driver of `{h}` is `{}` (ρ = {:+.3}, {}): plants with a {} `{}` tend to have a {} `{h}`.",
                s.parameter,
                c.rho,
                p_is(c.p_value),
                if c.rho > 0.0 { "larger" } else { "smaller" },
                s.parameter,
                "larger"
            ),
            Some(_) => format!("No parameter has a significant rank correlation with `{h}` at the 5 % level."),
            None => format!("The correlations with `{h}` are undefined (too few plants or a constant metric)."),
        }));
        // ρ against every key metric.
        let mut metrics: Vec<String> = Vec::new();
        for s in &cs.sensitivities {
            if !metrics.contains(&s.metric) {
                metrics.push(s.metric.clone());
            }
        }
        let params: Vec<String> = sens.iter().map(|s| s.parameter.clone()).collect();
        let rows = params
            .iter()
            .map(|p| {
                let mut row = vec![format!("`{p}`")];
                for m in &metrics {
                    let c = cs
                        .sensitivities
                        .iter()
                        .find(|s| &s.parameter == p && &s.metric == m)
                        .and_then(|s| s.correlation.as_ref());
                    row.push(match c {
                        Some(c) => {
                            let s = cs
                                .sensitivities
                                .iter()
                                .find(|s| &s.parameter == p && &s.metric == m)
                                .expect("found above");
                            let star = if c.p_value < 0.05 { " *" } else { "" };
                            format!("{}{star}", corr_cell(s, c, 2))
                        }
                        None => "n/a".into(),
                    });
                }
                row
            })
            .collect();
        d.push(Block::P(
            "ρ against every key metric (R for a phase; * : p < 0.05):".into(),
        ));
        let mut head = vec!["parameter".to_string()];
        head.extend(metrics.iter().map(|m| format!("`{m}`")));
        d.push(Block::Table { head, rows });
        fig(d, format!("{sl}-sensitivity"));
        fig(d, format!("{sl}-scatter"));
    }

    // issue 14: Sobol indices beside the Spearman table.
    if let Some(sb) = &summary.sobol {
        push_pieces(d, super::sobol::section(sb, ci, &sl), fig);
    }

    // Worst cases.
    d.push(Block::H(3, "Worst cases".into(), format!("{sl}-worst")));
    if cs.worst.is_empty() {
        d.push(Block::P(
            "No worst case to show (no non-diverged plant, or the study asks for none).".into(),
        ));
        // issue 10: the diverged plants are still shown.
        push_pieces(d, super::worst::section(study, cs, replay, &sl), fig);
        return;
    }
    let vary: Vec<String> = cs.worst[0]
        .parameters
        .iter()
        .map(|(p, _)| p.clone())
        .collect();
    let mut head = vec!["rank".to_string(), "sample".into(), format!("{h} (batch)")];
    head.extend(vary.iter().map(|p| match param_unit(p) {
        "" => format!("`{p}`"),
        u => format!("`{p}` ({u})"),
    }));
    head.push(format!("{h} (f64 replay)"));
    head.push("relative difference".into());
    let rows = cs
        .worst
        .iter()
        .enumerate()
        .map(|(r, w)| {
            let mut row = vec![
                (r + 1).to_string(),
                w.sample.to_string(),
                mval_u(h, w.value),
            ];
            row.extend(w.parameters.iter().map(|(_, v)| num(*v)));
            let rp = replay.and_then(|rp| rp.worst.iter().find(|x| x.sample == Some(w.sample)));
            match rp {
                Some(x) => {
                    row.push(match (x.replay_value, x.diverged) {
                        (Some(v), _) => mval_u(h, v),
                        (None, true) => "diverged".into(),
                        (None, false) => "n/a".into(),
                    });
                    row.push(x.rel_diff.map_or("n/a".into(), |v| format!("{v:.1e}")));
                }
                None => {
                    row.push("not replayed".into());
                    row.push("n/a".into());
                }
            }
            row
        })
        .collect();
    d.push(Block::P(format!(
        "The {} plants with the largest `{h}` (sample ids are the `sample` column of samples.csv), replayed in f64 on the CPU:",
        cs.worst.len()
    )));
    d.push(Block::Table { head, rows });
    if let Some(rp) = replay {
        let diffs: Vec<f64> = rp.worst.iter().filter_map(|w| w.rel_diff).collect();
        let max = diffs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if diffs.is_empty() {
            d.push(Block::Note(
                "The replay check has no value: the f64 replays diverged.".into(),
            ));
        } else {
            d.push(Block::P(format!(
                "Replay check: the largest relative difference between the batch value ({}) and the f64 CPU replay is {max:.1e} over {} case(s).",
                summary.backend,
                diffs.len()
            )));
        }
        let nom = &rp.median_plant;
        d.push(Block::P(match (nom.replay_value, nom.diverged_at) {
            (Some(v), _) => format!(
                "The median plant (every distribution at its median; not necessarily the paper's nominal robot) gives `{h}` = {} under {}.",
                mval_u(h, v),
                cs.name
            ),
            (None, Some(t)) => format!(
                "The median plant diverged under {} at t = {} s.",
                cs.name,
                num(t)
            ),
            (None, None) => format!("The median plant gives no `{h}` under {}.", cs.name),
        }));
    }
    fig(d, format!("{sl}-worst"));
    // issue 10: each spec's worst plant and the first diverged plants.
    push_pieces(d, super::worst::section(study, cs, replay, &sl), fig);
}

// ------------------------------------------------------------------------ rendering

/// A correlation in a table: `+0.123` for Spearman's ρ, `R = 0.123` for a phase's
/// circular–linear R (unsigned), with `digits` decimals.
fn corr_cell(s: &mc::Sensitivity, c: &crate::stats::Correlation, digits: usize) -> String {
    if s.measure == mc::CIRCULAR_LINEAR {
        format!("R = {:.*}", digits, c.rho)
    } else {
        format!("{:+.*}", digits, c.rho)
    }
}

// ------------------------------------------------------------------------ summary.json

#[derive(Serialize)]
struct SummaryFile<'a> {
    schema: &'static str,
    study_toml: &'a str,
    summary: &'a StudySummary,
    worst_replay: &'a [ControllerReplay],
    nulls: &'static str,
    // issue 10: which afsmc, when, where, how.
    provenance: &'a Provenance,
}

/// Paths of the non-finite numbers of a summary (they would be written as `null`).
fn non_finite(summary: &StudySummary) -> Vec<String> {
    let mut bad = Vec::new();
    let mut chk = |path: String, v: f64| {
        if !v.is_finite() {
            bad.push(path);
        }
    };
    chk("seconds".into(), summary.seconds);
    for cs in &summary.controllers {
        let c = &cs.name;
        for m in &cs.metrics {
            if let Some(s) = &m.summary {
                let vals = [
                    s.mean, s.sd, s.min, s.p1, s.p5, s.p25, s.p50, s.p75, s.p95, s.p99, s.max,
                ];
                let ci = s.mean_ci95.unwrap_or([0.0; 2]);
                let vals = vals.iter().chain(&ci).copied();
                for v in vals {
                    chk(format!("{c}.metrics.{}", m.metric), v);
                }
            }
        }
        for sp in &cs.specs {
            for (k, b) in [("min", sp.min), ("max", sp.max)] {
                if let Some(b) = b {
                    chk(format!("{c}.specs.{}.{k}", sp.label), b);
                }
            }
            if let Some(p) = &sp.probability {
                for v in [p.p_hat, p.lo, p.hi] {
                    chk(format!("{c}.specs.{}.probability", sp.label), v);
                }
            }
        }
        for s in &cs.sensitivities {
            if let Some(r) = &s.correlation {
                for v in [r.rho, r.p_value] {
                    chk(format!("{c}.sensitivities.{}.{}", s.parameter, s.metric), v);
                }
            }
        }
        for w in &cs.worst {
            chk(format!("{c}.worst.{}.value", w.sample), w.value);
            for (p, v) in &w.parameters {
                chk(format!("{c}.worst.{}.{p}", w.sample), *v);
            }
        }
        // issue 10: each spec's worst plant.
        for w in &cs.spec_worst {
            for (k, v) in [("value", w.value), ("excess", w.excess)] {
                chk(format!("{c}.spec_worst.{}.{k}", w.label), v);
            }
        }
    }
    for cmp in &summary.comparisons {
        if let Some(x) = &cmp.difference {
            for v in [
                x.mean,
                x.sd,
                x.ci95[0],
                x.ci95[1],
                x.p_value,
                x.frac_first_smaller,
            ] {
                chk(format!("comparisons.{}-{}.{}", cmp.a, cmp.b, cmp.metric), v);
            }
        }
    }
    bad.dedup();
    bad
}

// issue 10: samples.csv's column dictionary (units stay out of the header, so pandas reads
// the csv as is).

/// The schema tag of `samples.columns.json`.
pub const SAMPLES_COLUMNS_SCHEMA: &str = "afsmc.samples.columns/1";

/// One column of `samples.csv` as `samples.columns.json` describes it.
#[derive(Debug, Clone, Serialize)]
pub struct CsvColumn {
    pub name: String,
    /// The SI unit of the csv's values ("" for a dimensionless or non-numeric column).
    pub unit: String,
    pub meaning: String,
    /// Metrics only: the unit the report prints them in, and the factor from `unit` to it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report_unit: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report_scale: Option<f64>,
}

/// The SI unit a metric is stored in (samples.csv, summary.json); `metric_unit` gives the
/// report's scaled unit.
fn metric_si_unit(metric: &str) -> &'static str {
    match metric_unit(metric).1 {
        "mm" => "m",
        "mm/s" => "m/s",
        "mrad" => "rad",
        "mrad/s" => "rad/s",
        u => u,
    }
}

/// Every column of `samples.csv`, in the header's order (the names are taken from
/// `mc::samples_csv_header`, so the two cannot drift apart).
pub fn samples_columns(study: &Study) -> Vec<CsvColumn> {
    let metrics = crate::sim::metrics::METRIC_NAMES;
    mc::samples_csv_header(study)
        .trim_end()
        .split(',')
        .map(|name| {
            let col = |unit: &str, meaning: String| CsvColumn {
                name: name.to_string(),
                unit: unit.to_string(),
                meaning,
                report_unit: None,
                report_scale: None,
            };
            if let Some(p) = PARAMS.iter().find(|p| p.0 == name) {
                col(p.2, format!("sampled plant parameter: {}", p.1))
            } else if metrics.contains(&name) {
                let (scale, unit) = metric_unit(name);
                CsvColumn {
                    report_unit: Some(unit.to_string()),
                    report_scale: Some(scale),
                    ..col(
                        metric_si_unit(name),
                        format!(
                            "metric: {} (empty when the plant diverged)",
                            metric_description(name)
                        ),
                    )
                }
            } else {
                let meaning = match name {
                    "controller" => {
                        "controller name ([controller] or [[compare]] name; ',' written as ';')"
                    }
                    "sample" => "sample id, 0-based, in the whole study",
                    "diverged" => {
                        "1 when the plant diverged (its metric cells are then empty), else 0"
                    }
                    "diverged_at" => "time at which the plant diverged (empty when it did not)",
                    "matrix" => "Saltelli design matrix of the row (A, B or AB_i)",
                    "base" => "base row of the Saltelli design",
                    _ => "",
                };
                col(if name == "diverged_at" { "s" } else { "" }, meaning.into())
            }
        })
        .collect()
}

/// The text of `samples.columns.json`.
pub fn samples_columns_json(study: &Study) -> anyhow::Result<String> {
    #[derive(Serialize)]
    struct Doc {
        schema: &'static str,
        file: &'static str,
        columns: Vec<CsvColumn>,
    }
    let doc = Doc {
        schema: SAMPLES_COLUMNS_SCHEMA,
        file: "samples.csv",
        columns: samples_columns(study),
    };
    Ok(serde_json::to_string_pretty(&doc)? + "\n")
}

/// The text of `summary.json`.
pub fn summary_json(
    study_toml: &str,
    summary: &StudySummary,
    replays: &[ControllerReplay],
    provenance: &Provenance,
) -> anyhow::Result<String> {
    let file = SummaryFile {
        schema: mc::SUMMARY_SCHEMA,
        study_toml,
        summary,
        worst_replay: replays,
        nulls: NULLS_NOTE,
        provenance,
    };
    Ok(serde_json::to_string_pretty(&file)? + "\n")
}

// ------------------------------------------------------------------------ write_all

/// Write the whole study output into `out/` (see the module docs for the files and their
/// order). `log` receives one line per file written (and warnings). Replays the worst cases
/// in f64 on the CPU (cost: `(worst + 1) × controllers` single-plant runs with traces).
///
/// A figure that cannot be rendered is logged and listed in the report instead of failing
/// the run; any I/O error on the other files is returned.
pub fn write_all(
    study: &Study,
    run: &StudyRun,
    summary: &StudySummary,
    out: &Path,
    log: &dyn Fn(&str),
) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let put = |name: &str, text: &str| -> anyhow::Result<()> {
        let p = out.join(name);
        write_atomic_str(&p, text).with_context(|| format!("writing {}", p.display()))?;
        log(&format!("wrote {}", p.display()));
        Ok(())
    };
    let toml = study.resolved_toml();
    put("study.resolved.toml", &toml)?;
    {
        // Streamed: at 10⁶ samples the text is about 1 GB (issue 12).
        let p = out.join("samples.csv");
        crate::atomic::write_atomic_with(&p, &mut |w| mc::write_samples_csv(study, run, w))
            .with_context(|| format!("writing {}", p.display()))?;
        log(&format!("wrote {}", p.display()));
    }
    put("samples.columns.json", &samples_columns_json(study)?)?;

    log("replaying the worst cases in f64 on the CPU");
    let replays = replay_worst(study, run, summary)?;
    let bad = non_finite(summary);
    if !bad.is_empty() {
        log(&format!(
            "warning: summary.json: non-finite values written as null at {}",
            bad.join(", ")
        ));
    }
    let provenance = Provenance::collect(&run.backend);
    put(
        "summary.json",
        &summary_json(&toml, summary, &replays, &provenance)?,
    )?;

    let fig_dir = out.join("figures");
    std::fs::create_dir_all(&fig_dir).with_context(|| format!("creating {}", fig_dir.display()))?;
    let plans = plan_figures(study, run, summary, &replays);
    let mut rendered = render_figures(plans, &fig_dir);
    rendered.sort_by(|a, b| a.0.cmp(&b.0));
    for (stem, f) in &rendered {
        match &f.error {
            None => log(&format!(
                "wrote {}.{{png,svg}}",
                fig_dir.join(stem).display()
            )),
            Some(e) => log(&format!("warning: figure {stem} not rendered: {e}")),
        }
    }
    let figs: HashMap<String, FigOut> = rendered.into_iter().collect();

    let doc = build_doc(study, summary, &replays, &figs, &toml, &provenance);
    put("report.md", &render_md(&doc, &figs))?;
    put(
        "report.html",
        &render_html(&doc, &figs, &format!("Robustness study: {}", summary.study)),
    )?;
    Ok(())
}

// ------------------------------------------------------------------------ tests

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::doc::inline_svg;
    use crate::sim::cpu::{CpuBackend, Precision};

    const TWO: &str = r#"
name = "tiny"
description = "two varying parameters, two controllers"
[sim]
horizon = 0.5
dt = 1e-4
[plant]
m2 = { pct = 20 }
dist_amp1 = { uniform = [0.5, 2.0] }
[controller]
kind = "afsmc"
[[compare]]
name = "afsmc"
[[compare]]
name = "smc-fixed K=5"
kind = "smc-fixed"
K = [5.0, 5.0]
[monte_carlo]
samples = 24
seed = 7
[[spec]]
metric = "task.pos.max"
max = 5e-4
label = "max task-space position error ≤ 0.5 mm"
[report]
worst = 2
trace_every = 10
"#;

    const DIVERGE: &str = r#"
name = "all-diverge"
[sim]
horizon = 0.5
dt = 1e-4
divergence_error = 1e-3
[plant]
e0_1 = { uniform = [0.01, 0.02] }
m1 = { pct = 10 }
[controller]
kind = "afsmc"
[monte_carlo]
samples = 12
seed = 3
[[spec]]
metric = "task.pos.max"
max = 5e-4
"#;

    /// The fields that are `Option`s (null when a statistic does not exist).
    const OPTIONAL: &[&str] = &[
        "summary",
        "mean_ci95",
        "step_check",
        "git_commit",
        "probability",
        "correlation",
        "difference",
        "sample",
        "batch_value",
        "replay_value",
        "rel_diff",
        "diverged_at",
        "divergence",
    ];

    fn nulls_of(v: &serde_json::Value, key: &str, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Null => out.push(key.to_string()),
            serde_json::Value::Array(a) => a.iter().for_each(|x| nulls_of(x, key, out)),
            serde_json::Value::Object(o) => o.iter().for_each(|(k, x)| nulls_of(x, k, out)),
            _ => {}
        }
    }

    fn tmpdir(tag: &str) -> std::path::PathBuf {
        let d =
            std::env::temp_dir().join(format!("afsmc-study-report-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn run(src: &str) -> (Study, StudyRun, StudySummary) {
        let study = Study::from_toml(src).expect("valid study");
        let be = CpuBackend::new(Precision::F32);
        let run = mc::run_study(&study, study.samples, &be, &|_, _| {}).expect("run");
        let summary = mc::summarize(&study, &run);
        (study, run, summary)
    }

    #[test]
    fn writes_every_file_for_two_controllers() {
        let (study, run, summary) = run(TWO);
        assert_eq!(study.controllers.len(), 2);
        let out = tmpdir("two");
        let lines = std::sync::Mutex::new(Vec::<String>::new());
        write_all(&study, &run, &summary, &out, &|l| {
            lines.lock().unwrap().push(l.to_string())
        })
        .unwrap();
        let lines = lines.into_inner().unwrap();
        assert!(!lines.iter().any(|l| l.contains("warning")), "{lines:?}");
        for f in [
            "study.resolved.toml",
            "samples.csv",
            "summary.json",
            "report.md",
            "report.html",
        ] {
            assert!(out.join(f).is_file(), "{f} missing");
        }
        // Figures: PNG and SVG of each.
        for stem in [
            "c0-afsmc-headline",
            "c0-afsmc-metrics",
            "c0-afsmc-sensitivity",
            "c0-afsmc-scatter",
            "c0-afsmc-worst",
            "c1-smc-fixed-k-5-headline",
            "compare-ecdf",
            "compare-paired",
        ] {
            for ext in ["png", "svg"] {
                let p = out.join("figures").join(format!("{stem}.{ext}"));
                assert!(p.is_file(), "{} missing", p.display());
            }
        }
        // No temp files left behind.
        for e in std::fs::read_dir(&out).unwrap() {
            let n = e.unwrap().file_name().to_string_lossy().to_string();
            assert!(!n.starts_with('.'), "leftover {n}");
        }
        // summary.json.
        let js: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(js["schema"], mc::SUMMARY_SCHEMA);
        let mut nulls = Vec::new();
        nulls_of(&js, "", &mut nulls);
        for key in &nulls {
            assert!(OPTIONAL.contains(&key.as_str()), "unexpected null at {key}");
        }
        assert_eq!(js["summary"]["samples"], 24);
        let pv = &js["provenance"];
        assert_eq!(pv["afsmc_version"], env!("CARGO_PKG_VERSION"));
        assert!(pv["date_utc"].as_str().unwrap().ends_with('Z'));
        assert_eq!(pv["backend"], run.backend.as_str());
        assert!(!pv["command_line"].as_str().unwrap().is_empty());
        assert!(js["study_toml"].as_str().unwrap().contains("[plant]"));
        let cs = js["summary"]["controllers"].as_array().unwrap();
        assert_eq!(cs.len(), 2);
        for (ci, c) in cs.iter().enumerate() {
            let ids: Vec<u64> = c["worst"]
                .as_array()
                .unwrap()
                .iter()
                .map(|w| w["sample"].as_u64().unwrap())
                .collect();
            assert_eq!(ids.len(), 2);
            let want: Vec<u64> = summary.controllers[ci]
                .worst
                .iter()
                .map(|w| w.sample as u64)
                .collect();
            assert_eq!(ids, want);
            let rp: Vec<u64> = js["worst_replay"][ci]["worst"]
                .as_array()
                .unwrap()
                .iter()
                .map(|w| w["sample"].as_u64().unwrap())
                .collect();
            assert_eq!(rp, want);
        }
        // The f64 replay agrees with the f32 batch.
        let replays = replay_worst(&study, &run, &summary).unwrap();
        for r in &replays {
            for w in &r.worst {
                let d = w.rel_diff.expect("replay value");
                assert!(d < 1e-3, "replay differs by {d}");
            }
            assert!(!r.median_plant.trace.is_empty());
        }
        // samples.csv: header + 2 × 24 rows.
        let csv = std::fs::read_to_string(out.join("samples.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 2 * 24);
        // report.html: self-contained.
        let html = std::fs::read_to_string(out.join("report.html")).unwrap();
        assert!(html.contains("<svg"));
        assert!(
            !html.contains("http://") && !html.contains("https://"),
            "external reference"
        );
        for bad in ["<img", "<link", "<script", "src=", "url("] {
            assert!(!html.contains(bad), "html contains {bad}");
        }
        assert!(html.contains("How to read this report"));
        // report.md: numbers from the summary.
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(md.contains("Paired comparison"));
        assert!(md.contains("on the same") || md.contains("plants (neither diverged)"));
        let s = summary.controllers[0]
            .metrics
            .iter()
            .find(|m| m.metric == "task.pos.max")
            .unwrap();
        let p50 = mval("task.pos.max", s.summary.as_ref().unwrap().p50);
        assert!(md.contains(&p50), "p50 {p50} not in report");
        assert!(md.contains("Clopper–Pearson"));
        assert!(md.contains("afsmc version") && md.contains("command line"));
        // The plant at every median is named for what it is (not "nominal").
        assert!(md.contains("median plant") && !md.contains("nominal plant"));
        assert!(md.contains("figures/c0-afsmc-headline.png"));
        // Console summary.
        let con = console_summary(&study, &summary);
        eprintln!("{con}");
        assert!(con.contains("afsmc") && con.contains("smc-fixed K=5") && con.contains("P(fail)"));
        if std::env::var_os("AFSMC_KEEP_TEST_REPORT").is_none() {
            std::fs::remove_dir_all(&out).ok();
        }
    }

    #[test]
    fn all_diverged_is_reported_without_numbers() {
        let (study, run, summary) = run(DIVERGE);
        let cs = &summary.controllers[0];
        assert_eq!(
            cs.diverged, cs.samples,
            "test study should diverge everywhere"
        );
        let out = tmpdir("diverge");
        write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
        let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
        let js: serde_json::Value = serde_json::from_str(&text).unwrap();
        // serde_json writes NaN as null: every null must be one of the Option fields.
        let mut nulls = Vec::new();
        nulls_of(&js, "", &mut nulls);
        assert!(
            !nulls.is_empty(),
            "statistics of a dead study should be null"
        );
        for key in &nulls {
            assert!(OPTIONAL.contains(&key.as_str()), "unexpected null at {key}");
        }
        assert_eq!(js["summary"]["controllers"][0]["diverged"], 12);
        assert!(js["summary"]["controllers"][0]["worst"]
            .as_array()
            .unwrap()
            .is_empty());
        assert!(js["nulls"].as_str().unwrap().contains("null"));
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(md.contains("Every plant diverged (12 of 12)"), "{md}");
        assert!(!md.contains("mean [95 % CI]"), "metric table shown");
        assert!(md.contains("12 / 12"));
        let html = std::fs::read_to_string(out.join("report.html")).unwrap();
        assert!(html.contains("Every plant diverged"));
        let con = console_summary(&study, &summary);
        assert!(con.contains("no statistics"), "{con}");
        if std::env::var_os("AFSMC_KEEP_TEST_REPORT").is_none() {
            std::fs::remove_dir_all(&out).ok();
        }
    }

    #[test]
    fn number_formatting_and_units() {
        assert_eq!(num(0.0), "0");
        assert_eq!(num(0.12345), "0.1235");
        assert_eq!(num(12.345), "12.35");
        assert_eq!(num(f64::NAN), "n/a");
        assert_eq!(num(1.5e-5), "1.500e-5");
        assert_eq!(plain(1e-4), "0.0001");
        assert_eq!(plain(0.6400000000000001), "0.64");
        assert_eq!(plain(1e-9), "1e-9");
        assert_eq!(pct(1.0), "100 %");
        assert_eq!(pct(0.1425), "14.25 %");
        assert_eq!(
            tidy_numbers("{ uniform = [0.6400000000000001, 0.96] }"),
            "{ uniform = [0.64, 0.96] }"
        );
        assert_eq!(
            tidy_numbers("{ normal = [-1e-3, 2], min = 0 }"),
            "{ normal = [-0.001, 2], min = 0 }"
        );
        assert_eq!(metric_unit("task.pos.max"), (1e3, "mm"));
        assert_eq!(metric_unit("task.x.vel.rms"), (1e3, "mm/s"));
        assert_eq!(metric_unit("tau.rms"), (1.0, "N·m"));
        assert_eq!(metric_unit("joint1.tv"), (1.0, "N·m/s"));
        assert_eq!(metric_unit("tv"), (1.0, "N·m/s"));
        assert_eq!(
            metric_description("task.pos.max"),
            "peak task-space position error"
        );
        assert_eq!(slug(1, "smc-fixed K=5"), "c1-smc-fixed-k-5");
        assert!(!inline_svg(
            "<?xml version=\"1.0\"?><svg xmlns=\"http://www.w3.org/2000/svg\"></svg>"
        )
        .contains("http"));
    }

    #[test]
    fn one_sample_has_no_interval_and_says_why() {
        let src = TWO.replace("samples = 24", "samples = 1");
        let (study, run, summary) = run(&src);
        let out = tmpdir("one");
        write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
        let js: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let m = &js["summary"]["controllers"][0]["metrics"][0]["summary"];
        assert_eq!(m["n"], 1);
        assert!(m["mean_ci95"].is_null(), "{m}");
        assert_eq!(m["mean_ci95_note"], crate::stats::NO_INTERVAL_N1);
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(md.contains("no interval: n = 1"));
        // Nor a standard deviation: the sd column says n/a, the percentiles are the value.
        let row = md
            .lines()
            .find(|l| l.starts_with("| `task.pos.max` |"))
            .expect("task.pos.max row");
        let cells: Vec<&str> = row.split(" | ").collect();
        assert_eq!(cells[5], "n/a", "{row}");
        assert_eq!(
            cells[7],
            mval("task.pos.max", m["mean"].as_f64().unwrap()),
            "{row}"
        );
        std::fs::remove_dir_all(&out).ok();
    }

    #[test]
    fn phases_get_a_circular_correlation_not_a_rank() {
        let src = TWO.replace(
            "dist_amp1 = { uniform = [0.5, 2.0] }",
            "dist_amp1 = { uniform = [0.5, 2.0] }\ndist_phase1 = { uniform = [0.0, 1.0] }",
        );
        let (study, run, summary) = run(&src);
        let cs = &summary.controllers[0];
        let ph: Vec<_> = cs
            .sensitivities
            .iter()
            .filter(|s| s.parameter == "dist_phase1")
            .collect();
        assert!(!ph.is_empty());
        for s in &ph {
            assert_eq!(s.measure, mc::CIRCULAR_LINEAR);
            let c = s.correlation.as_ref().expect("defined");
            // Recomputed from the samples: the same R from the phase in radians.
            let alive: Vec<usize> = (0..run.rows.len())
                .filter(|&i| !run.records[0][i].diverged)
                .collect();
            let j = crate::study::PARAMS
                .iter()
                .position(|p| p.0 == "dist_phase1")
                .unwrap();
            let th: Vec<f64> = alive
                .iter()
                .map(|&i| std::f64::consts::TAU * run.rows[i][j])
                .collect();
            let y: Vec<f64> = alive
                .iter()
                .map(|&i| run.records[0][i].get(&s.metric).unwrap())
                .collect();
            let want = crate::stats::circular_linear(&th, &y).unwrap();
            assert_eq!(c.rho, want.rho);
            assert!((0.0..=1.0).contains(&c.rho));
        }
        assert!(cs
            .sensitivities
            .iter()
            .filter(|s| s.parameter == "dist_amp1")
            .all(|s| s.measure == mc::SPEARMAN));
        let out = tmpdir("phase");
        write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(md.contains("R = "), "phase row not written as R");
        std::fs::remove_dir_all(&out).ok();
    }

    #[test]
    fn discontinuous_law_in_continuous_mode_is_flagged() {
        let (study, _run, summary) = run(&TWO.replace("samples = 24", "samples = 4"));
        let w = trust_warnings(&study, &summary);
        assert!(
            w.iter()
                .any(|l| l.contains("smc-fixed K=5") && l.contains("continuous mode")),
            "{w:?}"
        );
        assert!(!w.iter().any(|l| l.starts_with("afsmc ")), "{w:?}");
        // No check performed: said so.
        assert!(w.iter().any(|l| l.contains("not performed")), "{w:?}");
        let con = console_summary(&study, &summary);
        assert!(con.contains("warning: smc-fixed K=5"), "{con}");
        // Sampled mode: no discontinuity warning.
        let sampled = TWO.replace(
            "dt = 1e-4\n",
            "dt = 1e-4\nmode = \"sampled\"\ncontrol_rate = 2000.0\n",
        );
        let (study, _run, summary) = run(&sampled.replace("samples = 24", "samples = 4"));
        assert!(!trust_warnings(&study, &summary)
            .iter()
            .any(|l| l.contains("continuous mode")));
    }

    #[test]
    fn step_self_check_goes_into_report_json_and_warns_when_not_converged() {
        // smc-fixed K = 100 in continuous mode: its chattering index changes with dt (the
        // switching hides inside the RK4 stages), so a tv spec's metric is not converged.
        let src = r#"
name = "chatter"
[sim]
horizon = 0.3
dt = 1e-4
[plant]
m2 = { pct = 10 }
[controller]
kind = "smc-fixed"
K = [100.0, 100.0]
[monte_carlo]
samples = 3
seed = 2
[[spec]]
metric = "tv"
max = 1000.0
"#;
        let (study, run, mut summary) = run(src);
        let sc = crate::mc::step_check::self_check(&study, 1).unwrap();
        assert_eq!(sc.tolerance, crate::mc::step_check::STEP_TOL);
        let tv = sc
            .rows
            .iter()
            .find(|r| r.metric.starts_with("tv"))
            .expect("tv row");
        // Recomputed from the row's own values.
        let rel = (tv.at_dt - tv.at_half).abs() / tv.at_dt.abs().max(tv.at_half.abs());
        assert!((tv.rel - rel).abs() <= 1e-12 * rel.max(1.0));
        assert!(tv.rel > sc.tolerance, "tv converged? {tv:?}");
        assert!(!sc.converged);
        assert!(sc.not_converged.iter().any(|r| r.metric.starts_with("tv")));
        summary.step_check = Some(sc);
        let w = trust_warnings(&study, &summary);
        assert!(
            w.iter()
                .any(|l| l.contains("Step-size self-check") && l.contains("`tv")),
            "{w:?}"
        );
        let out = tmpdir("stepcheck");
        write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
        let js: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let j = &js["summary"]["step_check"];
        assert_eq!(j["converged"], false);
        assert_eq!(j["tolerance"], crate::mc::step_check::STEP_TOL);
        assert_eq!(j["samples"], 1);
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(md.contains("Step-size self-check") && md.contains("NOT converged"));
        std::fs::remove_dir_all(&out).ok();
    }

    #[test]
    fn html_keeps_every_character_of_the_markdown_tables() {
        let (study, run, summary) = run(TWO);
        let out = tmpdir("html-text");
        write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        let html = std::fs::read_to_string(out.join("report.html")).unwrap();
        // The check every command's report gets (report::doc::check): every table cell
        // in the html, tables in scrolling wrappers, self-contained, every figure inline.
        let c = crate::render::doc::check::report_problems(&md, &html);
        assert!(c.problems.is_empty(), "{:#?}", c.problems);
        assert!(c.cells > 100, "only {} cells checked", c.cells);
        // The significance stars of the sensitivity table are among them.
        assert!(
            c.starred > 0,
            "no starred cell in the report: the test proves nothing"
        );
        assert!(c.figures >= 8, "{} figures", c.figures);
        std::fs::remove_dir_all(&out).ok();
    }

    /// The y range of a panel's data (finite values).
    fn data_range(p: &Panel) -> (f64, f64) {
        p.series
            .iter()
            .flat_map(|s| s.ys.iter().copied())
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            })
    }

    #[test]
    fn worst_figure_fits_its_data_and_fills_every_panel() {
        let (study, run, summary) = run(&TWO.replace(
            "[report]",
            "[[spec]]\nmetric = \"tau.max\"\nmin = 0.0\nlabel = \"torque floor\"\n[report]",
        ));
        let replays = replay_worst(&study, &run, &summary).unwrap();
        let rp = &replays[0];
        let cases: Vec<&CaseReplay> = rp.worst.iter().collect();
        assert!(
            cases.len() >= 3,
            "headline worst cases and a spec's: {}",
            cases.len()
        );
        let f = worst_figure("w", &rp.median_plant, &cases);
        assert_eq!(f.panels.len(), 6);
        let (r, ticks) = plot::tick_record(|| plot::render_svg(&f));
        let svg = r.unwrap();
        // Nothing diverged here, and no legend entry says it did.
        assert!(!rp.median_plant.diverged && !svg.contains("(diverged)"));
        assert_eq!(ticks.len(), 6);
        assert!(plot::tick_problems(&ticks).is_empty(), "{ticks:#?}");
        for (p, t) in f.panels.iter().zip(&ticks) {
            let (lo, hi) = data_range(p);
            assert!(hi > lo, "{}: flat", p.title);
            let span = hi - lo;
            let ys: Vec<f64> =
                t.y.iter()
                    .map(|s| {
                        s.replace('−', "-")
                            .parse::<f64>()
                            .unwrap_or_else(|_| panic!("tick {s}"))
                    })
                    .collect();
            // Every labelled tick lies within the data and a small margin: an axis about
            // twice the data puts ticks far outside it.
            for y in &ys {
                assert!(
                    *y >= lo - 0.12 * span && *y <= hi + 0.12 * span,
                    "{}: tick {y} outside the data [{lo}, {hi}] + 12 %: {ys:?}",
                    p.title
                );
            }
        }
    }

    /// smc-fixed at K = 1 against large joint-2 disturbances: most plants leave a 2 mrad
    /// error bound after 0.07–0.2 s (tests/worst_cases.rs checks the picks and replays).
    const DIVERGING: &str = r#"
name = "some-diverge"
[sim]
horizon = 0.3
dt = 1e-4
divergence_error = 0.002
[plant]
dist_amp2 = { uniform = [0.5, 30.0] }
m2 = { pct = 20 }
[controller]
kind = "smc-fixed"
K = [1.0, 1.0]
[monte_carlo]
samples = 10
seed = 5
[[spec]]
metric = "tau.max"
min = 1.0
label = "torque floor"
[report]
worst = 2
trace_every = 10
"#;

    #[test]
    fn a_trace_is_cut_before_its_first_non_finite_point() {
        let (study, run, summary) = run(TWO);
        let replays = replay_worst(&study, &run, &summary).unwrap();
        let tr = &replays[0].median_plant.trace;
        assert!(tr.len() > 10);
        assert_eq!(finite_prefix(tr), tr.len());
        let mut bad = tr.clone();
        bad[7].tau[1] = f64::INFINITY;
        bad[9].e[0] = f64::NAN;
        assert_eq!(finite_prefix(&bad), 7);
        bad[3].theta[1][4] = f64::NAN;
        assert_eq!(finite_prefix(&bad), 3);
    }

    #[test]
    fn report_names_each_specs_worst_plant_and_the_diverged_plants() {
        let (study, run, summary) = run(DIVERGING);
        let cs = &summary.controllers[0];
        assert!(cs.diverged >= 2 && cs.diverged < cs.samples);
        let out = tmpdir("diverging");
        write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        let sec = &md[md
            .find("#### Worst plant of each spec")
            .expect("spec section")..];
        let w = &cs.spec_worst[0];
        assert_eq!(w.label, "torque floor");
        // The spec's row: label, bound, sample, value in N·m, verdict.
        let row = sec
            .lines()
            .find(|l| l.starts_with("| torque floor |"))
            .expect("spec row");
        assert!(row.contains(&format!("| {} |", w.sample)), "{row}");
        assert!(row.contains(&mval_u("tau.max", w.value)), "{row}");
        assert!(row.contains("`tau.max` ≥ 1 N·m"), "{row}");
        // The diverged plants: the first two by id, with step, time and joint.
        let replays = replay_worst(&study, &run, &summary).unwrap();
        for &i in &cs.diverged_ids[..2] {
            let r = replays[0]
                .worst
                .iter()
                .find(|w| w.sample == Some(i))
                .unwrap();
            let d = r.divergence.as_ref().unwrap();
            let row = sec
                .lines()
                .find(|l| l.starts_with(&format!("| {i} |")) && l.contains("above its bound"))
                .unwrap_or_else(|| panic!("no row for diverged sample {i}:\n{sec}"));
            assert!(row.contains(&format!("| {} |", d.step)), "{row}");
            assert!(row.contains("joint 2 error \\|e₂\\| = 2.00"), "{row}");
            assert!(row.contains("above its bound 2 mrad"), "{row}");
        }
        assert!(sec.contains(&format!("{} of 10 plants diverged", cs.diverged)));
        // Their parameters against the median plant's.
        assert!(sec.contains("| parameter | median plant | sample"), "{sec}");
        assert!(md.contains("figures/c0-smc-fixed-k-1-diverged.png"));
        // Both figures are readable.
        let plans = plan_figures(&study, &run, &summary, &replays);
        let stems: Vec<&str> = plans.iter().map(|p| p.stem.as_str()).collect();
        assert!(stems.contains(&"c0-smc-fixed-k-1-diverged"), "{stems:?}");
        // Its only spec is on tau.max: the headline figure has no threshold line to explain,
        // while a run with a spec on the headline metric (paper-mc) does.
        let headline = plans
            .iter()
            .find(|p| p.stem.ends_with("-headline"))
            .unwrap();
        assert!(!headline.caption.contains("dashed"), "{}", headline.caption);
        let (s2, r2, m2) =
            self::run(&DIVERGING.replace("metric = \"tau.max\"", "metric = \"task.pos.max\""));
        let rp2 = replay_worst(&s2, &r2, &m2).unwrap();
        let plans2 = plan_figures(&s2, &r2, &m2, &rp2);
        let headline = plans2
            .iter()
            .find(|p| p.stem.ends_with("-headline"))
            .unwrap();
        assert!(headline
            .caption
            .contains("(dashed: spec thresholds on this metric)"));
        // The median plant diverges here too: the legends say so, since its line ends early.
        assert!(replays[0].median_plant.diverged);
        for p in &plans {
            let (r, ticks) = plot::tick_record(|| plot::render_svg(&p.figure));
            let svg = r.unwrap();
            let bad = plot::tick_problems(&ticks);
            assert!(bad.is_empty(), "{}: {bad:?}", p.stem);
            if p.stem.ends_with("-worst") || p.stem.ends_with("-diverged") {
                assert!(svg.contains("median plant (diverged)"), "{}", p.stem);
            }
        }
        if std::env::var_os("AFSMC_KEEP_TEST_REPORT").is_none() {
            std::fs::remove_dir_all(&out).ok();
        }
    }

    #[test]
    fn every_figure_of_a_run_has_readable_axes() {
        let src = TWO.replace(
            "dist_amp1 = { uniform = [0.5, 2.0] }",
            "dist_amp1 = { uniform = [0.5, 2.0] }\ndist_phase1 = { uniform = [0.0, 1.0] }",
        );
        let (study, run, summary) = run(&src);
        let replays = replay_worst(&study, &run, &summary).unwrap();
        let plans = plan_figures(&study, &run, &summary, &replays);
        assert!(plans.len() >= 8);
        let mut problems = Vec::new();
        for p in &plans {
            let (r, ticks) = plot::tick_record(|| plot::render_svg(&p.figure));
            r.unwrap();
            assert!(!ticks.is_empty(), "{}: nothing recorded", p.stem);
            for e in plot::tick_problems(&ticks) {
                problems.push(format!("{}: {e}", p.stem));
            }
        }
        assert!(problems.is_empty(), "{problems:#?}");
    }
}
