//! The switching metrics (`joint1.switching`, `joint2.switching`, `switching`): the share of
//! control ticks at which the applied torque's change reverses sign, counted inside the
//! batch step (`sim::reversals`, and its WGSL twin, which the parity tests compare).
//!
//! Checked here against a brute-force count over a trace of every step of the same plant:
//! the torque at each control tick, its changes from tick to tick, the sign flips among the
//! nonzero ones. Exact counts, on the f64, f32 and SIMD CPU paths, in sampled mode with
//! several plant steps per tick (the torque held in between, rate-limited and saturated),
//! with sensor noise, and in continuous mode.

use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::{run_single, Backend, Metrics};
use afsmc::study::Study;
use std::sync::Arc;

/// afsmc against a fixed-gain SMC at 2 kHz (five plant steps per tick), noisy 16-bit
/// encoders, a rate limit and a torque limit low enough to bind.
const SAMPLED: &str = r#"
name = "switching"
[sim]
horizon = 0.3
dt = 1e-4
mode = "sampled"
control_rate = 2000.0
[plant]
m2 = { pct = 20 }
I2 = { pct = 20 }
tau_max1 = 20.0
tau_max2 = 20.0
rate_max1 = 100000.0
rate_max2 = 100000.0
counts1 = 65536.0
counts2 = 65536.0
noise_q1 = 9.59e-5
noise_q2 = 9.59e-5
velocity = "difference"
vel_cutoff = 300.0
[controller]
kind = "afsmc"
[[compare]]
name = "afsmc"
[[compare]]
name = "smc-fixed K=15"
kind = "smc-fixed"
K = [15.0, 15.0]
[monte_carlo]
samples = 5
seed = 11
"#;

const CONTINUOUS: &str = r#"
name = "switching-continuous"
[sim]
horizon = 0.2
dt = 1e-4
[plant]
m2 = { pct = 20 }
[controller]
kind = "afsmc"
[[compare]]
name = "afsmc"
[[compare]]
name = "smc-fuzzy"
kind = "smc-fuzzy"
[monte_carlo]
samples = 3
seed = 5
"#;

/// Ticks and flips per joint of a trace of every step (`trace[0]` is `t_0`, `trace[i]` the
/// end of step `i − 1` with the torque applied over it): the torque at the ticks' steps
/// `k = 0, every, 2·every, …`, and the sign flips of its significant tick-to-tick changes.
fn brute_force(trace: &[afsmc::sim::TracePoint], every: usize) -> (u64, [u64; 2]) {
    let at_ticks: Vec<[f64; 2]> = trace[1..].iter().step_by(every).map(|p| p.tau).collect();
    let mut flips = [0u64; 2];
    for (j, f) in flips.iter_mut().enumerate() {
        // A change counts when it is above 2⁻¹⁶ of the new torque (1 N·m floor): below, it
        // is rounding around a smooth extremum.
        let changes: Vec<f64> = at_ticks
            .windows(2)
            .filter_map(|w| {
                let d = w[1][j] - w[0][j];
                let scale = w[1][j].abs().max(1.0);
                (d.abs() > scale / 65536.0).then_some(d)
            })
            .collect();
        *f = changes
            .windows(2)
            .filter(|w| w[0].signum() != w[1].signum())
            .count() as u64;
    }
    (at_ticks.len() as u64, flips)
}

/// Every plant of `src` on `precision`'s batch path against the brute-force count of its
/// own single-plant replay in the same arithmetic; returns the records.
fn check(src: &str, precision: Precision, every: usize) -> Vec<Vec<Metrics>> {
    let study = Study::from_toml(src).unwrap();
    let be = CpuBackend::new(precision);
    let run = afsmc::mc::run_study(&study, study.samples, &be, &|_, _| {}).unwrap();
    let reference = Arc::new(study.reference().unwrap());
    for (ci, records) in run.records.iter().enumerate() {
        for (k, m) in records.iter().enumerate() {
            assert!(!m.diverged);
            let batch = study.batch(
                &study.controllers[ci],
                vec![run.plants[k]],
                reference.clone(),
            );
            let (single, trace) = match precision {
                Precision::F64 => run_single::<f64>(&batch, 0, Some(1)),
                _ => run_single::<f32>(&batch, 0, Some(1)),
            };
            let (ticks, flips) = brute_force(&trace, every);
            let label = format!("{} {} plant {k}", be.name(), study.controllers[ci].name);
            assert_eq!(single.switching.ticks, ticks, "{label}");
            assert_eq!(single.switching.flips, flips, "{label}: the single run");
            assert_eq!(m.switching.ticks, ticks, "{label}");
            assert_eq!(m.switching.flips, flips, "{label}: the batch");
            for (j, f) in flips.iter().enumerate() {
                let name = format!("joint{}.switching", j + 1);
                let want = *f as f64 / (ticks - 2) as f64;
                assert_eq!(m.get(&name), Some(want), "{label} {name}");
            }
            let both = m.get("switching").unwrap();
            assert_eq!(both, m.joint[0].switching.max(m.joint[1].switching));
        }
    }
    run.records
}

