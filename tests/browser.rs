//! The browser test (`tests/browser/live_view.mjs`, Playwright driving headless Chromium)
//! against a real `tait serve` child process on a loopback port: the page served from the
//! binary, heat plate and a short cavity submitted from it, the live view (particles with
//! `kind`, residuals, `score`), a server restart mid-run (SIGTERM, started again on the same
//! port and data folder: the page reconnects, the job resumes), replay of stored snapshots,
//! and screenshots in `target/browser-shots/`.
//!
//! Skipped, saying so on stderr (`SKIPPED: …`), only when `node`, `tests/browser/node_modules`
//! (`npm ci` there) or `/usr/bin/chromium` is missing; `.ci/run` installs them.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn missing() -> Option<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    if Command::new("node").arg("--version").output().is_err() {
        return Some("node is not installed".into());
    }
    if !root
        .join("tests/browser/node_modules/playwright-core")
        .is_dir()
    {
        return Some("tests/browser/node_modules is missing (cd tests/browser && npm ci)".into());
    }
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    if !Path::new(&chromium).exists() {
        return Some(format!(
            "{chromium} is missing (apt-get install -y chromium)"
        ));
    }
    None
}

/// A free loopback port (bound and released; the server binds it right after).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// Shell-quotes `s` for `sh`.
fn q(s: &Path) -> String {
    format!("'{}'", s.display().to_string().replace('\'', r"'\''"))
}

/// Waits until `GET /healthz` answers on `port`.
fn wait_healthy(port: u16, timeout: Duration) -> bool {
    use std::io::{Read, Write};
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if let Ok(mut s) = std::net::TcpStream::connect(("127.0.0.1", port)) {
            let _ = s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
            let mut buf = String::new();
            if s.read_to_string(&mut buf).is_ok() && buf.starts_with("HTTP/1.1 200") {
                return true;
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    false
}

/// Kills the server whose pid is in the pidfile when the test ends, however it ends.
struct Server {
    pidfile: PathBuf,
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Ok(pid) = std::fs::read_to_string(&self.pidfile) {
            let pid = pid.trim();
            let _ = Command::new("kill").args(["-TERM", pid]).status();
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(10)
                && Command::new("kill")
                    .args(["-0", pid])
                    .status()
                    .is_ok_and(|s| s.success())
            {
                std::thread::sleep(Duration::from_millis(100));
            }
            let _ = Command::new("kill").args(["-KILL", pid]).status();
        }
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore)]
fn the_web_app_shows_live_jobs_in_a_real_browser() {
    if let Some(why) = missing() {
        eprintln!("SKIPPED: the browser test: {why}");
        println!("SKIPPED: the browser test: {why}");
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let work = tempfile::tempdir().unwrap();
    let data = work.path().join("data");
    let pidfile = work.path().join("server.pid");
    let log = work.path().join("server.log");
    let port = free_port();
    let bin = Path::new(env!("CARGO_BIN_EXE_tait"));
    // Starts the server in the background with its pid in the pidfile, and waits for it.
    let start = format!(
        "RUST_LOG=warn TAIT_MIN_FREE_BYTES=16777216 RAYON_NUM_THREADS=1 nohup {bin} serve --addr 127.0.0.1:{port} --data {data} >> {log} 2>&1 < /dev/null &\n\
         echo $! > {pidfile}\n\
         for i in $(seq 1 100); do curl -fs http://127.0.0.1:{port}/healthz > /dev/null 2>&1 && exit 0; \
         (exec 3<>/dev/tcp/127.0.0.1/{port}) 2>/dev/null && exit 0; sleep 0.1; done; exit 1\n",
        bin = q(bin),
        data = q(&data),
        log = q(&log),
        pidfile = q(&pidfile),
    );
    let start_sh = work.path().join("start.sh");
    std::fs::write(&start_sh, format!("#!/bin/bash\n{start}")).unwrap();
    // The restart the page must survive: a graceful stop (the running job checkpoints and is
    // requeued), then the same server again on the same port and data folder.
    let restart_sh = work.path().join("restart.sh");
    std::fs::write(
        &restart_sh,
        format!(
            "#!/bin/bash\nP=$(cat {pidfile}); kill -TERM $P; while kill -0 $P 2>/dev/null; do sleep 0.1; done\nexec bash {start_sh}\n",
            pidfile = q(&pidfile),
            start_sh = q(&start_sh),
        ),
    )
    .unwrap();
    let ok = Command::new("bash")
        .arg(&start_sh)
        .status()
        .unwrap()
        .success();
    let _server = Server {
        pidfile: pidfile.clone(),
    };
    assert!(
        ok && wait_healthy(port, Duration::from_secs(20)),
        "the server did not start: {}",
        std::fs::read_to_string(&log).unwrap_or_default()
    );
    let shots = root.join("target/browser-shots");
    let t0 = Instant::now();
    let out = Command::new("node")
        .current_dir(root.join("tests/browser"))
        .arg("live_view.mjs")
        .arg(format!("http://127.0.0.1:{port}"))
        .arg(&shots)
        .env("TAIT_RESTART_CMD", format!("bash {}", q(&restart_sh)))
        .env("TAIT_CAVITY_T_END", "2")
        .output()
        .expect("node runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!(
        "{stdout}\n{}\n(live_view.mjs took {:.0} s)",
        String::from_utf8_lossy(&out.stderr),
        t0.elapsed().as_secs_f64()
    );
    assert!(
        out.status.success(),
        "live_view.mjs failed; server log:\n{}",
        std::fs::read_to_string(&log).unwrap_or_default()
    );
    assert!(
        !stdout.contains("SKIPPED"),
        "nothing may be skipped against the real server"
    );
    for shot in ["heat_plate.png", "cavity_running.png", "cavity_done.png"] {
        assert!(shots.join(shot).is_file(), "{shot}");
    }
}
