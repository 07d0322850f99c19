//! One resource budget per command: before anything large is allocated or
//! computed, the memory and the precompute work a command will take are
//! estimated from what the scene says (map headers, generator parameters,
//! the image size, the plan's device uploads) and refused in one line when
//! they exceed the budget.
//!
//! The figures are estimates of peak use, not accounting: each item is a
//! cost model whose constants were measured on the project's machine
//! (Debian 12, 2 cores, release build; peak RSS by `getrusage` of the
//! process at two image sizes, the slope per pixel; generator times at
//! 4096², the slope per texel). They err high.
//!
//! The budgets themselves ([`Budget`]: `ASPERITY_MEMORY_LIMIT`, by default
//! half of the machine's physical memory, and `ASPERITY_WORK_LIMIT`) live
//! in [`crate::resources`], below the scene, so that a glTF import can
//! check its own transient peak against them before it allocates; they are
//! re-exported here.

pub use crate::io::show_bytes;
use crate::scene::desc::{LoadedScene, SceneError};
use crate::surface::generators::GeneratorDesc;

pub use crate::resources::{
    Budget, BudgetError, DEFAULT_WORK_SECONDS, FALLBACK_MEMORY_BYTES, MEMORY_LIMIT_VAR,
    WORK_LIMIT_VAR, parse_bytes,
};

/// Peak host bytes per pixel of an offscreen render without the analysis
/// targets: the RGBA32F colour target and its readback, depth, the sRGB8
/// image (measured slope 47 B a pixel: `render` of bricks-plane at 1024² and
/// 2048²).
pub const RENDER_BYTES_PER_PIXEL: u64 = 56;
/// The four RGBA32F analysis targets (landed, base uv, cost, shading
/// normal), their readbacks and the host copies.
pub const ANALYSIS_BYTES_PER_PIXEL: u64 = 8 * 16 + 24;
/// Peak bytes per pixel of the ground truth: one `Option<TruthPixel>` per
/// pixel, the shaded image, the cache's serialised copy (measured slope
/// 212 B a pixel: `reference --no-cache` of bricks-plane at 1024² and 2048²).
pub const TRUTH_BYTES_PER_PIXEL: u64 = 232;
/// The metrics beside a render and a truth: FLIP's and SSIM's float images
/// (measured: `accuracy --no-cache` of pom at 1024² and 2048² rose 368 B a
/// pixel, of which render, analysis and truth account for 324).
pub const METRICS_BYTES_PER_PIXEL: u64 = 64;
/// Resident bytes per height texel once loaded or generated: the 16-bit
/// map, derived maps, the device copy and its staging, the truth's
/// pyramid (measured slopes, 2048² to 4096² bricks: `render` of normal
/// 18.6 B a texel, of pom 7.9, `reference` 11.3, `accuracy` of pom 12.7).
pub const HEIGHT_RESIDENT_BYTES_PER_TEXEL: u64 = 24;
/// Bytes per albedo or normal-map texel once loaded: the sRGB8 texels, the
/// truth's linear f64 RGB, the RGBA32F upload.
pub const COLOR_MAP_BYTES_PER_TEXEL: u64 = 4 + 24 + 16;
/// Host and device bytes per mesh triangle: vertices, indices, staging
/// (measured slope 144 B a triangle: `render` of vertex-lit at densities
/// 1024² and 2048²).
pub const MESH_BYTES_PER_TRIANGLE: u64 = 160;
/// An imported glTF mesh held on the CPU (`scene::gltf::MeshBase`): per
/// vertex f64 position, normal, `P_u`, `P_v` and shape (5 x 24 bytes), uv
/// (16), handedness (8), and the renderer's f32 vertex (68), rounded up.
pub const IMPORTED_BYTES_PER_VERTEX: u64 = 216;
/// Per imported triangle: its indices (12), its uv-grid entries (about 4
/// cells of 4 bytes) and the truth's prism box (48), rounded up.
pub const IMPORTED_BYTES_PER_TRIANGLE: u64 = 80;

