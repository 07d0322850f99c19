//! What a render did, apart from the plan it followed: what each item cost,
//! which shaders compiled (cache misses), what was uploaded, and where each
//! precompute came from (built, memory cache, disk cache).

use crate::render::plan::{Upload, UploadKind};
use serde::Serialize;
use std::time::Duration;

/// What one item cost when the renderer built it.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Cost {
    /// What was built, e.g. a shader, map or pipeline name.
    pub item: String,
    /// Wall time it took, milliseconds.
    pub millis: f64,
}

/// What a render did besides following its plan; printed after the plan by `--explain`.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RenderReport {
    /// Shader compiles, maps, precomputes, meshes, pipelines, uploads.
    pub costs: Vec<Cost>,
    /// Shader files compiled this render (cache misses).
    pub compiled: Vec<String>,
    /// Every texture and buffer uploaded, in bytes, as it happened (the
    /// renderer checks it against the plan's).
    pub uploads: Vec<Upload>,
    /// One line per precompute: its source and quality.
    pub precomputes: Vec<String>,
}

impl RenderReport {
    /// Adds the cost `took` of `item`.
    pub fn record(&mut self, item: impl Into<String>, took: Duration) {
        self.costs.push(Cost {
            item: item.into(),
            millis: took.as_secs_f64() * 1e3,
        });
    }

    /// Adds an upload of `bytes` bytes of `item`.
    pub fn record_upload(&mut self, item: impl Into<String>, kind: UploadKind, bytes: u64) {
        self.uploads.push(Upload {
            item: item.into(),
            kind,
            bytes,
        });
    }

    /// The human-readable report (after the plan in `--explain`).
    pub fn explain(&self) -> String {
        let mut s = String::from("render report:\n");
        if !self.precomputes.is_empty() {
            s.push_str("  precomputes:\n");
            for p in &self.precomputes {
                s.push_str(&format!("    {p}\n"));
            }
        }
        if !self.compiled.is_empty() {
            s.push_str("  compiled:\n");
            for c in &self.compiled {
                s.push_str(&format!("    {c}\n"));
            }
        }
        if !self.costs.is_empty() {
            s.push_str("  costs:\n");
            for c in &self.costs {
                s.push_str(&format!("    {:<48} {:>9.2} ms\n", c.item, c.millis));
            }
        }
        s
    }
}
