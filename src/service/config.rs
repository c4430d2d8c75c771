//! Server configuration: one struct, every tunable with its unit, environment variable and
//! default. It is also the `tait serve` command's argument list (clap reads the flag, else the
//! environment variable, else the default), so `tait serve --help` shows every setting and there
//! is no second list to drift from this one.

use clap::Args;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// Default address: loopback only. Any other address needs tokens or `--insecure`.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8080";

/// How `tait serve` runs.
#[derive(Debug, Clone, PartialEq, Args)]
pub struct ServeConfig {
    /// Address to listen on (port 0 picks a free port). An address other than loopback needs
    /// at least one API token (`tait token create`, or TAIT_ADMIN_TOKEN) unless --insecure.
    #[arg(long, env = "TAIT_ADDR", default_value = DEFAULT_ADDR)]
    pub addr: SocketAddr,
    /// Data folder: `tait.sqlite` (job records, tokens) and `jobs/{id}/` (result files).
    /// Created if missing.
    #[arg(long = "data", env = "TAIT_DATA", default_value = "tait-data")]
    pub data_dir: PathBuf,
    /// Jobs that run at once. They share one rayon pool sized to the machine
    /// (RAYON_NUM_THREADS to change it).
    #[arg(
        long = "max-jobs",
        env = "TAIT_MAX_CONCURRENT_JOBS",
        default_value_t = 2
    )]
    pub max_concurrent_jobs: usize,
    /// Jobs that may wait in the queue; one more is refused with 503.
    #[arg(long, env = "TAIT_QUEUE_CAPACITY", default_value_t = 64)]
    pub queue_capacity: usize,
    /// Largest number of particles (fluid and boundary) a submitted case may lay out.
    #[arg(long, env = "TAIT_MAX_PARTICLES", default_value_t = 1_000_000)]
    pub max_particles: u64,
    /// Largest request body, bytes.
    #[arg(long, env = "TAIT_MAX_BODY_BYTES", default_value_t = 1 << 20)]
    pub max_body_bytes: usize,
    /// Disk budget of one job's results folder, bytes: checked against the case's estimated
    /// output before it runs and enforced while it runs (the job fails, nothing else is harmed).
    #[arg(long, env = "TAIT_MAX_JOB_BYTES", default_value_t = 4 << 30)]
    pub max_job_bytes: u64,
    /// Free space the data disk must keep, bytes: while it has less, new jobs (and
    /// continuations) are refused with 507 `disk-full`; running jobs go on (their own budget
    /// bounds them).
    #[arg(long, env = "TAIT_MIN_FREE_BYTES", default_value_t = 1 << 30)]
    pub min_free_bytes: u64,
    /// Case checks (`POST /cases/check`) that build a scene at once; more wait (up to the
    /// request timeout) for a free slot. Each holds up to ~1 kB per particle.
    #[arg(long, env = "TAIT_MAX_CONCURRENT_CHECKS", default_value_t = 1)]
    pub max_concurrent_checks: usize,
    /// Seconds a client has to send a request's headers, from connecting or from the end of
    /// the previous response.
    #[arg(long = "header-read-timeout", env = "TAIT_HEADER_READ_TIMEOUT", default_value = "10", value_parser = parse_secs)]
    pub header_read_timeout: Duration,
    /// Seconds a request (body read and handler) may take before it is answered 408/503.
    /// WebSocket streams and file downloads in progress are governed by the idle timeout.
    #[arg(long = "request-timeout", env = "TAIT_REQUEST_TIMEOUT", default_value = "30", value_parser = parse_secs)]
    pub request_timeout: Duration,
    /// Seconds a connection may go without a byte read or written before it is closed
    /// (WebSocket pings keep a live stream busy; a peer that stops reading is dropped).
    #[arg(long = "idle-timeout", env = "TAIT_IDLE_TIMEOUT", default_value = "60", value_parser = parse_secs)]
    pub idle_timeout: Duration,
    /// Open connections the server holds at once; one more is answered 503 and closed.
    /// Never more than the process's open-file limit allows.
    #[arg(long, env = "TAIT_MAX_CONNECTIONS", default_value_t = 4096)]
    pub max_connections: usize,
    /// Open connections one client address may hold at once.
    #[arg(long, env = "TAIT_MAX_CONNECTIONS_PER_CLIENT", default_value_t = 1024)]
    pub max_connections_per_client: usize,
    /// Seconds between WebSocket pings; a peer silent for two intervals is dropped.
    #[arg(long = "ws-ping-interval", env = "TAIT_WS_PING_INTERVAL", default_value = "15", value_parser = parse_secs)]
    pub ws_ping_interval: Duration,
    /// Seconds a graceful stop (SIGTERM, SIGINT) waits for running jobs to stop before it closes
    /// the streams; the whole stop takes at most this plus two seconds.
    #[arg(long = "shutdown-grace", env = "TAIT_SHUTDOWN_GRACE", default_value = "6", value_parser = parse_secs)]
    pub shutdown_grace: Duration,
    /// Origins allowed to call the API from a browser (CORS), comma-separated, or `*`.
    /// Empty: no CORS headers (same-origin pages only).
    #[arg(
        long = "cors-origins",
        env = "TAIT_CORS_ORIGINS",
        value_delimiter = ','
    )]
    pub cors_origins: Vec<String>,
    /// An admin API token to accept (stored hashed on start). Handy for containers; otherwise
    /// create tokens with `tait token create`.
    #[arg(long = "admin-token", env = "TAIT_ADMIN_TOKEN", hide_env_values = true)]
    pub admin_token: Option<String>,
    /// Serve a non-loopback address without any API token (everyone who reaches the port may
    /// submit, read and dismiss every job).
    #[arg(long, env = "TAIT_INSECURE")]
    pub insecure: bool,
    /// Where jobs run: `local` (this process, on its rayon pool) or `slurm` (each job an
    /// `sbatch` of `tait run` on the cluster; the data folder must be shared with the nodes).
    #[arg(long, env = "TAIT_EXECUTOR", value_enum, default_value_t = ExecutorKind::Local)]
    pub executor: ExecutorKind,
    #[command(flatten)]
    pub slurm: SlurmConfig,
}

