//! What the statistics and the report read of a run ([`RunData`]), and a compact store of
//! it for runs too large to hold as [`Metrics`] records ([`StoredRun`]).
//!
//! A [`StudyRun`] holds every record of a batch whole (its `Metrics`, its `PlantSpec`): the
//! outcome of one chunk, of `afsmc simulate`, of a small run. A [`StoredRun`] holds, per
//! sample, only the parameters that vary (a constant column is stored once), and per run the
//! divergence and the metric columns as f64 (the precision the host computed them in):
//! every metric in memory ([`Keep::All`]), or only the [`resident_metrics`] (the headline,
//! the key metrics and the specs' metrics, which the statistics read run by run) with every
//! other column spilled to a file of raw f64 that is read back one column at a time (a
//! metric's distribution) or a block of runs at a time (the samples' table). Which store a
//! run's statistics came from does not change a number of them (tests/store.rs).
//!
//! What a run keeps per record, with `Keep::Spill`: 1 byte of divergence, 8 per resident
//! metric; per sample 8 per varying parameter.

use super::StudyRun;
use crate::model::PlantSpec;
use crate::sim::metrics::METRIC_NAMES;
use crate::sim::Metrics;
use crate::study::Study;
use std::collections::HashMap;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The index of a metric in [`METRIC_NAMES`] (the columns of samples.csv).
pub fn metric_index(name: &str) -> Option<usize> {
    static INDEX: OnceLock<HashMap<&'static str, usize>> = OnceLock::new();
    INDEX
        .get_or_init(|| {
            METRIC_NAMES
                .iter()
                .enumerate()
                .map(|(i, n)| (*n, i))
                .collect()
        })
        .get(name)
        .copied()
}

/// Every metric of a block of runs of one controller, column by column.
pub struct Block {
    /// The first run of the block.
    pub start: usize,
    /// `cols[m][k - start]`: metric `METRIC_NAMES[m]` of run `k` (NaN: the run diverged).
    pub cols: Vec<Vec<f64>>,
}

impl Block {
    /// Metric `m` (an index into [`METRIC_NAMES`]) of run `k`.
    pub fn get(&self, k: usize, m: usize) -> f64 {
        self.cols[m][k - self.start]
    }
}

/// A run's samples and records as the statistics, the report and the table of samples read
/// them. Runs are sample-major: run `k` is sample `k / R`, replicate `k % R`.
pub trait RunData: Sync {
    /// Samples (rows of the design).
    fn samples(&self) -> usize;
    /// Runs per sample (≥ 1).
    fn replicates(&self) -> usize;
    /// Parameter `j` (of [`crate::study::PARAMS`]) of sample `i`.
    fn param(&self, i: usize, j: usize) -> f64;
    /// Whether controller `ci`'s run `k` diverged.
    fn diverged(&self, ci: usize, k: usize) -> bool;
    /// When it diverged, s.
    fn diverged_at(&self, ci: usize, k: usize) -> Option<f64>;
    /// Metric `name` of controller `ci`'s run `k`; `None` when the run diverged or the name
    /// is no metric.
    fn value(&self, ci: usize, k: usize, name: &str) -> Option<f64>;
    /// The plant of run `k` (`study`: the study this is a run of).
    fn plant(&self, study: &Study, k: usize) -> PlantSpec;
    /// The backend (and, for a joined run, which samples ran where).
    fn backend(&self) -> &str;
    /// Seconds of the batches.
    fn seconds(&self) -> f64;

    /// Metric `name` of every run of controller `ci` (NaN where one diverged or lacks it).
    fn column(&self, ci: usize, name: &str) -> std::io::Result<Vec<f64>> {
        Ok((0..self.runs())
            .map(|k| self.value(ci, k, name).unwrap_or(f64::NAN))
            .collect())
    }

    /// Every metric of controller `ci`'s runs `range`.
    fn block(&self, ci: usize, range: Range<usize>) -> std::io::Result<Block> {
        Ok(Block {
            start: range.start,
            cols: METRIC_NAMES
                .iter()
                .map(|m| {
                    range
                        .clone()
                        .map(|k| self.value(ci, k, m).unwrap_or(f64::NAN))
                        .collect()
                })
                .collect(),
        })
    }

    /// Runs per controller: samples × replicates.
    fn runs(&self) -> usize {
        self.samples() * self.replicates()
    }

    /// The sample of run `k`.
    fn sample_of(&self, k: usize) -> usize {
        k / self.replicates()
    }

    /// The replicate of run `k`.
    fn replicate_of(&self, k: usize) -> usize {
        k % self.replicates()
    }

    /// The runs of sample `i`.
    fn runs_of(&self, i: usize) -> Range<usize> {
        let r = self.replicates();
        i * r..(i + 1) * r
    }

