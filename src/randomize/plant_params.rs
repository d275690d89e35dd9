//! A sampled plant's parameters as numbers: every quantity a [`super::RandomizationSpec`] can
//! randomize, one table ([`PLANT_PARAMS`]: name, unit, meaning), read from a plant ([`read`]) and
//! set on one ([`apply`]). The envs report them at reset (`plant_params`, float64 `(num_envs,
//! K)`) and take them as a reset option (`options={"plant_params": P}`), so that a
//! domain-randomization study can regress on them or choose them per env.
//!
//! The values are the plant's own, in SI units (a mass in kg, not the spec's scale factor; a
//! CoG position, not its offset from the nominal one). A part the plant does not have reads as
//! NaN: friction parameters of a joint without friction, LuGre's `sigma0`/`sigma1` of the static
//! curve, a cable that is not there, band-limited base motion on a base that moves otherwise.
//!
//! Setting: NaN keeps the sampled value (so an all-NaN row is exactly the unset reset); a value
//! replaces it after sampling. A value is checked as a spec's draws are (scale factors on
//! masses and motor constants within [`super::MIN_SCALE`]..[`super::MAX_SCALE`] of the spec's
//! nominal plant, positions within [`MAX_LENGTH`], magnitudes signed as the spec requires, gyro
//! values within [`MAX_GYRO_RATE`]) and the plant it makes is validated as every sample is
//! (physical inertias, stiction at least the Coulomb torque, ...); an error names the env, the
//! parameter and the value. A part the plant does not have cannot be set (its NaN is accepted).

use crate::error::{GimbalError, Result};
use crate::model::params::{MAX_INERTIA, MAX_LENGTH};
use crate::plant::base_motion::Signal3;
use crate::plant::disturbance::{Friction, Stribeck};
use crate::plant::sensors::MAX_GYRO_RATE;
use crate::plant::PlantConfig;

use super::{MAX_SCALE, MIN_SCALE};

/// What a set value must satisfy before the plant it makes is validated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Check {
    /// Finite.
    Finite,
    /// Finite and >= 0.
    NonNegative,
    /// Finite and > 0.
    Positive,
    /// A factor in [`MIN_SCALE`, `MAX_SCALE`] on the nominal plant's value (as a spec's scales).
    Scale,
    /// A position entry: within [`MAX_LENGTH`] m.
    Length,
    /// An inertia-tensor entry: within [`MAX_INERTIA`] kg m^2.
    Inertia,
    /// A gyro noise: in [0, [`MAX_GYRO_RATE`]].
    GyroNoise,
    /// A gyro bias: within [`MAX_GYRO_RATE`].
    GyroBias,
}

/// One plant parameter.
#[derive(Clone, Copy, Debug)]
pub struct PlantParam {
    /// The name (`env.plant_param_names`).
    pub name: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// What it is.
    pub doc: &'static str,
    /// Where it lives in the plant JSON (a validation error of that part names this parameter).
    path: &'static str,
    /// The part a plant may lack ("" where every plant has it).
    part: &'static str,
    check: Check,
    get: fn(&PlantConfig) -> Option<f64>,
    /// Set the value; false where the plant lacks the part.
    set: fn(&mut PlantConfig, f64) -> bool,
}

/// A parameter named `$name` in `$unit`, checked by `$check`, at `$path` of the plant JSON, of
/// the part `$part` a plant may lack ("" where every plant has it), read by `$get` and set by
/// `$set` (false where the plant lacks the part).
macro_rules! param {
    ($name:expr, $unit:expr, $check:ident, $path:expr, $part:expr, $doc:expr, $get:expr, $set:expr) => {
        PlantParam {
            name: $name,
            unit: $unit,
            doc: $doc,
            path: $path,
            part: $part,
            check: Check::$check,
            get: $get,
            set: $set,
        }
    };
}

/// A parameter of a part a plant may lack: `$find(&c.place)` / `$find_mut` give the part (`None`
/// where the plant lacks it), and `$s => $value` the value in it.
macro_rules! part {
    ($name:literal, $unit:literal, $check:ident, $path:expr, $part:expr, $doc:literal,
     $find:path, $find_mut:path, [$($place:tt)+], $s:ident => $value:expr) => {
        param!(
            $name,
            $unit,
            $check,
            $path,
            $part,
            $doc,
            |c: &PlantConfig| $find(&c.$($place)+).map(|$s| $value),
            |c: &mut PlantConfig, v: f64| $find_mut(&mut c.$($place)+).map(|$s| $value = v).is_some()
        )
    };
}

