//! Subset simulation (Au & Beck 2001) for failure probabilities far below `1/N`.
//!
//! The failure event is `F = {y(u) > b}` for a response `y` of `d` independent standard
//! normals `u`. Subset simulation writes `P(F) = P(F₁) · Π P(F_{k+1} | F_k)` with nested
//! intermediate events `F_k = {y > b_k}`, `b_1 < b_2 < … < b`, each threshold the
//! `(1 − p0)`-quantile of the responses of the current level, so that every factor is
//! about `p0` and is estimated from `N` samples (`N` = samples per level).
//!
//! - **Level 0**: `N` independent draws, `u_i` a function of `(seed, i)`.
//! - **Level k ≥ 1**: the `N·p0` samples above `b_k` seed as many Markov chains, each run
//!   to `1/p0` states (the seed is the first state), with **adaptive conditional sampling**
//!   (Papaioannou, Betz, Zwirglmaier & Straub 2015, "MCMC algorithms for subset
//!   simulation", Algorithm 5): the candidate `ξ_j = ρ_j u_j + σ_j ε_j`, `ρ_j = √(1 − σ_j²)`,
//!   is a draw from the standard normal conditional on the state, so the chain keeps the
//!   standard normal as its stationary law without a component-wise accept step, and the
//!   candidate replaces the state exactly when it lies in `F_k`. Unlike the modified
//!   Metropolis algorithm (Au & Beck 2001), whose components are accepted one by one and
//!   stall in many dimensions, every component moves at every step. Every chain advances
//!   one step at a time, **all chains of the level in one batched call** of the limit-state
//!   function, so a level of `N` samples costs `1/p0 − 1` batched calls of `N·p0` points.
//! - **Proposal spread**: `σ_j = min(1, λ·ŝ_j)` with `ŝ_j` the sample standard deviation of
//!   component `j` over the level's seeds. Papaioannou et al. adapt `λ` after each group of
//!   `p_a·N·p0` chains run one after the other; here, where the chains run side by side,
//!   after every batched step: `λ ← λ·exp((â − 0.44)/√t)` with `â` the fraction of chains
//!   that moved in step `t` of the level, which drives the acceptance rate towards 0.44
//!   (their recommended target). `λ` starts at 0.6 and carries over from one level to the
//!   next.
//! - **Coefficient of variation** (Au & Beck 2001, eq. 27–29): level 0 has
//!   `δ₀² = (1 − p)/(N p)`; a chain level has `δ_k² = (1 − p)/(N p)·(1 + γ_k)` with
//!   `γ_k = 2 Σ_{τ=1}^{L−1} (1 − τ/L) ρ(τ)` and `ρ(τ)` the correlation at lag `τ` of the
//!   failure indicators along the chains (estimated from the chains themselves). The
//!   total is `δ² = Σ δ_k²` (levels treated as uncorrelated, as Au & Beck do).
//! - **Interval**: the estimate is treated as log-normal with that CoV:
//!   `P·exp(±1.96·s)`, `s² = ln(1 + δ²)` (a 95 % interval that stays positive).
//!
//! Random numbers come from `StdRng` keyed by `(seed, level, chain, step)` through the
//! keyed hash of [`crate::rng`], so the chains depend only on the seed and the responses,
//! never on how the limit-state function splits the batch or how many threads it uses.

use crate::rng::key;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use serde::Serialize;

/// Settings of one subset simulation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SubsetConfig {
    /// Conditional probability of each intermediate level, in `(0, 0.5]`.
    pub p0: f64,
    /// Samples per level `N` (`N·p0` must be a whole number ≥ 1 of chains).
    pub samples_per_level: usize,
    /// Most levels (level 0 included) before giving up.
    pub max_levels: usize,
    pub seed: u64,
}

/// Target acceptance rate of the proposal-spread adaptation.
pub const TARGET_ACCEPTANCE: f64 = 0.44;
/// Starting scale `λ` of the proposal spread.
pub const LAMBDA0: f64 = 0.6;

