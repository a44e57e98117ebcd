//! Tests of the study report's parts that need no output folder (number formatting, the
//! trust warnings), and the study fixtures the output folder's tests share
//! (`run::study_out`'s and `run::replay`'s).

use super::console::{console_summary, trust_warnings};
use super::figures::slug;
use crate::mc::{self, StudyRun};
use crate::render::doc::inline_svg;
use crate::report::format::{num, pct, plain, tidy_numbers};
use crate::results::summary::{summarize, StudySummary};
use crate::results::units::{metric_description, metric_unit};
use crate::sim::cpu::{CpuBackend, Precision};
use crate::study::Study;

/// Two varying parameters, two controllers, a spec, two worst cases.
pub(crate) const TWO: &str = r#"
name = "tiny"
description = "two varying parameters, two controllers"
[sim]
horizon = 0.5
dt = 1e-4
[plant]
m2 = { pct = 20 }
dist_amp1 = { uniform = [0.5, 2.0] }
[controller]
kind = "afsmc"
[[compare]]
name = "afsmc"
[[compare]]
name = "smc-fixed K=5"
kind = "smc-fixed"
K = [5.0, 5.0]
[monte_carlo]
samples = 24
seed = 7
[[spec]]
metric = "task.pos.max"
max = 5e-4
label = "max task-space position error ≤ 0.5 mm"
[report]
worst = 2
trace_every = 10
"#;

/// Run a study on the CPU in f32 and summarize it.
pub(crate) fn run(src: &str) -> (Study, StudyRun, StudySummary) {
    let study = Study::from_toml(src).expect("valid study");
    let be = CpuBackend::new(Precision::F32);
    let run = mc::run_study(&study, study.samples, &be, &|_, _| {}).expect("run");
    let summary = summarize(&study, &run);
    (study, run, summary)
}

#[test]
fn number_formatting_and_units() {
    assert_eq!(num(0.0), "0");
    assert_eq!(num(0.12345), "0.1235");
    assert_eq!(num(12.345), "12.35");
    assert_eq!(num(f64::NAN), "n/a");
    assert_eq!(num(1.5e-5), "1.500e-5");
    assert_eq!(plain(1e-4), "0.0001");
    assert_eq!(plain(0.6400000000000001), "0.64");
    assert_eq!(plain(1e-9), "1e-9");
    assert_eq!(pct(1.0), "100 %");
    assert_eq!(pct(0.1425), "14.25 %");
    assert_eq!(
        tidy_numbers("{ uniform = [0.6400000000000001, 0.96] }"),
        "{ uniform = [0.64, 0.96] }"
    );
    assert_eq!(
        tidy_numbers("{ normal = [-1e-3, 2], min = 0 }"),
        "{ normal = [-0.001, 2], min = 0 }"
    );
    assert_eq!(metric_unit("task.pos.max"), (1e3, "mm"));
    assert_eq!(metric_unit("task.x.vel.rms"), (1e3, "mm/s"));
    assert_eq!(metric_unit("tau.rms"), (1.0, "N·m"));
    assert_eq!(metric_unit("joint1.tv"), (1.0, "N·m/s"));
    assert_eq!(metric_unit("tv"), (1.0, "N·m/s"));
    assert_eq!(
        metric_description("task.pos.max"),
        "peak task-space position error"
    );
    assert_eq!(slug(1, "smc-fixed K=5"), "c1-smc-fixed-k-5");
    assert!(
        !inline_svg("<?xml version=\"1.0\"?><svg xmlns=\"http://www.w3.org/2000/svg\"></svg>")
            .contains("http")
    );
}

#[test]
fn discontinuous_law_in_continuous_mode_is_flagged() {
    let (study, _run, summary) = run(&TWO.replace("samples = 24", "samples = 4"));
    let w = trust_warnings(&study, &summary);
    assert!(
        w.iter()
            .any(|l| l.contains("smc-fixed K=5") && l.contains("continuous mode")),
        "{w:?}"
    );
    assert!(!w.iter().any(|l| l.starts_with("afsmc ")), "{w:?}");
    // No check performed: said so.
    assert!(w.iter().any(|l| l.contains("not performed")), "{w:?}");
    let con = console_summary(&study, &summary);
    assert!(con.contains("warning: smc-fixed K=5"), "{con}");
    // Sampled mode: no discontinuity warning.
    let sampled = TWO.replace(
        "dt = 1e-4\n",
        "dt = 1e-4\nmode = \"sampled\"\ncontrol_rate = 2000.0\n",
    );
    let (study, _run, summary) = run(&sampled.replace("samples = 24", "samples = 4"));
    assert!(!trust_warnings(&study, &summary)
        .iter()
        .any(|l| l.contains("continuous mode")));
}

