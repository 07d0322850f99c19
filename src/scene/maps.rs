//! What a scene says about its maps before any technique reads them: the
//! height map a material describes, and the Jacobian a derived normal map
//! is baked for. The renderer and the ground truth both start from these,
//! so they cannot disagree on the relief they draw and trace.

use crate::scene::desc::{
    HEIGHT_RANGE_ALLOWED, HeightRange, LoadedScene, MapRole, MaterialDesc, ObjectDesc, SceneError,
};
use crate::surface::{BitDepth, HeightMap, MapError, PngShape};
use serde::Serialize;

/// A map error of material `name`'s map `role` as a scene error naming
/// the key it came from ([`MaterialDesc::map_source`]).
fn map_error<'a>(
    scene: &'a LoadedScene,
    name: &str,
    m: &MaterialDesc,
    role: MapRole,
) -> impl Fn(MapError) -> SceneError + use<'a> {
    let (key, origin) = m.map_source(name, role);
    move |e: MapError| scene.error(&key, format!("{origin}{e}"))
}

/// The size, depth and channels of the height map a material describes,
/// from its generator (16-bit grey) or its PNG header, with the errors
/// [`material_height`] would give for a bad file. A `height_range` makes
/// the map the renderer reads 16-bit, whatever the file's depth.
pub fn material_height_shape(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<PngShape>, SceneError> {
    let shape = stored_height_shape(scene, name, m)?;
    Ok(shape.map(|s| PngShape {
        bits: if m.height_range.is_some() {
            BitDepth::Sixteen
        } else {
            s.bits
        },
        ..s
    }))
}

/// [`material_height_shape`] of the map as stored.
fn stored_height_shape(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<PngShape>, SceneError> {
    if let Some(h) = scene.memory.heights.get(name) {
        return Ok(Some(PngShape {
            width: h.width(),
            height: h.height(),
            channels: 1,
            bits: h.bits(),
        }));
    }
    if let Some(g) = &m.height {
        let size = g.size();
        return Ok(Some(PngShape {
            width: size.width,
            height: size.height,
            channels: 1,
            bits: BitDepth::Sixteen,
        }));
    }
    if let Some(p) = &m.height_map {
        return crate::surface::probe_png(&scene.resolve(p))
            .map(Some)
            .map_err(map_error(scene, name, m, MapRole::Height));
    }
    Ok(None)
}

/// The height map a material describes as stored (generated, loaded or
/// given as pixels), before its `height_range` applies.
fn stored_height(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<HeightMap>, SceneError> {
    if let Some(h) = scene.memory.heights.get(name) {
        return Ok(Some(HeightMap::clone(h)));
    }
    if let Some(g) = &m.height {
        let key = format!("materials.{name}.height");
        return g
            .generate()
            .map(Some)
            .map_err(|e| scene.error(&key, e.to_string()));
    }
    if let Some(p) = &m.height_map {
        return HeightMap::load(scene.resolve(p))
            .map(Some)
            .map_err(map_error(scene, name, m, MapRole::Height));
    }
    Ok(None)
}

/// Where a [`HeightRule`]'s ends come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RangeSource {
    /// No `height_range`: 0 and the depth's largest value.
    Depth,
    /// `height_range = "map"`: the map's own smallest and largest value.
    Map,
    /// `height_range = [lo, hi]`.
    Given,
}

/// How a stored texel value `t` becomes a height in [0, 1]:
/// `h = clamp((t - lo) / (hi - lo), 0, 1)`, with what the map holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct HeightRule {
    /// The stored value at h = 0.
    pub lo: u16,
    /// The stored value at h = 1.
    pub hi: u16,
    /// The stored map's depth, 8 or 16 bits.
    pub bits: u32,
    /// Where `lo` and `hi` come from.
    pub from: RangeSource,
    /// The map's own smallest and largest stored value.
    pub stored: [u16; 2],
    /// Texels outside `lo..=hi` (clamped to h = 0 or 1).
    pub clamped: u64,
}

impl HeightRule {
    /// The rule of material `name`'s `range` on `map` (as stored); an
    /// error (naming `height_range`) where the range does not fit the map.
    fn of(
        scene: &LoadedScene,
        name: &str,
        range: Option<HeightRange>,
        map: &HeightMap,
    ) -> Result<HeightRule, SceneError> {
        let (min, max) = map.value_range();
        let depth_max = map.bits().max_value();
        let bits = if map.bits() == BitDepth::Eight { 8 } else { 16 };
        let key = format!("materials.{name}.height_range");
        let (lo, hi, from) = match range {
            None => (0, depth_max, RangeSource::Depth),
            Some(HeightRange::Map) if min == max => {
                return Err(scene.error(
                    &key,
                    format!(
                        "\"map\": every texel of the map holds {min}, so its range is empty; {HEIGHT_RANGE_ALLOWED}"
                    ),
                ));
            }
            Some(HeightRange::Map) => (min, max, RangeSource::Map),
            Some(HeightRange::Texels([lo, hi])) if hi > depth_max => {
                return Err(scene.error(
                    &key,
                    format!(
                        "[{lo}, {hi}]: the map is {bits}-bit, its values stop at {depth_max}; {HEIGHT_RANGE_ALLOWED}"
                    ),
                ));
            }
            Some(HeightRange::Texels([lo, hi])) => (lo, hi, RangeSource::Given),
        };
        let clamped = map.texels().iter().filter(|&&t| t < lo || t > hi).count() as u64;
        Ok(HeightRule {
            lo,
            hi,
            bits,
            from,
            stored: [min, max],
            clamped,
        })
    }

    /// The height of stored value `t`.
    pub fn height(&self, t: u16) -> f64 {
        let (lo, hi) = (f64::from(self.lo), f64::from(self.hi));
        ((f64::from(t) - lo) / (hi - lo)).clamp(0.0, 1.0)
    }

    /// How far the map's heights reach, `h(max) - h(min)` in [0, 1].
    pub fn span(&self) -> f64 {
        self.height(self.stored[1]) - self.height(self.stored[0])
    }
}

impl std::fmt::Display for HeightRule {
    /// E.g. "h = (t − 94) / (195 − 94), 16-bit, from the map's range
    /// (stored 94..195)".
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        if self.lo == 0 {
            write!(f, "h = t / {}", self.hi)?;
        } else {
            write!(
                f,
                "h = (t \u{2212} {lo}) / ({hi} \u{2212} {lo})",
                lo = self.lo,
                hi = self.hi
            )?;
        }
        write!(f, ", {}-bit", self.bits)?;
        match self.from {
            RangeSource::Depth => write!(f, ", the depth's full range")?,
            RangeSource::Map => write!(f, ", from the map's range")?,
            RangeSource::Given => write!(f, ", from height_range")?,
        }
        write!(f, " (stored {}..{}", self.stored[0], self.stored[1])?;
        if self.clamped > 0 {
            write!(f, "; {} texels outside clamp to 0 or 1", self.clamped)?;
        }
        write!(f, ")")
    }
}