/// One level of a subset simulation.
#[derive(Debug, Clone, Serialize)]
pub struct Level {
    /// 0 for the direct Monte Carlo level.
    pub level: usize,
    /// Samples of this level (responses evaluated, seeds included).
    pub samples: usize,
    /// Limit-state evaluations this level cost (one per chain step: every conditional
    /// sample is a new point).
    pub runs: usize,
    /// The threshold this level's samples were conditioned on (`None` for level 0).
    pub conditioned_on: Option<f64>,
    /// The next threshold, computed from this level (`b` itself for the last level).
    pub threshold: f64,
    /// The fraction of this level's samples above `threshold`.
    pub probability: f64,
    /// Correlation factor `γ` of the chains (0 for level 0).
    pub gamma: f64,
    /// The level's coefficient of variation `δ_k` (`None` when `probability` is 0).
    pub cov: Option<f64>,
    /// Fraction of chain steps that moved (`None` for level 0).
    pub acceptance: Option<f64>,
    /// The spread scale `λ` at the end of the level (`None` for level 0).
    pub spread: Option<f64>,
}

/// The result of a subset simulation.
#[derive(Debug, Clone, Serialize)]
pub struct SubsetEstimate {
    /// The estimate of `P(y > b)`.
    pub probability: f64,
    /// Coefficient of variation `δ` of the estimate (`None` when the estimate is 0).
    pub cov: Option<f64>,
    /// 95 % log-normal interval `P·exp(±1.96·√ln(1 + δ²))` (`None` with `cov`).
    pub interval: Option<[f64; 2]>,
    /// Limit-state evaluations used in total.
    pub runs: usize,
    /// True when the final threshold `b` was reached within the level cap (otherwise the
    /// last level's fraction above `b` is used and may be 0).
    pub reached: bool,
    pub levels: Vec<Level>,
    /// The last level's samples that fail (`y > b`), in standard-normal space.
    #[serde(skip)]
    pub failing: Vec<Vec<f64>>,
    /// Their responses.
    #[serde(skip)]
    pub failing_y: Vec<f64>,
    /// The failing sample of largest prior density (smallest `|u|`): the design point
    /// found, and its response.
    #[serde(skip)]
    pub design_point: Option<(Vec<f64>, f64)>,
    /// The samples of every level in order (for reproducibility checks).
    #[serde(skip)]
    pub all_samples: Vec<Vec<Vec<f64>>>,
}

/// Why a subset simulation could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SubsetError<E> {
    #[error("{0}")]
    Config(String),
    #[error(transparent)]
    Eval(E),
}

impl SubsetConfig {
    /// Check the settings; one-line messages naming the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.p0 > 0.0 && self.p0 <= 0.5) {
            return Err(format!("p0: must be in (0, 0.5] (got {})", self.p0));
        }
        let chains = self.samples_per_level as f64 * self.p0;
        if chains < 1.0 || (chains - chains.round()).abs() > 1e-9 || self.samples_per_level < 10 {
            return Err(format!(
                "samples_per_level: must be ≥ 10 and make samples_per_level × p0 a whole number ≥ 1 of chains (got {} × {})",
                self.samples_per_level, self.p0
            ));
        }
        if !(2..=50).contains(&self.max_levels) {
            return Err(format!(
                "max_levels: must be in 2..=50 (got {})",
                self.max_levels
            ));
        }
        Ok(())
    }

    fn chains(&self) -> usize {
        (self.samples_per_level as f64 * self.p0).round() as usize
    }
}

const TAG_LEVEL0: u64 = 11;
const TAG_CHAIN: u64 = 12;

fn normals(rng: &mut StdRng, d: usize) -> Vec<f64> {
    (0..d).map(|_| rng.sample(StandardNormal)).collect()
}

/// Responses that are NaN count as failing everywhere (like a diverged plant).
fn clean(y: f64) -> f64 {
    if y.is_nan() {
        f64::INFINITY
    } else {
        y
    }
}

