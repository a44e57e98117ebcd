//! The verdict on a spec's failure probability against the probability its user accepts
//! (`[[spec]] max_probability`): PASS when the whole confidence interval lies at or below the
//! target, FAIL when it lies above it, UNDECIDED when it straddles it, with the sample count
//! that would decide it at the observed rate.
//!
//! The interval is the two-sided one the report prints beside the estimate (Clopper–Pearson,
//! Korn–Graubard with noise replicates, log-normal for subset simulation) at the spec's
//! `confidence`, so a reader can check the verdict against the numbers shown: each of its
//! ends is a one-sided bound at `(1 + confidence)/2`.

use serde::Serialize;

/// The outcome of a verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// The interval's upper end is ≤ the target.
    Pass,
    /// The interval's lower end is > the target.
    Fail,
    /// The interval contains the target: more samples decide it.
    Undecided,
}

impl Outcome {
    /// As the console and the report print it.
    pub fn word(&self) -> &'static str {
        match self {
            Outcome::Pass => "PASS",
            Outcome::Fail => "FAIL",
            Outcome::Undecided => "UNDECIDED",
        }
    }

    /// The outcome of an interval `[lo, hi]` against `target`.
    pub fn of(lo: f64, hi: f64, target: f64) -> Outcome {
        if hi <= target {
            Outcome::Pass
        } else if lo > target {
            Outcome::Fail
        } else {
            Outcome::Undecided
        }
    }

    /// Several verdicts as one: FAIL if any fails, else UNDECIDED if any is, else PASS
    /// (`None` without verdicts).
    pub fn all(outcomes: impl IntoIterator<Item = Outcome>) -> Option<Outcome> {
        outcomes.into_iter().fold(None, |acc, o| {
            Some(match (acc, o) {
                (Some(Outcome::Fail), _) | (_, Outcome::Fail) => Outcome::Fail,
                (Some(Outcome::Undecided), _) | (_, Outcome::Undecided) => Outcome::Undecided,
                _ => Outcome::Pass,
            })
        })
    }
}

