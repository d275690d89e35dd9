//! # gimbal_gym
//!
//! A two-axis (yaw/azimuth outer ring, pitch/elevation inner ring) camera gimbal simulator after
//! Leblebicioglu et al., *Learning-Based Control Compensation for Multi-Axis Gimbal Systems Using
//! Inverse and Forward Dynamics*: the multi-body Newton–Euler forward and inverse dynamics
//! (Eqns 1–13, A1–A14) with the joint reactions as by-products, the brushless DC motors of
//! Table B.II, and a fixed-step integrator.
//!
//! Conventions (frames, signs, the two formulations) are those of the project's DESIGN §3:
//! state `[psi_a, psi_a_dot, theta_m, theta_m_dot]` (rad, rad/s), torques `[T_a, T_e]` (N m),
//! reactions in the paper's order `F_a/m^(a), F_a/b^(a), M_amx, M_amz, M_abx, M_aby`.
//!
//! The physics is free of Python; the `python` feature adds the bindings in [`python`].
#![warn(missing_docs)]

pub mod error;
pub mod math;
pub mod model;
pub mod plant;

#[cfg(feature = "python")]
pub mod python;

pub use error::{GimbalError, Result};
pub use math::State;
pub use model::{BaseMotion, Formulation, Model, MotorParams, Params};
