//! One environment's episode logic: reset (drawn in [`Env::prepare_reset`], applied by
//! [`Env::apply_reset`], so that a batch can prepare all of its resets before changing any env),
//! step (action, plant, reward, truncation) and what a step reports ([`StepInfo`]).

use super::config::{TaskConfig, TaskKind};
use super::episode::{EpisodeAccumulator, EpisodeStats};
use super::observation::{self, line_of_sight_in_m, ObsInputs};
use super::reward;
use super::step_info::StepInfo;
use crate::control::pid::Pid;
use crate::control::ControlInput;
use crate::error::{GimbalError, Result};
use crate::math::{Vec2, Vec3, U1};
use crate::plant::Plant;
use crate::reference::AxisReferences;
use std::sync::Arc;

mod reset;
pub use reset::PreparedReset;
pub(crate) use reset::ResetShared;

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
    pub(crate) cfg: Arc<TaskConfig>,
    list_env: u64,
    seed: u64,
    episode: u64,
    pub(crate) plant: Option<Plant>,
    pub(crate) pid: Pid,
    refs: AxisReferences,
    /// The references' multisine terms, prepared once per episode.
    ref_terms: [Vec<crate::reference::SinusoidTerm>; 2],
    pub(crate) step: usize,
    pub(crate) prev_action: [f64; 2],
    pub(crate) u_d: Vec2,
    los_target: Vec3,
    pub(crate) scale: [f64; 2],
    pub(crate) obs: Vec<f32>,
    pub(crate) info: StepInfo,
    /// The running sums of the current episode's statistics (kept by the SIMD kernel too: a
    /// lane's step adds its info here as the scalar step does).
    pub(crate) statistics: EpisodeAccumulator,
    pub(crate) needs_reset: bool,
    /// Unit tests only: the episodes from this one on cannot be drawn (a stand-in for a reset
    /// that fails, which a validated configuration does not produce).
    #[cfg(test)]
    pub(crate) fail_from_episode: Option<u64>,
    /// The PID's inverse model is the plant residual's (the usual case): the PID then reuses the
    /// reduced form the plant evaluated at the measured state.
    pub(crate) shared_inverse: bool,
    /// The last two reference evaluations `(t, value)`, the most recent first. A step evaluates
    /// the reference three times: the error and the observation at the plant's clock, the next
    /// baseline at `step * control_dt` (as the closed loop does). With one physics substep per
    /// control period the two times are the same number (the plant counts its clock); with
    /// several they can differ in their last bits.
    ref_cache: [(f64, [crate::reference::RefSample; 2]); 2],
    /// What the batch's resets share (`reset.rs`).
    resets: Arc<ResetShared>,
    /// The plant is the batch's constant one ([`ResetShared`]): a reset restarts it in place.
    plant_constant: bool,
    /// Counts the plants this env has been given (a restart in place keeps its plant): the SIMD
    /// kernel keeps a lane's parameters while it stays the same.
    pub(crate) plant_epoch: u64,
}

impl Env {
    /// An environment for `cfg` addressing per-env values as env `list_env` (validated). It
    /// must be reset before stepping.
    pub fn new(cfg: TaskConfig, list_env: u64) -> Result<Self> {
        cfg.validate()?;
        let resets = Arc::new(ResetShared::new(&cfg));
        Self::shared(Arc::new(cfg), resets, list_env)
    }

    /// [`Env::new`] with a configuration that has passed [`TaskConfig::validate`], shared with
    /// other envs (a batch validates it once and shares it), and what its resets share.
    pub(crate) fn shared(cfg: Arc<TaskConfig>, resets: Arc<ResetShared>, list_env: u64) -> Result<Self> {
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
            resets,
            plant_constant: false,
            plant_epoch: 0,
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

    /// Hint the caches to fetch what the SIMD kernel reads of this env while its lane steps it
    /// (the references and their cache; `batch::kernel`).
    #[inline(always)]
    pub(crate) fn prefetch_lane(&self) {
        crate::prefetch::prefetch(&self.ref_cache);
        crate::prefetch::prefetch(&self.refs);
        for terms in &self.ref_terms {
            crate::prefetch::prefetch(terms.as_slice());
        }
    }

    pub(crate) fn reference_at(&mut self, t: f64) -> [crate::reference::RefSample; 2] {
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
        // the episode's own end; a time limit (`max_episode_steps`) truncates an episode that
        // goes on, as gymnasium's TimeLimit does: the baseline and the observation are those of
        // the next step, as a single env under TimeLimit gives them
        let ends = self.step >= self.cfg.episode_steps;
        info.truncated = info.diverged || ends || self.cfg.max_episode_steps.is_some_and(|m| self.step >= m);
        self.prev_action = a;
        if !info.diverged && self.cfg.task == TaskKind::Compensation && !ends {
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

    pub(crate) fn write_obs(&mut self) {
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
