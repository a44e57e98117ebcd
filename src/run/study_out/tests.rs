//! Tests of the study's output folder: every file written, summary.json's nulls and
//! provenance, the report's numbers, tables and figures (the fixtures `TWO` and `run` are
//! the study report's).

use super::write_all;
use crate::render::plot::{self, Panel};
use crate::report::format::{mval, mval_u};
use crate::report::study::console::{console_summary, trust_warnings};
use crate::report::study::figures::{plan_figures, worst_figure};
use crate::report::study::tests::{run, TWO};
use crate::results::replay::CaseReplay;
use crate::results::summary::{CIRCULAR_LINEAR, SPEARMAN, SUMMARY_SCHEMA};
use crate::run::replay::replay_worst;

/// Every plant diverges.
const DIVERGE: &str = r#"
name = "all-diverge"
[sim]
horizon = 0.5
dt = 1e-4
divergence_error = 1e-3
[plant]
e0_1 = { uniform = [0.01, 0.02] }
m1 = { pct = 10 }
[controller]
kind = "afsmc"
[monte_carlo]
samples = 12
seed = 3
[[spec]]
metric = "task.pos.max"
max = 5e-4
"#;

/// The fields that are `Option`s (null when a statistic does not exist).
const OPTIONAL: &[&str] = &[
    "summary",
    "mean_ci95",
    "step_check",
    "intervals",
    "git_commit",
    "probability",
    "correlation",
    "difference",
    "sample",
    "batch_value",
    "replay_value",
    "rel_diff",
    "f64_value",
    "f64_rel_diff",
    "f64_worst",
    "batch",
    "replay",
    "f64",
    "replay_rel",
    "f64_rel",
    "diverged_at",
    "divergence",
    "verdict",
    "samples_to_decide",
];

fn nulls_of(v: &serde_json::Value, key: &str, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Null => out.push(key.to_string()),
        serde_json::Value::Array(a) => a.iter().for_each(|x| nulls_of(x, key, out)),
        serde_json::Value::Object(o) => o.iter().for_each(|(k, x)| nulls_of(x, k, out)),
        _ => {}
    }
}

