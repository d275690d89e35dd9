//! The client side of the protocol: one dm_env_rpc `Process` stream to a server, for the Python
//! remote vector env (`gimbal_gym.remote`, bound in `src/python/remote.rs`). It moves the
//! requests' and the responses' bytes; building and reading the messages stays with the caller.
//!
//! Why a client here and not Python gRPC's: a streaming call there hands every request through
//! a consumer thread and every response through the channel's thread, about 0.3 ms a round trip
//! on two cores (docs/ARCHITECTURE.md §6, "The server"). This one runs a current-thread tokio runtime that
//! the calling thread drives itself while it waits: the request is written, the response read
//! and the HTTP/2 connection kept, all in the caller's thread, with no handoff. Between calls
//! nothing runs (no keepalive pings; the server's idle timeout applies as for any client).

use std::future::Future;
use std::pin::pin;
use std::time::Duration;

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

/// A connection to a dm_env_rpc server and, from the first call on, its one `Process` stream.
pub struct Client {
    runtime: Runtime,
    grpc: tonic::client::Grpc<Channel>,
    authorization: Option<AsciiMetadataValue>,
    stream: Option<Stream>,
    /// Why the client is closed, once it is.
    closed: Option<String>,
    /// The size of the last answer, bytes (the serialized `EnvironmentResponse`).
    last_response_len: usize,
}

impl Client {
    /// Connect to `address` (`HOST:PORT`) within `timeout`, over TLS with `tls`, sending
    /// `token` as a bearer token. The error says why, in words.
    pub fn connect(
        address: &str,
        tls: Option<ClientTls>,
        token: Option<&str>,
        timeout: Duration,
    ) -> Result<Self, String> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| format!("cannot start the client's runtime: {e}"))?;
        let authorization = token
            .map(|t| format!("Bearer {t}").parse::<AsciiMetadataValue>())
            .transpose()
            .map_err(|_| "the token must be printable ASCII".to_string())?;
        let scheme = if tls.is_some() { "https" } else { "http" };
        let mut endpoint = Endpoint::from_shared(format!("{scheme}://{address}"))
            .map_err(|e| format!("not an address (HOST:PORT): {address:?}: {e}"))?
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
                .map_err(|e| format!("TLS: {}", source_chain(&e)))?;
        }
        let channel = runtime
            .block_on(async { tokio::time::timeout(timeout, endpoint.connect()).await })
            .map_err(|_| "timed out".to_string())?
            .map_err(|e| source_chain(&e))?;
        let grpc = tonic::client::Grpc::new(channel)
            .max_decoding_message_size(usize::MAX)
            .max_encoding_message_size(usize::MAX);
        Ok(Self {
            runtime,
            grpc,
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
            grpc,
            authorization,
            stream,
            ..
        } = self;
        let outcome = drive(runtime, round_trip(grpc, authorization, stream, request), interrupted);
        match outcome {
            Some(Ok(response)) => {
                self.last_response_len = response.len();
                Ok(response)
            }
            Some(Err(status)) => {
                let e = CallError::Status {
                    code: status.code() as i32,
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

    /// End the stream (the server frees what it held for it) and the connection.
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
        // dropping the request sender ends the request stream (the server sees its end)
        if let Some(stream) = self.stream.take() {
            drop(stream.requests);
            let mut responses = stream.responses;
            // let the end of the stream reach the server: a short, bounded drive
            let _ = self
                .runtime
                .block_on(async { tokio::time::timeout(Duration::from_millis(100), responses.message()).await });
        }
        self.closed.get_or_insert(why);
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
