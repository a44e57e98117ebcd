//! `[[spec]]` lower bounds: `min` beside `max`, either or both. A plant fails a
//! spec below `min` or above `max`; a diverged plant fails every spec. The failure counts
//! are checked against counts made here from the per-plant records, and against bounds
//! with a known answer (every plant passes / every plant fails).

use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::study::Study;

/// A small paper-mc-like study (8 plants, 0.2 s) with the given `[[spec]]` tables.
fn study(specs: &str) -> Study {
    let src = format!(
        "[sim]\nhorizon = 0.2\ndt = 1e-4\n[plant]\nm1 = {{ pct = 20 }}\ndist_amp1 = {{ uniform = [0.5, 2.0] }}\n\
         [controller]\nkind = \"afsmc\"\n[monte_carlo]\nsamples = 8\nseed = 7\n{specs}"
    );
    Study::from_toml(&src).unwrap()
}

#[test]
fn min_max_and_both_count_failures_on_either_side() {
    // First find the metric's values, then put the bounds between them.
    let probe = study("");
    let be = CpuBackend::new(Precision::F64);
    let run = afsmc::mc::run_study(&probe, probe.samples, &be, &|_, _| {}).unwrap();
    let mut v: Vec<f64> = run.records[0]
        .iter()
        .map(|m| {
            assert!(!m.diverged);
            m.get("tau.max").unwrap()
        })
        .collect();
    let values = v.clone();
    v.sort_by(f64::total_cmp);
    let lo = 0.5 * (v[1] + v[2]); // 2 plants below
    let hi = 0.5 * (v[6] + v[7]); // 1 plant above
    let s = study(&format!(
        "[[spec]]\nmetric = \"tau.max\"\nmin = {lo}\n\
         [[spec]]\nmetric = \"tau.max\"\nmax = {hi}\n\
         [[spec]]\nmetric = \"tau.max\"\nmin = {lo}\nmax = {hi}\n\
         [[spec]]\nmetric = \"tau.max\"\nmin = 0.0\n\
         [[spec]]\nmetric = \"tau.max\"\nmin = 1e9\n"
    ));
    assert_eq!(s.specs[0].label, format!("tau.max ≥ {lo}"));
    assert_eq!(s.specs[2].label, format!("{lo} ≤ tau.max ≤ {hi}"));
    // study.resolved.toml repeats both bounds.
    assert_eq!(Study::from_toml(&s.resolved_toml()).unwrap().specs, s.specs);
    let run = afsmc::mc::run_study(&s, s.samples, &be, &|_, _| {}).unwrap();
    let got = |run: &afsmc::mc::StudyRun| -> Vec<u64> {
        afsmc::results::summary::summarize(&s, run).controllers[0]
            .specs
            .iter()
            .map(|r| r.failures)
            .collect()
    };
    let below = values.iter().filter(|&&x| x < lo).count() as u64;
    let above = values.iter().filter(|&&x| x > hi).count() as u64;
    assert_eq!((below, above), (2, 1));
    assert_eq!(got(&run), vec![2, 1, 3, 0, 8]);

    // A diverged plant fails every spec, lower bounds included: mark the plant that passes
    // every bounded spec as diverged.
    let k = values.iter().position(|&x| x > lo && x < hi).unwrap();
    let mut div = run.clone();
    div.records[0][k].diverged = true;
    assert_eq!(got(&div), vec![3, 2, 4, 1, 8]);

    // summary.json carries both bounds, absent where a spec has none.
    let j =
        serde_json::to_value(&afsmc::results::summary::summarize(&s, &run).controllers[0].specs)
            .unwrap();
    assert_eq!(j[0]["min"].as_f64(), Some(lo));
    assert!(j[0].get("max").is_none());
    assert!(j[1].get("min").is_none());
    assert_eq!(j[1]["max"].as_f64(), Some(hi));
}
