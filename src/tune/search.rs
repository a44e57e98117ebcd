//! The search: candidates in the unit cube of the searched gains, their step-size check,
//! one batch per round (every candidate on the same plants), statistics, ranking,
//! refinement and the Pareto front.
//!
//! **Design.** Round 1 is a Latin hypercube of `candidates` points over the whole space
//! (log axes are uniform in the logarithm). Each later round is an *elite-box refinement*
//! (a box-constrained relative of the cross-entropy method): the top `keep` fraction of all
//! candidates evaluated so far (ranked as below) defines a box — their bounding box in unit
//! coordinates, padded by 10 % of the current box width on each side, never wider than the
//! current box — and a fresh Latin hypercube of `refine_candidates` points is drawn in it.
//! Every round runs on the same sampled plants (common random numbers), so differences
//! between candidates are differences of gains, not of plants. The ranking is over all
//! rounds together: feasible candidates (every constraint met) first, by objective; then
//! the infeasible ones by their total relative constraint violation.
//!
//! With `optimizer = "cmaes"` the rounds after the first are CMA-ES generations instead
//! ([`super::cmaes`]): the distribution starts at round 1's best candidate
//! ([`cmaes_start`]), each round is one generation of `refine_candidates` offspring clipped
//! into the unit cube, on the same plants, and the generation's [`rank_order`] (with the
//! boundary penalty of [`super::cmaes::penalized_order`]) drives the update. The final
//! ranking is over all rounds together, as above.

use super::spec::{Constraint, Criterion, Sensor, Space, Statistic, TuneStudy, RATE_DIM};
use crate::control::GainSpec;
use crate::model::{ArmParams, PlantSpec};
use crate::sim::stability::fast_mode;
use crate::sim::{Backend, Batch, ControllerSpec, Metrics, Mode};
use crate::study::Study;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::sync::Arc;

/// Per-plant values of one metric for one candidate; +∞ for a diverged plant.
pub type Column = Vec<f64>;

/// How a candidate fared on the search plants.
#[derive(Debug, Clone, Serialize)]
pub struct Eval {
    /// The objective statistic (lower is better; +∞ when diverged plants dominate it).
    pub objective: f64,
    /// The value of each constraint's statistic (for `no_diverged`: the diverged count).
    pub constraint_values: Vec<f64>,
    /// Whether each constraint is met.
    pub constraint_ok: Vec<bool>,
    pub feasible: bool,
    /// Sum of the relative violations `(value − max)/max` of the unmet constraints.
    pub violation: f64,
    pub diverged: usize,
    /// The Pareto coordinates: tracking (the objective metric), chattering (`tv`), effort
    /// (`tau.rms`), each reduced by the objective's statistic (p50 for a failure objective).
    pub tracking: f64,
    pub chattering: f64,
    pub effort: f64,
}

/// One candidate gain set.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub id: usize,
    /// 1-based round it was drawn in.
    pub round: usize,
    /// Value of every space dimension (fixed ones included), in `Space::dims` order.
    pub x: Vec<f64>,
    pub gains: GainSpec,
    /// The velocity-estimator settings it gives every plant (empty: the plants' own).
    pub sensor: Sensor,
    /// `dt · λ_fast` on the worst plant (the control period instead of `dt` in sampled mode).
    pub step_h: f64,
    /// Left out before running: `dt · λ_fast > STEP_LIMIT` (continuous mode).
    pub step_excluded: bool,
    pub eval: Option<Eval>,
    /// On the Pareto front of (tracking, chattering, effort).
    pub pareto: bool,
}

impl Candidate {
    pub fn feasible(&self) -> bool {
        self.eval.as_ref().is_some_and(|e| e.feasible)
    }
}

/// Type-7 quantile of values that may hold +∞ (an interpolation touching +∞ is +∞).
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::INFINITY;
    }
    let h = (n - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    let f = h - lo as f64;
    if f == 0.0 || lo == hi {
        return sorted[lo];
    }
    if sorted[hi].is_infinite() || sorted[lo].is_infinite() {
        return f64::INFINITY;
    }
    sorted[lo] + f * (sorted[hi] - sorted[lo])
}

