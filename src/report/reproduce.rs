//! `afsmc reproduce`: the paper's simulation section (section 4, Figures 3–14, Table 3)
//! re-run on the study's nominal plant, written as a report a control engineer can check.
//!
//! From the study's first controller (its gains and model) five controllers are built that
//! differ only in kind and fixed gain K: `afsmc`, `smc-fuzzy`, `smc-fixed` with K = 2, 15,
//! 100. Each runs on the nominal plant in f64, in continuous mode (the paper's ODE reading,
//! traced for the figures) and as a digital controller sampled at a given rate (metrics
//! only, for the chattering table). [`reproduce`] writes `report.md` and a self-contained
//! `report.html` (one document, report/doc.rs), `summary.json`, `study.resolved.toml` and
//! `figures/`, as one set swapped in at the end (report/outdir.rs); [`check_step`] is the step-size self-check (the
//! same samples at `dt` and `dt/2`).
//!
//! Nothing here is tuned toward the paper: every number in the report comes from the runs,
//! and the paper's Table 3 is only printed beside ours.

use crate::atomic::write_atomic_str;
use crate::control::{fuzzy_basis, ControllerKind, GainSpec, NSETS};
use crate::model::Gravity;
use crate::render::doc::{kv_table, render_html, render_md, Block, FigOut};
use crate::render::plot::{self, Figure, Panel, Series, Style};
use crate::run::outdir::Staged;
use crate::sim::stability::StepCheck;
use crate::sim::{run_single, Metrics, Mode, TracePoint};
use crate::study::{NamedController, Study};
use anyhow::{anyhow, bail, Context};
use rayon::prelude::*;
use serde_json::{json, Map, Value};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

/// Schema tag of `summary.json`.
pub const SCHEMA: &str = "afsmc.reproduce/1";

/// The paper's Table 3, `[axis x, y][position, velocity][max, mean, RMS]`, as printed
/// (position in mm; velocity printed as "mm", read as mm/s).
pub const PAPER_TABLE3: [[[f64; 3]; 2]; 2] = [
    [[0.0889, 0.0036, 0.0116], [0.8656, 0.0312, 0.1146]],
    [[0.0889, 0.0036, 0.0116], [3.9522, 0.1370, 0.5227]],
];

/// The fixed switching gains the paper shows (Figures 5 and 6), N·m.
pub const PAPER_K: [f64; 3] = [2.0, 15.0, 100.0];

/// The figure stems written under `figures/`, in paper order.
pub const FIGURE_STEMS: [&str; 10] = [
    "fig03_membership",
    "fig04_adaptive_gain",
    "fig05_06_control_fixed",
    "fig07_08_control_adaptive",
    "fig09_position",
    "fig10_position_error",
    "fig11_velocity",
    "fig12_velocity_error",
    "fig13_task_path",
    "fig14_pose",
];

const SET_NAMES: [&str; NSETS] = ["NM", "NS", "ZO", "PS", "PM"];

// ------------------------------------------------------------------------- runs

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RunMode {
    Continuous,
    Sampled,
}

impl RunMode {
    fn name(self) -> &'static str {
        match self {
            RunMode::Continuous => "continuous",
            RunMode::Sampled => "sampled",
        }
    }
}

struct Run {
    ctrl: NamedController,
    mode: RunMode,
    metrics: Metrics,
    trace: Vec<TracePoint>,
}

/// The five controllers of section 4, from the study's first controller: same Λ, A, fuzzy
/// sets, adaptation and robust parameters; only the kind and K differ.
fn five_controllers(study: &Study) -> anyhow::Result<Vec<NamedController>> {
    let base = study
        .controllers
        .first()
        .ok_or_else(|| anyhow!("the study has no controller"))?;
    let g = base.gains;
    let mk = |name: String, kind: ControllerKind, k: Option<f64>| {
        let mut gains: GainSpec = g;
        if let Some(k) = k {
            gains.k = [k, k];
        }
        NamedController { name, kind, gains }
    };
    let mut v = vec![
        mk("afsmc".into(), ControllerKind::Afsmc, None),
        mk("smc-fuzzy".into(), ControllerKind::SmcFuzzy, None),
    ];
    for k in PAPER_K {
        v.push(mk(
            format!("smc-fixed K={k}"),
            ControllerKind::SmcFixed,
            Some(k),
        ));
    }
    Ok(v)
}

/// The study as a continuous-mode study.
fn continuous_study(study: &Study) -> Study {
    let mut s = study.clone();
    s.sim.mode = Mode::Continuous;
    s.sim.control_rate = None;
    s
}

/// The study as a digital controller at `rate` Hz; the rate must divide `1/dt`.
fn sampled_study(study: &Study, rate: f64) -> anyhow::Result<(Study, u32)> {
    let dt = study.sim.dt;
    if !(rate.is_finite() && rate > 0.0) {
        bail!("--control-rate: must be a finite rate in Hz > 0 (got {rate})");
    }
    let every = 1.0 / (rate * dt);
    let n = every.round();
    if n < 1.0 || (every - n).abs() > 1e-6 * n {
        let plant = 1.0 / dt;
        let ok: Vec<String> = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0]
            .iter()
            .map(|m| format!("{}", plant / m))
            .collect();
        bail!(
            "--control-rate {rate} Hz must divide the plant rate 1/dt = {plant} Hz \
             (the control period must be a whole number of plant steps; e.g. {} Hz)",
            ok.join(", ")
        );
    }
    let mut s = study.clone();
    s.sim.mode = Mode::Sampled { every: n as u32 };
    s.sim.control_rate = Some(rate);
    Ok((s, n as u32))
}

fn step_check_note(study: &Study, c: &NamedController) -> Option<String> {
    match study.step_check(c, &study.model) {
        StepCheck::Ok => None,
        StepCheck::Warn(m) | StepCheck::Error(m) => Some(m),
    }
}

// ------------------------------------------------------------------------- formatting

/// `x` with about `n` significant digits; scientific notation for very small or large.
fn sig(x: f64, n: usize) -> String {
    if x.is_nan() {
        return "n/a".into();
    }
    if x.is_infinite() {
        return if x > 0.0 {
            "∞".into()
        } else {
            "−∞".into()
        };
    }
    if x == 0.0 {
        return "0".into();
    }
    let n = n.max(1);
    let e = x.abs().log10().floor() as i32;
    if !(-3..6).contains(&e) {
        format!("{:.*e}", n - 1, x)
    } else {
        let dec = (n as i32 - 1 - e).max(0) as usize;
        format!("{x:.dec$}")
    }
}

/// An input value as given (shortest round-trip form).
fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x}")
    }
}

fn ratio(ours: f64, paper: f64) -> f64 {
    if paper == 0.0 {
        f64::NAN
    } else {
        ours / paper
    }
}

fn diverged_note(m: &Metrics) -> String {
    match (m.diverged, m.diverged_at) {
        (true, Some(t)) => format!("diverged at t = {} s", sig(t, 4)),
        (true, None) => "diverged".into(),
        _ => "no".into(),
    }
}

/// Ours, in mm and mm/s, laid out as [`PAPER_TABLE3`].
fn table3_ours(m: &Metrics) -> [[[f64; 3]; 2]; 2] {
    let s = |a: usize, vel: bool| {
        let st = if vel { m.task[a].vel } else { m.task[a].pos };
        [st.max * 1e3, st.mean * 1e3, st.rms * 1e3]
    };
    [[s(0, false), s(0, true)], [s(1, false), s(1, true)]]
}

fn table3_json(t: &[[[f64; 3]; 2]; 2]) -> Value {
    let stat = |v: [f64; 3]| json!({"max": v[0], "mean": v[1], "rms": v[2]});
    json!({
        "x": {"pos_mm": stat(t[0][0]), "vel_mm_per_s": stat(t[0][1])},
        "y": {"pos_mm": stat(t[1][0]), "vel_mm_per_s": stat(t[1][1])},
    })
}

fn metrics_json(r: &Run) -> Value {
    let mut m = Map::new();
    for (name, v) in r.metrics.all() {
        m.insert(name.to_string(), json!(v));
    }
    json!({
        "controller": r.ctrl.name,
        "kind": r.ctrl.kind.name(),
        "K": r.ctrl.gains.k,
        "mode": r.mode.name(),
        "metrics": Value::Object(m),
        "theta": r.metrics.theta,
        "mu": r.metrics.mu,
        "diverged": r.metrics.diverged,
        "diverged_at": r.metrics.diverged_at,
        "steps": r.metrics.steps,
        "detail": serde_json::to_value(&r.metrics).unwrap_or(Value::Null),
    })
}

// ------------------------------------------------------------------------- figures

fn col<F: Fn(&TracePoint) -> f64>(tr: &[TracePoint], f: F) -> Vec<f64> {
    tr.iter().map(f).collect()
}

fn times(tr: &[TracePoint]) -> Vec<f64> {
    col(tr, |p| p.t)
}

/// The smallest period of the cosine path (both axes back where they started), if it is
/// at most `limit`; otherwise `limit`.
fn path_period(study: &Study, limit: f64) -> f64 {
    let p = &study.path;
    let mut periods: Vec<f64> = [(p.ax, p.wx), (p.ay, p.wy)]
        .iter()
        .filter(|(a, w)| *a != 0.0 && *w != 0.0)
        .map(|(_, w)| std::f64::consts::TAU / w.abs())
        .collect();
    periods.sort_by(f64::total_cmp);
    match periods.as_slice() {
        [] => limit,
        [one] => one.min(limit),
        [short, long, ..] => {
            for m in 1..=50 {
                let t = *long * m as f64;
                if t > limit * (1.0 + 1e-9) {
                    break;
                }
                let r = t / short;
                if (r - r.round()).abs() < 1e-6 * r.max(1.0) {
                    return t;
                }
            }
            limit
        }
    }
}

/// A per-joint quantity of a trace point.
type TraceFn = dyn Fn(&TracePoint, usize) -> f64;

fn joint_panels(
    title: [&str; 2],
    y_label: &str,
    runs: &[(&str, &[TracePoint])],
    value: impl Fn(&TracePoint, usize) -> f64,
    reference: Option<&TraceFn>,
) -> Vec<Panel> {
    (0..2)
        .map(|i| {
            let mut p = Panel::new(title[i], "time t [s]", y_label);
            for (name, tr) in runs {
                p.series.push(Series::line(
                    name.to_string(),
                    times(tr),
                    col(tr, |x| value(x, i)),
                ));
            }
            if let (Some(f), Some((_, tr))) = (reference, runs.first()) {
                p.series.push(Series::new(
                    "reference",
                    times(tr),
                    col(tr, |x| f(x, i)),
                    Style::Dashed,
                ));
            }
            p
        })
        .collect()
}

