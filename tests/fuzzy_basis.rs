//! The normalized firing strengths `ξ(s)` (eq. 20) are a partition of unity for every finite
//! `s`, in f32 and f64, even where every Gaussian underflows (MODEL.md, numerical notes).

use afsmc::control::{fuzzy_basis, GainSpec, NSETS};
use afsmc::real::Real;

/// Check finiteness, non-negativity and `Σ ξ = 1`; return the worst `|Σ − 1|`.
fn check<T: Real + std::fmt::Debug>(s: T, centres: &[T; NSETS], inv_sigma: T, tol: f64) -> f64 {
    let xi = fuzzy_basis(s, centres, inv_sigma);
    let mut sum = 0.0;
    for x in xi {
        let v = x.lane(0);
        assert!(v.is_finite() && v >= 0.0, "ξ({s:?}) = {xi:?}");
        sum += v;
    }
    assert!((sum - 1.0).abs() <= tol, "Σξ({s:?}) = {sum}");
    (sum - 1.0).abs()
}

fn s_values(max: f64) -> Vec<f64> {
    let mut v = vec![
        0.0, 1e-300, -1e-300, 1e-3, -1e-3, 0.02, -0.03, 0.1, 0.3, -0.3, 1.0, 1e3,
    ];
    let mut x = 1e-6;
    while x <= max {
        v.push(x);
        v.push(-x);
        v.push(1.7 * x);
        x *= 10.0;
    }
    v.extend([max, -max, max / 2.0, -max / 7.0]);
    v
}

/// Centres and widths: the project's defaults, Liu's π/6 sets, and extremes of σ.
fn configs() -> Vec<([f64; NSETS], f64)> {
    let d = GainSpec::paper_defaults();
    let liu = [-1.0, -0.5, 0.0, 0.5, 1.0].map(|x| x * std::f64::consts::PI / 6.0);
    vec![
        (d.centres, d.sigma),
        (liu, std::f64::consts::PI / 24.0),
        (d.centres, 1e-6),
        (d.centres, 1e-12),
        (d.centres, 1e3),
    ]
}

#[test]
fn basis_is_a_partition_of_unity_in_f64() {
    let mut worst = 0.0f64;
    for (c, sigma) in configs() {
        for s in s_values(1e300) {
            // Each of the 5 weights is ≤ 1 and exactly one is 1 (the largest exponent is
            // subtracted first): the sum is within a few ulps of 1.
            worst = worst.max(check(s, &c, 1.0 / sigma, 8.0 * f64::EPSILON));
        }
    }
    println!("f64: worst |Σξ − 1| = {worst:.1e}");
}

#[test]
fn basis_is_a_partition_of_unity_in_f32() {
    let mut worst = 0.0f64;
    for (c, sigma) in configs() {
        let c32 = c.map(|x| x as f32);
        for s in s_values(f32::MAX as f64) {
            let s = s as f32;
            worst = worst.max(check(
                s,
                &c32,
                (1.0 / sigma) as f32,
                8.0 * f32::EPSILON as f64,
            ));
        }
        for s in [f32::MAX, -f32::MAX, f32::MAX / 3.0, f32::MIN_POSITIVE] {
            worst = worst.max(check(
                s,
                &c32,
                (1.0 / sigma) as f32,
                8.0 * f32::EPSILON as f64,
            ));
        }
    }
    println!("f32: worst |Σξ − 1| = {worst:.1e}");
}

#[test]
fn far_from_every_centre_the_nearest_end_set_fires() {
    // Where every Gaussian underflows, the ratio of Gaussians still has a limit: the end set
    // on the side of s (NM below, PM above) takes all the weight.
    let d = GainSpec::paper_defaults();
    let inv = 1.0 / d.sigma;
    for s in [1.0, 1e3, 1e6, 1e300] {
        let p = fuzzy_basis(s, &d.centres, inv);
        let n = fuzzy_basis(-s, &d.centres, inv);
        assert_eq!((p[NSETS - 1], n[0]), (1.0, 1.0), "s = ±{s}: {p:?} {n:?}");
    }
    let c32 = d.centres.map(|x| x as f32);
    for s in [1.0f32, 1e6, 1e30, f32::MAX] {
        let p = fuzzy_basis(s, &c32, inv as f32);
        let n = fuzzy_basis(-s, &c32, inv as f32);
        assert_eq!((p[NSETS - 1], n[0]), (1.0, 1.0), "s = ±{s}: {p:?} {n:?}");
    }
    // With σ so small that every exponent overflows (f32: 1/σ = 1e30; f64: 1e200) at an s
    // between the centres, the limit is the nearest set (PS for s = 0.011), not an end set.
    let xi = fuzzy_basis(0.011f32, &c32, 1e30);
    assert_eq!(xi, [0.0, 0.0, 0.0, 1.0, 0.0], "{xi:?}");
    let xi = fuzzy_basis(0.011f64, &d.centres, 1e200);
    assert_eq!(xi, [0.0, 0.0, 0.0, 1.0, 0.0], "{xi:?}");
    // The same limit as the unclipped formula where it still works (1/σ = 1e12).
    let xi = fuzzy_basis(0.011f64, &d.centres, 1e12);
    assert_eq!(xi, [0.0, 0.0, 0.0, 1.0, 0.0], "{xi:?}");
    // Between two centres, symmetric sets give symmetric weights; at a centre it fires most.
    let mid = fuzzy_basis(0.01, &d.centres, inv);
    assert!((mid[2] - mid[3]).abs() < 1e-15 && mid[2] > mid[1] && mid[3] > mid[4]);
    let at = fuzzy_basis(0.0, &d.centres, inv);
    assert!(at[2] > at[1] && (at[1] - at[3]).abs() < 1e-16 && (at[0] - at[4]).abs() < 1e-16);
}

