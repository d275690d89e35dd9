//! Joint friction: a static viscous + Coulomb + Stribeck curve, or the dynamic LuGre model
//! (Canudas de Wit et al., 1995; cited in the paper's introduction). Friction torques `T_fr`
//! oppose the motion; the plant adds `-T_fr` to the drive.

use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};

/// The Stribeck curve `g(w) = Fc + (Fs - Fc) exp(-(w / ws)^2)`, N m.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stribeck {
    /// Viscous coefficient, N m s/rad.
    pub viscous: f64,
    /// Coulomb (sliding) friction torque `Fc`, N m.
    pub coulomb: f64,
    /// Static (breakaway) friction torque `Fs >= Fc`, N m.
    pub stiction: f64,
    /// Stribeck velocity `ws`, rad/s.
    pub stribeck_velocity: f64,
}

impl Stribeck {
    /// `g(w)`, N m.
    pub fn g(&self, w: f64) -> f64 {
        let r = w / self.stribeck_velocity;
        self.coulomb + (self.stiction - self.coulomb) * (-r * r).exp()
    }

    fn validate(&self, field: &str) -> Result<()> {
        for (k, v) in [
            ("viscous", self.viscous),
            ("coulomb", self.coulomb),
            ("stiction", self.stiction),
            ("stribeck_velocity", self.stribeck_velocity),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(GimbalError::config(
                    format!("{field}.{k}"),
                    format!("must be finite and >= 0, got {v}"),
                ));
            }
        }
        if self.stribeck_velocity <= 0.0 {
            return Err(GimbalError::config(format!("{field}.stribeck_velocity"), "must be > 0"));
        }
        if self.stiction < self.coulomb {
            return Err(GimbalError::config(
                format!("{field}.stiction"),
                format!("must be >= coulomb ({}), got {}", self.coulomb, self.stiction),
            ));
        }
        Ok(())
    }
}

/// The friction model of one joint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Friction {
    /// No friction.
    #[default]
    None,
    /// Static curve `T_fr = viscous w + g(w) tanh(w / smoothing_velocity)`; the tanh regularizes
    /// the sign function at `w = 0` for fixed-step integration.
    Static {
        /// The Stribeck curve.
        #[serde(flatten)]
        curve: Stribeck,
        /// Regularization velocity of the sign function, rad/s.
        smoothing_velocity: f64,
    },
    /// LuGre: bristle deflection `z` with `dz/dt = w - sigma0 |w| z / g(w)` and
    /// `T_fr = sigma0 z + sigma1 dz/dt + viscous w`.
    Lugre {
        /// The Stribeck curve.
        #[serde(flatten)]
        curve: Stribeck,
        /// Bristle stiffness `sigma0`, N m/rad.
        sigma0: f64,
        /// Bristle damping `sigma1`, N m s/rad.
        sigma1: f64,
    },
}

/// `z s phi(lambda s)` helper: `phi(x) = (1 - e^-x) / x`, `phi(0) = 1`.
pub(crate) fn phi(x: f64) -> f64 {
    if x.abs() < 1e-9 {
        1.0 - 0.5 * x
    } else {
        -(-x).exp_m1() / x
    }
}

/// The exact solution `z(s)` of `dz/ds = u - lambda z` from `z0` (constant `u`, `lambda >= 0`).
pub(crate) fn relax(z0: f64, u: f64, lambda: f64, s: f64) -> f64 {
    z0 * (-lambda * s).exp() + u * s * phi(lambda * s)
}

impl Friction {
    /// Validate the parameters; `field` names this joint's entry.
    pub fn validate(&self, field: &str) -> Result<()> {
        match self {
            Self::None => Ok(()),
            Self::Static {
                curve,
                smoothing_velocity,
            } => {
                curve.validate(field)?;
                if !(smoothing_velocity.is_finite() && *smoothing_velocity > 0.0) {
                    return Err(GimbalError::config(
                        format!("{field}.smoothing_velocity"),
                        "must be finite and > 0 rad/s",
                    ));
                }
                Ok(())
            }
            Self::Lugre { curve, sigma0, sigma1 } => {
                curve.validate(field)?;
                if !(sigma0.is_finite() && *sigma0 > 0.0) {
                    return Err(GimbalError::config(
                        format!("{field}.sigma0"),
                        "must be finite and > 0 N m/rad",
                    ));
                }
                if !(sigma1.is_finite() && *sigma1 >= 0.0) {
                    return Err(GimbalError::config(
                        format!("{field}.sigma1"),
                        "must be finite and >= 0 N m s/rad",
                    ));
                }
                if curve.coulomb <= 0.0 {
                    return Err(GimbalError::config(
                        format!("{field}.coulomb"),
                        "LuGre needs coulomb > 0",
                    ));
                }
                Ok(())
            }
        }
    }

