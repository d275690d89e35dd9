//! EnvPool-style asynchronous stepping: N envs stepped by worker threads in the background while
//! the caller computes the next actions (ARCHITECTURE.md §6, "The async pool").
//!
//! [`Pool::send`] queues the steps (or [`Pool::send_reset`] the resets) of some envs and returns at
//! once; worker threads take the queued envs, step them and append their ids to a completion
//! queue; [`Pool::recv`] hands back the first `k` envs that finished, in completion order, with
//! their rows of the output buffers. Every env draws from its own counter-based streams
//! (ARCHITECTURE.md §5) and is stepped by one thread at a time, so its results are bitwise those
//! of [`super::Batch`] for any completion order, batch size or thread count.
//!
//! The synchronous calls ([`Pool::reset`], [`Pool::reset_each`], [`Pool::step`]) send every env
//! (or the masked ones) and wait for all of them, returning rows in env order: they equal
//! [`super::Batch`]'s, row for row.
//!
//! Closing ([`Pool::close`], or dropping the pool) stops the workers after the env each is
//! stepping (microseconds) and joins them; queued envs are dropped.

use std::collections::VecDeque;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::fields::{batch_fields, Width};
use super::{AutoReset, Outputs, OutputsMut, MAX_ENVS, MAX_THREADS};
use crate::error::{GimbalError, Result};
use crate::task::{Env, TaskConfig, N_TERMS};

/// The most envs a worker takes from the queue at once (fewer when the queue is short, so that
/// every worker gets a share).
const CHUNK: usize = 64;

/// What a worker does with an env.
#[derive(Clone, Copy, Debug)]
enum Task {
    /// Reset (`Some(seed)`: the first episode of that seed; `None`: the next episode).
    Reset(Option<u64>),
    /// Step with this action (under NEXT_STEP an env that ended resets instead).
    Step([f64; 2]),
}

/// One env with its task and its output row.
struct Slot {
    env: Env,
    task: Task,
    /// The env's row (a one-env buffer) after its last task.
    out: Outputs,
    /// The last task's error (the env is then as it was before the task, see [`run`]).
    error: Option<GimbalError>,
}

/// The queues, under one mutex.
struct Queues {
    /// Envs waiting for a worker, in send order.
    todo: VecDeque<usize>,
    /// Envs whose task is done, in completion order.
    done: VecDeque<usize>,
    closed: bool,
    threads: usize,
}

struct Shared {
    slots: Vec<Mutex<Slot>>,
    queues: Mutex<Queues>,
    /// Signals work (or closing) to the workers.
    work: Condvar,
    /// Signals completions to the caller.
    finished: Condvar,
    mode: AutoReset,
    obs_dim: usize,
}

/// A lock that ignores poisoning: no panic is possible while one is held (the tasks run under
/// `catch_unwind`), and a slot is consistent between tasks.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Env row `i` of `o` from `env`, as [`super::Batch`] gathers it after a step (`stepped`) or a
/// reset.
fn gather(o: &mut OutputsMut<'_>, i: usize, d: usize, env: &Env, stepped: bool) {
    o.obs[i * d..(i + 1) * d].copy_from_slice(env.obs());
    o.stepped[i] = stepped;
    o.gather_step(i, d, env, stepped);
    o.terminated[i] = false;
    o.has_final[i] = false;
}

macro_rules! copy_row {
    ($($name:ident: $ty:ty, $width:expr, $info:expr, $src:ident, $doc:literal;)*) => {
        /// Row 0 of the one-env buffer `src` into row `j` of `dst`, every field of the table.
        fn copy_row(src: &Outputs, dst: &mut OutputsMut<'_>, j: usize, d: usize) {
            $(
                let w = $width.per_env(d);
                dst.$name[j * w..(j + 1) * w].copy_from_slice(&src.$name[..w]);
            )*
        }
    };
}
batch_fields!(copy_row);