/// Estimated seconds per sub-cell of tess-displacement's error bound
/// (`mode = "error"`, `surface::tess_bound`): every patch-grid quad is cut
/// into `L x L` sub-cells at each level `L = 1, 2 .. 64`
/// ([`TESS_BOUND_SUBCELLS_PER_QUAD`] in all). Measured on bricks-plane's
/// 256x256 map tiled 2x2 (one thread, `--explain --dry-run`): 144, 529,
/// 2116 and 8464 quads (`patch_texels` 64, 32, 16, 8) took 0.72, 1.74, 5.97
/// and 22.6 s, 0.48 us a sub-cell plus 1.35 us a covered texel; rounded up.
pub const TESS_BOUND_SECONDS_PER_SUBCELL: f64 = 0.55e-6;
/// Sub-cells of one quad over the bound's levels: the sum of `L^2`.
pub const TESS_BOUND_SUBCELLS_PER_QUAD: f64 = 5461.0;
/// Estimated seconds per height-map texel the bound's grid covers (its
/// sub-cells' windows read every texel at each level; see above).
pub const TESS_BOUND_SECONDS_PER_TEXEL: f64 = 1.5e-6;
/// The quad domain's bound (`domain = "quads"`) cuts each quad at every
/// pair of levels, `Lu x Lv` sub-cells ([`TESS_BOUND_QUAD_SUBCELLS_PER_QUAD`]
/// in all), a sub-cell inside one texel cell in closed form. Measured the
/// same way on one thread at load 3: 81, 289, 1089 and 4225 quads
/// (`patch_texels` 64, 32, 16, 8) took 3.35, 5.64, 9.20 and 19.45 s; a fit
/// gives 0.24 us a sub-cell plus 12 us a covered texel (every pair's
/// large sub-cells read every texel); rounded up to cover each point.
pub const TESS_BOUND_QUAD_SECONDS_PER_SUBCELL: f64 = 0.3e-6;
/// Sub-cells of one quad over every pair of levels: `(sum of L)^2`.
pub const TESS_BOUND_QUAD_SUBCELLS_PER_QUAD: f64 = 16129.0;
/// The quad bound's seconds per covered texel (see above).
pub const TESS_BOUND_QUAD_SECONDS_PER_TEXEL: f64 = 18e-6;

/// Estimated seconds per texel of a cone map build (with each kind's cost
/// in src/render/derived.rs).
pub use crate::render::derived::CONE_MAP_SECONDS_PER_TEXEL;

/// What a command does with its scene, which decides the per-pixel items.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Work {
    /// Renders offscreen and reads the frame back.
    pub render: bool,
    /// With the analysis targets (accuracy, sweeps).
    pub analysis: bool,
    /// Computes (or loads) the ground truth.
    pub truth: bool,
    /// Compares images (FLIP, SSIM, PSNR).
    pub metrics: bool,
}

impl Work {
    /// `render`: the frame only.
    pub const RENDER: Work = Work {
        render: true,
        analysis: false,
        truth: false,
        metrics: false,
    };
    /// `reference`: the truth only.
    pub const TRUTH: Work = Work {
        render: false,
        analysis: false,
        truth: true,
        metrics: false,
    };
    /// `accuracy` and a sweep's configuration: all of it.
    pub const MEASURE: Work = Work {
        render: true,
        analysis: true,
        truth: true,
        metrics: true,
    };
}

/// One item of an estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    /// What it is, for the refusal (`ground truth 2048x2048`, `materials.m.height: ...`).
    pub what: String,
    /// Estimated peak bytes.
    pub bytes: u64,
    /// Estimated seconds of precompute (0 for what costs memory only).
    pub seconds: f64,
}

/// The memory and work a command is estimated to need.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Estimate {
    /// Every item, in the order they were added.
    pub items: Vec<Item>,
}

/// `pixels` of an image `w x h`.
fn pixels(size: [u32; 2]) -> u64 {
    u64::from(size[0]) * u64::from(size[1])
}

