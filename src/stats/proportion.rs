//! Exact (Clopper–Pearson) confidence interval of a binomial proportion.

use statrs::function::beta::checked_beta_reg;

/// A proportion `k/n` with its confidence interval `[lo, hi]`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Proportion {
    /// Number of successes (e.g. plants that met the spec).
    pub k: u64,
    /// Number of trials.
    pub n: u64,
    /// Point estimate `k/n`.
    pub p_hat: f64,
    /// Lower confidence bound (0 when `k = 0`).
    pub lo: f64,
    /// Upper confidence bound (1 when `k = n`).
    pub hi: f64,
}

/// Clopper–Pearson ("exact") two-sided interval for `k` successes in `n` trials at the
/// given `confidence` (e.g. 0.95): with `α = 1 − confidence`,
/// `lo = B⁻¹(α/2; k, n − k + 1)` and `hi = B⁻¹(1 − α/2; k + 1, n − k)`, where `B⁻¹` is the
/// Beta quantile; `lo = 0` when `k = 0` and `hi = 1` when `k = n`. The interval is
/// conservative: its coverage is at least `confidence` for every true proportion.
///
/// `None` when `n = 0`, `k > n`, or `confidence` is not strictly inside `(0, 1)`.
pub fn clopper_pearson(k: u64, n: u64, confidence: f64) -> Option<Proportion> {
    if n == 0 || k > n {
        return None;
    }
    let (lo, hi) = clopper_pearson_real(k as f64, n as f64, confidence)?;
    Some(Proportion {
        k,
        n,
        p_hat: k as f64 / n as f64,
        lo,
        hi,
    })
}

/// The Clopper–Pearson bounds of [`clopper_pearson`] for a real-valued count `k` in a
/// real-valued `n` (an effective sample size, as the Korn–Graubard interval of clustered
/// runs uses); `k = 0` and `k = n` have the closed ends. `None` unless `0 ≤ k ≤ n`, `n > 0`
/// and `confidence` is strictly inside `(0, 1)`.
pub(crate) fn clopper_pearson_real(kf: f64, nf: f64, confidence: f64) -> Option<(f64, f64)> {
    if !(nf > 0.0 && kf >= 0.0 && kf <= nf && confidence > 0.0 && confidence < 1.0) {
        return None;
    }
    let half_alpha = (1.0 - confidence) / 2.0;
    // k = 0 and k = n have closed forms: I_x(1, n) = 1 − (1 − x)ⁿ and I_x(n, 1) = xⁿ, so
    // hi = 1 − (α/2)^(1/n) and lo = (α/2)^(1/n), exact where I_x's own precision (a few
    // 10⁻⁹ relative at n = 10⁷) is not.
    let root = (half_alpha.ln() / nf).exp_m1();
    let lo = if kf == 0.0 {
        0.0
    } else if kf == nf {
        1.0 + root
    } else {
        beta_quantile(kf, nf - kf + 1.0, half_alpha)?
    };
    // Solved for directly (not as 1 − a quantile near 1, which would keep only the
    // absolute precision of a number near 1 for a bound near 0).
    let hi = if kf == nf {
        1.0
    } else if kf == 0.0 {
        -root
    } else {
        beta_quantile(kf + 1.0, nf - kf, 1.0 - half_alpha)?
    };
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    Some((lo.clamp(0.0, 1.0), hi.clamp(0.0, 1.0)))
}

