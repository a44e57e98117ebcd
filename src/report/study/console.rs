//! What the terminal shows after a run ([`console_summary`]) and the warnings a reader must
//! see before trusting the numbers ([`trust_warnings`]; the report puts them at its top).

use crate::report::format::{mval_u, pct, pct_interval, plain};
use crate::results::summary::StudySummary;
use crate::sim::stability::StepCheck;
use crate::sim::Mode;
use crate::study::Study;
use std::fmt::Write as _;

/// What a reader must know before trusting the numbers: a discontinuous law run in
/// continuous mode (its chattering and torque are understated), and the step-size
/// self-check (a headline or spec metric that changes by more than the tolerance at dt/2, or
/// the check not performed). One line each; the report puts them at its top and the console
/// summary prints them as warnings.
pub fn trust_warnings(study: &Study, summary: &StudySummary) -> Vec<String> {
    let mut w = Vec::new();
    if matches!(study.sim.mode, Mode::Continuous) {
        for c in study
            .controllers
            .iter()
            .filter(|c| c.kind.is_discontinuous())
        {
            w.push(format!(
                "{} ({}) has a discontinuous law (K·sgn(s)) and runs in continuous mode: the RK4-weighted torque hides its switching inside each step, so its chattering (tv) and torque figures are understated. Run it in sampled mode (sim.mode = \"sampled\" with a control_rate) to see what a digital controller applies.",
                c.name,
                c.kind.name()
            ));
        }
    }
    // The step bound dt·λ_fast is a prediction from the model's fast mode; the self-check
    // measures the step's effect: one verdict per controller, the measured one, with the
    // bound beside it.
    for c in &study.controllers {
        let StepCheck::Warn(bound) = study.step_check(c, &study.model) else {
            continue;
        };
        let measured = summary.step_check.as_ref().map(|sc| {
            let worst = sc.worst(Some(&c.name));
            (worst, worst <= sc.tolerance, sc.tolerance, sc.samples)
        });
        w.push(match measured {
            None => format!("Step bound for {}: {bound}.", c.name),
            Some((worst, true, tol, n)) => format!(
                "Step size for {}: converged, as measured by the self-check (largest relative change {worst:.1e} ≤ {tol:.0e} between dt and dt/2 on {n} sample(s)), although the step bound predicted it might not be: {bound}. The measurement is the verdict; the bound takes the model's fastest mode at its gains and can be pessimistic.",
                c.name
            ),
            Some((worst, false, tol, n)) => format!(
                "Step size for {}: NOT converged — the self-check measured a relative change of {} > {tol:.0e} between dt and dt/2 on {n} sample(s), as the step bound predicted: {bound}.",
                c.name,
                if worst.is_finite() { format!("{worst:.1e}") } else { "∞".into() }
            ),
        });
    }
    match &summary.step_check {
        None => w.push(
            "The step-size self-check was not performed (--step-check 0): nothing here says the step dt is small enough.".into(),
        ),
        Some(sc) => {
            for r in &sc.not_converged {
                let change = if r.rel.is_finite() {
                    format!("changes by {:.1e} (relative)", r.rel)
                } else {
                    "cannot be compared".into()
                };
                w.push(format!(
                    "Step-size self-check: {} `{}` {change} between dt = {} s and dt/2 on {} sample(s), beyond the tolerance {:.0e}: reduce sim.dt before trusting it.",
                    r.controller,
                    r.metric,
                    plain(sc.dt),
                    sc.samples,
                    sc.tolerance
                ));
            }
        }
    }
    w
}

/// One line on the step-size self-check for the report and console.
pub(crate) fn step_check_line(summary: &StudySummary) -> String {
    match &summary.step_check {
        None => "not performed".into(),
        Some(sc) => {
            let worst = sc.worst(None);
            format!(
                "{}: largest relative change of {} metric(s) × {} controller(s) between dt = {} s and dt/2 is {:.1e} on {} sample(s) in f64 (tolerance {:.0e})",
                if sc.converged { "converged" } else { "NOT converged" },
                sc.rows.len() / summary.controllers.len().max(1),
                summary.controllers.len(),
                plain(sc.dt),
                worst,
                sc.samples,
                sc.tolerance
            )
        }
    }
}

