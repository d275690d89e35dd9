//! The reduced form `M(theta) qdd + h = T` in closed form for a static, level base and no joint
//! friction, under the consistent formulation: the controllers' ideal inverse model
//! ([`crate::plant::residual::InverseModel`]) is evaluated here, at one `sin_cos` and about forty
//! flops, instead of through the Newton–Euler blocks (ARCHITECTURE.md §3, §6).
//!
//! The consistent formulation is the Lagrangian model of the two rigid bodies, so the closed form
//! follows from the kinetic and potential energy. With `c, s = cos(theta), sin(theta)`, the pitch
//! CoG arm in yaw axes `q = R2(theta) r_Gm/m = (c gx + s gz, gy, -s gx + c gz)`, the pitch CoG
//! `p = r_m/a + q` (yaw axes, from joint a) and the pitch body's rate in its own axes
//! `w_m = (-s psi_dot, theta_dot, c psi_dot)`:
//!
//! - `m11 = J_a,zz + m_a (rGa_x^2 + rGa_y^2) + m_m (p_x^2 + p_y^2) + J_m,xx s^2 + J_m,zz c^2
//!   - 2 J_m,xz s c`,
//! - `m12 = -m_m p_y q_z - J_m,xy s + J_m,yz c`,
//! - `m22 = J_m,yy + m_m (gx^2 + gz^2)`,
//!
//! and, as `M` depends on `theta` alone (`dq_x/dtheta = q_z`, `dq_z/dtheta = -q_x`), the
//! Christoffel terms and gravity (`V = m_m g q_z` up to a constant) give
//!
//! - `h1 = m11' psi_dot theta_dot + m12' theta_dot^2`,
//! - `h2 = -m11' psi_dot^2 / 2 - m_m g q_x`,
//!
//! with `m11' = 2 m_m p_x q_z + 2 (J_m,xx - J_m,zz) s c - 2 J_m,xz (c^2 - s^2)` and
//! `m12' = m_m p_y q_x - J_m,xy c - J_m,yz s`. `tests/closed_form.rs` checks it against the
//! Newton–Euler reduced form over random parameters and states.

use crate::error::{GimbalError, Result};
use crate::math::{Mat2, SinCos, State, Vec2};
use crate::model::reduced::Reduced;
use crate::model::{Formulation, Model};

/// The state-independent coefficients of the closed form of one model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosedForm {
    /// `J_a,zz + m_a (rGa_x^2 + rGa_y^2)`, kg m^2.
    pub(crate) yaw_inertia: f64,
    pub(crate) m_m: f64,
    /// `r_m/a` x and y, m.
    pub(crate) rma: [f64; 2],
    /// `r_Gm/m`, m.
    pub(crate) gm: [f64; 3],
    /// `J_m` entries xx, yy, zz, xy, xz, yz, kg m^2.
    pub(crate) jm: [f64; 6],
    /// `J_m,yy + m_m (gx^2 + gz^2)`, kg m^2.
    pub(crate) m22: f64,
    /// `m_m g`, N.
    pub(crate) weight: f64,
}

impl ClosedForm {
    /// The closed form of `model` at a static level base without friction; `None` for the
    /// paper's printed formulation, which is not a Lagrangian model.
    pub fn new(model: &Model) -> Option<Self> {
        if model.formulation != Formulation::Consistent {
            return None;
        }
        let (ja, jm, ga, gm) = (&model.j_a, &model.j_m, &model.r_ga, &model.r_gm);
        // the symmetric part of J_m (a validated tensor is symmetric to 1e-9 of its trace)
        let sym = |r: usize, c: usize| 0.5 * (jm[(r, c)] + jm[(c, r)]);
        Some(Self {
            yaw_inertia: ja[(2, 2)] + model.m_a * (ga.x * ga.x + ga.y * ga.y),
            m_m: model.m_m,
            rma: [model.r_ma.x, model.r_ma.y],
            gm: [gm.x, gm.y, gm.z],
            jm: [jm[(0, 0)], jm[(1, 1)], jm[(2, 2)], sym(0, 1), sym(0, 2), sym(1, 2)],
            m22: jm[(1, 1)] + model.m_m * (gm.x * gm.x + gm.z * gm.z),
            weight: model.m_m * model.g,
        })
    }

    /// The reduced form at `x` (the yaw angle does not enter: a static level base makes the
    /// model invariant under yaw).
    pub fn reduced(&self, x: &State) -> Result<Reduced> {
        self.reduced_with(x, SinCos::of(x.theta))
    }

    /// [`ClosedForm::reduced`] with the sine and cosine of `x.theta` given (`sc`).
    #[inline(always)]
    pub fn reduced_with(&self, x: &State, sc: SinCos) -> Result<Reduced> {
        let (s, c) = (sc.sin, sc.cos);
        let [gx, gy, gz] = self.gm;
        let [jxx, _, jzz, jxy, jxz, jyz] = self.jm;
        let m = self.m_m;
        let qx = c * gx + s * gz;
        let qz = c * gz - s * gx;
        let px = self.rma[0] + qx;
        let py = self.rma[1] + gy;
        let m11 = self.yaw_inertia + m * (px * px + py * py) + jxx * s * s + jzz * c * c - 2.0 * jxz * s * c;
        let m12 = jyz * c - m * py * qz - jxy * s;
        let dm11 = 2.0 * m * px * qz + 2.0 * (jxx - jzz) * s * c - 2.0 * jxz * (c * c - s * s);
        let dm12 = m * py * qx - jxy * c - jyz * s;
        let (wa, wm) = (x.psi_dot, x.theta_dot);
        let bias = Vec2::new(
            dm11 * wa * wm + dm12 * wm * wm,
            -0.5 * dm11 * wa * wa - self.weight * qx,
        );
        let mass = Mat2::new(m11, m12, m12, self.m22);
        if !(mass.iter().all(|v| v.is_finite()) && bias.iter().all(|v| v.is_finite())) {
            return Err(GimbalError::non_finite(
                "reduced mass matrix or bias (overflow: the state is far out of range)",
            ));
        }
        Ok(Reduced { mass, bias })
    }
}
