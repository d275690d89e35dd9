//! The paper regime's PID (see [`crate::control::regime`]): the responses the paper reports for
//! its cascaded PID, how ours are measured, and the fit of the gains to them that produced the
//! shipped preset (`gimbal-gym tune --regime paper --controller pid`).
//!
//! ## Calibration points
//!
//! | id | experiment (both axes driven) | axis | the paper | source |
//! |---|---|---|---|---|
//! | `fig16` | Reference Set 1 (5°@1 Hz), peak of the response over 1–3 s | azimuth | 4.75° | Sec. IV-A, Fig. 16 (simulation) |
//! | `fig17a` | 1° chirp 0→20 Hz in 10 s, gain at 5 Hz | azimuth | 0.73 (0.73° of 1°) | Sec. IV-A, Fig. 17(a) (simulation) |
//! | `fig27_3hz` | 2° chirp 0→20 Hz in 10 s, gain at 3 Hz | elevation | 0.95 (1.9° of 2°) | Sec. IV-C, Fig. 27 (physical set-up) |
//! | `fig27_5hz` | the same chirp, gain at 5 Hz | elevation | 0.75 (1.5° of 2°) | Sec. IV-C, Fig. 27 (physical set-up) |
//! | `fig28` | 2°@5 Hz (azimuth sine, elevation cosine), peak over 1–3 s | elevation | 1.55° | Sec. IV-C, Fig. 28 (physical set-up) |
//!
//! The azimuth figures come from the paper's simulations, the elevation ones from its physical
//! set-up (the text gives no simulated elevation response of the PID). A peak is `max |y|` over
//! the window (the offset the disturbance's bias causes included, as a reader of the figure sees
//! it); a chirp gain is the amplitude of a one-cycle sine fit of the response
//! ([`crate::metrics::frequency_response`]), interpolated linearly at the frequency.
//!
//! ## The fit
//!
//! The gains `kp, kv, ki` of both axes (`kd = 0`, reference feedforward on) minimize
//! `sum_i (ours_i / paper_i - 1)^2 / TOLERANCE^2 + J_pulse`, where `J_pulse` is the tuning
//! pulse's cost ([`crate::control::tune`]): the calibration points fix the responses and, among
//! the gains that meet them, the pulse picks the best, as the paper tuned its PID on that pulse
//! (Sec. IV-A). Nelder–Mead in log space from [`fit_start`], on the `paper` plant of seed 0
//! (about 1000 evaluations, 12 s).
//!
//! Why reference feedforward: the paper's ideal inverse dynamics take the desired acceleration,
//! velocity and position (Secs. III-B, IV-A), and the fit decides between the two structures.
//! Without feedforward the cascade's zero lifts the 1 Hz response above the reference: from five
//! starting points the best fit keeps 0.73 at 5 Hz only with 4.94–4.99° at 1 Hz (objective 51 and
//! more). With feedforward the fit meets 4.74° and 0.729 (objective 15.8): the amplitude lost at
//! 1 Hz is then the disturbance that the slow position loop (`kp` about 6 /s on the azimuth)
//! leaves uncorrected, as in the paper's Fig. 16.

use std::ops::ControlFlow;

use serde::{Deserialize, Serialize};

use super::closed_loop::run;
use super::pid::{PidAxis, PidConfig};
use super::tune::{nelder_mead, TuningProblem, TuningResult};
use super::ControllerConfig;
use crate::error::{GimbalError, Result};
use crate::metrics::frequency_response;
use crate::plant::Plant;
use crate::randomize::{key, Stream};
use crate::reference::{AxisReferences, Reference};

/// Relative tolerance of a calibration point in the fit's objective (1%: the paper's figures
/// are read off plots to about two digits).
pub const TOLERANCE: f64 = 0.01;

/// The gains the fit starts from (a position loop at about 2 Hz inside a 10 Hz rate loop).
pub const FIT_START: PidAxis = PidAxis { kp: 15.0, kv: 60.0, ki: 300.0, kd: 0.0 };