/// The slot's task, exactly as [`super::Batch`] treats one env: a reset; or a step, which under
/// NEXT_STEP resets an env that ended instead, and under SAME_STEP resets an env that ends after
/// keeping its final observation. A reset that fails leaves the env as it was (it is prepared
/// first); under SAME_STEP the step then stays applied, as in the batch.
fn run(slot: &mut Slot, mode: AutoReset, d: usize) -> Result<()> {
    let Slot { env, task, out, .. } = slot;
    let mut o = out.view();
    match *task {
        Task::Reset(seed) => {
            let p = env.prepare_reset(seed)?;
            env.apply_reset(p);
            gather(&mut o, 0, d, env, false);
        }
        Task::Step(action) => {
            let stepped = mode != AutoReset::NextStep || !env.needs_reset();
            if stepped {
                env.step(action)?;
            } else {
                let p = env.prepare_reset(None)?;
                env.apply_reset(p);
            }
            gather(&mut o, 0, d, env, stepped);
            if mode == AutoReset::SameStep && o.truncated[0] {
                o.final_obs.copy_from_slice(env.obs());
                o.has_final[0] = true;
                let p = env.prepare_reset(None)?;
                env.apply_reset(p);
                o.obs.copy_from_slice(env.obs());
            }
        }
    }
    Ok(())
}

fn worker(sh: &Shared) {
    let mut mine: Vec<usize> = Vec::with_capacity(CHUNK);
    loop {
        {
            let mut q = lock(&sh.queues);
            while q.todo.is_empty() && !q.closed {
                q = sh.work.wait(q).unwrap_or_else(std::sync::PoisonError::into_inner);
            }
            if q.closed {
                return;
            }
            let take = q.todo.len().div_ceil(q.threads).clamp(1, CHUNK);
            mine.extend(q.todo.drain(..take));
        }
        for &i in &mine {
            let mut s = lock(&sh.slots[i]);
            let outcome = catch_unwind(AssertUnwindSafe(|| run(&mut s, sh.mode, sh.obs_dim)));
            s.error = match outcome {
                Ok(r) => r.err(),
                Err(_) => Some(GimbalError::config(
                    "env",
                    format!("internal error: env {i} panicked while stepping (please report this)"),
                )),
            };
        }
        lock(&sh.queues).done.extend(mine.drain(..));
        sh.finished.notify_all();
    }
}

/// The pool: N envs, their worker threads and the bookkeeping of which envs are in flight.
pub struct Pool {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    batch_size: usize,
    /// Env `i` was sent and not yet received.
    in_flight: Vec<bool>,
    n_in_flight: usize,
    /// Env `i` has been sent a reset (a step before the first reset is refused).
    started: Vec<bool>,
    closed: bool,
}

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pool")
            .field("n", &self.in_flight.len())
            .field("batch_size", &self.batch_size)
            .field("threads", &self.workers.len())
            .field("in_flight", &self.n_in_flight)
            .finish()
    }
}

