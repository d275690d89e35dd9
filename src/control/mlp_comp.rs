//! The paper's NN-based controller (Fig. 14): the cascaded PID's torque plus the MLP
//! compensation, `u = u_pid - delta_u_hat(r_d, r_d_dot, u_d)` (the residual's sign convention:
//! `delta_u = u'_d - u_applied`, cancelled by subtracting it), limited to the torque limit.
//! `nn_input` says what `u_d` is, and must be what the network was trained with
//! ([`super::mlp_features::NnInput`]): the ideal inverse torque of the desired motion (the
//! default) or the PID's torque of this step (Fig. 14 as drawn).

use serde::{Deserialize, Serialize};

use super::mlp::Mlp;
use super::mlp_features::{inputs_for, NnInput};
use super::pid::{Pid, PidConfig, PidState};
use super::{ControlInput, Controller, ControllerState};
use crate::error::{GimbalError, Result};
use crate::math::Vec2;

/// Configuration of PID + MLP.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidMlpConfig {
    /// The cascaded PID.
    #[serde(default)]
    pub pid: PidConfig,
    /// The trained compensator (6 inputs `r_az, r_el, r_dot_az, r_dot_el, u_d_az, u_d_el`, 2 outputs).
    pub mlp: Mlp,
    /// What the `u_d` inputs are (default `desired_inverse`).
    #[serde(default)]
    pub nn_input: NnInput,
}

/// The internal state of PID + MLP: its PID's (the network has none).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidMlpState {
    /// The PID's.
    pub pid: PidState,
}

/// PID + MLP compensation.
#[derive(Clone, Debug)]
pub struct PidMlp {
    cfg: PidMlpConfig,
    pid: Pid,
    ideal: crate::plant::residual::InverseModel,
}

impl PidMlp {
    /// The controller (validated).
    pub fn new(cfg: PidMlpConfig) -> Result<Self> {
        cfg.mlp.validate()?;
        if cfg.mlp.inputs() != 6 || cfg.mlp.outputs() != 2 {
            return Err(GimbalError::config(
                "mlp",
                format!(
                    "needs 6 inputs and 2 outputs, has {} and {}",
                    cfg.mlp.inputs(),
                    cfg.mlp.outputs()
                ),
            ));
        }
        let pid = Pid::new(cfg.pid.clone())?;
        let ideal = crate::plant::residual::InverseModel::new(
            &crate::model::Params::paper(),
            crate::plant::residual::InverseModelKind::Ideal,
        )?;
        Ok(Self { cfg, pid, ideal })
    }
}

impl Controller for PidMlp {
    fn reset(&mut self) {
        self.pid.reset();
    }

    fn step(&mut self, input: &ControlInput<'_>) -> Result<Vec2> {
        let u_pid = self.pid.step(input)?;
        let x = inputs_for(self.cfg.nn_input, &self.ideal, &input.reference, &u_pid)?;
        let mut du = [0.0; 2];
        self.cfg.mlp.predict(&x, &mut du);
        let u_d = u_pid;
        let mut u = Vec2::zeros();
        for k in 0..2 {
            let lim = self.cfg.pid.torque_limit[k];
            u[k] = (u_d[k] - du[k]).clamp(-lim, lim);
        }
        if !u.iter().all(|v| v.is_finite()) {
            return Err(GimbalError::non_finite("PID + MLP output"));
        }
        Ok(u)
    }

    fn state(&self) -> ControllerState {
        ControllerState::PidMlp(PidMlpState {
            pid: self.pid.pid_state(),
        })
    }

    fn set_state(&mut self, state: &ControllerState) -> Result<()> {
        match state {
            ControllerState::PidMlp(s) => {
                self.pid.set_pid_state(&s.pid);
                Ok(())
            }
            other => Err(other.wrong_kind("pid_mlp")),
        }
    }
}
