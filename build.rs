//! Two jobs: link shaderc's C++ libraries, and embed the GLSL sources.
//!
//! # Linking (the Debian 12 route)
//!
//! Debian 12's `libshaderc_combined.a` is not really combined: it lacks
//! glslang and SPIRV-Tools, and `libshaderc.so.1` is under-linked. With the
//! `shaderc` feature `prefer-static-linking` (and no `SHADERC_LIB_DIR`),
//! shaderc-sys asks pkg-config, which names `/usr/lib/<arch>-linux-gnu`, and
//! links `libshaderc_combined.a` from there (bundled into its rlib; the
//! `-lshaderc` pkg-config also emits is dropped by `--as-needed`, since every
//! symbol it offers is already defined). This script adds the archives the
//! combined one lacks through `rustc-link-lib`, so they reach every crate
//! that depends on asperity, not only asperity's own binaries and tests
//! (`rustc-link-arg` would).
//!
//! The order matters with GNU ld (rust-lld does not care): rustc puts a
//! crate's `-bundle` static libraries right after that crate's rlib, and
//! asperity's rlib comes before shaderc-sys's. So `shaderc_combined` is
//! linked here once more, whole, before the glslang archives: its undefined
//! references are then resolved by the archives that follow (the copy in
//! shaderc-sys's rlib is never pulled, every symbol being defined already).
//! glslang's archives refer to each other in two cycles
//! (MachineIndependent <-> GenericCodeGen, MachineIndependent <->
//! OGLCompiler): the two small ones go whole before MachineIndependent.
//! `scripts/setup.sh` installs `libshaderc-dev`, `glslang-dev` and
//! `spirv-tools`, which provide these archives.
//!
//! With the feature `shaderc-from-source` shaderc-sys builds a real combined
//! archive from source and nothing is added here.
//!
//! # The compiler's identity
//!
//! `ASPERITY_SHADERC_ID` (a `rustc-env` the library reads with `env!`) names
//! the shaderc build the library links: on the Debian route each archive
//! with its size and modification time (and each is a rerun trigger, so an
//! upgraded glslang rebuilds the library and changes the id); otherwise
//! which route. It is part of every key of the on-disk SPIR-V cache
//! (`src/shader/disk.rs`), so another compiler never reuses a module.
//!
//! # Embedding
//!
//! Every file under `glsl/` becomes one entry of a generated table,
//! `$OUT_DIR/glsl_table.rs`: (path relative to `glsl/`, `include_str!` of the
//! absolute path), sorted by path. `src/shader/mod.rs` reads it.
//!
//! # The commit
//!
//! `ASPERITY_BUILD_COMMIT` (a `rustc-env`, `asperity::bench::BUILD_COMMIT`)
//! is the commit the library is built from, so a sweep's `meta.json` names
//! it wherever the binary runs: `git rev-parse HEAD` in the package's
//! folder, with `-dirty` where the files the build reads ([`BUILD_INPUTS`])
//! differ from it; the variable itself where the environment sets it (a
//! build from an exported tree); else `unknown`. The script reruns when
//! HEAD, the branch it names or those files change.

use std::path::{Path, PathBuf};

/// (link modifiers, archive), in link order (see the module docs).
const DEBIAN_ARCHIVES: [(&str, &str); 8] = [
    ("+whole-archive,-bundle", "shaderc_combined"),
    ("-bundle", "SPIRV"),
    ("+whole-archive,-bundle", "GenericCodeGen"),
    ("+whole-archive,-bundle", "OGLCompiler"),
    ("-bundle", "MachineIndependent"),
    ("-bundle", "OSDependent"),
    ("-bundle", "SPIRV-Tools-opt"),
    ("-bundle", "SPIRV-Tools"),
];

/// What the build reads from the checkout: a change to these makes a
/// build `-dirty` (tests/bench.rs checks the same list).
const BUILD_INPUTS: [&str; 5] = ["src", "glsl", "build.rs", "Cargo.toml", "Cargo.lock"];

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    link_shaderc();
    embed_glsl();
    record_commit();
}

/// Sets `ASPERITY_BUILD_COMMIT` (see the module docs).
fn record_commit() {
    println!("cargo:rerun-if-env-changed=ASPERITY_BUILD_COMMIT");
    if let Ok(given) = std::env::var("ASPERITY_BUILD_COMMIT") {
        println!("cargo:rustc-env=ASPERITY_BUILD_COMMIT={given}");
        return;
    }
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(&manifest)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    // HEAD, the branch it is on and the packed refs, wherever this
    // checkout's git folder is (a worktree's is not `.git/`). Only those
    // that exist: cargo reruns a script whose trigger is missing on every
    // build (a loose ref that gets packed is then missing once, and the
    // rerun names packed-refs).
    let mut names = vec!["HEAD".to_string(), "packed-refs".to_string()];
    names.extend(git(&["symbolic-ref", "-q", "HEAD"]));
    for name in &names {
        if let Some(p) = git(&["rev-parse", "--git-path", name]) {
            let path = manifest.join(p);
            if path.exists() {
                println!("cargo:rerun-if-changed={}", path.display());
            }
        }
    }
    for input in BUILD_INPUTS {
        println!("cargo:rerun-if-changed={}", manifest.join(input).display());
    }
    let commit = match git(&["rev-parse", "HEAD"]) {
        Some(head) if !head.is_empty() => {
            let mut status = vec!["status", "--porcelain", "--untracked-files=no", "--"];
            status.extend(BUILD_INPUTS);
            let dirty = git(&status).is_some_and(|s| !s.is_empty());
            if dirty { format!("{head}-dirty") } else { head }
        }
        _ => "unknown".into(),
    };
    println!("cargo:rustc-env=ASPERITY_BUILD_COMMIT={commit}");
}

