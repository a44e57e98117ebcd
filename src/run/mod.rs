//! A command's job end to end: the plan of a run (shards, checkpoint chunks, the study's
//! fingerprint), the run into an output folder with checkpoints and `--resume`, shard
//! folders and `merge`, the output folder swapped in as one consistent set, and progress.
//!
//! - [`plan`]: which slice of the sample range a shard runs, checkpoint chunks, fingerprint.
//! - [`checkpoint`]: `afsmc run` (whole study or one `--shard`) and `afsmc merge`.
//! - [`estimate`]: what a run will take (csv size, peak memory, time), said before it starts.
//! - [`shard`]: writing and reading shard folders, joining them.
//! - [`outdir`]: the output folder, staged and swapped in whole.
//! - [`study_out`]: a study's output folder: every file written, the figures rendered.
//! - [`replay`]: the f64 replays with traces of the picked plants (summary.json, report).
//! - [`progress`]: the progress bar the CLI draws.
//! - [`reproduce`]: `afsmc reproduce`, the paper's section 4 into an output folder.
//! - [`tune`]: `afsmc tune`, the search, the validation and the tune folder.

pub mod checkpoint;
pub mod estimate;
pub mod outdir;
pub mod plan;
pub mod progress;
pub mod replay;
pub mod reproduce;
pub mod shard;
pub mod study_out;
pub mod tune;
