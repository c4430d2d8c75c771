//! The dependency direction of STYLE.md, enforced: `sph` (numerics) knows nothing of files,
//! async, HTTP, JSON or the layers above; `io` knows nothing above itself. (The compiler proves
//! the async/HTTP part too: `cargo check --lib --no-default-features` builds without them.)

use std::path::Path;

fn sources(dir: &Path, out: &mut Vec<(String, String)>) {
    for e in std::fs::read_dir(dir).expect("read src dir") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            let text = std::fs::read_to_string(&p).expect("read source");
            out.push((p.display().to_string(), text));
        }
    }
}

fn assert_free_of(layer: &str, forbidden: &[&str]) {
    let mut files = Vec::new();
    sources(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("src")
            .join(layer),
        &mut files,
    );
    assert!(!files.is_empty(), "no sources under src/{layer}");
    for (path, text) in files {
        for (no, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for f in forbidden {
                assert!(
                    !code.contains(f),
                    "{path}:{}: layer `{layer}` must not use `{f}`: {line}",
                    no + 1
                );
            }
        }
    }
}

#[test]
fn numerics_know_nothing_of_files_async_http_or_cases() {
    assert_free_of(
        "sph",
        &[
            "std::fs",
            "std::net",
            "tokio",
            "axum",
            "hyper",
            "serde_json",
            "rusqlite",
            "crate::io",
            "crate::cases",
            "crate::run",
            "crate::service",
            "crate::cli",
        ],
    );
}

#[test]
fn io_knows_nothing_of_the_layers_above() {
    assert_free_of(
        "io",
        &[
            "tokio",
            "axum",
            "crate::cases",
            "crate::run",
            "crate::service",
            "crate::cli",
        ],
    );
}

/// One run loop: outside `sph::runner`, nothing in `src/` steps a scheme itself — the schemes'
/// own `advance` (the integrator call in `sph/fluid/run.rs`, the Euler and conjugate-gradient
/// updates in `sph/heat.rs`) is reached only through the runner, which is the only caller of
/// `Scheme::advance` and `Scheme::stable_dt`.
#[test]
fn only_the_runner_steps_a_scheme() {
    let mut files = Vec::new();
    sources(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("src"),
        &mut files,
    );
    let steppers = [".advance(", ".stable_dt(", "integrator.step("];
    let mut found = Vec::new();
    for (path, text) in &files {
        let allowed: &[&str] = if path.ends_with("sph/runner.rs") {
            &[".advance(", ".stable_dt("]
        } else if path.ends_with("sph/fluid/run.rs") {
            // The fluid scene's `Scheme::advance` is the integrator's step.
            &["integrator.step("]
        } else {
            &[]
        };
        for (no, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for s in steppers {
                if code.contains(s) && !allowed.contains(&s) {
                    found.push(format!("{path}:{}: {line}", no + 1));
                }
            }
        }
    }
    assert!(found.is_empty(), "a second run loop:\n{}", found.join("\n"));
}
