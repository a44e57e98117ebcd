//! Statistics of replicated runs: every plant run `R` times with the same parameters and
//! independent measurement noise, so its metrics are a random variable, not a number. The
//! values come grouped by plant (`groups[i]`: plant `i`'s values, one per replicate that
//! did not diverge; the groups may differ in size).
//!
//! - [`variance_split`]: the law of total variance, `Var Y = E[Var(Y | θ)] + Var(E[Y | θ])`,
//!   estimated by the one-way random-effects analysis of variance (method of moments, the
//!   unbalanced form): the within-plant share is the measurement noise's, the between-plant
//!   share the parameters'; a percentile-bootstrap interval of the noise share that
//!   resamples whole plants.
//! - [`clustered_mean_ci`]: a 95 % interval of the mean of all values that treats a plant,
//!   not a value, as the independent unit (the cluster-robust variance of a ratio mean).
//! - [`clustered_proportion`]: a failure probability over all runs with the Korn–Graubard
//!   interval: Clopper–Pearson at the effective sample size `p̂(1 − p̂)/v̂`, where `v̂` is the
//!   cluster-robust variance of `p̂`.
//!
//! With one value per plant each reduces to its independent-sample form: the noise share is
//! undefined (no within-plant variance is observable), the mean's interval is Student's t,
//! and the proportion's is Clopper–Pearson exactly.

use super::descriptive::quantile_sorted;
use super::proportion::{clopper_pearson_real, Proportion};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// A metric's variance split between the plants' parameters and the measurement noise.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VarianceSplit {
    /// Plants with at least one value.
    pub plants: usize,
    /// Values over all plants.
    pub values: usize,
    /// Mean of all values.
    pub mean: f64,
    /// Within-plant variance (the noise's): the pooled variance of a plant's replicates,
    /// `Σᵢ Σᵣ (yᵢᵣ − ȳᵢ)² / (N − n)`.
    pub within: f64,
    /// Between-plant variance of the plants' mean values (the parameters'):
    /// `max(0, (MSB − MSW)/n₀)` with `n₀ = (N − Σ mᵢ²/N)/(n − 1)`.
    pub between: f64,
    /// `within / (within + between)`: the share of a single run's variance that the noise
    /// causes. `None` when both are 0 (a constant metric).
    pub noise_share: Option<f64>,
    /// 95 % percentile-bootstrap interval of `noise_share` (plants resampled whole); `None`
    /// without a share.
    pub noise_share_ci95: Option<[f64; 2]>,
}

/// The variance split of grouped values (see the module docs), with `resamples` bootstrap
/// resamples seeded by `seed`. `None` with fewer than two non-empty plants, with no plant of
/// two or more values (no within-plant variance is observable), or with a non-finite value.
pub fn variance_split(groups: &[Vec<f64>], resamples: usize, seed: u64) -> Option<VarianceSplit> {
    let groups: Vec<&[f64]> = groups
        .iter()
        .filter(|g| !g.is_empty())
        .map(|g| g.as_slice())
        .collect();
    if groups.iter().any(|g| !super::all_finite(g)) {
        return None;
    }
    let (mean, within, between) = anova(&groups)?;
    let noise_share = share(within, between);
    let noise_share_ci95 = noise_share.and_then(|_| {
        let mut rng = StdRng::seed_from_u64(seed);
        let n = groups.len();
        let mut shares: Vec<f64> = (0..resamples)
            .filter_map(|_| {
                let pick: Vec<&[f64]> = (0..n).map(|_| groups[rng.random_range(0..n)]).collect();
                let (_, w, b) = anova(&pick)?;
                share(w, b)
            })
            .collect();
        if shares.len() < resamples.div_ceil(2).max(1) {
            return None;
        }
        shares.sort_by(f64::total_cmp);
        Some([
            quantile_sorted(&shares, 0.025)?,
            quantile_sorted(&shares, 0.975)?,
        ])
    });
    Some(VarianceSplit {
        plants: groups.len(),
        values: groups.iter().map(|g| g.len()).sum(),
        mean,
        within,
        between,
        noise_share,
        noise_share_ci95,
    })
}

