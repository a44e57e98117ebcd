//! Kinematics of the two-link arm and the task-space reference (eqs. 1–4, section 4).
//!
//! All in f64 on the host: the reference is the same for every plant of a batch, so it is
//! computed once per half step and shared ([`Reference`]). Joint velocity and acceleration
//! references come from the Jacobian (`q̇_d = J⁻¹ ẋ_d`, `q̈_d = J⁻¹ (ẍ_d − J̇ q̇_d)`), never
//! from finite differences. The task-space error helpers are written over [`Real`] so the
//! f32 path keeps its digits: they evaluate `FK(q_d + e) − FK(q_d)` with the product form
//! of `cos(a + e) − cos a`, never as a difference of two rounded positions.

pub use super::paths::{Motion, PointToPoint, Spline};
use crate::real::Real;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Link lengths the reference is computed with (the controller's nominal geometry), m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    pub l1: f64,
    pub l2: f64,
}

/// End-effector position from joint angles (eq. 1).
pub fn fk(g: &Geometry, q: [f64; 2]) -> [f64; 2] {
    [
        g.l1 * q[0].cos() + g.l2 * (q[0] + q[1]).cos(),
        g.l1 * q[0].sin() + g.l2 * (q[0] + q[1]).sin(),
    ]
}

/// The Jacobian `∂x/∂q`, row-major.
pub fn jacobian(g: &Geometry, q: [f64; 2]) -> [[f64; 2]; 2] {
    let (s1, c1) = q[0].sin_cos();
    let (s12, c12) = (q[0] + q[1]).sin_cos();
    [
        [-g.l1 * s1 - g.l2 * s12, -g.l2 * s12],
        [g.l1 * c1 + g.l2 * c12, g.l2 * c12],
    ]
}

/// `J̇(q, q̇) q̇`.
pub fn jdot_qdot(g: &Geometry, q: [f64; 2], qd: [f64; 2]) -> [f64; 2] {
    let (s1, c1) = q[0].sin_cos();
    let (s12, c12) = (q[0] + q[1]).sin_cos();
    let w1 = qd[0] * qd[0];
    let w12 = (qd[0] + qd[1]) * (qd[0] + qd[1]);
    [
        -g.l1 * c1 * w1 - g.l2 * c12 * w12,
        -g.l1 * s1 * w1 - g.l2 * s12 * w12,
    ]
}

/// Why a reference cannot be followed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    #[error("reference leaves the workspace at t = {t:.6} s (point ({x:.4}, {y:.4}) m, reach {reach_min:.4}..{reach_max:.4} m)")]
    OutOfReach {
        t: f64,
        x: f64,
        y: f64,
        reach_min: f64,
        reach_max: f64,
    },
    #[error(
        "reference reaches a singularity at t = {t:.6} s (point ({x:.4}, {y:.4}) m, |sin q2| = {sin_q2:.2e} < {threshold})"
    )]
    Singular {
        t: f64,
        sin_q2: f64,
        threshold: f64,
        /// The end-effector point there, m.
        x: f64,
        y: f64,
    },
}

/// Inverse kinematics as the paper writes it (eqs. 3–4, elbow branch `q2 > 0`).
/// `None` when the point is out of reach.
pub fn ik(g: &Geometry, p: [f64; 2]) -> Option<[f64; 2]> {
    let (x, y) = (p[0], p[1]);
    let r2 = x * x + y * y;
    let c2 = (r2 - g.l1 * g.l1 - g.l2 * g.l2) / (2.0 * g.l1 * g.l2);
    if !(-1.0..=1.0).contains(&c2) || r2 == 0.0 {
        return None;
    }
    let q2 = c2.acos();
    let p1 = if x > 0.0 {
        (y / x).atan()
    } else if x < 0.0 {
        PI + (y / x).atan()
    } else {
        y.signum() * PI / 2.0
    };
    let cp2 = (r2 + g.l1 * g.l1 - g.l2 * g.l2) / (2.0 * g.l1 * r2.sqrt());
    let p2 = cp2.clamp(-1.0, 1.0).acos();
    let q1 = if q2 > 0.0 { p1 - p2 } else { p1 + p2 };
    Some([q1, q2])
}

