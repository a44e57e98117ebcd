//! The SIMD lane types the generic step runs on, and which of them this CPU can run.
//!
//! The binary is built for a baseline x86-64, and the step is compiled several times over:
//! once per lane type, each inside a function that enables that type's instructions
//! (`#[target_feature]`), and the CPU running it picks one at start ([`Isa::detect`]).
//! Every lane type computes each lane with the same IEEE operations in the same order (a
//! fused multiply-add rounded once, `maxps`'s `a > b ? a : b`, the same polynomials), so
//! all of them give the same bits; the test suite checks this lane by lane and on whole
//! batches.
//!
//! - [`Portable`]: `N` plain `f32` per pack, every operation a loop over the lanes; any CPU.
//!   Within an AVX2 + FMA function the compiler vectorizes parts of it; without, each
//!   `mul_add` is the C library's `fmaf` (exact, slow).
//! - `x86::f32x8`: eight lanes in one AVX register (AVX2 + FMA).
//! - `x86::f32x16`: sixteen lanes in one AVX-512 register (AVX-512F).
//!
//! A type of `x86` must only be used where [`Isa::detect`] says its instructions exist (the
//! dispatch in `sim::cpu` does so); elsewhere its operations are illegal instructions.

use std::ops::{Add, AddAssign, BitAnd, BitOr, BitXor, Div, Mul, MulAssign, Neg, Not, Sub};
use std::ops::{Shl, SubAssign};

/// The instruction sets a pack of lanes can run on, widest last.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// Plain scalar instructions per lane ([`Portable`]).
    Portable,
    /// AVX2 + FMA: `x86::f32x8`; sixteen lanes as [`Portable`] packs in an AVX2 function.
    Avx2,
    /// AVX-512F (with AVX2 + FMA): `x86::f32x16` too.
    Avx512,
}

impl Isa {
    /// The widest instruction set this CPU has, lowered by `AFSMC_CPU_ISA` (`portable`,
    /// `avx2`, `avx512`) when set; asking for one the CPU lacks is an error.
    pub fn detect() -> Result<Isa, String> {
        static PICKED: std::sync::OnceLock<Result<Isa, String>> = std::sync::OnceLock::new();
        PICKED
            .get_or_init(|| {
                let have = Isa::hardware();
                match std::env::var("AFSMC_CPU_ISA") {
                    Err(_) => Ok(have),
                    Ok(v) => {
                        let want = Isa::parse(&v).ok_or_else(|| {
                            format!("AFSMC_CPU_ISA: `{v}` is not one of portable, avx2, avx512")
                        })?;
                        if want > have {
                            Err(format!(
                                "AFSMC_CPU_ISA: this CPU has no {} (the widest it has is {})",
                                want.name(),
                                have.name()
                            ))
                        } else {
                            Ok(want)
                        }
                    }
                }
            })
            .clone()
    }

    /// [`Isa::detect`], or the hardware's own on an invalid `AFSMC_CPU_ISA` (which `main`
    /// has refused before any work).
    pub fn current() -> Isa {
        Isa::detect().unwrap_or_else(|_| Isa::hardware())
    }

    /// The widest instruction set of this CPU, regardless of `AFSMC_CPU_ISA`.
    pub fn hardware() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 = std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma");
            if avx2 && std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if avx2 {
                return Isa::Avx2;
            }
        }
        Isa::Portable
    }

    pub fn parse(s: &str) -> Option<Isa> {
        match s {
            "portable" => Some(Isa::Portable),
            "avx2" => Some(Isa::Avx2),
            "avx512" => Some(Isa::Avx512),
            _ => None,
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }
}

/// `N` lanes of `f32` as plain values: one scalar operation per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct Portable<const N: usize>(pub [f32; N]);
/// `N` lanes of `u32` (the bits of a [`Portable`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct PortableU<const N: usize>(pub [u32; N]);
/// A lane mask of a [`Portable`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct PortableMask<const N: usize>(pub [bool; N]);