    /// Every parameter of sample `i`.
    fn row(&self, i: usize) -> Vec<f64> {
        (0..crate::study::PARAMS.len())
            .map(|j| self.param(i, j))
            .collect()
    }

    /// Controller `ci`'s values of `metric` on sample `i`, one per replicate that did not
    /// diverge and has a finite value.
    fn replicate_values(&self, ci: usize, i: usize, metric: &str) -> Vec<f64> {
        self.runs_of(i)
            .filter_map(|k| self.value(ci, k, metric).filter(|v| v.is_finite()))
            .collect()
    }

    /// The plant mean of `metric` under controller `ci` on sample `i`: the mean over its
    /// replicates that did not diverge (the value itself without replicates); `None` when
    /// every replicate diverged or lacks the metric.
    fn plant_mean(&self, ci: usize, i: usize, metric: &str) -> Option<f64> {
        let v = self.replicate_values(ci, i, metric);
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }

    /// True when some replicate of sample `i` diverged under controller `ci`.
    fn sample_diverged(&self, ci: usize, i: usize) -> bool {
        self.runs_of(i).any(|k| self.diverged(ci, k))
    }
}

impl RunData for StudyRun {
    fn samples(&self) -> usize {
        self.rows.len()
    }
    fn replicates(&self) -> usize {
        self.replicates
    }
    fn param(&self, i: usize, j: usize) -> f64 {
        self.rows[i][j]
    }
    fn diverged(&self, ci: usize, k: usize) -> bool {
        self.records[ci][k].diverged
    }
    fn diverged_at(&self, ci: usize, k: usize) -> Option<f64> {
        self.records[ci][k].diverged_at
    }
    fn value(&self, ci: usize, k: usize, name: &str) -> Option<f64> {
        let r: &Metrics = &self.records[ci][k];
        if r.diverged {
            None
        } else {
            r.get(name)
        }
    }
    fn plant(&self, _study: &Study, k: usize) -> PlantSpec {
        self.plants[k]
    }
    fn backend(&self) -> &str {
        &self.backend
    }
    fn seconds(&self) -> f64 {
        self.seconds
    }
    fn row(&self, i: usize) -> Vec<f64> {
        self.rows[i].clone()
    }
}

