//! The differenced velocity in f32: the sensor stage differences the measured *deviation*
//! from the reference (the reference's own difference comes from the host, in f64), so f32
//! loses no digits of `e` to the f32 spacing of the absolute angle `q_d + e`. On the
//! nominal plant of `studies/paper-nominal.toml`, sampled at 10 kHz (every plant step),
//! 1 s, the torque's total variation `tv` of cpu-f32, cpu-simd and the GPU kernel against
//! cpu-f64.
//!
//! GPU runs print `SKIPPED: no GPU adapter ...` and pass without an adapter unless
//! `AFSMC_REQUIRE_GPU=1` (then they fail).

use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::gpu::{GpuContext, GpuError, GpuOptions};
use afsmc::sim::{Backend, Batch, Metrics};
use afsmc::study::spec::Study;
use std::sync::Arc;

const NOMINAL: &str = include_str!("../studies/paper-nominal.toml");

/// `src` with `from` replaced (which must occur exactly once).
fn with(src: &str, from: &str, to: &str) -> String {
    assert_eq!(src.matches(from).count(), 1, "`{from}`");
    src.replace(from, to)
}

/// The nominal plant, 1 s, a digital controller at 10 kHz (= 1/dt) with the differenced
/// velocity, its low-pass at `cutoff` Hz (0: none) and an encoder of `counts` (0: none).
fn batch(cutoff: f64, counts: f64) -> Batch {
    let mut src = with(NOMINAL, "horizon = 10.0", "horizon = 1.0");
    src = with(
        &src,
        "mode = \"continuous\"",
        "mode = \"sampled\"\ncontrol_rate = 10000.0",
    );
    src = with(
        &src,
        "\nvelocity = \"exact\"",
        "\nvelocity = \"difference\"",
    );
    src = with(
        &src,
        "\nvel_cutoff = 0.0",
        &format!("\nvel_cutoff = {cutoff:?}"),
    );
    for j in ["counts1", "counts2"] {
        src = with(
            &src,
            &format!("\n{j} = 0.0"),
            &format!("\n{j} = {counts:?}"),
        );
    }
    let study = Study::from_toml(&src).expect("study");
    let reference = Arc::new(study.reference().expect("reference"));
    let b = study.batch(
        &study.controllers[0],
        vec![study.nominal_plant()],
        reference,
    );
    assert_eq!(b.steps, 10_000);
    assert_eq!(b.mode, afsmc::sim::Mode::Sampled { every: 1 });
    b
}

fn tv(m: &[Metrics]) -> f64 {
    assert_eq!(m.len(), 1);
    assert!(!m[0].diverged);
    m[0].joint[0].tv + m[0].joint[1].tv
}

fn cpu(b: &Batch, p: Precision) -> f64 {
    tv(&CpuBackend::new(p).run(b, &|_| {}).expect("CPU run"))
}

fn gpu() -> Option<GpuContext> {
    let require = std::env::var("AFSMC_REQUIRE_GPU").is_ok_and(|v| v == "1");
    let filter = std::env::var("AFSMC_GPU_ADAPTER").ok();
    match GpuContext::new(filter.as_deref()) {
        Ok(c) => Some(c),
        Err(GpuError::NoAdapter(m)) => {
            assert!(!require, "no GPU adapter{m} and AFSMC_REQUIRE_GPU=1");
            println!("SKIPPED: no GPU adapter (set AFSMC_REQUIRE_GPU=1 to make this a failure)");
            None
        }
        Err(e) => panic!("GPU context: {e}"),
    }
}

/// `tv` on f64, f32, SIMD and (where there is an adapter) the GPU, printed as a table row,
/// and the f32 values further than `tol` relative from f64.
fn check(label: &str, b: &Batch, ctx: Option<&GpuContext>, tol: f64) -> Vec<String> {
    let f64_ = cpu(b, Precision::F64);
    let mut row = vec![
        ("f32", cpu(b, Precision::F32)),
        ("simd", cpu(b, Precision::simd())),
    ];
    if let Some(ctx) = ctx {
        let r = ctx
            .run(b, &GpuOptions::default(), &|_| {})
            .expect("GPU run");
        row.push(("gpu", tv(&r.metrics)));
    }
    let cells: Vec<String> = row
        .iter()
        .map(|(n, x)| format!("{n} {x:.2} ({:.1e})", (x - f64_).abs() / f64_))
        .collect();
    println!("{label}: tv f64 {f64_:.2}; {}", cells.join(", "));
    row.iter()
        .filter(|(_, x)| (x - f64_).abs() > tol * f64_)
        .map(|(n, x)| format!("{label}: {n} tv {x} vs f64 {f64_} (tol {tol:e})"))
        .collect()
}

#[test]
fn differenced_velocity_tv_in_f32_matches_f64() {
    // Measured (tv, N·m/s; f64 / f32 / SIMD / llvmpipe): 500 Hz low-pass 91.35 / 91.36 /
    // 91.36 / 91.36 (≤ 6.6e-5 relative), no low-pass 89.62 / 89.64 / 89.64 / 89.64
    // (≤ 1.8e-4). Differencing the absolute angle gave 1076 / 1071 / 1079 and 5990 / 6020 /
    // 6040 (11.7× and 67× f64).
    let ctx = gpu();
    let mut bad = check("500 Hz low-pass", &batch(500.0, 0.0), ctx.as_ref(), 1e-3);
    bad.extend(check("no low-pass", &batch(0.0, 0.0), ctx.as_ref(), 1e-3));
    // The 24-bit encoder (500 Hz low-pass): a count that flips at a code boundary moves the
    // differenced velocity by Δ/T = 3.7e-3 rad/s for a tick, and the loop carries that on, so
    // tv is chaotic in the last digits even in f64: moving e0 by ±1e-12 rad moved it by
    // 1.1e-3 and 6.1e-4, by ±1e-10 rad 8.2e-4 and 2.0e-3 (printed below). f32 reaches the
    // same spread: 8.1e-4 (f32), 1.0e-3 (SIMD), 2.9e-3 (llvmpipe), bound 5e-3. Rounding the
    // absolute angle gave 2200 / 2188 / 2190 against 1766 (0.25).
    let enc = batch(500.0, 16_777_216.0);
    bad.extend(check("24-bit encoder", &enc, ctx.as_ref(), 5e-3));
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    let base = cpu(&enc, Precision::F64);
    for d in [1e-12, -1e-12, 1e-10, -1e-10] {
        let mut p = enc.clone();
        p.plants[0].e0[0] = d;
        let x = cpu(&p, Precision::F64);
        println!(
            "24-bit encoder, f64 with e0 = {d:e} rad: tv {x:.2} ({:.1e} from e0 = 0)",
            (x - base).abs() / base
        );
    }
}
