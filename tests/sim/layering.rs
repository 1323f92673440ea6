//! One-way layering: every `crate::` path in `src/` names a module at or below its own in
//! the order written at the top of `src/lib.rs`; the Bevy-free layers name no Bevy crate;
//! components name no renderer.

use std::path::{Path, PathBuf};

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The order from the `//! layers: a, b, …` line of src/lib.rs, bottom first.
fn layers() -> Vec<String> {
    let lib = std::fs::read_to_string(manifest().join("src/lib.rs")).expect("src/lib.rs");
    let line = lib
        .lines()
        .find_map(|l| l.strip_prefix("//! layers: "))
        .expect("src/lib.rs has a `//! layers: …` line");
    line.split(',').map(|s| s.trim().to_owned()).collect()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("a source folder") {
        let path = entry.expect("an entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The library's files with the layer each belongs to (the binaries sit above them all).
fn library_files() -> Vec<(String, PathBuf)> {
    let src = manifest().join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    files
        .into_iter()
        .filter_map(|path| {
            let rel = path.strip_prefix(&src).expect("under src");
            let first = rel.components().next()?.as_os_str().to_str()?.to_owned();
            if first == "bin" || first == "lib.rs" {
                return None;
            }
            Some((first.trim_end_matches(".rs").to_owned(), path))
        })
        .collect()
}

/// Every `crate::NAME` in `text` (comments and strings included: a doc link against the
/// order is as misleading as an import), with its 1-based line.
fn crate_paths(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(at) = rest.find("crate::") {
            let before = rest[..at].chars().last();
            rest = &rest[at + "crate::".len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue; // `kestrel_crate::` and the like
            }
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == '{')
                .collect();
            out.push((i + 1, name));
        }
    }
    out
}

/// Where an import of `name` from `layer` goes against the order, why.
fn violation(order: &[String], layer: &str, name: &str) -> Option<String> {
    let rank = |m: &str| order.iter().position(|l| l == m);
    let own = rank(layer).unwrap_or_else(|| {
        panic!("module `{layer}` is missing from the layers line of src/lib.rs")
    });
    if name.starts_with('{') {
        return Some("a grouped `crate::{…}` path: write one path per module".into());
    }
    match rank(name) {
        Some(target) if target > own => Some(format!("`{name}` is above `{layer}`")),
        Some(_) => None,
        // The crate root's items (SimPlugin, SimSystems, timestamped_dir) are the systems
        // layer's.
        None if rank("systems").is_some_and(|s| own < s) => Some(format!(
            "`{name}` is the crate root's (systems layer), above `{layer}`"
        )),
        None => None,
    }
}

#[test]
fn no_module_imports_one_above_it() {
    let order = layers();
    let mut wrong = Vec::new();
    for (layer, path) in library_files() {
        let text = std::fs::read_to_string(&path).expect("a source file");
        for (line, name) in crate_paths(&text) {
            if let Some(why) = violation(&order, &layer, &name) {
                wrong.push(format!("{}:{line}: {why}", path.display()));
            }
        }
        let bevy_free = ["vocab", "dataset", "policy", "plot", "learn"];
        for (i, l) in text.lines().enumerate() {
            if bevy_free.contains(&layer.as_str()) && l.contains("bevy") {
                wrong.push(format!(
                    "{}:{}: `{layer}` names Bevy",
                    path.display(),
                    i + 1
                ));
            }
            if layer == "components"
                && (l.contains("crate::render") || l.contains("crate::systems"))
            {
                wrong.push(format!(
                    "{}:{}: a component names a renderer or a system",
                    path.display(),
                    i + 1
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the layers of src/lib.rs:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_layering_check_catches_an_upward_import() {
    let order = layers();
    assert!(violation(&order, "vocab", "policy").is_some());
    assert!(
        violation(&order, "render", "policy").is_some(),
        "render above policy"
    );
    assert!(
        violation(&order, "plot", "learn").is_some(),
        "plot above learn"
    );
    assert!(
        violation(&order, "policy", "SimPlugin").is_some(),
        "the root is the systems layer"
    );
    assert!(
        violation(&order, "scene", "{vocab").is_some(),
        "grouped paths"
    );
    assert!(violation(&order, "systems", "vocab").is_none());
    assert!(violation(&order, "systems", "SimSystems").is_none());
    let found = crate_paths("use crate::policy::Policy; x(my_crate::a); crate::vocab::forward(1)");
    assert_eq!(
        found,
        vec![(1, "policy".to_owned()), (1, "vocab".to_owned())]
    );
    // Every module of src/ is in the order.
    for (layer, _) in library_files() {
        assert!(
            order.contains(&layer),
            "`{layer}` is missing from the layers line"
        );
    }
}
