//! The scalar the physics and the control law are written over.
//!
//! One generic implementation of the plant, the law and the RK4 step serves `f64` (the
//! reference), `f32` (the twin of the WGSL kernel) and SIMD lanes (`wide::f32x8`, eight
//! plants at once). Branches are written as lane-wise selects so the same code vectorizes;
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
    fn exp(self) -> Self;
    /// `e^x` for `x ≤ 0` (the normalized exponents of the fuzzy softmax). Plain floats: the
    /// library `exp`. SIMD lanes: the same range reduction and polynomial as `wide`'s `exp`
    /// without its overflow and subnormal branches, which cannot be taken here (results
    /// below 2⁻¹²⁶, `x < −87`, are 0; NaN stays NaN). Twin: WGSL's `exp`.
    fn exp_nonpos(self) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    fn floor(self) -> Self;
    fn max(self, o: Self) -> Self;
    fn min(self, o: Self) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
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
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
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

/// SIMD lanes of f32 (`wide`): AVX for `f32x8` and AVX-512 for `f32x16` when the build
/// enables them (`target-cpu=native`), narrower halves otherwise. One pack steps `LANES`
/// plants at once through the same generic code. Masks are lane-wise all-ones / all-zeros
/// values of the same type.
pub use wide::{f32x16, f32x8};
use wide::{u32x16, u32x8};

macro_rules! impl_real_lanes {
    ($t:ident, $u:ident, $n:expr) => {
        impl Real for $t {
            type Mask = $t;
            const LANES: usize = $n;
            #[inline(always)]
            fn c(x: f64) -> Self {
                $t::splat(x as f32)
            }
            #[inline(always)]
            fn sin(self) -> Self {
                $t::sin(self)
            }
            #[inline(always)]
            fn cos(self) -> Self {
                $t::cos(self)
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                $t::sin_cos(self)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                $t::exp(self)
            }
            #[inline(always)]
            fn exp_nonpos(self) -> Self {
                let c = |x: f32| $t::splat(x);
                // exp(x) = 2^r · e^f, r = round(x / ln 2), f = x − r ln 2 (ln 2 split in two).
                let under = self.simd_lt(c(-87.0));
                let x = under.select(c(0.0), self);
                let r = (x * $t::LOG2_E).round_ties_even();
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
                // 2^r for −126 ≤ r ≤ 0 from the bits: r + 127 in the exponent field.
                let bits: $u = bytemuck::cast(r + c(127.0 + 8388608.0));
                let pow2: $t = bytemuck::cast(bits << 23u32);
                under.select(c(0.0), (em1 + c(1.0)) * pow2)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $t::sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                $t::abs(self)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                $t::floor(self)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                Self::select(self.gt(o), self, o)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                Self::select(self.lt(o), self, o)
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $t {
                self.simd_lt(o)
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $t {
                self.simd_gt(o)
            }
            #[inline(always)]
            fn select(m: $t, a: Self, b: Self) -> Self {
                m.select(a, b)
            }
            #[inline(always)]
            fn finite(self) -> $t {
                self.is_finite()
            }
            #[inline(always)]
            fn and(a: $t, b: $t) -> $t {
                a & b
            }
            #[inline(always)]
            fn or(a: $t, b: $t) -> $t {
                a | b
            }
            #[inline(always)]
            fn not(a: $t) -> $t {
                !a
            }
            #[inline(always)]
            fn all(m: $t) -> bool {
                m.all()
            }
            #[inline(always)]
            fn any(m: $t) -> bool {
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
                $t::from(a)
            }
        }
    };
}
impl_real_lanes!(f32x8, u32x8, 8);
impl_real_lanes!(f32x16, u32x16, 16);
