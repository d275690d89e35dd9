//! Adam (Kingma & Ba) with minibatches, as an alternative to Levenberg–Marquardt; deterministic
//! for a seed (the minibatch order is drawn from ChaCha8).

use std::ops::ControlFlow;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::{
    check_loss, fit_normalization, mse, normalized, out_of_time, split, Dataset, EarlyStopping, Epoch, TrainReport,
};
use super::{STOP_EPOCHS, STOP_INTERRUPTED, STOP_MAX_SECONDS, STOP_VALIDATION};
use crate::control::mlp::Mlp;
use crate::error::Result;

/// Options of [`train_adam`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdamOptions {
    /// Epochs.
    pub epochs: usize,
    /// Learning rate.
    pub lr: f64,
    /// Minibatch size.
    pub batch_size: usize,
    /// Validation fraction.
    pub val_fraction: f64,
    /// Epochs without validation improvement before stopping.
    pub patience: usize,
    /// Seed of the minibatch order.
    pub seed: u64,
    /// Wall-time cap, s, checked after every epoch (`None`: no cap).
    pub max_seconds: Option<f64>,
}

impl Default for AdamOptions {
    fn default() -> Self {
        Self {
            epochs: 100,
            lr: 3e-3,
            batch_size: 128,
            val_fraction: 0.15,
            patience: 10,
            seed: 0,
            max_seconds: None,
        }
    }
}

impl AdamOptions {
    /// Check the options, naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |f: &str, why: &str| Err(crate::GimbalError::config(f, why));
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr", "must be finite and > 0");
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be >= 1");
        }
        super::check_val_fraction(self.val_fraction)?;
        super::check_max_seconds(self.max_seconds)
    }
}

/// Train `mlp` on `data` with Adam; `progress(epoch, train, val)` after every epoch, and
/// training stops (keeping the best parameters, `stop_reason` "interrupted") when it returns
/// `ControlFlow::Break`. A non-finite loss (a diverging learning rate) is an error.
pub fn train_adam(
    mlp: &mut Mlp,
    data: &Dataset,
    opts: &AdamOptions,
    mut progress: impl FnMut(usize, f64, f64) -> ControlFlow<()>,
) -> Result<TrainReport> {
    opts.validate()?;
    data.validate()?;
    let start = std::time::Instant::now();
    fit_normalization(mlp, data);
    let normal = normalized(mlp, data);
    let (x, y, n_in, n_out) = (&normal.x, &normal.y, data.n_in, data.n_out);
    let (mut train, val) = split(data.len(), opts.val_fraction, 50);
    let np = mlp.n_params();
    let (b1, b2, eps) = (0.9, 0.999, 1e-8);
    let (mut m, mut v) = (vec![0.0; np], vec![0.0; np]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
    let mut p = mlp.params();
    let mut report = TrainReport {
        stop_reason: STOP_EPOCHS.into(),
        ..TrainReport::default()
    };
    let mut stop = EarlyStopping::new(f64::INFINITY, p.clone(), opts.patience);
    let mut t = 0;
    let mut out = vec![0.0; n_out];
    let mut jac = vec![0.0; n_out * np];
    for epoch in 1..=opts.epochs {
        train.shuffle(&mut rng);
        for batch in train.chunks(opts.batch_size.max(1)) {
            let mut grad = vec![0.0; np];
            for &i in batch {
                mlp.jacobian(&x[i * n_in..(i + 1) * n_in], &mut out, &mut jac);
                for o in 0..n_out {
                    let e = out[o] - y[i * n_out + o];
                    for k in 0..np {
                        grad[k] += 2.0 * e * jac[o * np + k] / (batch.len() * n_out) as f64;
                    }
                }
            }
            t += 1;
            for k in 0..np {
                m[k] = b1 * m[k] + (1.0 - b1) * grad[k];
                v[k] = b2 * v[k] + (1.0 - b2) * grad[k] * grad[k];
                let mh = m[k] / (1.0 - f64::powi(b1, t));
                let vh = v[k] / (1.0 - f64::powi(b2, t));
                p[k] -= opts.lr * mh / (vh.sqrt() + eps);
            }
            mlp.set_params(&p);
        }
        let tl = mse(mlp, &normal, &train);
        let vl = if val.is_empty() { tl } else { mse(mlp, &normal, &val) };
        check_loss(tl + vl, || {
            format!("Adam's loss at epoch {epoch} (training {tl}, validation {vl}: diverged; lower lr)")
        })?;
        report.history.push(Epoch {
            iteration: epoch,
            train_loss: tl,
            val_loss: vl,
            mu: 0.0,
        });
        let interrupted = progress(epoch, tl, vl).is_break();
        if stop.update(vl, || p.clone()) {
            report.stop_reason = STOP_VALIDATION.into();
            break;
        }
        if interrupted {
            report.stop_reason = STOP_INTERRUPTED.into();
            break;
        }
        if epoch < opts.epochs && out_of_time(start, opts.max_seconds) {
            report.stop_reason = STOP_MAX_SECONDS.into();
            break;
        }
    }
    stop.finish(mlp, report)
}
