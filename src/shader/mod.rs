//! The shaderc front end: GLSL from `glsl/` to SPIR-V for Vulkan 1.3.
//!
//! - The sources are embedded at build time ([`GlslSource::Embedded`]:
//!   build.rs generates a table of every file under `glsl/`), so a binary
//!   runs from any folder after the source tree moves. `ASPERITY_GLSL_DIR`
//!   ([`GlslSource::from_env`]) reads them from a folder instead, for shader
//!   development without a rebuild.
//! - `#include "x.glsl"` resolves relative to the including file, and
//!   `#include <common/x.glsl>` relative to the `glsl/` root; every file read
//!   is recorded as a dependency of the stage.
//! - Defines are per variant. Options that merely switch code on or off are
//!   specialization constants (see `gpu::SpecConstant`), not new compiles.
//! - Compiled SPIR-V is cached per compiler (one per process is typical),
//!   keyed by stage path, defines and the contents of every dependency, so an
//!   edited include is rebuilt and an unchanged one is not; and, when asked
//!   ([`ShaderCompiler::with_disk_cache`]), on disk across processes
//!   ([`disk`]: keyed by the compiler, its options, the stage, its defines
//!   and the text of every file it can include; each file checked before
//!   use, a damaged one recompiled and replaced).
//! - A compile error names the file and line (shaderc's `file:line: error`),
//!   and the caller's label (a technique name) when it gives one.

use std::borrow::Cow;
use std::cell::RefCell;
use std::collections::HashMap;
use std::hash::{DefaultHasher, Hash, Hasher};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::gpu::ShaderStage;

pub mod disk;
pub mod hook;

pub use hook::HookSource;

/// The CLI's folder of compiled shaders and pipeline caches:
/// [`crate::io::default_cache_dir`]`/shaders`.
pub fn default_cache_dir() -> PathBuf {
    crate::io::default_cache_dir().join("shaders")
}

/// Why a stage could not be read or compiled; every variant but `Init`
/// carries the caller's label (usually the technique name).
#[derive(Debug, thiserror::Error)]
pub enum ShaderError {
    /// shaderc's compiler or options could not be created.
    #[error("shaderc could not start: {0}")]
    Init(String),
    /// A stage or include file could not be read.
    #[error("{label}: cannot read shader {path}: {source}")]
    Read {
        /// The caller's label.
        label: String,
        /// The file as [`GlslSource::display_path`] names it (under the folder,
        /// or `glsl (embedded)/...`).
        path: PathBuf,
        /// The read error (`NotFound` for a missing embedded file).
        source: std::io::Error,
    },
    /// The stage path's extension is not one of `.vert .tesc .tese .frag .comp`.
    #[error("{label}: {path}: unknown stage extension (allowed: .vert .tesc .tese .frag .comp)")]
    Stage {
        /// The caller's label.
        label: String,
        /// The stage path, relative to the GLSL root.
        path: String,
    },
    /// A define's name is not a C identifier, or its value contains NUL.
    #[error("{label}: bad define '{name}': names are identifiers, values have no NUL")]
    Define {
        /// The caller's label.
        label: String,
        /// The offending define's name.
        name: String,
    },
    /// shaderc rejected the source (or an include could not be resolved).
    #[error("{label}: GLSL compile failed:\n{message}")]
    Compile {
        /// The caller's label.
        label: String,
        /// shaderc's diagnostics, `file:line: error: ...` lines.
        message: String,
    },
}

/// One compiled stage.
#[derive(Clone, Debug)]
pub struct CompiledShader {
    /// The pipeline stage, from the file extension.
    pub stage: ShaderStage,
    /// The SPIR-V words, for `vkCreateShaderModule`.
    pub spirv: Arc<[u32]>,
    /// Every file read, the stage itself first (paths relative to the root).
    pub dependencies: Vec<String>,
    /// Wall time of the real compile (reading the sources included), as recorded when it was
    /// compiled; a memory-cache hit returns the original figure, a disk-cache hit the time it took
    /// to read and check the file.
    pub compile_time: Duration,
    /// Where this request's SPIR-V came from.
    pub origin: ShaderOrigin,
}

/// Where a [`ShaderCompiler::compile`] answer came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ShaderOrigin {
    /// shaderc compiled it (no disk cache, or no entry for its key).
    Compiled,
    /// shaderc compiled it because the disk cache's entry was refused (the
    /// reason); the entry was overwritten.
    Recompiled(String),
    /// This compiler's memory cache (an earlier request in this process).
    Memory,
    /// The disk cache's entry, checked.
    Disk,
}