/// A statistic over per-plant values (+∞ = diverged).
pub fn statistic(values: &[f64], stat: Statistic, threshold: Option<f64>) -> f64 {
    let n = values.len();
    if n == 0 {
        return f64::INFINITY;
    }
    match stat {
        Statistic::Failure => {
            let t = threshold.unwrap_or(f64::INFINITY);
            values.iter().filter(|&&v| v.is_nan() || v > t).count() as f64 / n as f64
        }
        Statistic::Mean => {
            if values.iter().any(|v| !v.is_finite()) {
                f64::INFINITY
            } else {
                values.iter().sum::<f64>() / n as f64
            }
        }
        _ => {
            let mut s: Vec<f64> = values
                .iter()
                .map(|&v| if v.is_nan() { f64::INFINITY } else { v })
                .collect();
            s.sort_by(f64::total_cmp);
            quantile(
                &s,
                match stat {
                    Statistic::P50 => 0.5,
                    Statistic::P95 => 0.95,
                    _ => 1.0,
                },
            )
        }
    }
}

/// The per-plant column of `metric` (+∞ for diverged plants or a missing value).
pub fn column(records: &[Metrics], metric: &str) -> Column {
    records
        .iter()
        .map(|m| {
            if m.diverged {
                f64::INFINITY
            } else {
                m.get(metric)
                    .filter(|v| v.is_finite())
                    .unwrap_or(f64::INFINITY)
            }
        })
        .collect()
}

fn crit(records: &[Metrics], c: &Criterion) -> f64 {
    statistic(&column(records, &c.metric), c.statistic, c.threshold)
}

/// Evaluate one candidate's records against the objective and constraints.
pub fn evaluate(study: &TuneStudy, records: &[Metrics]) -> Eval {
    let t = &study.tune;
    let diverged = records.iter().filter(|m| m.diverged).count();
    let objective = crit(records, &t.objective);
    let mut constraint_values = vec![];
    let mut constraint_ok = vec![];
    let mut violation = 0.0;
    for c in &t.constraints {
        let (v, ok, rel) = match c {
            Constraint::NoDiverged => (diverged as f64, diverged == 0, diverged as f64),
            Constraint::Max { criterion, max } => {
                let v = crit(records, criterion);
                let ok = v <= *max;
                let rel = if ok {
                    0.0
                } else if v.is_finite() {
                    (v - max) / max.max(1e-12)
                } else {
                    1e12
                };
                (v, ok, rel)
            }
        };
        constraint_values.push(v);
        constraint_ok.push(ok);
        violation += rel;
    }
    let pstat = match t.objective.statistic {
        Statistic::Failure => Statistic::P50,
        s => s,
    };
    let pc = |m: &str| statistic(&column(records, m), pstat, None);
    Eval {
        objective,
        feasible: constraint_ok.iter().all(|&b| b),
        constraint_values,
        constraint_ok,
        violation,
        diverged,
        tracking: pc(&t.objective.metric),
        chattering: pc("tv"),
        effort: pc("tau.rms"),
    }
}

/// Ranking order: evaluated before excluded; feasible first by objective; infeasible by
/// violation, then objective; ties by id.
pub fn rank_order(cands: &[Candidate]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..cands.len()).collect();
    idx.sort_by(|&a, &b| {
        let (ca, cb) = (&cands[a], &cands[b]);
        match (&ca.eval, &cb.eval) {
            (None, None) => ca.id.cmp(&cb.id),
            (None, Some(_)) => std::cmp::Ordering::Greater,
            (Some(_), None) => std::cmp::Ordering::Less,
            (Some(ea), Some(eb)) => eb
                .feasible
                .cmp(&ea.feasible)
                .then_with(|| {
                    if ea.feasible {
                        std::cmp::Ordering::Equal
                    } else {
                        ea.violation.total_cmp(&eb.violation)
                    }
                })
                .then(ea.objective.total_cmp(&eb.objective))
                .then(ca.id.cmp(&cb.id)),
        }
    });
    idx
}

