//! From a scene to pixels, in phases: the [`plan`] (every decision, no GPU
//! work), [`prepare`] (the GPU resources the plan names; precomputes through
//! [`derived`]), [`record`] (a frame's draws into a given command buffer),
//! [`submit`] (the offscreen path: own targets, submit, wait, read back).
//! [`renderer::Renderer::render`] composes them; [`report`] holds what a
//! render did. The shading it shares with the CPU reference is
//! [`crate::lighting`].

pub mod auto;
pub mod derived;
pub mod host;
pub mod pipelines;
pub mod plan;
pub mod prepare;
pub mod record;
pub mod renderer;
pub mod report;
pub mod submit;
pub mod tess;
pub mod uniforms;
pub mod vdm;
pub mod vdm_build;
