//! A world: one native batch ([`crate::batch::Batch`], the code path of the in-process vector
//! env) with its output buffers, created from the protocol's settings, stepped by its tensors.
//! How the protocol's states map onto the batch's flags: docs/SERVER.md.

use std::collections::HashMap;

use serde_json::{Map, Value};

use super::error::{RpcError, RpcResult};
use super::proto::{ActionObservationSpecs, DataType, EnvironmentStateType, Tensor, TensorSpec};
use super::tensor;
use crate::batch::{AutoReset, Batch, Outputs};
use crate::task::config::TASK_KEYS;
use crate::task::{TaskConfig, N_TERMS};

/// The environment ids a world can run, and their tasks.
pub const ENV_IDS: [(&str, &str); 3] = [
    ("gimbal_gym/Compensation-v0", "compensation"),
    ("gimbal_gym/Tracking-v0", "tracking"),
    ("gimbal_gym/Stabilization-v0", "stabilization"),
];

/// The env kwargs a `CreateWorld` accepts besides `env_id`, `num_envs`, `seed` and
/// `autoreset_mode`: those of `gimbal_gym.make`, `randomization`, `config` and [`TASK_KEYS`].
fn is_env_kwarg(k: &str) -> bool {
    k == "randomization" || k == "config" || TASK_KEYS.contains(&k)
}

/// The settings of `Reset` and `ResetWorld`.
pub const RESET_SETTINGS: [&str; 4] = ["seed", "seeds", "seeds_mask", "reset_mask"];

/// The bound of every observation (as the in-process spaces, `OBS_BOUND`).
pub const OBS_BOUND: f32 = 10.0;

/// The action's UID.
pub const ACTION: u64 = 1;

/// The action's bounds, declared in its spec and enforced on every step that uses the action
/// (the in-process `action_space` is `Box(-1, 1)`; the in-process envs clip, the server refuses).
pub const ACTION_BOUNDS: (f64, f64) = (-1.0, 1.0);

/// The observations: UID, name. Shapes and dtypes in [`World::specs`].
pub const OBSERVATIONS: [(u64, &str); 20] = [
    (1, "observation"),
    (2, "reward"),
    (3, "terminated"),
    (4, "truncated"),
    (5, "stepped"),
    (6, "diverged"),
    (7, "reward_tracking"),
    (8, "reward_action"),
    (9, "reward_smoothness"),
    (10, "delta_u_true"),
    (11, "delta_u_measured"),
    (12, "u_d"),
    (13, "torque"),
    (14, "error"),
    (15, "state"),
    (16, "qdd"),
    (17, "final_observation"),
    (18, "has_final"),
    (19, "episode_key"),
    (20, "step_episode_key"),
];

/// What a `CreateWorld` asks for, parsed and checked.
#[derive(Clone, Debug)]
pub struct WorldSettings {
    /// The environment id.
    pub env_id: String,
    /// The task configuration.
    pub config: TaskConfig,
    /// Envs in the batch.
    pub num_envs: usize,
    /// The seed of the first reset (`None`: drawn from the OS).
    pub seed: Option<u64>,
    /// Gymnasium's autoreset mode.
    pub mode: AutoReset,
}

fn parse_mode(s: &str) -> RpcResult<AutoReset> {
    match s.to_ascii_lowercase().replace('_', "").as_str() {
        "nextstep" => Ok(AutoReset::NextStep),
        "samestep" => Ok(AutoReset::SameStep),
        "disabled" => Ok(AutoReset::Disabled),
        _ => Err(RpcError::invalid(format!(
            "`autoreset_mode`: unknown mode {s:?}; one of next_step, same_step, disabled"
        ))),
    }
}

