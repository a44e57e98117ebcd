//! Worst cases of every spec and the first diverged plants: which plants
//! `results::summary::summarize` picks (each spec's worst in the direction of its bound, one pick per
//! plant with all its labels, the first `report.worst` diverged plants), and their f64
//! replays (diverged ones located: step, time, joint and check, checked against a replay
//! with the divergence bounds lifted; traces finite and ending before the divergence).

use afsmc::mc::{self, StudyRun};
use afsmc::results::summary::{self, spec_label, StudySummary, DIVERGED_LABEL, HEADLINE_LABEL};
use afsmc::run::replay::replay_worst;
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::{run_single, Bounds};
use afsmc::study::{SpecLine, Study};

fn run(src: &str) -> (Study, StudyRun, StudySummary) {
    let s = Study::from_toml(src).unwrap();
    let be = CpuBackend::new(Precision::F64);
    let run = mc::run_study(&s, s.samples, &be, &|_, _| {}).unwrap();
    let sum = summary::summarize(&s, &run);
    (s, run, sum)
}

const PLANTS: &str = "[sim]\nhorizon = 0.2\ndt = 1e-4\n[plant]\nm1 = { pct = 20 }\n\
    dist_amp1 = { uniform = [0.5, 2.0] }\n[controller]\nkind = \"afsmc\"\n\
    [monte_carlo]\nsamples = 12\nseed = 11\n[report]\nworst = 2\n";

#[test]
fn excess_is_relative_to_the_nearer_bound() {
    let line = |min: Option<f64>, max: Option<f64>| SpecLine {
        metric: "tau.max".into(),
        min,
        max,
        label: String::new(),
        max_probability: None,
        confidence: 0.95,
        subset: None,
    };
    let up = line(None, Some(2.0));
    assert_eq!(up.excess(3.0), 0.5);
    assert_eq!(up.excess(1.0), -0.5);
    let low = line(Some(2.0), None);
    assert_eq!(low.excess(1.0), 0.5);
    assert_eq!(low.excess(4.0), -1.0);
    // A zero bound counts in absolute terms.
    assert_eq!(line(Some(0.0), None).excess(-0.25), 0.25);
    let both = line(Some(1.0), Some(4.0));
    assert_eq!(both.excess(5.0), 0.25);
    assert_eq!(both.excess(0.5), 0.5);
    assert_eq!(both.excess(2.0), -0.5);
    for x in [0.5, 0.9, 1.0, 2.0, 4.0, 4.1, 5.0] {
        assert_eq!(both.excess(x) > 0.0, both.fails(Some(x)), "x = {x}");
    }
}

