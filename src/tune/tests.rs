//! Tests of the engine on its own: the statistics, the design and the step bound.

use super::*;

#[test]
fn statistics_treat_divergence_as_infinite() {
    use super::search::statistic;
    let v = [1.0, 2.0, 3.0, f64::INFINITY];
    assert_eq!(statistic(&v, Statistic::Max, None), f64::INFINITY);
    assert_eq!(statistic(&v, Statistic::Mean, None), f64::INFINITY);
    assert_eq!(statistic(&v, Statistic::P50, None), 2.5);
    assert_eq!(statistic(&v, Statistic::P95, None), f64::INFINITY);
    assert_eq!(statistic(&v, Statistic::Failure, Some(2.5)), 0.5);
    assert_eq!(statistic(&[1.0, 2.0, 3.0], Statistic::P95, None), 2.9);
}

#[test]
fn latin_hypercube_is_stratified_and_deterministic() {
    let a = search::lhs_box(8, &[0.0, 0.5], &[1.0, 1.0], 5);
    assert_eq!(a, search::lhs_box(8, &[0.0, 0.5], &[1.0, 1.0], 5));
    let mut strata: Vec<usize> = a.iter().map(|p| (p[0] * 8.0) as usize).collect();
    strata.sort();
    assert_eq!(strata, (0..8).collect::<Vec<_>>());
    assert!(a.iter().all(|p| (0.5..=1.0).contains(&p[1])));
}

#[test]
fn the_shipped_study_parses_and_most_of_round_one_runs() {
    let st = TuneStudy::from_file(std::path::Path::new("studies/tune-afsmc.toml")).unwrap();
    let t = &st.tune;
    assert!(t.candidates >= 256);
    // Every gain of the paper's law (the adaptation options, the sensor settings and the
    // control rate are not searched there: it runs in continuous mode).
    let options = ["dead_zone", "leakage", "mu_max", "theta_max"];
    let afsmc_dims = DIMS
        .iter()
        .filter(|d| spec::law_uses(crate::control::ControllerKind::Afsmc, d.0))
        .filter(|d| {
            !options.contains(&d.0) && !spec::SENSOR_DIMS.contains(&d.0) && d.0 != spec::RATE_DIM
        })
        .count();
    assert_eq!(t.space.searched().len(), afsmc_dims);
    assert_ne!(t.validation_seed, st.study.seed);
    assert_eq!(t.constraints.len(), 3);
    // The step bound (no simulation): the share of round 1 it excludes.
    let plants = plants_of(&st.study, st.study.samples, st.study.seed).unwrap();
    let worst = search::worst_arm(&st.study, &plants);
    let nd = t.space.searched().len();
    let pts = search::lhs_box(
        t.candidates,
        &vec![0.0; nd],
        &vec![1.0; nd],
        search::design_seed(st.study.seed, 1),
    );
    let c = search::make_candidates(&st, &pts, 1, 0, &worst);
    let excluded = c.iter().filter(|c| c.step_excluded).count();
    assert!(
        excluded < t.candidates / 2,
        "{excluded} of {} excluded",
        t.candidates
    );
    // The base gains themselves pass the bound on these plants.
    assert!(!search::step_bound(&st.study, &st.study.controllers[0].gains, &vec![], &worst).1);
}

#[test]
fn sampled_mode_excludes_by_the_control_periods_bound() {
    let src = |mode: &str| {
        format!(
            "name = \"t\"\n[sim]\nhorizon = 0.1\ndt = 1e-4\n{mode}\n[plant]\nm1 = {{ pct = 20 }}\n[controller]\nkind = \"afsmc\"\n[monte_carlo]\nsamples = 4\nseed = 3\n[tune]\nobjective = {{ metric = \"task.pos.max\", statistic = \"p95\" }}\n[tune.space]\nA = {{ min = 20, max = 2000 }}\n"
        )
    };
    let cont = TuneStudy::from_toml(&src("")).unwrap();
    let samp = TuneStudy::from_toml(&src("mode = \"sampled\"\ncontrol_rate = 1000.0")).unwrap();
    assert_eq!(
        search::step_rule(&cont.study),
        ("dt·λ_fast", search::STEP_LIMIT)
    );
    assert_eq!(
        search::step_rule(&samp.study),
        ("T_c·λ_fast", crate::sim::stability::STABLE)
    );
    let arm = cont.study.model;
    let mut g = cont.study.controllers[0].gains;
    // The paper's gains at 1 kHz: T_c·λ ≈ 9 (unstable), dt·λ ≈ 0.9 at 10 kHz.
    let (hc, xc) = search::step_bound(&cont.study, &g, &vec![], &arm);
    let (hs, xs) = search::step_bound(&samp.study, &g, &vec![], &arm);
    assert!((hs / hc - 10.0).abs() < 1e-9, "{hs} vs {hc}");
    assert!(
        !xc && hs > 2.0 && xs,
        "continuous {hc} {xc}, sampled {hs} {xs}"
    );
    // Softer gains pass both.
    g.a = [20.0, 20.0];
    g.theta0 = g.theta0.map(|r| r.map(|x| 0.1 * x));
    g.mu0 = 0.05;
    let (hs, xs) = search::step_bound(&samp.study, &g, &vec![], &arm);
    assert!(hs < 2.0 && !xs, "{hs}");
}

#[test]
fn failure_intervals_over_replicated_runs_count_plants() {
    let st = TuneStudy::from_toml(
        "name = \"t\"\n[sim]\nhorizon = 0.05\ndt = 1e-4\nmode = \"sampled\"\ncontrol_rate = 10000.0\n[plant]\nm1 = { pct = 20 }\nnoise_q1 = 1e-4\nnoise_q2 = 1e-4\n[controller]\nkind = \"afsmc\"\n[monte_carlo]\nsamples = 5\nseed = 3\nnoise_replicates = 3\n[[spec]]\nmetric = \"task.pos.max\"\nmax = 3e-4\n[tune]\nobjective = { metric = \"task.pos.max\", statistic = \"p95\" }\n[tune.space]\nA = { min = 20, max = 200 }\n",
    )
    .unwrap();
    let plants = plants_of(&st.study, 5, 3).unwrap();
    assert_eq!(plants.len(), 15);
    let reference = std::sync::Arc::new(st.study.reference().unwrap());
    let be = crate::sim::cpu::CpuBackend::new(crate::sim::cpu::Precision::F32);
    let g = st.study.controllers[0].gains;
    let recs = search::run_grid(&st.study, &be, &[g], &[vec![]], &plants, reference, &|_| {})
        .unwrap()
        .remove(0);
    let f = failures(&st, &recs);
    let spec = &st.study.specs[0];
    let per: Vec<(u64, u64)> = recs
        .chunks(3)
        .map(|c| {
            let k = c
                .iter()
                .filter(|m| m.diverged || spec.fails(m.get(&spec.metric)))
                .count() as u64;
            (k, 3)
        })
        .collect();
    let want = stats::replicates::clustered_proportion(&per, 0.95)
        .unwrap()
        .overall;
    let got = f[1].probability.clone().unwrap();
    assert_eq!((got.k, got.n), (want.k, 15));
    assert_eq!((got.lo, got.hi), (want.lo, want.hi));
}
