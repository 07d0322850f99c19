//! Files on disk: outputs written atomically (a temporary file in the same
//! folder, then a rename, so an interrupted or failed run never leaves a
//! half-written output and never clobbers a good one), and the cache every
//! precompute shares: one folder ([`default_cache_dir`]) and one content
//! hash for its keys ([`ContentHash`]); and inputs read from a user's path
//! only when they are regular files within a size limit ([`read_input`]),
//! so a FIFO, a device or a huge file is refused before a byte is read.
//! An output is written only over a regular file or a new name: an
//! existing device, FIFO, socket or folder at the path is refused
//! ([`check_output`], [`write_atomic`]); a symlink is written through to
//! the regular file it resolves to (the rename replaces that file, the link
//! stays), a dangling one is refused.
//! Progress of long computations goes to a caller's [`Progress`] (the VDM
//! table build, the ground truth, a sweep): the library prints nothing; the
//! CLI draws a progress bar from it.

use crate::error::UserFault;
use sha2::{Digest, Sha256};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// What a long computation reports as it goes, to whoever asked for it
/// (the library never prints: the CLI draws a progress bar with an ETA
/// from these calls, a library caller may log them or ignore them). A
/// computation runs in stages; each [`Progress::stage`] starts one, and
/// [`Progress::advance`] says how far it is. Calls may come from worker
/// threads, and two `advance` calls of one stage may arrive out of order:
/// keep the largest `done`.
pub trait Progress: Send + Sync {
    /// A stage begins: `total` steps of `unit` ("texels", "rows",
    /// "configurations"); 0 steps for a stage without a count (a
    /// factorisation).
    fn stage(&self, name: &str, total: u64, unit: &str);
    /// `done` of the current stage's steps are finished.
    fn advance(&self, done: u64);
    /// One line about the work, worth keeping in a log (a configuration
    /// measured, a truth traced).
    fn note(&self, _line: &str) {}
}

impl std::fmt::Debug for dyn Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("dyn Progress")
    }
}

/// Where an option sends its progress: `None` reports nothing.
pub type ProgressSink = Option<std::sync::Arc<dyn Progress>>;

/// A stage's step counter shared by worker threads: [`StepCounter::step`]
/// counts one step and calls [`Progress::advance`] about 1000 times over
/// the stage (and at its last step), not at every step.
pub struct StepCounter<'a> {
    progress: Option<&'a dyn Progress>,
    done: std::sync::atomic::AtomicU64,
    total: u64,
}

/// Calls of [`Progress::advance`] per stage, at most (plus the last).
const ADVANCES_PER_STAGE: u64 = 1000;

impl<'a> StepCounter<'a> {
    /// Starts stage `name` of `total` steps on `progress` (nothing without one).
    pub fn start(
        progress: Option<&'a dyn Progress>,
        name: &str,
        total: u64,
        unit: &str,
    ) -> StepCounter<'a> {
        if let Some(p) = progress {
            p.stage(name, total, unit);
        }
        StepCounter {
            progress,
            done: std::sync::atomic::AtomicU64::new(0),
            total,
        }
    }

    /// One step done.
    pub fn step(&self) {
        let Some(p) = self.progress else { return };
        let n = self.done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        let t = self.total.max(1);
        if n * ADVANCES_PER_STAGE / t != (n - 1) * ADVANCES_PER_STAGE / t || n == self.total {
            p.advance(n);
        }
    }
}

