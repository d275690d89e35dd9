//! Levenberg–Marquardt training (the paper's method, as MATLAB's `trainlm`): with the Jacobian
//! `J` of all residuals, solve `(J^T J + mu I) delta = J^T e`; accept the step if the training
//! loss falls (then `mu *= mu_dec`), otherwise raise `mu *= mu_inc` and retry; stop early when
//! the validation loss has not improved for `patience` accepted steps, keeping the best
//! parameters.
//!
//! The limits against MATLAB's `trainlm` defaults ([`LmOptions::trainlm`] sets them all):
//!
//! | trainlm | default | here | [`LmOptions::default`] |
//! |---|---|---|---|
//! | `epochs` | 1000 | `max_iter` | 100 |
//! | `max_fail` | 6 | `patience` | 6 |
//! | `mu`, `mu_dec`, `mu_inc`, `mu_max` | 1e-3, 0.1, 10, 1e10 | same names | the same |
//! | `min_grad` | 1e-7 | `min_grad` | 0 (off) |
//! | `goal` | 0 | `goal` | 0 |
//! | `time` | inf | `max_seconds` | none |
//!
//! Differences that remain: `trainlm` divides the data at random 70/15/15 (train/validation/test)
//! and scales to [-1, 1] (`mapminmax`); here every `round(1 / val_fraction)`-th block of 50
//! consecutive samples is validation (85/15, no test split) and inputs/targets are z-scored, so
//! the losses and the gradient norm (`2 |J^T e| / N_e`, trainlm's measure, on normalized
//! targets) are on a different scale than MATLAB's.
//!
//! The normal equations are summed without the whole Jacobian (`normal_equations`): blocks of
//! 128 samples, `J^T J`'s lower triangle in tiles of matrix products (`matrixmultiply`'s kernel
//! through nalgebra's `gemm`), at most 16 lanes of consecutive blocks on the crate's worker
//! threads (`crate::workers`, the engine's; `LmOptions::num_threads`), added in lane order; the damped system is solved by a blocked Cholesky and the losses are summed
//! by fixed chunks. The cut depends on the data alone, so a training run gives the same bits for
//! any number of threads. The old accumulation stays as the hidden [`train_lm_reference`], the
//! baseline of `benches/lm.rs` (about 6x the instructions per iteration at the paper's size)
//! and of the tests that pin the agreement (losses within a relative 1e-9, the same damping
//! sequence: tests/learn.rs).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

use super::{
    check_loss, fit_normalization, mse, normalized, out_of_time, split, Dataset, EarlyStopping, Epoch, TrainReport,
};
use super::{
    STOP_GOAL, STOP_INTERRUPTED, STOP_MAX_ITER, STOP_MAX_SECONDS, STOP_MIN_GRAD, STOP_MU_MAX, STOP_VALIDATION,
};
use crate::control::mlp::Mlp;
use crate::error::Result;
use crate::workers::{Workers, MAX_THREADS};

/// Options of [`train_lm`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LmOptions {
    /// Maximum accepted iterations.
    pub max_iter: usize,
    /// Initial damping.
    pub mu: f64,
    /// Factor on a rejected step.
    pub mu_inc: f64,
    /// Factor on an accepted step.
    pub mu_dec: f64,
    /// Give up above this damping.
    pub mu_max: f64,
    /// Accepted steps without validation improvement before stopping.
    pub patience: usize,
    /// Fraction of the samples held out for validation.
    pub val_fraction: f64,
    /// Stop when the training loss falls below this (normalized MSE).
    pub goal: f64,
    /// Stop when the norm of the training loss's gradient, `2 |J^T e| / N_e` (normalized targets,
    /// `N_e` residuals), falls below this before a step; 0 disables it.
    pub min_grad: f64,
    /// Wall-time cap, s, checked after every accepted step (`None`: no cap).
    pub max_seconds: Option<f64>,
    /// Threads that sum the normal equations and the losses, the calling thread included
    /// (`None`: `RAYON_NUM_THREADS` or all cores). The result is the same bits for any count.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub num_threads: Option<usize>,
}

