//! Scenes built in code, with the defaults a scene file gets and the same
//! checks (the same keys and messages; no line numbers): a host engine needs
//! no TOML round trip.
//!
//! ```no_run
//! use asperity::scene::build::{Material, Object, SceneBuilder};
//! use asperity::surface::generators::{Bricks, GeneratorDesc};
//!
//! let scene = SceneBuilder::new()
//!     .image_size(256, 256)
//!     .orbit(30.0, 20.0, 2.6)
//!     .material(
//!         "bricks",
//!         Material::new("pom")
//!             .generated(GeneratorDesc::Bricks(Bricks::default()))
//!             .height_scale(0.04)
//!             .param("pom", "depth_offset", true),
//!     )
//!     .object(Object::plane(2.0, 2.0).material("bricks"))
//!     .build(&asperity::technique::Catalog)
//!     .unwrap();
//! # let _ = scene;
//! ```

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::scene::desc::{
    CameraDesc, ImageSettings, LightDesc, LoadedScene, MapFile, MaterialDesc, MemoryMaps,
    ObjectDesc, ReliefSides, Sampling, SceneDesc, SceneError, TechniqueCatalog, TransformDesc,
};
use crate::scene::gltf::{GltfSurface, MeshBase};
use crate::scene::surface::BaseSurface;
use crate::surface::generators::GeneratorDesc;
use crate::surface::{AddressMode, HeightMap};

/// The light a built scene starts with: white, from above and to the side.
pub fn default_light() -> LightDesc {
    LightDesc::Directional {
        direction: [0.5, 0.8, 0.3],
        color: [1.0, 1.0, 1.0],
        intensity: 2.5,
    }
}

/// A scene under construction. Defaults: 256 x 256 pixels, measurement
/// sampling, the background of a scene file, an orbit camera at 45°
/// elevation and distance 3 looking at the origin, [`default_light`].
#[derive(Clone, Debug)]
pub struct SceneBuilder {
    desc: SceneDesc,
    /// The default light is still the only one (the first [`SceneBuilder::light`]
    /// replaces it).
    default_light: bool,
    memory: MemoryMaps,
    name: String,
    base_dir: PathBuf,
}

impl Default for SceneBuilder {
    fn default() -> SceneBuilder {
        SceneBuilder::new()
    }
}

impl SceneBuilder {
    /// An empty scene with the defaults listed on [`SceneBuilder`].
    pub fn new() -> SceneBuilder {
        SceneBuilder {
            desc: SceneDesc {
                image: ImageSettings::default(),
                camera: CameraDesc::Orbit {
                    elevation_deg: 45.0,
                    azimuth_deg: 0.0,
                    distance: 3.0,
                    target: [0.0; 3],
                    fov_deg: 45.0,
                },
                lights: vec![default_light()],
                materials: Default::default(),
                objects: Vec::new(),
            },
            default_light: true,
            memory: MemoryMaps::default(),
            name: "<scene built in code>".into(),
            base_dir: PathBuf::from("."),
        }
    }

    /// The name errors give the scene (a file name for a loaded one).
    pub fn name(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }

    /// The folder relative map paths resolve against (default `.`).
    pub fn base_dir(mut self, dir: impl AsRef<Path>) -> Self {
        self.base_dir = dir.as_ref().to_path_buf();
        self
    }

    /// Image size in pixels (checked at build as a scene file's `image.size` is).
    pub fn image_size(mut self, width: u32, height: u32) -> Self {
        self.desc.image.size = [width, height];
        self
    }

    /// How materials sample their maps: [`Sampling::Measurement`] (default, the ground truth's
    /// filter) or hardware filtering.
    pub fn sampling(mut self, sampling: Sampling) -> Self {
        self.desc.image.sampling = sampling;
        self
    }

    /// Linear RGB behind the objects.
    pub fn background(mut self, rgb: [f64; 3]) -> Self {
        self.desc.image.background = rgb;
        self
    }

    /// Replaces the camera.
    pub fn camera(mut self, camera: CameraDesc) -> Self {
        self.desc.camera = camera;
        self
    }

    /// An orbit camera about the origin (field of view 45°).
    pub fn orbit(self, elevation_deg: f64, azimuth_deg: f64, distance: f64) -> Self {
        self.camera(CameraDesc::Orbit {
            elevation_deg,
            azimuth_deg,
            distance,
            target: [0.0; 3],
            fov_deg: 45.0,
        })
    }

