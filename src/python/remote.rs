//! `_core.RpcClient`: the remote vector env's transport (`gimbal_gym.remote`), a thin binding of
//! [`crate::server::client::Client`]. Python builds and reads the messages; this moves their
//! bytes with the GIL released, and a Ctrl-C while it waits interrupts the call.
//!
//! One call at a time: a call holds the client's lock while it waits, without the GIL, and
//! takes the GIL back only to check for signals. Nothing that holds the GIL waits for that lock:
//! a second call (another thread, or a signal handler of this one) is refused at once, `close()`
//! during a call asks the call to end at its next check, and the getters read atomics.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, TryLockError};
use std::time::Duration;

use bytes::Bytes;
use pyo3::create_exception;
use pyo3::exceptions::{PyConnectionError, PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::types::{PyDict, PyTuple};

use super::errors;
use crate::server::client::{CallError, Client, ClientTls, ConnectError};
use crate::server::step_request::{encode_step_request, first_non_finite};
use crate::server::step_view::{self, Elements, StepView};
use crate::GimbalError;

create_exception!(
    _core,
    RpcStreamError,
    PyConnectionError,
    "The server's stream ended: `code` is the gRPC status's number (None when the client was already closed), `details` its message."
);

/// One `Process` stream to a dm_env_rpc server. `RpcClient(address, token=None, tls_ca=None,
/// tls_server_name=None, timeout=10.0)` connects (a `ConnectionError` saying why when no server
/// answers within `timeout` seconds, `None`: no limit; a `ValueError` for a wrong argument);
/// `call(request)` sends a serialized `EnvironmentRequest` and returns the serialized
/// `EnvironmentResponse`; an ended stream raises `RpcStreamError`, and closes the client.
#[pyclass(name = "RpcClient", module = "gimbal_gym._core")]
pub struct PyRpcClient {
    inner: Mutex<Client>,
    /// The client's state as of its last call, for the getters.
    closed: AtomicBool,
    last_response_len: AtomicUsize,
    /// `close()` was called during a call: the call ends at its next check.
    close_requested: AtomicBool,
}

fn stream_error(py: Python<'_>, code: Option<i32>, details: String) -> PyErr {
    let err = RpcStreamError::new_err(details.clone());
    let value = err.value(py);
    let _ = value.setattr("code", code);
    let _ = value.setattr("details", details);
    err
}

#[pymethods]
impl PyRpcClient {
    #[new]
    #[pyo3(signature = (address, token=None, tls_ca=None, tls_server_name=None, timeout=10.0))]
    fn new(
        py: Python<'_>,
        address: &str,
        token: Option<String>,
        tls_ca: Option<Vec<u8>>,
        tls_server_name: Option<String>,
        timeout: Option<f64>,
    ) -> PyResult<Self> {
        let timeout = timeout.unwrap_or(1e9);
        if !(timeout.is_finite() && timeout > 0.0 && timeout <= 1e9) {
            return Err(PyValueError::new_err(format!(
                "`timeout` must be a number of seconds in (0, 1e9] or None, got {timeout}"
            )));
        }
        if tls_ca.is_none() && tls_server_name.is_some() {
            return Err(PyValueError::new_err("tls_server_name needs tls_ca (a TLS connection)"));
        }
        let tls = tls_ca.map(|ca_pem| ClientTls {
            ca_pem,
            server_name: tls_server_name,
        });
        let address = address.to_string();
        let client = py
            .detach(|| Client::connect(&address, tls, token.as_deref(), Duration::from_secs_f64(timeout)))
            .map_err(|e| match e {
                ConnectError::Invalid(why) => PyValueError::new_err(why),
                ConnectError::Unreachable(why) => PyConnectionError::new_err(why),
            })?;
        Ok(Self {
            inner: Mutex::new(client),
            closed: AtomicBool::new(false),
            last_response_len: AtomicUsize::new(0),
            close_requested: AtomicBool::new(false),
        })
    }

    /// Send `request` (a serialized `EnvironmentRequest`) and return the serialized
    /// `EnvironmentResponse` (an in-band error is one too).
    fn call<'py>(&self, py: Python<'py>, request: &[u8]) -> PyResult<Bound<'py, PyBytes>> {
        let response = self.round_trip(py, Bytes::copy_from_slice(request))?;
        Ok(PyBytes::new(py, &response))
    }

    /// Step: send a `StepRequest` of `actions` (float64, `(n, 2)`, read in row-major order
    /// whatever its layout; `None`: no action, which only observes) as action `action_uid`,
    /// asking for observations `requested`, and return `(state, {uid: array})` read from the
    /// answer's bytes (`step_view`); an answer that is not a step (an in-band error) comes back
    /// as its serialized `EnvironmentResponse`, for the caller to read. With `bound`, a NaN or
    /// infinite action is refused before anything is sent (a `NonFiniteError` naming the
    /// element, as the in-process envs refuse it) and the actions are clipped to
    /// `[-bound, bound]`, as the in-process envs clip them. A malformed answer raises
    /// `RpcStreamError` (code 15, DATA_LOSS) and closes the client.
    #[pyo3(signature = (action_uid, actions, requested, bound=None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action_uid: u64,
        actions: Option<PyReadonlyArray2<'py, f64>>,
        requested: Vec<u64>,
        bound: Option<f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let request = match actions {
            Some(actions) => {
                let dims = actions.shape();
                let dim =
                    |d: usize| i32::try_from(d).map_err(|_| PyValueError::new_err("an action dimension above 2^31"));
                let shape = [dim(dims[0])?, dim(dims[1])?];
                let copied: Vec<f64>;
                // (`as_slice` takes a Fortran-ordered array too, whose elements are not row-major)
                let values = match (actions.is_c_contiguous(), actions.as_slice()) {
                    (true, Ok(values)) => values,
                    _ => {
                        // (not C-contiguous: its elements in row-major order)
                        copied = actions.as_array().iter().copied().collect();
                        &copied
                    }
                };
                if let Some(b) = bound {
                    if !(b.is_finite() && b >= 0.0) {
                        return Err(PyValueError::new_err(format!("bound must be finite and >= 0, got {b}")));
                    }
                    if let Some(k) = first_non_finite(values) {
                        let w = dims[1].max(1);
                        let what = format!("actions[{}, {}]", k / w, k % w);
                        return Err(errors::to_py(GimbalError::non_finite(what), "step"));
                    }
                }
                // (clipped to the bound as they are written into the request)
                encode_step_request(Some((action_uid, &shape, values)), &requested, bound)
            }
            None => encode_step_request(None, &requested, None),
        };
        let response = self.round_trip(py, request.into())?;
        match py.detach(|| step_view::read_response(&response)) {
            Ok(Some(view)) => Ok(step_tuple(py, view)?.into_any()),
            Ok(None) => Ok(PyBytes::new(py, &response).into_any()),
            Err(e) => {
                if let Ok(mut client) = self.lock() {
                    let client: &mut Client = &mut client;
                    py.detach(|| client.close());
                }
                self.closed.store(true, Ordering::Release);
                Err(stream_error(
                    py,
                    Some(15),
                    format!("the server's step answer is malformed: {e}"),
                ))
            }
        }
    }

    /// End the stream and close the connection (the server frees the stream's worlds). During
    /// a call (from another thread or a signal handler) the call ends at its next check, within
    /// 50 ms, and closes them. Idempotent.
    fn close(&self, py: Python<'_>) {
        self.close_requested.store(true, Ordering::Release);
        if let Ok(mut client) = self.lock() {
            let client: &mut Client = &mut client;
            py.detach(|| client.close());
            self.closed.store(true, Ordering::Release);
        }
    }

    /// The size of the last answer received, bytes (its serialized `EnvironmentResponse`; 0
    /// before the first).
    #[getter]
    fn last_response_bytes(&self) -> usize {
        self.last_response_len.load(Ordering::Acquire)
    }

    /// Whether the client is closed (by `close`, an ended stream or an interrupted call).
    #[getter]
    fn closed(&self) -> bool {
        self.closed.load(Ordering::Acquire) || self.close_requested.load(Ordering::Acquire)
    }
}

