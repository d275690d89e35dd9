//! The plant's own unit tests: building at a state, and the closed-form reduced form against the
//! Newton–Euler one. (Each module says `#[cfg(test)]` again, as a test module at the end of a
//! source file does: `tests/layers.rs` lets test modules use any room.)

#[cfg(test)]
mod building {
    use super::super::*;
    use crate::randomize::RandomizationSpec;

    /// `from_validated_at` is `from_validated` then `reset(x0)`, bit for bit, through the reset
    /// and the steps after it (the noise stream included).
    #[test]
    fn building_at_a_state_equals_building_then_resetting() {
        for preset in ["none", "paper", "wide"] {
            let spec = RandomizationSpec::preset(preset).unwrap();
            for seed in 0..6u64 {
                let cfg = spec.sample(seed, 0, seed % 3).unwrap();
                let noise = crate::seed::key(seed, 0, 1, crate::seed::Stream::Noise);
                let x0 = State {
                    psi: 0.1 * seed as f64 - 0.2,
                    psi_dot: 0.3,
                    theta: -0.05,
                    theta_dot: 0.01 * seed as f64,
                };
                let mut a = Plant::from_validated(cfg.clone(), noise).unwrap();
                let sa = format!("{:?}", a.reset(x0).unwrap());
                let mut b = Plant::from_validated_at(cfg, noise, x0).unwrap();
                assert_eq!(sa, format!("{:?}", b.signals()), "{preset} {seed}");
                for k in 0..40 {
                    let u = Vec2::new(0.2 * (k as f64 * 0.3).sin(), -0.1);
                    let sa = format!("{:?}", a.step(&u).unwrap());
                    assert_eq!(sa, format!("{:?}", b.step(&u).unwrap()), "{preset} {seed} step {k}");
                }
            }
        }
    }
}

#[cfg(test)]
mod closed_form {
    use super::super::*;
    use crate::randomize::RandomizationSpec;

    /// The plant stepped with the closed-form reduced form stays within round-off of the same
    /// plant stepped through the Newton–Euler blocks, over an episode of randomized plants.
    #[test]
    fn the_closed_form_plant_follows_the_newton_euler_plant_to_round_off() {
        let mut worst = 0.0f64;
        for (preset, seed) in [("paper", 1u64), ("wide", 2), ("wide", 3), ("none", 4)] {
            let spec = RandomizationSpec::preset(preset).unwrap();
            let cfg = spec.sample(seed, 0, 0).unwrap();
            let noise = crate::seed::key(seed, 0, 0, crate::seed::Stream::Noise);
            let x0 = State {
                psi: 0.1,
                psi_dot: 0.5,
                theta: -0.2,
                theta_dot: -0.3,
            };
            let mut a = Plant::from_validated_at(cfg, noise, x0).unwrap();
            assert!(a.closed.is_some(), "{preset}: consistent model, symmetric J_m");
            let mut b = a.clone();
            b.closed = None;
            for k in 0..2000 {
                let u = Vec2::new(0.3 * (k as f64 * 0.011).sin(), 0.2 * (k as f64 * 0.007).cos());
                let (sa, sb) = (*a.step(&u).unwrap(), *b.step(&u).unwrap());
                for (p, q) in sa.state.to_array().iter().zip(sb.state.to_array()) {
                    worst = worst.max((p - q).abs() / (1.0 + q.abs()));
                }
            }
        }
        eprintln!("worst relative state difference {worst:e}");
        assert!(
            worst > 0.0 && worst < 1e-12,
            "worst relative state difference {worst:e}"
        );
    }
}
