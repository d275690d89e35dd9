//! Cable and cooling-pipe restraint: an angle-dependent spring torque about a neutral angle with
//! a hysteretic part (a Dahl-type state `z` in [-1, 1]): the disturbance added to the drive is
//! `d = -stiffness (q - neutral) - hysteresis z`, with `dz/dt = (q_dot - |q_dot| z) / transition`.
//! Over a cycle of amplitude `A >> transition` the hysteresis dissipates about `4 hysteresis A`.

use serde::{Deserialize, Serialize};

use super::friction::relax;
use crate::error::{GimbalError, Result};

/// The smallest transition angle, rad: the hysteresis state moves at `q_dot / transition`, which
/// a smaller (e.g. subnormal) angle makes infinite at any rate (then NaN torques); far below any
/// physical cable's and the encoders' resolution (about 1e-4 rad).
pub const MIN_TRANSITION: f64 = 1e-9;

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
        if !(self.transition.is_finite() && self.transition >= MIN_TRANSITION) {
            return Err(GimbalError::config(
                format!("{field}.transition"),
                format!("must be finite and >= {MIN_TRANSITION:e} rad, got {}", self.transition),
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

    #[test]
    fn the_smallest_transition_keeps_the_torque_finite_and_a_smaller_one_is_refused() {
        let mut c = Cable {
            stiffness: 0.05,
            neutral: 0.0,
            hysteresis: 0.01,
            transition: MIN_TRANSITION,
        };
        c.validate("cable").unwrap();
        for w in [-1e3, -1.0, 0.0, 1e-6, 1e3] {
            assert!(c.torque(0.2, w, 0.5, 1e-4).is_finite() && c.advance(w, 0.5, 1e-4).is_finite());
        }
        // a subnormal angle made q_dot / transition infinite (NaN torques at the first step)
        c.transition = 2.2e-309;
        assert!(!c.torque(0.2, 2.0, 0.5, 1e-4).is_finite());
        let e = c.validate("cable").unwrap_err().to_string();
        assert!(e.contains("cable.transition") && e.contains(">= 1e-9 rad"), "{e}");
    }
}
