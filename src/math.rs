//! Linear-algebra aliases and the rotation conventions of the paper (ARCHITECTURE.md §3).
//!
//! `R_i(x) = exp(x * tilde(u_i))` is the *active* rotation by `x` about axis `i`. The paper
//! transforms components from a parent frame to a rotated child frame with `R_i(-x)`, e.g.
//! `v^(a) = R3(-psi_a) v^(b)` and `v^(m) = R2(-theta_m) v^(a)`.

use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2, Vector3};

/// A 3-vector of f64 (components in some frame; the frame is named where it is used).
pub type Vec3 = Vector3<f64>;
/// A 3x3 matrix of f64.
pub type Mat3 = Matrix3<f64>;
/// A 2-vector of f64, used for the two joints `[yaw, pitch]`.
pub type Vec2 = Vector2<f64>;
/// A 2x2 matrix of f64 (the reduced mass matrix).
pub type Mat2 = Matrix2<f64>;
/// The 12-row matrices of Eqn 12.
pub type Mat12x2 = SMatrix<f64, 12, 2>;
/// `R-hat` of Eqn 12 (12x10).
pub type Mat12x10 = SMatrix<f64, 12, 10>;
/// A 12x12 system matrix.
pub type Mat12 = SMatrix<f64, 12, 12>;
/// A 12-vector (right-hand sides of Eqn 12).
pub type Vec12 = SVector<f64, 12>;
/// The 10 reactions, in the paper's order: `F_a/m^(a) (3), F_a/b^(a) (3), M_amx, M_amz, M_abx, M_aby`
/// (N and N m).
pub type Reactions = SVector<f64, 10>;

/// Unit vector along x.
pub const U1: Vec3 = Vec3::new(1.0, 0.0, 0.0);
/// Unit vector along y.
pub const U2: Vec3 = Vec3::new(0.0, 1.0, 0.0);
/// Unit vector along z.
pub const U3: Vec3 = Vec3::new(0.0, 0.0, 1.0);

/// The gimbal's joint state `[psi_a, psi_a_dot, theta_m, theta_m_dot]` (rad, rad/s).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct State {
    /// Yaw (azimuth) angle of the outer gimbal relative to the base, rad.
    pub psi: f64,
    /// Yaw rate, rad/s.
    pub psi_dot: f64,
    /// Pitch (elevation) angle of the inner gimbal relative to the outer gimbal, rad.
    pub theta: f64,
    /// Pitch rate, rad/s.
    pub theta_dot: f64,
}

impl State {
    /// From `[psi_a, psi_a_dot, theta_m, theta_m_dot]`.
    pub fn from_array(x: [f64; 4]) -> Self {
        Self {
            psi: x[0],
            psi_dot: x[1],
            theta: x[2],
            theta_dot: x[3],
        }
    }
    /// As `[psi_a, psi_a_dot, theta_m, theta_m_dot]`.
    pub fn to_array(self) -> [f64; 4] {
        [self.psi, self.psi_dot, self.theta, self.theta_dot]
    }
    /// The joint rates `[psi_a_dot, theta_m_dot]`.
    pub fn rates(&self) -> Vec2 {
        Vec2::new(self.psi_dot, self.theta_dot)
    }
    /// True when all four entries are finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// `(sin x, cos x)`, as the `libm` crate (a port of musl's) computes them. The crate takes all
/// its sines and cosines from here rather than from the platform's libm, whose results differ
/// between libc versions and between the code paths a CPU selects (glibc picks an FMA variant at
/// load time): the same rollout then has the same bits on every machine. It is also cheaper than
/// glibc's `sincos` (about 100 instructions for 130), which matters at some twenty calls per
/// env-step (ARCHITECTURE.md §3, Numerics).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// The sine and cosine of one angle, computed once by [`SinCos::of`] and handed to everything
/// evaluated at that angle: at the end of a plant step the true pitch angle enters the plant's
/// reduced form, the residual's inverse model and the gyro, and the measured one enters the gyro's
/// joint rates and the inverse model again (ARCHITECTURE.md §6). The values are those of
/// [`sin_cos`], so sharing them changes no bit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SinCos {
    /// `sin x`.
    pub sin: f64,
    /// `cos x`.
    pub cos: f64,
}

impl SinCos {
    /// `sin x` and `cos x` ([`sin_cos`]).
    #[inline]
    pub fn of(x: f64) -> Self {
        let (sin, cos) = sin_cos(x);
        Self { sin, cos }
    }
}

impl std::ops::Neg for SinCos {
    type Output = Self;
    /// The sine and cosine of `-x`: `libm`'s sine is odd and its cosine even to the bit (its
    /// argument reduction and kernels are sign-symmetric; `tests` check it), so this is
    /// `SinCos::of(-x)` exactly.
    #[inline]
    fn neg(self) -> Self {
        Self {
            sin: -self.sin,
            cos: self.cos,
        }
    }
}

