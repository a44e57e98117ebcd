//! Loads beside the paper's sinusoidal disturbance: a constant bias per joint, a step load
//! switching on at a given time, a payload carried between a pick and a drop time (the
//! plant's dynamic coefficients switch at the first step boundary at or after the pick, and
//! back after the drop; the controller's model does not), and a multi-tone
//! band-limited random load `d_i(t) = r_i Σ_k a_k sin(2π (f_k t + φ_ik))` whose amplitudes
//! `a_k` follow a power spectrum `S(f) ∝ f^(−slope)` over a band and whose phases are drawn
//! per sample (a pure function of (seed, sample), see `study::sample::tone_phase`).
//!
//! The host side ([`Loads`], f64) is what a study samples; the simulation side is the block
//! of [`Plant`] fields after `ed0` and the two methods below. Twins: `fn load` and
//! `fn dynamics_at` in `shaders/afsmc.wgsl`, same names, same order of operations.

use super::{Dyn, Plant};
use crate::real::Real;
use serde::Serialize;

/// Most tones a multi-tone load may have (the per-plant arrays are this long).
pub const MAX_TONES: usize = 16;

/// A switch time that is never reached (finite, so f32 holds it and the shader compares it).
pub const NEVER: f64 = 1.0e30;

/// The multi-tone load's spectrum, shared by every plant of a study: `count` tones evenly
/// spaced over `band` (Hz, both ends included), power `∝ f^(−slope)` (0 flat, 1 pink, 2 brown).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ToneSpec {
    pub count: usize,
    pub band: [f64; 2],
    pub slope: f64,
}

impl ToneSpec {
    /// Frequencies `f_k` and unit amplitudes `a_k` (`Σ a_k² / 2 = 1`, so a signal
    /// `r Σ a_k sin(…)` has RMS `r` over a common period); zeros beyond `count`.
    pub fn tones(&self) -> ([f64; MAX_TONES], [f64; MAX_TONES]) {
        let mut f = [0.0; MAX_TONES];
        let mut a = [0.0; MAX_TONES];
        let n = self.count.min(MAX_TONES);
        for k in 0..n {
            f[k] = if n == 1 {
                self.band[0]
            } else {
                self.band[0] + (self.band[1] - self.band[0]) * k as f64 / (n - 1) as f64
            };
            a[k] = f[k].powf(-0.5 * self.slope);
        }
        let power: f64 = a.iter().map(|x| 0.5 * x * x).sum();
        if power > 0.0 {
            let s = power.sqrt();
            for x in a.iter_mut().take(n) {
                *x /= s;
            }
        }
        (f, a)
    }

    /// Check the spectrum; the error names the field (`prefix.count` …).
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        if self.count < 1 || self.count > MAX_TONES {
            return Err(format!(
                "{prefix}.count: must be in 1..={MAX_TONES} (got {})",
                self.count
            ));
        }
        let [lo, hi] = self.band;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo) {
            return Err(format!(
                "{prefix}.band: must be [lo, hi] Hz with 0 < lo ≤ hi, finite (got [{lo}, {hi}])"
            ));
        }
        if !self.slope.is_finite() {
            return Err(format!(
                "{prefix}.slope: must be finite (got {})",
                self.slope
            ));
        }
        Ok(())
    }
}

/// One plant's loads (host side, f64, physical units). [`Loads::none`] adds nothing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Loads {
    /// Constant torque per joint, N·m.
    pub bias: [f64; 2],
    /// Torque per joint switched on at `step_time`, N·m.
    pub step_load: [f64; 2],
    pub step_time: f64,
    /// Tip payload carried from `pick_time` to `drop_time` (both included), kg, added to the
    /// arm's own `payload`.
    pub carried: f64,
    pub pick_time: f64,
    pub drop_time: f64,
    /// RMS of the multi-tone load per joint, N·m.
    pub tone_rms: [f64; 2],
    pub tones: Option<ToneSpec>,
    /// Phase of each tone per joint, cycles in [0, 1).
    pub tone_phase: [[f64; MAX_TONES]; 2],
}

