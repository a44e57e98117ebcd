//! The plant-side actuator and sensor stage of the digital controller (parameters:
//! `model::digital`, carried in the plant's last fields).
//!
//! At a control tick `m = k / every` of `sampled` mode:
//! 1. [`measure`]: the encoder reads `q + σ_q z` (noise before the encoder), quantized to
//!    `Δ·floor(q/Δ + ½)`; the velocity is the true one (`+ σ_q̇ z`), or the backward
//!    difference of the measured positions over the control period, optionally low-passed
//!    (`v ← v + α (v_raw − v)`). The first tick has no previous reading: its difference is
//!    the true velocity (the drive starts from a known state), and it seeds the filter.
//!    All of it in deviation form (`e_m = q_m − q_d`, never `q_d + e` rounded), so f32 keeps
//!    the digits of `e` that the difference quotient needs. Or a tracker ([`track`]: α-β,
//!    Levant's differentiator, the model-based observer) corrects its prediction by the
//!    innovation `e_m − ê⁻`.
//! 2. the law runs on the measured `(e, ė)`;
//! 3. [`actuate`]: the commanded torque enters a delay line of `delay` periods, is clamped to
//!    `±τ_max`, and the held torque moves toward it by at most `r_max·T` per period.
//!
//! In `continuous` mode only [`saturate`] acts, on each RK4 stage's torque. Every effect is
//! a lane-wise select on its parameter being non-zero, so an effect that is off leaves every
//! bit of the step unchanged. Twin: `digital_measure`, `digital_actuate`, `saturate` in
//! `shaders/afsmc.wgsl`.

use super::noise;
use super::State;
use crate::control::Gains;
use crate::model::digital::MAX_DELAY;
use crate::model::kinematics::RefSample;
use crate::model::{Plant, Pose};
use crate::real::Real;

/// `min(max(x, −lim), lim)` with the project's select-based max/min (NaN stays visible).
///
/// Twin: `fn clamp_sym` in `shaders/afsmc.wgsl`.
#[inline(always)]
fn clamp_sym<T: Real>(x: T, lim: T) -> T {
    x.max(-lim).min(lim)
}

/// Whether some lane of the pack has a torque limit: without one, [`saturate`] is the
/// identity and [`saturated`] is 0, so the step skips both (the same bits).
#[inline(always)]
pub fn limited<T: Real>(p: &Plant<T>) -> bool {
    let z = T::c(0.0);
    T::any(T::or(p.tau_max[0].gt(z), p.tau_max[1].gt(z)))
}

/// Torque saturation `|τ_i| ≤ τ_max,i` where a limit is set.
///
/// Twin: `fn saturate` in `shaders/afsmc.wgsl`.
#[inline(always)]
pub fn saturate<T: Real>(p: &Plant<T>, tau: [T; 2]) -> [T; 2] {
    let z = T::c(0.0);
    // Without a limit in any lane this is the identity: skipped, which takes the clamps off
    // the chain from the law to the acceleration.
    if !limited(p) {
        return tau;
    }
    crate::per_joint!(|i| T::select(p.tau_max[i].gt(z), clamp_sym(tau[i], p.tau_max[i]), tau[i]))
}

/// 1 where joint `i`'s applied torque sits at its limit, else 0 (the saturation-time metric).
///
/// Twin: `fn saturated` in `shaders/afsmc.wgsl`.
#[inline(always)]
pub fn saturated<T: Real>(p: &Plant<T>, tau: T, i: usize) -> T {
    let z = T::c(0.0);
    let at = T::and(p.tau_max[i].gt(z), T::not(tau.abs().lt(p.sat_level[i])));
    T::select(at, T::c(1.0), z)
}

/// The standard normal deviates of channels `ch0` and `ch0 + 1` at `tick`, lane by lane from
/// each lane's key (integer code; the deviates are exact in any precision).
#[inline(always)]
fn normal_pair<T: Real>(p: &Plant<T>, tick: u32, ch0: u32) -> [T; 2] {
    let mut a = [0.0f64; 16];
    let mut b = [0.0f64; 16];
    for l in 0..T::LANES {
        let key = noise::key_from_halves(p.noise_key[0].lane(l), p.noise_key[1].lane(l));
        let base = noise::tick_base(key, tick);
        a[l] = noise::normal(base, ch0) as f64;
        b[l] = noise::normal(base, ch0 + 1) as f64;
    }
    [T::from_lanes(&a[..T::LANES]), T::from_lanes(&b[..T::LANES])]
}