/// What is measured on a run.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Measure {
    /// `max |y|` for `t >= from` s, in degrees.
    PeakDeg { from: f64 },
    /// The response's gain along the chirp at `freq_hz`.
    ChirpGain { freq_hz: f64 },
}

/// One calibration point.
#[derive(Clone, Copy, Debug)]
struct Point {
    id: &'static str,
    experiment: usize,
    axis: usize,
    measure: Measure,
    paper: f64,
    unit: &'static str,
    source: &'static str,
}

const POINTS: [Point; 5] = [
    Point { id: "fig16", experiment: 0, axis: 0, measure: Measure::PeakDeg { from: 1.0 }, paper: 4.75, unit: "deg", source: "Sec. IV-A, Fig. 16 (simulation)" },
    Point { id: "fig17a", experiment: 1, axis: 0, measure: Measure::ChirpGain { freq_hz: 5.0 }, paper: 0.73, unit: "gain", source: "Sec. IV-A, Fig. 17(a) (simulation)" },
    Point { id: "fig27_3hz", experiment: 1, axis: 1, measure: Measure::ChirpGain { freq_hz: 3.0 }, paper: 0.95, unit: "gain", source: "Sec. IV-C, Fig. 27 (physical set-up)" },
    Point { id: "fig27_5hz", experiment: 1, axis: 1, measure: Measure::ChirpGain { freq_hz: 5.0 }, paper: 0.75, unit: "gain", source: "Sec. IV-C, Fig. 27 (physical set-up)" },
    Point { id: "fig28", experiment: 2, axis: 1, measure: Measure::PeakDeg { from: 1.0 }, paper: 1.55, unit: "deg", source: "Sec. IV-C, Fig. 28 (physical set-up)" },
];

/// The experiments of the calibration points: references and durations (s).
fn experiments() -> [(AxisReferences, f64); 3] {
    let deg = |d: f64| d.to_radians();
    let chirp = |a: f64| Reference::Chirp { amplitude: deg(a), f0: 0.0, f1: 20.0, duration: 10.0, cosine: false };
    [
        (AxisReferences::paper_set(1), 3.0),
        (AxisReferences { azimuth: chirp(1.0), elevation: chirp(2.0) }, 3.5),
        (AxisReferences { azimuth: Reference::sine(deg(2.0), 5.0), elevation: Reference::cosine(deg(2.0), 5.0) }, 3.0),
    ]
}

/// A calibration point measured on a controller, beside the paper's figure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationResult {
    /// The point's id (`fig16`, `fig17a`, `fig27_3hz`, `fig27_5hz`, `fig28`).
    pub id: String,
    /// `azimuth` or `elevation`.
    pub axis: String,
    /// What is measured, in words.
    pub measure: String,
    /// `deg` (a peak) or `gain` (a ratio).
    pub unit: String,
    /// The paper's figure.
    pub paper: f64,
    /// Ours (`None` when the run failed).
    pub ours: Option<f64>,
    /// Where the paper gives it.
    pub source: String,
}

fn measure(t: &[f64], y: &[f64], reference: &Reference, m: Measure) -> Option<f64> {
    match m {
        Measure::PeakDeg { from } => {
            let peak = t.iter().zip(y).filter(|(ti, _)| **ti >= from).fold(0.0f64, |p, (_, v)| p.max(v.abs()));
            Some(peak.to_degrees())
        }
        Measure::ChirpGain { freq_hz } => {
            let pts = frequency_response(t, y, reference, 1.0);
            pts.windows(2).find(|w| w[0].freq_hz <= freq_hz && w[1].freq_hz >= freq_hz).map(|w| {
                let s = if w[1].freq_hz > w[0].freq_hz { (freq_hz - w[0].freq_hz) / (w[1].freq_hz - w[0].freq_hz) } else { 0.0 };
                w[0].gain + s * (w[1].gain - w[0].gain)
            })
        }
    }
}

