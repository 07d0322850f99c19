//! The CPU ground truth: camera rays against the exact relief surface
//! `P'(u, v) = P(u, v) + s (h(u, v) - z0) n(u, v)`, in f64.
//!
//! Every technique is judged against this module, so it answers one
//! question exactly: where does a ray first meet `P'`, with `h` the
//! measurement-mode bilinear reconstruction of the height map
//! ([`crate::surface::sample`]: texel centres at `(i + 0.5) / W`, address mode
//! on integer indices) and `P`, `n` the analytic base surface
//! ([`BaseSurface::eval`]).
//!
//! # Conventions
//! - **Spaces.** Rays come in world space. Each object is traced in its own
//!   object space (`to_world` is a rigid transform times a uniform scale
//!   `k`, read as the length of its first column): the ray is mapped by the
//!   inverse, its direction renormalised, and object-space distances are
//!   multiplied by `k` on the way out. The height scale `s` is in *world*
//!   units, so the object-space relief uses `s / k`.
//! - **Flat objects.** `height: None` means `h = 0` everywhere: the base
//!   surface offset by `-s z0` along `n`.
//! - **Hits.** [`Hit::distance`] is along the unit world ray;
//!   [`Hit::position`] is `origin + distance * dir`. [`Hit::uv`] is
//!   *unwrapped*: on the plane it lies in `[0, tile]` (the address mode maps
//!   it to texels); on closed surfaces it stays in the base parameter range,
//!   u in `[0, 1)` (azimuth, seam on the +z meridian), v in `[0, 1]` on the
//!   sphere and cylinder and `[0, 1)` around the torus tube.
//!   [`Hit::geometric_normal`] is the unit normal of `P'` itself,
//!   `w (P'_u x P'_v)` normalised, with
//!   `P'_u = P_u (1 + s (h - z0) k_TT) + s h_u n` (and likewise for v);
//!   every base surface here has `k_TB = 0` and `P_u ⟂ P_v`, so the Weingarten
//!   map reduces to `n_u = k_TT P_u`, `n_v = k_BB P_v`. Where that cross
//!   product vanishes (the sphere's poles) the base normal stands in.
//!   [`Hit::incidence_deg`] is `acos(-dir · n)` of the *base* normal at the
//!   landed uv (above 90° for a ray that lands on the back of the base).
//! - **Which crossing.** The first point of `P'` along the ray counts,
//!   whichever side it is crossed from: a camera inside a sphere sees the
//!   relief from inside.
//!
//! # Planes: exact ray vs. bilinear patches
//! In object space the plane is `y = 0` with `u`, `v` affine in `x`, `z`, so
//! in texel-centre coordinates `X = u W - 0.5`, `Y = v H - 0.5` the ray is a
//! straight line and between four texel centres the surface is the bilinear
//! patch `y = s (a + b fx + c fy + e fx fy - z0)`. Along the ray `fx`, `fy`
//! and `y` are linear in `t`, so each cell gives a quadratic in `t`, solved
//! in the cell's own parameter (`t - t_enter`, keeping `fx, fy` in `[0, 1]`)
//! with the stable formula (`q = -(B + sign(B) sqrt(D)) / 2`, roots `q / A`,
//! `C / q`; the linear case when `A = 0`). A ray lying inside a patch
//! (`A = B = C = 0`) touches it where it enters the cell.
//!
//! Cells are visited front to back by a quadtree descent over a min/max
//! pyramid whose level-0 entries are the **cells between texel centres**
//! (min and max of each cell's four corner texels, which bound the patch:
//! bilinear weights are a convex combination). A node is skipped when the
//! ray's height interval over the node's footprint misses the node's
//! `[s (min - z0), s (max - z0)]`. The pyramid is built once per map and
//! address mode over one *period* of cells: `W` cells for repeat, `2W` for
//! mirror-repeat, and for clamp `W + 1` cells whose first and last are the
//! half-infinite flat extensions beyond the edge texel centres. The plane's
//! unwrapped cell space is cut into aligned periods ("tiles", one for clamp),
//! crossed by a 2D DDA; each tile is descended from the pyramid's root. The
//! ray is first clipped to the plane's uv bounds `[0, tile]` (the base is a
//! bounded patch: leaving it is a miss) and to the relief slab.
//!
//! # Planes: the sides
//! With [`RefObject::sides`] walls (the default) the relief is a closed
//! block: the slab reaches down to the level `h = 0` (`-s z0`) and a ray
//! whose clipped interval starts on a uv-boundary face (not the slab's top,
//! bottom or the ray's start) at a point below the surface there,
//! `y < s (h(uv_b) - z0)` at the boundary uv `uv_b`, hits that wall at that
//! point: [`Hit::uv`] is `uv_b`, [`Hit::geometric_normal`] the wall's
//! outward normal (`-sign(dX/dt) P_u / |P_u|` on a u bound, likewise for v),
//! [`Hit::incidence_deg`] measured from it, [`Hit::class`] `Wall`. With
//! `Open` the ray is traced on through the sheet as it was before walls
//! (it may meet `P'` from beneath) and its hit is an `EdgeEntry`.
//!
//! # Curved surfaces: Lipschitz march and bisection
//! For the sphere, cylinder and torus the closest-point projection onto the
//! base is closed form: a point `x` is `P(u, v) + d n(u, v)` with `d` its
//! signed distance to the base (exact while `|d|` stays below the radius of
//! curvature). The signed height above the relief is
//! `f(x) = d - s (h(u, v) - z0)`, zero exactly on `P'`. Along the unit ray
//! `|d'| <= 1`, and `|dh/dt| <= G_u |∇u| + G_v |∇v|` with `G` the map's
//! [`max_slope`] (per-uv units, attained).
//! The parameter gradients are closed form, the inverse lengths of the
//! offset surface's tangents `|P_u (1 + d k_TT)|`, `|P_v (1 + d k_BB)|`
//! (base tangent length and curvature together): u is an azimuth about the
//! y axis, `|∇u| = 1 / (2 pi rho_axis)`; v is a latitude (sphere,
//! `1 / (pi |x|)`), a height (cylinder, `1 / height`) or a tube angle
//! (torus, `1 / (2 pi rho_tube)`). Inside a ball of radius
//! `delta_max = min(rho) / 2` about the current point every `rho` is at least
//! half its value there, so with `L = 1 + |s| (G_u / (pi rho_axis) + G_v g_v)`
//! (`g_v` doubled likewise) `f` cannot vanish within `min(|f| / L, delta_max)`.
//! Outside the shell `d_lo <= d <= d_hi` the step is the distance to the shell
//! (`d` is a Euclidean distance). Every step is at least `1e-7` of the
//! object's size, so a ray that dips into the relief and out again within
//! that length can be missed, and so can a fold across the sphere's polar
//! axis, where `|∇u|` is unbounded. A sign change of `f` is bisected down to
//! `1e-13` of the object's size; the midpoint is accepted when
//! `|f| <= max(1e-10 size, 4 L width)`, which rejects the jumps of `h` at a
//! closed seam under clamp or mirror-repeat addressing (those cracks are
//! holes). The march gives up after 2^22 steps (a miss). The ray is bounded
//! first by the outer shell: a sphere of radius `r + d_hi`, the infinite
//! cylinder `r + d_hi` cut to `|y| <= height / 2` (open ends: the inside
//! is visible through them), or for the torus the sphere `R + r + d_hi`
//! cut to `|y| <= r + d_hi`.
//! The closest-point parameterisation, and so the ground truth, is exact
//! while `-d_lo` stays below the radius of curvature (`r`; the tube's `r` on
//! the torus) and, on the torus, `d_hi < R - r`; beyond that it traces the
//! level set `f = 0`, which is no longer `P'`.
//!
//! # Epsilons (all relative to an object's size, `bounding_radius + max |d|`
//! in object space)
//! - `1e-12`: padding of slab and node tests and of the cell-root window, so
//!   a root on a cell or tile boundary is found by one of the neighbours.
//! - `1e-7`: the smallest march step on curved surfaces (see above).
//! - [`occluded`] starts the shadow ray `1e-9` of the largest object's world
//!   size (at least `1e-9` of `|from|`) away from `from`, so a ray leaving a
//!   hit point does not find that same point again; occluders nearer than
//!   that are ignored. `occluded` is purely geometric: a shadow ray that
//!   starts under the relief (light below the local tangent plane) reports
//!   occlusion when it crosses `P'` on its way out, but one that leaves
//!   through the bounded plane's underside meets nothing; the shading's
//!   `N · L` test owns back-facing lights.
//!
//! # Caching
//! The pyramid and the maximum slope are derived once per height map
//! allocation and address mode and kept in a process-wide cache keyed by the
//! `Arc`'s address and holding only a `Weak`, so a map that is dropped is
//! rebuilt, never confused with a new one at the same address. For bulk work
//! [`RefScene::prepare`] resolves everything once; the free functions
//! prepare per call.

