//! The scrambled Sobol sequence and the Saltelli design built from it.
//!
//! # The sequence
//!
//! Direction numbers are Joe & Kuo's `new-joe-kuo-6.21201` set (S. Joe and F. Y. Kuo,
//! "Constructing Sobol sequences with better two-dimensional projections", SIAM J. Sci.
//! Comput. 30, 2635–2654, 2008), of which the first [`MAX_DIMS`] dimensions are embedded
//! below (the table is the published file's first 99 lines; dimension 1 is the van der
//! Corput sequence). Each coordinate is a 32-bit integer, so a sequence has up to 2³²
//! points. Point `i` is computed directly from the bits of `i` (natural order, no Gray code
//! recursion), so it is a pure function of `(i, dimension)` and can be computed on any
//! thread in any order. Joe–Kuo's own generator emits the points in Gray-code order:
//! their `n`-th point is our point `n ⊕ (n >> 1)`; the first `2^m` points are the same set.
//!
//! # Scrambling
//!
//! Owen-type nested uniform scrambling by the hash of Burley ("Practical hash-based Owen
//! scrambling", JCGT 9(4), 2020, after Laine & Karras 2011): the bits of a coordinate are
//! reversed, mixed by a hash in which each bit depends only on the bits below it (so
//! digit `k` of the result is a random permutation of digit `k` keyed by the digits above
//! it, which is Owen's scheme), and reversed back. The key of dimension `j` is derived from
//! `(seed, j)`. Scrambling keeps the net property: the first `2^m` points put exactly
//! `2^(m−k)` points in each dyadic interval of length `2^−k` of any coordinate, for any
//! `k ≤ m` — which is why a sample count that is not a power of two loses that balance
//! ([`count_warning`]). The unit value is `(x + ½)·2^−32`, the centre of the finest cell,
//! so it lies strictly inside (0, 1) and every inverse CDF is finite.
//!
//! # The Saltelli design
//!
//! For `d` varying parameters and `N` base rows, [`saltelli_design`] takes a 2d-dimensional
//! scrambled sequence: base row `k` gives `A_k` (dimensions `0..d`) and `B_k` (dimensions
//! `d..2d`), and `A_B^(i)_k` is `A_k` with column `i` taken from `B_k`. The design has
//! `N·(d + 2)` rows, interleaved per base row (`A_k`, `A_B^(1)_k` … `A_B^(d)_k`, `B_k`), so
//! any prefix of whole base rows is itself a complete design.

use super::dist::Dist;
use crate::rng::key;

/// Largest dimension of the embedded direction numbers.
pub const MAX_DIMS: usize = 100;
/// Largest number of points of one sequence (32-bit coordinates).
pub const MAX_POINTS: u64 = 1 << 32;

/// Domain tag of the per-dimension scrambling keys.
const TAG_SOBOL: u64 = 3;

