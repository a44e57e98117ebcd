//! The three control laws of the paper (README.md, Model, eqs. 9–30), generic over the scalar.
//!
//! ```text
//! e = q − q_d,  s = ė + Λ e,  q̇_r = q̇_d − Λ e,  q̈_r = q̈_d − Λ ė
//! τ0 = M̂ q̈_r + Ĉ q̇_r + Ĝ − A s − K̂
//!   smc-fixed: K̂_i = K_i sgn(s_i)                                   (eq. 12)
//!   smc-fuzzy: K̂_i = ξ(s_i)ᵀ θ_i,  θ̇_i = η s_i ξ(s_i)                 (eqs. 22, 24, 25)
//!   afsmc:     τ = τ0 + τ_r,  τ_r = −β̂² s / (β̂‖s‖ + ε),  β̂ = ρ μ̂,
//!              ρ = max(1, ‖e‖, ‖e‖²),  μ̂̇ = +γ ρ ‖s‖                   (eqs. 26–30)
//! ```
//!
//! The controller sees the plant only through its own model ([`Dyn`], the parameters it
//! believes) and the measured `q`, `q̇`. Twin: `control_law` in `shaders/afsmc.wgsl`; the
//! two must keep the same operation order (the parity tests hold them together).

use crate::model::kinematics::RefSample;
use crate::model::{Dyn, Pose};
use crate::real::Real;
use serde::{Deserialize, Serialize};

/// Number of fuzzy sets per joint (NM, NS, ZO, PS, PM).
pub const NSETS: usize = 5;

/// Which law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// eq. 12: fixed switching gain `K sgn(s)`.
    SmcFixed,
    /// eq. 25: fuzzy adaptive switching gain, no robust term.
    SmcFuzzy,
    /// eq. 30: fuzzy adaptive gain plus the adaptive robust term.
    Afsmc,
}

impl ControllerKind {
    pub fn name(&self) -> &'static str {
        match self {
            ControllerKind::SmcFixed => "smc-fixed",
            ControllerKind::SmcFuzzy => "smc-fuzzy",
            ControllerKind::Afsmc => "afsmc",
        }
    }
    /// The WGSL kernel's integer code for this kind.
    pub fn code(&self) -> u32 {
        match self {
            ControllerKind::SmcFixed => 0,
            ControllerKind::SmcFuzzy => 1,
            ControllerKind::Afsmc => 2,
        }
    }
    pub fn uses_fuzzy(&self) -> bool {
        !matches!(self, ControllerKind::SmcFixed)
    }
    pub fn uses_robust(&self) -> bool {
        matches!(self, ControllerKind::Afsmc)
    }
    /// The law switches discontinuously in `s` (`sgn`): in continuous mode the RK4-weighted
    /// torque hides that switching inside the stages, so its chattering is understated.
    pub fn is_discontinuous(&self) -> bool {
        matches!(self, ControllerKind::SmcFixed)
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "smc-fixed" => Ok(ControllerKind::SmcFixed),
            "smc-fuzzy" => Ok(ControllerKind::SmcFuzzy),
            "afsmc" => Ok(ControllerKind::Afsmc),
            _ => Err(format!(
                "unknown controller '{s}' (expected smc-fixed, smc-fuzzy or afsmc)"
            )),
        }
    }
}

/// Host-side controller parameters (f64, units in the field docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GainSpec {
    /// Sliding-surface slope Λ per joint, 1/s.
    pub lambda: [f64; 2],
    /// Linear feedback A per joint, N·m·s/rad.
    pub a: [f64; 2],
    /// Fixed switching gain K per joint (smc-fixed), N·m.
    pub k: [f64; 2],
    /// Centres of the five Gaussian sets NM..PM, in units of s (rad/s).
    pub centres: [f64; NSETS],
    /// Width σ of every set (eq. 21), rad/s.
    pub sigma: f64,
    /// Initial consequents θ_i(0) per joint, NM..PM, N·m.
    pub theta0: [[f64; NSETS]; 2],
    /// Fuzzy adaptation rate η (eq. 24).
    pub eta: f64,
    /// Robust adaptation rate γ (eq. 28).
    pub gamma: f64,
    /// Robust boundary ε (eq. 29), > 0.
    pub eps: f64,
    /// Initial robust estimate μ̂(0) ≥ 0.
    pub mu0: f64,
    // --- Adaptation that survives noise (each 0 = off, and then bit-identical to the law
    // without it; see [`adaptation_options`]).
    /// Dead zone s₀ ≥ 0 on ‖s‖, rad/s: no adaptation (θ nor μ̂) while ‖s‖ < s₀.
    pub dead_zone: f64,
    /// σ-modification σ ≥ 0, 1/s: the leakage `−σ(μ̂ − μ0)` on μ̂ and `−σ(θ − θ0)` on θ.
    pub leakage: f64,
    /// Projection: μ̂ stops growing at `mu_max` (0 = no bound).
    pub mu_max: f64,
    /// Projection: each |θ| stops growing at `theta_max`, N·m (0 = no bound).
    pub theta_max: f64,
}

