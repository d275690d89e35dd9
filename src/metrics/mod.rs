//! Tracking metrics of the paper (Tables II–III, Figs. 17 and 23): mean absolute, peak and RMS
//! error; percent decrease with respect to PID; the frequency response along a chirp, its
//! bandwidth (the lowest frequency where the response amplitude is below 70.7% of the
//! reference, Fig. 17) and phase lag; control effort and the fraction of time saturated; the
//! candidate definitions of the paper's undefined "peak error" ([`peak`], docs/PROTOCOL.md).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::reference::Reference;

pub mod peak;

pub use peak::PeakMetric;

/// Error statistics of one axis (units of the errors).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    /// Mean of |e|.
    pub mean_abs: f64,
    /// Max of |e|.
    pub peak: f64,
    /// sqrt(mean(e^2)).
    pub rms: f64,
}

/// Statistics of the error series `e`.
pub fn tracking(e: &[f64]) -> Tracking {
    if e.is_empty() {
        return Tracking::default();
    }
    let n = e.len() as f64;
    let peak = e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let t = Tracking {
        mean_abs: e.iter().map(|v| v.abs()).sum::<f64>() / n,
        peak,
        rms: (e.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
    };
    if (t.mean_abs.is_finite() && t.rms.is_finite()) || !peak.is_finite() || peak == 0.0 {
        return t;
    }
    // the sums overflowed (errors near f64::MAX): the same statistics of e / peak, scaled back
    let mean_abs = e.iter().map(|v| v.abs() / peak).sum::<f64>() / n * peak;
    let rms = (e.iter().map(|v| (v / peak).powi(2)).sum::<f64>() / n).sqrt() * peak;
    Tracking { mean_abs, peak, rms }
}

/// Percent decrease of `value` with respect to `base` (positive = better than the base, as in
/// Tables II–III): `100 (base - value) / base`.
pub fn percent_decrease(base: f64, value: f64) -> f64 {
    100.0 * (base - value) / base
}

/// RMS of a series.
pub fn rms(u: &[f64]) -> f64 {
    if u.is_empty() {
        0.0
    } else {
        (u.iter().map(|v| v * v).sum::<f64>() / u.len() as f64).sqrt()
    }
}

/// Fraction of `true` entries.
pub fn fraction(flags: &[bool]) -> f64 {
    if flags.is_empty() {
        0.0
    } else {
        flags.iter().filter(|f| **f).count() as f64 / flags.len() as f64
    }
}

/// One point of a measured frequency response.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResponsePoint {
    /// Frequency, Hz (the reference's instantaneous frequency at the window's centre).
    pub freq_hz: f64,
    /// Response amplitude / reference amplitude.
    pub gain: f64,
    /// Phase lag of the response behind the reference, degrees (positive = lagging).
    pub lag_deg: f64,
}

/// Least-squares fit of `y ~ a sin(phi) + b cos(phi) + c` over the samples; returns `(a, b)`.
/// Responses beyond 1e100 are scaled by their largest magnitude first, so that the normal
/// equations do not overflow (ordinary ones are fitted unscaled, bit for bit as always).
fn fit(phi: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let peak = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let scale = if peak > 1e100 { peak } else { 1.0 };
    let mut ata = Matrix3::<f64>::zeros();
    let mut aty = Vector3::<f64>::zeros();
    for (p, v) in phi.iter().zip(y) {
        let row = Vector3::new(crate::math::sin(*p), crate::math::cos(*p), 1.0);
        ata += row * row.transpose();
        aty += row * (*v / scale);
    }
    let x = ata.lu().solve(&aty)?;
    Some((x[0] * scale, x[1] * scale))
}

