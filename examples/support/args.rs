//! The examples' positional arguments: each has a default, used where the
//! command line stops before it. An example includes this file with
//! `#[path = "support/args.rs"] mod args;` (cargo builds no example of a
//! folder without a `main.rs`). Each example uses a part of it.
#![allow(dead_code)]

use anyhow::Context as _;

/// The command line after the program's name.
pub struct Args(Vec<String>);

impl Args {
    /// The process's own arguments.
    pub fn from_env() -> Args {
        Args(std::env::args().skip(1).collect())
    }

    /// Argument `i` as given, else `default`.
    pub fn text(&self, i: usize, default: &str) -> String {
        self.0
            .get(i)
            .cloned()
            .unwrap_or_else(|| default.to_string())
    }

    /// Argument `i` (else `default`) parsed; the error names the argument.
    pub fn parse<T>(&self, i: usize, default: &str) -> anyhow::Result<T>
    where
        T: std::str::FromStr,
        T::Err: std::error::Error + Send + Sync + 'static,
    {
        let text = self.text(i, default);
        text.parse()
            .with_context(|| format!("argument {}: {text:?}", i + 1))
    }

    /// Argument `i` (else `default`) split at `separator`, empty parts
    /// dropped.
    pub fn list(&self, i: usize, default: &str, separator: char) -> Vec<String> {
        self.text(i, default)
            .split(separator)
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect()
    }
}

/// The scene overrides for a `side` x `side` image seen from `elevation`
/// degrees (`-`: the scene's own camera).
pub fn view_sets(side: u32, elevation: &str) -> Vec<String> {
    let mut sets = vec![format!("image.size=[{side},{side}]")];
    if elevation != "-" {
        sets.push(format!("camera.elevation_deg={elevation}"));
    }
    sets
}
