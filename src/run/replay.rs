//! The replays of a run's picked plants: the median plant and every controller's picks (the
//! headline's worst cases, each spec's worst plant, the first diverged plants) rerun on the
//! CPU with traces, in the batch's own arithmetic, so that a trace is the run that was
//! counted, and checked against an f64 replay metric by metric (a diverged replay located).
//! They feed summary.json's `worst_replay` and the report's worst-case tables and figures.

use crate::mc::{key_metrics, RunData};
use crate::real::Portable;
use crate::results::replay::{
    trace_step, CaseReplay, ControllerReplay, MetricCheck, ROUND_OFF_SENSITIVE,
};
use crate::results::summary::StudySummary;
use crate::sim::cpu::Precision;
use crate::sim::{run_single, run_traced, Batch, Metrics, TracePoint, TraceSampling, Traced};
use crate::study::Study;
use anyhow::Context;
use rayon::prelude::*;
use std::sync::Arc;

fn finite_opt(x: Option<f64>) -> Option<f64> {
    x.filter(|v| v.is_finite())
}

/// The CPU precision a run's batch used, and whether the replay in it is the batch's own
/// arithmetic: a `cpu-*` backend is its own twin; a GPU (or a merge of several backends)
/// replays in scalar f32, which differs from the GPU's rounding by ulps.
pub fn replay_precision(backend: &str) -> (Precision, bool) {
    [
        Precision::F64,
        Precision::F32,
        Precision::F32x8,
        Precision::F32x16,
    ]
    .into_iter()
    .find(|p| backend.strip_prefix("cpu-") == Some(&p.to_string()))
    .map_or((Precision::F32, false), |p| (p, true))
}

/// Plant `i` of `batch` alone in precision `p` (SIMD: every lane the same plant, lane 0
/// read), traced by `sampling`.
pub fn run_in(
    p: Precision,
    batch: &Batch,
    i: usize,
    sampling: Option<TraceSampling>,
    zoom: Option<std::ops::Range<u64>>,
) -> Traced {
    match p {
        Precision::F64 => run_traced::<f64>(batch, i, sampling, zoom),
        Precision::F32 => run_traced::<f32>(batch, i, sampling, zoom),
        Precision::F32x8 => run_traced::<Portable<8>>(batch, i, sampling, zoom),
        Precision::F32x16 => run_traced::<Portable<16>>(batch, i, sampling, zoom),
    }
}

/// Run `replicate` of sample `sample` of the study's design (of `study.samples` samples, or
/// the Saltelli design of a `[sensitivity]` study) alone under controller `ci`, in precision
/// `p` (a batch's own precision replays it bit for bit), with every `every`-th step traced.
/// With `row` (a full row of the sample matrix, as `mc::simulate` takes), that plant
/// instead, as sample `sample` (its noise and tone phases): `simulate`'s row `sample`.
/// A diverged run's trace ends before its first non-finite point.
pub fn trace_sample(
    study: &Study,
    sample: usize,
    row: Option<Vec<f64>>,
    replicate: usize,
    ci: usize,
    p: Precision,
    every: u64,
) -> Result<Traced, String> {
    let n = match &study.sensitivity {
        Some(sp) => sp.design_size(&study.dists),
        None => study.samples,
    };
    if row.is_none() && sample >= n {
        return Err(format!(
            "sample: {sample} is not a sample of this study (0 to {})",
            n - 1
        ));
    }
    let reps = study.replicates.max(1);
    if replicate >= reps {
        return Err(format!(
            "replicate: {replicate} is not a replicate of this study (0 to {})",
            reps - 1
        ));
    }
    let Some(c) = study.controllers.get(ci) else {
        return Err(format!(
            "controller: the study has {} controllers",
            study.controllers.len()
        ));
    };
    if every == 0 {
        return Err("every: must be ≥ 1".into());
    }
    let row = match row {
        Some(r) if r.len() == crate::study::PARAMS.len() => r,
        Some(r) => {
            return Err(format!(
                "params: {} values for {} parameters",
                r.len(),
                crate::study::PARAMS.len()
            ))
        }
        None => crate::mc::rows_in(study, n, sample..sample + 1).remove(0),
    };
    let plant = study.run_plants(sample, &row)[replicate];
    plant.validate(&format!("sample {sample}"))?;
    let reference = Arc::new(study.reference().map_err(|e| e.to_string())?);
    let batch = study.batch(c, vec![plant], reference);
    let mut t = run_in(p, &batch, 0, Some(TraceSampling::Every(every)), None);
    t.trace.truncate(finite_prefix(&t.trace));
    Ok(t)
}

