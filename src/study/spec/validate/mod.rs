//! The checks of a study file, one table at a time, in the order its first error is
//! reported: `[sim]`, `[reference]` and `[model]`, `[plant]`, `[controller]` and
//! `[[compare]]`, `[monte_carlo]`, `[[spec]]`, `[report]`, `[sensitivity]`, then the
//! checks of the whole study (the tones a `tone_rms` needs, the step size with every
//! controller, the reference over the horizon).

mod controller;
mod model;
mod monte_carlo;
mod plant;
mod reference;
mod report;
mod sensitivity;
mod shared;
mod sim;
mod specs;

use super::raw::RawStudy;
use super::{Study, StudyError, PARAMS};
use crate::sim::stability::StepCheck;
use crate::study::dist::Dist;
use shared::{key_path_at, line_of, span_line, table_at, type_message};

impl Study {
    /// Parse and validate a study from its TOML text.
    pub fn from_toml(src: &str) -> Result<Study, StudyError> {
        Study::from_toml_in(src, None)
    }

    /// [`Study::from_toml`] for a file in `dir`: files the study names (a waypoint CSV) are
    /// read relative to it (to the working directory when `None`).
    pub fn from_toml_in(src: &str, dir: Option<&std::path::Path>) -> Result<Study, StudyError> {
        let raw: RawStudy = toml::from_str(src).map_err(|e| {
            let line = e.span().map(|s| line_of(src, s.start));
            let msg = e.message().replace('\n', " ");
            // Name the table the error is in (`sim.horizn`, not `study`); a table header's
            // own key (`[tune]`) is at the top level.
            let table = e
                .span()
                .and_then(|s| table_at(src, s.start))
                .filter(|t| !t.is_empty());
            let key = msg
                .strip_prefix("unknown field `")
                .and_then(|r| r.split('`').next());
            if table.is_none() && key == Some("tune") {
                return StudyError {
                    line,
                    field: "tune".into(),
                    message: "[tune] is a tune study's section: run it with `afsmc tune FILE`"
                        .into(),
                };
            }
            // A value of the wrong type: the key it is the value of, from the span.
            let path = match key {
                None => e.span().and_then(|s| key_path_at(src, s.start)),
                Some(_) => None,
            };
            let field = match (path, &table, key) {
                (Some(p), _, _) => p,
                (None, Some(t), Some(k)) => format!("{t}.{k}"),
                (None, Some(t), None) => t.clone(),
                (None, None, Some(k)) => k.to_string(),
                (None, None, None) => "study".into(),
            };
            let message = type_message(&field, msg.trim()).unwrap_or_else(|| msg.trim().into());
            StudyError {
                line,
                field,
                message,
            }
        })?;
        Study::from_raw(raw, src, dir)
    }

    /// Read, parse and validate a study file; errors carry the file name.
    pub fn from_file(path: &std::path::Path) -> Result<Study, String> {
        let src = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        Study::from_toml_in(&src, path.parent()).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The study from its typed tables, each checked by its own helper in the order the
    /// tables' first errors are reported.
    fn from_raw(
        raw: RawStudy,
        src: &str,
        dir: Option<&std::path::Path>,
    ) -> Result<Study, StudyError> {
        let sim_line = span_line(src, raw.sim.span());
        let sim = sim::sim_settings(raw.sim.into_inner(), src, sim_line)?;
        let (ref_line, rp, path) = reference::cosine_path(raw.reference, src)?;
        let model = model::model_arm(raw.model, src)?;
        let trajectory = reference::trajectory(&rp, path, &model, dir, ref_line)?;
        let plant = plant::plant(raw.plant, src, &model, sim.mode, sim.horizon)?;
        let controllers = controller::controllers(raw.controller, raw.compare, src)?;
        controller::check_sensor(&controllers, plant.velocity)?;
        let mc_given = sensitivity::mc_given(raw.monte_carlo.as_ref());
        let mc = monte_carlo::monte_carlo(raw.monte_carlo, src)?;
        let specs = specs::spec_lines(raw.spec, src, mc.seed, &plant.dists)?;
        let report = report::report(raw.report, src)?;
        let (sensitivity, samples, method) =
            sensitivity::sensitivity(raw.sensitivity, src, &plant.dists, mc_given, &mc)?;

        let study = Study {
            name: raw.name.unwrap_or_else(|| "study".into()),
            description: raw.description.unwrap_or_default(),
            sim,
            path,
            model,
            dists: plant.dists,
            coulomb_vs: plant.coulomb_vs,
            plant_gravity: plant.plant_gravity,
            velocity: plant.velocity,
            controllers,
            samples,
            seed: mc.seed,
            method,
            replicates: mc.replicates,
            specs,
            headline: report.headline,
            worst: report.worst as usize,
            trace_every: report.trace_every as u64,
            trajectory,
            tones: plant.tones,
            sensitivity,
        };
        check_whole_study(&study, sim_line)?;
        Ok(study)
    }
}

/// The checks of the whole study: the multi-tone loads need a spectrum, the step size is
/// safe with every controller, and the reference is followable over the horizon.
fn check_whole_study(study: &Study, sim_line: Option<usize>) -> Result<(), StudyError> {
    for name in ["tone_rms1", "tone_rms2"] {
        let j = PARAMS
            .iter()
            .position(|p| p.0 == name)
            .expect("known param");
        if study.tones.is_none() && !matches!(study.dists[j], Dist::Fixed(x) if x == 0.0) {
            return Err(StudyError::new(
                format!("plant.{name}"),
                "needs a spectrum: [plant] tones = { count = …, band = [lo, hi] }",
            ));
        }
    }
    // Replicates only differ by their measurement noise.
    if study.replicates > 1 && !study.has_noise() {
        return Err(StudyError::new(
            "monte_carlo.noise_replicates",
            format!(
                "= {}, but the study has no measurement noise (plant.noise_q1..noise_qd2 are all 0): every replicate would be the same run; remove it or add noise",
                study.replicates
            ),
        ));
    }
    // Step-size safety, with the study's own gains, on the model plant.
    for c in &study.controllers {
        if let StepCheck::Error(m) = study.step_check(c, &study.model) {
            let m = m.trim_start_matches("sim.dt: ");
            return Err(
                StudyError::new("sim.dt", format!("{m} [controller '{}']", c.name)).at(sim_line),
            );
        }
    }
    // The reference must be followable over the whole horizon.
    study
        .reference()
        .map_err(|e| StudyError::new("reference", e.to_string()))?;
    Ok(())
}