/// The frequency response of `y` (sampled at times `t`) to a reference with a carrier phase
/// (sinusoids, chirps, sweeps), estimated over consecutive windows of `cycles` reference cycles.
pub fn frequency_response(t: &[f64], y: &[f64], reference: &Reference, cycles: f64) -> Vec<ResponsePoint> {
    let n = t.len().min(y.len());
    let mut out = Vec::new();
    if n < 4 || reference.phase(t[0]).is_none() {
        return out;
    }
    let phase: Vec<f64> = t[..n].iter().map(|ti| reference.phase(*ti).unwrap_or(0.0)).collect();
    let span = std::f64::consts::TAU * cycles;
    let mut start = 0;
    while start < n {
        let p0 = phase[start];
        let mut end = start;
        while end < n && phase[end] - p0 < span {
            end += 1;
        }
        if end >= n || end - start < 8 {
            break;
        }
        if let Some((a, b)) = fit(&phase[start..end], &y[start..end]) {
            let mid = 0.5 * (t[start] + t[end - 1]);
            let amp = reference.amplitude(mid).unwrap_or(1.0);
            if let (Some(f), true) = (reference.frequency(mid), amp > 0.0) {
                // y = G sin(phi - lag) = G cos(lag) sin(phi) - G sin(lag) cos(phi)
                out.push(ResponsePoint {
                    freq_hz: f,
                    gain: if a.abs().max(b.abs()) > 1e100 {
                        a.hypot(b)
                    } else {
                        (a * a + b * b).sqrt()
                    } / amp,
                    lag_deg: (-b).atan2(a).to_degrees(),
                });
            }
        }
        start = end;
    }
    out
}

