//! The scene format (`assets/scenes/*.toml`): parsing, `--set` overrides and
//! validation, with one-line errors that name the file, the key, the line
//! (where the TOML has one) and what is allowed.
//!
//! A scene is `[image]`, `[camera]`, `[[lights]]`, `[materials.NAME]` and
//! `[[objects]]`; see `assets/scenes/bricks-plane.toml` for every key. File
//! paths inside a scene are relative to the scene file.
//!
//! `--set KEY=VALUE` (VALUE is a TOML value; a bare word is a string):
//! - a bare key applies to every material (`height_scale=0`);
//! - a key whose first part names a technique sets that technique's tunable
//!   in every material (`pom.max_layers=64` → `materials.*.params.pom.max_layers`);
//! - any other dotted key is a path from the top (`camera.elevation_deg=15`,
//!   `objects.0.density=[4,4]`, `materials.bricks.z0=0.5`).

use crate::scene::numbers::unit;
pub use crate::scene::numbers::{LENGTH_RANGE, MAX_MAGNITUDE, MIN_LENGTH, show};
use crate::scene::surface::BaseSurface;
use crate::surface::{AddressMode, GeneratorDesc};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Largest image side a scene may ask for before the device is consulted.
pub const MAX_IMAGE_SIDE: u32 = crate::limits::MAX_IMAGE_SIDE;
/// Most objects a scene may hold.
pub const MAX_OBJECTS: usize = 1024;
/// Most lights (the shaders' fixed array).
pub const MAX_LIGHTS: usize = 4;
/// Largest scene text, checked before the file is read.
pub const MAX_SCENE_BYTES: u64 = 4 << 20;
/// A bad scene, flag or file: one line, exit code 2 at the CLI.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{}: {key}: {message}", file.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct SceneError {
    /// The scene file (or the name of a scene built in code).
    pub file: PathBuf,
    /// The key path, e.g. `materials.bricks.height_scale` or `--set K=V`.
    pub key: String,
    /// The key's 1-based line in the file, where the text has one.
    pub line: Option<usize>,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl crate::error::UserFault for SceneError {
    fn is_user_error(&self) -> bool {
        true
    }
}

/// How the shaders read maps (`image.sampling`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sampling {
    /// Four `texelFetch`es at mip 0 with float weights: the ground truth's formula.
    #[default]
    Measurement,
    /// Hardware filtering with mips and anisotropy, for the gallery and users.
    Hardware,
}

fn default_size() -> [u32; 2] {
    [256, 256]
}
fn default_background() -> [f64; 3] {
    [0.02, 0.02, 0.025]
}

/// `[image]`: the frame's size, sampling and background.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageSettings {
    /// [width, height] in pixels.
    #[serde(default = "default_size")]
    pub size: [u32; 2],
    /// Measurement (the truth's formula, default) or hardware sampling.
    #[serde(default)]
    pub sampling: Sampling,
    /// Linear RGB behind the objects.
    #[serde(default = "default_background")]
    pub background: [f64; 3],
}

impl Default for ImageSettings {
    fn default() -> Self {
        ImageSettings {
            size: default_size(),
            sampling: Sampling::default(),
            background: default_background(),
        }
    }
}

fn default_fov() -> f64 {
    45.0
}
fn default_up() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}
fn one() -> f64 {
    1.0
}
fn white() -> [f64; 3] {
    [1.0, 1.0, 1.0]
}

/// `[camera]`: a perspective camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum CameraDesc {
    /// `kind = "orbit"`: on a sphere about `target`.
    Orbit {
        /// Degrees above the y = 0 plane, -90..=90.
        elevation_deg: f64,
        /// Degrees about +y; 0 puts the eye on +z, looking towards -z.
        #[serde(default)]
        azimuth_deg: f64,
        /// World units from `target`, > 0.
        distance: f64,
        /// The point looked at (default the origin).
        #[serde(default)]
        target: [f64; 3],
        /// Vertical field of view in degrees, 1..170 (default 45).
        #[serde(default = "default_fov")]
        fov_deg: f64,
    },
    /// `kind = "look-at"`: from `eye` towards `target`.
    LookAt {
        /// The eye, world units.
        eye: [f64; 3],
        /// The point looked at (not `eye`).
        target: [f64; 3],
        /// The up direction (default +y; need not be normalised).
        #[serde(default = "default_up")]
        up: [f64; 3],
        /// Vertical field of view in degrees, 1..170 (default 45).
        #[serde(default = "default_fov")]
        fov_deg: f64,
    },
}

/// `[[lights]]`: one light (at most four).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum LightDesc {
    /// `direction` points from the surface towards the light.
    Directional {
        /// Towards the light (world; need not be normalised, not zero).
        direction: [f64; 3],
        /// Linear RGB, each >= 0 (default white).
        #[serde(default = "white")]
        color: [f64; 3],
        /// Scale of `color`, >= 0 (default 1).
        #[serde(default = "one")]
        intensity: f64,
    },
    /// Inverse-square falloff.
    Point {
        /// World position.
        position: [f64; 3],
        /// Linear RGB, each >= 0 (default white).
        #[serde(default = "white")]
        color: [f64; 3],
        /// Scale of `color` at unit distance, >= 0 (default 1).
        #[serde(default = "one")]
        intensity: f64,
    },
}

/// An object's placement: scale, then rotation, then translation.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransformDesc {
    /// World units.
    #[serde(default)]
    pub translation: [f64; 3],
    /// Euler angles in degrees, applied x, then y, then z.
    #[serde(default)]
    pub rotation_deg: [f64; 3],
    /// Uniform scale (so normals need no inverse-transpose); default 1.
    #[serde(default)]
    pub scale: Option<f64>,
}

/// `[[objects]]`: a base surface drawn with a material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectDesc {
    /// Its name in reports (default `object{index}`).
    #[serde(default)]
    pub name: Option<String>,
    /// The analytic base surface the relief rides on.
    pub surface: BaseSurface,
    /// Key into `[materials]`.
    pub material: String,
    /// Where the object sits in the world.
    #[serde(default)]
    pub transform: TransformDesc,
    /// Mesh quads [along u, along v]; default per surface kind.
    #[serde(default)]
    pub density: Option<[u32; 2]>,
    /// A plane's relief: a closed block with side walls (the default) or
    /// an open sheet; curved bases have no edge and ignore it.
    #[serde(default, skip_serializing_if = "ReliefSides::is_walls")]
    pub relief_sides: ReliefSides,
}

/// `relief_sides`: what stands on a plane's uv boundary.
///
/// With `walls` the relief is a closed height-field block: four side walls
/// run from the lowest level (the slab's bottom, `s (min h - z0)`) up to the
/// surface `P'` along the plane's uv bounds, so a ray that reaches a side
/// below the surface there hits the wall (shaded with the wall's outward
/// normal and the albedo at the boundary). With `open` the relief is a
/// sheet: such a ray passes under it and may meet it from beneath (the
/// truth marks those rays as edge entries).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReliefSides {
    /// A closed block: side walls up to the surface.
    #[default]
    Walls,
    /// An open sheet: no walls.
    Open,
}

