//! The reproduction protocol and the paper regime's calibration for Python
//! (`gimbal_gym.controllers.protocol`, `calibrate`, `calibration`, `tune`, `tune_adrc`,
//! `gimbal_gym.metrics.peak_error`): thin wrappers over `control::protocol`,
//! `control::calibrate` and `metrics::peak`.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::arrays::vector;
use super::convert::{json_to_py, to_json_value, value_to_py, Context};
use super::errors;
use super::progress::Progress;
use crate::control::calibrate::{
    calibrate as run_calibration, calibration as measure_targets, presets_value, tune_adrc as run_tune_adrc,
    tune_regime, AdrcObjective, ElevationWaveform,
};
use crate::control::protocol::{protocol as shipped_protocol, PROTOCOL_JSON};
use crate::control::tune::{start_for, TuningProblem, DEFAULT_EVALUATIONS};

const _: () = assert!(DEFAULT_EVALUATIONS == 300, "keep tune()'s default in step");
use crate::control::{ControllerConfig, Regime};
use crate::metrics::PeakMetric;

/// The protocol file (`src/control/presets/protocol.json`) as a dict.
#[pyfunction]
pub(crate) fn protocol(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    shipped_protocol().context("protocol")?;
    json_to_py(py, PROTOCOL_JSON)
}

/// The shipped paper-regime preset file (`src/control/presets/paper.json`, the calibration's
/// outcome) as a dict.
#[pyfunction]
pub(crate) fn shipped_presets(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    value_to_py(py, crate::control::regime::paper_presets_value().context("presets")?)
}

/// Every target of the protocol measured on `controller` (a PID) on the `paper` plant, with the
/// elevation reference `elevation` ("cosine", the protocol's, "sine" or "zero"): `{"targets":
/// [{"id", "source", "what", "unit", "paper", "tolerance", "ours", "met"}], "measured": {...}}`.
#[pyfunction]
#[pyo3(signature = (controller, elevation="cosine"))]
pub(crate) fn calibration<'py>(
    py: Python<'py>,
    controller: &Bound<'py, PyAny>,
    elevation: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let waveform = ElevationWaveform::parse(elevation)?;
    let cfg: ControllerConfig = serde_json::from_value(to_json_value(&controller.getattr("config")?, "controller")?)
        .map_err(|e| errors::invalid_config("controller", &e.to_string()))?;
    let ControllerConfig::Pid(pid) = cfg else {
        return Err(PyValueError::new_err(
            "invalid `controller`: the calibration targets are measured on a PID (gimbal_gym.controllers.PID)",
        ));
    };
    let problem = TuningProblem::default();
    let (targets, measured) = py
        .detach(|| measure_targets(&problem, &pid, waveform))
        .context("calibration")?;
    value_to_py(
        py,
        &serde_json::json!({"targets": crate::config::to_value(&targets), "measured": crate::config::to_value(&measured)}),
    )
}

/// Run the protocol's calibration (the PID fit and the ADRC at its bandwidth; minutes) with the
/// elevation reference `elevation`; returns the preset file it makes (`presets/paper.json`'s
/// form). `progress(done, total)` is called as it goes when given.
#[pyfunction]
#[pyo3(signature = (progress=None, elevation="cosine"))]
pub(crate) fn calibrate<'py>(
    py: Python<'py>,
    progress: Option<Bound<'py, PyAny>>,
    elevation: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let waveform = ElevationWaveform::parse(elevation)?;
    let problem = TuningProblem::default();
    let mut report = Progress::new(progress, "progress")?;
    let r = py
        .detach(|| run_calibration(&problem, waveform, |n, total| report.cost(n, total as f64, n % 10 == 0)))
        .context("calibrate");
    let cal = report.finish(r)?;
    value_to_py(py, &presets_value(&cal))
}

/// Rerun the tuning of "pid" or "adrc" that produced `regime`'s preset: under "tuned" the pulse
/// tuning (`max_evals` evaluations; `{"config", "cost", "initial_cost", "evaluations"}`), under
/// "paper" the protocol's calibration (`calibrate()`: the preset file; `max_evals` does not
/// apply). `progress(evaluations, best_cost)` is called as it goes when given (under "paper" the
/// second value is NaN).
#[pyfunction]
#[pyo3(signature = (controller="pid", max_evals=300, progress=None, regime="tuned"))]
pub(crate) fn tune<'py>(
    py: Python<'py>,
    controller: &str,
    #[pyo3(from_py_with = super::arrays::max_evals_arg)] max_evals: usize,
    progress: Option<Bound<'py, PyAny>>,
    regime: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let regime = Regime::parse(regime)?;
    start_for(controller)?;
    let problem = TuningProblem::default();
    let mut report = Progress::new(progress, "progress")?;
    let mut last = 0;
    let r = py
        .detach(|| {
            tune_regime(&problem, controller, regime, max_evals, |n, c| {
                let call_back = n >= last + 5;
                if call_back {
                    last = n;
                }
                report.cost(n, c, call_back)
            })
        })
        .context("tune");
    let r = report.finish(r)?;
    value_to_py(py, &r)
}

