//! Fixed-step integration of the mechanics (classic RK4) with the motor current handled exactly.
//!
//! The electrical time constants `L/R` are 0.47 ms (yaw) and 0.37 ms (pitch): far faster than the
//! mechanics, so an explicit method on the current would need steps of ~0.1 ms. Instead the
//! current is integrated *exactly* for the rate seen by each stage: at an RK4 stage `s` seconds
//! into the step, `i(s) = i_ss(w_s) + (i0 - i_ss(w_s)) exp(-s R / L)`, and the end-of-step current
//! is the exact solution for a rate moving linearly from the start to the end value
//! ([`crate::plant::motor::current_linear_rate`]). The quasi-static alternative sets
//! `i = (V - Kb w) / R` at every stage.
//!
//! ## Default physics step
//!
//! [`DEFAULT_PHYSICS_DT`] = 1 ms: one step per control period at 1 kHz. Convergence against a 10x
//! finer step (`tests/integrator.rs::physics_step_convergence`: 1 s open loop under the T2V
//! voltages of the ideal-inverse torques of a 5° sine (azimuth) / cosine (elevation) reference,
//! paper gimbal, consistent formulation, exact current):
//!
//! | reference | physics dt | max angle error (rad) | max rate error (rad/s) |
//! |-----------|-----------|-----------------------|------------------------|
//! | 5°@1 Hz   | 1.00 ms   | 2.48e-7               | 5.39e-7                |
//! | 5°@1 Hz   | 0.50 ms   | 2.69e-8               | 6.27e-8                |
//! | 5°@1 Hz   | 0.25 ms   | 3.26e-9               | 9.05e-9                |
//! | 5°@5 Hz   | 1.00 ms   | 1.31e-6               | 3.79e-6                |
//! | 5°@5 Hz   | 0.50 ms   | 1.50e-7               | 7.71e-7                |
//! | 5°@5 Hz   | 0.25 ms   | 1.85e-8               | 1.84e-7                |
//!
//! At 1 ms the error is below a seventieth of a 16-bit encoder count (9.6e-5 rad) and falls about
//! 8x per halving. (Sampling the current transient with RK4's stages alone gave 2.9e-5 rad at 1 ms
//! with first-order convergence; hence the exact transient quadrature of [`rk4_step`].)

use crate::error::{GimbalError, Result};
use crate::math::{State, Vec2};
use crate::model::reduced::Reduced;
use crate::model::MotorParams;
use crate::plant::motor;

/// The default physics step, s (see the module docs for the convergence figures).
pub const DEFAULT_PHYSICS_DT: f64 = 1e-3;

/// How the motor current is integrated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CurrentModel {
    /// Exact exponential solution of the current for the rate of each stage (the default).
    #[default]
    Exact,
    /// The current is always at its steady state `(V - Kb w) / R`.
    QuasiStatic,
}

impl CurrentModel {
    /// Parse `"exact"` or `"quasi_static"`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "exact" => Ok(Self::Exact),
            "quasi_static" => Ok(Self::QuasiStatic),
            other => Err(GimbalError::config(
                "current_model",
                format!("unknown current model {other:?}; expected \"exact\" or \"quasi_static\""),
            )),
        }
    }
}

/// What drives the joints over a step (held constant over it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// Ideal torque sources at the joints `[T_a, T_e]`, N m (the motors are bypassed).
    Torque(Vec2),
    /// Motor terminal voltages `[V_yaw, V_pitch]`, V.
    Voltage(Vec2),
}

/// The two motors `[yaw, pitch]` and how their currents are integrated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motors {
    /// Yaw and pitch motor parameters.
    pub params: [MotorParams; 2],
    /// Current integration.
    pub current_model: CurrentModel,
}

/// Exponential factors of one step (see [`Motors::exp_table`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ExpTable {
    pub(crate) e: [[f64; 3]; 2],
    pub(crate) phi: [[f64; 3]; 2],
}

/// Everything about a step of length `h` that depends only on the motors and `h` (the
/// exponentials of the exact current treatment), computed once by [`Motors::tables`] so that a
/// plant stepping at a fixed `h` evaluates no exponential per step. The values are those the
/// per-step expressions give, bit for bit.
#[derive(Clone, Copy, Debug)]
pub struct StepTables {
    /// The step, s.
    pub(crate) h: f64,
    pub(crate) table: ExpTable,
    /// [`exponential_quadrature_defect`] per axis: `(velocity, position)` defects.
    pub(crate) defect: [(f64, f64); 2],
    /// `exp(-h / tau)` per axis, for the end-of-step current.
    pub(crate) end_e: [f64; 2],
}

