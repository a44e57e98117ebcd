//! The summary of a finished run ([`StudySummary`], the `summary` of `summary.json`) and
//! [`summarize`], which reduces a [`StudyRun`] to it: statistics of every metric over the
//! plants that did not diverge, failure probabilities of the specs with exact intervals,
//! sensitivities (Spearman; circular–linear for phases), paired comparisons, the worst cases
//! and the plants to replay with traces.

use crate::mc::{key_metrics, sobol, step_check, subset, StudyRun};
use crate::sim::Metrics;
use crate::stats::{self, Correlation, PairedDiff, Proportion, Summary};
use crate::study::{Study, PARAMS};
use serde::Serialize;

/// Statistics of one metric under one controller.
#[derive(Debug, Clone, Serialize)]
pub struct MetricStats {
    pub metric: String,
    pub summary: Option<Summary>,
}

/// A spec's failure probability (a diverged plant fails every spec).
#[derive(Debug, Clone, Serialize)]
pub struct SpecResult {
    pub label: String,
    pub metric: String,
    /// Lower bound; absent from summary.json when the spec has none (a null
    /// there would read as a non-finite statistic).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// Upper bound; absent from summary.json when the spec has none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    pub failures: u64,
    pub probability: Option<Proportion>,
}

/// The correlation of one sampled parameter with one metric: Spearman's ρ for a linear
/// parameter, Mardia's circular–linear R (unsigned, in [0, 1]) for a cyclic one (a phase).
#[derive(Debug, Clone, Serialize)]
pub struct Sensitivity {
    pub parameter: String,
    pub metric: String,
    pub correlation: Option<Correlation>,
    /// Which correlation `correlation` is: [`SPEARMAN`] or [`CIRCULAR_LINEAR`].
    pub measure: &'static str,
}

/// [`Sensitivity::measure`] of a linear parameter: Spearman's rank correlation ρ.
pub const SPEARMAN: &str = "spearman";
/// [`Sensitivity::measure`] of a cyclic parameter: circular–linear correlation R.
pub const CIRCULAR_LINEAR: &str = "circular-linear";

/// The period of a cyclic parameter in its own unit (`PARAMS`' unit "cycles": period 1, the
/// disturbance phases), `None` for a linear one.
pub fn param_period(j: usize) -> Option<f64> {
    (PARAMS[j].2 == "cycles").then_some(1.0)
}

/// One worst case.
#[derive(Debug, Clone, Serialize)]
pub struct WorstCase {
    pub sample: usize,
    pub value: f64,
    pub parameters: Vec<(String, f64)>,
}

/// The summary of one controller over the study's plants.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerSummary {
    pub name: String,
    pub kind: String,
    pub samples: usize,
    pub diverged: usize,
    pub diverged_ids: Vec<usize>,
    pub metrics: Vec<MetricStats>,
    pub specs: Vec<SpecResult>,
    pub sensitivities: Vec<Sensitivity>,
    pub worst: Vec<WorstCase>,
    // The worst plant of every spec, and the plants replayed with traces.
    /// The worst plant of each `[[spec]]` (in spec order) among the non-diverged plants with
    /// a finite value: the largest [`crate::study::SpecLine::excess`] (largest value for a
    /// `max`, smallest for a `min`, the larger relative violation for both). A spec with no
    /// such plant has no entry.
    pub spec_worst: Vec<SpecWorst>,
    /// Every plant to replay in f64 with its trace, once each, with all the reasons it is
    /// picked: the headline's worst cases (rank order), then each spec's worst plant, then
    /// the first `report.worst` diverged plants (by sample id).
    pub replay: Vec<ReplayPick>,
}

