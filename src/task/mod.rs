//! The reinforcement-learning tasks: one environment's logic (observation, action, reward,
//! termination), configured by a serde [`TaskConfig`]. The Python `gymnasium` classes and the
//! native batch ([`crate::batch`]) both run this code.
//!
//! | task | action (2 values in [-1, 1]) | reward |
//! |---|---|---|
//! | `Compensation` | a torque *added* to the cascaded PID + ideal-inverse torque `u_d`, scaled by `action_scale` (default the drive limit `Kt I_max`: 0.9225, 0.54 N m) | tracking error |
//! | `Tracking` | the drive torque itself (through T2V and the motors), scaled the same way | tracking error |
//! | `Stabilization` | the drive torque, scaled the same way; the base moves | line-of-sight error |
//!
//! Rewards: `tracking = -w_tracking * sum_axes (error in deg)^2` (for Stabilization the error is
//! the angle between the camera's line of sight and its target direction in inertial space, in
//! deg), `action = -w_action * |a|^2`, `smoothness = -w_smoothness * |a - a_prev|^2`; the
//! reward is their sum. An episode is truncated after `episode_steps`, or at once when the
//! simulation diverges (then `tracking` is the penalty `-w_tracking * (45^2 + 20^2)`, the
//! largest error the field of regard allows, and the observation is the last finite one).

pub mod reference_dist;

use serde::{Deserialize, Serialize};

use crate::control::pid::{Pid, PidConfig};
use crate::control::{ControlInput, Controller, Regime};
use crate::error::{GimbalError, Result};
use crate::math::{c_base_from_inertial, rot2, rot3, Vec2, Vec3, U1};
use crate::plant::base_motion::Signal3;
use crate::plant::{Plant, PlantConfig};
use crate::randomize::RandomizationSpec;
use crate::reference::AxisReferences;
use crate::seed::{key, stream, Stream};
pub use reference_dist::ReferenceDistribution;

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
    /// The observation size.
    pub fn obs_dim(self, privileged: bool) -> usize {
        let base = match self {
            Self::Compensation => 16,
            Self::Tracking => 14,
            Self::Stabilization => 14,
        };
        base + if privileged { PRIVILEGED_DIM } else { 0 }
    }
}

/// Entries of the optional privileged observation.
pub const PRIVILEGED_DIM: usize = 8;
/// Observations are clipped to `[-OBS_BOUND, OBS_BOUND]`.
pub const OBS_BOUND: f32 = 10.0;
/// Number of reward terms (`tracking`, `action`, `smoothness`).
pub const N_TERMS: usize = 3;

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
            randomization: RandomizationSpec::preset("paper").expect("preset"),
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

/// What a step reports besides the observation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// The reward.
    pub reward: f64,
    /// `[tracking, action, smoothness]`, summing to `reward`.
    pub terms: [f64; N_TERMS],
    /// The episode hit its length (or diverged).
    pub truncated: bool,
    /// The simulation diverged.
    pub diverged: bool,
    /// True residual `delta_u`, N m.
    pub delta_u_true: Vec2,
    /// Measured residual, N m.
    pub delta_u_measured: Vec2,
    /// The baseline torque `u_d` (Compensation), N m.
    pub u_d: Vec2,
    /// The torque command sent to the plant, N m.
    pub torque: Vec2,
    /// Tracking errors `[az, el]` (rad), or `[LOS error, 0]` for Stabilization.
    pub error: [f64; 2],
    /// True joint state at the end of the step.
    pub state: [f64; 4],
    /// True joint accelerations at the end of the step, rad/s^2.
    pub qdd: Vec2,
    /// Steps taken in this episode.
    pub step: usize,
}

/// One environment.
#[derive(Debug)]
pub struct Env {
    cfg: TaskConfig,
    list_env: u64,
    seed: u64,
    episode: u64,
    plant: Option<Plant>,
    pid: Pid,
    refs: AxisReferences,
    step: usize,
    prev_action: [f64; 2],
    u_d: Vec2,
    los_target: Vec3,
    scale: [f64; 2],
    obs: Vec<f32>,
    info: StepInfo,
    needs_reset: bool,
    /// The last reference evaluation `(t, value)`: a step evaluates the reference at one time
    /// three times (baseline, error, observation).
    ref_cache: (f64, [crate::reference::RefSample; 2]),
}

/// An episode drawn by [`Env::prepare_reset`], ready for [`Env::apply_reset`].
#[derive(Debug)]
pub struct PreparedReset {
    seed: u64,
    episode: u64,
    plant: Plant,
    refs: AxisReferences,
    r0: [crate::reference::RefSample; 2],
    los_target: Vec3,
    pid: Pid,
    u_d: Vec2,
}

