//! The verdicts of a run: every `[[spec]]` with a `max_probability`, under every controller,
//! by plain Monte Carlo and (for `estimate = "subset"` specs) by subset simulation
//! (`summary.json` → `summary.verdicts`, first on the console and in the report).

use crate::mc::subset::SubsetResult;
use crate::stats::verdict::{self, Outcome};
use crate::stats::{self, replicates};
use crate::study::{SpecLine, Study};
use serde::Serialize;

/// [`VerdictLine::estimator`] of plain Monte Carlo over the study's plants.
pub const MONTE_CARLO: &str = "monte carlo";
/// [`VerdictLine::estimator`] of a subset simulation.
pub const SUBSET: &str = "subset simulation";

/// One spec's verdict under one controller by one estimator.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct VerdictLine {
    pub controller: String,
    /// The spec's label.
    pub spec: String,
    pub metric: String,
    /// [`MONTE_CARLO`] or [`SUBSET`].
    pub estimator: &'static str,
    pub outcome: Outcome,
    /// The estimate of P(fail).
    pub probability: f64,
    /// Its two-sided interval at `confidence` (Clopper–Pearson; Korn–Graubard with noise
    /// replicates; log-normal for subset simulation). `None`: no interval (a subset estimate
    /// of 0), and the verdict is undecided.
    pub interval: Option<[f64; 2]>,
    /// `[[spec]] max_probability`: the P(fail) its user accepts.
    pub max_probability: f64,
    pub confidence: f64,
    /// For an undecided Monte Carlo verdict: the plants (samples) that would decide it at the
    /// observed rate (with noise replicates, at the observed design effect); for an undecided
    /// subset verdict: the samples per level. `None` when decided or when no count decides
    /// it (an estimate equal to the target).
    pub samples_to_decide: Option<u64>,
}

impl VerdictLine {
    /// "P(fail) ≤ 1 %" for a reader.
    pub fn target_text(&self) -> String {
        format!(
            "P(fail) ≤ {}",
            crate::report::format::prob(self.max_probability)
        )
    }

    /// "5.2 % [3.908 %, 6.764 %]" for a reader.
    pub fn estimate_text(&self) -> String {
        use crate::report::format::prob;
        format!(
            "{} {}",
            prob(self.probability),
            self.interval
                .map_or("(no interval)".into(), |[lo, hi]| format!(
                    "[{}, {}]",
                    prob(lo),
                    prob(hi)
                ))
        )
    }

    /// What would decide an undecided verdict, for a reader ("" when decided).
    pub fn to_decide_text(&self, samples: usize) -> String {
        match (self.outcome, self.samples_to_decide) {
            (Outcome::Undecided, Some(n)) if self.estimator == MONTE_CARLO => format!(
                "about {} samples would decide it at the observed rate ({samples} run)",
                crate::report::format::count(n)
            ),
            (Outcome::Undecided, Some(n)) => format!(
                "about {} samples per level would decide it at the observed CoV",
                crate::report::format::count(n)
            ),
            (Outcome::Undecided, None) if self.interval.is_none() => {
                "no failing plant was found: raise samples_per_level".into()
            }
            (Outcome::Undecided, None) => {
                "the estimate equals the target: no sample count decides it".into()
            }
            _ => String::new(),
        }
    }
}

/// The Monte Carlo verdict of `spec` (if it has a target and is not a subset-simulation
/// spec, whose verdict is its subset estimate's: the estimator its user chose) from each
/// run's failure flag (`failed[k]`, sample-major with `replicates` runs per plant).
pub fn monte_carlo(
    controller: &str,
    spec: &SpecLine,
    failed: &[bool],
    replicates: usize,
) -> Option<VerdictLine> {
    if spec.subset.is_some() {
        return None;
    }
    let target = spec.max_probability?;
    let c = spec.confidence;
    let (p, lo, hi, design) = if replicates < 2 {
        let k = failed.iter().filter(|&&f| f).count() as u64;
        let p = stats::clopper_pearson(k, failed.len() as u64, c)?;
        (p.p_hat, p.lo, p.hi, 1.0)
    } else {
        let per = replicates::plant_failures(failed, replicates);
        let cp = replicates::clustered_proportion(&per, c)?;
        // Plants per effective independent unit.
        (
            cp.overall.p_hat,
            cp.overall.lo,
            cp.overall.hi,
            cp.plants as f64 / cp.effective_n,
        )
    };
    let outcome = Outcome::of(lo, hi, target);
    let samples_to_decide = (outcome == Outcome::Undecided)
        .then(|| verdict::trials_to_decide(p, target, c))
        .flatten()
        .map(|n| (n as f64 * design).ceil() as u64);
    Some(VerdictLine {
        controller: controller.into(),
        spec: spec.label.clone(),
        metric: spec.metric.clone(),
        estimator: MONTE_CARLO,
        outcome,
        probability: p,
        interval: Some([lo, hi]),
        max_probability: target,
        confidence: c,
        samples_to_decide,
    })
}

/// The subset-simulation verdict of `r` against its spec's target (if it has one).
pub fn subset(study: &Study, r: &SubsetResult) -> Option<VerdictLine> {
    let spec = study
        .specs
        .iter()
        .find(|s| s.label == r.spec && s.metric == r.metric && s.subset.is_some())?;
    let target = spec.max_probability?;
    let c = spec.confidence;
    let p = r.estimate.probability;
    let interval = r
        .estimate
        .cov
        .filter(|_| p > 0.0)
        .map(|d| verdict::lognormal_interval(p, d, c));
    let outcome = interval.map_or(Outcome::Undecided, |[lo, hi]| Outcome::of(lo, hi, target));
    let samples_to_decide = match (outcome, r.estimate.cov) {
        (Outcome::Undecided, Some(d)) => verdict::subset_factor_to_decide(p, d, target, c)
            .map(|f| (f * r.config.samples_per_level as f64).ceil() as u64),
        _ => None,
    };
    Some(VerdictLine {
        controller: r.controller.clone(),
        spec: r.spec.clone(),
        metric: r.metric.clone(),
        estimator: SUBSET,
        outcome,
        probability: p,
        interval,
        max_probability: target,
        confidence: c,
        samples_to_decide,
    })
}
