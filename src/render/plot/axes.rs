//! Axes: data bounds and their padding, equal aspect, the final ranges with the legend's
//! corner ([`fit_ranges`]), tick steps, counts, values and labels, and the [`Layout`] a
//! panel's contents are drawn with.

use plotters::prelude::SeriesLabelPosition;

use super::geom::Prepared;
use super::model::Panel;
use super::theme::Sizes;
use super::thin::{obstacles, overlaps};

/// Running min/max of x and of the (transformed) y.
#[derive(Clone, Copy)]
pub(super) struct Bounds {
    pub(super) x: (f64, f64),
    pub(super) y: (f64, f64),
}

impl Bounds {
    pub(super) fn empty() -> Self {
        Bounds {
            x: (f64::INFINITY, f64::NEG_INFINITY),
            y: (f64::INFINITY, f64::NEG_INFINITY),
        }
    }
    pub(super) fn add_x(&mut self, x: f64) {
        if x.is_finite() {
            self.x = (self.x.0.min(x), self.x.1.max(x));
        }
    }
    pub(super) fn add_y(&mut self, y: f64) {
        if y.is_finite() {
            self.y = (self.y.0.min(y), self.y.1.max(y));
        }
    }
}

/// Pads a (transformed) data range by 5% on each side; a missing or zero-width range is
/// widened around its value.
pub(super) fn pad(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    if lo.is_nan() || hi.is_nan() || lo > hi {
        // No data at all.
        return (0.0, 1.0);
    }
    let tiny = 1e-9 * (lo.abs().max(hi.abs()));
    if hi - lo <= tiny || hi - lo < 1e-290 {
        let c = 0.5 * (lo + hi);
        let half = if log {
            0.5
        } else if c == 0.0 {
            1.0
        } else {
            c.abs() * 0.1
        };
        return (c - half, c + half);
    }
    let m = 0.05 * (hi - lo);
    (lo - m, hi + m)
}

/// Expands the range needing fewer units per pixel so both axes use the same scale.
pub(super) fn equalise(x: (f64, f64), y: (f64, f64), pw: f64, ph: f64) -> ((f64, f64), (f64, f64)) {
    let ux = (x.1 - x.0) / pw;
    let uy = (y.1 - y.0) / ph;
    let u = ux.max(uy);
    let grow = |r: (f64, f64), n: f64| {
        let c = 0.5 * (r.0 + r.1);
        (c - 0.5 * u * n, c + 0.5 * u * n)
    };
    (grow(x, pw), grow(y, ph))
}

/// Tick label for a linear axis over `r` with at most `n` ticks: the decimals of
/// [`nice_step`] plus one, that extra digit dropped when it is a zero (labels stay exact even
/// if plotters picks a finer step than predicted).
pub(super) fn fmt_linear(v: f64, r: (f64, f64), n: usize) -> String {
    let (span, mag) = (r.1 - r.0, r.0.abs().max(r.1.abs()));
    if v == 0.0 || v.abs() < span * 1e-9 {
        return "0".to_string();
    }
    let step = nice_step(r, n);
    let k = step.log10().floor();
    if !(1e-3..1e5).contains(&mag) {
        let digits = (v.abs().log10().floor() - k + 1.0).clamp(0.0, 6.0) as usize;
        let s = format!("{:.*e}", digits, v);
        let (mant, exp) = s.split_once('e').unwrap_or((s.as_str(), "0"));
        let mant = if mant.contains('.') {
            mant.trim_end_matches('0').trim_end_matches('.')
        } else {
            mant
        };
        return format!("{mant}e{exp}");
    }
    let decimals = (-k).clamp(0.0, 10.0) as usize + 1;
    let mut s = format!("{v:.decimals$}");
    if s.ends_with('0') {
        s.pop();
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        return "0".to_string();
    }
    s
}

/// Tick label for a logarithmic axis (ticks are powers of ten or simple multiples).
pub(super) fn fmt_log(v: f64) -> String {
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:e}")
    }
}

/// Everything [`draw_contents`](super::contents::draw_contents) needs, independent of the y coordinate type.
pub(super) struct Layout<'a> {
    pub(super) panel: &'a Panel,
    pub(super) sz: &'a Sizes,
    pub(super) prepared: Vec<Prepared>,
    pub(super) x: (f64, f64),
    /// y range in data units (not transformed)
    pub(super) y: (f64, f64),
    pub(super) legend: Option<SeriesLabelPosition>,
    /// rows of vertical-line labels above the plot, and their height in pixels
    pub(super) vrows: usize,
    pub(super) line_h: i32,
    pub(super) x_labels: usize,
    pub(super) y_labels: usize,
}

/// What [`fit_ranges`] fits the axes to.
pub(super) struct FitInput<'a> {
    pub(super) prepared: &'a [Prepared],
    pub(super) vlines: &'a [&'a (f64, String)],
    pub(super) hlines: &'a [&'a (f64, String)],
    pub(super) ty: &'a dyn Fn(f64) -> f64,
    pub(super) equal: bool,
    pub(super) legend_px: Option<(i32, i32)>,
}

/// The final ranges and the legend's corner.
pub(super) struct Fit {
    pub(super) x: (f64, f64),
    /// transformed (log10 on a log axis)
    pub(super) y: (f64, f64),
    pub(super) legend: Option<SeriesLabelPosition>,
}

