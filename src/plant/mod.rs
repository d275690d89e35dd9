//! Everything physical around the rigid-body model, and the real (disturbed) plant that puts it
//! together: command -> drive electronics -> motors -> disturbed forward dynamics -> sensors,
//! with the true state, acceleration, reactions, disturbance torques and the residual of
//! Figs. 10/13 available after every step.

pub mod actuator;
pub mod base_motion;
pub mod disturbance;
pub mod integrator;
pub mod motor;
pub mod open_loop;
pub mod residual;
mod restart;
pub mod sensors;
mod state;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::config::{from_json_named, parse_json, require_object_shape};
use crate::error::{GimbalError, Result};
use crate::math::{Reactions, SinCos, State, Vec2, Vec3};
use crate::model::closed_form::ClosedForm;
use crate::model::newton_euler::System;
use crate::model::reduced::Reduced;
use crate::model::{BaseMotion, Formulation, Model, Params};
use actuator::{Actuation, ActuatorConfig, DriveOutput};
use base_motion::{base_at, stage_bases, BaseMotionConfig, BaseProfile, RateProfile};
use disturbance::{DisturbanceConfig, DisturbanceState, DisturbanceTorques};
use integrator::{rk4_step_tabled, Drive, Motors, Stage, StepTables, DEFAULT_PHYSICS_DT};
use residual::{InverseModel, InverseModelKind, InverseRef};
pub(crate) use restart::Restart;
use sensors::{Measurement, SensorConfig, Sensors};
pub use state::{NoiseState, PlantState};

/// Joint rates above this (rad/s) mean the simulation has diverged.
pub const DIVERGENCE_RATE: f64 = 1e4;

/// Timing and model options of a plant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantOptions {
    /// Which equations the real plant uses.
    pub model: Formulation,
    /// Control period: one [`Plant::step`], s.
    pub control_dt: f64,
    /// Largest physics step, s.
    pub physics_dt: f64,
    /// Inverse model of the residual.
    pub residual_model: InverseModelKind,
    /// Compute the 10 reactions after every step (one 12x12 solve).
    pub reactions: bool,
}

/// The shortest control period a plant accepts, s (1 MHz control).
pub const MIN_CONTROL_DT: f64 = 1e-6;
/// The longest control period a plant accepts, s.
pub const MAX_CONTROL_DT: f64 = 1.0;

impl Default for PlantOptions {
    fn default() -> Self {
        Self {
            model: Formulation::Consistent,
            control_dt: 1e-3,
            physics_dt: DEFAULT_PHYSICS_DT,
            residual_model: InverseModelKind::Ideal,
            reactions: false,
        }
    }
}

/// A complete real plant: the gimbal's parameters plus disturbances, base motion, sensors,
/// actuator and options. Its JSON form is a flat object: the [`Params`] keys plus
/// `disturbance`, `base_motion`, `sensors`, `actuator` and `options`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlantConfig {
    /// The gimbal's parameters.
    pub params: Params,
    /// The disturbance torques.
    pub disturbance: DisturbanceConfig,
    /// The base (host vehicle) motion.
    pub base_motion: BaseMotionConfig,
    /// The sensors.
    pub sensors: SensorConfig,
    /// The drive electronics.
    pub actuator: ActuatorConfig,
    /// Timing and model options.
    pub options: PlantOptions,
}

/// The non-[`Params`] keys of a plant's JSON form.
pub const PLANT_KEYS: [&str; 5] = ["disturbance", "base_motion", "sensors", "actuator", "options"];

impl PlantConfig {
    /// The nominal plant: the paper's gimbal, no disturbances, static base, default sensors.
    pub fn nominal() -> Self {
        Self::default()
    }

