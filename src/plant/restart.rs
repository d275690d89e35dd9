//! A plant's start from a state, computed without changing the plant, and applied to it: what
//! [`Plant::reset`] does in two halves, and the start of a new episode of the same configuration
//! in place of building a plant for it ([`Plant::restart_episode`], ARCHITECTURE.md §6, "Cheap resets").

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::base_motion::base_at;
use super::disturbance::{DisturbanceState, DisturbanceTorques};
use super::sensors::Measurement;
use super::{plant_reduced, Plant, Signals};
use crate::error::{GimbalError, Result};
use crate::math::{State, Vec2};
use crate::model::reduced::Reduced;
use crate::model::BaseMotion;

/// A plant's start from a state, computed without changing the plant ([`Plant::restart_episode`]).
#[derive(Clone, Debug)]
pub(crate) struct Restart {
    x0: State,
    /// The noise stream after the start's draws.
    rng: ChaCha8Rng,
    measured: Measurement,
    base: BaseMotion,
    red: Reduced,
    qdd: Vec2,
    disturbance: DisturbanceTorques,
}

impl Restart {
    /// The sensors' first measurement.
    pub(crate) fn measured(&self) -> &Measurement {
        &self.measured
    }
    /// The base at the start.
    pub(crate) fn base(&self) -> &BaseMotion {
        &self.base
    }
}

impl Plant {
    /// What [`Plant::reset`] from `x0` sets, without setting it, the sensor noise drawn from
    /// `rng` (returned in the restart, advanced).
    pub(super) fn restart(&self, x0: State, mut rng: ChaCha8Rng) -> Result<Restart> {
        if !x0.is_finite() {
            return Err(GimbalError::non_finite("initial state"));
        }
        let base = base_at(&self.cold.profile, self.cold.profile.euler321, 0.0);
        let measured = self.sensors.restart(&x0, &base.omega, &mut rng);
        let d = self.disturbance.torques(&x0, &DisturbanceState::default(), 0.0);
        let red = plant_reduced(&self.cold.model, self.closed.as_ref(), &x0, &base)?;
        let qdd = red.accelerations(&d.total())?;
        Ok(Restart {
            x0,
            rng,
            measured,
            base,
            red,
            qdd,
            disturbance: d,
        })
    }

    /// The start of a new episode of this plant's configuration, from `x0`, its sensor noise from
    /// `noise_seed`, without changing the plant: applied by [`Plant::apply_restart`] it leaves the
    /// plant as [`Plant::from_validated_at`] of the same configuration builds it, bit for bit,
    /// without building one (the configuration's tables, filters and models are the plant's
    /// already). A reset of a batch whose plants never vary takes this (ARCHITECTURE.md §6).
    pub(crate) fn restart_episode(&self, noise_seed: [u8; 32], x0: State) -> Result<Restart> {
        let mut rng = ChaCha8Rng::from_seed(noise_seed);
        // (the start-up sample at rest of a built plant: only its noise draws remain)
        // (a noise-free gyro draws nothing: the sample has no trace then)
        if self.sensors.is_noisy() {
            let base = base_at(&self.cold.profile, self.cold.profile.euler321, 0.0);
            let _ = self.sensors.restart(&State::default(), &base.omega, &mut rng);
        }
        self.restart(x0, rng)
    }

    /// Start as `r` says ([`Plant::restart_episode`]; cannot fail).
    pub(crate) fn apply_restart(&mut self, r: &Restart) {
        self.x = r.x0;
        self.current = Vec2::zeros();
        self.z = DisturbanceState::default();
        self.euler = self.cold.profile.euler321;
        self.substeps = 0;
        self.cold.rng = r.rng.clone();
        self.sensors.apply_restart(&r.measured);
        self.end_reduced = Some((r.x0, r.base, r.red));
        self.ideal_at_measured = None;
        self.signals = Signals {
            t: 0.0,
            state: r.x0,
            qdd: r.qdd,
            base: r.base,
            measured: r.measured,
            disturbance: r.disturbance,
            ..Signals::default()
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::randomize::RandomizationSpec;

    /// A plant restarted for a new episode in place is the plant built for it, bit for bit,
    /// through the restart and the steps after it (noise streams included).
    #[test]
    fn restarting_in_place_equals_building_again() {
        for preset in ["none", "paper", "wide"] {
            let spec = RandomizationSpec::preset(preset).unwrap();
            for seed in 0..4u64 {
                let cfg = spec.sample(seed, 0, 0).unwrap();
                let mut old = Plant::from_validated_at(cfg.clone(), [7; 32], State::default()).unwrap();
                for _ in 0..5 {
                    old.step(&Vec2::new(0.1, -0.05)).unwrap();
                }
                let noise = crate::seed::key(seed, 0, 1, crate::seed::Stream::Noise);
                let x0 = State {
                    psi: 0.2 - 0.1 * seed as f64,
                    psi_dot: -0.4,
                    theta: 0.05,
                    theta_dot: 0.3,
                };
                let mut built = Plant::from_validated_at(cfg, noise, x0).unwrap();
                let r = old.restart_episode(noise, x0).unwrap();
                old.apply_restart(&r);
                assert_eq!(format!("{:?}", built), format!("{:?}", old), "{preset} {seed}");
                for k in 0..30 {
                    let u = Vec2::new(0.2 * (k as f64 * 0.3).sin(), 0.1);
                    let sa = format!("{:?}", built.step(&u).unwrap());
                    assert_eq!(sa, format!("{:?}", old.step(&u).unwrap()), "{preset} {seed} step {k}");
                }
            }
        }
    }
}
