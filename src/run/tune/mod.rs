//! `afsmc tune` end to end: check `--out`, sample the search and validation plants, run the
//! search rounds and the validation on a backend (with their log lines), and write the
//! files of the run — `report.md`, `report.html` (self-contained, one document of
//! [`crate::report::tune`]), `figures/pareto.svg/.png`, `candidates.csv`, `tuned.toml` (a
//! ready-to-run study with the winner's gains) and `summary.json` — each atomically into a
//! staging folder swapped in as one set at the end ([`crate::run::outdir`]).

use crate::atomic::write_atomic_str;
use crate::control::GainSpec;
use crate::model::PlantSpec;
use crate::render::doc::{render_html, render_md, FigOut};
use crate::render::plot;
use crate::report::tune::{crit_val, pareto_figure, report, tuned_toml, PARETO_STEM};
use crate::sim::{Backend, Metrics};
use crate::stats;
use crate::study::Study;
use crate::tune::cmaes::{self, Cmaes};
use crate::tune::search::{
    self, bounding_box, cmaes_start, design_seed, evaluate, lhs_box, make_candidates, mark_pareto,
    rank_order, refine_box, run_grid,
};
use crate::tune::spec::Sensor;
use crate::tune::{
    plants_of, side, Candidate, Optimizer, RoundInfo, TuneResult, TuneStudy, Validation,
    TUNE_SCHEMA,
};
use anyhow::Context;
use std::collections::HashMap;
use std::fmt::Write;
use std::path::Path;
use std::sync::Arc;

#[cfg(test)]
mod tests;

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
    // The CMA-ES run of `optimizer = "cmaes"`, started after round 1.
    let mut es: Option<Cmaes> = None;
    for r in 1..=t.rounds {
        let t0 = std::time::Instant::now();
        let n = if r == 1 {
            t.candidates
        } else {
            t.refine_candidates
        };
        // The round's unit points; for CMA-ES also the unclipped offspring the update needs.
        let mut offspring = None;
        let pts = match (r, t.optimizer) {
            (1, _) => lhs_box(n, &lo, &hi, design_seed(s.seed, r)),
            (_, Optimizer::Lhs) => {
                let order = rank_order(&cands);
                let n_eval = cands.iter().filter(|c| c.eval.is_some()).count();
                let n_elite =
                    ((t.keep * n_eval as f64).ceil() as usize).clamp(1.min(n_eval), n_eval);
                let elite: Vec<&Candidate> =
                    order.iter().take(n_elite).map(|&i| &cands[i]).collect();
                (lo, hi) = refine_box(&t.space, &elite, &lo, &hi);
                lhs_box(n, &lo, &hi, design_seed(s.seed, r))
            }
            (_, Optimizer::Cmaes) => {
                let es = es.get_or_insert_with(|| {
                    Cmaes::new(&cmaes_start(&t.space, &cands), cmaes::SIGMA0, n)
                });
                let xs = es.ask(design_seed(s.seed, r));
                let pts: Vec<Vec<f64>> = xs.iter().map(|x| cmaes::clip(x)).collect();
                (lo, hi) = bounding_box(&pts);
                offspring = Some(xs);
                pts
            }
        };
        let sigma = offspring.as_ref().and(es.as_ref()).map(|e| e.sigma());
        let mut new = make_candidates(study, &pts, r, cands.len(), &worst);
        let run_idx: Vec<usize> = (0..new.len()).filter(|&i| !new[i].step_excluded).collect();
        let excluded = new.len() - run_idx.len();
        done += excluded as u64 * per_cand;
        progress(done, total);
        let (rule, limit) = search::step_rule(s);
        log(&format!(
            "round {r}/{}: {} candidates × {} runs ({} excluded by the step bound {rule} > {limit})",
            t.rounds,
            run_idx.len(),
            plants.len(),
            excluded,
        ));
        let gains: Vec<GainSpec> = run_idx.iter().map(|&i| new[i].gains).collect();
        let sensors: Vec<Sensor> = run_idx.iter().map(|&i| new[i].sensor.clone()).collect();
        let base_done = done;
        let recs = run_grid(
            s,
            backend,
            &gains,
            &sensors,
            plants,
            reference.clone(),
            &|d| progress(base_done + d, total),
        )?;
        done += run_idx.len() as u64 * per_cand;
        for (k, &i) in run_idx.iter().enumerate() {
            new[i].eval = Some(evaluate(study, &recs[k]));
        }
        // CMA-ES learns from this generation alone (a generation nothing of which could be
        // run leaves the distribution as it was; the next one is drawn afresh).
        if let (Some(xs), Some(es)) = (&offspring, es.as_mut()) {
            if new.iter().any(|c| c.eval.is_some()) {
                let order = cmaes::penalized_order(xs, &rank_order(&new), es.sigma());
                es.tell(xs, &order);
            }
        }
        let feasible = new.iter().filter(|c| c.feasible()).count();
        let best = new
            .iter()
            .filter(|c| c.feasible())
            .filter_map(|c| c.eval.as_ref().map(|e| e.objective))
            .fold(f64::INFINITY, f64::min);
        log(&format!(
            "round {r}: {feasible} feasible, best objective {}{}",
            crit_val(&study.tune.objective, best),
            sigma.map_or(String::new(), |x| format!(" (CMA-ES σ = {x:.3})"))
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
            sigma,
            seconds: t0.elapsed().as_secs_f64(),
        });
        cands.extend(new);
    }
    mark_pareto(&mut cands);
    Ok((cands, rounds))
}

