//! From a scene to pixels: the plan, the GPU resources it names, pipelines,
//! frame recording, the analysis outputs, and the shading shared with the
//! CPU reference.

pub mod lighting;
pub mod plan;
pub mod renderer;
pub mod tess;
pub mod uniforms;
pub mod vdm;
