//! Normal helpers: Φ, φ and Φ⁻¹ of the standard normal, and a truncated normal in
//! standardised coordinates (its window's mass and its moments).

use std::f64::consts::{FRAC_1_SQRT_2, PI};

use statrs::distribution::{ContinuousCDF, Normal as StatrsNormal};
use statrs::function::erf::erfc;

/// Standardised normal quantiles are clamped to ±`Z_MAX` (probability < 1e-300).
const Z_MAX: f64 = 40.0;
/// Truncation windows narrower than this (in sd) use quadrature for the moments.
const NARROW: f64 = 1.0;

/// Φ, accurate in the lower tail.
pub(super) fn std_cdf(x: f64) -> f64 {
    0.5 * erfc(-x * FRAC_1_SQRT_2)
}

/// φ, with φ(±inf) = 0.
fn std_pdf(x: f64) -> f64 {
    (-0.5 * x * x).exp() / (2.0 * PI).sqrt()
}

/// Φ⁻¹ via statrs, clamped to ±`Z_MAX`; NaN outside [0, 1] (statrs would panic).
pub(super) fn std_inverse_cdf(p: f64) -> f64 {
    if !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    StatrsNormal::standard().inverse_cdf(p).clamp(-Z_MAX, Z_MAX)
}

pub(super) fn clamp_opt(x: f64, min: Option<f64>, max: Option<f64>) -> f64 {
    let x = min.map_or(x, |m| x.max(m));
    max.map_or(x, |m| x.min(m))
}

/// A truncated normal in standardised coordinates. If the window lies mostly above
/// the mean it is mirrored (z → −z) so that Φ is evaluated in its accurate lower
/// tail; `a < b` are the (possibly mirrored) standardised bounds.
pub(super) struct Trunc {
    pub(super) mean: f64,
    pub(super) sd: f64,
    pub(super) mirrored: bool,
    pub(super) a: f64,
    pub(super) b: f64,
    pub(super) pa: f64,
    pub(super) pb: f64,
    /// Probability mass inside the window.
    pub(super) z: f64,
}

impl Trunc {
    pub(super) fn new(mean: f64, sd: f64, min: Option<f64>, max: Option<f64>) -> Trunc {
        let a = min.map_or(f64::NEG_INFINITY, |m| (m - mean) / sd);
        let b = max.map_or(f64::INFINITY, |m| (m - mean) / sd);
        // NaN (both infinite) compares false: not mirrored.
        let mirrored = a + b > 0.0;
        let (a, b) = if mirrored { (-b, -a) } else { (a, b) };
        let pa = std_cdf(a);
        let pb = std_cdf(b);
        Trunc {
            mean,
            sd,
            mirrored,
            a,
            b,
            pa,
            pb,
            z: pb - pa,
        }
    }

    pub(super) fn unstandardise(&self, z: f64) -> f64 {
        if self.mirrored {
            self.mean - self.sd * z
        } else {
            self.mean + self.sd * z
        }
    }

    /// Mean and variance of the standardised truncated variable, in the (possibly
    /// mirrored) coordinates of `a`, `b`: map the mean back with `unstandardise`.
    pub(super) fn std_moments(&self) -> (f64, f64) {
        let (m, v) = if self.b - self.a < NARROW {
            self.quadrature_moments()
        } else {
            let (fa, fb) = (std_pdf(self.a), std_pdf(self.b));
            let afa = if self.a.is_finite() { self.a * fa } else { 0.0 };
            let bfb = if self.b.is_finite() { self.b * fb } else { 0.0 };
            let m = (fa - fb) / self.z;
            (m, 1.0 + (afa - bfb) / self.z - m * m)
        };
        (m, v.max(0.0))
    }

    /// Moments over a narrow finite window by 16-point Gauss–Legendre quadrature of
    /// the density relative to its value at the window's centre.
    fn quadrature_moments(&self) -> (f64, f64) {
        let c = self.a / 2.0 + self.b / 2.0;
        let h = self.b / 2.0 - self.a / 2.0;
        let (mut i0, mut i1, mut i2) = (0.0, 0.0, 0.0);
        for (t, w) in gauss_legendre_16() {
            let d = h * t; // x − c
            let f = w * (-0.5 * d * (2.0 * c + d)).exp(); // φ(x)/φ(c)
            i0 += f;
            i1 += f * d;
            i2 += f * d * d;
        }
        let dm = i1 / i0;
        (c + dm, i2 / i0 - dm * dm)
    }
}

/// Nodes and weights of the 16-point Gauss–Legendre rule on [−1, 1], by Newton's
/// method on the Legendre polynomial P₁₆.
fn gauss_legendre_16() -> [(f64, f64); 16] {
    const N: usize = 16;
    let mut out = [(0.0, 0.0); N];
    for i in 0..N / 2 {
        let mut x = (PI * (i as f64 + 0.75) / (N as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=N {
                let kf = k as f64;
                let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
                p0 = p1;
                p1 = p2;
            }
            dp = N as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out[i] = (x, w);
        out[N - 1 - i] = (-x, w);
    }
    out
}
