//! Training data for the compensator (Fig. 13): roll out Compensation-v0 with zero action (the
//! regime's PID alone drives the plant) over the paper's training sweep, recording
//! `{(r_d, r_d_dot, u_d), delta_u}` at every step. The residual is the plant's (true or
//! measured; by the ideal or the simple inverse model), the same value the environment reports
//! in `info`.
//!
//! How the plant is driven is [`Rollout`]: in closed loop (the default, above) or open loop, Fig. 13
//! as drawn: the ideal inverse dynamics of the reference fed straight into the disturbed plant,
//! with no controller (the plant drifts from the reference, as Sec. III-B's open-loop runs do).
//!
//! What fills the `u_d` slot of the input is [`NnInput`] (the features are the compensator's own,
//! [`crate::control::mlp_features`]):
//!
//! - `desired_inverse` (the default): the ideal inverse dynamics of the desired motion, the
//!   first block of Fig. 13: a function of the reference alone, so the trained compensator is a
//!   feedforward term that does not feed on the PID's own correction.
//! - `pid_torque`: the torque the PID sends to the plant (the env's `info.u_d`), the input of
//!   Fig. 14 as drawn ("torque output of PID controller (Ideal Inverse Gimbal Dynamics) enters
//!   the NN"). In Fig. 13 the torque that enters the disturbed plant is `u_d`; in these
//!   closed-loop rollouts that torque is the PID's, so training and Fig. 14 see the same signal.
//!   The price: in closed loop with the compensator the PID's torque changes, so the input
//!   drifts from the one trained on.

use serde::{Deserialize, Serialize};

use super::Dataset;
pub use crate::control::mlp_features::{inputs, inputs_for, inputs_pid_torque, NnInput, INPUTS};
use crate::control::regime::regime_pid;
use crate::control::Regime;
use crate::error::{GimbalError, Result};
use crate::math::{State, Vec2};
use crate::plant::residual::{InverseModel, InverseModelKind};
use crate::plant::Plant;
use crate::randomize::RandomizationSpec;
use crate::reference::AxisReferences;
use crate::seed::{key, Stream};
use crate::task::{Env, ReferenceDistribution, TaskConfig, TaskKind};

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

/// How the plant is driven while the data are recorded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rollout {
    /// Compensation-v0 with zero action: the regime's PID drives the plant.
    #[default]
    ClosedLoop,
    /// Fig. 13 as drawn: the ideal inverse torque of the reference drives the plant open loop
    /// (no controller); `u_d` is that torque whatever `nn_input` says.
    OpenLoop,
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
    /// Two-axis references, each rolled out for `duration` as one episode per plant, replacing
    /// the training sweep, `reference` and the coverage sweeps (empty: those).
    pub references: Vec<AxisReferences>,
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
    /// The controller regime whose PID runs inside the environment.
    pub regime: Regime,
    /// A partial PID configuration merged over the regime's preset (JSON object).
    pub controller: Option<serde_json::Value>,
    /// What fills the `u_d` inputs.
    pub nn_input: NnInput,
    /// Closed loop (the PID) or open loop (Fig. 13 as drawn).
    pub rollout: Rollout,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self {
            randomization: RandomizationSpec::paper(),
            episodes: 1,
            seed: 0,
            duration: 20.0,
            reference: None,
            references: Vec::new(),
            coverage_deg: vec![2.0, 5.0, 8.0],
            residual: ResidualKind::True,
            inverse_model: InverseModelKind::Ideal,
            decimate: 1,
            regime: Regime::Tuned,
            controller: None,
            nn_input: NnInput::DesiredInverse,
            rollout: Rollout::ClosedLoop,
        }
    }
}

/// Generate the data set of `cfg`.
pub fn generate(cfg: &DatasetConfig) -> Result<Dataset> {
    generate_with(cfg, || Ok(()))
}