    /// True for the dynamic model (it has a bristle state).
    pub fn has_state(&self) -> bool {
        matches!(self, Self::Lugre { .. })
    }

    /// The bristle relaxation rate `sigma0 |w| / g(w)`, 1/s (LuGre only).
    fn lambda(sigma0: f64, curve: &Stribeck, w: f64) -> f64 {
        sigma0 * w.abs() / curve.g(w)
    }

    /// Friction torque `T_fr` (N m, opposing) at joint rate `w`, `s` seconds into a step that
    /// started with bristle state `z0` (the rate is taken as constant over `s`).
    #[inline]
    pub fn torque(&self, w: f64, z0: f64, s: f64) -> f64 {
        match self {
            Self::None => 0.0,
            Self::Static {
                curve,
                smoothing_velocity,
            } => curve.viscous * w + curve.g(w) * (w / smoothing_velocity).tanh(),
            Self::Lugre { curve, sigma0, sigma1 } => {
                let lambda = Self::lambda(*sigma0, curve, w);
                let z = relax(z0, w, lambda, s);
                let zdot = w - lambda * z;
                sigma0 * z + sigma1 * zdot + curve.viscous * w
            }
        }
    }

    /// The friction torque `T_fr` (N m) in steady motion at rate `w`: the static curve itself, or
    /// LuGre's at its steady bristle deflection (`sigma0 z = g(w) sign(w)`): what an inverse model
    /// that knows the friction adds (the detailed model of Sec. IV-D).
    pub fn steady_torque(&self, w: f64) -> f64 {
        match self {
            Self::None => 0.0,
            Self::Static { .. } => self.torque(w, 0.0, 0.0),
            Self::Lugre { curve, .. } => curve.g(w) * w.signum() * f64::from(w != 0.0) + curve.viscous * w,
        }
    }

    /// The bristle state after `h` seconds at rate `w` (unchanged for stateless models).
    #[inline]
    pub fn advance(&self, w: f64, z0: f64, h: f64) -> f64 {
        match self {
            Self::Lugre { curve, sigma0, .. } => relax(z0, w, Self::lambda(*sigma0, curve, w), h),
            _ => z0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CURVE: Stribeck = Stribeck {
        viscous: 0.002,
        coulomb: 0.02,
        stiction: 0.03,
        stribeck_velocity: 0.05,
    };

    #[test]
    fn static_curve_matches_formula() {
        let f = Friction::Static {
            curve: CURVE,
            smoothing_velocity: 1e-3,
        };
        for w in [-2.0, -0.05, 0.01, 0.3, 5.0] {
            let g = 0.02 + 0.01 * (-(w / 0.05f64).powi(2)).exp();
            let expected = 0.002 * w + g * (w / 1e-3f64).tanh();
            assert!((f.torque(w, 0.0, 0.0) - expected).abs() < 1e-15);
        }
        // it always opposes the motion
        for w in [-1.0, -1e-4, 1e-4, 1.0] {
            assert!(f.torque(w, 0.0, 0.0) * w > 0.0);
        }
    }

    #[test]
    fn lugre_steady_state_is_the_stribeck_curve() {
        let f = Friction::Lugre {
            curve: CURVE,
            sigma0: 100.0,
            sigma1: 0.5,
        };
        for w in [-3.0, -0.1, 0.02, 0.5, 4.0] {
            // after a long time at constant w, z = g(w) sign(w) / sigma0 and T_fr = g sign(w) + viscous w
            let z = f.advance(w, 0.0, 10.0);
            let t = f.torque(w, z, 0.0);
            assert!(
                (t - (CURVE.g(w) * w.signum() + CURVE.viscous * w)).abs() < 1e-9,
                "w {w}: {t}"
            );
        }
    }

    #[test]
    fn relax_solves_the_ode() {
        let (z0, u, lambda) = (0.3, -2.0, 7.0);
        let s = 0.4;
        let h = 1e-3;
        let dz = (relax(z0, u, lambda, s + h) - relax(z0, u, lambda, s - h)) / (2.0 * h);
        assert!((dz - (u - lambda * relax(z0, u, lambda, s))).abs() < 1e-5);
        assert!((relax(z0, u, 0.0, s) - (z0 + u * s)).abs() < 1e-15);
    }
}
