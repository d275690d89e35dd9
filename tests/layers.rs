//! The crate's rooms use only the rooms below them (ARCHITECTURE.md §2): every `crate::ROOM`
//! path in a source file must name the file's own room or one its layer may use.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

/// Each room and the rooms it may use, as the layer table of ARCHITECTURE.md §2 has them.
fn allowed() -> BTreeMap<&'static str, Vec<&'static str>> {
    let foundations = vec!["math", "error", "config", "seed", "limits", "prefetch", "workers"];
    let with = |extra: &[&'static str]| {
        let mut v = foundations.clone();
        v.extend_from_slice(extra);
        v
    };
    let mut m = BTreeMap::new();
    m.insert("math", vec![]);
    m.insert("error", vec!["math"]);
    m.insert("seed", vec![]);
    m.insert("config", vec!["error"]);
    m.insert("limits", vec!["error"]);
    m.insert("prefetch", vec![]);
    m.insert("workers", vec![]);
    m.insert("model", with(&[]));
    m.insert("reference", with(&[]));
    m.insert("metrics", with(&["reference"]));
    m.insert("plant", with(&["model"]));
    m.insert("randomize", with(&["model", "plant"]));
    m.insert(
        "control",
        with(&["model", "plant", "randomize", "reference", "metrics"]),
    );
    m.insert(
        "task",
        with(&["model", "plant", "randomize", "reference", "metrics", "control"]),
    );
    let above_task = with(&["model", "plant", "randomize", "reference", "metrics", "control", "task"]);
    m.insert("learn", above_task.clone());
    m.insert("batch", above_task.clone());
    let mut server = above_task.clone();
    server.push("batch");
    m.insert("server", server);
    m
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).expect("src/ is readable") {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The room a file belongs to: `src/model/params.rs` -> `model`, `src/math.rs` -> `math`.
fn room_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).expect("a file under src/");
    let first = rel
        .components()
        .next()
        .expect("a path")
        .as_os_str()
        .to_string_lossy()
        .into_owned();
    first.trim_end_matches(".rs").to_string()
}

/// The rooms named by `crate::ROOM` paths in code (line comments and doc comments left out).
fn rooms_used(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if !name.is_empty() {
                out.push((n + 1, name));
            }
        }
        // `use crate::{a::X, b::Y}` groups
        if let Some(i) = code.find("crate::{") {
            let group = &code[i + "crate::{".len()..];
            for part in group.split(',') {
                let name: String = part
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    out.push((n + 1, name));
                }
            }
        }
    }
    out
}

#[test]
fn every_room_uses_only_the_rooms_below_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let allowed = allowed();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut violations = Vec::new();
    for file in &files {
        let room = room_of(&src, file);
        if room == "lib" || room == "python" {
            continue; // the crate root and the bindings may use everything
        }
        let Some(ok) = allowed.get(room.as_str()) else {
            violations.push(format!("{}: room `{room}` is not in the layer table", file.display()));
            continue;
        };
        let text = fs::read_to_string(file).expect("a readable source file");
        // Test modules at the end of a file may use anything.
        let code = text.split("#[cfg(test)]").next().unwrap_or("");
        for (line, used) in rooms_used(code) {
            // Re-exports at the crate root (`crate::State`, `crate::Result`, ...) are foundations.
            let used_room = match used.as_str() {
                "State" => "math",
                "Result" | "GimbalError" => "error",
                "Model" | "Params" | "Formulation" | "BaseMotion" | "MotorParams" => "model",
                r => r,
            };
            if used_room != room && !ok.contains(&used_room) {
                violations.push(format!("{}:{line}: `{room}` uses `crate::{used}`", file.display()));
            }
        }
    }
    assert!(
        violations.is_empty(),
        "layer violations (ARCHITECTURE.md §2):\n{}",
        violations.join("\n")
    );
}
