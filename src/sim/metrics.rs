//! The metrics of one run, accumulated while stepping (no stored trajectory).
//!
//! At every step end `t_{k+1}` the step accumulates [`NQ`] non-negative quantities: their
//! running maximum, their (blocked) sum and sum of squares. From those: max, mean and RMS
//! of each joint's position and velocity error, of each task-space axis's position and
//! velocity error (and of the Euclidean norm), torque RMS and max |τ| per joint, and the
//! chattering index: the total variation per second of the torque actually applied; and the
//! fraction of time each joint's torque sits at its saturation limit; and the fraction of
//! control ticks at which its change reverses (the switching rate; see `reversals`).
//!
//! Which samples each statistic covers (with `N` steps, `t_k = k·dt`):
//! - **max** of an error (position, velocity, joint or task space) is over `t_0 … t_N`: the
//!   maxima start from the initial state ([`State::initial_at`]), so an initial offset is its
//!   own peak. Max |τ| is over the `N` per-step applied torques (there is no torque at `t_0`).
//! - **mean** and **RMS** are over the `N` step ends `t_1 … t_N` (each sample stands for the
//!   step that ends at it; `t_0` is not counted, so the mean is the time average of the run).
//! - **tv** sums `|τ_k − τ_{k−1}|` over the `N − 1` step boundaries, divided by `N·dt`.

use super::State;
use crate::control::NSETS;
use crate::real::Real;
use serde::Serialize;

/// Number of accumulated quantities.
pub const NQ: usize = 16;
/// Index of each quantity in the accumulators (shared with the shader's `Q_*` constants).
pub mod q {
    pub const E1: usize = 0;
    pub const E2: usize = 1;
    pub const ED1: usize = 2;
    pub const ED2: usize = 3;
    pub const TAU1: usize = 4;
    pub const TAU2: usize = 5;
    pub const PX: usize = 6;
    pub const PY: usize = 7;
    pub const PN: usize = 8;
    pub const VX: usize = 9;
    pub const VY: usize = 10;
    pub const VN: usize = 11;
    pub const DTAU1: usize = 12;
    pub const DTAU2: usize = 13;
    /// 1 while joint i's applied torque sits at its limit, else 0.
    pub const SAT1: usize = 14;
    pub const SAT2: usize = 15;
}

/// Max, mean of |x| and RMS of one quantity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Stat3 {
    pub max: f64,
    pub mean: f64,
    pub rms: f64,
}

/// Metrics of one joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct JointMetrics {
    /// Position error `e`, rad.
    pub pos: Stat3,
    /// Velocity error `ė`, rad/s.
    pub vel: Stat3,
    /// Applied torque, N·m (max |τ| and RMS; mean |τ| too).
    pub tau: Stat3,
    /// Total variation of the applied torque per second, N·m/s (chattering index).
    pub tv: f64,
    /// Fraction of the time the applied torque sits at the saturation limit (0 without one).
    pub sat: f64,
    /// Fraction of the control ticks at which the applied torque's change reversed its sign
    /// (1: a period-2 cycle, the torque alternating every tick; 0 with fewer than 3 ticks).
    pub switching: f64,
}

/// Metrics of one task-space axis (x, y, or the Euclidean norm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct AxisMetrics {
    /// Position error, m.
    pub pos: Stat3,
    /// Velocity error, m/s.
    pub vel: Stat3,
}

/// The record a backend returns for one plant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    pub joint: [JointMetrics; 2],
    /// x, y, and norm.
    pub task: [AxisMetrics; 3],
    pub theta: [[f64; NSETS]; 2],
    pub mu: f64,
    pub diverged: bool,
    /// Time of divergence, s.
    pub diverged_at: Option<f64>,
    /// Steps accumulated (all of them unless diverged).
    pub steps: u64,
    /// The torque's reversals over those steps (see [`JointMetrics::switching`]).
    pub switching: Switching,
}

/// How closely two runs of one plant in different arithmetic (f32 and f64, CPU and GPU)
/// agree on the switching metrics: an absolute share of the control ticks. A reversal is a
/// sign, and where a torque change is near [`crate::sim::REV_RESOLUTION`] of the torque,
/// rounding decides it; measured differences are up to 0.3 % of the ticks on the parity
/// batches, so 1 %.
pub const SWITCHING_TOLERANCE: f64 = 0.01;

/// How often the applied torque reverses: per joint, the control ticks at which the
/// torque's change has the opposite sign of its previous nonzero change. A law in a
/// period-2 cycle (K·sgn(s) alternating ±K every tick) flips at nearly every tick; a smooth
/// law rarely.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Switching {
    /// Control ticks run (plant steps in continuous mode), up to a divergence.
    pub ticks: u64,
    /// Reversals of the torque's change, per joint.
    pub flips: [u64; 2],
}

