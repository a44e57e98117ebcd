//! The study's digital implementation in words, for the reports' *What was run*.

use super::{Study, PARAMS};
use crate::model::digital::VelocityEstimate;

impl Study {
    /// True when the plant parameter `name` can be non-zero (its distribution is not fixed
    /// at 0): the digital effect it sets is on for some plant.
    pub fn param_on(&self, name: &str) -> bool {
        let x = &self.dists[PARAMS.iter().position(|p| p.0 == name).expect("known")];
        !(x.is_fixed() && x.inverse_cdf(0.5) == 0.0)
    }

    /// True when some plant's measurement noise can be non-zero
    /// (`plant.noise_q1..noise_qd2`): only then do noise replicates differ.
    pub fn has_noise(&self) -> bool {
        ["noise_q1", "noise_q2", "noise_qd1", "noise_qd2"]
            .iter()
            .any(|n| self.param_on(n))
    }

    /// One line: each effect that is on, with its value (or "varies: <distribution>"), or
    /// that there is none.
    pub fn digital_summary(&self) -> String {
        let d = |name: &str| &self.dists[PARAMS.iter().position(|p| p.0 == name).expect("known")];
        let val = |name: &str| {
            let x = d(name);
            if x.is_fixed() {
                format!("{}", x.inverse_cdf(0.5))
            } else {
                format!("{x}")
            }
        };
        let on = |name: &str| self.param_on(name);
        let pair = |a: &str, b: &str, what: &str, unit: &str| -> Option<String> {
            (on(a) || on(b)).then(|| format!("{what} {}, {} {unit}", val(a), val(b)))
        };
        let mut parts: Vec<String> = [
            pair("tau_max1", "tau_max2", "torque limit", "N·m"),
            pair("rate_max1", "rate_max2", "torque rate limit", "N·m/s"),
            pair("counts1", "counts2", "encoder", "counts/rev"),
            pair("noise_q1", "noise_q2", "position noise σ", "rad"),
            pair("noise_qd1", "noise_qd2", "velocity noise σ", "rad/s"),
        ]
        .into_iter()
        .flatten()
        .collect();
        match self.velocity {
            VelocityEstimate::Exact => {}
            VelocityEstimate::Difference => parts.push(if on("vel_cutoff") {
                format!(
                    "velocity: backward difference, low-pass {} Hz",
                    val("vel_cutoff")
                )
            } else {
                "velocity: backward difference".into()
            }),
            VelocityEstimate::AlphaBeta => parts.push(if on("vel_bandwidth") {
                format!(
                    "velocity: alpha-beta tracker, bandwidth {} Hz",
                    val("vel_bandwidth")
                )
            } else if on("vel_beta") {
                format!(
                    "velocity: alpha-beta tracker, α {}, β {}",
                    val("vel_alpha"),
                    val("vel_beta")
                )
            } else {
                format!(
                    "velocity: alpha-beta tracker, α {} (Kalman β)",
                    val("vel_alpha")
                )
            }),
            VelocityEstimate::Levant => parts.push(format!(
                "velocity: Levant differentiator, L {} rad/s²",
                val("vel_lipschitz")
            )),
            VelocityEstimate::Observer => parts.push(format!(
                "velocity: model-based observer, bandwidth {} Hz",
                val("vel_bandwidth")
            )),
        }
        if on("delay") {
            parts.push(format!("delay {} control period(s)", val("delay")));
        }
        if parts.is_empty() {
            "none: exact measurements, unlimited actuators, no delay".into()
        } else {
            parts.join("; ")
        }
    }
}
