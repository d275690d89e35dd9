//! Disturbance torques of the real plant, *added* to the drive torques (ARCHITECTURE.md §3): the
//! polynomial disturbances of Eqns 14/18/19, joint friction (static Stribeck curve or LuGre),
//! cable restraint with hysteresis, and a constant torque. Static and dynamic mass unbalance
//! are not here: they come from the model itself (CoG offsets, axis offset, inertia
//! off-diagonals in [`crate::model::Params`]).
//!
//! Friction and cable hysteresis carry internal states (LuGre bristle deflection, hysteresis
//! state), one per joint. They relax on time scales that can be far shorter than the physics step,
//! so within a step they are integrated exactly for the rate of each RK4 stage (the same scheme
//! as the motor current, [`crate::plant::integrator`]).

pub mod cable;
pub mod friction;
pub mod polynomial;

use serde::{Deserialize, Serialize};

pub use cable::Cable;
pub use friction::{Friction, Stribeck};
pub use polynomial::{paper_torques, Polynomial};

use crate::error::{GimbalError, Result};
use crate::math::{State, Vec2};

/// The largest constant disturbance torque a plant may have, N m.
pub const MAX_CONSTANT_TORQUE: f64 = 1e3;

/// One value per joint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerAxis<T> {
    /// The yaw (azimuth) joint.
    pub yaw: T,
    /// The pitch (elevation) joint.
    pub pitch: T,
}

impl<T> PerAxis<T> {
    /// `[yaw, pitch]` by index.
    pub fn get(&self, k: usize) -> &T {
        if k == 0 {
            &self.yaw
        } else {
            &self.pitch
        }
    }
}

/// Which disturbances act on the plant, with their parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceConfig {
    /// Scale of the paper's Eqns 18–19 (0 = off, 1 = as printed).
    pub paper_scale: f64,
    /// An additional Eqn 14 polynomial with coefficients `k1..k37` per axis (none by default).
    pub polynomial: Option<Polynomial>,
    /// Joint friction.
    pub friction: PerAxis<Friction>,
    /// Cable and cooling-pipe restraint (none by default).
    pub cable: PerAxis<Option<Cable>>,
    /// A constant torque added to the drives `[yaw, pitch]`, N m.
    pub constant: [f64; 2],
}

impl Default for DisturbanceConfig {
    fn default() -> Self {
        Self::none()
    }
}

/// Internal states of the disturbances: LuGre bristle deflections (rad) and cable hysteresis
/// states (dimensionless), per joint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceState {
    /// LuGre bristle deflection `[yaw, pitch]`, rad.
    pub bristle: [f64; 2],
    /// Cable hysteresis state `[yaw, pitch]`, in [-1, 1].
    pub cable: [f64; 2],
}

/// The disturbance torques by component (N m, added to the drives).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceTorques {
    /// Eqns 18–19 (scaled) plus the Eqn 14 polynomial.
    pub polynomial: Vec2,
    /// `-T_fr` of the joint friction.
    pub friction: Vec2,
    /// Cable restraint.
    pub cable: Vec2,
    /// The constant torque.
    pub constant: Vec2,
}

impl DisturbanceTorques {
    /// The sum of all components.
    #[inline]
    pub fn total(&self) -> Vec2 {
        self.polynomial + self.friction + self.cable + self.constant
    }
    /// `a * self + b * other`, component-wise (for averaging over a step).
    #[inline]
    pub fn axpy(&mut self, a: f64, other: &Self) {
        self.polynomial += other.polynomial * a;
        self.friction += other.friction * a;
        self.cable += other.cable * a;
        self.constant += other.constant * a;
    }
}

impl DisturbanceConfig {
    /// No disturbances at all.
    pub fn none() -> Self {
        Self {
            paper_scale: 0.0,
            polynomial: None,
            friction: PerAxis::default(),
            cable: PerAxis::default(),
            constant: [0.0; 2],
        }
    }

    /// The paper's simulations: Eqns 18–19 and nothing else.
    pub fn paper() -> Self {
        Self {
            paper_scale: 1.0,
            ..Self::none()
        }
    }

    /// Validate every component, naming the field.
    pub fn validate(&self) -> Result<()> {
        if !self.paper_scale.is_finite() {
            return Err(GimbalError::config("disturbance.paper_scale", "must be finite"));
        }
        if let Some(p) = &self.polynomial {
            p.validate("disturbance.polynomial")?;
        }
        self.friction.yaw.validate("disturbance.friction.yaw")?;
        self.friction.pitch.validate("disturbance.friction.pitch")?;
        if let Some(c) = &self.cable.yaw {
            c.validate("disturbance.cable.yaw")?;
        }
        if let Some(c) = &self.cable.pitch {
            c.validate("disturbance.cable.pitch")?;
        }
        // The drives deliver well under 1 N m; a bound keeps an absurd constant (1e306 N m) from
        // overflowing the accelerations of every plant sampled with it.
        if let Some(i) = self.constant.iter().position(|v| !(v.abs() <= MAX_CONSTANT_TORQUE)) {
            return Err(GimbalError::config(
                format!("disturbance.constant[{i}]"),
                format!("must be finite and within {MAX_CONSTANT_TORQUE} N m"),
            ));
        }
        Ok(())
    }

    /// True when nothing is switched on.
    pub fn is_none(&self) -> bool {
        *self == Self::none()
    }

    /// The torques at stage state `x`, `s` seconds into a step that started from `z0`.
    #[inline(always)]
    pub fn torques(&self, x: &State, z0: &DisturbanceState, s: f64) -> DisturbanceTorques {
        let mut out = DisturbanceTorques::default();
        if self.paper_scale != 0.0 {
            out.polynomial += paper_torques(x) * self.paper_scale;
        }
        if let Some(p) = &self.polynomial {
            out.polynomial += p.torques(x, 1.0);
        }
        let q = [x.psi, x.theta];
        let w = [x.psi_dot, x.theta_dot];
        for k in 0..2 {
            out.friction[k] = -self.friction.get(k).torque(w[k], z0.bristle[k], s);
            if let Some(c) = self.cable.get(k) {
                out.cable[k] = c.torque(q[k], w[k], z0.cable[k], s);
            }
        }
        out.constant = Vec2::new(self.constant[0], self.constant[1]);
        out
    }

    /// The internal states after a step of `h` s from `x0` to `x1` (rates averaged over the step).
    #[inline]
    pub fn advance(&self, z0: &DisturbanceState, x0: &State, x1: &State, h: f64) -> DisturbanceState {
        let w = [0.5 * (x0.psi_dot + x1.psi_dot), 0.5 * (x0.theta_dot + x1.theta_dot)];
        let mut z = *z0;
        #[allow(clippy::needless_range_loop)] // k indexes several per-axis arrays
        for k in 0..2 {
            z.bristle[k] = self.friction.get(k).advance(w[k], z0.bristle[k], h);
            if let Some(c) = self.cable.get(k) {
                z.cable[k] = c.advance(w[k], z0.cable[k], h);
            }
        }
        z
    }
}
