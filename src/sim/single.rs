//! One plant stepped alone, outside the batch backends: the replays of picked plants, the
//! step-size check and subset simulation's single runs. [`run_traced`] records a trace
//! (regular or peak-detecting), and keeps every step of a zoom window.

use super::{adapt_of, step, Batch, Metrics, State, StepConsts};
use crate::control::{control_law, Gains, NSETS};
use crate::model::kinematics::{Geometry, RefSample, Reference};
use crate::model::{Plant, Pose};
use crate::real::Real;
use serde::Serialize;

/// One sample of a single-plant trace (f64 replay, for figures).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TracePoint {
    pub t: f64,
    pub q: [f64; 2],
    pub q_ref: [f64; 2],
    pub qd: [f64; 2],
    pub qd_ref: [f64; 2],
    pub e: [f64; 2],
    pub ed: [f64; 2],
    /// Torque applied over the step that ends here (RK4-weighted or held).
    pub tau: [f64; 2],
    /// The law evaluated at the step boundary: sliding variable, switching and robust terms.
    pub s: [f64; 2],
    pub k: [f64; 2],
    pub tau_r: [f64; 2],
    pub xi: [[f64; NSETS]; 2],
    pub theta: [[f64; NSETS]; 2],
    pub mu: f64,
    pub x: [f64; 2],
    pub x_ref: [f64; 2],
}

/// Step `k → k + 1` of one plant against `reference`: its samples `2k`, `2k + 1` and
/// `2k + 2` (the step's start, half step and end), with the reference's difference over
/// `c`'s control period ([`Reference::sample_every`]). The single-plant runs' form of
/// [`step`].
pub fn step_on<T: Real>(
    c: &StepConsts<T>,
    plant: &Plant<T>,
    gains: &Gains<T>,
    st: &mut State<T>,
    reference: &Reference,
    k: u64,
) {
    let j = 2 * k as usize;
    step(
        c,
        plant,
        gains,
        st,
        k as u32,
        &reference.sample_every(j, c.every),
        &reference.sample_every(j + 1, c.every),
        &reference.sample_every(j + 2, c.every),
    );
}

/// A single plant stepped in `T` from `k = 0` to `batch.steps` (no chunking), with an
/// optional trace every `trace_every` steps. Returns the metrics and the trace.
pub fn run_single<T: Real>(
    batch: &Batch,
    i: usize,
    trace_every: Option<u64>,
) -> (Metrics, Vec<TracePoint>) {
    let r = run_traced::<T>(batch, i, trace_every.map(TraceSampling::Every), None);
    (r.metrics, r.trace)
}

/// What [`run_traced`] returns.
#[derive(Debug, Clone)]
pub struct Traced {
    pub metrics: Metrics,
    pub trace: Vec<TracePoint>,
    /// Every step of the zoom window (the steps ending in it), up to a divergence.
    pub zoom: Vec<TracePoint>,
}

/// How [`run_traced`] picks the steps it traces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TraceSampling {
    /// Every `n`-th step: regular samples (the statistics over a trace need them).
    Every(u64),
    /// Peak detection over bins of `n` steps, as an oscilloscope's: of each bin, the steps at
    /// which either joint's applied torque is lowest and highest (up to four, in time order;
    /// one when the torque is constant), so a law that switches every tick is drawn as the
    /// band it is, not as one smooth curve through every n-th value. Each point is a true
    /// sample of that step; the bins end at multiples of `n` and at the last step.
    Peaks(u64),
}