impl WorldSettings {
    /// Parse `CreateWorld`'s settings; `max_envs` caps `num_envs`.
    pub fn parse(settings: &HashMap<String, Tensor>, max_envs: usize) -> RpcResult<Self> {
        let mut keys: Vec<&String> = settings.keys().collect();
        keys.sort();
        for k in &keys {
            let known = ["env_id", "num_envs", "seed", "autoreset_mode"].contains(&k.as_str()) || is_env_kwarg(k);
            if !known {
                return Err(RpcError::invalid(format!(
                    "unknown setting `{k}`; accepted: env_id, num_envs, seed, autoreset_mode, randomization, config, {}",
                    TASK_KEYS.join(", ")
                )));
            }
        }
        let env_id = match settings.get("env_id") {
            Some(t) => tensor::string_scalar(t, "env_id")?,
            None => {
                return Err(RpcError::invalid(
                    "missing setting `env_id` (e.g. gimbal_gym/Compensation-v0)",
                ))
            }
        };
        let bare = env_id.strip_prefix("gimbal_gym:").unwrap_or(&env_id);
        let Some((_, task)) = ENV_IDS.iter().find(|(id, _)| *id == bare) else {
            let ids: Vec<&str> = ENV_IDS.iter().map(|(id, _)| *id).collect();
            return Err(RpcError::invalid(format!(
                "`env_id`: unknown env {env_id:?}; one of {}",
                ids.join(", ")
            )));
        };
        let num_envs = match settings.get("num_envs") {
            Some(t) => tensor::u64_scalar(t, "num_envs")?,
            None => return Err(RpcError::invalid("missing setting `num_envs`")),
        };
        if num_envs == 0 || num_envs > max_envs as u64 {
            return Err(RpcError::invalid(format!(
                "`num_envs`: must be in 1..={max_envs} (the server's --max-envs), got {num_envs}"
            )));
        }
        let seed = settings
            .get("seed")
            .map(|t| tensor::u64_scalar(t, "seed"))
            .transpose()?;
        let mode = match settings.get("autoreset_mode") {
            Some(t) => parse_mode(&tensor::string_scalar(t, "autoreset_mode")?)?,
            None => AutoReset::NextStep,
        };
        // as gimbal_gym._task.task_config: `config` first, the kwargs over it
        let mut base = Map::new();
        if let Some(t) = settings.get("config") {
            match tensor::to_json(t, "config", true)? {
                Value::Object(m) => base = m,
                _ => return Err(RpcError::invalid("`config`: expected a JSON object (as a STRING)")),
            }
        }
        for k in TASK_KEYS.iter() {
            if let Some(t) = settings.get(*k) {
                let v = tensor::to_json(t, k, true)?;
                if *k == "max_episode_steps" && v.as_i64() == Some(-1) {
                    continue; // gymnasium's "no limit"
                }
                base.insert((*k).into(), v);
            }
        }
        base.insert("task".into(), Value::String((*task).into()));
        if let Some(t) = settings.get("randomization") {
            base.insert("randomization".into(), tensor::to_json(t, "randomization", true)?);
        } else if !base.contains_key("randomization") {
            base.insert("randomization".into(), Value::String("paper".into()));
        }
        let config = TaskConfig::from_json(&Value::Object(base).to_string())?;
        Ok(Self {
            env_id: bare.into(),
            config,
            num_envs: num_envs as usize,
            seed,
            mode,
        })
    }
}

/// Where the world is in the protocol's sequence.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    /// Just created, joined or reset: the next step returns the reset observation.
    Fresh,
    /// In a sequence.
    Running,
    /// The last step ended every env (next_step / disabled modes).
    Ended,
}

/// A seed drawn from the OS (std's hasher keys are random per process and per call).
fn random_seed() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(0x9e37_79b9_7f4a_7c15);
    h.finish() >> 1
}

/// A world.
pub struct World {
    batch: Batch,
    out: Outputs,
    env_id: String,
    n: usize,
    d: usize,
    phase: Phase,
    /// Every env is at the start of the episode its last seed began (the world was created, or
    /// every env reset with a seed, and it has not moved since): an empty `Reset` keeps it there.
    pristine: bool,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("env_id", &self.env_id)
            .field("n", &self.n)
            .finish()
    }
}

impl World {
    /// Build the batch and reset it with the settings' seed.
    pub fn new(s: &WorldSettings) -> RpcResult<Self> {
        let mut batch = Batch::new(&s.config, s.num_envs, s.mode, None)?;
        let (n, d) = (batch.len(), batch.obs_dim());
        let mut out = Outputs::new(n, d);
        batch.reset(Some(s.seed.unwrap_or_else(random_seed)), None, &mut out.view())?;
        Ok(Self {
            batch,
            out,
            env_id: s.env_id.clone(),
            n,
            d,
            phase: Phase::Fresh,
            pristine: true,
        })
    }

    /// Number of envs.
    pub fn num_envs(&self) -> usize {
        self.n
    }

