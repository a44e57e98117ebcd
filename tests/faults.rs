//! Faults a long run meets, through the binary: a folder that is not afsmc's, two runs into
//! one folder, damaged checkpoints, links, a full disk, signals, and what is left behind.
//! Each case ends with nothing the user had lost and the folder holding one whole run (or
//! none), with the message saying what happened.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::afsmc;
use common::process::{finish, spawn_until};

fn tmp(name: &str) -> std::path::PathBuf {
    common::tmp("faults", name)
}

/// paper-mc with `samples` samples at `horizon` s.
fn study(dir: &Path, samples: usize, horizon: f64) -> PathBuf {
    let src = include_str!("../studies/paper-mc.toml")
        .replace("horizon = 10.0", &format!("horizon = {horizon:?}"))
        .replace("samples = 1000", &format!("samples = {samples}"));
    let p = dir.join("s.toml");
    std::fs::write(&p, src).unwrap();
    p
}

fn run_cmd(study: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = afsmc();
    c.args([
        "run",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .args(["--backend", "cpu", "--precision", "f32"])
    .args(extra);
    c
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn names(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The run in `out` is whole: every file of a run, and samples.csv with every sample.
fn whole(out: &Path, samples: usize) {
    for f in [
        "report.md",
        "report.html",
        "summary.json",
        "samples.csv",
        ".afsmc-output",
    ] {
        assert!(out.join(f).is_file(), "{f} missing in {}", out.display());
    }
    let csv = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    assert_eq!(csv.lines().count(), samples + 1, "rows of samples.csv");
}

#[test]
fn a_folder_of_user_files_is_never_replaced() {
    // The case as reported: notes named report.md beside a thesis and a source tree.
    let d = tmp("foreign");
    let s = study(&d, 4, 0.05);
    let out = d.join("D");
    std::fs::create_dir_all(out.join("src")).unwrap();
    std::fs::write(out.join("report.md"), "# notes").unwrap();
    std::fs::write(out.join("thesis.tex"), "x").unwrap();
    std::fs::write(out.join("src/main.rs"), "fn main(){}").unwrap();
    let o = run_cmd(&s, &out, &["--quiet"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("not an afsmc output"), "{}", stderr(&o));
    assert_eq!(names(&out), ["report.md", "src", "thesis.tex"]);
    // A summary.json beside notes: the same.
    let out2 = d.join("E");
    std::fs::create_dir_all(&out2).unwrap();
    std::fs::write(out2.join("summary.json"), "{}").unwrap();
    std::fs::write(out2.join("notes.txt"), "mine").unwrap();
    let o = run_cmd(&s, &out2, &["--quiet"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(names(&out2), ["notes.txt", "summary.json"]);
    // afsmc's own folder with a file added by hand: refused, naming it.
    let mine = d.join("run");
    assert!(run_cmd(&s, &mine, &["--quiet"]).status().unwrap().success());
    std::fs::write(mine.join("figures").join("annotated.png"), "mine").unwrap();
    let o = run_cmd(&s, &mine, &["--quiet"]).output().unwrap();
    assert!(
        stderr(&o).contains("'figures/annotated.png'"),
        "{}",
        stderr(&o)
    );
    assert!(mine.join("figures/annotated.png").is_file());
    let _ = std::fs::remove_dir_all(&d);
}

#[cfg(unix)]
#[test]
fn a_second_run_into_a_busy_folder_fails_at_once_or_waits() {
    let d = tmp("busy");
    let s = study(&d, 64, 2.0);
    let out = d.join("out");
    let args = ["--checkpoint-every", "8"];
    // The first run holds the folder from its first checkpoint on.
    let (first, err, text) = spawn_until(run_cmd(&s, &out, &args), "checkpoint: samples", None);
    let pid = first.id();
    // A second one, a double submit of the same run, and a resume of it: each refused at
    // once, naming the holder.
    for extra in [
        &[][..],
        &args[..],
        &["--checkpoint-every", "8", "--resume"][..],
    ] {
        let t = Instant::now();
        let o = run_cmd(&s, &out, extra).arg("--quiet").output().unwrap();
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(
            e.contains("in use") && e.contains(&format!("PID {pid}")),
            "{e}"
        );
        assert!(t.elapsed() < Duration::from_secs(30), "not at once");
    }
    // One that waits runs after it, into a complete folder.
    let waiter = run_cmd(&s, &out, &["--wait", "--quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, text) = finish(first, err, text);
    assert_eq!(code, Some(0), "{text}");
    let o = waiter.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("waiting for another afsmc"),
        "{}",
        stderr(&o)
    );
    whole(&out, 64);
    assert!(!d.join("out.partial").exists());
    assert_eq!(names(&d), [".out.lock", "out", "s.toml"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[cfg(unix)]
#[test]
fn a_resume_reruns_damaged_chunks_and_equals_the_uninterrupted_run() {
    let d = tmp("damaged");
    let s = study(&d, 64, 2.0);
    let args = ["--checkpoint-every", "8"];
    let full = d.join("full");
    assert!(run_cmd(&s, &full, &args)
        .arg("--quiet")
        .status()
        .unwrap()
        .success());
    let out = d.join("out");
    let (child, err, text) = spawn_until(
        run_cmd(&s, &out, &args),
        "checkpoint: samples 16..24 done",
        Some(libc::SIGINT),
    );
    let (code, text) = finish(child, err, text);
    assert_eq!(code, Some(130), "{text}");
    // The message counts what was kept, and where.
    assert!(
        text.contains("3 of 8 checkpoint chunks are finished and kept in")
            || text.contains("4 of 8 checkpoint chunks are finished and kept in"),
        "{text}"
    );
    assert!(
        text.contains("to continue: ") && text.contains(" --resume"),
        "{text}"
    );
    let partial = d.join("out.partial");
    // A truncated csv, and a chunk whose csv went (a kill while the partial run was being
    // removed leaves such chunks).
    let csv = partial.join("chunk-0-8/samples.csv");
    let t = std::fs::read(&csv).unwrap();
    std::fs::write(&csv, &t[..t.len() / 2]).unwrap();
    std::fs::remove_file(partial.join("chunk-8-16/samples.csv")).unwrap();
    let o = run_cmd(&s, &out, &["--checkpoint-every", "8", "--resume"])
        .output()
        .unwrap();
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert_eq!(e.matches("running the chunk again").count(), 2, "{e}");
    assert_eq!(
        std::fs::read(full.join("samples.csv")).unwrap(),
        std::fs::read(out.join("samples.csv")).unwrap()
    );
    assert!(!partial.exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[cfg(unix)]
#[test]
fn interrupt_messages_say_what_was_kept_and_a_command_that_works_there() {
    let d = tmp("signals");
    let s = study(&d, 64, 2.0);
    // One chunk, no checkpoints: nothing is kept, and it says so (stopped
    // at its first progress line).
    let long = d.join("long");
    std::fs::create_dir_all(&long).unwrap();
    let big = study(&long, 2000, 2.0);
    let out = d.join("one");
    let mut c = run_cmd(&big, &out, &[]);
    c.env("TMPDIR", &d).env_remove("XDG_RUNTIME_DIR");
    let (child, err, text) = spawn_until(c, "plant-steps)", Some(libc::SIGTERM));
    let (code, e) = finish(child, err, text);
    assert_eq!(code, Some(143), "{e}");
    assert!(
        e.contains("writes no checkpoints") && e.contains("run it again: "),
        "{e}"
    );
    assert!(!e.contains("--resume"), "{e}");
    assert!(!out.exists());
    // A shard of a Slurm array: the continue line names the shard, not `--shard auto`.
    let out = d.join("shard");
    let mut c = run_cmd(&s, &out, &["--shard", "auto", "--checkpoint-every", "4"]);
    c.envs([
        ("SLURM_ARRAY_TASK_ID", "1"),
        ("SLURM_ARRAY_TASK_COUNT", "2"),
    ])
    .env_remove("SLURM_ARRAY_TASK_MIN")
    .env_remove("SLURM_ARRAY_TASK_STEP")
    .env("TMPDIR", &d)
    .env_remove("XDG_RUNTIME_DIR");
    let (child, err, text) = spawn_until(c, "checkpoint: samples", Some(libc::SIGINT));
    let (code, text) = finish(child, err, text);
    assert_eq!(code, Some(130), "{text}");
    let line = text
        .lines()
        .find(|l| l.contains("to continue:"))
        .expect(&text)
        .to_string();
    assert!(
        line.contains("--shard 1/2") && line.ends_with("--resume"),
        "{line}"
    );
    assert!(!line.contains("auto") && !line.contains("SLURM"), "{line}");
    // The continue line works as printed.
    let words: Vec<&str> = line
        .split("to continue: ")
        .nth(1)
        .unwrap()
        .split(' ')
        .collect();
    let o = Command::new(env!("CARGO_BIN_EXE_afsmc"))
        .args(&words[1..])
        .env("TMPDIR", &d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("shard.json").is_file());
    // No runtime folder left behind in the temp folder, after a signal or a normal exit.
    let left: Vec<String> = names(&d)
        .into_iter()
        .filter(|n| n.starts_with("afsmc-runtime-"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[cfg(unix)]
#[test]
fn links_are_followed_and_a_dangling_one_refused_before_work() {
    let d = tmp("links");
    let s = study(&d, 4, 0.05);
    let target = d.join("target");
    assert!(run_cmd(&s, &target, &["--quiet"])
        .status()
        .unwrap()
        .success());
    let link = d.join("link");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let o = run_cmd(&s, &link, &["--quiet", "--seed", "9"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    let resolved = std::fs::read_to_string(target.join("study.resolved.toml")).unwrap();
    assert!(
        resolved.contains("seed = 9"),
        "the target holds the new run"
    );
    let dangling = d.join("dangling");
    std::os::unix::fs::symlink(d.join("nowhere"), &dangling).unwrap();
    let big = study(&d, 1000, 10.0);
    let t = Instant::now();
    let o = run_cmd(&big, &dangling, &["--quiet"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
    assert!(t.elapsed() < Duration::from_secs(30), "refused after work");
    let _ = std::fs::remove_dir_all(&d);
}

/// A full disk: a 1 MiB tmpfs (where this process may mount one, as root in CI).
#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_fails_in_one_line_and_leaves_nothing_behind() {
    let d = tmp("enospc");
    let s = study(&d, 2000, 0.02);
    let mnt = d.join("small");
    std::fs::create_dir_all(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args([
            "-t",
            "tmpfs",
            "-o",
            "size=1m",
            "tmpfs",
            mnt.to_str().unwrap(),
        ])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        println!("SKIPPED: cannot mount a small tmpfs here (needs root)");
        let _ = std::fs::remove_dir_all(&d);
        return;
    }
    let out = mnt.join("out");
    let o = run_cmd(&s, &out, &["--quiet", "--step-check", "0"])
        .output()
        .unwrap();
    let e = stderr(&o);
    let left = names(&mnt);
    let _ = Command::new("umount").arg(&mnt).status();
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert_eq!(
        e.lines().filter(|l| l.starts_with("afsmc:")).count(),
        1,
        "{e}"
    );
    assert!(e.contains("No space left"), "{e}");
    // Only the lock: no staging folder holding the disk full.
    assert_eq!(left, [".out.lock"], "{e}");
    let _ = std::fs::remove_dir_all(&d);
}
