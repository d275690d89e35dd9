//! Motion of the base (host vehicle / Stewart platform): body rates `[p, q, r]` and the
//! translational acceleration of the base CoG as seeded, analytic profiles (sums of sines,
//! band-limited random motion, smoothed steps), with the attitude integrated from the rates by the
//! 3-2-1 kinematic equations so that attitude and rates always agree.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};
use crate::math::{cos, sin, sin_cos, Vec3};
use crate::model::BaseMotion;

/// One sinusoid per axis at a common frequency: `amplitude sin(2 pi f t + phase)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sine3 {
    /// Amplitude per axis (units of the signal).
    pub amplitude: [f64; 3],
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// Phase per axis, rad.
    #[serde(default)]
    pub phase: [f64; 3],
}

/// A three-axis signal of time, with an analytic derivative.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Signal3 {
    /// Always zero.
    #[default]
    Zero,
    /// A constant.
    Constant {
        /// The value per axis.
        value: [f64; 3],
    },
    /// A sum of sinusoids.
    Sines {
        /// The components.
        components: Vec<Sine3>,
    },
    /// Band-limited random motion: `components` sinusoids evenly spaced over `[f_low, f_high]` Hz
    /// with equal amplitudes and random phases drawn from `seed`, scaled to the RMS `rms` per axis.
    BandLimited {
        /// RMS value per axis.
        rms: [f64; 3],
        /// Lowest frequency, Hz.
        f_low: f64,
        /// Highest frequency, Hz.
        f_high: f64,
        /// Number of sinusoids.
        components: usize,
        /// Seed of the phases.
        seed: u64,
    },
    /// Piecewise-constant levels `values[i]` from `times[i]` on (zero before the first), each
    /// reached by a raised-cosine ramp of `ramp` s (so the derivative stays finite).
    Steps {
        /// Switching times, s (increasing).
        times: Vec<f64>,
        /// The level after each switch.
        values: Vec<[f64; 3]>,
        /// Ramp duration, s.
        ramp: f64,
    },
}

/// A [`Signal3`] prepared for evaluation.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CompiledSignal {
    sines: Vec<Sine3>,
    constant: Vec3,
    steps: Vec<(f64, Vec3)>, // (time, increment)
    ramp: f64,
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Signal3 {
    /// Validate and prepare; `field` names the signal in errors.
    pub fn compile(&self, field: &str) -> Result<CompiledSignal> {
        let mut c = CompiledSignal::default();
        match self {
            Self::Zero => {}
            Self::Constant { value } => {
                if !finite3(value) {
                    return Err(GimbalError::config(format!("{field}.value"), "must be finite"));
                }
                c.constant = Vec3::from(*value);
            }
            Self::Sines { components } => {
                for (i, s) in components.iter().enumerate() {
                    if !(finite3(&s.amplitude) && finite3(&s.phase) && s.freq_hz.is_finite() && s.freq_hz >= 0.0) {
                        return Err(GimbalError::config(
                            format!("{field}.components[{i}]"),
                            "amplitude, phase and freq_hz >= 0 must be finite",
                        ));
                    }
                }
                c.sines = components.clone();
            }
            Self::BandLimited {
                rms,
                f_low,
                f_high,
                components,
                seed,
            } => {
                if !(finite3(rms) && rms.iter().all(|r| *r >= 0.0)) {
                    return Err(GimbalError::config(format!("{field}.rms"), "must be finite and >= 0"));
                }
                if !(f_low.is_finite() && f_high.is_finite() && *f_low > 0.0 && f_high >= f_low) {
                    return Err(GimbalError::config(
                        format!("{field}.f_low"),
                        format!("need 0 < f_low <= f_high, got {f_low}, {f_high}"),
                    ));
                }
                if *components == 0 || *components > 10_000 {
                    return Err(GimbalError::config(
                        format!("{field}.components"),
                        "must be in 1..=10000",
                    ));
                }
                let mut rng = ChaCha8Rng::seed_from_u64(*seed);
                let n = *components;
                // equal amplitudes a with n a^2 / 2 = rms^2
                let a = rms.map(|r| r * (2.0 / n as f64).sqrt());
                for k in 0..n {
                    let f = if n == 1 {
                        *f_low
                    } else {
                        f_low + (f_high - f_low) * k as f64 / (n - 1) as f64
                    };
                    let phase = [0, 1, 2].map(|_| rng.random::<f64>() * std::f64::consts::TAU);
                    c.sines.push(Sine3 {
                        amplitude: a,
                        freq_hz: f,
                        phase,
                    });
                }
            }
            Self::Steps { times, values, ramp } => {
                if times.len() != values.len() {
                    return Err(GimbalError::config(
                        format!("{field}.values"),
                        format!("{} values for {} times", values.len(), times.len()),
                    ));
                }
                if !(ramp.is_finite() && *ramp > 0.0) {
                    return Err(GimbalError::config(format!("{field}.ramp"), "must be finite and > 0 s"));
                }
                let mut prev = Vec3::zeros();
                let mut last_t = f64::NEG_INFINITY;
                for (i, (t, v)) in times.iter().zip(values).enumerate() {
                    if !(t.is_finite() && *t >= last_t && finite3(v)) {
                        return Err(GimbalError::config(
                            format!("{field}.times[{i}]"),
                            "times must be finite and increasing, values finite",
                        ));
                    }
                    last_t = *t;
                    let v = Vec3::from(*v);
                    c.steps.push((*t, v - prev));
                    prev = v;
                }
                c.ramp = *ramp;
            }
        }
        Ok(c)
    }
}

