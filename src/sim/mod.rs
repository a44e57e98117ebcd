//! Stepping: the RK4 step of one plant under one law, the metrics accumulated while stepping,
//! the [`Batch`] a study hands to a backend, and the [`Backend`]s.
//!
//! The integrated state is the deviation from the reference (`e = q − q_d`, `ė`) plus the
//! adaptive states, so f32 keeps its digits where the metrics live (README.md, Model:
//! integration). Time is `k·dt`, never an accumulated sum. Two controller modes:
//! `continuous` (the law inside every RK4 stage, adaptive states integrated with the plant;
//! the torque applied over a step is the RK4-weighted `(τ1 + 2τ2 + 2τ3 + τ4)/6`) and `sampled`
//! (a digital controller every `every` plant steps, its torque held, its adaptive states
//! updated at its own rate by forward Euler). Twin: `step` in `shaders/afsmc.wgsl`.

pub mod cpu;
pub mod digital;
pub mod gpu;
pub mod metrics;
pub mod noise;
pub mod normal_table;
pub mod stability;
// One plant alone: traced replays, their peak detection, reversals and zoom.
pub mod single;
// Where and why a replayed plant diverges.
pub mod diverge;

use crate::control::{control_law, Adapt, ControllerKind, GainSpec, Gains, NSETS};
use crate::model::digital::MAX_DELAY;
use crate::model::kinematics::{task_error, Geometry, RefSample, Reference};
use crate::model::{ArmParams, Dyn, Plant, PlantSpec, Pose};
use crate::real::Real;
pub use metrics::{Metrics, Switching, NQ};
use serde::{Deserialize, Serialize};
pub use single::{run_single, run_traced, step_on, TracePoint, TraceSampling, Traced};
use std::sync::Arc;

/// Number of integrated components: e (2), ė (2), Δθ (2 × 5), Δμ̂ (1). The adaptive states
/// are integrated as deviations from their initial values (`θ = θ0 + Δθ`, `μ̂ = μ0 + Δμ̂`):
/// their per-step increments (~10⁻⁷) are below the f32 spacing of θ itself (~2·10⁻⁷ at 2),
/// and adding them to θ directly would round most of them away.
pub const NY: usize = 4 + 2 * NSETS + 1;
/// Steps per block of the two-level (blocked) metric sums: partial sums are folded into the
/// totals every `BLOCK` steps (by step index, so chunking cannot change the result), which
/// keeps f32 sums over 10⁵ steps accurate to a few ulps.
pub const BLOCK: u32 = 1024;

/// How the controller is connected to the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "mode")]
pub enum Mode {
    /// The law inside every RK4 stage (the paper's ODE reading).
    Continuous,
    /// A digital controller every `every` plant steps, torque held in between.
    Sampled { every: u32 },
}

impl Mode {
    pub fn code(&self) -> u32 {
        match self {
            Mode::Continuous => 0,
            Mode::Sampled { every } => *every,
        }
    }
}

/// What the controller is: its gains and the arm it believes it drives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ControllerSpec {
    pub gains: GainSpec,
    pub model: ArmParams,
}

impl ControllerSpec {
    pub fn to<T: Real>(&self) -> Gains<T> {
        self.gains.to(self.model.dyn_coeffs().to())
    }
}

/// When a plant counts as diverged (besides any non-finite state).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// |e_i| above this, rad.
    pub e_max: f64,
    /// |ė_i| above this, rad/s.
    pub ed_max: f64,
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds {
            e_max: 1.0,
            ed_max: 100.0,
        }
    }
}

/// Everything a backend needs: a pure description, all randomness already resolved.
#[derive(Debug, Clone)]
pub struct Batch {
    pub kind: ControllerKind,
    pub mode: Mode,
    pub dt: f64,
    pub steps: u64,
    pub geometry: Geometry,
    /// Shared by every plant: sampled at every half step.
    pub reference: Arc<Reference>,
    pub plants: Vec<PlantSpec>,
    /// One controller for all plants, or one per plant (tuning puts candidates side by side).
    pub controllers: Vec<ControllerSpec>,
    pub bounds: Bounds,
}

impl Batch {
    pub fn controller_for(&self, i: usize) -> &ControllerSpec {
        if self.controllers.len() == 1 {
            &self.controllers[0]
        } else {
            &self.controllers[i]
        }
    }

