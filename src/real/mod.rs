//! The scalar the physics and the control law are written over.
//!
//! One generic implementation of the plant, the law and the RK4 step serves `f64` (the
//! reference), `f32` (the twin of the WGSL kernel) and SIMD lanes (`x86::f32x8`, eight
//! plants at once; [`lanes`] has every lane type and how the CPU picks one). Branches are written as lane-wise selects so the same code vectorizes;
//! constants come in through [`Real::c`].

use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real scalar, or a pack of lanes of one. `Mask` is the result of a comparison.
pub trait Real:
    Copy
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// Comparison result: `bool` for plain floats, a lane mask for SIMD.
    type Mask: Copy;
    /// Number of lanes (1 for plain floats).
    const LANES: usize;
    /// A constant from an `f64` (rounded to the scalar's precision).
    fn c(x: f64) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    /// `(sin x, cos x)` from one range reduction (a SIMD `sin` alone costs the same as both).
    fn sin_cos(self) -> (Self, Self);
    /// [`Real::sin_cos`] for angles that are usually small (errors, half errors): the same
    /// bits. SIMD lanes: when every lane has `|x| < π/4` (where the quadrant is 0
    /// and the reduction leaves `x` unchanged), the polynomials alone; otherwise `sin_cos`.
    fn sin_cos_small(self) -> (Self, Self);
    /// `sin(2π u)` for a phase `u` in turns (the loads' `fract`-reduced phases, `0 ≤ u < 1`).
    /// Plain floats: `sin(2π·u)`, the expression it replaces (the same bits). SIMD lanes:
    /// the quadrant `q = round(4u)` and `u − q/4` (exact) are taken in turns, so
    /// the reduction is one multiply by 2π of a number in [−⅛, ⅛] instead of `sin`'s
    /// three-part reduction of `2π·u` in radians; then `sin_cos`'s polynomials. Twin: WGSL's
    /// `sin(TAU * u)`.
    fn sin_turns(self) -> Self;
    fn exp(self) -> Self;
    /// `e^x` for `x ≤ 0` (the normalized exponents of the fuzzy softmax). Plain floats: the
    /// library `exp`. SIMD lanes: the same range reduction and polynomial as `wide`'s `exp`
    /// without its overflow and subnormal branches, which cannot be taken here (results
    /// below 2⁻¹²⁶, `x < −87`, are 0; NaN stays NaN). Twin: WGSL's `exp`.
    fn exp_nonpos(self) -> Self;
    /// `2^max(x, −126)` for `x ≤ 0` (the factorized fuzzy basis): below 2⁻¹²⁶ the
    /// result stays at 2⁻¹²⁶, the smallest normal f32, instead of going subnormal (a
    /// micro-code assist per lane on x86) or to 0; NaN stays NaN. Plain floats: the library
    /// `exp2` of the clamped argument. SIMD lanes: `2^r · 2^g` with `r = round(x)`,
    /// `g = x − r ∈ [−½, ½]` exact, `2^g` from Cephes' degree-6 `exp2f` polynomial and `2^r`
    /// added to the exponent field (no multiply by log₂e, one reduction constant, no select
    /// on the result). Twin: WGSL's `exp2(rmax(-126.0, x))`.
    fn exp2_nonpos(self) -> Self;
    fn sqrt(self) -> Self;
    /// `self · a + b` rounded once (a fused multiply-add: `vfmadd` on x86 with FMA, WGSL's
    /// `fma` in the kernel). The step writes its multiply-adds with it: one
    /// operation instead of two on the vector ports, and one rounding in every backend alike.
    fn mul_add(self, a: Self, b: Self) -> Self;
    fn abs(self) -> Self;
    fn floor(self) -> Self;
    fn max(self, o: Self) -> Self;
    fn min(self, o: Self) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    /// `self ≥ o` (false for NaN, unlike `not(self < o)`; one compare in SIMD instead of a
    /// compare and a mask negation).
    fn ge(self, o: Self) -> Self::Mask;
    /// Lane-wise `if m { a } else { b }`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Lane-wise "is finite". Twin: `fn finite` in `shaders/afsmc.wgsl` (on the bits).
    fn finite(self) -> Self::Mask;
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    fn not(a: Self::Mask) -> Self::Mask;
    /// True when every lane of the mask is set.
    fn all(m: Self::Mask) -> bool;
    /// True when any lane of the mask is set.
    fn any(m: Self::Mask) -> bool;
    /// Lane `i` as `f64` (lane 0 for plain floats).
    fn lane(self, i: usize) -> f64;
    /// Build from per-lane `f64` values (`xs.len() == LANES`).
    fn from_lanes(xs: &[f64]) -> Self;

    /// `sgn(x)` with `sgn(0) = 0`, as WGSL's `sign`.
    ///
    /// Twin: `fn sgn` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    fn sgn(self) -> Self {
        let z = Self::c(0.0);
        Self::select(
            self.gt(z),
            Self::c(1.0),
            Self::select(self.lt(z), Self::c(-1.0), z),
        )
    }
    /// `x − floor(x)`, as WGSL's `fract`.
    ///
    /// Twin: `fn fract_r` in `shaders/afsmc.wgsl`.
    #[inline(always)]
    fn fract(self) -> Self {
        self - self.floor()
    }
}

