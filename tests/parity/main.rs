//! GPU (`shaders/afsmc.wgsl`) against the CPU twin (`sim::step` in f32), and the CPU f32
//! path against f64, on batches of randomly perturbed plants.
//!
//! GPU tests print `SKIPPED: no GPU adapter ...` and pass when wgpu finds no adapter, unless
//! `AFSMC_REQUIRE_GPU=1` (then they fail). `AFSMC_GPU_ADAPTER=<substring or backend>` picks
//! the adapter. All tests of this file share one `GpuContext`.
//!
//! Comparison: `|a − b| ≤ tol · max(|a|, |b|) + FLOOR` on every metric of `Metrics::all()`,
//! every θ entry and μ̂, with `FLOOR = 1e-12` (absolute, in the metric's unit: only
//! quantities that are zero on one side, such as a diverged plant's empty sums, lean on it).
//! The worst relative difference `|a − b| / max(|a|, |b|)` is printed on success too. The
//! switching metrics (a count of the torque's reversals, which rounding moves by a few) are
//! compared absolutely, within `SWITCHING_TOLERANCE` of the ticks.
//!
//! `digital.rs`: the digital implementation's effects (saturation, rate limit, encoders,
//! noise, velocity estimators, delay) one by one.

use afsmc::control::{ControllerKind, GainSpec, NSETS};
use afsmc::model::{ArmParams, PlantSpec};
use afsmc::results::summary::{summarize, ControllerSummary};
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::gpu::{GpuContext, GpuError, GpuOptions};
use afsmc::sim::metrics::SWITCHING_TOLERANCE;
use afsmc::sim::{Backend, Batch, Bounds, ControllerSpec, Metrics, Mode};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

const DT: f64 = 1e-4;
const N: usize = 256;
const FLOOR: f64 = 1e-12;

// ---------------------------------------------------------------------------------------
// Shared GPU context.

static CTX: OnceLock<Option<Arc<GpuContext>>> = OnceLock::new();

fn gpu() -> Option<Arc<GpuContext>> {
    let require = std::env::var("AFSMC_REQUIRE_GPU").is_ok_and(|v| v == "1");
    let ctx = CTX.get_or_init(|| {
        let filter = std::env::var("AFSMC_GPU_ADAPTER").ok();
        match GpuContext::new(filter.as_deref()) {
            Ok(c) => {
                let a = c.adapter();
                eprintln!(
                    "GPU adapter: {} ({}, {}, driver {} {}), pipeline {:?}",
                    a.name,
                    a.backend,
                    a.device_type,
                    a.driver,
                    a.driver_info,
                    c.pipeline_time()
                );
                Some(Arc::new(c))
            }
            Err(GpuError::NoAdapter(m)) => {
                eprintln!("no GPU adapter found{m}");
                None
            }
            Err(e) => panic!("GPU context: {e}"),
        }
    });
    if ctx.is_none() {
        if require {
            panic!("no GPU adapter and AFSMC_REQUIRE_GPU=1");
        }
        println!("SKIPPED: no GPU adapter (set AFSMC_REQUIRE_GPU=1 to make this a failure)");
    }
    ctx.clone()
}

fn run_gpu(ctx: &GpuContext, b: &Batch, opts: &GpuOptions) -> Vec<Metrics> {
    let t = Instant::now();
    let r = ctx.run(b, opts, &|_| {}).expect("GPU run");
    eprintln!(
        "  gpu: {} plants × {} steps in {:.2?} (upload {:.2?}, stepping {:.2?}, readback {:.2?}; {} dispatches, {} sub-batches)",
        b.plants.len(),
        b.steps,
        t.elapsed(),
        r.timings.upload,
        r.timings.stepping,
        r.timings.readback,
        r.dispatches,
        r.sub_batches
    );
    r.metrics
}

fn run_cpu(b: &Batch, p: Precision) -> Vec<Metrics> {
    CpuBackend::new(p).run(b, &|_| {}).expect("CPU run")
}

// ---------------------------------------------------------------------------------------
// Batches.

/// splitmix64: a small seeded generator, enough for test perturbations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// `x · (1 ± frac)`.
    fn perturb(&mut self, x: f64, frac: f64) -> f64 {
        x * self.range(1.0 - frac, 1.0 + frac)
    }
}

