//! The candidate definitions of the "peak error" of Tables II–III, which the paper does not
//! define (docs/PROTOCOL.md, "The peak metric"). The reproduction protocol picks one of them with
//! the Inverse Model's Table II figure before any prediction runs; every candidate is reported.
//!
//! Each is measured on one axis of a run against a sinusoidal reference of amplitude `A` (rad)
//! and frequency `f` (Hz); `from` (s) is where the steady state is taken to begin.

use serde::{Deserialize, Serialize};

/// A definition of the peak error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PeakMetric {
    /// `max |r - y|` over the whole run.
    MaxAbsError,
    /// `max |r - y|` over `t >= from`.
    SteadyMaxAbsError,
    /// `|A - max |y||` over `t >= from`: how far the reached amplitude misses the reference's
    /// (Fig. 16's reading, "reaches 4.75°").
    AmplitudeShortfall,
    /// `|A - A_fit|`, `A_fit` the amplitude of a least-squares sine with offset at `f` over
    /// `t >= from`.
    FundamentalShortfall,
}

impl PeakMetric {
    /// Every candidate, in the protocol's order.
    pub const ALL: [PeakMetric; 4] = [
        Self::MaxAbsError,
        Self::SteadyMaxAbsError,
        Self::AmplitudeShortfall,
        Self::FundamentalShortfall,
    ];

    /// The protocol's id (`max_abs_error`, ...).
    pub fn id(self) -> &'static str {
        match self {
            Self::MaxAbsError => "max_abs_error",
            Self::SteadyMaxAbsError => "steady_max_abs_error",
            Self::AmplitudeShortfall => "amplitude_shortfall",
            Self::FundamentalShortfall => "fundamental_shortfall",
        }
    }

    /// The candidate of id `s`.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.id() == s)
    }

    /// The peak error (units of `r` and `y`) of the response `y` to the reference `r`, both
    /// sampled at the times `t` (s), for a sinusoid of `amplitude` at `freq_hz`; `None` when
    /// no sample lies at `t >= from` (or, for the fit, fewer than 4).
    pub fn value(self, t: &[f64], r: &[f64], y: &[f64], amplitude: f64, freq_hz: f64, from: f64) -> Option<f64> {
        let n = t.len().min(r.len()).min(y.len());
        let steady = || (0..n).filter(move |&k| t[k] >= from);
        match self {
            Self::MaxAbsError => (n > 0).then(|| (0..n).fold(0.0f64, |m, k| m.max((r[k] - y[k]).abs()))),
            Self::SteadyMaxAbsError => steady().map(|k| (r[k] - y[k]).abs()).reduce(f64::max),
            Self::AmplitudeShortfall => steady()
                .map(|k| y[k].abs())
                .reduce(f64::max)
                .map(|reached| (amplitude - reached).abs()),
            Self::FundamentalShortfall => {
                let idx: Vec<usize> = steady().collect();
                if idx.len() < 4 {
                    return None;
                }
                let w = std::f64::consts::TAU * freq_hz;
                let phi: Vec<f64> = idx.iter().map(|&k| w * t[k]).collect();
                let ys: Vec<f64> = idx.iter().map(|&k| y[k]).collect();
                let (a, b) = super::fit(&phi, &ys)?;
                Some((amplitude - a.hypot(b)).abs())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A response `g A sin(w t - lag) + c` to `A sin(w t)`: every candidate against its closed
    /// form.
    #[test]
    fn candidates_of_a_lagging_sine() {
        let (a, f, g, lag, c) = (5.0f64, 1.0f64, 0.9f64, 0.3f64, 0.05f64);
        let w = std::f64::consts::TAU * f;
        let t: Vec<f64> = (1..=3000).map(|k| k as f64 * 1e-3).collect();
        let r: Vec<f64> = t.iter().map(|t| a * (w * t).sin()).collect();
        let y: Vec<f64> = t.iter().map(|t| g * a * (w * t - lag).sin() + c).collect();
        let v = |m: PeakMetric| m.value(&t, &r, &y, a, f, 1.0).unwrap();
        // r - y = A (sin wt - g sin(wt - lag)) - c: a sinusoid of amplitude A |1 - g e^{-i lag}|
        let e_amp = a * ((1.0 - g * lag.cos()).powi(2) + (g * lag.sin()).powi(2)).sqrt();
        assert!(
            (v(PeakMetric::SteadyMaxAbsError) - (e_amp + c)).abs() < 2e-3,
            "steady max"
        );
        assert!(v(PeakMetric::MaxAbsError) >= v(PeakMetric::SteadyMaxAbsError));
        assert!(
            (v(PeakMetric::AmplitudeShortfall) - (a - (g * a + c))).abs() < 1e-4,
            "reached"
        );
        assert!(
            (v(PeakMetric::FundamentalShortfall) - (1.0 - g) * a).abs() < 1e-9,
            "fit"
        );
    }

    #[test]
    fn ids_round_trip_and_an_empty_window_is_none() {
        for m in PeakMetric::ALL {
            assert_eq!(PeakMetric::parse(m.id()), Some(m));
            assert_eq!(serde_json::to_value(m).unwrap(), serde_json::json!(m.id()));
        }
        assert_eq!(PeakMetric::parse("peak"), None);
        let t = [0.1, 0.2];
        assert_eq!(
            PeakMetric::SteadyMaxAbsError.value(&t, &[0.0; 2], &[1.0; 2], 1.0, 1.0, 1.0),
            None
        );
        assert_eq!(
            PeakMetric::MaxAbsError.value(&t, &[0.0; 2], &[1.0; 2], 1.0, 1.0, 1.0),
            Some(1.0)
        );
    }
}
