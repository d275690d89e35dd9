//! The Newton–Euler equations of both gimbals (Eqns 8–11) assembled as Eqn 12,
//! `F [psi_dd, theta_dd] + R X = D + G [T_a, T_e]`, and solved for forward (Eqn 12) and inverse
//! (Eqn 13) dynamics, with the 10 reactions `X` as by-products.
//!
//! Rows: 0–2 yaw translation (8), 3–5 yaw rotation about Ga (9), 6–8 pitch translation (10),
//! 9–11 pitch rotation about Gm (11). Columns of `R`: `F_a/m^(a)`, `F_a/b^(a)`, `M_amx, M_amz`,
//! `M_abx, M_aby`.
//!
//! The two formulations (ARCHITECTURE.md §3) differ in the moment arms of rows 3–5 and 9–11, in A8 (see
//! [`crate::model::kinematics`]) and in the sign with which `T_e` enters.

use nalgebra::{Matrix3x2, Vector2};

use crate::error::{GimbalError, Result};
use crate::math::{tilde, Mat12, Mat12x10, Mat12x2, Mat3, Reactions, State, Vec12, Vec2, Vec3};
use crate::model::kinematics::Kinematics;
use crate::model::{BaseMotion, Formulation, Model};

/// The moment arms that distinguish the formulations, written as
/// rows 3–5 of `R`: `[-tilde(p), -tilde(q), ...]` and rows 9–11: `[tilde(s) R2(-theta), ...]`.
#[derive(Clone, Copy, Debug)]
pub struct Arms {
    /// Arm of `F_a/m` in the yaw Euler equation (consistent: `r_m/a - r_Ga/a`, paper: `-r_m/a`).
    pub p: Vec3,
    /// Arm of `F_a/b` in the yaw Euler equation (consistent: `-r_Ga/a`, paper: `R3(-psi) r_a/b`).
    pub q: Vec3,
    /// Arm of `F_m/a` in the pitch Euler equation (consistent: `-r_Gm/m`, paper: `R2(-theta) r_m/a`).
    pub s: Vec3,
}

impl Arms {
    /// The arms of `model`'s formulation at the kinematic state `kin`.
    #[inline]
    pub fn new(model: &Model, kin: &Kinematics) -> Self {
        match model.formulation {
            Formulation::Consistent => Self {
                p: model.r_ma - model.r_ga,
                q: -model.r_ga,
                s: -model.r_gm,
            },
            Formulation::Paper => Self {
                p: -model.r_ma,
                q: kin.c_ab * model.r_ab,
                s: kin.c_ma * model.r_ma,
            },
        }
    }
}

/// The matrices of Eqn 12 at one state (A11–A14).
#[derive(Clone, Copy, Debug)]
pub struct System {
    /// `F-hat` (12x2): coefficients of `[psi_dd, theta_dd]`.
    pub f: Mat12x2,
    /// `R-hat` (12x10): coefficients of the reactions.
    pub r: Mat12x10,
    /// `D-hat` (12): everything else, including the joint friction torques.
    pub d: Vec12,
    /// `G-hat` (12x2): coefficients of `[T_a, T_e]`.
    pub g: Mat12x2,
}

/// The sign with which the pitch drive acts on the pitch gimbal: `+1` (consistent) or `-1` (paper).
pub fn pitch_drive_sign(formulation: Formulation) -> f64 {
    match formulation {
        Formulation::Consistent => 1.0,
        Formulation::Paper => -1.0,
    }
}

/// `[[1, 0], [0, 0], [0, 1]]`: selects the x and z components (the constraint moments of joint m).
fn s_xz() -> Matrix3x2<f64> {
    Matrix3x2::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
}
/// `[[1, 0], [0, 1], [0, 0]]`: selects the x and y components (the constraint moments of joint a).
fn s_xy() -> Matrix3x2<f64> {
    Matrix3x2::new(1.0, 0.0, 0.0, 1.0, 0.0, 0.0)
}

