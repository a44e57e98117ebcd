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
use crate::mc::store::{Keep, RunData, StoredRun};
use crate::results::samples::{samples_csv_header, write_samples_csv};
use crate::run::plan::{fingerprint, Fnv1a64, ShardId};
use crate::sim::metrics::METRIC_NAMES;
use crate::study::{Study, PARAMS};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::io::{BufRead, Write};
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

/// A writer that counts the bytes through it and hashes them (a shard's manifest records
/// both for its streamed `samples.csv`).
struct Counted<'a> {
    w: &'a mut dyn Write,
    bytes: &'a mut u64,
    hash: &'a mut Fnv1a64,
}

impl Write for Counted<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.w.write(buf)?;
        *self.bytes += n as u64;
        self.hash.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.w.flush()
    }
}

/// Write samples `first..first + run.samples()` of `study` (of `study.samples`) as a shard
/// folder into `dir` (created if needed). `log` gets one line per file. `samples.csv` is
/// streamed (its size and hash counted on the way).
pub fn write_shard(
    dir: &Path,
    study: &Study,
    run: &dyn RunData,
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
    let (mut bytes, mut hash) = (0u64, Fnv1a64::default());
    let p = dir.join("samples.csv");
    crate::atomic::write_atomic_with(&p, &mut |w| {
        let mut counted = Counted {
            w,
            bytes: &mut bytes,
            hash: &mut hash,
        };
        write_samples_csv(study, run, first, &mut counted)
    })
    .with_context(|| format!("writing {}", p.display()))?;
    log(&format!("wrote {}", p.display()));
    let m = ShardManifest {
        schema: SHARD_SCHEMA.into(),
        afsmc_version: env!("CARGO_PKG_VERSION").into(),
        study: study.name.clone(),
        fingerprint: fingerprint(study),
        seed: study.seed,
        total_samples: study.samples,
        shard: shard.map(|s| [s.k, s.n]),
        range: [first, first + run.samples()],
        controllers: study.controllers.iter().map(|c| c.name.clone()).collect(),
        backend: run.backend().to_string(),
        precision: precision_of(run.backend()),
        seconds: run.seconds(),
        finished_unix: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0),
        samples_csv_bytes: bytes,
        samples_csv_fnv1a64: format!("{:016x}", hash.0),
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
    pub run: StoredRun,
    pub manifests: Vec<(PathBuf, ShardManifest)>,
}

