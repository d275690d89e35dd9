//! Python bindings (`gimbal_gym._core`): thin wrappers over the core, numpy in and out, and the
//! mapping of [`crate::GimbalError`] to Python exceptions. No physics lives here.

mod arrays;
mod batch;
mod batch_arrays;
mod batch_info;
mod bench;
mod calibrate;
mod constants;
mod control;
mod convert;
mod dynamics;
mod errors;
mod metrics;
mod nn;
mod params;
mod pickled;
mod plant;
mod progress;
mod randomize;
mod reference;
#[cfg(feature = "server")]
mod remote;
#[cfg(feature = "server")]
mod server;
mod slot;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // Load numpy's C API now: loaded lazily, a Ctrl-C during the first array-returning call
    // made the capsule import fail inside the numpy crate, which panicked. A failure here is an
    // ordinary ImportError (or KeyboardInterrupt) of `import gimbal_gym`.
    m.py().import("numpy")?;
    numpy::PyArray1::<f64>::zeros(m.py(), [0], false);
    errors::register(m)?;
    m.add_class::<params::PyParams>()?;
    dynamics::register(m)?;
    m.add_class::<randomize::PySpec>()?;
    m.add_class::<plant::PyPlant>()?;
    m.add_function(wrap_pyfunction!(randomize::sample, m)?)?;
    m.add_function(wrap_pyfunction!(randomize::paper_torques, m)?)?;
    control::register(m)?;
    reference::register(m)?;
    calibrate::register(m)?;
    metrics::register(m)?;
    m.add_class::<batch_arrays::PyBatch>()?;
    m.add_class::<nn::PyMlp>()?;
    m.add_function(wrap_pyfunction!(nn::train, m)?)?;
    m.add_function(wrap_pyfunction!(nn::dataset, m)?)?;
    m.add_function(wrap_pyfunction!(bench::raw_throughput, m)?)?;
    m.add_function(wrap_pyfunction!(bench::full_reset_cost, m)?)?;
    constants::register(m)?;
    #[cfg(feature = "server")]
    server::register(m)?;
    #[cfg(feature = "server")]
    remote::register(m)?;
    Ok(())
}
