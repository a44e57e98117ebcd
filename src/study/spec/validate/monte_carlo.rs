//! `[monte_carlo]`: sample count, seed, sampling method, noise replicates.

use super::super::raw::RawMc;
use super::super::{StudyError, MAX_REPLICATES, MAX_SAMPLES};
use super::shared::span_line;
use crate::study::sample::Method;
use toml::Spanned;

/// The checked `[monte_carlo]` table (one sample, seed 1, random sampling when absent).
pub(super) struct MonteCarlo {
    /// The line of the `[monte_carlo]` header.
    pub(super) line: Option<usize>,
    pub(super) samples: usize,
    pub(super) seed: u64,
    pub(super) method: Method,
    /// Noise realizations per plant (`noise_replicates`, 1 when absent).
    pub(super) replicates: usize,
}

/// The `[monte_carlo]` checks in order: samples, seed, method, noise replicates.
pub(super) fn monte_carlo(
    monte_carlo: Option<Spanned<RawMc>>,
    src: &str,
) -> Result<MonteCarlo, StudyError> {
    let (mc_line, mc) = match monte_carlo {
        Some(m) => (span_line(src, m.span()), Some(m.into_inner())),
        None => (None, None),
    };
    let (samples, seed, method, replicates) = match mc {
        None => (1usize, 1u64, Method::Random, 1usize),
        Some(m) => {
            let samples = m.samples.unwrap_or(1000);
            if samples < 1 || samples as u64 > MAX_SAMPLES as u64 {
                return Err(StudyError::new(
                    "monte_carlo.samples",
                    format!("must be in 1..={MAX_SAMPLES} (got {samples})"),
                )
                .at(mc_line));
            }
            let seed = m.seed.unwrap_or(1);
            if seed < 0 {
                return Err(StudyError::new(
                    "monte_carlo.seed",
                    format!("must be ≥ 0 (got {seed})"),
                )
                .at(mc_line));
            }
            let method = match m.method.as_deref().unwrap_or("random") {
                "random" => Method::Random,
                "lhs" | "latin-hypercube" => Method::LatinHypercube,
                "sobol" => Method::Sobol,
                other => {
                    return Err(StudyError::new(
                        "monte_carlo.method",
                        format!(
                            "unknown method '{other}' (expected \"random\", \"lhs\" or \"sobol\")"
                        ),
                    )
                    .at(mc_line))
                }
            };
            let replicates = m.noise_replicates.unwrap_or(1);
            if !(1..=MAX_REPLICATES as i64).contains(&replicates) {
                return Err(StudyError::new(
                    "monte_carlo.noise_replicates",
                    format!("must be in 1..={MAX_REPLICATES} (got {replicates})"),
                )
                .at(mc_line));
            }
            let total = samples as u64 * replicates as u64;
            if total > MAX_SAMPLES as u64 {
                return Err(StudyError::new(
                    "monte_carlo.noise_replicates",
                    format!(
                        "samples × noise_replicates = {total} runs per controller exceeds {MAX_SAMPLES}; lower one of them"
                    ),
                )
                .at(mc_line));
            }
            (samples as usize, seed as u64, method, replicates as usize)
        }
    };
    Ok(MonteCarlo {
        line: mc_line,
        samples,
        seed,
        method,
        replicates,
    })
}