    /// Adds a light; the first call replaces [`default_light`].
    pub fn light(mut self, light: LightDesc) -> Self {
        if self.default_light {
            self.desc.lights.clear();
            self.default_light = false;
        }
        self.desc.lights.push(light);
        self
    }

    /// Defines (or replaces) material `name`.
    pub fn material(mut self, name: impl Into<String>, material: Material) -> Self {
        let name = name.into();
        self.memory.heights.remove(&name);
        self.memory.albedos.remove(&name);
        self.memory.normals.remove(&name);
        if let Some(h) = material.height {
            self.memory.heights.insert(name.clone(), h);
        }
        if let Some(a) = material.albedo {
            self.memory.albedos.insert(name.clone(), a);
        }
        if let Some(n) = material.normal {
            self.memory.normals.insert(name.clone(), n);
        }
        self.desc.materials.insert(name, material.desc);
        self
    }

    /// Appends an object; its material must be defined by the time of [`SceneBuilder::build`].
    pub fn object(mut self, object: Object) -> Self {
        self.desc.objects.push(object.desc);
        self
    }

    /// What has been built so far, as a scene file would describe it.
    pub fn desc(&self) -> &SceneDesc {
        &self.desc
    }

    /// Validates the scene as a scene file is validated (the technique names
    /// and tunables against `catalog`, usually `asperity::technique::Catalog`).
    pub fn build(self, catalog: &dyn TechniqueCatalog) -> Result<LoadedScene, SceneError> {
        LoadedScene::from_desc(self.desc, &self.name, &self.base_dir, self.memory, catalog)
    }
}

/// A material under construction, from [`MaterialDesc::default`].
#[derive(Clone, Debug)]
pub struct Material {
    desc: MaterialDesc,
    height: Option<Arc<HeightMap>>,
    albedo: Option<Arc<image::RgbaImage>>,
    normal: Option<Arc<image::RgbaImage>>,
}

impl Material {
    /// A material drawn with `technique` (a registered name, checked at
    /// [`SceneBuilder::build`] with the error a scene file would get).
    pub fn new(technique: &str) -> Material {
        Material {
            desc: MaterialDesc {
                technique: technique.to_string(),
                ..MaterialDesc::default()
            },
            height: None,
            albedo: None,
            normal: None,
        }
    }

    /// The full description (for keys without a builder method).
    pub fn desc_mut(&mut self) -> &mut MaterialDesc {
        &mut self.desc
    }

    /// sRGB-encoded base colour.
    pub fn albedo(mut self, srgb: [f64; 3]) -> Self {
        self.desc.albedo = srgb;
        self
    }

    /// A procedural height map.
    pub fn generated(mut self, generator: GeneratorDesc) -> Self {
        self.desc.height = Some(generator);
        self.desc.height_map = None;
        self.height = None;
        self
    }

    /// A height map PNG on disk.
    pub fn height_file(mut self, path: impl Into<PathBuf>) -> Self {
        self.desc.height_map = Some(path.into());
        self.desc.height = None;
        self.height = None;
        self
    }

    /// A height map given as pixels ([`HeightMap::from_texels`] or
    /// [`HeightMap::from_fn`]).
    pub fn height_pixels(mut self, map: HeightMap) -> Self {
        self.height = Some(Arc::new(map));
        self.desc.height = None;
        self.desc.height_map = None;
        self
    }

    /// An albedo map given as sRGB-encoded RGBA8 pixels.
    pub fn albedo_pixels(mut self, image: image::RgbaImage) -> Self {
        self.albedo = Some(Arc::new(image));
        self.desc.albedo_map = None;
        self
    }

    /// An albedo map PNG on disk.
    pub fn albedo_file(mut self, path: impl Into<PathBuf>) -> Self {
        self.desc.albedo_map = Some(MapFile::File(path.into()));
        self.albedo = None;
        self
    }

    /// A tangent-space normal map given as RGBA8 pixels in image order
    /// (green up the image is `+v`), decoded as an 8-bit RGBA PNG would be.
    pub fn normal_pixels(mut self, image: image::RgbaImage) -> Self {
        self.normal = Some(Arc::new(image));
        self.desc.normal_map = None;
        self
    }

