//! The robot: a two-link arm in a vertical plane (README.md, Model, eq. 5 and eq. 31).
//!
//! `M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) = τ + d(t)`. Physical parameters ([`ArmParams`], f64,
//! SI units) are folded on the host into five dynamic coefficients ([`Dyn`]) so that the
//! generic code (f64, f32, SIMD lanes, and the WGSL twin in `shaders/afsmc.wgsl`) evaluates
//! the same few products:
//!
//! ```text
//! M11 = p1 + 2 p3 cos q2,  M12 = p2 + p3 cos q2,  M22 = p2,   h = p3 sin q2
//! C   = [[-h q̇2, -h (q̇1 + q̇2)], [h q̇1, 0]]      (Christoffel factorization: Ṁ − 2C skew)
//! G1  = ga cos q1 + gb cos(q1 + q2),  G2 = gb cos(q1 + q2)
//! ```
//!
//! This module knows nothing of controllers. The controller's own model (`M̂`, `Ĉ`, `Ĝ`) is
//! another [`Dyn`] built from the parameters the controller believes.

pub mod digital;
pub mod kinematics;
pub mod loads;
pub mod paths;

use crate::real::Real;
pub use loads::{Loads, ToneSpec, MAX_TONES, NEVER};
use serde::{Deserialize, Serialize};

/// Which gravity vector to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Gravity {
    /// `G1 = (m1 s1 + m2 l1) g cos q1 + m2 s2 g cos(q1+q2)`, `G2 = m2 s2 g cos(q1+q2)`.
    #[default]
    Physical,
    /// The printed eq. 31 (dimensionally inconsistent; kept to show the difference).
    PaperEq31,
}

/// Physical parameters of one arm (SI units). `I1`, `I2` are about each link's centre of mass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmParams {
    /// Link masses, kg.
    pub m1: f64,
    pub m2: f64,
    /// Link lengths, m.
    pub l1: f64,
    pub l2: f64,
    /// Joint-to-centre-of-mass distances, m.
    pub s1: f64,
    pub s2: f64,
    /// Link inertias about the centre of mass, kg·m².
    pub i1: f64,
    pub i2: f64,
    /// Gravitational acceleration, m/s².
    pub g: f64,
    /// Point payload at the tip of link 2, kg.
    pub payload: f64,
    pub gravity: Gravity,
}

impl ArmParams {
    /// Table 2 of the paper.
    pub fn paper() -> Self {
        ArmParams {
            m1: 0.8,
            m2: 0.8,
            l1: 0.25,
            l2: 0.25,
            s1: 0.125,
            s2: 0.125,
            i1: 0.05,
            i2: 0.05,
            g: 9.8,
            payload: 0.0,
            gravity: Gravity::Physical,
        }
    }

    /// Link 2 with the tip payload folded in (parallel-axis theorem): the same arm with a
    /// heavier second link whose centre of mass moves toward the tip.
    pub fn with_payload_folded(&self) -> ArmParams {
        if self.payload == 0.0 {
            return *self;
        }
        let (m2, mp) = (self.m2, self.payload);
        let m = m2 + mp;
        let s = (m2 * self.s2 + mp * self.l2) / m;
        let i = self.i2 + m2 * (self.s2 - s).powi(2) + mp * (self.l2 - s).powi(2);
        ArmParams {
            m2: m,
            s2: s,
            i2: i,
            payload: 0.0,
            ..*self
        }
    }

    /// The five dynamic coefficients (computed in f64, rounded once to `T`).
    pub fn dyn_coeffs(&self) -> DynCoeffs {
        let a = self.with_payload_folded();
        let p1 = a.m1 * a.s1 * a.s1 + a.m2 * (a.l1 * a.l1 + a.s2 * a.s2) + a.i1 + a.i2;
        let p2 = a.m2 * a.s2 * a.s2 + a.i2;
        let p3 = a.m2 * a.l1 * a.s2;
        let (ga, gb) = match a.gravity {
            Gravity::Physical => ((a.m1 * a.s1 + a.m2 * a.l1) * a.g, a.m2 * a.s2 * a.g),
            Gravity::PaperEq31 => (
                (a.m1 * a.s1 * a.s1 + a.m2 * a.l1 * a.l1 + a.m1 * a.l1 * a.s1 - a.m1 * a.l1 * a.l1)
                    * a.g,
                2.0 * a.m2 * a.l1 * a.s2 * a.g,
            ),
        };
        DynCoeffs { p1, p2, p3, ga, gb }
    }

