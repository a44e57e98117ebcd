//! Monte Carlo robustness studies: sample the plants of a [`Study`], run every controller on
//! the same plants (common random numbers), and reduce the records to a [`StudySummary`]:
//! statistics of every metric over the plants that did not diverge, failure probabilities
//! of the specs with exact intervals, sensitivities (Spearman; circular–linear for phases), paired comparisons, and the
//! worst cases.
//!
//! Randomness is resolved here, before any backend runs (sample `i` is a function of
//! `(seed, i)`); backends are pure functions of the batch.

pub mod reproduce;
pub mod step_check;

use crate::model::PlantSpec;
use crate::sim::{Backend, Metrics, SimError};
use crate::stats::{self, Correlation, PairedDiff, Proportion, Summary};
use crate::study::sample::{sample_row, Method};
use crate::study::{Study, PARAMS};
use serde::Serialize;
use std::ops::Range;
use std::sync::Arc;

// issue 14: Sobol indices of a [sensitivity] study.
pub mod sobol;
// issue 15: subset simulation of rare failures (`[[spec]] estimate = "subset"`).
pub mod subset;

/// The raw outcome of a study: the sample matrix and, per controller, one record per plant.
#[derive(Debug, Clone)]
pub struct StudyRun {
    pub rows: Vec<Vec<f64>>,
    pub plants: Vec<PlantSpec>,
    /// `records[c][i]`: controller `c`, sample `i`.
    pub records: Vec<Vec<Metrics>>,
    pub backend: String,
    pub seconds: f64,
}

/// Progress of a run: plant-steps done out of a total.
pub type Progress<'a> = &'a (dyn Fn(u64, u64) + Sync);

/// Run a study's `n` samples under every controller on `backend`.
pub fn run_study(
    study: &Study,
    n: usize,
    backend: &dyn Backend,
    progress: Progress,
) -> Result<StudyRun, SimError> {
    run_range(study, n, 0..n, backend, progress)
}

