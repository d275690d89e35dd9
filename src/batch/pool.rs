//! The engine: one generic pool of N envs (ARCHITECTURE.md §6, "The engine"), EnvPool-style.
//!
//! [`Pool::send`] queues the steps (or [`Pool::send_reset`] the resets) of some envs and returns at
//! once; the workers take the queued envs, run each env's task ([`super::task::run_task`]) into
//! its staging row and append its id to a completion queue; [`Pool::recv`] hands back the first
//! `k` envs that finished, in completion order, with their rows (`super::send`).
//!
//! Synchronous stepping is the case batch size = N: [`Pool::step`] (and [`Pool::reset`],
//! [`Pool::reset_each`]) is a `send` of every env and a `recv` of all of them in env order, run as
//! one fork-join pass of the calling thread and its workers that writes the caller's buffers
//! directly, the rows a `recv` would copy ([`super::task::run_all`]). The resets such a call
//! needs are prepared first, so that one that cannot be drawn refuses the call with every env as
//! it was. [`super::Batch`] is the synchronous face of a pool.
//!
//! Every env draws from its own counter-based streams (ARCHITECTURE.md §5) and is run by one
//! thread at a time, so its results are bitwise the same for any completion order, batch size,
//! thread count and way of stepping (`tests/golden/`).
//!
//! Closing ([`Pool::close`]) stops the workers after the envs each is running (microseconds) and
//! joins them; queued envs are dropped. Dropping a pool stops them without joining (see
//! `workers.rs` on forked children).

use std::sync::Arc;

use super::flight::{lock, Shared};
use super::kernel::{Kernel, LaneStore};
use super::task::{prepare_resets, run_all, Pending, Task};
use super::{AutoReset, OutputsMut, MAX_ENVS, MAX_THREADS};
use crate::error::{GimbalError, Result};
use crate::randomize::N_PLANT_PARAMS;
use crate::task::{Env, PreparedReset, ResetShared, TaskConfig};
use crate::workers::{Background, Workers};

/// The pool: N envs, their workers and the bookkeeping of which envs are in flight.
pub struct Pool {
    pub(super) shared: Arc<Shared>,
    pub(super) workers: Workers,
    /// The background job of `send`: `shared.drain()`.
    pub(super) drain: Background,
    pub(super) batch_size: usize,
    /// Env `i` was sent and not yet received.
    pub(super) in_flight: Vec<bool>,
    /// Env `i` is known to have been reset (it has a plant, which an env never loses): `send`
    /// reads the env itself, a line a worker wrote last on another core, only until then.
    pub(super) known_reset: Vec<bool>,
    pub(super) n_in_flight: usize,
    pub(super) closed: bool,
    /// The buffer of a synchronous call's prepared resets (empty between calls; `task.rs`'s
    /// `prepare_resets`).
    pub(super) prepared: Vec<PreparedReset>,
    /// The buffer of a step's list of the envs that ended, reused from step to step.
    ended: Vec<usize>,
}

/// The most prepared resets whose buffer a pool keeps between calls (a few MB; a larger one, of
/// a reset of more envs, is freed after its call).
const KEPT_PREPARED: usize = 4096;

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pool")
            .field("n", &self.len())
            .field("batch_size", &self.batch_size)
            .field("threads", &self.workers.threads())
            .field("in_flight", &self.n_in_flight)
            .finish()
    }
}

impl Pool {
    /// `n` envs of `cfg`, `recv` handing back `batch_size` of them; `num_threads` workers
    /// (`None`: the available cores, at most `n`), started now.
    pub fn new(
        cfg: &TaskConfig,
        n: usize,
        batch_size: usize,
        mode: AutoReset,
        num_threads: Option<usize>,
    ) -> Result<Self> {
        Self::with_kernel(cfg, n, batch_size, mode, num_threads, Kernel::Auto)
    }

