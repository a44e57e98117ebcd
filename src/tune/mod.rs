//! Tuning the fuzzy and robust gains at scale: the engine of `afsmc tune`.
//!
//! A tune study ([`TuneStudy`], parsed by [`TuneStudy::from_toml`]) is a robustness study
//! plus a `[tune]` section: a search space over Λ, A, γ, ε, η, μ̂(0), the fuzzy centre scale
//! and width σ and the initial consequent magnitude θ0; an objective (a statistic of a
//! metric over the plants); constraints; and the search budget (see [`spec`]).
//!
//! [`crate::run::tune::tune`] samples the study's plants once ([`plants_of`]), then searches
//! with [`search`]'s parts: round 1 a Latin hypercube over the space, later rounds an
//! elite-box refinement (`optimizer = "lhs"`) or CMA-ES generations ([`cmaes`],
//! `optimizer = "cmaes"`), every candidate on the same plants in one batch per round
//! (`candidates × plants` entries, one controller per entry, so a GPU backend runs a whole
//! round in one dispatch). Candidates whose `dt·λ_fast` on the worst sampled plant
//! (smallest `λ_min(M)`, or the model arm if that is smaller) exceeds
//! [`STEP_LIMIT`](crate::tune::search::STEP_LIMIT) (the accuracy bound) are excluded before
//! running and counted. The winner (best objective among the feasible) is then validated
//! against the base `[controller]` gains on fresh plants (`validation_seed`; each side
//! scored by [`side`], its failure probabilities by [`failures`]). Everything a run produced
//! is a [`TuneResult`]; its report is [`crate::report::tune`]. The loop over the rounds and
//! the validation run ([`crate::run::tune::search`], [`crate::run::tune::validate`]) live
//! with the command in [`crate::run::tune`], which writes the files: they log and state
//! their results in the report's units.

pub mod cmaes;
pub mod search;
pub mod spec;

#[cfg(test)]
mod tests;

pub use search::{Candidate, Eval};
pub use spec::{
    Axis, Constraint, Criterion, Optimizer, Scale, Space, Statistic, TuneSettings, TuneStudy, DIMS,
};

use crate::control::GainSpec;
use crate::model::PlantSpec;
use crate::sim::Metrics;
use crate::stats::{self, PairedDiff, Proportion};
use serde::Serialize;

/// The schema tag of the tune `summary.json`.
pub const TUNE_SCHEMA: &str = "afsmc.tune/1";

/// One round of the search.
#[derive(Debug, Clone, Serialize)]
pub struct RoundInfo {
    pub round: usize,
    pub drawn: usize,
    pub step_excluded: usize,
    pub evaluated: usize,
    pub feasible: usize,
    /// The box the round was drawn in (unit coordinates of the searched dimensions; for a
    /// CMA-ES generation the bounding box of its clipped offspring).
    pub box_lo: Vec<f64>,
    pub box_hi: Vec<f64>,
    pub best_objective: f64,
    /// The step size σ a CMA-ES generation was drawn with (unit coordinates); absent for
    /// Latin-hypercube rounds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma: Option<f64>,
    pub seconds: f64,
}

/// A failure probability with its Clopper–Pearson 95 % interval.
#[derive(Debug, Clone, Serialize)]
pub struct FailureStat {
    pub label: String,
    pub failures: u64,
    pub probability: Option<Proportion>,
}

/// One side (tuned or base) of the validation.
#[derive(Debug, Clone, Serialize)]
pub struct ValidationSide {
    pub name: String,
    pub gains: GainSpec,
    pub objective: f64,
    pub constraint_values: Vec<f64>,
    pub constraint_ok: Vec<bool>,
    pub diverged: usize,
    pub failures: Vec<FailureStat>,
    /// `dt·λ_fast` on the worst validation plant.
    pub step_h: f64,
    /// The control rate it ran at, Hz (`None` in continuous mode): the study's, or the
    /// winner's searched `control_rate`.
    pub control_rate: Option<f64>,
}

/// The winner against the base gains on fresh plants.
#[derive(Debug, Clone, Serialize)]
pub struct Validation {
    pub seed: u64,
    pub samples: usize,
    pub tuned: ValidationSide,
    pub base: ValidationSide,
    /// Paired statistics of `tuned − base` on the objective metric over the plants where
    /// neither diverged (negative = the tuned gains are better).
    pub difference: Option<PairedDiff>,
    /// One sentence: better / worse / no significant difference, with the interval.
    pub verdict: String,
    pub warnings: Vec<String>,
}

/// Everything a tune run produced (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct TuneResult {
    pub schema: &'static str,
    pub study: String,
    pub backend: String,
    pub seconds: f64,
    pub plants: usize,
    pub seed: u64,
    pub settings: TuneSettings,
    pub base_gains: GainSpec,
    /// Every candidate drawn, in id order.
    pub candidates: Vec<Candidate>,
    /// Candidate indices (= ids), best first.
    pub ranking: Vec<usize>,
    pub rounds: Vec<RoundInfo>,
    pub step_excluded: usize,
    pub evaluated: usize,
    /// Evaluated candidates that miss at least one constraint.
    pub constraint_excluded: usize,
    /// Per constraint: evaluated candidates that miss it.
    pub constraint_misses: Vec<usize>,
    /// The winner's id.
    pub winner: usize,
    pub winner_feasible: bool,
    pub validation: Validation,
    /// The search and validation plants (not in `summary.json`).
    #[serde(skip)]
    pub search_plants: Vec<PlantSpec>,
    #[serde(skip)]
    pub validation_plants: Vec<PlantSpec>,
    /// Which afsmc, when, on which backend, from which command line.
    pub provenance: crate::results::provenance::Provenance,
}