/// The number of independent trials `n` at which a Clopper–Pearson interval of the observed
/// rate `p_hat` at `confidence` would exclude `target` (its upper end ≤ `target` for
/// `p_hat < target`, its lower end > `target` for `p_hat > target`), with the count held at
/// `p_hat·n` (the real-valued interval, so `n` is monotone in the distance to the target).
/// `None` when `p_hat = target` (no sample count decides it) or the count would exceed
/// 10¹⁵.
pub fn trials_to_decide(p_hat: f64, target: f64, confidence: f64) -> Option<u64> {
    if !(p_hat.is_finite() && (0.0..=1.0).contains(&p_hat)) || p_hat == target {
        return None;
    }
    let decided = |n: u64| {
        let nf = n as f64;
        super::proportion::clopper_pearson_real(p_hat * nf, nf, confidence)
            .is_some_and(|(lo, hi)| Outcome::of(lo, hi, target) != Outcome::Undecided)
    };
    const CAP: u64 = 1_000_000_000_000_000;
    let mut hi = 1u64;
    while !decided(hi) {
        if hi >= CAP {
            return None;
        }
        hi *= 2;
    }
    let mut lo = hi / 2;
    if lo == 0 {
        return Some(hi);
    }
    // Invariant: not decided at lo, decided at hi.
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if decided(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// The standard-normal quantile `z` with `P(|Z| ≤ z) = confidence`.
pub fn two_sided_z(confidence: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    Normal::standard().inverse_cdf(0.5 + confidence / 2.0)
}

/// The log-normal interval of a subset-simulation estimate `p` with coefficient of variation
/// `cov` at `confidence`: `p·exp(±z·√ln(1 + δ²))`.
pub fn lognormal_interval(p: f64, cov: f64, confidence: f64) -> [f64; 2] {
    let s = (1.0 + cov * cov).ln().sqrt();
    let z = two_sided_z(confidence);
    [p * (-z * s).exp(), p * (z * s).exp()]
}

/// The factor on a subset simulation's samples per level that would decide an undecided
/// verdict: the CoV at which the log-normal interval just excludes `target` is
/// `δ* = √(exp((ln(target/p)/z)²) − 1)`, and the CoV falls like `1/√N`, so the factor is
/// `(δ/δ*)²`. `None` when `p = target` or `p = 0`.
pub fn subset_factor_to_decide(p: f64, cov: f64, target: f64, confidence: f64) -> Option<f64> {
    if !(p > 0.0 && target > 0.0 && cov > 0.0) || p == target {
        return None;
    }
    let z = two_sided_z(confidence);
    let d2 = ((target / p).ln() / z).powi(2).exp() - 1.0;
    (d2 > 0.0).then(|| cov * cov / d2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::clopper_pearson;

    #[test]
    fn outcomes_follow_the_interval_against_the_target() {
        assert_eq!(Outcome::of(0.0, 0.01, 0.01), Outcome::Pass);
        assert_eq!(Outcome::of(0.011, 0.02, 0.01), Outcome::Fail);
        assert_eq!(Outcome::of(0.005, 0.02, 0.01), Outcome::Undecided);
        assert_eq!(Outcome::of(0.01, 0.02, 0.01), Outcome::Undecided);
        use Outcome::*;
        assert_eq!(Outcome::all([Pass, Undecided, Pass]), Some(Undecided));
        assert_eq!(Outcome::all([Pass, Undecided, Fail]), Some(Fail));
        assert_eq!(Outcome::all([Pass, Pass]), Some(Pass));
        assert_eq!(Outcome::all([]), None);
    }

    #[test]
    fn zero_failures_decide_at_the_closed_form_count() {
        // k = 0: hi = 1 − (α/2)^(1/n) ≤ t ⇔ n ≥ ln(α/2)/ln(1 − t).
        for (t, conf) in [(0.01f64, 0.95f64), (1e-3, 0.95), (0.05, 0.9), (1e-4, 0.99)] {
            let alpha2: f64 = (1.0 - conf) / 2.0;
            let closed = (alpha2.ln() / (1.0 - t).ln()).ceil() as u64;
            assert_eq!(trials_to_decide(0.0, t, conf), Some(closed), "t {t}");
            // And the integer interval agrees: undecided one trial short, a pass at it.
            let at = clopper_pearson(0, closed, conf).unwrap();
            let short = clopper_pearson(0, closed - 1, conf).unwrap();
            assert!(at.hi <= t && short.hi > t, "t {t}: {at:?} {short:?}");
        }
        assert_eq!(trials_to_decide(0.0, 0.01, 0.95), Some(368));
    }

    #[test]
    fn the_count_to_decide_is_the_first_that_decides_by_brute_force() {
        for (p, t) in [(0.02, 0.05), (0.08, 0.05), (0.3, 0.2), (0.001, 0.01)] {
            let n = trials_to_decide(p, t, 0.95).unwrap();
            let decided = |m: u64| {
                let (lo, hi) =
                    crate::stats::proportion::clopper_pearson_real(p * m as f64, m as f64, 0.95)
                        .unwrap();
                Outcome::of(lo, hi, t) != Outcome::Undecided
            };
            assert!(decided(n) && !decided(n - 1), "p {p} t {t}: n {n}");
            // Brute force over every smaller count: none decides.
            assert!((1..n).all(|m| !decided(m)), "p {p} t {t}");
        }
        assert_eq!(trials_to_decide(0.05, 0.05, 0.95), None);
    }

    #[test]
    fn the_subset_factor_puts_the_interval_end_on_the_target() {
        let (p, cov, t, c) = (4.2e-6, 0.4, 1e-5, 0.95);
        let f = subset_factor_to_decide(p, cov, t, c).unwrap();
        let [_, hi] = lognormal_interval(p, cov / f.sqrt(), c);
        assert!((hi - t).abs() < 1e-12 * t, "{hi} vs {t}");
        // The study's own 95 % interval (z = 1.96) is the one `lognormal_interval` gives.
        let [lo, hi] = lognormal_interval(p, cov, 0.95);
        let s = (1.0f64 + cov * cov).ln().sqrt();
        assert!((hi / p - (1.959964 * s).exp()).abs() < 1e-5);
        assert!((lo * hi - p * p).abs() < 1e-20);
    }
}
