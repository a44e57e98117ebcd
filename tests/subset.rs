//! Subset simulation: the estimator of `stats::subset` on limit states with a
//! known answer (a cheap function in place of the plant), the plant driver of
//! `mc::subset` against plain Monte Carlo, reproducibility across backends and batch
//! splits, and the study-file errors of a subset spec.
//!
//! GPU checks print `SKIPPED` and pass without an adapter unless `AFSMC_REQUIRE_GPU=1`.

use afsmc::mc::subset::run_subset;
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::gpu::GpuBackend;
use afsmc::stats::subset::{subset_simulation, SubsetConfig, SubsetEstimate};
use afsmc::study::dist::Dist;
use afsmc::study::Study;

mod common;
use common::gpu;

fn cfg(seed: u64) -> SubsetConfig {
    SubsetConfig {
        p0: 0.1,
        samples_per_level: 1000,
        max_levels: 12,
        seed,
    }
}

/// Φ(−x) for x > 0 via the complementary error function.
fn phi_minus(x: f64) -> f64 {
    0.5 * statrs::function::erf::erfc(x / std::f64::consts::SQRT_2)
}

/// Seed sets of the CoV check. The estimate's spread is heavy-tailed (one low-probability
/// run dominates the sample standard deviation of 20), so the empirical CoV of 20 seeds
/// moves by ±50 % from one set of seeds to the next; of 100, by about ±12 %.
const SEED_SETS: u64 = 100;

