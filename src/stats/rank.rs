//! Ranks and Spearman rank correlation.

use super::{all_finite, t_two_sided_p};

/// A correlation coefficient with its two-sided p-value against "no correlation".
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Correlation {
    /// Correlation coefficient in `[-1, 1]`.
    pub rho: f64,
    /// Two-sided p-value in `[0, 1]`.
    pub p_value: f64,
    /// Number of pairs.
    pub n: usize,
}

/// 1-based ranks of `xs`; tied values all get the average of the ranks they span
/// (e.g. `[10, 20, 10]` → `[1.5, 3, 1.5]`).
///
/// `Some(vec![])` for empty input; `None` when any value is NaN or ±∞.
pub fn ranks(xs: &[f64]) -> Option<Vec<f64>> {
    if !all_finite(xs) {
        return None;
    }
    let mut order: Vec<usize> = (0..xs.len()).collect();
    order.sort_unstable_by(|&i, &j| xs[i].total_cmp(&xs[j]));
    let mut out = vec![0.0; xs.len()];
    let mut start = 0;
    while start < order.len() {
        // `==` rather than total_cmp so that −0.0 and 0.0 tie.
        let v = xs[order[start]];
        let end = start + order[start..].iter().take_while(|&&i| xs[i] == v).count();
        // Positions start+1 ..= end (1-based) share their mean rank.
        let r = (start + 1 + end) as f64 / 2.0;
        for &i in &order[start..end] {
            out[i] = r;
        }
        start = end;
    }
    Some(out)
}

/// Spearman rank correlation of paired samples: the Pearson correlation of the average
/// ranks (exact with ties). The p-value is two-sided, from
/// `t = ρ·√((n − 2)/(1 − ρ²))` with `n − 2` degrees of freedom (the usual large-sample
/// approximation, as in `scipy.stats.spearmanr`); `|ρ| = 1` gives `p = 0`.
///
/// `None` when the lengths differ, `n < 3`, any value is NaN or ±∞, or either input is
/// constant (zero rank variance: the correlation is undefined).
pub fn spearman(x: &[f64], y: &[f64]) -> Option<Correlation> {
    let n = x.len();
    if n != y.len() || n < 3 {
        return None;
    }
    spearman_ranked(&ranks(x)?, &ranks(y)?)
}

/// [`spearman`] of samples already ranked ([`ranks`]): one sample's ranks computed once and
/// paired with many others (a metric against every parameter).
pub fn spearman_ranked(rx: &[f64], ry: &[f64]) -> Option<Correlation> {
    let n = rx.len();
    if n != ry.len() || n < 3 {
        return None;
    }
    let rho = pearson(rx, ry)?;
    let p_value = if rho.abs() == 1.0 {
        0.0
    } else {
        let dof = (n - 2) as f64;
        t_two_sided_p(rho * (dof / (1.0 - rho * rho)).sqrt(), dof)?
    };
    Some(Correlation { rho, p_value, n })
}

