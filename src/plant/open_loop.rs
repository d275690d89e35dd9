//! Open-loop simulation from a state under a sampled torque or voltage sequence (zero-order hold).

use crate::error::{GimbalError, Result};
use crate::math::{Reactions, State, Vec2, Vec3};
use crate::model::newton_euler::System;
use crate::model::reduced::Reduced;
use crate::model::{BaseMotion, Model};
use crate::plant::base_motion::{stage_bases, ConstantAcceleration};
use crate::plant::integrator::{rk4_step, Drive, Motors, Stage};

/// The most physics substeps one input sample may take (guards against a mistyped step).
pub const MAX_SUBSTEPS: usize = 100_000;

/// Which kind of input sequence drives the joints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputKind {
    /// `[T_a, T_e]`, N m, applied directly at the joints.
    Torque,
    /// `[V_yaw, V_pitch]`, V, at the motor terminals.
    Voltage,
}

/// Options of [`simulate`].
#[derive(Clone, Copy, Debug)]
pub struct OpenLoop {
    /// Sample period of the input sequence (ZOH), s.
    pub dt: f64,
    /// Largest physics step, s; each sample is split into `ceil(dt / physics_dt)` equal substeps.
    pub physics_dt: f64,
    /// Base attitude at t = 0 (3-2-1, rad); the attitude is integrated from the rates.
    pub euler321: Vec3,
    /// Base rates, angular and translational acceleration (constant acceleration profile).
    pub base: ConstantAcceleration,
    /// Constant joint friction torques `[T_fra, T_frm]` opposing the drives, N m.
    pub friction: Vec2,
    /// The motors (used for voltage input).
    pub motors: Motors,
    /// Also compute the 10 reactions at the start of every sample (a 12x12 solve each).
    pub reactions: bool,
}

/// A simulated trajectory of `n` samples.
#[derive(Clone, Debug, Default)]
pub struct Trajectory {
    /// Times `0, dt, ..., n dt`, s (n + 1 entries).
    pub t: Vec<f64>,
    /// States at those times (n + 1).
    pub states: Vec<State>,
    /// Motor currents at those times, A (n + 1). Under torque input they stay at `i0`; with the
    /// quasi-static current model, entry `k` is the steady current of sample `k - 1`'s voltage
    /// (the current jumps at the sample instants; `i0` is then only reported, never used).
    pub currents: Vec<Vec2>,
    /// Accelerations at the start of each sample, rad/s^2 (n).
    pub qdd: Vec<Vec2>,
    /// Mean shaft torque over each sample, N m (n).
    pub torque: Vec<Vec2>,
    /// Reactions at the start of each sample (n; empty unless asked for).
    pub reactions: Vec<Reactions>,
    /// Base attitude at the sample times (n + 1).
    pub euler321: Vec<Vec3>,
}

/// Simulate from `x0` (currents `i0`) under `inputs`, one per sample, calling `check()` every
/// 256 samples; its error stops the run (the bindings stop on Ctrl-C this way; `|| Ok(())` checks
/// nothing).
pub fn simulate(
    model: &Model,
    x0: State,
    i0: Vec2,
    inputs: &[Vec2],
    kind: InputKind,
    opts: &OpenLoop,
    mut check: impl FnMut() -> Result<()>,
) -> Result<Trajectory> {
    for (field, step) in [("dt", opts.dt), ("physics_dt", opts.physics_dt)] {
        if !(step.is_finite() && step > 0.0) {
            return Err(GimbalError::config(
                field,
                format!("must be finite and > 0 s, got {step}"),
            ));
        }
    }
    if !x0.is_finite() {
        return Err(GimbalError::non_finite("state"));
    }
    if !i0.iter().all(|v| v.is_finite()) {
        return Err(GimbalError::non_finite("current0"));
    }
    if let Some(k) = inputs.iter().position(|u| !u.iter().all(|v| v.is_finite())) {
        return Err(GimbalError::non_finite(format!("inputs[{k}]")));
    }
    BaseMotion {
        euler321: opts.euler321,
        omega: opts.base.omega0,
        alpha: opts.base.alpha,
        acc: opts.base.acc,
    }
    .check_finite()?;
    if !opts.friction.iter().all(|v| v.is_finite()) {
        return Err(GimbalError::non_finite("friction"));
    }
    let substeps = (opts.dt / opts.physics_dt - 1e-9).ceil().max(1.0);
    if substeps > MAX_SUBSTEPS as f64 {
        return Err(GimbalError::config(
            "physics_dt",
            format!("dt / physics_dt = {substeps:.3e} substeps per sample; at most {MAX_SUBSTEPS} are allowed"),
        ));
    }
    let n_sub = substeps as usize;
    let h = opts.dt / n_sub as f64;
    let n = inputs.len();
    let mut out = Trajectory {
        t: Vec::with_capacity(n + 1),
        states: Vec::with_capacity(n + 1),
        currents: Vec::with_capacity(n + 1),
        qdd: Vec::with_capacity(n),
        torque: Vec::with_capacity(n),
        reactions: Vec::with_capacity(if opts.reactions { n } else { 0 }),
        euler321: Vec::with_capacity(n + 1),
    };
    let (mut x, mut i, mut euler) = (x0, i0, opts.euler321);
    let mut t = 0.0;
    for (k, u) in inputs.iter().enumerate() {
        if k % 256 == 0 {
            check()?;
        }
        out.t.push(k as f64 * opts.dt);
        out.states.push(x);
        out.currents.push(i);
        out.euler321.push(euler);
        let drive = match kind {
            InputKind::Torque => Drive::Torque(*u),
            InputKind::Voltage => Drive::Voltage(*u),
        };
        let mut mean_torque = Vec2::zeros();
        for j in 0..n_sub {
            let bases = stage_bases(&opts.base, euler, t, h)?;
            let dynamics = |ts: f64, xs: &State| -> Result<Stage> {
                let idx = (((ts - t) / h) * 2.0).round().clamp(0.0, 2.0) as usize;
                Ok(Stage::undisturbed(Reduced::new(
                    model,
                    xs,
                    &bases[idx],
                    &opts.friction,
                )?))
            };
            if j == 0 {
                // record the acceleration (and reactions) at the start of the sample
                let tq0 = opts.motors.start_torque(&drive, &i, &x.rates());
                if opts.reactions {
                    let (qdd, r) = System::new(model, &x, &bases[0], &opts.friction).forward(&tq0)?;
                    out.qdd.push(qdd);
                    out.reactions.push(r);
                } else {
                    out.qdd
                        .push(Reduced::new(model, &x, &bases[0], &opts.friction)?.accelerations(&tq0)?);
                }
            }
            let rep = rk4_step(&mut x, &mut i, &drive, &opts.motors, t, h, dynamics)?;
            mean_torque += rep.mean_torque / n_sub as f64;
            euler = bases[2].euler321;
            t += h;
        }
        out.torque.push(mean_torque);
    }
    out.t.push(n as f64 * opts.dt);
    out.states.push(x);
    out.currents.push(i);
    out.euler321.push(euler);
    Ok(out)
}