    pub fn check(&self) -> Result<(), SimError> {
        if self.controllers.len() != 1 && self.controllers.len() != self.plants.len() {
            return Err(SimError::Invalid(format!(
                "batch has {} plants but {} controllers (need 1 or one per plant)",
                self.plants.len(),
                self.controllers.len()
            )));
        }
        if self.reference.steps < self.steps || (self.reference.dt - self.dt).abs() > 0.0 {
            return Err(SimError::Invalid(
                "reference table does not cover the batch's horizon and step".into(),
            ));
        }
        if let Mode::Sampled { every } = self.mode {
            if every == 0 {
                return Err(SimError::Invalid("sampled mode needs every ≥ 1".into()));
            }
        }
        Ok(())
    }

    /// Plant `i` in `T`, with the per-control-period quantities of this batch's mode.
    pub fn plant<T: Real>(&self, i: usize) -> Plant<T> {
        let t_ctrl = match self.mode {
            Mode::Continuous => 0.0,
            Mode::Sampled { every } => every as f64 * self.dt,
        };
        let mut p: Plant<T> = self.plants[i].to_at(t_ctrl);
        let arm = &self.plants[i].arm;
        p.dl = [
            T::c(arm.l1 - self.geometry.l1),
            T::c(arm.l2 - self.geometry.l2),
        ];
        p
    }

    pub fn plant_steps(&self) -> u64 {
        self.plants.len() as u64 * self.steps
    }
}

/// Errors of a backend run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("invalid batch: {0}")]
    Invalid(String),
    #[error("GPU: {0}")]
    Gpu(String),
    /// [`stop::request`] was called while the batch ran (Ctrl-C in the Python module).
    #[error("interrupted")]
    Interrupted,
}

/// A request to stop the batches running in this process: the backends look at it between
/// packs of plants (CPU) and between dispatches (GPU) and return [`SimError::Interrupted`].
/// The CLI ends the process on a signal instead; the Python module, which must return to
/// the interpreter with a `KeyboardInterrupt`, asks through this.
pub mod stop {
    use std::sync::atomic::{AtomicBool, Ordering};

    static STOP: AtomicBool = AtomicBool::new(false);

    /// Ask every running batch to stop.
    pub fn request() {
        STOP.store(true, Ordering::Relaxed);
    }

    /// Let batches run again (after the interrupted call has returned).
    pub fn clear() {
        STOP.store(false, Ordering::Relaxed);
    }

    /// True while a stop is requested.
    pub fn requested() -> bool {
        STOP.load(Ordering::Relaxed)
    }
}

/// A backend maps a batch to one metrics record per plant, in order.
pub trait Backend {
    fn name(&self) -> String;
    fn run(&self, batch: &Batch, progress: &(dyn Fn(u64) + Sync))
        -> Result<Vec<Metrics>, SimError>;
}

/// The per-plant simulation state. `#[repr(C)]`, all fields `T`: for `T = f32` it is the
/// `State` struct of the WGSL kernel, field for field (see the layout test).
///
/// Twin: `struct State` in `shaders/afsmc.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<T> {
    /// Integrated components: `[e1, e2, ė1, ė2, Δθ1 (5), Δθ2 (5), Δμ̂]`.
    pub y: [T; NY],
    /// The digital controller's held torque (sampled mode).
    pub held: [T; 2],
    /// The torque applied over the previous step (for the total variation).
    pub prev_tau: [T; 2],
    // The torque's reversals (the switching metrics), beside the torque they follow: where
    // fields sit in this struct moves the SIMD path's speed by several % (BENCHMARKS.md).
    /// The applied torque's last significant change per joint, N·m (0 before any; only
    /// its sign is used, see `reversals`).
    pub rev_last: [T; 2],
    /// How often that sign has flipped, per joint (an exact integer in f32 to 2²⁴ ticks).
    pub flips: [T; 2],
    /// 0 while alive, 1 once diverged.
    pub diverged: T,
    /// Time of divergence, s (0 while alive).
    pub t_div: T,
    /// Running maxima of the metric quantities (see [`metrics`]).
    pub max: [T; NQ],
    /// Blocked sums: `sum_hi` holds completed blocks, `sum_lo` the current one.
    pub sum_hi: [T; NQ],
    pub sum_lo: [T; NQ],
    pub sq_hi: [T; NQ],
    pub sq_lo: [T; NQ],
    /// The disturbance `d(t_k)` at the start of the next step: the previous step's value at
    /// its end, so each step evaluates `d` at two times (`t + dt/2`, `t + dt`), not four.
    pub dist: [T; 2],
    // --- The digital implementation's state (`digital`).
    /// The previous tick's measured deviations `e_m = q_m − q_d`, rad.
    pub meas_prev: [T; 2],
    /// The (filtered) velocity estimate, rad/s.
    pub vel_filt: [T; 2],
    /// Commands waiting to be applied: `[2j + i]` was computed `j + 1` ticks ago, N·m.
    pub delay_line: [T; 2 * MAX_DELAY],
}

