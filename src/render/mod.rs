//! From a scene to pixels: the plan, the GPU resources it names, pipelines,
//! frame recording and the analysis outputs (the shading it shares with the
//! CPU reference is [`crate::lighting`]).

pub mod plan;
pub mod renderer;
pub mod tess;
pub mod uniforms;
pub mod vdm;
