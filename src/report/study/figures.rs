//! The plans of the study report's figures: what each figure shows, its file stem and
//! caption (per controller the headline distribution, the key metrics, the sensitivity and
//! the replayed traces; the comparison of several controllers; the Sobol indices).
//! Rendering them into files is `run::study_out`'s.

use crate::mc::RunData;
use crate::render::plot::{self, Figure, Panel, Series, Style};
use crate::report::format::{num, with_unit};
use crate::results::replay::{CaseReplay, ControllerReplay};
use crate::results::summary::{
    ControllerSummary, StudySummary, CIRCULAR_LINEAR, DIVERGED_LABEL, HEADLINE_LABEL,
};
use crate::results::units::{metric_description, metric_unit, param_unit};
use crate::sim::TracePoint;
use crate::study::{Study, PARAMS};

/// One figure of the report: its file stem (under `figures/`), its caption and the figure.
pub struct FigPlan {
    pub stem: String,
    pub caption: String,
    pub figure: Figure,
}

/// The anchor and figure-stem prefix of controller `ci`: `c{ci}-` and its name in lower
/// case, every run of other characters one dash.
pub(crate) fn slug(ci: usize, name: &str) -> String {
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

/// Non-diverged run ids of controller `ci` and their values of `metric` (SI).
fn alive_values(run: &dyn RunData, ci: usize, metric: &str) -> (Vec<usize>, Vec<f64>) {
    let col = run
        .column(ci, metric)
        .unwrap_or_else(|_| vec![f64::NAN; run.runs()]);
    let alive = |k: usize, v: f64| v.is_finite() && !run.diverged(ci, k);
    // Sized first: at 10⁷ runs a vector grown by doubling would hold 134 MB for 80.
    let n = col
        .iter()
        .enumerate()
        .filter(|&(k, &v)| alive(k, v))
        .count();
    let mut ids = Vec::with_capacity(n);
    let mut vals = Vec::with_capacity(n);
    for (k, v) in col.into_iter().enumerate() {
        if alive(k, v) {
            ids.push(k);
            vals.push(v);
        }
    }
    (ids, vals)
}

/// The spec bounds on `metric` in its display unit, with their labels (dashed lines).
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

/// Histogram bins for `n` values: √n, between 5 and 40.
fn bins(n: usize) -> usize {
    ((n as f64).sqrt().ceil() as usize).clamp(5, 40)
}

/// Values of `metric` in its display unit.
fn scaled(metric: &str, v: &[f64]) -> Vec<f64> {
    let k = metric_unit(metric).0;
    v.iter().map(|x| x * k).collect()
}

/// Every figure of the report, in order: per controller (with a non-diverged plant) its
/// headline, key-metric, sensitivity and replay figures; the comparison of several
/// controllers; the Sobol figures.
pub fn plan_figures(
    study: &Study,
    run: &dyn RunData,
    summary: &StudySummary,
    replays: &[ControllerReplay],
) -> Vec<FigPlan> {
    let h = study.headline.as_str();
    let mut plans = Vec::new();
    for (ci, cs) in summary.controllers.iter().enumerate() {
        let sl = slug(ci, &cs.name);
        let (ids, hv) = alive_values(run, ci, h);
        if hv.is_empty() {
            continue;
        }
        let hvs = scaled(h, &hv);
        plans.push(headline_figure(study, cs, &sl, &hv, &hvs));
        plans.push(key_metrics_figure(study, run, ci, cs, &sl));
        plans.extend(sensitivity_figures(study, run, cs, &sl, &ids, &hvs));
        // Worst-case traces against the median plant; the replays that diverged apart, up
        // to their divergence.
        if let Some(rp) = replays.get(ci) {
            plans.extend(replay_figures(
                h,
                cs,
                &sl,
                rp,
                crate::results::replay::trace_step(study),
            ));
        }
    }
    // Several controllers: overlaid ECDF and the paired differences.
    if summary.controllers.len() > 1 {
        plans.extend(compare_ecdf_figure(study, run, summary));
        plans.extend(paired_figure(run, summary, h));
    }
    // The Sobol section's figures.
    if let Some(sb) = &summary.sobol {
        for (ci, cs) in summary.controllers.iter().enumerate() {
            for f in crate::report::sobol::figures(sb, ci, &slug(ci, &cs.name)) {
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

/// Headline histogram and ECDF with the spec thresholds (`hv` in SI units, `hvs` scaled).
fn headline_figure(
    study: &Study,
    cs: &ControllerSummary,
    sl: &str,
    hv: &[f64],
    hvs: &[f64],
) -> FigPlan {
    let h = study.headline.as_str();
    let hl = with_unit(h);
    let mut hist = plot::histogram_panel("Histogram", &hl, hvs, bins(hvs.len()), None);
    hist.vlines = spec_lines(study, h);
    let mut ecdf = plot::ecdf_panel("Empirical CDF", &hl, hvs, None);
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
    FigPlan {
        stem: format!("{sl}-headline"),
        caption: format!(
            "{}: distribution of {h} over the {} non-diverged plants{dashed}.",
            cs.name,
            hv.len()
        ),
        figure: f,
    }
}

/// Key metric histograms.
fn key_metrics_figure(
    study: &Study,
    run: &dyn RunData,
    ci: usize,
    cs: &ControllerSummary,
    sl: &str,
) -> FigPlan {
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
    FigPlan {
        stem: format!("{sl}-metrics"),
        caption: format!(
            "{}: histograms of task.pos.rms, tau.rms and tv over the non-diverged plants.",
            cs.name
        ),
        figure: f,
    }
}

/// Sensitivity: tornado and the top-2 scatter (none when no parameter varies). `ids` are the
/// plants of `hvs`, the scaled headline values.
fn sensitivity_figures(
    study: &Study,
    run: &dyn RunData,
    cs: &ControllerSummary,
    sl: &str,
    ids: &[usize],
    hvs: &[f64],
) -> Vec<FigPlan> {
    let h = study.headline.as_str();
    let hl = with_unit(h);
    let mut plans = Vec::new();
    // (name, ρ or R, unsigned: a phase's circular–linear R)
    let sens: Vec<(String, f64, bool)> = cs
        .sensitivities
        .iter()
        .filter(|s| s.metric == h)
        .map(|s| {
            (
                s.parameter.clone(),
                s.correlation.as_ref().map_or(f64::NAN, |c| c.rho),
                s.measure == CIRCULAR_LINEAR,
            )
        })
        .collect();
    let any_phase = sens.iter().any(|s| s.2);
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
                "{}: rank correlation of each varying parameter with {h} (blue: larger parameter, larger {h}; red: larger parameter, smaller {h}).{}",
                cs.name,
                if any_phase {
                    " Purple bars are disturbance phases: a phase is cyclic, so it gets Mardia's circular–linear correlation R instead, which has no sign and lies in 0..1 (written without a sign: how strongly the metric depends on where in its cycle the phase lies, not in which direction)."
                } else {
                    ""
                }
            ),
            figure: f,
        });
        let mut order: Vec<&(String, f64, bool)> = sens.iter().collect();
        order.sort_by(|a, b| {
            let ka = if a.1.is_finite() { a.1.abs() } else { -1.0 };
            let kb = if b.1.is_finite() { b.1.abs() } else { -1.0 };
            kb.total_cmp(&ka)
        });
        let panels: Vec<Panel> = order
            .iter()
            .take(2)
            .map(|(p, rho, phase)| {
                let j = PARAMS.iter().position(|q| q.0 == p).unwrap_or(0);
                let xs: Vec<f64> = ids
                    .iter()
                    .map(|&k| run.param(run.sample_of(k), j))
                    .collect();
                let unit = param_unit(p);
                scatter_panel_titled(
                    &format!("{p} ({} = {})", if *phase { "R" } else { "ρ" }, num(*rho)),
                    &if unit.is_empty() {
                        p.clone()
                    } else {
                        format!("{p} ({unit})")
                    },
                    &hl,
                    &xs,
                    hvs,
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
            caption: format!("{}: {h} against the (up to) two parameters with the largest |ρ|{}, one point per non-diverged {}.{}", cs.name, if any_phase { " (R for a phase)" } else { "" }, if run.replicates() > 1 { "run (a plant's replicates share its x)" } else { "plant" }, thinned_note(hvs.len())),
            figure: f,
        });
    }
    plans
}

/// The traces of the replayed plants that did not diverge, and those of the diverged ones
/// (up to their divergence), each against the median plant.
fn replay_figures(
    h: &str,
    cs: &ControllerSummary,
    sl: &str,
    rp: &ControllerReplay,
    trace_step: u64,
) -> Vec<FigPlan> {
    let mut plans = Vec::new();
    let (div, ok): (Vec<&CaseReplay>, Vec<&CaseReplay>) = rp.worst.iter().partition(|w| w.diverged);
    // A plant that diverged in its first step has no trace to draw.
    let div: Vec<&CaseReplay> = div.into_iter().filter(|w| w.trace.len() > 1).collect();
    if !ok.is_empty() {
        plans.push(FigPlan {
            stem: format!("{sl}-worst"),
            caption: format!(
                "{}: replays of {} plants, the worst by {h} and each spec's worst (solid), and the median plant (every distribution at its median; dashed). Traced with peak detection: of every {} steps, the steps at which either joint's torque is lowest and highest, so a torque that switches every tick shows as the band it fills.",
                cs.name,
                ok.len(),
                trace_step
            ),
            figure: worst_figure(
                &format!("{}: worst cases vs the median plant", cs.name),
                &rp.median_plant,
                &ok,
            ),
        });
    }
    // A law that switches: its torque tick by tick over 10 ms.
    let sw = &rp.median_plant.switching;
    if sw.fraction(0).max(sw.fraction(1)) >= ZOOM_SWITCHING && rp.median_plant.zoom.len() > 1 {
        let cases: Vec<&CaseReplay> = ok
            .iter()
            .copied()
            .filter(|w| w.zoom.len() > 1)
            .take(1)
            .collect();
        let (t0, t1) = (
            rp.median_plant.zoom[0].t,
            rp.median_plant.zoom[rp.median_plant.zoom.len() - 1].t,
        );
        plans.push(FigPlan {
            stem: format!("{sl}-zoom"),
            caption: format!(
                "{}: the applied torque at every step from t = {} s to {} s (each control period's held value as a step), where the law switches: its torque's change reverses at {} (joint 1) and {} (joint 2) of the median plant's control ticks.",
                cs.name,
                num(t0),
                num(t1),
                crate::report::format::pct(sw.fraction(0)),
                crate::report::format::pct(sw.fraction(1))
            ),
            figure: zoom_figure(
                &format!("{}: 10 ms of the torque, tick by tick", cs.name),
                &rp.median_plant,
                &cases,
            ),
        });
    }
    if !div.is_empty() {
        plans.push(FigPlan {
            stem: format!("{sl}-diverged"),
            caption: format!(
                "{}: replays of {} diverged plants up to their divergence (solid; each trace ends at its last finite sample before the step that left the bounds) and the median plant (dashed).",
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
    plans
}

/// The empirical CDFs of the headline metric of every controller, overlaid (none when no
/// controller has a non-diverged plant).
fn compare_ecdf_figure(
    study: &Study,
    run: &dyn RunData,
    summary: &StudySummary,
) -> Option<FigPlan> {
    let h = study.headline.as_str();
    let hl = with_unit(h);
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
        return Some(FigPlan {
            stem: "compare-ecdf".into(),
            caption: format!("Empirical CDF of {h} of every controller over its non-diverged plants (same plants for all)."),
            figure: f,
        });
    }
    None
}

/// The paired differences of the headline metric, the first controller against each other
/// one: a histogram and a scatter per pair (none when no pair has a plant).
fn paired_figure(run: &dyn RunData, summary: &StudySummary, h: &str) -> Option<FigPlan> {
    let hl = with_unit(h);
    let mut panels = Vec::new();
    let mut shown = 0;
    let a = 0;
    for b in 1..summary.controllers.len() {
        let (na, nb) = (&summary.controllers[a].name, &summary.controllers[b].name);
        let (xa, xb) = paired_values(run, a, b, h);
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
        let n = xa.len();
        let (xb, xa) = thinned(&xb, &xa);
        sp.series.push(Series::new("plants", xb, xa, Style::Points));
        shown = shown.max(n);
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
        return Some(FigPlan {
            stem: "compare-paired".into(),
            caption: format!(
                "Paired differences of {h} on the plants where neither controller diverged: negative differences and points below the dashed line favour the first controller.{}",
                thinned_note(shown)
            ),
            figure: f,
        });
    }
    None
}

/// The headline values (display unit) of controllers `a` and `b` on the plants where
/// neither diverged and both are finite.
fn paired_values(run: &dyn RunData, a: usize, b: usize, h: &str) -> (Vec<f64>, Vec<f64>) {
    let mut xa = Vec::new();
    let mut xb = Vec::new();
    for k in 0..run.runs() {
        if let (Some(va), Some(vb)) = (run.value(a, k, h), run.value(b, k, h)) {
            if va.is_finite() && vb.is_finite() {
                xa.push(va * metric_unit(h).0);
                xb.push(vb * metric_unit(h).0);
            }
        }
    }
    (xa, xb)
}

fn scatter_panel_titled(title: &str, x: &str, y: &str, xs: &[f64], ys: &[f64]) -> Panel {
    let (xs, ys) = thinned(xs, ys);
    plot::scatter_panel(title, x, y, &xs, &ys)
}

/// Points a scatter draws at most: beyond, a figure (an SVG of one element per point, in
/// the report) would grow by about 26 bytes a point, 26 MB at 10⁶ runs, and show no more.
pub const SCATTER_POINTS: usize = 20_000;
/// Of a thinned scatter, the points with the largest y always drawn (the tail a reader
/// looks for).
pub const SCATTER_TAIL: usize = 500;

/// The points of a scatter of `xs.len()` points, at most about [`SCATTER_POINTS`]: every
/// k-th (k the smallest stride that fits) and the [`SCATTER_TAIL`] largest `ys`, in the
/// order they come. All of them when they fit.
pub fn thinned(xs: &[f64], ys: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = xs.len().min(ys.len());
    if n <= SCATTER_POINTS {
        return (xs[..n].to_vec(), ys[..n].to_vec());
    }
    let stride = n.div_ceil(SCATTER_POINTS - SCATTER_TAIL);
    let mut keep: Vec<bool> = (0..n).map(|i| i % stride == 0).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.select_nth_unstable_by(SCATTER_TAIL, |&a, &b| ys[b].total_cmp(&ys[a]));
    for &i in &order[..SCATTER_TAIL] {
        keep[i] = true;
    }
    (0..n).filter(|&i| keep[i]).map(|i| (xs[i], ys[i])).unzip()
}

/// The caption's note on a scatter of `n` points: none when every point is drawn.
fn thinned_note(n: usize) -> String {
    if n <= SCATTER_POINTS {
        String::new()
    } else {
        format!(
            " Of its {n} points, every {}-th and the {SCATTER_TAIL} largest are drawn.",
            n.div_ceil(SCATTER_POINTS - SCATTER_TAIL)
        )
    }
}

/// The legend label of a replayed plant: its sample id and why it is shown.
fn case_label(w: &CaseReplay) -> String {
    let specs = w.labels.iter().filter(|l| l.starts_with("spec: ")).count();
    let mut tags: Vec<String> = Vec::new();
    if w.labels.iter().any(|l| l == HEADLINE_LABEL) {
        tags.push("headline".into());
    }
    match specs {
        0 => {}
        1 => tags.push("spec".into()),
        n => tags.push(format!("{n} specs")),
    }
    // A replay that diverged says so (its line ends early), the median plant's too.
    if w.diverged || w.labels.iter().any(|l| l == DIVERGED_LABEL) {
        tags.push("diverged".into());
    }
    let name = match w.sample {
        Some(i) if w.replicate > 0 => format!("sample {i} · r{}", w.replicate),
        Some(i) => format!("sample {i}"),
        None => "median plant".into(),
    };
    if tags.is_empty() {
        name
    } else {
        format!("{name} ({})", tags.join(", "))
    }
}

/// The switching share of control ticks (the median plant's, either joint) from which a
/// controller gets the zoom figure of its torque.
pub const ZOOM_SWITCHING: f64 = 0.5;

/// The torques of the median plant and the cases over the zoom window, as steps (ms).
fn zoom_figure(title: &str, median: &CaseReplay, cases: &[&CaseReplay]) -> Figure {
    let mut panels = vec![
        Panel::new("joint 1 torque τ₁", "t (ms)", "N·m"),
        Panel::new("joint 2 torque τ₂", "t (ms)", "N·m"),
    ];
    let mut add = |label: String, tr: &[TracePoint]| {
        // A point's torque was applied over the step that ends at it, from t − dt to t: the
        // staircase holds each value from its step's start.
        let dt = if tr.len() > 1 { tr[1].t - tr[0].t } else { 0.0 };
        let t: Vec<f64> = tr.iter().map(|p| 1e3 * (p.t - dt)).collect();
        for (j, panel) in panels.iter_mut().enumerate() {
            panel.series.push(Series::new(
                label.clone(),
                t.clone(),
                tr.iter().map(|p| p.tau[j]).collect(),
                Style::Step,
            ));
        }
    };
    add(case_label(median), &median.zoom);
    for w in cases {
        add(case_label(w), &w.zoom);
    }
    let mut f = Figure::new(title, panels, 2);
    f.width = 1300;
    f.height = 460;
    f.shared_legend = true;
    f
}

/// Traces of replayed plants (solid) against the median plant (dashed): the task-space
/// error, both joint errors and torques, and the norm of the sliding variables.
pub(crate) fn worst_figure(title: &str, median: &CaseReplay, cases: &[&CaseReplay]) -> Figure {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_large_scatter_is_thinned_to_a_stride_and_its_tail() {
        // y a scrambled permutation of 0..n: the tail is the n − SCATTER_TAIL.. largest.
        let n = 123_457;
        let ys: Vec<f64> = (0..n).map(|i| ((i * 7919) % n) as f64).collect();
        let xs: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let (tx, ty) = thinned(&xs, &ys);
        assert!(
            tx.len() <= SCATTER_POINTS && tx.len() > SCATTER_POINTS / 2,
            "{}",
            tx.len()
        );
        let top = (n - SCATTER_TAIL) as f64;
        assert_eq!(ty.iter().filter(|&&y| y >= top).count(), SCATTER_TAIL);
        // In order, each point its own (x, y).
        assert!(tx.windows(2).all(|w| w[0] < w[1]));
        assert!(tx.iter().zip(&ty).all(|(&x, &y)| ys[x as usize] == y));
        let stride = n.div_ceil(SCATTER_POINTS - SCATTER_TAIL);
        assert!((0..n)
            .step_by(stride)
            .all(|i| tx.binary_search_by(|x| x.total_cmp(&(i as f64))).is_ok()));
        assert!(thinned_note(n).contains(&format!("every {stride}-th")));
        // A small one is drawn whole.
        let (sx, sy) = thinned(&xs[..500], &ys[..500]);
        assert_eq!((sx, sy), (xs[..500].to_vec(), ys[..500].to_vec()));
        assert_eq!(thinned_note(500), "");
    }
}
