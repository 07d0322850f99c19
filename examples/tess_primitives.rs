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
//! reach); and the patches whose outer levels are all 1 but whose
//! interior refines them (the level-1 bound takes the worse of the quad's
//! two diagonals, the implementation's choice), with how many of those the
//! better diagonal alone would serve (sampled over the patch).
//!
//! Run: `cargo run --release --example tess_primitives -- assets/scenes/terrain.toml 512 28 8 0.5`
//! (scene, image side, camera elevation in degrees or `-`, `patch_texels`,
//! `max_error_px`, optionally `max_error_world`, default 0: off).
//!
//! With a last argument `quadtree`
//! (`cargo run --release --example tess_primitives -- assets/scenes/terrain.toml 512 10 2 0.5 0.0033 quadtree`)
//! it prints instead what a quadtree of patch sizes could save: the
//! twin's triangles on the grids of 4, 2, 1 and 1/2 times `patch_texels`
//! (at least one texel; `quadtree-coarse`: 2 and 1, `quadtree-fine`: 1
//! and 1/2), the fewest over a tree where each coarse patch is either
//! itself or its four children with no cost at a change of size (an upper
//! bound on the saving), and that tree's triangles once its sides meet
//! with equal spacing (a watertight tree's cost), and after one greedy
//! pass that puts back `patch_texels` patches wherever the watertight
//! count falls.

use asperity::render::plan::object_model_view;
use asperity::render::tess;
use asperity::scene::desc::SceneDesc;
use asperity::scene::maps::material_height;
use asperity::scene::mesh::Mesh;
use asperity::surface::tess_bound;
use asperity::surface::{HeightMap, TexelSource};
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
    let world: f64 = args.parse(5, "0")?;
    let sets = view_sets(side, &elevation);
    let loaded = SceneDesc::load(std::path::Path::new(&scene), &sets, &Catalog)?;
    let twin = Twin::new(&loaded, world)?;
    let factors: &[f64] = match args.text(6, "").as_str() {
        "quadtree" => &[4.0, 2.0, 1.0, 0.5],
        "quadtree-coarse" => &[2.0, 1.0],
        "quadtree-fine" => &[1.0, 0.5],
        _ => &[],
    };
    if !factors.is_empty() {
        return quadtree_bound(&twin, pt, err, factors);
    }
    let walk = twin.walk(pt, err)?;
    let grid = walk.grid;
    let aniso = |q: usize, k: usize| {
        let (i, j) = (q % grid.nu as usize, q / grid.nu as usize);
        let (rows, cols) = (grid.nv as usize + 1, grid.nu as usize + 1);
        let layer = tess_bound::LEVELS + 2 * k + k / 4;
        f64::from(walk.table.values[(layer * rows + j) * cols + i][k % 4])
    };
    let k_full = (grid.texels[0] as u32).max(1).ilog2() as usize;
    let mut t = Tally::default();
    for (q, p) in walk.patches.iter().enumerate() {
        t.patches += 1;
        let Some(p) = p else { continue };
        t.visible += 1;
        let l = p.levels;
        let tris = p.triangles;
        t.total += tris;
        let outer_u = l[1].max(l[3]);
        let outer_v = l[0].max(l[2]);
        let by_edges = (l[4] <= outer_u) as u64 + (l[5] <= outer_v) as u64;
        t.forced += by_edges;
        if l[4] != l[5] {
            t.aniso_cells += 1;
        }
        if l[..4].iter().all(|&x| x <= 1.0) && (l[4] > 1.0 || l[5] > 1.0) {
            t.interior_only.0 += 1;
            t.interior_only.1 += tris - 2;
            // Would the better of the two diagonals alone meet the target?
            let d = (p.depth - twin.view.pad as f64).max(1e-9);
            let mut target = err as f64 * d / twin.view.px_per_unit as f64;
            if twin.view.max_error_world > 0.0 {
                target = target.min((twin.view.max_error_world / twin.view.scale) as f64);
            }
            let dev = twin.diagonal_deviations(p.uv_box);
            if dev[0].min(dev[1]) <= target {
                t.one_diagonal.0 += 1;
            }
            // The table's figure takes the worse one: sampling should not
            // find it within the target.
            if dev[0].max(dev[1]) <= target {
                t.one_diagonal.1 += 1;
            }
        }
        let px = twin.view.px_per_unit as f64 / (p.depth - twin.view.pad as f64).max(1e-6);
        // Inner patches only (the first and last along an axis are partial).
        let (qi, qj) = (q as u32 % grid.nu, q as u32 / grid.nu);
        if qi > 0 && qj > 0 && qi + 1 < grid.nu && qj + 1 < grid.nv && k_full > 0 {
            t.at_full.push(aniso(q, k_full) * px);
            t.at_half.push(aniso(q, k_full - 1) * px);
        }
        let band = (p.depth * 2.0).floor() / 2.0;
        let px_per_texel = twin.view.px_per_unit as f64 / (p.depth * 1.16) * twin.texel_world;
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
        let ceil = |f: f32| f.ceil() as u32;
        let e = t.pairs.entry((ceil(l[4]), ceil(l[5]))).or_default();
        e.0 += 1;
        e.1 += tris;
    }
    let header = format!(
        "{scene} {side}x{side} elevation {elevation}, patch_texels {pt} ({}x{} patches, {} of {} reach the viewport), max_error_px {err}, max_error_world {world}",
        grid.nu, grid.nv, t.visible, t.patches
    );
    t.print(&header);
    Ok(())
}