impl GainSpec {
    /// Section 4 of the paper (Λ, A, γ, ε) and the project's documented defaults for what the
    /// paper leaves open (see `studies/paper-nominal.toml`).
    pub fn paper_defaults() -> Self {
        GainSpec {
            lambda: [10.0, 10.0],
            a: [150.0, 150.0],
            k: [15.0, 15.0],
            centres: [-0.04, -0.02, 0.0, 0.02, 0.04],
            sigma: 0.02,
            theta0: [[-2.0, -1.0, 0.0, 1.0, 2.0]; 2],
            eta: 1.0,
            gamma: 2.0,
            eps: 0.01,
            mu0: 0.5,
            dead_zone: 0.0,
            leakage: 0.0,
            mu_max: 0.0,
            theta_max: 0.0,
        }
    }

    /// The adaptation options by their study-file keys (0 = off).
    pub fn adaptation_options(&self) -> [(&'static str, f64); 4] {
        [
            ("dead_zone", self.dead_zone),
            ("leakage", self.leakage),
            ("mu_max", self.mu_max),
            ("theta_max", self.theta_max),
        ]
    }

    pub fn to<T: Real>(&self, model: Dyn<T>) -> Gains<T> {
        let c2 = |x: [f64; 2]| [T::c(x[0]), T::c(x[1])];
        let c5 = |x: [f64; NSETS]| x.map(T::c);
        // The factorized basis where the sets allow it (harmless placeholders otherwise:
        // a mixed SIMD pack computes both bases and keeps the general one for those lanes).
        let (fast, rate, d2) = match self.equal_spacing() {
            Some(h) => (
                1.0,
                2.0 * h / (self.sigma * self.sigma) * std::f64::consts::LOG2_E,
                (h / self.sigma).powi(2),
            ),
            None => (0.0, 0.0, 0.0),
        };
        Gains {
            model,
            lambda: c2(self.lambda),
            a: c2(self.a),
            k: c2(self.k),
            centres: c5(self.centres),
            inv_sigma: T::c(1.0 / self.sigma),
            theta0: [c5(self.theta0[0]), c5(self.theta0[1])],
            eta: T::c(self.eta),
            gamma: T::c(self.gamma),
            eps: T::c(self.eps),
            mu0: T::c(self.mu0),
            fz_fast: T::c(fast),
            fz_rate: T::c(rate),
            fz_c1: T::c((3.0 * d2).exp()),
            fz_c2: T::c((4.0 * d2).exp()),
            dead_zone: T::c(self.dead_zone),
            leakage: T::c(self.leakage),
            mu_max: T::c(self.mu_max),
            theta_max: T::c(self.theta_max),
        }
    }

    /// The spacing `h` of the centres when [`fuzzy_basis_equal`] applies to this controller:
    /// the five centres equally spaced (to 10⁻⁹ h) and `(h/σ)² ≤` [`FZ_DELTA2_MAX`]. `None`
    /// sends the law to the general softmax [`fuzzy_basis`].
    pub fn equal_spacing(&self) -> Option<f64> {
        let c = &self.centres;
        let h = (c[NSETS - 1] - c[0]) / (NSETS - 1) as f64;
        let even = c.windows(2).all(|w| ((w[1] - w[0]) - h).abs() <= 1e-9 * h);
        let d2 = (h / self.sigma).powi(2);
        (h > 0.0 && even && d2 <= FZ_DELTA2_MAX).then_some(h)
    }

    /// Check that every value is usable; the error names the field.
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        let pos2 = [("lambda", self.lambda), ("A", self.a)];
        for (name, v) in pos2 {
            for (j, x) in v.iter().enumerate() {
                if !x.is_finite() || *x <= 0.0 {
                    return Err(format!(
                        "{prefix}.{name}[{j}]: must be a finite number > 0 (got {x})"
                    ));
                }
            }
        }
        for (j, x) in self.k.iter().enumerate() {
            if !x.is_finite() || *x < 0.0 {
                return Err(format!(
                    "{prefix}.K[{j}]: must be a finite number ≥ 0 (got {x})"
                ));
            }
        }
        for (j, x) in self.centres.iter().enumerate() {
            if !x.is_finite() {
                return Err(format!("{prefix}.centres[{j}]: must be finite (got {x})"));
            }
        }
        if self.centres.windows(2).any(|w| w[0] >= w[1]) {
            return Err(format!(
                "{prefix}.centres: must be strictly increasing NM < NS < ZO < PS < PM (got {:?})",
                self.centres
            ));
        }
        if !self.sigma.is_finite() || self.sigma <= 0.0 {
            return Err(format!(
                "{prefix}.sigma: width must be a finite number > 0 (got {})",
                self.sigma
            ));
        }
        for (i, row) in self.theta0.iter().enumerate() {
            for (j, x) in row.iter().enumerate() {
                if !x.is_finite() {
                    return Err(format!(
                        "{prefix}.theta0[{i}][{j}]: must be finite (got {x})"
                    ));
                }
            }
        }
        let nonneg = [("eta", self.eta), ("gamma", self.gamma), ("mu0", self.mu0)];
        for (name, x) in nonneg.into_iter().chain(self.adaptation_options()) {
            if !x.is_finite() || x < 0.0 {
                return Err(format!(
                    "{prefix}.{name}: must be a finite number ≥ 0 (got {x})"
                ));
            }
        }
        if !self.eps.is_finite() || self.eps <= 0.0 {
            return Err(format!(
                "{prefix}.eps: must be a finite number > 0 (got {})",
                self.eps
            ));
        }
        if self.mu_max > 0.0 && self.mu0 > self.mu_max {
            return Err(format!(
                "{prefix}.mu_max: the projection bound {} is below mu0 = {} (μ̂ starts outside it)",
                self.mu_max, self.mu0
            ));
        }
        if self.theta_max > 0.0 {
            if let Some(x) = self
                .theta0
                .iter()
                .flatten()
                .find(|x| x.abs() > self.theta_max)
            {
                return Err(format!(
                    "{prefix}.theta_max: the projection bound {} is below |theta0| = {} (θ starts outside it)",
                    self.theta_max,
                    x.abs()
                ));
            }
        }
        Ok(())
    }

