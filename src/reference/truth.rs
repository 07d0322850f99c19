//! The ground-truth image of a scene: the exact tracer ([`super`]) plus the
//! shared BRDF's f64 twin, with a disk cache.
//!
//! Shading follows the renderer's conventions exactly: albedo decoded from
//! sRGB per texel and reconstructed bilinearly, lights as the scene gives
//! them, output encoded to sRGB8. The shading normal is, by default, the
//! material's normal map (derived from the height map with the renderer's
//! filter and reference Jacobian, or loaded) at the landed uv, so a
//! technique's image error isolates where it lands; `exact_normals` shades
//! with the true normal of `P'` instead. Shadows (the light ray traced
//! against the same surfaces) are off unless asked for, so comparisons can
//! be made with shadows off for everyone.
//!
//! The cache key hashes the fully resolved scene (with every material's
//! technique and tunables removed: the truth does not depend on them), the
//! contents of every map, the options and [`TRUTH_VERSION`].

use super::{Hit, RefObject, RefScene, ReferenceError};
use crate::io::{ContentHash, ContentKey, write_atomic};
use crate::lighting::{self, Light, LightSet, Material};
use crate::metrics::geometry::{HitClass, ObjectGeometry, TruthSample};
use crate::scene::desc::{LightDesc, LoadedScene, MaterialDesc};
use crate::scene::maps::{material_height, reference_jacobian};
use crate::scene::{self, object_to_world};
use crate::surface::sample::sample_bilinear;
use crate::surface::{HeightMap, NormalMap, NormalParams, TexelSource};
use glam::{DMat3, DVec2, DVec3, DVec4};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Bump when tracing or shading changes: old cache entries stop matching.
pub const TRUTH_VERSION: u32 = 2;

/// How to trace and shade the truth.
#[derive(Clone, Debug, Default)]
pub struct TruthOptions {
    /// Trace each light ray against the scene.
    pub shadows: bool,
    /// Shade with the exact normal of P' instead of the normal map.
    pub exact_normals: bool,
    /// Where the tracing reports its rows (stage `reference`); `None`
    /// reports nothing.
    pub progress: crate::io::ProgressSink,
    /// Where cached results live; `None` disables the cache.
    pub cache_dir: Option<PathBuf>,
}

/// One pixel of the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthPixel {
    /// What the pixel's ray hit: object, uv, distance.
    pub sample: TruthSample,
    /// Shading normal used (world).
    pub normal: DVec3,
    /// Bit i set: light i is blocked (only with `shadows`).
    pub shadow_mask: u8,
}

/// The exact image of a scene: per pixel, the ray's first hit on the
/// relief surface `P'` (f64), shaded with the renderer's BRDF.
pub struct GroundTruth {
    /// Image width, in pixels.
    pub width: u32,
    /// Image height, in pixels.
    pub height: u32,
    /// sRGB8, encoded as the renderer's colour target is.
    pub color: image::RgbaImage,
    /// Row-major, one per pixel; `None` where the ray meets no object.
    pub pixels: Vec<Option<TruthPixel>>,
    /// Loaded from the disk cache rather than traced.
    pub cache_hit: bool,
    /// The cache key (content hash of the scene, maps and options).
    pub key: String,
    /// Wall time to trace or load it, in seconds.
    pub seconds: f64,
}

impl GroundTruth {
    /// The hit of each pixel, without its shading.
    pub fn samples(&self) -> Vec<Option<TruthSample>> {
        self.pixels.iter().map(|p| p.map(|p| p.sample)).collect()
    }
}

/// Everything the truth needs per object, resolved once.
pub struct TruthObject {
    /// The object's relief surface, as the tracer intersects it.
    pub reference: RefObject,
    /// Its material as the scene describes it.
    pub material: MaterialDesc,
    normal: Option<NormalMap>,
    /// Reference Jacobian of a derived normal map (None: loaded, used as is).
    normal_ref: Option<DVec2>,
    albedo: Option<LinearImage>,
    rotation: DMat3,
    scale: f64,
}

/// Linear RGB texels decoded from an sRGB image.
struct LinearImage {
    width: u32,
    height: u32,
    rgb: Vec<[f64; 3]>,
}

struct Channel<'a>(&'a LinearImage, usize);

impl TexelSource for Channel<'_> {
    fn width(&self) -> u32 {
        self.0.width
    }
    fn height(&self) -> u32 {
        self.0.height
    }
    fn fetch(&self, i: u32, j: u32) -> f64 {
        self.0.rgb[(j * self.0.width + i) as usize][self.1]
    }
}

