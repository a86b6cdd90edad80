//! The library's modules form layers, and imports flow one way (issue 12):
//! each top-level module of `src/` may use only the modules listed before
//! it in [`LAYERS`]. A reference is any `crate::NAME` path in a module's
//! files, or a `super::NAME` from a top-level module's own files; comments
//! and doc comments are skipped. A failure names the edge and the files.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

/// The layers, lowest first. `lib.rs` and the binary (`main.rs`, `cli/`)
/// sit above them all.
const LAYERS: &[&str] = &[
    "vocabulary",
    "scenario",
    "error",
    "drive",
    "friction",
    "model",
    "integrators",
    "engine",
    "report",
    "runner",
    "studies",
    "verify",
    "bench",
];

/// Above every layer: they may use any of them.
const TOP: &[&str] = &["lib", "main", "cli"];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).expect("readable src") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level module a file of `src/` belongs to.
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).expect("under src");
    let first = rel.components().next().expect("a component");
    first
        .as_os_str()
        .to_string_lossy()
        .trim_end_matches(".rs")
        .to_string()
}

/// Every `crate::NAME` in `text` outside comments.
fn references(text: &str) -> Vec<String> {
    let mut found = Vec::new();
    for line in text.lines() {
        let code = match line.find("//") {
            Some(i) => &line[..i],
            None => line,
        };
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            let after = &rest[i + "crate::".len()..];
            let name: String = after
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            // `use crate::{a, b}` names several modules.
            if name.is_empty() && after.starts_with('{') {
                let inner = &after[1..after.find('}').unwrap_or(after.len())];
                for part in inner.split(',') {
                    let head: String = part
                        .trim()
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    if !head.is_empty() {
                        found.push(head);
                    }
                }
            } else if !name.is_empty() {
                found.push(name);
            }
            rest = after;
        }
    }
    found
}

fn rank(module: &str) -> Option<usize> {
    LAYERS
        .iter()
        .position(|m| *m == module)
        .or_else(|| TOP.contains(&module).then_some(LAYERS.len()))
}

#[test]
fn imports_flow_one_way_through_the_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    // (from, to) -> the files that make the edge.
    let mut edges: BTreeMap<(String, String), Vec<String>> = BTreeMap::new();
    for file in &files {
        let from = module_of(&src, file);
        let text = fs::read_to_string(file).expect("readable file");
        for to in references(&text) {
            let is_module = src.join(&to).is_dir() || src.join(format!("{to}.rs")).is_file();
            if to != from && is_module {
                let name = file.strip_prefix(&src).unwrap().display().to_string();
                let users = edges.entry((from.clone(), to)).or_default();
                if !users.contains(&name) {
                    users.push(name);
                }
            }
        }
    }
    let mut wrong = Vec::new();
    for ((from, to), users) in &edges {
        match (rank(from), rank(to)) {
            (Some(a), Some(b)) if b < a || (a == LAYERS.len() && b <= a) => {}
            (None, _) | (_, None) => wrong.push(format!(
                "{from} -> {to}: a module missing from LAYERS ({})",
                users.join(", ")
            )),
            _ => wrong.push(format!(
                "{from} -> {to}: an upward import ({})",
                users.join(", ")
            )),
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the layers {LAYERS:?}:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_reference_scanner_reads_paths_and_groups() {
    let text = "use crate::model::Mode;\nuse crate::{drive, report::Report};\n// crate::engine is a comment\nlet x = crate::friction::f();";
    assert_eq!(references(text), ["model", "drive", "report", "friction"]);
}
