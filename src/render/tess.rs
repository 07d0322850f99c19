//! What the renderer adds for displacement techniques: the patch grid (each
//! patch edge spans at most the technique's `patch_texels` texels, never
//! more than [`MAX_PATCH_TEXELS`], so one segment per texel never needs a
//! level past 64), the dense grid of mesh-displacement,
//! the culling bounds handed to the TCS, and the CPU twin of the TCS's edge
//! factors, which predicts how many patches clamp at the device's maximum
//! (`--explain`).

use crate::scene::camera::Camera;
use crate::scene::desc::{MaterialDesc, ObjectDesc};
use crate::scene::mesh::Mesh;
use crate::scene::surface::BaseSurface;
use crate::surface::HeightMap;
use crate::technique::{BaseMesh, ResolvedTunables, TechniqueInfo, tess_modes};
use glam::{DMat4, DVec2, DVec3};
use serde::Serialize;

/// Longest patch edge (the quad's diagonal), in height-map texels.
pub const MAX_PATCH_TEXELS: f64 = 64.0;

/// The fewest patches curved bases get, so a patch's chord (which the
/// factors and the culling bounds measure) stays close to its arc.
fn min_patches(surface: &BaseSurface) -> [u32; 2] {
    match surface {
        BaseSurface::Plane { .. } => [1, 1],
        BaseSurface::Sphere { .. } => [16, 8],
        BaseSurface::Cylinder { .. } => [16, 1],
        BaseSurface::Torus { .. } => [16, 8],
    }
}

/// Most patches along one side of a base mesh: beyond it (a plane tiled
/// 1e30 times, say) patches span more than `patch_texels` texels rather
/// than the mesh growing without bound; the factors still clamp at the
/// device's maximum and `--explain` reports it.
pub const MAX_PATCHES_PER_SIDE: u32 = 512;

/// The patch grid `[nu, nv]` for `surface` under a `w x h` height map: the
/// quad's sides span at most `patch_texels / sqrt 2` texels, so its
/// diagonal (the longest triangle edge) spans at most `patch_texels`, up to
/// [`MAX_PATCHES_PER_SIDE`] patches a side.
pub fn patch_density(surface: &BaseSurface, map_w: u32, map_h: u32, patch_texels: f64) -> [u32; 2] {
    let (lo, hi) = surface.uv_bounds();
    let side = patch_texels.clamp(1.0, MAX_PATCH_TEXELS) / std::f64::consts::SQRT_2;
    let need = |range: f64, texels: u32| {
        ((range.abs() * texels as f64) / side)
            .ceil()
            .min(MAX_PATCHES_PER_SIDE as f64) as u32
    };
    let min = min_patches(surface);
    [
        need(hi[0] - lo[0], map_w).max(min[0]).max(1),
        need(hi[1] - lo[1], map_h).max(min[1]).max(1),
    ]
}

/// The mesh density the renderer builds for an object drawn with `t`.
pub fn base_density(
    t: &TechniqueInfo,
    tunables: &ResolvedTunables,
    o: &ObjectDesc,
    map: Option<(u32, u32)>,
) -> [u32; 2] {
    let (w, h) = map.unwrap_or((1, 1));
    let texels = if tunables.has("patch_texels") {
        tunables.get("patch_texels")
    } else {
        MAX_PATCH_TEXELS
    };
    match t.base_mesh {
        BaseMesh::Scene => crate::render::plan::object_density(o),
        BaseMesh::Patches => patch_density(&o.surface, w, h, texels),
        BaseMesh::DensePatches { level } => {
            let [nu, nv] = patch_density(&o.surface, w, h, texels);
            // The dense mesh stays within the mesh's triangle budget: on a
            // pathological base (a plane tiled 1e30 times) the level drops.
            let budget = crate::scene::mesh::MAX_TRIANGLES as f64 / (2.0 * nu as f64 * nv as f64);
            let l = tunables
                .get(level)
                .max(1.0)
                .min(budget.sqrt().floor().max(1.0)) as u32;
            [nu.saturating_mul(l), nv.saturating_mul(l)]
        }
    }
}

/// `s max|dh/du|`, `s max|dh/dv|` (world units per uv): the steepest the
/// bilinear relief gets, from adjacent texel differences (the bilinear
/// gradient is a convex mix of them), wrapped as the address mode does.
pub fn slope_bounds(map: &HeightMap, height_scale: f64) -> [f64; 2] {
    let (w, h) = (map.width(), map.height());
    let mut du = 0.0_f64;
    let mut dv = 0.0_f64;
    for j in 0..h {
        for i in 0..w {
            let v = map.value(i, j);
            du = du.max((map.value((i + 1) % w, j) - v).abs());
            dv = dv.max((map.value(i, (j + 1) % h) - v).abs());
        }
    }
    [height_scale * du * w as f64, height_scale * dv * h as f64]
}

/// The radius the TCS adds to a patch's corner sphere, world units: the
/// base surface's bulge past the flat triangle (1.5 x the sampled chord
/// error, a sampled maximum) plus the largest |s (h - z0)|, plus a hair.
pub fn cull_pad(chord_max_world: f64, m: &MaterialDesc, radius_world: f64) -> f64 {
    1.5 * chord_max_world + m.height_scale * m.z0.max(1.0 - m.z0) + 1e-5 * radius_world
}

