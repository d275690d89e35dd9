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

use std::collections::BTreeMap;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::config::num;
use crate::error::{GimbalError, Result};
use crate::model::inertia::perturb_inertia;
use crate::plant::base_motion::Signal3;
use crate::plant::disturbance::{Cable, Friction, PerAxis, Stribeck};
use crate::plant::PlantConfig;
use crate::seed::{stream, Stream};

/// A distribution of one scalar.
#[derive(Clone, Debug, PartialEq)]
pub enum Dist {
    /// Always `value`.
    Fixed(f64),
    /// Uniform on `[low, high]`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Normal.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (>= 0).
        std: f64,
    },
    /// Normal restricted to `[low, high]`, sampled exactly by the inverse CDF.
    TruncatedNormal {
        /// Mean.
        mean: f64,
        /// Standard deviation (> 0).
        std: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// `exp(uniform(ln low, ln high))`, `0 < low <= high`.
    LogUniform {
        /// Lower bound (> 0).
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Exact per-env values: env `i` takes `values[i % len]`.
    PerEnv(Vec<f64>),
}

impl Default for Dist {
    fn default() -> Self {
        Dist::Fixed(0.0)
    }
}

impl Dist {
    /// The smallest value a sample can take (`-inf` for the normal).
    pub fn min_value(&self) -> f64 {
        match self {
            Dist::Fixed(v) => *v,
            Dist::Uniform { low, .. } | Dist::TruncatedNormal { low, .. } | Dist::LogUniform { low, .. } => *low,
            Dist::Normal { std, mean } if *std == 0.0 => *mean,
            Dist::Normal { .. } => f64::NEG_INFINITY,
            Dist::PerEnv(v) => v.iter().copied().fold(f64::INFINITY, f64::min),
        }
    }

    /// The largest value a sample can take (`inf` for the normal).
    pub fn max_value(&self) -> f64 {
        match self {
            Dist::Fixed(v) => *v,
            Dist::Uniform { high, .. } | Dist::TruncatedNormal { high, .. } | Dist::LogUniform { high, .. } => *high,
            Dist::Normal { .. } => f64::INFINITY,
            Dist::PerEnv(v) => v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

impl Dist {
    /// Parse from JSON, naming `field` in errors.
    pub fn from_value(v: &Value, field: &str) -> Result<Self> {
        let d = match v {
            Value::Number(n) => Dist::Fixed(n.as_f64().unwrap_or(f64::NAN)),
            Value::Array(items) => {
                let mut vals = Vec::with_capacity(items.len());
                for (i, it) in items.iter().enumerate() {
                    vals.push(
                        it.as_f64()
                            .ok_or_else(|| GimbalError::config(format!("{field}[{i}]"), "must be a number"))?,
                    );
                }
                Dist::PerEnv(vals)
            }
            Value::Object(m) => {
                let kind = m.get("dist").and_then(Value::as_str).ok_or_else(|| {
                    GimbalError::config(
                        format!("{field}.dist"),
                        "missing; one of fixed, uniform, normal, truncated_normal, log_uniform",
                    )
                })?;
                let allowed: &[&str] = match kind {
                    "fixed" => &["dist", "value"],
                    "uniform" | "log_uniform" => &["dist", "low", "high"],
                    "normal" => &["dist", "mean", "std"],
                    "truncated_normal" => &["dist", "mean", "std", "low", "high"],
                    other => {
                        return Err(GimbalError::config(
                            format!("{field}.dist"),
                            format!("unknown distribution {other:?}; expected fixed, uniform, normal, truncated_normal or log_uniform"),
                        ))
                    }
                };
                if let Some(k) = m.keys().find(|k| !allowed.contains(&k.as_str())) {
                    return Err(GimbalError::config(
                        format!("{field}.{k}"),
                        format!("unknown key for a {kind} distribution"),
                    ));
                }
                match kind {
                    "fixed" => Dist::Fixed(num(m, "value", field)?),
                    "uniform" => Dist::Uniform {
                        low: num(m, "low", field)?,
                        high: num(m, "high", field)?,
                    },
                    "log_uniform" => Dist::LogUniform {
                        low: num(m, "low", field)?,
                        high: num(m, "high", field)?,
                    },
                    "normal" => Dist::Normal {
                        mean: num(m, "mean", field)?,
                        std: num(m, "std", field)?,
                    },
                    _ => Dist::TruncatedNormal {
                        mean: num(m, "mean", field)?,
                        std: num(m, "std", field)?,
                        low: num(m, "low", field)?,
                        high: num(m, "high", field)?,
                    },
                }
            }
            _ => {
                return Err(GimbalError::config(
                    field,
                    "must be a number, a list of per-env values or a {\"dist\": ...} object",
                ))
            }
        };
        d.validate(field)?;
        Ok(d)
    }

    /// The JSON form.
    pub fn to_value(&self) -> Value {
        use serde_json::json;
        match self {
            Dist::Fixed(v) => json!(v),
            Dist::Uniform { low, high } => json!({"dist": "uniform", "low": low, "high": high}),
            Dist::Normal { mean, std } => json!({"dist": "normal", "mean": mean, "std": std}),
            Dist::TruncatedNormal { mean, std, low, high } => {
                json!({"dist": "truncated_normal", "mean": mean, "std": std, "low": low, "high": high})
            }
            Dist::LogUniform { low, high } => json!({"dist": "log_uniform", "low": low, "high": high}),
            Dist::PerEnv(v) => json!(v),
        }
    }

    /// Check the parameters.
    pub fn validate(&self, field: &str) -> Result<()> {
        let fin = |v: f64, k: &str| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(GimbalError::config(format!("{field}.{k}"), "must be finite"))
            }
        };
        match self {
            Dist::Fixed(v) => fin(*v, "value"),
            Dist::Uniform { low, high } => {
                fin(*low, "low")?;
                fin(*high, "high")?;
                if low > high {
                    return Err(GimbalError::config(
                        format!("{field}.low"),
                        format!("low ({low}) > high ({high})"),
                    ));
                }
                Ok(())
            }
            Dist::LogUniform { low, high } => {
                fin(*low, "low")?;
                fin(*high, "high")?;
                if *low <= 0.0 {
                    return Err(GimbalError::config(format!("{field}.low"), "log_uniform needs low > 0"));
                }
                if low > high {
                    return Err(GimbalError::config(
                        format!("{field}.low"),
                        format!("low ({low}) > high ({high})"),
                    ));
                }
                Ok(())
            }
            Dist::Normal { mean, std } => {
                fin(*mean, "mean")?;
                fin(*std, "std")?;
                if *std < 0.0 {
                    return Err(GimbalError::config(
                        format!("{field}.std"),
                        format!("must be >= 0, got {std}"),
                    ));
                }
                Ok(())
            }
            Dist::TruncatedNormal { mean, std, low, high } => {
                for (v, k) in [(mean, "mean"), (std, "std"), (low, "low"), (high, "high")] {
                    fin(*v, k)?;
                }
                if *std <= 0.0 {
                    return Err(GimbalError::config(
                        format!("{field}.std"),
                        format!("must be > 0, got {std}"),
                    ));
                }
                if low >= high {
                    return Err(GimbalError::config(
                        format!("{field}.low"),
                        format!("low ({low}) >= high ({high})"),
                    ));
                }
                // the normal CDF underflows about 37 std out; keep well inside
                if (*low - mean) / std > 30.0 || (mean - *high) / std > 30.0 {
                    return Err(GimbalError::config(
                        format!("{field}.mean"),
                        "the interval [low, high] lies more than 30 std from the mean",
                    ));
                }
                Ok(())
            }
            Dist::PerEnv(v) => {
                if v.is_empty() {
                    return Err(GimbalError::config(field, "a per-env list needs at least one value"));
                }
                if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                    return Err(GimbalError::config(format!("{field}[{i}]"), "must be finite"));
                }
                Ok(())
            }
        }
    }

    /// Draw one value for env `env_index`.
    pub fn sample(&self, rng: &mut ChaCha8Rng, env_index: u64) -> f64 {
        match self {
            Dist::Fixed(v) => *v,
            Dist::Uniform { low, high } => low + (high - low) * rng.random::<f64>(),
            Dist::LogUniform { low, high } => (low.ln() + (high.ln() - low.ln()) * rng.random::<f64>()).exp(),
            Dist::Normal { mean, std } => {
                let n: f64 = rng.sample(StandardNormal);
                mean + std * n
            }
            Dist::TruncatedNormal { mean, std, low, high } => {
                let u: f64 = rng.random();
                (mean + std * truncated_standard_normal((low - mean) / std, (high - mean) / std, u)).clamp(*low, *high)
            }
            Dist::PerEnv(v) => v[(env_index % v.len() as u64) as usize],
        }
    }

    /// True when it never varies.
    pub fn is_fixed_at(&self, x: f64) -> bool {
        matches!(self, Dist::Fixed(v) if *v == x)
    }
}

/// The standard normal CDF `Phi(x) = erfc(-x / sqrt 2) / 2`, accurate in the lower tail.
fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x * std::f64::consts::FRAC_1_SQRT_2)
}

