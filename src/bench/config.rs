//! One measured configuration of a sweep, and the labels its key is built
//! from: what every study expands to and every report reads back.
//!
//! The key is `TRUTH_KEY/TECHNIQUE/PARAMS`: the ground truth's key (every
//! axis but technique and tunables, [`Config::truth_key`]) then the
//! technique and its tunables ([`params_label`]) or `preset=NAME`. Numbers
//! in keys go through [`num`], so the same value always gives the same key.

use crate::scene::desc::{LoadedScene, SceneDesc};
use crate::technique;
use serde::Deserialize;
use std::path::PathBuf;

/// The error figure the frontier trades against cost.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorMetric {
    /// Mean FLIP over the frame (every technique has one).
    #[default]
    FlipMean,
    /// p99 FLIP over the frame.
    FlipP99,
    /// p99 uv landing error in texels.
    UvP99Texels,
}

impl ErrorMetric {
    /// The snake_case name used in the sweep file and in the `error_metric` column.
    pub fn name(self) -> &'static str {
        match self {
            ErrorMetric::FlipMean => "flip_mean",
            ErrorMetric::FlipP99 => "flip_p99",
            ErrorMetric::UvP99Texels => "uv_p99_texels",
        }
    }
}

/// Tunables of one configuration, `(name, value)`.
pub type Params = Vec<(String, toml::Value)>;

/// Which part of the study a configuration belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Study {
    /// Part of the main sweep (every axis crossed).
    Main,
    /// Part of the size study (defaults, one view, several sizes).
    Size,
    /// Part of the crossover study (its candidates at each coverage).
    Crossover,
    /// Part of the auto check (a profile's candidates at held-out views).
    AutoCheck,
    /// Part of the claims study (defaults and grid points at one view).
    Claims,
}

impl Study {
    /// The name rows carry in `study`.
    pub fn word(self) -> &'static str {
        match self {
            Study::Main => "main",
            Study::Size => "size",
            Study::Crossover => "crossover",
            Study::AutoCheck => "auto_check",
            Study::Claims => "claims",
        }
    }
}

/// One measured configuration.
#[derive(Clone, Debug)]
pub struct Config {
    /// Stable key, `TRUTH_KEY/TECHNIQUE/PARAMS` with `PARAMS` the [`Config::params_label`] or
    /// `preset=NAME`; what `--resume` matches.
    pub key: String,
    /// Scene name (the entry's `name`, default the file stem).
    pub scene: String,
    /// Scene file path, resolved against the sweep file's folder.
    pub scene_path: PathBuf,
    /// Orbit-camera elevation in degrees (`None`: the scene's own view).
    pub elevation_deg: Option<f64>,
    /// Frame size `[width, height]`, pixels.
    pub size: [u32; 2],
    /// Multiplier of each material's own `height_scale` (1 = as written).
    pub height_scale_factor: f64,
    /// Whether the technique's self-shadowing is switched on (and the truth traced with shadows).
    pub shadows: bool,
    /// Registered technique name.
    pub technique: &'static str,
    /// Tunables set, sorted by name (empty: the technique's defaults).
    pub params: Vec<(String, toml::Value)>,
    /// Preset name when this configuration runs a peer preset.
    pub preset: Option<String>,
    /// Main sweep or size study.
    pub study: Study,
    /// `--set` overrides that resolve this configuration from the scene file.
    pub overrides: Vec<String>,
    /// A claims-study variant: its name (the `variant=NAME` of the params
    /// label) and the `--set` overrides applied to the render only, so the
    /// render is measured against the as-authored scene's truth (an 8-bit
    /// height map against the 16-bit relief's truth).
    pub variant: Option<(String, Vec<String>)>,
    /// Lower runs first when a cap thins the sweep.
    pub(super) priority: u8,
}

impl Config {
    /// The key of the ground truth this configuration is measured against:
    /// every axis except technique, tunables and presets.
    pub fn truth_key(&self) -> String {
        format!(
            "{}/{}/{}x{}/hs{}/{}",
            self.scene,
            elevation_label(self.elevation_deg),
            self.size[0],
            self.size[1],
            num(self.height_scale_factor),
            if self.shadows {
                "shadows-on"
            } else {
                "shadows-off"
            }
        )
    }

    /// The tunables as `a=1;b=2` (`default` when none are set), then
    /// `;variant=NAME` for a variant (`variant=NAME` alone at defaults).
    pub fn params_label(&self) -> String {
        match &self.variant {
            None => params_label(&self.params),
            Some((v, _)) if self.params.is_empty() => format!("variant={v}"),
            Some((v, _)) => format!("{};variant={v}", params_label(&self.params)),
        }
    }

    /// Loads the scene as this configuration renders it (its variant's
    /// overrides last).
    pub fn load(&self) -> Result<LoadedScene, crate::scene::desc::SceneError> {
        let mut all = self.overrides.clone();
        if let Some((_, more)) = &self.variant {
            all.extend(more.iter().cloned());
        }
        SceneDesc::load(&self.scene_path, &all, &technique::Catalog)
    }

    /// Loads the scene as its ground truth is traced: without the variant.
    pub fn load_truth(&self) -> Result<LoadedScene, crate::scene::desc::SceneError> {
        SceneDesc::load(&self.scene_path, &self.overrides, &technique::Catalog)
    }
}

/// Tunables as `a=1;b=2` in the given order, or `default` when empty; numbers formatted by [`num`].
pub fn params_label(params: &[(String, toml::Value)]) -> String {
    if params.is_empty() {
        "default".into()
    } else {
        params
            .iter()
            .map(|(k, v)| format!("{k}={}", value_label(v)))
            .collect::<Vec<_>>()
            .join(";")
    }
}

/// Elevation key segment: `e30` for 30 degrees, `e-scene` for the scene's own view.
pub fn elevation_label(e: Option<f64>) -> String {
    match e {
        Some(e) => format!("e{}", num(e)),
        None => "e-scene".into(),
    }
}

/// Numbers in keys: integers without a fraction, others in Rust's shortest
/// round-trip form, so the same value always gives the same key.
pub fn num(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

fn value_label(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(f) => num(*f),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}
