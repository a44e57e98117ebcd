//! Physics contract of the plant (README.md, Model, eqs. 5–7): the inertia matrix, the Christoffel
//! factorization of `C`, the whole inverse dynamics against an independent Euler–Lagrange
//! formulation written here from the links' energies, the payload folding, and energy
//! conservation of the free arm under an RK4 written here.

use afsmc::model::{ArmParams, Dyn, Gravity, PlantSpec, Pose};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;

type V2 = [f64; 2];
type M2 = [[f64; 2]; 2];

/// The paper's arm with every physical parameter scaled by an independent factor in
/// [0.5, 1.5] (centres of mass kept inside their links) and a random tip payload.
fn perturbed_arm(rng: &mut StdRng, payload: bool) -> ArmParams {
    let p = ArmParams::paper();
    let f: [f64; 4] = std::array::from_fn(|_| rng.random_range(0.5..1.5));
    let l1 = p.l1 * f[0];
    let l2 = p.l2 * f[1];
    let mut a = ArmParams {
        m1: p.m1 * f[2],
        m2: p.m2 * f[3],
        l1,
        l2,
        s1: l1 * rng.random_range(0.1..1.0),
        s2: l2 * rng.random_range(0.1..1.0),
        i1: p.i1 * rng.random_range(0.1..2.0),
        i2: p.i2 * rng.random_range(0.1..2.0),
        g: 9.8,
        payload: 0.0,
        gravity: Gravity::Physical,
    };
    if payload {
        a.payload = rng.random_range(0.0..1.0);
    }
    a.validate("arm").expect("perturbed arm is physical");
    a
}

fn dynamics(a: &ArmParams) -> Dyn<f64> {
    a.dyn_coeffs().to::<f64>()
}

/// `M(q)` built column by column from the inverse dynamics (`τ(q, 0, 0, e_j) − G(q)`), so
/// that its symmetry is a property of `Dyn::torque`, not of how `Dyn::mass` returns it.
fn mass_matrix(d: &Dyn<f64>, q: V2) -> M2 {
    let pose = Pose::new(q);
    let g = d.torque(&pose, [0.0; 2], [0.0; 2], [0.0; 2]);
    let c0 = d.torque(&pose, [0.0; 2], [0.0; 2], [1.0, 0.0]);
    let c1 = d.torque(&pose, [0.0; 2], [0.0; 2], [0.0, 1.0]);
    [[c0[0] - g[0], c1[0] - g[0]], [c0[1] - g[1], c1[1] - g[1]]]
}

/// The matrix `C(q, q̇)` from `coriolis_times` applied to the unit vectors.
fn coriolis_matrix(d: &Dyn<f64>, q: V2, qd: V2) -> M2 {
    let s2 = q[1].sin();
    let c0 = d.coriolis_times(s2, qd, [1.0, 0.0]);
    let c1 = d.coriolis_times(s2, qd, [0.0, 1.0]);
    [[c0[0], c1[0]], [c0[1], c1[1]]]
}

fn eig2_sym(m: &M2) -> (f64, f64) {
    let (a, b, d) = (m[0][0], m[0][1], m[1][1]);
    let tr = a + d;
    let disc = ((a - d) * (a - d) + 4.0 * b * b).sqrt();
    (0.5 * (tr - disc), 0.5 * (tr + disc))
}

fn norm_m(m: &M2) -> f64 {
    (m[0][0].powi(2) + m[0][1].powi(2) + m[1][0].powi(2) + m[1][1].powi(2)).sqrt()
}

