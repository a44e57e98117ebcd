//! Shard folders: writing one (`afsmc run --shard K/N`, and each checkpoint chunk of a long
//! run), reading them back, and checking that a set of them is one study's samples exactly
//! once (`afsmc merge`, `afsmc run --resume`).
//!
//! A shard folder holds, each file written atomically and in this order:
//! 1. `study.resolved.toml`: the whole study (as `afsmc run` writes it);
//! 2. `samples.csv`: the shard's rows, in the format of the run's `samples.csv` (same
//!    header, sample ids counted in the whole study, controller-major);
//! 3. `shard.json` ([`ShardManifest`], schema [`SHARD_SCHEMA`]) — last, so a folder
//!    without it is a shard that did not finish. It records the study fingerprint, seed,
//!    total samples, the range, backend, precision, afsmc version, timing, and the size
//!    and FNV-1a hash of `samples.csv` (a truncated or altered file is refused).
//!
//! The numbers in `samples.csv` are printed in Rust's shortest round-trip form, so parsing
//! them gives back the exact f64s of the run; the merged run is bit for bit the unsharded
//! one, and the one report writer ([`crate::run::study_out::write_all`]) gives the same files.

use crate::atomic::write_atomic_str;
use crate::control::NSETS;
use crate::mc::StudyRun;
use crate::results::samples::{samples_csv_header, samples_csv_rows};
use crate::run::plan::{fingerprint, fnv1a64, ShardId};
use crate::sim::metrics::{Metrics, METRIC_NAMES};
use crate::study::{Study, PARAMS};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The schema tag of `shard.json`.
pub const SHARD_SCHEMA: &str = "afsmc.shard/1";
/// The manifest file of a shard folder.
pub const MANIFEST: &str = "shard.json";

/// `shard.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ShardManifest {
    pub schema: String,
    pub afsmc_version: String,
    pub study: String,
    /// [`fingerprint`] of the resolved study (seed and sample count included).
    pub fingerprint: String,
    pub seed: u64,
    pub total_samples: usize,
    /// `[K, N]` for `--shard K/N`; `None` for a checkpoint chunk.
    pub shard: Option<[usize; 2]>,
    /// Samples `range[0]..range[1]` of the study.
    pub range: [usize; 2],
    pub controllers: Vec<String>,
    pub backend: String,
    pub precision: String,
    /// Simulation wall time of this shard, s.
    pub seconds: f64,
    /// When the shard finished (Unix time, s).
    pub finished_unix: u64,
    pub samples_csv_bytes: u64,
    pub samples_csv_fnv1a64: String,
}

impl ShardManifest {
    fn range(&self) -> Range<usize> {
        self.range[0]..self.range[1]
    }

    fn label(&self) -> String {
        match self.shard {
            Some([k, n]) => format!(
                "shard {k}/{n} (samples {}..{})",
                self.range[0], self.range[1]
            ),
            None => format!("chunk of samples {}..{}", self.range[0], self.range[1]),
        }
    }
}

/// The precision a backend name stands for (`cpu-f64` → `f64`; the GPU kernel is f32).
pub fn precision_of(backend: &str) -> String {
    backend.strip_prefix("cpu-").unwrap_or("f32").to_string()
}

/// Write samples `first..first + run.rows.len()` of `study` (of `study.samples`) as a shard
/// folder into `dir` (created if needed). `log` gets one line per file.
pub fn write_shard(
    dir: &Path,
    study: &Study,
    run: &StudyRun,
    first: usize,
    shard: Option<ShardId>,
    log: &dyn Fn(&str),
) -> anyhow::Result<ShardManifest> {
    use anyhow::Context;
    let put = |name: &str, text: &str| -> anyhow::Result<()> {
        let p = dir.join(name);
        write_atomic_str(&p, text).with_context(|| format!("writing {}", p.display()))?;
        log(&format!("wrote {}", p.display()));
        Ok(())
    };
    put("study.resolved.toml", &study.resolved_toml())?;
    let mut csv = samples_csv_header(study);
    for ci in 0..study.controllers.len() {
        samples_csv_rows(study, run, ci, first, &mut csv);
    }
    put("samples.csv", &csv)?;
    let m = ShardManifest {
        schema: SHARD_SCHEMA.into(),
        afsmc_version: env!("CARGO_PKG_VERSION").into(),
        study: study.name.clone(),
        fingerprint: fingerprint(study),
        seed: study.seed,
        total_samples: study.samples,
        shard: shard.map(|s| [s.k, s.n]),
        range: [first, first + run.rows.len()],
        controllers: study.controllers.iter().map(|c| c.name.clone()).collect(),
        backend: run.backend.clone(),
        precision: precision_of(&run.backend),
        seconds: run.seconds,
        finished_unix: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0),
        samples_csv_bytes: csv.len() as u64,
        samples_csv_fnv1a64: format!("{:016x}", fnv1a64(csv.as_bytes())),
    };
    put(MANIFEST, &(serde_json::to_string_pretty(&m)? + "\n"))?;
    Ok(m)
}