fn save_fig(fig: &Figure, dir: &Path, stem: &str) -> anyhow::Result<()> {
    plot::save(fig, &dir.join(stem)).with_context(|| format!("writing figure {stem}"))
}

fn tall(title: &str, panels: Vec<Panel>) -> Figure {
    let n = panels.len().max(1) as u32;
    let mut f = Figure::new(title, panels, 1);
    f.width = 1100;
    f.height = 120 + 380 * n;
    f
}

/// Range of `s_i` visited by a trace: `[(min, max); 2]`.
fn s_range(tr: &[TracePoint]) -> [(f64, f64); 2] {
    let mut r = [(f64::INFINITY, f64::NEG_INFINITY); 2];
    for p in tr {
        for (i, ri) in r.iter_mut().enumerate() {
            ri.0 = ri.0.min(p.s[i]);
            ri.1 = ri.1.max(p.s[i]);
        }
    }
    r
}

fn figures(study: &Study, dir: &Path, runs: &[Run], rate: f64) -> anyhow::Result<()> {
    let by_name = |n: &str| {
        runs.iter()
            .find(|r| r.mode == RunMode::Continuous && r.ctrl.name == n)
    };
    let af = by_name("afsmc").ok_or_else(|| anyhow!("no afsmc run"))?;
    let tr = af.trace.as_slice();
    let g = af.ctrl.gains;
    let every = study.trace_every;

    // Fig. 3: memberships, normalized firing strengths, the visited range of s.
    {
        let sr = s_range(tr);
        let lo = g.centres.iter().copied().fold(f64::INFINITY, f64::min) - 3.0 * g.sigma;
        let hi = g.centres.iter().copied().fold(f64::NEG_INFINITY, f64::max) + 3.0 * g.sigma;
        let (lo, hi) = (lo.min(sr[0].0).min(sr[1].0), hi.max(sr[0].1).max(sr[1].1));
        let n = 801;
        let xs: Vec<f64> = (0..n)
            .map(|j| lo + (hi - lo) * j as f64 / (n - 1) as f64)
            .collect();
        let inv = 1.0 / g.sigma;
        let mut vl = Vec::new();
        for (i, (a, b)) in sr.iter().enumerate() {
            if a.is_finite() && b.is_finite() {
                vl.push((*a, format!("min s{}", i + 1)));
                vl.push((*b, format!("max s{}", i + 1)));
            }
        }
        let label = |l: usize| format!("{} (α = {})", SET_NAMES[l], sig(g.centres[l], 3));
        let mut mu = Panel::new(
            "Memberships μ_l(s) = exp(−((s − α_l)/σ)²); dashed: range of s visited",
            "sliding variable s [rad/s]",
            "μ_l(s)",
        );
        let mut xi = Panel::new(
            "Normalized firing strengths ξ_l(s) = μ_l / Σ μ_j; dashed: range of s visited",
            "sliding variable s [rad/s]",
            "ξ_l(s)",
        );
        for l in 0..NSETS {
            let a = g.centres[l];
            mu.series.push(Series::line(
                label(l),
                xs.clone(),
                xs.iter()
                    .map(|s| (-((s - a) * inv).powi(2)).exp())
                    .collect(),
            ));
            xi.series.push(Series::line(
                label(l),
                xs.clone(),
                xs.iter()
                    .map(|s| fuzzy_basis::<f64>(*s, &g.centres, inv)[l])
                    .collect(),
            ));
        }
        // The visited range is narrow on this scale: unlabelled (faint) lines here, labelled
        // ones in the zoomed panel below.
        let faint: Vec<(f64, String)> = vl.iter().map(|(x, _)| (*x, String::new())).collect();
        mu.vlines = faint.clone();
        xi.vlines = faint;
        let mut panels = vec![mu, xi];
        let (zlo, zhi) = (sr[0].0.min(sr[1].0), sr[0].1.max(sr[1].1));
        if zlo.is_finite() && zhi.is_finite() {
            let pad = 0.1 * (zhi - zlo).max(1e-12);
            let (zlo, zhi) = (zlo - pad, zhi + pad);
            let zs: Vec<f64> = (0..n)
                .map(|j| zlo + (zhi - zlo) * j as f64 / (n - 1) as f64)
                .collect();
            let mut z = Panel::new(
                "ξ_l(s) over the range of s the afsmc run visited",
                "sliding variable s [rad/s]",
                "ξ_l(s)",
            );
            for l in 0..NSETS {
                z.series.push(Series::line(
                    label(l),
                    zs.clone(),
                    zs.iter()
                        .map(|s| fuzzy_basis::<f64>(*s, &g.centres, inv)[l])
                        .collect(),
                ));
            }
            z.vlines = vl;
            panels.push(z);
        }
        save_fig(
            &tall(
                "Fig. 3 — fuzzy sets on s (project defaults; the paper's figure is lost)",
                panels,
            ),
            dir,
            FIGURE_STEMS[0],
        )?;
    }

    // Fig. 4: switching term, robust estimate, consequents.
    {
        let t = times(tr);
        let mut k = Panel::new(
            "Switching term k_i(t) = ξ(s_i)ᵀ θ_i",
            "time t [s]",
            "k_i [N·m]",
        );
        for i in 0..2 {
            k.series.push(Series::line(
                format!("k{} (joint {})", i + 1, i + 1),
                t.clone(),
                col(tr, |p| p.k[i]),
            ));
        }
        let mut mu = Panel::new("Robust estimate μ̂(t) (eq. 28)", "time t [s]", "μ̂ [–]");
        mu.series
            .push(Series::line("μ̂", t.clone(), col(tr, |p| p.mu)));
        let mut th = Panel::new(
            "Change of the fuzzy consequents θ_ZO, θ_PS from θ(0) (eq. 24)",
            "time t [s]",
            "θ(t) − θ(0) [N·m]",
        );
        for i in 0..2 {
            for (l, name) in [(2usize, "ZO"), (3usize, "PS")] {
                let t0 = g.theta0[i][l];
                th.series.push(Series::line(
                    format!("θ_{name}, joint {} (θ(0) = {})", i + 1, num(t0)),
                    t.clone(),
                    col(tr, |p| p.theta[i][l] - t0),
                ));
            }
        }
        save_fig(
            &tall(
                "Fig. 4 — adaptive gain of both joints (afsmc)",
                vec![k, mu, th],
            ),
            dir,
            FIGURE_STEMS[1],
        )?;
    }

    // Figs. 5–8: applied torque, one row per controller, one column per joint; the
    // digital controller's held torque under the continuous-mode one.
    let torque_grid = |title: &str, names: &[String]| -> Figure {
        let mut panels = Vec::new();
        for name in names {
            for i in 0..2 {
                let mut p = Panel::new(
                    format!("{name}: τ{} of link {}", i + 1, i + 1),
                    "time t [s]",
                    format!("τ{} [N·m]", i + 1),
                );
                if let Some(r) = runs
                    .iter()
                    .find(|r| r.mode == RunMode::Sampled && &r.ctrl.name == name)
                {
                    let note = if r.metrics.diverged {
                        format!(", {}", diverged_note(&r.metrics))
                    } else {
                        String::new()
                    };
                    // Points, not a line: a zigzag of thousands of reversals drawn as a
                    // thick line gets miter spikes in the PNG backend.
                    p.series.push(Series::new(
                        format!("sampled {} Hz, held, every update{note}", num(rate)),
                        times(&r.trace),
                        col(&r.trace, |x| x.tau[i]),
                        Style::Points,
                    ));
                }
                if let Some(r) = by_name(name) {
                    p.series.push(Series::line(
                        format!("continuous, RK4-weighted, every {every}th step"),
                        times(&r.trace),
                        col(&r.trace, |x| x.tau[i]),
                    ));
                }
                panels.push(p);
            }
        }
        let rows = names.len().max(1) as u32;
        let mut f = Figure::new(title, panels, 2);
        f.width = 1600;
        f.height = 110 + 340 * rows;
        f
    };
    let fixed: Vec<String> = PAPER_K.iter().map(|k| format!("smc-fixed K={k}")).collect();
    save_fig(
        &torque_grid(
            // The sampling of each series is in its legend: the title fits its figure.
            "Figs. 5–6 — control input, fixed gain",
            &fixed,
        ),
        dir,
        FIGURE_STEMS[2],
    )?;
    save_fig(
        &torque_grid(
            "Figs. 7–8 — control input, adaptive gain",
            &["smc-fuzzy".to_string(), "afsmc".to_string()],
        ),
        dir,
        FIGURE_STEMS[3],
    )?;

    // Figs. 9–12: joint tracking of afsmc.
    let one: Vec<(&str, &[TracePoint])> = vec![("afsmc", tr)];
    let j = ["joint 1", "joint 2"];
    save_fig(
        &tall(
            "Fig. 9 — position tracking of both joints (afsmc)",
            joint_panels(
                [j[0], j[1]],
                "q [rad]",
                &one,
                |p, i| p.q[i],
                Some(&|p: &TracePoint, i: usize| p.q_ref[i]),
            ),
        ),
        dir,
        FIGURE_STEMS[4],
    )?;
    save_fig(
        &tall(
            "Fig. 10 — position error e = q − q_d of both joints (afsmc)",
            joint_panels([j[0], j[1]], "e [mrad]", &one, |p, i| p.e[i] * 1e3, None),
        ),
        dir,
        FIGURE_STEMS[5],
    )?;
    save_fig(
        &tall(
            "Fig. 11 — velocity tracking of both joints (afsmc)",
            joint_panels(
                [j[0], j[1]],
                "q̇ [rad/s]",
                &one,
                |p, i| p.qd[i],
                Some(&|p: &TracePoint, i: usize| p.qd_ref[i]),
            ),
        ),
        dir,
        FIGURE_STEMS[6],
    )?;
    save_fig(
        &tall(
            "Fig. 12 — velocity error ė = q̇ − q̇_d of both joints (afsmc)",
            joint_panels([j[0], j[1]], "ė [mrad/s]", &one, |p, i| p.ed[i] * 1e3, None),
        ),
        dir,
        FIGURE_STEMS[7],
    )?;

    // Fig. 13: task-space path and error norm.
    {
        let mut path = Panel::new("End-effector path", "x [m]", "y [m]");
        path.equal_aspect = true;
        path.series.push(Series::new(
            "reference x_d",
            col(tr, |p| p.x_ref[0]),
            col(tr, |p| p.x_ref[1]),
            Style::Dashed,
        ));
        path.series.push(Series::line(
            "afsmc",
            col(tr, |p| p.x[0]),
            col(tr, |p| p.x[1]),
        ));
        let mut err = Panel::new("Task-space error ‖x − x_d‖", "time t [s]", "‖x − x_d‖ [mm]");
        err.series.push(Series::line(
            "",
            times(tr),
            col(tr, |p| {
                let dx = p.x[0] - p.x_ref[0];
                let dy = p.x[1] - p.x_ref[1];
                (dx * dx + dy * dy).sqrt() * 1e3
            }),
        ));
        let mut f = Figure::new(
            "Fig. 13 — trajectory tracking in the task space (afsmc)",
            vec![path, err],
            2,
        );
        f.width = 1500;
        f.height = 700;
        save_fig(&f, dir, FIGURE_STEMS[8])?;
    }

    // Fig. 14: stick figures over one period of the path.
    {
        let geo = study.geometry();
        let horizon = tr.last().map(|p| p.t).unwrap_or(0.0);
        let period = path_period(study, horizon);
        let mut arm_x = Vec::new();
        let mut arm_y = Vec::new();
        let mut jx = Vec::new();
        let mut jy = Vec::new();
        let poses = 10;
        let mut shown = Vec::new();
        for n in 0..poses {
            let t = period * n as f64 / poses as f64;
            let Some(p) = tr
                .iter()
                .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
            else {
                break;
            };
            if shown.last() == Some(&p.t) {
                continue;
            }
            shown.push(p.t);
            let elbow = [geo.l1 * p.q[0].cos(), geo.l1 * p.q[0].sin()];
            arm_x.extend([0.0, elbow[0], p.x[0], f64::NAN]);
            arm_y.extend([0.0, elbow[1], p.x[1], f64::NAN]);
            jx.extend([elbow[0], p.x[0]]);
            jy.extend([elbow[1], p.x[1]]);
        }
        let mut pn = Panel::new(
            format!(
                "Arm at {} evenly spaced times over one path period (0–{} s)",
                shown.len(),
                sig(period, 3)
            ),
            "x [m]",
            "y [m]",
        );
        pn.equal_aspect = true;
        pn.series.push(Series::new(
            "reference path",
            col(tr, |p| p.x_ref[0]),
            col(tr, |p| p.x_ref[1]),
            Style::Dashed,
        ));
        pn.series
            .push(Series::line("links base → elbow → tip", arm_x, arm_y));
        pn.series
            .push(Series::new("elbow and tip", jx, jy, Style::Points));
        pn.series
            .push(Series::new("base", vec![0.0], vec![0.0], Style::Points));
        let mut f = Figure::new("Fig. 14 — pose trajectory (afsmc)", vec![pn], 1);
        f.width = 1000;
        f.height = 900;
        save_fig(&f, dir, FIGURE_STEMS[9])?;
    }
    Ok(())
}

