//! The observations: each task's layout as data ([`layout`], [`PRIVILEGED`]), from which the
//! observation sizes follow and against which the writer checks every block it writes, the
//! clipping bound, and the line-of-sight geometry of the Stabilization task.
//!
//! The tables in the Python environments' docstrings (`gimbal_gym.envs`) are checked against
//! this data (`tests/python/test_envs.py`), which `gimbal_gym._core.observation_layout` exports.

use super::config::{TaskConfig, TaskKind};
use crate::math::{c_base_from_inertial, rot2, rot3, Vec2, Vec3};
use crate::plant::Plant;
use crate::reference::RefSample;

/// One block of an observation: `size` consecutive entries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObsField {
    /// A short identifier.
    pub name: &'static str,
    /// Entries.
    pub size: usize,
    /// What one unit of the observation is (the entries are the quantity divided by it): `10
    /// rad/s` for a rate observed as `0.1 w`.
    pub unit: &'static str,
    /// What the entries are.
    pub description: &'static str,
}

const fn field(name: &'static str, size: usize, unit: &'static str, description: &'static str) -> ObsField {
    ObsField {
        name,
        size,
        unit,
        description,
    }
}

/// The Compensation task's observation.
pub const COMPENSATION: [ObsField; 8] = [
    field("reference_position", 2, "rad", "reference position az, el"),
    field("reference_velocity", 2, "10 rad/s", "reference velocity"),
    field("reference_acceleration", 2, "1000 rad/s^2", "reference acceleration"),
    field("encoder_angles", 2, "rad", "encoder angles"),
    field("gyro_joint_rates", 2, "10 rad/s", "gyro joint rates"),
    field("tracking_error", 2, "0.1 rad", "tracking error (reference - encoder)"),
    field("u_d", 2, "1", "`u_d / action_scale`"),
    field("previous_action", 2, "1", "previous action"),
];

/// The Tracking task's observation: Compensation's without `u_d`.
pub const TRACKING: [ObsField; 7] = [
    COMPENSATION[0],
    COMPENSATION[1],
    COMPENSATION[2],
    COMPENSATION[3],
    COMPENSATION[4],
    COMPENSATION[5],
    COMPENSATION[7],
];

/// The Stabilization task's observation.
pub const STABILIZATION: [ObsField; 6] = [
    field(
        "target_direction",
        2,
        "0.1 (a component of the unit vector: about 0.1 rad of pointing error)",
        "target direction in camera axes, y and z components",
    ),
    field("filtered_gyro", 3, "10 rad/s", "filtered gyro (pitch gimbal)"),
    COMPENSATION[3],
    COMPENSATION[4],
    field("base_rates", 3, "10 rad/s", "base body rates"),
    COMPENSATION[7],
];

/// The privileged entries appended with `privileged: true` (relative to the nominal plant).
pub const PRIVILEGED: [ObsField; 4] = [
    field("mass_scales", 2, "1", "mass scales - 1"),
    field("gm_offset", 3, "cm", "Gm offset"),
    field("paper_scale", 1, "1", "Eqn 18-19 scale"),
    field("coulomb_friction", 2, "0.1 N m", "Coulomb friction"),
];

/// The observation layout of `task` (without the privileged entries).
pub const fn layout(task: TaskKind) -> &'static [ObsField] {
    match task {
        TaskKind::Compensation => &COMPENSATION,
        TaskKind::Tracking => &TRACKING,
        TaskKind::Stabilization => &STABILIZATION,
    }
}

/// The entries of `fields`.
pub const fn size(fields: &[ObsField]) -> usize {
    let mut i = 0;
    let mut n = 0;
    while i < fields.len() {
        n += fields[i].size;
        i += 1;
    }
    n
}

/// The observation size of `task`.
pub const fn obs_dim(task: TaskKind, privileged: bool) -> usize {
    size(layout(task)) + if privileged { PRIVILEGED_DIM } else { 0 }
}

impl TaskKind {
    /// The observation size: the sizes of [`layout`] summed (here, not in `config.rs`, so that
    /// the task's configuration does not depend on its observation).
    pub fn obs_dim(self, privileged: bool) -> usize {
        obs_dim(self, privileged)
    }
}