impl ReliefSides {
    /// The default (left out of the serialised scene, so the truth keys of
    /// scenes that never name it keep their form).
    pub fn is_walls(&self) -> bool {
        *self == ReliefSides::Walls
    }

    /// Its word in the scene file and `--explain`.
    pub fn word(self) -> &'static str {
        match self {
            ReliefSides::Walls => "walls",
            ReliefSides::Open => "open",
        }
    }
}

fn default_technique() -> String {
    "pixel-lit".into()
}
fn default_albedo() -> [f64; 3] {
    [0.8, 0.8, 0.8]
}
fn default_z0() -> f64 {
    1.0
}
fn default_specular() -> f64 {
    0.25
}
fn default_shininess() -> f64 {
    32.0
}
fn default_ambient() -> f64 {
    0.05
}

/// `[materials.NAME]`: a technique, its maps and its BRDF.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialDesc {
    /// A registered technique name (default `pixel-lit`).
    #[serde(default = "default_technique")]
    pub technique: String,
    /// sRGB-encoded base colour, used where there is no `albedo_map`.
    #[serde(default = "default_albedo")]
    pub albedo: [f64; 3],
    /// sRGB PNG or JPEG (8-bit RGB/RGBA/grey), decoded to linear for
    /// shading; `false`: none, not even a glTF surface's base colour.
    #[serde(default)]
    pub albedo_map: Option<MapFile>,
    /// A procedural height map.
    #[serde(default)]
    pub height: Option<GeneratorDesc>,
    /// An 8- or 16-bit greyscale PNG height map (instead of `height`).
    #[serde(default)]
    pub height_map: Option<PathBuf>,
    /// Which stored values become h = 0 and h = 1 (default: 0 and the
    /// depth's largest value, 255 or 65535).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_range: Option<HeightRange>,
    /// World units between h = 0 and h = 1.
    #[serde(default)]
    pub height_scale: f64,
    /// Reference level in [0, 1]: 1 carves below the base polygon.
    #[serde(default = "default_z0")]
    pub z0: f64,
    /// A tangent-space normal map PNG or JPEG; derived from the height map
    /// when absent; `false`: none, not even a glTF surface's normal texture.
    #[serde(default)]
    pub normal_map: Option<MapFile>,
    /// Scale of a loaded normal map's x and y before renormalising, 0..=100.
    #[serde(default = "one")]
    pub normal_strength: f64,
    /// How uv outside [0, 1] reads the maps: repeat, mirror-repeat, clamp.
    #[serde(default)]
    pub address: AddressMode,
    /// Specular weight k_s of the normalised Blinn-Phong BRDF.
    #[serde(default = "default_specular")]
    pub specular: f64,
    /// Blinn-Phong exponent.
    #[serde(default = "default_shininess")]
    pub shininess: f64,
    /// Ambient term (fraction of albedo).
    #[serde(default = "default_ambient")]
    pub ambient: f64,
    /// Both faces drawn, the back one shaded with the flipped normal and
    /// handedness (default: a glTF surface's material's `doubleSided`,
    /// else false).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub double_sided: Option<bool>,
    /// Technique tunables: `[materials.NAME.params.TECHNIQUE] key = value`.
    #[serde(default)]
    pub params: BTreeMap<String, BTreeMap<String, toml::Value>>,
    /// `[materials.NAME.auto]`: how `technique = "auto"` chooses (read only
    /// with that technique; see `render::auto`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub auto: Option<AutoDesc>,
    /// The maps a glTF surface's material handed over, and where each came
    /// from (errors about them name it instead of a key the scene lacks).
    #[serde(skip)]
    pub from_gltf: GltfMaps,
}

/// A material's `albedo_map` or `normal_map` as written: a file, or
/// `false`, no map at all (a glTF surface's texture is not handed over;
/// after loading, `false` reads as no key).
#[derive(Clone, Debug, PartialEq)]
pub enum MapFile {
    /// A file, relative to the scene (or, handed over from a glTF, to the
    /// scene through the glTF's folder).
    File(PathBuf),
    /// `false`.
    Off,
}

impl MapFile {
    /// The file, if it names one.
    pub fn file(&self) -> Option<&Path> {
        match self {
            MapFile::File(p) => Some(p),
            MapFile::Off => None,
        }
    }
}

impl Serialize for MapFile {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            MapFile::File(p) => p.serialize(s),
            MapFile::Off => s.serialize_bool(false),
        }
    }
}

impl<'de> Deserialize<'de> for MapFile {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<MapFile, D::Error> {
        struct Visit;
        impl serde::de::Visitor<'_> for Visit {
            type Value = MapFile;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a file name, or false for no map")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<MapFile, E> {
                Ok(MapFile::File(PathBuf::from(v)))
            }
            fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<MapFile, E> {
                if v {
                    Err(E::custom("true: expected a file name, or false for no map"))
                } else {
                    Ok(MapFile::Off)
                }
            }
        }
        d.deserialize_any(Visit)
    }
}

/// Which of a material's maps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapRole {
    /// `albedo_map` (a glTF's base colour).
    Albedo,
    /// `normal_map`.
    Normal,
    /// `height_map`.
    Height,
}

impl MapRole {
    /// The material key.
    pub fn key(self) -> &'static str {
        match self {
            MapRole::Albedo => "albedo_map",
            MapRole::Normal => "normal_map",
            MapRole::Height => "height_map",
        }
    }
}

/// Where a handed-over map came from: the object whose glTF surface named
/// it (its key, `objects[2].surface`) and the glTF's words for it ("the
/// glTF's baseColorTexture, image 3").
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GltfMaps {
    /// The base colour handed over as `albedo_map`: (key, origin).
    pub albedo: Option<(String, String)>,
    /// The normal texture handed over as `normal_map`.
    pub normal: Option<(String, String)>,
    /// The extras' height handed over as `height_map`.
    pub height: Option<(String, String)>,
}

impl MaterialDesc {
    /// The albedo map's file, if it names one.
    pub fn albedo_file(&self) -> Option<&Path> {
        self.albedo_map.as_ref().and_then(MapFile::file)
    }

    /// The normal map's file, if it names one.
    pub fn normal_file(&self) -> Option<&Path> {
        self.normal_map.as_ref().and_then(MapFile::file)
    }

    /// The key an error about material `name`'s map `role` names, and the
    /// words that open its message: `materials.NAME.KEY` and nothing, or,
    /// for a map a glTF surface handed over, the surface's key and where in
    /// the glTF the map came from.
    pub fn map_source(&self, name: &str, role: MapRole) -> (String, String) {
        let gltf = match role {
            MapRole::Albedo => &self.from_gltf.albedo,
            MapRole::Normal => &self.from_gltf.normal,
            MapRole::Height => &self.from_gltf.height,
        };
        match gltf {
            Some((key, origin)) => (key.clone(), format!("{origin}: ")),
            None => (format!("materials.{name}.{}", role.key()), String::new()),
        }
    }
}

