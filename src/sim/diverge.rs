//! Where and why a plant diverges: the step, the time and the check that failed,
//! for the report's replay of diverged plants.
//!
//! [`super::step`] marks a plant diverged when the state after a step is non-finite or a
//! joint error or error rate leaves [`super::Bounds`], and keeps the last finite state, so
//! the failing state itself is never stored. [`divergence`] steps the plant as
//! [`super::run_single`] does until the mark appears, then repeats that one step from the
//! state before it with the bounds lifted: a finite result shows which joint left which
//! bound and by how much; a non-finite one says the state (or the torque) overflowed.
//! Cost: one more run of the plant up to its divergence.

use super::{step_on, Batch, State, StepConsts};
use crate::real::Real;
use serde::Serialize;

/// What failed at a plant's divergence.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Divergence {
    /// The step `k → k + 1` after which the state failed the check: `k + 1`.
    pub step: u64,
    /// Its time `(k + 1)·dt`, s.
    pub t: f64,
    /// The joint (1 or 2) whose error or error rate left its bound; `None` when the state
    /// or the torque became non-finite (the step does not say which component did); then
    /// absent from summary.json, as are `value` and `bound`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint: Option<usize>,
    /// [`ERROR`], [`RATE`] or [`NON_FINITE`].
    pub check: &'static str,
    /// The value that left the bound (rad for an error, rad/s for a rate); `None` when
    /// non-finite.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// The bound it left (`sim.divergence_error` or `sim.divergence_rate`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bound: Option<f64>,
}

/// [`Divergence::check`]: `|e_i|` above the error bound.
pub const ERROR: &str = "error";
/// [`Divergence::check`]: `|ė_i|` above the rate bound.
pub const RATE: &str = "rate";
/// [`Divergence::check`]: a non-finite state or torque.
pub const NON_FINITE: &str = "non-finite";

/// Where plant `i` of `batch` diverges when stepped in `T` (as [`super::run_single`] steps
/// it), or `None` when it stays within bounds over the horizon.
pub fn divergence<T: Real>(batch: &Batch, i: usize) -> Option<Divergence> {
    let c = StepConsts::<T>::of(batch);
    let lifted = StepConsts {
        e_max: T::c(f64::INFINITY),
        ed_max: T::c(f64::INFINITY),
        ..c
    };
    let plant = batch.plant::<T>(i);
    let gains = batch.controller_for(i).to::<T>();
    let refs = &batch.reference;
    let mut st = State::initial_at(&plant, &gains, &c, &refs.sample(0));
    let go = |c: &StepConsts<T>, st: &mut State<T>, k: u64| step_on(c, &plant, &gains, st, refs, k);
    for k in 0..batch.steps {
        let before = st;
        go(&c, &mut st, k);
        if st.diverged.lane(0) < 0.5 {
            continue;
        }
        let t = st.t_div.lane(0);
        let mut probe = before;
        go(&lifted, &mut probe, k);
        let (e_max, ed_max) = (batch.bounds.e_max, batch.bounds.ed_max);
        let y = probe.y.map(|v| v.lane(0));
        let mut out = Divergence {
            step: k + 1,
            t,
            joint: None,
            check: NON_FINITE,
            value: None,
            bound: None,
        };
        if probe.diverged.lane(0) < 0.5 {
            // Finite: the first check that failed, joint 1 before joint 2, the error before
            // the rate (the step's order of checks).
            let hit = (0..2).find_map(|j| {
                if y[j].abs() > e_max {
                    Some((j, ERROR, y[j], e_max))
                } else if y[2 + j].abs() > ed_max {
                    Some((j, RATE, y[2 + j], ed_max))
                } else {
                    None
                }
            });
            if let Some((j, check, v, b)) = hit {
                out.joint = Some(j + 1);
                out.check = check;
                out.value = Some(v);
                out.bound = Some(b);
            }
        }
        return Some(out);
    }
    None
}
