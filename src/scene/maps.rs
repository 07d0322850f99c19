//! What a scene says about its maps before any technique reads them: the
//! height map a material describes, and the Jacobian a derived normal map
//! is baked for. The renderer and the ground truth both start from these,
//! so they cannot disagree on the relief they draw and trace.

use crate::scene::desc::{LoadedScene, MaterialDesc, ObjectDesc, SceneError};
use crate::surface::{BitDepth, HeightMap, MapError, PngShape};

/// A map error of material `name` as a scene error naming `key`.
fn map_error<'a>(
    scene: &'a LoadedScene,
    name: &str,
    key: &str,
) -> impl Fn(MapError) -> SceneError + use<'a> {
    let key = format!("materials.{name}.{key}");
    move |e: MapError| scene.error(&key, e.to_string())
}

/// The size, depth and channels of the height map a material describes,
/// from its generator (16-bit grey) or its PNG header, with the errors
/// [`material_height`] would give for a bad file.
pub fn material_height_shape(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<PngShape>, SceneError> {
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
            .map_err(map_error(scene, name, "height_map"));
    }
    Ok(None)
}

/// The height map a material describes (None: flat, h = 0 everywhere),
/// generated or loaded; an error names the scene file and the material's key.
pub fn material_height(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<HeightMap>, SceneError> {
    if let Some(g) = &m.height {
        return g
            .generate()
            .map(Some)
            .map_err(map_error(scene, name, "height"));
    }
    if let Some(p) = &m.height_map {
        return HeightMap::load(scene.resolve(p))
            .map(Some)
            .map_err(map_error(scene, name, "height_map"));
    }
    Ok(None)
}

/// `(|P_u|, |P_v|)` of an object at its uv centre, world units per uv
/// (object scale included): the Jacobian a derived normal map is baked for.
/// The normal shader rescales the baked slopes by the pixel's own Jacobian,
/// which is exact at texel centres but not between them (bilinear weights
/// act on normals, not slopes) and loses precision where the baked normals
/// are steep, so each distinct reference Jacobian gets its own map.
pub fn reference_jacobian(o: &ObjectDesc) -> [f64; 2] {
    let (lo, hi) = o.surface.uv_bounds();
    let mid = glam::DVec2::new(0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]));
    let p = o.surface.eval(mid);
    let s = o.transform.scale.unwrap_or(1.0);
    [p.pu.length() * s, p.pv.length() * s]
}