impl<T: Real> State<T> {
    pub fn initial(plant: &Plant<T>, gains: &Gains<T>) -> Self {
        let z = T::c(0.0);
        let _ = gains;
        let mut y = [z; NY];
        y[0] = plant.e0[0];
        y[1] = plant.e0[1];
        y[2] = plant.ed0[0];
        y[3] = plant.ed0[1];
        State {
            y,
            held: [z; 2],
            prev_tau: [z; 2],
            rev_last: [z; 2],
            flips: [z; 2],
            diverged: z,
            t_div: z,
            max: [z; NQ],
            sum_hi: [z; NQ],
            sum_lo: [z; NQ],
            sq_hi: [z; NQ],
            sq_lo: [z; NQ],
            dist: [z; 2],
            meas_prev: [z; 2],
            vel_filt: [z; 2],
            delay_line: [z; 2 * MAX_DELAY],
        }
    }

    /// [`State::initial`] with the running maxima seeded at `t_0`: the error quantities
    /// (`|e|`, `|ė|`, the task-space errors) at the initial state, so an initial offset is its
    /// own peak. `r0` is the reference at `t = 0`. The torque and its variation have no value
    /// at `t_0` (the applied torque is a per-step quantity), so their maxima start at 0.
    /// Sums (mean, RMS) stay over the step ends `t_1 … t_N` (see [`metrics`]).
    ///
    /// Built on the host for every backend (the GPU uploads it), so CPU and GPU start from the
    /// same state; the shader has no twin of it.
    pub fn initial_at(
        plant: &Plant<T>,
        gains: &Gains<T>,
        c: &StepConsts<T>,
        r0: &RefSample<T>,
    ) -> Self {
        let mut st = State::initial(plant, gains);
        let e = [st.y[0], st.y[1]];
        let ed = [st.y[2], st.y[3]];
        let (dp, dv) = task_error(c.l1, c.l2, plant.dl, r0, e, ed);
        let seed = [
            (metrics::q::E1, e[0].abs()),
            (metrics::q::E2, e[1].abs()),
            (metrics::q::ED1, ed[0].abs()),
            (metrics::q::ED2, ed[1].abs()),
            (metrics::q::PX, dp[0].abs()),
            (metrics::q::PY, dp[1].abs()),
            (metrics::q::PN, dp[0].mul_add(dp[0], dp[1] * dp[1]).sqrt()),
            (metrics::q::VX, dv[0].abs()),
            (metrics::q::VY, dv[1].abs()),
            (metrics::q::VN, dv[0].mul_add(dv[0], dv[1] * dv[1]).sqrt()),
        ];
        for (j, x) in seed {
            st.max[j] = x;
        }
        st
    }

    pub fn adapt(&self, gains: &Gains<T>) -> Adapt<T> {
        adapt_of(gains, &self.y)
    }
}

/// `θ = θ0 + Δθ`, `μ̂ = μ0 + Δμ̂`.
///
/// Twin: `fn adapt_of` in `shaders/afsmc.wgsl`.
#[inline(always)]
fn adapt_of<T: Real>(g: &Gains<T>, y: &[T; NY]) -> Adapt<T> {
    let mut theta = g.theta0;
    for i in 0..2 {
        for l in 0..NSETS {
            theta[i][l] += y[4 + i * NSETS + l];
        }
    }
    Adapt {
        theta,
        mu: g.mu0 + y[NY - 1],
    }
}

