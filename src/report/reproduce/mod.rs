//! The document of `afsmc reproduce`: the paper's simulation section (section 4, Figures
//! 3–14, Table 3) re-run on the study's nominal plant, as a report a control engineer can
//! check.
//!
//! The runs are [`crate::mc::reproduce`]'s: five controllers that differ only in kind and
//! fixed gain K (`afsmc`, `smc-fuzzy`, `smc-fixed` with K = 2, 15, 100), each on the nominal
//! plant in continuous mode (the paper's ODE reading, traced for the figures) and as a
//! digital controller sampled at a given rate, plus the "As built" runs. Here they become
//! blocks of one document ([`crate::render::doc`]) by section: what was run (`setup`),
//! Table 3 and the differences from the paper ([`table3`]), tracking, chattering
//! ([`chattering`]), the fuzzy sets ([`fuzzy`]), the figures ([`mod@figures`], as plans) and the
//! "As built" section ([`digital`]); and the `summary.json` document and console summary
//! ([`summary`]). [`crate::run::reproduce`] renders and writes them.
//!
//! Nothing here is tuned toward the paper: every number in the report comes from the runs,
//! and the paper's Table 3 is only printed beside ours.

pub mod chattering;
pub mod digital;
pub mod figures;
pub mod fuzzy;
mod setup;
pub mod summary;
pub mod table3;

#[cfg(test)]
mod tests;

pub use chattering::{chattering_verdict, Verdict};
pub use digital::{digital_section, DigitalSection, DIGITAL_FIGURE_STEM};
pub use figures::figures;
pub use fuzzy::{firing, Firing};
pub use summary::{console_summary, summary_json};
pub use table3::PAPER_TABLE3;

use crate::control::{ControllerKind, NSETS};
use crate::mc::reproduce::{Run, RunMode, DIGITAL_RATES};
use crate::render::doc::{kv_table, Block};
use crate::results::provenance::Provenance;
use crate::sim::stability::StepCheck;
use crate::sim::Metrics;
use crate::study::{NamedController, Study};

/// Schema tag of `summary.json`.
pub const SCHEMA: &str = "afsmc.reproduce/1";

/// The figure stems written under `figures/`, in paper order.
pub const FIGURE_STEMS: [&str; 10] = [
    "fig03_membership",
    "fig04_adaptive_gain",
    "fig05_06_control_fixed",
    "fig07_08_control_adaptive",
    "fig09_position",
    "fig10_position_error",
    "fig11_velocity",
    "fig12_velocity_error",
    "fig13_task_path",
    "fig14_pose",
];

const SET_NAMES: [&str; NSETS] = ["NM", "NS", "ZO", "PS", "PM"];

/// The captions of [`FIGURE_STEMS`], in the same order.
const FIGURE_CAPTIONS: [&str; 10] = [
    "Fig. 3 — fuzzy memberships μ_l(s), normalized ξ_l(s), and the range of s visited",
    "Fig. 4 — switching term k_i(t), robust estimate μ̂(t), consequents θ_ZO, θ_PS (afsmc)",
    "Figs. 5–6 — control input of links 1 and 2, smc-fixed K = 2, 15, 100",
    "Figs. 7–8 — control input of links 1 and 2, afsmc and smc-fuzzy",
    "Fig. 9 — joint position tracking (afsmc)",
    "Fig. 10 — joint position error, mrad (afsmc)",
    "Fig. 11 — joint velocity tracking (afsmc)",
    "Fig. 12 — joint velocity error, mrad/s (afsmc)",
    "Fig. 13 — end-effector path vs reference, and ‖x − x_d‖ in mm (afsmc)",
    "Fig. 14 — arm poses over one period of the path (afsmc)",
];

/// The figures of the report with their captions: [`FIGURE_STEMS`], then the "As built"
/// section's [`DIGITAL_FIGURE_STEM`].
pub fn figure_captions() -> Vec<(&'static str, String)> {
    let digital_caption = format!(
        "Applied torque at {} Hz, ideal sampled vs as built",
        num(DIGITAL_RATES[0])
    );
    FIGURE_STEMS
        .iter()
        .zip(FIGURE_CAPTIONS)
        .map(|(stem, caption)| (*stem, caption.to_string()))
        .chain([(DIGITAL_FIGURE_STEM, digital_caption)])
        .collect()
}

/// The step-size warning of the study for a controller, if any.
fn step_check_note(study: &Study, c: &NamedController) -> Option<String> {
    match study.step_check(c, &study.model) {
        StepCheck::Ok => None,
        StepCheck::Warn(m) | StepCheck::Error(m) => Some(m),
    }
}

// ------------------------------------------------------------------------- formatting

/// `x` with about `n` significant digits; scientific notation for very small or large.
fn sig(x: f64, n: usize) -> String {
    if x.is_nan() {
        return "n/a".into();
    }
    if x.is_infinite() {
        return if x > 0.0 {
            "∞".into()
        } else {
            "−∞".into()
        };
    }
    if x == 0.0 {
        return "0".into();
    }
    let n = n.max(1);
    let e = x.abs().log10().floor() as i32;
    if !(-3..6).contains(&e) {
        format!("{:.*e}", n - 1, x)
    } else {
        let dec = (n as i32 - 1 - e).max(0) as usize;
        format!("{x:.dec$}")
    }
}

/// An input value as given (shortest round-trip form).
fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x}")
    }
}

fn ratio(ours: f64, paper: f64) -> f64 {
    if paper == 0.0 {
        f64::NAN
    } else {
        ours / paper
    }
}

