//! Errors are typed: no function, closure or alias of fmu-core or shoal returns
//! `Result<_, String>`. An error enum per domain carries the file, the variable, the value and
//! the bound as fields (a caller matches on them), and its Display writes the sentence users
//! read; a String error would hide them again. Tests may still build Strings.

use std::path::{Path, PathBuf};

/// The workspace root (this crate's folder).
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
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

/// The text of a file with `//` comments blanked (line structure kept), so that a comment that
/// mentions the pattern does not count.
fn code_of(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| match l.find("//") {
            Some(k) => l[..k].to_owned(),
            None => l.to_owned(),
        })
        .collect()
}

/// The 1-based lines where a `Result<..., String>` starts: a `Result<` not part of a longer
/// name (`CliResult<`), whose last top-level argument is `String`; the arguments may span
/// lines and nest (`Result<Vec<(u8, String)>, String>`), and `->` inside them is no bracket.
fn string_results(lines: &[String]) -> Vec<usize> {
    let text: Vec<(usize, char)> = lines
        .iter()
        .enumerate()
        .flat_map(|(n, l)| {
            l.chars()
                .chain(std::iter::once('\n'))
                .map(move |c| (n + 1, c))
        })
        .collect();
    let chars: Vec<char> = text.iter().map(|&(_, c)| c).collect();
    let pattern: Vec<char> = "Result<".chars().collect();
    let mut found = Vec::new();
    let mut i = 0;
    while i + pattern.len() <= chars.len() {
        let starts = chars[i..i + pattern.len()] == pattern[..]
            && (i == 0 || !(chars[i - 1].is_alphanumeric() || chars[i - 1] == '_'));
        if !starts {
            i += 1;
            continue;
        }
        // The top-level arguments, split at commas (a trailing comma leaves an empty one).
        let mut depth = 0usize;
        let mut j = i + pattern.len() - 1;
        let mut args = vec![String::new()];
        while j < chars.len() {
            match chars[j] {
                '<' => depth += 1,
                '>' if chars[j - 1] != '-' => {
                    depth -= 1;
                    if depth == 0 {
                        break;
                    }
                }
                ',' if depth == 1 => args.push(String::new()),
                c if depth >= 1 => args.last_mut().unwrap().push(c),
                _ => {}
            }
            j += 1;
        }
        args.retain(|a| !a.trim().is_empty());
        if args.len() >= 2 && args.last().unwrap().trim() == "String" {
            found.push(text[i].0);
        }
        i += 1;
    }
    found
}

#[test]
fn the_scan_finds_string_results_however_they_are_written() {
    let lines = |s: &str| code_of(s);
    assert_eq!(
        string_results(&lines("fn f() -> Result<u8, String> {")),
        [1]
    );
    assert_eq!(
        string_results(&lines("type R<T> = Result<T, String>;")),
        [1]
    );
    assert_eq!(
        string_results(&lines(
            "let f = |x| -> Result<Vec<(u8, String)>, String> { x };"
        )),
        [1]
    );
    assert_eq!(
        string_results(&lines(
            "fn g() -> Result<\n    Box<dyn Fn() -> u8>,\n    String,\n> {"
        )),
        [1]
    );
    assert_eq!(
        string_results(&lines(".collect::<Result<Vec<_>, String>>()?;")),
        [1]
    );
    // Not a String error: a String value, an alias with its own error, a comment.
    for fine in [
        "fn f() -> std::io::Result<String> {",
        "fn f() -> CliResult<String> {",
        "fn f() -> Result<String, TableError> {",
        "fn f() -> Result<(), Fmi3XmlError> { // not Result<(), String>",
    ] {
        assert_eq!(string_results(&lines(fine)), Vec::<usize>::new(), "{fine}");
    }
}

#[test]
fn no_function_of_fmu_core_or_shoal_returns_a_string_error() {
    let mut files = vec![];
    rust_files(&root().join("src"), &mut files);
    rust_files(&root().join("fmu-core").join("src"), &mut files);
    files.sort();
    assert!(files.len() > 80, "only {} files read", files.len());
    let offenders: Vec<String> = files
        .iter()
        .flat_map(|f| {
            let lines = code_of(&std::fs::read_to_string(f).unwrap());
            let shown = f.strip_prefix(root()).unwrap_or(f).display().to_string();
            string_results(&lines)
                .into_iter()
                .map(move |n| format!("{shown}:{n}: {}", lines[n - 1].trim()))
                .collect::<Vec<_>>()
        })
        .collect();
    assert!(
        offenders.is_empty(),
        "Result<_, String> (give the domain's error enum a variant instead):\n  {}",
        offenders.join("\n  ")
    );
}
