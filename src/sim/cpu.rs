//! The CPU backend: rayon across plants, the generic law of `sim::step` in f32 or f64.
//!
//! Every plant is stepped from `k = 0` to the horizon independently, so results do not
//! depend on the thread count or on how rayon splits the batch.

use super::{step, Backend, Batch, Metrics, SimError, State, StepConsts};
use crate::control::Gains;
use crate::model::kinematics::RefSample;
use crate::model::Plant;
use crate::real::{f32x8, Real};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicU64, Ordering};

/// Floating-point precision of a CPU run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F32,
    F64,
    /// f32 in SIMD lanes: eight plants per `f32x8`, the same generic step.
    F32x8,
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
            Precision::F32x8 => "f32x8",
        })
    }
}

/// The CPU backend. `threads = None` uses rayon's global pool.
#[derive(Debug, Clone)]
pub struct CpuBackend {
    pub precision: Precision,
    pub threads: Option<usize>,
}

impl CpuBackend {
    pub fn new(precision: Precision) -> Self {
        CpuBackend {
            precision,
            threads: None,
        }
    }
}

/// One plant (or one SIMD pack) from `k = 0` over `steps` steps of a reference table in `T`
/// (sampled at every half step).
fn run_plant<T: Real>(
    c: &StepConsts<T>,
    plant: &Plant<T>,
    gains: &Gains<T>,
    refs: &[RefSample<T>],
    steps: u64,
) -> State<T> {
    let mut st = State::initial(plant, gains);
    for k in 0..steps as usize {
        step(
            c,
            plant,
            gains,
            &mut st,
            k as u32,
            &refs[2 * k],
            &refs[2 * k + 1],
            &refs[2 * k + 2],
        );
    }
    st
}

/// Run every plant of the batch in scalar `T`.
pub fn run_scalar<T: Real>(batch: &Batch, progress: &(dyn Fn(u64) + Sync)) -> Vec<Metrics> {
    let c = StepConsts::<T>::of(batch);
    let refs: Vec<RefSample<T>> = batch
        .reference
        .points
        .iter()
        .map(RefSample::from_point)
        .collect();
    let done = AtomicU64::new(0);
    (0..batch.plants.len())
        .into_par_iter()
        .map(|i| {
            let plant = batch.plants[i].to::<T>();
            let gains = batch.controller_for(i).to::<T>();
            let st = run_plant(&c, &plant, &gains, &refs, batch.steps);
            let d = done.fetch_add(batch.steps, Ordering::Relaxed) + batch.steps;
            progress(d);
            {
                let g = &batch.controller_for(i).gains;
                Metrics::from_state(&st, 0, batch.steps, batch.dt, &g.theta0, g.mu0)
            }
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
        let go = || match self.precision {
            Precision::F32 => run_scalar::<f32>(batch, progress),
            Precision::F64 => run_scalar::<f64>(batch, progress),
            Precision::F32x8 => run_simd(batch, progress),
        };
        Ok(match self.threads {
            None => go(),
            Some(n) => rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| SimError::Invalid(format!("thread pool: {e}")))?
                .install(go),
        })
    }
}

/// A `#[repr(C)]` struct whose fields are all `f32` (`Self`) and its twin with every field an
/// `f32x8` (`Wide`): lane `l` of field `j` of the wide struct is field `j` of the `l`-th
/// scalar struct.
///
/// # Safety
/// Both types must be `#[repr(C)]`, consist only of `f32` (resp. `f32x8`) fields in the same
/// order, and have no padding, so that `size_of::<Wide>() == 8 * size_of::<Self>()`.
unsafe trait Lanes: Copy {
    type Wide: Copy;
    fn pack(xs: &[Self; 8]) -> Self::Wide {
        let n = std::mem::size_of::<Self>() / 4;
        assert_eq!(
            std::mem::size_of::<Self::Wide>(),
            8 * std::mem::size_of::<Self>()
        );
        assert_eq!(std::mem::size_of::<Self>() % 4, 0);
        let mut out = std::mem::MaybeUninit::<Self::Wide>::uninit();
        let dst = out.as_mut_ptr() as *mut f32;
        for (l, x) in xs.iter().enumerate() {
            let src = x as *const Self as *const f32;
            for j in 0..n {
                // SAFETY: j < n and j·8 + l < 8n, inside both objects (trait contract).
                unsafe { *dst.add(j * 8 + l) = *src.add(j) };
            }
        }
        // SAFETY: every f32 of the wide struct was written above.
        unsafe { out.assume_init() }
    }
}
// SAFETY: `Plant`, `Gains` and `RefSample` are `#[repr(C)]` with only `T` fields (arrays of
// `T` included) and no padding for `T = f32` or `f32x8` (asserted by `pack` at run time).
unsafe impl Lanes for Plant<f32> {
    type Wide = Plant<f32x8>;
}
unsafe impl Lanes for Gains<f32> {
    type Wide = Gains<f32x8>;
}
unsafe impl Lanes for RefSample<f32> {
    type Wide = RefSample<f32x8>;
}

/// Every plant of the batch, eight per SIMD pack (the last pack padded with copies of the
/// last plant, whose results are dropped). Same generic `step` as the scalar path.
pub fn run_simd(batch: &Batch, progress: &(dyn Fn(u64) + Sync)) -> Vec<Metrics> {
    let c = StepConsts::<f32x8>::of(batch);
    let refs: Vec<RefSample<f32x8>> = batch
        .reference
        .points
        .iter()
        .map(|p| {
            let r = RefSample::<f32>::from_point(p);
            RefSample::pack(&[r; 8])
        })
        .collect();
    let n = batch.plants.len();
    let done = AtomicU64::new(0);
    let packs: Vec<Vec<Metrics>> = (0..n.div_ceil(8))
        .into_par_iter()
        .map(|g| {
            let idx: [usize; 8] = std::array::from_fn(|l| (g * 8 + l).min(n - 1));
            let plant = Plant::pack(&idx.map(|i| batch.plants[i].to::<f32>()));
            let gains = Gains::pack(&idx.map(|i| batch.controller_for(i).to::<f32>()));
            let st = run_plant(&c, &plant, &gains, &refs, batch.steps);
            let lanes = (n - g * 8).min(8);
            let d = done.fetch_add(batch.steps * lanes as u64, Ordering::Relaxed);
            progress(d + batch.steps * lanes as u64);
            (0..lanes)
                .map(|l| {
                    let gs = &batch.controller_for(idx[l]).gains;
                    Metrics::from_state(&st, l, batch.steps, batch.dt, &gs.theta0, gs.mu0)
                })
                .collect()
        })
        .collect();
    packs.into_iter().flatten().collect()
}
