//! A plant's state as data: what a step reads and writes besides the configuration, so that a
//! plant can be saved and continued (a pickle, a copy in another process) with a state of fixed
//! size, whatever the plant has run.
//!
//! Not in it: the configuration (a plant is rebuilt from it, then takes the state), and the
//! reuse caches (the reduced forms the plant saved at the end of its latest step for the next
//! step and for a controller with its inverse model). A cached value is used only where its
//! inputs equal the current ones exactly, and it is the value that would be computed from them
//! (ARCHITECTURE.md §6), so a plant restored with them empty computes the same bits
//! (`tests/plant_state.rs` holds it to that).

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::disturbance::DisturbanceState;
use super::sensors::SensorsState;
use super::{Plant, Signals};
use crate::error::{GimbalError, Result};
use crate::math::{State, Vec2, Vec3};

/// Where the sensor-noise stream is: ChaCha8's key, stream and position, so that the draws after
/// it are those the saved plant would have made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseState {
    /// The 32-byte key, as 64 lower-case hex digits.
    pub seed: String,
    /// The stream number.
    pub stream: u64,
    /// The position in the stream, in 32-bit words, as a decimal string (a 68-bit number).
    pub word_pos: String,
}

/// The largest position in a ChaCha stream, in words (its block counter is 64 bits wide, of 16
/// words each).
const MAX_WORD_POS: u128 = (1u128 << 68) - 1;

impl NoiseState {
    fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed().iter().map(|b| format!("{b:02x}")).collect(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    fn rng(&self) -> Result<ChaCha8Rng> {
        use rand::SeedableRng;
        let bad = |field: &str, why: &str| GimbalError::config(format!("state.noise.{field}"), why.to_string());
        let hex = self.seed.as_bytes();
        if hex.len() != 64 || !hex.iter().all(u8::is_ascii_hexdigit) {
            return Err(bad("seed", "must be 64 hex digits (a 32-byte key)"));
        }
        let mut seed = [0u8; 32];
        for (k, pair) in hex.chunks_exact(2).enumerate() {
            let digits = std::str::from_utf8(pair).map_err(|_| bad("seed", "must be ASCII"))?;
            seed[k] = u8::from_str_radix(digits, 16).map_err(|_| bad("seed", "must be hex digits"))?;
        }
        let pos: u128 = self
            .word_pos
            .parse()
            .ok()
            .filter(|p| *p <= MAX_WORD_POS)
            .ok_or_else(|| bad("word_pos", "must be a decimal integer below 2^68"))?;
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(pos);
        Ok(rng)
    }
}

/// Everything of a plant that changes as it runs: its physical state, the motor currents, the
/// disturbances' internal states, the base's attitude, the clock, the sensors, the noise stream
/// and the signals of the latest step. Its size is fixed by the configuration (the sensors' ring
/// of `accel_window + 1` rates is the only part that is not a few numbers).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantState {
    /// The true joint state.
    pub state: State,
    /// The motor currents `[yaw, pitch]`, A.
    pub current: [f64; 2],
    /// The LuGre bristle deflections and the cable hysteresis states.
    pub disturbance: DisturbanceState,
    /// The base's attitude (3-2-1 Euler angles), rad.
    pub euler321: [f64; 3],
    /// Physics substeps since the reset (the clock is `substeps * control_dt / n_sub`).
    pub substeps: u64,
    /// The sensor chain's filters, rate ring and latest measurement.
    pub sensors: SensorsState,
    /// The sensor-noise stream.
    pub noise: NoiseState,
    /// The signals of the latest step (or reset).
    pub signals: Signals,
}

/// The most physics substeps a restored state may hold: the clock `substeps * h` is exact up to
/// 2^53, and the count cannot reach `u64::MAX` from there.
pub const MAX_SUBSTEPS: u64 = 1 << 53;

/// The largest motor current a restored state may hold, A: far above any drive's limit (the
/// plant's own is 15 A), far below where the motor's equations would overflow.
pub const MAX_CURRENT: f64 = 1e4;