/// Pearson correlation of finite, equal-length samples, clamped to `[-1, 1]`;
/// `None` if either has zero variance.
fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (dx, dy) = (a - mx, b - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    if !(sxx > 0.0 && syy > 0.0) {
        return None;
    }
    // sqrt of the product (not a product of square roots) so identical inputs give exactly 1.
    let r = sxy / (sxx * syy).sqrt();
    r.is_finite().then(|| r.clamp(-1.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two-sided p of Student's t with 3 dof, closed form (independent of statrs):
    /// F(t) − ½ = (1/π)·[ t/(√3·(1 + t²/3)) + atan(t/√3) ].
    fn p_t3(t: f64) -> f64 {
        let t = t.abs();
        let s3 = 3.0_f64.sqrt();
        1.0 - 2.0 / std::f64::consts::PI * (t / (s3 * (1.0 + t * t / 3.0)) + (t / s3).atan())
    }

    #[test]
    fn ranks_with_ties() {
        // sorted: 10,10 | 20,20,20 | 30 → ranks 1.5 (positions 1,2), 4 (3,4,5), 6.
        assert_eq!(
            ranks(&[10.0, 20.0, 10.0, 30.0, 20.0, 20.0]),
            Some(vec![1.5, 4.0, 1.5, 6.0, 4.0, 4.0])
        );
        assert_eq!(ranks(&[3.0, 1.0, 2.0]), Some(vec![3.0, 1.0, 2.0]));
        assert_eq!(ranks(&[-0.0, 0.0]), Some(vec![1.5, 1.5]));
        assert_eq!(ranks(&[]), Some(vec![]));
        assert_eq!(ranks(&[1.0, f64::NAN]), None);
    }

    #[test]
    fn spearman_hand_case_with_ties() {
        // x = [1,2,2,3,4] → ranks [1, 2.5, 2.5, 4, 5]
        // y = [2,1,3,3,5] → ranks [2, 1, 3.5, 3.5, 5]
        // both rank means are 3; deviations dx = [−2,−½,−½,1,2], dy = [−1,−2,½,½,2]:
        // Σdx·dy = 2 + 1 − ¼ + ½ + 4 = 7.25, Σdx² = Σdy² = 9.5, ρ = 7.25/9.5 = 29/38.
        // t = ρ·√(3/(1−ρ²)) = 2.045502285989935, 3 dof: p = 0.13333911953180635
        // (closed form p_t3 below; the same value from an mpmath incomplete-beta evaluation).
        let c = spearman(&[1.0, 2.0, 2.0, 3.0, 4.0], &[2.0, 1.0, 3.0, 3.0, 5.0]).unwrap();
        let rho = 29.0 / 38.0;
        assert!((c.rho - rho).abs() < 1e-14);
        assert_eq!(c.n, 5);
        let t = rho * (3.0 / (1.0 - rho * rho)).sqrt();
        assert!((t - 2.045_502_285_989_935).abs() < 1e-12);
        assert!((c.p_value - p_t3(t)).abs() < 1e-10);
        assert!((c.p_value - 0.133_339_119_531_806_35).abs() < 1e-10);
    }

    #[test]
    fn spearman_p_value_two_dof() {
        // n = 4 (2 dof): t²/(2 + t²) = ρ², so the two-sided p = 1 − |t|/√(2+t²) = 1 − |ρ|.
        // x = [1,2,3,4], y = [1,3,2,4]: Σdx·dy = 2.25 − .25 − .25 + 2.25 = 4, Σdx² = 5, ρ = 0.8.
        let c = spearman(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 4.0]).unwrap();
        assert!((c.rho - 0.8).abs() < 1e-14);
        assert!((c.p_value - 0.2).abs() < 1e-10);
        // ρ = 0 → p = 1: dy = [−1, 2, 0, −2, 1] is orthogonal to dx = [−2, −1, 0, 1, 2].
        let c = spearman(&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 5.0, 3.0, 1.0, 4.0]).unwrap();
        assert_eq!(c.rho, 0.0);
        assert!((c.p_value - 1.0).abs() < 1e-12);
    }

    #[test]
    fn spearman_monotone_nonlinear() {
        let x: Vec<f64> = (1..=10).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|v| v.exp()).collect();
        let c = spearman(&x, &y).unwrap();
        assert_eq!((c.rho, c.p_value), (1.0, 0.0));
        let y: Vec<f64> = x.iter().map(|v| -v.powi(3)).collect();
        let c = spearman(&x, &y).unwrap();
        assert_eq!((c.rho, c.p_value), (-1.0, 0.0));
    }

    #[test]
    fn spearman_undefined_cases() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(spearman(&x, &[7.0; 4]), None);
        assert_eq!(spearman(&[7.0; 4], &x), None);
        assert_eq!(spearman(&x, &[1.0, 2.0, 3.0]), None);
        assert_eq!(spearman(&[1.0, 2.0], &[2.0, 1.0]), None);
        assert_eq!(spearman(&[], &[]), None);
        assert_eq!(spearman(&x, &[1.0, f64::NAN, 3.0, 4.0]), None);
        assert_eq!(spearman(&x, &[1.0, f64::INFINITY, 3.0, 4.0]), None);
        // Huge values are fine: only their order matters.
        let c = spearman(&x, &[1e300, -1e300, f64::MAX, 0.0]).unwrap();
        assert!(c.rho.is_finite() && (0.0..=1.0).contains(&c.p_value));
    }
}
