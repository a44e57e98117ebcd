//! Noise replicates (`[monte_carlo] noise_replicates`): each plant run R times with the same
//! parameters and independent measurement noise. Replicate 0 is the run without replicates;
//! the other replicates differ by their noise only; a split of the design leaves every run
//! as it was; the variance split finds the noise where the noise is and the parameters where
//! they are; a replay in the batch's arithmetic is the run that was counted; a bad
//! `noise_replicates` is one line naming it.

use afsmc::mc::{run_range, run_study, StudyRun};
use afsmc::results::summary::summarize;
use afsmc::run::replay::replay_worst;
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::Metrics;
use afsmc::study::Study;

/// digital.toml, short: `samples` plants × 0.1 s, one controller, `extra` replacing the
/// `[monte_carlo]` table's seed line.
fn digital(samples: usize, extra: &str) -> String {
    let src = include_str!("../studies/digital.toml");
    let cut = src.find("[[compare]]").unwrap();
    let mc = src.find("[monte_carlo]").unwrap();
    format!(
        "{}{}",
        &src[..cut],
        &src[mc..]
            .replace("samples = 200", &format!("samples = {samples}"))
            .replace("seed = 11", &format!("seed = 11\n{extra}"))
    )
    .replace("horizon = 2.0 ", "horizon = 0.1 ")
    .replace("noise_replicates = 8", "")
}

fn study(src: &str) -> Study {
    Study::from_toml(src).unwrap_or_else(|e| panic!("{e}"))
}

fn f32() -> CpuBackend {
    CpuBackend::new(Precision::F32)
}

fn bits(m: &Metrics) -> Vec<u64> {
    let mut v: Vec<u64> = m.all().into_iter().map(|x| x.1.to_bits()).collect();
    v.push(m.diverged as u64);
    v
}

fn run(s: &Study, be: &CpuBackend) -> StudyRun {
    run_study(s, s.samples, be, &|_, _| {}).unwrap()
}

#[test]
fn replicate_zero_is_the_run_without_replicates_and_the_others_differ_by_noise() {
    let one = study(&digital(6, ""));
    let three = study(&digital(6, "noise_replicates = 3"));
    assert_eq!((one.replicates, three.replicates), (1, 3));
    let (a, b) = (run(&one, &f32()), run(&three, &f32()));
    assert_eq!((a.runs(), b.runs()), (6, 18));
    assert_eq!(b.plants.len(), 18);
    for i in 0..6 {
        // Replicate 0 is bit for bit the sample without replicates.
        assert_eq!(
            bits(&a.records[0][i]),
            bits(&b.records[0][3 * i]),
            "sample {i}"
        );
        // Same parameters, other noise: other numbers.
        for r in 1..3 {
            let k = 3 * i + r;
            assert_eq!(b.sample_of(k), i);
            assert_eq!(b.replicate_of(k), r);
            let (p0, pr) = (&b.plants[3 * i], &b.plants[k]);
            assert_eq!(p0.arm.m2, pr.arm.m2);
            assert_ne!(p0.digital.noise_key, pr.digital.noise_key);
            assert_ne!(
                b.records[0][3 * i].get("task.pos.max"),
                b.records[0][k].get("task.pos.max"),
                "sample {i} replicate {r}"
            );
        }
    }
}

#[test]
fn a_split_of_the_design_leaves_every_replicated_run_as_it_was() {
    let s = study(&digital(7, "noise_replicates = 2"));
    let whole = run(&s, &f32());
    let mut pieces: Vec<Metrics> = Vec::new();
    for r in [0..3, 3..4, 4..7] {
        let part = run_range(&s, 7, r.clone(), &f32(), &|_, _| {}).unwrap();
        assert_eq!(part.runs(), 2 * r.len());
        pieces.extend(part.records[0].iter().cloned());
    }
    assert_eq!(pieces.len(), whole.records[0].len());
    for (k, (x, y)) in pieces.iter().zip(&whole.records[0]).enumerate() {
        assert_eq!(bits(x), bits(y), "run {k}");
    }
    // The SIMD lanes draw the same noise; two threads or one give the same bits.
    let simd = CpuBackend {
        precision: Precision::F32x8,
        threads: Some(1),
        isa: None,
    };
    let a = run(&s, &simd);
    let b = run(
        &s,
        &CpuBackend {
            precision: Precision::F32x8,
            threads: Some(2),
            isa: None,
        },
    );
    for (x, y) in a.records[0].iter().zip(&b.records[0]) {
        assert_eq!(bits(x), bits(y));
    }
}

/// A study whose only randomness is the measurement noise (every parameter fixed), or whose
/// noise is negligible beside its parameters.
fn split_case(noise_only: bool) -> Study {
    let mut src = digital(24, "noise_replicates = 4");
    if noise_only {
        for p in ["m1", "m2", "I1", "I2"] {
            src = src.replace(&format!("{p} = {{ pct = 20 }}"), "");
        }
        src = src
            .replace("dist_amp1 = { uniform = [0.5, 2.0] }", "")
            .replace("dist_amp2 = { uniform = [0.5, 2.0] }", "")
            .replace("dist_phase1 = { uniform = [0.0, 1.0] }", "")
            .replace("dist_phase2 = { uniform = [0.0, 1.0] }", "");
    } else {
        // A noise of 1e-3 quantum: the encoder still rounds, but hardly differently.
        src = src
            .replace("noise_q1 = 9.59e-5", "noise_q1 = 9.59e-8")
            .replace("noise_q2 = 9.59e-5", "noise_q2 = 9.59e-8")
            .replace("counts1 = 65536.0", "counts1 = 0.0")
            .replace("counts2 = 65536.0", "counts2 = 0.0")
            .replace("velocity = \"difference\"", "velocity = \"exact\"")
            .replace("vel_cutoff = 500.0", "");
    }
    study(&src)
}