#[test]
fn mass_matrix_is_spd_within_eigen_bounds() {
    let mut rng = StdRng::seed_from_u64(1);
    let mut worst_sym = 0.0f64;
    for arm_i in 0..50 {
        let arm = if arm_i == 0 {
            ArmParams::paper()
        } else {
            perturbed_arm(&mut rng, arm_i % 2 == 0)
        };
        let d = dynamics(&arm);
        let (km, k_m) = arm.dyn_coeffs().mass_eigen_bounds();
        assert!(km > 0.0 && km < k_m, "bounds ({km}, {k_m})");
        // M is affine in c = cos q2, λmin(M) is concave and λmax(M) convex in M, so over
        // c ∈ [−1, 1] the extremes are at q2 = 0 or π: both are points of the 4096-point
        // scan, so the bounds must be attained there to rounding.
        let e0 = eig2_sym(&mass_matrix(&d, [0.3, 0.0]));
        let epi = eig2_sym(&mass_matrix(&d, [0.3, PI]));
        let lo = e0.0.min(epi.0);
        let hi = e0.1.max(epi.1);
        assert!(((lo - km) / km).abs() < 1e-12, "κm {km} vs {lo}");
        assert!(((hi - k_m) / k_m).abs() < 1e-12, "κM {k_m} vs {hi}");
        for _ in 0..200 {
            let q = [rng.random_range(-PI..PI), rng.random_range(-PI..PI)];
            let m = mass_matrix(&d, q);
            // Symmetry: both off-diagonal entries are `p2 + p3 cos q2` computed by different
            // rows of `torque`, then G subtracted again: allow a few ulps of |M11| + |G|.
            let g = d.gravity(q[0].cos(), (q[0] + q[1]).cos());
            let asym = (m[0][1] - m[1][0]).abs() / (m[0][0] + g[0].abs() + g[1].abs());
            worst_sym = worst_sym.max(asym);
            assert!(asym <= 4.0 * f64::EPSILON, "asymmetric M at {q:?}: {m:?}");
            // Positive definite (Sylvester) and eigenvalues inside [κm, κM] (eq. 6), with a
            // relative slack of 1e-12 for the rounding of the closed-form eigenvalues.
            assert!(m[0][0] > 0.0 && m[0][0] * m[1][1] - m[0][1] * m[1][0] > 0.0);
            let (l0, l1) = eig2_sym(&m);
            assert!(l0 >= km * (1.0 - 1e-12), "λmin {l0} < κm {km}");
            assert!(l1 <= k_m * (1.0 + 1e-12), "λmax {l1} > κM {k_m}");
            // `solve_mass` inverts it: ‖M x − b‖ ≤ 1e-13 ‖b‖ (condition number κM/κm < 100).
            let b = [rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)];
            let x = d.solve_mass(q[1].cos(), b);
            let r = [
                m[0][0] * x[0] + m[0][1] * x[1] - b[0],
                m[1][0] * x[0] + m[1][1] * x[1] - b[1],
            ];
            assert!(
                r[0].hypot(r[1]) <= 1e-13 * b[0].hypot(b[1]),
                "solve_mass residual {r:?}"
            );
        }
    }
    println!("worst relative asymmetry of M: {worst_sym:.1e}");
}

/// `vᵀ N v` for `N = Ṁ − 2C`, `Ṁ` by central differences of `M(q)` along `q̇`.
fn skew_defect(d: &Dyn<f64>, q: V2, qd: V2, c: &M2, v: V2) -> (f64, f64) {
    let h = 1e-5;
    let mp = mass_matrix(d, [q[0] + h * qd[0], q[1] + h * qd[1]]);
    let mm = mass_matrix(d, [q[0] - h * qd[0], q[1] - h * qd[1]]);
    let mut n = [[0.0; 2]; 2];
    let mut mdot = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            mdot[i][j] = (mp[i][j] - mm[i][j]) / (2.0 * h);
            n[i][j] = mdot[i][j] - 2.0 * c[i][j];
        }
    }
    let vnv = v[0] * (n[0][0] * v[0] + n[0][1] * v[1]) + v[1] * (n[1][0] * v[0] + n[1][1] * v[1]);
    let scale = (norm_m(&mdot) + 2.0 * norm_m(c)) * (v[0] * v[0] + v[1] * v[1]);
    (vnv, scale)
}

