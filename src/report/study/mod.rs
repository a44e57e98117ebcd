//! The report of a Monte Carlo study (`afsmc run`, `afsmc merge`), built as blocks of the
//! one document model ([`crate::render::doc`]), so that `report.md` and `report.html` say the
//! same thing. Every number in it comes from the summary (or, for the replay check, from the
//! replay); the files themselves are written by `run::study_out`.
//!
//! - [`build_doc`] (here): the document, part by part: the header and its warnings, what was
//!   run, the step-size self-check, the varying parameters, one section per controller, the
//!   paired comparison, the subset simulation, the figures that failed, the appendix.
//! - [`controller`]: the section of one controller (metrics, specs, sensitivity, worst cases).
//! - [`figures`]: the plans of the report's figures (what each shows; rendering is run's).
//! - [`console`]: the terminal summary and the warnings a reader must see first.
//!
//! Units in the reports: task-space errors in mm and mm/s, joint errors in mrad and
//! mrad/s, torques in N·m, torque variation in N·m/s (the JSON and CSV keep SI units).

pub mod console;
pub mod controller;
pub mod figures;
// Studies with noise replicates: the variance split and the per-plant failures.
pub mod noise;
#[cfg(test)]
pub(crate) mod tests;

use self::console::{step_check_line, trust_warnings};
use self::controller::controller_section;
use crate::render::doc::{push_pieces, Block, FigOut};
use crate::report::format::{
    mode_text, mval, mval_u, num, p_is, pct, pct_interval, plain, pval, tidy_numbers,
};
use crate::results::provenance::Provenance;
use crate::results::replay::ControllerReplay;
use crate::results::summary::{Comparison, StudySummary};
use crate::results::units::{metric_description, metric_unit, param_unit, param_what};
use crate::study::{Study, PARAMS};
use std::collections::HashMap;

fn how_to_read() -> Vec<String> {
    vec![
        "Every sample is one perturbed two-link arm, its parameters drawn from the distributions listed under *What was run*; every controller ran on the same plants, so comparisons are paired.".into(),
        "A plant *diverged* when a joint error or error rate left the divergence bounds or the state became non-finite. Diverged plants are excluded from every statistic and counted as failures of every spec.".into(),
        "Metric tables: the mean with its 95 % confidence interval (Student t), the standard deviation and percentiles over the non-diverged plants, in mm, mm/s, mrad, N·m and N·m/s. With a single non-diverged plant no interval exists (one value has no variance estimate): the table says \"no interval: n = 1\" and summary.json has null with a note.".into(),
        "Specs: a plant fails a spec when its metric exceeds the threshold (or it diverged). The failure probability is failures / samples with its exact 95 % Clopper–Pearson interval, which stays valid with zero failures (the upper bound is then what the sample size can vouch for).".into(),
        "Sensitivity: Spearman's rank correlation ρ of each varying parameter with a metric, in [−1, 1]; ρ > 0 means plants with a larger parameter tend to have a larger metric. A disturbance phase is cyclic (phase 0.99 lies next to 0.01), so it gets Mardia's circular–linear correlation R in [0, 1] instead (written R = …; no sign, p-value from n·R² ~ χ²₂). \"Significant\" is p < 0.05, not corrected for the number of parameters tested.".into(),
        "Worst cases: the plants with the largest headline metric, replayed alone on the CPU in the batch's own arithmetic with full traces (so a trace is the run that was counted), and once more in f64 as a check of every metric (f32 batches of a smooth loop agree to about 1e-5; a loop that amplifies round-off is flagged). Each spec's worst plant (closest to failing it, or failing it by the most) and the first diverged plants are replayed too; a diverged plant's trace ends at its last finite sample, and the report says at which step, and which joint left its bound.".into(),
        "Paired comparison: the difference first − other on each plant where neither diverged; a negative mean difference and a fraction above 50 % favour the first controller.".into(),
    ]
}