/// Root of the on-disk caches (ground truths here; each precomputed map
/// kind with a disk cache in the subfolder `render::derived::cache_subdir`
/// names, VDM tables under `vdm/`, cone maps under `cone/`; compiled
/// shaders and pipeline caches under `shaders/`):
/// `$ASPERITY_CACHE_DIR`, else `out/cache` relative to the working directory.
pub fn default_cache_dir() -> PathBuf {
    std::env::var_os("ASPERITY_CACHE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("out/cache"))
}

/// How old a temporary file ([`write_atomic`]'s `.NAME.tmpPID`) in a
/// cache folder must be before [`remove_stale_temps`] removes it: far
/// longer than any one cache write takes.
pub const STALE_TEMP_AGE: std::time::Duration = std::time::Duration::from_secs(10 * 60);

/// Whether `name` is one of [`write_atomic`]'s temporary files.
fn is_temp_name(name: &str) -> bool {
    name.starts_with('.')
        && name
            .rsplit_once(".tmp")
            .is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
}

/// Removes the temporary files older than `age` directly in `dir` (left by
/// a run killed during a cache write); returns how many. A missing folder
/// holds none.
pub fn remove_stale_temps(dir: &Path, age: std::time::Duration) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let now = std::time::SystemTime::now();
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name();
        let Ok(meta) = e.metadata() else { continue };
        let old = meta
            .modified()
            .ok()
            .and_then(|m| now.duration_since(m).ok())
            .is_some_and(|d| d > age);
        if meta.is_file()
            && old
            && is_temp_name(&name.to_string_lossy())
            && std::fs::remove_file(e.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

/// What a cache folder holds: its regular files directly in it (the
/// folders below are caches of their own).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CacheUsage {
    /// The folder measured (or cleaned).
    pub dir: PathBuf,
    /// Regular files directly in it.
    pub files: u64,
    /// Their total size in bytes.
    pub bytes: u64,
}

/// The files directly in `dir` and their bytes.
pub fn cache_usage(dir: &Path) -> CacheUsage {
    let mut usage = CacheUsage {
        dir: dir.to_path_buf(),
        files: 0,
        bytes: 0,
    };
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        if let Ok(meta) = e.metadata()
            && meta.is_file()
        {
            usage.files += 1;
            usage.bytes += meta.len();
        }
    }
    usage
}

/// Removes every regular file directly in `dir` (the cache entries and
/// any temporary files); returns what was removed.
pub fn clean_cache(dir: &Path) -> Result<CacheUsage, OutputError> {
    let mut removed = CacheUsage {
        dir: dir.to_path_buf(),
        files: 0,
        bytes: 0,
    };
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(removed),
        Err(error) => {
            return Err(OutputError::Io {
                path: dir.to_path_buf(),
                error,
            });
        }
    };
    for e in entries.flatten() {
        let Ok(meta) = e.metadata() else { continue };
        if meta.is_file() {
            std::fs::remove_file(e.path()).map_err(|error| OutputError::Io {
                path: e.path(),
                error,
            })?;
            removed.files += 1;
            removed.bytes += meta.len();
        }
    }
    Ok(removed)
}

/// A cache key: the first 64 bits of a [`ContentHash`], stable across
/// builds and platforms (unlike std's hasher), written as 16 hex digits in
/// cache file names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ContentKey(pub u64);

/// SHA-256 over every byte written, in order. A key changes whenever any
/// input does; callers write a version number first so that a change of
/// meaning retires old entries too.
#[derive(Clone, Default)]
pub struct ContentHash(Sha256);

impl ContentHash {
    /// An empty hash.
    pub fn new() -> ContentHash {
        ContentHash::default()
    }

    /// Appends `bytes` to the hashed stream.
    pub fn write(&mut self, bytes: &[u8]) {
        self.0.update(bytes);
    }

    /// The key: the first 8 bytes of the SHA-256 digest, little-endian.
    pub fn finish(self) -> ContentKey {
        key_of(&self.digest())
    }

    /// The whole SHA-256 digest, for a cache entry that stores what its
    /// key stands for (the file name carries [`key_of`] it).
    pub fn digest(self) -> [u8; 32] {
        self.0.finalize().into()
    }
}

/// The [`ContentKey`] of a full digest: its first 8 bytes, little-endian.
pub fn key_of(digest: &[u8; 32]) -> ContentKey {
    let mut first = [0u8; 8];
    first.copy_from_slice(&digest[..8]);
    ContentKey(u64::from_le_bytes(first))
}

/// The SHA-256 digest of `bytes`.
pub fn sha256(bytes: &[u8]) -> [u8; 32] {
    let mut h = ContentHash::new();
    h.write(bytes);
    h.digest()
}