/// The per-batch constants of a step, in the simulation scalar. Twin: `Params` uniform.
#[derive(Debug, Clone, Copy)]
pub struct StepConsts<T> {
    pub kind: ControllerKind,
    /// 0 = continuous, n = sampled every n steps.
    pub every: u32,
    pub dt: T,
    pub half_dt: T,
    pub sixth_dt: T,
    /// Control period (sampled mode), s.
    pub t_ctrl: T,
    pub l1: T,
    pub l2: T,
    pub e_max: T,
    pub ed_max: T,
}

impl<T: Real> StepConsts<T> {
    pub fn of(batch: &Batch) -> Self {
        let every = batch.mode.code();
        StepConsts {
            kind: batch.kind,
            every,
            dt: T::c(batch.dt),
            half_dt: T::c(batch.dt * 0.5),
            sixth_dt: T::c(batch.dt / 6.0),
            t_ctrl: T::c(batch.dt * every as f64),
            l1: T::c(batch.geometry.l1),
            l2: T::c(batch.geometry.l2),
            e_max: T::c(batch.bounds.e_max),
            ed_max: T::c(batch.bounds.ed_max),
        }
    }
}

/// Time of half-step `j` (`t = j·dt/2`), computed as the shader does: `(k + frac)·dt`.
///
/// Twin: `fn stage_time` in `shaders/afsmc.wgsl`.
#[inline(always)]
fn stage_time<T: Real>(k: u32, half: bool, dt: T) -> T {
    let kk = T::c(k as f64);
    if half {
        (kk + T::c(0.5)) * dt
    } else {
        kk * dt
    }
}

/// What a stage of the closed loop gives: `ẏ` and the torque applied. `d` is the
/// disturbance at the stage's time, `dn` the plant's dynamics over the step
/// (`Plant::dynamics_at` its start). With `held = Some(τ)` (sampled mode) the law is not
/// evaluated and the adaptive rates are 0.
///
/// Twin: `fn deriv` in `shaders/afsmc.wgsl`.
// The argument list mirrors the WGSL twin's signature.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn deriv<T: Real>(
    c: &StepConsts<T>,
    plant: &Plant<T>,
    dn: &Dyn<T>,
    gains: &Gains<T>,
    y: &[T; NY],
    d: [T; 2],
    r: &RefSample<T>,
    held: Option<[T; 2]>,
) -> ([T; NY], [T; 2]) {
    let z = T::c(0.0);
    let e = [y[0], y[1]];
    let ed = [y[2], y[3]];
    let q = [r.q[0] + e[0], r.q[1] + e[1]];
    let qdot = [r.qd[0] + ed[0], r.qd[1] + ed[1]];
    let pose = Pose::new(q);
    let mut dy = [z; NY];
    let tau = match held {
        Some(tau) => tau,
        None => {
            let out = control_law(c.kind, gains, &adapt_of(gains, y), &pose, qdot, e, ed, r);
            for i in 0..2 {
                for l in 0..NSETS {
                    dy[4 + i * NSETS + l] = out.dtheta[i][l];
                }
            }
            dy[NY - 1] = out.dmu;
            digital::saturate(plant, out.tau)
        }
    };
    let qdd = plant.accel(dn, &pose, qdot, tau, d);
    dy[0] = ed[0];
    dy[1] = ed[1];
    dy[2] = qdd[0] - r.qdd[0];
    dy[3] = qdd[1] - r.qdd[1];
    (dy, tau)
}

/// Twin: `fn axpy` in `shaders/afsmc.wgsl`.
#[inline(always)]
fn axpy<T: Real>(y: &[T; NY], h: T, k: &[T; NY]) -> [T; NY] {
    let mut o = *y;
    for i in 0..NY {
        o[i] = h.mul_add(k[i], y[i]);
    }
    o
}

