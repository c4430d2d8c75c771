//! A third-party OGC API – Processes client against the real `tait serve` binary: OWSLib
//! (`owslib.ogcapi.processes.Processes`, PyPI) lists the processes, describes `tait-sph`, runs
//! the shipped heat plate asynchronously, polls it to `successful` and fetches its results
//! (`tests/ogc/owslib_client.py`, which ends by printing `OWSLIB OK`).
//!
//! OWSLib lives in `target/ogc-venv`, made by `tests/ogc/setup_venv.sh` (CI runs it first). The
//! script writes `target/ogc-venv/.ok` on success and `target/ogc-venv-failed.txt` when pip
//! could not install OWSLib. With `.ok` the test runs; with the failure file it is skipped,
//! saying so; with neither the set-up was not run: under CI (`CI` set) that fails the test,
//! elsewhere it is skipped with a hint.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};

/// Kills the server however the test ends.
struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn owslib_lists_describes_executes_and_fetches_results() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let venv = root.join("target/ogc-venv");
    let failed = root.join("target/ogc-venv-failed.txt");
    if !venv.join(".ok").exists() {
        if failed.exists() {
            let why = std::fs::read_to_string(&failed).unwrap_or_default();
            println!(
                "SKIPPED: OWSLib venv not available (run tests/ogc/setup_venv.sh): {}",
                why.lines().next().unwrap_or("")
            );
            return;
        }
        assert!(
            std::env::var_os("CI").is_none(),
            "neither target/ogc-venv/.ok nor target/ogc-venv-failed.txt exists: \
             tests/ogc/setup_venv.sh was not run"
        );
        println!("SKIPPED: OWSLib venv not available (run tests/ogc/setup_venv.sh)");
        return;
    }

    let data = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_tait"))
        .args(["serve", "--addr", "127.0.0.1:0", "--data"])
        .arg(data.path())
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("tait serve starts");
    let stdout = child.stdout.take().unwrap();
    let _server = Server(child);
    // The first stdout line, once bound: `listening on http://ADDR`.
    let mut lines = BufReader::new(stdout);
    let mut first = String::new();
    lines.read_line(&mut first).unwrap();
    let base = first
        .trim()
        .strip_prefix("listening on ")
        .unwrap_or_else(|| panic!("unexpected first line from tait serve: {first:?}"))
        .to_owned();

    let out = Command::new(venv.join("bin/python"))
        .arg(root.join("tests/ogc/owslib_client.py"))
        .arg(&base)
        .arg(root.join("cases/heat_plate.json"))
        .output()
        .expect("the venv's python runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "owslib_client.py failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    assert_eq!(
        stdout.lines().last(),
        Some("OWSLIB OK"),
        "{stdout}\n{stderr}"
    );
}
