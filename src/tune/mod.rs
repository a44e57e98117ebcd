//! Tuning the fuzzy and robust gains at scale (`afsmc tune`).
//!
//! A tune study ([`TuneStudy`], parsed by [`TuneStudy::from_toml`]) is a robustness study
//! plus a `[tune]` section: a search space over Λ, A, γ, ε, η, μ̂(0), the fuzzy centre scale
//! and width σ and the initial consequent magnitude θ0; an objective (a statistic of a
//! metric over the plants); constraints; and the search budget (see [`spec`]).
//!
//! [`tune`] samples the study's plants once, then searches ([`search`]): round 1 a Latin
//! hypercube over the space, later rounds an elite-box refinement, every candidate on the
//! same plants in one batch per round (`candidates × plants` entries, one controller per
//! entry, so a GPU backend runs a whole round in one dispatch). Candidates whose
//! `dt·λ_fast` on the worst sampled plant (smallest `λ_min(M)`, or the model arm if that is
//! smaller) exceeds [`STEP_LIMIT`](crate::tune::search::STEP_LIMIT) (the accuracy bound) are excluded before running
//! and counted. The winner (best objective among the feasible) is then validated against
//! the base `[controller]` gains on fresh plants (`validation_seed`), and everything is
//! written to `out/` as one set: `report.md`, `report.html` (self-contained), `figures/pareto.svg/.png`,
//! `candidates.csv`, `tuned.toml` (a ready-to-run study with the winner's gains) and
//! `summary.json`.

pub mod report;
pub mod search;
pub mod spec;

#[cfg(test)]
mod tests;

pub use search::{Candidate, Eval};
pub use spec::{
    Axis, Constraint, Criterion, Scale, Space, Statistic, TuneSettings, TuneStudy, DIMS,
};

use crate::control::GainSpec;
use crate::model::PlantSpec;
use crate::sim::{Backend, Metrics};
use crate::stats::{self, PairedDiff, Proportion};
use search::{
    design_seed, evaluate, lhs_box, make_candidates, mark_pareto, rank_order, refine_box, run_grid,
};
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;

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
    /// The box the round was drawn in (unit coordinates of the searched dimensions).
    pub box_lo: Vec<f64>,
    pub box_hi: Vec<f64>,
    pub best_objective: f64,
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
}

/// Sampled, validated plants of `study` for `n` samples with `seed`.
fn plants_of(study: &crate::study::Study, n: usize, seed: u64) -> anyhow::Result<Vec<PlantSpec>> {
    let mut s = study.clone();
    s.seed = seed;
    s.samples = n;
    let rows = s.sample_matrix(n);
    let plants: Vec<PlantSpec> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| s.plant(i, r))
        .collect();
    for (i, p) in plants.iter().enumerate() {
        p.validate(&format!("sample {i} (seed {seed})"))
            .map_err(anyhow::Error::msg)?;
    }
    Ok(plants)
}

/// Run the search only (no validation, no files): the candidates, ranking and rounds.
/// `progress(done, total)` counts plant-steps of the search.
pub fn search(
    study: &TuneStudy,
    plants: &[PlantSpec],
    backend: &dyn Backend,
    progress: &(dyn Fn(u64, u64) + Sync),
    log: &dyn Fn(&str),
) -> anyhow::Result<(Vec<Candidate>, Vec<RoundInfo>)> {
    let t = &study.tune;
    let s = &study.study;
    let reference = Arc::new(
        s.reference()
            .map_err(|e| anyhow::anyhow!("reference: {e}"))?,
    );
    let worst = search::worst_arm(s, plants);
    let nd = t.space.searched().len();
    let steps = s.sim.steps;
    let per_cand = plants.len() as u64 * steps;
    let total = per_cand * (t.candidates + (t.rounds - 1) * t.refine_candidates) as u64;
    let mut done = 0u64;
    let mut cands: Vec<Candidate> = vec![];
    let mut rounds = vec![];
    let (mut lo, mut hi) = (vec![0.0; nd], vec![1.0; nd]);
    for r in 1..=t.rounds {
        let t0 = std::time::Instant::now();
        if r > 1 {
            let order = rank_order(&cands);
            let n_eval = cands.iter().filter(|c| c.eval.is_some()).count();
            let n_elite = ((t.keep * n_eval as f64).ceil() as usize).clamp(1.min(n_eval), n_eval);
            let elite: Vec<&Candidate> = order.iter().take(n_elite).map(|&i| &cands[i]).collect();
            (lo, hi) = refine_box(&t.space, &elite, &lo, &hi);
        }
        let n = if r == 1 {
            t.candidates
        } else {
            t.refine_candidates
        };
        let pts = lhs_box(n, &lo, &hi, design_seed(s.seed, r));
        let mut new = make_candidates(study, &pts, r, cands.len(), &worst);
        let run_idx: Vec<usize> = (0..new.len()).filter(|&i| !new[i].step_excluded).collect();
        let excluded = new.len() - run_idx.len();
        done += excluded as u64 * per_cand;
        progress(done, total);
        log(&format!(
            "round {r}/{}: {} candidates × {} plants ({} excluded by the step bound dt·λ_fast > {})",
            t.rounds,
            run_idx.len(),
            plants.len(),
            excluded,
            crate::tune::search::STEP_LIMIT
        ));
        let gains: Vec<GainSpec> = run_idx.iter().map(|&i| new[i].gains).collect();
        let base_done = done;
        let recs = run_grid(s, backend, &gains, plants, reference.clone(), &|d| {
            progress(base_done + d, total)
        })?;
        done += run_idx.len() as u64 * per_cand;
        for (k, &i) in run_idx.iter().enumerate() {
            new[i].eval = Some(evaluate(study, &recs[k]));
        }
        let feasible = new.iter().filter(|c| c.feasible()).count();
        let best = new
            .iter()
            .filter(|c| c.feasible())
            .filter_map(|c| c.eval.as_ref().map(|e| e.objective))
            .fold(f64::INFINITY, f64::min);
        log(&format!(
            "round {r}: {feasible} feasible, best objective {}",
            report::crit_val(&study.tune.objective, best)
        ));
        rounds.push(RoundInfo {
            round: r,
            drawn: new.len(),
            step_excluded: excluded,
            evaluated: run_idx.len(),
            feasible,
            box_lo: lo.clone(),
            box_hi: hi.clone(),
            best_objective: best,
            seconds: t0.elapsed().as_secs_f64(),
        });
        cands.extend(new);
    }
    mark_pareto(&mut cands);
    Ok((cands, rounds))
}

