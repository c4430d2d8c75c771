//! Embeds the git commit the binary is built from as `TAIT_GIT_COMMIT`, for the provenance
//! block of every `summary.json`: a `TAIT_GIT_COMMIT` set at build time wins, else
//! `git rev-parse HEAD`, else "unknown" (outside a checkout or without git).

use std::path::Path;
use std::process::Command;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    // A build without the checkout (a container image) may pass the commit in.
    println!("cargo:rerun-if-env-changed=TAIT_GIT_COMMIT");
    let given = std::env::var("TAIT_GIT_COMMIT")
        .ok()
        .filter(|s| !s.trim().is_empty());
    let commit = given
        .map(|s| s.trim().to_owned())
        .or_else(|| {
            Command::new("git")
                .args(["rev-parse", "HEAD"])
                .output()
                .ok()
                .filter(|o| o.status.success())
                .and_then(|o| String::from_utf8(o.stdout).ok())
                .map(|s| s.trim().to_owned())
                .filter(|s| s.len() == 40 && s.bytes().all(|b| b.is_ascii_hexdigit()))
        })
        .unwrap_or_else(|| "unknown".to_owned());
    // Rebuild when HEAD moves: HEAD itself (a checkout), the branch it names (a commit) and the
    // packed refs (a gc). Only paths that exist are watched (cargo reruns for a missing one).
    let git = Path::new(".git");
    let mut watch = vec![git.join("HEAD"), git.join("packed-refs")];
    if let Ok(head) = std::fs::read_to_string(git.join("HEAD")) {
        if let Some(r) = head.trim().strip_prefix("ref: ") {
            watch.push(git.join(r));
        }
    }
    for p in watch.iter().filter(|p| p.exists()) {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    println!("cargo:rustc-env=TAIT_GIT_COMMIT={commit}");
}
