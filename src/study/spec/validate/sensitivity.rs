//! `[sensitivity]`: a Sobol-index study. It replaces the sample count and method of
//! `[monte_carlo]` by its Saltelli design's.

use super::super::raw::{RawMc, RawSensitivity};
use super::super::{StudyError, MAX_SAMPLES, PARAMS};
use super::monte_carlo::MonteCarlo;
use super::shared::span_line;
use crate::study::dist::Dist;
use crate::study::sample::Method;
use crate::study::sensitivity::{SobolSpec, DEFAULT_RESAMPLES, MAX_RESAMPLES, MIN_RESAMPLES};
use crate::study::sobol::MAX_DIMS;
use toml::Spanned;

/// What `[monte_carlo]` set explicitly (a `[sensitivity]` study derives both).
#[derive(Debug, Default)]
pub(super) struct McGiven {
    pub(super) samples: bool,
    pub(super) method: Option<String>,
}

/// What `[monte_carlo]` sets explicitly, read before its checks.
pub(super) fn mc_given(monte_carlo: Option<&Spanned<RawMc>>) -> McGiven {
    McGiven {
        samples: monte_carlo.is_some_and(|m| m.get_ref().samples.is_some()),
        method: monte_carlo.and_then(|m| m.get_ref().method.clone()),
    }
}

/// The `[sensitivity]` design, if any, and the study's sample count and method (the
/// design's, or `[monte_carlo]`'s); a Sobol sample without a design needs at most
/// [`MAX_DIMS`] varying parameters.
pub(super) fn sensitivity(
    sensitivity: Option<Spanned<RawSensitivity>>,
    src: &str,
    dists: &[Dist],
    mc_given: McGiven,
    mc: &MonteCarlo,
) -> Result<(Option<SobolSpec>, usize, Method), StudyError> {
    let (samples, method, mc_line) = (mc.samples, mc.method, mc.line);
    let (sensitivity, samples, method) = match sensitivity {
        None => (None, samples, method),
        Some(v) => {
            let line = span_line(src, v.span());
            let spec = sobol_spec(v.into_inner(), dists, mc_given).map_err(|e| e.at(line))?;
            let n = spec.design_size(dists);
            (Some(spec), n, Method::Sobol)
        }
    };
    if method == Method::Sobol && sensitivity.is_none() {
        let d = dists.iter().filter(|d| !d.is_fixed()).count();
        if d > MAX_DIMS {
            return Err(StudyError::new(
                "monte_carlo.method",
                format!("\"sobol\" has {MAX_DIMS} dimensions; {d} parameters vary"),
            )
            .at(mc_line));
        }
    }
    Ok((sensitivity, samples, method))
}

/// The checked `[sensitivity]` table in order: method, base, resamples, the varying
/// parameters (at least two, at most half the Sobol dimensions), the design's size, and
/// the `[monte_carlo]` keys it replaces.
fn sobol_spec(raw: RawSensitivity, dists: &[Dist], mc: McGiven) -> Result<SobolSpec, StudyError> {
    let err = |f: &str, m: String| StudyError {
        line: None,
        field: f.to_string(),
        message: m,
    };
    match raw.method.as_deref() {
        Some("sobol") => {}
        Some(other) => {
            return Err(err(
                "sensitivity.method",
                format!(
                    "unknown method '{}' (expected \"sobol\")",
                    other.escape_debug()
                ),
            ))
        }
        None => {
            return Err(err(
                "sensitivity.method",
                "missing (write method = \"sobol\")".into(),
            ))
        }
    }
    let base = raw.base.ok_or_else(|| {
        err(
            "sensitivity.base",
            "missing: the base sample count N (the design runs N·(d + 2) plants)".into(),
        )
    })?;
    if base < 2 {
        return Err(err("sensitivity.base", format!("must be ≥ 2 (got {base})")));
    }
    let resamples = raw.resamples.unwrap_or(DEFAULT_RESAMPLES as i64);
    if !(MIN_RESAMPLES as i64..=MAX_RESAMPLES as i64).contains(&resamples) {
        return Err(err(
            "sensitivity.resamples",
            format!("must be in {MIN_RESAMPLES}..={MAX_RESAMPLES} (got {resamples})"),
        ));
    }
    let varying: Vec<&str> = PARAMS
        .iter()
        .zip(dists)
        .filter(|(_, d)| !d.is_fixed())
        .map(|(p, _)| p.0)
        .collect();
    let d = varying.len();
    if d < 2 {
        return Err(err(
            "sensitivity",
            format!(
                "Sobol indices need at least two varying plant parameters ({d} varies{})",
                if d == 1 {
                    format!(": {}", varying[0])
                } else {
                    String::new()
                }
            ),
        ));
    }
    if 2 * d > MAX_DIMS {
        return Err(err(
            "sensitivity",
            format!("the design needs 2·{d} Sobol dimensions; at most {MAX_DIMS} are available"),
        ));
    }
    let size = (base as u128) * (d as u128 + 2);
    if size > MAX_SAMPLES as u128 {
        return Err(err(
            "sensitivity.base",
            format!(
                "N·(d + 2) = {base}·{} = {size} plants exceeds the limit of {}",
                d + 2,
                MAX_SAMPLES
            ),
        ));
    }
    if mc.samples {
        return Err(err(
                "monte_carlo.samples",
                format!(
                    "not used with [sensitivity]: the run is the Saltelli design of N·(d + 2) = {size} plants (set sensitivity.base instead)"
                ),
            ));
    }
    if let Some(m) = mc.method.filter(|m| m != "sobol") {
        return Err(err(
                "monte_carlo.method",
                format!(
                    "a [sensitivity] study samples its design with Sobol points (got '{}'; remove it or write \"sobol\")",
                    m.escape_debug()
                ),
            ));
    }
    Ok(SobolSpec {
        base: base as usize,
        resamples: resamples as usize,
    })
}
