//! A task's configuration: which task, its episodes, plants, references, reward weights,
//! observation options and the Compensation task's inner PID, parsed from JSON and validated.

use serde::{Deserialize, Serialize};

use super::reference_dist::ReferenceDistribution;
use crate::control::pid::PidConfig;
use crate::control::Regime;
use crate::error::{GimbalError, Result};
use crate::randomize::RandomizationSpec;

/// Which task.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// Learn the torque that cancels the disturbance, on top of PID + ideal inverse dynamics.
    #[default]
    Compensation,
    /// Track the reference with the drive torque alone.
    Tracking,
    /// Hold the line of sight still in inertial space while the base moves.
    Stabilization,
}

impl TaskKind {
    /// Every task.
    pub const ALL: [TaskKind; 3] = [TaskKind::Compensation, TaskKind::Tracking, TaskKind::Stabilization];

    /// `"compensation"`, `"tracking"` or `"stabilization"` (the serde name).
    pub fn name(self) -> &'static str {
        match self {
            Self::Compensation => "compensation",
            Self::Tracking => "tracking",
            Self::Stabilization => "stabilization",
        }
    }
}

/// Reward weights.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    /// Per deg^2 of error.
    pub tracking: f64,
    /// Per unit of |a|^2.
    pub action: f64,
    /// Per unit of |a - a_prev|^2.
    pub smoothness: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self {
            tracking: 1.0,
            action: 0.01,
            smoothness: 0.01,
        }
    }
}

/// Base motion that the Stabilization task imposes when the sampled plant's base is static:
/// band-limited body rates with RMS `rate_rms` per axis over `[f_low, f_high]` Hz.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StabilizationBase {
    /// RMS body rates, rad/s.
    pub rate_rms: [f64; 3],
    /// Band, Hz.
    pub f_low: f64,
    /// Band, Hz.
    pub f_high: f64,
}

impl Default for StabilizationBase {
    fn default() -> Self {
        Self {
            rate_rms: [0.2, 0.2, 0.2],
            f_low: 0.2,
            f_high: 2.0,
        }
    }
}

/// The [`TaskConfig`] fields an environment takes as keyword arguments: all but `task` (the env
/// id says it) and `randomization` (which also takes a preset name or a spec object). The
/// Python envs and the server both accept exactly these.
pub const TASK_KEYS: [&str; 9] = [
    "episode_steps",
    "max_episode_steps",
    "reference",
    "reward",
    "privileged",
    "action_scale",
    "regime",
    "controller",
    "stabilization_base",
];

/// A task's configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    /// Which task.
    pub task: TaskKind,
    /// Steps per episode (each one control period of the plant, 1 ms by default).
    pub episode_steps: usize,
    /// A time limit, steps: truncate the episode after this many steps without changing how it
    /// is drawn (the references still span `episode_steps`) — gymnasium's `TimeLimit` /
    /// `max_episode_steps`, which `gymnasium.make_vec` passes to the native vector env.
    pub max_episode_steps: Option<usize>,
    /// The plants: a preset name or a spec object.
    #[serde(with = "spec_or_preset")]
    pub randomization: RandomizationSpec,
    /// The references.
    pub reference: ReferenceDistribution,
    /// Reward weights.
    pub reward: RewardWeights,
    /// Append privileged plant parameters to the observation.
    pub privileged: bool,
    /// Torque per unit action `[yaw, pitch]`, N m (default: the drive limit of the nominal plant).
    pub action_scale: Option<[f64; 2]>,
    /// The controller regime ([`crate::control::regime`]): the preset the Compensation task's
    /// inner PID starts from (`controller` is merged over it).
    pub regime: Regime,
    /// The Compensation task's inner PID.
    pub controller: PidConfig,
    /// The Stabilization task's base motion.
    pub stabilization_base: StabilizationBase,
}

