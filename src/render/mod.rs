//! Rendering: the document model to markdown and html, and figures to SVG and PNG. Nothing
//! here knows of robots; the documents in [`crate::report`] are built from these blocks.
//!
//! - [`doc`]: the one document model of every report and its markdown and html renderers.
//! - [`plot`]: a small declarative figure layer over `plotters` (panels of line, step,
//!   point and bar series, reference lines, legends, log and equal-aspect axes) rendered
//!   to SVG strings and PNG bytes with a bundled font, plus builders for the common
//!   figures of a robustness study (histogram, ECDF, scatter, tornado).

pub mod doc;
pub mod plot;