/// `height_range`: the stored texel values that become h = 0 and h = 1,
/// every value between mapped linearly (`scene::maps::HeightRule`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum HeightRange {
    /// `"map"`: the map's own smallest and largest value.
    Map,
    /// `[lo, hi]`: these stored values (0 <= lo < hi <= 255 or 65535);
    /// values outside clamp to h = 0 or 1.
    Texels([u16; 2]),
}

/// What `height_range` allows, quoted by every error about it.
pub const HEIGHT_RANGE_ALLOWED: &str = "allowed \"map\" (the map's own min..max) or [lo, hi], stored texel values with 0 <= lo < hi <= 65535 (255 for an 8-bit map)";

impl Serialize for HeightRange {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            HeightRange::Map => s.serialize_str("map"),
            HeightRange::Texels(r) => r.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for HeightRange {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::{self, SeqAccess, Visitor};
        struct RangeVisitor;

        impl<'de> Visitor<'de> for RangeVisitor {
            type Value = HeightRange;

            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "`height_range`: {HEIGHT_RANGE_ALLOWED}")
            }

            fn visit_str<E: de::Error>(self, v: &str) -> Result<HeightRange, E> {
                match v {
                    "map" => Ok(HeightRange::Map),
                    _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
                }
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<HeightRange, A::Error> {
                let mut ends = [0u16; 2];
                for (n, end) in ends.iter_mut().enumerate() {
                    let v = seq
                        .next_element::<i64>()?
                        .ok_or_else(|| de::Error::invalid_length(n, &self))?;
                    *end = u16::try_from(v)
                        .map_err(|_| de::Error::invalid_value(de::Unexpected::Signed(v), &self))?;
                }
                if seq.next_element::<de::IgnoredAny>()?.is_some() {
                    return Err(de::Error::invalid_length(3, &self));
                }
                if ends[0] >= ends[1] {
                    return Err(de::Error::custom(format!(
                        "[{}, {}]: lo must be below hi; {HEIGHT_RANGE_ALLOWED}",
                        ends[0], ends[1]
                    )));
                }
                Ok(HeightRange::Texels(ends))
            }
        }

        d.deserialize_any(RangeVisitor)
    }
}

/// The technique word that asks the renderer to choose per object
/// (`render::auto`): not a registered technique.
pub const AUTO: &str = "auto";

/// `[materials.NAME.auto]`: the budget and candidates of `technique = "auto"`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AutoDesc {
    /// The p99 screen-error budget against the exact truth, pixels (default 1).
    #[serde(default)]
    pub max_error_px: Option<f64>,
    /// Registered technique names auto may choose among (default: every
    /// technique the profile measured that the material's maps feed).
    #[serde(default)]
    pub candidates: Option<Vec<String>>,
    /// A profile file (`asperity profile`), relative to the scene file
    /// (default: the one built in, measured on lavapipe).
    #[serde(default)]
    pub profile: Option<PathBuf>,
    /// Whether auto may measure the candidates on the view against the exact
    /// truth where the profile's prediction is uncertain (default: yes,
    /// where the command supplies a measurer: `render`, `accuracy`;
    /// `render::auto::choose_measured`).
    #[serde(default)]
    pub measure: Option<bool>,
}

/// A scene file: image, camera, lights, materials and objects.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDesc {
    /// `[image]`.
    #[serde(default)]
    pub image: ImageSettings,
    /// `[camera]`.
    pub camera: CameraDesc,
    /// `[[lights]]`, at most four.
    #[serde(default)]
    pub lights: Vec<LightDesc>,
    /// `[materials.NAME]`, by name.
    pub materials: BTreeMap<String, MaterialDesc>,
    /// `[[objects]]`, in draw order.
    pub objects: Vec<ObjectDesc>,
}

/// What `--set` and validation need to know about techniques.
pub trait TechniqueCatalog {
    /// Every registered technique name.
    fn names(&self) -> Vec<&'static str>;
    /// Checks one tunable; `Err` says what is allowed.
    fn check_param(&self, technique: &str, key: &str, value: &toml::Value) -> Result<(), String>;
}

/// A parsed, overridden and validated scene, with where it came from.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// The validated description.
    pub desc: SceneDesc,
    /// The scene file (or a scene built in code's name), for errors.
    pub file: PathBuf,
    /// Folder that relative paths in the scene resolve against.
    pub base_dir: PathBuf,
    /// The scene text as read, for the line numbers of later errors (empty
    /// for a scene built in code).
    source: String,
    /// Maps handed in as pixels (a scene built in code), by material.
    pub(crate) memory: MemoryMaps,
}

/// Height and albedo maps given as pixels rather than files, by material
/// name ([`crate::scene::build::Material::height_pixels`]).
#[derive(Clone, Debug, Default)]
pub struct MemoryMaps {
    /// Height maps, in v order (see `HeightMap::from_texels`).
    pub heights: BTreeMap<String, std::sync::Arc<crate::surface::HeightMap>>,
    /// sRGB-encoded RGBA8, decoded to linear for shading as a PNG would be.
    pub albedos: BTreeMap<String, std::sync::Arc<image::RgbaImage>>,
    /// Tangent-space normal maps as RGBA8 (image order), decoded as an
    /// 8-bit RGBA PNG would be.
    pub normals: BTreeMap<String, std::sync::Arc<image::RgbaImage>>,
}

impl MemoryMaps {
    /// Gives material `to` the in-memory maps of material `from` (a
    /// material split per object).
    pub fn copy_material(&mut self, from: &str, to: &str) {
        if let Some(h) = self.heights.get(from).cloned() {
            self.heights.insert(to.into(), h);
        }
        if let Some(a) = self.albedos.get(from).cloned() {
            self.albedos.insert(to.into(), a);
        }
        if let Some(n) = self.normals.get(from).cloned() {
            self.normals.insert(to.into(), n);
        }
    }
}

impl Default for MaterialDesc {
    /// The defaults a `[materials.NAME]` table gets: pixel-lit, sRGB 0.8
    /// grey, no maps, flat (height scale 0), z0 1, repeat addressing.
    fn default() -> MaterialDesc {
        MaterialDesc {
            technique: default_technique(),
            albedo: default_albedo(),
            albedo_map: None,
            height: None,
            height_map: None,
            height_range: None,
            height_scale: 0.0,
            z0: default_z0(),
            normal_map: None,
            normal_strength: 1.0,
            address: AddressMode::default(),
            specular: default_specular(),
            shininess: default_shininess(),
            ambient: default_ambient(),
            double_sided: None,
            params: BTreeMap::new(),
            auto: None,
            from_gltf: GltfMaps::default(),
        }
    }
}