fn tmpdir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("afsmc-study-report-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn writes_every_file_for_two_controllers() {
    let (study, run, summary) = run(TWO);
    assert_eq!(study.controllers.len(), 2);
    let out = tmpdir("two");
    let lines = std::sync::Mutex::new(Vec::<String>::new());
    write_all(&study, &run, &summary, &out, &|l| {
        lines.lock().unwrap().push(l.to_string())
    })
    .unwrap();
    let lines = lines.into_inner().unwrap();
    assert!(!lines.iter().any(|l| l.contains("warning")), "{lines:?}");
    for f in [
        "study.resolved.toml",
        "samples.csv",
        "summary.json",
        "report.md",
        "report.html",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // Figures: PNG and SVG of each.
    for stem in [
        "c0-afsmc-headline",
        "c0-afsmc-metrics",
        "c0-afsmc-sensitivity",
        "c0-afsmc-scatter",
        "c0-afsmc-worst",
        "c1-smc-fixed-k-5-headline",
        "compare-ecdf",
        "compare-paired",
    ] {
        for ext in ["png", "svg"] {
            let p = out.join("figures").join(format!("{stem}.{ext}"));
            assert!(p.is_file(), "{} missing", p.display());
        }
    }
    // No temp files left behind.
    for e in std::fs::read_dir(&out).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().to_string();
        assert!(!n.starts_with('.'), "leftover {n}");
    }
    // summary.json.
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(js["schema"], SUMMARY_SCHEMA);
    let mut nulls = Vec::new();
    nulls_of(&js, "", &mut nulls);
    for key in &nulls {
        assert!(OPTIONAL.contains(&key.as_str()), "unexpected null at {key}");
    }
    assert_eq!(js["summary"]["samples"], 24);
    let pv = &js["provenance"];
    assert_eq!(pv["afsmc_version"], env!("CARGO_PKG_VERSION"));
    assert!(pv["date_utc"].as_str().unwrap().ends_with('Z'));
    assert_eq!(pv["backend"], run.backend.as_str());
    assert!(!pv["command_line"].as_str().unwrap().is_empty());
    assert!(js["study_toml"].as_str().unwrap().contains("[plant]"));
    let cs = js["summary"]["controllers"].as_array().unwrap();
    assert_eq!(cs.len(), 2);
    for (ci, c) in cs.iter().enumerate() {
        let ids: Vec<u64> = c["worst"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| w["sample"].as_u64().unwrap())
            .collect();
        assert_eq!(ids.len(), 2);
        let want: Vec<u64> = summary.controllers[ci]
            .worst
            .iter()
            .map(|w| w.sample as u64)
            .collect();
        assert_eq!(ids, want);
        let rp: Vec<u64> = js["worst_replay"][ci]["worst"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| w["sample"].as_u64().unwrap())
            .collect();
        assert_eq!(rp, want);
    }
    // The f64 replay agrees with the f32 batch.
    let replays = replay_worst(&study, &run, &summary).unwrap();
    for r in &replays {
        for w in &r.worst {
            let d = w.rel_diff.expect("replay value");
            assert!(d < 1e-3, "replay differs by {d}");
        }
        assert!(!r.median_plant.trace.is_empty());
    }
    // samples.csv: header + 2 × 24 rows.
    let csv = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 24);
    // report.html: self-contained.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<svg"));
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "external reference"
    );
    for bad in ["<img", "<link", "<script", "src=", "url("] {
        assert!(!html.contains(bad), "html contains {bad}");
    }
    assert!(html.contains("How to read this report"));
    // report.md: numbers from the summary.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("Paired comparison"));
    assert!(md.contains("on the same") || md.contains("plants (neither diverged)"));
    let s = summary.controllers[0]
        .metrics
        .iter()
        .find(|m| m.metric == "task.pos.max")
        .unwrap();
    let p50 = mval("task.pos.max", s.summary.as_ref().unwrap().p50);
    assert!(md.contains(&p50), "p50 {p50} not in report");
    assert!(md.contains("Clopper–Pearson"));
    assert!(md.contains("afsmc version") && md.contains("command line"));
    // The plant at every median is named for what it is (not "nominal").
    assert!(md.contains("median plant") && !md.contains("nominal plant"));
    assert!(md.contains("figures/c0-afsmc-headline.png"));
    // Console summary.
    let con = console_summary(&study, &summary);
    eprintln!("{con}");
    assert!(con.contains("afsmc") && con.contains("smc-fixed K=5") && con.contains("P(fail)"));
    if std::env::var_os("AFSMC_KEEP_TEST_REPORT").is_none() {
        std::fs::remove_dir_all(&out).ok();
    }
}

#[test]
fn all_diverged_is_reported_without_numbers() {
    let (study, run, summary) = run(DIVERGE);
    let cs = &summary.controllers[0];
    assert_eq!(
        cs.diverged, cs.samples,
        "test study should diverge everywhere"
    );
    let out = tmpdir("diverge");
    write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let js: serde_json::Value = serde_json::from_str(&text).unwrap();
    // serde_json writes NaN as null: every null must be one of the Option fields.
    let mut nulls = Vec::new();
    nulls_of(&js, "", &mut nulls);
    assert!(
        !nulls.is_empty(),
        "statistics of a dead study should be null"
    );
    for key in &nulls {
        assert!(OPTIONAL.contains(&key.as_str()), "unexpected null at {key}");
    }
    assert_eq!(js["summary"]["controllers"][0]["diverged"], 12);
    assert!(js["summary"]["controllers"][0]["worst"]
        .as_array()
        .unwrap()
        .is_empty());
    assert!(js["nulls"].as_str().unwrap().contains("null"));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("Every plant diverged (12 of 12)"), "{md}");
    assert!(!md.contains("mean [95 % CI]"), "metric table shown");
    assert!(md.contains("12 / 12"));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("Every plant diverged"));
    let con = console_summary(&study, &summary);
    assert!(con.contains("no statistics"), "{con}");
    if std::env::var_os("AFSMC_KEEP_TEST_REPORT").is_none() {
        std::fs::remove_dir_all(&out).ok();
    }
}

