//! The on-disk SPIR-V cache: one file per compiled stage, `KEY.spv` in the
//! cache's folder (the CLI's is [`super::default_cache_dir`],
//! `io::default_cache_dir()/shaders`), so a second process skips shaderc
//! (glslang's start-up alone is 0.19–0.26 s on lavapipe's machines).
//!
//! # The key
//! SHA-256 over a format version, the compiler's identity (build.rs's
//! `ASPERITY_SHADERC_ID`: which shaderc, glslang and SPIRV-Tools archives
//! the library links; the SPIR-V version shaderc reports), the compile
//! options ([`COMPILE_OPTIONS`]), the stage, the entry point, the stage's
//! path, its sorted defines, and the path and text of every file the stage
//! can include: the `#include` lines are followed here, textually and
//! transitively, as the compiler's include callback resolves them, without
//! starting glslang. A file included only under an inactive `#if` is still
//! in the key (a superset: an edit to it costs one needless compile, never
//! a stale module); an include that names a missing file is keyed as
//! missing. A stage whose `#include` line does not parse here is not
//! cached on disk (the compiler then reports the error as usual).
//!
//! # The file
//! `KEY.spv` is the first 64 bits of that digest in hex. Its contents:
//! 8 bytes of magic (`ASPSPV`, 0, format 1), the whole 32-byte key digest,
//! the SHA-256 of the payload, the payload's two lengths (u32 LE: the
//! dependency list's bytes, the SPIR-V's bytes), then the payload: the
//! dependency list (the files the compiler read, one per line, the stage
//! first) and the SPIR-V words (little-endian). A file is used only when
//! all of it checks out: the magic, the key digest (a 64-bit name collision
//! or a file copied under another name is refused), the lengths against the
//! file's size, the payload's digest, the SPIR-V's size (a multiple of 4, at
//! least its 5-word header) and its magic number. Anything else is
//! reported as a reason, the stage is compiled and the file overwritten.
//! Files are written atomically (`io::write_atomic`); two processes that
//! compile the same stage write the same bytes, the last rename wins.

use super::GlslSource;
use crate::io::{ContentHash, sha256};
use std::path::Path;

/// The version of the key and the file layout; bump it when either changes.
const FORMAT: u8 = 1;

/// The file's first 8 bytes.
const MAGIC: [u8; 8] = [b'A', b'S', b'P', b'S', b'P', b'V', 0, FORMAT];

/// Magic, key digest, payload digest, two u32 lengths.
pub const HEADER_BYTES: usize = 8 + 32 + 32 + 4 + 4;

/// SPIR-V's magic number, the module's first word.
pub const SPIRV_MAGIC: u32 = 0x0723_0203;

/// The largest cache file read (a stage's SPIR-V is tens of kilobytes).
pub const MAX_FILE_BYTES: u64 = 64 << 20;

/// What [`super::ShaderCompiler`] passes to shaderc besides the defines,
/// as part of every key: change it with the options in `options()`.
pub const COMPILE_OPTIONS: &str = "target-env vulkan1.3; source-language glsl; \
    generate-debug-info; entry main; include callback: <x> from the root, \"x\" \
    relative to the including file, depth 32";

/// Deepest `#include` nesting followed when keying (the compiler's limit).
const MAX_INCLUDE_DEPTH: usize = 32;

