//! View-dependent displacement mapping (Wang et al. 2003), part 1: the 5D
//! table `d(x, y, θ, φ, c)`, computed exactly from the height map, its
//! compression by a randomised truncated SVD, a GPU-ready layout of the
//! factors and a disk cache.
//!
//! # Conventions (the renderer and the ground truth depend on them)
//! - **Units.** `x`, `y` and `d` are in texels of the height map the table
//!   was built from. The height scale `s` (world units) becomes
//!   `S = s / world_per_texel` texels, with `world_per_texel` the local world
//!   size of a texel (for a scene surface
//!   [`crate::scene::vdm::world_per_texel`]: the square root of the world
//!   area per texel). Curvature is in texel units,
//!   `c_tex = c_world · world_per_texel`, positive for a surface convex
//!   with respect to its outward normal (a sphere of radius r: `+1/r`).
//! - **Entry.** `(x, y)` is the texel centre of column `x`, row `y`
//!   (uv `((x + 0.5) / W, (y + 0.5) / H)`). The ray starts on the
//!   *reference surface* at that point — the level `h = 1`, the top of the
//!   shell that per-pixel techniques rasterise (the base polygon itself for
//!   the default `z0 = 1`; for `z0 < 1` the shell pushed out by
//!   `s (1 - z0)`) — and travels into the relief at polar angle `θ` from the
//!   inward normal, `θ ∈ [0, π/2)`, towards the tangent-plane azimuth `φ`
//!   measured in uv from `+u` (`T`) towards `+v` (`B`). That is the
//!   direction of `-V`, the ray's travel, not of the view vector: a renderer
//!   with the view vector `V` (towards the eye) in texel-unit tangent
//!   coordinates uses `θ = acos(V_z / |V|)`, `φ = atan2(-V_y, -V_x)`
//!   ([`direction_angles`] of `-V`). In texel coordinates the ray is
//!   `t (sinθ cosφ, sinθ sinφ, -cosθ)`.
//! - **Relief.** The relief is `h` reconstructed exactly as
//!   [`crate::surface::sample::sample_bilinear`] does (bilinear between texel
//!   centres, the address mode on integer indices), at depth `S (1 - h)`
//!   below the reference surface. Rays wrap by the address mode.
//! - **Curvature (the paper's local model).** The reference surface is bent
//!   along the view direction only: in the plane spanned by the normal and
//!   the ray it is the circle of curvature `c` through the entry point
//!   (centre at `-1/c` along the normal), and a point at arc length `σ`
//!   along it lies over uv texel position `(x, y) + σ (cos φ, sin φ)`; the
//!   relief is at radial depth `S (1 - h)` below the circle. Over a convex
//!   surface a ray that misses the relief comes back out through the
//!   reference surface after the chord `2 cosθ / c`: **no hit**. Over a
//!   plane or a concave surface every ray with `θ < π/2` hits.
//! - **Sampling.** `θ_i = (i + 0.5) (π/2) / Nθ`, `φ_j = (j + 0.5) 2π / Nφ`
//!   (texel centres of a texture over `θ / (π/2)`, clamped, and `φ / 2π`,
//!   repeated); curvatures `c_k = (k - k0) Δ` ([`CurvatureRange`]), so
//!   `c = 0` is a sample exactly.
//!
//! # Exact entries
//! At `c = 0` the uv path is a straight line and the relief along it a
//! quadratic in each cell between texel centres: the cells are walked in
//! order from the first depth that can touch the highest texel to the
//! depth of the lowest, each solved with the stable quadratic the ground
//! truth's plane tracer uses (`surface::sample::smallest_root`). For
//! `c ≠ 0` the uv path is the same line parameterised by the arc length
//! `σ(t)`; cells are crossed at known `σ`, and in each the gap
//! `η(t) + S (1 - h)` is bracketed by its endpoints and interior minimum,
//! then refined by Newton steps kept inside the bracket. The max-view-angle
//! map (MVM) stores, per `(x, y, φ, c)`, the largest `θ` that still hits:
//! `π/2` for `c <= 0`; otherwise bisection (12 halvings) between the
//! largest hitting θ sample and the next sample (or `π/2`).
//!
//! # Compression
//! The table is the matrix `A` with one row per texel (`y W + x`) and one
//! column per `(c_k, θ_i, φ_j)` (`(k Nθ + i) Nφ + j`). Misses are first
//! filled with the **chord extrapolation**: the distance `2 cosθ / c` at
//! which the ray leaves the shell, so the filled function stays continuous
//! across the silhouette (a hit close to the boundary lands near the end of
//! that chord) and bounded. `A` is factorised by a randomised truncated SVD
//! (rank `k`, 10 oversampling columns, two power iterations, f64 thin
//! blocks, f32 matrix never copied), `A ≈ W Eᵀ`; the MVM matrix (rows
//! texels, columns `(c_k, φ_j)`) likewise with `k_mvm` factors. The factors
//! are kept in f32 ([`Compressed`]) and packed to RGBA16F textures for the
//! GPU ([`GpuLayout`]).

pub mod layout;
pub(crate) mod par;
mod svd;
#[cfg(test)]
mod tests;
mod trace;

use std::f64::consts::{FRAC_PI_2, TAU};
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DVec3;
use par::*;
use serde::{Deserialize, Serialize};

pub use layout::{GpuLayout, TextureArray};
pub use trace::Tracer;

use crate::io::{ContentHash, Progress, ProgressSink, StepCounter};
use crate::surface::height_map::{BitDepth, HeightMap};
use crate::surface::sample::AddressMode;

/// Bump when the table's definition or the file format changes: old cache
/// entries stop matching.
pub const VDM_VERSION: u32 = 1;
/// The largest number of eigen-functions (four RGBA16F layers).
pub const MAX_K: u32 = 16;
/// The deepest slab a table may have, `S` in texels: a ray crosses about
/// `S tan θ` cells, so the build's time grows with it (`vdm build
/// --texel-size 1e-308` ran for over 400 s on a 16x16 table before this
/// bound). 64 times the renderer's own limit of 16.
pub const MAX_SCALE_TEXELS: f64 = 1024.0;

