//! Shards, merge, resume and the output folder as one set, through the binary: merged
//! shards equal an unsharded run byte for byte; bad shard sets are refused with one line
//! naming the problem; a run killed between any two files leaves one run in its folder;
//! `--out` is checked before any work; `--resume` after a kill equals an uninterrupted run.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::afsmc;
use common::process::{finish, spawn_until};

fn tmp(name: &str) -> std::path::PathBuf {
    common::tmp("shards", name)
}

/// paper-mc at `horizon` s with `samples` samples; `lhs` switches the method; `compare`
/// adds a second controller.
fn study(dir: &Path, tag: &str, samples: usize, horizon: f64, lhs: bool, compare: bool) -> PathBuf {
    let mut src = include_str!("../studies/paper-mc.toml")
        .replace("horizon = 10.0", &format!("horizon = {horizon:?}"))
        .replace("samples = 1000", &format!("samples = {samples}"));
    if lhs {
        src = src.replace("method = \"random\"", "method = \"lhs\"");
    }
    if compare {
        src = src.replace(
            "[monte_carlo]",
            "[[compare]]\nname = \"afsmc\"\n[[compare]]\nname = \"smc-fixed K=5\"\nkind = \"smc-fixed\"\nK = [5.0, 5.0]\n\n[monte_carlo]",
        );
    }
    let p = dir.join(format!("{tag}.toml"));
    std::fs::write(&p, src).unwrap();
    p
}