/// Mark the non-dominated candidates of (tracking, chattering, effort), all minimised,
/// among the evaluated candidates whose three values are finite.
pub fn mark_pareto(cands: &mut [Candidate]) {
    let pts: Vec<Option<[f64; 3]>> = cands
        .iter()
        .map(|c| {
            c.eval.as_ref().and_then(|e| {
                let p = [e.tracking, e.chattering, e.effort];
                p.iter().all(|v| v.is_finite()).then_some(p)
            })
        })
        .collect();
    for i in 0..cands.len() {
        cands[i].pareto = match pts[i] {
            None => false,
            Some(p) => !pts.iter().enumerate().any(|(j, q)| {
                j != i
                    && q.is_some_and(|q| {
                        q.iter().zip(&p).all(|(a, b)| a <= b)
                            && q.iter().zip(&p).any(|(a, b)| a < b)
                    })
            }),
        };
    }
}

/// A Latin hypercube of `n` points in the box `[lo, hi]` (per dimension), deterministic
/// from `seed`.
pub fn lhs_box(n: usize, lo: &[f64], hi: &[f64], seed: u64) -> Vec<Vec<f64>> {
    let d = lo.len();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut pts = vec![vec![0.0; d]; n];
    for j in 0..d {
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let k = rng.random_range(0..=i);
            perm.swap(i, k);
        }
        for (i, p) in pts.iter_mut().enumerate() {
            let u = (perm[i] as f64 + rng.random::<f64>()) / n as f64;
            p[j] = lo[j] + u.min(1.0) * (hi[j] - lo[j]);
        }
    }
    pts
}