/// A fixed-capacity observation buffer (no allocation per step).
#[derive(Debug)]
struct ObsWriter {
    buf: [f64; 32],
    n: usize,
}

impl Default for ObsWriter {
    fn default() -> Self {
        Self { buf: [0.0; 32], n: 0 }
    }
}

impl ObsWriter {
    fn extend_from_slice(&mut self, v: &[f64]) {
        self.buf[self.n..self.n + v.len()].copy_from_slice(v);
        self.n += v.len();
    }
    fn values(&self) -> &[f64] {
        &self.buf[..self.n]
    }
}

fn line_of_sight_in_m(euler321: &Vec3, psi: f64, theta: f64, target_o: &Vec3) -> Vec3 {
    rot2(-theta) * (rot3(-psi) * (c_base_from_inertial(euler321) * target_o))
}

impl Env {
    /// An environment for `cfg` addressing per-env values as env `list_env` (validated). It
    /// must be reset before stepping.
    pub fn new(cfg: TaskConfig, list_env: u64) -> Result<Self> {
        cfg.validate()?;
        let pid = Pid::new(cfg.controller.clone())?;
        let dim = cfg.task.obs_dim(cfg.privileged);
        let scale = cfg.action_scale();
        Ok(Self {
            refs: AxisReferences::paper_set(1),
            cfg,
            list_env,
            seed: 0,
            episode: 0,
            plant: None,
            pid,
            step: 0,
            prev_action: [0.0; 2],
            u_d: Vec2::zeros(),
            los_target: U1,
            scale,
            obs: vec![0.0; dim],
            info: StepInfo::default(),
            needs_reset: true,
            ref_cache: (f64::NAN, [crate::reference::RefSample::default(); 2]),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TaskConfig {
        &self.cfg
    }
    /// The observation size.
    pub fn obs_dim(&self) -> usize {
        self.obs.len()
    }
    /// The latest observation.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }
    /// The latest step's information.
    pub fn info(&self) -> &StepInfo {
        &self.info
    }
    /// The plant of the current episode (after a reset).
    pub fn plant(&self) -> Option<&Plant> {
        self.plant.as_ref()
    }
    /// The references of the current episode.
    pub fn references(&self) -> &AxisReferences {
        &self.refs
    }
    /// `(seed, episode)` of the current episode.
    pub fn episode_key(&self) -> (u64, u64) {
        (self.seed, self.episode)
    }
    /// True once the episode has ended (and before the first reset).
    pub fn needs_reset(&self) -> bool {
        self.needs_reset
    }

    /// Start an episode: with `Some(seed)` the first episode of that seed, otherwise the next
    /// episode of the current seed. The plant, the reference and the initial state are drawn
    /// from `(seed, 0, episode)` (ARCHITECTURE.md §5).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<()> {
        let prepared = self.prepare_reset(seed)?;
        self.apply_reset(prepared);
        Ok(())
    }

    /// Everything [`Env::reset`] draws and computes, without changing the env: a batch prepares
    /// all of its resets first and applies them only when none failed, so that an error leaves
    /// every env as it was.
    pub fn prepare_reset(&self, seed: Option<u64>) -> Result<PreparedReset> {
        let (s, ep) = match seed {
            Some(s) => (s, 0),
            None if self.plant.is_some() => (self.seed, self.episode + 1),
            None => (self.seed, self.episode),
        };
        let mut cfg: PlantConfig = self.cfg.randomization.sample_keyed(s, 0, self.list_env, ep)?;
        let mut task_rng = stream(s, 0, ep, Stream::Task);
        if self.cfg.task == TaskKind::Stabilization && cfg.base_motion.is_static() {
            let b = &self.cfg.stabilization_base;
            cfg.base_motion.rate = Signal3::BandLimited {
                rms: b.rate_rms,
                f_low: b.f_low,
                f_high: b.f_high,
                components: 16,
                seed: rand::RngExt::random::<u64>(&mut task_rng) >> 11,
            };
        }
        let for_limits = cfg.params.field_of_regard;
        let refs = self
            .cfg
            .reference
            .sample(&mut task_rng, self.cfg.duration(), &for_limits);
        let mut plant = Plant::new(cfg, key(s, 0, ep, Stream::Noise))?;
        let r0 = refs.eval(0.0);
        let x0 = match self.cfg.task {
            TaskKind::Stabilization => {
                let u = |r: &mut rand_chacha::ChaCha8Rng| 2.0 * rand::RngExt::random::<f64>(r) - 1.0;
                crate::State {
                    psi: 0.5 * for_limits[0] * u(&mut task_rng),
                    psi_dot: 0.0,
                    theta: 0.5 * for_limits[1] * u(&mut task_rng),
                    theta_dot: 0.0,
                }
            }
            _ => crate::State {
                psi: r0[0].pos,
                psi_dot: r0[0].vel,
                theta: r0[1].pos,
                theta_dot: r0[1].vel,
            },
        };
        let sig = *plant.reset(x0)?;
        // the inertial direction the camera looks along at the start
        let c = rot2(-x0.theta) * rot3(-x0.psi) * c_base_from_inertial(&sig.base.euler321);
        let mut pid = self.pid.clone();
        pid.reset();
        let u_d = if self.cfg.task == TaskKind::Compensation {
            let u = pid.step(&ControlInput {
                t: 0.0,
                reference: r0,
                measured: &sig.measured,
            })?;
            if !(u.x.is_finite() && u.y.is_finite()) {
                return Err(GimbalError::non_finite("the Compensation task's PID output at reset"));
            }
            u
        } else {
            Vec2::zeros()
        };
        Ok(PreparedReset {
            seed: s,
            episode: ep,
            plant,
            refs,
            r0,
            los_target: c.transpose() * U1,
            pid,
            u_d,
        })
    }

    /// Start the episode `p` prepared (cannot fail).
    pub fn apply_reset(&mut self, p: PreparedReset) {
        self.seed = p.seed;
        self.episode = p.episode;
        self.refs = p.refs;
        self.ref_cache = (0.0, p.r0);
        self.los_target = p.los_target;
        self.plant = Some(p.plant);
        self.pid = p.pid;
        self.step = 0;
        self.prev_action = [0.0; 2];
        self.u_d = p.u_d;
        self.info = StepInfo::default();
        self.needs_reset = false;
        self.write_obs();
    }

    fn reference_at(&mut self, t: f64) -> [crate::reference::RefSample; 2] {
        if self.ref_cache.0 != t {
            self.ref_cache = (t, self.refs.eval(t));
        }
        self.ref_cache.1
    }

    fn baseline(&mut self, t: f64) -> Result<Vec2> {
        let plant = self
            .plant
            .as_ref()
            .ok_or_else(|| GimbalError::config("env", "reset before step"))?;
        let m = plant.signals().measured;
        let reference = self.reference_at(t);
        self.pid.step(&ControlInput {
            t,
            reference,
            measured: &m,
        })
    }

    /// One step under `action` (each entry in [-1, 1]; values outside are clipped). Errors only
    /// for a non-finite action or a step before `reset`; a diverging simulation truncates.
    pub fn step(&mut self, action: [f64; 2]) -> Result<()> {
        if !action.iter().all(|a| a.is_finite()) {
            return Err(GimbalError::non_finite("action"));
        }
        if self.plant.is_none() || self.needs_reset {
            return Err(GimbalError::config(
                "env",
                "the episode has ended (or never started): call reset() first",
            ));
        }
        let a = action.map(|v| v.clamp(-1.0, 1.0));
        let add = Vec2::new(a[0] * self.scale[0], a[1] * self.scale[1]);
        let command = match self.cfg.task {
            TaskKind::Compensation => self.u_d + add,
            _ => add,
        };
        let dt = self.cfg.randomization.nominal.options.control_dt;
        let w = self.cfg.reward;
        let step_result = self.plant.as_mut().expect("checked").step(&command).copied();
        self.step += 1;
        let mut info = StepInfo {
            u_d: self.u_d,
            torque: command,
            step: self.step,
            ..StepInfo::default()
        };
        match step_result {
            Ok(sig) => {
                let err = match self.cfg.task {
                    TaskKind::Stabilization => {
                        let l =
                            line_of_sight_in_m(&sig.base.euler321, sig.state.psi, sig.state.theta, &self.los_target);
                        [l.y.hypot(l.z).atan2(l.x), 0.0]
                    }
                    _ => {
                        let r = self.reference_at(sig.t);
                        [r[0].pos - sig.state.psi, r[1].pos - sig.state.theta]
                    }
                };
                info.error = err;
                info.terms[0] = -w.tracking * (err[0].to_degrees().powi(2) + err[1].to_degrees().powi(2));
                info.delta_u_true = sig.delta_u_true;
                info.state = sig.state.to_array();
                info.qdd = sig.qdd;
                info.delta_u_measured = sig.delta_u_measured;
                info.torque = sig.drive.torque;
            }
            Err(_) => {
                info.diverged = true;
                info.terms[0] = -w.tracking * (45f64.powi(2) + 20f64.powi(2));
            }
        }
        info.terms[1] = -w.action * (a[0] * a[0] + a[1] * a[1]);
        info.terms[2] = -w.smoothness * ((a[0] - self.prev_action[0]).powi(2) + (a[1] - self.prev_action[1]).powi(2));
        info.reward = info.terms.iter().sum();
        info.truncated = info.diverged
            || self.step >= self.cfg.episode_steps
            || self.cfg.max_episode_steps.is_some_and(|m| self.step >= m);
        self.prev_action = a;
        if !info.diverged && self.cfg.task == TaskKind::Compensation && !info.truncated {
            // a non-finite PID output (e.g. absurd gains) ends the episode as a divergence, as
            // the plant's own failures do, instead of an error after the plant has advanced
            match self.baseline(self.step as f64 * dt) {
                Ok(u) if u.x.is_finite() && u.y.is_finite() => self.u_d = u,
                _ => {
                    info.diverged = true;
                    info.terms[0] = -w.tracking * (45f64.powi(2) + 20f64.powi(2));
                    info.reward = info.terms.iter().sum();
                    info.truncated = true;
                }
            }
        }
        self.needs_reset = info.truncated;
        if !info.diverged {
            self.write_obs();
        }
        self.info = info;
        Ok(())
    }

    fn write_obs(&mut self) {
        let Some(t) = self.plant.as_ref().map(|p| p.signals().t) else {
            return;
        };
        let r = self.reference_at(t);
        let Some(plant) = self.plant.as_ref() else { return };
        let s = plant.signals();
        let m = &s.measured;
        let mut o = ObsWriter::default();
        match self.cfg.task {
            TaskKind::Stabilization => {
                let l = line_of_sight_in_m(&s.base.euler321, m.angles[0], m.angles[1], &self.los_target);
                o.extend_from_slice(&[10.0 * l.y, 10.0 * l.z]);
                o.extend_from_slice(&[0.1 * m.gyro.x, 0.1 * m.gyro.y, 0.1 * m.gyro.z]);
                o.extend_from_slice(&m.angles);
                o.extend_from_slice(&[0.1 * m.rates[0], 0.1 * m.rates[1]]);
                o.extend_from_slice(&[0.1 * s.base.omega.x, 0.1 * s.base.omega.y, 0.1 * s.base.omega.z]);
            }
            _ => {
                o.extend_from_slice(&[
                    r[0].pos,
                    r[1].pos,
                    0.1 * r[0].vel,
                    0.1 * r[1].vel,
                    1e-3 * r[0].acc,
                    1e-3 * r[1].acc,
                ]);
                o.extend_from_slice(&m.angles);
                o.extend_from_slice(&[0.1 * m.rates[0], 0.1 * m.rates[1]]);
                o.extend_from_slice(&[10.0 * (r[0].pos - m.angles[0]), 10.0 * (r[1].pos - m.angles[1])]);
                if self.cfg.task == TaskKind::Compensation {
                    o.extend_from_slice(&[self.u_d.x / self.scale[0], self.u_d.y / self.scale[1]]);
                }
            }
        }
        o.extend_from_slice(&self.prev_action);
        if self.cfg.privileged {
            let c = plant.config();
            let nominal = &self.cfg.randomization.nominal;
            let dg = |k: usize| 100.0 * (c.params.r_Gm_m[k] - nominal.params.r_Gm_m[k]);
            let coulomb = |f: &crate::plant::disturbance::Friction| match f {
                crate::plant::disturbance::Friction::Static { curve, .. }
                | crate::plant::disturbance::Friction::Lugre { curve, .. } => 10.0 * curve.coulomb,
                crate::plant::disturbance::Friction::None => 0.0,
            };
            o.extend_from_slice(&[
                c.params.m_a / nominal.params.m_a - 1.0,
                c.params.m_m / nominal.params.m_m - 1.0,
                dg(0),
                dg(1),
                dg(2),
                c.disturbance.paper_scale,
                coulomb(&c.disturbance.friction.yaw),
                coulomb(&c.disturbance.friction.pitch),
            ]);
        }
        for (dst, v) in self.obs.iter_mut().zip(o.values()) {
            let f = *v as f32;
            *dst = if f.is_finite() {
                f.clamp(-OBS_BOUND, OBS_BOUND)
            } else {
                0.0
            };
        }
    }
}