/// Entries of the optional privileged observation.
pub const PRIVILEGED_DIM: usize = size(&PRIVILEGED);
/// Observations are clipped to `[-OBS_BOUND, OBS_BOUND]`.
pub const OBS_BOUND: f32 = 10.0;

const fn max_obs_dim() -> usize {
    let mut i = 0;
    let mut m = 0;
    while i < TaskKind::ALL.len() {
        let d = obs_dim(TaskKind::ALL[i], true);
        if d > m {
            m = d;
        }
        i += 1;
    }
    m
}

/// The largest observation of any task.
pub const MAX_OBS_DIM: usize = max_obs_dim();

/// Writes the blocks of a layout in order straight into an env's `f32` observation, each value
/// converted by [`obs_value`] as it is put; in debug builds each block is checked against the
/// layout's name and size.
#[derive(Debug)]
pub(super) struct ObsWriter<'a> {
    out: &'a mut [f32],
    n: usize,
    layout: &'static [ObsField],
    privileged: &'static [ObsField],
    /// Blocks written.
    k: usize,
}

/// An observation entry: `v` as `f32`, clipped to [`OBS_BOUND`]; 0 where it is not finite (as
/// `f32`).
#[inline]
fn obs_value(v: f64) -> f32 {
    let f = v as f32;
    if f.is_finite() {
        f.clamp(-OBS_BOUND, OBS_BOUND)
    } else {
        0.0
    }
}

impl<'a> ObsWriter<'a> {
    /// A writer of the blocks of `layout`, then those of `privileged` (possibly none), into
    /// `out` (the layouts' size; entries past its end are dropped).
    pub(super) fn new(out: &'a mut [f32], layout: &'static [ObsField], privileged: &'static [ObsField]) -> Self {
        Self {
            out,
            n: 0,
            layout,
            privileged,
            k: 0,
        }
    }

    fn next_field(&self) -> Option<&'static ObsField> {
        let (layout, privileged) = (self.layout, self.privileged);
        layout
            .get(self.k)
            .or_else(|| privileged.get(self.k.wrapping_sub(layout.len())))
    }

    /// Write the block `name` (the layout's next one).
    #[inline]
    pub(super) fn put(&mut self, name: &str, v: &[f64]) {
        debug_assert!(
            self.next_field().is_some_and(|f| f.name == name && f.size == v.len()),
            "observation block {name} ({} entries) is not the layout's next, {:?}",
            v.len(),
            self.next_field()
        );
        if let Some(dst) = self.out.get_mut(self.n..self.n + v.len()) {
            for (d, x) in dst.iter_mut().zip(v) {
                *d = obs_value(*x);
            }
        }
        self.n += v.len();
        self.k += 1;
    }

    /// The number of entries written; in debug builds, checks that every block of the layout
    /// was.
    pub(super) fn finish(self) -> usize {
        debug_assert!(
            self.next_field().is_none(),
            "observation block {:?} not written",
            self.next_field()
        );
        self.n
    }
}

/// The target direction `target_o` (inertial axes) in the camera's axes (`m`), for the base
/// attitude `euler321` and the joint angles `psi`, `theta`.
pub(super) fn line_of_sight_in_m(euler321: &Vec3, psi: f64, theta: f64, target_o: &Vec3) -> Vec3 {
    rot2(-theta) * (rot3(-psi) * (c_base_from_inertial(euler321) * target_o))
}

/// What an observation is computed from.
pub(super) struct ObsInputs<'a> {
    pub cfg: &'a TaskConfig,
    pub plant: &'a Plant,
    /// The reference at the plant's time.
    pub reference: [RefSample; 2],
    pub los_target: &'a Vec3,
    pub u_d: &'a Vec2,
    pub scale: &'a [f64; 2],
    pub prev_action: &'a [f64; 2],
}