/// [`run_single`] with the trace's sampling chosen, how often the torque reversed, and every
/// step whose end lies in `zoom` (step indices `k + 1`).
pub fn run_traced<T: Real>(
    batch: &Batch,
    i: usize,
    sampling: Option<TraceSampling>,
    zoom: Option<std::ops::Range<u64>>,
) -> Traced {
    let c = StepConsts::<T>::of(batch);
    let plant = batch.plant::<T>(i);
    let gains = batch.controller_for(i).to::<T>();
    let g64 = batch.controller_for(i).to::<f64>();
    let refs = &batch.reference;
    let mut st = State::initial_at(&plant, &gains, &c, &refs.sample(0));
    let mut trace = Vec::new();
    // The true tip is the real robot's (its link lengths may differ from the model's).
    let arm = &batch.plants[i].arm;
    let real = Geometry {
        l1: arm.l1,
        l2: arm.l2,
    };
    let push = |trace: &mut Vec<TracePoint>, st: &State<T>, k: u64| {
        trace.push(trace_point(batch, &g64, &real, st, k));
    };
    if sampling.is_some() {
        push(&mut trace, &st, 0);
    }
    // Peak detection: per joint, the bin's (torque, step, state) at its lowest and highest.
    type Extreme<T> = Option<(f64, u64, State<T>)>;
    let mut peaks: [Extreme<T>; 4] = [None; 4];
    let mut zoomed = Vec::new();
    for k in 0..batch.steps {
        step_on(&c, &plant, &gains, &mut st, refs, k);
        let live = st.diverged.lane(0) < 0.5;
        if live && zoom.as_ref().is_some_and(|z| z.contains(&(k + 1))) {
            push(&mut zoomed, &st, k + 1);
        }
        match sampling {
            Some(TraceSampling::Every(n)) if (k + 1) % n.max(1) == 0 && live => {
                push(&mut trace, &st, k + 1);
            }
            Some(TraceSampling::Peaks(n)) => {
                if live {
                    for j in 0..2 {
                        let tau = st.prev_tau[j].lane(0);
                        let lo = &mut peaks[2 * j];
                        if lo.as_ref().is_none_or(|p| tau < p.0) {
                            *lo = Some((tau, k + 1, st));
                        }
                        let hi = &mut peaks[2 * j + 1];
                        if hi.as_ref().is_none_or(|p| tau > p.0) {
                            *hi = Some((tau, k + 1, st));
                        }
                    }
                }
                if (k + 1) % n.max(1) == 0 || k + 1 == batch.steps {
                    let mut picked: Vec<(u64, State<T>)> = peaks
                        .iter_mut()
                        .filter_map(|p| p.take())
                        .map(|p| (p.1, p.2))
                        .collect();
                    picked.sort_by_key(|p| p.0);
                    picked.dedup_by_key(|p| p.0);
                    for (kk, s) in &picked {
                        push(&mut trace, s, *kk);
                    }
                }
            }
            _ => {}
        }
    }
    let g = &batch.controller_for(i).gains;
    Traced {
        metrics: Metrics::from_state(
            &st,
            0,
            batch.steps,
            batch.dt,
            c.every.max(1),
            &g.theta0,
            g.mu0,
        ),
        trace,
        zoom: zoomed,
    }
}

/// `g64`: the plant's controller in f64, built once per run from the batch's spec.
fn trace_point<T: Real>(
    batch: &Batch,
    g64: &Gains<f64>,
    real: &Geometry,
    st: &State<T>,
    k: u64,
) -> TracePoint {
    let r = batch.reference.points[2 * k as usize];
    let l = |x: T| x.lane(0);
    let e = [l(st.y[0]), l(st.y[1])];
    let ed = [l(st.y[2]), l(st.y[3])];
    let q = [r.q[0] + e[0], r.q[1] + e[1]];
    let qd = [r.qd[0] + ed[0], r.qd[1] + ed[1]];
    // The law at the boundary, in f64, for its parts.
    let ad = adapt_of(g64, &st.y.map(l));
    let rs = RefSample::<f64>::from_point(&r);
    let out = control_law(batch.kind, g64, &ad, &Pose::new(q), qd, e, ed, &rs);
    let xi = [
        crate::control::fuzzy_weights(out.s[0], g64),
        crate::control::fuzzy_weights(out.s[1], g64),
    ];
    let geo = &batch.geometry;
    TracePoint {
        t: k as f64 * batch.dt,
        q,
        q_ref: r.q,
        qd,
        qd_ref: r.qd,
        e,
        ed,
        tau: if k == 0 { out.tau } else { st.prev_tau.map(l) },
        s: out.s,
        k: out.k,
        tau_r: out.tau_r,
        xi,
        theta: ad.theta,
        mu: ad.mu,
        x: crate::model::kinematics::fk(real, q),
        x_ref: crate::model::kinematics::fk(geo, r.q),
    }
}
