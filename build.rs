//! Stamps the binaries with the commit they were built from (`KESTREL_COMMIT`), so that a
//! merge of sharded trials refuses parts built from different code.

fn main() {
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map_or_else(|| "unknown".to_owned(), |s| s.trim().to_owned());
    println!("cargo:rustc-env=KESTREL_COMMIT={commit}");
    // Only paths that exist: cargo reruns a script whose watched file is missing on every
    // build, and then rebuilds the library (a fresh checkout may have no packed-refs).
    for path in [".git/HEAD", ".git/refs/heads", ".git/packed-refs"] {
        if std::path::Path::new(path).exists() {
            println!("cargo:rerun-if-changed={path}");
        }
    }
}