#[test]
fn one_sample_has_no_interval_and_says_why() {
    let src = TWO.replace("samples = 24", "samples = 1");
    let (study, run, summary) = run(&src);
    let out = tmpdir("one");
    write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let m = &js["summary"]["controllers"][0]["metrics"][0]["summary"];
    assert_eq!(m["n"], 1);
    assert!(m["mean_ci95"].is_null(), "{m}");
    assert_eq!(m["mean_ci95_note"], crate::stats::NO_INTERVAL_N1);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("no interval: n = 1"));
    // Nor a standard deviation: the sd column says n/a, the percentiles are the value.
    let row = md
        .lines()
        .find(|l| l.starts_with("| `task.pos.max` |"))
        .expect("task.pos.max row");
    let cells: Vec<&str> = row.split(" | ").collect();
    assert_eq!(cells[5], "n/a", "{row}");
    assert_eq!(
        cells[7],
        mval("task.pos.max", m["mean"].as_f64().unwrap()),
        "{row}"
    );
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn phases_get_a_circular_correlation_not_a_rank() {
    let src = TWO.replace(
        "dist_amp1 = { uniform = [0.5, 2.0] }",
        "dist_amp1 = { uniform = [0.5, 2.0] }\ndist_phase1 = { uniform = [0.0, 1.0] }",
    );
    let (study, run, summary) = run(&src);
    let cs = &summary.controllers[0];
    let ph: Vec<_> = cs
        .sensitivities
        .iter()
        .filter(|s| s.parameter == "dist_phase1")
        .collect();
    assert!(!ph.is_empty());
    for s in &ph {
        assert_eq!(s.measure, CIRCULAR_LINEAR);
        let c = s.correlation.as_ref().expect("defined");
        // Recomputed from the samples: the same R from the phase in radians.
        let alive: Vec<usize> = (0..run.rows.len())
            .filter(|&i| !run.records[0][i].diverged)
            .collect();
        let j = crate::study::PARAMS
            .iter()
            .position(|p| p.0 == "dist_phase1")
            .unwrap();
        let th: Vec<f64> = alive
            .iter()
            .map(|&i| std::f64::consts::TAU * run.rows[i][j])
            .collect();
        let y: Vec<f64> = alive
            .iter()
            .map(|&i| run.records[0][i].get(&s.metric).unwrap())
            .collect();
        let want = crate::stats::circular_linear(&th, &y).unwrap();
        assert_eq!(c.rho, want.rho);
        assert!((0.0..=1.0).contains(&c.rho));
    }
    assert!(cs
        .sensitivities
        .iter()
        .filter(|s| s.parameter == "dist_amp1")
        .all(|s| s.measure == SPEARMAN));
    let out = tmpdir("phase");
    write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("R = "), "phase row not written as R");
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn step_self_check_goes_into_report_json_and_warns_when_not_converged() {
    // smc-fixed K = 100 in continuous mode: its chattering index changes with dt (the
    // switching hides inside the RK4 stages), so a tv spec's metric is not converged.
    let src = r#"
name = "chatter"
[sim]
horizon = 0.3
dt = 1e-4
[plant]
m2 = { pct = 10 }
[controller]
kind = "smc-fixed"
K = [100.0, 100.0]
[monte_carlo]
samples = 3
seed = 2
[[spec]]
metric = "tv"
max = 1000.0
"#;
    let (study, run, mut summary) = run(src);
    let sc = crate::mc::step_check::self_check(&study, 1).unwrap();
    assert_eq!(sc.tolerance, crate::mc::step_check::STEP_TOL);
    let tv = sc
        .rows
        .iter()
        .find(|r| r.metric.starts_with("tv"))
        .expect("tv row");
    // Recomputed from the row's own values.
    let rel = (tv.at_dt - tv.at_half).abs() / tv.at_dt.abs().max(tv.at_half.abs());
    assert!((tv.rel - rel).abs() <= 1e-12 * rel.max(1.0));
    assert!(tv.rel > sc.tolerance, "tv converged? {tv:?}");
    assert!(!sc.converged);
    assert!(sc.not_converged.iter().any(|r| r.metric.starts_with("tv")));
    summary.step_check = Some(sc);
    let w = trust_warnings(&study, &summary);
    assert!(
        w.iter()
            .any(|l| l.contains("Step-size self-check") && l.contains("`tv")),
        "{w:?}"
    );
    let out = tmpdir("stepcheck");
    write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let j = &js["summary"]["step_check"];
    assert_eq!(j["converged"], false);
    assert_eq!(j["tolerance"], crate::mc::step_check::STEP_TOL);
    assert_eq!(j["samples"], 1);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("Step-size self-check") && md.contains("NOT converged"));
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn html_keeps_every_character_of_the_markdown_tables() {
    let (study, run, summary) = run(TWO);
    let out = tmpdir("html-text");
    write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    // The check every command's report gets (report::doc::check): every table cell
    // in the html, tables in scrolling wrappers, self-contained, every figure inline.
    let c = crate::render::doc::check::report_problems(&md, &html);
    assert!(c.problems.is_empty(), "{:#?}", c.problems);
    assert!(c.cells > 100, "only {} cells checked", c.cells);
    // The significance stars of the sensitivity table are among them.
    assert!(
        c.starred > 0,
        "no starred cell in the report: the test proves nothing"
    );
    assert!(c.figures >= 8, "{} figures", c.figures);
    std::fs::remove_dir_all(&out).ok();
}