/// Read `dir/shard.json`.
pub fn read_manifest(dir: &Path) -> Result<ShardManifest, String> {
    let p = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&p).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            format!(
                "{}: no {MANIFEST} (not a shard folder, or a shard that did not finish)",
                dir.display()
            )
        } else {
            format!("{}: {e}", p.display())
        }
    })?;
    let m: ShardManifest = serde_json::from_str(&text)
        .map_err(|e| format!("{}: not a valid {MANIFEST}: {e}", p.display()))?;
    if m.schema != SHARD_SCHEMA {
        return Err(format!(
            "{}: schema '{}', this afsmc reads '{SHARD_SCHEMA}'",
            p.display(),
            m.schema
        ));
    }
    if m.range[0] > m.range[1] || m.range[1] > m.total_samples {
        return Err(format!(
            "{}: range {}..{} is not inside 0..{}",
            p.display(),
            m.range[0],
            m.range[1],
            m.total_samples
        ));
    }
    Ok(m)
}

/// The shard folders named by `args`: each one a shard folder, or a parent folder whose
/// subfolders are shard folders (those with a `shard.json`, in name order).
pub fn shard_dirs(args: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    if args.is_empty() {
        return Err("merge: no shard folders given".into());
    }
    let mut out = Vec::new();
    for a in args {
        if a.is_file() {
            return Err(format!("{}: is a file, not a shard folder", a.display()));
        }
        if !a.is_dir() {
            return Err(format!("{}: no such folder", a.display()));
        }
        if a.join(MANIFEST).exists() {
            out.push(a.clone());
            continue;
        }
        let mut subs: Vec<PathBuf> = std::fs::read_dir(a)
            .map_err(|e| format!("{}: {e}", a.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir() && p.join(MANIFEST).exists())
            .collect();
        if subs.is_empty() {
            return Err(format!(
                "{}: no {MANIFEST} in it or in its subfolders (not a shard folder, or no \
                 shard finished)",
                a.display()
            ));
        }
        subs.sort();
        out.extend(subs);
    }
    Ok(out)
}

/// Check that `shards` (folder, manifest) are of one study, seed, sample count and afsmc
/// version, and tile `expect` exactly; name the offending folders or the missing shards.
pub fn check_set(shards: &[(PathBuf, ShardManifest)], expect: Range<usize>) -> Result<(), String> {
    let Some((d0, m0)) = shards.first() else {
        return Err("merge: no shard folders given".into());
    };
    for (d, m) in &shards[1..] {
        let other = |what: &str, a: String, b: String| {
            Err(format!(
                "{} is a shard of {what} {a}, {} of {b}: not the same run",
                d.display(),
                d0.display()
            ))
        };
        if m.afsmc_version != m0.afsmc_version {
            return other("afsmc", m.afsmc_version.clone(), m0.afsmc_version.clone());
        }
        if m.seed != m0.seed {
            return other("seed", m.seed.to_string(), m0.seed.to_string());
        }
        if m.total_samples != m0.total_samples {
            return other(
                "sample count",
                m.total_samples.to_string(),
                m0.total_samples.to_string(),
            );
        }
        if m.fingerprint != m0.fingerprint {
            return other(
                &format!("study '{}'", m.study),
                m.fingerprint.clone(),
                format!("study '{}' {}", m0.study, m0.fingerprint),
            );
        }
    }
    let mut order: Vec<&(PathBuf, ShardManifest)> = shards.iter().collect();
    order.sort_by_key(|(_, m)| (m.range[0], m.range[1]));
    // Missing shards by number, when every shard is `--shard K/N` with one N.
    let ns: Vec<Option<usize>> = order.iter().map(|(_, m)| m.shard.map(|s| s[1])).collect();
    let one_n = ns.iter().all(|n| n.is_some() && *n == ns[0]);
    let mut at = expect.start;
    for (i, (d, m)) in order.iter().enumerate() {
        if m.range[0] < at {
            let (pd, pm) = order[i - 1];
            return Err(if pm.range == m.range {
                format!(
                    "duplicate {}: {} and {}",
                    m.label(),
                    pd.display(),
                    d.display()
                )
            } else {
                format!(
                    "overlapping shards: {} ({}) and {} ({})",
                    pd.display(),
                    pm.label(),
                    d.display(),
                    m.label()
                )
            });
        }
        if m.range[0] > at {
            return Err(missing(
                at..m.range[0],
                one_n.then_some(m0.total_samples),
                ns[0],
            ));
        }
        at = m.range[1];
    }
    if at < expect.end {
        return Err(missing(
            at..expect.end,
            one_n.then_some(m0.total_samples),
            ns[0],
        ));
    }
    if at > expect.end {
        return Err(format!(
            "shards reach sample {at}, past the end of samples {}..{}",
            expect.start, expect.end
        ));
    }
    Ok(())
}

fn missing(gap: Range<usize>, total: Option<usize>, n: Option<usize>) -> String {
    if let (Some(total), Some(n)) = (total, n) {
        let ks: Vec<String> = (0..n)
            .filter(|&k| {
                let r = ShardId { k, n }.range(total);
                !r.is_empty() && r.start < gap.end && gap.start < r.end
            })
            .map(|k| k.to_string())
            .collect();
        if !ks.is_empty() {
            return format!(
                "missing shard{} {} of {n} (samples {}..{} are in no shard given)",
                if ks.len() > 1 { "s" } else { "" },
                ks.join(", "),
                gap.start,
                gap.end
            );
        }
    }
    format!(
        "missing samples {}..{}: no shard given covers them",
        gap.start, gap.end
    )
}

/// A set of shards read back as one run of samples `range`.
pub struct Combined {
    pub study: Study,
    pub range: Range<usize>,
    /// Indices relative to `range.start`.
    pub run: StudyRun,
    pub manifests: Vec<(PathBuf, ShardManifest)>,
}

/// Read, check ([`check_set`]) and join the shard folders `dirs` into the run of samples
/// `expect` (`None`: the whole study). Reads one shard at a time.
pub fn combine(dirs: &[PathBuf], expect: Option<Range<usize>>) -> Result<Combined, String> {
    let mut shards = Vec::new();
    for d in dirs {
        shards.push((d.clone(), read_manifest(d)?));
    }
    let Some((d0, m0)) = shards.first().cloned() else {
        return Err("merge: no shard folders given".into());
    };
    let expect = expect.unwrap_or(0..m0.total_samples);
    check_set(&shards, expect.clone())?;
    let toml_path = d0.join("study.resolved.toml");
    let toml =
        std::fs::read_to_string(&toml_path).map_err(|e| format!("{}: {e}", toml_path.display()))?;
    let study = Study::from_toml(&toml).map_err(|e| format!("{}: {e}", toml_path.display()))?;
    if fingerprint(&study) != m0.fingerprint {
        return Err(format!(
            "{}: the study does not match the fingerprint in its {MANIFEST} (altered?)",
            toml_path.display()
        ));
    }
    shards.sort_by_key(|(_, m)| m.range[0]);
    let nc = study.controllers.len();
    let mut run = StudyRun {
        rows: Vec::with_capacity(expect.len()),
        replicates: study.replicates.max(1),
        plants: Vec::with_capacity(expect.len()),
        records: vec![Vec::with_capacity(expect.len()); nc],
        backend: String::new(),
        seconds: 0.0,
    };
    let mut where_: Vec<(String, Range<usize>)> = Vec::new();
    for (d, m) in &shards {
        read_rows(d, m, &study, &mut run)?;
        run.seconds += m.seconds;
        match where_.last_mut() {
            Some((b, r)) if *b == m.backend && r.end == m.range[0] => r.end = m.range[1],
            _ => where_.push((m.backend.clone(), m.range())),
        }
    }
    // Global sample ids, as in the run that wrote the shards (keyed noise depends on them).
    run.plants = run
        .rows
        .iter()
        .enumerate()
        .flat_map(|(i, r)| study.run_plants(expect.start + i, r))
        .collect();
    run.backend = if where_.len() == 1 {
        where_[0].0.clone()
    } else {
        where_
            .iter()
            .map(|(b, r)| format!("{b} (samples {}..{})", r.start, r.end))
            .collect::<Vec<_>>()
            .join(", ")
    };
    Ok(Combined {
        study,
        range: expect,
        run,
        manifests: shards,
    })
}

/// Shard `dir`'s `samples.csv`, checked against the size and hash its manifest `m` records.
fn csv_checked(dir: &Path, m: &ShardManifest) -> Result<String, String> {
    let p = dir.join("samples.csv");
    let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    if text.len() as u64 != m.samples_csv_bytes
        || format!("{:016x}", fnv1a64(text.as_bytes())) != m.samples_csv_fnv1a64
    {
        return Err(format!(
            "{}: truncated or altered ({} bytes, {MANIFEST} says {} with another hash)",
            p.display(),
            text.len(),
            m.samples_csv_bytes
        ));
    }
    Ok(text)
}

/// Check shard `dir`'s `samples.csv` against its manifest `m` (size and hash).
pub fn verify_csv(dir: &Path, m: &ShardManifest) -> Result<(), String> {
    csv_checked(dir, m).map(|_| ())
}

/// Append shard `dir`'s rows and records to `run` (checking its `samples.csv` against the
/// manifest and the study).
fn read_rows(
    dir: &Path,
    m: &ShardManifest,
    study: &Study,
    run: &mut StudyRun,
) -> Result<(), String> {
    let p = dir.join("samples.csv");
    let text = csv_checked(dir, m)?;
    let bad = |line: usize, what: String| format!("{}:{}: {what}", p.display(), line + 1);
    let mut lines = text.lines().enumerate();
    let header = samples_csv_header(study);
    match lines.next() {
        Some((_, h)) if h == header.trim_end() => {}
        _ => {
            return Err(bad(
                0,
                "header is not this afsmc's samples.csv header".into(),
            ))
        }
    }
    let np = PARAMS.len();
    let reps = run.replicates;
    let len = m.range[1] - m.range[0];
    let first_row = run.rows.len();
    let fields = 5 + np + METRIC_NAMES.len();
    for (ci, c) in study.controllers.iter().enumerate() {
        let name = c.name.replace(',', ";");
        for kr in 0..len * reps {
            let (k, rep) = (kr / reps, kr % reps);
            let (ln, line) = lines.next().ok_or_else(|| {
                bad(
                    0,
                    format!(
                        "fewer rows than the {} × {len} × {reps} expected",
                        study.controllers.len()
                    ),
                )
            })?;
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != fields {
                return Err(bad(ln, format!("{} fields, expected {fields}", f.len())));
            }
            let id = m.range[0] + k;
            if f[0] != name || f[1] != id.to_string() || f[2] != rep.to_string() {
                return Err(bad(
                    ln,
                    format!(
                        "expected controller '{name}' sample {id} replicate {rep}, found '{}' {} {}",
                        f[0], f[1], f[2]
                    ),
                ));
            }
            let f = &f[1..];
            let num = |s: &str| {
                s.parse::<f64>()
                    .map_err(|_| bad(ln, format!("'{s}' is not a number")))
            };
            if ci == 0 && rep == 0 {
                let row = f[2..2 + np]
                    .iter()
                    .map(|s| num(s))
                    .collect::<Result<Vec<_>, _>>()?;
                run.rows.push(row);
            } else {
                let row = &run.rows[first_row + k];
                for (j, s) in f[2..2 + np].iter().enumerate() {
                    if num(s)?.to_bits() != row[j].to_bits() {
                        return Err(bad(
                            ln,
                            format!(
                                "parameters differ from controller 0's first row of sample {id}"
                            ),
                        ));
                    }
                }
            }
            let diverged = match f[2 + np] {
                "0" => false,
                "1" => true,
                o => return Err(bad(ln, format!("diverged = '{o}' (expected 0 or 1)"))),
            };
            let diverged_at = match f[3 + np] {
                "" => None,
                s => Some(num(s)?),
            };
            let mut rec = blank_metrics(diverged, diverged_at);
            if !diverged {
                for (name, s) in METRIC_NAMES.iter().zip(&f[4 + np..]) {
                    set_metric(&mut rec, name, num(s)?).map_err(|e| bad(ln, e))?;
                }
            }
            run.records[ci].push(rec);
        }
    }
    if let Some((ln, _)) = lines.next() {
        return Err(bad(ln, "more rows than the manifest's range".into()));
    }
    Ok(())
}

fn blank_metrics(diverged: bool, diverged_at: Option<f64>) -> Metrics {
    Metrics {
        joint: Default::default(),
        task: Default::default(),
        theta: [[0.0; NSETS]; 2],
        mu: 0.0,
        diverged,
        diverged_at,
        steps: 0,
        switching: Default::default(),
    }
}

/// The inverse of [`Metrics::get`] for the stored metrics; the combined ones (`tau.max`,
/// `tau.rms`, `tv`) follow from their parts. A record read back this way gives every
/// [`METRIC_NAMES`] value bit for bit (tested), which is all the summary and the reports use
/// (the adaptive end states θ are not in `samples.csv`).
fn set_metric(m: &mut Metrics, name: &str, v: f64) -> Result<(), String> {
    let (j, t) = (&mut m.joint, &mut m.task);
    let slot: &mut f64 = match name {
        "task.pos.max" => &mut t[2].pos.max,
        "task.pos.mean" => &mut t[2].pos.mean,
        "task.pos.rms" => &mut t[2].pos.rms,
        "task.x.pos.max" => &mut t[0].pos.max,
        "task.x.pos.mean" => &mut t[0].pos.mean,
        "task.x.pos.rms" => &mut t[0].pos.rms,
        "task.y.pos.max" => &mut t[1].pos.max,
        "task.y.pos.mean" => &mut t[1].pos.mean,
        "task.y.pos.rms" => &mut t[1].pos.rms,
        "task.vel.max" => &mut t[2].vel.max,
        "task.vel.mean" => &mut t[2].vel.mean,
        "task.vel.rms" => &mut t[2].vel.rms,
        "task.x.vel.max" => &mut t[0].vel.max,
        "task.x.vel.rms" => &mut t[0].vel.rms,
        "task.y.vel.max" => &mut t[1].vel.max,
        "task.y.vel.rms" => &mut t[1].vel.rms,
        "joint1.pos.max" => &mut j[0].pos.max,
        "joint1.pos.mean" => &mut j[0].pos.mean,
        "joint1.pos.rms" => &mut j[0].pos.rms,
        "joint2.pos.max" => &mut j[1].pos.max,
        "joint2.pos.mean" => &mut j[1].pos.mean,
        "joint2.pos.rms" => &mut j[1].pos.rms,
        "joint1.vel.max" => &mut j[0].vel.max,
        "joint1.vel.rms" => &mut j[0].vel.rms,
        "joint2.vel.max" => &mut j[1].vel.max,
        "joint2.vel.rms" => &mut j[1].vel.rms,
        "joint1.tau.max" => &mut j[0].tau.max,
        "joint1.tau.rms" => &mut j[0].tau.rms,
        "joint2.tau.max" => &mut j[1].tau.max,
        "joint2.tau.rms" => &mut j[1].tau.rms,
        "joint1.tv" => &mut j[0].tv,
        "joint2.tv" => &mut j[1].tv,
        "mu" => &mut m.mu,
        "joint1.sat" => &mut j[0].sat,
        "joint2.sat" => &mut j[1].sat,
        "joint1.switching" => &mut j[0].switching,
        "joint2.switching" => &mut j[1].switching,
        // Derived from the per-joint columns (`Metrics::get`).
        "tau.max" | "tau.rms" | "tv" | "sat" | "switching" => return Ok(()),
        other => {
            return Err(format!(
                "metric column '{other}' is not known to this afsmc"
            ))
        }
    };
    *slot = v;
    Ok(())
}

/// Summary line of a combined set, for the console.
pub fn describe(c: &Combined) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "{} shard(s) of '{}': samples {}..{} on {}",
        c.manifests.len(),
        c.study.name,
        c.range.start,
        c.range.end,
        c.run.backend
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::cpu::{CpuBackend, Precision};

    const TINY: &str = r#"
name = "tiny-shards"
[sim]
horizon = 0.05
dt = 1e-4
[controller]
kind = "afsmc"
[plant]
m2 = { pct = 20 }
dist_amp1 = { uniform = [0.5, 2.0] }
[monte_carlo]
samples = 9
seed = 11
"#;

    #[test]
    fn a_record_read_back_gives_every_metric_bit_for_bit() {
        let study = Study::from_toml(TINY).unwrap();
        let run =
            crate::mc::run_study(&study, 9, &CpuBackend::new(Precision::F64), &|_, _| {}).unwrap();
        for m in &run.records[0] {
            let mut back = blank_metrics(m.diverged, m.diverged_at);
            for name in METRIC_NAMES {
                let v = m.get(name).unwrap();
                let parsed: f64 = format!("{v:e}").parse().unwrap();
                set_metric(&mut back, name, parsed).unwrap();
            }
            for name in METRIC_NAMES {
                assert_eq!(
                    back.get(name).unwrap().to_bits(),
                    m.get(name).unwrap().to_bits(),
                    "{name}"
                );
            }
        }
        assert!(set_metric(&mut blank_metrics(false, None), "nope", 1.0).is_err());
    }

    fn man(k: usize, n: usize, total: usize) -> (PathBuf, ShardManifest) {
        let r = ShardId { k, n }.range(total);
        (
            PathBuf::from(format!("s{k}")),
            ShardManifest {
                schema: SHARD_SCHEMA.into(),
                afsmc_version: "0.1.0".into(),
                study: "x".into(),
                fingerprint: "fnv1a64:1".into(),
                seed: 1,
                total_samples: total,
                shard: Some([k, n]),
                range: [r.start, r.end],
                controllers: vec!["afsmc".into()],
                backend: "cpu-f32".into(),
                precision: "f32".into(),
                seconds: 1.0,
                finished_unix: 0,
                samples_csv_bytes: 0,
                samples_csv_fnv1a64: String::new(),
            },
        )
    }

    #[test]
    fn check_set_names_missing_duplicate_and_foreign_shards() {
        let all: Vec<_> = (0..4).map(|k| man(k, 4, 10)).collect();
        assert!(check_set(&all, 0..10).is_ok());
        // Any order.
        let rev: Vec<_> = all.iter().rev().cloned().collect();
        assert!(check_set(&rev, 0..10).is_ok());
        let no2: Vec<_> = all
            .iter()
            .filter(|(_, m)| m.shard.unwrap()[0] != 2)
            .cloned()
            .collect();
        let e = check_set(&no2, 0..10).unwrap_err();
        assert!(e.contains("missing shard 2 of 4"), "{e}");
        let no3: Vec<_> = all[..3].to_vec();
        let e = check_set(&no3, 0..10).unwrap_err();
        assert!(e.contains("missing shard 3 of 4"), "{e}");
        let mut dup = all.clone();
        dup.push((PathBuf::from("again"), all[1].1.clone()));
        let e = check_set(&dup, 0..10).unwrap_err();
        assert!(e.starts_with("duplicate shard 1/4"), "{e}");
        let mut over = all.clone();
        over[1].1.range = [2, 7];
        let e = check_set(&over, 0..10).unwrap_err();
        assert!(e.starts_with("overlapping shards"), "{e}");
        for (field, f) in [
            (
                "seed",
                Box::new(|m: &mut ShardManifest| m.seed = 2) as Box<dyn Fn(&mut ShardManifest)>,
            ),
            (
                "sample count",
                Box::new(|m: &mut ShardManifest| m.total_samples = 11),
            ),
            (
                "study",
                Box::new(|m: &mut ShardManifest| m.fingerprint = "fnv1a64:2".into()),
            ),
            (
                "afsmc",
                Box::new(|m: &mut ShardManifest| m.afsmc_version = "9".into()),
            ),
        ] {
            let mut v = all.clone();
            f(&mut v[2].1);
            let e = check_set(&v, 0..10).unwrap_err();
            assert!(e.contains(&format!("shard of {field}")), "{field}: {e}");
        }
        assert!(check_set(&[], 0..10).unwrap_err().contains("no shard"));
    }
}
