//! Kinematics contract (README.md, Model, eqs. 1–4): FK/IK round trip on the paper path, the
//! Jacobian and `J̇ q̇` against finite differences of FK, the joint reference against finite
//! differences of `q_d(t)`, its errors (leaving the workspace, reaching a singularity) and the
//! f32-safe task-space error.

use afsmc::model::kinematics::{
    fk, ik, jacobian, jdot_qdot, reference_at, task_error, CosinePath, Geometry, KinematicsError,
    RefPoint, RefSample, Reference,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;

const GEO: Geometry = Geometry { l1: 0.25, l2: 0.25 };

fn d5(f: &dyn Fn(f64) -> [f64; 2], x: f64, h: f64) -> [f64; 2] {
    let (a, b, c, d) = (f(x - 2.0 * h), f(x - h), f(x + h), f(x + 2.0 * h));
    [0, 1].map(|i| (a[i] - 8.0 * b[i] + 8.0 * c[i] - d[i]) / (12.0 * h))
}

#[test]
fn fk_of_ik_is_the_paper_path() {
    let path = CosinePath::paper();
    let mut worst = 0.0f64;
    for k in 0..=10_000 {
        let t = k as f64 * 1e-3;
        let (x, _, _) = path.eval(t);
        let q = ik(&GEO, x).expect("the paper path stays in reach");
        assert!(q[1] > 0.0, "elbow branch q2 > 0 at t = {t}");
        let y = fk(&GEO, q);
        worst = worst.max((y[0] - x[0]).hypot(y[1] - x[1]));
    }
    println!("worst |FK(IK(x)) − x| on the paper path: {worst:.2e} m");
    // acos loses digits in q2 where sin q2 is small, but FK maps that error back through
    // J ~ l sin q2: the round trip stays at a few ulps of the 0.5 m reach.
    assert!(worst < 1e-14, "round trip error {worst:e} m");
}

#[test]
fn q_d_starts_folded_at_two_thirds_pi() {
    let r = reference_at(&GEO, &CosinePath::paper(), 0.0, 0.05).unwrap();
    let e = 2.0 * PI / 3.0;
    assert!(
        (r.q[0] - e).abs() < 1e-14 && (r.q[1] - e).abs() < 1e-14,
        "{:?}",
        r.q
    );
    assert!(
        r.qd[0].abs() < 1e-14 && r.qd[1].abs() < 1e-14,
        "q̇_d(0) = {:?}",
        r.qd
    );
}

#[test]
fn jacobian_and_jdot_match_finite_differences_of_fk() {
    let mut rng = StdRng::seed_from_u64(11);
    let mut worst_j = 0.0f64;
    let mut worst_jd = 0.0f64;
    for _ in 0..1000 {
        let q = [rng.random_range(-PI..PI), rng.random_range(-PI..PI)];
        let qd = [rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)];
        let j = jacobian(&GEO, q);
        for c in 0..2 {
            let col = d5(
                &|x| {
                    let mut qq = q;
                    qq[c] += x;
                    fk(&GEO, qq)
                },
                0.0,
                1e-3,
            );
            for r in 0..2 {
                worst_j = worst_j.max((j[r][c] - col[r]).abs());
            }
        }
        // J̇ q̇ = d/dt [J(q + q̇ t) q̇] at t = 0.
        let jq = |t: f64| {
            let jj = jacobian(&GEO, [q[0] + qd[0] * t, q[1] + qd[1] * t]);
            [
                jj[0][0] * qd[0] + jj[0][1] * qd[1],
                jj[1][0] * qd[0] + jj[1][1] * qd[1],
            ]
        };
        let fd = d5(&jq, 0.0, 1e-4);
        let an = jdot_qdot(&GEO, q, qd);
        worst_jd = worst_jd.max((fd[0] - an[0]).hypot(fd[1] - an[1]) / (1.0 + an[0].hypot(an[1])));
    }
    println!("worst |J − FD| = {worst_j:.2e} m/rad, worst |J̇q̇ − FD| (rel) = {worst_jd:.2e}");
    // 5-point stencil, h = 1e-3 on FK (|FK⁽⁵⁾| ≤ 0.5 m): truncation ~h⁴/30·0.5 ≈ 2e-14,
    // rounding ~ε·0.5/h ≈ 1e-13. For J̇q̇ (h = 1e-4, |q̇| ≤ 7): ~h⁴|q̇|⁶·0.5/30 ≈ 2e-16 and
    // rounding ε·3/h ≈ 1e-11.
    assert!(worst_j < 1e-11, "Jacobian {worst_j:e}");
    assert!(worst_jd < 1e-9, "J̇ q̇ {worst_jd:e}");
}

