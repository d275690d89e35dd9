//! Sampling a [`PlantConfig`] from a [`RandomizationSpec`] for `(seed, env_index, episode)`: one
//! counter-based stream of [`crate::seed`] per group (params, disturbance, base motion, sensors),
//! then the exact per-env overrides.

use rand::RngExt;

use super::groups::{BaseKind, FrictionKind};
use super::RandomizationSpec;
use crate::error::Result;
use crate::model::inertia::perturb_inertia;
use crate::plant::base_motion::Signal3;
use crate::plant::disturbance::{Cable, Friction, PerAxis, Stribeck};
use crate::plant::sensors::MAX_GYRO_RATE;
use crate::plant::PlantConfig;
use crate::seed::{stream, Stream};

impl RandomizationSpec {
    /// Sample the plant of `(seed, env_index, episode)`.
    pub fn sample(&self, seed: u64, env_index: u64, episode: u64) -> Result<PlantConfig> {
        self.sample_keyed(seed, env_index, env_index, episode)
    }

    /// The plant every draw of a spec that draws nothing gives, validated; `None` where a draw
    /// can depend on the seed, the env or the episode: a distribution that is not fixed (per-env
    /// lists included), per-env overrides, or a base motion kind other than the nominal's (whose
    /// profile seeds are drawn). A batch computes it once for all its resets (ARCHITECTURE.md §6).
    pub fn constant_sample(&self) -> Option<PlantConfig> {
        if !self.overrides.is_empty() || self.base_motion.kind != super::BaseKind::Nominal {
            return None;
        }
        // every distribution of the groups, as their JSON forms show them: a fixed one is a bare
        // number, a random one an object with `dist`, a per-env list an array
        fn draws(v: &serde_json::Value) -> bool {
            match v {
                serde_json::Value::Array(_) => true,
                serde_json::Value::Object(m) => m.contains_key("dist") || m.values().any(draws),
                _ => false,
            }
        }
        let groups = [
            crate::config::to_value(&self.params),
            crate::config::to_value(&self.disturbance),
            crate::config::to_value(&self.base_motion),
            crate::config::to_value(&self.sensors),
        ];
        if groups.iter().any(draws) {
            return None;
        }
        self.sample_keyed(0, 0, 0, 0).ok()
    }

