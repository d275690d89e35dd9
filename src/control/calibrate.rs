//! The paper regime's PID (see [`crate::control::regime`]): the responses the paper reports for
//! its cascaded PID, how ours are measured, and the fit of the gains to them that produced the
//! shipped preset (`gimbal-gym tune --regime paper --controller pid`).
//!
//! ## Calibration points
//!
//! | id | experiment (both axes driven) | axis | the paper | source |
//! |---|---|---|---|---|
//! | `fig16` | Reference Set 1 (5°@1 Hz), peak of the response over 1–3 s | azimuth | 4.75° | Sec. IV-A, Fig. 16 (simulation) |
//! | `fig17a` | the 1° chirp 0→20 Hz in 10 s (the suite's `chirp`), gain at 5 Hz | azimuth | 0.73 (0.73° of 1°) | Sec. IV-A, Fig. 17(a) (simulation) |
//! | `fig17a_bw` | the same chirp, lowest −3 dB frequency | azimuth | 5 Hz ("70.7% of the reference around 5 Hz") | Sec. IV-A, Fig. 17(a) (simulation) |
//! | `fig27_3hz` | the 2° chirp 0→20 Hz in 10 s, gain at 3 Hz | elevation | 0.95 (1.9° of 2°) | Sec. IV-C, Fig. 27 (physical set-up) |
//! | `fig27_5hz` | the same chirp, gain at 5 Hz | elevation | 0.75 (1.5° of 2°) | Sec. IV-C, Fig. 27 (physical set-up) |
//! | `fig28` | 2°@5 Hz (azimuth sine, elevation cosine), peak over 1–3 s | elevation | 1.55° | Sec. IV-C, Fig. 28 (physical set-up) |
//!
//! The azimuth figures come from the paper's simulations, the elevation ones from its physical
//! set-up (the text gives no simulated elevation response of the PID). A peak is `max |y|` over
//! the window (the offset the disturbance's bias causes included, as a reader of the figure sees
//! it); a chirp gain is the amplitude of a one-cycle sine fit of the response
//! ([`crate::metrics::frequency_response`], as the benchmark suite measures it), interpolated
//! linearly at the frequency; the −3 dB frequency is [`crate::metrics::bandwidth`]'s. The two
//! chirps drive both axes with the same amplitude, as the paper's experiments do (the azimuth's
//! response depends on what the elevation does: with a 2° elevation chirp beside the 1° azimuth
//! one the azimuth's gain at 5 Hz is several percent lower).

//! ## The fit
//!
//! The gains `kp, kv, ki` of both axes (`kd = 0`) minimize
//! `sum_i (ours_i / paper_i - 1)^2 / tol_i^2 + J_pulse`, where `J_pulse` is the tuning pulse's
//! cost ([`crate::control::tune`]): the calibration points fix the responses and, among the
//! gains that meet them, the pulse picks the best, as the paper tuned its PID on that pulse
//! (Sec. IV-A). Nelder–Mead in log space on the `paper` plant of seed 0, from each of the
//! [`FIT_STARTS`] with and without reference feedforward; the lowest objective wins
//! ([`fit_paper_pid_multistart`], `gimbal-gym tune --regime paper --controller pid`, about 2
//! minutes on one core).
//!
//! The outcome (the objective of the best start of each structure): without reference
//! feedforward 22.5, with it 38.8. With feedforward the cascade becomes an inverse-dynamics
//! tracker whose gain dips where Eqn 18's damping outweighs the inertia (2–5 Hz) and then
//! recovers, so its lowest −3 dB point sits below 5 Hz and its 1 Hz peak is still 4.94°; the
//! feedback-only cascade rolls off like the paper's (the −3 dB point at 5.24 Hz, 0.72 at 5 Hz).
//! Neither meets 4.75° at 1 Hz together with the 5 Hz figures: on this plant the cascade that
//! loses 27% at 5 Hz loses only 1.3% at 1 Hz (4.94°).

use std::ops::ControlFlow;

use serde::{Deserialize, Serialize};

use super::closed_loop::run;
use super::pid::{PidAxis, PidConfig};
use super::tune::{nelder_mead, TuningProblem, TuningResult};
use super::ControllerConfig;
use crate::error::{GimbalError, Result};
use crate::metrics::frequency_response;
use crate::plant::Plant;
use crate::reference::{AxisReferences, Reference};
use crate::seed::{key, Stream};

/// Relative tolerance of a calibration point in the fit's objective (1%: the paper's figures
/// are read off plots to about two digits).
pub const TOLERANCE: f64 = 0.01;
/// Relative tolerance of the −3 dB frequency ("around 5 Hz": 5%).
pub const BANDWIDTH_TOLERANCE: f64 = 0.05;

