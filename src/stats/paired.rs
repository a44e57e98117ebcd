//! Paired comparison of two samples measured on the same units (e.g. two controllers on
//! the same perturbed plants).

use super::{all_finite, mean_sd, t_half_width_95, t_two_sided_p};

/// Statistics of the paired differences `d_i = a_i − b_i`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PairedDiff {
    /// Number of pairs.
    pub n: usize,
    /// Mean difference.
    pub mean: f64,
    /// Sample standard deviation of the differences (divisor `n − 1`).
    pub sd: f64,
    /// 95 % Student-t confidence interval of the mean difference (`n − 1` dof).
    pub ci95: [f64; 2],
    /// Two-sided p-value of the paired t-test of "mean difference = 0".
    pub p_value: f64,
    /// Fraction of pairs with `a_i < b_i` (strictly).
    pub frac_first_smaller: f64,
}

/// Paired t statistics of `d_i = a_i − b_i`.
///
/// When all differences are equal (`sd = 0`, where the t statistic is undefined) the result
/// is `sd = 0`, `ci95 = [mean, mean]` and `p_value` = 0 if `mean ≠ 0`, 1 if `mean = 0`.
///
/// `None` when the lengths differ, `n < 2` (a single pair has no variance estimate), any
/// value is NaN or ±∞, or a difference or statistic overflows `f64`.
pub fn paired_difference(a: &[f64], b: &[f64]) -> Option<PairedDiff> {
    let n = a.len();
    if n != b.len() || n < 2 || !all_finite(a) || !all_finite(b) {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let (mean, sd) = mean_sd(&d)?; // also rejects overflowed (infinite) differences
    let frac_first_smaller = a.iter().zip(b).filter(|(x, y)| x < y).count() as f64 / n as f64;
    let nf = n as f64;
    let dof = nf - 1.0;
    let (half, p_value) = if sd == 0.0 {
        (0.0, if mean == 0.0 { 1.0 } else { 0.0 })
    } else {
        let se = sd / nf.sqrt();
        (t_half_width_95(se, dof)?, t_two_sided_p(mean / se, dof)?)
    };
    let ci95 = [mean - half, mean + half];
    if !all_finite(&ci95) {
        return None;
    }
    Some(PairedDiff {
        n,
        mean,
        sd,
        ci95,
        p_value,
        frac_first_smaller,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_case() {
        // a = [10,12,9,11], b = [8,11,10,8] → d = [2,1,−1,3], mean 1.25,
        // deviations [.75,−.25,−2.25,1.75], squares sum to 8.75, sd = √(8.75/3) = 1.707825…,
        // se = sd/2, t = 1.25/se = 1.4638501094227998, 3 dof.
        // p: closed form for 3 dof, 1 − (2/π)[t/(√3(1+t²/3)) + atan(t/√3)] = 0.23944259863600304.
        // CI: tabulated t₀.₉₇₅,₃ = 3.182446305284263, half-width = 3.182446305284263·se
        //     = 2.7175308837960168.
        let p = paired_difference(&[10.0, 12.0, 9.0, 11.0], &[8.0, 11.0, 10.0, 8.0]).unwrap();
        assert_eq!(p.n, 4);
        assert!((p.mean - 1.25).abs() < 1e-14);
        let sd = (8.75_f64 / 3.0).sqrt();
        assert!((p.sd - sd).abs() < 1e-14);
        let t = 1.25 / (sd / 2.0);
        let s3 = 3.0_f64.sqrt();
        let p_ref =
            1.0 - 2.0 / std::f64::consts::PI * (t / (s3 * (1.0 + t * t / 3.0)) + (t / s3).atan());
        assert!((p_ref - 0.239_442_598_636_003_04).abs() < 1e-12);
        assert!((p.p_value - p_ref).abs() < 1e-10);
        assert!((p.ci95[0] - (1.25 - 2.717_530_883_796_017)).abs() < 1e-9);
        assert!((p.ci95[1] - (1.25 + 2.717_530_883_796_017)).abs() < 1e-9);
        assert_eq!(p.frac_first_smaller, 0.25);
    }

    #[test]
    fn constant_differences_have_no_nan() {
        let b = [1.0, 2.5, -3.0];
        let a: Vec<f64> = b.iter().map(|x| x + 0.1).collect();
        let p = paired_difference(&a, &b).unwrap();
        assert_eq!((p.sd, p.p_value, p.frac_first_smaller), (0.0, 0.0, 0.0));
        assert_eq!(p.ci95, [p.mean, p.mean]);
        let p = paired_difference(&b, &b).unwrap();
        assert_eq!(
            (p.mean, p.sd, p.p_value, p.ci95),
            (0.0, 0.0, 1.0, [0.0, 0.0])
        );
        let p = paired_difference(&[1.0, 2.0], &[3.0, 4.0]).unwrap();
        assert_eq!((p.mean, p.p_value, p.frac_first_smaller), (-2.0, 0.0, 1.0));
    }

    #[test]
    fn invalid_inputs() {
        assert_eq!(paired_difference(&[], &[]), None);
        assert_eq!(paired_difference(&[1.0], &[2.0]), None);
        assert_eq!(paired_difference(&[1.0, 2.0], &[1.0]), None);
        assert_eq!(paired_difference(&[1.0, f64::NAN], &[1.0, 2.0]), None);
        assert_eq!(
            paired_difference(&[1.0, 2.0], &[f64::NEG_INFINITY, 2.0]),
            None
        );
        // f64::MAX − (−f64::MAX) overflows to ∞: rejected.
        assert_eq!(paired_difference(&[f64::MAX, 0.0], &[-f64::MAX, 0.0]), None);
        // Huge but representable differences.
        let p = paired_difference(&[1e300, -1e300, 3e300], &[0.0, 0.0, 0.0]).unwrap();
        assert!((p.mean / 1e300 - 1.0).abs() < 1e-14);
        assert!(p.sd.is_finite() && p.ci95.iter().all(|v| v.is_finite()));
        assert!((0.0..=1.0).contains(&p.p_value));
    }
}
