// afsmc.wgsl — the GPU twin of the Rust RK4 step (`src/sim/mod.rs::step` and what it calls).
//
// One invocation steps one plant through `params.nsteps` steps starting at global step
// `params.k0`. Every function below has a Rust twin named in its comment and evaluates the
// same floating-point operations in the same order; the parity tests (`tests/parity.rs`)
// hold the two together, the layout test (`tests/layout.rs`) the structs. What can still
// differ is the accuracy of the transcendental builtins (sin, cos, exp, sqrt, division) of
// the driver, and whether it contracts a*b+c into a fused multiply-add.
//
// Rules kept from the Rust side:
// - `max`/`min` are written as selects (`Real::max` is `if a > b {a} else {b}`), never
//   WGSL's builtins, whose NaN behaviour is unspecified.
// - `sgn` (Real::sgn) and "is finite" (Real::finite) are explicit, not `sign`/`isinf`.
// - `fract(x)` is `x - floor(x)` (Real::fract), written out.
// - time is `(f32(k) + 0.5) * dt` exactly like `stage_time`, never an accumulated sum.
//
// The measurement-noise generator (`sim::noise`) and its table are in `noise.wgsl`, compiled
// with this file as one module.

const NSETS: u32 = 5u;
// e (2), ė (2), Δθ (2 × 5), Δμ̂ (1): `sim::NY`.
const NY: u32 = 15u;
// Metric quantities: `sim::metrics::NQ`.
const NQ: u32 = 16u;
// Tones of the multi-tone load per plant: `model::MAX_TONES`.
const MAX_TONES: u32 = 16u;
// Blocked sums flush every BLOCK steps by global step index: `sim::BLOCK`.
const BLOCK: u32 = 1024u;
// Invocations per workgroup; `sim::gpu::shader_with_workgroup_size` rewrites this line.
const WORKGROUP_SIZE: u32 = 64u;
// `T::c(std::f64::consts::TAU)` and `T::c(1.0 / 6.0)`: abstract floats rounded once to f32.
const TAU: f32 = 6.283185307179586476925;
const SIXTH: f32 = 0.1666666666666666666667;
// 2⁻³¹: `control::FZ_FLUSH`.
const FZ_FLUSH: f32 = 4.656612873077393e-10;

// Indices of the metric quantities: `sim::metrics::q`.
const Q_E1: u32 = 0u;
const Q_E2: u32 = 1u;
const Q_ED1: u32 = 2u;
const Q_ED2: u32 = 3u;
const Q_TAU1: u32 = 4u;
const Q_TAU2: u32 = 5u;
const Q_PX: u32 = 6u;
const Q_PY: u32 = 7u;
const Q_PN: u32 = 8u;
const Q_VX: u32 = 9u;
const Q_VY: u32 = 10u;
const Q_VN: u32 = 11u;
const Q_DTAU1: u32 = 12u;
const Q_DTAU2: u32 = 13u;
// 1 while joint i's applied torque sits at its limit.
const Q_SAT1: u32 = 14u;
const Q_SAT2: u32 = 15u;
// Twin: `model::digital::MAX_DELAY`.
const MAX_DELAY: u32 = 4u;

const KIND_SMC_FIXED: u32 = 0u;
const KIND_SMC_FUZZY: u32 = 1u;
const KIND_AFSMC: u32 = 2u;

// Twin: `model::Dyn<f32>`.
struct Dyn {
    p1: f32,
    p2: f32,
    p3: f32,
    ga: f32,
    gb: f32,
}

// Twin: `model::Plant<f32>`.
struct Plant {
    dynamics: Dyn,
    viscous: array<f32, 2>,
    coulomb: array<f32, 2>,
    coulomb_vs: f32,
    dist_amp: array<f32, 2>,
    dist_freq: array<f32, 2>,
    dist_phase: array<f32, 2>,
    e0: array<f32, 2>,
    ed0: array<f32, 2>,
    // The digital implementation (twin: the last fields of `model::Plant`).
    tau_max: array<f32, 2>,
    sat_level: array<f32, 2>,
    rate_step: array<f32, 2>,
    quantum: array<f32, 2>,
    inv_quantum: array<f32, 2>,
    quantum_lo: array<f32, 2>,
    noise_q: array<f32, 2>,
    noise_qd: array<f32, 2>,
    vel_kind: f32, // 0 exact, 1 difference, 2 alpha-beta, 3 levant, 4 observer
    inv_t_ctrl: f32,
    vel_alpha: f32,
    t_ctrl: f32,
    est_ge: f32,
    est_gv: f32,
    delay: f32,
    noise_key: array<f32, 2>,
    // ---- Loads; twin: the same block of `model::Plant` (`model/loads.rs`).
    bias: array<f32, 2>,
    step_load: array<f32, 2>,
    step_time: f32,
    carry: Dyn,
    pick_time: f32,
    drop_time: f32,
    tone_count: f32,
    tone_rms: array<f32, 2>,
    tone_freq: array<f32, 16>,
    tone_shape: array<f32, 16>,
    tone_phase: array<array<f32, 16>, 2>,
    // The real robot's link lengths minus the model's (twin: `model::Plant::dl`).
    dl: array<f32, 2>,
}

// Twin: `control::Gains<f32>`.
struct Gains {
    model: Dyn,
    lambda: array<f32, 2>,
    a: array<f32, 2>,
    k: array<f32, 2>,
    centres: array<f32, 5>,
    inv_sigma: f32,
    theta0: array<array<f32, 5>, 2>,
    eta: f32,
    gamma: f32,
    eps: f32,
    mu0: f32,
    // Equally spaced sets (twin: the last block of `control::Gains`).
    fz_fast: f32,
    fz_rate: f32, // 2h/σ² · log₂e: a = exp2(−fz_rate |s − α_ZO|)
    fz_c1: f32,
    fz_c2: f32,
    // Adaptation options (twin: the last block of `control::Gains`): each 0 = off.
    dead_zone: f32,
    leakage: f32,
    mu_max: f32,
    theta_max: f32,
}

// Twin: `sim::State<f32>`.
struct State {
    y: array<f32, 15>,
    held: array<f32, 2>,
    prev_tau: array<f32, 2>,
    // The torque's reversals (twin: `sim::State::rev_last`, `flips`).
    rev_last: array<f32, 2>,
    flips: array<f32, 2>,
    diverged: f32,
    t_div: f32,
    max: array<f32, 16>,
    sum_hi: array<f32, 16>,
    sum_lo: array<f32, 16>,
    sq_hi: array<f32, 16>,
    sq_lo: array<f32, 16>,
    dist: array<f32, 2>,
    // The digital implementation's state (twin: the last fields of `sim::State`).
    meas_prev: array<f32, 2>,
    vel_filt: array<f32, 2>,
    delay_line: array<f32, 8>,
}