/// Resolves the scene's objects for tracing and shading, and hashes them.
pub fn truth_objects(
    scene: &LoadedScene,
) -> Result<(Vec<TruthObject>, ContentKey), ReferenceError> {
    let desc = &scene.desc;
    let mut key = ContentHash::new();
    key.write(&TRUTH_VERSION.to_le_bytes());
    let mut neutral = desc.clone();
    for m in neutral.materials.values_mut() {
        m.technique = String::new();
        m.params.clear();
    }
    key.write(
        serde_json::to_string(&neutral)
            .unwrap_or_default()
            .as_bytes(),
    );
    let mut heights: std::collections::HashMap<String, Option<Arc<HeightMap>>> = Default::default();
    let mut objects = Vec::new();
    for (i, o) in desc.objects.iter().enumerate() {
        let Some(m) = desc.materials.get(&o.material) else {
            return Err(ReferenceError::Scene(scene.error(
                &format!("objects[{i}].material"),
                format!("unknown material '{}'", o.material),
            )));
        };
        if !heights.contains_key(&o.material) {
            let h = material_height(scene, &o.material, m)?.map(Arc::new);
            if let Some(h) = &h {
                for t in h.texels() {
                    key.write(&t.to_le_bytes());
                }
            }
            heights.insert(o.material.clone(), h);
        }
        let height = heights[&o.material].clone();
        // An imported mesh's vertices and triangles (the scene names only
        // its file).
        if let Some(b) = o.surface.mesh_base() {
            for v in b.positions.iter().chain(&b.normals) {
                key.write(&v.to_array().map(f64::to_le_bytes).concat());
            }
            for uv in &b.uvs {
                key.write(&uv.to_array().map(f64::to_le_bytes).concat());
            }
            for t in &b.triangles {
                key.write(&t.map(u32::to_le_bytes).concat());
            }
        }
        let given = crate::scene::maps::material_normal_map(scene, &o.material, m)?;
        let (normal, normal_ref) = match given {
            Some(map) => {
                for t in map.texels() {
                    key.write(&t[0].to_le_bytes());
                    key.write(&t[1].to_le_bytes());
                }
                (Some(map), None)
            }
            None => match &height {
                Some(h) if m.height_scale > 0.0 => {
                    // Baked per object for its own uv scale, as the renderer does.
                    let jac = DVec2::from(reference_jacobian(o));
                    let map = NormalMap::from_height(
                        h,
                        &NormalParams {
                            height_scale: m.height_scale,
                            world_per_uv: jac,
                            address: m.address,
                        },
                    )
                    .map_err(|e| scene.error(&format!("objects[{i}].surface"), e.to_string()))?;
                    (Some(map), Some(jac))
                }
                _ => (None, None),
            },
        };
        let albedo = match crate::scene::maps::material_albedo(scene, &o.material, m)? {
            Some(img) => {
                key.write(img.as_raw());
                Some(LinearImage {
                    width: img.width(),
                    height: img.height(),
                    rgb: img
                        .pixels()
                        .map(|p| [0, 1, 2].map(|c| lighting::decode_srgb(p.0[c] as f64 / 255.0)))
                        .collect(),
                })
            }
            None => None,
        };
        objects.push(TruthObject {
            reference: RefObject {
                surface: o.surface.clone(),
                to_world: object_to_world(&o.transform),
                height,
                height_scale: m.height_scale,
                z0: m.z0,
                address: m.address,
                id: i as u32,
                sides: o.relief_sides,
            },
            material: m.clone(),
            normal,
            normal_ref,
            albedo,
            rotation: scene::rotation(&o.transform),
            scale: o.transform.scale.unwrap_or(1.0),
        });
    }
    Ok((objects, key.finish()))
}

impl TruthObject {
    fn albedo_at(&self, uv: DVec2) -> DVec3 {
        match &self.albedo {
            Some(img) => DVec3::new(
                sample_bilinear(&Channel(img, 0), uv, self.material.address),
                sample_bilinear(&Channel(img, 1), uv, self.material.address),
                sample_bilinear(&Channel(img, 2), uv, self.material.address),
            ),
            None => DVec3::from(self.material.albedo.map(lighting::decode_srgb)),
        }
    }

