//! `afsmc run` (whole study or one `--shard`) and `afsmc merge` into an output folder that is
//! always one consistent set ([`outdir::Staged`]), with checkpoints for `--resume`.
//!
//! A run splits its sample range into chunks ([`crate::run::plan::chunks`]); each finished
//! chunk is written as a shard folder `chunk-A-B` into the sibling `NAME.partial/`. At the
//! end the chunks are read back and joined by the same code as `afsmc merge`
//! ([`shard::combine`]), the outputs are written into the staging folder by the one report
//! writer ([`study_out::write_all`], or [`shard::write_shard`] for a shard) and swapped in, and
//! `NAME.partial/` is removed (renamed aside first, so a kill there leaves no half-removed
//! partial run). After a kill, `--resume` reruns only the chunks without a valid
//! `shard.json` whose `samples.csv` has the size and hash it records; since a chunk's records equal the same rows of an uninterrupted run
//! (every plant is simulated on its own), the result is the same run. A run of one chunk
//! writes no checkpoint (nothing would follow it) and keeps its records in memory.
//!
//! Memory stays bounded however long the run: a chunk holds at most
//! [`crate::run::plan::CHUNK_RECORDS`] records while it steps, and the joined run is a
//! [`mc::StoredRun`] that past [`crate::mc::store::spill_above`] records keeps in memory only
//! the metrics its statistics read run by run, the other columns in `NAME.partial/spill`
//! (a merge's beside its output folder), removed with the store.

use crate::mc;
use crate::mc::store::{Keep, RunData};
use crate::results::summary::{summarize, StudySummary};
use crate::run::outdir::{self, Staged};
use crate::run::plan::{chunks, fingerprint, ShardId};
use crate::run::shard;
use crate::run::study_out;
use crate::sim::Backend;
use crate::study::Study;
use anyhow::{bail, Context, Result};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// How a run is written.
#[derive(Debug, Clone)]
pub struct RunPlan {
    pub out: PathBuf,
    /// Run only this shard and write a shard folder.
    pub shard: Option<ShardId>,
    /// Continue the checkpoints in `OUT.partial/`.
    pub resume: bool,
    /// Samples per checkpoint chunk (`None`: [`crate::run::plan::CHUNK_PLANT_STEPS`]).
    pub chunk: Option<usize>,
    /// Samples of the step-size self-check of a whole run (0 skips it; the report says so).
    pub step_check: usize,
    /// The files of the table of samples (a shard always writes its csv, for the merge).
    pub format: super::study_out::SamplesFormat,
}

/// The checkpoint folder of a run into `out`: `out` + `.partial`, beside the folder a
/// symlinked `out` points to.
pub fn partial_dir(out: &Path) -> Result<PathBuf> {
    outdir::sibling(&outdir::resolve_out(out)?, "", ".partial")
}

/// What a finished run did.
pub struct RunDone {
    /// The summary (`None` for a shard, which has no report).
    pub summary: Option<StudySummary>,
    pub chunks_run: usize,
    pub chunks_resumed: usize,
}

/// Checks that need no simulation: `--out` usable (and its staging folder made), and no
/// partial run in the way unless resuming. Call before any work; returns the staging.
pub fn prepare(study: &Study, plan: &RunPlan) -> Result<Staged> {
    let staged = Staged::begin(&plan.out)?;
    let partial = partial_dir(&plan.out)?;
    if partial.is_file() {
        bail!(
            "{} is a file (the checkpoint folder of --out)",
            partial.display()
        );
    }
    if partial.is_dir() {
        let done = finished_chunks(&partial, study)?;
        if !plan.resume {
            bail!(
                "{} holds a partial run ({done} finished chunk(s)); continue it with \
                 --resume, or delete that folder to start over",
                partial.display()
            );
        }
    }
    Ok(staged)
}

/// Number of finished chunks in `partial` (erroring if they are of another study).
fn finished_chunks(partial: &Path, study: &Study) -> Result<usize> {
    let fp = fingerprint(study);
    let mut n = 0;
    for e in std::fs::read_dir(partial).with_context(|| format!("reading {}", partial.display()))? {
        let p = e?.path();
        if !p.join(shard::MANIFEST).is_file() {
            continue;
        }
        let m = shard::read_manifest(&p).map_err(anyhow::Error::msg)?;
        if m.fingerprint != fp {
            bail!(
                "{} holds a partial run of another study or seed or sample count ('{}', {}); \
                 delete it or use another --out",
                partial.display(),
                m.study,
                m.fingerprint
            );
        }
        n += 1;
    }
    Ok(n)
}