/// `sin x` (see [`sin_cos`]).
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// `cos x` (see [`sin_cos`]).
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// The skew-symmetric cross-product matrix: `tilde(a) * b == a x b`.
#[inline]
pub fn tilde(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Active rotation about x: `R1(x) = exp(x * tilde(u1))`.
#[inline]
pub fn rot1(x: f64) -> Mat3 {
    let (s, c) = sin_cos(x);
    Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Active rotation about y: `R2(x) = exp(x * tilde(u2))`.
#[inline]
pub fn rot2(x: f64) -> Mat3 {
    rot2_of(SinCos::of(x))
}

/// [`rot2`] of the angle whose sine and cosine are `sc`.
#[inline]
pub fn rot2_of(sc: SinCos) -> Mat3 {
    let (s, c) = (sc.sin, sc.cos);
    Mat3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Active rotation about z: `R3(x) = exp(x * tilde(u3))`.
#[inline]
pub fn rot3(x: f64) -> Mat3 {
    let (s, c) = sin_cos(x);
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The inertial-to-base component transform for 3-2-1 Euler angles `[yaw, pitch, roll]`:
/// `v^(b) = R1(-roll) R2(-pitch) R3(-yaw) v^(o)`.
#[inline]
pub fn c_base_from_inertial(euler321: &Vec3) -> Mat3 {
    if *euler321 == Vec3::zeros() {
        return Mat3::identity();
    }
    rot1(-euler321.z) * rot2(-euler321.y) * rot3(-euler321.x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn sin_cos_is_within_an_ulp_of_the_platform(x in -1e3f64..1e3) {
            // both are faithful (< 1 ulp); they may differ by one ulp, never more
            let ulp = |v: f64| f64::from_bits(v.abs().to_bits() + 1) - v.abs();
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            prop_assert!((s - s0).abs() <= ulp(s0) && (c - c0).abs() <= ulp(c0), "{:e}", x);
        }
    }

    proptest! {
        #[test]
        fn sin_cos_is_exactly_odd_and_even(x in -1e7f64..1e7, e in -30i32..30) {
            // over several magnitudes, so that every branch of the argument reduction is taken
            let x = x * 2f64.powi(e);
            let (p, n) = (SinCos::of(x), SinCos::of(-x));
            prop_assert_eq!(n.sin.to_bits(), (-p).sin.to_bits(), "{:e}", x);
            prop_assert_eq!(n.cos.to_bits(), (-p).cos.to_bits(), "{:e}", x);
            prop_assert_eq!(rot2_of(p), rot2(x));
        }
    }

    #[test]
    fn sin_cos_is_odd_and_even_at_the_reduction_boundaries() {
        use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
        let mut xs = vec![0.0, 1e-300, 1e300, f64::MAX, f64::MIN_POSITIVE];
        for k in 1..=12 {
            for b in [
                FRAC_PI_4 * k as f64,
                FRAC_PI_2 * k as f64,
                FRAC_PI_2 * 2f64.powi(19 + k),
            ] {
                let bits = b.to_bits();
                xs.extend((bits - 3..=bits + 3).map(f64::from_bits));
            }
        }
        for x in xs {
            let (p, n) = (SinCos::of(x), SinCos::of(-x));
            assert_eq!(
                (n.sin.to_bits(), n.cos.to_bits()),
                ((-p).sin.to_bits(), (-p).cos.to_bits()),
                "{x:e}"
            );
        }
    }

    #[test]
    fn rotations_are_exponentials_of_tilde() {
        // R_i(x) = exp(x tilde(u_i)): check against a truncated series.
        for (rot, u) in [(rot1 as fn(f64) -> Mat3, U1), (rot2, U2), (rot3, U3)] {
            let x = 0.7;
            let a = tilde(&u) * x;
            let mut term = Mat3::identity();
            let mut sum = Mat3::identity();
            for k in 1..30 {
                term = term * a / k as f64;
                sum += term;
            }
            assert!((rot(x) - sum).norm() < 1e-14);
        }
    }

    #[test]
    fn design_component_transforms() {
        // ARCHITECTURE.md §3: R3(-psi) = [[c, s, 0], [-s, c, 0], [0, 0, 1]], R2(-theta) = [[c, 0, -s], [0, 1, 0], [s, 0, c]].
        let (s, c) = 0.3f64.sin_cos();
        assert_eq!(rot3(-0.3), Mat3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0));
        assert_eq!(rot2(-0.3), Mat3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c));
    }

    #[test]
    fn tilde_is_cross_product() {
        let a = Vec3::new(0.3, -1.2, 2.0);
        let b = Vec3::new(-0.5, 0.25, 4.0);
        assert!((tilde(&a) * b - a.cross(&b)).norm() < 1e-15);
    }
}