/// The default limit of [`max_input_bytes`]: 512 MiB, more than any PNG
/// map of the largest accepted size (16384 texels a side) compresses to in
/// practice, and more than the largest VDM table.
pub const DEFAULT_MAX_INPUT_BYTES: u64 = 512 << 20;

/// The environment variable that raises (or lowers) [`max_input_bytes`].
pub const MAX_INPUT_BYTES_VAR: &str = "ASPERITY_MAX_INPUT_BYTES";

/// `bytes` in the largest binary unit that keeps it at least 1, with three
/// significant digits (`1.50 GiB`).
pub fn show_bytes(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["bytes", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} bytes")
    } else {
        format!("{v:.3} {}", UNITS[u])
            .replace(".000 ", " ")
            .to_string()
    }
}

/// The size limit of binary inputs (height, normal and albedo maps, VDM
/// tables): `ASPERITY_MAX_INPUT_BYTES` (bytes, a positive whole number)
/// when set, else [`DEFAULT_MAX_INPUT_BYTES`]; any other value is refused
/// ([`InputFault::BadLimit`]), as the budget's variables are. Text inputs
/// (scenes, sweeps) have their own fixed limits.
pub fn max_input_bytes() -> Result<u64, InputFault> {
    match std::env::var(MAX_INPUT_BYTES_VAR) {
        Err(std::env::VarError::NotPresent) => Ok(DEFAULT_MAX_INPUT_BYTES),
        Ok(v) => match v.trim().parse::<u64>() {
            Ok(n) if n > 0 => Ok(n),
            _ => Err(InputFault::BadLimit(v)),
        },
        Err(std::env::VarError::NotUnicode(v)) => {
            Err(InputFault::BadLimit(v.to_string_lossy().into_owned()))
        }
    }
}

/// What [`MAX_INPUT_BYTES_VAR`] must hold.
pub const MAX_INPUT_BYTES_EXPECTED: &str = "expected a positive whole number of bytes";

