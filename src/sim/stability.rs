//! Step-size safety (README.md, Model: step-size safety).
//!
//! The closed loop's fast mode is about `λ_fast = (A + dk/ds + β̂²/ε) / λ_min(M)`: the linear
//! feedback, the slope of the fuzzy gain (at its initial consequents) and the slope of the
//! robust term near `s = 0`, over the smallest eigenvalue of the plant's inertia matrix.
//! Explicit RK4 is stable on the negative real axis up to `h λ ≈ 2.785`; it is accurate
//! well below. With the law inside every stage (continuous mode) the step must satisfy
//! `dt · λ_fast ≤ STABLE` or the run is refused; above `ACCURATE` it is a warning. A
//! digital controller (sampled mode) holding its torque over `T_c` is in the same way
//! limited by `T_c · λ_fast`: above `STABLE` it is warned about (a study may want to see it
//! go unstable).

use crate::control::{ControllerKind, GainSpec};
use crate::model::ArmParams;

/// `dt · λ_fast` above which a continuous-mode run is refused.
pub const STABLE: f64 = 2.0;
/// `dt · λ_fast` above which a warning is given.
pub const ACCURATE: f64 = 1.0;

/// The fast closed-loop rate, 1/s, and its parts.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FastMode {
    pub a: f64,
    pub fuzzy_slope: f64,
    pub robust_slope: f64,
    pub min_inertia: f64,
    pub rate: f64,
}

/// `λ_fast` for one law and gains on one plant. `smc-fixed`'s `sgn` has no slope: its
/// discontinuity chatters at any step, and only `A` enters the bound.
pub fn fast_mode(kind: ControllerKind, gains: &GainSpec, plant: &ArmParams) -> FastMode {
    let a = gains.a[0].max(gains.a[1]);
    let fuzzy_slope = if kind.uses_fuzzy() {
        gains.fuzzy_slope()
    } else {
        0.0
    };
    let robust_slope = if kind.uses_robust() {
        gains.robust_slope()
    } else {
        0.0
    };
    let min_inertia = plant.min_mass_eigenvalue();
    FastMode {
        a,
        fuzzy_slope,
        robust_slope,
        min_inertia,
        rate: (a + fuzzy_slope + robust_slope) / min_inertia,
    }
}

/// Outcome of a step check.
#[derive(Debug, Clone, PartialEq)]
pub enum StepCheck {
    Ok,
    Warn(String),
    Error(String),
}

/// Check the plant step `dt` (continuous mode) or the control period (sampled mode).
/// `field` names the study field the message should point at.
pub fn check_step(fm: &FastMode, dt: f64, sampled_period: Option<f64>, field: &str) -> StepCheck {
    let explain = format!(
        "λ_fast = (A {:.0} + fuzzy slope {:.0} + robust slope {:.0}) / λ_min(M) {:.4} = {:.0} 1/s",
        fm.a, fm.fuzzy_slope, fm.robust_slope, fm.min_inertia, fm.rate
    );
    match sampled_period {
        None => {
            let h = dt * fm.rate;
            if h > STABLE {
                StepCheck::Error(format!(
                    "{field}: {dt:e} s is too large for these gains: dt·λ_fast = {h:.2} > {STABLE} \
                     (RK4 with the law in every stage is unstable or falls into a stage-level limit cycle); \
                     use dt ≤ {:.2e} s ({explain})",
                    STABLE / fm.rate
                ))
            } else if h > ACCURATE {
                StepCheck::Warn(format!(
                    "{field}: dt·λ_fast = {h:.2} > {ACCURATE}: stable, but the step may be too \
                     coarse for converged metrics; dt ≤ {:.2e} s is advised ({explain}); the run's \
                     step-size self-check (or `afsmc check-step`) measures the effect",
                    ACCURATE / fm.rate
                ))
            } else {
                StepCheck::Ok
            }
        }
        Some(tc) => {
            let h = tc * fm.rate;
            if h > STABLE {
                StepCheck::Warn(format!(
                    "{field}: control period {tc:e} s gives T_c·λ_fast = {h:.2} > {STABLE}: \
                     the digital loop is likely unstable ({explain})"
                ))
            } else {
                StepCheck::Ok
            }
        }
    }
}
