//! The engine's envs and the state they share with its workers: the envs themselves, each env's
//! queued task and last error, its staging row, and the queues of envs to run and envs done
//! (ARCHITECTURE.md §6, "The engine").
//!
//! Who may touch env `i` (its `Env`, its task, its error and its staging row) at a time:
//! - the engine's caller (whoever holds the [`super::Pool`]) while env `i` is not in flight:
//!   it checks and reads envs, and the synchronous calls step every env in place (they are
//!   refused while any env is in flight);
//! - nobody while `i` waits in `todo`;
//! - the worker that took `i` from `todo` (under the queue lock), until it appends `i` to
//!   `done` (under the lock again);
//! - the caller again once `i` is in `done`: `recv` takes it from there (under the lock), reads
//!   its row and error, and it is no longer in flight.
//!
//! The queue lock orders each hand-over, so every access happens before the next owner's.

use std::cell::UnsafeCell;
use std::collections::VecDeque;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use super::fields::FieldMask;
use super::kernel::{LaneStore, Rows, LANES};
use super::outputs::{Outputs, OutputsMut, OutputsPtr};
use super::task::{env_error, run_task, Task};
use super::AutoReset;
use crate::error::GimbalError;
use crate::task::Env;

/// The most envs a worker takes from the queue at once (fewer when the queue is short, so that
/// every worker gets a share).
pub(super) const CHUNK: usize = 64;

/// The queues, under one mutex.
pub(super) struct Queues {
    /// Envs waiting for a worker, in send order.
    pub(super) todo: VecDeque<usize>,
    /// Envs whose task is done, in completion order.
    pub(super) done: VecDeque<usize>,
    pub(super) closed: bool,
    /// The workers that take shares of `todo`.
    threads: usize,
    /// The completions a waiting caller needs before it looks again (the least of the waiters';
    /// 0: nobody waits): the workers wake the callers only then, not at every share they finish.
    pub(super) wanted: usize,
    /// Callers waiting in [`Shared::wait_until`].
    waiters: usize,
}

/// The envs and what the caller shares with the workers.
pub(super) struct Shared {
    envs: Box<[UnsafeCell<Env>]>,
    /// Each env's queued task. Dense and apart from the errors: a `send` writes the tasks of
    /// its envs, lines the workers read last on other cores, and a 24-byte task per env
    /// (instead of a slot with its error, 96 bytes) is a quarter of the lines to take back.
    tasks: Box<[UnsafeCell<Task>]>,
    /// Each env's last task's error (the env is then as its task left it: see
    /// [`super::task`]).
    errors: Box<[UnsafeCell<Option<GimbalError>>]>,
    /// Row `i` is env `i`'s after its last queued task (`rows` points into it).
    _staging: Outputs,
    rows: OutputsPtr,
    pub(super) queues: Mutex<Queues>,
    /// Signals completions (and closing) to the caller.
    pub(super) finished: Condvar,
    pub(super) mode: AutoReset,
    pub(super) obs_dim: usize,
    /// The SIMD kernel's lanes (`None`: the scalar kernel). While its lane is ahead of an env,
    /// the env is brought up to date before anything but the kernel reads or changes it.
    pub(super) lanes: Option<LaneStore>,
    /// The task errors set and not yet taken: a `recv` looks at its envs' errors (lines the
    /// workers wrote last, on other cores) only when there is one.
    failed: AtomicUsize,
}

// SAFETY: the envs, tasks, errors and staging rows are only touched by their owner of the moment
// (the module docs), each hand-over ordered by the queue lock; `Env` is `Send`.
#[allow(unsafe_code)]
unsafe impl Sync for Shared {}
// SAFETY: as above; the raw pointers point into `_staging`, which moves with the struct.
#[allow(unsafe_code)]
unsafe impl Send for Shared {}