/// Joe–Kuo `new-joe-kuo-6.21201`, dimensions 2..=100: `(s, a, m_1..m_s)` (the degree of
/// the primitive polynomial, its inner coefficients as bits, the initial direction numbers).
#[rustfmt::skip]
const JOE_KUO: &[(u32, u32, &[u32])] = &[
    (1, 0, &[1]),
    (2, 1, &[1, 3]),
    (3, 1, &[1, 3, 1]),
    (3, 2, &[1, 1, 1]),
    (4, 1, &[1, 1, 3, 3]),
    (4, 4, &[1, 3, 5, 13]),
    (5, 2, &[1, 1, 5, 5, 17]),
    (5, 4, &[1, 1, 5, 5, 5]),
    (5, 7, &[1, 1, 7, 11, 19]),
    (5, 11, &[1, 1, 5, 1, 1]),
    (5, 13, &[1, 1, 1, 3, 11]),
    (5, 14, &[1, 3, 5, 5, 31]),
    (6, 1, &[1, 3, 3, 9, 7, 49]),
    (6, 13, &[1, 1, 1, 15, 21, 21]),
    (6, 16, &[1, 3, 1, 13, 27, 49]),
    (6, 19, &[1, 1, 1, 15, 7, 5]),
    (6, 22, &[1, 3, 1, 15, 13, 25]),
    (6, 25, &[1, 1, 5, 5, 19, 61]),
    (7, 1, &[1, 3, 7, 11, 23, 15, 103]),
    (7, 4, &[1, 3, 7, 13, 13, 15, 69]),
    (7, 7, &[1, 1, 3, 13, 7, 35, 63]),
    (7, 8, &[1, 3, 5, 9, 1, 25, 53]),
    (7, 14, &[1, 3, 1, 13, 9, 35, 107]),
    (7, 19, &[1, 3, 1, 5, 27, 61, 31]),
    (7, 21, &[1, 1, 5, 11, 19, 41, 61]),
    (7, 28, &[1, 3, 5, 3, 3, 13, 69]),
    (7, 31, &[1, 1, 7, 13, 1, 19, 1]),
    (7, 32, &[1, 3, 7, 5, 13, 19, 59]),
    (7, 37, &[1, 1, 3, 9, 25, 29, 41]),
    (7, 41, &[1, 3, 5, 13, 23, 1, 55]),
    (7, 42, &[1, 3, 7, 3, 13, 59, 17]),
    (7, 50, &[1, 3, 1, 3, 5, 53, 69]),
    (7, 55, &[1, 1, 5, 5, 23, 33, 13]),
    (7, 56, &[1, 1, 7, 7, 1, 61, 123]),
    (7, 59, &[1, 1, 7, 9, 13, 61, 49]),
    (7, 62, &[1, 3, 3, 5, 3, 55, 33]),
    (8, 14, &[1, 3, 1, 15, 31, 13, 49, 245]),
    (8, 21, &[1, 3, 5, 15, 31, 59, 63, 97]),
    (8, 22, &[1, 3, 1, 11, 11, 11, 77, 249]),
    (8, 38, &[1, 3, 1, 11, 27, 43, 71, 9]),
    (8, 47, &[1, 1, 7, 15, 21, 11, 81, 45]),
    (8, 49, &[1, 3, 7, 3, 25, 31, 65, 79]),
    (8, 50, &[1, 3, 1, 1, 19, 11, 3, 205]),
    (8, 52, &[1, 1, 5, 9, 19, 21, 29, 157]),
    (8, 56, &[1, 3, 7, 11, 1, 33, 89, 185]),
    (8, 67, &[1, 3, 3, 3, 15, 9, 79, 71]),
    (8, 70, &[1, 3, 7, 11, 15, 39, 119, 27]),
    (8, 84, &[1, 1, 3, 1, 11, 31, 97, 225]),
    (8, 97, &[1, 1, 1, 3, 23, 43, 57, 177]),
    (8, 103, &[1, 3, 7, 7, 17, 17, 37, 71]),
    (8, 115, &[1, 3, 1, 5, 27, 63, 123, 213]),
    (8, 122, &[1, 1, 3, 5, 11, 43, 53, 133]),
    (9, 8, &[1, 3, 5, 5, 29, 17, 47, 173, 479]),
    (9, 13, &[1, 3, 3, 11, 3, 1, 109, 9, 69]),
    (9, 16, &[1, 1, 1, 5, 17, 39, 23, 5, 343]),
    (9, 22, &[1, 3, 1, 5, 25, 15, 31, 103, 499]),
    (9, 25, &[1, 1, 1, 11, 11, 17, 63, 105, 183]),
    (9, 44, &[1, 1, 5, 11, 9, 29, 97, 231, 363]),
    (9, 47, &[1, 1, 5, 15, 19, 45, 41, 7, 383]),
    (9, 52, &[1, 3, 7, 7, 31, 19, 83, 137, 221]),
    (9, 55, &[1, 1, 1, 3, 23, 15, 111, 223, 83]),
    (9, 59, &[1, 1, 5, 13, 31, 15, 55, 25, 161]),
    (9, 62, &[1, 1, 3, 13, 25, 47, 39, 87, 257]),
    (9, 67, &[1, 1, 1, 11, 21, 53, 125, 249, 293]),
    (9, 74, &[1, 1, 7, 11, 11, 7, 57, 79, 323]),
    (9, 81, &[1, 1, 5, 5, 17, 13, 81, 3, 131]),
    (9, 82, &[1, 1, 7, 13, 23, 7, 65, 251, 475]),
    (9, 87, &[1, 3, 5, 1, 9, 43, 3, 149, 11]),
    (9, 91, &[1, 1, 3, 13, 31, 13, 13, 255, 487]),
    (9, 94, &[1, 3, 3, 1, 5, 63, 89, 91, 127]),
    (9, 103, &[1, 1, 3, 3, 1, 19, 123, 127, 237]),
    (9, 104, &[1, 1, 5, 7, 23, 31, 37, 243, 289]),
    (9, 109, &[1, 1, 5, 11, 17, 53, 117, 183, 491]),
    (9, 122, &[1, 1, 1, 5, 1, 13, 13, 209, 345]),
    (9, 124, &[1, 1, 3, 15, 1, 57, 115, 7, 33]),
    (9, 137, &[1, 3, 1, 11, 7, 43, 81, 207, 175]),
    (9, 138, &[1, 3, 1, 1, 15, 27, 63, 255, 49]),
    (9, 143, &[1, 3, 5, 3, 27, 61, 105, 171, 305]),
    (9, 145, &[1, 1, 5, 3, 1, 3, 57, 249, 149]),
    (9, 152, &[1, 1, 3, 5, 5, 57, 15, 13, 159]),
    (9, 157, &[1, 1, 1, 11, 7, 11, 105, 141, 225]),
    (9, 167, &[1, 3, 3, 5, 27, 59, 121, 101, 271]),
    (9, 173, &[1, 3, 5, 9, 11, 49, 51, 59, 115]),
    (9, 176, &[1, 1, 7, 1, 23, 45, 125, 71, 419]),
    (9, 181, &[1, 1, 3, 5, 23, 5, 105, 109, 75]),
    (9, 182, &[1, 1, 7, 15, 7, 11, 67, 121, 453]),
    (9, 185, &[1, 3, 7, 3, 9, 13, 31, 27, 449]),
    (9, 191, &[1, 3, 1, 15, 19, 39, 39, 89, 15]),
    (9, 194, &[1, 1, 1, 1, 1, 33, 73, 145, 379]),
    (9, 199, &[1, 3, 1, 15, 15, 43, 29, 13, 483]),
    (9, 218, &[1, 1, 7, 3, 19, 27, 85, 131, 431]),
    (9, 220, &[1, 3, 3, 3, 5, 35, 23, 195, 349]),
    (9, 227, &[1, 3, 3, 7, 9, 27, 39, 59, 297]),
    (9, 229, &[1, 1, 3, 9, 11, 17, 13, 241, 157]),
    (9, 230, &[1, 3, 7, 15, 25, 57, 33, 189, 213]),
    (9, 234, &[1, 1, 7, 1, 9, 55, 73, 83, 217]),
    (9, 236, &[1, 3, 3, 13, 19, 27, 23, 113, 249]),
    (9, 241, &[1, 3, 5, 3, 23, 43, 3, 253, 479]),
    (9, 244, &[1, 1, 5, 5, 11, 5, 45, 117, 217]),
];

