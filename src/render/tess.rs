//! Each object's mesh density ([`base_density`]: the scene's, or its
//! technique's grid), and what the renderer adds for displacement
//! techniques: the patch grid (each
//! patch edge spans at most the technique's `patch_texels` texels, never
//! more than [`MAX_PATCH_TEXELS`], so one segment per texel never needs a
//! level past 64), the dense grid of mesh-displacement,
//! the culling bounds handed to the TCS, and the CPU twin of the TCS's edge
//! factors, which predicts how many patches clamp at the device's maximum
//! (`--explain`).

use crate::scene::camera::Camera;
use crate::scene::desc::{MaterialDesc, ObjectDesc};
use crate::scene::mesh::{Mesh, MeshError, chord_error};
use crate::scene::surface::BaseSurface;
use crate::surface::HeightMap;
use crate::surface::tess_bound::{INTERIOR, LEVELS, PatchGrid, TessBound};
use crate::technique::{BaseMesh, ResolvedTunables, TechniqueInfo, tess_modes};
use glam::{DMat4, DVec2, DVec3};
use serde::Serialize;

/// Longest patch edge (the quad's diagonal), in height-map texels.
pub const MAX_PATCH_TEXELS: f64 = 64.0;

/// Default mesh density per surface kind [along u, along v]: per-pixel
/// techniques ride these polygons, so curved bases get enough of them for a
/// small chord error.
pub fn default_density(surface: &BaseSurface) -> [u32; 2] {
    match surface {
        BaseSurface::Plane { .. } => [1, 1],
        BaseSurface::Sphere { .. } => [96, 48],
        BaseSurface::Cylinder { .. } => [96, 8],
        BaseSurface::Torus { .. } => [96, 48],
        // An imported mesh is drawn as its triangles (level 1).
        BaseSurface::Gltf(_) => [1, 1],
    }
}

/// The scene's mesh density of an object (techniques drawing patches or a
/// dense displaced grid get theirs from [`base_density`]).
pub fn object_density(o: &ObjectDesc) -> [u32; 2] {
    o.density.unwrap_or_else(|| default_density(&o.surface))
}