    /// Validate every part, naming the field.
    pub fn validate(&self) -> Result<()> {
        self.params.validate()?;
        self.disturbance.validate()?;
        self.base_motion.compile()?;
        let o = &self.options;
        if !(o.control_dt.is_finite() && (MIN_CONTROL_DT..=MAX_CONTROL_DT).contains(&o.control_dt)) {
            return Err(GimbalError::config(
                "options.control_dt",
                format!(
                    "must be in [{MIN_CONTROL_DT:e}, {MAX_CONTROL_DT}] s, got {}",
                    o.control_dt
                ),
            ));
        }
        if !(o.physics_dt.is_finite() && o.physics_dt > 0.0 && o.control_dt / o.physics_dt <= 1e5) {
            return Err(GimbalError::config(
                "options.physics_dt",
                "must be finite, > 0 s and at least control_dt / 1e5",
            ));
        }
        self.sensors.validate(o.control_dt)?;
        self.actuator.validate()
    }

    /// The flat JSON object.
    pub fn to_value(&self) -> Value {
        // Params is a struct, so its value is an object (an empty map on the impossible branch).
        let mut m = match crate::config::to_value(&self.params) {
            Value::Object(m) => m,
            _ => serde_json::Map::new(),
        };
        m.insert("disturbance".into(), crate::config::to_value(&self.disturbance));
        m.insert("base_motion".into(), crate::config::to_value(&self.base_motion));
        m.insert("sensors".into(), crate::config::to_value(&self.sensors));
        m.insert("actuator".into(), crate::config::to_value(&self.actuator));
        m.insert("options".into(), crate::config::to_value(&self.options));
        Value::Object(m)
    }

    /// The flat JSON string.
    pub fn to_json(&self) -> String {
        self.to_value().to_string()
    }

    /// Parse the flat JSON object (missing keys take their defaults); validates.
    pub fn from_value(v: &Value) -> Result<Self> {
        let Value::Object(m) = v else {
            return Err(GimbalError::config("plant", "must be a JSON object"));
        };
        require_object_shape(v, &Self::default().to_value(), "")?;
        let mut params = Map::new();
        let mut cfg = Self::default();
        for (k, val) in m {
            let s = val.to_string();
            let named = |e: GimbalError| match e {
                GimbalError::InvalidConfig { field, reason } if field == "json" => {
                    GimbalError::config(k.clone(), reason)
                }
                GimbalError::InvalidConfig { field, reason } => GimbalError::config(format!("{k}.{field}"), reason),
                e => e,
            };
            match k.as_str() {
                "disturbance" => cfg.disturbance = from_json_named(&s).map_err(named)?,
                "base_motion" => cfg.base_motion = from_json_named(&s).map_err(named)?,
                "sensors" => cfg.sensors = from_json_named(&s).map_err(named)?,
                "actuator" => cfg.actuator = from_json_named(&s).map_err(named)?,
                "options" => cfg.options = from_json_named(&s).map_err(named)?,
                _ => {
                    params.insert(k.clone(), val.clone());
                }
            }
        }
        cfg.params = from_json_named(&Value::Object(params).to_string())?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Parse the flat JSON string.
    pub fn from_json(s: &str) -> Result<Self> {
        let v = parse_json(s)?;
        Self::from_value(&v)
    }
}

/// Everything a step produces (all at the end of the step unless said otherwise).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Signals {
    /// Time, s.
    pub t: f64,
    /// True joint state.
    pub state: State,
    /// True joint accelerations at the end of the step (under the step's command), rad/s^2.
    pub qdd: Vec2,
    /// Motor currents, A.
    pub current: Vec2,
    /// The drive's output for the step's command (voltages, torque sent, saturation).
    pub drive: DriveOutput,
    /// Mean shaft torque over the step, N m.
    pub shaft_torque: Vec2,
    /// Disturbance torques, mean over the step, by component, N m (added to the drive).
    pub disturbance: DisturbanceTorques,
    /// The 10 reactions at the end of the step (when [`PlantOptions::reactions`]).
    pub reactions: Option<Reactions>,
    /// The base at the end of the step.
    pub base: BaseMotion,
    /// The sensors' reading at the end of the step.
    pub measured: Measurement,
    /// `delta_u` from the true state and acceleration, N m.
    pub delta_u_true: Vec2,
    /// `delta_u` from the encoders, the filtered gyro and its backward difference, N m.
    pub delta_u_measured: Vec2,
}

