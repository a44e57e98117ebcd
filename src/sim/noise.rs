//! The measurement-noise generator: a pure function of (seed, sample, control tick, channel)
//! written with 32-bit integer operations only, so the CPU and the WGSL kernel draw the same
//! numbers bit for bit.
//!
//! * [`key`]: the per-plant key from the study seed and the plant's **global** sample index
//!   (host side, so a batch split or a shard cannot change it). It travels to the step as
//!   two exact 16-bit halves in the plant's `noise_key` (floats hold them exactly).
//! * [`tick_base`]: the key mixed with the control tick `m = k / every`.
//! * [`normal`]: one standard normal deviate per channel (0, 1: position of joints 1, 2;
//!   2, 3: their velocities) from one 32-bit uniform word `u` of the tick's stream
//!   ([`normal_word`], [`normal_fixed`]). The top bit of `u` is the sign; the other 31 give
//!   the tail probability `w = (2·(u mod 2³¹) + 1)·2⁻³³`, one of the 2³¹ midpoints of equal
//!   cells of (0, ½), so `±Φ⁻¹(1 − w)` is the inverse-CDF transform of a uniform on 2³²
//!   cells. `Φ⁻¹` comes from a fixed-point table ([`crate::sim::normal_table`], 2049
//!   entries in units of 2⁻²¹): the octave of `w` (its leading zeros) and the next 6 bits of
//!   its mantissa pick one of 64 segments per octave, the next 16 bits interpolate linearly
//!   inside it. Every operation up to the final `i32 → f32` conversion is 32-bit integer;
//!   that value is below 2²⁴ in magnitude, so it and its scaling by 2⁻²¹ are exact in f32 and
//!   f64: the deviate is the same number on every backend. Resolution 2⁻²¹ (4.8·10⁻⁷), range
//!   ±6.33796 (the smallest cell, `w = 2⁻³³`). The CDF differs from Φ by less than 5·10⁻⁶
//!   everywhere (the linear interpolation; a KS test needs ~10¹⁰ draws to see that), and the
//!   tail probabilities `P(|z| > t)` are those of N(0, 1) to 2·10⁻⁵ relative at 3σ and 4σ,
//!   1.3·10⁻⁴ at 5σ and −6 % at 6σ (about 8 of the 2³² cells lie beyond it: their
//!   discreteness).
//!
//! The mixing function is Chris Wellons' `lowbias32` (a 32-bit integer hash with full
//! avalanche). Twin: `fn noise_mix`, `fn noise_tick_base`, `fn noise_normal` in
//! `shaders/noise.wgsl`.

/// Uniform words per deviate.
pub const WORDS: u32 = 1;
/// Segments per octave of the tail probability: `2^SEG_BITS`.
const SEG_BITS: u32 = 6;
/// Bits of the interpolation fraction inside a segment.
const FRAC_BITS: u32 = 16;
/// `2⁻²¹`: the unit of the table and of [`normal_fixed`].
pub const SCALE: f32 = 1.0 / 2_097_152.0;
/// Golden-ratio increment, separating the words of a draw.
const GOLDEN: u32 = 0x9e37_79b9;

use super::normal_table::NORMAL_TABLE;

/// `lowbias32`: a bijective 32-bit mix. Twin: `fn noise_mix` in `shaders/noise.wgsl`.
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

/// The key of replicate `r` of a sample (`[monte_carlo] noise_replicates`): replicate 0's is
/// [`key`]`(seed, sample)`, so a study without replicates keeps its noise; every other
/// replicate's is that key mixed with `r`.
pub fn replicate_key(seed: u64, sample: u64, r: u64) -> u32 {
    let k = key(seed, sample);
    if r == 0 {
        return k;
    }
    let h = mix(k ^ mix(r as u32 ^ 0x3c6e_f372));
    mix(h ^ mix((r >> 32) as u32 ^ 0xa54f_f53a))
}

/// The key back from its halves (lane values of the plant's `noise_key`).
#[inline(always)]
pub fn key_from_halves(lo: f64, hi: f64) -> u32 {
    (lo as u32) | ((hi as u32) << 16)
}

/// The key mixed with the control tick. Twin: `fn noise_tick_base` in `shaders/noise.wgsl`.
#[inline(always)]
pub fn tick_base(key: u32, tick: u32) -> u32 {
    mix(key ^ mix(tick.wrapping_add(0x2c1b_3c6d)))
}

