//! Reports: figures and the files they are written to.
//!
//! - [`plot`]: a small declarative figure layer over `plotters` (panels of line, step,
//!   point and bar series, reference lines, legends, log and equal-aspect axes) rendered
//!   to SVG strings and PNG bytes with a bundled font, plus builders for the common
//!   figures of a robustness study (histogram, ECDF, scatter, tornado).
//! - [`atomic`]: write a file so that a reader, or a run killed half-way, sees either no
//!   file or the complete one.
//! - [`study`]: the output of a Monte Carlo study (summary.json, figures, report.md/html).

pub mod atomic;
pub mod plot;
pub mod progress;
pub mod reproduce;
// issue 14: the Sobol section of a study report.
pub mod sobol;
pub mod study;