/// Validate `tuned` (with its velocity cut-off, if searched) against the study's base gains
/// on `plants` (fresh ones).
pub fn validate(
    study: &TuneStudy,
    tuned: GainSpec,
    tuned_sensor: &Sensor,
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
    let recs = run_grid(
        s,
        backend,
        &[tuned, base],
        &[tuned_sensor.clone(), Sensor::new()],
        plants,
        reference,
        progress,
    )?;
    let worst = search::worst_arm(s, plants);
    let (ht, _) = search::step_bound(s, &tuned, tuned_sensor, &worst);
    let (hb, xb) = search::step_bound(s, &base, &Sensor::new(), &worst);
    let mut warnings = vec![];
    if xb {
        let (rule, limit) = search::step_rule(s);
        warnings.push(format!(
            "the base gains have {rule} = {hb:.2} > {limit} on the worst validation plant: their results there are not converged{}",
            if rule == "T_c·λ_fast" { " (the sampled loop is likely unstable)" } else { "" }
        ));
    }
    let metric = &study.tune.objective.metric;
    // Paired by plant: with noise replicates the unit is the plant (its R runs, sample-major,
    // averaged), as the clustered intervals count it; a plant with a diverged run on either
    // side is left out.
    let reps = study.study.replicates.max(1);
    let both: Vec<usize> = (0..plants.len() / reps)
        .filter(|&j| {
            (j * reps..(j + 1) * reps).all(|i| !recs[0][i].diverged && !recs[1][i].diverged)
        })
        .collect();
    let plant_mean = |side: &[Metrics], j: usize| {
        (j * reps..(j + 1) * reps)
            .map(|i| side[i].get(metric).unwrap_or(f64::NAN))
            .sum::<f64>()
            / reps as f64
    };
    let a: Vec<f64> = both.iter().map(|&j| plant_mean(&recs[0], j)).collect();
    let b: Vec<f64> = both.iter().map(|&j| plant_mean(&recs[1], j)).collect();
    let difference = stats::paired_difference(&a, &b);
    let (rt, rb) = (
        search::at_rate(s, tuned_sensor).sim.control_rate,
        s.sim.control_rate,
    );
    let tuned_side = side(study, "tuned", tuned, &recs[0], ht, rt);
    let base_side = side(study, "base", base, &recs[1], hb, rb);
    // Each side at its own rate: say so where they differ.
    let rates = match (rt, rb) {
        (Some(a), Some(b)) if a != b => format!(
            " The tuned design runs at {} Hz, the base at {} Hz.",
            crate::tune::spec::hz(a),
            crate::tune::spec::hz(b)
        ),
        _ => String::new(),
    };
    let ol = study.tune.objective.label();
    let verdict = match &difference {
        None => format!(
            "no paired comparison of {metric} possible ({} plants where neither diverged)",
            both.len()
        ),
        Some(d) => {
            // In the run report's units (mm, mrad, N·m, %), as the tune report prints them.
            let mu = |x: f64| crate::report::format::mval_u(metric, x);
            let ov = |x: f64| crit_val(&study.tune.objective, x);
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
    } + &rates;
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
/// any work; written into a staging folder swapped in as one set at the end).
/// `progress(done, total)` counts plant-steps (search and validation); `log` gets one line
/// per stage.
pub fn tune(
    study: &TuneStudy,
    backend: &dyn Backend,
    out: &Path,
    progress: &(dyn Fn(u64, u64) + Sync),
    log: &dyn Fn(&str),
) -> anyhow::Result<TuneResult> {
    let t0 = std::time::Instant::now();
    // Before any work: `out` can take the report; the folder is built beside it and swapped
    // in as one set at the end (run/outdir.rs), as `run` does.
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
    let (rule, limit) = search::step_rule(s);
    anyhow::ensure!(
        evaluated > 0,
        "no candidate could be run: all {} exceed the step bound {rule} ≤ {limit} on the worst plant (narrow the space, or lower {})",
        candidates.len(),
        if rule == "dt·λ_fast" { "sim.dt" } else { "the control period (raise sim.control_rate)" }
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
    let (wg, wc) = (candidates[winner].gains, candidates[winner].sensor.clone());
    let mut validation = validate(study, wg, &wc, &vplants, backend, &|d| {
        progress(search_total + d, total)
    })?;
    validation
        .warnings
        .extend(t.space.edge_warnings(&candidates[winner].x));
    let wh = candidates[winner].step_h;
    if s.sim.mode == crate::sim::Mode::Continuous && wh > crate::sim::stability::ACCURATE {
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
    write_all(study, &result, staged.dir())?;
    staged.commit()?;
    log(&format!("wrote {}", out.display()));
    Ok(result)
}

/// `candidates.csv`: every candidate in rank order, its point, step bound and evaluation.
fn candidates_csv(study: &TuneStudy, r: &TuneResult) -> String {
    let mut s = String::new();
    let dims: Vec<&str> = study.tune.space.dims.iter().map(|d| d.name).collect();
    let _ = write!(s, "rank,id,round");
    for d in &dims {
        let _ = write!(s, ",{d}");
    }
    let _ = write!(s, ",step_h,step_excluded,objective");
    for k in 0..study.tune.constraints.len() {
        let _ = write!(s, ",constraint{k}");
    }
    let _ = writeln!(s, ",feasible,diverged,tracking,chattering,effort,pareto");
    for (rank, &i) in r.ranking.iter().enumerate() {
        let c = &r.candidates[i];
        let _ = write!(s, "{},{},{}", rank + 1, c.id, c.round);
        // In each dimension's unit (a control rate in Hz, not its index).
        for d in 0..c.x.len() {
            let _ = write!(s, ",{:e}", study.tune.space.value(d, &c.x));
        }
        let _ = write!(s, ",{:e},{}", c.step_h, c.step_excluded as u8);
        match &c.eval {
            None => {
                let _ = write!(s, ",{}", ",".repeat(study.tune.constraints.len()));
                let _ = writeln!(s, ",,,,,,{}", c.pareto as u8);
            }
            Some(e) => {
                let _ = write!(s, ",{:e}", e.objective);
                for v in &e.constraint_values {
                    let _ = write!(s, ",{v:e}");
                }
                let _ = writeln!(
                    s,
                    ",{},{},{:e},{:e},{:e},{}",
                    e.feasible as u8,
                    e.diverged,
                    e.tracking,
                    e.chattering,
                    e.effort,
                    c.pareto as u8
                );
            }
        }
    }
    s
}

/// Write every file of the run into `out/` (the staging folder of [`tune`]).
pub fn write_all(study: &TuneStudy, r: &TuneResult, out: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let w = |name: &str, text: &str| {
        write_atomic_str(&out.join(name), text)
            .with_context(|| format!("cannot write {}", out.join(name).display()))
    };

    let tuned = tuned_toml(study, r);
    Study::from_toml(&tuned)
        .map_err(|e| anyhow::anyhow!("internal error: {} does not parse: {e}", r.study_file()))?;
    w(r.study_file(), &tuned)?;
    w("candidates.csv", &candidates_csv(study, r))?;
    let fig_dir = out.join("figures");
    std::fs::create_dir_all(&fig_dir)
        .with_context(|| format!("cannot create {}", fig_dir.display()))?;
    let fig = pareto_figure(r);
    let stem = fig_dir.join(PARETO_STEM);
    let (svg, error) = match plot::save(&fig, &stem)
        .map_err(|e| e.to_string())
        .and_then(|()| {
            std::fs::read_to_string(stem.with_extension("svg")).map_err(|e| e.to_string())
        }) {
        Ok(svg) => (Some(svg), None),
        Err(e) => (None, Some(e)),
    };
    let mut figs = HashMap::new();
    figs.insert(
        PARETO_STEM.to_string(),
        FigOut {
            caption: "The evaluated candidates on the search plants: tracking against chattering \
                      (tv) and effort (tau.rms); the Pareto front and the winner marked"
                .into(),
            svg,
            error: error.clone(),
        },
    );
    let doc = report(study, r, error.as_deref());
    w("report.md", &render_md(&doc, &figs))?;
    w(
        "report.html",
        &render_html(&doc, &figs, &format!("Tuning {}", r.study)),
    )?;
    w("summary.json", &serde_json::to_string_pretty(r)?)?;
    Ok(())
}
