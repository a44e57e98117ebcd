//! The report's account of a study with noise replicates: how many runs each plant had, what
//! a per-plant value means, the share of each key metric's variance that the measurement
//! noise causes (with its interval), and how each spec's failures fall on the plants.

use crate::render::doc::Block;
use crate::report::format::{mval, pct};
use crate::results::summary::{ControllerSummary, NoiseSplit};
use crate::results::units::metric_unit;

/// A noise share with its interval: `42 % [38 %, 46 %]`.
pub(crate) fn share_text(n: &NoiseSplit) -> Option<String> {
    let s = n.split.as_ref()?;
    let share = s.noise_share?;
    Some(match s.noise_share_ci95 {
        Some([lo, hi]) => format!("{} [{}, {}]", pct(share), pct(lo), pct(hi)),
        None => pct(share),
    })
}

/// The section on replicates and the variance split (nothing without replicates).
pub(crate) fn push_noise(d: &mut Vec<Block>, cs: &ControllerSummary, sl: &str) {
    if cs.replicates < 2 {
        return;
    }
    d.push(Block::H(
        3,
        "Sensor noise: how much of the spread is noise".into(),
        format!("{sl}-noise"),
    ));
    d.push(Block::P(format!(
        "Each of the {} plants ran {} times with the same parameters and independent measurement-noise streams ({} runs). A plant's value in one run is a realization: the noise decides part of it. The statistics above are over all runs; their mean intervals and the spec intervals count a plant, not a run, as the independent unit. The sensitivities below use each plant's mean over its replicates, so they rank the parameters' effect on the noise-averaged metric.",
        cs.samples,
        cs.replicates,
        cs.samples * cs.replicates
    )));
    d.push(Block::P(
        "The law of total variance splits a run's variance into the noise's part (the variance among a plant's replicates, pooled) and the parameters' part (the variance of the plants' true means), by the one-way random-effects analysis of variance; the interval is a percentile bootstrap over whole plants (1000 resamples):".into(),
    ));
    let rows = cs
        .noise
        .iter()
        .map(|n| {
            let unit = metric_unit(&n.metric).1;
            let sd = |v: f64| format!("{} {unit}", mval(&n.metric, v.sqrt()));
            match &n.split {
                Some(s) => vec![
                    format!("`{}`", n.metric),
                    share_text(n).unwrap_or_else(|| "n/a (constant)".into()),
                    sd(s.within),
                    sd(s.between),
                    format!("{} / {}", s.plants, s.values),
                ],
                None => vec![
                    format!("`{}`", n.metric),
                    "n/a".into(),
                    "n/a".into(),
                    "n/a".into(),
                    "n/a".into(),
                ],
            }
        })
        .collect();
    d.push(Block::Table {
        head: vec![
            "metric".into(),
            "noise share of a run's variance [95 % CI]".into(),
            "sd within a plant (noise)".into(),
            "sd of plant means (parameters)".into(),
            "plants / runs".into(),
        ],
        rows,
    });
    if let Some((m, t)) = cs
        .noise
        .iter()
        .filter_map(|n| Some((n, n.split.as_ref()?.noise_share?)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .and_then(|(n, _)| Some((n.metric.clone(), share_text(n)?)))
    {
        d.push(Block::P(format!(
            "The noise weighs most on `{m}` ({t} of its variance). Where that share is large, a single run says little about its plant: compare plants by their means over replicates, or raise `noise_replicates`."
        )));
    }
}

/// How a spec's failures fall on the plants (nothing without replicates).
pub(crate) fn push_spec_plants(d: &mut Vec<Block>, cs: &ControllerSummary) {
    if cs.replicates < 2 {
        return;
    }
    let rows: Vec<Vec<String>> = cs
        .specs
        .iter()
        .filter_map(|sp| {
            let p = sp.plants.as_ref()?;
            let worst = p
                .worst
                .iter()
                .take(5)
                .map(|(i, k, m)| format!("{i} ({k}/{m})"))
                .collect::<Vec<_>>()
                .join(", ");
            Some(vec![
                sp.label.clone(),
                p.never.to_string(),
                p.sometimes.to_string(),
                p.always.to_string(),
                format!("{:.0}", p.effective_n),
                if worst.is_empty() {
                    "none".into()
                } else {
                    worst
                },
            ])
        })
        .collect();
    if rows.is_empty() {
        return;
    }
    d.push(Block::P(format!(
        "Per plant, the failure probability is the fraction of its {} replicates that fail. A plant that fails *sometimes* is one the noise decides. The interval above uses the effective sample size of the clustered runs (Korn–Graubard: between the plants and the runs):",
        cs.replicates
    )));
    d.push(Block::Table {
        head: vec![
            "spec".into(),
            "plants that never fail".into(),
            "sometimes".into(),
            "always".into(),
            "effective n".into(),
            "most failing plants (failed/replicates)".into(),
        ],
        rows,
    });
}

/// Beside the Sobol indices (of the plant means), the "sensor noise" row: the noise's share
/// of a single run's variance of each key metric (nothing without replicates).
pub(crate) fn push_sobol_noise(d: &mut Vec<Block>, cs: &ControllerSummary) {
    if cs.replicates < 2 {
        return;
    }
    let rows: Vec<Vec<String>> = cs
        .noise
        .iter()
        .map(|n| {
            vec![
                "sensor noise".into(),
                format!("`{}`", n.metric),
                share_text(n).unwrap_or_else(|| "n/a".into()),
            ]
        })
        .collect();
    d.push(Block::P(format!(
        "The Sobol indices above are of each design row's mean over its {} noise replicates. The noise itself, as one more input, carries this share of a single run's variance:",
        cs.replicates
    )));
    d.push(Block::Table {
        head: vec![
            "input".into(),
            "metric".into(),
            "share of a run's variance [95 % CI]".into(),
        ],
        rows,
    });
}
