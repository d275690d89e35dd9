//! The named presets ([`PRESETS`]: `none`, `paper`, `wide`) and their construction; the `wide`
//! preset's table is in the module docs of [`crate::randomize`].

use super::distributions::{fixed, uniform, Dist};
use super::groups::{BaseKind, BaseSpec, DisturbanceSpec, FrictionKind, ParamsSpec, SensorSpec};
use super::RandomizationSpec;
use crate::error::{GimbalError, Result};

/// The names of the presets.
pub const PRESETS: [&str; 3] = ["none", "paper", "wide"];

impl RandomizationSpec {
    /// The `paper` preset: the nominal plant with Eqns 18–19, as in the paper's simulations.
    pub fn paper() -> Self {
        let mut s = Self::default();
        s.disturbance.paper_scale = fixed(1.0);
        s
    }

    /// A preset: `none` (the nominal plant, no disturbances), `paper` (the nominal plant with
    /// Eqns 18–19, as in the paper's simulations) or `wide` (see the [`crate::randomize`] module docs).
    pub fn preset(name: &str) -> Result<Self> {
        let mut s = Self::default();
        match name {
            "none" => {}
            "paper" => s = Self::paper(),
            "wide" => {
                s.params = ParamsSpec {
                    mass_scale: uniform(0.9, 1.1),
                    cog_offset: uniform(-3e-3, 3e-3),
                    axis_offset: uniform(-2e-3, 2e-3),
                    inertia_scale: uniform(0.8, 1.2),
                    inertia_tilt: uniform(-0.1, 0.1),
                    motor_scale: uniform(0.9, 1.1),
                };
                s.disturbance = DisturbanceSpec {
                    paper_scale: uniform(0.0, 2.0),
                    friction: FrictionKind::Static,
                    viscous: uniform(0.0, 0.01),
                    coulomb: uniform(0.0, 0.02),
                    stiction_ratio: uniform(1.0, 1.5),
                    stribeck_velocity: Dist::LogUniform { low: 0.01, high: 0.1 },
                    cable: true,
                    cable_stiffness: uniform(0.0, 0.05),
                    cable_neutral: uniform(-0.1, 0.1),
                    cable_hysteresis: uniform(0.0, 0.005),
                    cable_transition: fixed(0.02),
                    ..DisturbanceSpec::default()
                };
                s.base_motion = BaseSpec {
                    kind: BaseKind::BandLimited,
                    rate_rms: uniform(0.0, 0.2),
                    acc_rms: uniform(0.0, 1.0),
                    f_low: 0.1,
                    f_high: 2.0,
                    components: 16,
                    tilt: uniform(-0.2, 0.2),
                };
                s.sensors = SensorSpec {
                    gyro_noise: uniform(0.0, 1e-3),
                    gyro_bias: Dist::Normal { mean: 0.0, std: 5e-4 },
                };
            }
            other => {
                return Err(GimbalError::config(
                    "randomization",
                    format!("unknown preset {other:?}; expected one of none, paper, wide"),
                ))
            }
        }
        Ok(s)
    }
}