/// The 32 direction numbers `v_1 … v_32` of dimension `dim` (0-based), as 32-bit fractions.
fn directions(dim: usize) -> [u32; 32] {
    let mut v = [0u32; 32];
    if dim == 0 {
        for (k, vk) in v.iter_mut().enumerate() {
            *vk = 1u32 << (31 - k);
        }
        return v;
    }
    let (s, a, m) = JOE_KUO[dim - 1];
    let s = s as usize;
    for k in 0..s.min(32) {
        v[k] = m[k] << (31 - k);
    }
    for k in s..32 {
        let mut x = v[k - s] ^ (v[k - s] >> s);
        for l in 1..s {
            if (a >> (s - 1 - l)) & 1 == 1 {
                x ^= v[k - l];
            }
        }
        v[k] = x;
    }
    v
}

/// A Sobol sequence of `dims` dimensions, optionally scrambled (one key per dimension).
#[derive(Debug, Clone)]
pub struct Sobol {
    dirs: Vec<[u32; 32]>,
    keys: Option<Vec<u32>>,
}

impl Sobol {
    /// The unscrambled sequence (for checks against published values).
    pub fn plain(dims: usize) -> Result<Sobol, String> {
        if dims == 0 || dims > MAX_DIMS {
            return Err(format!(
                "a Sobol sequence has 1..={MAX_DIMS} dimensions (asked for {dims})"
            ));
        }
        Ok(Sobol {
            dirs: (0..dims).map(directions).collect(),
            keys: None,
        })
    }

