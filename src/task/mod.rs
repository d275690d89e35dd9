//! The reinforcement-learning tasks: one environment's logic (observation, action, reward,
//! termination), configured by a serde [`TaskConfig`]. The Python `gymnasium` classes and the
//! native batch ([`crate::batch`]) both run this code.
//!
//! | task | action (2 values in [-1, 1]) | reward |
//! |---|---|---|
//! | `Compensation` | a torque *added* to the cascaded PID + ideal-inverse torque `u_d`, scaled by `action_scale` (default the drive limit `Kt I_max`: 0.9225, 0.54 N m) | tracking error |
//! | `Tracking` | the drive torque itself (through T2V and the motors), scaled the same way | tracking error |
//! | `Stabilization` | the drive torque, scaled the same way; the base moves | line-of-sight error |
//!
//! Rewards: `tracking = -w_tracking * sum_axes (error in deg)^2` (for Stabilization the error is
//! the angle between the camera's line of sight and its target direction in inertial space, in
//! deg), `action = -w_action * |a|^2`, `smoothness = -w_smoothness * |a - a_prev|^2`; the
//! reward is their sum. An episode is truncated after `episode_steps`, or at once when the
//! simulation diverges (then `tracking` is the penalty `-w_tracking * (45^2 + 20^2)`, the
//! largest error the field of regard allows, and the observation is the last finite one).

//!
//! The rooms: [`config`] (the serde configuration and its validation), [`env`] (the episode
//! state machine), [`episode`] (the per-episode statistics), [`observation`] (the layouts as data, the writer, the line-of-sight
//! geometry), [`reward`] (the terms), [`step_info`] (what a step reports) and [`reference_dist`] (the reference distribution).

pub mod config;
pub mod env;
pub mod episode;
pub mod observation;
pub mod reference_dist;
pub mod reward;
pub mod step_info;

pub(crate) use config::spec_or_preset;
pub use config::{RewardWeights, StabilizationBase, TaskConfig, TaskKind};
pub(crate) use env::ResetShared;
pub use env::{Env, PreparedReset};
pub use episode::{EpisodeAccumulator, EpisodeStats};
pub use observation::{ObsField, OBS_BOUND, PRIVILEGED_DIM};
pub use reference_dist::ReferenceDistribution;
pub use reward::N_TERMS;
pub use step_info::StepInfo;
