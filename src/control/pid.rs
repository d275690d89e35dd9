//! Cascaded PID (Sec. IV, Fig. 14): per axis, a position loop `w_c = r_dot + kp (r - y)` feeds a
//! rate loop `a_c = r_ddot + kv e_w + ki int(e_w) + kd d(e_w)/dt` (`e_w = w_c - w`, the derivative
//! low-pass filtered), the commanded accelerations become torques through the ideal inverse
//! dynamics, and the torques are limited. Anti-windup: the integrator is frozen while its axis is
//! limited (acceleration or torque) in the direction the error pushes.
//!
//! `feedforward` switches the reference terms `r_dot` and `r_ddot`: without them the loops act on
//! the error alone (`w_c = kp (r - y)`, `a_c = kv e_w + ...`), as a cascade of feedback loops does.
//!
//! The default gains were tuned by `gimbal-gym tune --controller pid` (see [`crate::control::tune`])
//! on the paper's tuning pulse; the paper-regime gains ([`crate::control::regime`]) are the
//! reproduction protocol's calibration ([`crate::control::calibrate`], docs/PROTOCOL.md).

use serde::{Deserialize, Serialize};

use super::{check_limits, measured_state, ControlInput, Controller, ControllerState};
use crate::error::{GimbalError, Result};
use crate::math::{State, Vec2};
use crate::model::reduced::Reduced;
use crate::plant::disturbance::{Friction, PerAxis};
use crate::plant::residual::{InverseModel, InverseModelKind, InverseRef};

/// Gains of one axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidAxis {
    /// Position-loop gain, 1/s.
    pub kp: f64,
    /// Rate-loop proportional gain, 1/s.
    pub kv: f64,
    /// Rate-loop integral gain, 1/s^2.
    pub ki: f64,
    /// Rate-loop derivative gain (dimensionless).
    pub kd: f64,
}

/// The hand-picked gains the tuner starts from (position loop at 60 rad/s inside a 150 rad/s
/// rate loop).
pub const TUNING_START: PidAxis = PidAxis {
    kp: 60.0,
    kv: 150.0,
    ki: 2000.0,
    kd: 0.0,
};

/// Configuration of the cascaded PID.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// Azimuth gains.
    pub azimuth: PidAxis,
    /// Elevation gains.
    pub elevation: PidAxis,
    /// Cutoff of the derivative's first-order filter, Hz.
    pub derivative_filter_hz: f64,
    /// Limit of the commanded acceleration per axis, rad/s^2.
    pub acc_limit: [f64; 2],
    /// Limit of the output torque per axis, N m (default: Kt x 15 A, the drive's current limit).
    pub torque_limit: [f64; 2],
    /// Control period, s.
    pub dt: f64,
    /// Inverse model turning acceleration into torque.
    pub inverse_model: InverseModelKind,
    /// The parameters and joint friction of the `detailed` inverse model (required by it, refused
    /// by the others).
    pub detailed_model: Option<DetailedModel>,
    /// Reference feedforward: `r_dot` in the position loop and `r_ddot` in the rate loop.
    pub feedforward: bool,
}

/// What the detailed inverse model (Sec. IV-D) knows of the plant: its rigid bodies and its joint
/// friction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetailedModel {
    /// The plant's parameters (Tables B.I-B.III with its CoG and axis offsets and inertia tensors).
    pub params: crate::model::Params,
    /// Its joint friction.
    #[serde(default)]
    pub friction: PerAxis<Friction>,
}

impl Default for PidConfig {
    fn default() -> Self {
        Self {
            // `gimbal-gym tune --controller pid` (300 evaluations from TUNING_START)
            azimuth: PidAxis {
                kp: 134.52606220384615,
                kv: 246.68429981152605,
                ki: 5889.502629536762,
                kd: 0.0,
            },
            elevation: PidAxis {
                kp: 119.91418938643909,
                kv: 192.7728709616727,
                ki: 3178.5857712463876,
                kd: 0.0,
            },
            derivative_filter_hz: 100.0,
            acc_limit: [2000.0, 2000.0],
            torque_limit: [0.9225, 0.54],
            dt: 1e-3,
            inverse_model: InverseModelKind::Ideal,
            detailed_model: None,
            feedforward: true,
        }
    }
}

