//! The core's constants and tables, exported to Python so that `gimbal_gym` reads them instead of
//! copying them.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::errors;
use crate::batch::fields::{info_keys, FIELDS};
use crate::batch::{MAX_ENVS, MAX_THREADS};
use crate::control::mlp_features::NnInput;
use crate::control::Regime;
use crate::task::observation::{self, ObsField};
use crate::task::TaskKind;

/// The observation layout of `task` ("compensation", "tracking" or "stabilization"), with the
/// privileged entries appended if `privileged`: one `(name, size, unit, description)` per block.
#[pyfunction]
#[pyo3(signature = (task, privileged=false))]
fn observation_layout(
    task: &str,
    privileged: bool,
) -> PyResult<Vec<(&'static str, usize, &'static str, &'static str)>> {
    let kind = TaskKind::ALL.into_iter().find(|k| k.name() == task).ok_or_else(|| {
        let names: Vec<_> = TaskKind::ALL.iter().map(|k| k.name()).collect();
        errors::invalid_config("task", &format!("unknown task {task:?}; expected {}", names.join(", ")))
    })?;
    let extra: &[ObsField] = if privileged { &observation::PRIVILEGED } else { &[] };
    Ok(observation::layout(kind)
        .iter()
        .chain(extra)
        .map(|f| (f.name, f.size, f.unit, f.description))
        .collect())
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("OBS_BOUND", f64::from(observation::OBS_BOUND))?;
    m.add("MAX_ENVS", MAX_ENVS)?;
    m.add("MAX_THREADS", MAX_THREADS)?;
    m.add("PRESETS", PyTuple::new(py, crate::randomize::PRESETS)?)?;
    m.add("TASK_KEYS", PyTuple::new(py, crate::task::config::TASK_KEYS)?)?;
    m.add("REGIMES", PyTuple::new(py, Regime::ALL.map(Regime::name))?)?;
    m.add("NN_INPUTS", PyTuple::new(py, NnInput::ALL.map(NnInput::name))?)?;
    m.add("PLANT_KEYS", PyTuple::new(py, crate::plant::PLANT_KEYS)?)?;
    // each task's observation size without the privileged entries
    let dims = PyDict::new(py);
    for k in TaskKind::ALL {
        dims.set_item(k.name(), k.obs_dim(false))?;
    }
    m.add("OBS_DIMS", dims)?;
    m.add_function(wrap_pyfunction!(observation_layout, m)?)?;
    // the batch's output fields (src/batch/fields.rs): `(name, dtype, shape, doc)`
    let fields = FIELDS.iter().map(|f| (f.name, f.dtype, f.width.python_shape(), f.doc));
    m.add("BATCH_FIELDS", PyTuple::new(py, fields)?)?;
    // the step infos' keys, and where each one's value is: `(key, Batch attribute, column)`
    let keys = info_keys();
    m.add("INFO_KEYS", PyTuple::new(py, keys.iter().map(|k| k.0.as_str()))?)?;
    m.add("INFO_SOURCES", PyTuple::new(py, keys)?)?;
    Ok(())
}
