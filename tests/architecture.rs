//! The layer order of ARCHITECTURE.md holds: no top-level module under src/
//! names one above it. Every `crate::…` path counts (`use` lines, grouped
//! `use crate::{a, b}` and inline paths in code); comments, string and char
//! literals do not. The order is read from the "Layers" table of
//! ARCHITECTURE.md, its one home.
//!
//! The folder order holds too: inside each folder of the "Folder order"
//! table (one row per folder, `| `folder` | `a` → `b` → … |`, lowest
//! first), a module (the first path component under the folder: a file
//! `x.rs` or a subfolder `x/`) names only itself and the modules before it,
//! through `super::…` (resolved from the file and the inline modules it
//! sits in, so `super::super::x` from a deeper file counts), `crate::folder::…`
//! and each leaf of a `use` group. The folder's `mod.rs` sits on top. A
//! module naming an item of the folder's `mod.rs` that is not a module
//! (`super::Item`, `crate::folder::Item`, a `super::*` glob) is reported
//! too: it hides an upward import behind a re-export. Every module of a
//! listed folder must be in its row, and every folder in
//! [`ORDERED_FOLDERS`] must have a row. Unit-test code (`#[cfg(test)] mod`,
//! inline or its own file) is exempt, as tests/ is: a test may build its
//! inputs with any module of the folder. `src/cli/`, like `main.rs`, sits
//! above every layer.
//!
//! Every file src/ reads goes through src/io.rs's checked readers: no
//! `fs::read`, `fs::read_to_string`, `File::open` or read-mode
//! `OpenOptions` outside it, except in unit-test code and the files named
//! in [`DIRECT_READERS`] with their reasons. No GPU.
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

/// The folders whose module order the "Folder order" table must give (a
/// row present for another folder is checked too).
const ORDERED_FOLDERS: &[&str] = &["render", "bench", "scene", "surface"];

/// Each folder's modules, lowest first, from the table under
/// `## Folder order`: rows `| `folder` | `a` → `b` → … |`.
fn folder_orders(doc: &str) -> BTreeMap<String, Vec<String>> {
    let section = doc
        .split("\n## ")
        .find(|s| s.starts_with("Folder order"))
        .expect("ARCHITECTURE.md has a `## Folder order` section");
    let tick = |c: &str| {
        c.trim()
            .strip_prefix('`')
            .and_then(|c| c.strip_suffix('`'))
            .map(str::to_string)
    };
    let mut orders = BTreeMap::new();
    for line in section.lines() {
        let cells: Vec<&str> = line.split('|').collect();
        if cells.len() < 4 {
            continue;
        }
        let (Some(folder), Some(modules)) = (
            tick(cells[1]),
            cells[2].split('→').map(tick).collect::<Option<Vec<_>>>(),
        ) else {
            continue;
        };
        assert!(
            orders.insert(folder.clone(), modules).is_none(),
            "ARCHITECTURE.md's Folder order lists `{folder}` twice"
        );
    }
    orders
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

/// Whether `c` can be part of an identifier.
fn ident_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Each leaf of the path tree `s` starts with, as its segments: `a::b::C`
/// gives `[a, b, C]`; `a::{b, c::{d, *}}` gives `[a, b]`, `[a, c, d]` and
/// `[a, c, *]`. A path ends at the first thing that is not a segment or
/// `::` (`(`, `;`, `<`, ` as`).
fn use_tree(s: &str) -> Vec<Vec<String>> {
    let mut segs = Vec::new();
    let mut rest = s.trim_start();
    loop {
        if let Some(group) = rest.strip_prefix('{') {
            let mut leaves = Vec::new();
            let (mut depth, mut item) = (0, 0);
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' | ',' if depth == 0 => {
                        leaves.extend(use_tree(&group[item..i]));
                        item = i + 1;
                        if c == '}' {
                            break;
                        }
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            let prefix = |leaf: Vec<String>| segs.iter().cloned().chain(leaf).collect();
            return leaves.into_iter().map(prefix).collect();
        }
        if rest.starts_with('*') {
            segs.push("*".to_string());
            break;
        }
        let id: String = rest.chars().take_while(|&c| ident_char(c)).collect();
        if id.is_empty() {
            break;
        }
        rest = rest[id.len()..].trim_start();
        segs.push(id);
        match rest.strip_prefix("::") {
            Some(r) => rest = r.trim_start(),
            None => break,
        }
    }
    if segs.is_empty() { vec![] } else { vec![segs] }
}

/// Where a path starts: at the crate root, or `n` modules up (`super::`
/// repeated `n` times).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Root {
    Crate,
    Super(usize),
}