/// The correlation factor `γ` of Au & Beck (2001, eq. 29) for indicator chains.
pub fn chain_gamma(chains: &[Vec<bool>], p: f64) -> f64 {
    let r0 = p * (1.0 - p);
    if r0 <= 0.0 {
        return 0.0;
    }
    let len = chains.iter().map(|c| c.len()).max().unwrap_or(0);
    let mut gamma = 0.0;
    for tau in 1..len {
        let (mut sum, mut pairs) = (0.0, 0usize);
        for c in chains {
            for l in 0..c.len().saturating_sub(tau) {
                sum += (c[l] && c[l + tau]) as u8 as f64;
                pairs += 1;
            }
        }
        if pairs == 0 {
            break;
        }
        let rho = (sum / pairs as f64 - p * p) / r0;
        gamma += 2.0 * (1.0 - tau as f64 / len as f64) * rho;
    }
    gamma
}

/// The threshold between the `k`-th and `k+1`-th largest responses (`k ≥ 1`), and the
/// indices of the samples above it.
fn intermediate(y: &[f64], k: usize) -> (f64, Vec<usize>) {
    let mut s: Vec<f64> = y.to_vec();
    s.sort_by(|a, b| b.total_cmp(a));
    let hi = s[k - 1];
    let lo = s[k.min(s.len() - 1)];
    let b = if hi.is_infinite() || lo.is_infinite() {
        if lo.is_infinite() {
            lo
        } else {
            // Above every finite response: anything larger than lo fails.
            lo + lo.abs().max(1.0)
        }
    } else {
        lo + 0.5 * (hi - lo)
    };
    let idx = (0..y.len()).filter(|&i| y[i] > b).collect();
    (b, idx)
}

/// Estimate `P(y(u) > b)` for `u` standard normal in `dim` dimensions by subset
/// simulation. `eval` maps a batch of points to their responses (one batched call per
/// chain step); it must be a pure function of each point.
pub fn subset_simulation<E>(
    dim: usize,
    b: f64,
    cfg: &SubsetConfig,
    mut eval: impl FnMut(&[Vec<f64>]) -> Result<Vec<f64>, E>,
) -> Result<SubsetEstimate, SubsetError<E>> {
    cfg.validate().map_err(SubsetError::Config)?;
    if dim == 0 {
        return Err(SubsetError::Config(
            "no random input: subset simulation needs at least one distributed parameter".into(),
        ));
    }
    if b.is_nan() {
        return Err(SubsetError::Config("threshold is NaN".into()));
    }
    let n = cfg.samples_per_level;
    let nc = cfg.chains();
    let mut call = |u: &[Vec<f64>]| -> Result<Vec<f64>, SubsetError<E>> {
        let y = eval(u).map_err(SubsetError::Eval)?;
        if y.len() != u.len() {
            return Err(SubsetError::Config(format!(
                "limit state returned {} responses for {} points",
                y.len(),
                u.len()
            )));
        }
        Ok(y.into_iter().map(clean).collect())
    };

    // Level 0: direct Monte Carlo.
    let mut u = level_zero(cfg, dim);
    let mut y = call(&u)?;
    let mut level_runs = n;
    let mut chains_of_level: Vec<Vec<usize>> = Vec::new(); // sample indices per chain
    let mut acceptance: Option<f64> = None;
    let mut lambda = LAMBDA0;
    let mut spread: Option<f64> = None;
    let mut conditioned_on: Option<f64> = None;
    let mut acc = Accumulated {
        runs: n,
        levels: Vec::new(),
        all_samples: vec![u.clone()],
        product: 1.0,
        var: 0.0,
    };
    for level in 0.. {
        let (bk, seeds) = intermediate(&y, nc);
        let last = bk >= b || level + 1 >= cfg.max_levels || seeds.is_empty();
        let threshold = if last { b } else { bk };
        let (fail, p, gamma, cov) = level_probability(&y, threshold, n, level, &chains_of_level);
        acc.product *= p;
        if let Some(c) = cov {
            acc.var += c * c;
        }
        acc.levels.push(Level {
            level,
            samples: n,
            runs: level_runs,
            conditioned_on,
            threshold,
            probability: p,
            gamma,
            cov,
            acceptance,
            spread,
        });
        if last {
            return Ok(acc.estimate(n, &u, &y, &fail, bk >= b));
        }

        // Next level: the seeds (taking the first nc above bk, in index order) start chains.
        let seeds: Vec<usize> = seeds.into_iter().take(nc).collect();
        let next = run_chains(
            cfg,
            dim,
            level,
            (&u, &y),
            &seeds,
            bk,
            &mut lambda,
            &mut call,
        )?;
        level_runs = next.runs;
        acc.runs += level_runs;
        acceptance = Some(next.acceptance);
        spread = Some(lambda);
        conditioned_on = Some(bk);
        chains_of_level = next.chains;
        u = next.u;
        y = next.y;
        acc.all_samples.push(u.clone());
    }
    unreachable!("the level loop returns")
}

