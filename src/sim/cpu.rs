//! The CPU backend: rayon across plants, the generic law of `sim::step` in f32 or f64.
//!
//! Every plant is stepped from `k = 0` to the horizon independently, so results do not
//! depend on the thread count or on how rayon splits the batch.

use super::{step, stop, Backend, Batch, Metrics, SimError, State, StepConsts};
use crate::control::Gains;
use crate::model::kinematics::RefSample;
use crate::model::Plant;
#[cfg(target_arch = "x86_64")]
use crate::real::x86;
use crate::real::{Isa, Portable, Real};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicU64, Ordering};

/// Floating-point precision of a CPU run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F32,
    F64,
    /// f32 in SIMD lanes: eight plants per pack (one AVX register with AVX2 + FMA), the
    /// same generic step.
    F32x8,
    /// f32 in SIMD lanes: sixteen plants per pack (one AVX-512 register; without AVX-512,
    /// sixteen lanes in an AVX2 function), the same generic step.
    F32x16,
}

impl Precision {
    /// The widest SIMD lanes this CPU runs ([`Isa::current`]): `f32x16` with AVX-512
    /// (measured 1.47× the `f32x8` path per core on an AVX-512 machine), `f32x8` otherwise.
    pub fn simd() -> Precision {
        if Isa::current() == Isa::Avx512 {
            Precision::F32x16
        } else {
            Precision::F32x8
        }
    }

    /// Plants stepped at once: 1 for the scalar precisions, the lane count for SIMD.
    pub fn lanes(&self) -> usize {
        match self {
            Precision::F32 | Precision::F64 => 1,
            Precision::F32x8 => 8,
            Precision::F32x16 => 16,
        }
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
            Precision::F32x8 => "f32x8",
            Precision::F32x16 => "f32x16",
        })
    }
}

/// The CPU backend. `threads = None` uses rayon's global pool; `isa = None` the
/// instructions [`Isa::detect`] picks (every choice gives the same bits).
#[derive(Debug, Clone)]
pub struct CpuBackend {
    pub precision: Precision,
    pub threads: Option<usize>,
    pub isa: Option<Isa>,
}

impl CpuBackend {
    pub fn new(precision: Precision) -> Self {
        CpuBackend {
            precision,
            threads: None,
            isa: None,
        }
    }

    /// This backend on the instructions of `isa` (which the CPU must have).
    pub fn on(self, isa: Isa) -> Self {
        CpuBackend {
            isa: Some(isa),
            ..self
        }
    }
}

/// One plant (or one SIMD pack) from `k = 0` over `steps` steps of a reference table
/// (sampled at every half step); `at` turns an entry into the sample in `T`. Inlined
/// whole into the functions of `run_plant_for!`, so that it is compiled for their
/// instructions.
#[inline(always)]
fn run_plant<T: Real, R>(
    c: &StepConsts<T>,
    plant: &Plant<T>,
    gains: &Gains<T>,
    refs: &[R],
    at: impl Fn(&R) -> RefSample<T>,
    steps: u64,
) -> State<T> {
    let mut st = State::initial_at(plant, gains, c, &at(&refs[0]));
    for k in 0..steps as usize {
        step(
            c,
            plant,
            gains,
            &mut st,
            k as u32,
            &at(&refs[2 * k]),
            &at(&refs[2 * k + 1]),
            &at(&refs[2 * k + 2]),
        );
    }
    st
}

/// `$name`: [`run_plant`] compiled for the target features `$feat`.
///
/// # Safety
/// The CPU must have them.
macro_rules! run_plant_for {
    ($name:ident, $feat:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feat)]
        unsafe fn $name<T: Real, R>(
            c: &StepConsts<T>,
            plant: &Plant<T>,
            gains: &Gains<T>,
            refs: &[R],
            at: impl Fn(&R) -> RefSample<T>,
            steps: u64,
        ) -> State<T> {
            run_plant(c, plant, gains, refs, at, steps)
        }
    };
}
run_plant_for!(run_plant_avx2, "avx2,fma");
run_plant_for!(run_plant_avx512, "avx512f,avx2,fma");

