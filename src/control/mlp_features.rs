//! The compensator's input features (Figs. 13-14): the reference's positions and velocities and
//! a torque `u_d`, which [`NnInput`] says is the ideal inverse torque of the desired motion or
//! the PID's torque. The PID + MLP controller ([`super::mlp_comp`]) and the data sets that train
//! it (`crate::learn::dataset`) both build their inputs here, so they cannot disagree.

use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};
use crate::math::Vec2;
use crate::plant::residual::InverseModel;
use crate::reference::RefSample;
use crate::State;

/// The compensator's inputs, in order.
pub const INPUTS: [&str; 6] = ["r_az", "r_el", "r_dot_az", "r_dot_el", "u_d_az", "u_d_el"];

/// The compensator's input vector for references `r`: positions, velocities and the ideal
/// inverse torque `u_d` of the desired motion.
pub fn inputs(ideal: &InverseModel, r: &[RefSample; 2]) -> Result<[f64; 6]> {
    let x = State {
        psi: r[0].pos,
        psi_dot: r[0].vel,
        theta: r[1].pos,
        theta_dot: r[1].vel,
    };
    let u_d = ideal.torques(&x, &Vec2::new(r[0].acc, r[1].acc))?;
    Ok([r[0].pos, r[1].pos, r[0].vel, r[1].vel, u_d.x, u_d.y])
}

/// What the compensator's last two inputs (`u_d_az, u_d_el`, N m) are.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NnInput {
    /// The ideal inverse torque of the desired motion (Fig. 13's first block; [`inputs`]).
    #[default]
    DesiredInverse,
    /// The cascaded PID's torque command (Fig. 14 as drawn; [`inputs_pid_torque`]).
    PidTorque,
}

impl NnInput {
    /// Every input mode.
    pub const ALL: [NnInput; 2] = [NnInput::DesiredInverse, NnInput::PidTorque];

    /// `"desired_inverse"` or `"pid_torque"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::DesiredInverse => "desired_inverse",
            Self::PidTorque => "pid_torque",
        }
    }
    /// Parse `"desired_inverse"` or `"pid_torque"`, naming the field `nn_input` otherwise.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "desired_inverse" => Ok(Self::DesiredInverse),
            "pid_torque" => Ok(Self::PidTorque),
            other => Err(GimbalError::config(
                "nn_input",
                format!("unknown input {other:?}; expected desired_inverse or pid_torque"),
            )),
        }
    }
}

/// The compensator's input vector for references `r` and the PID's torque `u_pid` (N m):
/// positions, velocities and `u_pid` ([`NnInput::PidTorque`]).
pub fn inputs_pid_torque(r: &[RefSample; 2], u_pid: &Vec2) -> [f64; 6] {
    [r[0].pos, r[1].pos, r[0].vel, r[1].vel, u_pid.x, u_pid.y]
}

/// The compensator's input vector under `mode`: [`inputs`] or [`inputs_pid_torque`].
pub fn inputs_for(mode: NnInput, ideal: &InverseModel, r: &[RefSample; 2], u_pid: &Vec2) -> Result<[f64; 6]> {
    match mode {
        NnInput::DesiredInverse => inputs(ideal, r),
        NnInput::PidTorque => Ok(inputs_pid_torque(r, u_pid)),
    }
}