fn diverged_note(m: &Metrics) -> String {
    match (m.diverged, m.diverged_at) {
        (true, Some(t)) => format!("diverged at t = {} s", sig(t, 4)),
        (true, None) => "diverged".into(),
        _ => "no".into(),
    }
}

/// A table block from a header and rows of cells.
fn table(head: &[&str], rows: Vec<Vec<String>>) -> Block {
    Block::Table {
        head: head.iter().map(|h| h.to_string()).collect(),
        rows,
    }
}

/// A level-2 heading with its anchor.
fn h2(d: &mut Vec<Block>, text: &str, id: &str) {
    d.push(Block::H(2, text.into(), id.into()));
}

/// The report's document (sections 1–4: what was run, Table 3, tracking, chattering, the
/// fuzzy sets, the differences and the figures), rendered to report.md and report.html;
/// the "As built" section ([`digital_section`]) and [`provenance_section`] follow it.
#[allow(clippy::too_many_arguments)]
pub fn report_doc(
    study: &Study,
    cont_study: &Study,
    samp_study: &Study,
    rate: f64,
    every: u32,
    runs: &[Run],
    fire: &Firing,
    verdicts: &[(RunMode, Verdict)],
) -> Vec<Block> {
    let mut d: Vec<Block> = Vec::new();
    let cont: Vec<&Run> = runs
        .iter()
        .filter(|r| r.mode == RunMode::Continuous)
        .collect();
    let samp: Vec<&Run> = runs.iter().filter(|r| r.mode == RunMode::Sampled).collect();
    let af = cont
        .iter()
        .find(|r| r.ctrl.kind == ControllerKind::Afsmc)
        .copied();
    title(&mut d, study);
    setup::what_was_run(
        &mut d, study, cont_study, samp_study, rate, every, &cont, &samp,
    );
    table3::table3_section(&mut d, af);
    tracking_section(&mut d, &cont);
    chattering::chattering_section(&mut d, study, rate, &cont, &samp, verdicts);
    fuzzy::firing_section(&mut d, study, af, fire);
    table3::differences_section(&mut d, study, af);
    figures_section(&mut d, study);
    d
}

/// The title and the opening paragraph.
fn title(d: &mut Vec<Block>, study: &Study) {
    d.push(Block::H(
        1,
        "Reproduction of the paper's simulation (section 4)".into(),
        "top".into(),
    ));
    d.push(Block::P(format!(
        "Study **{}** — {}. Paper: *Adaptive Fuzzy Sliding Mode and Robust Tracking Control for \
         Manipulators with Uncertain Dynamics*, section 4, Figures 3–14 and Table 3. Every number \
         below comes from the runs of this report; the paper's values are printed beside ours, \
         never used to tune anything.",
        study.name, study.description
    )));
}

/// The section "Tracking": the errors and torques of the five controllers, continuous mode.
fn tracking_section(d: &mut Vec<Block>, cont: &[&Run]) {
    h2(
        d,
        "Tracking, all five controllers (continuous mode)",
        "tracking",
    );
    let rows = cont
        .iter()
        .map(|r| {
            let m = &r.metrics;
            let v = |n: &str| m.get(n).unwrap_or(f64::NAN);
            vec![
                r.ctrl.name.clone(),
                sig(v("task.pos.max") * 1e3, 3),
                sig(v("task.pos.rms") * 1e3, 3),
                sig(v("task.vel.rms") * 1e3, 3),
                sig(v("joint1.pos.max") * 1e3, 3),
                sig(v("joint2.pos.max") * 1e3, 3),
                sig(v("joint1.pos.rms") * 1e3, 3),
                sig(v("joint2.pos.rms") * 1e3, 3),
                sig(v("tau.rms"), 3),
                sig(v("tau.max"), 3),
                diverged_note(m),
            ]
        })
        .collect();
    d.push(table(
        &[
            "controller",
            "task pos max [mm]",
            "task pos RMS [mm]",
            "task vel RMS [mm/s]",
            "e₁ max [mrad]",
            "e₂ max [mrad]",
            "e₁ RMS [mrad]",
            "e₂ RMS [mrad]",
            "τ RMS [N·m]",
            "max |τ| [N·m]",
            "diverged",
        ],
        rows,
    ));
    d.push(Block::P(
        "τ RMS is over both joints (√((τ₁,RMS² + τ₂,RMS²)/2)); max |τ| over both joints and the run."
            .into(),
    ));
}

/// The section "Figures": how the torque figures sample, the figures, the files.
fn figures_section(d: &mut Vec<Block>, study: &Study) {
    h2(d, "Figures", "figures");
    d.push(Block::P(format!(
        "The torque figures show the continuous mode's applied (RK4-weighted) torque at one sample \
         per {} steps and the digital controller's held torque at every control update, so \
         chattering appears as a band; the TV table above is computed at every step.",
        study.trace_every
    )));
    for stem in FIGURE_STEMS {
        d.push(Block::Fig(stem.into()));
    }
    d.push(Block::P(format!(
        "Files: `summary.json` (every metric, schema `{SCHEMA}`), `study.resolved.toml` (the \
         study with every default filled in), `figures/` (each figure as png and svg)."
    )));
}

/// The section "Provenance": which afsmc ran, when and where.
pub fn provenance_section(d: &mut Vec<Block>, provenance: &Provenance) {
    h2(d, "Provenance", "provenance");
    d.push(kv_table(provenance.rows()));
}