/// The key digest of `path` compiled as `stage` with `defines` (sorted)
/// from `source`, or `None` when an `#include` line of the stage or of a
/// file it includes does not parse (see the module docs).
pub fn key(
    source: &GlslSource,
    stage: &str,
    path: &str,
    defines: &[(&str, &str)],
) -> Option<[u8; 32]> {
    let mut h = ContentHash::new();
    let field = |h: &mut ContentHash, bytes: &[u8]| {
        h.write(&(bytes.len() as u64).to_le_bytes());
        h.write(bytes);
    };
    field(&mut h, &[FORMAT]);
    field(&mut h, env!("ASPERITY_SHADERC_ID").as_bytes());
    let (spv, revision) = shaderc::get_spirv_version();
    field(&mut h, format!("spirv {spv}.{revision}").as_bytes());
    field(&mut h, COMPILE_OPTIONS.as_bytes());
    field(&mut h, stage.as_bytes());
    field(&mut h, b"main");
    field(&mut h, path.as_bytes());
    field(&mut h, &(defines.len() as u64).to_le_bytes());
    for (n, v) in defines {
        field(&mut h, n.as_bytes());
        field(&mut h, v.as_bytes());
    }
    let mut seen: Vec<String> = Vec::new();
    let mut stack: Vec<(String, usize)> = vec![(path.to_string(), 0)];
    while let Some((file, depth)) = stack.pop() {
        if seen.contains(&file) {
            continue;
        }
        seen.push(file.clone());
        field(&mut h, file.as_bytes());
        let Ok(text) = source.read(&file) else {
            field(&mut h, b"(missing)");
            continue;
        };
        field(&mut h, text.as_bytes());
        if depth >= MAX_INCLUDE_DEPTH {
            continue;
        }
        let mut includes = Vec::new();
        for line in text.lines() {
            match include_of(&file, line) {
                Include::None => {}
                Include::File(rel) => includes.push(rel),
                Include::Unparsed => return None,
            }
        }
        // Depth first, in the order the lines name them.
        stack.extend(includes.into_iter().rev().map(|rel| (rel, depth + 1)));
    }
    Some(h.digest())
}

enum Include {
    None,
    File(String),
    Unparsed,
}

/// The file an `#include` line of `file` names, resolved as the compiler's
/// include callback does.
fn include_of(file: &str, line: &str) -> Include {
    let Some(rest) = line.trim_start().strip_prefix('#') else {
        return Include::None;
    };
    let Some(rest) = rest.trim_start().strip_prefix("include") else {
        return Include::None;
    };
    let rest = rest.trim();
    let (close, relative) = match rest.chars().next() {
        Some('<') => ('>', false),
        Some('"') => ('"', true),
        _ => return Include::Unparsed,
    };
    let Some(end) = rest[1..].find(close) else {
        return Include::Unparsed;
    };
    let name = &rest[1..1 + end];
    let trailing = rest[2 + end..].trim_start();
    if name.is_empty() || !(trailing.is_empty() || trailing.starts_with("//")) {
        return Include::Unparsed;
    }
    let rel = if relative {
        Path::new(file).parent().unwrap_or(Path::new("")).join(name)
    } else {
        Path::new(name).to_path_buf()
    };
    Include::File(super::normalise(&rel))
}

/// The file name of the entry for `digest`: `KEY.spv`.
pub fn file_name(digest: &[u8; 32]) -> String {
    format!("{:016x}.spv", crate::io::key_of(digest).0)
}

