//! The shape of the source (ARCHITECTURE.md §2): no source file over 600 lines, Rust or Python,
//! and no cycle among the crate's modules. `tests/layers.rs` checks the rooms against the layer
//! table; this checks the files inside a room too, where two modules that use each other (once
//! `control/calibrate.rs` and `control/tune.rs`) would not show as a layer violation.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

const MAX_LINES: usize = 600;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn files_with(dir: &Path, exts: &[&str], out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    for entry in entries {
        let path = entry.expect("a directory entry").path();
        let name = path.file_name().unwrap_or_default().to_string_lossy().into_owned();
        if path.is_dir() {
            // build outputs, virtual environments and caches are not source
            if !(name.starts_with('.') || name == "target" || name == "__pycache__" || name.ends_with(".egg-info")) {
                files_with(&path, exts, out);
            }
        } else if path.extension().is_some_and(|e| exts.iter().any(|x| e == *x)) {
            out.push(path);
        }
    }
}

#[test]
fn no_source_file_is_over_600_lines() {
    let root = root();
    let mut files = Vec::new();
    for dir in ["src", "tests", "envs", "agents", "scripts", "benches", "examples"] {
        files_with(&root.join(dir), &["rs", "py", "pyi"], &mut files);
    }
    assert!(files.len() > 100, "the walk sees the source ({} files)", files.len());
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let n = fs::read_to_string(f).expect("a readable source file").lines().count();
            (n > MAX_LINES).then(|| format!("{} ({n} lines)", f.strip_prefix(&root).unwrap().display()))
        })
        .collect();
    assert!(long.is_empty(), "files over {MAX_LINES} lines: {long:?}");
}

/// The module path of a file under `src/`: `model/params.rs` -> `model::params`, `model/mod.rs`
/// -> `model`, `lib.rs` -> `` (the crate root).
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).expect("a file under src/").with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib")) {
        parts.pop();
    }
    parts.join("::")
}

fn parent(module: &str) -> &str {
    module.rsplit_once("::").map_or("", |(p, _)| p)
}

/// Whether `a` is `b` or lies inside it.
fn within(a: &str, b: &str) -> bool {
    b.is_empty() || a == b || a.starts_with(&format!("{b}::"))
}

/// The longest known module that a path (`a::b::Item`, from the crate root) names.
fn resolve(path: &[&str], modules: &BTreeSet<String>) -> Option<String> {
    (1..=path.len())
        .rev()
        .map(|k| path[..k].join("::"))
        .find(|m| modules.contains(m))
}

/// The modules that `code` (the file of module `me`) names through `crate::`, `super::` and
/// `self::` paths, `use` groups included (`use super::{a::X, b}`).
fn modules_named(code: &str, me: &str, modules: &BTreeSet<String>) -> BTreeSet<String> {
    // `self::` in a file is the file's module, `super::` its parent (for `a/mod.rs` too: its module is `a`).
    let mut out = BTreeSet::new();
    let ident = |s: &str| -> String { s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect() };
    for line in code.lines() {
        let code = line.split("//").next().unwrap_or("");
        for (prefix, base) in [
            ("crate::", String::new()),
            ("super::", parent(me).to_string()),
            ("self::", me.to_string()),
        ] {
            let mut from = 0;
            while let Some(i) = code[from..].find(prefix).map(|i| from + i) {
                // `super::super::x`, `crate::a::b`: collect the path's segments
                let before = &code[..i];
                let rest = &code[i + prefix.len()..];
                from = i + prefix.len();
                if before.ends_with("::") || before.ends_with(|c: char| c.is_alphanumeric() || c == '_') {
                    continue; // part of a longer path (`super::super::`), read from its start
                }
                let mut base = base.clone();
                let mut tail = rest;
                while let Some(t) = tail.strip_prefix("super::") {
                    base = parent(&base).to_string();
                    tail = t;
                }
                let mut heads: Vec<String> = Vec::new();
                if let Some(group) = tail.strip_prefix('{') {
                    let group = group.split('}').next().unwrap_or("");
                    heads.extend(group.split(',').map(|p| p.trim().to_string()));
                } else {
                    heads.push(tail.to_string());
                }
                for head in heads {
                    let mut path: Vec<String> = if base.is_empty() {
                        Vec::new()
                    } else {
                        base.split("::").map(String::from).collect()
                    };
                    let mut h = head.as_str();
                    loop {
                        let seg = ident(h);
                        if seg.is_empty() {
                            break;
                        }
                        path.push(seg.clone());
                        h = &h[seg.len()..];
                        match h.strip_prefix("::") {
                            Some(t) if !t.starts_with('{') => h = t,
                            _ => break,
                        }
                    }
                    let refs: Vec<&str> = path.iter().map(String::as_str).collect();
                    if let Some(m) = resolve(&refs, modules) {
                        out.insert(m);
                    }
                }
            }
        }
    }
    out
}