/// The scene's first object as the CPU twin sees it: its height map,
/// material, view and camera.
struct Twin<'a> {
    loaded: &'a asperity::scene::desc::LoadedScene,
    camera: asperity::scene::camera::Camera,
    map: HeightMap,
    view: tess::ErrorView,
    texel_world: f64,
}

/// One patch that reaches the viewport: its levels (clamped to 1..64),
/// triangles and nearest depth.
struct Patch {
    levels: [f32; 6],
    triangles: u64,
    depth: f64,
    /// Corner 1 follows corner 0 along u (else along v: a left-handed
    /// frame's reversed order).
    u_first: bool,
    /// The patch's uv rectangle: low and high corners.
    uv_box: [[f64; 2]; 2],
}

/// The twin's levels over one patch grid: per patch in grid order, `None`
/// where its displaced box does not reach the viewport.
struct Walk {
    grid: tess_bound::PatchGrid,
    table: tess::ErrorTable,
    patches: Vec<Option<Patch>>,
}

impl<'a> Twin<'a> {
    fn new(loaded: &'a asperity::scene::desc::LoadedScene, world: f64) -> anyhow::Result<Twin<'a>> {
        let camera = asperity::scene::camera(&loaded.desc);
        let o = &loaded.desc.objects[0];
        let m = &loaded.desc.materials[&o.material];
        let map = material_height(loaded, &o.material, m)?.expect("a height map");
        let view = tess::ErrorView::of(&camera, o, m, world);
        let texel_world = {
            let p0 = o.surface.eval(DVec2::new(0.5, 0.5)).p;
            let p1 = o
                .surface
                .eval(DVec2::new(0.5 + 1.0 / map.width() as f64, 0.5))
                .p;
            (p1 - p0).length() * o.transform.scale.unwrap_or(1.0)
        };
        Ok(Twin {
            loaded,
            camera,
            map,
            view,
            texel_world,
        })
    }

    /// How far the bilinear height strays from the patch's two triangles
    /// at level 1, split along the `(lo, lo)-(hi, hi)` diagonal and along
    /// the other, in object units (`s` times height units; a flat base has
    /// no chord error), sampled on a 65 x 65 grid over the patch (which
    /// holds its texel lines where the patch spans up to 64 texels).
    fn diagonal_deviations(&self, uv_box: [[f64; 2]; 2]) -> [f64; 2] {
        let (w, h) = (self.map.width() as i64, self.map.height() as i64);
        let texel = |i: i64, j: i64| {
            self.map
                .fetch(i.rem_euclid(w) as u32, j.rem_euclid(h) as u32)
        };
        let bilinear = |u: f64, v: f64| {
            let (x, y) = (u * w as f64 - 0.5, v * h as f64 - 0.5);
            let (fx, fy) = (x.floor(), y.floor());
            let (tx, ty) = (x - fx, y - fy);
            let (i, j) = (fx as i64, fy as i64);
            let top = texel(i, j) * (1.0 - tx) + texel(i + 1, j) * tx;
            let bottom = texel(i, j + 1) * (1.0 - tx) + texel(i + 1, j + 1) * tx;
            top * (1.0 - ty) + bottom * ty
        };
        let [[u0, v0], [u1, v1]] = uv_box;
        let at = |a: f64, b: f64| bilinear(u0 + (u1 - u0) * a, v0 + (v1 - v0) * b);
        let (h00, h10, h01, h11) = (at(0.0, 0.0), at(1.0, 0.0), at(0.0, 1.0), at(1.0, 1.0));
        let s = self.loaded.desc.materials[&self.loaded.desc.objects[0].material]
            .height_scale
            .abs()
            * f64::from(self.view.scale);
        let mut dev = [0.0f64; 2];
        let n = 64;
        for jb in 0..=n {
            for ia in 0..=n {
                let (a, b) = (ia as f64 / n as f64, jb as f64 / n as f64);
                let hh = at(a, b);
                // Along (0, 0)-(1, 1) and along (1, 0)-(0, 1).
                let main = if a >= b {
                    h00 + a * (h10 - h00) + b * (h11 - h10)
                } else {
                    h00 + b * (h01 - h00) + a * (h11 - h01)
                };
                let other = if a + b <= 1.0 {
                    h00 + a * (h10 - h00) + b * (h01 - h00)
                } else {
                    h11 + (1.0 - a) * (h01 - h11) + (1.0 - b) * (h10 - h11)
                };
                dev[0] = dev[0].max((hh - main).abs() * s);
                dev[1] = dev[1].max((hh - other).abs() * s);
            }
        }
        dev
    }

    /// The levels the quad TCS picks on the grid of `pt`-texel patches at
    /// `err` px (and the view's world target).
    fn walk(&self, pt: f64, err: f32) -> anyhow::Result<Walk> {
        let o = &self.loaded.desc.objects[0];
        let m = &self.loaded.desc.materials[&o.material];
        let (map, camera) = (&self.map, &self.camera);
        let (w, h) = (map.width(), map.height());
        let grid = tess::quad_grid(&o.surface, w, h, pt);
        let chord = tess::level_chords(&o.surface, grid.nu, grid.nv)?;
        let texture = tess::bound_texture_size([grid.nu, grid.nv], true);
        let table = tess::error_table(&o.surface, &grid, &chord, texture, map, m);
        let mesh = Mesh::quad_patches(&o.surface, &grid)?;
        let mv = object_model_view(camera, o);
        let viewport = DVec2::new(camera.width as f64, camera.height as f64);
        let sh = m.height_scale;
        let mut patches = Vec::new();
        for quad in mesh.indices.chunks_exact(4) {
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
                    let texel =
                        map.fetch(i.rem_euclid(w as i64) as u32, j.rem_euclid(h as i64) as u32);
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
                patches.push(None);
                continue;
            }
            let view_pos: [[f32; 3]; 4] =
                [0, 1, 2, 3].map(|c| mv.transform_point3(base[c]).as_vec3().to_array());
            let l = tess::error_levels_quad(&table, &self.view, err, view_pos, uv)
                .0
                .map(|x| x.clamp(1.0, 64.0));
            let ceil = |f: f32| f.ceil() as u32;
            let triangles =
                tess::triangles_of_quad([l[0], l[1], l[2], l[3]].map(ceil), [l[4], l[5]].map(ceil));
            let depth = view_pos
                .iter()
                .map(|p| -p[2] as f64)
                .fold(f64::INFINITY, f64::min);
            patches.push(Some(Patch {
                levels: l,
                triangles,
                depth,
                u_first: uv[1][0] != uv[0][0],
                uv_box: [[u0, v0], [u1, v1]],
            }));
        }
        Ok(Walk {
            grid,
            table,
            patches,
        })
    }
}

