//! Reports: figures and the files they are written to.
//!
//! - [`plot`]: a small declarative figure layer over `plotters` (panels of line, step,
//!   point and bar series, reference lines, legends, log and equal-aspect axes) rendered
//!   to SVG strings and PNG bytes with a bundled font, plus builders for the common
//!   figures of a robustness study (histogram, ECDF, scatter, tornado).
//! - [`atomic`]: write a file so that a reader, or a run killed half-way, sees either no
//!   file or the complete one.
//! - [`study`]: the output of a Monte Carlo study (summary.json, figures, report.md/html).
//! - [`subset`]: the report section of a subset-simulation spec.

pub mod atomic;
pub mod plot;
pub mod progress;
pub mod reproduce;
pub mod study;
// issue 15: the subset-simulation section of the study report.
pub mod subset;
