//! asperity: a Vulkan renderer and measurement lab for rough-surface techniques.

pub mod accuracy;
pub mod bench;
pub mod error;
pub mod gallery;
pub mod gpu;
pub mod io;
pub mod lighting;
pub mod metrics;
pub mod reference;
pub mod render;
pub mod scene;
pub mod selftest;
pub mod shader;
pub mod surface;
pub mod technique;

// The versions a host must match, re-exported.
pub use ash;
pub use glam;
pub use gpu_allocator;
pub use image;