/// What `--explain` reports for one tessellated object.
#[derive(Clone, Debug, Serialize)]
pub struct TessReport {
    /// The object's name in the scene.
    pub object: String,
    /// The factor mode's name (`fixed`, `distance`, `screen` or `texel`).
    pub mode: String,
    /// Patches (triangles) in the object's mesh, before culling.
    pub patches: u64,
    /// Patches with an edge whose factor exceeded the device's maximum.
    pub clamped: u64,
    /// Smallest and largest edge factor after clamping.
    pub min_factor: f64,
    /// Largest edge factor after clamping to 1..=`max_level`.
    pub max_factor: f64,
    /// The device's `maxTessellationGenerationLevel` the factors clamp at.
    pub max_level: u32,
}

/// The factor inputs of one material (its tunables), as the TCS reads them.
#[derive(Clone, Copy, Debug)]
pub struct FactorParams {
    /// Index into [`tess_modes`]: 0 fixed, 1 distance, 2 screen, any other texel.
    pub mode: usize,
    /// The `level` tunable: the fixed factor, and the factor at `near` in distance mode.
    pub level: f64,
    /// Distance (world units, eye to edge midpoint) at which distance mode gives `level`.
    pub near: f64,
    /// Distance (world units) at which distance mode falls to factor 1.
    pub far: f64,
    /// Screen mode's target edge length, pixels per segment.
    pub edge_px: f64,
    /// Texel mode's target, height-map texels per segment.
    pub texels_per_segment: f64,
    /// The height map's size `(W, H)` in texels, scaling uv to texels in texel mode.
    pub map_size: DVec2,
}

impl FactorParams {
    /// Reads the factor tunables of a material whose height map is `map` = `(W, H)` texels.
    pub fn of(tunables: &ResolvedTunables, map: (u32, u32)) -> FactorParams {
        let param = |name| tunables.get(name);
        FactorParams {
            mode: param("mode") as usize,
            level: param("level"),
            near: param("near"),
            far: param("far"),
            edge_px: param("edge_px"),
            texels_per_segment: param("texels_per_segment"),
            map_size: DVec2::new(map.0 as f64, map.1 as f64),
        }
    }
}

/// The TCS's `asp_edge_factor` before clamping, in f64: view-space
/// endpoints `pa`, `pb` (world units) and their unwrapped uvs.
pub fn edge_factor(
    p: &FactorParams,
    proj: &DMat4,
    viewport: DVec2,
    pa: DVec3,
    pb: DVec3,
    ua: DVec2,
    ub: DVec2,
) -> f64 {
    match p.mode {
        0 => p.level,
        1 => {
            let d = (0.5 * (pa + pb)).length();
            let t = ((d - p.near) / (p.far - p.near).max(1e-6)).clamp(0.0, 1.0);
            p.level + (1.0 - p.level) * t
        }
        2 => {
            let mid = 0.5 * (pa + pb);
            let r = 0.5 * (pb - pa).length();
            if -mid.z <= r {
                return f64::INFINITY;
            }
            let c0 = *proj * (mid - DVec3::new(r, 0.0, 0.0)).extend(1.0);
            let c1 = *proj * (mid + DVec3::new(r, 0.0, 0.0)).extend(1.0);
            let d = (c1.truncate().truncate() / c1.w - c0.truncate().truncate() / c0.w)
                * (0.5 * viewport);
            d.length() / p.edge_px
        }
        _ => ((ub - ua) * p.map_size).length() / p.texels_per_segment,
    }
}

/// Predicts the TCS's factors for every patch of `mesh` (before culling).
pub fn predict(
    name: &str,
    p: &FactorParams,
    mesh: &Mesh,
    model_view: &DMat4,
    camera: &Camera,
    max_level: u32,
) -> TessReport {
    let proj = camera.projection();
    let viewport = DVec2::new(camera.width as f64, camera.height as f64);
    let view: Vec<DVec3> = mesh
        .vertices
        .iter()
        .map(|v| model_view.transform_point3(DVec3::from(v.position.map(f64::from))))
        .collect();
    let uv: Vec<DVec2> = mesh
        .vertices
        .iter()
        .map(|v| DVec2::new(v.uv[0] as f64, v.uv[1] as f64))
        .collect();
    let max = max_level as f64;
    let (mut clamped, mut lo, mut hi) = (0u64, f64::INFINITY, 0.0_f64);
    for tri in mesh.indices.chunks_exact(3) {
        let mut over = false;
        for (a, b) in [(1, 2), (2, 0), (0, 1)] {
            let (ia, ib) = (tri[a] as usize, tri[b] as usize);
            let f = edge_factor(p, &proj, viewport, view[ia], view[ib], uv[ia], uv[ib]);
            over |= f > max;
            let f = f.clamp(1.0, max);
            lo = lo.min(f);
            hi = hi.max(f);
        }
        clamped += over as u64;
    }
    TessReport {
        object: name.to_string(),
        mode: tess_modes()
            .get(p.mode)
            .map_or("?".to_string(), |s| s.to_string()),
        patches: (mesh.indices.len() / 3) as u64,
        clamped,
        min_factor: if lo.is_finite() { lo } else { 0.0 },
        max_factor: hi,
        max_level,
    }
}