/// `[f(a₀, b₀), …]`.
#[inline(always)]
fn zip<A: Copy, B: Copy, C, const N: usize>(a: [A; N], b: [B; N], f: impl Fn(A, B) -> C) -> [C; N] {
    std::array::from_fn(|i| f(a[i], b[i]))
}

macro_rules! portable_binop {
    ($ty:ident, $tr:ident, $f:ident, $op:expr) => {
        impl<const N: usize> $tr for $ty<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                $ty(zip(self.0, o.0, $op))
            }
        }
    };
}
portable_binop!(Portable, Add, add, |a, b| a + b);
portable_binop!(Portable, Sub, sub, |a, b| a - b);
portable_binop!(Portable, Mul, mul, |a, b| a * b);
portable_binop!(Portable, Div, div, |a, b| a / b);
portable_binop!(PortableU, BitAnd, bitand, |a, b| a & b);
portable_binop!(PortableU, BitXor, bitxor, |a, b| a ^ b);
portable_binop!(PortableU, Add, add, |a: u32, b| a.wrapping_add(b));
portable_binop!(PortableMask, BitAnd, bitand, |a, b| a & b);
portable_binop!(PortableMask, BitOr, bitor, |a, b| a | b);

impl<const N: usize> Neg for Portable<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Portable(self.0.map(|a| -a))
    }
}
impl<const N: usize> Not for PortableMask<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        PortableMask(self.0.map(|a| !a))
    }
}
impl<const N: usize> Shl<u32> for PortableU<N> {
    type Output = Self;
    #[inline(always)]
    fn shl(self, s: u32) -> Self {
        PortableU(self.0.map(|a| a << s))
    }
}

impl<const N: usize> Portable<N> {
    #[inline(always)]
    pub fn splat(x: f32) -> Self {
        Portable([x; N])
    }
    #[inline(always)]
    pub fn to_array(self) -> [f32; N] {
        self.0
    }
    /// `self · a + b`, rounded once.
    #[inline(always)]
    pub fn mul_add(self, a: Self, b: Self) -> Self {
        Portable(std::array::from_fn(|i| self.0[i].mul_add(a.0[i], b.0[i])))
    }
    /// `b − self · a`, rounded once.
    #[inline(always)]
    pub fn mul_neg_add(self, a: Self, b: Self) -> Self {
        Portable(std::array::from_fn(|i| {
            (-self.0[i]).mul_add(a.0[i], b.0[i])
        }))
    }
    #[inline(always)]
    pub fn abs(self) -> Self {
        Portable(self.0.map(f32::abs))
    }
    #[inline(always)]
    pub fn floor(self) -> Self {
        Portable(self.0.map(f32::floor))
    }
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        Portable(self.0.map(f32::sqrt))
    }
    /// `self > o ? self : o` (x86's `maxps`).
    #[inline(always)]
    pub fn max_ps(self, o: Self) -> Self {
        Portable(zip(self.0, o.0, |a, b| if a > b { a } else { b }))
    }
    /// `self < o ? self : o` (x86's `minps`).
    #[inline(always)]
    pub fn min_ps(self, o: Self) -> Self {
        Portable(zip(self.0, o.0, |a, b| if a < b { a } else { b }))
    }
    #[inline(always)]
    pub fn lt(self, o: Self) -> PortableMask<N> {
        PortableMask(zip(self.0, o.0, |a, b| a < b))
    }
    #[inline(always)]
    pub fn gt(self, o: Self) -> PortableMask<N> {
        PortableMask(zip(self.0, o.0, |a, b| a > b))
    }
    #[inline(always)]
    pub fn ge(self, o: Self) -> PortableMask<N> {
        PortableMask(zip(self.0, o.0, |a, b| a >= b))
    }
    #[inline(always)]
    pub fn is_finite(self) -> PortableMask<N> {
        PortableMask(self.0.map(f32::is_finite))
    }
    #[inline(always)]
    pub fn to_bits(self) -> PortableU<N> {
        PortableU(self.0.map(f32::to_bits))
    }
    #[inline(always)]
    pub fn from_bits(u: PortableU<N>) -> Self {
        Portable(u.0.map(f32::from_bits))
    }
    /// The C library's `expf` per lane (not on the step's path; `exp_nonpos` is).
    #[inline(always)]
    pub fn exp(self) -> Self {
        Portable(self.0.map(f32::exp))
    }
    #[inline(always)]
    pub fn reduce_add(self) -> f32 {
        self.0.iter().sum()
    }
}
impl<const N: usize> From<[f32; N]> for Portable<N> {
    #[inline(always)]
    fn from(a: [f32; N]) -> Self {
        Portable(a)
    }
}
impl<const N: usize> PortableU<N> {
    #[inline(always)]
    pub fn splat(x: u32) -> Self {
        PortableU([x; N])
    }
    #[inline(always)]
    pub fn eq(self, o: Self) -> PortableMask<N> {
        PortableMask(zip(self.0, o.0, |a, b| a == b))
    }
}
impl<const N: usize> PortableMask<N> {
    #[inline(always)]
    pub fn all(self) -> bool {
        self.0.iter().fold(true, |a, &b| a & b)
    }
    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().fold(false, |a, &b| a | b)
    }
    /// Lane-wise `if m { a } else { b }`.
    #[inline(always)]
    pub fn select(self, a: Portable<N>, b: Portable<N>) -> Portable<N> {
        Portable(std::array::from_fn(
            |i| if self.0[i] { a.0[i] } else { b.0[i] },
        ))
    }
}