/// A seed for round `round`'s design, derived from the study seed (SplitMix64 finaliser).
pub fn design_seed(seed: u64, round: usize) -> u64 {
    let mut z = seed ^ 0x7475_6e65_0000_0000 ^ (round as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The unit coordinates of the searched dimensions of the point `x` (every dimension's
/// value, in `Space::dims` order), clamped into `[0, 1]`.
pub fn unit_point(space: &Space, x: &[f64]) -> Vec<f64> {
    space
        .searched()
        .iter()
        .map(|&d| space.dims[d].axis.unit(x[d]).clamp(0.0, 1.0))
        .collect()
}

/// Where CMA-ES starts: the unit point of the best candidate so far by [`rank_order`] (round
/// 1's Latin hypercube), or the centre of the cube when none could be run.
pub fn cmaes_start(space: &Space, cands: &[Candidate]) -> Vec<f64> {
    match rank_order(cands).first().map(|&i| &cands[i]) {
        Some(c) if c.eval.is_some() => unit_point(space, &c.x),
        _ => vec![0.5; space.searched().len()],
    }
}

/// The per-dimension bounding box `(lo, hi)` of unit points (all of one dimension count).
pub fn bounding_box(pts: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let d = pts.first().map_or(0, Vec::len);
    let lo = (0..d)
        .map(|k| pts.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min))
        .collect();
    let hi = (0..d)
        .map(|k| pts.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max))
        .collect();
    (lo, hi)
}

/// The next round's box in unit coordinates of the searched dimensions.
pub fn refine_box(
    space: &Space,
    elite: &[&Candidate],
    lo: &[f64],
    hi: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let mut nlo = lo.to_vec();
    let mut nhi = hi.to_vec();
    if elite.is_empty() {
        return (nlo, nhi);
    }
    let units: Vec<Vec<f64>> = elite.iter().map(|c| unit_point(space, &c.x)).collect();
    for k in 0..lo.len() {
        let us: Vec<f64> = units.iter().map(|u| u[k]).collect();
        let emin = us.iter().copied().fold(f64::INFINITY, f64::min);
        let emax = us.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let width = hi[k] - lo[k];
        let pad = 0.1 * width;
        let mut a = (emin - pad).max(0.0);
        let mut b = (emax + pad).min(1.0);
        if b - a > width {
            let c = 0.5 * (emin + emax);
            a = (c - 0.5 * width).max(0.0);
            b = (a + width).min(1.0);
            a = b - width;
        }
        let min_w = 1e-3;
        if b - a < min_w {
            let c = 0.5 * (a + b);
            a = (c - 0.5 * min_w).max(0.0);
            b = (a + min_w).min(1.0);
        }
        nlo[k] = a;
        nhi[k] = b;
    }
    (nlo, nhi)
}

/// Candidates from unit points of the searched dimensions.
pub fn make_candidates(
    study: &TuneStudy,
    unit_pts: &[Vec<f64>],
    round: usize,
    first_id: usize,
    worst_arm: &ArmParams,
) -> Vec<Candidate> {
    let space = &study.tune.space;
    let searched = space.searched();
    let base = study.study.controllers[0].gains;
    unit_pts
        .iter()
        .enumerate()
        .map(|(i, u)| {
            let mut x: Vec<f64> = space.dims.iter().map(|d| d.axis.at(0.0)).collect();
            for (k, &d) in searched.iter().enumerate() {
                x[d] = space.dims[d].axis.at(u[k]);
            }
            let gains = space.gains(&base, &x);
            let sensor = space.sensor(&x);
            let (step_h, step_excluded) = step_bound(&study.study, &gains, &sensor, worst_arm);
            Candidate {
                id: first_id + i,
                round,
                sensor,
                x,
                gains,
                step_h,
                step_excluded: step_excluded || gains.validate("candidate").is_err(),
                eval: None,
                pareto: false,
            }
        })
        .collect()
}

/// The largest `dt · λ_fast` a candidate may have to be run and ranked. Not the stability
/// bound `stability::STABLE` (2): the shipped study tuned with that limit picked a winner at
/// dt·λ = 1.92 whose chattering metric moved by 3.3·10⁻³ at dt/2 (`afsmc check-step`), so the
/// search was partly ranking integration error. Not `ACCURATE` (1) either: the paper's own
/// gains reach dt·λ ≈ 1.15 on the stiffest ±20 % plants at the paper's step. RK4's error
/// grows like (dt·λ)⁴: at 1.5 it is about a third of the 1.92 case.
pub const STEP_LIMIT: f64 = 1.5;

/// The step bound that applies to a study's candidates: `(what, limit)`. Continuous mode
/// (the law in every RK4 stage): `dt·λ_fast ≤` [`STEP_LIMIT`]. Sampled mode (the torque
/// held over a control period `T_c`): the digital loop's own bound `T_c·λ_fast ≤`
/// [`STABLE`](crate::sim::stability::STABLE), above which the sampled loop is likely
/// unstable; the plant's RK4 step then integrates a held torque and has no law-dependent
/// bound.
pub fn step_rule(study: &Study) -> (&'static str, f64) {
    match study.sim.mode {
        Mode::Continuous => ("dt·λ_fast", STEP_LIMIT),
        Mode::Sampled { .. } => ("T_c·λ_fast", crate::sim::stability::STABLE),
    }
}

/// `h · λ_fast` for these gains on `arm` and whether it excludes the candidate, by the
/// study's [`step_rule`]: `h = dt` in continuous mode, the control period in sampled mode
/// (the candidate's own when `sensor` carries a `control_rate`).
pub fn step_bound(
    study: &Study,
    gains: &GainSpec,
    sensor: &Sensor,
    arm: &ArmParams,
) -> (f64, bool) {
    let study = at_rate(study, sensor);
    let fm = fast_mode(study.controllers[0].kind, gains, arm);
    let h = match study.sim.mode {
        Mode::Continuous => study.sim.dt,
        Mode::Sampled { every } => every as f64 * study.sim.dt,
    } * fm.rate;
    let (_, limit) = step_rule(&study);
    (h, h.is_nan() || h > limit)
}

/// The control rate, Hz, that `sensor` sets (a searched `control_rate`), if any.
pub fn rate_of(sensor: &Sensor) -> Option<f64> {
    sensor.iter().find(|s| s.0 == RATE_DIM).map(|s| s.1)
}

/// `study` with the control rate of `sensor`, if it sets one (a divisor of the plant rate,
/// checked when the space was parsed), else `study` itself.
pub fn at_rate<'a>(study: &'a Study, sensor: &Sensor) -> std::borrow::Cow<'a, Study> {
    match rate_of(sensor) {
        None => std::borrow::Cow::Borrowed(study),
        Some(rate) => {
            let every = (1.0 / (rate * study.sim.dt)).round().max(1.0) as u32;
            let mut s = study.clone();
            s.sim.mode = Mode::Sampled { every };
            s.sim.control_rate = Some(rate);
            std::borrow::Cow::Owned(s)
        }
    }
}

