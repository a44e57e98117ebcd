//! The normalized firing strengths `ξ(s)` (eq. 20) are a partition of unity for every finite
//! `s`, in f32 and f64, even where every Gaussian underflows (README.md, Model, numerical notes).

use afsmc::control::{fuzzy_basis, GainSpec, NSETS};
use afsmc::real::Real;

// The lane functions are checked on the portable lanes; tests/lanes.rs checks that every
// lane type this CPU runs gives their bits.
#[allow(non_camel_case_types)]
type f32x8 = afsmc::real::Portable<8>;
#[allow(non_camel_case_types)]
type f32x16 = afsmc::real::Portable<16>;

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
fn pack16(xs: &[f32]) -> f32x16 {
    f32x16::from(<[f32; 16]>::try_from(xs).unwrap())
}

/// A lane function on a chunk of 16 values at both widths: f32x8 on the first half must give
/// f32x16's bits. Returns the f32x16 results.
fn at_both_widths(
    chunk: &[f32],
    wide16: impl Fn(f32x16) -> f32x16,
    wide8: impl Fn(f32x8) -> f32x8,
) -> [f32; 16] {
    let v16 = wide16(pack16(chunk)).to_array();
    let half: [f32; 8] = chunk[..8].try_into().unwrap();
    let v8 = wide8(f32x8::from(half)).to_array();
    for l in 0..8 {
        assert_eq!(
            v8[l].to_bits(),
            v16[l].to_bits(),
            "f32x8 vs f32x16 at {}",
            chunk[l]
        );
    }
    v16
}

#[test]
fn lane_exp2_of_the_factorized_basis_is_within_2_ulp() {
    // Every f32 step of 2⁻¹² over [−130, 0], every half-integer neighbourhood (where the
    // rounding of r changes) and the edges: within 2 ulp of the f64 exp2 where the result is
    // normal, held at 2⁻¹²⁶ below −126 (never subnormal), exactly 1 at 0, NaN for NaN,
    // f32x8 = f32x16 bit for bit, and the scalar path the same clamp.
    let mut xs: Vec<f32> = (0..=130 * 4096).map(|i| -(i as f32) / 4096.0).collect();
    for k in 0..=260 {
        let h = -(k as f32) * 0.5;
        xs.extend([
            h,
            f32::from_bits(h.to_bits() + 1),
            f32::from_bits(h.to_bits().max(1) - 1),
        ]);
    }
    xs.extend([
        -0.0,
        -1e-30,
        -126.0,
        -126.000_01,
        -125.999_99,
        -1e30,
        f32::NEG_INFINITY,
    ]);
    xs.retain(|x| *x <= 0.0);
    while !xs.len().is_multiple_of(16) {
        xs.push(-1.5);
    }
    let mut worst_ulp = 0.0f64;
    for chunk in xs.chunks(16) {
        let lean = at_both_widths(chunk, |v| v.exp2_nonpos(), |v| v.exp2_nonpos());
        for (l, &x) in chunk.iter().enumerate() {
            if x < -126.0 {
                assert_eq!(lean[l], f32::MIN_POSITIVE, "exp2({x}) is held at 2^-126");
                continue;
            }
            let exact = (x as f64).exp2();
            let ulp = (lean[l] as f64 - exact).abs() / (exact * f32::EPSILON as f64);
            worst_ulp = worst_ulp.max(ulp);
        }
    }
    assert!(worst_ulp <= 2.0, "worst {worst_ulp} ulp");
    assert_eq!(f32x16::splat(0.0).exp2_nonpos().to_array()[0], 1.0);
    assert_eq!(f32x16::splat(-3.0).exp2_nonpos().to_array()[0], 0.125);
    assert!(f32x16::splat(f32::NAN).exp2_nonpos().to_array()[0].is_nan());
    assert!(f32::NAN.exp2_nonpos().is_nan());
    assert_eq!((-1e30f32).exp2_nonpos(), f32::MIN_POSITIVE);
    assert_eq!(
        f32x16::splat(f32::NEG_INFINITY).exp2_nonpos().to_array()[0],
        f32::MIN_POSITIVE
    );
    println!("lane exp2 on [−126, 0]: worst {worst_ulp:.2} ulp of 2^x (f32 ulp)");
}

