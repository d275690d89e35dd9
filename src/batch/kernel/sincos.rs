//! `sin` and `cos` of four lanes, the bits of `crate::math::sin_cos` (the `libm` crate's
//! `sincos`, a port of musl's, ARCHITECTURE.md §3) in every lane.
//!
//! For `2^-27 sqrt(2) <~ |x| <~ pi/4` (the same bounds as `libm`'s, on the high word of `|x|`),
//! `libm` evaluates its two kernels `k_sin(x, 0, 0)` and `k_cos(x, 0)`, polynomials without a
//! branch: the lanes evaluate them here with the same operations in the same order. The joint
//! angles of a gimbal inside its field of regard (±20° in pitch) always take this path. A lane
//! outside it (an argument that needs reduction, a tiny one, or not a finite number) takes
//! `libm`'s own `sincos`, alone.

use super::lanes::{F64s, Mask, LANES};

// `libm`'s k_sin and k_cos coefficients (src/math/k_sin.rs, k_cos.rs), written as libm writes
// them (clippy's excessive_precision is allowed on the module: the literals are the doubles)
const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;
const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// `libm` takes its kernels without reduction where the high word of `|x|` is at most
/// `0x3fe921fb`: where `|x|` is below the double whose high word is one more.
const KERNEL_BELOW: f64 = f64::from_bits(0x3fe9_21fc_0000_0000);
/// ... and at least `0x3e46a09e` (below, it returns `(x, 1)`).
const KERNEL_FROM: f64 = f64::from_bits(0x3e46_a09e_0000_0000);

/// `libm`'s `k_sin(x, 0.0, 0)`.
#[inline(always)]
fn k_sin<V: F64s>(x: V) -> V {
    let s = V::splat;
    let z = x * x;
    let w = z * z;
    let r = s(S2) + z * (s(S3) + z * s(S4)) + z * w * (s(S5) + z * s(S6));
    let v = z * x;
    x + v * (s(S1) + z * r)
}

/// `libm`'s `k_cos(x, 0.0)`.
#[inline(always)]
fn k_cos<V: F64s>(x: V) -> V {
    let s = V::splat;
    let y = s(0.0);
    let z = x * x;
    let w = z * z;
    let r = z * (s(C1) + z * (s(C2) + z * s(C3))) + w * w * (s(C4) + z * (s(C5) + z * s(C6)));
    let hz = s(0.5) * z;
    let w = s(1.0) - hz;
    w + (((s(1.0) - w) - hz) + (z * r - x * y))
}

/// `(sin x, cos x)` lane by lane, each lane the bits of `crate::math::sin_cos` (module docs).
#[inline(always)]
pub(crate) fn sin_cos<V: F64s>(x: V) -> (V, V) {
    let ax = x.abs();
    let kernel = ax.lt(V::splat(KERNEL_BELOW)) & ax.ge(V::splat(KERNEL_FROM));
    let (s, c) = (k_sin(x), k_cos(x));
    let k = kernel.bits();
    if k == (1 << LANES) - 1 {
        return (s, c);
    }
    let (xs, mut ss, mut cs) = (x.to_array(), s.to_array(), c.to_array());
    for l in 0..LANES {
        if k & (1 << l) == 0 {
            (ss[l], cs[l]) = crate::math::sin_cos(xs[l]);
        }
    }
    (V::from_array(ss), V::from_array(cs))
}

#[cfg(test)]
mod tests {
    use super::super::lanes::Portable;
    use super::*;
    use proptest::prelude::*;

    fn check<V: F64s>(x: [f64; LANES]) {
        let (s, c) = sin_cos(V::from_array(x));
        for l in 0..LANES {
            let (ws, wc) = crate::math::sin_cos(x[l]);
            assert_eq!(s.to_array()[l].to_bits(), ws.to_bits(), "sin {:e}", x[l]);
            assert_eq!(c.to_array()[l].to_bits(), wc.to_bits(), "cos {:e}", x[l]);
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn check_avx2(x: [f64; LANES]) {
        check::<super::super::lanes::Avx2>(x);
    }

    fn both(x: [f64; LANES]) {
        check::<Portable>(x);
        #[cfg(target_arch = "x86_64")]
        if super::super::Kernel::avx2_available() {
            // SAFETY: AVX2 and FMA were detected
            #[allow(unsafe_code)]
            unsafe {
                check_avx2(x)
            };
        }
    }

    fn angle() -> impl Strategy<Value = f64> {
        prop_oneof![
            -0.8f64..0.8,
            -1e-7f64..1e-7,
            -1e3f64..1e3,
            (0u64..1 << 20).prop_map(|k| f64::from_bits(0x3fe9_21fb_0000_0000 + (k << 12))),
            (0u64..1 << 20).prop_map(|k| -f64::from_bits(0x3e46_a09e_0000_0000 - (k << 10))),
            Just(0.0),
            Just(-0.0),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(std::f64::consts::FRAC_PI_4),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        #[test]
        fn the_lanes_give_libms_bits(x in prop::array::uniform4(angle())) {
            both(x);
        }
    }

    #[test]
    fn the_kernel_bounds_are_libms() {
        // the last kernel argument and the first reduced one, the first kernel argument and
        // the last tiny one, on both sides
        let edge = |b: u64| {
            [
                f64::from_bits(b),
                -f64::from_bits(b),
                f64::from_bits(b - 1),
                -f64::from_bits(b + 1),
            ]
        };
        for b in [
            0x3fe9_21fb_ffff_ffff,
            0x3fe9_21fc_0000_0000,
            0x3e46_a09e_0000_0000,
            0x3e46_a09d_ffff_ffff,
        ] {
            both(edge(b));
        }
    }
}