impl StepTables {
    /// The step these tables are for, s.
    pub fn h(&self) -> f64 {
        self.h
    }
}

/// What the stage torques of one step under a voltage drive share (per axis).
#[derive(Clone, Copy, Debug)]
struct StepDrive {
    /// The terminal voltages, V.
    v: Vec2,
    /// The joint rates at the step start, rad/s.
    w0: Vec2,
    /// `i0 - i_ss(w0)`: the start current's departure from its steady state, A.
    offset: [f64; 2],
    /// `Kb / R`, A s/rad.
    kb_r: [f64; 2],
}

/// A step's drive as its RK4 stages use it.
#[derive(Clone, Copy, Debug)]
enum StageDrive {
    /// Joint torques held over the step, N m.
    Torque(Vec2),
    /// Voltages, with what the stage torques share.
    Voltage(StepDrive),
}

/// Per-axis quantities of the exact current treatment over one step.
#[derive(Clone, Copy, Debug)]
struct Transient {
    /// Amplitude of the torque transient `Kt (i0 - i_ss(w0))`, N m.
    amplitude: Vec2,
}

impl Motors {
    /// Shaft torque at stage time `s` for stage rates `w`, with `w0` the rates at the step start.
    ///
    /// Exact model: for a rate moving linearly from `w0`, the current is
    /// `i(s) = i_ss(w_s) + (i0 - i_ss(w0)) exp(-s/tau) + (Kb/R)(w_s - w0) tau/s (1 - exp(-s/tau))`.
    /// `exp(-s/tau)` and `(1 - exp(-s/tau)) / (s/tau)` per axis at the stage offsets
    /// `s = 0, h/2, h` (the only ones RK4 uses), so each step evaluates two exponentials per axis.
    fn exp_table(&self, h: f64) -> ExpTable {
        let mut t = ExpTable {
            e: [[1.0; 3]; 2],
            phi: [[1.0; 3]; 2],
        };
        for k in 0..2 {
            let tau = self.params[k].time_constant();
            for (j, s) in [(1, 0.5 * h), (2, h)] {
                let x = s / tau;
                let em1 = (-x).exp_m1();
                t.e[k][j] = 1.0 + em1;
                t.phi[k][j] = if x < 1e-8 { 1.0 - 0.5 * x } else { -em1 / x };
            }
        }
        t
    }

    /// The step tables of `h` (s).
    pub fn tables(&self, h: f64) -> StepTables {
        let mut defect = [(0.0, 0.0); 2];
        let mut end_e = [1.0; 2];
        for k in 0..2 {
            let tau = self.params[k].time_constant();
            defect[k] = exponential_quadrature_defect(h, tau);
            end_e[k] = motor::linear_rate_decay(&self.params[k], h);
        }
        StepTables {
            h,
            table: self.exp_table(h),
            defect,
            end_e,
        }
    }

    /// The per-step part of [`Motors::stage_torque`] under voltages `v` from currents `i0` at
    /// rates `w0`: computed once per step instead of at every stage (the same values).
    #[inline]
    fn step_drive(&self, v: &Vec2, i0: &Vec2, w0: &Vec2) -> StepDrive {
        let mut sd = StepDrive {
            v: *v,
            w0: *w0,
            offset: [0.0; 2],
            kb_r: [0.0; 2],
        };
        for k in 0..2 {
            let m = &self.params[k];
            sd.offset[k] = i0[k] - motor::steady_current(m, v[k], w0[k]);
            sd.kb_r[k] = m.kb / m.r;
        }
        sd
    }

    #[inline]
    fn stage_torque(&self, sd: &StepDrive, w: &Vec2, table: &ExpTable, j: usize) -> Vec2 {
        let mut t = Vec2::zeros();
        for k in 0..2 {
            let m = &self.params[k];
            let i = match self.current_model {
                CurrentModel::Exact => {
                    motor::steady_current(m, sd.v[k], w[k])
                        + sd.offset[k] * table.e[k][j]
                        + sd.kb_r[k] * (w[k] - sd.w0[k]) * table.phi[k][j]
                }
                CurrentModel::QuasiStatic => motor::steady_current(m, sd.v[k], w[k]),
            };
            t[k] = motor::shaft_torque(m, i, w[k]);
        }
        t
    }