impl PidConfig {
    /// Validate, naming the field.
    pub fn validate(&self) -> Result<()> {
        for (name, g) in [("azimuth", &self.azimuth), ("elevation", &self.elevation)] {
            for (k, v) in [("kp", g.kp), ("kv", g.kv), ("ki", g.ki), ("kd", g.kd)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(GimbalError::config(
                        format!("{name}.{k}"),
                        format!("must be finite and >= 0, got {v}"),
                    ));
                }
            }
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(GimbalError::config("dt", "must be finite and > 0 s"));
        }
        if !(self.derivative_filter_hz.is_finite() && self.derivative_filter_hz > 0.0) {
            return Err(GimbalError::config("derivative_filter_hz", "must be finite and > 0 Hz"));
        }
        check_limits("acc_limit", &self.acc_limit)?;
        match (self.inverse_model, &self.detailed_model) {
            (InverseModelKind::Detailed, None) => {
                return Err(GimbalError::config(
                    "detailed_model",
                    "inverse_model \"detailed\" needs the plant's parameters and friction here",
                ))
            }
            (InverseModelKind::Detailed, Some(d)) => {
                d.params.validate().map_err(|e| match e {
                    GimbalError::InvalidConfig { field, reason } => {
                        GimbalError::config(format!("detailed_model.params.{field}"), reason)
                    }
                    other => other,
                })?;
                d.friction.yaw.validate("detailed_model.friction.yaw")?;
                d.friction.pitch.validate("detailed_model.friction.pitch")?;
            }
            (_, Some(_)) => {
                return Err(GimbalError::config(
                    "detailed_model",
                    "is used only with inverse_model \"detailed\"",
                ))
            }
            (_, None) => {}
        }
        check_limits("torque_limit", &self.torque_limit)
    }

    /// The inverse model this configuration turns accelerations into torques with.
    pub fn inverse(&self) -> Result<InverseRef> {
        match &self.detailed_model {
            Some(d) if self.inverse_model == InverseModelKind::Detailed => {
                InverseRef::new(self.inverse_model, &d.params, [d.friction.yaw, d.friction.pitch])
            }
            _ => InverseRef::new(self.inverse_model, &crate::model::Params::paper(), [Friction::None; 2]),
        }
    }
}

/// The internal state of a cascaded PID (per axis `[azimuth, elevation]`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidState {
    /// The integrators: the integral of the rate error, rad.
    pub integral: [f64; 2],
    /// The rate error of the last step, rad/s.
    pub prev_rate_error: [f64; 2],
    /// The filtered derivative of the rate error, rad/s^2.
    pub derivative: [f64; 2],
    /// A step has been taken since the reset (the first one has no derivative).
    pub started: bool,
    /// The commanded accelerations of the last step, rad/s^2.
    pub last_acc: [f64; 2],
}

/// The cascaded PID.
#[derive(Clone, Debug)]
pub struct Pid {
    cfg: PidConfig,
    /// The inverse model of `cfg.inverse_model` (the process's one copy of the paper's, or a
    /// detailed one).
    pub(crate) inverse: InverseRef,
    /// The derivative filter's smoothing factor `1 - exp(-2 pi f_c dt)`.
    pub(crate) alpha: f64,
    pub(crate) integral: [f64; 2],
    pub(crate) prev_rate_error: [f64; 2],
    pub(crate) derivative: [f64; 2],
    pub(crate) started: bool,
    /// Commanded accelerations of the last step, rad/s^2.
    pub last_acc: Vec2,
}

