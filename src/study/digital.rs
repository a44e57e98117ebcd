//! The study's digital implementation in words, for the reports' *What was run*.

use super::{Study, PARAMS};
use crate::model::digital::VelocityEstimate;

impl Study {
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
        let on = |name: &str| {
            let x = d(name);
            !(x.is_fixed() && x.inverse_cdf(0.5) == 0.0)
        };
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
        if self.velocity == VelocityEstimate::Difference {
            parts.push(if on("vel_cutoff") {
                format!(
                    "velocity: backward difference, low-pass {} Hz",
                    val("vel_cutoff")
                )
            } else {
                "velocity: backward difference".into()
            });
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