fn failures(study: &TuneStudy, recs: &[Metrics]) -> Vec<FailureStat> {
    let n = recs.len() as u64;
    let mut v = vec![];
    let div = recs.iter().filter(|m| m.diverged).count() as u64;
    v.push(FailureStat {
        label: "diverged".into(),
        failures: div,
        probability: stats::clopper_pearson(div, n, 0.95),
    });
    // Every [[spec]] (either bound, issue 10) and the objective's own threshold (an upper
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
                subset: None,
            });
        }
    }
    for l in lines {
        let k = recs
            .iter()
            .filter(|m| m.diverged || l.fails(m.get(&l.metric)))
            .count() as u64;
        v.push(FailureStat {
            label: l.label,
            failures: k,
            probability: stats::clopper_pearson(k, n, 0.95),
        });
    }
    v
}

fn side(
    study: &TuneStudy,
    name: &str,
    gains: GainSpec,
    recs: &[Metrics],
    step_h: f64,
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
    }
}

/// Validate `tuned` against the study's base gains on `plants` (fresh ones).
pub fn validate(
    study: &TuneStudy,
    tuned: GainSpec,
    plants: &[PlantSpec],
    backend: &dyn Backend,
    progress: &(dyn Fn(u64) + Sync),
) -> anyhow::Result<Validation> {
    let s = &study.study;
    let base = s.controllers[0].gains;
    let reference = Arc::new(
        s.reference()
            .map_err(|e| anyhow::anyhow!("reference: {e}"))?,
    );
    let recs = run_grid(s, backend, &[tuned, base], plants, reference, progress)?;
    let worst = search::worst_arm(s, plants);
    let (ht, _) = search::step_bound(s, &tuned, &worst);
    let (hb, xb) = search::step_bound(s, &base, &worst);
    let mut warnings = vec![];
    if xb {
        warnings.push(format!(
            "the base gains have dt·λ_fast = {hb:.2} > {} on the worst validation plant: their results there are not converged",
            crate::tune::search::STEP_LIMIT
        ));
    }
    let metric = &study.tune.objective.metric;
    let both: Vec<usize> = (0..plants.len())
        .filter(|&i| !recs[0][i].diverged && !recs[1][i].diverged)
        .collect();
    let a: Vec<f64> = both
        .iter()
        .map(|&i| recs[0][i].get(metric).unwrap_or(f64::NAN))
        .collect();
    let b: Vec<f64> = both
        .iter()
        .map(|&i| recs[1][i].get(metric).unwrap_or(f64::NAN))
        .collect();
    let difference = stats::paired_difference(&a, &b);
    let tuned_side = side(study, "tuned", tuned, &recs[0], ht);
    let base_side = side(study, "base", base, &recs[1], hb);
    let ol = study.tune.objective.label();
    let verdict = match &difference {
        None => format!(
            "no paired comparison of {metric} possible ({} plants where neither diverged)",
            both.len()
        ),
        Some(d) => {
            // In the run report's units (mm, mrad, N·m, %), as the tune report prints them.
            let mu = |x: f64| crate::report::format::mval_u(metric, x);
            let ov = |x: f64| report::crit_val(&study.tune.objective, x);
            let ci = format!(
                "mean difference tuned − base {}, 95 % CI [{}, {}], n = {}",
                mu(d.mean),
                mu(d.ci95[0]),
                mu(d.ci95[1]),
                d.n
            );
            let stat = format!(
                "{ol}: tuned {} vs base {}",
                ov(tuned_side.objective),
                ov(base_side.objective)
            );
            if d.ci95[1] < 0.0 {
                format!("The tuned gains beat the base gains on {metric} on held-out plants ({ci}; {stat}).")
            } else if d.ci95[0] > 0.0 {
                format!("The tuned gains are worse than the base gains on {metric} on held-out plants ({ci}; {stat}).")
            } else {
                format!("No significant difference on {metric} on held-out plants ({ci}; {stat}).")
            }
        }
    };
    Ok(Validation {
        seed: study.tune.validation_seed,
        samples: plants.len(),
        tuned: tuned_side,
        base: base_side,
        difference,
        verdict,
        warnings,
    })
}

