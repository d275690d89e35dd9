//! The client side of the protocol: one dm_env_rpc `Process` stream to a server, for the Python
//! remote vector env (`gimbal_gym.remote`, bound in `src/python/remote.rs`). It moves the
//! requests' and the responses' bytes; building and reading the messages stays with the caller.
//!
//! Why a client here and not Python gRPC's: a streaming call there hands every request through
//! a consumer thread and every response through the channel's thread, each taking the GIL,
//! about 0.3 ms a round trip on two cores (docs/ARCHITECTURE.md §6, "The server"). Here a
//! current-thread tokio runtime is driven by the calling thread while it waits: the request is
//! written, the answer read, all in that thread, with no hand-over. Between calls the
//! connection must still answer the server's keepalive pings (a server closes a connection
//! whose pings go unanswered), so after [`IDLE_AFTER`] without a call a thread of the client's
//! own drives the runtime until the next call takes it back: a loop of steps never meets it,
//! and the first call after a pause pays one hand-over.

use std::future::Future;
use std::pin::pin;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use bytes::{Buf, BufMut, Bytes};
use tokio::runtime::Runtime;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::codec::{Codec, DecodeBuf, Decoder, EncodeBuf, Encoder, Streaming};
use tonic::codegen::http::uri::PathAndQuery;
use tonic::metadata::AsciiMetadataValue;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint};
use tonic::{Code, Status};

/// The protocol's one method.
const PROCESS: &str = "/dm_env_rpc.v1.Environment/Process";
/// How long the connection may go without a call before the idle driver keeps it.
const IDLE_AFTER: Duration = Duration::from_millis(100);
/// How long the caller's thread waits at a time before it asks whether to give up
/// (`Client::call`'s `interrupted`).
const WAIT_SLICE: Duration = Duration::from_millis(50);
/// HTTP/2 flow-control windows, bytes: a 4096-env step's observations (about 1 MB with every
/// info) arrive without waiting on window updates.
const WINDOW: u32 = 16 << 20;
/// The largest HTTP/2 frame the server may send, bytes (the protocol's default is 16 KiB).
const MAX_FRAME: u32 = 1 << 20;

/// Why a call failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CallError {
    /// The stream ended with this gRPC status (a wrong token, the server stopped, a message
    /// the transport refused): `code` is the status's number. The client is closed.
    Status {
        /// The status's number (`tonic::Code as i32`, gRPC's numbering).
        code: i32,
        /// The status's message.
        message: String,
    },
    /// `interrupted` said to give up while the response was due. The request may have reached
    /// the server, so its answer and the stream's order are lost: the client is closed.
    Interrupted,
    /// The client was closed before (by one of the above, or by [`Client::close`]).
    Closed(String),
}

impl std::fmt::Display for CallError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CallError::Status { code, message } => write!(f, "gRPC status {code}: {message}"),
            CallError::Interrupted => f.write_str("interrupted while waiting for the server's answer"),
            CallError::Closed(why) => write!(f, "the connection is closed: {why}"),
        }
    }
}

/// How to reach a server over TLS.
#[derive(Clone, Debug)]
pub struct ClientTls {
    /// The PEM of the certificate authority that signed the server's certificate.
    pub ca_pem: Vec<u8>,
    /// The name checked against the certificate (`None`: the address's host).
    pub server_name: Option<String>,
}

/// An open `Process` stream.
struct Stream {
    requests: mpsc::Sender<Bytes>,
    responses: Streaming<Bytes>,
}

/// Why [`Client::connect`] failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ConnectError {
    /// An argument is wrong (the address's form, the token, the TLS settings): what, in words.
    Invalid(String),
    /// No server answered within the timeout: why, in words.
    Unreachable(String),
}

impl std::fmt::Display for ConnectError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConnectError::Invalid(why) | ConnectError::Unreachable(why) => f.write_str(why),
        }
    }
}

/// Who drives the runtime when.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Turn {
    /// A call drives it (or is about to).
    Calling,
    /// No call since this instant.
    IdleSince(Instant),
    /// The idle driver drives it, until `wake`.
    Driving,
    /// The client is gone: the idle driver ends.
    Closed,
}

