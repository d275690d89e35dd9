//! Kinematics of the chain base -> yaw gimbal -> pitch gimbal (Appendix A, Eqns A1–A10, 3, 6).
//!
//! Everything that does not depend on the joint accelerations is computed once per state:
//! the accelerations are then affine in `[psi_dd, theta_dd]` (Eqns A3, A6, 3, 6).

use crate::math::{c_base_from_inertial, rot2, rot3, Mat3, State, Vec3, U2, U3};
use crate::model::{BaseMotion, Formulation, Model};

/// Kinematic quantities at one state, in the frame named by each field's suffix.
#[derive(Clone, Copy, Debug)]
pub struct Kinematics {
    /// `R3(-psi_a)`: base -> yaw components.
    pub c_ab: Mat3,
    /// `R2(-theta_m)`: yaw -> pitch components.
    pub c_ma: Mat3,
    /// Gravity in yaw axes `g_a`, m/s^2.
    pub g_a: Vec3,
    /// Gravity in pitch axes `g_m`, m/s^2.
    pub g_m: Vec3,
    /// `w_a/o^(a)` (A2), rad/s.
    pub w_a: Vec3,
    /// `w_m/o^(m)` (A5), rad/s.
    pub w_m: Vec3,
    /// `D alpha_a/o^(a)` (A4): the yaw angular acceleration without the `psi_dd` term, rad/s^2.
    pub dalpha_a: Vec3,
    /// `D1 alpha_m/o^(m) = R2(-theta) u3` (A7): the coefficient of `psi_dd` in `alpha_m`.
    pub d1: Vec3,
    /// `D2 alpha_m/o^(m)` (A8; corrected in the consistent formulation), rad/s^2.
    pub d2: Vec3,
    /// `D a_Ga^(a)` (A9), m/s^2.
    pub da_ga: Vec3,
    /// `D a_Gm^(m)` (A10), m/s^2.
    pub da_gm: Vec3,
    /// Coefficient of `psi_dd` in `a_Ga^(a)` (Eqn 3): `tilde(u3) r_Ga/a`, m.
    pub ka_ga: Vec3,
    /// Coefficient of `psi_dd` in `a_Gm^(m)` (Eqn 6), m.
    pub ka_gm_psi: Vec3,
    /// Coefficient of `theta_dd` in `a_Gm^(m)` (Eqn 6): `tilde(u2) r_Gm/m`, m.
    pub ka_gm_theta: Vec3,
}

/// The coefficients of `psi_dd` in `a_Ga^(a)`, and of `psi_dd` and `theta_dd` in `a_Gm^(m)`
/// (Eqns 3, 6).
#[inline]
fn acc_coefficients(model: &Model, c_ma: &Mat3, d1: &Vec3) -> [Vec3; 3] {
    [
        U3.cross(&model.r_ga),
        c_ma * U3.cross(&model.r_ma) + d1.cross(&model.r_gm),
        U2.cross(&model.r_gm),
    ]
}

/// The base-dependent terms of [`Kinematics::new`] at a state, given its `c_ab`, `c_ma` and `d1`:
/// `[g_a, g_m, w_a, w_m, dalpha_a, d2, da_ga, da_gm]` (the fields of those names).
type BaseTerms = [Vec3; 8];

/// The [`BaseTerms`] of a base moving as `base` (A1–A10).
#[inline]
fn rotating_base(model: &Model, state: &State, base: &BaseMotion, c_ab: Mat3, c_ma: Mat3, d1: Vec3) -> BaseTerms {
    let c_bo = c_base_from_inertial(&base.euler321);
    let g_b = c_bo * Vec3::new(0.0, 0.0, -model.g);
    let g_a = c_ab * g_b;
    let g_m = c_ma * g_a;

    let wb_a = c_ab * base.omega; // base rate in yaw axes
    let w_a = U3 * state.psi_dot + wb_a; // A2
    let tu3_wb_a = U3.cross(&wb_a);
    let dalpha_a = c_ab * base.alpha - tu3_wb_a * state.psi_dot; // A4
    let w_m = U2 * state.theta_dot + c_ma * w_a; // A5

    // A8. The second term is `- psi_dot R2(-theta) tilde(u3) R3(-psi) w_b`; the paper prints it
    // without tilde(u3) (ARCHITECTURE.md §3, error 3), which the "paper" formulation reproduces.
    let second = match model.formulation {
        Formulation::Consistent => c_ma * tu3_wb_a,
        Formulation::Paper => c_ma * wb_a,
    };
    let d2 = c_ma * (c_ab * base.alpha)
        - second * state.psi_dot
        - U2.cross(&d1) * (state.theta_dot * state.psi_dot)
        - U2.cross(&(c_ma * wb_a)) * state.theta_dot;

    let base_arm = if base.omega == Vec3::zeros() && base.alpha == Vec3::zeros() {
        base.acc
    } else {
        // (tilde(alpha_b) + tilde(w_b)^2) r_a/b + a_b, base frame
        base.alpha.cross(&model.r_ab) + base.omega.cross(&base.omega.cross(&model.r_ab)) + base.acc
    };
    // [tilde(x) + tilde(w)^2] r = x cross r + w cross (w cross r)
    let arm = |x: &Vec3, w: &Vec3, r: &Vec3| x.cross(r) + w.cross(&w.cross(r));
    let da_ga = arm(&dalpha_a, &w_a, &model.r_ga) + c_ab * base_arm; // A9
    let da_gm = arm(&d2, &w_m, &model.r_gm) + c_ma * (c_ab * base_arm + arm(&dalpha_a, &w_a, &model.r_ma)); // A10

    [g_a, g_m, w_a, w_m, dalpha_a, d2, da_ga, da_gm]
}