/// Lane `i` of a 16-lane pack built from `f32` values.
fn pack16(xs: &[f32]) -> afsmc::real::f32x16 {
    afsmc::real::f32x16::from(<[f32; 16]>::try_from(xs).unwrap())
}

#[test]
fn lane_exp_of_the_softmax_matches_wide_and_f64() {
    use afsmc::real::{f32x16, f32x8};
    // Every f32 step of 2⁻¹⁰ over [−90, 0] and the edges: bit-identical to wide's full `exp`
    // where the result is normal, within 2 ulp of the f64 exp, 0 below −87, NaN for NaN.
    let mut xs: Vec<f32> = (0..=90 * 1024).map(|i| -(i as f32) / 1024.0).collect();
    xs.extend([
        -0.0,
        -1e-30,
        -87.0,
        -87.000_01,
        -86.999_99,
        -1e30,
        f32::NEG_INFINITY,
    ]);
    while xs.len() % 16 != 0 {
        xs.push(-1.5);
    }
    let mut worst_ulp = 0.0f64;
    for chunk in xs.chunks(16) {
        let v = pack16(chunk);
        let lean = v.exp_nonpos().to_array();
        let full = f32x16::exp(v).to_array();
        let half: [f32; 8] = chunk[..8].try_into().unwrap();
        let narrow = f32x8::from(half).exp_nonpos().to_array();
        for (l, &x) in chunk.iter().enumerate() {
            if l < 8 {
                assert_eq!(
                    narrow[l].to_bits(),
                    lean[l].to_bits(),
                    "f32x8 vs f32x16 at {x}"
                );
            }
            if x < -87.0 {
                assert_eq!(lean[l], 0.0, "exp({x})");
                continue;
            }
            assert_eq!(
                lean[l].to_bits(),
                full[l].to_bits(),
                "lean vs wide exp at {x}"
            );
            let exact = (x as f64).exp();
            let ulp = (lean[l] as f64 - exact).abs() / (exact * f32::EPSILON as f64);
            worst_ulp = worst_ulp.max(ulp);
        }
    }
    assert!(worst_ulp <= 2.0, "worst {worst_ulp} ulp");
    assert_eq!(f32x16::splat(0.0).exp_nonpos().to_array()[0], 1.0);
    assert!(f32x16::splat(f32::NAN).exp_nonpos().to_array()[0].is_nan());
    println!("lane exp on [−87, 0]: worst {worst_ulp:.2} ulp of e^x (f32 ulp)");
}

#[test]
fn lane_basis_matches_the_scalar_basis() {
    // The SIMD basis (lane exp) and the scalar f32 basis (libm exp) differ by rounding only.
    let d = GainSpec::paper_defaults();
    let c32 = d.centres.map(|x| x as f32);
    let inv = (1.0 / d.sigma) as f32;
    let cw = c32.map(afsmc::real::f32x16::splat);
    let mut s: Vec<f32> = (0..=4000).map(|i| -0.2 + i as f32 * 1e-4).collect();
    s.extend([1.0, -1.0, 1e6, -1e30, f32::MAX, 0.011]);
    while s.len() % 16 != 0 {
        s.push(0.0);
    }
    let mut worst = 0.0f64;
    for chunk in s.chunks(16) {
        let xi = fuzzy_basis(pack16(chunk), &cw, afsmc::real::f32x16::splat(inv));
        for (l, &x) in chunk.iter().enumerate() {
            let sc = fuzzy_basis(x, &c32, inv);
            for j in 0..NSETS {
                worst = worst.max((xi[j].lane(l) - sc[j] as f64).abs());
            }
        }
    }
    assert!(worst <= 4.0 * f32::EPSILON as f64, "worst |Δξ| = {worst:e}");
    println!("lanes vs scalar f32 basis: worst |Δξ| = {worst:.1e}");
}
