//! The figures of the reproduction (Figures 3–14 of the paper), as plans: each a
//! [`Figure`] value for the renderer, built from the runs; the command writes them under
//! `figures/` ([`crate::run::reproduce`]).

use super::{diverged_note, num, sig, FIGURE_STEMS, SET_NAMES};
use crate::control::{fuzzy_basis, GainSpec, NSETS};
use crate::mc::reproduce::{Run, RunMode, PAPER_K};
use crate::render::plot::{Figure, Panel, Series, Style};
use crate::sim::TracePoint;
use crate::study::Study;
use anyhow::anyhow;

/// One quantity of every point of a trace.
pub(super) fn col<F: Fn(&TracePoint) -> f64>(tr: &[TracePoint], f: F) -> Vec<f64> {
    tr.iter().map(f).collect()
}

/// The times of a trace's points.
pub(super) fn times(tr: &[TracePoint]) -> Vec<f64> {
    col(tr, |p| p.t)
}

/// The smallest period of the cosine path (both axes back where they started), if it is
/// at most `limit`; otherwise `limit`.
pub(super) fn path_period(study: &Study, limit: f64) -> f64 {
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

/// One panel per joint: `value` of each run against time, and `reference` of the first
/// run dashed.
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

/// A one-column figure of `panels`, tall enough for each.
fn tall(title: &str, panels: Vec<Panel>) -> Figure {
    let n = panels.len().max(1) as u32;
    let mut f = Figure::new(title, panels, 1);
    f.width = 1100;
    f.height = 120 + 380 * n;
    f
}

/// Range of `s_i` visited by a trace: `[(min, max); 2]`.
pub(super) fn s_range(tr: &[TracePoint]) -> [(f64, f64); 2] {
    let mut r = [(f64::INFINITY, f64::NEG_INFINITY); 2];
    for p in tr {
        for (i, ri) in r.iter_mut().enumerate() {
            ri.0 = ri.0.min(p.s[i]);
            ri.1 = ri.1.max(p.s[i]);
        }
    }
    r
}

/// The figures of [`FIGURE_STEMS`], in that order, from the continuous-mode runs (the torque
/// figures also from the sampled ones at `rate` Hz).
pub fn figures(
    study: &Study,
    runs: &[Run],
    rate: f64,
) -> anyhow::Result<Vec<(&'static str, Figure)>> {
    let af = continuous(runs, "afsmc").ok_or_else(|| anyhow!("no afsmc run"))?;
    let tr = af.trace.as_slice();
    let g = af.ctrl.gains;
    let every = study.trace_every;
    let fixed: Vec<String> = PAPER_K.iter().map(|k| format!("smc-fixed K={k}")).collect();
    Ok(vec![
        (FIGURE_STEMS[0], fig03_membership(&g, tr)),
        (FIGURE_STEMS[1], fig04_adaptive_gain(&g, tr)),
        (
            FIGURE_STEMS[2],
            torque_grid(
                runs,
                rate,
                every,
                // The sampling of each series is in its legend: the title fits its figure.
                "Figs. 5–6 — control input, fixed gain",
                &fixed,
            ),
        ),
        (
            FIGURE_STEMS[3],
            torque_grid(
                runs,
                rate,
                every,
                "Figs. 7–8 — control input, adaptive gain",
                &["smc-fuzzy".to_string(), "afsmc".to_string()],
            ),
        ),
        (FIGURE_STEMS[4], fig09_position(tr)),
        (FIGURE_STEMS[5], fig10_position_error(tr)),
        (FIGURE_STEMS[6], fig11_velocity(tr)),
        (FIGURE_STEMS[7], fig12_velocity_error(tr)),
        (FIGURE_STEMS[8], fig13_task_path(tr)),
        (FIGURE_STEMS[9], fig14_pose(study, tr)),
    ])
}

/// The continuous-mode run of the controller named `n`.
fn continuous<'a>(runs: &'a [Run], n: &str) -> Option<&'a Run> {
    runs.iter()
        .find(|r| r.mode == RunMode::Continuous && r.ctrl.name == n)
}