/// A task-space path `x(t) = cx + ax cos(ωx t + φx)`, `y(t) = cy + ay cos(ωy t + φy)`
/// (section 4: `x = −0.25 cos(πt)`, `y = 0.2 − 0.2 cos(πt/2)`, in metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CosinePath {
    pub cx: f64,
    pub ax: f64,
    pub wx: f64,
    pub phx: f64,
    pub cy: f64,
    pub ay: f64,
    pub wy: f64,
    pub phy: f64,
}

impl CosinePath {
    pub fn paper() -> Self {
        CosinePath {
            cx: 0.0,
            ax: -0.25,
            wx: PI,
            phx: 0.0,
            cy: 0.2,
            ay: -0.2,
            wy: PI / 2.0,
            phy: 0.0,
        }
    }

    /// Position, velocity and acceleration at `t`.
    pub fn eval(&self, t: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let (sx, cx) = (self.wx * t + self.phx).sin_cos();
        let (sy, cy) = (self.wy * t + self.phy).sin_cos();
        (
            [self.cx + self.ax * cx, self.cy + self.ay * cy],
            [-self.ax * self.wx * sx, -self.ay * self.wy * sy],
            [
                -self.ax * self.wx * self.wx * cx,
                -self.ay * self.wy * self.wy * cy,
            ],
        )
    }
}

/// What a path gives at one time: a task-space motion (followed through the inverse
/// kinematics) or a joint-space one (used as it is).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    Task(Motion),
    Joint(Motion),
}

/// A path the joint reference can be built from.
pub trait PathEval {
    fn target(&self, t: f64) -> Target;
}

impl PathEval for CosinePath {
    fn target(&self, t: f64) -> Target {
        Target::Task(self.eval(t))
    }
}

/// Every path a study can name (`[reference] kind`).
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// The paper's family (the default).
    Cosine(CosinePath),
    /// Minimum-jerk moves between task-space points, with dwells.
    PointToPoint(PointToPoint),
    /// Task-space `(t, x, y)` waypoints through a clamped cubic spline.
    Waypoints(Spline),
    /// Joint-space `(t, q1, q2)` waypoints through a clamped cubic spline.
    JointWaypoints(Spline),
}

impl PathEval for Trajectory {
    fn target(&self, t: f64) -> Target {
        match self {
            Trajectory::Cosine(p) => Target::Task(p.eval(t)),
            Trajectory::PointToPoint(p) => Target::Task(p.eval(t)),
            Trajectory::Waypoints(s) => Target::Task(s.eval(t)),
            Trajectory::JointWaypoints(s) => Target::Joint(s.eval(t)),
        }
    }
}

impl Trajectory {
    /// The study-file name of the kind.
    pub fn kind(&self) -> &'static str {
        match self {
            Trajectory::Cosine(_) => "cosine",
            Trajectory::PointToPoint(_) => "point-to-point",
            Trajectory::Waypoints(_) => "waypoints",
            Trajectory::JointWaypoints(_) => "joint-waypoints",
        }
    }
}

/// `q_d`, `q̇_d`, `q̈_d` at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefPoint {
    pub q: [f64; 2],
    pub qd: [f64; 2],
    pub qdd: [f64; 2],
}

fn solve2(j: [[f64; 2]; 2], b: [f64; 2]) -> [f64; 2] {
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    [
        (j[1][1] * b[0] - j[0][1] * b[1]) / det,
        (j[0][0] * b[1] - j[1][0] * b[0]) / det,
    ]
}

/// The joint reference at time `t`, or why there is none.
pub fn reference_at<P: PathEval + ?Sized>(
    g: &Geometry,
    path: &P,
    t: f64,
    singular_threshold: f64,
) -> Result<RefPoint, KinematicsError> {
    let (x, xd, xdd) = match path.target(t) {
        Target::Task(m) => m,
        Target::Joint((q, qd, qdd)) => {
            let s2 = q[1].sin().abs();
            if s2 < singular_threshold {
                let p = fk(g, q);
                return Err(KinematicsError::Singular {
                    t,
                    sin_q2: s2,
                    threshold: singular_threshold,
                    x: p[0],
                    y: p[1],
                });
            }
            return Ok(RefPoint { q, qd, qdd });
        }
    };
    let q = ik(g, x).ok_or(KinematicsError::OutOfReach {
        t,
        x: x[0],
        y: x[1],
        reach_min: (g.l1 - g.l2).abs(),
        reach_max: g.l1 + g.l2,
    })?;
    let s2 = q[1].sin().abs();
    if s2 < singular_threshold {
        return Err(KinematicsError::Singular {
            t,
            sin_q2: s2,
            threshold: singular_threshold,
            x: x[0],
            y: x[1],
        });
    }
    let j = jacobian(g, q);
    let qd = solve2(j, xd);
    let jq = jdot_qdot(g, q, qd);
    let qdd = solve2(j, [xdd[0] - jq[0], xdd[1] - jq[1]]);
    Ok(RefPoint { q, qd, qdd })
}