#[test]
fn joint_reference_matches_finite_differences_of_q_d() {
    let path = CosinePath::paper();
    let q_at = |t: f64| reference_at(&GEO, &path, t, 0.05).unwrap().q;
    let qd_at = |t: f64| reference_at(&GEO, &path, t, 0.05).unwrap().qd;
    let (mut worst_v, mut worst_a, mut worst_jx) = (0.0f64, 0.0f64, 0.0f64);
    let mut peak_v = 0.0f64;
    for k in 0..=2000 {
        // The stencil reaches t − 2h, so start just after 0.
        let t = 1e-3 + k as f64 * 5e-3;
        let r = reference_at(&GEO, &path, t, 0.05).unwrap();
        let v = d5(&q_at, t, 1e-4);
        let a = d5(&qd_at, t, 1e-4);
        let sv = 1.0 + r.qd[0].hypot(r.qd[1]);
        let sa = 1.0 + r.qdd[0].hypot(r.qdd[1]);
        peak_v = peak_v.max(r.qd[0].abs().max(r.qd[1].abs()));
        worst_v = worst_v.max((v[0] - r.qd[0]).hypot(v[1] - r.qd[1]) / sv);
        worst_a = worst_a.max((a[0] - r.qdd[0]).hypot(a[1] - r.qdd[1]) / sa);
        // J q̇_d = ẋ_d.
        let (_, xd, _) = path.eval(t);
        let j = jacobian(&GEO, r.q);
        let jx = [
            j[0][0] * r.qd[0] + j[0][1] * r.qd[1],
            j[1][0] * r.qd[0] + j[1][1] * r.qd[1],
        ];
        worst_jx = worst_jx.max((jx[0] - xd[0]).hypot(jx[1] - xd[1]));
    }
    println!(
        "peak |q̇_d| {peak_v:.2} rad/s; worst rel |q̇_d − FD| {worst_v:.2e}, |q̈_d − FD| \
         {worst_a:.2e}; |J q̇_d − ẋ_d| {worst_jx:.2e} m/s"
    );
    // 5-point stencil with h = 1e-4 s: q_d varies on a time scale of ~0.05 s near the
    // folded pose (t ≈ 0.5), so truncation ~(h/0.05)⁴ ≈ 2e-11 relative; rounding
    // ~ε·|q_d|/h ≈ 1e-11 (and IK's acos amplifies it by 1/sin q2 ≈ 4).
    assert!(worst_v < 1e-7, "q̇_d {worst_v:e}");
    assert!(worst_a < 1e-7, "q̈_d {worst_a:e}");
    assert!(worst_jx < 1e-13, "J q̇_d − ẋ_d {worst_jx:e}");
}

/// The paper path scaled about the base: it leaves the 0.5 m reach.
fn scaled_path(f: f64) -> CosinePath {
    let p = CosinePath::paper();
    CosinePath {
        ax: p.ax * f,
        cy: p.cy * f,
        ay: p.ay * f,
        ..p
    }
}

#[test]
fn leaving_the_workspace_is_an_error_with_its_time() {
    let path = scaled_path(1.8);
    let dt = 1e-3;
    let steps = 10_000;
    // The first half step at which the point is beyond l1 + l2, found here from the path.
    let first = (0..=2 * steps)
        .map(|j| j as f64 * 0.5 * dt)
        .find(|&t| {
            let (x, _, _) = path.eval(t);
            x[0].hypot(x[1]) > GEO.l1 + GEO.l2
        })
        .expect("the scaled path leaves the reach");
    assert!(
        first > 0.1,
        "exit at t = {first}: not a trivial t = 0 failure"
    );
    let err = Reference::build(&GEO, &path, dt, steps, 0.05).unwrap_err();
    match &err {
        KinematicsError::OutOfReach {
            t, x, y, reach_max, ..
        } => {
            assert_eq!(*t, first, "error time");
            assert!(x.hypot(*y) > *reach_max);
            assert_eq!(*reach_max, 0.5);
        }
        e => panic!("expected OutOfReach, got {e:?}"),
    }
    let msg = err.to_string();
    assert!(msg.contains(&format!("t = {first:.6} s")), "{msg}");
    println!("{msg}");
}