    /// Sample with the random streams keyed by `(seed, stream_env, episode)` and the exact
    /// per-env values (lists, overrides) taken for `list_env`. The vector environments key the
    /// streams by `(seed + i, 0, episode)`, so that sub-env `i` equals a single env seeded
    /// `seed + i` (ARCHITECTURE.md §5), while per-env lists still address env `i`.
    pub fn sample_keyed(&self, seed: u64, stream_env: u64, list_env: u64, episode: u64) -> Result<PlantConfig> {
        let mut cfg = self.nominal.clone();
        let e = list_env;
        let env_index = list_env;
        // parameters
        {
            let mut r = stream(seed, stream_env, episode, Stream::Params);
            let ps = &self.params;
            let p = &mut cfg.params;
            p.m_a *= ps.mass_scale.sample(&mut r, e);
            p.m_m *= ps.mass_scale.sample(&mut r, e);
            for v in [&mut p.r_Ga_a, &mut p.r_Gm_m] {
                for c in v.iter_mut() {
                    *c += ps.cog_offset.sample(&mut r, e);
                }
            }
            for c in p.r_m_a.iter_mut() {
                *c += ps.axis_offset.sample(&mut r, e);
            }
            for j in [&mut p.J_a, &mut p.J_m] {
                let scales = [0, 1, 2].map(|_| ps.inertia_scale.sample(&mut r, e));
                let tilt = [0, 1, 2].map(|_| ps.inertia_tilt.sample(&mut r, e));
                if scales != [1.0; 3] || tilt != [0.0; 3] {
                    *j = perturb_inertia(j, scales, tilt);
                }
            }
            for m in [&mut p.motor_yaw, &mut p.motor_pitch] {
                let k = ps.motor_scale.sample(&mut r, e);
                m.kt *= k;
                m.kb *= k;
                m.r *= ps.motor_scale.sample(&mut r, e);
                m.l *= ps.motor_scale.sample(&mut r, e);
                m.b *= ps.motor_scale.sample(&mut r, e);
            }
        }
        // disturbances
        {
            let mut r = stream(seed, stream_env, episode, Stream::Disturbance);
            let ds = &self.disturbance;
            let d = &mut cfg.disturbance;
            d.paper_scale = ds.paper_scale.sample(&mut r, e)
                + if ds.paper_scale.is_fixed_at(0.0) {
                    d.paper_scale
                } else {
                    0.0
                };
            let mut axes = Vec::new();
            for _ in 0..2 {
                let coulomb = ds.coulomb.sample(&mut r, e).max(0.0);
                let curve = Stribeck {
                    viscous: ds.viscous.sample(&mut r, e).max(0.0),
                    coulomb,
                    stiction: coulomb * ds.stiction_ratio.sample(&mut r, e).max(1.0),
                    stribeck_velocity: ds.stribeck_velocity.sample(&mut r, e).max(1e-6),
                };
                let sigma0 = ds.sigma0.sample(&mut r, e).max(1e-6);
                let sigma1 = ds.sigma1.sample(&mut r, e).max(0.0);
                let f = match ds.friction {
                    FrictionKind::None => None,
                    FrictionKind::Static => Some(Friction::Static {
                        curve,
                        smoothing_velocity: ds.smoothing_velocity,
                    }),
                    FrictionKind::Lugre if curve.coulomb > 0.0 => Some(Friction::Lugre { curve, sigma0, sigma1 }),
                    FrictionKind::Lugre => Some(Friction::Static {
                        curve,
                        smoothing_velocity: ds.smoothing_velocity,
                    }),
                };
                let cable = Cable {
                    stiffness: ds.cable_stiffness.sample(&mut r, e).max(0.0),
                    neutral: ds.cable_neutral.sample(&mut r, e),
                    hysteresis: ds.cable_hysteresis.sample(&mut r, e).max(0.0),
                    transition: ds.cable_transition.sample(&mut r, e).max(1e-6),
                };
                axes.push((f, cable));
            }
            if ds.friction != FrictionKind::None {
                d.friction = PerAxis {
                    yaw: axes[0].0.unwrap_or_default(),
                    pitch: axes[1].0.unwrap_or_default(),
                };
            }
            if ds.cable {
                d.cable = PerAxis {
                    yaw: Some(axes[0].1),
                    pitch: Some(axes[1].1),
                };
            }
        }
        // base motion
        {
            let mut r = stream(seed, stream_env, episode, Stream::Base);
            let bs = &self.base_motion;
            let tilt = [bs.tilt.sample(&mut r, e), bs.tilt.sample(&mut r, e)];
            let rate_rms = [0, 1, 2].map(|_| bs.rate_rms.sample(&mut r, e).max(0.0));
            let acc_rms = [0, 1, 2].map(|_| bs.acc_rms.sample(&mut r, e).max(0.0));
            let seeds = [r.random::<u64>() >> 11, r.random::<u64>() >> 11]; // below 2^53: exact in JSON and in int64
            if bs.kind == BaseKind::BandLimited {
                let b = &mut cfg.base_motion;
                b.euler321 = [b.euler321[0], b.euler321[1] + tilt[0], b.euler321[2] + tilt[1]];
                b.rate = Signal3::BandLimited {
                    rms: rate_rms,
                    f_low: bs.f_low,
                    f_high: bs.f_high,
                    components: bs.components,
                    seed: seeds[0],
                };
                b.acc = Signal3::BandLimited {
                    rms: acc_rms,
                    f_low: bs.f_low,
                    f_high: bs.f_high,
                    components: bs.components,
                    seed: seeds[1],
                };
            }
        }
        // sensors
        {
            let mut r = stream(seed, stream_env, episode, Stream::Sensors);
            let ss = &self.sensors;
            let s = &mut cfg.sensors;
            // clamped at the plant's limits, like the magnitudes at 0; a distribution that can
            // only fall outside them is refused by RandomizationSpec::validate
            s.gyro_noise = (s.gyro_noise + ss.gyro_noise.sample(&mut r, e).max(0.0)).min(MAX_GYRO_RATE);
            for b in s.gyro_bias.iter_mut() {
                *b = (*b + ss.gyro_bias.sample(&mut r, e)).clamp(-MAX_GYRO_RATE, MAX_GYRO_RATE);
            }
        }
        if let Some(o) = self.overrides.get(&env_index) {
            let mut v = cfg.to_value();
            crate::config::deep_merge(&mut v, o);
            cfg = PlantConfig::from_value(&v)?;
        } else {
            cfg.validate()?;
        }
        Ok(cfg)
    }
}