mod curved;
mod mesh;
mod plane;
#[cfg(test)]
mod tests;
pub mod truth;

use crate::io::{Progress, StepCounter};
use std::collections::HashMap;
use std::sync::{Arc, LazyLock, Mutex, Weak};

use glam::{DMat3, DMat4, DVec2, DVec3};
use rayon::prelude::*;

use crate::metrics::geometry::HitClass;
use crate::scene::camera::{Camera, Ray};
use crate::scene::desc::{ReliefSides, SceneError};
use crate::scene::surface::BaseSurface;
use crate::surface::sample::{gradient_bilinear, max_slope, sample_bilinear};
use crate::surface::{AddressMode, BitDepth, HeightMap, TexelSource};
use plane::Landed;

/// Why the truth of a scene cannot be computed. Every case is a bad input
/// the scene points at (exit code 2 at the CLI): the tracer itself cannot
/// fail.
#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    /// A map the scene names cannot be generated or loaded.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// Any other bad input: a material that does not exist, an unreadable
    /// normal or albedo map.
    #[error("{0}")]
    Input(String),
    /// The tracer or the shading produced a NaN or an infinity (exit code
    /// 1): never written as a black pixel.
    #[error("internal: {0}")]
    Internal(String),
}

impl crate::error::UserFault for ReferenceError {
    fn is_user_error(&self) -> bool {
        !matches!(self, ReferenceError::Internal(_))
    }
}