impl LoadedScene {
    /// A scene built in code: `desc` validated as a file's would be (the
    /// same keys and messages, without line numbers), named `name` in
    /// errors, relative paths resolved against `base_dir`, with maps given
    /// as pixels in `memory`.
    pub fn from_desc(
        desc: SceneDesc,
        name: &str,
        base_dir: &Path,
        memory: MemoryMaps,
        catalog: &dyn TechniqueCatalog,
    ) -> Result<LoadedScene, SceneError> {
        let file = PathBuf::from(name);
        let err = |key: String, message: String| SceneError {
            file: file.clone(),
            key,
            line: None,
            message,
        };
        desc.validate(catalog).map_err(|(k, m)| err(k, m))?;
        for (what, names) in [
            ("height", memory.heights.keys().collect::<Vec<_>>()),
            ("albedo", memory.albedos.keys().collect()),
            ("normal", memory.normals.keys().collect()),
        ] {
            for m in names {
                let Some(d) = desc.materials.get(m) else {
                    return Err(err(
                        format!("materials.{m}"),
                        format!("a {what} map is given for a material the scene does not define"),
                    ));
                };
                let clash = match what {
                    "height" => d.height.is_some() || d.height_map.is_some(),
                    "normal" => d.normal_file().is_some(),
                    _ => d.albedo_file().is_some(),
                };
                if clash {
                    return Err(err(
                        format!("materials.{m}.{what}"),
                        format!(
                            "give the {what} map once: as pixels or as a file/generator, not both"
                        ),
                    ));
                }
            }
        }
        let mut scene = LoadedScene {
            desc,
            file,
            base_dir: base_dir.to_path_buf(),
            source: String::new(),
            memory,
        };
        scene.import_meshes(catalog)?;
        Ok(scene)
    }

    /// Imports every glTF surface's mesh and hands its material the glTF's
    /// textures the scene's material does not name itself (a base colour as
    /// `albedo_map`, a normal texture as `normal_map`, the extras' height as
    /// `height_map`, each resolved against the glTF's folder and recorded
    /// in `from_gltf`; `albedo_map = false` or `normal_map = false` keeps
    /// one out) and its `doubleSided`, then checks the scene again with the
    /// meshes' sizes.
    fn import_meshes(&mut self, catalog: &dyn TechniqueCatalog) -> Result<(), SceneError> {
        let mut any = false;
        for i in 0..self.desc.objects.len() {
            let BaseSurface::Gltf(g) = &self.desc.objects[i].surface else {
                continue;
            };
            any = true;
            if g.base.is_some() {
                // A mesh given in code (`Object::mesh`): nothing to import.
                continue;
            }
            let key = format!("objects[{i}].surface");
            let base = crate::scene::gltf::MeshBase::import_at(
                &self.resolve(&g.path),
                &g.mesh,
                g.node.as_deref(),
            )
            .map_err(|e| self.error(&key, e.to_string()))?;
            let dir = g.path.parent().unwrap_or(Path::new("")).to_path_buf();
            let name = self.desc.objects[i].material.clone();
            let memory = &self.memory;
            let mut embedded = Vec::new();
            if let Some(m) = self.desc.materials.get_mut(&name) {
                let t = &base.textures;
                // A texture the material's slot would take: its file under
                // the glTF's folder and where it came from; an embedded one
                // is listed for the one warning.
                let mut hand = |free: bool, tex: &Option<crate::scene::gltf::GltfTexture>| {
                    let tex = tex.as_ref().filter(|_| free)?;
                    match &tex.file {
                        Some(f) => Some((dir.join(f), (key.clone(), tex.origin()))),
                        None => {
                            embedded.push(tex.origin());
                            None
                        }
                    }
                };
                let free = m.albedo_map.is_none() && !memory.albedos.contains_key(&name);
                if let Some((p, origin)) = hand(free, &t.base_color) {
                    m.albedo_map = Some(MapFile::File(p));
                    m.from_gltf.albedo = Some(origin);
                }
                let free = m.normal_map.is_none() && !memory.normals.contains_key(&name);
                if let Some((p, origin)) = hand(free, &t.normal) {
                    m.normal_map = Some(MapFile::File(p));
                    m.from_gltf.normal = Some(origin);
                }
                let free = m.height.is_none()
                    && m.height_map.is_none()
                    && !memory.heights.contains_key(&name);
                if let Some((p, origin)) = hand(free, &t.height) {
                    m.height_map = Some(p);
                    m.from_gltf.height = Some(origin);
                }
                if m.double_sided.is_none() && t.double_sided {
                    m.double_sided = Some(true);
                }
            }
            if !embedded.is_empty() {
                let n = embedded.len();
                log::warn!(
                    "{}: {n} texture{} embedded in the file ({}); asperity reads textures from files beside the glTF, so {} skipped",
                    base.file.display(),
                    if n == 1 { " is" } else { "s are" },
                    embedded.join("; "),
                    if n == 1 { "it is" } else { "they are" }
                );
            }
            if let BaseSurface::Gltf(g) = &mut self.desc.objects[i].surface {
                g.base = Some(std::sync::Arc::new(base));
            }
        }
        // `false` has kept the glTF's texture out; from here it reads as
        // no key.
        for m in self.desc.materials.values_mut() {
            if m.albedo_map == Some(MapFile::Off) {
                m.albedo_map = None;
            }
            if m.normal_map == Some(MapFile::Off) {
                m.normal_map = None;
            }
        }
        if any {
            self.desc
                .validate(catalog)
                .map_err(|(key, message)| self.error(&key, message))?;
        }
        Ok(())
    }

    /// Maps given as pixels.
    pub fn memory_maps(&self) -> &MemoryMaps {
        &self.memory
    }

    /// Every file this scene reads: the scene file, each map a material
    /// names, each glTF and the buffers and images it refers to, resolved.
    /// A command's outputs must be none of them.
    pub fn input_files(&self) -> Vec<PathBuf> {
        let mut files = vec![self.file.clone()];
        for m in self.desc.materials.values() {
            for p in [m.height_map.as_deref(), m.normal_file(), m.albedo_file()]
                .into_iter()
                .flatten()
            {
                files.push(self.resolve(p));
            }
        }
        for o in &self.desc.objects {
            if let BaseSurface::Gltf(g) = &o.surface {
                files.push(self.resolve(&g.path));
                files.extend(g.base.iter().flat_map(|b| b.files.iter().cloned()));
            }
        }
        files
    }

    /// `p` as the scene means it: absolute as given, else under `base_dir`.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }

    /// A bad input found after parsing (a map file, a device limit), named by
    /// the scene file, `key` and the key's line where the text has one.
    pub fn error(&self, key: &str, message: impl Into<String>) -> SceneError {
        SceneError {
            file: self.file.clone(),
            key: key.to_string(),
            line: line_of_key(&self.source, key),
            message: message.into(),
        }
    }
}

/// 1-based line of byte offset `pos` in `text`.
fn line_at(text: &str, pos: usize) -> usize {
    text[..pos.min(text.len())].matches('\n').count() + 1
}

/// Converts a serde path (`objects[0].surface.radius`) to segments.
fn segments(path: &str) -> Vec<String> {
    path.replace('[', ".")
        .replace(']', "")
        .split('.')
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect()
}

