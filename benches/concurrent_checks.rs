//! Concurrent case checks (issue #15): ten `POST /cases/check` of a 10⁶-particle case at once
//! once peaked at 11.3 GB and kept 5.2 GB when idle. A real `tait serve` child gets `--clients`
//! (default 10) concurrent checks of the shipped lid-driven cavity at `resolution.nx` `--nx`
//! (default 990: 980 100 fluid + ~12 000 wall particles, under the default limit of 10⁶); the
//! bench prints the server's RSS idle before, its peak while the checks run (sampled every
//! 20 ms), and 15 s after they end, the statuses and the wall time.
//!
//! `cargo bench --bench concurrent_checks -- [--clients N] [--nx N]`

#[path = "../tests/fuzz_support/mod.rs"]
mod fuzz_support;

use fuzz_support::{rss_mib, simple, Outcome, ServerProcess};
use serde_json::Value;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn main() {
    let mut clients = 10usize;
    let mut nx = 990u64;
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        match k.as_str() {
            "--clients" => clients = it.next().and_then(|v| v.parse().ok()).unwrap_or(10),
            "--nx" => nx = it.next().and_then(|v| v.parse().ok()).unwrap_or(990),
            "--bench" => {}
            o => {
                eprintln!("unknown argument {o:?} (--clients N --nx N)");
                std::process::exit(2);
            }
        }
    }
    let server = ServerProcess::start(&[]).expect("server starts");
    let addr = server.addr;
    let pid = server.pid;
    let case = match simple(
        addr,
        "GET",
        "/cases/lid_driven_cavity",
        None,
        Duration::from_secs(10),
    ) {
        Outcome::Response(r) if r.status == 200 => {
            let mut v: Value = serde_json::from_slice(&r.body).expect("case JSON");
            v["resolution"] = serde_json::json!({ "nx": nx });
            v.to_string()
        }
        o => panic!("GET case: {o:?}"),
    };
    std::thread::sleep(Duration::from_secs(1));
    let idle = rss_mib(pid);
    let done = Arc::new(AtomicBool::new(false));
    let sampler = {
        let done = done.clone();
        std::thread::spawn(move || {
            let mut peak = 0.0f64;
            while !done.load(Ordering::SeqCst) {
                peak = peak.max(rss_mib(pid));
                std::thread::sleep(Duration::from_millis(20));
            }
            peak
        })
    };
    let t0 = Instant::now();
    let handles: Vec<_> = (0..clients)
        .map(|_| {
            let body = case.clone();
            std::thread::spawn(move || {
                let t = Instant::now();
                let status = match simple(
                    addr,
                    "POST",
                    "/cases/check",
                    Some(body.as_bytes()),
                    Duration::from_secs(120),
                ) {
                    Outcome::Response(r) => r.status.to_string(),
                    o => format!("{o:?}"),
                };
                (status, t.elapsed().as_secs_f64())
            })
        })
        .collect();
    let results: Vec<(String, f64)> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    let wall = t0.elapsed().as_secs_f64();
    done.store(true, Ordering::SeqCst);
    let peak = sampler.join().unwrap();
    std::thread::sleep(Duration::from_secs(15));
    let after = rss_mib(pid);
    println!("{clients} concurrent checks of the cavity at nx = {nx}: {wall:.1} s");
    for (i, (s, t)) in results.iter().enumerate() {
        println!("  check {i}: {s} in {t:.1} s");
    }
    println!(
        "server RSS: idle {idle:.1} MiB, peak {peak:.1} MiB, 15 s after {after:.1} MiB ({:.2}x idle)",
        after / idle
    );
}