/// Run samples `range` of a study of `n` samples (a shard, or a checkpoint chunk) under
/// every controller on `backend`. The rows are those of the whole `n`-sample design (see
/// [`rows_in`]), so the records equal the same rows of [`run_study`]`(n)`.
/// `StudyRun` indices are relative to `range.start`.
pub fn run_range(
    study: &Study,
    n: usize,
    range: std::ops::Range<usize>,
    backend: &dyn Backend,
    progress: Progress,
) -> Result<StudyRun, SimError> {
    let t0 = std::time::Instant::now();
    // issue 14: a [sensitivity] study runs its whole Saltelli design.
    if let Some(sp) = &study.sensitivity {
        let size = sp.design_size(&study.dists);
        if n != size {
            return Err(SimError::Invalid(format!(
                "samples: a [sensitivity] study runs its Saltelli design of N·(d + 2) = {size} plants (got {n}); change sensitivity.base instead"
            )));
        }
    }
    let first = range.start;
    let rows = rows_in(study, n, range);
    // Sample ids are global (first + i), so keyed noise does not depend on the split.
    let plants: Vec<PlantSpec> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| study.plant(first + i, r))
        .collect();
    for (i, p) in plants.iter().enumerate() {
        p.validate(&format!("sample {}", first + i))
            .map_err(SimError::Invalid)?;
    }
    let reference = Arc::new(
        study
            .reference()
            .map_err(|e| SimError::Invalid(e.to_string()))?,
    );
    let per = rows.len() as u64 * study.sim.steps;
    let total = per * study.controllers.len() as u64;
    let mut records = Vec::new();
    for (ci, c) in study.controllers.iter().enumerate() {
        let batch = study.batch(c, plants.clone(), reference.clone());
        let base = ci as u64 * per;
        let m = backend.run(&batch, &|d| progress(base + d, total))?;
        records.push(m);
    }
    Ok(StudyRun {
        rows,
        plants,
        records,
        backend: backend.name(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The rows `range` of the study's `n`-sample design (see the module docs).
pub fn rows_in(study: &Study, n: usize, range: Range<usize>) -> Vec<Vec<f64>> {
    match study.method {
        Method::Random => range
            .map(|i| sample_row(&study.dists, i, study.seed))
            .collect(),
        // Every other design is a function of (seed, n) as a whole.
        _ => {
            let mut all = study.sample_matrix(n);
            all.truncate(range.end);
            all.drain(..range.start);
            all
        }
    }
}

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
    /// Lower bound (issue 10); absent from summary.json when the spec has none (a null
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
    // issue 10: the worst plant of every spec, and the plants replayed with traces.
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

/// The worst plant of one spec (issue 10).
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

/// One plant picked for the f64 replay with traces, and why (issue 10).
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
    // issue 10: the step-size self-check of the run (None when it was not performed).
    /// The step-size self-check (`afsmc run` performs it on a few samples; `None` when
    /// skipped with `--step-check 0`).
    pub step_check: Option<step_check::SelfCheck>,
    // issue 14: Sobol indices ([sensitivity] studies only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sobol: Option<sobol::SobolSummary>,
    /// issue 15: subset-simulation estimates of the subset specs (filled by
    /// [`subset::run_all`]; empty without subset specs).
    pub subset: Vec<subset::SubsetResult>,
}

/// The schema tag of `summary.json`.
pub const SUMMARY_SCHEMA: &str = "afsmc.summary/1";

/// Metrics the sensitivity analysis and the comparisons look at, besides the headline.
pub const KEY_METRICS: &[&str] = &[
    "task.pos.max",
    "task.pos.rms",
    "task.vel.rms",
    "tau.rms",
    "tv",
];

pub(crate) fn key_metrics(headline: &str) -> Vec<String> {
    let mut v = vec![headline.to_string()];
    for m in KEY_METRICS {
        if *m != headline {
            v.push(m.to_string());
        }
    }
    v
}

/// Reduce a run to its summary.
pub fn summarize(study: &Study, run: &StudyRun) -> StudySummary {
    let n = run.rows.len();
    let varying = study.varying();
    let keys = key_metrics(&study.headline);
    let mut controllers = Vec::new();
    for (ci, c) in study.controllers.iter().enumerate() {
        let recs = &run.records[ci];
        let alive: Vec<usize> = (0..n).filter(|&i| !recs[i].diverged).collect();
        let diverged_ids: Vec<usize> = (0..n).filter(|&i| recs[i].diverged).collect();
        let col = |name: &str| -> Vec<f64> {
            alive
                .iter()
                .map(|&i| recs[i].get(name).unwrap_or(f64::NAN))
                .collect()
        };
        let metrics = crate::sim::metrics::METRIC_NAMES
            .iter()
            .map(|m| MetricStats {
                metric: m.to_string(),
                summary: stats::summarize(&col(m)),
            })
            .collect();
        let specs = study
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
            .collect();
        let mut sensitivities = Vec::new();
        for m in &keys {
            let y = col(m);
            for &j in &varying {
                let x: Vec<f64> = alive.iter().map(|&i| run.rows[i][j]).collect();
                let (correlation, measure) = match param_period(j) {
                    Some(p) => {
                        let theta: Vec<f64> =
                            x.iter().map(|v| std::f64::consts::TAU * v / p).collect();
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
        let mut order: Vec<usize> = alive.clone();
        let hv = |i: usize| recs[i].get(&study.headline).unwrap_or(f64::NAN);
        order.sort_by(|&a, &b| hv(b).total_cmp(&hv(a)).then(a.cmp(&b)));
        let parameters = |i: usize| -> Vec<(String, f64)> {
            varying
                .iter()
                .map(|&j| (PARAMS[j].0.to_string(), run.rows[i][j]))
                .collect()
        };
        let worst: Vec<WorstCase> = order
            .iter()
            .take(study.worst)
            .map(|&i| WorstCase {
                sample: i,
                value: hv(i),
                parameters: parameters(i),
            })
            .collect();
        // issue 10: each spec's worst plant (ties: the smallest sample id).
        let spec_worst: Vec<SpecWorst> = study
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
                    parameters: parameters(i),
                })
            })
            .collect();
        let describe = |i: usize| (recs[i].diverged_at, parameters(i));
        let replay = replay_picks(&worst, &spec_worst, &diverged_ids, study.worst, &describe);
        controllers.push(ControllerSummary {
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
        });
    }
    let mut comparisons = Vec::new();
    if study.controllers.len() > 1 {
        let a = 0;
        for b in 1..study.controllers.len() {
            for m in &keys {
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

/// `samples.csv`: one row per (controller, sample) with the parameters and every metric.
pub fn samples_csv(study: &Study, run: &StudyRun) -> String {
    let mut v = Vec::new();
    write_samples_csv(study, run, &mut v).expect("writing to a Vec cannot fail");
    String::from_utf8(v).expect("the csv is UTF-8")
}

/// The header line of `samples.csv` (with its newline).
pub fn samples_csv_header(study: &Study) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = write!(s, "controller,sample");
    for p in PARAMS {
        let _ = write!(s, ",{}", p.0);
    }
    let _ = write!(s, ",diverged,diverged_at");
    for m in crate::sim::metrics::METRIC_NAMES {
        let _ = write!(s, ",{m}");
    }
    // issue 14: each row's matrix (A, B, AB_i) and base row in a Saltelli design.
    let design = study.sensitivity.as_ref().map(|_| study.varying().len());
    if design.is_some() {
        s.push_str(",matrix,base");
    }
    s.push('\n');
    s
}

/// The `samples.csv` rows of controller `ci`, sample ids counted from `first` (a shard
/// writes its rows with their ids in the whole study).
pub fn samples_csv_rows(study: &Study, run: &StudyRun, ci: usize, first: usize, s: &mut String) {
    for i in 0..run.rows.len() {
        samples_csv_row(study, run, ci, i, first, s);
    }
}

/// [`samples_csv`] streamed to `w` (a few MB buffered at a time, not the whole text).
pub fn write_samples_csv(
    study: &Study,
    run: &StudyRun,
    w: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    let mut s = samples_csv_header(study);
    for ci in 0..study.controllers.len() {
        for i in 0..run.rows.len() {
            samples_csv_row(study, run, ci, i, 0, &mut s);
            if s.len() > 1 << 22 {
                w.write_all(s.as_bytes())?;
                s.clear();
            }
        }
    }
    w.write_all(s.as_bytes())
}

/// Row `i` (sample `first + i`) of controller `ci`.
fn samples_csv_row(
    study: &Study,
    run: &StudyRun,
    ci: usize,
    i: usize,
    first: usize,
    s: &mut String,
) {
    use std::fmt::Write;
    let names = crate::sim::metrics::METRIC_NAMES;
    let c = &study.controllers[ci];
    let row = &run.rows[i];
    let r = &run.records[ci][i];
    let _ = write!(s, "{},{}", c.name.replace(',', ";"), first + i);
    for v in row {
        let _ = write!(s, ",{v:e}");
    }
    let _ = write!(
        s,
        ",{},{}",
        r.diverged as u8,
        r.diverged_at.map(|t| format!("{t}")).unwrap_or_default()
    );
    for m in names {
        if r.diverged {
            s.push(',');
        } else {
            let _ = write!(s, ",{:e}", r.get(m).unwrap_or(f64::NAN));
        }
    }
    // issue 14: the Saltelli matrix and base row of the (global) sample id.
    if study.sensitivity.is_some() {
        let _ = write!(s, ",{}", sobol::csv_cells(first + i, study.varying().len()));
    }
    s.push('\n');
}