    /// The sequence scrambled by keys derived from `seed`.
    pub fn scrambled(dims: usize, seed: u64) -> Result<Sobol, String> {
        let mut s = Sobol::plain(dims)?;
        s.keys = Some(
            (0..dims)
                .map(|j| key(&[TAG_SOBOL, seed, j as u64]) as u32)
                .collect(),
        );
        Ok(s)
    }

    pub fn dims(&self) -> usize {
        self.dirs.len()
    }

    /// Coordinate `j` of point `i` as a 32-bit fraction (scrambled if keyed).
    pub fn bits(&self, i: u32, j: usize) -> u32 {
        let v = &self.dirs[j];
        let mut x = 0u32;
        let mut rest = i;
        while rest != 0 {
            let k = rest.trailing_zeros() as usize;
            x ^= v[k];
            rest &= rest - 1;
        }
        match &self.keys {
            None => x,
            Some(keys) => owen_scramble(x, keys[j]),
        }
    }

    /// Coordinate `j` of point `i` in (0, 1): the centre of its 2^−32 cell.
    pub fn unit(&self, i: u32, j: usize) -> f64 {
        (self.bits(i, j) as f64 + 0.5) * (1.0 / MAX_POINTS as f64)
    }
}

/// Nested uniform (Owen) scrambling of a 32-bit fraction by Burley's hash.
fn owen_scramble(x: u32, seed: u32) -> u32 {
    let mut x = x.reverse_bits();
    x ^= x.wrapping_mul(0x3d20_adea);
    x = x.wrapping_add(seed);
    x = x.wrapping_mul((seed >> 16) | 1);
    x ^= x.wrapping_mul(0x0552_6c56);
    x ^= x.wrapping_mul(0x53a2_2864);
    x.reverse_bits()
}

/// Why a sample count that is not a power of two is worse for a Sobol design, or `None`.
pub fn count_warning(what: &str, n: usize) -> Option<String> {
    if n.is_power_of_two() {
        return None;
    }
    let lo = 1usize << (usize::BITS - 1 - n.leading_zeros());
    Some(format!(
        "{what} = {n} is not a power of two: only the first 2^m points of a Sobol sequence \
         are balanced (one point per cell of 1/2^m in each parameter), so {n} points keep \
         less than that balance and the estimates converge more slowly; use {lo} or {}",
        lo * 2
    ))
}

/// The `n × dists.len()` matrix of a scrambled Sobol sample: the `v`-th non-fixed parameter
/// uses dimension `v`, mapped through its inverse CDF; fixed parameters keep their value.
pub fn sobol_matrix(dists: &[Dist], n: usize, seed: u64) -> Result<Vec<Vec<f64>>, String> {
    let varying: Vec<usize> = (0..dists.len()).filter(|&j| !dists[j].is_fixed()).collect();
    check_count(n as u64)?;
    let seq = Sobol::scrambled(varying.len().max(1), seed)?;
    Ok((0..n)
        .map(|i| {
            let mut row: Vec<f64> = dists.iter().map(fixed_value).collect();
            for (v, &j) in varying.iter().enumerate() {
                row[j] = dists[j].inverse_cdf(seq.unit(i as u32, v));
            }
            row
        })
        .collect())
}

fn fixed_value(d: &Dist) -> f64 {
    match *d {
        Dist::Fixed(v) => v,
        _ => f64::NAN,
    }
}

fn check_count(n: u64) -> Result<(), String> {
    if n > MAX_POINTS {
        Err(format!(
            "a Sobol sequence has at most 2^32 points (asked for {n})"
        ))
    } else {
        Ok(())
    }
}

/// Which matrix of the Saltelli design a row belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Matrix {
    A,
    B,
    /// `A_B^(i)`: `A` with the column of varying parameter `i` (0-based) from `B`.
    AB(usize),
}

impl std::fmt::Display for Matrix {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Matrix::A => f.write_str("A"),
            Matrix::B => f.write_str("B"),
            Matrix::AB(i) => write!(f, "AB_{}", i + 1),
        }
    }
}