/// Read, check ([`check_set`]) and join the shard folders `dirs` into the run of samples
/// `expect` (`None`: the whole study). Reads one shard at a time, one line at a time, into
/// a store that keeps what `keep` gives for the joined run's records (runs × controllers).
pub fn combine(
    dirs: &[PathBuf],
    expect: Option<Range<usize>>,
    keep: &dyn Fn(&Study, u64) -> Keep,
) -> Result<Combined, String> {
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
    let records = (expect.len() * study.replicates.max(1) * study.controllers.len()) as u64;
    let keep = keep(&study, records);
    let mut run = StoredRun::new(&study, expect.start, &keep)
        .map_err(|e| format!("merge: the store of the joined run: {e}"))?;
    run.reserve(expect.len());
    let mut where_: Vec<(String, Range<usize>)> = Vec::new();
    for (d, m) in &shards {
        read_rows(d, m, &study, &mut run)?;
        run.seconds += m.seconds;
        match where_.last_mut() {
            Some((b, r)) if *b == m.backend && r.end == m.range[0] => r.end = m.range[1],
            _ => where_.push((m.backend.clone(), m.range())),
        }
    }
    run.finish()
        .map_err(|e| format!("merge: the store of the joined run: {e}"))?;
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

/// The size and hash of shard `dir`'s `samples.csv` against those its manifest `m` records.
fn check_size_hash(dir: &Path, m: &ShardManifest, bytes: u64, hash: u64) -> Result<(), String> {
    if bytes != m.samples_csv_bytes || format!("{hash:016x}") != m.samples_csv_fnv1a64 {
        return Err(format!(
            "{}: truncated or altered ({bytes} bytes, {MANIFEST} says {} with another hash)",
            dir.join("samples.csv").display(),
            m.samples_csv_bytes
        ));
    }
    Ok(())
}

/// Open shard `dir`'s `samples.csv` for reading.
fn open_csv(dir: &Path) -> Result<std::io::BufReader<std::fs::File>, String> {
    let p = dir.join("samples.csv");
    let f = std::fs::File::open(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok(std::io::BufReader::with_capacity(1 << 20, f))
}

/// Check shard `dir`'s `samples.csv` against its manifest `m` (size and hash), streamed.
pub fn verify_csv(dir: &Path, m: &ShardManifest) -> Result<(), String> {
    let mut r = open_csv(dir)?;
    let (mut bytes, mut hash) = (0u64, Fnv1a64::default());
    loop {
        let buf = r
            .fill_buf()
            .map_err(|e| format!("{}: {e}", dir.join("samples.csv").display()))?;
        if buf.is_empty() {
            break;
        }
        let n = buf.len();
        bytes += n as u64;
        hash.update(buf);
        r.consume(n);
    }
    check_size_hash(dir, m, bytes, hash.0)
}

/// Append shard `dir`'s rows and records to `run`, a line at a time (checking its
/// `samples.csv` against the manifest's size and hash, and every line against the study).
fn read_rows(
    dir: &Path,
    m: &ShardManifest,
    study: &Study,
    run: &mut StoredRun,
) -> Result<(), String> {
    let p = dir.join("samples.csv");
    let bad = |line: usize, what: String| format!("{}:{}: {what}", p.display(), line + 1);
    let mut reader = open_csv(dir)?;
    let (mut bytes, mut hash) = (0u64, Fnv1a64::default());
    let mut buf = String::new();
    let mut ln = 0usize;
    // The next line without its newline (`None` at the end of the file).
    let mut next_line = |buf: &mut String| -> Result<Option<usize>, String> {
        buf.clear();
        let n = reader
            .read_line(buf)
            .map_err(|e| format!("{}: {e}", p.display()))?;
        bytes += n as u64;
        hash.update(buf.as_bytes());
        if n == 0 {
            return Ok(None);
        }
        if buf.ends_with('\n') {
            buf.pop();
            if buf.ends_with('\r') {
                buf.pop();
            }
        }
        ln += 1;
        Ok(Some(ln - 1))
    };
    let header = samples_csv_header(study);
    match next_line(&mut buf)? {
        Some(_) if buf == header.trim_end() => {}
        _ => {
            return Err(bad(
                0,
                "header is not this afsmc's samples.csv header".into(),
            ))
        }
    }
    let np = PARAMS.len();
    let reps = study.replicates.max(1);
    let len = m.range[1] - m.range[0];
    let first_row = run.samples();
    let fields = 5 + np + METRIC_NAMES.len();
    let mut row = vec![0.0; np];
    let mut values = vec![0.0; METRIC_NAMES.len()];
    for (ci, c) in study.controllers.iter().enumerate() {
        let name = c.name.replace(',', ";");
        for kr in 0..len * reps {
            let (k, rep) = (kr / reps, kr % reps);
            let ln = next_line(&mut buf)?.ok_or_else(|| {
                bad(
                    0,
                    format!(
                        "fewer rows than the {} × {len} × {reps} expected",
                        study.controllers.len()
                    ),
                )
            })?;
            let f: Vec<&str> = buf.split(',').collect();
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
            for (j, s) in f[2..2 + np].iter().enumerate() {
                row[j] = num(s)?;
            }
            if ci == 0 && rep == 0 {
                run.push_row(&row);
            } else {
                let i = first_row + k;
                if (0..np).any(|j| row[j].to_bits() != run.param(i, j).to_bits()) {
                    return Err(bad(
                        ln,
                        format!("parameters differ from controller 0's first row of sample {id}"),
                    ));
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
            if !diverged {
                for (v, s) in values.iter_mut().zip(&f[4 + np..]) {
                    *v = num(s)?;
                }
            }
            run.push_record(ci, diverged, diverged_at, &values)
                .map_err(|e| format!("merge: the store of the joined run: {e}"))?;
        }
    }
    if let Some(ln) = next_line(&mut buf)? {
        return Err(bad(ln, "more rows than the manifest's range".into()));
    }
    check_size_hash(dir, m, bytes, hash.0)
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
        c.run.backend()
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
        let dir =
            std::env::temp_dir().join(format!("afsmc-shard-roundtrip-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        write_shard(&dir, &study, &run, 0, None, &|_| {}).unwrap();
        let back = combine(std::slice::from_ref(&dir), None, &|_, _| Keep::All)
            .unwrap()
            .run;
        assert_eq!(back.samples(), 9);
        for (k, m) in run.records[0].iter().enumerate() {
            assert_eq!(back.diverged(0, k), m.diverged);
            assert_eq!(back.diverged_at(0, k), m.diverged_at);
            for j in 0..PARAMS.len() {
                assert_eq!(back.param(k, j).to_bits(), run.rows[k][j].to_bits());
            }
            for name in METRIC_NAMES {
                assert_eq!(
                    back.value(0, k, name).unwrap().to_bits(),
                    m.get(name).unwrap().to_bits(),
                    "{name}"
                );
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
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
