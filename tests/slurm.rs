//! The shipped Slurm scripts (deploy/slurm/) on a real cluster: a 4-task array plus the
//! dependent merge job give the unsharded run's samples.csv byte for byte; a failed task
//! cancels the merge (no job pending forever), `afsmc merge` names the missing shard, and
//! rerunning that one task completes the study.
//!
//! Needs a running cluster (`.ci/slurm-up` starts a one-node one). With
//! `AFSMC_REQUIRE_SLURM=1` (set by `.ci/run`) a missing cluster fails the tests; elsewhere
//! they print that they were skipped.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;

fn cluster_up() -> bool {
    let up = Command::new("scontrol")
        .arg("ping")
        .output()
        .map(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains("UP"))
        .unwrap_or(false);
    if !up {
        if std::env::var("AFSMC_REQUIRE_SLURM").is_ok_and(|v| v == "1") {
            panic!("AFSMC_REQUIRE_SLURM=1 but no Slurm cluster answers `scontrol ping` (start one with .ci/slurm-up)");
        }
        eprintln!(
            "skipped: no Slurm cluster (`scontrol ping`); .ci/run starts one with .ci/slurm-up"
        );
    }
    up
}

fn tmp(name: &str) -> std::path::PathBuf {
    common::tmp("slurm", name)
}

fn study(dir: &Path) -> PathBuf {
    let src = include_str!("../studies/paper-mc.toml")
        .replace("horizon = 10.0", "horizon = 0.05")
        .replace("samples = 1000", "samples = 14");
    let p = dir.join("study.toml");
    std::fs::write(&p, src).unwrap();
    p
}

const ARGS: &str = "--backend cpu --precision f32";

fn deploy(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("deploy/slurm")
        .join(name)
}

fn with_env(c: &mut Command) -> &mut Command {
    c.env("AFSMC", env!("CARGO_BIN_EXE_afsmc"))
        .env("AFSMC_ARGS", ARGS)
        .env("AFSMC_WAIT", "1")
}

fn unsharded(d: &Path, s: &Path) -> Vec<u8> {
    let out = d.join("unsharded");
    let o = Command::new(env!("CARGO_BIN_EXE_afsmc"))
        .args([
            "run",
            s.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .args(ARGS.split(' '))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read(out.join("samples.csv")).unwrap()
}

fn submit(s: &Path, run: &Path) -> Output {
    with_env(&mut Command::new(deploy("submit.sh")))
        .args([s.to_str().unwrap(), run.to_str().unwrap(), "4"])
        .args(["--time=5"])
        .output()
        .unwrap()
}

#[test]
fn slurm_array_and_merge_job_equal_an_unsharded_run() {
    if !cluster_up() {
        return;
    }
    let d = tmp("ok");
    let s = study(&d);
    let run = d.join("run");
    let o = submit(&s, &run);
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    for k in 0..4 {
        assert!(run.join(format!("shards/{k}/shard.json")).is_file());
    }
    assert_eq!(
        std::fs::read(run.join("report/samples.csv")).unwrap(),
        unsharded(&d, &s),
        "merged samples.csv differs from the unsharded run"
    );
    assert!(run.join("report/report.html").is_file());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_failed_task_is_named_by_merge_and_rerunning_it_completes_the_study() {
    if !cluster_up() {
        return;
    }
    let d = tmp("fail");
    let s = study(&d);
    let run = d.join("run");
    // Task 2 cannot write its shard folder (a file is in the way).
    std::fs::create_dir_all(run.join("shards")).unwrap();
    std::fs::write(run.join("shards/2"), "in the way").unwrap();
    let o = submit(&s, &run);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "the merge job ran despite a failed shard"
    );
    assert!(err.contains("CANCELLED"), "{err}");
    let log = std::fs::read_to_string(run.join("logs/shard-2.out")).unwrap();
    assert!(log.contains("is a file"), "{log}");
    // The merge names the missing shard by number.
    let o = Command::new(env!("CARGO_BIN_EXE_afsmc"))
        .args(["merge", run.join("shards").to_str().unwrap(), "--out"])
        .arg(run.join("report"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("missing shard 2 of 4"), "{err}");
    // Rerun that one task (the array id is the shard number), then the merge once it has
    // succeeded: the README's recipe as typed (`--parsable`, `--dependency=afterok:$j`,
    // logs into RUN/logs/).
    std::fs::remove_file(run.join("shards/2")).unwrap();
    let script = format!(
        r#"set -euo pipefail
j=$(sbatch --parsable --array=2 --export=ALL,AFSMC_SHARDS=4 --time=5 \
      --output={run}/logs/shard-%a.out {shard} {study} {run})
sbatch --wait --dependency=afterok:${{j%%;*}} --kill-on-invalid-dep=yes \
      --output={run}/logs/merge.out {merge} {run}
"#,
        run = run.display(),
        shard = deploy("shard.sbatch").display(),
        merge = deploy("merge.sbatch").display(),
        study = s.display(),
    );
    let o = with_env(&mut Command::new("bash"))
        .args(["-c", &script])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(run.join("logs/merge.out").is_file());
    assert_eq!(
        std::fs::read(run.join("report/samples.csv")).unwrap(),
        unsharded(&d, &s)
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn submit_fails_before_submitting_without_a_binary() {
    // No cluster needed: it stops before sbatch.
    let d = tmp("nobin");
    let s = study(&d);
    let o = Command::new(deploy("submit.sh"))
        .args([s.to_str().unwrap(), d.join("run").to_str().unwrap(), "2"])
        .env("AFSMC", d.join("no-such-afsmc"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no afsmc binary") && err.contains("nothing was submitted"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}
