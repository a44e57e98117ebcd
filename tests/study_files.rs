//! Study files: every malformed case gives a one-line error naming the field; a generator
//! of mutated study files never makes the parser panic or accept an out-of-range value.

use afsmc::study::Study;
use proptest::prelude::*;

const NOMINAL: &str = include_str!("../studies/paper-nominal.toml");
const MC: &str = include_str!("../studies/paper-mc.toml");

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