/// Why an input file was not read; displayed without the path, which
/// [`InputError`] (or a caller naming the key too) puts in front.
#[derive(Debug, thiserror::Error)]
pub enum InputFault {
    /// Nothing exists at the path.
    #[error("file not found")]
    NotFound,
    /// The path is not a regular file; says what it is ("a FIFO", "a directory", ...).
    #[error("is {0}, not a regular file")]
    NotRegular(&'static str),
    /// `hint` says how to raise the limit, where it can be raised.
    #[error("{len} bytes; this input is limited to {limit} bytes{hint}")]
    TooLarge {
        /// The file's size in bytes (or what was read before the limit was hit).
        len: u64,
        /// The limit in bytes.
        limit: u64,
        /// Appended to the message verbatim: how to raise the limit, or empty where it cannot be
        /// raised.
        hint: &'static str,
    },
    /// The file could not be opened or read (or, for text, is not UTF-8).
    #[error("cannot read ({0})")]
    Io(std::io::Error),
    /// [`MAX_INPUT_BYTES_VAR`] holds this value, which is not a limit.
    #[error("{MAX_INPUT_BYTES_VAR}={0}: {MAX_INPUT_BYTES_EXPECTED}")]
    BadLimit(String),
}

impl InputFault {
    /// The fault as an I/O error, for a caller whose errors carry one (the
    /// OS error itself where there is one; the message without the path
    /// otherwise, `NotFound` kept as its kind).
    pub fn into_io(self) -> std::io::Error {
        match self {
            InputFault::Io(e) => e,
            InputFault::NotFound => std::io::Error::new(
                std::io::ErrorKind::NotFound,
                InputFault::NotFound.to_string(),
            ),
            other => std::io::Error::new(std::io::ErrorKind::InvalidInput, other.to_string()),
        }
    }
}

/// An input file refused or unreadable: `path: reason`.
#[derive(Debug, thiserror::Error)]
#[error("{}: {fault}", .path.display())]
pub struct InputError {
    /// The path as given.
    pub path: PathBuf,
    /// Why it was not read.
    pub fault: InputFault,
}

impl UserFault for InputError {
    fn is_user_error(&self) -> bool {
        true
    }
}

fn file_kind(t: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else {
        "a special file"
    }
}

/// [`read_input`] with the binary inputs' limit, [`max_input_bytes`]; a
/// refusal for size names the variable that raises it.
pub fn read_binary_input(path: &Path) -> Result<Vec<u8>, InputError> {
    let limit = max_input_bytes().map_err(|fault| InputError {
        path: path.to_path_buf(),
        fault,
    })?;
    read_input(path, limit).map_err(|mut e| {
        if let InputFault::TooLarge { hint, .. } = &mut e.fault {
            *hint = " (raise it with ASPERITY_MAX_INPUT_BYTES)";
        }
        e
    })
}

/// Reads all of `path`, which must be a regular file (after following
/// symlinks) of at most `limit` bytes. The file is stat'ed before it is
/// opened, so opening a FIFO never blocks, and read through a `limit + 1`
/// byte window, so a file that grows meanwhile is refused too.
pub fn read_input(path: &Path, limit: u64) -> Result<Vec<u8>, InputError> {
    let fail = |fault| InputError {
        path: path.to_path_buf(),
        fault,
    };
    let io = |e: std::io::Error| {
        fail(if e.kind() == std::io::ErrorKind::NotFound {
            InputFault::NotFound
        } else {
            InputFault::Io(e)
        })
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(fail(InputFault::NotRegular(file_kind(meta.file_type()))));
    }
    if meta.len() > limit {
        return Err(fail(InputFault::TooLarge {
            len: meta.len(),
            limit,
            hint: "",
        }));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    // The path may have been swapped between the stat and the open.
    let opened = file.metadata().map_err(io)?;
    if !opened.is_file() {
        return Err(fail(InputFault::NotRegular(file_kind(opened.file_type()))));
    }
    let mut bytes = Vec::with_capacity(opened.len().min(limit) as usize);
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(fail(InputFault::TooLarge {
            len: bytes.len() as u64,
            limit,
            hint: "",
        }));
    }
    Ok(bytes)
}

/// [`read_input`] for UTF-8 text.
pub fn read_input_text(path: &Path, limit: u64) -> Result<String, InputError> {
    String::from_utf8(read_input(path, limit)?).map_err(|_| InputError {
        path: path.to_path_buf(),
        fault: InputFault::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "not UTF-8 text",
        )),
    })
}

/// Why an output file was not written (an atomic write leaves the old file, if any, intact).
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The OS error is part of the message, not a `source`, so a chain
    /// printed in one line says it once.
    #[error("{}: cannot write ({error})", .path.display())]
    Io {
        /// The file (or folder) being written.
        path: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
    /// PNG encoding failed (the program's fault, not the path's).
    #[error("{}: cannot encode PNG: {message}", .path.display())]
    Encode {
        /// The output file.
        path: PathBuf,
        /// The encoder's message.
        message: String,
    },
    /// Refused by [`check_output`] before anything was written.
    #[error("{}: {reason}", .path.display())]
    Refused {
        /// The refused output path.
        path: PathBuf,
        /// Why it was refused.
        reason: String,
    },
}

/// The path is the user's to fix; an encoder failure is the program's.
impl UserFault for OutputError {
    fn is_user_error(&self) -> bool {
        !matches!(self, OutputError::Encode { .. })
    }
}

/// The longest file name most file systems take (`NAME_MAX`).
const MAX_NAME_BYTES: usize = 255;

/// `path` made absolute with every symlink resolved, for a path that may
/// not exist yet: its longest existing ancestor is canonicalised and the
/// rest appended.
fn canonical_target(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let mut rest = Vec::new();
    let mut at = path;
    loop {
        match at.file_name() {
            Some(name) => rest.push(name.to_os_string()),
            None => return path.to_path_buf(),
        }
        at = match at.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        if let Ok(mut base) = at.canonicalize() {
            base.extend(rest.iter().rev());
            return base;
        }
    }
}