/// What the sensor stage gives the law: the measured errors and the new sensor state.
pub struct Measured<T> {
    pub e: [T; 2],
    pub ed: [T; 2],
    /// The measured deviations `e_m = q_m − q_d` (the next tick's previous reading).
    pub em: [T; 2],
    /// The (filtered) velocity estimate.
    pub v: [T; 2],
}

/// The remainder `r = q_d − n·Δ` of the reference angle on joint `i`'s encoder grid, for an
/// integer `n` (near `q_d/Δ`; any integer serves): the reading `Δ·round((q_d + x)/Δ)` is then
/// `q_d + Δ·round((r + x)/Δ) − r`, with `x` only a deviation. `q_d = q + q_lo` and
/// `Δ = quantum + quantum_lo` come in two parts (the `lo` parts 0 in f64), the product
/// `quantum·n` with its exact rounding error (`fma`), so in f32 `q − quantum·n` is exact
/// (Sterbenz) and
///
/// `|r̂ − r| ≤ 2⁻²²·max(|r|, 2⁻²³|q_d|) + 2⁻⁴⁷|q_d|`,
///
/// about 10⁻¹³ rad at 2²⁴ counts (`|r| ≤ Δ = 3.7·10⁻⁷ rad`, `|q_d| ≤ π`), 3·10⁻⁷ of a count;
/// rounding `q_d + e` in f32 instead loses up to `2⁻²⁴|q_d|` = 1.2·10⁻⁷ rad, 0.3 count. In f64
/// the same bound with 2⁻⁵³. (Needs a fused `fma`, as every GPU and x86-64 with FMA have.)
///
/// Twin: `fn encoder_remainder` in `shaders/afsmc.wgsl`, which forms the product's error with
/// Dekker's two-product (`two_product_err`: WGSL does not promise a fused `fma`, and Mesa's
/// llvmpipe does not fuse it); the exact error is one number, so both give the same bits.
#[inline(always)]
fn encoder_remainder<T: Real>(p: &Plant<T>, r0: &RefSample<T>, i: usize) -> T {
    let n = r0.q[i].mul_add(p.inv_quantum[i], T::c(0.5)).floor();
    let prod = p.quantum[i] * n;
    let prod_err = p.quantum[i].mul_add(n, -prod);
    ((r0.q[i] - prod) - prod_err) + (-n).mul_add(p.quantum_lo[i], r0.q_lo[i])
}

