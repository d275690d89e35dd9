//! The connections under the gRPC service: accepting them, reading their first bytes to tell
//! HTTP/2, TLS, HTTP/1 and noise apart, the TLS handshake, and the per-connection limits (how
//! many connections, how long a handshake may take, how long a connection may sit with no
//! stream). The HTTP/2 limits (streams per connection, keepalive) are hyper's, set in
//! [`super::spawn`]. What each limit does and its default: docs/SERVER.md.

use std::future::Future;
use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, watch, OwnedSemaphorePermit, Semaphore};
use tokio::time::{Instant, Sleep};
use tokio_rustls::TlsAcceptor;
use tonic::transport::server::Connected;

/// The connection limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConnLimits {
    /// Connections open at once; one more is closed as soon as it is accepted.
    pub max_connections: usize,
    /// Concurrent gRPC streams on one connection (HTTP/2 `SETTINGS_MAX_CONCURRENT_STREAMS`).
    pub max_streams: u32,
    /// A connection with no open stream for this long is closed, and a stream whose client has
    /// not read a ready response for this long is ended (its worlds destroyed); `None`: never.
    pub idle_timeout: Option<Duration>,
    /// How often the server pings a connection (HTTP/2 PING); `None`: no pings.
    pub keepalive_interval: Option<Duration>,
    /// A ping not answered within this closes the connection (its streams end, their worlds are
    /// destroyed).
    pub keepalive_timeout: Duration,
    /// The time a new connection has to send its first bytes (and finish the TLS handshake).
    pub handshake_timeout: Duration,
}

impl Default for ConnLimits {
    fn default() -> Self {
        Self {
            max_connections: 1024,
            max_streams: 16,
            idle_timeout: Some(Duration::from_secs(300)),
            keepalive_interval: Some(Duration::from_secs(30)),
            keepalive_timeout: Duration::from_secs(20),
            handshake_timeout: Duration::from_secs(10),
        }
    }
}

/// The first bytes every HTTP/2 client sends (RFC 9113 §3.4).
const PREFACE: &[u8; 24] = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n";

/// The first byte of a TLS handshake record (a ClientHello).
const TLS_HANDSHAKE: u8 = 0x16;

/// The answer to an HTTP/1 request.
const HTTP1_REPLY: &[u8] = b"HTTP/1.1 426 Upgrade Required\r\nConnection: close\r\nContent-Type: text/plain\r\nContent-Length: 86\r\n\r\nthis is a gRPC server (HTTP/2, dm_env_rpc v1): connect with a gRPC or dm_env_rpc client\n";

/// The open streams of one connection, and when the last one ended.
#[derive(Debug)]
pub struct Streams {
    active: AtomicUsize,
    idle_since: Mutex<Instant>,
}

impl Streams {
    fn new() -> Self {
        Self {
            active: AtomicUsize::new(0),
            idle_since: Mutex::new(Instant::now()),
        }
    }
    /// A stream opened; the guard closes it.
    pub fn open(self: &Arc<Self>) -> StreamGuard {
        self.active.fetch_add(1, Ordering::SeqCst);
        StreamGuard(self.clone())
    }
    /// `None` while a stream is open, else since when none has been.
    fn idle_since(&self) -> Option<Instant> {
        let since = *self.idle_since.lock().unwrap_or_else(|p| p.into_inner());
        (self.active.load(Ordering::SeqCst) == 0).then_some(since)
    }
}

/// An open stream (see [`Streams::open`]).
#[derive(Debug)]
pub struct StreamGuard(Arc<Streams>);

impl Drop for StreamGuard {
    fn drop(&mut self) {
        *self.0.idle_since.lock().unwrap_or_else(|p| p.into_inner()) = Instant::now();
        self.0.active.fetch_sub(1, Ordering::SeqCst);
    }
}

/// What the service learns of a request's connection (a request extension).
#[derive(Clone, Debug)]
pub struct ConnInfo {
    /// The peer.
    pub remote: Option<SocketAddr>,
    /// Whether it came over TLS.
    pub tls: bool,
    /// Its streams.
    pub streams: Arc<Streams>,
}

/// A TCP stream whose first bytes (read to sniff the protocol) are read again.
#[derive(Debug)]
pub struct Prefixed {
    head: Vec<u8>,
    pos: usize,
    tcp: TcpStream,
}