/// One relief object: a base surface, its placement and its height map.
#[derive(Clone, Debug)]
pub struct RefObject {
    /// The base surface `P(u, v)` in object space (plane, sphere, torus, ...).
    pub surface: BaseSurface,
    /// Object to world: rigid transform times a uniform scale.
    pub to_world: DMat4,
    /// `None`: flat, `h = 0`.
    pub height: Option<Arc<HeightMap>>,
    /// `s`, in world units (applied after the object's scale).
    pub height_scale: f64,
    /// Reference level `z0` in [0, 1]: `h = z0` lies on the base surface (1 carves the relief below
    /// it).
    pub z0: f64,
    /// How uv outside [0, 1) wraps onto the height map (repeat, mirror-repeat, clamp).
    pub address: AddressMode,
    /// Identifier reported in [`Hit::object`]; the object's index in the scene's `objects`.
    pub id: u32,
    /// A plane's sides: walls (a closed block) or open (a sheet); curved
    /// bases ignore it.
    pub sides: ReliefSides,
}

/// The camera and the objects it sees.
#[derive(Clone, Debug)]
pub struct RefScene {
    /// The view the rays come from.
    pub camera: Camera,
    /// Every relief object, traced together (the nearest hit wins).
    pub objects: Vec<RefObject>,
}

