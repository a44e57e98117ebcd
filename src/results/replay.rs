//! The replays of a run's picked plants as `summary.json` stores them (`worst_replay`): per
//! controller the median plant and the picks
//! ([`ControllerSummary::replay`](super::summary::ControllerSummary::replay)), each replayed
//! in the batch's own arithmetic (so that its trace is the run that was counted) and checked
//! against an f64 replay metric by metric, and, for a diverged replay, where it diverged.
//! The replays themselves are run by `run::replay`.

use crate::sim::diverge::Divergence;
use crate::sim::TracePoint;
use serde::Serialize;

/// Largest number of points kept in one replay trace (the trace step is raised to fit: a
/// bin of the peak-detecting trace gives up to four points).
pub const MAX_TRACE_POINTS: u64 = 50_000;

/// The bin of a replay's peak-detecting trace, in steps: the study's `trace_every`, raised
/// so that the trace keeps at most [`MAX_TRACE_POINTS`].
pub fn trace_step(study: &crate::study::Study) -> u64 {
    study
        .trace_every
        .max(study.sim.steps.div_ceil(MAX_TRACE_POINTS / 4))
        .max(1)
}

/// The f64 check's relative difference above which a loop counts as sensitive to round-off
/// (f32 rounding alone moves a smooth loop's metrics by about 10⁻⁶).
pub const ROUND_OFF_SENSITIVE: f64 = 1e-3;

/// One metric of a replayed run: the batch's value, the replay's (batch arithmetic) and the
/// f64 check's, with their relative differences from the batch.
#[derive(Debug, Clone, Serialize)]
pub struct MetricCheck {
    pub metric: String,
    pub batch: Option<f64>,
    pub replay: Option<f64>,
    pub f64: Option<f64>,
    /// `|replay − batch| / max(|replay|, |batch|)` (0 when both are 0).
    pub replay_rel: Option<f64>,
    /// `|f64 − batch| / max(|f64|, |batch|)`.
    pub f64_rel: Option<f64>,
}

/// One plant replayed on the CPU with a full trace.
#[derive(Debug, Clone, Serialize)]
pub struct CaseReplay {
    /// Sample id (row of `samples.csv`); `None` for the median plant.
    pub sample: Option<usize>,
    /// The noise replicate of the sample (0 without replicates and for the median plant).
    pub replicate: usize,
    /// The arithmetic of the replay and its trace: the batch's own precision on the CPU
    /// (`f64`, `f32`, `f32x8`, `f32x16`; `f32` for a GPU batch, whose own rounding the CPU
    /// twin does not reproduce bit for bit).
    pub arithmetic: String,
    /// True when `arithmetic` is the batch's own (a CPU batch): the replay is then the run
    /// that was counted, bit for bit.
    pub exact: bool,
    /// The headline metric of the batch run (`None` for the median plant).
    pub batch_value: Option<f64>,
    /// The headline metric of the replay (`None` if the replay diverged).
    pub replay_value: Option<f64>,
    /// `|replay − batch| / max(|replay|, |batch|)` (0 when both are 0).
    pub rel_diff: Option<f64>,
    /// The headline metric of the f64 check (`None` when it diverged or was not run: the
    /// median plant, or an f64 batch, whose replay is the check).
    pub f64_value: Option<f64>,
    /// The f64 check's relative difference from the batch, headline.
    pub f64_rel_diff: Option<f64>,
    /// The key and spec metrics, batch vs replay vs f64 check (empty for the median plant).
    pub checks: Vec<MetricCheck>,
    /// The largest f64-check relative difference over every metric, and its metric.
    pub f64_worst: Option<(String, f64)>,
    /// True when the f64 check of a key or spec metric differs by more than
    /// [`ROUND_OFF_SENSITIVE`]: the loop amplifies round-off, so this plant's values are one
    /// realization of its arithmetic, not a function of its parameters.
    pub round_off_sensitive: bool,
    pub diverged: bool,
    pub diverged_at: Option<f64>,
    /// The trace, up to the divergence for a diverged replay (cut before its first
    /// non-finite point, so every value in it is finite).
    #[serde(skip)]
    pub trace: Vec<TracePoint>,
    /// How often the applied torque reversed over the replay: a law in a period-2 cycle
    /// flips at nearly every control tick.
    pub switching: crate::sim::Switching,
    /// Every step of a 10 ms window from the middle of the horizon (the zoom figure).
    #[serde(skip)]
    pub zoom: Vec<TracePoint>,
    // Why the plant is replayed, and where its replay diverged.
    /// Why this plant is replayed: `"headline"`, `"spec: <label>"` for each spec it is the
    /// worst plant of, `"diverged"` (one of the first diverged plants); empty for the median
    /// plant.
    pub labels: Vec<String>,
    /// Where and why the replay diverged (step, time, joint, check); `None` when it did
    /// not.
    pub divergence: Option<Divergence>,
}

/// The replays of one controller: the median plant (every distribution at its median, which
/// is not the paper's nominal robot when a distribution is not centred on it) and its worst
/// cases.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerReplay {
    pub controller: String,
    pub median_plant: CaseReplay,
    pub worst: Vec<CaseReplay>,
}