    /// Largest slope `|dk/ds|` of the fuzzy gain at the initial consequents (per joint, max),
    /// scanned over the span of the sets: the fuzzy term's contribution to the closed loop's
    /// fast mode.
    pub fn fuzzy_slope(&self) -> f64 {
        let g: Gains<f64> = self.to(crate::model::ArmParams::paper().dyn_coeffs().to());
        let lo = self.centres[0] - 4.0 * self.sigma;
        let hi = self.centres[NSETS - 1] + 4.0 * self.sigma;
        let n = 4000;
        let h = (hi - lo) / n as f64;
        let mut slope = 0.0f64;
        for th in &g.theta0 {
            let k = |s: f64| {
                let f = fuzzy_terms(s, &g);
                f.gain(&f.weights(), th)
            };
            for i in 0..n {
                let s = lo + i as f64 * h;
                slope = slope.max(((k(s + h) - k(s)) / h).abs());
            }
        }
        slope
    }

    /// Slope of the robust term at `s = 0` at the initial estimate: `β̂²/ε` with `ρ = 1`.
    pub fn robust_slope(&self) -> f64 {
        self.mu0 * self.mu0 / self.eps
    }
}

/// Controller parameters in the simulation scalar. `#[repr(C)]`, all fields `T`: for
/// `T = f32` it is the `Gains` struct of the WGSL kernel.
///
/// Twin: `struct Gains` in `shaders/afsmc.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains<T> {
    /// The controller's own model `M̂, Ĉ, Ĝ`.
    pub model: Dyn<T>,
    pub lambda: [T; 2],
    pub a: [T; 2],
    pub k: [T; 2],
    pub centres: [T; NSETS],
    /// 1/σ.
    pub inv_sigma: T,
    pub theta0: [[T; NSETS]; 2],
    pub eta: T,
    pub gamma: T,
    pub eps: T,
    pub mu0: T,
    // --- Equally spaced sets: the constants of [`fuzzy_basis_equal`], set by
    // [`GainSpec::to`]. Twin: the same block at the end of `struct Gains` in the shader.
    /// 1: the law uses [`fuzzy_basis_equal`]; 0: the general [`fuzzy_basis`].
    pub fz_fast: T,
    /// `2h/σ² · log₂e` (`h` the spacing of the centres): `a = 2^(−fz_rate |s − α_ZO|)`
    /// `= exp(−2h |s − α_ZO|/σ²)`.
    pub fz_rate: T,
    /// `e^{3δ²}` and `e^{4δ²}`, `δ = h/σ`.
    pub fz_c1: T,
    pub fz_c2: T,
    // --- Adaptation options ([`adaptation_options`]); twin: the last block of the shader's
    // `struct Gains`.
    /// s₀: no adaptation while ‖s‖ < s₀ (0: off).
    pub dead_zone: T,
    /// σ of the σ-modification (0: off).
    pub leakage: T,
    /// μ̂'s projection bound (0: off; no infinity, which a GPU compiler may assume away).
    pub mu_max: T,
    /// |θ|'s projection bound (0: off).
    pub theta_max: T,
}