    /// Whether a hit with base incidence `incidence_deg` shows a
    /// double-sided material's back face (shaded with the flipped normal
    /// and handedness, as `glsl/common/varyings.glsl` does).
    fn back_face(&self, incidence_deg: f64) -> bool {
        self.material.double_sided == Some(true) && incidence_deg > 90.0
    }

    /// The normal-map shading normal at `uv`, world space (the f64 twin of
    /// `glsl/normal/main.frag`), on the back face (`back`) with the base
    /// normal and the handedness flipped.
    fn mapped_normal(&self, uv: DVec2, back: bool) -> DVec3 {
        let base = self.reference.surface.eval(uv);
        let side = if back { -1.0 } else { 1.0 };
        let n = side * (self.rotation * base.n).normalize();
        let Some(map) = &self.normal else {
            return n;
        };
        let pu = self.rotation * base.pu * self.scale;
        let pv = self.rotation * base.pv * self.scale;
        let t0 = pu - n * n.dot(pu);
        if t0.length() <= 1e-12 {
            return n;
        }
        let t = t0.normalize();
        let b = side * base.w * n.cross(t);
        let mode = self.material.address;
        let x = sample_bilinear(&map.channel(0), uv, mode);
        let y = sample_bilinear(&map.channel(1), uv, mode);
        let z = (1.0 - x * x - y * y).max(0.0).sqrt();
        match self.normal_ref {
            Some(jac) => {
                let slope = DVec2::new(x, y) / z.max(1e-6);
                let slope =
                    slope * jac / DVec2::new(pu.length().max(1e-20), pv.length().max(1e-20));
                (slope.x * t + slope.y * b + n).normalize()
            }
            None => (x * t + y * b + z * n).normalize(),
        }
    }

    fn texels_per_uv(&self) -> DVec2 {
        match &self.reference.height {
            Some(h) => DVec2::new(h.width() as f64, h.height() as f64),
            None => DVec2::ONE,
        }
    }

    /// The exact relief point P'(uv), world space.
    pub fn relief_point(&self, uv: DVec2) -> DVec3 {
        let base = self.reference.surface.eval(uv);
        let h = match &self.reference.height {
            Some(map) => sample_bilinear(map.as_ref(), uv, self.reference.address),
            None => 0.0,
        };
        let offset = self.reference.height_scale / self.scale * (h - self.reference.z0);
        let p = base.p + base.n * offset;
        (self.reference.to_world * DVec4::new(p.x, p.y, p.z, 1.0)).truncate()
    }
}

/// Object facts for the geometric metrics.
pub struct TruthGeometry<'a>(pub &'a [TruthObject]);

impl ObjectGeometry for TruthGeometry<'_> {
    fn texels_per_uv(&self, object: u32) -> DVec2 {
        self.0
            .get(object as usize)
            .map_or(DVec2::ONE, |o| o.texels_per_uv())
    }
    fn relief_point(&self, object: u32, uv: DVec2) -> DVec3 {
        self.0
            .get(object as usize)
            .map_or(DVec3::ZERO, |o| o.relief_point(uv))
    }
    fn chart(&self, object: u32, uv: DVec2) -> Option<u32> {
        match self.0.get(object as usize)?.reference.surface.mesh_base() {
            Some(b) => b.chart_at(uv),
            None => Some(0),
        }
    }
}

fn world_lights(lights: &[LightDesc]) -> Vec<Light> {
    lights
        .iter()
        .map(|l| match l {
            LightDesc::Directional {
                direction,
                color,
                intensity,
            } => Light::directional(
                scene::unit(DVec3::from(*direction)).unwrap_or(DVec3::ZERO),
                DVec3::from(*color),
                *intensity,
            ),
            LightDesc::Point {
                position,
                color,
                intensity,
            } => Light::point(DVec3::from(*position), DVec3::from(*color), *intensity),
        })
        .collect()
}