/// The first point of `P'` along a ray (see the module docs for conventions).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// [`RefObject::id`] of the object hit.
    pub object: u32,
    /// Unwrapped landed uv.
    pub uv: DVec2,
    /// Along the unit ray, world units.
    pub distance: f64,
    /// World position.
    pub position: DVec3,
    /// Unit normal of `P'` at the hit, world space.
    pub geometric_normal: DVec3,
    /// `acos(-dir · n_base)` at the landed uv, degrees (on a wall, of the
    /// wall's outward normal).
    pub incidence_deg: f64,
    /// The relief, a plane's side wall, or (open sides) a ray that entered
    /// through a side below the surface.
    pub class: HitClass,
}

/// Per map and address mode: the bounds the tracers need.
pub(crate) struct MapData {
    /// Lowest and highest texel.
    pub(crate) range: [f64; 2],
    /// [`max_slope`]: largest `|dh/du|`, `|dh/dv|`.
    pub(crate) slope: DVec2,
    pub(crate) pyramid: plane::Pyramid,
}

impl MapData {
    fn build(map: &HeightMap, address: AddressMode) -> MapData {
        let (lo, hi) = map
            .texels()
            .iter()
            .fold((u16::MAX, 0u16), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        let max = f64::from(map.bits().max_value());
        MapData {
            range: [f64::from(lo) / max, f64::from(hi) / max],
            slope: max_slope(map, address),
            pyramid: plane::Pyramid::build(map, address),
        }
    }
}

type CacheEntry = (Weak<HeightMap>, Arc<MapData>);

static MAP_CACHE: LazyLock<Mutex<HashMap<(usize, AddressMode), CacheEntry>>> =
    LazyLock::new(|| Mutex::new(HashMap::new()));

static FLAT: LazyLock<Arc<HeightMap>> = LazyLock::new(|| {
    Arc::new(
        HeightMap::from_fn(1, 1, BitDepth::Sixteen, |_, _| 0.0)
            .expect("a 1x1 map is within every size limit"),
    )
});

fn map_data(map: &Arc<HeightMap>, address: AddressMode) -> Arc<MapData> {
    let key = (Arc::as_ptr(map) as usize, address);
    let mut cache = MAP_CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((weak, data)) = cache.get(&key) {
        if weak.upgrade().is_some_and(|m| Arc::ptr_eq(&m, map)) {
            return data.clone();
        }
    }
    cache.retain(|_, (weak, _)| weak.strong_count() > 0);
    let data = Arc::new(MapData::build(map, address));
    cache.insert(key, (Arc::downgrade(map), data.clone()));
    data
}

/// An object resolved for tracing: inverse transform, object-space relief.
struct Prepared {
    surface: BaseSurface,
    from_world: DMat4,
    /// Object-to-world rotation (the transform's linear part over `scale`).
    rotation: DMat3,
    scale: f64,
    map: Arc<HeightMap>,
    data: Arc<MapData>,
    address: AddressMode,
    /// `s / scale`.
    s: f64,
    z0: f64,
    /// Offsets of `P'` from the base, `[d_lo, d_hi]`, object space.
    shell: [f64; 2],
    /// `bounding_radius + max |d|`, object space.
    size: f64,
    id: u32,
    sides: ReliefSides,
    /// An imported mesh's prisms and their BVH.
    mesh: Option<Arc<mesh::MeshTracer>>,
}

/// Padding of the prisms' boxes, relative to the object's size.
const MESH_PAD: f64 = 1e-9;

impl Prepared {
    fn new(o: &RefObject) -> Option<Prepared> {
        o.surface.validate().ok()?;
        let scale = o.to_world.x_axis.truncate().length();
        let from_world = o.to_world.inverse();
        let s = o.height_scale / scale;
        let valid = scale > 0.0
            && scale.is_finite()
            && from_world.is_finite()
            && s.is_finite()
            && o.z0.is_finite();
        if !valid {
            return None;
        }
        let map = o.height.clone().unwrap_or_else(|| FLAT.clone());
        let address = if o.height.is_some() {
            o.address
        } else {
            AddressMode::Repeat
        };
        let data = map_data(&map, address);
        let (a, b) = (s * (data.range[0] - o.z0), s * (data.range[1] - o.z0));
        let shell = [a.min(b), a.max(b)];
        let size = o.surface.bounding_radius() + shell[0].abs().max(shell[1].abs());
        if !size.is_finite() {
            return None;
        }
        let mesh = o.surface.mesh_base().map(|b| {
            Arc::new(mesh::MeshTracer::new(
                b.clone(),
                shell[0],
                shell[1],
                MESH_PAD * size,
            ))
        });
        Some(Prepared {
            surface: o.surface.clone(),
            from_world,
            rotation: DMat3::from_mat4(o.to_world) * (1.0 / scale),
            scale,
            map,
            data,
            address,
            s,
            z0: o.z0,
            shell,
            size,
            id: o.id,
            sides: o.sides,
            mesh,
        })
    }