fn perturbed_plant(r: &mut Rng) -> PlantSpec {
    let mut p = PlantSpec::paper();
    let a = &mut p.arm;
    a.m1 = r.perturb(a.m1, 0.2);
    a.m2 = r.perturb(a.m2, 0.2);
    a.l1 = r.perturb(a.l1, 0.2);
    a.l2 = r.perturb(a.l2, 0.2);
    a.s1 = r.perturb(a.s1, 0.2).min(a.l1);
    a.s2 = r.perturb(a.s2, 0.2).min(a.l2);
    a.i1 = r.perturb(a.i1, 0.2);
    a.i2 = r.perturb(a.i2, 0.2);
    if r.unit() < 0.3 {
        a.payload = r.range(0.0, 0.2);
    }
    for j in 0..2 {
        p.dist_amp[j] = r.range(0.5, 1.5);
        p.dist_freq[j] = r.range(0.3, 2.0);
        p.dist_phase[j] = r.unit();
        if r.unit() < 0.5 {
            p.viscous[j] = r.range(0.0, 0.1);
            p.coulomb[j] = r.range(0.0, 0.2);
        }
        p.e0[j] = r.range(-0.02, 0.02);
        p.ed0[j] = r.range(-0.05, 0.05);
    }
    p.coulomb_vs = r.range(0.005, 0.05);
    p.validate("plant").expect("perturbed plant is physical");
    p
}

fn perturbed_controller(r: &mut Rng) -> ControllerSpec {
    let mut g = GainSpec::paper_defaults();
    for j in 0..2 {
        g.lambda[j] = r.perturb(g.lambda[j], 0.2);
        g.a[j] = r.perturb(g.a[j], 0.2);
        g.k[j] = r.perturb(g.k[j], 0.2);
    }
    g.sigma = r.perturb(g.sigma, 0.2);
    g.eta = r.perturb(g.eta, 0.2);
    g.gamma = r.perturb(g.gamma, 0.2);
    g.eps = r.perturb(g.eps, 0.2);
    g.mu0 = r.perturb(g.mu0, 0.2);
    let mut model = ArmParams::paper();
    model.m2 = r.perturb(model.m2, 0.1);
    g.validate("gains").expect("perturbed gains are usable");
    ControllerSpec { gains: g, model }
}

fn batch(kind: ControllerKind, mode: Mode, horizon: f64, seed: u64, per_plant: bool) -> Batch {
    let mut b = Batch::paper(kind, mode, DT, horizon).expect("paper reference");
    let mut r = Rng(seed);
    b.plants = (0..N).map(|_| perturbed_plant(&mut r)).collect();
    if per_plant {
        b.controllers = (0..N).map(|_| perturbed_controller(&mut r)).collect();
    }
    b
}

// ---------------------------------------------------------------------------------------
// Comparison.

/// Every compared value of one plant: `Metrics::all()` (μ̂ included), then the ten θ
/// entries as deviations `Δθ = θ − θ0` from the controller's initial consequents.
fn values(m: &Metrics, theta0: &[[f64; NSETS]; 2]) -> Vec<(String, f64)> {
    let mut v: Vec<(String, f64)> = m
        .all()
        .into_iter()
        .map(|(n, x)| (n.to_string(), x))
        .collect();
    for (i, row) in m.theta.iter().enumerate() {
        for (l, x) in row.iter().enumerate() {
            v.push((format!("dtheta[{i}][{l}]"), x - theta0[i][l]));
        }
    }
    v
}

/// The scale a value is compared at: its own magnitude for the metrics; for a `Δθ` entry
/// the largest `|Δθ|` of that joint (norm-wise: the ZO entry integrates `η s ξ` with `s`
/// changing sign, so its small final value is a cancellation whose relative error says
/// nothing about the twin).
fn scales(va: &[(String, f64)], vb: &[(String, f64)]) -> Vec<f64> {
    let nm = va.len() - 2 * NSETS;
    let mut s: Vec<f64> = va
        .iter()
        .zip(vb)
        .map(|((_, x), (_, y))| x.abs().max(y.abs()))
        .collect();
    for i in 0..2 {
        let r = nm + i * NSETS..nm + (i + 1) * NSETS;
        let m = s[r.clone()].iter().cloned().fold(0.0, f64::max);
        s[r].iter_mut().for_each(|x| *x = m);
    }
    s
}

#[derive(Debug, Default)]
struct Worst {
    rel: f64,
    metric: String,
    plant: usize,
    a: f64,
    b: f64,
    failures: usize,
}