impl CompiledSignal {
    /// The value at `t` (s).
    pub fn value(&self, t: f64) -> Vec3 {
        let mut v = self.constant;
        for s in &self.sines {
            let w = std::f64::consts::TAU * s.freq_hz;
            for k in 0..3 {
                v[k] += s.amplitude[k] * sin(w * t + s.phase[k]);
            }
        }
        for (t0, dv) in &self.steps {
            let u = ((t - t0) / self.ramp).clamp(0.0, 1.0);
            v += dv * (0.5 - 0.5 * cos(std::f64::consts::PI * u));
        }
        v
    }

    /// The time derivative at `t` (per s).
    pub fn derivative(&self, t: f64) -> Vec3 {
        let mut v = Vec3::zeros();
        for s in &self.sines {
            let w = std::f64::consts::TAU * s.freq_hz;
            for k in 0..3 {
                v[k] += s.amplitude[k] * w * cos(w * t + s.phase[k]);
            }
        }
        for (t0, dv) in &self.steps {
            let u = (t - t0) / self.ramp;
            if (0.0..1.0).contains(&u) {
                v += dv * (0.5 * std::f64::consts::PI * sin(std::f64::consts::PI * u) / self.ramp);
            }
        }
        v
    }
}

/// The base motion of a plant: initial attitude, body-rate profile and CoG acceleration profile.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaseMotionConfig {
    /// Attitude at t = 0, 3-2-1 `[yaw, pitch, roll]`, rad.
    pub euler321: [f64; 3],
    /// Body rates `[p, q, r]`, rad/s.
    pub rate: Signal3,
    /// Translational acceleration of the base CoG, base axes, m/s^2.
    pub acc: Signal3,
}

/// A [`BaseMotionConfig`] prepared for evaluation (a [`RateProfile`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BaseProfile {
    /// Initial attitude, rad.
    pub euler321: Vec3,
    rate: CompiledSignal,
    acc: CompiledSignal,
}

impl BaseMotionConfig {
    /// A static, level base.
    pub fn fixed() -> Self {
        Self::default()
    }

    /// Validate and prepare.
    pub fn compile(&self) -> Result<BaseProfile> {
        if !finite3(&self.euler321) || cos(self.euler321[1]).abs() < 1e-6 {
            return Err(GimbalError::config(
                "base_motion.euler321",
                "must be finite with pitch away from ±90°",
            ));
        }
        Ok(BaseProfile {
            euler321: Vec3::from(self.euler321),
            rate: self.rate.compile("base_motion.rate")?,
            acc: self.acc.compile("base_motion.acc")?,
        })
    }