/// Every path a file's code names from the crate root or through `super::`:
/// `(byte offset, root, leaves of its use tree after the root)`.
fn rooted_paths(code: &str) -> Vec<(usize, Root, Vec<Vec<String>>)> {
    let mut found = Vec::new();
    for head in ["crate::", "super::"] {
        for (at, _) in code.match_indices(head) {
            let before = code[..at].chars().next_back();
            if before.is_some_and(|c| ident_char(c) || c == '$' || c == ':') {
                continue;
            }
            let mut rest = code[at + head.len()..].trim_start();
            let root = if head == "crate::" {
                Root::Crate
            } else {
                let mut n = 1;
                while let Some(r) = rest.strip_prefix("super::") {
                    rest = r.trim_start();
                    n += 1;
                }
                Root::Super(n)
            };
            found.push((at, root, use_tree(rest)));
        }
    }
    found.sort_by_key(|&(at, ..)| at);
    found
}

/// `(byte offset, module)` of every top-level module a file's code names
/// through `crate::`: `crate::m`, and each first segment of a
/// `crate::{m::…, n, …}` group.
fn crate_paths(code: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    for (at, root, leaves) in rooted_paths(code) {
        if root != Root::Crate {
            continue;
        }
        let mut firsts: Vec<String> = Vec::new();
        for leaf in leaves {
            if !firsts.contains(&leaf[0]) {
                firsts.push(leaf[0].clone());
            }
        }
        found.extend(firsts.into_iter().map(|m| (at, m)));
    }
    found
}

/// The inline modules of a file's code (`mod name { … }`): the byte range
/// of each body and whether it is unit-test code (`#[cfg(test)]` before
/// it); and the names of the test modules it declares as files
/// (`#[cfg(test)] mod name;`).
fn inline_mods(code: &str) -> (Vec<(std::ops::Range<usize>, bool)>, Vec<String>) {
    let (mut bodies, mut test_files) = (Vec::new(), Vec::new());
    for (at, _) in code.match_indices("mod ") {
        if code[..at].chars().next_back().is_some_and(ident_char) {
            continue;
        }
        let rest = code[at + 4..].trim_start();
        let name: String = rest.chars().take_while(|&c| ident_char(c)).collect();
        let after = rest[name.len()..].trim_start();
        let mut before = code[..at].trim_end();
        if let Some(b) = before.strip_suffix(')') {
            // `pub(crate) mod`, `pub(super) mod`
            before = b.rsplit_once("pub(").map_or(before, |(b, _)| b).trim_end();
        }
        let before = before.strip_suffix("pub").unwrap_or(before).trim_end();
        let test = before.ends_with("#[cfg(test)]");
        if name.is_empty() {
            continue;
        } else if after.starts_with(';') {
            if test {
                test_files.push(name);
            }
            continue;
        } else if !after.starts_with('{') {
            continue;
        }
        let open = code.len() - after.len();
        let mut depth = 0;
        let mut close = code.len();
        for (i, c) in code[open..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        close = open + i;
                        break;
                    }
                }
                _ => {}
            }
        }
        bodies.push((open..close, test));
    }
    (bodies, test_files)
}

