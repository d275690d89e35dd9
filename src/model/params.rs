//! The gimbal's physical parameters: Tables B.I–B.III of the paper, in SI units.
//!
//! [`Params`] is plain data with a serde JSON form (the dict keys of ARCHITECTURE.md §4). Unknown keys are
//! rejected and missing keys take the paper's value, so `{"m_a": 0.6}` is the paper's gimbal with a
//! heavier yaw ring. [`Params::validate`] checks a parameter set and names the offending field;
//! [`crate::model::Model`] is the validated, precomputed form used by the dynamics.

use serde::{Deserialize, Serialize};

use super::inertia::validate_inertia;
use crate::config::{from_json_named, parse_json, require_object_shape};
use crate::error::{GimbalError, Result};

/// A brushless DC motor (Table B.II): `L di/dt = V - R i - Kb w`, shaft torque `Kt i - b w`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Torque constant, N m / A.
    #[serde(rename = "Kt")]
    pub kt: f64,
    /// Back-EMF constant, V / (rad/s).
    #[serde(rename = "Kb")]
    pub kb: f64,
    /// Winding resistance, ohm.
    #[serde(rename = "R")]
    pub r: f64,
    /// Winding inductance, H.
    #[serde(rename = "L")]
    pub l: f64,
    /// Viscous friction of the motor, N m / (rad/s).
    pub b: f64,
}

impl MotorParams {
    /// The yaw (azimuth) motor of Table B.II.
    pub const PAPER_YAW: Self = Self {
        kt: 0.0615,
        kb: 0.0616,
        r: 1.42,
        l: 0.67e-3,
        b: 2.15e-5,
    };
    /// The pitch (elevation) motor of Table B.II.
    pub const PAPER_PITCH: Self = Self {
        kt: 0.036,
        kb: 0.0359,
        r: 1.31,
        l: 0.48e-3,
        b: 10.45e-6,
    };

    /// Electrical time constant `L / R`, s.
    pub fn time_constant(&self) -> f64 {
        self.l / self.r
    }

    fn validate(&self, name: &str) -> Result<()> {
        for (key, v, positive) in [
            ("Kt", self.kt, true),
            ("Kb", self.kb, true),
            ("R", self.r, true),
            ("L", self.l, true),
            ("b", self.b, false),
        ] {
            // (the field name is formatted only on failure: a reset validates every sample)
            let field = || format!("{name}.{key}");
            if !v.is_finite() {
                return Err(GimbalError::config(field(), format!("must be finite, got {v}")));
            }
            if positive && !(v > 0.0 && v.is_normal()) {
                return Err(GimbalError::config(
                    field(),
                    format!("must be > 0 (and not subnormal), got {v}"),
                ));
            }
            if !positive && v < 0.0 {
                return Err(GimbalError::config(field(), format!("must be >= 0, got {v}")));
            }
        }
        Ok(())
    }
}

/// The two-axis gimbal's parameters (SI units). Field names are the JSON / dict keys.
///
/// Defaults are the paper's Tables B.I (distances), B.II (masses, motors, field of regard) and
/// B.III (inertia tensors about each CoG, body axes, signed entries as printed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[allow(non_snake_case)]
pub struct Params {
    /// Mass of the yaw (outer) gimbal, kg.
    pub m_a: f64,
    /// Mass of the pitch (inner) gimbal with the payload, kg.
    pub m_m: f64,
    /// Inertia tensor of the yaw gimbal about its CoG, yaw-gimbal axes, kg m^2 (row-major).
    pub J_a: [[f64; 3]; 3],
    /// Inertia tensor of the pitch gimbal about its CoG, pitch-gimbal axes, kg m^2 (row-major).
    pub J_m: [[f64; 3]; 3],
    /// CoG of the yaw gimbal relative to the yaw joint `a`, yaw axes, m.
    pub r_Ga_a: [f64; 3],
    /// CoG of the pitch gimbal relative to the pitch joint `m`, pitch axes, m.
    pub r_Gm_m: [f64; 3],
    /// Pitch joint `m` relative to the yaw joint `a`, yaw axes, m (Fig. 5 axis offset lives here).
    pub r_m_a: [f64; 3],
    /// Yaw joint `a` relative to the base CoG, base axes, m.
    pub r_a_b: [f64; 3],
    /// Gravitational acceleration, m/s^2; gravity is `[0, 0, -g]` in the inertial frame (z up).
    pub g: f64,
    /// The yaw motor.
    pub motor_yaw: MotorParams,
    /// The pitch motor.
    pub motor_pitch: MotorParams,
    /// Field-of-regard half-ranges `[yaw, pitch]`, rad (Table B.II: ±45°, ±20°).
    pub field_of_regard: [f64; 2],
}