#[test]
fn mdot_minus_2c_is_skew_symmetric() {
    let mut rng = StdRng::seed_from_u64(2);
    let mut worst = 0.0f64;
    let mut alt_min = f64::INFINITY;
    for arm_i in 0..20 {
        let arm = if arm_i == 0 {
            ArmParams::paper()
        } else {
            perturbed_arm(&mut rng, true)
        };
        let d = dynamics(&arm);
        for _ in 0..200 {
            let q = [rng.random_range(-PI..PI), rng.random_range(-PI..PI)];
            let qd = [rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0)];
            let v = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            let c = coriolis_matrix(&d, q, qd);
            let (vnv, scale) = skew_defect(&d, q, qd, &c, v);
            // Central differences with h = 1e-5: truncation ~h²|q̇|³p3 ≈ 1e-10·10³·0.05 and
            // rounding ~ε·p1/h ≈ 1e-12, against a scale ‖Ṁ‖ + 2‖C‖ of order p3|q̇| ≈ 0.3:
            // 1e-8 relative leaves two orders of margin. Near sin q2 = 0 the scale vanishes
            // and the rounding floor ε·p1/h·|v|² (≈ 1e-12) takes over.
            let floor = 1e-10 * d.p1 * (v[0] * v[0] + v[1] * v[1]);
            if scale > 1e-2 {
                worst = worst.max(vnv.abs() / scale);
            }
            assert!(
                vnv.abs() <= 1e-8 * scale + floor,
                "vᵀ(Ṁ−2C)v = {vnv:e} at q {q:?} q̇ {qd:?}"
            );
            // Power of the test: another factorization with the same C q̇ (the printed
            // C11 = −2h q̇2, C12 = −h q̇2) is not skew: with v = e1, vᵀ(Ṁ − 2C')v = 2h q̇2.
            let h = d.p3 * q[1].sin();
            let alt = [[-2.0 * h * qd[1], -h * qd[1]], [h * qd[0], 0.0]];
            let cq = d.coriolis_times(q[1].sin(), qd, qd);
            let aq = [
                alt[0][0] * qd[0] + alt[0][1] * qd[1],
                alt[1][0] * qd[0] + alt[1][1] * qd[1],
            ];
            assert!((cq[0] - aq[0]).abs() + (cq[1] - aq[1]).abs() <= 1e-12 * (1.0 + cq[0].abs()));
            if q[1].sin().abs() > 0.1 && qd[1].abs() > 0.3 * qd[0].hypot(qd[1]) {
                let (avnv, ascale) = skew_defect(&d, q, qd, &alt, [1.0, 0.0]);
                alt_min = alt_min.min(avnv.abs() / ascale);
            }
        }
    }
    println!("worst |vᵀ(Ṁ−2C)v| / scale: {worst:.2e}; alternative factorization: ≥ {alt_min:.2e}");
    assert!(
        alt_min > 1e-2,
        "the skew check cannot tell factorizations apart"
    );
}

// ---------------------------------------------------------------------------------------
// An independent Euler–Lagrange model of the arm, from the links' energies.
// ---------------------------------------------------------------------------------------

/// The arm as the Lagrangian sees it: raw physical parameters, payload as a separate point
/// mass at the tip of link 2 (never folded).
#[derive(Clone, Copy)]
struct Lagrange {
    a: ArmParams,
}

impl Lagrange {
    /// Kinetic energy: `½ m |v_com|² + ½ I ω²` per link (I about the centre of mass), plus
    /// `½ m_p |v_tip|²` for the payload. q1 from the horizontal, q2 relative to link 1.
    fn kinetic(&self, q: V2, qd: V2) -> f64 {
        let a = &self.a;
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        let w1 = qd[0];
        let w12 = qd[0] + qd[1];
        // Link 1 COM at s1 (cos q1, sin q1).
        let v1 = [-a.s1 * s1 * w1, a.s1 * c1 * w1];
        // Link 2 COM at l1 (cos q1, sin q1) + s2 (cos q12, sin q12); the tip with l2.
        let v2 = [
            -a.l1 * s1 * w1 - a.s2 * s12 * w12,
            a.l1 * c1 * w1 + a.s2 * c12 * w12,
        ];
        let vt = [
            -a.l1 * s1 * w1 - a.l2 * s12 * w12,
            a.l1 * c1 * w1 + a.l2 * c12 * w12,
        ];
        let sq = |v: V2| v[0] * v[0] + v[1] * v[1];
        0.5 * a.m1 * sq(v1)
            + 0.5 * a.i1 * w1 * w1
            + 0.5 * a.m2 * sq(v2)
            + 0.5 * a.i2 * w12 * w12
            + 0.5 * a.payload * sq(vt)
    }

    /// Potential energy with gravity along −y: `m g y_com` per body.
    fn potential(&self, q: V2) -> f64 {
        let a = &self.a;
        let y1 = a.s1 * q[0].sin();
        let y2 = a.l1 * q[0].sin() + a.s2 * (q[0] + q[1]).sin();
        let yt = a.l1 * q[0].sin() + a.l2 * (q[0] + q[1]).sin();
        a.g * (a.m1 * y1 + a.m2 * y2 + a.payload * yt)
    }

    fn lagrangian(&self, q: V2, qd: V2) -> f64 {
        self.kinetic(q, qd) - self.potential(q)
    }

    /// `∂L/∂q̇`. `T` is a quadratic form in `q̇`, so the central difference is exact for any
    /// step; a step of 1 rad/s keeps rounding at the level of `ε·T`.
    fn momentum(&self, q: V2, qd: V2) -> V2 {
        let h = 1.0;
        let f = |i: usize| {
            let mut p = qd;
            let mut m = qd;
            p[i] += h;
            m[i] -= h;
            (self.kinetic(q, p) - self.kinetic(q, m)) / (2.0 * h)
        };
        [f(0), f(1)]
    }