/// The [`BaseTerms`] of a base that does not rotate (`omega = alpha = 0`; it may be
/// tilted and translate): the same expressions with the base-rate terms, which vanish,
/// left out (the controllers' ideal inverse model and a static plant take this path at
/// every evaluation). The values are those of the general path, up to the sign of zeros.
#[inline]
fn non_rotating_base(model: &Model, state: &State, base: &BaseMotion, c_ab: Mat3, c_ma: Mat3, d1: Vec3) -> BaseTerms {
    let g_o = Vec3::new(0.0, 0.0, -model.g);
    let g_b = if base.euler321 == Vec3::zeros() {
        g_o
    } else {
        c_base_from_inertial(&base.euler321) * g_o
    };
    let g_a = c_ab * g_b;
    let g_m = c_ma * g_a;

    let w_a = Vec3::new(0.0, 0.0, state.psi_dot); // A2
    let dalpha_a = Vec3::zeros(); // A4
    let w_m = U2 * state.theta_dot + c_ma * w_a; // A5
    let d2 = -(U2.cross(&d1) * (state.theta_dot * state.psi_dot)); // A8 (both formulations)

    // A9, A10 (summed in the general path's order)
    let ww = |w: &Vec3, r: &Vec3| w.cross(&w.cross(r));
    let (ga, ma) = (ww(&w_a, &model.r_ga), ww(&w_a, &model.r_ma));
    let gm = d2.cross(&model.r_gm) + ww(&w_m, &model.r_gm);
    let (da_ga, da_gm) = if base.acc == Vec3::zeros() {
        (ga, gm + c_ma * ma)
    } else {
        let acc_a = c_ab * base.acc;
        (ga + acc_a, gm + c_ma * (acc_a + ma))
    };

    [g_a, g_m, w_a, w_m, dalpha_a, d2, da_ga, da_gm]
}

impl Kinematics {
    /// Evaluate A1–A10 at `state` with the base moving as `base`.
    pub fn new(model: &Model, state: &State, base: &BaseMotion) -> Self {
        let c_ab = rot3(-state.psi);
        let c_ma = rot2(-state.theta);
        let d1 = c_ma * U3; // A7
        let [g_a, g_m, w_a, w_m, dalpha_a, d2, da_ga, da_gm] =
            if base.omega == Vec3::zeros() && base.alpha == Vec3::zeros() {
                non_rotating_base(model, state, base, c_ab, c_ma, d1)
            } else {
                rotating_base(model, state, base, c_ab, c_ma, d1)
            };
        let [ka_ga, ka_gm_psi, ka_gm_theta] = acc_coefficients(model, &c_ma, &d1);
        Self {
            c_ab,
            c_ma,
            g_a,
            g_m,
            w_a,
            w_m,
            dalpha_a,
            d1,
            d2,
            da_ga,
            da_gm,
            ka_ga,
            ka_gm_psi,
            ka_gm_theta,
        }
    }

    /// `alpha_a/o^(a)` (A3) for the yaw acceleration `psi_dd`, rad/s^2.
    pub fn alpha_a(&self, psi_dd: f64) -> Vec3 {
        U3 * psi_dd + self.dalpha_a
    }
    /// `alpha_m/o^(m)` (A6), rad/s^2.
    pub fn alpha_m(&self, psi_dd: f64, theta_dd: f64) -> Vec3 {
        U2 * theta_dd + self.d1 * psi_dd + self.d2
    }
    /// `a_Ga/o^(a)` (Eqn 3), m/s^2.
    pub fn a_ga(&self, psi_dd: f64) -> Vec3 {
        self.ka_ga * psi_dd + self.da_ga
    }
    /// `a_Gm/o^(m)` (Eqn 6), m/s^2.
    pub fn a_gm(&self, psi_dd: f64, theta_dd: f64) -> Vec3 {
        self.ka_gm_psi * psi_dd + self.ka_gm_theta * theta_dd + self.da_gm
    }
}
