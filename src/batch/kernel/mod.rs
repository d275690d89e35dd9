//! The kernels that step a batch's envs (ARCHITECTURE.md §6, "Kernels"): the scalar code, one env
//! at a time (`task::Env::step`), and a SIMD kernel that steps four envs in one instruction stream.
//!
//! The SIMD kernel keeps the hot state of the envs it steps as struct-of-arrays, four lanes a
//! block ([`block`]): block `b` holds envs `4b..4b + 4`. A step of a block ([`step`]) computes, lane
//! by lane, the scalar code's operations in the scalar code's order (no fused multiply-add, sines
//! and cosines of `libm`'s bits, [`sincos`]), so its results are bitwise the scalar kernel's (the
//! tests compare the two over the three tasks, the three autoreset modes and random batch sizes).
//! A lane is used for an env on the usual path (see [`block`]); the others of its block, an env
//! that resets, and an env whose step leaves the usual path (an error or a divergence: the scalar
//! code then steps it from where it was) step in the scalar code in the same pass. The env is
//! written back from its lane where the scalar code or a query needs it ([`LaneStore::sync_env`]),
//! so its lane holds the truth between those points.
//!
//! [`Kernel::Auto`] (the default) is the SIMD kernel on CPUs with AVX2 and FMA (detected at run
//! time; the wheel is built for the baseline x86-64) and the scalar code elsewhere; `Simd` asks for
//! the lanes anyway (portable lanes where AVX2 is missing), `Scalar` for the scalar code.

// (the lanes' loops index several arrays by lane, component or stage at once, as the scalar
// code's expressions do)
#[allow(clippy::needless_range_loop)]
mod block;
mod lanes;
mod model;
#[allow(clippy::needless_range_loop, clippy::excessive_precision)]
mod sincos;
#[allow(clippy::needless_range_loop)]
mod step;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};

use serde::{Deserialize, Serialize};

use super::env_task::{env_error, finish_row, run_task, Task};
use super::outputs::{episode_key_row, OutputsMut};
use super::AutoReset;
use crate::error::{GimbalError, Result};
use crate::task::observation::MAX_OBS_DIM;
use crate::task::{Env, PreparedReset, TaskConfig};
use block::{Block, Consts};
pub(crate) use lanes::LANES;
use lanes::{Lane, Portable};
use step::Inputs;

/// Which kernel steps a batch's envs (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kernel {
    /// The fastest the CPU supports: `Simd` with AVX2 and FMA, else `Scalar`.
    #[default]
    Auto,
    /// Four envs per instruction stream (AVX2 lanes, or portable ones where AVX2 is missing).
    Simd,
    /// One env at a time.
    Scalar,
}

impl Kernel {
    /// `"auto"`, `"simd"` or `"scalar"`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "auto" => Ok(Self::Auto),
            "simd" => Ok(Self::Simd),
            "scalar" => Ok(Self::Scalar),
            other => Err(GimbalError::config(
                "kernel",
                format!("unknown kernel {other:?}; expected \"simd\", \"scalar\" or \"auto\""),
            )),
        }
    }

    /// The serde name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Simd => "simd",
            Self::Scalar => "scalar",
        }
    }

    /// Whether this CPU has AVX2 and FMA (the AVX2 lanes' instruction set, x86-64-v3).
    pub fn avx2_available() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        false
    }

    /// What `self` runs on this CPU: `Simd` or `Scalar`.
    pub fn resolved(self) -> Self {
        match self {
            Self::Auto if Self::avx2_available() => Self::Simd,
            Self::Auto => Self::Scalar,
            k => k,
        }
    }
}

/// The lanes' instruction set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Isa {
    /// AVX2 and FMA were detected.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    Portable,
}

/// A block's lanes and its envs' acceleration rings.
#[derive(Debug)]
struct BlockData {
    block: Block,
    ring: Box<[Lane]>,
}

