//! The environment server (cargo feature `server`): DeepMind's dm_env_rpc v1 protocol over gRPC
//! (tonic, tokio), each world a native [`crate::batch::Batch`] stepped by the same code as the
//! in-process vector env, so a seed gives bitwise-equal results. No Python here: the bindings
//! (`src/python/server.rs`) start and stop it. The protocol mapping, the security model and the
//! limits: docs/SERVER.md.

pub mod error;
pub mod proto;
pub mod service;
pub mod tensor;
pub mod world;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::watch;
use tokio_stream::StreamExt;

pub use error::{RpcError, RpcResult};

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
    /// The limits.
    pub limits: Limits,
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
    /// Check the configuration: a non-loopback address needs a token, limits are positive.
    pub fn validate(&self) -> Result<(), StartError> {
        if let Some(t) = &self.token {
            if t.is_empty() || t.chars().any(|c| c.is_whitespace() || c.is_control()) {
                return Err(StartError(
                    "--token must be non-empty, without spaces or control characters".into(),
                ));
            }
        }
        if !self.addr.ip().is_loopback() && self.token.is_none() {
            return Err(StartError(format!(
                "refusing to listen on the non-loopback address {} without --token (anyone who can reach it could run worlds)",
                self.addr.ip()
            )));
        }
        let l = self.limits;
        if l.max_worlds == 0 || l.max_envs == 0 || l.max_message_bytes < 1024 {
            return Err(StartError(
                "--max-worlds and --max-envs must be >= 1, --max-message-mb > 0".into(),
            ));
        }
        if l.max_envs > crate::batch::MAX_ENVS {
            return Err(StartError(format!(
                "--max-envs must be at most {}",
                crate::batch::MAX_ENVS
            )));
        }
        if self.worker_threads == 0 {
            return Err(StartError("worker_threads must be >= 1".into()));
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

/// Start a server on its own tokio runtime; returns once it listens.
pub fn spawn(cfg: Config) -> Result<ServerHandle, StartError> {
    cfg.validate()?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(cfg.worker_threads)
        .thread_name("gimbal-gym-server")
        .enable_all()
        .build()
        .map_err(|e| StartError(format!("cannot start the runtime: {e}")))?;
    let listener = runtime
        .block_on(tokio::net::TcpListener::bind(cfg.addr))
        .map_err(|e| StartError(format!("cannot listen on {}: {e}", cfg.addr)))?;
    let addr = listener.local_addr().map_err(|e| StartError(e.to_string()))?;
    let (stop, stopped) = watch::channel(false);
    let shared = Arc::new(service::Shared::new(cfg.limits, cfg.token.clone(), stopped.clone()));
    let svc = proto::environment_server::EnvironmentServer::new(service::EnvService::new(shared.clone()))
        .max_decoding_message_size(cfg.limits.max_message_bytes.saturating_mul(2))
        .max_encoding_message_size(usize::MAX);
    // no Nagle: a step's response must leave at once
    let incoming = tokio_stream::wrappers::TcpListenerStream::new(listener).map(|s| {
        s.inspect(|s| {
            let _ = s.set_nodelay(true);
        })
    });
    let mut signal = stopped;
    let task = runtime.spawn(async move {
        tonic::transport::Server::builder()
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