fn share(within: f64, between: f64) -> Option<f64> {
    let total = within + between;
    (total > 0.0 && total.is_finite()).then(|| within / total)
}

/// `(grand mean, within, between)` of the one-way random-effects ANOVA of non-empty groups.
fn anova(groups: &[&[f64]]) -> Option<(f64, f64, f64)> {
    let n = groups.len();
    let total: usize = groups.iter().map(|g| g.len()).sum();
    if n < 2 || total <= n {
        return None;
    }
    // Centre on the first value so that large offsets cost no digits.
    let c = groups[0][0];
    let means: Vec<f64> = groups
        .iter()
        .map(|g| g.iter().map(|y| y - c).sum::<f64>() / g.len() as f64)
        .collect();
    let nf = total as f64;
    let grand = groups
        .iter()
        .zip(&means)
        .map(|(g, m)| g.len() as f64 * m)
        .sum::<f64>()
        / nf;
    let ssw: f64 = groups
        .iter()
        .zip(&means)
        .map(|(g, m)| g.iter().map(|y| (y - c - m).powi(2)).sum::<f64>())
        .sum();
    let ssb: f64 = groups
        .iter()
        .zip(&means)
        .map(|(g, m)| g.len() as f64 * (m - grand).powi(2))
        .sum();
    let msw = ssw / (nf - n as f64);
    let msb = ssb / (n as f64 - 1.0);
    let sum_sq: f64 = groups.iter().map(|g| (g.len() as f64).powi(2)).sum();
    let n0 = (nf - sum_sq / nf) / (n as f64 - 1.0);
    let between = ((msb - msw) / n0).max(0.0);
    let out = (grand + c, msw, between);
    (out.0.is_finite() && out.1.is_finite() && out.2.is_finite()).then_some(out)
}

/// The cluster-robust variance of the mean of all values, `Σᵢ (Σᵣ (yᵢᵣ − ȳ))² / N²` (the
/// linearized variance of a ratio mean), and `(ȳ, N)`.
fn cluster_variance(groups: &[&[f64]]) -> Option<(f64, f64, usize)> {
    let total: usize = groups.iter().map(|g| g.len()).sum();
    if total == 0 {
        return None;
    }
    let nf = total as f64;
    let mean = groups.iter().flat_map(|g| g.iter()).sum::<f64>() / nf;
    let v = groups
        .iter()
        .map(|g| g.iter().map(|y| y - mean).sum::<f64>().powi(2))
        .sum::<f64>()
        / (nf * nf);
    Some((mean, v, total))
}

/// 95 % interval of the mean of all values with the plant as the independent unit:
/// `ȳ ± t₀.₉₇₅,ₙ₋₁ · √(n/(n − 1) · v̂)` with `v̂` the cluster-robust variance (see the
/// module docs), `n` the number of non-empty plants. With one value per plant it is
/// Student's t interval of independent values exactly. `None` with fewer than two plants
/// or a non-finite value.
pub fn clustered_mean_ci(groups: &[Vec<f64>]) -> Option<[f64; 2]> {
    let groups: Vec<&[f64]> = groups
        .iter()
        .filter(|g| !g.is_empty())
        .map(|g| g.as_slice())
        .collect();
    let n = groups.len();
    if n < 2 || groups.iter().any(|g| !super::all_finite(g)) {
        return None;
    }
    let (mean, v, _) = cluster_variance(&groups)?;
    let half = super::t_quantile(0.975, n as f64 - 1.0)? * (n as f64 / (n as f64 - 1.0) * v).sqrt();
    let out = [mean - half, mean + half];
    (out[0].is_finite() && out[1].is_finite()).then_some(out)
}