fn share(s: &Study, metric: &str) -> (f64, [f64; 2]) {
    let r = run(s, &f32());
    let sum = summarize(s, &r);
    let n = sum.controllers[0]
        .noise
        .iter()
        .find(|n| n.metric == metric)
        .unwrap();
    let sp = n.split.as_ref().unwrap();
    (sp.noise_share.unwrap(), sp.noise_share_ci95.unwrap())
}

#[test]
fn the_variance_split_finds_the_noise_where_it_is_and_the_parameters_where_they_are() {
    // Every plant identical: all of the variance is the noise's.
    let (a, [lo, hi]) = share(&split_case(true), "tau.rms");
    eprintln!("noise only: tau.rms noise share {a:.4} [{lo:.4}, {hi:.4}]");
    assert!(a > 0.95 && lo > 0.8 && hi <= 1.0, "{a} [{lo}, {hi}]");
    // Parameters varying, noise 10⁻⁷ rad on an exact-velocity loop: almost none is.
    let (b, [lo, hi]) = share(&split_case(false), "tau.rms");
    eprintln!("parameters only: tau.rms noise share {b:.2e} [{lo:.2e}, {hi:.2e}]");
    assert!(b < 0.01 && hi < 0.05, "{b} [{lo}, {hi}]");
}

#[test]
fn spec_failures_per_plant_add_up_and_the_interval_counts_plants() {
    let s = study(&digital(10, "noise_replicates = 4"));
    let r = run(&s, &f32());
    let sum = summarize(&s, &r);
    let cs = &sum.controllers[0];
    assert_eq!((cs.samples, cs.replicates), (10, 4));
    for sp in &cs.specs {
        let p = sp
            .plants
            .as_ref()
            .expect("per-plant failures with replicates");
        assert_eq!(p.plants, 10);
        assert_eq!(p.never + p.sometimes + p.always, 10);
        let prob = sp.probability.as_ref().unwrap();
        assert_eq!(prob.n, 40);
        assert_eq!(prob.k, sp.failures);
        // The effective sample size lies between the plants and the runs.
        assert!(
            p.effective_n >= 10.0 - 1e-9 && p.effective_n <= 40.0,
            "{}",
            p.effective_n
        );
        // Counted by hand from the records.
        let spec = s.specs.iter().find(|x| x.label == sp.label).unwrap();
        let fails = |k: usize| {
            let m = &r.records[0][k];
            m.diverged || spec.fails(m.get(&spec.metric))
        };
        let always = (0..10).filter(|&i| r.runs_of(i).all(fails)).count() as u64;
        assert_eq!(p.always, always, "{}", sp.label);
    }
    // Every key metric has a split; the sensitivities use 10 plant means.
    assert_eq!(cs.noise.len(), afsmc::mc::KEY_METRICS.len());
    let c = cs.sensitivities[0].correlation.as_ref().unwrap();
    assert_eq!(c.n, 10);
}

#[test]
fn a_replay_in_the_batch_arithmetic_is_the_run_that_was_counted() {
    let s = study(&digital(6, "noise_replicates = 2"));
    for p in [Precision::F32, Precision::F32x8] {
        let be = CpuBackend::new(p);
        let r = run(&s, &be);
        let sum = summarize(&s, &r);
        let rp = replay_worst(&s, &r, &sum).unwrap();
        let cases = &rp[0].worst;
        assert!(!cases.is_empty());
        for c in cases {
            assert!(c.exact);
            assert_eq!(c.arithmetic, p.to_string());
            for m in &c.checks {
                assert_eq!(m.replay_rel, Some(0.0), "{p}: {} {:?}", m.metric, c.sample);
                assert!(m.f64_rel.is_some());
            }
            // The picks name their replicate; the replayed plant is that run's.
            let pick = sum.controllers[0]
                .replay
                .iter()
                .find(|x| Some(x.sample) == c.sample && x.replicate == c.replicate);
            assert!(pick.is_some());
        }
        eprintln!(
            "{p}: f64 check worst {:?}",
            cases
                .iter()
                .filter_map(|c| c.f64_worst.clone())
                .collect::<Vec<_>>()
        );
    }
}

#[test]
fn noise_replicates_errors_are_one_line_naming_the_field() {
    let err = |extra: &str| {
        Study::from_toml(&digital(4, extra))
            .unwrap_err()
            .to_string()
    };
    for (extra, want) in [
        ("noise_replicates = 0", "must be in 1..=1024"),
        ("noise_replicates = 5000", "must be in 1..=1024"),
        ("noise_replicates = -1", "must be in 1..=1024"),
    ] {
        let e = err(extra);
        assert!(
            e.contains("monte_carlo.noise_replicates") && e.contains(want),
            "{e}"
        );
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    // Without noise every replicate would be the same run.
    let quiet = digital(4, "noise_replicates = 2")
        .replace("noise_q1 = 9.59e-5", "")
        .replace("noise_q2 = 9.59e-5", "");
    let e = Study::from_toml(&quiet).unwrap_err().to_string();
    assert!(
        e.contains("monte_carlo.noise_replicates") && e.contains("no measurement noise"),
        "{e}"
    );
    // The resolved study keeps the count, and reads back to the same study.
    let s = study(&digital(4, "noise_replicates = 3"));
    let text = s.resolved_toml();
    assert!(text.contains("noise_replicates = 3"), "{text}");
    assert_eq!(study(&text).replicates, 3);
    let s1 = study(&digital(4, ""));
    assert!(!s1.resolved_toml().contains("noise_replicates"));
}
