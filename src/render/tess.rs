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
use crate::technique::{self, BaseMesh, TechniqueInfo, tess_modes};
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
    m: &MaterialDesc,
    o: &ObjectDesc,
    map: Option<(u32, u32)>,
) -> [u32; 2] {
    let (w, h) = map.unwrap_or((1, 1));
    let texels = if t.param("patch_texels").is_some() {
        param(t, m, "patch_texels")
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
            let l = param(t, m, level)
                .max(1.0)
                .min(budget.sqrt().floor().max(1.0)) as u32;
            [nu.saturating_mul(l), nv.saturating_mul(l)]
        }
    }
}

/// A tunable's value for material `m` (its default when unset or invalid).
pub fn param(t: &TechniqueInfo, m: &MaterialDesc, name: &str) -> f64 {
    let Some(spec) = t.param(name) else {
        return 0.0;
    };
    m.params
        .get(t.name)
        .and_then(|ps| ps.get(name))
        .and_then(|v| technique::check_param(t.name, name, v).ok())
        .unwrap_or(spec.default)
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
    pub object: String,
    pub mode: String,
    pub patches: u64,
    /// Patches with an edge whose factor exceeded the device's maximum.
    pub clamped: u64,
    /// Smallest and largest edge factor after clamping.
    pub min_factor: f64,
    pub max_factor: f64,
    pub max_level: u32,
    /// Draws the patches are recorded in ([`MAX_LEVEL_PATCHES_PER_DRAW`]).
    pub draws: u64,
}

/// The factor inputs of one material (its tunables), as the TCS reads them.
#[derive(Clone, Copy, Debug)]
pub struct FactorParams {
    pub mode: usize,
    pub level: f64,
    pub near: f64,
    pub far: f64,
    pub edge_px: f64,
    pub texels_per_segment: f64,
    pub map_size: DVec2,
}

