//! Sobol sensitivity indices from a Saltelli design, with bootstrap confidence intervals.
//!
//! Inputs are the outputs of the design's matrices, row `k` of each from base row `k`:
//! `f_A[k]`, `f_B[k]` and `f_AB[i][k]` (`A` with column `i` from `B`). With
//! `V = Var(f_A ∪ f_B)` (divisor `2N`) and outputs centred by the mean of `f_A ∪ f_B`:
//!
//! - first order, Saltelli et al. (2010, Comput. Phys. Commun. 181, eq. (b) of Table 2):
//!   `S_i = (1/N) Σ_k f_B[k] (f_AB[i][k] − f_A[k]) / V`;
//! - total, Jansen (1999): `ST_i = (1/2N) Σ_k (f_A[k] − f_AB[i][k])² / V`.
//!
//! Centring changes neither estimator's expectation (`E[f_AB − f_A] = 0`, and the total
//! estimator is shift-invariant) but removes the noise a large mean adds to `S_i`.
//! First-order estimates can come out negative (estimation noise around a small index);
//! they are returned as computed, never clipped.
//!
//! **Intervals** are percentile bootstrap intervals: `resamples` times, `N` base rows are
//! drawn with replacement (every matrix's row `k` travels together) and every statistic is
//! recomputed; the interval is the `(1 ± level)/2` quantiles of the resampled values. The
//! draws come from a `StdRng` seeded by the caller's seed, so the intervals are
//! reproducible. They treat the base rows as independent, which a scrambled Sobol design
//! only approximately is (its errors are usually smaller): they are conservative there.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use super::quantile_sorted;

/// A percentile bootstrap interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }
    pub fn width(&self) -> f64 {
        self.hi - self.lo
    }
}

/// The indices of one input.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SobolIndex {
    /// First-order index `S_i` (may be negative: noise around a small value).
    pub first: f64,
    pub first_ci: Interval,
    /// Total index `ST_i`.
    pub total: f64,
    pub total_ci: Interval,
}

/// Every index of a design, with the variance they are shares of.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SobolIndices {
    /// Base rows used (N).
    pub n: usize,
    /// Mean and variance of the output over `A ∪ B`.
    pub mean: f64,
    pub variance: f64,
    /// One per input, in the order of `f_AB`.
    pub indices: Vec<SobolIndex>,
    /// `Σ S_i` and the interaction share `1 − Σ S_i`, with their intervals.
    pub sum_first: f64,
    pub sum_first_ci: Interval,
    pub interaction: f64,
    pub interaction_ci: Interval,
    /// Confidence level of the intervals and the number of bootstrap resamples.
    pub level: f64,
    pub resamples: usize,
}

/// Point estimates on the base rows `rows` (a bootstrap draw, or `0..N`):
/// `(mean, V, S, ST)`, `None` when the variance is zero.
fn estimate(
    fa: &[f64],
    fb: &[f64],
    fab: &[Vec<f64>],
    rows: &[usize],
) -> Option<(f64, f64, Vec<f64>, Vec<f64>)> {
    let n = rows.len() as f64;
    let mean = rows.iter().map(|&k| fa[k] + fb[k]).sum::<f64>() / (2.0 * n);
    let var = rows
        .iter()
        .map(|&k| (fa[k] - mean).powi(2) + (fb[k] - mean).powi(2))
        .sum::<f64>()
        / (2.0 * n);
    if !(var > 0.0 && var.is_finite()) {
        return None;
    }
    let mut s = Vec::with_capacity(fab.len());
    let mut st = Vec::with_capacity(fab.len());
    for f in fab {
        let (mut a, mut b) = (0.0, 0.0);
        for &k in rows {
            let d = f[k] - fa[k];
            a += (fb[k] - mean) * d;
            b += d * d;
        }
        s.push(a / n / var);
        st.push(b / (2.0 * n) / var);
    }
    Some((mean, var, s, st))
}