impl Pid {
    /// A PID with `cfg` (validated).
    pub fn new(cfg: PidConfig) -> Result<Self> {
        cfg.validate()?;
        let inverse = cfg.inverse()?;
        let alpha = 1.0 - (-std::f64::consts::TAU * cfg.derivative_filter_hz * cfg.dt).exp();
        Ok(Self {
            cfg,
            inverse,
            alpha,
            integral: [0.0; 2],
            prev_rate_error: [0.0; 2],
            derivative: [0.0; 2],
            started: false,
            last_acc: Vec2::zeros(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PidConfig {
        &self.cfg
    }

    /// The integrator states (rad/s, the integral of the rate error).
    pub fn integral(&self) -> [f64; 2] {
        self.integral
    }

    /// The inverse model turning commanded accelerations into torques.
    pub fn inverse_model(&self) -> &InverseModel {
        &self.inverse
    }

    /// The internal state ([`Controller::state`] without the kind).
    pub fn pid_state(&self) -> PidState {
        self.state()
    }

    /// Continue from `s` (see [`Controller::set_state`]; every PID state fits every PID).
    pub fn set_pid_state(&mut self, s: &PidState) {
        self.set_state(s);
    }

    /// [`Controller::step`], given the inverse model's reduced form `ideal = (state, reduced)`
    /// if one was already evaluated (by a plant whose residual uses the same inverse model): it
    /// is used when `state` is the measured state, so that the torques are the same bit for bit
    /// and the inverse model is not evaluated twice at one state.
    pub fn step_with_ideal(&mut self, input: &ControlInput<'_>, ideal: Option<&(State, Reduced)>) -> Result<Vec2> {
        let mut st = self.state();
        let u = self.step_state(&mut st, input, ideal);
        self.set_state(&st);
        u
    }

    /// The state a step changes.
    pub(crate) fn state(&self) -> PidState {
        PidState {
            integral: self.integral,
            prev_rate_error: self.prev_rate_error,
            derivative: self.derivative,
            started: self.started,
            last_acc: [self.last_acc.x, self.last_acc.y],
        }
    }

    /// Set the state a step changes.
    pub(crate) fn set_state(&mut self, st: &PidState) {
        self.integral = st.integral;
        self.prev_rate_error = st.prev_rate_error;
        self.derivative = st.derivative;
        self.started = st.started;
        self.last_acc = Vec2::new(st.last_acc[0], st.last_acc[1]);
    }

    /// The first step after a reset, and the state it leaves, without changing the PID (what a
    /// reset prepares: `task::env`).
    pub(crate) fn first_step(&self, input: &ControlInput<'_>) -> Result<(Vec2, PidState)> {
        let mut st = PidState::default();
        let u = self.step_state(&mut st, input, None)?;
        Ok((u, st))
    }

    /// [`Pid::step_with_ideal`] from the state `st`, which it advances.
    fn step_state(
        &self,
        st: &mut PidState,
        input: &ControlInput<'_>,
        ideal: Option<&(State, Reduced)>,
    ) -> Result<Vec2> {
        let m = input.measured;
        let dt = self.cfg.dt;
        let alpha = self.alpha;
        let mut acc = Vec2::zeros();
        let mut rate_err = [0.0; 2];
        let ff = if self.cfg.feedforward { 1.0 } else { 0.0 };
        for k in 0..2 {
            let g = if k == 0 { self.cfg.azimuth } else { self.cfg.elevation };
            let r = input.reference[k];
            let w_c = ff * r.vel + g.kp * (r.pos - m.angles[k]);
            let e_w = w_c - m.rates[k];
            rate_err[k] = e_w;
            let raw_d = if st.started {
                (e_w - st.prev_rate_error[k]) / dt
            } else {
                0.0
            };
            st.derivative[k] += alpha * (raw_d - st.derivative[k]);
            st.prev_rate_error[k] = e_w;
            let a = ff * r.acc + g.kv * e_w + g.ki * st.integral[k] + g.kd * st.derivative[k];
            acc[k] = a.clamp(-self.cfg.acc_limit[k], self.cfg.acc_limit[k]);
        }
        st.started = true;
        let x = measured_state(m);
        let raw = match ideal {
            Some((at, red)) if *at == x => red.torques(&acc),
            _ => self.inverse.torques(&x, &acc)?,
        };
        let mut u = Vec2::zeros();
        for k in 0..2 {
            let lim = self.cfg.torque_limit[k];
            u[k] = raw[k].clamp(-lim, lim);
            let g = if k == 0 { self.cfg.azimuth } else { self.cfg.elevation };
            // anti-windup: integrate unless the axis is limited in the direction of the error
            let acc_limited = acc[k].abs() >= self.cfg.acc_limit[k] && acc[k] * rate_err[k] > 0.0;
            let torque_limited = raw[k].abs() > lim && raw[k] * rate_err[k] > 0.0;
            if g.ki > 0.0 && !(acc_limited || torque_limited) {
                st.integral[k] += rate_err[k] * dt;
            }
        }
        st.last_acc = [acc.x, acc.y];
        if !u.iter().all(|v| v.is_finite()) {
            return Err(GimbalError::non_finite("PID output"));
        }
        Ok(u)
    }
}

impl Controller for Pid {
    fn reset(&mut self) {
        self.integral = [0.0; 2];
        self.prev_rate_error = [0.0; 2];
        self.derivative = [0.0; 2];
        self.started = false;
        self.last_acc = Vec2::zeros();
    }

    fn step(&mut self, input: &ControlInput<'_>) -> Result<Vec2> {
        self.step_with_ideal(input, None)
    }

    fn state(&self) -> ControllerState {
        ControllerState::Pid(self.pid_state())
    }

    fn set_state(&mut self, state: &ControllerState) -> Result<()> {
        match state {
            ControllerState::Pid(s) => {
                self.set_pid_state(s);
                Ok(())
            }
            other => Err(other.wrong_kind("pid")),
        }
    }
}
