//! The threads that step a batch: the calling thread and a crew of `threads - 1` worker threads
//! (ARCHITECTURE.md §6, "Threads"). The caller takes work items alongside the workers instead
//! of sleeping while they run, and neither side sleeps between the steps of a training loop:
//!
//! - a worker that has finished waits for the next job by yielding for [`IDLE_SPIN`] before it
//!   sleeps on a condition variable, so the next step (after Python has built this one's
//!   results, microseconds) finds it awake;
//! - the caller, once no item is left to take, waits for the workers' last items by yielding
//!   too (for up to [`FINISH_SPIN`]), not by a futex sleep and a wake-up at every step's end.
//!
//! Items are handed out in order from one counter, so whichever thread is free takes the next
//! (a slow or preempted thread does not hold the others up). Each item's outcome is its own,
//! so the outcomes are the same for any number of threads and any interleaving.

use std::any::Any;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, OnceLock, PoisonError, TryLockError};
use std::time::{Duration, Instant};

/// How long an idle worker yields, waiting for the next job, before it sleeps.
pub(crate) const IDLE_SPIN: Duration = Duration::from_micros(200);
/// How long the caller yields, waiting for the workers' last items, before it sleeps.
pub(crate) const FINISH_SPIN: Duration = Duration::from_millis(2);

/// The calling thread and `threads - 1` workers, started at the first parallel job.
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
fn default_threads() -> usize {
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|t| *t > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .min(super::MAX_THREADS)
}