/// A parameter every plant has, at the place `$c => place`.
macro_rules! plain {
    ($name:literal, $unit:literal, $check:ident, $path:literal, $doc:literal, $c:ident => $place:expr) => {
        param!(
            $name,
            $unit,
            $check,
            $path,
            "",
            $doc,
            |$c: &PlantConfig| Some($place),
            |$c: &mut PlantConfig, v: f64| {
                $place = v;
                true
            }
        )
    };
}

/// An off-diagonal inertia entry `[r][c]`, set symmetrically.
macro_rules! product {
    ($name:literal, $j:ident, $r:literal, $col:literal, $doc:literal) => {
        param!(
            $name,
            "kg m^2",
            Inertia,
            stringify!($j),
            "",
            $doc,
            |c: &PlantConfig| Some(c.params.$j[$r][$col]),
            |c: &mut PlantConfig, v: f64| {
                c.params.$j[$r][$col] = v;
                c.params.$j[$col][$r] = v;
                true
            }
        )
    };
}

fn curve(f: &Friction) -> Option<&Stribeck> {
    match f {
        Friction::Static { curve, .. } | Friction::Lugre { curve, .. } => Some(curve),
        Friction::None => None,
    }
}

fn curve_mut(f: &mut Friction) -> Option<&mut Stribeck> {
    match f {
        Friction::Static { curve, .. } | Friction::Lugre { curve, .. } => Some(curve),
        Friction::None => None,
    }
}

/// A parameter of joint `$axis`'s friction curve.
macro_rules! friction {
    ($name:literal, $unit:literal, $check:ident, $axis:ident, $k:ident, $doc:literal) => {
        part!(
            $name,
            $unit,
            $check,
            concat!("disturbance.friction.", stringify!($axis)),
            concat!("friction on the ", stringify!($axis), " joint"),
            $doc,
            curve,
            curve_mut,
            [disturbance.friction.$axis],
            s => s.$k
        )
    };
}

/// A LuGre parameter of joint `$axis`.
macro_rules! lugre {
    ($name:literal, $unit:literal, $check:ident, $axis:ident, $k:ident, $doc:literal) => {
        param!(
            $name,
            $unit,
            $check,
            concat!("disturbance.friction.", stringify!($axis)),
            concat!("LuGre friction on the ", stringify!($axis), " joint"),
            $doc,
            |c: &PlantConfig| match &c.disturbance.friction.$axis {
                Friction::Lugre { $k, .. } => Some(*$k),
                _ => None,
            },
            |c: &mut PlantConfig, v: f64| match &mut c.disturbance.friction.$axis {
                Friction::Lugre { $k, .. } => {
                    *$k = v;
                    true
                }
                _ => false,
            }
        )
    };
}

/// A parameter of joint `$axis`'s cable.
macro_rules! cable {
    ($name:literal, $unit:literal, $check:ident, $axis:ident, $k:ident, $doc:literal) => {
        part!(
            $name,
            $unit,
            $check,
            concat!("disturbance.cable.", stringify!($axis)),
            concat!("cable on the ", stringify!($axis), " joint"),
            $doc,
            Option::as_ref,
            Option::as_mut,
            [disturbance.cable.$axis],
            k => k.$k
        )
    };
}

fn band_rms(s: &Signal3) -> Option<&[f64; 3]> {
    match s {
        Signal3::BandLimited { rms, .. } => Some(rms),
        _ => None,
    }
}

fn band_rms_mut(s: &mut Signal3) -> Option<&mut [f64; 3]> {
    match s {
        Signal3::BandLimited { rms, .. } => Some(rms),
        _ => None,
    }
}

/// Component `$i` of the RMS of the band-limited base signal `$signal` (`rate` or `acc`).
macro_rules! band {
    ($name:literal, $unit:literal, $signal:ident, $i:literal, $doc:literal) => {
        part!(
            $name,
            $unit,
            NonNegative,
            concat!("base_motion.", stringify!($signal)),
            concat!("band-limited base ", stringify!($signal), " (`base_motion.kind` band_limited)"),
            $doc,
            band_rms,
            band_rms_mut,
            [base_motion.$signal],
            r => r[$i]
        )
    };
}

/// The number of plant parameters.
pub const N_PLANT_PARAMS: usize = 66;

