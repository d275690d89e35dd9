//! The core's constants and tables, exported to Python so that `gimbal_gym` reads them instead of
//! copying them.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::errors;
use crate::batch::fields::{self, info_keys, Role, Rows, Width, FIELDS};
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
    register_fields(m)?;
    // the plant parameters (src/randomize/plant_params.rs): `(name, unit, doc)`
    let params = crate::randomize::PLANT_PARAMS.iter().map(|p| (p.name, p.unit, p.doc));
    m.add("PLANT_PARAMS", PyTuple::new(py, params)?)?;
    m.add(
        "PLANT_PARAM_NAMES",
        PyTuple::new(py, crate::randomize::plant_params::names())?,
    )?;
    Ok(())
}

/// The field table (src/batch/fields.rs) and the tables derived from it, from which the envs
/// assemble their results and infos (`gimbal_gym._outputs`).
fn register_fields(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    // the batch's output buffers: `(name, dtype, shape, doc)`, the Batch's arrays
    let buffers = FIELDS.iter().map(|f| (f.name, f.dtype, f.width.python_shape(), f.doc));
    m.add("BATCH_FIELDS", PyTuple::new(py, buffers)?)?;
    // every output, a dict each
    let all = PyTuple::new(
        py,
        fields::all()
            .map(|f| {
                let d = PyDict::new(py);
                d.set_item("name", f.name)?;
                d.set_item("dtype", f.dtype)?;
                d.set_item("shape", f.width.python_shape())?;
                // entries per env (None: the observation size)
                d.set_item(
                    "width",
                    if f.width == Width::Obs {
                        None
                    } else {
                        Some(f.width.per_env(0))
                    },
                )?;
                d.set_item("role", f.role.name())?;
                d.set_item("key", if let Role::Episode(k) = f.role { Some(k) } else { None })?;
                d.set_item("query", f.query)?;
                d.set_item("settable", f.settable)?;
                d.set_item("deterministic", f.deterministic)?;
                d.set_item("rows", if f.rows == Rows::All { "all" } else { "reset" })?;
                d.set_item("doc", f.doc)?;
                Ok(d)
            })
            .collect::<PyResult<Vec<_>>>()?,
    )?;
    m.add("FIELDS", all)?;
    // the fields of the step results (gymnasium's order) and of the autoreset's bookkeeping:
    // `(role, field)`, in the order of `fields::RESULT_ROLES` (Python unpacks them by position)
    let roles = fields::RESULT_ROLES.iter().map(|r| {
        let f = FIELDS.iter().find(|f| f.role == *r).map_or("", |f| f.name);
        (r.name(), f)
    });
    m.add("RESULT_FIELDS", PyTuple::new(py, roles)?)?;
    // the step infos' keys, and where each one's value is: `(key, Batch attribute, column)`
    let keys = info_keys();
    m.add("INFO_KEYS", PyTuple::new(py, keys.iter().map(|k| k.0.as_str()))?)?;
    m.add("INFO_SOURCES", PyTuple::new(py, keys)?)?;
    // info["episode"]: its key and `(key, Batch attribute)`
    m.add("EPISODE_INFO", fields::EPISODE_INFO)?;
    m.add("EPISODE_SOURCES", PyTuple::new(py, fields::episode_keys())?)?;
    // the reset infos: `(key, query)` (`Batch.query`), and those a reset takes as options
    let reset = fields::QUERIES.iter().map(|q| (q.name, q.name));
    m.add("RESET_SOURCES", PyTuple::new(py, reset)?)?;
    let options: Vec<&str> = fields::reset_options().map(|f| f.name).collect();
    m.add("RESET_OPTIONS", PyTuple::new(py, options)?)?;
    // the server's observations: `(uid, name, wire dtype, output, query, column, rows)`
    let wire = fields::wire_observations().into_iter().map(|o| {
        let rows = if o.field.rows == Rows::All { "all" } else { "reset" };
        (o.uid, o.name, o.dtype, o.field.name, o.field.query, o.column, rows)
    });
    m.add("WIRE_OBSERVATIONS", PyTuple::new(py, wire)?)?;
    Ok(())
}
