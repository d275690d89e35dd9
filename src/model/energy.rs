//! Mechanical energy of the gimbal on a static base (the conserved quantity of free,
//! frictionless motion): kinetic energy of both bodies plus gravitational potential energy.

use crate::math::{c_base_from_inertial, rot2, rot3, State, Vec3, U2, U3};
use crate::model::Model;

/// Kinetic and potential energy, J, of the gimbal at `state` on a base at rest with attitude
/// `euler321` (potential energy is zero with both CoGs at the base origin's height).
pub fn energy(model: &Model, state: &State, euler321: &Vec3) -> (f64, f64) {
    let c_ab = rot3(-state.psi);
    let c_ma = rot2(-state.theta);
    let w_a = U3 * state.psi_dot;
    let w_m = U2 * state.theta_dot + c_ma * w_a;
    // Joint a is fixed: v_Ga = w_a x r_Ga; v_m = w_a x r_m/a; v_Gm = v_m + w_m x r_Gm.
    let v_ga = w_a.cross(&model.r_ga);
    let v_gm = c_ma * w_a.cross(&model.r_ma) + w_m.cross(&model.r_gm);
    let kinetic = 0.5 * model.m_a * v_ga.norm_squared()
        + 0.5 * w_a.dot(&(model.j_a * w_a))
        + 0.5 * model.m_m * v_gm.norm_squared()
        + 0.5 * w_m.dot(&(model.j_m * w_m));
    // Positions in base axes, then inertial height.
    let c_ob = c_base_from_inertial(euler321).transpose();
    let r_ga_b = model.r_ab + c_ab.transpose() * model.r_ga;
    let r_gm_b = model.r_ab + c_ab.transpose() * (model.r_ma + c_ma.transpose() * model.r_gm);
    let z = |r_b: Vec3| (c_ob * r_b).z;
    let potential = model.g * (model.m_a * z(r_ga_b) + model.m_m * z(r_gm_b));
    (kinetic, potential)
}
