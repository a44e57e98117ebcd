//! The runs of `afsmc reproduce` (the paper's section 4 on the study's nominal plant).
//!
//! From the study's first controller (its gains and model) [`five_controllers`] builds five
//! controllers that differ only in kind and fixed gain K: `afsmc`, `smc-fuzzy`, `smc-fixed`
//! with K = 2, 15, 100. [`run_five`] runs each on the nominal plant in f64, in continuous
//! mode (the paper's ODE reading, traced for the figures) and as a digital controller
//! sampled at a given rate (for the chattering table); [`digital_runs`] runs the "As built"
//! section: two of them with `studies/digital.toml`'s actuators and sensors. The document
//! made of these runs is [`crate::report::reproduce`]; the command that writes it is
//! [`crate::run::reproduce`].

use crate::control::{ControllerKind, GainSpec};
use crate::sim::{run_single, Metrics, Mode, TracePoint};
use crate::study::{NamedController, Study};
use anyhow::{anyhow, bail};
use rayon::prelude::*;
use std::sync::Arc;

/// The fixed switching gains the paper shows (Figures 5 and 6), N·m.
pub const PAPER_K: [f64; 3] = [2.0, 15.0, 100.0];

/// How a run applies the controller: the paper's ODE reading or a digital controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunMode {
    Continuous,
    Sampled,
}

impl RunMode {
    pub fn name(self) -> &'static str {
        match self {
            RunMode::Continuous => "continuous",
            RunMode::Sampled => "sampled",
        }
    }
}

/// One run of section 4: a controller in a mode, its metrics and its trace.
pub struct Run {
    pub ctrl: NamedController,
    pub mode: RunMode,
    pub metrics: Metrics,
    pub trace: Vec<TracePoint>,
}

/// The five controllers of section 4, from the study's first controller: same Λ, A, fuzzy
/// sets, adaptation and robust parameters; only the kind and K differ.
pub fn five_controllers(study: &Study) -> anyhow::Result<Vec<NamedController>> {
    let base = study
        .controllers
        .first()
        .ok_or_else(|| anyhow!("the study has no controller"))?;
    let g = base.gains;
    let mk = |name: String, kind: ControllerKind, k: Option<f64>| {
        let mut gains: GainSpec = g;
        if let Some(k) = k {
            gains.k = [k, k];
        }
        NamedController {
            name,
            kind,
            gains,
            sensor: vec![],
        }
    };
    let mut v = vec![
        mk("afsmc".into(), ControllerKind::Afsmc, None),
        mk("smc-fuzzy".into(), ControllerKind::SmcFuzzy, None),
    ];
    for k in PAPER_K {
        v.push(mk(
            format!("smc-fixed K={k}"),
            ControllerKind::SmcFixed,
            Some(k),
        ));
    }
    Ok(v)
}

/// The study as a continuous-mode study.
pub fn continuous_study(study: &Study) -> Study {
    let mut s = study.clone();
    s.sim.mode = Mode::Continuous;
    s.sim.control_rate = None;
    s
}

/// The study as a digital controller at `rate` Hz; the rate must divide `1/dt`.
pub fn sampled_study(study: &Study, rate: f64) -> anyhow::Result<(Study, u32)> {
    let dt = study.sim.dt;
    if !(rate.is_finite() && rate > 0.0) {
        bail!("--control-rate: must be a finite rate in Hz > 0 (got {rate})");
    }
    let every = 1.0 / (rate * dt);
    let n = every.round();
    if n < 1.0 || (every - n).abs() > 1e-6 * n {
        let plant = 1.0 / dt;
        let ok: Vec<String> = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0]
            .iter()
            .map(|m| format!("{}", plant / m))
            .collect();
        bail!(
            "--control-rate {rate} Hz must divide the plant rate 1/dt = {plant} Hz \
             (the control period must be a whole number of plant steps; e.g. {} Hz)",
            ok.join(", ")
        );
    }
    let mut s = study.clone();
    s.sim.mode = Mode::Sampled { every: n as u32 };
    s.sim.control_rate = Some(rate);
    Ok((s, n as u32))
}

/// Every controller of `ctrls` on the nominal plant, continuous (`cont_study`) and then
/// sampled (`samp_study`, a control update every `every` plant steps), in parallel; the
/// runs in that order.
pub fn run_five(
    study: &Study,
    ctrls: &[NamedController],
    cont_study: &Study,
    samp_study: &Study,
    every: u32,
) -> anyhow::Result<Vec<Run>> {
    let reference = Arc::new(study.reference().map_err(|e| anyhow!("reference: {e}"))?);
    let plant = study.nominal_plant();
    let trace_every = study.trace_every;

    let jobs: Vec<(NamedController, RunMode)> = [RunMode::Continuous, RunMode::Sampled]
        .iter()
        .flat_map(|m| ctrls.iter().map(move |c| (c.clone(), *m)))
        .collect();
    jobs.into_par_iter()
        .map(|(ctrl, mode)| -> anyhow::Result<Run> {
            let st = match mode {
                RunMode::Continuous => cont_study,
                RunMode::Sampled => samp_study,
            };
            let batch = st.batch(&ctrl, vec![plant], reference.clone());
            batch.check().map_err(|e| anyhow!("{}: {e}", ctrl.name))?;
            // The digital controller is traced at every control update: sampling its held
            // torque every `trace_every` steps would alias a ±K alternation of period two
            // control periods into a constant offset.
            let te = match mode {
                RunMode::Continuous => trace_every,
                RunMode::Sampled => every as u64,
            };
            let (metrics, trace) = run_single::<f64>(&batch, 0, Some(te));
            Ok(Run {
                ctrl,
                mode,
                metrics,
                trace,
            })
        })
        .collect::<anyhow::Result<_>>()
}

