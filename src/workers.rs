//! The one thread system of the crate (ARCHITECTURE.md §6, "Threads"): a crew of worker threads
//! that runs two kinds of job, for the engine (`batch/`) and for training (`learn/lm.rs`).
//!
//! - A *fork-join* job ([`Workers::map`]): the calling thread and `threads - 1` workers take work
//!   items from one counter, and the call returns once every item has run. The synchronous calls
//!   of the engine run so. The caller takes items alongside the workers instead of sleeping while
//!   they run, and neither side sleeps between the steps of a training loop:
//!   - a worker that has finished waits for the next job by yielding for [`IDLE_SPIN`] before it
//!     sleeps on a condition variable, so the next step (after Python has built this one's
//!     results, microseconds) finds it awake;
//!   - the caller, once no item is left to take, waits for the workers' last items by yielding
//!     too (for up to [`FINISH_SPIN`]), not by a futex sleep and a wake-up at every step's end.
//!
//!   Items are handed out in order, so whichever thread is free takes the next (a slow or
//!   preempted thread does not hold the others up). Each item's outcome is its own, so the
//!   outcomes are the same for any number of threads and any interleaving.
//! - A *background* job ([`Workers::start`]): an owned closure that all `threads` workers run
//!   while the caller goes on (the engine's `send`: the job drains its queue of env tasks).
//!
//! Closing ([`Workers::close`]) stops the workers after the job each is running and joins them;
//! dropping the workers without closing detaches them (see the `Drop` impl of `Crew`).

use std::any::Any;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, OnceLock, PoisonError, TryLockError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The most threads of one crew.
pub const MAX_THREADS: usize = 1024;

/// How long an idle worker yields, waiting for the next job, before it sleeps.
pub(crate) const IDLE_SPIN: Duration = Duration::from_micros(200);
/// How long the caller yields, waiting for the workers' last items, before it sleeps.
pub(crate) const FINISH_SPIN: Duration = Duration::from_millis(2);

/// An owned job for [`Workers::start`].
pub(crate) type Background = Arc<dyn Fn() + Send + Sync>;

