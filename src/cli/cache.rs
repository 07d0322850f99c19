//! `asperity cache`: each cache folder's files and bytes, or emptied; and
//! the sweep of the temporary files runs killed mid-write left in them.

use std::path::PathBuf;

use super::args::{CacheCommand, Command};
use super::common::user;

/// Runs `asperity cache info` or `asperity cache clean`.
pub fn run(command: &CacheCommand) -> anyhow::Result<()> {
    for dir in cache_dirs() {
        let u = match command {
            CacheCommand::Info => asperity::io::cache_usage(&dir),
            CacheCommand::Clean => asperity::io::clean_cache(&dir).map_err(user)?,
        };
        let verb = if matches!(command, CacheCommand::Clean) {
            "removed "
        } else {
            ""
        };
        println!(
            "{}: {verb}{} files, {} bytes",
            u.dir.display(),
            u.files,
            u.bytes
        );
    }
    Ok(())
}

/// Removes the stale temporary files of the caches before a command that
/// writes to them.
pub fn remove_stale_temps(command: &Command) {
    if matches!(
        command,
        Command::Render { .. }
            | Command::Reference { .. }
            | Command::Accuracy { .. }
            | Command::Bench { .. }
            | Command::Gallery { .. }
            | Command::Vdm { .. }
    ) {
        // Temporary files of runs killed during a cache write.
        for dir in cache_dirs() {
            asperity::io::remove_stale_temps(&dir, asperity::io::STALE_TEMP_AGE);
        }
    }
}

/// The cache folders: the root (the ground truth's), each precomputed map
/// kind's with a disk cache (`render::derived::cache_dirs`, in binding order)
/// and the shaders'. The shaders' folder comes after the first kind's (the
/// VDM tables'), where `asperity cache` has always listed it.
pub fn cache_dirs() -> Vec<PathBuf> {
    let root = asperity::io::default_cache_dir();
    let mut dirs = asperity::render::derived::cache_dirs(&root);
    dirs.insert(dirs.len().min(1), asperity::shader::default_cache_dir());
    dirs.insert(0, root);
    dirs
}