/// The real plant.
#[derive(Clone, Debug)]
pub struct Plant {
    /// What a step reads only off its usual path, boxed: it would otherwise sit in the env
    /// between the state a step does read (about 1.4 kB; ARCHITECTURE.md §6).
    cold: Box<Cold>,
    /// `cfg.disturbance`, `cfg.actuator` and `cfg.options.reactions`, which every step reads.
    pub(crate) disturbance: DisturbanceConfig,
    pub(crate) actuator: ActuatorConfig,
    pub(crate) reactions: bool,
    /// The residual's inverse model (the paper's, shared by every plant; or the plant's own
    /// detailed one).
    pub(crate) inverse: InverseRef,
    /// `profile.is_static()`, asked once.
    pub(crate) base_static: bool,
    pub(crate) motors: Motors,
    pub(crate) sensors: Sensors,
    pub(crate) x: State,
    pub(crate) current: Vec2,
    z: DisturbanceState,
    pub(crate) euler: Vec3,
    /// Physics substeps since the reset: the clock is [`Plant::time`], `substeps * h`, counted
    /// rather than accumulated, so that it does not drift by rounding and, with one substep per
    /// control period (the default), is exactly `k * control_dt` after `k` steps, the time the
    /// controllers and the env's baseline use.
    pub(crate) substeps: u64,
    pub(crate) n_sub: usize,
    /// The motors' exponentials for the physics step `control_dt / n_sub`.
    pub(crate) tables: StepTables,
    /// The reduced form of the plant's model at the end of the latest step (or reset), with the
    /// state and base it was evaluated at: the next step's first RK4 stage is at that state and
    /// base and reuses it instead of evaluating it again (bit for bit the same value).
    pub(crate) end_reduced: Option<(State, BaseMotion, Reduced)>,
    /// The residual's inverse model at the measured state of the latest step, with that state:
    /// a controller whose inverse model is the same (the Compensation task's PID) reuses it.
    pub(crate) ideal_at_measured: Option<(State, Reduced)>,
    /// The plant model's reduced form in closed form, where it applies (consistent formulation,
    /// an exactly symmetric pitch inertia): used at every evaluation whose base is static and
    /// level, instead of the Newton–Euler blocks ([`plant_reduced`]).
    pub(crate) closed: Option<ClosedForm>,
    pub(crate) signals: Signals,
}

/// The parts of a plant that a step reads only off its usual path (a static, level base with the
/// closed form, no reactions).
#[derive(Clone, Debug)]
struct Cold {
    /// The configuration (a step reads only the parts the plant keeps inline copies of).
    cfg: PlantConfig,
    /// The plant's rigid-body model: its Newton–Euler blocks serve where the closed form does not
    /// apply (a moving or tilted base) and for the reactions.
    model: Model,
    /// The base's motion profile (a static one is not asked again: `Plant::base_static`).
    profile: BaseProfile,
    /// The sensor-noise stream: a step draws from it only when the gyro is noisy.
    rng: ChaCha8Rng,
}

/// The reduced form of the plant's `model` at `x` under `base` (no friction: the plant adds the
/// joint friction to the disturbance torques): in closed form when `closed` is given and the
/// base is static and level, which equals the Newton–Euler reduced form to about 1e-16 relative
/// (`tests/closed_form.rs`), else through the Newton–Euler blocks (ARCHITECTURE.md §6).
#[inline]
fn plant_reduced(model: &Model, closed: Option<&ClosedForm>, x: &State, base: &BaseMotion) -> Result<Reduced> {
    reduced_by(model, closed_at(closed, base), x, base)
}