/// The SIMD kernel's state of a batch: one block per four envs, each behind its own lock (the
/// synchronous passes take them uncontended; a query of one env takes its block's).
#[derive(Debug)]
pub(crate) struct LaneStore {
    consts: Consts,
    isa: Isa,
    blocks: Box<[Mutex<BlockData>]>,
    /// Env-steps the lanes have taken (diagnostics: `Pool::lane_steps`).
    steps: AtomicU64,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl LaneStore {
    /// The lanes of `n` envs of `cfg` (their first env `env0`) for `kernel`; `None` for the scalar
    /// kernel or where no env of the batch could use a lane (`block::Consts::new`).
    pub(crate) fn new(cfg: &TaskConfig, env0: &Env, n: usize, kernel: Kernel) -> Option<Self> {
        if kernel.resolved() != Kernel::Simd {
            return None;
        }
        let consts = Consts::new(cfg, &env0.pid)?;
        #[cfg(target_arch = "x86_64")]
        let isa = if Kernel::avx2_available() {
            Isa::Avx2
        } else {
            Isa::Portable
        };
        #[cfg(not(target_arch = "x86_64"))]
        let isa = Isa::Portable;
        let ring = consts.ring_len();
        let blocks = (0..n.div_ceil(LANES))
            .map(|_| {
                Mutex::new(BlockData {
                    block: Block::default(),
                    ring: vec![Lane::default(); ring].into_boxed_slice(),
                })
            })
            .collect();
        Some(Self {
            consts,
            isa,
            blocks,
            steps: AtomicU64::new(0),
        })
    }

    /// Env-steps taken in lanes so far.
    pub(crate) fn steps(&self) -> u64 {
        self.steps.load(Ordering::Relaxed)
    }

    /// Bring env `i` (`env`, owned by the caller) up to date from its lane, where the lane is
    /// ahead of it.
    pub(crate) fn sync_env(&self, i: usize, env: &mut Env) {
        let mut g = lock(&self.blocks[i / LANES]);
        let BlockData { block, ring } = &mut *g;
        block.sync(ring, i % LANES, env);
    }

    /// Run lane `l`'s task `tasks[l]` (`None`: the lane takes no part) on its env `envs[l]` of
    /// block `block` (env `4 block + l`), with its prepared reset `prepared[l]`, writing its row
    /// into `rows`: the lanes that step on the usual path in one instruction stream, the others in
    /// the scalar code (module docs). Every lane runs; lane `l`'s error is `errors[l]`, naming its
    /// env.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run_block(
        &self,
        block: usize,
        envs: &mut [Option<&mut Env>; LANES],
        tasks: &[Option<Task>; LANES],
        prepared: &mut [Option<&mut PreparedReset>; LANES],
        mode: AutoReset,
        rows: &mut Rows<'_, '_>,
        d: usize,
        errors: &mut [Option<GimbalError>; LANES],
    ) {
        let k = &self.consts;
        let mut g = lock(&self.blocks[block]);
        let BlockData { block: b, ring } = &mut *g;
        let mut input = Inputs {
            action: [[0.0; 2]; LANES],
            r_sig: Default::default(),
            r_base: Default::default(),
        };
        let mut active = 0u8;
        for l in 0..LANES {
            let (Some(env), Some(Task::Step(a))) = (envs[l].as_deref_mut(), tasks[l]) else {
                continue;
            };
            if prepared[l].is_some() || env.needs_reset || !(b.valid[l] || b.load(ring, l, env, k)) {
                continue;
            }
            active |= 1 << l;
            input.action[l] = a;
            // the references in the scalar code's order: the error's and the observation's at
            // the plant's new time, the baseline's at the step's (one evaluation where the two
            // are the same time: Env::reference_at keeps the last two)
            let t = (b.substeps[l] + k.n_sub as u64) as f64 * b.h.0[l];
            input.r_sig[l] = env.reference_at(t);
            let step = b.step[l] + 1;
            // (the episode's own end: a time limit truncates an episode that goes on, `step`)
            if k.compensation && step < k.episode_steps {
                input.r_base[l] = env.reference_at(step as f64 * k.control_dt);
            }
            env.reference_at(t);
        }
        let mut obs = [[0.0f32; MAX_OBS_DIM]; LANES];
        let committed = match (active, self.isa) {
            (0, _) => 0,
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx2` is chosen only where AVX2 and FMA were detected
            #[allow(unsafe_code)]
            (_, Isa::Avx2) => unsafe { step_avx2(k, b, ring, active, &input, &mut obs) },
            (_, Isa::Portable) => step::step::<Portable>(k, b, ring, active, &input, &mut obs),
        };
        if committed != 0 {
            self.steps
                .fetch_add(u64::from(committed.count_ones()), Ordering::Relaxed);
        }
        for l in 0..LANES {
            let (Some(env), Some(task), Some((out, row))) = (envs[l].as_deref_mut(), tasks[l], rows.get(l)) else {
                continue;
            };
            let r = if committed & (1 << l) != 0 {
                env.needs_reset = b.needs_reset[l];
                // the episode's statistics, as the scalar step adds them (the env keeps them:
                // the lane holds none)
                let info = b.info(l);
                env.statistics.add(&info, info.truncated);
                let episode = info.truncated.then(|| env.episode_stats());
                out.gather_stepped(row, d, &obs[l][..d], &info, episode_key_row(env), episode.as_ref());
                if mode == AutoReset::SameStep && b.needs_reset[l] {
                    // (the reset below changes the env: it takes the step's state first)
                    b.sync(ring, l, env);
                    b.valid[l] = false;
                }
                finish_row(env, mode, out, row, d, true)
            } else {
                let p = prepared[l].take();
                let resets = p.is_some()
                    || matches!(task, Task::Reset(_))
                    || (matches!(task, Task::Step(_)) && env.needs_reset && mode != AutoReset::Disabled);
                if resets {
                    // a reset writes all the lane holds of its env: nothing to bring back (one
                    // that fails leaves the env, and its lane, as they were)
                    let r = run_task(env, task, mode, p, out, row, d);
                    if r.is_ok() {
                        b.valid[l] = false;
                    }
                    r
                } else {
                    b.sync(ring, l, env);
                    b.valid[l] = false;
                    run_task(env, task, mode, p, out, row, d)
                }
            };
            errors[l] = r.err().map(|e| env_error(LANES * block + l, &e));
        }
    }
}

/// Where a block's lanes write their rows.
pub(crate) enum Rows<'a, 'b> {
    /// Lane `l`'s row is row `row0 + l` of `out`.
    Block {
        /// The view holding the block's rows.
        out: &'a mut OutputsMut<'b>,
        /// Lane 0's row.
        row0: usize,
    },
    /// Lane `l`'s row is row 0 of its own view (the engine's staging rows).
    Each(&'a mut [Option<OutputsMut<'b>>; LANES]),
}

impl<'b> Rows<'_, 'b> {
    fn get(&mut self, l: usize) -> Option<(&mut OutputsMut<'b>, usize)> {
        match self {
            Rows::Block { out, row0 } => Some((&mut **out, *row0 + l)),
            Rows::Each(v) => v[l].as_mut().map(|o| (o, 0)),
        }
    }
}

/// [`step::step`] on AVX2 lanes.
///
/// SAFETY (callers): the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
#[target_feature(enable = "avx2,fma")]
unsafe fn step_avx2(
    k: &Consts,
    b: &mut Block,
    ring: &mut [Lane],
    active: u8,
    input: &Inputs,
    obs: &mut [[f32; MAX_OBS_DIM]; LANES],
) -> u8 {
    step::step::<lanes::Avx2>(k, b, ring, active, input, obs)
}
