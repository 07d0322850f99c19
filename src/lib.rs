//! asperity: a Vulkan renderer and measurement lab for rough-surface techniques.
//!
//! Every technique of the survey (per-vertex and per-pixel lighting, bump,
//! emboss and normal mapping, the parallax family, relief mapping, VDM and
//! true displacement by tessellation) on one definition of the relief
//! surface, each measured against an exact CPU ground truth. Scenes come
//! from TOML files ([`scene::desc::SceneDesc::load`]) or from code
//! ([`scene::build::SceneBuilder`]); frames render offscreen
//! ([`render::renderer::Renderer::render`]) or into a host engine's own
//! command buffers ([`render::host`]).
//!
//! A plane with a generated brick map, drawn with parallax occlusion
//! mapping and with normal mapping, each measured against the truth:
//!
//! ```
//! use asperity::accuracy::{measure, AccuracyOptions};
//! use asperity::gpu::{Context, ContextDesc};
//! use asperity::render::renderer::Renderer;
//! use asperity::scene::build::{Material, Object, SceneBuilder};
//! use asperity::shader::ShaderCompiler;
//! use asperity::surface::generators::{Bricks, GeneratorDesc, MapSize};
//!
//! let ctx = Context::new(&ContextDesc { validation: true, ..Default::default() })?;
//! let renderer = Renderer::new(ctx.clone(), ShaderCompiler::from_env()?);
//! let mut p99 = Vec::new();
//! for technique in ["pom", "normal"] {
//!     let scene = SceneBuilder::new()
//!         .image_size(128, 128)
//!         .orbit(30.0, 20.0, 2.6)
//!         .material(
//!             "bricks",
//!             Material::new(technique)
//!                 .generated(GeneratorDesc::Bricks(Bricks { size: MapSize::square(128), ..Default::default() }))
//!                 .height_scale(0.04),
//!         )
//!         .object(Object::plane(2.0, 2.0).material("bricks"))
//!         .build(&asperity::technique::Catalog)?;
//!     let options = AccuracyOptions { timed_frames: 3, ..Default::default() };
//!     let a = measure(&renderer, &scene, &options)?;
//!     let uv = a.report.uv_error_texels.p99.expect("pixels were compared");
//!     let ms = a.render.timing.median_gpu_ms().unwrap_or(f64::NAN);
//!     println!("{technique}: uv error p99 {uv:.3} texels, {ms:.2} ms GPU");
//!     p99.push(uv);
//! }
//! // Normal mapping never moves the uv; pom finds the relief.
//! assert!(p99[0] < 1.0 && p99[1] > 2.0 * p99[0], "{p99:?}");
//! assert_eq!(ctx.validation_report().errors, 0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Cargo features (default: `cli`, which turns on every other but
//! `shaderc-from-source`): with `default-features = false` the crate is the
//! renderer alone (ash, glam, gpu-allocator, image, shaderc, the scene
//! format). `metrics` adds the image and geometric metrics (nv-flip,
//! image-compare), `reference` the CPU ground truth and `accuracy` (with
//! `metrics` and `parallel`),
//! `bench` the sweeps and their plots (plotters), `parallel` a VDM table
//! build on every core (rayon; sequential without it, same table), `cli`
//! the `asperity` binary (clap, anyhow). `shaderc-from-source` builds
//! shaderc from source instead of linking Debian 12's static archives.

#![warn(missing_docs)]

#[cfg(all(feature = "metrics", feature = "reference"))]
pub mod accuracy;
#[cfg(feature = "bench")]
pub mod bench;
pub mod budget;
pub mod error;
pub mod gallery;
pub mod gpu;
pub mod io;
pub mod lighting;
pub mod limits;
#[cfg(feature = "metrics")]
pub mod metrics;
#[cfg(feature = "reference")]
pub mod reference;
pub mod render;
pub mod resources;
pub mod scene;
pub mod selftest;
pub mod shader;
pub mod surface;
pub mod technique;
#[cfg(feature = "viewer")]
pub mod viewer;

// The versions a host must match, re-exported.
pub use ash;
pub use glam;
pub use gpu_allocator;
pub use image;

/// The host path in one `use asperity::prelude::*;`: a context on the
/// host's device, the renderer and shader compiler, a scene from a file or
/// from code, the host target and frame inputs, `Retired`, the host's own
/// meshes and textures (`HostResources`, `MeshBase` for the CPU copy); and
/// the versions of `ash` (with `vk`), `glam` (with `Mat4`, `Vec3`) and
/// `gpu_allocator` (with the allocator types a host makes its memory with)
/// the host must build against.
pub mod prelude {
    pub use crate::gpu::{Context, ContextDesc, ExternalDevice, RequiredFeatures};
    pub use crate::render::error::RenderError;
    pub use crate::render::host::{
        ColorOutput, FrameInputs, HostDiagnostics, HostPass, HostScene, HostTarget, HostViewport,
        Retired,
    };
    pub use crate::render::host_depth::{HostDepthTarget, directional_shadow_camera};
    pub use crate::render::host_mesh::{
        HostAttribute, HostIndexType, HostMaps, HostMesh, HostResources, HostTexture,
        HostVertexBuffer, HostVertexLayout,
    };
    pub use crate::render::host_shading::{HOST_SET, HostHook, HostShading};
    pub use crate::render::host_world::{FrameWorld, MAX_FRAME_LIGHTS, ObjectId};
    pub use crate::render::renderer::Renderer;
    pub use crate::scene::build::{Material, Object, SceneBuilder};
    pub use crate::scene::desc::{LightDesc, LoadedScene, SceneDesc};
    pub use crate::scene::gltf::MeshBase;
    pub use crate::shader::ShaderCompiler;
    pub use crate::technique::Catalog;
    pub use ash::{self, vk};
    pub use glam::{self, Mat4, Vec3};
    pub use gpu_allocator::{
        self, MemoryLocation,
        vulkan::{
            Allocation, AllocationCreateDesc, AllocationScheme, Allocator, AllocatorCreateDesc,
        },
    };
}