impl Loads {
    pub fn none() -> Self {
        Loads {
            bias: [0.0; 2],
            step_load: [0.0; 2],
            step_time: NEVER,
            carried: 0.0,
            pick_time: NEVER,
            drop_time: NEVER,
            tone_rms: [0.0; 2],
            tones: None,
            tone_phase: [[0.0; MAX_TONES]; 2],
        }
    }

    /// Check every value; the error names the field.
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        for (name, v) in [("bias", self.bias), ("step_load", self.step_load)] {
            for (j, x) in v.iter().enumerate() {
                if !x.is_finite() {
                    return Err(format!(
                        "{prefix}.{name}{}: must be finite (got {x})",
                        j + 1
                    ));
                }
            }
        }
        for (name, x) in [
            ("step_time", self.step_time),
            ("pick_time", self.pick_time),
            ("drop_time", self.drop_time),
        ] {
            if !x.is_finite() || x < 0.0 {
                return Err(format!(
                    "{prefix}.{name}: must be a finite number ≥ 0 (got {x})"
                ));
            }
        }
        if !self.carried.is_finite() || self.carried < 0.0 {
            return Err(format!(
                "{prefix}.payload_carried: must be a finite number ≥ 0 (got {})",
                self.carried
            ));
        }
        for (j, x) in self.tone_rms.iter().enumerate() {
            if !x.is_finite() || *x < 0.0 {
                return Err(format!(
                    "{prefix}.tone_rms{}: must be a finite number ≥ 0 (got {x})",
                    j + 1
                ));
            }
        }
        if let Some(t) = &self.tones {
            t.validate(&format!("{prefix}.tones"))?;
        }
        Ok(())
    }

    /// The tone frequencies, unit amplitudes and count the plant holds (zeros, 0 without a
    /// multi-tone load).
    pub fn tone_table(&self) -> ([f64; MAX_TONES], [f64; MAX_TONES], usize) {
        match &self.tones {
            Some(t) => {
                let (f, a) = t.tones();
                (f, a, t.count.min(MAX_TONES))
            }
            None => ([0.0; MAX_TONES], [0.0; MAX_TONES], 0),
        }
    }
}

impl<T: Real> Plant<T> {
    /// Everything added to the applied torque at `t`: the paper's sinusoid
    /// ([`Plant::disturbance`]), then the bias and the step load, then the multi-tone load.
    /// With no loads each addition is `+ 0`, so the sinusoid's value is unchanged. SIMD lanes
    /// loop to the largest tone count of the pack (a lane with fewer tones has zero
    /// amplitudes beyond its count).
    ///
    /// Twin: `fn load` in `shaders/afsmc.wgsl`.
    // Index loops mirror the WGSL twin line for line.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub fn load(&self, t: T) -> [T; 2] {
        let zero = T::c(0.0);
        let mut d = self.disturbance(t);
        let on = T::not(t.lt(self.step_time));
        let mut n = 0usize;
        for l in 0..T::LANES {
            n = n.max(self.tone_count.lane(l) as usize);
        }
        let n = n.min(MAX_TONES);
        for i in 0..2 {
            d[i] += self.bias[i] + T::select(on, self.step_load[i], zero);
            if n > 0 {
                let mut acc = zero;
                for k in 0..n {
                    let u = self.tone_freq[k].mul_add(t, self.tone_phase[i][k]).fract();
                    acc = self.tone_shape[k].mul_add(u.sin_turns(), acc);
                }
                d[i] = self.tone_rms[i].mul_add(acc, d[i]);
            }
        }
        d
    }

    /// The plant's dynamic coefficients at `t`: `carry` from `pick_time` to `drop_time`
    /// (both included), `dynamics` otherwise. The step evaluates it once, at the step's
    /// start `t_k` (a switch takes effect at the first step starting at or after it).
    ///
    /// Twin: `fn dynamics_at` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn dynamics_at(&self, t: T) -> Dyn<T> {
        let on = T::and(T::not(t.lt(self.pick_time)), T::not(t.gt(self.drop_time)));
        let (a, b) = (&self.carry, &self.dynamics);
        Dyn {
            p1: T::select(on, a.p1, b.p1),
            p2: T::select(on, a.p2, b.p2),
            p3: T::select(on, a.p3, b.p3),
            ga: T::select(on, a.ga, b.ga),
            gb: T::select(on, a.gb, b.gb),
        }
    }
}
