//! `afsmc simulate`: the batched model at the caller's parameter rows. The study's own rows,
//! taken from a run's samples.csv, give that run's samples.csv byte for byte; a table that
//! does not fit the study is one line naming where.

use std::path::{Path, PathBuf};

mod common;
use common::afsmc;

fn tmp(name: &str) -> std::path::PathBuf {
    common::tmp("simulate", name)
}

/// `afsmc simulate STUDY --backend cpu --params PARAMS [--out OUT]`.
fn simulate(study: &Path, params: &Path, out: Option<&Path>) -> std::process::Output {
    let mut c = afsmc();
    c.arg("simulate")
        .arg(study)
        .args(["--backend", "cpu", "--params"]);
    c.arg(params);
    if let Some(o) = out {
        c.arg("--out").arg(o);
    }
    c.output().unwrap()
}

/// studies/digital.toml (sampled control, noisy quantized sensors, eight noise replicates)
/// with 12 samples over 0.1 s.
fn study_file(dir: &Path) -> PathBuf {
    let src = include_str!("../studies/digital.toml")
        .replace("horizon = 2.0", "horizon = 0.1")
        .replace("samples = 200", "samples = 12");
    let p = dir.join("small.toml");
    std::fs::write(&p, src).unwrap();
    p
}

/// The columns `names` of samples.csv's replicate-0 rows of its first controller, as a
/// parameter table.
fn params_of(samples: &str, names: &[&str]) -> String {
    let mut lines = samples.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (c0, rep) = (col("controller"), col("replicate"));
    let idx: Vec<usize> = names.iter().map(|n| col(n)).collect();
    let mut first = None;
    let mut out = names.join(",") + "\n";
    for l in lines {
        let cells: Vec<&str> = l.split(',').collect();
        if *first.get_or_insert(cells[c0].to_string()) != cells[c0] || cells[rep] != "0" {
            continue;
        }
        let row: Vec<&str> = idx.iter().map(|&j| cells[j]).collect();
        out += &(row.join(",") + "\n");
    }
    out
}

/// The names of the parameters `s` varies.
fn varying_names(s: &afsmc::study::Study) -> Vec<&'static str> {
    s.varying()
        .iter()
        .map(|&j| afsmc::study::PARAMS[j].0)
        .collect()
}