/// The robust-adaptive modifications of an adaptation rate `d` of a state `x` that starts at
/// `x0` (each off by default, and then `d` itself, bit for bit; the standard ones of robust
/// adaptive control, Ioannou & Sun, ch. 8):
/// - the **dead zone**: no adaptation while `‖s‖ = sn < s₀` (noise alone never reaches it);
/// - **σ-modification**: `d − σ (x − x0)`, a leakage that bounds the state when `s` never
///   reaches 0 (under noise the paper's μ̂ grows without bound);
/// - **projection**: a state at its bound `|x| ≥ x_max` stops growing in magnitude.
///
/// Twin: `fn adapt_rate` in `shaders/afsmc.wgsl`.
#[inline(always)]
pub fn adapt_rate<T: Real>(g: &Gains<T>, sn: T, x: T, x0: T, x_max: T, d: T) -> T {
    let z = T::c(0.0);
    let d = T::select(sn.lt(g.dead_zone), z, d);
    let leaked = (-g.leakage).mul_add(x - x0, d);
    let d = T::select(g.leakage.gt(z), leaked, d);
    let at_bound = T::and(x_max.gt(z), T::and(x.abs().ge(x_max), (x * d).gt(z)));
    T::select(at_bound, z, d)
}

/// The adaptive states: fuzzy consequents θ per joint and the robust estimate μ̂.
///
/// Twin: `struct Adapt` in `shaders/afsmc.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adapt<T> {
    pub theta: [[T; NSETS]; 2],
    pub mu: T,
}

impl<T: Real> Adapt<T> {
    pub fn initial(g: &Gains<T>) -> Self {
        Adapt {
            theta: g.theta0,
            mu: g.mu0,
        }
    }
}

/// What the law returns: the torque, the adaptive rates, and its parts (for traces).
///
/// Twin: `struct LawOut` in `shaders/afsmc.wgsl`.
#[derive(Debug, Clone, Copy)]
pub struct LawOut<T> {
    pub tau: [T; 2],
    pub dtheta: [[T; NSETS]; 2],
    pub dmu: T,
    pub s: [T; 2],
    /// The switching term `K̂` (fixed or fuzzy) per joint.
    pub k: [T; 2],
    /// The robust term `τ_r` per joint.
    pub tau_r: [T; 2],
}

/// The normalized firing strengths `ξ_l(s) = μ_l(s) / Σ_j μ_j(s)` (eq. 20), computed as a
/// softmax of `−((s − α_l)/σ)²` with the largest exponent subtracted first: the same function,
/// finite for every finite `s` (the plain ratio is 0/0 once all Gaussians underflow).
/// Twin: `fuzzy_basis` in the shader.
#[inline(always)]
pub fn fuzzy_basis<T: Real>(s: T, centres: &[T; NSETS], inv_sigma: T) -> [T; NSETS] {
    fuzzy_basis_terms(s, centres, inv_sigma).xi()
}