/// A cycle in `graph`, as its modules with the first repeated at the end, or `None`.
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in graph.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let i = stack.iter().position(|s| s == m).expect("on the stack");
                    let mut cycle = stack[i..].to_vec();
                    cycle.push(m.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(m, graph, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(n, graph, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

/// The crate's module graph: an edge from each module to every module its code names, leaving
/// out the edges between a module and its own ancestors or descendants (a `mod.rs` re-exports
/// its children and they use its items: that is how Rust nests modules, not a cycle).
fn module_graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = root().join("src");
    let mut files = Vec::new();
    files_with(&src, &["rs"], &mut files);
    let modules: BTreeSet<String> = files.iter().map(|f| module_of(&src, f)).collect();
    let mut graph = BTreeMap::new();
    for file in &files {
        let me = module_of(&src, file);
        let text = fs::read_to_string(file).expect("a readable source file");
        let code = text.split("#[cfg(test)]").next().unwrap_or(""); // test modules may use anything
        let named = modules_named(code, &me, &modules)
            .into_iter()
            .filter(|m| !within(m, &me) && !within(&me, m))
            .collect();
        graph.insert(me, named);
    }
    graph
}

#[test]
fn the_module_graph_has_no_cycle() {
    let graph = module_graph();
    assert!(graph.len() > 50, "the walk sees the crate ({} modules)", graph.len());
    // the graph sees real edges: the calibration uses the tuner, the batch uses the tasks
    assert!(
        graph["control::calibrate"].contains("control::tune"),
        "{:?}",
        graph["control::calibrate"]
    );
    assert!(graph.values().any(|e| e.iter().any(|m| m.starts_with("task"))));
    let cycle = find_cycle(&graph);
    assert!(
        cycle.is_none(),
        "module cycle: {}",
        cycle.unwrap_or_default().join(" -> ")
    );
}

#[test]
fn the_cycle_finder_and_the_path_reader_can_fail() {
    let g = |edges: &[(&str, &str)]| {
        let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for (a, b) in edges {
            g.entry(a.to_string()).or_default().insert(b.to_string());
            g.entry(b.to_string()).or_default();
        }
        g
    };
    assert_eq!(
        find_cycle(&g(&[("a", "b"), ("b", "c"), ("c", "a")])),
        Some(vec!["a".into(), "b".into(), "c".into(), "a".into()])
    );
    assert_eq!(find_cycle(&g(&[("a", "b"), ("a", "c"), ("b", "c")])), None);
    let modules: BTreeSet<String> = ["control", "control::tune", "control::pid", "math"]
        .map(String::from)
        .into();
    let named = modules_named(
        "use super::{tune::Tuner, pid};\nuse crate::math::rot2; // crate::ignored",
        "control::calibrate",
        &modules,
    );
    assert_eq!(
        named,
        ["control::pid", "control::tune", "math"].map(String::from).into()
    );
    let named = modules_named("use super::super::tune::X;", "control::calibrate::search", &modules);
    assert_eq!(named, ["control::tune"].map(String::from).into());
}
