//! The engine's asynchronous calls, EnvPool's `send`/`recv` (ARCHITECTURE.md §6, "The engine"):
//! [`Pool::send`] and [`Pool::send_reset`] check everything first, then queue the envs' tasks and
//! start the background job, which the workers run ([`super::flight`]); [`Pool::recv`] and
//! [`Pool::recv_ids`] wait for finished envs and copy their staging rows out.

use std::time::Duration;

use super::fields::{FieldMask, Role};
use super::flight::{lock, take_front};
use super::pool::{ended_error, Pool};
use super::task::Task;
use super::{AutoReset, OutputsMut};
use crate::error::{GimbalError, Result};

/// The outputs a `recv` copies out ([`Pool::recv_fields`]): the buffers of `buffers`, and
/// always [`RecvFields::always`]'s.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecvFields {
    /// The buffers copied.
    pub buffers: FieldMask,
    /// The episode statistics among `buffers` only when one of the envs received ended its
    /// episode (for a caller that reads them only then: the vector env's results).
    pub episode_if_ended: bool,
}

impl RecvFields {
    /// Every output, as [`Pool::recv`] copies them.
    pub const ALL: RecvFields = RecvFields {
        buffers: FieldMask::ALL,
        episode_if_ended: false,
    };

    /// The buffers every `recv` copies: the results and `stepped` (which say whether an env
    /// ended).
    pub fn always() -> FieldMask {
        FieldMask::of(|f| {
            matches!(
                f.role,
                Role::Obs | Role::Reward | Role::Terminated | Role::Truncated | Role::Stepped
            )
        })
    }
}

impl Pool {
    /// Mark the envs `ids` in flight once they are checked (in range, distinct, not in flight)
    /// with the actions for them; on an error nothing changes. One pass over `ids` marks them
    /// and finds a repeat as an env marked already, told from one in flight only then. The
    /// actions to step with come back when they are not `actions` as given ([`Self::check_envs`]).
    fn claim(&mut self, ids: &[usize], actions: Option<&[f64]>) -> Result<Option<Vec<f64>>> {
        self.check_open("send")?;
        let n = self.len();
        if ids.is_empty() {
            return Err(GimbalError::config("env_ids", "no env ids given"));
        }
        for (k, &i) in ids.iter().enumerate() {
            if i < n && !self.in_flight[i] {
                self.in_flight[i] = true;
                continue;
            }
            self.release(&ids[..k]);
            return Err(if i >= n {
                GimbalError::config(
                    "env_ids",
                    format!("env_ids[{k}] = {i} is out of range (num_envs = {n})"),
                )
            } else if ids[..k].contains(&i) {
                GimbalError::config("env_ids", format!("env {i} appears twice (env_ids[{k}])"))
            } else {
                GimbalError::config(
                    "env_ids",
                    format!("env {i} is already in flight (sent, not yet received): recv() it before sending it again"),
                )
            });
        }
        let checked = self.check_envs(ids, actions);
        if checked.is_err() {
            self.release(ids);
        }
        checked
    }

    /// Take the envs `ids`, marked by [`Pool::claim`], out of flight again.
    fn release(&mut self, ids: &[usize]) {
        for &i in ids {
            self.in_flight[i] = false;
        }
    }