/// The inverse of [`normal_cdf`] for `p` in (0, 1): Acklam's rational approximation (relative
/// error 1.2e-9) refined by one Halley step on `normal_cdf`, which brings it to round-off.
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let x = if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    // Halley: e = Phi(x) - p, u = e sqrt(2 pi) exp(x^2 / 2)
    let e = normal_cdf(x) - p;
    let u = e * (std::f64::consts::TAU).sqrt() * (0.5 * x * x).exp();
    x - u / (1.0 + 0.5 * x * u)
}

/// A standard normal restricted to `[a, b]` (`a < b`), by the inverse CDF at `u` in [0, 1):
/// `Phi^-1(Phi(a) + u (Phi(b) - Phi(a)))`. An interval in the upper tail is mirrored into the
/// lower one, where `Phi` keeps its relative precision; an interval too narrow for the CDF to
/// resolve is sampled uniformly (the density is flat across it).
fn truncated_standard_normal(a: f64, b: f64, u: f64) -> f64 {
    if a > 0.0 {
        return -truncated_standard_normal(-b, -a, 1.0 - u);
    }
    let (pa, pb) = (normal_cdf(a), normal_cdf(b));
    let p = pa + u * (pb - pa);
    let x = if pb > pa && p > 0.0 && p < 1.0 {
        normal_quantile(p)
    } else {
        a + u * (b - a)
    };
    x.clamp(a, b)
}