/// The bytes of the entry for `digest`: the header, the dependencies and
/// the SPIR-V (see the module docs).
pub fn encode(digest: &[u8; 32], dependencies: &[String], spirv: &[u32]) -> Vec<u8> {
    let deps = dependencies.join("\n");
    let mut payload = Vec::with_capacity(deps.len() + spirv.len() * 4);
    payload.extend_from_slice(deps.as_bytes());
    for w in spirv {
        payload.extend_from_slice(&w.to_le_bytes());
    }
    let mut out = Vec::with_capacity(HEADER_BYTES + payload.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(digest);
    out.extend_from_slice(&sha256(&payload));
    out.extend_from_slice(&(deps.len() as u32).to_le_bytes());
    out.extend_from_slice(&((spirv.len() * 4) as u32).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

/// A decoded entry: the files the compiler read (the stage first), and the
/// SPIR-V words.
pub type Entry = (Vec<String>, Vec<u32>);

/// The dependencies and SPIR-V words of an entry, or why it is refused.
pub fn decode(digest: &[u8; 32], bytes: &[u8]) -> Result<Entry, String> {
    if bytes.len() < HEADER_BYTES {
        return Err(format!(
            "{} bytes, shorter than the {HEADER_BYTES}-byte header",
            bytes.len()
        ));
    }
    if bytes[..8] != MAGIC {
        return Err("not an asperity SPIR-V cache file of this format (bad magic)".into());
    }
    if bytes[8..40] != digest[..] {
        return Err("written for another key (its key digest differs)".into());
    }
    let u32_at = |at: usize| {
        let mut b = [0u8; 4];
        b.copy_from_slice(&bytes[at..at + 4]);
        u32::from_le_bytes(b) as usize
    };
    let (deps_len, spirv_len) = (u32_at(72), u32_at(76));
    let payload = &bytes[HEADER_BYTES..];
    if deps_len.checked_add(spirv_len) != Some(payload.len()) {
        return Err(format!(
            "the header says {deps_len} + {spirv_len} payload bytes, the file has {} (truncated?)",
            payload.len()
        ));
    }
    if sha256(payload)[..] != bytes[40..72] {
        return Err("the payload's checksum does not match (corrupt)".into());
    }
    if spirv_len % 4 != 0 || spirv_len < 20 {
        return Err(format!(
            "{spirv_len} bytes of SPIR-V: not a whole module (a multiple of 4, at least 20)"
        ));
    }
    let deps = std::str::from_utf8(&payload[..deps_len])
        .map_err(|_| "its dependency list is not UTF-8".to_string())?;
    let spirv: Vec<u32> = payload[deps_len..]
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if spirv[0] != SPIRV_MAGIC {
        return Err(format!(
            "no SPIR-V magic number (first word {:#010x})",
            spirv[0]
        ));
    }
    Ok((deps.lines().map(str::to_string).collect(), spirv))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn digest(b: u8) -> [u8; 32] {
        [b; 32]
    }

    #[test]
    fn an_entry_round_trips_and_every_damage_is_named() {
        let spirv = [SPIRV_MAGIC, 0x0001_0600, 0, 10, 0, 7];
        let deps = vec!["t/a.frag".to_string(), "common/k.glsl".to_string()];
        let bytes = encode(&digest(1), &deps, &spirv);
        assert_eq!(decode(&digest(1), &bytes).unwrap(), (deps, spirv.to_vec()));
        let refused = |b: &[u8]| decode(&digest(1), b).unwrap_err();
        assert!(refused(&bytes[..40]).contains("shorter"));
        assert!(refused(&bytes[..bytes.len() - 4]).contains("truncated"));
        assert!(
            decode(&digest(2), &bytes)
                .unwrap_err()
                .contains("another key")
        );
        let mut bad = bytes.clone();
        bad[0] ^= 1;
        assert!(refused(&bad).contains("bad magic"));
        let mut flipped = bytes.clone();
        *flipped.last_mut().unwrap() ^= 0x10;
        assert!(refused(&flipped).contains("checksum"));
        // A well-formed entry around words that are not SPIR-V.
        let not_spirv = encode(&digest(1), &[], &[1, 2, 3, 4, 5]);
        assert!(refused(&not_spirv).contains("no SPIR-V magic"));
        let short = encode(&digest(1), &[], &[SPIRV_MAGIC]);
        assert!(refused(&short).contains("not a whole module"));
    }

    #[test]
    fn include_lines_resolve_as_the_compiler_resolves_them() {
        let file = |l| match include_of("pom/main.frag", l) {
            Include::File(f) => Some(f),
            Include::None => None,
            Include::Unparsed => Some("?".into()),
        };
        assert_eq!(
            file("#include <common/relief.glsl>").as_deref(),
            Some("common/relief.glsl")
        );
        assert_eq!(
            file("  #  include \"../common/x.glsl\" // why").as_deref(),
            Some("common/x.glsl")
        );
        assert_eq!(file("#include \"y.glsl\"").as_deref(), Some("pom/y.glsl"));
        assert_eq!(file("// #include <a.glsl>"), None);
        assert_eq!(file("#define X 1"), None);
        assert_eq!(file("#include SOME_MACRO").as_deref(), Some("?"));
        assert_eq!(file("#include <unclosed").as_deref(), Some("?"));
    }
}