impl Default for Params {
    fn default() -> Self {
        Self::paper()
    }
}

/// Bounds on the parameters, wide enough for any gimbal and tight enough that the dynamics of
/// every valid plant stay far from overflow (a 1e154 m CoG offset overflowed the mass matrix).
/// Masses, kg.
pub const MIN_MASS: f64 = 1e-6;
/// See [`MIN_MASS`].
pub const MAX_MASS: f64 = 1e6;
/// The largest inertia-tensor entry, kg m^2.
pub const MAX_INERTIA: f64 = 1e6;
/// The largest entry of a position vector (CoG and joint offsets), m.
pub const MAX_LENGTH: f64 = 1e3;
/// The largest gravity, m/s^2.
pub const MAX_GRAVITY: f64 = 1e3;

impl Params {
    /// The paper's gimbal: Tables B.I–B.III.
    pub fn paper() -> Self {
        let mm = 1e-3;
        Self {
            m_a: 0.555,
            m_m: 1.138,
            J_a: [
                [0.002, -3.089e-6, 2.505e-5],
                [-3.089e-6, 0.004, 3.17e-6],
                [2.505e-5, 3.17e-6, 0.002],
            ],
            J_m: [
                [0.004, 9.157e-6, 1.418e-5],
                [9.157e-6, 0.003, -1.355e-4],
                [1.418e-5, -1.355e-4, 0.004],
            ],
            r_Ga_a: [0.0, 0.0, 57.5 * mm],
            r_Gm_m: [0.0, -44.5 * mm, 0.0],
            r_m_a: [0.0, 44.5 * mm, 57.5 * mm],
            r_a_b: [31.625 * mm, 0.0, -57.5 * mm],
            g: 9.81,
            motor_yaw: MotorParams::PAPER_YAW,
            motor_pitch: MotorParams::PAPER_PITCH,
            field_of_regard: [45f64.to_radians(), 20f64.to_radians()],
        }
    }

    /// The controller's *ideal* model (Sec. III-B, ARCHITECTURE.md §3): this parameter set with the inertia
    /// off-diagonals zeroed (CoG and joint vectors are kept: the paper's values put both CoGs on
    /// the axes). Friction, disturbances and base motion are left out by the caller.
    pub fn ideal(&self) -> Self {
        let mut p = self.clone();
        for j in [&mut p.J_a, &mut p.J_m] {
            for (r, row) in j.iter_mut().enumerate() {
                for (c, v) in row.iter_mut().enumerate() {
                    if r != c {
                        *v = 0.0;
                    }
                }
            }
        }
        p
    }

    /// Parse from JSON. Unknown keys and invalid values are errors that name the field.
    pub fn from_json(s: &str) -> Result<Self> {
        let v = parse_json(s)?;
        require_object_shape(&v, &crate::config::to_value(&Self::paper()), "")?;
        let p: Self = from_json_named(s)?;
        p.validate()?;
        Ok(p)
    }

    /// Serialize to JSON (all keys).
    pub fn to_json(&self) -> String {
        crate::config::to_string(self)
    }

