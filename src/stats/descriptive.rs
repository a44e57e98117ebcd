//! Descriptive statistics: summary, quantiles, ECDF and histogram.

use super::{all_finite, mean_sd, t_half_width_95};

/// Summary of a sample. Quantiles are Hyndman–Fan type 7 (see the module docs).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Number of values.
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (divisor `n − 1`); 0 when `n = 1`.
    pub sd: f64,
    pub min: f64,
    pub p1: f64,
    pub p5: f64,
    pub p25: f64,
    /// Median.
    pub p50: f64,
    pub p75: f64,
    pub p95: f64,
    pub p99: f64,
    pub max: f64,
    /// 95 % confidence interval of the mean, `mean ± t₀.₉₇₅,ₙ₋₁ · sd/√n` (Student's t with
    /// `n − 1` degrees of freedom); `[mean, mean]` when `sd = 0`. `None` when `n = 1`: one
    /// value has no variance estimate, so no interval exists ([`NO_INTERVAL_N1`] says so).
    pub mean_ci95: Option<[f64; 2]>,
    /// Why `mean_ci95` is absent (`summary.json` carries it beside the null); `None` when
    /// there is an interval.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_ci95_note: Option<&'static str>,
}

/// Why a [`Summary`] of one value has no `mean_ci95` (for reports and `summary.json`).
pub const NO_INTERVAL_N1: &str =
    "n = 1: a single value has no variance estimate, so no confidence interval exists";

/// Summary statistics of `xs`.
///
/// `None` when `xs` is empty, when any value is NaN or ±∞, or when a statistic overflows
/// `f64` (only possible for values near `±f64::MAX`).
pub fn summarize(xs: &[f64]) -> Option<Summary> {
    if xs.is_empty() || !all_finite(xs) {
        return None;
    }
    let n = xs.len();
    let (mean, sd) = mean_sd(xs)?;
    let ci = if n == 1 {
        None
    } else {
        let half = t_half_width_95(sd / (n as f64).sqrt(), (n - 1) as f64)?;
        let ci = [mean - half, mean + half];
        if !all_finite(&ci) {
            return None;
        }
        Some(ci)
    };
    let mut sorted = xs.to_vec();
    sorted.sort_unstable_by(f64::total_cmp);
    let q = |p| quantile_type7(&sorted, p);
    Some(Summary {
        n,
        mean,
        sd,
        min: sorted[0],
        p1: q(0.01),
        p5: q(0.05),
        p25: q(0.25),
        p50: q(0.50),
        p75: q(0.75),
        p95: q(0.95),
        p99: q(0.99),
        max: sorted[n - 1],
        mean_ci95_note: ci.is_none().then_some(NO_INTERVAL_N1),
        mean_ci95: ci,
    })
}

/// Quantile `p ∈ [0, 1]` of ascending-sorted data, Hyndman–Fan type 7 (numpy's default):
/// linear interpolation between the order statistics at `h = (n − 1)·p`.
///
/// `None` when `sorted` is empty, contains NaN or ±∞, is not in ascending order, or when
/// `p` is outside `[0, 1]` (or NaN). The order check costs one pass over the data.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty()
        || !(0.0..=1.0).contains(&p)
        || !all_finite(sorted)
        || !sorted.windows(2).all(|w| w[0] <= w[1])
    {
        return None;
    }
    Some(quantile_type7(sorted, p))
}

/// Type-7 quantile of non-empty, sorted, finite data and `p ∈ [0, 1]` (not rechecked).
fn quantile_type7(sorted: &[f64], p: f64) -> f64 {
    let last = sorted.len() - 1;
    let h = last as f64 * p;
    let lo = (h.floor() as usize).min(last);
    let hi = (lo + 1).min(last);
    lerp(sorted[lo], sorted[hi], h - lo as f64)
}

/// `a + t·(b − a)` for `a ≤ b`, `t ∈ [0, 1]`: exact at both ends, monotone in `t`, and
/// free of overflow when `b − a` exceeds `f64::MAX`.
fn lerp(a: f64, b: f64, t: f64) -> f64 {
    if a == b {
        return a;
    }
    let d = b - a;
    let v = if !d.is_finite() {
        a * (1.0 - t) + b * t
    } else if t <= 0.5 {
        a + d * t
    } else {
        b - d * (1.0 - t)
    };
    v.clamp(a, b)
}

