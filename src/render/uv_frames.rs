//! The mesh's own uv frames in uv space (`DerivedMapKind::UvFrames`): for
//! an imported mesh whose texel density changes from triangle to triangle,
//! the inverse Jacobian rows `grad u = (P_v x n) / det`,
//! `grad v = (n x P_u) / det`, `det = n . (P_u x P_v)`, rasterised into uv
//! space, so a march turns the ray's travel into uv travel with the
//! Jacobian of the triangle it is over, not the starting pixel's.
//!
//! Each texel holds the frame at its centre's uv: `P_u`, `P_v` of the
//! triangle under it ([`MeshBase::locate`]; constant over a triangle, as the
//! truth's piecewise-linear uv is) and the normal interpolated there
//! (`normalize(sum b_i n_i)`, the truth's). It is laid over the mesh's uv
//! bounds at the height map's texel density (at most [`MAX_SIDE`] a side),
//! two RGBA32F texels a cell: `(grad u, 1)` then `(grad v, chart)`, object
//! units, the chart its triangle's uv chart ([`MeshBase::chart_at`]); a
//! cell under no triangle (a gap of the uv layout) or with a degenerate
//! frame holds zeros. The march keeps its last frame in such a cell and in
//! a cell of another chart than the one it started on (the atlas's
//! neighbour there is not the mesh's).
//!
//! Built only where it matters: [`variation`] is the largest ratio of the
//! areal texel densities `sqrt |P_u x P_v|` of two triangles sharing an edge
//! inside one uv chart, and the map is built where it exceeds
//! [`VARIATION`]. A plane, a uniformly laid-out grid and an analytic surface
//! build nothing (their shaders compile without the map).

use glam::{DVec2, DVec3};

use crate::scene::gltf::MeshBase;
use crate::scene::surface::BaseSurface;

/// The adjacent-triangle texel-density ratio above which a mesh gets the
/// map: a quarter's change from one triangle to the next.
pub const VARIATION: f64 = 1.25;

/// The largest side of the map, cells.
pub const MAX_SIDE: u32 = 4096;

/// Host bytes per cell while building (two RGBA32F texels).
pub const BYTES_PER_CELL: u64 = 32;

/// Estimated seconds per cell of the build (two triangle lookups and a
/// frame): 0.36 µs measured on gltf-box's 379x251 cells (34 ms, release
/// build, one thread of a loaded 2-core machine), rounded up.
pub const SECONDS_PER_CELL: f64 = 0.5e-6;

/// Triangle `k`'s constant `P_u`, `P_v` (world units per uv, object
/// space); `None` on a degenerate uv triangle.
fn triangle_jacobian(m: &MeshBase, k: usize) -> Option<(DVec3, DVec3)> {
    let [a, b, c] = m.triangles[k].map(|i| i as usize);
    let (e1, e2) = (
        m.positions[b] - m.positions[a],
        m.positions[c] - m.positions[a],
    );
    let (d1, d2) = (m.uvs[b] - m.uvs[a], m.uvs[c] - m.uvs[a]);
    let det = d1.x * d2.y - d1.y * d2.x;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let pu = (e1 * d2.y - e2 * d1.y) / det;
    let pv = (e2 * d1.x - e1 * d2.x) / det;
    (pu.is_finite() && pv.is_finite()).then_some((pu, pv))
}

/// Triangle `k`'s areal texel density, world units per uv.
fn density(m: &MeshBase, k: usize) -> Option<f64> {
    triangle_jacobian(m, k)
        .map(|(pu, pv)| pu.cross(pv).length().sqrt())
        .filter(|d| *d > 0.0 && d.is_finite())
}

