//! Inverse-model compensation (Sec. IV-B, Figs. 19–20): the cascaded PID plus the differential
//! torque of the second ideal inverse, computed online from the measured signals. At each step
//! `delta_u = u'_d(measured angles, gyro rates, backward-difference acceleration) - u_bar`, where
//! `u_bar` is the mean torque applied over the same `window` samples that the acceleration was
//! differenced over; a first-order low-pass removes the noise the differencing amplifies; the
//! compensation cancels the estimate: `u = u_pid - gain * delta_u_hat` (ARCHITECTURE.md §3).

use serde::{Deserialize, Serialize};

use super::pid::{Pid, PidConfig, PidState};
use super::{measured_state, ControlInput, Controller, ControllerState};
use crate::error::{GimbalError, Result};
use crate::math::Vec2;
use crate::model::Params;
use crate::plant::residual::InverseModel;

/// Configuration of the inverse-model compensation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InverseCompConfig {
    /// The underlying cascaded PID.
    pub pid: PidConfig,
    /// Gain on the compensation (1 = cancel the whole estimate).
    pub gain: f64,
    /// Cutoff of the estimate's first-order low-pass, Hz.
    pub filter_hz: f64,
    /// Samples of the sensors' backward difference (must match `sensors.accel_window`).
    pub window: usize,
}

impl Default for InverseCompConfig {
    fn default() -> Self {
        Self {
            pid: PidConfig::default(),
            gain: 1.0,
            filter_hz: 20.0,
            window: 10,
        }
    }
}

/// The internal state of the inverse-model compensation.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InverseCompState {
    /// The underlying PID's.
    pub pid: PidState,
    /// The ring of the last `window` output torques `[T_a, T_e]`, N m (its length is `window`).
    pub history: Vec<[f64; 2]>,
    /// The ring's newest entry.
    pub head: usize,
    /// The torques in the ring: the steps since the reset, up to `window` (a step reads no
    /// more of the count).
    pub filled: usize,
    /// The filtered compensation estimate `delta_u_hat`, N m.
    pub estimate: [f64; 2],
}

/// PID + online inverse-model compensation.
#[derive(Clone, Debug)]
pub struct InverseComp {
    cfg: InverseCompConfig,
    pid: Pid,
    inverse: InverseModel,
    history: Vec<Vec2>,
    head: usize,
    filled: usize,
    estimate: Vec2,
}

impl InverseComp {
    /// The compensator with `cfg` (validated).
    pub fn new(cfg: InverseCompConfig) -> Result<Self> {
        if !(cfg.gain.is_finite() && cfg.gain >= 0.0) {
            return Err(GimbalError::config("gain", "must be finite and >= 0"));
        }
        if !(cfg.filter_hz.is_finite() && cfg.filter_hz > 0.0) {
            return Err(GimbalError::config("filter_hz", "must be finite and > 0 Hz"));
        }
        if cfg.window == 0 || cfg.window > 100_000 {
            return Err(GimbalError::config("window", "must be in 1..=100000"));
        }
        let pid = Pid::new(cfg.pid.clone()).map_err(|e| match e {
            GimbalError::InvalidConfig { field, reason } => GimbalError::config(format!("pid.{field}"), reason),
            e => e,
        })?;
        let inverse = InverseModel::new(&Params::paper(), cfg.pid.inverse_model)?;
        let n = cfg.window;
        Ok(Self {
            cfg,
            pid,
            inverse,
            history: vec![Vec2::zeros(); n],
            head: 0,
            filled: 0,
            estimate: Vec2::zeros(),
        })
    }

    /// The current compensation estimate `delta_u_hat`, N m.
    pub fn estimate(&self) -> Vec2 {
        self.estimate
    }
}

impl Controller for InverseComp {
    fn reset(&mut self) {
        self.pid.reset();
        self.history.iter_mut().for_each(|h| *h = Vec2::zeros());
        self.head = 0;
        self.filled = 0;
        self.estimate = Vec2::zeros();
    }

    fn step(&mut self, input: &ControlInput<'_>) -> Result<Vec2> {
        let u_pid = self.pid.step(input)?;
        if self.filled > 0 {
            let m = input.measured;
            let u_prime = self
                .inverse
                .torques(&measured_state(m), &Vec2::new(m.acc[0], m.acc[1]))?;
            let span = self.filled.min(self.cfg.window);
            let n = self.history.len();
            let mut mean = Vec2::zeros();
            for i in 0..span {
                mean += self.history[(self.head + n - i) % n];
            }
            mean /= span as f64;
            let alpha = 1.0 - (-std::f64::consts::TAU * self.cfg.filter_hz * self.cfg.pid.dt).exp();
            self.estimate += (u_prime - mean - self.estimate) * alpha;
        }
        let mut u = u_pid - self.estimate * self.cfg.gain;
        for k in 0..2 {
            let lim = self.cfg.pid.torque_limit[k];
            u[k] = u[k].clamp(-lim, lim);
        }
        let n = self.history.len();
        self.head = (self.head + 1) % n;
        self.history[self.head] = u;
        self.filled += 1;
        if !u.iter().all(|v| v.is_finite()) {
            return Err(GimbalError::non_finite("inverse-model compensation output"));
        }
        Ok(u)
    }

    fn state(&self) -> ControllerState {
        ControllerState::Inverse(InverseCompState {
            pid: self.pid.pid_state(),
            history: self.history.iter().map(|h| [h.x, h.y]).collect(),
            head: self.head,
            filled: self.filled.min(self.cfg.window),
            estimate: [self.estimate.x, self.estimate.y],
        })
    }

    fn set_state(&mut self, state: &ControllerState) -> Result<()> {
        let s = match state {
            ControllerState::Inverse(s) => s,
            other => return Err(other.wrong_kind("inverse")),
        };
        if s.history.len() != self.cfg.window {
            return Err(GimbalError::config(
                "state.history",
                format!(
                    "holds {} torques; this controller's window is {}",
                    s.history.len(),
                    self.cfg.window
                ),
            ));
        }
        for (field, v, bound) in [
            ("head", s.head, self.cfg.window - 1),
            ("filled", s.filled, self.cfg.window),
        ] {
            if v > bound {
                return Err(GimbalError::config(
                    format!("state.{field}"),
                    format!("must be at most {bound} (the window is {}), got {v}", self.cfg.window),
                ));
            }
        }
        self.pid.set_pid_state(&s.pid);
        self.history = s.history.iter().map(|h| Vec2::new(h[0], h[1])).collect();
        self.head = s.head;
        self.filled = s.filled;
        self.estimate = Vec2::new(s.estimate[0], s.estimate[1]);
        Ok(())
    }
}