/// Whether `a` (which may not exist) and the existing `b` are one file:
/// the same canonical path, or (for hard links) the same device and inode.
fn same_file(a: &Path, a_canonical: &Path, b: &Path) -> bool {
    if b.canonicalize().is_ok_and(|c| c == a_canonical) {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    false
}

/// Where an output written to `path` lands: `path` itself when nothing is
/// there yet or a regular file is, or the regular file a symlink at `path`
/// resolves to (written through: the rename replaces that file, not the
/// link). Refused in one line: a path that exists and is not a regular file
/// (a device, a FIFO, a socket, a folder), a symlink to one, or a dangling
/// symlink, so an output never replaces `/dev/null` or a FIFO.
pub fn output_target(path: &Path) -> Result<PathBuf, OutputError> {
    let refuse = |reason: String| {
        Err(OutputError::Refused {
            path: path.to_path_buf(),
            reason,
        })
    };
    const ALLOWED: &str = "an output must be a regular file, a symlink to one, or a new name";
    let Ok(meta) = std::fs::symlink_metadata(path) else {
        // Nothing there (or unreadable: the write itself says why).
        return Ok(path.to_path_buf());
    };
    if meta.is_file() {
        return Ok(path.to_path_buf());
    }
    if !meta.file_type().is_symlink() {
        return refuse(format!(
            "is {}, not a regular file; {ALLOWED}",
            file_kind(meta.file_type())
        ));
    }
    let Ok(target) = path.canonicalize() else {
        return refuse(format!("is a symlink to nothing (dangling); {ALLOWED}"));
    };
    match std::fs::metadata(&target) {
        Ok(m) if m.is_file() => Ok(target),
        Ok(m) => refuse(format!(
            "is a symlink to {}, which is {}, not a regular file; {ALLOWED}",
            target.display(),
            file_kind(m.file_type())
        )),
        Err(e) => refuse(format!("is a symlink to {}: {e}", target.display())),
    }
}

/// Checks, before anything is written, that [`write_atomic`] can create
/// the file `path` and that it names none of `inputs` (the files the command
/// reads: its scene, the maps the scene names, a sweep file), so an output
/// never replaces an input. Refused: an empty path, a path naming a folder
/// (`.`, a trailing `/`, an existing folder), anything else that is not a
/// regular file or a symlink to one ([`output_target`]), a parent that is a
/// file, a name too long for the temporary file beside it.
pub fn check_output(path: &Path, inputs: &[PathBuf]) -> Result<(), OutputError> {
    let refuse = |reason: String| {
        Err(OutputError::Refused {
            path: path.to_path_buf(),
            reason,
        })
    };
    let text = path.as_os_str().to_string_lossy();
    if text.is_empty() {
        return refuse("empty output path; expected a file name".into());
    }
    let Some(name) = path.file_name().filter(|_| !text.ends_with('/')) else {
        return refuse("names a folder; expected a file name".into());
    };
    if path.is_dir() {
        return refuse("is a folder; expected a file name".into());
    }
    let written = output_target(path)?;
    let name = written.file_name().unwrap_or(name);
    // write_atomic's temporary file is `.NAME.tmpPID`.
    let tmp_len = name.len() + 1 + ".tmp".len() + 10;
    if tmp_len > MAX_NAME_BYTES {
        return refuse(format!(
            "file name of {} bytes is too long; at most {} bytes are allowed",
            name.len(),
            MAX_NAME_BYTES - (tmp_len - name.len())
        ));
    }
    check_parents(path)?;
    let target = canonical_target(path);
    if let Some(input) = inputs.iter().find(|i| same_file(path, &target, i)) {
        return refuse(format!(
            "is an input of this command ({}); choose another output",
            input.display()
        ));
    }
    Ok(())
}

/// Checks that the folder `dir` exists or can be created (no ancestor is a
/// file) and is none of `inputs`. A symlink is resolved and its target
/// checked the same way.
pub fn check_output_dir(dir: &Path, inputs: &[PathBuf]) -> Result<(), OutputError> {
    let refuse = |reason: String| {
        Err(OutputError::Refused {
            path: dir.to_path_buf(),
            reason,
        })
    };
    if dir.as_os_str().is_empty() {
        return refuse("empty output path; expected a folder".into());
    }
    if let Ok(meta) = std::fs::metadata(dir)
        && !meta.is_dir()
    {
        return refuse(if meta.is_file() {
            "is a file; expected a folder".into()
        } else {
            format!("is {}; expected a folder", file_kind(meta.file_type()))
        });
    }
    check_parents(dir)?;
    let target = canonical_target(dir);
    if let Some(input) = inputs.iter().find(|i| same_file(dir, &target, i)) {
        return refuse(format!(
            "is an input of this command ({}); choose another output",
            input.display()
        ));
    }
    Ok(())
}

/// Checks that a folder a command fills with files of fixed names (a
/// sweep's results) is new, empty, or that command's own earlier output:
/// it holds one of the files named in `own` (a sweep's `meta.json` or
/// results, which a sweep running now may have written first). A folder of
/// other files is refused, so `bench -o /` (or a symlink to `/`) never
/// writes there. A symlink is followed; [`LOCK_FILE`] alone does not count.
pub fn check_own_dir(dir: &Path, own: &[&str]) -> Result<(), OutputError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        // Missing (created later) or unreadable (the write says why).
        return Ok(());
    };
    let mut other = None;
    for e in entries.flatten() {
        let name = e.file_name();
        if own.iter().any(|o| name == *o) && dir.join(&name).is_file() {
            return Ok(());
        }
        if name != LOCK_FILE {
            other.get_or_insert(name);
        }
    }
    match other {
        None => Ok(()),
        Some(name) => Err(OutputError::Refused {
            path: dir.to_path_buf(),
            reason: format!(
                "holds other files ({}, ...) and no {}; allowed: a new or empty folder, or one an earlier run of this command wrote",
                name.to_string_lossy(),
                own.join(" or ")
            ),
        }),
    }
}