#[test]
fn each_spec_gets_its_worst_plant_in_the_direction_of_its_bound() {
    // First the values, then bounds between them.
    let (_, probe, _) = run(PLANTS);
    let vals = |m: &str| -> Vec<f64> {
        probe.records[0]
            .iter()
            .map(|r| {
                assert!(!r.diverged);
                r.get(m).unwrap()
            })
            .collect()
    };
    let tau = vals("tau.max");
    let rms = vals("task.pos.rms");
    let mut sorted = rms.clone();
    sorted.sort_by(f64::total_cmp);
    let (a, b) = (
        0.5 * (sorted[1] + sorted[2]),
        0.5 * (sorted[9] + sorted[10]),
    );
    let src = format!(
        "{PLANTS}[[spec]]\nmetric = \"tau.max\"\nmax = 1e9\nlabel = \"tau up\"\n\
         [[spec]]\nmetric = \"tau.max\"\nmin = 0.0\nlabel = \"tau down\"\n\
         [[spec]]\nmetric = \"task.pos.rms\"\nmin = {a}\nmax = {b}\nlabel = \"rms band\"\n\
         [[spec]]\nmetric = \"task.pos.max\"\nmax = 1.0\nlabel = \"headline spec\"\n"
    );
    let (study, run, sum) = run(&src);
    assert_eq!(study.headline, "task.pos.max");
    let cs = &sum.controllers[0];
    let argmax = |v: &[f64]| (0..v.len()).max_by(|&i, &j| v[i].total_cmp(&v[j])).unwrap();
    let argmin = |v: &[f64]| (0..v.len()).min_by(|&i, &j| v[i].total_cmp(&v[j])).unwrap();
    // The both-bounds case by hand: the larger of the two relative violations.
    let band: Vec<f64> = rms
        .iter()
        .map(|&x| ((x - b) / b).max((a - x) / a))
        .collect();
    let want = [
        argmax(&tau),
        argmin(&tau),
        argmax(&band),
        argmax(&vals("task.pos.max")),
    ];
    let got: Vec<usize> = cs.spec_worst.iter().map(|w| w.sample).collect();
    assert_eq!(got, want);
    assert_eq!(cs.spec_worst[0].value, tau[want[0]]);
    assert_eq!(cs.spec_worst[1].value, tau[want[1]]);
    assert!(!cs.spec_worst[0].fails && cs.spec_worst[0].excess < 0.0);
    // The band has plants outside it on both sides: its worst fails it.
    assert!(cs.spec_worst[2].fails && cs.spec_worst[2].excess > 0.0);
    assert_eq!(cs.spec_worst[2].excess, band[want[2]]);
    assert_eq!(cs.spec_worst[2].label, "rms band");
    // One pick per plant, all its labels; headline picks first, in rank order.
    let picks = &cs.replay;
    let mut ids: Vec<usize> = picks.iter().map(|p| p.sample).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), picks.len(), "a plant picked twice: {picks:?}");
    assert_eq!(picks[0].sample, cs.worst[0].sample);
    assert_eq!(picks[1].sample, cs.worst[1].sample);
    assert!(picks[0].labels.contains(&HEADLINE_LABEL.to_string()));
    assert!(
        picks[0].labels.contains(&spec_label("headline spec")),
        "{picks:?}"
    );
    for (w, label) in cs.spec_worst.iter().zip(["tau up", "tau down", "rms band"]) {
        let p = picks.iter().find(|p| p.sample == w.sample).unwrap();
        assert!(p.labels.contains(&spec_label(label)), "{p:?}");
    }
    // Every pick is replayed, in order, with its labels.
    let rp = replay_worst(&study, &run, &sum).unwrap();
    let replayed: Vec<(Option<usize>, Vec<String>)> = rp[0]
        .worst
        .iter()
        .map(|w| (w.sample, w.labels.clone()))
        .collect();
    let want: Vec<(Option<usize>, Vec<String>)> = picks
        .iter()
        .map(|p| (Some(p.sample), p.labels.clone()))
        .collect();
    assert_eq!(replayed, want);
    for w in &rp[0].worst {
        assert!(!w.diverged && w.divergence.is_none());
        assert!(w.rel_diff.unwrap() < 1e-9, "f64 batch vs f64 replay");
    }
}

/// smc-fixed at K = 1 against large joint-2 disturbances: 9 of 10 plants leave a 2 mrad
/// error bound between 0.07 and 0.2 s.
const DIVERGING: &str = "[sim]\nhorizon = 0.3\ndt = 1e-4\ndivergence_error = 0.002\n[plant]\n\
    dist_amp2 = { uniform = [0.5, 30.0] }\nm2 = { pct = 20 }\n[controller]\nkind = \"smc-fixed\"\n\
    K = [1.0, 1.0]\n[monte_carlo]\nsamples = 10\nseed = 5\n[report]\nworst = 2\ntrace_every = 10\n";

