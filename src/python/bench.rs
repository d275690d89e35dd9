//! The batch's benchmark entry points (no Python in their loops): the raw stepping rate and the
//! cost of a step in which every env resets (`gimbal_gym.bench.throughput`).

use pyo3::prelude::*;

use super::errors;
use crate::batch::{AutoReset, Batch, Kernel};
use crate::task::TaskConfig;

/// Raw Rust throughput (no Python in the loop): env-steps/s of `steps` batch steps of
/// `num_envs` envs of `config` with zero actions, stepped by `kernel` (as `Batch`'s).
#[pyfunction]
#[pyo3(signature = (config, num_envs, num_threads, steps, kernel=None))]
pub(crate) fn raw_throughput(
    py: Python<'_>,
    config: &str,
    #[pyo3(from_py_with = super::arrays::num_envs_arg)] num_envs: usize,
    #[pyo3(from_py_with = super::arrays::num_threads_arg)] num_threads: usize,
    #[pyo3(from_py_with = super::arrays::steps_arg)] steps: usize,
    kernel: Option<&str>,
) -> PyResult<f64> {
    let cfg = TaskConfig::from_json(config).map_err(|e| errors::to_py(e, ""))?;
    let kernel = kernel
        .map_or(Ok(Kernel::Auto), Kernel::parse)
        .map_err(|e| errors::to_py(e, ""))?;
    py.detach(|| -> crate::Result<f64> {
        let mut b = Batch::with_kernel(&cfg, num_envs, AutoReset::NextStep, Some(num_threads), kernel)?;
        let mut out = crate::batch::Outputs::new(num_envs, b.obs_dim());
        b.reset(Some(0), None, &mut out.view())?;
        let a = vec![0.0; 2 * num_envs];
        for _ in 0..(steps / 10).max(1) {
            b.step(&a, &mut out.view())?;
        }
        let t0 = std::time::Instant::now();
        for _ in 0..steps {
            b.step(&a, &mut out.view())?;
        }
        Ok((steps * num_envs) as f64 / t0.elapsed().as_secs_f64())
    })
    .map_err(|e| errors::to_py(e, ""))
}

/// The time of a step in which every env resets against a plain step, in Rust (no Python in the
/// loop): a batch of `config` with episodes of one step (every other step resets all
/// `num_envs` envs, NEXT_STEP) and one with the configured episodes step in turn, `pairs` times
/// (after 20 to warm up); the medians `(plain_s, after_reset_s, reset_s)`, the middle one the
/// step right after the resets.
#[pyfunction]
#[pyo3(signature = (config, num_envs, num_threads, pairs, kernel=None))]
pub(crate) fn full_reset_cost(
    py: Python<'_>,
    config: &str,
    #[pyo3(from_py_with = super::arrays::num_envs_arg)] num_envs: usize,
    #[pyo3(from_py_with = super::arrays::num_threads_arg)] num_threads: usize,
    pairs: usize,
    kernel: Option<&str>,
) -> PyResult<(f64, f64, f64)> {
    let cfg = TaskConfig::from_json(config).map_err(|e| errors::to_py(e, ""))?;
    let kernel = kernel
        .map_or(Ok(Kernel::Auto), Kernel::parse)
        .map_err(|e| errors::to_py(e, ""))?;
    py.detach(|| -> crate::Result<(f64, f64, f64)> {
        let short = TaskConfig {
            episode_steps: 1,
            max_episode_steps: None,
            ..cfg.clone()
        };
        let mut plain = Batch::with_kernel(&cfg, num_envs, AutoReset::NextStep, Some(num_threads), kernel)?;
        let mut resets = Batch::with_kernel(&short, num_envs, AutoReset::NextStep, Some(num_threads), kernel)?;
        let d = plain.obs_dim();
        let (mut a, mut b) = (
            crate::batch::Outputs::new(num_envs, d),
            crate::batch::Outputs::new(num_envs, d),
        );
        plain.reset(Some(0), None, &mut a.view())?;
        resets.reset(Some(0), None, &mut b.view())?;
        let actions = vec![0.0; 2 * num_envs];
        let mut times = [Vec::new(), Vec::new(), Vec::new()];
        let timed = |batch: &mut Batch, out: &mut crate::batch::Outputs| -> crate::Result<f64> {
            let t0 = std::time::Instant::now();
            batch.step(&actions, &mut out.view())?;
            Ok(t0.elapsed().as_secs_f64())
        };
        for k in 0..pairs + 20 {
            let t = [
                timed(&mut plain, &mut a)?,
                timed(&mut resets, &mut b)?,
                timed(&mut resets, &mut b)?,
            ];
            if k >= 20 {
                for (v, x) in times.iter_mut().zip(t) {
                    v.push(x);
                }
            }
        }
        let [p, r1, r2] = times.map(|mut v| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
        });
        Ok((p, r1, r2))
    })
    .map_err(|e| errors::to_py(e, ""))
}
