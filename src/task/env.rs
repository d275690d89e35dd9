//! One environment's episode logic: reset (drawn in [`Env::prepare_reset`], applied by
//! [`Env::apply_reset`], so that a batch can prepare all of its resets before changing any env),
//! step (action, plant, reward, truncation) and what a step reports ([`StepInfo`]).

use super::config::{TaskConfig, TaskKind};
use super::episode::{EpisodeAccumulator, EpisodeStats};
use super::observation::{self, line_of_sight_in_m, ObsInputs};
use super::reward;
use super::step_info::StepInfo;
use crate::control::pid::Pid;
use crate::control::{ControlInput, Controller};
use crate::error::{GimbalError, Result};
use crate::math::{c_base_from_inertial, rot2, rot3, Vec2, Vec3, U1};
use crate::plant::base_motion::Signal3;
use crate::plant::{Plant, PlantConfig};
use crate::reference::AxisReferences;
use crate::seed::{key, stream, Stream};
use std::sync::Arc;

/// What [`Env::step`] takes from the plant's [`crate::plant::Signals`].
struct StepSignals {
    t: f64,
    state: crate::State,
    qdd: Vec2,
    torque: Vec2,
    saturated: [bool; 2],
    euler321: Vec3,
    delta_u_true: Vec2,
    delta_u_measured: Vec2,
}

/// One environment.
#[derive(Debug)]
pub struct Env {
    /// Shared by the envs of a batch: one copy in the caches instead of one per env.
    cfg: Arc<TaskConfig>,
    list_env: u64,
    seed: u64,
    episode: u64,
    plant: Option<Plant>,
    pid: Pid,
    refs: AxisReferences,
    /// The references' multisine terms, prepared once per episode.
    ref_terms: [Vec<crate::reference::SinusoidTerm>; 2],
    step: usize,
    prev_action: [f64; 2],
    u_d: Vec2,
    los_target: Vec3,
    scale: [f64; 2],
    obs: Vec<f32>,
    info: StepInfo,
    /// The running sums of the current episode's statistics.
    statistics: EpisodeAccumulator,
    needs_reset: bool,
    /// Unit tests only: the episodes from this one on cannot be drawn (a stand-in for a reset
    /// that fails, which a validated configuration does not produce).
    #[cfg(test)]
    pub(crate) fail_from_episode: Option<u64>,
    /// The PID's inverse model is the plant residual's (the usual case): the PID then reuses the
    /// reduced form the plant evaluated at the measured state.
    shared_inverse: bool,
    /// The last two reference evaluations `(t, value)`, the most recent first. A step evaluates
    /// the reference three times: the error and the observation at the plant's clock, the next
    /// baseline at `step * control_dt` (as the closed loop does). With one physics substep per
    /// control period the two times are the same number (the plant counts its clock); with
    /// several they can differ in their last bits.
    ref_cache: [(f64, [crate::reference::RefSample; 2]); 2],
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
    shared_inverse: bool,
}

impl Env {
    /// An environment for `cfg` addressing per-env values as env `list_env` (validated). It
    /// must be reset before stepping.
    pub fn new(cfg: TaskConfig, list_env: u64) -> Result<Self> {
        cfg.validate()?;
        Self::shared(Arc::new(cfg), list_env)
    }

