//! Linear ADRC (Han; Gao's bandwidth parameterization), one channel per axis (Sec. IV-B, Fig. 18).
//! Each axis is modelled as `y_dd = b0 u + f` with `u` the commanded acceleration (the ideal
//! inverse dynamics turns it into torque, so `b0 = 1`). A third-order linear extended state
//! observer estimates `z = [y, y_dot, f]` with observer gains `[3 wo, 3 wo^2, wo^3]` (all observer
//! poles at `-wo`), discretized exactly (zero-order hold) at the control period. The control law
//! is `u = (kp (r - z1) + kd (r_dot - z2) + r_ddot - z3) / b0` with `kp = wc^2`, `kd = 2 wc`. The
//! observer is fed the acceleration that the limited torque actually commands.
//!
//! `feedforward = false` gives the setpoint law `u = (kp (r - z1) - kd z2 - z3) / b0`: the
//! reference's derivatives are not used (Gao's linear ADRC without a reference generator).
//!
//! The default bandwidths were tuned by `gimbal-gym tune --controller adrc` on the paper's tuning
//! pulse (see [`crate::control::tune`]).

use nalgebra::{SMatrix, Vector3};
use serde::{Deserialize, Serialize};

use super::{check_limits, measured_state, ControlInput, Controller, ControllerState};
use crate::error::{GimbalError, Result};
use crate::math::Vec2;
use crate::model::Params;
use crate::plant::residual::{InverseModel, InverseModelKind};

/// Bandwidths of one channel.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdrcAxis {
    /// Controller bandwidth `wc`, rad/s.
    pub wc: f64,
    /// Observer bandwidth `wo`, rad/s.
    pub wo: f64,
    /// Input gain `b0` (1 for an acceleration command).
    pub b0: f64,
}

/// The bandwidths the tuner starts from (the common rule of thumb `wo` = 5 `wc`).
pub const TUNING_START: AdrcAxis = AdrcAxis {
    wc: 40.0,
    wo: 200.0,
    b0: 1.0,
};

/// Configuration of the ADRC.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdrcConfig {
    /// Azimuth channel.
    pub azimuth: AdrcAxis,
    /// Elevation channel.
    pub elevation: AdrcAxis,
    /// Limit of the commanded acceleration per axis, rad/s^2.
    pub acc_limit: [f64; 2],
    /// Limit of the output torque per axis, N m.
    pub torque_limit: [f64; 2],
    /// Control period, s.
    pub dt: f64,
    /// Inverse model turning acceleration into torque.
    pub inverse_model: InverseModelKind,
    /// Reference feedforward (`r_dot`, `r_ddot` in the control law); off gives the setpoint law.
    pub feedforward: bool,
}

impl Default for AdrcConfig {
    fn default() -> Self {
        Self {
            // `gimbal-gym tune --controller adrc` (300 evaluations from TUNING_START)
            azimuth: AdrcAxis {
                wc: 183.17156786065232,
                wo: 490.429194434435,
                b0: 1.0,
            },
            elevation: AdrcAxis {
                wc: 210.57288215900095,
                wo: 348.63155223847576,
                b0: 1.0,
            },
            acc_limit: [2000.0, 2000.0],
            torque_limit: [0.9225, 0.54],
            dt: 1e-3,
            inverse_model: InverseModelKind::Ideal,
            feedforward: true,
        }
    }
}

impl AdrcConfig {
    /// Validate, naming the field.
    pub fn validate(&self) -> Result<()> {
        for (name, a) in [("azimuth", &self.azimuth), ("elevation", &self.elevation)] {
            for (k, v) in [("wc", a.wc), ("wo", a.wo), ("b0", a.b0)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(GimbalError::config(
                        format!("{name}.{k}"),
                        format!("must be finite and > 0, got {v}"),
                    ));
                }
            }
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(GimbalError::config("dt", "must be finite and > 0 s"));
        }
        check_limits("acc_limit", &self.acc_limit)?;
        check_limits("torque_limit", &self.torque_limit)
    }
}

/// The linear ESO of one channel, discretized by zero-order hold.
#[derive(Clone, Debug, PartialEq)]
pub struct Eso {
    phi: SMatrix<f64, 3, 3>,
    gamma: SMatrix<f64, 3, 2>,
    /// The estimate `[y, y_dot, f]`.
    pub z: Vector3<f64>,
}

