//! Sensors of the real plant (Sec. II, III-B, IV-C): absolute encoders at both joints with a
//! configurable resolution, a MEMS gyro on the pitch gimbal measuring its inertial angular
//! velocity `w_m/o^(m)` (A5) with white noise, a constant bias and the 100 Hz low-pass of
//! Sec. IV-C, the joint rates recovered from the gyro, and the joint accelerations by a backward
//! difference over `accel_window` samples (the paper uses 10 and 100).

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};
use crate::math::{rot2_of, rot3, SinCos, Vec3, U2};

/// The largest gyro noise density and bias a plant may have, rad/s.
pub const MAX_GYRO_RATE: f64 = 100.0;

/// Sensor parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Encoder resolution `[yaw, pitch]`, rad per count (0 = exact angles). Default: 16-bit
    /// absolute encoders, `2 pi / 2^16`.
    pub encoder_resolution: [f64; 2],
    /// White noise of each gyro axis, standard deviation per sample, rad/s.
    pub gyro_noise: f64,
    /// Constant gyro bias per axis (pitch-gimbal axes), rad/s.
    pub gyro_bias: [f64; 3],
    /// Cutoff of the gyro's second-order Butterworth low-pass, Hz (0 = no filter). Sec. IV-C: 100.
    pub gyro_cutoff_hz: f64,
    /// Samples of the backward difference that gives the acceleration (Sec. III-B: 10).
    pub accel_window: usize,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            encoder_resolution: [std::f64::consts::TAU / 65536.0; 2],
            gyro_noise: 0.0,
            gyro_bias: [0.0; 3],
            gyro_cutoff_hz: 100.0,
            accel_window: 10,
        }
    }
}

impl SensorConfig {
    /// Ideal sensors: exact angles, no gyro noise, bias or filter, one-sample differences.
    pub fn ideal() -> Self {
        Self {
            encoder_resolution: [0.0; 2],
            gyro_noise: 0.0,
            gyro_bias: [0.0; 3],
            gyro_cutoff_hz: 0.0,
            accel_window: 1,
        }
    }

    /// Validate against the sample period `dt` (s).
    pub fn validate(&self, dt: f64) -> Result<()> {
        for (i, r) in self.encoder_resolution.iter().enumerate() {
            // 0 (no quantization), or a step between 1e-12 rad and one turn
            if !(r.is_finite() && (*r == 0.0 || (1e-12..=std::f64::consts::TAU).contains(r))) {
                return Err(GimbalError::config(
                    format!("sensors.encoder_resolution[{i}]"),
                    "must be 0 (ideal) or in [1e-12, 2 pi] rad",
                ));
            }
        }
        if !(self.gyro_noise.is_finite() && (0.0..=MAX_GYRO_RATE).contains(&self.gyro_noise)) {
            return Err(GimbalError::config("sensors.gyro_noise", "must be in [0, 100] rad/s"));
        }
        if !self.gyro_bias.iter().all(|b| b.is_finite() && b.abs() <= MAX_GYRO_RATE) {
            return Err(GimbalError::config(
                "sensors.gyro_bias",
                "must be finite and within 100 rad/s",
            ));
        }
        if !(self.gyro_cutoff_hz.is_finite() && self.gyro_cutoff_hz >= 0.0 && self.gyro_cutoff_hz < 0.5 / dt) {
            return Err(GimbalError::config(
                "sensors.gyro_cutoff_hz",
                format!(
                    "must be in [0, {}) Hz (below the Nyquist frequency), got {}",
                    0.5 / dt,
                    self.gyro_cutoff_hz
                ),
            ));
        }
        if self.accel_window == 0 || self.accel_window > 100_000 {
            return Err(GimbalError::config(
                "sensors.accel_window",
                "must be in 1..=100000 samples",
            ));
        }
        Ok(())
    }
}

/// A second-order Butterworth low-pass (bilinear transform with pre-warping, so the gain is
/// exactly -3 dB at the cutoff), one channel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Butterworth2 {
    pub(crate) b0: f64,
    pub(crate) b1: f64,
    pub(crate) b2: f64,
    pub(crate) a1: f64,
    pub(crate) a2: f64,
    pub(crate) x1: f64,
    pub(crate) x2: f64,
    pub(crate) y1: f64,
    pub(crate) y2: f64,
    pub(crate) pass: bool,
}