impl Default for LmOptions {
    fn default() -> Self {
        Self {
            max_iter: 100,
            mu: 1e-3,
            mu_inc: 10.0,
            mu_dec: 0.1,
            mu_max: 1e10,
            patience: 6,
            val_fraction: 0.15,
            goal: 0.0,
            min_grad: 0.0,
            max_seconds: None,
            num_threads: None,
        }
    }
}

impl LmOptions {
    /// MATLAB `trainlm`'s defaults: `epochs = 1000`, `max_fail = 6`, `min_grad = 1e-7`, the same
    /// damping schedule, `goal = 0`, no time limit (see the module docs for what still differs).
    pub fn trainlm() -> Self {
        Self {
            max_iter: 1000,
            min_grad: 1e-7,
            ..Self::default()
        }
    }

    /// Check the options, naming the field: the damping schedule must be able to end
    /// (`mu > 0`, `mu_inc > 1`, `0 < mu_dec < 1`, `mu <= mu_max` finite).
    pub fn validate(&self) -> Result<()> {
        let bad = |f: &str, why: &str| Err(crate::GimbalError::config(f, why));
        if !(self.mu.is_finite() && self.mu > 0.0) {
            return bad("mu", "must be finite and > 0");
        }
        if !(self.mu_inc.is_finite() && self.mu_inc > 1.0) {
            return bad(
                "mu_inc",
                "must be finite and > 1 (the damping grows on a rejected step)",
            );
        }
        if !(self.mu_dec > 0.0 && self.mu_dec < 1.0) {
            return bad("mu_dec", "must be in (0, 1)");
        }
        if !(self.mu_max.is_finite() && self.mu_max >= self.mu) {
            return bad("mu_max", "must be finite and >= mu");
        }
        super::check_val_fraction(self.val_fraction)?;
        if !(self.goal.is_finite() && self.goal >= 0.0) {
            return bad("goal", "must be finite and >= 0");
        }
        if !(self.min_grad.is_finite() && self.min_grad >= 0.0) {
            return bad("min_grad", "must be finite and >= 0 (0 disables it)");
        }
        if self.num_threads.is_some_and(|t| t == 0 || t > MAX_THREADS) {
            return bad(
                "num_threads",
                &format!("must be in 1..={MAX_THREADS} or None (all cores)"),
            );
        }
        super::check_max_seconds(self.max_seconds)
    }
}

/// Train `mlp` on `data` (normalization fitted first); `progress(iteration, train, val)` is
/// called after every accepted step, and training stops (keeping the best parameters so far,
/// `stop_reason` "interrupted") when it returns `ControlFlow::Break`. A non-finite initial or
/// validation loss is an error.
pub fn train_lm(
    mlp: &mut Mlp,
    data: &Dataset,
    opts: &LmOptions,
    progress: impl FnMut(usize, f64, f64) -> ControlFlow<()>,
) -> Result<TrainReport> {
    train_lm_with(mlp, data, opts, progress, Variant::Blocked)
}

/// [`train_lm`] with the normal equations summed as before the blocked accumulation (a
/// materialized Jacobian per chunk, `J^T J` by column dot products, a reduction whose grouping
/// followed rayon's splits; now summed in chunk order). Kept only as the baseline of `benches/lm.rs` and of the equivalence
/// tests (tests/learn.rs); not part of the API.
#[doc(hidden)]
pub fn train_lm_reference(
    mlp: &mut Mlp,
    data: &Dataset,
    opts: &LmOptions,
    progress: impl FnMut(usize, f64, f64) -> ControlFlow<()>,
) -> Result<TrainReport> {
    train_lm_with(mlp, data, opts, progress, Variant::Reference)
}

/// How the normal equations are summed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Variant {
    /// [`normal_equations`].
    Blocked,
    /// [`normal_equations_reference`].
    Reference,
}

