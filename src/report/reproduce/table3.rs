//! The paper's Table 3 beside ours, and the section on the differences from the paper.

use super::{diverged_note, h2, num, ratio, sig, table};
use crate::mc::reproduce::Run;
use crate::model::Gravity;
use crate::render::doc::Block;
use crate::sim::Metrics;
use crate::study::Study;
use serde_json::{json, Value};

/// The paper's Table 3, `[axis x, y][position, velocity][max, mean, RMS]`, as printed
/// (position in mm; velocity printed as "mm", read as mm/s).
pub const PAPER_TABLE3: [[[f64; 3]; 2]; 2] = [
    [[0.0889, 0.0036, 0.0116], [0.8656, 0.0312, 0.1146]],
    [[0.0889, 0.0036, 0.0116], [3.9522, 0.1370, 0.5227]],
];

/// Ours, in mm and mm/s, laid out as [`PAPER_TABLE3`].
pub fn table3_ours(m: &Metrics) -> [[[f64; 3]; 2]; 2] {
    let s = |a: usize, vel: bool| {
        let st = if vel { m.task[a].vel } else { m.task[a].pos };
        [st.max * 1e3, st.mean * 1e3, st.rms * 1e3]
    };
    [[s(0, false), s(0, true)], [s(1, false), s(1, true)]]
}

/// A Table 3 laid out as [`PAPER_TABLE3`], as `summary.json` records it.
pub fn table3_json(t: &[[[f64; 3]; 2]; 2]) -> Value {
    let stat = |v: [f64; 3]| json!({"max": v[0], "mean": v[1], "rms": v[2]});
    json!({
        "x": {"pos_mm": stat(t[0][0]), "vel_mm_per_s": stat(t[0][1])},
        "y": {"pos_mm": stat(t[1][0]), "vel_mm_per_s": stat(t[1][1])},
    })
}

/// The section "Table 3": the paper's values and ours, cell by cell.
pub(super) fn table3_section(d: &mut Vec<Block>, af: Option<&Run>) {
    h2(
        d,
        "Table 3: task-space errors of afsmc, paper vs ours",
        "table3",
    );
    if let Some(af) = af {
        let ours = table3_ours(&af.metrics);
        d.push(Block::P(format!(
            "Position errors in mm, velocity errors in mm/s (the paper prints \"mm\" for both). \
             Max, mean of |·| and RMS over the run at every step; ours is the continuous-mode run{}.",
            if af.metrics.diverged {
                format!(" (**{}**)", diverged_note(&af.metrics))
            } else {
                String::new()
            }
        )));
        let mut rows = Vec::new();
        for (a, an) in ["x", "y"].iter().enumerate() {
            for (k, (kn, unit)) in [("position", "mm"), ("velocity", "mm/s")]
                .iter()
                .enumerate()
            {
                for (j, st) in ["max", "mean", "RMS"].iter().enumerate() {
                    let pv = PAPER_TABLE3[a][k][j];
                    let ov = ours[a][k][j];
                    rows.push(vec![
                        an.to_string(),
                        format!("{kn} [{unit}]"),
                        st.to_string(),
                        num(pv),
                        sig(ov, 3),
                        sig(ratio(ov, pv), 3),
                    ]);
                }
            }
        }
        d.push(table(
            &["axis", "error", "stat", "paper", "ours", "ours / paper"],
            rows,
        ));
        d.push(Block::P(format!(
            "The paper's x and y **position** rows are identical to four digits (max 0.0889, \
             mean 0.0036, RMS 0.0116 on both axes), although the two axes follow different \
             paths (cos πt vs cos πt/2) under different disturbances: that is suspicious, most \
             likely one row copied into the other. Ours differ between axes: position max {} vs {} \
             mm, RMS {} vs {} mm (x vs y).",
            sig(ours[0][0][0], 3),
            sig(ours[1][0][0], 3),
            sig(ours[0][0][2], 3),
            sig(ours[1][0][2], 3)
        )));
    } else {
        d.push(Block::P("(no afsmc run)".into()));
    }
}

