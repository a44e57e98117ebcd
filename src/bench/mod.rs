//! Throughput: plant-steps per second (plants × RK4 steps / wall time) of each backend side by
//! side in one run, on the same batch (the paper-mc plants: ±20 % masses and inertias,
//! perturbed disturbances). GPU pipeline creation, uploads and read-back are reported apart
//! from stepping.

pub mod effects;
pub mod opcount;
pub mod peak;

use crate::control::ControllerKind;
use crate::sim::cpu::{CpuBackend, Precision};
use crate::sim::gpu::{GpuBackend, GpuContext};
use crate::sim::{Backend, Batch};
use crate::study::Study;
pub use effects::Effects;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

/// One measurement.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRecord {
    pub backend: String,
    pub adapter: String,
    pub controller: String,
    pub precision: String,
    pub plants: usize,
    pub steps: u64,
    /// Wall time of the run (GPU: upload + stepping + read-back), s.
    pub seconds: f64,
    pub plant_steps_per_s: f64,
    /// GPU only: pipeline creation (once per context), uploads, stepping, read-back, s.
    pub pipeline_s: Option<f64>,
    pub upload_s: Option<f64>,
    pub stepping_s: Option<f64>,
    pub readback_s: Option<f64>,
    /// Stepping-only rate (GPU), plant-steps/s.
    pub stepping_plant_steps_per_s: Option<f64>,
    /// GPU only: invocations per workgroup.
    pub workgroup_size: Option<u32>,
    pub threads: usize,
    // ---- The GPU dispatch
    /// GPU only: steps asked per dispatch (`gpu:C`; the default otherwise) and dispatches
    /// issued (after the host's caps, see `sim::gpu::guard`).
    pub chunk_steps: Option<u32>,
    pub dispatches: Option<usize>,
}

/// The bench batch: `n` plants of the embedded paper-mc study, `steps` steps at its dt.
pub fn bench_batch(n: usize, steps: u64, kind: ControllerKind) -> anyhow::Result<Batch> {
    let study = Study::from_toml(include_str!("../../studies/paper-mc.toml"))
        .map_err(|e| anyhow::anyhow!("embedded paper-mc: {e}"))?;
    study_batch(study, n, steps, kind, |_| {})
}

/// `n` plants of `study` (each passed through `edit`), `steps` steps at its dt, under its
/// first controller with the law `kind`.
pub fn study_batch(
    mut study: Study,
    n: usize,
    steps: u64,
    kind: ControllerKind,
    edit: impl Fn(&mut crate::model::PlantSpec),
) -> anyhow::Result<Batch> {
    study.sim.steps = steps;
    study.sim.horizon = steps as f64 * study.sim.dt;
    let reference = Arc::new(study.reference()?);
    let rows = study.sample_matrix(n);
    let plants = rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut p = study.plant(i, r);
            edit(&mut p);
            p
        })
        .collect();
    let mut c = study.controllers[0].clone();
    c.kind = kind;
    Ok(study.batch(&c, plants, reference))
}

/// `gpu`, `gpu@N` (workgroup size N), `gpu:C` (C steps per dispatch) or `gpu@N:C`.
fn is_gpu(b: &str) -> bool {
    b == "gpu" || b.starts_with("gpu@") || b.starts_with("gpu:")
}

/// The workgroup size and steps per dispatch a `gpu[@N][:C]` entry names (`:C`).
fn gpu_entry(b: &str) -> anyhow::Result<(u32, u32)> {
    let rest = b.strip_prefix("gpu").unwrap_or(b);
    let (wg, chunk) = match rest.split_once(':') {
        Some((w, c)) => (w, Some(c)),
        None => (rest, None),
    };
    let wg = match wg.strip_prefix('@') {
        None if wg.is_empty() => crate::sim::gpu::WORKGROUP_SIZE,
        Some(n) => n
            .parse::<u32>()
            .map_err(|_| anyhow::anyhow!("--backends: '{b}': gpu@N takes a workgroup size N"))?,
        None => anyhow::bail!("--backends: '{b}': expected gpu, gpu@N, gpu:C or gpu@N:C"),
    };
    let chunk = match chunk {
        None => crate::sim::gpu::DEFAULT_CHUNK_STEPS,
        Some(c) => match c.parse::<u32>() {
            Ok(c) if c > 0 => c,
            _ => anyhow::bail!("--backends: '{b}': gpu:C takes a step count C ≥ 1"),
        },
    };
    Ok((wg, chunk))
}