/// What the caller and the idle driver share.
struct Idle {
    turn: Mutex<Turn>,
    changed: Condvar,
    /// Ends the idle driver's drive.
    wake: tokio::sync::Notify,
}

impl Idle {
    fn turn(&self) -> MutexGuard<'_, Turn> {
        self.turn.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The caller's turn: take the runtime back from the idle driver if it has it.
    fn begin_call(&self) {
        let mut turn = self.turn();
        while *turn == Turn::Driving {
            self.wake.notify_one();
            turn = self.changed.wait(turn).unwrap_or_else(PoisonError::into_inner);
        }
        *turn = Turn::Calling;
    }

    /// The call's end. The idle driver is not woken (that would cost a wake-up a step): it
    /// looks again within [`IDLE_AFTER`].
    fn end_call(&self) {
        *self.turn() = Turn::IdleSince(Instant::now());
    }
}

/// The idle driver: after [`IDLE_AFTER`] without a call, drive `runtime` (the connection's
/// pings and window updates) until a call wants it.
fn idle_driver(runtime: Arc<Runtime>, idle: Arc<Idle>) {
    let mut turn = idle.turn();
    loop {
        match *turn {
            Turn::Closed => return,
            Turn::Calling | Turn::Driving => {
                turn = idle
                    .changed
                    .wait_timeout(turn, IDLE_AFTER)
                    .unwrap_or_else(PoisonError::into_inner)
                    .0;
            }
            Turn::IdleSince(since) => {
                let left = IDLE_AFTER.saturating_sub(since.elapsed());
                if !left.is_zero() {
                    turn = idle
                        .changed
                        .wait_timeout(turn, left)
                        .unwrap_or_else(PoisonError::into_inner)
                        .0;
                    continue;
                }
                *turn = Turn::Driving;
                drop(turn);
                runtime.block_on(idle.wake.notified());
                turn = idle.turn();
                if *turn == Turn::Driving {
                    *turn = Turn::IdleSince(Instant::now());
                }
                idle.changed.notify_all();
            }
        }
    }
}

/// A connection to a dm_env_rpc server and, from the first call on, its one `Process` stream.
pub struct Client {
    runtime: Arc<Runtime>,
    idle: Arc<Idle>,
    driver: Option<std::thread::JoinHandle<()>>,
    /// The connection (`None` once closed: dropping it closes the connection).
    grpc: Option<tonic::client::Grpc<Channel>>,
    authorization: Option<AsciiMetadataValue>,
    stream: Option<Stream>,
    /// Why the client is closed, once it is.
    closed: Option<String>,
    /// The size of the last answer, bytes (the serialized `EnvironmentResponse`).
    last_response_len: usize,
}

/// Why `address` is not `HOST:PORT` (a host name or IPv4 address, or an IPv6 one in brackets,
/// and a port in 1..=65535), if it is not: a scheme, a path, a missing or impossible port
/// would otherwise be tried until the timeout, or ignored.
fn check_address(address: &str) -> Result<(), String> {
    if address.contains("://") {
        return Err("give HOST:PORT without a scheme (http://, https://)".into());
    }
    if address.contains(['/', '?', '#', '@']) || address.chars().any(|c| c.is_whitespace() || c.is_control()) {
        return Err("give HOST:PORT alone, without a path, a user or spaces".into());
    }
    let port = if let Some(bracketed) = address.strip_prefix('[') {
        // an IPv6 address, with a zone where it has one (`[fe80::1%eth0]`, which the resolver reads)
        let Some((ip, port)) = bracketed.split_once("]:") else {
            return Err("no port after the bracketed IPv6 address ([::1]:PORT)".into());
        };
        let bare = ip.split_once('%').map_or(ip, |(ip, _zone)| ip);
        if bare.parse::<std::net::Ipv6Addr>().is_err() {
            return Err(format!("{ip:?} is not an IPv6 address"));
        }
        port
    } else {
        let Some((host, port)) = address.rsplit_once(':') else {
            return Err("no port".into());
        };
        if host.is_empty() || host.contains(':') {
            return Err("no host (an IPv6 address goes in brackets: [::1]:PORT)".into());
        }
        port
    };
    match port.parse::<u16>() {
        Ok(p) if p > 0 && port.bytes().all(|b| b.is_ascii_digit()) => Ok(()),
        _ => Err(format!("the port must be in 1..=65535, got {port:?}")),
    }
}