/// The reference sampled at every half step `t_j = j·dt/2`, `j = 0..=2·steps`: exactly the
/// stage times of RK4 (`t_k`, `t_k + dt/2`, `t_k + dt`). Shared by every plant of a batch.
#[derive(Debug, Clone)]
pub struct Reference {
    pub dt: f64,
    pub steps: u64,
    pub points: Vec<RefPoint>,
}

impl Reference {
    pub fn build<P: PathEval + ?Sized>(
        g: &Geometry,
        path: &P,
        dt: f64,
        steps: u64,
        singular_threshold: f64,
    ) -> Result<Self, KinematicsError> {
        let n = 2 * steps as usize + 1;
        let mut points = Vec::with_capacity(n);
        for j in 0..n {
            // Time is an index times the step, never an accumulated sum.
            points.push(reference_at(
                g,
                path,
                j as f64 * 0.5 * dt,
                singular_threshold,
            )?);
        }
        Ok(Reference { dt, steps, points })
    }

    /// Half-step sample `j` in the simulation scalar (no control period: its `qd_diff` is
    /// `q̇_d`).
    #[inline]
    pub fn sample<T: Real>(&self, j: usize) -> RefSample<T> {
        RefSample::from_point(&self.points[j])
    }

    /// Half-step sample `j` for a digital controller every `every` steps (`Mode::code`; 0:
    /// continuous, as [`Self::sample`]): with the reference's backward difference over the
    /// control period `T = every·dt`, in f64, where the table reaches `T` back.
    #[inline]
    pub fn sample_every<T: Real>(&self, j: usize, every: u32) -> RefSample<T> {
        let back = 2 * every as usize;
        let prev =
            (every > 0 && j >= back).then(|| (&self.points[j - back], every as f64 * self.dt));
        RefSample::with_prev(&self.points[j], prev)
    }

    /// Samples `0..n` as [`Self::sample_every`] gives them (the backends' tables).
    pub fn table<T: Real>(&self, n: usize, every: u32) -> Vec<RefSample<T>> {
        (0..n).map(|j| self.sample_every(j, every)).collect()
    }
}

/// One reference sample in the simulation scalar. Twin: `struct RefSample` in the shader.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefSample<T> {
    pub q: [T; 2],
    pub qd: [T; 2],
    pub qdd: [T; 2],
    /// `[sin a1, cos a1, sin a12, cos a12]` of the reference's absolute link angles
    /// `a1 = q_d1`, `a12 = q_d1 + q_d2`, computed in f64 on the host (for [`task_error`]).
    pub trig: [T; 4],
    /// `q_d − q`: the part of the f64 reference angle below the precision of `T`, rounded to
    /// `T` (0 in f64), so `q + q_lo` carries q_d to ~2⁻⁴⁸ relative. For the encoder's
    /// remainder (`sim::digital::encoder_remainder`).
    pub q_lo: [T; 2],
    /// `(q_d(t) − q_d(t − T))/T`, the reference's backward difference over the digital
    /// controller's period `T`, in f64 (the differenced velocity adds it to the difference of
    /// the measured deviations, `sim::digital::measure`); `q̇_d` where there is no sample `T`
    /// back (the first tick, which uses the true velocity) and in continuous mode.
    pub qd_diff: [T; 2],
}

impl<T: Real> RefSample<T> {
    /// The sample of `p` without a control period (`qd_diff = q̇_d`).
    pub fn from_point(p: &RefPoint) -> Self {
        Self::with_prev(p, None)
    }