/// The nearest existing ancestor of `path` must be a folder.
fn check_parents(path: &Path) -> Result<(), OutputError> {
    for ancestor in path.ancestors().skip(1) {
        if ancestor.as_os_str().is_empty() {
            break;
        }
        if let Ok(meta) = std::fs::metadata(ancestor) {
            if meta.is_dir() {
                break;
            }
            return Err(OutputError::Refused {
                path: path.to_path_buf(),
                reason: format!("{} is not a folder", ancestor.display()),
            });
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically (creating parent folders). Only
/// over a regular file or a new name: [`output_target`] refuses the rest
/// and resolves a symlink, whose target the rename then replaces.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let path = &output_target(path)?;
    let io = |error| OutputError::Io {
        path: path.to_path_buf(),
        error,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(io)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// The lock file [`DirLock`] keeps in a folder.
pub const LOCK_FILE: &str = ".asperity.lock";

/// Why a folder could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another live process holds the folder's lock.
    #[error(
        "{}: held by process {pid}, another run writing to this folder; wait for it or choose another folder",
        .path.display()
    )]
    Held {
        /// The lock file.
        path: PathBuf,
        /// The holder's process id, read from the lock file.
        pid: u32,
    },
    /// The lock file could not be created, read or removed.
    #[error("{}: cannot lock ({error})", .path.display())]
    Io {
        /// The lock file's path.
        path: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
}

impl UserFault for LockError {
    fn is_user_error(&self) -> bool {
        true
    }
}

/// One writer per folder: an advisory lock file ([`LOCK_FILE`]) created
/// exclusively and holding the holder's pid, removed on drop. A lock whose
/// pid is no longer running (the holder was killed) is stale and taken
/// over. Advisory only: it keeps two `asperity` runs apart, not other
/// programs.
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
}

impl DirLock {
    /// Locks `dir` (creating it), or says which process holds it.
    pub fn acquire(dir: &Path) -> Result<DirLock, LockError> {
        let path = dir.join(LOCK_FILE);
        let io = |error| LockError::Io {
            path: path.clone(),
            error,
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        // Twice at most: once more after removing a stale lock.
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    let lock = DirLock { path: path.clone() };
                    writeln!(f, "{}", std::process::id())
                        .and_then(|()| f.sync_all())
                        .map_err(io)?;
                    return Ok(lock);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    match text.trim().parse::<u32>() {
                        Ok(pid) if process_alive(pid) => {
                            return Err(LockError::Held {
                                path: path.clone(),
                                pid,
                            });
                        }
                        // Dead, or torn before its pid was written.
                        _ => match std::fs::remove_file(&path) {
                            Ok(()) => {}
                            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                            Err(e) => return Err(io(e)),
                        },
                    }
                }
                Err(e) => return Err(io(e)),
            }
        }
        Err(io(std::io::Error::other(
            "another process took the lock over at the same time",
        )))
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether a process `pid` runs: `/proc/PID` on Linux; where there is no
/// `/proc`, every pid counts as running (a stale lock is then removed by
/// hand).
fn process_alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.is_dir() || proc.join(pid.to_string()).exists()
}

