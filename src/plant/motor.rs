//! The brushless DC motor of Table B.II: `L di/dt = V - R i - Kb w`, shaft torque `Kt i - b w`,
//! where `w` is the joint rate (rad/s) the motor drives, and the torque-to-voltage conversion
//! (T2V) of Fig. 9.

use crate::model::MotorParams;

/// `di/dt`, A/s, for voltage `v` (V), current `i` (A) and joint rate `w` (rad/s).
pub fn current_derivative(m: &MotorParams, v: f64, i: f64, w: f64) -> f64 {
    (v - m.r * i - m.kb * w) / m.l
}

/// The steady-state current `(V - Kb w) / R`, A.
pub fn steady_current(m: &MotorParams, v: f64, w: f64) -> f64 {
    (v - m.kb * w) / m.r
}

/// Shaft torque `Kt i - b w`, N m.
pub fn shaft_torque(m: &MotorParams, i: f64, w: f64) -> f64 {
    m.kt * i - m.b * w
}

/// T2V (Fig. 9): the voltage whose steady state delivers shaft torque `torque` (N m) at joint
/// rate `w` (rad/s): `V = R (T + b w) / Kt + Kb w`.
pub fn t2v(m: &MotorParams, torque: f64, w: f64) -> f64 {
    m.r * (torque + m.b * w) / m.kt + m.kb * w
}

/// The current `s` seconds after `i0` under constant `v` with the rate frozen at `w`:
/// the exact solution `i_ss + (i0 - i_ss) exp(-s R / L)`, A.
pub fn current_frozen_rate(m: &MotorParams, i0: f64, v: f64, w: f64, s: f64) -> f64 {
    let i_ss = steady_current(m, v, w);
    i_ss + (i0 - i_ss) * (-s / m.time_constant()).exp()
}

/// The exact current after `h` seconds from `i0` under constant `v` when the joint rate moves
/// linearly from `w0` to `w1`, A. (The current ODE is linear; with `u(t) = v - Kb w(t)` affine,
/// `i(h) = e i0 + (1 - e) u0 / R + u' (h - tau (1 - e)) / R` with `e = exp(-h / tau)`,
/// `u' = -Kb (w1 - w0) / h`.)
pub fn current_linear_rate(m: &MotorParams, i0: f64, v: f64, w0: f64, w1: f64, h: f64) -> f64 {
    current_linear_rate_with_decay(m, i0, v, w0, w1, h, linear_rate_decay(m, h))
}

/// `e = exp(-h / tau)` of [`current_linear_rate`] (constant for a plant's fixed step).
pub fn linear_rate_decay(m: &MotorParams, h: f64) -> f64 {
    (-h / m.time_constant()).exp()
}

/// [`current_linear_rate`] with its decay `e` = [`linear_rate_decay`]`(m, h)` given, A.
pub fn current_linear_rate_with_decay(m: &MotorParams, i0: f64, v: f64, w0: f64, w1: f64, h: f64, e: f64) -> f64 {
    if h <= 0.0 {
        return i0;
    }
    let tau = m.time_constant();
    let u0 = v - m.kb * w0;
    let du = -m.kb * (w1 - w0) / h;
    e * i0 + (1.0 - e) * u0 / m.r + du * (h - tau * (1.0 - e)) / m.r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t2v_then_steady_state_returns_the_torque() {
        for m in [MotorParams::PAPER_YAW, MotorParams::PAPER_PITCH] {
            for (t, w) in [(0.1, 0.0), (-0.05, 3.0), (0.2, -7.5)] {
                let v = t2v(&m, t, w);
                let i = steady_current(&m, v, w);
                assert!((shaft_torque(&m, i, w) - t).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn linear_rate_solution_matches_fine_integration() {
        let m = MotorParams::PAPER_YAW;
        let (i0, v, w0, w1, h) = (0.3, 2.0, 1.0, 4.0, 1e-3);
        let n = 200_000;
        let dt = h / n as f64;
        let mut i = i0;
        for k in 0..n {
            // midpoint rule on the linear ODE
            let t = (k as f64 + 0.5) * dt;
            let w = w0 + (w1 - w0) * t / h;
            let k1 = current_derivative(&m, v, i, w);
            let k2 = current_derivative(&m, v, i + 0.5 * dt * k1, w);
            i += dt * k2;
        }
        assert!((current_linear_rate(&m, i0, v, w0, w1, h) - i).abs() < 1e-8);
    }
}