/// The worst plant of one spec.
#[derive(Debug, Clone, Serialize)]
pub struct SpecWorst {
    /// The spec's label.
    pub label: String,
    pub metric: String,
    pub sample: usize,
    /// The plant's value of `metric`, SI units.
    pub value: f64,
    /// [`crate::study::SpecLine::excess`]: how far past the nearer bound, relative to it
    /// (> 0: the plant fails the spec; ≤ 0: its margin).
    pub excess: f64,
    pub fails: bool,
    pub parameters: Vec<(String, f64)>,
}

/// One plant picked for the f64 replay with traces, and why.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ReplayPick {
    pub sample: usize,
    /// [`HEADLINE_LABEL`], [`spec_label`]`(spec)` for each spec it is worst of, and/or
    /// [`DIVERGED_LABEL`].
    pub labels: Vec<String>,
    /// The batch run's time of divergence, s (`None` when the plant did not diverge).
    pub diverged_at: Option<f64>,
    /// The varying parameters of the plant.
    pub parameters: Vec<(String, f64)>,
}

/// [`ReplayPick::labels`] of a worst case of the headline metric.
pub const HEADLINE_LABEL: &str = "headline";
/// [`ReplayPick::labels`] of one of the first diverged plants.
pub const DIVERGED_LABEL: &str = "diverged";

/// [`ReplayPick::labels`] of the worst plant of the spec labelled `label`.
pub fn spec_label(label: &str) -> String {
    format!("spec: {label}")
}

/// The plants to replay, in order, each once with all its labels (see
/// [`ControllerSummary::replay`]).
fn replay_picks(
    headline: &[WorstCase],
    specs: &[SpecWorst],
    diverged: &[usize],
    k: usize,
    describe: &dyn Fn(usize) -> (Option<f64>, Vec<(String, f64)>),
) -> Vec<ReplayPick> {
    let mut out: Vec<ReplayPick> = Vec::new();
    let mut add = |sample: usize, label: String| match out.iter_mut().find(|p| p.sample == sample) {
        Some(p) => {
            if !p.labels.contains(&label) {
                p.labels.push(label)
            }
        }
        None => {
            let (diverged_at, parameters) = describe(sample);
            out.push(ReplayPick {
                sample,
                labels: vec![label],
                diverged_at,
                parameters,
            })
        }
    };
    for w in headline {
        add(w.sample, HEADLINE_LABEL.to_string());
    }
    for w in specs {
        add(w.sample, spec_label(&w.label));
    }
    for &i in diverged.iter().take(k) {
        add(i, DIVERGED_LABEL.to_string());
    }
    out
}

/// A paired comparison of two controllers on the same plants, on one metric.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub metric: String,
    pub a: String,
    pub b: String,
    /// Statistics of `a − b` over plants where neither diverged.
    pub difference: Option<PairedDiff>,
}

/// Everything `summary.json` holds besides the study echo.
#[derive(Debug, Clone, Serialize)]
pub struct StudySummary {
    pub schema: &'static str,
    pub study: String,
    pub samples: usize,
    pub seed: u64,
    pub method: String,
    pub backend: String,
    pub seconds: f64,
    pub headline: String,
    pub varying_parameters: Vec<String>,
    pub controllers: Vec<ControllerSummary>,
    pub comparisons: Vec<Comparison>,
    // The step-size self-check of the run (None when it was not performed).
    /// The step-size self-check (`afsmc run` performs it on a few samples; `None` when
    /// skipped with `--step-check 0`).
    pub step_check: Option<step_check::SelfCheck>,
    // Sobol indices ([sensitivity] studies only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sobol: Option<sobol::SobolSummary>,
    /// Subset-simulation estimates of the subset specs (filled by
    /// [`subset::run_all`]; empty without subset specs).
    pub subset: Vec<subset::SubsetResult>,
}

/// The schema tag of `summary.json`.
pub const SUMMARY_SCHEMA: &str = "afsmc.summary/1";

