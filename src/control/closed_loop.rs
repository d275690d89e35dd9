//! Running a controller against the real plant on a pair of references.

use super::{ControlInput, Controller};
use crate::error::Result;
use crate::math::{State, Vec2};
use crate::plant::Plant;
use crate::reference::{AxisReferences, RefSample};

/// The time series of a closed-loop run of `n` control periods (entry `k` is at `t = (k + 1) dt`
/// except `command`, which is the command applied over the period ending there).
#[derive(Clone, Debug, Default)]
pub struct Trace {
    /// Times, s.
    pub t: Vec<f64>,
    /// References per axis.
    pub reference: Vec<[RefSample; 2]>,
    /// True joint states.
    pub state: Vec<State>,
    /// Encoder angles, rad.
    pub measured: Vec<[f64; 2]>,
    /// Controller output, N m.
    pub command: Vec<Vec2>,
    /// Torque the plant received after its limits, N m.
    pub torque: Vec<Vec2>,
    /// Whether the drive limited each axis.
    pub saturated: Vec<[bool; 2]>,
    /// True residual `delta_u`, N m.
    pub delta_u: Vec<Vec2>,
}

impl Trace {
    /// Tracking error `r - y` (true angles) of `axis`, rad.
    pub fn error(&self, axis: usize) -> Vec<f64> {
        self.reference
            .iter()
            .zip(&self.state)
            .map(|(r, x)| r[axis].pos - if axis == 0 { x.psi } else { x.theta })
            .collect()
    }
    /// The true angle of `axis`, rad.
    pub fn angle(&self, axis: usize) -> Vec<f64> {
        self.state
            .iter()
            .map(|x| if axis == 0 { x.psi } else { x.theta })
            .collect()
    }
}

/// The most control periods one run may record (a [`Trace`] holds about 160 bytes a period, so
/// this is about 1.6 GB; 10^4 s at the default 1 ms).
pub const MAX_RUN_STEPS: usize = 10_000_000;

/// Reset `plant` to the references' initial state and run `controller` for `duration` s (at most
/// [`MAX_RUN_STEPS`] control periods).
pub fn run(plant: &mut Plant, controller: &mut dyn Controller, refs: &AxisReferences, duration: f64) -> Result<Trace> {
    run_with(plant, controller, refs, duration, || Ok(()))
}

/// [`run`] from the state `x0` instead of the references' initial state (`State::default()`: from
/// rest, as a simulation with zero initial conditions starts).
pub fn run_from(
    plant: &mut Plant,
    controller: &mut dyn Controller,
    refs: &AxisReferences,
    duration: f64,
    x0: State,
) -> Result<Trace> {
    run_inner(plant, controller, refs, duration, Some(x0), || Ok(()))
}

/// [`run`], calling `check()` every 256 control periods; its error stops the run (the bindings
/// stop on Ctrl-C this way).
pub fn run_with(
    plant: &mut Plant,
    controller: &mut dyn Controller,
    refs: &AxisReferences,
    duration: f64,
    check: impl FnMut() -> Result<()>,
) -> Result<Trace> {
    run_inner(plant, controller, refs, duration, None, check)
}

fn run_inner(
    plant: &mut Plant,
    controller: &mut dyn Controller,
    refs: &AxisReferences,
    duration: f64,
    x0: Option<State>,
    mut check: impl FnMut() -> Result<()>,
) -> Result<Trace> {
    refs.validate()?;
    let dt = plant.config().options.control_dt;
    let steps = (duration / dt).round();
    if !(steps.is_finite() && steps <= MAX_RUN_STEPS as f64) {
        return Err(crate::GimbalError::config(
            "duration",
            format!("duration / control_dt = {steps:e} control periods; at most {MAX_RUN_STEPS} are allowed"),
        ));
    }
    let n = steps.max(0.0) as usize;
    let r0 = refs.eval(0.0);
    plant.reset(x0.unwrap_or(State {
        psi: r0[0].pos,
        psi_dot: r0[0].vel,
        theta: r0[1].pos,
        theta_dot: r0[1].vel,
    }))?;
    controller.reset();
    let mut tr = Trace {
        t: Vec::with_capacity(n),
        reference: Vec::with_capacity(n),
        state: Vec::with_capacity(n),
        measured: Vec::with_capacity(n),
        command: Vec::with_capacity(n),
        torque: Vec::with_capacity(n),
        saturated: Vec::with_capacity(n),
        delta_u: Vec::with_capacity(n),
    };
    for k in 0..n {
        if k % 256 == 0 {
            check()?;
        }
        let t = k as f64 * dt;
        let measured = plant.signals().measured;
        let u = controller.step(&ControlInput {
            t,
            reference: refs.eval(t),
            measured: &measured,
        })?;
        let s = plant.step(&u)?;
        tr.t.push(s.t);
        tr.reference.push(refs.eval(s.t));
        tr.state.push(s.state);
        tr.measured.push(s.measured.angles);
        tr.command.push(u);
        tr.torque.push(s.drive.torque);
        tr.saturated.push(s.drive.saturated);
        tr.delta_u.push(s.delta_u_true);
    }
    Ok(tr)
}
