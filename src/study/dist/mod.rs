//! The distribution of one perturbable plant parameter.
//!
//! In a study file each perturbable parameter is either a bare number (fixed) or an
//! inline table with exactly one *kind* key:
//!
//! ```toml
//! m1 = 0.8                                   # fixed
//! m2 = { uniform = [0.64, 0.96] }            # lo < hi
//! I1 = { pct = 20 }                          # ± 20 % of the nominal value (uniform)
//! s1 = { normal = [0.125, 0.01] }            # mean, sd > 0
//! s2 = { normal = [0.125, 0.01], min = 0.1, max = 0.15 }   # truncated normal
//! payload = { lognormal = [0.2, 0.5] }       # median > 0, sigma (of ln) > 0
//! fixed = { fixed = 0.3 }                    # also accepted
//! ```
//!
//! [`Dist::from_toml`] parses such a value by hand (not through serde) so that every
//! error is a single line `field: problem`. `pct` is resolved against the nominal
//! value into a [`Dist::Uniform`] (or a [`Dist::Fixed`] for `pct = 0`), so the
//! [`Display`](std::fmt::Display) form, which writes the TOML back, echoes the
//! resolved study.
//!
//! A truncated normal is accepted only if the retained probability mass is at least
//! [`MIN_TRUNCATED_MASS`]; its moments use the closed forms in φ and Φ, except for
//! windows narrower than one standard deviation, where those forms cancel badly and
//! a 16-point Gauss–Legendre quadrature of the density is used instead.
//!
//! Files: this module holds the type, its moments, CDF and quantiles, and the TOML it
//! writes back; `parse` reads a study-file value and checks a parameter's range; `normal`
//! the standard-normal and truncated-normal helpers; `text` how numbers and values are
//! written in messages.

mod normal;
mod parse;
#[cfg(test)]
mod tests;
mod text;

use std::fmt;

use normal::{clamp_opt, std_cdf, std_inverse_cdf, Trunc};
use text::num;

/// The distribution kinds a table may name, in the order error messages list them.
pub const KINDS: [&str; 5] = ["fixed", "uniform", "pct", "normal", "lognormal"];

/// Smallest probability mass a truncated normal may keep inside `[min, max]`.
pub const MIN_TRUNCATED_MASS: f64 = 1e-9;

/// `u` is clamped into `[U_MIN, U_MAX]` before inversion, so that the inverse CDF of
/// an unbounded distribution stays finite (about ±37 sd below, ±8.2 sd above).
const U_MIN: f64 = 1e-300;
/// The largest `f64` below 1.
const U_MAX: f64 = 1.0 - f64::EPSILON / 2.0;

/// The distribution of one perturbable parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dist {
    /// Always this value.
    Fixed(f64),
    /// Uniform on `[lo, hi]`, `lo < hi`.
    Uniform { lo: f64, hi: f64 },
    /// Normal with `sd > 0`, truncated to `[min, max]` where either bound is given.
    Normal {
        mean: f64,
        sd: f64,
        min: Option<f64>,
        max: Option<f64>,
    },
    /// Log-normal: `ln X ~ N(ln median, sigma²)`, `median > 0`, `sigma > 0`.
    LogNormal { median: f64, sigma: f64 },
}

/// A malformed or out-of-range distribution, displayed on one line as
/// `{field}: {message}`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct DistError {
    /// The parameter's path in the study file, e.g. `plant.m2`.
    pub field: String,
    /// What is wrong, one line.
    pub message: String,
}

impl DistError {
    fn new(field: &str, message: impl Into<String>) -> Self {
        DistError {
            field: field.to_string(),
            message: message.into(),
        }
    }
}

impl Dist {
    /// The quantile function at `u`. `u` is clamped into `[1e-300, 1 - 2⁻⁵³]`, so the
    /// result is finite for every finite-parameter distribution; it always lies in
    /// [`support`](Self::support) (for a log-normal, at least `f64::MIN_POSITIVE`). NaN
    /// gives NaN.
    pub fn inverse_cdf(&self, u: f64) -> f64 {
        if u.is_nan() {
            return f64::NAN;
        }
        let u = u.clamp(U_MIN, U_MAX);
        match *self {
            Dist::Fixed(v) => v,
            Dist::Uniform { lo, hi } => (lo + u * (hi - lo)).clamp(lo, hi),
            Dist::Normal {
                mean,
                sd,
                min: None,
                max: None,
            } => mean + sd * std_inverse_cdf(u),
            Dist::Normal { mean, sd, min, max } => {
                let t = Trunc::new(mean, sd, min, max);
                let u = if t.mirrored { 1.0 - u } else { u };
                let p = (t.pa + u * t.z).clamp(t.pa, t.pb);
                let z = std_inverse_cdf(p).clamp(t.a, t.b);
                let x = t.unstandardise(z);
                clamp_opt(x, min, max)
            }
            Dist::LogNormal { median, sigma } => {
                (median * (sigma * std_inverse_cdf(u)).exp()).clamp(f64::MIN_POSITIVE, f64::MAX)
            }
        }
    }