/// A lock that ignores poisoning: no panic is possible while one is held (the tasks run under
/// `catch_unwind`), and the queues are consistent between their updates.
pub(super) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Move the first `k` ids of `queue` (at least `k`) to the end of `out`, copied from the ring's
/// two slices: a draining iterator went id by id (about 70 instructions an env-step in a share,
/// 20 in a `recv`, by `scripts/kernel_counts.py --async`).
pub(super) fn take_front(queue: &mut VecDeque<usize>, k: usize, out: &mut Vec<usize>) {
    let (front, back) = queue.as_slices();
    let from_front = k.min(front.len());
    out.extend_from_slice(&front[..from_front]);
    out.extend_from_slice(&back[..k - from_front]);
    queue.drain(..k);
}

impl Shared {
    pub(super) fn new(envs: Vec<Env>, mode: AutoReset, threads: usize, lanes: Option<LaneStore>) -> Self {
        let (n, obs_dim) = (envs.len(), envs[0].obs_dim());
        let mut staging = Outputs::new(n, obs_dim);
        let rows = staging.ptr();
        Self {
            envs: envs.into_iter().map(UnsafeCell::new).collect(),
            tasks: (0..n).map(|_| UnsafeCell::new(Task::Keep)).collect(),
            errors: (0..n).map(|_| UnsafeCell::new(None)).collect(),
            _staging: staging,
            rows,
            queues: Mutex::new(Queues {
                todo: VecDeque::with_capacity(n),
                done: VecDeque::with_capacity(n),
                closed: false,
                threads,
                wanted: 0,
                waiters: 0,
            }),
            finished: Condvar::new(),
            mode,
            obs_dim,
            lanes,
            failed: AtomicUsize::new(0),
        }
    }

    /// Env `i`, read by its owner.
    ///
    /// SAFETY (callers): they own env `i` (the module docs) for as long as the reference lives.
    #[allow(unsafe_code)]
    pub(super) unsafe fn env(&self, i: usize) -> &Env {
        if let Some(lanes) = &self.lanes {
            // SAFETY: the caller owns env `i`; no reference to it is alive while its lane is
            // ahead of it (a lane gets ahead only under the engine's `&mut`), so the first read
            // after that writes it alone, and later reads find nothing to write
            lanes.sync_env(i, unsafe { &mut *self.envs[i].get() });
        }
        // SAFETY: the caller's
        unsafe { &*self.envs[i].get() }
    }

    /// Env `i` as it is, for what the SIMD kernel keeps current in it while its lane is ahead
    /// (`Env::needs_reset`, its plant's presence, its episode key, its configuration).
    ///
    /// SAFETY (callers): as [`Shared::env`].
    #[allow(unsafe_code)]
    pub(super) unsafe fn env_as_is(&self, i: usize) -> &Env {
        // SAFETY: the caller's
        unsafe { &*self.envs[i].get() }
    }

    /// Every env, changed in place by the caller.
    ///
    /// SAFETY (callers): no env is in flight and nothing else refers to an env while the slice
    /// lives (the caller holds the engine exclusively).
    #[allow(unsafe_code, clippy::mut_from_ref)]
    pub(super) unsafe fn envs_mut(&self) -> &mut [Env] {
        // SAFETY: `UnsafeCell<Env>` has the layout of `Env`; exclusivity is the caller's
        unsafe { std::slice::from_raw_parts_mut(self.envs.as_ptr().cast::<Env>().cast_mut(), self.envs.len()) }
    }

    /// Set env `i`'s next task (the caller owns `i`: it is about to be queued).
    ///
    /// SAFETY (callers): they own env `i`.
    #[allow(unsafe_code)]
    pub(super) unsafe fn set_task(&self, i: usize, task: Task) {
        // SAFETY: the caller's
        unsafe { *self.tasks[i].get() = task };
    }

    /// Take env `i`'s last error (the caller owns `i`: it is in `done`).
    ///
    /// SAFETY (callers): they own env `i`.
    #[allow(unsafe_code)]
    pub(super) unsafe fn take_error(&self, i: usize) -> Option<GimbalError> {
        // SAFETY: the caller's
        let e = unsafe { (*self.errors[i].get()).take() };
        if e.is_some() {
            self.failed.fetch_sub(1, Ordering::Relaxed);
        }
        e
    }