/// The standard normal deviate of one uniform word, in units of 2⁻²¹ (see the module doc):
/// `|value| ≤ 13 291 661` (6.33796). Twin: `fn noise_normal_fixed` in `shaders/noise.wgsl`.
#[inline(always)]
pub fn normal_fixed(u: u32) -> i32 {
    let w = (u << 1) | 1;
    let lz = w.leading_zeros();
    let x = w << lz;
    let seg = (x >> (31 - SEG_BITS)) & ((1 << SEG_BITS) - 1);
    let i = (((31 - lz) << SEG_BITS) | seg) as usize;
    let f = ((x >> (31 - SEG_BITS - FRAC_BITS)) & ((1 << FRAC_BITS) - 1)) as i32;
    let t0 = NORMAL_TABLE[i];
    let t1 = NORMAL_TABLE[i + 1];
    // t0 − t1 < 2¹⁵ and f < 2¹⁶: the product and its rounding fit an i32.
    let a = t0 - (((t0 - t1) * f + (1 << (FRAC_BITS - 1))) >> FRAC_BITS);
    if u >> 31 == 1 {
        a
    } else {
        -a
    }
}

/// [`normal_fixed`] as f32: exact (below 2²⁴ times a power of two), the same bits in f32 and
/// f64. Twin: `fn noise_normal_word` in `shaders/noise.wgsl`.
#[inline(always)]
pub fn normal_word(u: u32) -> f32 {
    normal_fixed(u) as f32 * SCALE
}

/// The deviate of channel `ch` at a tick (see the module doc). Exact: the same bits in f32
/// and f64. Twin: `fn noise_normal` in `shaders/noise.wgsl`.
#[inline(always)]
pub fn normal(base: u32, ch: u32) -> f32 {
    let u = mix(base.wrapping_add((ch * WORDS + 1).wrapping_mul(GOLDEN)));
    normal_word(u)
}

/// The marker in `shaders/noise.wgsl` after which [`wgsl_table`] goes.
pub const WGSL_TABLE_MARK: &str = "// NORMAL TABLE BEGIN\n";

/// `NORMAL_TABLE` as the WGSL declaration `const NOISE_NORMAL_TABLE = array<i32, 2049>(…);`
/// (eight numbers a row), written into the kernel source by `sim::gpu::shader_source`.
pub fn wgsl_table() -> String {
    format!(
        "const NOISE_NORMAL_TABLE = array<i32, {}>(\n{});\n",
        NORMAL_TABLE.len(),
        table_rows(&NORMAL_TABLE)
    )
}