impl PyRpcClient {
    /// The client, unless a call holds it (a `RuntimeError`: one call at a time).
    fn lock(&self) -> PyResult<MutexGuard<'_, Client>> {
        match self.inner.try_lock() {
            Ok(client) => Ok(client),
            Err(TryLockError::Poisoned(p)) => Ok(p.into_inner()),
            Err(TryLockError::WouldBlock) => Err(PyRuntimeError::new_err(
                "the remote connection is busy with another call (from another thread, or from a signal handler during a call): one call at a time",
            )),
        }
    }

    /// `request` there and its answer back, with the GIL released; Ctrl-C interrupts.
    fn round_trip(&self, py: Python<'_>, request: Bytes) -> PyResult<Bytes> {
        let mut guard = self.lock()?;
        let client: &mut Client = &mut guard;
        if self.close_requested.load(Ordering::Acquire) && !client.is_closed() {
            py.detach(|| client.close());
        }
        let mut interrupt: Option<PyErr> = None;
        let close_requested = &self.close_requested;
        let outcome = py.detach(|| {
            client.call(request, &mut || {
                if close_requested.load(Ordering::Acquire) {
                    return true;
                }
                // at interpreter shutdown the GIL may not be taken again: give up the wait
                Python::try_attach(|py| match py.check_signals() {
                    Ok(()) => false,
                    Err(e) => {
                        interrupt = Some(e);
                        true
                    }
                })
                .unwrap_or(true)
            })
        });
        self.closed.store(client.is_closed(), Ordering::Release);
        self.last_response_len
            .store(client.last_response_len(), Ordering::Release);
        drop(guard);
        match outcome {
            Ok(response) => Ok(response),
            Err(CallError::Interrupted) => Err(interrupt.unwrap_or_else(|| {
                if self.close_requested.load(Ordering::Acquire) {
                    stream_error(py, None, "closed by close() during the call".into())
                } else {
                    PyKeyboardInterrupt::new_err("interrupted while waiting for the server")
                }
            })),
            Err(CallError::Status { code, message }) => Err(stream_error(py, Some(code), message)),
            Err(CallError::Closed(why)) => Err(stream_error(py, None, why)),
        }
    }
}

