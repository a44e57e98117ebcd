//! Builders of the common panels of a robustness study: histogram, empirical CDF, scatter
//! and tornado.

use super::model::{Panel, Series, Style, VALUE_LIMIT};

/// Finite values of `values` (non-finite ones are dropped).
fn finite(values: &[f64]) -> Vec<f64> {
    values
        .iter()
        .copied()
        .filter(|v| v.is_finite() && v.abs() <= VALUE_LIMIT)
        .collect()
}

/// A histogram of the finite `values` in `bins` equal bins (at least one) over their range,
/// with an optional labelled vertical line (a specification limit). The y axis is "count".
pub fn histogram_panel(
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
    spec_line: Option<(f64, String)>,
) -> Panel {
    let vals = finite(values);
    let mut panel = Panel::new(title, x_label, "count");
    panel.vlines.extend(spec_line);
    if vals.is_empty() {
        return panel;
    }
    let bins = bins.max(1);
    let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if hi - lo > 1e-12 * (lo.abs() + hi.abs()) && hi > lo {
        (lo, hi)
    } else {
        let half = if lo == 0.0 { 0.5 } else { lo.abs() * 0.05 };
        (lo - half, lo + half)
    };
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0.0f64; bins];
    for v in &vals {
        let i = (((v - lo) / width).floor().max(0.0) as usize).min(bins - 1);
        counts[i] += 1.0;
    }
    let centres = (0..bins).map(|i| lo + (i as f64 + 0.5) * width).collect();
    panel
        .series
        .push(Series::new("", centres, counts, Style::Bars { width }));
    panel
}

/// The empirical CDF of the finite `values` (a step line from 0 to 1; y axis "fraction ≤ x"),
/// with an optional labelled vertical line.
pub fn ecdf_panel(
    title: &str,
    x_label: &str,
    values: &[f64],
    spec_line: Option<(f64, String)>,
) -> Panel {
    let mut vals = finite(values);
    vals.sort_by(f64::total_cmp);
    let mut panel = Panel::new(title, x_label, "fraction ≤ x");
    panel.vlines.extend(spec_line);
    if vals.is_empty() {
        return panel;
    }
    let n = vals.len() as f64;
    let steps = ecdf_steps(vals.len());
    let mut xs = Vec::with_capacity(steps.len() + 1);
    let mut ys = Vec::with_capacity(steps.len() + 1);
    xs.push(vals[0]);
    ys.push(0.0);
    for i in steps {
        xs.push(vals[i]);
        ys.push((i + 1) as f64 / n);
    }
    panel.series.push(Series::new("", xs, ys, Style::Step));
    panel
}

/// Steps an ECDF draws at most: beyond, one in every n / `ECDF_STEPS` (a step of under
/// 1/8192 in y, far below a pixel) and the [`ECDF_TAIL`] largest values each. A figure then
/// holds a few hundred kB whatever the run's size, not 160 MB at 10⁷ runs.
pub const ECDF_STEPS: usize = 8192;
/// The largest values an ECDF always draws one by one (the tail a spec is read from).
pub const ECDF_TAIL: usize = 500;

/// The sorted values' indices an ECDF of `n` values steps at: every one up to
/// [`ECDF_STEPS`], else evenly spaced ones (the first and the last among them) and the last
/// [`ECDF_TAIL`].
pub fn ecdf_steps(n: usize) -> Vec<usize> {
    if n <= ECDF_STEPS {
        return (0..n).collect();
    }
    let spaced = ECDF_STEPS - ECDF_TAIL;
    let tail = n - ECDF_TAIL;
    let mut v: Vec<usize> = (0..spaced).map(|k| k * (tail - 1) / (spaced - 1)).collect();
    v.dedup();
    v.extend(tail..n);
    v
}

/// A scatter plot of `(xs[i], ys[i])`.
pub fn scatter_panel(title: &str, x_label: &str, y_label: &str, xs: &[f64], ys: &[f64]) -> Panel {
    let mut panel = Panel::new(title, x_label, y_label);
    panel
        .series
        .push(Series::new("", xs.to_vec(), ys.to_vec(), Style::Points));
    panel
}

/// A tornado chart of sensitivities: one horizontal bar per `(name, value, unsigned)`, the
/// largest |value| at the top, names on the y axis. A signed value (a Spearman rank
/// correlation, in [-1, 1]) is blue when positive and red when negative and written with its
/// sign; an `unsigned` one (Mardia's circular–linear R of a phase, in [0, 1], which has no
/// sign) is purple and written without one. The x axis spans [-1, 1] (light dashed lines
/// mark ±1). Non-finite values keep their row with the name suffixed " (n/a)" and no bar, at
/// the bottom.
pub fn tornado_panel(title: &str, bars: &[(String, f64, bool)]) -> Panel {
    let mut sorted: Vec<(String, f64, bool)> = bars.to_vec();
    sorted.sort_by(|a, b| {
        let ka = if a.1.is_finite() { a.1.abs() } else { -1.0 };
        let kb = if b.1.is_finite() { b.1.abs() } else { -1.0 };
        kb.total_cmp(&ka)
    });
    let n = sorted.len();
    let any_unsigned = sorted.iter().any(|b| b.2);
    let x_label = if any_unsigned {
        "rank correlation ρ (phases: circular–linear R)"
    } else {
        "rank correlation"
    };
    let mut panel = Panel::new(title, x_label, "");
    let mut xs = Vec::with_capacity(n);
    let mut ys = Vec::with_capacity(n);
    let mut labels = Vec::with_capacity(n);
    let mut unsigned = Vec::with_capacity(n);
    for (i, (name, v, u)) in sorted.into_iter().enumerate() {
        ys.push((n - 1 - i) as f64);
        unsigned.push(u);
        if v.is_finite() {
            xs.push(v);
            labels.push(name);
        } else {
            xs.push(f64::NAN);
            labels.push(format!("{name} (n/a)"));
        }
    }
    panel.series.push(Series::new(
        "",
        xs,
        ys,
        Style::HBars {
            labels,
            unsigned,
            intervals: Vec::new(),
        },
    ));
    panel.vlines = vec![(-1.0, String::new()), (1.0, String::new())];
    panel
}