/// A failure probability over replicated runs.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClusteredProportion {
    /// All runs: `k` failures in `n`, `p_hat = k/n`, and the Korn–Graubard interval.
    pub overall: Proportion,
    /// The effective sample size the interval uses, `p̂(1 − p̂)/v̂` (at most `n`; the number
    /// of plants when `p̂` is 0 or 1, where `v̂ = 0` says nothing about the clustering).
    pub effective_n: f64,
    /// Plants (groups).
    pub plants: u64,
    /// Plants none of whose replicates fail.
    pub never: u64,
    /// Plants every one of whose replicates fails.
    pub always: u64,
}

/// Per plant `(failed replicates, replicates)` of sample-major run flags (`failed[k]`: run
/// `k` = plant `k / replicates`), the input of [`clustered_proportion`].
pub fn plant_failures(failed: &[bool], replicates: usize) -> Vec<(u64, u64)> {
    failed
        .chunks(replicates.max(1))
        .map(|c| (c.iter().filter(|&&f| f).count() as u64, c.len() as u64))
        .collect()
}

/// The failure probability of `failures[i] = (kᵢ, mᵢ)` (plant `i`: `kᵢ` of its `mᵢ`
/// replicates fail) with the Korn–Graubard interval at `confidence` (see the module docs).
/// `None` with no run, a `kᵢ > mᵢ`, or a `confidence` outside `(0, 1)`.
pub fn clustered_proportion(
    failures: &[(u64, u64)],
    confidence: f64,
) -> Option<ClusteredProportion> {
    let k: u64 = failures.iter().map(|f| f.0).sum();
    let n: u64 = failures.iter().map(|f| f.1).sum();
    if n == 0 || failures.iter().any(|f| f.0 > f.1) || !(confidence > 0.0 && confidence < 1.0) {
        return None;
    }
    let p = k as f64 / n as f64;
    let plants = failures.iter().filter(|f| f.1 > 0).count() as u64;
    let nf = n as f64;
    let v = failures
        .iter()
        .map(|&(ki, mi)| (ki as f64 - p * mi as f64).powi(2))
        .sum::<f64>()
        / (nf * nf);
    let effective_n = if k == 0 || k == n {
        plants as f64
    } else if v > 0.0 {
        (p * (1.0 - p) / v).min(nf)
    } else {
        nf
    };
    let (lo, hi) = clopper_pearson_real(p * effective_n, effective_n, confidence)?;
    Some(ClusteredProportion {
        overall: Proportion {
            k,
            n,
            p_hat: p,
            lo,
            hi,
        },
        effective_n,
        plants,
        never: failures.iter().filter(|f| f.1 > 0 && f.0 == 0).count() as u64,
        always: failures.iter().filter(|f| f.1 > 0 && f.0 == f.1).count() as u64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::{clopper_pearson, summarize};
    use rand_distr::{Distribution, Normal};

    /// `n` plants of `r` replicates, `y = b·zᵢ + w·zᵢᵣ` (a plant effect of sd `b`, noise of
    /// sd `w`).
    fn groups(n: usize, r: usize, b: f64, w: f64, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = StdRng::seed_from_u64(seed);
        let z = Normal::new(0.0, 1.0).unwrap();
        (0..n)
            .map(|_| {
                let m = 3.0 + b * z.sample(&mut rng);
                (0..r).map(|_| m + w * z.sample(&mut rng)).collect()
            })
            .collect()
    }

    #[test]
    fn the_split_of_a_small_case_is_the_hand_computed_anova() {
        // Plants {1, 3}, {4, 6, 8}: means 2 and 6, grand mean 22/5.
        // SSW = 2 + 8 = 10 on N − n = 3 → MSW = 10/3.
        // SSB = 2·(2 − 4.4)² + 3·(6 − 4.4)² = 19.2 on 1 → MSB = 19.2.
        // n₀ = (5 − 13/5)/1 = 2.4 → between = (19.2 − 10/3)/2.4.
        let g = vec![vec![1.0, 3.0], vec![4.0, 6.0, 8.0]];
        let s = variance_split(&g, 0, 1).unwrap();
        assert_eq!((s.plants, s.values), (2, 5));
        assert!((s.mean - 4.4).abs() < 1e-15);
        assert!((s.within - 10.0 / 3.0).abs() < 1e-14);
        let between = (19.2 - 10.0 / 3.0) / 2.4;
        assert!((s.between - between).abs() < 1e-13);
        let share = (10.0 / 3.0) / (10.0 / 3.0 + between);
        assert!((s.noise_share.unwrap() - share).abs() < 1e-14);
        // No resamples, no interval.
        assert_eq!(s.noise_share_ci95, None);
    }

    #[test]
    fn the_noise_share_recovers_a_known_split_and_its_interval_covers_it() {
        // Plant sd 2, noise sd 1: the noise's share of a run's variance is 1/5.
        let (b, w) = (2.0, 1.0);
        let truth = w * w / (w * w + b * b);
        let mut covered = 0;
        let trials = 40;
        for t in 0..trials {
            let g = groups(200, 4, b, w, 100 + t);
            let s = variance_split(&g, 400, t).unwrap();
            let [lo, hi] = s.noise_share_ci95.unwrap();
            assert!(lo <= s.noise_share.unwrap() && s.noise_share.unwrap() <= hi);
            covered += (lo <= truth && truth <= hi) as usize;
            // Within a few standard errors (about 0.02 at this size).
            assert!((s.noise_share.unwrap() - truth).abs() < 0.1, "{s:?}");
        }
        // 95 % nominal: 40 trials give at least 33 covers with probability > 0.99.
        assert!(covered >= 33, "covered {covered} of {trials}");
        // Noise only, parameters only.
        let g = groups(300, 3, 0.0, 1.0, 7);
        assert!(variance_split(&g, 0, 0).unwrap().noise_share.unwrap() > 0.9);
        let g = groups(300, 3, 1.0, 0.0, 7);
        assert!(variance_split(&g, 0, 0).unwrap().noise_share.unwrap() < 1e-20);
    }

    #[test]
    fn the_split_is_shift_invariant_and_refuses_what_it_cannot_estimate() {
        let g = groups(50, 3, 1.0, 0.5, 3);
        let shifted: Vec<Vec<f64>> = g
            .iter()
            .map(|v| v.iter().map(|y| y + 1e6).collect())
            .collect();
        let (a, b) = (
            variance_split(&g, 50, 9).unwrap(),
            variance_split(&shifted, 50, 9).unwrap(),
        );
        assert!((a.within - b.within).abs() < 1e-8 * a.within);
        assert!((a.between - b.between).abs() < 1e-8 * a.between);
        assert_eq!(a.noise_share_ci95.is_some(), b.noise_share_ci95.is_some());
        // One value per plant: no within-plant variance.
        assert_eq!(
            variance_split(&[vec![1.0], vec![2.0], vec![3.0]], 10, 0),
            None
        );
        // One plant.
        assert_eq!(variance_split(&[vec![1.0, 2.0]], 10, 0), None);
        // Non-finite values are refused; empty plants are skipped.
        assert_eq!(
            variance_split(&[vec![1.0, f64::NAN], vec![2.0, 3.0]], 10, 0),
            None
        );
        let s = variance_split(&[vec![1.0, 2.0], vec![], vec![4.0, 6.0]], 0, 0).unwrap();
        assert_eq!(s.plants, 2);
        // A constant metric has no share.
        let s = variance_split(&[vec![1.0, 1.0], vec![1.0, 1.0]], 10, 0).unwrap();
        assert_eq!((s.noise_share, s.noise_share_ci95), (None, None));
    }

    #[test]
    fn with_one_value_per_plant_the_mean_interval_is_students_t() {
        let xs: Vec<f64> = (0..30)
            .map(|i| ((i * 37) % 11) as f64 * 0.3 - 1.0)
            .collect();
        let g: Vec<Vec<f64>> = xs.iter().map(|&x| vec![x]).collect();
        let t = summarize(&xs).unwrap().mean_ci95.unwrap();
        let c = clustered_mean_ci(&g).unwrap();
        assert!((t[0] - c[0]).abs() < 1e-13 && (t[1] - c[1]).abs() < 1e-13);
    }

    #[test]
    fn the_clustered_mean_interval_widens_with_the_plant_effect_and_covers() {
        // Identical replicates carry no more information than one value per plant: the
        // interval of 5 copies is that of the plant values, not √5 narrower.
        let g = groups(40, 1, 1.0, 0.0, 11);
        let copies: Vec<Vec<f64>> = g.iter().map(|v| vec![v[0]; 5]).collect();
        let (a, b) = (
            clustered_mean_ci(&g).unwrap(),
            clustered_mean_ci(&copies).unwrap(),
        );
        assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
        // Coverage of the true mean 3 with a strong plant effect.
        let covered = (0..200)
            .filter(|&t| {
                let [lo, hi] = clustered_mean_ci(&groups(30, 4, 1.0, 0.3, 500 + t)).unwrap();
                lo <= 3.0 && 3.0 <= hi
            })
            .count();
        // Binomial(200, 0.95): 176 or more with probability > 0.999.
        assert!(covered >= 176, "{covered}");
    }

    #[test]
    fn the_clustered_proportion_reduces_to_clopper_pearson() {
        // One run per plant: the binomial case, exactly.
        for k in [0u64, 1, 7, 40] {
            let f: Vec<(u64, u64)> = (0..40).map(|i| ((i < k) as u64, 1)).collect();
            let c = clustered_proportion(&f, 0.95).unwrap();
            let cp = clopper_pearson(k, 40, 0.95).unwrap();
            assert_eq!(c.effective_n, 40.0);
            assert!((c.overall.lo - cp.lo).abs() < 1e-12, "{k}");
            assert!((c.overall.hi - cp.hi).abs() < 1e-12, "{k}");
            assert_eq!((c.overall.k, c.overall.n), (k, 40));
        }
        // Replicates that always agree: the information of one run per plant. 6 of 30
        // plants fail all 8 replicates: the interval of 6 in 30.
        let f: Vec<(u64, u64)> = (0..30).map(|i| (if i < 6 { 8 } else { 0 }, 8)).collect();
        let c = clustered_proportion(&f, 0.95).unwrap();
        let cp = clopper_pearson(6, 30, 0.95).unwrap();
        assert!((c.effective_n - 30.0).abs() < 1e-9);
        assert!((c.overall.lo - cp.lo).abs() < 1e-9 && (c.overall.hi - cp.hi).abs() < 1e-9);
        assert_eq!(
            (c.overall.k, c.overall.n, c.never, c.always),
            (48, 240, 24, 6)
        );
        // Independent replicates (one failure per plant in 4 of 30): near the 240 runs.
        let f: Vec<(u64, u64)> = (0..30).map(|i| ((i % 4 == 0) as u64, 8)).collect();
        let c = clustered_proportion(&f, 0.95).unwrap();
        assert!(
            c.effective_n > 200.0 && c.effective_n <= 240.0,
            "{}",
            c.effective_n
        );
        // No failure: the plants count, conservatively.
        let c = clustered_proportion(&[(0, 8); 30], 0.95).unwrap();
        assert_eq!(c.effective_n, 30.0);
        assert!((c.overall.hi - clopper_pearson(0, 30, 0.95).unwrap().hi).abs() < 1e-12);
        assert_eq!(clustered_proportion(&[(3, 2)], 0.95), None);
        assert_eq!(clustered_proportion(&[], 0.95), None);
    }
}
