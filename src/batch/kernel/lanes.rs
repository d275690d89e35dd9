//! Four f64 lanes and their operations, for the SIMD kernel (ARCHITECTURE.md §6, "Kernels").
//!
//! Every operation computes, lane by lane, the IEEE result of the same scalar operation: no fused
//! multiply-add (the scalar path has none: Rust never contracts `a * b + c`), no reassociation, no
//! approximate reciprocal. Code written with these lanes in the scalar code's order therefore gives
//! each lane the bits the scalar code gives its env.
//!
//! Two implementations: [`Avx2`] (`std::arch` intrinsics on `__m256d`, used only inside functions
//! compiled with `#[target_feature(enable = "avx2,fma")]` and called after the CPU was detected to
//! have both, see `super::Kernel`), and [`Portable`] (plain arrays, which the compiler may
//! vectorize for whatever the build targets), for other CPUs and for the tests.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// Lanes per block.
pub(crate) const LANES: usize = 4;

/// One f64 per lane, as the blocks store them (aligned for whole-vector loads and stores).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct Lane(pub(crate) [f64; LANES]);

/// A lane mask: lane `l` is bit `l` of [`Mask::bits`].
pub(crate) trait Mask: Copy + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self> {
    /// The lanes set, lane `l` as bit `l`.
    fn bits(self) -> u8;
    /// The mask whose lanes are the bits of `b` (lane `l` set where bit `l` is).
    fn from_bits(b: u8) -> Self;
}

/// Four f64 lanes (see the module docs).
pub(crate) trait F64s:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// The lane mask of comparisons.
    type M: Mask;
    /// `v` in every lane.
    fn splat(v: f64) -> Self;
    /// The lanes of `a`.
    fn from_array(a: [f64; LANES]) -> Self;
    /// The lanes as an array.
    fn to_array(self) -> [f64; LANES];
    /// The lanes stored in `l`.
    #[inline(always)]
    fn load(l: &Lane) -> Self {
        Self::from_array(l.0)
    }
    /// Store the lanes in `l`.
    #[inline(always)]
    fn store(self, l: &mut Lane) {
        l.0 = self.to_array();
    }
    /// `|x|` (the sign bit cleared, as `f64::abs`).
    fn abs(self) -> Self;
    /// Rounded towards zero (`f64::trunc`).
    fn trunc(self) -> Self;
    /// `self < o` (false where either is NaN).
    fn lt(self, o: Self) -> Self::M;
    /// `self <= o`.
    fn le(self, o: Self) -> Self::M;
    /// `self > o`.
    fn gt(self, o: Self) -> Self::M;
    /// `self >= o`.
    fn ge(self, o: Self) -> Self::M;
    /// `self == o` (IEEE: `-0.0 == 0.0`, NaN never).
    fn eq(self, o: Self) -> Self::M;
    /// `self != o` (IEEE: true where either is NaN).
    fn ne(self, o: Self) -> Self::M;
    /// `a` where `m` is set, else `b`.
    fn select(m: Self::M, a: Self, b: Self) -> Self;
    /// Each lane as an observation entry: `v as f32`, clipped to `[-bound, bound]`, 0 where the
    /// `f32` is not finite (`task::observation`'s `obs_value`).
    fn obs_f32(self, bound: f32) -> [f32; LANES];
}

/// `x.clamp(lo, hi)` lane by lane, as `f64::clamp` computes it (`lo` where `x < lo`, then `hi`
/// where the result `> hi`; a NaN stays), without its panic for `lo > hi` (callers select the
/// lanes where it would not have been called).
#[inline(always)]
pub(crate) fn clamp<V: F64s>(x: V, lo: V, hi: V) -> V {
    let r = V::select(x.lt(lo), lo, x);
    V::select(r.gt(hi), hi, r)
}

/// `a.max(b)` lane by lane for lanes that are not NaN and not a pair of zeros of opposite signs
/// (the two cases where `f64::max` is not the larger operand; callers rule them out).
#[inline(always)]
pub(crate) fn max<V: F64s>(a: V, b: V) -> V {
    V::select(a.lt(b), b, a)
}

/// `a.min(b)` lane by lane, under the conditions of [`max`].
#[inline(always)]
pub(crate) fn min<V: F64s>(a: V, b: V) -> V {
    V::select(b.lt(a), b, a)
}

/// `x.round()` lane by lane: to the nearest integer, halves away from zero (exact, as any
/// correct rounding; the sign of a zero kept).
#[inline(always)]
pub(crate) fn round<V: F64s>(x: V) -> V {
    let t = x.trunc();
    // (`x - t`, the fraction, is exact; `t ± 1` too: |t| < 2^53 wherever the fraction is not 0)
    let up = (x - t).abs().ge(V::splat(0.5));
    let one = V::select(x.lt(V::splat(0.0)), V::splat(-1.0), V::splat(1.0));
    V::select(up, t + one, t)
}