    /// Smallest eigenvalue of `M(q)` over all `q` (it depends on `q2` only), by a fine scan.
    pub fn min_mass_eigenvalue(&self) -> f64 {
        self.dyn_coeffs().mass_eigen_bounds().0
    }

    /// Check that every parameter is physical; the error names the field.
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        let pos = [
            ("m1", self.m1),
            ("m2", self.m2),
            ("l1", self.l1),
            ("l2", self.l2),
            ("s1", self.s1),
            ("s2", self.s2),
            ("I1", self.i1),
            ("I2", self.i2),
        ];
        for (name, v) in pos {
            if !v.is_finite() || v <= 0.0 {
                return Err(format!(
                    "{prefix}.{name}: must be a finite number > 0 (got {v})"
                ));
            }
        }
        if !self.g.is_finite() || self.g < 0.0 {
            return Err(format!(
                "{prefix}.g: must be a finite number ≥ 0 (got {})",
                self.g
            ));
        }
        if !self.payload.is_finite() || self.payload < 0.0 {
            return Err(format!(
                "{prefix}.payload: must be a finite number ≥ 0 (got {})",
                self.payload
            ));
        }
        if self.s1 > self.l1 {
            return Err(format!(
                "{prefix}.s1: centre of mass beyond the link (s1 = {} > l1 = {})",
                self.s1, self.l1
            ));
        }
        if self.s2 > self.l2 {
            return Err(format!(
                "{prefix}.s2: centre of mass beyond the link (s2 = {} > l2 = {})",
                self.s2, self.l2
            ));
        }
        Ok(())
    }
}

/// The dynamic coefficients in f64 (host side).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DynCoeffs {
    pub p1: f64,
    pub p2: f64,
    pub p3: f64,
    pub ga: f64,
    pub gb: f64,
}

impl DynCoeffs {
    pub fn to<T: Real>(&self) -> Dyn<T> {
        Dyn {
            p1: T::c(self.p1),
            p2: T::c(self.p2),
            p3: T::c(self.p3),
            ga: T::c(self.ga),
            gb: T::c(self.gb),
        }
    }

    /// `(κm, κM)` of eq. 6: min and max eigenvalue of `M(q)` over `q2` (scan of 4096 points,
    /// refined by the closed form of a 2×2 symmetric matrix at each point).
    pub fn mass_eigen_bounds(&self) -> (f64, f64) {
        let mut lo = f64::INFINITY;
        let mut hi = 0.0f64;
        let n = 4096;
        for i in 0..=n {
            let q2 = std::f64::consts::TAU * i as f64 / n as f64;
            let (a, b, d) = self.to::<f64>().mass(q2.cos());
            let tr = a + d;
            let disc = ((a - d) * (a - d) + 4.0 * b * b).sqrt();
            lo = lo.min(0.5 * (tr - disc));
            hi = hi.max(0.5 * (tr + disc));
        }
        (lo, hi)
    }
}

/// Dynamic coefficients in the simulation scalar. Twin: `struct Dyn` in `shaders/afsmc.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dyn<T> {
    pub p1: T,
    pub p2: T,
    pub p3: T,
    pub ga: T,
    pub gb: T,
}

/// Trigonometric functions of one configuration, computed once per RK4 stage and shared by
/// the plant and the controller (both see the same `q`).
///
/// Twin: `struct Pose` in `shaders/afsmc.wgsl`.
#[derive(Debug, Clone, Copy)]
pub struct Pose<T> {
    pub c1: T,
    pub c12: T,
    pub c2: T,
    pub s2: T,
}

