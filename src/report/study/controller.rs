//! The section of one controller in the study report: which plants diverged, the key
//! metrics, the specs, the sensitivity (Spearman, and the Sobol indices of a
//! `[sensitivity]` study), the worst cases with the replay check, each spec's worst plant and
//! the diverged plants.

use super::figures::slug;
use crate::mc::KEY_METRICS;
use crate::render::doc::{push_pieces, Block};
use crate::report::format::{mval, mval_u, num, p_is, pass_when, pct, pval, run_id};
use crate::results::replay::{CaseReplay, ControllerReplay};
use crate::results::summary::{
    ControllerSummary, Sensitivity, StatisticsBasis, StudySummary, CIRCULAR_LINEAR,
};
use crate::results::units::{metric_description, metric_unit, param_unit};
use crate::stats::Correlation;
use crate::study::Study;

/// The metrics of the per-controller table: headline, key metrics, peak torque, spec metrics.
fn table_metrics(study: &Study) -> Vec<String> {
    let mut v: Vec<String> = vec![study.headline.clone()];
    let more = KEY_METRICS
        .iter()
        .map(|s| s.to_string())
        .chain(std::iter::once("tau.max".to_string()))
        .chain(study.specs.iter().map(|s| s.metric.clone()));
    for m in more {
        if !v.contains(&m) {
            v.push(m);
        }
    }
    v
}

/// A correlation in a table: `+0.123` for Spearman's ρ, `R = 0.123` for a phase's
/// circular–linear R (unsigned), with `digits` decimals.
fn corr_cell(s: &Sensitivity, c: &Correlation, digits: usize) -> String {
    if s.measure == CIRCULAR_LINEAR {
        format!("R = {:.*}", digits, c.rho)
    } else {
        format!("{:+.*}", digits, c.rho)
    }
}

/// The section of controller `ci` (anchors and figure stems start with its slug).
pub(crate) fn controller_section(
    d: &mut Vec<Block>,
    study: &Study,
    summary: &StudySummary,
    cs: &ControllerSummary,
    ci: usize,
    replay: Option<&ControllerReplay>,
    fig: &dyn Fn(&mut Vec<Block>, String),
) {
    let h = summary.headline.as_str();
    let sl = slug(ci, &cs.name);
    let n = cs.samples * cs.replicates;
    d.push(Block::H(
        2,
        format!("Controller {} ({})", cs.name, cs.kind),
        sl.clone(),
    ));
    let all_diverged = n > 0 && cs.diverged == n;
    push_divergence_note(d, cs, all_diverged);

    // Key metrics.
    if !all_diverged {
        push_key_metrics(d, study, cs, &sl);
        if let Some(r) = replay {
            push_period_two_note(d, cs, &r.median_plant);
        }
        super::noise::push_noise(d, cs, &sl);
    }

    push_specs(d, cs, &sl, &summary.statistics);
    if all_diverged {
        if let Some(t) = replay.and_then(|r| r.median_plant.diverged_at) {
            d.push(Block::P(format!(
                "The median plant (every distribution at its median) diverges too under {}, at t = {} s (replay).",
                cs.name,
                num(t)
            )));
        }
        return;
    }
    fig(d, format!("{sl}-headline"));
    fig(d, format!("{sl}-metrics"));

    push_sensitivity(d, cs, h, &sl, fig, &summary.statistics);

    // Sobol indices beside the Spearman table.
    if let Some(sb) = &summary.sobol {
        push_pieces(d, crate::report::sobol::section(sb, ci, &sl), fig);
        super::noise::push_sobol_noise(d, cs);
    }

    push_worst_cases(d, study, summary, cs, replay, &sl, fig);
}

