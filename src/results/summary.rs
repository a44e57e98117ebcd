//! The summary of a finished run ([`StudySummary`], the `summary` of `summary.json`) and
//! [`summarize`], which reduces a [`StudyRun`] to it: statistics of every metric over the
//! plants that did not diverge, failure probabilities of the specs with exact intervals,
//! sensitivities (Spearman; circular–linear for phases), paired comparisons, the worst cases
//! and the plants to replay with traces.

use crate::mc::{key_metrics, sobol, step_check, subset, RunData};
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
    /// Failed runs (plants × replicates) among the runs counted.
    pub failures: u64,
    /// The runs counted: every run, or on a Saltelli design those of the A and B rows
    /// ([`StatisticsBasis`]).
    pub runs: u64,
    /// `failures` out of every run. With noise replicates the interval is Korn–Graubard's
    /// (a plant, not a run, is the independent unit; see [`SpecPlants`]).
    pub probability: Option<Proportion>,
    /// How the failures fall on the plants (studies with noise replicates only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plants: Option<SpecPlants>,
    /// Its verdict (a spec with a `max_probability`); summary.json has it in
    /// `summary.verdicts`, with the subset simulations'.
    #[serde(skip)]
    pub verdict: Option<crate::results::verdict::VerdictLine>,
}

/// A spec's failures per plant, with noise replicates: each plant's failure probability is
/// the fraction of its replicates that fail.
#[derive(Debug, Clone, Serialize)]
pub struct SpecPlants {
    pub plants: u64,
    /// Plants that meet the spec in every replicate.
    pub never: u64,
    /// Plants that fail it in every replicate.
    pub always: u64,
    /// Plants that fail it in some replicates only: the noise decides.
    pub sometimes: u64,
    /// The effective sample size of the interval (between the plants and the runs).
    pub effective_n: f64,
    /// The plants with the highest failure fraction (sample, failed replicates, replicates),
    /// at most `report.worst`, ties by sample id.
    pub worst: Vec<(usize, u64, u64)>,
}

/// A key metric's variance split between the plants' parameters and the measurement noise
/// (studies with noise replicates only; see [`crate::stats::replicates::variance_split`]).
#[derive(Debug, Clone, Serialize)]
pub struct NoiseSplit {
    pub metric: String,
    pub split: Option<stats::replicates::VarianceSplit>,
}

/// Bootstrap resamples of a noise share's interval.
pub const NOISE_RESAMPLES: usize = 1000;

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
    /// The noise replicate of the sample (0 without replicates).
    pub replicate: usize,
    pub value: f64,
    pub parameters: Vec<(String, f64)>,
}

/// The summary of one controller over the study's plants.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerSummary {
    pub name: String,
    pub kind: String,
    pub samples: usize,
    /// Noise replicates per sample (1 without).
    pub replicates: usize,
    /// Diverged runs (samples × replicates).
    pub diverged: usize,
    /// The samples with a diverged run, ascending.
    pub diverged_ids: Vec<usize>,
    /// Statistics over every run that did not diverge. With noise replicates each
    /// `mean_ci95` counts a plant, not a run, as the independent unit
    /// ([`crate::stats::replicates::clustered_mean_ci`]).
    pub metrics: Vec<MetricStats>,
    /// The noise share of each key metric's variance (empty without noise replicates).
    pub noise: Vec<NoiseSplit>,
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
    /// The noise replicate of the sample (0 without replicates).
    pub replicate: usize,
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
    /// The noise replicate of the sample (0 without replicates).
    pub replicate: usize,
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