/// The y range of a panel's data (finite values).
fn data_range(p: &Panel) -> (f64, f64) {
    p.series
        .iter()
        .flat_map(|s| s.ys.iter().copied())
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        })
}

#[test]
fn worst_figure_fits_its_data_and_fills_every_panel() {
    let (study, run, summary) = run(&TWO.replace(
        "[report]",
        "[[spec]]\nmetric = \"tau.max\"\nmin = 0.0\nlabel = \"torque floor\"\n[report]",
    ));
    let replays = replay_worst(&study, &run, &summary).unwrap();
    let rp = &replays[0];
    let cases: Vec<&CaseReplay> = rp.worst.iter().collect();
    assert!(
        cases.len() >= 3,
        "headline worst cases and a spec's: {}",
        cases.len()
    );
    let f = worst_figure("w", &rp.median_plant, &cases);
    assert_eq!(f.panels.len(), 6);
    let (r, ticks) = plot::tick_record(|| plot::render_svg(&f));
    let svg = r.unwrap();
    // Nothing diverged here, and no legend entry says it did.
    assert!(!rp.median_plant.diverged && !svg.contains("(diverged)"));
    assert_eq!(ticks.len(), 6);
    assert!(plot::tick_problems(&ticks).is_empty(), "{ticks:#?}");
    for (p, t) in f.panels.iter().zip(&ticks) {
        let (lo, hi) = data_range(p);
        assert!(hi > lo, "{}: flat", p.title);
        let span = hi - lo;
        let ys: Vec<f64> =
            t.y.iter()
                .map(|s| {
                    s.replace('−', "-")
                        .parse::<f64>()
                        .unwrap_or_else(|_| panic!("tick {s}"))
                })
                .collect();
        // Every labelled tick lies within the data and a small margin: an axis about
        // twice the data puts ticks far outside it.
        for y in &ys {
            assert!(
                *y >= lo - 0.12 * span && *y <= hi + 0.12 * span,
                "{}: tick {y} outside the data [{lo}, {hi}] + 12 %: {ys:?}",
                p.title
            );
        }
    }
}

/// smc-fixed at K = 1 against large joint-2 disturbances: most plants leave a 2 mrad
/// error bound after 0.07–0.2 s (tests/worst_cases.rs checks the picks and replays).
const DIVERGING: &str = r#"
name = "some-diverge"
[sim]
horizon = 0.3
dt = 1e-4
divergence_error = 0.002
[plant]
dist_amp2 = { uniform = [0.5, 30.0] }
m2 = { pct = 20 }
[controller]
kind = "smc-fixed"
K = [1.0, 1.0]
[monte_carlo]
samples = 10
seed = 5
[[spec]]
metric = "tau.max"
min = 1.0
label = "torque floor"
[report]
worst = 2
trace_every = 10
"#;

