//! Where tess-displacement's quad error mode spends its primitives, from
//! the CPU twin (no GPU): per patch of the scene's first object (a plane
//! or another analytic base, with a height map), the levels the TCS picks
//! (`render::tess::error_levels_quad`), how many inner levels are no finer
//! than their parallel outer edges, and the patch's screen texel size; the
//! triangles by depth band (the patch's nearest corner, half a unit wide)
//! and by inner level pair, over the patches whose displaced box reaches
//! the viewport (the GPU culls the rest by the frustum and the normal
//! cone, so its count is lower); and, over the inner patches (not the
//! partial first and last along an axis), the quantiles of the interior
//! bound projected to pixels at one segment per texel and at one per two
//! texels, as the TCS projects it (nearest corner, less the displacement's
//! reach).
//!
//! Run: `cargo run --release --example tess_primitives -- assets/scenes/terrain.toml 512 28 8 0.5`
//! (scene, image side, camera elevation in degrees or `-`, `patch_texels`,
//! `max_error_px`).

use asperity::render::plan::object_model_view;
use asperity::render::tess;
use asperity::scene::desc::SceneDesc;
use asperity::scene::maps::material_height;
use asperity::scene::mesh::Mesh;
use asperity::surface::TexelSource;
use asperity::surface::tess_bound;
use asperity::technique::Catalog;
use glam::{DVec2, DVec3};

#[path = "support/args.rs"]
mod args;
use args::{Args, view_sets};

fn main() -> anyhow::Result<()> {
    let args = Args::from_env();
    let scene = args.text(0, "assets/scenes/terrain.toml");
    let side: u32 = args.parse(1, "512")?;
    let elevation = args.text(2, "-");
    let pt: f64 = args.parse(3, "8")?;
    let err: f32 = args.parse(4, "0.5")?;
    let sets = view_sets(side, &elevation);
    let loaded = SceneDesc::load(std::path::Path::new(&scene), &sets, &Catalog)?;
    let camera = asperity::scene::camera(&loaded.desc);
    let o = &loaded.desc.objects[0];
    let m = &loaded.desc.materials[&o.material];
    let map = material_height(&loaded, &o.material, m)?.expect("a height map");
    let (w, h) = (map.width(), map.height());
    let grid = tess::quad_grid(&o.surface, w, h, pt);
    let chord = tess::level_chords(&o.surface, grid.nu, grid.nv)?;
    let texture = tess::bound_texture_size([grid.nu, grid.nv], true);
    let table = tess::error_table(&o.surface, &grid, &chord, texture, &map, m);
    let mesh = Mesh::quad_patches(&o.surface, &grid)?;
    let mv = object_model_view(&camera, o);
    let s = o.transform.scale.unwrap_or(1.0);
    let viewport = DVec2::new(camera.width as f64, camera.height as f64);
    let (lo, hi) = o.surface.uv_bounds();
    let view = tess::ErrorView {
        max_error_world: 0.0,
        scale: s as f32,
        uv_bounds: [lo[0] as f32, lo[1] as f32, hi[0] as f32, hi[1] as f32],
        px_per_unit: tess::pixels_per_unit(&camera.projection(), viewport, s),
        pad: (s * m.height_scale.abs() * m.z0.max(1.0 - m.z0)) as f32,
    };
    let sh = m.height_scale;
    let texel_world = {
        let p0 = o.surface.eval(DVec2::new(0.5, 0.5)).p;
        let p1 = o.surface.eval(DVec2::new(0.5 + 1.0 / w as f64, 0.5)).p;
        (p1 - p0).length() * s
    };
    let mut t = Tally::default();
    let k_full = (grid.texels[0] as u32).max(1).ilog2() as usize;
    let rows = grid.nv as usize + 1;
    let cols = grid.nu as usize + 1;
    let aniso = |q: usize, k: usize| {
        let (i, j) = (q % grid.nu as usize, q / grid.nu as usize);
        let layer = tess_bound::LEVELS + 2 * k + k / 4;
        f64::from(table.values[(layer * rows + j) * cols + i][k % 4])
    };
    for (q, quad) in mesh.indices.chunks_exact(4).enumerate() {
        t.patches += 1;
        let v = |c: usize| &mesh.vertices[quad[c] as usize];
        let base: Vec<DVec3> = (0..4)
            .map(|c| DVec3::from(v(c).position.map(f64::from)))
            .collect();
        let normal: Vec<DVec3> = (0..4)
            .map(|c| DVec3::from(v(c).normal.map(f64::from)))
            .collect();
        let uv: [[f32; 2]; 4] = [0, 1, 2, 3].map(|c| v(c).uv);
        // The patch's texels (and their bilinear neighbours): height range.
        let (u0, u1) = (uv[0][0].min(uv[2][0]) as f64, uv[0][0].max(uv[2][0]) as f64);
        let (v0, v1) = (uv[0][1].min(uv[2][1]) as f64, uv[0][1].max(uv[2][1]) as f64);
        let (mut hmin, mut hmax) = (f64::INFINITY, f64::NEG_INFINITY);
        let ix = |x: f64, n: u32| (x * n as f64 - 0.5).floor() as i64;
        for j in ix(v0, h)..=ix(v1, h) + 1 {
            for i in ix(u0, w)..=ix(u1, w) + 1 {
                let texel = map.fetch(i.rem_euclid(w as i64) as u32, j.rem_euclid(h as i64) as u32);
                hmin = hmin.min(texel);
                hmax = hmax.max(texel);
            }
        }
        let mut inside = false;
        for (p, n) in base.iter().zip(&normal) {
            for hh in [hmin, hmax] {
                let q = *p + *n * (sh * (hh - m.z0));
                if let Some((px, _)) = camera.project(q) {
                    inside |= px.x >= -8.0
                        && px.y >= -8.0
                        && px.x <= viewport.x + 8.0
                        && px.y <= viewport.y + 8.0;
                }
            }
        }
        if !inside {
            continue;
        }
        t.visible += 1;
        let view_pos: [[f32; 3]; 4] =
            [0, 1, 2, 3].map(|c| mv.transform_point3(base[c]).as_vec3().to_array());
        let l =
            tess::error_levels_quad(&table, &view, err, view_pos, uv).map(|x| x.clamp(1.0, 64.0));
        let ceil = |f: f32| f.ceil() as u32;
        let tris =
            tess::triangles_of_quad([l[0], l[1], l[2], l[3]].map(ceil), [l[4], l[5]].map(ceil));
        t.total += tris;
        let outer_u = l[1].max(l[3]);
        let outer_v = l[0].max(l[2]);
        let by_edges = (l[4] <= outer_u) as u64 + (l[5] <= outer_v) as u64;
        t.forced += by_edges;
        if l[4] != l[5] {
            t.aniso_cells += 1;
        }
        let depth = view_pos
            .iter()
            .map(|p| -p[2] as f64)
            .fold(f64::INFINITY, f64::min);
        let px = view.px_per_unit as f64 / (depth - view.pad as f64).max(1e-6);
        // Inner patches only (the first and last along an axis are partial).
        let (qi, qj) = (q as u32 % grid.nu, q as u32 / grid.nu);
        if qi > 0 && qj > 0 && qi + 1 < grid.nu && qj + 1 < grid.nv && k_full > 0 {
            t.at_full.push(aniso(q, k_full) * px);
            t.at_half.push(aniso(q, k_full - 1) * px);
        }
        let band = (depth * 2.0).floor() / 2.0;
        let px_per_texel = view.px_per_unit as f64 / (depth * 1.16) * texel_world;
        match t.bands.iter_mut().find(|b| b.0 == band) {
            Some(b) => {
                b.1 += 1;
                b.2 += tris;
                b.3 += (px_per_texel * 100.0) as u64;
            }
            None => t
                .bands
                .push((band, 1, tris, (px_per_texel * 100.0) as u64, 0)),
        }
        let e = t.pairs.entry((ceil(l[4]), ceil(l[5]))).or_default();
        e.0 += 1;
        e.1 += tris;
    }
    let header = format!(
        "{scene} {side}x{side} elevation {elevation}, patch_texels {pt} ({}x{} patches, {} of {} reach the viewport), max_error_px {err}",
        grid.nu, grid.nv, t.visible, t.patches
    );
    t.print(&header);
    Ok(())
}