/// A job as the workers see it: the caller's closure with its lifetime erased (see
/// [`Crew::run`] for why it outlives every use).
#[derive(Clone, Copy)]
struct JobRef(*const (dyn Fn() + Sync + 'static));
// SAFETY: the closure is `Sync`, so calling it from another thread through a shared pointer is
// sound; the pointer itself is only dereferenced while the caller keeps the closure alive.
unsafe impl Send for JobRef {}

/// What the caller and the workers share, under one mutex (with lock-free copies of `epoch`
/// and `active` for the spinning waits).
struct State {
    /// Counts the jobs published.
    epoch: u64,
    /// The job being run; `None` once the caller has taken the last item (late workers then
    /// skip it).
    job: Option<JobRef>,
    /// Workers running the job.
    active: usize,
    /// Workers asleep on `wake`.
    sleeping: usize,
    closed: bool,
    /// The first panic of a worker's part of the job, resumed by the caller.
    panic: Option<Box<dyn Any + Send>>,
}

struct Shared {
    state: Mutex<State>,
    /// Signals a new job (or closing) to sleeping workers.
    wake: Condvar,
    /// Signals the caller that no worker runs the job any more.
    idle: Condvar,
    epoch: AtomicU64,
    active: AtomicUsize,
}

/// The worker threads of one batch (detached: see the `Drop` impl).
struct Crew {
    shared: Arc<Shared>,
    /// One caller at a time (a batch is stepped under `&mut`; this keeps a shared `Workers`
    /// sound too: a second caller runs its job alone).
    caller: Mutex<()>,
}

impl Crew {
    fn start(workers: usize) -> Option<Self> {
        let shared = Arc::new(Shared {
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
        });
        let crew = Self {
            shared: shared.clone(),
            caller: Mutex::new(()),
        };
        for i in 0..workers {
            let sh = shared.clone();
            match std::thread::Builder::new()
                .name(format!("gimbal-batch-{i}"))
                .spawn(move || work(&sh))
            {
                Ok(_) => {}
                // dropping `crew` stops the workers already started
                Err(_) => return None,
            }
        }
        Some(crew)
    }

    /// `job` on the caller and on every worker that wakes before the caller has finished its
    /// share; returns once no worker runs it, resuming the first panic.
    fn run(&self, job: &(dyn Fn() + Sync)) {
        // a panic resumed below poisons this lock; the crew is consistent again by then
        let _one_caller = match self.caller.try_lock() {
            Ok(g) => g,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => return job(),
        };
        let sh = &*self.shared;
        // SAFETY: only the lifetime is erased. The workers dereference the pointer only between
        // registering in `active` (under the lock, while `job` is `Some`) and leaving it; below,
        // the caller clears `job` and waits for `active == 0` before it returns, even when its
        // own share panics, so the closure outlives every call through the pointer.
        #[allow(unsafe_code)]
        let ptr =
            unsafe { std::mem::transmute::<*const (dyn Fn() + Sync + '_), *const (dyn Fn() + Sync + 'static)>(job) };
        {
            let mut st = lock(&sh.state);
            st.epoch += 1;
            st.job = Some(JobRef(ptr));
            sh.epoch.store(st.epoch, Ordering::Release);
            if st.sleeping > 0 {
                sh.wake.notify_all();
            }
        }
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
}

/// Dropping the crew tells the workers to exit and does not wait for them (they hold only the
/// shared state, no batch data; one that is yielding sees it within [`IDLE_SPIN`]). So a forked
/// child, where the workers do not exist, does not depend on what joining them does there; its
/// jobs run on the caller alone, since nobody registers (`test_regressions.py` forks one).
impl Drop for Crew {
    fn drop(&mut self) {
        lock(&self.shared.state).closed = true;
        self.shared.wake.notify_all();
    }
}

/// A worker: wait for a job (yielding for [`IDLE_SPIN`], then asleep), run it, repeat.
fn work(sh: &Shared) {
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
        let Some(job) = st.job else {
            continue; // the caller finished this one alone
        };
        st.active += 1;
        sh.active.store(st.active, Ordering::Release);
        drop(st);
        // SAFETY: registered in `active` while the job was published; see `Crew::run`
        #[allow(unsafe_code)]
        let outcome = catch_unwind(AssertUnwindSafe(|| unsafe { (*job.0)() }));
        let mut st = lock(&sh.state);
        if let Err(p) = outcome {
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
    /// `num_threads` threads in all (the caller and `num_threads - 1` workers, started at the
    /// first parallel job), or with `None` rayon's default count (`RAYON_NUM_THREADS` or all
    /// cores).
    pub(crate) fn new(num_threads: Option<usize>) -> Self {
        Self {
            threads: num_threads.unwrap_or_else(default_threads).max(1),
            crew: OnceLock::new(),
        }
    }

    /// The number of threads, the caller included.
    pub(crate) fn threads(&self) -> usize {
        self.threads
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
        let Some(crew) = self.crew.get_or_init(|| Crew::start(self.threads - 1)) else {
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
        crew.run(&drain);
        slots
            .into_iter()
            .map(|m| match m.into_inner().unwrap_or_else(PoisonError::into_inner) {
                Slot::Done(r) => r,
                Slot::Todo(_) | Slot::Running => unreachable!("a work item did not run"),
            })
            .collect()
    }
}

/// The length of the runs that `len` items are cut into for `threads` threads: about
/// `len / (8 * threads)`, at least `min` (and 1). About eight runs per thread balance the load
/// without a long tail.
pub(crate) fn run_size(len: usize, threads: usize, min: usize) -> usize {
    (len / (8 * threads.max(1))).max(min).max(1)
}

/// `items` (`len` of them) in runs of [`run_size`], for [`Workers::map`].
pub(crate) fn runs<T>(items: impl IntoIterator<Item = T>, len: usize, threads: usize, min: usize) -> Vec<Vec<T>> {
    let size = run_size(len, threads, min);
    let mut it = items.into_iter().peekable();
    let mut out = Vec::with_capacity(len.div_ceil(size));
    while it.peek().is_some() {
        out.push(it.by_ref().take(size).collect());
    }
    out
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
    fn runs_cover_the_items_in_order() {
        let r = runs(0..100, 100, 2, 4);
        assert_eq!(
            r.iter().map(Vec::len).collect::<Vec<_>>(),
            vec![6; 16].into_iter().chain([4]).collect::<Vec<_>>()
        );
        assert_eq!(r.concat(), (0..100).collect::<Vec<_>>());
        assert!(runs(0..0, 0, 2, 4).is_empty());
        assert_eq!(runs(0..3, 3, 8, 16), vec![vec![0, 1, 2]]);
    }
}
