//! The report section of a subset spec: one self-contained section per
//! [`SubsetResult`], as a list of [`Piece`]s the study report renders (headings, text,
//! notes, tables), so that it moves unchanged into any document model.
//!
//! Every number comes from the [`SubsetResult`] (`summary.json` → `summary.subset`).

use crate::mc::subset::SubsetResult;
pub use crate::render::doc::Piece;
use crate::stats::subset::TARGET_ACCEPTANCE;

fn g(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.is_infinite() {
        if x > 0.0 { "∞" } else { "−∞" }.into()
    } else if (1e-3..1e4).contains(&x.abs()) {
        format!("{x:.4}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .into()
    } else {
        format!("{x:.3e}")
    }
}

fn opt(x: Option<f64>) -> String {
    x.map_or("n/a".into(), g)
}

/// The headline of one estimate: `P = 1.2e-5 (CoV 0.35, 95 % interval [..]) from N runs`.
pub fn headline(r: &SubsetResult) -> String {
    let interval = r.estimate.interval.map_or("no interval".into(), |[a, b]| {
        format!("95 % interval [{}, {}]", g(a), g(b))
    });
    format!(
        "P(fail) = {} (CoV {}, {interval}) from {} plant runs",
        g(r.estimate.probability),
        opt(r.estimate.cov),
        r.estimate.runs
    )
}

/// The section of every subset estimate of a study, in order.
pub fn section(results: &[SubsetResult]) -> Vec<Piece> {
    let mut d = Vec::new();
    if results.is_empty() {
        return d;
    }
    d.push(Piece::Heading(
        2,
        "Rare failures: subset simulation".into(),
        "subset".into(),
    ));
    d.push(Piece::Para(format!(
        "Subset simulation (Au & Beck 2001) writes P(fail) as a product of conditional probabilities of nested events {{metric > b_k}}, each threshold b_k the (1 − p0)-quantile of its level. The varying plant parameters are mapped to independent standard normals through their CDFs; each level's Markov chains (adaptive conditional sampling, Papaioannou et al. 2015: the candidate ρ_j·u_j + σ_j·ε_j with ρ_j = √(1 − σ_j²), σ_j = min(1, λ·ŝ_j), ŝ_j the spread of the level's seeds, λ adapted after every chain step towards an acceptance rate of {TARGET_ACCEPTANCE}) advance together, one batched run per chain step. The CoV is Au & Beck's formula with the chains' correlation γ; it treats the levels as uncorrelated, a lower bound: on test cases with a known answer it is 0.73–0.96 of the CoV observed over 100 repeated runs, and with measurement noise drawn afresh at every chain state about half of it; the interval treats the estimate as log-normal with that CoV: P·exp(±1.96·√ln(1 + CoV²)). A diverged plant counts as failing."
    )));
    for (i, r) in results.iter().enumerate() {
        let anchor = format!("subset-{i}");
        d.push(Piece::Heading(
            3,
            format!("{} under {}", r.spec, r.controller),
            anchor,
        ));
        d.push(Piece::Para(format!(
            "*{}*; {} levels, p0 = {}, {} samples per level, seed {}, on {} in {:.1} s.",
            headline(r),
            r.estimate.levels.len(),
            g(r.config.p0),
            r.config.samples_per_level,
            r.config.seed,
            r.backend,
            r.seconds
        )));
        if let Some(n) = r.plain_mc_equivalent {
            d.push(Piece::Para(format!(
                "Plain Monte Carlo would need about {} plants for the same CoV ((1 − P)/(P·CoV²)): {}× the runs used here.",
                g(n.round()),
                g((n / r.estimate.runs as f64 * 10.0).round() / 10.0)
            )));
        }
        if !r.estimate.reached {
            d.push(Piece::Note(format!(
                "The level cap ({}) was reached before the threshold {}: the estimate is the product up to the last level times its fraction above the threshold, and may be far too low (or 0). Raise max_levels.",
                r.config.max_levels,
                crate::report::format::mval_u(&r.metric, r.max)
            )));
        }
        // Thresholds in the metric's report unit (mm, mrad, …), as everywhere else.
        let m = r.metric.as_str();
        let unit = crate::results::units::metric_unit(m).1;
        let th = |x: f64| crate::report::format::mval(m, x);
        let rows = r
            .estimate
            .levels
            .iter()
            .map(|l| {
                vec![
                    l.level.to_string(),
                    l.conditioned_on.map_or("— (direct MC)".into(), th),
                    th(l.threshold),
                    g(l.probability),
                    l.runs.to_string(),
                    l.acceptance.map_or("—".into(), |a| format!("{a:.2}")),
                    l.spread.map_or("—".into(), |s| format!("{s:.2}")),
                    format!("{:.2}", l.gamma),
                    opt(l.cov),
                ]
            })
            .collect();
        let with = |h: &str| {
            if unit.is_empty() {
                h.to_string()
            } else {
                format!("{h} [{unit}]")
            }
        };
        d.push(Piece::Table {
            head: [
                "level".to_string(),
                with("conditioned on metric >"),
                with("next threshold"),
                "fraction above".into(),
                "runs".into(),
                "acceptance".into(),
                "λ".into(),
                "γ".into(),
                "level CoV".into(),
            ]
            .to_vec(),
            rows,
        });
        d.push(Piece::Para(format!(
            "What the failure region looks like: each varying parameter among the {} failing plants of the last level beside its prior (5 %, 50 %, 95 % quantiles; the last column is the failing plants' mean as a prior quantile, 0.5 = no shift).",
            r.failing_plants
        )));
        let q3 = |q: [f64; 3]| format!("{} / {} / {}", g(q[0]), g(q[1]), g(q[2]));
        let rows = r
            .failing_parameters
            .iter()
            .map(|p| {
                vec![
                    format!("`{}`", p.parameter),
                    q3(p.prior),
                    p.failing.map_or("n/a".into(), q3),
                    p.failing_mean_quantile
                        .map_or("n/a".into(), |q| format!("{q:.2}")),
                ]
            })
            .collect();
        d.push(Piece::Table {
            head: [
                "parameter",
                "prior 5/50/95 %",
                "failing 5/50/95 %",
                "failing mean as prior quantile",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        });
        match &r.design_point {
            None => d.push(Piece::Note(
                "No failing plant at the last level: no design point.".into(),
            )),
            Some(dp) => {
                d.push(Piece::Para(format!(
                    "Most likely failing plant found (the failing sample nearest the origin in standard-normal space, |u| = {}): batch value {}, f64 CPU replay {}.",
                    g(dp.beta),
                    opt(dp.batch_value),
                    if dp.replay_diverged {
                        "diverged".to_string()
                    } else {
                        opt(dp.replay_value)
                    }
                )));
                d.push(Piece::Table {
                    head: vec!["parameter".into(), "value".into()],
                    rows: dp
                        .parameters
                        .iter()
                        .map(|(n, v)| vec![format!("`{n}`"), g(*v)])
                        .collect(),
                });
            }
        }
    }
    d
}
