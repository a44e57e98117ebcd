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
             (A with parameter i from B), {} plants in all. S_i (first order, Saltelli et al. \
             2010) is the share of the variance of the metric due to parameter i alone; ST_i \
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
                "rank (by ST)".into(),
                "parameter".into(),
                "S_i".into(),
                "95 % interval".into(),
                "ST_i".into(),
                "95 % interval".into(),
            ],
            rows,
        });
        out.push(Piece::Para(format!(
            "ΣS_i = {:.3} {}; interaction share 1 − ΣS_i = {:.3} {} (over {} base rows).",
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

/// Horizontal bars of `values` on rows (largest index at the top) with whiskers.
fn bars_panel(title: &str, names: &[String], vals: &[(f64, Interval)], order: &[usize]) -> Panel {
    let n = order.len();
    let mut panel = Panel::new(title, "share of variance", "");
    let (mut xs, mut ys, mut labels) = (vec![], vec![], vec![]);
    let (mut wx, mut wy) = (vec![], vec![]);
    for (r, &i) in order.iter().enumerate() {
        let row = (n - 1 - r) as f64;
        let (v, c) = vals[i];
        xs.push(v);
        ys.push(row);
        labels.push(names[i].clone());
        for (x, y) in [
            (c.lo, row - 0.15),
            (c.lo, row + 0.15),
            (f64::NAN, row),
            (c.lo, row),
            (c.hi, row),
            (f64::NAN, row),
            (c.hi, row - 0.15),
            (c.hi, row + 0.15),
            (f64::NAN, row),
        ] {
            wx.push(x);
            wy.push(y);
        }
    }
    // Room left of zero for the values written next to it
    let lo = wx
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(0.0, f64::min);
    let hi = wx
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    let pad = 0.18 * (hi - lo).max(0.05);
    panel
        .series
        .push(Series::new("", xs, ys, Style::HBars { labels }));
    panel
        .series
        .push(Series::new("95 % interval", wx, wy, Style::Line));
    // (a light dashed line at the left edge, as the tornado chart's ±1).
    panel.vlines = vec![(lo - pad, String::new()), (0.0, String::new())];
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
                bars_panel("first order S_i", names, &first, &order),
                bars_panel("total ST_i", names, &total, &order),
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
