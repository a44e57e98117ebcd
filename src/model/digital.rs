//! How the controller is built: the actuator and sensor parameters of one plant (host side,
//! f64, SI units). Each effect is off at its default (0, `Exact`), and off means the step is
//! bit-identical to a run without this module. The stage that applies them is
//! `sim::digital` (twin: the `digital_*` functions of `shaders/afsmc.wgsl`); the plant
//! carries them, in the simulation scalar, as the last fields of [`super::Plant`].
//!
//! Like the masses they are plant parameters, sampled per plant by a study (`plant.tau_max1`,
//! `plant.counts1`, …). Only torque saturation acts in `continuous` mode; the rest needs a
//! digital controller (`sampled` mode), and a study says so when they are set without one.

use serde::{Deserialize, Serialize};

/// Longest computation delay, in control periods (the length of the state's delay line).
pub const MAX_DELAY: usize = 4;

/// Where the controller's joint velocity comes from (sampled mode).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityEstimate {
    /// The true joint velocity (plus `noise_qd`), as a tachometer would give it.
    #[default]
    Exact,
    /// The backward difference of the measured positions at the control rate, optionally
    /// through a first-order low-pass (`vel_cutoff`).
    Difference,
}

/// The actuator and sensor of one plant. Units: N·m, N·m/s, counts/rev, rad, rad/s, Hz,
/// control periods.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DigitalSpec {
    /// Torque saturation |τ_i| ≤ τ_max, N·m (0: none).
    pub tau_max: [f64; 2],
    /// Rate limit of the held torque |Δτ_i| ≤ r_max·T, N·m/s (0: none; sampled mode).
    pub rate_max: [f64; 2],
    /// Encoder counts per revolution (0: exact positions; sampled mode). The quantum is
    /// `2π/counts`; counts need not be an integer when sampled from a distribution.
    pub counts: [f64; 2],
    /// Standard deviation of the Gaussian noise on the measured position, rad (sampled).
    pub noise_q: [f64; 2],
    /// Standard deviation of the noise on a directly measured velocity, rad/s (sampled,
    /// `velocity = exact` only).
    pub noise_qd: [f64; 2],
    pub velocity: VelocityEstimate,
    /// Cut-off of the first-order low-pass on the differenced velocity, Hz (0: no filter).
    pub vel_cutoff: f64,
    /// Computation delay: the torque computed at tick m is applied from tick m + delay.
    pub delay: u32,
    /// The noise generator's key (`sim::noise::key` of the study seed and the plant's global
    /// sample index), set by the study.
    pub noise_key: u32,
}

impl Default for DigitalSpec {
    fn default() -> Self {
        DigitalSpec {
            tau_max: [0.0; 2],
            rate_max: [0.0; 2],
            counts: [0.0; 2],
            noise_q: [0.0; 2],
            noise_qd: [0.0; 2],
            velocity: VelocityEstimate::Exact,
            vel_cutoff: 0.0,
            delay: 0,
            noise_key: 0,
        }
    }
}

impl DigitalSpec {
    /// The noise key as the two exact 16-bit halves the plant carries (`[lo, hi]`; inverse:
    /// `sim::noise::key_from_halves`).
    pub fn noise_key_halves(&self) -> [f64; 2] {
        [
            (self.noise_key & 0xffff) as f64,
            (self.noise_key >> 16) as f64,
        ]
    }

    /// True when something other than torque saturation is on (needs `sampled` mode).
    pub fn needs_sampled(&self) -> bool {
        self.sampled_only_field().is_some()
    }

    /// The first field set that only a digital controller can have.
    pub fn sampled_only_field(&self) -> Option<&'static str> {
        let any = |v: [f64; 2]| v.iter().any(|x| *x != 0.0);
        if any(self.rate_max) {
            Some("rate_max")
        } else if any(self.counts) {
            Some("counts")
        } else if any(self.noise_q) {
            Some("noise_q")
        } else if any(self.noise_qd) {
            Some("noise_qd")
        } else if self.velocity != VelocityEstimate::Exact {
            Some("velocity")
        } else if self.vel_cutoff != 0.0 {
            Some("vel_cutoff")
        } else if self.delay != 0 {
            Some("delay")
        } else {
            None
        }
    }

    /// Check every value; the error names the field (`{prefix}.counts[0]: …`).
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        let nonneg = [
            ("tau_max", self.tau_max),
            ("rate_max", self.rate_max),
            ("noise_q", self.noise_q),
            ("noise_qd", self.noise_qd),
        ];
        for (name, v) in nonneg {
            for (j, x) in v.iter().enumerate() {
                if !x.is_finite() || *x < 0.0 {
                    return Err(format!(
                        "{prefix}.{name}[{j}]: must be a finite number ≥ 0 (got {x})"
                    ));
                }
            }
        }
        for (j, x) in self.counts.iter().enumerate() {
            if !x.is_finite() || (*x != 0.0 && *x < 1.0) {
                return Err(format!(
                    "{prefix}.counts[{j}]: must be ≥ 1 count per revolution, or 0 for an exact sensor (got {x})"
                ));
            }
        }
        if !self.vel_cutoff.is_finite() || self.vel_cutoff < 0.0 {
            return Err(format!(
                "{prefix}.vel_cutoff: must be a finite number ≥ 0 (got {})",
                self.vel_cutoff
            ));
        }
        if self.vel_cutoff > 0.0 && self.velocity != VelocityEstimate::Difference {
            return Err(format!(
                "{prefix}.vel_cutoff: filters the differenced velocity; needs velocity = \"difference\""
            ));
        }
        if self.velocity == VelocityEstimate::Difference && self.noise_qd.iter().any(|x| *x > 0.0) {
            return Err(format!(
                "{prefix}.noise_qd: noise on a measured velocity; with velocity = \"difference\" the noise is on the positions (noise_q)"
            ));
        }
        if self.delay as usize > MAX_DELAY {
            return Err(format!(
                "{prefix}.delay: at most {MAX_DELAY} control periods (got {})",
                self.delay
            ));
        }
        Ok(())
    }
}
