//! Numerical stability at the extremes: every registered
//! technique at every edge, on the RGBA32F analysis target (never clamped
//! depth or 8-bit colour), validation on. Renders are 64x64.
//!
//! # The covering design
//! 1. **Full grid on planes** (`grid_on_planes_...`): every technique in
//!    `REGISTRY` x view elevation {90, 45, 15, 5, 1, 0.1, 0} x height scale
//!    {0, 1e-6, 0.04 (typical), 20 (10x the 2-unit plane)} x z0 {0, 0.5, 1}
//!    (84 configurations per technique), on a 40x40-unit plane with
//!    bricks-plane's texel density, so at low elevations the plane runs from
//!    under the eye to the horizon (every incidence down to 90 degrees). At
//!    0 degrees the eye is in the base plane, which is edge-on, and the
//!    z0 < 1 shells are above the eye, back-facing and culled: nothing
//!    rasterises (the sphere's limb covers 0 degrees incidence).
//! 2. **One factor at a time** (`one_factor_at_a_time_...`) around the base
//!    configuration (the bricks plane: 256x256 16-bit bricks, s = 0.04,
//!    z0 = 1, 45 degrees, every tunable at its default), for every technique:
//!    the sphere's limb (where 0 degrees incidence really rasterises); maps
//!    of 1x1, 2x2, a 37x23 (non-power-of-two) 16-bit PNG, 4096x4096, a
//!    constant map and a single one-texel spike; every numeric tunable at its
//!    minimum and maximum (beyond the range the scene parser refuses the
//!    value: exit code 2, "allowed MIN..=MAX" -- refused, not clamped); a
//!    degenerate tangent frame; mirrored uvs; the camera inside the relief
//!    shell; the object 1e4 units from the origin.
//!
//! Degenerate tangent frames, as built here: the plane's `tile = [1e30, 1]`
//! makes |P_u| = 2e-30 world units per uv (the uv triangle is 1e30 times too
//! large for its world triangle: P_u vanishes below the frame's 1e-12
//! threshold); the relief family documents a fallback for it
//! (`asp_relief_setup`: no offset, status no-tangent) and must report it on
//! every pixel, as must normal mapping. `tile = [1e-30, 1]` is the zero-area
//! uv triangle (u spans 1e-30): asperity takes P_u from the analytic
//! surface, so the frame stays defined (|P_u| = 2e30 along x) and every
//! technique must treat it as healthy. It did not: |P_u|^2 overflowed f32
//! in `length()`, so normal mapping normalised its tangent to zero (and
//! reported a hit) and the relief family fell back, dropping the v offset;
//! `asp_safe_length` (glsl/common/frame.glsl) fixed both.
//!
//! Tessellation factors: a tessellating technique's uniform tunables whose
//! name contains "level" are checked against the device's maxTessellationGenerationLevel (its range
//! must not promise more than the device gives), rendered at min and max and
//! refused beyond, like every other tunable.
//!
//! # Assertions
//! No NaN or Inf in either analysis target; the tangent offset |P_u du +
//! P_v dv| between landed and rasterised uv within each family's documented
//! bound ([`offset_bound`]); the ray distance within that offset plus the
//! slab of the rasterised point; status codes showing the documented
//! fallback where one acted (clamped exactly where V.n < eps on planes,
//! no-tangent on degenerate frames); zero validation errors.
//!
//! Against the ground truth (scratch cache): at 1e4 units the p99 uv error is
//! at most 1.5x the origin's; for every search technique (one with integer
//! uniform tunables) the p99 error is non-increasing as its budget doubles at
//! the extremes; the elevation at which each technique's p99 first exceeds
//! one texel on `bricks-plane` and `spikes-grazing` is written to
//! `target/extremes/summary.json` and parallax fails at a higher elevation
//! than pom or relief; on a smooth ramp, the error each technique gets from
//! 8-bit heights (against the 16-bit truth) and its absence with 16-bit
//! heights, written to `target/extremes/quantisation.json`.
//!
//! Device loss: `ASPERITY_FAULT=device_lost@pass=N` (or
//! `Context::inject_device_lost`) fails the N-th submission as
//! `VK_ERROR_DEVICE_LOST`; the error names the last pass marker recorded into
//! it. Here the naming and the context's survival are tested; the sweep's
//! resume after a loss is tests/bench.rs's.

mod support;