#[test]
fn sampled_counts_equal_a_brute_force_count_over_the_ticks() {
    // 3000 plant steps, a tick every 5: 600 ticks.
    for p in [Precision::F64, Precision::F32, Precision::simd()] {
        let records = check(SAMPLED, p, 5);
        assert!(records.iter().flatten().all(|m| m.switching.ticks == 600));
        // Under encoder noise both laws reverse at a large share of the ticks (afsmc's
        // adaptive switching term as much as the fixed gain's): what the as-built studies
        // found about chattering, now a number per plant.
        for (ci, r) in records.iter().enumerate() {
            let mut v: Vec<f64> = r.iter().map(|m| m.joint[0].switching).collect();
            v.sort_by(f64::total_cmp);
            eprintln!("controller {ci}: joint 1 switching {v:.3?}");
            assert!(v[0] > 0.2 && v[v.len() - 1] <= 1.0, "{v:?}");
        }
    }
}

#[test]
fn continuous_counts_every_plant_step_as_a_tick() {
    for p in [Precision::F64, Precision::F32] {
        let records = check(CONTINUOUS, p, 1);
        assert!(records.iter().flatten().all(|m| m.switching.ticks == 2000));
        // afsmc's torque is smooth in continuous mode: it rarely reverses.
        assert!(records[0].iter().all(|m| m.joint[0].switching < 0.05));
    }
}

#[test]
fn the_metric_is_a_study_metric_with_its_unit_and_meaning() {
    for name in ["joint1.switching", "joint2.switching", "switching"] {
        assert!(afsmc::sim::metrics::METRIC_NAMES.contains(&name));
        assert_eq!(afsmc::results::units::metric_si_unit(name), "");
        let what = afsmc::results::units::metric_definition(name);
        assert!(what.contains("control ticks"), "{name}: {what}");
    }
    // A spec on it parses and is judged like any other metric.
    let src = SAMPLED.replace(
        "[monte_carlo]",
        "[[spec]]\nmetric = \"switching\"\nmax = 0.5\n[monte_carlo]",
    );
    Study::from_toml(&src).unwrap();
}

#[test]
fn the_wgsl_twin_counts_the_same_reversals() {
    let require = std::env::var("AFSMC_REQUIRE_GPU").is_ok_and(|v| v == "1");
    let be = match afsmc::backend::select(afsmc::backend::BackendChoice::Gpu, None, Precision::F32)
    {
        Ok((be, _)) => be,
        Err(e) => {
            assert!(!require, "no GPU adapter and AFSMC_REQUIRE_GPU=1: {e}");
            println!("SKIPPED: no GPU adapter (set AFSMC_REQUIRE_GPU=1 to make this a failure)");
            return;
        }
    };
    let study = Study::from_toml(SAMPLED).unwrap();
    let cpu = CpuBackend::new(Precision::F32);
    let a = afsmc::mc::run_study(&study, study.samples, &cpu, &|_, _| {}).unwrap();
    let b = afsmc::mc::run_study(&study, study.samples, be.as_ref(), &|_, _| {}).unwrap();
    // Under encoder noise this loop is round-off sensitive (an ulp moves an encoder count,
    // and the chattering law amplifies it), so a plant's count on the two backends is two
    // realizations: per plant within 5 % of the ticks, over the plants within the
    // documented tolerance.
    let tol = afsmc::sim::metrics::SWITCHING_TOLERANCE;
    for (ci, (ra, rb)) in a.records.iter().zip(&b.records).enumerate() {
        for j in 0..2 {
            let (mut sa, mut sb, mut worst) = (0.0, 0.0, 0.0f64);
            for (x, y) in ra.iter().zip(rb) {
                assert_eq!(x.switching.ticks, y.switching.ticks);
                let (p, q) = (x.joint[j].switching, y.joint[j].switching);
                // Both count reversals under noise (far from 0).
                assert!(p > 0.2 && q > 0.2, "cpu {p} gpu {q}");
                worst = worst.max((p - q).abs());
                sa += p;
                sb += q;
            }
            let n = ra.len() as f64;
            let (ma, mb) = (sa / n, sb / n);
            eprintln!(
                "controller {ci} joint {}: mean cpu {ma:.4} gpu {mb:.4}, worst plant {worst:.4}",
                j + 1
            );
            assert!(worst <= 0.05, "controller {ci} joint {}: {worst}", j + 1);
            assert!(
                (ma - mb).abs() <= tol,
                "controller {ci} joint {}: {ma} vs {mb}",
                j + 1
            );
        }
    }
}