fn ok(o: Output) -> Output {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn run(study: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut c = afsmc();
    c.args([
        "run",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .args(["--backend", "cpu", "--precision", "f32", "--quiet"])
    .args(extra);
    c.output().unwrap()
}

fn merge(dirs: &[PathBuf], out: &Path) -> Output {
    afsmc()
        .arg("merge")
        .args(dirs)
        .args(["--out", out.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap()
}

/// summary.json without the fields that say where and how long it ran.
fn summary_but_where(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let s = v["summary"].as_object_mut().unwrap();
    s.remove("seconds");
    s.remove("backend");
    // Provenance says when, where and by which command the file was written; the afsmc
    // version and commit must agree.
    let p = v["provenance"].as_object_mut().unwrap();
    p.remove("date_utc");
    p.remove("command_line");
    p.remove("backend");
    v
}

/// The one line starting `afsmc:` of a failed command (exactly one).
fn error_line(o: &Output) -> String {
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("afsmc:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(!lines[0].contains('\n'));
    lines[0].to_string()
}

#[test]
fn merged_shards_equal_the_unsharded_run_for_random_lhs_and_compare() {
    let d = tmp("equal");
    for (tag, lhs, compare, ns) in [
        ("random", false, false, &[1usize, 3, 7][..]),
        ("lhs", true, false, &[3][..]),
        ("compare", false, true, &[3][..]),
    ] {
        let s = study(&d, tag, 15, 0.05, lhs, compare);
        let full = d.join(format!("{tag}-full"));
        ok(run(&s, &full, &[]));
        for &n in ns {
            let mut dirs = Vec::new();
            for k in 0..n {
                let sd = d.join(format!("{tag}-{n}")).join(format!("shard-{k}"));
                ok(run(&s, &sd, &["--shard", &format!("{k}/{n}")]));
                let m: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(sd.join("shard.json")).unwrap())
                        .unwrap();
                assert_eq!(m["schema"], "afsmc.shard/1");
                assert_eq!(m["total_samples"], 15);
                assert_eq!(m["shard"], serde_json::json!([k, n]));
                dirs.push(sd);
            }
            // The command-line order does not matter.
            dirs.reverse();
            let merged = d.join(format!("{tag}-{n}-merged"));
            ok(merge(&dirs, &merged));
            assert_eq!(
                std::fs::read(full.join("samples.csv")).unwrap(),
                std::fs::read(merged.join("samples.csv")).unwrap(),
                "{tag}, {n} shards: samples.csv"
            );
            assert_eq!(
                summary_but_where(&full),
                summary_but_where(&merged),
                "{tag}, {n} shards: summary.json"
            );
            for f in ["report.md", "report.html", "study.resolved.toml"] {
                assert!(merged.join(f).is_file(), "{f}");
            }
            assert_eq!(
                std::fs::read(full.join("study.resolved.toml")).unwrap(),
                std::fs::read(merged.join("study.resolved.toml")).unwrap()
            );
        }
        // A parent folder of shard folders is accepted too.
        let merged = d.join(format!("{tag}-parent-merged"));
        ok(merge(&[d.join(format!("{tag}-3"))], &merged));
        assert_eq!(
            std::fs::read(full.join("samples.csv")).unwrap(),
            std::fs::read(merged.join("samples.csv")).unwrap()
        );
    }
    // Shards of two backends (precisions) merge; the summary says which samples ran where.
    let s = study(&d, "mixed", 10, 0.05, false, false);
    let a = d.join("mixed/a");
    let b = d.join("mixed/b");
    ok(run(&s, &a, &["--shard", "0/2"]));
    ok(afsmc()
        .args(["run", s.to_str().unwrap(), "--out", b.to_str().unwrap()])
        .args([
            "--backend",
            "cpu",
            "--precision",
            "f64",
            "--quiet",
            "--shard",
            "1/2",
        ])
        .output()
        .unwrap());
    let m = d.join("mixed-merged");
    ok(merge(&[a, b], &m));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(m.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        v["summary"]["backend"],
        "cpu-f32 (samples 0..5), cpu-f64 (samples 5..10)"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn shards_and_checkpoint_chunks_of_a_replicated_study_equal_the_whole_run() {
    // digital.toml, short, with three noise replicates per plant.
    let d = tmp("replicates");
    let src = include_str!("../studies/digital.toml")
        .replace("horizon = 2.0 ", "horizon = 0.05 ")
        .replace("samples = 200", "samples = 9")
        .replace("noise_replicates = 8", "noise_replicates = 3");
    let s = d.join("rep.toml");
    std::fs::write(&s, src).unwrap();
    let full = d.join("full");
    ok(run(&s, &full, &[]));
    let csv = std::fs::read_to_string(full.join("samples.csv")).unwrap();
    // Two controllers × 9 samples × 3 replicates, after the header.
    assert_eq!(csv.lines().count(), 1 + 2 * 9 * 3);
    assert!(
        csv.lines().nth(2).unwrap().starts_with("afsmc,0,1,"),
        "{csv}"
    );
    let mut dirs = Vec::new();
    for k in 0..2 {
        let sd = d.join(format!("shard-{k}"));
        ok(run(
            &s,
            &sd,
            &["--shard", &format!("{k}/2"), "--step-check", "0"],
        ));
        dirs.push(sd);
    }
    let merged = d.join("merged");
    ok(merge(&dirs, &merged));
    assert_eq!(
        csv.as_bytes(),
        &std::fs::read(merged.join("samples.csv")).unwrap()[..],
        "merged samples.csv"
    );
    assert_eq!(summary_but_where(&full), summary_but_where(&merged));
    let chunked = d.join("chunked");
    ok(run(
        &s,
        &chunked,
        &["--checkpoint-every", "4", "--step-check", "0"],
    ));
    assert_eq!(
        csv.as_bytes(),
        &std::fs::read(chunked.join("samples.csv")).unwrap()[..],
        "checkpointed samples.csv"
    );
    // The report has the noise section.
    let md = std::fs::read_to_string(full.join("report.md")).unwrap();
    assert!(
        md.contains("Sensor noise: how much of the spread is noise"),
        "{md}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn merge_refuses_bad_shard_sets_with_one_line_naming_the_problem() {
    let d = tmp("refuse");
    let s = study(&d, "s", 12, 0.05, false, false);
    let sh = |tag: &str, study: &Path, spec: &str, extra: &[&str]| -> PathBuf {
        let out = d.join(tag);
        let mut args = vec!["--shard", spec];
        args.extend_from_slice(extra);
        ok(run(study, &out, &args));
        out
    };
    let s0 = sh("s0", &s, "0/3", &[]);
    let s1 = sh("s1", &s, "1/3", &[]);
    let s2 = sh("s2", &s, "2/3", &[]);
    let out = d.join("merged");
    ok(merge(&[s0.clone(), s1.clone(), s2.clone()], &out));

    let cases: Vec<(&str, Vec<PathBuf>, &str)> = vec![
        (
            "missing",
            vec![s0.clone(), s2.clone()],
            "missing shard 1 of 3",
        ),
        (
            "missing last",
            vec![s0.clone(), s1.clone()],
            "missing shard 2 of 3",
        ),
        (
            "duplicate",
            vec![s0.clone(), s1.clone(), s1.clone(), s2.clone()],
            "duplicate shard 1/3",
        ),
        (
            "overlap",
            vec![s0.clone(), s1.clone(), sh("h1", &s, "1/2", &[])],
            "overlapping shards",
        ),
        (
            "seed",
            vec![
                s0.clone(),
                sh("seed", &s, "1/3", &["--seed", "5"]),
                s2.clone(),
            ],
            "shard of seed 5",
        ),
        (
            "samples",
            vec![
                s0.clone(),
                sh("n", &s, "1/3", &["--samples", "13"]),
                s2.clone(),
            ],
            "shard of sample count 13",
        ),
        (
            "study",
            vec![
                s0.clone(),
                sh("other", &study(&d, "o", 12, 0.06, false, false), "1/3", &[]),
                s2.clone(),
            ],
            "shard of study",
        ),
        ("file", vec![s.clone()], "is a file, not a shard folder"),
        ("empty", vec![], "no shard folders given"),
        ("nothing", vec![d.join("nope")], "no such folder"),
    ];
    for (what, dirs, want) in cases {
        let line = error_line(&merge(&dirs, &out));
        assert!(line.contains(want), "{what}: {line}");
    }
    // A truncated samples.csv.
    let t = d.join("trunc");
    ok(run(&s, &t, &["--shard", "1/3"]));
    let csv = std::fs::read_to_string(t.join("samples.csv")).unwrap();
    std::fs::write(t.join("samples.csv"), &csv[..csv.len() - 20]).unwrap();
    let line = error_line(&merge(&[s0.clone(), t, s2.clone()], &out));
    assert!(line.contains("truncated or altered"), "{line}");
    // A shard that did not finish (no shard.json).
    let u = d.join("unfinished");
    std::fs::create_dir_all(&u).unwrap();
    std::fs::copy(s1.join("samples.csv"), u.join("samples.csv")).unwrap();
    let line = error_line(&merge(&[s0.clone(), u, s2.clone()], &out));
    assert!(line.contains("no shard.json"), "{line}");
    // The refused merges left the earlier merge as it was.
    assert!(out.join("report.html").is_file());
    // An output folder that holds the shards is refused (it would be replaced).
    let line = error_line(&merge(std::slice::from_ref(&d), &d));
    assert!(line.contains("contains the shard"), "{line}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `(samples in summary.json, rows of samples.csv, samples in study.resolved.toml)`.
fn which_run(out: &Path) -> (u64, usize, String) {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let rows = std::fs::read_to_string(out.join("samples.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    let toml = std::fs::read_to_string(out.join("study.resolved.toml")).unwrap();
    let n = toml
        .lines()
        .find(|l| l.starts_with("samples = "))
        .unwrap()
        .to_string();
    (v["summary"]["samples"].as_u64().unwrap(), rows, n)
}

#[test]
fn a_run_killed_between_any_two_files_leaves_one_run_in_its_folder() {
    let d = tmp("kill-between");
    let old = study(&d, "old", 6, 0.05, false, false);
    let new = study(&d, "new", 10, 0.05, false, false);
    let out = d.join("out");
    // The files the writer reports, in order (from a full run's log).
    let o = afsmc()
        .args(["run", new.to_str().unwrap(), "--out"])
        .arg(d.join("probe"))
        .args(["--backend", "cpu", "--precision", "f32"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    let files: Vec<String> = err
        .lines()
        .filter_map(|l| l.strip_prefix("afsmc: wrote "))
        .map(|s| s.to_string())
        .collect();
    assert!(files.len() >= 5, "{err}");
    let mut old_kept = 0;
    for (i, file) in files.iter().enumerate() {
        // The folder holds a complete old run (and a stale figure of an even older one).
        let _ = std::fs::remove_dir_all(&out);
        let _ = std::fs::remove_dir_all(d.join("out.partial"));
        ok(run(&old, &out, &[]));
        std::fs::write(out.join("figures").join("stale.png"), "old").unwrap();
        // (written by afsmc, as an older version's figure would be)
        afsmc::run::outdir::stamp(&out).unwrap();
        // Kill the new run as soon as it reports file i.
        let mut child = afsmc()
            .args(["run", new.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .args(["--backend", "cpu", "--precision", "f32"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = child.stderr.take().unwrap();
        // The name inside the staging folder (`.probe.staging/…`).
        let probe_name = format!("/{}", file.split(".staging/").nth(1).expect("staged"));
        let mut seen = false;
        for line in BufReader::new(stderr).lines() {
            let line = line.unwrap();
            if line.starts_with("afsmc: wrote ") && line.ends_with(&probe_name) {
                let _ = child.kill();
                seen = true;
                break;
            }
        }
        let status = child.wait().unwrap();
        assert!(seen, "never saw {probe_name}");
        let killed = !status.success();
        // One run, whole: the old one (with its stale figure), or the new one (a kill that
        // landed after the swap) without it.
        let (a, b, c) = which_run(&out);
        let stale = out.join("figures/stale.png").is_file();
        if (a, b, c.as_str(), stale) == (6, 6, "samples = 6", true) {
            assert!(killed, "a finished run left the old folder");
            old_kept += 1;
        } else {
            assert_eq!(
                (a, b, c.as_str(), stale),
                (10, 10, "samples = 10", false),
                "killed = {killed} after {probe_name}"
            );
        }
        eprintln!("killed after file {i} ({probe_name}): killed = {killed}");
    }
    // Most kills land before the swap (else the test proves little).
    assert!(old_kept * 2 >= files.len(), "{old_kept} of {}", files.len());
    // An uninterrupted run replaces the whole folder: no stale figure survives.
    let _ = std::fs::remove_dir_all(d.join("out.partial"));
    ok(run(&new, &out, &[]));
    assert_eq!(which_run(&out).0, 10);
    assert!(!out.join("figures/stale.png").exists());
    let names: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| (n.starts_with('.') && !n.ends_with(".lock")) || n.ends_with(".partial"))
        .collect();
    // Only the folders' locks stay (outdir.rs says why).
    assert!(names.is_empty(), "leftovers: {names:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn out_is_checked_before_any_work() {
    let d = tmp("out-check");
    // Minutes of work if it started: 10 s horizon, 1000 samples.
    let big = study(&d, "big", 1000, 10.0, false, false);
    let file = d.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let foreign = d.join("home");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    for (out, want) in [
        (file.clone(), "is a file"),
        (file.join("sub"), "cannot create"),
        (foreign.clone(), "not an afsmc output"),
    ] {
        let mut child = afsmc()
            .args(["run", big.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .args(["--backend", "cpu"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let t = Instant::now();
        while child.try_wait().unwrap().is_none() {
            if t.elapsed() > Duration::from_secs(60) {
                let _ = child.kill();
                panic!(
                    "--out {} was not refused before the simulation",
                    out.display()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let o = child.wait_with_output().unwrap();
        let line = error_line(&o);
        assert!(line.contains("--out") && line.contains(want), "{line}");
        // No progress line: nothing was simulated.
        assert!(!String::from_utf8_lossy(&o.stderr).contains("plant-steps"));
    }
    assert_eq!(
        std::fs::read_to_string(foreign.join("notes.txt")).unwrap(),
        "mine"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[cfg(unix)]
#[test]
fn resume_after_an_interrupt_equals_an_uninterrupted_run() {
    let d = tmp("resume");
    let s = study(&d, "s", 64, 2.0, false, false);
    let full = d.join("full");
    let args = ["--checkpoint-every", "8"];
    ok(run(&s, &full, &args));
    let out = d.join("out");
    let mut c = afsmc();
    c.args(["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--backend", "cpu", "--precision", "f32"])
        .args(args);
    let (child, err, text) = spawn_until(c, "checkpoint: samples 8..16 done", Some(libc::SIGINT));
    let (code, text) = finish(child, err, text);
    assert_eq!(code, Some(130), "{text}");
    assert!(
        text.contains("interrupted") && text.contains("--resume") && text.contains(".partial"),
        "{text}"
    );
    assert!(
        !out.exists(),
        "an interrupted run must not leave an output folder"
    );
    let partial = d.join("out.partial");
    assert!(partial.join("chunk-8-16/shard.json").is_file());
    // A chunk killed part-way leaves no chunk (or shard) that merge would accept.
    let unfinished = partial.join("chunk-16-24");
    if unfinished.exists() {
        assert!(!unfinished.join("shard.json").exists());
    }
    // Without --resume the partial run is reported, not overwritten.
    let line = error_line(&run(&s, &out, &args));
    assert!(
        line.contains("partial run") && line.contains("--resume"),
        "{line}"
    );
    // With it, the rest is run and the result equals the uninterrupted run.
    let o = ok(run(&s, &out, &["--checkpoint-every", "8", "--resume"]));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("resumed: "), "{e}");
    assert_eq!(
        std::fs::read(full.join("samples.csv")).unwrap(),
        std::fs::read(out.join("samples.csv")).unwrap()
    );
    assert_eq!(summary_but_where(&full), summary_but_where(&out));
    assert!(!partial.exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn shard_auto_reads_the_scheduler_variables() {
    let d = tmp("auto");
    let s = study(&d, "s", 8, 0.05, false, false);
    let go = |out: &Path, env: &[(&str, &str)], extra: &[&str]| -> Output {
        let mut c = afsmc();
        c.args(["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .args([
                "--backend",
                "cpu",
                "--precision",
                "f32",
                "--quiet",
                "--shard",
                "auto",
            ])
            .args(extra);
        for k in [
            "SLURM_ARRAY_TASK_ID",
            "SLURM_ARRAY_TASK_COUNT",
            "SLURM_ARRAY_TASK_MIN",
            "SLURM_ARRAY_TASK_STEP",
            "JOB_COMPLETION_INDEX",
        ] {
            c.env_remove(k);
        }
        c.envs(env.iter().copied());
        c.output().unwrap()
    };
    let shard_of = |out: &Path| -> serde_json::Value {
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("shard.json")).unwrap())
                .unwrap();
        serde_json::json!([m["shard"], m["range"]])
    };
    // A Slurm array 1-4: task 3 is shard 2 of 4.
    let a = d.join("slurm");
    ok(go(
        &a,
        &[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ],
        &[],
    ));
    assert_eq!(shard_of(&a), serde_json::json!([[2, 4], [4, 6]]));
    // Kubernetes Indexed Job, index 1 of 2 completions.
    let k = d.join("k8s");
    ok(go(&k, &[("JOB_COMPLETION_INDEX", "1")], &["--shards", "2"]));
    assert_eq!(shard_of(&k), serde_json::json!([[1, 2], [4, 8]]));
    // Nothing set: one line naming the variables it looked for.
    let line = error_line(&go(&d.join("none"), &[], &[]));
    assert!(
        line.contains("SLURM_ARRAY_TASK_ID") && line.contains("JOB_COMPLETION_INDEX"),
        "{line}"
    );
    let _ = std::fs::remove_dir_all(&d);
}
