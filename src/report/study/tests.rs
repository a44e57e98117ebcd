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