#[test]
fn a_threshold_above_the_folded_pose_is_a_singularity_error_with_its_time() {
    let path = CosinePath::paper();
    // The folded pose of the paper path: min |sin q2| over the first period.
    let (mut smin, mut tmin) = (f64::INFINITY, 0.0);
    for k in 0..=4000 {
        let t = k as f64 * 1e-3;
        let s = reference_at(&GEO, &path, t, 0.0).unwrap().q[1].sin().abs();
        if s < smin {
            (smin, tmin) = (s, t);
        }
    }
    println!("paper path: min |sin q2| = {smin:.4} at t = {tmin:.3} s");
    assert!((0.2..0.26).contains(&smin), "min |sin q2| {smin}");
    assert!((0.4..0.6).contains(&tmin), "folded pose at t = {tmin}");
    // The paper threshold (0.05) builds; 0.25 does not, and the error says when.
    let dt = 1e-3;
    Reference::build(&GEO, &path, dt, 10_000, 0.05).expect("paper threshold");
    let thr = 0.25;
    let first = (0..=20_000)
        .map(|j| j as f64 * 0.5 * dt)
        .find(|&t| reference_at(&GEO, &path, t, 0.0).unwrap().q[1].sin().abs() < thr)
        .unwrap();
    match Reference::build(&GEO, &path, dt, 10_000, thr).unwrap_err() {
        e @ KinematicsError::Singular { .. } => {
            let KinematicsError::Singular {
                t,
                sin_q2,
                threshold,
                ..
            } = e
            else {
                unreachable!()
            };
            assert_eq!(t, first);
            assert!(t > 0.3 && t < tmin, "singular at t = {t}");
            assert!(sin_q2 < thr && threshold == thr);
            assert!(e.to_string().contains(&format!("t = {first:.6} s")), "{e}");
        }
        e => panic!("expected Singular, got {e:?}"),
    }
}

/// `FK(q_d + e) − FK(q_d)` and `J(q) q̇ − J(q_d) q̇_d` in plain f64.
fn naive_task_error(r: &RefPoint, e: [f64; 2], ed: [f64; 2]) -> ([f64; 2], [f64; 2]) {
    let q = [r.q[0] + e[0], r.q[1] + e[1]];
    let qd = [r.qd[0] + ed[0], r.qd[1] + ed[1]];
    let a = fk(&GEO, q);
    let b = fk(&GEO, r.q);
    let jv = |q: [f64; 2], v: [f64; 2]| {
        let j = jacobian(&GEO, q);
        [
            j[0][0] * v[0] + j[0][1] * v[1],
            j[1][0] * v[0] + j[1][1] * v[1],
        ]
    };
    let va = jv(q, qd);
    let vb = jv(r.q, r.qd);
    ([a[0] - b[0], a[1] - b[1]], [va[0] - vb[0], va[1] - vb[1]])
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

// The link lengths of the real robot could not be perturbed: the task error of a robot whose
// links are longer than the model's is its true tip against the reference path.
#[test]
fn task_error_of_a_real_robot_with_other_link_lengths_is_its_true_tip_against_the_reference() {
    let path = CosinePath::paper();
    let mut rng = StdRng::seed_from_u64(21);
    let real = Geometry {
        l1: 0.25 * 1.03,
        l2: 0.25 * 0.98,
    };
    let dl = [real.l1 - GEO.l1, real.l2 - GEO.l2];
    let mut worst: f64 = 0.0;
    for _ in 0..500 {
        let t = rng.random_range(0.0..10.0);
        let r = reference_at(&GEO, &path, t, 0.05).unwrap();
        let e = [rng.random_range(-0.01..0.01), rng.random_range(-0.01..0.01)];
        let ed = [rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1)];
        let q = [r.q[0] + e[0], r.q[1] + e[1]];
        let qd = [r.qd[0] + ed[0], r.qd[1] + ed[1]];
        // Brute force: the real FK and Jacobian at q against the model's at q_d.
        let a = fk(&real, q);
        let b = fk(&GEO, r.q);
        let ja = jacobian(&real, q);
        let jb = jacobian(&GEO, r.q);
        let p = [a[0] - b[0], a[1] - b[1]];
        let v = [
            ja[0][0] * qd[0] + ja[0][1] * qd[1] - (jb[0][0] * r.qd[0] + jb[0][1] * r.qd[1]),
            ja[1][0] * qd[0] + ja[1][1] * qd[1] - (jb[1][0] * r.qd[0] + jb[1][1] * r.qd[1]),
        ];
        let (p64, v64) = task_error(0.25, 0.25, dl, &RefSample::<f64>::from_point(&r), e, ed);
        worst = worst.max(dist(p64, p)).max(dist(v64, v));
        // A length error moves the tip by about |δl| even at e = 0.
        let (p0, _) = task_error(
            0.25,
            0.25,
            dl,
            &RefSample::<f64>::from_point(&r),
            [0.0; 2],
            [0.0; 2],
        );
        let n0 = p0[0].hypot(p0[1]);
        assert!(n0 > 1e-3 && n0 < 0.0075 + 0.005 + 1e-9, "{n0}");
    }
    // Rounding of the brute force's own difference of ~0.5 m terms.
    assert!(worst < 1e-14, "{worst:e}");
}