    /// Check the actions for `ids` (`None`: a reset, which any env can take) and that each env
    /// can take a step; nothing changes. `Some`: the actions to step with, where a non-finite
    /// action of an env that the step resets (its action ignored) was replaced.
    fn check_envs(&self, ids: &[usize], actions: Option<&[f64]>) -> Result<Option<Vec<f64>>> {
        let Some(actions) = actions else { return Ok(None) };
        if actions.len() != 2 * ids.len() {
            return Err(GimbalError::Shape {
                what: "actions".into(),
                expected: format!("({}, 2) (one row per env id)", ids.len()),
                got: format!("{} values", actions.len()),
            });
        }
        let disabled = self.mode() == AutoReset::Disabled;
        // (an env that ended is reset by this step, NEXT_STEP: its action is ignored)
        let cleaned = super::actions::step_actions(actions, |row| {
            // SAFETY: as below (env `ids[row]` is claimed, not yet queued)
            #[allow(unsafe_code)]
            let env = unsafe { self.shared.env_as_is(ids[row]) };
            !disabled && env.needs_reset()
        })?;
        for &i in ids {
            if self.known_reset[i] && !disabled {
                continue;
            }
            // SAFETY: env `i` was not in flight before this call claimed it, and it is not yet
            // queued, so no worker can reach it and the caller owns it; what is read of it the
            // SIMD kernel keeps current
            #[allow(unsafe_code)]
            let env = unsafe { self.shared.env_as_is(i) };
            if env.plant().is_none() {
                return Err(GimbalError::config(
                    "env_ids",
                    format!("env {i} has not been reset: call reset() or async_reset() before sending it actions"),
                ));
            }
            if disabled && env.needs_reset() {
                return Err(ended_error(i));
            }
        }
        Ok(match cleaned {
            std::borrow::Cow::Owned(replaced) => Some(replaced),
            std::borrow::Cow::Borrowed(_) => None,
        })
    }

    /// Queue `task(k)` for env `ids[k]` (claimed) and start the workers on the queue.
    fn submit(&mut self, ids: &[usize], task: impl Fn(usize) -> Task) {
        for (k, &i) in ids.iter().enumerate() {
            // SAFETY: env `i` is claimed and not yet queued, so the caller owns it
            #[allow(unsafe_code)]
            unsafe {
                self.shared.set_task(i, task(k));
            }
        }
        self.n_in_flight += ids.len();
        lock(&self.shared.queues).todo.extend(ids.iter().copied());
        if !self.workers.start(&self.drain) {
            // no worker could be started: the caller runs the queue itself
            self.shared.drain();
        }
    }

    /// Queue steps of the envs `ids` with `actions` (`ids.len() x 2`, row-major) and return at
    /// once. Refused, with nothing sent, for ids out of range, repeated or in flight, actions of
    /// another size or not finite, an env never reset, or (DISABLED) an env that ended.
    pub fn send(&mut self, ids: &[usize], actions: &[f64]) -> Result<()> {
        let replaced = self.claim(ids, Some(actions))?;
        let actions = replaced.as_deref().unwrap_or(actions);
        for &i in ids {
            self.known_reset[i] = true; // (checked: each has a plant)
        }
        self.submit(ids, |k| Task::Step([actions[2 * k], actions[2 * k + 1]]));
        Ok(())
    }