impl Serialize for Dist {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        self.to_value().serialize(s)
    }
}

impl<'de> Deserialize<'de> for Dist {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v = Value::deserialize(d)?;
        Dist::from_value(&v, "").map_err(|e| match e {
            GimbalError::InvalidConfig { field, reason } => serde::de::Error::custom(if field.is_empty() {
                reason
            } else {
                // from_json_named turns this marker into the field's full path
                format!(
                    "{}{}: {reason}",
                    crate::config::SUBFIELD_MARKER,
                    field.trim_start_matches('.')
                )
            }),
            e => serde::de::Error::custom(e.to_string()),
        })
    }
}

fn fixed(v: f64) -> Dist {
    Dist::Fixed(v)
}
fn uniform(low: f64, high: f64) -> Dist {
    Dist::Uniform { low, high }
}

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

/// The names of the presets.
pub const PRESETS: [&str; 3] = ["none", "paper", "wide"];

impl RandomizationSpec {
    /// A preset: `none` (the nominal plant, no disturbances), `paper` (the nominal plant with
    /// Eqns 18–19, as in the paper's simulations) or `wide` (see the module docs).
    pub fn preset(name: &str) -> Result<Self> {
        let mut s = Self::default();
        match name {
            "none" => {}
            "paper" => s.disturbance.paper_scale = fixed(1.0),
            "wide" => {
                s.params = ParamsSpec {
                    mass_scale: uniform(0.9, 1.1),
                    cog_offset: uniform(-3e-3, 3e-3),
                    axis_offset: uniform(-2e-3, 2e-3),
                    inertia_scale: uniform(0.8, 1.2),
                    inertia_tilt: uniform(-0.1, 0.1),
                    motor_scale: uniform(0.9, 1.1),
                };
                s.disturbance = DisturbanceSpec {
                    paper_scale: uniform(0.0, 2.0),
                    friction: FrictionKind::Static,
                    viscous: uniform(0.0, 0.01),
                    coulomb: uniform(0.0, 0.02),
                    stiction_ratio: uniform(1.0, 1.5),
                    stribeck_velocity: Dist::LogUniform { low: 0.01, high: 0.1 },
                    cable: true,
                    cable_stiffness: uniform(0.0, 0.05),
                    cable_neutral: uniform(-0.1, 0.1),
                    cable_hysteresis: uniform(0.0, 0.005),
                    cable_transition: fixed(0.02),
                    ..DisturbanceSpec::default()
                };
                s.base_motion = BaseSpec {
                    kind: BaseKind::BandLimited,
                    rate_rms: uniform(0.0, 0.2),
                    acc_rms: uniform(0.0, 1.0),
                    f_low: 0.1,
                    f_high: 2.0,
                    components: 16,
                    tilt: uniform(-0.2, 0.2),
                };
                s.sensors = SensorSpec {
                    gyro_noise: uniform(0.0, 1e-3),
                    gyro_bias: Dist::Normal { mean: 0.0, std: 5e-4 },
                };
            }
            other => {
                return Err(GimbalError::config(
                    "randomization",
                    format!("unknown preset {other:?}; expected one of none, paper, wide"),
                ))
            }
        }
        Ok(s)
    }

