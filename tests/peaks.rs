//! Peaks cover `t = 0`: an initial offset is its own peak on every backend (the maxima are
//! seeded on the host by `State::initial_at`, which the GPU uploads), while mean and RMS stay
//! over the step ends `t_1 … t_N` (sim/metrics.rs's module docs).
//!
//! The GPU case prints `SKIPPED` without an adapter unless `AFSMC_REQUIRE_GPU=1`.

use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::Backend;
use afsmc::study::Study;

/// An offset of 0.01 rad on joint 1, converging from the first step on (so every later
/// |e1| is smaller: the peak is the offset itself).
const OFFSET: &str = r#"
name = "offset"
[sim]
horizon = 0.05
dt = 1e-4
[plant]
e0_1 = 0.01
m2 = { pct = 10 }
[controller]
kind = "afsmc"
[monte_carlo]
samples = 3
seed = 1
"#;

fn check(be: &dyn Backend, tol: f64) {
    let study = Study::from_toml(OFFSET).unwrap();
    let run = afsmc::mc::run_study(&study, study.samples, be, &|_, _| {}).unwrap();
    for m in &run.records[0] {
        assert!(!m.diverged);
        let peak = m.get("joint1.pos.max").unwrap();
        assert!(
            (peak - 0.01).abs() <= tol * 0.01,
            "{}: joint1.pos.max = {peak}, want the initial offset 0.01",
            be.name()
        );
        // The task-space peak is the chord of the 0.01 rad offset at t = 0 (both links turn
        // by e1 with e2 = 0: |Δp| = 2·r·sin(e1/2) with r the distance from the base to the
        // tip), so it is > 0 and at least what any later sample gives.
        assert!(m.get("task.pos.max").unwrap() > 0.0);
        // Mean and RMS are over t_1..t_N: below the peak, as the error decays.
        assert!(m.get("joint1.pos.mean").unwrap() < peak);
        assert!(m.get("joint1.pos.rms").unwrap() < peak);
    }
}

#[test]
fn initial_offset_is_the_peak_on_the_cpu() {
    check(&CpuBackend::new(Precision::F64), 1e-15);
    check(&CpuBackend::new(Precision::F32), 1e-7);
    check(&CpuBackend::new(Precision::simd()), 1e-7);
}

#[test]
fn initial_offset_is_the_peak_on_the_gpu() {
    let require = std::env::var("AFSMC_REQUIRE_GPU").is_ok_and(|v| v == "1");
    match afsmc::backend::select(afsmc::backend::BackendChoice::Gpu, None, Precision::F32) {
        Ok((be, _)) => check(be.as_ref(), 1e-7),
        Err(e) if !require => println!("SKIPPED: no GPU adapter ({e})"),
        Err(e) => panic!("AFSMC_REQUIRE_GPU=1 but: {e}"),
    }
}
