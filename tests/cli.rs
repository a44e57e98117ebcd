//! The binary: the main job end to end, bad input as one line and exit code 1, and an
//! interrupted run that leaves complete files or none.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

mod common;
use common::afsmc;

fn tmp(name: &str) -> std::path::PathBuf {
    common::tmp("cli", name)
}

/// A small study file (paper-mc at `horizon` s).
fn study_file(dir: &Path, samples: usize, horizon: f64) -> std::path::PathBuf {
    let src = include_str!("../studies/paper-mc.toml")
        .replace("horizon = 10.0", &format!("horizon = {horizon:?}"))
        .replace("samples = 1000", &format!("samples = {samples}"));
    let p = dir.join("small.toml");
    std::fs::write(&p, src).unwrap();
    p
}

#[test]
fn run_writes_every_output() {
    let d = tmp("run");
    let study = study_file(&d, 40, 0.3);
    let out = d.join("out");
    let o = afsmc()
        .args([
            "run",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--backend",
            "cpu",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "report.md",
        "report.html",
        "summary.json",
        "samples.csv",
        "study.resolved.toml",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(j["summary"]["samples"], 40);
    // Every run performs the step-size self-check and says so, with its tolerance.
    let sc = &j["summary"]["step_check"];
    assert_eq!(sc["samples"], 2, "{sc}");
    assert_eq!(sc["tolerance"], 1e-3);
    assert!(!sc["rows"].as_array().unwrap().is_empty());
    // --quiet silences progress, not the result: the summary is on stdout.
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("step-size self-check") && stdout.contains("report:"),
        "{stdout}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("samples.csv"))
            .unwrap()
            .lines()
            .count(),
        41
    );
    // The resolved study reruns to the same samples.
    let again = d.join("again");
    let o = afsmc()
        .args([
            "run",
            out.join("study.resolved.toml").to_str().unwrap(),
            "--out",
            again.to_str().unwrap(),
            "--backend",
            "cpu",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(out.join("samples.csv")).unwrap(),
        std::fs::read_to_string(again.join("samples.csv")).unwrap()
    );
}

#[test]
fn bad_input_is_one_line_and_exit_code_1() {
    let d = tmp("bad");
    let study = d.join("bad.toml");
    std::fs::write(
        &study,
        include_str!("../studies/paper-mc.toml")
            .replace("m1 = { pct = 20 }", "m1 = { pct = 20 }\nm9 = 1.0"),
    )
    .unwrap();
    let o = afsmc()
        .args(["run", study.to_str().unwrap(), "--backend", "cpu"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    let line = err
        .lines()
        .find(|l| l.starts_with("afsmc:"))
        .expect("an afsmc: line");
    assert!(
        line.contains("plant.m9") && line.contains("unknown key"),
        "{line}"
    );
    let o = afsmc()
        .args(["run", "/nonexistent/study.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot read"));
    let o = afsmc()
        .args(["run", "--samples", "0", "--backend", "cpu"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    // The study file's cap holds on the command line (it was bypassed), before any work.
    let o = afsmc()
        .args(["run", "--samples", "10000001", "--backend", "cpu"])
        .args(["--out", d.join("big").to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.lines().count() == 1 && err.contains("--samples: must be ≤ 10000000"),
        "{err}"
    );
    assert!(!d.join("big").exists());
    let o = afsmc()
        .args([
            "reproduce",
            "--out",
            d.join("r").to_str().unwrap(),
            "--control-rate",
            "3000",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--control-rate"));
    // `--out` that is a file: refused by reproduce and tune before any work, in one line.
    let file = d.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let tune_study = concat!(env!("CARGO_MANIFEST_DIR"), "/studies/tune-afsmc.toml");
    for args in [
        vec!["reproduce", "--out", file.to_str().unwrap()],
        vec![
            "tune",
            tune_study,
            "--out",
            file.to_str().unwrap(),
            "--backend",
            "cpu",
        ],
    ] {
        let o = afsmc().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.lines().count() == 1 && err.contains("--out:") && err.contains("is a file"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn an_interrupted_run_leaves_complete_files_or_none() {
    let d = tmp("kill");
    let study = study_file(&d, 500, 1.0);
    let run = |out: &Path| {
        afsmc()
            .args([
                "run",
                study.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--backend",
                "cpu",
                "--quiet",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    // A full run first, to know how long the simulation and the writing take.
    let t = Instant::now();
    assert!(run(&d.join("full")).wait().unwrap().success());
    let full = t.elapsed();
    // Then kill at fractions of that: during the simulation and while the outputs are written.
    // Whatever exists afterwards must be complete (summary.json parses, the csv has every row,
    // the html is closed).
    let mut interrupted = 0;
    for (i, f) in [0.2, 0.5, 0.7, 0.8, 0.85, 0.9, 0.93, 0.96, 0.98]
        .iter()
        .enumerate()
    {
        let out = d.join(format!("out{i}"));
        let mut child = run(&out);
        let t = Instant::now();
        let at = full.mul_f64(*f);
        while t.elapsed() < at {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        let _ = child.kill();
        let _ = child.wait();
        if out.join("summary.json").exists() {
            let s = std::fs::read_to_string(out.join("summary.json")).unwrap();
            serde_json::from_str::<serde_json::Value>(&s).expect("summary.json complete");
        }
        if out.join("samples.csv").exists() {
            assert_eq!(
                std::fs::read_to_string(out.join("samples.csv"))
                    .unwrap()
                    .lines()
                    .count(),
                501
            );
        }
        if out.join("report.html").exists() {
            assert!(std::fs::read_to_string(out.join("report.html"))
                .unwrap()
                .trim_end()
                .ends_with("</html>"));
        }
        let names: Vec<String> = std::fs::read_dir(&out)
            .map(|r| {
                r.flatten()
                    .map(|e| e.file_name().to_string_lossy().to_string())
                    .collect()
            })
            .unwrap_or_default();
        eprintln!("killed at {:.0} % of {full:?}: {names:?}", f * 100.0);
        if !out.join("report.html").exists() {
            interrupted += 1;
        }
    }
    // Some kill landed before the run finished (else the test proves nothing).
    assert!(interrupted > 0, "every run finished before it was killed");
}

#[test]
fn check_step_and_bench_report_numbers() {
    let d = tmp("check");
    let study = study_file(&d, 2, 0.3);
    let o = afsmc()
        .args(["check-step", study.to_str().unwrap(), "--samples", "2"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    let last = s.lines().last().unwrap();
    assert!(
        last.contains("largest relative change") && last.contains("converged"),
        "{s}"
    );
    // `devices --adapter` is accepted (it lists what the filter picks; no adapter is fine).
    let o = afsmc()
        .args(["devices", "--adapter", "llvmpipe"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // No subcommand option has an empty help text.
    for sub in ["run", "tune", "reproduce", "check-step", "devices", "bench"] {
        let o = afsmc().args([sub, "--help"]).output().unwrap();
        let help = String::from_utf8_lossy(&o.stdout);
        for l in help.lines() {
            let t = l.trim_start();
            // An option line with nothing after its name and value.
            if t.starts_with("--") || (t.starts_with('-') && t.len() > 1) {
                let words: Vec<&str> = t.split_whitespace().collect();
                let described = words
                    .iter()
                    .skip(1)
                    .any(|w| !w.starts_with('<') && !w.starts_with('['));
                assert!(described, "`{sub} --help`: no help for `{t}`");
            }
        }
    }
    // The old flag form still works; --samples 0 is an error, not a silent 1.
    let o = afsmc()
        .args([
            "check-step",
            "--study",
            study.to_str().unwrap(),
            "--samples",
            "1",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = afsmc()
        .args(["check-step", study.to_str().unwrap(), "--samples", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--samples"));
    let o = afsmc()
        .args([
            "bench",
            "--plants",
            "16",
            "--steps",
            "50",
            "--backends",
            "cpu-simd,cpu-f32",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let recs = j.as_array().unwrap();
    assert_eq!(recs.len(), 2);
    for r in recs {
        for k in [
            "backend",
            "adapter",
            "controller",
            "precision",
            "plants",
            "steps",
            "seconds",
            "plant_steps_per_s",
        ] {
            assert!(!r[k].is_null(), "{k} missing in {r}");
        }
        assert!(r["plant_steps_per_s"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn a_closed_stdout_ends_the_program_quietly() {
    // `afsmc bench --ops | head -0`: the reader is gone before the first line is written.
    // The program must end (by SIGPIPE, as Unix tools do), never panic in println!.
    let mut child = afsmc()
        .args(["bench", "--ops"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "stderr: {err}");
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        assert!(
            out.status.success() || out.status.signal() == Some(libc_sigpipe()),
            "status {:?}",
            out.status
        );
    }
}

/// SIGPIPE's number on Linux and the BSDs.
#[cfg(unix)]
fn libc_sigpipe() -> i32 {
    13
}

#[test]
fn tune_without_a_feasible_candidate_exits_3_and_says_so_under_quiet() {
    let d = tmp("infeasible");
    let study = d.join("t.toml");
    std::fs::write(
        &study,
        r#"
name = "infeasible"
[sim]
horizon = 0.05
dt = 1e-4
[plant]
m1 = { pct = 20 }
[controller]
kind = "afsmc"
[monte_carlo]
samples = 3
seed = 5
[tune]
rounds = 1
candidates = 4
validation_samples = 3
objective = { metric = "task.pos.max", statistic = "p95" }
[[tune.constraint]]
metric = "tv"
statistic = "p95"
max = 1e-9
[tune.space]
A = { min = 20, max = 200 }
"#,
    )
    .unwrap();
    let out = d.join("out");
    let o = afsmc()
        .args([
            "tune",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--backend", "cpu", "--quiet"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("no candidate meets every constraint") && err.contains("best-infeasible.toml"),
        "{err}"
    );
    assert!(out.join("best-infeasible.toml").is_file());
    assert!(!out.join("tuned.toml").exists());
    assert!(String::from_utf8_lossy(&o.stdout).is_empty());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn precision_f64_is_for_the_cpu_and_study_warnings_are_printed() {
    let d = tmp("precision");
    // f64 on the GPU: refused before any work, in one line.
    let out = d.join("gpu");
    let o = afsmc()
        .args(["run", "--precision", "f64", "--backend", "gpu", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        err.trim_end(),
        "afsmc: --precision f64: the GPU backend computes in f32; --precision applies to the cpu backend"
    );
    assert!(!out.exists());
    // With auto it runs on the CPU; a study warning (a low-pass at the Nyquist frequency)
    // is printed as a `warning:` line.
    let study = d.join("nyquist.toml");
    std::fs::write(
        &study,
        include_str!("../studies/digital.toml")
            .replace("horizon = 2.0", "horizon = 0.02")
            .replace("vel_cutoff = 500.0", "vel_cutoff = 5000.0")
            .replace("noise_replicates = 8", "noise_replicates = 1"),
    )
    .unwrap();
    let out = d.join("auto");
    let o = afsmc()
        .args([
            "run",
            study.to_str().unwrap(),
            "--precision",
            "f64",
            "--samples",
            "1",
        ])
        .args(["--step-check", "0", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.lines().any(|l| l.starts_with(
            "afsmc: warning: plant.vel_cutoff = 5000 Hz is at or above the Nyquist frequency 5000 Hz"
        )),
        "{err}"
    );
    assert!(
        err.contains("afsmc: --precision f64: running on the CPU"),
        "{err}"
    );
    // A tune study under `run`: use `afsmc tune`.
    let tune_study = concat!(env!("CARGO_MANIFEST_DIR"), "/studies/tune-afsmc.toml");
    let o = afsmc()
        .args(["run", tune_study, "--backend", "cpu", "--out"])
        .arg(d.join("tune"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.lines().count() == 1
            && err
                .contains("tune: [tune] is a tune study's section: run it with `afsmc tune FILE`"),
        "{err}"
    );
}
