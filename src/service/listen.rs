//! The accept loop, with connection hygiene (`axum::serve` has no knobs for any of it):
//!
//! * a cap on open connections, in all and per client address; one more is answered `503`
//!   (problem+json) and closed at once, so a flood costs a file descriptor for a moment only;
//! * hyper's header-read timeout: a client must send a request's headers within
//!   `header_read_timeout` of connecting or of the end of the previous response (slowloris);
//! * an idle timeout on the socket itself ([`IdleIo`]): no byte read or written for
//!   `idle_timeout` closes it — this also covers request bodies, responses a client stopped
//!   reading, and WebSocket peers that stopped reading;
//! * graceful stop: connections finish their request, then close; after `drain` they are cut.
//!
//! The guard that counts a connection lives inside its socket wrapper, so an upgraded WebSocket
//! keeps counting until it closes.

use axum::body::Body;
use axum::Router;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use std::collections::HashMap;
use std::future::Future;
use std::io;
use std::net::IpAddr;
use std::pin::Pin;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{watch, Notify};
use tokio::time::{Instant, Sleep};
use tower::ServiceExt;

/// Connection limits and timeouts.
#[derive(Debug, Clone, Copy)]
pub struct ConnLimits {
    pub max_connections: usize,
    pub max_per_client: usize,
    pub header_read_timeout: Duration,
    pub idle_timeout: Duration,
    /// How long open connections get to finish after a stop is asked for.
    pub drain: Duration,
}

/// Open connections, in all and by client address.
#[derive(Default)]
pub struct ConnTable {
    total: AtomicUsize,
    by_ip: Mutex<HashMap<IpAddr, usize>>,
    closed: Notify,
}

impl ConnTable {
    /// Connections open now.
    pub fn open(&self) -> usize {
        self.total.load(Ordering::SeqCst)
    }

    fn try_acquire(self: &Arc<Self>, ip: IpAddr, limits: &ConnLimits) -> Result<ConnGuard, String> {
        let mut by_ip = self.by_ip.lock().unwrap_or_else(|p| p.into_inner());
        let total = self.total.load(Ordering::SeqCst);
        if total >= limits.max_connections {
            return Err(format!(
                "the server holds {total} connections, its limit; try again later"
            ));
        }
        let n = by_ip.entry(ip).or_insert(0);
        if *n >= limits.max_per_client {
            return Err(format!(
                "{ip} holds {n} connections, the limit per client; close some and try again"
            ));
        }
        *n += 1;
        self.total.fetch_add(1, Ordering::SeqCst);
        Ok(ConnGuard {
            table: self.clone(),
            ip,
        })
    }
}

/// Counts one open connection until dropped.
pub struct ConnGuard {
    table: Arc<ConnTable>,
    ip: IpAddr,
}

impl Drop for ConnGuard {
    fn drop(&mut self) {
        let mut by_ip = self.table.by_ip.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(n) = by_ip.get_mut(&self.ip) {
            *n -= 1;
            if *n == 0 {
                by_ip.remove(&self.ip);
            }
        }
        drop(by_ip);
        self.table.total.fetch_sub(1, Ordering::SeqCst);
        self.table.closed.notify_waiters();
    }
}

/// A socket that fails with `TimedOut` once neither a read nor a write has made progress for
/// `timeout`.
pub struct IdleIo {
    inner: TcpStream,
    timeout: Duration,
    last: Instant,
    read_sleep: Pin<Box<Sleep>>,
    write_sleep: Pin<Box<Sleep>>,
    _guard: ConnGuard,
}

impl IdleIo {
    fn new(inner: TcpStream, timeout: Duration, guard: ConnGuard) -> Self {
        let now = Instant::now();
        Self {
            inner,
            timeout,
            last: now,
            read_sleep: Box::pin(tokio::time::sleep_until(now + timeout)),
            write_sleep: Box::pin(tokio::time::sleep_until(now + timeout)),
            _guard: guard,
        }
    }

    /// Called when an operation is pending: `Ready(Err)` once the connection has been idle for
    /// the timeout, else arms `sleep` to wake the task at the deadline.
    fn check_idle(
        last: Instant,
        timeout: Duration,
        sleep: &mut Pin<Box<Sleep>>,
        cx: &mut Context<'_>,
    ) -> Poll<io::Error> {
        loop {
            let deadline = last + timeout;
            if Instant::now() >= deadline {
                return Poll::Ready(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "connection idle for too long",
                ));
            }
            if sleep.deadline() != deadline {
                sleep.as_mut().reset(deadline);
            }
            match sleep.as_mut().poll(cx) {
                Poll::Ready(()) => continue,
                Poll::Pending => return Poll::Pending,
            }
        }
    }
}

impl IdleIo {
    /// A write's outcome: progress resets the idle clock; a pending write checks it.
    fn wrote(
        &mut self,
        r: Poll<io::Result<usize>>,
        cx: &mut Context<'_>,
    ) -> Poll<io::Result<usize>> {
        match r {
            Poll::Ready(r) => {
                if matches!(r, Ok(n) if n > 0) {
                    self.last = Instant::now();
                }
                Poll::Ready(r)
            }
            Poll::Pending => {
                Self::check_idle(self.last, self.timeout, &mut self.write_sleep, cx).map(Err)
            }
        }
    }
}

