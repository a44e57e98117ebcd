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
    assert_eq!(t.space.searched().len(), DIMS.len());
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
    assert!(!search::step_bound(&st.study, &st.study.controllers[0].gains, &worst).1);
}
