//! How the controller is built: the actuator and sensor parameters of one plant (host side,
//! f64, SI units). Each effect is off at its default (0, `Exact`), and off means the step is
//! bit-identical to a run without this module. The stage that applies them is
//! `sim::digital` (twin: the `digital_*` functions of `shaders/afsmc.wgsl`); the plant
//! carries them, in the simulation scalar, as the last fields of [`super::Plant`].
//!
//! Like the masses they are plant parameters, sampled per plant by a study (`plant.tau_max1`,
//! `plant.counts1`, …). Only torque saturation acts in `continuous` mode; the rest needs a
//! digital controller (`sampled` mode), and a study says so when they are set without one.

use serde::{Deserialize, Serialize};

/// Longest computation delay, in control periods (the length of the state's delay line).
pub const MAX_DELAY: usize = 4;

/// Where the controller's joint velocity comes from (sampled mode). The trackers (α-β,
/// Levant, observer) carry a position estimate `ê` and a velocity estimate `v̂` per joint,
/// predict them to each tick and correct them by the innovation `r = e_m − ê⁻`
/// (`sim::digital::measure`); the law gets the measured position and `v̂`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityEstimate {
    /// The true joint velocity (plus `noise_qd`), as a tachometer would give it.
    #[default]
    Exact,
    /// The backward difference of the measured positions at the control rate, optionally
    /// through a first-order low-pass (`vel_cutoff`).
    Difference,
    /// The steady-state Kalman tracker of a constant-velocity model (the α-β filter), set by
    /// `vel_bandwidth` or by `vel_alpha` (and optionally `vel_beta`).
    AlphaBeta,
    /// Levant's first-order robust exact differentiator with Lipschitz constant
    /// `vel_lipschitz` (a bound on |q̈|), discretized at the control period.
    Levant,
    /// A model-based observer: the α-β correction at `vel_bandwidth` around a prediction by
    /// the controller's own model `M̂, Ĉ, Ĝ` under the applied torque.
    Observer,
}

/// Levant's gains of the first-order differentiator, `λ₁ = 1.5`, `λ₀ = 1.1` (Levant 2003,
/// "Higher-order sliding modes, differentiation and output-feedback control", the n = 1 row):
/// `ż₀ = z₁ − λ₁ L^½ |z₀ − f|^½ sgn(z₀ − f)`, `ż₁ = −λ₀ L sgn(z₀ − f)`.
pub const LEVANT_LAMBDA1: f64 = 1.5;
pub const LEVANT_LAMBDA0: f64 = 1.1;

impl VelocityEstimate {
    /// The estimate of a code (inverse of [`Self::code`]).
    pub fn of_code(c: f64) -> VelocityEstimate {
        VelocityEstimate::ALL[(c.max(0.0) as usize).min(VelocityEstimate::ALL.len() - 1)]
    }

    /// The setting an estimate cannot run without, when searched by bandwidth or L (the
    /// α-β tracker may instead be set by `vel_alpha`, which tune does not search).
    pub fn required(&self) -> Option<&'static str> {
        match self {
            VelocityEstimate::AlphaBeta | VelocityEstimate::Observer => Some("vel_bandwidth"),
            VelocityEstimate::Levant => Some("vel_lipschitz"),
            _ => None,
        }
    }

    /// The study's spelling (`plant.velocity`).
    pub fn name(&self) -> &'static str {
        match self {
            VelocityEstimate::Exact => "exact",
            VelocityEstimate::Difference => "difference",
            VelocityEstimate::AlphaBeta => "alpha-beta",
            VelocityEstimate::Levant => "levant",
            VelocityEstimate::Observer => "observer",
        }
    }

    pub const ALL: [VelocityEstimate; 5] = [
        VelocityEstimate::Exact,
        VelocityEstimate::Difference,
        VelocityEstimate::AlphaBeta,
        VelocityEstimate::Levant,
        VelocityEstimate::Observer,
    ];

    /// The code the plant carries (`Plant::vel_kind`; twin: the same codes in the shader's
    /// `digital_measure`): 0 exact, 1 difference, 2 α-β, 3 Levant, 4 observer.
    pub fn code(&self) -> f64 {
        match self {
            VelocityEstimate::Exact => 0.0,
            VelocityEstimate::Difference => 1.0,
            VelocityEstimate::AlphaBeta => 2.0,
            VelocityEstimate::Levant => 3.0,
            VelocityEstimate::Observer => 4.0,
        }
    }

    /// The estimate a study names `s` (`plant.velocity`, a compared controller's, a tune
    /// choice).
    pub fn of_name(s: &str) -> Option<VelocityEstimate> {
        VelocityEstimate::ALL.into_iter().find(|v| v.name() == s)
    }

    /// Every estimate's name, quoted, for the error of an unknown one.
    pub fn names() -> String {
        let names: Vec<String> = VelocityEstimate::ALL
            .iter()
            .map(|v| format!("\"{}\"", v.name()))
            .collect();
        names.join(", ")
    }

    /// What stops plants whose own estimate is `plants` from running with `self` instead
    /// (a compared controller's or a tune candidate's), `has` telling which settings come
    /// with it: none when it is the plants' own.
    pub fn switch_problem(
        self,
        plants: VelocityEstimate,
        has: &dyn Fn(&str) -> bool,
    ) -> Option<SwitchProblem> {
        if self == plants {
            return None;
        }
        if self == VelocityEstimate::Exact {
            return Some(SwitchProblem::Exact);
        }
        let by_alpha = self == VelocityEstimate::AlphaBeta && has("vel_alpha");
        match self.required() {
            Some(r) if !has(r) && !by_alpha => Some(SwitchProblem::Needs(r)),
            _ => None,
        }
    }
}