/// Estimated seconds of a generator: texels times a per-texel cost by kind
/// (ns, measured at 4096² and 8192² in a release build: sine 0.7 per wave,
/// fbm 42 per octave, cobblestones 800, the others under 10).
pub fn generator_seconds(g: &GeneratorDesc) -> f64 {
    let ns_per_texel = match g {
        GeneratorDesc::Sine(s) => 10.0 + 2.0 * s.waves.len() as f64,
        GeneratorDesc::Fbm(f) => 45.0 * f64::from(f.octaves),
        GeneratorDesc::Cobblestones(_) => 800.0,
        _ => 10.0,
    };
    g.size().texels() as f64 * ns_per_texel * 1e-9
}

/// The most height-map texels the estimate reads to resolve `technique =
/// "auto"` (4096 x 4096).
pub const AUTO_READ_TEXELS: u64 = 4096 * 4096;

/// Whether every auto material's height map is at most [`AUTO_READ_TEXELS`].
fn auto_maps_small(scene: &LoadedScene) -> Result<bool, SceneError> {
    for (name, m) in &scene.desc.materials {
        if m.technique != crate::scene::desc::AUTO {
            continue;
        }
        if let Some(shape) = crate::scene::maps::material_height_shape(scene, name, m)?
            && u64::from(shape.width) * u64::from(shape.height) > AUTO_READ_TEXELS
        {
            return Ok(false);
        }
    }
    Ok(true)
}

/// The precomputed maps the plan builds for material `name`
/// ([`crate::technique::TechniqueInfo::derived_kinds`]); a material whose
/// tunables do not resolve (the plan refuses it) counts its technique's
/// unconditional ones, and one with no registered technique none.
fn material_kinds(
    name: &str,
    m: &crate::scene::desc::MaterialDesc,
) -> Vec<crate::technique::DerivedMapKind> {
    let Some(t) = crate::technique::find(&m.technique) else {
        return Vec::new();
    };
    match crate::technique::tunables::ResolvedTunables::resolve(t, name, m) {
        Ok(tunables) => t.derived_kinds(&tunables),
        Err(_) => t.derived.to_vec(),
    }
}

impl Estimate {
    /// Adds an item.
    pub fn add(&mut self, what: impl Into<String>, bytes: u64, seconds: f64) {
        self.items.push(Item {
            what: what.into(),
            bytes,
            seconds,
        });
    }

    /// The estimated peak bytes.
    pub fn bytes(&self) -> u64 {
        self.items
            .iter()
            .fold(0u64, |a, i| a.saturating_add(i.bytes))
    }

    /// The estimated seconds of precompute.
    pub fn seconds(&self) -> f64 {
        self.items.iter().map(|i| i.seconds).sum()
    }

