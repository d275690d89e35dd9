//! An env's reset: the episode drawn by [`Env::prepare_reset`] without changing the env, applied
//! by [`Env::apply_reset`], so that a batch can prepare all of its resets before changing any env
//! (ARCHITECTURE.md §6, "The engine"); and what the resets of a batch share ([`ResetShared`]).
//!
//! Cheap resets (ARCHITECTURE.md §6, "Cheap resets"): a randomization spec that draws nothing
//! (`RandomizationSpec::constant_sample`: fixed distributions, no per-env values, the nominal
//! base) gives every episode the same plant. The batch builds that plant once; an env's first
//! reset clones it and the later ones restart the env's own plant in place
//! (`Plant::restart_episode`), which is bit for bit the plant a build would give, without
//! sampling, validating, building the models, the motor tables or the sensor filters again.
//! The episode's own draws (reference, initial state, sensor noise) come from the env's
//! counter-based streams as before. A reset given plant parameters
//! ([`Env::prepare_reset_with`]) keeps that shared plant only where its row sets nothing (all
//! NaN, or the plant's own values); a row that sets a value samples, applies it and builds the
//! plant, as a spec that draws does, so both paths give the same bits (tested below).

use std::time::Instant;

use super::Env;
use crate::control::pid::PidState;
use crate::control::ControlInput;
use crate::error::{GimbalError, Result};
use crate::math::{c_base_from_inertial, rot2, rot3, Vec2, Vec3, U1};
use crate::plant::base_motion::Signal3;
use crate::plant::sensors::Measurement;
use crate::plant::{Plant, PlantConfig, Restart};
use crate::reference::{AxisReferences, RefSample, SinusoidTerm};
use crate::seed::{key, stream, Stream};
use crate::task::{EpisodeAccumulator, StepInfo, TaskConfig, TaskKind};
#[cfg(test)]
use std::sync::Arc;

/// What the resets of a batch's envs share, computed once.
#[derive(Debug)]
pub(crate) struct ResetShared {
    /// The plant of every episode where the spec draws nothing (and the task keeps it: the
    /// Stabilization task gives a static base its own motion per episode), built at rest.
    constant: Option<Plant>,
}

impl ResetShared {
    /// What the resets of envs of `cfg` (validated) share.
    pub(crate) fn new(cfg: &TaskConfig) -> Self {
        let constant = cfg
            .randomization
            .constant_sample()
            .filter(|p| !(cfg.task == TaskKind::Stabilization && p.base_motion.is_static()))
            .and_then(|p| Plant::from_validated_at(p, [0; 32], crate::State::default()).ok());
        Self { constant }
    }
}

/// An episode's plant, as [`Env::prepare_reset`] prepared it.
#[derive(Debug)]
#[allow(
    clippy::large_enum_variant,
    reason = "the batch boxes the prepared reset whole; a second box for the restart cost a reset an allocation and a copy"
)]
enum PreparedPlant {
    /// The batch's constant plant ([`ResetShared`]) from the start `Restart` (the env's own plant
    /// restarted in place where it is that plant already, else a copy of the batch's; held
    /// inline: the prepared reset is boxed whole by the batch).
    Constant(Restart),
    /// A plant built for the episode (taken when the reset is applied).
    Built(Option<Box<Plant>>),
}

/// An episode drawn by [`Env::prepare_reset`], ready for [`Env::apply_reset`].
#[derive(Debug)]
pub struct PreparedReset {
    seed: u64,
    episode: u64,
    plant: PreparedPlant,
    refs: AxisReferences,
    /// `refs.terms()`.
    ref_terms: [Vec<SinusoidTerm>; 2],
    r0: [RefSample; 2],
    los_target: Vec3,
    /// The PID's state after its first step (Compensation) or its reset.
    pid: PidState,
    u_d: Vec2,
    shared_inverse: bool,
    /// When the episode starts, for its wall time (`None`: when it is applied).
    started: Option<Instant>,
}