/// One RK4 step `k → k+1` of one plant (or one pack of lanes), accumulating the metrics at
/// `t_{k+1}`. `r0, rh, r1` are the reference at `t_k`, `t_k + dt/2`, `t_{k+1}`. A lane that
/// diverges keeps its last finite state and stops accumulating. The parts, in order: the
/// digital controller's tick ([`controller_tick`], sampled mode), the four stages
/// ([`rk4`]), the divergence test ([`within_bounds`]), the metric quantities at `t_{k+1}`
/// ([`metric_quantities`]) and the store ([`commit`]). Twin: `fn step` in
/// `shaders/afsmc.wgsl`, split into the same helpers.
// Arguments mirror the WGSL twin (`step` in shaders/afsmc.wgsl) line for line.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn step<T: Real>(
    c: &StepConsts<T>,
    plant: &Plant<T>,
    gains: &Gains<T>,
    st: &mut State<T>,
    k: u32,
    r0: &RefSample<T>,
    rh: &RefSample<T>,
    r1: &RefSample<T>,
) {
    let alive = st.diverged.lt(T::c(0.5));
    if !T::any(alive) {
        return;
    }
    let t0 = stage_time(k, false, c.dt);
    let th = stage_time(k, true, c.dt);
    let t1 = stage_time(k + 1, false, c.dt);
    let mut y0 = st.y;
    let mut held = st.held;
    let mut line = st.delay_line;
    let mut meas = (st.meas_prev, st.vel_filt);
    let mut sampled = None;
    if c.every > 0 {
        if k.is_multiple_of(c.every) {
            let tick = controller_tick(c, plant, gains, st, k, r0, &mut y0, &mut line);
            held = tick.held;
            meas = tick.meas;
        }
        sampled = Some(held);
    }
    let end = rk4(
        c, plant, gains, k, t0, th, t1, &y0, st.dist, r0, rh, r1, sampled,
    );
    let y1 = end.y;
    let tau = end.tau;

    let ok = within_bounds(c, &y1, tau);
    let keep = T::and(alive, ok);
    let newly = T::and(alive, T::not(ok));
    st.diverged = T::select(newly, T::c(1.0), st.diverged);
    st.t_div = T::select(newly, t1, st.t_div);

    let qv = metric_quantities(c, plant, &st.prev_tau, k, r1, &y1, tau);
    let rev = reversals(&st.prev_tau, &st.rev_last, tau, k == 0);
    let flush = (k + 1).is_multiple_of(BLOCK);
    // Without a torque limit in the pack the two saturation quantities are 0 in every lane,
    // and accumulating them leaves their max, sums and squares at 0: skipped (the same bits).
    let nq = if digital::limited(plant) {
        NQ
    } else {
        metrics::q::SAT1
    };
    let next = StepEnd {
        y: &y1,
        qv: &qv,
        tau,
        held,
        dist: end.dist,
        meas,
        line: &line,
        rev,
    };
    // While every lane is alive (nearly every step) the writes need no lane selects: the
    // same values with the `keep` blends compiled out.
    let sampled = c.every > 0;
    if T::all(keep) {
        commit(st, &next, keep, true, nq, flush, sampled);
    } else {
        commit(st, &next, keep, false, nq, flush, sampled);
    }
}

/// What a tick of the digital controller hands back to [`step`]: the torque it now holds and
/// its sensor state (the deviations measured, the velocity estimate).
///
/// Twin: `struct Tick` in `shaders/afsmc.wgsl`.
struct Tick<T> {
    held: [T; 2],
    meas: ([T; 2], [T; 2]),
}

/// The digital controller's tick at step `k` (sampled mode, `k` a multiple of `every`): it
/// measures the state (sensor stage), holds its torque (actuator stage, `line` the delay
/// line), and updates its adaptive states in `y0` at its own rate (forward Euler). With
/// every effect off the stage returns the true e, ė and the torque.
///
/// Twin: `fn controller_tick` in `shaders/afsmc.wgsl`.
// The argument list mirrors the WGSL twin's signature.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn controller_tick<T: Real>(
    c: &StepConsts<T>,
    plant: &Plant<T>,
    gains: &Gains<T>,
    st: &State<T>,
    k: u32,
    r0: &RefSample<T>,
    y0: &mut [T; NY],
    line: &mut [T; 2 * MAX_DELAY],
) -> Tick<T> {
    let tick = k / c.every;
    let m = digital::measure(plant, gains, st, r0, [y0[0], y0[1]], [y0[2], y0[3]], tick);
    let e = m.e;
    let ed = m.ed;
    let q = [r0.q[0] + e[0], r0.q[1] + e[1]];
    let qdot = [r0.qd[0] + ed[0], r0.qd[1] + ed[1]];
    let pose = Pose::new(q);
    let out = control_law(c.kind, gains, &adapt_of(gains, y0), &pose, qdot, e, ed, r0);
    let held = digital::actuate(plant, line, st.held, out.tau);
    let meas = (m.em, m.v);
    for i in 0..2 {
        for l in 0..NSETS {
            let j = 4 + i * NSETS + l;
            y0[j] = c.t_ctrl.mul_add(out.dtheta[i][l], y0[j]);
        }
    }
    y0[NY - 1] = c.t_ctrl.mul_add(out.dmu, y0[NY - 1]);
    Tick { held, meas }
}

