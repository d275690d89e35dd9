//! Cable and cooling-pipe restraint: an angle-dependent spring torque about a neutral angle with
//! a hysteretic part (a Dahl-type state `z` in [-1, 1]): the disturbance added to the drive is
//! `d = -stiffness (q - neutral) - hysteresis z`, with `dz/dt = (q_dot - |q_dot| z) / transition`.
//! Over a cycle of amplitude `A >> transition` the hysteresis dissipates about `4 hysteresis A`.

use serde::{Deserialize, Serialize};

use super::friction::relax;
use crate::error::{GimbalError, Result};

/// The restraint of one joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cable {
    /// Spring stiffness, N m/rad.
    pub stiffness: f64,
    /// Neutral angle of the spring, rad.
    pub neutral: f64,
    /// Hysteresis torque amplitude, N m.
    pub hysteresis: f64,
    /// Angle over which the hysteresis state reverses, rad.
    pub transition: f64,
}

impl Cable {
    /// Validate; `field` names this joint's entry.
    pub fn validate(&self, field: &str) -> Result<()> {
        for (k, v) in [("stiffness", self.stiffness), ("hysteresis", self.hysteresis)] {
            if !v.is_finite() || v < 0.0 {
                return Err(GimbalError::config(
                    format!("{field}.{k}"),
                    format!("must be finite and >= 0, got {v}"),
                ));
            }
        }
        if !self.neutral.is_finite() {
            return Err(GimbalError::config(format!("{field}.neutral"), "must be finite"));
        }
        if !(self.transition.is_finite() && self.transition > 0.0) {
            return Err(GimbalError::config(
                format!("{field}.transition"),
                format!("must be finite and > 0 rad, got {}", self.transition),
            ));
        }
        Ok(())
    }

    /// The disturbance torque (N m, added to the drive) at angle `q` and rate `w`, `s` seconds
    /// into a step that started with hysteresis state `z0`.
    #[inline]
    pub fn torque(&self, q: f64, w: f64, z0: f64, s: f64) -> f64 {
        let z = relax(z0, w / self.transition, w.abs() / self.transition, s);
        -self.stiffness * (q - self.neutral) - self.hysteresis * z
    }

    /// The hysteresis state after `h` seconds at rate `w`.
    #[inline]
    pub fn advance(&self, w: f64, z0: f64, h: f64) -> f64 {
        relax(z0, w / self.transition, w.abs() / self.transition, h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spring_and_saturated_hysteresis() {
        let c = Cable {
            stiffness: 0.05,
            neutral: 0.1,
            hysteresis: 0.01,
            transition: 0.01,
        };
        // at rest with z = 0 it is a spring about the neutral angle
        assert!((c.torque(0.3, 0.0, 0.0, 0.0) - (-0.05 * 0.2)).abs() < 1e-15);
        // moving positive for long, z -> 1: the hysteresis adds -0.01
        let z = c.advance(1.0, 0.0, 1.0);
        assert!((z - 1.0).abs() < 1e-12);
        assert!((c.torque(0.1, 1.0, z, 0.0) + 0.01).abs() < 1e-12);
        let z = c.advance(-1.0, z, 1.0);
        assert!((z + 1.0).abs() < 1e-12);
    }
}