/// How many plants diverged (and which), or that none did.
fn push_divergence_note(d: &mut Vec<Block>, cs: &ControllerSummary, all_diverged: bool) {
    let n = cs.samples * cs.replicates;
    let what = if cs.replicates > 1 { "runs" } else { "plants" };
    if all_diverged {
        d.push(Block::Note(format!(
            "Every {} diverged ({} of {n}): there are no statistics to show, and every spec failed on every plant.",
            if cs.replicates > 1 { "run" } else { "plant" },
            cs.diverged
        )));
    } else if cs.diverged > 0 {
        let shown: Vec<String> = cs
            .diverged_ids
            .iter()
            .take(20)
            .map(|i| i.to_string())
            .collect();
        let more = if cs.diverged_ids.len() > 20 {
            ", …"
        } else {
            ""
        };
        d.push(Block::Note(format!(
            "{} of {n} {what} diverged (samples {}{more}). Diverged {what} are excluded from the statistics below and counted as failures of every spec.",
            cs.diverged,
            shown.join(", ")
        )));
    } else {
        d.push(Block::P(format!(
            "No {} diverged (0 of {n}). (A diverged {} would be excluded from the statistics and counted as a failure of every spec.)",
            &what[..what.len() - 1],
            &what[..what.len() - 1]
        )));
    }
}

