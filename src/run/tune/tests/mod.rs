//! End-to-end tests of the search on small synthetic cases (short horizons, few plants).

use super::*;
use crate::report::tune as report;
use crate::sim::cpu::{CpuBackend, Precision};
use crate::sim::stability::fast_mode;
use crate::sim::{Batch, Metrics, SimError};
use crate::tune::search::STEP_LIMIT;
use std::sync::Mutex;

/// A CPU backend that keeps a copy of every batch it runs.
struct Recorder {
    inner: CpuBackend,
    batches: Mutex<Vec<Batch>>,
}

impl Recorder {
    fn new() -> Self {
        Recorder {
            inner: CpuBackend::new(Precision::F64),
            batches: Mutex::new(vec![]),
        }
    }
}

impl Backend for Recorder {
    fn name(&self) -> String {
        "recorder".into()
    }
    fn run(
        &self,
        batch: &Batch,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Vec<Metrics>, SimError> {
        self.batches.lock().unwrap().push(batch.clone());
        self.inner.run(batch, progress)
    }
}

fn study(tune: &str) -> TuneStudy {
    let src = format!(
        r#"
name = "synthetic"
[sim]
horizon = 0.3
dt = 1e-4
[plant]
m1 = {{ pct = 20 }}
m2 = {{ pct = 20 }}
I1 = {{ pct = 20 }}
I2 = {{ pct = 20 }}
dist_amp1 = {{ uniform = [0.5, 2.0] }}
dist_amp2 = {{ uniform = [0.5, 2.0] }}
dist_phase1 = {{ uniform = [0.0, 1.0] }}
dist_phase2 = {{ uniform = [0.0, 1.0] }}
[controller]
kind = "afsmc"
[monte_carlo]
samples = 4
seed = 11
[[spec]]
metric = "task.pos.max"
max = 5e-4
[tune]
validation_seed = 12
validation_samples = 6
{tune}
"#
    );
    TuneStudy::from_toml(&src).unwrap_or_else(|e| panic!("{e}"))
}

fn quiet(_: &str) {}

fn a_of(c: &Candidate) -> f64 {
    c.gains.a[0]
}

const A_ONLY: &str = r#"
rounds = 2
candidates = 12
refine_candidates = 6
keep = 0.25
objective = { metric = "task.pos.max", statistic = "max" }
[tune.space]
A = { min = 20, max = 200 }
"#;

fn temp_out(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("afsmc-tune-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn finds_the_top_of_the_a_range_and_writes_a_runnable_study() {
    let st = study(A_ONLY);
    let backend = Recorder::new();
    let out = temp_out("a-only");
    // Every figure it writes, every axis: three labelled ticks, titles and labels that fit.
    let (r, ticks) =
        crate::render::plot::tick_record(|| tune(&st, &backend, &out, &|_, _| {}, &quiet).unwrap());
    assert_eq!(ticks.len(), 2 * 2, "two panels, rendered to svg and png");
    let problems = crate::render::plot::tick_problems(&ticks);
    assert!(problems.is_empty(), "{problems:#?}");
    // The tracking axis is in mm, like the tables: its label says so and its ticks are of the
    // size of the evaluated tracking values × 10³.
    let top = r
        .candidates
        .iter()
        .filter_map(|c| c.eval.as_ref().map(|e| e.tracking))
        .fold(0.0, f64::max);
    for t in &ticks {
        let label = t.texts.iter().find(|f| f.what == "x label").unwrap();
        assert_eq!(label.text, "tracking: max(task.pos.max), mm");
        let hi =
            t.x.iter()
                .map(|v| v.parse::<f64>().unwrap())
                .fold(0.0, f64::max);
        assert!(
            hi > 0.3e3 * top && hi < 3e3 * top,
            "x ticks {:?} for {top} m",
            t.x
        );
    }
    // Tracking error falls with A on this horizon: the winner is in the top 20 % of [20, 200]
    // (the whole range is within the step limit on these plants).
    let w = r.winner();
    assert!(a_of(w) >= 20.0 + 0.8 * 180.0, "winner A = {}", a_of(w));
    // The objective really is monotone over the evaluated candidates (sanity of the premise).
    let mut pts: Vec<(f64, f64)> = r
        .candidates
        .iter()
        .filter_map(|c| c.eval.as_ref().map(|e| (a_of(c), e.objective)))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(pts.first().unwrap().1 > pts.last().unwrap().1);
    assert_eq!(r.candidates.len(), 18);
    assert_eq!(r.rounds.len(), 2);
    // Round 2 was drawn in a box that shrank towards the top of the range.
    assert!(
        r.rounds[1].box_lo[0] > 0.3,
        "round-2 box {:?}",
        r.rounds[1].box_lo
    );

    // A winner within 2 % of a search bound is warned about, naming the bound.
    let near_top = (200.0 - a_of(w)) / 180.0 <= crate::tune::spec::EDGE;
    let warned = r
        .validation
        .warnings
        .iter()
        .any(|x| x.contains("search bound max = 200") && x.contains("tune.space.A"));
    assert_eq!(
        near_top,
        warned,
        "A = {}: {:?}",
        a_of(w),
        r.validation.warnings
    );

    // tuned.toml: the base study with the winner's gains, no [tune]; it parses.
    assert!(r.winner_feasible && !out.join("best-infeasible.toml").exists());
    let text = std::fs::read_to_string(out.join("tuned.toml")).unwrap();
    assert!(!text.lines().any(|l| l.trim_start().starts_with("[tune")));
    let tuned = crate::study::Study::from_toml(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(tuned.controllers[0].gains, w.gains);
    assert_eq!(tuned.samples, st.study.samples);
    assert_eq!(tuned.seed, st.study.seed);
    assert_eq!(tuned.dists, st.study.dists);
    // The reports and the summary.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("Ranked candidates")
            && md.contains("Validation on 6 held-out plants (seed 12)")
    );
    assert!(md.contains("excluded before running by the step bound"));
    // The objective in the run report's units (task.pos.max in mm), the p-value as the run
    // report writes it (4 decimals or "< 0.0001"), never "p = 0.000e0".
    let d = r.validation.difference.as_ref().unwrap();
    let p_text = crate::report::format::pval(d.p_value);
    assert!(
        md.contains(&format!("p = {p_text}")) || md.contains(&format!("p {p_text}")),
        "{p_text}"
    );
    // The provenance section is excluded: its git commit can read `…e-dirty`.
    let body = md.split("Provenance").next().unwrap_or(&md);
    assert!(
        !body.contains("p = 0.000e0") && !body.contains("e-"),
        "SI exponent left in the report"
    );
    let tuned_obj = report::crit_val(&st.tune.objective, r.validation.tuned.objective);
    assert!(tuned_obj.ends_with(" mm"), "{tuned_obj}");
    assert!(md.contains(&tuned_obj), "{tuned_obj}");
    assert!(
        r.validation.verdict.contains(" mm"),
        "{}",
        r.validation.verdict
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("</html>"));
    assert!(!html.contains("<img"), "self-contained");
    // The check every command's report gets (report::doc::check): both files from one
    // document, every table cell in the html, the figure inline, no external reference.
    let c = crate::render::doc::check::report_problems(&md, &html);
    assert!(c.problems.is_empty(), "{:#?}", c.problems);
    assert!(c.cells > 50, "only {} cells checked", c.cells);
    assert_eq!(c.figures, 1);
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(js["schema"], TUNE_SCHEMA);
    assert_eq!(js["provenance"]["afsmc_version"], env!("CARGO_PKG_VERSION"));
    assert!(md.contains("Provenance") && md.contains("command line"));
    assert_eq!(js["winner"], r.winner as u64);
    assert!(out.join("figures/pareto.svg").exists() && out.join("candidates.csv").exists());
    // Validation: the paired difference and the failure intervals are there.
    assert!(r.validation.difference.is_some());
    assert_eq!(r.validation.tuned.failures.len(), 2); // diverged + the [[spec]]
    assert!(r.validation.tuned.failures[1].probability.is_some());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn out_is_checked_before_any_work_and_replaced_as_one_set() {
    let st = study(A_ONLY);
    let backend = Recorder::new();
    let d = temp_out("outdir");
    std::fs::create_dir_all(&d).unwrap();
    // A file, and a folder of someone else's files: refused before a single batch runs.
    let file = d.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let foreign = d.join("thesis");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("thesis.tex"), "x").unwrap();
    for (out, want) in [(&file, "is a file"), (&foreign, "not an afsmc output")] {
        let e = format!(
            "{:#}",
            tune(&st, &backend, out, &|_, _| {}, &quiet).unwrap_err()
        );
        assert!(e.starts_with("--out:") && e.contains(want), "{e}");
    }
    assert!(
        backend.batches.lock().unwrap().is_empty(),
        "work before the check"
    );
    assert!(foreign.join("thesis.tex").is_file());
    // An older tune folder with a file this run does not write: replaced as a whole.
    let out = d.join("tune");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("report.md"), "old").unwrap();
    std::fs::write(out.join("pareto.svg"), "old").unwrap();
    crate::run::outdir::stamp(&out).unwrap();
    tune(&st, &backend, &out, &|_, _| {}, &quiet).unwrap();
    assert!(!out.join("pareto.svg").exists(), "stale file kept");
    assert!(out.join("figures/pareto.svg").is_file() && out.join("tuned.toml").is_file());
    let mut left: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(
        left,
        [".tune.lock", "a-file", "thesis", "tune"],
        "a staging folder left behind"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn candidates_share_the_plants_and_validation_uses_fresh_ones() {
    let st = study(A_ONLY);
    let backend = Recorder::new();
    let out = temp_out("crn");
    let r = tune(&st, &backend, &out, &|_, _| {}, &quiet).unwrap();
    let batches = backend.batches.lock().unwrap();
    assert_eq!(
        batches.len(),
        3,
        "two rounds and the validation, one batch each"
    );
    let p = st.study.samples;
    let search_plants = &r.search_plants;
    assert_eq!(search_plants.len(), p);
    for (bi, b) in batches[..2].iter().enumerate() {
        assert_eq!(
            b.controllers.len(),
            b.plants.len(),
            "one controller per entry"
        );
        let n_c = b.plants.len() / p;
        assert_eq!(n_c, r.rounds[bi].evaluated);
        for c in 0..n_c {
            for (i, plant) in search_plants.iter().enumerate() {
                // Common random numbers: every candidate block holds the same plants in order.
                assert_eq!(
                    &b.plants[c * p + i],
                    plant,
                    "round {} block {c} plant {i}",
                    bi + 1
                );
                assert_eq!(b.controllers[c * p + i].gains, b.controllers[c * p].gains);
            }
        }
    }
    // The candidates of a round differ from each other.
    assert_ne!(
        batches[0].controllers[0].gains,
        batches[0].controllers[p].gains
    );
    // Validation: winner and base on the fresh plants, none of which is a search plant.
    let v = &batches[2];
    let vp = st.tune.validation_samples;
    assert_eq!(v.plants.len(), 2 * vp);
    assert_eq!(&v.plants[..vp], &r.validation_plants[..]);
    assert_eq!(&v.plants[vp..], &r.validation_plants[..]);
    assert_eq!(v.controllers[0].gains, r.winner().gains);
    assert_eq!(v.controllers[vp].gains, st.study.controllers[0].gains);
    for vpl in &r.validation_plants {
        assert!(
            search_plants.iter().all(|s| s != vpl),
            "a validation plant was a search plant"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

const LAMBDA_ONLY: &str = r#"
rounds = 2
candidates = 12
refine_candidates = 6
keep = 0.25
objective = { metric = "task.pos.max", statistic = "max" }
[tune.space]
lambda = { min = 2, max = 60 }
"#;

fn lambda_of(c: &Candidate) -> f64 {
    c.gains.lambda[0]
}

#[test]
fn a_tight_tv_limit_removes_the_high_gain_candidates() {
    // Pilot: tracking improves and chattering (tv) grows with Λ on these plants.
    let pilot = study(LAMBDA_ONLY);
    let backend = CpuBackend::new(Precision::F64);
    let plants = plants_of(&pilot.study, pilot.study.samples, pilot.study.seed).unwrap();
    let (cands, _) = search(&pilot, &plants, &backend, &|_, _| {}, &quiet).unwrap();
    let mut tv: Vec<(f64, f64)> = cands
        .iter()
        .filter(|c| c.round == 1)
        .map(|c| (lambda_of(c), c.eval.as_ref().unwrap().chattering))
        .collect();
    tv.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(tv.last().unwrap().1 > tv[0].1, "tv grows with Λ: {tv:?}");
    let unconstrained = &cands[search::rank_order(&cands)[0]];
    // Constraint: max(tv) at most the median candidate's (the objective's statistic is max,
    // so `chattering` is max(tv) too).
    let mut sorted: Vec<f64> = tv.iter().map(|x| x.1).collect();
    sorted.sort_by(f64::total_cmp);
    let limit = sorted[sorted.len() / 2];
    let constrained = study(&LAMBDA_ONLY.replace(
        "[tune.space]",
        &format!("[[tune.constraint]]\nmetric = \"tv\"\nstatistic = \"max\"\nmax = {limit:e}\n[tune.space]"),
    ));
    let (cands, _) = search(&constrained, &plants, &backend, &|_, _| {}, &quiet).unwrap();
    let r1: Vec<&Candidate> = cands.iter().filter(|c| c.round == 1).collect();
    let feasible: Vec<f64> = r1
        .iter()
        .filter(|c| c.feasible())
        .map(|c| lambda_of(c))
        .collect();
    let infeasible: Vec<f64> = r1
        .iter()
        .filter(|c| !c.feasible())
        .map(|c| lambda_of(c))
        .collect();
    assert!(!feasible.is_empty() && !infeasible.is_empty());
    let fmax = feasible.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let imin = infeasible.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        imin > fmax,
        "the limit cuts off the high-Λ end: feasible {feasible:?} infeasible {infeasible:?}"
    );
    // The winner meets the limit, and has a lower Λ than the unconstrained winner.
    let order = search::rank_order(&cands);
    let w = &cands[order[0]];
    assert!(w.feasible());
    assert!(w.eval.as_ref().unwrap().constraint_values[0] <= limit);
    assert!(lambda_of(w) < lambda_of(unconstrained));
    // Every infeasible candidate ranks after every feasible one.
    let first_infeasible = order.iter().position(|&i| !cands[i].feasible()).unwrap();
    assert!(order[first_infeasible..]
        .iter()
        .all(|&i| !cands[i].feasible()));
}

#[test]
fn candidates_beyond_the_step_bound_are_excluded_counted_and_never_run() {
    let st = study(
        r#"
rounds = 1
candidates = 16
objective = { metric = "task.pos.max", statistic = "p95" }
[tune.space]
A = { min = 20, max = 20000, scale = "log" }
"#,
    );
    let backend = Recorder::new();
    let out = temp_out("step");
    let r = tune(&st, &backend, &out, &|_, _| {}, &quiet).unwrap();
    let worst = search::worst_arm(&st.study, &r.search_plants);
    let expected = r
        .candidates
        .iter()
        .filter(|c| {
            st.study.sim.dt * fast_mode(st.study.controllers[0].kind, &c.gains, &worst).rate
                > STEP_LIMIT
        })
        .count();
    assert!(expected > 0 && expected < 16, "{expected}");
    assert_eq!(r.step_excluded, expected);
    assert_eq!(r.rounds[0].step_excluded, expected);
    assert_eq!(r.evaluated, 16 - expected);
    for c in &r.candidates {
        assert_eq!(c.step_excluded, c.step_h > STEP_LIMIT);
        assert_eq!(c.eval.is_none(), c.step_excluded);
    }
    // No excluded gain set reached the backend.
    let batches = backend.batches.lock().unwrap();
    for ctl in &batches[0].controllers {
        let h = st.study.sim.dt * fast_mode(st.study.controllers[0].kind, &ctl.gains, &worst).rate;
        assert!(h <= STEP_LIMIT);
    }
    assert_eq!(batches[0].plants.len(), (16 - expected) * st.study.samples);
    // Excluded candidates rank last, and the report counts them.
    let tail = &r.ranking[r.evaluated..];
    assert!(tail.iter().all(|&i| r.candidates[i].step_excluded));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains(&format!(
            "{expected} excluded before running by the step bound"
        )),
        "{md}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn no_feasible_candidate_writes_best_infeasible_not_tuned() {
    // A chattering bound no gain can meet.
    let st = study(&format!(
        "{A_ONLY}[[tune.constraint]]\nmetric = \"tv\"\nstatistic = \"p95\"\nmax = 1e-9\n"
    ));
    let out = temp_out("infeasible");
    let r = tune(
        &st,
        &CpuBackend::new(Precision::F32),
        &out,
        &|_, _| {},
        &quiet,
    )
    .unwrap();
    assert!(!r.winner_feasible);
    assert_eq!(r.study_file(), "best-infeasible.toml");
    assert!(out.join("best-infeasible.toml").is_file());
    assert!(!out.join("tuned.toml").exists());
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("No candidate met every constraint"), "{md}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn an_edge_warning_names_the_dimension_and_the_bound() {
    let st = study(A_ONLY);
    let sp = &st.tune.space;
    assert!(sp.edge_warnings(&[100.0]).is_empty());
    let lo = sp.edge_warnings(&[21.0]);
    assert!(
        lo.len() == 1 && lo[0].contains("min = 20") && lo[0].contains("tune.space.A"),
        "{lo:?}"
    );
    let hi = sp.edge_warnings(&[199.0]);
    assert!(hi.len() == 1 && hi[0].contains("max = 200"), "{hi:?}");
    // 2 % of the range on its own scale: 196.4 is the edge of [20, 200].
    assert!(sp.edge_warnings(&[196.0]).is_empty());
}

#[test]
fn an_edge_warning_skips_a_setting_the_chosen_estimate_does_not_read() {
    let st = TuneStudy::from_toml(&format!(
        "{}velocity = [\"difference\", \"observer\"]\nvel_cutoff = {{ min = 20, max = 2000 }}\nvel_bandwidth = {{ min = 40, max = 600 }}\n",
        short_digital_tune(4)
    ))
    .unwrap_or_else(|e| panic!("{e}"));
    let sp = &st.tune.space;
    let names: Vec<&str> = sp.dims.iter().map(|d| d.name).collect();
    assert_eq!(names, ["A", "velocity", "vel_cutoff", "vel_bandwidth"]);
    // Both settings at their upper edge: only the chosen estimate's is worth a warning.
    let difference = sp.edge_warnings(&[100.0, 0.0, 1990.0, 599.0]);
    assert!(
        difference.len() == 1 && difference[0].contains("tune.space.vel_cutoff"),
        "{difference:?}"
    );
    let observer = sp.edge_warnings(&[100.0, 1.0, 1990.0, 599.0]);
    assert!(
        observer.len() == 1 && observer[0].contains("tune.space.vel_bandwidth"),
        "{observer:?}"
    );
}

/// digital.toml's plants and sensors cut to a 50 ms tune of `candidates` candidates on 2
/// samples, objective p95 tv, `A` searched; the caller appends more `[tune.space]` lines.
fn short_digital_tune(candidates: usize) -> String {
    let src = include_str!("../../../../studies/digital.toml");
    let cut = src.find("[[compare]]").unwrap();
    let mc = src.find("[monte_carlo]").unwrap();
    format!(
        "{}{}\n[tune]\nrounds = 1\ncandidates = {candidates}\nvalidation_samples = 2\nobjective = {{ metric = \"tv\", statistic = \"p95\" }}\n[tune.space]\nA = {{ min = 20, max = 150 }}\n",
        &src[..cut],
        &src[mc..src.find("[[spec]]").unwrap()]
    )
    .replace("horizon = 2.0 ", "horizon = 0.05 ")
    .replace("samples = 200", "samples = 2")
    .replace("noise_replicates = 8", "noise_replicates = 1")
}

// The as-built searches: sensors, estimators, CMA-ES, the control rate.
mod as_built;
