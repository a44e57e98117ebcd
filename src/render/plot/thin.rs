//! Thinning of long lines and dense point clouds to what the pixels can show, the split of
//! a line at its sharp turns, and the rectangles covered by data that a legend avoids.

use std::collections::HashSet;

use super::geom::{Geom, Prepared};

/// Keeps, per pixel column, the first, lowest, highest and last point of a long line whose x
/// never decreases; for other long lines drops points that land on the pixel of the previous
/// kept point.
pub(super) fn thin_path(
    seg: &mut Vec<(f64, f64)>,
    x: (f64, f64),
    y: (f64, f64),
    ty: &dyn Fn(f64) -> f64,
    pw: f64,
    ph: f64,
) {
    if seg.len() <= 4 * pw as usize {
        return;
    }
    let col = |v: f64| ((v - x.0) / (x.1 - x.0) * pw).floor() as i64;
    let row = |v: f64| ((ty(v) - y.0) / (y.1 - y.0) * ph).floor() as i64;
    let monotone = seg.windows(2).all(|w| w[1].0 >= w[0].0);
    let mut out = Vec::with_capacity(8 * pw as usize);
    if monotone {
        let mut i = 0;
        while i < seg.len() {
            let c = col(seg[i].0);
            let mut j = i;
            let (mut lo, mut hi) = (i, i);
            while j < seg.len() && col(seg[j].0) == c {
                if seg[j].1 < seg[lo].1 {
                    lo = j;
                }
                if seg[j].1 > seg[hi].1 {
                    hi = j;
                }
                j += 1;
            }
            let mut keep = [i, lo, hi, j - 1];
            keep.sort_unstable();
            let mut last = usize::MAX;
            for k in keep {
                if k != last {
                    out.push(seg[k]);
                    last = k;
                }
            }
            i = j;
        }
    } else {
        let mut last = (i64::MIN, i64::MIN);
        let n = seg.len();
        for (k, &p) in seg.iter().enumerate() {
            let px = (col(p.0), row(p.1));
            if px != last || k == n - 1 {
                out.push(p);
                last = px;
            }
        }
    }
    *seg = out;
}

/// Splits a polyline, given by the backend pixels its points are drawn at, into pieces
/// (index ranges; neighbours share their end point) none of which turns by more than 90° at
/// a vertex. A single point or a line without sharp turns is one piece.
///
/// Why: plotters' bitmap backend fills a stroke wider than one pixel as one polygon offset by
/// half the width d on each side of the line. At a vertex with interior angle θ the two
/// offset edges on the inner side meet d / sin(θ/2) away from it (plotters bevels only the
/// outer side), so a near reversal — which the per-column thinning of `thin_path` makes of
/// every noisy line: first, min, max, last point of a column — shot a thin spike hundreds of
/// pixels out of the panel in the PNG (the SVG, stroked by the browser, was fine). With turns
/// of at most 90° every join stays within √2·d of its vertex; the SVG is split the same way,
/// so both formats draw the same picture.
pub(super) fn split_sharp_turns(px: &[(i32, i32)]) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = 0;
    // Index of the last point at a new pixel, and the direction that reached it.
    let mut last = 0;
    let mut dir: Option<(i64, i64)> = None;
    for i in 1..px.len() {
        if px[i] == px[last] {
            continue;
        }
        let d = (
            i64::from(px[i].0 - px[last].0),
            i64::from(px[i].1 - px[last].1),
        );
        if let Some(p) = dir {
            if p.0 * d.0 + p.1 * d.1 < 0 {
                out.push(start..last + 1);
                start = last;
            }
        }
        dir = Some(d);
        last = i;
    }
    out.push(start..px.len());
    out
}

/// Drops points that land on an already used pixel.
pub(super) fn thin_points(
    pts: &mut Vec<(f64, f64)>,
    x: (f64, f64),
    y: (f64, f64),
    ty: &dyn Fn(f64) -> f64,
    pw: f64,
    ph: f64,
) {
    if pts.len() <= 2000 {
        return;
    }
    let mut seen = HashSet::new();
    pts.retain(|&(px, py)| {
        let c = ((px - x.0) / (x.1 - x.0) * pw).floor() as i64;
        let r = ((ty(py) - y.0) / (y.1 - y.0) * ph).floor() as i64;
        seen.insert((c, r))
    });
}