/// The height map a material describes (None: flat, h = 0 everywhere),
/// generated or loaded, with its `height_range` applied (a 16-bit map of
/// `h` itself: the GPU path, the truth, the derived maps and every cache
/// key all read these texels); an error names the scene file and the
/// material's key.
pub fn material_height(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<HeightMap>, SceneError> {
    let Some(map) = stored_height(scene, name, m)? else {
        return Ok(None);
    };
    if m.height_range.is_none() {
        return Ok(Some(map));
    }
    let rule = HeightRule::of(scene, name, m.height_range, &map)?;
    Ok(Some(map.remapped(rule.lo, rule.hi)))
}

/// The rule that turns material `name`'s stored texels into heights
/// ([`HeightRule`]; reads the map's pixels); `None` without a height map.
pub fn material_height_rule(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<HeightRule>, SceneError> {
    let Some(map) = stored_height(scene, name, m)? else {
        return Ok(None);
    };
    HeightRule::of(scene, name, m.height_range, &map).map(Some)
}

/// The largest albedo map side.
pub const MAX_ALBEDO_SIDE: u32 = crate::limits::MAX_IMAGE_SIDE;

fn albedo_error(scene: &LoadedScene, name: &str, m: &MaterialDesc, what: String) -> SceneError {
    let (key, origin) = m.map_source(name, MapRole::Albedo);
    scene.error(
        &key,
        format!("{origin}{what}; expected a PNG or JPEG (8-bit RGB, RGBA or grey)"),
    )
}

fn check_albedo_size(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
    w: u32,
    h: u32,
    at: &str,
) -> Result<[u32; 2], SceneError> {
    if w == 0 || h == 0 || w > MAX_ALBEDO_SIDE || h > MAX_ALBEDO_SIDE {
        return Err(albedo_error(
            scene,
            name,
            m,
            format!("{at}{w}x{h}; each side must be 1..={MAX_ALBEDO_SIDE}"),
        ));
    }
    Ok([w, h])
}

/// The size of material `name`'s albedo map (given as pixels, or from its
/// PNG header), refused in one line naming the key when it is not a
/// readable image of 1..=16384 texels a side; `None` without one.
pub fn material_albedo_size(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<[u32; 2]>, SceneError> {
    if let Some(img) = scene.memory.albedos.get(name) {
        return check_albedo_size(scene, name, m, img.width(), img.height(), "").map(Some);
    }
    let Some(path) = m.albedo_file() else {
        return Ok(None);
    };
    let full = scene.resolve(path);
    let at = format!("{}: ", full.display());
    let bad = |what: String| albedo_error(scene, name, m, format!("{at}{what}"));
    let bytes = crate::io::read_binary_input(&full).map_err(|e| bad(e.fault.to_string()))?;
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| bad(e.to_string()))?;
    let (w, h) = reader
        .into_dimensions()
        .map_err(|e| bad(format!("not a readable image ({e})")))?;
    check_albedo_size(scene, name, m, w, h, &at).map(Some)
}

/// Material `name`'s albedo map as sRGB-encoded RGBA8 texels (given as
/// pixels, or decoded from its PNG), rows in v order: row `j` at
/// `v = (j + 0.5) / height`, the image's top row last; `None` without one.
pub fn material_albedo(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<std::sync::Arc<image::RgbaImage>>, SceneError> {
    if material_albedo_size(scene, name, m)?.is_none() {
        return Ok(None);
    }
    // Image order (top row first) to v order (row j at v = (j + 0.5) / h),
    // as height maps load (crate::surface::height_map's module doc).
    if let Some(img) = scene.memory.albedos.get(name) {
        return Ok(Some(std::sync::Arc::new(image::imageops::flip_vertical(
            img.as_ref(),
        ))));
    }
    let Some(path) = m.albedo_file() else {
        return Ok(None);
    };
    let full = scene.resolve(path);
    let img = crate::io::read_binary_input(&full)
        .map_err(|e| e.fault.to_string())
        .and_then(|bytes| image::load_from_memory(&bytes).map_err(|e| e.to_string()))
        .map_err(|e| {
            albedo_error(
                scene,
                name,
                m,
                format!("{}: not a readable image ({e})", full.display()),
            )
        })?;
    Ok(Some(std::sync::Arc::new(image::imageops::flip_vertical(
        &img.to_rgba8(),
    ))))
}

/// Material `name`'s tangent-space normal map (given as pixels, or loaded
/// from its PNG, with the material's `normal_strength`); `None` without one.
pub fn material_normal_map(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<crate::surface::NormalMap>, SceneError> {
    let (key, origin) = m.map_source(name, MapRole::Normal);
    let bad = |e: MapError| scene.error(&key, format!("{origin}{e}"));
    if let Some(img) = scene.memory.normals.get(name) {
        return crate::surface::NormalMap::from_image(img, m.normal_strength)
            .map(Some)
            .map_err(bad);
    }
    match m.normal_file() {
        Some(p) => crate::surface::NormalMap::load(scene.resolve(p), m.normal_strength)
            .map(Some)
            .map_err(bad),
        None => Ok(None),
    }
}

/// `(|P_u|, |P_v|)` of an object at its uv centre, world units per uv
/// (object scale included): the Jacobian a derived normal map is baked for.
/// The normal shader rescales the baked slopes by the pixel's own Jacobian,
/// which is exact at texel centres but not between them (bilinear weights
/// act on normals, not slopes) and loses precision where the baked normals
/// are steep, so each distinct reference Jacobian gets its own map.
pub fn reference_jacobian(o: &ObjectDesc) -> [f64; 2] {
    let s = o.transform.scale.unwrap_or(1.0);
    // An imported mesh has no uv centre to stand for it: its mean Jacobian.
    if let Some(b) = o.surface.mesh_base() {
        let [u, v] = b.mean_jacobian();
        return [u * s, v * s];
    }
    let (lo, hi) = o.surface.uv_bounds();
    let mid = glam::DVec2::new(0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]));
    let p = o.surface.eval(mid);
    [p.pu.length() * s, p.pv.length() * s]
}