/// Computes (or loads from the cache) the ground truth of `scene`.
pub fn ground_truth(
    scene: &LoadedScene,
    options: &TruthOptions,
) -> Result<GroundTruth, ReferenceError> {
    let start = std::time::Instant::now();
    let (objects, key) = truth_objects(scene)?;
    let mut k = ContentHash::new();
    k.write(&key.0.to_le_bytes());
    k.write(&[options.shadows as u8, options.exact_normals as u8]);
    let key = format!("{:016x}", k.finish().0);
    let camera = scene::camera(&scene.desc);
    let (width, height) = (camera.width, camera.height);
    if let Some(dir) = &options.cache_dir
        && let Some(mut gt) = read_cache(&dir.join(format!("{key}.truth")), width, height)
    {
        gt.key = key;
        gt.seconds = start.elapsed().as_secs_f64();
        return Ok(gt);
    }
    let ref_scene = RefScene {
        camera: camera.clone(),
        objects: objects.iter().map(|o| o.reference.clone()).collect(),
    };
    let prepared = ref_scene.prepare();
    let hits: Vec<Option<Hit>> = prepared.trace_image(options.progress.as_deref());
    let relief_behind = hits
        .iter()
        .flatten()
        .filter(|h| {
            let o = &objects[h.object as usize];
            o.back_face(h.incidence_deg) && o.reference.height_scale != 0.0
        })
        .count();
    if relief_behind > 0 {
        log::warn!(
            "{relief_behind} pixels show a double-sided material's back face with relief (height_scale > 0): the truth carves no relief into a back face, so their accuracy is unsupported"
        );
    }
    let lights = world_lights(&scene.desc.lights);
    let bg = scene.desc.image.background;
    let bg8 = [0, 1, 2].map(|c| lighting::quantize_unorm8(lighting::encode_srgb(bg[c])));
    let shaded: Vec<(Option<TruthPixel>, [u8; 4], bool)> = hits
        .par_iter()
        .enumerate()
        .map(|(i, hit)| {
            let Some(h) = hit else {
                return (None, [bg8[0], bg8[1], bg8[2], 255], true);
            };
            let o = &objects[h.object as usize];
            let back = o.back_face(h.incidence_deg);
            // A wall is flat: its own outward normal under either option.
            let normal = if options.exact_normals || h.class == HitClass::Wall {
                if back {
                    -h.geometric_normal
                } else {
                    h.geometric_normal
                }
            } else {
                o.mapped_normal(h.uv, back)
            };
            let mut mask = 0u8;
            let mut lit = Vec::new();
            for (li, l) in lights.iter().enumerate() {
                let blocked = options.shadows && {
                    let (dir, dist) = if l.position_or_direction[3] == 0.0 {
                        let d = DVec3::new(
                            l.position_or_direction[0] as f64,
                            l.position_or_direction[1] as f64,
                            l.position_or_direction[2] as f64,
                        );
                        (d.normalize(), f64::INFINITY)
                    } else {
                        let p = DVec3::new(
                            l.position_or_direction[0] as f64,
                            l.position_or_direction[1] as f64,
                            l.position_or_direction[2] as f64,
                        ) - h.position;
                        (p.normalize(), p.length())
                    };
                    prepared.occluded(h.position, dir, dist)
                };
                if blocked {
                    mask |= 1 << li;
                } else {
                    lit.push(*l);
                }
            }
            let set = LightSet::new(&lit).unwrap_or_default();
            let m = &o.material;
            let c = match Material::new(o.albedo_at(h.uv), m.specular, m.shininess, m.ambient) {
                Ok(mat) => lighting::shade(
                    &mat,
                    &set,
                    h.position,
                    normal,
                    -camera.pixel_ray(i as u32 % width, i as u32 / width).dir,
                ),
                Err(_) => DVec3::ZERO,
            };
            let rgb = [c.x, c.y, c.z].map(|v| lighting::quantize_unorm8(lighting::encode_srgb(v)));
            let finite = c.is_finite()
                && normal.is_finite()
                && h.uv.is_finite()
                && h.distance.is_finite()
                && h.position.is_finite()
                && h.incidence_deg.is_finite();
            (
                Some(TruthPixel {
                    sample: TruthSample {
                        object: h.object,
                        uv: h.uv,
                        distance: h.distance,
                        position: h.position,
                        incidence_deg: h.incidence_deg,
                        class: h.class,
                    },
                    normal,
                    shadow_mask: mask,
                }),
                [rgb[0], rgb[1], rgb[2], 255],
                finite,
            )
        })
        .collect();
    check_finite(&shaded, width)?;
    let mut color = image::RgbaImage::new(width, height);
    for (i, (_, px, _)) in shaded.iter().enumerate() {
        color.put_pixel(i as u32 % width, i as u32 / width, image::Rgba(*px));
    }
    let gt = GroundTruth {
        width,
        height,
        color,
        pixels: shaded.into_iter().map(|(p, _, _)| p).collect(),
        cache_hit: false,
        key: key.clone(),
        seconds: start.elapsed().as_secs_f64(),
    };
    if let Some(dir) = &options.cache_dir {
        // A cache that cannot be written is only slower next time.
        let _ = write_cache(&dir.join(format!("{key}.truth")), &gt);
    }
    Ok(gt)
}