    /// A normal map PNG on disk.
    pub fn normal_file(mut self, path: impl Into<PathBuf>) -> Self {
        self.desc.normal_map = Some(MapFile::File(path.into()));
        self.normal = None;
        self
    }

    /// World units between h = 0 and h = 1.
    pub fn height_scale(mut self, s: f64) -> Self {
        self.desc.height_scale = s;
        self
    }

    /// The reference level in 0..=1 (1 carves below the base polygon).
    pub fn z0(mut self, z0: f64) -> Self {
        self.desc.z0 = z0;
        self
    }

    /// How the material's maps are addressed outside `0..1` uv (repeat, clamp or mirrored repeat).
    pub fn address(mut self, address: AddressMode) -> Self {
        self.desc.address = address;
        self
    }

    /// The normalised Blinn-Phong BRDF's specular weight, exponent and the
    /// ambient fraction.
    pub fn brdf(mut self, specular: f64, shininess: f64, ambient: f64) -> Self {
        self.desc.specular = specular;
        self.desc.shininess = shininess;
        self.desc.ambient = ambient;
        self
    }

    /// A technique tunable, `[materials.NAME.params.TECHNIQUE] key = value`
    /// (checked at build with the scene file's message).
    pub fn param(mut self, technique: &str, key: &str, value: impl Into<toml::Value>) -> Self {
        self.desc
            .params
            .entry(technique.to_string())
            .or_default()
            .insert(key.to_string(), value.into());
        self
    }
}

/// An object under construction.
#[derive(Clone, Debug)]
pub struct Object {
    desc: ObjectDesc,
}

impl Object {
    /// An object on `surface` (its material named by [`Object::material`]).
    pub fn new(surface: BaseSurface) -> Object {
        Object {
            desc: ObjectDesc {
                name: None,
                surface,
                material: String::new(),
                transform: TransformDesc::default(),
                density: None,
                relief_sides: ReliefSides::Walls,
            },
        }
    }

    /// The rectangle y = 0 of `x` by `z` world units, uv once across it.
    pub fn plane(x: f64, z: f64) -> Object {
        Object::new(BaseSurface::Plane {
            size: [x, z],
            tile: [1.0, 1.0],
            mirror_u: false,
            mirror_v: false,
        })
    }

    /// A sphere of `radius` world units about the origin.
    pub fn sphere(radius: f64) -> Object {
        Object::new(BaseSurface::Sphere { radius })
    }

    /// An object on a mesh given in code ([`MeshBase::from_arrays`]: a
    /// host engine's CPU copy of its own vertex and index buffers), drawn
    /// as an imported glTF mesh is: asperity uploads the mesh, or draws the
    /// host's buffers where the host hands them in
    /// ([`crate::render::host_mesh::HostResources`]).
    pub fn mesh(base: MeshBase) -> Object {
        Object::new(BaseSurface::Gltf(GltfSurface {
            path: base.file.clone(),
            mesh: base.mesh.clone(),
            node: None,
            base: Some(Arc::new(base)),
        }))
    }

    /// The object's name in reports and errors (default `objectN`, N its 0-based index).
    pub fn name(mut self, name: impl Into<String>) -> Self {
        self.desc.name = Some(name.into());
        self
    }

    /// The material the object is drawn with (must name a [`SceneBuilder::material`]).
    pub fn material(mut self, name: impl Into<String>) -> Self {
        self.desc.material = name.into();
        self
    }

    /// Translation in world units, applied after rotation and scale.
    pub fn translate(mut self, t: [f64; 3]) -> Self {
        self.desc.transform.translation = t;
        self
    }

    /// Euler angles in degrees, applied x, then y, then z.
    pub fn rotate_deg(mut self, r: [f64; 3]) -> Self {
        self.desc.transform.rotation_deg = r;
        self
    }

    /// Uniform scale.
    pub fn scale(mut self, s: f64) -> Self {
        self.desc.transform.scale = Some(s);
        self
    }

    /// Mesh quads along u and v.
    pub fn density(mut self, nu: u32, nv: u32) -> Self {
        self.desc.density = Some([nu, nv]);
        self
    }

    /// A plane's `relief_sides` (default walls).
    pub fn relief_sides(mut self, sides: ReliefSides) -> Self {
        self.desc.relief_sides = sides;
        self
    }
}