/// The sensor at tick `tick` (see the module doc). `e`, `ed`: the true errors at `t_k`.
///
/// Everything is formed as a deviation from the reference, never through `q_d + e` rounded
/// in `T` (whose f32 spacing at 2 rad, 2.4·10⁻⁷ rad, the difference quotient would turn into
/// ~10⁻³ rad/s of noise): the measured deviation is `e_m = e + σ_q z` (one rounding of
/// `e_m`), with an encoder `e_m = Δ·round((r + e + σ_q z)/Δ) − r` ([`encoder_remainder`]: its
/// error plus an ulp of `e_m` and `m·quantum_lo`, ~2⁻²³|e_m|; the count itself can differ
/// from the exact one only where `(q_d + e + σ_q z)/Δ` lies within ~2⁻²²(|e_m|/Δ + 1) of a
/// half-integer). The differenced velocity is `(e_m − e_m,prev)/T + qd_diff`, `qd_diff` the
/// reference's difference over `T` from the host in f64 ([`RefSample::qd_diff`]).
///
/// Twin: `fn digital_measure` in `shaders/afsmc.wgsl`.
#[inline(always)]
// The argument list mirrors the WGSL twin's signature.
#[allow(clippy::too_many_arguments)]
pub fn measure<T: Real>(
    p: &Plant<T>,
    g: &Gains<T>,
    st: &State<T>,
    r0: &RefSample<T>,
    e: [T; 2],
    ed: [T; 2],
    tick: u32,
) -> Measured<T> {
    let z = T::c(0.0);
    let half = T::c(0.5);
    let first = tick == 0;
    // The noise is drawn only when some lane has some σ (its draws cost integer work), the
    // encoder's remainders only when some lane has an encoder.
    let noisy_q = T::or(p.noise_q[0].gt(z), p.noise_q[1].gt(z));
    let noisy_qd = T::or(p.noise_qd[0].gt(z), p.noise_qd[1].gt(z));
    let zq = if T::any(noisy_q) {
        normal_pair(p, tick, 0)
    } else {
        [z, z]
    };
    let zqd = if T::any(noisy_qd) {
        normal_pair(p, tick, 2)
    } else {
        [z, z]
    };
    let rem = if T::any(T::or(p.quantum[0].gt(z), p.quantum[1].gt(z))) {
        [encoder_remainder(p, r0, 0), encoder_remainder(p, r0, 1)]
    } else {
        [z, z]
    };
    // The trackers run only where some lane has one, the model's prediction only where
    // some lane has the observer (an estimate that is not selected leaves every bit as it was).
    let tracker = T::any(p.vel_kind.gt(T::c(1.5)));
    let observer = p.vel_kind.gt(T::c(3.5));
    let acc = if tracker && !first && T::any(observer) {
        let a = model_acceleration(p, g, st, r0);
        [T::select(observer, a[0], z), T::select(observer, a[1], z)]
    } else {
        [z, z]
    };
    let mut out = Measured {
        e,
        ed,
        em: [z, z],
        v: [z, z],
    };
    for i in 0..2 {
        let qd_true = r0.qd[i] + ed[i];
        let e_noisy = p.noise_q[i].mul_add(zq[i], e[i]);
        let count = (rem[i] + e_noisy).mul_add(p.inv_quantum[i], half).floor();
        let quantized = p.quantum[i].mul_add(count, -rem[i]);
        let e_m = T::select(p.quantum[i].gt(z), quantized, e_noisy);
        let pos_on = T::or(p.quantum[i].gt(z), p.noise_q[i].gt(z));
        out.e[i] = T::select(pos_on, e_m, e[i]);
        out.em[i] = e_m;
        // Velocity: a tachometer (exact + noise) or the difference of readings.
        let qd_noisy = p.noise_qd[i].mul_add(zqd[i], qd_true);
        let ed_exact = T::select(p.noise_qd[i].gt(z), qd_noisy - r0.qd[i], ed[i]);
        let v_raw = if first {
            qd_true
        } else {
            (e_m - st.meas_prev[i]).mul_add(p.inv_t_ctrl, r0.qd_diff[i])
        };
        let filtered = if first {
            v_raw
        } else {
            p.vel_alpha.mul_add(v_raw - st.vel_filt[i], st.vel_filt[i])
        };
        let mut v = T::select(p.vel_alpha.lt(T::c(1.0)), filtered, v_raw);
        if tracker {
            let (e_hat, v_hat) = track(p, st, r0, i, e_m, qd_true, acc[i], first);
            let on = p.vel_kind.gt(T::c(1.5));
            out.em[i] = T::select(on, e_hat, e_m);
            v = T::select(on, v_hat, v);
        }
        out.v[i] = v;
        out.ed[i] = T::select(p.vel_kind.gt(half), v - r0.qd[i], ed_exact);
    }
    out
}