/// The weights of a firing strength as the law uses them: unnormalized weights
/// `w` in an order `j` of the sets, their normalizer `inv = 1/Σ w`, and per lane `up`: `w_j`
/// is set `4 − j` (counted from PM down) where set, set `j` (from NM up) elsewhere. The law
/// puts the weights in set order once ([`FuzzyTerms::weights`]) and takes both
/// `K̂ = (Σ_l w_l θ_l) · inv` (the dot product runs while the division does, instead of after
/// it) and `θ̇ = (η s · inv) w` from them.
///
/// Twin: `struct FuzzyTerms` in `shaders/afsmc.wgsl`.
#[derive(Debug, Clone, Copy)]
pub struct FuzzyTerms<T: Real> {
    pub w: [T; NSETS],
    pub inv: T,
    pub up: T::Mask,
}

impl<T: Real> FuzzyTerms<T> {
    /// `v` (in set order) in the order of `w`, and back: the order is its own inverse.
    ///
    /// Twin: `fn fz_order` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn order(&self, v: &[T; NSETS]) -> [T; NSETS] {
        let up = self.up;
        [
            T::select(up, v[4], v[0]),
            T::select(up, v[3], v[1]),
            v[2],
            T::select(up, v[1], v[3]),
            T::select(up, v[0], v[4]),
        ]
    }

    /// The unnormalized weights in set order (NM..PM).
    #[inline(always)]
    pub fn weights(&self) -> [T; NSETS] {
        self.order(&self.w)
    }

    /// The normalized firing strengths `ξ` in set order.
    #[inline(always)]
    pub fn xi(&self) -> [T; NSETS] {
        // A loop, not `map` with a closure (see `per_joint!`).
        let mut xi = self.w;
        for x in &mut xi {
            *x *= self.inv;
        }
        self.order(&xi)
    }

    /// The fuzzy switching gain `K̂ = ξᵀθ` for consequents `theta` in set order, as
    /// `(Σ_l w_l θ_l) · inv` with `w` = [`Self::weights`] (passed in: the law reuses them for
    /// `θ̇`, so the weights are put in set order once, not θ in the weights' order as well).
    ///
    /// Twin: `fn fz_gain` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    pub fn gain(&self, w: &[T; NSETS], theta: &[T; NSETS]) -> T {
        let d = w[4].mul_add(
            theta[4],
            w[3].mul_add(
                theta[3],
                w[2].mul_add(theta[2], w[1].mul_add(theta[1], w[0] * theta[0])),
            ),
        );
        d * self.inv
    }
}

/// [`fuzzy_basis`] as [`FuzzyTerms`] (set order, `up` false).
/// Twin: `fuzzy_basis` in the shader.
#[inline(always)]
pub fn fuzzy_basis_terms<T: Real>(s: T, centres: &[T; NSETS], inv_sigma: T) -> FuzzyTerms<T> {
    let mut z = [T::c(0.0); NSETS];
    for l in 0..NSETS {
        let u = (s - centres[l]) * inv_sigma;
        z[l] = -(u * u);
    }
    let zmax = z[0].max(z[1]).max(z[2]).max(z[3]).max(z[4]);
    let mut w = [T::c(0.0); NSETS];
    for l in 0..NSETS {
        w[l] = (z[l] - zmax).exp_nonpos();
    }
    // Once every exponent overflows to −∞ (|s − α|/σ ≳ 1.8·10¹⁹ in f32, 1.3·10¹⁵⁴ in f64),
    // `z − zmax` is −∞ − (−∞) = NaN. The ratio's limit there is the nearest set (ties shared;
    // `s` clamped to the span of the centres so that an end set wins beyond it even where
    // `s − α` rounds to the same number for every α).
    let lost = T::and(T::not(zmax.finite()), s.finite());
    if T::any(lost) {
        let sc = s.max(centres[0]).min(centres[NSETS - 1]);
        let mut d = *centres;
        for d in &mut d {
            *d = (sc - *d).abs();
        }
        let dmin = d[0].min(d[1]).min(d[2]).min(d[3]).min(d[4]);
        for l in 0..NSETS {
            let near = T::select(d[l].gt(dmin), T::c(0.0), T::c(1.0));
            w[l] = T::select(lost, near, w[l]);
        }
    }
    let inv = T::c(1.0) / (w[0] + w[1] + w[2] + w[3] + w[4]);
    FuzzyTerms {
        w,
        inv,
        up: T::c(0.0).lt(T::c(0.0)),
    }
}

