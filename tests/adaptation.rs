//! Adaptation that survives noise: the dead zone, σ-modification and projection of the
//! adaptive laws (`[controller] dead_zone`, `leakage`, `mu_max`, `theta_max`), each off by
//! default (the pinned fingerprints of `tests/digital.rs` hold that bit for bit), each
//! checked against what it must do on the as-built study, and the WGSL twin against the CPU.
//!
//! GPU checks print `SKIPPED` and pass without an adapter unless `AFSMC_REQUIRE_GPU=1`.

use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::gpu::GpuBackend;
use afsmc::sim::{run_single, Backend, Batch, Metrics};
use afsmc::study::Study;
use std::sync::Arc;

mod common;
use common::gpu;

/// digital.toml's afsmc on `n` of its plants over `horizon` s (one run each).
fn as_built(n: usize, horizon: f64) -> Batch {
    let src = include_str!("../studies/digital.toml")
        .replace("horizon = 2.0 ", &format!("horizon = {horizon:?} "))
        .replace("noise_replicates = 8", "noise_replicates = 1");
    let study = Study::from_toml(&src).unwrap();
    let run = afsmc::mc::rows_in(&study, n, 0..n);
    let plants = run
        .iter()
        .enumerate()
        .map(|(i, r)| study.plant(i, r))
        .collect();
    let reference = Arc::new(study.reference().unwrap());
    study.batch(&study.controllers[0], plants, reference)
}

fn with(mut b: Batch, f: impl Fn(&mut afsmc::control::GainSpec)) -> Batch {
    for c in &mut b.controllers {
        f(&mut c.gains);
    }
    b
}

fn run(b: &Batch, p: Precision) -> Vec<Metrics> {
    CpuBackend::new(p).run(b, &|_| {}).unwrap()
}