// ------------------------------------------------------------------------- report

struct Firing {
    mean: [[f64; NSETS]; 2],
    max: [[f64; NSETS]; 2],
}

fn firing(tr: &[TracePoint]) -> Firing {
    let mut mean = [[0.0; NSETS]; 2];
    let mut max = [[0.0f64; NSETS]; 2];
    for p in tr {
        for i in 0..2 {
            for l in 0..NSETS {
                mean[i][l] += p.xi[i][l];
                max[i][l] = max[i][l].max(p.xi[i][l]);
            }
        }
    }
    let n = tr.len().max(1) as f64;
    for row in mean.iter_mut() {
        for x in row.iter_mut() {
            *x /= n;
        }
    }
    Firing { mean, max }
}

/// The chattering verdict, per mode, computed from the total variations.
struct Verdict {
    text: String,
    holds: bool,
}

fn chattering_verdict(runs: &[Run], mode: RunMode) -> Verdict {
    let get = |n: &str| {
        runs.iter()
            .find(|r| r.mode == mode && r.ctrl.name == n)
            .map(|r| &r.metrics)
    };
    let fixed: Vec<&Metrics> = PAPER_K
        .iter()
        .filter_map(|k| get(&format!("smc-fixed K={k}")))
        .collect();
    let (Some(af), Some(fz)) = (get("afsmc"), get("smc-fuzzy")) else {
        return Verdict {
            text: "not evaluated (runs missing)".into(),
            holds: false,
        };
    };
    if fixed.len() != PAPER_K.len() {
        return Verdict {
            text: "not evaluated (runs missing)".into(),
            holds: false,
        };
    }
    let any_div = af.diverged || fz.diverged || fixed.iter().any(|m| m.diverged);
    let mut parts = Vec::new();
    let mut grows_all = true;
    let mut smooth_all = true;
    for i in 0..2 {
        let tv: Vec<f64> = fixed.iter().map(|m| m.joint[i].tv).collect();
        let grows = tv.windows(2).all(|w| w[1] > w[0]);
        grows_all &= grows;
        let min_fixed = tv.iter().copied().fold(f64::INFINITY, f64::min);
        let a = af.joint[i].tv;
        let smooth = a < min_fixed;
        smooth_all &= smooth;
        let kstr: Vec<String> = PAPER_K
            .iter()
            .zip(&tv)
            .map(|(k, v)| format!("K = {k}: {}", sig(*v, 3)))
            .collect();
        parts.push(format!(
            "joint {}: smc-fixed TV {} N·m/s, which {}; afsmc {} N·m/s, {} the smallest fixed-K \
             value (K = 2 has {}× afsmc's, K = 100 {}×); smc-fuzzy {} N·m/s",
            i + 1,
            kstr.join(", "),
            if grows {
                "grows with K"
            } else {
                "does not grow monotonically with K"
            },
            sig(a, 3),
            if smooth { "below" } else { "not below" },
            sig(ratio(tv[0], a), 3),
            sig(ratio(tv[2], a), 3),
            sig(fz.joint[i].tv, 3),
        ));
    }
    let holds = grows_all && smooth_all && !any_div;
    let head = if any_div {
        "**Not decidable in full: at least one run diverged** (its TV covers only the time before divergence)."
            .to_string()
    } else if holds {
        "**The paper's claim holds here**: chattering grows with K on both joints, and the \
         adaptive law's torque varies less than every fixed-gain one."
            .to_string()
    } else if grows_all {
        "**The claim holds only in part**: chattering grows with K, but the adaptive law's torque \
         does not vary less than every fixed-gain one."
            .to_string()
    } else if smooth_all {
        "**The claim holds only in part**: the adaptive law's torque varies less than every \
         fixed-gain one, but chattering does not grow monotonically with K."
            .to_string()
    } else {
        "**The claim does not hold here**: chattering does not grow monotonically with K and \
         the adaptive law's torque is not the smoothest."
            .to_string()
    };
    Verdict {
        text: format!("{head} In numbers — {}.", parts.join("; ")),
        holds,
    }
}

/// A table block from a header and rows of cells.
fn table(head: &[&str], rows: Vec<Vec<String>>) -> Block {
    Block::Table {
        head: head.iter().map(|h| h.to_string()).collect(),
        rows,
    }
}

/// A level-2 heading with its anchor.
fn h2(d: &mut Vec<Block>, text: &str, id: &str) {
    d.push(Block::H(2, text.into(), id.into()));
}

/// The captions of [`FIGURE_STEMS`], in the same order.
const FIGURE_CAPTIONS: [&str; 10] = [
    "Fig. 3 — fuzzy memberships μ_l(s), normalized ξ_l(s), and the range of s visited",
    "Fig. 4 — switching term k_i(t), robust estimate μ̂(t), consequents θ_ZO, θ_PS (afsmc)",
    "Figs. 5–6 — control input of links 1 and 2, smc-fixed K = 2, 15, 100",
    "Figs. 7–8 — control input of links 1 and 2, afsmc and smc-fuzzy",
    "Fig. 9 — joint position tracking (afsmc)",
    "Fig. 10 — joint position error, mrad (afsmc)",
    "Fig. 11 — joint velocity tracking (afsmc)",
    "Fig. 12 — joint velocity error, mrad/s (afsmc)",
    "Fig. 13 — end-effector path vs reference, and ‖x − x_d‖ in mm (afsmc)",
    "Fig. 14 — arm poses over one period of the path (afsmc)",
];

