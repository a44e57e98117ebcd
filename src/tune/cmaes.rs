//! CMA-ES (covariance matrix adaptation evolution strategy) in the unit cube of the searched
//! gains: the optimizer of `[tune] optimizer = "cmaes"`, a pure state machine that knows
//! nothing of plants or simulators (the driver, [`crate::run::tune::search`], runs each
//! generation as one batch and hands back the ranking).
//!
//! **Algorithm.** Hansen, "The CMA Evolution Strategy: A Tutorial" (arXiv:1604.00772),
//! with the tutorial's default parameters and positive recombination weights only: λ
//! offspring `x_k = m + σ·B·D·z_k`, `z_k ~ N(0, I)`; μ = ⌊λ/2⌋ parents with weights
//! `w_i ∝ ln((λ+1)/2) − ln i`; the mean moves to their weighted recombination (c_m = 1);
//! cumulative step-size adaptation (CSA) on the conjugate evolution path p_σ; the covariance
//! by the rank-one update (evolution path p_c, with the stall indicator h_σ) plus the
//! rank-μ update. `C = B·D²·Bᵀ` is decomposed every generation by nalgebra's
//! [`SymmetricEigen`] (a tune space has at most 15 dimensions, so that costs nothing next to
//! one batch of simulations).
//!
//! **Bounds.** The search lives in `[0, 1]ⁿ`. An offspring is *sampled, then clipped*: the
//! candidate that runs is [`clip`]`(x)`, while the update uses the unclipped `x` (so the
//! distribution stays the one that was sampled). Left alone, the mean would then drift out
//! of the cube along a flat direction beyond a bound; [`penalized_order`] prevents that by
//! adding a boundary penalty to each offspring's rank before the update: `rank + λ·‖x −
//! clip(x)‖²/σ²` (an offspring one σ outside the cube falls behind every offspring inside).
//!
//! **Determinism.** A generation's normals come from one `StdRng` seeded by the caller
//! (the tune driver passes [`design_seed`](super::search::design_seed)`(seed, round)`), drawn
//! offspring by offspring, coordinate by coordinate, so the whole search is a function of
//! the study seed.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

/// The initial step size in unit-cube coordinates (a third of the cube's width, roughly:
/// the first generation reaches most of the cube from its mean).
pub const SIGMA0: f64 = 0.3;

/// The state of one CMA-ES run.
#[derive(Debug, Clone)]
pub struct Cmaes {
    n: usize,
    lambda: usize,
    weights: Vec<f64>,
    mueff: f64,
    cs: f64,
    ds: f64,
    cc: f64,
    c1: f64,
    cmu: f64,
    /// E‖N(0, I)‖.
    chi_n: f64,
    mean: DVector<f64>,
    sigma: f64,
    cov: DMatrix<f64>,
    /// Eigenvectors of `cov` (columns) and the square roots of its eigenvalues.
    b: DMatrix<f64>,
    d: DVector<f64>,
    ps: DVector<f64>,
    pc: DVector<f64>,
    /// Updates done so far.
    generation: usize,
}

impl Cmaes {
    /// A run of `lambda` offspring per generation (λ ≥ 2) from `mean` with step size
    /// `sigma` and `C = I`.
    pub fn new(mean: &[f64], sigma: f64, lambda: usize) -> Cmaes {
        assert!(lambda >= 2, "CMA-ES needs λ ≥ 2 offspring (got {lambda})");
        assert!(!mean.is_empty() && sigma > 0.0);
        let n = mean.len();
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let ds = 1.0 + 2.0 * (((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        Cmaes {
            n,
            lambda,
            weights,
            mueff,
            cs,
            ds,
            cc,
            c1,
            cmu,
            chi_n: nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf)),
            mean: DVector::from_column_slice(mean),
            sigma,
            cov: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            ps: DVector::zeros(n),
            pc: DVector::zeros(n),
            generation: 0,
        }
    }

    /// Offspring per generation (λ).
    pub fn lambda(&self) -> usize {
        self.lambda
    }

    /// Parents per generation (μ = ⌊λ/2⌋).
    pub fn mu(&self) -> usize {
        self.weights.len()
    }

    /// The distribution's mean (may lie outside the cube by a fraction of σ).
    pub fn mean(&self) -> Vec<f64> {
        self.mean.iter().copied().collect()
    }

    /// The step size σ.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// The covariance matrix C (σ²·C is the sampling covariance).
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.cov
    }

    /// Updates done so far.
    pub fn generation(&self) -> usize {
        self.generation
    }