/// The cells of a grid twice as fine (aligned grids share their first
/// line, so line `k > 0` of a grid is line `2k - 1` of the finer one) that
/// cell `k` covers along one axis of `n` fine cells.
fn children(k: u32, n: u32) -> Vec<u32> {
    let c = if k == 0 {
        vec![0]
    } else {
        vec![2 * k - 1, 2 * k]
    };
    c.into_iter().filter(|&x| x < n).collect()
}

/// An upper bound on what a quadtree of patch sizes could save: over the
/// grids of `factors` times `pt` texels (coarsest first, each half the
/// one before, at least one texel), each coarse patch
/// takes the fewer of its own triangles and its children's best, with no
/// transition cost between sizes (a real quadtree pays to match a big
/// edge's level to its two halves', so it saves less); then that tree
/// made watertight ([`conform`]), and the same after one pass that puts
/// back `pt`-texel patches wherever that lowers the watertight count.
fn quadtree_bound(twin: &Twin, pt: f64, err: f32, factors: &[f64]) -> anyhow::Result<()> {
    let sizes: Vec<f64> = factors
        .iter()
        .map(|f| f * pt)
        .filter(|&s| s >= 1.0)
        .collect();
    let walks = sizes
        .iter()
        .map(|&s| twin.walk(s, err))
        .collect::<anyhow::Result<Vec<_>>>()?;
    // best[g][cell]: the fewest triangles over cell of grid g, from grid g
    // and every finer one; and which size each triangle came from.
    let finest = walks.len() - 1;
    let own = |w: &Walk, c: usize| w.patches[c].as_ref().map_or(0, |p| p.triangles);
    let mut best: Vec<Vec<(u64, Vec<u64>)>> = vec![Vec::new(); walks.len()];
    best[finest] = (0..walks[finest].patches.len())
        .map(|c| {
            let mut by = vec![0; walks.len()];
            by[finest] = own(&walks[finest], c);
            (by[finest], by)
        })
        .collect();
    for g in (0..finest).rev() {
        let (w, fine) = (&walks[g], &walks[g + 1]);
        let mut row = Vec::new();
        for c in 0..w.patches.len() {
            let (i, j) = (c as u32 % w.grid.nu, c as u32 / w.grid.nu);
            let mut sum = 0;
            let mut by = vec![0; walks.len()];
            for cj in children(j, fine.grid.nv) {
                for ci in children(i, fine.grid.nu) {
                    let (t, b) = &best[g + 1][(cj * fine.grid.nu + ci) as usize];
                    sum += t;
                    by.iter_mut().zip(b).for_each(|(a, b)| *a += b);
                }
            }
            let mine = own(w, c);
            if mine <= sum {
                by = vec![0; walks.len()];
                by[g] = mine;
                row.push((mine, by));
            } else {
                row.push((sum, by));
            }
        }
        best[g] = row;
    }
    let total = |g: usize| -> u64 { (0..walks[g].patches.len()).map(|c| own(&walks[g], c)).sum() };
    println!(
        "quadtree bound at max_error_px {err}, max_error_world {}:",
        twin.view.max_error_world
    );
    for (g, s) in sizes.iter().enumerate() {
        println!(
            "  {s}-texel patches alone ({}x{}): {} triangles",
            walks[g].grid.nu,
            walks[g].grid.nv,
            total(g)
        );
    }
    let tree: u64 = best[0].iter().map(|b| b.0).sum();
    let mut by = vec![0; walks.len()];
    for b in &best[0] {
        by.iter_mut().zip(&b.1).for_each(|(a, b)| *a += b);
    }
    println!("  quadtree without transition cost: {tree} triangles, by size:");
    for (g, s) in sizes.iter().enumerate() {
        println!("    {s}-texel: {} triangles", by[g]);
    }
    // The same tree made watertight: its patches, then each side's level.
    let mut keep: Vec<Vec<bool>> = best
        .iter()
        .enumerate()
        .map(|(g, row)| row.iter().map(|b| g == finest || b.1[g] == b.0).collect())
        .collect();
    let count = |keep: &[Vec<bool>]| {
        let mut leaves = Vec::new();
        let top: Vec<usize> = (0..walks[0].patches.len()).collect();
        collect_leaves(&walks, keep, 0, &top, &mut leaves);
        let mut by = vec![0usize; walks.len()];
        leaves.iter().for_each(|l| by[l.g] += 1);
        (conform(&walks, &leaves), by)
    };
    let (mut now, by) = count(&keep);
    println!(
        "  the same tree with equal spacing across size changes: {now} triangles (patches by size {by:?})"
    );
    let Some(base) = sizes.iter().position(|&s| s == pt) else {
        return Ok(());
    };
    // Put back base patches: a coarser leaf becomes its base descendants,
    // a split base patch a leaf again, wherever the count falls.
    for g in 0..walks.len() {
        for c in 0..walks[g].patches.len() {
            let mut trial = keep.clone();
            if g < base && leaf_reached(&walks, &keep, g, c) {
                let mut cells = vec![c];
                trial[g][c] = false;
                for k in g + 1..=base {
                    let (coarse, fine) = (&walks[k - 1].grid, &walks[k].grid);
                    let mut next = Vec::new();
                    for &q in &cells {
                        let (i, j) = (q as u32 % coarse.nu, q as u32 / coarse.nu);
                        for cj in children(j, fine.nv) {
                            for ci in children(i, fine.nu) {
                                next.push((cj * fine.nu + ci) as usize);
                            }
                        }
                    }
                    for &q in &next {
                        trial[k][q] = k == base;
                    }
                    cells = next;
                }
            } else if g == base && !keep[g][c] && leaf_reached(&walks, &keep, g, c) {
                trial[g][c] = true;
            } else {
                continue;
            }
            let (t, _) = count(&trial);
            if t < now {
                now = t;
                keep = trial;
            }
        }
    }
    let (now, by) = count(&keep);
    println!(
        "  after putting back {pt}-texel patches where that saves: {now} triangles (patches by size {by:?})"
    );
    Ok(())
}