/// Where plant `i` of `batch` diverges in precision `p`.
fn divergence_in(p: Precision, batch: &Batch, i: usize) -> Option<crate::sim::diverge::Divergence> {
    use crate::sim::diverge::divergence;
    match p {
        Precision::F64 => divergence::<f64>(batch, i),
        Precision::F32 => divergence::<f32>(batch, i),
        Precision::F32x8 => divergence::<Portable<8>>(batch, i),
        Precision::F32x16 => divergence::<Portable<16>>(batch, i),
    }
}

/// `|a − b| / max(|a|, |b|)` (0 when both are 0), finite or `None`.
fn rel(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (finite_opt(a), finite_opt(b)) {
        (Some(a), Some(b)) => {
            let d = (a - b).abs();
            finite_opt(Some(if d == 0.0 {
                0.0
            } else {
                d / a.abs().max(b.abs())
            }))
        }
        _ => None,
    }
}

fn value(m: &Metrics, name: &str) -> Option<f64> {
    if m.diverged {
        None
    } else {
        finite_opt(m.get(name))
    }
}

/// Replay the median plant and the summary's picks of every controller
/// ([`ControllerSummary::replay`](crate::results::summary::ControllerSummary::replay): the
/// headline's worst cases, each spec's worst plant, the first diverged plants) on the CPU in
/// the batch's arithmetic ([`replay_precision`]), with traces, and each pick once more
/// in f64 as a check of every metric (in parallel over the cases). A replay that diverges is
/// located ([`crate::sim::diverge::divergence`], one more run up to the divergence) and its
/// trace ends before its first non-finite point.
pub fn replay_worst(
    study: &Study,
    run: &dyn RunData,
    summary: &StudySummary,
) -> anyhow::Result<Vec<ControllerReplay>> {
    let reference = Arc::new(
        study
            .reference()
            .context("building the reference for the replay")?,
    );
    let every = trace_step(study);
    let (arith, exact) = replay_precision(run.backend());
    let mut checked = key_metrics(&study.headline);
    for s in &study.specs {
        if !checked.contains(&s.metric) {
            checked.push(s.metric.clone());
        }
    }
    // (controller, run or None for the median plant, labels)
    type Job<'a> = (usize, Option<usize>, &'a [String]);
    let mut jobs: Vec<Job> = Vec::new();
    for (ci, cs) in summary.controllers.iter().enumerate() {
        jobs.push((ci, None, &[]));
        for p in &cs.replay {
            jobs.push((
                ci,
                Some(p.sample * run.replicates() + p.replicate),
                &p.labels,
            ));
        }
    }
    let nominal = study.nominal_plant();
    let results: Vec<CaseReplay> = jobs
        .par_iter()
        .map(|&(ci, k, labels)| {
            let plant = match k {
                Some(k) => run.plant(study, k),
                None => nominal,
            };
            let batch = study.batch(&study.controllers[ci], vec![plant], reference.clone());
            let Traced {
                metrics: m,
                mut trace,
                zoom,
            } = run_in(
                arith,
                &batch,
                0,
                Some(TraceSampling::Peaks(every)),
                Some(zoom_window(study)),
            );
            trace.truncate(finite_prefix(&trace));
            let divergence = if m.diverged {
                divergence_in(arith, &batch, 0)
            } else {
                None
            };
            // The batch's values of the pick (`None`: the median plant, no batch record).
            let record = k.map(|k| (ci, k));
            // The f64 check of a pick (an f64 replay is its own check).
            let check = match (record, arith) {
                (None, _) => None,
                (Some(_), Precision::F64) => Some(m.clone()),
                (Some(_), _) => Some(run_single::<f64>(&batch, 0, None).0),
            };
            let batch_of =
                |name: &str| record.and_then(|(ci, k)| finite_opt(run.value(ci, k, name)));
            let checks: Vec<MetricCheck> = match (&check, record) {
                (Some(c), Some(_)) => checked
                    .iter()
                    .map(|name| MetricCheck {
                        metric: name.clone(),
                        batch: batch_of(name),
                        replay: value(&m, name),
                        f64: value(c, name),
                        replay_rel: rel(value(&m, name), batch_of(name)),
                        f64_rel: rel(value(c, name), batch_of(name)),
                    })
                    .collect(),
                _ => Vec::new(),
            };
            let f64_worst = check.as_ref().and_then(|c| {
                crate::sim::metrics::METRIC_NAMES
                    .iter()
                    .filter_map(|name| {
                        Some((name.to_string(), rel(value(c, name), batch_of(name))?))
                    })
                    .max_by(|a, b| a.1.total_cmp(&b.1))
            });
            let round_off_sensitive = checks
                .iter()
                .any(|c| c.f64_rel.is_some_and(|r| r > ROUND_OFF_SENSITIVE));
            let headline = study.headline.as_str();
            CaseReplay {
                sample: k.map(|k| run.sample_of(k)),
                replicate: k.map_or(0, |k| run.replicate_of(k)),
                arithmetic: arith.to_string(),
                exact,
                batch_value: batch_of(headline),
                replay_value: value(&m, headline),
                rel_diff: rel(value(&m, headline), batch_of(headline)),
                f64_value: check.as_ref().and_then(|c| value(c, headline)),
                f64_rel_diff: check
                    .as_ref()
                    .and_then(|c| rel(value(c, headline), batch_of(headline))),
                checks,
                f64_worst,
                round_off_sensitive,
                diverged: m.diverged,
                diverged_at: finite_opt(m.diverged_at),
                trace,
                switching: m.switching,
                zoom,
                labels: labels.to_vec(),
                divergence,
            }
        })
        .collect();
    let mut out: Vec<ControllerReplay> = Vec::new();
    for ((ci, k, _), r) in jobs.iter().zip(results) {
        if k.is_none() {
            out.push(ControllerReplay {
                controller: study.controllers[*ci].name.clone(),
                median_plant: r,
                worst: Vec::new(),
            });
        } else {
            out.last_mut().expect("median plant first").worst.push(r);
        }
    }
    Ok(out)
}