    /// Queue resets of the envs `ids`, env `ids[k]` with `seeds[k]` (`None`: its next episode).
    pub fn send_reset(&mut self, ids: &[usize], seeds: &[Option<u64>]) -> Result<()> {
        self.claim(ids, None)?;
        if seeds.len() != ids.len() {
            self.release(ids);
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
        self.shared.wait_until(timeout, k, |done| done.len() >= k)
    }

    /// The first `k` envs that finished, in completion order: their ids into `ids` and their
    /// rows into rows `0..k` of `out` (at least `k` rows in every buffer), waiting for them. They are no longer
    /// in flight. If an env's task failed, that env is dropped from flight, the error (naming
    /// it) returned and the others stay ready; the env is as its task left it (a reset that
    /// failed changed nothing; a SAME_STEP reset that failed left the step applied and the env
    /// ended, see `super::task`).
    pub fn recv(&mut self, k: usize, out: &mut OutputsMut<'_>, ids: &mut Vec<usize>) -> Result<()> {
        self.recv_fields(k, out, ids, RecvFields::ALL).map(|_| ())
    }

    /// As [`Pool::recv`], copying out only the outputs `fields` names (and
    /// [`RecvFields::always`]'s): the rows of the other buffers of `out` are left as they were.
    /// Those buffers need only hold `k` rows (others may be empty): the caller may receive into
    /// new arrays of `k` rows. Whether the episode statistics among `fields` were copied (with
    /// `episode_if_ended`, only when one of the envs ended; always otherwise).
    pub fn recv_fields(
        &mut self,
        k: usize,
        out: &mut OutputsMut<'_>,
        ids: &mut Vec<usize>,
        fields: RecvFields,
    ) -> Result<bool> {
        out.check_rows(k, self.obs_dim(), fields.buffers.union(RecvFields::always()))?;
        self.check_recv(k)?;
        while !self.wait_ready(k, Duration::from_secs(3600)) {
            self.check_open("recv")?;
        }
        let mut taken = Vec::with_capacity(k);
        take_front(&mut lock(&self.shared.queues).done, k, &mut taken);
        self.take(taken, out, ids, fields)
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
        self.shared.wait_until(timeout, 1, |done| {
            done.iter().filter(|&&i| wanted[i]).count() == ids.len()
        })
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
        self.take(ids.to_vec(), out, &mut got, RecvFields::ALL).map(|_| ())
    }

    /// Drop the envs of `taken` whose task failed from flight and return the first error,
    /// putting the good ones back at the front of the completion queue; nothing if none failed.
    fn drop_failed(&mut self, taken: &[usize]) -> Result<()> {
        let mut first_error = None;
        let mut good = Vec::with_capacity(taken.len());
        for &i in taken {
            // SAFETY: `i` was in `done`, so the caller owns it
            #[allow(unsafe_code)]
            match unsafe { self.shared.take_error(i) } {
                Some(e) => {
                    self.in_flight[i] = false;
                    self.n_in_flight -= 1;
                    first_error.get_or_insert(e);
                }
                None => good.push(i),
            }
        }
        let Some(e) = first_error else { return Ok(()) };
        let mut q = lock(&self.shared.queues);
        for &i in good.iter().rev() {
            q.done.push_front(i);
        }
        Err(e)
    }

    /// Mark `taken` (finished, out of the completion queue) received and copy their rows (the
    /// outputs `fields` names) to rows `0..` of `out`, or, if any failed, put the good ones back
    /// at the front of the completion queue and return the first error. Whether the episode
    /// statistics were copied (as [`Pool::recv_fields`]).
    fn take(
        &mut self,
        taken: Vec<usize>,
        out: &mut OutputsMut<'_>,
        ids: &mut Vec<usize>,
        fields: RecvFields,
    ) -> Result<bool> {
        // (when no task failed, the envs' errors need not be read)
        if self.shared.errors_waiting() {
            self.drop_failed(&taken)?;
        }
        ids.clear();
        let episode = FieldMask::of(|f| matches!(f.role, Role::Episode(_)));
        let buffers = fields.buffers.union(RecvFields::always());
        let (now, if_ended) = if fields.episode_if_ended {
            (buffers.without(episode), buffers.intersection(episode))
        } else {
            (buffers, FieldMask(0))
        };
        // SAFETY (both): the envs of `taken` were in `done`, so the caller owns them
        #[allow(unsafe_code)]
        unsafe {
            self.shared.gather_rows(&taken, out, now);
        }
        let k = taken.len();
        // (none to copy when `fields` has no statistics: the rows need not be looked at)
        let episode_copied = !fields.episode_if_ended
            || (if_ended != FieldMask(0) && (0..k).any(|j| out.stepped[j] && (out.terminated[j] || out.truncated[j])));
        if fields.episode_if_ended && episode_copied {
            #[allow(unsafe_code)]
            unsafe {
                self.shared.gather_rows(&taken, out, if_ended);
            }
        }
        for &i in &taken {
            self.in_flight[i] = false;
        }
        self.n_in_flight -= taken.len();
        ids.extend_from_slice(&taken);
        Ok(episode_copied)
    }
}