fn theta_dev(m: &Metrics, b: &Batch) -> f64 {
    let t0 = &b.controllers[0].gains.theta0;
    m.theta
        .iter()
        .zip(t0)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn under_noise_each_modification_bounds_the_adaptation_as_it_must() {
    let b = as_built(4, 2.0);
    let mu0 = b.controllers[0].gains.mu0;
    let base = run(&b, Precision::F64);
    let mean_mu = |m: &[Metrics]| m.iter().map(|r| r.mu).sum::<f64>() / m.len() as f64;
    let report = |name: &str, m: &[Metrics]| {
        eprintln!(
            "{name:>28}: μ̂(2 s) mean {:.4} (μ0 {mu0}), max |θ − θ0| {:.3} N·m, p. task.pos.max {:.3} mm, tv {:.3e} N·m/s",
            mean_mu(m),
            m.iter().map(|r| theta_dev(r, &b)).fold(0.0, f64::max),
            1e3 * m.iter().map(|r| r.get("task.pos.max").unwrap()).fold(0.0, f64::max),
            m.iter().map(|r| r.get("tv").unwrap()).sum::<f64>() / m.len() as f64,
        )
    };
    report("paper law", &base);
    // The drift the modifications exist for: μ̂ grows under noise (‖s‖ never reaches 0).
    assert!(mean_mu(&base) > 1.5 * mu0, "{}", mean_mu(&base));

    // A dead zone wider than the noise: nothing adapts, θ and μ̂ stay where they started.
    let dz = with(b.clone(), |g| g.dead_zone = 1e3);
    let m = run(&dz, Precision::F64);
    report("dead zone s0 = 1e3", &m);
    for r in &m {
        assert_eq!(r.mu, mu0);
        assert_eq!(theta_dev(r, &b), 0.0);
    }
    // A realistic one (the noise's ‖s‖ is ~1 rad/s here): less drift.
    let m = run(&with(b.clone(), |g| g.dead_zone = 1.0), Precision::F64);
    report("dead zone s0 = 1", &m);
    assert!(mean_mu(&m) < mean_mu(&base));

    // σ-modification: μ̂ − μ0 = ∫ e^{−σ(T−t)} γρ‖s‖ dt ≤ γ·max(ρ‖s‖)/σ, and below the drift.
    let sigma = 20.0;
    let lk = with(b.clone(), |g| g.leakage = sigma);
    let m = run(&lk, Precision::F64);
    report("leakage σ = 20", &m);
    let gamma = b.controllers[0].gains.gamma;
    let (_, trace) = run_single::<f64>(&lk, 0, Some(1));
    let drive = trace
        .iter()
        .map(|p| {
            let rho = (p.e[0] * p.e[0] + p.e[1] * p.e[1]).max(1.0);
            rho * (p.s[0] * p.s[0] + p.s[1] * p.s[1]).sqrt()
        })
        .fold(0.0, f64::max);
    assert!(
        m[0].mu - mu0 <= gamma * drive / sigma * 1.001,
        "{} vs {}",
        m[0].mu,
        drive
    );
    assert!(mean_mu(&m) < mean_mu(&base));

    // Projection: μ̂ stops at its bound (within one step's growth), |θ| at its own.
    let pj = with(b.clone(), |g| {
        g.mu_max = 0.6;
        g.theta_max = 2.5;
    });
    let m = run(&pj, Precision::F64);
    report("projection μ ≤ 0.6, |θ| ≤ 2.5", &m);
    for r in &m {
        assert!(r.mu <= 0.6 * (1.0 + 1e-3) && r.mu > 0.59, "{}", r.mu);
        let th = r.theta.iter().flatten().fold(0.0f64, |a, x| a.max(x.abs()));
        assert!(th <= 2.5 * (1.0 + 1e-3), "{th}");
    }
}

#[test]
fn each_option_is_checked_when_the_study_is_read() {
    let src = include_str!("../studies/digital.toml");
    let err = |line: &str| {
        Study::from_toml(&src.replace("kind = \"afsmc\"\n", &format!("kind = \"afsmc\"\n{line}\n")))
            .unwrap_err()
            .to_string()
    };
    for (line, want) in [
        ("dead_zone = -1.0", "dead_zone: must be a finite number ≥ 0"),
        ("leakage = -0.5", "leakage: must be a finite number ≥ 0"),
        (
            "mu_max = 0.1",
            "mu_max: the projection bound 0.1 is below mu0",
        ),
        (
            "theta_max = 1.0",
            "theta_max: the projection bound 1 is below |theta0| = 2",
        ),
    ] {
        let e = err(line);
        assert!(e.contains(want), "{line}: {e}");
        assert_eq!(e.lines().count(), 1);
    }
    // Set, they resolve and read back; unset, the resolved study has none of them.
    let s = Study::from_toml(&src.replace(
        "kind = \"afsmc\"\n",
        "kind = \"afsmc\"\ndead_zone = 0.5\nleakage = 2.0\nmu_max = 3.0\ntheta_max = 4.0\n",
    ))
    .unwrap();
    let g = s.controllers[0].gains;
    assert_eq!(
        (g.dead_zone, g.leakage, g.mu_max, g.theta_max),
        (0.5, 2.0, 3.0, 4.0)
    );
    let back = Study::from_toml(&s.resolved_toml()).unwrap();
    assert_eq!(back.controllers[0].gains, g);
    let plain = Study::from_toml(src).unwrap().resolved_toml();
    assert!(!plain.contains("dead_zone") && !plain.contains("leakage"));
}

#[test]
fn the_simd_lanes_modify_the_adaptation_as_the_scalar_path_does() {
    // Ideal sensing, every option set to act: the lanes run the same generic law.
    let mut b = as_built(9, 0.3);
    for p in &mut b.plants {
        p.digital.noise_q = [0.0; 2];
        p.digital.counts = [0.0; 2];
    }
    let b = with(b, |g| {
        g.dead_zone = 0.05;
        g.leakage = 20.0;
        g.mu_max = 0.5;
        g.theta_max = 2.0;
    });
    let (s, v) = (run(&b, Precision::F32), run(&b, Precision::F32x8));
    for (x, y) in s.iter().zip(&v) {
        assert!((x.mu - y.mu).abs() <= 1e-5 * x.mu, "μ̂ {} vs {}", x.mu, y.mu);
        for (a, c) in x.theta.iter().flatten().zip(y.theta.iter().flatten()) {
            assert!((a - c).abs() <= 1e-4, "θ {a} vs {c}");
        }
        let (a, c) = (x.get("tv").unwrap(), y.get("tv").unwrap());
        assert!((a - c).abs() <= 1e-4 * a, "tv {a} vs {c}");
    }
}

/// A change of a controller's gains.
type SetGains = fn(&mut afsmc::control::GainSpec);

#[test]
fn the_wgsl_twin_modifies_the_adaptation_as_the_cpu_does() {
    let Some(ctx) = gpu() else { return };
    // Ideal sensing (the loop is smooth, so f32 paths agree closely) with every option on,
    // each set to act: 0.3 s of the as-built plants without their sensors' noise.
    let mut b = as_built(6, 0.3);
    for p in &mut b.plants {
        p.digital.noise_q = [0.0; 2];
        p.digital.counts = [0.0; 2];
    }
    let cases: [(&str, SetGains); 4] = [
        ("dead zone", |g| g.dead_zone = 0.05),
        ("leakage", |g| g.leakage = 20.0),
        ("projection", |g| {
            g.mu_max = 0.5;
            g.theta_max = 2.0;
        }),
        ("all", |g| {
            g.dead_zone = 0.05;
            g.leakage = 20.0;
            g.mu_max = 0.5;
            g.theta_max = 2.0;
        }),
    ];
    let be = GpuBackend::new(ctx);
    let plain = run(&b, Precision::F32);
    for (name, f) in cases {
        let bb = with(b.clone(), f);
        let cpu = run(&bb, Precision::F32);
        // The option acts here: μ̂ or θ moves away from the plain law's.
        let moved = cpu.iter().zip(&plain).any(|(x, y)| {
            (x.mu - y.mu).abs() > 1e-4 * y.mu
                || x.theta
                    .iter()
                    .flatten()
                    .zip(y.theta.iter().flatten())
                    .any(|(a, c)| (a - c).abs() > 1e-4)
        });
        assert!(moved, "{name}: the option does not act on this case");
        let gpu = be.run(&bb, &|_| {}).unwrap();
        let mut worst = 0.0f64;
        for (x, y) in cpu.iter().zip(&gpu) {
            assert_eq!(x.diverged, y.diverged);
            for ((n, a), (_, c)) in x.all().into_iter().zip(y.all()) {
                if n.ends_with("switching") {
                    // A count of reversals: an absolute share of the ticks.
                    let tol = afsmc::sim::metrics::SWITCHING_TOLERANCE;
                    assert!((a - c).abs() <= tol, "{name}: {n} cpu {a} gpu {c}");
                    continue;
                }
                let d = (a - c).abs() / a.abs().max(c.abs()).max(1e-12);
                if d > worst {
                    worst = d;
                }
                assert!(d <= 1e-3, "{name}: {n} cpu {a} gpu {c}");
            }
            assert!(
                (x.mu - y.mu).abs() <= 1e-4 * x.mu.abs().max(1.0),
                "{name}: μ̂ {} vs {}",
                x.mu,
                y.mu
            );
        }
        println!("{name}: GPU vs cpu-f32 worst relative difference {worst:.2e}");
    }
}