#[test]
fn task_error_matches_fk_difference_in_f32_and_f64() {
    let path = CosinePath::paper();
    let mut rng = StdRng::seed_from_u64(12);
    // f64 tolerances: the reference `FK(q_d + e) − FK(q_d)` itself cancels ~ε·0.5 m, i.e.
    // ~1e-9 relative of a 1e-6 rad error's ~1e-7 m (measured 4e-9: the tolerance 1e-8 is that
    // floor); at larger errors the floor drops and task_error (product form) tracks it.
    for (mag, tol64, tol32) in [(1e-6, 1e-8, 5e-6), (1e-4, 1e-10, 5e-6), (0.3, 1e-13, 5e-6)] {
        let (mut w64, mut w32, mut wnaive32) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..500 {
            let t = rng.random_range(0.0..10.0);
            let r = reference_at(&GEO, &path, t, 0.05).unwrap();
            let e = [rng.random_range(-mag..mag), rng.random_range(-mag..mag)];
            let ed = [rng.random_range(-mag..mag), rng.random_range(-mag..mag)].map(|x| 10.0 * x);
            let (p, v) = naive_task_error(&r, e, ed);
            // Velocity error `J(q) ė + (J(q) − J(q_d)) q̇_d`: its two terms can cancel, so it
            // is judged against their size (|J|, |∂J/∂q| ≤ 0.5 m) rather than its own.
            let np = p[0].hypot(p[1]);
            let nv = v[0].hypot(v[1])
                + 0.5 * (ed[0].abs() + ed[1].abs())
                + 0.5 * (e[0].abs() + e[1].abs()) * (r.qd[0].abs() + r.qd[1].abs());
            // f64: the reference difference itself has rounding ~ε·0.5 m absolute, ~ε·|J q̇|.
            let (p64, v64) = task_error(
                0.25,
                0.25,
                [0.0; 2],
                &RefSample::<f64>::from_point(&r),
                e,
                ed,
            );
            let fp = 4.0 * f64::EPSILON * 0.5;
            let fv = 4.0 * f64::EPSILON * (1.0 + r.qd[0].abs() + r.qd[1].abs());
            let er64 = (dist(p64, p) / (np + fp / tol64)).max(dist(v64, v) / (nv + fv / tol64));
            w64 = w64.max(er64);
            // f32: q_d rounded to f32 moves the point where J is evaluated by ~1e-7 rad;
            // the error keeps ~6 digits of its own size, not of q ≈ 2 rad (measured ≤ 8e-7
            // at every size; 5e-6 is a few f32 ulps of each of the ~10 operations).
            let r32 = RefSample::<f32>::from_point(&r);
            let e32 = e.map(|x| x as f32);
            let ed32 = ed.map(|x| x as f32);
            let (p32, v32) = task_error(0.25f32, 0.25f32, [0.0; 2], &r32, e32, ed32);
            let up = |x: [f32; 2]| x.map(|y| y as f64);
            let er32 = (dist(up(p32), p) / np).max(dist(up(v32), v) / nv);
            w32 = w32.max(er32);
            // What the product form buys: FK(q+e) − FK(q) evaluated naively in f32.
            let f32fk = |q: [f32; 2]| {
                [
                    0.25 * q[0].cos() + 0.25 * (q[0] + q[1]).cos(),
                    0.25 * q[0].sin() + 0.25 * (q[0] + q[1]).sin(),
                ]
            };
            let a = f32fk([r32.q[0] + e32[0], r32.q[1] + e32[1]]);
            let b = f32fk(r32.q);
            let naive = [(a[0] - b[0]) as f64, (a[1] - b[1]) as f64];
            wnaive32 = wnaive32.max(dist(naive, p) / np);
        }
        println!(
            "|e| ≤ {mag:e}: task_error rel err f64 {w64:.2e}, f32 {w32:.2e} (naive f32 FK \
             difference {wnaive32:.2e})"
        );
        assert!(w64 <= tol64, "f64 task_error at |e| ≤ {mag}: {w64:e}");
        assert!(w32 <= tol32, "f32 task_error at |e| ≤ {mag}: {w32:e}");
        if mag <= 1e-4 {
            // The naive f32 difference loses most digits at the error sizes the metrics see.
            assert!(wnaive32 > 100.0 * w32, "naive {wnaive32:e} vs {w32:e}");
        }
    }
}