fn link_shaderc() {
    println!("cargo:rerun-if-env-changed=ASPERITY_GLSLANG_LIB_DIR");
    if std::env::var_os("CARGO_FEATURE_SHADERC_FROM_SOURCE").is_some() {
        println!("cargo:rustc-env=ASPERITY_SHADERC_ID=shaderc-sys 0.10 built from source");
        return;
    }
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("linux") {
        // The Debian route is Linux only; elsewhere shaderc-sys finds a
        // shaderc of its own (a Vulkan SDK, or the source build).
        let id = std::env::var("SHADERC_LIB_DIR").unwrap_or_else(|_| "system".into());
        println!("cargo:rerun-if-env-changed=SHADERC_LIB_DIR");
        println!("cargo:rustc-env=ASPERITY_SHADERC_ID=shaderc-sys 0.10 from {id}");
        return;
    }
    let arch = std::env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_else(|_| "x86_64".into());
    let dir = std::env::var("ASPERITY_GLSLANG_LIB_DIR")
        .unwrap_or_else(|_| format!("/usr/lib/{arch}-linux-gnu"));
    let missing: Vec<String> = DEBIAN_ARCHIVES
        .iter()
        .map(|(_, lib)| format!("{dir}/lib{lib}.a"))
        .filter(|p| !Path::new(p).is_file())
        .collect();
    if !missing.is_empty() {
        panic!(
            "asperity links Debian 12's static shaderc, glslang and SPIRV-Tools archives, and \
             these are missing: {}. Install them (apt-get install libshaderc-dev glslang-dev \
             spirv-tools; scripts/setup.sh does), point ASPERITY_GLSLANG_LIB_DIR at a folder \
             that has them, or build shaderc from source with the cargo feature \
             `shaderc-from-source` (cmake, git, python3 and a C++ compiler; about 8.5 minutes \
             on 2 cores per clean target directory).",
            missing.join(", ")
        );
    }
    let mut id = format!("debian archives in {dir}:");
    for (_, lib) in DEBIAN_ARCHIVES {
        let path = format!("{dir}/lib{lib}.a");
        println!("cargo:rerun-if-changed={path}");
        let meta = std::fs::metadata(&path).unwrap_or_else(|e| panic!("cannot stat {path}: {e}"));
        let mtime = meta
            .modified()
            .ok()
            .and_then(|m| m.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0, |d| d.as_secs());
        id.push_str(&format!(" lib{lib}.a {} bytes mtime {mtime};", meta.len()));
    }
    println!("cargo:rustc-env=ASPERITY_SHADERC_ID={id}");
    println!("cargo:rustc-link-search=native={dir}");
    for (modifiers, lib) in DEBIAN_ARCHIVES {
        println!("cargo:rustc-link-lib=static:{modifiers}={lib}");
    }
    println!("cargo:rustc-link-lib=dylib=stdc++");
}

fn embed_glsl() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let root = manifest.join("glsl");
    let mut files = Vec::new();
    walk(&root, &mut files);
    // (relative path joined with '/', absolute path), sorted by the former
    // as a string: the order the lookup's binary search assumes.
    let mut entries: Vec<(String, String)> = files
        .iter()
        .map(|path| {
            let rel = path
                .strip_prefix(&root)
                .expect("walked under the root")
                .components()
                .map(|c| c.as_os_str().to_str().expect("GLSL paths are UTF-8"))
                .collect::<Vec<_>>()
                .join("/");
            let abs = path.to_str().expect("GLSL paths are UTF-8").to_string();
            (rel, abs)
        })
        .collect();
    entries.sort();
    let mut table = String::from(
        "// Generated by build.rs: every file under glsl/, (relative path, contents).\n\
         pub(crate) static EMBEDDED_GLSL: &[(&str, &str)] = &[\n",
    );
    for (rel, abs) in &entries {
        table.push_str(&format!("    ({rel:?}, include_str!({abs:?})),\n"));
    }
    table.push_str("];\n");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it")).join("glsl_table.rs");
    // Rewritten only when it changes, so an unchanged table rebuilds nothing.
    if std::fs::read_to_string(&out).ok().as_deref() != Some(table.as_str()) {
        std::fs::write(&out, table).expect("OUT_DIR is writable");
    }
}

/// Every file under `dir`; every folder and file is a rerun trigger (a new
/// file changes its folder).
fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    println!("cargo:rerun-if-changed={}", dir.display());
    let entries =
        std::fs::read_dir(dir).unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()));
    for entry in entries {
        let path = entry.expect("readable folder entry").path();
        if path.is_dir() {
            walk(&path, out);
        } else {
            println!("cargo:rerun-if-changed={}", path.display());
            out.push(path);
        }
    }
}
