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
//!   scrambling) and the Saltelli design of a `[sensitivity] method = "sobol"` study.

pub mod digital;
pub mod dist;
pub mod sample;
// issue 13: the `[reference]` kinds and the `[plant] tones` spectrum.
pub mod scenario;
// issue 14: the scrambled Sobol sequence and the Saltelli design.
pub mod sobol;
pub mod spec;

pub use spec::{NamedController, SpecLine, Study, StudyError, PARAMS};
