//! Connection flood (issue #15): K idle TCP connections — half have sent half a request line
//! (`GET /heal`), half nothing — are held open against a real `tait serve` child. Every second
//! the bench checks that a fresh `GET /healthz` answers 200 within 1 s, and polls every idle
//! socket with a non-blocking read to see whether the server has closed it (EOF or reset) or
//! answered it (e.g. `408`). Reports when the server first and last closed idle sockets, how many
//! are open after `--seconds` (default 30), and whether `/healthz` ever failed.
//!
//! `cargo bench --bench connection_flood -- --connections 5000 --seconds 30`. K connections
//! need K descriptors here and K in the server: the soft `RLIMIT_NOFILE` (inherited by the
//! server) is checked first; raise it with `bash -c 'ulimit -n 65536; cargo bench …'`.

#[path = "../tests/fuzz_support/mod.rs"]
mod fuzz_support;

use fuzz_support::{simple, Outcome, ServerProcess};
use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, PartialEq, Debug)]
enum State {
    Open,
    /// The server sent bytes (a response to the half request) and has not closed yet.
    Answered,
    Closed,
}

fn main() {
    let (mut k, mut seconds) = (5000usize, 30u64);
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let v = it.next().and_then(|v| v.parse::<u64>().ok());
        match (a.as_str(), v) {
            ("--connections", Some(v)) => k = v as usize,
            ("--seconds", Some(v)) => seconds = v,
            ("--bench", _) => {}
            _ => {
                eprintln!("usage: --connections K --seconds S");
                std::process::exit(2);
            }
        }
    }
    let soft = std::fs::read_to_string("/proc/self/limits")
        .ok()
        .and_then(|l| {
            l.lines()
                .find(|l| l.starts_with("Max open files"))?
                .split_whitespace()
                .nth(3)?
                .parse::<u64>()
                .ok()
        });
    if soft.is_some_and(|n| n < k as u64 + 256) {
        eprintln!(
            "the soft RLIMIT_NOFILE is {soft:?}, {} needed: run under `bash -c 'ulimit -n 65536; …'`",
            k + 256
        );
        std::process::exit(2);
    }
    let server = ServerProcess::start(&[("RUST_LOG", "warn")]).unwrap_or_else(|e| panic!("{e}"));
    let addr = server.addr;
    println!("connection flood: {k} idle connections (half sent `GET /heal`), {seconds} s, server pid {}, RLIMIT_NOFILE soft {soft:?}", server.pid);

    let t_open = Instant::now();
    let mut socks = Vec::with_capacity(k);
    let mut failed_connects = 0usize;
    for i in 0..k {
        match TcpStream::connect_timeout(&addr, Duration::from_secs(2)) {
            Ok(mut s) => {
                if i % 2 == 0 {
                    let _ = s.write_all(b"GET /heal");
                }
                let _ = s.set_nonblocking(true);
                socks.push((s, State::Open, None::<f64>));
            }
            Err(_) => failed_connects += 1,
        }
    }
    println!(
        "opened {} connections in {:.2} s ({failed_connects} failed)",
        socks.len(),
        t_open.elapsed().as_secs_f64()
    );

    let t0 = Instant::now();
    let mut health_failures = Vec::new();
    let mut worst_health = Duration::ZERO;
    let mut buf = [0u8; 4096];
    for sec in 1..=seconds {
        let next = t0 + Duration::from_secs(sec);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
        let t = Instant::now();
        let h = simple(addr, "GET", "/healthz", None, Duration::from_secs(1));
        let took = t.elapsed();
        worst_health = worst_health.max(took);
        if !matches!(h, Outcome::Response(ref r) if r.status == 200) {
            health_failures.push(format!("at {sec} s: {h:?} after {took:?}"));
        }
        let now = t0.elapsed().as_secs_f64();
        for (s, state, closed_at) in socks.iter_mut() {
            if *state == State::Closed {
                continue;
            }
            match s.read(&mut buf) {
                Ok(0) => {
                    *state = State::Closed;
                    *closed_at = Some(now);
                }
                Ok(_) => *state = State::Answered,
                Err(e) if e.kind() == ErrorKind::WouldBlock => {}
                Err(_) => {
                    *state = State::Closed;
                    *closed_at = Some(now);
                }
            }
        }
        let count = |st: State| socks.iter().filter(|(_, s, _)| *s == st).count();
        println!(
            "t = {sec:>3} s: healthz {} in {:.3} s; open {}, answered {}, closed {}",
            if matches!(h, Outcome::Response(ref r) if r.status == 200) {
                "200"
            } else {
                "FAILED"
            },
            took.as_secs_f64(),
            count(State::Open),
            count(State::Answered),
            count(State::Closed)
        );
    }
    let closes: Vec<f64> = socks.iter().filter_map(|(_, _, c)| *c).collect();
    let first = closes.iter().copied().fold(f64::INFINITY, f64::min);
    let last = closes.iter().copied().fold(0.0, f64::max);
    let still_open = socks.iter().filter(|(_, s, _)| *s != State::Closed).count();
    println!(
        "summary: {} of {} idle connections still open after {seconds} s",
        still_open,
        socks.len()
    );
    if closes.is_empty() {
        println!("summary: the server closed no idle connection");
    } else {
        println!(
            "summary: the server closed {} idle connections, the first seen closed at {first:.0} s, the last at {last:.0} s",
            closes.len()
        );
    }
    println!(
        "summary: healthz failed {} times (slowest answer {:.3} s){}",
        health_failures.len(),
        worst_health.as_secs_f64(),
        if health_failures.is_empty() {
            String::new()
        } else {
            format!(": {}", health_failures.join("; "))
        }
    );
    let rss = std::fs::read_to_string(format!("/proc/{}/status", server.pid))
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:").map(|v| v.trim().to_owned()))
        .unwrap_or_default();
    println!(
        "summary: server RSS holding them: {rss} (times count from the last connection opened)"
    );
    let panics = server.panics();
    if !panics.is_empty() {
        println!("server panicked: {panics:?}");
        std::process::exit(1);
    }
}