/// Row `r` of a Saltelli design with `d` varying parameters: (matrix, base row).
pub fn design_row(r: usize, d: usize) -> (Matrix, usize) {
    let (k, m) = (r / (d + 2), r % (d + 2));
    let mat = match m {
        0 => Matrix::A,
        m if m == d + 1 => Matrix::B,
        m => Matrix::AB(m - 1),
    };
    (mat, k)
}

/// The position of `(matrix, base row)` in the design (inverse of [`design_row`]).
pub fn design_index(mat: Matrix, k: usize, d: usize) -> usize {
    k * (d + 2)
        + match mat {
            Matrix::A => 0,
            Matrix::AB(i) => i + 1,
            Matrix::B => d + 1,
        }
}

/// The Saltelli design of `n_base` base rows over the non-fixed parameters of `dists`
/// (`d` of them, needing `2d ≤ MAX_DIMS`): `n_base·(d + 2)` rows, see the module docs.
pub fn saltelli_design(dists: &[Dist], n_base: usize, seed: u64) -> Result<Vec<Vec<f64>>, String> {
    let varying: Vec<usize> = (0..dists.len()).filter(|&j| !dists[j].is_fixed()).collect();
    let d = varying.len();
    if d == 0 {
        return Err("a Saltelli design needs at least one varying parameter".into());
    }
    check_count(n_base as u64)?;
    let seq = Sobol::scrambled(2 * d, seed)?;
    let base: Vec<f64> = dists.iter().map(fixed_value).collect();
    let mut rows = Vec::with_capacity(n_base * (d + 2));
    for k in 0..n_base {
        let i = k as u32;
        let a: Vec<f64> = varying
            .iter()
            .enumerate()
            .map(|(v, &j)| dists[j].inverse_cdf(seq.unit(i, v)))
            .collect();
        let b: Vec<f64> = varying
            .iter()
            .enumerate()
            .map(|(v, &j)| dists[j].inverse_cdf(seq.unit(i, d + v)))
            .collect();
        let make = |cols: &dyn Fn(usize) -> f64| {
            let mut row = base.clone();
            for (v, &j) in varying.iter().enumerate() {
                row[j] = cols(v);
            }
            row
        };
        rows.push(make(&|v| a[v]));
        for swap in 0..d {
            rows.push(make(&|v| if v == swap { b[v] } else { a[v] }));
        }
        rows.push(make(&|v| b[v]));
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// Point `n` in Joe–Kuo's (Gray-code) order.
    fn gray(seq: &Sobol, n: u32, j: usize) -> f64 {
        seq.bits(n ^ (n >> 1), j) as f64 / MAX_POINTS as f64
    }

    #[test]
    fn unscrambled_points_equal_the_published_joe_kuo_values() {
        // The first points of new-joe-kuo-6.21201 in its generator's order (as printed by
        // scipy.stats.qmc.Sobol(d, scramble=False), which uses the same numbers).
        let seq = Sobol::plain(3).unwrap();
        let dim1 = [
            0.0, 0.5, 0.75, 0.25, 0.375, 0.875, 0.625, 0.125, 0.1875, 0.6875,
        ];
        let dim2 = [0.0, 0.5, 0.25, 0.75, 0.375, 0.875, 0.125, 0.625];
        let dim3 = [
            0.0, 0.5, 0.25, 0.75, 0.625, 0.125, 0.875, 0.375, 0.9375, 0.4375,
        ];
        for (n, &x) in dim1.iter().enumerate() {
            assert_eq!(gray(&seq, n as u32, 0), x, "dim 1 point {n}");
        }
        for (n, &x) in dim2.iter().enumerate() {
            assert_eq!(gray(&seq, n as u32, 1), x, "dim 2 point {n}");
        }
        for (n, &x) in dim3.iter().enumerate() {
            assert_eq!(gray(&seq, n as u32, 2), x, "dim 3 point {n}");
        }
        // The table's rows are well formed: degree s, a < 2^(s−1), odd m_k < 2^k.
        assert_eq!(JOE_KUO.len() + 1, MAX_DIMS);
        for (r, &(s, a, m)) in JOE_KUO.iter().enumerate() {
            assert_eq!(m.len(), s as usize, "row {r}");
            assert!(a < 1 << (s - 1).max(1), "row {r}");
            for (k, &mk) in m.iter().enumerate() {
                assert!(mk % 2 == 1 && mk < 1 << (k + 1), "row {r} m_{}", k + 1);
            }
        }
    }

    /// Every dyadic interval of length 2^−m of every coordinate holds exactly one of the
    /// first 2^m points: unscrambled, and scrambled with several seeds.
    #[test]
    fn power_of_two_prefixes_are_balanced_in_every_dimension() {
        let m = 10;
        let n = 1u32 << m;
        for seq in [
            Sobol::plain(MAX_DIMS).unwrap(),
            Sobol::scrambled(MAX_DIMS, 0).unwrap(),
            Sobol::scrambled(MAX_DIMS, 12345).unwrap(),
        ] {
            for j in 0..seq.dims() {
                let mut seen = vec![0u8; n as usize];
                for i in 0..n {
                    seen[(seq.bits(i, j) >> (32 - m)) as usize] += 1;
                }
                assert!(seen.iter().all(|&c| c == 1), "dimension {j}");
            }
        }
        // At 2^20 points too (the sample count the design must reach).
        let seq = Sobol::scrambled(40, 7).unwrap();
        let mut seen = vec![false; 1 << 20];
        for i in 0..1u32 << 20 {
            let c = (seq.bits(i, 39) >> 12) as usize;
            assert!(!seen[c], "point {i}");
            seen[c] = true;
        }
        // Dimensions 1 and 2 form a (0, m, 2)-net: each elementary box 2^−a × 2^−(m−a)
        // holds one point.
        let seq = Sobol::scrambled(2, 99).unwrap();
        let m = 8;
        for a in 0..=m {
            let mut seen = vec![0u8; 1 << m];
            for i in 0..1u32 << m {
                let x = seq.bits(i, 0) >> (32 - a.max(1));
                let x = if a == 0 { 0 } else { x };
                let y = if a == m {
                    0
                } else {
                    seq.bits(i, 1) >> (32 - (m - a))
                };
                seen[((x << (m - a)) | y) as usize] += 1;
            }
            assert!(seen.iter().all(|&c| c == 1), "a = {a}");
        }
    }

    /// Kolmogorov–Smirnov against U(0, 1) on a count that is not a power of two: each
    /// scrambled coordinate passes at the 1 % level (critical value 1.63/√n).
    #[test]
    fn scrambled_coordinates_are_uniform() {
        let n = 1000;
        let seq = Sobol::scrambled(40, 2024).unwrap();
        for j in 0..seq.dims() {
            let mut u: Vec<f64> = (0..n).map(|i| seq.unit(i as u32, j)).collect();
            assert!(u.iter().all(|&x| x > 0.0 && x < 1.0));
            u.sort_by(f64::total_cmp);
            let d = u
                .iter()
                .enumerate()
                .map(|(i, &x)| (x - i as f64 / n as f64).max((i + 1) as f64 / n as f64 - x))
                .fold(0.0, f64::max);
            assert!(d < 1.63 / (n as f64).sqrt(), "dimension {j}: D = {d}");
        }
    }

    /// Exact star discrepancy of 2-D points (all anchored boxes with corners at the points'
    /// coordinates and 1, open and closed).
    fn star_discrepancy_2d(p: &[(f64, f64)]) -> f64 {
        let n = p.len() as f64;
        let mut xs: Vec<f64> = p.iter().map(|q| q.0).chain([1.0]).collect();
        let mut ys: Vec<f64> = p.iter().map(|q| q.1).chain([1.0]).collect();
        xs.sort_by(f64::total_cmp);
        ys.sort_by(f64::total_cmp);
        let mut worst = 0.0f64;
        for &x in &xs {
            for &y in &ys {
                let open = p.iter().filter(|q| q.0 < x && q.1 < y).count() as f64;
                let closed = p.iter().filter(|q| q.0 <= x && q.1 <= y).count() as f64;
                let vol = x * y;
                worst = worst.max(vol - open / n).max(closed / n - vol);
            }
        }
        worst
    }

    #[test]
    fn lower_star_discrepancy_than_random_points() {
        let n = 256;
        let mut rng = StdRng::seed_from_u64(5);
        for seed in [1, 2, 3] {
            let seq = Sobol::scrambled(4, seed).unwrap();
            // Dimensions 3 and 4 (not the trivially good first pair).
            let sob: Vec<(f64, f64)> = (0..n).map(|i| (seq.unit(i, 2), seq.unit(i, 3))).collect();
            let rnd: Vec<(f64, f64)> = (0..n).map(|_| (rng.random(), rng.random())).collect();
            let (ds, dr) = (star_discrepancy_2d(&sob), star_discrepancy_2d(&rnd));
            assert!(
                ds < 0.5 * dr,
                "seed {seed}: Sobol D* = {ds}, random D* = {dr}"
            );
            assert!(ds < 0.03, "seed {seed}: D* = {ds}");
        }
        // The discrepancy estimate itself: one point at the centre has D* = 0.75.
        assert!((star_discrepancy_2d(&[(0.5, 0.5)]) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn points_are_a_function_of_seed_index_and_dimension() {
        let a = Sobol::scrambled(6, 42).unwrap();
        let b = Sobol::scrambled(6, 42).unwrap();
        let c = Sobol::scrambled(6, 43).unwrap();
        let wide = Sobol::scrambled(30, 42).unwrap();
        for i in [0u32, 1, 2, 1000, (1 << 20) + 3, u32::MAX] {
            for j in 0..6 {
                assert_eq!(a.bits(i, j), b.bits(i, j));
                assert_eq!(
                    a.bits(i, j),
                    wide.bits(i, j),
                    "more dimensions, same points"
                );
                assert_ne!(a.bits(i, j), c.bits(i, j));
            }
        }
        assert!(Sobol::plain(0).is_err());
        assert!(Sobol::scrambled(MAX_DIMS + 1, 1)
            .unwrap_err()
            .contains("1..=100"));
        // Scrambling is a bijection of each coordinate (nested: it preserves the net).
        let mut seen = std::collections::HashSet::new();
        for x in 0..1u32 << 16 {
            assert!(seen.insert(owen_scramble(x << 16, 77) >> 16));
        }
    }

    #[test]
    fn warns_for_counts_that_are_not_powers_of_two() {
        assert_eq!(count_warning("n", 1024), None);
        assert_eq!(count_warning("n", 1), None);
        let w = count_warning("monte_carlo.samples", 1000).unwrap();
        assert!(
            w.contains("monte_carlo.samples = 1000 is not a power of two"),
            "{w}"
        );
        assert!(w.contains("use 512 or 1024"), "{w}");
    }

    #[test]
    fn saltelli_design_rows_swap_one_column_each() {
        let dists = vec![
            Dist::Fixed(0.8),
            Dist::Uniform { lo: 0.0, hi: 1.0 },
            Dist::Normal {
                mean: 1.0,
                sd: 0.1,
                min: None,
                max: None,
            },
            Dist::Uniform { lo: -1.0, hi: 1.0 },
        ];
        let n = 16;
        let rows = saltelli_design(&dists, n, 3).unwrap();
        let d = 3;
        assert_eq!(rows.len(), n * (d + 2));
        let varying = [1, 2, 3];
        for k in 0..n {
            let a = &rows[design_index(Matrix::A, k, d)];
            let b = &rows[design_index(Matrix::B, k, d)];
            assert!(rows.iter().all(|r| r[0] == 0.8));
            for (i, &ji) in varying.iter().enumerate() {
                let ab = &rows[design_index(Matrix::AB(i), k, d)];
                for &j in &varying {
                    let want = if j == ji { b[j] } else { a[j] };
                    assert_eq!(ab[j], want, "k {k} AB_{i} column {j}");
                }
            }
            for &j in &varying {
                assert_ne!(a[j], b[j]);
                assert!(a[j].is_finite() && b[j].is_finite());
            }
        }
        for r in 0..rows.len() {
            let (m, k) = design_row(r, d);
            assert_eq!(design_index(m, k, d), r);
        }
        assert_eq!(design_row(4, 3), (Matrix::B, 0));
        assert_eq!(design_row(6, 3), (Matrix::AB(0), 1));
        assert_eq!(Matrix::AB(0).to_string(), "AB_1");
        // A prefix of whole base rows is the smaller design.
        let small = saltelli_design(&dists, 5, 3).unwrap();
        assert_eq!(&rows[..small.len()], &small[..]);
        assert!(saltelli_design(&[Dist::Fixed(1.0)], 4, 1).is_err());
    }
}
