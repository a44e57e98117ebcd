//! The machine's f32 floor, measured rather than assumed: the peak rate of fused
//! multiply-adds on the widest SIMD lanes the build has, on one thread and on every thread,
//! and what it implies for plant-steps/s given the counted work of one step.

use super::opcount::Ops;
#[cfg(target_arch = "x86_64")]
use crate::real::x86::{f32x16, f32x8};
use crate::real::{Isa, Portable};
use std::time::Instant;

/// Independent FMA chains per thread: enough to cover the FMA latency (4 cycles) on two
/// FMA ports with room to spare.
const CHAINS: usize = 12;

/// Flop-equivalents of one special-function call, counted from the code the SIMD path runs:
/// `wide`'s `sin_cos` (one range reduction, both polynomials; `sin` or `cos` alone costs the
/// same) is 26 flops, the lean `exp_nonpos` 22 (FMA = 2 flops).
pub const SIN_COS_FLOPS: u64 = 26;
pub const EXP_FLOPS: u64 = 22;

/// Flop-equivalents of one step: its add, mul, div and sqrt plus the weighted special
/// functions.
pub fn flop_equivalents(o: &Ops) -> u64 {
    o.flops() + SIN_COS_FLOPS * (o.sin + o.cos + o.sincos) + EXP_FLOPS * o.exp
}

macro_rules! fma_chains {
    ($name:ident, $t:ty, $lanes:expr, $($feat:literal)?) => {
        /// `iters` rounds of `CHAINS` dependent-chain FMAs; returns a value so nothing is
        /// optimized away.
        ///
        /// # Safety
        /// The CPU must have the function's target features.
        #[inline(never)]
        $(#[target_feature(enable = $feat)])?
        unsafe fn $name(iters: u64) -> f32 {
            let m = std::hint::black_box(<$t>::splat(0.999_999_9));
            let c = std::hint::black_box(<$t>::splat(1e-7));
            let mut a = [<$t>::splat(1.0); CHAINS];
            for _ in 0..iters {
                for x in a.iter_mut() {
                    *x = x.mul_add(m, c);
                }
            }
            a.iter().fold(<$t>::splat(0.0), |s, x| s + *x).reduce_add()
        }
    };
}
#[cfg(target_arch = "x86_64")]
fma_chains!(chains16, f32x16, 16, "avx512f,avx2,fma");
#[cfg(target_arch = "x86_64")]
fma_chains!(chains8, f32x8, 8, "avx2,fma");
fma_chains!(chains_portable, Portable<8>, 8,);

/// [`CHAINS`] FMA chains of `iters` rounds on the widest lanes of `isa`, and their lanes.
fn chains(isa: Isa, iters: u64) -> (f32, usize) {
    assert!(isa <= Isa::hardware());
    match isa {
        // SAFETY: the CPU has the instructions (asserted above).
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => (unsafe { chains16(iters) }, 16),
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => (unsafe { chains8(iters) }, 8),
        // SAFETY: no target features.
        _ => (unsafe { chains_portable(iters) }, 8),
    }
}

/// Peak f32 rate of the widest lanes this CPU runs ([`Isa::current`]: sixteen lanes with
/// AVX-512, else eight), GFLOP/s, with `threads` threads running at once (best of three).
pub fn peak_gflops(threads: usize) -> f64 {
    let isa = Isa::current();
    let lanes = chains(isa, 1).1;
    let iters: u64 = 50_000_000;
    let mut best = 0.0f64;
    for _ in 0..3 {
        let t = Instant::now();
        let sum: f32 = std::thread::scope(|s| {
            let hs: Vec<_> = (0..threads)
                .map(|_| s.spawn(move || chains(isa, iters).0))
                .collect();
            hs.into_iter().map(|h| h.join().unwrap_or(0.0)).sum()
        });
        let secs = t.elapsed().as_secs_f64();
        std::hint::black_box(sum);
        let flops = threads as f64 * iters as f64 * CHAINS as f64 * lanes as f64 * 2.0;
        best = best.max(flops / secs / 1e9);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chains_compute_the_fixed_point() {
        // x ← 0.9999999 x + 1e-7 stays at 1 from 1: the loop really runs the arithmetic.
        for isa in [Isa::Portable, Isa::Avx2, Isa::Avx512] {
            if isa > Isa::hardware() {
                println!("skipped on this CPU: {}", isa.name());
                continue;
            }
            let (v, lanes) = chains(isa, 1000);
            let v = v / (CHAINS as f32 * lanes as f32);
            assert!((v - 1.0).abs() < 1e-5, "{}: {v}", isa.name());
        }
    }

    #[test]
    fn flop_equivalents_weigh_the_special_functions() {
        let o = Ops {
            add: 3,
            mul: 2,
            div: 1,
            sqrt: 1,
            sin: 1,
            cos: 0,
            sincos: 2,
            exp: 5,
            other: 9,
        };
        assert_eq!(flop_equivalents(&o), 7 + 3 * SIN_COS_FLOPS + 5 * EXP_FLOPS);
    }
}