/// The report's document (sections 1–4: what was run, Table 3, tracking, chattering, the
/// fuzzy sets, the differences and the figures), rendered to report.md and report.html.
#[allow(clippy::too_many_arguments)]
fn report_doc(
    study: &Study,
    cont_study: &Study,
    samp_study: &Study,
    rate: f64,
    every: u32,
    runs: &[Run],
    fire: &Firing,
    verdicts: &[(RunMode, Verdict)],
) -> Vec<Block> {
    let mut d: Vec<Block> = Vec::new();
    let cont: Vec<&Run> = runs
        .iter()
        .filter(|r| r.mode == RunMode::Continuous)
        .collect();
    let samp: Vec<&Run> = runs.iter().filter(|r| r.mode == RunMode::Sampled).collect();
    let af = cont
        .iter()
        .find(|r| r.ctrl.kind == ControllerKind::Afsmc)
        .copied();
    let g = study.controllers[0].gains;
    let dt = study.sim.dt;
    let plant = study.nominal_plant();
    let f2 = |x: [f64; 2]| format!("diag({}, {})", num(x[0]), num(x[1]));
    let f5 = |x: [f64; NSETS]| {
        format!(
            "[{}]",
            x.iter().map(|v| num(*v)).collect::<Vec<_>>().join(", ")
        )
    };

    d.push(Block::H(
        1,
        "Reproduction of the paper's simulation (section 4)".into(),
        "top".into(),
    ));
    d.push(Block::P(format!(
        "Study **{}** — {}. Paper: *Adaptive Fuzzy Sliding Mode and Robust Tracking Control for \
         Manipulators with Uncertain Dynamics*, section 4, Figures 3–14 and Table 3. Every number \
         below comes from the runs of this report; the paper's values are printed beside ours, \
         never used to tune anything.",
        study.name, study.description
    )));

    // ---- what was run
    h2(&mut d, "What was run", "run");
    let p = &study.path;
    let kv = |k: &str, v: String| vec![k.to_string(), v];
    d.push(table(
        &["setting", "value"],
        vec![
            kv(
                "horizon",
                format!("{} s ({} steps)", num(study.sim.horizon), study.sim.steps),
            ),
            kv("step dt", format!("{} s (fixed step)", num(dt))),
            kv(
                "solver",
                "classical RK4, f64, on the deviation state (e, ė) from the reference".into(),
            ),
            kv(
                "continuous mode",
                format!(
                    "the law evaluated in every RK4 stage (the paper's ODE); applied torque = RK4-weighted (τ₁+2τ₂+2τ₃+τ₄)/6 per step; traced every {} steps ({} s) for the figures",
                    study.trace_every,
                    sig(study.trace_every as f64 * dt, 3)
                ),
            ),
            kv(
                "sampled mode",
                format!(
                    "digital controller at {} Hz (every {} plant steps), zero-order hold, adaptive states updated at that rate (forward Euler); metrics only",
                    num(rate),
                    every
                ),
            ),
            kv(
                "plant",
                format!(
                    "nominal: m = ({}, {}) kg, l = ({}, {}) m, s = ({}, {}) m, I = ({}, {}) kg·m², g = {} m/s², payload {} kg, viscous ({}, {}), Coulomb ({}, {}), gravity = {}",
                    num(plant.arm.m1), num(plant.arm.m2), num(plant.arm.l1), num(plant.arm.l2),
                    num(plant.arm.s1), num(plant.arm.s2), num(plant.arm.i1), num(plant.arm.i2),
                    num(plant.arm.g), num(plant.arm.payload), num(plant.viscous[0]), num(plant.viscous[1]),
                    num(plant.coulomb[0]), num(plant.coulomb[1]),
                    match plant.arm.gravity { Gravity::Physical => "physical", Gravity::PaperEq31 => "paper-eq31 (printed)" }
                ),
            ),
            kv(
                "disturbance",
                format!(
                    "d_i = {}·sin(2π({}·t + {})), {}·sin(2π({}·t + {})) N·m (paper: sin πt, sin 2πt)",
                    num(plant.dist_amp[0]), num(plant.dist_freq[0]), num(plant.dist_phase[0]),
                    num(plant.dist_amp[1]), num(plant.dist_freq[1]), num(plant.dist_phase[1])
                ),
            ),
            kv(
                "initial error",
                format!(
                    "e(0) = ({}, {}) rad, ė(0) = 0",
                    num(plant.e0[0]),
                    num(plant.e0[1])
                ),
            ),
            kv(
                "reference",
                format!(
                    "x_d = {} + {}·cos({}·t + {}), y_d = {} + {}·cos({}·t + {}) (metres)",
                    num(p.cx),
                    num(p.ax),
                    num(p.wx),
                    num(p.phx),
                    num(p.cy),
                    num(p.ay),
                    num(p.wy),
                    num(p.phy)
                ),
            ),
            kv(
                "gains (paper)",
                format!(
                    "Λ = {}, A = {}, γ = {}, ε = {}",
                    f2(g.lambda),
                    f2(g.a),
                    num(g.gamma),
                    num(g.eps)
                ),
            ),
            kv(
                "gains (project defaults)",
                format!(
                    "centres α = {}, σ = {}, θ(0) = {} / {}, η = {}, μ̂(0) = {}",
                    f5(g.centres),
                    num(g.sigma),
                    f5(g.theta0[0]),
                    f5(g.theta0[1]),
                    num(g.eta),
                    num(g.mu0)
                ),
            ),
            kv(
                "controllers",
                format!(
                    "afsmc (eq. 30), smc-fuzzy (eq. 25), smc-fixed (eq. 12) with K = {} N·m; all share the gains above",
                    PAPER_K.map(num).join(", ")
                ),
            ),
        ],
    ));
    d.push(Block::P(
        "Defaults the paper leaves open, and why ours:".into(),
    ));
    d.push(Block::List(vec![
        format!(
            "**Simulation length, step and solver** are not stated. The horizon is {} s; \
             dt = {} s fixed-step RK4 keeps dt·λ_fast below the stability bound with these gains \
             (the step-size self-check `check_step` measures the effect of halving it).",
            sig(study.sim.horizon, 3),
            sig(dt, 3)
        ),
        "**Membership functions (Fig. 3)** did not survive extraction: centres, σ, θ(0), η and \
         μ̂(0) are the project's documented defaults (study file), not the paper's."
            .into(),
        "**Units of the path**: the paper labels x_d, y_d in mm; with 0.25 m links the path can \
         only be in metres."
            .into(),
        "**Printed typos fixed** (MODEL.md): e = q − q_d, the C matrix with its velocity factors \
         (Christoffel form), physical gravity unless `gravity = \"paper-eq31\"`, μ̂̇ = +γρ‖s‖."
            .into(),
    ]));
    let mut notes = Vec::new();
    for c in &cont {
        if let Some(n) = step_check_note(cont_study, &c.ctrl) {
            notes.push(format!("continuous, {}: {n}", c.ctrl.name));
        }
    }
    for c in &samp {
        if let Some(n) = step_check_note(samp_study, &c.ctrl) {
            notes.push(format!("sampled, {}: {n}", c.ctrl.name));
        }
    }
    if !notes.is_empty() {
        d.push(Block::P("Step-size warnings for these runs:".into()));
        d.push(Block::List(notes));
    }

    // ---- Table 3
    h2(
        &mut d,
        "Table 3: task-space errors of afsmc, paper vs ours",
        "table3",
    );
    if let Some(af) = af {
        let ours = table3_ours(&af.metrics);
        d.push(Block::P(format!(
            "Position errors in mm, velocity errors in mm/s (the paper prints \"mm\" for both). \
             Max, mean of |·| and RMS over the run at every step; ours is the continuous-mode run{}.",
            if af.metrics.diverged {
                format!(" (**{}**)", diverged_note(&af.metrics))
            } else {
                String::new()
            }
        )));
        let mut rows = Vec::new();
        for (a, an) in ["x", "y"].iter().enumerate() {
            for (k, (kn, unit)) in [("position", "mm"), ("velocity", "mm/s")]
                .iter()
                .enumerate()
            {
                for (j, st) in ["max", "mean", "RMS"].iter().enumerate() {
                    let pv = PAPER_TABLE3[a][k][j];
                    let ov = ours[a][k][j];
                    rows.push(vec![
                        an.to_string(),
                        format!("{kn} [{unit}]"),
                        st.to_string(),
                        num(pv),
                        sig(ov, 3),
                        sig(ratio(ov, pv), 3),
                    ]);
                }
            }
        }
        d.push(table(
            &["axis", "error", "stat", "paper", "ours", "ours / paper"],
            rows,
        ));
        d.push(Block::P(format!(
            "The paper's x and y **position** rows are identical to four digits (max 0.0889, \
             mean 0.0036, RMS 0.0116 on both axes), although the two axes follow different \
             paths (cos πt vs cos πt/2) under different disturbances: that is suspicious, most \
             likely one row copied into the other. Ours differ between axes: position max {} vs {} \
             mm, RMS {} vs {} mm (x vs y).",
            sig(ours[0][0][0], 3),
            sig(ours[1][0][0], 3),
            sig(ours[0][0][2], 3),
            sig(ours[1][0][2], 3)
        )));
    } else {
        d.push(Block::P("(no afsmc run)".into()));
    }

    // ---- tracking table
    h2(
        &mut d,
        "Tracking, all five controllers (continuous mode)",
        "tracking",
    );
    let rows = cont
        .iter()
        .map(|r| {
            let m = &r.metrics;
            let v = |n: &str| m.get(n).unwrap_or(f64::NAN);
            vec![
                r.ctrl.name.clone(),
                sig(v("task.pos.max") * 1e3, 3),
                sig(v("task.pos.rms") * 1e3, 3),
                sig(v("task.vel.rms") * 1e3, 3),
                sig(v("joint1.pos.max") * 1e3, 3),
                sig(v("joint2.pos.max") * 1e3, 3),
                sig(v("joint1.pos.rms") * 1e3, 3),
                sig(v("joint2.pos.rms") * 1e3, 3),
                sig(v("tau.rms"), 3),
                sig(v("tau.max"), 3),
                diverged_note(m),
            ]
        })
        .collect();
    d.push(table(
        &[
            "controller",
            "task pos max [mm]",
            "task pos RMS [mm]",
            "task vel RMS [mm/s]",
            "e₁ max [mrad]",
            "e₂ max [mrad]",
            "e₁ RMS [mrad]",
            "e₂ RMS [mrad]",
            "τ RMS [N·m]",
            "max |τ| [N·m]",
            "diverged",
        ],
        rows,
    ));
    d.push(Block::P(
        "τ RMS is over both joints (√((τ₁,RMS² + τ₂,RMS²)/2)); max |τ| over both joints and the run."
            .into(),
    ));

    // ---- chattering
    h2(
        &mut d,
        "Chattering: total variation of the applied torque",
        "chattering",
    );
    d.push(Block::P(format!(
        "TV = Σ_k |τ(k) − τ(k−1)| / T, in N·m/s, of the torque actually applied: the RK4-weighted \
         torque of each step in continuous mode (the boundary value alone would hide sign \
         alternations inside the RK4 stages), the held torque of the digital controller in \
         sampled mode ({} Hz). A smooth torque that only follows the reference has a TV of the \
         order of its mean |dτ/dt|; chattering adds to it.",
        sig(rate, 4)
    )));
    let rows = cont
        .iter()
        .map(|r| {
            let sm = samp.iter().find(|x| x.ctrl.name == r.ctrl.name);
            let (a, b, note) = match sm {
                Some(x) => (
                    sig(x.metrics.joint[0].tv, 3),
                    sig(x.metrics.joint[1].tv, 3),
                    diverged_note(&x.metrics),
                ),
                None => ("–".into(), "–".into(), "–".into()),
            };
            vec![
                r.ctrl.name.clone(),
                sig(r.metrics.joint[0].tv, 3),
                sig(r.metrics.joint[1].tv, 3),
                a,
                b,
                if note == "no" {
                    "bounded".to_string()
                } else {
                    note
                },
            ]
        })
        .collect();
    let (tv1, tv2) = (
        format!("TV τ₁ sampled {} Hz", sig(rate, 4)),
        format!("TV τ₂ sampled {} Hz", sig(rate, 4)),
    );
    d.push(table(
        &[
            "controller",
            "TV τ₁ continuous",
            "TV τ₂ continuous",
            &tv1,
            &tv2,
            "sampled run",
        ],
        rows,
    ));
    d.push(Block::P(
        "The paper's claim (Figs. 5–8): with a fixed gain the input chatters, more so the larger \
         K; the fuzzy adaptive gain keeps it smooth."
            .into(),
    ));
    d.push(Block::List(
        verdicts
            .iter()
            .map(|(mode, v)| {
                let label = match mode {
                    RunMode::Continuous => "Continuous mode".to_string(),
                    RunMode::Sampled => format!("Sampled mode at {} Hz", sig(rate, 4)),
                };
                format!("{label}: {}", v.text)
            })
            .collect(),
    ));
    // What the step boundaries see: the sign of s and the switching term there.
    d.push(Block::P(format!(
        "What the step boundaries see in continuous mode (from the trace, one sample per {} steps): \
         the share of samples in which s_i has its majority sign, and the mean switching term k_i \
         at the boundary, against the mean of |τ_i| actually applied.",
        study.trace_every
    )));
    let mut hidden = Vec::new();
    let mut rows = Vec::new();
    for r in &cont {
        let n = r.trace.len().max(1) as f64;
        let share = |i: usize| {
            let pos = r.trace.iter().filter(|p| p.s[i] > 0.0).count() as f64 / n;
            pos.max(1.0 - pos)
        };
        let kbar = |i: usize| r.trace.iter().map(|p| p.k[i]).sum::<f64>() / n;
        rows.push(vec![
            r.ctrl.name.clone(),
            sig(share(0), 3),
            sig(share(1), 3),
            sig(kbar(0), 3),
            sig(kbar(1), 3),
            sig(r.metrics.joint[0].tau.mean, 3),
            sig(r.metrics.joint[1].tau.mean, 3),
        ]);
        if r.ctrl.kind == ControllerKind::SmcFixed {
            for i in 0..2 {
                if share(i) > 0.9 && kbar(i).abs() > 0.9 * r.ctrl.gains.k[i] {
                    hidden.push(format!(
                        "{} joint {} (s_{} has one sign in {} % of the boundary samples, mean k = {} N·m)",
                        r.ctrl.name,
                        i + 1,
                        i + 1,
                        sig(share(i) * 100.0, 3),
                        sig(kbar(i), 3)
                    ));
                }
            }
        }
    }
    d.push(table(
        &[
            "controller",
            "majority-sign share s₁",
            "majority-sign share s₂",
            "mean boundary k₁ [N·m]",
            "mean boundary k₂ [N·m]",
            "mean |τ₁| applied [N·m]",
            "mean |τ₂| applied [N·m]",
        ],
        rows,
    ));
    d.push(Block::P(if hidden.is_empty() {
        "No fixed-gain run keeps one sign of s at the step boundaries: the continuous-mode TV \
         is not masked by sign alternation inside the RK4 stages."
            .into()
    } else {
        format!(
            "**Chattering hidden inside the RK4 stages**: {}. There the switching term at the \
             step boundaries is ≈ ±K throughout, yet the torque RK4 applies stays near the smooth \
             torque: sgn(s) alternates between the stages of each step (the stage-level limit \
             cycle of MODEL.md), and the weighted average cancels most of −K·sgn(s). The \
             continuous-mode TV of these runs therefore understates their chattering, and their \
             tracking is that of a controller without the switching term; the sampled mode \
             (torque held over a control period) is the honest measure.",
            hidden.join("; ")
        )
    }));
    let worst = cont
        .iter()
        .map(|r| crate::sim::stability::fast_mode(r.ctrl.kind, &r.ctrl.gains, &study.model).rate)
        .fold(0.0f64, f64::max);
    d.push(Block::P(format!(
        "A digital controller needs T_c·λ_fast ≤ 2 to be stable: with the largest λ_fast of these \
         five controllers ({} 1/s, nominal model) that is a control rate of at least {} Hz; this \
         report's sampled runs use {} Hz (T_c·λ_fast = {}).",
        sig(worst, 3),
        sig(worst / 2.0, 3),
        num(rate),
        sig(worst / rate, 3)
    )));

    // ---- firing
    h2(
        &mut d,
        "Which fuzzy sets fire (afsmc, continuous run)",
        "firing",
    );
    if let Some(af) = af {
        let sr = s_range(&af.trace);
        d.push(Block::P(format!(
            "Mean and maximum of the normalized firing strength ξ_l(s_i) over the {} trace points; \
             s₁ ∈ [{}, {}] rad/s and s₂ ∈ [{}, {}] rad/s were visited (σ = {}).",
            af.trace.len(),
            sig(sr[0].0, 3),
            sig(sr[0].1, 3),
            sig(sr[1].0, 3),
            sig(sr[1].1, 3),
            sig(g.sigma, 3)
        )));
        let rows = SET_NAMES
            .iter()
            .enumerate()
            .map(|(l, set)| {
                vec![
                    set.to_string(),
                    sig(g.centres[l], 3),
                    sig(fire.mean[0][l], 3),
                    sig(fire.mean[1][l], 3),
                    sig(fire.max[0][l], 3),
                    sig(fire.max[1][l], 3),
                    sig(af.metrics.theta[0][l], 4),
                    sig(af.metrics.theta[1][l], 4),
                ]
            })
            .collect();
        d.push(table(
            &[
                "set",
                "centre α",
                "mean ξ joint 1",
                "mean ξ joint 2",
                "max ξ joint 1",
                "max ξ joint 2",
                "final θ joint 1 [N·m]",
                "final θ joint 2 [N·m]",
            ],
            rows,
        ));
        let active: Vec<String> = (0..2)
            .map(|i| {
                let sets: Vec<&str> = (0..NSETS)
                    .filter(|&l| fire.mean[i][l] >= 0.01)
                    .map(|l| SET_NAMES[l])
                    .collect();
                format!("joint {}: {}", i + 1, sets.join(", "))
            })
            .collect();
        let zo_share = fire.mean[0][2].min(fire.mean[1][2]);
        d.push(Block::P(format!(
            "Sets with a mean firing strength of at least 1 %: {}. {}Final robust estimate μ̂ = {}.",
            active.join("; "),
            if zo_share > 0.9 {
                format!(
                    "ZO carries at least {} % of the weight on both joints: the fuzzy gain is \
                     nearly k_i ≈ θ_ZO,i, an integral action η∫s_i dt. ",
                    sig(zo_share * 100.0, 3)
                )
            } else {
                String::new()
            },
            sig(af.metrics.mu, 4)
        )));
    }

    // ---- differences
    h2(&mut d, "Differences from the paper", "differences");
    if let Some(af) = af {
        let ours = table3_ours(&af.metrics);
        let mut cells = Vec::new();
        for a in 0..2 {
            for k in 0..2 {
                for j in 0..3 {
                    cells.push(ratio(ours[a][k][j], PAPER_TABLE3[a][k][j]));
                }
            }
        }
        let fin: Vec<f64> = cells.iter().copied().filter(|x| x.is_finite()).collect();
        let lo = fin.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = fin.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pos: Vec<f64> = (0..2)
            .flat_map(|a| (0..3).map(move |j| (a, j)))
            .map(|(a, j)| ratio(ours[a][0][j], PAPER_TABLE3[a][0][j]))
            .collect();
        let vel: Vec<f64> = (0..2)
            .flat_map(|a| (0..3).map(move |j| (a, j)))
            .map(|(a, j)| ratio(ours[a][1][j], PAPER_TABLE3[a][1][j]))
            .collect();
        let gm = |v: &[f64]| {
            let f: Vec<f64> = v
                .iter()
                .copied()
                .filter(|x| x.is_finite() && *x > 0.0)
                .collect();
            if f.is_empty() {
                f64::NAN
            } else {
                (f.iter().map(|x| x.ln()).sum::<f64>() / f.len() as f64).exp()
            }
        };
        d.push(Block::P(format!(
            "Across the twelve cells of Table 3, ours / paper ranges from {} to {} (geometric mean \
             {} for the position cells, {} for the velocity cells). In particular: position max \
             {}× (x) and {}× (y), position RMS {}× and {}×, velocity max {}× and {}×, velocity RMS \
             {}× and {}×.",
            sig(lo, 3),
            sig(hi, 3),
            sig(gm(&pos), 3),
            sig(gm(&vel), 3),
            sig(pos[0], 3),
            sig(pos[3], 3),
            sig(pos[2], 3),
            sig(pos[5], 3),
            sig(vel[0], 3),
            sig(vel[3], 3),
            sig(vel[2], 3),
            sig(vel[5], 3)
        )));
        // (t, ‖x − x_d‖, |sin q2_ref|) at the largest error; (t, min |sin q2_ref|).
        let mut peak = (f64::NAN, 0.0f64, f64::NAN);
        let mut fold = (f64::NAN, f64::INFINITY);
        for p in &af.trace {
            let d = ((p.x[0] - p.x_ref[0]).powi(2) + (p.x[1] - p.x_ref[1]).powi(2)).sqrt();
            let s2 = p.q_ref[1].sin().abs();
            if d > peak.1 {
                peak = (p.t, d, s2);
            }
            if s2 < fold.1 {
                fold = (p.t, s2);
            }
        }
        d.push(Block::P("Likely reasons, none of them tuned away:".into()));
        d.push(Block::List(vec![
            format!(
                "**Simulation length, step and solver are unknown.** Means and RMS values depend on \
                 the horizon (ours {} s) and maxima on what the solver resolves (ours fixed-step RK4 \
                 at {} s; the textbook programs this setup resembles use variable-step ode45).",
                sig(study.sim.horizon, 3),
                sig(dt, 3)
            ),
            format!(
                "**The membership functions of Fig. 3 are lost**, so the fuzzy gain's slope near \
                 s = 0 — which acts like extra feedback — is ours (θ₀ spread / σ ≈ {} N·m·s/rad at \
                 start), not the paper's.",
                sig(g.fuzzy_slope(), 3)
            ),
            format!(
                "**Units.** The paper labels its path in mm; if its Table 3 carried the same mislabel \
                 (values really in metres), ours / paper would be a further 1000× smaller \
                 (position max {}× instead of {}×). The velocity columns are printed as mm; we read mm/s.",
                sig(pos[0] / 1000.0, 3),
                sig(pos[0], 3)
            ),
            format!(
                "**Gravity**: we use the physical gravity vector (`gravity = \"{}\"` in this study); \
                 the printed G₁, G₂ are dimensionally inconsistent. The controller's model and the \
                 plant use the same expression, so the model-based term cancels it either way; the \
                 choice moves the torque more than the errors (not measured in this report).",
                match study.plant_gravity {
                    Gravity::Physical => "physical",
                    Gravity::PaperEq31 => "paper-eq31",
                }
            ),
            "**The C-matrix typo is fixed** (velocity factors restored, Christoffel form); the \
             printed C would give a different Ĉq̇_r and a different plant."
                .into(),
            format!(
                "**Initial condition**: the paper mentions \"a minor tracking error\" in the initial \
                 stage; our plant starts on the reference (e(0) = ({}, {}) rad). Our largest \
                 task-space error ({} mm) occurs at t = {} s, where the reference has |sin q₂| = {} \
                 (the arm is most folded, |sin q₂| = {}, at t = {} s).",
                num(plant.e0[0]),
                num(plant.e0[1]),
                sig(peak.1 * 1e3, 3),
                sig(peak.0, 3),
                sig(peak.2, 3),
                sig(fold.1, 3),
                sig(fold.0, 3)
            ),
            "**The paper's identical x and y position rows** cannot both be right, so at most \
             one of our position rows can be compared with its counterpart."
                .into(),
        ]));
    }

    // ---- figures
    h2(&mut d, "Figures", "figures");
    d.push(Block::P(format!(
        "The torque figures show the continuous mode's applied (RK4-weighted) torque at one sample \
         per {} steps and the digital controller's held torque at every control update, so \
         chattering appears as a band; the TV table above is computed at every step.",
        study.trace_every
    )));
    for stem in FIGURE_STEMS {
        d.push(Block::Fig(stem.into()));
    }
    d.push(Block::P(format!(
        "Files: `summary.json` (every metric, schema `{SCHEMA}`), `study.resolved.toml` (the \
         study with every default filled in), `figures/` (each figure as png and svg)."
    )));
    d
}

