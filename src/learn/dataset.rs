//! Training data for the compensator (Fig. 13): roll out Compensation-v0 with zero action over
//! the paper's training sweep, recording `{(r_d, r_d_dot, u_d), delta_u}` at every step, where
//! `u_d` is the ideal inverse dynamics of the desired motion (the first block of Fig. 13: a
//! function of the reference alone, so the trained compensator acts as a feedforward term and
//! does not feed on the PID's own correction). The residual is the plant's (true or measured;
//! by the ideal or the simple inverse model), the same value the environment reports in `info`.

use serde::{Deserialize, Serialize};

use super::Dataset;
use crate::error::{GimbalError, Result};
use crate::math::Vec2;
use crate::plant::residual::{InverseModel, InverseModelKind};
use crate::reference::RefSample;
use crate::State;
use crate::randomize::RandomizationSpec;
use crate::reference::AxisReferences;
use crate::task::{Env, ReferenceDistribution, TaskConfig, TaskKind};

/// The compensator's inputs, in order.
pub const INPUTS: [&str; 6] = ["r_az", "r_el", "r_dot_az", "r_dot_el", "u_d_az", "u_d_el"];

/// The compensator's input vector for references `r`: positions, velocities and the ideal
/// inverse torque `u_d` of the desired motion.
pub fn inputs(ideal: &InverseModel, r: &[RefSample; 2]) -> Result<[f64; 6]> {
    let x = State { psi: r[0].pos, psi_dot: r[0].vel, theta: r[1].pos, theta_dot: r[1].vel };
    let u_d = ideal.torques(&x, &Vec2::new(r[0].acc, r[1].acc))?;
    Ok([r[0].pos, r[1].pos, r[0].vel, r[1].vel, u_d.x, u_d.y])
}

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
    /// Amplitudes (deg) of extra constant-amplitude sweeps 0.5 -> 5 Hz on both axes, one
    /// episode each per plant, added to the training sweep. The paper's sweep alone (30° -> 1°
    /// while 0.5 -> 5 Hz) passes 1 Hz at about 25° and 5 Hz at 1°, leaving the 5° reference sets
    /// outside the data; the default `[2, 5, 8]` covers them. Empty: the paper's sweep only.
    pub coverage_deg: Vec<f64>,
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
            coverage_deg: vec![2.0, 5.0, 8.0],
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
    let mut all_refs = vec![cfg.reference.clone().unwrap_or_else(|| AxisReferences::training_sweep(cfg.duration))];
    for (i, a) in cfg.coverage_deg.iter().enumerate() {
        if !(a.is_finite() && *a > 0.0) {
            return Err(GimbalError::config(format!("coverage_deg[{i}]"), "must be finite and > 0"));
        }
        let sweep = |cosine| crate::reference::Reference::Sweep { amp_start: a.to_radians(), amp_end: a.to_radians(), f0: 0.5, f1: 5.0, duration: cfg.duration, cosine };
        all_refs.push(AxisReferences { azimuth: sweep(false), elevation: sweep(true) });
    }
    let ideal = InverseModel::new(&crate::model::Params::paper(), InverseModelKind::Ideal)?;
    let mut data = Dataset { n_in: INPUTS.len(), n_out: 2, ..Dataset::default() };
    for refs in all_refs {
        let task = TaskConfig {
            task: TaskKind::Compensation,
            episode_steps: steps,
            randomization: spec.clone(),
            reference: ReferenceDistribution { fixed: Some(refs), ..ReferenceDistribution::default() },
            ..TaskConfig::default()
        };
        let mut env = Env::new(task, 0)?;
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
                    data.x.extend_from_slice(&inputs(&ideal, &r)?);
                    let du = match cfg.residual {
                        ResidualKind::True => info.delta_u_true,
                        ResidualKind::Measured => info.delta_u_measured,
                    };
                    data.y.extend_from_slice(du.as_slice());
                }
            }
        }
    }
    Ok(data)
}
