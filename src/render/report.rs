//! What a render did, apart from the plan it followed: what each item cost,
//! which shaders compiled and which came from the disk's shader cache, what
//! each pipeline's `VkPipelineCache` held, what was uploaded, and where each
//! precompute came from (built, memory cache, disk cache). An [`Upload`]
//! is one item put on the device: the plan lists those it expects, the
//! report those made.

use serde::Serialize;
use std::time::Duration;

/// What kind of device memory an upload filled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum UploadKind {
    /// A sampled texture; with `mips` the device adds a generated chain
    /// (about a third more memory than the bytes uploaded).
    Texture {
        /// A mip chain is generated on the device.
        mips: bool,
    },
    /// Vertex or index data.
    Buffer,
    /// A uniform buffer (frame, material, object constants).
    Uniform,
}

/// One item the renderer puts on the device, and its size.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Upload {
    /// What it is (`bricks-height`, `wall-object@1`, `frame`, ...).
    pub item: String,
    /// The kind of device memory it fills.
    #[serde(flatten)]
    pub kind: UploadKind,
    /// Bytes uploaded.
    pub bytes: u64,
}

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
    /// Shader files read from the disk's shader cache this render.
    pub from_cache: Vec<String>,
    /// Every shader file this render compiled or read from the disk cache,
    /// in order, and which ("compiled", "from the shader cache", or
    /// compiled because the cache's file was refused, and why).
    pub shaders: Vec<(String, String)>,
    /// Every pipeline this render built, and what the `VkPipelineCache`
    /// held before (or that there was none).
    pub pipelines: Vec<(String, String)>,
    /// The `VkPipelineCache`: what it started from, what it holds, whether
    /// it was saved (None: the renderer has none).
    pub pipeline_cache: Option<String>,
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
        if !self.shaders.is_empty() {
            s.push_str("  shaders:\n");
            for (shader, source) in &self.shaders {
                s.push_str(&format!("    {shader}: {source}\n"));
            }
        }
        if !self.pipelines.is_empty() {
            s.push_str("  pipelines:\n");
            for (pipeline, held) in &self.pipelines {
                s.push_str(&format!("    {pipeline}: {held}\n"));
            }
        }
        if let Some(c) = &self.pipeline_cache {
            s.push_str(&format!("  pipeline cache: {c}\n"));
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