use asperity::accuracy::measure;
use asperity::gpu::{Context, GpuError};
use asperity::metrics::compare;
use asperity::metrics::geometry::{decode_analysis, geometry_metrics, status};
use asperity::reference::truth::{TruthGeometry, TruthOptions, ground_truth, truth_objects};
use asperity::render::renderer::{RenderError, RenderOptions, RenderOutput, Renderer};
use asperity::scene::desc::{LoadedScene, MaterialDesc, SceneDesc};
use asperity::surface::{BitDepth, HeightMap};
use asperity::technique::{BaseMesh, Catalog, ParamBinding, ParamKind, REGISTRY, TechniqueInfo};
use glam::{DVec2, DVec3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use support::{assert_clean, context, scratch, shaders, truth_options};

const SIZE: u32 = 64;
/// The marching techniques' grazing clamp (glsl/common/relief.glsl).
const MARCH_MIN_COS: f64 = 1.0 / 64.0;
const ELEVATIONS: [f64; 7] = [90.0, 45.0, 15.0, 5.0, 1.0, 0.1, 0.0];
/// 0, 1e-6, typical (bricks-plane's), 10x the plane's 2-unit size.
const HEIGHT_SCALES: [f64; 4] = [0.0, 1e-6, 0.04, 20.0];
const Z0S: [f64; 3] = [0.0, 0.5, 1.0];
const BRICKS: &str =
    r#"{ kind = "bricks", size = 256, columns = 4, rows = 8, mortar = 0.12, bevel = 0.15 }"#;

/// One scene of the design, as text (64x64, one light, one material `m`).
struct Spec {
    technique: &'static str,
    camera: String,
    height: String,
    height_scale: f64,
    z0: f64,
    surface: String,
    extra_material: String,
    extra_object: String,
    address: &'static str,
}

impl Spec {
    fn base(technique: &'static str) -> Spec {
        Spec {
            technique,
            camera: orbit(45.0, [0.0, 0.0, 0.0]),
            height: format!("height = {BRICKS}"),
            height_scale: 0.04,
            z0: 1.0,
            surface: r#"{ kind = "plane", size = [2.0, 2.0], tile = [2.0, 2.0] }"#.into(),
            extra_material: String::new(),
            extra_object: String::new(),
            address: "repeat",
        }
    }

    fn text(&self) -> String {
        format!(
            r#"
[image]
size = [{SIZE}, {SIZE}]

[camera]
{camera}

[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]
intensity = 2.5

[materials.m]
technique = "{t}"
albedo = [0.72, 0.36, 0.24]
{height}
height_scale = {s:e}
z0 = {z0}
address = "{address}"
{extra_material}

[[objects]]
surface = {surface}
material = "m"
{extra_object}
"#,
            camera = self.camera,
            t = self.technique,
            height = self.height,
            s = self.height_scale,
            z0 = self.z0,
            address = self.address,
            extra_material = self.extra_material,
            surface = self.surface,
            extra_object = self.extra_object,
        )
    }

    fn load(&self, base_dir: &Path, overrides: &[String]) -> Result<LoadedScene, String> {
        SceneDesc::load_str(
            self.text(),
            Path::new("extremes.toml"),
            base_dir,
            overrides,
            &Catalog,
        )
        .map_err(|e| e.to_string())
    }
}

fn orbit(elevation: f64, target: [f64; 3]) -> String {
    format!(
        "kind = \"orbit\"\nelevation_deg = {elevation:?}\nazimuth_deg = 20\ndistance = 2.6\ntarget = {target:?}\nfov_deg = 45"
    )
}

fn shipped(name: &str, technique: &str, overrides: &[String]) -> LoadedScene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenes")
        .join(format!("{name}.toml"));
    let mut all = vec![
        format!("technique=\"{technique}\""),
        format!("image.size=[{SIZE},{SIZE}]"),
    ];
    all.extend(overrides.iter().cloned());
    SceneDesc::load(&path, &all, &Catalog).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn render(r: &Renderer, scene: &LoadedScene, what: &str) -> RenderOutput {
    r.render(
        scene,
        &RenderOptions {
            analysis: true,
            timed_frames: 0,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{what}: {e}"))
}

fn p99(r: &Renderer, scene: &LoadedScene, cache: &Path, what: &str) -> f64 {
    measure(r, scene, &truth_options(cache))
        .unwrap_or_else(|e| panic!("{what}: {e}"))
        .report
        .uv_error_texels
        .p99
        .unwrap()
}

/// The value a material gives a tunable (its default where unset).
fn tunable(t: &TechniqueInfo, m: &MaterialDesc, name: &str) -> Option<f64> {
    let spec = t.param(name)?;
    Some(
        m.params
            .get(t.name)
            .and_then(|p| p.get(name))
            .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
            .unwrap_or(spec.default),
    )
}

/// The per-pixel relief family's shared frame code (glsl/common/relief.glsl)
/// and its documented no-tangent fallback.
fn has_relief_frame(t: &TechniqueInfo) -> bool {
    t.view_dependent
        && t.uses(asperity::technique::MapKind::Height)
        && t.processing == asperity::technique::Processing::PerPixel
}

/// The grazing eps of a technique's documented clamp, where it has one.
fn clamp_eps(t: &TechniqueInfo, m: &MaterialDesc) -> Option<f64> {
    if let Some(eps) = tunable(t, m, "min_cos") {
        Some(eps)
    } else if t.rides_shell {
        Some(MARCH_MIN_COS)
    } else {
        None
    }
}

/// The documented bound on the tangent offset between landed and rasterised
/// uv, in world units, for a view with `cos = V.n`, `sin = |V_perp|` at the
/// rasterised point (from the technique docs):
/// - not view-dependent (lit, bump, normal, emboss, displacement): 0, the
///   landed uv is the rasterised uv;
/// - parallax (src/technique/parallax.rs): `s max(z0, 1-z0) sin / max(cos, eps)`,
///   eps = `min_cos`;
/// - parallax-offset-limited: `s max(z0, 1-z0) sin` (Welsh: no division);
/// - marching from the shell (rides_shell: steep, pom, relief):
///   `s sin / max(cos, 1/64)` (glsl/common/relief.glsl: at most 64 s);
/// - vdm (glsl/vdm/main.frag): its table's model, a reference surface bent
///   along the view with the normal curvature `curv` there (world units):
///   the arc length below the ray where it reaches depth `s`, or leaves a
///   convex shell (the chord `2 cos / curv`); `s sin / max(cos, 1/64)` on a
///   plane;
/// - any other view-dependent technique: the family's loosest, 64 s.
fn offset_bound(t: &TechniqueInfo, m: &MaterialDesc, cos: f64, sin: f64, curv: f64) -> f64 {
    let (s, z0) = (m.height_scale, m.z0);
    let reach = s * z0.max(1.0 - z0);
    if t.name == "vdm" && curv.abs() > 1e-9 {
        let c = cos.max(MARCH_MIN_COS);
        let sn = (1.0 - c * c).sqrt();
        let chord = if curv > 0.0 {
            2.0 * c / curv
        } else {
            f64::INFINITY
        };
        let k = 2.0 * s - curv * s * s;
        let disc = c * c - curv * k;
        let tr = if disc < 0.0 {
            chord
        } else {
            (k / (c + disc.sqrt())).min(chord)
        };
        (curv * tr * sn).atan2(1.0 - curv * tr * c) / curv
    } else if !t.view_dependent {
        0.0
    } else if t.name == "parallax-offset-limited" {
        reach * sin
    } else if let Some(eps) = tunable(t, m, "min_cos") {
        reach * sin / cos.max(eps)
    } else if t.rides_shell {
        s * sin / cos.max(MARCH_MIN_COS)
    } else {
        64.0 * s
    }
}

#[derive(Default, Debug)]
struct Check {
    drawn: usize,
    by_status: BTreeMap<u32, usize>,
    worst_ratio: f64,
}

#[derive(Clone, Copy, PartialEq)]
enum Frame {
    /// A healthy frame: no-tangent must never appear.
    Healthy,
    /// A degenerate frame: the relief family must fall back everywhere.
    Degenerate,
    /// Curved: the sphere's poles may legitimately fall back.
    Curved,
}

/// Checks the analysis targets of one render against the documented bounds.
fn check(
    scene: &LoadedScene,
    t: &TechniqueInfo,
    out: &RenderOutput,
    frame: Frame,
    what: &str,
) -> Check {
    let landed = out.landed.as_ref().expect("analysis");
    let base = out.base_uv.as_ref().expect("analysis");
    let eye = out.camera.eye;
    let mut c = Check::default();
    let width = out.camera.width;
    for (k, (l, b)) in landed.iter().zip(base).enumerate() {
        assert!(
            l.iter().chain(b).all(|x| x.is_finite()),
            "{what}: non-finite analysis {l:?} {b:?}"
        );
        let st = l[3].round() as u32;
        assert_eq!(l[3], st as f32, "{what}: status {} is not a code", l[3]);
        assert!(st <= status::OUT_OF_STEPS, "{what}: unknown status {st}");
        if st == status::BACKGROUND {
            continue;
        }
        c.drawn += 1;
        *c.by_status.entry(st).or_default() += 1;
        let oi = b[2].round() as i64 - 1;
        assert!(oi >= 0, "{what}: drawn pixel without object id {b:?}");
        let o = &scene.desc.objects[oi as usize];
        let m = &scene.desc.materials[&o.material];
        let (s, z0) = (m.height_scale, m.z0);
        let scale = o.transform.scale.unwrap_or(1.0);
        let origin = DVec3::from(o.transform.translation);
        let base_uv = DVec2::new(b[0] as f64, b[1] as f64);
        let uv = DVec2::new(l[0] as f64, l[1] as f64);
        let p = o.surface.eval(base_uv);
        // Where the technique rasterised: the outer shell for the marches.
        // With the eye inside a plane's shell (glsl/common/relief.glsl's
        // draw modes: the lowest level, the shell from behind, the side
        // walls) the march divides by |V.n| of the pixel's own ray.
        let inside = asperity::render::renderer::eye_inside_shell(&out.camera, o, m);
        let lift = if t.rides_shell { s * (1.0 - z0) } else { 0.0 };
        let q = origin + p.p * scale + p.n * lift;
        let cos = if inside {
            let ray = out.camera.pixel_ray(k as u32 % width, k as u32 / width);
            ray.dir.dot(p.n).abs()
        } else {
            (eye - q).normalize().dot(p.n)
        };
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let d = uv - base_uv;
        if st == status::WALL {
            // A plane's side wall (relief_sides = "walls"): landed on the
            // boundary uv it was rasterised at.
            assert_eq!(
                (l[0], l[1]),
                (b[0], b[1]),
                "{what}: a wall hit moved the uv"
            );
        }
        if st == status::NO_TANGENT {
            assert!(
                frame != Frame::Healthy,
                "{what}: no-tangent on a healthy frame at uv {base_uv}"
            );
            assert_eq!(
                (l[0], l[1]),
                (b[0], b[1]),
                "{what}: the no-tangent fallback moved the uv"
            );
            continue;
        }
        if frame == Frame::Degenerate && has_relief_frame(t) {
            panic!("{what}: status {st} on a degenerate frame (expected no-tangent)");
        }
        if !t.view_dependent {
            assert_eq!(
                (l[0], l[1]),
                (b[0], b[1]),
                "{what}: a view-independent technique moved the uv"
            );
        } else {
            let offset = ((p.pu * d.x + p.pv * d.y) * scale).length();
            // The normal curvature along the view's tangent direction.
            let to_eye = (eye - q).normalize();
            let tangent = to_eye - to_eye.dot(p.n) * p.n;
            let curv = if tangent.length() > 1e-9 && p.pu.length() > 0.0 {
                let tn = tangent.normalize();
                p.normal_curvature(tn.dot(p.tangent()), tn.dot(p.bitangent())) / scale
            } else {
                0.0
            };
            let bound = offset_bound(t, m, cos, sin, curv);
            // 1 % and 1e-5 world units for the interpolated view vector; on
            // curved bases 5 % (P_u, P_v vary across the offset).
            let slack = if frame == Frame::Curved { 1.05 } else { 1.01 };
            if bound > 1e-3 {
                c.worst_ratio = c.worst_ratio.max(offset / bound);
            }
            assert!(
                offset <= bound * slack + 1e-5,
                "{what}: offset {offset} beyond its bound {bound} (cos {cos}, uv {base_uv})"
            );
            // Ray distance: the landed point is within the offset and the
            // slab [-s z0, s (1 - z0)] of the base point; 1e-3 relative for
            // the mesh's chords and f32 view space.
            let dist = l[2] as f64;
            let base_dist = (eye - (origin + p.p * scale)).length();
            assert!(
                (dist - base_dist).abs() <= bound * slack + s + 1e-3 * base_dist + 1e-4,
                "{what}: ray distance {dist} vs base {base_dist} (offset bound {bound}, s {s})"
            );
        }
        if frame != Frame::Curved
            && let Some(eps) = clamp_eps(t, m)
        {
            // Clamped exactly where V.n < eps (2 % band for the
            // interpolated view vector).
            match st {
                status::CLAMPED => {
                    assert!(cos < 1.02 * eps, "{what}: clamped at cos {cos} (eps {eps})")
                }
                status::HIT => assert!(
                    cos > 0.98 * eps,
                    "{what}: hit at cos {cos} below eps {eps}: the clamp did not report"
                ),
                _ => {}
            }
        }
    }
    c
}

/// The grid below for every technique whose registry index is `k` mod
/// `n`: three tests, so each stays well inside nextest's per-test limit on
/// a busy 2-core machine and the shards run side by side.
fn grid_on_planes_shard(k: usize, n: usize) {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let dir = scratch(&format!("extremes-grid-{k}"));
    let mut lines = Vec::new();
    for t in REGISTRY.iter().skip(k).step_by(n) {
        let started = std::time::Instant::now();
        let mut drawn = 0;
        let mut clamped_at_grazing = 0;
        let mut drawn_at_grazing = 0;
        let mut worst: f64 = 0.0;
        let mut per_elevation: BTreeMap<String, usize> = BTreeMap::new();
        for el in ELEVATIONS {
            for s in HEIGHT_SCALES {
                for z0 in Z0S {
                    let mut spec = Spec::base(t.name);
                    spec.camera = orbit(el, [0.0, 0.0, 0.0]);
                    spec.height_scale = s;
                    spec.z0 = z0;
                    // 40x40 units at bricks-plane's uv density (1 uv per
                    // unit): the eye is above the plane at every elevation,
                    // so low views see it from under the eye to the horizon.
                    spec.surface =
                        r#"{ kind = "plane", size = [40.0, 40.0], tile = [40.0, 40.0] }"#.into();
                    // This plane is 103 000 patches. The dense CPU mesh at
                    // its default level is 6.6 M triangles (4.6 s a render
                    // here), and in `screen` mode at s = 20 the patches
                    // behind the eye, which the widened cull keeps, clamp
                    // at level 64 (123 M TES invocations, 11 s). The grid
                    // is about the numbers at the extremes, so both draw at
                    // level 2; the one-factor design covers `screen` at
                    // s = 20 on the small plane.
                    spec.extra_material = match t.base_mesh {
                        BaseMesh::Scene => String::new(),
                        BaseMesh::DensePatches { level, .. } => {
                            format!("params.{:?}.{level} = 2", t.name)
                        }
                        BaseMesh::Patches { .. } => format!(
                            "params.{n:?}.mode = \"fixed\"\nparams.{n:?}.level = 2",
                            n = t.name
                        ),
                    };
                    let what = format!("{} el {el} s {s:e} z0 {z0}", t.name);
                    let scene = spec
                        .load(&dir, &[])
                        .unwrap_or_else(|e| panic!("{what}: {e}"));
                    let out = render(&renderer, &scene, &what);
                    let c = check(&scene, t, &out, Frame::Healthy, &what);
                    drawn += c.drawn;
                    worst = worst.max(c.worst_ratio);
                    *per_elevation.entry(format!("{el}")).or_insert(0) += c.drawn;
                    if el <= 1.0 {
                        drawn_at_grazing += c.drawn;
                        clamped_at_grazing +=
                            c.by_status.get(&status::CLAMPED).copied().unwrap_or(0);
                    }
                }
            }
        }
        lines.push(format!(
            "{}: {drawn} px drawn (by elevation {per_elevation:?}), worst offset/bound {worst:.3}; at <= 1 deg {clamped_at_grazing} of {drawn_at_grazing} px clamped; {:.1} s",
            t.name,
            started.elapsed().as_secs_f64()
        ));
        assert!(drawn > 50_000, "{}: the grid drew only {drawn} px", t.name);
        // At 1 degree and below, V.n at the base is below 0.0175: every
        // parallax pixel (eps 0.05) and the marches' far pixels (eps 1/64)
        // must report the clamp (the per-pixel check above pins where).
        let m = Spec::base(t.name).load(&dir, &[]).unwrap().desc.materials["m"].clone();
        if clamp_eps(t, &m).is_some() {
            assert!(
                clamped_at_grazing > 0,
                "{}: no clamp reported among {drawn_at_grazing} grazing px",
                t.name
            );
        }
        // The worst offset reaches its bound within 3 % for the view-
        // dependent (measured: see the printout), so the bounds are tight.
        if t.view_dependent && t.uses(asperity::technique::MapKind::Height) {
            assert!(
                worst > 0.5,
                "{}: offsets only reach {worst} of the bound",
                t.name
            );
        }
    }
    println!("{}", lines.join("\n"));
    assert_clean(&ctx);
}

#[test]
fn grid_on_planes_elevation_x_height_scale_x_z0_stays_finite_bounded_and_reports_the_clamp_0() {
    grid_on_planes_shard(0, 3);
}

#[test]
fn grid_on_planes_elevation_x_height_scale_x_z0_stays_finite_bounded_and_reports_the_clamp_1() {
    grid_on_planes_shard(1, 3);
}

#[test]
fn grid_on_planes_elevation_x_height_scale_x_z0_stays_finite_bounded_and_reports_the_clamp_2() {
    grid_on_planes_shard(2, 3);
}

fn write_height_png(
    dir: &Path,
    name: &str,
    w: u32,
    h: u32,
    bits: BitDepth,
    f: impl FnMut(u32, u32) -> f64,
) -> PathBuf {
    let map = HeightMap::from_fn(w, h, bits, f).expect("map");
    let path = dir.join(name);
    std::fs::write(&path, map.to_png_bytes().expect("png")).expect("write");
    path
}

#[test]
fn one_factor_at_a_time_around_the_base_for_every_technique() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let dir = scratch("extremes-ofat");
    let npot = write_height_png(&dir, "npot16.png", 37, 23, BitDepth::Sixteen, |i, j| {
        0.5 + 0.5 * ((i as f64) * 0.7).sin() * ((j as f64) * 1.3).cos()
    });
    let tess_limit = ctx.info().max_tessellation_generation_level as f64;
    let mut table = Vec::new();
    for t in REGISTRY {
        // (factor, spec, overrides, frame)
        let mut cases: Vec<(String, Spec, Vec<String>, Frame)> = Vec::new();
        cases.push(("base".into(), Spec::base(t.name), vec![], Frame::Healthy));
        for (name, height) in [
            (
                "map 1x1",
                r#"height = { kind = "constant", size = 1, value = 0.7 }"#.to_string(),
            ),
            (
                "map 2x2",
                r#"height = { kind = "ramp", size = [2, 2], from = 0.0, to = 1.0 }"#.to_string(),
            ),
            (
                "map 37x23 16-bit",
                format!("height_map = {:?}", npot.display().to_string()),
            ),
            // A ramp: cheap to generate at 16M texels, and with repeat
            // addressing it has a full-height cliff at u = 0.
            // cone-step's cone map tests every cell its cones reach: on
            // this ramp's cliff that is 16 s at 1024^2 on 2 cores, minutes
            // at 4096^2, so it takes the large map at 1024^2.
            if t.name == "cone-step" {
                (
                    "map 1024x1024",
                    r#"height = { kind = "ramp", size = 1024, from = 0.0, to = 1.0 }"#.to_string(),
                )
            } else {
                (
                    "map 4096x4096",
                    r#"height = { kind = "ramp", size = 4096, from = 0.0, to = 1.0 }"#.to_string(),
                )
            },
            (
                "map constant",
                r#"height = { kind = "constant", size = 64, value = 0.5 }"#.to_string(),
            ),
            (
                "map one spike",
                r#"height = { kind = "spikes", size = 64, seed = 1, count = 1 }"#.to_string(),
            ),
        ] {
            let mut spec = Spec::base(t.name);
            spec.height = height;
            cases.push((name.into(), spec, vec![], Frame::Healthy));
        }
        // Numeric tunables at min and max; beyond is refused by the parser.
        for p in t.params {
            let (lo, hi, int) = match p.kind {
                ParamKind::Int { min, max } => (min as f64, max as f64, true),
                ParamKind::Float { min, max } => (min, max, false),
                _ => continue,
            };
            if !matches!(p.binding, ParamBinding::Uniform(_)) {
                continue;
            }
            if p.name.contains("level") && t.stages.tess_control.is_some() {
                assert!(
                    hi <= tess_limit,
                    "{}.{}: max {hi} beyond the device's tessellation limit {tess_limit}",
                    t.name,
                    p.name
                );
            }
            // As the parser's message prints the range (Display).
            let shown = |v: f64| {
                if int {
                    format!("{}", v as i64)
                } else {
                    format!("{v}")
                }
            };
            let fmt = |v: f64| {
                if int {
                    format!("{}", v as i64)
                } else {
                    format!("{v:?}")
                }
            };
            for (label, v) in [("min", lo), ("max", hi)] {
                cases.push((
                    format!("{}={} ({label})", p.name, fmt(v)),
                    Spec::base(t.name),
                    vec![format!("{}.{}={}", t.name, p.name, fmt(v))],
                    Frame::Healthy,
                ));
            }
            for beyond in [hi + 1.0_f64.max(hi), lo - 1.0] {
                let set = format!("{}.{}={}", t.name, p.name, fmt(beyond));
                let err = Spec::base(t.name)
                    .load(&dir, std::slice::from_ref(&set))
                    .err()
                    .unwrap_or_else(|| panic!("{set}: accepted beyond its range"));
                assert!(
                    err.contains(&format!("allowed {}..={}", shown(lo), shown(hi))),
                    "{set}: refused without naming the range: {err}"
                );
            }
        }
        for (tile, frame) in [
            ("[1e30, 1.0]", Frame::Degenerate),
            ("[1e-30, 1.0]", Frame::Healthy),
        ] {
            let mut spec = Spec::base(t.name);
            spec.surface = format!(r#"{{ kind = "plane", size = [2.0, 2.0], tile = {tile} }}"#);
            cases.push((format!("degenerate uv tile {tile}"), spec, vec![], frame));
        }
        {
            let mut spec = Spec::base(t.name);
            spec.surface =
                r#"{ kind = "plane", size = [2.0, 2.0], tile = [2.0, 2.0], mirror_u = true }"#
                    .into();
            cases.push(("mirrored uv".into(), spec, vec![], Frame::Healthy));
        }
        {
            // z0 = 0: the shell is s = 0.04 above the base; the eye is at
            // half that height, looking along the slab.
            let mut spec = Spec::base(t.name);
            spec.z0 = 0.0;
            spec.camera =
                "kind = \"look-at\"\neye = [0.1, 0.02, 0.7]\ntarget = [-0.2, 0.0, -0.6]".into();
            cases.push((
                "camera inside the shell".into(),
                spec,
                vec![],
                Frame::Healthy,
            ));
        }
        {
            // 10x the plane's size, at the technique's defaults.
            let mut spec = Spec::base(t.name);
            spec.height_scale = 20.0;
            cases.push(("height scale 20".into(), spec, vec![], Frame::Healthy));
        }
        {
            let mut spec = Spec::base(t.name);
            spec.camera = orbit(45.0, [1e4, 0.0, 0.0]);
            spec.extra_object = "transform = { translation = [1e4, 0.0, 0.0] }".into();
            cases.push((
                "1e4 units from the origin".into(),
                spec,
                vec![],
                Frame::Healthy,
            ));
        }
        for (factor, spec, overrides, frame) in &cases {
            let started = std::time::Instant::now();
            let what = format!("{} / {factor}", t.name);
            let scene = spec
                .load(&dir, overrides)
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            let out = render(&renderer, &scene, &what);
            let c = check(&scene, t, &out, *frame, &what);
            if *frame == Frame::Degenerate
                && (has_relief_frame(t) || t.uses(asperity::technique::MapKind::Normal))
            {
                // Normal mapping reports its frame too (glsl/normal).
                assert_eq!(
                    c.by_status.get(&status::NO_TANGENT).copied().unwrap_or(0),
                    c.drawn,
                    "{what}: the no-tangent fallback did not report everywhere"
                );
                assert!(c.drawn > 1000, "{what}: drew {} px", c.drawn);
            }
            table.push(format!(
                "{what}: {} px {:?} worst offset/bound {:.3}; {:.2} s",
                c.drawn,
                c.by_status,
                c.worst_ratio,
                started.elapsed().as_secs_f64()
            ));
        }
        // The sphere: its limb is where 0 degrees incidence rasterises.
        for el in [10.0, 90.0] {
            let started = std::time::Instant::now();
            let what = format!("{} / sphere limb, elevation {el}", t.name);
            let scene = shipped(
                "cobble-sphere",
                t.name,
                &[format!("camera.elevation_deg={el}")],
            );
            let out = render(&renderer, &scene, &what);
            let c = check(&scene, t, &out, Frame::Curved, &what);
            assert!(c.drawn > 1000, "{what}: drew {} px", c.drawn);
            table.push(format!(
                "{what}: {} px {:?} worst offset/bound {:.3}; {:.2} s",
                c.drawn,
                c.by_status,
                c.worst_ratio,
                started.elapsed().as_secs_f64()
            ));
        }
    }
    println!("{}", table.join("\n"));
    assert_clean(&ctx);
}

/// The eye inside the relief shell (z0 = 0: between the base and the shell
/// s above it), over a field of one-texel spikes so the eye is in free air:
/// the marching techniques draw the relief below the eye (the base facing
/// it, marched from the eye down), the spikes above its level (the shell
/// from behind, marched up, the sky a miss) and what the rays leaving the
/// slab sideways meet (its side walls), and converge to the truth as their
/// budget grows. Before the inside draws they drew nothing here (the
/// shell faces away from an eye under it).
#[test]
fn eye_inside_the_shell_marches_from_the_eye_and_converges_to_the_truth() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let dir = scratch("extremes-inside");
    let mut lines = Vec::new();
    for t in REGISTRY.iter().filter(|t| t.marches_from_inside) {
        let mut spec = Spec::base(t.name);
        spec.z0 = 0.0;
        spec.height_scale = 0.2;
        spec.height = r#"height = { kind = "spikes", size = 32, seed = 3, count = 12 }"#.into();
        // The eye 0.08 above the base, under the shell at 0.2.
        spec.camera =
            "kind = \"look-at\"\neye = [0.1, 0.08, 0.9]\ntarget = [-0.2, 0.03, -0.6]".into();
        let budget = budget_sets(t, 256);
        let mut p99s = Vec::new();
        for (label, sets) in [("default", vec![]), ("256 steps", budget)] {
            let scene = spec.load(&dir, &sets).expect("scene loads");
            let what = format!("{} inside, {label}", t.name);
            let out = render(&renderer, &scene, &what);
            assert_eq!(out.plan.inside_shell, vec!["object0".to_string()], "{what}");
            check(&scene, t, &out, Frame::Healthy, &what);
            let a = measure(&renderer, &scene, &truth_options(&dir.join("cache")))
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            let r = &a.report;
            lines.push(format!(
                "{what}: {} px drawn, uv p99 {:.3} texels, hit/miss {:.3}",
                r.compared_pixels,
                r.uv_error_texels.p99.unwrap(),
                r.hit_miss_disagreement
            ));
            // Measured at 64x64: hit/miss 0.058 (pom) to 0.085 at the
            // defaults, 0.021 at 256 steps (the side walls close the band
            // at the horizon whose rays leave the slab beyond the plane's
            // edge: 0.122 without them); nothing drawn would be the truth's
            // coverage, about 0.5 of the frame. uv p99 at the defaults 10.8
            // (steep), 0.90 (pom), 10.1 (relief) texels: 32 layers over the
            // long spans to the far walls; at 256 steps 0.228, 0.041, 0.031.
            let (max_hm, max_p99) = if label == "default" {
                (0.1, 12.0)
            } else {
                (0.03, 0.3)
            };
            assert!(
                r.hit_miss_disagreement <= max_hm,
                "{what}: hit/miss disagreement {}",
                r.hit_miss_disagreement
            );
            assert!(
                r.uv_error_texels.p99.unwrap() <= max_p99,
                "{what}: uv p99 {} texels",
                r.uv_error_texels.p99.unwrap()
            );
            p99s.push(r.uv_error_texels.p99.unwrap());
        }
        // The larger budget lands at least 5x closer (measured 22x-325x),
        // unless the default already lands within 0.05 texel and the larger
        // budget keeps it (an exact search: maxmip measured 0.0297 at both,
        // what its inside draws' virtual entry allows; relief at 256 steps
        // 0.031).
        let exact = p99s[0] <= 0.05 && p99s[1] <= p99s[0] + 1e-3;
        assert!(
            p99s[1] * 5.0 <= p99s[0] || exact,
            "{}: uv p99 {p99s:?} does not converge",
            t.name
        );
    }
    println!("{}", lines.join("\n"));
    assert_clean(&ctx);
}

/// Beside the render tests above: the error against the truth 1e4 units from
/// the origin is at most 1.5x the error at the origin.
#[test]
fn far_from_the_origin_the_error_is_at_most_1_5x_the_origin_s() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let dir = scratch("extremes-far");
    let mut lines = Vec::new();
    for t in REGISTRY {
        let near = Spec::base(t.name).load(&dir, &[]).unwrap();
        let mut far = Spec::base(t.name);
        far.camera = orbit(45.0, [1e4, 0.0, 0.0]);
        far.extra_object = "transform = { translation = [1e4, 0.0, 0.0] }".into();
        let far = far.load(&dir, &[]).unwrap();
        let e0 = p99(&renderer, &near, &dir, t.name);
        let e1 = p99(&renderer, &far, &dir, t.name);
        lines.push(format!(
            "{}: p99 {e0:.4} at the origin, {e1:.4} at 1e4",
            t.name
        ));
        // A 0.01-texel floor keeps a near-exact technique from failing on
        // noise (none is that close at s = 0.04, 45 degrees).
        assert!(
            e1 <= 1.5 * e0.max(0.01),
            "{}: p99 {e1} texels at 1e4 units vs {e0} at the origin",
            t.name
        );
    }
    println!("{}", lines.join("\n"));
    assert_clean(&ctx);
}

/// The budget of a search technique: every integer uniform tunable at `n`,
/// clamped to its range (pom: min = max layers = n; relief: n linear steps,
/// min(n, 32) bisections; steep: n layers).
fn budget_sets(t: &TechniqueInfo, n: i64) -> Vec<String> {
    t.params
        .iter()
        .filter_map(|p| match (p.kind, p.binding) {
            (ParamKind::Int { min, max }, ParamBinding::Uniform(_)) => {
                Some(format!("{}.{}={}", t.name, p.name, n.clamp(min, max)))
            }
            _ => None,
        })
        .collect()
}

fn is_search(t: &TechniqueInfo) -> bool {
    !budget_sets(t, 1).is_empty()
}

/// Tolerance per doubling: 0.02 texels, or 3 % of the previous p99 where
/// the search is still far off (p99 of tens of texels). A steep search's
/// samples at 2n contain those at n, so its first inside sample is never
/// later and its error never grows, pixel by pixel; pom's secant step can
/// land on either side of the crossing, so with budgets of 2-16 its p99
/// wobbles. Measured at 64x64: pom on bricks-plane at 5 degrees 113.4 ->
/// 115.5 (budget 2 -> 4, +1.8 %) and 30.87 -> 31.69 (8 -> 16, +2.6 %); every
/// other step fell.
const MONOTONE_EPS_TEXELS: f64 = 0.02;
const MONOTONE_EPS_RELATIVE: f64 = 0.03;

#[test]
fn search_error_is_non_increasing_as_the_budget_doubles_at_the_extremes() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("extremes-convergence");
    let budgets = [2i64, 4, 8, 16, 32, 64, 128, 256];
    let mut searched = 0;
    for t in REGISTRY.iter().filter(|t| is_search(t)) {
        searched += 1;
        for (scene_name, extra) in [
            ("spikes-grazing", vec![]),
            ("bricks-plane", vec!["camera.elevation_deg=5".to_string()]),
        ] {
            let errors: Vec<f64> = budgets
                .iter()
                .map(|&n| {
                    let mut sets = extra.clone();
                    sets.extend(budget_sets(t, n));
                    p99(
                        &renderer,
                        &shipped(scene_name, t.name, &sets),
                        &cache,
                        t.name,
                    )
                })
                .collect();
            println!(
                "{} on {scene_name}: p99 for budgets {budgets:?}: {errors:.4?}",
                t.name
            );
            for (i, w) in errors.windows(2).enumerate() {
                assert!(
                    w[1] <= w[0] + MONOTONE_EPS_TEXELS.max(MONOTONE_EPS_RELATIVE * w[0]),
                    "{} on {scene_name}: p99 rose {} -> {} texels as the budget went {} -> {}",
                    t.name,
                    w[0],
                    w[1],
                    budgets[i],
                    budgets[i + 1]
                );
            }
            // And the doubling buys something: 128x the budget cuts p99 at
            // least tenfold (measured: 198x to 2.4e5x).
            let (first, last) = (errors[0], errors[errors.len() - 1]);
            assert!(
                last < 0.1 * first,
                "{} on {scene_name}: p99 {first} -> {last} over the sweep",
                t.name
            );
        }
    }
    assert!(
        searched >= 3,
        "only {searched} search techniques registered"
    );
    assert_clean(&ctx);
}

