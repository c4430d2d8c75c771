//! The simulation service: REST job API (shaped after OGC API – Processes), job manager, live
//! WebSocket stream, durable store. Start it with [`serve`] (what `tait serve` calls) or, in
//! tests, [`Server::start`].
//!
//! ```text
//! api.rs (handlers) ─┐            ┌─ executor.rs (trait; LocalExecutor: blocking thread + rayon)
//!                    │            ├─ slurm.rs (SlurmExecutor: sbatch, follows the run's events)
//! ws.rs (stream) ────┼─ jobs.rs ──┼─ observe.rs (solver-side Observer, never blocks)
//! problem.rs (9457)  │ (manager)  ├─ hub.rs (seq, replay, history, broadcast)
//! openapi.rs ────────┘            └─ store.rs (SQLite)
//! ```

// `Problem` (an RFC 9457 document, ~144 bytes) is the error of every handler; errors are the cold
// path, and boxing it would only add noise to each `?`.
#![allow(clippy::result_large_err)]

pub mod api;
pub mod auth;
pub mod config;
pub mod edge;
pub mod executor;
pub mod hub;
pub mod jobs;
pub mod listen;
pub mod model;
pub mod observe;
pub mod openapi;
pub mod problem;
pub mod processes;
pub mod replay;
pub mod slurm;
pub mod store;
pub mod sweeps;
pub mod web;
pub mod ws;

pub use config::{ConfigError, ServeConfig};
pub use executor::{Executor, LocalExecutor};

use axum::extract::DefaultBodyLimit;
use axum::middleware;
use axum::routing::{get, post};
use axum::Router;
use jobs::JobManager;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use tower_http::trace::TraceLayer;

/// How long open connections get to finish once the jobs have stopped, in a graceful stop.
pub const DRAIN: Duration = Duration::from_secs(2);

/// Shared by every handler.
#[derive(Clone)]
pub struct AppState {
    pub mgr: Arc<JobManager>,
    pub config: Arc<ServeConfig>,
    /// Turns `true` when the server shuts down (WebSocket tasks send `end` and close).
    pub shutdown: watch::Receiver<bool>,
    /// Slots for case checks (each builds a scene: memory).
    pub checks: Arc<tokio::sync::Semaphore>,
    /// Open connections.
    pub conns: Arc<listen::ConnTable>,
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
    #[error("refusing to listen on {addr} without authentication: create a token (`tait token create --data DIR`, or set TAIT_ADMIN_TOKEN), or pass --insecure to let everyone who reaches the port submit, read and dismiss every job")]
    Insecure { addr: SocketAddr },
    #[error(transparent)]
    Auth(#[from] auth::AuthError),
    #[error("the job executor: {0}")]
    Executor(String),
}

/// The routes, behind the edge layers (outermost first): tracing, CORS, problem+json for every
/// error, authentication, the request timeout, the body limit.
pub fn router(state: AppState) -> Router {
    let limit = state.config.max_body_bytes;
    let cors = edge::cors(&state.config.cors_origins);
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
        .route("/jobs/{id}/stop", post(api::stop_job))
        .route("/jobs/{id}/continue", post(api::continue_job))
        .route("/jobs/{id}/results", get(api::list_results))
        .route("/jobs/{id}/results/{*file}", get(api::get_result))
        .route("/jobs/{id}/stream", get(ws::stream))
        .route("/jobs/{id}/snapshots", get(replay::list_snapshots))
        .route("/jobs/{id}/snapshots/{index}", get(replay::get_snapshot))
        .route(
            "/sweeps",
            post(sweeps::create_sweep).get(sweeps::list_sweeps),
        )
        .route(
            "/sweeps/{id}",
            get(sweeps::get_sweep).delete(sweeps::dismiss_sweep),
        )
        .route("/sweeps/{id}/table", get(sweeps::get_table))
        .route("/app/{file}", get(web::app_file))
        .fallback(api::not_found)
        .method_not_allowed_fallback(api::method_not_allowed)
        .layer(DefaultBodyLimit::max(limit))
        .layer(middleware::from_fn_with_state(
            state.clone(),
            edge::request_timeout,
        ))
        .layer(middleware::from_fn_with_state(
            state.clone(),
            auth::authenticate,
        ))
        .layer(middleware::from_fn(edge::problem_everywhere))
        .layer(cors)
        .layer(TraceLayer::new_for_http())
        .with_state(state)
}

/// A running server.
pub struct Server {
    addr: SocketAddr,
    mgr: Arc<JobManager>,
    stop: watch::Sender<bool>,
    task: tokio::task::JoinHandle<std::io::Result<()>>,
    grace: Duration,
}

/// Whether `addr` can be reached only from this machine.
fn is_loopback(addr: &SocketAddr) -> bool {
    addr.ip().is_loopback()
}

impl Server {
    /// Opens the data folder, recovers the job store, binds `config.addr` and starts serving
    /// in the background.
    pub async fn start(
        mut config: ServeConfig,
        executor: Arc<dyn Executor>,
    ) -> Result<Server, ServeError> {
        config.validate()?;
        std::fs::create_dir_all(&config.data_dir).map_err(|source| ServeError::DataDir {
            path: config.data_dir.clone(),
            source,
        })?;
        let budget = crate::run::Budget {
            max_output_bytes: Some(config.max_job_bytes),
            ..crate::run::Budget::default()
        };
        let mgr = JobManager::start(
            &config.data_dir,
            config.max_concurrent_jobs,
            config.queue_capacity,
            budget,
            executor,
        )?;
        if let Some(t) = &config.admin_token {
            let info = mgr.store().add_token(
                t,
                &auth::NewToken {
                    name: "TAIT_ADMIN_TOKEN".to_owned(),
                    admin: true,
                    ..auth::NewToken::default()
                },
            )?;
            tracing::info!("admin token {} (from TAIT_ADMIN_TOKEN) accepted", info.id);
        }
        if !is_loopback(&config.addr) && !config.insecure && !mgr.store().auth_required()? {
            mgr.stop_all();
            return Err(ServeError::Insecure { addr: config.addr });
        }
        if let Some(limit) = listen::raise_fd_limit() {
            let cap = limit.saturating_sub(listen::FD_RESERVE).max(2) as usize;
            if config.max_connections > cap {
                tracing::warn!(
                    "max_connections {} lowered to {cap}: the open-file limit is {limit}",
                    config.max_connections
                );
                config.max_connections = cap;
            }
        }
        let listener = tokio::net::TcpListener::bind(config.addr)
            .await
            .map_err(|source| ServeError::Bind {
                addr: config.addr,
                source,
            })?;
        let addr = listener.local_addr().map_err(ServeError::Serve)?;
        let (stop, shutdown) = watch::channel(false);
        let limits = listen::ConnLimits {
            max_connections: config.max_connections,
            max_per_client: config.max_connections_per_client,
            header_read_timeout: config.header_read_timeout,
            idle_timeout: config.idle_timeout,
            drain: DRAIN,
        };
        let conns = Arc::new(listen::ConnTable::default());
        let grace = config.shutdown_grace;
        let state = AppState {
            mgr: mgr.clone(),
            checks: Arc::new(tokio::sync::Semaphore::new(config.max_concurrent_checks)),
            config: Arc::new(config),
            shutdown: shutdown.clone(),
            conns: conns.clone(),
        };
        let app = router(state);
        tokio::spawn(edge::trim_heap_periodically(shutdown.clone()));
        let task = tokio::spawn(listen::serve(listener, app, limits, conns, shutdown));
        Ok(Server {
            addr,
            mgr,
            stop,
            task,
            grace,
        })
    }

