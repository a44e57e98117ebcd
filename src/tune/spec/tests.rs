use super::parse::line_of;
use super::*;

pub(crate) const BASE: &str = r#"
name = "t"
[sim]
horizon = 0.1
dt = 1e-4
[plant]
m1 = { pct = 20 }
[controller]
kind = "afsmc"
[monte_carlo]
samples = 4
seed = 3
[[spec]]
metric = "task.pos.max"
max = 5e-4
"#;

fn parse(tune: &str) -> Result<TuneStudy, StudyError> {
    TuneStudy::from_toml(&format!("{BASE}{tune}"))
}

const OK: &str = r#"
[tune]
objective = { metric = "task.pos.max", statistic = "p95" }
[tune.space]
A = { min = 20, max = 300 }
lambda = { min = 5, max = 20, scale = "log" }
sigma = 0.03
[[tune.constraint]]
metric = "tv"
statistic = "p95"
max = 500
[[tune.constraint]]
no_diverged = true
"#;

#[test]
fn parses_a_full_section() {
    let t = parse(OK).unwrap();
    assert_eq!(t.tune.space.dims.len(), 3);
    assert_eq!(t.tune.space.dims[0].name, "lambda");
    assert_eq!(t.tune.space.searched(), vec![0, 1]);
    assert_eq!(t.tune.constraints.len(), 2);
    assert_eq!(t.tune.rounds, 3);
    assert_eq!(t.tune.validation_seed, 4);
    assert_eq!(t.study.samples, 4);
    assert!(!t.base_doc.contains_key("tune"));
    let g = t
        .tune
        .space
        .gains(&t.study.controllers[0].gains, &[10.0, 100.0, 0.03]);
    assert_eq!(g.a, [100.0, 100.0]);
    assert_eq!(g.lambda, [10.0, 10.0]);
    assert_eq!(g.sigma, 0.03);
}

#[test]
fn log_axis_round_trips() {
    let a = Axis::Range {
        min: 1.0,
        max: 100.0,
        scale: Scale::Log,
    };
    assert!((a.at(0.5) - 10.0).abs() < 1e-9);
    assert!((a.unit(10.0) - 0.5).abs() < 1e-12);
}

fn msg(tune: &str) -> String {
    let e = parse(tune).unwrap_err().to_string();
    assert!(!e.contains('\n'), "multi-line error: {e}");
    e
}

#[test]
fn errors_are_one_line_and_name_the_field() {
    let obj =
        "[tune]\nobjective = { metric = \"task.pos.max\", statistic = \"p95\" }\n[tune.space]\n";
    let e = msg(&format!("{obj}A = {{ min = 200, max = 100 }}\n"));
    assert!(e.contains("tune.space.A: min 200 must be < max 100"), "{e}");
    let e = msg(&format!("{obj}A = {{ min = 100, max = 100 }}\n"));
    assert!(e.contains("tune.space.A: min 100 must be < max 100"), "{e}");
    let e = msg(&format!(
        "{obj}mu0 = {{ min = 0, max = 1, scale = \"log\" }}\n"
    ));
    assert!(e.contains("tune.space.mu0: log scale needs min > 0"), "{e}");
    let e = msg(&format!("{obj}A = {{ min = -5, max = 100 }}\n"));
    assert!(e.contains("tune.space.A: min must be > 0"), "{e}");
    let e = msg(&format!("{obj}Q = {{ min = 1, max = 2 }}\n"));
    assert!(e.contains("tune.space.Q: unknown gain"), "{e}");
    let e = msg(&format!("{obj}A = {{ min = 1, max = 2, step = 1 }}\n"));
    assert!(e.contains("tune.space.A: unknown key 'step'"), "{e}");
    let e = msg(&format!(
        "{obj}A = {{ min = 1, max = 2, scale = \"cubic\" }}\n"
    ));
    assert!(e.contains("tune.space.A.scale: unknown scale"), "{e}");
    let e = msg("[tune]\nobjective = { metric = \"nope\", statistic = \"p95\" }\n[tune.space]\nA = { min = 1, max = 2 }\n");
    assert!(
        e.contains("tune.objective.metric: unknown metric 'nope'"),
        "{e}"
    );
    let e = msg("[tune]\nobjective = { metric = \"tv\", statistic = \"p99\" }\n[tune.space]\nA = { min = 1, max = 2 }\n");
    assert!(
        e.contains("tune.objective.statistic: unknown statistic 'p99'"),
        "{e}"
    );
    let e = msg("[tune]\nobjective = { metric = \"tv\", statistic = \"failure\" }\n[tune.space]\nA = { min = 1, max = 2 }\n");
    assert!(e.contains("tune.objective.threshold"), "{e}");
    let e = msg(&format!("{obj}A = {{ min = 1, max = 2 }}\n[[tune.constraint]]\nmetric = \"tv\"\nstatistic = \"p95\"\nmax = 1\nno_diverged = true\n"));
    assert!(e.contains("tune.constraint[0]"), "{e}");
    let e = msg(&format!("[tune]\nfoo = 1\n{}", &obj[7..]));
    assert!(
        e.starts_with("line ") && e.contains("tune:") && e.contains("foo"),
        "{e}"
    );
    let e = msg(&format!("{obj}sigma = 0.02\n"));
    assert!(e.contains("tune.space: nothing to search"), "{e}");
    let e = msg("[tune]\nvalidation_seed = 3\nobjective = { metric = \"tv\", statistic = \"p95\" }\n[tune.space]\nA = { min = 1, max = 2 }\n");
    assert!(e.contains("tune.validation_seed: must differ"), "{e}");
    let e = parse("").unwrap_err().to_string();
    assert!(e.contains("tune: missing section"), "{e}");
}