// Twin: `model::kinematics::RefSample<f32>`.
struct RefSample {
    q: array<f32, 2>,
    qd: array<f32, 2>,
    qdd: array<f32, 2>,
    // sin a1, cos a1, sin a12, cos a12 of the reference angles (from f64 on the host).
    trig: array<f32, 4>,
    // q_d − q, the f64 reference angle's part below f32 (for `encoder_remainder`).
    q_lo: array<f32, 2>,
    // (q_d(t) − q_d(t − T))/T, the reference's difference over the control period, from f64.
    qd_diff: array<f32, 2>,
}

// Twin: `sim::StepConsts<f32>` plus the dispatch's bookkeeping (`sim::gpu::layout::Params`).
struct Params {
    kind: u32,
    // 0 = continuous, n = sampled every n steps (`Mode::code`).
    every: u32,
    dt: f32,
    half_dt: f32,
    sixth_dt: f32,
    t_ctrl: f32,
    l1: f32,
    l2: f32,
    e_max: f32,
    ed_max: f32,
    // Global index of the chunk's first step; `refs[0]` is the half-step sample 2·k0.
    k0: u32,
    // Steps in this chunk.
    nsteps: u32,
    n_plants: u32,
    // 1: `gains[i]` for plant i; 0: `gains[0]` for all.
    per_plant_gains: u32,
    // Iterations of the canary loop at the end of `main` (`sim::gpu::layout::CANARY_LOOPS`).
    canary_loops: u32,
    _pad1: u32,
}

// Twin: `sim::gpu::layout::Progress`: what the invocation of plant i has done, read back by
// the host after every dispatch (`sim::gpu::guard::check_progress`), so a dispatch the
// driver cut short is an error, never a silent wrong mean.
struct Progress {
    // RK4 steps stepped in all dispatches so far (a live plant: the chunk's end `k0 + nsteps`).
    steps: u32,
    // 1 while the plant is alive after the dispatch, 0 once it diverged.
    alive: u32,
    // 1 when the canary loop after the chunk ran all its iterations.
    intact: u32,
}

// Twin: `model::Pose<f32>`.
struct Pose {
    c1: f32,
    c12: f32,
    c2: f32,
    s2: f32,
}

// Twin: `control::Adapt<f32>`.
struct Adapt {
    theta: array<array<f32, 5>, 2>,
    mu: f32,
}

// Twin: `control::LawOut<f32>`.
struct LawOut {
    tau: array<f32, 2>,
    dtheta: array<array<f32, 5>, 2>,
    dmu: f32,
    s: array<f32, 2>,
    k: array<f32, 2>,
    tau_r: array<f32, 2>,
}

// Twin: `control::FuzzyTerms<f32>`: unnormalized weights in the order `j`, `1/Σw`, and
// whether `j` counts the sets from PM down.
struct FuzzyTerms {
    w: array<f32, 5>,
    inv: f32,
    up: bool,
}

