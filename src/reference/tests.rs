//! The references' own tests (derivatives, multisine terms, chirp frequency, levels).

use std::f64::consts::TAU;

use super::sinusoids::sinusoid;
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

/// Found by an API probe: a negative amplitude kept the carrier's phase, so `frequency_response`
/// read a perfect tracker of `sine(-0.5, 2)` as lagging 180 degrees. `pos = amplitude(t)
/// sin(phase(t)) + offset` holds for any sign, a sweep through zero amplitude included.
#[test]
fn amplitude_and_phase_give_the_position_whatever_the_amplitudes_sign() {
    let offset = 0.01;
    let refs = [
        Reference::Sine {
            amplitude: -0.5,
            freq_hz: 2.0,
            phase: 0.3,
            offset,
        },
        Reference::Cosine {
            amplitude: -0.2,
            freq_hz: 1.5,
            phase: -0.1,
            offset,
        },
        Reference::Chirp {
            amplitude: -0.1,
            f0: 0.5,
            f1: 3.0,
            duration: 2.0,
            cosine: false,
        },
        Reference::Sweep {
            amp_start: 0.2,
            amp_end: -0.3,
            f0: 1.0,
            f1: 2.0,
            duration: 2.0,
            cosine: true,
        },
    ];
    for r in &refs {
        let off = match r {
            Reference::Sine { .. } | Reference::Cosine { .. } => offset,
            _ => 0.0,
        };
        for k in 0..200 {
            let t = 0.0107 * k as f64;
            let (a, phi) = (r.amplitude(t).unwrap(), r.phase(t).unwrap());
            assert!(a >= 0.0);
            let want = r.eval(t).pos;
            assert!(
                (a * phi.sin() + off - want).abs() < 1e-12,
                "{r:?} at {t}: {} vs {want}",
                a * phi.sin() + off
            );
        }
    }
}