/// Reproduce the paper's simulation section for `study` into `out`; returns a short
/// console summary. `control_rate_hz` is the digital controller's rate for the sampled
/// chattering runs and must divide `1/dt`.
pub fn reproduce(study: &Study, out: &Path, control_rate_hz: f64) -> anyhow::Result<String> {
    let ctrls = five_controllers(study)?;
    let cont_study = continuous_study(study);
    let (samp_study, every) = sampled_study(study, control_rate_hz)?;
    // Before any work: `out` can take the report; the folder is built beside it and swapped
    // in as one set at the end (report/outdir.rs), as `run` does.
    let staged = Staged::begin(out)?;
    let reference = Arc::new(study.reference().map_err(|e| anyhow!("reference: {e}"))?);
    let plant = study.nominal_plant();
    let trace_every = study.trace_every;

    let jobs: Vec<(NamedController, RunMode)> = [RunMode::Continuous, RunMode::Sampled]
        .iter()
        .flat_map(|m| ctrls.iter().map(move |c| (c.clone(), *m)))
        .collect();
    let runs: Vec<Run> = jobs
        .into_par_iter()
        .map(|(ctrl, mode)| -> anyhow::Result<Run> {
            let st = match mode {
                RunMode::Continuous => &cont_study,
                RunMode::Sampled => &samp_study,
            };
            let batch = st.batch(&ctrl, vec![plant], reference.clone());
            batch.check().map_err(|e| anyhow!("{}: {e}", ctrl.name))?;
            // The digital controller is traced at every control update: sampling its held
            // torque every `trace_every` steps would alias a ±K alternation of period two
            // control periods into a constant offset.
            let te = match mode {
                RunMode::Continuous => trace_every,
                RunMode::Sampled => every as u64,
            };
            let (metrics, trace) = run_single::<f64>(&batch, 0, Some(te));
            Ok(Run {
                ctrl,
                mode,
                metrics,
                trace,
            })
        })
        .collect::<anyhow::Result<_>>()?;

    let fig_dir = staged.dir().join("figures");
    std::fs::create_dir_all(&fig_dir).with_context(|| format!("creating {}", fig_dir.display()))?;
    figures(study, &fig_dir, &runs, control_rate_hz)?;

    let af = &runs[0];
    let fire = firing(&af.trace);
    let verdicts = vec![
        (
            RunMode::Continuous,
            chattering_verdict(&runs, RunMode::Continuous),
        ),
        (
            RunMode::Sampled,
            chattering_verdict(&runs, RunMode::Sampled),
        ),
    ];
    let mut doc = report_doc(
        study,
        &cont_study,
        &samp_study,
        control_rate_hz,
        every,
        &runs,
        &fire,
        &verdicts,
    );

    let digital = digital_section(study, &ctrls, &fig_dir)?;
    let provenance =
        crate::results::provenance::Provenance::collect("CPU, f64 (single-plant runs)");
    doc.extend(digital.blocks);
    h2(&mut doc, "Provenance", "provenance");
    doc.push(kv_table(provenance.rows()));
    // The figures as written (each saved as png and svg above), for both renderers.
    let digital_caption = format!(
        "Applied torque at {} Hz, ideal sampled vs as built",
        num(DIGITAL_RATES[0])
    );
    let mut figs = HashMap::new();
    for (stem, caption) in FIGURE_STEMS
        .iter()
        .zip(FIGURE_CAPTIONS)
        .chain([(&DIGITAL_FIGURE_STEM, digital_caption.as_str())])
    {
        let p = fig_dir.join(format!("{stem}.svg"));
        if p.is_file() {
            let svg =
                std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
            figs.insert(
                stem.to_string(),
                FigOut {
                    caption: caption.to_string(),
                    svg: Some(svg),
                    error: None,
                },
            );
        }
    }
    let summary = json!({
        "provenance": provenance,
        "schema": SCHEMA,
        "study": study.name,
        "dt": study.sim.dt,
        "horizon": study.sim.horizon,
        "steps": study.sim.steps,
        "trace_every": study.trace_every,
        "control_rate_hz": control_rate_hz,
        "sampled_every": every,
        "runs": runs.iter().map(metrics_json).collect::<Vec<_>>(),
        "paper_table3": {
            "note": "as printed; the x and y position rows are identical (suspicious); velocity printed as mm, read as mm/s",
            "values": table3_json(&PAPER_TABLE3),
        },
        "table3_ours": table3_json(&table3_ours(&af.metrics)),
        "fuzzy_firing": {
            "sets": SET_NAMES,
            "mean_xi": fire.mean,
            "max_xi": fire.max,
        },
        "chattering_claim_holds": {
            "continuous": verdicts[0].1.holds,
            "sampled": verdicts[1].1.holds,
        },
        "figures": FIGURE_STEMS,
        "as_built": digital.json,
        "resolved_toml": study.resolved_toml(),
    });
    let json_text = serde_json::to_string_pretty(&summary)?;
    let w = |name: &str, text: &str| -> anyhow::Result<()> {
        let p = staged.dir().join(name);
        write_atomic_str(&p, text).with_context(|| format!("writing {}", p.display()))
    };
    w("summary.json", &json_text)?;
    w("study.resolved.toml", &study.resolved_toml())?;
    w("report.md", &render_md(&doc, &figs))?;
    w(
        "report.html",
        &render_html(
            &doc,
            &figs,
            &format!("Reproduction of the paper's section 4: {}", study.name),
        ),
    )?;
    staged.commit()?;

    // Console summary.
    let mut c = String::new();
    let t3 = table3_ours(&af.metrics);
    let _ = writeln!(
        c,
        "reproduce: {} controllers × 2 modes on the nominal plant, {} s at dt = {} s; report in {}",
        ctrls.len(),
        sig(study.sim.horizon, 3),
        sig(study.sim.dt, 3),
        out.join("report.html").display()
    );
    let _ = writeln!(
        c,
        "  afsmc task position max x/y = {} / {} mm (paper 0.0889 / 0.0889), velocity RMS x/y = {} / {} mm/s (paper 0.1146 / 0.5227){}",
        sig(t3[0][0][0], 3),
        sig(t3[1][0][0], 3),
        sig(t3[0][1][2], 3),
        sig(t3[1][1][2], 3),
        if af.metrics.diverged { " [diverged]" } else { "" }
    );
    for r in &runs {
        let _ = writeln!(
            c,
            "  {:<16} {:<10} TV τ1/τ2 = {} / {} N·m/s{}",
            r.ctrl.name,
            r.mode.name(),
            sig(r.metrics.joint[0].tv, 3),
            sig(r.metrics.joint[1].tv, 3),
            if r.metrics.diverged {
                format!(" ({})", diverged_note(&r.metrics))
            } else {
                String::new()
            }
        );
    }
    c.push_str(&digital.console);
    for (m, v) in &verdicts {
        let _ = writeln!(
            c,
            "  chattering claim ({}): {}",
            m.name(),
            if v.holds {
                "holds"
            } else {
                "does not fully hold (see report)"
            }
        );
    }
    Ok(c)
}