/// The verdict of every spec with a `max_probability` as one line each (empty without):
/// `PASS  afsmc · label: P(fail) 0.12 % [0 %, 0.37 %] ≤ 1 % at 95 % (monte carlo)`, with what
/// would decide an undecided one.
pub fn verdict_lines(summary: &StudySummary) -> Vec<String> {
    summary
        .verdicts
        .iter()
        .map(|v| {
            let rel = match v.outcome {
                crate::stats::verdict::Outcome::Pass => "≤",
                crate::stats::verdict::Outcome::Fail => ">",
                crate::stats::verdict::Outcome::Undecided => "straddles",
            };
            let decide = v.to_decide_text(summary.samples);
            format!(
                "{:<9} {} · {}: P(fail) {} {rel} {} at {} ({}){}",
                v.outcome.word(),
                v.controller,
                v.spec,
                v.estimate_text(),
                crate::report::format::prob(v.max_probability),
                pct(v.confidence),
                v.estimator,
                if decide.is_empty() {
                    String::new()
                } else {
                    format!("; {decide}")
                }
            )
        })
        .collect()
}

/// A few lines for the terminal: the verdicts first, then per controller the headline p50/p95/max, the diverged
/// count, each spec's failure probability with its 95 % interval.
pub fn console_summary(study: &Study, summary: &StudySummary) -> String {
    let mut s = String::new();
    let h = &study.headline;
    let _ = writeln!(
        s,
        "{}: {} samples{}, {} controller(s), {} in {:.1} s",
        summary.study,
        summary.samples,
        if summary.replicates > 1 {
            format!(" × {} noise replicates", summary.replicates)
        } else {
            String::new()
        },
        summary.controllers.len(),
        summary.backend,
        summary.seconds
    );
    if let Some(o) = summary.verdict {
        let _ = writeln!(s, "  verdict: {}", o.word());
        for l in verdict_lines(summary) {
            let _ = writeln!(s, "    {l}");
        }
    }
    let _ = writeln!(s, "  step-size self-check: {}", step_check_line(summary));
    for cs in &summary.controllers {
        let hs = cs
            .metrics
            .iter()
            .find(|m| &m.metric == h)
            .and_then(|m| m.summary.as_ref());
        let stats = match hs {
            Some(x) => format!(
                "{h} p50 {}, p95 {}, max {}",
                mval_u(h, x.p50),
                mval_u(h, x.p95),
                mval_u(h, x.max)
            ),
            None => format!("{h}: no statistics (no plant survived)"),
        };
        let _ = writeln!(
            s,
            "  {} [{}]: {stats}; diverged {}/{}",
            cs.name,
            cs.kind,
            cs.diverged,
            cs.samples * cs.replicates
        );
        let shares: Vec<String> = cs
            .noise
            .iter()
            .filter_map(|n| Some(format!("{} {}", n.metric, super::noise::share_text(n)?)))
            .collect();
        if !shares.is_empty() {
            let _ = writeln!(s, "    noise share of variance: {}", shares.join(", "));
        }
        for sp in &cs.specs {
            let p = match &sp.probability {
                Some(p) => format!("P(fail) = {}", pct_interval(p)),
                None => "P(fail) = n/a".into(),
            };
            let _ = writeln!(
                s,
                "    {}: {p} ({}/{} failed{}{})",
                sp.label,
                sp.failures,
                sp.runs,
                if summary.statistics.saltelli() {
                    ", Saltelli rows A and B"
                } else {
                    ""
                },
                match &sp.plants {
                    Some(pl) => format!(
                        "; plants: {} never, {} sometimes, {} always",
                        pl.never, pl.sometimes, pl.always
                    ),
                    None => String::new(),
                }
            );
        }
    }
    for r in &summary.subset {
        let e = &r.estimate;
        use crate::report::format::prob;
        let _ = writeln!(
            s,
            "  {} · {}: subset simulation P(fail) = {}{}, CoV {}, {} runs{}",
            r.controller,
            r.spec,
            prob(e.probability),
            e.interval.map_or(String::new(), |[lo, hi]| format!(
                " [{}, {}]",
                prob(lo),
                prob(hi)
            )),
            e.cov.map_or("n/a".into(), |c| format!("{c:.2}")),
            crate::report::format::count(e.runs as u64),
            if e.reached {
                ""
            } else {
                " (the level cap stopped it: a lower bound at best)"
            }
        );
    }
    for w in trust_warnings(study, summary) {
        let _ = writeln!(s, "  warning: {w}");
    }
    s
}