/// The lane types over x86 vector registers. Every operation is one intrinsic (two for a
/// negation or an absolute value, which flip or clear the sign bit as the scalar path does).
#[cfg(target_arch = "x86_64")]
pub mod x86 {
    use super::*;
    use std::arch::x86_64::*;

    macro_rules! vec_binop {
        ($ty:ident, $tr:ident, $f:ident, $intr:ident) => {
            impl $tr for $ty {
                type Output = Self;
                #[inline(always)]
                fn $f(self, o: Self) -> Self {
                    // SAFETY: the type is used only where its instructions exist (module doc).
                    unsafe { $ty($intr(self.0, o.0)) }
                }
            }
        };
    }

    /// Eight `f32` lanes in an AVX register (AVX2 + FMA).
    #[allow(non_camel_case_types)]
    #[derive(Debug, Clone, Copy)]
    #[repr(transparent)]
    pub struct f32x8(pub __m256);
    /// Eight `u32` lanes (the bits of an [`f32x8`]).
    #[allow(non_camel_case_types)]
    #[derive(Debug, Clone, Copy)]
    #[repr(transparent)]
    pub struct u32x8(pub __m256i);
    /// A lane mask of an [`f32x8`]: all-ones or all-zeros lanes, as AVX compares give.
    #[allow(non_camel_case_types)]
    #[derive(Debug, Clone, Copy)]
    #[repr(transparent)]
    pub struct m32x8(pub __m256);

    vec_binop!(f32x8, Add, add, _mm256_add_ps);
    vec_binop!(f32x8, Sub, sub, _mm256_sub_ps);
    vec_binop!(f32x8, Mul, mul, _mm256_mul_ps);
    vec_binop!(f32x8, Div, div, _mm256_div_ps);
    vec_binop!(u32x8, BitAnd, bitand, _mm256_and_si256);
    vec_binop!(u32x8, BitXor, bitxor, _mm256_xor_si256);
    vec_binop!(u32x8, Add, add, _mm256_add_epi32);
    vec_binop!(m32x8, BitAnd, bitand, _mm256_and_ps);
    vec_binop!(m32x8, BitOr, bitor, _mm256_or_ps);

