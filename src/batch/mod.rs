//! N environments stepped together: contiguous output buffers, autoreset, and above a batch-size
//! threshold the calling thread with the batch's worker threads ([`workers`]). Every env draws
//! from its own counter-based streams (ARCHITECTURE.md §5), so the results are bitwise the same
//! for any thread count and batch size.
//!
//! The output fields are listed once, in [`fields`]; [`outputs`] derives the buffers from them.

pub mod fields;
pub mod outputs;
pub mod pool;
mod workers;

use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};
pub use outputs::{Outputs, OutputsMut};
pub use pool::Pool;
use workers::Workers;

use crate::task::{Env, PreparedReset, TaskConfig};

/// Below this many envs the batch steps on the calling thread.
pub const PARALLEL_THRESHOLD: usize = 64;

/// Gymnasium's autoreset modes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AutoReset {
    /// An env that ended is reset by the next `step` (whose action it ignores).
    #[default]
    NextStep,
    /// An env that ends is reset in the same `step`; its final observation is kept aside.
    SameStep,
    /// Never reset automatically; `reset` takes a mask.
    Disabled,
}

/// The most envs in one batch (each env holds a few kB; 2^22 envs are about 30 GB).
pub const MAX_ENVS: usize = 1 << 22;
/// The most worker threads of one batch.
pub const MAX_THREADS: usize = 1024;

/// What one env of a batch holds once reset, bytes (measured: 20000 Compensation envs take about
/// 150 MiB; the plant, its sensors' buffers, the controller and the output rows).
pub const BYTES_PER_ENV: f64 = 8192.0;

/// The indices of the envs a reset with `mask` selects (every env without one), or an error
/// naming `reset_mask` if its length is not `n`.
pub(crate) fn masked_envs(n: usize, mask: Option<&[bool]>) -> Result<Vec<usize>> {
    if let Some(m) = mask {
        if m.len() != n {
            return Err(GimbalError::Shape {
                what: "reset_mask".into(),
                expected: format!("({n},)"),
                got: format!("({},)", m.len()),
            });
        }
    }
    Ok((0..n).filter(|i| mask.is_none_or(|m| m[*i])).collect())
}

/// Prepare the resets of the envs `which` (`seed(i)` their seeds) without changing any env; the
/// first error (by env index, so the same for any thread count) if one fails.
fn prepare_resets(
    envs: &[Env],
    workers: &Workers,
    which: &[usize],
    seed: impl Fn(usize) -> Option<u64> + Sync,
) -> Result<Vec<(usize, PreparedReset)>> {
    // the prepared resets (in up to three copies at the peak, with apply_resets) must fit: an
    // error, not an abort
    crate::limits::probe_large(
        "num_envs",
        which.len() * 3 * std::mem::size_of::<(usize, PreparedReset)>(),
        "the resets",
    )?;
    let prepare = |i: &usize| envs[*i].prepare_reset(seed(*i)).map(|p| (*i, p));
    if which.len() < PARALLEL_THRESHOLD / 8 || workers.threads() <= 1 {
        return which.iter().map(prepare).collect();
    }
    // every outcome, then the lowest index's error: deterministic across threads
    let runs = workers::runs(which, which.len(), workers.threads(), 1);
    let outcomes = workers.map(runs, |run| run.into_iter().map(prepare).collect::<Vec<_>>());
    outcomes.into_iter().flatten().collect()
}

/// Start the prepared episodes (cannot fail), in parallel as [`prepare_resets`] prepares them:
/// each env takes its own prepared reset, so the result is the same for any thread count.
fn apply_resets(envs: &mut [Env], workers: &Workers, prepared: Vec<(usize, PreparedReset)>) {
    if prepared.len() < PARALLEL_THRESHOLD / 8 || workers.threads() <= 1 {
        for (i, p) in prepared {
            envs[i].apply_reset(p);
        }
        return;
    }
    // the envs in `prepared`'s order (it lists distinct indices in increasing order)
    let len = prepared.len();
    let mut next = prepared.iter().map(|(i, _)| *i).peekable();
    let targets: Vec<&mut Env> = envs
        .iter_mut()
        .enumerate()
        .filter_map(|(i, e)| next.next_if_eq(&i).map(|_| e))
        .collect();
    debug_assert_eq!(targets.len(), len);
    let runs = workers::runs(targets.into_iter().zip(prepared), len, workers.threads(), 1);
    workers.map(runs, |run| {
        for (e, (_, p)) in run {
            e.apply_reset(p);
        }
    });
}

