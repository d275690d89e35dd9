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

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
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
    mut progress: impl FnMut(usize, f64, f64) -> ControlFlow<()>,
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
    // memory: per chunk of samples (at most about 17 in flight) J^T J (np^2) and J (rows x np)
    let np = mlp.n_params() as f64;
    let train_rows = (data.len() as f64) * (1.0 - opts.val_fraction) * data.n_out as f64;
    crate::limits::check_memory(
        "mlp",
        8.0 * (17.0 * np * np + train_rows * np),
        &format!("Levenberg-Marquardt on a network of {np} parameters"),
    )?;
    let start = std::time::Instant::now();
    fit_normalization(mlp, data);
    let (x, y) = normalized(mlp, data);
    let (n_in, n_out) = (data.n_in, data.n_out);
    let (train, val) = split(data.len(), opts.val_fraction, 50);
    let np = mlp.n_params();
    let mut report = TrainReport::default();
    let mut loss = mse(mlp, &x, &y, n_in, n_out, &train);
    let initial_val = if val.is_empty() {
        loss
    } else {
        mse(mlp, &x, &y, n_in, n_out, &val)
    };
    check_loss(loss + initial_val, || {
        "the initial loss (the network's output overflows on the data)".into()
    })?;
    let mut stop = EarlyStopping::new(initial_val, mlp.params(), opts.patience);
    let mut mu = opts.mu;
    let n_e = (train.len() * n_out) as f64;
    report.stop_reason = STOP_MAX_ITER.into();
    for it in 1..=opts.max_iter {
        // normal equations, accumulated in parallel over chunks of samples
        let chunk = (train.len() / 16).max(64);
        let (a, g) = train
            .par_chunks(chunk)
            .map(|idx| {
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
            .reduce(
                || (DMatrix::zeros(np, np), DVector::zeros(np)),
                |(a1, g1), (a2, g2)| (a1 + a2, g1 + g2),
            );
        // trainlm's gradient measure: the norm of d(MSE)/dp = -2 J^T e / N_e
        if 2.0 * g.norm() / n_e < opts.min_grad {
            report.stop_reason = STOP_MIN_GRAD.into();
            break;
        }
        let a = a.symmetric_part();
        let p0 = DVector::from_vec(mlp.params());
        let mut accepted = false;
        while mu <= opts.mu_max {
            let mut m = a.clone();
            for k in 0..np {
                m[(k, k)] += mu;
            }
            if let Some(ch) = m.cholesky() {
                let delta = ch.solve(&g);
                let trial = &p0 + &delta;
                mlp.set_params(trial.as_slice());
                let new_loss = mse(mlp, &x, &y, n_in, n_out, &train);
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
        let v = mse(mlp, &x, &y, n_in, n_out, &val);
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