/// The lanes where `x` is finite (neither infinite nor NaN).
#[inline(always)]
pub(crate) fn finite<V: F64s>(x: V) -> V::M {
    x.abs().lt(V::splat(f64::INFINITY))
}

/// Plain arrays: the lanes of any CPU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Portable([f64; LANES]);

/// The mask of [`Portable`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct PortableMask([bool; LANES]);

macro_rules! portable_binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Portable {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Self([self.0[0] $op o.0[0], self.0[1] $op o.0[1], self.0[2] $op o.0[2], self.0[3] $op o.0[3]])
            }
        }
    };
}
portable_binop!(Add, add, +);
portable_binop!(Sub, sub, -);
portable_binop!(Mul, mul, *);
portable_binop!(Div, div, /);

impl Neg for Portable {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self(self.0.map(|v| -v))
    }
}

macro_rules! portable_maskop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for PortableMask {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Self([self.0[0] $op o.0[0], self.0[1] $op o.0[1], self.0[2] $op o.0[2], self.0[3] $op o.0[3]])
            }
        }
    };
}
portable_maskop!(BitAnd, bitand, &);
portable_maskop!(BitOr, bitor, |);

impl Not for PortableMask {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Self(self.0.map(|b| !b))
    }
}

impl Mask for PortableMask {
    #[inline(always)]
    fn bits(self) -> u8 {
        self.0.iter().enumerate().fold(0, |b, (l, &s)| b | (u8::from(s) << l))
    }
    #[inline(always)]
    fn from_bits(b: u8) -> Self {
        Self([0, 1, 2, 3].map(|l| b & (1 << l) != 0))
    }
}

macro_rules! portable_cmp {
    ($f:ident, $op:tt) => {
        #[inline(always)]
        fn $f(self, o: Self) -> PortableMask {
            PortableMask([0, 1, 2, 3].map(|l| self.0[l] $op o.0[l]))
        }
    };
}