/// `F-hat` (A11), `D-hat` (A13) and the pitch-drive column of `G-hat` (A14) by 3-row block
/// (0: yaw translation, 1: yaw rotation, 2: pitch translation, 3: pitch rotation).
#[derive(Clone, Copy, Debug)]
pub struct Blocks {
    /// Column `psi_dd` of `F-hat`.
    pub f_psi: [Vec3; 4],
    /// Column `theta_dd` of `F-hat` (blocks 0 and 1 are zero).
    pub f_theta: [Vec3; 4],
    /// `D-hat`.
    pub d: [Vec3; 4],
    /// Block 3 of the `T_e` column of `G-hat`; its block 1 is `[0, -sign, 0]` and the `T_a`
    /// column is `u3` in block 1 ([`pitch_drive_sign`]).
    pub g_pitch: Vec3,
}

/// The blocks of Eqn 12 that do not involve the reactions. `friction = [T_fra, T_frm]` opposes
/// the drives.
#[inline]
pub fn blocks(model: &Model, kin: &Kinematics, friction: &Vec2) -> Blocks {
    let z = Vec3::zeros();
    let f_psi = [
        kin.ka_ga * model.m_a,
        model.j_a * crate::math::U3,
        kin.ka_gm_psi * model.m_m,
        model.j_m * kin.d1,
    ];
    let f_theta = [z, z, kin.ka_gm_theta * model.m_m, model.j_m * crate::math::U2];

    let (t_fra, t_frm) = (friction.x, friction.y);
    let sign = pitch_drive_sign(model.formulation);
    // Joint m's drive on the yaw gimbal is M_amy = sign * (T_e - T_frm)... with the consistent sign
    // the yaw gimbal receives -(T_e - T_frm); the paper's A13 has [0, -T_frm, -T_fra].
    let fr_yaw = Vec3::new(0.0, sign * t_frm, -t_fra);
    // The pitch gimbal receives sign * (T_e - T_frm) u2 (R2(-theta) u2 = u2).
    let fr_pitch = kin.c_ma * Vec3::new(0.0, -sign * t_frm, 0.0);
    let d = [
        (kin.g_a - kin.da_ga) * model.m_a,
        -(model.j_a * kin.dalpha_a) - kin.w_a.cross(&(model.j_a * kin.w_a)) + fr_yaw,
        (kin.g_m - kin.da_gm) * model.m_m,
        -(model.j_m * kin.d2) - kin.w_m.cross(&(model.j_m * kin.w_m)) + fr_pitch,
    ];
    Blocks {
        f_psi,
        f_theta,
        d,
        g_pitch: kin.c_ma * Vec3::new(0.0, sign, 0.0),
    }
}

fn stack(b: &[Vec3; 4]) -> Vec12 {
    Vec12::from_fn(|r, _| b[r / 3][r % 3])
}

/// `F-hat` (A11) and `D-hat` (A13) from the blocks.
pub fn assemble_f_d(b: &Blocks) -> (Mat12x2, Vec12) {
    let mut f = Mat12x2::zeros();
    f.set_column(0, &stack(&b.f_psi));
    f.set_column(1, &stack(&b.f_theta));
    (f, stack(&b.d))
}

/// `G-hat` (A14) of `model`'s formulation: `u3` in block 1 for `T_a`; `[0, -sign, 0]` in block 1
/// and `blocks.g_pitch` in block 3 for `T_e`.
pub fn assemble_g(model: &Model, b: &Blocks) -> Mat12x2 {
    let mut g = Mat12x2::zeros();
    g[(5, 0)] = 1.0; // M_abz = T_a - T_fra
    g[(4, 1)] = -pitch_drive_sign(model.formulation); // M_amy on the yaw gimbal
    g.fixed_view_mut::<3, 1>(9, 1).copy_from(&b.g_pitch);
    g
}

/// `R-hat` (A12) of `model`'s formulation.
pub fn assemble_r(kin: &Kinematics, arms: &Arms) -> Mat12x10 {
    let mut r = Mat12x10::zeros();
    let eye = Mat3::identity();
    r.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-eye));
    r.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-eye));
    r.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-tilde(&arms.p)));
    r.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-tilde(&arms.q)));
    r.fixed_view_mut::<3, 2>(3, 6).copy_from(&(-s_xz()));
    r.fixed_view_mut::<3, 2>(3, 8).copy_from(&(-s_xy()));
    r.fixed_view_mut::<3, 3>(6, 0).copy_from(&kin.c_ma);
    r.fixed_view_mut::<3, 3>(9, 0).copy_from(&(tilde(&arms.s) * kin.c_ma));
    r.fixed_view_mut::<3, 2>(9, 6).copy_from(&(kin.c_ma * s_xz()));
    r
}