/// `closed` where `base` is static and level (where the closed form applies), else `None`.
#[inline]
fn closed_at<'a>(closed: Option<&'a ClosedForm>, base: &BaseMotion) -> Option<&'a ClosedForm> {
    closed.filter(|_| *base == BaseMotion::STATIC)
}

/// [`plant_reduced`] with its choice made: `closed_here` is [`closed_at`] of `base`.
#[inline]
fn reduced_by(model: &Model, closed_here: Option<&ClosedForm>, x: &State, base: &BaseMotion) -> Result<Reduced> {
    match closed_here {
        Some(cf) => cf.reduced(x),
        None => Reduced::new(model, x, base, &Vec2::zeros()),
    }
}

impl Plant {
    /// Build the plant of `cfg` (validated); sensor noise is drawn from `noise_seed`.
    /// The inverse model of the residual uses the paper's nominal parameters.
    pub fn new(cfg: PlantConfig, noise_seed: [u8; 32]) -> Result<Self> {
        cfg.validate()?;
        Self::from_validated(cfg, noise_seed)
    }

    /// [`Plant::new`] for a configuration that has passed [`PlantConfig::validate`] (a sampled
    /// plant is validated by the sampler; validating again would repeat the eigen-decompositions
    /// of its inertia tensors at every reset).
    pub(crate) fn from_validated(cfg: PlantConfig, noise_seed: [u8; 32]) -> Result<Self> {
        let mut p = Self::built(cfg, noise_seed)?;
        p.reset(State::default())?;
        Ok(p)
    }

    /// `from_validated(cfg, noise_seed)` followed by `reset(x0)`, bit for bit, without the
    /// dynamics of the first reset at rest: of it only the sensors' start-up sample stays (its
    /// noise draws advance the noise stream), and that is all this repeats. (A reset's cost is
    /// that of a few env-steps; this saves one of its two reduced forms.)
    pub(crate) fn from_validated_at(cfg: PlantConfig, noise_seed: [u8; 32], x0: State) -> Result<Self> {
        let mut p = Self::built(cfg, noise_seed)?;
        let rest = State::default();
        let base = base_at(&p.cold.profile, p.cold.profile.euler321, 0.0);
        p.sensors.reset(&rest, &base.omega, &mut p.cold.rng);
        p.reset(x0)?;
        Ok(p)
    }

    /// The plant of `cfg`, not yet reset (its signals and sensors hold nothing yet).
    fn built(cfg: PlantConfig, noise_seed: [u8; 32]) -> Result<Self> {
        let model = Model::from_validated(&cfg.params, cfg.options.model);
        let inverse = InverseRef::new(
            cfg.options.residual_model,
            &cfg.params,
            [cfg.disturbance.friction.yaw, cfg.disturbance.friction.pitch],
        )?;
        let profile = cfg.base_motion.compile()?;
        let motors = Motors {
            params: [cfg.params.motor_yaw, cfg.params.motor_pitch],
            current_model: cfg.actuator.current_model,
        };
        let sensors = Sensors::new(&cfg.sensors, cfg.options.control_dt)?;
        let n_sub = ((cfg.options.control_dt / cfg.options.physics_dt) - 1e-9)
            .ceil()
            .max(1.0) as usize;
        let tables = motors.tables(cfg.options.control_dt / n_sub as f64);
        let closed = ClosedForm::new(&model).filter(|_| model.j_m == model.j_m.transpose());
        let p = Self {
            euler: profile.euler321,
            disturbance: cfg.disturbance.clone(),
            actuator: cfg.actuator.clone(),
            reactions: cfg.options.reactions,
            inverse,
            base_static: profile.is_static(),
            cold: Box::new(Cold {
                cfg,
                model,
                profile,
                rng: ChaCha8Rng::from_seed(noise_seed),
            }),
            motors,
            sensors,
            x: State::default(),
            current: Vec2::zeros(),
            z: DisturbanceState::default(),
            substeps: 0,
            n_sub,
            tables,
            end_reduced: None,
            ideal_at_measured: None,
            closed,
            signals: Signals::default(),
        };
        Ok(p)
    }