impl TuneResult {
    pub fn winner(&self) -> &Candidate {
        &self.candidates[self.winner]
    }

    /// The study file the run writes with the winner's gains: `tuned.toml` when the winner
    /// meets every constraint, `best-infeasible.toml` when no candidate does (the
    /// least-violating one, not a design to use).
    pub fn study_file(&self) -> &'static str {
        if self.winner_feasible {
            TUNED_FILE
        } else {
            INFEASIBLE_FILE
        }
    }
}

/// The winner's study file when it is feasible.
pub const TUNED_FILE: &str = "tuned.toml";
/// The least-violating candidate's study file when no candidate is feasible.
pub const INFEASIBLE_FILE: &str = "best-infeasible.toml";
/// `afsmc tune`'s exit code when no candidate meets every constraint.
pub const EXIT_INFEASIBLE: i32 = 3;

/// Sampled, validated plants of `study` for `n` samples with `seed`: `n × R` runs with
/// `[monte_carlo] noise_replicates = R` (sample-major, each replicate its own noise).
pub fn plants_of(
    study: &crate::study::Study,
    n: usize,
    seed: u64,
) -> anyhow::Result<Vec<PlantSpec>> {
    let mut s = study.clone();
    s.seed = seed;
    s.samples = n;
    let rows = s.sample_matrix(n);
    // With noise replicates each sample is R runs (same parameters, own noise), so the
    // objective and the constraints are statistics over plants and noise together.
    let plants: Vec<PlantSpec> = rows
        .iter()
        .enumerate()
        .flat_map(|(i, r)| s.run_plants(i, r))
        .collect();
    for (k, p) in plants.iter().enumerate() {
        p.validate(&format!("sample {} (seed {seed})", k / s.replicates.max(1)))
            .map_err(anyhow::Error::msg)?;
    }
    Ok(plants)
}

/// The failure probabilities of one side of the validation: divergence, every `[[spec]]`
/// line and the objective's own threshold.
pub fn failures(study: &TuneStudy, recs: &[Metrics]) -> Vec<FailureStat> {
    let n = recs.len() as u64;
    // With noise replicates the runs come in plants of R (sample-major, [`plants_of`]): the
    // interval counts a plant, not a run, as the independent unit (Korn–Graubard); without,
    // it is Clopper–Pearson.
    let reps = study.study.replicates.max(1);
    let interval = |fails: &dyn Fn(&Metrics) -> bool| -> Option<Proportion> {
        let failed: Vec<bool> = recs.iter().map(fails).collect();
        if reps == 1 {
            let k = failed.iter().filter(|&&f| f).count() as u64;
            return stats::clopper_pearson(k, n, 0.95);
        }
        let per = stats::replicates::plant_failures(&failed, reps);
        stats::replicates::clustered_proportion(&per, 0.95).map(|c| c.overall)
    };
    let mut v = vec![];
    let div = recs.iter().filter(|m| m.diverged).count() as u64;
    v.push(FailureStat {
        label: "diverged".into(),
        failures: div,
        probability: interval(&|m| m.diverged),
    });
    // Every [[spec]] (either bound) and the objective's own threshold (an upper
    // bound), each counted by `SpecLine::fails` (a diverged plant fails every line).
    let mut lines: Vec<crate::study::SpecLine> = study.study.specs.clone();
    let o = &study.tune.objective;
    if let (Statistic::Failure, Some(th)) = (o.statistic, o.threshold) {
        if !lines
            .iter()
            .any(|l| l.metric == o.metric && l.min.is_none() && l.max == Some(th))
        {
            lines.push(crate::study::SpecLine {
                metric: o.metric.clone(),
                min: None,
                max: Some(th),
                label: format!("{} ≤ {th}", o.metric),
                max_probability: None,
                confidence: crate::study::DEFAULT_CONFIDENCE,
                subset: None,
            });
        }
    }
    for l in lines {
        let fails = |m: &Metrics| m.diverged || l.fails(m.get(&l.metric));
        let k = recs.iter().filter(|m| fails(m)).count() as u64;
        v.push(FailureStat {
            label: l.label.clone(),
            failures: k,
            probability: interval(&fails),
        });
    }
    v
}

/// One side (tuned or base) of the validation, from its records on the validation plants.
pub fn side(
    study: &TuneStudy,
    name: &str,
    gains: GainSpec,
    recs: &[Metrics],
    step_h: f64,
    control_rate: Option<f64>,
) -> ValidationSide {
    let e = search::evaluate(study, recs);
    ValidationSide {
        name: name.into(),
        gains,
        objective: e.objective,
        constraint_values: e.constraint_values,
        constraint_ok: e.constraint_ok,
        diverged: e.diverged,
        failures: failures(study, recs),
        step_h,
        control_rate,
    }
}
