//! The `Environment` service: one task per stream (a connection in the protocol's sense),
//! requests handled in order, the batch work on tokio's blocking pool, the responses through a
//! small bounded channel (a client that stops reading stops the server reading its requests, so
//! its memory stays bounded), and the worlds a stream created destroyed when it ends.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use prost::Message;
use tokio::sync::{mpsc, watch};
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Code, Request, Response, Status, Streaming};

use super::error::{RpcError, RpcResult};
use super::proto::environment_request::Payload as Req;
use super::proto::environment_response::Payload as Resp;
use super::proto::environment_server::Environment;
use super::proto::*;
use super::transport::ConnInfo;
use super::world::{World, WorldSettings};
use super::Limits;

/// Responses queued per stream before the server waits for the client to read.
pub const RESPONSE_QUEUE: usize = 2;

struct Entry {
    owner: u64,
    envs: usize,
    world: Arc<Mutex<World>>,
}

/// What every stream shares: the limits and the worlds.
pub struct Shared {
    limits: Limits,
    token: Option<String>,
    worlds: Mutex<HashMap<String, Entry>>,
    /// The worlds and envs alive or being built (reserved before the build), which the limits
    /// bound: a world counts from its reservation, so concurrent creations cannot pass them.
    held: Mutex<Held>,
    next_id: AtomicU64,
    shutdown: watch::Receiver<bool>,
    /// The server speaks TLS: a stream that came in plaintext is refused.
    tls: bool,
    /// A response the client has not read for this long ends its stream.
    stall_timeout: Option<Duration>,
}

/// Worlds and envs held: alive, or reserved by a world being built.
#[derive(Default)]
struct Held {
    worlds: usize,
    envs: usize,
}

impl Held {
    fn free(&mut self, worlds: usize, envs: usize) {
        self.worlds -= worlds;
        self.envs -= envs;
    }
}

/// A world's reservation of its slot and envs while it is built: given back when dropped (the
/// build failed, or the stream's task was dropped while it waited) unless the world was kept.
struct Reservation {
    shared: Arc<Shared>,
    envs: usize,
    kept: bool,
}