impl Client {
    /// Connect to `address` (`HOST:PORT`) within `timeout`, over TLS with `tls`, sending
    /// `token` as a bearer token. A refused connection (a server still starting) is tried again
    /// until the timeout, as gRPC's channels do; other failures (TLS) end it at once.
    pub fn connect(
        address: &str,
        tls: Option<ClientTls>,
        token: Option<&str>,
        timeout: Duration,
    ) -> Result<Self, ConnectError> {
        let invalid = ConnectError::Invalid;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| ConnectError::Unreachable(format!("cannot start the client's runtime: {e}")))?;
        let authorization = token
            .map(|t| format!("Bearer {t}").parse::<AsciiMetadataValue>())
            .transpose()
            .map_err(|_| invalid("the token must be printable ASCII".to_string()))?;
        check_address(address).map_err(|why| invalid(format!("not an address (HOST:PORT): {address:?}: {why}")))?;
        let scheme = if tls.is_some() { "https" } else { "http" };
        let mut endpoint = Endpoint::from_shared(format!("{scheme}://{address}"))
            .map_err(|e| invalid(format!("not an address (HOST:PORT): {address:?}: {e}")))?
            .connect_timeout(timeout)
            .tcp_nodelay(true)
            .initial_stream_window_size(WINDOW)
            .initial_connection_window_size(WINDOW)
            .max_frame_size(MAX_FRAME);
        if let Some(tls) = tls {
            let mut config = ClientTlsConfig::new().ca_certificate(Certificate::from_pem(tls.ca_pem));
            if let Some(name) = tls.server_name {
                config = config.domain_name(name);
            }
            endpoint = endpoint
                .tls_config(config)
                .map_err(|e| invalid(format!("TLS: {}", source_chain(&e))))?;
        }
        let channel = runtime
            .block_on(connect_until(&endpoint, timeout))
            .map_err(ConnectError::Unreachable)?;
        let grpc = tonic::client::Grpc::new(channel)
            .max_decoding_message_size(usize::MAX)
            .max_encoding_message_size(usize::MAX);
        let runtime = Arc::new(runtime);
        let idle = Arc::new(Idle {
            turn: Mutex::new(Turn::IdleSince(Instant::now())),
            changed: Condvar::new(),
            wake: tokio::sync::Notify::new(),
        });
        let driver = std::thread::Builder::new()
            .name("gimbal-gym-rpc-idle".into())
            .spawn({
                let (runtime, idle) = (runtime.clone(), idle.clone());
                move || idle_driver(runtime, idle)
            })
            .map_err(|e| ConnectError::Unreachable(format!("cannot start the client's idle driver: {e}")))?;
        Ok(Self {
            runtime,
            idle,
            driver: Some(driver),
            grpc: Some(grpc),
            authorization,
            stream: None,
            closed: None,
            last_response_len: 0,
        })
    }

    /// Send one serialized `EnvironmentRequest` and return the serialized
    /// `EnvironmentResponse` that answers it. The calling thread drives the connection while it
    /// waits; every [`WAIT_SLICE`] it calls `interrupted`, and gives up (closing the client)
    /// when that returns true. In-band errors are responses like any other; a [`CallError`]
    /// means the stream is gone.
    pub fn call(&mut self, request: Bytes, interrupted: &mut dyn FnMut() -> bool) -> Result<Bytes, CallError> {
        if let Some(why) = &self.closed {
            return Err(CallError::Closed(why.clone()));
        }
        let Self {
            runtime,
            grpc: Some(grpc),
            authorization,
            stream,
            ..
        } = self
        else {
            return Err(CallError::Closed("closed by the client".into()));
        };
        self.idle.begin_call();
        let outcome = drive(runtime, round_trip(grpc, authorization, stream, request), interrupted);
        self.idle.end_call();
        match outcome {
            Some(Ok(response)) => {
                self.last_response_len = response.len();
                Ok(response)
            }
            Some(Err(status)) => {
                // a failed transport (a reset connection, a server gone) has no status of its
                // own: UNAVAILABLE, as gRPC's channels report it
                let transport = status.code() == Code::Unknown && std::error::Error::source(&status).is_some();
                let e = CallError::Status {
                    code: if transport { Code::Unavailable } else { status.code() } as i32,
                    message: status.message().to_string(),
                };
                self.close_because(e.to_string());
                Err(e)
            }
            None => {
                self.close_because(CallError::Interrupted.to_string());
                Err(CallError::Interrupted)
            }
        }
    }

    /// End the stream (the server frees what it held for it) and close the connection.
    pub fn close(&mut self) {
        self.close_because("closed by the client".to_string());
    }

    /// The size of the last answer received, bytes (0 before the first).
    pub fn last_response_len(&self) -> usize {
        self.last_response_len
    }

    /// Whether the client is closed.
    pub fn is_closed(&self) -> bool {
        self.closed.is_some()
    }

    fn close_because(&mut self, why: String) {
        self.closed.get_or_insert(why);
        let Some(driver) = self.driver.take() else {
            return; // closed before
        };
        self.idle.begin_call();
        // dropping the request sender ends the request stream (the server sees its end)
        if let Some(stream) = self.stream.take() {
            drop(stream.requests);
            let mut responses = stream.responses;
            // let the end of the stream reach the server: a short, bounded drive
            let _ = self
                .runtime
                .block_on(async { tokio::time::timeout(Duration::from_millis(100), responses.message()).await });
        }
        // the last handle gone, the connection's task closes the connection once it runs
        self.grpc = None;
        self.runtime.block_on(async {
            for _ in 0..16 {
                tokio::task::yield_now().await;
            }
        });
        *self.idle.turn() = Turn::Closed;
        self.idle.changed.notify_all();
        let _ = driver.join();
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        self.close_because("dropped".into());
    }
}

