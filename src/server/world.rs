//! A world: one native batch ([`crate::batch::Batch`], the code path of the in-process vector
//! env) with its output buffers, created from the protocol's settings, stepped by its tensors.
//! How the protocol's states map onto the batch's flags: docs/SERVER.md. The observations, their
//! UIDs, names, dtypes and shapes come from the batch's field table
//! ([`crate::batch::fields::wire_observations`]); none is named here.

use std::collections::HashMap;

use serde_json::{Map, Value};

use super::error::{RpcError, RpcResult};
use super::proto::{ActionObservationSpecs, DataType, EnvironmentStateType, Tensor, TensorSpec};
use super::tensor;
use crate::batch::fields::{self, Rows, Width, WireObservation};
use crate::batch::outputs::{Column, QueryRow};
use crate::batch::{AutoReset, Batch, Outputs};
use crate::task::config::TASK_KEYS;
use crate::task::{TaskConfig, OBS_BOUND};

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

/// The settings of `Reset` and `ResetWorld` besides the outputs a reset can set
/// ([`fields::reset_options`]: `plant_params`).
pub const RESET_SETTINGS: [&str; 4] = ["seed", "seeds", "seeds_mask", "reset_mask"];

/// Every setting `Reset` and `ResetWorld` take.
fn reset_settings() -> Vec<&'static str> {
    RESET_SETTINGS
        .into_iter()
        .chain(fields::reset_options().map(|f| f.name))
        .collect()
}

/// The action's UID.
pub const ACTION: u64 = 1;

/// The action's bounds, declared in its spec and enforced on every step that uses the action
/// (the in-process `action_space` is `Box(-1, 1)`; the in-process envs clip, the server refuses).
pub const ACTION_BOUNDS: (f64, f64) = (-1.0, 1.0);

/// The observations, UID `k` at index `k - 1` (the field table's wire entries).
pub fn observations() -> &'static [WireObservation] {
    static OBS: std::sync::OnceLock<Vec<WireObservation>> = std::sync::OnceLock::new();
    OBS.get_or_init(fields::wire_observations)
}

/// The observation of protocol uid `uid` (1-based in [`observations`]), or the error naming it.
fn observation_of(uid: u64) -> RpcResult<&'static WireObservation> {
    let table = observations();
    uid.checked_sub(1)
        .and_then(|k| table.get(usize::try_from(k).ok()?))
        .ok_or_else(|| {
            RpcError::invalid(format!(
                "unknown observation uid {uid}; the specs list 1..={}",
                table.len()
            ))
        })
}

/// The protocol's data type of a wire dtype (numpy's name).
fn data_type(dtype: &str) -> DataType {
    match dtype {
        "float32" => DataType::Float,
        "float64" => DataType::Double,
        "bool" => DataType::Bool,
        "int64" => DataType::Int64,
        _ => DataType::Uint64,
    }
}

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

