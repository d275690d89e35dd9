//! The engine (ARCHITECTURE.md §6, "The engine"): one generic pool of N environments
//! ([`Pool`]), EnvPool-style. `send`/`recv` step any subset of the envs in the background and
//! hand back the first `batch_size` that finished; synchronous stepping is the case batch size =
//! N ([`Pool::step`], and [`Batch`], the synchronous face), run as one pass of the calling thread
//! and its workers into the caller's buffers. Every env draws from its own counter-based streams
//! (ARCHITECTURE.md §5), so the results are bitwise the same for any thread count, batch size and
//! way of stepping.
//!
//! - `task.rs`: what the engine does with one env ([`pool`]'s tasks, autoreset, failed steps),
//!   written once for both ways of stepping, and the synchronous passes over all envs;
//! - `crate::workers`: the one thread system (fork-join jobs of the caller and its workers,
//!   background jobs of the workers);
//! - `flight.rs`: the envs and what they share with the workers (queues, staging rows), and who
//!   may touch an env when; `send.rs`: `send`/`recv`; `pool.rs`: the pool and its synchronous
//!   calls;
//! - the output fields are listed once, in [`fields`]; [`outputs`] derives the buffers from them.

mod actions;
mod env_task;
pub mod fields;
mod flight;
pub mod kernel;
pub mod outputs;
pub mod pool;
mod send;
mod task;

use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};
pub use kernel::Kernel;
pub use outputs::{Outputs, OutputsMut};
pub use pool::Pool;
pub use send::RecvFields;

use crate::task::{Env, TaskConfig};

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
pub use crate::workers::MAX_THREADS;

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

/// The synchronous face of the engine: a [`Pool`] whose batch is every env, stepped by the
/// calling thread and `num_threads - 1` workers (started at the first parallel call).
pub struct Batch(Pool);

impl std::fmt::Debug for Batch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Batch")
            .field("n", &self.len())
            .field("mode", &self.mode())
            .finish()
    }
}

impl Batch {
    /// `n` envs of `cfg`; `num_threads`: the threads that step it, the calling thread included
    /// (`Some(1)`: the calling thread only; `None`: rayon's default count, `RAYON_NUM_THREADS` or
    /// all cores).
    pub fn new(cfg: &TaskConfig, n: usize, mode: AutoReset, num_threads: Option<usize>) -> Result<Self> {
        Self::with_kernel(cfg, n, mode, num_threads, Kernel::Auto)
    }

    /// [`Batch::new`] stepped by `kernel`.
    pub fn with_kernel(
        cfg: &TaskConfig,
        n: usize,
        mode: AutoReset,
        num_threads: Option<usize>,
        kernel: Kernel,
    ) -> Result<Self> {
        pool::batch(cfg, n, mode, num_threads, kernel).map(Self)
    }

    /// The kernel that steps it: `Simd` or `Scalar` ([`Kernel::resolved`]; `Scalar` too where no
    /// env of the task can use the lanes).
    pub fn kernel(&self) -> Kernel {
        self.0.kernel()
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.0.len()
    }
    /// As [`Pool::lane_steps`].
    pub fn lane_steps(&self) -> u64 {
        self.0.lane_steps()
    }
    /// Never empty.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    /// Observation size.
    pub fn obs_dim(&self) -> usize {
        self.0.obs_dim()
    }
    /// The autoreset mode.
    pub fn mode(&self) -> AutoReset {
        self.0.mode()
    }
    /// Env `i` (a batch has no env in flight).
    #[allow(
        clippy::expect_used,
        reason = "a Batch never sends, so every env in range is its caller's"
    )]
    pub fn env(&self, i: usize) -> &Env {
        assert!(i < self.len(), "env index {i} out of range (num_envs = {})", self.len());
        self.0.env(i).expect("a Batch has no env in flight")
    }

    /// Env `i`'s row of query `q` (as [`Pool::query_row`]: without bringing the env up to date
    /// from the SIMD kernel's lanes; `None` where `q` is not a query). Panics when `i` is out of
    /// range.
    #[allow(
        clippy::expect_used,
        reason = "a Batch never sends, so every env in range is its caller's"
    )]
    pub fn query_row(&self, q: &fields::Field, i: usize) -> Option<outputs::QueryRow> {
        assert!(i < self.len(), "env index {i} out of range (num_envs = {})", self.len());
        self.0.query_row(q, i).expect("a Batch has no env in flight")
    }

    /// As [`Pool::reset`].
    pub fn reset(&mut self, seed: Option<u64>, mask: Option<&[bool]>, out: &mut OutputsMut<'_>) -> Result<()> {
        self.0.reset(seed, mask, out)
    }

    /// As [`Pool::reset_each`].
    pub fn reset_each(&mut self, seeds: &[Option<u64>], mask: Option<&[bool]>, out: &mut OutputsMut<'_>) -> Result<()> {
        self.0.reset_each(seeds, mask, out)
    }

    /// As [`Pool::reset_each_with`].
    pub fn reset_each_with(
        &mut self,
        seeds: &[Option<u64>],
        mask: Option<&[bool]>,
        plant_params: Option<&[f64]>,
        out: &mut OutputsMut<'_>,
    ) -> Result<()> {
        self.0.reset_each_with(seeds, mask, plant_params, out)
    }

    /// As [`Pool::step`].
    pub fn step(&mut self, actions: &[f64], out: &mut OutputsMut<'_>) -> Result<()> {
        self.0.step(actions, out)
    }

    /// The pool (the same envs, with the asynchronous calls too).
    pub fn into_pool(self) -> Pool {
        self.0
    }
}