/// A scalar or lane type, and the instructions its [`run_plant`] is compiled for.
trait Compiled: Real {
    /// [`run_plant`] compiled for `isa` (scalars and portable lanes: AVX2 + FMA, or the
    /// baseline) or for the instructions the lane type is made of (`x86` lanes: their own).
    /// The CPU must have them (checked).
    #[inline(always)]
    fn run_plant_on<R>(
        isa: Isa,
        c: &StepConsts<Self>,
        plant: &Plant<Self>,
        gains: &Gains<Self>,
        refs: &[R],
        at: impl Fn(&R) -> RefSample<Self>,
        steps: u64,
    ) -> State<Self> {
        assert!(isa <= Isa::hardware(), "{} on a CPU without it", isa.name());
        match isa {
            // SAFETY: the CPU has AVX2 and FMA (asserted above).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 | Isa::Avx512 => unsafe { run_plant_avx2(c, plant, gains, refs, at, steps) },
            _ => run_plant(c, plant, gains, refs, at, steps),
        }
    }
}
impl Compiled for f32 {}
impl Compiled for f64 {}
impl Compiled for Portable<8> {}
impl Compiled for Portable<16> {}
/// The `x86` lanes run on the instructions they are made of, whatever the `isa` asked.
macro_rules! compiled_x86 {
    ($t:ty, $needs:expr, $run:ident) => {
        #[cfg(target_arch = "x86_64")]
        impl Compiled for $t {
            #[inline(always)]
            fn run_plant_on<R>(
                _: Isa,
                c: &StepConsts<Self>,
                plant: &Plant<Self>,
                gains: &Gains<Self>,
                refs: &[R],
                at: impl Fn(&R) -> RefSample<Self>,
                steps: u64,
            ) -> State<Self> {
                assert!(
                    Isa::hardware() >= $needs,
                    "{} lanes on a CPU without them",
                    $needs.name()
                );
                // SAFETY: the CPU has the instructions (asserted above).
                unsafe { $run(c, plant, gains, refs, at, steps) }
            }
        }
    };
}
compiled_x86!(x86::f32x8, Isa::Avx2, run_plant_avx2);
compiled_x86!(x86::f32x16, Isa::Avx512, run_plant_avx512);

/// Every lane the same sample (broadcast loads).
#[inline(always)]
fn splat<W: Wide>(r: &RefSample<f32>) -> RefSample<W> {
    RefSample {
        q: broadcast(r.q),
        qd: broadcast(r.qd),
        qdd: broadcast(r.qdd),
        trig: broadcast(r.trig),
        q_lo: broadcast(r.q_lo),
        qd_diff: broadcast(r.qd_diff),
    }
}

/// Each value to every lane: a loop, not `map` with a closure (see `per_joint!`).
#[inline(always)]
fn broadcast<W: Wide, const N: usize>(a: [f32; N]) -> [W; N] {
    let mut out = [W::c(0.0); N];
    for (o, v) in out.iter_mut().zip(a) {
        *o = W::c(v as f64);
    }
    out
}

/// Run every plant of the batch in scalar `T`, compiled for `isa` (its fused multiply-adds
/// one instruction with FMA, the C library's `fma` without; the same bits).
fn run_scalar<T: Compiled>(
    batch: &Batch,
    isa: Isa,
    progress: &(dyn Fn(u64) + Sync),
) -> Option<Vec<Metrics>> {
    let c = StepConsts::<T>::of(batch);
    let refs: Vec<RefSample<T>> = batch
        .reference
        .table(batch.reference.points.len(), batch.mode.code());
    let done = AtomicU64::new(0);
    (0..batch.plants.len())
        .into_par_iter()
        .map(|i| {
            if stop::requested() {
                return None;
            }
            let plant = batch.plant::<T>(i);
            let gains = batch.controller_for(i).to::<T>();
            let st = T::run_plant_on(isa, &c, &plant, &gains, &refs, |r| *r, batch.steps);
            let d = done.fetch_add(batch.steps, Ordering::Relaxed) + batch.steps;
            progress(d);
            let g = &batch.controller_for(i).gains;
            Some(Metrics::from_state(
                &st,
                0,
                batch.steps,
                batch.dt,
                batch.mode.code().max(1),
                &g.theta0,
                g.mu0,
            ))
        })
        .collect()
}

impl Backend for CpuBackend {
    fn name(&self) -> String {
        format!("cpu-{}", self.precision)
    }

    fn run(
        &self,
        batch: &Batch,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Metrics>, SimError> {
        batch.check()?;
        let isa = match self.isa {
            Some(isa) if isa > Isa::hardware() => {
                return Err(SimError::Invalid(format!(
                    "this CPU has no {} (the widest it has is {})",
                    isa.name(),
                    Isa::hardware().name()
                )))
            }
            Some(isa) => isa,
            None => Isa::detect().map_err(SimError::Invalid)?,
        };
        let go = || match self.precision {
            Precision::F32 => run_scalar::<f32>(batch, isa.min(Isa::Avx2), progress),
            Precision::F64 => run_scalar::<f64>(batch, isa.min(Isa::Avx2), progress),
            #[cfg(target_arch = "x86_64")]
            Precision::F32x8 if isa >= Isa::Avx2 => {
                run_simd::<x86::f32x8>(batch, Isa::Avx2, progress)
            }
            Precision::F32x8 => run_simd::<Portable<8>>(batch, isa, progress),
            #[cfg(target_arch = "x86_64")]
            Precision::F32x16 if isa == Isa::Avx512 => {
                run_simd::<x86::f32x16>(batch, isa, progress)
            }
            Precision::F32x16 => run_simd::<Portable<16>>(batch, isa, progress),
        };
        let out = match self.threads {
            None => go(),
            Some(n) => rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| SimError::Invalid(format!("thread pool: {e}")))?
                .install(go),
        };
        out.ok_or(SimError::Interrupted)
    }
}