/// The runs to replay, in order, each once with all its labels (see
/// [`ControllerSummary::replay`]). Cases are keyed by run (sample, replicate).
fn replay_picks(
    run: &dyn RunData,
    headline: &[WorstCase],
    specs: &[SpecWorst],
    diverged: &[usize],
    k: usize,
    describe: &dyn Fn(usize) -> (Option<f64>, Vec<(String, f64)>),
) -> Vec<ReplayPick> {
    let reps = run.replicates();
    let mut out: Vec<ReplayPick> = Vec::new();
    let mut add = |kr: usize, label: String| {
        let (sample, replicate) = (kr / reps, kr % reps);
        match out
            .iter_mut()
            .find(|p| p.sample == sample && p.replicate == replicate)
        {
            Some(p) => {
                if !p.labels.contains(&label) {
                    p.labels.push(label)
                }
            }
            None => {
                let (diverged_at, parameters) = describe(kr);
                out.push(ReplayPick {
                    sample,
                    replicate,
                    labels: vec![label],
                    diverged_at,
                    parameters,
                })
            }
        }
    };
    for w in headline {
        add(w.sample * reps + w.replicate, HEADLINE_LABEL.to_string());
    }
    for w in specs {
        add(w.sample * reps + w.replicate, spec_label(&w.label));
    }
    for &kr in diverged.iter().take(k) {
        add(kr, DIVERGED_LABEL.to_string());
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
    /// All verdicts as one: FAIL if any fails, else UNDECIDED if any is, else PASS (`None`:
    /// no spec has a `max_probability`).
    pub verdict: Option<crate::stats::verdict::Outcome>,
    /// Every spec with a `max_probability`, under every controller: plain Monte Carlo, then
    /// the subset simulations ([`crate::results::verdict`]).
    pub verdicts: Vec<crate::results::verdict::VerdictLine>,
    pub samples: usize,
    /// Noise replicates per sample (`[monte_carlo] noise_replicates`, 1 without).
    pub replicates: usize,
    pub seed: u64,
    pub method: String,
    pub backend: String,
    pub seconds: f64,
    pub headline: String,
    pub varying_parameters: Vec<String>,
    /// Which samples the failure probabilities and the sensitivities count, and how far
    /// their intervals hold on this design.
    pub statistics: StatisticsBasis,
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

/// Which samples the failure probabilities, their verdicts and the sensitivities count, and
/// how far their intervals hold: on a Saltelli design only the A and B rows (independent
/// draws), since an A_B^(i) row repeats all but one parameter of its base row; on a Latin
/// hypercube or Sobol design every sample, with the note that the exact intervals assume
/// independent draws and are then approximate.
#[derive(Debug, Clone, Serialize)]
pub struct StatisticsBasis {
    /// `"all"` or [`SALTELLI_A_B`].
    pub rows: &'static str,
    /// Samples counted (before replicates).
    pub samples: usize,
    /// Samples in the run.
    pub of: usize,
    /// Why the intervals are approximate (`None`: independent draws, exact).
    pub intervals: Option<&'static str>,
}

/// The interval note of a stratified or low-discrepancy design.
pub const APPROXIMATE_STRATIFIED: &str = "approximate: the rows are a Latin hypercube, not independent draws, and the exact intervals assume independent draws; they are conservative up to a factor n/(n − 1) in variance, since a Latin hypercube's variance of a mean (a failure rate included) is at most n/(n − 1) times that of independent draws (Owen 1997)";
/// The interval note of a scrambled Sobol design (and of a Saltelli design's A and B rows).
pub const APPROXIMATE_QMC: &str = "approximate: the rows are scrambled Sobol points, not independent draws, and the exact intervals assume independent draws; for a smooth metric's mean the true spread is smaller, for a failure rate no such bound is guaranteed";

/// [`StatisticsBasis::rows`] of a Saltelli design: only matrices A and B count.
pub const SALTELLI_A_B: &str = "saltelli-a-b";

impl StatisticsBasis {
    /// Whether only a Saltelli design's A and B rows are counted.
    pub fn saltelli(&self) -> bool {
        self.rows == SALTELLI_A_B
    }

    fn of(study: &Study, run: &dyn RunData) -> (Self, Vec<usize>) {
        use crate::study::sample::Method;
        let n = run.samples();
        match crate::mc::sobol::independent_samples(study, run) {
            Some(ab) => (
                StatisticsBasis {
                    rows: SALTELLI_A_B,
                    samples: ab.len(),
                    of: n,
                    intervals: Some(APPROXIMATE_QMC),
                },
                ab,
            ),
            None => (
                StatisticsBasis {
                    rows: "all",
                    samples: n,
                    of: n,
                    intervals: match study.method {
                        Method::Random => None,
                        Method::LatinHypercube => Some(APPROXIMATE_STRATIFIED),
                        Method::Sobol => Some(APPROXIMATE_QMC),
                    },
                },
                (0..n).collect(),
            ),
        }
    }
}

/// The schema tag of `summary.json`.
pub const SUMMARY_SCHEMA: &str = "afsmc.summary/1";

/// Reduce a run to its summary.
pub fn summarize(study: &Study, run: &dyn RunData) -> StudySummary {
    let n = run.samples();
    let varying = study.varying();
    let keys = key_metrics(&study.headline);
    let (statistics, counted) = StatisticsBasis::of(study, run);
    let mut controllers = Vec::new();
    for ci in 0..study.controllers.len() {
        controllers.push(controller_summary(
            study, run, ci, &varying, &keys, &counted,
        ));
    }
    let comparisons = comparisons(study, run, &keys);
    let mut s = StudySummary {
        schema: SUMMARY_SCHEMA,
        study: study.name.clone(),
        verdict: None,
        verdicts: Vec::new(),
        samples: n,
        replicates: run.replicates(),
        seed: study.seed,
        method: format!("{}", study.method),
        backend: run.backend().to_string(),
        seconds: run.seconds(),
        headline: study.headline.clone(),
        varying_parameters: varying.iter().map(|&j| PARAMS[j].0.to_string()).collect(),
        statistics,
        controllers,
        comparisons,
        step_check: None,
        sobol: sobol::sobol_summary(study, run),
        subset: Vec::new(),
    };
    s.set_subset(study, Vec::new());
    s
}

impl StudySummary {
    /// Set the subset-simulation estimates and gather every verdict again (the Monte Carlo
    /// ones of the controllers' specs, then the subset ones).
    pub fn set_subset(&mut self, study: &Study, subset: Vec<subset::SubsetResult>) {
        self.subset = subset;
        self.verdicts = self
            .controllers
            .iter()
            .flat_map(|c| c.specs.iter().filter_map(|s| s.verdict.clone()))
            .chain(
                self.subset
                    .iter()
                    .filter_map(|r| crate::results::verdict::subset(study, r)),
            )
            .collect();
        self.verdict = crate::stats::verdict::Outcome::all(self.verdicts.iter().map(|v| v.outcome));
    }
}

/// The summary of controller `ci`: its metric statistics, specs, sensitivities, worst
/// cases, each spec's worst plant and the plants to replay. Statistics of a metric are over
/// every run (sample × replicate); the specs and the sensitivities over the `counted`
/// samples ([`StatisticsBasis`]), the sensitivities over their plant means.
fn controller_summary(
    study: &Study,
    run: &dyn RunData,
    ci: usize,
    varying: &[usize],
    keys: &[String],
    counted: &[usize],
) -> ControllerSummary {
    let c = &study.controllers[ci];
    let alive: Vec<usize> = (0..run.runs()).filter(|&k| !run.diverged(ci, k)).collect();
    let diverged_runs: Vec<usize> = (0..run.runs()).filter(|&k| run.diverged(ci, k)).collect();
    let mut diverged_ids: Vec<usize> = diverged_runs.iter().map(|&k| run.sample_of(k)).collect();
    diverged_ids.dedup();
    let blocks = crate::mc::sobol::design_blocks(study, run);
    let metrics = metric_stats(run, ci, &alive, blocks.as_deref());
    let specs = spec_results(study, run, ci, counted);
    let sensitivities = sensitivities(run, ci, varying, keys, counted);
    let worst = headline_worst(study, run, ci, &alive, varying);
    let spec_worst = spec_worst(study, run, ci, &alive, varying);
    let describe = |k: usize| (run.diverged_at(ci, k), parameters(run, varying, k));
    let replay = replay_picks(
        run,
        &worst,
        &spec_worst,
        &diverged_runs,
        study.worst,
        &describe,
    );
    ControllerSummary {
        name: c.name.clone(),
        kind: c.kind.name().to_string(),
        samples: run.samples(),
        replicates: run.replicates(),
        diverged: diverged_runs.len(),
        diverged_ids,
        metrics,
        noise: noise_splits(study, run, ci, keys),
        specs,
        sensitivities,
        worst,
        spec_worst,
        replay,
    }
}

/// Controller `ci`'s values of metric `name` over every run (NaN where one diverged or
/// lacks it), read a column at a time. A store that cannot read a spilled column back (an
/// I/O error) gives NaN, which no statistic averages in: it reports the metric as missing.
fn column(run: &dyn RunData, ci: usize, name: &str) -> Vec<f64> {
    run.column(ci, name)
        .unwrap_or_else(|_| vec![f64::NAN; run.runs()])
}

/// The varying parameters of run `k`, by name.
fn parameters(run: &dyn RunData, varying: &[usize], k: usize) -> Vec<(String, f64)> {
    let i = run.sample_of(k);
    varying
        .iter()
        .map(|&j| (PARAMS[j].0.to_string(), run.param(i, j)))
        .collect()
}

/// Controller `ci`'s values of `metric` grouped by sample (the non-diverged replicates).
fn groups(run: &dyn RunData, ci: usize, metric: &str) -> Vec<Vec<f64>> {
    (0..run.samples())
        .map(|i| run.replicate_values(ci, i, metric))
        .collect()
}

/// Statistics of every metric over the non-diverged runs; with replicates, each mean's
/// interval counts a plant as the unit; on a Saltelli design (`blocks`: the samples of each
/// base row), a base row's block, whose `d + 2` rows share all but one parameter.
fn metric_stats(
    run: &dyn RunData,
    ci: usize,
    alive: &[usize],
    blocks: Option<&[Vec<usize>]>,
) -> Vec<MetricStats> {
    crate::sim::metrics::METRIC_NAMES
        .iter()
        .map(|m| {
            // The column read once (a spilled one from disk): the values and the clusters
            // come from it, not run by run.
            let all = column(run, ci, m);
            let values: Vec<f64> = alive.iter().map(|&k| all[k]).collect();
            let mut summary = stats::summarize(&values);
            drop(values);
            // The non-diverged finite values of sample i's replicates (NaN marks the others).
            let of_sample = |i: usize| run.runs_of(i).map(|k| all[k]).filter(|v| v.is_finite());
            if let Some(s) = summary.as_mut() {
                let clusters = match blocks {
                    Some(b) => Some(
                        b.iter()
                            .map(|samples| samples.iter().flat_map(|&i| of_sample(i)).collect())
                            .collect::<Vec<Vec<f64>>>(),
                    ),
                    None => (run.replicates() > 1)
                        .then(|| (0..run.samples()).map(|i| of_sample(i).collect()).collect()),
                };
                if let Some(g) = clusters {
                    s.mean_ci95 = stats::replicates::clustered_mean_ci(&g);
                    s.mean_ci95_note = s.mean_ci95.is_none().then_some(NO_INTERVAL_ONE_PLANT);
                }
            }
            MetricStats {
                metric: m.to_string(),
                summary,
            }
        })
        .collect()
}

/// Why a replicated metric has no `mean_ci95`.
pub const NO_INTERVAL_ONE_PLANT: &str =
    "one plant: with the plant as the independent unit, no confidence interval exists";

/// The noise share of every key metric's variance (none without replicates).
fn noise_splits(study: &Study, run: &dyn RunData, ci: usize, keys: &[String]) -> Vec<NoiseSplit> {
    if run.replicates() < 2 {
        return Vec::new();
    }
    keys.iter()
        .enumerate()
        .map(|(mi, m)| NoiseSplit {
            metric: m.clone(),
            split: stats::replicates::variance_split(
                &groups(run, ci, m),
                NOISE_RESAMPLES,
                crate::rng::key(&[TAG_NOISE_BOOT, study.seed, ci as u64, mi as u64]),
            ),
        })
        .collect()
}

/// Domain tag of the noise shares' bootstrap seeds.
const TAG_NOISE_BOOT: u64 = 9;

/// Each spec's failures over all runs (a diverged run fails) and their probability; with
/// replicates, per plant and with the clustered interval.
fn spec_results(study: &Study, run: &dyn RunData, ci: usize, counted: &[usize]) -> Vec<SpecResult> {
    let runs: Vec<usize> = counted.iter().flat_map(|&i| run.runs_of(i)).collect();
    study
        .specs
        .iter()
        .map(|s| {
            let n = runs.len() as u64;
            let col = column(run, ci, &s.metric);
            let fails = |k: usize| run.diverged(ci, k) || s.fails(Some(col[k]));
            let failed: Vec<bool> = runs.iter().map(|&k| fails(k)).collect();
            let failures = failed.iter().filter(|&&f| f).count() as u64;
            let (probability, plants) = if run.replicates() < 2 {
                (stats::clopper_pearson(failures, n, 0.95), None)
            } else {
                let per = stats::replicates::plant_failures(&failed, run.replicates());
                match stats::replicates::clustered_proportion(&per, 0.95) {
                    None => (None, None),
                    Some(c) => {
                        let mut order: Vec<usize> =
                            (0..per.len()).filter(|&i| per[i].0 > 0).collect();
                        order.sort_by(|&a, &b| per[b].0.cmp(&per[a].0).then(a.cmp(&b)));
                        // (sample id, failed replicates, replicates)
                        let worst = order
                            .iter()
                            .take(study.worst)
                            .map(|&i| (counted[i], per[i].0, per[i].1))
                            .collect();
                        let plants = SpecPlants {
                            plants: c.plants,
                            never: c.never,
                            always: c.always,
                            sometimes: c.plants - c.never - c.always,
                            effective_n: c.effective_n,
                            worst,
                        };
                        (Some(c.overall), Some(plants))
                    }
                }
            };
            SpecResult {
                label: s.label.clone(),
                metric: s.metric.clone(),
                min: s.min,
                max: s.max,
                failures,
                runs: n,
                probability,
                plants,
                verdict: crate::results::verdict::monte_carlo(
                    &study.controllers[ci].name,
                    s,
                    &failed,
                    run.replicates(),
                ),
            }
        })
        .collect()
}

/// The correlation of every varying parameter with every key metric (Spearman's ρ, or the
/// circular–linear R of a phase), over the `counted` plants: with replicates, each plant's
/// mean over its non-diverged replicates.
fn sensitivities(
    run: &dyn RunData,
    ci: usize,
    varying: &[usize],
    keys: &[String],
    counted: &[usize],
) -> Vec<Sensitivity> {
    let mut sensitivities = Vec::new();
    // The samples with a run that did not diverge; each metric's plant means over them,
    // ranked once for every parameter (at 10⁷ samples each of these is 80 MB).
    let ids: Vec<usize> = counted
        .iter()
        .copied()
        .filter(|&i| run.runs_of(i).any(|k| !run.diverged(ci, k)))
        .collect();
    for m in keys {
        let y: Vec<f64> = ids
            .iter()
            .map(|&i| run.plant_mean(ci, i, m).unwrap_or(f64::NAN))
            .collect();
        let ry = stats::ranks(&y);
        for &j in varying {
            let mut x: Vec<f64> = ids.iter().map(|&i| run.param(i, j)).collect();
            let (correlation, measure) = match param_period(j) {
                Some(p) => {
                    // The phase as an angle, in place.
                    x.iter_mut()
                        .for_each(|v| *v = std::f64::consts::TAU * *v / p);
                    (stats::circular_linear(&x, &y), CIRCULAR_LINEAR)
                }
                None => {
                    let rx = stats::ranks(&x);
                    drop(x);
                    let c = rx
                        .zip(ry.as_deref())
                        .and_then(|(rx, ry)| stats::spearman_ranked(&rx, ry));
                    (c, SPEARMAN)
                }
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

/// The `study.worst` non-diverged runs with the largest headline metric (ties: the
/// smallest run id).
fn headline_worst(
    study: &Study,
    run: &dyn RunData,
    ci: usize,
    alive: &[usize],
    varying: &[usize],
) -> Vec<WorstCase> {
    let mut order: Vec<usize> = alive.to_vec();
    let col = column(run, ci, &study.headline);
    let hv = |k: usize| col[k];
    order.sort_by(|&a, &b| hv(b).total_cmp(&hv(a)).then(a.cmp(&b)));
    order
        .iter()
        .take(study.worst)
        .map(|&k| WorstCase {
            sample: run.sample_of(k),
            replicate: run.replicate_of(k),
            value: hv(k),
            parameters: parameters(run, varying, k),
        })
        .collect()
}

/// Each spec's worst run (ties: the smallest run id).
fn spec_worst(
    study: &Study,
    run: &dyn RunData,
    ci: usize,
    alive: &[usize],
    varying: &[usize],
) -> Vec<SpecWorst> {
    study
        .specs
        .iter()
        .filter_map(|s| {
            let col = column(run, ci, &s.metric);
            let v = |i: usize| Some(col[i]).filter(|x| x.is_finite());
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
                sample: run.sample_of(i),
                replicate: run.replicate_of(i),
                value,
                excess: s.excess(value),
                fails: s.fails(Some(value)),
                parameters: parameters(run, varying, i),
            })
        })
        .collect()
}

/// Paired comparisons of the first controller with each other one on every key metric, over
/// the plants: with replicates, each plant's mean over the replicates where neither diverged
/// (the same noise streams under both controllers).
fn comparisons(study: &Study, run: &dyn RunData, keys: &[String]) -> Vec<Comparison> {
    let mut comparisons = Vec::new();
    if study.controllers.len() > 1 {
        let a = 0;
        let value = |c: usize, k: usize, m: &str| run.value(c, k, m).unwrap_or(f64::NAN);
        for b in 1..study.controllers.len() {
            for m in keys {
                let (mut xa, mut xb) = (Vec::new(), Vec::new());
                for i in 0..run.samples() {
                    let both: Vec<usize> = run
                        .runs_of(i)
                        .filter(|&k| !run.diverged(a, k) && !run.diverged(b, k))
                        .collect();
                    if both.is_empty() {
                        continue;
                    }
                    let mean = |c: usize| {
                        both.iter().map(|&k| value(c, k, m)).sum::<f64>() / both.len() as f64
                    };
                    xa.push(mean(a));
                    xb.push(mean(b));
                }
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