fn train_lm_with(
    mlp: &mut Mlp,
    data: &Dataset,
    opts: &LmOptions,
    mut progress: impl FnMut(usize, f64, f64) -> ControlFlow<()>,
    variant: Variant,
) -> Result<TrainReport> {
    opts.validate()?;
    data.validate()?;
    if data.n_in != mlp.inputs() || data.n_out != mlp.outputs() {
        return Err(crate::GimbalError::Shape {
            what: "dataset".into(),
            expected: format!("{} inputs, {} outputs", mlp.inputs(), mlp.outputs()),
            got: format!("{}, {}", data.n_in, data.n_out),
        });
    }
    // memory: LANES partial sums of J^T J (np^2 each), the sum, its damped copy and the Cholesky
    // factor, and per lane a block of Jacobian rows in both layouts (2 x rows x np)
    let np = mlp.n_params() as f64;
    let block_rows = (BLOCK_SAMPLES * data.n_out) as f64;
    let bytes = match variant {
        Variant::Blocked => 8.0 * ((LANES as f64 + 3.0) * np * np + LANES as f64 * 2.0 * block_rows * np),
        Variant::Reference => {
            let train_rows = (data.len() as f64) * (1.0 - opts.val_fraction) * data.n_out as f64;
            8.0 * (17.0 * np * np + train_rows * np)
        }
    };
    crate::limits::check_memory(
        "mlp",
        bytes,
        &format!("Levenberg-Marquardt on a network of {np} parameters"),
    )?;
    let start = std::time::Instant::now();
    fit_normalization(mlp, data);
    let normal = normalized(mlp, data);
    let n_out = data.n_out;
    let (train, val) = split(data.len(), opts.val_fraction, 50);
    let np = mlp.n_params();
    let mut report = TrainReport::default();
    let workers = Workers::new(opts.num_threads);
    // the losses: summed in parallel by fixed chunks (Blocked), sequentially (Reference)
    let loss_of = |mlp: &Mlp, idx: &[usize]| match variant {
        Variant::Blocked => mse_chunked(&workers, mlp, &normal, idx),
        Variant::Reference => mse(mlp, &normal, idx),
    };
    let mut loss = loss_of(mlp, &train);
    let initial_val = if val.is_empty() { loss } else { loss_of(mlp, &val) };
    check_loss(loss + initial_val, || {
        "the initial loss (the network's output overflows on the data)".into()
    })?;
    let mut stop = EarlyStopping::new(initial_val, mlp.params(), opts.patience);
    let mut mu = opts.mu;
    let n_e = (train.len() * n_out) as f64;
    report.stop_reason = STOP_MAX_ITER.into();
    for it in 1..=opts.max_iter {
        let (a, g) = match variant {
            Variant::Blocked => normal_equations(&workers, mlp, &normal, &train),
            Variant::Reference => normal_equations_reference(&workers, mlp, &normal, &train),
        };
        // trainlm's gradient measure: the norm of d(MSE)/dp = -2 J^T e / N_e
        if 2.0 * g.norm() / n_e < opts.min_grad {
            report.stop_reason = STOP_MIN_GRAD.into();
            break;
        }
        let p0 = DVector::from_vec(mlp.params());
        let mut accepted = false;
        while mu <= opts.mu_max {
            let mut m = a.clone();
            for k in 0..np {
                m[(k, k)] += mu;
            }
            let delta = match variant {
                Variant::Blocked => solve_spd(m, &g),
                Variant::Reference => m.cholesky().map(|ch| ch.solve(&g)),
            };
            if let Some(delta) = delta {
                let trial = &p0 + &delta;
                mlp.set_params(trial.as_slice());
                let new_loss = loss_of(mlp, &train);
                if new_loss.is_finite() && new_loss < loss {
                    loss = new_loss;
                    mu = (mu * opts.mu_dec).max(1e-20);
                    accepted = true;
                    break;
                }
            }
            mu *= opts.mu_inc;
        }
        if !accepted {
            mlp.set_params(p0.as_slice());
            report.stop_reason = STOP_MU_MAX.into();
            break;
        }
        let v = if val.is_empty() { f64::NAN } else { loss_of(mlp, &val) };
        if !val.is_empty() {
            check_loss(v, || format!("the validation loss at iteration {it}"))?;
        }
        report.history.push(Epoch {
            iteration: it,
            train_loss: loss,
            val_loss: v,
            mu,
        });
        let interrupted = progress(it, loss, v).is_break();
        if stop.update(if val.is_empty() { loss } else { v }, || mlp.params()) {
            report.stop_reason = STOP_VALIDATION.into();
            break;
        }
        if loss <= opts.goal {
            report.stop_reason = STOP_GOAL.into();
            break;
        }
        if interrupted {
            report.stop_reason = STOP_INTERRUPTED.into();
            break;
        }
        if it < opts.max_iter && out_of_time(start, opts.max_seconds) {
            report.stop_reason = STOP_MAX_SECONDS.into();
            break;
        }
    }
    stop.finish(mlp, report)
}

