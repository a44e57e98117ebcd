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
    noise_q: array<f32, 2>,
    noise_qd: array<f32, 2>,
    vel_diff: f32,
    inv_t_ctrl: f32,
    vel_alpha: f32,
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
}

// Twin: `sim::State<f32>`.
struct State {
    y: array<f32, 15>,
    held: array<f32, 2>,
    prev_tau: array<f32, 2>,
    diverged: f32,
    t_div: f32,
    max: array<f32, 16>,
    sum_hi: array<f32, 16>,
    sum_lo: array<f32, 16>,
    sq_hi: array<f32, 16>,
    sq_lo: array<f32, 16>,
    dist: array<f32, 2>,
    _pad: array<f32, 1>,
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
fn task_error(l1: f32, l2: f32, r: RefSample, e: array<f32, 2>, ed: array<f32, 2>) -> vec4<f32> {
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
    return vec4<f32>(dx, dy, dvx, dvy);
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
        for (var i = 0u; i < 2u; i = i + 1u) {
            let f = fuzzy_terms(s[i], g);
            let w = fz_order(f, f.w);
            k[i] = fz_gain(f, w, ad.theta[i]);
            let rate = g.eta * s[i] * f.inv;
            for (var l = 0u; l < NSETS; l = l + 1u) {
                dtheta[i][l] = rate * w[l];
            }
        }
        if (kind == KIND_AFSMC) {
            // ρ = max(1, ‖e‖, ‖e‖²) = max(1, ‖e‖²): no square root needed.
            let rho = rmax(1.0, fma(e[0], e[0], e[1] * e[1]));
            let sn = sqrt(fma(s[0], s[0], s[1] * s[1]));
            let beta = rho * ad.mu;
            let f = -(beta * beta) / fma(beta, sn, g.eps);
            tau_r = array<f32, 2>(f * s[0], f * s[1]);
            dmu = g.gamma * rho * sn;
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
// Measurement noise (twin: `sim::noise`): 32-bit integer operations only, so both sides
// draw the same bits. The section between the markers is also compiled alone, with a
// probe entry point, by `sim::gpu::probe` (the CPU/GPU bit-equality test).
// NOISE BEGIN

// Twin: `noise::mix` (lowbias32).
fn noise_mix(x0: u32) -> u32 {
    var x = x0;
    x ^= x >> 16u;
    x = x * 0x7feb352du;
    x ^= x >> 15u;
    x = x * 0x846ca68bu;
    x ^= x >> 16u;
    return x;
}

// Twin: `noise::tick_base`.
fn noise_tick_base(key: u32, tick: u32) -> u32 {
    return noise_mix(key ^ noise_mix(tick + 0x2c1b3c6du));
}

// Twin: `noise::normal_fixed`: the deviate of one 32-bit uniform word in units of 2^-21.
// The top bit is the sign; w = (2(u mod 2^31) + 1)·2^-33 is the tail probability, in
// (0, 1/2); its octave (leading zeros) and the next 6 bits pick a segment of the table,
// the next 16 bits interpolate linearly inside it (difference < 2^15, so the product fits).
fn noise_normal_fixed(u: u32) -> i32 {
    let w = (u << 1u) | 1u;
    let lz = countLeadingZeros(w);
    let x = w << lz;
    let i = ((31u - lz) << 6u) | ((x >> 25u) & 63u);
    let f = i32((x >> 9u) & 0xffffu);
    let t0 = NOISE_NORMAL_TABLE[i];
    let t1 = NOISE_NORMAL_TABLE[i + 1u];
    let a = t0 - (((t0 - t1) * f + 32768i) >> 16u);
    return select(-a, a, (u >> 31u) == 1u);
}

// Twin: `noise::normal_word`: that deviate as f32 (|value| < 2^24: exact), times 2^-21.
fn noise_normal_word(u: u32) -> f32 {
    return f32(noise_normal_fixed(u)) * 4.76837158203125e-7;
}

// Twin: `noise::normal`: a true standard normal from one word of the tick's stream.
fn noise_normal(base: u32, ch: u32) -> f32 {
    return noise_normal_word(noise_mix(base + (ch + 1u) * 0x9e3779b9u));
}

// Twin: `sim::normal_table::NORMAL_TABLE` (generated, do not edit: see that file).
// NORMAL TABLE BEGIN
const NOISE_NORMAL_TABLE = array<i32, 2049>(
    13291661, 13286649, 13281712, 13276847, 13272053, 13267327, 13262668, 13258073,
    13253541, 13249070, 13244659, 13240305, 13236007, 13231765, 13227576, 13223439,
    13219353, 13215316, 13211328, 13207387, 13203492, 13199643, 13195837, 13192074,
    13188353, 13184673, 13181033, 13177433, 13173871, 13170347, 13166859, 13163408,
    13159991, 13156610, 13153262, 13149947, 13146665, 13143415, 13140196, 13137008,
    13133850, 13130721, 13127621, 13124550, 13121507, 13118490, 13115501, 13112539,
    13109602, 13106691, 13103804, 13100943, 13098105, 13095291, 13092501, 13089734,
    13086989, 13084267, 13081566, 13078887, 13076229, 13073592, 13070975, 13068379,
    13065803, 13060708, 13055689, 13050744, 13045871, 13041067, 13036330, 13031659,
    13027052, 13022507, 13018022, 13013596, 13009227, 13004914, 13000655, 12996450,
    12992295, 12988192, 12984137, 12980130, 12976170, 12972256, 12968387, 12964561,
    12960778, 12957036, 12953335, 12949675, 12946053, 12942469, 12938923, 12935414,
    12931940, 12928501, 12925097, 12921727, 12918390, 12915085, 12911811, 12908569,
    12905358, 12902176, 12899024, 12895901, 12892806, 12889739, 12886699, 12883686,
    12880700, 12877739, 12874804, 12871894, 12869008, 12866147, 12863309, 12860495,
    12857704, 12854935, 12852188, 12849464, 12846760, 12844078, 12841417, 12838777,
    12836156, 12830975, 12825871, 12820841, 12815884, 12810998, 12806181, 12801430,
    12796743, 12792120, 12787559, 12783056, 12778613, 12774225, 12769893, 12765615,
    12761389, 12757215, 12753090, 12749014, 12744986, 12741004, 12737068, 12733176,
    12729327, 12725521, 12721756, 12718032, 12714347, 12710701, 12707094, 12703523,
    12699989, 12696491, 12693027, 12689598, 12686203, 12682840, 12679510, 12676211,
    12672944, 12669707, 12666499, 12663322, 12660173, 12657052, 12653959, 12650893,
    12647855, 12644842, 12641855, 12638894, 12635958, 12633046, 12630159, 12627295,
    12624455, 12621637, 12618842, 12616070, 12613319, 12610590, 12607882, 12605194,
    12602528, 12597255, 12592061, 12586942, 12581898, 12576925, 12572022, 12567187,
    12562418, 12557713, 12553070, 12548488, 12543965, 12539499, 12535090, 12530736,
    12526435, 12522186, 12517987, 12513839, 12509738, 12505685, 12501678, 12497717,
    12493799, 12489925, 12486092, 12482301, 12478550, 12474839, 12471167, 12467532,
    12463934, 12460373, 12456847, 12453356, 12449900, 12446476, 12443086, 12439728,
    12436401, 12433106, 12429840, 12426605, 12423399, 12420222, 12417073, 12413952,
    12410858, 12407791, 12404750, 12401735, 12398745, 12395780, 12392840, 12389925,
    12387032, 12384164, 12381318, 12378495, 12375694, 12372915, 12370157, 12367421,
    12364706, 12359337, 12354047, 12348835, 12343698, 12338635, 12333642, 12328718,
    12323861, 12319069, 12314341, 12309675, 12305068, 12300521, 12296030, 12291595,
    12287215, 12282887, 12278611, 12274386, 12270209, 12266081, 12262000, 12257965,
    12253974, 12250028, 12246124, 12242263, 12238442, 12234662, 12230921, 12227219,
    12223554, 12219926, 12216334, 12212778, 12209257, 12205770, 12202316, 12198895,
    12195506, 12192149, 12188822, 12185526, 12182260, 12179023, 12175815, 12172635,
    12169483, 12166358, 12163260, 12160188, 12157142, 12154122, 12151126, 12148155,
    12145209, 12142286, 12139386, 12136510, 12133656, 12130824, 12128015, 12125227,
    12122460, 12116989, 12111599, 12106288, 12101054, 12095894, 12090806, 12085788,
    12080839, 12075956, 12071137, 12066382, 12061687, 12057053, 12052476, 12047956,
    12043492, 12039081, 12034723, 12030417, 12026160, 12021953, 12017793, 12013680,
    12009613, 12005590, 12001611, 11997675, 11993781, 11989928, 11986114, 11982340,
    11978604, 11974906, 11971245, 11967620, 11964030, 11960475, 11956955, 11953467,
    11950012, 11946590, 11943199, 11939838, 11936509, 11933209, 11929938, 11926696,
    11923482, 11920296, 11917138, 11914006, 11910900, 11907821, 11904767, 11901738,
    11898733, 11895753, 11892796, 11889863, 11886954, 11884066, 11881202, 11878359,
    11875538, 11869959, 11864463, 11859047, 11853710, 11848448, 11843259, 11838142,
    11833095, 11828115, 11823201, 11818351, 11813564, 11808837, 11804170, 11799560,
    11795007, 11790508, 11786063, 11781671, 11777329, 11773038, 11768795, 11764600,
    11760451, 11756348, 11752289, 11748274, 11744302, 11740371, 11736481, 11732631,
    11728820, 11725048, 11721313, 11717615, 11713953, 11710326, 11706734, 11703176,
    11699651, 11696159, 11692700, 11689272, 11685874, 11682507, 11679170, 11675863,
    11672584, 11669333, 11666110, 11662915, 11659746, 11656604, 11653488, 11650397,
    11647331, 11644290, 11641274, 11638281, 11635312, 11632365, 11629442, 11626541,
    11623662, 11617969, 11612361, 11606834, 11601387, 11596017, 11590722, 11585500,
    11580348, 11575266, 11570251, 11565301, 11560414, 11555590, 11550826, 11546121,
    11541473, 11536881, 11532344, 11527861, 11523429, 11519048, 11514717, 11510434,
    11506199, 11502011, 11497867, 11493769, 11489713, 11485700, 11481729, 11477798,
    11473908, 11470056, 11466243, 11462467, 11458728, 11455026, 11451358, 11447725,
    11444127, 11440561, 11437029, 11433528, 11430059, 11426621, 11423214, 11419837,
    11416488, 11413169, 11409878, 11406615, 11403379, 11400170, 11396988, 11393832,
    11390701, 11387595, 11384515, 11381458, 11378426, 11375417, 11372431, 11369469,
    11366529, 11360714, 11354986, 11349342, 11343778, 11338293, 11332885, 11327551,
    11322289, 11317097, 11311974, 11306918, 11301926, 11296998, 11292131, 11287325,
    11282577, 11277886, 11273250, 11268670, 11264142, 11259666, 11255241, 11250866,
    11246539, 11242259, 11238026, 11233838, 11229694, 11225594, 11221536, 11217520,
    11213544, 11209608, 11205712, 11201854, 11198033, 11194249, 11190501, 11186789,
    11183111, 11179467, 11175857, 11172280, 11168735, 11165221, 11161739, 11158287,
    11154865, 11151472, 11148109, 11144774, 11141466, 11138187, 11134934, 11131708,
    11128508, 11125334, 11122185, 11119060, 11115961, 11112885, 11109833, 11106805,
    11103799, 11097856, 11092000, 11086230, 11080542, 11074935, 11069405, 11063952,
    11058572, 11053265, 11048027, 11042857, 11037753, 11032714, 11027738, 11022823,
    11017968, 11013171, 11008432, 11003747, 10999117, 10994541, 10990015, 10985541,
    10981116, 10976739, 10972409, 10968126, 10963888, 10959695, 10955545, 10951437,
    10947371, 10943345, 10939360, 10935413, 10931505, 10927635, 10923801, 10920004,
    10916242, 10912515, 10908822, 10905162, 10901535, 10897941, 10894379, 10890847,
    10887347, 10883876, 10880435, 10877023, 10873639, 10870284, 10866956, 10863655,
    10860381, 10857133, 10853911, 10850715, 10847543, 10844396, 10841274, 10838175,
    10835100, 10829018, 10823026, 10817121, 10811301, 10805563, 10799904, 10794324,
    10788818, 10783386, 10778025, 10772734, 10767511, 10762353, 10757260, 10752229,
    10747260, 10742350, 10737498, 10732703, 10727964, 10723279, 10718647, 10714066,
    10709536, 10705055, 10700623, 10696238, 10691899, 10687606, 10683357, 10679151,
    10674988, 10670866, 10666786, 10662745, 10658743, 10654780, 10650855, 10646966,
    10643114, 10639298, 10635516, 10631768, 10628055, 10624374, 10620726, 10617109,
    10613524, 10609970, 10606445, 10602951, 10599486, 10596049, 10592641, 10589260,
    10585907, 10582580, 10579280, 10576006, 10572758, 10569534, 10566336, 10563162,
    10560012, 10553782, 10547644, 10541595, 10535633, 10529754, 10523958, 10518240,
    10512600, 10507034, 10501542, 10496121, 10490768, 10485484, 10480265, 10475110,
    10470018, 10464987, 10460015, 10455102, 10450245, 10445444, 10440696, 10436002,
    10431359, 10426767, 10422224, 10417730, 10413283, 10408883, 10404527, 10400217,
    10395949, 10391725, 10387542, 10383400, 10379298, 10375235, 10371211, 10367225,
    10363276, 10359363, 10355486, 10351644, 10347837, 10344063, 10340323, 10336615,
    10332939, 10329295, 10325682, 10322099, 10318545, 10315022, 10311527, 10308060,
    10304622, 10301211, 10297827, 10294469, 10291138, 10287833, 10284553, 10281297,
    10278067, 10271678, 10265383, 10259179, 10253064, 10247035, 10241089, 10235224,
    10229439, 10223730, 10218096, 10212535, 10207045, 10201623, 10196269, 10190981,
    10185757, 10180595, 10175494, 10170453, 10165470, 10160543, 10155672, 10150855,
    10146091, 10141379, 10136717, 10132105, 10127542, 10123026, 10118556, 10114132,
    10109753, 10105417, 10101124, 10096873, 10092663, 10088493, 10084363, 10080271,
    10076218, 10072202, 10068222, 10064278, 10060370, 10056496, 10052656, 10048850,
    10045076, 10041335, 10037625, 10033947, 10030299, 10026681, 10023093, 10019534,
    10016004, 10012501, 10009027, 10005580, 10002159, 9998765, 9995397, 9992054,
    9988737, 9982177, 9975712, 9969341, 9963061, 9956869, 9950763, 9944739,
    9938797, 9932933, 9927146, 9921434, 9915794, 9910225, 9904726, 9899293,
    9893926, 9888623, 9883383, 9878203, 9873083, 9868022, 9863017, 9858068,
    9853173, 9848331, 9843541, 9838801, 9834112, 9829471, 9824878, 9820332,
    9815831, 9811375, 9806963, 9802593, 9798266, 9793981, 9789735, 9785530,
    9781363, 9777235, 9773145, 9769091, 9765073, 9761091, 9757144, 9753231,
    9749351, 9745505, 9741691, 9737910, 9734159, 9730440, 9726750, 9723091,
    9719461, 9715860, 9712288, 9708743, 9705226, 9701736, 9698272, 9694835,
    9691424, 9684677, 9678029, 9671477, 9665018, 9658650, 9652369, 9646174,
    9640062, 9634030, 9628077, 9622201, 9616400, 9610671, 9605012, 9599423,
    9593902, 9588446, 9583054, 9577725, 9572457, 9567248, 9562098, 9557005,
    9551968, 9546985, 9542056, 9537179, 9532352, 9527576, 9522849, 9518169,
    9513537, 9508950, 9504409, 9499911, 9495457, 9491046, 9486676, 9482346,
    9478057, 9473807, 9469596, 9465422, 9461286, 9457186, 9453122, 9449093,
    9445099, 9441138, 9437211, 9433317, 9429455, 9425625, 9421826, 9418058,
    9414320, 9410611, 9406932, 9403281, 9399659, 9396065, 9392498, 9388957,
    9385444, 9378495, 9371647, 9364898, 9358245, 9351684, 9345214, 9338831,
    9332534, 9326320, 9320187, 9314132, 9308154, 9302251, 9296420, 9290661,
    9284970, 9279348, 9273791, 9268298, 9262869, 9257500, 9252192, 9246943,
    9241750, 9236614, 9231532, 9226505, 9221529, 9216605, 9211732, 9206907,
    9202131, 9197402, 9192719, 9188082, 9183489, 9178940, 9174434, 9169969,
    9165546, 9161163, 9156820, 9152516, 9148250, 9144022, 9139830, 9135674,
    9131555, 9127470, 9123419, 9119402, 9115418, 9111467, 9107548, 9103661,
    9099805, 9095979, 9092183, 9088417, 9084679, 9080971, 9077291, 9073638,
    9070013, 9062842, 9055776, 9048812, 9041946, 9035175, 9028497, 9021910,
    9015410, 9008996, 9002665, 8996415, 8990244, 8984150, 8978131, 8972184,
    8966310, 8960504, 8954767, 8949095, 8943489, 8937945, 8932464, 8927043,
    8921680, 8916376, 8911128, 8905935, 8900796, 8895710, 8890676, 8885692,
    8880758, 8875873, 8871036, 8866245, 8861500, 8856800, 8852145, 8847532,
    8842962, 8838433, 8833945, 8829498, 8825089, 8820720, 8816388, 8812094,
    8807836, 8803614, 8799428, 8795276, 8791159, 8787075, 8783024, 8779006,
    8775020, 8771065, 8767141, 8763247, 8759384, 8755550, 8751745, 8747969,
    8744221, 8736807, 8729501, 8722300, 8715199, 8708198, 8701292, 8694479,
    8687757, 8681123, 8674574, 8668109, 8661726, 8655421, 8649194, 8643043,
    8636964, 8630958, 8625021, 8619153, 8613352, 8607615, 8601943, 8596332,
    8590783, 8585293, 8579861, 8574486, 8569167, 8563902, 8558691, 8553532,
    8548425, 8543367, 8538359, 8533399, 8528486, 8523620, 8518799, 8514023,
    8509291, 8504601, 8499954, 8495348, 8490782, 8486257, 8481770, 8477322,
    8472912, 8468539, 8464203, 8459903, 8455637, 8451407, 8447210, 8443048,
    8438918, 8434820, 8430755, 8426721, 8422718, 8418745, 8414803, 8410890,
    8407005, 8399323, 8391751, 8384288, 8376929, 8369671, 8362513, 8355451,
    8348482, 8341604, 8334815, 8328112, 8321493, 8314956, 8308498, 8302119,
    8295815, 8289586, 8283429, 8277342, 8271324, 8265374, 8259490, 8253669,
    8247912, 8242216, 8236581, 8231004, 8225485, 8220022, 8214614, 8209261,
    8203960, 8198711, 8193514, 8188366, 8183267, 8178215, 8173211, 8168253,
    8163340, 8158472, 8153647, 8148865, 8144125, 8139426, 8134768, 8130149,
    8125570, 8121029, 8116526, 8112060, 8107630, 8103236, 8098878, 8094554,
    8090264, 8086008, 8081785, 8077595, 8073436, 8069309, 8065213, 8061148,
    8057113, 8049130, 8041263, 8033507, 8025860, 8018317, 8010878, 8003537,
    7996293, 7989144, 7982086, 7975118, 7968236, 7961439, 7954725, 7948091,
    7941536, 7935058, 7928654, 7922323, 7916064, 7909875, 7903754, 7897699,
    7891710, 7885784, 7879920, 7874118, 7868375, 7862690, 7857063, 7851492,
    7845975, 7840512, 7835102, 7829744, 7824436, 7819178, 7813969, 7808807,
    7803693, 7798624, 7793600, 7788621, 7783685, 7778792, 7773941, 7769132,
    7764362, 7759633, 7754943, 7750291, 7745677, 7741100, 7736560, 7732056,
    7727587, 7723153, 7718753, 7714387, 7710054, 7705754, 7701486, 7697249,
    7693044, 7684725, 7676526, 7668442, 7660470, 7652608, 7644852, 7637199,
    7629646, 7622191, 7614831, 7607564, 7600387, 7593297, 7586294, 7579374,
    7572536, 7565777, 7559096, 7552491, 7545960, 7539501, 7533113, 7526794,
    7520543, 7514358, 7508237, 7502180, 7496185, 7490250, 7484375, 7478558,
    7472798, 7467094, 7461444, 7455848, 7450305, 7444813, 7439372, 7433981,
    7428638, 7423343, 7418095, 7412892, 7407736, 7402623, 7397554, 7392528,
    7387544, 7382602, 7377700, 7372838, 7368016, 7363232, 7358486, 7353777,
    7349105, 7344470, 7339870, 7335305, 7330775, 7326278, 7321815, 7317385,
    7312987, 7304287, 7295711, 7287255, 7278916, 7270691, 7262576, 7254568,
    7246664, 7238862, 7231159, 7223553, 7216040, 7208619, 7201287, 7194042,
    7186882, 7179804, 7172808, 7165890, 7159049, 7152284, 7145593, 7138973,
    7132424, 7125943, 7119530, 7113183, 7106900, 7100681, 7094523, 7088426,
    7082388, 7076409, 7070486, 7064619, 7058807, 7053049, 7047343, 7041689,
    7036086, 7030532, 7025028, 7019571, 7014162, 7008799, 7003481, 6998208,
    6992978, 6987792, 6982649, 6977547, 6972485, 6967465, 6962483, 6957541,
    6952637, 6947771, 6942942, 6938150, 6933393, 6928672, 6923986, 6919334,
    6914716, 6905579, 6896571, 6887689, 6878928, 6870286, 6861759, 6853345,
    6845039, 6836839, 6828742, 6820746, 6812847, 6805044, 6797335, 6789716,
    6782185, 6774741, 6767382, 6760105, 6752908, 6745790, 6738749, 6731783,
    6724891, 6718070, 6711320, 6704638, 6698024, 6691476, 6684993, 6678572,
    6672214, 6665917, 6659679, 6653499, 6647377, 6641310, 6635299, 6629342,
    6623438, 6617586, 6611785, 6606034, 6600333, 6594679, 6589074, 6583515,
    6578001, 6572533, 6567110, 6561730, 6556392, 6551097, 6545843, 6540630,
    6535457, 6530324, 6525229, 6520173, 6515154, 6510173, 6505227, 6500318,
    6495444, 6485800, 6476291, 6466914, 6457664, 6448538, 6439533, 6430645,
    6421870, 6413207, 6404652, 6396202, 6387855, 6379608, 6371458, 6363403,
    6355441, 6347570, 6339787, 6332091, 6324478, 6316949, 6309499, 6302129,
    6294836, 6287617, 6280473, 6273401, 6266399, 6259467, 6252602, 6245804,
    6239071, 6232401, 6225794, 6219248, 6212762, 6206335, 6199966, 6193653,
    6187396, 6181194, 6175045, 6168949, 6162905, 6156911, 6150967, 6145072,
    6139226, 6133427, 6127674, 6121967, 6116305, 6110687, 6105113, 6099581,
    6094092, 6088644, 6083237, 6077869, 6072542, 6067253, 6062003, 6056790,
    6051615, 6041373, 6031274, 6021312, 6011485, 6001787, 5992217, 5982769,
    5973442, 5964231, 5955134, 5946147, 5937269, 5928495, 5919824, 5911253,
    5902780, 5894402, 5886117, 5877923, 5869818, 5861799, 5853865, 5846014,
    5838244, 5830554, 5822941, 5815404, 5807942, 5800552, 5793233, 5785985,
    5778805, 5771692, 5764645, 5757662, 5750743, 5743885, 5737089, 5730352,
    5723674, 5717053, 5710489, 5703980, 5697526, 5691126, 5684778, 5678481,
    5672236, 5666040, 5659893, 5653795, 5647744, 5641739, 5635781, 5629868,
    5623999, 5618174, 5612392, 5606652, 5600954, 5595297, 5589680, 5584103,
    5578566, 5567606, 5556796, 5546132, 5535609, 5525224, 5514973, 5504851,
    5494857, 5484985, 5475234, 5465600, 5456079, 5446670, 5437369, 5428174,
    5419082, 5410091, 5401198, 5392401, 5383698, 5375087, 5366565, 5358131,
    5349783, 5341519, 5333337, 5325236, 5317213, 5309267, 5301397, 5293600,
    5285876, 5278223, 5270640, 5263125, 5255677, 5248295, 5240977, 5233723,
    5226530, 5219399, 5212327, 5205315, 5198359, 5191461, 5184618, 5177830,
    5171096, 5164415, 5157786, 5151208, 5144680, 5138202, 5131772, 5125390,
    5119056, 5112768, 5106525, 5100327, 5094174, 5088064, 5081997, 5075972,
    5069989, 5058145, 5046460, 5034929, 5023549, 5012315, 5001223, 4990269,
    4979450, 4968762, 4958201, 4947764, 4937448, 4927251, 4917169, 4907199,
    4897339, 4887586, 4877937, 4868391, 4858944, 4849595, 4840342, 4831181,
    4822112, 4813133, 4804240, 4795433, 4786710, 4778069, 4769509, 4761027,
    4752622, 4744293, 4736038, 4727856, 4719745, 4711704, 4703732, 4695827,
    4687989, 4680215, 4672505, 4664858, 4657272, 4649747, 4642281, 4634874,
    4627524, 4620230, 4612992, 4605808, 4598678, 4591601, 4584575, 4577601,
    4570677, 4563802, 4556976, 4550199, 4543468, 4536784, 4530145, 4523552,
    4517003, 4504035, 4491238, 4478606, 4466134, 4453818, 4441654, 4429637,
    4417764, 4406031, 4394435, 4382971, 4371636, 4360428, 4349344, 4338379,
    4327532, 4316799, 4306178, 4295666, 4285262, 4274961, 4264763, 4254665,
    4244664, 4234759, 4224948, 4215228, 4205598, 4196055, 4186599, 4177227,
    4167938, 4158730, 4149602, 4140551, 4131577, 4122678, 4113852, 4105099,
    4096417, 4087804, 4079260, 4070783, 4062372, 4054025, 4045743, 4037523,
    4029365, 4021267, 4013229, 4005249, 3997327, 3989461, 3981651, 3973896,
    3966195, 3958547, 3950952, 3943407, 3935914, 3928470, 3921076, 3913730,
    3906432, 3891976, 3877702, 3863606, 3849682, 3835926, 3822333, 3808899,
    3795619, 3782490, 3769507, 3756667, 3743967, 3731402, 3718970, 3706667,
    3694491, 3682437, 3670505, 3658689, 3646989, 3635401, 3623924, 3612553,
    3601288, 3590126, 3579065, 3568102, 3557236, 3546465, 3535787, 3525199,
    3514700, 3504289, 3493964, 3483722, 3473563, 3463485, 3453486, 3443565,
    3433720, 3423951, 3414255, 3404632, 3395080, 3385597, 3376184, 3366838,
    3357559, 3348344, 3339194, 3330107, 3321082, 3312119, 3303215, 3294370,
    3285584, 3276855, 3268182, 3259565, 3251003, 3242494, 3234039, 3225636,
    3217284, 3200732, 3184377, 3168213, 3152235, 3136439, 3120818, 3105368,
    3090085, 3074965, 3060003, 3045195, 3030537, 3016026, 3001657, 2987429,
    2973336, 2959377, 2945547, 2931844, 2918266, 2904808, 2891469, 2878247,
    2865137, 2852139, 2839249, 2826465, 2813786, 2801209, 2788732, 2776353,
    2764069, 2751880, 2739783, 2727777, 2715859, 2704028, 2692283, 2680622,
    2669043, 2657544, 2646125, 2634784, 2623520, 2612330, 2601215, 2590172,
    2579201, 2568299, 2557467, 2546702, 2536005, 2525372, 2514805, 2504300,
    2493858, 2483478, 2473158, 2462898, 2452696, 2442552, 2432465, 2422434,
    2412458, 2392667, 2373088, 2353713, 2334538, 2315555, 2296760, 2278148,
    2259714, 2241453, 2223360, 2205431, 2187661, 2170048, 2152586, 2135272,
    2118103, 2101074, 2084183, 2067426, 2050800, 2034302, 2017928, 2001677,
    1985545, 1969530, 1953629, 1937839, 1922159, 1906585, 1891115, 1875748,
    1860481, 1845312, 1830239, 1815260, 1800372, 1785575, 1770867, 1756245,
    1741708, 1727254, 1712881, 1698589, 1684375, 1670238, 1656177, 1642189,
    1628274, 1614431, 1600658, 1586953, 1573316, 1559745, 1546239, 1532796,
    1519417, 1506099, 1492841, 1479643, 1466503, 1453421, 1440395, 1427424,
    1414508, 1388834, 1363367, 1338100, 1313025, 1288136, 1263428, 1238894,
    1214528, 1190325, 1166280, 1142387, 1118641, 1095038, 1071573, 1048241,
    1025038, 1001960, 979003, 956163, 933435, 910817, 888303, 865892,
    843580, 821362, 799236, 777199, 755247, 733378, 711588, 689875,
    668235, 646667, 625166, 603731, 582359, 561047, 539793, 518595,
    497449, 476354, 455306, 434305, 413347, 392430, 371552, 350711,
    329904, 309130, 288387, 267671, 246981, 226316, 205672, 185049,
    164443, 143853, 123277, 102713, 82158, 61612, 41071, 20535,
    0,
);
// NORMAL TABLE END
// NOISE END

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
    q: array<f32, 2>,
    v: array<f32, 2>,
}

// Twin: `digital::measure`.
fn digital_measure(
    p: Plant,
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
    var out = Measured(e, ed, array<f32, 2>(z, z), array<f32, 2>(z, z));
    for (var i = 0u; i < 2u; i = i + 1u) {
        let q_true = r0.q[i] + e[i];
        let qd_true = r0.qd[i] + ed[i];
        let q_noisy = q_true + p.noise_q[i] * zq[i];
        let quantized = p.quantum[i] * floor(q_noisy * p.inv_quantum[i] + half);
        let q_m = select(q_noisy, quantized, p.quantum[i] > z);
        let pos_on = p.quantum[i] > z || p.noise_q[i] > z;
        out.e[i] = select(e[i], q_m - r0.q[i], pos_on);
        out.q[i] = q_m;
        let qd_noisy = qd_true + p.noise_qd[i] * zqd[i];
        let ed_exact = select(ed[i], qd_noisy - r0.qd[i], p.noise_qd[i] > z);
        var v_raw = qd_true;
        var filtered = qd_true;
        if (!first) {
            v_raw = (q_m - (*st).meas_prev[i]) * p.inv_t_ctrl;
            filtered = (*st).vel_filt[i] + p.vel_alpha * (v_raw - (*st).vel_filt[i]);
        }
        let v = select(v_raw, filtered, p.vel_alpha < 1.0);
        out.v[i] = v;
        out.ed[i] = select(ed_exact, v - r0.qd[i], p.vel_diff > half);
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
    let flush = (k + 1u) % BLOCK == 0u;
    let next = StepEnd(end.y, qv, end.tau, held, end.dist, meas_q, meas_v, line);
    commit(st, next, keep, flush);
}

// Twin: `sim::Tick`: the torque the digital controller now holds and its sensor state (the
// positions measured, the velocity estimate).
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
    let m = digital_measure(plant, st, r0, array<f32, 2>((*y0)[0], (*y0)[1]), array<f32, 2>((*y0)[2], (*y0)[3]), tick);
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
    return Tick(held, m.q, m.v);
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
    let te = task_error(c.l1, c.l2, r1, e, ed);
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
