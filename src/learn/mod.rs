//! Training the MLP compensator: data sets from the environment (the residual is read from the
//! plant's step, the one place it is computed), Levenberg–Marquardt (the paper's method) and
//! Adam.
//!
//! Both trainers stop on the first of: their iteration limit, early stopping on the validation
//! loss, a wall-time cap (`max_seconds`), the progress callback asking to stop, and (LM) the
//! damping or gradient limits; [`TrainReport::stop_reason`] names the one that stopped it
//! (the `STOP_*` constants). A loss that turns non-finite is an error, never a result.

pub mod adam;
pub mod dataset;
pub mod lm;

use serde::{Deserialize, Serialize};

use crate::control::mlp::Mlp;
use crate::error::{GimbalError, Result};

/// Input/target pairs, row-major.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dataset {
    /// Inputs, `n x n_in`.
    pub x: Vec<f64>,
    /// Targets, `n x n_out`.
    pub y: Vec<f64>,
    /// Input width.
    pub n_in: usize,
    /// Target width.
    pub n_out: usize,
}

impl Dataset {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.x.len().checked_div(self.n_in).unwrap_or(0)
    }
    /// No samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Check shapes and finiteness.
    pub fn validate(&self) -> Result<()> {
        if self.n_in == 0
            || self.n_out == 0
            || !self.x.len().is_multiple_of(self.n_in)
            || self.y.len() != self.len() * self.n_out
        {
            return Err(GimbalError::Shape {
                what: "dataset".into(),
                expected: "x: n x n_in, y: n x n_out".into(),
                got: format!("{} and {} values", self.x.len(), self.y.len()),
            });
        }
        if self.len() < 4 {
            return Err(GimbalError::config("dataset", "needs at least 4 samples"));
        }
        if let Some(i) = self.x.iter().chain(&self.y).position(|v| !v.is_finite()) {
            return Err(GimbalError::non_finite(format!("dataset value {i}")));
        }
        // the network's normalization must hold the data's means and spreads (Mlp::validate)
        let limit = crate::control::mlp::MAX_SCALE;
        if let Some(i) = self.x.iter().position(|v| v.abs() > limit) {
            return Err(GimbalError::config(
                "x",
                format!("value {i} ({:e}) exceeds {limit:e} in magnitude", self.x[i]),
            ));
        }
        if let Some(i) = self.y.iter().position(|v| v.abs() > limit) {
            return Err(GimbalError::config(
                "y",
                format!("value {i} ({:e}) exceeds {limit:e} in magnitude", self.y[i]),
            ));
        }
        Ok(())
    }
}

/// One entry of a training history.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Epoch {
    /// Iteration (LM) or epoch (Adam).
    pub iteration: usize,
    /// Mean squared error on the training split (normalized targets).
    pub train_loss: f64,
    /// Mean squared error on the validation split (normalized targets).
    pub val_loss: f64,
    /// LM damping (0 for Adam).
    pub mu: f64,
}

/// What a training run reports.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Loss history, one entry per accepted step / epoch.
    pub history: Vec<Epoch>,
    /// The best validation loss (its parameters are the ones kept).
    pub best_val_loss: f64,
    /// Why training stopped.
    pub stop_reason: String,
}

/// Stop reason: the iteration (LM) or epoch (Adam) limit.
pub const STOP_MAX_ITER: &str = "max_iter";
/// Stop reason of Adam's epoch limit.
pub const STOP_EPOCHS: &str = "epochs";
/// Stop reason: early stopping (`patience` steps without a better validation loss).
pub const STOP_VALIDATION: &str = "validation loss stopped improving";
/// Stop reason: LM's damping passed `mu_max` without a step that lowers the loss.
pub const STOP_MU_MAX: &str = "mu_max (no step lowers the loss)";
/// Stop reason: LM's gradient norm fell below `min_grad`.
pub const STOP_MIN_GRAD: &str = "min_grad (gradient below min_grad)";
/// Stop reason: the training loss reached `goal`.
pub const STOP_GOAL: &str = "goal reached";
/// Stop reason: the wall-time cap `max_seconds` passed.
pub const STOP_MAX_SECONDS: &str = "max_seconds (wall-time cap)";
/// Stop reason: the progress callback asked to stop.
pub const STOP_INTERRUPTED: &str = "interrupted";

/// Check a wall-time cap option (`None`, or finite and > 0 s), naming it.
pub(crate) fn check_max_seconds(v: Option<f64>) -> Result<()> {
    match v {
        Some(s) if !(s.is_finite() && s > 0.0) => Err(GimbalError::config(
            "max_seconds",
            format!("must be finite and > 0 s (or absent for no cap), got {s}"),
        )),
        _ => Ok(()),
    }
}

/// True once `max_seconds` (if any) has passed since `start`.
pub(crate) fn out_of_time(start: std::time::Instant, max_seconds: Option<f64>) -> bool {
    max_seconds.is_some_and(|s| start.elapsed().as_secs_f64() >= s)
}

/// An error unless `loss` is finite: a diverged training run raises instead of reporting.
pub(crate) fn check_loss(loss: f64, what: impl FnOnce() -> String) -> Result<()> {
    if loss.is_finite() {
        Ok(())
    } else {
        Err(GimbalError::non_finite(what()))
    }
}