impl Pool {
    /// `n` envs of `cfg`, `recv` handing back `batch_size` of them; `num_threads` workers
    /// (`None`: the available cores, at most `n`).
    pub fn new(
        cfg: &TaskConfig,
        n: usize,
        batch_size: usize,
        mode: AutoReset,
        num_threads: Option<usize>,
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
        let threads = match num_threads {
            Some(t) if t == 0 || t > MAX_THREADS => {
                return Err(GimbalError::config(
                    "num_threads",
                    format!("must be in 1..={MAX_THREADS} (or None: all cores), got {t}"),
                ))
            }
            Some(t) => t,
            None => std::thread::available_parallelism().map_or(1, |p| p.get()).min(n),
        };
        // one configuration for every env, validated once (as the batch does)
        cfg.validate()?;
        let shared_cfg = Arc::new(cfg.clone());
        let envs = (0..n)
            .map(|i| Env::shared(shared_cfg.clone(), i as u64))
            .collect::<Result<Vec<_>>>()?;
        let obs_dim = envs[0].obs_dim();
        let slots = envs
            .into_iter()
            .map(|env| {
                Mutex::new(Slot {
                    env,
                    task: Task::Reset(None),
                    out: Outputs::new(1, obs_dim),
                    error: None,
                })
            })
            .collect();
        let shared = Arc::new(Shared {
            slots,
            queues: Mutex::new(Queues {
                todo: VecDeque::with_capacity(n),
                done: VecDeque::with_capacity(n),
                closed: false,
                threads,
            }),
            work: Condvar::new(),
            finished: Condvar::new(),
            mode,
            obs_dim,
        });
        let mut pool = Self {
            shared,
            workers: Vec::with_capacity(threads),
            batch_size,
            in_flight: vec![false; n],
            n_in_flight: 0,
            started: vec![false; n],
            closed: false,
        };
        for k in 0..threads {
            let sh = Arc::clone(&pool.shared);
            let spawned = std::thread::Builder::new()
                .name(format!("gimbal-pool-{k}"))
                .spawn(move || worker(&sh));
            match spawned {
                Ok(h) => pool.workers.push(h),
                // (dropping the pool joins the workers started so far)
                Err(e) => {
                    return Err(GimbalError::config(
                        "num_threads",
                        format!("cannot start a worker thread: {e}"),
                    ))
                }
            }
        }
        Ok(pool)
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
    /// Worker threads.
    pub fn num_threads(&self) -> usize {
        self.workers.len()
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

    fn check_open(&self, what: &str) -> Result<()> {
        if self.closed {
            return Err(GimbalError::config(what, "the vector env is closed"));
        }
        Ok(())
    }

    /// `f` of env `i`, which must not be in flight.
    pub fn with_env<T>(&self, i: usize, f: impl FnOnce(&Env) -> T) -> Result<T> {
        let n = self.len();
        if i >= n {
            return Err(GimbalError::config(
                "env_id",
                format!("env index {i} out of range (num_envs = {n})"),
            ));
        }
        if self.in_flight[i] {
            return Err(GimbalError::config(
                "env_id",
                format!("env {i} is in flight (sent, not yet received): recv() it first"),
            ));
        }
        Ok(f(&lock(&self.shared.slots[i]).env))
    }

    /// Check `ids` (in range, distinct, not in flight) and the actions for them; nothing changes.
    fn check_send(&self, ids: &[usize], actions: Option<&[f64]>, require_started: bool) -> Result<()> {
        self.check_open("send")?;
        let n = self.len();
        if ids.is_empty() {
            return Err(GimbalError::config("env_ids", "no env ids given"));
        }
        let mut seen = vec![false; n];
        for (k, &i) in ids.iter().enumerate() {
            if i >= n {
                return Err(GimbalError::config(
                    "env_ids",
                    format!("env_ids[{k}] = {i} is out of range (num_envs = {n})"),
                ));
            }
            if seen[i] {
                return Err(GimbalError::config(
                    "env_ids",
                    format!("env {i} appears twice (env_ids[{k}])"),
                ));
            }
            seen[i] = true;
            if self.in_flight[i] {
                return Err(GimbalError::config(
                    "env_ids",
                    format!("env {i} is already in flight (sent, not yet received): recv() it before sending it again"),
                ));
            }
        }
        let Some(actions) = actions else { return Ok(()) };
        if actions.len() != 2 * ids.len() {
            return Err(GimbalError::Shape {
                what: "actions".into(),
                expected: format!("({}, 2) (one row per env id)", ids.len()),
                got: format!("{} values", actions.len()),
            });
        }
        if let Some(k) = actions.iter().position(|a| !a.is_finite()) {
            return Err(GimbalError::non_finite(format!("actions[{}, {}]", k / 2, k % 2)));
        }
        for &i in ids {
            if require_started && !self.started[i] {
                return Err(GimbalError::config(
                    "env_ids",
                    format!("env {i} has not been reset: call reset() or async_reset() before sending it actions"),
                ));
            }
            if self.mode() == AutoReset::Disabled && lock(&self.shared.slots[i]).env.needs_reset() {
                return Err(GimbalError::config(
                    "reset_mask",
                    format!("env {i} has ended: reset it (reset(options={{'reset_mask': ...}})) before stepping"),
                ));
            }
        }
        Ok(())
    }

    /// Queue `tasks` (checked) for `ids`.
    fn submit(&mut self, ids: &[usize], task: impl Fn(usize) -> Task) {
        for (k, &i) in ids.iter().enumerate() {
            lock(&self.shared.slots[i]).task = task(k);
            self.in_flight[i] = true;
            if matches!(task(k), Task::Reset(_)) {
                self.started[i] = true;
            }
        }
        self.n_in_flight += ids.len();
        lock(&self.shared.queues).todo.extend(ids.iter().copied());
        self.shared.work.notify_all();
    }

    /// Queue steps of the envs `ids` with `actions` (`ids.len() x 2`, row-major) and return at
    /// once. Refused, with nothing sent, for ids out of range, repeated or in flight, actions of
    /// another size or not finite, an env never reset, or (DISABLED) an env that ended.
    pub fn send(&mut self, ids: &[usize], actions: &[f64]) -> Result<()> {
        self.check_send(ids, Some(actions), true)?;
        self.submit(ids, |k| Task::Step([actions[2 * k], actions[2 * k + 1]]));
        Ok(())
    }

    /// Queue resets of the envs `ids`, env `ids[k]` with `seeds[k]` (`None`: its next episode).
    pub fn send_reset(&mut self, ids: &[usize], seeds: &[Option<u64>]) -> Result<()> {
        self.check_send(ids, None, false)?;
        if seeds.len() != ids.len() {
            return Err(GimbalError::Shape {
                what: "seeds".into(),
                expected: format!("{} entries (one per env id)", ids.len()),
                got: format!("{}", seeds.len()),
            });
        }
        self.submit(ids, |k| Task::Reset(seeds[k]));
        Ok(())
    }

    /// Check that `k` envs can be received: the pool is open and at least `k` envs are in flight
    /// (otherwise a wait would never end).
    pub fn check_recv(&self, k: usize) -> Result<()> {
        self.check_open("recv")?;
        if self.n_in_flight == 0 {
            return Err(GimbalError::config(
                "recv",
                "no env is in flight: send() actions (or async_reset()) before recv()",
            ));
        }
        if k > self.n_in_flight {
            return Err(GimbalError::config(
                "recv",
                format!(
                    "only {} envs are in flight, fewer than the {k} that recv() waits for: send() more first",
                    self.n_in_flight
                ),
            ));
        }
        Ok(())
    }

    /// Wait up to `timeout` for `k` envs to have finished; whether they have (callers that must
    /// stay interruptible wait in short slices).
    pub fn wait_ready(&self, k: usize, timeout: Duration) -> bool {
        self.wait_until(timeout, |done| done.len() >= k)
    }

    /// Wait up to `timeout` (or until the pool closes) for `ready` of the completion queue;
    /// whether it holds.
    fn wait_until(&self, timeout: Duration, ready: impl Fn(&std::collections::VecDeque<usize>) -> bool) -> bool {
        let deadline = Instant::now() + timeout;
        let mut q = lock(&self.shared.queues);
        while !ready(&q.done) && !q.closed {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            q = match self.shared.finished.wait_timeout(q, deadline - now) {
                Ok((g, _)) => g,
                Err(p) => p.into_inner().0,
            };
        }
        ready(&q.done)
    }

    /// The first `k` envs that finished, in completion order: their ids into `ids` and their
    /// rows into rows `0..k` of `out` (sized for all envs), waiting for them. They are no longer
    /// in flight. If an env's task failed (a reset that could not be drawn), that env is
    /// dropped from flight unchanged, the error returned, and the others stay ready.
    pub fn recv(&mut self, k: usize, out: &mut OutputsMut<'_>, ids: &mut Vec<usize>) -> Result<()> {
        out.check(self.len(), self.obs_dim())?;
        self.check_recv(k)?;
        while !self.wait_ready(k, Duration::from_secs(3600)) {}
        let taken: Vec<usize> = {
            let mut q = lock(&self.shared.queues);
            q.done.drain(..k).collect()
        };
        self.take(taken, out, ids, |j, _| j)
    }

    /// Check that `ids` can be received by [`Pool::recv_ids`]: the pool is open and every id is
    /// in range, distinct and in flight.
    pub fn check_recv_ids(&self, ids: &[usize]) -> Result<()> {
        self.check_open("recv")?;
        let mut seen = vec![false; self.len()];
        for &i in ids {
            if i >= self.len() {
                return Err(GimbalError::config(
                    "env_ids",
                    format!("env {i} is out of range (num_envs = {})", self.len()),
                ));
            }
            if std::mem::replace(&mut seen[i], true) {
                return Err(GimbalError::config("env_ids", format!("env {i} is listed twice")));
            }
            if !self.in_flight[i] {
                return Err(GimbalError::config(
                    "recv",
                    format!("env {i} is not in flight: send() it before receiving it"),
                ));
            }
        }
        Ok(())
    }

    /// Wait up to `timeout` for every env of `ids` (distinct) to have finished; whether they
    /// have.
    pub fn wait_ids(&self, ids: &[usize], timeout: Duration) -> bool {
        let mut wanted = vec![false; self.len()];
        for &i in ids {
            wanted[i] = true;
        }
        self.wait_until(timeout, |done| done.iter().filter(|&&i| wanted[i]).count() == ids.len())
    }

    /// The envs `ids` (checked by [`Pool::check_recv_ids`]), waiting for them: env `ids[j]`'s
    /// row into row `j` of `out`; the other finished envs stay ready, in their order. Errors as
    /// [`Pool::recv`].
    pub fn recv_ids(&mut self, ids: &[usize], out: &mut OutputsMut<'_>) -> Result<()> {
        out.check(self.len(), self.obs_dim())?;
        self.check_recv_ids(ids)?;
        while !self.wait_ids(ids, Duration::from_secs(3600)) {
            self.check_open("recv")?;
        }
        let mut wanted = vec![false; self.len()];
        for &i in ids {
            wanted[i] = true;
        }
        lock(&self.shared.queues).done.retain(|&i| !wanted[i]);
        let mut got = Vec::with_capacity(ids.len());
        self.take(ids.to_vec(), out, &mut got, |j, _| j)
    }

    /// Mark `taken` received and copy their rows to `out` (row `row(j, id)`), or, if any failed,
    /// put the good ones back at the front of the completion queue and return the first error.
    fn take(
        &mut self,
        taken: Vec<usize>,
        out: &mut OutputsMut<'_>,
        ids: &mut Vec<usize>,
        row: impl Fn(usize, usize) -> usize,
    ) -> Result<()> {
        let d = self.obs_dim();
        let mut first_error = None;
        let mut good = Vec::with_capacity(taken.len());
        for &i in &taken {
            let mut s = lock(&self.shared.slots[i]);
            match s.error.take() {
                Some(e) => {
                    self.in_flight[i] = false;
                    self.n_in_flight -= 1;
                    if first_error.is_none() {
                        first_error = Some(GimbalError::config(format!("env {i}"), e.to_string()));
                    }
                }
                None => good.push(i),
            }
        }
        if let Some(e) = first_error {
            let mut q = lock(&self.shared.queues);
            for &i in good.iter().rev() {
                q.done.push_front(i);
            }
            return Err(e);
        }
        ids.clear();
        for (j, &i) in taken.iter().enumerate() {
            copy_row(&lock(&self.shared.slots[i]).out, out, row(j, i), d);
            self.in_flight[i] = false;
        }
        self.n_in_flight -= taken.len();
        ids.extend_from_slice(&taken);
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

    /// Run the checked `ids`'s queued tasks to the end and write their rows in env order; the
    /// error of the lowest env id if one failed (the others then stand as they finished).
    fn finish_all(&mut self, ids: &[usize], out: &mut OutputsMut<'_>) -> Result<()> {
        while !self.wait_ready(ids.len(), Duration::from_secs(3600)) {}
        let mut taken: Vec<usize> = lock(&self.shared.queues).done.drain(..).collect();
        taken.sort_unstable();
        let mut got = Vec::new();
        let r = self.take(taken, out, &mut got, |_, i| i);
        if r.is_err() {
            // a synchronous call hands back everything: drop the good ones from flight too
            let rest: Vec<usize> = lock(&self.shared.queues).done.drain(..).collect();
            for i in rest {
                self.in_flight[i] = false;
                self.n_in_flight -= 1;
            }
        }
        r
    }

    fn reset_with(&mut self, seeds: &[Option<u64>], mask: Option<&[bool]>, out: &mut OutputsMut<'_>) -> Result<()> {
        let n = self.len();
        out.check(n, self.obs_dim())?;
        self.check_idle("reset")?;
        let which = super::masked_envs(n, mask)?;
        if which.is_empty() {
            return Err(GimbalError::config("reset_mask", "no env selected"));
        }
        self.submit(&which, |k| Task::Reset(seeds[which[k]]));
        self.finish_all(&which, out)?;
        let d = self.obs_dim();
        for i in (0..n).filter(|i| !mask.is_none_or(|m| m[*i])) {
            gather(out, i, d, &lock(&self.shared.slots[i]).env, false);
        }
        Ok(())
    }

    /// As [`super::Batch::reset`]: every env (or those where `mask` is true) reset, env `i`
    /// with `seed + i`; waits for them. Refused while envs are in flight.
    pub fn reset(&mut self, seed: Option<u64>, mask: Option<&[bool]>, out: &mut OutputsMut<'_>) -> Result<()> {
        let seeds: Vec<Option<u64>> = (0..self.len())
            .map(|i| seed.map(|s| s.wrapping_add(i as u64)))
            .collect();
        self.reset_with(&seeds, mask, out)
    }

    /// As [`super::Batch::reset_each`]: env `i` reset with `seeds[i]`.
    pub fn reset_each(&mut self, seeds: &[Option<u64>], mask: Option<&[bool]>, out: &mut OutputsMut<'_>) -> Result<()> {
        if seeds.len() != self.len() {
            return Err(GimbalError::Shape {
                what: "seeds".into(),
                expected: format!("{} entries", self.len()),
                got: format!("{}", seeds.len()),
            });
        }
        self.reset_with(seeds, mask, out)
    }

    /// As [`super::Batch::step`]: every env stepped with `actions` (`n x 2`), rows in env order;
    /// waits for them. Refused while envs are in flight.
    pub fn step(&mut self, actions: &[f64], out: &mut OutputsMut<'_>) -> Result<()> {
        let n = self.len();
        out.check(n, self.obs_dim())?;
        self.check_idle("step")?;
        let ids: Vec<usize> = (0..n).collect();
        // (as the batch, a step before the first reset resets under NEXT_STEP)
        self.check_send(&ids, Some(actions), false)?;
        self.submit(&ids, |k| Task::Step([actions[2 * k], actions[2 * k + 1]]));
        self.finish_all(&ids, out)
    }

    /// Stop the workers (each after the env it is stepping) and join them; queued envs are
    /// dropped and stay in flight. Idempotent; dropping the pool closes it.
    pub fn close(&mut self) {
        lock(&self.shared.queues).closed = true;
        self.shared.work.notify_all();
        self.shared.finished.notify_all();
        for h in self.workers.drain(..) {
            // a worker never panics (its tasks run under catch_unwind)
            let _ = h.join();
        }
        self.closed = true;
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_worker_takes_a_share_of_the_queue() {
        assert_eq!(10usize.div_ceil(4).clamp(1, CHUNK), 3);
        assert_eq!(1000usize.div_ceil(2).clamp(1, CHUNK), CHUNK);
    }
}
