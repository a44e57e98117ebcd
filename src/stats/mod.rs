//! Statistics of Monte Carlo samples: the numbers a robustness study reports.
//!
//! This module owns every statistical computation of `afsmc`, as pure functions on
//! `&[f64]` (no I/O, no printing, no global state):
//!
//! - [`summarize`]: count, mean, sample standard deviation, min/max, the 1/5/25/50/75/95/99 %
//!   quantiles and the Student-t 95 % confidence interval of the mean ([`Summary`]; none for
//!   a single value);
//! - [`quantile_sorted`]: one quantile of sorted data;
//! - [`clopper_pearson`]: the exact confidence interval of a proportion, e.g. the fraction
//!   of plants that diverged or missed a tracking spec ([`Proportion`]);
//! - [`ranks`] and [`spearman`]: rank correlation between a perturbed parameter and a
//!   performance metric, with ties ([`Correlation`]);
//! - [`circular_linear`]: Mardia's circular–linear correlation of an angle (a phase) with a
//!   metric, where a rank correlation would treat the wrap-around as a jump;
//! - [`paired_difference`]: paired comparison of two controllers on the same plants
//!   ([`PairedDiff`]);
//! - [`ecdf`] and [`histogram`]: data for figures ([`Histogram`]);
//! - [`sobol::sobol_indices`]: first-order and total Sobol indices of a Saltelli design
//!   with percentile-bootstrap intervals.
//! - [`replicates`]: plants run several times with independent measurement noise: the
//!   variance split between parameters and noise, and intervals that count a plant, not a
//!   run, as the independent unit.
//! - [`subset`]: subset simulation of a rare failure probability (Au & Beck 2001) over a
//!   batched limit-state function.
//!
//! # Conventions
//!
//! - **Quantiles** are Hyndman–Fan type 7 (the default of numpy, R and Excel's
//!   `PERCENTILE.INC`): for sorted `x[0..n]` and `p` in `[0, 1]`, with `h = (n − 1)·p`,
//!   `Q(p) = x[⌊h⌋] + (h − ⌊h⌋)·(x[⌊h⌋+1] − x[⌊h⌋])`.
//! - **Standard deviations** are sample standard deviations (divisor `n − 1`), computed
//!   with a corrected two-pass algorithm on data scaled by an exact power of two, so that
//!   values up to `f64::MAX` neither overflow in intermediate sums nor lose precision to
//!   cancellation.
//! - **Non-finite input is rejected, never propagated.** The caller is expected to filter
//!   diverged samples before calling, but every function here checks: any NaN or ±∞ in
//!   the input makes it return `None` (there is no silent skipping, so a diverged sample
//!   cannot hide). Likewise a result that would not be a finite `f64` (overflow of the
//!   standard deviation of values near `±f64::MAX`) gives `None`. No function panics on
//!   any input and none returns NaN.

mod circular;
mod descriptive;
mod paired;
mod proportion;
mod rank;
// Replicated runs: the variance split, clustered intervals.
pub mod replicates;
// Sobol indices and their bootstrap intervals.
pub mod sobol;
// Subset simulation (rare failure probabilities).
pub mod subset;
pub mod verdict;

pub use circular::circular_linear;
pub use descriptive::{
    ecdf, histogram, quantile_sorted, summarize, Histogram, Summary, NO_INTERVAL_N1,
};
pub use paired::{paired_difference, PairedDiff};
pub use proportion::{clopper_pearson, Proportion};
pub use rank::{ranks, spearman, spearman_ranked, Correlation};

use statrs::distribution::{ContinuousCDF, StudentsT};