struct CacheEntry {
    shader: CompiledShader,
    /// Hash of each dependency's contents when compiled.
    fingerprint: u64,
}

/// Counts of real compiles and cache hits, for `--explain` and tests.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CompileStats {
    /// Stages compiled by shaderc since the compiler was made.
    pub compiles: u32,
    /// Requests answered from the cache (every dependency unchanged).
    pub cache_hits: u32,
    /// Stage paths compiled, in order, with their defines.
    pub compiled: Vec<String>,
    /// Requests answered from the disk cache.
    pub disk_hits: u32,
    /// Disk-cache entries refused (then recompiled and overwritten): the
    /// stage with its defines, and why.
    pub disk_refused: Vec<String>,
    /// Entries written to the disk cache.
    pub disk_writes: u32,
}

include!(concat!(env!("OUT_DIR"), "/glsl_table.rs"));

/// Every file under `glsl/` as embedded at build time: (path relative to
/// `glsl/`, contents), sorted by path.
pub fn embedded_sources() -> &'static [(&'static str, &'static str)] {
    EMBEDDED_GLSL
}

/// One embedded file by its path relative to `glsl/`.
pub fn embedded_source(rel: &str) -> Option<&'static str> {
    EMBEDDED_GLSL
        .binary_search_by(|(p, _)| (*p).cmp(rel))
        .ok()
        .map(|i| EMBEDDED_GLSL[i].1)
}

/// The variable that makes [`GlslSource::from_env`] read a folder.
pub const GLSL_DIR_VAR: &str = "ASPERITY_GLSL_DIR";

/// The largest GLSL file read from a [`GlslSource::Dir`]: 4 MiB, a hundred
/// times the largest in the tree (a FIFO, a device or a huge file is
/// refused before a byte is read, through [`crate::io::read_input_text`]).
pub const MAX_GLSL_BYTES: u64 = 4 << 20;

/// Where a [`ShaderCompiler`] reads GLSL from; `#include` resolves within
/// the same source.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum GlslSource {
    /// The `glsl/` tree embedded in the library at build time.
    Embedded,
    /// A folder laid out like `glsl/`, read at every compile.
    Dir(PathBuf),
}

impl GlslSource {
    /// `ASPERITY_GLSL_DIR` if set (and not empty), else the embedded tree.
    pub fn from_env() -> GlslSource {
        match std::env::var_os(GLSL_DIR_VAR) {
            Some(dir) if !dir.is_empty() => GlslSource::Dir(PathBuf::from(dir)),
            _ => GlslSource::Embedded,
        }
    }

    /// The path errors name for `rel`.
    pub fn display_path(&self, rel: &str) -> PathBuf {
        match self {
            GlslSource::Embedded => Path::new("glsl (embedded)").join(rel),
            GlslSource::Dir(dir) => dir.join(rel),
        }
    }

    /// The text of `rel` (relative to the root).
    pub fn read(&self, rel: &str) -> std::io::Result<Cow<'static, str>> {
        match self {
            GlslSource::Embedded => embedded_source(rel).map(Cow::Borrowed).ok_or_else(|| {
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "no such file in the embedded glsl/ tree",
                )
            }),
            GlslSource::Dir(dir) => crate::io::read_input_text(&dir.join(rel), MAX_GLSL_BYTES)
                .map(Cow::Owned)
                .map_err(|e| e.fault.into_io()),
        }
    }

    /// Every `.glsl`/stage file, relative, sorted.
    pub fn list(&self) -> Vec<String> {
        let mut out = Vec::new();
        match self {
            GlslSource::Embedded => out.extend(
                EMBEDDED_GLSL
                    .iter()
                    .map(|(p, _)| p.to_string())
                    .filter(|p| p.ends_with(".glsl") || stage_of(p).is_some()),
            ),
            GlslSource::Dir(dir) => walk(dir, dir, &mut out),
        }
        out.sort();
        out
    }
}

impl std::fmt::Display for GlslSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GlslSource::Embedded => write!(f, "embedded glsl/ ({} files)", EMBEDDED_GLSL.len()),
            GlslSource::Dir(dir) => write!(f, "{} ({GLSL_DIR_VAR})", dir.display()),
        }
    }
}