#[test]
fn line_numbers_of_the_study_part_are_the_files() {
    let src = format!("{}{OK}", BASE.replace("dt = 1e-4", "dt = -1"));
    let e = TuneStudy::from_toml(&src).unwrap_err();
    assert_eq!(e.field, "sim.dt");
    // The study parser points at the offending `dt` line: its line in the tune file.
    assert_eq!(e.line, Some(line_of(&src, src.find("dt = -1").unwrap())));
    let tune = format!(
        "{}\n[tune.space]\nA = {{ min = 3, max = 1 }}\n",
        &OK[..OK.find("[tune.space]").unwrap()]
    );
    let full = format!("{BASE}{tune}");
    let line = line_of(&full, full.find("A = { min = 3").unwrap());
    let e = msg(&tune);
    assert!(
        e.starts_with(&format!("line {line}: ")),
        "{e} (expected line {line})"
    );
}

#[test]
fn failure_threshold_defaults_to_the_spec() {
    let t = parse("[tune]\nobjective = { metric = \"task.pos.max\", statistic = \"failure\" }\n[tune.space]\nA = { min = 20, max = 300 }\n").unwrap();
    assert_eq!(t.tune.objective.threshold, Some(5e-4));
}

#[test]
fn a_searched_gain_the_law_does_not_use_is_a_one_line_error_and_k_is_searchable() {
    let obj =
        "[tune]\nobjective = { metric = \"task.pos.max\", statistic = \"p95\" }\n[tune.space]\n";
    // afsmc has no K.
    let e = parse(&format!("{obj}K = {{ min = 1, max = 50 }}\n"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("tune.space.K") && e.contains("does not use") && e.contains("'afsmc'"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1);
    // smc-fixed has neither the robust term nor the fuzzy sets.
    let fixed = |tune: &str| {
        TuneStudy::from_toml(&format!(
            "{}{tune}",
            BASE.replace("kind = \"afsmc\"", "kind = \"smc-fixed\"\nK = [15.0, 15.0]")
        ))
    };
    for g in [
        "gamma",
        "eps",
        "mu0",
        "eta",
        "sigma",
        "centre_scale",
        "theta0",
    ] {
        let e = fixed(&format!("{obj}{g} = {{ min = 0.1, max = 1 }}\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("tune.space.{g}")) && e.contains("'smc-fixed'"),
            "{g}: {e}"
        );
        assert!(e.contains("lambda, A, K"), "{e}");
    }
    // K, Λ and A are its gains; a candidate's K is set on both joints.
    let st = fixed(&format!(
        "{obj}K = {{ min = 1, max = 50, scale = \"log\" }}\nA = {{ min = 10, max = 100 }}\n"
    ))
    .unwrap();
    let base = st.study.controllers[0].gains;
    assert_eq!(st.tune.space.base_point(&base)[1], 15.0);
    let g = st.tune.space.gains(&base, &[40.0, 7.0]);
    assert_eq!((g.a, g.k), ([40.0, 40.0], [7.0, 7.0]));
}

#[test]
fn a_tuned_study_keeps_the_searched_adaptation_options() {
    let st = parse(
        "[tune]\nobjective = { metric = \"task.pos.max\", statistic = \"p95\" }\n[tune.space]\ndead_zone = { min = 0, max = 2 }\nleakage = { min = 0, max = 50 }\n",
    )
    .unwrap();
    let base = st.study.controllers[0].gains;
    let g = st.tune.space.gains(&base, &[0.75, 12.5]);
    assert_eq!((g.dead_zone, g.leakage), (0.75, 12.5));
    let text = st.study_toml_with("afsmc tuned", &g, &[], "header");
    let back = crate::study::Study::from_toml(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(back.controllers[0].gains, g);
    // Unset, they are not written.
    let plain = st.study_toml_with("afsmc tuned", &base, &[], "header");
    assert!(
        !plain.contains("dead_zone") && !plain.contains("leakage"),
        "{plain}"
    );
}

#[test]
fn the_optimizer_defaults_to_lhs_and_an_unknown_one_is_a_one_line_error() {
    let obj = "objective = { metric = \"task.pos.max\", statistic = \"p95\" }\n[tune.space]\nA = { min = 20, max = 300 }\n";
    assert_eq!(parse(OK).unwrap().tune.optimizer, Optimizer::Lhs);
    let t = parse(&format!("[tune]\noptimizer = \"cmaes\"\n{obj}")).unwrap();
    assert_eq!(
        (t.tune.optimizer, t.tune.refine_candidates),
        (Optimizer::Cmaes, 128)
    );
    let e = msg(&format!("[tune]\noptimizer = \"nelder-mead\"\n{obj}"));
    assert!(
        e.contains(
            "tune.optimizer: unknown optimizer 'nelder-mead' (expected \"lhs\" or \"cmaes\")"
        ),
        "{e}"
    );
    let e = msg(&format!(
        "[tune]\noptimizer = \"cmaes\"\nrefine_candidates = 1\n{obj}"
    ));
    assert!(
        e.contains("tune.refine_candidates") && e.contains("(got 1)"),
        "{e}"
    );
}

/// Bit-for-bit equality of two gain sets (Debug prints every f64 in its round-trip form).
fn same_bits(a: &GainSpec, b: &GainSpec) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

#[test]
fn a_tuned_study_is_the_study_file_with_only_the_tuned_values_changed() {
    let src = include_str!("../../../studies/tune-afsmc.toml");
    let st = TuneStudy::from_toml(src).unwrap();
    let base = st.study.controllers[0].gains;
    // A point of the space with digits that need every bit (log axes).
    let x: Vec<f64> = st
        .tune
        .space
        .dims
        .iter()
        .enumerate()
        .map(|(k, d)| d.axis.at(0.1 + 0.083 * k as f64))
        .collect();
    let g = st.tune.space.gains(&base, &x);
    let text = st.study_toml_with("afsmc tuned", &g, &[], "Tuned by a test.\nSecond line.");
    assert!(
        text.starts_with("# Tuned by a test.\n# Second line.\n\n"),
        "{text}"
    );
    // Everything before [tune] is there, line for line and in order; the only other lines
    // are the header and the [controller] keys that changed.
    let cut = src.find("\n[tune]").unwrap();
    let original: Vec<&str> = src[..cut].lines().collect();
    let out: Vec<&str> = text.lines().collect();
    let changed = [
        "name", "lambda", "A", "centres", "sigma", "theta0", "eta", "gamma", "eps", "mu0",
    ];
    let mut k = 0;
    let mut extra = vec![];
    for l in &out {
        if k < original.len() && *l == original[k] {
            k += 1;
        } else {
            extra.push(*l);
        }
    }
    assert_eq!(
        k,
        original.len(),
        "original line {} missing: {:?}",
        k + 1,
        original.get(k)
    );
    assert_eq!(extra.len(), 3 + changed.len(), "{extra:#?}");
    for (l, key) in extra[3..].iter().zip(&changed) {
        assert!(l.starts_with(&format!("{key} = ")), "{l} (expected {key})");
    }
    assert!(!text.contains("[tune") && !text.contains("refine_candidates"));
    // A key comment that runs on under the key stays under it, above the new keys.
    let kind = out.iter().position(|l| l.starts_with("kind = ")).unwrap();
    assert_eq!(
        out[kind + 1].trim(),
        "# the winner with exactly these gains."
    );
    assert!(out[kind + 2].starts_with("name = \"afsmc tuned\""));
    // It parses back to the winner's gains, bit for bit, and to the same study otherwise.
    let back = crate::study::Study::from_toml(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert!(
        same_bits(&back.controllers[0].gains, &g),
        "{:?} vs {g:?}",
        back.controllers[0].gains
    );
    assert_eq!(back.controllers[0].name, "afsmc tuned");
    assert_eq!((back.samples, back.seed), (st.study.samples, st.study.seed));
    assert_eq!(back.dists, st.study.dists);
    assert_eq!(back.specs.len(), 2);
    // Numbers in Rust's shortest round-trip form.
    let sigma_line = out.iter().find(|l| l.starts_with("sigma = ")).unwrap();
    assert_eq!(*sigma_line, format!("sigma = {}", g.sigma));
    assert_eq!(
        out.iter().find(|l| l.starts_with("lambda = ")).unwrap(),
        &format!("lambda = [{0}, {0}]", g.lambda[0])
    );
}

#[test]
fn tuned_numbers_round_trip_and_integral_floats_keep_their_point() {
    for (x, repr) in [
        (2.0, "2.0"),
        (150.0, "150.0"),
        (1e-4, "0.0001"),
        (0.1 + 0.2, "0.30000000000000004"),
        (-0.0, "-0.0"),
        (123456.789, "123456.789"),
    ] {
        assert_eq!(edit::float(x).to_string().trim(), repr);
    }
    let st = parse(OK).unwrap();
    let base = st.study.controllers[0].gains;
    let mut g = base;
    g.a = [0.1 + 0.2, 1e-7];
    g.lambda = [12345678.0, 1.0 / 3.0];
    g.sigma = 7.0;
    g.theta0[1][4] = 2.0f64.sqrt();
    g.eta = 5e-9;
    let text = st.study_toml_with("afsmc tuned", &g, &[], "h");
    assert!(
        text.contains("A = [0.30000000000000004, 0.0000001]"),
        "{text}"
    );
    assert!(
        text.contains("lambda = [12345678.0, 0.3333333333333333]"),
        "{text}"
    );
    assert!(text.contains("sigma = 7.0"), "{text}");
    // Per-joint consequents when the joints differ.
    assert!(text.contains("theta0 = [["), "{text}");
    let back = crate::study::Study::from_toml(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert!(same_bits(&back.controllers[0].gains, &g), "{text}");
}

#[test]
fn a_tune_section_in_the_middle_leaves_the_rest_of_the_file_as_it_was() {
    let src = "# top comment\nname = \"t\"\n[sim]\nhorizon = 0.1\ndt = 1e-4   # s, a step\n            # that is short\n\n[tune]      # the search\nobjective = { metric = \"task.pos.max\", statistic = \"p95\" }\n\n# the space\n[tune.space]\nA = { min = 20, max = 300 }\n\n# the plants\n[plant]\nm1 = { pct = 20 }   # kg\n[controller]\nkind = \"afsmc\"\nA = [150.0, 150.0]   # the paper's\n\n[[tune.constraint]]\nno_diverged = true\n\n[monte_carlo]\nsamples = 4\nseed = 3\n";
    let st = TuneStudy::from_toml(src).unwrap();
    let mut g = st.study.controllers[0].gains;
    g.a = [42.5, 42.5];
    g.dead_zone = 0.25;
    let text = st.study_toml_with("afsmc tuned", &g, &[], "h");
    let body = text.strip_prefix("# h\n\n").unwrap();
    assert_eq!(
        body,
        "# top comment\nname = \"t\"\n[sim]\nhorizon = 0.1\ndt = 1e-4   # s, a step\n            # that is short\n\n# the plants\n[plant]\nm1 = { pct = 20 }   # kg\n[controller]\nkind = \"afsmc\"\nA = [42.5, 42.5]   # the paper's\nname = \"afsmc tuned\"\ndead_zone = 0.25\n\n[monte_carlo]\nsamples = 4\nseed = 3\n"
    );
    let back = crate::study::Study::from_toml(&text).unwrap();
    assert!(same_bits(&back.controllers[0].gains, &g));
    // An option switched off is removed, with its line.
    let on = TuneStudy::from_toml(&src.replace(
        "kind = \"afsmc\"\n",
        "kind = \"afsmc\"\nleakage = 5.0  # σ-mod\n",
    ))
    .unwrap();
    let mut off = on.study.controllers[0].gains;
    assert_eq!(off.leakage, 5.0);
    off.leakage = 0.0;
    let text = on.study_toml_with("afsmc tuned", &off, &[], "h");
    assert!(
        !text.contains("leakage") && !text.contains("σ-mod"),
        "{text}"
    );
    assert_eq!(
        crate::study::Study::from_toml(&text).unwrap().controllers[0]
            .gains
            .leakage,
        0.0
    );
}