impl Switching {
    /// The fraction of ticks at which joint `j`'s torque change reversed: of `ticks − 2`,
    /// since the first tick has no change and the second none to reverse (0 with < 3 ticks).
    pub fn fraction(&self, j: usize) -> f64 {
        if self.ticks < 3 {
            0.0
        } else {
            self.flips[j] as f64 / (self.ticks - 2) as f64
        }
    }
}

/// The names of the scalar metrics a study can put a spec on or rank by.
pub const METRIC_NAMES: &[&str] = &[
    "task.pos.max",
    "task.pos.mean",
    "task.pos.rms",
    "task.x.pos.max",
    "task.x.pos.mean",
    "task.x.pos.rms",
    "task.y.pos.max",
    "task.y.pos.mean",
    "task.y.pos.rms",
    "task.vel.max",
    "task.vel.mean",
    "task.vel.rms",
    "task.x.vel.max",
    "task.x.vel.rms",
    "task.y.vel.max",
    "task.y.vel.rms",
    "joint1.pos.max",
    "joint1.pos.mean",
    "joint1.pos.rms",
    "joint2.pos.max",
    "joint2.pos.mean",
    "joint2.pos.rms",
    "joint1.vel.max",
    "joint1.vel.rms",
    "joint2.vel.max",
    "joint2.vel.rms",
    "joint1.tau.max",
    "joint1.tau.rms",
    "joint2.tau.max",
    "joint2.tau.rms",
    "tau.max",
    "tau.rms",
    "joint1.tv",
    "joint2.tv",
    "tv",
    "mu",
    // --- Fraction of time in torque saturation.
    "joint1.sat",
    "joint2.sat",
    "sat",
    // --- How often the torque reverses (a period-2 cycle at 1).
    "joint1.switching",
    "joint2.switching",
    "switching",
];