/// The largest table, in entries (1 GiB of f32 while it is built).
pub const MAX_ENTRIES: u64 = 1 << 28;
/// Oversampling columns and power iterations of the randomised SVD.
pub const OVERSAMPLE: usize = 10;
/// Power iterations of the randomised SVD (each sharpens the spectrum by one more pass over `A
/// Aᵀ`).
pub const POWER_ITERATIONS: usize = 2;
/// Halvings of the max-view-angle bisection.
const MVM_BISECTIONS: u32 = 12;
/// A table file: this magic, the SHA-256 of the rest, then the rest (the
/// JSON header's length and the header, the factors). Format 2 added the
/// checksum.
const MAGIC: &[u8; 8] = b"ASPVDM\0\x02";
/// The magic of format 1, which had no checksum.
const MAGIC_1: &[u8; 8] = b"ASPVDM\0\x01";
/// The magic and the digest.
const HEADER_BYTES: usize = 8 + 32;

/// Bad parameters, or a file that is not a table.
#[derive(Debug, thiserror::Error)]
pub enum VdmError {
    /// A parameter is out of range ([`VdmParams::validate`]).
    #[error("`{key}` = {value}: allowed {allowed}")]
    InvalidParameter {
        /// The parameter's name, e.g. `"theta_samples"`.
        key: String,
        /// The rejected value, as written.
        value: String,
        /// What would have been accepted.
        allowed: String,
    },
    /// A table file could not be read (missing, not a regular file, or over the input size limit).
    #[error(transparent)]
    Read(#[from] crate::io::InputError),
    /// A table file could not be written to the cache.
    #[error(transparent)]
    Write(#[from] crate::io::OutputError),
    /// The file is not a table this build reads (bad magic, truncated or invalid header,
    /// other version, or factor and payload sizes that disagree with it).
    #[error("{path}: not a VDM table ({reason})")]
    Corrupt {
        /// The file that was read.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}

/// A parameter out of range is the caller's; a cache file that cannot be
/// read or written is not.
impl crate::error::UserFault for VdmError {
    fn is_user_error(&self) -> bool {
        match self {
            VdmError::InvalidParameter { .. } => true,
            VdmError::Write(e) => crate::error::UserFault::is_user_error(e),
            _ => false,
        }
    }
}

fn invalid(key: &str, value: impl std::fmt::Display, allowed: &str) -> VdmError {
    VdmError::InvalidParameter {
        key: key.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

/// The curvature samples `c_k = (k - zero_index) step`, `k in 0..count`
/// (texel units): 0 is always a sample, exactly.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvatureRange {
    /// Number of curvature samples (layers), `1..=64`.
    pub count: u32,
    /// Index `k0` of the sample at exactly `c = 0`; less than `count`.
    pub zero_index: u32,
    /// Spacing `Δ` between samples in texel units (1/texel); 0 only for a single layer.
    pub step: f64,
}

impl CurvatureRange {
    /// One layer, `c = 0` (planes).
    pub fn zero() -> CurvatureRange {
        CurvatureRange {
            count: 1,
            zero_index: 0,
            step: 0.0,
        }
    }

    /// The grid of `count` samples with the smallest step that covers
    /// `[lo, hi]` (texel units; widened to contain 0) with 0 on a sample.
    /// With three or more samples at least one lies on each side of 0, so
    /// a curvature near 0 is always bracketed. Two samples cannot cover
    /// both signs: they take 0 and the wider side (the shader clamps the
    /// other side to 0). `count <= 1` or `lo = hi = 0` gives
    /// [`CurvatureRange::zero`].
    pub fn covering(lo: f64, hi: f64, count: u32) -> CurvatureRange {
        let (lo, hi) = (lo.min(0.0), hi.max(0.0));
        if count <= 1 || !(lo.is_finite() && hi.is_finite()) || (lo == 0.0 && hi == 0.0) {
            return CurvatureRange::zero();
        }
        if count == 2 {
            return if hi >= -lo {
                CurvatureRange {
                    count,
                    zero_index: 0,
                    step: hi,
                }
            } else {
                CurvatureRange {
                    count,
                    zero_index: 1,
                    step: -lo,
                }
            };
        }
        let n = count - 1;
        let candidates = if count >= 3 { 1..n } else { 0..count };
        let step_for = |z: u32| {
            let up = if n > z {
                hi / f64::from(n - z)
            } else if hi > 0.0 {
                f64::INFINITY
            } else {
                0.0
            };
            let down = if z > 0 {
                -lo / f64::from(z)
            } else if lo < 0.0 {
                f64::INFINITY
            } else {
                0.0
            };
            up.max(down)
        };
        let zero_index = candidates
            .min_by(|&a, &b| step_for(a).total_cmp(&step_for(b)).then(a.cmp(&b)))
            .unwrap_or(0);
        CurvatureRange {
            count,
            zero_index,
            step: step_for(zero_index),
        }
    }

    /// `c_k`.
    pub fn value(&self, k: u32) -> f64 {
        (f64::from(k) - f64::from(self.zero_index)) * self.step
    }

    /// Every sample `c_k`, `k in 0..count`, in texel units.
    pub fn values(&self) -> Vec<f64> {
        (0..self.count).map(|k| self.value(k)).collect()
    }

    /// The smallest sample, `c_0` (at most 0).
    pub fn min(&self) -> f64 {
        self.value(0)
    }

    /// The largest sample, `c_{count-1}` (at least 0).
    pub fn max(&self) -> f64 {
        self.value(self.count.saturating_sub(1))
    }

    /// The two layers around `c` and the weight of the second, clamped to
    /// the range: `value = lerp(layer c0, layer c1, f)`.
    pub fn locate(&self, c: f64) -> (u32, u32, f64) {
        if self.count <= 1 || self.step <= 0.0 {
            return (0, 0, 0.0);
        }
        let x = (c / self.step + f64::from(self.zero_index)).clamp(0.0, f64::from(self.count - 1));
        let c0 = (x.floor() as u32).min(self.count - 2);
        (c0, c0 + 1, x - f64::from(c0))
    }
}

/// `(θ, φ)` of a ray direction given in texel-unit tangent coordinates
/// (`x` along `+u`, `y` along `+v`, `z` along the outward normal; need not
/// be unit): `θ = acos(-z / |dir|)`, `φ = atan2(y, x)` in `[0, 2π)`.
pub fn direction_angles(dir: DVec3) -> (f64, f64) {
    let n = dir.length();
    let theta = (-dir.z / n).clamp(-1.0, 1.0).acos();
    let phi = dir.y.atan2(dir.x).rem_euclid(TAU);
    (theta, phi)
}

/// Everything the table depends on besides the height map.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VdmParams {
    /// `s`, world units.
    pub height_scale: f64,
    /// World length of one texel of the map the table is built from.
    pub world_per_texel: f64,
    /// Address mode of the height map: how rays wrap or clamp at its edges.
    pub address: AddressMode,
    /// `Nθ`, `Nφ`.
    pub theta_samples: u32,
    /// `Nφ`, azimuth samples over `[0, 2π)`, `1..=256`.
    pub phi_samples: u32,
    /// The curvature samples, in texel units.
    pub curvatures: CurvatureRange,
    /// Eigen-functions of the depth and of the max-view-angle map, each
    /// `1..=16`.
    pub k: u32,
    /// Eigen-functions (rank) of the max-view-angle map, `1..=16`.
    pub k_mvm: u32,
}

impl VdmParams {
    /// The paper's sampling (32 φ x 8 θ; curvatures to be set), `k = 8`,
    /// `k_mvm = 4`, repeat addressing.
    pub fn new(height_scale: f64, world_per_texel: f64) -> VdmParams {
        VdmParams {
            height_scale,
            world_per_texel,
            address: AddressMode::Repeat,
            theta_samples: 8,
            phi_samples: 32,
            curvatures: CurvatureRange::zero(),
            k: 8,
            k_mvm: 4,
        }
    }

    /// `S = s / world_per_texel`, texels.
    pub fn scale_texels(&self) -> f64 {
        self.height_scale / self.world_per_texel
    }

    /// Refuses a slab deeper than [`MAX_SCALE_TEXELS`] (or not finite), for
    /// a table built on request (`vdm build`), whose time grows with it.
    /// The renderer's own tables downsample to S <= 16 where the map allows
    /// and march what is left.
    pub fn check_scale_texels(&self) -> Result<(), VdmError> {
        let depth = self.scale_texels();
        if !(depth.is_finite() && depth <= MAX_SCALE_TEXELS) {
            return Err(invalid(
                "S (height_scale / world_per_texel)",
                format!("{depth:e} texels"),
                &format!(
                    "at most {MAX_SCALE_TEXELS} texels (the slab's depth in texels of the table's grid; lower the height scale or raise the texel size)"
                ),
            ));
        }
        Ok(())
    }

    /// `θ_i = (i + 0.5) (π/2) / Nθ`, radians from the inward normal.
    pub fn theta(&self, i: u32) -> f64 {
        (f64::from(i) + 0.5) * FRAC_PI_2 / f64::from(self.theta_samples)
    }

    /// `φ_j = (j + 0.5) 2π / Nφ`, radians from `+u` towards `+v`.
    pub fn phi(&self, j: u32) -> f64 {
        (f64::from(j) + 0.5) * TAU / f64::from(self.phi_samples)
    }

    /// Columns of the depth matrix: `Nc Nθ Nφ`.
    pub fn columns(&self) -> usize {
        self.curvatures.count as usize * self.theta_samples as usize * self.phi_samples as usize
    }

    /// Columns of the MVM matrix: `Nc Nφ`.
    pub fn mvm_columns(&self) -> usize {
        self.curvatures.count as usize * self.phi_samples as usize
    }

    /// Refuses anything that cannot be built for a `width x height` map.
    pub fn validate(&self, width: u32, height: u32) -> Result<(), VdmError> {
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(key, v, "a finite number > 0"))
            }
        };
        if !(self.height_scale.is_finite() && self.height_scale >= 0.0) {
            return Err(invalid(
                "height_scale",
                self.height_scale,
                "a finite number >= 0",
            ));
        }
        positive("world_per_texel", self.world_per_texel)?;
        let count = |key: &str, v: u32, hi: u32| {
            if (1..=hi).contains(&v) {
                Ok(())
            } else {
                Err(invalid(key, v, &format!("an integer in 1..={hi}")))
            }
        };
        count("theta_samples", self.theta_samples, 64)?;
        count("phi_samples", self.phi_samples, 256)?;
        count(
            "curvatures",
            self.curvatures.count,
            crate::limits::MAX_CURVATURE_SAMPLES,
        )?;
        count("k", self.k, MAX_K)?;
        count("k_mvm", self.k_mvm, MAX_K)?;
        let cr = self.curvatures;
        if cr.zero_index >= cr.count
            || !(cr.step.is_finite() && cr.step >= 0.0)
            || (cr.count > 1 && cr.step == 0.0)
        {
            return Err(invalid(
                "curvatures",
                format!("{cr:?}"),
                "zero_index < count and a finite step > 0 (0 for one layer)",
            ));
        }
        let rows = u64::from(width) * u64::from(height);
        let entries = rows * self.columns() as u64;
        if entries > MAX_ENTRIES {
            return Err(invalid(
                "entries",
                entries,
                &format!("at most {MAX_ENTRIES} (texels x directions x curvatures)"),
            ));
        }
        let rank = rows.min(self.columns() as u64);
        if u64::from(self.k) > rank {
            return Err(invalid(
                "k",
                self.k,
                &format!("at most {rank} for this table"),
            ));
        }
        let rank = rows.min(self.mvm_columns() as u64);
        if u64::from(self.k_mvm) > rank {
            return Err(invalid(
                "k_mvm",
                self.k_mvm,
                &format!("at most {rank} for this table"),
            ));
        }
        let bend = self.scale_texels() * cr.min().abs().max(cr.max().abs());
        if bend >= 0.5 {
            return Err(invalid(
                "curvatures",
                format!("S |c| = {bend:.3}"),
                "a shell thinner than half the radius of curvature (S |c| < 0.5)",
            ));
        }
        Ok(())
    }
}

/// The exact table: per texel row, the signed depth of every column
/// (negative: a miss, holding minus the chord fill) and the max-view angle
/// of every `(c, φ)`.
#[derive(Clone, Debug)]
pub struct RawTable {
    /// Height-map width in texels (the table's row count is `width * height`).
    pub width: u32,
    /// Height-map height in texels.
    pub height: u32,
    /// The parameters the table was computed with.
    pub params: VdmParams,
    depth: Vec<f32>,
    mvm: Vec<f32>,
}

impl RawTable {
    /// Computes every entry exactly (rayon over texels, deterministic);
    /// `progress` gets the stage `vdm: tracing`, counted in texels.
    pub fn compute(
        map: &HeightMap,
        params: &VdmParams,
        progress: Option<&dyn Progress>,
    ) -> Result<RawTable, VdmError> {
        params.validate(map.width(), map.height())?;
        let tracer = Tracer::new(map, params.address, params.scale_texels());
        let (nt, np) = (params.theta_samples, params.phi_samples);
        let curv = params.curvatures.values();
        let thetas: Vec<f64> = (0..nt).map(|i| params.theta(i)).collect();
        let phis: Vec<f64> = (0..np).map(|j| params.phi(j)).collect();
        let dirs: Vec<trace::Dir> = thetas
            .iter()
            .flat_map(|&t| phis.iter().map(move |&p| trace::Dir::new(t, p)))
            .collect();
        let (cols, mcols) = (params.columns(), params.mvm_columns());
        let rows = map.width() as usize * map.height() as usize;
        let mut depth = vec![0.0f32; rows * cols];
        let mut mvm = vec![0.0f32; rows * mcols];
        let counter = StepCounter::start(progress, "vdm: tracing", rows as u64, "texels");
        let width = map.width() as usize;
        let h_min = map.texels().iter().copied().min().unwrap_or(0);
        let fill_flat =
            params.scale_texels() * (1.0 - f64::from(h_min) / f64::from(map.bits().max_value()));
        depth
            .par_chunks_mut(cols)
            .zip(mvm.par_chunks_mut(mcols))
            .enumerate()
            .for_each(|(r, (row, mrow))| {
                let (x, y) = ((r % width) as f64, (r / width) as f64);
                for (k, &c) in curv.iter().enumerate() {
                    for (n, dir) in dirs.iter().enumerate() {
                        let col = k * dirs.len() + n;
                        row[col] = match tracer.depth_dir(x, y, *dir, c) {
                            Some(d) => d as f32,
                            // The chord fill (see the module docs); `c <= 0` misses
                            // only a walk cut short at grazing, filled with the
                            // depth of the lowest texel along the straight ray.
                            None if c > 0.0 => -(2.0 * thetas[n / np as usize].cos() / c) as f32,
                            None => -(fill_flat / thetas[n / np as usize].cos()) as f32,
                        };
                    }
                    for (j, &phi) in phis.iter().enumerate() {
                        let hit = |i: usize| row[k * dirs.len() + i * np as usize + j] >= 0.0;
                        mrow[k * np as usize + j] = if c <= 0.0 {
                            FRAC_PI_2 as f32
                        } else {
                            let last = (0..nt as usize).rev().find(|&i| hit(i));
                            let (lo, hi) = match last {
                                Some(i) if i + 1 < nt as usize => (thetas[i], thetas[i + 1]),
                                Some(i) => (thetas[i], FRAC_PI_2),
                                None => (0.0, thetas[0]),
                            };
                            if hi == FRAC_PI_2 && tracer.depth(x, y, hi, phi, c).is_some() {
                                FRAC_PI_2 as f32
                            } else {
                                tracer.max_view_angle((x, y), phi, c, (lo, hi), MVM_BISECTIONS)
                                    as f32
                            }
                        };
                    }
                }
                counter.step();
            });
        Ok(RawTable {
            width: map.width(),
            height: map.height(),
            params: *params,
            depth,
            mvm,
        })
    }