// ------------------------------------------------------------------------- as built

/// The digital setting of the section "As built": `studies/digital.toml`'s actuators and
/// sensors, put on this study's nominal plant.
const DIGITAL_STUDY: &str = include_str!("../../studies/digital.toml");

/// The control rates of the "As built" section, Hz: `studies/digital.toml`'s and
/// `studies/digital-1khz.toml`'s.
pub const DIGITAL_RATES: [f64; 2] = [10_000.0, 1_000.0];

/// The two controllers of `studies/digital.toml`, from the five of section 4.
pub const DIGITAL_CONTROLLERS: [&str; 2] = ["afsmc", "smc-fixed K=15"];

/// One run of the "As built" section: a controller at a rate, ideal or as built.
pub struct DigitalRun {
    pub rate: f64,
    pub built: bool,
    pub ctrl: NamedController,
    pub metrics: Metrics,
    pub trace: Vec<TracePoint>,
}

/// The runs of the "As built" section, with the setting they ran in.
pub struct DigitalRuns {
    /// `studies/digital.toml`, parsed.
    pub setting: Study,
    pub runs: Vec<DigitalRun>,
    /// The rates of [`DIGITAL_RATES`] not run, with why (the rate does not divide `1/dt`).
    pub skipped: Vec<(f64, anyhow::Error)>,
}

/// The controllers of [`DIGITAL_CONTROLLERS`] among `ctrls`, in that order.
pub fn digital_controllers(ctrls: &[NamedController]) -> Vec<&NamedController> {
    DIGITAL_CONTROLLERS
        .iter()
        .filter_map(|n| ctrls.iter().find(|c| c.name == *n))
        .collect()
}

/// Run the "As built" section: `afsmc` and `smc-fixed K=15` on the nominal plant at each of
/// [`DIGITAL_RATES`], ideal sampled and with `studies/digital.toml`'s actuators and sensors
/// (the noise keyed by this study's seed, sample 0), traced at every control update.
pub fn digital_runs(study: &Study, ctrls: &[NamedController]) -> anyhow::Result<DigitalRuns> {
    let setting =
        Study::from_toml(DIGITAL_STUDY).map_err(|e| anyhow!("studies/digital.toml: {e}"))?;
    let ideal_plant = study.nominal_plant();
    let mut built_plant = ideal_plant;
    built_plant.digital = crate::model::digital::DigitalSpec {
        noise_key: ideal_plant.digital.noise_key,
        ..setting.nominal_plant().digital
    };
    let reference = Arc::new(study.reference().map_err(|e| anyhow!("reference: {e}"))?);
    let chosen = digital_controllers(ctrls);
    let mut jobs = Vec::new();
    let mut skipped = Vec::new();
    for rate in DIGITAL_RATES {
        match sampled_study(study, rate) {
            Ok((st, every)) => {
                for built in [false, true] {
                    for c in &chosen {
                        jobs.push((rate, every, built, (*c).clone(), st.clone()));
                    }
                }
            }
            Err(e) => skipped.push((rate, e)),
        }
    }
    let runs: Vec<DigitalRun> = jobs
        .into_par_iter()
        .map(
            |(rate, every, built, ctrl, st)| -> anyhow::Result<DigitalRun> {
                let plant = if built { built_plant } else { ideal_plant };
                let batch = st.batch(&ctrl, vec![plant], reference.clone());
                batch.check().map_err(|e| anyhow!("{}: {e}", ctrl.name))?;
                let (metrics, trace) = run_single::<f64>(&batch, 0, Some(every as u64));
                Ok(DigitalRun {
                    rate,
                    built,
                    ctrl,
                    metrics,
                    trace,
                })
            },
        )
        .collect::<anyhow::Result<_>>()?;
    Ok(DigitalRuns {
        setting,
        runs,
        skipped,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use crate::mc::step_check::{check_step, CheckRow, CHECK_METRICS};
    use crate::study::Study;

    const NOMINAL: &str = include_str!("../../studies/paper-nominal.toml");

    /// The section-4 study cut to a 1 s horizon (the reproduce tests share it).
    pub(crate) fn short_study() -> Study {
        let src = NOMINAL.replace("horizon = 10.0", "horizon = 1.0");
        assert_ne!(src, NOMINAL, "horizon line not found in paper-nominal.toml");
        Study::from_toml(&src).expect("short study parses")
    }

    #[test]
    fn check_step_nominal_is_converged_for_afsmc() {
        let study = short_study();
        let rows = check_step(&study, 1).unwrap();
        assert_eq!(rows.len(), CHECK_METRICS.len() * study.controllers.len());
        let af: Vec<&CheckRow> = rows.iter().filter(|r| r.controller == "afsmc").collect();
        assert_eq!(af.len(), CHECK_METRICS.len());
        for r in af {
            assert!(r.rel < 1e-3, "{r:?}");
            assert!(r.at_dt > 0.0 && r.at_half > 0.0, "{r:?}");
        }
    }

    #[test]
    fn check_step_reports_divergence_as_infinite() {
        // A step far too large for smc-fixed K = 100 is caught by the study's own check, so
        // force a divergence through a tiny divergence bound instead.
        let src = NOMINAL
            .replace("horizon = 10.0", "horizon = 0.2")
            .replace("divergence_error = 1.0", "divergence_error = 1e-9");
        let study = Study::from_toml(&src).unwrap();
        let rows = check_step(&study, 1).unwrap();
        assert!(
            rows.iter()
                .all(|r| r.rel.is_infinite() && r.metric.contains("DIVERGED")),
            "{rows:?}"
        );
    }
}