/// Samples per block of Jacobian rows (`BLOCK_SAMPLES * n_out` rows): the unit of the sum.
const BLOCK_SAMPLES: usize = 128;
/// At most this many partial sums of the normal equations, one per lane of consecutive blocks.
const LANES: usize = 16;
/// Width of the tiles of `J^T J`'s lower triangle, each one matrix product.
const TILE: usize = 128;

/// The Gauss-Newton normal equations `(J^T J, J^T e)` over the samples `train`, without the
/// whole Jacobian: the samples are cut into blocks of [`BLOCK_SAMPLES`], the blocks into
/// `min(LANES, blocks)` lanes of consecutive blocks; each lane sums its blocks in order (the
/// block's Jacobian rows, then `J_b^T J_b`'s lower triangle by tiles of matrix products and
/// `J_b^T e_b`), the lanes run on `workers`, and their sums are added in lane order. The
/// cut depends on `train.len()` alone, so the result does not depend on the number of threads,
/// to the bit. `J^T J` comes back exactly symmetric (its upper triangle copied from the lower).
fn normal_equations(workers: &Workers, mlp: &Mlp, data: &Dataset, train: &[usize]) -> (DMatrix<f64>, DVector<f64>) {
    let (x, y, n_in, n_out) = (&data.x, &data.y, data.n_in, data.n_out);
    let np = mlp.n_params();
    let blocks = train.len().div_ceil(BLOCK_SAMPLES);
    let lanes = blocks.clamp(1, LANES);
    let partial: Vec<(DMatrix<f64>, DVector<f64>)> = workers.map((0..lanes).collect(), |lane| {
        let mut a = DMatrix::<f64>::zeros(np, np);
        let mut g = DVector::<f64>::zeros(np);
        let max_rows = BLOCK_SAMPLES * n_out;
        // the block's Jacobian, transposed (np x rows: a sample's rows are contiguous, the
        // layout of Mlp::jacobian) and as is (rows x np)
        let mut jt = DMatrix::<f64>::zeros(np, max_rows);
        let mut j = DMatrix::<f64>::zeros(max_rows, np);
        let mut e = DVector::<f64>::zeros(max_rows);
        let mut out = vec![0.0; n_out];
        for b in lane * blocks / lanes..(lane + 1) * blocks / lanes {
            let idx = &train[b * BLOCK_SAMPLES..((b + 1) * BLOCK_SAMPLES).min(train.len())];
            let rows = idx.len() * n_out;
            for (r, &i) in idx.iter().enumerate() {
                let cols = &mut jt.as_mut_slice()[r * n_out * np..(r + 1) * n_out * np];
                mlp.jacobian(&x[i * n_in..(i + 1) * n_in], &mut out, cols);
                for o in 0..n_out {
                    e[r * n_out + o] = y[i * n_out + o] - out[o];
                }
            }
            let jt_b = jt.columns(0, rows);
            let mut j_b = j.view_mut((0, 0), (rows, np));
            j_b.tr_copy_from(&jt_b);
            let j_b = j.view((0, 0), (rows, np));
            for i0 in (0..np).step_by(TILE) {
                let wi = TILE.min(np - i0);
                for j0 in (0..=i0).step_by(TILE) {
                    let wj = TILE.min(np - j0);
                    a.view_mut((i0, j0), (wi, wj))
                        .gemm(1.0, &jt_b.rows(i0, wi), &j_b.columns(j0, wj), 1.0);
                }
            }
            g.gemv(1.0, &jt_b, &e.rows(0, rows), 1.0);
        }
        (a, g)
    });
    let mut sums = partial.into_iter();
    let (mut a, mut g) = sums
        .next()
        .unwrap_or_else(|| (DMatrix::zeros(np, np), DVector::zeros(np)));
    for (a2, g2) in sums {
        a += a2;
        g += g2;
    }
    a.fill_upper_triangle_with_lower_triangle();
    (a, g)
}