impl<T: Real> Pose<T> {
    /// Two `sin_cos` (one range reduction each in SIMD); `cos(q1 + q2)` by the sum formula.
    ///
    /// Twin: `fn pose_new` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn new(q: [T; 2]) -> Self {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        Pose {
            c1,
            c12: c1.mul_add(c2, -(s1 * s2)),
            c2,
            s2,
        }
    }
}

impl<T: Real> Dyn<T> {
    /// `(M11, M12, M22)` at `cos q2`.
    ///
    /// Twin: `fn mass` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn mass(&self, c2: T) -> (T, T, T) {
        let m12 = self.p3.mul_add(c2, self.p2);
        ((T::c(2.0) * self.p3).mul_add(c2, self.p1), m12, self.p2)
    }

    /// `C(q, q̇) v` for the Christoffel factorization (README.md, Model).
    ///
    /// Twin: `fn coriolis_times` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn coriolis_times(&self, s2: T, qdot: [T; 2], v: [T; 2]) -> [T; 2] {
        let h = self.p3 * s2;
        [
            (-h * qdot[1]).mul_add(v[0], -(h * (qdot[0] + qdot[1]) * v[1])),
            h * qdot[0] * v[0],
        ]
    }

    /// `G(q)`.
    ///
    /// Twin: `fn gravity` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn gravity(&self, c1: T, c12: T) -> [T; 2] {
        let g2 = self.gb * c12;
        [self.ga.mul_add(c1, g2), g2]
    }

    /// `M(q) a + C(q, q̇) v + G(q)`: the model-based torque (`v = q̇` gives the inverse dynamics).
    ///
    /// Twin: `fn torque` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn torque(&self, pose: &Pose<T>, qdot: [T; 2], v: [T; 2], a: [T; 2]) -> [T; 2] {
        let (m11, m12, m22) = self.mass(pose.c2);
        let cv = self.coriolis_times(pose.s2, qdot, v);
        let g = self.gravity(pose.c1, pose.c12);
        [
            m12.mul_add(a[1], m11 * a[0]) + cv[0] + g[0],
            m22.mul_add(a[1], m12 * a[0]) + cv[1] + g[1],
        ]
    }

    /// `C(q, q̇) q̇ + G(q)`: [`Self::torque`] at zero acceleration (whose `M · 0` terms add
    /// exact zeros), without the four products by zero.
    ///
    /// Twin: `fn bias_torque` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn bias(&self, pose: &Pose<T>, qdot: [T; 2]) -> [T; 2] {
        let cv = self.coriolis_times(pose.s2, qdot, qdot);
        let g = self.gravity(pose.c1, pose.c12);
        [cv[0] + g[0], cv[1] + g[1]]
    }

    /// Solve `M(q) x = b` (2×2, Cramer's rule; `M` is positive definite).
    ///
    /// Twin: `fn solve_mass` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn solve_mass(&self, c2: T, b: [T; 2]) -> [T; 2] {
        let (m11, m12, m22) = self.mass(c2);
        // The inverse's entries first (they depend on q2 only), then two multiply-adds
        // with `b`, the last input to be ready.
        let inv_det = T::c(1.0) / m11.mul_add(m22, -(m12 * m12));
        let (i11, i12, i22) = (m22 * inv_det, m12 * inv_det, m11 * inv_det);
        [
            i11.mul_add(b[0], -(i12 * b[1])),
            i22.mul_add(b[1], -(i12 * b[0])),
        ]
    }
}

