//! Motion of the base (host vehicle / Stewart platform). The base attitude is integrated from
//! its body rates with the 3-2-1 kinematic equations, so attitude and rates always agree.

use crate::error::{GimbalError, Result};
use crate::math::Vec3;
use crate::model::BaseMotion;

/// Rates of the 3-2-1 Euler angles `[yaw, pitch, roll]` for body rates `[p, q, r]`, rad/s.
/// Singular at pitch = ±90° (gimbal lock of the base's Euler angles).
pub fn euler321_rates(euler321: &Vec3, omega: &Vec3) -> Result<Vec3> {
    let (pitch, roll) = (euler321.y, euler321.z);
    let (sr, cr) = roll.sin_cos();
    let cp = pitch.cos();
    if cp.abs() < 1e-9 {
        return Err(GimbalError::Singular { what: "base Euler angles at pitch = ±90°".into() });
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
    BaseMotion { euler321, omega: profile.omega(t), alpha: profile.alpha(t), acc: profile.acc(t) }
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
pub fn stage_bases<P: RateProfile>(profile: &P, euler321: Vec3, t: f64, h: f64) -> Result<[BaseMotion; 3]> {
    let mid = advance_attitude(profile, euler321, t, 0.5 * h)?;
    let end = advance_attitude(profile, mid, t + 0.5 * h, 0.5 * h)?;
    Ok([base_at(profile, euler321, t), base_at(profile, mid, t + 0.5 * h), base_at(profile, end, t + h)])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::c_base_from_inertial;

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
