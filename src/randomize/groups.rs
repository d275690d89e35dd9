//! The schema groups of a [`super::RandomizationSpec`]: what is randomized of the gimbal's
//! parameters ([`ParamsSpec`]), the disturbances ([`DisturbanceSpec`], [`FrictionKind`]), the base
//! motion ([`BaseSpec`], [`BaseKind`]) and the sensors ([`SensorSpec`]), each defaulting to "as
//! nominal".

use serde::{Deserialize, Serialize};

use super::distributions::{fixed, Dist};

/// Randomization of the gimbal's parameters (relative to the nominal ones).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParamsSpec {
    /// Factor on each mass (drawn separately for m_a and m_m).
    pub mass_scale: Dist,
    /// Added to each component of `r_Ga_a` and `r_Gm_m`, m.
    pub cog_offset: Dist,
    /// Added to each component of `r_m_a` (the axis offset of Fig. 5a), m.
    pub axis_offset: Dist,
    /// Factor on each principal moment of inertia (the result is kept physical).
    pub inertia_scale: Dist,
    /// Rotation of the principal axes about each body axis, rad.
    pub inertia_tilt: Dist,
    /// Factor on each motor constant (Kt and Kb together, R, L, b), per motor.
    pub motor_scale: Dist,
}

impl Default for ParamsSpec {
    fn default() -> Self {
        Self {
            mass_scale: fixed(1.0),
            cog_offset: fixed(0.0),
            axis_offset: fixed(0.0),
            inertia_scale: fixed(1.0),
            inertia_tilt: fixed(0.0),
            motor_scale: fixed(1.0),
        }
    }
}

/// The friction model that randomization samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionKind {
    /// No friction.
    #[default]
    None,
    /// The static Stribeck curve.
    Static,
    /// LuGre.
    Lugre,
}

/// Randomization of the disturbances.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceSpec {
    /// Scale of Eqns 18–19.
    pub paper_scale: Dist,
    /// Friction model of both joints.
    pub friction: FrictionKind,
    /// Viscous coefficient, N m s/rad.
    pub viscous: Dist,
    /// Coulomb torque, N m.
    pub coulomb: Dist,
    /// Stiction / Coulomb ratio (>= 1).
    pub stiction_ratio: Dist,
    /// Stribeck velocity, rad/s.
    pub stribeck_velocity: Dist,
    /// Sign regularization of the static curve, rad/s.
    pub smoothing_velocity: f64,
    /// LuGre bristle stiffness, N m/rad.
    pub sigma0: Dist,
    /// LuGre bristle damping, N m s/rad.
    pub sigma1: Dist,
    /// Cable restraint on both joints.
    pub cable: bool,
    /// Cable stiffness, N m/rad.
    pub cable_stiffness: Dist,
    /// Cable neutral angle, rad.
    pub cable_neutral: Dist,
    /// Cable hysteresis torque, N m.
    pub cable_hysteresis: Dist,
    /// Cable hysteresis transition angle, rad.
    pub cable_transition: Dist,
}

impl Default for DisturbanceSpec {
    fn default() -> Self {
        Self {
            paper_scale: fixed(0.0),
            friction: FrictionKind::None,
            viscous: fixed(0.0),
            coulomb: fixed(0.0),
            stiction_ratio: fixed(1.0),
            stribeck_velocity: fixed(0.05),
            smoothing_velocity: 1e-3,
            sigma0: fixed(100.0),
            sigma1: fixed(0.5),
            cable: false,
            cable_stiffness: fixed(0.0),
            cable_neutral: fixed(0.0),
            cable_hysteresis: fixed(0.0),
            cable_transition: fixed(0.02),
        }
    }
}

/// The kind of base motion that randomization samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaseKind {
    /// The nominal plant's base motion (static unless the nominal plant says otherwise).
    #[default]
    Nominal,
    /// Band-limited random body rates and CoG acceleration.
    BandLimited,
}

/// Randomization of the base motion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaseSpec {
    /// Which kind of motion.
    pub kind: BaseKind,
    /// RMS body rate per axis, rad/s.
    pub rate_rms: Dist,
    /// RMS CoG acceleration per axis, m/s^2.
    pub acc_rms: Dist,
    /// Lowest frequency, Hz.
    pub f_low: f64,
    /// Highest frequency, Hz.
    pub f_high: f64,
    /// Sinusoids per signal.
    pub components: usize,
    /// Initial pitch and roll of the base, rad.
    pub tilt: Dist,
}

impl Default for BaseSpec {
    fn default() -> Self {
        Self {
            kind: BaseKind::Nominal,
            rate_rms: fixed(0.0),
            acc_rms: fixed(0.0),
            f_low: 0.1,
            f_high: 2.0,
            components: 16,
            tilt: fixed(0.0),
        }
    }
}

/// Randomization of the sensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// Gyro white noise, rad/s.
    pub gyro_noise: Dist,
    /// Gyro bias per axis, rad/s.
    pub gyro_bias: Dist,
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self {
            gyro_noise: fixed(0.0),
            gyro_bias: fixed(0.0),
        }
    }
}