/// The gains the fit starts from, on both axes (`kp` 1/s, `kv` 1/s, `ki` 1/s^2): a position loop
/// at about 2 Hz inside a 10 Hz rate loop, and three spread around it (the objective has local
/// minima, so one start is not enough).
pub const FIT_STARTS: [PidAxis; 4] = [
    PidAxis {
        kp: 15.0,
        kv: 60.0,
        ki: 300.0,
        kd: 0.0,
    },
    PidAxis {
        kp: 5.0,
        kv: 100.0,
        ki: 50.0,
        kd: 0.0,
    },
    PidAxis {
        kp: 30.0,
        kv: 30.0,
        ki: 10.0,
        kd: 0.0,
    },
    PidAxis {
        kp: 10.0,
        kv: 200.0,
        ki: 1000.0,
        kd: 0.0,
    },
];

/// What is measured on a run.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Measure {
    /// `max |y|` for `t >= from` s, in degrees.
    PeakDeg { from: f64 },
    /// The response's gain along the chirp at `freq_hz`.
    ChirpGain { freq_hz: f64 },
    /// The lowest −3 dB frequency along the chirp, Hz.
    LowestCrossingHz,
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

const POINTS: [Point; 6] = [
    Point {
        id: "fig16",
        experiment: 0,
        axis: 0,
        measure: Measure::PeakDeg { from: 1.0 },
        paper: 4.75,
        unit: "deg",
        source: "Sec. IV-A, Fig. 16 (simulation)",
    },
    Point {
        id: "fig17a",
        experiment: 1,
        axis: 0,
        measure: Measure::ChirpGain { freq_hz: 5.0 },
        paper: 0.73,
        unit: "gain",
        source: "Sec. IV-A, Fig. 17(a) (simulation)",
    },
    Point {
        id: "fig17a_bw",
        experiment: 1,
        axis: 0,
        measure: Measure::LowestCrossingHz,
        paper: 5.0,
        unit: "Hz",
        source: "Sec. IV-A, Fig. 17(a) (simulation)",
    },
    Point {
        id: "fig27_3hz",
        experiment: 2,
        axis: 1,
        measure: Measure::ChirpGain { freq_hz: 3.0 },
        paper: 0.95,
        unit: "gain",
        source: "Sec. IV-C, Fig. 27 (physical set-up)",
    },
    Point {
        id: "fig27_5hz",
        experiment: 2,
        axis: 1,
        measure: Measure::ChirpGain { freq_hz: 5.0 },
        paper: 0.75,
        unit: "gain",
        source: "Sec. IV-C, Fig. 27 (physical set-up)",
    },
    Point {
        id: "fig28",
        experiment: 3,
        axis: 1,
        measure: Measure::PeakDeg { from: 1.0 },
        paper: 1.55,
        unit: "deg",
        source: "Sec. IV-C, Fig. 28 (physical set-up)",
    },
];

/// The experiments of the calibration points: references and durations (s; the chirps run to
/// 8 Hz, past the frequencies they measure).
fn experiments() -> [(AxisReferences, f64); 4] {
    let deg = |d: f64| d.to_radians();
    let chirp = |a: f64| Reference::Chirp {
        amplitude: deg(a),
        f0: 0.0,
        f1: 20.0,
        duration: 10.0,
        cosine: false,
    };
    [
        (AxisReferences::paper_set(1), 3.0),
        (
            AxisReferences {
                azimuth: chirp(1.0),
                elevation: chirp(1.0),
            },
            4.0,
        ),
        (
            AxisReferences {
                azimuth: chirp(2.0),
                elevation: chirp(2.0),
            },
            4.0,
        ),
        (
            AxisReferences {
                azimuth: Reference::sine(deg(2.0), 5.0),
                elevation: Reference::cosine(deg(2.0), 5.0),
            },
            3.0,
        ),
    ]
}

/// A calibration point measured on a controller, beside the paper's figure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationResult {
    /// The point's id (`fig16`, `fig17a`, `fig17a_bw`, `fig27_3hz`, `fig27_5hz`, `fig28`).
    pub id: String,
    /// `azimuth` or `elevation`.
    pub axis: String,
    /// What is measured, in words.
    pub measure: String,
    /// `deg` (a peak), `gain` (a ratio) or `Hz` (a −3 dB frequency).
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
            let peak = t
                .iter()
                .zip(y)
                .filter(|(ti, _)| **ti >= from)
                .fold(0.0f64, |p, (_, v)| p.max(v.abs()));
            Some(peak.to_degrees())
        }
        Measure::ChirpGain { freq_hz } => {
            let pts = frequency_response(t, y, reference, 1.0);
            pts.windows(2)
                .find(|w| w[0].freq_hz <= freq_hz && w[1].freq_hz >= freq_hz)
                .map(|w| {
                    let s = if w[1].freq_hz > w[0].freq_hz {
                        (freq_hz - w[0].freq_hz) / (w[1].freq_hz - w[0].freq_hz)
                    } else {
                        0.0
                    };
                    w[0].gain + s * (w[1].gain - w[0].gain)
                })
        }
        Measure::LowestCrossingHz => crate::metrics::bandwidth(&frequency_response(t, y, reference, 1.0)),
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
            let ours = traces[p.experiment]
                .as_ref()
                .and_then(|tr| measure(&tr.t, &tr.angle(p.axis), reference, p.measure));
            let what = match p.measure {
                Measure::PeakDeg { from } => format!("peak |y| for t >= {from} s"),
                Measure::ChirpGain { freq_hz } => format!("chirp gain at {freq_hz} Hz"),
                Measure::LowestCrossingHz => "lowest -3 dB frequency of the chirp".to_string(),
            };
            CalibrationResult {
                id: p.id.into(),
                axis: ["azimuth", "elevation"][p.axis].into(),
                measure: what,
                unit: p.unit.into(),
                paper: p.paper,
                ours,
                source: p.source.into(),
            }
        })
        .collect())
}

