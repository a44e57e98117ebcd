//! The Sobol section of a study report: per controller, per key metric, a table of the
//! first-order and total indices with their intervals and a bar chart with whiskers.
//!
//! Self-contained: [`section`] returns the section as [`Piece`]s (headings, paragraphs,
//! tables, figure references) and [`figures`] the figures they refer to; the study report
//! maps both onto its own document model.

use crate::mc::sobol::{ControllerSobol, SobolSummary};
pub use crate::render::doc::Piece;
use crate::render::plot::{Figure, Panel, Series, Style};
use crate::stats::sobol::{Interval, SobolIndices};

/// A figure of the section.
pub struct SobolFigure {
    pub stem: String,
    pub caption: String,
    pub figure: Figure,
}

/// The panel titles: the indices' symbols with Unicode subscripts (the bundled font has
/// the glyphs, so the PNGs show them as the SVGs do).
const FIRST_TITLE: &str = "Sᵢ (first order)";
const TOTAL_TITLE: &str = "Sₜᵢ (total)";

fn stem(slug: &str, mi: usize) -> String {
    format!("{slug}-sobol-{mi}")
}

fn ci(i: &Interval) -> String {
    format!("[{:+.3}, {:+.3}]", i.lo, i.hi)
}

/// Parameter order by total index, largest first (ties by position).
pub fn ranking(ix: &SobolIndices) -> Vec<usize> {
    let mut order: Vec<usize> = (0..ix.indices.len()).collect();
    order.sort_by(|&a, &b| {
        ix.indices[b]
            .total
            .total_cmp(&ix.indices[a].total)
            .then(a.cmp(&b))
    });
    order
}

/// The section of controller `ci` (its figures' stems start with `slug`).
pub fn section(summary: &SobolSummary, ci_: usize, slug: &str) -> Vec<Piece> {
    let Some(cs) = summary.controllers.get(ci_) else {
        return Vec::new();
    };
    let d = summary.parameters.len();
    let mut out = vec![
        Piece::Heading(
            3,
            "Variance-based sensitivity: Sobol indices".into(),
            format!("{slug}-sobol"),
        ),
        Piece::Para(format!(
            "The plants are a Saltelli design: N = {} base rows of two independent scrambled \
             Sobol samples A and B over the {d} varying parameters, and the {d} matrices A_B^(i) \
             (A with parameter i from B), {} plants in all. Sᵢ (first order, Saltelli et al. \
             2010) is the share of the variance of the metric due to parameter i alone; Sₜᵢ \
             (total, Jansen 1999) its share including every interaction with the others. \
             Intervals are {:.0} % {} ({} resamples). A first-order estimate below zero is \
             estimation noise around a small index and is shown as computed.",
            summary.base,
            summary.plants,
            summary.level * 100.0,
            summary.interval,
            summary.resamples,
        )),
    ];
    if cs.excluded > 0 {
        out.push(Piece::Note(format!(
            "{} of {} base rows are left out of the indices: a plant of the row diverged.",
            cs.excluded, summary.base
        )));
    }
    for (mi, m) in cs.metrics.iter().enumerate() {
        out.push(Piece::Heading(
            4,
            format!("Sobol indices of `{}`", m.metric),
            format!("{slug}-sobol-{mi}"),
        ));
        let Some(ix) = &m.indices else {
            out.push(Piece::Para(format!(
                "No indices for `{}`: fewer than two base rows without a diverged plant, or \
                 the metric does not vary.",
                m.metric
            )));
            continue;
        };
        let rows = ranking(ix)
            .iter()
            .enumerate()
            .map(|(r, &i)| {
                let x = &ix.indices[i];
                vec![
                    (r + 1).to_string(),
                    format!("`{}`", summary.parameters[i]),
                    format!("{:+.3}", x.first),
                    ci(&x.first_ci),
                    format!("{:+.3}", x.total),
                    ci(&x.total_ci),
                ]
            })
            .collect();
        out.push(Piece::Table {
            head: vec![
                "rank (by Sₜᵢ)".into(),
                "parameter".into(),
                "Sᵢ".into(),
                "95 % interval".into(),
                "Sₜᵢ".into(),
                "95 % interval".into(),
            ],
            rows,
        });
        out.push(Piece::Para(format!(
            "ΣSᵢ = {:.3} {}; interaction share 1 − ΣSᵢ = {:.3} {} (over {} base rows).",
            ix.sum_first,
            ci(&ix.sum_first_ci),
            ix.interaction,
            ci(&ix.interaction_ci),
            ix.n
        )));
        out.push(Piece::Figure(stem(slug, mi)));
    }
    out
}

/// Horizontal bars of `values` on rows (largest index at the top) with their intervals as
/// whiskers; each value is written beyond its interval's upper end. A light dashed line marks
/// zero (a first-order estimate may fall below it).
fn bars_panel(title: &str, names: &[String], vals: &[(f64, Interval)], order: &[usize]) -> Panel {
    let n = order.len();
    let mut panel = Panel::new(title, "share of variance", "");
    let (mut xs, mut ys, mut labels, mut intervals) = (vec![], vec![], vec![], vec![]);
    for (r, &i) in order.iter().enumerate() {
        let (v, c) = vals[i];
        xs.push(v);
        ys.push((n - 1 - r) as f64);
        labels.push(names[i].clone());
        intervals.push((c.lo, c.hi));
    }
    panel.series.push(Series::new(
        "",
        xs,
        ys,
        Style::HBars {
            labels,
            unsigned: Vec::new(),
            intervals,
        },
    ));
    panel.vlines = vec![(0.0, String::new())];
    panel
}