/// Encodes an 8-bit RGBA image as PNG and writes it atomically.
pub fn write_png_atomic(path: &Path, image: &image::RgbaImage) -> Result<(), OutputError> {
    let mut bytes = Vec::new();
    image
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|e| OutputError::Encode {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    write_atomic(path, &bytes)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn content_key_is_sha256_and_depends_on_every_byte_and_its_order() {
        // SHA-256("abc") starts ba 78 16 bf 8f 01 cf ea (FIPS 180-2, B.1).
        let mut h = ContentHash::new();
        h.write(b"a");
        h.write(b"bc");
        assert_eq!(h.finish(), ContentKey(0xeacf_018f_bf16_78ba));
        let key = |parts: &[&[u8]]| {
            let mut h = ContentHash::new();
            for p in parts {
                h.write(p);
            }
            h.finish()
        };
        assert_ne!(key(&[b"ab", b"c"]), key(&[b"ac", b"b"]));
        assert_ne!(key(&[b"abc"]), key(&[b"abd"]));
    }

    #[test]
    fn inputs_must_be_regular_files_within_the_limit() {
        let dir = std::env::temp_dir().join(format!("asperity-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("a.txt");
        std::fs::write(&f, b"12345").unwrap();
        assert_eq!(read_input(&f, 5).unwrap(), b"12345");
        let e = read_input(&f, 4).unwrap_err();
        assert!(
            matches!(
                e.fault,
                InputFault::TooLarge {
                    len: 5,
                    limit: 4,
                    ..
                }
            ),
            "{e}"
        );
        let e = read_input(&dir, 100).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("{}: is a directory, not a regular file", dir.display())
        );
        let e = read_input(&dir.join("absent"), 100).unwrap_err();
        assert!(matches!(e.fault, InputFault::NotFound), "{e}");
        #[cfg(unix)]
        {
            let e = read_input(Path::new("/dev/zero"), 100).unwrap_err();
            assert!(
                e.to_string()
                    .ends_with("is a character device, not a regular file"),
                "{e}"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_write_error_says_the_os_error_once() {
        use std::error::Error as _;
        let dir = std::env::temp_dir().join(format!("asperity-once-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("plain");
        std::fs::write(&file, b"x").unwrap();
        let e = write_atomic(&file.join("x.bin"), b"y").unwrap_err();
        assert!(e.source().is_none(), "{e}");
        assert_eq!(e.to_string().matches("os error").count(), 1, "{e}");
        assert!(check_output(&file.join("x.bin"), &[]).is_err());
        assert!(check_output(&file, std::slice::from_ref(&file)).is_err());
        assert!(check_output(&dir.join("new.png"), std::slice::from_ref(&file)).is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A FIFO at `path`, for the tests that a reader or writer refuses one
    /// (`mkfifo`, as the tests through the binary make theirs).
    #[cfg(unix)]
    pub(crate) fn make_fifo(path: &Path) {
        let made = std::process::Command::new("mkfifo").arg(path).status();
        assert!(made.is_ok_and(|s| s.success()), "mkfifo {}", path.display());
    }

    #[cfg(unix)]
    #[test]
    fn writes_go_only_over_regular_files_and_through_symlinks() {
        let dir = std::env::temp_dir().join(format!("asperity-special-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let pipe = dir.join("pipe");
        make_fifo(&pipe);
        let e = write_atomic(&pipe, b"x").unwrap_err();
        assert!(
            e.to_string().contains("is a FIFO, not a regular file"),
            "{e}"
        );
        assert!(check_output(&pipe, &[]).is_err());
        use std::os::unix::fs::FileTypeExt;
        assert!(
            std::fs::symlink_metadata(&pipe)
                .unwrap()
                .file_type()
                .is_fifo()
        );
        // Through a link: the target is replaced, the link stays.
        let target = dir.join("target");
        std::fs::write(&target, b"old").unwrap();
        let link = dir.join("link");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        check_output(&link, &[]).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        // A link to an input is the input.
        assert!(check_output(&link, std::slice::from_ref(&target)).is_err());
        // A folder of other files is no sweep's; one with its marker is.
        let own = ["meta.json", "results.jsonl"];
        check_own_dir(&dir.join("absent"), &own).unwrap();
        let e = check_own_dir(&dir, &own).unwrap_err();
        assert!(
            e.to_string().contains("and no meta.json or results.jsonl"),
            "{e}"
        );
        std::fs::write(dir.join("results.jsonl"), b"").unwrap();
        check_own_dir(&dir, &own).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_step_counter_advances_about_a_thousand_times_and_at_the_end() {
        use std::sync::Mutex;
        type Stage = (String, u64, String);
        #[derive(Default)]
        struct Record(Mutex<(Vec<Stage>, Vec<u64>)>);
        impl Progress for Record {
            fn stage(&self, name: &str, total: u64, unit: &str) {
                self.0
                    .lock()
                    .unwrap()
                    .0
                    .push((name.into(), total, unit.into()));
            }
            fn advance(&self, done: u64) {
                self.0.lock().unwrap().1.push(done);
            }
        }
        let r = Record::default();
        let c = StepCounter::start(Some(&r), "work", 123_457, "items");
        for _ in 0..123_457 {
            c.step();
        }
        let (stages, advances) = r.0.into_inner().unwrap();
        assert_eq!(stages, [("work".to_string(), 123_457, "items".to_string())]);
        assert_eq!(advances.len(), 1000, "{}", advances.len());
        assert_eq!(advances.last(), Some(&123_457));
        assert!(advances.windows(2).all(|w| w[0] < w[1]));
        // Without a sink nothing is counted or called.
        let quiet = StepCounter::start(None, "work", 10, "items");
        quiet.step();
        assert_eq!(quiet.done.load(std::sync::atomic::Ordering::Relaxed), 0);
    }

    #[test]
    fn temp_names_are_write_atomics_own() {
        assert!(is_temp_name(".0123abcd.truth.tmp4242"));
        assert!(is_temp_name(".x.vdm.tmp1"));
        assert!(!is_temp_name("0123abcd.truth"));
        assert!(!is_temp_name(".x.tmp"));
        assert!(!is_temp_name(".x.tmp12a"));
    }

    #[test]
    fn failed_write_leaves_previous_file_and_no_temp() {
        let dir = std::env::temp_dir().join(format!("asperity-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("a.bin");
        write_atomic(&good, b"first").unwrap();
        // A directory where the file should go makes the rename fail.
        let blocked = dir.join("blocked");
        std::fs::create_dir_all(blocked.join("x")).unwrap();
        assert!(write_atomic(&blocked, b"second").is_err());
        assert_eq!(std::fs::read(&good).unwrap(), b"first");
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
            .collect();
        assert!(leftovers.is_empty());
    }
}