    /// [`Pool::new`] stepped by `kernel`.
    pub fn with_kernel(
        cfg: &TaskConfig,
        n: usize,
        batch_size: usize,
        mode: AutoReset,
        num_threads: Option<usize>,
        kernel: Kernel,
    ) -> Result<Self> {
        check_threads(num_threads)?;
        let threads = num_threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |p| p.get()).min(n));
        let pool = Self::build(cfg, n, batch_size, mode, threads, kernel)?;
        if !pool.workers.start_all() {
            return Err(GimbalError::config("num_threads", "cannot start the worker threads"));
        }
        Ok(pool)
    }

    /// `n` envs of `cfg` in a pool of `threads` threads whose workers start when a call first
    /// needs them (the synchronous batch: the caller and `threads - 1` workers step it).
    pub(super) fn build(
        cfg: &TaskConfig,
        n: usize,
        batch_size: usize,
        mode: AutoReset,
        threads: usize,
        kernel: Kernel,
    ) -> Result<Self> {
        if n == 0 || n > MAX_ENVS {
            return Err(GimbalError::config(
                "num_envs",
                format!("must be in 1..={MAX_ENVS}, got {n}"),
            ));
        }
        if batch_size == 0 || batch_size > n {
            return Err(GimbalError::config(
                "batch_size",
                format!("must be in 1..=num_envs ({n}), got {batch_size}"),
            ));
        }
        crate::limits::check_memory("num_envs", n as f64 * super::BYTES_PER_ENV, &format!("{n} envs"))?;
        // one configuration for every env, validated once
        cfg.validate()?;
        let shared_cfg = Arc::new(cfg.clone());
        let resets = Arc::new(ResetShared::new(cfg));
        let envs = (0..n)
            .map(|i| Env::shared(shared_cfg.clone(), resets.clone(), i as u64))
            .collect::<Result<Vec<_>>>()?;
        let lanes = LaneStore::new(cfg, &envs[0], n, kernel);
        let shared = Arc::new(Shared::new(envs, mode, threads, lanes));
        let sh = Arc::clone(&shared);
        Ok(Self {
            shared,
            workers: Workers::new(Some(threads)),
            drain: Arc::new(move || sh.drain()),
            batch_size,
            in_flight: vec![false; n],
            known_reset: vec![false; n],
            n_in_flight: 0,
            closed: false,
            prepared: Vec::new(),
            ended: Vec::new(),
        })
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.in_flight.len()
    }
    /// Never empty.
    pub fn is_empty(&self) -> bool {
        self.in_flight.is_empty()
    }
    /// Observation size.
    pub fn obs_dim(&self) -> usize {
        self.shared.obs_dim
    }
    /// The autoreset mode.
    pub fn mode(&self) -> AutoReset {
        self.shared.mode
    }
    /// How many envs [`Pool::recv`] hands back.
    pub fn batch_size(&self) -> usize {
        self.batch_size
    }
    /// The threads: of a synchronous call the caller and `num_threads - 1` workers, of the
    /// background work `num_threads` workers.
    pub fn num_threads(&self) -> usize {
        self.workers.threads()
    }
    /// The kernel that steps it: `Simd` or `Scalar` (see [`super::Batch::kernel`]).
    pub fn kernel(&self) -> Kernel {
        if self.shared.lanes.is_some() {
            Kernel::Simd
        } else {
            Kernel::Scalar
        }
    }
    /// The env-steps that the SIMD kernel's lanes have taken (the others stepped in the scalar
    /// code: resets, envs off the lanes' path, the asynchronous calls); 0 for the scalar kernel.
    pub fn lane_steps(&self) -> u64 {
        self.shared.lanes.as_ref().map_or(0, LaneStore::steps)
    }
    /// Envs sent and not yet received.
    pub fn in_flight(&self) -> usize {
        self.n_in_flight
    }
    /// Whether env `i` is in flight.
    pub fn is_in_flight(&self, i: usize) -> bool {
        self.in_flight.get(i).copied().unwrap_or(false)
    }
    /// Envs finished and waiting to be received.
    pub fn ready(&self) -> usize {
        lock(&self.shared.queues).done.len()
    }
    /// Whether the pool is closed.
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    pub(super) fn check_open(&self, what: &str) -> Result<()> {
        if self.closed {
            return Err(GimbalError::config(what, "the vector env is closed"));
        }
        Ok(())
    }

    /// Env `i` if it is not in flight (`None` if it is, or out of range).
    pub fn env(&self, i: usize) -> Option<&Env> {
        // SAFETY: env `i` is not in flight, so the caller (`&self`) owns it
        #[allow(unsafe_code)]
        (i < self.len() && !self.in_flight[i]).then(|| unsafe { self.shared.env(i) })
    }

    /// Env `i`'s row of query `q` of the field table ([`super::fields::QUERIES`]: the episode
    /// key, the plant parameters; [`super::outputs::query_row`]), read without writing the SIMD
    /// kernel's lane back into the env (what a query reads is kept current in the env itself:
    /// the episode's key and its plant's configuration), so that a query of every env costs a
    /// read per env. An error for an env out of range or in flight; `Ok(None)` where `q` is not
    /// a query.
    pub fn query_row(&self, q: &super::fields::Field, i: usize) -> Result<Option<super::outputs::QueryRow>> {
        self.check_env(i)?;
        // SAFETY: env `i` is not in flight (checked), so the caller (`&self`) owns it
        #[allow(unsafe_code)]
        Ok(super::outputs::query_row(q, unsafe { self.shared.env_as_is(i) }))
    }

    /// `f` of env `i`, which must not be in flight.
    pub fn with_env<T>(&self, i: usize, f: impl FnOnce(&Env) -> T) -> Result<T> {
        self.check_env(i)?;
        self.env(i).map(f).ok_or_else(|| in_flight_error(i))
    }

    /// Env `i` is in range and not in flight.
    fn check_env(&self, i: usize) -> Result<()> {
        let n = self.len();
        if i >= n {
            return Err(GimbalError::config(
                "env_id",
                format!("env index {i} out of range (num_envs = {n})"),
            ));
        }
        if self.in_flight[i] {
            return Err(in_flight_error(i));
        }
        Ok(())
    }

    fn check_idle(&self, what: &str) -> Result<()> {
        self.check_open(what)?;
        if self.n_in_flight > 0 {
            return Err(GimbalError::config(
                what,
                format!(
                    "{} envs are in flight (sent, not yet received): recv() them before a synchronous {what}()",
                    self.n_in_flight
                ),
            ));
        }
        Ok(())
    }

    /// The synchronous call: prepare the resets of the envs `which` (`seed(i)`, `plant_params`
    /// as [`Pool::reset_each_with`]), then run `task(i)` on every env, rows in env order.
    /// Refused, with every env as it was, when a reset cannot be prepared.
    fn run_sync(
        &mut self,
        which: &[usize],
        seed: impl Fn(usize) -> Option<u64> + Sync,
        plant_params: Option<&[f64]>,
        task: impl Fn(usize) -> Task + Sync,
        out: &mut OutputsMut<'_>,
    ) -> Result<()> {
        let (mode, d) = (self.mode(), self.obs_dim());
        // SAFETY: nothing is in flight (checked by every caller) and `&mut self` is held
        #[allow(unsafe_code)]
        let envs = unsafe { self.shared.envs_mut() };
        let mut prepared = std::mem::take(&mut self.prepared);
        let outcome = prepare_resets(envs, &self.workers, which, seed, plant_params, &mut prepared).and_then(|()| {
            let mut pending = Pending::new(which, &mut prepared);
            run_all(
                envs,
                &mut pending,
                &self.workers,
                mode,
                &task,
                out,
                d,
                self.shared.lanes.as_ref(),
            )
        });
        prepared.clear();
        // (kept for the next call, up to a few thousand resets' worth)
        if prepared.capacity() <= KEPT_PREPARED {
            self.prepared = prepared;
        }
        outcome
    }

    fn reset_with(
        &mut self,
        seed: impl Fn(usize) -> Option<u64> + Sync,
        mask: Option<&[bool]>,
        plant_params: Option<&[f64]>,
        out: &mut OutputsMut<'_>,
    ) -> Result<()> {
        let n = self.len();
        self.check_idle("reset")?;
        out.check(n, self.obs_dim())?;
        let which = super::masked_envs(n, mask)?;
        if let Some(p) = plant_params {
            check_plant_params(p, n)?;
        }
        let selected = |i: usize| mask.is_none_or(|m| m[i]);
        self.run_sync(
            &which,
            &seed,
            plant_params,
            |i| if selected(i) { Task::Reset(seed(i)) } else { Task::Keep },
            out,
        )
    }

    /// Reset: with `seed`, env `i` is reset with `seed + i`; with `mask`, only the envs where it
    /// is true are reset (the others keep their state and observation; their rows are as after
    /// a reset). Refused while envs are in flight.
    pub fn reset(&mut self, seed: Option<u64>, mask: Option<&[bool]>, out: &mut OutputsMut<'_>) -> Result<()> {
        self.reset_with(|i| seed.map(|s| s.wrapping_add(i as u64)), mask, None, out)
    }

    /// Reset with one seed per env: env `i` starts the first episode of `seeds[i]` (exactly that
    /// seed, as a single env reset with it), or its next episode where `seeds[i]` is `None`;
    /// with `mask`, only the envs where it is true are reset.
    pub fn reset_each(&mut self, seeds: &[Option<u64>], mask: Option<&[bool]>, out: &mut OutputsMut<'_>) -> Result<()> {
        self.reset_each_with(seeds, mask, None, out)
    }

    /// [`Pool::reset_each`], with plant parameters set over the sampled plants of the envs it
    /// resets: `plant_params` holds `n x N_PLANT_PARAMS` values, row `i` env `i`'s in the order of
    /// [`crate::randomize::PLANT_PARAMS`], NaN keeping the sampled value (rows of envs `mask`
    /// leaves alone are ignored). A value the spec would refuse, or one that makes an invalid
    /// plant, refuses the reset with every env as it was, naming the env and the parameter.
    pub fn reset_each_with(
        &mut self,
        seeds: &[Option<u64>],
        mask: Option<&[bool]>,
        plant_params: Option<&[f64]>,
        out: &mut OutputsMut<'_>,
    ) -> Result<()> {
        if seeds.len() != self.len() {
            return Err(GimbalError::Shape {
                what: "seeds".into(),
                expected: format!("{} entries", self.len()),
                got: format!("{}", seeds.len()),
            });
        }
        self.reset_with(|i| seeds[i], mask, plant_params, out)
    }

    /// Step every env with `actions` (`n x 2`, row-major), rows in env order. An env that has
    /// ended (NEXT_STEP) is reset instead; under SAME_STEP an env that ends is reset in the same
    /// step, its final observation kept in `final_obs` (see `super::task` for a reset that
    /// fails). Refused while envs are in flight.
    pub fn step(&mut self, actions: &[f64], out: &mut OutputsMut<'_>) -> Result<()> {
        let n = self.len();
        self.check_idle("step")?;
        out.check(n, self.obs_dim())?;
        if actions.len() != 2 * n {
            return Err(GimbalError::Shape {
                what: "actions".into(),
                expected: format!("({n}, 2)"),
                got: format!("{} values", actions.len()),
            });
        }
        // SAFETY: nothing is in flight and `&self` is held
        #[allow(unsafe_code)]
        let ended = |i: usize| unsafe { self.shared.env_as_is(i) }.needs_reset();
        // (an env that ended is reset by this step, NEXT_STEP: its action is ignored)
        let disabled = self.mode() == AutoReset::Disabled;
        let actions = super::actions::step_actions(actions, |i| !disabled && ended(i))?;
        if disabled {
            if let Some(i) = (0..n).find(|i| ended(*i)) {
                return Err(ended_error(i));
            }
        }
        // the envs that ended reset now, their resets prepared before anything changes
        // (a buffer the pool keeps: a step allocates nothing)
        let mut which = std::mem::take(&mut self.ended);
        which.clear();
        if self.mode() != AutoReset::Disabled {
            which.extend((0..n).filter(|i| ended(*i)));
        }
        let outcome = self.run_sync(
            &which,
            |_| None,
            None,
            |i| Task::Step([actions[2 * i], actions[2 * i + 1]]),
            out,
        );
        self.ended = which;
        outcome
    }

    /// Stop the workers (each after the envs it is running) and join them; queued envs are
    /// dropped and stay in flight. Idempotent.
    pub fn close(&mut self) {
        self.shared.close();
        self.workers.close();
        self.closed = true;
    }
}

