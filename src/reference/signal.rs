//! What each kind of reference is: which parameters are valid, its position, velocity and
//! acceleration at an instant, its carrier's frequency, phase and amplitude, a multisine's
//! terms, and the jumps of a pulse or steps (the instants a tracking metric may need to leave
//! out: at a jump the error equals the jump, whatever the controller does).

use std::f64::consts::{PI, TAU};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::sinusoids::{multisine_terms, sinusoid, sum_sinusoids, SinusoidTerm};
use super::{RefSample, Reference, MAX_ANGLE, MAX_FREQ_HZ, MIN_RISE};
use crate::error::{GimbalError, Result};
use crate::math::{cos, sin, sin_cos};

/// The raised cosine from 0 to 1 over `u` in [0, 1]: its value and its first two derivatives by `u`.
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

/// The carrier phase of a sweep from `f0` to `f1` Hz over `duration` s at `t` s (rad), with its
/// first two derivatives (rad/s, rad/s^2); it continues at `f1` after the sweep.
fn sweep_carrier(f0: f64, f1: f64, duration: f64, t: f64) -> (f64, f64, f64) {
    let k = (f1 - f0) / duration; // Hz/s
    if t <= duration {
        (TAU * (f0 * t + 0.5 * k * t * t), TAU * (f0 + k * t), TAU * k)
    } else {
        (
            TAU * (f0 * duration + 0.5 * k * duration * duration + f1 * (t - duration)),
            TAU * f1,
            0.0,
        )
    }
}

/// The most edges [`Reference::edges`] lists (a pulse of period 1 ms over 1e5 s has 2e8).
pub const MAX_EDGES: usize = 1_000_000;

/// One jump of a reference: it starts at `start` s, is complete at `end` s (`end == start` for an
/// ideal step) and changes the reference by `jump` rad.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Edge {
    /// Start, s.
    pub start: f64,
    /// Completion, s.
    pub end: f64,
    /// Change of the reference, rad.
    pub jump: f64,
}