/// Compare two result sets; diverged flags must agree exactly.
fn compare(label: &str, batch: &Batch, a: &[Metrics], b: &[Metrics], tol: f64) -> Worst {
    assert_eq!(a.len(), b.len(), "{label}: result counts differ");
    let mut w = Worst::default();
    let mut wt = Worst::default();
    let mut failures = 0;
    let mut first_fail = None;
    for (i, (ma, mb)) in a.iter().zip(b).enumerate() {
        assert_eq!(
            ma.diverged, mb.diverged,
            "{label}: plant {i} diverged flag differs ({:?} vs {:?})",
            ma.diverged_at, mb.diverged_at
        );
        let theta0 = &batch.controller_for(i).gains.theta0;
        let (va, vb) = (values(ma, theta0), values(mb, theta0));
        for (((name, x), (_, y)), s) in va.iter().zip(&vb).zip(scales(&va, &vb)) {
            let y = *y;
            let d = (x - y).abs();
            let rel = if s > 0.0 { d / s } else { 0.0 };
            // A reversal count: an absolute share of the ticks (see SWITCHING_TOLERANCE).
            let ok = if name.ends_with("switching") {
                d <= SWITCHING_TOLERANCE
            } else {
                d <= tol * s + FLOOR
            };
            if !ok {
                failures += 1;
                first_fail.get_or_insert((i, name.clone(), *x, y));
            }
            let slot = if name.starts_with("dtheta") {
                &mut wt
            } else {
                &mut w
            };
            if rel > slot.rel && (d > FLOOR || !ok) && !name.ends_with("switching") {
                *slot = Worst {
                    rel,
                    metric: name.clone(),
                    plant: i,
                    a: *x,
                    b: y,
                    failures: 0,
                };
            }
        }
    }
    let show = |w: &Worst| {
        format!(
            "{:.3e} ({} of plant {}: {:e} vs {:e})",
            w.rel, w.metric, w.plant, w.a, w.b
        )
    };
    if let Some((i, n, x, y)) = first_fail {
        panic!(
            "{label}: {failures} values beyond tol {tol:e} (+{FLOOR:e}); worst metric {}; worst Δθ {}; first failing: {n} of plant {i} ({x:e} vs {y:e})",
            show(&w),
            show(&wt)
        );
    }
    println!(
        "{label}: worst relative difference: metrics {}; Δθ (norm-wise) {}; tol {tol:e}",
        show(&w),
        show(&wt)
    );
    w.failures = failures;
    if wt.rel > w.rel {
        wt
    } else {
        w
    }
}

/// Bitwise equality of two result sets.
fn identical(label: &str, a: &[Metrics], b: &[Metrics]) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let z = [[0.0; NSETS]; 2];
        for ((n, p), (_, q)) in values(x, &z).iter().zip(values(y, &z)) {
            assert!(
                p.to_bits() == q.to_bits(),
                "{label}: plant {i} {n}: {p:e} vs {q:e} (not bitwise equal)"
            );
        }
        assert_eq!(x.diverged, y.diverged);
        assert_eq!(
            x.diverged_at.map(f64::to_bits),
            y.diverged_at.map(f64::to_bits)
        );
        assert_eq!(x.steps, y.steps);
    }
    println!("{label}: bitwise identical ({} plants)", a.len());
}

// ---------------------------------------------------------------------------------------
// Tests that need no adapter.

#[test]
fn cpu_f32_vs_f64() {
    // Measured worst: 1.6e-5 on the metrics (task.y.pos.max), 2.7e-5 on Δθ (norm-wise), over
    // 1 s at dt = 1e-4: f32 keeps its digits thanks to the deviation states and blocked sums.
    // Bound 1e-4.
    let b = batch(ControllerKind::Afsmc, Mode::Continuous, 1.0, 11, false);
    let a = run_cpu(&b, Precision::F32);
    let c = run_cpu(&b, Precision::F64);
    compare("cpu-f32 vs cpu-f64 (afsmc)", &b, &a, &c, 1e-4);
}

#[test]
fn shader_errors_are_typed() {
    match afsmc::sim::gpu::validate_shader("fn main( {") {
        Err(GpuError::ShaderParse(m)) => assert!(!m.is_empty()),
        other => panic!("expected a parse error, got {other:?}"),
    }
    match afsmc::sim::gpu::validate_shader("fn f() -> f32 { return 1u; }") {
        Err(GpuError::ShaderParse(_)) | Err(GpuError::ShaderValidation(_)) => {}
        other => panic!("expected a validation error, got {other:?}"),
    }
    afsmc::sim::gpu::validate_shader(afsmc::sim::gpu::shader_source()).expect("kernel validates");
}

// ---------------------------------------------------------------------------------------
// GPU vs CPU-f32.

