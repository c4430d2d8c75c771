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