/// The folder-order violations of one file of `src/<folder>/` (`rel` is its
/// path under the folder; `order` the folder's row, lowest first): each a
/// line `src/…:LINE: …` quoting the source line.
fn folder_violations(folder: &str, order: &[String], rel: &Path, text: &str) -> Vec<String> {
    let parts: Vec<String> = rel
        .with_extension("")
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    // The file's module path from the crate root: `folder/a/b.rs` is
    // `folder::a::b`, `folder/a/mod.rs` is `folder::a`.
    let mut path = vec![folder.to_string()];
    path.extend(parts.iter().filter(|p| *p != "mod").cloned());
    let Some(module) = path.get(1).cloned() else {
        return Vec::new(); // the folder's mod.rs sits on top
    };
    let rank = |m: &str| order.iter().position(|o| o == m);
    let code = code_only(text);
    let (bodies, _) = inline_mods(&code);
    let mut found = Vec::new();
    for (at, root, leaves) in rooted_paths(&code) {
        let around: Vec<bool> = bodies
            .iter()
            .filter(|(body, _)| body.contains(&at))
            .map(|&(_, test)| test)
            .collect();
        if around.contains(&true) {
            continue; // unit-test code
        }
        let base: &[String] = match root {
            Root::Crate => &[],
            // Up from the inline module the path sits in; a root still
            // inside this file's own modules, or above the crate, is no
            // sibling.
            Root::Super(n) => match (path.len() + around.len()).checked_sub(n) {
                Some(keep) if keep <= path.len() => &path[..keep],
                _ => continue,
            },
        };
        let line = code[..at].matches('\n').count() + 1;
        let quote = text.lines().nth(line - 1).unwrap_or("").trim();
        let place = format!("src/{folder}/{}:{line}", rel.display());
        let mut items = Vec::new();
        for leaf in leaves {
            let full: Vec<&String> = base.iter().chain(&leaf).collect();
            if full.first().map(|s| s.as_str()) != Some(folder) {
                continue;
            }
            let Some(target) = full.get(1).map(|s| s.as_str()) else {
                continue;
            };
            if target == "self" || target == module {
                continue;
            }
            match (rank(&module), rank(target)) {
                (Some(own), Some(other)) if other > own => found.push(format!(
                    "{place}: `{module}` ({folder}/ {own}) names `{target}` ({folder}/ {other}), \
                     later in the folder's order: {quote}"
                )),
                (_, Some(_)) => {}
                (_, None) => items.push(format!("`{target}`")),
            }
        }
        if !items.is_empty() {
            found.push(format!(
                "{place}: `{module}` names {} of src/{folder}/mod.rs, not a module of the folder \
                 (an import through a re-export: name the module that defines it): {quote}",
                items.join(", ")
            ));
        }
    }
    found.dedup();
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

/// The paths of the unit-test modules declared as files among `files`
/// (`#[cfg(test)] mod name;`): `name.rs` and the folder `name/` beside the
/// declaring file's own module; a file under one is test code.
fn test_module_files(files: &[PathBuf]) -> Vec<PathBuf> {
    let mut test_files = Vec::new();
    for file in files {
        let (_, names) = inline_mods(&code_only(&std::fs::read_to_string(file).unwrap()));
        let own = if file.ends_with("mod.rs") {
            file.parent().unwrap().to_path_buf()
        } else {
            file.with_extension("")
        };
        for name in names {
            test_files.push(own.join(format!("{name}.rs")));
            test_files.push(own.join(name));
        }
    }
    test_files
}

/// What reads a file's bytes past the checked input layer: std's whole-file
/// readers, an open for reading, and an `OpenOptions` (or `File::options`)
/// asked to read. `read_dir` is not among them: listing a folder reads no
/// file's bytes, and never opens a FIFO or a device in it.
const DIRECT_READS: [&str; 4] = [
    "fs::read(",
    "fs::read_to_string(",
    "File::open(",
    ".read(true)",
];

/// The files of src/ that may read directly, each with why: every other
/// read goes through src/io.rs's `read_input`, `read_input_text` or
/// `read_binary_input` (a regular file within a size limit, refused before
/// a byte is read otherwise).
const DIRECT_READERS: [(&str, &str); 1] = [(
    "src/io.rs",
    "the checked input layer itself (and its lock file, which holds a pid it writes)",
)];

/// The direct reads ([`DIRECT_READS`], or `use std::fs::{read, read_to_string}`
/// and a glob of `std::fs`) in the code of the file `rel` outside its
/// unit-test modules: each a line `rel:LINE: …` quoting the source line.
fn direct_reads(rel: &str, text: &str) -> Vec<String> {
    let code = code_only(text);
    let (bodies, _) = inline_mods(&code);
    let mut hits: Vec<(usize, String)> = Vec::new();
    for pattern in DIRECT_READS {
        for (at, _) in code.match_indices(pattern) {
            if !code[..at].chars().next_back().is_some_and(ident_char) {
                hits.push((at, format!("`{}`", pattern.trim_end_matches('('))));
            }
        }
    }
    for (at, _) in code.match_indices("use ") {
        if code[..at].chars().next_back().is_some_and(ident_char) {
            continue;
        }
        let tree = &code[at + 4..];
        let tree = &tree[..tree.find(';').unwrap_or(tree.len())];
        for leaf in use_tree(tree) {
            if let [.., fs, item] = leaf.as_slice()
                && fs == "fs"
                && ["read", "read_to_string", "*"].contains(&item.as_str())
            {
                hits.push((at, format!("an import of `fs::{item}`")));
            }
        }
    }
    hits.sort();
    let mut found = Vec::new();
    for (at, what) in hits {
        if bodies
            .iter()
            .any(|(body, test)| *test && body.contains(&at))
        {
            continue; // unit-test code
        }
        let line = code[..at].matches('\n').count() + 1;
        let quote = text.lines().nth(line - 1).unwrap_or("").trim();
        found.push(format!(
            "{rel}:{line}: {what} reads a file past src/io.rs's checked readers \
             (read_input, read_input_text, read_binary_input): {quote}"
        ));
    }
    found
}

#[test]
fn every_file_src_reads_goes_through_the_checked_input_layer() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    files.sort();
    let test_files = test_module_files(&files);
    let mut problems = Vec::new();
    for file in &files {
        let rel = file
            .strip_prefix(root)
            .unwrap()
            .to_string_lossy()
            .into_owned();
        if test_files.iter().any(|t| file.starts_with(t))
            || DIRECT_READERS.iter().any(|(r, _)| *r == rel)
        {
            continue;
        }
        problems.extend(direct_reads(&rel, &std::fs::read_to_string(file).unwrap()));
    }
    assert!(
        problems.is_empty(),
        "direct file reads (route them through src/io.rs, or name the file in \
         DIRECT_READERS with its reason):\n{}",
        problems.join("\n")
    );
}

