//! The results of a run: the data model that `merge`, the reports and any other reader of an
//! output folder share.
//!
//! - [`summary`]: the summary of a run ([`summary::StudySummary`]) and [`summary::summarize`].
//! - [`samples`]: `samples.csv`, one row per (controller, sample).
//! - [`columns`]: `samples.columns.json`, the unit and meaning of each csv column.
//! - [`table`]: the same table (and a replayed plant's trace) as typed columns.
//! - [`parquet`]: `samples.parquet`, those columns in a Parquet file.
//! - [`json`]: `summary.json` (summary, replays, provenance; `null` for a missing statistic).
//! - [`replay`]: the f64 replays of the picked plants as summary.json stores them.
//! - [`units`]: a metric's and a parameter's unit and meaning (SI and the report's).
//! - [`verdict`]: each spec's PASS / FAIL / UNDECIDED against its `max_probability`.
//! - [`provenance`]: version, commit, date, backend and command line of every output.

pub mod columns;
pub mod json;
pub mod parquet;
pub mod provenance;
pub mod replay;
pub mod samples;
pub mod summary;
pub mod table;
pub mod units;
pub mod verdict;