    /// `d/dt ∂L/∂q̇ − ∂L/∂q` at `(q, q̇, q̈)`: the torque the arm needs. The time derivative
    /// follows `q(t) = q + q̇ t + ½ q̈ t²`, `q̇(t) = q̇ + q̈ t` (only the first derivatives at
    /// t = 0 matter); both derivatives by the 5-point stencil (truncation O(h⁴)).
    fn torque(&self, q: V2, qd: V2, qdd: V2) -> V2 {
        let d5 = |f: &dyn Fn(f64) -> f64, h: f64| {
            (-f(2.0 * h) + 8.0 * f(h) - 8.0 * f(-h) + f(-2.0 * h)) / (12.0 * h)
        };
        let ht = 1e-3;
        let at = |t: f64| {
            let qt = [
                q[0] + qd[0] * t + 0.5 * qdd[0] * t * t,
                q[1] + qd[1] * t + 0.5 * qdd[1] * t * t,
            ];
            let qdt = [qd[0] + qdd[0] * t, qd[1] + qdd[1] * t];
            self.momentum(qt, qdt)
        };
        let dp = [d5(&|t| at(t)[0], ht), d5(&|t| at(t)[1], ht)];
        let hq = 1e-3;
        let dl = |i: usize| {
            d5(
                &|x| {
                    let mut qq = q;
                    qq[i] += x;
                    self.lagrangian(qq, qd)
                },
                hq,
            )
        };
        [dp[0] - dl(0), dp[1] - dl(1)]
    }

    fn energy(&self, q: V2, qd: V2) -> f64 {
        self.kinetic(q, qd) + self.potential(q)
    }
}

fn random_state(rng: &mut StdRng) -> (V2, V2, V2) {
    (
        [rng.random_range(-PI..PI), rng.random_range(-PI..PI)],
        [rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)],
        [rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0)],
    )
}

/// Largest `|τ_model − τ_EL|` relative to the size of the terms (`|M||q̈| + |C||q̇| + |G|`).
fn el_mismatch(arm: &ArmParams, rng: &mut StdRng, n: usize) -> f64 {
    let d = dynamics(arm);
    let lag = Lagrange { a: *arm };
    let mut worst = 0.0f64;
    for _ in 0..n {
        let (q, qd, qdd) = random_state(rng);
        let tau = d.torque(&Pose::new(q), qd, qd, qdd);
        let el = lag.torque(q, qd, qdd);
        let m = mass_matrix(&d, q);
        let c = coriolis_matrix(&d, q, qd);
        let g = d.gravity(q[0].cos(), (q[0] + q[1]).cos());
        let scale =
            norm_m(&m) * qdd[0].hypot(qdd[1]) + norm_m(&c) * qd[0].hypot(qd[1]) + g[0].hypot(g[1]);
        let err = (tau[0] - el[0]).hypot(tau[1] - el[1]) / scale;
        worst = worst.max(err);
    }
    worst
}

#[test]
fn inverse_dynamics_match_euler_lagrange() {
    let mut rng = StdRng::seed_from_u64(3);
    let mut worst = el_mismatch(&ArmParams::paper(), &mut rng, 200);
    for _ in 0..30 {
        let arm = perturbed_arm(&mut rng, false);
        worst = worst.max(el_mismatch(&arm, &mut rng, 50));
    }
    println!("worst relative mismatch vs Euler–Lagrange (no payload): {worst:.2e}");
    // The 5-point stencils with h = 1e-3 have truncation ~h⁴|q̇|⁵/30 ≈ 1e-10 and rounding
    // ~ε/h ≈ 1e-13 relative; a wrong coefficient (a factor 2 in C, a sign in G) is O(1).
    assert!(
        worst < 1e-8,
        "inverse dynamics differ from Euler–Lagrange: {worst:e}"
    );
}

