//! The environment server (cargo feature `server`): DeepMind's dm_env_rpc v1 protocol over gRPC
//! (tonic, tokio), each world a native [`crate::batch::Batch`] stepped by the same code as the
//! in-process vector env, so a seed gives bitwise-equal results. No Python here: the bindings
//! (`src/python/server.rs`) start and stop it. The protocol mapping, the security model and the
//! limits: docs/SERVER.md.

pub mod client;
pub mod codec;
pub mod error;
pub mod proto;
pub mod service;
pub mod step_request;
pub mod step_view;
pub mod tensor;
pub mod tls;
pub mod transport;
pub mod wire;
pub mod world;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::watch;

pub use error::{RpcError, RpcResult};
pub use tls::TlsFiles;
pub use transport::ConnLimits;

/// What the server allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Worlds alive at once, over all clients.
    pub max_worlds: usize,
    /// Envs alive at once, over all worlds (so also the most in one world).
    pub max_envs: usize,
    /// The largest request, bytes: a larger one gets `RESOURCE_EXHAUSTED` in-band and the stream
    /// goes on; one above twice this is refused by the transport, which ends the stream.
    pub max_message_bytes: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_worlds: 64,
            max_envs: 65536,
            max_message_bytes: 64 << 20,
        }
    }
}

/// How to start a server.
#[derive(Clone, Debug)]
pub struct Config {
    /// Where to listen (port 0: any free port).
    pub addr: SocketAddr,
    /// The bearer token clients must send (`None`: none needed; loopback only).
    pub token: Option<String>,
    /// Serve TLS with this certificate and key (`None`: plaintext; loopback only).
    pub tls: Option<TlsFiles>,
    /// Allow a non-loopback address without TLS or a token (`--insecure`).
    pub insecure: bool,
    /// The limits.
    pub limits: Limits,
    /// The per-connection limits.
    pub connections: ConnLimits,
    /// Async worker threads (the batch work runs on tokio's blocking pool and rayon).
    pub worker_threads: usize,
}

/// Why a server could not start.
#[derive(Debug)]
pub struct StartError(pub String);

impl std::fmt::Display for StartError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for StartError {}

impl Config {
    /// Check the configuration: a non-loopback address needs TLS and a token (unless
    /// `insecure`), limits are positive.
    pub fn validate(&self) -> Result<(), StartError> {
        if let Some(t) = &self.token {
            // (an HTTP header value: a client can send visible ASCII alone)
            if t.is_empty() || !t.chars().all(|c| c.is_ascii_graphic()) {
                return Err(StartError(
                    "--token must be non-empty visible ASCII, without spaces or control characters".into(),
                ));
            }
        }
        if !self.addr.ip().is_loopback() && !self.insecure {
            let missing = match (self.tls.is_some(), self.token.is_some()) {
                (true, true) => None,
                (false, true) => Some("--tls-cert/--tls-key (the token would cross the network in clear)"),
                (true, false) => Some("--token (anyone who can reach it could run worlds)"),
                (false, false) => Some("--tls-cert/--tls-key and --token"),
            };
            if let Some(missing) = missing {
                return Err(StartError(format!(
                    "refusing to listen on the non-loopback address {} without {missing}; --insecure allows it",
                    self.addr.ip()
                )));
            }
        }
        let c = self.connections;
        if c.max_connections == 0 || c.max_streams == 0 {
            return Err(StartError(
                "--max-connections and --max-streams-per-connection must be >= 1".into(),
            ));
        }
        if c.idle_timeout.is_some_and(|d| d.is_zero())
            || c.keepalive_interval.is_some_and(|d| d.is_zero())
            || c.keepalive_timeout.is_zero()
            || c.handshake_timeout.is_zero()
        {
            return Err(StartError("the connection timeouts must be > 0 s".into()));
        }
        let l = self.limits;
        if l.max_worlds == 0 || l.max_envs == 0 || l.max_message_bytes < 1024 {
            return Err(StartError(
                "--max-worlds and --max-envs must be >= 1, --max-message-mb at least 1 KiB (1/1024)".into(),
            ));
        }
        if l.max_envs > crate::batch::MAX_ENVS {
            return Err(StartError(format!(
                "--max-envs must be at most {}",
                crate::batch::MAX_ENVS
            )));
        }
        if self.worker_threads == 0 || self.worker_threads > MAX_WORKER_THREADS {
            return Err(StartError(format!(
                "worker_threads must be in 1..={MAX_WORKER_THREADS}, got {}",
                self.worker_threads
            )));
        }
        Ok(())
    }
}

/// A running server; [`ServerHandle::shutdown`] stops it (dropping it does too).
pub struct ServerHandle {
    addr: SocketAddr,
    shared: Arc<service::Shared>,
    stop: watch::Sender<bool>,
    task: Option<tokio::task::JoinHandle<Result<(), tonic::transport::Error>>>,
    runtime: Option<tokio::runtime::Runtime>,
}

impl std::fmt::Debug for ServerHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServerHandle").field("addr", &self.addr).finish()
    }
}

/// The HTTP/2 flow-control window the server grants each stream and each connection, bytes:
/// a step's request up to this size is sent without waiting for a window update (256 KiB: the
/// actions of some 16 k envs, against HTTP/2's default of 64 KiB, which the actions of 4096 envs
/// just exceed). It also bounds what a client that is not being read can have buffered on a
/// connection (`--max-connections` of them).
pub const RECEIVE_WINDOW: u32 = 256 << 10;