/// Sobol indices of the design outputs with `level` percentile-bootstrap intervals from
/// `resamples` resamples seeded by `seed`. `None` when the inputs are inconsistent (lengths
/// differ, fewer than two base rows, no input, no resample, `level` outside (0, 1)), any
/// value is not finite, or the output does not vary.
pub fn sobol_indices(
    fa: &[f64],
    fb: &[f64],
    fab: &[Vec<f64>],
    resamples: usize,
    level: f64,
    seed: u64,
) -> Option<SobolIndices> {
    let n = fa.len();
    if n < 2
        || fb.len() != n
        || fab.is_empty()
        || fab.iter().any(|f| f.len() != n)
        || resamples == 0
        || !(level > 0.0 && level < 1.0)
    {
        return None;
    }
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !finite(fa) || !finite(fb) || !fab.iter().all(|f| finite(f)) {
        return None;
    }
    let all: Vec<usize> = (0..n).collect();
    let (mean, variance, s, st) = estimate(fa, fb, fab, &all)?;
    let d = fab.len();
    // Resampled values: per input S and ST, then ΣS.
    let mut boot_s = vec![Vec::with_capacity(resamples); d];
    let mut boot_st = vec![Vec::with_capacity(resamples); d];
    let mut boot_sum = Vec::with_capacity(resamples);
    let mut rng = StdRng::seed_from_u64(seed);
    let mut rows = vec![0usize; n];
    for _ in 0..resamples {
        for r in rows.iter_mut() {
            *r = rng.random_range(0..n);
        }
        // A resample whose output happens to be constant has no indices; it is skipped
        // (only possible for tiny N).
        if let Some((_, _, bs, bst)) = estimate(fa, fb, fab, &rows) {
            boot_sum.push(bs.iter().sum::<f64>());
            for i in 0..d {
                boot_s[i].push(bs[i]);
                boot_st[i].push(bst[i]);
            }
        }
    }
    let interval = |mut v: Vec<f64>| -> Option<Interval> {
        v.sort_by(f64::total_cmp);
        Some(Interval {
            lo: quantile_sorted(&v, (1.0 - level) / 2.0)?,
            hi: quantile_sorted(&v, (1.0 + level) / 2.0)?,
        })
    };
    let mut indices = Vec::with_capacity(d);
    for i in 0..d {
        indices.push(SobolIndex {
            first: s[i],
            first_ci: interval(std::mem::take(&mut boot_s[i]))?,
            total: st[i],
            total_ci: interval(std::mem::take(&mut boot_st[i]))?,
        });
    }
    let sum_first: f64 = s.iter().sum();
    let sum_first_ci = interval(boot_sum)?;
    Some(SobolIndices {
        n,
        mean,
        variance,
        indices,
        sum_first,
        sum_first_ci,
        interaction: 1.0 - sum_first,
        interaction_ci: Interval {
            lo: 1.0 - sum_first_ci.hi,
            hi: 1.0 - sum_first_ci.lo,
        },
        level,
        resamples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::sobol::Sobol;
    use std::f64::consts::PI;

    /// Outputs of `f` on a Saltelli design of `n` base rows over `d` inputs, each input
    /// `lo + (hi − lo)·u` of a scrambled Sobol coordinate.
    fn design(
        f: &dyn Fn(&[f64]) -> f64,
        d: usize,
        n: usize,
        range: (f64, f64),
        seed: u64,
    ) -> (Vec<f64>, Vec<f64>, Vec<Vec<f64>>) {
        let seq = Sobol::scrambled(2 * d, seed).unwrap();
        let x = |k: usize, j: usize| range.0 + (range.1 - range.0) * seq.unit(k as u32, j);
        let (mut fa, mut fb, mut fab) = (vec![], vec![], vec![vec![]; d]);
        for k in 0..n {
            let a: Vec<f64> = (0..d).map(|j| x(k, j)).collect();
            let b: Vec<f64> = (0..d).map(|j| x(k, d + j)).collect();
            fa.push(f(&a));
            fb.push(f(&b));
            for (i, out) in fab.iter_mut().enumerate() {
                let mut ab = a.clone();
                ab[i] = b[i];
                out.push(f(&ab));
            }
        }
        (fa, fb, fab)
    }

    fn ishigami(x: &[f64]) -> f64 {
        x[0].sin() + 7.0 * x[1].sin().powi(2) + 0.1 * x[2].powi(4) * x[0].sin()
    }

    /// Ishigami (a = 7, b = 0.1): S = (0.3139, 0.4424, 0), ST = (0.5576, 0.4424, 0.2437).
    #[test]
    fn ishigami_indices_lie_in_their_intervals_and_intervals_shrink_as_one_over_root_n() {
        let s_true = [0.3139, 0.4424, 0.0];
        let st_true = [0.5576, 0.4424, 0.2437];
        let run = |n: usize| {
            let (fa, fb, fab) = design(&ishigami, 3, n, (-PI, PI), 11);
            sobol_indices(&fa, &fb, &fab, 1000, 0.95, 5).expect("indices")
        };
        let big = run(1 << 13);
        for i in 0..3 {
            let ix = &big.indices[i];
            assert!(
                ix.first_ci.contains(s_true[i]),
                "S{} = {} CI {:?}",
                i + 1,
                ix.first,
                ix.first_ci
            );
            assert!(
                ix.total_ci.contains(st_true[i]),
                "ST{} = {} CI {:?}",
                i + 1,
                ix.total,
                ix.total_ci
            );
            assert!(
                (ix.first - s_true[i]).abs() < 0.03,
                "S{} = {}",
                i + 1,
                ix.first
            );
            assert!(
                (ix.total - st_true[i]).abs() < 0.03,
                "ST{} = {}",
                i + 1,
                ix.total
            );
            assert!(ix.first_ci.lo <= ix.first && ix.first <= ix.first_ci.hi);
        }
        // Variance of Ishigami: a²/8 + b π⁴/5 + b² π⁸/18 + 1/2 = 13.8446.
        assert!((big.variance - 13.8446).abs() < 0.3, "V = {}", big.variance);
        assert!(
            (big.sum_first - 0.7563).abs() < 0.04,
            "ΣS = {}",
            big.sum_first
        );
        assert!(big.interaction_ci.contains(1.0 - 0.7563));
        // N/4 rows: intervals about twice as wide (1/√N).
        let small = run(1 << 11);
        for i in 0..3 {
            for (w_small, w_big) in [
                (
                    small.indices[i].first_ci.width(),
                    big.indices[i].first_ci.width(),
                ),
                (
                    small.indices[i].total_ci.width(),
                    big.indices[i].total_ci.width(),
                ),
            ] {
                let ratio = w_small / w_big;
                assert!(
                    (1.5..2.7).contains(&ratio),
                    "input {i}: width ratio {ratio}"
                );
            }
        }
    }

    /// A linear model Σ c_i x_i: S_i = ST_i = c_i² Var(x_i) / Σ_j c_j² Var(x_j).
    #[test]
    fn linear_model_matches_the_closed_form() {
        let c = [1.0, 2.0, 0.5, 0.0];
        let f = |x: &[f64]| x.iter().zip(&c).map(|(x, c)| c * x).sum::<f64>();
        let (fa, fb, fab) = design(&f, 4, 4096, (0.0, 1.0), 3);
        let r = sobol_indices(&fa, &fb, &fab, 600, 0.95, 1).unwrap();
        let total: f64 = c.iter().map(|c| c * c).sum();
        for (i, ix) in r.indices.iter().enumerate() {
            let want = c[i] * c[i] / total;
            assert!(
                (ix.first - want).abs() < 0.01,
                "S{i} = {} vs {want}",
                ix.first
            );
            assert!(
                (ix.total - want).abs() < 0.01,
                "ST{i} = {} vs {want}",
                ix.total
            );
            assert!(
                ix.first_ci.contains(want) && ix.total_ci.contains(want),
                "{ix:?}"
            );
        }
        // The unused input: ST exactly 0 (f_AB = f_A), S exactly 0 too.
        assert_eq!(r.indices[3].total, 0.0);
        assert_eq!(r.indices[3].total_ci, Interval { lo: 0.0, hi: 0.0 });
        // Additive: no interaction.
        assert!(r.interaction.abs() < 0.02 && r.interaction_ci.contains(0.0));
        assert!((r.variance - total / 12.0).abs() < 0.01 * total);
    }

    #[test]
    fn deterministic_and_rejects_bad_input() {
        let f = |x: &[f64]| x[0] + x[1] * x[1];
        let (fa, fb, fab) = design(&f, 2, 64, (0.0, 1.0), 9);
        let a = sobol_indices(&fa, &fb, &fab, 500, 0.95, 4).unwrap();
        assert_eq!(a, sobol_indices(&fa, &fb, &fab, 500, 0.95, 4).unwrap());
        assert_ne!(a, sobol_indices(&fa, &fb, &fab, 500, 0.95, 5).unwrap());
        assert_eq!((a.n, a.resamples, a.level), (64, 500, 0.95));
        let mut bad = fa.clone();
        bad[3] = f64::NAN;
        assert!(sobol_indices(&bad, &fb, &fab, 500, 0.95, 4).is_none());
        assert!(sobol_indices(&fa[..10], &fb, &fab, 500, 0.95, 4).is_none());
        assert!(sobol_indices(&fa[..1], &fb[..1], &[vec![1.0]], 500, 0.95, 4).is_none());
        assert!(sobol_indices(&fa, &fb, &[], 500, 0.95, 4).is_none());
        assert!(sobol_indices(&fa, &fb, &fab, 0, 0.95, 4).is_none());
        assert!(sobol_indices(&fa, &fb, &fab, 500, 1.0, 4).is_none());
        // A constant output has no variance to share.
        let k = vec![2.0; 64];
        assert!(sobol_indices(&k, &k, &[k.clone(), k.clone()], 500, 0.95, 4).is_none());
    }

    /// A negative first-order estimate is returned as computed (here: a pure interaction
    /// x1·x2 on centred inputs, where S_1 = S_2 = 0 and the estimates scatter around 0),
    /// equal to the estimator written out by hand.
    #[test]
    fn negative_first_order_estimates_are_not_clipped() {
        let f = |x: &[f64]| x[0] * x[1];
        let mut negatives = 0;
        for seed in 0..16 {
            let (fa, fb, fab) = design(&f, 2, 256, (-1.0, 1.0), seed);
            let r = sobol_indices(&fa, &fb, &fab, 500, 0.95, seed).unwrap();
            let n = fa.len() as f64;
            let mean = fa.iter().chain(&fb).sum::<f64>() / (2.0 * n);
            let var = fa
                .iter()
                .chain(&fb)
                .map(|y| (y - mean).powi(2))
                .sum::<f64>()
                / (2.0 * n);
            for (i, ix) in r.indices.iter().enumerate() {
                let s: f64 = (0..fa.len())
                    .map(|k| (fb[k] - mean) * (fab[i][k] - fa[k]))
                    .sum::<f64>()
                    / n
                    / var;
                assert!((ix.first - s).abs() < 1e-12, "{} vs {s}", ix.first);
                assert!(ix.first.abs() < 0.2, "{ix:?}");
                negatives += (ix.first < 0.0) as usize;
            }
            assert!((r.sum_first - r.indices.iter().map(|i| i.first).sum::<f64>()).abs() < 1e-15);
            assert!((r.interaction - (1.0 - r.sum_first)).abs() < 1e-15);
        }
        assert!(negatives > 0);
    }
}