/// The `N` independent standard-normal points of level 0, point `i` keyed by
/// `(seed, i)`.
fn level_zero(cfg: &SubsetConfig, dim: usize) -> Vec<Vec<f64>> {
    (0..cfg.samples_per_level)
        .map(|i| {
            let mut rng = StdRng::seed_from_u64(key(&[TAG_LEVEL0, cfg.seed, i as u64]));
            normals(&mut rng, dim)
        })
        .collect()
}

/// A level's failure indicators above `threshold`, their fraction `p`, the chains'
/// correlation factor `γ` (0 for level 0) and the level's CoV (`None` when `p` is 0).
fn level_probability(
    y: &[f64],
    threshold: f64,
    n: usize,
    level: usize,
    chains_of_level: &[Vec<usize>],
) -> (Vec<bool>, f64, f64, Option<f64>) {
    let fail: Vec<bool> = y.iter().map(|&v| v > threshold).collect();
    let p = fail.iter().filter(|&&f| f).count() as f64 / n as f64;
    let gamma = if level == 0 {
        0.0
    } else {
        let ind: Vec<Vec<bool>> = chains_of_level
            .iter()
            .map(|c| c.iter().map(|&i| fail[i]).collect())
            .collect();
        chain_gamma(&ind, p)
    };
    let cov = (p > 0.0).then(|| ((1.0 - p) / (n as f64 * p) * (1.0 + gamma)).sqrt());
    (fail, p, gamma, cov)
}

/// What the levels so far add up to.
struct Accumulated {
    /// Limit-state evaluations.
    runs: usize,
    levels: Vec<Level>,
    all_samples: Vec<Vec<Vec<f64>>>,
    /// The product of the levels' probabilities.
    product: f64,
    /// The sum of the levels' squared CoVs.
    var: f64,
}

impl Accumulated {
    /// The estimate after the last level (its `n` samples `u`, responses `y`, failing
    /// `fail`).
    fn estimate(
        self,
        n: usize,
        u: &[Vec<f64>],
        y: &[f64],
        fail: &[bool],
        reached: bool,
    ) -> SubsetEstimate {
        let product = self.product;
        let failing: Vec<usize> = (0..n).filter(|&i| fail[i]).collect();
        let norm = |v: &Vec<f64>| v.iter().map(|x| x * x).sum::<f64>();
        let design = failing
            .iter()
            .copied()
            .min_by(|&a, &c| norm(&u[a]).total_cmp(&norm(&u[c])).then(a.cmp(&c)))
            .map(|i| (u[i].clone(), y[i]));
        let cov_total = (product > 0.0).then(|| self.var.sqrt());
        let interval = cov_total.map(|d| {
            let s = (1.0 + d * d).ln().sqrt();
            [product * (-1.96 * s).exp(), product * (1.96 * s).exp()]
        });
        SubsetEstimate {
            probability: product,
            cov: cov_total,
            interval,
            runs: self.runs,
            reached,
            levels: self.levels,
            failing_y: failing.iter().map(|&i| y[i]).collect(),
            failing: failing.iter().map(|&i| u[i].clone()).collect(),
            design_point: design,
            all_samples: self.all_samples,
        }
    }
}

/// The samples of a chain level.
struct ChainLevel {
    u: Vec<Vec<f64>>,
    y: Vec<f64>,
    /// Sample indices per chain.
    chains: Vec<Vec<usize>>,
    /// Limit-state evaluations of the level.
    runs: usize,
    /// Fraction of chain steps that moved.
    acceptance: f64,
}