/// The steps of a replay's zoom window: 10 ms (at least 20 steps) from the middle of the
/// horizon, starting on a control tick, so the figure shows the torque tick by tick where a
/// law switches.
pub fn zoom_window(study: &Study) -> std::ops::Range<u64> {
    let steps = study.sim.steps;
    let every = u64::from(study.sim.mode.code().max(1));
    let len = ((0.01 / study.sim.dt).round() as u64).max(20).min(steps);
    let start = ((steps / 2) / every * every).min(steps - len);
    start + 1..start + len + 1
}

/// The length of the leading part of `trace` in which every value is finite.
fn finite_prefix(trace: &[TracePoint]) -> usize {
    let finite = |p: &TracePoint| {
        let pairs = [
            p.q, p.q_ref, p.qd, p.qd_ref, p.e, p.ed, p.tau, p.s, p.k, p.tau_r,
        ];
        let sets = p.xi.iter().chain(&p.theta).flatten();
        [p.t, p.mu, p.x[0], p.x[1], p.x_ref[0], p.x_ref[1]]
            .iter()
            .chain(pairs.iter().flatten())
            .chain(sets)
            .all(|v| v.is_finite())
    };
    trace.iter().position(|p| !finite(p)).unwrap_or(trace.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::study::tests::{run, TWO};

    #[test]
    fn a_trace_is_cut_before_its_first_non_finite_point() {
        let (study, run, summary) = run(TWO);
        let replays = replay_worst(&study, &run, &summary).unwrap();
        let tr = &replays[0].median_plant.trace;
        assert!(tr.len() > 10);
        assert_eq!(finite_prefix(tr), tr.len());
        let mut bad = tr.clone();
        bad[7].tau[1] = f64::INFINITY;
        bad[9].e[0] = f64::NAN;
        assert_eq!(finite_prefix(&bad), 7);
        bad[3].theta[1][4] = f64::NAN;
        assert_eq!(finite_prefix(&bad), 3);
    }

    // With a trace every 10 steps, smc-fixed K = 15's torque, which switches by ±15 N·m
    // every control tick, was drawn as one smooth curve: every 10th value of a period-2
    // alternation is always the same side of it.
    #[test]
    fn a_replay_trace_keeps_the_switching_band_a_regular_sample_aliases_away() {
        let src = r#"
name = "switching"
description = "fixed-gain SMC at 10 kHz, ideal sensing"
[sim]
horizon = 0.3
dt = 1e-4
mode = "sampled"
control_rate = 10000.0
[controller]
kind = "smc-fixed"
K = [15.0, 15.0]
[monte_carlo]
samples = 2
seed = 3
[report]
trace_every = 10
"#;
        let study = Study::from_toml(src).unwrap();
        let reference = Arc::new(study.reference().unwrap());
        let batch = study.batch(
            &study.controllers[0],
            vec![study.nominal_plant()],
            reference,
        );
        let (m_all, all) = run_single::<f64>(&batch, 0, Some(1));
        let r = run_traced::<f64>(&batch, 0, Some(TraceSampling::Every(10)), None);
        let (m_reg, reg) = (r.metrics, r.trace);
        let r = run_traced::<f64>(&batch, 0, Some(TraceSampling::Peaks(10)), None);
        let (m_pk, pk) = (r.metrics, r.trace);
        // The same run whatever is traced.
        assert_eq!(m_all, m_reg);
        assert_eq!(m_all, m_pk);
        // Every peak point is the full trace's point of that step, and each bin's lowest and
        // highest torque of each joint is among them.
        let at = |t: &TracePoint| (t.t / 1e-4).round() as usize;
        for p in &pk {
            let q = &all[at(p)];
            assert_eq!((p.t, p.tau, p.e, p.ed, p.mu), (q.t, q.tau, q.e, q.ed, q.mu));
        }
        for bin in 0..30 {
            let steps = 10 * bin + 1..=10 * bin + 10;
            let mine: Vec<&TracePoint> = pk.iter().filter(|p| steps.contains(&at(p))).collect();
            assert!(
                !mine.is_empty() && mine.len() <= 4,
                "bin {bin}: {}",
                mine.len()
            );
            for j in 0..2 {
                let full = |f: fn(f64, f64) -> f64, init: f64| {
                    all[steps.clone()].iter().map(|p| p.tau[j]).fold(init, f)
                };
                let ours =
                    |f: fn(f64, f64) -> f64, init: f64| mine.iter().map(|p| p.tau[j]).fold(init, f);
                assert_eq!(ours(f64::min, f64::INFINITY), full(f64::min, f64::INFINITY));
                assert_eq!(
                    ours(f64::max, f64::NEG_INFINITY),
                    full(f64::max, f64::NEG_INFINITY)
                );
            }
        }
        // After the start-up the law alternates: the regular sample's torque hardly moves
        // from one point to the next, the peak trace's spans the ±K band in every bin.
        let late = |t: &[TracePoint]| -> Vec<f64> {
            t.iter().filter(|p| p.t > 0.1).map(|p| p.tau[0]).collect()
        };
        let spread = |v: &[f64]| {
            v.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() / (v.len() - 1) as f64
        };
        let (r, p) = (spread(&late(&reg)), spread(&late(&pk)));
        eprintln!("mean |Δτ₁| between trace points: regular {r:.3}, peaks {p:.3} N·m");
        assert!(p > 10.0, "peak trace: {p}");
        assert!(p > 5.0 * r, "regular {r}, peaks {p}");
    }

    // smc-fixed K = 15 and K = 100 gave the same task.pos.max to four digits with 6× different
    // torque RMS, and the report said nothing: a period-2 switching cycle.
    #[test]
    fn a_period_two_cycle_is_counted_and_noted_in_the_report() {
        let src = r#"
name = "period-two"
description = "fixed-gain SMC against afsmc at 10 kHz, ideal sensing"
[sim]
horizon = 0.3
dt = 1e-4
mode = "sampled"
control_rate = 10000.0
[plant]
m2 = { pct = 20 }
[controller]
kind = "afsmc"
[[compare]]
name = "afsmc"
[[compare]]
name = "smc-fixed K=15"
kind = "smc-fixed"
K = [15.0, 15.0]
[monte_carlo]
samples = 4
seed = 3
[report]
worst = 1
"#;
        let (study, run, summary) = run(src);
        let replays = replay_worst(&study, &run, &summary).unwrap();
        // The count itself is checked against a brute-force one in tests/switching.rs.
        for r in &replays {
            assert_eq!(r.median_plant.switching.ticks, 3000, "{}", r.controller);
        }
        let fraction = |ci: usize| replays[ci].median_plant.switching.fraction(0);
        assert!(fraction(0) < 0.05, "afsmc: {}", fraction(0));
        assert!(fraction(1) > 0.99, "smc-fixed: {}", fraction(1));
        // The zoom: every step of 10 ms from mid-horizon, and a figure of it for the law that
        // switches only.
        assert_eq!(zoom_window(&study), 1501..1601);
        for r in &replays {
            let z = &r.median_plant.zoom;
            assert_eq!(z.len(), 100);
            assert!((z[0].t - 0.1501).abs() < 1e-12, "{}", z[0].t);
            assert!(z.windows(2).all(|w| (w[1].t - w[0].t - 1e-4).abs() < 1e-12));
        }
        let stems: Vec<String> =
            crate::report::study::figures::plan_figures(&study, &run, &summary, &replays)
                .into_iter()
                .map(|p| p.stem)
                .filter(|s| s.ends_with("-zoom"))
                .collect();
        assert_eq!(stems, ["c1-smc-fixed-k-15-zoom"]);
        let prov = crate::results::provenance::Provenance::collect("test");
        let doc = crate::report::study::build_doc(
            &study,
            &summary,
            &replays,
            &Default::default(),
            &study.resolved_toml(),
            &prov,
        );
        let md = crate::render::doc::render_md(&doc, &Default::default());
        let notes: Vec<&str> = md
            .lines()
            .filter(|l| l.contains("period-2 cycle"))
            .collect();
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(
            notes[0].contains("smc-fixed K=15 sits in a period-2 cycle"),
            "{}",
            notes[0]
        );
    }
}