/// The normal equations as they were summed before [`normal_equations`] (see
/// [`train_lm_reference`]).
fn normal_equations_reference(
    workers: &Workers,
    mlp: &Mlp,
    data: &Dataset,
    train: &[usize],
) -> (DMatrix<f64>, DVector<f64>) {
    let (x, y, n_in, n_out) = (&data.x, &data.y, data.n_in, data.n_out);
    let np = mlp.n_params();
    // normal equations, accumulated in parallel over chunks of samples, added in chunk order
    let chunk = (train.len() / 16).max(64);
    let (a, g) = workers
        .map(train.chunks(chunk).collect(), |idx| {
            // this chunk's Jacobian rows (column-major rows x np) and residuals, then
            // J^T J and J^T e by matrix products
            let rows = idx.len() * n_out;
            let mut j = DMatrix::<f64>::zeros(rows, np);
            let mut e = DVector::<f64>::zeros(rows);
            let mut out = vec![0.0; n_out];
            let mut jac = vec![0.0; n_out * np];
            for (r, &i) in idx.iter().enumerate() {
                mlp.jacobian(&x[i * n_in..(i + 1) * n_in], &mut out, &mut jac);
                for o in 0..n_out {
                    let row = r * n_out + o;
                    for p in 0..np {
                        j[(row, p)] = jac[o * np + p];
                    }
                    e[row] = y[i * n_out + o] - out[o];
                }
            }
            let mut a = DMatrix::<f64>::zeros(np, np);
            a.gemm_tr(1.0, &j, &j, 0.0);
            let g = j.tr_mul(&e);
            (a, g)
        })
        .into_iter()
        .fold((DMatrix::zeros(np, np), DVector::zeros(np)), |(a1, g1), (a2, g2)| {
            (a1 + a2, g1 + g2)
        });
    (a.symmetric_part(), g)
}

/// Samples per chunk of the parallel loss sum.
const LOSS_CHUNK: usize = 256;

/// [`mse`] with the squared errors summed per chunk of [`LOSS_CHUNK`] samples (in parallel) and
/// the chunk sums added in chunk order: the same for any number of threads.
fn mse_chunked(workers: &Workers, mlp: &Mlp, data: &Dataset, idx: &[usize]) -> f64 {
    if idx.is_empty() {
        return f64::NAN;
    }
    let n_out = data.n_out;
    let sums: Vec<f64> = workers.map(idx.chunks(LOSS_CHUNK).collect(), |c| {
        mse(mlp, data, c) * (c.len() * n_out) as f64
    });
    sums.iter().sum::<f64>() / (idx.len() * n_out) as f64
}

/// Columns per panel of [`cholesky_blocked`].
const PANEL: usize = 64;

/// The Cholesky factor `L` (lower triangular, `L L^T = m`) of the symmetric matrix `m`, of which
/// only the lower triangle is read; `None` unless `m` is positive definite. Left-looking by
/// panels of [`PANEL`] columns (LAPACK's `potrf` order): a panel is first updated by the
/// factored columns to its left in one matrix product (nalgebra's `gemm`, which is
/// `matrixmultiply`'s kernel), then its diagonal block is factored by nalgebra's Cholesky and the
/// rows below it are solved against that block. Sequential, so deterministic.
fn cholesky_blocked(mut m: DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = m.nrows();
    for k0 in (0..n).step_by(PANEL) {
        let w = PANEL.min(n - k0);
        let (mut panel, left) = m.columns_range_pair_mut(k0..k0 + w, 0..k0);
        let mut panel = panel.rows_range_mut(k0..);
        if k0 > 0 {
            // A[k0.., panel] -= L[k0.., ..k0] L[panel, ..k0]^T
            let top = left.rows_range(k0..k0 + w).transpose();
            panel.gemm(-1.0, &left.rows_range(k0..), &top, 1.0);
        }
        let l11 = panel.rows_range(..w).clone_owned().cholesky()?.unpack();
        if w < n - k0 {
            // L21 = A21 L11^-T, i.e. L11 L21^T = A21^T
            let mut l21t = panel.rows_range(w..).transpose();
            if !l11.solve_lower_triangular_mut(&mut l21t) {
                return None;
            }
            panel.rows_range_mut(w..).tr_copy_from(&l21t);
        }
        panel.rows_range_mut(..w).copy_from(&l11);
    }
    m.fill_upper_triangle(0.0, 1);
    Some(m)
}

