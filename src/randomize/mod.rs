//! Domain randomization: a serde JSON spec of distributions over the plant (ARCHITECTURE.md §5), sampled
//! from a counter-based generator keyed by `(seed, env_index, episode)`.
//!
//! Every draw comes from the counter-based streams of [`crate::seed`], one stream per group of
//! parameters, so a sample depends on nothing but its key `(seed, env_index, episode, group)`.
//!
//! A distribution is a number (fixed), a list (exact per-env values: env `i` takes entry
//! `i % len`), or an object `{"dist": "fixed"|"uniform"|"normal"|"truncated_normal"|"log_uniform", ...}`.
//!
//! ## The `wide` preset
//!
//! | group | parameter | distribution |
//! |---|---|---|
//! | params | `mass_scale` (m_a, m_m, each) | uniform 0.9–1.1 |
//! | params | `cog_offset` (each component of r_Ga_a, r_Gm_m) | uniform ±3 mm |
//! | params | `axis_offset` (each component of r_m_a, Fig. 5a) | uniform ±2 mm |
//! | params | `inertia_scale` (each principal moment) | uniform 0.8–1.2 |
//! | params | `inertia_tilt` (principal axes, about each body axis) | uniform ±0.1 rad |
//! | params | `motor_scale` (Kt=Kb, R, L, b; each) | uniform 0.9–1.1 |
//! | disturbance | `paper_scale` (Eqns 18–19) | uniform 0–2 |
//! | disturbance | friction: static Stribeck curve, `viscous` | uniform 0–0.01 N m s/rad |
//! | disturbance | `coulomb` | uniform 0–0.02 N m |
//! | disturbance | `stiction_ratio` (Fs/Fc) | uniform 1–1.5 |
//! | disturbance | `stribeck_velocity` | log-uniform 0.01–0.1 rad/s |
//! | disturbance | cable `stiffness` | uniform 0–0.05 N m/rad |
//! | disturbance | cable `neutral` | uniform ±0.1 rad |
//! | disturbance | cable `hysteresis` | uniform 0–0.005 N m (transition 0.02 rad) |
//! | base_motion | band-limited body rates 0.1–2 Hz, `rate_rms` per axis | uniform 0–0.2 rad/s |
//! | base_motion | band-limited CoG acceleration, `acc_rms` per axis | uniform 0–1 m/s^2 |
//! | base_motion | initial `tilt` (pitch, roll) | uniform ±0.2 rad |
//! | sensors | `gyro_noise` | uniform 0–1e-3 rad/s |
//! | sensors | `gyro_bias` (each axis) | normal, std 5e-4 rad/s |
//!
//! What a draw becomes:
//! - **Magnitudes** (friction and cable coefficients, the base motion's RMS values, the gyro
//!   noise) are clamped at 0: a draw below 0 is 0, so a distribution reaching below 0 puts that
//!   share of the plants at 0, and none exceeds its upper bound.
//! - **Principal moments** are the nominal ones times their factors, and the largest is then
//!   capped at the sum of the other two (the triangle inequality, `model::inertia`). Table
//!   B.III's `J_a` is a flat body (`I1 + I2 = I3` within 2e-8 of the trace), so the cap binds
//!   whenever the largest moment's factor exceeds the mean of the other two: under `wide`
//!   about half of `J_a`'s draws lie on the boundary, and its largest moment averages 0.95 of
//!   the nominal one, not 1 (2000 episodes of seed 3). `J_m`'s draws are never capped there.

mod distributions;
mod groups;
pub mod plant_params;
mod presets;
mod sampling;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::Value;

pub use distributions::Dist;
pub use groups::{BaseKind, BaseSpec, DisturbanceSpec, FrictionKind, ParamsSpec, SensorSpec};
pub use plant_params::{PlantParam, N_PLANT_PARAMS, PLANT_PARAMS};
pub use presets::PRESETS;

use crate::error::{GimbalError, Result};
use crate::model::params::MAX_LENGTH;
use crate::plant::sensors::MAX_GYRO_RATE;
use crate::plant::PlantConfig;