/// The table of the key metrics: mean with its interval, sd and percentiles.
fn push_key_metrics(d: &mut Vec<Block>, study: &Study, cs: &ControllerSummary, sl: &str) {
    d.push(Block::H(3, "Key metrics".into(), format!("{sl}-metrics")));
    let mut rows = Vec::new();
    for m in table_metrics(study) {
        let unit = metric_unit(&m).1.to_string();
        let s = cs
            .metrics
            .iter()
            .find(|x| x.metric == m)
            .and_then(|x| x.summary.as_ref());
        let mut row = vec![format!("`{m}`"), metric_description(&m), unit];
        match s {
            Some(s) => {
                row.push(s.n.to_string());
                row.push(match s.mean_ci95 {
                    Some(ci) => format!(
                        "{} [{}, {}]",
                        mval(&m, s.mean),
                        mval(&m, ci[0]),
                        mval(&m, ci[1])
                    ),
                    None => format!("{} (no interval: n = 1)", mval(&m, s.mean)),
                });
                // One value has no spread estimate: no sd either (summary.json keeps 0).
                row.push(if s.n < 2 {
                    "n/a".into()
                } else {
                    mval(&m, s.sd)
                });
                for v in [s.p5, s.p50, s.p95, s.p99, s.max] {
                    row.push(mval(&m, v));
                }
            }
            None => row.extend(std::iter::repeat_n("n/a".to_string(), 8)),
        }
        rows.push(row);
    }
    d.push(Block::Table {
        head: [
            "metric",
            "what",
            "unit",
            "n",
            "mean [95 % CI]",
            "sd",
            "p5",
            "p50",
            "p95",
            "p99",
            "max",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect(),
        rows,
    });
}

/// Each spec's failures and failure probability with its interval.
fn push_specs(d: &mut Vec<Block>, cs: &ControllerSummary, sl: &str, basis: &StatisticsBasis) {
    let reps = cs.replicates > 1;
    d.push(Block::H(3, "Specs".into(), format!("{sl}-specs")));
    if cs.specs.is_empty() {
        d.push(Block::P("The study defines no spec.".into()));
    } else {
        if let Some(p) = basis_sentence(basis) {
            d.push(Block::P(p));
        }
        let rows = cs
            .specs
            .iter()
            .map(|sp| {
                let (p, int) = match &sp.probability {
                    Some(p) => (pct(p.p_hat), format!("[{}, {}]", pct(p.lo), pct(p.hi))),
                    None => ("n/a".into(), "n/a".into()),
                };
                vec![
                    sp.label.clone(),
                    pass_when(&sp.metric, sp.min, sp.max),
                    format!("{} / {}", sp.failures, sp.runs),
                    p,
                    int,
                ]
            })
            .collect();
        d.push(Block::Table {
            head: vec![
                "spec".into(),
                "pass when".into(),
                if reps {
                    "failures / runs"
                } else {
                    "failures / samples"
                }
                .into(),
                "failure probability".into(),
                format!(
                    "{}{}",
                    if reps {
                        "95 % CI (Korn–Graubard, plants as clusters)"
                    } else {
                        "95 % CI (Clopper–Pearson)"
                    },
                    if basis.intervals.is_some() {
                        ", approximate"
                    } else {
                        ""
                    }
                ),
            ],
            rows,
        });
        super::noise::push_spec_plants(d, cs);
        for sp in &cs.specs {
            if let (0, Some(p)) = (sp.failures, &sp.probability) {
                d.push(Block::P(format!(
                    "No failure of \"{}\" in {} {}: its failure probability is below {} with 95 % confidence.",
                    sp.label,
                    sp.runs,
                    if reps { "runs" } else { "plants" },
                    pct(p.hi)
                )));
            }
        }
    }
}

/// The share of control ticks above which a replay's torque is said to sit in a period-2
/// cycle (its change reverses at nearly every tick).
pub const PERIOD_TWO: f64 = 0.9;

/// A note when the median plant's torque reverses its change at nearly every control tick:
/// the law alternates ±K from tick to tick, the switching term averages out over two ticks,
/// and its gain moves the torque metrics rather than the error (fixed-gain SMC at K = 15
/// and K = 100 track alike, with six times different torque RMS).
fn push_period_two_note(d: &mut Vec<Block>, cs: &ControllerSummary, median: &CaseReplay) {
    let sw = &median.switching;
    let f = [sw.fraction(0), sw.fraction(1)];
    if f.iter().all(|&x| x < PERIOD_TWO) {
        return;
    }
    d.push(Block::Note(format!(
        "{} sits in a period-2 cycle on the median plant: its torque's change reverses sign at {} (joint 1) and {} (joint 2) of {} control ticks. The switching term alternates between its extremes from tick to tick and averages out over two ticks, so the tracking error is set by the rest of the law, and a larger switching gain moves the torque (`tau.rms`, `tv`), hardly the error.",
        cs.name,
        pct(f[0]),
        pct(f[1]),
        sw.ticks
    )));
}

/// What the spec and sensitivity tables count and how far their intervals hold, when that
/// is not simply every sample drawn independently.
fn basis_sentence(basis: &StatisticsBasis) -> Option<String> {
    let rows = basis.saltelli().then(|| {
        format!(
            "Counted over the {} rows of matrices A and B of the Saltelli design, not all {} plants: an A_B^(i) row repeats all but one parameter of its base row in A, so it is not a further independent robot (the Sobol indices use every row; the key metrics use every row, and their means' intervals take each base row's rows as one cluster).",
            basis.samples, basis.of
        )
    });
    let intervals = basis.intervals.map(|n| format!("The intervals are {n}."));
    match (rows, intervals) {
        (None, None) => None,
        (a, b) => Some(a.into_iter().chain(b).collect::<Vec<_>>().join(" ")),
    }
}

/// What drives the headline metric: the ranked correlations, the strongest driver in a
/// sentence, the correlations with every key metric, and their figures.
fn push_sensitivity(
    d: &mut Vec<Block>,
    cs: &ControllerSummary,
    h: &str,
    sl: &str,
    fig: &dyn Fn(&mut Vec<Block>, String),
    basis: &StatisticsBasis,
) {
    d.push(Block::H(
        3,
        "What drives the error: sensitivity".into(),
        format!("{sl}-sensitivity"),
    ));
    let mut sens: Vec<&Sensitivity> = cs.sensitivities.iter().filter(|s| s.metric == h).collect();
    if sens.is_empty() {
        d.push(Block::P(
            "No plant parameter varies, so there is no sensitivity to rank.".into(),
        ));
    } else {
        let key = |s: &Sensitivity| s.correlation.as_ref().map_or(-1.0, |c| c.rho.abs());
        sens.sort_by(|a, b| key(b).total_cmp(&key(a)));
        d.push(Block::P(format!(
            "Spearman rank correlation ρ of each varying parameter with `{h}`{}{}, strongest first (a phase is cyclic, so a rank of it means nothing: phases get Mardia's circular–linear correlation R in [0, 1] instead, which has no sign){}:",
            if cs.replicates > 1 { " (each plant's mean over its replicates)" } else { "" },
            if basis.saltelli() { format!(" over the {} independent rows A and B of the Saltelli design", basis.samples) } else { String::new() },
            if cs.replicates > 1 { "; the last row is the sensor noise's share of a run's variance" } else { "" }
        )));
        let mut table = ranked_sensitivity_table(&sens);
        push_noise_row(&mut table, cs, h);
        d.push(table);
        d.push(Block::P(strongest_driver(&sens, h)));
        d.push(Block::P(
            "ρ against every key metric (R for a phase; * : p < 0.05):".into(),
        ));
        d.push(key_metric_correlations(cs, &sens));
        fig(d, format!("{sl}-sensitivity"));
        fig(d, format!("{sl}-scatter"));
    }
}

/// The parameters ranked by the strength of their correlation with the headline metric.
fn ranked_sensitivity_table(sens: &[&Sensitivity]) -> Block {
    let rows = sens
        .iter()
        .enumerate()
        .map(|(r, s)| match &s.correlation {
            Some(c) => vec![
                (r + 1).to_string(),
                format!("`{}`", s.parameter),
                corr_cell(s, c, 3),
                pval(c.p_value),
                if c.p_value < 0.05 { "yes" } else { "no" }.into(),
            ],
            None => vec![
                (r + 1).to_string(),
                format!("`{}`", s.parameter),
                "n/a".into(),
                "n/a".into(),
                "n/a".into(),
            ],
        })
        .collect();
    Block::Table {
        head: vec![
            "rank".into(),
            "parameter".into(),
            "ρ (R: phase)".into(),
            "p".into(),
            "significant at 5 %".into(),
        ],
        rows,
    }
}

/// The sentence on the strongest driver of `h` (`sens` ranked, strongest first).
fn strongest_driver(sens: &[&Sensitivity], h: &str) -> String {
    let top = sens
        .first()
        .and_then(|s| s.correlation.as_ref().map(|c| (s, c)));
    match top {
        Some((s, c)) if c.p_value < 0.05 && s.measure == CIRCULAR_LINEAR => format!(
            "The strongest driver of `{h}` is the phase `{}` (circular–linear R = {:.3}, {}): `{h}` depends on where in its cycle the phase lies.",
            s.parameter,
            c.rho,
            p_is(c.p_value),
        ),
        Some((s, c)) if c.p_value < 0.05 => format!(
            "The strongest driver of `{h}` is `{}` (ρ = {:+.3}, {}): plants with a {} `{}` tend to have a {} `{h}`.",
            s.parameter,
            c.rho,
            p_is(c.p_value),
            if c.rho > 0.0 { "larger" } else { "smaller" },
            s.parameter,
            "larger"
        ),
        Some(_) => format!("No parameter has a significant rank correlation with `{h}` at the 5 % level."),
        None => format!("The correlations with `{h}` are undefined (too few plants or a constant metric)."),
    }
}

/// ρ (R for a phase) of each parameter, in the ranked order, against every key metric.
fn key_metric_correlations(cs: &ControllerSummary, sens: &[&Sensitivity]) -> Block {
    let mut metrics: Vec<String> = Vec::new();
    for s in &cs.sensitivities {
        if !metrics.contains(&s.metric) {
            metrics.push(s.metric.clone());
        }
    }
    let params: Vec<String> = sens.iter().map(|s| s.parameter.clone()).collect();
    let rows = params
        .iter()
        .map(|p| {
            let mut row = vec![format!("`{p}`")];
            for m in &metrics {
                let c = cs
                    .sensitivities
                    .iter()
                    .find(|s| &s.parameter == p && &s.metric == m)
                    .and_then(|s| s.correlation.as_ref());
                row.push(match c {
                    Some(c) => {
                        let s = cs
                            .sensitivities
                            .iter()
                            .find(|s| &s.parameter == p && &s.metric == m)
                            .expect("found above");
                        let star = if c.p_value < 0.05 { " *" } else { "" };
                        format!("{}{star}", corr_cell(s, c, 2))
                    }
                    None => "n/a".into(),
                });
            }
            row
        })
        .collect();
    let mut head = vec!["parameter".to_string()];
    head.extend(metrics.iter().map(|m| format!("`{m}`")));
    Block::Table { head, rows }
}

/// The headline's worst cases against their f64 replays, the replay check, the median
/// plant, the figure, then each spec's worst plant and the first diverged plants.
fn push_worst_cases(
    d: &mut Vec<Block>,
    study: &Study,
    summary: &StudySummary,
    cs: &ControllerSummary,
    replay: Option<&ControllerReplay>,
    sl: &str,
    fig: &dyn Fn(&mut Vec<Block>, String),
) {
    let h = summary.headline.as_str();
    d.push(Block::H(3, "Worst cases".into(), format!("{sl}-worst")));
    if cs.worst.is_empty() {
        d.push(Block::P(
            "No worst case to show (no non-diverged plant, or the study asks for none).".into(),
        ));
        // The diverged plants are still shown.
        push_pieces(d, crate::report::worst::section(study, cs, replay, sl), fig);
        return;
    }
    d.push(Block::P(format!(
        "The {} {} with the largest `{h}` (sample ids are the `sample` column of samples.csv{}), replayed on the CPU in {} and checked in f64:",
        cs.worst.len(),
        if cs.replicates > 1 { "runs" } else { "plants" },
        if cs.replicates > 1 { ", r the `replicate` column" } else { "" },
        replay.map_or("the batch's arithmetic".into(), |r| replay_arithmetic(&r.median_plant))
    )));
    d.push(worst_cases_table(cs, replay, h));
    if let Some(rp) = replay {
        push_replay_check(d, summary, cs, rp, h);
    }
    fig(d, format!("{sl}-worst"));
    fig(d, format!("{sl}-zoom"));
    // Each spec's worst plant and the first diverged plants.
    push_pieces(d, crate::report::worst::section(study, cs, replay, sl), fig);
}

/// The worst cases: batch value, varying parameters, f64 replay value and the relative
/// difference.
fn worst_cases_table(cs: &ControllerSummary, replay: Option<&ControllerReplay>, h: &str) -> Block {
    let vary: Vec<String> = cs.worst[0]
        .parameters
        .iter()
        .map(|(p, _)| p.clone())
        .collect();
    let mut head = vec!["rank".to_string(), "sample".into(), format!("{h} (batch)")];
    head.extend(vary.iter().map(|p| match param_unit(p) {
        "" => format!("`{p}`"),
        u => format!("`{p}` ({u})"),
    }));
    head.push(format!("{h} (replay)"));
    head.push("replay − batch".into());
    head.push("f64 check − batch".into());
    let rows = cs
        .worst
        .iter()
        .enumerate()
        .map(|(r, w)| {
            let mut row = vec![
                (r + 1).to_string(),
                run_id(w.sample, w.replicate, cs.replicates),
                mval_u(h, w.value),
            ];
            row.extend(w.parameters.iter().map(|(_, v)| num(*v)));
            let rp = replay.and_then(|rp| {
                rp.worst
                    .iter()
                    .find(|x| x.sample == Some(w.sample) && x.replicate == w.replicate)
            });
            match rp {
                Some(x) => {
                    row.push(match (x.replay_value, x.diverged) {
                        (Some(v), _) => mval_u(h, v),
                        (None, true) => "diverged".into(),
                        (None, false) => "n/a".into(),
                    });
                    row.push(x.rel_diff.map_or("n/a".into(), |v| format!("{v:.1e}")));
                    row.push(x.f64_rel_diff.map_or("n/a".into(), |v| format!("{v:.1e}")));
                }
                None => {
                    row.push("not replayed".into());
                    row.push("n/a".into());
                    row.push("n/a".into());
                }
            }
            row
        })
        .collect();
    Block::Table { head, rows }
}

/// The largest batch-versus-replay difference, and the median plant's value.
fn push_replay_check(
    d: &mut Vec<Block>,
    summary: &StudySummary,
    cs: &ControllerSummary,
    rp: &ControllerReplay,
    h: &str,
) {
    let diffs: Vec<f64> = rp.worst.iter().filter_map(|w| w.rel_diff).collect();
    let max = diffs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let exact = rp.median_plant.exact;
    if diffs.is_empty() {
        d.push(Block::Note(
            "The replay check has no value: the replays diverged.".into(),
        ));
    } else {
        d.push(Block::P(format!(
            "Replay check: each case is replayed alone on the CPU in {}, {}; the largest relative difference from its batch value ({}) is {max:.1e} over {} case(s){}.",
            rp.median_plant.arithmetic,
            if exact {
                "the batch's own arithmetic, so its trace is the run that was counted"
            } else {
                "the CPU twin of the batch's f32 arithmetic (the GPU rounds some operations differently, so a sensitive loop can part from it)"
            },
            summary.backend,
            diffs.len(),
            if exact && max == 0.0 { " (bit for bit)" } else { "" }
        )));
    }
    push_f64_check(d, cs, rp);
    let nom = &rp.median_plant;
    d.push(Block::P(match (nom.replay_value, nom.diverged_at) {
        (Some(v), _) => format!(
            "The median plant (every distribution at its median; not necessarily the paper's nominal robot) gives `{h}` = {} under {}.",
            mval_u(h, v),
            cs.name
        ),
        (None, Some(t)) => format!(
            "The median plant diverged under {} at t = {} s.",
            cs.name,
            num(t)
        ),
        (None, None) => format!("The median plant gives no `{h}` under {}.", cs.name),
    }));
}

/// The replay's arithmetic in words.
fn replay_arithmetic(r: &CaseReplay) -> String {
    format!(
        "{} ({})",
        r.arithmetic,
        if r.exact {
            "the batch's own"
        } else {
            "the CPU twin"
        }
    )
}

/// The f64 check of every replayed run: its largest difference over the key and spec
/// metrics and over every metric, and what it means when the loop amplifies round-off.
fn push_f64_check(d: &mut Vec<Block>, cs: &ControllerSummary, rp: &ControllerReplay) {
    let checked: Vec<&CaseReplay> = rp.worst.iter().filter(|w| !w.checks.is_empty()).collect();
    if checked.is_empty() || rp.median_plant.arithmetic == "f64" {
        return;
    }
    let key = checked
        .iter()
        .flat_map(|w| w.checks.iter())
        .filter_map(|c| c.f64_rel.map(|r| (r, c.metric.as_str())))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    let all = checked
        .iter()
        .filter_map(|w| w.f64_worst.as_ref())
        .max_by(|a, b| a.1.total_cmp(&b.1));
    if let (Some((kr, km)), Some((am, ar))) = (key, all) {
        d.push(Block::P(format!(
            "f64 check: the same runs in f64 differ from the batch by up to {kr:.1e} on the key and spec metrics (`{km}`), and by up to {ar:.1e} over every metric (`{am}`); per case and metric in summary.json (`worst_replay[].worst[].checks`)."
        )));
    }
    let sensitive = checked.iter().filter(|w| w.round_off_sensitive).count();
    if sensitive > 0 {
        d.push(Block::Note(format!(
            "This loop is sensitive to round-off: {sensitive} of {} replayed runs part from their f64 check by more than {:.0e} on a key or spec metric (f32 rounding alone moves a smooth loop by about 1e-6). An ulp can flip an encoder count or a switching sign, and the loop amplifies it, as on hardware. Per-plant values under {} are therefore realizations of the arithmetic and the noise, not functions of the plant's parameters: read the distributions{}, not a single plant's number.",
            checked.len(),
            crate::results::replay::ROUND_OFF_SENSITIVE,
            cs.name,
            if cs.replicates > 1 { " and the noise shares above" } else { "" }
        )));
    }
}

/// The "sensor noise" row of the ranked sensitivity table: the noise's share of the
/// headline's variance (a share of variance, not a correlation), with replicates only.
fn push_noise_row(table: &mut Block, cs: &ControllerSummary, h: &str) {
    let Block::Table { rows, .. } = table else {
        return;
    };
    let Some(n) = cs.noise.iter().find(|n| n.metric == h) else {
        return;
    };
    let text = super::noise::share_text(n).unwrap_or_else(|| "n/a".into());
    let significant = n
        .split
        .as_ref()
        .and_then(|s| s.noise_share_ci95)
        .map_or("n/a", |[lo, _]| if lo > 0.0 { "yes" } else { "no" });
    rows.push(vec![
        "—".into(),
        "sensor noise".into(),
        format!("share of variance {text}"),
        "n/a".into(),
        significant.into(),
    ]);
}