/// `m^-1 g` for the symmetric positive definite `m` (lower triangle read) through
/// [`cholesky_blocked`]; `None` unless `m` is positive definite.
fn solve_spd(m: DMatrix<f64>, g: &DVector<f64>) -> Option<DVector<f64>> {
    let l = cholesky_blocked(m)?;
    let mut v = g.clone();
    (l.solve_lower_triangular_mut(&mut v) && l.tr_solve_lower_triangular_mut(&mut v)).then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(n: usize, seed: u64) -> DMatrix<f64> {
        // B^T B + small ridge, B with entries from a fixed LCG: well conditioned enough for a
        // 1e-12 comparison, large enough for several panels and a ragged last one
        let mut s = seed;
        let b = DMatrix::from_fn(n + 7, n, |_, _| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        });
        let mut a = b.tr_mul(&b);
        for k in 0..n {
            a[(k, k)] += 1e-3;
        }
        a
    }

    #[test]
    fn blocked_cholesky_agrees_with_nalgebras() {
        for n in [1, 5, PANEL, PANEL + 1, 3 * PANEL - 5, 602] {
            let a = spd(n, n as u64);
            let l = cholesky_blocked(a.clone()).unwrap();
            let l0 = a.clone().cholesky().unwrap().unpack();
            let scale = l0.amax();
            assert!((&l - &l0).amax() < 1e-10 * scale, "n = {n}: {}", (&l - &l0).amax());
            assert_eq!(l, l.lower_triangle(), "n = {n}: upper triangle not zero");
            let g = DVector::from_fn(n, |i, _| (i as f64 * 0.37 + 0.5).sin());
            let (x, x0) = (
                solve_spd(a.clone(), &g).unwrap(),
                a.clone().cholesky().unwrap().solve(&g),
            );
            assert!((&x - &x0).amax() < 1e-8 * x0.amax(), "n = {n}: solve");
            // the upper triangle is never read
            let mut garbled = a.clone();
            garbled.fill_upper_triangle(f64::NAN, 1);
            assert_eq!(cholesky_blocked(garbled).unwrap(), l);
        }
        // not positive definite, in the first panel or a later one
        let mut a = spd(150, 3);
        a[(140, 140)] = -1.0;
        assert!(cholesky_blocked(a.clone()).is_none() && a.clone().cholesky().is_none());
        a[(2, 2)] = -1.0;
        assert!(cholesky_blocked(a).is_none());
    }

    #[test]
    fn blocked_normal_equations_agree_with_the_old_sums() {
        // 1100 samples: 9 blocks (the last partial) in 9 lanes, against the old chunked sum;
        // entries agree to 1e-13 of the matrix's largest, J^T J is exactly symmetric
        let mlp = Mlp::new(&[6, 20, 20, 2], 7).unwrap();
        let n = 1100;
        let x: Vec<f64> = (0..n * 6).map(|k| ((k * 7919) % 1000) as f64 / 500.0 - 1.0).collect();
        let y: Vec<f64> = (0..n * 2).map(|k| ((k * 104_729) % 997) as f64 / 498.0 - 1.0).collect();
        let idx: Vec<usize> = (0..n).filter(|i| i % 7 != 3).collect();
        let data = Dataset {
            x,
            y,
            n_in: 6,
            n_out: 2,
        };
        let w = Workers::new(Some(2));
        let (a, g) = normal_equations(&w, &mlp, &data, &idx);
        let (a0, g0) = normal_equations_reference(&w, &mlp, &data, &idx);
        assert!((&a - &a0).amax() < 1e-13 * a0.amax(), "J^T J: {}", (&a - &a0).amax());
        assert!((&g - &g0).amax() < 1e-13 * g0.amax(), "J^T e: {}", (&g - &g0).amax());
        assert_eq!(a, a.transpose());
        let (l, l0) = (mse_chunked(&w, &mlp, &data, &idx), mse(&mlp, &data, &idx));
        assert!((l - l0).abs() < 1e-14 * l0);
    }
}