/// The largest ratio of the texel densities of two triangles sharing an
/// edge whose ends have the same uvs on both sides (one uv chart); 1 for a
/// single triangle or a uniform layout.
pub fn variation(m: &MeshBase) -> f64 {
    let key = |p: DVec2, q: DVec2| {
        let (a, b) = (
            [p.x.to_bits(), p.y.to_bits()],
            [q.x.to_bits(), q.y.to_bits()],
        );
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        [lo[0], lo[1], hi[0], hi[1]]
    };
    let mut first: std::collections::HashMap<[u64; 4], f64> = Default::default();
    let mut worst = 1.0_f64;
    for (k, t) in m.triangles.iter().enumerate() {
        let Some(d) = density(m, k) else { continue };
        for e in 0..3 {
            let (p, q) = (m.uvs[t[e] as usize], m.uvs[t[(e + 1) % 3] as usize]);
            match first.entry(key(p, q)) {
                std::collections::hash_map::Entry::Occupied(o) => {
                    let other = *o.get();
                    worst = worst.max(d.max(other) / d.min(other));
                }
                std::collections::hash_map::Entry::Vacant(v) => {
                    v.insert(d);
                }
            }
        }
    }
    worst
}

/// The mesh of `surface` where it needs the map (an imported mesh whose
/// [`variation`] exceeds [`VARIATION`]), with that variation.
pub fn needed(surface: &BaseSurface) -> Option<(&MeshBase, f64)> {
    let m = surface.mesh_base()?;
    let v = variation(m);
    (v > VARIATION).then_some((m.as_ref(), v))
}

/// The map's cells over `surface`'s uv bounds for a `height`-texel height
/// map: the height map's texels the bounds cover, 1 ..= [`MAX_SIDE`] a side.
pub fn cells(surface: &BaseSurface, height: [u32; 2]) -> [u32; 2] {
    let (lo, hi) = surface.uv_bounds();
    let side = |k: usize| {
        let n = ((hi[k] - lo[k]).abs() * f64::from(height[k])).ceil();
        if n.is_finite() {
            n.clamp(1.0, f64::from(MAX_SIDE)) as u32
        } else {
            1
        }
    };
    [side(0), side(1)]
}

/// The frame at `uv`: `grad u`, `grad v` (object units), `None` outside
/// every triangle or on a degenerate frame.
pub fn frame_at(m: &MeshBase, uv: DVec2) -> Option<(DVec3, DVec3)> {
    let (k, w) = m.locate(uv)?;
    let (pu, pv) = triangle_jacobian(m, k)?;
    let t = m.triangles[k];
    let n = (0..3)
        .map(|i| m.normals[t[i] as usize] * w[i])
        .fold(DVec3::ZERO, |a, b| a + b)
        .normalize_or_zero();
    let det = n.dot(pu.cross(pv));
    let unit = det / (pu.length() * pv.length());
    if unit.is_nan() || unit.abs() <= 1e-6 || !det.is_finite() {
        return None;
    }
    let (gu, gv) = (pv.cross(n) / det, n.cross(pu) / det);
    (gu.is_finite() && gv.is_finite()).then_some((gu, gv))
}

/// The map's texels, row by row: `2 cells[0]` RGBA32F texels a row, cell
/// `(i, j)` at texels `2 i` (`grad u`, 1) and `2 i + 1` (`grad v`, its uv
/// chart), over `m`'s uv bounds.
pub fn texels(m: &MeshBase, cells: [u32; 2]) -> Vec<[f32; 4]> {
    let (lo, hi) = m.uv_bounds();
    let (lo, hi) = (DVec2::from(lo), DVec2::from(hi));
    let n = DVec2::new(f64::from(cells[0]), f64::from(cells[1]));
    let mut out = Vec::with_capacity(2 * cells[0] as usize * cells[1] as usize);
    for j in 0..cells[1] {
        for i in 0..cells[0] {
            let c = (DVec2::new(f64::from(i), f64::from(j)) + 0.5) / n;
            let uv = lo + c * (hi - lo);
            match frame_at(m, uv).zip(m.chart_at(uv)) {
                Some(((gu, gv), chart)) => {
                    let f = |v: DVec3, w: f32| [v.x as f32, v.y as f32, v.z as f32, w];
                    out.push(f(gu, 1.0));
                    // Charts are numbered by their lowest triangle, below
                    // the mesh's 2^24 limit: exact in f32.
                    out.push(f(gv, chart as f32));
                }
                None => out.extend([[0.0; 4]; 2]),
            }
        }
    }
    out
}
