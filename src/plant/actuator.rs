//! The drive electronics between a command and the motors: what the command means, and the
//! voltage and current limits.
//!
//! ## Default limits
//!
//! Table B.II gives the motors' constants but no supply or current limits, so the defaults are
//! assumptions sized from it: a 24 V bus and a 15 A peak driver current on both axes. 15 A stays
//! below the stall current at 24 V (16.9 A yaw, 18.3 A pitch, `24 V / R`) and gives 0.92 N m
//! (yaw) and 0.54 N m (pitch). That covers what Reference Set 5 (5°@5 Hz) asks of the `paper`
//! plant — about 0.52 N m of inertial torque plus Eqn 18's 0.2 N m s/rad damping at 2.7 rad/s,
//! 0.75 N m in all on the yaw axis — so the paper's reference sets run unsaturated, as the
//! paper reports, while the 1°, 20 Hz end of the bandwidth chirp (about 1.6 N m) saturates, as a
//! real drive would. `R I_max` (21.3 V, 19.7 V) leaves headroom for the back-EMF of the rates
//! the references use (0.2 V at 2.7 rad/s).

use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};
use crate::math::Vec2;
use crate::model::MotorParams;
use crate::plant::integrator::CurrentModel;
use crate::plant::motor;

/// What a plant command is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Actuation {
    /// Motor terminal voltages `[V_yaw, V_pitch]`, V.
    Voltage,
    /// Torques `[T_a, T_e]`, N m, converted to voltages by T2V (Fig. 9) at the measured joint
    /// rates; the motors' current dynamics and viscous losses act on the way (the default).
    #[default]
    Torque,
    /// Torques applied directly at the joints (ideal torque sources; no motor dynamics).
    IdealTorque,
}

/// The drive electronics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorConfig {
    /// What a command means.
    pub actuation: Actuation,
    /// Supply voltage limit `[yaw, pitch]`: `|V| <= limit`, V.
    pub voltage_limit: [f64; 2],
    /// Driver current limit `[yaw, pitch]`: `|i| <= limit`, A.
    pub current_limit: [f64; 2],
    /// How the motor current is integrated.
    pub current_model: CurrentModel,
}

impl Default for ActuatorConfig {
    fn default() -> Self {
        Self {
            actuation: Actuation::Torque,
            voltage_limit: [24.0; 2],
            current_limit: [15.0; 2],
            current_model: CurrentModel::Exact,
        }
    }
}

/// A command after the drive: the voltages (when the motors are used), the torque that was
/// "sent" (the residual's `u_applied`) and whether a limit was hit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveOutput {
    /// Voltages at the motor terminals, V (zero for ideal torque sources).
    pub voltage: Vec2,
    /// The torque command the plant received, after the torque-equivalent of the limits, N m.
    pub torque: Vec2,
    /// Per axis: the command was limited.
    pub saturated: [bool; 2],
}

impl ActuatorConfig {
    /// Validate the limits.
    pub fn validate(&self) -> Result<()> {
        for k in 0..2 {
            if !(self.voltage_limit[k].is_finite() && self.voltage_limit[k] > 0.0) {
                return Err(GimbalError::config(
                    format!("actuator.voltage_limit[{k}]"),
                    "must be finite and > 0 V",
                ));
            }
            if !(self.current_limit[k].is_finite() && self.current_limit[k] > 0.0) {
                return Err(GimbalError::config(
                    format!("actuator.current_limit[{k}]"),
                    "must be finite and > 0 A",
                ));
            }
        }
        Ok(())
    }

    /// Apply the drive to `command` (V or N m per [`Actuation`]). `rate_meas` is the measured
    /// joint rate used by T2V; `rate_true` the actual one, against which the driver's current
    /// limit acts (it keeps the steady-state current `(V - Kb w)/R` within the limit, so the
    /// current, which relaxes monotonically towards it, never exceeds the limit).
    pub fn drive(
        &self,
        motors: &[MotorParams; 2],
        command: &Vec2,
        rate_meas: &[f64; 2],
        rate_true: &[f64; 2],
    ) -> DriveOutput {
        let mut out = DriveOutput::default();
        for k in 0..2 {
            let m = &motors[k];
            let i_max = self.current_limit[k];
            let t_max = m.kt * i_max;
            match self.actuation {
                Actuation::IdealTorque => {
                    out.torque[k] = command[k].clamp(-t_max, t_max);
                    out.saturated[k] = command[k].abs() > t_max;
                }
                Actuation::Torque | Actuation::Voltage => {
                    let (v_cmd, t_cmd) = match self.actuation {
                        Actuation::Torque => {
                            let t = command[k].clamp(-t_max, t_max);
                            (motor::t2v(m, t, rate_meas[k]), t)
                        }
                        _ => (command[k], 0.0),
                    };
                    let w = rate_true[k];
                    let lo = (m.kb * w - m.r * i_max).max(-self.voltage_limit[k]);
                    let hi = (m.kb * w + m.r * i_max).min(self.voltage_limit[k]);
                    let v = if lo <= hi {
                        v_cmd.clamp(lo, hi)
                    } else {
                        v_cmd.clamp(-self.voltage_limit[k], self.voltage_limit[k])
                    };
                    out.voltage[k] = v;
                    out.saturated[k] = v != v_cmd || (self.actuation == Actuation::Torque && t_cmd != command[k]);
                    out.torque[k] = match self.actuation {
                        Actuation::Torque => t_cmd,
                        // the steady-state torque of the voltage at the measured rate (inverse T2V)
                        _ => motor::shaft_torque(m, motor::steady_current(m, v, rate_meas[k]), rate_meas[k]),
                    };
                }
            }
        }
        out
    }
}