/// GLSL-to-SPIR-V compiler with a per-instance cache keyed by stage path, defines and every
/// dependency's contents.
pub struct ShaderCompiler {
    source: GlslSource,
    compiler: shaderc::Compiler,
    cache: Mutex<HashMap<u64, CacheEntry>>,
    stats: Mutex<CompileStats>,
    /// The on-disk SPIR-V cache's folder ([`disk`]); `None`: memory only.
    disk: Option<PathBuf>,
    /// Host shading hooks by [`HookSource::define_value`] ([`hook`]).
    hooks: Mutex<HashMap<String, Arc<HookSource>>>,
}

/// Held while a disk-cache entry is written: two threads of one process
/// share `write_atomic`'s temporary name (`.NAME.tmpPID`).
static DISK_WRITE: Mutex<()> = Mutex::new(());

fn stage_of(path: &str) -> Option<(ShaderStage, shaderc::ShaderKind)> {
    let ext = Path::new(path).extension()?.to_str()?;
    Some(match ext {
        "vert" => (ShaderStage::Vertex, shaderc::ShaderKind::Vertex),
        "tesc" => (ShaderStage::TessControl, shaderc::ShaderKind::TessControl),
        "tese" => (
            ShaderStage::TessEvaluation,
            shaderc::ShaderKind::TessEvaluation,
        ),
        "frag" => (ShaderStage::Fragment, shaderc::ShaderKind::Fragment),
        "comp" => (ShaderStage::Compute, shaderc::ShaderKind::Compute),
        _ => return None,
    })
}

fn valid_define(name: &str, value: &str) -> bool {
    let mut chars = name.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !value.contains('\0')
}

fn hash_of(parts: &[&[u8]]) -> u64 {
    let mut h = DefaultHasher::new();
    for p in parts {
        p.hash(&mut h);
    }
    h.finish()
}

impl ShaderCompiler {
    /// A compiler reading the folder `root` (laid out like `glsl/`).
    pub fn new(root: impl Into<PathBuf>) -> Result<ShaderCompiler, ShaderError> {
        ShaderCompiler::with_source(GlslSource::Dir(root.into()))
    }

    /// A compiler reading the sources embedded at build time.
    pub fn embedded() -> Result<ShaderCompiler, ShaderError> {
        ShaderCompiler::with_source(GlslSource::Embedded)
    }

    /// A compiler reading [`GlslSource::from_env`]: `ASPERITY_GLSL_DIR` if
    /// set, else the embedded sources. What the CLI uses.
    pub fn from_env() -> Result<ShaderCompiler, ShaderError> {
        ShaderCompiler::with_source(GlslSource::from_env())
    }

    /// A compiler reading `source`; errors with [`ShaderError::Init`] when shaderc cannot start.
    pub fn with_source(source: GlslSource) -> Result<ShaderCompiler, ShaderError> {
        let compiler = shaderc::Compiler::new().map_err(|e| ShaderError::Init(e.to_string()))?;
        Ok(ShaderCompiler {
            source,
            compiler,
            cache: Mutex::new(HashMap::new()),
            stats: Mutex::new(CompileStats::default()),
            disk: None,
            hooks: Mutex::new(HashMap::new()),
        })
    }

    /// Caches compiled SPIR-V in the folder `dir` on disk too (created on
    /// the first write), across processes; `None` (the default) keeps it
    /// in this compiler's memory only and writes nothing.
    pub fn with_disk_cache(mut self, dir: Option<PathBuf>) -> ShaderCompiler {
        self.set_disk_cache(dir);
        self
    }

    /// [`ShaderCompiler::with_disk_cache`] on a compiler in place.
    pub fn set_disk_cache(&mut self, dir: Option<PathBuf>) {
        self.disk = dir;
    }

    /// The disk cache's folder, if any.
    pub fn disk_cache(&self) -> Option<&Path> {
        self.disk.as_deref()
    }

    /// The disk-cache file that holds (or would hold) `path` compiled with
    /// `defines`: `None` without a disk cache, for a path that is not a
    /// stage, or when the stage cannot be keyed ([`disk`]).
    pub fn disk_entry(&self, path: &str, defines: &[(&str, &str)]) -> Option<PathBuf> {
        let dir = self.disk.as_ref()?;
        let (stage, _) = stage_of(path)?;
        let mut sorted = defines.to_vec();
        sorted.sort();
        let digest = disk::key(&self.source, &format!("{stage:?}"), path, &sorted)?;
        Some(dir.join(disk::file_name(&digest)))
    }

    /// Where this compiler reads GLSL from.
    pub fn source(&self) -> &GlslSource {
        &self.source
    }