impl Eso {
    /// The observer with all poles at `-wo` (rad/s) for `y_dd = b0 u + f`, period `dt` s.
    pub fn new(wo: f64, b0: f64, dt: f64) -> Self {
        // z_dot = (A - L C) z + [B, L] [u; y]
        let l = Vector3::new(3.0 * wo, 3.0 * wo * wo, wo * wo * wo);
        let mut m = SMatrix::<f64, 5, 5>::zeros();
        m[(0, 1)] = 1.0;
        m[(1, 2)] = 1.0;
        for r in 0..3 {
            m[(r, 0)] -= l[r];
            m[(r, 4)] = l[r];
        }
        m[(1, 3)] = b0;
        let e = (m * dt).exp();
        Self {
            phi: e.fixed_view::<3, 3>(0, 0).into_owned(),
            gamma: e.fixed_view::<3, 2>(0, 3).into_owned(),
            z: Vector3::zeros(),
        }
    }

    /// Start at `y`, `y_dot` with zero disturbance estimate.
    pub fn reset(&mut self, y: f64, y_dot: f64) {
        self.z = Vector3::new(y, y_dot, 0.0);
    }

    /// Advance one period with input `u` (held) and measurement `y`.
    pub fn update(&mut self, u: f64, y: f64) {
        self.z = self.phi * self.z + self.gamma * nalgebra::Vector2::new(u, y);
    }
}

/// The internal state of an ADRC.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdrcState {
    /// The observers' estimates `[y (rad), y_dot (rad/s), f (rad/s^2)]` per axis
    /// `[azimuth, elevation]`.
    pub z: [[f64; 3]; 2],
    /// A step has been taken since the reset (the first one starts the observers at the
    /// measurement).
    pub started: bool,
}

/// The two-channel ADRC.
#[derive(Clone, Debug)]
pub struct Adrc {
    cfg: AdrcConfig,
    inverse: InverseModel,
    eso: [Eso; 2],
    started: bool,
}

impl Adrc {
    /// An ADRC with `cfg` (validated).
    pub fn new(cfg: AdrcConfig) -> Result<Self> {
        cfg.validate()?;
        let inverse = InverseModel::new(&Params::paper(), cfg.inverse_model)?;
        let eso = [
            Eso::new(cfg.azimuth.wo, cfg.azimuth.b0, cfg.dt),
            Eso::new(cfg.elevation.wo, cfg.elevation.b0, cfg.dt),
        ];
        Ok(Self {
            cfg,
            inverse,
            eso,
            started: false,
        })
    }

    /// The observers' estimates `[y, y_dot, f]` per axis.
    pub fn estimates(&self) -> [Vector3<f64>; 2] {
        [self.eso[0].z, self.eso[1].z]
    }
}

impl Controller for Adrc {
    fn reset(&mut self) {
        self.started = false;
        for e in &mut self.eso {
            e.z = Vector3::zeros();
        }
    }

    fn step(&mut self, input: &ControlInput<'_>) -> Result<Vec2> {
        let m = input.measured;
        if !self.started {
            for k in 0..2 {
                self.eso[k].reset(m.angles[k], m.rates[k]);
            }
            self.started = true;
        }
        let mut acc = Vec2::zeros();
        let ff = if self.cfg.feedforward { 1.0 } else { 0.0 };
        for k in 0..2 {
            let a = if k == 0 { self.cfg.azimuth } else { self.cfg.elevation };
            let z = self.eso[k].z;
            let r = input.reference[k];
            let u0 = a.wc * a.wc * (r.pos - z[0]) + 2.0 * a.wc * (ff * r.vel - z[1]) + ff * r.acc;
            acc[k] = ((u0 - z[2]) / a.b0).clamp(-self.cfg.acc_limit[k], self.cfg.acc_limit[k]);
        }
        let x = measured_state(m);
        let raw = self.inverse.torques(&x, &acc)?;
        let mut u = Vec2::zeros();
        for k in 0..2 {
            u[k] = raw[k].clamp(-self.cfg.torque_limit[k], self.cfg.torque_limit[k]);
        }
        // feed the observers the acceleration the limited torque commands
        let applied = if u != raw {
            self.inverse.accelerations(&x, &u)?
        } else {
            acc
        };
        for k in 0..2 {
            self.eso[k].update(applied[k], m.angles[k]);
        }
        if !u.iter().all(|v| v.is_finite()) {
            return Err(GimbalError::non_finite("ADRC output"));
        }
        Ok(u)
    }

    fn state(&self) -> ControllerState {
        let z = |k: usize| -> [f64; 3] { self.eso[k].z.into() };
        ControllerState::Adrc(AdrcState {
            z: [z(0), z(1)],
            started: self.started,
        })
    }

    fn set_state(&mut self, state: &ControllerState) -> Result<()> {
        match state {
            ControllerState::Adrc(s) => {
                for (e, z) in self.eso.iter_mut().zip(s.z) {
                    e.z = Vector3::from(z);
                }
                self.started = s.started;
                Ok(())
            }
            other => Err(other.wrong_kind("adrc")),
        }
    }
}
