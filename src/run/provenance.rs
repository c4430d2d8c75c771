//! Provenance of a result: what computed it, from what, where and when — the block
//! `summary.json` carries so two results folders from different builds or machines can be told
//! apart, and a result can be traced to the exact case and build that made it.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::time::{SystemTime, UNIX_EPOCH};

/// `summary.json`'s `provenance` block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// Tait's version (`Cargo.toml`).
    pub tait_version: String,
    /// The git commit the binary was built from (`git rev-parse HEAD` at build time, or the
    /// `TAIT_GIT_COMMIT` the build was given), `unknown` when built outside a checkout.
    pub git_commit: String,
    /// SHA-256 (hex) of `case.json` in the results folder: the case as run, every default
    /// filled in. Equal digests mean equal cases.
    pub case_sha256: String,
    /// Worker threads of the pool the run used (rayon).
    pub threads: usize,
    /// CPU model (`/proc/cpuinfo`'s first `model name`), `unknown` where it cannot be read.
    pub cpu_model: String,
    /// Logical cores the process may use (`std::thread::available_parallelism`).
    pub cpu_cores: usize,
    /// Operating system, architecture and kernel release, e.g. `linux x86_64 6.8.0`.
    pub os: String,
    /// When the run started and ended, UTC, RFC 3339 (seconds).
    pub started: String,
    pub finished: String,
    /// Where the run was resumed from checkpoints after a stop (a restart, `tait run --resume`),
    /// in order. Absent when it ran in one go.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub resumed: Vec<ResumePoint>,
    /// The finished or stopped run this one continued (its end state was this run's start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub continued_from: Option<ContinuedFrom>,
}

/// A resume: the checkpoint's step and simulated time, and when (UTC, RFC 3339).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResumePoint {
    pub step: u64,
    /// s.
    pub time: f64,
    pub at: String,
}

/// What a continued run started from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContinuedFrom {
    /// The earlier run's job id (service) or results folder (CLI).
    pub source: String,
    /// SHA-256 of the earlier run's `case.json`.
    pub case_sha256: String,
    /// The step and simulated time (s) of the state continued from.
    pub step: u64,
    pub time: f64,
}

/// The git commit embedded by `build.rs`.
pub const GIT_COMMIT: &str = env!("TAIT_GIT_COMMIT");

impl Provenance {
    /// The provenance of a run starting now on this thread's pool; `finished` is set to the
    /// start until [`Provenance::finish`] records the end.
    pub fn start(case_json: &[u8]) -> Self {
        let now = rfc3339(SystemTime::now());
        Self {
            tait_version: env!("CARGO_PKG_VERSION").to_owned(),
            git_commit: GIT_COMMIT.to_owned(),
            case_sha256: sha256_hex(case_json),
            threads: rayon::current_num_threads(),
            cpu_model: cpu_model(),
            cpu_cores: std::thread::available_parallelism().map_or(0, |n| n.get()),
            os: os(),
            started: now.clone(),
            finished: now,
            resumed: Vec::new(),
            continued_from: None,
        }
    }

    /// Now, UTC, RFC 3339.
    pub fn now() -> String {
        rfc3339(SystemTime::now())
    }

    pub fn finish(&mut self) {
        self.finished = rfc3339(SystemTime::now());
    }
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_owned())
        })
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".to_owned())
}

fn os() -> String {
    let mut s = format!("{} {}", std::env::consts::OS, std::env::consts::ARCH);
    if let Ok(r) = std::fs::read_to_string("/proc/sys/kernel/osrelease") {
        s.push(' ');
        s.push_str(r.trim());
    }
    s
}

/// `t` as RFC 3339 UTC with whole seconds, e.g. `2026-12-16T08:10:00Z` (times before 1970
/// print as the epoch).
pub fn rfc3339(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Proleptic Gregorian date of a day count since 1970-01-01 (H. Hinnant, "chrono-Compatible
/// Low-Level Date Algorithms", `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn rfc3339_matches_known_dates() {
        let at = |s: u64| rfc3339(UNIX_EPOCH + Duration::from_secs(s));
        assert_eq!(at(0), "1970-01-01T00:00:00Z");
        // 2000-02-29 (a leap day of a century leap year): 11 016 days after the epoch.
        assert_eq!(at(11_016 * 86_400), "2000-02-29T00:00:00Z");
        // `date -u -d @1797406199` → 2026-12-16T07:29:59Z; 2100 is not a leap year.
        assert_eq!(at(1_797_406_199), "2026-12-16T07:29:59Z");
        assert_eq!(at(4_107_542_400), "2100-03-01T00:00:00Z");
        assert_eq!(at(4_107_542_399), "2100-02-28T23:59:59Z");
    }

    #[test]
    fn sha256_matches_the_fips_180_2_vector() {
        // FIPS 180-2, appendix B.1: SHA-256("abc").
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
