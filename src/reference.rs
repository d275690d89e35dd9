//! Reference signals for one axis, each with analytic velocity and acceleration: sine, cosine,
//! pulse, linear chirp, the paper's training sweep, steps and random multisines (angles in rad,
//! times in s, frequencies in Hz).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

use crate::error::{GimbalError, Result};
use crate::math::{cos, sin, sin_cos};

/// The largest reference angle (amplitude, offset, value) [`Reference::validate`] accepts, rad.
pub const MAX_ANGLE: f64 = 100.0;
/// The highest reference frequency [`Reference::validate`] accepts, Hz.
pub const MAX_FREQ_HZ: f64 = 1.0e4;
/// The fastest smoothed edge (pulse and step rise time) [`Reference::validate`] accepts, s.
pub const MIN_RISE: f64 = 1.0e-6;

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
        /// Fraction of the period at `+amplitude`, in (0, 1).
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
        /// Edge duration, s (> 0).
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
        /// Number of sinusoids.
        components: usize,
        /// Seed of the phases.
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

fn smooth_edge(u: f64) -> (f64, f64, f64) {
    // raised cosine from 0 to 1 over u in [0, 1]: value, d/du, d2/du2
    if u <= 0.0 {
        (0.0, 0.0, 0.0)
    } else if u >= 1.0 {
        (1.0, 0.0, 0.0)
    } else {
        (
            0.5 - 0.5 * cos(PI * u),
            0.5 * PI * sin(PI * u),
            0.5 * PI * PI * cos(PI * u),
        )
    }
}

/// The sum of `n` equal sinusoids of total RMS `rms` at frequencies spaced evenly over
/// `[f_low, f_high]` (Hz), component `i` with phase `phase(i)` (rad), at `t` (s).
fn multisine(rms: f64, f_low: f64, f_high: f64, n: usize, t: f64, phase: impl FnMut(usize) -> f64) -> RefSample {
    sum_sinusoids(multisine_terms(rms, f_low, f_high, n, phase), t)
}

/// The constants of one sinusoid of a multisine: `pos = a sin(w t + phase)`, `vel = a w cos`,
/// `acc = -a w^2 sin` (the gains multiplied as [`sinusoid`] multiplies them, so that a sum
/// from them has the same bits).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SinusoidTerm {
    /// Angular frequency, rad/s.
    pub w: f64,
    /// Phase, rad.
    pub phase: f64,
    /// `a`, rad.
    pub pos_gain: f64,
    /// `a w`, rad/s.
    pub vel_gain: f64,
    /// `-a w^2`, rad/s^2.
    pub acc_gain: f64,
}

/// The components of [`multisine`].
fn multisine_terms(
    rms: f64,
    f_low: f64,
    f_high: f64,
    n: usize,
    mut phase: impl FnMut(usize) -> f64,
) -> impl Iterator<Item = SinusoidTerm> {
    let a = rms * (2.0 / n as f64).sqrt();
    (0..n).map(move |i| {
        let f = if n == 1 {
            f_low
        } else {
            f_low + (f_high - f_low) * i as f64 / (n - 1) as f64
        };
        let w = TAU * f;
        SinusoidTerm {
            w,
            phase: phase(i),
            pos_gain: a,
            vel_gain: a * w,
            acc_gain: -a * w * w,
        }
    })
}

/// The sum of the sinusoids `terms` at `t`, in order (as [`sinusoid`] evaluates each).
fn sum_sinusoids(terms: impl IntoIterator<Item = SinusoidTerm>, t: f64) -> RefSample {
    let mut out = RefSample::default();
    for k in terms {
        let (s, c) = sin_cos(k.w * t + k.phase);
        out.pos += k.pos_gain * s;
        out.vel += k.vel_gain * c;
        out.acc += k.acc_gain * s;
    }
    out
}