/// Everything about one perturbed plant that the simulation reads. `#[repr(C)]` and all
/// fields `T`: for `T = f32` it is the `Plant` struct of the WGSL kernel, field for field.
///
/// Twin: `struct Plant` in `shaders/afsmc.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant<T> {
    pub dynamics: Dyn<T>,
    /// Viscous friction per joint, N·m·s/rad.
    pub viscous: [T; 2],
    /// Coulomb friction level per joint, N·m (smoothed: `fc · v / sqrt(v² + vs²)`).
    pub coulomb: [T; 2],
    /// Coulomb smoothing velocity, rad/s (> 0).
    pub coulomb_vs: T,
    /// Disturbance `a sin(2π (f t + φ))` per joint: amplitude N·m, frequency Hz, phase in cycles.
    pub dist_amp: [T; 2],
    pub dist_freq: [T; 2],
    pub dist_phase: [T; 2],
    /// Initial error `e(0) = q(0) − q_d(0)`, rad, and `ė(0)`, rad/s.
    pub e0: [T; 2],
    pub ed0: [T; 2],
    // --- The digital implementation: actuator and sensor, see `digital` and
    // `sim::digital`. Each 0 is "off" (and then the step is bit-identical to no stage).
    /// Torque saturation per joint, N·m (0: none).
    pub tau_max: [T; 2],
    /// `τ_max (1 − 10⁻⁶)`: |τ| at or above it counts as saturated (the RK4-weighted torque
    /// of a saturated step can round an ulp below τ_max).
    pub sat_level: [T; 2],
    /// Largest change of the held torque per control period, N·m (`r_max · T`; 0: none).
    pub rate_step: [T; 2],
    /// Encoder quantum `2π/counts`, rad (0: exact), and its inverse.
    pub quantum: [T; 2],
    pub inv_quantum: [T; 2],
    /// `Δ − quantum`: the part of the f64 quantum below the precision of `T`, rounded to `T`
    /// (0 in f64), so the encoder's grid `n·Δ` at `n` ~ 10⁷ counts is the f64 one
    /// (`sim::digital::encoder_remainder`).
    pub quantum_lo: [T; 2],
    /// Noise standard deviations on the measured position (rad) and velocity (rad/s).
    pub noise_q: [T; 2],
    pub noise_qd: [T; 2],
    /// The velocity estimate's code (`digital::VelocityEstimate::code`): 0 exact, 1 the
    /// backward difference of measured positions, 2 α-β, 3 Levant, 4 observer.
    pub vel_kind: T,
    /// `1/T`, 1/s (the difference quotient; 0 in continuous mode).
    pub inv_t_ctrl: T,
    /// Low-pass coefficient `α = 1 − exp(−2π f_c T)` (1: no filter).
    pub vel_alpha: T,
    /// The control period `T`, s (the trackers' prediction; 0 in continuous mode).
    pub t_ctrl: T,
    /// The tracker's correction gains on position and velocity
    /// (`digital::DigitalSpec::tracker_gains`; 0 for the other estimates).
    pub est_ge: T,
    pub est_gv: T,
    /// Computation delay in control periods (an integer, 0..=`digital::MAX_DELAY`).
    pub delay: T,
    /// The noise key's 16-bit halves `[lo, hi]` (exact in f32).
    pub noise_key: [T; 2],
    // ---- Loads (`loads.rs`); twin: the same block in `struct Plant` of the shader.
    /// Constant torque per joint, N·m.
    pub bias: [T; 2],
    /// Torque per joint from `step_time` on, N·m.
    pub step_load: [T; 2],
    pub step_time: T,
    /// Dynamic coefficients while the payload is carried (`pick_time ≤ t ≤ drop_time`).
    pub carry: Dyn<T>,
    pub pick_time: T,
    pub drop_time: T,
    /// Number of tones of the multi-tone load (an integer; 0: none).
    pub tone_count: T,
    /// RMS of the multi-tone load per joint, N·m.
    pub tone_rms: [T; 2],
    /// Tone frequencies, Hz, and unit amplitudes (`Σ a² / 2 = 1`).
    pub tone_freq: [T; MAX_TONES],
    pub tone_shape: [T; MAX_TONES],
    /// Phase of each tone per joint, cycles.
    pub tone_phase: [[T; MAX_TONES]; 2],
    // ---- The real robot's link lengths against the model's.
    /// `l_i − l_i,model`, m: the true tip is the real lengths' (0: the model's robot; set
    /// by [`crate::sim::Batch::plant`], which knows the model).
    pub dl: [T; 2],
}