fn parity(kind: ControllerKind, mode: Mode, per_plant: bool, seed: u64, tol: f64) -> Option<Worst> {
    let ctx = gpu()?;
    let b = batch(kind, mode, 1.0, seed, per_plant);
    let g = run_gpu(&ctx, &b, &GpuOptions::default());
    let c = run_cpu(&b, Precision::F32);
    let label = format!(
        "gpu vs cpu-f32 ({kind}, {mode:?}{})",
        if per_plant { ", per-plant gains" } else { "" }
    );
    Some(compare(&label, &b, &g, &c, tol))
}

// afsmc and smc-fuzzy: tolerance 1e-5. Measured worst (lavapipe Vulkan / llvmpipe GL):
// afsmc 1.2e-6 / 1.1e-6, smc-fuzzy 3.1e-6 / 3.1e-6, sampled 8.1e-7, per-plant gains 1.8e-6.
// What remains is the drivers' sin/cos/exp/sqrt/division accuracy and FMA contraction.
#[test]
fn parity_afsmc() {
    parity(ControllerKind::Afsmc, Mode::Continuous, false, 1, 1e-5);
}

#[test]
fn parity_smc_fuzzy() {
    parity(ControllerKind::SmcFuzzy, Mode::Continuous, false, 2, 1e-5);
}

#[test]
fn parity_smc_fixed() {
    // smc-fixed switches K·sgn(s): once s is within rounding of 0, one ulp of difference
    // flips the sign and moves τ by 2K (30 N·m) for that stage. The loop stays stable, so
    // the state differences stay small, but the chattering metrics (tv, Δτ sums) and torque
    // RMS pick up whole flips. Measured worst: 1.1e-3 (joint1.pos.max) on lavapipe (Vulkan),
    // 1.4e-6 on llvmpipe (GL, no flip in this batch): bound 1e-2, an order above.
    parity(ControllerKind::SmcFixed, Mode::Continuous, false, 3, 1e-2);
}

#[test]
fn parity_sampled() {
    // A digital controller every 5 steps (T_c = 0.5 ms). The paper's gains put the fast mode
    // at λ ≈ 9200/s (sim::stability), so T_c·λ > 2 and the held-torque loop is unstable; the
    // gains are softened (A = 20, θ0 and μ0 scaled down: λ ≈ 1200/s, T_c·λ ≈ 0.6) so that
    // this is a parity test of a stable loop. The unstable case is in `divergence_flags`.
    let Some(ctx) = gpu() else { return };
    let mut b = batch(
        ControllerKind::Afsmc,
        Mode::Sampled { every: 5 },
        1.0,
        4,
        false,
    );
    let g = &mut b.controllers[0].gains;
    g.a = [20.0, 20.0];
    g.theta0 = g.theta0.map(|r| r.map(|x| 0.1 * x));
    g.mu0 = 0.2;
    let gm = run_gpu(&ctx, &b, &GpuOptions::default());
    let c = run_cpu(&b, Precision::F32);
    let nd = c.iter().filter(|m| m.diverged).count();
    assert_eq!(nd, 0, "the softened sampled loop should be stable");
    compare("gpu vs cpu-f32 (afsmc, sampled every 5)", &b, &gm, &c, 1e-5);
}

/// Every plant of `batch(...)` with the scenario loads: a bias, a step load at a random
/// time, a payload picked and dropped at random times, and a 1..16-tone load.
fn with_loads(mut b: Batch, seed: u64) -> Batch {
    let mut r = Rng(seed);
    for p in b.plants.iter_mut() {
        let l = &mut p.loads;
        for j in 0..2 {
            l.bias[j] = r.range(-0.5, 0.5);
            l.step_load[j] = r.range(-1.0, 1.0);
            l.tone_rms[j] = r.range(0.0, 0.8);
        }
        l.step_time = r.range(0.0, 1.0);
        l.carried = r.range(0.0, 0.5);
        l.pick_time = r.range(0.0, 0.5);
        l.drop_time = r.range(0.5, 1.2);
        let count = 1 + (r.next() % afsmc::model::MAX_TONES as u64) as usize;
        l.tones = Some(afsmc::model::ToneSpec {
            count,
            band: [r.range(0.2, 1.0), r.range(1.0, 10.0)],
            slope: r.range(0.0, 2.0),
        });
        for j in 0..2 {
            for k in 0..count {
                l.tone_phase[j][k] = r.unit();
            }
        }
    }
    b
}

// The loads: the shader's `load` / `dynamics_at` against the Rust twins, with
// a different tone count per plant. Tolerance as for parity_afsmc; measured worst on
// llvmpipe (GL): 9.5e-7 (joint2.tv), 1.1e-6 on Δθ.
#[test]
fn parity_loads() {
    let Some(ctx) = gpu() else { return };
    let b = with_loads(
        batch(ControllerKind::Afsmc, Mode::Continuous, 1.0, 6, false),
        60,
    );
    let g = run_gpu(&ctx, &b, &GpuOptions::default());
    let c = run_cpu(&b, Precision::F32);
    compare("gpu vs cpu-f32 (afsmc, loads)", &b, &g, &c, 1e-5);
}