/// The figures [`section`] refers to.
pub fn figures(summary: &SobolSummary, ci_: usize, slug: &str) -> Vec<SobolFigure> {
    let Some(cs): Option<&ControllerSobol> = summary.controllers.get(ci_) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (mi, m) in cs.metrics.iter().enumerate() {
        let Some(ix) = &m.indices else { continue };
        let order = ranking(ix);
        let first: Vec<(f64, Interval)> =
            ix.indices.iter().map(|x| (x.first, x.first_ci)).collect();
        let total: Vec<(f64, Interval)> =
            ix.indices.iter().map(|x| (x.total, x.total_ci)).collect();
        let names = &summary.parameters;
        let mut f = Figure::new(
            format!("{}: Sobol indices of {}", cs.name, m.metric),
            vec![
                bars_panel(FIRST_TITLE, names, &first, &order),
                bars_panel(TOTAL_TITLE, names, &total, &order),
            ],
            2,
        );
        f.width = 1200;
        f.height = (220 + 45 * names.len() as u32).clamp(360, 1600);
        out.push(SobolFigure {
            stem: stem(slug, mi),
            caption: format!(
                "{}: first-order and total Sobol indices of {} with {:.0} % bootstrap intervals (whiskers), largest total index at the top.",
                cs.name,
                m.metric,
                summary.level * 100.0
            ),
            figure: f,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mc::sobol::MetricSobol;
    use crate::render::plot::{missing_glyphs, render_png, tick_problems, tick_record};
    use crate::stats::sobol::SobolIndex;

    fn iv(lo: f64, hi: f64) -> Interval {
        Interval { lo, hi }
    }

    /// Four parameters: two large indices, a first order below zero, a tiny one.
    fn summary() -> SobolSummary {
        let ix = |f: f64, fc: (f64, f64), t: f64, tc: (f64, f64)| SobolIndex {
            first: f,
            first_ci: iv(fc.0, fc.1),
            total: t,
            total_ci: iv(tc.0, tc.1),
        };
        let indices = vec![
            ix(0.62, (0.48, 0.77), 0.70, (0.58, 0.83)),
            ix(0.2, (0.1, 0.31), 0.25, (0.16, 0.36)),
            ix(-0.02, (-0.08, 0.05), 0.03, (0.0, 0.07)),
            ix(0.004, (-0.01, 0.02), 0.005, (0.001, 0.01)),
        ];
        SobolSummary {
            base: 64,
            plants: 384,
            resamples: 500,
            level: 0.95,
            interval: "percentile bootstrap",
            parameters: ["mass_scale", "payload", "dist_amp1", "dist_phase1"]
                .map(String::from)
                .to_vec(),
            controllers: vec![ControllerSobol {
                name: "afsmc".into(),
                excluded: 0,
                metrics: vec![MetricSobol {
                    metric: "task.pos.rms".into(),
                    indices: Some(SobolIndices {
                        n: 64,
                        mean: 0.01,
                        variance: 1e-5,
                        indices,
                        sum_first: 0.804,
                        sum_first_ci: iv(0.7, 0.9),
                        interaction: 0.196,
                        interaction_ci: iv(0.1, 0.3),
                        level: 0.95,
                        resamples: 500,
                    }),
                }],
            }],
        }
    }

    // The titles read "first order S_i" and "total ST_i", underscores and all.
    #[test]
    fn titles_name_the_indices_with_subscripts_the_font_has() {
        let figs = figures(&summary(), 0, "afsmc");
        assert_eq!(figs.len(), 1);
        let titles: Vec<&str> = figs[0]
            .figure
            .panels
            .iter()
            .map(|p| p.title.as_str())
            .collect();
        assert_eq!(titles, ["Sᵢ (first order)", "Sₜᵢ (total)"]);
        for t in &titles {
            assert!(missing_glyphs(t).is_empty(), "{t}");
        }
        let text: String = section(&summary(), 0, "afsmc")
            .iter()
            .map(|p| format!("{p:?}"))
            .collect();
        assert!(!text.contains("S_i") && !text.contains("ST_i"), "{text}");
    }

    // A dashed line stood at x = lo − 18 % of the span (−0.17 here): room made for the
    // values once written left of zero. Only zero is marked now, and the values sit beyond
    // their whiskers with nothing drawn over them.
    #[test]
    fn only_zero_is_marked_and_no_text_collides() {
        let figs = figures(&summary(), 0, "afsmc");
        let f = &figs[0].figure;
        for p in &f.panels {
            assert_eq!(p.vlines, [(0.0, String::new())], "{}", p.title);
            assert_eq!(p.series.len(), 1, "{}: whiskers are the bars' own", p.title);
        }
        let (png, ticks) = tick_record(|| render_png(f));
        png.unwrap();
        assert_eq!(ticks.len(), 2);
        let bad = tick_problems(&ticks);
        assert!(bad.is_empty(), "{bad:#?}");
        // The first panel's range starts just left of the lowest whisker end (−0.08), not
        // at a line far beyond it.
        let x0 = ticks[0].x_range.0;
        assert!(x0 < -0.08 && x0 > -0.15, "{:?}", ticks[0].x_range);
        for (t, vals) in ticks.iter().zip([
            [(0.62, 0.77), (0.2, 0.31), (-0.02, 0.05), (0.004, 0.02)],
            [(0.70, 0.83), (0.25, 0.36), (0.03, 0.07), (0.005, 0.01)],
        ]) {
            let (l, _, r, _) = t.plot_px;
            let (a, b) = t.x_range;
            let px = |v: f64| l as f64 + (v - a) / (b - a) * (r - l) as f64;
            for (v, hi) in vals {
                let text = format!("{v:+.2}");
                let bx = t.boxes.iter().find(|b| b.text == text).unwrap();
                assert!(bx.px.0 as f64 > px(hi), "{text}: {:?} vs {}", bx.px, px(hi));
            }
        }
    }
}