/// True when every value is finite (neither NaN nor ±∞).
fn all_finite(xs: &[f64]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

/// Mean and sample standard deviation (divisor `n − 1`; 0 for `n = 1`) of finite data.
///
/// `None` for empty input or when a result is not finite. The data are divided by an exact
/// power of two (`2^e ≤ max |x|`) so that sums cannot overflow; the mean is then corrected
/// by the mean of the residuals (corrected two-pass algorithm). Constant data give their
/// value and 0 exactly.
fn mean_sd(xs: &[f64]) -> Option<(f64, f64)> {
    let first = *xs.first()?;
    if !all_finite(xs) {
        return None;
    }
    if xs.iter().all(|&x| x == first) {
        return Some((first, 0.0));
    }
    let n = xs.len() as f64;
    let amax = xs.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    // 2^e with e the binary exponent of amax (amax > 1 is a normal number): exact scaling.
    let scale = if amax > 1.0 {
        f64::from_bits(amax.to_bits() & 0x7ff0_0000_0000_0000)
    } else {
        1.0
    };
    let mean0 = xs.iter().map(|x| x / scale).sum::<f64>() / n;
    let (s1, s2) = xs.iter().fold((0.0, 0.0), |(s1, s2), x| {
        let d = x / scale - mean0;
        (s1 + d, s2 + d * d)
    });
    let mean = (mean0 + s1 / n) * scale;
    let m2 = (s2 - s1 * s1 / n).max(0.0);
    let sd = (m2 / (n - 1.0)).sqrt() * scale;
    (mean.is_finite() && sd.is_finite()).then_some((mean, sd))
}

/// Quantile `p` of Student's t with `dof` degrees of freedom; `None` if undefined.
pub(crate) fn t_quantile(p: f64, dof: f64) -> Option<f64> {
    if !(p > 0.0 && p < 1.0) {
        return None;
    }
    if dof.is_nan() || dof <= 0.0 {
        return None;
    }
    let t = if dof < T_EXPANSION_FROM {
        StudentsT::new(0.0, 1.0, dof).ok()?.inverse_cdf(p)
    } else {
        t_quantile_expansion(p, dof)
    };
    t.is_finite().then_some(t)
}

/// Degrees of freedom from which [`t_quantile`] takes the Cornish–Fisher expansion:
/// statrs' Student-t quantile drifts there (off by 1.2·10⁻⁴ at 10⁶ degrees of freedom,
/// 0.13 at 10⁷, and no answer at 10⁸: a run of 10⁷ samples got a mean's interval 7 %
/// too narrow), while the expansion's four terms agree with statrs to 5·10⁻¹³ at 10³.
const T_EXPANSION_FROM: f64 = 1000.0;

/// Student's t quantile `p` for `dof` degrees of freedom by its Cornish–Fisher expansion
/// in 1/dof about the normal quantile z (Abramowitz & Stegun 26.7.5), to the 1/dof⁴
/// term: the error is of order 1/dof⁵, below 10⁻¹⁴ for dof ≥ 1000.
pub(crate) fn t_quantile_expansion(p: f64, dof: f64) -> f64 {
    let z = statrs::distribution::Normal::standard().inverse_cdf(p);
    let z2 = z * z;
    let g1 = z * (z2 + 1.0) / 4.0;
    let g2 = z * ((5.0 * z2 + 16.0) * z2 + 3.0) / 96.0;
    let g3 = z * (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) / 384.0;
    let g4 = z * ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) / 92160.0;
    let v = 1.0 / dof;
    z + v * (g1 + v * (g2 + v * (g3 + v * g4)))
}

/// Two-sided p-value `P(|T| ≥ |t|)` for Student's t with `dof` degrees of freedom.
///
/// `t = ±∞` gives 0; NaN `t` or invalid `dof` give `None`.
fn t_two_sided_p(t: f64, dof: f64) -> Option<f64> {
    if t.is_nan() {
        return None;
    }
    let dist = StudentsT::new(0.0, 1.0, dof).ok()?;
    if t.is_infinite() {
        return Some(0.0);
    }
    let p = 2.0 * dist.sf(t.abs());
    p.is_finite().then(|| p.clamp(0.0, 1.0))
}