// Measured worst: f32 vs f64 4.9e-5 (joint1.tv), f32x8 vs f32 1.1e-6: the bounds of
// cpu_f32_vs_f64 and of tests/cpu_contracts.rs.
#[test]
fn cpu_f32_vs_f64_with_loads() {
    let b = with_loads(
        batch(ControllerKind::Afsmc, Mode::Continuous, 1.0, 7, false),
        70,
    );
    let a = run_cpu(&b, Precision::F32);
    let c = run_cpu(&b, Precision::F64);
    compare("cpu-f32 vs cpu-f64 (afsmc, loads)", &b, &a, &c, 1e-4);
    compare(
        "cpu-f32x8 vs cpu-f32 (afsmc, loads)",
        &b,
        &run_cpu(&b, Precision::F32x8),
        &a,
        1e-4,
    );
}

#[test]
fn parity_per_plant_gains() {
    parity(ControllerKind::Afsmc, Mode::Continuous, true, 5, 1e-5);
}

// ---------------------------------------------------------------------------------------
// GPU invariances.

#[test]
fn chunking_and_split_invariance() {
    let Some(ctx) = gpu() else { return };
    // 2500 steps: the blocked sums flush twice, at steps 1024 and 2048, inside chunks.
    let b = batch(
        ControllerKind::Afsmc,
        Mode::Sampled { every: 7 },
        0.25,
        6,
        true,
    );
    // Bitwise, not within a tolerance: a chunk boundary stores and reloads the exact f32
    // state, the step index is global (BLOCK flushes, the k == 0 rule, the sampling instants)
    // and every invocation runs the same instructions whatever its position in the dispatch.
    let all = GpuOptions {
        chunk_steps: b.steps as u32,
        ..Default::default()
    };
    let reference = run_gpu(&ctx, &b, &all);
    for chunk in [1, 97] {
        let opts = GpuOptions {
            chunk_steps: chunk,
            ..Default::default()
        };
        let m = run_gpu(&ctx, &b, &opts);
        identical(&format!("chunks of {chunk} vs one chunk"), &m, &reference);
    }
    let split = GpuOptions {
        max_plants_per_dispatch: Some(100),
        ..all
    };
    identical(
        "3 sub-batches vs one",
        &run_gpu(&ctx, &b, &split),
        &reference,
    );
}

#[test]
fn workgroup_size_invariance() {
    // The workgroup size only groups invocations: results are bitwise those of the default.
    let Some(ctx) = gpu() else { return };
    let b = batch(ControllerKind::Afsmc, Mode::Continuous, 0.1, 8, true);
    let reference = run_gpu(&ctx, &b, &GpuOptions::default());
    let filter = std::env::var("AFSMC_GPU_ADAPTER").ok();
    for wg in [16, 256] {
        let other = GpuContext::with_workgroup_size(filter.as_deref(), wg).expect("context");
        assert_eq!(other.workgroup_size(), wg);
        let m = run_gpu(&other, &b, &GpuOptions::default());
        identical(
            &format!("workgroup {wg} vs {}", ctx.workgroup_size()),
            &m,
            &reference,
        );
    }
    // Not a power of two: refused with a message naming the size.
    match GpuContext::with_workgroup_size(filter.as_deref(), 100) {
        Err(e) => assert!(e.to_string().contains("workgroup size 100"), "{e}"),
        Ok(_) => panic!("workgroup size 100 accepted"),
    }
}

#[test]
fn order_invariance() {
    let Some(ctx) = gpu() else { return };
    let b = batch(ControllerKind::Afsmc, Mode::Continuous, 0.25, 7, true);
    let perm: Vec<usize> = {
        let mut r = Rng(99);
        let mut p: Vec<usize> = (0..N).collect();
        for i in (1..N).rev() {
            p.swap(i, (r.next() % (i as u64 + 1)) as usize);
        }
        p
    };
    let mut bp = b.clone();
    bp.plants = perm.iter().map(|&i| b.plants[i]).collect();
    bp.controllers = perm.iter().map(|&i| b.controllers[i]).collect();
    let m = run_gpu(&ctx, &b, &GpuOptions::default());
    let mp = run_gpu(&ctx, &bp, &GpuOptions::default());
    let expected: Vec<Metrics> = perm.iter().map(|&i| m[i].clone()).collect();
    identical("permuted batch vs permuted results", &mp, &expected);
}