// ------------------------------------------------------------------------- digital section

/// The digital setting of the section "As built": `studies/digital.toml`'s actuators and
/// sensors (issue 11), put on this study's nominal plant.
const DIGITAL_STUDY: &str = include_str!("../../studies/digital.toml");

/// The control rates of the "As built" section, Hz: `studies/digital.toml`'s and
/// `studies/digital-1khz.toml`'s.
pub const DIGITAL_RATES: [f64; 2] = [10_000.0, 1_000.0];

/// The figure of the "As built" section (applied torque at the first of [`DIGITAL_RATES`]).
pub const DIGITAL_FIGURE_STEM: &str = "fig_digital_torque";

/// The two controllers of `studies/digital.toml`, from the five of section 4.
const DIGITAL_CONTROLLERS: [&str; 2] = ["afsmc", "smc-fixed K=15"];

/// One run of the "As built" section: a controller at a rate, ideal or as built.
struct DigitalRun {
    rate: f64,
    built: bool,
    ctrl: NamedController,
    metrics: Metrics,
    trace: Vec<TracePoint>,
}

/// What the "As built" section adds to the report: its blocks, its `summary.json` entry and
/// its console lines.
struct DigitalSection {
    blocks: Vec<Block>,
    json: Value,
    console: String,
}

/// Run the "As built" section: `afsmc` and `smc-fixed K=15` on the nominal plant at each of
/// [`DIGITAL_RATES`], ideal sampled and with `studies/digital.toml`'s actuators and sensors
/// (the noise keyed by this study's seed, sample 0), traced at every control update; writes
/// [`DIGITAL_FIGURE_STEM`] into `fig_dir`.
fn digital_section(
    study: &Study,
    ctrls: &[NamedController],
    fig_dir: &Path,
) -> anyhow::Result<DigitalSection> {
    let setting =
        Study::from_toml(DIGITAL_STUDY).map_err(|e| anyhow!("studies/digital.toml: {e}"))?;
    let ideal_plant = study.nominal_plant();
    let mut built_plant = ideal_plant;
    built_plant.digital = crate::model::digital::DigitalSpec {
        noise_key: ideal_plant.digital.noise_key,
        ..setting.nominal_plant().digital
    };
    let reference = Arc::new(study.reference().map_err(|e| anyhow!("reference: {e}"))?);
    let chosen: Vec<&NamedController> = DIGITAL_CONTROLLERS
        .iter()
        .filter_map(|n| ctrls.iter().find(|c| c.name == *n))
        .collect();
    let mut jobs = Vec::new();
    let mut skipped = Vec::new();
    for rate in DIGITAL_RATES {
        match sampled_study(study, rate) {
            Ok((st, every)) => {
                for built in [false, true] {
                    for c in &chosen {
                        jobs.push((rate, every, built, (*c).clone(), st.clone()));
                    }
                }
            }
            Err(e) => skipped.push(format!("{} Hz not run: {e}", num(rate))),
        }
    }
    let runs: Vec<DigitalRun> = jobs
        .into_par_iter()
        .map(
            |(rate, every, built, ctrl, st)| -> anyhow::Result<DigitalRun> {
                let plant = if built { built_plant } else { ideal_plant };
                let batch = st.batch(&ctrl, vec![plant], reference.clone());
                batch.check().map_err(|e| anyhow!("{}: {e}", ctrl.name))?;
                let (metrics, trace) = run_single::<f64>(&batch, 0, Some(every as u64));
                Ok(DigitalRun {
                    rate,
                    built,
                    ctrl,
                    metrics,
                    trace,
                })
            },
        )
        .collect::<anyhow::Result<_>>()?;
    let find = |rate: f64, built: bool, name: &str| {
        runs.iter()
            .find(|r| r.rate == rate && r.built == built && r.ctrl.name == name)
    };
    let sensing = |built: bool| if built { "as built" } else { "ideal" };

    // The figure: applied (held) torque at the first rate, one panel per joint and sensing,
    // over the first second at most (10⁴ points a second per series already make a band).
    let rate = DIGITAL_RATES[0];
    let shown = study.sim.horizon.min(1.0);
    let window = |tr: &[TracePoint]| -> usize { tr.partition_point(|p| p.t <= shown + 1e-12) };
    let mut panels = Vec::new();
    for i in 0..2 {
        for built in [false, true] {
            let mut p = Panel::new(
                format!(
                    "τ{} of link {}, {} Hz, {}",
                    i + 1,
                    i + 1,
                    num(rate),
                    sensing(built)
                ),
                "time t [s]",
                format!("τ{} [N·m]", i + 1),
            );
            // smc-fixed first, so that afsmc's narrower band is drawn on top of it.
            for name in DIGITAL_CONTROLLERS.iter().rev() {
                if let Some(r) = find(rate, built, name) {
                    let note = if r.metrics.diverged {
                        format!(", {}", diverged_note(&r.metrics))
                    } else {
                        String::new()
                    };
                    // Points, as in Figs. 5–8: a line through thousands of reversals spikes.
                    let tr = &r.trace[..window(&r.trace)];
                    p.series.push(Series::new(
                        format!("{name}{note}"),
                        times(tr),
                        col(tr, |x| x.tau[i]),
                        Style::Points,
                    ));
                }
            }
            panels.push(p);
        }
    }
    if panels.iter().any(|p| !p.series.is_empty()) {
        let mut fig = Figure::new(
            format!(
                "Applied torque at {} Hz, ideal sampled vs as built (every control update, first {} s)",
                num(rate),
                sig(shown, 3)
            ),
            panels,
            2,
        );
        fig.width = 1600;
        fig.height = 110 + 340 * 2;
        save_fig(&fig, fig_dir, DIGITAL_FIGURE_STEM)?;
    }

    // The table and the verdict.
    let mut md: Vec<Block> = Vec::new();
    h2(
        &mut md,
        "As built: a digital controller on real sensors",
        "as-built",
    );
    md.push(Block::P(format!(
        "The paper's afsmc and smc-fixed K = 15 on the nominal plant as a digital controller, \
         ideal (exact state, unlimited actuator) and **as built** with the actuators and sensors \
         of `studies/digital.toml`: {}. The noise is keyed by this study's seed (sample 0). \
         Every control update is traced; metrics are computed at every plant step.",
        setting.digital_summary()
    )));
    if !skipped.is_empty() {
        md.push(Block::List(skipped.clone()));
    }
    let mut rows = Vec::new();
    for r in &runs {
        let m = &r.metrics;
        let g = |n: &str| m.get(n).unwrap_or(f64::NAN);
        // A diverged run's metrics cover only the time before divergence: not shown.
        let cells = if m.diverged {
            ["—".to_string(), "—".into(), "—".into(), "—".into()]
        } else {
            [
                sig(g("task.pos.max") * 1e3, 3),
                sig(g("tau.rms"), 3),
                sig(g("tv"), 3),
                format!("{} %", sig(g("sat") * 100.0, 3)),
            ]
        };
        let [c0, c1, c2, c3] = cells;
        rows.push(vec![
            format!("{} Hz", num(r.rate)),
            r.ctrl.name.clone(),
            sensing(r.built).into(),
            c0,
            c1,
            c2,
            c3,
            diverged_note(m),
        ]);
    }
    md.push(table(
        &[
            "rate",
            "controller",
            "sensing",
            "peak task error [mm]",
            "RMS torque [N·m]",
            "TV τ1 + τ2 [N·m/s]",
            "time at the torque limit",
            "diverged",
        ],
        rows,
    ));
    let claim = |rate: f64, built: bool| -> Option<(f64, f64)> {
        let a = find(rate, built, DIGITAL_CONTROLLERS[0])?;
        let b = find(rate, built, DIGITAL_CONTROLLERS[1])?;
        (!a.metrics.diverged && !b.metrics.diverged).then(|| {
            (
                a.metrics.get("tv").unwrap_or(f64::NAN),
                b.metrics.get("tv").unwrap_or(f64::NAN),
            )
        })
    };
    let mut holds_json = Map::new();
    let hi = DIGITAL_RATES[0];
    let verdict = match (claim(hi, false), claim(hi, true)) {
        (Some((ia, ib)), Some((ba, bb))) => {
            let holds = ba < bb;
            holds_json.insert("ideal".into(), json!(ia < ib));
            holds_json.insert("as_built".into(), json!(holds));
            format!(
                "**Under realistic sensing the paper's chattering claim {}** at {} Hz: as built, \
                 afsmc's torque varies {} N·m/s against smc-fixed K = 15's {} N·m/s ({}× its \
                 value), where with ideal sensing it was {} against {} N·m/s ({}×).",
                if holds { "holds" } else { "does not hold" },
                num(hi),
                sig(ba, 3),
                sig(bb, 3),
                sig(ratio(ba, bb), 3),
                sig(ia, 3),
                sig(ib, 3),
                sig(ratio(ia, ib), 3),
            )
        }
        _ => format!(
            "**The chattering claim is not decidable at {} Hz here**: a run diverged or was not run.",
            num(hi)
        ),
    };
    md.push(Block::P(verdict));
    let lo = DIGITAL_RATES[1];
    let slow: Vec<&DigitalRun> = runs.iter().filter(|r| r.rate == lo).collect();
    if !slow.is_empty() {
        let div: Vec<String> = slow
            .iter()
            .filter(|r| r.metrics.diverged)
            .map(|r| {
                format!(
                    "{} {} ({})",
                    r.ctrl.name,
                    sensing(r.built),
                    diverged_note(&r.metrics)
                )
            })
            .collect();
        let note = step_check_note(
            &sampled_study(study, lo)
                .map(|s| s.0)
                .unwrap_or_else(|_| study.clone()),
            chosen.first().copied().unwrap_or(&ctrls[0]),
        );
        // The runs that stay bounded: how hard they lean on the torque limit, and where.
        let bounded: Vec<String> = slow
            .iter()
            .filter(|r| !r.metrics.diverged)
            .map(|r| {
                let g = |n: &str| r.metrics.get(n).unwrap_or(f64::NAN);
                format!(
                    "{} {} stays bounded, at the torque limit {} % of the time, with a peak \
                     task error of {} mm",
                    r.ctrl.name,
                    sensing(r.built),
                    sig(g("sat") * 100.0, 3),
                    sig(g("task.pos.max") * 1e3, 3)
                )
            })
            .collect();
        md.push(Block::P(format!(
            "At {} Hz {} of the {} runs diverged{}{}{}",
            num(lo),
            div.len(),
            slow.len(),
            if div.is_empty() {
                ".".to_string()
            } else {
                format!(": {}.", div.join("; "))
            },
            if bounded.is_empty() {
                String::new()
            } else {
                format!(" {}.", bounded.join("; "))
            },
            note.map(|n| format!(" The study's step check: {n}"))
                .unwrap_or_default()
        )));
        holds_json.insert(format!("diverged_at_{}hz", num(lo)), json!(div.len()));
    }
    md.push(Block::Fig(DIGITAL_FIGURE_STEM.into()));

    let json = json!({
        "setting": setting.digital_summary(),
        "rates_hz": DIGITAL_RATES,
        "skipped": skipped,
        "runs": runs.iter().map(|r| {
            let mut m = Map::new();
            for (name, v) in r.metrics.all() {
                m.insert(name.to_string(), json!(v));
            }
            json!({
                "controller": r.ctrl.name,
                "rate_hz": r.rate,
                "sensing": sensing(r.built),
                "metrics": Value::Object(m),
                "diverged": r.metrics.diverged,
                "diverged_at": r.metrics.diverged_at,
            })
        }).collect::<Vec<_>>(),
        "chattering_claim_holds": Value::Object(holds_json),
        "figure": DIGITAL_FIGURE_STEM,
    });
    let mut console = String::new();
    for r in &runs {
        let _ = writeln!(
            console,
            "  as built: {:<16} {:>6} Hz {:<8} {}",
            r.ctrl.name,
            num(r.rate),
            sensing(r.built),
            if r.metrics.diverged {
                diverged_note(&r.metrics)
            } else {
                format!(
                    "TV = {} N·m/s, at the torque limit {} % of the time",
                    sig(r.metrics.get("tv").unwrap_or(f64::NAN), 3),
                    sig(r.metrics.get("sat").unwrap_or(f64::NAN) * 100.0, 3)
                )
            }
        );
    }
    Ok(DigitalSection {
        blocks: md,
        json,
        console,
    })
}

