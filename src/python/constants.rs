//! The core's constants and tables, exported to Python so that `gimbal_gym` reads them instead of
//! copying them.

use pyo3::prelude::*;

use super::errors;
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
    m.add_function(wrap_pyfunction!(observation_layout, m)?)?;
    Ok(())
}
