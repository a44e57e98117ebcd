//! The as-built searches on short digital cases: the velocity estimate and its settings,
//! CMA-ES, the shipped as-built tune studies and the control rate.

use super::*;

#[test]
fn the_velocity_cut_off_is_searched_with_the_gains_and_written_into_the_plant() {
    // Without the differenced velocity there is no low-pass to tune.
    let e = TuneStudy::from_toml(&format!(
        "{}\n[tune.space]\nvel_cutoff = {{ min = 20, max = 500 }}\n",
        "name = \"t\"\n[sim]\nhorizon = 0.05\ndt = 1e-4\n[plant]\nm1 = { pct = 20 }\n[controller]\nkind = \"afsmc\"\n[monte_carlo]\nsamples = 2\n[tune]\nobjective = { metric = \"tv\", statistic = \"p95\" }"
    ))
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("tune.space.vel_cutoff: needs plant.velocity = \"difference\""),
        "{e}"
    );
    // digital.toml's sensors, short: A and the cut-off searched together.
    let src = format!(
        "{}vel_cutoff = {{ min = 20, max = 500, scale = \"log\" }}\n",
        short_digital_tune(6)
    );
    let st = TuneStudy::from_toml(&src).unwrap_or_else(|e| panic!("{e}"));
    let backend = Recorder::new();
    let out = temp_out("vel-cutoff");
    let r = tune(&st, &backend, &out, &|_, _| {}, &quiet).unwrap();
    // Every candidate's plants carry its cut-off; the validation's base keeps the study's.
    let batches = backend.batches.lock().unwrap();
    let search = &batches[0];
    let p = st.study.samples;
    let run: Vec<&Candidate> = r.candidates.iter().filter(|c| !c.step_excluded).collect();
    for (k, c) in run.iter().enumerate() {
        assert_eq!(c.sensor.len(), 1);
        let (name, fc) = c.sensor[0];
        assert_eq!(name, "vel_cutoff");
        assert!((20.0..=500.0).contains(&fc));
        for j in 0..p {
            assert_eq!(search.plants[k * p + j].digital.vel_cutoff, fc);
        }
    }
    let val = batches.last().unwrap();
    let w = r.winner();
    assert_eq!(val.plants[0].digital.vel_cutoff, w.sensor[0].1);
    assert_eq!(val.plants[val.plants.len() - 1].digital.vel_cutoff, 500.0);
    // The tuned study holds the winner's cut-off for every plant.
    let text = std::fs::read_to_string(out.join(r.study_file())).unwrap();
    let tuned = crate::study::Study::from_toml(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    let j = crate::study::PARAMS
        .iter()
        .position(|q| q.0 == "vel_cutoff")
        .unwrap();
    assert_eq!(tuned.dists[j].inverse_cdf(0.5), w.sensor[0].1);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_observer_bandwidth_is_searched_and_a_setting_the_estimator_does_not_read_is_refused() {
    let base = short_digital_tune(4);
    assert!(base.contains("velocity = \"difference\"") && base.contains("vel_cutoff = 500.0"));
    let observer = base
        .replace("velocity = \"difference\"", "velocity = \"observer\"")
        .replace("vel_cutoff = 500.0", "vel_bandwidth = 100.0");
    // The observer reads no low-pass cut-off, the difference no bandwidth.
    let e = TuneStudy::from_toml(&format!(
        "{observer}vel_cutoff = {{ min = 20, max = 500 }}\n"
    ))
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("tune.space.vel_cutoff") && e.contains("\"observer\""),
        "{e}"
    );
    let e = TuneStudy::from_toml(&format!(
        "{base}vel_bandwidth = {{ min = 20, max = 500 }}\n"
    ))
    .unwrap_err()
    .to_string();
    assert!(e.contains("tune.space.vel_bandwidth"), "{e}");
    let st = TuneStudy::from_toml(&format!(
        "{observer}vel_bandwidth = {{ min = 20, max = 400, scale = \"log\" }}\n"
    ))
    .unwrap_or_else(|e| panic!("{e}"));
    let backend = Recorder::new();
    let out = temp_out("vel-bandwidth");
    let r = tune(&st, &backend, &out, &|_, _| {}, &quiet).unwrap();
    let batches = backend.batches.lock().unwrap();
    let p = st.study.samples;
    let run: Vec<&Candidate> = r.candidates.iter().filter(|c| !c.step_excluded).collect();
    for (k, c) in run.iter().enumerate() {
        let (name, fb) = c.sensor[0];
        assert_eq!(name, "vel_bandwidth");
        assert!((20.0..=400.0).contains(&fb));
        for j in 0..p {
            let d = &batches[0].plants[k * p + j].digital;
            assert_eq!(
                (d.vel_bandwidth, d.velocity),
                (fb, crate::model::digital::VelocityEstimate::Observer)
            );
        }
    }
    let text = std::fs::read_to_string(out.join(r.study_file())).unwrap();
    let tuned = crate::study::Study::from_toml(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    let j = crate::study::PARAMS
        .iter()
        .position(|q| q.0 == "vel_bandwidth")
        .unwrap();
    assert_eq!(tuned.dists[j].inverse_cdf(0.5), r.winner().sensor[0].1);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn cmaes_runs_one_batch_per_generation_on_the_same_plants_and_moves_to_better_gains() {
    use crate::tune::cmaes::{self, Cmaes};
    let st = study(
        r#"
optimizer = "cmaes"
rounds = 4
candidates = 8
refine_candidates = 6
objective = { metric = "task.pos.max", statistic = "max" }
[tune.space]
A = { min = 20, max = 200 }
"#,
    );
    assert_eq!(st.tune.optimizer, crate::tune::Optimizer::Cmaes);
    let backend = Recorder::new();
    let out = temp_out("cmaes");
    let r = tune(&st, &backend, &out, &|_, _| {}, &quiet).unwrap();
    let batches = backend.batches.lock().unwrap();
    assert_eq!(
        batches.len(),
        5,
        "round 1, three generations, the validation"
    );
    let p = st.study.samples;
    for (bi, b) in batches[..4].iter().enumerate() {
        let n_c = b.plants.len() / p;
        assert_eq!(n_c, r.rounds[bi].evaluated);
        assert_eq!(b.plants.len(), n_c * p);
        for c in 0..n_c {
            for (i, plant) in r.search_plants.iter().enumerate() {
                assert_eq!(&b.plants[c * p + i], plant, "round {} block {c}", bi + 1);
                assert_eq!(b.controllers[c * p + i].gains, b.controllers[c * p].gains);
            }
        }
    }
    assert_eq!(r.candidates.len(), 8 + 3 * 6);
    // Round 1 is the Latin hypercube; generation 1 starts at its best with σ0 and is
    // exactly the offspring of design_seed(seed, 2), clipped into the cube.
    assert_eq!(r.rounds[0].sigma, None);
    assert_eq!(r.rounds[1].sigma, Some(cmaes::SIGMA0));
    let round =
        |k: usize| -> Vec<&Candidate> { r.candidates.iter().filter(|c| c.round == k).collect() };
    let r1: Vec<Candidate> = round(1).into_iter().cloned().collect();
    let es = Cmaes::new(&search::cmaes_start(&st.tune.space, &r1), cmaes::SIGMA0, 6);
    let want: Vec<f64> = es
        .ask(design_seed(st.study.seed, 2))
        .iter()
        .map(|x| st.tune.space.dims[0].axis.at(cmaes::clip(x)[0]))
        .collect();
    let got: Vec<f64> = round(2).iter().map(|c| a_of(c)).collect();
    assert_eq!(got, want);
    // σ adapts between generations.
    assert!(r.rounds[2].sigma.unwrap() != cmaes::SIGMA0);
    // The search moves towards higher A (better tracking on this horizon): the last
    // generation's median A and median objective beat round 1's.
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let obj = |cs: &[&Candidate]| {
        median(
            cs.iter()
                .filter_map(|c| c.eval.as_ref())
                .map(|e| e.objective)
                .collect(),
        )
    };
    let a_med = |cs: &[&Candidate]| median(cs.iter().map(|c| a_of(c)).collect());
    let (first, last) = (round(1), round(4));
    assert!(
        a_med(&last) > a_med(&first),
        "A {} → {}",
        a_med(&first),
        a_med(&last)
    );
    assert!(
        obj(&last) < obj(&first),
        "objective {} → {}",
        obj(&first),
        obj(&last)
    );
    assert!(
        a_of(r.winner()) > 20.0 + 0.7 * 180.0,
        "winner A = {}",
        a_of(r.winner())
    );
    // The report names the optimizer and gives each generation's σ.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("Optimizer: cmaes") && md.contains("CMA-ES σ"),
        "{md}"
    );
    assert!(
        md.contains("| 0.3 |"),
        "σ0 of generation 1 in the rounds table"
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let c = crate::render::doc::check::report_problems(&md, &html);
    assert!(c.problems.is_empty(), "{:#?}", c.problems);
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(js["settings"]["optimizer"], "cmaes");
    assert_eq!(js["rounds"][1]["sigma"], cmaes::SIGMA0);
    let _ = std::fs::remove_dir_all(&out);
}

/// A shipped tune study cut to seconds: 4 samples, 20 ms, 4 + 2 candidates, 4 validation
/// plants.
fn shrunk(path: &str) -> TuneStudy {
    let src = std::fs::read_to_string(path).unwrap();
    let src = src
        .replace("horizon = 2.0 ", "horizon = 0.02 ")
        .replace("samples = 64\n", "samples = 4\n")
        .replace("rounds = 4 ", "rounds = 2 ")
        .replace("candidates = 160 ", "candidates = 4 ")
        .replace("refine_candidates = 64 ", "refine_candidates = 2 ")
        .replace("validation_samples = 1000", "validation_samples = 4");
    TuneStudy::from_toml(&src).unwrap_or_else(|e| panic!("{path}: {e}"))
}

#[test]
fn the_two_as_built_tune_studies_are_tuned_alike_and_run() {
    let a = shrunk("studies/tune-as-built.toml");
    let b = shrunk("studies/tune-as-built-smc.toml");
    use crate::control::ControllerKind;
    assert_eq!(a.study.controllers[0].kind, ControllerKind::Afsmc);
    assert_eq!(b.study.controllers[0].kind, ControllerKind::SmcFixed);
    // Alike: the same plants, sensors, noise, horizon, specs, constraints, objective,
    // optimizer and budget; only the law and its search space differ.
    assert_eq!(a.study.dists, b.study.dists);
    assert_eq!(
        a.study.velocity,
        crate::model::digital::VelocityEstimate::Observer
    );
    assert_eq!(a.study.velocity, b.study.velocity);
    assert_eq!(a.study.sim, b.study.sim);
    assert_eq!(
        (a.study.seed, a.study.replicates),
        (b.study.seed, b.study.replicates)
    );
    assert_eq!(a.study.specs, b.study.specs);
    let settings = |t: &TuneStudy| {
        let mut s = t.tune.clone();
        s.space = crate::tune::spec::Space {
            dims: vec![],
            velocity: vec![],
            control_rate: vec![],
        };
        format!("{s:?}")
    };
    assert_eq!(settings(&a), settings(&b));
    for t in [&a, &b] {
        assert!(t.tune.space.dims.iter().any(|d| d.name == "vel_bandwidth"));
        let out = temp_out(&format!("as-built-{}", t.study.name));
        let r = tune(
            t,
            &CpuBackend::new(Precision::F32),
            &out,
            &|_, _| {},
            &quiet,
        )
        .unwrap_or_else(|e| panic!("{}: {e}", t.study.name));
        assert_eq!(r.candidates.len(), 6);
        let text = std::fs::read_to_string(out.join(r.study_file())).unwrap();
        let back = crate::study::Study::from_toml(&text).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back.controllers[0].gains, r.winner().gains);
        assert!(back.controllers[0]
            .name
            .starts_with(t.study.controllers[0].kind.name()));
        let _ = std::fs::remove_dir_all(&out);
    }
}

#[test]
fn the_velocity_estimate_is_chosen_with_its_settings_and_written_into_the_tuned_plant() {
    use crate::model::digital::VelocityEstimate as V;
    let base = short_digital_tune(8);
    // Errors: an estimate without its setting searched, an unknown or repeated name.
    for (space, want) in [
        (
            "velocity = [\"difference\", \"observer\"]\n",
            "needs tune.space.vel_bandwidth",
        ),
        (
            "velocity = [\"difference\", \"kalman\"]\n",
            "unknown velocity",
        ),
        ("velocity = [\"levant\", \"levant\"]\n", "listed twice"),
        ("velocity = []\n", "a list of velocity estimates"),
        (
            "velocity = [\"difference\"]\nvel_lipschitz = { min = 100, max = 1000 }\n",
            "tune.space.vel_lipschitz",
        ),
    ] {
        let e = TuneStudy::from_toml(&format!("{base}{space}"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("tune.space.") && e.contains(want),
            "{space}: {e}"
        );
        assert!(!e.contains('\n'), "{e}");
    }
    let st = TuneStudy::from_toml(&format!(
        "{base}velocity = [\"difference\", \"observer\"]\nvel_cutoff = {{ min = 100, max = 1000, scale = \"log\" }}\nvel_bandwidth = {{ min = 50, max = 300, scale = \"log\" }}\n"
    ))
    .unwrap_or_else(|e| panic!("{e}"));
    let backend = Recorder::new();
    let out = temp_out("velocity-choice");
    let r = tune(&st, &backend, &out, &|_, _| {}, &quiet).unwrap();
    let batches = backend.batches.lock().unwrap();
    let p = st.study.samples;
    let run: Vec<&Candidate> = r.candidates.iter().filter(|c| !c.step_excluded).collect();
    let mut seen = [false; 2];
    for (k, c) in run.iter().enumerate() {
        assert_eq!(c.sensor[0].0, "velocity");
        let kind = V::of_code(c.sensor[0].1);
        // Only the chosen estimate's own setting travels with the candidate.
        assert_eq!(c.sensor.len(), 2, "{:?}", c.sensor);
        for j in 0..p {
            let d = &batches[0].plants[k * p + j].digital;
            assert_eq!(d.velocity, kind);
            match kind {
                V::Difference => {
                    seen[0] = true;
                    assert_eq!((d.vel_cutoff, d.vel_bandwidth), (c.sensor[1].1, 0.0));
                }
                V::Observer => {
                    seen[1] = true;
                    assert_eq!((d.vel_cutoff, d.vel_bandwidth), (0.0, c.sensor[1].1));
                }
                other => panic!("{other:?} was not a choice"),
            }
            d.validate("plant").expect("a valid plant");
        }
    }
    assert!(seen[0] && seen[1], "8 candidates drew both estimates");
    // The tuned study runs the winner's estimate with only its own setting.
    let w = r.winner();
    let text = std::fs::read_to_string(out.join(r.study_file())).unwrap();
    let tuned = crate::study::Study::from_toml(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(tuned.velocity, V::of_code(w.sensor[0].1));
    let plant = tuned.plant(0, &tuned.sample_matrix(1)[0]);
    assert_eq!(
        plant
            .digital
            .estimator_settings()
            .iter()
            .filter(|s| s.1 != 0.0)
            .count(),
        1
    );
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("velocity ∈ {difference, observer}"), "{md}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_control_rate_is_searched_in_one_batch_per_rate_and_written_into_sim() {
    use crate::tune::search::{at_rate, rate_of, run_grid, step_bound, worst_arm};
    // The continuous loop has no rate; a listed rate must divide the plant rate 1/dt.
    let e = TuneStudy::from_toml(
        "name = \"t\"\n[sim]\nhorizon = 0.05\ndt = 1e-4\n[plant]\nm1 = { pct = 20 }\n[controller]\nkind = \"afsmc\"\n[monte_carlo]\nsamples = 2\n[tune]\nobjective = { metric = \"tv\", statistic = \"p95\" }\n[tune.space]\nA = { min = 20, max = 150 }\ncontrol_rate = [1000, 2000]\n",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("tune.space.control_rate: a control rate needs sim.mode = \"sampled\""),
        "{e}"
    );
    let e = TuneStudy::from_toml(&format!(
        "{}control_rate = [10000, 3000]\n",
        short_digital_tune(4)
    ))
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("tune.space.control_rate[1]: 3000 Hz must divide the plant rate"),
        "{e}"
    );
    // A range takes every rate 1/(k·dt) in it (10 kHz plant): k = 1..5.
    let st = TuneStudy::from_toml(&format!(
        "{}control_rate = {{ min = 2000, max = 10000 }}\n",
        short_digital_tune(8)
    ))
    .unwrap_or_else(|e| panic!("{e}"));
    let rates = &st.tune.space.control_rate;
    assert_eq!(rates.len(), 5, "{rates:?}");
    for (k, &r) in rates.iter().enumerate() {
        assert!((r * (k + 1) as f64 - 1e4).abs() < 1e-9, "{rates:?}");
    }
    let backend = Recorder::new();
    let out = temp_out("control-rate");
    let r = tune(&st, &backend, &out, &|_, _| {}, &quiet).unwrap();
    let batches = backend.batches.lock().unwrap();
    let p = st.study.samples;
    // One batch per rate, in order of first appearance among the run candidates, each at its
    // rate's period and holding exactly that rate's candidates.
    let run: Vec<&Candidate> = r.candidates.iter().filter(|c| !c.step_excluded).collect();
    let mut order: Vec<f64> = vec![];
    for c in &run {
        let rate = rate_of(&c.sensor).expect("every candidate carries its rate");
        if !order.contains(&rate) {
            order.push(rate);
        }
    }
    assert!(order.len() >= 2, "8 candidates over 5 rates: {order:?}");
    let search = &batches[..order.len()];
    for (b, &rate) in search.iter().zip(&order) {
        let every = (1e4 / rate).round() as u32;
        assert_eq!(b.mode, crate::sim::Mode::Sampled { every });
        let n = run
            .iter()
            .filter(|c| rate_of(&c.sensor) == Some(rate))
            .count();
        assert_eq!(b.plants.len(), n * p);
    }
    // The step bound is each candidate's own control period's.
    let worst = worst_arm(&st.study, &r.search_plants);
    for c in &r.candidates {
        let (h10k, _) = step_bound(&st.study, &c.gains, &vec![], &worst);
        let rate = rate_of(&c.sensor).unwrap();
        assert!(
            (c.step_h - h10k * 1e4 / rate).abs() < 1e-9 * c.step_h,
            "{}",
            c.id
        );
    }
    // The records merged back belong to their candidates: the winner alone at its rate
    // gives the same evaluation, bit for bit.
    let w = r.winner();
    let alone = run_grid(
        &st.study,
        &crate::sim::cpu::CpuBackend::new(Precision::F64),
        &[w.gains],
        std::slice::from_ref(&w.sensor),
        &r.search_plants,
        Arc::new(st.study.reference().unwrap()),
        &|_| {},
    )
    .unwrap();
    let e = crate::tune::search::evaluate(&st, &alone[0]);
    assert_eq!(
        e.objective.to_bits(),
        w.eval.as_ref().unwrap().objective.to_bits()
    );
    // The validation runs each side at its own rate; the tuned study keeps the winner's.
    let wr = rate_of(&w.sensor).unwrap();
    assert_eq!(r.validation.tuned.control_rate, Some(wr));
    assert_eq!(r.validation.base.control_rate, Some(1e4));
    if wr != 1e4 {
        assert!(
            r.validation.verdict.contains("runs at"),
            "{}",
            r.validation.verdict
        );
    }
    let text = std::fs::read_to_string(out.join(r.study_file())).unwrap();
    let tuned = crate::study::Study::from_toml(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(tuned.sim.mode, at_rate(&st.study, &w.sensor).sim.mode);
    // Its line says what it is now, not what the study's comment said of 10 kHz.
    let line = text
        .lines()
        .find(|l| l.starts_with("control_rate"))
        .unwrap();
    assert!(
        line.contains("# Hz: the tuned control rate (the study's: 10000 Hz)"),
        "{line}"
    );
    // The report says the mode in words, never in Rust's Debug text.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("sampled: digital controller at 10000 Hz"),
        "{}",
        &md[..md.len().min(800)]
    );
    for debug in ["Sampled {", "Continuous mode", "Some(", "None)", "every: "] {
        assert!(!md.contains(debug), "Debug text `{debug}` in report.md");
    }
    let csv = std::fs::read_to_string(out.join("candidates.csv")).unwrap();
    let col = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == "control_rate")
        .unwrap();
    let first: f64 = csv
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(col)
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        rates.contains(&first),
        "candidates.csv gives the rate in Hz: {first}"
    );
    let _ = std::fs::remove_dir_all(&out);
}