/// Tune the gains of `study` on `backend` and write the report into `out/` (checked before
/// any work; written into a staging folder swapped in as one set at the end). `progress(done, total)` counts plant-steps (search and validation);
/// `log` gets one line per stage.
pub fn tune(
    study: &TuneStudy,
    backend: &dyn Backend,
    out: &Path,
    progress: &(dyn Fn(u64, u64) + Sync),
    log: &dyn Fn(&str),
) -> anyhow::Result<TuneResult> {
    let t0 = std::time::Instant::now();
    // Before any work: `out` can take the report; the folder is built beside it and swapped
    // in as one set at the end (report/outdir.rs), as `run` does.
    let staged = crate::run::outdir::Staged::begin(out)?;
    let s = &study.study;
    let t = &study.tune;
    let plants = plants_of(s, s.samples, s.seed)?;
    let vplants = plants_of(s, t.validation_samples, t.validation_seed)?;
    let steps = s.sim.steps;
    let search_total =
        plants.len() as u64 * steps * (t.candidates + (t.rounds - 1) * t.refine_candidates) as u64;
    let val_total = 2 * vplants.len() as u64 * steps;
    let total = search_total + val_total;
    log(&format!(
        "tune '{}': {} plants (seed {}), {} rounds, {} + {}×{} candidates, backend {}",
        s.name,
        plants.len(),
        s.seed,
        t.rounds,
        t.candidates,
        t.rounds - 1,
        t.refine_candidates,
        backend.name()
    ));
    let (candidates, rounds) = search(study, &plants, backend, &|d, _| progress(d, total), log)?;
    let ranking = rank_order(&candidates);
    let evaluated = candidates.iter().filter(|c| c.eval.is_some()).count();
    let step_excluded = candidates.iter().filter(|c| c.step_excluded).count();
    anyhow::ensure!(
        evaluated > 0,
        "no candidate could be run: all {} exceed the step bound dt·λ_fast ≤ {} on the worst plant (narrow the space or lower sim.dt)",
        candidates.len(),
        crate::tune::search::STEP_LIMIT
    );
    let constraint_excluded = candidates
        .iter()
        .filter(|c| c.eval.as_ref().is_some_and(|e| !e.feasible))
        .count();
    let constraint_misses = (0..t.constraints.len())
        .map(|k| {
            candidates
                .iter()
                .filter(|c| c.eval.as_ref().is_some_and(|e| !e.constraint_ok[k]))
                .count()
        })
        .collect();
    let winner = ranking[0];
    let winner_feasible = candidates[winner].feasible();
    if !winner_feasible {
        log("warning: no candidate meets every constraint; the winner is the least-violating one");
    }
    log(&format!(
        "validating the winner (candidate {winner}) against the base gains on {} fresh plants (seed {})",
        vplants.len(),
        t.validation_seed
    ));
    let mut validation = validate(study, candidates[winner].gains, &vplants, backend, &|d| {
        progress(search_total + d, total)
    })?;
    let wh = candidates[winner].step_h;
    if wh > crate::sim::stability::ACCURATE {
        validation.warnings.push(format!(
            "the winner's dt·λ_fast = {wh:.2} on the worst search plant is above {} (stable, not converged): \
             check tuned.toml at dt/2 (`afsmc check-step`) before trusting its numbers",
            crate::sim::stability::ACCURATE
        ));
    }
    log(&validation.verdict);
    for w in &validation.warnings {
        log(&format!("warning: {w}"));
    }
    let result = TuneResult {
        schema: TUNE_SCHEMA,
        study: s.name.clone(),
        backend: backend.name(),
        provenance: crate::results::provenance::Provenance::collect(&backend.name()),
        seconds: t0.elapsed().as_secs_f64(),
        plants: plants.len(),
        seed: s.seed,
        settings: t.clone(),
        base_gains: s.controllers[0].gains,
        candidates,
        ranking,
        rounds,
        step_excluded,
        evaluated,
        constraint_excluded,
        constraint_misses,
        winner,
        winner_feasible,
        validation,
        search_plants: plants,
        validation_plants: vplants,
    };
    report::write_all(study, &result, staged.dir())?;
    staged.commit()?;
    log(&format!("wrote {}", out.display()));
    Ok(result)
}
