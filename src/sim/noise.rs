//! The measurement-noise generator: a pure function of (seed, sample, control tick, channel)
//! written with 32-bit integer operations only, so the CPU and the WGSL kernel draw the same
//! numbers bit for bit.
//!
//! * [`key`]: the per-plant key from the study seed and the plant's **global** sample index
//!   (host side, so a batch split or a shard cannot change it). It travels to the step as
//!   two exact 16-bit halves in the plant's `noise_key` (floats hold them exactly).
//! * [`tick_base`]: the key mixed with the control tick `m = k / every`.
//! * [`normal`]: one approximately standard normal deviate per channel (0, 1: position of
//!   joints 1, 2; 2, 3: their velocities): the sum of twelve independent 16-bit uniforms
//!   (Irwin–Hall, n = 12), centred and scaled by 2⁻¹⁶. Every operation up to the final
//!   `i32 → f32` conversion is integer; that value is below 2²⁴ in magnitude, so it and its
//!   scaling by a power of two are exact in f32 and f64: the deviate is the same number on
//!   every backend. Mean 0, variance 1 − 2⁻³², range ±6 (the tail beyond 6σ is missing; at
//!   the 10⁶ draws of a study this is below the sampling error of any statistic).
//!
//! The mixing function is Chris Wellons' `lowbias32` (a 32-bit integer hash with full
//! avalanche). Twin: `fn noise_mix`, `fn noise_tick_base`, `fn noise_normal` in
//! `shaders/afsmc.wgsl`.

/// Uniform words per deviate (two 16-bit uniforms each).
pub const WORDS: u32 = 6;
/// `12 · 32767.5`: the mean of the sum of twelve 16-bit uniforms.
const CENTRE: i32 = 393_210;
/// `2⁻¹⁶`: the standard deviation of that sum is `√(65536² − 1) ≈ 2¹⁶`.
const SCALE: f32 = 1.0 / 65_536.0;
/// Golden-ratio increment, separating the words of a draw.
const GOLDEN: u32 = 0x9e37_79b9;

/// `lowbias32`: a bijective 32-bit mix. Twin: `fn noise_mix` in `shaders/afsmc.wgsl`.
#[inline(always)]
pub fn mix(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// The per-plant key of (study seed, global sample index).
pub fn key(seed: u64, sample: u64) -> u32 {
    let s = mix((seed as u32) ^ mix((seed >> 32) as u32 ^ 0x5bd1_e995));
    let h = mix(s ^ mix(sample as u32 ^ 0x68e3_1da4));
    mix(h ^ mix((sample >> 32) as u32 ^ 0x1b87_3593))
}

/// The key back from its halves (lane values of the plant's `noise_key`).
#[inline(always)]
pub fn key_from_halves(lo: f64, hi: f64) -> u32 {
    (lo as u32) | ((hi as u32) << 16)
}

/// The key mixed with the control tick. Twin: `fn noise_tick_base` in `shaders/afsmc.wgsl`.
#[inline(always)]
pub fn tick_base(key: u32, tick: u32) -> u32 {
    mix(key ^ mix(tick.wrapping_add(0x2c1b_3c6d)))
}

/// The deviate of channel `ch` at a tick (see the module doc). Exact: the same bits in f32
/// and f64. Twin: `fn noise_normal` in `shaders/afsmc.wgsl`.
#[inline(always)]
pub fn normal(base: u32, ch: u32) -> f32 {
    let mut s: u32 = 0;
    for j in 0..WORDS {
        let w = mix(base.wrapping_add((ch * WORDS + j + 1).wrapping_mul(GOLDEN)));
        s += (w & 0xffff) + (w >> 16);
    }
    (s as i32 - CENTRE) as f32 * SCALE
}

#[cfg(test)]
mod tests {
    use super::*;

    const PINNED: f32 = 76465.0;

    /// 10⁶ draws over ticks and channels of a few plants.
    fn draws(n: usize) -> Vec<f64> {
        let mut v = Vec::with_capacity(n);
        for sample in 0..8u64 {
            let k = key(7, sample);
            for tick in 0..(n / 32) as u32 {
                let b = tick_base(k, tick);
                for ch in 0..4 {
                    v.push(normal(b, ch) as f64);
                }
            }
        }
        v
    }

    #[test]
    fn mean_variance_and_lag_correlation_of_a_million_draws() {
        let n = 1_000_000;
        let x = draws(n);
        assert_eq!(x.len(), n);
        let nf = n as f64;
        let mean = x.iter().sum::<f64>() / nf;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (nf - 1.0);
        // Standard errors: 1/√n = 10⁻³ for the mean; √(2/n)·(1 − 0.1/… ) ≈ 1.4·10⁻³ for
        // the variance (Irwin–Hall's excess kurtosis −0.1 makes it slightly smaller).
        assert!(mean.abs() < 5e-3, "mean {mean}");
        assert!((var - 1.0).abs() < 7e-3, "variance {var}");
        // Lag-1..4 autocorrelation (consecutive channels and ticks): standard error 10⁻³.
        for lag in 1..=4 {
            let c = (0..n - lag)
                .map(|i| (x[i] - mean) * (x[i + lag] - mean))
                .sum::<f64>()
                / ((nf - lag as f64) * var);
            assert!(c.abs() < 5e-3, "lag {lag}: correlation {c}");
        }
        // Fourth moment of Irwin–Hall n = 12: 3 − 1.2/12 = 2.9 (a Gaussian gives 3).
        let m4 = x.iter().map(|v| (v - mean).powi(4)).sum::<f64>() / nf / (var * var);
        assert!((m4 - 2.9).abs() < 0.03, "kurtosis {m4}");
        // The tail: P(|z| > 2) = 0.0455 for a Gaussian (Irwin–Hall 12: 0.0454).
        let tail = x.iter().filter(|v| v.abs() > 2.0).count() as f64 / nf;
        assert!((tail - 0.0455).abs() < 1.5e-3, "P(|z|>2) = {tail}");
    }

    #[test]
    fn draws_are_exact_dyadic_and_the_same_in_f32_and_f64() {
        for t in 0..1000 {
            let z = normal(tick_base(key(3, 11), t), t % 4);
            // A multiple of 2⁻¹⁶ with |z| ≤ 6.
            let scaled = z as f64 * 65_536.0;
            assert_eq!(scaled, scaled.round());
            assert!(z.abs() <= 6.0);
            assert_eq!((z as f64) as f32, z);
        }
    }

    #[test]
    fn keys_differ_by_seed_sample_and_tick_and_halves_round_trip() {
        let a = key(1, 0);
        assert_ne!(a, key(2, 0));
        assert_ne!(a, key(1, 1));
        assert_ne!(a, key(1, 1 << 32));
        assert_ne!(a, key(1 << 32, 0));
        assert_ne!(tick_base(a, 0), tick_base(a, 1));
        for k in [0u32, 1, 0xffff, 0x1_0000, 0xdead_beef, u32::MAX] {
            let d = crate::model::digital::DigitalSpec {
                noise_key: k,
                ..Default::default()
            };
            let [lo, hi] = d.noise_key_halves();
            assert_eq!(key_from_halves(lo as f32 as f64, hi as f32 as f64), k);
        }
        // Pinned value: a change of the generator changes every noisy run (and its twin).
        assert_eq!(normal(tick_base(key(1, 0), 0), 0) * 65_536.0, PINNED);
    }
}
