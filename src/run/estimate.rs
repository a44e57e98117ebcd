//! What a run will take, said before it starts: the size of its `samples.csv`, its peak
//! memory and the time its stepping takes. `afsmc run` prints it before a run of at least
//! [`ESTIMATE_ABOVE`] records, and `afsmc run --estimate` prints it and stops.

use crate::mc::{run_rows, StudyRun};
use crate::sim::{Backend, SimError};
use crate::study::sample::sample_row;
use crate::study::Study;

/// Records (runs × controllers) from which `afsmc run` says what it will take first.
pub const ESTIMATE_ABOVE: u64 = 1_000_000;

/// Resident memory of a checkpoint chunk's batch per record (run × controller) while it
/// steps and is written (its plants, metrics and rows), bytes.
pub const BATCH_BYTES_PER_RECORD: f64 = 700.0;

/// Resident memory per record of the summary's working columns at their largest (a metric's
/// column, its non-diverged values, the sensitivities' ranks, the figures' values), bytes.
pub const SUMMARY_BYTES_PER_RECORD: f64 = 44.0;

/// Resident memory of a run besides its batch, its store and its summary: the program, the
/// thread pool, the report's figures, bytes. With [`BATCH_BYTES_PER_RECORD`] and
/// [`SUMMARY_BYTES_PER_RECORD`] fitted to `afsmc run` of paper-mc at 100 steps, which
/// peaked at 0.74 GB with 10⁶ samples and 2.02 GB with 10⁷ (BENCHMARKS.md, "Bounded
/// memory at 10⁶ and 10⁷ samples").
pub const BASE_BYTES: f64 = 100e6;

/// The bytes a run's joined store holds in memory ([`crate::mc::StoredRun`]) for `samples`
/// samples of `study`: per record its divergence and the metrics it keeps (every one up to
/// [`crate::mc::store::spill_above`] records, else only the resident ones), per sample its
/// varying parameters.
pub fn store_bytes(study: &Study, samples: usize) -> f64 {
    let records = records(study, samples);
    let kept = if records <= crate::mc::store::spill_above() {
        crate::sim::metrics::METRIC_NAMES.len()
    } else {
        crate::mc::store::resident_metrics(study).len()
    };
    records as f64 * (1.0 + 8.0 * kept as f64) + samples as f64 * 8.0 * study.varying().len() as f64
}

/// The peak resident memory of `afsmc run` of `samples` samples of `study`: one checkpoint
/// chunk's batch at a time, the joined store, the summary's working columns, the rest
/// ([`BASE_BYTES`]).
pub fn peak_bytes(study: &Study, samples: usize) -> f64 {
    let chunk = crate::run::plan::chunks(study, 0..samples, None)
        .first()
        .map_or(0, |c| c.len());
    BASE_BYTES
        + BATCH_BYTES_PER_RECORD * records(study, chunk) as f64
        + store_bytes(study, samples)
        + SUMMARY_BYTES_PER_RECORD * records(study, samples) as f64
}

/// Samples of the calibration runs, and their steps at most.
const CALIBRATION_SAMPLES: usize = 1024;
const CALIBRATION_STEPS: u64 = 400;

/// What a run of `records` records will take.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Runs × controllers.
    pub records: u64,
    /// Plant-steps of the whole run.
    pub plant_steps: f64,
    /// `samples.csv`, bytes.
    pub csv_bytes: f64,
    /// Peak resident memory, bytes.
    pub peak_bytes: f64,
    /// Plant-steps per second of the whole run, its per-record costs included.
    pub rate: f64,
    /// The run's batches, seconds (the report and the replays come on top).
    pub seconds: f64,
}