// What `sim::deriv` returns: `(ẏ, τ)`.
struct Deriv {
    dy: array<f32, 15>,
    tau: array<f32, 2>,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> plants: array<Plant>;
@group(0) @binding(2) var<storage, read> gains: array<Gains>;
@group(0) @binding(3) var<storage, read> refs: array<RefSample>;
@group(0) @binding(4) var<storage, read_write> states: array<State>;
// The step count the host checks (one per plant, like `states`).
@group(0) @binding(5) var<storage, read_write> progress: array<Progress>;

// ---------------------------------------------------------------------------------------
// Scalar helpers (`real::Real`).

// Twin: `Real::max` (`if a > b {a} else {b}`).
fn rmax(a: f32, b: f32) -> f32 {
    return select(b, a, a > b);
}

// Twin: `Real::min` (a select, so a NaN argument propagates the same way).
fn rmin(a: f32, b: f32) -> f32 {
    return select(b, a, a < b);
}

// Twin: `Real::sgn` (sgn(0) = 0; NaN → 0 as the Rust selects give).
fn sgn(x: f32) -> f32 {
    return select(select(0.0, -1.0, x < 0.0), 1.0, x > 0.0);
}

// Twin: `Real::fract` (`x − floor(x)`).
fn fract_r(x: f32) -> f32 {
    return x - floor(x);
}

// Twin: `Real::finite` (`f32::is_finite`): the exponent bits are not all ones. Written on
// the bits so that no driver's fast-math assumptions can fold it away.
fn finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

// ---------------------------------------------------------------------------------------
// The plant (`src/model/mod.rs`).

// Twin: `Pose::new`.
fn pose_new(q: array<f32, 2>) -> Pose {
    let s1 = sin(q[0]);
    let c1 = cos(q[0]);
    let s2 = sin(q[1]);
    let c2 = cos(q[1]);
    return Pose(c1, fma(c1, c2, -(s1 * s2)), c2, s2);
}

// Twin: `Dyn::mass`: `(M11, M12, M22)` at `cos q2`.
fn mass(d: Dyn, c2: f32) -> vec3<f32> {
    let m12 = fma(d.p3, c2, d.p2);
    return vec3<f32>(fma(2.0 * d.p3, c2, d.p1), m12, d.p2);
}

// Twin: `Dyn::coriolis_times`: `C(q, q̇) v`.
fn coriolis_times(d: Dyn, s2: f32, qdot: array<f32, 2>, v: array<f32, 2>) -> array<f32, 2> {
    let h = d.p3 * s2;
    return array<f32, 2>(
        fma(-h * qdot[1], v[0], -(h * (qdot[0] + qdot[1]) * v[1])),
        h * qdot[0] * v[0],
    );
}

// Twin: `Dyn::gravity`.
fn gravity(d: Dyn, c1: f32, c12: f32) -> array<f32, 2> {
    let g2 = d.gb * c12;
    return array<f32, 2>(fma(d.ga, c1, g2), g2);
}

// Twin: `Dyn::torque`: `M(q) a + C(q, q̇) v + G(q)`.
fn torque(d: Dyn, pose: Pose, qdot: array<f32, 2>, v: array<f32, 2>, a: array<f32, 2>) -> array<f32, 2> {
    let m = mass(d, pose.c2);
    let m11 = m.x;
    let m12 = m.y;
    let m22 = m.z;
    let cv = coriolis_times(d, pose.s2, qdot, v);
    let g = gravity(d, pose.c1, pose.c12);
    return array<f32, 2>(
        fma(m12, a[1], m11 * a[0]) + cv[0] + g[0],
        fma(m22, a[1], m12 * a[0]) + cv[1] + g[1],
    );
}

// Twin: `Dyn::bias`: `C(q, q̇) q̇ + G(q)` (`torque` at zero acceleration).
fn bias_torque(d: Dyn, pose: Pose, qdot: array<f32, 2>) -> array<f32, 2> {
    let cv = coriolis_times(d, pose.s2, qdot, qdot);
    let g = gravity(d, pose.c1, pose.c12);
    return array<f32, 2>(cv[0] + g[0], cv[1] + g[1]);
}

// Twin: `Dyn::solve_mass` (Cramer's rule).
fn solve_mass(d: Dyn, c2: f32, b: array<f32, 2>) -> array<f32, 2> {
    let m = mass(d, c2);
    let m11 = m.x;
    let m12 = m.y;
    let m22 = m.z;
    let inv_det = 1.0 / fma(m11, m22, -(m12 * m12));
    let i11 = m22 * inv_det;
    let i12 = m12 * inv_det;
    let i22 = m11 * inv_det;
    return array<f32, 2>(
        fma(i11, b[0], -(i12 * b[1])),
        fma(i22, b[1], -(i12 * b[0])),
    );
}

// Twin: `Plant::friction`.
fn friction(p: Plant, qdot: array<f32, 2>) -> array<f32, 2> {
    // No Coulomb friction: its term is ±0 with the sign of q̇, and fv q̇ + (±0) = fv q̇.
    if (!(abs(p.coulomb[0]) > 0.0) && !(abs(p.coulomb[1]) > 0.0)) {
        return array<f32, 2>(p.viscous[0] * qdot[0], p.viscous[1] * qdot[1]);
    }
    let vs2 = p.coulomb_vs * p.coulomb_vs;
    var f: array<f32, 2>;
    for (var i = 0u; i < 2u; i = i + 1u) {
        let cf = p.coulomb[i] * qdot[i] / sqrt(fma(qdot[i], qdot[i], vs2));
        f[i] = fma(p.viscous[i], qdot[i], cf);
    }
    return f;
}

// Twin: `Plant::disturbance` (the phase is reduced with fract before the 2π).
fn disturbance(p: Plant, t: f32) -> array<f32, 2> {
    var d: array<f32, 2>;
    for (var i = 0u; i < 2u; i = i + 1u) {
        d[i] = p.dist_amp[i] * sin(TAU * fract_r(fma(p.dist_freq[i], t, p.dist_phase[i])));
    }
    return d;
}

// Twin: `Plant::load` (`model/loads.rs`): the sinusoid, then bias and step load, then the
// multi-tone load (each `+ 0` when absent).
fn load(p: Plant, t: f32) -> array<f32, 2> {
    let zero = 0.0;
    var d = disturbance(p, t);
    let on = !(t < p.step_time);
    let n = min(u32(p.tone_count), MAX_TONES);
    for (var i = 0u; i < 2u; i = i + 1u) {
        d[i] = d[i] + (p.bias[i] + select(zero, p.step_load[i], on));
        if (n > 0u) {
            var acc = zero;
            for (var k = 0u; k < n; k = k + 1u) {
                let x = TAU * fract_r(fma(p.tone_freq[k], t, p.tone_phase[i][k]));
                acc = fma(p.tone_shape[k], sin(x), acc);
            }
            d[i] = fma(p.tone_rms[i], acc, d[i]);
        }
    }
    return d;
}

// Twin: `Plant::dynamics_at` (`model/loads.rs`): `carry` from pick to drop (both included).
fn dynamics_at(p: Plant, t: f32) -> Dyn {
    let on = !(t < p.pick_time) && !(t > p.drop_time);
    var o = p.dynamics;
    if (on) {
        o = p.carry;
    }
    return o;
}

// Twin: `Plant::accel`: `q̈ = M⁻¹ (τ + d − C q̇ − G − F)`, `d` the disturbance now, `dn`
// the dynamics of the step (`dynamics_at` its start; no switched copy of the plant).
fn accel(p: Plant, dn: Dyn, pose: Pose, qdot: array<f32, 2>, tau: array<f32, 2>, d: array<f32, 2>) -> array<f32, 2> {
    let bias = bias_torque(dn, pose, qdot);
    let f = friction(p, qdot);
    return solve_mass(
        dn,
        pose.c2,
        array<f32, 2>(
            tau[0] + ((d[0] - bias[0]) - f[0]),
            tau[1] + ((d[1] - bias[1]) - f[1]),
        ),
    );
}

// ---------------------------------------------------------------------------------------
// Kinematics (`src/model/kinematics.rs`).

// Twin: `kinematics::task_error`: `([Δx, Δy], [Δẋ, Δẏ])` packed as vec4 (dx, dy, dvx, dvy).
fn task_error(l1: f32, l2: f32, dl: array<f32, 2>, r: RefSample, e: array<f32, 2>, ed: array<f32, 2>) -> vec4<f32> {
    let half = 0.5;
    let two = 2.0;
    let sr1 = r.trig[0];
    let cr1 = r.trig[1];
    let sr12 = r.trig[2];
    let cr12 = r.trig[3];
    let e1 = e[0];
    let e12 = e[0] + e[1];
    let h1 = sin(half * e1);
    let ch1 = cos(half * e1);
    let h12 = sin(half * e12);
    let ch12 = cos(half * e12);
    let sm1 = fma(sr1, ch1, cr1 * h1);
    let cm1 = fma(cr1, ch1, -(sr1 * h1));
    let sm12 = fma(sr12, ch12, cr12 * h12);
    let cm12 = fma(cr12, ch12, -(sr12 * h12));
    let dc1 = -two * sm1 * h1;
    let ds1 = two * cm1 * h1;
    let dc12 = -two * sm12 * h12;
    let ds12 = two * cm12 * h12;
    let dx = fma(l1, dc1, l2 * dc12);
    let dy = fma(l1, ds1, l2 * ds12);
    let wd1 = r.qd[0];
    let wd12 = r.qd[0] + r.qd[1];
    let we1 = ed[0];
    let we12 = ed[0] + ed[1];
    let sa1 = sr1 + ds1;
    let ca1 = cr1 + dc1;
    let sa12 = sr12 + ds12;
    let ca12 = cr12 + dc12;
    let dvx = -fma(l1, fma(sa1, we1, ds1 * wd1), l2 * fma(sa12, we12, ds12 * wd12));
    let dvy = fma(l1, fma(ca1, we1, dc1 * wd1), l2 * fma(ca12, we12, dc12 * wd12));
    // The real robot's lengths (twin: the end of `model::kinematics::task_error`).
    let w1 = wd1 + we1;
    let w12 = wd12 + we12;
    let xl = fma(dl[0], ca1, dl[1] * ca12);
    let yl = fma(dl[0], sa1, dl[1] * sa12);
    let vxl = -fma(dl[0], sa1 * w1, dl[1] * (sa12 * w12));
    let vyl = fma(dl[0], ca1 * w1, dl[1] * (ca12 * w12));
    return vec4<f32>(dx + xl, dy + yl, dvx + vxl, dvy + vyl);
}

// ---------------------------------------------------------------------------------------
// The control laws (`src/control/mod.rs`).

// Twin: `FuzzyTerms::order`: `v` (set order) in the order of the weights, and back.
fn fz_order(f: FuzzyTerms, v: array<f32, 5>) -> array<f32, 5> {
    return array<f32, 5>(
        select(v[0], v[4], f.up),
        select(v[1], v[3], f.up),
        v[2],
        select(v[3], v[1], f.up),
        select(v[4], v[0], f.up),
    );
}

// Twin: `FuzzyTerms::gain`: `(Σ_l w_l θ_l) · inv`, `w` the weights in set order.
fn fz_gain(f: FuzzyTerms, w: array<f32, 5>, theta: array<f32, 5>) -> f32 {
    let d = fma(w[4], theta[4], fma(w[3], theta[3], fma(w[2], theta[2], fma(w[1], theta[1], w[0] * theta[0]))));
    return d * f.inv;
}

// Twin: `control::fuzzy_basis_terms` (softmax form, largest exponent subtracted first).
fn fuzzy_basis(s: f32, centres: array<f32, 5>, inv_sigma: f32) -> FuzzyTerms {
    var z: array<f32, 5>;
    for (var l = 0u; l < NSETS; l = l + 1u) {
        let u = (s - centres[l]) * inv_sigma;
        z[l] = -(u * u);
    }
    let zmax = rmax(rmax(rmax(rmax(z[0], z[1]), z[2]), z[3]), z[4]);
    var w: array<f32, 5>;
    for (var l = 0u; l < NSETS; l = l + 1u) {
        w[l] = exp(z[l] - zmax);
    }
    // Every exponent overflowed to −∞ (|s − α|/σ ≳ 1.8e19): the limit is the nearest set, `s`
    // clamped to the span of the centres. Same guard as the Rust twin (its `lost` mask).
    let lost = !(zmax >= -3.4028235e38) && (abs(s) <= 3.4028235e38);
    if (lost) {
        let sc = rmin(rmax(s, centres[0]), centres[4]);
        var d: array<f32, 5>;
        for (var l = 0u; l < NSETS; l = l + 1u) {
            d[l] = abs(sc - centres[l]);
        }
        let dmin = rmin(rmin(rmin(rmin(d[0], d[1]), d[2]), d[3]), d[4]);
        for (var l = 0u; l < NSETS; l = l + 1u) {
            w[l] = select(1.0, 0.0, d[l] > dmin);
        }
    }
    let inv = 1.0 / (w[0] + w[1] + w[2] + w[3] + w[4]);
    return FuzzyTerms(w, inv, false);
}

// Twin: `control::fuzzy_basis_equal`: equally spaced centres, one exp; weights `a^j C_j`
// counted from the end set nearer to `s`, powers from `a` flushed below 2⁻³¹ (FZ_FLUSH).
fn fuzzy_basis_equal(s: f32, mid: f32, rate: f32, c1: f32, c2: f32) -> FuzzyTerms {
    let d = s - mid;
    let a = exp2(rmax(-126.0, -(rate * abs(d))));
    let ah = select(0.0, a, a >= FZ_FLUSH);
    let a2 = ah * ah;
    let a3 = a2 * ah;
    let w = array<f32, 5>(1.0, a * c1, a2 * c2, a3 * c1, a2 * a2);
    let inv = 1.0 / ((w[0] + w[1]) + (w[2] + w[4]) + w[3]);
    return FuzzyTerms(w, inv, d >= 0.0);
}

// Twin: `control::fuzzy_terms`: the factorized basis where the gains allow it (`fz_fast`,
// set on the host), the general softmax otherwise.
fn fuzzy_terms(s: f32, g: Gains) -> FuzzyTerms {
    if (g.fz_fast > 0.5) {
        return fuzzy_basis_equal(s, g.centres[2], g.fz_rate, g.fz_c1, g.fz_c2);
    }
    return fuzzy_basis(s, g.centres, g.inv_sigma);
}

// The robust-adaptive modifications of an adaptation rate `d` of a state `x` (start `x0`,
// bound `x_max`): a dead zone on ‖s‖, σ-modification, projection; each off leaves `d`.
// Twin: `control::adapt_rate`.
fn adapt_rate(g: Gains, sn: f32, x: f32, x0: f32, x_max: f32, d0: f32) -> f32 {
    let d1 = select(d0, 0.0, sn < g.dead_zone);
    let leaked = fma(-g.leakage, x - x0, d1);
    let d2 = select(d1, leaked, g.leakage > 0.0);
    return select(d2, 0.0, x_max > 0.0 && abs(x) >= x_max && x * d2 > 0.0);
}

// Twin: `control::control_law` (kind codes from `ControllerKind::code`).
fn control_law(
    kind: u32,
    g: Gains,
    ad: Adapt,
    pose: Pose,
    qdot: array<f32, 2>,
    e: array<f32, 2>,
    ed: array<f32, 2>,
    r: RefSample,
) -> LawOut {
    let z = 0.0;
    let s = array<f32, 2>(fma(g.lambda[0], e[0], ed[0]), fma(g.lambda[1], e[1], ed[1]));
    let qr_d = array<f32, 2>(fma(-g.lambda[0], e[0], r.qd[0]), fma(-g.lambda[1], e[1], r.qd[1]));
    let qr_dd = array<f32, 2>(fma(-g.lambda[0], ed[0], r.qdd[0]), fma(-g.lambda[1], ed[1], r.qdd[1]));
    let m = torque(g.model, pose, qdot, qr_d, qr_dd);
    var tau = array<f32, 2>(fma(-g.a[0], s[0], m[0]), fma(-g.a[1], s[1], m[1]));
    var dtheta: array<array<f32, 5>, 2>;
    var dmu = z;
    var k = array<f32, 2>(z, z);
    var tau_r = array<f32, 2>(z, z);
    if (kind == KIND_SMC_FIXED) {
        k = array<f32, 2>(g.k[0] * sgn(s[0]), g.k[1] * sgn(s[1]));
    } else {
        let sn = sqrt(fma(s[0], s[0], s[1] * s[1]));
        let opts = g.dead_zone > 0.0 || g.leakage > 0.0 || g.mu_max > 0.0 || g.theta_max > 0.0;
        for (var i = 0u; i < 2u; i = i + 1u) {
            let f = fuzzy_terms(s[i], g);
            let w = fz_order(f, f.w);
            k[i] = fz_gain(f, w, ad.theta[i]);
            let rate = g.eta * s[i] * f.inv;
            for (var l = 0u; l < NSETS; l = l + 1u) {
                dtheta[i][l] = rate * w[l];
                if (opts) {
                    dtheta[i][l] = adapt_rate(g, sn, ad.theta[i][l], g.theta0[i][l], g.theta_max, dtheta[i][l]);
                }
            }
        }
        if (kind == KIND_AFSMC) {
            // ρ = max(1, ‖e‖, ‖e‖²) = max(1, ‖e‖²): no square root needed.
            let rho = rmax(1.0, fma(e[0], e[0], e[1] * e[1]));
            let beta = rho * ad.mu;
            let f = -(beta * beta) / fma(beta, sn, g.eps);
            tau_r = array<f32, 2>(f * s[0], f * s[1]);
            dmu = g.gamma * rho * sn;
            if (opts) {
                dmu = adapt_rate(g, sn, ad.mu, g.mu0, g.mu_max, dmu);
            }
        }
    }
    tau[0] = (tau[0] + tau_r[0]) - k[0];
    tau[1] = (tau[1] + tau_r[1]) - k[1];
    return LawOut(tau, dtheta, dmu, s, k, tau_r);
}

// ---------------------------------------------------------------------------------------
// Stepping (`src/sim/mod.rs`).

// Twin: `sim::adapt_of`: `θ = θ0 + Δθ`, `μ̂ = μ0 + Δμ̂`.
fn adapt_of(g: Gains, y: array<f32, 15>) -> Adapt {
    var theta = g.theta0;
    for (var i = 0u; i < 2u; i = i + 1u) {
        for (var l = 0u; l < NSETS; l = l + 1u) {
            theta[i][l] += y[4u + i * NSETS + l];
        }
    }
    return Adapt(theta, g.mu0 + y[NY - 1u]);
}

// Twin: `sim::stage_time`: `(k + frac)·dt`.
fn stage_time(k: u32, half: bool, dt: f32) -> f32 {
    let kk = f32(k);
    if (half) {
        return (kk + 0.5) * dt;
    }
    return kk * dt;
}

// ---------------------------------------------------------------------------------------
// The actuator and sensor stage (twin: `sim::digital`).

// Twin: `digital::clamp_sym`.
fn clamp_sym(x: f32, lim: f32) -> f32 {
    return rmin(rmax(x, -lim), lim);
}

// Twin: `digital::saturate`.
fn saturate(p: Plant, tau: array<f32, 2>) -> array<f32, 2> {
    var o = tau;
    for (var i = 0u; i < 2u; i = i + 1u) {
        o[i] = select(tau[i], clamp_sym(tau[i], p.tau_max[i]), p.tau_max[i] > 0.0);
    }
    return o;
}

// Twin: `digital::saturated`.
fn saturated(p: Plant, tau: f32, i: u32) -> f32 {
    return select(0.0, 1.0, p.tau_max[i] > 0.0 && !(abs(tau) < p.sat_level[i]));
}

// Twin: `digital::Measured`.
struct Measured {
    e: array<f32, 2>,
    ed: array<f32, 2>,
    em: array<f32, 2>,
    v: array<f32, 2>,
}

// The exact rounding error `a·b − p` of `p = a·b` (Dekker's two-product, the operands split
// into 12-bit halves by masking the mantissa). The Rust twin writes it `a.mul_add(b, −p)`:
// a fused fma gives the same, unique number, but WGSL does not promise that `fma` rounds
// once (Mesa's llvmpipe does not), and every partial product here is exact, so a driver
// that contracts `x·y + z` changes nothing.
fn two_product_err(a: f32, b: f32, p: f32) -> f32 {
    let a_hi = bitcast<f32>(bitcast<u32>(a) & 0xfffff000u);
    let a_lo = a - a_hi;
    let b_hi = bitcast<f32>(bitcast<u32>(b) & 0xfffff000u);
    let b_lo = b - b_hi;
    return (((a_hi * b_hi - p) + a_hi * b_lo) + a_lo * b_hi) + a_lo * b_lo;
}

// Twin: `digital::encoder_remainder`: r = q_d − n·Δ on joint i's encoder grid, with q_d and Δ
// in two parts and the product's exact rounding error from `fma` (error bound: the Rust twin).
fn encoder_remainder(p: Plant, r0: RefSample, i: u32) -> f32 {
    let n = floor(fma(r0.q[i], p.inv_quantum[i], 0.5));
    let prod = p.quantum[i] * n;
    let prod_err = two_product_err(p.quantum[i], n, prod);
    return ((r0.q[i] - prod) - prod_err) + fma(-n, p.quantum_lo[i], r0.q_lo[i]);
}

// Twin: `digital::measure`.
// Twin: `digital::model_acceleration`: M̂(q̂)⁻¹ (τ_held − Ĉ(q̂, v̂) v̂ − Ĝ(q̂)) over the last
// period, from the previous tick's estimates.
fn digital_model_acceleration(
    p: Plant,
    g: Gains,
    st: ptr<function, State>,
    r0: RefSample,
) -> array<f32, 2> {
    let q = array<f32, 2>(
        r0.q[0] + fma(-p.t_ctrl, r0.qd_diff[0], (*st).meas_prev[0]),
        r0.q[1] + fma(-p.t_ctrl, r0.qd_diff[1], (*st).meas_prev[1]),
    );
    let pose = pose_new(q);
    let bias = bias_torque(g.model, pose, (*st).vel_filt);
    return solve_mass(g.model, pose.c2, array<f32, 2>((*st).held[0] - bias[0], (*st).held[1] - bias[1]));
}

// Twin: `digital::track`: one tick of the alpha-beta / Levant / observer tracker on joint i,
// the prediction from (ê, v̂) then the correction by r = e_m − ê⁻. Returns (ê, v̂).
fn digital_track(
    p: Plant,
    st: ptr<function, State>,
    r0: RefSample,
    i: u32,
    e_m: f32,
    qd_true: f32,
    acc: f32,
    first: bool,
) -> vec2<f32> {
    let z = 0.0;
    var e_pred = e_m;
    var v_pred = qd_true;
    if (!first) {
        let h2 = 0.5 * p.t_ctrl * p.t_ctrl;
        let pos = fma(p.t_ctrl, (*st).vel_filt[i] - r0.qd_diff[i], (*st).meas_prev[i]);
        e_pred = fma(h2, acc, pos);
        v_pred = fma(p.t_ctrl, acc, (*st).vel_filt[i]);
    }
    let r = e_m - e_pred;
    let sgn = select(select(z, -1.0, r < z), 1.0, r > z);
    let levant = p.vel_kind > 2.5 && p.vel_kind < 3.5;
    let ce = select(p.est_ge * r, p.est_ge * (sqrt(abs(r)) * sgn), levant);
    let cv = select(p.est_gv * r, p.est_gv * sgn, levant);
    return vec2<f32>(e_pred + ce, v_pred + cv);
}

fn digital_measure(
    p: Plant,
    g: Gains,
    st: ptr<function, State>,
    r0: RefSample,
    e: array<f32, 2>,
    ed: array<f32, 2>,
    tick: u32,
) -> Measured {
    let z = 0.0;
    let half = 0.5;
    let first = tick == 0u;
    let key = u32(p.noise_key[0]) | (u32(p.noise_key[1]) << 16u);
    let base = noise_tick_base(key, tick);
    var zq = array<f32, 2>(z, z);
    if (p.noise_q[0] > z || p.noise_q[1] > z) {
        zq = array<f32, 2>(noise_normal(base, 0u), noise_normal(base, 1u));
    }
    var zqd = array<f32, 2>(z, z);
    if (p.noise_qd[0] > z || p.noise_qd[1] > z) {
        zqd = array<f32, 2>(noise_normal(base, 2u), noise_normal(base, 3u));
    }
    var rem = array<f32, 2>(z, z);
    if (p.quantum[0] > z || p.quantum[1] > z) {
        rem = array<f32, 2>(encoder_remainder(p, r0, 0u), encoder_remainder(p, r0, 1u));
    }
    // The trackers only where some lane has one (here: this plant), the model only for the
    // observer.
    let tracker = p.vel_kind > 1.5;
    var acc = array<f32, 2>(z, z);
    if (tracker && !first && p.vel_kind > 3.5) {
        acc = digital_model_acceleration(p, g, st, r0);
    }
    var out = Measured(e, ed, array<f32, 2>(z, z), array<f32, 2>(z, z));
    for (var i = 0u; i < 2u; i = i + 1u) {
        let qd_true = r0.qd[i] + ed[i];
        // In deviation form, never through q_d + e rounded (see the Rust twin).
        let e_noisy = fma(p.noise_q[i], zq[i], e[i]);
        let count = floor(fma(rem[i] + e_noisy, p.inv_quantum[i], half));
        let quantized = fma(p.quantum[i], count, -rem[i]);
        let e_m = select(e_noisy, quantized, p.quantum[i] > z);
        let pos_on = p.quantum[i] > z || p.noise_q[i] > z;
        out.e[i] = select(e[i], e_m, pos_on);
        out.em[i] = e_m;
        let qd_noisy = fma(p.noise_qd[i], zqd[i], qd_true);
        let ed_exact = select(ed[i], qd_noisy - r0.qd[i], p.noise_qd[i] > z);
        var v_raw = qd_true;
        var filtered = qd_true;
        if (!first) {
            v_raw = fma(e_m - (*st).meas_prev[i], p.inv_t_ctrl, r0.qd_diff[i]);
            filtered = fma(p.vel_alpha, v_raw - (*st).vel_filt[i], (*st).vel_filt[i]);
        }
        var v = select(v_raw, filtered, p.vel_alpha < 1.0);
        if (tracker) {
            let ev = digital_track(p, st, r0, i, e_m, qd_true, acc[i], first);
            out.em[i] = ev.x;
            v = ev.y;
        }
        out.v[i] = v;
        out.ed[i] = select(ed_exact, v - r0.qd[i], p.vel_kind > half);
    }
    return out;
}

// Twin: `digital::actuate`: delay line, saturation, rate limit; returns the new held torque.
fn digital_actuate(
    p: Plant,
    line: ptr<function, array<f32, 8>>,
    held: array<f32, 2>,
    tau_cmd: array<f32, 2>,
) -> array<f32, 2> {
    var out = tau_cmd;
    for (var j = 0u; j < MAX_DELAY; j = j + 1u) {
        let fj = f32(j);
        let lag = p.delay > fj + 0.5 && p.delay < fj + 1.5;
        for (var i = 0u; i < 2u; i = i + 1u) {
            out[i] = select(out[i], (*line)[2u * j + i], lag);
        }
    }
    for (var j = MAX_DELAY - 1u; j >= 1u; j = j - 1u) {
        for (var i = 0u; i < 2u; i = i + 1u) {
            (*line)[2u * j + i] = (*line)[2u * (j - 1u) + i];
        }
    }
    (*line)[0] = tau_cmd[0];
    (*line)[1] = tau_cmd[1];
    let sat = saturate(p, out);
    var next = sat;
    for (var i = 0u; i < 2u; i = i + 1u) {
        let limited = held[i] + clamp_sym(sat[i] - held[i], p.rate_step[i]);
        next[i] = select(sat[i], limited, p.rate_step[i] > 0.0);
    }
    return next;
}

// Twin: `sim::deriv`. `use_held` stands for `held = Some(τ)` (sampled mode): the law is not
// evaluated and the adaptive rates are 0.
fn deriv(
    c: Params,
    plant: Plant,
    dn: Dyn,
    g: Gains,
    y: array<f32, 15>,
    d: array<f32, 2>,
    r: RefSample,
    use_held: bool,
    held: array<f32, 2>,
) -> Deriv {
    let z = 0.0;
    let e = array<f32, 2>(y[0], y[1]);
    let ed = array<f32, 2>(y[2], y[3]);
    let q = array<f32, 2>(r.q[0] + e[0], r.q[1] + e[1]);
    let qdot = array<f32, 2>(r.qd[0] + ed[0], r.qd[1] + ed[1]);
    let pose = pose_new(q);
    var dy: array<f32, 15>;
    var tau = held;
    if (!use_held) {
        let out = control_law(c.kind, g, adapt_of(g, y), pose, qdot, e, ed, r);
        for (var i = 0u; i < 2u; i = i + 1u) {
            for (var l = 0u; l < NSETS; l = l + 1u) {
                dy[4u + i * NSETS + l] = out.dtheta[i][l];
            }
        }
        dy[NY - 1u] = out.dmu;
        tau = saturate(plant, out.tau);
    }
    let qdd = accel(plant, dn, pose, qdot, tau, d);
    dy[0] = ed[0];
    dy[1] = ed[1];
    dy[2] = qdd[0] - r.qdd[0];
    dy[3] = qdd[1] - r.qdd[1];
    return Deriv(dy, tau);
}

// Twin: `sim::axpy`: `y + h k`.
fn axpy(y: array<f32, 15>, h: f32, k: array<f32, 15>) -> array<f32, 15> {
    var o = y;
    for (var i = 0u; i < NY; i = i + 1u) {
        o[i] = fma(h, k[i], y[i]);
    }
    return o;
}

// Twin: `sim::step`: one RK4 step `k → k+1`, accumulating the metrics at `t_{k+1}`. A plant
// that diverges keeps its last finite state and stops accumulating. Split into the same
// helpers as the Rust twin, in the same order: `controller_tick` (sampled mode), `rk4`,
// `within_bounds`, `metric_quantities`, `commit`.
fn step(
    c: Params,
    plant: Plant,
    g: Gains,
    st: ptr<function, State>,
    k: u32,
    r0: RefSample,
    rh: RefSample,
    r1: RefSample,
) {
    let alive = (*st).diverged < 0.5;
    if (!alive) {
        return;
    }
    let t0 = stage_time(k, false, c.dt);
    let th = stage_time(k, true, c.dt);
    let t1 = stage_time(k + 1u, false, c.dt);
    var y0 = (*st).y;
    var held = (*st).held;
    var line = (*st).delay_line;
    var meas_q = (*st).meas_prev;
    var meas_v = (*st).vel_filt;
    let sampled = c.every > 0u;
    if (sampled) {
        if (k % c.every == 0u) {
            let tick = controller_tick(c, plant, g, st, k, r0, &y0, &line);
            held = tick.held;
            meas_q = tick.meas_q;
            meas_v = tick.meas_v;
        }
    }
    let end = rk4(c, plant, g, k, t0, th, t1, y0, (*st).dist, r0, rh, r1, sampled, held);

    let ok = within_bounds(c, end.y, end.tau);
    let keep = alive && ok;
    let newly = alive && !ok;
    (*st).diverged = select((*st).diverged, 1.0, newly);
    (*st).t_div = select((*st).t_div, t1, newly);

    let qv = metric_quantities(c, plant, (*st).prev_tau, k, r1, end.y, end.tau);
    let rev = reversals((*st).prev_tau, (*st).rev_last, end.tau, k == 0u);
    let flush = (k + 1u) % BLOCK == 0u;
    let next = StepEnd(end.y, qv, end.tau, held, end.dist, meas_q, meas_v, line, rev);
    commit(st, next, keep, flush);
}

// Twin: `sim::Tick`: the torque the digital controller now holds and its sensor state (the
// deviations measured, the velocity estimate).
struct Tick {
    held: array<f32, 2>,
    meas_q: array<f32, 2>,
    meas_v: array<f32, 2>,
}

// Twin: `sim::controller_tick`: the digital controller's tick at step `k` (sampled mode, `k`
// a multiple of `every`). It measures the state (sensor stage), holds its torque (actuator
// stage, `line` the delay line), and updates its adaptive states in `y0` at its own rate
// (forward Euler). With every effect off the stage returns the true e, ė and the torque.
fn controller_tick(
    c: Params,
    plant: Plant,
    g: Gains,
    st: ptr<function, State>,
    k: u32,
    r0: RefSample,
    y0: ptr<function, array<f32, 15>>,
    line: ptr<function, array<f32, 8>>,
) -> Tick {
    let tick = k / c.every;
    let m = digital_measure(plant, g, st, r0, array<f32, 2>((*y0)[0], (*y0)[1]), array<f32, 2>((*y0)[2], (*y0)[3]), tick);
    let e = m.e;
    let ed = m.ed;
    let q = array<f32, 2>(r0.q[0] + e[0], r0.q[1] + e[1]);
    let qdot = array<f32, 2>(r0.qd[0] + ed[0], r0.qd[1] + ed[1]);
    let pose = pose_new(q);
    let out = control_law(c.kind, g, adapt_of(g, *y0), pose, qdot, e, ed, r0);
    let held = digital_actuate(plant, line, (*st).held, out.tau);
    for (var i = 0u; i < 2u; i = i + 1u) {
        for (var l = 0u; l < NSETS; l = l + 1u) {
            let j = 4u + i * NSETS + l;
            (*y0)[j] = fma(c.t_ctrl, out.dtheta[i][l], (*y0)[j]);
        }
    }
    (*y0)[NY - 1u] = fma(c.t_ctrl, out.dmu, (*y0)[NY - 1u]);
    return Tick(held, m.em, m.v);
}

// Twin: `sim::Rk4Out`: the state at `t_{k+1}`, the torque applied over the step (RK4-weighted,
// or held) and the disturbance at `t_{k+1}`.
struct Rk4Out {
    y: array<f32, 15>,
    tau: array<f32, 2>,
    dist: array<f32, 2>,
}

// Twin: `sim::rk4`: the four stages of the step `k → k+1` from `y0`, at the times `t0, th,
// t1` against the reference samples `r0, rh, r1` there. `dist_prev` is the state's
// disturbance (the previous step's value at its end); `sampled` and `held` the held torque
// in sampled mode.
fn rk4(
    c: Params,
    plant: Plant,
    g: Gains,
    k: u32,
    t0: f32,
    th: f32,
    t1: f32,
    y0: array<f32, 15>,
    dist_prev: array<f32, 2>,
    r0: RefSample,
    rh: RefSample,
    r1: RefSample,
    sampled: bool,
    held: array<f32, 2>,
) -> Rk4Out {
    // d(t_k) is the previous step's d(t_{k+1}): the same function of the same time.
    // Loads, and the payload switch at step boundaries (the dynamics of a whole step are
    // those at its start): `model/loads.rs`.
    var dist0 = dist_prev;
    if (k == 0u) {
        dist0 = load(plant, t0);
    }
    let disth = load(plant, th);
    let dist1 = load(plant, t1);
    let dn = dynamics_at(plant, t0);
    let d1 = deriv(c, plant, dn, g, y0, dist0, r0, sampled, held);
    let d2 = deriv(c, plant, dn, g, axpy(y0, c.half_dt, d1.dy), disth, rh, sampled, held);
    let d3 = deriv(c, plant, dn, g, axpy(y0, c.half_dt, d2.dy), disth, rh, sampled, held);
    let d4 = deriv(c, plant, dn, g, axpy(y0, c.dt, d3.dy), dist1, r1, sampled, held);
    let two = 2.0;
    let sixth = SIXTH;
    var y1 = y0;
    for (var i = 0u; i < NY; i = i + 1u) {
        y1[i] = fma(c.sixth_dt, fma(two, d2.dy[i] + d3.dy[i], d1.dy[i]) + d4.dy[i], y0[i]);
    }
    let tau = array<f32, 2>(
        (fma(two, d2.tau[0] + d3.tau[0], d1.tau[0]) + d4.tau[0]) * sixth,
        (fma(two, d2.tau[1] + d3.tau[1], d1.tau[1]) + d4.tau[1]) * sixth,
    );
    return Rk4Out(y1, tau, dist1);
}

// Twin: `sim::within_bounds`: whether the step ended within bounds, every component of `y1`
// and `tau` finite and the errors inside the bounds. Here by 17 finiteness tests and their
// conjunction (the Rust side tests one sum of products for NaN: the same decision).
fn within_bounds(c: Params, y1: array<f32, 15>, tau: array<f32, 2>) -> bool {
    var ok = finite(tau[0]) && finite(tau[1]);
    for (var i = 0u; i < NY; i = i + 1u) {
        ok = ok && finite(y1[i]);
    }
    for (var i = 0u; i < 2u; i = i + 1u) {
        ok = ok && !(abs(y1[i]) > c.e_max);
        ok = ok && !(abs(y1[2u + i]) > c.ed_max);
    }
    return ok;
}

// Twin: `sim::metric_quantities`: the metric quantities at `t_{k+1}` (indices `Q_*`) of the
// state `y1` and the torque `tau` applied over the step; `prev_tau` is the previous step's
// torque (the variation is 0 at the first step).
fn metric_quantities(
    c: Params,
    plant: Plant,
    prev_tau: array<f32, 2>,
    k: u32,
    r1: RefSample,
    y1: array<f32, 15>,
    tau: array<f32, 2>,
) -> array<f32, 16> {
    let zero = 0.0;
    let e = array<f32, 2>(y1[0], y1[1]);
    let ed = array<f32, 2>(y1[2], y1[3]);
    let te = task_error(c.l1, c.l2, plant.dl, r1, e, ed);
    let dp = te.xy;
    let dv = te.zw;
    let first = k == 0u;
    var dtau = array<f32, 2>(zero, zero);
    if (!first) {
        dtau = array<f32, 2>(abs(tau[0] - prev_tau[0]), abs(tau[1] - prev_tau[1]));
    }
    var qv: array<f32, 16>;
    qv[Q_E1] = abs(e[0]);
    qv[Q_E2] = abs(e[1]);
    qv[Q_ED1] = abs(ed[0]);
    qv[Q_ED2] = abs(ed[1]);
    qv[Q_TAU1] = abs(tau[0]);
    qv[Q_TAU2] = abs(tau[1]);
    qv[Q_PX] = abs(dp.x);
    qv[Q_PY] = abs(dp.y);
    qv[Q_PN] = sqrt(fma(dp.x, dp.x, dp.y * dp.y));
    qv[Q_VX] = abs(dv.x);
    qv[Q_VY] = abs(dv.y);
    qv[Q_VN] = sqrt(fma(dv.x, dv.x, dv.y * dv.y));
    qv[Q_DTAU1] = dtau[0];
    qv[Q_DTAU2] = dtau[1];
    qv[Q_SAT1] = saturated(plant, tau[0], 0u);
    qv[Q_SAT2] = saturated(plant, tau[1], 1u);
    return qv;
}

// Twin: `sim::Reversals`.
struct Reversals {
    last: array<f32, 2>,
    flip: array<f32, 2>,
}

// Twin: `sim::REV_RESOLUTION`: the smallest torque change `reversals` counts, relative to
// the torque (floor 1 N·m); below it a change is rounding, not a direction.
const REV_RESOLUTION: f32 = 1.52587890625e-5;

// Twin: `sim::reversals`: per joint, the applied torque's last significant change and
// whether this step's change reversed its sign (1) or not (0); nothing at the first step.
fn reversals(
    prev_tau: array<f32, 2>,
    last: array<f32, 2>,
    tau: array<f32, 2>,
    first: bool,
) -> Reversals {
    var r = Reversals(last, array<f32, 2>(0.0, 0.0));
    if (first) {
        return r;
    }
    for (var i = 0u; i < 2u; i = i + 1u) {
        let d = tau[i] - prev_tau[i];
        let floor_ = rmax(abs(tau[i]), 1.0) * REV_RESOLUTION;
        let significant = abs(d) > floor_;
        let against = d * last[i] < 0.0;
        r.flip[i] = select(0.0, 1.0, significant && against);
        r.last[i] = select(last[i], d, significant);
    }
    return r;
}

// Twin: `sim::StepEnd`: what a step hands to `commit`, the state at `t_{k+1}` and its
// metric quantities.
struct StepEnd {
    y: array<f32, 15>,
    qv: array<f32, 16>,
    tau: array<f32, 2>,
    held: array<f32, 2>,
    dist: array<f32, 2>,
    meas_q: array<f32, 2>,
    meas_v: array<f32, 2>,
    line: array<f32, 8>,
    rev: Reversals,
}

// Twin: `sim::commit`: accumulate the metric quantities and store the new state, in a plant
// that kept within bounds (`keep`). Every quantity and every field goes through the select
// (the Rust side leaves out what cannot change: the selects while every lane is alive, the
// saturation quantities without a torque limit, the digital state in continuous mode; the
// same values).
fn commit(st: ptr<function, State>, n: StepEnd, keep: bool, flush: bool) {
    let zero = 0.0;
    for (var j = 0u; j < NQ; j = j + 1u) {
        let x = n.qv[j];
        (*st).max[j] = select((*st).max[j], rmax((*st).max[j], x), keep);
        let lo = (*st).sum_lo[j] + x;
        let sq = fma(x, x, (*st).sq_lo[j]);
        if (flush) {
            (*st).sum_hi[j] = select((*st).sum_hi[j], (*st).sum_hi[j] + lo, keep);
            (*st).sq_hi[j] = select((*st).sq_hi[j], (*st).sq_hi[j] + sq, keep);
            (*st).sum_lo[j] = select((*st).sum_lo[j], zero, keep);
            (*st).sq_lo[j] = select((*st).sq_lo[j], zero, keep);
        } else {
            (*st).sum_lo[j] = select((*st).sum_lo[j], lo, keep);
            (*st).sq_lo[j] = select((*st).sq_lo[j], sq, keep);
        }
    }
    for (var i = 0u; i < NY; i = i + 1u) {
        (*st).y[i] = select((*st).y[i], n.y[i], keep);
    }
    for (var i = 0u; i < 2u; i = i + 1u) {
        (*st).prev_tau[i] = select((*st).prev_tau[i], n.tau[i], keep);
        (*st).held[i] = select((*st).held[i], n.held[i], keep);
        (*st).dist[i] = select((*st).dist[i], n.dist[i], keep);
        (*st).meas_prev[i] = select((*st).meas_prev[i], n.meas_q[i], keep);
        (*st).vel_filt[i] = select((*st).vel_filt[i], n.meas_v[i], keep);
        (*st).rev_last[i] = select((*st).rev_last[i], n.rev.last[i], keep);
        (*st).flips[i] = select((*st).flips[i], (*st).flips[i] + n.rev.flip[i], keep);
    }
    for (var j = 0u; j < 2u * MAX_DELAY; j = j + 1u) {
        (*st).delay_line[j] = select((*st).delay_line[j], n.line[j], keep);
    }
}

// One invocation per plant: the state is read once, stepped in registers through the
// chunk, and written once. Twin: the per-plant loop of `sim::cpu::run_scalar`.
@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.n_plants) {
        return;
    }
    let c = params;
    let plant = plants[i];
    let g = gains[select(0u, i, c.per_plant_gains != 0u)];
    var st = states[i];
    // Steps this invocation runs, counted apart from the loop index: a driver that ends the
    // loop early (Mesa's llvmpipe/lavapipe end every loop of an invocation once 65535
    // iterations of all its loops have run; see `sim::gpu::guard`) leaves `done` short.
    var done = 0u;
    for (var n = 0u; n < c.nsteps; n = n + 1u) {
        if (!(st.diverged < 0.5)) {
            break;
        }
        let j = 2u * n;
        step(c, plant, g, &st, c.k0 + n, refs[j], refs[j + 1u], refs[j + 2u]);
        done = done + 1u;
    }
    states[i] = st;
    // The canary: a loop of `canary_loops` (2) iterations whose count only the uniform knows,
    // so it is not unrolled. Where the driver's loop budget ran out in this invocation it
    // ends after one, also when the budget ran out inside the chunk's last step, which the
    // step count alone cannot see.
    var canary = 0u;
    for (var q = 0u; q < c.canary_loops; q = q + 1u) {
        canary = canary + 1u;
    }
    progress[i] = Progress(
        progress[i].steps + done,
        select(0u, 1u, st.diverged < 0.5),
        select(0u, 1u, canary == c.canary_loops),
    );
}
