//! `[[spec]]`: the thresholds that define a failure, each with its optional
//! subset-simulation settings.

use super::super::raw::RawSpecLine;
use super::super::{SpecLine, StudyError, SubsetSpec, DEFAULT_CONFIDENCE, MAX_SAMPLES};
use super::shared::{check_metric, span_line};
use crate::study::dist::Dist;
use toml::Spanned;

/// The checked `[[spec]]` lines, in file order.
pub(super) fn spec_lines(
    spec: Option<Vec<Spanned<RawSpecLine>>>,
    src: &str,
    seed: u64,
    dists: &[Dist],
) -> Result<Vec<SpecLine>, StudyError> {
    let mut specs = vec![];
    for (i, s) in spec.unwrap_or_default().into_iter().enumerate() {
        let line = span_line(src, s.span());
        let s = s.into_inner();
        check_metric(&format!("spec[{i}].metric"), &s.metric).map_err(|e| e.at(line))?;
        let bound = |k: &str, v: Option<f64>| -> Result<(), StudyError> {
            match v {
                Some(x) if !x.is_finite() => Err(StudyError::new(
                    format!("spec[{i}].{k}"),
                    format!("must be a finite number (got {x})"),
                )
                .at(line)),
                _ => Ok(()),
            }
        };
        bound("min", s.min)?;
        bound("max", s.max)?;
        match (s.min, s.max) {
            (None, None) => {
                return Err(StudyError::new(
                    format!("spec[{i}].max"),
                    "missing: a spec needs a bound, `max = …` (pass when ≤), `min = …` (pass when ≥) or both",
                )
                .at(line))
            }
            (_, Some(mx)) if mx < 0.0 => {
                return Err(StudyError::new(
                    format!("spec[{i}].max"),
                    format!("must be a finite number ≥ 0 (got {mx})"),
                )
                .at(line))
            }
            (Some(mn), Some(mx)) if mn > mx => {
                return Err(StudyError::new(
                    format!("spec[{i}].min"),
                    format!("must be ≤ spec[{i}].max (got min = {mn} > max = {mx})"),
                )
                .at(line))
            }
            _ => {}
        }
        let (max_probability, confidence) = verdict_settings(i, &s).map_err(|e| e.at(line))?;
        let subset = subset_settings(i, &s, seed, dists.iter().any(|d| !d.is_fixed()))
            .map_err(|e| e.at(line))?;
        let label = s.label.unwrap_or_else(|| match (s.min, s.max) {
            (Some(mn), Some(mx)) => format!("{mn} ≤ {} ≤ {mx}", s.metric),
            (Some(mn), None) => format!("{} ≥ {mn}", s.metric),
            (None, mx) => format!(
                "{} ≤ {}",
                s.metric,
                mx.map_or(String::new(), |m| m.to_string())
            ),
        });
        specs.push(SpecLine {
            label,
            metric: s.metric,
            min: s.min,
            max: s.max,
            max_probability,
            confidence,
            subset,
        });
    }
    Ok(specs)
}

/// The acceptable failure probability of `[[spec]]` number `i` and its verdict's confidence.
fn verdict_settings(i: usize, s: &RawSpecLine) -> Result<(Option<f64>, f64), StudyError> {
    let f = |k: &str| format!("spec[{i}].{k}");
    if let Some(p) = s.max_probability {
        if !(p > 0.0 && p < 1.0) {
            return Err(StudyError::new(
                f("max_probability"),
                format!("must be a probability strictly between 0 and 1, the P(fail) you accept (got {p}; e.g. 0.01 for 1 %)"),
            ));
        }
    }
    let confidence = match s.confidence {
        None => DEFAULT_CONFIDENCE,
        Some(_) if s.max_probability.is_none() => return Err(StudyError::new(
            f("confidence"),
            "is the confidence of a verdict: it needs max_probability = … (the P(fail) you accept)",
        )),
        Some(c) if !(0.5..1.0).contains(&c) => {
            return Err(StudyError::new(
                f("confidence"),
                format!("must be in [0.5, 1) (got {c}; e.g. 0.95)"),
            ))
        }
        Some(c) => c,
    };
    Ok((s.max_probability, confidence))
}

