//! The simulation service: REST job API (shaped after OGC API – Processes), job manager, live
//! WebSocket stream, durable store. Start it with [`serve`] (what `tait serve` calls) or, in
//! tests, [`Server::start`].
//!
//! ```text
//! api.rs (handlers) ─┐            ┌─ executor.rs (trait; LocalExecutor: blocking thread + rayon)
//! ws.rs (stream) ────┼─ jobs.rs ──┼─ observe.rs (solver-side Observer, never blocks)
//! problem.rs (9457)  │ (manager)  ├─ hub.rs (seq, replay, history, broadcast)
//! openapi.rs ────────┘            └─ store.rs (SQLite)
//! ```

// `Problem` (an RFC 9457 document, ~144 bytes) is the error of every handler; errors are the cold
// path, and boxing it would only add noise to each `?`.
#![allow(clippy::result_large_err)]

pub mod api;
pub mod config;
pub mod executor;
pub mod hub;
pub mod jobs;
pub mod model;
pub mod observe;
pub mod openapi;
pub mod problem;
pub mod processes;
pub mod store;
pub mod ws;

pub use config::{ConfigError, ServeConfig};
pub use executor::{Executor, LocalExecutor};

use axum::extract::DefaultBodyLimit;
use axum::routing::{get, post};
use axum::Router;
use jobs::JobManager;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use tower_http::trace::TraceLayer;

/// How long a graceful shutdown waits for running jobs to stop.
pub const SHUTDOWN_GRACE: Duration = Duration::from_secs(10);

/// Shared by every handler.
#[derive(Clone)]
pub struct AppState {
    pub mgr: Arc<JobManager>,
    pub config: Arc<ServeConfig>,
    /// Turns `true` when the server shuts down (WebSocket tasks close).
    pub shutdown: watch::Receiver<bool>,
}

/// Why the server could not start or run.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("data folder {path}: {source}")]
    DataDir {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Store(#[from] store::StoreError),
    #[error("listening on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("serving: {0}")]
    Serve(std::io::Error),
}

/// The routes.
pub fn router(state: AppState) -> Router {
    let limit = state.config.max_body_bytes;
    Router::new()
        .route("/", get(api::landing))
        .route("/conformance", get(api::conformance))
        .route("/healthz", get(api::healthz))
        .route("/metrics", get(api::metrics))
        .route("/openapi.json", get(api::openapi_json))
        .route("/cases", get(api::list_cases))
        .route("/cases/check", post(api::check_case))
        .route("/cases/{name}", get(api::get_case))
        .route("/processes", get(processes::list_processes))
        .route("/processes/{id}", get(processes::describe_process))
        .route("/processes/{id}/execution", post(processes::execute))
        .route("/jobs", post(api::create_job).get(api::list_jobs))
        .route("/jobs/{id}", get(api::get_job).delete(api::dismiss_job))
        .route("/jobs/{id}/results", get(api::list_results))
        .route("/jobs/{id}/results/{*file}", get(api::get_result))
        .route("/jobs/{id}/stream", get(ws::stream))
        .fallback(api::not_found)
        .method_not_allowed_fallback(api::method_not_allowed)
        .layer(DefaultBodyLimit::max(limit))
        .layer(TraceLayer::new_for_http())
        .with_state(state)
}

/// A running server.
pub struct Server {
    addr: SocketAddr,
    mgr: Arc<JobManager>,
    stop: watch::Sender<bool>,
    task: tokio::task::JoinHandle<std::io::Result<()>>,
}

impl Server {
    /// Opens the data folder, recovers the job store, binds `config.addr` and starts serving
    /// in the background.
    pub async fn start(
        config: ServeConfig,
        executor: Arc<dyn Executor>,
    ) -> Result<Server, ServeError> {
        config.validate()?;
        std::fs::create_dir_all(&config.data_dir).map_err(|source| ServeError::DataDir {
            path: config.data_dir.clone(),
            source,
        })?;
        let mgr = JobManager::start(
            &config.data_dir,
            config.max_concurrent_jobs,
            config.queue_capacity,
            executor,
        )?;
        let listener = tokio::net::TcpListener::bind(config.addr)
            .await
            .map_err(|source| ServeError::Bind {
                addr: config.addr,
                source,
            })?;
        let addr = listener.local_addr().map_err(ServeError::Serve)?;
        let (stop, shutdown) = watch::channel(false);
        let state = AppState {
            mgr: mgr.clone(),
            config: Arc::new(config),
            shutdown: shutdown.clone(),
        };
        let app = router(state);
        let mut rx = shutdown;
        let task = tokio::spawn(async move {
            axum::serve(listener, app)
                .with_graceful_shutdown(async move {
                    let _ = rx.wait_for(|s| *s).await;
                })
                .await
        });
        Ok(Server {
            addr,
            mgr,
            stop,
            task,
        })
    }

    /// The bound address (the real port when `config.addr` had port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn manager(&self) -> &Arc<JobManager> {
        &self.mgr
    }

    /// Graceful shutdown: stop taking jobs, cancel the running ones (they are queued again and
    /// rerun after the next start), close streams, finish open requests.
    pub async fn shutdown(self) -> Result<(), ServeError> {
        self.mgr.shutdown(SHUTDOWN_GRACE).await;
        let _ = self.stop.send(true);
        match self.task.await {
            Ok(r) => r.map_err(ServeError::Serve),
            Err(e) => Err(ServeError::Serve(std::io::Error::other(e))),
        }
    }
}

/// Logs to stderr (`RUST_LOG`, default `info`); does nothing if a subscriber is already set.
pub fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}

/// Runs the server until SIGINT/SIGTERM, then shuts down gracefully. Prints
/// `listening on http://ADDR` as the first line on stdout once bound (scripts and tests wait
/// for it); logs go to stderr. `tait serve` is a thin wrapper: build a [`ServeConfig`] (e.g.
/// [`ServeConfig::from_env`] overridden by flags), call this inside a tokio runtime.
pub async fn serve(config: ServeConfig) -> Result<(), ServeError> {
    init_tracing();
    let server = Server::start(config, Arc::new(LocalExecutor::default())).await?;
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "listening on http://{}", server.addr());
        let _ = out.flush();
    }
    tracing::info!("listening on http://{}", server.addr());
    shutdown_signal().await;
    tracing::info!("shutting down");
    server.shutdown().await
}

/// [`serve`] on a fresh multi-threaded runtime, for a synchronous `main`.
pub fn serve_blocking(config: ServeConfig) -> Result<(), ServeError> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(ServeError::Serve)?
        .block_on(serve(config))
}