#[test]
fn a_planted_direct_read_is_named_with_its_line() {
    let found = direct_reads(
        "src/x.rs",
        "use std::fs::{self, read_to_string};\n\
         fn a(p: &Path) -> String { std::fs::read_to_string(p).unwrap() }\n\
         fn b() { let f = File::open(\"x\"); }\n\
         fn c() { OpenOptions::new()\n    .read(true).open(\"x\"); }\n\
         // std::fs::read(\"in a comment\")\n\
         fn d() { let s = \"fs::read(p)\"; my_fs::read(p); fs::read_dir(p); }\n\
         fn e() { OpenOptions::new().append(true).open(\"x\"); }\n\
         #[cfg(test)]\nmod tests { fn t() { std::fs::read(\"x\"); } }\n",
    );
    let tail = "reads a file past src/io.rs's checked readers \
                (read_input, read_input_text, read_binary_input)";
    assert_eq!(
        found,
        [
            format!(
                "src/x.rs:1: an import of `fs::read_to_string` {tail}: use std::fs::{{self, read_to_string}};"
            ),
            format!(
                "src/x.rs:2: `fs::read_to_string` {tail}: fn a(p: &Path) -> String {{ std::fs::read_to_string(p).unwrap() }}"
            ),
            format!("src/x.rs:3: `File::open` {tail}: fn b() {{ let f = File::open(\"x\"); }}"),
            format!("src/x.rs:5: `.read(true)` {tail}: .read(true).open(\"x\"); }}"),
        ]
    );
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
        // The crate root and the CLI (main.rs, cli/) sit above every layer.
        let single = rel.components().count() == 1;
        if (single && (module == "lib" || module == "main")) || (!single && module == "cli") {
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

/// The modules of `src/<folder>/`, sorted: its `.rs` files but `mod.rs`,
/// and its subfolders.
fn folder_modules(dir: &Path) -> Vec<String> {
    let mut modules: Vec<String> = std::fs::read_dir(dir)
        .expect("the folder is readable")
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.path().is_dir() {
                Some(name)
            } else {
                name.strip_suffix(".rs")
                    .filter(|&n| n != "mod")
                    .map(str::to_string)
            }
        })
        .collect();
    modules.sort();
    modules
}