/// `(state, {uid: array})`: each observation a new array of its elements' dtype and its shape.
fn step_tuple<'py>(py: Python<'py>, view: StepView) -> PyResult<Bound<'py, PyTuple>> {
    let arrays = PyDict::new(py);
    for (uid, o) in view.observations {
        let a = match o.elements {
            Elements::F32(v) => PyArray1::from_vec(py, v).reshape(o.shape)?.into_any(),
            Elements::F64(v) => PyArray1::from_vec(py, v).reshape(o.shape)?.into_any(),
            Elements::I8(v) => PyArray1::from_vec(py, v).reshape(o.shape)?.into_any(),
            Elements::I32(v) => PyArray1::from_vec(py, v).reshape(o.shape)?.into_any(),
            Elements::I64(v) => PyArray1::from_vec(py, v).reshape(o.shape)?.into_any(),
            Elements::U8(v) => PyArray1::from_vec(py, v).reshape(o.shape)?.into_any(),
            Elements::U32(v) => PyArray1::from_vec(py, v).reshape(o.shape)?.into_any(),
            Elements::U64(v) => PyArray1::from_vec(py, v).reshape(o.shape)?.into_any(),
            Elements::Bool(v) => PyArray1::from_vec(py, v).reshape(o.shape)?.into_any(),
        };
        arrays.set_item(uid, a)?;
    }
    PyTuple::new(py, [view.state.into_pyobject(py)?.into_any(), arrays.into_any()])
}

/// `read_step_response(response)`: a serialized `EnvironmentResponse`'s step as
/// `(state, {uid: array})` (as `RpcClient.step` reads it), or `None` for another payload; a
/// `ValueError` names what in the bytes is wrong.
#[pyfunction]
fn read_step_response<'py>(py: Python<'py>, response: &[u8]) -> PyResult<Option<Bound<'py, PyTuple>>> {
    match step_view::read_response(response) {
        Ok(Some(view)) => Ok(Some(step_tuple(py, view)?)),
        Ok(None) => Ok(None),
        Err(e) => Err(PyValueError::new_err(e)),
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRpcClient>()?;
    m.add("RpcStreamError", m.py().get_type::<RpcStreamError>())?;
    m.add_function(wrap_pyfunction!(read_step_response, m)?)?;
    Ok(())
}