#[test]
fn verdicts_come_first_and_follow_the_interval_against_the_accepted_probability() {
    use crate::render::doc::{render_html, render_md};
    use crate::stats::verdict::Outcome;
    // 20 plants; the same zero-failure spec judged at two targets, and a spec every plant
    // fails: Clopper–Pearson at 95 % gives [0, 1 − 0.025^(1/20)] = [0, 0.168] for 0/20
    // and [0.025^(1/20), 1] = [0.832, 1] for 20/20.
    let src = TWO
        .replace("samples = 24", "samples = 20")
        .replace("[[compare]]\nname = \"smc-fixed K=5\"\nkind = \"smc-fixed\"\nK = [5.0, 5.0]\n", "")
        .replace(
            "label = \"max task-space position error ≤ 0.5 mm\"\n",
            "label = \"max task-space position error ≤ 0.5 mm\"\n\
             [[spec]]\nmetric = \"tau.max\"\nmax = 1e6\nlabel = \"loose at 50 %\"\nmax_probability = 0.5\n\
             [[spec]]\nmetric = \"tau.max\"\nmax = 1e6\nlabel = \"loose at 10 %\"\nmax_probability = 0.1\n\
             [[spec]]\nmetric = \"tau.max\"\nmax = 0.0\nlabel = \"impossible\"\nmax_probability = 0.5\nconfidence = 0.9\n",
        );
    let (study, _run, summary) = run(&src);
    // The spec without max_probability has no verdict.
    let v = &summary.verdicts;
    assert_eq!(v.len(), 3, "{v:?}");
    let hi0 = 1.0 - 0.025f64.powf(1.0 / 20.0);
    assert_eq!(
        (v[0].spec.as_str(), v[0].outcome),
        ("loose at 50 %", Outcome::Pass)
    );
    assert!((v[0].interval.unwrap()[1] - hi0).abs() < 1e-9, "{:?}", v[0]);
    assert_eq!(v[1].outcome, Outcome::Undecided);
    // At 0 failures the count that decides 10 % is ln(0.025)/ln(0.9) = 35.01 → 36 plants.
    let closed = (0.025f64.ln() / 0.9f64.ln()).ceil() as u64;
    assert_eq!(v[1].samples_to_decide, Some(closed));
    assert_eq!(closed, 36);
    // At 90 % confidence: lo = 0.05^(1/20) = 0.861 > 0.5.
    assert_eq!(v[2].outcome, Outcome::Fail);
    assert!((v[2].interval.unwrap()[0] - 0.05f64.powf(1.0 / 20.0)).abs() < 1e-9);
    assert_eq!(summary.verdict, Some(Outcome::Fail));
    // First on the console, right after the title line.
    let con = console_summary(&study, &summary);
    let lines: Vec<&str> = con.lines().collect();
    assert_eq!(lines[1], "  verdict: FAIL", "{con}");
    assert!(
        lines[2]
            .trim_start()
            .starts_with("PASS      afsmc · loose at 50 %"),
        "{con}"
    );
    assert!(
        lines[3].contains("UNDECIDED") && lines[3].contains("about 36 samples would decide it"),
        "{con}"
    );
    assert!(
        lines[4].contains("FAIL") && lines[4].contains("at 90 %"),
        "{con}"
    );
    // First in the report: the first section after the title and description.
    let prov = crate::results::provenance::Provenance::collect("test");
    let doc = super::build_doc(
        &study,
        &summary,
        &[],
        &Default::default(),
        &study.resolved_toml(),
        &prov,
    );
    let md = render_md(&doc, &Default::default());
    let first_h2 = md.lines().find(|l| l.starts_with("## ")).unwrap();
    assert_eq!(first_h2, "## Verdict: FAIL");
    let html = render_html(&doc, &Default::default(), "t");
    for class in ["v-pass", "v-fail", "v-undecided"] {
        assert_eq!(
            html.matches(&format!("<td class=\"{class}\">")).count(),
            1,
            "{class}"
        );
    }
    // summary.json: the verdict before everything but the schema and the study's name.
    let text = serde_json::to_string(&summary).unwrap();
    let at = |k: &str| text.find(&format!("\"{k}\":")).unwrap();
    assert!(
        at("study") < at("verdict") && at("verdicts") < at("samples"),
        "{text}"
    );
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(json["verdict"], "fail");
    assert_eq!(json["verdicts"][1]["samples_to_decide"], 36);
}

// A run of tuned gains printed "dt·λ_fast = 1.24 > 1: not converged" while its own
// self-check said "converged", and the report had only the self-check.
#[test]
fn the_step_bound_and_the_self_check_give_one_verdict_in_the_report() {
    let src = r#"
name = "step-bound"
description = "gains whose step bound warns"
[sim]
horizon = 0.3
dt = 1e-4
[controller]
kind = "afsmc"
A = [300.0, 300.0]
[monte_carlo]
samples = 4
seed = 1
"#;
    let (study, _run, mut summary) = run(src);
    let bound = match study.step_check(&study.controllers[0], &study.model) {
        crate::sim::stability::StepCheck::Warn(m) => m,
        other => panic!("expected a step-bound warning: {other:?}"),
    };
    assert!(
        bound.contains("dt·λ_fast = 1.54") && !bound.contains("not converged"),
        "{bound}"
    );
    // Without the self-check, the bound alone.
    let w = trust_warnings(&study, &summary);
    assert!(
        w.iter()
            .any(|l| l.starts_with("Step bound for afsmc: sim.dt: dt·λ_fast = 1.54")),
        "{w:?}"
    );
    // With it, the measured verdict with the bound beside it, once.
    let sc = crate::mc::step_check::self_check(&study, 2).unwrap();
    assert!(sc.converged, "{sc:?}");
    summary.step_check = Some(sc);
    let w = trust_warnings(&study, &summary);
    let lines: Vec<&String> = w.iter().filter(|l| l.contains("λ_fast")).collect();
    assert_eq!(lines.len(), 1, "{w:?}");
    assert!(
        lines[0].starts_with("Step size for afsmc: converged, as measured by the self-check")
            && lines[0].contains("dt·λ_fast = 1.54"),
        "{}",
        lines[0]
    );
    // A self-check that failed: NOT converged, as the bound predicted.
    let mut failed = summary.step_check.clone().unwrap();
    for r in &mut failed.rows {
        r.rel = 0.05;
    }
    summary.step_check = Some(failed);
    let w = trust_warnings(&study, &summary);
    assert!(
        w.iter()
            .any(|l| l.starts_with("Step size for afsmc: NOT converged")
                && l.contains("5.0e-2")
                && l.contains("as the step bound predicted")),
        "{w:?}"
    );
}