    /// The action and observation specs.
    pub fn specs(&self) -> ActionObservationSpecs {
        let (n, d) = (self.n, self.d);
        let (lo, hi) = ACTION_BOUNDS;
        let actions = HashMap::from([(ACTION, tensor::bounded_doubles("action", &[n, 2], lo, hi))]);
        let observations = OBSERVATIONS
            .iter()
            .map(|&(uid, name)| {
                let s: TensorSpec = match name {
                    "observation" | "final_observation" => tensor::bounded_floats(name, &[n, d], -OBS_BOUND, OBS_BOUND),
                    "terminated" | "truncated" | "stepped" | "diverged" | "has_final" => {
                        tensor::spec(name, &[n], DataType::Bool)
                    }
                    "reward" | "reward_tracking" | "reward_action" | "reward_smoothness" => {
                        tensor::spec(name, &[n], DataType::Double)
                    }
                    "state" => tensor::spec(name, &[n, 4], DataType::Double),
                    "episode_key" | "step_episode_key" => tensor::spec(name, &[n, 2], DataType::Uint64),
                    _ => tensor::spec(name, &[n, 2], DataType::Double),
                };
                (uid, s)
            })
            .collect();
        ActionObservationSpecs { actions, observations }
    }

    /// Reset with `Reset`/`ResetWorld` settings: `seed` (env i gets seed + i), or `seeds` (one
    /// per env, those where `seeds_mask` is true; the others start their next episode), and
    /// `reset_mask` (only those envs). Without settings each env starts its next episode, except
    /// on a pristine world (created or seeded and not moved since), where the protocol's "a
    /// Reset without settings in a non-RUNNING state is a no-op" keeps the seeded episodes: so
    /// `CreateWorld(seed=S)`, `Reset`, `Step` is the in-process `reset(seed=S)` episode.
    pub fn reset(&mut self, settings: &HashMap<String, Tensor>) -> RpcResult<()> {
        let mut keys: Vec<&String> = settings.keys().collect();
        keys.sort();
        if let Some(k) = keys.iter().find(|k| !RESET_SETTINGS.contains(&k.as_str())) {
            return Err(RpcError::invalid(format!(
                "unknown reset setting `{k}`; accepted: {}",
                RESET_SETTINGS.join(", ")
            )));
        }
        if settings.is_empty() && self.pristine {
            self.phase = Phase::Fresh;
            return Ok(());
        }
        let n = self.n;
        let mask = settings
            .get("reset_mask")
            .map(|t| tensor::bools(t, "reset_mask", &[n]))
            .transpose()?;
        if mask.as_ref().is_some_and(|m| !m.iter().any(|v| *v)) {
            return Err(RpcError::invalid("`reset_mask`: must contain at least one true value"));
        }
        let seed = settings
            .get("seed")
            .map(|t| tensor::u64_scalar(t, "seed"))
            .transpose()?;
        let masked = |i: usize| mask.as_ref().is_none_or(|m| m[i]);
        let covers_all = (0..n).all(masked);
        let all_seeded = match (seed, settings.get("seeds")) {
            (Some(_), Some(_)) => return Err(RpcError::invalid("give `seed` or `seeds`, not both")),
            (_, Some(t)) => {
                let seeds = tensor::u64s(t, "seeds", &[n])?;
                let given = match settings.get("seeds_mask") {
                    Some(m) => tensor::bools(m, "seeds_mask", &[n])?.into_owned(),
                    None => vec![true; n],
                };
                let each: Vec<Option<u64>> = seeds.iter().zip(&given).map(|(s, g)| g.then_some(*s)).collect();
                self.batch.reset_each(&each, mask.as_deref(), &mut self.out.view())?;
                (0..n).all(|i| !masked(i) || given[i])
            }
            (seed, None) => {
                if settings.contains_key("seeds_mask") {
                    return Err(RpcError::invalid("`seeds_mask` needs `seeds`"));
                }
                self.batch.reset(seed, mask.as_deref(), &mut self.out.view())?;
                seed.is_some()
            }
        };
        // every env at a seeded start: the reset ones were all seeded, the others already were
        self.pristine = (self.pristine || covers_all) && all_seeded;
        self.phase = Phase::Fresh;
        Ok(())
    }

    /// A joined client starts a new sequence: its first step returns the current observation.
    pub fn restart_sequence(&mut self) {
        if self.phase == Phase::Running {
            self.phase = Phase::Fresh;
        }
    }