#[test]
fn lane_exp_of_the_softmax_is_within_2_ulp_of_f64() {
    // Every f32 step of 2⁻¹⁰ over [−90, 0] and the edges: within 2 ulp of the f64 exp where
    // the result is normal, 0 below −87, NaN for NaN.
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
    while !xs.len().is_multiple_of(16) {
        xs.push(-1.5);
    }
    let mut worst_ulp = 0.0f64;
    for chunk in xs.chunks(16) {
        let lean = at_both_widths(chunk, |v| v.exp_nonpos(), |v| v.exp_nonpos());
        for (l, &x) in chunk.iter().enumerate() {
            if x < -87.0 {
                assert_eq!(lean[l], 0.0, "exp({x})");
                continue;
            }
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
    let cw = c32.map(f32x16::splat);
    let mut s: Vec<f32> = (0..=4000).map(|i| -0.2 + i as f32 * 1e-4).collect();
    s.extend([1.0, -1.0, 1e6, -1e30, f32::MAX, 0.011]);
    while !s.len().is_multiple_of(16) {
        s.push(0.0);
    }
    let mut worst = 0.0f64;
    for chunk in s.chunks(16) {
        let xi = fuzzy_basis(pack16(chunk), &cw, f32x16::splat(inv));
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

// ---------------------------------------------------------------------------------------
// The factorized basis of equally spaced sets (`fuzzy_basis_equal`, one exp).

use afsmc::control::{fuzzy_basis_equal, fuzzy_weights, Gains, FZ_DELTA2_MAX};
use afsmc::model::ArmParams;

/// The paper's gains with width `sigma` and centres `scale ×` the defaults.
fn spec(sigma: f64, scale: f64) -> GainSpec {
    let mut g = GainSpec::paper_defaults();
    g.sigma = sigma;
    g.centres = g.centres.map(|c| c * scale);
    g
}

fn gains<T: Real>(g: &GainSpec) -> Gains<T> {
    g.to(ArmParams::paper().dyn_coeffs().to())
}

/// The definition, eq. 20, in f64 without any rearrangement: `μ_l / Σ μ` of the Gaussians
/// (only where they do not underflow).
fn exact(s: f64, centres: &[f64; NSETS], sigma: f64) -> [f64; NSETS] {
    let mu = centres.map(|c| (-((s - c) / sigma).powi(2)).exp());
    let sum: f64 = mu.iter().sum();
    mu.map(|m| m / sum)
}

#[test]
fn which_basis_a_controller_uses() {
    // Equally spaced with (h/σ)² ≤ 4: the factorized path; otherwise the general softmax.
    assert_eq!(GainSpec::paper_defaults().equal_spacing(), Some(0.02));
    assert!(spec(0.01, 1.0).equal_spacing().is_some()); // δ = 2, the edge
    assert_eq!(spec(0.0099, 1.0).equal_spacing(), None); // δ² = 4.08 > FZ_DELTA2_MAX
    assert!(spec(0.08, 0.5).equal_spacing().is_some()); // δ = 1/8
    let mut uneven = GainSpec::paper_defaults();
    uneven.centres = [-0.05, -0.02, 0.0, 0.02, 0.04];
    assert_eq!(uneven.equal_spacing(), None);
    let liu = [-1.0, -0.5, 0.0, 0.5, 1.0].map(|x| x * std::f64::consts::PI / 6.0);
    let mut g = GainSpec::paper_defaults();
    g.centres = liu;
    g.sigma = std::f64::consts::PI / 12.0;
    assert!(g.equal_spacing().is_some(), "π/6 steps are equal to 1e-9 h");
    assert_eq!(gains::<f64>(&GainSpec::paper_defaults()).fz_fast, 1.0);
    assert_eq!(gains::<f64>(&uneven).fz_fast, 0.0);
    // The constants: δ = 1 for the paper's sets.
    let g = gains::<f64>(&GainSpec::paper_defaults());
    assert!((g.fz_rate - 2.0 * 0.02 / (0.02 * 0.02) * std::f64::consts::LOG2_E).abs() < 1e-9);
    assert!((g.fz_c1 - 3f64.exp()).abs() < 1e-12 && (g.fz_c2 - 4f64.exp()).abs() < 1e-12);
    let _ = FZ_DELTA2_MAX;
}

#[test]
fn equal_basis_is_the_gaussian_ratio_in_f64() {
    // Against the definition over the span ± 8σ, for δ from 1/8 to 2: the factorization is
    // exact algebra, so only rounding (and the flushed weights, < 2e-12) remain.
    let mut worst = 0.0f64;
    for (sigma, scale) in [
        (0.02, 1.0),
        (0.01, 1.0),
        (0.08, 0.5),
        (0.03, 2.0),
        (0.013, 1.0),
    ] {
        let g = spec(sigma, scale);
        let g64 = gains::<f64>(&g);
        assert_eq!(g64.fz_fast, 1.0);
        let lo = g.centres[0] - 8.0 * sigma;
        let hi = g.centres[NSETS - 1] + 8.0 * sigma;
        for i in 0..=20_000 {
            let s = lo + (hi - lo) * i as f64 / 20_000.0;
            let want = exact(s, &g.centres, sigma);
            let got = fuzzy_weights(s, &g64);
            let general = fuzzy_basis(s, &g64.centres, g64.inv_sigma);
            for l in 0..NSETS {
                let d = (got[l] - want[l]).abs();
                worst = worst.max(d);
                assert!(d <= 1e-11, "σ={sigma} s={s}: {got:?} vs {want:?}");
                assert!((general[l] - want[l]).abs() <= 1e-11);
            }
        }
    }
    println!("equal-spacing basis vs the Gaussian ratio (f64): worst |Δξ| = {worst:.1e}");
}

#[test]
fn equal_basis_in_f32_and_lanes() {
    let g = GainSpec::paper_defaults();
    let g32 = gains::<f32>(&g);
    let g8 = gains::<f32x8>(&g);
    let g16 = gains::<f32x16>(&g);
    let mut s: Vec<f32> = (0..=8000).map(|i| -0.25 + i as f32 * 6.25e-5).collect();
    s.extend([1.0, -1.0, 1e6, -1e30, f32::MAX, -f32::MAX, 0.011, -0.0, 0.0]);
    while !s.len().is_multiple_of(16) {
        s.push(0.0);
    }
    let (mut w32, mut wl) = (0.0f64, 0.0f64);
    for chunk in s.chunks(16) {
        let x16 = fuzzy_weights(pack16(chunk), &g16);
        let lo: [f32; 8] = chunk[..8].try_into().unwrap();
        let hi: [f32; 8] = chunk[8..].try_into().unwrap();
        let x8 = [
            fuzzy_weights(f32x8::from(lo), &g8),
            fuzzy_weights(f32x8::from(hi), &g8),
        ];
        for (l, &x) in chunk.iter().enumerate() {
            let sc = fuzzy_weights(x, &g32);
            let want = exact(x as f64, &g.centres, g.sigma);
            let sum: f32 = sc.iter().sum();
            assert!((sum - 1.0).abs() <= 4.0 * f32::EPSILON, "Σξ({x}) = {sum}");
            for j in 0..NSETS {
                // f32x8 and f32x16: the same bits (same polynomial, same order).
                assert_eq!(
                    x16[j].to_array()[l].to_bits(),
                    x8[l / 8][j].to_array()[l % 8].to_bits(),
                    "widths differ at s = {x}"
                );
                wl = wl.max((x16[j].lane(l) - sc[j] as f64).abs());
                if want[j].is_finite() && x.abs() < 1.0 {
                    w32 = w32.max((sc[j] as f64 - want[j]).abs());
                }
            }
        }
    }
    assert!(
        w32 <= 4.0 * f32::EPSILON as f64,
        "f32 vs definition {w32:e}"
    );
    assert!(wl <= 4.0 * f32::EPSILON as f64, "lanes vs scalar {wl:e}");
    println!("equal-spacing basis: f32 vs definition {w32:.1e}, lanes vs scalar f32 {wl:.1e}");
}

#[test]
fn equal_basis_far_from_the_centres_and_at_the_middle() {
    let g = GainSpec::paper_defaults();
    let g64 = gains::<f64>(&g);
    let g32 = gains::<f32>(&g);
    // Beyond the span the end set on the side of s takes all the weight (no 0/0: W_0 = 1).
    for s in [1.0, 1e3, 1e6, 1e300, f64::MAX] {
        let p = fuzzy_weights(s, &g64);
        let n = fuzzy_weights(-s, &g64);
        assert_eq!((p[NSETS - 1], n[0]), (1.0, 1.0), "s = ±{s}: {p:?} {n:?}");
    }
    for s in [1.0f32, 1e6, 1e30, f32::MAX] {
        let p = fuzzy_weights(s, &g32);
        let n = fuzzy_weights(-s, &g32);
        assert_eq!((p[NSETS - 1], n[0]), (1.0, 1.0), "s = ±{s}: {p:?} {n:?}");
    }
    // Mirror images of s give mirrored weights to the bit; at α_ZO they are symmetric.
    for s in [0.003f64, 0.011, 0.02, 0.037, 0.09] {
        let p = fuzzy_weights(s, &g64);
        let n = fuzzy_weights(-s, &g64);
        for l in 0..NSETS {
            assert_eq!(p[l].to_bits(), n[NSETS - 1 - l].to_bits(), "s = ±{s}");
        }
    }
    let at = fuzzy_basis_equal(0.0, 0.0, g64.fz_rate, g64.fz_c1, g64.fz_c2);
    let e = (-1f64).exp();
    let e4 = (-4f64).exp();
    let sum = 1.0 + 2.0 * e + 2.0 * e4;
    let want = [e4 / sum, e / sum, 1.0 / sum, e / sum, e4 / sum];
    for l in 0..NSETS {
        assert!((at[l] - want[l]).abs() < 1e-15, "{at:?} vs {want:?}");
    }
    // NaN in, NaN out (a diverging plant is caught by the step, not hidden here).
    assert!(fuzzy_weights(f64::NAN, &g64).iter().all(|x| x.is_nan()));
}

#[test]
fn a_pack_mixing_both_bases_keeps_each_lanes_bits() {
    // Lanes 0..8 use the factorized basis (the paper's sets), lanes 8..16 the general one
    // (σ = 0.008: δ² = 6.25 > 4). Each lane of the mixed f32x16 pack has the bits of the
    // f32x8 pack that holds only its kind, and the general lanes the bits of `fuzzy_basis`.
    let fast = GainSpec::paper_defaults();
    let slow = spec(0.008, 1.0);
    assert_eq!(slow.equal_spacing(), None);
    let (f8, s8) = (gains::<f32x8>(&fast), gains::<f32x8>(&slow));
    let mut m16 = gains::<f32x16>(&fast);
    let both = |a: f64, b: f64| {
        let v: Vec<f64> = (0..16).map(|l| if l < 8 { a } else { b }).collect();
        f32x16::from_lanes(&v)
    };
    let (gf, gs) = (gains::<f64>(&fast), gains::<f64>(&slow));
    m16.inv_sigma = both(gf.inv_sigma, gs.inv_sigma);
    m16.fz_fast = both(gf.fz_fast, gs.fz_fast);
    m16.fz_rate = both(gf.fz_rate, gs.fz_rate);
    m16.fz_c1 = both(gf.fz_c1, gs.fz_c1);
    m16.fz_c2 = both(gf.fz_c2, gs.fz_c2);
    for i in 0..500 {
        let x: Vec<f32> = (0..16)
            .map(|l| -0.1 + (i * 16 + l) as f32 * 2.5e-5)
            .collect();
        let mixed = fuzzy_weights(pack16(&x), &m16);
        let lo = fuzzy_weights(f32x8::from(<[f32; 8]>::try_from(&x[..8]).unwrap()), &f8);
        let hi = fuzzy_weights(f32x8::from(<[f32; 8]>::try_from(&x[8..]).unwrap()), &s8);
        let general = fuzzy_basis(
            f32x8::from(<[f32; 8]>::try_from(&x[8..]).unwrap()),
            &s8.centres,
            s8.inv_sigma,
        );
        for j in 0..NSETS {
            let m = mixed[j].to_array();
            for l in 0..8 {
                assert_eq!(m[l].to_bits(), lo[j].to_array()[l].to_bits());
                assert_eq!(m[8 + l].to_bits(), hi[j].to_array()[l].to_bits());
                assert_eq!(m[8 + l].to_bits(), general[j].to_array()[l].to_bits());
            }
        }
    }
}

#[test]
fn lane_sin_cos_is_within_2_ulp_of_f64() {
    use afsmc::real::Real;
    // The lanes' sin_cos (the quadrant from a magic-number sum, no overflow branch): within
    // 2 ulp of 1 of the f64 functions on the angles a plant sees, NaN for NaN and ±∞, and
    // f32x8 = f32x16 up to |x| = 6.5·10⁶.
    let mut xs: Vec<f32> = (-64 * 1024..=64 * 1024)
        .map(|i| i as f32 / 1024.0)
        .collect();
    let mut big = 64.0f32;
    while big < 6.5e6 {
        xs.extend([big, -big, big * 1.000_37, -big * 0.999_91]);
        big *= 1.013;
    }
    for k in -64..=64 {
        let x = k as f32 * std::f32::consts::FRAC_PI_4;
        xs.extend([
            x,
            f32::from_bits(x.to_bits() + 1),
            f32::from_bits(x.to_bits().max(1) - 1),
        ]);
    }
    xs.extend([0.0, -0.0, 1e-30, -1e-30, 1e-45, 6.5e6, -6.5e6]);
    while !xs.len().is_multiple_of(16) {
        xs.push(0.5);
    }
    let mut worst = 0.0f64;
    for chunk in xs.chunks(16) {
        let v = pack16(chunk);
        let (s, c) = <f32x16 as Real>::sin_cos(v);
        let half: [f32; 8] = chunk[..8].try_into().unwrap();
        let (ns, nc) = <f32x8 as Real>::sin_cos(f32x8::from(half));
        let (s, c) = (s.to_array(), c.to_array());
        let (ns, nc) = (ns.to_array(), nc.to_array());
        for (l, &x) in chunk.iter().enumerate() {
            if l < 8 {
                assert_eq!(ns[l].to_bits(), s[l].to_bits(), "f32x8 sin({x:e})");
                assert_eq!(nc[l].to_bits(), c[l].to_bits(), "f32x8 cos({x:e})");
            }
            if x.abs() <= 64.0 {
                let (es, ec) = (x as f64).sin_cos();
                let ulp = f32::EPSILON as f64;
                worst = worst.max((s[l] as f64 - es).abs() / ulp);
                worst = worst.max((c[l] as f64 - ec).abs() / ulp);
            }
        }
    }
    assert!(worst <= 2.0, "worst {worst} ulp of 1");
    for x in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let (s, c) = <f32x16 as Real>::sin_cos(f32x16::splat(x));
        assert!(
            s.to_array()[0].is_nan() && c.to_array()[0].is_nan(),
            "sin_cos({x})"
        );
    }
    println!("lane sin_cos on [−64, 64]: worst {worst:.2} ulp of 1 against f64");
}

#[test]
fn lane_max_min_are_the_scalar_selects() {
    use afsmc::real::Real;
    // The lanes' max/min are one maxps/minps; they must be the scalar path's
    // `select(a > b, a, b)` / `select(a < b, a, b)` for every pair, NaN and signed zeros
    // included, at both widths.
    let vals = [
        0.0f32,
        -0.0,
        1.0,
        -1.0,
        1e-45,
        -3.5,
        7.25e30,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        -f32::NAN,
        f32::MAX,
    ];
    let pairs: Vec<(f32, f32)> = vals
        .iter()
        .flat_map(|&a| vals.iter().map(move |&b| (a, b)))
        .collect();
    for chunk in pairs.chunks(16) {
        let mut a: Vec<f32> = chunk.iter().map(|p| p.0).collect();
        let mut b: Vec<f32> = chunk.iter().map(|p| p.1).collect();
        a.resize(16, 0.5);
        b.resize(16, 0.25);
        let (va, vb) = (pack16(&a), pack16(&b));
        let (mx, mn) = (Real::max(va, vb).to_array(), Real::min(va, vb).to_array());
        let ha: [f32; 8] = a[..8].try_into().unwrap();
        let hb: [f32; 8] = b[..8].try_into().unwrap();
        let (a8, b8) = (f32x8::from(ha), f32x8::from(hb));
        let (mx8, mn8) = (Real::max(a8, b8).to_array(), Real::min(a8, b8).to_array());
        for l in 0..16 {
            let (x, y) = (a[l], b[l]);
            let (sx, sn) = (<f32 as Real>::max(x, y), <f32 as Real>::min(x, y));
            assert_eq!(mx[l].to_bits(), sx.to_bits(), "max({x}, {y})");
            assert_eq!(mn[l].to_bits(), sn.to_bits(), "min({x}, {y})");
            if l < 8 {
                assert_eq!(mx8[l].to_bits(), sx.to_bits(), "f32x8 max({x}, {y})");
                assert_eq!(mn8[l].to_bits(), sn.to_bits(), "f32x8 min({x}, {y})");
            }
        }
    }
}

#[test]
fn lane_sin_turns_is_within_2_ulp_of_sin_2pi_u() {
    use afsmc::real::Real;
    // The loads' sin(2π u) of a phase in turns: every f32 step of 2⁻¹⁶ over
    // [0, 1) and of 2⁻¹² over [−1, 0), the quadrant boundaries and their neighbours: within
    // 2 ulp of 1 of the f64 sin(2π u) of the same f32 phase, f32x8 = f32x16 bit for bit, and
    // the scalar path is the expression it replaced.
    let mut us: Vec<f32> = (0..65_536).map(|i| i as f32 / 65_536.0).collect();
    us.extend((1..=4096).map(|i| -(i as f32) / 4096.0));
    for k in -8..8 {
        let b = k as f32 / 8.0;
        us.extend([
            b,
            f32::from_bits(b.to_bits() + 1),
            f32::from_bits(b.to_bits().max(1) - 1),
        ]);
    }
    us.extend([0.999_999_94, 1e-30, -1e-30]);
    while !us.len().is_multiple_of(16) {
        us.push(0.3);
    }
    let mut worst = 0.0f64;
    for chunk in us.chunks(16) {
        let s = at_both_widths(chunk, |v| v.sin_turns(), |v| v.sin_turns());
        for (l, &u) in chunk.iter().enumerate() {
            let exact = (std::f64::consts::TAU * u as f64).sin();
            worst = worst.max((s[l] as f64 - exact).abs() / f32::EPSILON as f64);
        }
    }
    assert!(worst <= 2.0, "worst {worst} ulp of 1");
    let u = 0.123_456_7f32;
    let scalar = <f32 as Real>::sin_turns(u);
    assert_eq!(
        scalar.to_bits(),
        (std::f32::consts::TAU * u).sin().to_bits()
    );
    assert!(f32x16::splat(f32::NAN).sin_turns().to_array()[0].is_nan());
    println!("lane sin_turns: worst {worst:.2} ulp of 1 against f64");
}

#[test]
fn lane_sin_cos_small_is_sin_cos_to_the_bit() {
    use afsmc::real::Real;
    // sin_cos_small skips the range reduction when every lane has |x| < 0.78 (< π/4): it
    // must give sin_cos's bits there, and (through the fallback) for packs with a large lane.
    let mut xs: Vec<f32> = (-80_000..=80_000)
        .map(|i| i as f32 * 0.78 / 80_000.0)
        .collect();
    xs.extend([0.0, -0.0, 1e-30, -1e-30, 0.779_999_9, -0.779_999_9]);
    while !xs.len().is_multiple_of(16) {
        xs.push(0.25);
    }
    let mut mixed = xs.clone();
    for (i, x) in mixed.iter_mut().enumerate() {
        if i % 16 == 5 {
            *x = 3.0 + i as f32 * 1e-3;
        }
    }
    for set in [&xs, &mixed] {
        for chunk in set.chunks(16) {
            let v = pack16(chunk);
            let (s, c) = Real::sin_cos_small(v);
            let (ws, wc) = Real::sin_cos(v);
            let half: [f32; 8] = chunk[..8].try_into().unwrap();
            let (ns, nc) = Real::sin_cos_small(f32x8::from(half));
            let (s, c, ws, wc) = (s.to_array(), c.to_array(), ws.to_array(), wc.to_array());
            let (ns, nc) = (ns.to_array(), nc.to_array());
            for (l, &x) in chunk.iter().enumerate() {
                assert_eq!(s[l].to_bits(), ws[l].to_bits(), "sin_small({x:e})");
                assert_eq!(c[l].to_bits(), wc[l].to_bits(), "cos_small({x:e})");
                if l < 8 {
                    assert_eq!(ns[l].to_bits(), s[l].to_bits(), "f32x8 sin_small({x:e})");
                    assert_eq!(nc[l].to_bits(), c[l].to_bits(), "f32x8 cos_small({x:e})");
                }
            }
        }
    }
}
