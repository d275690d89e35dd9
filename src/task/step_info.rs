//! What one env's step reports besides the observation ([`StepInfo`]): written by
//! [`super::Env`]'s step, read by the episode statistics ([`super::episode`]) and the batch's
//! output rows. Its own file so that the statistics need not name the env (no module cycle).

use super::reward::N_TERMS;
use crate::math::Vec2;

/// What a step reports besides the observation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// The reward.
    pub reward: f64,
    /// `[tracking, action, smoothness]`, summing to `reward`.
    pub terms: [f64; N_TERMS],
    /// The episode hit its length (or diverged).
    pub truncated: bool,
    /// The simulation diverged.
    pub diverged: bool,
    /// True residual `delta_u`, N m.
    pub delta_u_true: Vec2,
    /// Measured residual, N m.
    pub delta_u_measured: Vec2,
    /// The baseline torque `u_d` (Compensation), N m.
    pub u_d: Vec2,
    /// The torque command sent to the plant, N m.
    pub torque: Vec2,
    /// Per axis: the drive limited the command in this step (voltage or current limit).
    pub saturated: [bool; 2],
    /// Tracking errors `[az, el]` (rad), or `[LOS error, 0]` for Stabilization.
    pub error: [f64; 2],
    /// True joint state at the end of the step.
    pub state: [f64; 4],
    /// True joint accelerations at the end of the step, rad/s^2.
    pub qdd: Vec2,
    /// Steps taken in this episode.
    pub step: usize,
}
