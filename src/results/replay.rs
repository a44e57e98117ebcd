//! The f64 replays of a run's picked plants as `summary.json` stores them (`worst_replay`):
//! per controller the median plant and the picks
//! ([`ControllerSummary::replay`](super::summary::ControllerSummary::replay)), each with its
//! batch and replay values and, for a diverged replay, where it diverged. The replays
//! themselves are run by `run::replay`.

use crate::sim::diverge::Divergence;
use crate::sim::TracePoint;
use serde::Serialize;

/// One plant replayed in f64 on the CPU with a full trace.
#[derive(Debug, Clone, Serialize)]
pub struct CaseReplay {
    /// Sample id (row of `samples.csv`); `None` for the median plant.
    pub sample: Option<usize>,
    /// The headline metric of the batch run (`None` for the median plant).
    pub batch_value: Option<f64>,
    /// The headline metric of the f64 replay (`None` if the replay diverged).
    pub replay_value: Option<f64>,
    /// `|replay − batch| / |replay|` (0 when both are 0).
    pub rel_diff: Option<f64>,
    pub diverged: bool,
    pub diverged_at: Option<f64>,
    /// The trace, up to the divergence for a diverged replay (cut before its first
    /// non-finite point, so every value in it is finite).
    #[serde(skip)]
    pub trace: Vec<TracePoint>,
    // Why the plant is replayed, and where its replay diverged.
    /// Why this plant is replayed: `"headline"`, `"spec: <label>"` for each spec it is the
    /// worst plant of, `"diverged"` (one of the first diverged plants); empty for the median
    /// plant.
    pub labels: Vec<String>,
    /// Where and why the f64 replay diverged (step, time, joint, check); `None` when it
    /// did not.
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