/// One level's MCMC: a chain from each seed (indices into `u`), `N` states in all, every
/// chain one conditional-sampling step at a time in one batched call, conditioned on
/// `y > bk`; `lambda` adapts after each step.
#[allow(clippy::too_many_arguments)]
fn run_chains<E>(
    cfg: &SubsetConfig,
    dim: usize,
    level: usize,
    (u, y): (&[Vec<f64>], &[f64]),
    seeds: &[usize],
    bk: f64,
    lambda: &mut f64,
    call: &mut impl FnMut(&[Vec<f64>]) -> Result<Vec<f64>, SubsetError<E>>,
) -> Result<ChainLevel, SubsetError<E>> {
    let n = cfg.samples_per_level;
    let m = seeds.len();
    let sd: Vec<f64> = (0..dim)
        .map(|j| {
            let xs: Vec<f64> = seeds.iter().map(|&i| u[i][j]).collect();
            match super::mean_sd(&xs) {
                Some((_, s)) if s > 0.0 => s,
                _ => 1.0,
            }
        })
        .collect();
    // Chain lengths: n states in all, the first m·(n/m) evenly, the rest one longer.
    let lens: Vec<usize> = (0..m).map(|c| n / m + usize::from(c < n % m)).collect();
    let mut states: Vec<Vec<f64>> = seeds.iter().map(|&i| u[i].clone()).collect();
    let mut resp: Vec<f64> = seeds.iter().map(|&i| y[i]).collect();
    let mut new_u: Vec<Vec<f64>> = Vec::with_capacity(n);
    let mut new_y: Vec<f64> = Vec::with_capacity(n);
    let mut chain_idx: Vec<Vec<usize>> = vec![Vec::new(); m];
    for c in 0..m {
        chain_idx[c].push(new_u.len());
        new_u.push(states[c].clone());
        new_y.push(resp[c]);
    }
    let (mut moved, mut stepped) = (0usize, 0usize);
    let mut level_runs = 0;
    let steps = lens.iter().copied().max().unwrap_or(1);
    for t in 1..steps {
        // Per component: the spread σ_j and the correlation ρ_j = √(1 − σ_j²) of the step.
        let spread: Vec<(f64, f64)> = sd
            .iter()
            .map(|s| {
                let sigma = (*lambda * s).min(1.0);
                (sigma, (1.0 - sigma * sigma).max(0.0).sqrt())
            })
            .collect();
        let active: Vec<usize> = (0..m).filter(|&c| lens[c] > t).collect();
        let mut cand: Vec<(usize, Vec<f64>)> = Vec::new();
        for &c in &active {
            let mut rng = StdRng::seed_from_u64(key(&[
                TAG_CHAIN,
                cfg.seed,
                level as u64 + 1,
                c as u64,
                t as u64,
            ]));
            cand.push((c, propose(&states[c], &spread, &mut rng)));
        }
        let pts: Vec<Vec<f64>> = cand.iter().map(|(_, x)| x.clone()).collect();
        let ys = if pts.is_empty() {
            Vec::new()
        } else {
            call(&pts)?
        };
        level_runs += pts.len();
        let mut moved_now = 0usize;
        for ((c, xi), yc) in cand.into_iter().zip(ys) {
            if yc > bk {
                states[c] = xi;
                resp[c] = yc;
                moved_now += 1;
            }
        }
        for &c in &active {
            chain_idx[c].push(new_u.len());
            new_u.push(states[c].clone());
            new_y.push(resp[c]);
        }
        moved += moved_now;
        stepped += active.len();
        let a_t = moved_now as f64 / active.len().max(1) as f64;
        *lambda =
            (*lambda * ((a_t - TARGET_ACCEPTANCE) / (t as f64).sqrt()).exp()).clamp(1e-3, 1e3);
    }
    Ok(ChainLevel {
        u: new_u,
        y: new_y,
        chains: chain_idx,
        runs: level_runs,
        acceptance: moved as f64 / stepped.max(1) as f64,
    })
}