fn summary_dir() -> PathBuf {
    // CARGO_TARGET_TMPDIR is <target>/tmp: the summary goes to <target>/extremes.
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("..")
        .join("extremes");
    std::fs::create_dir_all(&dir).expect("target/extremes");
    dir
}

const SWEEP: [f64; 11] = [
    90.0, 75.0, 60.0, 45.0, 30.0, 20.0, 15.0, 10.0, 5.0, 2.0, 1.0,
];

#[test]
fn failure_elevation_per_technique_is_summarised_and_parallax_fails_before_pom_and_relief() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("extremes-elevation");
    let mut summary = serde_json::Map::new();
    let mut first_fail: BTreeMap<(&str, &str), f64> = BTreeMap::new();
    for t in REGISTRY {
        let mut entry = serde_json::Map::new();
        for scene_name in ["bricks-plane", "spikes-grazing"] {
            let mut p99s = Vec::new();
            let mut fail = None;
            for el in SWEEP {
                let e = p99(
                    &renderer,
                    &shipped(scene_name, t.name, &[format!("camera.elevation_deg={el}")]),
                    &cache,
                    t.name,
                );
                p99s.push(e);
                if e > 1.0 {
                    fail = Some(el);
                    break;
                }
            }
            let lowest_ok = match fail {
                None => Some(SWEEP[SWEEP.len() - 1]),
                Some(f) => SWEEP.iter().copied().take_while(|&e| e > f).last(),
            };
            first_fail.insert((t.name, scene_name), fail.unwrap_or(0.0));
            entry.insert(
                scene_name.into(),
                serde_json::json!({
                    "first_elevation_over_1_texel_p99": fail,
                    "lowest_elevation_within_1_texel_p99": lowest_ok,
                    "p99_by_elevation": SWEEP.iter().zip(&p99s).map(|(e, p)| serde_json::json!([e, p])).collect::<Vec<_>>(),
                }),
            );
            println!(
                "{} on {scene_name}: first over 1 texel at {fail:?} deg, lowest within {lowest_ok:?} (p99s {p99s:.3?})",
                t.name
            );
        }
        summary.insert(t.name.into(), serde_json::Value::Object(entry));
    }
    let doc = serde_json::json!({
        "size": [SIZE, SIZE],
        "elevations_deg": SWEEP,
        "threshold_texels_p99": 1.0,
        "note": "first_elevation_over_1_texel_p99: the highest elevation of the downward sweep whose p99 uv error exceeds 1 height-map texel (null: never, down to 1 degree); lowest_elevation_within_1_texel_p99: the last elevation before it (null: fails already at 90)",
        "techniques": summary,
    });
    let path = summary_dir().join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&doc).unwrap()).expect("summary");
    println!("wrote {}", path.display());
    for scene_name in ["bricks-plane", "spikes-grazing"] {
        let f = |t: &str| first_fail.get(&(t, scene_name)).copied();
        if let (Some(par), Some(pom), Some(relief)) = (f("parallax"), f("pom"), f("relief")) {
            assert!(
                par > pom && par > relief,
                "{scene_name}: parallax fails at {par} deg, pom at {pom}, relief at {relief} (0: never)"
            );
        }
    }
    assert_clean(&ctx);
}

