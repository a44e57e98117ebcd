//! Series reduced to what gets drawn: valid points only, lines split where points are
//! invalid, steps turned into staircases, bar widths settled.

use plotters::prelude::RGBColor;

use super::model::{Series, Style, VALUE_LIMIT};
use super::theme::PALETTE;

/// A series reduced to what gets drawn: valid points only (finite, positive on a log axis).
pub(super) enum Geom {
    /// Pieces of a line, split where points were invalid.
    Path {
        segs: Vec<Vec<(f64, f64)>>,
        dashed: bool,
    },
    Points(Vec<(f64, f64)>),
    /// (centre, height)
    Bars {
        bars: Vec<(f64, f64)>,
        width: f64,
    },
    /// Bars and row labels (row, label).
    HBars {
        bars: Vec<HBar>,
        labels: Vec<(f64, String)>,
    },
}

/// One horizontal bar (see [`Style::HBars`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct HBar {
    pub(super) value: f64,
    pub(super) row: f64,
    /// An unsigned magnitude (no sign written, its own colour).
    pub(super) unsigned: bool,
    /// The whisker `(lo, hi)`, both ends finite.
    pub(super) interval: Option<(f64, f64)>,
}

impl HBar {
    /// The value as written on the chart: two decimals, signed unless unsigned.
    pub(super) fn text(&self) -> String {
        if self.unsigned {
            format!("{:.2}", self.value)
        } else {
            format!("{:+.2}", self.value)
        }
    }

    /// Where the value is written beyond the whisker: right of the interval's upper end, of
    /// the bar's end and of zero (`None` without a whisker: next to zero).
    pub(super) fn text_after(&self) -> Option<f64> {
        self.interval
            .map(|(lo, hi)| lo.max(hi).max(self.value).max(0.0))
    }
}

pub(super) struct Prepared {
    pub(super) label: String,
    pub(super) geom: Geom,
    pub(super) color: RGBColor,
}

impl Prepared {
    pub(super) fn is_empty(&self) -> bool {
        match &self.geom {
            Geom::Path { segs, .. } => segs.is_empty(),
            Geom::Points(p) => p.is_empty(),
            Geom::Bars { bars, .. } => bars.is_empty(),
            Geom::HBars { bars, labels } => bars.is_empty() && labels.is_empty(),
        }
    }
}

pub(super) fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() <= VALUE_LIMIT
}

fn valid_point(x: f64, y: f64, log_y: bool) -> bool {
    usable(x) && usable(y) && (!log_y || y > 0.0)
}

pub(super) fn prepare(series: &Series, index: usize, log_y: bool) -> Prepared {
    let pts: Vec<(f64, f64)> = series
        .xs
        .iter()
        .copied()
        .zip(series.ys.iter().copied())
        .collect();
    let geom = match &series.style {
        Style::Line | Style::Dashed | Style::Step => {
            let pts = if series.style == Style::Step {
                staircase(&pts)
            } else {
                pts
            };
            let mut segs = Vec::new();
            let mut cur: Vec<(f64, f64)> = Vec::new();
            for (x, y) in pts {
                if valid_point(x, y, log_y) {
                    cur.push((x, y));
                } else if !cur.is_empty() {
                    segs.push(std::mem::take(&mut cur));
                }
            }
            if !cur.is_empty() {
                segs.push(cur);
            }
            Geom::Path {
                segs,
                dashed: series.style == Style::Dashed,
            }
        }
        Style::Points => Geom::Points(
            pts.into_iter()
                .filter(|&(x, y)| valid_point(x, y, log_y))
                .collect(),
        ),
        Style::Bars { width } => {
            let bars: Vec<(f64, f64)> = pts
                .into_iter()
                .filter(|&(x, y)| valid_point(x, y, log_y))
                .collect();
            let width = if width.is_finite() && *width > 0.0 && *width <= VALUE_LIMIT {
                *width
            } else {
                let mut cs: Vec<f64> = bars.iter().map(|b| b.0).collect();
                cs.sort_by(f64::total_cmp);
                cs.windows(2)
                    .map(|w| w[1] - w[0])
                    .filter(|d| *d > 0.0)
                    .fold(f64::INFINITY, f64::min)
            };
            let width = if width.is_finite() { width } else { 1.0 };
            Geom::Bars { bars, width }
        }
        Style::HBars {
            labels,
            unsigned,
            intervals,
        } => {
            let mut bars = Vec::new();
            let mut rows = Vec::new();
            for (i, &(x, y)) in pts.iter().enumerate() {
                if !valid_point(0.0, y, log_y) {
                    continue;
                }
                if usable(x) {
                    let interval = intervals
                        .get(i)
                        .copied()
                        .filter(|&(lo, hi)| usable(lo) && usable(hi));
                    bars.push(HBar {
                        value: x,
                        row: y,
                        unsigned: unsigned.get(i).copied().unwrap_or(false),
                        interval: interval.map(|(lo, hi)| (lo.min(hi), lo.max(hi))),
                    });
                }
                if let Some(l) = labels.get(i) {
                    rows.push((y, l.clone()));
                }
            }
            Geom::HBars { bars, labels: rows }
        }
    };
    Prepared {
        label: series.label.clone(),
        geom,
        color: PALETTE[index % PALETTE.len()],
    }
}

/// "Post" steps: (x0,y0) (x1,y0) (x1,y1) (x2,y1) ...
fn staircase(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(pts.len() * 2);
    for (i, &p) in pts.iter().enumerate() {
        if i > 0 {
            out.push((p.0, pts[i - 1].1));
        }
        out.push(p);
    }
    out
}
