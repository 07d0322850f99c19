//! From a scene to pixels: the plan, the GPU resources it names, pipelines,
//! frame recording and the analysis outputs.

pub mod plan;
pub mod uniforms;