    fn column(&self, ti: u32, pj: u32, ck: u32) -> usize {
        let p = &self.params;
        ((ck * p.theta_samples + ti) * p.phi_samples + pj) as usize
    }

    fn row(&self, x: u32, y: u32) -> usize {
        (y * self.width + x) as usize
    }

    /// The exact depth of entry `(x, y, θ_ti, φ_pj, c_ck)`, `None` for a miss.
    pub fn depth(&self, x: u32, y: u32, ti: u32, pj: u32, ck: u32) -> Option<f32> {
        let v = self.depth[self.row(x, y) * self.params.columns() + self.column(ti, pj, ck)];
        (v >= 0.0).then_some(v)
    }

    /// The factorised value: the depth, or the chord fill of a miss.
    pub fn filled(&self, x: u32, y: u32, ti: u32, pj: u32, ck: u32) -> f32 {
        self.depth[self.row(x, y) * self.params.columns() + self.column(ti, pj, ck)].abs()
    }

    /// The largest polar angle that still hits at `(x, y, φ_pj, c_ck)`.
    pub fn max_view_angle(&self, x: u32, y: u32, pj: u32, ck: u32) -> f32 {
        let p = &self.params;
        self.mvm[self.row(x, y) * p.mvm_columns() + (ck * p.phi_samples + pj) as usize]
    }

