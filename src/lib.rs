//! asperity: a Vulkan renderer and measurement lab for rough-surface techniques.

pub mod surface;