    /// True for a base that never moves.
    pub fn is_static(&self) -> bool {
        matches!(self.rate, Signal3::Zero) && matches!(self.acc, Signal3::Zero)
    }
}

impl CompiledSignal {
    /// True for the zero signal.
    pub fn is_zero(&self) -> bool {
        self.sines.is_empty() && self.steps.is_empty() && self.constant == Vec3::zeros()
    }
}

impl RateProfile for BaseProfile {
    fn is_static(&self) -> bool {
        self.rate.is_zero() && self.acc.is_zero()
    }
    fn omega(&self, t: f64) -> Vec3 {
        self.rate.value(t)
    }
    fn alpha(&self, t: f64) -> Vec3 {
        self.rate.derivative(t)
    }
    fn acc(&self, t: f64) -> Vec3 {
        self.acc.value(t)
    }
}

/// Rates of the 3-2-1 Euler angles `[yaw, pitch, roll]` for body rates `[p, q, r]`, rad/s.
/// Singular at pitch = ±90° (gimbal lock of the base's Euler angles).
pub fn euler321_rates(euler321: &Vec3, omega: &Vec3) -> Result<Vec3> {
    let (pitch, roll) = (euler321.y, euler321.z);
    let (sr, cr) = sin_cos(roll);
    let cp = cos(pitch);
    if cp.abs() < 1e-9 {
        return Err(GimbalError::Singular {
            what: "base Euler angles at pitch = ±90°".into(),
        });
    }
    let (p, q, r) = (omega.x, omega.y, omega.z);
    let yaw_dot = (q * sr + r * cr) / cp;
    let pitch_dot = q * cr - r * sr;
    let roll_dot = p + (q * sr + r * cr) * pitch.tan();
    Ok(Vec3::new(yaw_dot, pitch_dot, roll_dot))
}

/// A base-motion profile: body rates, their derivative, and the CoG acceleration as functions
/// of time (all in base axes).
pub trait RateProfile {
    /// Body angular velocity `[p, q, r]` at `t`, rad/s.
    fn omega(&self, t: f64) -> Vec3;
    /// Body angular acceleration at `t`, rad/s^2 (the derivative of [`RateProfile::omega`]).
    fn alpha(&self, t: f64) -> Vec3;
    /// Translational acceleration of the base CoG at `t`, base axes, m/s^2.
    fn acc(&self, t: f64) -> Vec3;
    /// True when the base never rotates or accelerates (lets the attitude integration be
    /// skipped).
    fn is_static(&self) -> bool {
        false
    }
}

/// Constant angular and translational acceleration from initial rates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ConstantAcceleration {
    /// Body rates at t = 0, rad/s.
    pub omega0: Vec3,
    /// Constant body angular acceleration, rad/s^2.
    pub alpha: Vec3,
    /// Constant CoG acceleration, base axes, m/s^2.
    pub acc: Vec3,
}

impl RateProfile for ConstantAcceleration {
    fn omega(&self, t: f64) -> Vec3 {
        self.omega0 + self.alpha * t
    }
    fn alpha(&self, _t: f64) -> Vec3 {
        self.alpha
    }
    fn acc(&self, _t: f64) -> Vec3 {
        self.acc
    }
}

/// The base at time `t` with attitude `euler321`.
pub fn base_at<P: RateProfile>(profile: &P, euler321: Vec3, t: f64) -> BaseMotion {
    BaseMotion {
        euler321,
        omega: profile.omega(t),
        alpha: profile.alpha(t),
        acc: profile.acc(t),
    }
}

/// Advance the attitude from `t` to `t + h` (RK4 on the 3-2-1 kinematic equations).
pub fn advance_attitude<P: RateProfile>(profile: &P, euler321: Vec3, t: f64, h: f64) -> Result<Vec3> {
    let f = |e: Vec3, s: f64| euler321_rates(&e, &profile.omega(s));
    let k1 = f(euler321, t)?;
    let k2 = f(euler321 + k1 * (0.5 * h), t + 0.5 * h)?;
    let k3 = f(euler321 + k2 * (0.5 * h), t + 0.5 * h)?;
    let k4 = f(euler321 + k3 * h, t + h)?;
    Ok(euler321 + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0))
}