impl Butterworth2 {
    /// A filter with cutoff `fc` Hz at sample period `dt` s (`fc = 0`: pass-through).
    pub fn new(fc: f64, dt: f64) -> Self {
        if fc <= 0.0 {
            return Self {
                pass: true,
                ..Self::default()
            };
        }
        let k = (std::f64::consts::PI * fc * dt).tan();
        let s2 = std::f64::consts::SQRT_2;
        let norm = 1.0 / (1.0 + s2 * k + k * k);
        let b0 = k * k * norm;
        Self {
            b0,
            b1: 2.0 * b0,
            b2: b0,
            a1: 2.0 * (k * k - 1.0) * norm,
            a2: (1.0 - s2 * k + k * k) * norm,
            ..Self::default()
        }
    }

    /// Start in steady state at `x`.
    pub fn reset(&mut self, x: f64) {
        self.x1 = x;
        self.x2 = x;
        self.y1 = x;
        self.y2 = x;
    }

    /// Filter one sample.
    pub fn apply(&mut self, x: f64) -> f64 {
        if self.pass {
            return x;
        }
        let y = self.b0 * x + self.b1 * self.x1 + self.b2 * self.x2 - self.a1 * self.y1 - self.a2 * self.y2;
        self.x2 = self.x1;
        self.x1 = x;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }
}

/// Quantize an angle to an encoder count (`resolution` rad per count; 0 = exact).
pub fn quantize(angle: f64, resolution: f64) -> f64 {
    if resolution > 0.0 {
        (angle / resolution).round() * resolution
    } else {
        angle
    }
}

/// The pitch gimbal's inertial angular velocity `w_m/o^(m)` (A5), rad/s, pitch axes.
pub fn gyro_truth(psi: f64, psi_dot: f64, theta: f64, theta_dot: f64, base_omega: &Vec3) -> Vec3 {
    gyro_truth_with(psi, psi_dot, SinCos::of(theta), theta_dot, base_omega)
}

/// [`gyro_truth`] with the sine and cosine of `theta` given (`theta_sc`).
#[inline]
pub fn gyro_truth_with(psi: f64, psi_dot: f64, theta_sc: SinCos, theta_dot: f64, base_omega: &Vec3) -> Vec3 {
    let c_ma = rot2_of(-theta_sc);
    let base = if *base_omega == Vec3::zeros() {
        Vec3::zeros()
    } else {
        rot3(-psi) * base_omega
    };
    U2 * theta_dot + c_ma * (crate::math::U3 * psi_dot + base)
}

/// The joint rates `[psi_dot, theta_dot]` that explain a gyro reading `w_m` at angles
/// `(psi, theta)` with base rate `base_omega` (A5 solved in least squares for the two rates).
pub fn joint_rates_from_gyro(w_m: &Vec3, psi: f64, theta: f64, base_omega: &Vec3) -> [f64; 2] {
    joint_rates_from_gyro_with(w_m, psi, SinCos::of(theta), base_omega)
}

/// [`joint_rates_from_gyro`] with the sine and cosine of `theta` given (`theta_sc`).
#[inline]
pub fn joint_rates_from_gyro_with(w_m: &Vec3, psi: f64, theta_sc: SinCos, base_omega: &Vec3) -> [f64; 2] {
    let (s, c) = (theta_sc.sin, theta_sc.cos);
    let w = if *base_omega == Vec3::zeros() {
        *w_m
    } else {
        w_m - rot2_of(-theta_sc) * (rot3(-psi) * base_omega)
    };
    // w = theta_dot u2 + psi_dot R2(-theta) u3, with R2(-theta) u3 = [-sin, 0, cos]
    [-s * w.x + c * w.z, w.y]
}

/// What the sensors report at one sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Measurement {
    /// Encoder angles `[psi_a, theta_m]`, rad.
    pub angles: [f64; 2],
    /// Raw gyro reading (with bias and noise), pitch axes, rad/s.
    pub gyro_raw: Vec3,
    /// Low-pass filtered gyro, rad/s.
    pub gyro: Vec3,
    /// Joint rates from the filtered gyro `[psi_dot, theta_dot]`, rad/s.
    pub rates: [f64; 2],
    /// Joint accelerations by backward difference of `rates`, rad/s^2.
    pub acc: [f64; 2],
}

/// The internal state of the sensor chain: the gyro filters' and the backward difference's
/// (the configuration is not in it).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsState {
    /// Each gyro axis's low-pass: its last two inputs and outputs `[x1, x2, y1, y2]`, rad/s.
    pub filters: [[f64; 4]; 3],
    /// The ring of the last `accel_window + 1` joint rates `[psi_dot, theta_dot]`, rad/s.
    pub rates: Vec<[f64; 2]>,
    /// The ring's newest entry.
    pub head: usize,
    /// The entries of the ring filled since the reset (1 to `accel_window + 1`).
    pub filled: usize,
    /// The latest measurement.
    pub last: Measurement,
}