    /// Depth entries: `width * height * Nc * Nθ * Nφ`.
    pub fn entries(&self) -> usize {
        self.depth.len()
    }

    /// Fraction of entries that miss.
    pub fn miss_fraction(&self) -> f64 {
        let misses = self.depth.par_iter().filter(|&&v| v < 0.0).count();
        misses as f64 / self.depth.len().max(1) as f64
    }

    /// Factorises the filled depth with rank `k` and the MVM with rank
    /// `k_mvm` (each cut to its matrix's rank; any rank up to that is
    /// allowed here, the GPU layout takes at most 16).
    pub fn factorize(&self, k: usize, k_mvm: usize) -> Compressed {
        let rows = (self.width * self.height) as usize;
        let d = svd::truncated_svd(
            &svd::Matrix {
                data: &self.depth,
                rows,
                cols: self.params.columns(),
                value: f32::abs,
            },
            k,
            OVERSAMPLE,
            POWER_ITERATIONS,
            0x5644_4d31,
        );
        let m = svd::truncated_svd(
            &svd::Matrix {
                data: &self.mvm,
                rows,
                cols: self.params.mvm_columns(),
                value: |v| v,
            },
            k_mvm,
            OVERSAMPLE,
            POWER_ITERATIONS,
            0x4d56_4d31,
        );
        Compressed::from_factors(d, m, self.params.columns(), self.params.mvm_columns())
    }
}

/// The factors in f32: `d ≈ Σ_m d_weights[row][m] d_basis[col][m]`, rows
/// texels (`y W + x`), columns `(c_k, θ_i, φ_j)` as in [`RawTable`]; the
/// MVM likewise over columns `(c_k, φ_j)`. The basis is scaled to unit RMS
/// entries (columns of norm `sqrt(cols)`) so both factors suit f16.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Compressed {
    /// Rank of the depth factorisation (at most the requested `k`, cut to the matrix's rank).
    pub k: u32,
    /// Rank of the max-view-angle factorisation.
    pub k_mvm: u32,
    /// The depth matrix's leading singular values, largest first.
    pub singular: Vec<f64>,
    /// The MVM matrix's leading singular values, largest first.
    pub mvm_singular: Vec<f64>,
    /// Per-texel depth weights, `rows x k` row-major (not serialised; kept in the binary payload).
    #[serde(skip)]
    pub d_weights: Vec<f32>,
    /// Depth basis, `columns x k` row-major, scaled to unit RMS entries.
    #[serde(skip)]
    pub d_basis: Vec<f32>,
    /// Per-texel MVM weights, `rows x k_mvm` row-major.
    #[serde(skip)]
    pub mvm_weights: Vec<f32>,
    /// MVM basis, `mvm columns x k_mvm` row-major, scaled to unit RMS entries.
    #[serde(skip)]
    pub mvm_basis: Vec<f32>,
}

