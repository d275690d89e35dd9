//! The synchronous passes over all envs ([`prepare_resets`], [`run_all`]) that cut the envs into
//! runs for the calling thread and its workers; each env's [`Task`] is run by [`run_task`] (in
//! `super::env_task`, which the SIMD kernel's lanes share: failed steps are described there) or
//! by its lanes.

pub(crate) use super::env_task::{env_error, run_task, Task};
use super::kernel::{LaneStore, Rows, LANES};
use super::outputs::OutputsMut;
use super::{AutoReset, PARALLEL_THRESHOLD};
use crate::error::{GimbalError, Result};
use crate::task::{Env, PreparedReset};
use crate::workers::{self, Workers};

/// Prepare the resets of the envs `which` (ascending; `seed(i)` their seeds; row `i` of
/// `plant_params`, `N_PLANT_PARAMS` values per env, set over env `i`'s sampled plant) into
/// `prepared` (emptied first; entry `k` is env `which[k]`'s) without changing any env, in
/// parallel above a few. One buffer, which the pool keeps from call to call, holds them all: a box
/// per reset cost each an allocation and a free, and a new buffer per call its page faults. The
/// first error is the lowest env's, the same for any thread count, and leaves `prepared` empty.
pub(crate) fn prepare_resets(
    envs: &[Env],
    workers: &Workers,
    which: &[usize],
    seed: impl Fn(usize) -> Option<u64> + Sync,
    plant_params: Option<&[f64]>,
    prepared: &mut Vec<PreparedReset>,
) -> Result<()> {
    prepared.clear();
    // the prepared resets (with their application) must fit: an error, not an abort
    crate::limits::probe_large(
        "num_envs",
        which.len() * 2 * std::mem::size_of::<PreparedReset>(),
        "the resets",
    )?;
    let k = crate::randomize::N_PLANT_PARAMS;
    let now = std::time::Instant::now();
    // (each reset is about 1 KB: pushed as it comes and its start set in place, it is moved
    // once less than through a closure that returns it)
    let prepare_into = |i: usize, into: &mut Vec<PreparedReset>| -> Result<()> {
        let row = plant_params.map(|p| &p[i * k..(i + 1) * k]);
        into.push(envs[i].prepare_reset_with(seed(i), row)?);
        if let Some(p) = into.last_mut() {
            p.set_started(now);
        }
        Ok(())
    };
    prepared.reserve(which.len());
    let outcome = if which.len() < PARALLEL_THRESHOLD / 8 || workers.threads() <= 1 {
        which.iter().try_for_each(|&i| prepare_into(i, prepared))
    } else {
        let size = workers::run_size(which.len(), workers.threads(), 1);
        let fill = |ids: &[usize]| -> Result<Vec<PreparedReset>> {
            let mut run = Vec::with_capacity(ids.len());
            ids.iter().try_for_each(|&i| prepare_into(i, &mut run))?;
            Ok(run)
        };
        // (in env order: the first error is the lowest env's)
        workers
            .map(which.chunks(size).collect(), fill)
            .into_iter()
            .try_for_each(|run| {
                prepared.extend(run?);
                Ok(())
            })
    };
    if outcome.is_err() {
        prepared.clear();
    }
    outcome
}

/// The prepared resets of a run of envs: `which` (ascending env indices) and `prepared`, entry
/// `k` env `which[k]`'s ([`prepare_resets`]). Split by env ranges as the envs are, so that no
/// per-env table is built for a call.
pub(crate) struct Pending<'p> {
    which: &'p [usize],
    prepared: &'p mut [PreparedReset],
}

impl<'p> Pending<'p> {
    /// The resets `prepared` of the envs `which` (as [`prepare_resets`] left them).
    pub(crate) fn new(which: &'p [usize], prepared: &'p mut [PreparedReset]) -> Self {
        debug_assert_eq!(which.len(), prepared.len());
        Self { which, prepared }
    }