/// Step the envs where `stepped` is true (env `i` with `actions[2i..2i+2]`) and write every
/// env's output rows, env by env: in parallel chunks of envs above [`PARALLEL_THRESHOLD`], so
/// that the gathering is not a serial pass after the parallel one and each env's rows are
/// written while its state is in the cache. Each env's work and rows are its own, so the results
/// are the same for any chunking and thread count.
///
/// With `same_step`, an env that ends is reset right after its rows are written, in the same
/// chunk (SAME_STEP): its final observation goes to `final_obs` and `has_final`, its new one to
/// `obs`. A reset that fails leaves that env ended (`has_final` set, `obs` its final
/// observation) and the others go on; the caller finds it by [`Env::needs_reset`].
fn step_and_gather(
    envs: &mut [Env],
    workers: &Workers,
    stepped: &[bool],
    actions: &[f64],
    d: usize,
    same_step: bool,
    out: &mut OutputsMut<'_>,
) -> Result<()> {
    let n = envs.len();
    let one = |i: usize, local: usize, e: &mut Env, o: &mut OutputsMut<'_>| -> Result<()> {
        if stepped[i] {
            e.step([actions[2 * i], actions[2 * i + 1]])?;
        }
        o.gather_env(local, d, e, stepped[i]);
        let ended = same_step && o.truncated[local];
        o.has_final[local] = ended;
        if ended {
            let row = local * d..(local + 1) * d;
            o.final_obs[row.clone()].copy_from_slice(e.obs());
            if let Ok(p) = e.prepare_reset(None) {
                e.apply_reset(p);
                o.obs[row].copy_from_slice(e.obs());
            }
        }
        Ok(())
    };
    let threads = workers.threads();
    if n < PARALLEL_THRESHOLD || threads <= 1 {
        return step_run(envs, 0, &mut out.reborrow(), &one);
    }
    // runs of envs (at least 16), each with its rows; the outcomes in env order, so that the
    // first error is the lowest env's
    let size = workers::run_size(n, threads, 16);
    let mut runs = Vec::with_capacity(n.div_ceil(size));
    let (mut envs, mut out, mut first) = (envs, out.reborrow(), 0);
    while !envs.is_empty() {
        let k = size.min(envs.len());
        let (e, rest) = envs.split_at_mut(k);
        let (o, rest_out) = out.split_at(k, d);
        runs.push((first, e, o));
        (envs, out, first) = (rest, rest_out, first + k);
    }
    workers
        .map(runs, |(first, e, mut o)| step_run(e, first, &mut o, &one))
        .into_iter()
        .collect()
}

/// `one` over a run of envs in order (env `first + j` of the batch, row `j` of `out`), each env's
/// cache lines hinted while the one before it steps (`Env::prefetch`; ARCHITECTURE.md §6).
fn step_run<F: Fn(usize, usize, &mut Env, &mut OutputsMut<'_>) -> Result<()>>(
    envs: &mut [Env],
    first: usize,
    out: &mut OutputsMut<'_>,
    one: &F,
) -> Result<()> {
    for j in 0..envs.len() {
        if let Some(next) = envs.get(j + 1) {
            next.prefetch();
        }
        one(first + j, j, &mut envs[j], out)?;
    }
    Ok(())
}

/// The batch.
pub struct Batch {
    envs: Vec<Env>,
    obs_dim: usize,
    mode: AutoReset,
    workers: Workers,
    stepped: Vec<bool>,
}

impl std::fmt::Debug for Batch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Batch")
            .field("n", &self.envs.len())
            .field("mode", &self.mode)
            .finish()
    }
}

impl Batch {
    /// `n` envs of `cfg`; `num_threads`: the threads that step it, the calling thread included
    /// (`Some(1)`: the calling thread only; `None`: rayon's default count, `RAYON_NUM_THREADS` or
    /// all cores).
    pub fn new(cfg: &TaskConfig, n: usize, mode: AutoReset, num_threads: Option<usize>) -> Result<Self> {
        if n == 0 || n > MAX_ENVS {
            return Err(GimbalError::config(
                "num_envs",
                format!("must be in 1..={MAX_ENVS}, got {n}"),
            ));
        }
        crate::limits::check_memory("num_envs", n as f64 * BYTES_PER_ENV, &format!("{n} envs"))?;
        if let Some(t) = num_threads {
            if t == 0 || t > MAX_THREADS {
                return Err(GimbalError::config(
                    "num_threads",
                    format!("must be in 1..={MAX_THREADS} (or None: all cores), got {t}"),
                ));
            }
        }
        cfg.validate()?;
        let shared = std::sync::Arc::new(cfg.clone());
        let envs = (0..n)
            .map(|i| Env::shared(shared.clone(), i as u64))
            .collect::<Result<Vec<_>>>()?;
        let obs_dim = envs[0].obs_dim();
        let workers = Workers::new(num_threads);
        Ok(Self {
            envs,
            obs_dim,
            mode,
            workers,
            stepped: vec![false; n],
        })
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.envs.len()
    }
    /// Never empty.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }
    /// Observation size.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    /// The autoreset mode.
    pub fn mode(&self) -> AutoReset {
        self.mode
    }
    /// Env `i`.
    pub fn env(&self, i: usize) -> &Env {
        &self.envs[i]
    }