impl Compressed {
    fn from_factors(d: svd::Factors, m: svd::Factors, cols: usize, mcols: usize) -> Compressed {
        let split = |f: &svd::Factors, cols: usize| {
            let r = (cols as f64).sqrt();
            (
                f.weights.iter().map(|&w| (w / r) as f32).collect(),
                f.basis.iter().map(|&b| (b * r) as f32).collect(),
            )
        };
        let (d_weights, d_basis) = split(&d, cols);
        let (mvm_weights, mvm_basis) = split(&m, mcols);
        Compressed {
            k: d.k as u32,
            k_mvm: m.k as u32,
            singular: d.singular,
            mvm_singular: m.singular,
            d_weights,
            d_basis,
            mvm_weights,
            mvm_basis,
        }
    }

    /// The reconstructed (filled) depth of matrix entry `(row, col)`.
    pub fn depth(&self, row: usize, col: usize) -> f32 {
        let k = self.k as usize;
        dot(
            &self.d_weights[row * k..(row + 1) * k],
            &self.d_basis[col * k..(col + 1) * k],
        )
    }

    /// The reconstructed max-view angle of `(row, mvm column)`.
    pub fn max_view_angle(&self, row: usize, col: usize) -> f32 {
        let k = self.k_mvm as usize;
        dot(
            &self.mvm_weights[row * k..(row + 1) * k],
            &self.mvm_basis[col * k..(col + 1) * k],
        )
    }

    /// The same factors rounded through f16, as the GPU sees them.
    pub fn to_f16(&self) -> Compressed {
        let round = |v: &[f32]| {
            v.iter()
                .map(|&x| layout::f16_to_f32(layout::f32_to_f16(x)))
                .collect()
        };
        Compressed {
            d_weights: round(&self.d_weights),
            d_basis: round(&self.d_basis),
            mvm_weights: round(&self.mvm_weights),
            mvm_basis: round(&self.mvm_basis),
            ..self.clone()
        }
    }
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `|Δd|` over the entries that hit, in texels of the table's grid. A
/// texel halves with each doubling of the grid and `S` doubles in texels,
/// so the same world error reads twice as large: an egg crate at 64, 128
/// and 256 texels measures 0.881 / 1.779 / 3.567 texels, 0.01377 / 0.01390 /
/// 0.01393 world units, 34.4 / 34.7 / 34.8 % of `S` (k = 8). Compare tables
/// of different sizes in world units (`* world_per_texel`) or as a share
/// of `S`; what grows there on a photograph is the finer detail a finer
/// grid keeps, which rank k captures less of (docs/techniques.md,
/// "Depth error and table size").
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DepthError {
    /// Root-mean-square depth error, texels.
    pub rmse: f64,
    /// To 0.2 % (a histogram on the f32 exponent and 9 mantissa bits).
    pub p95: f64,
    /// Largest depth error, texels.
    pub max: f64,
    /// Number of hitting entries compared.
    pub count: u64,
}

/// How well the factors reproduce the exact table.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Reconstruction {
    /// Depth error over the entries that hit in the exact table.
    pub depth: DepthError,
    /// Fraction of all entries where `θ_i < θ̂_max` disagrees with the exact
    /// hit.
    pub hit_miss_disagreement: f64,
    /// RMS error of the max-view angle, degrees.
    pub mvm_rmse_deg: f64,
}

const HIST_SHIFT: u32 = 14;
const HIST_BINS: usize = (0x7f80_0000u32 >> HIST_SHIFT) as usize + 1;

#[derive(Clone)]
struct Partial {
    sq: f64,
    max: f64,
    count: u64,
    disagree: u64,
    mvm_sq: f64,
    hist: Vec<u32>,
}

/// Compares `c` with the exact table at every entry.
pub fn measure(raw: &RawTable, c: &Compressed) -> Reconstruction {
    let p = &raw.params;
    let (cols, mcols) = (p.columns(), p.mvm_columns());
    let rows = (raw.width * raw.height) as usize;
    let (nt, np) = (p.theta_samples as usize, p.phi_samples as usize);
    let thetas: Vec<f32> = (0..p.theta_samples).map(|i| p.theta(i) as f32).collect();
    let per = rows.div_ceil(64).max(1);
    let partials: Vec<Partial> = (0..rows.div_ceil(per))
        .into_par_iter()
        .map(|chunk| {
            let mut acc = Partial {
                sq: 0.0,
                max: 0.0,
                count: 0,
                disagree: 0,
                mvm_sq: 0.0,
                hist: vec![0; HIST_BINS],
            };
            let mut mvm_hat = vec![0.0f32; mcols];
            for r in chunk * per..((chunk + 1) * per).min(rows) {
                for (m, v) in mvm_hat.iter_mut().enumerate() {
                    *v = c.max_view_angle(r, m);
                    let e = f64::from(*v - raw.mvm[r * mcols + m]);
                    acc.mvm_sq += e * e;
                }
                let row = &raw.depth[r * cols..(r + 1) * cols];
                for (col, &exact) in row.iter().enumerate() {
                    let ck = col / (nt * np);
                    let ti = (col / np) % nt;
                    let pj = col % np;
                    let hit = exact >= 0.0;
                    let predicted = thetas[ti] < mvm_hat[ck * np + pj];
                    acc.disagree += u64::from(hit != predicted);
                    if hit {
                        let e = (c.depth(r, col) - exact).abs();
                        let e64 = f64::from(e);
                        acc.sq += e64 * e64;
                        acc.max = acc.max.max(e64);
                        acc.count += 1;
                        let bin = (e.to_bits() >> HIST_SHIFT) as usize;
                        acc.hist[bin.min(HIST_BINS - 1)] += 1;
                    }
                }
            }
            acc
        })
        .collect();
    let mut total = Partial {
        sq: 0.0,
        max: 0.0,
        count: 0,
        disagree: 0,
        mvm_sq: 0.0,
        hist: Vec::new(),
    };
    let mut hist = vec![0u64; HIST_BINS];
    for part in &partials {
        total.sq += part.sq;
        total.max = total.max.max(part.max);
        total.count += part.count;
        total.disagree += part.disagree;
        total.mvm_sq += part.mvm_sq;
        for (h, &v) in hist.iter_mut().zip(&part.hist) {
            *h += u64::from(v);
        }
    }
    let p95 = {
        let target = (0.95 * total.count as f64).ceil() as u64;
        let mut seen = 0u64;
        let mut value = 0.0;
        for (bin, &n) in hist.iter().enumerate() {
            seen += n;
            if n > 0 && seen >= target {
                // The bin's upper edge, never above the true maximum.
                let edge = f32::from_bits(((bin as u32 + 1) << HIST_SHIFT).min(0x7f7f_ffff));
                value = f64::from(edge).min(total.max);
                break;
            }
        }
        value
    };
    let n = total.count.max(1) as f64;
    Reconstruction {
        depth: DepthError {
            rmse: (total.sq / n).sqrt(),
            p95,
            max: total.max,
            count: total.count,
        },
        hit_miss_disagreement: total.disagree as f64 / raw.depth.len().max(1) as f64,
        mvm_rmse_deg: (total.mvm_sq / (rows * mcols).max(1) as f64)
            .sqrt()
            .to_degrees(),
    }
}

