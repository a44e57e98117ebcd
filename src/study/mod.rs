//! Monte Carlo study inputs: how perturbable plant parameters are distributed,
//! and how the perturbed plants are drawn from those distributions.
//!
//! - [`dist`]: the distribution of one parameter ([`dist::Dist`]), parsed from the
//!   study file's TOML (a bare number, or an inline table such as
//!   `{ uniform = [0.64, 0.96] }`), with one-line errors that name the field, range
//!   checks against the parameter's physical domain, and the moments / CDF / inverse
//!   CDF that sampling and reporting need.
//! - [`spec`]: the study file itself, parsed and validated into a [`Study`].
//! - [`sample`]: the sample matrix (row = plant, column = parameter), by plain random
//!   sampling (each value a function of `(seed, sample, parameter)` alone, so a run
//!   with fewer samples is a prefix of a larger one), by Latin hypercube sampling, or by
//!   scrambled Sobol points.
//! - [`sobol`]: the scrambled Sobol sequence (Joe–Kuo direction numbers, Owen-type
//!   scrambling) and the Saltelli design.
//! - [`sensitivity`]: a validated `[sensitivity] method = "sobol"` study, whose sample
//!   matrix is its Saltelli design.
//! - [`scenario`]: the `[reference]` kinds and the `[plant] tones` spectrum.
//! - [`digital`]: the study's digital implementation in words, for the reports.
//!
//! Imports run one way: `dist` ← `sobol` ← `sample` ← `sensitivity` ← `spec` ← `digital`
//! (`scenario` beside them, used by `spec`).

pub mod digital;
pub mod dist;
pub mod sample;
pub mod scenario;
pub mod sensitivity;
pub mod sobol;
pub mod spec;

pub use spec::{
    sampling_warning, NamedController, SpecLine, Study, StudyError, SubsetSpec, DEFAULT_CONFIDENCE,
    PARAMS,
};