/// What [`run_to_folder`] has kept so far, for a message that must be true at any instant
/// (the interrupt handler's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEvent {
    /// `done` of the run's `total` checkpoint chunks are finished in the partial folder.
    Checkpoint { done: usize, total: usize },
    /// The new run is in place in the output folder.
    Committed,
}

/// The samples a run of `plan` covers (the whole study or its shard) and the checkpoint
/// chunks it writes: none for a run of one chunk, which nothing would follow, so it stays in
/// memory (a kill loses it either way) unless resuming.
fn checkpoint_chunks(study: &Study, plan: &RunPlan) -> (Range<usize>, Vec<Range<usize>>) {
    let n = study.samples;
    let range = plan.shard.map(|s| s.range(n)).unwrap_or(0..n);
    let mut c = chunks(study, range.clone(), plan.chunk);
    if c.len() <= 1 && !plan.resume {
        c.clear();
    }
    (range, c)
}

/// The checkpoint chunks a run of `plan` writes (0: one chunk, kept in memory, no
/// checkpoint).
pub fn chunk_count(study: &Study, plan: &RunPlan) -> usize {
    checkpoint_chunks(study, plan).1.len()
}

/// Run `study` (its `study.samples` samples, or one shard of them) on `backend` into
/// `staged` (from [`prepare`]) with checkpoints, then swap the output in. `on_event` hears
/// of every checkpoint and of the commit.
pub fn run_to_folder(
    study: &Study,
    backend: &dyn Backend,
    plan: &RunPlan,
    staged: Staged,
    progress: mc::Progress,
    log: &dyn Fn(&str),
    on_event: &dyn Fn(RunEvent),
) -> Result<RunDone> {
    let n = study.samples;
    let (range, plan_chunks) = checkpoint_chunks(study, plan);
    let partial = partial_dir(&plan.out)?;
    let fp = fingerprint(study);
    let total_chunks = plan_chunks.len();
    let per_sample = study.sim.steps * study.controllers.len() as u64;
    let total = range.len() as u64 * per_sample;
    // No checkpoints: the run stays in memory, nothing is written and read back.
    if plan_chunks.is_empty() {
        let run = mc::run_range(study, n, range.clone(), backend, progress)
            .context("simulation failed")?;
        let summary = finish(study, backend, &run, range.start, plan, &staged, log)?;
        let _lock = staged.commit()?;
        on_event(RunEvent::Committed);
        return Ok(RunDone {
            summary,
            chunks_run: 1,
            chunks_resumed: 0,
        });
    }
    std::fs::create_dir_all(&partial).with_context(|| format!("creating {}", partial.display()))?;
    let mut dirs = Vec::new();
    let (mut ran, mut kept) = (0, 0);
    for c in &plan_chunks {
        let dir = partial.join(format!("chunk-{}-{}", c.start, c.end));
        let done = match shard::read_manifest(&dir) {
            Ok(m) if m.fingerprint == fp && m.range == [c.start, c.end] => {
                // A chunk counts only with its csv whole (a kill can leave the manifest of
                // a chunk whose csv was being removed or rewritten).
                match shard::verify_csv(&dir, &m) {
                    Ok(()) => true,
                    Err(e) => {
                        log(&format!("checkpoint: {e}; running the chunk again"));
                        false
                    }
                }
            }
            _ => false,
        };
        if done {
            kept += 1;
            on_event(RunEvent::Checkpoint {
                done: kept + ran,
                total: total_chunks,
            });
        } else {
            if dir.exists() {
                std::fs::remove_dir_all(&dir)
                    .with_context(|| format!("removing the unfinished {}", dir.display()))?;
            }
            let base = (c.start - range.start) as u64 * per_sample;
            let run = mc::run_range(study, n, c.clone(), backend, &|d, _| {
                progress(base + d, total)
            })
            .context("simulation failed")?;
            shard::write_shard(&dir, study, &run, c.start, None, &|_| {})?;
            ran += 1;
            // Before the line: what a signal after it says must already count this chunk.
            on_event(RunEvent::Checkpoint {
                done: kept + ran,
                total: total_chunks,
            });
            log(&format!(
                "checkpoint: samples {}..{} done ({})",
                c.start,
                c.end,
                dir.display()
            ));
        }
        dirs.push(dir);
    }
    // A large run keeps only what its statistics read in memory, the rest in the partial
    // folder (removed with it).
    let spill = partial.join("spill");
    let keep = |s: &Study, records: u64| Keep::for_records(s, records, spill.clone());
    let joined = shard::combine(&dirs, Some(range.clone()), &keep).map_err(anyhow::Error::msg)?;
    let summary = finish(study, backend, &joined.run, range.start, plan, &staged, log)?;
    let lock = staged.commit()?;
    on_event(RunEvent::Committed);
    outdir::remove_partial(&partial, &lock)?;
    Ok(RunDone {
        summary,
        chunks_run: ran,
        chunks_resumed: kept,
    })
}

