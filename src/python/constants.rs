//! The core's constants and tables, exported to Python so that `gimbal_gym` reads them instead of
//! copying them.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::arrays::{output, rows};
use super::errors;
use crate::batch::fields::{self, info_keys, Role, Width, FIELDS};
use crate::batch::{MAX_ENVS, MAX_THREADS};
use crate::control::mlp_features::NnInput;
use crate::control::Regime;
use crate::math::State;
use crate::plant::disturbance::polynomial::{self, Polynomial, N_TERMS};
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

/// The names of the eight basis variables of Eqn 14, in the order of
/// `polynomial::basis_variables`.
const POLYNOMIAL_VARIABLES: [&str; 8] = [
    "theta_dot",
    "theta",
    "psi_dot",
    "psi",
    "psi^2",
    "psi_dot^2",
    "theta^2",
    "theta_dot^2",
];

/// The 37 term names of Eqn 14 in the order k1..k37 of `polynomial::regressors`: the eight
/// variables, their products `a*b` (`i < j`, at `polynomial::pair_index(i, j)`) and the bias "1".
fn polynomial_basis() -> Vec<String> {
    let mut names = vec![String::new(); N_TERMS];
    for (i, v) in POLYNOMIAL_VARIABLES.iter().enumerate() {
        names[i] = (*v).to_string();
        for (j, w) in POLYNOMIAL_VARIABLES.iter().enumerate().skip(i + 1) {
            names[polynomial::pair_index(i, j)] = format!("{v}*{w}");
        }
    }
    names[N_TERMS - 1] = "1".to_string();
    names
}

/// The 37 regressors of Eqn 14 (`polynomial::regressors`, the rows of Eqn 15's `A`) at `state =
/// [psi_a, psi_a_dot, theta_m, theta_m_dot]` (rad, rad/s); `(4,)` gives `(37,)`, `(N, 4)` gives
/// `(N, 37)`.
#[pyfunction]
fn polynomial_regressors<'py>(py: Python<'py>, state: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let x = rows(state, "state", 4)?;
    let n = x.batch.unwrap_or(1);
    let mut out = Vec::with_capacity(N_TERMS * n);
    for k in 0..n {
        let r = x.row(k);
        let a = polynomial::regressors(&State {
            psi: r[0],
            psi_dot: r[1],
            theta: r[2],
            theta_dot: r[3],
        });
        if !a.iter().all(|v| v.is_finite()) {
            return Err(errors::non_finite(&format!(
                "polynomial_regressors result (row {k}, overflow)"
            )));
        }
        out.extend_from_slice(&a);
    }
    output(py, out, N_TERMS, x.batch)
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
    // Eqn 14's basis (src/plant/disturbance/polynomial.rs): the term names k1..k37, Eqns 18-19 in
    // it as 37 `(yaw, pitch)` rows (N m per unit of the regressor), and the regressors themselves
    m.add("POLYNOMIAL_BASIS", PyTuple::new(py, polynomial_basis())?)?;
    let paper = Polynomial::paper();
    let paper_rows = paper.yaw.iter().zip(&paper.pitch).map(|(y, p)| (*y, *p));
    m.add("PAPER_POLYNOMIAL", PyTuple::new(py, paper_rows)?)?;
    m.add_function(wrap_pyfunction!(polynomial_regressors, m)?)?;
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
                d.set_item("rows", f.rows.name())?;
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
        let rows = o.field.rows.name();
        (o.uid, o.name, o.dtype, o.field.name, o.field.query, o.column, rows)
    });
    m.add("WIRE_OBSERVATIONS", PyTuple::new(py, wire)?)?;
    Ok(())
}
