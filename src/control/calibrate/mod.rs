//! The paper regime's calibration: the reproduction protocol of docs/PROTOCOL.md
//! (`presets/protocol.json`, [`crate::control::protocol`]) executed. It fits the PID to the
//! protocol's targets ([`search`]), keeps the admissible set and its three members, picks the
//! peak metric, and tunes the ADRC at the PID's bandwidth ([`adrc`]); the outcome is the paper
//! regime's preset file, `presets/paper.json` (`gimbal-gym tune --regime paper --out
//! src/control/presets/paper.json`).
//!
//! The targets ([`measures`]) are calibration, never reproduction: the reproduction reports them
//! as `calibrated` and predicts everything else from the members.

pub mod adrc;
pub mod measures;
pub mod search;

use std::ops::ControlFlow;

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

pub use crate::control::protocol::TARGET_IDS;
pub use adrc::{tune_adrc, AdrcObjective, AdrcTuning};
pub use measures::{measure, ElevationWaveform, Measured};
pub use search::{fit_pid, GridPoint, Member, PidFit};

use super::protocol::{protocol, Protocol};
use super::tune::{tune, TuningProblem, TuningResult};
use super::{PidConfig, Regime};
use crate::error::{GimbalError, Result};

/// The command that reproduces the shipped paper-regime presets.
pub const COMMAND: &str = "gimbal-gym tune --regime paper --out src/control/presets/paper.json";

/// A target measured on a PID, beside the paper's figure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetResult {
    /// The target's id.
    pub id: String,
    /// Where the paper gives it.
    pub source: String,
    /// What is measured.
    pub what: String,
    /// `gain`, `Hz`, `deg` or `%`.
    pub unit: String,
    /// The paper's figure.
    pub paper: f64,
    /// The tolerance.
    pub tolerance: f64,
    /// Ours (`None`: not measurable).
    pub ours: Option<f64>,
    /// Within the tolerance.
    pub met: bool,
}

/// Every target of the protocol measured on `pid` (the elevation reference of `waveform`), and
/// the measurements themselves.
pub fn calibration(
    problem: &TuningProblem,
    pid: &PidConfig,
    waveform: ElevationWaveform,
) -> Result<(Vec<TargetResult>, Measured)> {
    let p = protocol()?;
    let m = measure(problem, pid, waveform)?;
    let targets = p
        .targets
        .iter()
        .map(|t| {
            let ours = m.target(&t.id);
            TargetResult {
                id: t.id.clone(),
                source: t.source.clone(),
                what: t.what.clone(),
                unit: t.unit.clone(),
                paper: t.paper,
                tolerance: t.tolerance,
                ours,
                met: t.met(ours),
            }
        })
        .collect();
    Ok((targets, m))
}

/// The outcome of the protocol's calibration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperCalibration {
    /// The elevation reference it ran with (the protocol's is `cosine`).
    pub elevation: ElevationWaveform,
    /// The PID fit.
    pub pid: PidFit,
    /// The ADRC, tuned on the pulse at the PID's bandwidth.
    pub adrc: AdrcTuning,
}

/// The band of the PID's −3 dB target, Hz.
pub fn bandwidth_band(p: &Protocol) -> Result<[f64; 2]> {
    let t = p.target("fig17a_bw")?;
    Ok([t.paper - t.tolerance, t.paper + t.tolerance])
}

/// Run the protocol's calibration (`progress(done, total)` over both searches).
pub fn calibrate(
    problem: &TuningProblem,
    waveform: ElevationWaveform,
    mut progress: impl FnMut(usize, usize) -> ControlFlow<()>,
) -> Result<PaperCalibration> {
    let p = protocol()?;
    let total = search::evaluations(p) + p.adrc.budget_evaluations;
    let pid = fit_pid(problem, p, waveform, |n, _| progress(n, total))?;
    let done = pid.evaluations;
    let feedforward = pid.members[0].point.feedforward;
    let adrc = tune_adrc(
        problem,
        &p.adrc,
        AdrcObjective::Pulse,
        feedforward,
        bandwidth_band(p)?,
        waveform,
        |n, _| progress(done + n, total),
    )?;
    Ok(PaperCalibration {
        elevation: waveform,
        pid,
        adrc,
    })
}

fn gains(pt: &GridPoint) -> Value {
    json!({"kp": pt.kp, "kv": pt.kv, "ki": pt.ki, "kd": 0.0})
}