fn sinusoid(amp: f64, w: f64, phase: f64, t: f64) -> RefSample {
    let (s, c) = sin_cos(w * t + phase);
    RefSample {
        pos: amp * s,
        vel: amp * w * c,
        acc: -amp * w * w * s,
    }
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

    /// Check the parameters, naming `field`: finite values, angles within
    /// [`MAX_ANGLE`] rad, frequencies within [`MAX_FREQ_HZ`], edges no faster than [`MIN_RISE`].
    pub fn validate(&self, field: &str) -> Result<()> {
        let bad = |k: &str, why: &str| Err(GimbalError::config(format!("{field}.{k}"), why.to_string()));
        // angles: finite and within MAX_ANGLE; frequencies: within [0, MAX_FREQ_HZ]
        let angle = |v: f64| v.is_finite() && v.abs() <= MAX_ANGLE;
        let freq = |v: f64| v.is_finite() && (0.0..=MAX_FREQ_HZ).contains(&v);
        match self {
            Self::Sine {
                amplitude,
                freq_hz,
                phase,
                offset,
            }
            | Self::Cosine {
                amplitude,
                freq_hz,
                phase,
                offset,
            } => {
                if !(angle(*amplitude) && phase.is_finite() && angle(*offset)) {
                    return bad(
                        "amplitude",
                        "amplitude and offset must be finite and within 100 rad, phase finite",
                    );
                }
                if !freq(*freq_hz) {
                    return bad("freq_hz", "must be in [0, 10000] Hz");
                }
            }
            Self::Pulse {
                amplitude,
                period,
                duty,
                rise,
            } => {
                if !angle(*amplitude) {
                    return bad("amplitude", "must be finite and within 100 rad");
                }
                if !(period.is_finite() && *period > 0.0) {
                    return bad("period", "must be finite and > 0 s");
                }
                if !(*duty > 0.0 && *duty < 1.0) {
                    return bad("duty", "must be in (0, 1)");
                }
                if !(rise.is_finite() && (*rise == 0.0 || *rise >= MIN_RISE) && *rise < duty.min(1.0 - duty) * period) {
                    return bad(
                        "rise",
                        "must be 0 (ideal steps) or >= 1e-6 s, and shorter than both parts of the period",
                    );
                }
            }
            Self::Chirp {
                amplitude,
                f0,
                f1,
                duration,
                ..
            } => {
                if !angle(*amplitude) {
                    return bad("amplitude", "must be finite and within 100 rad");
                }
                if !(freq(*f0) && freq(*f1)) {
                    return bad("f0", "f0 and f1 must be in [0, 10000] Hz");
                }
                if !(duration.is_finite() && *duration > 0.0) {
                    return bad("duration", "must be finite and > 0 s");
                }
            }
            Self::Sweep {
                amp_start,
                amp_end,
                f0,
                f1,
                duration,
                ..
            } => {
                if !(angle(*amp_start) && angle(*amp_end)) {
                    return bad("amp_start", "amplitudes must be finite and within 100 rad");
                }
                if !(freq(*f0) && freq(*f1)) {
                    return bad("f0", "f0 and f1 must be in [0, 10000] Hz");
                }
                if !(duration.is_finite() && *duration > 0.0) {
                    return bad("duration", "must be finite and > 0 s");
                }
            }
            Self::Steps { times, values, rise } => {
                if times.len() != values.len() {
                    return bad("values", "needs one value per time");
                }
                if !(rise.is_finite() && *rise >= MIN_RISE) {
                    return bad("rise", "must be finite and >= 1e-6 s");
                }
                if times.windows(2).any(|w| w[1] < w[0])
                    || !times.iter().all(|v| v.is_finite())
                    || !values.iter().all(|v| angle(*v))
                {
                    return bad(
                        "times",
                        "times must be finite and increasing, values finite and within 100 rad",
                    );
                }
            }
            Self::Multisine {
                rms,
                f_low,
                f_high,
                components,
                ..
            } => {
                if !(angle(*rms) && *rms >= 0.0) {
                    return bad("rms", "must be finite, >= 0 and within 100 rad");
                }
                if !(freq(*f_low) && freq(*f_high) && *f_low > 0.0 && f_high >= f_low) {
                    return bad("f_low", "need 0 < f_low <= f_high <= 10000 Hz");
                }
                if *components == 0 || *components > 10_000 {
                    return bad("components", "must be in 1..=10000");
                }
            }
            Self::Constant { value } => {
                if !angle(*value) {
                    return bad("value", "must be finite and within 100 rad");
                }
            }
        }
        Ok(())
    }

    /// Position, velocity and acceleration at `t` (s).
    pub fn eval(&self, t: f64) -> RefSample {
        match self {
            Self::Sine {
                amplitude,
                freq_hz,
                phase,
                offset,
            } => {
                let mut s = sinusoid(*amplitude, TAU * freq_hz, *phase, t);
                s.pos += offset;
                s
            }
            Self::Cosine {
                amplitude,
                freq_hz,
                phase,
                offset,
            } => {
                let mut s = sinusoid(*amplitude, TAU * freq_hz, phase + 0.5 * PI, t);
                s.pos += offset;
                s
            }
            Self::Pulse {
                amplitude,
                period,
                duty,
                rise,
            } => {
                let tau = t.rem_euclid(*period);
                let high = duty * period;
                if *rise <= 0.0 {
                    return RefSample {
                        pos: if tau < high { *amplitude } else { -amplitude },
                        vel: 0.0,
                        acc: 0.0,
                    };
                }
                // rising edge at tau = 0 (from -A to +A), falling edge at tau = high
                let (u, sign) = if tau < high {
                    (tau / rise, 1.0)
                } else {
                    ((tau - high) / rise, -1.0)
                };
                let (v, dv, ddv) = smooth_edge(u);
                let a = *amplitude;
                RefSample {
                    pos: sign * (-a + 2.0 * a * v),
                    vel: sign * 2.0 * a * dv / rise,
                    acc: sign * 2.0 * a * ddv / (rise * rise),
                }
            }
            Self::Chirp {
                amplitude,
                f0,
                f1,
                duration,
                cosine,
            } => Self::Sweep {
                amp_start: *amplitude,
                amp_end: *amplitude,
                f0: *f0,
                f1: *f1,
                duration: *duration,
                cosine: *cosine,
            }
            .eval(t),
            Self::Sweep {
                amp_start,
                amp_end,
                f0,
                f1,
                duration,
                cosine,
            } => {
                let k = (f1 - f0) / duration; // Hz/s
                let tc = t.min(*duration);
                // phase, its rate and acceleration (continuing at f1 after the sweep)
                let (phi, dphi, ddphi) = if t <= *duration {
                    (TAU * (f0 * t + 0.5 * k * t * t), TAU * (f0 + k * t), TAU * k)
                } else {
                    (
                        TAU * (f0 * duration + 0.5 * k * duration * duration + f1 * (t - duration)),
                        TAU * f1,
                        0.0,
                    )
                };
                let (a, da) = if t <= *duration {
                    (
                        amp_start + (amp_end - amp_start) * tc / duration,
                        (amp_end - amp_start) / duration,
                    )
                } else {
                    (*amp_end, 0.0)
                };
                let phi = if *cosine { phi + 0.5 * PI } else { phi };
                let (s, c) = sin_cos(phi);
                RefSample {
                    pos: a * s,
                    vel: da * s + a * c * dphi,
                    acc: 2.0 * da * c * dphi + a * (c * ddphi - s * dphi * dphi),
                }
            }
            Self::Steps { times, values, rise } => {
                let mut out = RefSample::default();
                let mut prev = 0.0;
                for (t0, v) in times.iter().zip(values) {
                    let (s, ds, dds) = smooth_edge((t - t0) / rise);
                    let dv = v - prev;
                    out.pos += dv * s;
                    out.vel += dv * ds / rise;
                    out.acc += dv * dds / (rise * rise);
                    prev = *v;
                }
                out
            }
            Self::Multisine {
                rms,
                f_low,
                f_high,
                components,
                seed,
            } => {
                let mut rng = ChaCha8Rng::seed_from_u64(*seed);
                multisine(*rms, *f_low, *f_high, *components, t, |_| rng.random::<f64>() * TAU)
            }
            Self::Constant { value } => RefSample {
                pos: *value,
                vel: 0.0,
                acc: 0.0,
            },
        }
    }

    /// The multisine's component phases (rad), drawn from its seed as [`Reference::eval`] draws
    /// them; empty for the other kinds.
    pub fn phases(&self) -> Vec<f64> {
        match self {
            Self::Multisine { components, seed, .. } => {
                let mut rng = ChaCha8Rng::seed_from_u64(*seed);
                (0..*components).map(|_| rng.random::<f64>() * TAU).collect()
            }
            _ => Vec::new(),
        }
    }

    /// The multisine's sinusoids with their constants (the phases of [`Reference::phases`]);
    /// empty for the other kinds. [`Reference::eval_with_terms`] takes them, so that an env
    /// evaluating its reference every step prepares them once per episode.
    pub fn terms(&self) -> Vec<SinusoidTerm> {
        match self {
            Self::Multisine {
                rms,
                f_low,
                f_high,
                components,
                ..
            } => {
                let phases = self.phases();
                multisine_terms(*rms, *f_low, *f_high, *components, |i| phases[i]).collect()
            }
            _ => Vec::new(),
        }
    }

    /// [`Reference::eval`] with the terms of [`Reference::terms`] given (bit for bit the same
    /// value; terms of the wrong length are ignored).
    pub fn eval_with_terms(&self, t: f64, terms: &[SinusoidTerm]) -> RefSample {
        match self {
            Self::Multisine { components, .. } if terms.len() == *components => sum_sinusoids(terms.iter().copied(), t),
            _ => self.eval(t),
        }
    }

    /// The instantaneous frequency at `t`, Hz (for chirps and sweeps; the frequency for
    /// sinusoids; `None` otherwise).
    pub fn frequency(&self, t: f64) -> Option<f64> {
        match self {
            Self::Sine { freq_hz, .. } | Self::Cosine { freq_hz, .. } => Some(*freq_hz),
            Self::Chirp { f0, f1, duration, .. } | Self::Sweep { f0, f1, duration, .. } => {
                Some(f0 + (f1 - f0) * t.min(*duration) / duration)
            }
            _ => None,
        }
    }

    /// The phase of the carrier at `t` (rad) for sinusoids (sine carrier: a cosine has `+pi/2`),
    /// chirps and sweeps; `None` otherwise. `pos = amplitude(t) sin(phase(t)) (+ offset)`.
    pub fn phase(&self, t: f64) -> Option<f64> {
        match self {
            Self::Sine { freq_hz, phase, .. } => Some(TAU * freq_hz * t + phase),
            Self::Cosine { freq_hz, phase, .. } => Some(TAU * freq_hz * t + phase + 0.5 * PI),
            Self::Chirp {
                f0,
                f1,
                duration,
                cosine,
                ..
            }
            | Self::Sweep {
                f0,
                f1,
                duration,
                cosine,
                ..
            } => {
                let k = (f1 - f0) / duration;
                let phi = if t <= *duration {
                    TAU * (f0 * t + 0.5 * k * t * t)
                } else {
                    TAU * (f0 * duration + 0.5 * k * duration * duration + f1 * (t - duration))
                };
                Some(if *cosine { phi + 0.5 * PI } else { phi })
            }
            _ => None,
        }
    }

    /// The amplitude at `t` (chirps, sweeps, sinusoids, pulses), rad.
    pub fn amplitude(&self, t: f64) -> Option<f64> {
        match self {
            Self::Sine { amplitude, .. }
            | Self::Cosine { amplitude, .. }
            | Self::Chirp { amplitude, .. }
            | Self::Pulse { amplitude, .. } => Some(amplitude.abs()),
            Self::Sweep {
                amp_start,
                amp_end,
                duration,
                ..
            } => Some((amp_start + (amp_end - amp_start) * t.min(*duration) / duration).abs()),
            _ => None,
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
    /// Reference Set `k` of the paper (k = 1..5): 5° azimuth sine and 5° elevation cosine at k Hz.
    pub fn paper_set(k: u32) -> Self {
        let a = 5f64.to_radians();
        Self {
            azimuth: Reference::sine(a, k as f64),
            elevation: Reference::cosine(a, k as f64),
        }
    }
    /// The paper's training sweep: 30°→1° azimuth (sine), 15°→1° elevation (cosine, as the
    /// reference sets), 0.5→5 Hz over `duration` s.
    pub fn training_sweep(duration: f64) -> Self {
        Self {
            azimuth: Reference::Sweep {
                amp_start: 30f64.to_radians(),
                amp_end: 1f64.to_radians(),
                f0: 0.5,
                f1: 5.0,
                duration,
                cosine: false,
            },
            elevation: Reference::Sweep {
                amp_start: 15f64.to_radians(),
                amp_end: 1f64.to_radians(),
                f0: 0.5,
                f1: 5.0,
                duration,
                cosine: true,
            },
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multisine_phases_drawn_once_give_the_same_bits() {
        for (n, seed) in [(1usize, 3u64), (8, 12345), (33, 7)] {
            let r = Reference::Multisine {
                rms: 0.1,
                f_low: 0.2,
                f_high: 5.0,
                components: n,
                seed,
            };
            let terms = r.terms();
            assert_eq!(terms.len(), n);
            // the terms sum to the bits of each component's sinusoid summed in order
            let phases = r.phases();
            let direct = |t: f64| {
                let a = 0.1 * (2.0 / n as f64).sqrt();
                let mut out = RefSample::default();
                for (i, ph) in phases.iter().enumerate() {
                    let f = if n == 1 {
                        0.2
                    } else {
                        0.2 + (5.0 - 0.2) * i as f64 / (n - 1) as f64
                    };
                    let s = sinusoid(a, TAU * f, *ph, t);
                    out.pos += s.pos;
                    out.vel += s.vel;
                    out.acc += s.acc;
                }
                out
            };
            for k in 0..200 {
                let t = k as f64 * 1e-3 * 7.3;
                let (a, b) = (r.eval(t), r.eval_with_terms(t, &terms));
                let d = direct(t);
                assert_eq!(
                    [a.pos, a.vel, a.acc].map(f64::to_bits),
                    [d.pos, d.vel, d.acc].map(f64::to_bits)
                );
                assert_eq!(
                    [a.pos, a.vel, a.acc].map(f64::to_bits),
                    [b.pos, b.vel, b.acc].map(f64::to_bits)
                );
            }
            // terms of another length are ignored, not misused
            let c = r.eval_with_terms(0.3, &terms[..n - 1]);
            assert_eq!(c, r.eval(0.3));
        }
        let sine = Reference::cosine(0.2, 1.5);
        assert!(sine.terms().is_empty());
        assert_eq!(sine.eval_with_terms(0.25, &[]), sine.eval(0.25));
    }

    fn all() -> Vec<Reference> {
        vec![
            Reference::Sine {
                amplitude: 0.1,
                freq_hz: 2.0,
                phase: 0.3,
                offset: 0.05,
            },
            Reference::cosine(0.2, 1.5),
            Reference::Pulse {
                amplitude: 0.05,
                period: 2.0,
                duty: 0.5,
                rise: 0.05,
            },
            Reference::Chirp {
                amplitude: 0.02,
                f0: 0.0,
                f1: 20.0,
                duration: 10.0,
                cosine: false,
            },
            Reference::Sweep {
                amp_start: 0.5,
                amp_end: 0.02,
                f0: 0.5,
                f1: 5.0,
                duration: 20.0,
                cosine: true,
            },
            Reference::Steps {
                times: vec![0.5, 1.2],
                values: vec![0.1, -0.05],
                rise: 0.1,
            },
            Reference::Multisine {
                rms: 0.05,
                f_low: 0.2,
                f_high: 3.0,
                components: 12,
                seed: 4,
            },
        ]
    }

    #[test]
    fn derivatives_match_finite_differences() {
        for r in all() {
            r.validate("r").unwrap();
            for k in 1..400 {
                let t = k as f64 * 0.0371;
                let h = 1e-6;
                let (p, m, c) = (r.eval(t + h), r.eval(t - h), r.eval(t));
                let vel = (p.pos - m.pos) / (2.0 * h);
                let acc = (p.vel - m.vel) / (2.0 * h);
                assert!(
                    (vel - c.vel).abs() < 1e-5 * (1.0 + c.vel.abs()),
                    "{r:?} at {t}: vel {vel} vs {}",
                    c.vel
                );
                assert!(
                    (acc - c.acc).abs() < 1e-4 * (1.0 + c.acc.abs()),
                    "{r:?} at {t}: acc {acc} vs {}",
                    c.acc
                );
            }
        }
    }

    #[test]
    fn chirp_instantaneous_frequency() {
        let r = Reference::Chirp {
            amplitude: 1.0,
            f0: 0.0,
            f1: 20.0,
            duration: 10.0,
            cosine: false,
        };
        // the phase rate / (2 pi) equals f0 + (f1 - f0) t / T: count zero crossings in windows
        for (t0, f_expected) in [(2.5, 5.0), (5.0, 10.0), (7.5, 15.0)] {
            let dt = 1e-5;
            let w = 0.2;
            let mut crossings = 0;
            let mut prev = r.eval(t0 - w / 2.0).pos;
            let n = (w / dt) as usize;
            for i in 1..=n {
                let v = r.eval(t0 - w / 2.0 + i as f64 * dt).pos;
                if (v > 0.0) != (prev > 0.0) {
                    crossings += 1;
                }
                prev = v;
            }
            let f = crossings as f64 / (2.0 * w);
            assert!((f - f_expected).abs() <= 2.5, "at {t0}: {f} Hz vs {f_expected}");
            assert!((r.frequency(t0).unwrap() - f_expected).abs() < 1e-12);
            // and exactly: |d(phase)/dt| = |vel| / sqrt(1 - pos^2) for the unit-amplitude chirp
            let s = r.eval(t0);
            if s.pos.abs() < 0.9 {
                let rate = s.vel.abs() / (1.0 - s.pos * s.pos).sqrt();
                assert!((rate / TAU - f_expected).abs() < 1e-6, "{}", rate / TAU);
            }
            assert!((r.phase(t0).unwrap() - TAU * 0.5 * 2.0 * t0 * t0).abs() < 1e-9);
        }
    }

    #[test]
    fn pulse_levels_and_sweep_amplitude() {
        let p = Reference::tuning_pulse();
        assert!((p.eval(0.3).pos - 3f64.to_radians()).abs() < 1e-15);
        assert!((p.eval(1.3).pos + 3f64.to_radians()).abs() < 1e-15);
        let s = AxisReferences::training_sweep(20.0);
        assert!((s.azimuth.amplitude(0.0).unwrap() - 30f64.to_radians()).abs() < 1e-15);
        assert!((s.elevation.amplitude(20.0).unwrap() - 1f64.to_radians()).abs() < 1e-15);
        assert_eq!(s.azimuth.frequency(20.0), Some(5.0));
    }
}