/// Why plants cannot switch to another velocity estimate ([`VelocityEstimate::switch_problem`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SwitchProblem {
    /// "exact" (a tachometer) reads `noise_qd`, which plants with a position-based estimate
    /// cannot carry.
    Exact,
    /// The estimate's setting is not given (the plants carry only their own estimate's).
    Needs(&'static str),
}

/// The α-β gains of a second-order tracker whose two poles are those of a Butterworth pair of
/// natural frequency `ω = 2π·f_b` mapped to the control period `T` (`z = e^{sT}`): both at
/// radius `p = e^{−ωT/√2}`, with `α = 1 − p²` and `β = 2(1 − p)²`. These satisfy the
/// steady-state Kalman relation `β = 2(2 − α) − 4√(1 − α)` exactly, so the tracker is the
/// Kalman filter of a constant-velocity model at the noise ratio that puts its bandwidth at
/// `f_b` (for `ωT ≪ 1` the poles are `ω(−1 ± i)/√2`).
pub fn alpha_beta_of_bandwidth(f_b: f64, t: f64) -> (f64, f64) {
    let p = (-std::f64::consts::TAU * f_b * t / std::f64::consts::SQRT_2).exp();
    (1.0 - p * p, 2.0 * (1.0 - p) * (1.0 - p))
}

/// The steady-state Kalman β of a constant-velocity tracker with gain `α` (Kalata 1984):
/// `β = 2(2 − α) − 4√(1 − α)`.
pub fn kalman_beta(alpha: f64) -> f64 {
    2.0 * (2.0 - alpha) - 4.0 * (1.0 - alpha).sqrt()
}

/// The actuator and sensor of one plant. Units: N·m, N·m/s, counts/rev, rad, rad/s, Hz,
/// control periods.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DigitalSpec {
    /// Torque saturation |τ_i| ≤ τ_max, N·m (0: none).
    pub tau_max: [f64; 2],
    /// Rate limit of the held torque |Δτ_i| ≤ r_max·T, N·m/s (0: none; sampled mode).
    pub rate_max: [f64; 2],
    /// Encoder counts per revolution (0: exact positions; sampled mode). The quantum is
    /// `2π/counts`; counts need not be an integer when sampled from a distribution.
    pub counts: [f64; 2],
    /// Standard deviation of the Gaussian noise on the measured position, rad (sampled).
    pub noise_q: [f64; 2],
    /// Standard deviation of the noise on a directly measured velocity, rad/s (sampled,
    /// `velocity = exact` only).
    pub noise_qd: [f64; 2],
    pub velocity: VelocityEstimate,
    /// Cut-off of the first-order low-pass on the differenced velocity, Hz (0: no filter).
    pub vel_cutoff: f64,
    /// Bandwidth of the α-β tracker or the observer, Hz (0: unset).
    pub vel_bandwidth: f64,
    /// The α-β tracker's position gain α in (0, 1) (0: unset; then `vel_bandwidth`).
    pub vel_alpha: f64,
    /// The α-β tracker's velocity gain β in (0, 4 − 2α) (0: the Kalman β of α).
    pub vel_beta: f64,
    /// Levant's Lipschitz constant L, rad/s² (a bound on the joint acceleration |q̈|).
    pub vel_lipschitz: f64,
    /// Computation delay: the torque computed at tick m is applied from tick m + delay.
    pub delay: u32,
    /// The noise generator's key (`sim::noise::key` of the study seed and the plant's global
    /// sample index), set by the study.
    pub noise_key: u32,
}