    /// A snapshot of the compile and cache-hit counts so far.
    pub fn stats(&self) -> CompileStats {
        self.stats.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// The text of `rel` from this compiler's source; `label` prefixes the
    /// error.
    pub fn read(&self, label: &str, rel: &str) -> Result<String, ShaderError> {
        self.source
            .read(rel)
            .map(Cow::into_owned)
            .map_err(|source| ShaderError::Read {
                label: label.to_string(),
                path: self.source.display_path(rel),
                source,
            })
    }

    /// Registers a host shading hook ([`hook`]); returns the value of
    /// [`hook::HOOK_DEFINE`] that compiles a stage with it.
    pub fn register_hook(&self, hook: HookSource) -> String {
        let value = hook.define_value();
        if let Ok(mut hooks) = self.hooks.lock() {
            hooks.insert(value.clone(), Arc::new(hook));
        }
        value
    }

    /// The registered hook a [`hook::HOOK_DEFINE`] value selects.
    pub fn hook(&self, define_value: &str) -> Option<Arc<HookSource>> {
        self.hooks.lock().ok()?.get(define_value).cloned()
    }

    /// Contents hash of the dependencies a cached entry recorded.
    fn fingerprint(&self, deps: &[String]) -> Option<u64> {
        let mut h = DefaultHasher::new();
        for d in deps {
            // A hook's text is keyed by its define's value (its hash).
            if d == hook::HOOK_INCLUDE {
                continue;
            }
            self.source.read(d).ok()?.as_bytes().hash(&mut h);
        }
        Some(h.finish())
    }

    /// Compiles `path` (relative to the root, e.g. `pixel-lit/main.frag`)
    /// with `defines`. `label` prefixes errors (a technique name).
    pub fn compile(
        &self,
        label: &str,
        path: &str,
        defines: &[(&str, &str)],
    ) -> Result<CompiledShader, ShaderError> {
        let (stage, kind) = stage_of(path).ok_or_else(|| ShaderError::Stage {
            label: label.to_string(),
            path: path.to_string(),
        })?;
        for (n, v) in defines {
            if !valid_define(n, v) {
                return Err(ShaderError::Define {
                    label: label.to_string(),
                    name: n.to_string(),
                });
            }
        }
        let mut sorted: Vec<(&str, &str)> = defines.to_vec();
        sorted.sort();
        let key_text = format!("{path}|{sorted:?}");
        let key = hash_of(&[key_text.as_bytes()]);
        if let Ok(cache) = self.cache.lock()
            && let Some(entry) = cache.get(&key)
            && self.fingerprint(&entry.shader.dependencies) == Some(entry.fingerprint)
        {
            if let Ok(mut s) = self.stats.lock() {
                s.cache_hits += 1;
            }
            return Ok(entry.shader.clone());
        }

        let start = Instant::now();
        let named = if sorted.is_empty() {
            path.to_string()
        } else {
            format!("{path} {sorted:?}")
        };
        let disk = self.disk.as_ref().and_then(|dir| {
            let digest = disk::key(&self.source, &format!("{stage:?}"), path, &sorted);
            if digest.is_none() {
                log::debug!("shader cache: {named} has an #include this cache cannot follow; not cached on disk");
            }
            Some((dir.join(disk::file_name(&digest?)), digest?))
        });
        let mut origin = ShaderOrigin::Compiled;
        if let Some((file, digest)) = &disk {
            match load_entry(file, digest) {
                Ok(None) => {}
                Ok(Some((dependencies, spirv))) => {
                    let shader = CompiledShader {
                        stage,
                        spirv: Arc::from(spirv),
                        dependencies,
                        compile_time: start.elapsed(),
                        origin: ShaderOrigin::Disk,
                    };
                    if let Ok(mut s) = self.stats.lock() {
                        s.disk_hits += 1;
                    }
                    self.remember(key, &shader);
                    return Ok(shader);
                }
                Err(reason) => {
                    log::warn!(
                        "shader cache: {}: {reason}; compiling {named} again and replacing it",
                        file.display()
                    );
                    if let Ok(mut s) = self.stats.lock() {
                        s.disk_refused.push(format!("{named}: {reason}"));
                    }
                    origin = ShaderOrigin::Recompiled(reason);
                }
            }
        }
        let source = self.read(label, path)?;
        let (spirv, dependencies) = self.compile_text(label, path, &source, kind, &sorted)?;
        let shader = CompiledShader {
            stage,
            spirv,
            dependencies,
            compile_time: start.elapsed(),
            origin,
        };
        if let Ok(mut s) = self.stats.lock() {
            s.compiles += 1;
            s.compiled.push(named);
        }
        if let Some((file, digest)) = &disk {
            let bytes = disk::encode(digest, &shader.dependencies, &shader.spirv);
            let written = {
                let _guard = DISK_WRITE.lock();
                crate::io::write_atomic(file, &bytes)
            };
            match written {
                Ok(()) => {
                    if let Ok(mut s) = self.stats.lock() {
                        s.disk_writes += 1;
                    }
                }
                Err(e) => log::warn!("shader cache: {e}; the compiled stage is used uncached"),
            }
        }
        self.remember(key, &shader);
        Ok(shader)
    }

    /// Puts `shader` into the memory cache under `key`.
    fn remember(&self, key: u64, shader: &CompiledShader) {
        if let Some(fingerprint) = self.fingerprint(&shader.dependencies)
            && let Ok(mut cache) = self.cache.lock()
        {
            cache.insert(
                key,
                CacheEntry {
                    shader: CompiledShader {
                        origin: ShaderOrigin::Memory,
                        ..shader.clone()
                    },
                    fingerprint,
                },
            );
        }
    }

    /// Compiles GLSL `source` that lives outside the shader root (a host
    /// engine's own shaders), as the stage `name`'s extension says (`.vert`,
    /// `.tesc`, `.tese`, `.frag`, `.comp`); `#include <...>` still resolves
    /// under the root. Not cached.
    pub fn compile_source(&self, name: &str, source: &str) -> Result<CompiledShader, ShaderError> {
        let (stage, kind) = stage_of(name).ok_or_else(|| ShaderError::Stage {
            label: name.to_string(),
            path: name.to_string(),
        })?;
        let start = Instant::now();
        let (spirv, dependencies) = self.compile_text(name, name, source, kind, &[])?;
        Ok(CompiledShader {
            stage,
            spirv,
            dependencies,
            compile_time: start.elapsed(),
            origin: ShaderOrigin::Compiled,
        })
    }

    /// Compiles an include file on its own (inside an empty shader), so every
    /// `.glsl` under the root is checked even before a stage uses it. The
    /// stage is a fragment shader unless the file's first line says
    /// `// stage: vert` (or tesc, tese, comp).
    pub fn check_include(&self, path: &str) -> Result<(), ShaderError> {
        let text = self.read(path, path)?;
        let ext = text
            .lines()
            .next()
            .and_then(|l| l.trim().strip_prefix("// stage:"))
            .map(str::trim)
            .unwrap_or("frag");
        let wrapper = format!("include-check.{ext}");
        let (_, kind) = stage_of(&wrapper).ok_or_else(|| ShaderError::Stage {
            label: path.to_string(),
            path: wrapper.clone(),
        })?;
        let source = format!("#version 450\n#include <{path}>\nvoid main() {{}}\n");
        self.compile_text(path, &wrapper, &source, kind, &[])
            .map(|_| ())
    }

    /// `path` with `defines` after the preprocessor (includes resolved,
    /// macros expanded, inactive `#if` branches dropped): the text shaderc
    /// compiles. For tests that check the source a variant really contains.
    pub fn preprocess(
        &self,
        label: &str,
        path: &str,
        defines: &[(&str, &str)],
    ) -> Result<String, ShaderError> {
        stage_of(path).ok_or_else(|| ShaderError::Stage {
            label: label.to_string(),
            path: path.to_string(),
        })?;
        let source = self.read(label, path)?;
        let deps = RefCell::new(vec![path.to_string()]);
        let options = self.options(defines, &deps)?;
        let result = self
            .compiler
            .preprocess(&source, path, "main", Some(&options));
        drop(options);
        let artifact = result.map_err(|e| ShaderError::Compile {
            label: label.to_string(),
            message: e.to_string(),
        })?;
        Ok(artifact.as_text())
    }

    /// Vulkan 1.3 GLSL options with `defines` and the `#include` resolver,
    /// which records every file it reads in `deps`.
    fn options<'a>(
        &self,
        defines: &[(&str, &str)],
        deps: &'a RefCell<Vec<String>>,
    ) -> Result<shaderc::CompileOptions<'a>, ShaderError> {
        let root = self.source.clone();
        let hook_value = defines
            .iter()
            .find(|(n, _)| *n == hook::HOOK_DEFINE)
            .map(|(_, v)| v.to_string());
        let hook = hook_value.as_deref().and_then(|v| self.hook(v));
        let mut options =
            shaderc::CompileOptions::new().map_err(|e| ShaderError::Init(e.to_string()))?;
        options.set_target_env(
            shaderc::TargetEnv::Vulkan,
            shaderc::EnvVersion::Vulkan1_3 as u32,
        );
        options.set_source_language(shaderc::SourceLanguage::GLSL);
        options.set_generate_debug_info();
        for (n, v) in defines {
            options.add_macro_definition(n, Some(v));
        }
        options.set_include_callback(move |requested, ty, requesting, depth| {
            if depth > 32 {
                return Err(format!("#include nested deeper than 32 at {requested}"));
            }
            let rel = match ty {
                shaderc::IncludeType::Standard => PathBuf::from(requested),
                shaderc::IncludeType::Relative => Path::new(requesting)
                    .parent()
                    .unwrap_or(Path::new(""))
                    .join(requested),
            };
            let mut rel_str = normalise(&rel);
            if rel_str == hook::HOOK_INCLUDE {
                match (&hook, &hook_value) {
                    (Some(h), _) => {
                        deps.borrow_mut().push(rel_str);
                        return Ok(shaderc::ResolvedInclude {
                            resolved_name: h.file.clone(),
                            content: h.text.clone(),
                        });
                    }
                    (None, Some(v)) => {
                        return Err(format!(
                            "no host shading hook is registered for {}={v}",
                            hook::HOOK_DEFINE
                        ));
                    }
                    (None, None) => rel_str = hook::DEFAULT_HOOK.to_string(),
                }
            }
            let content = root
                .read(&rel_str)
                .map_err(|e| format!("cannot include {rel_str} (from {requesting}): {e}"))?
                .into_owned();
            deps.borrow_mut().push(rel_str.clone());
            Ok(shaderc::ResolvedInclude {
                resolved_name: rel_str,
                content,
            })
        });
        Ok(options)
    }

    fn compile_text(
        &self,
        label: &str,
        path: &str,
        source: &str,
        kind: shaderc::ShaderKind,
        defines: &[(&str, &str)],
    ) -> Result<(Arc<[u32]>, Vec<String>), ShaderError> {
        let deps = RefCell::new(vec![path.to_string()]);
        let options = self.options(defines, &deps)?;
        let result = self
            .compiler
            .compile_into_spirv(source, kind, path, "main", Some(&options));
        drop(options);
        let artifact = result.map_err(|e| ShaderError::Compile {
            label: label.to_string(),
            message: e.to_string(),
        })?;
        let mut dependencies = deps.into_inner();
        dependencies.dedup();
        Ok((Arc::from(artifact.as_binary()), dependencies))
    }

    /// Every `.glsl`/stage file under the root, relative, sorted.
    pub fn list_sources(&self) -> Vec<String> {
        self.source.list()
    }
}