/// The paper regime's preset file (`presets/paper.json`) for a calibration.
pub fn presets_value(cal: &PaperCalibration) -> Value {
    let pid = &cal.pid;
    let centre = &pid.members[0].point;
    let chosen = pid.chosen();
    let admissible: Vec<Value> = chosen
        .admissible
        .iter()
        .map(|pt| json!([pt.kp, pt.kv, pt.ki, pt.measured.table2_inverse_mean]))
        .collect();
    let structures: Vec<Value> = pid
        .structures
        .iter()
        .map(|s| {
            json!({"structure": s.structure, "evaluations": s.evaluations,
                   "admissible_points": s.admissible.len(), "least_miss": s.best.miss,
                   "least_miss_point": {"gains": gains(&s.best), "measured": s.best.measured}})
        })
        .collect();
    let members: Vec<Value> = pid
        .members
        .iter()
        .map(|m| {
            json!({"name": m.name, "gains": gains(&m.point), "feedforward": m.point.feedforward,
                        "miss": m.point.miss, "measured": m.point.measured})
        })
        .collect();
    let a = &cal.adrc;
    json!({
        "about": "The paper regime's controller presets (src/control/regime.rs), the outcome of the reproduction \
                  protocol's calibration (docs/PROTOCOL.md, src/control/presets/protocol.json; \
                  src/control/calibrate/). Generated: do not edit by hand; `command` regenerates it.",
        "command": COMMAND,
        "pid": {
            "command": COMMAND,
            "procedure": "src/control/calibrate/search.rs: kp, kv, ki (both axes alike, kd = 0) and the structure on \
                          the protocol's two-stage grid; the admissible set's central member (the least miss of the \
                          targets)",
            "config": {"azimuth": gains(centre), "elevation": gains(centre), "feedforward": centre.feedforward},
            "calibration": {
                "protocol": "src/control/presets/protocol.json",
                "elevation": cal.elevation,
                "structure": pid.structure,
                "admissible": pid.admissible,
                "fig16_compatible": pid.fig16_compatible,
                "evaluations": pid.evaluations,
                "structures": structures,
                "members": members,
                "admissible_points": {"columns": ["kp", "kv", "ki", "table2_inverse_mean"], "rows": admissible},
                "peak_metric": pid.peak_metric,
            }
        },
        "adrc": {
            "command": COMMAND,
            "procedure": "src/control/calibrate/adrc.rs: wc, wo (both channels alike) on the protocol's grid, the \
                          least tuning-pulse cost among the points whose chirp -3 dB frequency lies in the PID's \
                          target band",
            "config": {"azimuth": {"wc": a.config.azimuth.wc, "wo": a.config.azimuth.wo, "b0": 1.0},
                       "elevation": {"wc": a.config.elevation.wc, "wo": a.config.elevation.wo, "b0": 1.0},
                       "feedforward": a.config.feedforward},
            "tuning": a,
        },
        "inverse": {
            "command": "none: the paper regime's PID under the tuned compensation settings",
            "procedure": "the inverse-model compensation of Figs. 19-20 on the paper regime's PID",
            "config": {}
        }
    })
}

/// The tuning of `name` ("pid" or "adrc") that produced `regime`'s preset, as JSON: under
/// `tuned` the pulse tuning ([`tune`], `max_evals` evaluations) as a [`TuningResult`]; under
/// `paper` the protocol's calibration ([`calibrate`]; `max_evals` does not apply) as the preset
/// file of [`presets_value`].
pub fn tune_regime(
    problem: &TuningProblem,
    name: &str,
    regime: Regime,
    max_evals: usize,
    mut progress: impl FnMut(usize, f64) -> ControlFlow<()>,
) -> Result<Value> {
    let start = super::tune::start_for(name)?;
    match regime {
        Regime::Tuned => {
            let r: TuningResult = tune(problem, &start, max_evals, progress)?;
            serde_json::to_value(r).map_err(|e| GimbalError::config("tune", e.to_string()))
        }
        Regime::Paper => {
            let cal = calibrate(problem, ElevationWaveform::Cosine, |n, _| progress(n, f64::NAN))?;
            Ok(presets_value(&cal))
        }
    }
}

/// The shipped paper regime's calibration block (`pid.calibration` of `presets/paper.json`).
pub fn shipped_calibration() -> Result<Value> {
    super::regime::paper_presets_value()?
        .get("pid")
        .and_then(|p| p.get("calibration"))
        .cloned()
        .ok_or_else(|| GimbalError::config("presets.paper", "no pid.calibration block"))
}
