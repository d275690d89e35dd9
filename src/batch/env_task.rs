//! What the engine does with one env, written once for every way of stepping (the scalar code,
//! the SIMD kernel's lanes, the asynchronous workers): a [`Task`] (a reset, or a step under an
//! autoreset mode) run by [`run_task`], the one place where the autoreset modes act, and
//! [`finish_row`], the end of a step's row. (Its own module so that the kernel and the passes over
//! all envs, `super::task`, which runs the kernel, form no module cycle.)
//!
//! Failed steps (ARCHITECTURE.md §6, "The engine"): the resets a call needs are prepared before
//! anything changes ([`crate::task::Env::prepare_reset`] draws without changing the env), so a
//! reset that cannot be drawn leaves its env as it was. The one reset that cannot be prepared
//! ahead is SAME_STEP's, drawn after its env's step has ended the episode: when it fails, the
//! step stands (its row is the ended step's, `has_final` set, `obs` the final observation), the
//! env stays ended and the task's error names it; the env's next step resets it first, as under
//! NEXT_STEP, so a reset that keeps failing refuses that step with every env as it was.

use super::outputs::OutputsMut;
use super::AutoReset;
use crate::error::{GimbalError, Result};
use crate::task::{Env, PreparedReset};

/// What an env is asked to do.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Task {
    /// Reset (`Some(seed)`: the first episode of that seed; `None`: the next episode).
    Reset(Option<u64>),
    /// Step with this action; an env that has ended (NEXT_STEP, or SAME_STEP after a failed
    /// reset) is reset instead and the action ignored.
    Step([f64; 2]),
    /// Nothing: the env's row as after a reset (the envs a masked reset leaves alone).
    Keep,
}

/// The error of env `i`'s task, naming the env: a non-finite value or a singular system keeps
/// its kind, anything else is an invalid configuration of `env {i}`.
pub(crate) fn env_error(i: usize, e: &GimbalError) -> GimbalError {
    match e {
        GimbalError::NonFinite { what } => GimbalError::non_finite(format!("env {i}: {what}")),
        GimbalError::Singular { what } => GimbalError::Singular {
            what: format!("env {i}: {what}"),
        },
        e => GimbalError::config(format!("env {i}"), e.to_string()),
    }
}

/// Run `task` on `env` under `mode` and write its row `row` of `out` (`d` observations).
/// `prepared`: the reset the task needs, prepared ahead by the caller (the synchronous calls);
/// without it the task draws its own (a failure then leaves the env as it was). Every field's
/// row but `final_obs` is written (valid where `has_final`).
#[inline]
pub(crate) fn run_task(
    env: &mut Env,
    task: Task,
    mode: AutoReset,
    prepared: Option<&mut PreparedReset>,
    out: &mut OutputsMut<'_>,
    row: usize,
    d: usize,
) -> Result<()> {
    let reset = |env: &mut Env, seed: Option<u64>, prepared: Option<&mut PreparedReset>| -> Result<()> {
        match prepared {
            Some(p) => env.apply_prepared(p),
            None => {
                let p = env.prepare_reset(seed)?;
                env.apply_reset(p);
            }
        }
        Ok(())
    };
    let stepped = match task {
        Task::Reset(seed) => {
            reset(env, seed, prepared)?;
            false
        }
        Task::Keep => false,
        Task::Step(action) => {
            // (DISABLED refuses a step of an ended env before any task runs)
            let stepped = mode == AutoReset::Disabled || !env.needs_reset();
            if stepped {
                env.step(action)?;
            } else {
                reset(env, None, prepared)?;
            }
            stepped
        }
    };
    out.gather_env(row, d, env, stepped);
    finish_row(env, mode, out, row, d, stepped)
}

/// The end of env `env`'s task once its row `row` is written (`stepped`: the task stepped it):
/// `has_final`, and under SAME_STEP the reset of an env whose episode ended, its final
/// observation kept in `final_obs` (see the module docs for a reset that fails).
pub(crate) fn finish_row(
    env: &mut Env,
    mode: AutoReset,
    out: &mut OutputsMut<'_>,
    row: usize,
    d: usize,
    stepped: bool,
) -> Result<()> {
    let ended = mode == AutoReset::SameStep && stepped && out.truncated[row];
    out.has_final[row] = ended;
    if ended {
        let r = row * d..(row + 1) * d;
        out.final_obs[r.clone()].copy_from_slice(env.obs());
        let p = env.prepare_reset(None)?;
        env.apply_reset(p);
        out.obs[r].copy_from_slice(env.obs());
    }
    Ok(())
}