impl AsyncRead for IdleIo {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let me = self.get_mut();
        let before = buf.filled().len();
        match Pin::new(&mut me.inner).poll_read(cx, buf) {
            Poll::Ready(r) => {
                if buf.filled().len() > before {
                    me.last = Instant::now();
                }
                Poll::Ready(r)
            }
            Poll::Pending => Self::check_idle(me.last, me.timeout, &mut me.read_sleep, cx).map(Err),
        }
    }
}

impl AsyncWrite for IdleIo {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let me = self.get_mut();
        let r = Pin::new(&mut me.inner).poll_write(cx, buf);
        me.wrote(r, cx)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let me = self.get_mut();
        let r = Pin::new(&mut me.inner).poll_write_vectored(cx, bufs);
        me.wrote(r, cx)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let me = self.get_mut();
        match Pin::new(&mut me.inner).poll_flush(cx) {
            Poll::Ready(r) => Poll::Ready(r),
            Poll::Pending => {
                Self::check_idle(me.last, me.timeout, &mut me.write_sleep, cx).map(Err)
            }
        }
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_shutdown(cx)
    }
}

/// Raises this process's soft open-file limit to its hard limit and returns the soft limit now
/// in force (`None` where it cannot be read).
pub fn raise_fd_limit() -> Option<u64> {
    #[cfg(unix)]
    unsafe {
        // SAFETY: getrlimit/setrlimit only read and write the struct passed to them.
        let mut rl = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut rl) != 0 {
            return None;
        }
        if rl.rlim_cur < rl.rlim_max {
            let want = libc::rlimit {
                rlim_cur: rl.rlim_max,
                rlim_max: rl.rlim_max,
            };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &want) == 0 {
                rl.rlim_cur = rl.rlim_max;
            }
        }
        #[allow(clippy::useless_conversion)] // rlim_t is u64 on Linux, not everywhere.
        Some(u64::from(rl.rlim_cur))
    }
    #[cfg(not(unix))]
    None
}

/// File descriptors kept free for the store, result files and the solver.
pub const FD_RESERVE: u64 = 256;

/// Answers a connection over the cap with a `503` and closes it.
async fn refuse(mut stream: TcpStream, detail: String) {
    let body = serde_json::json!({
        "type": super::problem::Kind::Busy.uri(),
        "title": super::problem::Kind::Busy.title(),
        "status": 503,
        "detail": detail,
        "retry_after": 1,
    })
    .to_string();
    let msg = format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/problem+json\r\ncontent-length: {}\r\nretry-after: 1\r\nconnection: close\r\n\r\n{body}",
        body.len()
    );
    let _ = tokio::time::timeout(Duration::from_secs(1), async {
        let _ = stream.write_all(msg.as_bytes()).await;
        let _ = stream.shutdown().await;
    })
    .await;
}

/// Resolves once `stop` holds `true` (or its sender is gone).
pub async fn stopped(stop: &mut watch::Receiver<bool>) {
    let _ = stop.wait_for(|s| *s).await;
}

/// Serves `app` on `listener` until `stop` turns true, then lets open connections finish for
/// `limits.drain` and returns.
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: ConnLimits,
    table: Arc<ConnTable>,
    mut stop: watch::Receiver<bool>,
) -> io::Result<()> {
    loop {
        tokio::select! {
            r = listener.accept() => match r {
                Ok((stream, peer)) => {
                    match table.try_acquire(peer.ip(), &limits) {
                        Ok(guard) => {
                            let _ = stream.set_nodelay(true);
                            tokio::spawn(connection(stream, guard, app.clone(), limits, stop.clone()));
                        }
                        Err(detail) => {
                            tracing::debug!("refused a connection from {peer}: {detail}");
                            tokio::spawn(refuse(stream, detail));
                        }
                    }
                }
                Err(e) => {
                    // Out of file descriptors (EMFILE/ENFILE) or a connection reset before it was
                    // accepted: back off instead of spinning.
                    tracing::warn!("accept: {e}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
            },
            _ = stopped(&mut stop) => break,
        }
    }
    drop(listener);
    let deadline = Instant::now() + limits.drain;
    while table.open() > 0 && Instant::now() < deadline {
        let closed = table.closed.notified();
        if table.open() == 0 {
            break;
        }
        let _ = tokio::time::timeout_at(deadline, closed).await;
    }
    if table.open() > 0 {
        tracing::info!(
            "{} connection(s) still open after the drain; closing them",
            table.open()
        );
    }
    Ok(())
}

async fn connection(
    stream: TcpStream,
    guard: ConnGuard,
    app: Router,
    limits: ConnLimits,
    mut stop: watch::Receiver<bool>,
) {
    let io = TokioIo::new(IdleIo::new(stream, limits.idle_timeout, guard));
    let svc = hyper::service::service_fn(move |req: hyper::Request<Incoming>| {
        let app = app.clone();
        async move { app.oneshot(req.map(Body::new)).await }
    });
    let mut b = hyper::server::conn::http1::Builder::new();
    b.timer(TokioTimer::new())
        .header_read_timeout(limits.header_read_timeout)
        .keep_alive(true)
        .max_buf_size(64 * 1024);
    let conn = b.serve_connection(io, svc).with_upgrades();
    tokio::pin!(conn);
    tokio::select! {
        r = conn.as_mut() => {
            if let Err(e) = r {
                tracing::debug!("connection: {e}");
            }
        }
        _ = stopped(&mut stop) => {
            conn.as_mut().graceful_shutdown();
            let _ = tokio::time::timeout(limits.drain, conn).await;
        }
    }
}