/// A randomization spec (ARCHITECTURE.md §5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomizationSpec {
    /// The plant before randomization (flat plant JSON; default: the nominal plant).
    #[serde(with = "plant_json")]
    pub nominal: PlantConfig,
    /// Gimbal parameters.
    pub params: ParamsSpec,
    /// Disturbances.
    pub disturbance: DisturbanceSpec,
    /// Base motion.
    pub base_motion: BaseSpec,
    /// Sensors.
    pub sensors: SensorSpec,
    /// Exact per-env overrides: env index -> a partial flat plant JSON merged over the sample.
    pub overrides: BTreeMap<u64, Value>,
}

mod plant_json {
    use super::*;
    pub fn serialize<S: serde::Serializer>(p: &PlantConfig, s: S) -> std::result::Result<S::Ok, S::Error> {
        p.to_value().serialize(s)
    }
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<PlantConfig, D::Error> {
        let v = Value::deserialize(d)?;
        PlantConfig::from_value(&v).map_err(|e| serde::de::Error::custom(e.to_string()))
    }
}

impl Default for RandomizationSpec {
    fn default() -> Self {
        Self {
            nominal: PlantConfig::nominal(),
            params: ParamsSpec::default(),
            disturbance: DisturbanceSpec::default(),
            base_motion: BaseSpec::default(),
            sensors: SensorSpec::default(),
            overrides: BTreeMap::new(),
        }
    }
}

/// The smallest and largest scale factor a spec may draw for masses, inertias and motor
/// constants: a gimbal a thousand times lighter or heavier than its nominal one.
pub const MIN_SCALE: f64 = 1e-3;
/// See [`MIN_SCALE`].
pub const MAX_SCALE: f64 = 1e3;

impl RandomizationSpec {
    /// Parse JSON (unknown keys, malformed JSON and invalid distributions name the field).
    pub fn from_json(s: &str) -> Result<Self> {
        let v = crate::config::parse_json(s)?;
        let mut template = crate::config::to_value(&Self::default());
        if let Value::Object(t) = &mut template {
            t.remove("nominal"); // checked by PlantConfig itself
        }
        crate::config::require_object_shape(&v, &template, "")?;
        let spec: Self = crate::config::from_json_named(s)?;
        spec.validate()?;
        Ok(spec)
    }

    /// The JSON form.
    pub fn to_json(&self) -> String {
        crate::config::to_string(self)
    }