pub(crate) mod spec_or_preset {
    use super::*;
    pub fn serialize<S: serde::Serializer>(s: &RandomizationSpec, ser: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize(ser)
    }
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<RandomizationSpec, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        let r = match &v {
            serde_json::Value::String(name) => RandomizationSpec::preset(name),
            _ => RandomizationSpec::from_json(&v.to_string()),
        };
        r.map_err(|e| serde::de::Error::custom(e.to_string()))
    }
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            task: TaskKind::Compensation,
            episode_steps: 2000,
            max_episode_steps: None,
            randomization: RandomizationSpec::paper(),
            reference: ReferenceDistribution::default(),
            reward: RewardWeights::default(),
            privileged: false,
            action_scale: None,
            regime: Regime::Tuned,
            controller: PidConfig::default(),
            stabilization_base: StabilizationBase::default(),
        }
    }
}

impl TaskConfig {
    /// The default configuration of `task`.
    pub fn for_task(task: TaskKind) -> Self {
        Self {
            task,
            ..Self::default()
        }
    }

    /// Parse JSON (missing keys take the defaults). A partial `controller` is merged over the
    /// PID preset of `regime` (default `tuned`).
    pub fn from_json(s: &str) -> Result<Self> {
        let mut text = std::borrow::Cow::Borrowed(s);
        if let Ok(mut v @ serde_json::Value::Object(_)) = serde_json::from_str::<serde_json::Value>(s) {
            // an unparsable regime is left to the typed parse below, which names it
            let regime = v
                .get("regime")
                .and_then(|r| r.as_str())
                .map_or(Ok(Regime::Tuned), Regime::parse);
            if let Ok(regime) = regime {
                let mut pid = crate::control::regime::preset_value("pid", regime)?;
                if let Some(user) = v.get("controller") {
                    crate::config::deep_merge(&mut pid, user);
                }
                v["controller"] = pid;
                text = std::borrow::Cow::Owned(v.to_string());
            }
        }
        let c: Self = crate::config::from_json_named(&text)?;
        c.validate()?;
        Ok(c)
    }

    /// Validate, naming the field.
    pub fn validate(&self) -> Result<()> {
        if self.episode_steps == 0 {
            return Err(GimbalError::config("episode_steps", "must be >= 1"));
        }
        if self.max_episode_steps == Some(0) {
            return Err(GimbalError::config(
                "max_episode_steps",
                "must be >= 1 (or absent for no limit)",
            ));
        }
        self.randomization.validate()?;
        self.reference
            .validate(&self.randomization.nominal.params.field_of_regard)?;
        for (k, v) in [
            ("tracking", self.reward.tracking),
            ("action", self.reward.action),
            ("smoothness", self.reward.smoothness),
        ] {
            if !(v.is_finite() && (0.0..=1e12).contains(&v)) {
                return Err(GimbalError::config(format!("reward.{k}"), "must be in [0, 1e12]"));
            }
        }
        if let Some(s) = self.action_scale {
            crate::control::check_limits("action_scale", &s)?;
        }
        self.controller.validate()?;
        let b = &self.stabilization_base;
        if !(b.rate_rms.iter().all(|r| r.is_finite() && *r >= 0.0)
            && b.f_low > 0.0
            && b.f_high >= b.f_low
            && b.f_high.is_finite())
        {
            return Err(GimbalError::config(
                "stabilization_base",
                "rate_rms >= 0 and 0 < f_low <= f_high",
            ));
        }
        Ok(())
    }

    /// Torque per unit action, N m.
    pub fn action_scale(&self) -> [f64; 2] {
        self.action_scale.unwrap_or_else(|| {
            let p = &self.randomization.nominal;
            [
                p.params.motor_yaw.kt * p.actuator.current_limit[0],
                p.params.motor_pitch.kt * p.actuator.current_limit[1],
            ]
        })
    }

    /// Episode duration, s.
    pub fn duration(&self) -> f64 {
        self.episode_steps as f64 * self.randomization.nominal.options.control_dt
    }
}

#[cfg(test)]
mod task_keys_tests {
    use super::{TaskConfig, TASK_KEYS};

    #[test]
    fn task_keys_are_the_config_fields_but_task_and_randomization() {
        let v = crate::config::to_value(&TaskConfig::default());
        let mut fields: Vec<&str> = v
            .as_object()
            .into_iter()
            .flat_map(|m| m.keys().map(String::as_str))
            .collect();
        fields.retain(|k| *k != "task" && *k != "randomization");
        let mut keys = TASK_KEYS.to_vec();
        fields.sort_unstable();
        keys.sort_unstable();
        assert_eq!(fields, keys);
    }
}
