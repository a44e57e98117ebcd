//! Which fuzzy sets fire: the firing strengths of the afsmc run and their section.

use super::figures::s_range;
use super::{h2, sig, table, SET_NAMES};
use crate::control::NSETS;
use crate::mc::reproduce::Run;
use crate::render::doc::Block;
use crate::sim::TracePoint;
use crate::study::Study;

/// The normalized firing strengths ξ_l(s_i) of a trace: mean and maximum per joint and set.
pub struct Firing {
    pub mean: [[f64; NSETS]; 2],
    pub max: [[f64; NSETS]; 2],
}

/// The firing strengths of the trace `tr`.
pub fn firing(tr: &[TracePoint]) -> Firing {
    let mut mean = [[0.0; NSETS]; 2];
    let mut max = [[0.0f64; NSETS]; 2];
    for p in tr {
        for i in 0..2 {
            for l in 0..NSETS {
                mean[i][l] += p.xi[i][l];
                max[i][l] = max[i][l].max(p.xi[i][l]);
            }
        }
    }
    let n = tr.len().max(1) as f64;
    for row in mean.iter_mut() {
        for x in row.iter_mut() {
            *x /= n;
        }
    }
    Firing { mean, max }
}

/// The section "Which fuzzy sets fire".
pub(super) fn firing_section(d: &mut Vec<Block>, study: &Study, af: Option<&Run>, fire: &Firing) {
    let g = study.controllers[0].gains;
    h2(d, "Which fuzzy sets fire (afsmc, continuous run)", "firing");
    if let Some(af) = af {
        let sr = s_range(&af.trace);
        d.push(Block::P(format!(
            "Mean and maximum of the normalized firing strength ξ_l(s_i) over the {} trace points; \
             s₁ ∈ [{}, {}] rad/s and s₂ ∈ [{}, {}] rad/s were visited (σ = {}).",
            af.trace.len(),
            sig(sr[0].0, 3),
            sig(sr[0].1, 3),
            sig(sr[1].0, 3),
            sig(sr[1].1, 3),
            sig(g.sigma, 3)
        )));
        let rows = SET_NAMES
            .iter()
            .enumerate()
            .map(|(l, set)| {
                vec![
                    set.to_string(),
                    sig(g.centres[l], 3),
                    sig(fire.mean[0][l], 3),
                    sig(fire.mean[1][l], 3),
                    sig(fire.max[0][l], 3),
                    sig(fire.max[1][l], 3),
                    sig(af.metrics.theta[0][l], 4),
                    sig(af.metrics.theta[1][l], 4),
                ]
            })
            .collect();
        d.push(table(
            &[
                "set",
                "centre α",
                "mean ξ joint 1",
                "mean ξ joint 2",
                "max ξ joint 1",
                "max ξ joint 2",
                "final θ joint 1 [N·m]",
                "final θ joint 2 [N·m]",
            ],
            rows,
        ));
        let active: Vec<String> = (0..2)
            .map(|i| {
                let sets: Vec<&str> = (0..NSETS)
                    .filter(|&l| fire.mean[i][l] >= 0.01)
                    .map(|l| SET_NAMES[l])
                    .collect();
                format!("joint {}: {}", i + 1, sets.join(", "))
            })
            .collect();
        let zo_share = fire.mean[0][2].min(fire.mean[1][2]);
        d.push(Block::P(format!(
            "Sets with a mean firing strength of at least 1 %: {}. {}Final robust estimate μ̂ = {}.",
            active.join("; "),
            if zo_share > 0.9 {
                format!(
                    "ZO carries at least {} % of the weight on both joints: the fuzzy gain is \
                     nearly k_i ≈ θ_ZO,i, an integral action η∫s_i dt. ",
                    sig(zo_share * 100.0, 3)
                )
            } else {
                String::new()
            },
            sig(af.metrics.mu, 4)
        )));
    }
}