/// What the four stages of [`rk4`] give: the state at `t_{k+1}`, the torque applied over
/// the step (RK4-weighted, or held) and the disturbance at `t_{k+1}`.
///
/// Twin: `struct Rk4Out` in `shaders/afsmc.wgsl`.
struct Rk4Out<T> {
    y: [T; NY],
    tau: [T; 2],
    dist: [T; 2],
}

/// The four stages of the RK4 step `k → k+1` from `y0`, at the times `t0, th, t1` (`t_k`,
/// `t_k + dt/2`, `t_{k+1}`) against the reference samples `r0, rh, r1` there. `dist_prev` is
/// the state's disturbance (the previous step's value at its end); `sampled` the held torque
/// in sampled mode.
///
/// Twin: `fn rk4` in `shaders/afsmc.wgsl`.
// Arguments and index loops mirror the WGSL twin's signature and loops.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
#[inline(always)]
fn rk4<T: Real>(
    c: &StepConsts<T>,
    plant: &Plant<T>,
    gains: &Gains<T>,
    k: u32,
    t0: T,
    th: T,
    t1: T,
    y0: &[T; NY],
    dist_prev: [T; 2],
    r0: &RefSample<T>,
    rh: &RefSample<T>,
    r1: &RefSample<T>,
    sampled: Option<[T; 2]>,
) -> Rk4Out<T> {
    // d(t_k) is the previous step's d(t_{k+1}): the same function of the same time.
    // Loads, and the payload switch at step boundaries (the dynamics of a whole step are
    // those at its start, so no RK4 step straddles the jump): `model/loads.rs`.
    let d0 = if k == 0 { plant.load(t0) } else { dist_prev };
    let dh = plant.load(th);
    let d1 = plant.load(t1);
    let dn = plant.dynamics_at(t0);
    let (k1, tau1) = deriv(c, plant, &dn, gains, y0, d0, r0, sampled);
    let (k2, tau2) = deriv(
        c,
        plant,
        &dn,
        gains,
        &axpy(y0, c.half_dt, &k1),
        dh,
        rh,
        sampled,
    );
    let (k3, tau3) = deriv(
        c,
        plant,
        &dn,
        gains,
        &axpy(y0, c.half_dt, &k2),
        dh,
        rh,
        sampled,
    );
    // `k1 + 2 (k2 + k3)` before the last stage, so k1..k3 need not live through it (fewer
    // registers spilled in SIMD); the sum is the same expression as in the shader.
    let two = T::c(2.0);
    let sixth = T::c(1.0 / 6.0);
    let mut acc = *y0;
    for i in 0..NY {
        acc[i] = two.mul_add(k2[i] + k3[i], k1[i]);
    }
    let tau_acc = [
        two.mul_add(tau2[0] + tau3[0], tau1[0]),
        two.mul_add(tau2[1] + tau3[1], tau1[1]),
    ];
    let (k4, tau4) = deriv(c, plant, &dn, gains, &axpy(y0, c.dt, &k3), d1, r1, sampled);
    let mut y1 = *y0;
    for i in 0..NY {
        y1[i] = c.sixth_dt.mul_add(acc[i] + k4[i], y0[i]);
    }
    let tau = [
        (tau_acc[0] + tau4[0]) * sixth,
        (tau_acc[1] + tau4[1]) * sixth,
    ];
    Rk4Out {
        y: y1,
        tau,
        dist: d1,
    }
}