/// Which [`super::Executor`] runs the jobs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExecutorKind {
    Local,
    Slurm,
}

/// How the Slurm executor submits and follows jobs (`--executor slurm`; docs/slurm.md).
#[derive(Debug, Clone, PartialEq, Args)]
pub struct SlurmConfig {
    /// Folder holding `sbatch`, `squeue`, `scontrol` and `scancel` (default: found on PATH).
    #[arg(long = "slurm-bin", env = "TAIT_SLURM_BIN")]
    pub bin: Option<PathBuf>,
    /// The `tait` binary as the nodes see it (an absolute path on the shared file system);
    /// default: this server's own binary.
    #[arg(long = "slurm-tait", env = "TAIT_SLURM_TAIT")]
    pub tait: Option<PathBuf>,
    /// Partition to submit to (default: the cluster's default partition).
    #[arg(long = "slurm-partition", env = "TAIT_SLURM_PARTITION")]
    pub partition: Option<String>,
    /// CPUs per job (`--cpus-per-task`); the run's rayon pool uses exactly the CPUs granted.
    #[arg(long = "slurm-cpus", env = "TAIT_SLURM_CPUS", default_value_t = 2)]
    pub cpus: u32,
    /// Memory a job may ask for at most, MB. A job asks for 1.5× its case's estimated peak
    /// plus 256 MB, within this.
    #[arg(
        long = "slurm-max-mem-mb",
        env = "TAIT_SLURM_MAX_MEM_MB",
        default_value_t = 16_384
    )]
    pub max_mem_mb: u64,
    /// Time limit a job may ask for at most, minutes. A job asks for three times its case's
    /// estimated wall time (scaled to its CPUs) plus ten minutes, within this.
    #[arg(
        long = "slurm-max-minutes",
        env = "TAIT_SLURM_MAX_MINUTES",
        default_value_t = 1440
    )]
    pub max_minutes: u64,
    /// Seconds between looks at Slurm's state of a job (`scontrol show job`); the job's event
    /// log is read five times as often.
    #[arg(long = "slurm-poll", env = "TAIT_SLURM_POLL", default_value = "1", value_parser = parse_secs)]
    pub poll: Duration,
}

impl Default for ServeConfig {
    /// The values `tait serve` uses with no flag and no environment variable set.
    fn default() -> Self {
        use clap::{CommandFactory, FromArgMatches, Parser};
        #[derive(Parser)]
        struct Wrap {
            #[command(flatten)]
            c: ServeConfig,
        }
        // Parse an empty command line with the environment ignored, so the defaults come from
        // the one list above.
        let mut cmd = Wrap::command();
        let ids: Vec<_> = cmd
            .get_arguments()
            .map(|a| a.get_id().to_string())
            .collect();
        for id in ids {
            cmd = cmd.mut_arg(id, |a| a.env(None::<&str>));
        }
        let m = cmd
            .try_get_matches_from(["tait"])
            .expect("the defaults parse");
        Wrap::from_arg_matches(&m).expect("the defaults parse").c
    }
}

