//! Files on disk: outputs written atomically (a temporary file in the same
//! folder, then a rename, so an interrupted or failed run never leaves a
//! half-written output and never clobbers a good one), and the cache every
//! precompute shares: one folder ([`default_cache_dir`]) and one content
//! hash for its keys ([`ContentHash`]).

use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The cache folder: `ASPERITY_CACHE_DIR`, else `out/cache`. The ground
/// truth keeps its files here, the VDM tables in `vdm/` below it.
pub fn default_cache_dir() -> PathBuf {
    std::env::var_os("ASPERITY_CACHE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("out/cache"))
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
    pub fn new() -> ContentHash {
        ContentHash::default()
    }

    pub fn write(&mut self, bytes: &[u8]) {
        self.0.update(bytes);
    }

    pub fn finish(self) -> ContentKey {
        let digest = self.0.finalize();
        let mut first = [0u8; 8];
        first.copy_from_slice(&digest[..8]);
        ContentKey(u64::from_le_bytes(first))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{path}: cannot write: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: cannot encode PNG: {message}")]
    Encode { path: PathBuf, message: String },
}

/// Writes `bytes` to `path` atomically (creating parent folders).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let io = |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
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
mod tests {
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