    /// The shaft torque the integrator applies at the start of a step under `drive` from
    /// currents `i0` at joint rates `w` (N m).
    pub fn start_torque(&self, drive: &Drive, i0: &Vec2, w: &Vec2) -> Vec2 {
        match drive {
            Drive::Torque(t) => *t,
            Drive::Voltage(v) => self.stage_torque(
                &self.step_drive(v, i0, w),
                w,
                &ExpTable {
                    e: [[1.0; 3]; 2],
                    phi: [[1.0; 3]; 2],
                },
                0,
            ),
        }
    }

    fn transient(&self, sd: &StepDrive) -> Transient {
        let mut tr = Transient {
            amplitude: Vec2::zeros(),
        };
        for k in 0..2 {
            tr.amplitude[k] = self.params[k].kt * sd.offset[k];
        }
        tr
    }

    #[inline]
    fn end_current(&self, v: &Vec2, i0: &Vec2, w0: &Vec2, w1: &Vec2, tables: &StepTables) -> Vec2 {
        let mut i = Vec2::zeros();
        for k in 0..2 {
            let m = &self.params[k];
            i[k] = match self.current_model {
                CurrentModel::Exact => {
                    motor::current_linear_rate_with_decay(m, i0[k], v[k], w0[k], w1[k], tables.h, tables.end_e[k])
                }
                CurrentModel::QuasiStatic => motor::steady_current(m, v[k], w1[k]),
            };
        }
        i
    }
}

/// Exact minus RK4 quadrature of `exp(-s/tau)` over a step `h`, for the velocity update
/// (`int_0^h e ds` vs `h/6 (1 + 4 e(h/2) + e(h))`) and the position update
/// (`int_0^h (h - s) e ds` vs `h^2/6 (1 + 2 e(h/2))`).
fn exponential_quadrature_defect(h: f64, tau: f64) -> (f64, f64) {
    let x = h / tau;
    let one_minus = -(-x).exp_m1(); // 1 - e^{-x}
    let half = (-0.5 * x).exp();
    let full = (-x).exp();
    let dv = tau * one_minus - h / 6.0 * (1.0 + 4.0 * half + full);
    let dp = tau * h - tau * tau * one_minus - h * h / 6.0 * (1.0 + 2.0 * half);
    (dv, dp)
}

/// What the dynamics provides at one RK4 stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stage {
    /// The reduced form `M qdd + h = T` at the stage state.
    pub reduced: Reduced,
    /// Disturbance torques added to the drive at the stage, N m.
    pub disturbance: Vec2,
}

impl Stage {
    /// A stage without disturbances.
    pub fn undisturbed(reduced: Reduced) -> Self {
        Self {
            reduced,
            disturbance: Vec2::zeros(),
        }
    }
    /// `qdd = M^-1 (T + d - h)` for the shaft torques `torque` (inlined always, as
    /// [`Reduced::accelerations`]).
    #[inline(always)]
    pub fn accelerations(&self, torque: &Vec2) -> Result<Vec2> {
        self.reduced.accelerations(&(torque + self.disturbance))
    }
}

/// What one step reports besides the new state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// The RK4-weighted mean shaft torque over the step `[T_a, T_e]`, N m.
    pub mean_torque: Vec2,
}

/// One RK4 step of length `h` (s) from time `t`.
///
/// `dynamics(t, state)` returns the reduced form `M qdd + h = T` there and the disturbance
/// torques added to the drive (it is called at `t`, `t + h/2` twice and `t + h`, in that order);
/// `currents` (A) are advanced when the drive is a voltage (and left alone for a torque drive).
///
/// With [`CurrentModel::Exact`] the torque transient of the current, `Kt (i0 - i_ss) exp(-s/tau)`,
/// varies faster than RK4's stages can sample when `h > tau`; its contribution to the velocity
/// and position updates is therefore integrated exactly (RK4's quadrature of it is replaced by
/// the exact integral, with the mass matrix of the step start).
pub fn rk4_step<D>(
    state: &mut State,
    currents: &mut Vec2,
    drive: &Drive,
    motors: &Motors,
    t: f64,
    h: f64,
    dynamics: D,
) -> Result<StepReport>
where
    D: FnMut(f64, &State) -> Result<Stage>,
{
    if !(h.is_finite() && h > 0.0) {
        return Err(GimbalError::config(
            "physics_dt",
            format!("step must be finite and > 0 s, got {h}"),
        ));
    }
    rk4_step_tabled(state, currents, drive, motors, t, &motors.tables(h), dynamics)
}