/// Sizes and errors of one build.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct VdmStats {
    /// Wall time of the build that made the table (not of a cache load).
    pub seconds: f64,
    /// Rayon worker threads the build ran on.
    pub threads: usize,
    /// Depth entries in the table (`width * height * Nc * Nθ * Nφ`).
    pub entries: u64,
    /// The paper's raw size: one byte per depth entry, and per MVM entry.
    pub raw_bytes: u64,
    /// MVM entries at one byte each, the paper's raw MVM size.
    pub raw_mvm_bytes: u64,
    /// The exact table as held while building (f32).
    pub raw_f32_bytes: u64,
    /// The four RGBA16F textures of [`GpuLayout`].
    pub compressed_bytes: u64,
    /// Fraction of depth entries that miss (see [`RawTable::miss_fraction`]).
    pub miss_fraction: f64,
    /// Against the f32 factors and against the f16 GPU textures.
    pub f32: Reconstruction,
    /// Against the factors rounded through f16, as the GPU samples them.
    pub f16: Reconstruction,
}

/// A built (or loaded) table: parameters, factors, statistics.
#[derive(Clone, Debug)]
pub struct VdmTable {
    /// Height-map width in texels.
    pub width: u32,
    /// Height-map height in texels.
    pub height: u32,
    /// The parameters the table was built with.
    pub params: VdmParams,
    /// The f32 factors.
    pub compressed: Compressed,
    /// Sizes, build time and reconstruction errors.
    pub stats: VdmStats,
    /// The cache key (height map contents and every parameter).
    pub key: u64,
    /// Whether this call loaded the table from the cache.
    pub cache_hit: bool,
}

#[derive(Serialize, Deserialize)]
struct Header {
    version: u32,
    width: u32,
    height: u32,
    key: u64,
    params: VdmParams,
    compressed: Compressed,
    stats: VdmStats,
}

/// Options of [`build`].
#[derive(Clone, Debug, Default)]
pub struct BuildOptions {
    /// Where cached tables live; `None` disables the cache.
    pub cache_dir: Option<PathBuf>,
    /// Where the build reports its stages (`vdm: tracing` in texels, then
    /// `vdm: factorising`); `None` reports nothing.
    pub progress: ProgressSink,
}

/// The cache key of `map` under `params`.
pub fn cache_key(map: &HeightMap, params: &VdmParams) -> u64 {
    let mut h = ContentHash::new();
    h.write(&VDM_VERSION.to_le_bytes());
    h.write(&map.width().to_le_bytes());
    h.write(&map.height().to_le_bytes());
    h.write(&[u8::from(map.bits() == BitDepth::Sixteen)]);
    for v in map.texels() {
        h.write(&v.to_le_bytes());
    }
    let p = params;
    h.write(&p.height_scale.to_bits().to_le_bytes());
    h.write(&p.world_per_texel.to_bits().to_le_bytes());
    h.write(&p.address.shader_id().to_le_bytes());
    for v in [
        p.theta_samples,
        p.phi_samples,
        p.curvatures.count,
        p.curvatures.zero_index,
        p.k,
        p.k_mvm,
    ] {
        h.write(&v.to_le_bytes());
    }
    h.write(&p.curvatures.step.to_bits().to_le_bytes());
    h.finish().0
}

/// Builds the table of `map` (or loads it from the cache): the exact
/// entries, the factors, and their errors against the exact entries.
pub fn build(
    map: &HeightMap,
    params: &VdmParams,
    options: &BuildOptions,
) -> Result<VdmTable, VdmError> {
    params.validate(map.width(), map.height())?;
    let key = cache_key(map, params);
    let path = options
        .cache_dir
        .as_ref()
        .map(|d| d.join(format!("{key:016x}.vdm")));
    if let Some(path) = &path {
        match VdmTable::load(path) {
            Ok(mut table) if table.key == key && table.params == *params => {
                table.cache_hit = true;
                return Ok(table);
            }
            Err(e @ VdmError::Corrupt { .. }) => log::warn!("{e}; building the table again"),
            _ => {}
        }
    }
    let start = Instant::now();
    let progress = options.progress.as_deref();
    let raw = RawTable::compute(map, params, progress)?;
    if let Some(p) = progress {
        p.stage(
            &format!(
                "vdm: factorising (k = {}, k_mvm = {})",
                params.k, params.k_mvm
            ),
            0,
            "",
        );
    }
    let compressed = raw.factorize(params.k as usize, params.k_mvm as usize);
    let f32_err = measure(&raw, &compressed);
    let f16_err = measure(&raw, &compressed.to_f16());
    let entries = raw.entries() as u64;
    let mut table = VdmTable {
        width: map.width(),
        height: map.height(),
        params: *params,
        compressed,
        stats: VdmStats {
            seconds: 0.0,
            threads: par::threads(),
            entries,
            raw_bytes: entries,
            raw_mvm_bytes: raw.mvm.len() as u64,
            raw_f32_bytes: 4 * (entries + raw.mvm.len() as u64),
            compressed_bytes: 0,
            miss_fraction: raw.miss_fraction(),
            f32: f32_err,
            f16: f16_err,
        },
        key,
        cache_hit: false,
    };
    table.stats.compressed_bytes = table.gpu_layout().total_bytes() as u64;
    table.stats.seconds = start.elapsed().as_secs_f64();
    if let Some(path) = &path {
        // A cache that cannot be written is only slower next time.
        let _ = table.save(path);
    }
    Ok(table)
}