/// Fig. 3: memberships, normalized firing strengths, the visited range of s.
fn fig03_membership(g: &GainSpec, tr: &[TracePoint]) -> Figure {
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
    tall(
        "Fig. 3 — fuzzy sets on s (project defaults; the paper's figure is lost)",
        panels,
    )
}

/// Fig. 4: switching term, robust estimate, consequents.
fn fig04_adaptive_gain(g: &GainSpec, tr: &[TracePoint]) -> Figure {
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
    let mut mu = Panel::new(
        "Robust estimate of μ over time (eq. 28)",
        "time t [s]",
        "estimate of μ [–]",
    );
    mu.series
        .push(Series::line("estimate of μ", t.clone(), col(tr, |p| p.mu)));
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
    tall(
        "Fig. 4 — adaptive gain of both joints (afsmc)",
        vec![k, mu, th],
    )
}

/// Figs. 5–8: applied torque, one row per controller, one column per joint; the
/// digital controller's held torque (sampled at `rate` Hz) under the continuous-mode one
/// (traced every `every` steps).
fn torque_grid(runs: &[Run], rate: f64, every: u64, title: &str, names: &[String]) -> Figure {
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
            if let Some(r) = continuous(runs, name) {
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
}

/// The afsmc run, the only one the joint-tracking figures (Figs. 9–12) show.
fn afsmc_only(tr: &[TracePoint]) -> Vec<(&str, &[TracePoint])> {
    vec![("afsmc", tr)]
}

/// The panel titles of the joint-tracking figures.
const JOINTS: [&str; 2] = ["joint 1", "joint 2"];

/// Fig. 9: position tracking of afsmc.
fn fig09_position(tr: &[TracePoint]) -> Figure {
    let j = JOINTS;
    tall(
        "Fig. 9 — position tracking of both joints (afsmc)",
        joint_panels(
            [j[0], j[1]],
            "q [rad]",
            &afsmc_only(tr),
            |p, i| p.q[i],
            Some(&|p: &TracePoint, i: usize| p.q_ref[i]),
        ),
    )
}

/// Fig. 10: position error of afsmc.
fn fig10_position_error(tr: &[TracePoint]) -> Figure {
    let j = JOINTS;
    tall(
        "Fig. 10 — position error e = q − q_d of both joints (afsmc)",
        joint_panels(
            [j[0], j[1]],
            "e [mrad]",
            &afsmc_only(tr),
            |p, i| p.e[i] * 1e3,
            None,
        ),
    )
}

/// Fig. 11: velocity tracking of afsmc.
fn fig11_velocity(tr: &[TracePoint]) -> Figure {
    let j = JOINTS;
    tall(
        "Fig. 11 — velocity tracking of both joints (afsmc)",
        joint_panels(
            [j[0], j[1]],
            "dq/dt [rad/s]",
            &afsmc_only(tr),
            |p, i| p.qd[i],
            Some(&|p: &TracePoint, i: usize| p.qd_ref[i]),
        ),
    )
}

/// Fig. 12: velocity error of afsmc.
fn fig12_velocity_error(tr: &[TracePoint]) -> Figure {
    let j = JOINTS;
    tall(
        "Fig. 12 — velocity error ė = dq/dt − dq_d/dt of both joints (afsmc)",
        joint_panels(
            [j[0], j[1]],
            "ė [mrad/s]",
            &afsmc_only(tr),
            |p, i| p.ed[i] * 1e3,
            None,
        ),
    )
}

/// Fig. 13: task-space path and error norm.
fn fig13_task_path(tr: &[TracePoint]) -> Figure {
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
    f
}

/// Fig. 14: stick figures over one period of the path.
fn fig14_pose(study: &Study, tr: &[TracePoint]) -> Figure {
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
    f
}
