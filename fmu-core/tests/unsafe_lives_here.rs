//! All hand-written `unsafe` of the workspace lives in fmu-core, so the check of that rule lives
//! here too: every other crate forbids it at its roots, so the compiler refuses an `unsafe`
//! block anywhere else, and no source file outside fmu-core/src spells the keyword (a root
//! without the attribute would otherwise pass).

use std::path::{Path, PathBuf};

/// The workspace root, above this crate.
fn root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// The workspace members, from the root Cargo.toml's one-line `members = [...]`.
fn members() -> Vec<String> {
    let text = std::fs::read_to_string(root().join("Cargo.toml")).unwrap();
    let line = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("members = ["))
        .expect("a one-line `members = [...]` in the workspace Cargo.toml");
    let list = line.trim_end().strip_suffix(']').unwrap();
    list.split(',')
        .map(|m| m.trim().trim_matches('"').to_owned())
        .filter(|m| !m.is_empty())
        .collect()
}

fn rust_files(dir: &Path, into: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, into);
        } else if path.extension().is_some_and(|e| e == "rs") {
            into.push(path);
        }
    }
}

#[test]
fn every_crate_but_fmu_core_forbids_unsafe_code_at_its_roots() {
    let mut roots = 0;
    for member in members().iter().filter(|m| *m != "fmu-core") {
        let src = root().join(member).join("src");
        for name in ["lib.rs", "main.rs"] {
            let path = src.join(name);
            if let Ok(text) = std::fs::read_to_string(&path) {
                roots += 1;
                assert!(
                    text.lines().any(|l| l.trim() == "#![forbid(unsafe_code)]"),
                    "{} has no #![forbid(unsafe_code)]",
                    path.display()
                );
            }
        }
    }
    // 8 crates besides fmu-core; shoal has a library and a binary.
    assert!(roots >= 9, "only {roots} crate roots found");
}

#[test]
fn no_source_outside_fmu_core_writes_unsafe() {
    let mut files = vec![];
    for member in members().iter().filter(|m| *m != "fmu-core") {
        rust_files(&root().join(member).join("src"), &mut files);
    }
    assert!(files.len() > 50, "only {} files read", files.len());
    let offenders: Vec<_> = files
        .iter()
        .filter(|f| {
            std::fs::read_to_string(f).unwrap().lines().any(|l| {
                let code = l.split("//").next().unwrap_or("");
                code.split(|c: char| !c.is_alphanumeric() && c != '_')
                    .any(|w| w == "unsafe")
            })
        })
        .collect();
    assert!(
        offenders.is_empty(),
        "unsafe outside fmu-core: {offenders:?}"
    );
}