    /// The configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.cold.cfg
    }

    /// The inverse model of the residual.
    pub fn inverse_model(&self) -> &InverseModel {
        &self.inverse
    }

    /// Restart at t = 0 from `x0` (zero currents, relaxed disturbance states, base at its initial
    /// attitude). The sensor-noise stream continues. An error leaves the plant as it was.
    pub fn reset(&mut self, x0: State) -> Result<&Signals> {
        let r = self.restart(x0, self.cold.rng.clone())?;
        self.apply_restart(&r);
        Ok(&self.signals)
    }

    /// The signals of the latest step (or reset).
    pub fn signals(&self) -> &Signals {
        &self.signals
    }

    /// The residual inverse model's reduced form at the measured state of the latest step (see
    /// [`Plant::inverse_model`]), with that state; `None` after a reset or for the simple model.
    pub fn ideal_at_measured(&self) -> Option<&(State, Reduced)> {
        self.ideal_at_measured.as_ref()
    }

    /// The plant's clock, s (see `substeps`).
    #[inline]
    fn time(&self) -> f64 {
        self.substeps as f64 * self.tables.h()
    }

    /// Hint the caches to fetch what the plant's step reads behind pointers (the plant itself
    /// lies inline in its env; crate::prefetch).
    #[inline(always)]
    pub(crate) fn prefetch_heap(&self) {
        self.sensors.prefetch_heap();
        if self.sensors.is_noisy() {
            crate::prefetch::prefetch(&self.cold.rng);
        }
    }

    /// Advance one control period under `command` (V or N m per the actuator's [`Actuation`]).
    pub fn step(&mut self, command: &Vec2) -> Result<&Signals> {
        if !command.iter().all(|v| v.is_finite()) {
            return Err(GimbalError::non_finite("command"));
        }
        let h = self.tables.h();
        let rates_true = [self.x.psi_dot, self.x.theta_dot];
        let drive = self
            .actuator
            .drive(&self.motors.params, command, &self.sensors.last().rates, &rates_true);
        let drive_kind = match self.actuator.actuation {
            Actuation::IdealTorque => Drive::Torque(drive.torque),
            _ => Drive::Voltage(drive.voltage),
        };
        let mut shaft = Vec2::zeros();
        let mut dist_mean = DisturbanceTorques::default();
        // (set by every substep; there is at least one)
        let mut base_end = BaseMotion::STATIC;
        for _ in 0..self.n_sub {
            let t0 = self.time();
            let bases = if self.base_static {
                // `stage_bases` of a static profile, without asking the profile again
                [BaseMotion {
                    euler321: self.euler,
                    ..BaseMotion::STATIC
                }; 3]
            } else {
                stage_bases(&self.cold.profile, self.euler, t0, h)?
            };
            let (z0, x0) = (self.z, self.x);
            let weights = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];
            let mut call = 0;
            let mut sub_dist = DisturbanceTorques::default();
            let (model, dist_cfg) = (&self.cold.model, &self.disturbance);
            let closed = if self.base_static {
                // the three stage bases are one
                [closed_at(self.closed.as_ref(), &bases[0]); 3]
            } else {
                bases.map(|b| closed_at(self.closed.as_ref(), &b))
            };
            let reuse = self.end_reduced.take();
            let dynamics = |ts: f64, xs: &State| -> Result<Stage> {
                let s = ts - t0;
                // RK4 calls this at the start, twice at the midpoint and at the end of the step,
                // in that order: the stage base of each call
                let idx = [0, 1, 1, 2][call.min(3)];
                let d = dist_cfg.torques(xs, &z0, s);
                sub_dist.axpy(weights[call.min(3)], &d);
                call += 1;
                // (only the first stage can be at the state and base of the end of the last step)
                let reused = match &reuse {
                    Some((x, b, r)) if call == 1 && x == xs && *b == bases[idx] => Some(*r),
                    _ => None,
                };
                let reduced = match reused {
                    Some(r) => r,
                    None => reduced_by(model, closed[idx], xs, &bases[idx])?,
                };
                Ok(Stage {
                    reduced,
                    disturbance: d.total(),
                })
            };
            let rep = rk4_step_tabled(
                &mut self.x,
                &mut self.current,
                &drive_kind,
                &self.motors,
                t0,
                &self.tables,
                dynamics,
            )?;
            shaft += rep.mean_torque / self.n_sub as f64;
            dist_mean.axpy(1.0 / self.n_sub as f64, &sub_dist);
            self.z = self.disturbance.advance(&z0, &x0, &self.x, h);
            self.euler = bases[2].euler321;
            self.substeps += 1;
            base_end = bases[2];
        }
        let x = self.x;
        if !x.is_finite() || x.psi_dot.abs() > DIVERGENCE_RATE || x.theta_dot.abs() > DIVERGENCE_RATE {
            return Err(GimbalError::non_finite(format!(
                "plant state (diverged: {:?})",
                x.to_array()
            )));
        }
        // the true acceleration at the end of the step, under this step's drive
        let shaft_end = match drive_kind {
            Drive::Torque(t) => t,
            Drive::Voltage(_) => Vec2::new(
                motor::shaft_torque(&self.motors.params[0], self.current.x, x.psi_dot),
                motor::shaft_torque(&self.motors.params[1], self.current.y, x.theta_dot),
            ),
        };
        let d_end = self.disturbance.torques(&x, &self.z, 0.0).total();
        // the true pitch angle's sine and cosine, for the reduced form, the gyro and the residual
        let pitch = SinCos::of(x.theta);
        let (qdd, reactions) = if self.reactions {
            let (q, r) = System::new(&self.cold.model, &x, &base_end, &(-d_end)).forward(&shaft_end)?;
            (q, Some(r))
        } else {
            let red = match closed_at(self.closed.as_ref(), &base_end) {
                Some(cf) => cf.reduced_with(&x, pitch)?,
                None => reduced_by(&self.cold.model, None, &x, &base_end)?,
            };
            self.end_reduced = Some((x, base_end, red));
            (red.accelerations(&(shaft_end + d_end))?, None)
        };
        let (measured, measured_pitch) = self.sensors.sample_with(&x, pitch, &base_end.omega, &mut self.cold.rng);
        let delta_u_true = self.inverse.residual_with(&x, pitch, &qdd, &drive.torque)?;
        let x_meas = State {
            psi: measured.angles[0],
            psi_dot: measured.rates[0],
            theta: measured.angles[1],
            theta_dot: measured.rates[1],
        };
        let qdd_meas = Vec2::new(measured.acc[0], measured.acc[1]);
        let delta_u_measured = match self.inverse.reduced_at_with(&x_meas, measured_pitch)? {
            Some(red) => {
                self.ideal_at_measured = Some((x_meas, red));
                red.torques(&qdd_meas) - drive.torque
            }
            None => {
                self.ideal_at_measured = None;
                self.inverse.residual(&x_meas, &qdd_meas, &drive.torque)?
            }
        };
        self.signals = Signals {
            t: self.time(),
            state: x,
            qdd,
            current: self.current,
            drive,
            shaft_torque: shaft,
            disturbance: dist_mean,
            reactions,
            base: base_end,
            measured,
            delta_u_true,
            delta_u_measured,
        };
        Ok(&self.signals)
    }

    /// The base's body rates at time `t` (s).
    pub fn base_omega(&self, t: f64) -> Vec3 {
        self.cold.profile.omega(t)
    }
}

#[cfg(test)]
mod tests;
