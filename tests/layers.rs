//! The layer map of ARCHITECTURE.md, checked: every `crate::…` path in `src/` points to a module
//! on the same floor or a lower one, the faces never reach each other, and every top-level
//! module has a floor. The table in ARCHITECTURE.md is the data, so the map and the check
//! cannot drift apart.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The floors of ARCHITECTURE.md's layer map, top first: each row's modules (`cli/` → `cli`,
/// `take.rs` → `take`) with the row's height (the top row highest).
fn floors(architecture: &str) -> BTreeMap<String, (usize, String)> {
    let rows: Vec<&str> = architecture
        .lines()
        .skip_while(|l| !l.starts_with("| floor |"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .collect();
    assert!(rows.len() >= 4, "ARCHITECTURE.md's layer map has {} rows", rows.len());
    let mut out = BTreeMap::new();
    for (i, row) in rows.iter().enumerate() {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let (floor, modules) = (cells[1], cells[2]);
        for m in modules.split('`').skip(1).step_by(2) {
            // `shaders/*.wgsl` is not a Rust module
            let Some(name) = m.strip_suffix('/').or_else(|| m.strip_suffix(".rs")) else { continue };
            if name.contains('/') || name.contains('*') {
                continue;
            }
            out.insert(name.to_string(), (rows.len() - i, floor.to_string()));
        }
    }
    out
}

/// The code of a Rust source without its comments (line comments and doc comments; a `//`
/// inside a string ends the line early, which can only hide a path, never invent one).
fn code(src: &str) -> String {
    src.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n")
}

/// The top-level modules a source names through `crate::`: `crate::ops::x`, and each head of
/// a group `use crate::{io::y, take::Take}`.
fn crate_refs(src: &str) -> Vec<String> {
    let code = code(src);
    let mut out = Vec::new();
    let mut rest = code.as_str();
    while let Some(i) = rest.find("crate::") {
        // `$crate::` (a macro) and `handover_crate::` are not this crate's paths
        let before = rest[..i].chars().next_back();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0usize;
            let mut head = true;
            let mut word = String::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => head = true,
                    c if head && (c.is_alphanumeric() || c == '_') => word.push(c),
                    _ if head && !word.is_empty() => {
                        out.push(std::mem::take(&mut word));
                        head = false;
                    }
                    _ => {}
                }
            }
            if !word.is_empty() {
                out.push(word);
            }
        } else {
            let word: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            out.push(word);
        }
    }
    out
}

/// The top-level module a source file belongs to (`src/io/c3d/meta.rs` → `io`).
fn module_of(rel: &Path) -> String {
    let first = rel.components().next().unwrap().as_os_str().to_string_lossy().to_string();
    first.strip_suffix(".rs").unwrap_or(&first).to_string()
}

/// Every import against the map, one line each: upward imports, faces reaching each other
/// (`main` is the entry point and may reach both), and modules the map does not place.
fn violations(map: &BTreeMap<String, (usize, String)>, files: &[(PathBuf, String)]) -> Vec<String> {
    let faces_top = map.values().map(|(h, _)| *h).max().unwrap();
    let mut out = Vec::new();
    for (rel, src) in files {
        let from = module_of(rel);
        if from == "lib" {
            continue;
        }
        let Some((h, floor)) = map.get(&from) else {
            out.push(format!("src/{}: module `{from}` is on no floor of ARCHITECTURE.md", rel.display()));
            continue;
        };
        for to in crate_refs(src) {
            if to == from {
                continue;
            }
            let Some((th, tfloor)) = map.get(&to) else { continue };
            if th > h {
                out.push(format!(
                    "src/{}: `{from}` ({floor}) imports `{to}` ({tfloor}), a floor above",
                    rel.display()
                ));
            } else if th == h && *h == faces_top && from != "main" && to != "main" {
                out.push(format!("src/{}: face `{from}` imports face `{to}`", rel.display()));
            }
        }
    }
    out
}

fn sources(dir: &Path, root: &Path, out: &mut Vec<(PathBuf, String)>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            sources(&p, root, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push((p.strip_prefix(root).unwrap().to_path_buf(), std::fs::read_to_string(&p).unwrap()));
        }
    }
}

fn the_map() -> BTreeMap<String, (usize, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    floors(&std::fs::read_to_string(root.join("ARCHITECTURE.md")).unwrap())
}

#[test]
fn every_import_points_down_the_layer_map() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&root, &root, &mut files);
    let map = the_map();
    for m in ["cli", "app", "ops", "method", "io", "rig", "take", "geom"] {
        assert!(map.contains_key(m), "{m} is not in the layer map: {map:?}");
    }
    assert!(map["app"].0 > map["ops"].0 && map["ops"].0 > map["method"].0 && map["method"].0 > map["io"].0);
    assert!(files.len() > 50, "{} sources", files.len());
    let v = violations(&map, &files);
    assert!(v.is_empty(), "{} imports break the layer map:\n{}", v.len(), v.join("\n"));
}

/// The check itself: an upward import, a face reaching the other face, a grouped import and an
/// unplaced module are each caught; comments, `$crate` and a same-floor import are not.
#[test]
fn the_check_catches_upward_imports() {
    let map = the_map();
    let f = |path: &str, src: &str| violations(&map, &[(PathBuf::from(path), src.to_string())]);
    assert_eq!(f("io/x.rs", "use crate::ops::corpus::load_take;\n").len(), 1);
    assert_eq!(f("take.rs", "fn f() { crate::method::align::align_take(); }").len(), 1);
    assert_eq!(f("rig/fit.rs", "use crate::{take::Take, method::{align, posedb::PoseDb}};").len(), 1);
    assert_eq!(f("app/x.rs", "use crate::cli::args;").len(), 1);
    assert_eq!(f("cli/x.rs", "use crate::app::engine;").len(), 1);
    assert_eq!(f("newthing.rs", "").len(), 1);
    assert!(
        f("io/x.rs", "// see crate::ops::corpus\n/// [`crate::app::App`]\nuse crate::take::Take;").is_empty()
    );
    assert!(
        f("method/x.rs", "macro_rules! m { () => { $crate::ops::x() } }\nuse crate::rig::fit;").is_empty()
    );
    assert!(f("main.rs", "use crate::{cli, app};").is_empty());
    assert_eq!(crate_refs("use crate::{io::{self, Format}, take::Take};"), ["io", "take"]);
}