#[test]
fn payload_folding_matches_a_point_mass_at_the_tip() {
    let mut rng = StdRng::seed_from_u64(4);
    let mut worst = 0.0f64;
    for i in 0..30 {
        let mut arm = if i == 0 {
            ArmParams::paper()
        } else {
            perturbed_arm(&mut rng, false)
        };
        arm.payload = if i == 0 {
            0.5
        } else {
            rng.random_range(0.05..2.0)
        };
        // The folded arm keeps link 1, carries all the mass on link 2, and no payload.
        let f = arm.with_payload_folded();
        assert_eq!(
            (f.m1, f.s1, f.i1, f.l1, f.l2),
            (arm.m1, arm.s1, arm.i1, arm.l1, arm.l2)
        );
        assert!((f.m2 - (arm.m2 + arm.payload)).abs() < 1e-15 && f.payload == 0.0);
        assert!(f.s2 > arm.s2 && f.s2 < arm.l2, "COM moves toward the tip");
        // `dyn_coeffs` folds the payload; the Lagrangian carries the point mass separately.
        worst = worst.max(el_mismatch(&arm, &mut rng, 50));
        // The energies agree too (not just their derivatives): the folded arm without
        // payload against the raw arm with the point mass, at random states.
        for _ in 0..20 {
            let (q, qd, _) = random_state(&mut rng);
            let e_raw = Lagrange { a: arm }.energy(q, qd);
            let e_fold = Lagrange { a: f }.energy(q, qd);
            assert!(
                (e_raw - e_fold).abs() <= 1e-12 * (1.0 + e_raw.abs()),
                "{e_raw} vs {e_fold}"
            );
        }
    }
    println!("worst relative mismatch vs Euler–Lagrange with a tip payload: {worst:.2e}");
    assert!(
        worst < 1e-8,
        "payload folding differs from a tip point mass: {worst:e}"
    );
}

// ---------------------------------------------------------------------------------------
// Energy conservation of the free arm.
// ---------------------------------------------------------------------------------------

/// Integrate the free plant (τ = d = 0, no friction) with RK4 for `horizon` seconds and
/// return the largest |E(t) − E(0)|, E from the test's own Lagrangian.
fn energy_drift(spec: &PlantSpec, q0: V2, qd0: V2, dt: f64, horizon: f64) -> (f64, f64) {
    let plant = spec.to::<f64>();
    let lag = Lagrange { a: spec.arm };
    let f = |y: [f64; 4], t: f64| -> [f64; 4] {
        let a = plant.accel(
            &plant.dynamics,
            &Pose::new([y[0], y[1]]),
            [y[2], y[3]],
            [0.0; 2],
            plant.disturbance(t),
        );
        [y[2], y[3], a[0], a[1]]
    };
    let mut y = [q0[0], q0[1], qd0[0], qd0[1]];
    let e0 = lag.energy(q0, qd0);
    let n = (horizon / dt).round() as u64;
    let mut drift = 0.0f64;
    let ax = |y: [f64; 4], h: f64, k: [f64; 4]| {
        [
            y[0] + h * k[0],
            y[1] + h * k[1],
            y[2] + h * k[2],
            y[3] + h * k[3],
        ]
    };
    for k in 0..n {
        let t = k as f64 * dt;
        let k1 = f(y, t);
        let k2 = f(ax(y, 0.5 * dt, k1), t + 0.5 * dt);
        let k3 = f(ax(y, 0.5 * dt, k2), t + 0.5 * dt);
        let k4 = f(ax(y, dt, k3), t + dt);
        for i in 0..4 {
            y[i] += dt / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        let e = lag.energy([y[0], y[1]], [y[2], y[3]]);
        drift = drift.max((e - e0).abs());
    }
    (drift, e0)
}

#[test]
fn free_arm_conserves_energy_with_fourth_order_drift() {
    let mut rng = StdRng::seed_from_u64(5);
    let mut spec = PlantSpec::paper();
    spec.dist_amp = [0.0; 2];
    assert_eq!((spec.viscous, spec.coulomb), ([0.0; 2], [0.0; 2]));
    let mut ratios = Vec::new();
    for i in 0..3 {
        if i > 0 {
            spec.arm = perturbed_arm(&mut rng, true);
        }
        let q0 = [rng.random_range(-PI..PI), rng.random_range(-PI..PI)];
        let qd0 = [rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)];
        let (d1, e0) = energy_drift(&spec, q0, qd0, 2e-3, 3.0);
        let (d2, _) = energy_drift(&spec, q0, qd0, 1e-3, 3.0);
        let scale = e0.abs().max(spec.arm.m1 * spec.arm.g * spec.arm.l1);
        let ratio = d1 / d2;
        println!(
            "arm {i}: E0 = {e0:.4} J, drift {:.2e} (dt 2e-3) / {:.2e} (dt 1e-3) = {ratio:.2}",
            d1 / scale,
            d2 / scale
        );
        // Small: well below 1e-6 of the energy scale at dt = 1e-3 over 3 s.
        assert!(d2 < 1e-6 * scale, "drift {d2:e} J");
        // RK4 is 4th order: the energy error of a smooth solution scales as dt⁴, so halving
        // dt divides it by 16. [10, 22] admits the higher-order terms at dt = 2e-3 and the
        // noise of taking a maximum over time, and rejects 2nd (4×) or 3rd (8×) order.
        ratios.push(ratio);
        assert!((10.0..=22.0).contains(&ratio), "drift ratio {ratio}");
    }
}
