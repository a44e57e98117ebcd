//! Sobol sensitivity on the plant: the `[sensitivity]` study table, its errors, the design
//! as run by the backend, indices against known answers (an input with no effect) and
//! against Spearman, and the files (samples.csv lets the indices be recomputed).

use afsmc::mc::{run_study, StudyRun};
use afsmc::results::summary::{summarize, StudySummary};
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::study::sampling_warning;
use afsmc::study::sobol::{design_index, Matrix};
use afsmc::study::Study;

const SHIPPED: &str = include_str!("../studies/sensitivity.toml");
const MC: &str = include_str!("../studies/paper-mc.toml");

/// Replace the first line starting with `key =` (after trimming) by `line`.
fn with_line(src: &str, key: &str, line: &str) -> String {
    let mut done = false;
    let out: Vec<String> = src
        .lines()
        .map(|l| {
            if !done && l.trim_start().starts_with(&format!("{key} ")) {
                done = true;
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(done, "no line {key}");
    out.join("\n")
}

fn short(src: &str, horizon: f64, base: usize) -> String {
    let s = with_line(src, "horizon", &format!("horizon = {horizon}"));
    with_line(&s, "base", &format!("base = {base}"))
}

fn run_src(src: &str, threads: usize) -> (Study, StudyRun, StudySummary) {
    run_with(src, threads, Precision::F64)
}

fn run_with(src: &str, threads: usize, precision: Precision) -> (Study, StudyRun, StudySummary) {
    let study = Study::from_toml(src).unwrap_or_else(|e| panic!("{e}"));
    let be = CpuBackend {
        precision,
        threads: Some(threads),
        isa: None,
    };
    let run = run_study(&study, study.samples, &be, &|_, _| {}).expect("run");
    let summary = summarize(&study, &run);
    (study, run, summary)
}

#[test]
fn shipped_study_is_the_saltelli_design_of_paper_mc() {
    let s = Study::from_toml(SHIPPED).unwrap();
    let mc = Study::from_toml(MC).unwrap();
    assert_eq!(s.dists, mc.dists, "same uncertainty as paper-mc");
    let sp = s.sensitivity.as_ref().expect("[sensitivity]");
    assert_eq!((sp.base, sp.resamples), (1024, 1000));
    assert_eq!(s.varying().len(), 10);
    assert_eq!(s.samples, 1024 * 12);
    assert_eq!(s.method.to_string(), "sobol");
    assert_eq!(sampling_warning(&s, s.samples), None);
    // Fewer rows (e.g. a --samples prefix for a check) are a prefix of the design.
    let all = s.sample_matrix(s.samples);
    assert_eq!(all.len(), s.samples);
    assert_eq!(s.sample_matrix(30)[..], all[..30]);
    let back = Study::from_toml(&s.resolved_toml()).unwrap_or_else(|e| panic!("echo: {e}"));
    assert_eq!(back.resolved_toml(), s.resolved_toml());
    assert_eq!(back.sensitivity, s.sensitivity);
    // A base count that is not a power of two is accepted with a warning that says why.
    let odd = Study::from_toml(&with_line(SHIPPED, "base", "base = 1000")).unwrap();
    let w = sampling_warning(&odd, odd.samples).expect("warning");
    assert!(
        w.starts_with("sensitivity.base = 1000 is not a power of two"),
        "{w}"
    );
    // monte_carlo.method = "sobol" on its own: a plain Sobol sample.
    let plain = Study::from_toml(&with_line(MC, "method", "method = \"sobol\"")).unwrap();
    assert!(plain.sensitivity.is_none());
    let w = sampling_warning(&plain, 1000).expect("warning");
    assert!(w.contains("monte_carlo.samples = 1000"), "{w}");
    assert_eq!(sampling_warning(&plain, 1024), None);
    assert_eq!(sampling_warning(&mc, 1000), None);
}

#[test]
fn sensitivity_table_errors_name_the_field() {
    let one_varying = {
        let mut s = String::new();
        for l in SHIPPED.lines() {
            let t = l.trim_start();
            let keep = !["m2 ", "I1 ", "I2 ", "dist_"]
                .iter()
                .any(|k| t.starts_with(k));
            if keep {
                s.push_str(l);
                s.push('\n');
            }
        }
        s
    };
    let cases: Vec<(String, &str, &str)> = vec![
        (
            with_line(SHIPPED, "base", "base = 0"),
            "sensitivity.base",
            "≥ 2",
        ),
        (
            with_line(SHIPPED, "base", "base = -4"),
            "sensitivity.base",
            "≥ 2",
        ),
        (
            with_line(SHIPPED, "base", ""),
            "sensitivity.base",
            "missing",
        ),
        (
            with_line(SHIPPED, "base", "base = 1000000"),
            "sensitivity.base",
            "exceeds",
        ),
        (
            with_line(SHIPPED, "method = \"sobol\"", "method = \"morris\""),
            "sensitivity.method",
            "unknown method 'morris'",
        ),
        (
            with_line(SHIPPED, "method = \"sobol\"", ""),
            "sensitivity.method",
            "missing",
        ),
        (
            with_line(SHIPPED, "resamples", "resamples = 100"),
            "sensitivity.resamples",
            "500..=",
        ),
        (
            with_line(SHIPPED, "resamples", "resample = 1000"),
            "resample",
            "unknown field",
        ),
        (
            with_line(SHIPPED, "seed", "samples = 1000\nseed = 1"),
            "monte_carlo.samples",
            "not used with [sensitivity]",
        ),
        (
            with_line(SHIPPED, "seed", "method = \"lhs\"\nseed = 1"),
            "monte_carlo.method",
            "Sobol points",
        ),
        (
            one_varying,
            "sensitivity",
            "at least two varying plant parameters (1 varies: m1)",
        ),
    ];
    for (src, field, needle) in cases {
        let e = Study::from_toml(&src)
            .map(|_| ())
            .expect_err(&format!("accepted ({field}, {needle})"));
        let msg = e.to_string();
        assert!(!msg.contains('\n'), "{msg}");
        assert!(msg.contains(field), "{msg} (want field {field})");
        assert!(msg.contains(needle), "{msg} (want {needle})");
    }
    // monte_carlo.method = "sobol" with [sensitivity] is allowed (it is what runs).
    assert!(Study::from_toml(&with_line(SHIPPED, "seed", "method = \"sobol\"\nseed = 1")).is_ok());
    // --samples other than the design size is refused by the run, naming the fix.
    let s = Study::from_toml(&short(SHIPPED, 0.01, 4)).unwrap();
    let e = run_study(&s, 10, &CpuBackend::new(Precision::F32), &|_, _| {}).unwrap_err();
    assert!(e.to_string().contains("N·(d + 2) = 48"), "{e}");
}

/// `dist_phase2` varies but `dist_amp2` is 0: the phase has no effect, so `f_AB = f_A`
/// exactly and its total index (and interval) is 0. The study's other inputs are `m2`
/// and `dist_amp1`, which matter.
#[test]
fn an_input_without_effect_has_zero_total_index() {
    let src = r#"
name = "unused"
[sim]
horizon = 0.5
dt = 1e-4
[plant]
m2 = { pct = 20 }
dist_amp1 = { uniform = [0.5, 2.0] }
dist_amp2 = 0.0
dist_phase2 = { uniform = [0.0, 1.0] }
[controller]
kind = "afsmc"
[monte_carlo]
seed = 5
[sensitivity]
method = "sobol"
base = 32
resamples = 500
"#;
    let (study, run, summary) = run_src(src, 2);
    assert_eq!(run.rows.len(), 32 * 5);
    let sb = summary.sobol.as_ref().expect("indices");
    assert_eq!(sb.parameters, ["m2", "dist_amp1", "dist_phase2"]);
    let cs = &sb.controllers[0];
    assert_eq!(cs.excluded, 0);
    assert_eq!(cs.metrics[0].metric, study.headline);
    for m in &cs.metrics {
        let ix = m.indices.as_ref().unwrap_or_else(|| panic!("{}", m.metric));
        let phase = &ix.indices[2];
        assert_eq!(phase.total, 0.0, "{}", m.metric);
        assert!(phase.total_ci.lo == 0.0 && phase.total_ci.hi == 0.0);
        assert_eq!(phase.first, 0.0, "{}", m.metric);
        // The inputs that act have clearly positive total indices.
        let active = ix.indices[0].total.max(ix.indices[1].total);
        assert!(active > 0.1, "{}: {ix:?}", m.metric);
    }
}

/// On the paper-mc uncertainty (short horizon), the parameter with the largest total index
/// on the headline metric is the one with the largest |Spearman ρ|; the design's rows are
/// what samples.csv says; the indices recomputed from samples.csv equal the summary's;
/// the numbers do not depend on the thread count.
#[test]
fn paper_mc_dominant_parameter_agrees_with_spearman_and_csv_recomputes() {
    let src = short(SHIPPED, 2.0, 64);
    let (study, run, summary) = run_with(&src, 2, Precision::simd());
    let h = study.headline.clone();
    let sb = summary.sobol.as_ref().unwrap();
    let ix = sb.controllers[0].metrics[0].indices.as_ref().unwrap();
    let top_st = (0..ix.indices.len())
        .max_by(|&a, &b| ix.indices[a].total.total_cmp(&ix.indices[b].total))
        .unwrap();
    let sens: Vec<_> = summary.controllers[0]
        .sensitivities
        .iter()
        .filter(|s| s.metric == h)
        .collect();
    let top_rho = sens
        .iter()
        .max_by(|a, b| {
            let k = |s: &&&afsmc::results::summary::Sensitivity| {
                s.correlation.as_ref().unwrap().rho.abs()
            };
            k(a).total_cmp(&k(b))
        })
        .unwrap();
    assert_eq!(sb.parameters[top_st], top_rho.parameter, "{ix:?}");
    assert!(ix.indices[top_st].total_ci.lo > 0.1);

    // samples.csv: the matrix and base columns, and the indices recomputed from it.
    let csv = afsmc::results::samples::samples_csv(&study, &run);
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|c| *c == name).unwrap();
    let (cm, cb, ch) = (col("matrix"), col("base"), col(&h));
    let d = sb.parameters.len();
    let n = sb.base;
    let mut fa = vec![f64::NAN; n];
    let mut fb = vec![f64::NAN; n];
    let mut fab = vec![vec![f64::NAN; n]; d];
    for (r, l) in lines.enumerate() {
        let cells: Vec<&str> = l.split(',').collect();
        let k: usize = cells[cb].parse().unwrap();
        let y: f64 = cells[ch].parse().unwrap();
        let mat = match cells[cm] {
            "A" => Matrix::A,
            "B" => Matrix::B,
            m => Matrix::AB(m.strip_prefix("AB_").unwrap().parse::<usize>().unwrap() - 1),
        };
        assert_eq!(design_index(mat, k, d), r);
        match mat {
            Matrix::A => fa[k] = y,
            Matrix::B => fb[k] = y,
            Matrix::AB(i) => fab[i][k] = y,
        }
    }
    let mean = fa.iter().chain(&fb).sum::<f64>() / (2 * n) as f64;
    let var = fa
        .iter()
        .chain(&fb)
        .map(|y| (y - mean).powi(2))
        .sum::<f64>()
        / (2 * n) as f64;
    for (i, fi) in fab.iter().enumerate() {
        let s = (0..n)
            .map(|k| (fb[k] - mean) * (fi[k] - fa[k]))
            .sum::<f64>()
            / n as f64
            / var;
        let st = (0..n).map(|k| (fa[k] - fi[k]).powi(2)).sum::<f64>() / (2 * n) as f64 / var;
        assert!(
            (s - ix.indices[i].first).abs() < 1e-9,
            "S_{i}: {s} vs {}",
            ix.indices[i].first
        );
        assert!(
            (st - ix.indices[i].total).abs() < 1e-9,
            "ST_{i}: {st} vs {}",
            ix.indices[i].total
        );
    }

    // One thread: the same design, the same indices.
    let (_, run1, summary1) = run_with(&src, 1, Precision::simd());
    assert_eq!(run1.rows, run.rows);
    let ix1 = summary1.sobol.as_ref().unwrap().controllers[0].metrics[0]
        .indices
        .as_ref()
        .unwrap();
    assert_eq!(ix1, ix);
}

#[test]
fn report_has_a_sobol_section_and_summary_json_the_indices() {
    let src = short(SHIPPED, 0.3, 16);
    let (study, run, summary) = run_src(&src, 2);
    let out = std::env::temp_dir().join(format!("afsmc-sobol-report-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    afsmc::run::study_out::write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("Variance-based sensitivity: Sobol indices"),
        "{md}"
    );
    assert!(md.contains("#### Sobol indices of `task.pos.max`"));
    assert!(md.contains("| rank (by Sₜᵢ) | parameter | Sᵢ | 95 % interval | Sₜᵢ | 95 % interval |"));
    assert!(md.contains("interaction share 1 − ΣSᵢ"));
    assert!(
        md.contains("Spearman rank correlation"),
        "beside the Spearman table"
    );
    for ext in ["png", "svg"] {
        assert!(out
            .join(format!("figures/c0-afsmc-sobol-0.{ext}"))
            .is_file());
    }
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let sb = &js["summary"]["sobol"];
    assert_eq!(sb["base"], 16);
    assert_eq!(sb["plants"], 16 * 12);
    assert_eq!(sb["parameters"].as_array().unwrap().len(), 10);
    let ix = &sb["controllers"][0]["metrics"][0]["indices"]["indices"][0];
    assert!(
        ix["first"].is_f64() && ix["total_ci"]["hi"].is_f64(),
        "{ix}"
    );
    let csv = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    assert!(csv.lines().next().unwrap().ends_with(",matrix,base"));
    assert!(csv.lines().nth(1).unwrap().ends_with(",A,0"));
    assert!(csv.lines().nth(12).unwrap().ends_with(",B,0"));
    let _ = std::fs::remove_dir_all(&out);
}

/// The CLI: a base count that is not a power of two runs with the warning; `--samples`
/// other than the design size fails with a one-line message naming the fix.
#[test]
fn cli_warns_for_a_base_that_is_not_a_power_of_two() {
    let dir = std::env::temp_dir().join(format!("afsmc-sobol-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("s.toml");
    std::fs::write(&file, short(SHIPPED, 0.05, 6)).unwrap();
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_afsmc"))
            .args([
                "run",
                file.to_str().unwrap(),
                "--backend",
                "cpu",
                "--quiet",
                "--out",
            ])
            .arg(dir.join("out"))
            .args(extra)
            .output()
            .unwrap()
    };
    let ok = run(&[]);
    let err = String::from_utf8_lossy(&ok.stderr);
    assert!(ok.status.success(), "{err}");
    assert!(
        err.contains("warning: sensitivity.base = 6 is not a power of two")
            && err.contains("use 4 or 8"),
        "{err}"
    );
    let md = std::fs::read_to_string(dir.join("out/report.md")).unwrap();
    assert!(md.contains("N = 6 base rows"), "{md}");
    let bad = run(&["--samples", "5"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(err.contains("N·(d + 2) = 72 plants (got 5)"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

// sensitivity.toml reported P(fail) and Spearman's ρ over all N·(d + 2) Saltelli rows, as if
// every A_B^(i) row, which repeats all but one parameter of its base row, were a further
// independent robot.
#[test]
fn specs_and_spearman_of_a_saltelli_design_count_only_rows_a_and_b() {
    let src = with_line(&short(SHIPPED, 0.3, 32), "max", "max = 1.2e-4");
    let (study, run, summary) = run_src(&src, 2);
    let d = study.varying().len();
    assert_eq!(run.samples(), 32 * (d + 2));
    let ab: Vec<usize> = (0..32)
        .flat_map(|k| [design_index(Matrix::A, k, d), design_index(Matrix::B, k, d)])
        .collect();
    let st = &summary.statistics;
    assert_eq!(
        (st.rows, st.samples, st.of),
        ("saltelli-a-b", 64, run.samples())
    );
    assert!(st.intervals.unwrap().starts_with("approximate"));
    let cs = &summary.controllers[0];
    let recs = &run.records[0];
    // Failures brute-forced over the A and B rows.
    let spec = &study.specs[0];
    let fails = |k: usize| recs[k].diverged || spec.fails(recs[k].get(&spec.metric));
    let ab_failures = ab.iter().filter(|&&k| fails(k)).count() as u64;
    let all_failures = (0..run.samples()).filter(|&k| fails(k)).count() as u64;
    let sp = &cs.specs[0];
    assert_eq!((sp.failures, sp.runs), (ab_failures, 64));
    assert!(
        ab_failures > 0 && ab_failures < 64,
        "{ab_failures}: a threshold that splits"
    );
    assert_ne!(all_failures * 64, ab_failures * run.samples() as u64);
    let p = sp.probability.as_ref().unwrap();
    let cp = afsmc::stats::clopper_pearson(ab_failures, 64, 0.95).unwrap();
    assert_eq!((p.k, p.n, p.lo, p.hi), (cp.k, cp.n, cp.lo, cp.hi));
    // Spearman's ρ of every non-phase parameter, over the same rows.
    let y: Vec<f64> = ab
        .iter()
        .map(|&k| recs[k].get("task.pos.max").unwrap())
        .collect();
    let mut checked = 0;
    for s in cs
        .sensitivities
        .iter()
        .filter(|s| s.metric == "task.pos.max")
    {
        if s.parameter.starts_with("dist_phase") {
            continue;
        }
        let j = afsmc::study::PARAMS
            .iter()
            .position(|q| q.0 == s.parameter)
            .unwrap();
        let x: Vec<f64> = ab.iter().map(|&k| run.rows[k][j]).collect();
        let rho = afsmc::stats::spearman(&x, &y).unwrap().rho;
        assert!(
            (s.correlation.as_ref().unwrap().rho - rho).abs() < 1e-12,
            "{}: {rho} vs {:?}",
            s.parameter,
            s.correlation
        );
        checked += 1;
    }
    assert!(checked >= 6, "{checked}");
    // The means' intervals: each base row's d + 2 rows are one cluster.
    let m = cs
        .metrics
        .iter()
        .find(|m| m.metric == "task.pos.max")
        .and_then(|m| m.summary.as_ref())
        .unwrap();
    let blocks: Vec<Vec<f64>> = (0..32)
        .map(|k| {
            (design_index(Matrix::A, k, d)..=design_index(Matrix::B, k, d))
                .map(|r| recs[r].get("task.pos.max").unwrap())
                .collect()
        })
        .collect();
    let clustered = afsmc::stats::replicates::clustered_mean_ci(&blocks).unwrap();
    assert_eq!(m.mean_ci95, Some(clustered));
    assert!(((clustered[0] + clustered[1]) / 2.0 - m.mean).abs() < 1e-12);
    // Wider than Student's t over every row as if independent.
    let all: Vec<f64> = (0..run.samples())
        .map(|k| recs[k].get("task.pos.max").unwrap())
        .collect();
    let naive = afsmc::stats::summarize(&all).unwrap().mean_ci95.unwrap();
    eprintln!(
        "task.pos.max mean's 95 % interval: clustered by base row {clustered:?}, naive {naive:?} ({:.2}× as wide)",
        (clustered[1] - clustered[0]) / (naive[1] - naive[0])
    );
    assert!(
        clustered[1] - clustered[0] > 1.5 * (naive[1] - naive[0]),
        "clustered {clustered:?}, naive {naive:?}"
    );
    // The report says which rows it counted.
    let out = std::env::temp_dir().join(format!("afsmc-sobol-ab-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    afsmc::run::study_out::write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains(&format!(
            "Counted over the 64 rows of matrices A and B of the Saltelli design, not all {} plants",
            run.samples()
        )),
        "{md}"
    );
    assert!(md.contains(&format!("| {ab_failures} / 64 |")), "{md}");
    let _ = std::fs::remove_dir_all(&out);
}

// A Clopper–Pearson interval on Latin hypercube rows was not flagged as approximate.
#[test]
fn intervals_on_a_latin_hypercube_are_labelled_approximate() {
    let base = with_line(MC, "horizon", "horizon = 0.2");
    let base = with_line(&base, "samples", "samples = 24");
    let (_, _, random) = run_src(&base, 2);
    assert_eq!(random.statistics.rows, "all");
    assert_eq!(random.statistics.samples, 24);
    assert_eq!(random.statistics.intervals, None);
    let lhs = with_line(&base, "method", "method = \"lhs\"");
    let (study, run, summary) = run_src(&lhs, 2);
    assert_eq!(summary.statistics.samples, 24);
    let note = summary.statistics.intervals.unwrap();
    assert!(
        note.contains("Latin hypercube") && note.contains("conservative"),
        "{note}"
    );
    let out = std::env::temp_dir().join(format!("afsmc-lhs-note-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    afsmc::run::study_out::write_all(&study, &run, &summary, &out, &|_| {}).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("95 % CI (Clopper–Pearson), approximate"),
        "{md}"
    );
    assert!(md.contains(&format!("The intervals are {note}.")));
    let _ = std::fs::remove_dir_all(&out);
}