/// Dropping stops the workers after the envs they are running, without joining them (they hold
/// the shared state while they run; `workers.rs` on forked children).
impl Drop for Pool {
    fn drop(&mut self) {
        self.shared.close();
    }
}

fn in_flight_error(i: usize) -> GimbalError {
    GimbalError::config(
        "env_id",
        format!("env {i} is in flight (sent, not yet received): recv() it first"),
    )
}

/// `plant_params` holds a row of `N_PLANT_PARAMS` values per env of `n`.
fn check_plant_params(p: &[f64], n: usize) -> Result<()> {
    let k = N_PLANT_PARAMS;
    if p.len() != n * k {
        return Err(GimbalError::Shape {
            what: "plant_params".into(),
            expected: format!("({n}, {k})"),
            got: format!("{} values", p.len()),
        });
    }
    Ok(())
}

fn check_threads(num_threads: Option<usize>) -> Result<()> {
    match num_threads {
        Some(t) if t == 0 || t > MAX_THREADS => Err(GimbalError::config(
            "num_threads",
            format!("must be in 1..={MAX_THREADS} (or None: all cores), got {t}"),
        )),
        _ => Ok(()),
    }
}

/// The error of a step of env `i`, which has ended, under DISABLED.
pub(super) fn ended_error(i: usize) -> GimbalError {
    GimbalError::Ended { env: i }
}

/// The synchronous face: `n` envs of `cfg` stepped together, `num_threads` the threads that step
/// it, the calling thread included (`Some(1)`: the calling thread only; `None`: rayon's default
/// count, `RAYON_NUM_THREADS` or all cores).
pub(super) fn batch(
    cfg: &TaskConfig,
    n: usize,
    mode: AutoReset,
    num_threads: Option<usize>,
    kernel: Kernel,
) -> Result<Pool> {
    check_threads(num_threads)?;
    let threads = num_threads.unwrap_or_else(crate::workers::default_threads);
    Pool::build(cfg, n, n.max(1), mode, threads, kernel)
}
