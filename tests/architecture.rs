//! The layer order of ARCHITECTURE.md holds: no top-level module under src/
//! names one above it. Every `crate::…` path counts (`use` lines, grouped
//! `use crate::{a, b}` and inline paths in code); comments, string and char
//! literals do not. The order is read from the "Layers" table of
//! ARCHITECTURE.md, its one home. No GPU.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Modules by layer index (0 = lowest), from the table under `## Layers`:
/// rows `| N | `module` | … |`.
fn layer_order(doc: &str) -> BTreeMap<String, usize> {
    let section = doc
        .split("\n## ")
        .find(|s| s.starts_with("Layers"))
        .expect("ARCHITECTURE.md has a `## Layers` section");
    let mut order = BTreeMap::new();
    for line in section.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() < 4 {
            continue;
        }
        let (Ok(index), Some(name)) = (
            cells[1].parse::<usize>(),
            cells[2].strip_prefix('`').and_then(|c| c.strip_suffix('`')),
        ) else {
            continue;
        };
        assert!(
            order.insert(name.to_string(), index).is_none(),
            "ARCHITECTURE.md lists `{name}` twice"
        );
    }
    assert!(order.len() > 1, "no layer rows found in ARCHITECTURE.md");
    order
}

/// The code of a Rust file with comments removed and string and char
/// literals blanked, line breaks kept (so offsets still give line numbers).
fn code_only(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    let blank = |out: &mut Vec<u8>, c: u8| out.push(if c == b'\n' { b'\n' } else { b' ' });
    while i < b.len() {
        let rest = &b[i..];
        if rest.starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                blank(&mut out, b[i]);
                i += 1;
            }
        } else if rest.starts_with(b"/*") {
            let mut depth = 0;
            while i < b.len() {
                if b[i..].starts_with(b"/*") {
                    depth += 1;
                    out.extend_from_slice(b"  ");
                    i += 2;
                } else if b[i..].starts_with(b"*/") {
                    depth -= 1;
                    out.extend_from_slice(b"  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    blank(&mut out, b[i]);
                    i += 1;
                }
            }
        } else if rest.starts_with(b"r\"") || rest.starts_with(b"r#") {
            // Raw string: r"…", r#"…"#, …
            let hashes = rest[1..].iter().take_while(|&&c| c == b'#').count();
            if rest.get(1 + hashes) != Some(&b'"') {
                out.push(b[i]);
                i += 1;
                continue;
            }
            let close: Vec<u8> = std::iter::once(b'"')
                .chain(std::iter::repeat_n(b'#', hashes))
                .collect();
            let start = i + 2 + hashes;
            let end = b[start..]
                .windows(close.len())
                .position(|w| w == close.as_slice())
                .map_or(b.len(), |p| start + p + close.len());
            for &c in &b[i..end] {
                blank(&mut out, c);
            }
            i = end;
        } else if b[i] == b'"' {
            blank(&mut out, b[i]);
            i += 1;
            while i < b.len() && b[i] != b'"' {
                let step = if b[i] == b'\\' { 2 } else { 1 };
                for &c in &b[i..(i + step).min(b.len())] {
                    blank(&mut out, c);
                }
                i += step;
            }
            if i < b.len() {
                blank(&mut out, b[i]);
                i += 1;
            }
        } else if b[i] == b'\'' {
            // A char literal ('x', '\n', '"'), else a lifetime.
            let len = if rest.get(1) == Some(&b'\\') {
                rest[2..].iter().position(|&c| c == b'\'').map(|p| p + 3)
            } else {
                let ch = String::from_utf8_lossy(&rest[1..rest.len().min(5)])
                    .chars()
                    .next();
                ch.map(char::len_utf8)
                    .filter(|&n| rest.get(1 + n) == Some(&b'\''))
                    .map(|n| n + 2)
            };
            let n = len.unwrap_or(1);
            for &c in &b[i..(i + n).min(b.len())] {
                blank(&mut out, c);
            }
            i += n;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// `(byte offset, module)` of every top-level module a file's code names
/// through `crate::`: `crate::m`, and each first segment of a
/// `crate::{m::…, n, …}` group.
fn crate_paths(code: &str) -> Vec<(usize, String)> {
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    let mut found = Vec::new();
    let mut from = 0;
    while let Some(p) = code[from..].find("crate::") {
        let at = from + p;
        from = at + "crate::".len();
        let before = code[..at].chars().next_back();
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
            continue;
        }
        let rest = code[from..].trim_start();
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0;
            let mut item_start = true;
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => item_start = true,
                    c if c.is_whitespace() => {}
                    _ if item_start && depth == 0 => {
                        item_start = false;
                        found.push((at, ident(&group[i..])));
                    }
                    _ => {}
                }
            }
        } else {
            found.push((at, ident(rest)));
        }
    }
    found
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("src/ is readable").flatten() {
        let path = entry.path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn no_module_imports_a_layer_above_its_own() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let order = layer_order(&doc);
    let src = root.join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut violations = Vec::new();
    let mut unplaced = Vec::new();
    let mut checked = 0;
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let module = first.trim_end_matches(".rs").to_string();
        // The crate root and the CLI (main.rs and src/cli/) sit above every layer.
        let top = rel.components().count() == 1 && (module == "lib" || module == "main");
        if top || (rel.components().count() > 1 && module == "cli") {
            continue;
        }
        let Some(&own) = order.get(&module) else {
            unplaced.push(module);
            continue;
        };
        let text = std::fs::read_to_string(file).unwrap();
        let code = code_only(&text);
        for (at, target) in crate_paths(&code) {
            checked += 1;
            if target == module {
                continue;
            }
            let line = code[..at].matches('\n').count() + 1;
            match order.get(&target) {
                Some(&other) if other > own => violations.push(format!(
                    "src/{}:{line}: `{module}` (layer {own}) imports `{target}` (layer {other}), \
                     a layer above it: {}",
                    rel.display(),
                    text.lines().nth(line - 1).unwrap_or("").trim()
                )),
                Some(_) => {}
                None => unplaced.push(target),
            }
        }
    }
    unplaced.sort();
    unplaced.dedup();
    assert!(
        unplaced.is_empty(),
        "modules missing from ARCHITECTURE.md's Layers table: {unplaced:?}"
    );
    assert!(
        violations.is_empty(),
        "upward imports (ARCHITECTURE.md, Layers):\n{}",
        violations.join("\n")
    );
    // The scan found the imports it is there to judge.
    assert!(checked > 100, "only {checked} crate:: paths found");
}

#[test]
fn the_scanner_sees_code_paths_and_skips_comments_and_literals() {
    let code = code_only(
        "use crate::{gpu::Context, scene::{self, desc}};\n\
         // crate::bench in a comment\n\
         /* crate::bench /* nested */ crate::bench */\n\
         let s = \"crate::bench\"; let c = '\"'; let r = r#\"crate::bench\"#;\n\
         fn f<'a>(x: &'a str) { crate::render::tess::param(x) }\n",
    );
    let names: Vec<String> = crate_paths(&code).into_iter().map(|(_, m)| m).collect();
    assert_eq!(names, ["gpu", "scene", "render"]);
    let order = layer_order(
        "# x\n\n## Layers\n\n| layer | module |\n|---|---|\n| 0 | `io` |\n| 1 | `gpu` |\n",
    );
    assert_eq!(order.get("gpu"), Some(&1));
}