#[test]
fn divergence_flags() {
    let Some(ctx) = gpu() else { return };
    // Half the plants start 0.05 rad off on joint 1, the bound is 0.02 rad: those diverge
    // at once; the others never come near the bound.
    let mut b = batch(ControllerKind::Afsmc, Mode::Continuous, 0.25, 8, false);
    for (i, p) in b.plants.iter_mut().enumerate() {
        p.e0 = if i % 2 == 0 {
            [0.05, 0.0]
        } else {
            [0.001, -0.001]
        };
    }
    b.bounds = Bounds {
        e_max: 0.02,
        ed_max: 100.0,
    };
    // And a few blow up mid-run: a disturbance far beyond what the law can reject.
    for p in b.plants.iter_mut().skip(1).step_by(16) {
        p.dist_amp = [400.0, 400.0];
    }
    let g = run_gpu(&ctx, &b, &GpuOptions::default());
    let c = run_cpu(&b, Precision::F32);
    let nd = g.iter().filter(|m| m.diverged).count();
    assert!(nd > N / 2 && nd < N, "{nd} of {N} diverged");
    for (i, (x, y)) in g.iter().zip(&c).enumerate() {
        assert_eq!(x.diverged, y.diverged, "plant {i}");
        assert_eq!(x.diverged_at, y.diverged_at, "plant {i}: divergence time");
    }
    compare("gpu vs cpu-f32 (divergence batch)", &b, &g, &c, 1e-5);
    println!("{nd} of {N} plants diverged (bounds), same flags and times on both");

    // Genuine instability: the paper's gains under a digital controller every 10 steps
    // (T_c·λ_fast ≈ 9 > 2). Flags and divergence times must agree; the metrics of the growing
    // trajectories amplify the twins' ulp differences (measured ~3e-5), hence 1e-4 here.
    let b = batch(
        ControllerKind::Afsmc,
        Mode::Sampled { every: 10 },
        0.25,
        10,
        false,
    );
    let g = run_gpu(&ctx, &b, &GpuOptions::default());
    let c = run_cpu(&b, Precision::F32);
    let nd = c.iter().filter(|m| m.diverged).count();
    assert!(nd > 0, "the sampled loop at T_c·λ ≈ 9 should diverge");
    for (i, (x, y)) in g.iter().zip(&c).enumerate() {
        assert_eq!(x.diverged, y.diverged, "plant {i} (unstable sampled)");
        assert_eq!(
            x.diverged_at, y.diverged_at,
            "plant {i}: divergence time (unstable)"
        );
    }
    compare("gpu vs cpu-f32 (unstable sampled)", &b, &g, &c, 1e-4);
    println!("{nd} of {N} plants diverged (unstable sampled loop), same flags and times");
}

#[test]
fn invalid_batch_is_an_error() {
    let Some(ctx) = gpu() else { return };
    let mut b = batch(ControllerKind::Afsmc, Mode::Continuous, 0.01, 9, false);
    b.controllers = vec![b.controllers[0]; 3];
    match ctx.run(&b, &GpuOptions::default(), &|_| {}) {
        Err(GpuError::Invalid(_)) => {}
        other => panic!("expected GpuError::Invalid, got {other:?}"),
    }
}

#[test]
fn bench_reports_timings() {
    let Some(ctx) = gpu() else { return };
    let b = batch(ControllerKind::Afsmc, Mode::Continuous, 0.05, 12, false);
    let r = afsmc::sim::gpu::bench(&ctx, &b, &GpuOptions::default(), 1).expect("bench");
    assert_eq!(r.plants, N);
    assert!(r.plant_steps_per_s > 0.0);
    assert_eq!(r.best.pipeline, ctx.pipeline_time());
    println!("bench: {r:?}");
}

// ---------------------------------------------------------------------------------------
// A study end to end on both backends.

