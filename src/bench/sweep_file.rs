//! The sweep file as written (`assets/sweeps/*.toml`), before expansion:
//! its sections as serde reads them, unknown keys refused, and the error
//! that names the key to fix.

use super::config::ErrorMetric;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A sweep file that cannot be read, parsed or expanded, with the key to fix.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {key}: {message}")]
pub struct SweepError {
    /// The sweep file's path, as given.
    pub file: String,
    /// The offending key (`grid.pom.steps`, `scenes[2].name`, `(syntax)`, `(file)`, ...).
    pub key: String,
    /// What is wrong with it, one line.
    pub message: String,
}

/// Every sweep error names a key of the sweep file to fix.
impl crate::error::UserFault for SweepError {
    fn is_user_error(&self) -> bool {
        true
    }
}

/// Which techniques a sweep (or its size study) runs.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum Selection {
    /// `"all"`: every registered technique.
    Word(String),
    /// Explicit technique names; each must be registered (under `--quick`, unregistered ones are
    /// skipped with a note).
    List(Vec<String>),
}

/// One `[[scenes]]` entry of a sweep file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneEntry {
    /// Relative to the sweep file.
    pub path: PathBuf,
    /// Defaults to the file stem.
    pub name: Option<String>,
    /// Orbit-camera elevations in degrees; empty: the scene's own view.
    #[serde(default)]
    pub elevations: Vec<f64>,
    /// Names of `[[presets]]` not run on this scene (a preset whose mode the
    /// scene's base refuses, such as an error-bound mode on an imported
    /// mesh); each must name a preset.
    #[serde(default)]
    pub skip_presets: Vec<String>,
}

/// A peer's published default configuration, run as a named configuration.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    /// Configuration label used in keys as `preset=NAME`; unique, no `/ ; , "` or newlines.
    pub name: String,
    /// Registered technique the preset configures.
    pub technique: String,
    /// Tunables to set, checked like the technique's own parameters.
    #[serde(default)]
    pub params: BTreeMap<String, toml::Value>,
    /// Whose default this is (peers.md).
    #[serde(default)]
    pub doc: String,
}

/// Cost against image size: every selected technique at its defaults on one
/// scene view, over several sizes.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SizeStudy {
    /// A `[[scenes]]` entry's name.
    pub scene: String,
    /// Orbit-camera elevation in degrees (`None`: the scene's own view).
    pub elevation: Option<f64>,
    /// Frame sizes `[width, height]`, pixels, each side in 1..=16384
    /// ([`crate::limits::MAX_IMAGE_SIDE`]).
    pub sizes: Vec<[u32; 2]>,
    /// Techniques to run (`None`: the sweep's `techniques`); the sweep's `exclude` still applies.
    #[serde(default)]
    pub techniques: Option<Selection>,
}

/// One `[[claims_study]]` view: a few configurations at one small view
/// that settle the claims the main grid cannot under a cap (a technique's
/// defaults beside its grid points here), never thinned.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimsStudy {
    /// Scene file, relative to the sweep file (its name: the file stem).
    pub path: PathBuf,
    /// Orbit-camera elevation in degrees (`None`: the scene's own view).
    pub elevation: Option<f64>,
    /// Frame size `[width, height]`, pixels, each side in 1..=16384.
    pub size: [u32; 2],
    /// `TECHNIQUE = { param = [values] }`: each technique's defaults and
    /// these grid points at the view (`{}`: the defaults alone).
    pub grid: BTreeMap<String, BTreeMap<String, Vec<toml::Value>>>,
    /// Variants every configuration of the view also runs under: render-only
    /// `--set` overrides, measured against the as-authored scene's truth.
    #[serde(default)]
    pub variants: Vec<ClaimsVariant>,
}

/// A claims-study variant (`variant=NAME` in its configurations' params).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimsVariant {
    /// Its name: letters, digits and `-` only.
    pub name: String,
    /// `--set` overrides of the render, e.g. `materials.m.height_map="h8.png"`.
    pub set: Vec<String>,
}

/// A sweep file as parsed (`assets/sweeps/*.toml`), before expansion; unknown keys are an error.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Sweep name recorded in `meta.json` and the reports (default: the file stem).
    #[serde(default)]
    pub name: Option<String>,
    /// Timed frames per configuration, after one warm-up frame.
    #[serde(default = "default_frames")]
    pub timed_frames: u32,
    /// The error figure the frontier trades against cost (default `flip_mean`).
    #[serde(default)]
    pub error_metric: ErrorMetric,
    /// Frame sizes `[width, height]`, pixels; non-empty, each side in
    /// 1..=16384 ([`crate::limits::MAX_IMAGE_SIDE`]).
    pub image_sizes: Vec<[u32; 2]>,
    /// Multipliers of each material's own `height_scale`, each in 0..=100 (default `[1.0]`).
    #[serde(default = "default_scales")]
    pub height_scales: Vec<f64>,
    /// Shadow settings to cross (default `[false]`); `true` only runs techniques with a
    /// `[shadowing]` entry.
    #[serde(default = "default_shadows")]
    pub shadows: Vec<bool>,
    /// Techniques to run (`None` or `"all"`: every registered technique).
    #[serde(default)]
    pub techniques: Option<Selection>,
    /// Technique names removed from every selection (unregistered ones give a note).
    #[serde(default)]
    pub exclude: Vec<String>,
    /// The scenes; each is crossed with every other axis.
    pub scenes: Vec<SceneEntry>,
    /// `[grid.TECHNIQUE] param = [values]`: parameter grids, crossed per technique and run beside
    /// its defaults.
    #[serde(default)]
    pub grid: BTreeMap<String, BTreeMap<String, Vec<toml::Value>>>,
    /// Peers' published defaults, run as named configurations.
    #[serde(default)]
    pub presets: Vec<Preset>,
    /// `[shadowing.TECHNIQUE] param = value`: how a technique turns its
    /// self-shadowing on for the shadows-on configurations.
    #[serde(default)]
    pub shadowing: BTreeMap<String, BTreeMap<String, toml::Value>>,
    /// Optional cost-against-size study at defaults.
    pub size_study: Option<SizeStudy>,
    /// The claims study's views ([`ClaimsStudy`]).
    #[serde(default)]
    pub claims_study: Vec<ClaimsStudy>,
    /// Optional crossover study: displacement against per-pixel techniques
    /// over screen coverages and pixel budgets ([`super::crossover`]).
    pub crossover: Option<super::crossover::CrossoverSection>,
    /// Optional proof of `technique = "auto"`: held-out random views with
    /// every candidate of a profile measured ([`super::auto_check`]).
    pub auto_check: Option<super::auto_check::AutoCheckSection>,
    /// Cap on the configuration count (thinning as `--quick` does).
    pub max_configs: Option<usize>,
    /// Replacement top-level keys for `--quick`.
    #[serde(default)]
    pub quick: Option<toml::Table>,
}

fn default_frames() -> u32 {
    9
}
fn default_scales() -> Vec<f64> {
    vec![1.0]
}
fn default_shadows() -> Vec<bool> {
    vec![false]
}