impl Default for DigitalSpec {
    fn default() -> Self {
        DigitalSpec {
            tau_max: [0.0; 2],
            rate_max: [0.0; 2],
            counts: [0.0; 2],
            noise_q: [0.0; 2],
            noise_qd: [0.0; 2],
            velocity: VelocityEstimate::Exact,
            vel_cutoff: 0.0,
            vel_bandwidth: 0.0,
            vel_alpha: 0.0,
            vel_beta: 0.0,
            vel_lipschitz: 0.0,
            delay: 0,
            noise_key: 0,
        }
    }
}

/// The velocity estimates a setting belongs to, for the error that names them.
pub fn users_of(name: &str) -> &'static str {
    match name {
        "vel_cutoff" => "velocity = \"difference\"",
        "vel_bandwidth" => "velocity = \"alpha-beta\" or \"observer\"",
        "vel_alpha" | "vel_beta" => "velocity = \"alpha-beta\"",
        _ => "velocity = \"levant\"",
    }
}

impl DigitalSpec {
    /// The velocity estimators' settings by name (each 0 when unset).
    pub fn estimator_settings(&self) -> [(&'static str, f64); 5] {
        [
            ("vel_cutoff", self.vel_cutoff),
            ("vel_bandwidth", self.vel_bandwidth),
            ("vel_alpha", self.vel_alpha),
            ("vel_beta", self.vel_beta),
            ("vel_lipschitz", self.vel_lipschitz),
        ]
    }

    /// Set the estimator setting `name` (one of [`Self::estimator_settings`]).
    pub fn set(&mut self, name: &str, v: f64) {
        match name {
            "vel_cutoff" => self.vel_cutoff = v,
            "vel_bandwidth" => self.vel_bandwidth = v,
            "vel_alpha" => self.vel_alpha = v,
            "vel_beta" => self.vel_beta = v,
            "vel_lipschitz" => self.vel_lipschitz = v,
            // The estimate itself, by its code (`VelocityEstimate::code`).
            "velocity" => self.velocity = VelocityEstimate::of_code(v),
            other => unreachable!("not an estimator setting: {other}"),
        }
    }

    /// Clear every estimator setting the selected estimate does not read (a candidate that
    /// switches the estimate leaves none of the plants' old settings behind).
    pub fn clear_unread(&mut self) {
        for (name, _) in self.estimator_settings() {
            if !self.uses(name) {
                self.set(name, 0.0);
            }
        }
    }

    /// Whether the selected velocity estimate reads the setting `name`.
    pub fn uses(&self, name: &str) -> bool {
        use VelocityEstimate as V;
        match name {
            "vel_cutoff" => self.velocity == V::Difference,
            "vel_bandwidth" => matches!(self.velocity, V::AlphaBeta | V::Observer),
            "vel_alpha" | "vel_beta" => self.velocity == V::AlphaBeta,
            "vel_lipschitz" => self.velocity == V::Levant,
            _ => false,
        }
    }

    /// The tracker's correction gains at control period `t` (`(g_e, g_v)` of
    /// `sim::digital::measure`): α and β/T for the α-β tracker and the observer,
    /// `T·λ₁·√L` and `T·λ₀·L` for Levant's differentiator; `(0, 0)` for the others.
    pub fn tracker_gains(&self, t: f64) -> (f64, f64) {
        if t <= 0.0 {
            return (0.0, 0.0);
        }
        match self.velocity {
            VelocityEstimate::AlphaBeta if self.vel_alpha > 0.0 => {
                let b = if self.vel_beta > 0.0 {
                    self.vel_beta
                } else {
                    kalman_beta(self.vel_alpha)
                };
                (self.vel_alpha, b / t)
            }
            VelocityEstimate::AlphaBeta | VelocityEstimate::Observer => {
                let (a, b) = alpha_beta_of_bandwidth(self.vel_bandwidth, t);
                (a, b / t)
            }
            VelocityEstimate::Levant => (
                t * LEVANT_LAMBDA1 * self.vel_lipschitz.sqrt(),
                t * LEVANT_LAMBDA0 * self.vel_lipschitz,
            ),
            _ => (0.0, 0.0),
        }
    }

    /// The noise key as the two exact 16-bit halves the plant carries (`[lo, hi]`; inverse:
    /// `sim::noise::key_from_halves`).
    pub fn noise_key_halves(&self) -> [f64; 2] {
        [
            (self.noise_key & 0xffff) as f64,
            (self.noise_key >> 16) as f64,
        ]
    }

    /// True when something other than torque saturation is on (needs `sampled` mode).
    pub fn needs_sampled(&self) -> bool {
        self.sampled_only_field().is_some()
    }

    /// The first field set that only a digital controller can have.
    pub fn sampled_only_field(&self) -> Option<&'static str> {
        let any = |v: [f64; 2]| v.iter().any(|x| *x != 0.0);
        if any(self.rate_max) {
            Some("rate_max")
        } else if any(self.counts) {
            Some("counts")
        } else if any(self.noise_q) {
            Some("noise_q")
        } else if any(self.noise_qd) {
            Some("noise_qd")
        } else if self.velocity != VelocityEstimate::Exact {
            Some("velocity")
        } else if let Some((name, _)) = self.estimator_settings().into_iter().find(|x| x.1 != 0.0) {
            Some(name)
        } else if self.delay != 0 {
            Some("delay")
        } else {
            None
        }
    }