impl Reference {
    /// Check the parameters, naming `field`: finite values, angles within
    /// [`MAX_ANGLE`] rad, frequencies within [`MAX_FREQ_HZ`], edges no faster than [`MIN_RISE`].
    pub fn validate(&self, field: &str) -> Result<()> {
        let bad = |k: &str, why: &str| Err(GimbalError::config(format!("{field}.{k}"), why.to_string()));
        // angles: finite and within MAX_ANGLE; frequencies: within [0, MAX_FREQ_HZ]
        let angle = |v: f64| v.is_finite() && v.abs() <= MAX_ANGLE;
        let freq = |v: f64| v.is_finite() && (0.0..=MAX_FREQ_HZ).contains(&v);
        // the carrier of a chirp or a sweep
        let carrier = |f0: f64, f1: f64, duration: f64| {
            if !(freq(f0) && freq(f1)) {
                return bad("f0", "f0 and f1 must be in [0, 10000] Hz");
            }
            if !(duration.is_finite() && duration > 0.0) {
                return bad("duration", "must be finite and > 0 s");
            }
            Ok(())
        };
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
                carrier(*f0, *f1, *duration)?;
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
                carrier(*f0, *f1, *duration)?;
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
                if *components > 1 && f_high == f_low {
                    // (components of one frequency interfere: their sum's RMS is not `rms`)
                    return bad("f_high", "must be above f_low for more than one component");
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
                let tc = t.min(*duration);
                let (phi, dphi, ddphi) = sweep_carrier(*f0, *f1, *duration, t);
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
            // the sum of its terms, in order, is the multisine
            Self::Multisine { .. } => sum_sinusoids(self.multisine_terms(), t),
            Self::Constant { value } => RefSample {
                pos: *value,
                vel: 0.0,
                acc: 0.0,
            },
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
    /// chirps and sweeps, `+pi` where their amplitude is negative; `None` otherwise. `pos =
    /// amplitude(t) sin(phase(t)) (+ offset)`, with [`Reference::amplitude`] never negative.
    pub fn phase(&self, t: f64) -> Option<f64> {
        let carrier = match self {
            Self::Sine { freq_hz, phase, .. } => TAU * freq_hz * t + phase,
            Self::Cosine { freq_hz, phase, .. } => TAU * freq_hz * t + phase + 0.5 * PI,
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
                let phi = sweep_carrier(*f0, *f1, *duration, t).0;
                if *cosine {
                    phi + 0.5 * PI
                } else {
                    phi
                }
            }
            _ => return None,
        };
        let negative = self.signed_amplitude(t).is_some_and(|a| a < 0.0);
        Some(if negative { carrier + PI } else { carrier })
    }

    /// The amplitude at `t` (chirps, sweeps, sinusoids, pulses), rad, never negative (a negative
    /// one's sign is in [`Reference::phase`]).
    pub fn amplitude(&self, t: f64) -> Option<f64> {
        self.signed_amplitude(t).map(f64::abs)
    }

    /// The amplitude at `t` as given (chirps, sweeps, sinusoids, pulses), rad.
    fn signed_amplitude(&self, t: f64) -> Option<f64> {
        match self {
            Self::Sine { amplitude, .. }
            | Self::Cosine { amplitude, .. }
            | Self::Chirp { amplitude, .. }
            | Self::Pulse { amplitude, .. } => Some(*amplitude),
            Self::Sweep {
                amp_start,
                amp_end,
                duration,
                ..
            } => Some(amp_start + (amp_end - amp_start) * t.min(*duration) / duration),
            _ => None,
        }
    }

    /// The multisine's component phases (rad), drawn from its seed (those of its terms, which
    /// [`Reference::eval`] sums); empty for the other kinds.
    pub fn phases(&self) -> Vec<f64> {
        self.multisine_terms().map(|k| k.phase).collect()
    }

    /// The multisine's sinusoids with their constants (the phases of [`Reference::phases`]);
    /// empty for the other kinds. [`Reference::eval_with_terms`] takes them, so that an env
    /// evaluating its reference every step prepares them once per episode.
    pub fn terms(&self) -> Vec<SinusoidTerm> {
        self.multisine_terms().collect()
    }

    /// The multisine's terms in order, each phase drawn from its seed as it comes (no
    /// allocation: [`Reference::eval`] sums them at every call); none for the other kinds.
    fn multisine_terms(&self) -> impl Iterator<Item = SinusoidTerm> {
        let (rms, f_low, f_high, n, seed) = match self {
            Self::Multisine {
                rms,
                f_low,
                f_high,
                components,
                seed,
            } => (*rms, *f_low, *f_high, *components, *seed),
            _ => (0.0, 0.0, 0.0, 0, 0),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        multisine_terms(rms, f_low, f_high, n, move |_| rng.random::<f64>() * TAU)
    }

    /// [`Reference::eval`] with the terms of [`Reference::terms`] given (bit for bit the same
    /// value; terms of the wrong length are ignored).
    pub fn eval_with_terms(&self, t: f64, terms: &[SinusoidTerm]) -> RefSample {
        match self {
            Self::Multisine { components, .. } if terms.len() == *components => sum_sinusoids(terms.iter().copied(), t),
            _ => self.eval(t),
        }
    }

    /// The jumps that start in `[0, duration]` s: every edge of a `pulse` (the rising edges at
    /// `k period`, from `-amplitude` to `+amplitude`, and the falling ones at
    /// `k period + duty period`; with `rise = 0` the reference starts at `+amplitude` at t = 0, so
    /// there is no edge at 0) and every level change of `steps` (levels start from 0). Other
    /// kinds have none. An edge at `duration` itself is included: a run's samples are at the ends
    /// of its control periods, the last one at `duration` s, where such a jump has already
    /// happened. Edges of zero jump are left out. A pulse of more than [`MAX_EDGES`] edges in
    /// `duration` is an error.
    pub fn edges(&self, duration: f64) -> Result<Vec<Edge>> {
        if !duration.is_finite() {
            return Err(GimbalError::non_finite("duration"));
        }
        let mut out = Vec::new();
        let mut push = |start: f64, end: f64, jump: f64| {
            if jump != 0.0 {
                out.push(Edge { start, end, jump });
            }
        };
        match self {
            Self::Pulse {
                amplitude,
                period,
                duty,
                rise,
            } => {
                if duration / period > (MAX_EDGES / 2) as f64 {
                    return Err(GimbalError::config(
                        "duration",
                        format!("the pulse has more than {MAX_EDGES} edges in {duration} s"),
                    ));
                }
                let mut k = 0u64;
                while k as f64 * period <= duration {
                    let (up, down) = (k as f64 * period, (k as f64 + duty) * period);
                    if *rise > 0.0 || k > 0 {
                        push(up, up + rise, 2.0 * amplitude);
                    }
                    if down <= duration {
                        push(down, down + rise, -2.0 * amplitude);
                    }
                    k += 1;
                }
            }
            Self::Steps { times, values, rise } => {
                let mut prev = 0.0;
                for (t0, v) in times.iter().zip(values) {
                    if *v != prev && *t0 <= duration && t0 + rise > 0.0 {
                        push(*t0, t0 + rise, v - prev);
                    }
                    prev = *v;
                }
            }
            _ => {}
        }
        Ok(out)
    }
}