    /// Check every field: finite values, positive masses, symmetric positive-definite inertias
    /// satisfying the triangle inequality (within [`super::inertia::TRIANGLE_TOLERANCE`]), valid motors.
    pub fn validate(&self) -> Result<()> {
        for (name, m) in [("m_a", self.m_a), ("m_m", self.m_m)] {
            if !(MIN_MASS..=MAX_MASS).contains(&m) {
                return Err(GimbalError::config(
                    name,
                    format!("mass must be in [{MIN_MASS}, {MAX_MASS}] kg, got {m}"),
                ));
            }
        }
        for (name, j) in [("J_a", &self.J_a), ("J_m", &self.J_m)] {
            validate_inertia(name, j)?;
            if let Some(v) = j.iter().flatten().find(|v| !(v.abs() <= MAX_INERTIA)) {
                return Err(GimbalError::config(
                    name,
                    format!("entries must be within {MAX_INERTIA} kg m^2, got {v}"),
                ));
            }
        }
        for (name, v) in [
            ("r_Ga_a", self.r_Ga_a),
            ("r_Gm_m", self.r_Gm_m),
            ("r_m_a", self.r_m_a),
            ("r_a_b", self.r_a_b),
        ] {
            if let Some(i) = v.iter().position(|x| !(x.abs() <= MAX_LENGTH)) {
                return Err(GimbalError::config(
                    name,
                    format!("entry {i} must be finite and within {MAX_LENGTH} m, got {}", v[i]),
                ));
            }
        }
        if !(0.0..=MAX_GRAVITY).contains(&self.g) {
            return Err(GimbalError::config(
                "g",
                format!("must be in [0, {MAX_GRAVITY}] m/s^2, got {}", self.g),
            ));
        }
        self.motor_yaw.validate("motor_yaw")?;
        self.motor_pitch.validate("motor_pitch")?;
        for (i, v) in self.field_of_regard.iter().enumerate() {
            if !v.is_finite() || *v <= 0.0 {
                return Err(GimbalError::config(
                    "field_of_regard",
                    format!("entry {i} must be finite and > 0 rad, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_tables_validate() {
        Params::paper().validate().unwrap();
        Params::paper().ideal().validate().unwrap();
    }

    #[test]
    fn json_round_trip_and_errors_name_the_field() {
        let p = Params::paper();
        assert_eq!(Params::from_json(&p.to_json()).unwrap(), p);
        let partial = Params::from_json(r#"{"m_a": 0.6}"#).unwrap();
        assert_eq!(partial.m_a, 0.6);
        assert_eq!(partial.m_m, p.m_m);
        match Params::from_json(r#"{"m_x": 1.0}"#) {
            Err(GimbalError::InvalidConfig { field, .. }) => assert_eq!(field, "m_x"),
            other => panic!("{other:?}"),
        }
        assert!(Params::from_json("[2, 3]").is_err());
        assert!(Params::from_json(r#"{"motor_yaw": [0.1, 0.1, 1, 0.001, 0]}"#).is_err());
        match Params::from_json(r#"{"m_a": -1.0}"#) {
            Err(GimbalError::InvalidConfig { field, .. }) => assert_eq!(field, "m_a"),
            other => panic!("{other:?}"),
        }
        match Params::from_json(r#"{"motor_pitch": {"Kt": 0.1, "Kb": 0.1, "R": 1.0, "L": 1e-3}}"#) {
            Err(GimbalError::InvalidConfig { field, .. }) => assert_eq!(field, "motor_pitch.b"),
            other => panic!("{other:?}"),
        }
        match Params::from_json(r#"{"motor_pitch": {"Kt": 0.1, "Kb": 0.1, "R": 1.0, "L": 1e-3, "b": 0, "X": 1}}"#) {
            Err(GimbalError::InvalidConfig { field, .. }) => assert_eq!(field, "motor_pitch.X"),
            other => panic!("{other:?}"),
        }
        match Params::from_json(r#"{"J_a": [[1, 0, 0], [0, 1, 0]]}"#) {
            Err(GimbalError::InvalidConfig { field, .. }) => assert!(field.starts_with("J_a"), "{field}"),
            other => panic!("{other:?}"),
        }
        match Params::from_json(r#"{"motor_yaw": {"Kt": 0.1, "Kb": 0.1, "R": 0.0, "L": 1e-3, "b": 0}}"#) {
            Err(GimbalError::InvalidConfig { field, .. }) => assert_eq!(field, "motor_yaw.R"),
            other => panic!("{other:?}"),
        }
        let impossible = r#"{"J_m": [[0.001, 0, 0], [0, 0.001, 0], [0, 0, 0.003]]}"#;
        match Params::from_json(impossible) {
            Err(GimbalError::InvalidConfig { field, reason }) => {
                assert_eq!(field, "J_m");
                assert!(reason.contains("triangle"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
    }
}