/// The subset-simulation settings of `[[spec]]` number `i`: `None` for plain
/// Monte Carlo; the seed defaults to the study's.
fn subset_settings(
    i: usize,
    s: &RawSpecLine,
    study_seed: u64,
    any_varying: bool,
) -> Result<Option<SubsetSpec>, StudyError> {
    let f = |k: &str| format!("spec[{i}].{k}");
    match s.estimate.as_deref().unwrap_or("mc") {
        "mc" => {
            for (k, set) in [
                ("p0", s.p0.is_some()),
                ("samples_per_level", s.samples_per_level.is_some()),
                ("max_levels", s.max_levels.is_some()),
                ("seed", s.seed.is_some()),
            ] {
                if set {
                    return Err(StudyError::new(
                        f(k),
                        "only meaningful with estimate = \"subset\"",
                    ));
                }
            }
            Ok(None)
        }
        "subset" => {
            // The limit state of `stats::subset` is `metric > max` (no lower bound).
            if s.min.is_some() {
                return Err(StudyError::new(
                    f("min"),
                    "not supported with estimate = \"subset\" (subset simulation is defined on an upper bound, `max`)",
                ));
            }
            if !any_varying {
                return Err(StudyError::new(
                    f("estimate"),
                    "subset simulation needs at least one distributed [plant] parameter (every one is fixed, so there is no CDF to map to standard normals)",
                ));
            }
            let count = |k: &str, v: Option<i64>, def: i64| -> Result<usize, StudyError> {
                let v = v.unwrap_or(def);
                usize::try_from(v)
                    .map_err(|_| StudyError::new(f(k), format!("must be ≥ 0 (got {v})")))
            };
            let seed = match s.seed {
                None => study_seed,
                Some(v) => u64::try_from(v)
                    .map_err(|_| StudyError::new(f("seed"), format!("must be ≥ 0 (got {v})")))?,
            };
            let c = SubsetSpec {
                p0: s.p0.unwrap_or(0.1),
                samples_per_level: count("samples_per_level", s.samples_per_level, 1000)?,
                max_levels: count("max_levels", s.max_levels, 10)?,
                seed,
            };
            if c.samples_per_level > MAX_SAMPLES {
                return Err(StudyError::new(
                    f("samples_per_level"),
                    format!("must be ≤ {MAX_SAMPLES} (got {})", c.samples_per_level),
                ));
            }
            c.config().validate().map_err(|m| {
                let (k, m) = m.split_once(": ").unwrap_or(("estimate", &m));
                StudyError::new(f(k), m.to_string())
            })?;
            Ok(Some(c))
        }
        other => Err(StudyError::new(
            f("estimate"),
            format!("unknown estimate '{other}' (expected \"mc\" or \"subset\")"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use crate::study::Study;

    const BASE: &str = "name = \"v\"\n[sim]\nhorizon = 0.1\ndt = 1e-4\n[plant]\nm1 = { pct = 20 }\n[controller]\nkind = \"afsmc\"\n[monte_carlo]\nsamples = 4\n[[spec]]\nmetric = \"task.pos.max\"\nmax = 5e-4\n";

    fn err(extra: &str) -> String {
        Study::from_toml(&format!("{BASE}{extra}"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_verdict_needs_a_probability_and_a_confidence_in_range() {
        for (extra, field, what) in [
            (
                "max_probability = 0.0\n",
                "spec[0].max_probability",
                "strictly between 0 and 1",
            ),
            (
                "max_probability = 1.0\n",
                "spec[0].max_probability",
                "strictly between 0 and 1",
            ),
            (
                "max_probability = nan\n",
                "spec[0].max_probability",
                "strictly between 0 and 1",
            ),
            (
                "confidence = 0.9\n",
                "spec[0].confidence",
                "needs max_probability",
            ),
            (
                "max_probability = 0.01\nconfidence = 1.0\n",
                "spec[0].confidence",
                "[0.5, 1)",
            ),
            (
                "max_probability = 0.01\nconfidence = 0.3\n",
                "spec[0].confidence",
                "[0.5, 1)",
            ),
        ] {
            let e = err(extra);
            assert!(
                !e.contains('\n') && e.contains(field) && e.contains(what),
                "{extra}: {e}"
            );
        }
        let s = Study::from_toml(&format!("{BASE}max_probability = 0.01\n")).unwrap();
        assert_eq!(
            (s.specs[0].max_probability, s.specs[0].confidence),
            (Some(0.01), 0.95)
        );
        // The resolved study keeps the target and reads back the same.
        let back = Study::from_toml(&s.resolved_toml()).unwrap();
        assert_eq!(back.specs, s.specs);
        // Without a target the resolved study is as before.
        let plain = Study::from_toml(BASE).unwrap();
        assert!(!plain.resolved_toml().contains("max_probability"));
    }
}