    /// One protocol step with the request's `actions` and the state it leads to. The first step
    /// of a sequence (after creating, joining or resetting, or after a step that ended it)
    /// ignores its actions, whatever they are; the others need the action (uid [`ACTION`]),
    /// of the spec's shape (or one element, broadcast), finite and within [`ACTION_BOUNDS`].
    pub fn step(&mut self, actions: &HashMap<u64, Tensor>) -> RpcResult<EnvironmentStateType> {
        let n = self.n;
        match self.phase {
            Phase::Fresh => {
                self.phase = Phase::Running;
                return Ok(EnvironmentStateType::Running);
            }
            Phase::Ended if self.batch.mode() == AutoReset::Disabled => {
                // a new sequence: every env starts its next episode
                self.batch.reset(None, None, &mut self.out.view())?;
                self.pristine = false;
                self.phase = Phase::Running;
                return Ok(EnvironmentStateType::Running);
            }
            Phase::Ended => {
                // next_step: every env ended, so this step resets them all (the batch ignores
                // the actions of an env it resets, as in-process)
                let zeros = vec![0.0; 2 * n];
                self.batch.step(&zeros, &mut self.out.view())?;
            }
            Phase::Running => {
                let mut uids: Vec<&u64> = actions.keys().collect();
                uids.sort();
                if let Some(k) = uids.iter().find(|k| ***k != ACTION) {
                    return Err(RpcError::invalid(format!(
                        "unknown action uid {k}; the action is uid {ACTION}"
                    )));
                }
                let Some(t) = actions.get(&ACTION) else {
                    return Err(RpcError::invalid(format!(
                        "missing action (uid {ACTION}, DOUBLE of shape [{n}, 2])"
                    )));
                };
                let a = tensor::bounded_doubles_in(t, "action", &[n, 2], ACTION_BOUNDS)?;
                self.batch.step(&a, &mut self.out.view())?;
            }
        }
        self.pristine = false;
        let o = &self.out;
        let ended = (0..n).all(|i| o.terminated[i] || o.truncated[i]);
        if self.batch.mode() == AutoReset::SameStep || !ended {
            self.phase = Phase::Running;
            return Ok(EnvironmentStateType::Running);
        }
        self.phase = Phase::Ended;
        Ok(if o.terminated.iter().all(|t| *t) {
            EnvironmentStateType::Terminated
        } else {
            EnvironmentStateType::Interrupted
        })
    }

    /// The observations `uids` of the last reset or step (all of them when empty is not what
    /// the protocol says: an empty request returns none).
    pub fn observations(&self, uids: &[u64]) -> RpcResult<HashMap<u64, Tensor>> {
        let (n, d) = (self.n, self.d);
        let o = &self.out;
        let col = |k: usize| (0..n).map(|i| o.terms[i * N_TERMS + k]).collect::<Vec<f64>>();
        let mut map = HashMap::with_capacity(uids.len());
        for &uid in uids {
            let t = match uid {
                1 => tensor::floats(&o.obs, &[n, d]),
                2 => tensor::doubles(o.reward.clone(), &[n]),
                3 => tensor::bools_tensor(&o.terminated, &[n]),
                4 => tensor::bools_tensor(&o.truncated, &[n]),
                5 => tensor::bools_tensor(&o.stepped, &[n]),
                6 => tensor::bools_tensor(&o.diverged, &[n]),
                7..=9 => tensor::doubles(col(uid as usize - 7), &[n]),
                10 => tensor::doubles(o.delta_u_true.clone(), &[n, 2]),
                11 => tensor::doubles(o.delta_u_measured.clone(), &[n, 2]),
                12 => tensor::doubles(o.u_d.clone(), &[n, 2]),
                13 => tensor::doubles(o.torque.clone(), &[n, 2]),
                14 => tensor::doubles(o.error.clone(), &[n, 2]),
                15 => tensor::doubles(o.state.clone(), &[n, 4]),
                16 => tensor::doubles(o.qdd.clone(), &[n, 2]),
                17 => tensor::floats(&o.final_obs, &[n, d]),
                18 => tensor::bools_tensor(&o.has_final, &[n]),
                19 => {
                    let keys = (0..n)
                        .flat_map(|i| {
                            let (s, e) = self.batch.episode_key(i);
                            [s, e]
                        })
                        .collect();
                    tensor::uint64s(keys, &[n, 2])
                }
                // the step rows' keys: the episode each env's last step belonged to (under
                // SAME_STEP an env that ended reports the ended episode, 19 the new one); the
                // rows hold the u64s' bits as int64 (batch::outputs::episode_key_row)
                #[allow(clippy::cast_sign_loss)]
                20 => tensor::uint64s(o.episode_key.iter().map(|k| *k as u64).collect(), &[n, 2]),
                _ => {
                    return Err(RpcError::invalid(format!(
                        "unknown observation uid {uid}; the specs list 1..={}",
                        OBSERVATIONS.len()
                    )))
                }
            };
            map.insert(uid, t);
        }
        Ok(map)
    }
}

#[cfg(test)]
mod tests;