/// The sensor chain with its filter and difference states.
#[derive(Clone, Debug)]
pub struct Sensors {
    pub(crate) cfg: SensorConfig,
    pub(crate) dt: f64,
    pub(crate) filters: [Butterworth2; 3],
    pub(crate) history: Vec<[f64; 2]>, // ring buffer of the last accel_window + 1 rates
    pub(crate) head: usize,
    pub(crate) filled: usize,
    pub(crate) last: Measurement,
}

impl Sensors {
    /// The chain for `cfg` sampled every `dt` s.
    pub fn new(cfg: &SensorConfig, dt: f64) -> Result<Self> {
        cfg.validate(dt)?;
        let f = Butterworth2::new(cfg.gyro_cutoff_hz, dt);
        Ok(Self {
            cfg: cfg.clone(),
            dt,
            filters: [f; 3],
            history: vec![[0.0; 2]; cfg.accel_window + 1],
            head: 0,
            filled: 0,
            last: Measurement::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SensorConfig {
        &self.cfg
    }

    /// The latest measurement.
    pub fn last(&self) -> &Measurement {
        &self.last
    }

    /// True when a sample draws gyro noise.
    #[inline]
    pub fn is_noisy(&self) -> bool {
        self.cfg.gyro_noise > 0.0
    }

    /// The internal state.
    pub fn state(&self) -> SensorsState {
        SensorsState {
            filters: self.filters.map(|f| [f.x1, f.x2, f.y1, f.y2]),
            rates: self.history.clone(),
            head: self.head,
            filled: self.filled,
            last: self.last,
        }
    }

    /// Continue from `s`, taken by [`Sensors::state`] from a chain of the same configuration.
    /// A ring of another length, or indices outside it, are refused (naming the field) and
    /// leave the chain as it was.
    pub fn set_state(&mut self, s: &SensorsState) -> Result<()> {
        let n = self.history.len();
        if s.rates.len() != n {
            return Err(GimbalError::config(
                "state.sensors.rates",
                format!(
                    "holds {} rates; these sensors keep accel_window + 1 = {n}",
                    s.rates.len()
                ),
            ));
        }
        for (field, v, range) in [("head", s.head, 0..n), ("filled", s.filled, 1..n + 1)] {
            if !range.contains(&v) {
                return Err(GimbalError::config(
                    format!("state.sensors.{field}"),
                    format!("must be in {}..={}, got {v}", range.start, range.end - 1),
                ));
            }
        }
        for (f, [x1, x2, y1, y2]) in self.filters.iter_mut().zip(s.filters) {
            (f.x1, f.x2, f.y1, f.y2) = (x1, x2, y1, y2);
        }
        self.history.clone_from(&s.rates);
        self.head = s.head;
        self.filled = s.filled;
        self.last = s.last;
        Ok(())
    }

    /// Hint the caches to fetch the rate history, which a sample reads (crate::prefetch).
    #[inline(always)]
    pub(crate) fn prefetch_heap(&self) {
        crate::prefetch::prefetch(self.history.as_slice());
    }

    #[inline]
    fn raw(&self, x: &crate::State, theta_sc: SinCos, base_omega: &Vec3, rng: &mut ChaCha8Rng) -> (Vec3, [f64; 2]) {
        let mut g =
            gyro_truth_with(x.psi, x.psi_dot, theta_sc, x.theta_dot, base_omega) + Vec3::from(self.cfg.gyro_bias);
        if self.is_noisy() {
            for k in 0..3 {
                let n: f64 = rng.sample(StandardNormal);
                g[k] += self.cfg.gyro_noise * n;
            }
        }
        let angles = [
            quantize(x.psi, self.cfg.encoder_resolution[0]),
            quantize(x.theta, self.cfg.encoder_resolution[1]),
        ];
        (g, angles)
    }

    /// Start from the true state `x` (filters in steady state, zero acceleration).
    pub fn reset(&mut self, x: &crate::State, base_omega: &Vec3, rng: &mut ChaCha8Rng) {
        let m = self.restart(x, base_omega, rng);
        self.apply_restart(&m);
    }

    /// What [`Sensors::reset`] sets, without setting it: the first measurement (the filters start
    /// in steady state at its gyro reading, the rate history filled with its rates).
    pub(crate) fn restart(&self, x: &crate::State, base_omega: &Vec3, rng: &mut ChaCha8Rng) -> Measurement {
        let (g, angles) = self.raw(x, SinCos::of(x.theta), base_omega, rng);
        let rates = joint_rates_from_gyro(&g, angles[0], angles[1], base_omega);
        Measurement {
            angles,
            gyro_raw: g,
            gyro: g,
            rates,
            acc: [0.0; 2],
        }
    }

    /// Start from the measurement `m` of [`Sensors::restart`].
    pub(crate) fn apply_restart(&mut self, m: &Measurement) {
        for k in 0..3 {
            self.filters[k].reset(m.gyro_raw[k]);
        }
        self.history.iter_mut().for_each(|h| *h = m.rates);
        self.head = 0;
        self.filled = 1;
        self.last = *m;
    }

    /// Take one sample of the true state `x` with base rate `base_omega` (rad/s, base axes;
    /// taken as known from the host vehicle's own rate sensor).
    pub fn sample(&mut self, x: &crate::State, base_omega: &Vec3, rng: &mut ChaCha8Rng) -> Measurement {
        self.sample_with(x, SinCos::of(x.theta), base_omega, rng).0
    }

    /// [`Sensors::sample`] with the sine and cosine of the true `x.theta` given (`theta_sc`);
    /// also returns those of the measured (encoder) pitch angle, which the gyro's joint rates
    /// used.
    #[inline]
    pub fn sample_with(
        &mut self,
        x: &crate::State,
        theta_sc: SinCos,
        base_omega: &Vec3,
        rng: &mut ChaCha8Rng,
    ) -> (Measurement, SinCos) {
        let (g, angles) = self.raw(x, theta_sc, base_omega, rng);
        let gf = Vec3::new(
            self.filters[0].apply(g.x),
            self.filters[1].apply(g.y),
            self.filters[2].apply(g.z),
        );
        // (an exact encoder reads the true angle: its sine and cosine are known)
        let measured_sc = if angles[1].to_bits() == x.theta.to_bits() {
            theta_sc
        } else {
            SinCos::of(angles[1])
        };
        let rates = joint_rates_from_gyro_with(&gf, angles[0], measured_sc, base_omega);
        // (the ring's indices wrap by a compare, not `%`: an integer division per index)
        let n = self.history.len();
        self.head = if self.head + 1 == n { 0 } else { self.head + 1 };
        self.history[self.head] = rates;
        self.filled = (self.filled + 1).min(n);
        let span = self.filled - 1; // samples between the oldest kept rate and now
        let back = self.head + n - span; // in [head + 1, head + n]
        let old = self.history[if back >= n { back - n } else { back }];
        let acc = if span == 0 {
            [0.0; 2]
        } else {
            [0, 1].map(|k| (rates[k] - old[k]) / (span as f64 * self.dt))
        };
        self.last = Measurement {
            angles,
            gyro_raw: g,
            gyro: gf,
            rates,
            acc,
        };
        (self.last, measured_sc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_is_minus_3_db_at_cutoff() {
        let dt = 1e-3;
        for fc in [20.0, 100.0, 300.0] {
            let mut f = Butterworth2::new(fc, dt);
            let w = std::f64::consts::TAU * fc;
            let mut peak: f64 = 0.0;
            for k in 0..20_000 {
                let y = f.apply((w * k as f64 * dt).sin());
                if k > 10_000 {
                    peak = peak.max(y.abs());
                }
            }
            assert!(
                (peak - std::f64::consts::FRAC_1_SQRT_2).abs() < 2e-3,
                "fc {fc}: gain {peak}"
            );
            // unity at DC
            let mut f = Butterworth2::new(fc, dt);
            let mut y = 0.0;
            for _ in 0..5000 {
                y = f.apply(1.0);
            }
            assert!((y - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn gyro_rates_round_trip() {
        let base = Vec3::new(0.3, -0.2, 0.5);
        let w = gyro_truth(0.4, 1.3, -0.2, -0.7, &base);
        let r = joint_rates_from_gyro(&w, 0.4, -0.2, &base);
        assert!((r[0] - 1.3).abs() < 1e-14 && (r[1] + 0.7).abs() < 1e-14);
    }

    #[test]
    fn quantization() {
        let res = std::f64::consts::TAU / 65536.0;
        let q = quantize(0.123456, res);
        assert!((q - 0.123456).abs() <= 0.5 * res);
        assert!(((q / res) - (q / res).round()).abs() < 1e-9);
        assert_eq!(quantize(0.3, 0.0), 0.3);
    }
}