/// Reduce a run to its summary.
pub fn summarize(study: &Study, run: &StudyRun) -> StudySummary {
    let n = run.rows.len();
    let varying = study.varying();
    let keys = key_metrics(&study.headline);
    let mut controllers = Vec::new();
    for ci in 0..study.controllers.len() {
        controllers.push(controller_summary(study, run, ci, &varying, &keys));
    }
    let comparisons = comparisons(study, run, &keys);
    StudySummary {
        schema: SUMMARY_SCHEMA,
        study: study.name.clone(),
        samples: n,
        seed: study.seed,
        method: format!("{}", study.method),
        backend: run.backend.clone(),
        seconds: run.seconds,
        headline: study.headline.clone(),
        varying_parameters: varying.iter().map(|&j| PARAMS[j].0.to_string()).collect(),
        controllers,
        comparisons,
        step_check: None,
        sobol: sobol::sobol_summary(study, run),
        subset: Vec::new(),
    }
}

/// The summary of controller `ci`: its metric statistics, specs, sensitivities, worst
/// cases, each spec's worst plant and the plants to replay.
fn controller_summary(
    study: &Study,
    run: &StudyRun,
    ci: usize,
    varying: &[usize],
    keys: &[String],
) -> ControllerSummary {
    let n = run.rows.len();
    let c = &study.controllers[ci];
    let recs = &run.records[ci];
    let alive: Vec<usize> = (0..n).filter(|&i| !recs[i].diverged).collect();
    let diverged_ids: Vec<usize> = (0..n).filter(|&i| recs[i].diverged).collect();
    let metrics = metric_stats(recs, &alive);
    let specs = spec_results(study, recs, n);
    let sensitivities = sensitivities(run, recs, &alive, varying, keys);
    let worst = headline_worst(study, run, recs, &alive, varying);
    let spec_worst = spec_worst(study, run, recs, &alive, varying);
    let describe = |i: usize| (recs[i].diverged_at, parameters(run, varying, i));
    let replay = replay_picks(&worst, &spec_worst, &diverged_ids, study.worst, &describe);
    ControllerSummary {
        name: c.name.clone(),
        kind: c.kind.name().to_string(),
        samples: n,
        diverged: diverged_ids.len(),
        diverged_ids,
        metrics,
        specs,
        sensitivities,
        worst,
        spec_worst,
        replay,
    }
}

/// The values of metric `name` over the plants `alive` (NaN where a record lacks it).
fn column(recs: &[Metrics], alive: &[usize], name: &str) -> Vec<f64> {
    alive
        .iter()
        .map(|&i| recs[i].get(name).unwrap_or(f64::NAN))
        .collect()
}

/// The varying parameters of sample `i`, by name.
fn parameters(run: &StudyRun, varying: &[usize], i: usize) -> Vec<(String, f64)> {
    varying
        .iter()
        .map(|&j| (PARAMS[j].0.to_string(), run.rows[i][j]))
        .collect()
}

/// Statistics of every metric over the non-diverged plants.
fn metric_stats(recs: &[Metrics], alive: &[usize]) -> Vec<MetricStats> {
    crate::sim::metrics::METRIC_NAMES
        .iter()
        .map(|m| MetricStats {
            metric: m.to_string(),
            summary: stats::summarize(&column(recs, alive, m)),
        })
        .collect()
}

/// Each spec's failures over all `n` plants (a diverged plant fails) and their probability.
fn spec_results(study: &Study, recs: &[Metrics], n: usize) -> Vec<SpecResult> {
    study
        .specs
        .iter()
        .map(|s| {
            let fails = (0..n)
                .filter(|&i| recs[i].diverged || s.fails(recs[i].get(&s.metric)))
                .count() as u64;
            SpecResult {
                label: s.label.clone(),
                metric: s.metric.clone(),
                min: s.min,
                max: s.max,
                failures: fails,
                probability: stats::clopper_pearson(fails, n as u64, 0.95),
            }
        })
        .collect()
}