impl AsyncRead for Prefixed {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<io::Result<()>> {
        if self.pos < self.head.len() {
            let k = (self.head.len() - self.pos).min(buf.remaining());
            let start = self.pos;
            buf.put_slice(&self.head[start..start + k]);
            self.pos += k;
            return Poll::Ready(Ok(()));
        }
        Pin::new(&mut self.tcp).poll_read(cx, buf)
    }
}

impl AsyncWrite for Prefixed {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.tcp).poll_write(cx, buf)
    }
    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.tcp).poll_flush(cx)
    }
    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.tcp).poll_shutdown(cx)
    }
}

#[derive(Debug)]
enum Io {
    Plain(Prefixed),
    Tls(Box<tokio_rustls::server::TlsStream<Prefixed>>),
}

/// One accepted connection, as the gRPC server reads and writes it: closed (a read error) once
/// it has had no open stream for the idle timeout.
#[derive(Debug)]
pub struct Conn {
    io: Io,
    info: ConnInfo,
    idle: Option<(Duration, Pin<Box<Sleep>>)>,
    _permit: OwnedSemaphorePermit,
}

impl Connected for Conn {
    type ConnectInfo = ConnInfo;
    fn connect_info(&self) -> ConnInfo {
        self.info.clone()
    }
}

impl Conn {
    /// Whether the idle timer says to close (and re-arm it otherwise).
    fn idle_expired(&mut self, cx: &mut Context<'_>) -> bool {
        let Some((timeout, sleep)) = &mut self.idle else {
            return false;
        };
        while sleep.as_mut().poll(cx).is_ready() {
            let now = Instant::now();
            match self.info.streams.idle_since() {
                Some(since) if since + *timeout <= now => return true,
                Some(since) => sleep.as_mut().reset(since + *timeout),
                None => sleep.as_mut().reset(now + *timeout),
            }
        }
        false
    }
}

impl AsyncRead for Conn {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<io::Result<()>> {
        let r = match &mut self.io {
            Io::Plain(s) => Pin::new(s).poll_read(cx, buf),
            Io::Tls(s) => Pin::new(s.as_mut()).poll_read(cx, buf),
        };
        if r.is_pending() && self.idle_expired(cx) {
            return Poll::Ready(Err(io::Error::new(
                io::ErrorKind::TimedOut,
                "no stream for the idle timeout: connection closed",
            )));
        }
        r
    }
}

impl AsyncWrite for Conn {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        match &mut self.io {
            Io::Plain(s) => Pin::new(s).poll_write(cx, buf),
            Io::Tls(s) => Pin::new(s.as_mut()).poll_write(cx, buf),
        }
    }
    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        match &mut self.io {
            Io::Plain(s) => Pin::new(s).poll_flush(cx),
            Io::Tls(s) => Pin::new(s.as_mut()).poll_flush(cx),
        }
    }
    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        match &mut self.io {
            Io::Plain(s) => Pin::new(s).poll_shutdown(cx),
            Io::Tls(s) => Pin::new(s.as_mut()).poll_shutdown(cx),
        }
    }
}

/// What a connection's first bytes are.
#[derive(Debug, PartialEq, Eq)]
enum Opening {
    /// The HTTP/2 preface (read, to be read again).
    Http2(Vec<u8>),
    /// A TLS ClientHello (its first byte, to be read again).
    Tls(Vec<u8>),
    /// Printable ASCII that is not the preface: an HTTP/1 request line.
    Http1,
    /// Anything else, or the peer closed.
    Noise,
}

/// Read just enough of the connection to tell what it speaks.
async fn sniff(tcp: &mut TcpStream) -> io::Result<Opening> {
    let mut head = Vec::with_capacity(PREFACE.len());
    loop {
        if head.first() == Some(&TLS_HANDSHAKE) {
            return Ok(Opening::Tls(head));
        }
        if !PREFACE.starts_with(&head) {
            let text = head.iter().all(|b| b.is_ascii_graphic() || b" \r\n\t".contains(b));
            return Ok(if head[0].is_ascii_uppercase() && text {
                Opening::Http1
            } else {
                Opening::Noise
            });
        }
        if head.len() == PREFACE.len() {
            return Ok(Opening::Http2(head));
        }
        let mut chunk = [0u8; 24];
        let want = PREFACE.len() - head.len();
        let k = tcp.read(&mut chunk[..want]).await?;
        if k == 0 {
            return Ok(Opening::Noise);
        }
        head.extend_from_slice(&chunk[..k]);
    }
}