/// The calling thread and up to `threads` workers, started when a job first needs them.
pub(crate) struct Workers {
    threads: usize,
    /// `None` inside once starting the workers failed: the jobs then run on the caller alone
    /// (the same outcomes, only slower).
    crew: OnceLock<Option<Crew>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// rayon's default thread count: `RAYON_NUM_THREADS` if it is a positive integer, else the
/// number of cores the process may use.
pub(crate) fn default_threads() -> usize {
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|t| *t > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .min(MAX_THREADS)
}

/// A fork-join job as the workers see it: the caller's closure with its lifetime erased (see
/// [`Crew::run`] for why it outlives every use).
#[derive(Clone, Copy)]
struct JobRef(*const (dyn Fn() + Sync + 'static));
// SAFETY: the closure is `Sync`, so calling it from another thread through a shared pointer is
// sound; the pointer itself is only dereferenced while the caller keeps the closure alive.
unsafe impl Send for JobRef {}

/// The job published to the workers.
#[derive(Clone)]
enum Job {
    /// A fork-join job, taken by the workers whose index is below `helpers`.
    Borrowed { job: JobRef, helpers: usize },
    /// A background job, taken by every worker.
    Owned(Background),
}

/// What the caller and the workers share, under one mutex (with lock-free copies of `epoch`
/// and `active` for the spinning waits).
struct State {
    /// Counts the jobs published.
    epoch: u64,
    /// The job being run; `None` once a fork-join caller has taken its last item (late workers
    /// then skip it).
    job: Option<Job>,
    /// Workers running a job.
    active: usize,
    /// Workers asleep on `wake`.
    sleeping: usize,
    closed: bool,
    /// The first panic of a worker's part of a fork-join job, resumed by its caller.
    panic: Option<Box<dyn Any + Send>>,
}

struct Shared {
    state: Mutex<State>,
    /// Signals a new job (or closing) to sleeping workers.
    wake: Condvar,
    /// Signals the caller that no worker runs a job any more.
    idle: Condvar,
    epoch: AtomicU64,
    active: AtomicUsize,
}

/// The worker threads (detached when dropped: see the `Drop` impl).
struct Crew {
    shared: Arc<Shared>,
    /// One fork-join caller at a time (the engine is stepped under `&mut`; this keeps a shared
    /// `Workers` sound too: a second caller runs its job alone).
    caller: Mutex<()>,
    /// The workers started, in index order; `None` once closed and joined.
    handles: Mutex<Option<Vec<JoinHandle<()>>>>,
}

impl Crew {
    fn new() -> Self {
        Self {
            shared: Arc::new(Shared {
                state: Mutex::new(State {
                    epoch: 0,
                    job: None,
                    active: 0,
                    sleeping: 0,
                    closed: false,
                    panic: None,
                }),
                wake: Condvar::new(),
                idle: Condvar::new(),
                epoch: AtomicU64::new(0),
                active: AtomicUsize::new(0),
            }),
            caller: Mutex::new(()),
            handles: Mutex::new(Some(Vec::new())),
        }
    }

    /// Start workers until `count` run; false if one could not be started (or the crew is
    /// closed).
    fn grow(&self, count: usize) -> bool {
        let mut handles = lock(&self.handles);
        let Some(handles) = handles.as_mut() else {
            return false;
        };
        while handles.len() < count {
            let (sh, k) = (self.shared.clone(), handles.len());
            match std::thread::Builder::new()
                .name(format!("gimbal-batch-{k}"))
                .spawn(move || work(&sh, k))
            {
                Ok(h) => handles.push(h),
                Err(_) => return false,
            }
        }
        true
    }

    /// Publish `job` (a new epoch) and wake the sleeping workers.
    fn publish(&self, job: Job) {
        let sh = &*self.shared;
        let mut st = lock(&sh.state);
        st.epoch += 1;
        st.job = Some(job);
        sh.epoch.store(st.epoch, Ordering::Release);
        if st.sleeping > 0 {
            sh.wake.notify_all();
        }
    }

    /// `job` on the caller and on every worker below `helpers` that wakes before the caller
    /// has finished its share; returns once no worker runs a job, resuming the first panic.
    fn run(&self, job: &(dyn Fn() + Sync), helpers: usize) {
        // a panic resumed below poisons this lock; the crew is consistent again by then
        let _one_caller = match self.caller.try_lock() {
            Ok(g) => g,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => return job(),
        };
        let sh = &*self.shared;
        // SAFETY: only the lifetime is erased. The workers dereference the pointer only between
        // registering in `active` (under the lock, while `job` is published) and leaving it;
        // below, the caller clears `job` and waits for `active == 0` before it returns, even
        // when its own share panics, so the closure outlives every call through the pointer.
        #[allow(unsafe_code)]
        let ptr =
            unsafe { std::mem::transmute::<*const (dyn Fn() + Sync + '_), *const (dyn Fn() + Sync + 'static)>(job) };
        self.publish(Job::Borrowed {
            job: JobRef(ptr),
            helpers,
        });
        let mine = catch_unwind(AssertUnwindSafe(job));
        lock(&sh.state).job = None;
        let t0 = Instant::now();
        while sh.active.load(Ordering::Acquire) > 0 && t0.elapsed() < FINISH_SPIN {
            std::thread::yield_now();
        }
        let theirs = {
            let mut st = lock(&sh.state);
            while st.active > 0 {
                st = sh.idle.wait(st).unwrap_or_else(PoisonError::into_inner);
            }
            st.panic.take()
        };
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if let Some(p) = theirs {
            resume_unwind(p);
        }
    }

    /// Tell the workers to exit and join them (each finishes the job it is running).
    fn close(&self) {
        {
            let mut st = lock(&self.shared.state);
            st.closed = true;
            st.job = None;
        }
        self.shared.wake.notify_all();
        let handles = lock(&self.handles).take().unwrap_or_default();
        for h in handles {
            // a worker never panics: its jobs run under catch_unwind
            let _ = h.join();
        }
    }
}

/// Dropping the crew tells the workers to exit and does not wait for them (they hold only the
/// shared state and, while one runs, a background job's own data). So a forked child, where the
/// workers do not exist, does not depend on what joining them does there; its jobs run on the
/// caller alone, since nobody registers (`test_regressions.py` forks one).
impl Drop for Crew {
    fn drop(&mut self) {
        {
            let mut st = lock(&self.shared.state);
            st.closed = true;
            st.job = None;
        }
        self.shared.wake.notify_all();
    }
}

/// Worker `k`: wait for a job (yielding for [`IDLE_SPIN`], then asleep), run it if it is one of
/// its own, repeat.
fn work(sh: &Shared, k: usize) {
    let mut seen = 0u64;
    loop {
        let t0 = Instant::now();
        while sh.epoch.load(Ordering::Acquire) == seen && t0.elapsed() < IDLE_SPIN {
            std::thread::yield_now();
        }
        let mut st = lock(&sh.state);
        while st.epoch == seen && !st.closed {
            st.sleeping += 1;
            st = sh.wake.wait(st).unwrap_or_else(PoisonError::into_inner);
            st.sleeping -= 1;
        }
        if st.closed {
            return;
        }
        seen = st.epoch;
        let job = match &st.job {
            // the caller finished this one alone, or it is not this worker's
            None => continue,
            Some(Job::Borrowed { helpers, .. }) if k >= *helpers => continue,
            Some(j) => j.clone(),
        };
        st.active += 1;
        sh.active.store(st.active, Ordering::Release);
        drop(st);
        let outcome = match &job {
            // SAFETY: registered in `active` while the job was published; see `Crew::run`
            #[allow(unsafe_code)]
            Job::Borrowed { job, .. } => catch_unwind(AssertUnwindSafe(|| unsafe { (*job.0)() })),
            Job::Owned(f) => catch_unwind(AssertUnwindSafe(|| f())),
        };
        let borrowed = matches!(job, Job::Borrowed { .. });
        drop(job);
        let mut st = lock(&sh.state);
        if let (Err(p), true) = (outcome, borrowed) {
            st.panic.get_or_insert(p);
        }
        st.active -= 1;
        sh.active.store(st.active, Ordering::Release);
        if st.active == 0 {
            sh.idle.notify_all();
        }
    }
}

/// What a work item's slot holds.
enum Slot<T, R> {
    Todo(T),
    Running,
    Done(R),
}

impl Workers {
    /// `num_threads` threads for fork-join jobs (the caller and `num_threads - 1` workers) and
    /// `num_threads` workers for background jobs, started when a job first needs them; with
    /// `None` rayon's default count (`RAYON_NUM_THREADS` or all cores).
    pub(crate) fn new(num_threads: Option<usize>) -> Self {
        Self {
            threads: num_threads.unwrap_or_else(default_threads).max(1),
            crew: OnceLock::new(),
        }
    }

    /// The number of threads (of a fork-join job, the caller included; of a background job).
    pub(crate) fn threads(&self) -> usize {
        self.threads
    }

    /// The crew with at least `count` workers started, or `None` if that failed.
    fn crew(&self, count: usize) -> Option<&Crew> {
        let crew = self.crew.get_or_init(|| Some(Crew::new())).as_ref()?;
        crew.grow(count).then_some(crew)
    }

    /// `f` of every item, the items taken in order by the caller and the workers; the outcomes
    /// in item order. A panic in `f` is resumed here once every item taken has finished.
    #[allow(
        clippy::unreachable,
        reason = "every slot is done once the job returns: each item was taken and ran, or the job resumed its panic"
    )]
    pub(crate) fn map<T: Send, R: Send>(&self, items: Vec<T>, f: impl Fn(T) -> R + Sync) -> Vec<R> {
        if self.threads <= 1 || items.len() <= 1 {
            return items.into_iter().map(f).collect();
        }
        let helpers = self.threads - 1;
        let Some(crew) = self.crew(helpers) else {
            return items.into_iter().map(f).collect();
        };
        let slots: Vec<Mutex<Slot<T, R>>> = items.into_iter().map(|t| Mutex::new(Slot::Todo(t))).collect();
        let next = AtomicUsize::new(0);
        let drain = || {
            while let Some(slot) = slots.get(next.fetch_add(1, Ordering::Relaxed)) {
                // each index is taken once, so its slot holds its item (the lock is released
                // before `f` runs)
                let taken = std::mem::replace(&mut *lock(slot), Slot::Running);
                if let Slot::Todo(t) = taken {
                    let r = f(t);
                    *lock(slot) = Slot::Done(r);
                }
            }
        };
        crew.run(&drain, helpers);
        slots
            .into_iter()
            .map(|m| match m.into_inner().unwrap_or_else(PoisonError::into_inner) {
                Slot::Done(r) => r,
                Slot::Todo(_) | Slot::Running => unreachable!("a work item did not run"),
            })
            .collect()
    }

    /// Run `job` on the `threads` workers in the background and return at once; false if the
    /// workers could not be started or are closed (the caller then runs the work itself). Each
    /// worker that wakes runs `job` once; it is run again by those that wake for the next call.
    pub(crate) fn start(&self, job: &Background) -> bool {
        let Some(crew) = self.crew(self.threads) else {
            return false;
        };
        if lock(&crew.shared.state).closed {
            return false;
        }
        crew.publish(Job::Owned(job.clone()));
        true
    }

    /// Start every worker of background jobs now; false if that failed.
    pub(crate) fn start_all(&self) -> bool {
        self.crew(self.threads).is_some()
    }

    /// Stop the workers (each after the job it is running) and join them; later jobs run on the
    /// caller alone. Idempotent.
    pub(crate) fn close(&self) {
        if let Some(Some(crew)) = self.crew.get() {
            crew.close();
        }
    }

    /// The workers started.
    #[cfg(test)]
    pub(crate) fn started(&self) -> usize {
        match self.crew.get() {
            Some(Some(crew)) => lock(&crew.handles).as_ref().map_or(0, Vec::len),
            _ => 0,
        }
    }
}

/// The length of the runs that `len` items are cut into for `threads` threads: about
/// `len / (8 * threads)`, at least `min` (and 1). About eight runs per thread balance the load
/// without a long tail.
pub(crate) fn run_size(len: usize, threads: usize, min: usize) -> usize {
    (len / (8 * threads.max(1))).max(min).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outcomes_come_in_item_order_for_any_thread_count() {
        let want: Vec<u64> = (0..1000u64).map(|i| i * i + 1).collect();
        for t in [1, 2, 3, 8] {
            let w = Workers::new(Some(t));
            assert_eq!(w.threads(), t);
            let got = w.map((0..1000u64).collect(), |i| i * i + 1);
            assert_eq!(got, want, "{t} threads");
        }
    }

    #[test]
    fn every_thread_takes_items_and_each_item_runs_once() {
        let w = Workers::new(Some(2));
        let ran = AtomicUsize::new(0);
        let names = w.map((0..64).collect(), |i: usize| {
            ran.fetch_add(1, Ordering::Relaxed);
            std::thread::sleep(std::time::Duration::from_millis(1));
            (i, std::thread::current().name().map(str::to_owned))
        });
        assert_eq!(ran.load(Ordering::Relaxed), 64);
        assert!(names.iter().enumerate().all(|(k, (i, _))| k == *i));
        // the caller (this test's thread) and the one worker both took items
        assert!(names.iter().any(|(_, n)| n.as_deref() == Some("gimbal-batch-0")));
        assert!(names.iter().any(|(_, n)| n.as_deref() != Some("gimbal-batch-0")));
    }

    #[test]
    fn a_panic_in_an_item_reaches_the_caller_after_the_others_finish() {
        let w = Workers::new(Some(3));
        let finished = AtomicUsize::new(0);
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            w.map((0..32).collect(), |i: usize| {
                assert!(i != 7, "item 7");
                finished.fetch_add(1, Ordering::Relaxed);
            })
        }));
        assert!(r.is_err());
        assert_eq!(finished.load(Ordering::Relaxed), 31);
        // the workers survive it, and still take items
        assert_eq!(w.map(vec![1, 2, 3], |i: i32| -i), vec![-1, -2, -3]);
        let names = w.map((0..64).collect(), |_: usize| {
            std::thread::sleep(std::time::Duration::from_millis(1));
            std::thread::current().name().map(str::to_owned)
        });
        assert!(names
            .iter()
            .any(|n| n.as_deref().is_some_and(|n| n.starts_with("gimbal-batch-"))));
    }

    #[test]
    fn without_a_thread_count_the_default_count_steps() {
        let w = Workers::new(None);
        assert_eq!(w.threads(), default_threads());
        assert_eq!(w.map((0..100).collect(), |i: i32| i + 1), (1..101).collect::<Vec<_>>());
    }

    #[test]
    fn workers_that_sleep_between_jobs_wake_for_the_next() {
        let w = Workers::new(Some(3));
        for round in 0..3 {
            // past IDLE_SPIN: the workers are asleep when the next job comes
            std::thread::sleep(IDLE_SPIN * 5);
            let got = w.map((0..40).collect(), |i: usize| {
                std::thread::sleep(Duration::from_micros(200));
                (i + round, std::thread::current().name().map(str::to_owned))
            });
            assert!(got.iter().enumerate().all(|(i, (v, _))| *v == i + round));
            // a worker woke and took items (the caller alone would give the same values)
            assert!(
                got.iter()
                    .any(|(_, n)| n.as_deref().is_some_and(|n| n.starts_with("gimbal-batch-"))),
                "round {round}: no worker woke"
            );
        }
    }

    #[test]
    fn no_worker_is_inside_a_job_once_it_returns() {
        // tiny jobs, which the caller often finishes before a worker registers: the late
        // workers must skip them, and none may still run one (it borrows the caller's frame)
        let w = Workers::new(Some(4));
        for round in 0..500usize {
            let data: Vec<usize> = (0..3).map(|i| i + round).collect();
            let got = w.map((0..3).collect(), |i: usize| data[i] * 2);
            assert_eq!(got, vec![2 * round, 2 * round + 2, 2 * round + 4]);
            let crew = w.crew.get().and_then(Option::as_ref).expect("the crew started");
            assert_eq!(crew.shared.active.load(Ordering::Acquire), 0, "round {round}");
            let st = lock(&crew.shared.state);
            assert!(st.job.is_none() && st.active == 0, "round {round}");
        }
    }

    #[test]
    fn a_background_job_runs_on_every_worker_while_the_caller_goes_on_and_close_joins_them() {
        let w = Workers::new(Some(3));
        assert_eq!(w.started(), 0);
        let queue = Arc::new(Mutex::new((0..200usize).collect::<Vec<_>>()));
        let done = Arc::new(Mutex::new(Vec::new()));
        let (q, d) = (queue.clone(), done.clone());
        let job: Background = Arc::new(move || loop {
            let Some(i) = lock(&q).pop() else { return };
            std::thread::sleep(Duration::from_micros(50));
            lock(&d).push((i, std::thread::current().name().map(str::to_owned)));
        });
        assert!(w.start(&job));
        assert_eq!(w.started(), 3);
        // the caller is not part of it: it returns at once, and the workers drain the queue
        let t0 = Instant::now();
        while lock(&done).len() < 200 {
            assert!(t0.elapsed() < Duration::from_secs(60), "the background job stalled");
            std::thread::sleep(Duration::from_millis(1));
        }
        let mut got = lock(&done).clone();
        assert!(got
            .iter()
            .all(|(_, n)| n.as_deref().is_some_and(|n| n.starts_with("gimbal-batch-"))));
        got.sort();
        assert_eq!(
            got.iter().map(|g| g.0).collect::<Vec<_>>(),
            (0..200).collect::<Vec<_>>()
        );
        // a fork-join job on the same crew, then closing joins every worker
        assert_eq!(
            w.map((0..50).collect(), |i: usize| i * 2),
            (0..50).map(|i| i * 2).collect::<Vec<_>>()
        );
        w.close();
        assert_eq!(w.started(), 0);
        assert!(!w.start(&job));
        // after closing, jobs run on the caller alone
        assert_eq!(w.map(vec![1, 2], |i: i32| i + 1), vec![2, 3]);
        drop(queue);
    }

    #[test]
    fn runs_are_about_an_eighth_of_a_threads_share() {
        assert_eq!(run_size(100, 2, 4), 6);
        assert_eq!(run_size(0, 2, 4), 4);
        assert_eq!(run_size(3, 8, 16), 16);
        assert_eq!(run_size(4096, 1, 16), 512);
    }
}
