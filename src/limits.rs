//! The limits the library and the CLI share, each named once: an image
//! side, timed frames, VDM curvature samples. A check that enforces one of
//! them, and every message that states it, reads the constant here.

/// Largest side of any image asperity reads or renders, in texels or
/// pixels: height, normal and albedo maps, frames, sweep frame sizes. A
/// 16384² 16-bit map is already 512 MiB; anything larger is refused before
/// its pixels are decoded. It is also the 2D image limit assumed for a plan
/// made without a device (lavapipe's).
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// Most timed frames of one command or one sweep configuration
/// (`render --frames`, `accuracy --timed`, a sweep's `timed_frames`).
pub const MAX_TIMED_FRAMES: u32 = 1000;

/// Most curvature samples (layers) of a VDM table
/// (`VdmParams::validate`, `asperity vdm build --curvatures`).
pub const MAX_CURVATURE_SAMPLES: u32 = 64;