    /// The value whose quantile is `Φ(z)`: maps a standard normal `z` onto this
    /// distribution (the isoprobabilistic transform subset simulation samples through).
    /// `Φ(z)` rounds to 1 above `z ≈ 8.2`, where the inverse CDF's clamp takes over (the
    /// largest finite quantile). Fixed → its value.
    pub fn from_standard_normal(&self, z: f64) -> f64 {
        if z.is_nan() {
            return f64::NAN;
        }
        self.inverse_cdf(std_cdf(z))
    }

    /// `Φ⁻¹(F(x))`, the inverse of [`from_standard_normal`](Self::from_standard_normal)
    /// (clamped to ±40 at the ends of the support).
    pub fn to_standard_normal(&self, x: f64) -> f64 {
        std_inverse_cdf(self.cdf(x))
    }

    /// The cumulative distribution function at `x`.
    pub fn cdf(&self, x: f64) -> f64 {
        if x.is_nan() {
            return f64::NAN;
        }
        let p = match *self {
            Dist::Fixed(v) => {
                if x < v {
                    0.0
                } else {
                    1.0
                }
            }
            Dist::Uniform { lo, hi } => (x - lo) / (hi - lo),
            Dist::Normal {
                mean,
                sd,
                min: None,
                max: None,
            } => std_cdf((x - mean) / sd),
            Dist::Normal { mean, sd, min, max } => {
                let t = Trunc::new(mean, sd, min, max);
                let mut xi = (x - mean) / sd;
                if t.mirrored {
                    xi = -xi;
                }
                let f = (std_cdf(xi.clamp(t.a, t.b)) - t.pa) / t.z;
                if t.mirrored {
                    1.0 - f
                } else {
                    f
                }
            }
            Dist::LogNormal { median, sigma } => {
                if x <= 0.0 {
                    0.0
                } else {
                    std_cdf((x.ln() - median.ln()) / sigma)
                }
            }
        };
        p.clamp(0.0, 1.0)
    }

    /// The mean.
    pub fn mean(&self) -> f64 {
        match *self {
            Dist::Fixed(v) => v,
            Dist::Uniform { lo, hi } => lo / 2.0 + hi / 2.0,
            Dist::Normal {
                mean,
                min: None,
                max: None,
                ..
            } => mean,
            Dist::Normal { mean, sd, min, max } => {
                let t = Trunc::new(mean, sd, min, max);
                let (m, _) = t.std_moments();
                let (lo, hi) = self.support();
                t.unstandardise(m).clamp(lo, hi)
            }
            Dist::LogNormal { median, sigma } => median * (sigma * sigma / 2.0).exp(),
        }
    }

    /// The variance.
    pub fn variance(&self) -> f64 {
        match *self {
            Dist::Fixed(_) => 0.0,
            Dist::Uniform { lo, hi } => (hi - lo).powi(2) / 12.0,
            Dist::Normal {
                sd,
                min: None,
                max: None,
                ..
            } => sd * sd,
            Dist::Normal { mean, sd, min, max } => {
                let (_, v) = Trunc::new(mean, sd, min, max).std_moments();
                sd * sd * v
            }
            Dist::LogNormal { sigma, .. } => {
                // median² e^{σ²} (e^{σ²} − 1) = mean² · expm1(σ²)
                self.mean().powi(2) * (sigma * sigma).exp_m1()
            }
        }
    }

    /// True for [`Dist::Fixed`].
    pub fn is_fixed(&self) -> bool {
        matches!(self, Dist::Fixed(_))
    }

    /// The support `(lo, hi)`; infinite where unbounded. For a log-normal it is
    /// `(0, inf)` with 0 itself excluded; for the other kinds the bounds are attainable.
    pub fn support(&self) -> (f64, f64) {
        match *self {
            Dist::Fixed(v) => (v, v),
            Dist::Uniform { lo, hi } => (lo, hi),
            Dist::Normal { min, max, .. } => (
                min.unwrap_or(f64::NEG_INFINITY),
                max.unwrap_or(f64::INFINITY),
            ),
            Dist::LogNormal { .. } => (0.0, f64::INFINITY),
        }
    }

    /// The kind's name as in the study file (`fixed`, `uniform`, `normal`, `lognormal`).
    pub fn kind(&self) -> &'static str {
        match self {
            Dist::Fixed(_) => "fixed",
            Dist::Uniform { .. } => "uniform",
            Dist::Normal { .. } => "normal",
            Dist::LogNormal { .. } => "lognormal",
        }
    }
}

/// Writes the distribution back in study-file TOML form: `0.8`,
/// `{ uniform = [0.64, 0.96] }`, `{ normal = [0.125, 0.01], min = 0.1 }`, ….
impl fmt::Display for Dist {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Dist::Fixed(v) => write!(f, "{}", num(v)),
            Dist::Uniform { lo, hi } => write!(f, "{{ uniform = [{}, {}] }}", num(lo), num(hi)),
            Dist::Normal { mean, sd, min, max } => {
                write!(f, "{{ normal = [{}, {}]", num(mean), num(sd))?;
                if let Some(m) = min {
                    write!(f, ", min = {}", num(m))?;
                }
                if let Some(m) = max {
                    write!(f, ", max = {}", num(m))?;
                }
                write!(f, " }}")
            }
            Dist::LogNormal { median, sigma } => {
                write!(f, "{{ lognormal = [{}, {}] }}", num(median), num(sigma))
            }
        }
    }
}