    /// Whether some task's error has not been taken (by [`Shared::take_error`]). A caller that
    /// took its envs from `done` under the queue lock sees the errors of those envs' tasks.
    pub(super) fn errors_waiting(&self) -> bool {
        self.failed.load(Ordering::Relaxed) > 0
    }

    /// Whether env `i` holds an error (by the worker that owns `i`).
    ///
    /// SAFETY (callers): they own env `i`.
    #[allow(unsafe_code)]
    unsafe fn has_error(&self, i: usize) -> bool {
        // SAFETY: the caller's
        unsafe { (*self.errors[i].get()).is_some() }
    }

    /// Set env `i`'s error, counting the errors waiting, by the worker that owns `i`. (No error
    /// where there was none writes nothing: the error's line stays clean in this core's cache.)
    ///
    /// SAFETY (callers): they own env `i`.
    #[allow(unsafe_code)]
    unsafe fn set_error(&self, i: usize, error: Option<GimbalError>) {
        // SAFETY: the caller's
        let slot = unsafe { &mut *self.errors[i].get() };
        match (slot.is_some(), error.is_some()) {
            (false, false) => return,
            (false, true) => {
                self.failed.fetch_add(1, Ordering::Relaxed);
            }
            (true, false) => {
                self.failed.fetch_sub(1, Ordering::Relaxed);
            }
            _ => {}
        }
        *slot = error;
    }

    /// The staging rows of envs `ids` into rows `0..ids.len()` of `out`, the buffers of
    /// `fields` only.
    /// SAFETY (callers): they own the envs `ids`.
    #[allow(unsafe_code)]
    pub(super) unsafe fn gather_rows(&self, ids: &[usize], out: &mut OutputsMut<'_>, fields: FieldMask) {
        // SAFETY: the caller's: the rows are theirs while they own the envs
        unsafe { self.rows.gather_into(ids, out, self.obs_dim, fields) }
    }