// ------------------------------------------------------------------------- step check

/// The step-size self-check lives in `mc::step_check` (every `run` performs it); re-exported
/// here, where `reproduce` and `check-step` used it first.
pub use crate::mc::step_check::{check_step, CheckRow, CHECK_METRICS};

#[cfg(test)]
mod tests {
    use super::*;

    const NOMINAL: &str = include_str!("../../studies/paper-nominal.toml");

    fn short_study() -> Study {
        let src = NOMINAL.replace("horizon = 10.0", "horizon = 1.0");
        assert_ne!(src, NOMINAL, "horizon line not found in paper-nominal.toml");
        Study::from_toml(&src).expect("short study parses")
    }

    fn scratch(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("afsmc-reproduce-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn reproduce_writes_report_summary_and_figures() {
        let study = short_study();
        let dir = scratch("short");
        // A folder of an older run, with a figure this run does not write: the new report
        // replaces the folder as a whole (report/outdir.rs).
        std::fs::create_dir_all(dir.join("figures")).unwrap();
        std::fs::write(dir.join("report.md"), "old").unwrap();
        std::fs::write(dir.join("figures").join("stale.svg"), "old").unwrap();
        // Every figure it writes, every axis: at least three labelled ticks, no empty panel.
        let (summary, ticks) = plot::tick_record(|| reproduce(&study, &dir, 5000.0));
        let summary = summary.expect("reproduce runs");
        assert!(ticks.len() > 20, "{} panels recorded", ticks.len());
        let problems = plot::tick_problems(&ticks);
        assert!(problems.is_empty(), "{problems:#?}");
        assert!(summary.contains("afsmc"), "{summary}");
        let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
        assert!(md.contains("## Provenance") && md.contains("afsmc version"));
        assert!(
            !dir.join("figures").join("stale.svg").exists(),
            "stale figure kept"
        );
        let staging = crate::run::outdir::sibling(&dir, ".", ".staging").unwrap();
        assert!(!staging.exists(), "staging folder left behind");
        // report.html from the same document: every table cell, every figure inline, no
        // external reference (the check every command's report gets).
        let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
        let c = crate::render::doc::check::report_problems(&md, &html);
        assert!(c.problems.is_empty(), "{:#?}", c.problems);
        assert!(c.cells > 150, "only {} cells checked", c.cells);
        assert_eq!(c.figures, FIGURE_STEMS.len() + 1);
        assert!(
            html.contains("<strong>Under realistic sensing"),
            "bold verdict"
        );
        let js: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(js["provenance"]["afsmc_version"], env!("CARGO_PKG_VERSION"));
        assert!(md.contains("Table 3"));
        assert!(md.contains("0.0889"));
        assert!(md.chars().filter(|c| c.is_ascii_digit()).count() > 200);
        assert!(!md.contains("NaN"), "NaN in report");
        for stem in FIGURE_STEMS {
            assert!(
                md.contains(&format!("figures/{stem}.png")),
                "link to {stem}"
            );
            for ext in ["png", "svg"] {
                let p = dir.join("figures").join(format!("{stem}.{ext}"));
                assert!(
                    std::fs::metadata(&p)
                        .map(|m| m.len() > 1000)
                        .unwrap_or(false),
                    "{}",
                    p.display()
                );
            }
        }
        let j: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(j["schema"], SCHEMA);
        assert_eq!(j["runs"].as_array().unwrap().len(), 10);
        assert!(j["resolved_toml"]
            .as_str()
            .unwrap()
            .contains("[controller]"));
        assert!(j["runs"][0]["metrics"]["task.pos.max"].as_f64().unwrap() > 0.0);
        assert_eq!(
            j["paper_table3"]["values"]["y"]["vel_mm_per_s"]["max"],
            3.9522
        );
        let toml = std::fs::read_to_string(dir.join("study.resolved.toml")).unwrap();
        assert!(Study::from_toml(&toml).is_ok());
        // The "As built" section: 2 rates × ideal/as built × 2 controllers, its figure, and
        // the effects visibly on (the torque limit is reached only as built, noise adds TV).
        assert!(md.contains("## As built"), "as-built section");
        assert!(md.contains(&format!("figures/{DIGITAL_FIGURE_STEM}.png")));
        for ext in ["png", "svg"] {
            let p = dir
                .join("figures")
                .join(format!("{DIGITAL_FIGURE_STEM}.{ext}"));
            assert!(std::fs::metadata(&p)
                .map(|m| m.len() > 1000)
                .unwrap_or(false));
        }
        let ab = j["as_built"]["runs"].as_array().unwrap();
        assert_eq!(ab.len(), 8);
        let tv = |rate: f64, sensing: &str, ctrl: &str| {
            ab.iter()
                .find(|r| {
                    r["rate_hz"] == rate && r["sensing"] == sensing && r["controller"] == ctrl
                })
                .map(|r| {
                    (
                        r["diverged"].as_bool().unwrap(),
                        r["metrics"]["tv"].as_f64().unwrap(),
                    )
                })
                .unwrap()
        };
        let (d_ideal, tv_ideal) = tv(10_000.0, "ideal", "afsmc");
        let (d_built, tv_built) = tv(10_000.0, "as built", "afsmc");
        assert!(!d_ideal && !d_built);
        assert!(tv_built > 10.0 * tv_ideal, "{tv_built} vs {tv_ideal}");
        assert!(md.contains("Under realistic sensing the paper's chattering claim"));
        // At 1 kHz the paper's gains are unstable (T·λ ≈ 9): with ideal sensing every run
        // diverges, and is counted so with no metrics shown; as built, a run either diverges
        // too or is held by the torque limit, at which it then spends most of its time.
        let slow: Vec<&Value> = ab.iter().filter(|r| r["rate_hz"] == 1000.0).collect();
        let mut n_div = 0;
        for r in &slow {
            if r["diverged"].as_bool().unwrap() {
                n_div += 1;
                assert!(r["diverged_at"].as_f64().unwrap() < 0.1, "{r}");
            } else {
                assert_eq!(r["sensing"], "as built", "{r}");
                assert!(r["metrics"]["sat"].as_f64().unwrap() > 0.5, "{r}");
            }
        }
        assert!(n_div >= 2, "the ideal 1 kHz runs diverge");
        assert!(
            md.contains(&format!("At 1000 Hz {n_div} of the 4 runs diverged")),
            "{md}"
        );
        if std::env::var_os("AFSMC_KEEP_REPORT").is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        } else {
            eprintln!("report kept in {}", dir.display());
        }
    }