/// The correlation of every varying parameter with every key metric (Spearman's ρ, or the
/// circular–linear R of a phase).
fn sensitivities(
    run: &StudyRun,
    recs: &[Metrics],
    alive: &[usize],
    varying: &[usize],
    keys: &[String],
) -> Vec<Sensitivity> {
    let mut sensitivities = Vec::new();
    for m in keys {
        let y = column(recs, alive, m);
        for &j in varying {
            let x: Vec<f64> = alive.iter().map(|&i| run.rows[i][j]).collect();
            let (correlation, measure) = match param_period(j) {
                Some(p) => {
                    let theta: Vec<f64> = x.iter().map(|v| std::f64::consts::TAU * v / p).collect();
                    (stats::circular_linear(&theta, &y), CIRCULAR_LINEAR)
                }
                None => (stats::spearman(&x, &y), SPEARMAN),
            };
            sensitivities.push(Sensitivity {
                parameter: PARAMS[j].0.to_string(),
                metric: m.clone(),
                correlation,
                measure,
            });
        }
    }
    sensitivities
}

/// The `study.worst` non-diverged plants with the largest headline metric (ties: the
/// smallest sample id).
fn headline_worst(
    study: &Study,
    run: &StudyRun,
    recs: &[Metrics],
    alive: &[usize],
    varying: &[usize],
) -> Vec<WorstCase> {
    let mut order: Vec<usize> = alive.to_vec();
    let hv = |i: usize| recs[i].get(&study.headline).unwrap_or(f64::NAN);
    order.sort_by(|&a, &b| hv(b).total_cmp(&hv(a)).then(a.cmp(&b)));
    order
        .iter()
        .take(study.worst)
        .map(|&i| WorstCase {
            sample: i,
            value: hv(i),
            parameters: parameters(run, varying, i),
        })
        .collect()
}

/// Each spec's worst plant (ties: the smallest sample id).
fn spec_worst(
    study: &Study,
    run: &StudyRun,
    recs: &[Metrics],
    alive: &[usize],
    varying: &[usize],
) -> Vec<SpecWorst> {
    study
        .specs
        .iter()
        .filter_map(|s| {
            let v = |i: usize| recs[i].get(&s.metric).filter(|x| x.is_finite());
            let i = alive
                .iter()
                .copied()
                .filter_map(|i| v(i).map(|x| (i, s.excess(x))))
                .filter(|(_, e)| !e.is_nan())
                .fold(None, |best: Option<(usize, f64)>, (i, e)| match best {
                    Some((_, b)) if b >= e => best,
                    _ => Some((i, e)),
                })?
                .0;
            let value = v(i)?;
            Some(SpecWorst {
                label: s.label.clone(),
                metric: s.metric.clone(),
                sample: i,
                value,
                excess: s.excess(value),
                fails: s.fails(Some(value)),
                parameters: parameters(run, varying, i),
            })
        })
        .collect()
}

/// Paired comparisons of the first controller with each other one on every key metric.
fn comparisons(study: &Study, run: &StudyRun, keys: &[String]) -> Vec<Comparison> {
    let n = run.rows.len();
    let mut comparisons = Vec::new();
    if study.controllers.len() > 1 {
        let a = 0;
        for b in 1..study.controllers.len() {
            for m in keys {
                let both: Vec<usize> = (0..n)
                    .filter(|&i| !run.records[a][i].diverged && !run.records[b][i].diverged)
                    .collect();
                let xa: Vec<f64> = both
                    .iter()
                    .map(|&i| run.records[a][i].get(m).unwrap_or(f64::NAN))
                    .collect();
                let xb: Vec<f64> = both
                    .iter()
                    .map(|&i| run.records[b][i].get(m).unwrap_or(f64::NAN))
                    .collect();
                comparisons.push(Comparison {
                    metric: m.clone(),
                    a: study.controllers[a].name.clone(),
                    b: study.controllers[b].name.clone(),
                    difference: stats::paired_difference(&xa, &xb),
                });
            }
        }
    }
    comparisons
}