/// The base at the three RK4 stage times `t, t + h/2, t + h` of a step (the last one carries the
/// attitude at the end of the step).
#[inline]
pub fn stage_bases<P: RateProfile>(profile: &P, euler321: Vec3, t: f64, h: f64) -> Result<[BaseMotion; 3]> {
    if profile.is_static() {
        let b = BaseMotion {
            euler321,
            ..BaseMotion::STATIC
        };
        return Ok([b; 3]);
    }
    let mid = advance_attitude(profile, euler321, t, 0.5 * h)?;
    let end = advance_attitude(profile, mid, t + 0.5 * h, 0.5 * h)?;
    Ok([
        base_at(profile, euler321, t),
        base_at(profile, mid, t + 0.5 * h),
        base_at(profile, end, t + h),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::c_base_from_inertial;

    #[test]
    fn signals_have_consistent_derivatives_and_rms() {
        let sigs = [
            Signal3::Sines {
                components: vec![Sine3 {
                    amplitude: [0.1, 0.2, 0.0],
                    freq_hz: 1.5,
                    phase: [0.0, 1.0, 0.0],
                }],
            },
            Signal3::BandLimited {
                rms: [0.3, 0.1, 0.2],
                f_low: 0.5,
                f_high: 3.0,
                components: 40,
                seed: 9,
            },
            Signal3::Steps {
                times: vec![0.2, 0.5],
                values: vec![[1.0, 0.0, -1.0], [0.5, 0.5, 0.0]],
                ramp: 0.05,
            },
        ];
        for s in &sigs {
            let c = s.compile("x").unwrap();
            for k in 1..200 {
                let t = k as f64 * 0.0047;
                let h = 1e-6;
                let fd = (c.value(t + h) - c.value(t - h)) / (2.0 * h);
                assert!((fd - c.derivative(t)).norm() < 1e-5 * (1.0 + fd.norm()), "{s:?} at {t}");
            }
        }
        // band-limited: RMS over a long window, and the seed decides the realization
        let c = sigs[1].compile("x").unwrap();
        let n = 200_000;
        let mut acc = Vec3::zeros();
        for k in 0..n {
            let v = c.value(k as f64 * 1e-3);
            acc += v.component_mul(&v);
        }
        let rms = (acc / n as f64).map(f64::sqrt);
        assert!((rms - Vec3::new(0.3, 0.1, 0.2)).norm() < 0.01, "{rms}");
        let other = Signal3::BandLimited {
            rms: [0.3, 0.1, 0.2],
            f_low: 0.5,
            f_high: 3.0,
            components: 40,
            seed: 10,
        }
        .compile("x")
        .unwrap();
        assert!((other.value(0.3) - c.value(0.3)).norm() > 1e-3);
        // steps reach their levels
        let st = sigs[2].compile("x").unwrap();
        assert!((st.value(0.4) - Vec3::new(1.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((st.value(1.0) - Vec3::new(0.5, 0.5, 0.0)).norm() < 1e-12);
        assert_eq!(st.value(0.1), Vec3::zeros());
    }

    #[test]
    fn euler_rates_reproduce_body_rates() {
        // Differentiate C_bo numerically: dC/dt = -tilde(omega) C.
        let e = Vec3::new(0.3, -0.4, 0.2);
        let w = Vec3::new(0.5, -1.0, 0.7);
        let ed = euler321_rates(&e, &w).unwrap();
        let h = 1e-6;
        let dc = (c_base_from_inertial(&(e + ed * h)) - c_base_from_inertial(&(e - ed * h))) / (2.0 * h);
        let expected = -crate::math::tilde(&w) * c_base_from_inertial(&e);
        assert!((dc - expected).norm() < 1e-8, "{}", (dc - expected).norm());
    }
}
