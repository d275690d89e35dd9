//! The reduced 2x2 form of Eqn 12: `M(q) [psi_dd, theta_dd] + h(q, q_dot, base, friction) = [T_a, T_e]`.
//!
//! Eqn 12 has 12 equations in 2 accelerations and 10 reactions. Its reaction matrix `R` (12x10,
//! rank 10) has a two-dimensional left null space; a basis `P` (2x12) of it, normalised so that
//! `P G = I`-like, eliminates the reactions: `(P G) T = P F qdd - P D`. The basis follows from the
//! block structure of `R` for any moment arms `(p, q, s)` (see [`crate::model::newton_euler::Arms`]),
//! so the reduction is exact for both formulations. Physically, for the consistent formulation,
//! the yaw row is the z-moment about joint a of both bodies and the pitch row the y-moment about
//! joint m of the pitch body.
//!
//! Writing `P = [y1; y2; y3; y4]` by row block, `P R = 0` gives `y2 = c u3`, `y1 = tilde(q) y2`,
//! `y4 = R2(-theta) (c u3 + d u2)` and `y3 = R2(-theta)(tilde(q) - tilde(p)) y2 + tilde(s) y4`;
//! the yaw row takes `(c, d) = (1, 0)`, the pitch row `(0, 1)`.

use nalgebra::SMatrix;

use crate::error::{GimbalError, Result};
use crate::math::{Mat2, State, Vec2, Vec3, U2, U3};
use crate::model::kinematics::Kinematics;
use crate::model::newton_euler::{blocks, pitch_drive_sign, Arms};
use crate::model::{BaseMotion, Model};

/// `M qdd + h = T` at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reduced {
    /// Mass matrix, kg m^2 (symmetric positive definite in the consistent formulation).
    pub mass: Mat2,
    /// Bias torques: Coriolis, centrifugal, gravity, base motion and joint friction, N m.
    pub bias: Vec2,
}

/// The two rows of the left null basis `P` of `R` for the given arms, by 3-column block.
#[inline]
pub fn null_rows(kin: &Kinematics, arms: &Arms) -> [[Vec3; 4]; 2] {
    let row = |c: f64, d: f64| -> [Vec3; 4] {
        let y2 = U3 * c;
        let y1 = arms.q.cross(&y2);
        let y4 = kin.c_ma * (U3 * c + U2 * d);
        let y3 = kin.c_ma * (arms.q - arms.p).cross(&y2) + arms.s.cross(&y4);
        [y1, y2, y3, y4]
    };
    [row(1.0, 0.0), row(0.0, 1.0)]
}

/// The left null basis `P` (2x12) of `R` for the given arms.
pub fn null_basis(kin: &Kinematics, arms: &Arms) -> SMatrix<f64, 2, 12> {
    let rows = null_rows(kin, arms);
    SMatrix::<f64, 2, 12>::from_fn(|i, c| rows[i][c / 3][c % 3])
}

/// `y . c` over the 12 rows, blocks `from..4` (the others are zero in `c`), summed in row order
/// as the matrix product `P c` sums them.
#[inline]
fn dot(y: &[Vec3; 4], c: &[Vec3; 4], from: usize) -> f64 {
    let mut s = 0.0;
    for b in from..4 {
        for k in 0..3 {
            s += y[b][k] * c[b][k];
        }
    }
    s
}

impl Reduced {
    /// The reduced form from precomputed kinematics; `friction = [T_fra, T_frm]`, N m.
    #[inline]
    pub fn from_kinematics(model: &Model, kin: &Kinematics, friction: &Vec2) -> Result<Self> {
        let arms = Arms::new(model, kin);
        let b = blocks(model, kin, friction);
        let p = null_rows(kin, &arms);
        let sign = pitch_drive_sign(model.formulation);
        // P G, P F and P D from the blocks (G-hat as in `assemble_g`)
        let g = &b.g_pitch;
        let pg_te = |y: &[Vec3; 4]| y[1].y * -sign + y[3].x * g.x + y[3].y * g.y + y[3].z * g.z;
        let pg = Mat2::new(p[0][1].z, pg_te(&p[0]), p[1][1].z, pg_te(&p[1]));
        let pf = Mat2::new(
            dot(&p[0], &b.f_psi, 0),
            dot(&p[0], &b.f_theta, 2),
            dot(&p[1], &b.f_psi, 0),
            dot(&p[1], &b.f_theta, 2),
        );
        let pd = Vec2::new(dot(&p[0], &b.d, 0), dot(&p[1], &b.d, 0));
        let pg_inv = pg.try_inverse().ok_or_else(|| GimbalError::Singular {
            what: "P G of the reduced form".into(),
        })?;
        let mass = pg_inv * pf;
        let bias = -(pg_inv * pd);
        if !(mass.iter().all(|v| v.is_finite()) && bias.iter().all(|v| v.is_finite())) {
            return Err(GimbalError::non_finite(
                "reduced mass matrix or bias (overflow: the state is far out of range)",
            ));
        }
        Ok(Self { mass, bias })
    }

    /// The reduced form at `state` under `base` with joint friction `[T_fra, T_frm]`.
    pub fn new(model: &Model, state: &State, base: &BaseMotion, friction: &Vec2) -> Result<Self> {
        Self::from_kinematics(model, &Kinematics::new(model, state, base), friction)
    }

    /// Accelerations for the drive torques `[T_a, T_e]`: `M^-1 (T - h)`, rad/s^2. Inlined
    /// always: seven calls a step, and the inliner's choice otherwise follows the codegen-unit
    /// partitioning (ARCHITECTURE.md §6).
    #[inline(always)]
    pub fn accelerations(&self, torque: &Vec2) -> Result<Vec2> {
        let rhs = torque - self.bias;
        let m = &self.mass;
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        if !(det.is_finite() && det.abs() > 1e-300) {
            return Err(GimbalError::Singular {
                what: "reduced mass matrix".into(),
            });
        }
        let x = Vec2::new(
            m[(1, 1)] * rhs.x - m[(0, 1)] * rhs.y,
            m[(0, 0)] * rhs.y - m[(1, 0)] * rhs.x,
        ) / det;
        if x.iter().all(|v| v.is_finite()) {
            Ok(x)
        } else {
            Err(GimbalError::non_finite("accelerations"))
        }
    }

    /// Drive torques for the accelerations `qdd`: `M qdd + h`, N m.
    pub fn torques(&self, qdd: &Vec2) -> Vec2 {
        self.mass * qdd + self.bias
    }
}
