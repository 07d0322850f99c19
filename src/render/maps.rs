//! What the plan knows of a material's maps before any pixel is read: a
//! map's size and depth ([`MapShape`], from its header or generator) and
//! where a normal map comes from ([`NormalSource`]).

use crate::surface::{BitDepth, PngShape};
use serde::Serialize;

/// Where a material's normal map comes from, if its technique needs one.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum NormalSource {
    /// Derived from the height map (per reference Jacobian).
    Derived,
    /// Loaded from this tangent-space normal map PNG (resolved path).
    Loaded(std::path::PathBuf),
    /// Given as pixels (a scene built in code), `[width, height]`.
    Pixels([u32; 2]),
}

/// The size and depth of a map, from its header or its generator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct MapShape {
    /// Columns, in texels.
    pub width: u32,
    /// Rows, in texels.
    pub height: u32,
    /// 8 or 16.
    pub bits: u32,
    /// Channels in the file (1 for a generator).
    pub channels: u32,
}

impl MapShape {
    pub(crate) fn of(p: PngShape) -> MapShape {
        MapShape {
            width: p.width,
            height: p.height,
            bits: if p.bits == BitDepth::Eight { 8 } else { 16 },
            channels: p.channels as u32,
        }
    }

    /// How a texel of this map becomes one height (the loader's rule).
    pub fn height_rule(&self) -> &'static str {
        match self.channels {
            1 => "grey",
            2 => "grey, alpha ignored",
            _ => "luma 0.2126 R + 0.7152 G + 0.0722 B of the stored values, alpha ignored",
        }
    }

    /// `(width, height)` in texels.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }
}

/// Texel bytes of a height map in the format the renderer uploads it.
pub fn height_texel_bytes(shape: &MapShape) -> u64 {
    u64::from(shape.width) * u64::from(shape.height) * if shape.bits == 8 { 1 } else { 2 }
}