#[test]
fn quantisation_8_bit_heights_on_a_smooth_ramp_against_the_16_bit_truth() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let dir = scratch("extremes-quantisation");
    // 0.4 -> 0.6 over 256 texels: 51 8-bit levels, a step every 5 texels;
    // 16-bit steps are 1/65535, far below anything measurable here.
    let ramp = |_: u32, i: u32| 0.4 + 0.2 * (i as f64 + 0.5) / 256.0;
    let p8 = write_height_png(&dir, "ramp8.png", 256, 256, BitDepth::Eight, |i, j| {
        ramp(j, i)
    });
    let p16 = write_height_png(&dir, "ramp16.png", 256, 256, BitDepth::Sixteen, |i, j| {
        ramp(j, i)
    });
    let scene_for = |t: &'static str, path: &Path| {
        let mut spec = Spec::base(t);
        spec.height = format!("height_map = {:?}", path.display().to_string());
        spec.height_scale = 0.3;
        spec.z0 = 0.5;
        spec.address = "clamp";
        spec.surface = r#"{ kind = "plane", size = [2.0, 2.0], tile = [1.0, 1.0] }"#.into();
        spec.load(&dir, &[]).unwrap()
    };
    let mut rows = serde_json::Map::new();
    let mut lines = Vec::new();
    let mut best_landing: Vec<(&str, f64, f64)> = Vec::new();
    for t in REGISTRY {
        let s16 = scene_for(t.name, &p16);
        let s8 = scene_for(t.name, &p8);
        let truth = ground_truth(
            &s16,
            &TruthOptions {
                cache_dir: Some(dir.clone()),
                ..Default::default()
            },
        )
        .expect("truth");
        let (objects, _) = truth_objects(&s16).expect("objects");
        let samples = truth.samples();
        let measure_against_truth = |out: &RenderOutput| {
            let tech = decode_analysis(out.landed.as_ref().unwrap(), out.base_uv.as_ref().unwrap());
            let c = compare(&truth.color, &out.color, None).unwrap();
            let g = geometry_metrics(&out.camera, &samples, &tech, &TruthGeometry(&objects), None);
            (
                g.uv_error_texels.p99.unwrap(),
                c.metrics.flip.mean,
                c.metrics.max_abs_lsb,
            )
        };
        let r16 = render(&renderer, &s16, t.name);
        let r8 = render(&renderer, &s8, t.name);
        let (uv16, flip16, lsb16) = measure_against_truth(&r16);
        let (uv8, flip8, lsb8) = measure_against_truth(&r8);
        lines.push(format!(
            "{}: 16-bit p99 {uv16:.4} texels FLIP {flip16:.5} max {lsb16} LSB; 8-bit p99 {uv8:.4} FLIP {flip8:.5} max {lsb8} LSB (quantisation: +{:.4} texels, +{:.5} FLIP)",
            t.name,
            uv8 - uv16,
            flip8 - flip16
        ));
        rows.insert(
            t.name.into(),
            serde_json::json!({
                "bits16": {"uv_p99_texels": uv16, "flip_mean": flip16, "max_abs_lsb": lsb16},
                "bits8": {"uv_p99_texels": uv8, "flip_mean": flip8, "max_abs_lsb": lsb8},
                "quantisation_uv_p99_texels": uv8 - uv16,
                "quantisation_flip_mean": flip8 - flip16,
            }),
        );
        if t.view_dependent {
            best_landing.push((t.name, uv16, uv8));
        }
        if t.maps.is_empty() {
            // No map, nothing to quantise: the two renders are identical.
            assert_eq!(
                r8.color, r16.color,
                "{}: a mapless technique saw the map's bit depth",
                t.name
            );
        } else {
            // Emboss's own first-order error against the truth (FLIP
            // 0.046 here) hides the terraces in the mean: measured 8-bit
            // 0.04614 vs 16-bit 0.04617 (float mode), so for emboss the
            // trace is asserted in the image itself (measured: 597 pixels
            // over 1 LSB apart, up to 5 LSB).
            let apart = compare(&r8.color, &r16.color, None)
                .unwrap()
                .metrics
                .pixels_over_1lsb;
            let emboss = t.name.starts_with("emboss");
            assert!(
                flip8 > flip16 || (emboss && apart > 100),
                "{}: 8-bit heights left no trace (FLIP {flip8} vs {flip16})",
                t.name
            );
        }
    }
    println!("{}", lines.join("\n"));
    // The converged search (the smallest 16-bit landing error) shows the
    // quantisation in where it lands, and its absence with 16 bits.
    // Measured: pom 0.0003 texels with 16-bit heights, 0.077 with 8-bit.
    let (best, uv16, uv8) = best_landing
        .iter()
        .copied()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("a view-dependent technique");
    assert!(uv16 < 0.01, "{best}: 16-bit landing p99 {uv16} texels");
    assert!(
        uv8 > 10.0 * uv16,
        "{best}: 8-bit landing p99 {uv8} vs {uv16} with 16-bit"
    );
    let path = summary_dir().join("quantisation.json");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&serde_json::Value::Object(rows)).unwrap(),
    )
    .expect("quantisation.json");
    assert_clean(&ctx);
}