/// Write the observation of `x` into `obs` (clipped to [`OBS_BOUND`], non-finite entries 0).
pub(super) fn write(x: &ObsInputs<'_>, obs: &mut [f32]) {
    let r = x.reference;
    let s = x.plant.signals();
    let m = &s.measured;
    let task = x.cfg.task;
    let mut o = ObsWriter::new(obs, layout(task), if x.cfg.privileged { &PRIVILEGED } else { &[] });
    match task {
        TaskKind::Stabilization => {
            let l = line_of_sight_in_m(&s.base.euler321, m.angles[0], m.angles[1], x.los_target);
            o.put("target_direction", &[10.0 * l.y, 10.0 * l.z]);
            o.put("filtered_gyro", &[0.1 * m.gyro.x, 0.1 * m.gyro.y, 0.1 * m.gyro.z]);
            o.put("encoder_angles", &m.angles);
            o.put("gyro_joint_rates", &[0.1 * m.rates[0], 0.1 * m.rates[1]]);
            o.put(
                "base_rates",
                &[0.1 * s.base.omega.x, 0.1 * s.base.omega.y, 0.1 * s.base.omega.z],
            );
        }
        _ => {
            o.put("reference_position", &[r[0].pos, r[1].pos]);
            o.put("reference_velocity", &[0.1 * r[0].vel, 0.1 * r[1].vel]);
            o.put("reference_acceleration", &[1e-3 * r[0].acc, 1e-3 * r[1].acc]);
            o.put("encoder_angles", &m.angles);
            o.put("gyro_joint_rates", &[0.1 * m.rates[0], 0.1 * m.rates[1]]);
            o.put(
                "tracking_error",
                &[10.0 * (r[0].pos - m.angles[0]), 10.0 * (r[1].pos - m.angles[1])],
            );
            if task == TaskKind::Compensation {
                o.put("u_d", &[x.u_d.x / x.scale[0], x.u_d.y / x.scale[1]]);
            }
        }
    }
    o.put("previous_action", x.prev_action);
    if x.cfg.privileged {
        let c = x.plant.config();
        let nominal = &x.cfg.randomization.nominal;
        let dg = |k: usize| 100.0 * (c.params.r_Gm_m[k] - nominal.params.r_Gm_m[k]);
        let coulomb = |f: &crate::plant::disturbance::Friction| match f {
            crate::plant::disturbance::Friction::Static { curve, .. }
            | crate::plant::disturbance::Friction::Lugre { curve, .. } => 10.0 * curve.coulomb,
            crate::plant::disturbance::Friction::None => 0.0,
        };
        o.put(
            "mass_scales",
            &[
                c.params.m_a / nominal.params.m_a - 1.0,
                c.params.m_m / nominal.params.m_m - 1.0,
            ],
        );
        o.put("gm_offset", &[dg(0), dg(1), dg(2)]);
        o.put("paper_scale", &[c.disturbance.paper_scale]);
        o.put(
            "coulomb_friction",
            &[
                coulomb(&c.disturbance.friction.yaw),
                coulomb(&c.disturbance.friction.pitch),
            ],
        );
    }
    o.finish();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_layouts_give_the_documented_sizes() {
        assert_eq!(obs_dim(TaskKind::Compensation, false), 16);
        assert_eq!(obs_dim(TaskKind::Tracking, false), 14);
        assert_eq!(obs_dim(TaskKind::Stabilization, false), 14);
        assert_eq!(PRIVILEGED_DIM, 8);
        assert_eq!(MAX_OBS_DIM, 24);
    }

    #[test]
    fn every_task_writes_its_layout_block_by_block() {
        // the writer checks each block against the layout in debug builds (the tests' profile)
        for task in TaskKind::ALL {
            for privileged in [false, true] {
                let cfg = TaskConfig {
                    privileged,
                    episode_steps: 5,
                    ..TaskConfig::for_task(task)
                };
                let mut env = crate::task::Env::new(cfg, 0).unwrap();
                env.reset(Some(3)).unwrap();
                env.step([0.2, -0.1]).unwrap();
                assert_eq!(env.obs().len(), obs_dim(task, privileged));
                assert!(env.obs().iter().all(|v| v.is_finite() && v.abs() <= OBS_BOUND));
            }
        }
    }
}