/// The envs whose rows a request's observations of [`Rows::Reset`] and [`Rows::Ended`] send,
/// each found at its first use.
#[derive(Default)]
struct SentRows {
    reset: std::cell::OnceCell<Vec<usize>>,
    ended: std::cell::OnceCell<Vec<usize>>,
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
    /// The envs the last call of the batch reset (a reset, or the autoresets of a step): the
    /// rows of the outputs sent for those envs only ([`Rows::Reset`]).
    last_reset: Vec<bool>,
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
            last_reset: vec![true; n],
        })
    }

    /// Number of envs.
    pub fn num_envs(&self) -> usize {
        self.n
    }

    /// The action and observation specs: every output of the field table, its shape `[n]` for
    /// one value per env (or a column of a row), `[n, k]` for a row (`[-1]` or `[-1, k]` for
    /// the rows of the envs a call reset or whose episode it ended), the observations bounded by
    /// `OBS_BOUND`.
    pub fn specs(&self) -> ActionObservationSpecs {
        let (n, d) = (self.n, self.d);
        let (lo, hi) = ACTION_BOUNDS;
        let actions = HashMap::from([(ACTION, tensor::bounded_doubles("action", &[n, 2], lo, hi))]);
        let observations = observations()
            .iter()
            .map(|o| {
                let (name, f) = (o.name.as_str(), o.field);
                let w = f.width.per_env(d);
                let one = f.width == Width::One || o.column.is_some();
                let s: TensorSpec = match (f.width, f.rows) {
                    (Width::Obs, _) => tensor::bounded_floats(name, &[n, d], -OBS_BOUND, OBS_BOUND),
                    (_, Rows::All) if one => tensor::spec(name, &[n], data_type(o.dtype)),
                    (_, Rows::All) => tensor::spec(name, &[n, w], data_type(o.dtype)),
                    (_, Rows::Reset | Rows::Ended) if one => tensor::variable_spec(name, &[-1], data_type(o.dtype)),
                    (_, Rows::Reset | Rows::Ended) => tensor::variable_spec(name, &[-1, w as i32], data_type(o.dtype)),
                };
                (o.uid, s)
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
        let accepted = reset_settings();
        if let Some(k) = keys.iter().find(|k| !accepted.contains(&k.as_str())) {
            return Err(RpcError::invalid(format!(
                "unknown reset setting `{k}`; accepted: {}",
                accepted.join(", ")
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
        // the outputs a reset sets (plant_params: NaN as sampled), one row per env
        let mut set = None;
        for f in fields::reset_options() {
            if let Some(t) = settings.get(f.name) {
                set = Some(tensor::doubles_or_nan(t, f.name, &[n, f.width.per_env(self.d)])?.into_owned());
            }
        }
        let (each, all_seeded): (Vec<Option<u64>>, bool) = match (seed, settings.get("seeds")) {
            (Some(_), Some(_)) => return Err(RpcError::invalid("give `seed` or `seeds`, not both")),
            (_, Some(t)) => {
                let seeds = tensor::u64s(t, "seeds", &[n])?;
                let given = match settings.get("seeds_mask") {
                    Some(m) => tensor::bools(m, "seeds_mask", &[n])?.into_owned(),
                    None => vec![true; n],
                };
                let each = seeds.iter().zip(&given).map(|(s, g)| g.then_some(*s)).collect();
                (each, (0..n).all(|i| !masked(i) || given[i]))
            }
            (seed, None) => {
                if settings.contains_key("seeds_mask") {
                    return Err(RpcError::invalid("`seeds_mask` needs `seeds`"));
                }
                // env i gets seed + i, as the batch's reset with one seed
                let each = (0..n).map(|i| seed.map(|s| s.wrapping_add(i as u64))).collect();
                (each, seed.is_some())
            }
        };
        self.batch
            .reset_each_with(&each, mask.as_deref(), set.as_deref(), &mut self.out.view())?;
        self.last_reset = (0..n).map(masked).collect();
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
                self.last_reset.fill(true);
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
        for ((reset, &stepped), &has_final) in self.last_reset.iter_mut().zip(&o.stepped).zip(&o.has_final) {
            *reset = !stepped || has_final;
        }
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

    /// A protocol `Step`: [`step`](Self::step) with `actions`, then the observations `uids` of
    /// the state it leads to. The uids are checked first, so that a refused request leaves the
    /// world as it was (a step taken and then refused would move the world unseen).
    pub fn step_observed(
        &mut self,
        actions: &HashMap<u64, Tensor>,
        uids: &[u64],
    ) -> RpcResult<(EnvironmentStateType, HashMap<u64, Tensor>)> {
        for &uid in uids {
            observation_of(uid)?;
        }
        let state = self.step(actions)?;
        Ok((state, self.observations(uids)?))
    }

    /// The observations `uids` of the last reset or step (all of them when empty is not what
    /// the protocol says: an empty request returns none).
    pub fn observations(&self, uids: &[u64]) -> RpcResult<HashMap<u64, Tensor>> {
        let mut map = HashMap::with_capacity(uids.len());
        let sent = SentRows::default();
        for &uid in uids {
            map.insert(uid, self.observation(observation_of(uid)?, &sent));
        }
        Ok(map)
    }

    /// The envs whose rows an output of `rows` sends, in env order (`None`: every env's), found
    /// once per request in `sent` (eight episode statistics are sent by [`Rows::Ended`]).
    fn sent_rows<'a>(&self, rows: Rows, sent: &'a SentRows) -> Option<&'a [usize]> {
        let (n, out) = (self.n, &self.out);
        match rows {
            Rows::All => None,
            Rows::Reset => Some(
                sent.reset
                    .get_or_init(|| (0..n).filter(|&i| self.last_reset[i]).collect()),
            ),
            Rows::Ended => Some(sent.ended.get_or_init(|| {
                (0..n)
                    .filter(|&i| out.stepped[i] && (out.terminated[i] || out.truncated[i]))
                    .collect()
            })),
        }
    }

    /// The tensor of observation `o`.
    fn observation(&self, o: &WireObservation, sent: &SentRows) -> Tensor {
        let (n, d, f) = (self.n, self.d, o.field);
        let w = f.width.per_env(d);
        let dims = |rows: usize| {
            if f.width == fields::Width::One || o.column.is_some() {
                vec![rows]
            } else {
                vec![rows, w]
            }
        };
        if f.query {
            let every: Vec<usize>;
            let rows = match self.sent_rows(f.rows, sent) {
                Some(rows) => rows,
                None => {
                    every = (0..n).collect();
                    &every
                }
            };
            let (mut ints, mut floats) = (Vec::new(), Vec::new());
            for &i in rows {
                // (read as the env holds it: the SIMD kernel's lanes need no writing back)
                match self.batch.query_row(f, i) {
                    Some(QueryRow::I64(r)) => ints.extend(r),
                    Some(QueryRow::F64(r)) => floats.extend(r),
                    None => {}
                }
            }
            return match (f.dtype, o.dtype) {
                ("int64", "uint64") => {
                    tensor::uint64s(ints.into_iter().map(i64::cast_unsigned).collect(), &dims(rows.len()))
                }
                ("int64", _) => tensor::int64s(ints, &dims(rows.len())),
                _ => tensor::doubles(floats, &dims(rows.len())),
            };
        }
        let Some(column) = self.out.column(f.name) else {
            // (every buffer of the table is a column of the outputs)
            return tensor::doubles(Vec::new(), &dims(0));
        };
        let ended = self.sent_rows(f.rows, sent);
        let m = ended.map_or(n, <[usize]>::len);
        let pick = |width: usize| move |i: usize| i * width..(i + 1) * width;
        macro_rules! rows_of {
            ($v:expr, $w:expr) => {
                match ended {
                    None => $v.to_vec(),
                    Some(r) => r.iter().flat_map(|&i| $v[pick($w)(i)].iter().copied()).collect(),
                }
            };
        }
        match column {
            Column::F32(v) => tensor::floats(rows_of!(v, w), &dims(m)),
            Column::F64(v) => match o.column {
                Some(k) => tensor::doubles(v.chunks_exact(w).map(|row| row[k]).collect(), &dims(n)),
                None => tensor::doubles(rows_of!(v, w), &dims(m)),
            },
            Column::Bool(v) => tensor::bools_tensor(rows_of!(v, w), &dims(m)),
            Column::I64(v) if o.dtype == "uint64" => {
                let v: Vec<i64> = rows_of!(v, w);
                tensor::uint64s(v.into_iter().map(i64::cast_unsigned).collect(), &dims(m))
            }
            Column::I64(v) => tensor::int64s(rows_of!(v, w), &dims(m)),
        }
    }
}

#[cfg(test)]
mod tests;