#[test]
fn the_first_diverged_plants_are_replayed_up_to_their_divergence() {
    let (study, run, sum) = run(DIVERGING);
    let cs = &sum.controllers[0];
    assert!(
        cs.diverged >= 3,
        "the study should diverge: {}",
        cs.diverged
    );
    let picked: Vec<usize> = cs
        .replay
        .iter()
        .filter(|p| p.labels.contains(&DIVERGED_LABEL.to_string()))
        .map(|p| p.sample)
        .collect();
    assert_eq!(
        picked,
        cs.diverged_ids[..2].to_vec(),
        "the first 2 by sample id"
    );
    let rp = replay_worst(&study, &run, &sum).unwrap();
    let reference = std::sync::Arc::new(study.reference().unwrap());
    let mut checked = 0;
    for w in &rp[0].worst {
        let i = w.sample.unwrap();
        if !w.labels.contains(&DIVERGED_LABEL.to_string()) {
            continue;
        }
        assert!(w.diverged);
        assert_eq!(w.batch_value, None);
        assert_eq!(w.replay_value, None);
        let d = w.divergence.as_ref().expect("located");
        assert_eq!(
            Some(d.t),
            run.records[0][i].diverged_at,
            "f64 batch vs replay"
        );
        assert!((d.t - d.step as f64 * study.sim.dt).abs() < 1e-12);
        // The trace is finite and ends before the divergence.
        assert!(!w.trace.is_empty());
        let last = w.trace.last().unwrap();
        assert!(
            last.t < d.t && last.t > d.t - 10.5 * study.sim.dt,
            "{} vs {}",
            last.t,
            d.t
        );
        assert!(w
            .trace
            .iter()
            .all(|p| p.e.iter().chain(&p.tau).all(|v| v.is_finite())));
        // Known answer: the same plant with the bounds lifted, traced every step, first
        // leaves the error bound at that step, on that joint.
        let mut batch = study.batch(
            &study.controllers[0],
            vec![run.plants[i]],
            reference.clone(),
        );
        batch.bounds = Bounds {
            e_max: f64::INFINITY,
            ed_max: f64::INFINITY,
        };
        let (m, full) = run_single::<f64>(&batch, 0, Some(1));
        assert!(!m.diverged);
        let e_max = study.sim.bounds.e_max;
        let (k, j) = full
            .iter()
            .enumerate()
            .find_map(|(k, p)| (0..2).find(|&j| p.e[j].abs() > e_max).map(|j| (k, j)))
            .expect("the lifted run leaves the bound");
        assert_eq!(d.step, k as u64);
        assert_eq!(d.joint, Some(j + 1));
        assert_eq!(d.check, afsmc::sim::diverge::ERROR);
        assert_eq!(d.value, Some(full[k].e[j]));
        assert_eq!(d.bound, Some(e_max));
        checked += 1;
    }
    assert_eq!(checked, 2);
}

#[test]
fn worst_replay_in_summary_json_carries_labels_and_divergence() {
    let (study, run, sum) = run(DIVERGING);
    let rp = replay_worst(&study, &run, &sum).unwrap();
    let prov = afsmc::results::provenance::Provenance::collect(&run.backend);
    let text =
        afsmc::results::json::summary_json(&study.resolved_toml(), &sum, &rp, &prov).unwrap();
    let js: serde_json::Value = serde_json::from_str(&text).unwrap();
    let ws = js["worst_replay"][0]["worst"].as_array().unwrap();
    assert_eq!(ws.len(), sum.controllers[0].replay.len());
    let div: Vec<&serde_json::Value> = ws
        .iter()
        .filter(|w| {
            w["labels"]
                .as_array()
                .unwrap()
                .contains(&DIVERGED_LABEL.into())
        })
        .collect();
    assert_eq!(div.len(), 2);
    for w in div {
        assert_eq!(w["divergence"]["joint"], 2);
        assert_eq!(w["divergence"]["check"], "error");
        assert!(w["divergence"]["step"].as_u64().unwrap() > 100);
    }
    assert!(js["worst_replay"][0]["median_plant"]["labels"]
        .as_array()
        .unwrap()
        .is_empty());
}