/// A configuration value that does not make sense.
#[derive(Debug, thiserror::Error)]
#[error("{var}: {message}, got {value:?}")]
pub struct ConfigError {
    pub var: &'static str,
    pub value: String,
    pub message: String,
}

fn parse_secs(s: &str) -> Result<Duration, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected seconds, e.g. 10 or 0.5, got {s:?}"))?;
    if !(v.is_finite() && v > 0.0 && v <= 86_400.0) {
        return Err(format!("must be within (0, 86400] seconds, got {s}"));
    }
    Ok(Duration::from_secs_f64(v))
}

impl ServeConfig {
    /// The defaults overridden by the `TAIT_*` environment variables (what `tait serve` with no
    /// flags uses).
    pub fn from_env() -> Result<Self, ConfigError> {
        use clap::Parser;
        #[derive(Parser)]
        struct Wrap {
            #[command(flatten)]
            c: ServeConfig,
        }
        let c = Wrap::try_parse_from(["tait"])
            .map_err(|e| ConfigError {
                var: "environment",
                value: String::new(),
                message: e.to_string().trim().to_owned(),
            })
            .map(|w| w.c)?;
        c.validate()?;
        Ok(c)
    }

    /// Checks the values make sense together.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |var, value: String, message: &str| ConfigError {
            var,
            value,
            message: message.to_owned(),
        };
        if self.max_concurrent_jobs == 0 {
            return Err(bad("max_concurrent_jobs", "0".into(), "must be ≥ 1"));
        }
        if self.max_particles == 0 || self.max_particles > crate::cases::validate::MAX_PARTICLES {
            return Err(bad(
                "max_particles",
                self.max_particles.to_string(),
                "must be within 1..=20000000",
            ));
        }
        if self.max_body_bytes < 1024 {
            return Err(bad(
                "max_body_bytes",
                self.max_body_bytes.to_string(),
                "must be ≥ 1024",
            ));
        }
        if self.slurm.cpus == 0 || self.slurm.cpus > 1024 {
            return Err(bad(
                "slurm_cpus",
                self.slurm.cpus.to_string(),
                "must be within 1..=1024",
            ));
        }
        if self.slurm.max_mem_mb < 256 {
            return Err(bad(
                "slurm_max_mem_mb",
                self.slurm.max_mem_mb.to_string(),
                "must be ≥ 256",
            ));
        }
        if self.slurm.max_minutes == 0 {
            return Err(bad("slurm_max_minutes", "0".into(), "must be ≥ 1"));
        }
        if self.max_concurrent_checks == 0 {
            return Err(bad("max_concurrent_checks", "0".into(), "must be ≥ 1"));
        }
        if self.max_connections < 2 || self.max_connections_per_client == 0 {
            return Err(bad(
                "max_connections",
                format!(
                    "{} / {}",
                    self.max_connections, self.max_connections_per_client
                ),
                "must be ≥ 2 in all and ≥ 1 per client",
            ));
        }
        if self.max_job_bytes < 1 << 20 {
            return Err(bad(
                "max_job_bytes",
                self.max_job_bytes.to_string(),
                "must be ≥ 1 MiB",
            ));
        }
        if let Some(t) = &self.admin_token {
            if t.len() < 16 {
                return Err(bad(
                    "TAIT_ADMIN_TOKEN",
                    "(hidden)".into(),
                    "must be at least 16 characters",
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Wrap {
        #[command(flatten)]
        c: ServeConfig,
    }

    #[test]
    fn flags_override_defaults_and_defaults_are_the_documented_ones() {
        let d = ServeConfig::default();
        assert_eq!(d.addr, DEFAULT_ADDR.parse().unwrap());
        assert_eq!(d.max_concurrent_jobs, 2);
        assert_eq!(d.header_read_timeout, Duration::from_secs(10));
        assert!(d.cors_origins.is_empty());
        let c = Wrap::try_parse_from([
            "x",
            "--addr",
            "0.0.0.0:9000",
            "--queue-capacity",
            "3",
            "--idle-timeout",
            "0.5",
        ])
        .unwrap()
        .c;
        assert_eq!(c.addr.port(), 9000);
        assert_eq!(c.queue_capacity, 3);
        assert_eq!(c.idle_timeout, Duration::from_millis(500));
    }

    #[test]
    fn a_bad_value_names_the_setting() {
        let e = Wrap::try_parse_from(["x", "--idle-timeout=-1"])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("--idle-timeout"), "{e}");
        let c = ServeConfig {
            max_concurrent_checks: 0,
            ..ServeConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().var, "max_concurrent_checks");
    }
}