/// What the walk over the patches counts.
#[derive(Default)]
struct Tally {
    /// Per band of the patch's nearest depth: (band, patches, triangles,
    /// px per texel x 100 summed, unused).
    bands: Vec<(f64, u64, u64, u64, u64)>,
    /// Per inner level pair: (patches, triangles).
    pairs: std::collections::BTreeMap<(u32, u32), (u64, u64)>,
    total: u64,
    forced: u64,
    aniso_cells: u64,
    patches: u64,
    visible: u64,
    /// Per inner patch, the screen deviation (px) of its interior at one
    /// segment per texel and at one per two texels, projected as the TCS does.
    at_full: Vec<f64>,
    at_half: Vec<f64>,
}

impl Tally {
    /// Prints the quantiles, the summary line (after `header`) and the two tables.
    fn print(&mut self, header: &str) {
        self.bands.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (name, v) in [
            ("one segment per texel", &mut self.at_full),
            ("one per two texels", &mut self.at_half),
        ] {
            v.sort_by(f64::total_cmp);
            let q = |f: f64| {
                v.get(((v.len() as f64 - 1.0) * f).round() as usize)
                    .copied()
                    .unwrap_or(f64::NAN)
            };
            println!(
                "interior bound at {name}, px over {} inner visible patches: min {:.3}, p10 {:.3}, p25 {:.3}, median {:.3}, p75 {:.3}, p90 {:.3}, max {:.3}",
                v.len(),
                q(0.0),
                q(0.1),
                q(0.25),
                q(0.5),
                q(0.75),
                q(0.9),
                q(1.0)
            );
        }
        println!(
            "{header}: {} triangles; {} of {} inner levels no finer than their parallel edges; {} anisotropic patches",
            self.total,
            self.forced,
            2 * self.visible,
            self.aniso_cells
        );
        println!("| depth from | patches | triangles | share | px per texel (mean) |");
        println!("|---|---|---|---|---|");
        for b in &self.bands {
            println!(
                "| {:.1} | {} | {} | {:.3} | {:.2} |",
                b.0,
                b.1,
                b.2,
                b.2 as f64 / self.total as f64,
                b.3 as f64 / 100.0 / b.1 as f64
            );
        }
        println!("| inner (Lu, Lv) | patches | triangles | share |");
        println!("|---|---|---|---|");
        for ((a, b), (n, t)) in &self.pairs {
            println!(
                "| {a} x {b} | {n} | {t} | {:.3} |",
                *t as f64 / self.total as f64
            );
        }
    }
}
