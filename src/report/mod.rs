//! Reports: figures and the files they are written to.
//!
//! - [`plot`]: a small declarative figure layer over `plotters` (panels of line, step,
//!   point and bar series, reference lines, legends, log and equal-aspect axes) rendered
//!   to SVG strings and PNG bytes with a bundled font, plus builders for the common
//!   figures of a robustness study (histogram, ECDF, scatter, tornado).
//! - [`doc`]: the one document model of every report and its markdown and html renderers.
//! - [`atomic`]: write a file so that a reader, or a run killed half-way, sees either no
//!   file or the complete one.
//! - [`provenance`]: version, commit, date, backend and command line of every report.
//! - [`study`]: the output of a Monte Carlo study (summary.json, figures, report.md/html).
//! - [`shard`], [`checkpoint`], [`outdir`]: shard folders and `merge`, checkpoints and
//!   `--resume`, and the output folder swapped in as one consistent set.
//! - [`subset`]: the report section of a subset-simulation spec.

pub mod atomic;
pub mod plot;
pub mod progress;
pub mod provenance;
pub mod reproduce;
// The elements of the self-contained (Sobol, subset) sections.
pub mod section;
// issue 14: the Sobol section of a study report.
pub mod sobol;
pub mod study;
// Issue 12: shard folders, checkpoints and resume, the output folder as one set.
pub mod checkpoint;
pub mod outdir;
pub mod shard;
// issue 15: the subset-simulation section of the study report.
pub mod subset;
// issue 10: the one document model (blocks, md and html renderers) of every report.
pub mod doc;
// issue 10: the section on each spec's worst plant and the diverged plants.
pub mod worst;
