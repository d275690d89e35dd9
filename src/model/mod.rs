//! The rigid-body model of the two-axis gimbal (Sec. II, Appendix A): parameters, inertia
//! tensors, kinematics, the Newton–Euler system of Eqn 12 in two formulations, its reduced 2x2
//! form, and energy.

pub mod closed_form;
pub mod energy;
pub mod inertia;
pub mod kinematics;
pub mod newton_euler;
pub mod params;
pub mod reduced;

use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};
use crate::math::{Mat3, Vec3};
pub use params::{MotorParams, Params};

/// Which set of equations to use (ARCHITECTURE.md §3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Formulation {
    /// Euler equations about each CoG with the correct moment arms, corrected A8, and a positive
    /// `T_e` accelerating `+theta_m`. Conserves energy; matches a Lagrangian model. The default.
    #[default]
    Consistent,
    /// A1–A14 exactly as printed in the paper (for replication; not energy-consistent).
    Paper,
}

impl Formulation {
    /// Parse `"consistent"` or `"paper"`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "consistent" => Ok(Self::Consistent),
            "paper" => Ok(Self::Paper),
            other => Err(GimbalError::config(
                "model",
                format!("unknown formulation {other:?}; expected \"consistent\" or \"paper\""),
            )),
        }
    }
    /// The name accepted by [`Formulation::parse`].
    pub fn name(self) -> &'static str {
        match self {
            Self::Consistent => "consistent",
            Self::Paper => "paper",
        }
    }
}

/// Motion of the base (host vehicle) at one instant, all in base components.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BaseMotion {
    /// 3-2-1 Euler angles `[yaw, pitch, roll]` of the base relative to the inertial frame, rad.
    pub euler321: Vec3,
    /// Angular velocity `[p, q, r]` of the base relative to the inertial frame, rad/s (A1).
    pub omega: Vec3,
    /// Angular acceleration `[p_dot, q_dot, r_dot]`, rad/s^2 (A1).
    pub alpha: Vec3,
    /// Translational acceleration of the base CoG relative to the inertial frame, m/s^2.
    pub acc: Vec3,
}

impl BaseMotion {
    /// A static, level base.
    pub const STATIC: Self = Self {
        euler321: Vec3::new(0.0, 0.0, 0.0),
        omega: Vec3::new(0.0, 0.0, 0.0),
        alpha: Vec3::new(0.0, 0.0, 0.0),
        acc: Vec3::new(0.0, 0.0, 0.0),
    };

    /// Error naming the first non-finite entry.
    pub fn check_finite(&self) -> Result<()> {
        for (name, v) in [
            ("euler321", &self.euler321),
            ("omega", &self.omega),
            ("alpha", &self.alpha),
            ("acc", &self.acc),
        ] {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(GimbalError::non_finite(format!("base.{name}")));
            }
        }
        Ok(())
    }
}

/// A validated parameter set in the form the dynamics uses (nalgebra types), with the
/// formulation it is evaluated under.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Yaw gimbal mass, kg.
    pub m_a: f64,
    /// Pitch gimbal mass, kg.
    pub m_m: f64,
    /// Yaw gimbal inertia about Ga, yaw axes, kg m^2.
    pub j_a: Mat3,
    /// Pitch gimbal inertia about Gm, pitch axes, kg m^2.
    pub j_m: Mat3,
    /// `r_Ga/a^(a)`, m.
    pub r_ga: Vec3,
    /// `r_Gm/m^(m)`, m.
    pub r_gm: Vec3,
    /// `r_m/a^(a)`, m.
    pub r_ma: Vec3,
    /// `r_a/b^(b)`, m.
    pub r_ab: Vec3,
    /// Gravity magnitude, m/s^2.
    pub g: f64,
    /// Which equations.
    pub formulation: Formulation,
}

impl Model {
    /// Validate `params` and build the model.
    pub fn new(params: &Params, formulation: Formulation) -> Result<Self> {
        params.validate()?;
        Ok(Self::from_validated(params, formulation))
    }

    /// [`Model::new`] for parameters already validated (a plant validates its whole
    /// configuration first; validating again would repeat the inertia eigen-decompositions).
    pub(crate) fn from_validated(params: &Params, formulation: Formulation) -> Self {
        let m3 = |j: &[[f64; 3]; 3]| Mat3::from_fn(|r, c| j[r][c]);
        let v3 = |v: &[f64; 3]| Vec3::new(v[0], v[1], v[2]);
        Self {
            m_a: params.m_a,
            m_m: params.m_m,
            j_a: m3(&params.J_a),
            j_m: m3(&params.J_m),
            r_ga: v3(&params.r_Ga_a),
            r_gm: v3(&params.r_Gm_m),
            r_ma: v3(&params.r_m_a),
            r_ab: v3(&params.r_a_b),
            g: params.g,
            formulation,
        }
    }

    /// The paper's gimbal under the consistent formulation.
    pub fn paper_default() -> Self {
        #[allow(
            clippy::expect_used,
            reason = "the paper's parameters are valid (tests/dynamics.rs builds Model::new(&Params::paper(), ..))"
        )]
        Self::new(&Params::paper(), Formulation::Consistent).expect("paper parameters are valid")
    }
}