/// Write the run of samples `first..` into the staging folder: a shard folder, or (whole
/// study) what `afsmc run` writes.
fn finish(
    study: &Study,
    backend: &dyn Backend,
    run: &dyn RunData,
    first: usize,
    plan: &RunPlan,
    staged: &Staged,
    log: &dyn Fn(&str),
) -> Result<Option<StudySummary>> {
    Ok(match plan.shard {
        Some(s) => {
            shard::write_shard(staged.dir(), study, run, first, Some(s), log)?;
            None
        }
        None => {
            let summary = summarize_checked(study, run, plan.step_check, backend, log)?;
            study_out::write_all_as(study, run, &summary, staged.dir(), plan.format, log)?;
            Some(summary)
        }
    })
}

/// `afsmc merge`: check and join the shard folders `args` (or parents of them) and write
/// what `afsmc run` writes into `out`. Returns the summary and a one-line description.
pub fn merge(
    args: &[PathBuf],
    out: &Path,
    format: super::study_out::SamplesFormat,
    log: &dyn Fn(&str),
) -> Result<(Study, StudySummary, String)> {
    let dirs = shard::shard_dirs(args).map_err(anyhow::Error::msg)?;
    let out_abs = std::path::absolute(out).unwrap_or_else(|_| out.to_path_buf());
    for d in &dirs {
        let da = std::path::absolute(d).unwrap_or_else(|_| d.clone());
        if da.starts_with(&out_abs) {
            bail!(
                "--out: {} contains the shard {} (the output folder is replaced as a whole); \
                 name another folder",
                out.display(),
                d.display()
            );
        }
    }
    let staged = Staged::begin(out)?;
    // A large merge keeps only what its statistics read in memory, the rest beside the
    // output folder, removed when done. One name per output, used under its lock: a merge
    // killed by a signal (which exits at once) leaves it, and the next merge into the same
    // output replaces it.
    let spill = outdir::sibling(&outdir::resolve_out(out)?, ".", ".spill")?;
    if spill.exists() {
        std::fs::remove_dir_all(&spill)
            .with_context(|| format!("removing a killed merge's {}", spill.display()))?;
    }
    let keep = |s: &Study, records: u64| Keep::for_records(s, records, spill.clone());
    let joined = shard::combine(&dirs, None, &keep).map_err(anyhow::Error::msg)?;
    let what = shard::describe(&joined);
    // The self-check reruns samples 0..k in f64 on the CPU: the same numbers as the
    // unsharded run's, wherever the shards ran.
    // Subset simulations (their own seeded chains, no shard holds them) run here, on the
    // CPU: the same chains as on any backend (tests/subset.rs).
    let cpu = crate::sim::cpu::CpuBackend::new(crate::sim::cpu::Precision::simd());
    let summary = summarize_checked(
        &joined.study,
        &joined.run,
        mc::step_check::RUN_SAMPLES,
        &cpu,
        log,
    )?;
    study_out::write_all_as(
        &joined.study,
        &joined.run,
        &summary,
        staged.dir(),
        format,
        log,
    )?;
    staged.commit()?;
    Ok((joined.study, summary, what))
}

/// The study summary plus the step-size self-check on `k` samples (none with `k = 0`) and
/// the subset simulations of the `estimate = "subset"` specs (on `backend`).
fn summarize_checked(
    study: &Study,
    run: &dyn RunData,
    k: usize,
    backend: &dyn Backend,
    log: &dyn Fn(&str),
) -> Result<StudySummary> {
    let mut summary = summarize(study, run);
    let subset =
        mc::subset::run_all(study, backend, 1 << 16, log).context("subset simulation failed")?;
    summary.set_subset(study, subset);
    if k > 0 {
        let k = k.min(study.samples);
        log(&format!(
            "step-size self-check: {k} sample(s) in f64 at dt and dt/2"
        ));
        summary.step_check =
            Some(mc::step_check::self_check(study, k).context("step-size self-check")?);
    }
    Ok(summary)
}