/// Run every backend named (`cpu-simd`, `cpu-f32`, `cpu-f64`, `gpu`) on every plant count.
pub fn run(
    plants: &[usize],
    steps: u64,
    kind: ControllerKind,
    backends: &[String],
    adapter: Option<&str>,
    log: &dyn Fn(&str),
) -> anyhow::Result<Vec<BenchRecord>> {
    run_best_of(plants, steps, kind, backends, adapter, 1, log)
}

/// [`run`], each measurement repeated `repeat` times and the fastest kept (the machine's
/// other load only ever slows a run down).
pub fn run_best_of(
    plants: &[usize],
    steps: u64,
    kind: ControllerKind,
    backends: &[String],
    adapter: Option<&str>,
    repeat: usize,
    log: &dyn Fn(&str),
) -> anyhow::Result<Vec<BenchRecord>> {
    run_effects(
        plants,
        steps,
        kind,
        backends,
        adapter,
        repeat,
        Effects::None,
        log,
    )
}

/// [`run_best_of`] on the loop `effects` selects (`afsmc bench --effects`).
// One argument per bench option.
#[allow(clippy::too_many_arguments)]
pub fn run_effects(
    plants: &[usize],
    steps: u64,
    kind: ControllerKind,
    backends: &[String],
    adapter: Option<&str>,
    repeat: usize,
    effects: Effects,
    log: &dyn Fn(&str),
) -> anyhow::Result<Vec<BenchRecord>> {
    let threads = rayon::current_num_threads();
    // One context per GPU entry: `gpu` (the default workgroup size) or `gpu@N`.
    let mut gpus: Vec<(String, GpuBackend, f64)> = Vec::new();
    for b in backends.iter().filter(|b| is_gpu(b)) {
        if gpus.iter().any(|(n, _, _)| n == b) {
            continue;
        }
        let (wg, chunk_steps) = gpu_entry(b)?;
        let t = Instant::now();
        match GpuContext::with_workgroup_size(adapter, wg) {
            Ok(ctx) => {
                let p = t.elapsed().as_secs_f64();
                log(&format!(
                    "{b}: {} ({}), workgroup {wg}, context + pipeline {p:.3} s",
                    ctx.adapter().name,
                    ctx.adapter().backend,
                ));
                let opts = crate::sim::gpu::GpuOptions {
                    chunk_steps,
                    ..Default::default()
                };
                gpus.push((b.clone(), GpuBackend::with_options(Arc::new(ctx), opts), p));
            }
            Err(e) => log(&format!("{b}: skipped ({e})")),
        }
    }
    let mut out = Vec::new();
    for &n in plants {
        let batch = match effects {
            Effects::None => bench_batch(n, steps, kind)?,
            Effects::Sampled => effects::digital_batch(n, steps, kind, false)?,
            Effects::Digital => effects::digital_batch(n, steps, kind, true)?,
        };
        let work = n as f64 * steps as f64;
        for b in backends {
            let mut best: Option<BenchRecord> = None;
            for _ in 0..repeat.max(1) {
                let rec = match b.as_str() {
                "cpu-f32" | "cpu-f64" | "cpu-simd" | "cpu-simd16" => {
                    let p = match b.as_str() {
                        "cpu-f32" => Precision::F32,
                        "cpu-f64" => Precision::F64,
                        "cpu-simd16" => Precision::F32x16,
                        _ => Precision::F32x8,
                    };
                    let be = CpuBackend::new(p);
                    let t = Instant::now();
                    be.run(&batch, &|_| {})?;
                    let s = t.elapsed().as_secs_f64();
                    BenchRecord {
                        backend: b.clone(),
                        adapter: format!(
                            "{threads} CPU threads, {}",
                            crate::real::Isa::current().name()
                        ),
                        controller: kind.name().into(),
                        precision: p.to_string(),
                        plants: n,
                        steps,
                        seconds: s,
                        plant_steps_per_s: work / s,
                        pipeline_s: None,
                        upload_s: None,
                        stepping_s: None,
                        readback_s: None,
                        stepping_plant_steps_per_s: None,
                        workgroup_size: None,
                        threads,
                        chunk_steps: None,
                        dispatches: None,
                    }
                }
                g if is_gpu(g) => {
                    let Some((_, be, pipe)) = gpus.iter().find(|(n, _, _)| n == g) else { continue };
                    be.run(&batch, &|_| {})?;
                    let info = be.last_run().ok_or_else(|| anyhow::anyhow!("gpu run left no timings"))?;
                    let tm = info.timings;
                    let s = tm.run_total().as_secs_f64();
                    BenchRecord {
                        backend: g.to_string(),
                        adapter: format!("{} ({})", be.context().adapter().name, be.context().adapter().backend),
                        controller: kind.name().into(),
                        precision: "f32".into(),
                        plants: n,
                        steps,
                        seconds: s,
                        plant_steps_per_s: work / s,
                        pipeline_s: Some(*pipe),
                        upload_s: Some(tm.upload.as_secs_f64()),
                        stepping_s: Some(tm.stepping.as_secs_f64()),
                        readback_s: Some(tm.readback.as_secs_f64()),
                        stepping_plant_steps_per_s: Some(work / tm.stepping.as_secs_f64().max(1e-12)),
                        workgroup_size: Some(be.context().workgroup_size()),
                        threads,
                        chunk_steps: Some(be.options.chunk_steps),
                        dispatches: Some(info.dispatches),
                    }
                }
                other => anyhow::bail!("--backends: unknown backend '{other}' (expected cpu-simd, cpu-simd16, cpu-f32, cpu-f64, gpu, gpu@N, gpu:C, gpu@N:C)"),
            };
                if best.as_ref().is_none_or(|b| rec.seconds < b.seconds) {
                    best = Some(rec);
                }
            }
            let Some(rec) = best else { continue };
            log(&format!(
                "{:<8} N={:<7} {:.3e} plant-steps/s ({:.3} s)",
                rec.backend, rec.plants, rec.plant_steps_per_s, rec.seconds
            ));
            out.push(rec);
        }
    }
    Ok(out)
}