/// The bandwidth, Hz: the lowest frequency at which the gain is below `1/sqrt(2)` (-3 dB, the
/// 70.7% of Fig. 17). The points are taken in order of frequency (points with a non-finite
/// frequency or gain are skipped): if the lowest one is already below the level, its frequency;
/// otherwise the first downward crossing, linearly interpolated between the last point at or
/// above the level and the first one below it. `None` if no point is below the level (the
/// bandwidth is not reached within the measured band).
pub fn bandwidth(points: &[ResponsePoint]) -> Option<f64> {
    let level = std::f64::consts::FRAC_1_SQRT_2;
    let mut pts: Vec<&ResponsePoint> = points
        .iter()
        .filter(|p| p.freq_hz.is_finite() && p.gain.is_finite())
        .collect();
    pts.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
    let first_below = pts.iter().position(|p| p.gain < level)?;
    let b = pts[first_below];
    if first_below == 0 {
        return Some(b.freq_hz);
    }
    let a = pts[first_below - 1];
    let s = (a.gain - level) / (a.gain - b.gain);
    Some(a.freq_hz + s * (b.freq_hz - a.freq_hz))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chirp_response<F: FnMut(f64, f64) -> f64>(mut step: F) -> (Vec<f64>, Vec<f64>, Reference) {
        let r = Reference::Chirp {
            amplitude: 1.0,
            f0: 0.0,
            f1: 20.0,
            duration: 20.0,
            cosine: false,
        };
        let dt = 1e-4;
        let n = (20.0 / dt) as usize;
        let (mut t, mut y) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for k in 0..n {
            let tk = k as f64 * dt;
            t.push(tk);
            y.push(step(r.eval(tk).pos, dt));
        }
        (t, y, r)
    }

    /// A first-order lag 1/(tau s + 1) has its -3 dB point at 1/(2 pi tau).
    #[test]
    fn bandwidth_of_first_order_system() {
        let fc = 5.0;
        let tau = 1.0 / (std::f64::consts::TAU * fc);
        let mut x = 0.0;
        let (t, y, r) = chirp_response(|u, dt| {
            // exact discretization of x' = (u - x) / tau with u held over dt
            x = u + (x - u) * (-dt / tau).exp();
            x
        });
        let bw = bandwidth(&frequency_response(&t, &y, &r, 2.0)).unwrap();
        assert!((bw - fc).abs() < 0.03 * fc, "bandwidth {bw} vs {fc}");
    }

    /// A second-order system w^2 / (s^2 + 2 zeta w s + w^2) has its -3 dB point at
    /// w sqrt(1 - 2 zeta^2 + sqrt(4 zeta^4 - 4 zeta^2 + 2)).
    #[test]
    fn bandwidth_of_second_order_system() {
        let (fn_, zeta): (f64, f64) = (6.0, 0.4);
        let w = std::f64::consts::TAU * fn_;
        let expected = fn_ * (1.0 - 2.0 * zeta * zeta + (4.0 * zeta.powi(4) - 4.0 * zeta * zeta + 2.0).sqrt()).sqrt();
        let (mut p, mut v) = (0.0, 0.0);
        let (t, y, r) = chirp_response(|u, dt| {
            // semi-implicit Euler at 1e-4 s (w dt = 0.004)
            v += dt * (w * w * (u - p) - 2.0 * zeta * w * v);
            p += dt * v;
            p
        });
        let pts = frequency_response(&t, &y, &r, 2.0);
        let bw = bandwidth(&pts).unwrap();
        assert!((bw - expected).abs() < 0.03 * expected, "bandwidth {bw} vs {expected}");
        // the phase lag at the natural frequency is 90 degrees
        let near = pts
            .iter()
            .min_by(|a, b| (a.freq_hz - fn_).abs().total_cmp(&(b.freq_hz - fn_).abs()))
            .unwrap();
        assert!((near.lag_deg - 90.0).abs() < 8.0, "{near:?}");
    }

    fn points(gains: &[f64]) -> Vec<ResponsePoint> {
        gains
            .iter()
            .enumerate()
            .map(|(k, g)| ResponsePoint {
                freq_hz: 1.0 + k as f64,
                gain: *g,
                lag_deg: 0.0,
            })
            .collect()
    }

    /// The bug: a gain that starts below 0.707, rises above it and falls again reported the
    /// late (second) crossing; the bandwidth is the lowest frequency below the level.
    #[test]
    fn bandwidth_of_a_gain_starting_below_the_level_is_not_the_late_crossing() {
        let pts = points(&[0.5, 0.9, 1.0, 0.6]);
        assert_eq!(bandwidth(&pts), Some(1.0));
        // in frequency order whatever the order of the points (a downward chirp)
        let mut rev = pts.clone();
        rev.reverse();
        assert_eq!(bandwidth(&rev), Some(1.0));
    }

    /// Above the level first: the first downward crossing, interpolated, not a later one.
    #[test]
    fn bandwidth_is_the_first_downward_crossing() {
        let level = std::f64::consts::FRAC_1_SQRT_2;
        let bw = bandwidth(&points(&[1.0, 0.5, 0.9, 0.3])).unwrap();
        let expected = 1.0 + (1.0 - level) / (1.0 - 0.5);
        assert!((bw - expected).abs() < 1e-12, "{bw} vs {expected}");
        // exactly at the level is not below it
        assert_eq!(bandwidth(&points(&[1.0, level, 0.0])), Some(2.0));
        // never below: not reached
        assert_eq!(bandwidth(&points(&[1.0, 0.8, 0.75])), None);
        assert_eq!(bandwidth(&[]), None);
        // non-finite gains are skipped
        assert_eq!(
            bandwidth(&points(&[f64::NAN, 1.0, 0.5])),
            Some(2.0 + (1.0 - level) / 0.5)
        );
    }

    #[test]
    fn tracking_and_percent() {
        let m = tracking(&[1.0, -3.0, 2.0]);
        assert_eq!(m.mean_abs, 2.0);
        assert_eq!(m.peak, 3.0);
        assert!((m.rms - (14.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(percent_decrease(2.0, 1.0), 50.0);
        assert_eq!(percent_decrease(2.0, 4.0), -100.0);
        let big = tracking(&[1e308, -1e308]);
        assert_eq!((big.mean_abs, big.peak, big.rms), (1e308, 1e308, 1e308));
    }
}
