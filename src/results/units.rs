//! What a metric or a sampled parameter is and which unit it is in: the SI unit the csv
//! and summary.json store ([`metric_si_unit`]), the report's display unit and scale
//! ([`metric_unit`]), a short description ([`metric_description`]) and a parameter's meaning
//! and unit ([`param_unit`], [`param_what`]). `samples.columns.json` and the reports share it.

use crate::study::PARAMS;

/// Display scale and unit of a metric (SI value × scale = displayed value).
pub fn metric_unit(metric: &str) -> (f64, &'static str) {
    let task = metric.starts_with("task.");
    let joint = metric.starts_with("joint");
    if metric == "mu" {
        (1.0, "")
    } else if task && metric.contains(".pos.") {
        (1e3, "mm")
    } else if task && metric.contains(".vel.") {
        (1e3, "mm/s")
    } else if joint && metric.contains(".pos.") {
        (1e3, "mrad")
    } else if joint && metric.contains(".vel.") {
        (1e3, "mrad/s")
    } else if metric.ends_with("tv") {
        (1.0, "N·m/s")
    } else if metric.contains("tau") {
        (1.0, "N·m")
    } else {
        (1.0, "")
    }
}

/// A short description of a metric, e.g. "peak task-space position error".
pub fn metric_description(metric: &str) -> String {
    fn stat(s: &str) -> &str {
        match s {
            "max" => "peak",
            "mean" => "mean",
            "rms" => "RMS",
            other => other,
        }
    }
    fn qty(s: &str) -> &str {
        match s {
            "pos" => "position error",
            "vel" => "velocity error",
            "tau" => "torque",
            other => other,
        }
    }
    let parts: Vec<&str> = metric.split('.').collect();
    match parts.as_slice() {
        ["task", q, s] => format!("{} task-space {}", stat(s), qty(q)),
        ["task", axis, q, s] => format!("{} task-space {axis} {}", stat(s), qty(q)),
        ["tau", "max"] => "peak torque (either joint)".into(),
        ["tau", "rms"] => "RMS torque (both joints)".into(),
        ["tv"] => "torque variation per second, both joints (chattering)".into(),
        ["mu"] => "final adaptive robust gain μ̂".into(),
        [j, "tv"] => format!(
            "joint {} torque variation per second (chattering)",
            j.trim_start_matches("joint")
        ),
        [j, q, s] => format!(
            "{} joint {} {}",
            stat(s),
            j.trim_start_matches("joint"),
            qty(q)
        ),
        _ => metric.to_string(),
    }
}

/// (what, unit) of a perturbable parameter, empty for an unknown name.
fn param_info(name: &str) -> (&'static str, &'static str) {
    PARAMS
        .iter()
        .find(|p| p.0 == name)
        .map(|p| (p.1, p.2))
        .unwrap_or(("", ""))
}

/// The unit of a perturbable parameter ("" for a dimensionless or unknown one).
pub fn param_unit(name: &str) -> &'static str {
    param_info(name).1
}

/// What a perturbable parameter is ("" for an unknown name).
pub fn param_what(name: &str) -> &'static str {
    param_info(name).0
}

/// The SI unit a metric is stored in (samples.csv, summary.json); [`metric_unit`] gives the
/// report's scaled unit.
pub fn metric_si_unit(metric: &str) -> &'static str {
    match metric_unit(metric).1 {
        "mm" => "m",
        "mm/s" => "m/s",
        "mrad" => "rad",
        "mrad/s" => "rad/s",
        u => u,
    }
}