/// The plant parameters, in the order of the `plant_params` columns.
#[rustfmt::skip]
pub const PLANT_PARAMS: [PlantParam; N_PLANT_PARAMS] = [
    plain!("m_a", "kg", Scale, "m_a", "Mass of the yaw gimbal (spec: `params.mass_scale`).", c => c.params.m_a),
    plain!("m_m", "kg", Scale, "m_m", "Mass of the pitch gimbal with the payload (`params.mass_scale`).", c => c.params.m_m),
    plain!("r_Ga_a_x", "m", Length, "r_Ga_a", "CoG of the yaw gimbal from the yaw joint, x (yaw axes; `params.cog_offset`).", c => c.params.r_Ga_a[0]),
    plain!("r_Ga_a_y", "m", Length, "r_Ga_a", "CoG of the yaw gimbal, y.", c => c.params.r_Ga_a[1]),
    plain!("r_Ga_a_z", "m", Length, "r_Ga_a", "CoG of the yaw gimbal, z.", c => c.params.r_Ga_a[2]),
    plain!("r_Gm_m_x", "m", Length, "r_Gm_m", "CoG of the pitch gimbal from the pitch joint, x (pitch axes; `params.cog_offset`).", c => c.params.r_Gm_m[0]),
    plain!("r_Gm_m_y", "m", Length, "r_Gm_m", "CoG of the pitch gimbal, y.", c => c.params.r_Gm_m[1]),
    plain!("r_Gm_m_z", "m", Length, "r_Gm_m", "CoG of the pitch gimbal, z.", c => c.params.r_Gm_m[2]),
    plain!("r_m_a_x", "m", Length, "r_m_a", "Pitch joint from the yaw joint, x (yaw axes; the axis offset, `params.axis_offset`).", c => c.params.r_m_a[0]),
    plain!("r_m_a_y", "m", Length, "r_m_a", "Pitch joint from the yaw joint, y.", c => c.params.r_m_a[1]),
    plain!("r_m_a_z", "m", Length, "r_m_a", "Pitch joint from the yaw joint, z.", c => c.params.r_m_a[2]),
    plain!("J_a_xx", "kg m^2", Inertia, "J_a", "Inertia of the yaw gimbal about its CoG, xx (`params.inertia_scale`, `inertia_tilt`).", c => c.params.J_a[0][0]),
    plain!("J_a_yy", "kg m^2", Inertia, "J_a", "Inertia of the yaw gimbal, yy.", c => c.params.J_a[1][1]),
    plain!("J_a_zz", "kg m^2", Inertia, "J_a", "Inertia of the yaw gimbal, zz.", c => c.params.J_a[2][2]),
    product!("J_a_xy", J_a, 0, 1, "Inertia of the yaw gimbal, xy (= yx; signed entry of the tensor)."),
    product!("J_a_xz", J_a, 0, 2, "Inertia of the yaw gimbal, xz (= zx)."),
    product!("J_a_yz", J_a, 1, 2, "Inertia of the yaw gimbal, yz (= zy)."),
    plain!("J_m_xx", "kg m^2", Inertia, "J_m", "Inertia of the pitch gimbal about its CoG, xx.", c => c.params.J_m[0][0]),
    plain!("J_m_yy", "kg m^2", Inertia, "J_m", "Inertia of the pitch gimbal, yy.", c => c.params.J_m[1][1]),
    plain!("J_m_zz", "kg m^2", Inertia, "J_m", "Inertia of the pitch gimbal, zz.", c => c.params.J_m[2][2]),
    product!("J_m_xy", J_m, 0, 1, "Inertia of the pitch gimbal, xy (= yx)."),
    product!("J_m_xz", J_m, 0, 2, "Inertia of the pitch gimbal, xz (= zx)."),
    product!("J_m_yz", J_m, 1, 2, "Inertia of the pitch gimbal, yz (= zy)."),
    plain!("motor_yaw_Kt", "N m/A", Scale, "motor_yaw.Kt", "Torque constant of the yaw motor (`params.motor_scale`).", c => c.params.motor_yaw.kt),
    plain!("motor_yaw_Kb", "V s/rad", Scale, "motor_yaw.Kb", "Back-EMF constant of the yaw motor.", c => c.params.motor_yaw.kb),
    plain!("motor_yaw_R", "ohm", Scale, "motor_yaw.R", "Winding resistance of the yaw motor.", c => c.params.motor_yaw.r),
    plain!("motor_yaw_L", "H", Scale, "motor_yaw.L", "Winding inductance of the yaw motor.", c => c.params.motor_yaw.l),
    plain!("motor_yaw_b", "N m s/rad", NonNegative, "motor_yaw.b", "Viscous friction of the yaw motor.", c => c.params.motor_yaw.b),
    plain!("motor_pitch_Kt", "N m/A", Scale, "motor_pitch.Kt", "Torque constant of the pitch motor.", c => c.params.motor_pitch.kt),
    plain!("motor_pitch_Kb", "V s/rad", Scale, "motor_pitch.Kb", "Back-EMF constant of the pitch motor.", c => c.params.motor_pitch.kb),
    plain!("motor_pitch_R", "ohm", Scale, "motor_pitch.R", "Winding resistance of the pitch motor.", c => c.params.motor_pitch.r),
    plain!("motor_pitch_L", "H", Scale, "motor_pitch.L", "Winding inductance of the pitch motor.", c => c.params.motor_pitch.l),
    plain!("motor_pitch_b", "N m s/rad", NonNegative, "motor_pitch.b", "Viscous friction of the pitch motor.", c => c.params.motor_pitch.b),
    plain!("paper_scale", "1", Finite, "disturbance.paper_scale", "Scale of the paper's Eqns 18-19 (`disturbance.paper_scale`).", c => c.disturbance.paper_scale),
    friction!("friction_yaw_viscous", "N m s/rad", NonNegative, yaw, viscous, "Viscous friction of the yaw joint (`disturbance.viscous`)."),
    friction!("friction_yaw_coulomb", "N m", NonNegative, yaw, coulomb, "Coulomb friction torque of the yaw joint (`disturbance.coulomb`)."),
    friction!("friction_yaw_stiction", "N m", NonNegative, yaw, stiction, "Breakaway torque of the yaw joint, >= the Coulomb torque (`disturbance.stiction_ratio`)."),
    friction!("friction_yaw_stribeck_velocity", "rad/s", Positive, yaw, stribeck_velocity, "Stribeck velocity of the yaw joint (`disturbance.stribeck_velocity`)."),
    lugre!("friction_yaw_sigma0", "N m/rad", Positive, yaw, sigma0, "LuGre bristle stiffness of the yaw joint (`disturbance.sigma0`)."),
    lugre!("friction_yaw_sigma1", "N m s/rad", NonNegative, yaw, sigma1, "LuGre bristle damping of the yaw joint (`disturbance.sigma1`)."),
    friction!("friction_pitch_viscous", "N m s/rad", NonNegative, pitch, viscous, "Viscous friction of the pitch joint."),
    friction!("friction_pitch_coulomb", "N m", NonNegative, pitch, coulomb, "Coulomb friction torque of the pitch joint."),
    friction!("friction_pitch_stiction", "N m", NonNegative, pitch, stiction, "Breakaway torque of the pitch joint."),
    friction!("friction_pitch_stribeck_velocity", "rad/s", Positive, pitch, stribeck_velocity, "Stribeck velocity of the pitch joint."),
    lugre!("friction_pitch_sigma0", "N m/rad", Positive, pitch, sigma0, "LuGre bristle stiffness of the pitch joint."),
    lugre!("friction_pitch_sigma1", "N m s/rad", NonNegative, pitch, sigma1, "LuGre bristle damping of the pitch joint."),
    cable!("cable_yaw_stiffness", "N m/rad", NonNegative, yaw, stiffness, "Cable stiffness on the yaw joint (`disturbance.cable_stiffness`)."),
    cable!("cable_yaw_neutral", "rad", Finite, yaw, neutral, "Cable neutral angle on the yaw joint (`disturbance.cable_neutral`)."),
    cable!("cable_yaw_hysteresis", "N m", NonNegative, yaw, hysteresis, "Cable hysteresis torque on the yaw joint (`disturbance.cable_hysteresis`)."),
    cable!("cable_yaw_transition", "rad", Positive, yaw, transition, "Cable hysteresis transition angle on the yaw joint (`disturbance.cable_transition`)."),
    cable!("cable_pitch_stiffness", "N m/rad", NonNegative, pitch, stiffness, "Cable stiffness on the pitch joint."),
    cable!("cable_pitch_neutral", "rad", Finite, pitch, neutral, "Cable neutral angle on the pitch joint."),
    cable!("cable_pitch_hysteresis", "N m", NonNegative, pitch, hysteresis, "Cable hysteresis torque on the pitch joint."),
    cable!("cable_pitch_transition", "rad", Positive, pitch, transition, "Cable hysteresis transition angle on the pitch joint."),
    plain!("base_pitch", "rad", Finite, "base_motion.euler321", "Initial pitch of the base (3-2-1 Euler angle; `base_motion.tilt`).", c => c.base_motion.euler321[1]),
    plain!("base_roll", "rad", Finite, "base_motion.euler321", "Initial roll of the base (`base_motion.tilt`).", c => c.base_motion.euler321[2]),
    band!("base_rate_rms_p", "rad/s", rate, 0, "RMS body rate of the base about x (`base_motion.rate_rms`; Stabilization's own base motion too)."),
    band!("base_rate_rms_q", "rad/s", rate, 1, "RMS body rate of the base about y."),
    band!("base_rate_rms_r", "rad/s", rate, 2, "RMS body rate of the base about z."),
    band!("base_acc_rms_x", "m/s^2", acc, 0, "RMS CoG acceleration of the base along x (`base_motion.acc_rms`)."),
    band!("base_acc_rms_y", "m/s^2", acc, 1, "RMS CoG acceleration of the base along y."),
    band!("base_acc_rms_z", "m/s^2", acc, 2, "RMS CoG acceleration of the base along z."),
    plain!("gyro_noise", "rad/s", GyroNoise, "sensors.gyro_noise", "White noise of each gyro axis, standard deviation per sample (`sensors.gyro_noise`).", c => c.sensors.gyro_noise),
    plain!("gyro_bias_x", "rad/s", GyroBias, "sensors.gyro_bias", "Gyro bias about x (pitch-gimbal axes; `sensors.gyro_bias`).", c => c.sensors.gyro_bias[0]),
    plain!("gyro_bias_y", "rad/s", GyroBias, "sensors.gyro_bias", "Gyro bias about y.", c => c.sensors.gyro_bias[1]),
    plain!("gyro_bias_z", "rad/s", GyroBias, "sensors.gyro_bias", "Gyro bias about z.", c => c.sensors.gyro_bias[2]),
];