/// One tick of a tracker on joint `i`: the prediction from the previous tick's estimates
/// `(ê, v̂)` (`st.meas_prev`, `st.vel_filt`, in deviation form for the position), then the
/// correction by the innovation `r = e_m − ê⁻`:
///
/// - prediction `ê⁻ = ê + T (v̂ − Δq_d/T) + ½T² â`, `v̂⁻ = v̂ + T â`, with `â` the model's
///   acceleration under the applied torque for the observer ([`model_acceleration`]) and 0
///   for the others (a constant-velocity model);
/// - correction, α-β and observer: `ê = ê⁻ + α r`, `v̂ = v̂⁻ + (β/T) r`;
///   Levant: `ê = ê⁻ + T λ₁ √L |r|^½ sgn r`, `v̂ = v̂⁻ + T λ₀ L sgn r`. That is the
///   differentiator `ż₀ = z₁ − λ₁√L|σ|^½ sgn σ`, `ż₁ = −λ₀ L sgn σ` (`σ = z₀ − f = −r`) by
///   semi-implicit Euler at the control period: the correction with the reading of the tick,
///   the position then advanced with the corrected `z₁`.
///
/// The gains are `(p.est_ge, p.est_gv)` ([`crate::model::digital::DigitalSpec::tracker_gains`]).
/// The first tick seeds `ê = e_m` and `v̂` the true velocity (the drive starts from a known
/// state), as the difference does. Returns `(ê, v̂)` (`v̂` absolute, rad/s).
///
/// Twin: `fn digital_track` in `shaders/afsmc.wgsl`.
// The argument list mirrors the WGSL twin's signature.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn track<T: Real>(
    p: &Plant<T>,
    st: &State<T>,
    r0: &RefSample<T>,
    i: usize,
    e_m: T,
    qd_true: T,
    acc: T,
    first: bool,
) -> (T, T) {
    let z = T::c(0.0);
    let (e_pred, v_pred) = if first {
        (e_m, qd_true)
    } else {
        let h2 = T::c(0.5) * p.t_ctrl * p.t_ctrl;
        let pos = p
            .t_ctrl
            .mul_add(st.vel_filt[i] - r0.qd_diff[i], st.meas_prev[i]);
        (h2.mul_add(acc, pos), p.t_ctrl.mul_add(acc, st.vel_filt[i]))
    };
    let r = e_m - e_pred;
    let sgn = T::select(r.gt(z), T::c(1.0), T::select(r.lt(z), T::c(-1.0), z));
    let levant = T::and(p.vel_kind.gt(T::c(2.5)), p.vel_kind.lt(T::c(3.5)));
    let ce = T::select(levant, p.est_ge * (r.abs().sqrt() * sgn), p.est_ge * r);
    let cv = T::select(levant, p.est_gv * sgn, p.est_gv * r);
    (e_pred + ce, v_pred + cv)
}

/// The observer's model acceleration over the last control period:
/// `â = M̂(q̂)⁻¹ (τ − Ĉ(q̂, v̂) v̂ − Ĝ(q̂))`, with the controller's own model (`g.model`), the
/// torque `τ` held over the period (`st.held`: what the actuator applied, after delay and
/// limits) and the previous tick's estimates, `q̂ = q_d(t_{k−1}) + ê` (`q_d(t_{k−1})` as
/// `q_d − T·Δq_d/T`, ample for the model's trigonometry) and `v̂`. Friction and the
/// disturbance are not in the model: they are what the correction takes up.
///
/// Twin: `fn digital_model_acceleration` in `shaders/afsmc.wgsl`.
#[inline(always)]
fn model_acceleration<T: Real>(
    p: &Plant<T>,
    g: &Gains<T>,
    st: &State<T>,
    r0: &RefSample<T>,
) -> [T; 2] {
    let pose = Pose::new(crate::per_joint!(
        |i| r0.q[i] + (-p.t_ctrl).mul_add(r0.qd_diff[i], st.meas_prev[i])
    ));
    let bias = g.model.bias(&pose, st.vel_filt);
    g.model
        .solve_mass(pose.c2, [st.held[0] - bias[0], st.held[1] - bias[1]])
}

/// The actuator at a tick: `tau_cmd` enters the delay line, the delayed command is clamped
/// to `±τ_max` and the held torque moves toward it by at most `r_max·T`. Updates the delay
/// line in `st` and returns the new held torque.
///
/// Twin: `fn digital_actuate` in `shaders/afsmc.wgsl`.
// Index loops mirror the WGSL twin.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
pub fn actuate<T: Real>(
    p: &Plant<T>,
    line: &mut [T; 2 * MAX_DELAY],
    held: [T; 2],
    tau_cmd: [T; 2],
) -> [T; 2] {
    let z = T::c(0.0);
    let mut out = tau_cmd;
    // Delay: line[2j + i] is the command of `j + 1` ticks ago.
    for j in 0..MAX_DELAY {
        let lag = T::and(
            p.delay.gt(T::c(j as f64 + 0.5)),
            p.delay.lt(T::c(j as f64 + 1.5)),
        );
        for i in 0..2 {
            out[i] = T::select(lag, line[2 * j + i], out[i]);
        }
    }
    for j in (1..MAX_DELAY).rev() {
        for i in 0..2 {
            line[2 * j + i] = line[2 * (j - 1) + i];
        }
    }
    line[0] = tau_cmd[0];
    line[1] = tau_cmd[1];
    let sat = saturate(p, out);
    let mut next = sat;
    for i in 0..2 {
        let limited = held[i] + clamp_sym(sat[i] - held[i], p.rate_step[i]);
        next[i] = T::select(p.rate_step[i].gt(z), limited, sat[i]);
    }
    next
}
