//! The reward terms: `tracking = -w_tracking * sum_axes (error in deg)^2`, `action = -w_action *
//! |a|^2`, `smoothness = -w_smoothness * |a - a_prev|^2`; the reward is their sum. A diverged
//! step's `tracking` is the penalty `-w_tracking * (45^2 + 20^2)`, the largest error the field of
//! regard allows.

use super::config::RewardWeights;

/// Number of reward terms (`tracking`, `action`, `smoothness`).
pub const N_TERMS: usize = 3;

/// The terms' names, in the order of `StepInfo::terms` (Python's info keys are `reward_<name>`).
pub const TERM_NAMES: [&str; N_TERMS] = ["tracking", "action", "smoothness"];

/// The tracking term for the errors `err` (rad).
pub fn tracking(w: &RewardWeights, err: &[f64; 2]) -> f64 {
    -w.tracking * (err[0].to_degrees().powi(2) + err[1].to_degrees().powi(2))
}

/// The tracking term of a diverged step.
pub fn divergence_penalty(w: &RewardWeights) -> f64 {
    -w.tracking * (45f64.powi(2) + 20f64.powi(2))
}

/// The action term for the (clipped) action `a`.
pub fn action(w: &RewardWeights, a: &[f64; 2]) -> f64 {
    -w.action * (a[0] * a[0] + a[1] * a[1])
}

/// The smoothness term for the action `a` after `prev`.
pub fn smoothness(w: &RewardWeights, a: &[f64; 2], prev: &[f64; 2]) -> f64 {
    -w.smoothness * ((a[0] - prev[0]).powi(2) + (a[1] - prev[1]).powi(2))
}

/// The reward: the terms summed.
pub fn total(terms: &[f64; N_TERMS]) -> f64 {
    terms.iter().sum()
}
