//! The threads that step a batch: the calling thread and a rayon pool of `threads - 1` workers
//! (ARCHITECTURE.md §6, "Threads"). The caller takes work items alongside the workers instead
//! of blocking while they run: with `T` threads on `T` cores, the caller never sleeps through a
//! step to be woken at its end, and between steps (while Python builds a step's results) only
//! `T - 1` idle workers compete with it for the cores.
//!
//! Items are handed out in order from one counter, so whichever thread is free takes the next
//! (a slow or preempted thread does not hold the others up). Each item's outcome is its own,
//! so the outcomes are the same for any number of threads and any interleaving.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use crate::error::{GimbalError, Result};

/// The calling thread and `threads - 1` pool workers.
pub(crate) struct Workers {
    /// `None` with one thread (the caller alone).
    pool: Option<Arc<rayon::ThreadPool>>,
    threads: usize,
}

/// The workers of the batches built without a thread count, shared by all of them as rayon's
/// global pool was: built at first use, with `RAYON_NUM_THREADS` or all cores, less the caller.
static DEFAULT_POOL: Mutex<Option<(Arc<rayon::ThreadPool>, usize)>> = Mutex::new(None);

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

fn build_pool(workers: usize) -> Result<Arc<rayon::ThreadPool>> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(workers)
        .thread_name(|i| format!("gimbal-batch-{i}"))
        .build()
        .map(Arc::new)
        .map_err(|e| GimbalError::config("num_threads", format!("cannot start worker threads: {e}")))
}

/// What a work item's slot holds.
enum Slot<T, R> {
    Todo(T),
    Running,
    Done(R),
}

impl Workers {
    /// `num_threads` threads in all (the caller and `num_threads - 1` workers), or with `None`
    /// rayon's default count, on workers shared with the other batches built so.
    pub(crate) fn new(num_threads: Option<usize>) -> Result<Self> {
        let (pool, threads) = match num_threads {
            Some(1) => (None, 1),
            Some(t) => (Some(build_pool(t - 1)?), t),
            None => {
                let mut shared = lock(&DEFAULT_POOL);
                match &*shared {
                    Some((p, t)) => (Some(p.clone()), *t),
                    None => {
                        let t = default_threads();
                        if t == 1 {
                            (None, 1)
                        } else {
                            let p = build_pool(t - 1)?;
                            *shared = Some((p.clone(), t));
                            (Some(p), t)
                        }
                    }
                }
            }
        };
        Ok(Self { pool, threads })
    }

    /// The number of threads, the caller included.
    pub(crate) fn threads(&self) -> usize {
        self.threads
    }

    /// `f` of every item, the items taken in order by the caller and the workers (at most one
    /// worker per item after the first); the outcomes in item order. A panic in `f` is resumed
    /// here once every item taken has finished.
    #[allow(
        clippy::unreachable,
        reason = "every slot is done once the scope returns: each item was taken and ran, or the scope resumed its panic"
    )]
    pub(crate) fn map<T: Send, R: Send>(&self, items: Vec<T>, f: impl Fn(T) -> R + Sync) -> Vec<R> {
        let pool = match &self.pool {
            Some(p) if items.len() > 1 => p,
            _ => return items.into_iter().map(f).collect(),
        };
        let helpers = (self.threads - 1).min(items.len() - 1);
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
        pool.in_place_scope(|s| {
            for _ in 0..helpers {
                s.spawn(|_| drain());
            }
            drain();
        });
        slots
            .into_iter()
            .map(|m| match m.into_inner().unwrap_or_else(PoisonError::into_inner) {
                Slot::Done(r) => r,
                // every item ran to completion, or the scope resumed its panic above
                Slot::Todo(_) | Slot::Running => unreachable!("a work item did not run"),
            })
            .collect()
    }
}

/// `items` in runs of about `len / (8 * threads)` (at least `min`), for [`Workers::map`]: about
/// eight runs per thread balance the load without a long tail.
pub(crate) fn runs<T>(items: impl IntoIterator<Item = T>, len: usize, threads: usize, min: usize) -> Vec<Vec<T>> {
    let size = (len / (8 * threads.max(1))).max(min).max(1);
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
            let w = Workers::new(Some(t)).unwrap();
            assert_eq!(w.threads(), t);
            let got = w.map((0..1000u64).collect(), |i| i * i + 1);
            assert_eq!(got, want, "{t} threads");
        }
    }

    #[test]
    fn every_thread_takes_items_and_each_item_runs_once() {
        let w = Workers::new(Some(2)).unwrap();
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
        let w = Workers::new(Some(3)).unwrap();
        let finished = AtomicUsize::new(0);
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            w.map((0..32).collect(), |i: usize| {
                assert!(i != 7, "item 7");
                finished.fetch_add(1, Ordering::Relaxed);
            })
        }));
        assert!(r.is_err());
        assert_eq!(finished.load(Ordering::Relaxed), 31);
        // the workers survive it
        assert_eq!(w.map(vec![1, 2, 3], |i: i32| -i), vec![-1, -2, -3]);
    }

    #[test]
    fn batches_without_a_thread_count_share_one_pool() {
        let (a, b) = (Workers::new(None).unwrap(), Workers::new(None).unwrap());
        assert_eq!(a.threads(), b.threads());
        assert!(a.threads() >= 1);
        match (&a.pool, &b.pool) {
            (Some(p), Some(q)) => assert!(Arc::ptr_eq(p, q)),
            (None, None) => assert_eq!(a.threads(), 1),
            _ => panic!("one default batch has workers and the other none"),
        }
        assert_eq!(a.map((0..100).collect(), |i: i32| i + 1), (1..101).collect::<Vec<_>>());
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
