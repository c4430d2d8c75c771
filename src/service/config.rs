//! Server configuration: one struct, every tunable with its unit and default, filled from the
//! environment by [`ServeConfig::from_env`] (the CLI's flags override it field by field).

use std::net::SocketAddr;
use std::path::PathBuf;

/// How `tait serve` runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServeConfig {
    /// Address to listen on (`TAIT_ADDR`, default `127.0.0.1:8080`; port 0 picks a free port).
    pub addr: SocketAddr,
    /// Data folder: `tait.sqlite` (job records) and `jobs/{id}/` (result files)
    /// (`TAIT_DATA`, default `./tait-data`). Created if missing.
    pub data_dir: PathBuf,
    /// Jobs that run at once (`TAIT_MAX_CONCURRENT_JOBS`, default 2). They share one rayon pool
    /// sized to the machine (`RAYON_NUM_THREADS` to change it).
    pub max_concurrent_jobs: usize,
    /// Jobs that may wait in the queue; one more is refused with 503 (`TAIT_QUEUE_CAPACITY`,
    /// default 64).
    pub queue_capacity: usize,
    /// Largest particle count a submitted case may lay out (`TAIT_MAX_PARTICLES`, default
    /// 1 000 000; never above the case format's own limit).
    pub max_particles: u64,
    /// Largest request body, bytes (`TAIT_MAX_BODY_BYTES`, default 1 MiB).
    pub max_body_bytes: usize,
}

impl Default for ServeConfig {
    fn default() -> Self {
        Self {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            data_dir: PathBuf::from("tait-data"),
            max_concurrent_jobs: 2,
            queue_capacity: 64,
            max_particles: 1_000_000,
            max_body_bytes: 1 << 20,
        }
    }
}

/// A configuration value that does not parse.
#[derive(Debug, thiserror::Error)]
#[error("{var}: {message}, got {value:?}")]
pub struct ConfigError {
    pub var: &'static str,
    pub value: String,
    pub message: String,
}

impl ServeConfig {
    /// The defaults, overridden by `TAIT_ADDR`, `TAIT_DATA`, `TAIT_MAX_CONCURRENT_JOBS`,
    /// `TAIT_QUEUE_CAPACITY`, `TAIT_MAX_PARTICLES` and `TAIT_MAX_BODY_BYTES` where set.
    pub fn from_env() -> Result<Self, ConfigError> {
        Self::from_lookup(|k| std::env::var(k).ok())
    }

    /// Like [`ServeConfig::from_env`] with a custom variable lookup (tests).
    pub fn from_lookup(get: impl Fn(&str) -> Option<String>) -> Result<Self, ConfigError> {
        let mut c = Self::default();
        if let Some(v) = get("TAIT_ADDR") {
            c.addr = parse("TAIT_ADDR", &v, "expected HOST:PORT, e.g. 127.0.0.1:8080")?;
        }
        if let Some(v) = get("TAIT_DATA") {
            c.data_dir = PathBuf::from(v);
        }
        if let Some(v) = get("TAIT_MAX_CONCURRENT_JOBS") {
            c.max_concurrent_jobs = parse("TAIT_MAX_CONCURRENT_JOBS", &v, "expected an integer")?;
        }
        if let Some(v) = get("TAIT_QUEUE_CAPACITY") {
            c.queue_capacity = parse("TAIT_QUEUE_CAPACITY", &v, "expected an integer")?;
        }
        if let Some(v) = get("TAIT_MAX_PARTICLES") {
            c.max_particles = parse("TAIT_MAX_PARTICLES", &v, "expected an integer")?;
        }
        if let Some(v) = get("TAIT_MAX_BODY_BYTES") {
            c.max_body_bytes = parse("TAIT_MAX_BODY_BYTES", &v, "expected an integer")?;
        }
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
        Ok(())
    }
}

fn parse<T: std::str::FromStr>(
    var: &'static str,
    value: &str,
    message: &str,
) -> Result<T, ConfigError> {
    value.trim().parse().map_err(|_| ConfigError {
        var,
        value: value.to_owned(),
        message: message.to_owned(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn environment_overrides_defaults() {
        let c = ServeConfig::from_lookup(|k| match k {
            "TAIT_ADDR" => Some("0.0.0.0:9000".into()),
            "TAIT_QUEUE_CAPACITY" => Some("3".into()),
            _ => None,
        })
        .unwrap();
        assert_eq!(c.addr.port(), 9000);
        assert_eq!(c.queue_capacity, 3);
        assert_eq!(c.max_concurrent_jobs, 2);
    }

    #[test]
    fn bad_environment_value_names_the_variable() {
        let e =
            ServeConfig::from_lookup(|k| (k == "TAIT_ADDR").then(|| "nope".into())).unwrap_err();
        assert_eq!(e.var, "TAIT_ADDR");
    }
}