fn device_lost(e: &RenderError) -> Option<(&Option<String>, &Vec<String>, bool)> {
    match e {
        RenderError::Gpu(GpuError::DeviceLost {
            last_pass,
            passes,
            injected,
            ..
        }) => Some((last_pass, passes, *injected)),
        _ => None,
    }
}

/// Fails every submission of one render in turn: each error is a lost
/// device naming the last pass recorded; the frame's names the frame's last
/// pass; the context survives an injected fault.
fn fault_each_submission(
    ctx: &Context,
    renderer: &Renderer,
    scene: &LoadedScene,
    frame_last: &str,
    frame_passes: &[&str],
) {
    let clean = render(renderer, scene, "clean");
    let before = ctx.submissions();
    let again = render(renderer, scene, "again");
    let per_render = ctx.submissions() - before;
    assert!(per_render >= 2, "{per_render} submissions per render");
    assert_eq!(clean.color, again.color);
    let mut names = Vec::new();
    for k in 1..=per_render {
        ctx.inject_device_lost(Some(ctx.submissions() + k));
        let err = renderer
            .render(
                scene,
                &RenderOptions {
                    analysis: true,
                    timed_frames: 0,
                    ..Default::default()
                },
            )
            .err()
            .unwrap_or_else(|| panic!("submission {k} of {per_render} was not failed"));
        let msg = err.to_string();
        let (last, passes, injected) =
            device_lost(&err).unwrap_or_else(|| panic!("not a lost device: {msg}"));
        assert!(injected, "{msg}");
        assert!(
            msg.contains("ERROR_DEVICE_LOST") && msg.contains("last pass recorded: '"),
            "{msg}"
        );
        let last = last
            .clone()
            .unwrap_or_else(|| panic!("no pass named: {msg}"));
        assert!(msg.contains(&format!("'{last}'")), "{msg}");
        if last == frame_last {
            let got: Vec<&str> = passes.iter().map(String::as_str).collect();
            assert_eq!(got, frame_passes, "{msg}");
        }
        names.push(last);
    }
    ctx.inject_device_lost(None);
    println!(
        "{}: failed submissions named {names:?}",
        scene.desc.materials.values().next().unwrap().technique
    );
    assert_eq!(
        names.iter().filter(|n| *n == frame_last).count(),
        1,
        "exactly one submission is the frame: {names:?}"
    );
    assert!(
        names.iter().any(|n| n.starts_with("readback ")),
        "{names:?}"
    );
    // Nothing reached the queue: the device renders the same frame after.
    let after = render(renderer, scene, "after the fault");
    assert_eq!(
        clean.color, after.color,
        "the frame changed after an injected fault"
    );
}