#[test]
fn study_summary_is_the_same_on_both_backends() {
    let Some(ctx) = gpu() else { return };
    let src = format!(
        "{}\n[[compare]]\nname = \"afsmc\"\nkind = \"afsmc\"\n[[compare]]\nname = \"smc-fuzzy\"\nkind = \"smc-fuzzy\"\n",
        include_str!("../../studies/paper-mc.toml").replace("horizon = 10.0", "horizon = 0.5")
    );
    let mut study = afsmc::study::Study::from_toml(&src).unwrap();
    study.samples = 48;
    study.worst = 5;
    let cpu = afsmc::sim::cpu::CpuBackend::new(afsmc::sim::cpu::Precision::F32);
    let gpub = afsmc::sim::gpu::GpuBackend::new(ctx);
    let a = afsmc::mc::run_study(&study, 48, &cpu, &|_, _| {}).unwrap();
    let b = afsmc::mc::run_study(&study, 48, &gpub, &|_, _| {}).unwrap();
    let sa = summarize(&study, &a);
    let sb = summarize(&study, &b);
    let mut worst = 0.0f64;
    for (ca, cb) in sa.controllers.iter().zip(&sb.controllers) {
        assert_eq!(ca.diverged, cb.diverged);
        let ids = |c: &ControllerSummary| c.worst.iter().map(|w| w.sample).collect::<Vec<_>>();
        assert_eq!(ids(ca), ids(cb), "{}: worst-case ids differ", ca.name);
        for (ma, mb) in ca.metrics.iter().zip(&cb.metrics) {
            let (Some(x), Some(y)) = (&ma.summary, &mb.summary) else {
                assert_eq!(ma.summary.is_some(), mb.summary.is_some());
                continue;
            };
            for (u, v) in [
                (x.mean, y.mean),
                (x.p50, y.p50),
                (x.p95, y.p95),
                (x.max, y.max),
                (x.sd, y.sd),
            ] {
                let r = (u - v).abs() / (u.abs().max(v.abs()) + 1e-12);
                worst = worst.max(r);
                assert!(r <= 1e-4, "{} {}: {u:e} vs {v:e}", ca.name, ma.metric);
            }
        }
        for (pa, pb) in ca.specs.iter().zip(&cb.specs) {
            assert_eq!(pa.failures, pb.failures, "{}", pa.label);
        }
    }
    println!("study summary, GPU vs CPU-f32: worst relative difference {worst:.2e}");
}

// ---------------------------------------------------------------------------------------
// The digital implementation: each effect on the GPU against cpu-f32, on the
// softened sampled loop of `parity_sampled` (every 5 steps, T = 0.5 ms), 0.5 s.

fn digital_batch(seed: u64, f: impl Fn(usize, &mut afsmc::model::digital::DigitalSpec)) -> Batch {
    let mut b = batch(
        ControllerKind::Afsmc,
        Mode::Sampled { every: 5 },
        0.5,
        seed,
        false,
    );
    let g = &mut b.controllers[0].gains;
    g.a = [20.0, 20.0];
    g.theta0 = g.theta0.map(|r| r.map(|x| 0.1 * x));
    g.mu0 = 0.2;
    for (i, p) in b.plants.iter_mut().enumerate() {
        p.digital.noise_key = afsmc::sim::noise::key(seed, i as u64);
        f(i, &mut p.digital);
    }
    b
}

// Each digital effect on the GPU against cpu-f32, and the noise across backends and splits.
mod digital;

#[test]
fn sobol_indices_are_the_same_on_both_backends() {
    let Some(ctx) = gpu() else { return };
    let src = include_str!("../../studies/sensitivity.toml")
        .replace("horizon = 10.0", "horizon = 0.5")
        .replace("base = 1024", "base = 8");
    let study = afsmc::study::Study::from_toml(&src).unwrap();
    assert_eq!(study.samples, 8 * 12);
    let cpu = afsmc::sim::cpu::CpuBackend::new(afsmc::sim::cpu::Precision::F32);
    let gpub = afsmc::sim::gpu::GpuBackend::new(ctx);
    let a = afsmc::mc::run_study(&study, study.samples, &cpu, &|_, _| {}).unwrap();
    let b = afsmc::mc::run_study(&study, study.samples, &gpub, &|_, _| {}).unwrap();
    let sa = summarize(&study, &a).sobol.unwrap();
    let sb = summarize(&study, &b).sobol.unwrap();
    let mut worst = 0.0f64;
    for (ma, mb) in sa.controllers[0]
        .metrics
        .iter()
        .zip(&sb.controllers[0].metrics)
    {
        let (x, y) = (ma.indices.as_ref().unwrap(), mb.indices.as_ref().unwrap());
        for (u, v) in x.indices.iter().zip(&y.indices) {
            for (p, q) in [(u.first, v.first), (u.total, v.total)] {
                worst = worst.max((p - q).abs());
            }
        }
    }
    assert!(worst < 2e-3, "largest index difference {worst:e}");
}

// ---------------------------------------------------------------------------------------
// A long dispatch. On Mesa's llvmpipe (GL) one dispatch of this batch stopped
// after 3948 of its 5000 steps (the driver's limit of 65535 loop iterations per invocation,
// see `sim::gpu::guard`), and the means came out 10 % low.