/// The lanes whose step ended within bounds: every component of `y1` and `tau` finite and
/// the errors inside `c`'s bounds. Non-finite by one test: `x · 0` is ±0 for finite `x` and
/// NaN for ±∞ and NaN, so the sum of the 17 products (τ and y) is NaN exactly when some
/// component is not finite (a multiply, 16 multiply-adds and one test instead of 17 tests
/// and their conjunction; the same decision).
///
/// Twin: `fn within_bounds` in `shaders/afsmc.wgsl` (there 17 tests and their conjunction).
#[inline(always)]
fn within_bounds<T: Real>(c: &StepConsts<T>, y1: &[T; NY], tau: [T; 2]) -> T::Mask {
    let zero = T::c(0.0);
    let mut nan = tau[1].mul_add(zero, tau[0] * zero);
    for v in y1.iter() {
        nan = v.mul_add(zero, nan);
    }
    let mut ok = nan.finite();
    for i in 0..2 {
        ok = T::and(ok, T::not(y1[i].abs().gt(c.e_max)));
        ok = T::and(ok, T::not(y1[2 + i].abs().gt(c.ed_max)));
    }
    ok
}

/// The metric quantities at `t_{k+1}` (indices [`metrics::q`]) of the state `y1` and the
/// torque `tau` applied over the step; `prev_tau` is the previous step's torque (the
/// variation is 0 at the first step).
///
/// Twin: `fn metric_quantities` in `shaders/afsmc.wgsl`.
// The argument list mirrors the WGSL twin's signature.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn metric_quantities<T: Real>(
    c: &StepConsts<T>,
    plant: &Plant<T>,
    prev_tau: &[T; 2],
    k: u32,
    r1: &RefSample<T>,
    y1: &[T; NY],
    tau: [T; 2],
) -> [T; NQ] {
    let zero = T::c(0.0);
    let e = [y1[0], y1[1]];
    let ed = [y1[2], y1[3]];
    let (dp, dv) = task_error(c.l1, c.l2, plant.dl, r1, e, ed);
    let first = k == 0;
    let dtau = |i: usize| {
        if first {
            zero
        } else {
            (tau[i] - prev_tau[i]).abs()
        }
    };
    [
        e[0].abs(),
        e[1].abs(),
        ed[0].abs(),
        ed[1].abs(),
        tau[0].abs(),
        tau[1].abs(),
        dp[0].abs(),
        dp[1].abs(),
        dp[0].mul_add(dp[0], dp[1] * dp[1]).sqrt(),
        dv[0].abs(),
        dv[1].abs(),
        dv[0].mul_add(dv[0], dv[1] * dv[1]).sqrt(),
        dtau(0),
        dtau(1),
        digital::saturated(plant, tau[0], 0),
        digital::saturated(plant, tau[1], 1),
    ]
}

/// The smallest torque change [`reversals`] counts, relative to the torque (`2⁻¹⁶`, about
/// 500 f32 ulps), with a floor of 1 N·m under the torque: below it a change is rounding,
/// not a direction. Around a smooth extremum the per-step change passes through zero at
/// the size of f32's rounding, and its sign there is noise; without the threshold a smooth
/// law would "reverse" a few times at every extremum, differently on every backend.
///
/// Twin: `REV_RESOLUTION` in `shaders/afsmc.wgsl`.
pub const REV_RESOLUTION: f64 = 1.0 / 65536.0;

/// The torque's reversals at a step: per joint, the applied torque's last significant
/// change and whether this step's change `τ_k − τ_(k−1)` reversed its sign (1) or not (0).
/// A change is significant when it exceeds [`REV_RESOLUTION`] of `max(|τ_k|, 1 N·m)`. No
/// change at the first step (there is no `τ_(−1)`) nor while the torque is held: in sampled
/// mode the torque only changes at control ticks, so the flips count the ticks at which the
/// change reversed. A law in a period-2 cycle (K·sgn(s) alternating every tick) flips at
/// nearly every tick, a smooth law rarely.
///
/// Twin: `fn reversals` in `shaders/afsmc.wgsl`.
#[inline(always)]
fn reversals<T: Real>(prev_tau: &[T; 2], last: &[T; 2], tau: [T; 2], first: bool) -> Reversals<T> {
    let zero = T::c(0.0);
    let mut r = Reversals {
        last: *last,
        flip: [zero; 2],
    };
    if first {
        return r;
    }
    for i in 0..2 {
        let d = tau[i] - prev_tau[i];
        let floor = tau[i].abs().max(T::c(1.0)) * T::c(REV_RESOLUTION);
        let significant = d.abs().gt(floor);
        // A flip: a significant change against the last one (0 before any: no flip).
        let against = (d * last[i]).lt(zero);
        r.flip[i] = T::select(T::and(significant, against), T::c(1.0), zero);
        r.last[i] = T::select(significant, d, last[i]);
    }
    r
}