/// [`generate`], calling `check()` every 256 steps; its error stops the generation (the bindings
/// stop on Ctrl-C this way).
pub fn generate_with(cfg: &DatasetConfig, mut check: impl FnMut() -> Result<()>) -> Result<Dataset> {
    if cfg.episodes == 0 {
        return Err(GimbalError::config("episodes", "must be >= 1"));
    }
    if cfg.decimate == 0 {
        return Err(GimbalError::config("decimate", "must be >= 1"));
    }
    if !(cfg.duration.is_finite() && cfg.duration > 0.0) {
        return Err(GimbalError::config("duration", "must be finite and > 0 s"));
    }
    let mut spec = cfg.randomization.clone();
    spec.nominal.options.residual_model = cfg.inverse_model;
    let dt = spec.nominal.options.control_dt;
    let steps = (cfg.duration / dt).round() as usize;
    // the samples: 8 f64 per kept step of every episode of every reference (fallible, named)
    let refs = cfg.references.len().max(1 + cfg.coverage_deg.len()) as f64;
    let samples = cfg.episodes as f64 * refs * (steps as f64 / cfg.decimate as f64);
    crate::limits::check_memory(
        "duration",
        samples * 64.0,
        &format!("{samples:.3e} samples (episodes x duration)"),
    )?;
    if steps == 0 {
        // the episodes' length comes from `duration`: name it, not the derived step count
        return Err(GimbalError::config(
            "duration",
            format!(
                "must be at least half a control step ({dt} s, so that an episode has a step), got {} s",
                cfg.duration
            ),
        ));
    }
    let controller = regime_pid(cfg.regime, cfg.controller.as_ref())?;
    let all_refs = if cfg.references.is_empty() {
        let mut all_refs = vec![cfg
            .reference
            .clone()
            .unwrap_or_else(|| AxisReferences::training_sweep(cfg.duration))];
        for (i, a) in cfg.coverage_deg.iter().enumerate() {
            if !(a.is_finite() && *a > 0.0) {
                return Err(GimbalError::config(
                    format!("coverage_deg[{i}]"),
                    "must be finite and > 0",
                ));
            }
            let sweep = |cosine| crate::reference::Reference::Sweep {
                amp_start: a.to_radians(),
                amp_end: a.to_radians(),
                f0: 0.5,
                f1: 5.0,
                duration: cfg.duration,
                cosine,
            };
            all_refs.push(AxisReferences {
                azimuth: sweep(false),
                elevation: sweep(true),
            });
        }
        all_refs
    } else {
        if cfg.reference.is_some() {
            return Err(GimbalError::config(
                "references",
                "give either `reference` (with coverage sweeps) or `references`, not both",
            ));
        }
        for (i, r) in cfg.references.iter().enumerate() {
            r.validate().map_err(|e| match e {
                GimbalError::InvalidConfig { field, reason } => GimbalError::config(
                    format!("references[{i}].{}", field.trim_start_matches("reference.")),
                    reason,
                ),
                other => other,
            })?;
        }
        cfg.references.clone()
    };
    let ideal = InverseModel::new(&crate::model::Params::paper(), InverseModelKind::Ideal)?;
    let mut data = Dataset {
        n_in: INPUTS.len(),
        n_out: 2,
        ..Dataset::default()
    };
    if cfg.rollout == Rollout::OpenLoop {
        for refs in &all_refs {
            open_loop(cfg, &spec, refs, steps, &ideal, &mut data, &mut check)?;
        }
        return Ok(data);
    }
    for refs in all_refs {
        let task = TaskConfig {
            task: TaskKind::Compensation,
            episode_steps: steps,
            randomization: spec.clone(),
            reference: ReferenceDistribution {
                fixed: Some(refs),
                ..ReferenceDistribution::default()
            },
            regime: cfg.regime,
            controller: controller.clone(),
            ..TaskConfig::default()
        };
        let mut env = Env::new(task, 0)?;
        for ep in 0..cfg.episodes {
            env.reset(if ep == 0 { Some(cfg.seed) } else { None })?;
            for k in 0..steps {
                if k % 256 == 0 {
                    check()?;
                }
                let r = env.references().eval(k as f64 * dt);
                env.step([0.0, 0.0])?;
                let info = *env.info();
                if info.diverged {
                    return Err(GimbalError::non_finite(format!(
                        "rollout of episode {ep} (diverged at step {k})"
                    )));
                }
                if k % cfg.decimate == 0 {
                    // info.u_d: the PID's torque of this step, computed for the reference at k dt
                    data.x
                        .extend_from_slice(&inputs_for(cfg.nn_input, &ideal, &r, &info.u_d)?);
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

/// The open-loop rollouts of one reference (Fig. 13 as drawn): per episode a plant sampled for
/// `(seed, 0, episode)` with its noise stream, started on the reference, driven by the ideal
/// inverse torque of the reference at every control step.
fn open_loop(
    cfg: &DatasetConfig,
    spec: &RandomizationSpec,
    refs: &AxisReferences,
    steps: usize,
    ideal: &InverseModel,
    data: &mut Dataset,
    check: &mut impl FnMut() -> Result<()>,
) -> Result<()> {
    let dt = spec.nominal.options.control_dt;
    for ep in 0..cfg.episodes as u64 {
        let plant_cfg = spec.sample(cfg.seed, 0, ep)?;
        let mut plant = Plant::new(plant_cfg, key(cfg.seed, 0, ep, Stream::Noise))?;
        let at = |r: &[crate::reference::RefSample; 2]| State {
            psi: r[0].pos,
            psi_dot: r[0].vel,
            theta: r[1].pos,
            theta_dot: r[1].vel,
        };
        plant.reset(at(&refs.eval(0.0)))?;
        for k in 0..steps {
            if k % 256 == 0 {
                check()?;
            }
            let r = refs.eval(k as f64 * dt);
            let u_d = ideal.torques(&at(&r), &Vec2::new(r[0].acc, r[1].acc))?;
            let s = plant.step(&u_d).map_err(|e| match e {
                GimbalError::NonFinite { .. } => {
                    GimbalError::non_finite(format!("open-loop rollout of episode {ep} (diverged at step {k})"))
                }
                other => other,
            })?;
            if k % cfg.decimate == 0 {
                data.x
                    .extend_from_slice(&inputs_for(NnInput::DesiredInverse, ideal, &r, &u_d)?);
                let du = match cfg.residual {
                    ResidualKind::True => s.delta_u_true,
                    ResidualKind::Measured => s.delta_u_measured,
                };
                data.y.extend_from_slice(du.as_slice());
            }
        }
    }
    Ok(())
}