    /// What a command doing `work` on `scene` will need: its maps (from
    /// their headers or generator parameters, nothing decoded), and the
    /// per-pixel items of the image size. Map errors are the loaders' own.
    pub fn for_scene(scene: &LoadedScene, work: Work) -> Result<Estimate, SceneError> {
        // What auto chooses is what is built; a scene auto cannot resolve
        // is refused by the plan, in one line, before anything is built.
        // Choosing reads each auto material's height map (its sharpness),
        // so only maps of at most AUTO_READ_TEXELS (by their headers) are
        // read here: a larger one is estimated without auto's choice (its
        // own bytes still count) and checked before the plan reads it.
        if crate::render::auto::has_auto(scene)
            && auto_maps_small(scene)?
            && let Ok(r) = crate::render::auto::resolve(scene, &Default::default())
        {
            return Estimate::for_scene(&r.scene, work);
        }
        let mut e = Estimate::default();
        let desc = &scene.desc;
        let px = pixels(desc.image.size);
        let [w, h] = desc.image.size;
        for (on, what, bytes_per_pixel) in [
            (work.render, "frame targets", RENDER_BYTES_PER_PIXEL),
            (work.analysis, "analysis targets", ANALYSIS_BYTES_PER_PIXEL),
            (work.truth, "ground truth", TRUTH_BYTES_PER_PIXEL),
            (work.metrics, "metrics", METRICS_BYTES_PER_PIXEL),
        ] {
            if on {
                e.add(
                    format!("{what} {w}x{h}"),
                    px.saturating_mul(bytes_per_pixel),
                    0.0,
                );
            }
        }
        if work.render {
            e.meshes(scene)?;
        }
        let mut used: Vec<&str> = desc.objects.iter().map(|o| o.material.as_str()).collect();
        used.sort_unstable();
        used.dedup();
        for name in used {
            let Some(m) = desc.materials.get(name) else {
                continue;
            };
            let key = |k: &str| format!("materials.{name}.{k}");
            for cost in material_kinds(name, m)
                .into_iter()
                .filter_map(crate::render::derived::texel_cost)
            {
                if let Some(shape) = crate::scene::maps::material_height_shape(scene, name, m)? {
                    let texels = u64::from(shape.width) * u64::from(shape.height);
                    e.add(
                        format!(
                            "{}: {} {}x{}",
                            key("height"),
                            cost.what,
                            shape.width,
                            shape.height
                        ),
                        texels.saturating_mul(cost.bytes),
                        texels as f64 * cost.seconds,
                    );
                }
            }
            if let Some(g) = &m.height {
                let s = g.size();
                let texels = s.texels();
                e.add(
                    format!("{}: {}x{} generated", key("height"), s.width, s.height),
                    g.estimated_bytes()
                        .saturating_add(texels.saturating_mul(HEIGHT_RESIDENT_BYTES_PER_TEXEL)),
                    generator_seconds(g),
                );
            } else if !scene.memory.heights.contains_key(name)
                && let Some(shape) = crate::scene::maps::material_height_shape(scene, name, m)?
            {
                let texels = u64::from(shape.width) * u64::from(shape.height);
                let bytes_per_sample = if shape.bits == crate::surface::BitDepth::Sixteen {
                    2
                } else {
                    1
                };
                // The decoder's buffer, the 16-bit samples and their
                // row-reversed copy, then what stays resident.
                let channels = shape.channels as u64;
                let decode = texels.saturating_mul(channels * bytes_per_sample + channels * 4);
                e.add(
                    format!(
                        "{}: {}x{} {}-bit x {} channel(s)",
                        key("height_map"),
                        shape.width,
                        shape.height,
                        bytes_per_sample * 8,
                        channels
                    ),
                    decode.saturating_add(texels.saturating_mul(HEIGHT_RESIDENT_BYTES_PER_TEXEL)),
                    0.0,
                );
            }
            if let Some([aw, ah]) = crate::scene::maps::material_albedo_size(scene, name, m)? {
                e.add(
                    format!("{}: {aw}x{ah}", key("albedo_map")),
                    pixels([aw, ah]).saturating_mul(COLOR_MAP_BYTES_PER_TEXEL),
                    0.0,
                );
            }
            if let Some([nw, nh]) = normal_map_size(scene, name, m)? {
                e.add(
                    format!("{}: {nw}x{nh}", key("normal_map")),
                    pixels([nw, nh]).saturating_mul(COLOR_MAP_BYTES_PER_TEXEL),
                    0.0,
                );
            }
        }
        Ok(e)
    }

