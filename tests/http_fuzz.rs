//! The short HTTP fuzz run (issue #15): 2 000 hostile inputs, fixed seed, against a real
//! `tait serve` child process, with the oracle of `tests/fuzz_support` (no 5xx, no unanswered
//! well-framed request, problem+json on every 4xx to a well-framed request, every answer within
//! 5 s, `/healthz` within 1 s after every 1 000 inputs, no panic on stderr). The long run is
//! `cargo bench --bench http_fuzz -- --inputs 100000 --seed N`; reproduce one input with
//! `--seed S --only INDEX`.

mod fuzz_support;

/// Fixed so a failure reproduces; the bench explores other seeds.
const SEED: u64 = 0x7A17_F022;
const INPUTS: u64 = 2_000;

#[test]
fn hostile_requests_get_bounded_well_formed_answers() {
    let rep = fuzz_support::run(&fuzz_support::Options {
        inputs: INPUTS,
        seed: SEED,
        only: None,
        progress_every: 0,
    })
    .unwrap_or_else(|e| panic!("seed {SEED:#x}: {e}"));
    println!("{}", rep.summary());
    assert_eq!(rep.inputs, INPUTS);
    // The run exercised the API, not only the parser: jobs were created (and dismissed), and
    // well-framed requests got both successes and problem documents.
    assert!(rep.jobs_created > 0, "no input created a job");
    assert_eq!(rep.jobs_created, rep.jobs_dismissed);
    assert!(rep.well.get("200").is_some_and(|&n| n > 0));
    assert!(rep.well.get("404").is_some_and(|&n| n > 0));
    assert_eq!(
        rep.violation_count,
        0,
        "seed {SEED:#x} (rerun one input with `cargo bench --bench http_fuzz -- --seed {SEED} --only INDEX`):\n{}",
        rep.summary()
    );
}

/// The fuzzer's first two findings, each as the smallest request that shows it, now fixed by
/// the problem+json mapper (`service::edge::problem_everywhere`).
mod known_exceptions {
    use super::fuzz_support::{simple, Conn, Corpus, Outcome, ServerProcess, SERVER_ENV};
    use std::time::Duration;

    fn problem_status(out: &Outcome) -> Option<u16> {
        match out {
            Outcome::Response(r) if r.is_problem() => Some(r.status),
            _ => None,
        }
    }

    #[test]
    fn a_path_parameter_that_is_not_utf8_gets_a_problem_document() {
        let server = ServerProcess::start(SERVER_ENV).expect("server starts");
        let out = simple(
            server.addr,
            "GET",
            "/cases/%ff",
            None,
            Duration::from_secs(5),
        );
        assert_eq!(problem_status(&out), Some(400), "{out:?}");
    }

    #[test]
    fn an_unsatisfiable_range_gets_a_problem_document() {
        let server = ServerProcess::start(SERVER_ENV).expect("server starts");
        let corpus = Corpus::load(server.addr).expect("set-up job");
        let req = format!(
            "GET /jobs/{}/results/final.json HTTP/1.1\r\nhost: x\r\nrange: bytes=-0\r\n\r\n",
            corpus.done_job
        );
        let mut c = Conn::open(server.addr, Duration::from_secs(5)).unwrap();
        let out = c.exchange(
            req.as_bytes(),
            false,
            false,
            std::time::Instant::now() + Duration::from_secs(5),
        );
        assert_eq!(problem_status(&out), Some(416), "{out:?}");
    }
}