/// The report's document: its parts in order (see the module docs).
pub fn build_doc(
    study: &Study,
    summary: &StudySummary,
    replays: &[ControllerReplay],
    figs: &HashMap<String, FigOut>,
    toml: &str,
    provenance: &Provenance,
) -> Vec<Block> {
    let mut d: Vec<Block> = Vec::new();
    let fig = |d: &mut Vec<Block>, stem: String| {
        if figs.contains_key(&stem) {
            d.push(Block::Fig(stem));
        }
    };
    // The answer first: the verdicts and warnings, every controller side by side, then
    // the sections; how to read and what was run after the results.
    push_header(&mut d, study, summary);
    push_at_a_glance(&mut d, summary);

    // Per controller.
    for (ci, cs) in summary.controllers.iter().enumerate() {
        controller_section(&mut d, study, summary, cs, ci, replays.get(ci), &fig);
    }

    push_comparisons(&mut d, summary, &fig);

    // The subset-simulation section (self-contained, report/subset.rs).
    push_pieces(
        &mut d,
        crate::report::subset::section(&summary.subset),
        &fig,
    );

    d.push(Block::H(
        2,
        "How to read this report".into(),
        "how-to-read".into(),
    ));
    d.push(Block::List(how_to_read()));
    push_what_was_run(&mut d, study, summary, provenance);
    push_step_check(&mut d, summary);
    push_parameters(&mut d, study, summary);

    push_figure_errors(&mut d, figs);

    d.push(Block::H(
        2,
        "Appendix: the resolved study".into(),
        "appendix".into(),
    ));
    d.push(Block::Details(
        "study.resolved.toml".into(),
        toml.to_string(),
    ));
    d
}

/// The title, the study's description, the verdicts and the warnings a reader must see
/// first.
fn push_header(d: &mut Vec<Block>, study: &Study, summary: &StudySummary) {
    d.push(Block::H(
        1,
        format!("Robustness study: {}", summary.study),
        "top".into(),
    ));
    if !study.description.is_empty() {
        d.push(Block::P(study.description.clone()));
    }
    push_verdicts(d, summary);
    for w in trust_warnings(study, summary) {
        d.push(Block::Note(format!("Warning: {w}")));
    }
}

/// Every controller side by side: its diverged runs, each spec's failure probability with
/// its interval, and the 50th and 95th percentiles of every key metric (display units).
fn push_at_a_glance(d: &mut Vec<Block>, summary: &StudySummary) {
    d.push(Block::H(2, "At a glance".into(), "glance".into()));
    let keys = crate::mc::key_metrics(&summary.headline);
    let specs: Vec<&str> = summary
        .controllers
        .first()
        .map(|c| c.specs.iter().map(|s| s.label.as_str()).collect())
        .unwrap_or_default();
    let mut head = vec!["controller".to_string(), "diverged".to_string()];
    head.extend(specs.iter().map(|l| format!("P(fail): {l}")));
    for m in &keys {
        let u = metric_unit(m).1;
        let u = if u.is_empty() {
            String::new()
        } else {
            format!(" [{u}]")
        };
        head.push(format!("`{m}` p50 / p95{u}"));
    }
    let rows = summary
        .controllers
        .iter()
        .map(|cs| {
            let mut row = vec![
                cs.name.clone(),
                format!("{} / {}", cs.diverged, cs.samples * cs.replicates),
            ];
            row.extend(cs.specs.iter().map(|sp| match &sp.probability {
                Some(p) => pct_interval(p),
                None => "n/a".into(),
            }));
            for m in &keys {
                let st = cs
                    .metrics
                    .iter()
                    .find(|x| &x.metric == m)
                    .and_then(|x| x.summary.as_ref());
                row.push(match st {
                    Some(x) => format!("{} / {}", mval(m, x.p50), mval(m, x.p95)),
                    None => "n/a".into(),
                });
            }
            row
        })
        .collect();
    d.push(Block::P(format!(
        "Every controller on the same {} plants{}: failure probabilities with their 95 % intervals, percentiles over the non-diverged runs. Each controller's section below has the details.",
        summary.samples,
        if summary.replicates > 1 {
            format!(" × {} noise replicates", summary.replicates)
        } else {
            String::new()
        }
    )));
    d.push(Block::Table { head, rows });
}