    /// Parse JSON (unknown keys, malformed JSON and invalid distributions name the field).
    pub fn from_json(s: &str) -> Result<Self> {
        let v = crate::config::parse_json(s)?;
        let mut template = serde_json::to_value(Self::default()).expect("serializes");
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
        serde_json::to_string(self).expect("spec serializes")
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
        // distribution can give must be > 0, or a later episode's plant would be invalid (the
        // disturbance and sensor magnitudes above are clamped at their bounds instead).
        for (field, dist) in [
            ("params.mass_scale", &p.mass_scale),
            ("params.inertia_scale", &p.inertia_scale),
            ("params.motor_scale", &p.motor_scale),
        ] {
            let m = dist.min_value();
            if !(m > 0.0) {
                return Err(GimbalError::config(
                    field,
                    format!("every value it can take must be > 0, but its smallest is {m} (a scale factor; use uniform, truncated_normal or log_uniform with a positive low)"),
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

    /// Sample the plant of `(seed, env_index, episode)`.
    pub fn sample(&self, seed: u64, env_index: u64, episode: u64) -> Result<PlantConfig> {
        self.sample_keyed(seed, env_index, env_index, episode)
    }

    /// Sample with the random streams keyed by `(seed, stream_env, episode)` and the exact
    /// per-env values (lists, overrides) taken for `list_env`. The vector environments key the
    /// streams by `(seed + i, 0, episode)`, so that sub-env `i` equals a single env seeded
    /// `seed + i` (ARCHITECTURE.md §5), while per-env lists still address env `i`.
    pub fn sample_keyed(&self, seed: u64, stream_env: u64, list_env: u64, episode: u64) -> Result<PlantConfig> {
        let mut cfg = self.nominal.clone();
        let e = list_env;
        let env_index = list_env;
        // parameters
        {
            let mut r = stream(seed, stream_env, episode, Stream::Params);
            let ps = &self.params;
            let p = &mut cfg.params;
            p.m_a *= ps.mass_scale.sample(&mut r, e);
            p.m_m *= ps.mass_scale.sample(&mut r, e);
            for v in [&mut p.r_Ga_a, &mut p.r_Gm_m] {
                for c in v.iter_mut() {
                    *c += ps.cog_offset.sample(&mut r, e);
                }
            }
            for c in p.r_m_a.iter_mut() {
                *c += ps.axis_offset.sample(&mut r, e);
            }
            for j in [&mut p.J_a, &mut p.J_m] {
                let scales = [0, 1, 2].map(|_| ps.inertia_scale.sample(&mut r, e));
                let tilt = [0, 1, 2].map(|_| ps.inertia_tilt.sample(&mut r, e));
                if scales != [1.0; 3] || tilt != [0.0; 3] {
                    *j = perturb_inertia(j, scales, tilt);
                }
            }
            for m in [&mut p.motor_yaw, &mut p.motor_pitch] {
                let k = ps.motor_scale.sample(&mut r, e);
                m.kt *= k;
                m.kb *= k;
                m.r *= ps.motor_scale.sample(&mut r, e);
                m.l *= ps.motor_scale.sample(&mut r, e);
                m.b *= ps.motor_scale.sample(&mut r, e);
            }
        }
        // disturbances
        {
            let mut r = stream(seed, stream_env, episode, Stream::Disturbance);
            let ds = &self.disturbance;
            let d = &mut cfg.disturbance;
            d.paper_scale = ds.paper_scale.sample(&mut r, e)
                + if ds.paper_scale.is_fixed_at(0.0) {
                    d.paper_scale
                } else {
                    0.0
                };
            let mut axes = Vec::new();
            for _ in 0..2 {
                let coulomb = ds.coulomb.sample(&mut r, e).max(0.0);
                let curve = Stribeck {
                    viscous: ds.viscous.sample(&mut r, e).max(0.0),
                    coulomb,
                    stiction: coulomb * ds.stiction_ratio.sample(&mut r, e).max(1.0),
                    stribeck_velocity: ds.stribeck_velocity.sample(&mut r, e).max(1e-6),
                };
                let sigma0 = ds.sigma0.sample(&mut r, e).max(1e-6);
                let sigma1 = ds.sigma1.sample(&mut r, e).max(0.0);
                let f = match ds.friction {
                    FrictionKind::None => None,
                    FrictionKind::Static => Some(Friction::Static {
                        curve,
                        smoothing_velocity: ds.smoothing_velocity,
                    }),
                    FrictionKind::Lugre if curve.coulomb > 0.0 => Some(Friction::Lugre { curve, sigma0, sigma1 }),
                    FrictionKind::Lugre => Some(Friction::Static {
                        curve,
                        smoothing_velocity: ds.smoothing_velocity,
                    }),
                };
                let cable = Cable {
                    stiffness: ds.cable_stiffness.sample(&mut r, e).max(0.0),
                    neutral: ds.cable_neutral.sample(&mut r, e),
                    hysteresis: ds.cable_hysteresis.sample(&mut r, e).max(0.0),
                    transition: ds.cable_transition.sample(&mut r, e).max(1e-6),
                };
                axes.push((f, cable));
            }
            if ds.friction != FrictionKind::None {
                d.friction = PerAxis {
                    yaw: axes[0].0.unwrap_or_default(),
                    pitch: axes[1].0.unwrap_or_default(),
                };
            }
            if ds.cable {
                d.cable = PerAxis {
                    yaw: Some(axes[0].1),
                    pitch: Some(axes[1].1),
                };
            }
        }
        // base motion
        {
            let mut r = stream(seed, stream_env, episode, Stream::Base);
            let bs = &self.base_motion;
            let tilt = [bs.tilt.sample(&mut r, e), bs.tilt.sample(&mut r, e)];
            let rate_rms = [0, 1, 2].map(|_| bs.rate_rms.sample(&mut r, e).abs());
            let acc_rms = [0, 1, 2].map(|_| bs.acc_rms.sample(&mut r, e).abs());
            let seeds = [r.random::<u64>() >> 11, r.random::<u64>() >> 11]; // below 2^53: exact in JSON and in int64
            if bs.kind == BaseKind::BandLimited {
                let b = &mut cfg.base_motion;
                b.euler321 = [b.euler321[0], b.euler321[1] + tilt[0], b.euler321[2] + tilt[1]];
                b.rate = Signal3::BandLimited {
                    rms: rate_rms,
                    f_low: bs.f_low,
                    f_high: bs.f_high,
                    components: bs.components,
                    seed: seeds[0],
                };
                b.acc = Signal3::BandLimited {
                    rms: acc_rms,
                    f_low: bs.f_low,
                    f_high: bs.f_high,
                    components: bs.components,
                    seed: seeds[1],
                };
            }
        }
        // sensors
        {
            let mut r = stream(seed, stream_env, episode, Stream::Sensors);
            let ss = &self.sensors;
            let s = &mut cfg.sensors;
            s.gyro_noise += ss.gyro_noise.sample(&mut r, e).abs();
            for b in s.gyro_bias.iter_mut() {
                *b += ss.gyro_bias.sample(&mut r, e);
            }
        }
        if let Some(o) = self.overrides.get(&env_index) {
            let mut v = cfg.to_value();
            crate::config::deep_merge(&mut v, o);
            cfg = PlantConfig::from_value(&v)?;
        } else {
            cfg.validate()?;
        }
        Ok(cfg)
    }
}

#[cfg(test)]
mod truncated_normal_tests {
    use super::*;

    /// The quantile inverts the CDF to round-off: to 1e-12 in the lower tail (where the sampler
    /// works), and above the median to the resolution of `p` itself near 1 (`eps / phi(x)`).
    #[test]
    fn normal_quantile_inverts_the_cdf() {
        for k in -370..=80 {
            let x = k as f64 * 0.1;
            let back = normal_quantile(normal_cdf(x));
            let phi = (-0.5 * x * x).exp() / std::f64::consts::TAU.sqrt();
            let tol = 1e-12 * x.abs().max(1.0) + if x > 0.0 { 4.0 * f64::EPSILON / phi } else { 0.0 };
            assert!((back - x).abs() < tol, "x {x}: quantile(cdf(x)) = {back}");
        }
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-16 && (normal_cdf(-1.0) - 0.15865525393145707).abs() < 1e-16);
    }

    /// Regression (rejection sampling took ~0.1 s a sample on a narrow interval far from the
    /// mean, then returned the bound): the inverse CDF samples any interval at once, inside it,
    /// and spread over it.
    #[test]
    fn truncated_normal_on_narrow_far_intervals_is_exact_and_fast() {
        let d = Dist::TruncatedNormal {
            mean: 0.0,
            std: 1.0,
            low: 7.99,
            high: 7.9900001,
        };
        d.validate("x").unwrap();
        let mut rng = stream(1, 0, 0, Stream::Params);
        let v: Vec<f64> = (0..1000).map(|_| d.sample(&mut rng, 0)).collect();
        assert!(v.iter().all(|x| (7.99..=7.9900001).contains(x)));
        let (lo, hi) = v.iter().fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
        assert!(hi - lo > 0.8e-7, "samples spread over the interval: {lo}..{hi}");
        // in the far tail the density falls by exp(-8 * 1e-7) across it: nearly uniform
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        assert!((mean - 7.99000005).abs() < 5e-9, "{mean}");
    }

    /// The sample mean matches the truncated normal's analytic mean
    /// `mu + sigma (phi(a) - phi(b)) / (Phi(b) - Phi(a))`.
    #[test]
    fn truncated_normal_mean_matches_the_analytic_one() {
        let phi = |x: f64| (-0.5 * x * x).exp() / std::f64::consts::TAU.sqrt();
        for (mean, std, low, high) in [(0.0, 1.0, -1.0, 2.0), (1.0, 0.5, 1.2, 3.0), (0.0, 2.0, -9.0, -5.0)] {
            let d = Dist::TruncatedNormal { mean, std, low, high };
            let (a, b) = ((low - mean) / std, (high - mean) / std);
            let z = normal_cdf(b) - normal_cdf(a);
            let expected = mean + std * (phi(a) - phi(b)) / z;
            let mut rng = stream(7, 0, 0, Stream::Params);
            let n = 40_000;
            let got = (0..n).map(|_| d.sample(&mut rng, 0)).sum::<f64>() / n as f64;
            // the standard error of the mean is below std / sqrt(n) = 0.01 std
            assert!(
                (got - expected).abs() < 0.03 * std,
                "{mean} {std} [{low}, {high}]: mean {got} vs {expected}"
            );
        }
    }
}