    /// The first crossing with world distance in `[t_min, t_max]`, as
    /// (object-space distance, uv, how it landed).
    fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<(f64, DVec2, Landed)> {
        let origin = self.from_world.transform_point3(ray.origin);
        let dir = self.from_world.transform_vector3(ray.dir) * self.scale;
        let local = Ray { origin, dir };
        let (lo, hi) = (t_min / self.scale, t_max / self.scale);
        match &self.surface {
            BaseSurface::Plane {
                size,
                tile,
                mirror_u,
                mirror_v,
            } => {
                let geom = plane::PlaneGeom::new(*size, *tile, [*mirror_u, *mirror_v], &self.map);
                plane::PlaneRay::new(&geom, &local).trace(&geom, self, lo, hi)
            }
            BaseSurface::Gltf(_) => self
                .mesh
                .as_ref()?
                .trace(self, &local, lo, hi)
                .map(|(t, uv, k, w)| (t, uv, Landed::Mesh(k, w))),
            surface => curved::trace(curved::Shape::new(surface)?, self, &local, lo, hi)
                .map(|(t, uv)| (t, uv, Landed::Relief)),
        }
    }

    fn hit(&self, ray: &Ray, t_obj: f64, uv: DVec2, landed: Landed) -> Hit {
        let distance = t_obj * self.scale;
        if let Landed::Wall(n) = landed {
            let n = (self.rotation * n).normalize();
            let cos = (-ray.dir.dot(n)).clamp(-1.0, 1.0);
            return Hit {
                object: self.id,
                uv,
                distance,
                position: ray.at(distance),
                geometric_normal: n,
                incidence_deg: cos.acos().to_degrees(),
                class: HitClass::Wall,
            };
        }
        let e = match (landed, &self.mesh) {
            (Landed::Mesh(k, w), Some(m)) => m.base.point(k, w),
            _ => self.surface.eval(uv),
        };
        let h = sample_bilinear(self.map.as_ref(), uv, self.address);
        let g = gradient_bilinear(self.map.as_ref(), uv, self.address);
        let offset = self.s * (h - self.z0);
        let pu = e.pu * (1.0 + offset * e.shape[0]) + e.n * (self.s * g.x);
        let pv = e.pv * (1.0 + offset * e.shape[2]) + e.n * (self.s * g.y);
        let n = (e.w * pu.cross(pv)).try_normalize().unwrap_or(e.n);
        let base = (self.rotation * e.n).normalize();
        let cos = (-ray.dir.dot(base)).clamp(-1.0, 1.0);
        Hit {
            object: self.id,
            uv,
            distance,
            position: ray.at(distance),
            geometric_normal: (self.rotation * n).normalize(),
            incidence_deg: cos.acos().to_degrees(),
            class: match landed {
                Landed::EdgeEntry => HitClass::EdgeEntry,
                _ => HitClass::Relief,
            },
        }
    }

    /// The relief's offset from the base at `uv`, `s (h - z0)`, object
    /// space.
    fn height_at(&self, uv: DVec2) -> f64 {
        self.s * (sample_bilinear(self.map.as_ref(), uv, self.address) - self.z0)
    }

    fn texel(&self, i: u32, j: u32) -> f64 {
        self.map.fetch(i, j)
    }
}

/// A scene resolved for tracing many rays.
pub struct PreparedScene<'a> {
    camera: &'a Camera,
    objects: Vec<Prepared>,
    /// Shadow-ray start offset, world units.
    shadow_epsilon: f64,
}