/// Run [`SEED_SETS`] seeds; check the mean against `truth` (within 2 standard errors) and
/// the mean reported CoV against the empirical CoV of the estimates (within ±30 %).
fn check_seed_sets(name: &str, truth: f64, run: impl Fn(u64) -> SubsetEstimate) {
    let est: Vec<SubsetEstimate> = (0..SEED_SETS).map(|s| run(1000 + s)).collect();
    let p: Vec<f64> = est.iter().map(|e| e.probability).collect();
    let n = p.len() as f64;
    let mean = p.iter().sum::<f64>() / n;
    let sd = (p.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let se = sd / n.sqrt();
    let reported: f64 = est.iter().map(|e| e.cov.expect("cov")).sum::<f64>() / n;
    let observed = sd / mean;
    let runs = est.iter().map(|e| e.runs).sum::<usize>() as f64 / n;
    let acc: Vec<f64> = est[0].levels.iter().filter_map(|l| l.acceptance).collect();
    eprintln!(
        "{name}: truth {truth:.4e}, mean {mean:.4e} ± {se:.2e} (se), CoV reported {reported:.3} observed {observed:.3}, {runs:.0} runs/estimate, levels {}, acceptance {acc:.2?}",
        est[0].levels.len()
    );
    assert!(est.iter().all(|e| e.reached), "{name}: every run reaches b");
    assert!(
        (mean - truth).abs() <= 2.0 * se,
        "{name}: mean {mean:e} vs truth {truth:e}, 2 se = {:e}",
        2.0 * se
    );
    // Au & Beck's CoV treats the levels as uncorrelated, a lower bound; with adaptive
    // conditional sampling it sits at 0.73–0.96 of the empirical CoV over five sets of 100
    // seeds on both cases (the modified Metropolis chains: 0.68–0.85).
    let ratio = reported / observed;
    assert!(
        (0.7..=1.3).contains(&ratio),
        "{name}: reported CoV {reported} vs observed {observed}"
    );
    // The acceptance rates of the chain levels sit near the adaptation's target.
    assert!(
        acc.iter().all(|&a| (0.2..=0.7).contains(&a)),
        "{name}: acceptance {acc:?}"
    );
}

#[test]
fn linear_limit_state_beta_4_75_in_ten_dimensions() {
    // y = Σ u_i / √10 is standard normal: P(y > 4.75) = Φ(−4.75) ≈ 1.02e-6.
    let d = 10;
    let truth = phi_minus(4.75);
    assert!((truth - 1.017e-6).abs() < 1e-9);
    check_seed_sets("linear β = 4.75, d = 10", truth, |seed| {
        subset_simulation::<()>(d, 4.75, &cfg(seed), |u| {
            Ok(u.iter()
                .map(|x| x.iter().sum::<f64>() / (d as f64).sqrt())
                .collect())
        })
        .unwrap()
    });
}

#[test]
fn nonlinear_limit_state_parabola() {
    // y = v₁ − κ v₂² in d = 10, with v₁ = Σ u_i/√10 and v₂ = (u₁ − u₂)/√2 orthonormal
    // directions (so v₁, v₂ are independent standard normals): P(y > b) =
    // ∫ φ(t) Φ(−b − κ t²) dt, by the trapezoidal rule on [−12, 12] (smooth integrand,
    // negligible beyond). The failure region {v₁ > b + κ v₂²} is one curved region.
    let (kappa, b) = (0.15_f64, 4.0_f64);
    let h = 1e-3;
    let phi = |t: f64| (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let f = |t: f64| phi(t) * phi_minus(b + kappa * t * t);
    let m = (24.0 / h) as usize;
    let truth =
        h * ((1..m).map(|i| f(-12.0 + i as f64 * h)).sum::<f64>() + 0.5 * (f(-12.0) + f(12.0)));
    // Below the flat (κ = 0) value Φ(−b); above half the Laplace value Φ(−b)/√(1 + 2κb).
    assert!(
        truth < phi_minus(b) && truth > 0.5 * phi_minus(b) / (1.0 + 2.0 * kappa * b).sqrt(),
        "{truth}"
    );
    let d = 10;
    check_seed_sets("parabola v₁ − 0.15 v₂² > 4, d = 10", truth, |seed| {
        subset_simulation::<()>(d, b, &cfg(seed), |u| {
            Ok(u.iter()
                .map(|x| {
                    let v1 = x.iter().sum::<f64>() / (d as f64).sqrt();
                    let v2 = (x[0] - x[1]) / 2f64.sqrt();
                    v1 - kappa * v2 * v2
                })
                .collect())
        })
        .unwrap()
    });
}

/// A limit state with noise: `y = cos φ · Σ u_i/√10 + sin φ · ε`, where `ε` is a standard
/// normal drawn for each evaluation (the measurement noise of a chain state), so `y` is
/// standard normal over both and `P(y > b) = Φ(−b)`.
fn noisy_state(
    seed: u64,
    phi: f64,
    fresh: bool,
) -> impl FnMut(&[Vec<f64>]) -> Result<Vec<f64>, ()> {
    use rand::SeedableRng;
    use rand_distr::Distribution;
    let mut count = 0u64;
    move |u: &[Vec<f64>]| {
        Ok(u.iter()
            .map(|x| {
                let v1 = x.iter().sum::<f64>() / (x.len() as f64).sqrt();
                // Fresh: keyed by the evaluation; frozen: one realization for every state
                // (what keying every state by sample 0 did).
                let k = if fresh { count } else { 0 };
                count += 1;
                let mut rng = rand::rngs::StdRng::seed_from_u64(seed ^ (k << 20) ^ 0x9e37);
                let e: f64 = rand_distr::StandardNormal.sample(&mut rng);
                phi.cos() * v1 + phi.sin() * e
            })
            .collect())
    }
}

#[test]
fn noise_drawn_afresh_per_chain_state_gives_the_probability_over_parameters_and_noise() {
    // Noise carries a quarter of y's variance (sin φ = 1/2); P(y > 4) = Φ(−4) = 3.17e-5.
    let (phi, b) = (std::f64::consts::FRAC_PI_6, 4.0);
    let truth = phi_minus(b);
    let est: Vec<SubsetEstimate> = (0..20)
        .map(|s| {
            subset_simulation(10, b, &cfg(1000 + s), noisy_state(1000 + s, phi, true)).unwrap()
        })
        .collect();
    let p: Vec<f64> = est.iter().map(|e| e.probability).collect();
    let mean = p.iter().sum::<f64>() / 20.0;
    let sd = (p.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 19.0).sqrt();
    let reported = est.iter().map(|e| e.cov.unwrap()).sum::<f64>() / 20.0;
    let acc: Vec<f64> = est[0].levels.iter().filter_map(|l| l.acceptance).collect();
    eprintln!(
        "fresh noise: truth {truth:.4e}, mean {mean:.4e} ± {:.2e} (se), CoV reported {reported:.3} observed {:.3}, acceptance {acc:.2?}",
        sd / 20f64.sqrt(),
        sd / mean
    );
    // Unbiased for the probability over parameters and noise. (The chains mix more slowly
    // as the noise, redrawn whole at each proposal, must land in its tail too: acceptance
    // falls level by level, and the estimator's CoV, which assumes independent levels,
    // understates the observed spread, 1.8× here.)
    assert!(est.iter().all(|e| e.reached));
    assert!(
        (mean - truth).abs() <= 2.0 * sd / 20f64.sqrt(),
        "{mean:e} vs {truth:e}"
    );
    // One frozen realization ε₀ instead answers P(cos φ·v₁ > b − sin φ·ε₀), which is
    // another number for every ε₀: averaged over seeds it is far from Φ(−4) (the mean of
    // Φ(−(b − ε/2)/cos φ) over ε is Φ(−4) only by Jensen's luck, and the spread is huge).
    let frozen: Vec<f64> = (0..20)
        .map(|s| {
            subset_simulation(10, b, &cfg(1000 + s), noisy_state(1000 + s, phi, false))
                .unwrap()
                .probability
        })
        .collect();
    let (lo, hi) = frozen
        .iter()
        .fold((f64::INFINITY, 0f64), |(a, c), &p| (a.min(p), c.max(p)));
    eprintln!("frozen noise: estimates from {lo:.2e} to {hi:.2e} (truth {truth:.2e})");
    // Conditional answers spread over orders of magnitude, the joint one does not.
    assert!(hi / lo > 30.0, "frozen noise spread {lo:e}..{hi:e}");
}

#[test]
fn estimator_reproducible_from_seed_and_reports_levels() {
    let run = |seed| {
        subset_simulation::<()>(3, 3.5, &cfg(seed), |u| {
            Ok(u.iter().map(|x| x[0] + 0.2 * x[1] * x[2]).collect())
        })
        .unwrap()
    };
    let (a, b, c) = (run(5), run(5), run(6));
    assert_eq!(a.all_samples, b.all_samples);
    assert_eq!(a.probability, b.probability);
    assert_ne!(a.all_samples, c.all_samples);
    // Thresholds increase; every intermediate level keeps p0 of its samples, or a few
    // fewer where a chain's repeated state ties at the threshold (both copies then lie
    // on it, not above).
    let th: Vec<f64> = a.levels.iter().map(|l| l.threshold).collect();
    assert!(th.windows(2).all(|w| w[0] < w[1]), "{th:?}");
    assert_eq!(*th.last().unwrap(), 3.5);
    for l in &a.levels[..a.levels.len() - 1] {
        assert!(
            l.probability <= 0.1 + 1e-12 && l.probability >= 0.095,
            "{l:?}"
        );
    }
    // Runs: 1000 at level 0, then one per chain step: the level's 1000 states less the
    // seeds, the previous level's samples above its threshold.
    assert_eq!(a.levels[0].runs, 1000);
    for w in a.levels.windows(2) {
        let seeds = (w[0].probability * 1000.0).round() as usize;
        assert_eq!(w[1].runs, 1000 - seeds, "{:?}", w[1]);
    }
    assert_eq!(a.runs, a.levels.iter().map(|l| l.runs).sum::<usize>());
    // The interval contains the estimate; the design point fails.
    let [lo, hi] = a.interval.unwrap();
    assert!(lo < a.probability && a.probability < hi);
    let (u, y) = a.design_point.clone().unwrap();
    assert!(y > 3.5 && (u[0] + 0.2 * u[1] * u[2] - y).abs() < 1e-12);
}

#[test]
fn standard_normal_map_inverts_and_handles_every_kind() {
    let ds = [
        Dist::Uniform { lo: 0.5, hi: 2.0 },
        Dist::Normal {
            mean: 1.0,
            sd: 0.1,
            min: None,
            max: None,
        },
        Dist::Normal {
            mean: 0.125,
            sd: 0.01,
            min: Some(0.1),
            max: Some(0.15),
        },
        Dist::LogNormal {
            median: 0.2,
            sigma: 0.5,
        },
    ];
    for d in ds {
        for z in [-3.0, -1.0, 0.0, 0.7, 2.5] {
            let x = d.from_standard_normal(z);
            let (lo, hi) = d.support();
            assert!(x >= lo && x <= hi, "{d}: {x}");
            assert!((d.to_standard_normal(x) - z).abs() < 1e-7, "{d} at {z}");
        }
    }
    // Uniform: Φ(1) of the way along.
    let u = Dist::Uniform { lo: 0.0, hi: 2.0 }.from_standard_normal(1.0);
    assert!((u - 2.0 * (1.0 - phi_minus(1.0))).abs() < 1e-14);
    // Normal: the identity up to location and scale.
    let n = Dist::Normal {
        mean: 1.0,
        sd: 0.1,
        min: None,
        max: None,
    };
    assert!((n.from_standard_normal(-2.0) - 0.8).abs() < 1e-8);
    assert_eq!(Dist::Fixed(0.3).from_standard_normal(5.0), 0.3);
}

// ------------------------------------------------------------------------------- plant

/// A short study with four varying parameters; `spec` is appended.
fn plant_study(spec: &str) -> Study {
    let src = format!(
        r#"
name = "subset-plant"
[sim]
horizon = 0.3
dt = 2e-4
[plant]
m2 = {{ pct = 20 }}
I2 = {{ pct = 20 }}
dist_amp1 = {{ uniform = [0.5, 2.0] }}
dist_amp2 = {{ uniform = [0.5, 2.0] }}
[controller]
kind = "afsmc"
[monte_carlo]
samples = 10000
seed = 11
{spec}
"#
    );
    Study::from_toml(&src).unwrap_or_else(|e| panic!("{e}"))
}

/// The threshold of the plant test: about the 99.4 % quantile of task.pos.max in this study
/// (a 30 000-plant run gave P = 0.0058 [0.0050, 0.0068]; the test checks the plain MC
/// rate it gives).
const PLANT_MAX: f64 = 2.29e-4;

fn plant_subset_spec(n: usize, seed: u64) -> String {
    format!(
        "[[spec]]\nmetric = \"task.pos.max\"\nmax = {PLANT_MAX:e}\nestimate = \"subset\"\np0 = 0.1\nsamples_per_level = {n}\nseed = {seed}\n"
    )
}

#[test]
fn plant_subset_agrees_with_plain_monte_carlo_near_one_percent() {
    let study = plant_study(&plant_subset_spec(1000, 3));
    let be = CpuBackend::new(Precision::F32x8);
    // Plain Monte Carlo of the same spec.
    let run = afsmc::mc::run_study(&study, study.samples, &be, &|_, _| {}).unwrap();
    let summary = afsmc::results::summary::summarize(&study, &run);
    let mc = summary.controllers[0].specs[0].probability.clone().unwrap();
    let sub = run_subset(&study, 0, 0, &be, 4096).unwrap();
    let [lo, hi] = sub.estimate.interval.unwrap();
    eprintln!(
        "plain MC {:.4} [{:.4}, {:.4}] ({} plants); subset {:.4} [{lo:.4}, {hi:.4}] CoV {:.3} ({} runs, {} levels)",
        mc.p_hat,
        mc.lo,
        mc.hi,
        study.samples,
        sub.estimate.probability,
        sub.estimate.cov.unwrap(),
        sub.estimate.runs,
        sub.estimate.levels.len()
    );
    assert!(
        (0.002..0.02).contains(&mc.p_hat),
        "threshold gives P ≈ 1e-2"
    );
    // They agree within their intervals (the 95 % intervals overlap), and the estimates
    // are within a factor 2 of each other.
    assert!(lo <= mc.hi && mc.lo <= hi, "intervals overlap");
    assert!((sub.estimate.probability / mc.p_hat).ln().abs() < 2f64.ln());
    assert!(sub.estimate.levels.len() >= 2, "needs a chain level");
    // The design point fails and its f64 replay agrees with the batch value.
    let dp = sub.design_point.as_ref().unwrap();
    let (b, r) = (dp.batch_value.unwrap(), dp.replay_value.unwrap());
    assert!(b > PLANT_MAX);
    assert!((b - r).abs() <= 1e-3 * r, "batch {b} vs f64 replay {r}");
}

#[test]
fn plant_chains_reproducible_across_backends_and_batch_splits() {
    let study = plant_study(&plant_subset_spec(100, 9));
    let base = run_subset(&study, 0, 0, &CpuBackend::new(Precision::F32), 4096).unwrap();
    assert!(
        base.estimate.levels.len() >= 2,
        "a chain level is exercised"
    );
    let one_thread = CpuBackend {
        precision: Precision::F32x8,
        threads: Some(1),
        isa: None,
    };
    let mut runs = vec![
        (
            "cpu-f32x8, 1 thread, batches of 7",
            run_subset(&study, 0, 0, &one_thread, 7),
        ),
        (
            "cpu-f32x16, batches of 33",
            run_subset(&study, 0, 0, &CpuBackend::new(Precision::F32x16), 33),
        ),
    ];
    if let Some(ctx) = gpu() {
        runs.push(("gpu", run_subset(&study, 0, 0, &GpuBackend::new(ctx), 4096)));
    }
    for (name, r) in runs {
        let r = r.unwrap();
        assert_eq!(
            r.estimate.all_samples, base.estimate.all_samples,
            "{name}: chains differ"
        );
        assert_eq!(r.estimate.probability, base.estimate.probability, "{name}");
        assert_eq!(r.estimate.runs, base.estimate.runs, "{name}");
        for (a, b) in r.estimate.levels.iter().zip(&base.estimate.levels) {
            assert!(
                (a.threshold - b.threshold).abs() <= 1e-4 * b.threshold.abs(),
                "{name}: thresholds {} vs {}",
                a.threshold,
                b.threshold
            );
        }
    }
    // Another seed gives other chains.
    let other = plant_study(&plant_subset_spec(100, 10));
    let o = run_subset(&other, 0, 0, &CpuBackend::new(Precision::F32), 4096).unwrap();
    assert_ne!(o.estimate.all_samples, base.estimate.all_samples);
}

// ------------------------------------------------------------------------------ errors

fn err(spec: &str) -> String {
    let src = format!(
        "[sim]\nhorizon = 0.1\ndt = 1e-4\n[plant]\nm1 = {{ pct = 10 }}\n[controller]\nkind = \"afsmc\"\n{spec}"
    );
    match Study::from_toml(&src) {
        Ok(_) => panic!("accepted: {spec}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn subset_spec_errors_are_one_line_and_name_the_field() {
    let spec = |extra: &str| {
        format!("[[spec]]\nmetric = \"task.pos.max\"\nmax = 1e-3\nestimate = \"subset\"\n{extra}")
    };
    for (extra, field, want) in [
        ("p0 = 0.0", "spec[0].p0", "(0, 0.5]"),
        // The limit state is defined on `max` only.
        ("min = 1e-4", "spec[0].min", "upper bound"),
        ("p0 = 0.7", "spec[0].p0", "(0, 0.5]"),
        ("p0 = -0.1", "spec[0].p0", "(0, 0.5]"),
        ("samples_per_level = 5", "spec[0].samples_per_level", "≥ 10"),
        (
            "samples_per_level = 1234",
            "spec[0].samples_per_level",
            "whole number",
        ),
        ("samples_per_level = -3", "spec[0].samples_per_level", "≥ 0"),
        ("max_levels = 1", "spec[0].max_levels", "2..=50"),
        ("seed = -1", "spec[0].seed", "≥ 0"),
    ] {
        let e = err(&spec(extra));
        assert!(e.contains(field) && e.contains(want), "{extra}: {e}");
        assert!(!e.contains('\n'), "{e}");
        assert!(e.starts_with("line "), "carries the line: {e}");
    }
    // Unknown estimator; subset settings on a plain spec.
    let e = err("[[spec]]\nmetric = \"tv\"\nmax = 1.0\nestimate = \"importance\"\n");
    assert!(
        e.contains("spec[0].estimate") && e.contains("unknown estimate"),
        "{e}"
    );
    let e = err("[[spec]]\nmetric = \"tv\"\nmax = 1.0\np0 = 0.1\n");
    assert!(
        e.contains("spec[0].p0") && e.contains("only meaningful"),
        "{e}"
    );
    // A subset spec needs a threshold.
    let e = err("[[spec]]\nmetric = \"tv\"\nestimate = \"subset\"\n");
    assert!(e.contains("max") && !e.contains('\n'), "{e}");
    // No distributed parameter: nothing has a CDF to map.
    let src = "[sim]\nhorizon = 0.1\ndt = 1e-4\n[controller]\nkind = \"afsmc\"\n[[spec]]\nmetric = \"tv\"\nmax = 1.0\nestimate = \"subset\"\n";
    let e = Study::from_toml(src).unwrap_err().to_string();
    assert!(e.contains("spec[0].estimate") && e.contains("CDF"), "{e}");
    // Defaults and the echo.
    let src = "[sim]\nhorizon = 0.1\ndt = 1e-4\n[plant]\nm1 = { pct = 10 }\n[controller]\nkind = \"afsmc\"\n[monte_carlo]\nseed = 42\n[[spec]]\nmetric = \"tv\"\nmax = 1.0\nestimate = \"subset\"\n";
    let s = Study::from_toml(src).unwrap();
    let c = s.specs[0].subset.unwrap();
    assert_eq!(
        (c.p0, c.samples_per_level, c.max_levels, c.seed),
        (0.1, 1000, 10, 42)
    );
    let echo = Study::from_toml(&s.resolved_toml()).unwrap();
    assert_eq!(echo.specs, s.specs);
}

#[test]
fn subset_estimate_reaches_summary_json_and_the_report() {
    let mut study = plant_study(&plant_subset_spec(100, 4));
    study.samples = 20;
    let be = CpuBackend::new(Precision::F32x8);
    let run = afsmc::mc::run_study(&study, study.samples, &be, &|_, _| {}).unwrap();
    let mut summary = afsmc::results::summary::summarize(&study, &run);
    summary.subset = afsmc::mc::subset::run_all(&study, &be, 4096, &|_| {}).unwrap();
    assert_eq!(summary.subset.len(), 1);
    let r = &summary.subset[0];
    let dir = std::env::temp_dir().join(format!("afsmc-subset-report-{}", std::process::id()));
    afsmc::run::study_out::write_all(&study, &run, &summary, &dir, &|_| {}).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let s = &json["summary"]["subset"][0];
    assert_eq!(s["probability"].as_f64().unwrap(), r.estimate.probability);
    assert_eq!(s["runs"].as_u64().unwrap() as usize, r.estimate.runs);
    assert_eq!(
        s["levels"].as_array().unwrap().len(),
        r.estimate.levels.len()
    );
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("## Rare failures: subset simulation"));
    assert!(
        md.contains(&afsmc::report::subset::headline(r)),
        "headline in the report"
    );
    // The level table's thresholds in mm, as the rest of the report (it was in m).
    assert!(
        md.contains("| level | conditioned on metric > [mm] | next threshold [mm] |"),
        "{md}"
    );
    let level0 = &r.estimate.levels[0];
    let row = format!(
        "| 0 | — (direct MC) | {} |",
        afsmc::report::format::mval("task.pos.max", level0.threshold)
    );
    assert!(md.contains(&row), "{row}");
    assert!(level0.threshold < 0.01 && level0.threshold * 1e3 > 0.01);
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains("Rare failures: subset simulation"));
    let _ = std::fs::remove_dir_all(&dir);
}