/// What [`reversals`] returns.
///
/// Twin: `struct Reversals` in `shaders/afsmc.wgsl`.
#[derive(Clone, Copy)]
struct Reversals<T> {
    last: [T; 2],
    flip: [T; 2],
}

/// What a step hands to [`commit`]: the state at `t_{k+1}` and its metric quantities.
///
/// Twin: `struct StepEnd` in `shaders/afsmc.wgsl`.
struct StepEnd<'a, T> {
    y: &'a [T; NY],
    qv: &'a [T; NQ],
    tau: [T; 2],
    held: [T; 2],
    dist: [T; 2],
    meas: ([T; 2], [T; 2]),
    line: &'a [T; 2 * MAX_DELAY],
    rev: Reversals<T>,
}

/// Accumulate the first `nq` metric quantities and store the new state, in the lanes of
/// `keep` (`all`: every lane, the selects left out). The digital controller's state (held
/// torque, delay line, sensor state) only moves in sampled mode: in continuous mode it is
/// stored back unchanged, so it is not stored. The tail of [`step`].
///
/// Twin: `fn commit` in `shaders/afsmc.wgsl` (which stores every field, through the
/// selects).
#[inline(always)]
fn commit<T: Real>(
    st: &mut State<T>,
    n: &StepEnd<'_, T>,
    keep: T::Mask,
    all: bool,
    nq: usize,
    flush: bool,
    sampled: bool,
) {
    let sel = |new: T, old: T| if all { new } else { T::select(keep, new, old) };
    let zero = T::c(0.0);
    for j in 0..nq {
        let x = n.qv[j];
        st.max[j] = sel(st.max[j].max(x), st.max[j]);
        let lo = st.sum_lo[j] + x;
        let sq = x.mul_add(x, st.sq_lo[j]);
        if flush {
            st.sum_hi[j] = sel(st.sum_hi[j] + lo, st.sum_hi[j]);
            st.sq_hi[j] = sel(st.sq_hi[j] + sq, st.sq_hi[j]);
            st.sum_lo[j] = sel(zero, st.sum_lo[j]);
            st.sq_lo[j] = sel(zero, st.sq_lo[j]);
        } else {
            st.sum_lo[j] = sel(lo, st.sum_lo[j]);
            st.sq_lo[j] = sel(sq, st.sq_lo[j]);
        }
    }
    for i in 0..NY {
        st.y[i] = sel(n.y[i], st.y[i]);
    }
    for i in 0..2 {
        st.prev_tau[i] = sel(n.tau[i], st.prev_tau[i]);
        st.dist[i] = sel(n.dist[i], st.dist[i]);
        st.rev_last[i] = sel(n.rev.last[i], st.rev_last[i]);
        st.flips[i] = sel(st.flips[i] + n.rev.flip[i], st.flips[i]);
    }
    if !sampled {
        return;
    }
    for i in 0..2 {
        st.held[i] = sel(n.held[i], st.held[i]);
        st.meas_prev[i] = sel(n.meas.0[i], st.meas_prev[i]);
        st.vel_filt[i] = sel(n.meas.1[i], st.vel_filt[i]);
    }
    for j in 0..2 * MAX_DELAY {
        st.delay_line[j] = sel(n.line[j], st.delay_line[j]);
    }
}

impl Batch {
    /// The paper's nominal case (section 4, Table 2) with the project's defaults for what the
    /// paper leaves open: one plant, the controller knowing it exactly. For tests and benches;
    /// studies build batches from study files.
    pub fn paper(
        kind: ControllerKind,
        mode: Mode,
        dt: f64,
        horizon: f64,
    ) -> Result<Batch, crate::model::kinematics::KinematicsError> {
        let geometry = Geometry { l1: 0.25, l2: 0.25 };
        let steps = (horizon / dt).round() as u64;
        let path = crate::model::kinematics::CosinePath::paper();
        let reference = Arc::new(Reference::build(&geometry, &path, dt, steps, 0.05)?);
        Ok(Batch {
            kind,
            mode,
            dt,
            steps,
            geometry,
            reference,
            plants: vec![PlantSpec::paper()],
            controllers: vec![ControllerSpec {
                gains: GainSpec::paper_defaults(),
                model: ArmParams::paper(),
            }],
            bounds: Bounds::default(),
        })
    }
}