/// Fit the normalization of `mlp` to the data (means and standard deviations per column).
pub fn fit_normalization(mlp: &mut Mlp, data: &Dataset) {
    let stats = |v: &[f64], w: usize| -> (Vec<f64>, Vec<f64>) {
        let n = (v.len() / w).max(1) as f64;
        let mean: Vec<f64> = (0..w).map(|j| v.iter().skip(j).step_by(w).sum::<f64>() / n).collect();
        let std: Vec<f64> = (0..w)
            .map(|j| {
                let s = (v.iter().skip(j).step_by(w).map(|x| (x - mean[j]).powi(2)).sum::<f64>() / n).sqrt();
                if s > 1e-12 {
                    s
                } else {
                    1.0
                }
            })
            .collect();
        (mean, std)
    };
    let (m, s) = stats(&data.x, data.n_in);
    mlp.in_mean = m;
    mlp.in_std = s;
    let (m, s) = stats(&data.y, data.n_out);
    mlp.out_mean = m;
    mlp.out_std = s;
}

/// A normalized copy of the data under `mlp`'s normalization.
pub(crate) fn normalized(mlp: &Mlp, data: &Dataset) -> Dataset {
    let x = data
        .x
        .chunks(data.n_in)
        .flat_map(|r| {
            r.iter()
                .enumerate()
                .map(|(j, v)| (v - mlp.in_mean[j]) / mlp.in_std[j])
                .collect::<Vec<_>>()
        })
        .collect();
    let y = data
        .y
        .chunks(data.n_out)
        .flat_map(|r| {
            r.iter()
                .enumerate()
                .map(|(j, v)| (v - mlp.out_mean[j]) / mlp.out_std[j])
                .collect::<Vec<_>>()
        })
        .collect();
    Dataset {
        x,
        y,
        n_in: data.n_in,
        n_out: data.n_out,
    }
}

/// Deterministic train/validation split: blocks of `block` consecutive samples, every
/// `round(1 / val_fraction)`-th block to validation. Returns the sample indices.
pub(crate) fn split(n: usize, val_fraction: f64, block: usize) -> (Vec<usize>, Vec<usize>) {
    if val_fraction <= 0.0 {
        return ((0..n).collect(), Vec::new());
    }
    let every = (1.0 / val_fraction).round().max(2.0) as usize;
    let (mut train, mut val) = (Vec::new(), Vec::new());
    for i in 0..n {
        if (i / block) % every == every - 1 {
            val.push(i);
        } else {
            train.push(i);
        }
    }
    (train, val)
}

/// Mean squared error of the normalized outputs over the samples `idx` of the normalized `data`.
pub(crate) fn mse(mlp: &Mlp, data: &Dataset, idx: &[usize]) -> f64 {
    let (x, y, n_in, n_out) = (&data.x, &data.y, data.n_in, data.n_out);
    if idx.is_empty() {
        return f64::NAN;
    }
    let mut out = vec![0.0; n_out];
    let mut s = 0.0;
    for &i in idx {
        mlp.forward_normalized(&x[i * n_in..(i + 1) * n_in], &mut out);
        for o in 0..n_out {
            s += (y[i * n_out + o] - out[o]).powi(2);
        }
    }
    s / (idx.len() * n_out) as f64
}

/// Check a validation fraction option (`[0, 1)`), naming it.
pub(crate) fn check_val_fraction(v: f64) -> Result<()> {
    if (0.0..1.0).contains(&v) {
        Ok(())
    } else {
        Err(GimbalError::config("val_fraction", "must be in [0, 1)"))
    }
}

/// Early stopping on the validation loss: keeps the best parameters and counts the steps since
/// they were found.
#[derive(Clone, Debug)]
pub(crate) struct EarlyStopping {
    pub best_loss: f64,
    pub best_params: Vec<f64>,
    since_best: usize,
    patience: usize,
}

impl EarlyStopping {
    pub fn new(loss: f64, params: Vec<f64>, patience: usize) -> Self {
        Self {
            best_loss: loss,
            best_params: params,
            since_best: 0,
            patience,
        }
    }
    /// The end of training: `mlp` takes the best parameters and `report` the best loss (an
    /// error if no finite loss was ever reached).
    pub fn finish(self, mlp: &mut Mlp, mut report: TrainReport) -> Result<TrainReport> {
        check_loss(self.best_loss, || {
            format!("best validation loss ({}; training diverged)", self.best_loss)
        })?;
        mlp.set_params(&self.best_params);
        // a network that a file could not hold (weights beyond the loadable range) is a failed
        // training, not a result to save
        mlp.validate().map_err(|e| match e {
            GimbalError::InvalidConfig { field, reason } => {
                GimbalError::non_finite(format!("the trained network ({field}: {reason}; training diverged)"))
            }
            e => e,
        })?;
        report.best_val_loss = self.best_loss;
        Ok(report)
    }
    /// Record a step's validation loss; true when training should stop.
    pub fn update(&mut self, loss: f64, params: impl FnOnce() -> Vec<f64>) -> bool {
        if loss < self.best_loss {
            self.best_loss = loss;
            self.best_params = params();
            self.since_best = 0;
            false
        } else {
            self.since_best += 1;
            self.since_best >= self.patience
        }
    }
}
