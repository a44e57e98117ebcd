//! The results of a run: the data model that `merge`, the reports and any other reader of an
//! output folder share.
//!
//! - [`provenance`]: version, commit, date, backend and command line of every output.

pub mod provenance;