/// Poll `future` on `runtime` in this thread until it completes (`Some`) or `interrupted`
/// says to stop (`None`), asking every [`WAIT_SLICE`].
fn drive<T>(runtime: &Runtime, future: impl Future<Output = T>, interrupted: &mut dyn FnMut() -> bool) -> Option<T> {
    let mut future = pin!(future);
    loop {
        if let Ok(done) = runtime.block_on(async { tokio::time::timeout(WAIT_SLICE, &mut future).await }) {
            return Some(done);
        }
        if interrupted() {
            return None;
        }
    }
}

/// Connect, trying again after a refused or reset connection (a server not listening yet) with
/// a growing pause, until `timeout`; the error names the last failure.
async fn connect_until(endpoint: &Endpoint, timeout: Duration) -> Result<Channel, String> {
    let deadline = tokio::time::Instant::now() + timeout;
    let mut pause = Duration::from_millis(20);
    loop {
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        let error = match tokio::time::timeout(left, endpoint.connect()).await {
            Ok(Ok(channel)) => return Ok(channel),
            Ok(Err(e)) => e,
            Err(_) => return Err("timed out".into()),
        };
        let again = io_kind(&error).is_some_and(|k| {
            matches!(
                k,
                std::io::ErrorKind::ConnectionRefused
                    | std::io::ErrorKind::ConnectionReset
                    | std::io::ErrorKind::ConnectionAborted
            )
        });
        if !again || tokio::time::Instant::now() + pause >= deadline {
            return Err(source_chain(&error));
        }
        tokio::time::sleep(pause).await;
        pause = (pause * 2).min(Duration::from_millis(500));
    }
}