    /// Each object's mesh, at the density the renderer builds for its
    /// technique (as the plan computes it; a material the plan would refuse
    /// counts nothing here).
    fn meshes(&mut self, scene: &LoadedScene) -> Result<(), SceneError> {
        let desc = &scene.desc;
        for (i, o) in desc.objects.iter().enumerate() {
            let Some(m) = desc.materials.get(&o.material) else {
                continue;
            };
            let Some(t) = crate::technique::find(&m.technique) else {
                continue;
            };
            let Ok(tunables) =
                crate::technique::tunables::ResolvedTunables::resolve(t, &o.material, m)
            else {
                continue;
            };
            let map = crate::scene::maps::material_height_shape(scene, &o.material, m)?
                .map(|s| (s.width, s.height));
            let [nu, nv] = crate::render::tess::base_density(t, &tunables, o, map);
            // An imported mesh counts its own triangles (subdivided for a
            // dense displaced mesh).
            let triangles = crate::scene::mesh::planned_size(&o.surface, [nu, nv]).1;
            let name = o.name.clone().unwrap_or_else(|| format!("objects[{i}]"));
            if let Some((w, h)) = map
                && t.derived_kinds(&tunables)
                    .contains(&crate::technique::DerivedMapKind::TessBound)
            {
                // The bound is laid on this patch grid (one per material;
                // counted per object, which errs high).
                let (lo, hi) = o.surface.uv_bounds();
                let covered =
                    ((hi[0] - lo[0]).abs() * f64::from(w)) * ((hi[1] - lo[1]).abs() * f64::from(h));
                let quads = f64::from(nu) * f64::from(nv);
                let (layers, seconds) = if t.quad_patches(&tunables) {
                    (
                        crate::render::tess::bound_layers(true) as u64,
                        quads
                            * TESS_BOUND_QUAD_SUBCELLS_PER_QUAD
                            * TESS_BOUND_QUAD_SECONDS_PER_SUBCELL
                            + covered * TESS_BOUND_QUAD_SECONDS_PER_TEXEL,
                    )
                } else {
                    (
                        crate::render::tess::bound_layers(false) as u64,
                        quads * TESS_BOUND_SUBCELLS_PER_QUAD * TESS_BOUND_SECONDS_PER_SUBCELL
                            + covered * TESS_BOUND_SECONDS_PER_TEXEL,
                    )
                };
                self.add(
                    format!("{name}: tessellation error bound on {nu}x{nv} patches"),
                    // f64 values on the CPU and the RGBA32F texture: 48 bytes a
                    // grid vertex and layer.
                    (u64::from(nu) + 1) * (u64::from(nv) + 1) * layers * 48,
                    seconds,
                );
            }
            if let Some((w, h)) = map
                && t.derived_kinds(&tunables)
                    .contains(&crate::technique::DerivedMapKind::UvFrames)
                && crate::render::uv_frames::needed(&o.surface).is_some()
            {
                // The mesh's uv frames over its uv bounds (one per
                // material; counted per object, which errs high).
                let [cu, cv] = crate::render::uv_frames::cells(&o.surface, [w, h]);
                let cells = u64::from(cu) * u64::from(cv);
                self.add(
                    format!("{name}: uv frames on {cu}x{cv} cells"),
                    cells * crate::render::uv_frames::BYTES_PER_CELL,
                    cells as f64 * crate::render::uv_frames::SECONDS_PER_CELL,
                );
            }
            if let Some(b) = o.surface.mesh_base() {
                let (v, t) = (b.positions.len() as u64, b.triangles.len() as u64);
                self.add(
                    format!("{name}: imported glTF mesh of {v} vertices, {t} triangles"),
                    v.saturating_mul(IMPORTED_BYTES_PER_VERTEX)
                        .saturating_add(t.saturating_mul(IMPORTED_BYTES_PER_TRIANGLE)),
                    0.0,
                );
            }
            self.add(
                format!("{name}: mesh of {triangles} triangles"),
                triangles.saturating_mul(MESH_BYTES_PER_TRIANGLE),
                0.0,
            );
        }
        Ok(())
    }

    /// The `n` largest items by bytes, `what: size` joined by `; `.
    fn largest_bytes(&self, n: usize) -> String {
        let mut items: Vec<&Item> = self.items.iter().filter(|i| i.bytes > 0).collect();
        items.sort_by_key(|i| std::cmp::Reverse(i.bytes));
        items
            .iter()
            .take(n)
            .map(|i| format!("{}: {}", i.what, show_bytes(i.bytes)))
            .collect::<Vec<_>>()
            .join("; ")
    }