impl RefScene {
    /// Resolves transforms and height-map bounds once. Objects whose surface
    /// fails validation or whose transform or relief is not finite are left
    /// out (they are never hit).
    pub fn prepare(&self) -> PreparedScene<'_> {
        let objects: Vec<Prepared> = self.objects.iter().filter_map(Prepared::new).collect();
        let world_size = objects.iter().map(|o| o.size * o.scale).fold(0.0, f64::max);
        PreparedScene {
            camera: &self.camera,
            objects,
            shadow_epsilon: 1e-9 * world_size,
        }
    }
}

fn unit_ray(ray: &Ray) -> Option<Ray> {
    let dir = ray.dir.try_normalize()?;
    ray.origin.is_finite().then_some(Ray {
        origin: ray.origin,
        dir,
    })
}

impl PreparedScene<'_> {
    /// The nearest hit over all objects, or `None`. A ray with a non-finite
    /// origin or a zero or non-finite direction misses.
    pub fn trace_ray(&self, ray: &Ray) -> Option<Hit> {
        let ray = unit_ray(ray)?;
        self.nearest(&ray, 0.0, f64::INFINITY)
    }

    fn nearest(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<Hit> {
        let mut best: Option<(f64, &Prepared, DVec2, Landed)> = None;
        for o in &self.objects {
            let limit = best.map_or(t_max, |b| b.0);
            if let Some((t, uv, landed)) = o.intersect(ray, t_min, limit) {
                let world = t * o.scale;
                if best.is_none_or(|b| world < b.0) {
                    best = Some((world, o, uv, landed));
                }
            }
        }
        best.map(|(world, o, uv, landed)| o.hit(ray, world / o.scale, uv, landed))
    }

    /// Whether any surface meets the segment from `from` along `to_light`
    /// (need not be unit) between the shadow epsilon and `max_dist`.
    pub fn occluded(&self, from: DVec3, to_light: DVec3, max_dist: f64) -> bool {
        let Some(ray) = unit_ray(&Ray {
            origin: from,
            dir: to_light,
        }) else {
            return false;
        };
        let eps = self.shadow_epsilon.max(1e-9 * from.abs().max_element());
        if max_dist.is_nan() || max_dist <= eps {
            return false;
        }
        self.objects
            .iter()
            .any(|o| o.intersect(&ray, eps, max_dist).is_some())
    }

    /// One ray per pixel centre, row-major, rows in parallel; `progress`
    /// gets the stage `reference`, counted in rows.
    pub fn trace_image(&self, progress: Option<&dyn Progress>) -> Vec<Option<Hit>> {
        let (w, h) = (self.camera.width, self.camera.height);
        let counter = StepCounter::start(progress, "reference", u64::from(h), "rows");
        let rows: Vec<Vec<Option<Hit>>> = (0..h)
            .into_par_iter()
            .map(|y| {
                let row = (0..w)
                    .map(|x| self.trace_ray(&self.camera.pixel_ray(x, y)))
                    .collect();
                counter.step();
                row
            })
            .collect();
        rows.into_iter().flatten().collect()
    }
}

/// The nearest hit of `ray` over the scene's objects (see
/// [`PreparedScene::trace_ray`]).
pub fn trace_ray(scene: &RefScene, ray: &Ray) -> Option<Hit> {
    scene.prepare().trace_ray(ray)
}

/// One hit per pixel centre of `scene.camera`, row-major; `progress` gets
/// a row counter ([`PreparedScene::trace_image`]).
pub fn trace_image(scene: &RefScene, progress: Option<&dyn Progress>) -> Vec<Option<Hit>> {
    scene.prepare().trace_image(progress)
}

/// Shadowing by the same surfaces (see [`PreparedScene::occluded`] and the
/// module docs for the epsilon).
pub fn occluded(scene: &RefScene, from: DVec3, to_light: DVec3, max_dist: f64) -> bool {
    scene.prepare().occluded(from, to_light, max_dist)
}
