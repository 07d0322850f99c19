//! Height maps, their procedural generators, the measurement-mode sampler and
//! derived tangent-space normal maps.
//!
//! Every technique in asperity approximates one relief surface
//! `P' = P + s * (h(u, v) - z0) * n`, so everything here exists to make `h`
//! (and the maps derived from it) mean exactly the same thing on the CPU and
//! on the GPU.
//!
//! # Conventions
//! - Texel `(i, j)` is column `i`, row `j`; row 0 is the first row stored in
//!   the PNG. uv `(0, 0)` is the outer corner of texel `(0, 0)`, u grows along
//!   the columns and v grows *down* the rows (the bitangent B points along
//!   +v). Nothing is flipped anywhere, neither on load nor on upload.
//! - Texel centres lie at `((i + 0.5) / W, (j + 0.5) / H)`; the reconstruction
//!   between them is bilinear over four integer fetches with an
//!   [`AddressMode`] applied to the integer indices ([`sample`]), the same
//!   formula as `glsl/common/height.glsl`.
//! - Heights are UNORM: the stored integers are kept exactly and read as
//!   `v / 255` or `v / 65535`, as a `R8_UNORM` / `R16_UNORM` texture would.
//! - Derivatives are in per-uv units (`dh/du` over the whole map is `W` times
//!   the per-texel difference); world slopes need the height scale `s` and
//!   the world length per uv `|P_u|`, `|P_v|` of the base surface.

pub mod cone_map;
pub mod generators;
pub mod height_map;
pub mod maxmip;
pub mod normal_map;
pub mod sample;
pub mod tess_bound;
pub mod vdm;

pub use generators::{GeneratorDesc, MapSize};
pub use height_map::{BitDepth, HeightMap, MapError, PngShape, probe_png};
pub use normal_map::{NormalMap, NormalParams};
pub use sample::{AddressMode, TexelSource};