/// The `q` quantile of Beta(a, b): the `x` in [0, 1] where the regularized incomplete beta
/// function `I_x(a, b)` reaches `q`, by bisection on `I_x` down to adjacent floats (about 60
/// to 80 evaluations for a bound between 10⁻¹⁰ and 1). statrs' own Beta quantile did not
/// return for Beta(10⁷, 1), the upper bound of a run of 10⁷ plants without a failure; its
/// `I_x` is fast and accurate there.
fn beta_quantile(a: f64, b: f64, q: f64) -> Option<f64> {
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    // Each halving either shrinks the bracket or ends it; the bracket of [0, 1] reaches
    // adjacent floats in at most about 1100 of them (at the subnormals).
    for _ in 0..1200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if checked_beta_reg(a, b, mid).ok()? < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ln C(n, i) by an explicit sum of logs (independent of statrs).
    fn ln_choose(n: u64, i: u64) -> f64 {
        (1..=i).map(|j| ((n - i + j) as f64 / j as f64).ln()).sum()
    }

    /// Binomial CDF P(X ≤ k) for X ~ Bin(n, p), by summing the pmf.
    fn binom_cdf(k: u64, n: u64, p: f64) -> f64 {
        (0..=k)
            .map(|i| (ln_choose(n, i) + i as f64 * p.ln() + (n - i) as f64 * (1.0 - p).ln()).exp())
            .sum()
    }

    /// Root of a decreasing function of p on (0, 1) by bisection.
    fn bisect_decreasing(f: impl Fn(f64) -> f64) -> f64 {
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// Reference Clopper–Pearson bounds from the binomial tails (the definition):
    /// hi solves P(X ≤ k; hi) = α/2, lo solves P(X ≥ k; lo) = α/2.
    fn reference(k: u64, n: u64, conf: f64) -> (f64, f64) {
        let a2 = (1.0 - conf) / 2.0;
        let lo = if k == 0 {
            0.0
        } else {
            // P(X ≥ k; p) = 1 − P(X ≤ k−1; p) increases in p, so α/2 − P(X ≥ k; p) decreases.
            bisect_decreasing(|p| a2 - (1.0 - binom_cdf(k - 1, n, p)))
        };
        let hi = if k == n {
            1.0
        } else {
            bisect_decreasing(|p| binom_cdf(k, n, p) - a2)
        };
        (lo, hi)
    }

    #[test]
    fn against_tabulated_and_binomial_tails() {
        // Tabulated 95 % intervals (checked against the binomial-tail bisection below; an
        // mpmath computation gives (3, 1000) → [0.00061910, 0.0087420], so the last digits
        // of the brief's [0.00061890, 0.0087417] are slightly off but within 1e-4).
        let table = [
            (0, 10, 0.0, 0.308_50),
            (5, 10, 0.187_09, 0.812_91),
            (1, 20, 0.001_265_0, 0.248_73),
            (10, 10, 0.691_50, 1.0),
            (3, 1000, 0.000_619_10, 0.008_742_0),
        ];
        for (k, n, lo, hi) in table {
            let p = clopper_pearson(k, n, 0.95).unwrap();
            let (rlo, rhi) = reference(k, n, 0.95);
            assert!(
                (p.lo - lo).abs() < 1e-4 && (p.hi - hi).abs() < 1e-4,
                "{k}/{n}: {p:?}"
            );
            assert!((p.lo - rlo).abs() < 1e-8, "{k}/{n}: lo {} vs {rlo}", p.lo);
            assert!((p.hi - rhi).abs() < 1e-8, "{k}/{n}: hi {} vs {rhi}", p.hi);
            assert_eq!(p.p_hat, k as f64 / n as f64);
        }
        let p = clopper_pearson(0, 10, 0.95).unwrap();
        assert_eq!(p.lo, 0.0);
        // k = 0: hi = 1 − (α/2)^(1/n) in closed form.
        assert!((p.hi - (1.0 - 0.025_f64.powf(0.1))).abs() < 1e-10);
        assert_eq!(clopper_pearson(10, 10, 0.95).unwrap().hi, 1.0);
        // Another confidence level against the reference.
        let p = clopper_pearson(7, 40, 0.9).unwrap();
        let (rlo, rhi) = reference(7, 40, 0.9);
        assert!((p.lo - rlo).abs() < 1e-8 && (p.hi - rhi).abs() < 1e-8);
    }

    #[test]
    fn invalid_inputs() {
        assert_eq!(clopper_pearson(0, 0, 0.95), None);
        assert_eq!(clopper_pearson(11, 10, 0.95), None);
        for c in [0.0, 1.0, -0.5, 1.5, f64::NAN, f64::INFINITY] {
            assert_eq!(clopper_pearson(1, 10, c), None);
        }
        // Large n stays finite and ordered.
        let p = clopper_pearson(1, 1_000_000, 0.95).unwrap();
        assert!(0.0 < p.lo && p.lo < p.p_hat && p.p_hat < p.hi && p.hi < 1e-5);
    }

    #[test]
    fn large_runs_get_their_bounds_quickly_and_exactly() {
        // 10⁷ and 10⁸ plants without a failure: hi = 1 − (α/2)^(1/n) in closed form.
        for n in [10_000_000u64, 100_000_000] {
            let p = clopper_pearson(0, n, 0.95).unwrap();
            let closed = -(0.025_f64.ln() / n as f64).exp_m1();
            assert!(
                (p.hi / closed - 1.0).abs() < 1e-12,
                "{n}: {} vs {closed}",
                p.hi
            );
            let p = clopper_pearson(n, n, 0.95).unwrap();
            assert!(((1.0 - p.lo) / closed - 1.0).abs() < 1e-8, "{n}: {}", p.lo);
        }
        // A few failures in 10⁷: against the binomial tails.
        for k in [1, 5, 40] {
            let n = 10_000_000;
            let p = clopper_pearson(k, n, 0.95).unwrap();
            let (rlo, rhi) = reference(k, n, 0.95);
            assert!((p.lo / rlo - 1.0).abs() < 1e-6, "{k}: lo {} vs {rlo}", p.lo);
            assert!((p.hi / rhi - 1.0).abs() < 1e-6, "{k}: hi {} vs {rhi}", p.hi);
        }
    }
}