    /// Run env `i`'s queued task into its staging row (by the worker that took `i`).
    #[allow(unsafe_code)]
    fn run(&self, i: usize) {
        let d = self.obs_dim;
        // SAFETY: this worker took `i` from `todo` and owns it until it is appended to `done`
        let (env, task, mut row) = unsafe { (&mut *self.envs[i].get(), *self.tasks[i].get(), self.rows.row(i, d)) };
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            run_task(env, task, self.mode, None, &mut row, 0, d)
        }));
        let error = match outcome {
            Ok(r) => r.err().map(|e| env_error(i, &e)),
            Err(_) => Some(GimbalError::config(
                "env",
                format!("internal error: env {i} panicked while stepping (please report this)"),
            )),
        };
        // SAFETY: as above
        unsafe { self.set_error(i, error) };
    }

    /// Run the queued tasks of the envs `ids` (distinct, all of block `b`) through the SIMD
    /// kernel's lanes `lanes`, into their staging rows (by the worker that took them).
    #[allow(unsafe_code)]
    fn run_lanes(&self, lanes: &LaneStore, b: usize, ids: &[usize]) {
        let d = self.obs_dim;
        let mut envs: [Option<&mut Env>; LANES] = Default::default();
        let mut tasks = [None; LANES];
        let mut rows: [Option<OutputsMut<'_>>; LANES] = Default::default();
        // a whole block (the common case): one view of its LANES consecutive staging rows, not
        // one view per env (a view is a slice per field of the table: about 160 instructions)
        let whole = ids.len() == LANES;
        // SAFETY: this worker took every env of block `b` from `todo` and owns their rows
        let mut block_rows = whole.then(|| unsafe { self.rows.rows(b * LANES, LANES, d) });
        for &i in ids {
            let l = i % LANES;
            // SAFETY: this worker took `i` from `todo` and owns it until it is appended to `done`
            unsafe {
                envs[l] = Some(&mut *self.envs[i].get());
                tasks[l] = Some(*self.tasks[i].get());
                if !whole {
                    rows[l] = Some(self.rows.row(i, d));
                }
            }
        }
        let mut errors: [Option<GimbalError>; LANES] = Default::default();
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            let mut prepared = Default::default();
            let mut rows = match block_rows.as_mut() {
                Some(out) => Rows::Block { out, row0: 0 },
                None => Rows::Each(&mut rows),
            };
            lanes.run_block(
                b,
                &mut envs,
                &tasks,
                &mut prepared,
                self.mode,
                &mut rows,
                d,
                &mut errors,
            );
        }));
        for &i in ids {
            let error = match outcome {
                // (the common case, tested in place: no error moved around, 72 bytes an env)
                // SAFETY: as above
                Ok(()) if errors[i % LANES].is_none() && !unsafe { self.has_error(i) } => continue,
                Ok(()) => errors[i % LANES].take(),
                Err(_) => Some(GimbalError::config(
                    "env",
                    format!("internal error: env {i} panicked while stepping (please report this)"),
                )),
            };
            // SAFETY: as above
            unsafe { self.set_error(i, error) };
        }
    }

    /// The background job: take shares of `todo` (at most [`CHUNK`] envs, fewer when it is
    /// short), run them and append them to `done`, until `todo` is empty or the engine closed.
    pub(super) fn drain(&self) {
        let mut mine: Vec<usize> = Vec::with_capacity(CHUNK);
        loop {
            {
                let mut q = lock(&self.queues);
                if q.closed || q.todo.is_empty() {
                    return;
                }
                // (whole blocks of the SIMD lanes where the queue holds whole blocks in order, as
                // it does when the envs are sent as they came back)
                let take = q.todo.len().div_ceil(q.threads).next_multiple_of(LANES).clamp(1, CHUNK);
                let take = take.min(q.todo.len());
                take_front(&mut q.todo, take, &mut mine);
            }
            match &self.lanes {
                Some(lanes) => {
                    // block by block, through the SIMD kernel (in env order within the share)
                    mine.sort_unstable();
                    let mut rest = mine.as_slice();
                    while let Some(&first) = rest.first() {
                        let b = first / LANES;
                        let k = rest.iter().take_while(|&&i| i / LANES == b).count();
                        if let Some(&next) = rest.get(k) {
                            // SAFETY: this worker took `next` from `todo` and owns it
                            #[allow(unsafe_code)]
                            unsafe { &*self.envs[next].get() }.prefetch_lane();
                        }
                        self.run_lanes(lanes, b, &rest[..k]);
                        rest = &rest[k..];
                    }
                }
                None => {
                    for &i in &mine {
                        self.run(i);
                    }
                }
            }
            let wake = {
                let mut q = lock(&self.queues);
                q.done.extend(mine.iter().copied());
                mine.clear();
                q.wanted > 0 && q.done.len() >= q.wanted
            };
            if wake {
                self.finished.notify_all();
            }
        }
    }

    /// Wait up to `timeout` (or until the engine closes) for `ready` of the completion queue;
    /// whether it holds.
    /// `wanted`: the completions `ready` needs at least (the workers wake the caller once there
    /// are that many; 1: at every share).
    pub(super) fn wait_until(
        &self,
        timeout: Duration,
        wanted: usize,
        ready: impl Fn(&VecDeque<usize>) -> bool,
    ) -> bool {
        let deadline = Instant::now() + timeout;
        let mut q = lock(&self.queues);
        q.waiters += 1;
        q.wanted = match q.wanted {
            0 => wanted.max(1),
            w => w.min(wanted.max(1)),
        };
        while !ready(&q.done) && !q.closed {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            q = match self.finished.wait_timeout(q, deadline - now) {
                Ok((g, _)) => g,
                Err(p) => p.into_inner().0,
            };
        }
        q.waiters -= 1;
        if q.waiters == 0 {
            q.wanted = 0;
        }
        ready(&q.done)
    }

    /// Mark the engine closed: the workers stop after the chunk they hold, waiters wake.
    pub(super) fn close(&self) {
        lock(&self.queues).closed = true;
        self.finished.notify_all();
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