impl PreparedReset {
    /// The episode's wall time counts from `t` (a batch reads the clock once for all the resets
    /// of a call instead of once per reset).
    pub(crate) fn set_started(&mut self, t: Instant) {
        self.started = Some(t);
    }
}

impl Env {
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
    /// an error naming this env by its index). A row that sets nothing (all NaN, or the batch's
    /// constant plant's own values) keeps the cheap reset; one that sets a value builds the
    /// episode's plant as a spec that draws would: sampled, then the row applied.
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
        // the batch's constant plant, unless the row sets a parameter of it
        let constant = self
            .resets
            .constant
            .as_ref()
            .filter(|c| !plant_params.is_some_and(|row| crate::randomize::plant_params::sets_any(c.config(), row)));
        let mut cfg: Option<PlantConfig> = match constant {
            Some(_) => None,
            None => Some(self.cfg.randomization.sample_keyed(s, 0, self.list_env, ep)?),
        };
        let mut task_rng = stream(s, 0, ep, Stream::Task);
        if let Some(cfg) = cfg.as_mut() {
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
        }
        if let (Some(cfg), Some(values)) = (cfg.as_mut(), plant_params) {
            crate::randomize::plant_params::apply(cfg, values, &self.cfg.randomization.nominal, self.list_env)?;
        }
        let for_limits = field_of_regard(cfg.as_ref(), constant);
        let refs = self
            .cfg
            .reference
            .sample(&mut task_rng, self.cfg.duration(), &for_limits);
        // (the multisines' phases drawn once: the start sample and the episode's steps use the
        // same terms, which give the per-call formula's bits)
        let ref_terms = refs.terms();
        let r0 = refs.eval_with_terms(0.0, &ref_terms);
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
        let noise = key(s, 0, ep, Stream::Noise);
        // (sample_keyed validated the sample; the stabilization base rate is checked by its
        // compile() inside the plant's construction)
        let (plant, measured, euler, inverse_shared) = match (cfg, constant) {
            (Some(cfg), _) => {
                // (values set by `plant_params` may be in bounds and still overflow the dynamics:
                // the error then names them; a plant they did not touch keeps its own error)
                let set = plant_params
                    .map(|values| crate::randomize::plant_params::set_values(&cfg, values))
                    .filter(|set| !set.is_empty());
                let p = Plant::from_validated_at(cfg, noise, x0).map_err(|e| match (&e, set) {
                    (GimbalError::NonFinite { .. }, Some(set)) => {
                        crate::randomize::plant_params::not_finite_at_start(&set, self.list_env, &e)
                    }
                    _ => e,
                })?;
                let sig = *p.signals();
                let shared = p.inverse_model() == self.pid.inverse_model();
                (
                    PreparedPlant::Built(Some(Box::new(p))),
                    sig.measured,
                    sig.base.euler321,
                    shared,
                )
            }
            (None, Some(c)) => {
                // the env's own plant where it is the constant one (the same values, in place)
                let own = self.plant.as_ref().filter(|_| self.plant_constant).unwrap_or(c);
                let r = own.restart_episode(noise, x0)?;
                let (m, e): (Measurement, Vec3) = (*r.measured(), r.base().euler321);
                let shared = c.inverse_model() == self.pid.inverse_model();
                (PreparedPlant::Constant(r), m, e, shared)
            }
            (None, None) => return Err(GimbalError::config("reset", "no plant to draw")),
        };
        // the inertial direction the camera looks along at the start (the Stabilization task's
        // target; the other tasks do not use it)
        let los_target = if self.cfg.task == TaskKind::Stabilization {
            let c = rot2(-x0.theta) * rot3(-x0.psi) * c_base_from_inertial(&euler);
            c.transpose() * U1
        } else {
            U1
        };
        let (u_d, pid) = if self.cfg.task == TaskKind::Compensation {
            let (u, st) = self.pid.first_step(&ControlInput {
                t: 0.0,
                reference: r0,
                measured: &measured,
            })?;
            if !(u.x.is_finite() && u.y.is_finite()) {
                return Err(GimbalError::non_finite("the Compensation task's PID output at reset"));
            }
            (u, st)
        } else {
            (Vec2::zeros(), PidState::default())
        };
        Ok(PreparedReset {
            shared_inverse: inverse_shared,
            seed: s,
            episode: ep,
            plant,
            refs,
            ref_terms,
            r0,
            los_target,
            pid,
            u_d,
            started: None,
        })
    }

    /// Start the episode `p` prepared (cannot fail).
    pub fn apply_reset(&mut self, mut p: PreparedReset) {
        self.apply_prepared(&mut p);
    }

    /// [`Env::apply_reset`] from where the batch keeps the prepared reset (its box): the fields
    /// are read in place rather than the whole reset copied out first, which cost a cheap reset
    /// several copies of its restart. `p` is spent afterwards (a built plant and the terms taken).
    pub(crate) fn apply_prepared(&mut self, p: &mut PreparedReset) {
        self.seed = p.seed;
        self.episode = p.episode;
        match &mut p.plant {
            PreparedPlant::Built(plant) => {
                if let Some(plant) = plant.take() {
                    self.plant = Some(*plant);
                    self.plant_constant = false;
                    self.plant_epoch += 1;
                }
            }
            PreparedPlant::Constant(r) => match (self.plant.as_mut(), &self.resets.constant) {
                (Some(own), _) if self.plant_constant => own.apply_restart(r),
                (_, Some(c)) => {
                    let mut plant = c.clone();
                    plant.apply_restart(r);
                    self.plant = Some(plant);
                    self.plant_constant = true;
                    self.plant_epoch += 1;
                }
                // (a restart is prepared only where the batch has a constant plant)
                (_, None) => {}
            },
        }
        self.ref_terms = std::mem::take(&mut p.ref_terms);
        self.refs = p.refs.clone();
        self.ref_cache = [(0.0, p.r0), (f64::NAN, p.r0)];
        self.los_target = p.los_target;
        self.pid.set_state(&p.pid);
        self.step = 0;
        self.prev_action = [0.0; 2];
        self.u_d = p.u_d;
        self.shared_inverse = p.shared_inverse;
        self.info = StepInfo::default();
        self.statistics = EpisodeAccumulator::start_at(p.started.unwrap_or_else(Instant::now));
        self.needs_reset = false;
        self.write_obs();
    }
}