/// Final axis ranges for a plotting area of `pw` × `ph` pixels: equal aspect if asked, and a
/// legend corner free of data (or, when every corner holds data, headroom above the data).
pub(super) fn fit_ranges(c: &FitInput<'_>, x: (f64, f64), y: (f64, f64), pw: f64, ph: f64) -> Fit {
    let (mut x, mut y) = (x, y);
    if c.equal {
        (x, y) = equalise(x, y, pw, ph);
    }
    let Some((lw, lh)) = c.legend_px else {
        return Fit { x, y, legend: None };
    };
    let fw = (lw + 10) as f64 / pw;
    let fh = (lh + 10) as f64 / ph;
    let obstacles = obstacles(c.prepared, c.vlines, c.hlines, x, y, c.ty);
    let corners = [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::LowerLeft,
    ];
    let boxes = [
        (1.0 - fw, 1.0 - fh, 1.0, 1.0),
        (0.0, 1.0 - fh, fw, 1.0),
        (1.0 - fw, 0.0, 1.0, fh),
        (0.0, 0.0, fw, fh),
    ];
    let counts: Vec<usize> = boxes
        .iter()
        .map(|bx| obstacles.iter().filter(|o| overlaps(o, bx)).count())
        .collect();
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    if counts[best] == 0 || fh > 0.6 || fw > 0.9 {
        return Fit {
            x,
            y,
            legend: Some(corners[best].clone()),
        };
    }
    // Every corner holds data: make room above the data.
    y.1 = y.0 + (y.1 - y.0) / (1.0 - fh - 0.02);
    if c.equal {
        (x, y) = equalise(x, y, pw, ph);
    }
    Fit {
        x,
        y,
        legend: Some(SeriesLabelPosition::UpperRight),
    }
}

/// The tick step plotters uses for at most `n` ticks over `r`: the finest of 1, 2 or 5 times
/// a power of ten for which no more than `n` multiples fall inside `r`.
pub(super) fn nice_step(r: (f64, f64), n: usize) -> f64 {
    let (lo, hi) = r;
    let span = hi - lo;
    if n == 0 || span.is_nan() || span <= 0.0 || !span.is_finite() {
        return if span > 0.0 && span.is_finite() {
            span
        } else {
            1.0
        };
    }
    let count = |s: f64| (hi / s).floor() - (lo / s).ceil() + 1.0;
    let mut cur = 10f64.powf(span.log10().ceil());
    for _ in 0..4 {
        if count(cur) <= n as f64 {
            break;
        }
        cur *= 10.0;
    }
    let mut best = cur;
    for _ in 0..40 {
        for m in [2.0, 5.0, 10.0] {
            let s = cur / m;
            if count(s) > n as f64 {
                return best;
            }
            best = s;
        }
        cur /= 10.0;
    }
    best
}

/// The label count to ask for so that a linear axis over `r` shows at least three labelled
/// ticks (a single "0" tells nothing of the magnitude): `n`, raised until [`nice_step`]'s
/// step leaves three multiples inside `r`. Log axes keep `n` (their ticks come from
/// [`log_ticks`], which gives three or more by itself).
pub(super) fn three_ticks(r: (f64, f64), n: usize, log: bool) -> usize {
    let span = r.1 - r.0;
    if log || span.is_nan() || span <= 0.0 || !span.is_finite() {
        return n;
    }
    let count = |n: usize| {
        let step = nice_step(r, n);
        (r.1 / step).floor() - (r.0 / step).ceil() + 1.0
    };
    let mut m = n.max(1);
    while count(m) < 3.0 && m < n + 40 {
        m += 1;
    }
    m
}

/// The labelled ticks of a log axis over `[lo, hi]` (data units, `0 < lo < hi`): the decades
/// inside it (every k-th when there are more than `n`); when fewer than three decades fall
/// inside, the 1-2-5 multiples of each decade, then every 1..9 multiple; on a range
/// narrower than that, linear ticks. Exact decimals (`2e-3`, not `2·0.001`).
pub(super) fn log_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Vec::new();
    }
    let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let sets: [&[u32]; 3] = [&[1], &[1, 2, 5], &[1, 2, 3, 4, 5, 6, 7, 8, 9]];
    for mult in sets {
        let mut v: Vec<f64> = Vec::new();
        for k in k0..=k1.min(k0 + 400) {
            for m in mult {
                let x: f64 = format!("{m}e{k}").parse().unwrap_or(f64::NAN);
                if inside(x) {
                    v.push(x);
                }
            }
        }
        if v.len() >= 3 {
            let n = n.max(3);
            if mult.len() == 1 && v.len() > n {
                // ⌊len/n⌋ keeps at least n of them.
                let every = v.len() / n;
                v = v.into_iter().step_by(every).collect();
            }
            return v;
        }
    }
    let step = nice_step((lo, hi), 4);
    let (a, b) = ((lo / step).ceil() as i64, (hi / step).floor() as i64);
    (a..=b.min(a + 50)).map(|k| k as f64 * step).collect()
}

/// The tick labels a linear (or, `log`, a log10-transformed) axis over `r` will show, for
/// measuring their width.
pub(super) fn y_tick_texts(r: (f64, f64), n: usize, log: bool) -> Vec<String> {
    if log {
        return log_ticks(10f64.powf(r.0), 10f64.powf(r.1), n)
            .into_iter()
            .map(fmt_log)
            .collect();
    }
    let step = nice_step(r, n);
    let k0 = (r.0 / step).ceil() as i64;
    let k1 = (r.1 / step).floor() as i64;
    (k0..=k1.min(k0 + 50))
        .map(|k| fmt_linear(k as f64 * step, r, n))
        .collect()
}