/// The section "Differences from the paper": the ratios of Table 3, and the likely reasons.
pub(super) fn differences_section(d: &mut Vec<Block>, study: &Study, af: Option<&Run>) {
    h2(d, "Differences from the paper", "differences");
    if let Some(af) = af {
        let ours = table3_ours(&af.metrics);
        let mut cells = Vec::new();
        for a in 0..2 {
            for k in 0..2 {
                for j in 0..3 {
                    cells.push(ratio(ours[a][k][j], PAPER_TABLE3[a][k][j]));
                }
            }
        }
        let fin: Vec<f64> = cells.iter().copied().filter(|x| x.is_finite()).collect();
        let lo = fin.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = fin.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pos: Vec<f64> = (0..2)
            .flat_map(|a| (0..3).map(move |j| (a, j)))
            .map(|(a, j)| ratio(ours[a][0][j], PAPER_TABLE3[a][0][j]))
            .collect();
        let vel: Vec<f64> = (0..2)
            .flat_map(|a| (0..3).map(move |j| (a, j)))
            .map(|(a, j)| ratio(ours[a][1][j], PAPER_TABLE3[a][1][j]))
            .collect();
        let gm = |v: &[f64]| {
            let f: Vec<f64> = v
                .iter()
                .copied()
                .filter(|x| x.is_finite() && *x > 0.0)
                .collect();
            if f.is_empty() {
                f64::NAN
            } else {
                (f.iter().map(|x| x.ln()).sum::<f64>() / f.len() as f64).exp()
            }
        };
        d.push(Block::P(format!(
            "Across the twelve cells of Table 3, ours / paper ranges from {} to {} (geometric mean \
             {} for the position cells, {} for the velocity cells). In particular: position max \
             {}× (x) and {}× (y), position RMS {}× and {}×, velocity max {}× and {}×, velocity RMS \
             {}× and {}×.",
            sig(lo, 3),
            sig(hi, 3),
            sig(gm(&pos), 3),
            sig(gm(&vel), 3),
            sig(pos[0], 3),
            sig(pos[3], 3),
            sig(pos[2], 3),
            sig(pos[5], 3),
            sig(vel[0], 3),
            sig(vel[3], 3),
            sig(vel[2], 3),
            sig(vel[5], 3)
        )));
        likely_reasons(d, study, af, &pos);
    }
}

/// The likely reasons for the differences, none of them tuned away (`pos`: ours / paper of
/// the position cells, x then y, max, mean, RMS).
fn likely_reasons(d: &mut Vec<Block>, study: &Study, af: &Run, pos: &[f64]) {
    let g = study.controllers[0].gains;
    let dt = study.sim.dt;
    let plant = study.nominal_plant();
    // (t, ‖x − x_d‖, |sin q2_ref|) at the largest error; (t, min |sin q2_ref|).
    let mut peak = (f64::NAN, 0.0f64, f64::NAN);
    let mut fold = (f64::NAN, f64::INFINITY);
    for p in &af.trace {
        let d = ((p.x[0] - p.x_ref[0]).powi(2) + (p.x[1] - p.x_ref[1]).powi(2)).sqrt();
        let s2 = p.q_ref[1].sin().abs();
        if d > peak.1 {
            peak = (p.t, d, s2);
        }
        if s2 < fold.1 {
            fold = (p.t, s2);
        }
    }
    d.push(Block::P("Likely reasons, none of them tuned away:".into()));
    d.push(Block::List(vec![
        format!(
            "**Simulation length, step and solver are unknown.** Means and RMS values depend on \
             the horizon (ours {} s) and maxima on what the solver resolves (ours fixed-step RK4 \
             at {} s; the textbook programs this setup resembles use variable-step ode45).",
            sig(study.sim.horizon, 3),
            sig(dt, 3)
        ),
        format!(
            "**The membership functions of Fig. 3 are lost**, so the fuzzy gain's slope near \
             s = 0 — which acts like extra feedback — is ours (θ₀ spread / σ ≈ {} N·m·s/rad at \
             start), not the paper's.",
            sig(g.fuzzy_slope(), 3)
        ),
        format!(
            "**Units.** The paper labels its path in mm; if its Table 3 carried the same mislabel \
             (values really in metres), ours / paper would be a further 1000× smaller \
             (position max {}× instead of {}×). The velocity columns are printed as mm; we read mm/s.",
            sig(pos[0] / 1000.0, 3),
            sig(pos[0], 3)
        ),
        format!(
            "**Gravity**: we use the physical gravity vector (`gravity = \"{}\"` in this study); \
             the printed G₁, G₂ are dimensionally inconsistent. The controller's model and the \
             plant use the same expression, so the model-based term cancels it either way; the \
             choice moves the torque more than the errors (not measured in this report).",
            match study.plant_gravity {
                Gravity::Physical => "physical",
                Gravity::PaperEq31 => "paper-eq31",
            }
        ),
        "**The C-matrix typo is fixed** (velocity factors restored, Christoffel form); the \
         printed C would give a different Ĉq̇_r and a different plant."
            .into(),
        format!(
            "**Initial condition**: the paper mentions \"a minor tracking error\" in the initial \
             stage; our plant starts on the reference (e(0) = ({}, {}) rad). Our largest \
             task-space error ({} mm) occurs at t = {} s, where the reference has |sin q₂| = {} \
             (the arm is most folded, |sin q₂| = {}, at t = {} s).",
            num(plant.e0[0]),
            num(plant.e0[1]),
            sig(peak.1 * 1e3, 3),
            sig(peak.0, 3),
            sig(peak.2, 3),
            sig(fold.1, 3),
            sig(fold.0, 3)
        ),
        "**The paper's identical x and y position rows** cannot both be right, so at most \
         one of our position rows can be compared with its counterpart."
            .into(),
    ]));
}
