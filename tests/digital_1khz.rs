//! `studies/digital-1khz.toml`: `studies/digital.toml`'s plants, seed and
//! controllers at a 1 kHz control rate. The paper's gains are unstable there (T·λ ≈ 9): with
//! ideal actuators every plant diverges and is counted as diverged, never averaged in; as
//! built, the torque limit holds the unstable loop in a limit cycle at the limit.

use afsmc::mc::run_study;
use afsmc::results::summary::summarize;
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::study::spec::Study;

const TEN: &str = include_str!("../studies/digital.toml");
const ONE: &str = include_str!("../studies/digital-1khz.toml");

/// `src` with every `from` replaced (which must occur).
fn with(src: &str, from: &str, to: &str) -> String {
    assert!(src.contains(from), "`{from}` not found");
    src.replace(from, to)
}

/// The 1 kHz study over a short horizon (the loop saturates or diverges within 0.05 s), one
/// run per plant (the study's noise replicates off: the counts below are per plant).
fn short(src: &str) -> Study {
    let src = with(src, "noise_replicates = 8", "noise_replicates = 1");
    Study::from_toml(&with(&src, "horizon = 2.0", "horizon = 0.3")).unwrap()
}

#[test]
fn the_1khz_study_is_the_digital_study_at_another_rate() {
    let ten = Study::from_toml(TEN).unwrap();
    let one = Study::from_toml(ONE).unwrap();
    assert_eq!(ten.sim.control_rate, Some(10_000.0));
    assert_eq!(one.sim.control_rate, Some(1_000.0));
    assert_eq!(one.dists, ten.dists, "same plants");
    assert_eq!(one.seed, ten.seed, "same seed");
    assert_eq!(one.samples, ten.samples);
    // Resolved, the two differ only in their name, description and rate.
    let (a, b) = (ten.resolved_toml(), one.resolved_toml());
    let differing: Vec<(&str, &str)> = a.lines().zip(b.lines()).filter(|(x, y)| x != y).collect();
    assert_eq!(a.lines().count(), b.lines().count());
    for (x, y) in &differing {
        let key = |l: &str| l.split('=').next().unwrap_or("").trim().to_string();
        assert_eq!(key(x), key(y), "{x} / {y}");
        assert!(
            ["name", "description", "control_rate", "mode"].contains(&key(x).as_str()),
            "differs beyond name, description and rate: {x} / {y}"
        );
    }
    assert!(differing.iter().any(|(x, _)| x.contains("control_rate")));
}

#[test]
fn as_built_the_torque_limit_holds_the_unstable_loop_at_the_limit() {
    let study = short(ONE);
    let n = 6;
    let run = run_study(&study, n, &CpuBackend::new(Precision::F32), &|_, _| {}).unwrap();
    let sum = summarize(&study, &run);
    assert_eq!(sum.controllers.len(), 2);
    for c in &sum.controllers {
        assert_eq!(c.diverged, 0, "{}: {:?}", c.name, c.diverged_ids);
        let stat = |m: &str| {
            c.metrics
                .iter()
                .find(|x| x.metric == m)
                .and_then(|x| x.summary.clone())
                .unwrap_or_else(|| panic!("{}: no {m}", c.name))
        };
        // At the torque limit most of the time, far from the 0.5 mm spec, and chattering
        // at ~29 000 N·m/s (1 s nominal runs of `afsmc reproduce`: 89–94 %, 6.5 mm).
        assert!(stat("sat").min > 0.5, "{}: sat {:?}", c.name, stat("sat"));
        assert!(stat("task.pos.max").min > 1e-3, "{}", c.name);
        assert!(stat("tv").min > 5_000.0, "{}", c.name);
        for s in &c.specs {
            assert_eq!(s.failures, n as u64, "{}: {}", c.name, s.label);
        }
    }
}

#[test]
fn without_the_torque_limit_every_plant_diverges_and_is_counted_not_averaged() {
    let src = with(ONE, "tau_max1 = 30.0", "tau_max1 = 0.0");
    let src = with(&src, "tau_max2 = 30.0", "tau_max2 = 0.0");
    let src = with(&src, "rate_max1 = 100000.0", "rate_max1 = 0.0");
    let src = with(&src, "rate_max2 = 100000.0", "rate_max2 = 0.0");
    let study = short(&src);
    let n = 6;
    let run = run_study(&study, n, &CpuBackend::new(Precision::F32), &|_, _| {}).unwrap();
    let sum = summarize(&study, &run);
    for c in &sum.controllers {
        assert_eq!(c.diverged, n, "{}", c.name);
        assert_eq!(c.diverged_ids, (0..n).collect::<Vec<_>>(), "{}", c.name);
        // No statistic over diverged plants: every metric is empty.
        for m in &c.metrics {
            assert!(m.summary.is_none(), "{}: {} averaged in", c.name, m.metric);
        }
        for s in &c.specs {
            assert_eq!(s.failures, n as u64, "{}: {}", c.name, s.label);
        }
    }
    for (ci, recs) in run.records.iter().enumerate() {
        for r in recs {
            let t = r.diverged_at.expect("a divergence time");
            assert!(t < 0.1, "controller {ci}: diverged at {t} s");
        }
    }
}
