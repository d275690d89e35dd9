//! Per-episode statistics, accumulated by the env's step ([`EpisodeAccumulator`]) and reported
//! at the step that ends the episode ([`EpisodeStats`]; Python's `info["episode"]`, gymnasium's
//! `RecordEpisodeStatistics` keys `r`, `l`, `t` plus the control metrics per axis).
//!
//! Each is what a recomputation from the episode's step infos gives: the sum of the rewards, the
//! number of steps, and per axis the mean, maximum and RMS of `|error|` in degrees, the RMS of
//! `torque` (N m) and the fraction of steps with `saturated` set. The wall time runs from the
//! reset that started the episode to the end of its last step.

use std::time::Instant;

use super::step_info::StepInfo;

/// The running sums of an episode.
#[derive(Clone, Copy, Debug)]
pub struct EpisodeAccumulator {
    ret: f64,
    len: u64,
    abs_error: [f64; 2],
    max_abs_error: [f64; 2],
    sq_error: [f64; 2],
    sq_torque: [f64; 2],
    saturated: [u64; 2],
    started: Instant,
    /// Seconds from `started` to the end of the last step (set when the episode ends).
    elapsed: f64,
}

/// The statistics of an ended episode (field names: the batch's output fields).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeStats {
    /// The return: the sum of the rewards.
    pub episode_return: f64,
    /// The number of steps.
    pub episode_length: i64,
    /// Wall time from the reset to the end of the last step, s, rounded to 1 us (as gymnasium).
    pub episode_time: f64,
    /// Mean of `|error|` per axis, deg.
    pub episode_mean_abs_error_deg: [f64; 2],
    /// Largest `|error|` per axis, deg.
    pub episode_max_abs_error_deg: [f64; 2],
    /// RMS of the error per axis, deg.
    pub episode_rms_error_deg: [f64; 2],
    /// RMS of the torque sent to the plant per axis, N m.
    pub episode_effort_rms_nm: [f64; 2],
    /// Fraction of the steps in which the drive limited the command, per axis.
    pub episode_saturation_fraction: [f64; 2],
}

impl Default for EpisodeAccumulator {
    fn default() -> Self {
        Self::start()
    }
}

impl EpisodeAccumulator {
    /// A new episode, starting now.
    pub fn start() -> Self {
        Self::start_at(Instant::now())
    }

    /// A new episode that started at `started` (a batch's resets of one call share one reading
    /// of the clock: `PreparedReset::set_started`).
    pub fn start_at(started: Instant) -> Self {
        Self {
            ret: 0.0,
            len: 0,
            abs_error: [0.0; 2],
            max_abs_error: [0.0; 2],
            sq_error: [0.0; 2],
            sq_torque: [0.0; 2],
            saturated: [0; 2],
            started,
            elapsed: 0.0,
        }
    }

    /// Add a step's infos; `ended`: the step ended the episode (its wall time is taken).
    #[inline]
    pub fn add(&mut self, info: &StepInfo, ended: bool) {
        self.ret += info.reward;
        self.len += 1;
        for k in 0..2 {
            let e = info.error[k].to_degrees().abs();
            self.abs_error[k] += e;
            self.max_abs_error[k] = self.max_abs_error[k].max(e);
            self.sq_error[k] += e * e;
            self.sq_torque[k] += info.torque[k] * info.torque[k];
            self.saturated[k] += u64::from(info.saturated[k]);
        }
        if ended {
            self.elapsed = (self.started.elapsed().as_secs_f64() * 1e6).round() / 1e6;
        }
    }

    /// The statistics of the steps added so far.
    #[allow(clippy::cast_precision_loss, clippy::cast_possible_wrap)]
    pub fn stats(&self) -> EpisodeStats {
        let n = self.len.max(1) as f64;
        EpisodeStats {
            episode_return: self.ret,
            episode_length: self.len as i64,
            episode_time: self.elapsed,
            episode_mean_abs_error_deg: self.abs_error.map(|s| s / n),
            episode_max_abs_error_deg: self.max_abs_error,
            episode_rms_error_deg: self.sq_error.map(|s| (s / n).sqrt()),
            episode_effort_rms_nm: self.sq_torque.map(|s| (s / n).sqrt()),
            episode_saturation_fraction: self.saturated.map(|s| s as f64 / n),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec2;

    #[test]
    fn the_statistics_are_those_of_the_steps() {
        let mut acc = EpisodeAccumulator::start();
        let steps = [
            ([0.01, -0.02], [0.1, -0.3], [true, false], -1.5),
            ([-0.03, 0.0], [0.2, 0.4], [true, true], -0.5),
        ];
        for (k, (error, torque, saturated, reward)) in steps.iter().enumerate() {
            let info = StepInfo {
                error: *error,
                torque: Vec2::from(*torque),
                saturated: *saturated,
                reward: *reward,
                ..StepInfo::default()
            };
            acc.add(&info, k == 1);
        }
        let s = acc.stats();
        let d = |r: f64| r.to_degrees();
        assert_eq!((s.episode_return, s.episode_length), (-2.0, 2));
        assert!(s.episode_time >= 0.0 && s.episode_time < 1.0);
        assert_eq!(s.episode_mean_abs_error_deg, [(d(0.01) + d(0.03)) / 2.0, d(0.02) / 2.0]);
        assert_eq!(s.episode_max_abs_error_deg, [d(0.03), d(0.02)]);
        assert_eq!(s.episode_rms_error_deg[1], (d(0.02) * d(0.02) / 2.0).sqrt());
        assert_eq!(s.episode_effort_rms_nm[0], ((0.1_f64 * 0.1 + 0.2 * 0.2) / 2.0).sqrt());
        assert_eq!(s.episode_saturation_fraction, [1.0, 0.5]);
    }
}