/// Whether the walk from the top reaches cell `c` of grid `g` (every
/// coarser cell above it is split).
fn leaf_reached(walks: &[Walk], keep: &[Vec<bool>], g: usize, c: usize) -> bool {
    let (mut g, mut c) = (g, c);
    while g > 0 {
        let (coarse, fine) = (&walks[g - 1].grid, &walks[g].grid);
        let (i, j) = (c as u32 % fine.nu, c as u32 / fine.nu);
        // The parent of fine cell k is (k + 1) / 2 (children: 2k - 1, 2k).
        let parent = |k: u32, n: u32| k.div_ceil(2).min(n - 1);
        c = (parent(j, coarse.nv) * coarse.nu + parent(i, coarse.nu)) as usize;
        g -= 1;
        if keep[g][c] {
            return false;
        }
    }
    true
}

/// One patch of the tree: grid `g`, cell `c`, its rectangle in lines of
/// the finest grid (`x0, x1, y0, y1`).
struct Leaf {
    g: usize,
    c: usize,
    rect: [u32; 4],
}

/// Walks down from the cells `cells` of grid `g` to the tree's leaves
/// (a cell is a leaf where `keep` says so).
fn collect_leaves(
    walks: &[Walk],
    keep: &[Vec<bool>],
    g: usize,
    cells: &[usize],
    out: &mut Vec<Leaf>,
) {
    let finest = walks.len() - 1;
    let grid = &walks[g].grid;
    for &c in cells {
        let (i, j) = (c as u32 % grid.nu, c as u32 / grid.nu);
        if g == finest || keep[g][c] {
            // Line k of grid g is line (k - 1) 2^(finest - g) + 1 of the finest.
            let f = 1u32 << (finest - g);
            let (nu, nv) = (walks[finest].grid.nu, walks[finest].grid.nv);
            let line = |k: u32, n: u32, last: u32| match k {
                0 => 0,
                k if k == n => last,
                k => (k - 1) * f + 1,
            };
            out.push(Leaf {
                g,
                c,
                rect: [
                    line(i, grid.nu, nu),
                    line(i + 1, grid.nu, nu),
                    line(j, grid.nv, nv),
                    line(j + 1, grid.nv, nv),
                ],
            });
            continue;
        }
        let fine = &walks[g + 1].grid;
        let mut kids = Vec::new();
        for cj in children(j, fine.nv) {
            for ci in children(i, fine.nu) {
                kids.push((cj * fine.nu + ci) as usize);
            }
        }
        collect_leaves(walks, keep, g + 1, &kids, out);
    }
}