/// A SIMD lane type that is exactly `LANES` f32 in a row (no padding).
///
/// # Safety
/// `size_of::<Self>() == 4 * Self::LANES` and lane `l` is the `l`-th f32 in memory.
unsafe trait Wide: Compiled {}
// SAFETY: `Portable<N>` is `[f32; N]` (transparent); `__m256` / `__m512` are eight /
// sixteen f32 in lane order.
unsafe impl Wide for Portable<8> {}
unsafe impl Wide for Portable<16> {}
#[cfg(target_arch = "x86_64")]
unsafe impl Wide for x86::f32x8 {}
#[cfg(target_arch = "x86_64")]
unsafe impl Wide for x86::f32x16 {}

/// A `#[repr(C)]` struct whose fields are all `f32` (`Self`) and its twin with every field a
/// lane type `W` (`Out`): lane `l` of field `j` of the wide struct is field `j` of the `l`-th
/// scalar struct.
///
/// # Safety
/// Both types must be `#[repr(C)]`, consist only of `f32` (resp. `W`) fields in the same
/// order, and have no padding, so that `size_of::<Out>() == W::LANES * size_of::<Self>()`.
unsafe trait Lanes<W: Wide>: Copy {
    type Out: Copy;
    fn pack(xs: &[Self]) -> Self::Out {
        let lanes = W::LANES;
        let n = std::mem::size_of::<Self>() / 4;
        assert_eq!(xs.len(), lanes);
        assert_eq!(
            std::mem::size_of::<Self::Out>(),
            lanes * std::mem::size_of::<Self>()
        );
        assert_eq!(std::mem::size_of::<Self>() % 4, 0);
        let mut out = std::mem::MaybeUninit::<Self::Out>::uninit();
        let dst = out.as_mut_ptr() as *mut f32;
        for (l, x) in xs.iter().enumerate() {
            let src = x as *const Self as *const f32;
            for j in 0..n {
                // SAFETY: j < n and j·lanes + l < lanes·n, inside both objects (contract).
                unsafe { *dst.add(j * lanes + l) = *src.add(j) };
            }
        }
        // SAFETY: every f32 of the wide struct was written above.
        unsafe { out.assume_init() }
    }
}
// SAFETY: `Plant` and `Gains` are `#[repr(C)]` with only `T` fields (arrays of `T` included)
// and no padding for `T = f32` or a `Wide` type (asserted by `pack` at run time).
unsafe impl<W: Wide> Lanes<W> for Plant<f32> {
    type Out = Plant<W>;
}
unsafe impl<W: Wide> Lanes<W> for Gains<f32> {
    type Out = Gains<W>;
}

/// Every plant of the batch, `W::LANES` per SIMD pack (the last pack padded with copies of
/// the last plant, whose results are dropped). Same generic `step` as the scalar path. The
/// reference table stays in f32 (56 B per sample, shared) and is broadcast to the lanes as
/// it is read.
/// `isa`: the instructions the step is compiled for (those `W` needs, or more).
#[allow(private_bounds)]
fn run_simd<W: Wide>(
    batch: &Batch,
    isa: Isa,
    progress: &(dyn Fn(u64) + Sync),
) -> Option<Vec<Metrics>>
where
    Plant<f32>: Lanes<W, Out = Plant<W>>,
    Gains<f32>: Lanes<W, Out = Gains<W>>,
{
    let lanes = W::LANES;
    let c = StepConsts::<W>::of(batch);
    let refs: Vec<RefSample<f32>> = batch
        .reference
        .table(batch.reference.points.len(), batch.mode.code());
    let n = batch.plants.len();
    let done = AtomicU64::new(0);
    let packs: Option<Vec<Vec<Metrics>>> = (0..n.div_ceil(lanes))
        .into_par_iter()
        .map(|g| {
            if stop::requested() {
                return None;
            }
            let idx: Vec<usize> = (0..lanes).map(|l| (g * lanes + l).min(n - 1)).collect();
            let ps: Vec<Plant<f32>> = idx.iter().map(|&i| batch.plant::<f32>(i)).collect();
            let gs: Vec<Gains<f32>> = idx
                .iter()
                .map(|&i| batch.controller_for(i).to::<f32>())
                .collect();
            let plant = <Plant<f32> as Lanes<W>>::pack(&ps);
            let gains = <Gains<f32> as Lanes<W>>::pack(&gs);
            let st = W::run_plant_on(isa, &c, &plant, &gains, &refs, splat::<W>, batch.steps);
            let live = (n - g * lanes).min(lanes);
            let d = done.fetch_add(batch.steps * live as u64, Ordering::Relaxed);
            progress(d + batch.steps * live as u64);
            let records = (0..live)
                .map(|l| {
                    let gs = &batch.controller_for(idx[l]).gains;
                    Metrics::from_state(
                        &st,
                        l,
                        batch.steps,
                        batch.dt,
                        batch.mode.code().max(1),
                        &gs.theta0,
                        gs.mu0,
                    )
                })
                .collect();
            Some(records)
        })
        .collect();
    Some(packs?.into_iter().flatten().collect())
}