#[test]
fn device_lost_injected_at_each_submission_names_the_last_pass_recorded() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let dir = scratch("extremes-fault");
    let single = Spec::base("pom").load(&dir, &[]).unwrap();
    fault_each_submission(&ctx, &renderer, &single, "main", &["main"]);
    if let Some(t) = REGISTRY.iter().find(|t| t.is_multi_pass()) {
        let scene = Spec::base(t.name).load(&dir, &[]).unwrap();
        let out = render(&renderer, &scene, t.name);
        let mut expected: Vec<&str> = out.passes.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(expected.last(), Some(&"encode"));
        let owned: Vec<String> = expected.iter().map(|s| s.to_string()).collect();
        expected = owned.iter().map(String::as_str).collect();
        fault_each_submission(&ctx, &renderer, &scene, "encode", &expected);
    }
    assert_eq!(
        asperity::gpu::parse_fault("device_lost@pass=3").unwrap(),
        Some(3)
    );
    assert_eq!(asperity::gpu::parse_fault("").unwrap(), None);
    for bad in [
        "device_lost@pass=0",
        "device_lost",
        "oom@pass=1",
        "device_lost@pass=x",
    ] {
        let e = asperity::gpu::parse_fault(bad).unwrap_err().to_string();
        assert!(
            e.contains("ASPERITY_FAULT") && e.contains("device_lost@pass=N"),
            "{bad}: {e}"
        );
    }
    assert_clean(&ctx);
}

