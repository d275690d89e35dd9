//! Reference signals for one axis, each with analytic velocity and acceleration: sine, cosine,
//! pulse, linear chirp, the paper's training sweep, steps and random multisines (angles in rad,
//! times in s, frequencies in Hz); one per axis ([`AxisReferences`]); the paper's named ones and
//! its Tables II–III ([`paper`]). What each kind does (validation, evaluation, its edges) is in
//! `signal.rs`, the sums of sinusoids in `sinusoids.rs`.

pub mod paper;
mod signal;
mod sinusoids;

#[cfg(test)]
mod tests;

use serde::{Deserialize, Serialize};

use crate::error::Result;

pub use signal::{Edge, MAX_EDGES};
pub use sinusoids::SinusoidTerm;

/// The largest reference angle (amplitude, offset, value) [`Reference::validate`] accepts, rad.
pub const MAX_ANGLE: f64 = 100.0;
/// The highest reference frequency [`Reference::validate`] accepts, Hz.
pub const MAX_FREQ_HZ: f64 = 1.0e4;
/// The fastest smoothed edge (pulse and step rise time) [`Reference::validate`] accepts, s.
pub const MIN_RISE: f64 = 1.0e-6;

/// The default edge duration of a `steps` reference, s.
pub const STEPS_RISE: f64 = 0.01;
/// The default number of sinusoids of a multisine.
pub const MULTISINE_COMPONENTS: usize = 16;

fn half() -> f64 {
    0.5
}
fn steps_rise() -> f64 {
    STEPS_RISE
}
fn multisine_components() -> usize {
    MULTISINE_COMPONENTS
}

/// A reference position `r(t)` with `r_dot(t)` and `r_ddot(t)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Reference {
    /// `offset + amplitude sin(2 pi f t + phase)`.
    Sine {
        /// Amplitude, rad.
        amplitude: f64,
        /// Frequency, Hz.
        freq_hz: f64,
        /// Phase, rad.
        #[serde(default)]
        phase: f64,
        /// Offset, rad.
        #[serde(default)]
        offset: f64,
    },
    /// `offset + amplitude cos(2 pi f t + phase)`.
    Cosine {
        /// Amplitude, rad.
        amplitude: f64,
        /// Frequency, Hz.
        freq_hz: f64,
        /// Phase, rad.
        #[serde(default)]
        phase: f64,
        /// Offset, rad.
        #[serde(default)]
        offset: f64,
    },
    /// A square pulse train between `+amplitude` (for the first `duty` of each period) and
    /// `-amplitude`; with `rise > 0` each edge is a raised-cosine ramp of `rise` s (finite
    /// derivatives), with `rise = 0` the derivatives are zero between the jumps.
    Pulse {
        /// Amplitude, rad.
        amplitude: f64,
        /// Period, s.
        period: f64,
        /// Fraction of the period at `+amplitude`, in (0, 1) (default 0.5).
        #[serde(default = "half")]
        duty: f64,
        /// Edge duration, s.
        #[serde(default)]
        rise: f64,
    },
    /// Linear chirp `amplitude sin(2 pi (f0 t + (f1 - f0) t^2 / (2 duration)))` for
    /// `t <= duration`, continuing at `f1` after it.
    Chirp {
        /// Amplitude, rad.
        amplitude: f64,
        /// Start frequency, Hz.
        f0: f64,
        /// End frequency, Hz.
        f1: f64,
        /// Sweep duration, s.
        duration: f64,
        /// Use cosine instead of sine.
        #[serde(default)]
        cosine: bool,
    },
    /// The paper's training sweep (Sec. IV-A): a chirp from `f0` to `f1` over `duration` whose
    /// amplitude falls linearly from `amp_start` to `amp_end`.
    Sweep {
        /// Amplitude at t = 0, rad.
        amp_start: f64,
        /// Amplitude at `duration`, rad.
        amp_end: f64,
        /// Start frequency, Hz.
        f0: f64,
        /// End frequency, Hz.
        f1: f64,
        /// Duration, s.
        duration: f64,
        /// Use cosine instead of sine.
        #[serde(default)]
        cosine: bool,
    },
    /// Levels `values[i]` from `times[i]` on (zero before), raised-cosine edges of `rise` s.
    Steps {
        /// Switching times, s (increasing).
        times: Vec<f64>,
        /// Levels, rad.
        values: Vec<f64>,
        /// Edge duration, s (> 0; default [`STEPS_RISE`]).
        #[serde(default = "steps_rise")]
        rise: f64,
    },
    /// `components` sinusoids with frequencies evenly spaced over `[f_low, f_high]`, random
    /// phases from `seed`, equal amplitudes scaled to the RMS `rms`.
    Multisine {
        /// RMS, rad.
        rms: f64,
        /// Lowest frequency, Hz.
        f_low: f64,
        /// Highest frequency, Hz.
        f_high: f64,
        /// Number of sinusoids (default [`MULTISINE_COMPONENTS`]).
        #[serde(default = "multisine_components")]
        components: usize,
        /// Seed of the phases.
        #[serde(default)]
        seed: u64,
    },
    /// A constant.
    Constant {
        /// The value, rad.
        value: f64,
    },
}

/// Position, velocity and acceleration of a reference at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefSample {
    /// Position, rad.
    pub pos: f64,
    /// Velocity, rad/s.
    pub vel: f64,
    /// Acceleration, rad/s^2.
    pub acc: f64,
}

impl Reference {
    /// A `amplitude` sine at `freq_hz`.
    pub fn sine(amplitude: f64, freq_hz: f64) -> Self {
        Self::Sine {
            amplitude,
            freq_hz,
            phase: 0.0,
            offset: 0.0,
        }
    }
    /// A `amplitude` cosine at `freq_hz`.
    pub fn cosine(amplitude: f64, freq_hz: f64) -> Self {
        Self::Cosine {
            amplitude,
            freq_hz,
            phase: 0.0,
            offset: 0.0,
        }
    }
    /// The paper's tuning pulse: ±3°, 2 s period, 50% duty.
    pub fn tuning_pulse() -> Self {
        Self::Pulse {
            amplitude: 3f64.to_radians(),
            period: 2.0,
            duty: 0.5,
            rise: 0.0,
        }
    }
}

/// One reference per axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisReferences {
    /// The azimuth (yaw) reference.
    pub azimuth: Reference,
    /// The elevation (pitch) reference.
    pub elevation: Reference,
}

impl AxisReferences {
    /// Validate both.
    pub fn validate(&self) -> Result<()> {
        self.azimuth.validate("reference.azimuth")?;
        self.elevation.validate("reference.elevation")
    }
    /// Both axes at `t`.
    pub fn eval(&self, t: f64) -> [RefSample; 2] {
        [self.azimuth.eval(t), self.elevation.eval(t)]
    }

    /// The per-axis terms of [`Reference::terms`].
    pub fn terms(&self) -> [Vec<SinusoidTerm>; 2] {
        [self.azimuth.terms(), self.elevation.terms()]
    }

    /// [`AxisReferences::eval`] with the terms of [`AxisReferences::terms`].
    pub fn eval_with_terms(&self, t: f64, terms: &[Vec<SinusoidTerm>; 2]) -> [RefSample; 2] {
        [
            self.azimuth.eval_with_terms(t, &terms[0]),
            self.elevation.eval_with_terms(t, &terms[1]),
        ]
    }
}