/// The calibration part of the fit's objective: `sum (ours / paper - 1)^2 / tol^2` with `tol`
/// [`TOLERANCE`] ([`BANDWIDTH_TOLERANCE`] for the −3 dB frequency); a point that could not be
/// measured (a failed run, a chirp that never fell to −3 dB) costs as much as a 100% miss.
pub fn calibration_cost(results: &[CalibrationResult]) -> f64 {
    results
        .iter()
        .map(|r| {
            let tol = if r.unit == "Hz" { BANDWIDTH_TOLERANCE } else { TOLERANCE };
            r.ours
                .filter(|v| v.is_finite())
                .map_or(1.0, |v| v / r.paper - 1.0)
                .powi(2)
                / (tol * tol)
        })
        .sum()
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

/// A start of the fit: the tuned defaults' limits with `gains` on both axes.
pub fn fit_start(gains: PidAxis, feedforward: bool) -> PidConfig {
    PidConfig {
        azimuth: gains,
        elevation: gains,
        feedforward,
        ..PidConfig::default()
    }
}

/// One start of [`fit_paper_pid_multistart`] and where it ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitStart {
    /// The starting gains (both axes).
    pub start: PidAxis,
    /// Reference feedforward on or off.
    pub feedforward: bool,
    /// The objective reached.
    pub cost: f64,
    /// Evaluations used.
    pub evaluations: usize,
}

/// The paper-regime fit: [`fit_paper_pid`] from every one of [`FIT_STARTS`] with feedforward off
/// and on (`max_evals` evaluations each); the best result, and every start's outcome.
/// `progress(evaluations so far, best so far)` as in [`fit_paper_pid`].
pub fn fit_paper_pid_multistart(
    problem: &TuningProblem,
    max_evals: usize,
    mut progress: impl FnMut(usize, f64) -> ControlFlow<()>,
) -> Result<(TuningResult, Vec<FitStart>)> {
    let mut best: Option<TuningResult> = None;
    let mut starts = Vec::new();
    let mut done = 0;
    'outer: for feedforward in [false, true] {
        for gains in FIT_STARTS {
            let best_cost = best.as_ref().map_or(f64::INFINITY, |b| b.cost);
            let mut stopped = false;
            let r = fit_paper_pid(problem, &fit_start(gains, feedforward), max_evals, |n, c| {
                let flow = progress(done + n, c.min(best_cost));
                stopped |= flow.is_break();
                flow
            })?;
            done += r.evaluations;
            starts.push(FitStart {
                start: gains,
                feedforward,
                cost: r.cost,
                evaluations: r.evaluations,
            });
            if best.as_ref().is_none_or(|b| r.cost < b.cost) {
                best = Some(r);
            }
            if stopped {
                break 'outer;
            }
        }
    }
    let mut best = best.ok_or_else(|| GimbalError::config("max_evals", "no start was fitted"))?;
    best.evaluations = done;
    Ok((best, starts))
}

/// Fit `start`'s gains (`kp, kv, ki` of both axes) to the calibration points (see the module
/// docs) with about `max_evals` objective evaluations; `progress(evaluations, best)` as in
/// [`crate::control::tune::tune`].
pub fn fit_paper_pid(
    problem: &TuningProblem,
    start: &PidConfig,
    max_evals: usize,
    progress: impl FnMut(usize, f64) -> ControlFlow<()>,
) -> Result<TuningResult> {
    if max_evals < 7 {
        return Err(GimbalError::config(
            "max_evals",
            format!("must be >= 7 (the initial simplex), got {max_evals}"),
        ));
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
    let x0 = [
        start.azimuth.kp,
        start.azimuth.kv,
        start.azimuth.ki,
        start.elevation.kp,
        start.elevation.kv,
        start.elevation.ki,
    ]
    .map(|v| v.max(1e-6).ln());
    let (x, cost, evaluations) = nelder_mead(|x| objective(&pid_from(start, x)), &x0, 0.5, max_evals, progress);
    Ok(TuningResult {
        config: ControllerConfig::Pid(pid_from(start, &x)),
        cost,
        initial_cost,
        evaluations,
    })
}
