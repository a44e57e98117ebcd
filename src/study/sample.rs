//! Drawing the sample matrix: row `i` is perturbed plant `i`, column `j` is parameter
//! `j` (its position in the slice of distributions).
//!
//! # Determinism
//!
//! Every random number comes from a `rand::rngs::StdRng` seeded (via
//! `SeedableRng::seed_from_u64`) with a 64-bit key derived from `(seed, i, j)` by the
//! SplitMix64-finaliser hash of [`crate::rng`], so nothing depends on thread scheduling
//! or draw order.
//! Values are reproducible for a given `rand` version (pinned in `Cargo.lock`).
//!
//! - [`Method::Random`]: the value of parameter `j` in sample `i` is a function of
//!   `(seed, i, j)` and that parameter's distribution alone. It does not depend on `n`
//!   or on the other parameters, so the first `k` rows of an `n`-sample run equal a
//!   `k`-sample run (`--samples` is a prefix), and appending a parameter leaves the
//!   existing columns unchanged. Uniform, normal and log-normal values are drawn with
//!   `rand_distr`; a truncated normal is the inverse CDF of one uniform draw (exact
//!   support, no rejection loop, one draw per value). Fixed parameters draw nothing.
//! - [`Method::LatinHypercube`]: for each non-fixed parameter `j`, a permutation `π_j`
//!   of the `n` strata (Fisher–Yates, RNG keyed by `(seed, j)`), then
//!   `u_ij = (π_j(i) + U_ij) / n` with `U_ij ∈ [0, 1)` from the `(seed, i, j)` key, and
//!   `x_ij = F_j⁻¹(u_ij)`: exactly one sample per stratum `[k/n, (k+1)/n)` per
//!   parameter. The matrix is a function of `(seed, n)`: **the prefix property does not
//!   hold** (an `n`-sample and a `k`-sample design share nothing in general).

use std::fmt;
use std::str::FromStr;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, LogNormal, Normal, Uniform};

use super::dist::Dist;
use crate::rng::key;

/// How the sample matrix is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Independent draws; value `(i, j)` depends on `(seed, i, j)` only.
    #[default]
    Random,
    /// Latin hypercube: one sample per equal-probability stratum per parameter.
    LatinHypercube,
    /// Scrambled Sobol low-discrepancy points: value `(i, j)` is a function of
    /// `(seed, i, j)` (a prefix of a power-of-two length keeps its balance).
    Sobol,
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Method::Random => "random",
            Method::LatinHypercube => "lhs",
            Method::Sobol => "sobol",
        })
    }
}

impl FromStr for Method {
    type Err = String;

    /// `random`, `lhs` / `latin-hypercube` / `latin_hypercube`, or `sobol`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "random" => Ok(Method::Random),
            "lhs" | "latin-hypercube" | "latin_hypercube" => Ok(Method::LatinHypercube),
            "sobol" => Ok(Method::Sobol),
            other => Err(format!(
                "unknown sampling method '{}' (expected random, lhs or sobol)",
                other.escape_debug()
            )),
        }
    }
}

/// The `n × dists.len()` sample matrix (row = sample, column = parameter).
///
/// # Panics
/// With [`Method::Sobol`], if more than [`super::sobol::MAX_DIMS`] parameters vary or `n`
/// exceeds 2³² (a validated [`super::Study`] has neither).
pub fn sample_matrix(dists: &[Dist], n: usize, seed: u64, method: Method) -> Vec<Vec<f64>> {
    match method {
        Method::Sobol => super::sobol::sobol_matrix(dists, n, seed)
            .unwrap_or_else(|e| panic!("sample_matrix: {e}")),
        Method::Random => (0..n).map(|i| sample_row(dists, i, seed)).collect(),
        Method::LatinHypercube => {
            let mut rows = vec![vec![0.0; dists.len()]; n];
            for (j, d) in dists.iter().enumerate() {
                if let Dist::Fixed(v) = *d {
                    rows.iter_mut().for_each(|row| row[j] = v);
                    continue;
                }
                for (row, u) in rows.iter_mut().zip(lhs_unit_column(n, seed, j)) {
                    row[j] = d.inverse_cdf(u);
                }
            }
            rows
        }
    }
}

