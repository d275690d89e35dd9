//! Automatic tuning of the PID and ADRC gains on the paper's tuning input (Sec. IV: a ±3° pulse,
//! 2 s period, 50% duty, on both axes at once), so that "optimally tuned" is a command anyone can
//! rerun: `gimbal-gym tune --controller pid|adrc`.
//!
//! ## Cost
//!
//! Over two periods (4 s) on the `paper` plant (the nominal gimbal with Eqns 18–19),
//! `J = sum over axes of [ IAE / A + lambda * int (u / u_max)^2 dt ]` with `IAE = int |r - y| dt`
//! (rad s), `A` = 3° the pulse amplitude, `u_max` the torque limit and `lambda = 1e-3`; a run that
//! diverges costs `1e6`. The gains are searched in log space with a deterministic Nelder–Mead
//! simplex (positive gains; the PID's derivative gain and the ADRC's `b0` are kept fixed).

use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

use super::adrc::AdrcConfig;
use super::closed_loop::run;
use super::pid::PidConfig;
use super::ControllerConfig;
use crate::error::Result;
use crate::plant::{Plant, PlantConfig};
use crate::randomize::RandomizationSpec;
use crate::reference::{AxisReferences, Reference};
use crate::seed::{key, Stream};

/// Weight of the effort penalty.
pub const EFFORT_WEIGHT: f64 = 1e-3;

/// The tuning problem: plant, reference and duration.
#[derive(Clone, Debug)]
pub struct TuningProblem {
    /// The plant the cost is measured on.
    pub plant: PlantConfig,
    /// The references (the tuning pulse on both axes).
    pub refs: AxisReferences,
    /// Duration of a run, s.
    pub duration: f64,
}

impl Default for TuningProblem {
    fn default() -> Self {
        let p = Reference::tuning_pulse();
        #[allow(
            clippy::expect_used,
            reason = "the paper preset is fixed at the nominal plant, which is valid \
                      (tests/randomize.rs samples every preset)"
        )]
        let plant = RandomizationSpec::paper()
            .sample(0, 0, 0)
            .expect("the paper preset samples");
        Self {
            plant,
            refs: AxisReferences {
                azimuth: p.clone(),
                elevation: p,
            },
            duration: 4.0,
        }
    }
}

impl TuningProblem {
    /// The cost `J` of a controller configuration (see the module docs).
    pub fn cost(&self, cfg: &ControllerConfig) -> f64 {
        let Ok(mut c) = cfg.build() else { return 1e6 };
        let limits = match cfg {
            ControllerConfig::Pid(p) => p.torque_limit,
            ControllerConfig::Adrc(a) => a.torque_limit,
            ControllerConfig::Inverse(i) => i.pid.torque_limit,
            ControllerConfig::PidMlp(m) => m.pid.torque_limit,
        };
        let Ok(mut plant) = Plant::new(self.plant.clone(), key(0, 0, 0, Stream::Noise)) else {
            return 1e6;
        };
        let Ok(tr) = run(&mut plant, c.as_mut(), &self.refs, self.duration) else {
            return 1e6;
        };
        let dt = self.plant.options.control_dt;
        let mut j = 0.0;
        for axis in 0..2 {
            let amp = self.refs.eval(0.0)[axis].pos.abs().max(1e-9);
            let iae: f64 = tr.error(axis).iter().map(|e| e.abs() * dt).sum();
            let effort: f64 = tr.command.iter().map(|u| (u[axis] / limits[axis]).powi(2) * dt).sum();
            j += iae / amp + EFFORT_WEIGHT * effort;
        }
        if j.is_finite() {
            j
        } else {
            1e6
        }
    }
}

/// The result of a tuning run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TuningResult {
    /// The tuned configuration.
    pub config: ControllerConfig,
    /// Its cost.
    pub cost: f64,
    /// The cost of the starting point.
    pub initial_cost: f64,
    /// Cost evaluations used.
    pub evaluations: usize,
}

