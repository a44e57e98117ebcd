//! Study files: every malformed case gives a one-line error naming the field; a generator
//! of mutated study files never makes the parser panic or accept an out-of-range value.

use afsmc::study::Study;
use proptest::prelude::*;

const NOMINAL: &str = include_str!("../studies/paper-nominal.toml");
const MC: &str = include_str!("../studies/paper-mc.toml");
const DIGITAL: &str = include_str!("../studies/digital.toml");

/// Replace the first line starting with `key =` (after trimming) by `line`.
fn with_line(src: &str, key: &str, line: &str) -> String {
    let mut done = false;
    src.lines()
        .map(|l| {
            if !done && l.trim_start().starts_with(&format!("{key} ")) {
                done = true;
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn err(src: &str) -> String {
    match Study::from_toml(src) {
        Ok(_) => panic!("accepted:\n{src}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn every_shipped_study_parses() {
    for (name, src) in [
        ("paper-nominal", NOMINAL),
        ("paper-mc", MC),
        ("payload", include_str!("../studies/payload.toml")),
        ("friction", include_str!("../studies/friction.toml")),
        (
            "compare",
            include_str!("../studies/compare-controllers.toml"),
        ),
        // Subset simulation
        ("rare-failure", include_str!("../studies/rare-failure.toml")),
        // The controller as built
        ("digital", include_str!("../studies/digital.toml")),
        ("digital-1khz", include_str!("../studies/digital-1khz.toml")),
        // The two tuned designs as built, each with its own observer bandwidth
        (
            "verdict-as-built",
            include_str!("../studies/verdict-as-built.toml"),
        ),
    ] {
        let s = Study::from_toml(src).unwrap_or_else(|e| panic!("{name}: {e}"));
        // The resolved echo parses back to the same study.
        let back =
            Study::from_toml(&s.resolved_toml()).unwrap_or_else(|e| panic!("{name} echo: {e}"));
        assert_eq!(back.resolved_toml(), s.resolved_toml(), "{name}");
        assert_eq!(back.dists, s.dists, "{name}");
    }
}

/// Every study in studies/, by file name, in name order (a tune study's base study).
fn shipped_studies() -> Vec<(String, std::path::PathBuf, Study)> {
    let mut paths: Vec<_> = std::fs::read_dir("studies")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|p| {
            let s = match Study::from_file(&p) {
                Ok(s) => s,
                Err(_) => {
                    afsmc::tune::TuneStudy::from_file(&p)
                        .unwrap_or_else(|e| panic!("{e}"))
                        .study
                }
            };
            (p.file_name().unwrap().to_string_lossy().to_string(), p, s)
        })
        .collect()
}

#[test]
fn shipped_studies_warn_only_where_expected() {
    // Every study in studies/ (a tune study's base study too): its input warnings.
    let mut warned = vec![];
    for (name, _, s) in shipped_studies() {
        for w in s.warnings() {
            warned.push(format!("{name}: {w}"));
        }
    }
    // The 1 kHz twin of digital.toml keeps its 500 Hz low-pass, at the 1 kHz Nyquist
    // frequency (on purpose: the two differ by the rate alone).
    assert_eq!(
        warned,
        ["digital-1khz.toml: plant.vel_cutoff = 500 Hz is at or above the Nyquist frequency 500 Hz of sim.control_rate = 1000 Hz: the low-pass hardly filters (it weights each new velocity difference by 0.96)"]
    );
}

// The self-check said NOT converged on compare-controllers.toml and digital.toml, and
// neither said why.
#[test]
fn every_shipped_study_passes_its_own_step_check_or_says_why_not() {
    let mut explained = Vec::new();
    for (name, p, s) in shipped_studies() {
        let text = std::fs::read_to_string(&p).unwrap();
        // The self-check as `afsmc run` performs it (its default of 2 samples).
        let sc = afsmc::mc::step_check::self_check(&s, 2).unwrap();
        let says_why = text.contains("self-check says NOT converged");
        if !sc.converged {
            let metrics: Vec<String> = sc
                .rows
                .iter()
                .filter(|r| r.rel.is_nan() || r.rel > sc.tolerance)
                .map(|r| format!("{} {} {:.1e}", r.controller, r.metric, r.rel))
                .collect();
            eprintln!("{name}: NOT converged: {metrics:?}");
            assert!(
                says_why,
                "{name}: NOT converged ({metrics:?}) and its comment does not say why"
            );
            // What the comments explain: the velocity RMS of a sampled law, alone.
            for r in sc.rows.iter().filter(|r| r.rel > 2e-2) {
                assert!(r.metric.starts_with("task.vel.rms"), "{name}: {r:?}");
            }
            explained.push(name);
        } else {
            assert!(!says_why, "{name} converges: its comment says it does not");
        }
    }
    // The sampled studies whose controllers' torque changes every period.
    assert_eq!(
        explained,
        [
            "compare-controllers.toml",
            "digital.toml",
            "tune-as-built-smc.toml",
            "tune-as-built.toml",
            "verdict-as-built.toml"
        ]
    );
}

#[test]
fn malformed_studies_give_one_line_errors_naming_the_field() {
    let cases: Vec<(String, &str, &str)> = vec![
        (format!("{NOMINAL}\nbogus = 1\n"), "bogus", "unknown field"),
        (with_line(NOMINAL, "horizon", "horizonx = 10.0"), "sim.horizonx", "unknown field"),
        (with_line(NOMINAL, "payload", "payloda = 0.0"), "plant.payloda", "unknown key"),
        (with_line(NOMINAL, "dt", ""), "dt", "missing field"),
        (with_line(NOMINAL, "m1", "m1 = -0.8"), "model.m1", "> 0"),
        (with_line(NOMINAL, "m2", "m2 = 0.0"), "model.m2", "> 0"),
        (with_line(NOMINAL, "I1", "I1 = 0"), "model.I1", "> 0"),
        (with_line(NOMINAL, "I2", "I2 = nan"), "model.I2", "NaN"),
        (with_line(NOMINAL, "sigma", "sigma = 0.0"), "controller.sigma", "> 0"),
        (with_line(NOMINAL, "sigma", "sigma = -0.02"), "controller.sigma", "> 0"),
        (with_line(NOMINAL, "dt", "dt = 0.0"), "sim.dt", "> 0"),
        (with_line(NOMINAL, "dt", "dt = -1e-4"), "sim.dt", "> 0"),
        (with_line(NOMINAL, "dt", "dt = 1e-3"), "sim.dt", "too large"),
        (with_line(NOMINAL, "eps", "eps = 0.0"), "controller.eps", "> 0"),
        (with_line(NOMINAL, "eps", "eps = -0.01"), "controller.eps", "> 0"),
        (with_line(NOMINAL, "horizon", "horizon = inf"), "sim.horizon", "finite"),
        (with_line(NOMINAL, "kind", "kind = \"pid\""), "controller.kind", "unknown controller"),
        (with_line(NOMINAL, "centres", "centres = [0.0, -0.02, 0.0, 0.02, 0.04]"), "controller.centres", "increasing"),
        (with_line(NOMINAL, "theta0", "theta0 = [1, 2, 3]"), "controller.theta0", "5"),
        (with_line(NOMINAL, "mode", "mode = \"sampled\""), "sim.control_rate", "needs"),
        (with_line(NOMINAL, "mode", "mode = \"sampled\"\ncontrol_rate = 3000"), "sim.control_rate", "divide"),
        (with_line(NOMINAL, "gravity", "gravity = \"flat\""), "model.gravity", "unknown gravity"),
        (with_line(MC, "m1", "m1 = { uniform = [0.9, 0.1] }"), "plant.m1", "lo < hi"),
        (with_line(MC, "m1", "m1 = { uniform = [-0.5, 1.0] }"), "plant.m1", ""),
        (with_line(MC, "m1", "m1 = { normal = [0.8, 0.1] }"), "plant.m1", "min"),
        (with_line(MC, "I1", "I1 = { unifrom = [0.04, 0.06] }"), "plant.I1", "unknown distribution"),
        (with_line(MC, "samples", "samples = 0"), "monte_carlo.samples", "1..="),
        (with_line(MC, "method", "method = \"halton\""), "monte_carlo.method", "unknown method"),
        (with_line(MC, "metric", "metric = \"task.pos.maximum\""), "spec[0].metric", "unknown metric"),
        (with_line(MC, "metric", "metric = \"task.pos.mxa\""), "spec[0].metric", "did you mean 'task.pos.max'?"),
        (with_line(MC, "max", "max = -1.0"), "spec[0].max", "≥ 0"),
        // Lower bounds; a spec needs a bound, and min ≤ max.
        (with_line(MC, "max", ""), "spec[0].max", "missing"),
        (with_line(MC, "max", "max = 0.01\nmin = 0.02"), "spec[0].min", "≤ spec[0].max"),
        (with_line(MC, "max", "min = nan"), "spec[0].min", "finite"),
        (format!("{MC}\n[[compare]]\nname = \"x\"\nkind = \"afsmc\"\n[[compare]]\nname = \"x\"\nkind = \"afsmc\"\n"), "compare[1].name", "duplicate"),
    ];
    for (src, field, what) in cases {
        let e = err(&src);
        assert!(!e.contains('\n'), "not one line: {e}");
        assert!(e.contains(field), "error does not name `{field}`: {e}");
        assert!(e.contains(what), "error does not say `{what}`: {e}");
        assert!(e.starts_with("line ") || e.contains(field), "{e}");
    }
}

#[test]
fn a_bad_sim_value_points_at_its_own_line() {
    // `dt = 0` is reported at the dt line, not at the [sim] header's.
    let src = with_line(NOMINAL, "dt", "dt = 0.0");
    let line = src.lines().position(|l| l.starts_with("dt =")).unwrap() + 1;
    let e = err(&src);
    assert!(e.starts_with(&format!("line {line}: sim.dt")), "{e}");
    // An unknown key names its table.
    let src = with_line(NOMINAL, "horizon", "horizn = 10.0");
    let e = err(&src);
    assert!(
        e.contains("sim.horizn") && e.contains("unknown field"),
        "{e}"
    );
}

#[test]
fn errors_carry_the_line_of_the_file() {
    let src = with_line(MC, "m2", "m2 = { uniform = [0.9, 0.1] }");
    let line = src.lines().position(|l| l.starts_with("m2 =")).unwrap() + 1;
    let e = err(&src);
    assert!(e.starts_with(&format!("line {line}: plant.m2")), "{e}");
}

#[test]
fn load_settings_that_would_do_nothing_are_errors_naming_the_field() {
    // paper-mc: horizon 10 s. Each case adds lines to its [plant].
    let plant = |extra: &str| with_line(MC, "m1", &format!("m1 = {{ pct = 20 }}\n{extra}"));
    let cases = [
        ("payload_carried = 0.3", "plant.pick_time: missing: plant.payload_carried = 0.3", "never picked up"),
        ("payload_carried = { uniform = [0.2, 0.5] }\ndrop_time = 2.0", "plant.pick_time: missing", "never picked up"),
        ("step_load1 = 1.5", "plant.step_time: missing: plant.step_load1 = 1.5", "never acts"),
        ("step_load2 = { uniform = [-1.0, 1.0] }", "plant.step_time: missing: plant.step_load2", "never acts"),
        // The drop must come after the pick (equal carries nothing), for every plant.
        ("payload_carried = 0.3\npick_time = 2.0\ndrop_time = 1.0", "plant.drop_time: must be after plant.pick_time", "drop_time = 1 s, pick_time = 2 s"),
        ("payload_carried = 0.3\npick_time = 2.0\ndrop_time = 2.0", "plant.drop_time: must be after plant.pick_time", ""),
        ("payload_carried = 0.3\npick_time = { uniform = [1.0, 3.0] }\ndrop_time = { uniform = [2.5, 4.0] }", "plant.drop_time: must be after plant.pick_time for every plant", "uniform"),
        // A switch at or after the horizon.
        ("step_load1 = 1.0\nstep_time = 12.0", "plant.step_time: = 12 s is at or after the horizon (sim.horizon = 10 s)", "the step load never acts"),
        ("step_load1 = 1.0\nstep_time = 10.0", "plant.step_time: = 10 s is at or after the horizon", ""),
        ("step_load1 = 1.0\nstep_time = { uniform = [5.0, 15.0] }", "plant.step_time: = ", "reaches the horizon (sim.horizon = 10 s): on some plants the step load never acts"),
        ("payload_carried = 0.3\npick_time = 11.0", "plant.pick_time: = 11 s is at or after the horizon", "the payload is never picked up"),
    ];
    for (extra, field, what) in cases {
        let src = plant(extra);
        let e = err(&src);
        assert!(!e.contains('\n'), "not one line: {e}");
        assert!(
            e.contains(field),
            "`{extra}`: error does not say `{field}`: {e}"
        );
        assert!(
            e.contains(what),
            "`{extra}`: error does not say `{what}`: {e}"
        );
        // At the line of a key it names.
        assert!(e.starts_with("line "), "{e}");
    }
    // The same loads set in full are accepted.
    for extra in [
        "payload_carried = 0.3\npick_time = 2.0",
        "payload_carried = 0.3\npick_time = 2.0\ndrop_time = 3.0",
        "payload_carried = 0.3\npick_time = { uniform = [1.0, 2.0] }\ndrop_time = { uniform = [2.5, 4.0] }",
        "step_load1 = 1.5\nstep_time = 2.0",
        "step_load2 = -1.0\nstep_time = { uniform = [1.0, 9.0] }",
    ] {
        Study::from_toml(&plant(extra)).unwrap_or_else(|e| panic!("`{extra}`: {e}"));
    }
}

#[test]
fn delay_is_a_whole_number_of_control_periods() {
    for (line, what) in [
        ("delay = 1.5", "plant.delay: must be a whole number of control periods in 0..=4 (got 1.5)"),
        ("delay = { uniform = [0.0, 2.0] }", "plant.delay: must be a whole number of control periods in 0..=4, the same for every plant"),
        ("delay = 7", "plant.delay: value 7 is out of range"),
    ] {
        let e = err(&with_line(DIGITAL, "delay", line));
        assert!(e.contains(what), "`{line}`: {e}");
        assert!(!e.contains('\n'), "{e}");
    }
    for (line, want) in [
        ("delay = 2", 2),
        ("delay = 3.0", 3),
        ("delay = { fixed = 1 }", 1),
    ] {
        let s = Study::from_toml(&with_line(DIGITAL, "delay", line))
            .unwrap_or_else(|e| panic!("`{line}`: {e}"));
        assert_eq!(s.nominal_plant().digital.delay, want, "{line}");
    }
}

#[test]
fn a_velocity_low_pass_at_the_nyquist_frequency_is_a_warning() {
    // digital: 10 kHz control, 500 Hz low-pass: well below Nyquist (5 kHz).
    let s = Study::from_toml(DIGITAL).unwrap();
    assert!(s.warnings().is_empty(), "{:?}", s.warnings());
    let s = Study::from_toml(&with_line(DIGITAL, "vel_cutoff", "vel_cutoff = 4999.0")).unwrap();
    assert!(s.warnings().is_empty(), "{:?}", s.warnings());
    let s = Study::from_toml(&with_line(DIGITAL, "vel_cutoff", "vel_cutoff = 5000.0")).unwrap();
    assert_eq!(
        s.warnings(),
        ["plant.vel_cutoff = 5000 Hz is at or above the Nyquist frequency 5000 Hz of sim.control_rate = 10000 Hz: the low-pass hardly filters (it weights each new velocity difference by 0.96)"]
    );
    let s = Study::from_toml(&with_line(
        DIGITAL,
        "vel_cutoff",
        "vel_cutoff = { uniform = [1000.0, 6000.0] }",
    ))
    .unwrap();
    let w = s.warnings();
    assert!(
        w.len() == 1 && w[0].starts_with("plant.vel_cutoff = ") && w[0].contains("(up to 6000 Hz)"),
        "{w:?}"
    );
    // A controller's own low-pass.
    let src = DIGITAL.replacen(
        "name = \"afsmc\"\nkind = \"afsmc\"",
        "name = \"afsmc\"\nkind = \"afsmc\"\nvel_cutoff = 8000.0",
        1,
    );
    let w = Study::from_toml(&src).unwrap().warnings();
    assert!(
        w.len() == 1
            && w[0].starts_with(
                "compare[0].vel_cutoff = 8000 Hz is at or above the Nyquist frequency"
            ),
        "{w:?}"
    );
    // The shipped 1 kHz twin keeps the 10 kHz study's 500 Hz low-pass: at its Nyquist.
    let s = Study::from_toml(include_str!("../studies/digital-1khz.toml")).unwrap();
    assert!(
        s.warnings().iter().any(|w| w
            .starts_with("plant.vel_cutoff = 500 Hz is at or above the Nyquist frequency 500 Hz")),
        "{:?}",
        s.warnings()
    );
}

#[test]
fn type_errors_name_the_field() {
    let cases = [
        (with_line(MC, "samples", "samples = \"16\""), "monte_carlo.samples: expected an integer, got a string \"16\""),
        (with_line(MC, "samples", "samples = 16.5"), "monte_carlo.samples: expected an integer, got 16.5"),
        (with_line(MC, "kind", "kind = \"afsmc\"\nlambda = 10.0"), "controller.lambda: expected [Λ1, Λ2] (two numbers, one per joint), got 10.0"),
        (with_line(MC, "kind", "kind = \"afsmc\"\nlambda = [10.0]"), "controller.lambda: expected [Λ1, Λ2] (two numbers, one per joint), got an array of length 1"),
        (with_line(NOMINAL, "horizon", "horizon = \"10\""), "sim.horizon: expected a number, got a string \"10\""),
        (with_line(NOMINAL, "sigma", "sigma = [0.02]"), "controller.sigma: expected a number, got an array"),
        (format!("{MC}\n[[compare]]\nkind = \"afsmc\"\n[[compare]]\nkind = \"smc-fixed\"\nK = 15.0\n"), "compare[1].K: expected [K1, K2] (two numbers, one per joint), got 15.0"),
        (with_line(MC, "max", "max = \"0.01\""), "spec[0].max: expected a number, got a string \"0.01\""),
    ];
    for (src, want) in cases {
        let e = err(&src);
        assert!(e.contains(want), "error does not say `{want}`: {e}");
        assert!(e.starts_with("line "), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }
}

#[test]
fn a_tune_study_under_run_says_to_use_tune() {
    let e = err(include_str!("../studies/tune-afsmc.toml"));
    assert!(
        e.ends_with("tune: [tune] is a tune study's section: run it with `afsmc tune FILE`"),
        "{e}"
    );
}

/// Mutations of a valid study file.
fn mutate(src: &str, op: u8, at: usize, token: &str) -> String {
    let lines: Vec<&str> = src.lines().collect();
    // A first mutation can truncate the file to nothing: nothing left to mutate.
    if lines.is_empty() {
        return src.to_string();
    }
    let i = at % lines.len();
    let mut out: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    match op % 6 {
        // Truncate the file.
        0 => return src.chars().take(at % (src.len() + 1)).collect(),
        // Replace a value with a token (swapped types, huge, tiny, NaN, inf…).
        1 => {
            if let Some((k, _)) = lines[i].split_once('=') {
                out[i] = format!("{k}= {token}");
            }
        }
        // Drop a line (missing fields and tables).
        2 => {
            out.remove(i);
        }
        // Drop a whole table header.
        3 => {
            if let Some(j) = (i..lines.len()).find(|&j| lines[j].starts_with('[')) {
                out.remove(j);
            }
        }
        // Insert an unknown key.
        4 => out.insert(i, format!("zz_{} = {token}", at % 7)),
        // Duplicate a line.
        _ => out.insert(i, lines[i].to_string()),
    }
    out.join("\n")
}

const TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "5e-324",
    "0",
    "-0.0",
    "-1",
    "1e-30",
    "\"text\"",
    "true",
    "[1, 2]",
    "[]",
    "{}",
    "{ uniform = [1, 0] }",
    "{ pct = 150 }",
    "{ normal = [0, -1] }",
    "{ lognormal = [0, 1] }",
    "[[1]]",
    "1979-05-27",
    "99999999999999999",
];

fn check_accepted(s: &Study) {
    // Accepted values are in range.
    assert!(
        s.sim.dt.is_finite()
            && s.sim.dt > 0.0
            && s.sim.horizon.is_finite()
            && s.sim.horizon >= s.sim.dt
    );
    assert!(s.sim.steps >= 1 && s.samples >= 1);
    for v in [
        s.model.m1, s.model.m2, s.model.s1, s.model.s2, s.model.i1, s.model.i2, s.model.l1,
        s.model.l2,
    ] {
        assert!(v.is_finite() && v > 0.0);
    }
    for c in &s.controllers {
        c.gains.validate("x").unwrap();
    }
    // Every plant the study can sample is physical.
    for (i, row) in s.sample_matrix(3).iter().enumerate() {
        let p = s.plant(i, row);
        p.validate("sample").unwrap();
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, .. ProptestConfig::default() })]
    #[test]
    fn mutated_study_files_never_panic(
        base in 0usize..2, op in any::<u8>(), at in any::<usize>(), t in 0usize..TOKENS.len(),
        op2 in any::<u8>(), at2 in any::<usize>(),
    ) {
        let src = if base == 0 { NOMINAL } else { MC };
        let m = mutate(&mutate(src, op, at, TOKENS[t]), op2, at2, TOKENS[(t + 3) % TOKENS.len()]);
        match Study::from_toml(&m) {
            Ok(s) => check_accepted(&s),
            Err(e) => {
                let e = e.to_string();
                prop_assert!(!e.contains('\n'), "multi-line error: {}", e);
                prop_assert!(!e.is_empty());
            }
        }
    }
}