/// A terminal table, with each backend's rate relative to the first backend at the same N.
pub fn table(recs: &[BenchRecord]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<9} {:<34} {:>8} {:>7} {:>10} {:>14} {:>8} {:>10} {:>10}",
        "backend",
        "adapter",
        "plants",
        "steps",
        "seconds",
        "plant-steps/s",
        "ratio",
        "upload s",
        "readback s"
    );
    for r in recs {
        let first = recs
            .iter()
            .find(|o| o.plants == r.plants)
            .map(|o| o.plant_steps_per_s)
            .unwrap_or(r.plant_steps_per_s);
        let f = |x: Option<f64>| x.map(|v| format!("{v:.4}")).unwrap_or_else(|| "-".into());
        let _ = writeln!(
            s,
            "{:<9} {:<34} {:>8} {:>7} {:>10.4} {:>14.4e} {:>8.3} {:>10} {:>10}",
            r.backend,
            r.adapter.chars().take(34).collect::<String>(),
            r.plants,
            r.steps,
            r.seconds,
            r.plant_steps_per_s,
            r.plant_steps_per_s / first,
            f(r.upload_s),
            f(r.readback_s)
        );
    }
    s
}

/// plant-steps/s against N, one line per backend (x axis: log10 N).
pub fn scaling_figure(recs: &[BenchRecord]) -> crate::render::plot::Figure {
    use crate::render::plot::{Figure, Panel, Series, Style};
    let mut names: Vec<String> = Vec::new();
    for r in recs {
        if !names.contains(&r.backend) {
            names.push(r.backend.clone());
        }
    }
    let mut p = Panel::new(
        "throughput against batch size",
        "log10 N (plants)",
        "plant-steps per second",
    );
    p.log_y = true;
    for n in names {
        let pts: Vec<&BenchRecord> = recs.iter().filter(|r| r.backend == n).collect();
        let label = format!("{n} ({})", pts[0].adapter);
        p.series.push(Series::new(
            label.clone(),
            pts.iter().map(|r| (r.plants as f64).log10()).collect(),
            pts.iter().map(|r| r.plant_steps_per_s).collect(),
            Style::Line,
        ));
    }
    let steps = recs.first().map(|r| r.steps).unwrap_or(0);
    Figure::new(
        format!("afsmc bench: {steps} RK4 steps per plant"),
        vec![p],
        1,
    )
}

#[cfg(test)]
mod gpu_entry_tests {
    use super::gpu_entry;
    use crate::sim::gpu::{DEFAULT_CHUNK_STEPS, WORKGROUP_SIZE};

    #[test]
    fn workgroup_and_chunk_spellings() {
        assert_eq!(
            gpu_entry("gpu").unwrap(),
            (WORKGROUP_SIZE, DEFAULT_CHUNK_STEPS)
        );
        assert_eq!(gpu_entry("gpu@128").unwrap(), (128, DEFAULT_CHUNK_STEPS));
        assert_eq!(gpu_entry("gpu:5000").unwrap(), (WORKGROUP_SIZE, 5000));
        assert_eq!(gpu_entry("gpu@32:10000").unwrap(), (32, 10000));
        for bad in ["gpu:0", "gpu:x", "gpu@", "gpux", "gpu@64:"] {
            let e = gpu_entry(bad).unwrap_err().to_string();
            assert!(e.contains(&format!("'{bad}'")), "{bad}: {e}");
        }
    }
}