impl Drop for Reservation {
    fn drop(&mut self) {
        if !self.kept {
            lock(&self.shared.held).free(1, self.envs);
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // a panic in a batch step cannot leave the map inconsistent: recover the guard
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Shared {
    /// New shared state.
    pub fn new(
        limits: Limits,
        token: Option<String>,
        shutdown: watch::Receiver<bool>,
        tls: bool,
        stall_timeout: Option<Duration>,
    ) -> Self {
        Self {
            limits,
            token,
            worlds: Mutex::new(HashMap::new()),
            held: Mutex::new(Held::default()),
            next_id: AtomicU64::new(1),
            shutdown,
            tls,
            stall_timeout,
        }
    }
    /// Worlds alive.
    pub fn world_count(&self) -> usize {
        lock(&self.worlds).len()
    }
    /// Envs alive (or reserved by a world being built).
    pub fn env_count(&self) -> usize {
        lock(&self.held).envs
    }
}

/// The service.
#[derive(Clone)]
pub struct EnvService {
    shared: Arc<Shared>,
}

impl EnvService {
    /// A service over `shared`.
    pub fn new(shared: Arc<Shared>) -> Self {
        Self { shared }
    }
}

/// Equal in time independent of where they differ.
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// `authorization: Bearer TOKEN`, checked before anything is created.
pub fn check_token(token: Option<&str>, metadata: &tonic::metadata::MetadataMap) -> Result<(), Status> {
    let Some(token) = token else { return Ok(()) };
    let expected = format!("Bearer {token}");
    match metadata.get("authorization").map(|v| v.as_bytes()) {
        Some(got) if same(got, expected.as_bytes()) => Ok(()),
        Some(_) => Err(Status::unauthenticated("wrong token (authorization: Bearer TOKEN)")),
        None => Err(Status::unauthenticated(
            "this server needs a token: send the metadata `authorization: Bearer TOKEN`",
        )),
    }
}

#[tonic::async_trait]
impl Environment for EnvService {
    type ProcessStream = ReceiverStream<Result<EnvironmentResponse, Status>>;

    async fn process(
        &self,
        request: Request<Streaming<EnvironmentRequest>>,
    ) -> Result<Response<Self::ProcessStream>, Status> {
        let conn = request.extensions().get::<ConnInfo>().cloned();
        if self.shared.tls && !conn.as_ref().is_some_and(|c| c.tls) {
            return Err(Status::unavailable(
                "this server accepts only TLS connections: connect with TLS (gimbal_gym.remote.make_vec(..., tls_ca=PEM), or grpc.secure_channel with the server's CA certificate)",
            ));
        }
        check_token(self.shared.token.as_deref(), request.metadata())?;
        // counted as open until the stream's task ends (the connection's idle timer)
        let open = conn.map(|c| c.streams.open());
        let stall = self.shared.stall_timeout;
        let mut inbound = request.into_inner();
        let (tx, rx) = mpsc::channel(RESPONSE_QUEUE);
        let shared = self.shared.clone();
        let mut shutdown = shared.shutdown.clone();
        let mut session = Session {
            id: shared.next_id.fetch_add(1, Ordering::Relaxed),
            shared,
            joined: None,
        };
        tokio::spawn(async move {
            loop {
                let msg = tokio::select! {
                    m = inbound.message() => m,
                    _ = tx.closed() => break,
                    _ = shutdown.wait_for(|s| *s) => break,
                };
                let response = match msg {
                    Ok(Some(r)) => session.handle(r).await,
                    Ok(None) => break,
                    Err(status) => {
                        // a transport error (a message above the decoding limit, a reset
                        // stream): the stream ends, with RESOURCE_EXHAUSTED for the size
                        let status = if status.code() == Code::OutOfRange {
                            Status::resource_exhausted(format!(
                                "request too large (--max-message-mb): {}",
                                status.message()
                            ))
                        } else {
                            status
                        };
                        let _ = tx.send(Err(status)).await;
                        break;
                    }
                };
                let send = async {
                    match stall {
                        Some(t) => tokio::time::timeout(t, tx.send(Ok(response)))
                            .await
                            .is_ok_and(|s| s.is_ok()),
                        None => tx.send(Ok(response)).await.is_ok(),
                    }
                };
                let sent = tokio::select! {
                    s = send => s,
                    _ = shutdown.wait_for(|s| *s) => false,
                };
                if !sent {
                    break;
                }
            }
            session.close();
            drop(open);
        });
        Ok(Response::new(ReceiverStream::new(rx)))
    }
}

/// One stream's state.
struct Session {
    id: u64,
    shared: Arc<Shared>,
    joined: Option<(String, Arc<Mutex<World>>)>,
}

fn error(e: RpcError) -> EnvironmentResponse {
    EnvironmentResponse {
        payload: Some(Resp::Error(e.to_status())),
    }
}

/// Run the batch work `f` in this task's thread, which first hands its other tasks to another
/// worker (`block_in_place`), so they go on while `f` runs. Not `spawn_blocking`: that sends `f`
/// to a pool thread and its result back, two thread wake-ups per request, and on two cores
/// that doubled a small world's round trip (0.22 against 0.11 ms for 8 envs;
/// docs/ARCHITECTURE.md §6, "The server"). A panic in `f` is an `INTERNAL` error, as a failed pool task was.
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> RpcResult<T> + Send + 'static) -> RpcResult<T> {
    tokio::task::block_in_place(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))).unwrap_or_else(|p| {
        let what = p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".to_string());
        Err(RpcError::new(
            Code::Internal,
            format!("the request's work failed: {what}"),
        ))
    })
}

