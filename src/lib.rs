//! asperity: a Vulkan renderer and measurement lab for rough-surface techniques.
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

pub use ash;
pub use glam;
pub use gpu_allocator;

#[cfg(all(feature = "metrics", feature = "reference"))]
pub mod accuracy;
#[cfg(feature = "bench")]
pub mod bench;
pub mod error;
pub mod gallery;
pub mod gpu;
pub mod io;
pub mod lighting;
#[cfg(feature = "metrics")]
pub mod metrics;
#[cfg(feature = "reference")]
pub mod reference;
pub mod render;
pub mod scene;
pub mod selftest;
pub mod shader;
pub mod surface;
pub mod technique;
