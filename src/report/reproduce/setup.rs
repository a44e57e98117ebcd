//! The section "What was run": the settings of the runs, the defaults the paper leaves
//! open, and the step-size warnings of the runs.

use super::{h2, num, sig, step_check_note, table};
use crate::control::NSETS;
use crate::mc::reproduce::{Run, PAPER_K};
use crate::model::Gravity;
use crate::render::doc::Block;
use crate::study::Study;

/// The section "What was run".
#[allow(clippy::too_many_arguments)]
pub(super) fn what_was_run(
    d: &mut Vec<Block>,
    study: &Study,
    cont_study: &Study,
    samp_study: &Study,
    rate: f64,
    every: u32,
    cont: &[&Run],
    samp: &[&Run],
) {
    h2(d, "What was run", "run");
    d.push(settings_table(study, rate, every));
    open_defaults(d, study);
    step_warnings(d, cont_study, samp_study, cont, samp);
}

/// The table of settings: horizon, step, solver, the two modes, plant, disturbance, initial
/// error, reference, gains and controllers.
fn settings_table(study: &Study, rate: f64, every: u32) -> Block {
    let g = study.controllers[0].gains;
    let dt = study.sim.dt;
    let plant = study.nominal_plant();
    let f2 = |x: [f64; 2]| format!("diag({}, {})", num(x[0]), num(x[1]));
    let f5 = |x: [f64; NSETS]| {
        format!(
            "[{}]",
            x.iter().map(|v| num(*v)).collect::<Vec<_>>().join(", ")
        )
    };
    let p = &study.path;
    let kv = |k: &str, v: String| vec![k.to_string(), v];
    table(
        &["setting", "value"],
        vec![
            kv(
                "horizon",
                format!("{} s ({} steps)", num(study.sim.horizon), study.sim.steps),
            ),
            kv("step dt", format!("{} s (fixed step)", num(dt))),
            kv(
                "solver",
                "classical RK4, f64, on the deviation state (e, ė) from the reference".into(),
            ),
            kv(
                "continuous mode",
                format!(
                    "the law evaluated in every RK4 stage (the paper's ODE); applied torque = RK4-weighted (τ₁+2τ₂+2τ₃+τ₄)/6 per step; traced every {} steps ({} s) for the figures",
                    study.trace_every,
                    sig(study.trace_every as f64 * dt, 3)
                ),
            ),
            kv(
                "sampled mode",
                format!(
                    "digital controller at {} Hz (every {} plant steps), zero-order hold, adaptive states updated at that rate (forward Euler); metrics only",
                    num(rate),
                    every
                ),
            ),
            kv(
                "plant",
                format!(
                    "nominal: m = ({}, {}) kg, l = ({}, {}) m, s = ({}, {}) m, I = ({}, {}) kg·m², g = {} m/s², payload {} kg, viscous ({}, {}), Coulomb ({}, {}), gravity = {}",
                    num(plant.arm.m1), num(plant.arm.m2), num(plant.arm.l1), num(plant.arm.l2),
                    num(plant.arm.s1), num(plant.arm.s2), num(plant.arm.i1), num(plant.arm.i2),
                    num(plant.arm.g), num(plant.arm.payload), num(plant.viscous[0]), num(plant.viscous[1]),
                    num(plant.coulomb[0]), num(plant.coulomb[1]),
                    match plant.arm.gravity { Gravity::Physical => "physical", Gravity::PaperEq31 => "paper-eq31 (printed)" }
                ),
            ),
            kv(
                "disturbance",
                format!(
                    "d_i = {}·sin(2π({}·t + {})), {}·sin(2π({}·t + {})) N·m (paper: sin πt, sin 2πt)",
                    num(plant.dist_amp[0]), num(plant.dist_freq[0]), num(plant.dist_phase[0]),
                    num(plant.dist_amp[1]), num(plant.dist_freq[1]), num(plant.dist_phase[1])
                ),
            ),
            kv(
                "initial error",
                format!(
                    "e(0) = ({}, {}) rad, ė(0) = 0",
                    num(plant.e0[0]),
                    num(plant.e0[1])
                ),
            ),
            kv(
                "reference",
                format!(
                    "x_d = {} + {}·cos({}·t + {}), y_d = {} + {}·cos({}·t + {}) (metres)",
                    num(p.cx),
                    num(p.ax),
                    num(p.wx),
                    num(p.phx),
                    num(p.cy),
                    num(p.ay),
                    num(p.wy),
                    num(p.phy)
                ),
            ),
            kv(
                "gains (paper)",
                format!(
                    "Λ = {}, A = {}, γ = {}, ε = {}",
                    f2(g.lambda),
                    f2(g.a),
                    num(g.gamma),
                    num(g.eps)
                ),
            ),
            kv(
                "gains (project defaults)",
                format!(
                    "centres α = {}, σ = {}, θ(0) = {} / {}, η = {}, μ̂(0) = {}",
                    f5(g.centres),
                    num(g.sigma),
                    f5(g.theta0[0]),
                    f5(g.theta0[1]),
                    num(g.eta),
                    num(g.mu0)
                ),
            ),
            kv(
                "controllers",
                format!(
                    "afsmc (eq. 30), smc-fuzzy (eq. 25), smc-fixed (eq. 12) with K = {} N·m; all share the gains above",
                    PAPER_K.map(num).join(", ")
                ),
            ),
        ],
    )
}

/// The defaults the paper leaves open, and why ours.
fn open_defaults(d: &mut Vec<Block>, study: &Study) {
    let dt = study.sim.dt;
    d.push(Block::P(
        "Defaults the paper leaves open, and why ours:".into(),
    ));
    d.push(Block::List(vec![
        format!(
            "**Simulation length, step and solver** are not stated. The horizon is {} s; \
             dt = {} s fixed-step RK4 keeps dt·λ_fast below the stability bound with these gains \
             (the step-size self-check `check_step` measures the effect of halving it).",
            sig(study.sim.horizon, 3),
            sig(dt, 3)
        ),
        "**Membership functions (Fig. 3)** did not survive extraction: centres, σ, θ(0), η and \
         μ̂(0) are the project's documented defaults (study file), not the paper's."
            .into(),
        "**Units of the path**: the paper labels x_d, y_d in mm; with 0.25 m links the path can \
         only be in metres."
            .into(),
        "**Printed typos fixed** (README.md, Model): e = q − q_d, the C matrix with its velocity factors \
         (Christoffel form), physical gravity unless `gravity = \"paper-eq31\"`, μ̂̇ = +γρ‖s‖."
            .into(),
    ]));
}

/// The step-size warnings of the runs, if any.
fn step_warnings(
    d: &mut Vec<Block>,
    cont_study: &Study,
    samp_study: &Study,
    cont: &[&Run],
    samp: &[&Run],
) {
    let mut notes = Vec::new();
    for c in cont {
        if let Some(n) = step_check_note(cont_study, &c.ctrl) {
            notes.push(format!("continuous, {}: {n}", c.ctrl.name));
        }
    }
    for c in samp {
        if let Some(n) = step_check_note(samp_study, &c.ctrl) {
            notes.push(format!("sampled, {}: {n}", c.ctrl.name));
        }
    }
    if !notes.is_empty() {
        d.push(Block::P("Step-size warnings for these runs:".into()));
        d.push(Block::List(notes));
    }
}