/// The cost model of [`estimate`], one thread's seconds for: a traced ray
/// (its setup, whatever it crosses), ...
pub const SECONDS_PER_RAY: f64 = 3.5e-7;
/// ... each cell a ray over the plane's layer (`c = 0`) crosses (one
/// quadratic), ...
pub const SECONDS_PER_FLAT_CELL: f64 = 4.2e-8;
/// ... each cell a ray over a curved layer crosses (a bracket and Newton
/// steps of the gap along the circle), ...
pub const SECONDS_PER_CURVED_CELL: f64 = 3.2e-7;
/// ... and each multiply-add of the factorisation and its two error
/// measurements. Fitted to 9 `asperity vdm build` runs on this project's
/// shared 2-core machine (2 rayon threads; docs/results/vdm.md
/// lists estimate against measured time).
pub const SECONDS_PER_FACTOR_FLOP: f64 = 7.0e-10;

/// What [`build`] will cost, from the table's size and the map's height
/// range before any entry is traced (a cost model, not a measurement):
/// `rays x` [`SECONDS_PER_RAY`] `+ flat rays x cells_per_ray x`
/// [`SECONDS_PER_FLAT_CELL`] `+ curved rays x cells_per_ray x`
/// [`SECONDS_PER_CURVED_CELL`] `+ factor_flops x`
/// [`SECONDS_PER_FACTOR_FLOP`], divided by the threads.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BuildEstimate {
    /// Depth entries, `W H Nc Nθ Nφ`.
    pub entries: u64,
    /// Rays traced over the `c = 0` layer: one per entry of it.
    pub flat_rays: u64,
    /// Rays traced over the curved layers: one per entry, and 12 per
    /// max-view angle bisected (`W H Nφ` per sample with `c > 0`).
    pub curved_rays: u64,
    /// Cells a ray crosses, on average over the θ samples:
    /// `1 + (4/π) S (h_max - h_min) mean(tan θ_i)` (the walk from the
    /// highest texel's depth to the lowest's, `4/π` the mean cells per
    /// texel of travel over φ).
    pub cells_per_ray: f64,
    /// Multiply-adds of the randomised SVDs and of the two reconstruction
    /// measurements (f32 and f16 factors).
    pub factor_flops: f64,
    /// Threads the build runs on.
    pub threads: usize,
    /// The estimated wall seconds.
    pub seconds: f64,
}