    /// Check every value; the error names the field (`{prefix}.counts[0]: …`).
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        let nonneg = [
            ("tau_max", self.tau_max),
            ("rate_max", self.rate_max),
            ("noise_q", self.noise_q),
            ("noise_qd", self.noise_qd),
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
        for (j, x) in self.counts.iter().enumerate() {
            if !x.is_finite() || (*x != 0.0 && *x < 1.0) {
                return Err(format!(
                    "{prefix}.counts[{j}]: must be ≥ 1 count per revolution, or 0 for an exact sensor (got {x})"
                ));
            }
        }
        for (name, x) in self.estimator_settings() {
            if !x.is_finite() || x < 0.0 {
                return Err(format!(
                    "{prefix}.{name}: must be a finite number ≥ 0 (got {x})"
                ));
            }
            if x != 0.0 && !self.uses(name) {
                return Err(format!(
                    "{prefix}.{name}: not a setting of velocity = \"{}\" (it is one of {})",
                    self.velocity.name(),
                    users_of(name)
                ));
            }
        }
        match self.velocity {
            VelocityEstimate::AlphaBeta => {
                if (self.vel_bandwidth > 0.0) == (self.vel_alpha > 0.0) {
                    return Err(format!(
                        "{prefix}.vel_bandwidth: the alpha-beta tracker is set by one of vel_bandwidth or vel_alpha (with an optional vel_beta)"
                    ));
                }
                if self.vel_alpha >= 1.0 {
                    return Err(format!(
                        "{prefix}.vel_alpha: must be in (0, 1) (got {})",
                        self.vel_alpha
                    ));
                }
                if self.vel_beta > 0.0 && self.vel_alpha == 0.0 {
                    return Err(format!(
                        "{prefix}.vel_beta: needs vel_alpha (with vel_bandwidth both gains follow from it)"
                    ));
                }
                if self.vel_beta >= 4.0 - 2.0 * self.vel_alpha {
                    return Err(format!(
                        "{prefix}.vel_beta: must be below 4 − 2·vel_alpha = {} for a stable tracker (got {})",
                        4.0 - 2.0 * self.vel_alpha,
                        self.vel_beta
                    ));
                }
            }
            VelocityEstimate::Levant if self.vel_lipschitz == 0.0 => {
                return Err(format!(
                    "{prefix}.vel_lipschitz: the levant differentiator needs its Lipschitz constant L > 0 (a bound on |q̈|, rad/s²)"
                ));
            }
            VelocityEstimate::Observer if self.vel_bandwidth == 0.0 => {
                return Err(format!(
                    "{prefix}.vel_bandwidth: the observer needs its bandwidth > 0, Hz"
                ));
            }
            _ => {}
        }
        if self.velocity != VelocityEstimate::Exact && self.noise_qd.iter().any(|x| *x > 0.0) {
            return Err(format!(
                "{prefix}.noise_qd: noise on a measured velocity; with velocity = \"{}\" the noise is on the positions (noise_q)",
                self.velocity.name()
            ));
        }
        if self.delay as usize > MAX_DELAY {
            return Err(format!(
                "{prefix}.delay: at most {MAX_DELAY} control periods (got {})",
                self.delay
            ));
        }
        Ok(())
    }
}