impl FactorParams {
    pub fn of(t: &TechniqueInfo, m: &MaterialDesc, map: (u32, u32)) -> FactorParams {
        FactorParams {
            mode: param(t, m, "mode") as usize,
            level: param(t, m, "level"),
            near: param(t, m, "near"),
            far: param(t, m, "far"),
            edge_px: param(t, m, "edge_px"),
            texels_per_segment: param(t, m, "texels_per_segment"),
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

/// Triangles one tessellated draw may emit, as a multiple of the most one
/// patch at the device's maximum level emits. lavapipe (Mesa 22.3.6) drops
/// and garbles tessellated primitives when one draw emits many (bricks-plane
/// at one segment per texel: 1.25 M of 1.49 M triangles drawn, holes and
/// stray triangles, in one draw; the clipping-primitive count still moves by
/// a few per 100 000 between 8 and 2 patches per draw at level ~45 and is
/// stable from 2 down to 1), and its cost per triangle grows with the draw's
/// size (level 32 on 128 patches at 64x64 pixels: 1.9 s in draws of 64
/// patches, 0.32 s in draws of 8, 0.09 s in draws of 2). So draws hold two
/// patches' worth at the maximum level; patches the CPU twin predicts at
/// low levels share a draw (26 000 draws of 2 patches at level 2 cost more
/// than the patches themselves).
pub const MAX_LEVEL_PATCHES_PER_DRAW: u64 = 2;

/// Upper bound on the triangles one triangle patch emits at largest edge
/// factor `f` (inner = largest outer; fractional spacings round up to the
/// next even or odd integer).
pub fn patch_triangles(f: f64) -> u64 {
    let n = f.ceil() as u64 + 1;
    n * n
}

/// Splits `per_patch` triangle estimates into consecutive draws of at most
/// `budget` triangles each (a patch larger than the budget draws alone), as
/// `(first index, index count)` ranges of a 3-index patch list.
pub fn draw_ranges(per_patch: &[u64], budget: u64) -> Vec<(u32, u32)> {
    let mut ranges = Vec::new();
    let (mut first, mut count, mut sum) = (0u32, 0u32, 0u64);
    for &t in per_patch {
        if count > 0 && sum + t > budget {
            ranges.push((3 * first, 3 * count));
            first += count;
            count = 0;
            sum = 0;
        }
        count += 1;
        sum += t;
    }
    if count > 0 {
        ranges.push((3 * first, 3 * count));
    }
    ranges
}

/// What the CPU twin predicts for one tessellated object: the `--explain`
/// report and the draws the renderer records.
pub struct Prediction {
    pub report: TessReport,
    pub draws: Vec<(u32, u32)>,
}

/// Predicts the TCS's factors for every patch of `mesh` (before culling).
pub fn predict(
    name: &str,
    p: &FactorParams,
    mesh: &Mesh,
    model_view: &DMat4,
    camera: &Camera,
    max_level: u32,
) -> Prediction {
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
    let mut per_patch = Vec::with_capacity(mesh.indices.len() / 3);
    for tri in mesh.indices.chunks_exact(3) {
        let mut over = false;
        let mut largest: f64 = 1.0;
        for (a, b) in [(1, 2), (2, 0), (0, 1)] {
            let (ia, ib) = (tri[a] as usize, tri[b] as usize);
            let f = edge_factor(p, &proj, viewport, view[ia], view[ib], uv[ia], uv[ib]);
            over |= f > max;
            // NaN (a degenerate edge) draws as the maximum would.
            let f = if f.is_nan() { max } else { f.clamp(1.0, max) };
            lo = lo.min(f);
            hi = hi.max(f);
            largest = largest.max(f);
        }
        clamped += over as u64;
        per_patch.push(patch_triangles(largest));
    }
    let budget = MAX_LEVEL_PATCHES_PER_DRAW * patch_triangles(max);
    let report = TessReport {
        object: name.to_string(),
        mode: tess_modes()
            .get(p.mode)
            .map_or("?".to_string(), |s| s.to_string()),
        patches: (mesh.indices.len() / 3) as u64,
        clamped,
        min_factor: if lo.is_finite() { lo } else { 0.0 },
        max_factor: hi,
        max_level,
        draws: 0,
    };
    let draws = draw_ranges(&per_patch, budget);
    Prediction {
        report: TessReport {
            draws: draws.len() as u64,
            ..report
        },
        draws,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_cover_every_patch_once_within_the_budget() {
        // Equal spacing at level n emits n^2 triangles; the bound is (n+1)^2.
        assert_eq!(patch_triangles(1.0), 4);
        assert_eq!(patch_triangles(63.2), 65 * 65);
        let budget = MAX_LEVEL_PATCHES_PER_DRAW * patch_triangles(64.0);
        // At the maximum level: two patches a draw, as before.
        let hot = vec![patch_triangles(64.0); 5];
        assert_eq!(draw_ranges(&hot, budget), vec![(0, 6), (6, 6), (12, 3)]);
        // Level 2 everywhere: 938 patches a draw (8450 / 9).
        let cold = vec![patch_triangles(2.0); 2000];
        let r = draw_ranges(&cold, budget);
        assert_eq!(r.len(), 3);
        assert_eq!(r[0], (0, 3 * 938));
        // Mixed: contiguous, in order, every index once.
        let mixed: Vec<u64> = (0..777)
            .map(|i| patch_triangles((i % 64) as f64 + 1.0))
            .collect();
        let r = draw_ranges(&mixed, budget);
        let mut next = 0;
        for &(first, count) in &r {
            assert_eq!(first, next);
            let sum: u64 = mixed[(first / 3) as usize..((first + count) / 3) as usize]
                .iter()
                .sum();
            assert!(sum <= budget || count == 3, "draw at {first} holds {sum}");
            next = first + count;
        }
        assert_eq!(next, 3 * 777);
        assert!(draw_ranges(&[], budget).is_empty());
    }
}