/// The arm with the smallest `λ_min(M)` among the plants and the controller's model.
pub fn worst_arm(study: &Study, plants: &[PlantSpec]) -> ArmParams {
    let mut best = study.model;
    let mut lmin = best.min_mass_eigenvalue();
    for p in plants {
        let l = p.arm.min_mass_eigenvalue();
        if l < lmin {
            lmin = l;
            best = p.arm;
        }
    }
    best
}

/// The batch that runs every gain set of `gains` on every plant: entry `c·P + p` is plant
/// `p` under gains `c` (the plant repeated per candidate, one controller per entry).
pub fn grid_batch(
    study: &Study,
    gains: &[GainSpec],
    sensors: &[Sensor],
    plants: &[PlantSpec],
    reference: Arc<crate::model::kinematics::Reference>,
) -> Batch {
    let mut all_plants = Vec::with_capacity(gains.len() * plants.len());
    let mut controllers = Vec::with_capacity(gains.len() * plants.len());
    for g in gains {
        for p in plants {
            all_plants.push(*p);
            controllers.push(ControllerSpec {
                gains: *g,
                model: study.model,
            });
        }
    }
    let mut b = study.batch(&study.controllers[0], all_plants, reference);
    b.controllers = controllers;
    // The candidates' estimator settings last: they replace the plants' and the base
    // controller's.
    for (c, s) in sensors.iter().enumerate().take(gains.len()) {
        for p in &mut b.plants[c * plants.len()..(c + 1) * plants.len()] {
            // The control rate is the batch's, not a plant setting ([`run_grid`]).
            for &(name, v) in s.iter().filter(|x| x.0 != RATE_DIM) {
                p.digital.set(name, v);
            }
            if s.iter().any(|x| x.0 == "velocity") {
                p.digital.clear_unread();
            }
        }
    }
    b
}

/// Run the batch of `gains × plants` and split the records per gain set (`sensors[c]`, when
/// given, replaces the plants' velocity-estimator settings under gain set `c`, and its
/// `control_rate` the study's). Gain sets of one control rate share a batch; the records come
/// back in the order of `gains` whatever the grouping.
pub fn run_grid(
    study: &Study,
    backend: &dyn Backend,
    gains: &[GainSpec],
    sensors: &[Sensor],
    plants: &[PlantSpec],
    reference: Arc<crate::model::kinematics::Reference>,
    progress: &(dyn Fn(u64) + Sync),
) -> anyhow::Result<Vec<Vec<Metrics>>> {
    if gains.is_empty() {
        return Ok(vec![]);
    }
    // The groups of one control rate, in order of first appearance.
    let rate = |c: usize| sensors.get(c).and_then(rate_of).map(f64::to_bits);
    let mut groups: Vec<(Option<u64>, Vec<usize>)> = vec![];
    for c in 0..gains.len() {
        match groups.iter_mut().find(|g| g.0 == rate(c)) {
            Some(g) => g.1.push(c),
            None => groups.push((rate(c), vec![c])),
        }
    }
    let p = plants.len();
    let mut out: Vec<Vec<Metrics>> = vec![vec![]; gains.len()];
    let mut done = 0u64;
    for (_, members) in &groups {
        let g: Vec<GainSpec> = members.iter().map(|&c| gains[c]).collect();
        let sn: Vec<Sensor> = members
            .iter()
            .map(|&c| sensors.get(c).cloned().unwrap_or_default())
            .collect();
        let st = at_rate(study, &sn[0]);
        let batch = grid_batch(&st, &g, &sn, plants, reference.clone());
        let base = done;
        let recs = backend.run(&batch, &|d| progress(base + d))?;
        anyhow::ensure!(
            recs.len() == batch.plants.len(),
            "backend {} returned {} records for {} runs",
            backend.name(),
            recs.len(),
            batch.plants.len()
        );
        done += batch.plant_steps();
        let mut it = recs.into_iter();
        for &c in members {
            out[c] = it.by_ref().take(p).collect();
        }
    }
    Ok(out)
}