/// Line of the key at `path` in the original text, if the text has it.
fn line_of_key(text: &str, path: &str) -> Option<usize> {
    use toml_edit::{Item, TableLike, Value};
    let doc: toml_edit::ImDocument<&str> = toml_edit::ImDocument::parse(text).ok()?;
    let segs = segments(path);
    let mut table: &dyn TableLike = doc.as_table();
    let mut line = None;
    let mut i = 0;
    let at = |span: Option<std::ops::Range<usize>>| span.map(|s| line_at(text, s.start));
    while i < segs.len() {
        let Some((key, item)) = table.get_key_value(&segs[i]) else {
            break;
        };
        line = at(key.span()).or(line);
        i += 1;
        let index = segs.get(i).and_then(|s| s.parse::<usize>().ok());
        let next: Option<&dyn TableLike> = match item {
            Item::Table(t) => Some(t),
            Item::Value(Value::InlineTable(t)) => Some(t),
            Item::ArrayOfTables(a) => {
                let Some(index) = index else { break };
                i += 1;
                let t = a.get(index)?;
                line = at(t.span()).or(line);
                Some(t)
            }
            Item::Value(Value::Array(a)) => {
                let Some(index) = index else { break };
                let v = a.get(index)?;
                i += 1;
                line = at(v.span()).or(line);
                match v {
                    Value::InlineTable(t) => Some(t),
                    _ => None,
                }
            }
            _ => None,
        };
        match next {
            Some(t) => table = t,
            None => break,
        }
    }
    line
}

/// Joins a multi-line message (toml's syntax errors) into one line.
fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// Counts `[[objects]]` headers without parsing, and the line of the first
/// one past [`MAX_OBJECTS`].
fn count_object_tables(text: &str) -> (usize, Option<usize>) {
    let mut count = 0;
    let mut extra = None;
    for (i, line) in text.lines().enumerate() {
        let header = line
            .trim_start()
            .strip_prefix("[[")
            .and_then(|rest| rest.split_once("]]"))
            .map(|(name, _)| name.trim());
        if header == Some("objects") {
            count += 1;
            if count == MAX_OBJECTS + 1 {
                extra = Some(i + 1);
            }
        }
    }
    (count, extra)
}

/// Segments back to a serde-style path: `objects[0].surface.radius`.
fn join_path(segs: &[String]) -> String {
    let mut out = String::new();
    for s in segs {
        if s.parse::<usize>().is_ok() {
            out.push_str(&format!("[{s}]"));
        } else {
            if !out.is_empty() {
                out.push('.');
            }
            out.push_str(s);
        }
    }
    out
}

/// How serde describes an unexpected value (`string "x"`, `integer `5``).
fn describe(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("string {s:?}"),
        toml::Value::Integer(i) => format!("integer `{i}`"),
        toml::Value::Float(_) => "floating point".into(),
        toml::Value::Boolean(b) => format!("boolean `{b}`"),
        toml::Value::Array(_) => "sequence".into(),
        toml::Value::Table(_) => "map".into(),
        toml::Value::Datetime(_) => "datetime".into(),
    }
}

/// The key an error is about. serde loses the field inside tagged enums
/// (`camera`, `lights[i]`, surfaces, generators): the field is taken from
/// the message (unknown/missing field) or found by the value it describes.
fn refine_key(table: &toml::Table, path: &str, message: &str) -> String {
    let mut segs = segments(path);
    let quoted = |prefix: &str| {
        message
            .strip_prefix(prefix)
            .and_then(|rest| rest.split('`').next())
            .map(str::to_string)
    };
    if let Some(field) = quoted("unknown field `").or_else(|| quoted("missing field `")) {
        if segs.last() != Some(&field) {
            segs.push(field);
        }
        return join_path(&segs);
    }
    // Resolve the path to the value it names.
    let mut cur: Option<&toml::Value> = None;
    for (i, s) in segs.iter().enumerate() {
        cur = match (i, cur) {
            (0, _) => table.get(s),
            (_, Some(toml::Value::Table(t))) => t.get(s),
            (_, Some(toml::Value::Array(a))) => s.parse::<usize>().ok().and_then(|n| a.get(n)),
            _ => None,
        };
    }
    let here = match cur {
        Some(toml::Value::Table(t)) => t,
        None if segs.is_empty() => table,
        _ => return join_path(&segs),
    };
    let unexpected = message
        .strip_prefix("invalid type: ")
        .or_else(|| message.strip_prefix("invalid value: "));
    let length = message
        .strip_prefix("invalid length ")
        .and_then(|rest| rest.split(',').next())
        .and_then(|n| n.parse::<usize>().ok());
    let matches = |v: &toml::Value| match (unexpected, length, v) {
        (Some(u), _, v) => u.starts_with(&describe(v)),
        (None, Some(n), toml::Value::Array(a)) => a.len() == n,
        _ => false,
    };
    for (k, v) in here {
        if k == "kind" {
            continue;
        }
        if matches(v) {
            segs.push(k.clone());
            return join_path(&segs);
        }
        if let toml::Value::Array(a) = v
            && let Some(i) = a.iter().position(|e| matches(e) && unexpected.is_some())
        {
            segs.push(k.clone());
            segs.push(i.to_string());
            return join_path(&segs);
        }
    }
    join_path(&segs)
}

/// Parses a `--set` value: a TOML value, or else a bare string.
fn parse_value(raw: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()))
}

const SECTIONS: [&str; 5] = ["image", "camera", "lights", "materials", "objects"];

impl SceneDesc {
    /// Reads, overrides and validates a scene file: a regular file (not a
    /// FIFO, device or folder) whose size is checked before it is read.
    pub fn load(
        file: &Path,
        overrides: &[String],
        catalog: &dyn TechniqueCatalog,
    ) -> Result<LoadedScene, SceneError> {
        use crate::io::InputFault;
        let err = |message: String| SceneError {
            file: file.to_path_buf(),
            key: "(file)".to_string(),
            line: None,
            message,
        };
        let text = crate::io::read_input(file, MAX_SCENE_BYTES).map_err(|e| match e.fault {
            InputFault::TooLarge { len, .. } => err(format!(
                "{len} bytes: scene files are limited to {MAX_SCENE_BYTES} bytes (4 MiB)"
            )),
            fault => err(format!(
                "cannot read scene ({fault}); expected a TOML scene file"
            )),
        })?;
        let text = String::from_utf8(text)
            .map_err(|_| err("scene is not UTF-8 text; expected a TOML scene file".into()))?;
        let base_dir = file
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .to_path_buf();
        Self::load_str(text, file, &base_dir, overrides, catalog)
    }

    /// Like [`SceneDesc::load`] for text already in memory: `file` names it
    /// in errors, relative paths resolve against `base_dir`.
    pub fn load_str(
        text: String,
        file: &Path,
        base_dir: &Path,
        overrides: &[String],
        catalog: &dyn TechniqueCatalog,
    ) -> Result<LoadedScene, SceneError> {
        let desc = Self::parse_str(&text, file, overrides, catalog)?;
        let mut scene = LoadedScene {
            desc,
            file: file.to_path_buf(),
            base_dir: base_dir.to_path_buf(),
            source: text,
            memory: MemoryMaps::default(),
        };
        scene.import_meshes(catalog)?;
        Ok(scene)
    }