#[test]
fn the_studys_own_rows_give_its_samples_byte_for_byte() {
    let d = tmp("same");
    let study = study_file(&d);
    let out = d.join("run");
    let o = afsmc()
        .args([
            "run",
            study.to_str().unwrap(),
            "--backend",
            "cpu",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    // Every parameter, in another order than samples.csv's.
    let mut names: Vec<&str> = afsmc::study::PARAMS.iter().map(|p| p.0).collect();
    names.reverse();
    // And only the varying ones (the rest keep the study's fixed values).
    let s = afsmc::study::Study::from_file(&study).unwrap();
    let varying = varying_names(&s);
    assert!(varying.len() >= 5 && varying.len() < names.len());
    for (label, cols) in [("all", names), ("varying", varying)] {
        let p = d.join(format!("{label}.csv"));
        std::fs::write(&p, params_of(&want, &cols)).unwrap();
        let m = d.join(format!("{label}-metrics.csv"));
        let o = simulate(&study, &p, Some(&m));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(err.contains("12 rows × 2 controllers"), "{err}");
        let got = std::fs::read_to_string(&m).unwrap();
        assert!(
            got == want,
            "simulate ({label} columns) differs from run's samples.csv"
        );
    }
    // Standard output when no --out is given.
    let o = simulate(&study, &d.join("all.csv"), None);
    assert!(o.status.success());
    assert!(String::from_utf8(o.stdout).unwrap() == want);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_table_that_does_not_fit_is_one_line() {
    let d = tmp("bad");
    let study = study_file(&d);
    let s = afsmc::study::Study::from_file(&study).unwrap();
    let varying = varying_names(&s);
    let nominal: Vec<String> = s
        .varying()
        .iter()
        .map(|&j| {
            let (lo, hi) = s.dists[j].support();
            let m = s.dists[j].mean();
            if m.is_finite() { m } else { (lo + hi) / 2.0 }.to_string()
        })
        .collect();
    let head = varying.join(",");
    let good = nominal.join(",");
    let m1 = varying.iter().position(|n| *n == "m1").expect("m1 varies");
    let mut negative = nominal.clone();
    negative[m1] = "-1".into();
    let mut word = nominal.clone();
    word[m1] = "heavy".into();
    let missing = format!("the study varies `{}`", varying[0]);
    let cases: Vec<(String, &str)> = vec![
        (String::new(), "the table is empty"),
        (format!("{head}\n"), "a header but no rows"),
        (
            format!("{head},mass\n{good},1\n"),
            "line 1: `mass` is not a parameter",
        ),
        (
            format!("{head},m1\n{good},1\n"),
            "line 1: `m1` is given twice",
        ),
        (
            format!("{}\n{}\n", varying[1..].join(","), nominal[1..].join(",")),
            &missing,
        ),
        (format!("{head}\n{good}\n{good},3\n"), "line 3: "),
        (
            format!("{head}\n{}\n", word.join(",")),
            "line 2: m1: `heavy` is not a number",
        ),
        (
            format!("{head}\n{good}\n{}\n", negative.join(",")),
            "sample 1.m1: must be",
        ),
    ];
    for (table, want) in &cases {
        let p = d.join("params.csv");
        std::fs::write(&p, table).unwrap();
        let out = d.join("m.csv");
        let o = simulate(&study, &p, Some(&out));
        let err = String::from_utf8_lossy(&o.stderr);
        let lines: Vec<&str> = err.lines().filter(|l| !l.contains("warning")).collect();
        assert_eq!(o.status.code(), Some(1), "{table:?}: {err}");
        assert_eq!(lines.len(), 1, "{table:?}: {err}");
        assert!(lines[0].starts_with("afsmc: "), "{err}");
        assert!(lines[0].contains(want), "{table:?}: {err} (wanted {want})");
        assert!(!out.exists(), "{table:?}: an output was written");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The typed table (`results::table`, what the Python module hands to numpy) is samples.csv
/// cell for cell, but for what a typed table writes as missing: samples.csv's 1e30 ("never")
/// load times. On a sampled, noisy two-controller study and on a Saltelli design (its
/// `matrix` and `base` columns).
#[test]
fn typed_columns_are_samples_csv() {
    use afsmc::results::table::{sample_columns, to_csv};
    use afsmc::sim::cpu::{CpuBackend, Precision};
    let digital = include_str!("../studies/digital.toml")
        .replace("horizon = 2.0", "horizon = 0.02")
        .replace("samples = 200", "samples = 6");
    let sobol = include_str!("../studies/sensitivity.toml")
        .replace("horizon = 10.0", "horizon = 0.02")
        .replace("base = 1024", "base = 4");
    for text in [digital, sobol] {
        let study = afsmc::study::Study::from_toml(&text).unwrap();
        let n = match &study.sensitivity {
            Some(sp) => sp.design_size(&study.dists),
            None => study.samples,
        };
        let be = CpuBackend::new(Precision::simd());
        let run = afsmc::mc::run_study(&study, n, &be, &|_, _| {}).unwrap();
        let csv = afsmc::results::samples::samples_csv(&study, &run);
        let cols = sample_columns(&study, &run, 0).unwrap();
        assert_eq!(cols.len(), csv.lines().next().unwrap().split(',').count());
        let never: Vec<usize> = cols
            .iter()
            .enumerate()
            .filter(|(_, c)| ["step_time", "pick_time", "drop_time"].contains(&c.name.as_str()))
            .map(|(j, _)| j)
            .collect();
        assert_eq!(never.len(), 3);
        let mut blanked = 0;
        let expected: String = csv
            .lines()
            .map(|l| {
                let mut cells: Vec<&str> = l.split(',').collect();
                for &j in &never {
                    if cells[j] == "1e30" {
                        cells[j] = "";
                        blanked += 1;
                    }
                }
                cells.join(",") + "\n"
            })
            .collect();
        assert!(blanked > 0, "the studies' load times are never");
        assert_eq!(to_csv(&cols), expected);
    }
}