/// Empirical CDF for plotting: one point `(x, F(x))` per distinct value, ascending in `x`,
/// with `F(x)` = fraction of values `≤ x` (so the last point has `F = 1`).
///
/// `Some(vec![])` for empty input; `None` when any value is NaN or ±∞.
pub fn ecdf(xs: &[f64]) -> Option<Vec<(f64, f64)>> {
    if !all_finite(xs) {
        return None;
    }
    let mut sorted = xs.to_vec();
    sorted.sort_unstable_by(f64::total_cmp);
    let n = sorted.len() as f64;
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (i, &x) in sorted.iter().enumerate() {
        let f = (i + 1) as f64 / n;
        match out.last_mut() {
            // `==` also merges −0.0 with 0.0.
            Some(last) if last.0 == x => last.1 = f,
            _ => out.push((x, f)),
        }
    }
    Some(out)
}

/// Histogram with equal-width bins.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Histogram {
    /// Bin edges, ascending; `edges.len() == counts.len() + 1`.
    pub edges: Vec<f64>,
    /// Number of values per bin. Bin `i` is `[edges[i], edges[i+1])`, except the last one,
    /// which also includes its right edge (so the maximum is counted).
    pub counts: Vec<u64>,
}

/// Histogram of `xs` with `bins` equal-width bins spanning `[min, max]`.
///
/// When all values are equal (`min == max`), there is no range to divide: the result is a
/// single bin centred on the value, of half-width `max(0.5, 1e-9·|value|)` (numpy's ±0.5,
/// widened for large values so the edges stay distinct), whatever `bins` is.
///
/// `None` when `xs` is empty, `bins == 0`, or any value is NaN or ±∞.
pub fn histogram(xs: &[f64], bins: usize) -> Option<Histogram> {
    if xs.is_empty() || bins == 0 || !all_finite(xs) {
        return None;
    }
    let (min, max) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
    let edges: Vec<f64> = if min == max {
        let half = 0.5_f64.max(1e-9 * min.abs());
        vec![(min - half).max(-f64::MAX), (min + half).min(f64::MAX)]
    } else {
        (0..=bins)
            .map(|i| lerp(min, max, i as f64 / bins as f64))
            .collect()
    };
    let nbins = edges.len() - 1;
    let mut counts = vec![0_u64; nbins];
    for &x in xs {
        // Index of the last edge ≤ x; the maximum falls into the last bin.
        let i = edges
            .partition_point(|&e| e <= x)
            .saturating_sub(1)
            .min(nbins - 1);
        counts[i] += 1;
    }
    Some(Histogram { edges, counts })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn quantiles_of_one_to_ten() {
        // numpy type 7 on 1..=10: h = 9p, Q = x[⌊h⌋] + frac(h)·1 (spacing 1), so Q(p) = 1 + 9p:
        // p25 → 3.25, p50 → 5.5, p95 → 9.55, p1 → 1.09, p99 → 9.91, p0 → 1, p100 → 10.
        let xs: Vec<f64> = (1..=10).map(f64::from).collect();
        for (p, want) in [
            (0.0, 1.0),
            (0.01, 1.09),
            (0.25, 3.25),
            (0.5, 5.5),
            (0.95, 9.55),
            (0.99, 9.91),
            (1.0, 10.0),
        ] {
            let got = quantile_sorted(&xs, p).unwrap();
            assert!(close(got, want, 1e-12), "p={p}: {got} vs {want}");
        }
    }

    #[test]
    fn quantiles_unsorted_with_duplicates() {
        // [3,1,4,1,5,9,2,6,5,3] sorted = [1,1,2,3,3,4,5,5,6,9], h = 9p:
        // p5:  h=0.45 → 1 + 0.45·(1−1) = 1
        // p25: h=2.25 → 2 + 0.25·(3−2) = 2.25
        // p50: h=4.5  → 3 + 0.5·(4−3)  = 3.5
        // p75: h=6.75 → 5 + 0.75·(5−5) = 5
        // p95: h=8.55 → 6 + 0.55·(9−6) = 7.65
        // p99: h=8.91 → 6 + 0.91·3     = 8.73
        // mean = 39/10 = 3.9; squared deviations sum to 54.9, sd = sqrt(54.9/9) = sqrt(6.1).
        let xs = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0, 5.0, 3.0];
        let s = summarize(&xs).unwrap();
        assert_eq!(s.n, 10);
        assert!(close(s.mean, 3.9, 1e-14));
        assert!(close(s.sd, 2.469_817_807_045_693_8, 1e-14));
        assert_eq!((s.min, s.max), (1.0, 9.0));
        assert!(close(s.p1, 1.0, 1e-14));
        assert!(close(s.p5, 1.0, 1e-14));
        assert!(close(s.p25, 2.25, 1e-14));
        assert!(close(s.p50, 3.5, 1e-14));
        assert!(close(s.p75, 5.0, 1e-14));
        assert!(close(s.p95, 7.65, 1e-14));
        assert!(close(s.p99, 8.73, 1e-14));
        // The unsorted input is rejected by quantile_sorted, not silently misread.
        assert_eq!(quantile_sorted(&xs, 0.5), None);
    }

    #[test]
    fn quantile_sorted_rejects_bad_input() {
        assert_eq!(quantile_sorted(&[], 0.5), None);
        assert_eq!(quantile_sorted(&[1.0, 2.0], -0.1), None);
        assert_eq!(quantile_sorted(&[1.0, 2.0], 1.1), None);
        assert_eq!(quantile_sorted(&[1.0, 2.0], f64::NAN), None);
        assert_eq!(quantile_sorted(&[1.0, f64::NAN], 0.5), None);
        assert_eq!(quantile_sorted(&[f64::NAN], 0.5), None);
        assert_eq!(quantile_sorted(&[1.0, f64::INFINITY], 0.5), None);
        assert_eq!(quantile_sorted(&[7.0], 0.3), Some(7.0));
        // Interpolation across a range wider than f64::MAX does not overflow.
        assert_eq!(quantile_sorted(&[-f64::MAX, f64::MAX], 0.5), Some(0.0));
    }

    #[test]
    fn t_confidence_interval_of_mean() {
        // n = 2, [0, 2]: mean 1, sd = √2, se = 1; t₀.₉₇₅ with 1 dof = tan(0.475π) (Cauchy).
        let s = summarize(&[0.0, 2.0]).unwrap();
        let t1 = (0.475 * std::f64::consts::PI).tan(); // 12.7062047361747
        let ci = s.mean_ci95.unwrap();
        assert!(close(ci[0], 1.0 - t1, 1e-9));
        assert!(close(ci[1], 1.0 + t1, 1e-9));
        // n = 3, [1, 2, 6]: mean 3, squared deviations 4+1+9 = 14, sd = √7, se = √(7/3);
        // t₀.₉₇₅ with 2 dof = (2p−1)/√(2p(1−p)) = 0.95/√0.04875 = 4.302652729749...
        let s = summarize(&[1.0, 2.0, 6.0]).unwrap();
        let half = 0.95 / 0.04875_f64.sqrt() * (7.0_f64 / 3.0).sqrt();
        assert!(close(s.sd, 7.0_f64.sqrt(), 1e-14));
        let ci = s.mean_ci95.unwrap();
        assert!(close(ci[0], 3.0 - half, 1e-9));
        assert!(close(ci[1], 3.0 + half, 1e-9));
        // n = 8, [2,4,4,4,5,5,7,9]: mean 5, sd = √(32/7); tabulated t₀.₉₇₅,₇ = 2.364624251592785,
        // half-width = 2.364624251592785 · √(32/7)/√8 = 1.787487918236211.
        let s = summarize(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
        let ci = s.mean_ci95.unwrap();
        assert!(close(ci[0], 5.0 - 1.787_487_918_236_211, 1e-9));
        assert!(close(ci[1], 5.0 + 1.787_487_918_236_211, 1e-9));
    }

    #[test]
    fn summarize_edge_inputs_never_nan() {
        assert_eq!(summarize(&[]), None);
        assert_eq!(summarize(&[1.0, f64::NAN]), None);
        assert_eq!(summarize(&[f64::INFINITY]), None);
        assert_eq!(summarize(&[f64::NEG_INFINITY, 1.0]), None);

        let one = summarize(&[4.2]).unwrap();
        assert_eq!((one.n, one.mean, one.sd), (1, 4.2, 0.0));
        // One value: no interval exists (not a zero-width one).
        assert_eq!(one.mean_ci95, None);
        assert_eq!(one.mean_ci95_note, Some(NO_INTERVAL_N1));
        assert_eq!(summarize(&[1.0, 2.0]).unwrap().mean_ci95_note, None);
        assert_eq!(
            (one.min, one.p1, one.p50, one.p99, one.max),
            (4.2, 4.2, 4.2, 4.2, 4.2)
        );

        let c = summarize(&[0.1; 7]).unwrap();
        assert_eq!((c.mean, c.sd, c.mean_ci95), (0.1, 0.0, Some([0.1, 0.1])));
        assert_eq!((c.p5, c.p95), (0.1, 0.1));

        // Huge values: mean (1e300 − 1e300 + 5e299)/3 = 5e299/3, no overflow.
        let h = summarize(&[1e300, -1e300, 5e299]).unwrap();
        assert!(close(h.mean / (5e299 / 3.0), 1.0, 1e-14));
        // squared deviations: (1e300 − m)² + (−1e300 − m)² + (5e299 − m)², m = 5e299/3
        let m: f64 = 5.0 / 3.0; // in units of 1e299
        let m2 = (10.0 - m).powi(2) + (-10.0 - m).powi(2) + (5.0 - m).powi(2);
        assert!(close(h.sd / ((m2 / 2.0).sqrt() * 1e299), 1.0, 1e-14));
        assert!(h.mean_ci95.unwrap().iter().all(|v| v.is_finite()));
        assert_eq!((h.min, h.max, h.p50), (-1e300, 1e300, 5e299));

        let cmax = summarize(&[f64::MAX; 3]).unwrap();
        assert_eq!((cmax.mean, cmax.sd), (f64::MAX, 0.0));
        // The sd of ±f64::MAX is not representable: None rather than ∞ or NaN.
        assert_eq!(summarize(&[f64::MAX, -f64::MAX]), None);
    }

    #[test]
    fn ecdf_points() {
        // [3,1,2,2]: F(1) = 1/4, F(2) = 3/4, F(3) = 1.
        assert_eq!(
            ecdf(&[3.0, 1.0, 2.0, 2.0]),
            Some(vec![(1.0, 0.25), (2.0, 0.75), (3.0, 1.0)])
        );
        assert_eq!(ecdf(&[]), Some(vec![]));
        assert_eq!(ecdf(&[5.0; 3]), Some(vec![(5.0, 1.0)]));
        assert_eq!(ecdf(&[1.0, f64::NAN]), None);
    }

    #[test]
    fn histogram_counts_and_edges() {
        // [0,1,2,3,4] in 2 bins: [0,2) holds 0,1; [2,4] holds 2,3,4.
        let h = histogram(&[0.0, 1.0, 2.0, 3.0, 4.0], 2).unwrap();
        assert_eq!(h.edges, vec![0.0, 2.0, 4.0]);
        assert_eq!(h.counts, vec![2, 3]);
        // [0, 0.5, 1] in 4 bins of width 0.25: 0 → bin 0, 0.5 → bin 2, 1 → bin 3 (closed).
        let h = histogram(&[1.0, 0.0, 0.5], 4).unwrap();
        assert_eq!(h.edges, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(h.counts, vec![1, 0, 1, 1]);
        // One value or all equal: a single bin around it.
        let h = histogram(&[5.0; 3], 10).unwrap();
        assert_eq!(h.edges, vec![4.5, 5.5]);
        assert_eq!(h.counts, vec![3]);
        let h = histogram(&[1e300, 1e300], 3).unwrap();
        assert!(h.edges[0] < 1e300 && h.edges[1] > 1e300);
        assert_eq!(h.counts, vec![2]);
        let h = histogram(&[f64::MAX], 3).unwrap();
        assert!(h.edges[0] < h.edges[1] && h.edges.iter().all(|e| e.is_finite()));
        assert_eq!(h.counts, vec![1]);
        // Range wider than f64::MAX.
        let h = histogram(&[-f64::MAX, 0.0, f64::MAX], 2).unwrap();
        assert_eq!(h.edges, vec![-f64::MAX, 0.0, f64::MAX]);
        assert_eq!(h.counts, vec![1, 2]);
        assert_eq!(histogram(&[], 3), None);
        assert_eq!(histogram(&[1.0], 0), None);
        assert_eq!(histogram(&[1.0, f64::NAN], 3), None);
        let total: u64 = histogram(&[0.3, 0.1, 0.7, 0.9, 0.2], 3)
            .unwrap()
            .counts
            .iter()
            .sum();
        assert_eq!(total, 5);
    }
}