/// The conditional-sampling candidate from `state`: component `j` is
/// `ρ_j·state_j + σ_j·ε_j` with `(σ_j, ρ_j)` from `spread` (`ρ_j = √(1 − σ_j²)`) and `ε_j`
/// standard normal, a draw from the standard normal's conditional law given the state (the
/// proposal is reversible with respect to the standard normal, so no component-wise accept
/// step is needed).
fn propose(state: &[f64], spread: &[(f64, f64)], rng: &mut StdRng) -> Vec<f64> {
    state
        .iter()
        .zip(spread)
        .map(|(&x, &(sigma, rho))| {
            let eps: f64 = rng.sample(StandardNormal);
            rho.mul_add(x, sigma * eps)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_of_independent_and_constant_chains() {
        // Perfectly correlated chains (each all-true or all-false) of length 4, p = 1/2:
        // ρ(τ) = 1 for every lag, γ = 2·(3/4 + 2/4 + 1/4) = 3.
        let chains = vec![vec![true; 4], vec![false; 4]];
        assert!((chain_gamma(&chains, 0.5) - 3.0).abs() < 1e-12);
        // p = 0 or 1: no variance, γ = 0.
        assert_eq!(chain_gamma(&[vec![true; 3]], 1.0), 0.0);
        // Alternating indicators, p = 1/2, length 2: pairs (T,F) and (F,T) → E[I I'] = 0,
        // ρ(1) = (0 − 1/4)/(1/4) = −1, γ = 2·(1/2)·(−1) = −1.
        let alt = vec![vec![true, false], vec![false, true]];
        assert!((chain_gamma(&alt, 0.5) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn intermediate_threshold_and_ties_with_infinity() {
        let y = [1.0, 5.0, 3.0, 4.0, 2.0];
        let (b, idx) = intermediate(&y, 2);
        assert_eq!(b, 3.5);
        assert_eq!(idx, vec![1, 3]);
        let y = [1.0, f64::INFINITY, f64::INFINITY, 2.0];
        let (b, idx) = intermediate(&y, 2);
        assert_eq!(b, 4.0); // 2 + max(|2|, 1)
        assert_eq!(idx, vec![1, 2]);
    }

    #[test]
    fn config_errors_name_the_field() {
        let ok = SubsetConfig {
            p0: 0.1,
            samples_per_level: 1000,
            max_levels: 10,
            seed: 1,
        };
        assert!(ok.validate().is_ok());
        for (c, field) in [
            (SubsetConfig { p0: 0.0, ..ok }, "p0"),
            (SubsetConfig { p0: 0.6, ..ok }, "p0"),
            (SubsetConfig { p0: f64::NAN, ..ok }, "p0"),
            (
                SubsetConfig {
                    samples_per_level: 5,
                    ..ok
                },
                "samples_per_level",
            ),
            (
                SubsetConfig {
                    samples_per_level: 1005,
                    ..ok
                },
                "samples_per_level",
            ),
            (
                SubsetConfig {
                    max_levels: 1,
                    ..ok
                },
                "max_levels",
            ),
        ] {
            let e = c.validate().unwrap_err();
            assert!(e.starts_with(field), "{e}");
            assert!(!e.contains('\n'));
        }
    }

    #[test]
    fn an_easy_case_is_exact_at_level_zero() {
        // P(u₁ > 0) = 1/2 > p0: the first level already reaches b = 0.
        let cfg = SubsetConfig {
            p0: 0.1,
            samples_per_level: 2000,
            max_levels: 5,
            seed: 3,
        };
        let est = subset_simulation::<()>(3, 0.0, &cfg, |u| Ok(u.iter().map(|x| x[0]).collect()))
            .unwrap();
        assert_eq!(est.levels.len(), 1);
        assert!(est.reached);
        assert_eq!(est.runs, 2000);
        assert!((est.probability - 0.5).abs() < 3.0 * (0.25f64 / 2000.0).sqrt());
        let d = est.cov.unwrap();
        let p = est.probability;
        assert!((d - ((1.0 - p) / (2000.0 * p)).sqrt()).abs() < 1e-12);
    }
}