/// Largest `δ² = (h/σ)²` for which [`fuzzy_basis_equal`] is used: its constants stay below
/// `e^{4δ²} = e^{16}` and the weights it flushes below `2⁻⁶² e^{4δ²} < 2·10⁻¹²` of the largest.
pub const FZ_DELTA2_MAX: f64 = 4.0;
/// [`fuzzy_basis_equal`] takes the powers `a², a³, a⁴` from `a` flushed to 0 below this
/// (2⁻³¹), so that no product is subnormal.
pub const FZ_FLUSH: f64 = 4.656_612_873_077_393e-10;

/// [`fuzzy_basis`] for equally spaced centres `α_l = α_ZO + (l − 2) h` and one σ, from one
/// exponential instead of five. With `u_l = (s − α_l)/σ`, `δ = h/σ` and `j` counted from the
/// end set nearer to `s` (PM when `s ≥ α_ZO`, NM otherwise), the exponents relative to that
/// end set, `u_end² − u_l²`, expand to `j·x + δ² j (4 − j)` with `x = −2δ |s − α_ZO|/σ ≤ 0`:
///
/// ```text
/// ξ ∝ W_j = a^j C_j,  a = e^x = 2^(−fz_rate |s − α_ZO|) ≤ 1,  C_j = e^{δ² j (4 − j)}
///   (C_0 = C_4 = 1, C_1 = C_3 = fz_c1 = e^{3δ²}, C_2 = fz_c2 = e^{4δ²})
/// ```
///
/// `a ≤ 1`, so no power overflows where the Gaussians would not, and the weights are never
/// all 0 (`W_0 = 1`): no 0/0 beyond the span, where the limit (the end set) comes out by
/// itself. The powers are taken from `a` flushed to 0 below [`FZ_FLUSH`]: `a⁴ ≥ 2⁻¹²⁴` stays
/// normal (a subnormal product costs a micro-code assist per lane on x86), and what is
/// dropped, `W_2 < 2⁻⁶² e^{4δ²}`, is below 2·10⁻¹² of `W_0` for `δ² ≤` [`FZ_DELTA2_MAX`].
/// The sum is taken from the near end (`j = 0..4`), so the two mirror images of `s` give
/// the same bits. Twin: `fuzzy_basis_equal` in the shader.
#[inline(always)]
pub fn fuzzy_basis_equal<T: Real>(s: T, mid: T, rate: T, c1: T, c2: T) -> [T; NSETS] {
    fuzzy_basis_equal_terms(s, mid, rate, c1, c2).xi()
}

/// [`fuzzy_basis_equal`] as [`FuzzyTerms`]: `w_j = a^j C_j` counted from the near end set.
/// The sum `(w_0 + w_1) + (w_2 + w_4) + w_3` adds the latest weight last.
/// Twin: `fuzzy_basis_equal` in the shader.
#[inline(always)]
pub fn fuzzy_basis_equal_terms<T: Real>(s: T, mid: T, rate: T, c1: T, c2: T) -> FuzzyTerms<T> {
    let d = s - mid;
    // `rate` is in log₂ units (`2h/σ² · log₂e`): the lanes' exp2 needs no multiply by log₂e
    // and one range-reduction constant fewer than an exp.
    let a = (-(rate * d.abs())).exp2_nonpos();
    let ah = T::select(a.ge(T::c(FZ_FLUSH)), a, T::c(0.0));
    let a2 = ah * ah;
    let a3 = a2 * ah;
    let w = [T::c(1.0), a * c1, a2 * c2, a3 * c1, a2 * a2];
    let inv = T::c(1.0) / ((w[0] + w[1]) + (w[2] + w[4]) + w[3]);
    FuzzyTerms {
        w,
        inv,
        up: d.ge(T::c(0.0)),
    }
}

/// The firing strengths the law uses: [`fuzzy_basis_equal`] for a controller whose sets allow
/// it (`fz_fast`, decided once when the gains are built from the study), the general
/// [`fuzzy_basis`] otherwise. The choice is uniform over a batch with one controller; a SIMD
/// pack of per-plant controllers that mixes both computes both and selects per lane, so each
/// lane gets the same bits at any width.
/// Twin: `fuzzy_weights` in the shader.
#[inline(always)]
pub fn fuzzy_weights<T: Real>(s: T, g: &Gains<T>) -> [T; NSETS] {
    fuzzy_terms(s, g).xi()
}