/// Fails when a traced pixel's colour (before the sRGB encode, which
/// would turn a NaN into black) or its landed uv, distance, position,
/// incidence or normal is not finite, naming the count and the first pixel.
fn check_finite(
    shaded: &[(Option<TruthPixel>, [u8; 4], bool)],
    width: u32,
) -> Result<(), ReferenceError> {
    let mut count = 0usize;
    let mut first = None;
    for (i, (_, _, finite)) in shaded.iter().enumerate() {
        if !finite {
            count += 1;
            first.get_or_insert(i);
        }
    }
    match first {
        None => Ok(()),
        Some(i) => {
            let w = width.max(1) as usize;
            Err(ReferenceError::Internal(format!(
                "the ground truth traced {count} of {} pixels to a value that is not finite (NaN or inf: colour, uv, distance, position or normal); the first at pixel ({}, {})",
                shaded.len(),
                i % w,
                i / w
            )))
        }
    }
}

/// A cache file: this magic, the SHA-256 of the payload, then the payload
/// (width, height, the pixels, the colour image). Format 3 added the
/// checksum; a file of format 2 is a miss.
const MAGIC: &[u8; 8] = b"ASPGT003";

/// The magic and the payload's digest.
const HEADER_BYTES: usize = 8 + 32;

fn write_cache(path: &Path, gt: &GroundTruth) -> Result<(), crate::io::OutputError> {
    let mut b = Vec::with_capacity(HEADER_BYTES + 8 + gt.pixels.len() * 100);
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&[0; 32]);
    b.extend_from_slice(&gt.width.to_le_bytes());
    b.extend_from_slice(&gt.height.to_le_bytes());
    for p in &gt.pixels {
        match p {
            None => b.push(0),
            Some(p) => {
                b.push(1);
                b.extend_from_slice(&p.sample.object.to_le_bytes());
                for v in [
                    p.sample.uv.x,
                    p.sample.uv.y,
                    p.sample.distance,
                    p.sample.position.x,
                    p.sample.position.y,
                    p.sample.position.z,
                    p.sample.incidence_deg,
                    p.normal.x,
                    p.normal.y,
                    p.normal.z,
                ] {
                    b.extend_from_slice(&v.to_le_bytes());
                }
                b.push(p.shadow_mask);
                b.push(class_byte(p.sample.class));
            }
        }
    }
    b.extend_from_slice(gt.color.as_raw());
    let digest = crate::io::sha256(&b[HEADER_BYTES..]);
    b[8..HEADER_BYTES].copy_from_slice(&digest);
    write_atomic(path, &b)
}

fn class_byte(c: HitClass) -> u8 {
    match c {
        HitClass::Relief => 0,
        HitClass::Wall => 1,
        HitClass::EdgeEntry => 2,
    }
}