/// The verdicts first: one row per controller × spec with a `max_probability` (and per
/// subset simulation), the outcome in its own column (coloured in the html report).
fn push_verdicts(d: &mut Vec<Block>, summary: &StudySummary) {
    let Some(all) = summary.verdict else {
        return;
    };
    d.push(Block::H(
        2,
        format!("Verdict: {}", all.word()),
        "verdict".into(),
    ));
    let rows = summary
        .verdicts
        .iter()
        .map(|v| {
            vec![
                v.outcome.word().to_string(),
                v.controller.clone(),
                v.spec.clone(),
                v.estimate_text(),
                format!(
                    "{} at {}",
                    v.target_text(),
                    crate::report::format::pct(v.confidence)
                ),
                v.estimator.to_string(),
                v.to_decide_text(summary.samples),
            ]
        })
        .collect();
    d.push(Block::Table {
        head: [
            "verdict",
            "controller",
            "spec",
            "P(fail) [interval]",
            "accepted",
            "estimator",
            "to decide",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    });
    d.push(Block::P(
        "PASS: the whole interval of P(fail) lies at or below the accepted probability; FAIL: \
         it lies above it; UNDECIDED: it contains it, and more samples decide it. The interval \
         is the two-sided one at the spec's confidence (Clopper–Pearson; Korn–Graubard with \
         noise replicates; log-normal for subset simulation), so each end is a one-sided bound \
         at (1 + confidence)/2."
            .into(),
    ));
}

/// "What was run": the run's settings and its provenance, one table.
fn push_what_was_run(
    d: &mut Vec<Block>,
    study: &Study,
    summary: &StudySummary,
    provenance: &Provenance,
) {
    let h = summary.headline.as_str();
    d.push(Block::H(2, "What was run".into(), "run".into()));
    let ctrl_list = summary
        .controllers
        .iter()
        .map(|c| format!("{} ({})", c.name, c.kind))
        .collect::<Vec<_>>()
        .join(", ");
    let b = &study.sim.bounds;
    let rows = vec![
        vec!["study".into(), summary.study.clone()],
        vec!["samples".into(), summary.samples.to_string()],
        vec!["seed".into(), summary.seed.to_string()],
        vec!["sampling method".into(), summary.method.clone()],
        vec!["wall time".into(), format!("{} s", num(summary.seconds))],
        vec!["horizon".into(), format!("{} s", plain(study.sim.horizon))],
        vec![
            "step dt".into(),
            format!("{} s ({} RK4 steps)", plain(study.sim.dt), study.sim.steps),
        ],
        vec!["controller mode".into(), mode_text(study)],
        vec!["step-size self-check".into(), step_check_line(summary)],
        vec![
            "divergence bounds".into(),
            format!(
                "|e| > {} rad or |ė| > {} rad/s",
                plain(b.e_max),
                plain(b.ed_max)
            ),
        ],
        vec!["controllers".into(), ctrl_list],
        vec![
            "headline metric".into(),
            format!("`{h}`: {}", metric_description(h)),
        ],
        vec![
            "worst cases replayed".into(),
            format!(
                "{} per controller by the headline metric, each spec's worst plant and the first {} diverged plants",
                study.worst, study.worst
            ),
        ],
        // The actuator and sensor stage.
        vec!["digital implementation".into(), study.digital_summary()],
    ];
    let mut rows = rows;
    rows.extend(provenance.rows().into_iter().map(|(k, v)| vec![k, v]));
    d.push(Block::Table {
        head: vec!["".into(), "".into()],
        rows,
    });
}

/// The step-size self-check's table (when it was performed).
fn push_step_check(d: &mut Vec<Block>, summary: &StudySummary) {
    if let Some(sc) = &summary.step_check {
        d.push(Block::H(
            3,
            "Step-size self-check".into(),
            "step-check".into(),
        ));
        d.push(Block::P(format!(
            "The first {} sample(s) rerun in f64 on the CPU at dt = {} s and at dt/2; per controller and metric the largest relative change |a − b| / max(|a|, |b|) over those samples. Converged when every change is ≤ {:.0e}: {}.",
            sc.samples,
            plain(sc.dt),
            sc.tolerance,
            if sc.converged { "yes" } else { "*no*" }
        )));
        let rows = sc
            .rows
            .iter()
            .map(|r| {
                vec![
                    r.controller.clone(),
                    format!("`{}`", r.metric),
                    num(r.at_dt),
                    num(r.at_half),
                    if r.rel.is_finite() {
                        format!("{:.1e}", r.rel)
                    } else {
                        "∞".into()
                    },
                ]
            })
            .collect();
        d.push(Block::Table {
            head: [
                "controller",
                "metric (SI units)",
                "at dt",
                "at dt/2",
                "rel. change",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        });
    }
}

/// The varying plant parameters with their distributions (the fixed ones are in the
/// appendix's resolved study).
fn push_parameters(d: &mut Vec<Block>, study: &Study, summary: &StudySummary) {
    d.push(Block::H(
        3,
        "Varying plant parameters".into(),
        "parameters".into(),
    ));
    if summary.varying_parameters.is_empty() {
        d.push(Block::Note(
            "No plant parameter varies: every sample is the same plant.".into(),
        ));
    } else {
        let rows = summary
            .varying_parameters
            .iter()
            .map(|p| {
                let j = PARAMS.iter().position(|q| q.0 == p).unwrap_or(0);
                vec![
                    format!("`{p}`"),
                    param_what(p).to_string(),
                    param_unit(p).to_string(),
                    tidy_numbers(&format!("{}", study.dists[j])),
                ]
            })
            .collect();
        d.push(Block::Table {
            head: vec![
                "parameter".into(),
                "what".into(),
                "unit".into(),
                "distribution".into(),
            ],
            rows,
        });
    }
    d.push(Block::P(
        "The fixed parameters are in the resolved study, in the appendix and in study.resolved.toml.".into(),
    ));
}

/// The paired comparison of the controllers (several controllers only): the table, a
/// sentence per comparison on the headline metric, the figures.
fn push_comparisons(
    d: &mut Vec<Block>,
    summary: &StudySummary,
    fig: &dyn Fn(&mut Vec<Block>, String),
) {
    let h = summary.headline.as_str();
    if !summary.comparisons.is_empty() {
        d.push(Block::H(2, "Paired comparison".into(), "comparison".into()));
        d.push(Block::P(format!(
            "Differences first − other on the plants where neither controller diverged ({} is the first controller).",
            summary.controllers[0].name
        )));
        let mut rows = Vec::new();
        for c in &summary.comparisons {
            let (mean, ci, p, frac, n) = match &c.difference {
                Some(x) => (
                    mval(&c.metric, x.mean),
                    format!(
                        "[{}, {}]",
                        mval(&c.metric, x.ci95[0]),
                        mval(&c.metric, x.ci95[1])
                    ),
                    pval(x.p_value),
                    pct(x.frac_first_smaller),
                    x.n.to_string(),
                ),
                None => (
                    "n/a".into(),
                    "n/a".into(),
                    "n/a".into(),
                    "n/a".into(),
                    "< 2".into(),
                ),
            };
            rows.push(vec![
                format!("{} − {}", c.a, c.b),
                format!("`{}`", c.metric),
                metric_unit(&c.metric).1.to_string(),
                n,
                mean,
                ci,
                p,
                frac,
            ]);
        }
        d.push(Block::Table {
            head: vec![
                "a − b".into(),
                "metric".into(),
                "unit".into(),
                "pairs".into(),
                "mean difference".into(),
                "95 % CI".into(),
                "p (paired t)".into(),
                "plants where a is lower".into(),
            ],
            rows,
        });
        for c in summary.comparisons.iter().filter(|c| c.metric == h) {
            d.push(Block::P(comparison_sentence(c)));
        }
        fig(d, "compare-ecdf".into());
        fig(d, "compare-paired".into());
    }
}

/// The figures that could not be rendered, by stem (none: nothing is added).
fn push_figure_errors(d: &mut Vec<Block>, figs: &HashMap<String, FigOut>) {
    let mut failed: Vec<String> = figs
        .iter()
        .filter_map(|(k, f)| f.error.as_ref().map(|e| format!("{k}: {e}")))
        .collect();
    if !failed.is_empty() {
        failed.sort();
        d.push(Block::H(
            2,
            "Figures that could not be rendered".into(),
            "figure-errors".into(),
        ));
        d.push(Block::List(failed));
    }
}

fn comparison_sentence(c: &Comparison) -> String {
    let m = &c.metric;
    match &c.difference {
        None => format!(
            "{} and {} cannot be compared on `{m}`: fewer than 2 plants where neither diverged.",
            c.a, c.b
        ),
        Some(x) => {
            let sig = if x.ci95[0] > 0.0 || x.ci95[1] < 0.0 {
                "the 95 % interval excludes zero"
            } else {
                "the 95 % interval includes zero"
            };
            format!(
                "{} has a lower `{m}` than {} on {} of the same {} plants (neither diverged){}; mean difference {} − {} = {} [{}, {}] (95 % CI), {}, {sig}.",
                c.a,
                c.b,
                pct(x.frac_first_smaller),
                x.n,
                if x.frac_first_smaller < 0.5 {
                    format!(", i.e. {} is lower or equal on {}", c.b, pct(1.0 - x.frac_first_smaller))
                } else {
                    String::new()
                },
                c.a,
                c.b,
                mval_u(m, x.mean),
                mval(m, x.ci95[0]),
                mval(m, x.ci95[1]),
                p_is(x.p_value)
            )
        }
    }
}