    /// Parses, overrides and validates scene text (`file` names it in errors).
    ///
    /// Errors in the text carry the key's line; errors in a value an override
    /// set name the `--set` instead. Absurd sizes (text over 4 MiB, more
    /// `[[objects]]` than [`MAX_OBJECTS`]) are refused before parsing.
    pub fn parse_str(
        text: &str,
        file: &Path,
        overrides: &[String],
        catalog: &dyn TechniqueCatalog,
    ) -> Result<SceneDesc, SceneError> {
        let err = |key: &str, line: Option<usize>, message: String| SceneError {
            file: file.to_path_buf(),
            key: key.to_string(),
            line,
            message,
        };
        if text.len() as u64 > MAX_SCENE_BYTES {
            return Err(err(
                "(file)",
                None,
                format!(
                    "{} bytes: scene files are limited to {MAX_SCENE_BYTES} bytes (4 MiB)",
                    text.len()
                ),
            ));
        }
        let (count, first_extra) = count_object_tables(text);
        if count > MAX_OBJECTS {
            return Err(err(
                "objects",
                first_extra,
                format!("{count} [[objects]] tables: at most {MAX_OBJECTS} objects"),
            ));
        }
        let mut table: toml::Table = toml::from_str(text).map_err(|e: toml::de::Error| {
            let line = e.span().map(|s| line_at(text, s.start));
            err("(syntax)", line, one_line(e.message()))
        })?;
        // As written, so type and key errors carry the file's line.
        let de = toml::Deserializer::new(text);
        // A deserializer's error at `path` as one line naming the key.
        let at_key = |path: String, message: &str, span: Option<usize>| {
            let message = one_line(message);
            let key = refine_key(&table, &path, &message);
            let line = line_of_key(text, &key).or(span.map(|s| line_at(text, s)));
            let key = if key.is_empty() {
                "(top level)".into()
            } else {
                key
            };
            err(&key, line, message)
        };
        let parsed: SceneDesc = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            at_key(path, inner.message(), inner.span().map(|s| s.start))
        })?;
        // The text deserializer drops the extra elements of a fixed-length
        // array (`size = [64, 64, 64]`); the value deserializer, which
        // --set goes through, refuses them. Both see the file.
        serde_path_to_error::deserialize::<_, SceneDesc>(toml::Value::Table(table.clone()))
            .map_err(|e| {
                let path = e.path().to_string();
                at_key(path, e.into_inner().message(), None)
            })?;
        let names = catalog.names();
        let mut touched: Vec<(&str, Vec<Vec<String>>)> = Vec::new();
        for o in overrides {
            let paths = apply_override(&mut table, o, &names)
                .map_err(|m| err(&format!("--set {o}"), None, m))?;
            touched.push((o, paths));
        }
        // The override that set `key` (or a table above or below it), if any.
        let from_override = |key: &str| -> Option<String> {
            let segs = segments(key);
            touched
                .iter()
                .rev()
                .find(|(_, paths)| {
                    paths.iter().any(|p| {
                        let n = p.len().min(segs.len());
                        n > 0 && p[..n] == segs[..n]
                    })
                })
                .map(|(o, _)| format!("--set {o} ({key})"))
        };
        let desc: SceneDesc = if overrides.is_empty() {
            parsed
        } else {
            serde_path_to_error::deserialize(toml::Value::Table(table.clone())).map_err(|e| {
                let path = e.path().to_string();
                let message = one_line(e.into_inner().message());
                let key = refine_key(&table, &path, &message);
                let key = from_override(&key).unwrap_or_else(|| format!("--set ({key})"));
                err(&key, None, message)
            })?
        };
        desc.validate(catalog)
            .map_err(|(key, message)| match from_override(&key) {
                Some(k) => err(&k, None, message),
                None => err(&key, line_of_key(text, &key), message),
            })?;
        Ok(desc)
    }

    /// Range and consistency checks; `Err((key path, what is allowed))`.
    /// One check per section, in the order the errors were always found:
    /// image, camera, lights, the object and material counts, each
    /// material, each object.
    pub fn validate(&self, catalog: &dyn TechniqueCatalog) -> Check {
        check_image(&self.image)?;
        check_camera(&self.camera)?;
        check_lights(&self.lights)?;
        check_counts(self)?;
        let names = catalog.names();
        for (name, m) in &self.materials {
            check_material(name, m, &names, catalog)?;
        }
        for (i, o) in self.objects.iter().enumerate() {
            check_object(i, o, &self.materials)?;
        }
        Ok(())
    }
}

/// What a check returns: `Err((key path, what is allowed))`.
type Check = Result<(), (String, String)>;

fn finite(key: &str, v: &[f64]) -> Check {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err((key.to_string(), "must be finite (no nan or inf)".into()))
    }
}

/// A point, colour or anything else the GPU gets as f32 and squares.
fn bounded(key: &str, v: &[f64]) -> Check {
    finite(key, v)?;
    match v.iter().find(|x| x.abs() > MAX_MAGNITUDE) {
        Some(x) => Err((
            key.to_string(),
            format!(
                "{}: each component must be in -1e18..=1e18 (f32 on the GPU)",
                show(*x)
            ),
        )),
        None => Ok(()),
    }
}

/// A direction: any finite non-zero vector (normalised in f64 with
/// overflow-safe scaling, so its magnitude does not matter).
fn direction(key: &str, v: &[f64; 3]) -> Check {
    if !v.iter().all(|x| x.is_finite()) {
        return Err((key.to_string(), "must be finite (no nan or inf)".into()));
    }
    if unit(glam::DVec3::from(*v)).is_none() {
        return Err((key.to_string(), "must be a non-zero vector".into()));
    }
    Ok(())
}

/// `[image]`: the size within the device-independent limit, a finite,
/// non-negative background.
fn check_image(image: &ImageSettings) -> Check {
    let [w, h] = image.size;
    if w == 0 || h == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err((
            "image.size".into(),
            format!("{w}x{h}: each side must be in 1..={MAX_IMAGE_SIDE}"),
        ));
    }
    bounded("image.background", &image.background)?;
    if image.background.iter().any(|c| *c < 0.0) {
        return Err(("image.background".into(), "components must be >= 0".into()));
    }
    Ok(())
}

/// `[camera]`: either kind's angles, points and distance, and its field of
/// view.
fn check_camera(camera: &CameraDesc) -> Check {
    match camera {
        CameraDesc::Orbit {
            elevation_deg,
            azimuth_deg,
            distance,
            target,
            fov_deg,
        } => {
            finite("camera.elevation_deg", &[*elevation_deg])?;
            finite("camera.azimuth_deg", &[*azimuth_deg])?;
            bounded("camera.target", target)?;
            if !(-90.0..=90.0).contains(elevation_deg) {
                return Err((
                    "camera.elevation_deg".into(),
                    format!("{elevation_deg}: allowed -90..=90"),
                ));
            }
            if !(distance.is_finite() && *distance > 0.0 && *distance <= MAX_MAGNITUDE) {
                return Err((
                    "camera.distance".into(),
                    format!(
                        "{}: must be finite and > 0, at most 1e18 (f32 on the GPU)",
                        show(*distance)
                    ),
                ));
            }
            check_fov(*fov_deg)?;
        }
        CameraDesc::LookAt {
            eye,
            target,
            up,
            fov_deg,
        } => {
            bounded("camera.eye", eye)?;
            bounded("camera.target", target)?;
            direction("camera.up", up)?;
            let d = glam::DVec3::from(*target) - glam::DVec3::from(*eye);
            if unit(d).is_none() {
                return Err(("camera.target".into(), "must differ from camera.eye".into()));
            }
            check_fov(*fov_deg)?;
        }
    }
    Ok(())
}