    fn gather(&self, o: &mut OutputsMut<'_>) {
        let d = self.obs_dim;
        let stepped = &self.stepped;
        for (i, e) in self.envs.iter().enumerate() {
            o.gather_env(i, d, e, stepped[i]);
        }
    }

    /// Reset: with `seed`, env `i` is reset with `seed + i`; with `mask`, only the envs where it
    /// is true are reset (the others keep their state and observation).
    pub fn reset(&mut self, seed: Option<u64>, mask: Option<&[bool]>, out: &mut OutputsMut<'_>) -> Result<()> {
        out.check(self.envs.len(), self.obs_dim)?;
        let which = masked_envs(self.envs.len(), mask)?;
        let prepared = prepare_resets(&self.envs, &self.workers, &which, |i| {
            seed.map(|s| s.wrapping_add(i as u64))
        })?;
        apply_resets(&mut self.envs, &self.workers, prepared);
        self.stepped.fill(false);
        self.gather(out);
        out.has_final.fill(false);
        Ok(())
    }

    /// Reset with one seed per env: env `i` starts the first episode of `seeds[i]` (exactly that
    /// seed, as a single env reset with it), or its next episode where `seeds[i]` is `None`;
    /// with `mask`, only the envs where it is true are reset.
    pub fn reset_each(&mut self, seeds: &[Option<u64>], mask: Option<&[bool]>, out: &mut OutputsMut<'_>) -> Result<()> {
        out.check(self.envs.len(), self.obs_dim)?;
        let n = self.envs.len();
        if seeds.len() != n {
            return Err(GimbalError::Shape {
                what: "seeds".into(),
                expected: format!("{n} entries"),
                got: format!("{}", seeds.len()),
            });
        }
        let which = masked_envs(n, mask)?;
        let prepared = prepare_resets(&self.envs, &self.workers, &which, |i| seeds[i])?;
        apply_resets(&mut self.envs, &self.workers, prepared);
        self.stepped.fill(false);
        self.gather(out);
        out.has_final.fill(false);
        Ok(())
    }

    /// Step every env with `actions` (`n x 2`, row-major).
    pub fn step(&mut self, actions: &[f64], out: &mut OutputsMut<'_>) -> Result<()> {
        let n = self.envs.len();
        out.check(n, self.obs_dim)?;
        if actions.len() != 2 * n {
            return Err(GimbalError::Shape {
                what: "actions".into(),
                expected: format!("({n}, 2)"),
                got: format!("{} values", actions.len()),
            });
        }
        if let Some(k) = actions.iter().position(|a| !a.is_finite()) {
            return Err(GimbalError::non_finite(format!("actions[{}, {}]", k / 2, k % 2)));
        }
        if self.mode == AutoReset::Disabled {
            if let Some(i) = self.envs.iter().position(|e| e.needs_reset()) {
                return Err(GimbalError::config(
                    "reset_mask",
                    format!("env {i} has ended: reset it (reset(options={{'reset_mask': ...}})) before stepping"),
                ));
            }
        }
        let mode = self.mode;
        let d = self.obs_dim;
        for (s, e) in self.stepped.iter_mut().zip(&self.envs) {
            *s = mode != AutoReset::NextStep || !e.needs_reset();
        }
        let stepped = &self.stepped;
        // NEXT_STEP: the envs that ended last step reset now. Their resets are prepared before
        // anything changes, so that a failure leaves every env as it was.
        if stepped.iter().any(|s| !s) {
            let which: Vec<usize> = (0..n).filter(|i| !stepped[*i]).collect();
            let prepared = prepare_resets(&self.envs, &self.workers, &which, |_| None)?;
            apply_resets(&mut self.envs, &self.workers, prepared);
        }
        // cannot fail: the actions are finite and every stepped env is in an episode.
        // SAME_STEP resets the envs that end inside (see step_and_gather).
        let same_step = mode == AutoReset::SameStep;
        step_and_gather(&mut self.envs, &self.workers, stepped, actions, d, same_step, out)?;
        if same_step {
            // A reset that failed left its env ended, the step applied: report the first (by env
            // index; drawing it again gives the same error). With specs validated at load, every
            // sample is a valid plant.
            if let Some(e) = (0..n)
                .filter(|i| out.has_final[*i] && self.envs[*i].needs_reset())
                .find_map(|i| self.envs[i].prepare_reset(None).err())
            {
                return Err(e);
            }
        }
        Ok(())
    }
}
