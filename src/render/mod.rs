//! From a scene to pixels, in phases: the [`plan`] (every decision, no GPU
//! work), [`prepare`] (the GPU resources the plan names; precomputes through
//! [`derived`]), [`record`] (a frame's draws into a given command buffer),
//! [`submit`] (the offscreen path: own targets, submit, wait, read back).
//! [`renderer::Renderer::render`] composes them; [`report`] holds what a
//! render did. The shading it shares with the CPU reference is
//! [`crate::lighting`].
//!
//! The modules are declared in their import order: each names only modules
//! above it (leaves first), and none names an item of this file.

// Why a render failed (the one error of every phase).
pub mod error;

// The diagonal the device's tessellator splits a level-1 quad patch along.
pub mod quad_diagonal;

// The colour target's format; the exact sRGB encode and decode on the CPU.
pub mod color;

// How to render, and the attachments the pipelines are built for.
pub mod options;

// What a render did (costs, compiles, uploads, precompute sources).
pub mod report;

// The uploader every texture and buffer reaches the device through.
pub mod upload;

// The std140 blocks, and the scene's lights in view space.
pub mod uniforms;

// `technique = "auto"`: the choice made before the plan.
pub mod auto;

// A map's shape from its header; where a normal map comes from.
pub mod maps;

// The VDM table's plan, caches and uniforms.
pub mod vdm;

// Mesh densities, patch grids, the tessellation twin and error bound.
pub mod tess;

// An imported mesh's uv frames in uv space, for a march that follows its uv.
pub mod uv_frames;

// Every derived-map kind: its plan, build, bindings and uniforms.
pub mod derived;

// Every decision, before any GPU work.
pub mod plan;

// A host's own meshes and maps: their descriptions, checks and the plan's
// share of them.
pub mod host_mesh;

// Pipelines from the plan's variants, cached per renderer.
pub mod pipelines;

// The GPU resources the plan names.
pub mod prepare;

// A frame's draws into a given command buffer.
pub mod record;

// The offscreen path: own targets, submit, wait, read back, timings.
pub mod submit;

// `Renderer`: plan, prepare and submit composed.
pub mod renderer;

// What a host engine draws into: formats, pass kind, colour output, slots.
pub mod host_target;
// A host frame's world: objects placed and lights given per frame.
pub mod host_world;

// Recording into a host engine's frame.
pub mod host;
// A host's depth-only pass: shadow maps and depth prepasses.
pub mod host_depth;

// The host's shading hook, its descriptor set and G-buffer outputs.
pub mod host_shading;

// A VDM table built from a height map or a scene's material, as
// `asperity vdm build` does (the CLI prints; this returns the data).
pub mod vdm_build;