impl Session {
    async fn handle(&mut self, r: EnvironmentRequest) -> EnvironmentResponse {
        let size = r.encoded_len();
        let max = self.shared.limits.max_message_bytes;
        if size > max {
            return error(RpcError::new(
                Code::ResourceExhausted,
                format!("request of {size} bytes exceeds the server's --max-message-mb ({max} bytes)"),
            ));
        }
        let result = match r.payload {
            Some(Req::CreateWorld(q)) => self.create(q).await.map(Resp::CreateWorld),
            Some(Req::JoinWorld(q)) => self.join(q).map(Resp::JoinWorld),
            Some(Req::Step(q)) => self.step(q).await.map(Resp::Step),
            Some(Req::Reset(q)) => self.reset(q).await.map(Resp::Reset),
            Some(Req::ResetWorld(q)) => self.reset_world(q).await.map(Resp::ResetWorld),
            Some(Req::LeaveWorld(_)) => {
                self.joined = None;
                Ok(Resp::LeaveWorld(LeaveWorldResponse {}))
            }
            Some(Req::DestroyWorld(q)) => self.destroy(q).map(Resp::DestroyWorld),
            Some(Req::Extension(a)) => Err(RpcError::new(
                Code::Unimplemented,
                format!("no extensions are supported (got {})", a.type_url),
            )),
            None => Err(RpcError::invalid("empty request (no payload)")),
        };
        match result {
            Ok(p) => EnvironmentResponse { payload: Some(p) },
            Err(e) => error(e),
        }
    }

    /// The world `name`, checked to exist and to be this stream's.
    fn owned(&self, name: &str) -> RpcResult<Arc<Mutex<World>>> {
        let worlds = lock(&self.shared.worlds);
        match worlds.get(name) {
            None => Err(RpcError::new(Code::NotFound, format!("no world named {name:?}"))),
            Some(e) if e.owner != self.id => Err(RpcError::new(
                Code::PermissionDenied,
                format!("world {name:?} belongs to another connection"),
            )),
            Some(e) => Ok(e.world.clone()),
        }
    }

    fn joined(&self) -> RpcResult<Arc<Mutex<World>>> {
        match &self.joined {
            Some((_, w)) => Ok(w.clone()),
            None => Err(RpcError::precondition("not joined to a world: send JoinWorld first")),
        }
    }

    async fn create(&mut self, q: CreateWorldRequest) -> RpcResult<CreateWorldResponse> {
        let limits = self.shared.limits;
        let settings = WorldSettings::parse(&q.settings, limits.max_envs)?;
        let n = settings.num_envs;
        let mut reservation = {
            // reserve a world and its envs before building (the build takes a while)
            let mut held = lock(&self.shared.held);
            if held.worlds >= limits.max_worlds {
                return Err(RpcError::new(
                    Code::ResourceExhausted,
                    format!("the server holds its --max-worlds ({}) worlds", limits.max_worlds),
                ));
            }
            if held.envs + n > limits.max_envs {
                return Err(RpcError::new(
                    Code::ResourceExhausted,
                    format!(
                        "{n} more envs would exceed the server's --max-envs ({}; {} in use)",
                        limits.max_envs, held.envs
                    ),
                ));
            }
            held.worlds += 1;
            held.envs += n;
            Reservation {
                shared: self.shared.clone(),
                envs: n,
                kept: false,
            }
        };
        let world = blocking(move || World::new(&settings)).await?;
        let name = format!("world-{}", self.shared.next_id.fetch_add(1, Ordering::Relaxed));
        lock(&self.shared.worlds).insert(
            name.clone(),
            Entry {
                owner: self.id,
                envs: n,
                world: Arc::new(Mutex::new(world)),
            },
        );
        reservation.kept = true;
        Ok(CreateWorldResponse { world_name: name })
    }

    fn join(&mut self, q: JoinWorldRequest) -> RpcResult<JoinWorldResponse> {
        if let Some(k) = q.settings.keys().next() {
            return Err(RpcError::invalid(format!(
                "unknown join setting `{k}` (JoinWorld takes none)"
            )));
        }
        let world = self.owned(&q.world_name)?;
        if let Some((name, _)) = &self.joined {
            return Err(RpcError::precondition(format!(
                "already joined to {name:?}: send LeaveWorld first"
            )));
        }
        let specs = {
            let mut w = lock(&world);
            w.restart_sequence();
            w.specs()
        };
        self.joined = Some((q.world_name, world));
        Ok(JoinWorldResponse { specs: Some(specs) })
    }