    /// [`Env::new`] with a configuration that has passed [`TaskConfig::validate`], shared with
    /// other envs (a batch validates it once and shares it).
    pub(crate) fn shared(cfg: Arc<TaskConfig>, list_env: u64) -> Result<Self> {
        let pid = Pid::new(cfg.controller.clone())?;
        let dim = cfg.task.obs_dim(cfg.privileged);
        let scale = cfg.action_scale();
        Ok(Self {
            refs: AxisReferences::paper_set(1),
            ref_terms: [Vec::new(), Vec::new()],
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
            statistics: EpisodeAccumulator::start(),
            needs_reset: true,
            #[cfg(test)]
            fail_from_episode: None,
            shared_inverse: false,
            ref_cache: [(f64::NAN, [crate::reference::RefSample::default(); 2]); 2],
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
    /// The statistics of the current episode's steps so far (of the episode that ended, until
    /// the next reset).
    pub fn episode_stats(&self) -> EpisodeStats {
        self.statistics.stats()
    }
    /// The plant parameters of the current episode ([`crate::randomize::plant_params`]) into
    /// `out` (NaN before the first reset).
    pub fn plant_params(&self, out: &mut [f64]) {
        match &self.plant {
            Some(p) => crate::randomize::plant_params::read(p.config(), out),
            None => out.fill(f64::NAN),
        }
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

    /// Hint the caches to fetch this env, inline and behind its pointers, ahead of its step: a
    /// batch calls it for the next env while it steps this one (crate::prefetch).
    #[inline(always)]
    pub(crate) fn prefetch(&self) {
        crate::prefetch::prefetch(self);
        crate::prefetch::prefetch(self.obs.as_slice());
        for terms in &self.ref_terms {
            crate::prefetch::prefetch(terms.as_slice());
        }
        if let Some(p) = &self.plant {
            p.prefetch_heap();
        }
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
        self.prepare_reset_with(seed, None)
    }

    /// [`Env::prepare_reset`] with plant parameters set over the sampled plant (`plant_params`:
    /// one value per [`crate::randomize::PLANT_PARAMS`], NaN keeping the sampled one; validated,
    /// an error naming this env by its index).
    pub fn prepare_reset_with(&self, seed: Option<u64>, plant_params: Option<&[f64]>) -> Result<PreparedReset> {
        let (s, ep) = match seed {
            Some(s) => (s, 0),
            None if self.plant.is_some() => (self.seed, self.episode + 1),
            None => (self.seed, self.episode),
        };
        #[cfg(test)]
        if self.fail_from_episode.is_some_and(|f| ep >= f) {
            return Err(GimbalError::config(
                "reset",
                format!("episode {ep} cannot be drawn (test)"),
            ));
        }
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
        if let Some(values) = plant_params {
            crate::randomize::plant_params::apply(&mut cfg, values, &self.cfg.randomization.nominal, self.list_env)?;
        }
        let for_limits = cfg.params.field_of_regard;
        let refs = self
            .cfg
            .reference
            .sample(&mut task_rng, self.cfg.duration(), &for_limits);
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
        // (sample_keyed validated the sample; the stabilization base rate is checked by its
        // compile() inside the plant's construction)
        let plant = Plant::from_validated_at(cfg, key(s, 0, ep, Stream::Noise), x0)?;
        let sig = *plant.signals();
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
        let shared_inverse = plant.inverse_model() == pid.inverse_model();
        Ok(PreparedReset {
            shared_inverse,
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
        self.ref_terms = p.refs.terms();
        self.refs = p.refs;
        self.ref_cache = [(0.0, p.r0), (f64::NAN, p.r0)];
        self.los_target = p.los_target;
        self.plant = Some(p.plant);
        self.pid = p.pid;
        self.step = 0;
        self.prev_action = [0.0; 2];
        self.u_d = p.u_d;
        self.shared_inverse = p.shared_inverse;
        self.info = StepInfo::default();
        self.statistics = EpisodeAccumulator::start();
        self.needs_reset = false;
        self.write_obs();
    }

    fn reference_at(&mut self, t: f64) -> [crate::reference::RefSample; 2] {
        if self.ref_cache[0].0 == t {
            return self.ref_cache[0].1;
        }
        if self.ref_cache[1].0 != t {
            self.ref_cache[1] = (t, self.refs.eval_with_terms(t, &self.ref_terms));
        }
        self.ref_cache.swap(0, 1);
        self.ref_cache[0].1
    }

    fn baseline(&mut self, t: f64) -> Result<Vec2> {
        let plant = self
            .plant
            .as_ref()
            .ok_or_else(|| GimbalError::config("env", "reset before step"))?;
        let m = plant.signals().measured;
        let ideal = if self.shared_inverse {
            plant.ideal_at_measured().copied()
        } else {
            None
        };
        let reference = self.reference_at(t);
        self.pid.step_with_ideal(
            &ControlInput {
                t,
                reference,
                measured: &m,
            },
            ideal.as_ref(),
        )
    }

    /// One step under `action` (each entry in [-1, 1]; values outside are clipped). Errors only
    /// for a non-finite action or a step before `reset`; a diverging simulation truncates.
    pub fn step(&mut self, action: [f64; 2]) -> Result<()> {
        if !action.iter().all(|a| a.is_finite()) {
            return Err(GimbalError::non_finite("action"));
        }
        let (Some(plant), false) = (self.plant.as_mut(), self.needs_reset) else {
            return Err(GimbalError::config(
                "env",
                "the episode has ended (or never started): call reset() first",
            ));
        };
        let a = action.map(|v| v.clamp(-1.0, 1.0));
        let add = Vec2::new(a[0] * self.scale[0], a[1] * self.scale[1]);
        let command = match self.cfg.task {
            TaskKind::Compensation => self.u_d + add,
            _ => add,
        };
        let dt = self.cfg.randomization.nominal.options.control_dt;
        let w = self.cfg.reward;
        // the few signals a step reports, not a copy of all of them (`Signals` is 0.5 kB)
        let step_result = plant.step(&command).map(|sig| StepSignals {
            t: sig.t,
            state: sig.state,
            qdd: sig.qdd,
            torque: sig.drive.torque,
            saturated: sig.drive.saturated,
            euler321: sig.base.euler321,
            delta_u_true: sig.delta_u_true,
            delta_u_measured: sig.delta_u_measured,
        });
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
                        let l = line_of_sight_in_m(&sig.euler321, sig.state.psi, sig.state.theta, &self.los_target);
                        [l.y.hypot(l.z).atan2(l.x), 0.0]
                    }
                    _ => {
                        let r = self.reference_at(sig.t);
                        [r[0].pos - sig.state.psi, r[1].pos - sig.state.theta]
                    }
                };
                info.error = err;
                info.terms[0] = reward::tracking(&w, &err);
                info.delta_u_true = sig.delta_u_true;
                info.state = sig.state.to_array();
                info.qdd = sig.qdd;
                info.delta_u_measured = sig.delta_u_measured;
                info.torque = sig.torque;
                info.saturated = sig.saturated;
            }
            Err(_) => {
                info.diverged = true;
                info.terms[0] = reward::divergence_penalty(&w);
            }
        }
        info.terms[1] = reward::action(&w, &a);
        info.terms[2] = reward::smoothness(&w, &a, &self.prev_action);
        info.reward = reward::total(&info.terms);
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
                    info.terms[0] = reward::divergence_penalty(&w);
                    info.reward = reward::total(&info.terms);
                    info.truncated = true;
                }
            }
        }
        self.needs_reset = info.truncated;
        self.statistics.add(&info, info.truncated);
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
        let inputs = ObsInputs {
            cfg: &self.cfg,
            plant,
            reference: r,
            los_target: &self.los_target,
            u_d: &self.u_d,
            scale: &self.scale,
            prev_action: &self.prev_action,
        };
        observation::write(&inputs, &mut self.obs);
    }
}
