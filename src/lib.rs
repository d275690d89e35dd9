//! # gimbal_gym
//!
//! A two-axis (yaw/azimuth outer ring, pitch/elevation inner ring) camera gimbal simulator after
//! Leblebicioglu et al., *Learning-Based Control Compensation for Multi-Axis Gimbal Systems Using
//! Inverse and Forward Dynamics*: the multi-body Newton–Euler forward and inverse dynamics
//! (Eqns 1–13, A1–A14) with the joint reactions as by-products, the brushless DC motors of
//! Table B.II, and a fixed-step integrator.
//!
//! Conventions (frames, signs, the two formulations) are those of the project's ARCHITECTURE.md §3:
//! state `[psi_a, psi_a_dot, theta_m, theta_m_dot]` (rad, rad/s), torques `[T_a, T_e]` (N m),
//! reactions in the paper's order `F_a/m^(a), F_a/b^(a), M_amx, M_amz, M_abx, M_aby`.
//!
//! The physics is free of Python; the `python` feature adds the bindings (`gimbal_gym._core`).
//!
//! ```
//! use gimbal_gym::math::Vec2;
//! use gimbal_gym::model::newton_euler::{forward, inverse};
//! use gimbal_gym::{BaseMotion, Formulation, Model, Params, State};
//!
//! let model = Model::new(&Params::paper(), Formulation::Consistent)?;
//! let x = State { psi: 0.1, psi_dot: 0.5, theta: -0.05, theta_dot: 0.0 };
//! let base = BaseMotion { omega: [0.0, 0.0, 0.2].into(), ..BaseMotion::STATIC };
//! // Eqn 12: accelerations and the 10 joint reactions from the drive torques...
//! let (qdd, reactions) = forward(&model, &x, &Vec2::new(0.05, 0.02), &base, &Vec2::zeros())?;
//! // ...and Eqn 13 takes them back to the same torques and reactions.
//! let (torque, reactions_inv) = inverse(&model, &x, &qdd, &base, &Vec2::zeros())?;
//! assert!((torque - Vec2::new(0.05, 0.02)).norm() < 1e-12);
//! assert!((reactions - reactions_inv).norm() < 1e-9);
//! # Ok::<(), gimbal_gym::GimbalError>(())
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is the house idiom for "positive, and not NaN": a NaN fails every comparison, so
// the negated form rejects it where `x <= 0.0` would let it through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// No input reaches a panic (ARCHITECTURE.md §7): outside the tests, unwrap, expect, panic!,
// unreachable!, todo! and unimplemented! are lint errors. The few calls that cannot fail carry an
// `#[allow(..., reason = "...")]` that says why.
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::unreachable,
        clippy::todo,
        clippy::unimplemented
    )
)]

pub mod batch;
pub mod config;
pub mod control;
pub mod error;
pub mod learn;
pub mod limits;
pub mod math;
pub mod metrics;
pub mod model;
pub mod plant;
mod prefetch;
pub mod randomize;
pub mod reference;
pub mod seed;
#[cfg(feature = "server")]
pub mod server;
pub mod task;
mod workers;

#[cfg(feature = "python")]
pub mod python;

pub use error::{GimbalError, Result};
pub use math::State;
pub use model::{BaseMotion, Formulation, Model, MotorParams, Params};