    async fn step(&mut self, q: StepRequest) -> RpcResult<StepResponse> {
        let world = self.joined()?;
        blocking(move || {
            let (state, observations) = lock(&world).step_observed(&q.actions, &q.requested_observations)?;
            Ok(StepResponse {
                state: state as i32,
                observations,
            })
        })
        .await
    }

    async fn reset(&mut self, q: ResetRequest) -> RpcResult<ResetResponse> {
        let world = self.joined()?;
        blocking(move || {
            let mut w = lock(&world);
            w.reset(&q.settings)?;
            Ok(ResetResponse { specs: Some(w.specs()) })
        })
        .await
    }

    async fn reset_world(&mut self, q: ResetWorldRequest) -> RpcResult<ResetWorldResponse> {
        let world = self.owned(&q.world_name)?;
        blocking(move || {
            lock(&world).reset(&q.settings)?;
            Ok(ResetWorldResponse {})
        })
        .await
    }

    fn destroy(&mut self, q: DestroyWorldRequest) -> RpcResult<DestroyWorldResponse> {
        self.owned(&q.world_name)?;
        if self.joined.as_ref().is_some_and(|(n, _)| *n == q.world_name) {
            return Err(RpcError::precondition(format!(
                "world {:?} is joined: send LeaveWorld before DestroyWorld",
                q.world_name
            )));
        }
        if let Some(e) = lock(&self.shared.worlds).remove(&q.world_name) {
            lock(&self.shared.held).free(1, e.envs);
        }
        Ok(DestroyWorldResponse {})
    }

    /// The stream ended: destroy the worlds it created.
    fn close(&mut self) {
        self.joined = None;
        let mut worlds = lock(&self.shared.worlds);
        let mine: Vec<String> = worlds
            .iter()
            .filter(|(_, e)| e.owner == self.id)
            .map(|(k, _)| k.clone())
            .collect();
        let (mut worlds_freed, mut envs_freed) = (0, 0);
        for k in mine {
            if let Some(e) = worlds.remove(&k) {
                worlds_freed += 1;
                envs_freed += e.envs;
            }
        }
        lock(&self.shared.held).free(worlds_freed, envs_freed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tonic::metadata::MetadataMap;

    #[test]
    fn tokens_are_checked() {
        let mut m = MetadataMap::new();
        assert!(check_token(None, &m).is_ok());
        assert_eq!(check_token(Some("t0k"), &m).unwrap_err().code(), Code::Unauthenticated);
        m.insert("authorization", "Bearer wrong".parse().unwrap());
        assert_eq!(check_token(Some("t0k"), &m).unwrap_err().code(), Code::Unauthenticated);
        m.insert("authorization", "Bearer t0k".parse().unwrap());
        assert!(check_token(Some("t0k"), &m).is_ok());
        assert!(same(b"abc", b"abc") && !same(b"abc", b"abd") && !same(b"abc", b"ab"));
    }

    #[test]
    fn a_panic_in_the_batch_work_is_an_internal_error_and_the_runtime_goes_on() {
        // (the server's runtime is multi-threaded: block_in_place needs it)
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .build()
            .unwrap();
        let failed = rt.block_on(blocking(|| -> RpcResult<u8> { panic!("a bad row {}", 7) }));
        let e = failed.unwrap_err();
        assert_eq!(e.code, Code::Internal);
        assert_eq!(e.message, "the request's work failed: a bad row 7");
        let literal = rt.block_on(blocking(|| -> RpcResult<u8> { std::panic::panic_any("a str") }));
        assert_eq!(literal.unwrap_err().message, "the request's work failed: a str");
        let other = rt.block_on(blocking(|| -> RpcResult<u8> { std::panic::panic_any(3_i32) }));
        assert_eq!(other.unwrap_err().message, "the request's work failed: a panic");
        // an error of the work itself passes through, and the next request runs
        let refused = rt.block_on(blocking(|| -> RpcResult<u8> { Err(RpcError::invalid("no")) }));
        assert_eq!(refused.unwrap_err().code, Code::InvalidArgument);
        assert_eq!(rt.block_on(blocking(|| Ok(5_u8))).unwrap(), 5);
    }
}