/// Half-width of the two-sided 95 % Student-t interval for a mean with standard error
/// `se` and `dof` degrees of freedom.
fn t_half_width_95(se: f64, dof: f64) -> Option<f64> {
    if se == 0.0 {
        return Some(0.0);
    }
    let h = t_quantile(0.975, dof)? * se;
    h.is_finite().then_some(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_sd_hand_case_and_edges() {
        // [2,4,4,4,5,5,7,9]: mean 5, squared deviations sum to 32, sd = sqrt(32/7).
        let (m, s) = mean_sd(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
        assert_eq!(m, 5.0);
        assert!((s - (32.0_f64 / 7.0).sqrt()).abs() < 1e-14);
        assert_eq!(mean_sd(&[]), None);
        assert_eq!(mean_sd(&[f64::NAN, 1.0]), None);
        assert_eq!(mean_sd(&[0.1, 0.1, 0.1]), Some((0.1, 0.0)));
        // Large offset: naive sum of squares would cancel catastrophically.
        let (m, s) = mean_sd(&[1e9 + 1.0, 1e9 + 2.0, 1e9 + 3.0]).unwrap();
        assert_eq!(m, 1e9 + 2.0);
        assert!((s - 1.0).abs() < 1e-6);
        // Near f64::MAX: no overflow in the sums.
        let big = f64::MAX / 2.0;
        let (m, s) = mean_sd(&[big, big * 0.5]).unwrap();
        assert!((m / (big * 0.75) - 1.0).abs() < 1e-15);
        assert!((s / (big * 0.5 / 2.0_f64.sqrt()) - 1.0).abs() < 1e-15);
        // sd of ±f64::MAX overflows: None, not ∞.
        assert_eq!(mean_sd(&[f64::MAX, -f64::MAX]), None);
    }

    #[test]
    fn t_helpers_against_closed_forms() {
        // dof 1 (Cauchy): t_0.975 = tan(0.475π); dof 2: t_p = (2p−1)/sqrt(2p(1−p)).
        let t1 = (0.475 * std::f64::consts::PI).tan();
        assert!((t_quantile(0.975, 1.0).unwrap() - t1).abs() < 1e-9);
        let t2 = 0.95 / (2.0_f64 * 0.975 * 0.025).sqrt();
        assert!((t_quantile(0.975, 2.0).unwrap() - t2).abs() < 1e-9);
        // Two-sided p for dof 2: 1 − |t|/sqrt(2 + t²).
        let p = t_two_sided_p(1.5, 2.0).unwrap();
        assert!((p - (1.0 - 1.5 / (2.0_f64 + 2.25).sqrt())).abs() < 1e-12);
        assert_eq!(t_two_sided_p(0.0, 5.0), Some(1.0));
        assert_eq!(t_two_sided_p(f64::INFINITY, 5.0), Some(0.0));
        assert_eq!(t_two_sided_p(1e300, 5.0), Some(0.0));
        assert_eq!(t_two_sided_p(f64::NAN, 5.0), None);
        assert_eq!(t_quantile(0.975, 0.0), None);
        assert_eq!(t_quantile(0.975, f64::NAN), None);
    }

    #[test]
    fn t_quantiles_of_large_runs_against_the_t_cdf_and_the_normal_limit() {
        // Where statrs' quantile still holds, the expansion is it.
        for p in [0.9, 0.975, 0.995] {
            let q = StudentsT::new(0.0, 1.0, T_EXPANSION_FROM)
                .unwrap()
                .inverse_cdf(p);
            assert!(
                (t_quantile_expansion(p, T_EXPANSION_FROM) - q).abs() < 1e-11,
                "{p}"
            );
        }
        // Beyond: the t CDF gives p back, and the quantiles fall
        // to the normal one, z + (z³ + z)/(4·dof) to first order.
        let z = 1.959_963_984_540_054;
        let mut last = f64::INFINITY;
        for dof in [1e4, 1e5, 1e6, 1e7, 1e8] {
            let t = t_quantile(0.975, dof).unwrap();
            let cdf = StudentsT::new(0.0, 1.0, dof).unwrap().cdf(t);
            // (statrs' CDF holds to about 4·10⁻¹⁰ at 10⁷ degrees of freedom; its quantile
            // was 0.13 off.)
            assert!((cdf - 0.975).abs() < 1e-8, "{dof}: P(T ≤ {t}) = {cdf}");
            let first = z + (z * z * z + z) / (4.0 * dof);
            assert!(
                (t - first).abs() < 5.0 / (dof * dof),
                "{dof}: {t} vs {first}"
            );
            assert!(t < last && t > z);
            last = t;
        }
    }
}
