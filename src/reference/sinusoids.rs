//! Sums of sinusoids: one sinusoid with its derivatives, and the multisine's components, which
//! an env prepares once per episode ([`super::Reference::terms`]).

use std::f64::consts::TAU;

use super::RefSample;
use crate::math::sin_cos;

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

/// The components of a multisine: `n` equal sinusoids of total RMS `rms` at frequencies spaced
/// evenly over `[f_low, f_high]` (Hz), component `i` with phase `phase(i)` (rad); their sum
/// ([`sum_sinusoids`]) is the multisine.
pub(super) fn multisine_terms(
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
pub(super) fn sum_sinusoids(terms: impl IntoIterator<Item = SinusoidTerm>, t: f64) -> RefSample {
    let mut out = RefSample::default();
    for k in terms {
        let (s, c) = sin_cos(k.w * t + k.phase);
        out.pos += k.pos_gain * s;
        out.vel += k.vel_gain * c;
        out.acc += k.acc_gain * s;
    }
    out
}

pub(super) fn sinusoid(amp: f64, w: f64, phase: f64, t: f64) -> RefSample {
    let (s, c) = sin_cos(w * t + phase);
    RefSample {
        pos: amp * s,
        vel: amp * w * c,
        acc: -amp * w * w * s,
    }
}