/// Rectangles (u0, v0, u1, v1) in plot-normalised coordinates (\[0,1\]², v up) covered by data.
pub(super) fn obstacles(
    prepared: &[Prepared],
    vlines: &[&(f64, String)],
    hlines: &[&(f64, String)],
    x: (f64, f64),
    y: (f64, f64),
    ty: &dyn Fn(f64) -> f64,
) -> Vec<(f64, f64, f64, f64)> {
    let u = |v: f64| (v - x.0) / (x.1 - x.0);
    let w = |v: f64| (ty(v) - y.0) / (y.1 - y.0);
    let mut out = Vec::new();
    for p in prepared {
        match &p.geom {
            Geom::Path { segs, .. } => {
                for seg in segs {
                    for (k, &(px, py)) in seg.iter().enumerate() {
                        let (a, b) = (u(px), w(py));
                        out.push((a, b, a, b));
                        if let Some(&(qx, qy)) = seg.get(k + 1) {
                            // Sample long segments so a line crossing a corner counts.
                            let (c, d) = (u(qx), w(qy));
                            let len = (c - a).hypot(d - b);
                            let steps = ((len / 0.02).ceil() as usize).min(50);
                            for s in 1..steps {
                                let t = s as f64 / steps as f64;
                                let (e, f) = (a + t * (c - a), b + t * (d - b));
                                out.push((e, f, e, f));
                            }
                        }
                    }
                }
            }
            Geom::Points(pts) => {
                out.extend(pts.iter().map(|&(px, py)| {
                    let (a, b) = (u(px), w(py));
                    (a, b, a, b)
                }));
            }
            Geom::Bars { bars, width } => {
                // Bars stand on zero, or on the bottom of a log axis (where ty(0) = -inf).
                let base = if ty(0.0).is_finite() { w(0.0) } else { 0.0 };
                for &(cx, h) in bars {
                    let (a0, a1) = (u(cx - 0.5 * width), u(cx + 0.5 * width));
                    let top = w(h);
                    out.push((a0, base.min(top), a1, top.max(base)));
                }
            }
            Geom::HBars { bars, .. } => {
                for b in bars {
                    let (lo, hi) = b.interval.unwrap_or((b.value, b.value));
                    let (lo, hi) = (lo.min(b.value).min(0.0), hi.max(b.value).max(0.0));
                    out.push((u(lo), w(b.row - 0.35), u(hi), w(b.row + 0.35)));
                }
            }
        }
    }
    for (vx, _) in vlines {
        let a = u(*vx);
        out.push((a, 0.0, a, 1.0));
    }
    for (vy, _) in hlines {
        let b = w(*vy);
        out.push((0.0, b, 1.0, b));
    }
    out
}

pub(super) fn overlaps(o: &(f64, f64, f64, f64), bx: &(f64, f64, f64, f64)) -> bool {
    o.0 <= bx.2 && o.2 >= bx.0 && o.1 <= bx.3 && o.3 >= bx.1
}

/// Thins the long lines and dense point clouds of `prepared` (see [`thin_path`] and
/// [`thin_points`]) for a plot of `pw` × `ph` pixels over `x` × `y` (y transformed by `ty`).
pub(super) fn thin_prepared(
    prepared: &mut [Prepared],
    x: (f64, f64),
    y: (f64, f64),
    ty: &dyn Fn(f64) -> f64,
    pw: f64,
    ph: f64,
) {
    for p in prepared {
        match &mut p.geom {
            Geom::Path { segs, .. } => {
                for seg in segs.iter_mut() {
                    thin_path(seg, x, y, ty, pw, ph);
                }
            }
            Geom::Points(pts) => thin_points(pts, x, y, ty, pw, ph),
            _ => {}
        }
    }
}