/// Measure every calibration point with `cfg` on `problem`'s plant (seed 0's sensor noise).
pub fn calibration(problem: &TuningProblem, cfg: &ControllerConfig) -> Result<Vec<CalibrationResult>> {
    let exps = experiments();
    let mut traces = Vec::with_capacity(exps.len());
    for (refs, duration) in &exps {
        let mut c = cfg.build()?;
        let mut plant = Plant::new(problem.plant.clone(), key(0, 0, 0, Stream::Noise))?;
        traces.push(run(&mut plant, c.as_mut(), refs, *duration).ok());
    }
    Ok(POINTS
        .iter()
        .map(|p| {
            let (refs, _) = &exps[p.experiment];
            let reference = if p.axis == 0 { &refs.azimuth } else { &refs.elevation };
            let ours = traces[p.experiment].as_ref().and_then(|tr| measure(&tr.t, &tr.angle(p.axis), reference, p.measure));
            let what = match p.measure {
                Measure::PeakDeg { from } => format!("peak |y| for t >= {from} s"),
                Measure::ChirpGain { freq_hz } => format!("chirp gain at {freq_hz} Hz"),
            };
            CalibrationResult { id: p.id.into(), axis: ["azimuth", "elevation"][p.axis].into(), measure: what, unit: p.unit.into(), paper: p.paper, ours, source: p.source.into() }
        })
        .collect())
}

/// The calibration part of the fit's objective: `sum (ours / paper - 1)^2 / TOLERANCE^2`
/// (a failed point costs as much as a 100% miss).
pub fn calibration_cost(results: &[CalibrationResult]) -> f64 {
    results.iter().map(|r| r.ours.filter(|v| v.is_finite()).map_or(1.0, |v| v / r.paper - 1.0).powi(2) / (TOLERANCE * TOLERANCE)).sum()
}

fn pid_from(base: &PidConfig, x: &[f64]) -> PidConfig {
    let mut c = base.clone();
    for (axis, o) in [&mut c.azimuth, &mut c.elevation].into_iter().enumerate() {
        o.kp = x[3 * axis].exp();
        o.kv = x[3 * axis + 1].exp();
        o.ki = x[3 * axis + 2].exp();
    }
    c
}

/// The configuration the paper-regime fit starts from: the tuned defaults' limits with
/// [`FIT_START`] on both axes and reference feedforward.
pub fn fit_start() -> PidConfig {
    PidConfig { azimuth: FIT_START, elevation: FIT_START, feedforward: true, ..PidConfig::default() }
}

/// Fit `start`'s gains (`kp, kv, ki` of both axes) to the calibration points (see the module
/// docs) with about `max_evals` objective evaluations; `progress(evaluations, best)` as in
/// [`crate::control::tune::tune`].
pub fn fit_paper_pid(problem: &TuningProblem, start: &PidConfig, max_evals: usize, progress: impl FnMut(usize, f64) -> ControlFlow<()>) -> Result<TuningResult> {
    if max_evals < 7 {
        return Err(GimbalError::config("max_evals", format!("must be >= 7 (the initial simplex), got {max_evals}")));
    }
    let objective = |cfg: &PidConfig| -> f64 {
        let c = ControllerConfig::Pid(cfg.clone());
        let Ok(cal) = calibration(problem, &c) else { return 1e9 };
        let j = calibration_cost(&cal) + problem.cost(&c);
        if j.is_finite() {
            j
        } else {
            1e9
        }
    };
    let initial_cost = objective(start);
    let x0 = [start.azimuth.kp, start.azimuth.kv, start.azimuth.ki, start.elevation.kp, start.elevation.kv, start.elevation.ki].map(|v| v.max(1e-6).ln());
    let (x, cost, evaluations) = nelder_mead(|x| objective(&pid_from(start, x)), &x0, 0.5, max_evals, progress);
    Ok(TuningResult { config: ControllerConfig::Pid(pid_from(start, &x)), cost, initial_cost, evaluations })
}