impl PlantParam {
    /// The value of `cfg` (`None`: the plant lacks the part).
    pub fn get(&self, cfg: &PlantConfig) -> Option<f64> {
        (self.get)(cfg)
    }

    /// Why `v` cannot be set, checked as a spec's draws are (`nominal`: the spec's nominal plant).
    fn refuse(&self, v: f64, nominal: &PlantConfig) -> Option<String> {
        if !v.is_finite() {
            return Some("must be finite (NaN keeps the sampled value)".into());
        }
        let bound = |ok: bool, what: String| (!ok).then_some(what);
        match self.check {
            Check::Finite => None,
            Check::NonNegative => bound(v >= 0.0, "must be >= 0".into()),
            Check::Positive => bound(v > 0.0, "must be > 0".into()),
            Check::Scale => {
                let n = self.get(nominal).unwrap_or(f64::NAN);
                let scale = v / n;
                bound(
                    (MIN_SCALE..=MAX_SCALE).contains(&scale),
                    format!(
                        "must be within a factor [{MIN_SCALE}, {MAX_SCALE}] of the nominal plant's {n} (a spec's scale bounds), got a factor {scale}"
                    ),
                )
            }
            Check::Length => bound(v.abs() <= MAX_LENGTH, format!("must be within {MAX_LENGTH} m")),
            Check::Inertia => bound(v.abs() <= MAX_INERTIA, format!("must be within {MAX_INERTIA} kg m^2")),
            Check::GyroNoise => bound(
                (0.0..=MAX_GYRO_RATE).contains(&v),
                format!("must be in [0, {MAX_GYRO_RATE}] rad/s"),
            ),
            Check::GyroBias => bound(
                v.abs() <= MAX_GYRO_RATE,
                format!("must be within {MAX_GYRO_RATE} rad/s"),
            ),
        }
    }
}

