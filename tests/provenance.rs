//! Provenance (issue #17): every `summary.json` says what computed it (version, commit), from
//! which case (SHA-256 of `case.json`), where (threads, CPU, OS) and when (RFC 3339 UTC); two
//! runs of one case on one build and thread count have the same digest and identical results.

use sha2::{Digest, Sha256};
use std::fs;
use std::path::Path;
use std::process::Command;
use tait::cases::{parse_case, shipped::shipped};
use tait::run::{run_case, RunOptions, Summary};
use tait::sph::observer::{CancelToken, NoObserver};

fn run(dir: &Path) -> Summary {
    // The shipped cavity at 10², to t = 0.05 s: a few hundred steps of the full fluid scheme
    // (continuity, δ-SPH, shifting, Adami walls), so the comparison covers every term.
    let mut v: serde_json::Value =
        serde_json::from_str(shipped("lid_driven_cavity").expect("shipped")).expect("json");
    v["resolution"] = serde_json::json!({ "nx": 10 });
    v["run"]["t_end"] = 0.05.into();
    v["output"]["vtk"] = false.into();
    let case = parse_case(&v.to_string()).expect("valid case");
    let opts = RunOptions::new(dir);
    run_case(&case, &opts, &mut NoObserver, &CancelToken::new()).expect("run")
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// `YYYY-MM-DDTHH:MM:SSZ`, each field in range.
fn is_rfc3339_utc(s: &str) -> bool {
    let b = s.as_bytes();
    let digits = |r: std::ops::Range<usize>| b[r].iter().all(u8::is_ascii_digit);
    b.len() == 20
        && digits(0..4)
        && b[4] == b'-'
        && digits(5..7)
        && b[7] == b'-'
        && digits(8..10)
        && b[10] == b'T'
        && digits(11..13)
        && b[13] == b':'
        && digits(14..16)
        && b[16] == b':'
        && digits(17..19)
        && b[19] == b'Z'
}

#[test]
fn summary_provenance_names_build_case_machine_and_times_and_repeats_exactly() {
    let root = std::env::temp_dir().join(format!("tait-provenance-{}", std::process::id()));
    let _ = fs::remove_dir_all(&root);
    let (a, b) = (root.join("a"), root.join("b"));
    let sa = run(&a);
    let sb = run(&b);
    let p = sa.provenance.clone().expect("provenance in the summary");

    // The digest is the SHA-256 of the case file as written.
    let case_bytes = fs::read(a.join("case.json")).unwrap();
    assert_eq!(p.case_sha256, hex(&Sha256::digest(&case_bytes)));
    // The summary on disk carries the same block.
    let on_disk: Summary =
        serde_json::from_str(&fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(on_disk.provenance.as_ref(), Some(&p));

    assert_eq!(p.tait_version, env!("CARGO_PKG_VERSION"));
    // In a checkout (the tests run in one; CI clones) the commit is HEAD's, unless the build
    // was given one explicitly (`TAIT_GIT_COMMIT` in the environment, see build.rs).
    let head = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned());
    match (head, std::env::var_os("TAIT_GIT_COMMIT")) {
        (Some(h), None) => assert_eq!(p.git_commit, h, "commit embedded at build time"),
        _ => assert!(!p.git_commit.is_empty()),
    }
    assert_eq!(p.threads, rayon::current_num_threads());
    assert!(p.cpu_cores >= 1);
    assert!(!p.cpu_model.is_empty() && !p.os.is_empty());
    assert!(p.os.starts_with(std::env::consts::OS));
    assert!(is_rfc3339_utc(&p.started), "{}", p.started);
    assert!(is_rfc3339_utc(&p.finished), "{}", p.finished);
    // Same format, fixed width: lexical order is time order.
    assert!(p.started <= p.finished);

    // Same case, build and thread count: same digest, bit-identical results.
    let q = sb.provenance.expect("provenance");
    assert_eq!(q.case_sha256, p.case_sha256);
    assert_eq!(
        fs::read(a.join("final.json")).unwrap(),
        fs::read(b.join("final.json")).unwrap(),
        "final.json of two identical runs"
    );
    assert_eq!(
        fs::read(a.join("residuals.csv")).unwrap(),
        fs::read(b.join("residuals.csv")).unwrap()
    );
    assert_eq!((sa.steps, sa.errors), (sb.steps, sb.errors));
    let _ = fs::remove_dir_all(&root);
}
