//! Training data for the compensator (Fig. 13): roll out Compensation-v0 with zero action over
//! the paper's training sweep, recording `{(r_d, r_d_dot, u_d), delta_u}` at every step. The
//! residual is the plant's (true or measured; by the ideal or the simple inverse model), the
//! same value the environment reports in `info`.

use serde::{Deserialize, Serialize};

use super::Dataset;
use crate::error::{GimbalError, Result};
use crate::plant::residual::InverseModelKind;
use crate::randomize::RandomizationSpec;
use crate::reference::AxisReferences;
use crate::task::{Env, ReferenceDistribution, TaskConfig, TaskKind};

/// The compensator's inputs, in order.
pub const INPUTS: [&str; 6] = ["r_az", "r_el", "r_dot_az", "r_dot_el", "u_d_az", "u_d_el"];

/// Which residual is the target.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResidualKind {
    /// From the true state and acceleration.
    #[default]
    True,
    /// From the encoders, the filtered gyro and the backward-difference acceleration.
    Measured,
}

/// How a data set is generated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DatasetConfig {
    /// The plants (one episode per plant sample).
    #[serde(with = "crate::task::spec_or_preset")]
    pub randomization: RandomizationSpec,
    /// Episodes (plants sampled for `(seed, 0, episode)`).
    pub episodes: usize,
    /// Seed.
    pub seed: u64,
    /// Duration of each episode's sweep, s.
    pub duration: f64,
    /// The references (default: the paper's training sweep over `duration`).
    pub reference: Option<AxisReferences>,
    /// Target residual.
    pub residual: ResidualKind,
    /// Inverse model of the residual: the proposed (ideal Newton–Euler) or the simple one.
    pub inverse_model: InverseModelKind,
    /// Keep every `decimate`-th step.
    pub decimate: usize,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self {
            randomization: RandomizationSpec::preset("paper").expect("preset"),
            episodes: 1,
            seed: 0,
            duration: 20.0,
            reference: None,
            residual: ResidualKind::True,
            inverse_model: InverseModelKind::Ideal,
            decimate: 1,
        }
    }
}

/// Generate the data set of `cfg`.
pub fn generate(cfg: &DatasetConfig) -> Result<Dataset> {
    if cfg.episodes == 0 || cfg.decimate == 0 {
        return Err(GimbalError::config("episodes", "episodes and decimate must be >= 1"));
    }
    if !(cfg.duration.is_finite() && cfg.duration > 0.0) {
        return Err(GimbalError::config("duration", "must be finite and > 0 s"));
    }
    let mut spec = cfg.randomization.clone();
    spec.nominal.options.residual_model = cfg.inverse_model;
    let dt = spec.nominal.options.control_dt;
    let steps = (cfg.duration / dt).round() as usize;
    let refs = cfg.reference.clone().unwrap_or_else(|| AxisReferences::training_sweep(cfg.duration));
    let task = TaskConfig {
        task: TaskKind::Compensation,
        episode_steps: steps,
        randomization: spec,
        reference: ReferenceDistribution { fixed: Some(refs), ..ReferenceDistribution::default() },
        ..TaskConfig::default()
    };
    let mut env = Env::new(task, 0)?;
    let mut data = Dataset { n_in: INPUTS.len(), n_out: 2, ..Dataset::default() };
    for ep in 0..cfg.episodes {
        env.reset(if ep == 0 { Some(cfg.seed) } else { None })?;
        for k in 0..steps {
            let r = env.references().eval(k as f64 * dt);
            env.step([0.0, 0.0])?;
            let info = *env.info();
            if info.diverged {
                return Err(GimbalError::non_finite(format!("rollout of episode {ep} (diverged at step {k})")));
            }
            if k % cfg.decimate == 0 {
                data.x.extend_from_slice(&[r[0].pos, r[1].pos, r[0].vel, r[1].vel, info.u_d.x, info.u_d.y]);
                let du = match cfg.residual {
                    ResidualKind::True => info.delta_u_true,
                    ResidualKind::Measured => info.delta_u_measured,
                };
                data.y.extend_from_slice(du.as_slice());
            }
        }
    }
    Ok(data)
}