/// A table's numbers as source rows, eight a row (the Rust file's and the shader's layout).
fn table_rows(t: &[i32]) -> String {
    t.chunks(8)
        .map(|c| {
            let row: Vec<String> = c.iter().map(|v| v.to_string()).collect();
            format!("    {},\n", row.join(", "))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use statrs::distribution::{ContinuousCDF, Normal};

    const PINNED: f32 = 52793.0;

    /// `n` draws (a multiple of 32) over ticks and channels of 8 plants of study `seed`.
    fn for_each_draw(n: usize, seed: u64, mut f: impl FnMut(f32)) {
        for sample in 0..8u64 {
            let k = key(seed, sample);
            for tick in 0..(n / 32) as u32 {
                let b = tick_base(k, tick);
                for ch in 0..4 {
                    f(normal(b, ch));
                }
            }
        }
    }

    fn draws(n: usize, seed: u64) -> Vec<f64> {
        let mut v = Vec::with_capacity(n);
        for_each_draw(n, seed, |z| v.push(z as f64));
        v
    }

    /// Upper tail probability of N(0, 1), accurate in relative terms far out.
    fn q(z: f64) -> f64 {
        0.5 * statrs::function::erf::erfc(z / std::f64::consts::SQRT_2)
    }

    /// `Φ⁻¹(1 − w)` for `w ∈ (0, ½]` in f64: statrs' inverse CDF polished by two Newton steps
    /// on the upper tail (relative accuracy of `erfc`, ~10⁻¹⁵, in the far tail too).
    fn upper_quantile(w: f64) -> f64 {
        let mut z = -Normal::standard().inverse_cdf(w);
        for _ in 0..2 {
            let phi = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
            z += (q(z) - w) / phi;
        }
        z
    }

    /// The table from the f64 inverse CDF (see `sim::normal_table`).
    fn table_from_inverse_cdf() -> Vec<i32> {
        let mut t: Vec<i32> = (0..32)
            .flat_map(|q| (0..64).map(move |j| (q, j)))
            .map(|(q, j)| {
                let w = 2f64.powi(q - 33) * (1.0 + j as f64 / 64.0);
                (upper_quantile(w) * 2_097_152.0).round() as i32
            })
            .collect();
        t.push(0);
        t
    }

    const WGSL_BEGIN: &str = "const NOISE_NORMAL_TABLE = array<i32, 2049>(\n";
    const WGSL_END: &str = ");\n// NORMAL TABLE END";
    const RUST_BEGIN: &str = "pub const NORMAL_TABLE: [i32; 2049] = [\n";

    /// The numbers of the shader's `NOISE_NORMAL_TABLE`.
    fn shader_table() -> Vec<i32> {
        let src = crate::sim::gpu::shader_source();
        let a = src.find(WGSL_BEGIN).expect("the shader declares the table") + WGSL_BEGIN.len();
        let b = a + src[a..].find(WGSL_END).expect("the table section ends");
        src[a..b]
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().expect("an integer literal"))
            .collect()
    }

    /// Writes `src/sim/normal_table.rs` from the f64 inverse CDF (the shader's table is
    /// written from it when the kernel source is built).
    #[test]
    #[ignore = "generator: run with --ignored to rewrite the table files"]
    fn regenerate_normal_table() {
        let rows = table_rows(&table_from_inverse_cdf());
        let root = env!("CARGO_MANIFEST_DIR");
        let splice = |path: &str, begin: &str, end: &str| {
            let path = format!("{root}/{path}");
            let src = std::fs::read_to_string(&path).unwrap();
            let a = src.find(begin).unwrap() + begin.len();
            let b = a + src[a..].find(end).unwrap();
            let out = format!("{}{rows}{}", &src[..a], &src[b..]);
            std::fs::write(&path, out).unwrap();
        };
        splice("src/sim/normal_table.rs", RUST_BEGIN, "];\n");
    }

    #[test]
    fn table_is_the_inverse_normal_cdf_rounded_and_the_shader_has_the_same_numbers() {
        let exact = table_from_inverse_cdf();
        assert_eq!(NORMAL_TABLE.len(), 2049);
        for (i, &t) in NORMAL_TABLE.iter().enumerate() {
            let (q, j) = ((i / 64) as i32, (i % 64) as f64);
            let w = 2f64.powi(q - 33) * (1.0 + j / 64.0);
            let z = if i == 2048 { 0.0 } else { upper_quantile(w) };
            // Within its fixed-point rounding (half a unit of 2⁻²¹, plus f64 slack).
            let err = (t as f64 - z * 2_097_152.0).abs();
            assert!(err <= 0.5 + 1e-6, "entry {i}: {t} vs {}", z * 2_097_152.0);
            assert_eq!(t, exact[i], "entry {i}");
        }
        // Decreasing, below 2²⁴ (exact in f32), neighbours closer than 2¹⁵ (no overflow).
        assert!(NORMAL_TABLE[0] < 1 << 24);
        assert!(NORMAL_TABLE
            .windows(2)
            .all(|p| p[0] > p[1] && p[0] - p[1] < 1 << 15));
        assert_eq!(
            shader_table(),
            NORMAL_TABLE.to_vec(),
            "shader table != Rust table"
        );
    }

    /// `P(|z| > t)` of the generator, exactly: `|z|` does not increase with `u mod 2³¹`
    /// (checked here), so the count is a binary search over the 2³¹ words of one sign.
    fn exact_tail(t: f64) -> f64 {
        let thr = (t * 2_097_152.0).floor() as i32;
        let (mut lo, mut hi) = (0u32, 1u32 << 31);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if normal_fixed(mid | 1 << 31) <= thr {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        lo as f64 / 2f64.powi(31)
    }

    #[test]
    fn cdf_and_tails_of_the_generator_are_those_of_the_standard_normal() {
        // Monotone: at every segment end (± a few words) and on a stride through the words.
        let mut prev = i32::MAX;
        let mut check = |m: u32| {
            let z = normal_fixed(m | 1 << 31);
            assert!(z <= prev, "word {m:#x}: {z} after {prev}");
            assert_eq!(normal_fixed(m), -z, "symmetric");
            prev = z;
        };
        for m in (0..1u32 << 31).step_by(4099) {
            check(m);
        }
        let mut ends: Vec<u32> = (0..32u32)
            .flat_map(|o| (0..64u32).map(move |j| ((64 + j) << 25) >> o >> 1))
            .flat_map(|m| (0..5u32).map(move |d| m.saturating_sub(2) + d))
            .filter(|&m| m < 1 << 31)
            .collect();
        ends.sort_unstable();
        ends.dedup();
        prev = i32::MAX;
        for m in ends {
            let z = normal_fixed(m | 1 << 31);
            assert!(z <= prev, "word {m:#x}");
            prev = z;
        }
        // The CDF: |F − Φ| < 5·10⁻⁶ on a grid of 0.002 (far below what a KS test sees).
        let mut worst = 0f64;
        for i in 1..3200 {
            let t = i as f64 * 0.002;
            worst = worst.max((exact_tail(t) - 2.0 * q(t)).abs() / 2.0);
        }
        assert!(worst < 5e-6, "max |F − Φ| = {worst:e}");
        // Tails to the discreteness of 2³² cells (one cell: 2⁻³¹ of P(|z| > t)).
        for t in [3.0, 4.0, 5.0, 6.0] {
            let (got, want) = (exact_tail(t), 2.0 * q(t));
            let tol = 2e-4 * want + 2f64.powi(-31);
            assert!((got - want).abs() < tol, "P(|z|>{t}) = {got:e} vs {want:e}");
        }
        // The range: ±6.33796 at the extreme words.
        assert_eq!(normal_fixed(1 << 31), NORMAL_TABLE[0]);
        assert_eq!(normal_fixed(0), -NORMAL_TABLE[0]);
        assert!((normal_word(1 << 31) as f64 - upper_quantile(2f64.powi(-33))).abs() < 5e-7);
    }

    #[test]
    fn ks_test_against_the_standard_normal_on_ten_million_draws() {
        let n = 10_000_000;
        let phi = Normal::standard();
        for seed in [7, 2024] {
            let mut x = draws(n, seed);
            x.sort_unstable_by(f64::total_cmp);
            let nf = n as f64;
            let mut d = 0f64;
            // Ties (the deviates are on a 2⁻²¹ grid): compare at the ends of each run.
            let mut i = 0;
            while i < n {
                let mut j = i;
                while j + 1 < n && x[j + 1] == x[i] {
                    j += 1;
                }
                let f = phi.cdf(x[i]);
                d = d
                    .max((f - i as f64 / nf).abs())
                    .max(((j + 1) as f64 / nf - f).abs());
                i = j + 1;
            }
            let crit = 1.63 / nf.sqrt();
            eprintln!("seed {seed}: KS D = {d:.3e} (1 % critical value {crit:.3e})");
            assert!(d < crit, "seed {seed}: KS D = {d:e} ≥ {crit:e}");
        }
    }

    #[test]
    fn tail_frequencies_of_a_hundred_million_draws() {
        let n = 100_000_000;
        let ts = [3.0f32, 4.0, 5.0];
        let mut k = [0u64; 3];
        for_each_draw(n, 11, |z| {
            for (c, t) in k.iter_mut().zip(ts) {
                *c += (z.abs() > t) as u64;
            }
        });
        for (c, t) in k.iter().zip(ts) {
            let p = 2.0 * q(t as f64);
            let (mean, sd) = (n as f64 * p, (n as f64 * p * (1.0 - p)).sqrt());
            eprintln!("P(|z|>{t}): {c} of {n} (expected {mean:.1} ± {sd:.1})");
            // 99 % two-sided binomial bound (normal approximation, continuity 1).
            assert!(
                (*c as f64 - mean).abs() <= 2.576 * sd + 1.0,
                "P(|z|>{t}): {c}"
            );
        }
    }

    #[test]
    fn mean_variance_and_lag_correlation_of_a_million_draws() {
        let n = 1_000_000;
        let x = draws(n, 7);
        assert_eq!(x.len(), n);
        let nf = n as f64;
        let mean = x.iter().sum::<f64>() / nf;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (nf - 1.0);
        // Standard errors: 1/√n = 10⁻³ for the mean, √(2/n) = 1.4·10⁻³ for the variance.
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
        // Fourth moment: 3 for a Gaussian (standard error √(24/n) ≈ 5·10⁻³).
        let m4 = x.iter().map(|v| (v - mean).powi(4)).sum::<f64>() / nf / (var * var);
        assert!((m4 - 3.0).abs() < 0.03, "kurtosis {m4}");
        // The tail: P(|z| > 2) = 0.0455 for a Gaussian.
        let tail = x.iter().filter(|v| v.abs() > 2.0).count() as f64 / nf;
        assert!((tail - 0.0455).abs() < 1.5e-3, "P(|z|>2) = {tail}");
    }

    #[test]
    fn draws_are_exact_dyadic_and_the_same_in_f32_and_f64() {
        let words = (0..100_000u32)
            .map(|t| normal(tick_base(key(3, 11), t), t % 4))
            .chain([0, 1, 0x7fff_ffff, 1 << 31, u32::MAX].map(normal_word));
        for z in words {
            // A multiple of 2⁻²¹ with |z| ≤ 6.33796, the same number in f32 and f64.
            let scaled = z as f64 * 2_097_152.0;
            assert_eq!(scaled, scaled.round());
            assert!(scaled.abs() <= NORMAL_TABLE[0] as f64);
            assert_eq!((z as f64) as f32, z);
        }
    }

    #[test]
    fn replicate_keys_differ_and_replicate_zero_is_the_sample_key() {
        let mut seen = std::collections::HashSet::new();
        for sample in 0..64u64 {
            assert_eq!(replicate_key(5, sample, 0), key(5, sample));
            for r in 0..16u64 {
                assert!(seen.insert(replicate_key(5, sample, r)), "{sample} {r}");
            }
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
        assert_eq!(normal(tick_base(key(1, 0), 0), 0) * 2_097_152.0, PINNED);
    }
}