    /// The sample of `p`; `prev`: the reference one control period `T` earlier and `T`, s.
    pub fn with_prev(p: &RefPoint, prev: Option<(&RefPoint, f64)>) -> Self {
        let c = |x: [f64; 2]| [T::c(x[0]), T::c(x[1])];
        let a12 = p.q[0] + p.q[1];
        let lo = |x: f64| x - T::c(x).lane(0);
        let qd_diff = match prev {
            Some((b, t)) => [(p.q[0] - b.q[0]) / t, (p.q[1] - b.q[1]) / t],
            None => p.qd,
        };
        RefSample {
            q: c(p.q),
            qd: c(p.qd),
            qdd: c(p.qdd),
            trig: [p.q[0].sin(), p.q[0].cos(), a12.sin(), a12.cos()].map(T::c),
            q_lo: c(p.q.map(lo)),
            qd_diff: c(qd_diff),
        }
    }
}

/// Task-space position and velocity error `FK(q_d + e) − FK(q_d)` and `J(q) q̇ − J(q_d) q̇_d`,
/// written with `cos(a+e) − cos a = −2 sin(a + e/2) sin(e/2)` (and the sine twin) so the
/// error keeps its relative precision in f32. The trigonometric functions of the reference
/// angles `a` come with the sample; those of `a + e/2` follow from `sin_cos(e/2)` by the sum
/// formulas: two `sin_cos` per call. Returns `([Δx, Δy], [Δẋ, Δẏ])`. `dl` is the real
/// robot's link lengths minus the model's `l1`, `l2`: the true tip is the real lengths'
/// at `q`, the reference the model's at `q_d`.
/// Twin: `task_error` in the shader.
#[inline(always)]
pub fn task_error<T: Real>(
    l1: T,
    l2: T,
    dl: [T; 2],
    r: &RefSample<T>,
    e: [T; 2],
    ed: [T; 2],
) -> ([T; 2], [T; 2]) {
    let half = T::c(0.5);
    let two = T::c(2.0);
    let [sr1, cr1, sr12, cr12] = r.trig;
    let e1 = e[0];
    let e12 = e[0] + e[1];
    // Half-angle pieces, and the mid angles m = a + e/2.
    let (h1, ch1) = (half * e1).sin_cos_small();
    let (h12, ch12) = (half * e12).sin_cos_small();
    let sm1 = sr1.mul_add(ch1, cr1 * h1);
    let cm1 = cr1.mul_add(ch1, -(sr1 * h1));
    let sm12 = sr12.mul_add(ch12, cr12 * h12);
    let cm12 = cr12.mul_add(ch12, -(sr12 * h12));
    // cos(a+e) − cos a and sin(a+e) − sin a.
    let dc1 = -two * sm1 * h1;
    let ds1 = two * cm1 * h1;
    let dc12 = -two * sm12 * h12;
    let ds12 = two * cm12 * h12;
    let dx = l1.mul_add(dc1, l2 * dc12);
    let dy = l1.mul_add(ds1, l2 * ds12);
    // Velocities: w = q̇ of each angle, wd = q̇_d.
    let wd1 = r.qd[0];
    let wd12 = r.qd[0] + r.qd[1];
    let we1 = ed[0];
    let we12 = ed[0] + ed[1];
    let sa1 = sr1 + ds1;
    let ca1 = cr1 + dc1;
    let sa12 = sr12 + ds12;
    let ca12 = cr12 + dc12;
    // sin(q) q̇ − sin(q_d) q̇_d = sin(q) ė + (sin q − sin q_d) q̇_d, and the cosine twin.
    let dvx = -l1.mul_add(
        sa1.mul_add(we1, ds1 * wd1),
        l2 * sa12.mul_add(we12, ds12 * wd12),
    );
    let dvy = l1.mul_add(
        ca1.mul_add(we1, dc1 * wd1),
        l2 * ca12.mul_add(we12, dc12 * wd12),
    );
    // The real robot's lengths l + δl: the true tip's extra offset δl·(cos q, sin q) and its
    // rate (exactly 0 when δl = 0, so the model's robot is unchanged bit for bit). Always
    // added: a test of δl per call measured slower than the eight operations it saves.
    let (w1, w12) = (wd1 + we1, wd12 + we12);
    let xl = dl[0].mul_add(ca1, dl[1] * ca12);
    let yl = dl[0].mul_add(sa1, dl[1] * sa12);
    let vxl = -dl[0].mul_add(sa1 * w1, dl[1] * (sa12 * w12));
    let vyl = dl[0].mul_add(ca1 * w1, dl[1] * (ca12 * w12));
    ([dx + xl, dy + yl], [dvx + vxl, dvy + vyl])
}