    /// λ offspring of the current distribution (unclipped), from `seed`.
    pub fn ask(&self, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = StdRng::seed_from_u64(seed);
        (0..self.lambda)
            .map(|_| {
                let z = DVector::from_fn(self.n, |_, _| rng.sample::<f64, _>(StandardNormal));
                let y = &self.b * self.d.component_mul(&z);
                (&self.mean + self.sigma * y).iter().copied().collect()
            })
            .collect()
    }

    /// Update the distribution from the offspring `xs` (as returned by [`Cmaes::ask`]) and
    /// their ranking `order` (indices into `xs`, best first; see [`penalized_order`]).
    pub fn tell(&mut self, xs: &[Vec<f64>], order: &[usize]) {
        assert_eq!(xs.len(), self.lambda);
        assert_eq!(order.len(), self.lambda);
        let n = self.n as f64;
        let old = self.mean.clone();
        let ys: Vec<DVector<f64>> = order
            .iter()
            .take(self.mu())
            .map(|&i| (DVector::from_column_slice(&xs[i]) - &old) / self.sigma)
            .collect();
        let mut yw = DVector::zeros(self.n);
        for (w, y) in self.weights.iter().zip(&ys) {
            yw += *w * y;
        }
        self.mean = &old + self.sigma * &yw;
        // C^{-1/2}·⟨y⟩_w = B·D⁻¹·Bᵀ·⟨y⟩_w.
        let inv_d = self.d.map(|x| 1.0 / x);
        let c_inv_half_yw = &self.b * inv_d.component_mul(&(self.b.transpose() * &yw));
        self.ps = (1.0 - self.cs) * &self.ps
            + (self.cs * (2.0 - self.cs) * self.mueff).sqrt() * c_inv_half_yw;
        let g = (self.generation + 1) as f64;
        let ps_norm = self.ps.norm();
        let hs = ps_norm / (1.0 - (1.0 - self.cs).powf(2.0 * g)).sqrt()
            < (1.4 + 2.0 / (n + 1.0)) * self.chi_n;
        let hs_f = if hs { 1.0 } else { 0.0 };
        self.pc = (1.0 - self.cc) * &self.pc
            + hs_f * (self.cc * (2.0 - self.cc) * self.mueff).sqrt() * &yw;
        let delta = (1.0 - hs_f) * self.cc * (2.0 - self.cc);
        // The weights sum to 1, so the decay of the old C is 1 − c1 − cμ (+ c1·δ(h_σ)).
        let mut cov = (1.0 + self.c1 * delta - self.c1 - self.cmu) * &self.cov
            + self.c1 * &self.pc * self.pc.transpose();
        for (w, y) in self.weights.iter().zip(&ys) {
            cov += (self.cmu * w) * y * y.transpose();
        }
        // Exactly symmetric before the decomposition.
        self.cov = (&cov + cov.transpose()) * 0.5;
        self.sigma *= ((self.cs / self.ds) * (ps_norm / self.chi_n - 1.0)).exp();
        let eig = SymmetricEigen::new(self.cov.clone());
        // Round-off can leave a tiny negative eigenvalue on a (near-)degenerate C.
        self.d = eig.eigenvalues.map(|l| l.max(1e-300).sqrt());
        self.b = eig.eigenvectors;
        self.generation += 1;
    }
}

/// `x` clipped into the unit cube: the point a sampled offspring is evaluated at.
pub fn clip(x: &[f64]) -> Vec<f64> {
    x.iter().map(|v| v.clamp(0.0, 1.0)).collect()
}

/// The ranking CMA-ES updates from: `order` (indices into `xs`, best first — for the tune
/// driver [`rank_order`](super::search::rank_order) of the generation, for a function its
/// values sorted) with each offspring's boundary penalty `λ·‖x − clip(x)‖²/σ²` added to its
/// 0-based rank (ties keep `order`'s order).
pub fn penalized_order(xs: &[Vec<f64>], order: &[usize], sigma: f64) -> Vec<usize> {
    let lambda = xs.len() as f64;
    let mut score = vec![0.0; xs.len()];
    for (rank, &i) in order.iter().enumerate() {
        let d2: f64 = xs[i]
            .iter()
            .zip(clip(&xs[i]))
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        score[i] = rank as f64 + lambda * d2 / (sigma * sigma);
    }
    let mut out = order.to_vec();
    out.sort_by(|&a, &b| score[a].total_cmp(&score[b]));
    out
}

#[cfg(test)]
mod tests;
