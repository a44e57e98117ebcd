//! Documents: each report is built as blocks of the one document model ([`crate::render::doc`]).
//!
//! - [`study`]: the report of a Monte Carlo study (`afsmc run`, `afsmc merge`).
//! - [`format`](mod@format): numbers and units as every report prints them.
//! - [`reproduce`]: the paper's section 4 on the nominal robot (`afsmc reproduce`).
//! - [`worst`]: the section on each spec's worst plant and the diverged plants.
//! - [`sobol`]: the Sobol section of a `[sensitivity]` study.
//! - [`subset`]: the subset-simulation section of the rare-failure specs.
//! - [`tune`]: the report of a tune run (`afsmc tune`).

pub mod format;
pub mod reproduce;
pub mod sobol;
pub mod study;
pub mod subset;
pub mod tune;
pub mod worst;