/// The disk-cache entry at `file` for `digest`: `Ok(None)` when there is
/// none, `Err(reason)` when one is there but refused.
fn load_entry(file: &Path, digest: &[u8; 32]) -> Result<Option<disk::Entry>, String> {
    match crate::io::read_input(file, disk::MAX_FILE_BYTES) {
        Ok(bytes) => disk::decode(digest, &bytes).map(Some),
        Err(e) if matches!(e.fault, crate::io::InputFault::NotFound) => Ok(None),
        Err(e) => Err(e.fault.to_string()),
    }
}

/// Joins path components with '/', folding `.` and `..`.
fn normalise(p: &Path) -> String {
    let mut parts: Vec<String> = Vec::new();
    for c in p.components() {
        match c {
            std::path::Component::ParentDir => {
                parts.pop();
            }
            std::path::Component::Normal(s) => parts.push(s.to_string_lossy().into_owned()),
            _ => {}
        }
    }
    parts.join("/")
}

fn walk(root: &Path, dir: &Path, out: &mut Vec<String>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            walk(root, &p, out);
        } else if let Ok(rel) = p.strip_prefix(root) {
            let rel = normalise(rel);
            if rel.ends_with(".glsl") || stage_of(&rel).is_some() {
                out.push(rel);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("asperity-shader-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("common")).unwrap();
        std::fs::create_dir_all(dir.join("t")).unwrap();
        dir
    }

    #[cfg(unix)]
    #[test]
    fn a_glsl_folder_is_read_through_the_checked_input_layer() {
        let dir = scratch("checked");
        std::fs::write(dir.join("t/a.glsl"), "float a;\n").unwrap();
        let pipe = dir.join("t/pipe.glsl");
        crate::io::tests::make_fifo(&pipe);
        let source = GlslSource::Dir(dir.clone());
        assert_eq!(source.read("t/a.glsl").unwrap(), "float a;\n");
        // A FIFO is refused before it is opened (which would block).
        let e = source.read("t/pipe.glsl").unwrap_err();
        assert_eq!(e.to_string(), "is a FIFO, not a regular file");
        let e = source.read("t/absent.glsl").unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn include_is_recorded_and_edit_invalidates_cache() {
        let dir = scratch("inc");
        std::fs::write(dir.join("common/k.glsl"), "const float K = 1.0;\n").unwrap();
        std::fs::write(
            dir.join("t/a.frag"),
            "#version 450\n#include <common/k.glsl>\nlayout(location=0) out vec4 c;\nvoid main(){ c = vec4(K * float(V)); }\n",
        )
        .unwrap();
        let sc = ShaderCompiler::new(&dir).unwrap();
        let a = sc.compile("t", "t/a.frag", &[("V", "2")]).unwrap();
        assert_eq!(a.dependencies, vec!["t/a.frag", "common/k.glsl"]);
        sc.compile("t", "t/a.frag", &[("V", "2")]).unwrap();
        assert_eq!(sc.stats().compiles, 1);
        assert_eq!(sc.stats().cache_hits, 1);
        sc.compile("t", "t/a.frag", &[("V", "3")]).unwrap();
        assert_eq!(sc.stats().compiles, 2, "a new define is a new variant");
        std::fs::write(dir.join("common/k.glsl"), "const float K = 2.0;\n").unwrap();
        sc.compile("t", "t/a.frag", &[("V", "2")]).unwrap();
        assert_eq!(sc.stats().compiles, 3, "an edited include recompiles");
    }

    #[test]
    fn a_second_compiler_reads_the_disk_cache_and_an_edited_include_misses_it() {
        let dir = scratch("disk");
        let cache = dir.join("cache");
        std::fs::write(dir.join("common/k.glsl"), "const float K = 1.0;\n").unwrap();
        std::fs::write(
            dir.join("t/a.frag"),
            "#version 450\n#include <common/k.glsl>\nlayout(location=0) out vec4 c;\nvoid main(){ c = vec4(K * float(V)); }\n",
        )
        .unwrap();
        let first = ShaderCompiler::new(&dir)
            .unwrap()
            .with_disk_cache(Some(cache.clone()));
        let a = first.compile("t", "t/a.frag", &[("V", "2")]).unwrap();
        assert_eq!(a.origin, ShaderOrigin::Compiled);
        assert_eq!(first.stats().disk_writes, 1);
        let memory = first.compile("t", "t/a.frag", &[("V", "2")]).unwrap();
        assert_eq!(memory.origin, ShaderOrigin::Memory);
        let entries = || {
            let mut v: Vec<_> = std::fs::read_dir(&cache)
                .unwrap()
                .flatten()
                .map(|e| e.path())
                .collect();
            v.sort();
            v
        };
        assert_eq!(entries().len(), 1);

        // Another compiler (another process): the same words, no compile.
        let second = ShaderCompiler::new(&dir)
            .unwrap()
            .with_disk_cache(Some(cache.clone()));
        let b = second.compile("t", "t/a.frag", &[("V", "2")]).unwrap();
        assert_eq!(b.origin, ShaderOrigin::Disk);
        assert_eq!(b.spirv, a.spirv);
        assert_eq!(b.dependencies, a.dependencies);
        assert_eq!((second.stats().compiles, second.stats().disk_hits), (0, 1));

        // Damaged entries: each is named, recompiled to the same words and
        // replaced by a good one.
        let file = entries()[0].clone();
        let good = std::fs::read(&file).unwrap();
        let mut wrong_magic = good.clone();
        wrong_magic[disk::HEADER_BYTES + 3] ^= 0xff;
        for (damage, bytes, says) in [
            ("truncated", good[..good.len() - 6].to_vec(), "truncated"),
            (
                "header only",
                good[..disk::HEADER_BYTES].to_vec(),
                "truncated",
            ),
            ("empty", Vec::new(), "shorter"),
            ("SPIR-V word", wrong_magic, "checksum"),
            (
                "file magic",
                [b"XSPSPV".as_slice(), &good[6..]].concat(),
                "bad magic",
            ),
        ] {
            std::fs::write(&file, &bytes).unwrap();
            let sc = ShaderCompiler::new(&dir)
                .unwrap()
                .with_disk_cache(Some(cache.clone()));
            let c = sc.compile("t", "t/a.frag", &[("V", "2")]).unwrap();
            match &c.origin {
                ShaderOrigin::Recompiled(reason) => {
                    assert!(reason.contains(says), "{damage}: {reason}")
                }
                o => panic!("{damage}: {o:?}"),
            }
            assert_eq!(c.spirv, a.spirv, "{damage}");
            assert_eq!(std::fs::read(&file).unwrap(), good, "{damage}: replaced");
            assert_eq!(sc.stats().disk_refused.len(), 1, "{damage}");
        }

        // A new define and an edited include are new keys.
        let c = second.compile("t", "t/a.frag", &[("V", "3")]).unwrap();
        assert_eq!(c.origin, ShaderOrigin::Compiled);
        std::fs::write(dir.join("common/k.glsl"), "const float K = 2.0;\n").unwrap();
        let third = ShaderCompiler::new(&dir)
            .unwrap()
            .with_disk_cache(Some(cache.clone()));
        let d = third.compile("t", "t/a.frag", &[("V", "2")]).unwrap();
        assert_eq!(d.origin, ShaderOrigin::Compiled, "an edited include");
        assert_ne!(d.spirv, a.spirv);
        assert_eq!(entries().len(), 3);
    }

    #[test]
    fn a_compiler_without_a_disk_cache_writes_nothing() {
        let dir = scratch("no-disk");
        std::fs::write(
            dir.join("t/a.frag"),
            "#version 450\nlayout(location=0) out vec4 c;\nvoid main(){ c = vec4(1.0); }\n",
        )
        .unwrap();
        let before = std::fs::read_dir(&dir).unwrap().count();
        let sc = ShaderCompiler::new(&dir).unwrap();
        assert!(sc.disk_cache().is_none());
        assert_eq!(
            sc.compile("t", "t/a.frag", &[]).unwrap().origin,
            ShaderOrigin::Compiled
        );
        assert_eq!(sc.stats().disk_writes, 0);
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), before);
    }

    #[test]
    fn compile_error_names_technique_file_and_line() {
        let dir = scratch("err");
        std::fs::write(
            dir.join("t/bad.frag"),
            "#version 450\nvoid main() {\n  float x = ;\n}\n",
        )
        .unwrap();
        let sc = ShaderCompiler::new(&dir).unwrap();
        let e = sc
            .compile("my-technique", "t/bad.frag", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("my-technique"), "{e}");
        assert!(e.contains("t/bad.frag:3"), "{e}");
    }

    #[test]
    fn embedded_sources_compile_with_their_includes() {
        let sc = ShaderCompiler::embedded().unwrap();
        assert_eq!(sc.source(), &GlslSource::Embedded);
        let listed = sc.list_sources();
        assert!(listed.iter().any(|f| f == "pom/main.frag"), "{listed:?}");
        let pom = sc.compile("pom", "pom/main.frag", &[]).unwrap();
        assert!(
            pom.dependencies.iter().any(|d| d == "common/relief.glsl"),
            "{:?}",
            pom.dependencies
        );
        sc.check_include("common/height.glsl").unwrap();
        let e = sc.compile("t", "nope/missing.frag", &[]).unwrap_err();
        assert!(
            e.to_string().contains("glsl (embedded)/nope/missing.frag"),
            "{e}"
        );
    }

    #[test]
    fn a_folder_source_resolves_includes_in_that_folder() {
        let dir = scratch("dir-source");
        std::fs::write(
            dir.join("common/height.glsl"),
            "const float ONLY_HERE = 3.0;\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("t/a.frag"),
            "#version 450\n#include <common/height.glsl>\nlayout(location=0) out vec4 c;\nvoid main(){ c = vec4(ONLY_HERE); }\n",
        )
        .unwrap();
        let sc = ShaderCompiler::with_source(GlslSource::Dir(dir.clone())).unwrap();
        // The folder's common/height.glsl, not the embedded one (which has no
        // ONLY_HERE): includes come from the same source as the stage.
        sc.compile("t", "t/a.frag", &[]).unwrap();
        assert!(
            ShaderCompiler::embedded()
                .unwrap()
                .compile("t", "t/a.frag", &[])
                .is_err()
        );
    }

    #[test]
    fn bad_define_and_stage_are_refused() {
        let sc = ShaderCompiler::new(scratch("def")).unwrap();
        assert!(matches!(
            sc.compile("t", "t/x.frag", &[("1BAD", "1")]),
            Err(ShaderError::Define { .. })
        ));
        assert!(matches!(
            sc.compile("t", "t/x.txt", &[]),
            Err(ShaderError::Stage { .. })
        ));
    }
}