impl Plant {
    /// The plant's state (see [`PlantState`]).
    pub fn state(&self) -> PlantState {
        PlantState {
            state: self.x,
            current: [self.current.x, self.current.y],
            disturbance: self.z,
            euler321: [self.euler.x, self.euler.y, self.euler.z],
            substeps: self.substeps,
            sensors: self.sensors.state(),
            noise: NoiseState::of(&self.cold.rng),
            signals: self.signals,
        }
    }

    /// Continue from `s`, taken by [`Plant::state`] from a plant of the same configuration: the
    /// steps after it are bit for bit those the saved plant makes. The reuse caches start empty
    /// (which changes no bit; see the module). A state that does not fit this plant's
    /// configuration (its sensors' ring) or is malformed is refused, naming the field, and leaves
    /// the plant as it was.
    pub fn set_state(&mut self, s: &PlantState) -> Result<()> {
        // (the fallible parts first: each refuses before it changes anything)
        if s.substeps > MAX_SUBSTEPS {
            return Err(crate::GimbalError::config(
                "state.substeps",
                format!(
                    "{} substeps is past the clock's range (at most 2^53, where `substeps * h` is still exact)",
                    s.substeps
                ),
            ));
        }
        // (a state no running plant has, a NaN, an overflowing rate, a current past any drive,
        // would only fail at the next step, after the plant had taken it)
        let numbers = [
            s.current.as_slice(),
            &s.euler321,
            &s.disturbance.bristle,
            &s.disturbance.cable,
        ];
        if !(s.state.is_finite() && numbers.iter().all(|v| v.iter().all(|x| x.is_finite()))) {
            return Err(GimbalError::non_finite("state"));
        }
        // (as a reset refuses a state whose accelerations overflow)
        let base = super::base_motion::base_at(&self.cold.profile, Vec3::from(s.euler321), 0.0);
        super::plant_reduced(&self.cold.model, self.closed.as_ref(), &s.state, &base)?
            .accelerations(&Vec2::zeros())
            .map_err(|_| crate::GimbalError::non_finite("state.state (its accelerations)"))?;
        if s.current.iter().any(|i| i.abs() > MAX_CURRENT) {
            return Err(crate::GimbalError::config(
                "state.current",
                format!("a motor current past {MAX_CURRENT} A is past any drive"),
            ));
        }
        let rng = s.noise.rng()?;
        self.sensors.set_state(&s.sensors)?;
        self.x = s.state;
        self.current = s.current.into();
        self.z = s.disturbance;
        self.euler = Vec3::from(s.euler321);
        self.substeps = s.substeps;
        self.cold.rng = rng;
        self.signals = s.signals;
        self.end_reduced = None;
        self.ideal_at_measured = None;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::randomize::RandomizationSpec;

    /// A plant whose reuse caches are emptied (by giving it its own state) steps bit for bit as
    /// the plant that keeps them: the caches hold only what the next step would compute.
    #[test]
    fn emptied_caches_change_no_bit() {
        let mut cases = Vec::new();
        for (preset, seed) in [("none", 1u64), ("paper", 2), ("wide", 3), ("wide", 4)] {
            cases.push(RandomizationSpec::preset(preset).unwrap().sample(seed, 0, 0).unwrap());
        }
        let mut moving = cases[2].clone();
        moving.base_motion.rate = crate::plant::base_motion::Signal3::Constant {
            value: [0.01, -0.02, 0.03],
        };
        moving.options.physics_dt = moving.options.control_dt / 3.0;
        cases.push(moving);
        for (i, cfg) in cases.into_iter().enumerate() {
            let mut a = Plant::new(cfg, [i as u8; 32]).unwrap();
            let u = |k: usize| Vec2::new(0.05 * (k as f64 * 0.01).sin(), -0.02 * (k as f64 * 0.013).cos());
            for k in 0..200 {
                a.step(&u(k)).unwrap();
            }
            assert!(a.end_reduced.is_some(), "case {i}: the cache is in use");
            let mut b = a.clone();
            b.set_state(&a.state()).unwrap();
            assert!(b.end_reduced.is_none() && b.ideal_at_measured.is_none());
            for k in 200..700 {
                let (sa, sb) = (
                    format!("{:?}", a.step(&u(k)).unwrap()),
                    format!("{:?}", b.step(&u(k)).unwrap()),
                );
                assert_eq!(sa, sb, "case {i} step {k}");
            }
        }
    }
}