#[test]
fn asperity_fault_env_fails_the_cli_naming_the_pass_and_a_bad_value_is_refused() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/bricks-plane.toml");
    let dir = scratch("extremes-fault-cli");
    let out_png = dir.join("out.png");
    let run = |fault: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_asperity"))
            .env(asperity::gpu::FAULT_ENV, fault)
            .args(["--validation", "render"])
            .arg(&scene)
            .arg("-o")
            .arg(&out_png)
            .args(["--size", "32x32", "--technique", "relief"])
            .output()
            .expect("asperity runs")
    };
    let mut named = Vec::new();
    for n in 1..=12 {
        let out = run(&format!("device_lost@pass={n}"));
        let err = String::from_utf8_lossy(&out.stderr);
        if out.status.success() {
            break;
        }
        assert_eq!(out.status.code(), Some(1), "pass={n}: {err}");
        assert!(
            err.contains("ERROR_DEVICE_LOST") && err.contains("(injected by ASPERITY_FAULT)"),
            "{err}"
        );
        let name = err
            .split("last pass recorded: '")
            .nth(1)
            .and_then(|s| s.split('\'').next())
            .map(str::to_string);
        named.push(name.unwrap_or_else(|| panic!("pass={n}: no pass named: {err}")));
    }
    println!("ASPERITY_FAULT=device_lost@pass=N for N = 1..: {named:?}");
    assert!(named.iter().any(|n| n == "main"), "{named:?}");
    let out = run("device_lost@pass=nope");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("ASPERITY_FAULT"),
        "{err}"
    );
}