/// [`rk4_step`] with the step's tables computed beforehand ([`Motors::tables`] of the same
/// `motors`; the step length is `tables.h()`), bit for bit the same result. Inlined into its
/// callers (the plant's step is the hot one), whatever the codegen-unit partitioning
/// (ARCHITECTURE.md §6).
#[inline(always)]
pub fn rk4_step_tabled<D>(
    state: &mut State,
    currents: &mut Vec2,
    drive: &Drive,
    motors: &Motors,
    t: f64,
    tables: &StepTables,
    mut dynamics: D,
) -> Result<StepReport>
where
    D: FnMut(f64, &State) -> Result<Stage>,
{
    let h = tables.h;
    let x0 = *state;
    let i0 = *currents;
    let w0 = x0.rates();
    let table = &tables.table;
    // the drive as the stages use it (a voltage drive with its per-step part computed)
    let stage_drive = match drive {
        Drive::Torque(tq) => StageDrive::Torque(*tq),
        Drive::Voltage(v) => StageDrive::Voltage(motors.step_drive(v, &i0, &w0)),
    };
    // `j` indexes the stage times' column of the tables: 0 at the start, 1 at the midpoint, 2
    // at the end
    let torque_at = |x: &State, j: usize| -> Vec2 {
        match &stage_drive {
            StageDrive::Torque(tq) => *tq,
            StageDrive::Voltage(sd) => motors.stage_torque(sd, &x.rates(), table, j),
        }
    };
    let offset = |k: &[f64; 4], c: f64| State {
        psi: x0.psi + c * k[0],
        psi_dot: x0.psi_dot + c * k[1],
        theta: x0.theta + c * k[2],
        theta_dot: x0.theta_dot + c * k[3],
    };
    let mut m0 = None;
    // stage `j` lies `s = j h / 2` into the step
    let mut deriv = |x: &State, j: usize| -> Result<([f64; 4], Vec2)> {
        let s = 0.5 * h * j as f64;
        let tq = torque_at(x, j);
        let stage = dynamics(t + s, x)?;
        if m0.is_none() {
            m0 = Some(stage.reduced);
        }
        let a = stage.accelerations(&tq)?;
        Ok(([x.psi_dot, a.x, x.theta_dot, a.y], tq))
    };
    let (k1, t1) = deriv(&x0, 0)?;
    let (k2, t2) = deriv(&offset(&k1, 0.5 * h), 1)?;
    let (k3, t3) = deriv(&offset(&k2, 0.5 * h), 1)?;
    let (k4, t4) = deriv(&offset(&k3, h), 2)?;
    let mut x = [0.0; 4];
    let x0a = x0.to_array();
    for j in 0..4 {
        x[j] = x0a[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
    let mut mean_torque = (t1 + t2 * 2.0 + t3 * 2.0 + t4) / 6.0;
    if let (StageDrive::Voltage(sd), CurrentModel::Exact, Some(red0)) = (&stage_drive, motors.current_model, m0) {
        let tr = motors.transient(sd);
        for k in 0..2 {
            if tr.amplitude[k] == 0.0 {
                continue;
            }
            let (dv, dp) = tables.defect[k];
            let mut unit = Vec2::zeros();
            unit[k] = tr.amplitude[k];
            // acceleration per unit of the transient: M^-1 e_k A_k
            let dir = red0.accelerations(&(unit + red0.bias))?;
            x[0] += dir.x * dp;
            x[1] += dir.x * dv;
            x[2] += dir.y * dp;
            x[3] += dir.y * dv;
            mean_torque[k] += tr.amplitude[k] * dv / h;
        }
    }
    let x1 = State::from_array(x);
    if !x1.is_finite() {
        return Err(GimbalError::non_finite("integrated state"));
    }
    if let Drive::Voltage(v) = drive {
        *currents = motors.end_current(v, &i0, &w0, &x1.rates(), tables);
        if !currents.iter().all(|c| c.is_finite()) {
            return Err(GimbalError::non_finite("motor currents"));
        }
    }
    *state = x1;
    Ok(StepReport { mean_torque })
}
