//! The ADRC of the reproduction protocol (docs/PROTOCOL.md, "The ADRC"): tuned on the tuning
//! pulse, as the paper tuned it, under the paper PID's bandwidth: the grid point of least pulse
//! cost among those whose chirp −3 dB frequency lies in the PID's target band. The same search
//! with a Reference Set's own cost instead of the pulse's is the per-set retuning that measures
//! the paper's remark that the ADRC needs retuning for different reference sets.

use std::ops::ControlFlow;

use serde::{Deserialize, Serialize};

use super::measures::{ElevationWaveform, CHIRP_RUN_S, SINE_RUN_S};
use crate::control::adrc::{AdrcAxis, AdrcConfig};
use crate::control::closed_loop::{run, Trace};
use crate::control::protocol::AdrcSpec;
use crate::control::tune::{TuningProblem, EFFORT_WEIGHT};
use crate::control::ControllerConfig;
use crate::error::{GimbalError, Result};
use crate::metrics::{bandwidth, frequency_response, tracking};
use crate::plant::Plant;
use crate::seed::{key, Stream};

/// What the ADRC's grid search minimizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdrcObjective {
    /// The tuning pulse's cost `J` ([`TuningProblem::cost`]).
    Pulse,
    /// Reference Set `k` (1..5, 5° at k Hz, 3 s): `sum over axes of [mean |e| / A +
    /// EFFORT_WEIGHT int (u / u_max)^2 dt]`.
    Set(u32),
}

/// The ADRC with `wc`, `wo` on both channels (per unit inertia, as the PID), `b0 = 1`.
pub fn adrc_config(wc: f64, wo: f64, feedforward: bool) -> AdrcConfig {
    let a = AdrcAxis { wc, wo, b0: 1.0 };
    AdrcConfig {
        azimuth: a,
        elevation: a,
        feedforward,
        ..AdrcConfig::default()
    }
}

/// One evaluated grid point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdrcPoint {
    /// Controller bandwidth, rad/s.
    pub wc: f64,
    /// Observer bandwidth, rad/s.
    pub wo: f64,
    /// The objective's cost.
    pub cost: f64,
    /// The azimuth chirp's lowest −3 dB frequency, Hz (`None`: not reached, or the run failed).
    pub bandwidth_hz: Option<f64>,
}

/// The outcome of an ADRC search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdrcTuning {
    /// What was minimized.
    pub objective: AdrcObjective,
    /// The band the −3 dB frequency had to lie in, Hz.
    pub band_hz: [f64; 2],
    /// Grid points evaluated.
    pub evaluations: usize,
    /// Grid points in the band.
    pub in_band: usize,
    /// No point was in the band: the chosen one is the nearest to its centre.
    pub fallback: bool,
    /// The chosen point.
    pub chosen: AdrcPoint,
    /// Its configuration.
    pub config: AdrcConfig,
}

fn trace(problem: &TuningProblem, cfg: &AdrcConfig, refs: &crate::reference::AxisReferences, s: f64) -> Result<Trace> {
    let mut c = ControllerConfig::Adrc(cfg.clone()).build()?;
    let mut plant = Plant::new(problem.plant.clone(), key(0, 0, 0, Stream::Noise))?;
    run(&mut plant, c.as_mut(), refs, s)
}

/// The cost of `cfg` under `objective` (`1e6` for a failed or diverging run, as the pulse's).
pub fn objective_cost(
    problem: &TuningProblem,
    cfg: &AdrcConfig,
    objective: AdrcObjective,
    waveform: ElevationWaveform,
) -> f64 {
    match objective {
        AdrcObjective::Pulse => problem.cost(&ControllerConfig::Adrc(cfg.clone())),
        AdrcObjective::Set(k) => {
            let a = 5f64.to_radians();
            let Ok(tr) = trace(problem, cfg, &waveform.sinusoid(a, f64::from(k)), SINE_RUN_S) else {
                return 1e6;
            };
            let dt = problem.plant.options.control_dt;
            let j: f64 = (0..2)
                .map(|axis| {
                    let effort: f64 = tr
                        .command
                        .iter()
                        .map(|u| (u[axis] / cfg.torque_limit[axis]).powi(2) * dt)
                        .sum();
                    tracking(&tr.error(axis)).mean_abs / a + EFFORT_WEIGHT * effort
                })
                .sum();
            if j.is_finite() {
                j
            } else {
                1e6
            }
        }
    }
}

/// The azimuth −3 dB frequency of `cfg` on the protocol's 1° chirp, Hz.
pub fn chirp_bandwidth(problem: &TuningProblem, cfg: &AdrcConfig, waveform: ElevationWaveform) -> Option<f64> {
    let chirp = waveform.chirp(1f64.to_radians());
    let tr = trace(problem, cfg, &chirp, CHIRP_RUN_S).ok()?;
    bandwidth(&frequency_response(&tr.t, &tr.angle(0), &chirp.azimuth, 1.0))
}

/// Search the protocol's ADRC grid for the point of least `objective` cost whose chirp −3 dB
/// frequency lies in `band_hz` (`progress(done, total)` after each point; `Break` stops it with
/// an error).
pub fn tune_adrc(
    problem: &TuningProblem,
    spec: &AdrcSpec,
    objective: AdrcObjective,
    feedforward: bool,
    band_hz: [f64; 2],
    waveform: ElevationWaveform,
    mut progress: impl FnMut(usize, usize) -> ControlFlow<()>,
) -> Result<AdrcTuning> {
    if let AdrcObjective::Set(k) = objective {
        if !(1..=5).contains(&k) {
            return Err(GimbalError::config(
                "objective",
                format!("reference set must be 1..5, got {k}"),
            ));
        }
    }
    let total = spec.budget_evaluations;
    let mut points = Vec::with_capacity(total);
    for wc in spec.grid.wc.values() {
        for &ratio in &spec.grid.wo_over_wc {
            let cfg = adrc_config(wc, wc * ratio, feedforward);
            points.push(AdrcPoint {
                wc,
                wo: wc * ratio,
                cost: objective_cost(problem, &cfg, objective, waveform),
                bandwidth_hz: chirp_bandwidth(problem, &cfg, waveform),
            });
            if progress(points.len(), total).is_break() {
                return Err(GimbalError::config("progress", "the ADRC tuning was stopped"));
            }
        }
    }
    let in_band = |p: &&AdrcPoint| p.bandwidth_hz.is_some_and(|b| b >= band_hz[0] && b <= band_hz[1]);
    let n_in = points.iter().filter(in_band).count();
    let centre = 0.5 * (band_hz[0] + band_hz[1]);
    let chosen = if n_in > 0 {
        points.iter().filter(in_band).min_by(|a, b| a.cost.total_cmp(&b.cost))
    } else {
        let off = |p: &AdrcPoint| p.bandwidth_hz.map_or(f64::INFINITY, |b| (b - centre).abs());
        points.iter().min_by(|a, b| off(a).total_cmp(&off(b)))
    }
    .cloned()
    .ok_or_else(|| GimbalError::config("protocol.adrc.grid", "the grid is empty"))?;
    Ok(AdrcTuning {
        objective,
        band_hz,
        evaluations: points.len(),
        in_band: n_in,
        fallback: n_in == 0,
        config: adrc_config(chosen.wc, chosen.wo, feedforward),
        chosen,
    })
}
