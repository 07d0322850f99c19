//! The plan: every decision about a scene, made before any GPU work.
//!
//! [`Plan::new`] reads the scene, the map headers (never their pixels) and
//! the device's limits, and decides: which height, albedo and derived maps
//! each material needs and the parameters of each precompute; the tunables
//! of each material, resolved once; every pipeline variant with its
//! specialization values and defines; each object's mesh density, chord
//! error and draw modes (from outside, or with the eye inside a plane's
//! relief shell the lowest level, the shell from behind and the side walls;
//! a plane with walls also its side walls from outside, or a displacement
//! technique's skirt);
//! the tessellation factors the TCS will choose (its CPU twin); the frame's
//! passes; the device workarounds in force; and the bytes of every upload.
//! It touches no Vulkan object, so `asperity render --explain --dry-run`
//! prints it without a device. The renderer ([`super::prepare`],
//! [`super::record`], [`super::submit`]) builds exactly what the plan names
//! and records what each item cost in a separate [`super::report::RenderReport`].
//!
//! The folder, in import order: `device` (the device's limits, the
//! workarounds), `types` (the plan's data), `requirements` (the memory and
//! features it asks of the device), `shell` (the eye and the relief's
//! shell and slab), `builder` (`Plan::new`, in steps), `explain`
//! (`--explain`).

// The device's limits and workarounds.
mod device;

// The plan's data.
mod types;

// The memory and features a plan asks of the device.
mod requirements;

// The eye and an object's relief shell and slab.
mod shell;

// `Plan::new`, in steps.
mod builder;

// `--explain`.
mod explain;

// The plan's vocabulary that modules before it share, at its old paths.
pub use crate::render::maps::{MapShape, NormalSource, height_texel_bytes};
pub use crate::render::options::TargetFormats;
pub use crate::render::report::{Upload, UploadKind};
pub use crate::render::tess::{default_density, object_density};

pub use builder::f32_uv_spacing;
pub use device::{DeviceLimits, LAVAPIPE_PATCH_SPLIT, PATCHES_PER_DRAW, Workaround};
pub use shell::{
    EyeInSlab, draws_skirt, draws_walls_outside, eye_in_slab, eye_inside_shell, object_model_view,
};
pub use types::{
    ALBEDO_MAP_DEFINE, AdaptiveCells, COST_COUNTERS_DEFINE, DOUBLE_SIDED_DEFINE, DRAW_MODES_DEFINE,
    DepthOnly, DrawMode, FRAGMENT_DEFINES, FRAME_UBO_HEAD_BYTES, HARDWARE_SAMPLING_DEFINE,
    HEIGHT_GATHER_DEFINE, MATERIAL_UBO_BYTES, MAX_FRAMES_IN_FLIGHT, OBJECT_UBO_BYTES,
    POW2_MAPS_DEFINE, PassKind, PipelineSet, Plan, PlannedInstance, PlannedMaterial, PlannedObject,
    PlannedPass, Variant, accumulation_words, object_block_item, slot_suffix, surface_kind,
};