/// Row `i` of the [`Method::Random`] sample matrix, computed on its own.
pub fn sample_row(dists: &[Dist], i: usize, seed: u64) -> Vec<f64> {
    dists
        .iter()
        .enumerate()
        .map(|(j, d)| sample_value(d, seed, i, j))
        .collect()
}

/// The [`Method::Random`] value of parameter `j` (distributed as `dist`) in sample `i`.
pub fn sample_value(dist: &Dist, seed: u64, i: usize, j: usize) -> f64 {
    if let Dist::Fixed(v) = *dist {
        return v;
    }
    let mut rng = StdRng::seed_from_u64(key(&[TAG_VALUE, seed, i as u64, j as u64]));
    let (lo, hi) = dist.support();
    let x = match *dist {
        Dist::Fixed(v) => v,
        Dist::Uniform { lo, hi } => match Uniform::new_inclusive(lo, hi) {
            Ok(u) => u.sample(&mut rng),
            Err(_) => dist.inverse_cdf(rng.random()),
        },
        Dist::Normal {
            mean,
            sd,
            min: None,
            max: None,
        } => match Normal::new(mean, sd) {
            Ok(nd) => nd.sample(&mut rng),
            Err(_) => dist.inverse_cdf(rng.random()),
        },
        Dist::Normal { .. } => dist.inverse_cdf(rng.random()),
        Dist::LogNormal { median, sigma } => match LogNormal::new(median.ln(), sigma) {
            Ok(ld) => ld.sample(&mut rng).clamp(f64::MIN_POSITIVE, f64::MAX),
            Err(_) => dist.inverse_cdf(rng.random()),
        },
    };
    // Guard against rounding at the ends of a bounded support (no-op when lo ≤ x ≤ hi;
    // NaN from hand-built, invalid parameters passes through).
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

/// The unit-interval Latin hypercube column `j`: `u_i = (π(i) + U_i) / n`, with
/// `floor(u_i · n) = π(i)` guaranteed despite rounding.
pub(crate) fn lhs_unit_column(n: usize, seed: u64, j: usize) -> Vec<f64> {
    let perm = permutation(n, seed, j);
    perm.iter()
        .enumerate()
        .map(|(i, &k)| {
            let mut rng = StdRng::seed_from_u64(key(&[TAG_VALUE, seed, i as u64, j as u64]));
            stratum_point(k, n, rng.random::<f64>())
        })
        .collect()
}

/// A uniformly random permutation of `0..n` (Fisher–Yates), keyed by `(seed, j)`.
fn permutation(n: usize, seed: u64, j: usize) -> Vec<usize> {
    let mut rng = StdRng::seed_from_u64(key(&[TAG_PERM, seed, j as u64]));
    let mut perm: Vec<usize> = (0..n).collect();
    for k in (1..n).rev() {
        let r = rng.random_range(0..=k);
        perm.swap(k, r);
    }
    perm
}

/// `(k + frac) / n` for `frac ∈ [0, 1)`, nudged by ulps so that `floor(u · n) == k`
/// (plain rounding can land on the next stratum's start, or just below this one's).
pub(crate) fn stratum_point(k: usize, n: usize, frac: f64) -> f64 {
    let (kf, nf) = (k as f64, n as f64);
    let mut u = (kf + frac) / nf;
    // u ≥ 0 throughout, so stepping the bit pattern steps by one ulp.
    while u > 0.0 && (u * nf).floor() > kf {
        u = f64::from_bits(u.to_bits() - 1);
    }
    while (u * nf).floor() < kf {
        u = f64::from_bits(u.to_bits() + 1);
    }
    u
}

/// Domain tags keep the per-value keys and the per-column permutation keys apart.
const TAG_VALUE: u64 = 1;
const TAG_PERM: u64 = 2;

/// Domain tag of the multi-tone phases.
const TAG_TONE: u64 = 3;

/// The phase (cycles, in `[0, 1)`) of tone `k` on joint `j` of sample `i`: a pure function of
/// `(seed, i, j, k)`, so every backend, batch split and shard draws the same phases.
pub fn tone_phase(seed: u64, i: usize, j: usize, k: usize) -> f64 {
    let h = key(&[TAG_TONE, seed, i as u64, j as u64, k as u64]);
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dists() -> Vec<Dist> {
        vec![
            Dist::Fixed(0.8),
            Dist::Uniform { lo: 0.64, hi: 0.96 },
            Dist::Normal {
                mean: 0.125,
                sd: 0.01,
                min: None,
                max: None,
            },
            Dist::Normal {
                mean: 0.125,
                sd: 0.01,
                min: Some(0.1),
                max: Some(0.15),
            },
            Dist::Normal {
                mean: 0.125,
                sd: 0.01,
                min: Some(0.12),
                max: None,
            },
            Dist::LogNormal {
                median: 0.2,
                sigma: 0.5,
            },
        ]
    }

    #[test]
    fn same_seed_same_matrix_different_seed_different() {
        let d = dists();
        for method in [Method::Random, Method::LatinHypercube, Method::Sobol] {
            let a = sample_matrix(&d, 64, 42, method);
            let b = sample_matrix(&d, 64, 42, method);
            let c = sample_matrix(&d, 64, 43, method);
            assert_eq!(a, b, "{method}");
            assert_eq!(a.len(), 64);
            assert!(a.iter().all(|r| r.len() == d.len()));
            for j in 1..d.len() {
                let differs = a.iter().zip(&c).filter(|(x, y)| x[j] != y[j]).count();
                assert_eq!(
                    differs, 64,
                    "{method}: column {j} shares values across seeds"
                );
            }
            // Fixed parameters are the same whatever the seed.
            assert!(a.iter().chain(&c).all(|r| r[0] == 0.8));
        }
    }

    #[test]
    fn random_rows_are_a_prefix_and_independent_of_other_columns() {
        let d = dists();
        let big = sample_matrix(&d, 100, 7, Method::Random);
        let small = sample_matrix(&d, 37, 7, Method::Random);
        assert_eq!(&big[..37], &small[..]);
        for (i, row) in big.iter().enumerate() {
            assert_eq!(&sample_row(&d, i, 7), row);
        }
        // Appending a parameter leaves the existing columns unchanged.
        let mut more = d.clone();
        more.push(Dist::Uniform { lo: 1.0, hi: 2.0 });
        let wide = sample_matrix(&more, 100, 7, Method::Random);
        for (w, b) in wide.iter().zip(&big) {
            assert_eq!(&w[..d.len()], &b[..]);
        }
        // A column's values depend on its own distribution and position only.
        let alone = sample_matrix(&d[..2], 100, 7, Method::Random);
        for (a, b) in alone.iter().zip(&big) {
            assert_eq!(&a[..], &b[..2]);
        }
        // Rows computed on other threads, in another order, are identical.
        let threaded: Vec<Vec<f64>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..100)
                .rev()
                .map(|i| {
                    let d = &d;
                    s.spawn(move || (i, sample_row(d, i, 7)))
                })
                .collect();
            let mut rows: Vec<_> = handles.into_iter().map(|h| h.join().unwrap()).collect();
            rows.sort_by_key(|(i, _)| *i);
            rows.into_iter().map(|(_, r)| r).collect()
        });
        assert_eq!(threaded, big);
        assert!(sample_matrix(&d, 0, 7, Method::Random).is_empty());
        assert!(sample_matrix(&[], 5, 7, Method::Random)
            .iter()
            .all(Vec::is_empty));
    }

    #[test]
    fn lhs_puts_exactly_one_sample_in_each_stratum() {
        let d = dists();
        let n = 50;
        for seed in [0, 1, 99, u64::MAX] {
            let m = sample_matrix(&d, n, seed, Method::LatinHypercube);
            for (j, dist) in d.iter().enumerate() {
                if dist.is_fixed() {
                    assert!(m.iter().all(|r| r[j] == 0.8));
                    continue;
                }
                // On the unit scale, exactly.
                let mut seen = vec![0; n];
                for u in lhs_unit_column(n, seed, j) {
                    assert!((0.0..1.0).contains(&u));
                    seen[(u * n as f64).floor() as usize] += 1;
                }
                assert_eq!(seen, vec![1; n], "seed {seed} column {j} (unit)");
                // On the parameter's scale, mapped back by its CDF.
                let mut seen = vec![0; n];
                for row in &m {
                    let (lo, hi) = dist.support();
                    assert!(lo <= row[j] && row[j] <= hi);
                    let k = (dist.cdf(row[j]) * n as f64).floor() as usize;
                    seen[k.min(n - 1)] += 1;
                }
                assert_eq!(seen, vec![1; n], "seed {seed} column {j} ({dist})");
            }
        }
        // Columns use different permutations.
        let p1 = permutation(n, 5, 1);
        let p2 = permutation(n, 5, 2);
        assert_ne!(p1, p2);
        let mut sorted = p1.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..n).collect::<Vec<_>>());
    }

    #[test]
    fn stratum_point_stays_in_its_stratum_at_the_edges() {
        let below_one = 1.0 - f64::EPSILON / 2.0;
        for n in [1, 2, 3, 7, 10, 50, 1000, 12_345, 1 << 20] {
            for k in [0, 1, n / 3, n / 2, n - 1].into_iter().filter(|&k| k < n) {
                for frac in [0.0, 1e-300, 0.5, 1.0 - 1e-12, below_one] {
                    let u = stratum_point(k, n, frac);
                    assert_eq!(
                        (u * n as f64).floor() as usize,
                        k,
                        "n {n} k {k} frac {frac}"
                    );
                    assert!(u < 1.0);
                }
            }
        }
    }

    #[test]
    fn lhs_is_a_function_of_seed_and_n() {
        let d = dists();
        let a = sample_matrix(&d, 40, 3, Method::LatinHypercube);
        let b = sample_matrix(&d, 41, 3, Method::LatinHypercube);
        // No prefix property: the strata (and the permutation) change with n.
        assert_ne!(&a[..], &b[..40]);
    }

    #[test]
    fn keys_differ_across_words_and_positions() {
        let mut keys = std::collections::HashSet::new();
        for i in 0..200u64 {
            for j in 0..50u64 {
                assert!(keys.insert(key(&[TAG_VALUE, 9, i, j])));
            }
        }
        assert_ne!(key(&[TAG_VALUE, 9, 1, 2]), key(&[TAG_VALUE, 9, 2, 1]));
        assert_ne!(key(&[TAG_PERM, 9, 3]), key(&[TAG_VALUE, 9, 3]));
    }

    #[test]
    fn method_parses_and_prints() {
        assert_eq!("random".parse::<Method>(), Ok(Method::Random));
        assert_eq!("lhs".parse::<Method>(), Ok(Method::LatinHypercube));
        assert_eq!(
            "latin-hypercube".parse::<Method>(),
            Ok(Method::LatinHypercube)
        );
        assert!("halton".parse::<Method>().unwrap_err().contains("'halton'"));
        assert_eq!("sobol".parse::<Method>(), Ok(Method::Sobol));
        assert_eq!(Method::Sobol.to_string(), "sobol");
        assert_eq!(Method::LatinHypercube.to_string(), "lhs");
        assert_eq!(Method::default(), Method::Random);
    }
}