#[test]
fn report_names_each_specs_worst_plant_and_the_diverged_plants() {
    let (study, run, summary) = run(DIVERGING);
    let cs = &summary.controllers[0];
    assert!(cs.diverged >= 2 && cs.diverged < cs.samples);
    let out = tmpdir("diverging");
    write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let sec = &md[md
        .find("#### Worst plant of each spec")
        .expect("spec section")..];
    let w = &cs.spec_worst[0];
    assert_eq!(w.label, "torque floor");
    // The spec's row: label, bound, sample, value in N·m, verdict.
    let row = sec
        .lines()
        .find(|l| l.starts_with("| torque floor |"))
        .expect("spec row");
    assert!(row.contains(&format!("| {} |", w.sample)), "{row}");
    assert!(row.contains(&mval_u("tau.max", w.value)), "{row}");
    assert!(row.contains("`tau.max` ≥ 1 N·m"), "{row}");
    // The diverged plants: the first two by id, with step, time and joint.
    let replays = replay_worst(&study, &run, &summary).unwrap();
    for &i in &cs.diverged_ids[..2] {
        let r = replays[0]
            .worst
            .iter()
            .find(|w| w.sample == Some(i))
            .unwrap();
        let d = r.divergence.as_ref().unwrap();
        let row = sec
            .lines()
            .find(|l| l.starts_with(&format!("| {i} |")) && l.contains("above its bound"))
            .unwrap_or_else(|| panic!("no row for diverged sample {i}:\n{sec}"));
        assert!(row.contains(&format!("| {} |", d.step)), "{row}");
        assert!(row.contains("joint 2 error \\|e₂\\| = 2.00"), "{row}");
        assert!(row.contains("above its bound 2 mrad"), "{row}");
    }
    assert!(sec.contains(&format!("{} of 10 plants diverged", cs.diverged)));
    // Their parameters against the median plant's.
    assert!(sec.contains("| parameter | median plant | sample"), "{sec}");
    assert!(md.contains("figures/c0-smc-fixed-k-1-diverged.png"));
    // Both figures are readable.
    let plans = plan_figures(&study, &run, &summary, &replays);
    let stems: Vec<&str> = plans.iter().map(|p| p.stem.as_str()).collect();
    assert!(stems.contains(&"c0-smc-fixed-k-1-diverged"), "{stems:?}");
    // Its only spec is on tau.max: the headline figure has no threshold line to explain,
    // while a run with a spec on the headline metric (paper-mc) does.
    let headline = plans
        .iter()
        .find(|p| p.stem.ends_with("-headline"))
        .unwrap();
    assert!(!headline.caption.contains("dashed"), "{}", headline.caption);
    let (s2, r2, m2) =
        self::run(&DIVERGING.replace("metric = \"tau.max\"", "metric = \"task.pos.max\""));
    let rp2 = replay_worst(&s2, &r2, &m2).unwrap();
    let plans2 = plan_figures(&s2, &r2, &m2, &rp2);
    let headline = plans2
        .iter()
        .find(|p| p.stem.ends_with("-headline"))
        .unwrap();
    assert!(headline
        .caption
        .contains("(dashed: spec thresholds on this metric)"));
    // The median plant diverges here too: the legends say so, since its line ends early.
    assert!(replays[0].median_plant.diverged);
    for p in &plans {
        let (r, ticks) = plot::tick_record(|| plot::render_svg(&p.figure));
        let svg = r.unwrap();
        let bad = plot::tick_problems(&ticks);
        assert!(bad.is_empty(), "{}: {bad:?}", p.stem);
        if p.stem.ends_with("-worst") || p.stem.ends_with("-diverged") {
            assert!(svg.contains("median plant (diverged)"), "{}", p.stem);
        }
    }
    if std::env::var_os("AFSMC_KEEP_TEST_REPORT").is_none() {
        std::fs::remove_dir_all(&out).ok();
    }
}

#[test]
fn every_figure_of_a_run_has_readable_axes() {
    let src = TWO.replace(
        "dist_amp1 = { uniform = [0.5, 2.0] }",
        "dist_amp1 = { uniform = [0.5, 2.0] }\ndist_phase1 = { uniform = [0.0, 1.0] }",
    );
    let (study, run, summary) = run(&src);
    let replays = replay_worst(&study, &run, &summary).unwrap();
    let plans = plan_figures(&study, &run, &summary, &replays);
    assert!(plans.len() >= 8);
    let mut problems = Vec::new();
    for p in &plans {
        let (r, ticks) = plot::tick_record(|| plot::render_svg(&p.figure));
        r.unwrap();
        assert!(!ticks.is_empty(), "{}: nothing recorded", p.stem);
        for e in plot::tick_problems(&ticks) {
            problems.push(format!("{}: {e}", p.stem));
        }
    }
    assert!(problems.is_empty(), "{problems:#?}");
}