    /// The bound address (the real port when `config.addr` had port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn manager(&self) -> &Arc<JobManager> {
        &self.mgr
    }

    /// Graceful stop, bounded: stop taking jobs and cancel the running ones (each goes back to
    /// the queue and reruns after the next start; one that does not stop within the grace is
    /// abandoned, still queued), then every stream client gets `end` and the connections close.
    /// Takes at most the grace plus [`DRAIN`] and a second.
    pub async fn shutdown(self) -> Result<(), ServeError> {
        self.mgr.shutdown(self.grace).await;
        let _ = self.stop.send(true);
        match tokio::time::timeout(DRAIN + Duration::from_secs(1), self.task).await {
            Ok(Ok(r)) => r.map_err(ServeError::Serve),
            Ok(Err(e)) => Err(ServeError::Serve(std::io::Error::other(e))),
            Err(_) => {
                tracing::warn!("the accept loop did not stop in time; leaving it");
                Ok(())
            }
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
    let executor: Arc<dyn Executor> = match config.executor {
        config::ExecutorKind::Local => Arc::new(LocalExecutor::default()),
        config::ExecutorKind::Slurm => Arc::new(
            slurm::SlurmExecutor::new(config.slurm.clone(), &config.data_dir)
                .map_err(ServeError::Executor)?,
        ),
    };
    let server = Server::start(config, executor).await?;
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "listening on http://{}", server.addr());
        let _ = out.flush();
    }
    tracing::info!("listening on http://{}", server.addr());
    shutdown_signal().await;
    tracing::info!("shutting down");
    // A second signal during the (bounded) stop ends the process at once.
    tokio::spawn(async {
        shutdown_signal().await;
        tracing::warn!("second stop signal: exiting now");
        std::process::exit(130);
    });
    server.shutdown().await
}

/// [`serve`] on a fresh multi-threaded runtime, for a synchronous `main`. The runtime is shut
/// down without waiting for blocking threads (a solver abandoned by the shutdown must not hold
/// the process: dropping a runtime waits for them forever).
pub fn serve_blocking(config: ServeConfig) -> Result<(), ServeError> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(ServeError::Serve)?;
    let r = rt.block_on(serve(config));
    rt.shutdown_timeout(Duration::from_millis(500));
    r
}