    /// Those of the envs below `end`, split off the front.
    fn split_below(&mut self, end: usize) -> Pending<'p> {
        let k = self.which.partition_point(|&i| i < end);
        let (which, rest) = self.which.split_at(k);
        let (prepared, rest_prepared) = std::mem::take(&mut self.prepared).split_at_mut(k);
        (self.which, self.prepared) = (rest, rest_prepared);
        Pending { which, prepared }
    }

    /// The reset of env `i`, the next env of the run, if it has one (taken from the front).
    fn take(&mut self, i: usize) -> Option<&'p mut PreparedReset> {
        self.split_below(i + 1).prepared.iter_mut().next()
    }
}

/// Run `task(i)` on every env `i` with its prepared reset from `pending` (taken), writing row
/// `i` of `out`: in parallel runs of envs above [`PARALLEL_THRESHOLD`], so that the gathering is
/// not a serial pass after the parallel one and each env's rows are written while its state is
/// in the cache. Each env's work and rows are its own, so the results are the same for any
/// chunking and thread count. Every env runs; the first error (by env index) is returned.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_all(
    envs: &mut [Env],
    pending: &mut Pending,
    workers: &Workers,
    mode: AutoReset,
    task: &(impl Fn(usize) -> Task + Sync),
    out: &mut OutputsMut<'_>,
    d: usize,
    lanes: Option<&LaneStore>,
) -> Result<()> {
    let n = envs.len();
    let threads = workers.threads();
    if n < PARALLEL_THRESHOLD || threads <= 1 {
        return run_envs(envs, pending, 0, mode, task, &mut out.reborrow(), d, lanes);
    }
    // runs of envs (at least 16, whole blocks of the SIMD kernel's lanes), each with its rows;
    // the outcomes in env order, so that the first error is the lowest env's
    let size = workers::run_size(n, threads, 16).next_multiple_of(LANES);
    let mut runs = Vec::with_capacity(n.div_ceil(size));
    let (mut envs, mut out, mut first) = (envs, out.reborrow(), 0);
    while !envs.is_empty() {
        let k = size.min(envs.len());
        let (e, rest) = envs.split_at_mut(k);
        let p = pending.split_below(first + k);
        let (o, rest_out) = out.split_at(k, d);
        runs.push((first, e, p, o));
        (envs, out, first) = (rest, rest_out, first + k);
    }
    workers
        .map(runs, |(first, e, mut p, mut o)| {
            run_envs(e, &mut p, first, mode, task, &mut o, d, lanes)
        })
        .into_iter()
        .collect()
}

/// [`run_task`] over a run of envs in order (env `first + j` of the engine, row `j` of `out`),
/// each env's cache lines hinted while the one before it steps (`Env::prefetch`;
/// ARCHITECTURE.md §6); with `lanes`, block by block through the SIMD kernel (`first` is then a
/// block's first env). Every env runs; the first error is returned.
#[allow(clippy::too_many_arguments)]
fn run_envs(
    envs: &mut [Env],
    pending: &mut Pending,
    first: usize,
    mode: AutoReset,
    task: &impl Fn(usize) -> Task,
    out: &mut OutputsMut<'_>,
    d: usize,
    lanes: Option<&LaneStore>,
) -> Result<()> {
    let mut outcome = Ok(());
    if let Some(lanes) = lanes {
        for j in (0..envs.len()).step_by(LANES) {
            let end = (j + LANES).min(envs.len());
            if let Some(next) = envs.get(end) {
                next.prefetch_lane();
            }
            let mut lane_envs: [Option<&mut Env>; LANES] = Default::default();
            let mut tasks = [None; LANES];
            let mut prepared: [Option<&mut PreparedReset>; LANES] = Default::default();
            for (l, e) in envs[j..end].iter_mut().enumerate() {
                lane_envs[l] = Some(e);
                tasks[l] = Some(task(first + j + l));
            }
            let block = pending.split_below(first + end);
            for (p, &i) in block.prepared.iter_mut().zip(block.which) {
                prepared[i - (first + j)] = Some(p);
            }
            let mut errors: [Option<GimbalError>; LANES] = Default::default();
            let mut rows = Rows::Block { out, row0: j };
            lanes.run_block(
                (first + j) / LANES,
                &mut lane_envs,
                &tasks,
                &mut prepared,
                mode,
                &mut rows,
                d,
                &mut errors,
            );
            if let (Some(e), true) = (errors.into_iter().flatten().next(), outcome.is_ok()) {
                outcome = Err(e);
            }
        }
        return outcome;
    }
    for j in 0..envs.len() {
        if let Some(next) = envs.get(j + 1) {
            next.prefetch();
        }
        let prepared = pending.take(first + j);
        let r = run_task(&mut envs[j], task(first + j), mode, prepared, out, j, d);
        if let (Err(e), true) = (r, outcome.is_ok()) {
            outcome = Err(env_error(first + j, &e));
        }
    }
    outcome
}