/// The field of regard of the episode's plant: the sampled configuration's, or the batch's
/// constant plant's.
fn field_of_regard(cfg: Option<&PlantConfig>, constant: Option<&Plant>) -> [f64; 2] {
    match (cfg, constant) {
        (Some(c), _) => c.params.field_of_regard,
        (None, Some(p)) => p.config().params.field_of_regard,
        (None, None) => [0.0; 2],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::randomize::RandomizationSpec;

    /// The resets of a constant spec (the batch's plant cloned, then restarted in place) give
    /// the bits of resets that sample and build the plant every episode, for every task and a
    /// constant spec with parameters off the nominal.
    #[test]
    fn constant_resets_equal_built_ones() {
        let mut off = RandomizationSpec::paper();
        off.nominal.params.m_m *= 1.05;
        off.nominal.sensors.gyro_bias = [1e-4, -2e-4, 0.0];
        for spec in [
            RandomizationSpec::preset("none").unwrap(),
            RandomizationSpec::paper(),
            off,
        ] {
            for task in TaskKind::ALL {
                let cfg = TaskConfig {
                    task,
                    episode_steps: 7,
                    randomization: spec.clone(),
                    ..TaskConfig::for_task(task)
                };
                let shared = Arc::new(cfg.clone());
                let constant = Arc::new(ResetShared::new(&cfg));
                assert_eq!(constant.constant.is_some(), task != TaskKind::Stabilization, "{task:?}");
                let built = Arc::new(ResetShared { constant: None });
                let mut a = Env::shared(shared.clone(), constant, 3).unwrap();
                let mut b = Env::shared(shared, built, 3).unwrap();
                let show = |e: &Env| format!("{:?} {:?} {:?} {:?}", e.obs(), e.info(), e.plant(), e.episode_key());
                for episode in 0..4 {
                    let seed = (episode == 0).then_some(21);
                    a.reset(seed).unwrap();
                    b.reset(seed).unwrap();
                    assert_eq!(show(&a), show(&b), "{task:?} reset {episode}");
                    for k in 0..7 {
                        let u = [0.3 * (k as f64).sin(), -0.2];
                        a.step(u).unwrap();
                        b.step(u).unwrap();
                        assert_eq!(show(&a), show(&b), "{task:?} episode {episode} step {k}");
                    }
                }
            }
        }
    }

    /// Resets given plant parameters under a constant spec (the cheap path: the batch's plant,
    /// restarted in place, unless the row sets a value) give the bits of the slow path (sample,
    /// set the row, build), and so do the resets without a row after them: an all-NaN row, a row
    /// of the plant's own values, a row that sets values, then none.
    #[test]
    fn constant_resets_with_plant_params_equal_built_ones() {
        use crate::randomize::{plant_params, N_PLANT_PARAMS};
        let nan = [f64::NAN; N_PLANT_PARAMS];
        let k = |name: &str| plant_params::names().iter().position(|n| *n == name).unwrap();
        for task in [TaskKind::Tracking, TaskKind::Compensation] {
            let cfg = TaskConfig {
                task,
                episode_steps: 5,
                randomization: RandomizationSpec::paper(),
                ..TaskConfig::for_task(task)
            };
            let shared = Arc::new(cfg.clone());
            let constant = Arc::new(ResetShared::new(&cfg));
            let mut own = [0.0; N_PLANT_PARAMS];
            plant_params::read(constant.constant.as_ref().unwrap().config(), &mut own);
            assert!(!plant_params::sets_any(
                constant.constant.as_ref().unwrap().config(),
                &own
            ));
            let mut set = nan;
            set[k("m_m")] = own[k("m_m")] * 1.05;
            set[k("motor_yaw_R")] = own[k("motor_yaw_R")] * 0.9;
            let rows: [Option<&[f64]>; 6] = [None, Some(&nan), Some(&own), Some(&set), None, Some(&set)];
            let built = Arc::new(ResetShared { constant: None });
            let mut a = Env::shared(shared.clone(), constant, 2).unwrap();
            let mut b = Env::shared(shared, built, 2).unwrap();
            let show = |e: &Env| {
                let mut p = [0.0; N_PLANT_PARAMS];
                e.plant_params(&mut p);
                format!(
                    "{:?} {:?} {:?} {:?} {:?}",
                    e.obs(),
                    e.info(),
                    e.plant(),
                    e.episode_key(),
                    p.map(f64::to_bits)
                )
            };
            for (episode, row) in rows.iter().enumerate() {
                let seed = (episode == 0).then_some(5);
                a.apply_reset(a.prepare_reset_with(seed, *row).unwrap());
                b.apply_reset(b.prepare_reset_with(seed, *row).unwrap());
                assert_eq!(show(&a), show(&b), "{task:?} reset {episode}");
                if episode == 3 || episode == 5 {
                    let mut p = [0.0; N_PLANT_PARAMS];
                    a.plant_params(&mut p);
                    assert_eq!(p[k("m_m")], set[k("m_m")]);
                }
                for j in 0..5 {
                    let u = [0.2 * (j as f64).cos(), 0.1];
                    a.step(u).unwrap();
                    b.step(u).unwrap();
                    assert_eq!(show(&a), show(&b), "{task:?} episode {episode} step {j}");
                }
                assert_eq!(a.episode_stats().episode_return, b.episode_stats().episode_return);
            }
            // a row the spec refuses is refused on the cheap path too
            let mut bad = nan;
            bad[k("m_m")] = -1.0;
            assert!(a.prepare_reset_with(None, Some(&bad)).is_err());
            assert!(a.prepare_reset_with(None, Some(&nan[..3])).is_err());
        }
    }
}
