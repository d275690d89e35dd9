//! The distribution from which each episode draws its reference (one per axis), kept inside the
//! field-of-regard limits (Table B.II: ±45° azimuth, ±20° elevation).

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};
use crate::reference::{AxisReferences, Reference};

/// How references are drawn per episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceDistribution {
    /// Relative weights of `[sine, chirp, pulse, sweep, multisine]`.
    pub weights: [f64; 5],
    /// Amplitude range per axis `[[az_lo, az_hi], [el_lo, el_hi]]`, rad (clipped to the field
    /// of regard).
    pub amplitude: [[f64; 2]; 2],
    /// Frequency range, Hz (sines and multisines; chirps and sweeps end inside it).
    pub freq_hz: [f64; 2],
    /// Pulse amplitude cap, rad (pulses are steps; large ones saturate the drive).
    pub pulse_amplitude: f64,
    /// A fixed reference for every episode instead (evaluation).
    pub fixed: Option<AxisReferences>,
}

impl Default for ReferenceDistribution {
    fn default() -> Self {
        Self {
            weights: [0.4, 0.2, 0.15, 0.15, 0.1],
            amplitude: [
                [1f64.to_radians(), 20f64.to_radians()],
                [1f64.to_radians(), 10f64.to_radians()],
            ],
            freq_hz: [0.2, 5.0],
            pulse_amplitude: 5f64.to_radians(),
            fixed: None,
        }
    }
}

impl ReferenceDistribution {
    /// Validate against the field of regard `[yaw, pitch]` (rad).
    pub fn validate(&self, field_of_regard: &[f64; 2]) -> Result<()> {
        if self.weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) || self.weights.iter().sum::<f64>() <= 0.0 {
            return Err(GimbalError::config(
                "reference.weights",
                "must be finite, >= 0, and not all zero",
            ));
        }
        #[allow(clippy::needless_range_loop)] // k indexes several per-axis arrays
        for k in 0..2 {
            let [lo, hi] = self.amplitude[k];
            if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi >= lo) {
                return Err(GimbalError::config(
                    format!("reference.amplitude[{k}]"),
                    "need 0 <= low <= high",
                ));
            }
            if lo > field_of_regard[k] {
                return Err(GimbalError::config(
                    format!("reference.amplitude[{k}]"),
                    format!("low {lo} rad exceeds the field of regard {} rad", field_of_regard[k]),
                ));
            }
        }
        let [f0, f1] = self.freq_hz;
        if !(f0.is_finite() && f1.is_finite() && f0 > 0.0 && f1 >= f0) {
            return Err(GimbalError::config("reference.freq_hz", "need 0 < low <= high"));
        }
        // the references drawn from it must pass Reference::validate (checked here, not at reset)
        if f1 > crate::reference::MAX_FREQ_HZ {
            return Err(GimbalError::config(
                "reference.freq_hz",
                format!("high {f1:e} Hz exceeds {:e} Hz", crate::reference::MAX_FREQ_HZ),
            ));
        }
        if !(self.pulse_amplitude.is_finite() && self.pulse_amplitude > 0.0) {
            return Err(GimbalError::config(
                "reference.pulse_amplitude",
                "must be finite and > 0",
            ));
        }
        if let Some(f) = &self.fixed {
            f.validate()?;
        }
        Ok(())
    }

    /// Draw the references of one episode of `duration` s.
    pub fn sample(&self, rng: &mut ChaCha8Rng, duration: f64, field_of_regard: &[f64; 2]) -> AxisReferences {
        if let Some(f) = &self.fixed {
            return f.clone();
        }
        let total: f64 = self.weights.iter().sum();
        let mut pick = rng.random::<f64>() * total;
        let mut kind = 0;
        for (i, w) in self.weights.iter().enumerate() {
            if pick < *w {
                kind = i;
                break;
            }
            pick -= w;
            kind = i;
        }
        let u = |rng: &mut ChaCha8Rng, lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
        let [f_lo, f_hi] = self.freq_hz;
        let axis = |k: usize, rng: &mut ChaCha8Rng| -> Reference {
            let cap = 0.95 * field_of_regard[k];
            let amp = u(rng, self.amplitude[k][0], self.amplitude[k][1]).min(cap);
            let phase = u(rng, 0.0, std::f64::consts::TAU);
            match kind {
                0 => Reference::Sine {
                    amplitude: amp,
                    freq_hz: u(rng, f_lo, f_hi),
                    phase,
                    offset: 0.0,
                },
                1 => Reference::Chirp {
                    amplitude: amp.min(5f64.to_radians()),
                    f0: 0.0,
                    f1: u(rng, f_lo.max(1.0).min(f_hi), f_hi),
                    duration,
                    cosine: false,
                },
                2 => Reference::Pulse {
                    amplitude: amp.min(self.pulse_amplitude),
                    period: u(rng, 0.5, 2.0),
                    duty: 0.5,
                    rise: 0.02,
                },
                3 => Reference::Sweep {
                    amp_start: amp,
                    amp_end: amp.min(1f64.to_radians()),
                    f0: f_lo,
                    f1: f_hi,
                    duration,
                    cosine: k == 1,
                },
                _ => Reference::Multisine {
                    rms: amp / 2.0,
                    f_low: f_lo,
                    f_high: f_hi.max(f_lo),
                    // (one frequency range of zero width: one component, which has the RMS)
                    components: if f_hi > f_lo { 8 } else { 1 },
                    seed: rng.random::<u64>() >> 11,
                },
            }
        };
        let azimuth = axis(0, rng);
        let elevation = axis(1, rng);
        AxisReferences { azimuth, elevation }
    }
}