#[cfg(test)]
mod tests {
    use super::super::pool::{batch, Pool};
    use super::super::{AutoReset, Kernel, Outputs};
    use crate::task::{TaskConfig, TaskKind};

    const N: usize = 4;
    /// The env whose episodes after its first cannot be drawn.
    const BAD: usize = 2;

    fn cfg() -> TaskConfig {
        TaskConfig {
            episode_steps: 3,
            ..TaskConfig::for_task(TaskKind::Compensation)
        }
    }

    /// Env `i`'s next resets fail (`fail`) or succeed again.
    fn fail_resets(p: &Pool, i: usize, fail: bool) {
        // SAFETY: nothing is in flight and the test holds the pool
        #[allow(unsafe_code)]
        let envs = unsafe { p.shared.envs_mut() };
        envs[i].fail_from_episode = fail.then_some(1);
    }

    /// Every env's episode key, step count flag and observation.
    fn states(p: &Pool) -> Vec<((u64, u64), bool, Vec<f32>)> {
        (0..N)
            .map(|i| {
                p.with_env(i, |e| (e.episode_key(), e.needs_reset(), e.obs().to_vec()))
                    .unwrap()
            })
            .collect()
    }

    /// After the failed SAME_STEP reset of env `BAD`: every env's step stood, the others are in
    /// their next episode, `BAD` is ended with its final observation as its observation.
    fn check_after_failed_reset(p: &Pool) {
        for (i, (key, ended, _)) in states(p).into_iter().enumerate() {
            assert_eq!(key, (7 + i as u64, u64::from(i != BAD)), "env {i}");
            assert_eq!(ended, i == BAD, "env {i}");
        }
    }

    #[test]
    fn a_failed_same_step_reset_keeps_the_step_and_the_next_step_resets_first() {
        for kernel in [Kernel::Scalar, Kernel::Simd] {
            failed_same_step_reset(kernel);
        }
    }

    fn failed_same_step_reset(kernel: Kernel) {
        let mut p = batch(&cfg(), N, AutoReset::SameStep, Some(1), kernel).unwrap();
        let d = p.obs_dim();
        let mut out = Outputs::new(N, d);
        p.reset(Some(7), None, &mut out.view()).unwrap();
        fail_resets(&p, BAD, true);
        let a = [0.1; 2 * N];
        for _ in 0..2 {
            p.step(&a, &mut out.view()).unwrap();
        }
        // the third step ends every episode; env BAD's reset cannot be drawn
        let e = p.step(&a, &mut out.view()).unwrap_err().to_string();
        assert!(e.contains("env 2") && e.contains("episode 1 cannot be drawn"), "{e}");
        assert!(out.has_final.iter().all(|f| *f) && out.stepped.iter().all(|s| *s));
        check_after_failed_reset(&p);
        let row = BAD * d..(BAD + 1) * d;
        assert_eq!(out.obs[row.clone()], out.final_obs[row.clone()]);
        assert_eq!(&out.obs[row], p.env(BAD).unwrap().obs());
        // the next step resets env BAD first; while that fails, the step is refused and no env
        // changes
        let before = states(&p);
        let e = p.step(&a, &mut out.view()).unwrap_err().to_string();
        assert!(e.contains("episode 1 cannot be drawn"), "{e}");
        assert_eq!(states(&p), before);
        // once it can be drawn, the step resets env BAD (its action ignored) and steps the others
        fail_resets(&p, BAD, false);
        p.step(&a, &mut out.view()).unwrap();
        assert_eq!(out.stepped, [true, true, false, true]);
        assert!(!out.has_final.iter().any(|f| *f));
        assert_eq!(p.env(BAD).unwrap().episode_key(), (7 + BAD as u64, 1));
    }

