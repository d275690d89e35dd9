//! Python bindings (`gimbal_gym._core`): thin wrappers over the core, numpy in and out, and the
//! mapping of [`crate::GimbalError`] to Python exceptions. No physics lives here.

mod arrays;
mod dynamics;
mod errors;
mod params;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_class::<params::PyParams>()?;
    dynamics::register(m)?;
    Ok(())
}
