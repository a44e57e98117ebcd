//! Choosing a backend: `auto` takes a GPU adapter when there is one and otherwise says in one
//! line that it runs on the CPU; `gpu` insists on one; `cpu` never looks.
//!
//! A software adapter (Mesa's llvmpipe / lavapipe: device type `Cpu`) is not a GPU: on the
//! same cores the SIMD CPU path is faster (BENCHMARKS.md), so `auto` passes it over unless
//! `--adapter` names it; `--backend gpu` uses it.

use crate::sim::cpu::{CpuBackend, Precision};
use crate::sim::Backend;

/// `--backend`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendChoice {
    Auto,
    Gpu,
    Cpu,
}

/// One adapter as `afsmc devices` lists it.
#[derive(Debug, Clone)]
pub struct AdapterLine {
    pub describe: String,
    pub picked: bool,
}

/// Build the backend; the second value is a one-line notice for the user (a fallback).
pub fn select(
    choice: BackendChoice,
    adapter: Option<&str>,
    precision: Precision,
) -> anyhow::Result<(Box<dyn Backend>, Option<String>)> {
    let cpu = || Box::new(CpuBackend::new(precision)) as Box<dyn Backend>;
    match choice {
        BackendChoice::Cpu => Ok((cpu(), None)),
        BackendChoice::Gpu => Ok((gpu(adapter)?, None)),
        BackendChoice::Auto => match crate::sim::gpu::GpuContext::new(adapter) {
            Ok(ctx) if ctx.adapter().device_type == "Cpu" && adapter.is_none() => Ok((
                cpu(),
                Some(format!(
                    "only a software GPU adapter ({}, {}) found; running on the CPU ({precision}), \
                     which is faster here (--backend gpu forces the adapter)",
                    ctx.adapter().name,
                    ctx.adapter().backend
                )),
            )),
            Ok(ctx) => Ok((
                Box::new(crate::sim::gpu::GpuBackend::new(std::sync::Arc::new(ctx))),
                None,
            )),
            Err(e) => Ok((
                cpu(),
                Some(format!(
                    "no usable GPU adapter ({e}); running on the CPU ({precision})"
                )),
            )),
        },
    }
}

fn gpu(adapter: Option<&str>) -> anyhow::Result<Box<dyn Backend>> {
    let ctx = crate::sim::gpu::GpuContext::new(adapter)?;
    Ok(Box::new(crate::sim::gpu::GpuBackend::new(
        std::sync::Arc::new(ctx),
    )))
}

/// The adapters wgpu sees, with the one `auto` picks marked.
pub fn list_adapters(filter: Option<&str>) -> Vec<AdapterLine> {
    crate::sim::gpu::list_adapters_with(filter)
        .into_iter()
        .map(|a| AdapterLine {
            describe: format!(
                "{} [{}; {}; driver {} {}]",
                a.name, a.backend, a.device_type, a.driver, a.driver_info
            ),
            picked: a.selected,
        })
        .collect()
}

/// The CPU features this binary was compiled to use everywhere (the opt-in
/// `RUSTFLAGS='-C target-cpu=native'`) that the CPU running it lacks. Such a binary built on
/// an AVX-512 login node would otherwise die with an illegal instruction on an older compute
/// node; `main` checks this first and says what to do instead. The default build enables
/// no such feature: it picks its SIMD instructions at start (`real::Isa`).
pub fn missing_cpu_features() -> Vec<&'static str> {
    #[allow(unused_mut)]
    let mut missing = Vec::new();
    #[cfg(target_arch = "x86_64")]
    {
        macro_rules! check {
            ($($f:tt),*) => {
                $(
                    if cfg!(target_feature = $f) && !std::arch::is_x86_feature_detected!($f) {
                        missing.push($f);
                    }
                )*
            };
        }
        check!(
            "sse3", "ssse3", "sse4.1", "sse4.2", "popcnt", "avx", "avx2", "fma", "bmi1", "bmi2",
            "lzcnt", "f16c", "avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"
        );
    }
    missing
}