    /// The `n` costliest items by seconds, `what: seconds` joined by `; `.
    fn largest_seconds(&self, n: usize) -> String {
        let mut items: Vec<&Item> = self.items.iter().filter(|i| i.seconds > 0.0).collect();
        items.sort_by(|a, b| b.seconds.total_cmp(&a.seconds));
        items
            .iter()
            .take(n)
            .map(|i| format!("{}: {:.0} s", i.what, i.seconds))
            .collect::<Vec<_>>()
            .join("; ")
    }

    /// Refuses the estimate when it exceeds `budget`, naming the three
    /// largest items; `file` is the scene (or sweep) it came from.
    pub fn check(&self, budget: &Budget, file: &std::path::Path) -> Result<(), BudgetError> {
        let bytes = self.bytes();
        if bytes > budget.memory_bytes {
            return Err(BudgetError::Memory {
                file: file.to_path_buf(),
                bytes,
                limit: budget.memory_bytes,
                source_: budget.memory_source.clone(),
                largest: self.largest_bytes(3),
            });
        }
        let seconds = self.seconds();
        if seconds > budget.work_seconds {
            return Err(BudgetError::Work {
                file: file.to_path_buf(),
                seconds,
                limit: budget.work_seconds,
                largest: self.largest_seconds(3),
            });
        }
        Ok(())
    }

    /// One line per item and the totals, for `--explain`.
    pub fn explain(&self, budget: Option<&Budget>) -> String {
        let mut s = String::from("budget (estimated peak):\n");
        for i in &self.items {
            s.push_str(&format!("  {:<56} {:>12}", i.what, show_bytes(i.bytes)));
            if i.seconds > 0.0 {
                s.push_str(&format!("  {:.2} s", i.seconds));
            }
            s.push('\n');
        }
        s.push_str(&format!(
            "  total {} and {:.2} s of map precompute",
            show_bytes(self.bytes()),
            self.seconds()
        ));
        if let Some(b) = budget {
            s.push_str(&format!(
                "; budget {} ({}), {:.0} s",
                show_bytes(b.memory_bytes),
                b.memory_source,
                b.work_seconds
            ));
        }
        s.push('\n');
        s
    }
}

/// The size of a material's normal-map file from its header (pixels given
/// in code are already in memory and cost nothing more here).
fn normal_map_size(
    scene: &LoadedScene,
    name: &str,
    m: &crate::scene::desc::MaterialDesc,
) -> Result<Option<[u32; 2]>, SceneError> {
    if scene.memory.normals.contains_key(name) {
        return Ok(None);
    }
    let Some(p) = m.normal_file() else {
        return Ok(None);
    };
    let full = scene.resolve(p);
    let (key, origin) = m.map_source(name, crate::scene::desc::MapRole::Normal);
    let bad = |what: String| scene.error(&key, format!("{origin}{}: {what}", full.display()));
    let bytes = crate::io::read_binary_input(&full).map_err(|e| bad(e.fault.to_string()))?;
    let (w, h) = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| bad(e.to_string()))?
        .into_dimensions()
        .map_err(|e| bad(format!("not a readable image ({e})")))?;
    Ok(Some([w, h]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_items_are_named_and_the_total_refused() {
        let mut e = Estimate::default();
        e.add("small", 10, 0.0);
        e.add("big", 3 << 30, 0.0);
        e.add("middle", 1 << 30, 0.0);
        let budget = Budget {
            memory_bytes: 2 << 30,
            memory_source: "test".into(),
            work_seconds: 1.0,
        };
        let m = e.check(&budget, "s.toml".as_ref()).unwrap_err().to_string();
        assert!(
            m.starts_with("s.toml: needs about 4 GiB of memory (big: 3 GiB; middle: 1 GiB; small: 10 bytes), over the budget of 2 GiB (test)"),
            "{m}"
        );
        e.items.truncate(1);
        e.add("slow", 0, 3.0);
        let m = e.check(&budget, "s.toml".as_ref()).unwrap_err().to_string();
        assert!(
            m.contains("about 3 s (slow: 3 s), over the work budget of 1 s"),
            "{m}"
        );
        e.items.pop();
        assert!(e.check(&budget, "s.toml".as_ref()).is_ok());
    }
}