impl F64s for Portable {
    type M = PortableMask;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Self([v; LANES])
    }
    #[inline(always)]
    fn from_array(a: [f64; LANES]) -> Self {
        Self(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; LANES] {
        self.0
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Self(self.0.map(f64::abs))
    }
    #[inline(always)]
    fn trunc(self) -> Self {
        Self(self.0.map(f64::trunc))
    }
    portable_cmp!(lt, <);
    portable_cmp!(le, <=);
    portable_cmp!(gt, >);
    portable_cmp!(ge, >=);
    portable_cmp!(eq, ==);
    portable_cmp!(ne, !=);
    #[inline(always)]
    fn select(m: PortableMask, a: Self, b: Self) -> Self {
        Self([0, 1, 2, 3].map(|l| if m.0[l] { a.0[l] } else { b.0[l] }))
    }
    #[inline(always)]
    fn obs_f32(self, bound: f32) -> [f32; LANES] {
        self.0.map(|v| {
            let f = v as f32;
            if f.is_finite() {
                f.clamp(-bound, bound)
            } else {
                0.0
            }
        })
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx2::Avx2;

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! The AVX2 lanes. A value of these types is made only by code that runs inside a function
    //! compiled with `#[target_feature(enable = "avx2,fma")]` and called after the CPU was
    //! detected to have AVX2 and FMA (`super::super::Kernel`): the intrinsics below are then
    //! available (they are inlined into that function), which is what makes their `unsafe`
    //! blocks sound. No FMA instruction is used (see the parent module).
    #![allow(unsafe_code)]

    use super::{F64s, Mask, LANES};
    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

    /// Four f64 lanes in a `__m256d`.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx2(__m256d);

    /// A lane mask: all ones or all zeros per lane.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx2Mask(__m256d);

    macro_rules! binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx2 {
                type Output = Self;
                #[inline(always)]
                fn $f(self, o: Self) -> Self {
                    // SAFETY: see the module docs
                    Self(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    binop!(Add, add, _mm256_add_pd);
    binop!(Sub, sub, _mm256_sub_pd);
    binop!(Mul, mul, _mm256_mul_pd);
    binop!(Div, div, _mm256_div_pd);

    impl Neg for Avx2 {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            // SAFETY: see the module docs (the sign bit flipped, as `-x` does)
            Self(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    macro_rules! maskop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx2Mask {
                type Output = Self;
                #[inline(always)]
                fn $f(self, o: Self) -> Self {
                    // SAFETY: see the module docs
                    Self(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    maskop!(BitAnd, bitand, _mm256_and_pd);
    maskop!(BitOr, bitor, _mm256_or_pd);

    impl Not for Avx2Mask {
        type Output = Self;
        #[inline(always)]
        fn not(self) -> Self {
            // SAFETY: see the module docs
            Self(unsafe { _mm256_xor_pd(self.0, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))) })
        }
    }

    impl Mask for Avx2Mask {
        #[inline(always)]
        fn bits(self) -> u8 {
            // SAFETY: see the module docs (the four sign bits; the lanes are all ones or zeros)
            (unsafe { _mm256_movemask_pd(self.0) } & 0xf) as u8
        }
        #[inline(always)]
        fn from_bits(b: u8) -> Self {
            let lane = |l: u8| if b & (1 << l) != 0 { -1i64 } else { 0 };
            // SAFETY: see the module docs
            Self(unsafe { _mm256_castsi256_pd(_mm256_set_epi64x(lane(3), lane(2), lane(1), lane(0))) })
        }
    }

    macro_rules! cmp {
        ($f:ident, $pred:ident) => {
            #[inline(always)]
            fn $f(self, o: Self) -> Avx2Mask {
                // SAFETY: see the module docs (ordered, quiet predicates: false where a lane is
                // NaN, as Rust's comparisons; `NEQ_UQ` true there, as `!=`)
                Avx2Mask(unsafe { _mm256_cmp_pd::<$pred>(self.0, o.0) })
            }
        };
    }

    impl F64s for Avx2 {
        type M = Avx2Mask;
        #[inline(always)]
        fn splat(v: f64) -> Self {
            // SAFETY: see the module docs
            Self(unsafe { _mm256_set1_pd(v) })
        }
        #[inline(always)]
        fn from_array(a: [f64; LANES]) -> Self {
            // SAFETY: see the module docs; `a` holds four f64
            Self(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        fn to_array(self) -> [f64; LANES] {
            let mut a = [0.0; LANES];
            // SAFETY: see the module docs; `a` holds four f64
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn load(l: &super::Lane) -> Self {
            // SAFETY: see the module docs; a `Lane` is four f64, 32-byte aligned
            Self(unsafe { _mm256_load_pd(l.0.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, l: &mut super::Lane) {
            // SAFETY: see the module docs; a `Lane` is four f64, 32-byte aligned
            unsafe { _mm256_store_pd(l.0.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn abs(self) -> Self {
            // SAFETY: see the module docs (the sign bit cleared)
            Self(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
        }
        #[inline(always)]
        fn trunc(self) -> Self {
            // SAFETY: see the module docs
            Self(unsafe { _mm256_round_pd::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(self.0) })
        }
        cmp!(lt, _CMP_LT_OQ);
        cmp!(le, _CMP_LE_OQ);
        cmp!(gt, _CMP_GT_OQ);
        cmp!(ge, _CMP_GE_OQ);
        cmp!(eq, _CMP_EQ_OQ);
        cmp!(ne, _CMP_NEQ_UQ);
        #[inline(always)]
        fn select(m: Avx2Mask, a: Self, b: Self) -> Self {
            // SAFETY: see the module docs (`a` where the mask's sign bit is set)
            Self(unsafe { _mm256_blendv_pd(b.0, a.0, m.0) })
        }
        #[inline(always)]
        fn obs_f32(self, bound: f32) -> [f32; LANES] {
            let mut out = [0.0f32; LANES];
            // SAFETY: see the module docs; `out` holds four f32
            unsafe {
                // (round to nearest, as `as f32`)
                let f = _mm256_cvtpd_ps(self.0);
                let abs = _mm_andnot_ps(_mm_set1_ps(-0.0), f);
                let finite = _mm_cmp_ps::<_CMP_LT_OQ>(abs, _mm_set1_ps(f32::INFINITY));
                let lo = _mm_set1_ps(-bound);
                let hi = _mm_set1_ps(bound);
                let c = _mm_blendv_ps(f, lo, _mm_cmp_ps::<_CMP_LT_OQ>(f, lo));
                let c = _mm_blendv_ps(c, hi, _mm_cmp_ps::<_CMP_GT_OQ>(c, hi));
                _mm_storeu_ps(out.as_mut_ptr(), _mm_and_ps(c, finite));
            }
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn bits(a: [f64; LANES]) -> [u64; LANES] {
        a.map(f64::to_bits)
    }

    /// The helpers on [`Portable`] lanes equal the scalar operations bit for bit.
    fn check_helpers<V: F64s>(x: [f64; 4], y: [f64; 4]) {
        let (vx, vy) = (V::from_array(x), V::from_array(y));
        let lo = [0, 1, 2, 3].map(|l| x[l].min(y[l]));
        let hi = [0, 1, 2, 3].map(|l| x[l].max(y[l]));
        let z = [0, 1, 2, 3].map(|l| x[l] * 0.7 - y[l]);
        let want_clamp = [0, 1, 2, 3].map(|l| z[l].clamp(lo[l], hi[l]));
        assert_eq!(
            bits(clamp(V::from_array(z), V::from_array(lo), V::from_array(hi)).to_array()),
            bits(want_clamp)
        );
        let want_round = x.map(f64::round);
        assert_eq!(bits(round(vx).to_array()), bits(want_round));
        let ops = [
            ((vx + vy).to_array(), [0, 1, 2, 3].map(|l| x[l] + y[l])),
            ((vx - vy).to_array(), [0, 1, 2, 3].map(|l| x[l] - y[l])),
            ((vx * vy).to_array(), [0, 1, 2, 3].map(|l| x[l] * y[l])),
            ((vx / vy).to_array(), [0, 1, 2, 3].map(|l| x[l] / y[l])),
            ((-vx).to_array(), x.map(|v| -v)),
            (vx.abs().to_array(), x.map(f64::abs)),
            (max(vx, vy).to_array(), hi),
            (min(vx, vy).to_array(), lo),
        ];
        for (got, want) in ops {
            assert_eq!(bits(got), bits(want));
        }
        let masks = [
            (vx.lt(vy).bits(), [0, 1, 2, 3].map(|l| x[l] < y[l])),
            (vx.le(vy).bits(), [0, 1, 2, 3].map(|l| x[l] <= y[l])),
            (vx.gt(vy).bits(), [0, 1, 2, 3].map(|l| x[l] > y[l])),
            (vx.ge(vy).bits(), [0, 1, 2, 3].map(|l| x[l] >= y[l])),
            (vx.eq(vy).bits(), [0, 1, 2, 3].map(|l| x[l] == y[l])),
            (vx.ne(vy).bits(), [0, 1, 2, 3].map(|l| x[l] != y[l])),
            (finite(vx).bits(), x.map(f64::is_finite)),
        ];
        for (got, want) in masks {
            assert_eq!(got, PortableMask(want).bits());
        }
        let obs = vx.obs_f32(10.0);
        for l in 0..LANES {
            let f = x[l] as f32;
            let want = if f.is_finite() { f.clamp(-10.0, 10.0) } else { 0.0 };
            assert_eq!(obs[l].to_bits(), want.to_bits());
        }
    }

    fn value() -> impl Strategy<Value = f64> {
        prop_oneof![
            -1e3f64..1e3,
            -3.0f64..3.0,
            Just(0.5),
            Just(-0.5),
            Just(2.5),
            Just(-0.0),
            Just(0.0),
            Just(1e300),
            Just(f64::NAN),
            Just(f64::INFINITY),
            (-20i32..20).prop_map(|k| f64::from(k) * 0.5),
        ]
    }

    /// `y` for the helpers' preconditions with `x`: no NaN, no pair of zeros (whose `max` and
    /// `min` `f64` leaves unspecified); `None` where `x` has a NaN.
    fn admissible(x: [f64; 4], mut y: [f64; 4]) -> Option<[f64; 4]> {
        if x.iter().chain(&y).any(|v| v.is_nan()) {
            return None;
        }
        for l in 0..LANES {
            if x[l] == 0.0 && y[l] == 0.0 {
                y[l] = 1.0;
            }
        }
        Some(y)
    }

    proptest! {
        #[test]
        fn portable_lanes_compute_the_scalar_bits(x in prop::array::uniform4(value()), y in prop::array::uniform4(value())) {
            if let Some(y) = admissible(x, y) {
                check_helpers::<Portable>(x, y);
            }
        }

        #[test]
        fn avx2_lanes_compute_the_scalar_bits(x in prop::array::uniform4(value()), y in prop::array::uniform4(value())) {
            #[cfg(target_arch = "x86_64")]
            if let (Some(y), true) = (admissible(x, y), super::super::Kernel::avx2_available()) {
                #[allow(unsafe_code)]
                // SAFETY: AVX2 and FMA were detected
                unsafe { avx2_check(x, y) };
            }
            let _ = (x, y);
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn avx2_check(x: [f64; 4], y: [f64; 4]) {
        check_helpers::<Avx2>(x, y);
    }

    #[test]
    fn masks_round_trip_their_bits() {
        for b in 0..16u8 {
            assert_eq!(PortableMask::from_bits(b).bits(), b);
            assert_eq!((!PortableMask::from_bits(b)).bits(), !b & 0xf);
        }
    }
}
