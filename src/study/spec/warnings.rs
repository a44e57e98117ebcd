//! Warnings about a valid study: settings that are accepted but do less than they seem to
//! (a velocity low-pass at or above the Nyquist frequency of the control rate; a reference
//! that needs more torque than the plant's limit gives). `afsmc run` prints each as
//! `warning: …`.

use super::{Study, PARAMS};
use crate::model::Pose;
use crate::sim::Mode;

impl Study {
    /// The study's warnings, one line each.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = self.cutoff_warnings();
        w.extend(self.torque_warnings());
        w
    }

    /// A velocity low-pass at or above the Nyquist frequency of the control rate hardly
    /// filters: the sampled filter's weight on each new difference, `1 − exp(−2π f_c T)`, is
    /// already 0.96 at `f_c = 1/(2T)`. (Continuous mode has no low-pass: `vel_cutoff` is
    /// refused there.)
    fn cutoff_warnings(&self) -> Vec<String> {
        let (Mode::Sampled { .. }, Some(rate)) = (self.sim.mode, self.sim.control_rate) else {
            return vec![];
        };
        let nyquist = 0.5 * rate;
        let say = |field: &str, value: String, fc: f64| {
            let weight = 1.0 - (-std::f64::consts::TAU * fc / rate).exp();
            format!(
                "{field} = {value} is at or above the Nyquist frequency {nyquist} Hz of sim.control_rate = {rate} Hz: the low-pass hardly filters (it weights each new velocity difference by {weight:.2})"
            )
        };
        let mut w = vec![];
        let d = &self.dists[PARAMS
            .iter()
            .position(|p| p.0 == "vel_cutoff")
            .expect("known param")];
        if self.param_on("vel_cutoff") && d.support().1 >= nyquist {
            let value = if d.is_fixed() {
                format!("{} Hz", d.inverse_cdf(0.5))
            } else {
                format!("{d} (up to {} Hz)", d.support().1)
            };
            w.push(say("plant.vel_cutoff", value, d.support().1));
        }
        for (i, c) in self.controllers.iter().enumerate() {
            for &(k, fc) in &c.sensor {
                if k == "vel_cutoff" && fc >= nyquist {
                    let field = if self.controllers.len() > 1 {
                        format!("compare[{i}].vel_cutoff")
                    } else {
                        "controller.vel_cutoff".to_string()
                    };
                    w.push(say(&field, format!("{fc} Hz"), fc));
                }
            }
        }
        w
    }

    /// Per joint with a torque limit (`plant.tau_max1`, `tau_max2`; 0 = none, then no
    /// warning): the largest `|τ|` of the [model] robot's inverse dynamics
    /// `M(q) q̈ + C(q, q̇) q̇ + G(q)` along the reference, when it is above the limit (above
    /// every plant's, for a limit given as a distribution: its support's upper end).
    fn torque_warnings(&self) -> Vec<String> {
        let limits: Vec<(usize, f64, String)> = (0..2)
            .filter_map(|j| {
                let name = format!("tau_max{}", j + 1);
                if !self.param_on(&name) {
                    return None;
                }
                let d = &self.dists[PARAMS.iter().position(|p| p.0 == name).expect("known")];
                let shown = if d.is_fixed() {
                    format!("{} N·m", d.inverse_cdf(0.5))
                } else {
                    format!("{d} (at most {} N·m)", d.support().1)
                };
                Some((j, d.support().1, shown))
            })
            .collect();
        if limits.is_empty() {
            return vec![];
        }
        let Ok(reference) = self.reference() else {
            return vec![];
        };
        let dynamics = self.model.dyn_coeffs().to::<f64>();
        // (peak |τ|, its half-step index) per joint.
        let mut peak = [(0.0f64, 0usize); 2];
        for (i, p) in reference.points.iter().enumerate() {
            let tau = dynamics.torque(&Pose::new(p.q), p.qd, p.qd, p.qdd);
            for j in 0..2 {
                if tau[j].abs() > peak[j].0 {
                    peak[j] = (tau[j].abs(), i);
                }
            }
        }
        limits
            .into_iter()
            .filter(|&(j, limit, _)| peak[j].0 > limit)
            .map(|(j, _, shown)| {
                let t = peak[j].1 as f64 * 0.5 * reference.dt;
                format!(
                    "the reference needs {:.1} N·m on joint {} at t = {} s on the [model] robot, above plant.tau_max{} = {shown}: the torque limit cannot follow it there",
                    peak[j].0,
                    j + 1,
                    short(t),
                    j + 1
                )
            })
            .collect()
    }
}

/// `x` with at most 6 decimals and no trailing zeros (`0.004`, not `0.004000000000000001`).
fn short(x: f64) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".into()
    } else {
        s.to_string()
    }
}