    /// Check the non-distribution fields, that every physically signed quantity can take a valid
    /// value (a distribution entirely below its lower limit is refused, not clamped), and that
    /// the overrides apply.
    pub fn validate(&self) -> Result<()> {
        self.nominal.validate()?;
        let (p, d, b, s) = (&self.params, &self.disturbance, &self.base_motion, &self.sensors);
        // (field, distribution, true where the value must be > 0 rather than >= 0)
        let signed: [(&str, &Dist, bool); 15] = [
            ("params.mass_scale", &p.mass_scale, true),
            ("params.inertia_scale", &p.inertia_scale, true),
            ("params.motor_scale", &p.motor_scale, true),
            ("disturbance.coulomb", &d.coulomb, false),
            ("disturbance.viscous", &d.viscous, false),
            ("disturbance.stiction_ratio", &d.stiction_ratio, false),
            ("disturbance.stribeck_velocity", &d.stribeck_velocity, true),
            ("disturbance.sigma0", &d.sigma0, true),
            ("disturbance.sigma1", &d.sigma1, false),
            ("disturbance.cable_stiffness", &d.cable_stiffness, false),
            ("disturbance.cable_hysteresis", &d.cable_hysteresis, false),
            ("disturbance.cable_transition", &d.cable_transition, true),
            ("base_motion.rate_rms", &b.rate_rms, false),
            ("base_motion.acc_rms", &b.acc_rms, false),
            ("sensors.gyro_noise", &s.gyro_noise, false),
        ];
        for (field, dist, strict) in signed {
            let m = dist.max_value();
            if m < 0.0 || (strict && m <= 0.0) {
                return Err(GimbalError::config(
                    field,
                    format!(
                        "must be able to take a value {} 0; its largest value is {m}",
                        if strict { ">" } else { ">=" }
                    ),
                ));
            }
        }
        // Factors on masses, inertias and motor constants are used as drawn: every value their
        // distribution can give must lie in [MIN_SCALE, MAX_SCALE], or a later episode's plant
        // would be invalid or numerically singular (a 1e156 inertia overflows the mass matrix).
        // The disturbance and sensor magnitudes above are clamped at their bounds instead.
        for (field, dist) in [
            ("params.mass_scale", &p.mass_scale),
            ("params.inertia_scale", &p.inertia_scale),
            ("params.motor_scale", &p.motor_scale),
        ] {
            let (lo, hi) = (dist.min_value(), dist.max_value());
            if !(lo >= MIN_SCALE && hi <= MAX_SCALE) {
                return Err(GimbalError::config(
                    field,
                    format!("every value it can take must be in [{MIN_SCALE}, {MAX_SCALE}], but it ranges from {lo} to {hi} (a scale factor; use uniform, truncated_normal or log_uniform within those bounds)"),
                ));
            }
        }
        // CoG and axis offsets are added to the nominal position vectors: every value they can
        // take must keep each entry within MAX_LENGTH (a normal's unbounded support cannot).
        let n = &self.nominal.params;
        let longest = [n.r_Ga_a, n.r_Gm_m, n.r_m_a, n.r_a_b]
            .iter()
            .flatten()
            .fold(0.0_f64, |a, x| a.max(x.abs()));
        for (field, dist) in [
            ("params.cog_offset", &p.cog_offset),
            ("params.axis_offset", &p.axis_offset),
        ] {
            let reach = dist.min_value().abs().max(dist.max_value().abs());
            if !(longest + reach <= MAX_LENGTH) {
                return Err(GimbalError::config(
                    field,
                    format!("its values reach {reach} m, which can move a position entry ({longest} m) beyond {MAX_LENGTH} m; use a bounded distribution (uniform, truncated_normal)"),
                ));
            }
        }
        // The gyro's noise and bias have upper limits (plant/sensors.rs): samples beyond are
        // clamped to them, but a distribution that can only fall outside is refused.
        let (lo, hi) = (s.gyro_noise.min_value(), s.gyro_noise.max_value());
        // (a draw below 0 is clamped at 0, and a distribution below 0 alone is refused above)
        let least_noise = self.nominal.sensors.gyro_noise + lo.max(0.0).min(hi);
        if !(least_noise <= MAX_GYRO_RATE) {
            return Err(GimbalError::config(
                "sensors.gyro_noise",
                format!("every value it can take exceeds {MAX_GYRO_RATE} rad/s (its smallest is {least_noise})"),
            ));
        }
        let (lo, hi) = (s.gyro_bias.min_value(), s.gyro_bias.max_value());
        for (i, b) in self.nominal.sensors.gyro_bias.iter().enumerate() {
            if !(b + lo <= MAX_GYRO_RATE && b + hi >= -MAX_GYRO_RATE) {
                return Err(GimbalError::config(
                    "sensors.gyro_bias",
                    format!(
                        "every value it can take on axis {i} is beyond ±{MAX_GYRO_RATE} rad/s (range {} to {})",
                        b + lo,
                        b + hi
                    ),
                ));
            }
        }
        let d = &self.disturbance;
        if !(d.smoothing_velocity.is_finite() && d.smoothing_velocity > 0.0) {
            return Err(GimbalError::config(
                "disturbance.smoothing_velocity",
                "must be finite and > 0",
            ));
        }
        let b = &self.base_motion;
        if !(b.f_low.is_finite() && b.f_high.is_finite() && b.f_low > 0.0 && b.f_high >= b.f_low) {
            return Err(GimbalError::config("base_motion.f_low", "need 0 < f_low <= f_high"));
        }
        if b.components == 0 || b.components > 10_000 {
            return Err(GimbalError::config("base_motion.components", "must be in 1..=10000"));
        }
        for (env, v) in &self.overrides {
            if !v.is_object() {
                return Err(GimbalError::config(
                    format!("overrides.{env}"),
                    "must be an object of plant keys",
                ));
            }
            // the override must produce a valid plant on the nominal one
            let mut base = self.nominal.to_value();
            crate::config::deep_merge(&mut base, v);
            PlantConfig::from_value(&base).map_err(|e| match e {
                GimbalError::InvalidConfig { field, reason } => {
                    GimbalError::config(format!("overrides.{env}.{field}"), reason)
                }
                e => e,
            })?;
        }
        Ok(())
    }
}