    impl Neg for f32x8 {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x8(_mm256_xor_ps(self.0, _mm256_set1_ps(-0.0))) }
        }
    }
    impl Not for m32x8 {
        type Output = Self;
        #[inline(always)]
        fn not(self) -> Self {
            // SAFETY: module doc.
            unsafe {
                m32x8(_mm256_xor_ps(
                    self.0,
                    _mm256_castsi256_ps(_mm256_set1_epi32(-1)),
                ))
            }
        }
    }
    impl Shl<u32> for u32x8 {
        type Output = Self;
        #[inline(always)]
        fn shl(self, s: u32) -> Self {
            // SAFETY: module doc.
            unsafe { u32x8(_mm256_sll_epi32(self.0, _mm_cvtsi32_si128(s as i32))) }
        }
    }
    impl From<[f32; 8]> for f32x8 {
        #[inline(always)]
        fn from(a: [f32; 8]) -> Self {
            // SAFETY: module doc; `a` holds eight f32.
            unsafe { f32x8(_mm256_loadu_ps(a.as_ptr())) }
        }
    }

    impl f32x8 {
        #[inline(always)]
        pub fn splat(x: f32) -> Self {
            // SAFETY: module doc.
            unsafe { f32x8(_mm256_set1_ps(x)) }
        }
        #[inline(always)]
        pub fn to_array(self) -> [f32; 8] {
            // SAFETY: an __m256 is eight f32 in lane order.
            unsafe { std::mem::transmute::<__m256, [f32; 8]>(self.0) }
        }
        #[inline(always)]
        pub fn mul_add(self, a: Self, b: Self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x8(_mm256_fmadd_ps(self.0, a.0, b.0)) }
        }
        #[inline(always)]
        pub fn mul_neg_add(self, a: Self, b: Self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x8(_mm256_fnmadd_ps(self.0, a.0, b.0)) }
        }
        #[inline(always)]
        pub fn abs(self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x8(_mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0)) }
        }
        #[inline(always)]
        pub fn floor(self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x8(_mm256_floor_ps(self.0)) }
        }
        #[inline(always)]
        pub fn sqrt(self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x8(_mm256_sqrt_ps(self.0)) }
        }
        #[inline(always)]
        pub fn max_ps(self, o: Self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x8(_mm256_max_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn min_ps(self, o: Self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x8(_mm256_min_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn lt(self, o: Self) -> m32x8 {
            // SAFETY: module doc.
            unsafe { m32x8(_mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn gt(self, o: Self) -> m32x8 {
            // SAFETY: module doc.
            unsafe { m32x8(_mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn ge(self, o: Self) -> m32x8 {
            // SAFETY: module doc.
            unsafe { m32x8(_mm256_cmp_ps::<_CMP_GE_OQ>(self.0, o.0)) }
        }
        /// The exponent field is not all ones.
        #[inline(always)]
        pub fn is_finite(self) -> m32x8 {
            let e = u32x8::splat(0x7f80_0000);
            !(self.to_bits() & e).eq(e)
        }
        #[inline(always)]
        pub fn to_bits(self) -> u32x8 {
            // SAFETY: module doc.
            unsafe { u32x8(_mm256_castps_si256(self.0)) }
        }
        #[inline(always)]
        pub fn from_bits(u: u32x8) -> Self {
            // SAFETY: module doc.
            unsafe { f32x8(_mm256_castsi256_ps(u.0)) }
        }
        /// The C library's `expf` per lane (not on the step's path; `exp_nonpos` is).
        #[inline(always)]
        pub fn exp(self) -> Self {
            f32x8::from(self.to_array().map(f32::exp))
        }
        #[inline(always)]
        pub fn reduce_add(self) -> f32 {
            self.to_array().iter().sum()
        }
    }
    impl u32x8 {
        #[inline(always)]
        pub fn splat(x: u32) -> Self {
            // SAFETY: module doc.
            unsafe { u32x8(_mm256_set1_epi32(x as i32)) }
        }
        #[inline(always)]
        pub fn eq(self, o: Self) -> m32x8 {
            // SAFETY: module doc.
            unsafe { m32x8(_mm256_castsi256_ps(_mm256_cmpeq_epi32(self.0, o.0))) }
        }
    }
    impl m32x8 {
        #[inline(always)]
        pub fn all(self) -> bool {
            // SAFETY: module doc.
            unsafe { _mm256_movemask_ps(self.0) == 0xff }
        }
        #[inline(always)]
        pub fn any(self) -> bool {
            // SAFETY: module doc.
            unsafe { _mm256_movemask_ps(self.0) != 0 }
        }
        #[inline(always)]
        pub fn select(self, a: f32x8, b: f32x8) -> f32x8 {
            // SAFETY: module doc.
            unsafe { f32x8(_mm256_blendv_ps(b.0, a.0, self.0)) }
        }
    }

    /// Sixteen `f32` lanes in an AVX-512 register (AVX-512F).
    #[allow(non_camel_case_types)]
    #[derive(Debug, Clone, Copy)]
    #[repr(transparent)]
    pub struct f32x16(pub __m512);
    /// Sixteen `u32` lanes (the bits of an [`f32x16`]).
    #[allow(non_camel_case_types)]
    #[derive(Debug, Clone, Copy)]
    #[repr(transparent)]
    pub struct u32x16(pub __m512i);
    /// A lane mask of an [`f32x16`]: an AVX-512 mask register, one bit per lane.
    #[allow(non_camel_case_types)]
    #[derive(Debug, Clone, Copy)]
    #[repr(transparent)]
    pub struct m32x16(pub __mmask16);

    vec_binop!(f32x16, Add, add, _mm512_add_ps);
    vec_binop!(f32x16, Sub, sub, _mm512_sub_ps);
    vec_binop!(f32x16, Mul, mul, _mm512_mul_ps);
    vec_binop!(f32x16, Div, div, _mm512_div_ps);
    vec_binop!(u32x16, BitAnd, bitand, _mm512_and_si512);
    vec_binop!(u32x16, BitXor, bitxor, _mm512_xor_si512);
    vec_binop!(u32x16, Add, add, _mm512_add_epi32);

    impl BitAnd for m32x16 {
        type Output = Self;
        #[inline(always)]
        fn bitand(self, o: Self) -> Self {
            m32x16(self.0 & o.0)
        }
    }
    impl BitOr for m32x16 {
        type Output = Self;
        #[inline(always)]
        fn bitor(self, o: Self) -> Self {
            m32x16(self.0 | o.0)
        }
    }
    impl Not for m32x16 {
        type Output = Self;
        #[inline(always)]
        fn not(self) -> Self {
            m32x16(!self.0)
        }
    }
    impl Neg for f32x16 {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            f32x16::from_bits(self.to_bits() ^ u32x16::splat(0x8000_0000))
        }
    }
    impl Shl<u32> for u32x16 {
        type Output = Self;
        #[inline(always)]
        fn shl(self, s: u32) -> Self {
            // SAFETY: module doc.
            unsafe { u32x16(_mm512_sll_epi32(self.0, _mm_cvtsi32_si128(s as i32))) }
        }
    }
    impl From<[f32; 16]> for f32x16 {
        #[inline(always)]
        fn from(a: [f32; 16]) -> Self {
            // SAFETY: module doc; `a` holds sixteen f32.
            unsafe { f32x16(_mm512_loadu_ps(a.as_ptr())) }
        }
    }

    impl f32x16 {
        #[inline(always)]
        pub fn splat(x: f32) -> Self {
            // SAFETY: module doc.
            unsafe { f32x16(_mm512_set1_ps(x)) }
        }
        #[inline(always)]
        pub fn to_array(self) -> [f32; 16] {
            // SAFETY: an __m512 is sixteen f32 in lane order.
            unsafe { std::mem::transmute::<__m512, [f32; 16]>(self.0) }
        }
        #[inline(always)]
        pub fn mul_add(self, a: Self, b: Self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x16(_mm512_fmadd_ps(self.0, a.0, b.0)) }
        }
        #[inline(always)]
        pub fn mul_neg_add(self, a: Self, b: Self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x16(_mm512_fnmadd_ps(self.0, a.0, b.0)) }
        }
        #[inline(always)]
        pub fn abs(self) -> Self {
            f32x16::from_bits(self.to_bits() & u32x16::splat(0x7fff_ffff))
        }
        #[inline(always)]
        pub fn floor(self) -> Self {
            // SAFETY: module doc.
            unsafe {
                f32x16(_mm512_roundscale_ps::<
                    { _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC },
                >(self.0))
            }
        }
        #[inline(always)]
        pub fn sqrt(self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x16(_mm512_sqrt_ps(self.0)) }
        }
        #[inline(always)]
        pub fn max_ps(self, o: Self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x16(_mm512_max_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn min_ps(self, o: Self) -> Self {
            // SAFETY: module doc.
            unsafe { f32x16(_mm512_min_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn lt(self, o: Self) -> m32x16 {
            // SAFETY: module doc.
            unsafe { m32x16(_mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn gt(self, o: Self) -> m32x16 {
            // SAFETY: module doc.
            unsafe { m32x16(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn ge(self, o: Self) -> m32x16 {
            // SAFETY: module doc.
            unsafe { m32x16(_mm512_cmp_ps_mask::<_CMP_GE_OQ>(self.0, o.0)) }
        }
        /// The exponent field is not all ones.
        #[inline(always)]
        pub fn is_finite(self) -> m32x16 {
            let e = u32x16::splat(0x7f80_0000);
            !(self.to_bits() & e).eq(e)
        }
        #[inline(always)]
        pub fn to_bits(self) -> u32x16 {
            // SAFETY: module doc.
            unsafe { u32x16(_mm512_castps_si512(self.0)) }
        }
        #[inline(always)]
        pub fn from_bits(u: u32x16) -> Self {
            // SAFETY: module doc.
            unsafe { f32x16(_mm512_castsi512_ps(u.0)) }
        }
        /// The C library's `expf` per lane (not on the step's path; `exp_nonpos` is).
        #[inline(always)]
        pub fn exp(self) -> Self {
            f32x16::from(self.to_array().map(f32::exp))
        }
        #[inline(always)]
        pub fn reduce_add(self) -> f32 {
            self.to_array().iter().sum()
        }
    }
    impl u32x16 {
        #[inline(always)]
        pub fn splat(x: u32) -> Self {
            // SAFETY: module doc.
            unsafe { u32x16(_mm512_set1_epi32(x as i32)) }
        }
        #[inline(always)]
        pub fn eq(self, o: Self) -> m32x16 {
            // SAFETY: module doc.
            unsafe { m32x16(_mm512_cmpeq_epi32_mask(self.0, o.0)) }
        }
    }
    impl m32x16 {
        #[inline(always)]
        pub fn all(self) -> bool {
            self.0 == 0xffff
        }
        #[inline(always)]
        pub fn any(self) -> bool {
            self.0 != 0
        }
        #[inline(always)]
        pub fn select(self, a: f32x16, b: f32x16) -> f32x16 {
            // SAFETY: module doc.
            unsafe { f32x16(_mm512_mask_blend_ps(self.0, b.0, a.0)) }
        }
    }
}

// The assign operators of every lane type, from its binary ones.
macro_rules! assign_ops {
    ($($ty:ty),* $(,)?) => {$(
        impl AddAssign for $ty {
            #[inline(always)]
            fn add_assign(&mut self, o: Self) {
                *self = *self + o;
            }
        }
        impl SubAssign for $ty {
            #[inline(always)]
            fn sub_assign(&mut self, o: Self) {
                *self = *self - o;
            }
        }
        impl MulAssign for $ty {
            #[inline(always)]
            fn mul_assign(&mut self, o: Self) {
                *self = *self * o;
            }
        }
    )*};
}
assign_ops!(Portable<8>, Portable<16>);
#[cfg(target_arch = "x86_64")]
assign_ops!(x86::f32x8, x86::f32x16);