/// The estimate for `samples` samples of `study` on `backend`, from calibration runs of
/// [`CALIBRATION_SAMPLES`] random rows (their csv bytes per record do not depend on the
/// design). The time is `a · records + b · plant-steps`: the cost per record (building the
/// plant, its metrics) and per plant-step, from runs of the same rows over
/// [`CALIBRATION_STEPS`] / 8 and [`CALIBRATION_STEPS`] steps (fewer when the study has
/// fewer), after a small run that takes the one-off costs (thread pool, GPU pipeline).
pub fn estimate(
    study: &Study,
    samples: usize,
    backend: &dyn Backend,
) -> Result<Estimate, SimError> {
    let k = samples.clamp(1, CALIBRATION_SAMPLES);
    let timed = |steps: u64, k: usize| -> Result<(StudyRun, f64, f64), SimError> {
        let mut cal = study.clone();
        cal.sim.steps = steps;
        cal.sim.horizon = steps as f64 * cal.sim.dt;
        cal.sensitivity = None;
        let rows = (0..k)
            .map(|i| sample_row(&cal.dists, i, cal.seed))
            .collect();
        let t = std::time::Instant::now();
        let run = run_rows(&cal, 0, rows, backend, &|_, _| {})?;
        let records = (run.plants.len() * cal.controllers.len()) as f64;
        Ok((run, records, t.elapsed().as_secs_f64()))
    };
    let long = study.sim.steps.clamp(1, CALIBRATION_STEPS);
    let short = (long / 8).max(1);
    timed(short, k.min(16))?;
    let (_, records, t_short) = timed(short, k)?;
    let (run, _, t_long) = timed(long, k)?;
    // Per plant-step and per record; a negative difference (noise) falls back to the long run
    // as one rate.
    let (per_step, per_record) = if long > short && t_long > t_short {
        let b = (t_long - t_short) / (records * (long - short) as f64);
        (b, (t_short / records - b * short as f64).max(0.0))
    } else {
        (t_long / (records * long as f64), 0.0)
    };
    Ok(from_calibration(study, samples, &run, per_step, per_record))
}

/// [`estimate`] from a calibration run `cal` of the study and the measured seconds per
/// plant-step and per record.
pub fn from_calibration(
    study: &Study,
    samples: usize,
    cal: &StudyRun,
    per_step: f64,
    per_record: f64,
) -> Estimate {
    let records = records(study, samples);
    use crate::results::samples::{samples_csv, samples_csv_header};
    let body = samples_csv(study, cal).len() - samples_csv_header(study).len();
    let per_row = body as f64 / (cal.runs() * study.controllers.len()).max(1) as f64;
    let plant_steps = records as f64 * study.sim.steps as f64;
    let seconds = per_step * plant_steps + per_record * records as f64;
    Estimate {
        records,
        plant_steps,
        csv_bytes: per_row * records as f64,
        peak_bytes: peak_bytes(study, samples),
        rate: plant_steps / seconds.max(1e-12),
        seconds,
    }
}

/// Records (runs × controllers) of `samples` samples of `study`.
pub fn records(study: &Study, samples: usize) -> u64 {
    samples as u64 * study.replicates.max(1) as u64 * study.controllers.len() as u64
}

/// Available memory (`MemAvailable` of /proc/meminfo), bytes, where the system says.
pub fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// `1.2 GB`, `340 MB`.
fn bytes(b: f64) -> String {
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else {
        format!("{:.0} MB", (b / 1e6).max(1.0))
    }
}

/// `45 s`, `12 min`, `3.5 h`.
fn duration(s: f64) -> String {
    if s < 120.0 {
        format!("{:.0} s", s.max(1.0))
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

impl Estimate {
    /// One line for the terminal; with `available` memory, a warning when the peak exceeds it.
    pub fn line(&self, backend: &str, available: Option<f64>) -> String {
        let mut s = format!(
            "this run holds {} records (runs × controllers): samples.csv about {}, peak memory about {}, its batches about {} ({:.2e} plant-steps at {:.2e}/s on {backend}, from short runs just now)",
            self.records,
            bytes(self.csv_bytes),
            bytes(self.peak_bytes),
            duration(self.seconds),
            self.plant_steps,
            self.rate,
        );
        if let Some(a) = available.filter(|a| *a < self.peak_bytes) {
            s += &format!(
                "; warning: that is more memory than is available here ({}): run it in shards (--shard K/N)",
                bytes(a)
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_says_sizes_and_times_in_units_a_reader_takes_in() {
        let e = Estimate {
            records: 10_000_000,
            plant_steps: 1e9,
            csv_bytes: 1.216e10,
            peak_bytes: 2.52e10,
            rate: 3.6e7,
            seconds: 1e9 / 3.6e7,
        };
        let l = e.line("cpu-f32x8", Some(2.3e10));
        assert!(l.contains("10000000 records"), "{l}");
        assert!(l.contains("samples.csv about 12.2 GB"), "{l}");
        assert!(l.contains("peak memory about 25.2 GB"), "{l}");
        assert!(l.contains("its batches about 28 s"), "{l}");
        assert!(
            l.contains("more memory than is available here (23.0 GB)"),
            "{l}"
        );
        assert!(!e.line("cpu", Some(3e10)).contains("warning"));
        assert_eq!(duration(7200.0 * 1.75), "3.5 h");
        assert_eq!(duration(600.0), "10 min");
        assert_eq!(bytes(3.4e8), "340 MB");
    }
}