/// Lights given outside a file (a host frame's, `render::host_world`),
/// checked as `[[lights]]` is; the error is one line naming the entry and
/// the key, for example `lights[1].color: components must be >= 0`.
pub fn check_light_list(lights: &[LightDesc]) -> Result<(), String> {
    check_lights(lights).map_err(|(key, message)| format!("{key}: {message}"))
}

/// `[[lights]]`: at most [`MAX_LIGHTS`], each with a direction or position,
/// a non-negative colour and intensity.
fn check_lights(lights: &[LightDesc]) -> Check {
    if lights.len() > MAX_LIGHTS {
        return Err((
            "lights".into(),
            format!("{} lights: at most {MAX_LIGHTS}", lights.len()),
        ));
    }
    for (i, l) in lights.iter().enumerate() {
        let (v, color, intensity, what) = match l {
            LightDesc::Directional {
                direction,
                color,
                intensity,
            } => (direction, color, intensity, "direction"),
            LightDesc::Point {
                position,
                color,
                intensity,
            } => (position, color, intensity, "position"),
        };
        if what == "direction" {
            direction(&format!("lights[{i}].direction"), v)?;
        } else {
            bounded(&format!("lights[{i}].{what}"), v)?;
        }
        bounded(&format!("lights[{i}].color"), color)?;
        if color.iter().any(|c| *c < 0.0) {
            return Err((
                format!("lights[{i}].color"),
                "components must be >= 0".into(),
            ));
        }
        if !(intensity.is_finite() && *intensity >= 0.0 && *intensity <= MAX_MAGNITUDE) {
            return Err((
                format!("lights[{i}].intensity"),
                format!(
                    "{}: must be finite and in 0..=1e18 (f32 on the GPU)",
                    show(*intensity)
                ),
            ));
        }
    }
    Ok(())
}

/// One to [`MAX_OBJECTS`] objects, and at least one material.
fn check_counts(scene: &SceneDesc) -> Check {
    if scene.objects.is_empty() {
        return Err((
            "objects".into(),
            "the scene has no objects; add at least one [[objects]]".into(),
        ));
    }
    if scene.objects.len() > MAX_OBJECTS {
        return Err((
            "objects".into(),
            format!("{} objects: at most {MAX_OBJECTS}", scene.objects.len()),
        ));
    }
    if scene.materials.is_empty() {
        return Err((
            "materials".into(),
            "no materials; add a [materials.NAME] table".into(),
        ));
    }
    Ok(())
}

/// `[materials.NAME]`: its technique (or `auto` and its choices), its
/// shading ranges and heights, and each technique's tunables as the
/// catalogue checks them; `names` are the catalogue's techniques.
fn check_material(
    name: &str,
    m: &MaterialDesc,
    names: &[&str],
    catalog: &dyn TechniqueCatalog,
) -> Check {
    let k = |key: &str| format!("materials.{name}.{key}");
    if m.technique != AUTO && !names.contains(&m.technique.as_str()) {
        return Err((
            k("technique"),
            format!(
                "unknown technique '{}'; allowed: {AUTO}, {}",
                m.technique,
                names.join(", ")
            ),
        ));
    }
    if let Some(a) = &m.auto {
        check_auto(name, a, names)?;
    }
    check_material_ranges(name, m)?;
    for (tech, params) in &m.params {
        if !names.contains(&tech.as_str()) {
            return Err((
                format!("materials.{name}.params.{tech}"),
                format!("unknown technique; allowed: {}", names.join(", ")),
            ));
        }
        for (key, value) in params {
            catalog
                .check_param(tech, key, value)
                .map_err(|e| (format!("materials.{name}.params.{tech}.{key}"), e))?;
        }
    }
    Ok(())
}

/// `[materials.NAME.auto]`: the error budget and the candidates, each a
/// technique of `names`.
fn check_auto(name: &str, a: &AutoDesc, names: &[&str]) -> Check {
    let k = |key: &str| format!("materials.{name}.{key}");
    if let Some(e) = a.max_error_px
        && !(e.is_finite() && (0.01..=1000.0).contains(&e))
    {
        return Err((
            k("auto.max_error_px"),
            format!("{}: allowed 0.01..=1000 pixels", show(e)),
        ));
    }
    if let Some(list) = &a.candidates {
        if list.is_empty() {
            return Err((
                k("auto.candidates"),
                "empty; name at least one technique, or leave it out for all".into(),
            ));
        }
        for (j, t) in list.iter().enumerate() {
            if !names.contains(&t.as_str()) {
                return Err((
                    format!("materials.{name}.auto.candidates[{j}]"),
                    format!("unknown technique '{t}'; allowed: {}", names.join(", ")),
                ));
            }
        }
    }
    Ok(())
}

/// A material's albedo, height source and scale, and shading terms.
fn check_material_ranges(name: &str, m: &MaterialDesc) -> Check {
    let k = |key: &str| format!("materials.{name}.{key}");
    finite(&k("albedo"), &m.albedo)?;
    if m.albedo.iter().any(|c| !(0.0..=1.0).contains(c)) {
        return Err((
            k("albedo"),
            "components must be in 0..=1 (sRGB-encoded)".into(),
        ));
    }
    if m.height.is_some() && m.height_map.is_some() {
        return Err((
            k("height_map"),
            "give either `height` (a generator) or `height_map` (a PNG), not both".into(),
        ));
    }
    if let Some(g) = &m.height {
        g.validate().map_err(|e| (k("height"), e.to_string()))?;
    }
    if !m.height_scale.is_finite() || m.height_scale < 0.0 {
        return Err((
            k("height_scale"),
            format!("{}: must be finite and >= 0 (world units)", m.height_scale),
        ));
    }
    if m.height_scale != 0.0 && !(MIN_LENGTH..=MAX_MAGNITUDE).contains(&m.height_scale) {
        return Err((
            k("height_scale"),
            format!(
                "{}: must be 0 or in {LENGTH_RANGE}, world units",
                show(m.height_scale)
            ),
        ));
    }
    if !(0.0..=1.0).contains(&m.z0) {
        return Err((k("z0"), format!("{}: allowed 0..=1", m.z0)));
    }
    if !(m.normal_strength.is_finite() && (0.0..=100.0).contains(&m.normal_strength)) {
        return Err((
            k("normal_strength"),
            format!("{}: allowed 0..=100", m.normal_strength),
        ));
    }
    if !(m.specular.is_finite() && (0.0..=1.0).contains(&m.specular)) {
        return Err((k("specular"), format!("{}: allowed 0..=1", m.specular)));
    }
    if !(m.shininess.is_finite() && (1.0..=4096.0).contains(&m.shininess)) {
        return Err((k("shininess"), format!("{}: allowed 1..=4096", m.shininess)));
    }
    if !(m.ambient.is_finite() && (0.0..=1.0).contains(&m.ambient)) {
        return Err((k("ambient"), format!("{}: allowed 0..=1", m.ambient)));
    }
    Ok(())
}