/// [`fuzzy_weights`] as [`FuzzyTerms`], the form the law uses.
/// Twin: `fuzzy_terms` in the shader.
#[inline(always)]
pub fn fuzzy_terms<T: Real>(s: T, g: &Gains<T>) -> FuzzyTerms<T> {
    let fast = g.fz_fast.gt(T::c(0.5));
    let equal = || fuzzy_basis_equal_terms(s, g.centres[2], g.fz_rate, g.fz_c1, g.fz_c2);
    if T::all(fast) {
        return equal();
    }
    let general = fuzzy_basis_terms(s, &g.centres, g.inv_sigma);
    if !T::any(fast) {
        return general;
    }
    let f = equal();
    // A loop, not `from_fn` with a closure (see `per_joint!`).
    let mut w = general.w;
    for (w, fw) in w.iter_mut().zip(f.w) {
        *w = T::select(fast, fw, *w);
    }
    FuzzyTerms {
        w,
        inv: T::select(fast, f.inv, general.inv),
        up: T::and(fast, f.up),
    }
}

/// The control law at one instant. `pose` is `Pose::new(q)` of the measured `q`.
/// Twin: `control_law` in the shader.
// The argument list mirrors the WGSL twin's signature (no structs of references there).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn control_law<T: Real>(
    kind: ControllerKind,
    g: &Gains<T>,
    ad: &Adapt<T>,
    pose: &Pose<T>,
    qdot: [T; 2],
    e: [T; 2],
    ed: [T; 2],
    r: &RefSample<T>,
) -> LawOut<T> {
    let z = T::c(0.0);
    let s = [
        g.lambda[0].mul_add(e[0], ed[0]),
        g.lambda[1].mul_add(e[1], ed[1]),
    ];
    let qr_d = [
        (-g.lambda[0]).mul_add(e[0], r.qd[0]),
        (-g.lambda[1]).mul_add(e[1], r.qd[1]),
    ];
    let qr_dd = [
        (-g.lambda[0]).mul_add(ed[0], r.qdd[0]),
        (-g.lambda[1]).mul_add(ed[1], r.qdd[1]),
    ];
    let m = g.model.torque(pose, qdot, qr_d, qr_dd);
    let mut tau = [(-g.a[0]).mul_add(s[0], m[0]), (-g.a[1]).mul_add(s[1], m[1])];
    let mut dtheta = [[z; NSETS]; 2];
    let mut dmu = z;
    let mut k = [z, z];
    let mut tau_r = [z, z];
    match kind {
        ControllerKind::SmcFixed => {
            k = [g.k[0] * s[0].sgn(), g.k[1] * s[1].sgn()];
        }
        ControllerKind::SmcFuzzy | ControllerKind::Afsmc => {
            let sn = s[0].mul_add(s[0], s[1] * s[1]).sqrt();
            // The modifications cost ~13 operations per state: only when some lane has one.
            let opts = T::any(T::or(
                T::or(g.dead_zone.gt(z), g.leakage.gt(z)),
                T::or(g.mu_max.gt(z), g.theta_max.gt(z)),
            ));
            for i in 0..2 {
                let f = fuzzy_terms(s[i], g);
                let w = f.weights();
                k[i] = f.gain(&w, &ad.theta[i]);
                let rate = g.eta * s[i] * f.inv;
                for (d, x) in dtheta[i].iter_mut().zip(&w) {
                    *d = rate * *x;
                }
                if opts {
                    for (l, d) in dtheta[i].iter_mut().enumerate() {
                        let th = ad.theta[i][l];
                        *d = adapt_rate(g, sn, th, g.theta0[i][l], g.theta_max, *d);
                    }
                }
            }
            if kind == ControllerKind::Afsmc {
                // ρ = max(1, ‖e‖, ‖e‖²) = max(1, ‖e‖²): ‖e‖² ≥ ‖e‖ exactly when ‖e‖ ≥ 1, so
                // the norm itself (a square root) is never needed.
                let rho = T::c(1.0).max(e[0].mul_add(e[0], e[1] * e[1]));
                let beta = rho * ad.mu;
                let f = -(beta * beta) / beta.mul_add(sn, g.eps);
                tau_r = [f * s[0], f * s[1]];
                dmu = g.gamma * rho * sn;
                if opts {
                    dmu = adapt_rate(g, sn, ad.mu, g.mu0, g.mu_max, dmu);
                }
            }
        }
    }
    // The switching term, the last to be ready, is taken last.
    tau[0] = (tau[0] + tau_r[0]) - k[0];
    tau[1] = (tau[1] + tau_r[1]) - k[1];
    LawOut {
        tau,
        dtheta,
        dmu,
        s,
        k,
        tau_r,
    }
}