/// Nelder–Mead minimization of `f` from `x0` with initial step `step` (per coordinate).
/// `progress(evaluations, best)` is called once per iteration; the search stops when it returns
/// `ControlFlow::Break`. An iteration may pass `max_evals` by up to `n` evaluations (a shrink).
pub fn nelder_mead<F: FnMut(&[f64]) -> f64>(
    mut f: F,
    x0: &[f64],
    step: f64,
    max_evals: usize,
    mut progress: impl FnMut(usize, f64) -> ControlFlow<()>,
) -> (Vec<f64>, f64, usize) {
    let n = x0.len();
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    let mut evals = 0;
    let mut eval = |x: &[f64], evals: &mut usize| {
        *evals += 1;
        f(x)
    };
    simplex.push((x0.to_vec(), eval(x0, &mut evals)));
    for i in 0..n {
        let mut x = x0.to_vec();
        x[i] += step;
        let fx = eval(&x, &mut evals);
        simplex.push((x, fx));
    }
    while evals < max_evals {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        if progress(evals, simplex[0].1).is_break() {
            break;
        }
        let (best, worst) = (simplex[0].1, simplex[n].1);
        if (worst - best).abs() <= 1e-9 * best.abs().max(1e-12) {
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|j| simplex[..n].iter().map(|s| s.0[j]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|j| centroid[j] + t * (simplex[n].0[j] - centroid[j]))
                .collect()
        };
        let xr = along(-1.0);
        let fr = eval(&xr, &mut evals);
        if fr < simplex[0].1 {
            let xe = along(-2.0);
            let fe = eval(&xe, &mut evals);
            simplex[n] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[n - 1].1 {
            simplex[n] = (xr, fr);
        } else {
            let xc = if fr < simplex[n].1 { along(-0.5) } else { along(0.5) };
            let fc = eval(&xc, &mut evals);
            if fc < simplex[n].1.min(fr) {
                simplex[n] = (xc, fc);
            } else {
                let x_best = simplex[0].0.clone();
                for s in simplex.iter_mut().skip(1) {
                    s.0 = (0..n).map(|j| x_best[j] + 0.5 * (s.0[j] - x_best[j])).collect();
                    s.1 = eval(&s.0, &mut evals);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (x, fx) = simplex.swap_remove(0);
    (x, fx, evals)
}

fn pid_from(base: &PidConfig, x: &[f64]) -> PidConfig {
    let mut c = base.clone();
    let e = |v: f64| v.exp();
    c.azimuth.kp = e(x[0]);
    c.azimuth.kv = e(x[1]);
    c.azimuth.ki = e(x[2]);
    c.elevation.kp = e(x[3]);
    c.elevation.kv = e(x[4]);
    c.elevation.ki = e(x[5]);
    c
}

fn adrc_from(base: &AdrcConfig, x: &[f64]) -> AdrcConfig {
    let mut c = base.clone();
    c.azimuth.wc = x[0].exp();
    c.azimuth.wo = x[1].exp();
    c.elevation.wc = x[2].exp();
    c.elevation.wo = x[3].exp();
    c
}

/// The number of cost evaluations behind the shipped defaults.
pub const DEFAULT_EVALUATIONS: usize = 300;

/// The configuration the tuner of `name` ("pid" or "adrc") starts from: the defaults with the
/// hand-picked `TUNING_START` gains.
pub fn start_for(name: &str) -> Result<ControllerConfig> {
    match name {
        "pid" => Ok(ControllerConfig::Pid(PidConfig {
            azimuth: super::pid::TUNING_START,
            elevation: super::pid::TUNING_START,
            ..PidConfig::default()
        })),
        "adrc" => Ok(ControllerConfig::Adrc(AdrcConfig {
            azimuth: super::adrc::TUNING_START,
            elevation: super::adrc::TUNING_START,
            ..AdrcConfig::default()
        })),
        other => Err(crate::GimbalError::config(
            "controller",
            format!("can tune pid or adrc, not {other:?}"),
        )),
    }
}

/// Tune `start` (a PID or ADRC configuration) on `problem` with about `max_evals` cost
/// evaluations (at least the initial simplex: 7 for PID, 5 for ADRC; the last iteration may add
/// a few); `progress(evaluations, best_cost)` is called as it goes and stops the search with
/// `ControlFlow::Break`.
pub fn tune(
    problem: &TuningProblem,
    start: &ControllerConfig,
    max_evals: usize,
    progress: impl FnMut(usize, f64) -> ControlFlow<()>,
) -> Result<TuningResult> {
    let initial = |dims: usize| -> Result<f64> {
        if max_evals < dims + 1 {
            return Err(crate::GimbalError::config(
                "max_evals",
                format!("must be >= {} (the initial simplex), got {max_evals}", dims + 1),
            ));
        }
        Ok(problem.cost(start))
    };
    match start {
        ControllerConfig::Pid(p) => {
            let initial_cost = initial(6)?;
            let x0 = [
                p.azimuth.kp,
                p.azimuth.kv,
                p.azimuth.ki,
                p.elevation.kp,
                p.elevation.kv,
                p.elevation.ki,
            ]
            .map(|v| v.max(1e-6).ln());
            let (x, cost, evaluations) = nelder_mead(
                |x| problem.cost(&ControllerConfig::Pid(pid_from(p, x))),
                &x0,
                0.5,
                max_evals,
                progress,
            );
            Ok(TuningResult {
                config: ControllerConfig::Pid(pid_from(p, &x)),
                cost,
                initial_cost,
                evaluations,
            })
        }
        ControllerConfig::Adrc(a) => {
            let initial_cost = initial(4)?;
            let x0 = [a.azimuth.wc, a.azimuth.wo, a.elevation.wc, a.elevation.wo].map(|v| v.ln());
            let (x, cost, evaluations) = nelder_mead(
                |x| problem.cost(&ControllerConfig::Adrc(adrc_from(a, x))),
                &x0,
                0.5,
                max_evals,
                progress,
            );
            Ok(TuningResult {
                config: ControllerConfig::Adrc(adrc_from(a, &x)),
                cost,
                initial_cost,
                evaluations,
            })
        }
        ControllerConfig::Inverse(_) | ControllerConfig::PidMlp(_) => Err(crate::GimbalError::config(
            "controller",
            "tune pid (the inverse compensation uses the PID's gains) or adrc",
        )),
    }
}