impl System {
    /// Assemble Eqn 12 at `state` under `base` motion with joint friction `[T_fra, T_frm]`.
    pub fn new(model: &Model, state: &State, base: &BaseMotion, friction: &Vec2) -> Self {
        let kin = Kinematics::new(model, state, base);
        Self::from_kinematics(model, &kin, friction)
    }

    /// Assemble Eqn 12 from precomputed kinematics.
    pub fn from_kinematics(model: &Model, kin: &Kinematics, friction: &Vec2) -> Self {
        let arms = Arms::new(model, kin);
        let b = blocks(model, kin, friction);
        let (f, d) = assemble_f_d(&b);
        Self {
            f,
            r: assemble_r(kin, &arms),
            d,
            g: assemble_g(model, &b),
        }
    }

    /// Residual of Eqn 12 for a candidate solution (zero when the equations hold).
    pub fn residual(&self, qdd: &Vec2, reactions: &Reactions, torque: &Vec2) -> Vec12 {
        self.f * qdd + self.r * reactions - self.d - self.g * torque
    }

    /// Forward dynamics (Eqn 12): accelerations and reactions from the drive torques.
    pub fn forward(&self, torque: &Vec2) -> Result<(Vec2, Reactions)> {
        let mut a = Mat12::zeros();
        a.fixed_view_mut::<12, 2>(0, 0).copy_from(&self.f);
        a.fixed_view_mut::<12, 10>(0, 2).copy_from(&self.r);
        let b = self.d + self.g * torque;
        let x = solve12(a, b, "forward dynamics (Eqn 12)")?;
        Ok((Vector2::new(x[0], x[1]), x.fixed_rows::<10>(2).into_owned()))
    }

    /// Inverse dynamics (Eqn 13): drive torques and reactions from the accelerations.
    pub fn inverse(&self, qdd: &Vec2) -> Result<(Vec2, Reactions)> {
        let mut a = Mat12::zeros();
        a.fixed_view_mut::<12, 2>(0, 0).copy_from(&(-self.g));
        a.fixed_view_mut::<12, 10>(0, 2).copy_from(&self.r);
        let b = self.d - self.f * qdd;
        let x = solve12(a, b, "inverse dynamics (Eqn 13)")?;
        Ok((Vector2::new(x[0], x[1]), x.fixed_rows::<10>(2).into_owned()))
    }
}

fn solve12(a: Mat12, b: Vec12, what: &str) -> Result<Vec12> {
    let x = a
        .lu()
        .solve(&b)
        .ok_or_else(|| GimbalError::Singular { what: what.to_string() })?;
    if x.iter().all(|v| v.is_finite()) {
        Ok(x)
    } else {
        Err(GimbalError::non_finite(format!("solution of {what}")))
    }
}

fn check_inputs(state: &State, base: &BaseMotion, friction: &Vec2, what: &str, v: &Vec2) -> Result<()> {
    if !state.is_finite() {
        return Err(GimbalError::non_finite("state"));
    }
    base.check_finite()?;
    if !friction.iter().all(|x| x.is_finite()) {
        return Err(GimbalError::non_finite("friction"));
    }
    if !v.iter().all(|x| x.is_finite()) {
        return Err(GimbalError::non_finite(what));
    }
    Ok(())
}

/// Forward dynamics with reactions (12x12 solve of Eqn 12). `friction = [T_fra, T_frm]`, N m.
/// Returns `([psi_dd, theta_dd] rad/s^2, reactions)`.
pub fn forward(
    model: &Model,
    state: &State,
    torque: &Vec2,
    base: &BaseMotion,
    friction: &Vec2,
) -> Result<(Vec2, Reactions)> {
    check_inputs(state, base, friction, "torque", torque)?;
    System::new(model, state, base, friction).forward(torque)
}

/// Inverse dynamics with reactions (12x12 solve of Eqn 13). Returns `([T_a, T_e] N m, reactions)`.
pub fn inverse(
    model: &Model,
    state: &State,
    qdd: &Vec2,
    base: &BaseMotion,
    friction: &Vec2,
) -> Result<(Vec2, Reactions)> {
    check_inputs(state, base, friction, "qdd", qdd)?;
    System::new(model, state, base, friction).inverse(qdd)
}
