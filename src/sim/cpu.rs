//! The CPU backend: rayon across plants, the generic law of `sim::step` in f32 or f64.
//!
//! Every plant is stepped from `k = 0` to the horizon independently, so results do not
//! depend on the thread count or on how rayon splits the batch.

use super::{step, Backend, Batch, Metrics, SimError, State, StepConsts};
use crate::model::kinematics::RefSample;
use crate::real::Real;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicU64, Ordering};

/// Floating-point precision of a CPU run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F32,
    F64,
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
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
            let mut st = State::initial(&plant, &gains);
            for k in 0..batch.steps as usize {
                step(
                    &c,
                    &plant,
                    &gains,
                    &mut st,
                    k as u32,
                    &refs[2 * k],
                    &refs[2 * k + 1],
                    &refs[2 * k + 2],
                );
            }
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