    #[test]
    fn reproduce_checks_out_before_any_work() {
        let study = short_study();
        let dir = scratch("outfile");
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("a-file");
        std::fs::write(&file, "x").unwrap();
        let err = format!("{:#}", reproduce(&study, &file, 5000.0).unwrap_err());
        assert!(
            err.starts_with("--out:") && err.contains("is a file"),
            "{err}"
        );
        let foreign = dir.join("thesis");
        std::fs::create_dir_all(&foreign).unwrap();
        std::fs::write(foreign.join("thesis.tex"), "x").unwrap();
        let err = format!("{:#}", reproduce(&study, &foreign, 5000.0).unwrap_err());
        assert!(err.contains("not an afsmc output"), "{err}");
        assert!(foreign.join("thesis.tex").is_file());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn reproduce_rejects_a_rate_that_does_not_divide() {
        let study = short_study();
        let err = reproduce(&study, &scratch("badrate"), 3000.0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("--control-rate"), "{err}");
        assert!(err.contains("10000"), "{err}");
        let err = reproduce(&study, &scratch("badrate"), -1.0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("--control-rate"), "{err}");
    }

    #[test]
    fn check_step_nominal_is_converged_for_afsmc() {
        let study = short_study();
        let rows = check_step(&study, 1).unwrap();
        assert_eq!(rows.len(), CHECK_METRICS.len() * study.controllers.len());
        let af: Vec<&CheckRow> = rows.iter().filter(|r| r.controller == "afsmc").collect();
        assert_eq!(af.len(), CHECK_METRICS.len());
        for r in af {
            assert!(r.rel < 1e-3, "{r:?}");
            assert!(r.at_dt > 0.0 && r.at_half > 0.0, "{r:?}");
        }
    }

    #[test]
    fn check_step_reports_divergence_as_infinite() {
        // A step far too large for smc-fixed K = 100 is caught by the study's own check, so
        // force a divergence through a tiny divergence bound instead.
        let src = NOMINAL
            .replace("horizon = 10.0", "horizon = 0.2")
            .replace("divergence_error = 1.0", "divergence_error = 1e-9");
        let study = Study::from_toml(&src).unwrap();
        let rows = check_step(&study, 1).unwrap();
        assert!(
            rows.iter()
                .all(|r| r.rel.is_infinite() && r.metric.contains("DIVERGED")),
            "{rows:?}"
        );
    }

    #[test]
    fn sig_formats() {
        assert_eq!(sig(0.0889, 3), "0.0889");
        assert_eq!(sig(1.23456, 3), "1.23");
        assert_eq!(sig(123.456, 3), "123");
        assert_eq!(sig(1.5e-5, 2), "1.5e-5");
        assert_eq!(sig(0.0, 3), "0");
        assert_eq!(sig(f64::INFINITY, 3), "∞");
    }

    #[test]
    fn path_period_of_the_paper_is_four_seconds() {
        let study = short_study();
        assert!((path_period(&study, 10.0) - 4.0).abs() < 1e-9);
        assert!((path_period(&study, 1.0) - 1.0).abs() < 1e-12);
    }
}