/// The fewest patches curved bases get, so a patch's chord (which the
/// factors and the culling bounds measure) stays close to its arc.
fn min_patches(surface: &BaseSurface) -> [u32; 2] {
    match surface {
        BaseSurface::Plane { .. } => [1, 1],
        BaseSurface::Sphere { .. } => [16, 8],
        BaseSurface::Cylinder { .. } => [16, 1],
        BaseSurface::Torus { .. } => [16, 8],
        BaseSurface::Gltf(_) => [1, 1],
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

/// The quad domain's patch grid for `surface` under a `w x h` height map
/// ([`PatchGrid::aligned`]): inner lines on every `patch_texels`-th texel
/// centre, rounded down to a power of two (at most [`MAX_PATCH_TEXELS`];
/// fewer where a curved base needs more patches to keep a chord close to
/// its arc; on a pathological tiling past [`MAX_PATCHES_PER_SIDE`] patches
/// a side, the power of two below the spacing that keeps within it, which
/// is then not aligned).
pub fn quad_grid(surface: &BaseSurface, map_w: u32, map_h: u32, patch_texels: f64) -> PatchGrid {
    let (lo, hi) = surface.uv_bounds();
    let min = min_patches(surface);
    let texels = |a: usize, w: u32| {
        let span = (hi[a] - lo[a]).abs() * f64::from(w.max(1));
        let fewest = (span / f64::from(MAX_PATCHES_PER_SIDE - 2)).ceil();
        // A power of two, so every power-of-two level up to the patch's
        // texel count puts its vertices on texel centres.
        let t = patch_texels
            .clamp(1.0, MAX_PATCH_TEXELS)
            .min((span / f64::from(min[a])).floor())
            .max(fewest)
            .max(1.0);
        f64::from(1u32 << (t as u32).max(1).ilog2())
    };
    PatchGrid::aligned(
        lo,
        hi,
        [surface.closed_u(), surface.closed_v()],
        [map_w, map_h],
        [texels(0, map_w), texels(1, map_h)],
    )
}

/// The patch grid of an object drawn with `t` as the bound and the quad
/// domain lay it out: the aligned grid ([`quad_grid`]) where the tunables
/// ask for quad patches, else the regular one of [`base_density`].
pub fn patch_layout(
    t: &TechniqueInfo,
    tunables: &ResolvedTunables,
    o: &ObjectDesc,
    map: Option<(u32, u32)>,
) -> PatchGrid {
    let (w, h) = map.unwrap_or((1, 1));
    if t.quad_patches(tunables) {
        let texels = if tunables.has("patch_texels") {
            tunables.get("patch_texels")
        } else {
            MAX_PATCH_TEXELS
        };
        return quad_grid(&o.surface, w, h, texels);
    }
    patch_grid(&o.surface, base_density(t, tunables, o, map))
}

/// The mesh density the renderer builds for an object drawn with `t`.
pub fn base_density(
    t: &TechniqueInfo,
    tunables: &ResolvedTunables,
    o: &ObjectDesc,
    map: Option<(u32, u32)>,
) -> [u32; 2] {
    if let Some(b) = o.surface.mesh_base() {
        // An imported mesh's patches are its triangles; the dense mesh cuts
        // each into level² (`Mesh::subdivided`), within the triangle budget.
        return match t.base_mesh {
            BaseMesh::Scene | BaseMesh::Patches { .. } => [1, 1],
            BaseMesh::DensePatches { level, .. } => {
                let budget =
                    crate::scene::mesh::MAX_TRIANGLES as f64 / b.triangles.len().max(1) as f64;
                let l = tunables
                    .get(level)
                    .max(1.0)
                    .min(budget.sqrt().floor().max(1.0)) as u32;
                [l, l]
            }
        };
    }
    let (w, h) = map.unwrap_or((1, 1));
    let texels = if tunables.has("patch_texels") {
        tunables.get("patch_texels")
    } else {
        MAX_PATCH_TEXELS
    };
    match t.base_mesh {
        BaseMesh::Scene => object_density(o),
        BaseMesh::Patches { .. } if t.quad_patches(tunables) => {
            let g = quad_grid(&o.surface, w, h, texels);
            [g.nu, g.nv]
        }
        BaseMesh::Patches { .. } => patch_density(&o.surface, w, h, texels),
        BaseMesh::DensePatches { level, .. } => {
            let [nu, nv] = patch_density(&o.surface, w, h, texels);
            // The adaptive mesh's upper bound: every cell at the finest level.
            let l = if t.adaptive_mesh(tunables).is_some() {
                adaptive_cap([nu, nv])
            } else {
                (tunables.get(level).max(1.0) as u32).min(dense_cap([nu, nv]))
            };
            [nu.saturating_mul(l), nv.saturating_mul(l)]
        }
    }
}

/// The most quads a side a dense mesh's cells get on a `grid`: within the
/// mesh's triangle budget (on a pathological base, a plane tiled 1e30
/// times, the level drops).
fn dense_cap(grid: [u32; 2]) -> u32 {
    let budget = crate::scene::mesh::MAX_TRIANGLES as f64 / (2.0 * grid[0] as f64 * grid[1] as f64);
    budget.sqrt().floor().max(1.0) as u32
}

/// The finest level the adaptive mesh gives a cell of `grid`: the largest
/// power of two within the mesh's triangle budget on that grid, at most
/// [`crate::scene::mesh::ADAPTIVE_MAX_LEVEL`].
pub fn adaptive_cap(grid: [u32; 2]) -> u32 {
    let cap = dense_cap(grid).min(crate::scene::mesh::ADAPTIVE_MAX_LEVEL);
    1 << cap.max(1).ilog2()
}

/// The adaptive dense mesh's level of each cell of the `grid` patch grid
/// (row-major, `j nu + i`): the smallest power of two whose bound (the
/// cell's interior, its four sides and its diagonal, from `table`) projects
/// within `max_error_px` at the cell's nearest corner (less the
/// displacement's reach toward the eye), as the TCS's error mode picks a
/// patch's inner level; at most [`adaptive_cap`].
pub fn adaptive_levels(
    table: &ErrorTable,
    view: &ErrorView,
    max_error_px: f32,
    surface: &BaseSurface,
    model_view: &DMat4,
) -> Vec<u32> {
    use crate::surface::tess_bound::{ALONG_U, ALONG_V, DIAGONAL};
    let g = &table.grid;
    let (nu, nv) = (g.nu, g.nv);
    let cap = adaptive_cap([nu, nv]);
    let depth = |i: u32, j: u32| {
        let uv = DVec2::new(
            g.lo[0] + (g.hi[0] - g.lo[0]) * i as f64 / nu as f64,
            g.lo[1] + (g.hi[1] - g.lo[1]) * j as f64 / nv as f64,
        );
        -(model_view.transform_point3(surface.eval(uv).p).z) as f32
    };
    let row = nu as usize + 1;
    let depths: Vec<f32> = (0..=nv)
        .flat_map(|j| (0..=nu).map(move |i| (i, j)))
        .map(|(i, j)| depth(i, j))
        .collect();
    let mut out = Vec::with_capacity(nu as usize * nv as usize);
    for j in 0..nv {
        for i in 0..nu {
            let d = [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)]
                .map(|(a, b)| depths[b as usize * row + a as usize])
                .into_iter()
                .fold(f32::INFINITY, f32::min);
            let (ci, cj) = (i as i64, j as i64);
            let need = [
                ([ci, cj], INTERIOR),
                ([ci, cj], ALONG_U),
                ([ci, cj + 1], ALONG_U),
                ([ci, cj], ALONG_V),
                ([ci + 1, cj], ALONG_V),
                ([ci, cj], DIAGONAL),
            ]
            .into_iter()
            .map(|(cell, c)| error_level(table, view, max_error_px, cell, c, d))
            .fold(1.0f32, f32::max);
            out.push((need as u32).clamp(1, cap));
        }
    }
    out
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

/// Layers of rows a quad grid's table adds: per level `ku` along u, two
/// (the interior at `kv = 0..3` in the first's channels, `4..6` in the
/// second's), at the quad's `(i, j)` entry.
pub const ANISO_LAYERS: usize = 2 * LEVELS;

/// Where a quad grid's table keeps the level-1 figure of each split
/// ([`crate::surface::tess_bound::TessBound::level_one`]): the free fourth
/// channel of layer `LEVELS + LEVEL_ONE_LAYERS[d]` (`ku = 0` and `ku = 1`'s
/// second layers, whose `kv = 7` would be past the levels), at the quad's
/// `(i, j)` entry; `d` = 0 the split along `(i, j)-(i + 1, j + 1)`, 1 along
/// `(i + 1, j)-(i, j + 1)`.
pub const LEVEL_ONE_LAYERS: [usize; 2] = [1, 3];

/// Layers of rows of a grid's bound texture.
pub fn bound_layers(quads: bool) -> usize {
    if quads { LEVELS + ANISO_LAYERS } else { LEVELS }
}

/// The bound texture's size for a `[nu, nv]` patch grid: one texel per
/// grid vertex, one layer of rows per level (a quad grid's anisotropic
/// interior layers after them, [`ANISO_LAYERS`]), and one last row whose
/// first texel holds the grid's lines (`first` and `step` along u, then v:
/// the TCS finds a corner's grid vertex from its uv with them).
pub fn bound_texture_size(grid: [u32; 2], quads: bool) -> [u32; 2] {
    [grid[0] + 1, (grid[1] + 1) * bound_layers(quads) as u32 + 1]
}

/// The regular patch grid `[nu, nv]` of `surface` as the bound lays it out.
pub fn patch_grid(surface: &BaseSurface, grid: [u32; 2]) -> PatchGrid {
    let (lo, hi) = surface.uv_bounds();
    PatchGrid::regular(
        grid[0],
        grid[1],
        lo,
        hi,
        [surface.closed_u(), surface.closed_v()],
    )
}

/// Twice the base surface's sampled chord error (object units) at each
/// level `1 << k`: the grid refined `1 << k` times along both sides stands
/// for the tessellated patches (1.5 x covers the triangle domain's pattern
/// against the grid's, as [`cull_pad`] does; the rest covers the offset
/// surfaces `P + s (h - z0) n`, whose curvature radius differs from the
/// base's by `s` at most). Past 2^18 quads the error is scaled from the
/// last level measured by the square of the level ratio (it falls
/// quadratically). A plane's is 0.
pub fn level_chords(surface: &BaseSurface, nu: u32, nv: u32) -> Result<[f64; LEVELS], MeshError> {
    let mut out = [0.0; LEVELS];
    let mut last: Option<(f64, f64)> = None;
    for (k, slot) in out.iter_mut().enumerate() {
        let l = f64::from(1u32 << k);
        let (a, b) = (u64::from(nu) << k, u64::from(nv) << k);
        let c = match last {
            Some((ll, c)) if a * b > 1 << 18 => c * (ll / l) * (ll / l),
            _ => {
                let c = chord_error(surface, a as u32, b as u32)?.max;
                last = Some((l, c));
                c
            }
        };
        *slot = 2.0 * c;
    }
    Ok(out)
}

/// The error bound as the TCS reads it: object units, per grid vertex and
/// level ([`TessBound`]'s layout), `s * bound + chord`, rounded up to f32.
#[derive(Clone, Debug)]
pub struct ErrorTable {
    /// The grid the table is laid on.
    pub grid: PatchGrid,
    /// The texture's size ([`bound_texture_size`]).
    pub texture: [u32; 2],
    /// Texels, row-major.
    pub values: Vec<[f32; 4]>,
}

/// The table for `surface`'s `grid` patch grid without a derived map (the
/// adaptive dense mesh reads it on the CPU only).
pub fn error_table_for(
    surface: &BaseSurface,
    grid: [u32; 2],
    map: &HeightMap,
    m: &MaterialDesc,
) -> Result<ErrorTable, MeshError> {
    let chord = level_chords(surface, grid[0], grid[1])?;
    Ok(error_table(
        surface,
        &patch_grid(surface, grid),
        &chord,
        bound_texture_size(grid, false),
        map,
        m,
    ))
}

/// The table of a planned bound (its patch grid, base surface, chord
/// errors per level and texture size) from the material's height map.
pub fn error_table(
    surface: &BaseSurface,
    grid: &PatchGrid,
    chord: &[f64; LEVELS],
    texture: [u32; 2],
    map: &HeightMap,
    m: &MaterialDesc,
) -> ErrorTable {
    let texture = &texture;
    let g = *grid;
    // The plan's twin and prepare both ask for the table: the second finds
    // it in a small per-process memory cache keyed by everything it reads.
    let key = {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        map.texels().hash(&mut h);
        (map.width(), map.height(), map.bits() as u8).hash(&mut h);
        format!("{:?}{:?}{surface:?}", m.address, g).hash(&mut h);
        for c in chord {
            c.to_bits().hash(&mut h);
        }
        m.height_scale.to_bits().hash(&mut h);
        h.finish()
    };
    static CACHE: std::sync::Mutex<Vec<(u64, ErrorTable)>> = std::sync::Mutex::new(Vec::new());
    if let Some((_, t)) = CACHE
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .iter()
        .find(|(k, _)| *k == key)
    {
        return t.clone();
    }
    let b = TessBound::build(map, m.address, &g);
    let layer = (g.nu as usize + 1) * (g.nv as usize + 1);
    let s = m.height_scale.abs();
    let mut values: Vec<[f32; 4]> = b
        .values
        .iter()
        .enumerate()
        .map(|(n, v)| v.map(|x| ((s * x + chord[n / layer]) * (1.0 + 1e-6)) as f32))
        .collect();
    if g.quads {
        let (w, rows) = (g.nu as usize + 1, g.nv as usize + 1);
        let mut extra = vec![[0.0f32; 4]; ANISO_LAYERS * rows * w];
        for (q, a) in b.anisotropic.iter().enumerate() {
            let (i, j) = (q % g.nu as usize, q / g.nu as usize);
            for (ku, row) in a.iter().enumerate() {
                for (kv, x) in row.iter().enumerate() {
                    let layer = 2 * ku + kv / 4;
                    extra[(layer * rows + j) * w + i][kv % 4] =
                        ((s * x + chord[ku.min(kv)]) * (1.0 + 1e-6)) as f32;
                }
            }
        }
        for (q, figures) in b.level_one.iter().enumerate() {
            let (i, j) = (q % g.nu as usize, q / g.nu as usize);
            for (layer, x) in LEVEL_ONE_LAYERS.iter().zip(figures) {
                extra[(layer * rows + j) * w + i][3] = ((s * x + chord[0]) * (1.0 + 1e-6)) as f32;
            }
        }
        values.extend(extra);
    }
    // The lines row ([`bound_texture_size`]).
    values.push([g.first[0], g.step[0], g.first[1], g.step[1]].map(|x| x as f32));
    values.resize(texture[0] as usize * texture[1] as usize, [0.0; 4]);
    let table = ErrorTable {
        grid: g,
        texture: *texture,
        values,
    };
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    // A handful of tables: a scene's materials, a sweep's few views.
    if cache.len() >= 8 {
        cache.remove(0);
    }
    cache.push((key, table.clone()));
    table
}

impl ErrorTable {
    /// The patch grid's `[nu, nv]` from the texture's size.
    fn grid_size(&self) -> [u32; 2] {
        [
            self.texture[0] - 1,
            self.texture[1] / bound_layers(self.grid.quads) as u32 - 1,
        ]
    }

    /// Entry `(i, j)` (clamped to the grid) of layer `k`, channel `c`.
    fn fetch(&self, k: usize, i: i64, j: i64, c: usize) -> f32 {
        let (w, rows) = (
            self.texture[0] as i64,
            (self.texture[1] as usize / bound_layers(self.grid.quads)) as i64,
        );
        let (i, j) = (i.clamp(0, w - 1), j.clamp(0, rows - 1));
        self.values[((k as i64 * rows + j) * w + i) as usize][c]
    }
}

/// What the error mode reads of an object besides the table: its uv
/// rectangle, its uniform scale and the projection's pixels per unit.
#[derive(Clone, Copy, Debug)]
pub struct ErrorView {
    /// The `max_error_world` tunable (world units; 0: off), as uploaded.
    pub max_error_world: f32,
    /// The object's uniform scale (`object.scale.x`), as uploaded.
    pub scale: f32,
    /// `object.uv_bounds`: u_min, v_min, u_max, v_max (f32, as uploaded).
    pub uv_bounds: [f32; 4],
    /// Pixels a unit (object units) displacement at depth 1 can move on
    /// screen at most ([`pixels_per_unit`]).
    pub px_per_unit: f32,
    /// The displacement's reach toward the eye, `scale * |s| max(z0, 1 - z0)`.
    pub pad: f32,
    /// A quad patch at level 1 is drawn along the diagonal whose figure is
    /// the smaller (the TCS turns the domain where the device would draw
    /// the other one), so its interior needs only that one within the
    /// target: equal spacing only ([`ErrorView::of`]'s default; off for the
    /// fractional spacings, whose levels are not the powers of two).
    pub level_one_split: bool,
}

impl ErrorView {
    /// What the error mode reads of object `o` (material `m`) at
    /// `camera`, with the `max_error_world` target `world` (0: off).
    pub fn of(camera: &Camera, o: &ObjectDesc, m: &MaterialDesc, world: f64) -> ErrorView {
        let s = o.transform.scale.unwrap_or(1.0);
        let (lo, hi) = o.surface.uv_bounds();
        let viewport = DVec2::new(camera.width as f64, camera.height as f64);
        ErrorView {
            max_error_world: world as f32,
            scale: s as f32,
            uv_bounds: [lo[0] as f32, lo[1] as f32, hi[0] as f32, hi[1] as f32],
            px_per_unit: pixels_per_unit(&camera.projection(), viewport, s),
            pad: (s * m.height_scale.abs() * m.z0.max(1.0 - m.z0)) as f32,
            level_one_split: true,
        }
    }
}

/// The TCS's `asp_error_target`: the target in object units at depth `d`
/// (the nearer corner less the reach), `max_error_px` projected back and,
/// where `max_error_world` is set, at most it in object units.
fn error_target(v: &ErrorView, max_error_px: f32, d: f32) -> f32 {
    let target = max_error_px * d / v.px_per_unit;
    if v.max_error_world > 0.0 {
        target.min(v.max_error_world / v.scale)
    } else {
        target
    }
}

/// The TCS's `asp_px_per_unit` in f32: `max(fx W, fy H) / 2` (a length
/// across the view axis at depth 1, in pixels), times `sqrt(1 + 1/fx^2 +
/// 1/fy^2)` for the depth component of a displacement off the axis (at most
/// the frustum's corner slope), times the object's uniform scale.
pub fn pixels_per_unit(proj: &DMat4, viewport: DVec2, scale: f64) -> f32 {
    let (fx, fy) = (proj.x_axis.x as f32, proj.y_axis.y as f32);
    let k = (fx.abs() * viewport.x as f32).max(fy.abs() * viewport.y as f32) * 0.5;
    k * (1.0 + 1.0 / (fx * fx) + 1.0 / (fy * fy)).sqrt() * scale as f32
}

/// The grid vertex of unwrapped `uv` (the TCS's `asp_grid_vertex`).
fn grid_vertex(v: &ErrorView, n: [u32; 2], uv: [f32; 2]) -> [i64; 2] {
    let b = v.uv_bounds;
    let x = ((uv[0] - b[0]) / (b[2] - b[0]) * n[0] as f32 + 0.5).floor();
    let y = ((uv[1] - b[1]) / (b[3] - b[1]) * n[1] as f32 + 0.5).floor();
    [x as i64, y as i64]
}

/// The quad TCS's `asp_grid_vertex`: the grid vertex of unwrapped `uv`
/// from the table's lines row, in f32 as the shader reads it.
fn grid_vertex_lines(t: &ErrorTable, v: &ErrorView, n: [u32; 2], uv: [f32; 2]) -> [i64; 2] {
    let row = &t.values[(t.texture[1] as usize - 1) * t.texture[0] as usize];
    let b = v.uv_bounds;
    let index = |x: f32, lo: f32, hi: f32, first: f32, step: f32, n: u32| -> i64 {
        if x <= lo {
            0
        } else if x >= hi {
            i64::from(n)
        } else {
            (((x - first) / step + 0.5).floor() as i64 + 1).clamp(1, i64::from(n.max(2) - 1))
        }
    };
    [
        index(uv[0], b[0], b[2], row[0], row[1], n[0]),
        index(uv[1], b[1], b[3], row[2], row[3], n[1]),
    ]
}

/// The quad error mode's levels of one patch (corners in patch order, f32
/// as the TCS sees them): outer 0..3 (the edges u = 0, v = 0, u = 1,
/// v = 1 of the domain: corners 0-3, 0-1, 1-2, 3-2) and inner 0, 1 (each
/// the interior's level and at least its two parallel outer levels),
/// before clamping; and whether the patch stays at level 1 only by being
/// drawn along its better diagonal ([`ErrorView::level_one_split`]: the
/// worse one would miss the target).
pub fn error_levels_quad(
    t: &ErrorTable,
    v: &ErrorView,
    max_error_px: f32,
    view: [[f32; 3]; 4],
    uv: [[f32; 2]; 4],
) -> ([f32; 6], bool) {
    let cells = uv.map(|u| grid_vertex_lines(t, v, t.grid_size(), u));
    let edge = |a: usize, b: usize| {
        let depth = (-view[a][2]).min(-view[b][2]);
        edge_level(t, v, max_error_px, [cells[a], cells[b]], depth)
    };
    let o = [edge(0, 3), edge(0, 1), edge(1, 2), edge(3, 2)];
    let quad = [
        cells.iter().map(|c| c[0]).min().unwrap_or(0),
        cells.iter().map(|c| c[1]).min().unwrap_or(0),
    ];
    let depth = view.iter().map(|p| -p[2]).fold(f32::INFINITY, f32::min);
    let [mut iu, mut iv] = anisotropic_inner(
        t,
        v,
        max_error_px,
        quad,
        depth,
        [o[1].max(o[3]), o[0].max(o[2])],
        o,
    );
    let mut better = false;
    if level_one_split(t, v, max_error_px, quad, depth, o) {
        better = iu > 1.0 || iv > 1.0;
        (iu, iv) = (1.0, 1.0);
    }
    ([o[0], o[1], o[2], o[3], iu, iv], better)
}

/// The TCS's level-1 split (`asp_level_one_split`): every outer level is
/// 1 and the better diagonal's level-1 figure (table entry `cell`,
/// [`LEVEL_ONE_LAYERS`]) meets the target at `depth`, so the patch is
/// drawn at level 1 along that diagonal (two triangles, the fewest a quad
/// emits); false where [`ErrorView::level_one_split`] is off.
fn level_one_split(
    t: &ErrorTable,
    v: &ErrorView,
    max_error_px: f32,
    cell: [i64; 2],
    depth: f32,
    outer: [f32; 4],
) -> bool {
    let d = depth - v.pad;
    if !v.level_one_split || d <= 0.0 || outer.iter().any(|&o| o > 1.0) {
        return false;
    }
    let f = LEVEL_ONE_LAYERS.map(|k| t.fetch(LEVELS + k, cell[0], cell[1], 3));
    f[0].min(f[1]) <= error_target(v, max_error_px, d)
}

/// The quad TCS's `asp_error_inner_quad`: the inner levels `(Lu, Lv)`,
/// each at least `outer[a]` (the largest of its two parallel outer
/// levels), whose anisotropic interior bound meets the target at `depth`
/// ([`error_target`]) with the fewest triangles the tessellator emits
/// given the outer levels `edges` ([`quad_triangles_f32`]); of equal cost
/// the one with the smaller bound, then the first in `(ku, kv)` order;
/// 64 x 64 where none does.
fn anisotropic_inner(
    t: &ErrorTable,
    v: &ErrorView,
    max_error_px: f32,
    cell: [i64; 2],
    depth: f32,
    outer: [f32; 2],
    edges: [f32; 4],
) -> [f32; 2] {
    let d = depth - v.pad;
    if d <= 0.0 {
        return [64.0; 2];
    }
    let target = error_target(v, max_error_px, d);
    let outer_sum = edges[0] + edges[1] + edges[2] + edges[3];
    let outer_ones = edges[0].max(edges[1]).max(edges[2].max(edges[3])) <= 1.0;
    let mut best = [64.0f32; 2];
    let (mut best_cost, mut best_bound) = (1e30f32, 1e30f32);
    for ku in 0..LEVELS {
        let lu = ((1u32 << ku) as f32).max(outer[0]);
        for kv in 0..LEVELS {
            let layer = LEVELS + 2 * ku + kv / 4;
            let b = t.fetch(layer, cell[0], cell[1], kv % 4);
            if b <= target {
                let lv = ((1u32 << kv) as f32).max(outer[1]);
                let cost = quad_triangles_f32(lu, lv, outer_sum, outer_ones);
                if cost < best_cost || (cost == best_cost && b < best_bound) {
                    best = [lu, lv];
                    best_cost = cost;
                    best_bound = b;
                }
            }
        }
    }
    best
}

/// The TCS's `asp_quad_triangles`: the triangles a quad patch emits at
/// inner levels `lu`, `lv` (equal spacing) with outer levels summing to
/// `outer_sum` (all 1 where `outer_ones`), in f32 as the TCS ranks them;
/// [`triangles_of_quad`] for integer levels.
fn quad_triangles_f32(lu: f32, lv: f32, outer_sum: f32, outer_ones: bool) -> f32 {
    if outer_ones && lu <= 1.0 && lv <= 1.0 {
        return 2.0;
    }
    outer_sum + 2.0 * ((lu.max(2.0) - 1.0) * (lv.max(2.0) - 1.0) - 1.0)
}

/// Triangles the tessellator emits for a quad patch with integer levels
/// (equal spacing): outer `o` (edges u = 0, v = 0, u = 1, v = 1), inner
/// `n` (along u, along v). All ones: the two halves of the quad.
/// Otherwise an inner level of 1 is 2, the inner rectangle's
/// `(n0 - 2) x (n1 - 2)` quads are two triangles each, and each outer edge
/// meets the inner rectangle's side with one triangle per segment of both.
pub fn triangles_of_quad(o: [u32; 4], n: [u32; 2]) -> u64 {
    if n.iter().all(|&x| x <= 1) && o.iter().all(|&x| x <= 1) {
        return 2;
    }
    let (a, b) = (u64::from(n[0].max(2) - 2), u64::from(n[1].max(2) - 2));
    2 * a * b + o.iter().map(|&x| u64::from(x)).sum::<u64>() + 2 * a + 2 * b
}

/// The TCS's `asp_error_level`: the smallest level `1 << k` whose bound
/// (entry `cell`, channel `c`) projects within `max_error_px` at `depth`.
fn error_level(
    t: &ErrorTable,
    v: &ErrorView,
    max_error_px: f32,
    cell: [i64; 2],
    c: usize,
    depth: f32,
) -> f32 {
    let d = depth - v.pad;
    if d <= 0.0 {
        return 64.0;
    }
    let target = error_target(v, max_error_px, d);
    let mut k = 0;
    while k < LEVELS - 1 && t.fetch(k, cell[0], cell[1], c) > target {
        k += 1;
    }
    (1u32 << k) as f32
}

/// The TCS's `asp_error_edge` from the edge's two grid vertices: its
/// channel by direction (along u, along v, a triangle's diagonal) at the
/// lower vertex, projected at `depth`.
fn edge_level(
    t: &ErrorTable,
    v: &ErrorView,
    max_error_px: f32,
    [ca, cb]: [[i64; 2]; 2],
    depth: f32,
) -> f32 {
    use crate::surface::tess_bound::{ALONG_U, ALONG_V, DIAGONAL};
    let (cell, c) = if ca[1] == cb[1] {
        ([ca[0].min(cb[0]), ca[1]], ALONG_U)
    } else if ca[0] == cb[0] {
        ([ca[0], ca[1].min(cb[1])], ALONG_V)
    } else {
        ([ca[0].min(cb[0]), ca[1].min(cb[1])], DIAGONAL)
    };
    error_level(t, v, max_error_px, cell, c, depth)
}

/// The error mode's levels of one patch (corners' view positions and
/// uvs, f32 as the TCS sees them): outer 0..2 and inner, before clamping.
pub fn error_levels(
    t: &ErrorTable,
    v: &ErrorView,
    max_error_px: f32,
    view: [[f32; 3]; 3],
    uv: [[f32; 2]; 3],
) -> [f32; 4] {
    let cells = uv.map(|u| grid_vertex(v, t.grid_size(), u));
    let edge = |a: usize, b: usize| {
        let depth = (-view[a][2]).min(-view[b][2]);
        edge_level(t, v, max_error_px, [cells[a], cells[b]], depth)
    };
    let (o0, o1, o2) = (edge(1, 2), edge(2, 0), edge(0, 1));
    let quad = [
        cells[0][0].min(cells[1][0]).min(cells[2][0]),
        cells[0][1].min(cells[1][1]).min(cells[2][1]),
    ];
    let depth = (-view[0][2]).min(-view[1][2]).min(-view[2][2]);
    let inner = error_level(t, v, max_error_px, quad, INTERIOR, depth);
    [o0, o1, o2, inner.max(o0).max(o1).max(o2)]
}

/// Triangles the tessellator emits for a triangle patch with integer
/// levels (equal spacing): outer `o`, inner `n`. Rings of `m, m - 2, ..`
/// segments a side; the outer ring meets the first inner one with
/// `sum o + 3 (n - 2)` triangles, each further ring `3 (2 m - 2)`, an odd
/// level's centre is one triangle.
pub fn triangles_of(o: [u32; 3], n: u32) -> u64 {
    if n <= 1 && o.iter().all(|&x| x <= 1) {
        return 1;
    }
    // An inner level of 1 with an outer level past 1 tessellates as 2.
    let n = n.max(2);
    let mut t = u64::from(o[0] + o[1] + o[2]) + 3 * u64::from(n - 2);
    let mut m = n - 2;
    while m >= 2 {
        t += 3 * u64::from(2 * m - 2);
        m -= 2;
    }
    if n % 2 == 1 {
        t += 1;
    }
    t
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
    /// Triangles the tessellator emits with equal spacing, every patch
    /// drawn (before culling); `None` for the fractional spacings.
    pub triangles: Option<u64>,
    /// `error` mode: `(level, patch edges)` after clamping, by level (each
    /// shared edge counted once per patch); empty in other modes.
    pub edge_levels: Vec<(u32, u64)>,
    /// `error` mode on quads: patches kept at level 1 (two triangles) by
    /// being drawn along their better diagonal, where the worse one would
    /// have needed the interior refined ([`ErrorView::level_one_split`]).
    pub better_diagonal: u64,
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
    /// Error mode's target, the largest projected deviation in pixels.
    pub max_error_px: f64,
    /// Error mode's world target (world units; 0: off).
    pub max_error_world: f64,
    /// The spacing tunable's index (0: equal).
    pub spacing: usize,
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
            max_error_px: param("max_error_px"),
            max_error_world: if tunables.has("max_error_world") {
                param("max_error_world")
            } else {
                0.0
            },
            spacing: param("spacing") as usize,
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

/// Predicts the TCS's factors for every patch of `mesh` (before culling);
/// `error`: the error mode's table and view (`None` in other modes);
/// `quads`: the mesh's patches are quads (4 indices each), else triangles.
#[allow(clippy::too_many_arguments)]
pub fn predict(
    name: &str,
    p: &FactorParams,
    mesh: &Mesh,
    model_view: &DMat4,
    camera: &Camera,
    max_level: u32,
    error: Option<(&ErrorTable, ErrorView)>,
    quads: bool,
) -> TessReport {
    if quads {
        return predict_quads(name, p, mesh, model_view, camera, max_level, error);
    }
    let proj = camera.projection();
    let viewport = DVec2::new(camera.width as f64, camera.height as f64);
    let view: Vec<DVec3> = mesh
        .vertices
        .iter()
        .map(|v| model_view.transform_point3(DVec3::from(v.position.map(f64::from))))
        .collect();
    let uv = unwrapped_uvs(mesh);
    let max = max_level as f64;
    let mut tally = Tally::new(error.is_some());
    for tri in mesh.indices.chunks_exact(3) {
        let c = [0, 1, 2].map(|k| tri[k] as usize);
        let raw = triangle_factors(p, error.as_ref(), &proj, viewport, mesh, &view, &uv, c);
        let over = raw[..3].iter().any(|&f| f > max);
        let [outer @ .., inner] = raw.map(|f| f.clamp(1.0, max));
        let ceil = |f: f64| f.ceil() as u32;
        tally.patch(&outer, over, triangles_of(outer.map(ceil), ceil(inner)));
    }
    tally.report(name, p, mesh.indices.len() / 3, max_level)
}

/// The TCS's factors of triangle patch `c` (corner indices into `mesh`;
/// `view`, `uv` its vertices' view positions and unwrapped uvs) before
/// clamping: outer 0..2 and inner; the error mode's from `error`, else
/// each edge's [`edge_factor`] and, inner, their largest.
#[allow(clippy::too_many_arguments)]
fn triangle_factors(
    p: &FactorParams,
    error: Option<&(&ErrorTable, ErrorView)>,
    proj: &DMat4,
    viewport: DVec2,
    mesh: &Mesh,
    view: &[DVec3],
    uv: &[DVec2],
    c: [usize; 3],
) -> [f64; 4] {
    if let Some((t, v)) = error {
        return error_levels(
            t,
            v,
            p.max_error_px as f32,
            c.map(|k| view[k].as_vec3().to_array()),
            c.map(|k| mesh.vertices[k].uv),
        )
        .map(f64::from);
    }
    let o = [(1, 2), (2, 0), (0, 1)].map(|(a, b)| {
        edge_factor(
            p, proj, viewport, view[c[a]], view[c[b]], uv[c[a]], uv[c[b]],
        )
    });
    [o[0], o[1], o[2], o[0].max(o[1]).max(o[2])]
}

/// What [`predict`] adds up over the patches.
struct Tally {
    clamped: u64,
    lo: f64,
    hi: f64,
    triangles: u64,
    /// Edges by level, `1 << k` at `k` (error mode only).
    histogram: Option<[u64; 32]>,
    /// Quad patches kept at level 1 by their better diagonal.
    better_diagonal: u64,
}

impl Tally {
    fn new(error: bool) -> Tally {
        Tally {
            clamped: 0,
            lo: f64::INFINITY,
            hi: 0.0,
            triangles: 0,
            histogram: error.then_some([0; 32]),
            better_diagonal: 0,
        }
    }

    /// One patch: its clamped outer levels, whether one exceeded the
    /// device's maximum, the triangles it emits.
    fn patch(&mut self, outer: &[f64], over: bool, triangles: u64) {
        for &f in outer {
            self.lo = self.lo.min(f);
            self.hi = self.hi.max(f);
            if let Some(h) = &mut self.histogram {
                h[(f as u32).max(1).ilog2() as usize] += 1;
            }
        }
        self.triangles += triangles;
        self.clamped += over as u64;
    }

    fn report(self, name: &str, p: &FactorParams, patches: usize, max_level: u32) -> TessReport {
        TessReport {
            object: name.to_string(),
            mode: tess_modes()
                .get(p.mode)
                .map_or("?".to_string(), |s| s.to_string()),
            patches: patches as u64,
            clamped: self.clamped,
            min_factor: if self.lo.is_finite() { self.lo } else { 0.0 },
            max_factor: self.hi,
            max_level,
            triangles: (p.spacing == 0).then_some(self.triangles),
            edge_levels: self
                .histogram
                .unwrap_or([0; 32])
                .iter()
                .enumerate()
                .filter(|(_, n)| **n > 0)
                .map(|(k, n)| (1u32 << k, *n))
                .collect(),
            better_diagonal: self.better_diagonal,
        }
    }
}

/// [`predict`] for quad patches: outer levels per edge (u = 0, v = 0,
/// u = 1, v = 1), inner levels the largest of each pair of parallel outer
/// ones (and the interior's, in error mode).
fn predict_quads(
    name: &str,
    p: &FactorParams,
    mesh: &Mesh,
    model_view: &DMat4,
    camera: &Camera,
    max_level: u32,
    error: Option<(&ErrorTable, ErrorView)>,
) -> TessReport {
    let proj = camera.projection();
    let viewport = DVec2::new(camera.width as f64, camera.height as f64);
    let view: Vec<DVec3> = mesh
        .vertices
        .iter()
        .map(|v| model_view.transform_point3(DVec3::from(v.position.map(f64::from))))
        .collect();
    let max = max_level as f64;
    let mut tally = Tally::new(error.is_some());
    let error = error.map(|(t, v)| {
        let v = ErrorView {
            level_one_split: p.spacing == 0,
            ..v
        };
        (t, v)
    });
    const EDGES: [(usize, usize); 4] = [(0, 3), (0, 1), (1, 2), (3, 2)];
    for quad in mesh.indices.chunks_exact(4) {
        let corner = |c: usize| quad[c] as usize;
        let raw: [f64; 6] = if let Some((t, v)) = &error {
            let (levels, better) = error_levels_quad(
                t,
                v,
                p.max_error_px as f32,
                [0, 1, 2, 3].map(|c| view[corner(c)].as_vec3().to_array()),
                [0, 1, 2, 3].map(|c| mesh.vertices[corner(c)].uv),
            );
            tally.better_diagonal += u64::from(better);
            levels.map(f64::from)
        } else {
            let uv = |c: usize| {
                let u = mesh.vertices[corner(c)].uv;
                DVec2::new(u[0] as f64, u[1] as f64)
            };
            let o = EDGES.map(|(a, b)| {
                edge_factor(
                    p,
                    &proj,
                    viewport,
                    view[corner(a)],
                    view[corner(b)],
                    uv(a),
                    uv(b),
                )
            });
            [o[0], o[1], o[2], o[3], o[1].max(o[3]), o[0].max(o[2])]
        };
        let over = raw.iter().take(4).any(|&f| f > max);
        let levels = raw.map(|f| f.clamp(1.0, max));
        let ceil = |f: f64| f.ceil() as u32;
        let triangles = triangles_of_quad(
            [levels[0], levels[1], levels[2], levels[3]].map(ceil),
            [levels[4], levels[5]].map(ceil),
        );
        tally.patch(&levels[..4], over, triangles);
    }
    tally.report(name, p, mesh.indices.len() / 4, max_level)
}

/// What a tessellated object's levels imply on one view: the error mode's
/// own bound (the regular-grid interpolant's largest deviation from the
/// bilinear height, [`crate::surface::tess_bound::LevelProbe`], times `s`
/// plus the base's chord error) evaluated at the levels another factor mode
/// emits there, and projected as the error mode projects it (the TCS's
/// `asp_error_level`: at the nearer corner, less the displacement's reach).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ImpliedBound {
    /// The largest projected bound of the patches that reach the viewport,
    /// pixels (every pixel they draw is within it).
    pub max_px: f64,
    /// The patches that reach the viewport.
    pub patches: u64,
    /// Of them, those whose projected bound is over the target asked for.
    pub over: u64,
}

/// The patch grid's vertex of unwrapped `uv` (f64; [`grid_vertex`]).
fn grid_cell(g: &PatchGrid, uv: [f32; 2]) -> [u32; 2] {
    let at = |a: usize, n: u32| {
        let t = (f64::from(uv[a]) - g.lo[a]) / (g.hi[a] - g.lo[a]);
        ((t * f64::from(n) + 0.5).floor().max(0.0) as u32).min(n)
    };
    [at(0, g.nu), at(1, g.nv)]
}

/// The figure of the edge between grid vertices `a` and `b` at `level`:
/// along u, along v (from the quad on either side that has it) or the
/// quad's diagonal.
fn edge_deviation(
    dev: &mut impl FnMut(u32, u32, u32) -> crate::surface::tess_bound::Deviation,
    g: &PatchGrid,
    [a, b]: [[u32; 2]; 2],
    level: u32,
) -> f64 {
    let (i, j) = (a[0].min(b[0]), a[1].min(b[1]));
    if a[1] == b[1] {
        let i = i.min(g.nu - 1);
        return if j < g.nv {
            dev(i, j, level).bottom
        } else {
            dev(i, j - 1, level).top
        };
    }
    if a[0] == b[0] {
        let j = j.min(g.nv - 1);
        return if i < g.nu {
            dev(i, j, level).left
        } else {
            dev(i - 1, j, level).right
        };
    }
    dev(i.min(g.nu - 1), j.min(g.nv - 1), level).diagonal
}

/// Whether a patch with these view-space corners, each moved along its
/// normal anywhere in `reach` (object units), can reach the viewport: the
/// bounding box of the projected prism corners meets it, or a corner lies
/// behind the eye.
fn reaches_viewport(
    proj: &DMat4,
    viewport: DVec2,
    corners: &[(DVec3, DVec3)],
    reach: [f64; 2],
) -> bool {
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for (p, n) in corners {
        for r in reach {
            let c = *proj * (*p + *n * r).extend(1.0);
            if c.w <= 1e-9 {
                return true;
            }
            let s = (c.truncate().truncate() / c.w + DVec2::ONE) * (0.5 * viewport);
            lo = lo.min(s);
            hi = hi.max(s);
        }
    }
    hi.x >= 0.0 && hi.y >= 0.0 && lo.x <= viewport.x && lo.y <= viewport.y
}

/// The bound the factor mode of `p` implies on this view for an object on
/// `surface` drawn as the `[nu, nv]` grid of triangle patches, with
/// height map `map` and material `m` (object scale `scale`; `model_view`
/// and `camera` the view; factors clamp at `max_level`), against the
/// target `target_px`; `None` where it has no such bound: the error mode
/// (its own bound holds), the fractional spacings (no integer level), an
/// imported mesh (no patch grid).
#[allow(clippy::too_many_arguments)]
pub fn implied_bound(
    p: &FactorParams,
    surface: &BaseSurface,
    [nu, nv]: [u32; 2],
    map: &HeightMap,
    m: &MaterialDesc,
    model_view: &DMat4,
    camera: &Camera,
    scale: f64,
    max_level: u32,
    target_px: f64,
) -> Result<Option<ImpliedBound>, MeshError> {
    if tess_modes().get(p.mode) == Some(&"error")
        || p.spacing != 0
        || matches!(surface, BaseSurface::Gltf(_))
    {
        return Ok(None);
    }
    let mesh = Mesh::tessellate(surface, nu, nv)?;
    let g = patch_grid(surface, [nu, nv]);
    let probe = crate::surface::tess_bound::LevelProbe::new(map, m.address, &g);
    let g = *probe.grid();
    let chord = level_chords(surface, g.nu, g.nv)?;
    let mut memo = std::collections::HashMap::new();
    let mut dev =
        |i: u32, j: u32, l: u32| *memo.entry((i, j, l)).or_insert_with(|| probe.quad(i, j, l));
    let proj = camera.projection();
    let viewport = DVec2::new(camera.width as f64, camera.height as f64);
    let ppu = f64::from(pixels_per_unit(&proj, viewport, scale));
    let s = m.height_scale.abs();
    let pad = scale * s * m.z0.max(1.0 - m.z0);
    let reach = [-m.height_scale * m.z0, m.height_scale * (1.0 - m.z0)];
    let view = view_vertices(&mesh, model_view);
    let uvs = unwrapped_uvs(&mesh);
    // Projected: object units at the nearer depth, less the reach.
    let px = |figure: f64, level: u32, depth: f64| {
        let d = depth - pad;
        if d <= 0.0 {
            return f64::INFINITY;
        }
        (s * figure * (1.0 + 1e-6) + chord[level.max(1).ilog2().min(LEVELS as u32 - 1) as usize])
            * ppu
            / d
    };
    let max = f64::from(max_level);
    let mut out = ImpliedBound {
        max_px: 0.0,
        patches: 0,
        over: 0,
    };
    for tri in mesh.indices.chunks_exact(3) {
        let c = [0, 1, 2].map(|k| tri[k] as usize);
        if !reaches_viewport(&proj, viewport, &c.map(|k| view[k]), reach) {
            continue;
        }
        let cells = c.map(|k| grid_cell(&g, mesh.vertices[k].uv));
        let depth = |a: usize, b: usize| (-view[c[a]].0.z).min(-view[c[b]].0.z);
        let mut worst = 0.0f64;
        let mut inner = 1;
        for (a, b) in [(1, 2), (2, 0), (0, 1)] {
            let f = edge_factor(
                p,
                &proj,
                viewport,
                view[c[a]].0,
                view[c[b]].0,
                uvs[c[a]],
                uvs[c[b]],
            );
            let level = f.clamp(1.0, max).ceil() as u32;
            inner = inner.max(level);
            let e = edge_deviation(&mut dev, &g, [cells[a], cells[b]], level);
            worst = worst.max(px(e, level, depth(a, b)));
        }
        let q = [
            cells.iter().map(|x| x[0]).min().unwrap_or(0).min(g.nu - 1),
            cells.iter().map(|x| x[1]).min().unwrap_or(0).min(g.nv - 1),
        ];
        let nearest = depth(0, 1).min(-view[c[2]].0.z);
        worst = worst.max(px(dev(q[0], q[1], inner).interior, inner, nearest));
        out.patches += 1;
        out.over += u64::from(worst > target_px);
        out.max_px = out.max_px.max(worst);
    }
    Ok(Some(out))
}

/// The triangles the tessellator emits (equal spacing) for the patches
/// of an object on `surface`, drawn as the `[nu, nv]` grid of triangle
/// patches with material `m` (object scale `scale`; `model_view` and
/// `camera` the view; factors clamp at `max_level`), that reach the
/// viewport ([`implied_bound`]'s patches), at the levels factor mode `p`
/// gives them: [`predict`]'s per-patch levels (the error mode's from
/// `error`, its table and view), without the patches the frustum culls.
/// `None` for the fractional spacings (no integer level) and an imported
/// mesh.
#[allow(clippy::too_many_arguments)]
pub fn triangles_in_view(
    p: &FactorParams,
    error: Option<(&ErrorTable, ErrorView)>,
    surface: &BaseSurface,
    [nu, nv]: [u32; 2],
    m: &MaterialDesc,
    model_view: &DMat4,
    camera: &Camera,
    max_level: u32,
) -> Result<Option<u64>, MeshError> {
    if p.spacing != 0 || matches!(surface, BaseSurface::Gltf(_)) {
        return Ok(None);
    }
    let mesh = Mesh::tessellate(surface, nu, nv)?;
    let proj = camera.projection();
    let viewport = DVec2::new(camera.width as f64, camera.height as f64);
    let reach = [-m.height_scale * m.z0, m.height_scale * (1.0 - m.z0)];
    let view = view_vertices(&mesh, model_view);
    let pos: Vec<DVec3> = view.iter().map(|v| v.0).collect();
    let uvs = unwrapped_uvs(&mesh);
    let max = f64::from(max_level);
    let mut triangles = 0;
    for tri in mesh.indices.chunks_exact(3) {
        let c = [0, 1, 2].map(|k| tri[k] as usize);
        if !reaches_viewport(&proj, viewport, &c.map(|k| view[k]), reach) {
            continue;
        }
        let raw = triangle_factors(p, error.as_ref(), &proj, viewport, &mesh, &pos, &uvs, c);
        let [o0, o1, o2, inner] = raw.map(|f| f.clamp(1.0, max).ceil() as u32);
        triangles += triangles_of([o0, o1, o2], inner);
    }
    Ok(Some(triangles))
}

/// `mesh`'s vertices in view space under `model_view`: position, normal.
fn view_vertices(mesh: &Mesh, model_view: &DMat4) -> Vec<(DVec3, DVec3)> {
    mesh.vertices
        .iter()
        .map(|v| {
            let p = DVec3::from(v.position.map(f64::from));
            let n = DVec3::from(v.normal.map(f64::from));
            (
                model_view.transform_point3(p),
                model_view.transform_vector3(n),
            )
        })
        .collect()
}

/// `mesh`'s unwrapped uvs, f64.
fn unwrapped_uvs(mesh: &Mesh) -> Vec<DVec2> {
    mesh.vertices
        .iter()
        .map(|v| DVec2::new(v.uv[0] as f64, v.uv[1] as f64))
        .collect()
}

/// The view matrix of object `o` (its translation, rotation and uniform
/// scale) under `camera`: object space to view space.
pub fn object_model_view(camera: &Camera, o: &ObjectDesc) -> DMat4 {
    let rotation = crate::scene::rotation(&o.transform);
    let scale = o.transform.scale.unwrap_or(1.0);
    camera.view_from_offset(DVec3::from(o.transform.translation))
        * DMat4::from_mat3(rotation)
        * DMat4::from_scale(DVec3::splat(scale))
}
