//! Circular–linear correlation: how strongly a linear quantity (a metric) depends on an
//! angle (a disturbance phase), where a rank correlation is not meaningful because the angle
//! wraps around (phase 0.99 is next to phase 0.01).

use super::{all_finite, Correlation};

/// Mardia's circular–linear correlation of an angle `theta` (radians) with a linear `y`:
/// `R² = (r_yc² + r_ys² − 2·r_yc·r_ys·r_cs) / (1 − r_cs²)`, with `r_yc`, `r_ys`, `r_cs` the
/// Pearson correlations of `y` with `cos θ`, of `y` with `sin θ` and of `cos θ` with `sin θ`
/// (Mardia & Jupp, *Directional Statistics*, 2000, §11.2.1). `R ∈ [0, 1]` has no sign (a
/// dependence on an angle has no direction) and is invariant under a rotation of the angle.
/// The p-value against independence is the large-sample one, `n·R² ~ χ²₂`, so
/// `p = exp(−n·R²/2)`.
///
/// Returned as a [`Correlation`] with `rho = R`. `None` when the lengths differ, `n < 3`,
/// any value is not finite, `y` is constant, or `cos θ` and `sin θ` are collinear (all angles
/// on one line through the origin, e.g. a constant angle).
pub fn circular_linear(theta: &[f64], y: &[f64]) -> Option<Correlation> {
    let n = theta.len();
    if n != y.len() || n < 3 || !all_finite(theta) || !all_finite(y) {
        return None;
    }
    let c: Vec<f64> = theta.iter().map(|t| t.cos()).collect();
    let s: Vec<f64> = theta.iter().map(|t| t.sin()).collect();
    let pearson = |a: &[f64], b: &[f64]| -> Option<f64> {
        let nf = n as f64;
        let ma = a.iter().sum::<f64>() / nf;
        let mb = b.iter().sum::<f64>() / nf;
        let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
        for (x, z) in a.iter().zip(b) {
            let (da, db) = (x - ma, z - mb);
            saa += da * da;
            sbb += db * db;
            sab += da * db;
        }
        // Relative thresholds: a spread at rounding level is no spread.
        let tiny = |ss: f64, m: f64| ss <= 1e-24 * nf * (1.0 + m * m);
        if tiny(saa, ma) || tiny(sbb, mb) {
            return None;
        }
        Some((sab / (saa * sbb).sqrt()).clamp(-1.0, 1.0))
    };
    let ryc = pearson(y, &c);
    let rys = pearson(y, &s);
    let r2 = match (ryc, rys) {
        // One of cos θ, sin θ is constant: R is the |correlation| with the other.
        (Some(a), None) => a * a,
        (None, Some(b)) => b * b,
        // y constant, or both cos θ and sin θ constant.
        (None, None) => return None,
        (Some(a), Some(b)) => {
            let rcs = pearson(&c, &s).unwrap_or(0.0);
            let den = 1.0 - rcs * rcs;
            if den <= 1e-12 {
                return None;
            }
            (a * a + b * b - 2.0 * a * b * rcs) / den
        }
    };
    let r2 = r2.clamp(0.0, 1.0);
    let p_value = (-(n as f64) * r2 / 2.0).exp();
    Some(Correlation {
        rho: r2.sqrt(),
        p_value,
        n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn hand_case() {
        // θ = 0, π/2, π, 3π/2: cos = [1,0,−1,0], sin = [0,1,0,−1] (uncorrelated, r_cs = 0).
        // y = [1,2,3,4]: deviations [−1.5,−.5,.5,1.5], Σy'² = 5; Σy'·cos = −2, Σcos² = 2, so
        // r_yc = −2/√10; Σy'·sin = −2, Σsin² = 2, r_ys = −2/√10. R² = 0.4 + 0.4 = 0.8,
        // p = exp(−4·0.8/2) = exp(−1.6).
        let th = [0.0, FRAC_PI_2, PI, 3.0 * FRAC_PI_2];
        let c = circular_linear(&th, &[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((c.rho - 0.8_f64.sqrt()).abs() < 1e-12, "{}", c.rho);
        assert!((c.p_value - (-1.6_f64).exp()).abs() < 1e-12);
        assert_eq!(c.n, 4);
    }

    #[test]
    fn a_cosine_of_the_angle_is_perfect_and_rotation_invariant() {
        let th: Vec<f64> = (0..40).map(|i| 0.37 * i as f64).collect();
        for shift in [0.0, 1.0, 2.5] {
            let y: Vec<f64> = th.iter().map(|t| 3.0 * (t - shift).cos() + 1.0).collect();
            let c = circular_linear(&th, &y).unwrap();
            assert!((c.rho - 1.0).abs() < 1e-9, "{}", c.rho);
            assert!(c.p_value < 1e-8);
        }
        // Wrapping: the same angles shifted by 2π give the same R.
        let y: Vec<f64> = th.iter().map(|t| (t * 0.5).sin().abs()).collect();
        let a = circular_linear(&th, &y).unwrap();
        let th2: Vec<f64> = th.iter().map(|t| t + 2.0 * PI).collect();
        let b = circular_linear(&th2, &y).unwrap();
        assert!((a.rho - b.rho).abs() < 1e-9);
    }

    #[test]
    fn undefined_cases() {
        let th = [0.0, 1.0, 2.0, 3.0];
        assert_eq!(circular_linear(&th, &[5.0; 4]), None);
        assert_eq!(circular_linear(&[1.0; 4], &[1.0, 2.0, 3.0, 4.0]), None);
        assert_eq!(circular_linear(&th[..2], &[1.0, 2.0]), None);
        assert_eq!(circular_linear(&th, &[1.0, 2.0, 3.0]), None);
        assert_eq!(circular_linear(&th, &[1.0, f64::NAN, 3.0, 4.0]), None);
    }
}