macro_rules! impl_real_float {
    ($t:ty) => {
        impl Real for $t {
            type Mask = bool;
            const LANES: usize = 1;
            #[inline(always)]
            fn c(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn sin(self) -> Self {
                <$t>::sin(self)
            }
            #[inline(always)]
            fn sin_turns(self) -> Self {
                (Self::c(std::f64::consts::TAU) * self).sin()
            }
            #[inline(always)]
            fn sin_cos_small(self) -> (Self, Self) {
                <$t>::sin_cos(self)
            }
            #[inline(always)]
            fn cos(self) -> Self {
                <$t>::cos(self)
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                <$t>::sin_cos(self)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn exp_nonpos(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn exp2_nonpos(self) -> Self {
                <$t>::exp2(<Self as Real>::max(Self::c(-126.0), self))
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                <$t>::mul_add(self, a, b)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                <$t>::floor(self)
            }
            // WGSL's max/min: written as selects so a NaN argument propagates the same way.
            // Twin: `fn rmax` in `shaders/afsmc.wgsl` (a `select`, not WGSL's `max`).
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                if self > o {
                    self
                } else {
                    o
                }
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                if self < o {
                    self
                } else {
                    o
                }
            }
            #[inline(always)]
            fn lt(self, o: Self) -> bool {
                self < o
            }
            #[inline(always)]
            fn gt(self, o: Self) -> bool {
                self > o
            }
            #[inline(always)]
            fn ge(self, o: Self) -> bool {
                self >= o
            }
            #[inline(always)]
            fn select(m: bool, a: Self, b: Self) -> Self {
                if m {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn finite(self) -> bool {
                self.is_finite()
            }
            #[inline(always)]
            fn and(a: bool, b: bool) -> bool {
                a && b
            }
            #[inline(always)]
            fn or(a: bool, b: bool) -> bool {
                a || b
            }
            #[inline(always)]
            fn not(a: bool) -> bool {
                !a
            }
            #[inline(always)]
            fn all(m: bool) -> bool {
                m
            }
            #[inline(always)]
            fn any(m: bool) -> bool {
                m
            }
            #[inline(always)]
            fn lane(self, _i: usize) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn from_lanes(xs: &[f64]) -> Self {
                xs[0] as $t
            }
        }
    };
}
impl_real_float!(f32);
impl_real_float!(f64);

/// `[e(0), e(1)]`: the expression `$e` written out for each joint, `$i` bound to its
/// index. A closure called twice would do the same, but the compiler may keep a closure
/// out of line, compiled for the baseline CPU instead of the SIMD instructions of the
/// function it serves (`sim::cpu`); an expression has no such line.
#[macro_export]
macro_rules! per_joint {
    (|$i:ident| $e:expr) => {
        [
            {
                let $i: usize = 0;
                $e
            },
            {
                let $i: usize = 1;
                $e
            },
        ]
    };
}

pub mod lanes;
#[cfg(target_arch = "x86_64")]
pub use lanes::x86;
pub use lanes::{Isa, Portable, PortableMask, PortableU};

/// `1.5·2²³`: adding it to a float of magnitude below 2²² rounds that float to an integer
/// (to nearest, ties to even), which the sum's low mantissa bits then hold.
const ROUND_MAGIC: f32 = 12_582_912.0;

macro_rules! impl_real_lanes {
    ($t:ty, $u:ty, $m:ty, $n:expr, $kern:ident) => {
        /// `(sin x, cos x)` on `[−π/4, π/4]`: `wide`'s degree-7/8 polynomials in its order
        /// (the kernel of `sin_cos` and `sin_turns`).
        #[allow(clippy::excessive_precision)]
        #[inline(always)]
        fn $kern(x: $t) -> ($t, $t) {
            let c = |x: f32| <$t>::splat(x);
            let x2 = x * x;
            let x4 = x2 * x2;
            let ps = x4.mul_add(
                c(-1.951_529_589_1e-4),
                x2.mul_add(c(8.332_160_873_6e-3), c(-1.666_665_461_1e-1)),
            );
            let pc = x4.mul_add(
                c(2.443_315_711_809_948e-5),
                x2.mul_add(c(-1.388_731_625_493_765e-3), c(4.166_664_568_298_827e-2)),
            );
            (
                ps * (x * x2) + x,
                pc * (x2 * x2) + c(0.5).mul_neg_add(x2, c(1.0)),
            )
        }

        impl Real for $t {
            type Mask = $m;
            const LANES: usize = $n;
            #[inline(always)]
            fn c(x: f64) -> Self {
                <$t>::splat(x as f32)
            }
            #[inline(always)]
            fn sin(self) -> Self {
                <Self as Real>::sin_cos(self).0
            }
            #[inline(always)]
            fn cos(self) -> Self {
                <Self as Real>::sin_cos(self).1
            }
            /// `wide`'s `sin_cos` (Agner Fog's VCL: quadrant `y = round(|x|·2/π)`, a three-part
            /// Cody–Waite reduction, degree-7/8 polynomials on [−π/4, π/4]) in the same
            /// operations and order, so it gave `wide`'s bits (with FMA) wherever
            /// `|x|·2/π < 2²²` (`|x| < 6.5·10⁶` rad; tested while afsmc's lanes were
            /// `wide`'s; now within 2 ulp of f64, tests/fuzzy_basis.rs). Two things are leaner (14 of the 22
            /// special functions of an afsmc step are these): the quadrant comes from the bits of
            /// the magic-number sum `|x|·2/π + 1.5·2²³` instead of a rounding instruction plus
            /// a guarded float-to-int conversion, and `wide`'s branches for `|x| ≥ 2²⁵` and
            /// for ±∞ are gone (±∞ and NaN give NaN through the arithmetic itself; beyond
            /// 2²² rad, where only a diverged plant can be, the result is some finite
            /// number instead of `wide`'s equally meaningless one).
            // wide's constants as it writes them (the same f32 values, to the bit).
            #[allow(clippy::excessive_precision)]
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                let c = |x: f32| <$t>::splat(x);
                let xa = self.abs();
                // The magic sum rounds to the nearest integer, ties to even, as
                // `round_ties_even` does (the product is rounded first in both).
                let ym = xa * c(std::f32::consts::FRAC_2_PI) + c(ROUND_MAGIC);
                let y = ym - c(ROUND_MAGIC);
                // The low bits of the sum are the quadrant's (1.5·2²³ has zero low bits).
                let q = ym.to_bits();
                let x = y.mul_neg_add(
                    c(3.774_894_977_445_941e-8 * 2.0),
                    y.mul_neg_add(
                        c(2.418_756_484_985_351_6e-4 * 2.0),
                        y.mul_neg_add(c(0.785_156_25 * 2.0), xa),
                    ),
                );
                let (s, cc) = $kern(x);
                let one = <$u>::splat(1);
                let swap = !(q & one).eq(<$u>::splat(0));
                let sign = <$u>::splat(0x8000_0000);
                let sin_sign = ((q << 30u32) ^ self.to_bits()) & sign;
                let cos_sign = ((q + one) & <$u>::splat(2)) << 30u32;
                (
                    <$t>::from_bits(swap.select(cc, s).to_bits() ^ sin_sign),
                    <$t>::from_bits(swap.select(s, cc).to_bits() ^ cos_sign),
                )
            }
            #[inline(always)]
            fn sin_cos_small(self) -> (Self, Self) {
                // 0.78 < π/4: there |x|·2/π < 0.4966 rounds to quadrant 0 and the three-part
                // reduction subtracts exact zeros, so `sin_cos` is `$kern(|x|)` with the sign
                // of x on the sine; the kernel's sine is odd to the bit (its cosine even), so
                // `$kern(x)` is the same.
                if self.abs().lt(<$t>::splat(0.78)).all() {
                    $kern(self)
                } else {
                    <Self as Real>::sin_cos(self)
                }
            }
            #[inline(always)]
            fn sin_turns(self) -> Self {
                let c = |x: f32| <$t>::splat(x);
                // q = round(4u) from the magic-number sum (its low bits: q mod 4, two's
                // complement for u < 0); u − q/4 is exact, and 2π times it lies in [−π/4, π/4].
                let ym = self.mul_add(c(4.0), c(ROUND_MAGIC));
                let y = ym - c(ROUND_MAGIC);
                let x = y.mul_neg_add(c(0.25), self) * c(std::f32::consts::TAU);
                let (s, cc) = $kern(x);
                // sin(x + q·π/2): q odd takes the cosine, q ≡ 2, 3 (mod 4) the sign.
                let q = ym.to_bits();
                let one = <$u>::splat(1);
                let swap = !(q & one).eq(<$u>::splat(0));
                let sign = (q & <$u>::splat(2)) << 30u32;
                <$t>::from_bits(swap.select(cc, s).to_bits() ^ sign)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn exp_nonpos(self) -> Self {
                let c = |x: f32| <$t>::splat(x);
                // exp(x) = 2^r · e^f, r = round(x / ln 2), f = x − r ln 2 (ln 2 split in two).
                let under = self.lt(c(-87.0));
                let x = under.select(c(0.0), self);
                // round(x/ln 2), ties to even, from the magic-number sum (as in `sin_cos`): the
                // same integer as `round_ties_even`, and its bits give 2^r below.
                let rm = x * c(std::f32::consts::LOG2_E) + c(ROUND_MAGIC);
                let r = rm - c(ROUND_MAGIC);
                let f = r.mul_neg_add(c(355.0 / 512.0), x);
                let f = r.mul_neg_add(c(-2.121_944_4e-4), f);
                // e^f − 1 − f = f² · P(f), P the degree-5 Taylor polynomial (wide's `exp`,
                // evaluated in the same order, so the result is the same to the bit).
                let f2 = f * f;
                let f4 = f2 * f2;
                let p = c(1.0 / 120.0).mul_add(f, c(1.0 / 24.0)).mul_add(
                    f2,
                    c(1.0 / 5040.0)
                        .mul_add(f, c(1.0 / 720.0))
                        .mul_add(f4, c(1.0 / 6.0).mul_add(f, c(0.5))),
                );
                let em1 = p.mul_add(f2, f);
                // · 2^r for −126 ≤ r ≤ 0 by adding r to the exponent field (the sum's low bits
                // are 2²² + r; shifted up, the rest shifts out): the same bits as multiplying
                // by 2^r, since e^f·2^r stays normal for x ≥ −87, and one integer add instead
                // of a multiply on the path.
                let m = (em1 + c(1.0)).to_bits();
                let y = <$t>::from_bits(m + (rm.to_bits() << 23u32));
                under.select(c(0.0), y)
            }
            // Cephes' exp2f coefficients as it writes them.
            #[allow(clippy::excessive_precision)]
            #[inline(always)]
            fn exp2_nonpos(self) -> Self {
                let c = |x: f32| <$t>::splat(x);
                // max(−126, x) as `Real::max` (x when NaN): the magic sum below needs
                // |x| < 2²², and 2^−126 is the smallest normal.
                let x = <Self as Real>::max(c(-126.0), self);
                // r = round(x) (ties to even) from the magic-number sum, whose low bits then
                // hold r; g = x − r is exact (|x| < 2²², both multiples of ulp(x)).
                let rm = x + c(ROUND_MAGIC);
                let r = rm - c(ROUND_MAGIC);
                let g = x - r;
                let p = c(1.535_336_188_319_500e-4)
                    .mul_add(g, c(1.339_887_440_266_574e-3))
                    .mul_add(g, c(9.618_437_357_674_640e-3))
                    .mul_add(g, c(5.550_332_471_162_809e-2))
                    .mul_add(g, c(2.402_264_791_363_012e-1))
                    .mul_add(g, c(6.931_472_028_550_421e-1));
                let m = g.mul_add(p, c(1.0)).to_bits();
                // · 2^r by an exponent add, as in `exp_nonpos` (2^g·2^r stays normal for
                // x ≥ −126: r = −126 only with g ≥ 0). NaN: r's bits shift out, NaN stays.
                <$t>::from_bits(m + (rm.to_bits() << 23u32))
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                <$t>::mul_add(self, a, b)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                <$t>::floor(self)
            }
            /// `select(self > o, self, o)` in one instruction: x86's `maxps` is defined as
            /// exactly that (`o` when either is NaN or both are zeros), and `wide`'s
            /// `fast_max` is `maxps` (one vector op instead of a compare and a blend).
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                self.max_ps(o)
            }
            /// `select(self < o, self, o)` as `minps` (see `max`).
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                self.min_ps(o)
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $m {
                <$t>::lt(self, o)
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $m {
                <$t>::gt(self, o)
            }
            #[inline(always)]
            fn ge(self, o: Self) -> $m {
                <$t>::ge(self, o)
            }
            #[inline(always)]
            fn select(m: $m, a: Self, b: Self) -> Self {
                m.select(a, b)
            }
            #[inline(always)]
            fn finite(self) -> $m {
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn and(a: $m, b: $m) -> $m {
                a & b
            }
            #[inline(always)]
            fn or(a: $m, b: $m) -> $m {
                a | b
            }
            #[inline(always)]
            fn not(a: $m) -> $m {
                !a
            }
            #[inline(always)]
            fn all(m: $m) -> bool {
                m.all()
            }
            #[inline(always)]
            fn any(m: $m) -> bool {
                m.any()
            }
            #[inline(always)]
            fn lane(self, i: usize) -> f64 {
                self.to_array()[i] as f64
            }
            #[inline(always)]
            fn from_lanes(xs: &[f64]) -> Self {
                let mut a = [0.0f32; $n];
                for (o, x) in a.iter_mut().zip(xs) {
                    *o = *x as f32;
                }
                <$t>::from(a)
            }
        }
    };
}
impl_real_lanes!(
    Portable<8>,
    PortableU<8>,
    PortableMask<8>,
    8,
    sin_cos_kernel_p8
);
impl_real_lanes!(
    Portable<16>,
    PortableU<16>,
    PortableMask<16>,
    16,
    sin_cos_kernel_p16
);
#[cfg(target_arch = "x86_64")]
impl_real_lanes!(x86::f32x8, x86::u32x8, x86::m32x8, 8, sin_cos_kernel8);
#[cfg(target_arch = "x86_64")]
impl_real_lanes!(x86::f32x16, x86::u32x16, x86::m32x16, 16, sin_cos_kernel16);