/// The largest HTTP/2 frame the server accepts, bytes (fewer frames for large requests).
pub const MAX_FRAME: u32 = 256 << 10;

/// The most worker threads a server's runtime may have (`--threads`).
pub const MAX_WORKER_THREADS: usize = 1024;

/// The stack of each of the runtime's worker threads, bytes (tokio's default, set here so that
/// [`can_start_threads`] tries the same; `RUST_MIN_STACK` therefore does not change it).
const WORKER_STACK: usize = 2 << 20;

/// Whether the system lets this process start `n` more threads of `stack` bytes: they are
/// started, wait until all are (or one failed), and end. tokio's runtime builder panics when the
/// system refuses it a worker thread and then waits forever for the workers it started, so the
/// server tries first (a limit of threads, processes or address space: `ulimit -u`, `-v`, a
/// container's pids).
fn can_start_threads(n: usize, stack: usize) -> std::io::Result<()> {
    use std::sync::{Condvar, Mutex};
    let release = Arc::new((Mutex::new(false), Condvar::new()));
    let mut started = Vec::with_capacity(n);
    let mut refused = None;
    for _ in 0..n {
        let r = release.clone();
        let spawned = std::thread::Builder::new().stack_size(stack).spawn(move || {
            let (done, wake) = &*r;
            let mut d = done.lock().unwrap_or_else(|p| p.into_inner());
            while !*d {
                d = wake.wait(d).unwrap_or_else(|p| p.into_inner());
            }
        });
        match spawned {
            Ok(h) => started.push(h),
            Err(e) => {
                refused = Some(e);
                break;
            }
        }
    }
    *release.0.lock().unwrap_or_else(|p| p.into_inner()) = true;
    release.1.notify_all();
    for h in started {
        let _ = h.join();
    }
    refused.map_or(Ok(()), Err)
}

/// Start a server on its own tokio runtime; returns once it listens.
pub fn spawn(cfg: Config) -> Result<ServerHandle, StartError> {
    cfg.validate()?;
    can_start_threads(cfg.worker_threads, WORKER_STACK).map_err(|e| {
        StartError(format!(
            "cannot start the runtime's {} worker threads (the system refused one: {e}); ask for fewer",
            cfg.worker_threads
        ))
    })?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(cfg.worker_threads)
        .thread_stack_size(WORKER_STACK)
        .thread_name("gimbal-gym-server")
        .enable_all()
        .build()
        .map_err(|e| StartError(format!("cannot start the runtime: {e}")))?;
    let listener = runtime
        .block_on(tokio::net::TcpListener::bind(cfg.addr))
        .map_err(|e| StartError(format!("cannot listen on {}: {e}", cfg.addr)))?;
    let addr = listener.local_addr().map_err(|e| StartError(e.to_string()))?;
    let acceptor = cfg.tls.as_ref().map(tls::acceptor).transpose()?;
    let (stop, stopped) = watch::channel(false);
    let shared = Arc::new(service::Shared::new(
        cfg.limits,
        cfg.token.clone(),
        stopped.clone(),
        acceptor.is_some(),
        cfg.connections.idle_timeout,
    ));
    let svc = proto::environment_server::EnvironmentServer::new(service::EnvService::new(shared.clone()))
        .max_decoding_message_size(cfg.limits.max_message_bytes.saturating_mul(2))
        .max_encoding_message_size(usize::MAX);
    let c = cfg.connections;
    let (conns, incoming) = tokio::sync::mpsc::channel(64);
    runtime.spawn(transport::accept(listener, acceptor, c, conns, stopped.clone()));
    let incoming = tokio_stream::wrappers::ReceiverStream::new(incoming);
    let mut signal = stopped;
    let task = runtime.spawn(async move {
        tonic::transport::Server::builder()
            .max_concurrent_streams(c.max_streams)
            // a request larger than HTTP/2's default window of 64 KiB (the actions of 4096 envs
            // are 64 KiB and some bytes) would wait a round trip for a window update every step
            .initial_stream_window_size(RECEIVE_WINDOW)
            .initial_connection_window_size(RECEIVE_WINDOW)
            .max_frame_size(MAX_FRAME)
            .http2_keepalive_interval(c.keepalive_interval)
            .http2_keepalive_timeout(Some(c.keepalive_timeout))
            .add_service(svc)
            .serve_with_incoming_shutdown(incoming, async move {
                let _ = signal.wait_for(|s| *s).await;
            })
            .await
    });
    Ok(ServerHandle {
        addr,
        shared,
        stop,
        task: Some(task),
        runtime: Some(runtime),
    })
}

impl ServerHandle {
    /// The address it listens on (the real port when asked for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }
    /// Worlds alive.
    pub fn world_count(&self) -> usize {
        self.shared.world_count()
    }
    /// Envs alive over all worlds.
    pub fn env_count(&self) -> usize {
        self.shared.env_count()
    }
    /// Stop: no new streams, every open stream ends (its worlds destroyed), then wait up to
    /// `grace` for the connections to close.
    pub fn shutdown(mut self, grace: Duration) {
        self.stop_now(grace);
    }

    fn stop_now(&mut self, grace: Duration) {
        let _ = self.stop.send(true);
        if let (Some(rt), Some(task)) = (self.runtime.take(), self.task.take()) {
            let _ = rt.block_on(async { tokio::time::timeout(grace, task).await });
            rt.shutdown_timeout(grace);
        }
    }
}

impl Drop for ServerHandle {
    fn drop(&mut self) {
        self.stop_now(Duration::from_secs(2));
    }
}