/// The names, in column order.
pub fn names() -> [&'static str; N_PLANT_PARAMS] {
    PLANT_PARAMS.map(|p| p.name)
}

/// The parameters of `cfg` into `out` (`N_PLANT_PARAMS` values; NaN for a part it lacks).
pub fn read(cfg: &PlantConfig, out: &mut [f64]) {
    for (v, p) in out.iter_mut().zip(&PLANT_PARAMS) {
        *v = p.get(cfg).unwrap_or(f64::NAN);
    }
}

/// Whether [`apply`] of `values` would change `cfg` or refuse it: an entry that is neither NaN
/// nor `cfg`'s own value (bitwise), or a row that is not `N_PLANT_PARAMS` long. False means
/// `apply` leaves `cfg` as it is (the cheap resets keep their shared plant then).
pub fn sets_any(cfg: &PlantConfig, values: &[f64]) -> bool {
    values.len() != N_PLANT_PARAMS
        || PLANT_PARAMS
            .iter()
            .zip(values)
            .any(|(p, &v)| !(v.is_nan() || p.get(cfg).is_some_and(|c| c.to_bits() == v.to_bits())))
}

/// A value as an error message writes it: plainly, or in exponent form when it is huge or tiny.
fn shown(v: f64) -> String {
    if v == 0.0 || (1e-6..1e16).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

fn error(env: u64, what: &str, reason: &str) -> GimbalError {
    GimbalError::config("plant_params", format!("env {env}, {what}: {reason}"))
}

/// Set the non-NaN entries of `values` (`N_PLANT_PARAMS`, in [`PLANT_PARAMS`]' order) on `cfg`,
/// the sampled plant of env `env` under a spec whose nominal plant is `nominal`, and validate the
/// result (see the module docs). An entry equal to the sampled value (bitwise) changes nothing.
/// On an error `cfg` may be partly changed; the caller drops it.
pub fn apply(cfg: &mut PlantConfig, values: &[f64], nominal: &PlantConfig, env: u64) -> Result<()> {
    if values.len() != N_PLANT_PARAMS {
        return Err(GimbalError::Shape {
            what: "plant_params".into(),
            expected: format!("{N_PLANT_PARAMS} values per env"),
            got: format!("{}", values.len()),
        });
    }
    let mut set = Vec::new();
    for (p, &v) in PLANT_PARAMS.iter().zip(values) {
        if v.is_nan() || p.get(cfg).is_some_and(|c| c.to_bits() == v.to_bits()) {
            continue;
        }
        let what = format!("`{}` = {}", p.name, shown(v));
        if let Some(reason) = p.refuse(v, nominal) {
            return Err(error(env, &what, &reason));
        }
        if !(p.set)(cfg, v) {
            return Err(error(
                env,
                &what,
                &format!("this plant has no {} to set (NaN leaves it as sampled)", p.part),
            ));
        }
        set.push((p, v));
    }
    if set.is_empty() {
        return Ok(());
    }
    cfg.validate().map_err(|e| {
        let reason = e.to_string();
        // the parameters set in the part the validation names (all that were set, if none)
        let field = match &e {
            GimbalError::InvalidConfig { field, .. } => field.as_str(),
            _ => "",
        };
        let named: Vec<&(&PlantParam, f64)> = set
            .iter()
            .filter(|(p, _)| !field.is_empty() && (field.starts_with(p.path) || p.path.starts_with(field)))
            .collect();
        let named = if named.is_empty() { set.iter().collect() } else { named };
        let what: Vec<String> = named
            .iter()
            .map(|(p, v)| format!("`{}` = {}", p.name, shown(*v)))
            .collect();
        error(
            env,
            &what.join(", "),
            &format!("the plant it makes is invalid: {reason}"),
        )
    })
}

/// The entries of `values` set on `cfg` (non-NaN, of a part the plant has), as errors name
/// them: ``"`name` = value"``.
pub fn set_values(cfg: &PlantConfig, values: &[f64]) -> Vec<String> {
    PLANT_PARAMS
        .iter()
        .zip(values)
        .filter(|(p, v)| !v.is_nan() && p.get(cfg).is_some())
        .map(|(p, v)| format!("`{}` = {}", p.name, shown(*v)))
        .collect()
}

/// The error of a reset whose plant, with the entries `set` ([`set_values`]) set, is not finite
/// at the start (`e`: values within their bounds, such as a stiffness of 1e306 N m/rad, whose
/// torques overflow): an invalid `plant_params` naming them, so that the caller learns which
/// option it was.
pub fn not_finite_at_start(set: &[String], env: u64, e: &GimbalError) -> GimbalError {
    error(
        env,
        &set.join(", "),
        &format!("the plant it makes is not finite at the start ({e})"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::randomize::RandomizationSpec;

    fn wide(env: u64) -> PlantConfig {
        RandomizationSpec::preset("wide").unwrap().sample(3, env, 0).unwrap()
    }

    #[test]
    fn the_names_are_unique_and_every_parameter_reads_and_sets() {
        let names = names();
        let mut sorted = names.to_vec();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), N_PLANT_PARAMS);
        // the wide preset's plants have every part but LuGre's bristles
        let cfg = wide(0);
        let mut row = [0.0; N_PLANT_PARAMS];
        read(&cfg, &mut row);
        for (p, v) in PLANT_PARAMS.iter().zip(row) {
            assert_eq!(v.is_nan(), p.name.contains("sigma"), "{}", p.name);
            let mut c = cfg.clone();
            if (p.set)(&mut c, 0.5) {
                assert_eq!(p.get(&c), Some(0.5), "{}", p.name);
            }
        }
    }

    #[test]
    fn nan_keeps_the_sample_and_values_are_set_exactly() {
        let nominal = PlantConfig::nominal();
        let mut cfg = wide(1);
        let before = cfg.clone();
        apply(&mut cfg, &[f64::NAN; N_PLANT_PARAMS], &nominal, 1).unwrap();
        assert_eq!(cfg, before);
        let mut row = [f64::NAN; N_PLANT_PARAMS];
        read(&cfg, &mut row);
        // the whole row read back changes nothing, bitwise
        apply(&mut cfg, &row, &nominal, 1).unwrap();
        assert_eq!(cfg, before);
        let mut want = [f64::NAN; N_PLANT_PARAMS];
        want[0] = 0.6; // m_a
        want[14] = 1e-6; // J_a_xy
        want[35] = 0.01; // friction_yaw_coulomb
        want[36] = 0.02; // its stiction
        apply(&mut cfg, &want, &nominal, 1).unwrap();
        assert_eq!(
            (cfg.params.m_a, cfg.params.J_a[0][1], cfg.params.J_a[1][0]),
            (0.6, 1e-6, 1e-6)
        );
        read(&cfg, &mut row);
        for (k, w) in want.iter().enumerate() {
            if !w.is_nan() {
                assert_eq!(row[k], *w);
            }
        }
    }

    #[test]
    fn bad_values_name_the_env_and_the_parameter() {
        let nominal = PlantConfig::nominal();
        let cases: [(usize, f64, &str); 6] = [
            (0, -1.0, "`m_a` = -1"),
            (0, 1e9, "factor"),
            (35, -0.1, "`friction_yaw_coulomb`"),
            (11, 1e9, "`J_a_xx`"),
            (62, 1e3, "`gyro_noise`"),
            (23, f64::INFINITY, "must be finite"),
        ];
        for (k, v, want) in cases {
            let mut values = [f64::NAN; N_PLANT_PARAMS];
            values[k] = v;
            let e = apply(&mut wide(2), &values, &nominal, 7).unwrap_err().to_string();
            assert!(
                e.contains("plant_params") && e.contains("env 7") && e.contains(want),
                "{e}"
            );
        }
        // a combination the plant's validation refuses names the parameters of that part
        let mut values = [f64::NAN; N_PLANT_PARAMS];
        values[35] = 0.05; // coulomb above the sampled stiction
        values[36] = 0.01;
        let e = apply(&mut wide(2), &values, &nominal, 7).unwrap_err().to_string();
        assert!(
            e.contains("friction_yaw_coulomb") && e.contains("friction_yaw_stiction") && e.contains("stiction"),
            "{e}"
        );
        let mut values = [f64::NAN; N_PLANT_PARAMS];
        values[11] = 1e-5; // J_a_xx far below the others: not a physical tensor
        let e = apply(&mut wide(2), &values, &nominal, 7).unwrap_err().to_string();
        assert!(e.contains("`J_a_xx` = 0.00001") && e.contains("invalid"), "{e}");
        // a part the plant lacks: the nominal plant has no friction
        let mut values = [f64::NAN; N_PLANT_PARAMS];
        values[35] = 0.01;
        let e = apply(&mut PlantConfig::nominal(), &values, &nominal, 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no friction on the yaw joint"), "{e}");
        assert!(apply(&mut PlantConfig::nominal(), &[0.0; 3], &nominal, 0).is_err());
    }
}
