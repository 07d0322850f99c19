//! What the plan knows of the device (its limits) and the device-specific
//! workarounds it may apply.

use crate::gpu::AdapterInfo;
use crate::render::quad_diagonal::QuadDiagonal;
use serde::Serialize;

/// What the plan knows of the device: the limits its decisions use.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DeviceLimits {
    /// The device's name, or what was assumed without one.
    pub device: String,
    /// No device was created (`--dry-run`): these are lavapipe's limits.
    pub assumed: bool,
    /// `maxImageDimension2D`: the largest image side, in pixels.
    pub max_image_dimension_2d: u32,
    /// `maxTessellationGenerationLevel`: factors clamp here.
    pub max_tessellation_level: u32,
    /// The driver is Mesa's llvmpipe (lavapipe), by driver id.
    pub lavapipe: bool,
    /// `maxMemoryAllocationSize`: the largest single image or buffer, in bytes.
    pub max_memory_allocation_size: u64,
    /// The largest device-local heap, in bytes (`u64::MAX`: unknown).
    pub device_memory_bytes: u64,
    /// The diagonal the tessellator splits a level-1 quad patch along,
    /// probed on the device ([`crate::render::quad_diagonal`]) when
    /// prepare draws quad patches in error mode; `None` before or without.
    pub quad_diagonal: Option<QuadDiagonal>,
}

impl DeviceLimits {
    /// The limits of the device `info` describes.
    pub fn of(info: &AdapterInfo) -> DeviceLimits {
        DeviceLimits {
            device: info.name.clone(),
            assumed: false,
            max_image_dimension_2d: info.max_image_dimension_2d,
            max_tessellation_level: info.max_tessellation_generation_level,
            lavapipe: info.is_lavapipe,
            max_memory_allocation_size: info.max_memory_allocation_size,
            device_memory_bytes: info.device_local_heap_bytes,
            quad_diagonal: None,
        }
    }

    /// Lavapipe's limits (Mesa 22.3), for a plan made without a device.
    pub fn assumed_lavapipe() -> DeviceLimits {
        DeviceLimits {
            device: "none created (assumed: lavapipe's limits)".into(),
            assumed: true,
            max_image_dimension_2d: crate::limits::MAX_IMAGE_SIDE,
            max_tessellation_level: 64,
            lavapipe: true,
            max_memory_allocation_size: 1 << 31,
            device_memory_bytes: u64::MAX,
            quad_diagonal: None,
        }
    }
}

/// Patches per tessellated draw under the lavapipe workaround. lavapipe
/// (Mesa 22.3.6) drops and garbles tessellated primitives when one draw
/// emits many (bricks-plane at one segment per texel, 1.25 M of 1.49 M
/// triangles drawn, holes and stray triangles, in one draw; the
/// clipping-primitive count still moves by a few per 100 000 between 8 and
/// 2 patches per draw and is stable from 2 down to 1), and its cost per
/// triangle grows with the draw's size (level 32 on 128 patches at 64x64
/// pixels: 1.9 s in draws of 64 patches, 0.32 s in draws of 8, 0.09 s in
/// draws of 2). Small draws avoid both. The limit is in patches, not
/// triangles: grouping low-level patches up to two level-64 patches' worth
/// of triangles a draw (104 patches at fixed level 8 on bricks-plane) lost
/// 5 % of the clipping primitives (25 056 of 26 462) and saved no time at
/// 64x64. Other drivers draw all of an object's patches at once.
pub const PATCHES_PER_DRAW: u32 = 2;

/// A device-specific workaround the plan applies, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Workaround {
    /// Its stable name (`--explain` prints it).
    pub name: &'static str,
    /// What goes wrong without it, and what it does.
    pub why: &'static str,
}

/// The lavapipe tessellation workaround.
pub const LAVAPIPE_PATCH_SPLIT: Workaround = Workaround {
    name: "lavapipe-patch-split",
    why: "lavapipe drops tessellated primitives and slows down in large tessellated draws: tessellated objects are drawn 2 patches per draw",
};