impl Metrics {
    /// Finalize the accumulators of lane `lane` of a state after `steps` requested steps.
    /// `every`: plant steps per control tick (1 in continuous mode). `theta0`, `mu0`: the
    /// controller's initial adaptive states (the state holds deviations).
    pub fn from_state<T: Real>(
        st: &State<T>,
        lane: usize,
        steps: u64,
        dt: f64,
        every: u32,
        theta0: &[[f64; NSETS]; 2],
        mu0: f64,
    ) -> Metrics {
        let l = |x: T| x.lane(lane);
        let diverged = l(st.diverged) > 0.5;
        let t_div = l(st.t_div);
        let n = if diverged {
            ((t_div / dt).round() as u64).saturating_sub(1)
        } else {
            steps
        };
        let nf = (n.max(1)) as f64;
        let stat = |j: usize| {
            let sum = l(st.sum_hi[j]) + l(st.sum_lo[j]);
            let sq = l(st.sq_hi[j]) + l(st.sq_lo[j]);
            Stat3 {
                max: l(st.max[j]),
                mean: sum / nf,
                rms: (sq / nf).max(0.0).sqrt(),
            }
        };
        let tv = |j: usize| (l(st.sum_hi[j]) + l(st.sum_lo[j])) / (nf * dt);
        // Ticks at k = 0, every, 2·every, … of the n steps run.
        let switching = Switching {
            ticks: n.div_ceil(u64::from(every.max(1))),
            flips: [l(st.flips[0]) as u64, l(st.flips[1]) as u64],
        };
        let joint = |i: usize| JointMetrics {
            pos: stat(q::E1 + i),
            vel: stat(q::ED1 + i),
            tau: stat(q::TAU1 + i),
            tv: tv(q::DTAU1 + i),
            sat: stat(q::SAT1 + i).mean,
            switching: switching.fraction(i),
        };
        let axis = |p: usize, v: usize| AxisMetrics {
            pos: stat(p),
            vel: stat(v),
        };
        let mut theta = [[0.0; NSETS]; 2];
        for (i, row) in theta.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = theta0[i][j] + l(st.y[4 + i * NSETS + j]);
            }
        }
        Metrics {
            joint: [joint(0), joint(1)],
            task: [axis(q::PX, q::VX), axis(q::PY, q::VY), axis(q::PN, q::VN)],
            theta,
            mu: mu0 + l(st.y[super::NY - 1]),
            diverged,
            diverged_at: diverged.then_some(t_div),
            steps: n,
            switching,
        }
    }

    /// A scalar metric by name (see [`METRIC_NAMES`]); units: m, m/s, rad, rad/s, N·m, N·m/s.
    pub fn get(&self, name: &str) -> Option<f64> {
        let j = &self.joint;
        let t = &self.task;
        Some(match name {
            "task.pos.max" => t[2].pos.max,
            "task.pos.mean" => t[2].pos.mean,
            "task.pos.rms" => t[2].pos.rms,
            "task.x.pos.max" => t[0].pos.max,
            "task.x.pos.mean" => t[0].pos.mean,
            "task.x.pos.rms" => t[0].pos.rms,
            "task.y.pos.max" => t[1].pos.max,
            "task.y.pos.mean" => t[1].pos.mean,
            "task.y.pos.rms" => t[1].pos.rms,
            "task.vel.max" => t[2].vel.max,
            "task.vel.mean" => t[2].vel.mean,
            "task.vel.rms" => t[2].vel.rms,
            "task.x.vel.max" => t[0].vel.max,
            "task.x.vel.rms" => t[0].vel.rms,
            "task.y.vel.max" => t[1].vel.max,
            "task.y.vel.rms" => t[1].vel.rms,
            "joint1.pos.max" => j[0].pos.max,
            "joint1.pos.mean" => j[0].pos.mean,
            "joint1.pos.rms" => j[0].pos.rms,
            "joint2.pos.max" => j[1].pos.max,
            "joint2.pos.mean" => j[1].pos.mean,
            "joint2.pos.rms" => j[1].pos.rms,
            "joint1.vel.max" => j[0].vel.max,
            "joint1.vel.rms" => j[0].vel.rms,
            "joint2.vel.max" => j[1].vel.max,
            "joint2.vel.rms" => j[1].vel.rms,
            "joint1.tau.max" => j[0].tau.max,
            "joint1.tau.rms" => j[0].tau.rms,
            "joint2.tau.max" => j[1].tau.max,
            "joint2.tau.rms" => j[1].tau.rms,
            "tau.max" => j[0].tau.max.max(j[1].tau.max),
            "tau.rms" => (0.5 * (j[0].tau.rms.powi(2) + j[1].tau.rms.powi(2))).sqrt(),
            "joint1.tv" => j[0].tv,
            "joint2.tv" => j[1].tv,
            "tv" => j[0].tv + j[1].tv,
            "mu" => self.mu,
            "joint1.sat" => j[0].sat,
            "joint2.sat" => j[1].sat,
            "sat" => j[0].sat.max(j[1].sat),
            "joint1.switching" => j[0].switching,
            "joint2.switching" => j[1].switching,
            "switching" => j[0].switching.max(j[1].switching),
            _ => return None,
        })
    }

    /// Every scalar metric as (name, value), in [`METRIC_NAMES`] order.
    pub fn all(&self) -> Vec<(&'static str, f64)> {
        METRIC_NAMES
            .iter()
            .map(|n| (*n, self.get(n).expect("every listed name resolves")))
            .collect()
    }
}

// "Did you mean" for a misspelt metric name.
/// The message for an unknown metric name: the nearest known name (by edit distance) as a
/// suggestion, then every name.
pub fn unknown_metric_message(name: &str) -> String {
    let dist = |a: &str, b: &str| {
        let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
        let mut row: Vec<usize> = (0..=b.len()).collect();
        for i in 1..=a.len() {
            let mut prev = row[0];
            row[0] = i;
            for j in 1..=b.len() {
                let cur = row[j];
                row[j] = (row[j] + 1)
                    .min(row[j - 1] + 1)
                    .min(prev + usize::from(a[i - 1] != b[j - 1]));
                prev = cur;
            }
        }
        row[b.len()]
    };
    let best = METRIC_NAMES.iter().min_by_key(|m| (dist(name, m), m.len()));
    let hint = match best {
        Some(m) if dist(name, m) <= name.len().max(4) / 2 => format!("did you mean '{m}'? "),
        _ => String::new(),
    };
    format!(
        "unknown metric '{name}' ({hint}expected one of {})",
        METRIC_NAMES.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_metric_suggests_the_nearest_name() {
        assert!(unknown_metric_message("task.pos.mxa").contains("did you mean 'task.pos.max'?"));
        assert!(unknown_metric_message("joint1.tau.rsm").contains("did you mean 'joint1.tau.rms'?"));
        assert!(unknown_metric_message("tvv").contains("did you mean 'tv'?"));
        // Nothing close: no suggestion, still the list.
        let m = unknown_metric_message("zzzzzzzzzzzz");
        assert!(!m.contains("did you mean") && m.contains("task.pos.max"));
    }
}