/// `objects[i]`: a defined material, a valid surface, its transform and
/// density.
fn check_object(i: usize, o: &ObjectDesc, materials: &BTreeMap<String, MaterialDesc>) -> Check {
    let k = |key: &str| format!("objects[{i}].{key}");
    if !materials.contains_key(&o.material) {
        let known: Vec<&str> = materials.keys().map(String::as_str).collect();
        return Err((
            k("material"),
            format!(
                "unknown material '{}'; defined: {}",
                o.material,
                known.join(", ")
            ),
        ));
    }
    o.surface
        .validate()
        .map_err(|e| (k("surface"), e.to_string()))?;
    let t = &o.transform;
    bounded(&k("transform.translation"), &t.translation)?;
    finite(&k("transform.rotation_deg"), &t.rotation_deg)?;
    if let Some(s) = t.scale
        && !(s.is_finite() && s > 0.0)
    {
        return Err((k("transform.scale"), format!("{s}: must be finite and > 0")));
    }
    let scale = t.scale.unwrap_or(1.0);
    if !(MIN_LENGTH..=MAX_MAGNITUDE).contains(&scale) {
        return Err((
            k("transform.scale"),
            format!("{}: must be in {LENGTH_RANGE}", show(scale)),
        ));
    }
    check_scaled_lengths(i, o, scale, materials)?;
    if let Some([nu, nv]) = o.density {
        let tris = 2 * nu as u64 * nv as u64;
        if nu == 0 || nv == 0 || tris > crate::scene::mesh::MAX_TRIANGLES {
            return Err((
                k("density"),
                format!(
                    "[{nu}, {nv}] gives {tris} triangles; each side >= 1 and at most {} triangles",
                    crate::scene::mesh::MAX_TRIANGLES
                ),
            ));
        }
    }
    Ok(())
}

/// Scaled, the object and its relief must stay representable: a smaller
/// one has (in f32) zero area, a larger one overflows.
fn check_scaled_lengths(
    i: usize,
    o: &ObjectDesc,
    scale: f64,
    materials: &BTreeMap<String, MaterialDesc>,
) -> Check {
    let k = |key: &str| format!("objects[{i}].{key}");
    let extent = o.surface.smallest_length() * scale;
    let largest = o.surface.bounding_radius() * scale;
    if !(MIN_LENGTH..=MAX_MAGNITUDE).contains(&extent)
        || !(MIN_LENGTH..=MAX_MAGNITUDE).contains(&largest)
    {
        return Err((
            k("transform.scale"),
            format!(
                "scale {} makes the surface's lengths {}..{} world units: they must be in {LENGTH_RANGE}",
                show(scale),
                show(extent),
                show(largest)
            ),
        ));
    }
    let relief = materials
        .get(&o.material)
        .map_or(0.0, |m| m.height_scale * scale);
    if relief > MAX_MAGNITUDE || (relief != 0.0 && relief < MIN_LENGTH) {
        return Err((
            k("transform.scale"),
            format!(
                "scale {} makes material '{}' height_scale {} world units: it must be 0 or in {LENGTH_RANGE}",
                show(scale),
                o.material,
                show(relief)
            ),
        ));
    }
    Ok(())
}

fn check_fov(fov: f64) -> Check {
    if fov.is_finite() && fov > 1.0 && fov < 170.0 {
        Ok(())
    } else {
        Err((
            "camera.fov_deg".into(),
            format!("{fov}: allowed between 1 and 170 degrees"),
        ))
    }
}

/// Applies one `KEY=VALUE` to the raw table.
/// Returns the paths it set.
fn apply_override(
    table: &mut toml::Table,
    raw: &str,
    techniques: &[&str],
) -> Result<Vec<Vec<String>>, String> {
    let (key, value) = raw
        .split_once('=')
        .ok_or_else(|| "expected KEY=VALUE (e.g. camera.elevation_deg=30)".to_string())?;
    let key = key.trim();
    let value = parse_value(value.trim());
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err("empty key segment".into());
    }
    let materials: Vec<String> = table
        .get("materials")
        .and_then(|m| m.as_table())
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    let targets: Vec<Vec<String>> = if parts.len() == 1 {
        if SECTIONS.contains(&parts[0]) {
            return Err(format!("'{}' is a section; set one of its keys", parts[0]));
        }
        materials
            .iter()
            .map(|m| vec!["materials".into(), m.clone(), parts[0].into()])
            .collect()
    } else if parts[0] == AUTO {
        if parts.len() != 2 {
            return Err("auto settings are 'auto.KEY' (max_error_px, candidates, profile)".into());
        }
        materials
            .iter()
            .map(|m| vec!["materials".into(), m.clone(), AUTO.into(), parts[1].into()])
            .collect()
    } else if techniques.contains(&parts[0]) {
        if parts.len() != 2 {
            return Err(format!("technique tunables are '{}.KEY'", parts[0]));
        }
        materials
            .iter()
            .map(|m| {
                vec![
                    "materials".into(),
                    m.clone(),
                    "params".into(),
                    parts[0].into(),
                    parts[1].into(),
                ]
            })
            .collect()
    } else if SECTIONS.contains(&parts[0]) {
        vec![parts.iter().map(|s| s.to_string()).collect()]
    } else {
        return Err(format!(
            "unknown key '{}'; use a material key, TECHNIQUE.KEY (techniques: {}), auto.KEY, or a path under {}",
            parts[0],
            techniques.join(", "),
            SECTIONS.join(", ")
        ));
    };
    for path in &targets {
        set_path(table, path, value.clone())?;
    }
    Ok(targets)
}

fn set_path(table: &mut toml::Table, path: &[String], value: toml::Value) -> Result<(), String> {
    let (last, init) = path.split_last().ok_or("empty key")?;
    let mut cur: &mut toml::Value = table
        .entry(init.first().cloned().unwrap_or_else(|| last.clone()))
        .or_insert_with(|| toml::Value::Table(Default::default()));
    if init.is_empty() {
        *cur = value;
        return Ok(());
    }
    for seg in &init[1..] {
        cur = step(cur, seg)?;
    }
    match cur {
        toml::Value::Table(t) => {
            t.insert(last.clone(), value);
            Ok(())
        }
        toml::Value::Array(a) => {
            let i: usize = last
                .parse()
                .map_err(|_| format!("'{last}' is not an index"))?;
            let len = a.len();
            *a.get_mut(i)
                .ok_or(format!("index {i} out of range (0..{len})"))? = value;
            Ok(())
        }
        _ => Err(format!("cannot set '{last}' inside a value")),
    }
}

fn step<'a>(cur: &'a mut toml::Value, seg: &str) -> Result<&'a mut toml::Value, String> {
    match cur {
        toml::Value::Table(t) => Ok(t
            .entry(seg.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()))),
        toml::Value::Array(a) => {
            let len = a.len();
            let i: usize = seg
                .parse()
                .map_err(|_| format!("'{seg}' is not an index into a list"))?;
            a.get_mut(i)
                .ok_or(format!("index {i} out of range (0..{len})"))
        }
        _ => Err(format!("'{seg}': the key above it is a value, not a table")),
    }
}