/// Turn an accepted socket into a [`Conn`]: sniff, answer HTTP/1, drop noise, do TLS.
async fn open(
    mut tcp: TcpStream,
    remote: SocketAddr,
    tls: Option<TlsAcceptor>,
    limits: ConnLimits,
    permit: OwnedSemaphorePermit,
) -> Option<Conn> {
    let opening = sniff(&mut tcp).await.ok()?;
    let (io, is_tls) = match (opening, tls) {
        (Opening::Tls(head), Some(acceptor)) => {
            let io = acceptor.accept(Prefixed { head, pos: 0, tcp }).await.ok()?;
            (Io::Tls(Box::new(io)), true)
        }
        // plaintext HTTP/2 on a TLS server: served, so that its calls get a clear error
        (Opening::Http2(head), _) => (Io::Plain(Prefixed { head, pos: 0, tcp }), false),
        (Opening::Http1, _) => {
            let _ = tcp.write_all(HTTP1_REPLY).await;
            let _ = tcp.shutdown().await;
            return None;
        }
        // a TLS client of a plaintext server, or noise: closed
        (Opening::Tls(_) | Opening::Noise, _) => return None,
    };
    let idle = limits.idle_timeout.map(|t| (t, Box::pin(tokio::time::sleep(t))));
    Some(Conn {
        io,
        info: ConnInfo {
            remote: Some(remote),
            tls: is_tls,
            streams: Arc::new(Streams::new()),
        },
        idle,
        _permit: permit,
    })
}

/// Accept connections until `stop`, handing each one that opens properly to `out`; every
/// opening runs in its own task under the handshake timeout, so a slow one holds up no other.
pub async fn accept(
    listener: TcpListener,
    tls: Option<TlsAcceptor>,
    limits: ConnLimits,
    out: mpsc::Sender<io::Result<Conn>>,
    mut stop: watch::Receiver<bool>,
) {
    let slots = Arc::new(Semaphore::new(limits.max_connections));
    loop {
        let accepted = tokio::select! {
            a = listener.accept() => a,
            _ = stop.wait_for(|s| *s) => return,
        };
        let (tcp, remote) = match accepted {
            Ok(a) => a,
            Err(_) => {
                // out of file descriptors and the like: wait a moment instead of spinning
                tokio::time::sleep(Duration::from_millis(20)).await;
                continue;
            }
        };
        let Ok(permit) = slots.clone().try_acquire_owned() else {
            drop(tcp); // --max-connections open
            continue;
        };
        let _ = tcp.set_nodelay(true);
        let (tls, out) = (tls.clone(), out.clone());
        tokio::spawn(async move {
            let opened = tokio::time::timeout(limits.handshake_timeout, open(tcp, remote, tls, limits, permit)).await;
            if let Ok(Some(conn)) = opened {
                let _ = out.send(Ok(conn)).await;
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    async fn opening_of(bytes: &'static [u8]) -> Opening {
        let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = l.local_addr().unwrap();
        let client = tokio::spawn(async move {
            let mut c = TcpStream::connect(addr).await.unwrap();
            c.write_all(bytes).await.unwrap();
            c.shutdown().await.unwrap();
            let mut rest = Vec::new();
            let _ = c.read_to_end(&mut rest).await;
        });
        let (mut s, _) = l.accept().await.unwrap();
        let o = sniff(&mut s).await.unwrap();
        drop(s);
        client.await.unwrap();
        o
    }

    #[tokio::test]
    async fn the_first_bytes_tell_the_protocol() {
        assert_eq!(opening_of(PREFACE).await, Opening::Http2(PREFACE.to_vec()));
        assert!(matches!(opening_of(b"\x16\x03\x01\x02\x00").await, Opening::Tls(h) if h[0] == 0x16));
        assert_eq!(opening_of(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n").await, Opening::Http1);
        assert_eq!(opening_of(b"POST /x HTTP/1.1\r\n").await, Opening::Http1);
        assert_eq!(opening_of(b"\x00\xff\x13garbage").await, Opening::Noise);
        assert_eq!(opening_of(b"PRI * HTTP/2").await, Opening::Noise); // closed early
    }

    #[test]
    fn streams_track_idleness() {
        let s = Arc::new(Streams::new());
        assert!(s.idle_since().is_some());
        let g = s.open();
        let h = s.open();
        assert!(s.idle_since().is_none());
        drop(g);
        assert!(s.idle_since().is_none());
        drop(h);
        assert!(s.idle_since().is_some());
    }
}