/// The protocol's ADRC search: the least `objective` cost ("pulse", or "set1".."set5" for a
/// Reference Set's own cost) on the protocol's grid among the points whose chirp -3 dB
/// frequency lies in `band_hz` (default: the PID's target band), with reference feedforward iff
/// `feedforward`, the elevation reference `elevation`. Returns `{"objective", "band_hz",
/// "evaluations", "in_band", "fallback", "chosen": {"wc", "wo", "cost", "bandwidth_hz"},
/// "config"}`.
#[pyfunction]
#[pyo3(signature = (objective="pulse", feedforward=false, band_hz=None, elevation="cosine", progress=None))]
pub(crate) fn tune_adrc<'py>(
    py: Python<'py>,
    objective: &str,
    feedforward: bool,
    band_hz: Option<(f64, f64)>,
    elevation: &str,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let objective = match objective {
        "pulse" => AdrcObjective::Pulse,
        s => match s.strip_prefix("set").and_then(|k| k.parse::<u32>().ok()) {
            Some(k) if (1..=5).contains(&k) => AdrcObjective::Set(k),
            _ => {
                return Err(errors::invalid_config(
                    "objective",
                    &format!("unknown objective {s:?}; expected pulse or set1..set5"),
                ))
            }
        },
    };
    let waveform = ElevationWaveform::parse(elevation)?;
    let p = shipped_protocol().context("protocol")?;
    let band = match band_hz {
        Some((lo, hi)) if lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi => [lo, hi],
        Some((lo, hi)) => {
            return Err(errors::invalid_config(
                "band_hz",
                &format!("must be finite with 0 < low <= high, got ({lo}, {hi})"),
            ))
        }
        None => crate::control::calibrate::bandwidth_band(p).context("protocol")?,
    };
    let problem = TuningProblem::default();
    let mut report = Progress::new(progress, "progress")?;
    let r = py
        .detach(|| {
            run_tune_adrc(&problem, &p.adrc, objective, feedforward, band, waveform, |n, total| {
                report.cost(n, total as f64, n % 10 == 0)
            })
        })
        .context("tune_adrc");
    let r = report.finish(r)?;
    value_to_py(py, &crate::config::to_value(&r))
}

/// The peak error `metric` (one of `PEAK_METRICS`) of the response `y` to the reference `r`
/// (same units), sampled at the times `t` (s), for a sinusoid of `amplitude` at `freq_hz`, the
/// steady state from `from_s` s (see `metrics::peak`). None when no sample lies there.
#[pyfunction]
#[pyo3(signature = (metric, t, r, y, amplitude, freq_hz, from_s=1.0))]
pub(crate) fn peak_error(
    metric: &str,
    t: &Bound<'_, PyAny>,
    r: &Bound<'_, PyAny>,
    y: &Bound<'_, PyAny>,
    amplitude: f64,
    freq_hz: f64,
    from_s: f64,
) -> PyResult<Option<f64>> {
    let m = PeakMetric::parse(metric).ok_or_else(|| {
        let ids: Vec<&str> = PeakMetric::ALL.iter().map(|m| m.id()).collect();
        errors::invalid_config(
            "metric",
            &format!("unknown metric {metric:?}; expected one of {}", ids.join(", ")),
        )
    })?;
    let (t, r, y) = (vector(t, "t")?, vector(r, "r")?, vector(y, "y")?);
    if t.len() != r.len() || t.len() != y.len() {
        return Err(PyValueError::new_err(format!(
            "t, r and y must have the same length, got {}, {} and {}",
            t.len(),
            r.len(),
            y.len()
        )));
    }
    // (a sinusoid's amplitude and frequency are positive; the steady state starts at t >= 0)
    for (name, v, positive) in [
        ("amplitude", amplitude, true),
        ("freq_hz", freq_hz, true),
        ("from_s", from_s, false),
    ] {
        let ok = v.is_finite() && if positive { v > 0.0 } else { v >= 0.0 };
        if !ok {
            let bound = if positive { "> 0" } else { ">= 0" };
            return Err(errors::invalid_config(
                name,
                &format!("must be finite and {bound}, got {v}"),
            ));
        }
    }
    Ok(m.value(&t, &r, &y, amplitude, freq_hz, from_s))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("PROTOCOL_JSON", PROTOCOL_JSON)?;
    m.add(
        "PEAK_METRICS",
        PeakMetric::ALL.iter().map(|m| m.id()).collect::<Vec<_>>(),
    )?;
    m.add_function(wrap_pyfunction!(protocol, m)?)?;
    m.add_function(wrap_pyfunction!(shipped_presets, m)?)?;
    m.add_function(wrap_pyfunction!(calibration, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_function(wrap_pyfunction!(tune_adrc, m)?)?;
    m.add_function(wrap_pyfunction!(peak_error, m)?)?;
    Ok(())
}