impl<T: Real> Plant<T> {
    /// Friction torque `F(q̇)`.
    ///
    /// Twin: `fn friction` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn friction(&self, qdot: [T; 2]) -> [T; 2] {
        // Without Coulomb friction in any lane its term is ±0 with the sign of q̇, and
        // `fv q̇ + (±0)` is `fv q̇` to the bit: skipped (a square root and a
        // division per joint and stage, in every pack of a study that does not sample it).
        let z = T::c(0.0);
        if !T::any(T::or(
            self.coulomb[0].abs().gt(z),
            self.coulomb[1].abs().gt(z),
        )) {
            return [self.viscous[0] * qdot[0], self.viscous[1] * qdot[1]];
        }
        let vs2 = self.coulomb_vs * self.coulomb_vs;
        crate::per_joint!(|i| {
            let c = self.coulomb[i] * qdot[i] / qdot[i].mul_add(qdot[i], vs2).sqrt();
            self.viscous[i].mul_add(qdot[i], c)
        })
    }

    /// The disturbance `d(t)`; the phase is reduced with `fract` before the `2π` so f32 and
    /// f64 agree at large `t`.
    ///
    /// Twin: `fn disturbance` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn disturbance(&self, t: T) -> [T; 2] {
        crate::per_joint!(|i| self.dist_amp[i]
            * self.dist_freq[i]
                .mul_add(t, self.dist_phase[i])
                .fract()
                .sin_turns())
    }

    /// Joint acceleration `q̈ = M⁻¹ (τ + d − C q̇ − G − F)`, `d` = [`Self::disturbance`] at
    /// the time of the evaluation, `dn` the dynamics of the step ([`Self::dynamics_at`] its
    /// start: the payload switch). Passed in rather than read from a switched copy of the
    /// plant: that copy (the whole `Plant`, 7.7 kB for an f32x16 pack) was built every step.
    ///
    /// Twin: `fn accel` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn accel(
        &self,
        dn: &Dyn<T>,
        pose: &Pose<T>,
        qdot: [T; 2],
        tau: [T; 2],
        d: [T; 2],
    ) -> [T; 2] {
        let bias = dn.bias(pose, qdot);
        let f = self.friction(qdot);
        dn.solve_mass(
            pose.c2,
            // The torque is the last to be ready: added last.
            [
                tau[0] + ((d[0] - bias[0]) - f[0]),
                tau[1] + ((d[1] - bias[1]) - f[1]),
            ],
        )
    }
}

/// Host-side description of one plant (f64, physical units): what a study samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlantSpec {
    pub arm: ArmParams,
    pub viscous: [f64; 2],
    pub coulomb: [f64; 2],
    pub coulomb_vs: f64,
    pub dist_amp: [f64; 2],
    pub dist_freq: [f64; 2],
    pub dist_phase: [f64; 2],
    pub e0: [f64; 2],
    pub ed0: [f64; 2],
    // --- The digital implementation.
    pub digital: digital::DigitalSpec,
    /// Bias, step load, carried payload, multi-tone load.
    pub loads: Loads,
}

impl PlantSpec {
    /// The paper's plant: Table 2, no friction, `d1 = sin(πt)`, `d2 = sin(2πt)`.
    pub fn paper() -> Self {
        PlantSpec {
            arm: ArmParams::paper(),
            viscous: [0.0; 2],
            coulomb: [0.0; 2],
            coulomb_vs: 0.01,
            dist_amp: [1.0, 1.0],
            dist_freq: [0.5, 1.0],
            dist_phase: [0.0, 0.0],
            e0: [0.0; 2],
            ed0: [0.0; 2],
            digital: digital::DigitalSpec::default(),
            loads: Loads::none(),
        }
    }

    /// The arm while the payload is carried.
    pub fn carrying(&self) -> ArmParams {
        ArmParams {
            payload: self.arm.payload + self.loads.carried,
            ..self.arm
        }
    }

    /// The plant in `T` for a continuous-mode run (no control period: the sampled-only
    /// effects have nothing to act on). Backends use [`Self::to_at`] through `Batch::plant`.
    pub fn to<T: Real>(&self) -> Plant<T> {
        self.to_at(0.0)
    }