/// The metrics a spilled [`StoredRun`] keeps in memory: those the statistics read run by
/// run (the headline, the key metrics, the specs' metrics); the others are read a column at
/// a time.
pub fn resident_metrics(study: &Study) -> Vec<usize> {
    let mut v: Vec<usize> = super::key_metrics(&study.headline)
        .iter()
        .map(String::as_str)
        .chain(study.specs.iter().map(|s| s.metric.as_str()))
        .filter_map(metric_index)
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// Records (runs × controllers) above which a joined run spills its non-resident metrics
/// to disk: below, every column in memory costs at most about 450 MB.
pub const SPILL_ABOVE: u64 = 1 << 20;

/// [`SPILL_ABOVE`], or the environment's `AFSMC_SPILL_ABOVE` (records; 0 spills every
/// run: how the tests run the spilled store through the binary on a small study).
pub fn spill_above() -> u64 {
    std::env::var("AFSMC_SPILL_ABOVE")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(SPILL_ABOVE)
}

/// What a [`StoredRun`] keeps in memory.
#[derive(Debug, Clone)]
pub enum Keep {
    /// Every metric.
    All,
    /// The metrics `resident` (indices into [`METRIC_NAMES`]); the others go to files in the
    /// folder `dir` (made, and removed with the store).
    Spill { dir: PathBuf, resident: Vec<usize> },
}

impl Keep {
    /// [`Keep::All`] for a run of at most [`spill_above`] records, else a spill into `dir`.
    pub fn for_records(study: &Study, records: u64, dir: PathBuf) -> Keep {
        if records <= spill_above() {
            Keep::All
        } else {
            Keep::Spill {
                dir,
                resident: resident_metrics(study),
            }
        }
    }
}

/// The parameters of the samples, a column per parameter, a constant one stored once.
#[derive(Debug, Default)]
struct Params {
    n: usize,
    /// Samples expected (the capacity of a column made).
    expect: usize,
    /// The first sample's row.
    base: Vec<f64>,
    /// The column of parameter `j` once some sample's value differs from `base[j]`.
    cols: Vec<Option<Vec<f64>>>,
}

impl Params {
    fn push(&mut self, row: &[f64]) {
        if self.n == 0 {
            self.base = row.to_vec();
            self.cols = vec![None; row.len()];
        }
        for (j, &v) in row.iter().enumerate() {
            match &mut self.cols[j] {
                Some(c) => c.push(v),
                None if v.to_bits() != self.base[j].to_bits() => {
                    let mut c = Vec::with_capacity(self.expect.max(self.n + 1));
                    c.resize(self.n, self.base[j]);
                    c.push(v);
                    self.cols[j] = Some(c);
                }
                None => {}
            }
        }
        self.n += 1;
    }

    fn get(&self, i: usize, j: usize) -> f64 {
        match &self.cols[j] {
            Some(c) => c[i],
            None => self.base[j],
        }
    }
}

/// One controller's runs.
#[derive(Debug, Default)]
struct Kept {
    diverged: Vec<bool>,
    /// Only the runs that diverged.
    diverged_at: HashMap<usize, f64>,
    /// Per metric: its column in memory, or `None` when spilled.
    cols: Vec<Option<Vec<f64>>>,
    /// The spilled columns' files (while being written).
    writers: Vec<Option<BufWriter<std::fs::File>>>,
}

/// The spill folder, removed when the store is dropped.
#[derive(Debug)]
struct SpillDir(PathBuf);

impl Drop for SpillDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A run's samples and records in columns (see the module docs), built one sample and one
/// record at a time ([`StoredRun::push_row`], [`StoredRun::push_record`]).
#[derive(Debug)]
pub struct StoredRun {
    /// The global id of sample 0 (keyed noise depends on it).
    first: usize,
    replicates: usize,
    params: Params,
    ctrl: Vec<Kept>,
    spill: Option<SpillDir>,
    pub backend: String,
    pub seconds: f64,
}

fn spill_file(dir: &Path, ci: usize, m: usize) -> PathBuf {
    dir.join(format!("c{ci}-m{m}.f64"))
}

impl StoredRun {
    /// An empty store of `study`'s runs from sample `first` on, for `controllers`
    /// controllers.
    pub fn new(study: &Study, first: usize, keep: &Keep) -> std::io::Result<Self> {
        let nc = study.controllers.len();
        let nm = METRIC_NAMES.len();
        let (spill, resident) = match keep {
            Keep::All => (None, (0..nm).collect::<Vec<_>>()),
            Keep::Spill { dir, resident } => {
                if dir.exists() {
                    std::fs::remove_dir_all(dir)?;
                }
                std::fs::create_dir_all(dir)?;
                (Some(SpillDir(dir.clone())), resident.clone())
            }
        };
        let mut ctrl = Vec::with_capacity(nc);
        for ci in 0..nc {
            let mut k = Kept::default();
            for m in 0..nm {
                if resident.contains(&m) {
                    k.cols.push(Some(Vec::new()));
                    k.writers.push(None);
                } else {
                    let dir = &spill.as_ref().expect("a spill folder").0;
                    let f = std::fs::File::create(spill_file(dir, ci, m))?;
                    k.cols.push(None);
                    k.writers.push(Some(BufWriter::with_capacity(1 << 16, f)));
                }
            }
            ctrl.push(k);
        }
        Ok(StoredRun {
            first,
            replicates: study.replicates.max(1),
            params: Params::default(),
            ctrl,
            spill,
            backend: String::new(),
            seconds: 0.0,
        })
    }

    /// Make room for `samples` samples (their runs, every controller's), so that the
    /// columns hold what they are given and no more (a growing one would hold up to twice).
    pub fn reserve(&mut self, samples: usize) {
        let runs = samples * self.replicates;
        self.params.expect = samples;
        for c in &mut self.ctrl {
            c.diverged
                .reserve_exact(runs.saturating_sub(c.diverged.len()));
            for col in c.cols.iter_mut().flatten() {
                col.reserve_exact(runs.saturating_sub(col.len()));
            }
        }
    }

    /// Append the next sample's parameters.
    pub fn push_row(&mut self, row: &[f64]) {
        self.params.push(row);
    }

    /// Append controller `ci`'s next run: its divergence and its metrics in
    /// [`METRIC_NAMES`]' order (ignored when it diverged).
    pub fn push_record(
        &mut self,
        ci: usize,
        diverged: bool,
        diverged_at: Option<f64>,
        values: &[f64],
    ) -> std::io::Result<()> {
        let c = &mut self.ctrl[ci];
        let k = c.diverged.len();
        c.diverged.push(diverged);
        if let Some(t) = diverged_at {
            c.diverged_at.insert(k, t);
        }
        for (m, &v) in values.iter().enumerate() {
            let v = if diverged { f64::NAN } else { v };
            match (&mut c.cols[m], &mut c.writers[m]) {
                (Some(col), _) => col.push(v),
                (None, Some(w)) => w.write_all(&v.to_le_bytes())?,
                (None, None) => unreachable!("a column is kept or spilled"),
            }
        }
        Ok(())
    }

    /// Append a record of a batch.
    pub fn push_metrics(&mut self, ci: usize, r: &Metrics) -> std::io::Result<()> {
        let values: Vec<f64> = METRIC_NAMES
            .iter()
            .map(|m| r.get(m).unwrap_or(f64::NAN))
            .collect();
        self.push_record(ci, r.diverged, r.diverged_at, &values)
    }

    /// Flush the spilled columns: call once every record is in, before reading.
    pub fn finish(&mut self) -> std::io::Result<()> {
        for c in &mut self.ctrl {
            for w in c.writers.iter_mut() {
                if let Some(mut f) = w.take() {
                    f.flush()?;
                }
            }
        }
        Ok(())
    }

    /// Whether some columns are on disk.
    pub fn spilled(&self) -> bool {
        self.spill.is_some()
    }

    /// Bytes of the store's columns in memory (its parameters and resident metrics), for
    /// the estimate of a run's memory.
    pub fn resident_bytes(&self) -> usize {
        let p: usize = self
            .params
            .cols
            .iter()
            .flatten()
            .map(|c| c.capacity() * 8)
            .sum();
        let r: usize = self
            .ctrl
            .iter()
            .map(|c| {
                c.diverged.capacity()
                    + c.cols
                        .iter()
                        .flatten()
                        .map(|v| v.capacity() * 8)
                        .sum::<usize>()
            })
            .sum();
        p + r
    }

    /// Read runs `range` of spilled metric `m` of controller `ci`.
    fn read_spilled(&self, ci: usize, m: usize, range: Range<usize>) -> std::io::Result<Vec<f64>> {
        debug_assert!(self.ctrl[ci].writers[m].is_none(), "read before finish");
        let dir = &self.spill.as_ref().expect("spilled").0;
        let mut f = std::fs::File::open(spill_file(dir, ci, m))?;
        f.seek(SeekFrom::Start(range.start as u64 * 8))?;
        let mut bytes = vec![0u8; range.len() * 8];
        f.read_exact(&mut bytes)?;
        Ok(bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
            .collect())
    }
}

impl RunData for StoredRun {
    fn samples(&self) -> usize {
        self.params.n
    }
    fn replicates(&self) -> usize {
        self.replicates
    }
    fn param(&self, i: usize, j: usize) -> f64 {
        self.params.get(i, j)
    }
    fn diverged(&self, ci: usize, k: usize) -> bool {
        self.ctrl[ci].diverged[k]
    }
    fn diverged_at(&self, ci: usize, k: usize) -> Option<f64> {
        self.ctrl[ci].diverged_at.get(&k).copied()
    }
    fn value(&self, ci: usize, k: usize, name: &str) -> Option<f64> {
        let m = metric_index(name)?;
        let c = &self.ctrl[ci];
        if c.diverged[k] {
            return None;
        }
        match &c.cols[m] {
            Some(col) => Some(col[k]),
            // A spilled metric read run by run: correct, but a seek per value (the
            // statistics read these a column at a time).
            None => self.read_spilled(ci, m, k..k + 1).ok().map(|v| v[0]),
        }
    }
    fn plant(&self, study: &Study, k: usize) -> PlantSpec {
        let i = self.sample_of(k);
        study.run_plants(self.first + i, &self.row(i))[self.replicate_of(k)]
    }
    fn backend(&self) -> &str {
        &self.backend
    }
    fn seconds(&self) -> f64 {
        self.seconds
    }
    fn column(&self, ci: usize, name: &str) -> std::io::Result<Vec<f64>> {
        let Some(m) = metric_index(name) else {
            return Ok(vec![f64::NAN; self.runs()]);
        };
        match &self.ctrl[ci].cols[m] {
            Some(col) => Ok(col.clone()),
            None => self.read_spilled(ci, m, 0..self.runs()),
        }
    }
    fn block(&self, ci: usize, range: Range<usize>) -> std::io::Result<Block> {
        let cols = (0..METRIC_NAMES.len())
            .map(|m| match &self.ctrl[ci].cols[m] {
                Some(col) => Ok(col[range.clone()].to_vec()),
                None => self.read_spilled(ci, m, range.clone()),
            })
            .collect::<std::io::Result<Vec<_>>>()?;
        Ok(Block {
            start: range.start,
            cols,
        })
    }
}

/// A batch's run as a store (every record pushed; `keep` says what stays in memory).
pub fn store_of(
    study: &Study,
    run: &StudyRun,
    first: usize,
    keep: &Keep,
) -> std::io::Result<StoredRun> {
    let mut s = StoredRun::new(study, first, keep)?;
    s.reserve(run.samples());
    for r in &run.rows {
        s.push_row(r);
    }
    for (ci, recs) in run.records.iter().enumerate() {
        for r in recs {
            s.push_metrics(ci, r)?;
        }
    }
    s.finish()?;
    s.backend = run.backend.clone();
    s.seconds = run.seconds;
    Ok(s)
}