#[test]
fn no_module_names_one_later_in_its_folders_order() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let orders = folder_orders(&doc);
    let missing: Vec<&&str> = ORDERED_FOLDERS
        .iter()
        .filter(|f| !orders.contains_key(**f))
        .collect();
    assert!(
        missing.is_empty(),
        "folders without a row in ARCHITECTURE.md's Folder order: {missing:?}"
    );
    let mut problems = Vec::new();
    for (folder, order) in &orders {
        let dir = root.join("src").join(folder);
        let modules = folder_modules(&dir);
        let mut listed = order.clone();
        listed.sort();
        if listed != modules {
            problems.push(format!(
                "src/{folder}/: the row lists {order:?}, the folder holds {modules:?}"
            ));
        }
        let mut files = Vec::new();
        rust_files(&dir, &mut files);
        files.sort();
        let test_files = test_module_files(&files);
        for file in &files {
            if test_files.iter().any(|t| file.starts_with(t)) {
                continue;
            }
            let text = std::fs::read_to_string(file).unwrap();
            let rel = file.strip_prefix(&dir).unwrap();
            problems.extend(folder_violations(folder, order, rel, &text));
        }
    }
    assert!(
        problems.is_empty(),
        "the folder order (ARCHITECTURE.md, Folder order):\n{}",
        problems.join("\n")
    );
}

#[test]
fn an_upward_import_inside_a_folder_is_named_with_its_line() {
    let order: Vec<String> = ["sample", "height_map", "vdm"].map(String::from).into();
    let check = |rel: &str, text: &str| folder_violations("surface", &order, Path::new(rel), text);
    // Upward: through `super::`, `crate::surface::` and a group leaf.
    let upward = check(
        "sample.rs",
        "use std::f64;\n\
         use super::{height_map::HeightMap, sample::TexelSource};\n\
         fn f() { crate::surface::vdm::build() }\n",
    );
    assert_eq!(
        upward,
        [
            "src/surface/sample.rs:2: `sample` (surface/ 0) names `height_map` (surface/ 1), \
             later in the folder's order: use super::{height_map::HeightMap, sample::TexelSource};",
            "src/surface/sample.rs:3: `sample` (surface/ 0) names `vdm` (surface/ 2), \
             later in the folder's order: fn f() { crate::surface::vdm::build() }",
        ]
    );
    // From a deeper file, `super::super::` is the folder; `super::` its own
    // module; an item of the folder's mod.rs is named as one.
    let deep = check(
        "vdm/trace.rs",
        "use super::super::sample::smallest_root;\n\
         use super::layout::Layout;\n\
         use crate::surface::{AddressMode, height_map::HeightMap};\n",
    );
    assert_eq!(
        deep,
        [
            "src/surface/vdm/trace.rs:3: `vdm` names `AddressMode` of src/surface/mod.rs, \
             not a module of the folder (an import through a re-export: name the module that \
             defines it): use crate::surface::{AddressMode, height_map::HeightMap};"
        ]
    );
    // Unit-test code, comments, the folder's mod.rs and a module's own inline
    // modules are not judged.
    let quiet = check(
        "height_map.rs",
        "// super::vdm in a comment\n\
         mod inner { use super::super::height_map::x; use super::y; }\n\
         #[cfg(test)]\nmod tests { use super::*; use crate::surface::vdm::Table; }\n",
    );
    assert_eq!(quiet, Vec::<String>::new());
    assert!(check("mod.rs", "use crate::surface::vdm::X;\nuse super::Y;\n").is_empty());
    // A glob of the folder from a submodule is a mod.rs import.
    let glob = check("vdm/mod.rs", "use super::*;\n");
    assert_eq!(glob.len(), 1, "{glob:?}");
    let orders = folder_orders(
        "# x\n\n## Folder order\n\n| folder | order |\n|---|---|\n| `surface` | `sample` → `vdm` |\n",
    );
    assert_eq!(orders["surface"], ["sample", "vdm"]);
}
