//! The paper's controllers (Sec. IV): cascaded PID, ADRC with a linear ESO per channel, and
//! inverse-model compensation (Figs. 19–20). All of them command an acceleration per axis and
//! turn it into torque with the ideal inverse dynamics (ARCHITECTURE.md §3), as in Figs. 14 and 18;
//! all of them see only what the sensors report.

pub mod adrc;
pub mod calibrate;
pub mod closed_loop;
pub mod inverse_comp;
pub mod mlp;
pub mod mlp_comp;
pub mod mlp_features;
pub mod pid;
pub mod protocol;
pub mod regime;
pub mod tune;

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::math::Vec2;
use crate::plant::sensors::Measurement;
use crate::reference::RefSample;

pub use adrc::{Adrc, AdrcConfig, AdrcState};
pub use inverse_comp::{InverseComp, InverseCompConfig, InverseCompState};
pub use mlp_comp::PidMlpState;
pub use pid::{Pid, PidConfig, PidState};
pub use regime::Regime;

/// What a controller sees at a control instant.
#[derive(Clone, Copy, Debug)]
pub struct ControlInput<'a> {
    /// Time, s.
    pub t: f64,
    /// Reference position, velocity and acceleration per axis `[azimuth, elevation]`.
    pub reference: [RefSample; 2],
    /// The sensors' latest reading (encoder angles, gyro rates, backward-difference acceleration).
    pub measured: &'a Measurement,
}

/// A feedback controller producing joint torques `[T_a, T_e]` (N m).
pub trait Controller: Send + Sync {
    /// Forget all internal state.
    fn reset(&mut self);
    /// One control period.
    fn step(&mut self, input: &ControlInput<'_>) -> Result<Vec2>;
    /// The internal state: everything `reset` clears and `step` changes (integrators, filters,
    /// observer estimates, histories of fixed length), not the configuration.
    fn state(&self) -> ControllerState;
    /// Continue from `state`, taken by [`Controller::state`] from a controller of the same
    /// configuration: the steps after it are bit for bit those after the state was taken. A
    /// state of another kind, or whose histories do not fit this configuration, is refused
    /// (naming the field) and leaves the controller as it was.
    fn set_state(&mut self, state: &ControllerState) -> Result<()>;
}

/// The internal state of any of the built-in controllers, as data (its JSON form is tagged by
/// `kind`, as [`ControllerConfig`] is).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ControllerState {
    /// The cascaded PID's.
    Pid(PidState),
    /// The ADRC's.
    Adrc(AdrcState),
    /// The inverse-model compensation's.
    Inverse(InverseCompState),
    /// PID + MLP's.
    PidMlp(PidMlpState),
}

impl ControllerState {
    /// The `kind` tag of the state.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Pid(_) => "pid",
            Self::Adrc(_) => "adrc",
            Self::Inverse(_) => "inverse",
            Self::PidMlp(_) => "pid_mlp",
        }
    }

    /// The error for a state of this kind given to a controller of kind `expected`.
    pub(crate) fn wrong_kind(&self, expected: &str) -> crate::GimbalError {
        crate::GimbalError::config(
            "state.kind",
            format!("a {:?} state cannot restore a {expected:?} controller", self.kind()),
        )
    }
}

/// Any of the built-in controllers, as data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ControllerConfig {
    /// Cascaded PID with ideal inverse dynamics.
    Pid(PidConfig),
    /// ADRC with a linear ESO per channel.
    Adrc(AdrcConfig),
    /// PID plus the online inverse-model compensation.
    Inverse(InverseCompConfig),
    /// PID plus the trained MLP compensator (Fig. 14).
    PidMlp(mlp_comp::PidMlpConfig),
}

impl ControllerConfig {
    /// The controller, ready to run.
    pub fn build(&self) -> Result<Box<dyn Controller>> {
        Ok(match self {
            Self::Pid(c) => Box::new(Pid::new(c.clone())?),
            Self::Adrc(c) => Box::new(Adrc::new(c.clone())?),
            Self::Inverse(c) => Box::new(InverseComp::new(c.clone())?),
            Self::PidMlp(c) => Box::new(mlp_comp::PidMlp::new(c.clone())?),
        })
    }
    /// The default (tuned) configuration of `name` ("pid", "adrc" or "inverse").
    pub fn default_for(name: &str) -> Result<Self> {
        match name {
            "pid" => Ok(Self::Pid(PidConfig::default())),
            "adrc" => Ok(Self::Adrc(AdrcConfig::default())),
            "inverse" => Ok(Self::Inverse(InverseCompConfig::default())),
            other => Err(crate::GimbalError::config(
                "controller",
                format!("unknown controller {other:?}; expected pid, adrc or inverse"),
            )),
        }
    }
}

/// The measured joint state `[psi, psi_dot, theta, theta_dot]` of a measurement.
pub fn measured_state(m: &Measurement) -> crate::State {
    crate::State {
        psi: m.angles[0],
        psi_dot: m.rates[0],
        theta: m.angles[1],
        theta_dot: m.rates[1],
    }
}

/// Check that a limit pair is finite and positive.
pub(crate) fn check_limits(field: &str, v: &[f64; 2]) -> Result<()> {
    for (i, x) in v.iter().enumerate() {
        if !(x.is_finite() && *x > 0.0) {
            return Err(crate::GimbalError::config(
                format!("{field}[{i}]"),
                format!("must be finite and > 0, got {x}"),
            ));
        }
    }
    Ok(())
}