/// The kind of the I/O error among `e`'s sources, if one is.
fn io_kind(e: &(dyn std::error::Error + 'static)) -> Option<std::io::ErrorKind> {
    let mut source = Some(e);
    while let Some(s) = source {
        if let Some(io) = s.downcast_ref::<std::io::Error>() {
            return Some(io.kind());
        }
        source = s.source();
    }
    None
}

/// Send `request` on the stream (opening it with the first request) and read its response.
async fn round_trip(
    grpc: &mut tonic::client::Grpc<Channel>,
    authorization: &Option<AsciiMetadataValue>,
    stream: &mut Option<Stream>,
    request: Bytes,
) -> Result<Bytes, Status> {
    let open = match stream {
        Some(open) => {
            open.requests
                .send(request)
                .await
                .map_err(|_| Status::unavailable("the server ended the stream"))?;
            open
        }
        None => {
            let (requests, queue) = mpsc::channel(1);
            // queued before the call, so it leaves with the stream's headers
            requests
                .try_send(request)
                .map_err(|_| Status::internal("the new stream's queue refused its first request"))?;
            let mut call = tonic::Request::new(ReceiverStream::new(queue));
            if let Some(value) = authorization {
                call.metadata_mut().insert("authorization", value.clone());
            }
            grpc.ready()
                .await
                .map_err(|e| Status::unavailable(format!("the connection failed: {}", source_chain(&e))))?;
            let responses = grpc
                .streaming(call, PathAndQuery::from_static(PROCESS), RawCodec)
                .await?
                .into_inner();
            stream.insert(Stream { requests, responses })
        }
    };
    match open.responses.message().await? {
        Some(response) => Ok(response),
        None => Err(Status::new(Code::Unavailable, "the server ended the stream")),
    }
}

/// An error and its sources, in one line.
fn source_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let s_text = s.to_string();
        if !text.contains(&s_text) {
            text.push_str(": ");
            text.push_str(&s_text);
        }
        source = s.source();
    }
    text
}

/// The messages as they are on the wire: the caller builds and reads them.
#[derive(Clone, Copy, Debug, Default)]
struct RawCodec;

#[derive(Clone, Copy, Debug, Default)]
struct RawEncoder;

#[derive(Clone, Copy, Debug, Default)]
struct RawDecoder;

impl Encoder for RawEncoder {
    type Item = Bytes;
    type Error = Status;

    fn encode(&mut self, item: Bytes, dst: &mut EncodeBuf<'_>) -> Result<(), Status> {
        dst.put(item);
        Ok(())
    }
}

impl Decoder for RawDecoder {
    type Item = Bytes;
    type Error = Status;

    fn decode(&mut self, src: &mut DecodeBuf<'_>) -> Result<Option<Bytes>, Status> {
        Ok(Some(src.copy_to_bytes(src.remaining())))
    }
}

impl Codec for RawCodec {
    type Encode = Bytes;
    type Decode = Bytes;
    type Encoder = RawEncoder;
    type Decoder = RawDecoder;

    fn encoder(&mut self) -> RawEncoder {
        RawEncoder
    }

    fn decoder(&mut self) -> RawDecoder {
        RawDecoder
    }
}

#[cfg(test)]
mod tests {
    use super::check_address;

    #[test]
    fn an_address_is_host_and_port_alone() {
        for good in [
            "127.0.0.1:50051",
            "localhost:1",
            "[::1]:65535",
            "[fe80::1%eth0]:50051",
            "gimbal-gym_1.example.org.:443",
        ] {
            assert_eq!(check_address(good), Ok(()), "{good}");
        }
        for (bad, why) in [
            ("127.0.0.1", "no port"),
            ("127.0.0.1:0", "1..=65535"),
            ("127.0.0.1:65536", "1..=65535"),
            ("127.0.0.1:-5", "1..=65535"),
            ("localhost:", "1..=65535"),
            ("localhost:+5", "1..=65535"),
            (":50051", "no host"),
            ("::1:50051", "no host"),
            ("[::1]", "no port after the bracketed"),
            ("[::g]:50051", "not an IPv6 address"),
            ("http://127.0.0.1:50051", "without a scheme"),
            ("127.0.0.1:50051/world", "without a path"),
            ("user@host:1", "without a path, a user"),
        ] {
            let e = check_address(bad).err().unwrap_or_default();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }
}