    /// Resets prepared in parallel runs: one that cannot be drawn refuses the call with every env
    /// as it was and no prepared reset left behind.
    #[test]
    fn a_failed_parallel_reset_leaves_every_env_as_it_was() {
        for kernel in [Kernel::Scalar, Kernel::Simd] {
            let n = 70;
            let mut p = batch(&cfg(), n, AutoReset::NextStep, Some(2), kernel).unwrap();
            let mut out = Outputs::new(n, p.obs_dim());
            p.reset(Some(7), None, &mut out.view()).unwrap();
            p.step(&vec![0.1; 2 * n], &mut out.view()).unwrap();
            for i in [51, 64] {
                fail_resets(&p, i, true);
            }
            let before: Vec<_> = (0..n)
                .map(|i| p.with_env(i, |e| format!("{:?}", e.info())).unwrap())
                .collect();
            let e = p.reset(None, None, &mut out.view()).unwrap_err().to_string();
            assert!(e.contains("episode 1 cannot be drawn"), "{e}");
            let after: Vec<_> = (0..n)
                .map(|i| p.with_env(i, |e| format!("{:?}", e.info())).unwrap())
                .collect();
            assert_eq!(before, after);
            assert!(p.prepared.is_empty());
            for i in [51, 64] {
                fail_resets(&p, i, false);
            }
            p.reset(None, None, &mut out.view()).unwrap();
            assert!((0..n).all(|i| p.env(i).unwrap().episode_key().1 == 1));
        }
    }

    #[test]
    fn a_failed_same_step_reset_in_the_background_is_that_envs_recv_error() {
        for kernel in [Kernel::Scalar, Kernel::Simd] {
            failed_background_reset(kernel);
        }
    }

    fn failed_background_reset(kernel: Kernel) {
        let mut p = Pool::with_kernel(&cfg(), N, 2, AutoReset::SameStep, Some(2), kernel).unwrap();
        let d = p.obs_dim();
        let mut out = Outputs::new(N, d);
        p.reset(Some(7), None, &mut out.view()).unwrap();
        fail_resets(&p, BAD, true);
        let all: Vec<usize> = (0..N).collect();
        let a = [0.1; 2 * N];
        let mut ids = Vec::new();
        for _ in 0..2 {
            p.send(&all, &a).unwrap();
            p.recv(N, &mut out.view(), &mut ids).unwrap();
        }
        p.send(&all, &a).unwrap();
        let e = p.recv(N, &mut out.view(), &mut ids).unwrap_err().to_string();
        assert!(e.contains("env 2") && e.contains("episode 1 cannot be drawn"), "{e}");
        // env BAD is out of flight, the others stay ready
        assert_eq!(p.in_flight(), N - 1);
        p.recv(N - 1, &mut out.view(), &mut ids).unwrap();
        ids.sort_unstable();
        assert_eq!(ids, [0, 1, 3]);
        check_after_failed_reset(&p);
        // sent again, env BAD is reset first: while that fails it is refused unchanged
        let before = states(&p);
        p.send(&[BAD], &[0.1, 0.1]).unwrap();
        let e = p.recv(1, &mut out.view(), &mut ids).unwrap_err().to_string();
        assert!(e.contains("episode 1 cannot be drawn"), "{e}");
        assert_eq!(states(&p), before);
        fail_resets(&p, BAD, false);
        p.send(&[BAD], &[0.1, 0.1]).unwrap();
        p.recv(1, &mut out.view(), &mut ids).unwrap();
        assert_eq!((ids.as_slice(), out.stepped[0]), ([BAD].as_slice(), false));
        assert_eq!(p.env(BAD).unwrap().episode_key(), (7 + BAD as u64, 1));
    }
}