/// The truth cached at `path` for a `width` x `height` frame; `None` (a
/// miss) for a missing file, another format or size, or a payload whose
/// checksum does not match (said in the log: the truth is traced again).
fn read_cache(path: &Path, width: u32, height: u32) -> Option<GroundTruth> {
    let b = crate::io::read_binary_input(path).ok()?;
    if b.len() < HEADER_BYTES || &b[..8] != MAGIC {
        return None;
    }
    if crate::io::sha256(&b[HEADER_BYTES..])[..] != b[8..HEADER_BYTES] {
        log::warn!(
            "{}: the cached truth's checksum does not match (corrupt); tracing it again",
            path.display()
        );
        return None;
    }
    let mut r = Reader {
        b: &b,
        at: HEADER_BYTES,
    };
    if r.u32()? != width || r.u32()? != height {
        return None;
    }
    let n = width as usize * height as usize;
    let mut pixels = Vec::with_capacity(n);
    for _ in 0..n {
        pixels.push(match r.take(1)?[0] {
            0 => None,
            _ => {
                let object = r.u32()?;
                let mut f = [0.0; 10];
                for v in &mut f {
                    *v = r.f64()?;
                }
                let shadow_mask = r.take(1)?[0];
                let class = match r.take(1)?[0] {
                    0 => HitClass::Relief,
                    1 => HitClass::Wall,
                    2 => HitClass::EdgeEntry,
                    _ => return None,
                };
                Some(TruthPixel {
                    sample: TruthSample {
                        object,
                        uv: DVec2::new(f[0], f[1]),
                        distance: f[2],
                        position: DVec3::new(f[3], f[4], f[5]),
                        incidence_deg: f[6],
                        class,
                    },
                    normal: DVec3::new(f[7], f[8], f[9]),
                    shadow_mask,
                })
            }
        });
    }
    let color = image::RgbaImage::from_raw(width, height, r.take(n * 4)?.to_vec())?;
    Some(GroundTruth {
        width,
        height,
        color,
        pixels,
        cache_hit: true,
        key: String::new(),
        seconds: 0.0,
    })
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.b.get(self.at..self.at + n)?;
        self.at += n;
        Some(s)
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn f64(&mut self) -> Option<f64> {
        Some(f64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
}

/// Writes the truth's per-pixel buffers as PNGs into `dir`:
/// `hit.png` (white where a ray hits), `object.png` (object id + 1, 16-bit
/// grey), `uv.png` (fract of the landed uv in R and G, 16-bit), `distance.png`
/// (ray distance scaled to the frame's range, 16-bit grey), `normal.png`
/// (shading normal as 0.5 n + 0.5), `shadow.png` (the shadow bits, grey).
pub fn write_gbuffer(gt: &GroundTruth, dir: &Path) -> Result<(), crate::io::OutputError> {
    use image::{ImageBuffer, Luma, Rgb};
    let (w, h) = (gt.width, gt.height);
    let at = |x: u32, y: u32| gt.pixels[(y * w + x) as usize];
    let png = |name: &str,
               bytes: Result<Vec<u8>, image::ImageError>|
     -> Result<(), crate::io::OutputError> {
        let path = dir.join(name);
        let bytes = bytes.map_err(|e| crate::io::OutputError::Encode {
            path: path.clone(),
            message: e.to_string(),
        })?;
        write_atomic(&path, &bytes)
    };
    fn encode<
        P: image::Pixel + image::PixelWithColorType,
        C: std::ops::Deref<Target = [P::Subpixel]>,
    >(
        img: &ImageBuffer<P, C>,
    ) -> Result<Vec<u8>, image::ImageError>
    where
        [P::Subpixel]: image::EncodableLayout,
    {
        let mut out = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)?;
        Ok(out)
    }
    let (lo, hi) = gt
        .pixels
        .iter()
        .flatten()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
            (lo.min(p.sample.distance), hi.max(p.sample.distance))
        });
    let span = (hi - lo).max(1e-12);
    let hit = ImageBuffer::<Luma<u8>, Vec<u8>>::from_fn(w, h, |x, y| {
        Luma([if at(x, y).is_some() { 255 } else { 0 }])
    });
    let object = ImageBuffer::<Luma<u16>, Vec<u16>>::from_fn(w, h, |x, y| {
        Luma([at(x, y).map_or(0, |p| (p.sample.object + 1).min(65535) as u16)])
    });
    let uv = ImageBuffer::<Rgb<u16>, Vec<u16>>::from_fn(w, h, |x, y| {
        let q = |v: f64| (v.rem_euclid(1.0) * 65535.0).round() as u16;
        at(x, y).map_or(Rgb([0, 0, 0]), |p| {
            Rgb([q(p.sample.uv.x), q(p.sample.uv.y), 0])
        })
    });
    let distance = ImageBuffer::<Luma<u16>, Vec<u16>>::from_fn(w, h, |x, y| {
        Luma([at(x, y).map_or(0, |p| {
            (((p.sample.distance - lo) / span) * 65535.0).round() as u16
        })])
    });
    let normal = ImageBuffer::<Rgb<u8>, Vec<u8>>::from_fn(w, h, |x, y| {
        let q = |v: f64| ((v * 0.5 + 0.5).clamp(0.0, 1.0) * 255.0).round() as u8;
        at(x, y).map_or(Rgb([0, 0, 0]), |p| {
            Rgb([q(p.normal.x), q(p.normal.y), q(p.normal.z)])
        })
    });
    let shadow = ImageBuffer::<Luma<u8>, Vec<u8>>::from_fn(w, h, |x, y| {
        Luma([at(x, y).map_or(0, |p| p.shadow_mask)])
    });
    png("hit.png", encode(&hit))?;
    png("object.png", encode(&object))?;
    png("uv.png", encode(&uv))?;
    png("distance.png", encode(&distance))?;
    png("normal.png", encode(&normal))?;
    png("shadow.png", encode(&shadow))
}
