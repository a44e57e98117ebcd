//! `[sim]`: horizon, step, controller mode, divergence bounds.

use super::super::raw::RawSim;
use super::super::{SimSettings, StudyError, MAX_STEPS};
use super::shared::{finite_pos, key_line};
use crate::sim::{Bounds, Mode};

/// The checked `[sim]` table; an error carries the line of the offending key (`dt = 0`),
/// else the `[sim]` header's (`sim_line`).
pub(super) fn sim_settings(
    rs: RawSim,
    src: &str,
    sim_line: Option<usize>,
) -> Result<SimSettings, StudyError> {
    check_sim(&rs).map_err(|e| {
        // The line of the offending key (`dt = 0`), else the [sim] header's.
        let key = e.field.strip_prefix("sim.").unwrap_or("");
        let line = key_line(src, "sim", key).or(sim_line);
        e.at(line)
    })
}

/// The `[sim]` checks in order: horizon, step, step count, mode, bounds, threshold.
fn check_sim(rs: &RawSim) -> Result<SimSettings, StudyError> {
    let horizon = finite_pos("sim.horizon", rs.horizon)?;
    let dt = finite_pos("sim.dt", rs.dt)?;
    if dt > horizon {
        return Err(StudyError::new(
            "sim.dt",
            format!("step {dt} s is longer than the horizon {horizon} s"),
        ));
    }
    let steps_f = (horizon / dt).round();
    if steps_f > MAX_STEPS as f64 {
        return Err(StudyError::new(
            "sim.dt",
            format!("horizon/dt = {steps_f:.3e} steps exceeds the limit of {MAX_STEPS}"),
        ));
    }
    let steps = steps_f as u64;
    let (mode, control_rate) = control_mode(rs, dt)?;
    let bounds = Bounds {
        e_max: finite_pos("sim.divergence_error", rs.divergence_error.unwrap_or(1.0))?,
        ed_max: finite_pos("sim.divergence_rate", rs.divergence_rate.unwrap_or(100.0))?,
    };
    let th = rs.singularity_threshold.unwrap_or(0.05);
    if !(th.is_finite() && (0.0..1.0).contains(&th)) {
        return Err(StudyError::new(
            "sim.singularity_threshold",
            format!("must be in [0, 1) (got {th})"),
        ));
    }
    Ok(SimSettings {
        horizon,
        dt,
        steps,
        mode,
        control_rate,
        bounds,
        singularity_threshold: th,
    })
}

/// `sim.mode` and, for `"sampled"`, its control rate (a whole number of steps per period).
fn control_mode(rs: &RawSim, dt: f64) -> Result<(Mode, Option<f64>), StudyError> {
    let mode_s = rs.mode.as_deref().unwrap_or("continuous");
    Ok(match mode_s {
        "continuous" => {
            if rs.control_rate.is_some() {
                return Err(StudyError::new(
                    "sim.control_rate",
                    "only meaningful with mode = \"sampled\"",
                ));
            }
            (Mode::Continuous, None)
        }
        "sampled" => {
            let rate = rs.control_rate.ok_or_else(|| {
                StudyError::new(
                    "sim.control_rate",
                    "mode = \"sampled\" needs a control rate in Hz",
                )
            })?;
            let rate = finite_pos("sim.control_rate", rate)?;
            let every = 1.0 / (rate * dt);
            let n = every.round();
            if n < 1.0 || (every - n).abs() > 1e-6 * n {
                return Err(StudyError::new(
                        "sim.control_rate",
                        format!(
                            "{rate} Hz must divide the plant rate 1/dt = {} Hz (control period an integer number of steps)",
                            1.0 / dt
                        ),
                    ));
            }
            (Mode::Sampled { every: n as u32 }, Some(rate))
        }
        other => {
            return Err(StudyError::new(
                "sim.mode",
                format!("unknown mode '{other}' (expected \"continuous\" or \"sampled\")"),
            ))
        }
    })
}
