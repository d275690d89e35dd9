//! `_core.Server`: start the dm_env_rpc server (src/server/) in this process, on its own tokio
//! runtime, and stop it. Thin: the server knows nothing of Python.

use std::net::{IpAddr, SocketAddr};
use std::sync::Mutex;
use std::time::Duration;

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

use crate::server::{self, Config, ConnLimits, Limits, ServerHandle, TlsFiles};

/// A running server. `Server(host, port, token=None, max_worlds=64, max_envs=65536,
/// max_message_mb=64.0, worker_threads=None, tls_cert=None, tls_key=None, insecure=False,
/// max_connections=1024, max_streams_per_connection=16, idle_timeout=300.0, keepalive=30.0,
/// keepalive_timeout=20.0, handshake_timeout=10.0)` starts it (port 0: a free port; times in
/// seconds, `idle_timeout`/`keepalive` 0: never); `stop()` ends it.
#[pyclass(name = "Server", module = "gimbal_gym._core")]
pub struct PyServer {
    handle: Mutex<Option<ServerHandle>>,
    addr: SocketAddr,
    tls: bool,
}

/// `name` as a duration of `s` seconds; 0 is "never" where `optional`.
fn seconds(name: &str, s: Option<f64>, optional: bool) -> PyResult<Option<Duration>> {
    match s {
        None if optional => Ok(None),
        Some(v) if optional && v == 0.0 => Ok(None),
        Some(v) if v.is_finite() && v > 0.0 && v <= 1e9 => Ok(Some(Duration::from_secs_f64(v))),
        other => Err(PyValueError::new_err(format!(
            "`{name}` must be a number of seconds in (0, 1e9]{}, got {}",
            if optional { " (or 0: never)" } else { "" },
            other.map_or("None".to_string(), |v| v.to_string())
        ))),
    }
}

#[pymethods]
impl PyServer {
    #[new]
    #[pyo3(signature = (host="127.0.0.1", port=0, token=None, max_worlds=64, max_envs=65536, max_message_mb=64.0, worker_threads=None, tls_cert=None, tls_key=None, insecure=false, max_connections=1024, max_streams_per_connection=16, idle_timeout=300.0, keepalive=30.0, keepalive_timeout=20.0, handshake_timeout=10.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        host: &str,
        port: u16,
        token: Option<String>,
        max_worlds: usize,
        max_envs: usize,
        max_message_mb: f64,
        worker_threads: Option<usize>,
        tls_cert: Option<std::path::PathBuf>,
        tls_key: Option<std::path::PathBuf>,
        insecure: bool,
        max_connections: usize,
        max_streams_per_connection: u32,
        idle_timeout: f64,
        keepalive: f64,
        keepalive_timeout: f64,
        handshake_timeout: f64,
    ) -> PyResult<Self> {
        let ip: IpAddr = match host {
            "localhost" => IpAddr::from([127, 0, 0, 1]),
            h => h
                .trim_start_matches('[')
                .trim_end_matches(']')
                .parse()
                .map_err(|_| PyValueError::new_err(format!("host must be an IP address, got {host:?}")))?,
        };
        if !(max_message_mb > 0.0 && max_message_mb <= 2047.0) {
            return Err(PyValueError::new_err(format!(
                "max_message_mb must be in (0, 2047], got {max_message_mb}"
            )));
        }
        let tls = match (tls_cert, tls_key) {
            (Some(cert), Some(key)) => Some(TlsFiles { cert, key }),
            (None, None) => None,
            _ => {
                return Err(PyValueError::new_err(
                    "tls_cert and tls_key go together: give both or neither",
                ))
            }
        };
        let threads =
            worker_threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get().min(4)));
        let never = || Duration::ZERO;
        let cfg = Config {
            addr: SocketAddr::new(ip, port),
            token,
            tls,
            insecure,
            limits: Limits {
                max_worlds,
                max_envs,
                max_message_bytes: (max_message_mb * (1u64 << 20) as f64) as usize,
            },
            connections: ConnLimits {
                max_connections,
                max_streams: max_streams_per_connection,
                idle_timeout: seconds("idle_timeout", Some(idle_timeout), true)?,
                keepalive_interval: seconds("keepalive", Some(keepalive), true)?,
                keepalive_timeout: seconds("keepalive_timeout", Some(keepalive_timeout), false)?.unwrap_or_else(never),
                handshake_timeout: seconds("handshake_timeout", Some(handshake_timeout), false)?.unwrap_or_else(never),
            },
            worker_threads: threads,
        };
        cfg.validate().map_err(|e| PyValueError::new_err(e.0))?;
        let tls = cfg.tls.is_some();
        let handle = py.detach(|| server::spawn(cfg)).map_err(|e| PyOSError::new_err(e.0))?;
        let addr = handle.local_addr();
        Ok(Self {
            handle: Mutex::new(Some(handle)),
            addr,
            tls,
        })
    }

    /// Whether it serves TLS.
    #[getter]
    fn tls(&self) -> bool {
        self.tls
    }
    /// `HOST:PORT` it listens on (the real port for port 0).
    #[getter]
    fn address(&self) -> String {
        self.addr.to_string()
    }
    #[getter]
    fn host(&self) -> String {
        self.addr.ip().to_string()
    }
    #[getter]
    fn port(&self) -> u16 {
        self.addr.port()
    }
    /// Worlds alive (0 once stopped).
    fn world_count(&self) -> usize {
        self.handle
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .as_ref()
            .map_or(0, |h| h.world_count())
    }
    /// Envs alive over all worlds.
    fn env_count(&self) -> usize {
        self.handle
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .as_ref()
            .map_or(0, |h| h.env_count())
    }
    /// Whether it still runs.
    #[getter]
    fn running(&self) -> bool {
        self.handle.lock().unwrap_or_else(|p| p.into_inner()).is_some()
    }
    /// Stop: open streams end (their worlds destroyed), waiting up to `grace` seconds for the
    /// connections to close. Idempotent.
    #[pyo3(signature = (grace=2.0))]
    fn stop(&self, py: Python<'_>, grace: f64) -> PyResult<()> {
        if !(grace >= 0.0 && grace.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "grace must be >= 0 seconds, got {grace}"
            )));
        }
        let h = self.handle.lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(h) = h {
            py.detach(|| h.shutdown(Duration::from_secs_f64(grace)));
        }
        Ok(())
    }
    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }
    #[pyo3(signature = (*_args))]
    fn __exit__(&self, py: Python<'_>, _args: &Bound<'_, pyo3::types::PyTuple>) -> PyResult<bool> {
        self.stop(py, 2.0)?;
        Ok(false)
    }
    fn __repr__(&self) -> String {
        format!(
            "Server(address={:?}, running={})",
            self.addr.to_string(),
            self.running()
        )
    }
}

/// Register `Server` and `SERVER_OBSERVATIONS` (uid, name), from the field table.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyServer>()?;
    let obs: Vec<(u64, &str)> = server::world::observations()
        .iter()
        .map(|o| (o.uid, o.name.as_str()))
        .collect();
    m.add("SERVER_OBSERVATIONS", obs)?;
    Ok(())
}