    /// The plant in `T` with the digital controller's period `t_ctrl`, s (0 = continuous):
    /// the per-period quantities are computed here, in f64, and rounded once.
    pub fn to_at<T: Real>(&self, t_ctrl: f64) -> Plant<T> {
        let c2 = |x: [f64; 2]| [T::c(x[0]), T::c(x[1])];
        let dg = &self.digital;
        let per_joint = |f: &dyn Fn(usize) -> f64| [T::c(f(0)), T::c(f(1))];
        let quantum = |i: usize| {
            if dg.counts[i] > 0.0 {
                std::f64::consts::TAU / dg.counts[i]
            } else {
                0.0
            }
        };
        let key = dg.noise_key_halves();
        let gains = dg.tracker_gains(t_ctrl);
        let l = &self.loads;
        let (freq, shape, count) = l.tone_table();
        Plant {
            dynamics: self.arm.dyn_coeffs().to(),
            viscous: c2(self.viscous),
            coulomb: c2(self.coulomb),
            coulomb_vs: T::c(self.coulomb_vs),
            dist_amp: c2(self.dist_amp),
            dist_freq: c2(self.dist_freq),
            dist_phase: c2(self.dist_phase),
            e0: c2(self.e0),
            ed0: c2(self.ed0),
            tau_max: c2(dg.tau_max),
            sat_level: per_joint(&|i| dg.tau_max[i] * (1.0 - 1e-6)),
            rate_step: per_joint(&|i| dg.rate_max[i] * t_ctrl),
            quantum: per_joint(&quantum),
            inv_quantum: per_joint(&|i| {
                let q = quantum(i);
                if q > 0.0 {
                    1.0 / q
                } else {
                    0.0
                }
            }),
            quantum_lo: per_joint(&|i| quantum(i) - T::c(quantum(i)).lane(0)),
            noise_q: c2(dg.noise_q),
            noise_qd: c2(dg.noise_qd),
            vel_kind: T::c(dg.velocity.code()),
            inv_t_ctrl: T::c(if t_ctrl > 0.0 { 1.0 / t_ctrl } else { 0.0 }),
            vel_alpha: T::c(if dg.vel_cutoff > 0.0 {
                1.0 - (-std::f64::consts::TAU * dg.vel_cutoff * t_ctrl).exp()
            } else {
                1.0
            }),
            t_ctrl: T::c(t_ctrl),
            est_ge: T::c(gains.0),
            est_gv: T::c(gains.1),
            delay: T::c(dg.delay as f64),
            noise_key: [T::c(key[0]), T::c(key[1])],
            bias: c2(l.bias),
            step_load: c2(l.step_load),
            step_time: T::c(l.step_time),
            carry: self.carrying().dyn_coeffs().to(),
            pick_time: T::c(l.pick_time),
            drop_time: T::c(l.drop_time),
            tone_count: T::c(count as f64),
            tone_rms: c2(l.tone_rms),
            tone_freq: freq.map(T::c),
            tone_shape: shape.map(T::c),
            tone_phase: l.tone_phase.map(|p| p.map(T::c)),
            dl: [T::c(0.0), T::c(0.0)],
        }
    }

    /// Check that every value is physical; the error names the field.
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        self.arm.validate(prefix)?;
        let nonneg = [
            ("viscous", self.viscous),
            ("coulomb", self.coulomb),
            ("dist_amp", self.dist_amp),
            ("dist_freq", self.dist_freq),
        ];
        for (name, v) in nonneg {
            for (j, x) in v.iter().enumerate() {
                if !x.is_finite() || *x < 0.0 {
                    return Err(format!(
                        "{prefix}.{name}[{j}]: must be a finite number ≥ 0 (got {x})"
                    ));
                }
            }
        }
        let finite = [
            ("dist_phase", self.dist_phase),
            ("e0", self.e0),
            ("ed0", self.ed0),
        ];
        for (name, v) in finite {
            for (j, x) in v.iter().enumerate() {
                if !x.is_finite() {
                    return Err(format!("{prefix}.{name}[{j}]: must be finite (got {x})"));
                }
            }
        }
        if !self.coulomb_vs.is_finite() || self.coulomb_vs <= 0.0 {
            return Err(format!(
                "{prefix}.coulomb_vs: must be a finite number > 0 (got {})",
                self.coulomb_vs
            ));
        }
        self.digital.validate(prefix)?;
        self.loads.validate(prefix)
    }
}