#[test]
fn long_dispatch_matches_cpu_f32() {
    // One 5000-step dispatch asked: on an adapter with a known loop limit the host splits it
    // (so the dispatch count is checked too), elsewhere it runs as one.
    let Some(ctx) = gpu() else { return };
    let b = digital_batch(27, |_, _| {});
    let one = GpuOptions {
        chunk_steps: b.steps as u32,
        ..Default::default()
    };
    let r = ctx.run(&b, &one, &|_| {}).expect("GPU run");
    let per = ctx.max_steps_per_dispatch(&one).min(b.steps as u32) as u64;
    assert_eq!(r.dispatches as u64, b.steps.div_ceil(per));
    eprintln!("  {} dispatches of ≤ {per} steps", r.dispatches);
    let c = run_cpu(&b, Precision::F32);
    compare(
        "gpu (5000 steps asked of one dispatch) vs cpu-f32",
        &b,
        &r.metrics,
        &c,
        1e-5,
    );
}

#[test]
fn truncated_dispatch_is_an_error() {
    // The same dispatch with the cap off: where the driver's loop limit is known, the
    // step-count guard must turn it into an error naming the dispatch; elsewhere it must run
    // to the end and agree with CPU-f32.
    let Some(ctx) = gpu() else { return };
    let b = digital_batch(27, |_, _| {});
    let uncapped = GpuOptions {
        chunk_steps: b.steps as u32,
        cap_for_loop_limit: false,
        ..Default::default()
    };
    let r = ctx.run(&b, &uncapped, &|_| {});
    match afsmc::sim::gpu::guard::loop_limited_chunk(ctx.adapter()) {
        Some(_) => {
            let e = r.expect_err("a 5000-step dispatch on a loop-limited driver");
            assert!(matches!(e, GpuError::Incomplete(_)), "{e}");
            let msg = e.to_string();
            assert!(
                msg.contains("dispatch 0 (steps 0..5000, plants 0..256): 256 of 256 plants"),
                "{msg}"
            );
            println!("guard fired: {msg}");
            // A chunk of exactly the steps the budget allowed: the count is complete, but the
            // budget ran out inside its last step, which the canary loop must report.
            let done: u32 = msg
                .split("alive after ")
                .nth(1)
                .and_then(|r| r.split(' ').next())
                .and_then(|n| n.parse().ok())
                .unwrap_or_else(|| panic!("no step count in: {msg}"));
            let edge = GpuOptions {
                chunk_steps: done,
                ..uncapped
            };
            let e = ctx
                .run(&b, &edge, &|_| {})
                .expect_err("a dispatch that spends the whole loop budget");
            let msg = e.to_string();
            assert!(
                msg.contains(&format!(
                    "after {done} steps in all, its loop canary cut short"
                )),
                "{msg}"
            );
            println!("canary fired: {msg}");
        }
        None => {
            let r = r.expect("GPU run");
            assert_eq!(r.dispatches, 1);
            let c = run_cpu(&b, Precision::F32);
            compare(
                "gpu (one 5000-step dispatch) vs cpu-f32",
                &b,
                &r.metrics,
                &c,
                1e-5,
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// The two fuzzy bases side by side.

/// Per-plant controllers of which every third has σ = 0.008 (δ² = 6.25: the general softmax
/// basis) and the others the factorized basis of equally spaced sets: the WGSL `fuzzy_weights`
/// branch against the CPU's per-lane select, and the SIMD widths against each other.
#[test]
fn parity_mixed_fuzzy_bases() {
    let mut b = batch(ControllerKind::Afsmc, Mode::Continuous, 0.5, 21, true);
    for (i, c) in b.controllers.iter_mut().enumerate() {
        if i % 3 == 0 {
            c.gains.sigma = 0.008;
            assert_eq!(c.gains.equal_spacing(), None);
        } else {
            assert!(c.gains.equal_spacing().is_some());
        }
    }
    let c = run_cpu(&b, Precision::F32);
    identical(
        "mixed bases: f32x8 vs f32x16",
        &run_cpu(&b, Precision::F32x8),
        &run_cpu(&b, Precision::F32x16),
    );
    compare(
        "mixed bases: f32x16 vs cpu-f32",
        &b,
        &run_cpu(&b, Precision::F32x16),
        &c,
        1e-4,
    );
    compare(
        "mixed bases: cpu-f32 vs f64",
        &b,
        &c,
        &run_cpu(&b, Precision::F64),
        1e-4,
    );
    if let Some(ctx) = gpu() {
        let g = run_gpu(&ctx, &b, &GpuOptions::default());
        compare("mixed bases: gpu vs cpu-f32", &b, &g, &c, 1e-5);
    }
}