/// The cost model of [`build`] for `map` under `params` (see
/// [`BuildEstimate`]); reads the map's height range, traces nothing.
pub fn estimate(map: &HeightMap, params: &VdmParams) -> BuildEstimate {
    let rows = u64::from(map.width()) * u64::from(map.height());
    let p = params;
    let entries = rows * p.columns() as u64;
    let per_layer = rows * u64::from(p.theta_samples) * u64::from(p.phi_samples);
    let convex = (0..p.curvatures.count)
        .filter(|&k| p.curvatures.value(k) > 0.0)
        .count() as u64;
    let flat_rays = per_layer;
    let curved_rays =
        entries - per_layer + rows * u64::from(p.phi_samples) * convex * u64::from(MVM_BISECTIONS);
    let max = f64::from(map.bits().max_value());
    let (lo, hi) = map
        .texels()
        .iter()
        .fold((u16::MAX, 0u16), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let range = if hi >= lo {
        f64::from(hi - lo) / max
    } else {
        0.0
    };
    let mean_tan = (0..p.theta_samples).map(|i| p.theta(i).tan()).sum::<f64>()
        / f64::from(p.theta_samples.max(1));
    let cells_per_ray = 1.0 + 4.0 / std::f64::consts::PI * p.scale_texels() * range * mean_tan;
    let (r, c, cm) = (rows as f64, p.columns() as f64, p.mvm_columns() as f64);
    let svd = |cols: f64, k: u32| {
        let l = f64::from(k) + OVERSAMPLE as f64;
        r * cols * l * (2.0 + 2.0 * POWER_ITERATIONS as f64)
    };
    let factor_flops = svd(c, p.k) + svd(cm, p.k_mvm) + 2.0 * r * c * f64::from(p.k);
    let threads = par::threads().max(1);
    let (flat, curved) = (flat_rays as f64, curved_rays as f64);
    let seconds = ((flat + curved) * SECONDS_PER_RAY
        + flat * cells_per_ray * SECONDS_PER_FLAT_CELL
        + curved * cells_per_ray * SECONDS_PER_CURVED_CELL
        + factor_flops * SECONDS_PER_FACTOR_FLOP)
        / threads as f64;
    BuildEstimate {
        entries,
        flat_rays,
        curved_rays,
        cells_per_ray,
        factor_flops,
        threads,
        seconds,
    }
}

/// Whether [`build`] with `options` would load `map`'s table under
/// `params` from the cache (its file exists and reads as that table).
pub fn is_cached(map: &HeightMap, params: &VdmParams, options: &BuildOptions) -> bool {
    let key = cache_key(map, params);
    options.cache_dir.as_ref().is_some_and(|d| {
        VdmTable::load(&d.join(format!("{key:016x}.vdm")))
            .is_ok_and(|t| t.key == key && t.params == *params)
    })
}

/// The factor [`downsample`] uses for a `size` map: the smallest integer
/// that brings the longer side to at most `max_side` texels.
pub fn downsample_factor(size: (u32, u32), max_side: u32) -> u32 {
    size.0.max(size.1).div_ceil(max_side.max(1)).max(1)
}

/// Box-filters `map` down by the smallest integer factor that brings its
/// longer side to at most `max_side` texels (16-bit output); returns the map
/// and the factor (1: returned unchanged). Partial blocks at the right and
/// bottom edges average the texels they have.
pub fn downsample(map: &HeightMap, max_side: u32) -> (HeightMap, u32) {
    let f = downsample_factor((map.width(), map.height()), max_side);
    if f == 1 {
        return (map.clone(), 1);
    }
    let (w, h) = (map.width().div_ceil(f), map.height().div_ceil(f));
    let out = HeightMap::from_fn(w, h, BitDepth::Sixteen, |i, j| {
        let (mut sum, mut n) = (0.0, 0u32);
        for y in j * f..((j + 1) * f).min(map.height()) {
            for x in i * f..((i + 1) * f).min(map.width()) {
                sum += map.value(x, y);
                n += 1;
            }
        }
        sum / f64::from(n.max(1))
    })
    .expect("a smaller map than a valid one is valid");
    (out, f)
}

impl VdmTable {
    /// The reconstructed depth at sample `(x, y, θ_ti, φ_pj, c_ck)` from the
    /// f32 factors, `None` where the reconstructed max-view angle says miss.
    pub fn depth(&self, x: u32, y: u32, ti: u32, pj: u32, ck: u32) -> Option<f32> {
        let p = &self.params;
        let row = (y * self.width + x) as usize;
        let col = ((ck * p.theta_samples + ti) * p.phi_samples + pj) as usize;
        let mcol = (ck * p.phi_samples + pj) as usize;
        let theta = p.theta(ti) as f32;
        (theta < self.compressed.max_view_angle(row, mcol)).then(|| self.compressed.depth(row, col))
    }

    /// The four RGBA16F array textures (see [`GpuLayout`]).
    pub fn gpu_layout(&self) -> GpuLayout {
        let p = &self.params;
        let c = &self.compressed;
        let (k, km) = (c.k as usize, c.k_mvm as usize);
        let (g, gm) = (c.k.div_ceil(4), c.k_mvm.div_ceil(4));
        let (nt, np, nc) = (p.theta_samples, p.phi_samples, p.curvatures.count);
        let (w, h) = (self.width, self.height);
        let texels = |layers: u32, values: &[f32], k: usize| {
            layout::pack(values, k, w, h, layers, |row, grp| (grp as u32, row as u32))
        };
        let eigen = |values: &[f32], k: usize, groups: u32, height: u32| {
            let per_layer = (np * height) as usize;
            layout::pack(values, k, np, height, nc * groups, |col, grp| {
                let ck = (col / per_layer) as u32;
                (ck * groups + grp as u32, (col % per_layer) as u32)
            })
        };
        let array = |width, height, layers, au, av, bytes| TextureArray {
            width,
            height,
            layers,
            address_u: au,
            address_v: av,
            bytes,
        };
        let (rep, clamp) = (AddressMode::Repeat, AddressMode::Clamp);
        GpuLayout {
            format: layout::TEXEL_FORMAT.into(),
            k: c.k,
            k_mvm: c.k_mvm,
            theta_samples: nt,
            phi_samples: np,
            curvatures: p.curvatures,
            d_weights: array(w, h, g, p.address, p.address, texels(g, &c.d_weights, k)),
            d_eigen: array(np, nt, nc * g, rep, clamp, eigen(&c.d_basis, k, g, nt)),
            mvm_weights: array(
                w,
                h,
                gm,
                p.address,
                p.address,
                texels(gm, &c.mvm_weights, km),
            ),
            mvm_eigen: array(np, 1, nc * gm, rep, clamp, eigen(&c.mvm_basis, km, gm, 1)),
        }
    }

    /// The file: magic, header length (u32 LE), JSON header, then the four
    /// factor arrays as f32 LE (d weights, d basis, MVM weights, MVM basis).
    pub fn to_bytes(&self) -> Vec<u8> {
        let header = Header {
            version: VDM_VERSION,
            width: self.width,
            height: self.height,
            key: self.key,
            params: self.params,
            compressed: self.compressed.clone(),
            stats: self.stats.clone(),
        };
        let json = serde_json::to_vec(&header).expect("the header serialises");
        let c = &self.compressed;
        let mut out = Vec::with_capacity(
            16 + json.len()
                + 4 * (c.d_weights.len()
                    + c.d_basis.len()
                    + c.mvm_weights.len()
                    + c.mvm_basis.len()),
        );
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&[0; 32]);
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(&json);
        for v in [&c.d_weights, &c.d_basis, &c.mvm_weights, &c.mvm_basis] {
            for x in v.iter() {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        let digest = crate::io::sha256(&out[HEADER_BYTES..]);
        out[8..HEADER_BYTES].copy_from_slice(&digest);
        out
    }

    /// Parses [`VdmTable::to_bytes`]; `path` names the source in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<VdmTable, VdmError> {
        let corrupt = |reason: &str| VdmError::Corrupt {
            path: path.to_path_buf(),
            reason: reason.into(),
        };
        if bytes.starts_with(MAGIC_1) {
            return Err(corrupt(
                "format 1, without a checksum (this build reads format 2); build it again",
            ));
        }
        if bytes.len() < HEADER_BYTES + 4 || &bytes[..8] != MAGIC {
            return Err(corrupt("no ASPVDM header"));
        }
        if crate::io::sha256(&bytes[HEADER_BYTES..])[..] != bytes[8..HEADER_BYTES] {
            return Err(corrupt("the checksum of its contents does not match"));
        }
        let bytes = &bytes[HEADER_BYTES..];
        let len = u32::from_le_bytes(bytes[..4].try_into().expect("4 bytes")) as usize;
        let json = bytes
            .get(4..4 + len)
            .ok_or_else(|| corrupt("truncated header"))?;
        let header: Header =
            serde_json::from_slice(json).map_err(|e| corrupt(&format!("header: {e}")))?;
        if header.version != VDM_VERSION {
            return Err(corrupt(&format!(
                "version {} (this build reads {VDM_VERSION})",
                header.version
            )));
        }
        let p = &header.params;
        p.validate(header.width, header.height)
            .map_err(|e| corrupt(&e.to_string()))?;
        let (k, km) = (
            header.compressed.k as usize,
            header.compressed.k_mvm as usize,
        );
        if k != p.k as usize || km != p.k_mvm as usize {
            return Err(corrupt("factor counts disagree with the parameters"));
        }
        let rows = (header.width * header.height) as usize;
        let sizes = [rows * k, p.columns() * k, rows * km, p.mvm_columns() * km];
        let mut rest = &bytes[4 + len..];
        if rest.len() != 4 * sizes.iter().sum::<usize>() {
            return Err(corrupt("payload size disagrees with the header"));
        }
        let mut take = |n: usize| {
            let (head, tail) = rest.split_at(4 * n);
            rest = tail;
            head.chunks_exact(4)
                .map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes")))
                .collect::<Vec<f32>>()
        };
        let mut compressed = header.compressed;
        compressed.d_weights = take(sizes[0]);
        compressed.d_basis = take(sizes[1]);
        compressed.mvm_weights = take(sizes[2]);
        compressed.mvm_basis = take(sizes[3]);
        Ok(VdmTable {
            width: header.width,
            height: header.height,
            params: header.params,
            compressed,
            stats: header.stats,
            key: header.key,
            cache_hit: false,
        })
    }

    /// Writes the table atomically.
    pub fn save(&self, path: &Path) -> Result<(), VdmError> {
        crate::io::write_atomic(path, &self.to_bytes())?;
        Ok(())
    }

    /// Reads a table written by [`VdmTable::save`]; errors on an unreadable file or one that is not
    /// a table of this version ([`VdmError::Corrupt`]).
    pub fn load(path: &Path) -> Result<VdmTable, VdmError> {
        let bytes = crate::io::read_binary_input(path)?;
        VdmTable::from_bytes(&bytes, path)
    }
}
