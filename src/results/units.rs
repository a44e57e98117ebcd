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
        ["mu"] => "final adaptive robust gain (the estimate of μ)".into(),
        ["sat"] => "time at the torque limit (the larger joint's)".into(),
        [j, "sat"] => format!(
            "joint {} time at the torque limit",
            j.trim_start_matches("joint")
        ),
        ["switching"] => {
            "share of control ticks at which the torque reverses (the larger joint's)".into()
        }
        [j, "switching"] => format!(
            "joint {} share of control ticks at which the torque reverses",
            j.trim_start_matches("joint")
        ),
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

/// What a metric is, in full: [`metric_description`] with how it is computed (over which
/// samples, of what). samples.columns.json's `meaning` and the README's metric table.
pub fn metric_definition(metric: &str) -> String {
    let short = metric_description(metric);
    let parts: Vec<&str> = metric.split('.').collect();
    // The error quantity of an error metric.
    let quantity = match parts.as_slice() {
        ["task", q, _] => Some(format!(
            "‖tip {} error‖",
            if *q == "pos" { "position" } else { "velocity" }
        )),
        ["task", axis, q, _] => Some(format!(
            "|{axis} component of the tip {} error|",
            if *q == "pos" { "position" } else { "velocity" }
        )),
        [j, "pos", _] => Some(format!("|e{}|", j.trim_start_matches("joint"))),
        [j, "vel", _] => Some(format!("|ė{}|", j.trim_start_matches("joint"))),
        _ => None,
    };
    let how = match (parts.as_slice(), quantity) {
        ([.., "max"], Some(q)) => format!("largest {q} over t_0 … t_N (the initial state included)"),
        ([.., "mean"], Some(q)) => format!("time average of {q} over t_1 … t_N"),
        ([.., "rms"], Some(q)) => format!("√(time average of ({q})²) over t_1 … t_N"),
        (["tau", "max"], _) => "max(joint1.tau.max, joint2.tau.max)".into(),
        (["tau", "rms"], _) => "√((joint1.tau.rms² + joint2.tau.rms²)/2)".into(),
        ([_, "tau", "max"], _) => "largest |τ| of the N per-step applied torques".into(),
        ([_, "tau", "rms"], _) => "√(time average of τ²) of the applied torque over t_1 … t_N".into(),
        (["tv"], _) => "joint1.tv + joint2.tv".into(),
        ([_, "tv"], _) => {
            "Σ |τ_k − τ_(k−1)| of the applied torque over the N − 1 step boundaries, divided by the horizon N·dt".into()
        }
        (["mu"], _) => "μ̂ at the end of the run (the adaptive laws; μ0 for the others)".into(),
        (["sat"], _) => "max(joint1.sat, joint2.sat)".into(),
        ([_, "sat"], _) => "fraction of the steps with the applied torque at ±tau_max (0 without a limit)".into(),
        (["switching"], _) => "max(joint1.switching, joint2.switching)".into(),
        ([_, "switching"], _) => "reversals of the applied torque's change (a change τ_k − τ_(k−1) of the opposite sign of the previous one; changes below 2⁻¹⁶ of |τ_k| (1 N·m floor) are rounding and do not count) per control tick, of the ticks after the second (the first two have no change to reverse); 1 is a period-2 cycle, the torque alternating every tick; in continuous mode every plant step is a tick".into(),
        _ => return short,
    };
    if metric.starts_with("task.") {
        format!("{short}: {how}; the tip error is the true tip's against the reference's")
    } else {
        format!("{short}: {how}")
    }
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