/// The triangles of the tree's leaves once every side meets its
/// neighbours with equal spacing: on each grid line, the sides that
/// overlap (from either patch) take one density, segments per finest
/// cell, the largest any of them needs (its own level over its length,
/// at least one segment on the shortest), so a long side's vertices are
/// its short neighbours' vertices; inner levels rise to their parallel
/// outer levels as the TCS raises them.
fn conform(walks: &[Walk], leaves: &[Leaf]) -> u64 {
    // Sides per line: (axis 0: x = const (left, right sides); 1: y = const),
    // line, start, end, leaf, outer slot.
    let mut sides: Vec<(usize, u32, u32, u32, usize, usize)> = Vec::new();
    for (n, leaf) in leaves.iter().enumerate() {
        let Some(p) = walks[leaf.g].patches[leaf.c].as_ref() else {
            continue;
        };
        // Outer slots of the left, bottom, right, top sides.
        let slot = if p.u_first {
            [0, 1, 2, 3]
        } else {
            [1, 0, 3, 2]
        };
        let [x0, x1, y0, y1] = leaf.rect;
        sides.push((0, x0, y0, y1, n, slot[0]));
        sides.push((1, y0, x0, x1, n, slot[1]));
        sides.push((0, x1, y0, y1, n, slot[2]));
        sides.push((1, y1, x0, x1, n, slot[3]));
    }
    sides.sort_by_key(|s| (s.0, s.1, s.2, s.3));
    let mut outer: Vec<[f32; 4]> = leaves
        .iter()
        .map(|l| {
            walks[l.g].patches[l.c].as_ref().map_or([0.0; 4], |p| {
                [p.levels[0], p.levels[1], p.levels[2], p.levels[3]]
            })
        })
        .collect();
    let mut a = 0;
    while a < sides.len() {
        // One component: overlapping sides on one line.
        let mut b = a + 1;
        let mut end = sides[a].3;
        while b < sides.len()
            && sides[b].0 == sides[a].0
            && sides[b].1 == sides[a].1
            && sides[b].2 < end
        {
            end = end.max(sides[b].3);
            b += 1;
        }
        let group = &sides[a..b];
        let mut rho = 0.0f32;
        let mut shortest = u32::MAX;
        for s in group {
            let len = (s.3 - s.2).max(1);
            shortest = shortest.min(len);
            rho = rho.max(outer[s.4][s.5] / len as f32);
        }
        rho = rho.max(1.0 / shortest as f32);
        for s in group {
            outer[s.4][s.5] = rho * (s.3 - s.2).max(1) as f32;
        }
        a = b;
    }
    let mut total = 0;
    for (n, leaf) in leaves.iter().enumerate() {
        let Some(p) = walks[leaf.g].patches[leaf.c].as_ref() else {
            continue;
        };
        let o = outer[n].map(|x| x.clamp(1.0, 64.0).ceil() as u32);
        let iu = (p.levels[4].ceil() as u32).max(o[1]).max(o[3]);
        let iv = (p.levels[5].ceil() as u32).max(o[0]).max(o[2]);
        total += tess::triangles_of_quad(o, [iu, iv]);
    }
    total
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
    /// Patches whose outer levels are all 1 but whose interior asks for
    /// more, and the triangles that adds over the two of level 1.
    interior_only: (u64, u64),
    /// Of those, the patches whose two triangles along the better diagonal
    /// would meet the target (sampled, not the table's bound), and those
    /// where the worse one would too (a check on the sampling: the table
    /// takes the worse one, so this stays near 0).
    one_diagonal: (u64, u64),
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
            "{header}: {} triangles; {} of {} inner levels no finer than their parallel edges; {} anisotropic patches; {} patches with every outer level 1 refined by their interior alone, {} triangles over level 1's, {} of them within the target along the better diagonal ({} along both, sampled)",
            self.total,
            self.forced,
            2 * self.visible,
            self.aniso_cells,
            self.interior_only.0,
            self.interior_only.1,
            self.one_diagonal.0,
            self.one_diagonal.1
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
