//! Rays against the relief over an imported mesh (`scene::gltf::MeshBase`).
//!
//! The base is the mesh's triangles with the normal interpolated
//! barycentrically and renormalised, `n(b) = normalize(sum b_i n_i)`; the
//! relief over triangle `k` is `x = P(b) + d n(b)` at `d = s (h(uv(b)) - z0)`,
//! `P`, `uv` linear in `b`. Each triangle's displaced *prism* (`d` over the
//! relief's shell `[d_lo, d_hi]`) lies inside the bounding box of its six
//! corners `p_i + d n_i` (every prism point is a convex combination of
//! them), and a BVH over those boxes (median split on the longest axis,
//! four prisms a leaf) gives the candidate prisms along a ray, nearest
//! entry first.
//!
//! Inside a candidate the ray point `x(t)` is projected on the prism's
//! coordinates `(b_1, b_2, d)` by Newton's method on
//! `P(b) + d n(b) - x = 0` (continued from the previous sample), extended
//! past the triangle's edges, and `f(t) = d - s (h(uv(b)) - z0)` is marched
//! as on the analytic curved bases (`curved.rs`): steps of
//! `|f| / L`, `L = 2 (|d'(t)| + |s| (G_u |u'(t)| + G_v |v'(t)|))` from the
//! prism coordinates' derivatives along the ray at the sample (`J^-1 dir`)
//! and the map's largest slopes `G`, at most an eighth of the prism box's
//! diagonal, at least `1e-7` of the object's size; a sign change is
//! bisected to `1e-13` of the size. A root is the prism's when its `b`
//! lies in the triangle (within `1e-9`); one past an edge belongs to the
//! neighbour, which finds it itself: both sides of an edge interpolate
//! only that edge's two vertices, so the relief is continuous across it
//! and a ray through the seam lands on the same surface from either side
//! (`tests::a_ray_through_a_seam_is_continuous`). The factor 2 stands for
//! how far `J^-1` can change over a step (it is not a proven bound, unlike
//! the analytic bases' closed-form ball): a fold of the relief thinner
//! than a step can be missed.

use std::sync::Arc;

use glam::{DMat3, DVec2, DVec3};

use super::Prepared;
use crate::scene::camera::Ray;
use crate::scene::gltf::MeshBase;

/// `a * b`, with `0 * inf = 0` (a flat map has no slope anywhere).
fn times(a: f64, b: f64) -> f64 {
    if a == 0.0 { 0.0 } else { a * b }
}

/// Smallest march step, relative to the object's size.
const MIN_STEP: f64 = 1e-7;
/// Bisection stops below this bracket width, relative to the size.
const BISECT_WIDTH: f64 = 1e-13;
/// How far past a triangle's edges (in barycentric weight) a root still
/// counts as the triangle's.
const INSIDE: f64 = 1e-9;
/// Newton iterations per projection.
const NEWTON: u32 = 24;
/// Prisms per BVH leaf.
const LEAF: usize = 4;
/// March steps per prism before giving up (a miss in it).
const MAX_STEPS: u32 = 1 << 16;

#[derive(Clone, Copy, Debug)]
struct Aabb {
    lo: DVec3,
    hi: DVec3,
}

impl Aabb {
    fn empty() -> Aabb {
        Aabb {
            lo: DVec3::INFINITY,
            hi: DVec3::NEG_INFINITY,
        }
    }
    fn grow(&mut self, p: DVec3) {
        self.lo = self.lo.min(p);
        self.hi = self.hi.max(p);
    }
    fn join(&mut self, b: &Aabb) {
        self.lo = self.lo.min(b.lo);
        self.hi = self.hi.max(b.hi);
    }
    /// The ray's `t` interval inside the box, if any.
    fn clip(&self, ray: &Ray, inv: DVec3, t0: f64, t1: f64) -> Option<(f64, f64)> {
        let a = (self.lo - ray.origin) * inv;
        let b = (self.hi - ray.origin) * inv;
        let (lo, hi) = (a.min(b), a.max(b));
        // A zero direction component gives NaN (0 * inf) where the origin
        // is on a face: treat it as inside.
        let enter = [lo.x, lo.y, lo.z, t0]
            .into_iter()
            .filter(|x| !x.is_nan())
            .fold(f64::NEG_INFINITY, f64::max);
        let exit = [hi.x, hi.y, hi.z, t1]
            .into_iter()
            .filter(|x| !x.is_nan())
            .fold(f64::INFINITY, f64::min);
        (enter <= exit).then_some((enter, exit))
    }
}

enum Node {
    Leaf {
        bounds: Aabb,
        first: usize,
        count: usize,
    },
    Inner {
        bounds: Aabb,
        left: usize,
        right: usize,
    },
}

/// The prisms of one mesh and their BVH, for one shell.
pub(super) struct MeshTracer {
    pub(super) base: Arc<MeshBase>,
    boxes: Vec<Aabb>,
    /// Prism (triangle) indices in leaf order.
    order: Vec<usize>,
    nodes: Vec<Node>,
}

impl MeshTracer {
    /// The prisms of `base` over offsets `[lo, hi]` (object units), padded
    /// by `pad`.
    pub(super) fn new(base: Arc<MeshBase>, lo: f64, hi: f64, pad: f64) -> MeshTracer {
        let boxes: Vec<Aabb> = base
            .triangles
            .iter()
            .map(|t| {
                let mut b = Aabb::empty();
                for &i in t {
                    let (p, n) = (base.positions[i as usize], base.normals[i as usize]);
                    b.grow(p + (lo - pad) * n);
                    b.grow(p + (hi + pad) * n);
                }
                b.lo -= DVec3::splat(pad);
                b.hi += DVec3::splat(pad);
                b
            })
            .collect();
        let mut order: Vec<usize> = (0..boxes.len()).collect();
        let mut nodes = Vec::new();
        build(&boxes, &mut order, 0, boxes.len(), &mut nodes);
        MeshTracer {
            base,
            boxes,
            order,
            nodes,
        }
    }

    /// The first root with `t` in `[t_min, t_max]`: (t, uv, triangle,
    /// barycentric weights).
    pub(super) fn trace(
        &self,
        obj: &Prepared,
        ray: &Ray,
        t_min: f64,
        t_max: f64,
    ) -> Option<(f64, DVec2, usize, [f64; 3])> {
        if self.nodes.is_empty() || t_min.partial_cmp(&t_max).is_none_or(|o| o.is_gt()) {
            return None;
        }
        let inv = DVec3::ONE / ray.dir;
        let mut candidates: Vec<(f64, f64, usize)> = Vec::new();
        let mut stack = vec![self.nodes.len() - 1];
        while let Some(k) = stack.pop() {
            match &self.nodes[k] {
                Node::Leaf {
                    bounds,
                    first,
                    count,
                } => {
                    if bounds.clip(ray, inv, t_min, t_max).is_some() {
                        for &tri in &self.order[*first..first + count] {
                            if let Some((a, b)) = self.boxes[tri].clip(ray, inv, t_min, t_max) {
                                candidates.push((a, b, tri));
                            }
                        }
                    }
                }
                Node::Inner {
                    bounds,
                    left,
                    right,
                } => {
                    if bounds.clip(ray, inv, t_min, t_max).is_some() {
                        stack.push(*left);
                        stack.push(*right);
                    }
                }
            }
        }
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut best: Option<(f64, DVec2, usize, [f64; 3])> = None;
        for (a, b, tri) in candidates {
            let limit = best.map_or(b, |h| h.0.min(b));
            if a > limit {
                if best.is_some() {
                    break;
                }
                continue;
            }
            if let Some(hit) = self.trace_prism(obj, ray, tri, a, limit) {
                if best.is_none_or(|h| hit.0 < h.0) {
                    best = Some(hit);
                }
            }
        }
        best
    }

    fn trace_prism(
        &self,
        obj: &Prepared,
        ray: &Ray,
        tri: usize,
        t0: f64,
        t1: f64,
    ) -> Option<(f64, DVec2, usize, [f64; 3])> {
        let prism = Prism::new(&self.base, tri);
        let diag = (self.boxes[tri].hi - self.boxes[tri].lo).length();
        let (cap, min_step) = (diag / 8.0, MIN_STEP * obj.size);
        let mut guess = prism.start(ray.at(t0));
        let eval = |t: f64, g: &mut DVec3| -> Option<Sample> {
            let x = ray.at(t);
            let c = prism.project(x, *g)?;
            *g = c;
            Some(prism.sample(obj, c, ray.dir))
        };
        let mut t = t0;
        let mut prev = eval(t, &mut guess);
        for _ in 0..MAX_STEPS {
            if t >= t1 {
                return None;
            }
            let step = match &prev {
                Some(s) => (s.f.abs() / s.lipschitz).min(cap).max(min_step),
                None => (cap / 4.0).max(min_step),
            };
            let tn = (t + step).min(t1);
            let mut g = guess;
            let next = eval(tn, &mut g);
            if let (Some(a), Some(b)) = (&prev, &next)
                && (a.f < 0.0) != (b.f < 0.0)
            {
                let mut ga = a.coords;
                if let Some((tr, c)) = self.bisect(obj, &prism, ray, (t, a.f), tn, &mut ga) {
                    let w = [1.0 - c.x - c.y, c.x, c.y];
                    if w.iter().all(|&x| x >= -INSIDE) {
                        return Some((tr, prism.uv(c), tri, w));
                    }
                }
            }
            if next.is_some() {
                guess = g;
            }
            (t, prev) = (tn, next);
        }
        None
    }

    /// Bisects a sign change of `f` on `[a, b]`: the root's `t` and prism
    /// coordinates.
    fn bisect(
        &self,
        obj: &Prepared,
        prism: &Prism,
        ray: &Ray,
        (mut a, mut fa): (f64, f64),
        mut b: f64,
        guess: &mut DVec3,
    ) -> Option<(f64, DVec3)> {
        let width = BISECT_WIDTH * obj.size;
        while b - a > width {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            let c = prism.project(ray.at(m), *guess)?;
            *guess = c;
            let fm = prism.sample(obj, c, ray.dir).f;
            if fm == 0.0 {
                return Some((m, c));
            }
            if (fm < 0.0) == (fa < 0.0) {
                (a, fa) = (m, fm);
            } else {
                b = m;
            }
        }
        let m = 0.5 * (a + b);
        let c = prism.project(ray.at(m), *guess)?;
        Some((m, c))
    }
}

/// Median-split BVH over `order[first..first + count]`; returns the node.
fn build(
    boxes: &[Aabb],
    order: &mut [usize],
    first: usize,
    count: usize,
    nodes: &mut Vec<Node>,
) -> usize {
    let mut bounds = Aabb::empty();
    for &i in &order[first..first + count] {
        bounds.join(&boxes[i]);
    }
    if count <= LEAF {
        nodes.push(Node::Leaf {
            bounds,
            first,
            count,
        });
        return nodes.len() - 1;
    }
    let ext = bounds.hi - bounds.lo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let centre = |i: usize| (boxes[i].lo[axis] + boxes[i].hi[axis]) * 0.5;
    let half = count / 2;
    order[first..first + count]
        .select_nth_unstable_by(half, |&a, &b| centre(a).total_cmp(&centre(b)));
    let left = build(boxes, order, first, half, nodes);
    let right = build(boxes, order, first + half, count - half, nodes);
    nodes.push(Node::Inner {
        bounds,
        left,
        right,
    });
    nodes.len() - 1
}

/// One triangle's prism coordinates.
struct Prism {
    p0: DVec3,
    e1: DVec3,
    e2: DVec3,
    n0: DVec3,
    dn1: DVec3,
    dn2: DVec3,
    uv0: DVec2,
    duv1: DVec2,
    duv2: DVec2,
    /// Newton's residual tolerance.
    tol: f64,
}

struct Sample {
    f: f64,
    lipschitz: f64,
    coords: DVec3,
}

impl Prism {
    fn new(base: &MeshBase, tri: usize) -> Prism {
        let [a, b, c] = base.triangles[tri].map(|i| i as usize);
        let (p0, n0, uv0) = (base.positions[a], base.normals[a], base.uvs[a]);
        let scale = (base.positions[b] - p0)
            .length()
            .max((base.positions[c] - p0).length());
        Prism {
            p0,
            e1: base.positions[b] - p0,
            e2: base.positions[c] - p0,
            n0,
            dn1: base.normals[b] - n0,
            dn2: base.normals[c] - n0,
            uv0,
            duv1: base.uvs[b] - uv0,
            duv2: base.uvs[c] - uv0,
            tol: 1e-13 * scale.max(1e-300),
        }
    }

    fn uv(&self, c: DVec3) -> DVec2 {
        self.uv0 + c.x * self.duv1 + c.y * self.duv2
    }

    /// A first guess for `x`: barycentric weights in the triangle's plane,
    /// `d` the distance along its face normal.
    fn start(&self, x: DVec3) -> DVec3 {
        let face = self.e1.cross(self.e2);
        let Some(fnorm) = face.try_normalize() else {
            return DVec3::new(1.0 / 3.0, 1.0 / 3.0, 0.0);
        };
        let r = x - self.p0;
        let d = r.dot(fnorm);
        let q = r - d * fnorm;
        let area = face.length_squared();
        let b1 = q.cross(self.e2).dot(face) / area;
        let b2 = self.e1.cross(q).dot(face) / area;
        DVec3::new(b1, b2, d)
    }

    /// `n(b)` unnormalised, and the Jacobian of `P(b) + d n(b)`.
    fn frame(&self, c: DVec3) -> (DVec3, DMat3) {
        let m = self.n0 + c.x * self.dn1 + c.y * self.dn2;
        let len = m.length();
        let n = m / len;
        // d(m / |m|) = (I - n n^T) dm / |m|
        let dn = |dm: DVec3| (dm - n * n.dot(dm)) / len;
        let j = DMat3::from_cols(
            self.e1 + c.z * dn(self.dn1),
            self.e2 + c.z * dn(self.dn2),
            n,
        );
        (n, j)
    }

    /// Prism coordinates `(b1, b2, d)` of `x` by Newton from `guess`;
    /// `None` where it does not converge (far outside the prism).
    fn project(&self, x: DVec3, guess: DVec3) -> Option<DVec3> {
        let mut c = guess;
        for _ in 0..NEWTON {
            let (n, j) = self.frame(c);
            let r = self.p0 + c.x * self.e1 + c.y * self.e2 + c.z * n - x;
            if r.length() <= self.tol {
                return c.is_finite().then_some(c);
            }
            let det = j.determinant();
            if det.is_nan() || det.abs() < 1e-300 {
                return None;
            }
            c -= j.inverse() * r;
            if !c.is_finite() || c.x.abs() > 4.0 || c.y.abs() > 4.0 {
                return None;
            }
        }
        let (n, _) = self.frame(c);
        let r = self.p0 + c.x * self.e1 + c.y * self.e2 + c.z * n - x;
        (r.length() <= 1e3 * self.tol).then_some(c)
    }

    fn sample(&self, obj: &Prepared, c: DVec3, dir: DVec3) -> Sample {
        let f = c.z - obj.height_at(self.uv(c));
        let (_, j) = self.frame(c);
        let dc = j.inverse() * dir;
        let du = (dc.x * self.duv1 + dc.y * self.duv2).abs();
        let g = obj.data.slope;
        let slope = times(g.x, du.x) + times(g.y, du.y);
        let l = 2.0 * (dc.z.abs() + times(obj.s.abs(), slope));
        Sample {
            f,
            lipschitz: if l > 0.0 && l.is_finite() { l } else { 1.0 },
            coords: c,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::{RefObject, RefScene};
    use crate::scene::camera::Camera;
    use crate::scene::desc::ReliefSides;
    use crate::scene::gltf::GltfSurface;
    use crate::scene::surface::BaseSurface;
    use crate::surface::{AddressMode, BitDepth, HeightMap};
    use glam::{DMat4, DVec3};
    use std::path::Path;

    fn imported_sphere() -> BaseSurface {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf/sphere.gltf");
        let base = MeshBase::import(&path, "sphere").unwrap();
        BaseSurface::Gltf(GltfSurface {
            path,
            mesh: "sphere".into(),
            node: None,
            base: Some(Arc::new(base)),
        })
    }

    fn object(surface: BaseSurface, height: Option<Arc<HeightMap>>, s: f64) -> RefObject {
        RefObject {
            surface,
            to_world: DMat4::IDENTITY,
            height,
            height_scale: s,
            z0: 1.0,
            address: AddressMode::Repeat,
            id: 0,
            sides: ReliefSides::Walls,
        }
    }

    fn scene(o: RefObject) -> RefScene {
        RefScene {
            camera: Camera::orbit(DVec3::ZERO, 0.0, 0.0, 3.0, 40.0, (4, 4), (0.01, 100.0)),
            objects: vec![o],
        }
    }

    /// Rays from a ring of eyes at distance 3 towards points near the
    /// sphere's equator band (|latitude| < 50 degrees).
    fn rays() -> Vec<Ray> {
        let mut out = Vec::new();
        for i in 0..40 {
            for j in 0..12 {
                let phi = 0.157 * f64::from(i) + 0.01;
                let lat = (-50.0 + 100.0 * f64::from(j) / 11.0_f64).to_radians();
                let target = DVec3::new(lat.cos() * phi.sin(), lat.sin(), lat.cos() * phi.cos());
                let eye = 3.0 * DVec3::new((phi + 0.3).sin(), 0.2, (phi + 0.3).cos());
                out.push(Ray {
                    origin: eye,
                    dir: (target - eye).normalize(),
                });
            }
        }
        out
    }

    /// The flat imported sphere meets every ray the analytic one meets,
    /// within its chord error: the sagitta of a 64 x 32 cell's diagonal,
    /// `1 - cos(0.07)`, over the cosine of the incidence.
    #[test]
    fn the_imported_sphere_gives_the_analytic_truth_within_its_chord_error() {
        let analytic = scene(object(BaseSurface::Sphere { radius: 1.0 }, None, 0.0));
        let mesh = scene(object(imported_sphere(), None, 0.0));
        let (a, m) = (analytic.prepare(), mesh.prepare());
        let sagitta = 1.0 - (0.5 * (std::f64::consts::PI / 32.0) * 2f64.sqrt()).cos();
        let mut worst = 0.0_f64;
        let mut hits = 0;
        for ray in rays() {
            let (Some(ha), Some(hm)) = (a.trace_ray(&ray), m.trace_ray(&ray)) else {
                panic!("one side missed {ray:?}");
            };
            let cos = (90.0 - ha.incidence_deg.min(89.0)).to_radians().sin();
            worst = worst.max((ha.distance - hm.distance).abs() * cos / sagitta);
            hits += 1;
        }
        assert_eq!(hits, 480);
        assert!(worst <= 1.0, "distance off by {worst} chord errors");
    }

    /// With a relief the two truths hit and miss together and, below 75
    /// degrees of incidence, land on the same uv within half a texel.
    #[test]
    fn the_imported_sphere_with_a_relief_lands_where_the_analytic_one_does() {
        let map = Arc::new(
            HeightMap::from_fn(64, 32, BitDepth::Sixteen, |i, j| {
                let (u, v) = ((f64::from(i) + 0.5) / 64.0, (f64::from(j) + 0.5) / 32.0);
                0.5 + 0.5
                    * (6.0 * std::f64::consts::TAU * u).sin()
                    * (3.0 * std::f64::consts::TAU * v).cos()
            })
            .unwrap(),
        );
        let analytic = scene(object(
            BaseSurface::Sphere { radius: 1.0 },
            Some(map.clone()),
            0.05,
        ));
        let mesh = scene(object(imported_sphere(), Some(map), 0.05));
        let (a, m) = (analytic.prepare(), mesh.prepare());
        let (mut worst, mut both, mut disagree) = (0.0_f64, 0, 0);
        for ray in rays() {
            // Grazing rays pass above a relief carved below the base (z0 = 1).
            let (Some(ha), Some(hm)) = (a.trace_ray(&ray), m.trace_ray(&ray)) else {
                disagree += usize::from(a.trace_ray(&ray).is_some() != m.trace_ray(&ray).is_some());
                continue;
            };
            both += 1;
            let mut du = (ha.uv - hm.uv).abs();
            du.x = du.x.min(1.0 - du.x);
            // Past 75 degrees the chord error (0.0024) is enough for a ray
            // to clear a crest on one base and not the other (two rays at
            // 82 degrees land 1.6-1.7 texels apart).
            if ha.incidence_deg < 75.0 {
                worst = worst.max((du.x * 64.0).max(du.y * 32.0));
            }
        }
        assert!(
            both >= 400 && disagree <= 4,
            "{both} hit both, {disagree} disagree"
        );
        assert!(worst < 0.5, "uv off by {worst} texels");
    }

    /// Rays crossing a shared edge of two triangles, 201 of them 1e-4 apart
    /// across it: every one hits, and the distance changes between
    /// neighbours by no more than the relief's slope allows.
    #[test]
    fn a_ray_through_a_seam_is_continuous() {
        let surface = imported_sphere();
        let base = surface.mesh_base().unwrap().clone();
        let map = Arc::new(
            HeightMap::from_fn(64, 32, BitDepth::Sixteen, |i, j| {
                let (u, v) = ((f64::from(i) + 0.5) / 64.0, (f64::from(j) + 0.5) / 32.0);
                0.5 + 0.5
                    * (5.0 * std::f64::consts::TAU * u).sin()
                    * (2.0 * std::f64::consts::TAU * v).sin()
            })
            .unwrap(),
        );
        let scene = scene(object(surface, Some(map), 0.05));
        let prepared = scene.prepare();
        // The diagonal of a quad near the equator, shared by its two triangles.
        let t = base.triangles[base.triangles.len() / 2 + 7];
        let (a, c) = (base.positions[t[0] as usize], base.positions[t[2] as usize]);
        let mid = 0.5 * (a + c);
        let n = mid.normalize();
        let across = (c - a).cross(n).normalize();
        let mut last: Option<f64> = None;
        let mut worst = 0.0_f64;
        let mut triangles = std::collections::BTreeSet::new();
        for k in -100..=100 {
            let target = mid + across * (1e-4 * f64::from(k));
            let eye = target + 2.0 * n + 0.3 * (c - a).normalize();
            let ray = Ray {
                origin: eye,
                dir: (target - eye).normalize(),
            };
            let hit = prepared.trace_ray(&ray).expect("every ray hits");
            if let Some(l) = last {
                worst = worst.max((hit.distance - l).abs());
            }
            last = Some(hit.distance);
            let obj = &prepared.objects[0];
            let (_, _, landed) = obj.intersect(&ray, 0.0, f64::INFINITY).unwrap();
            if let super::super::plane::Landed::Mesh(k, _) = landed {
                triangles.insert(k);
            }
        }
        assert!(
            triangles.len() >= 2,
            "the rays stay in one triangle: {triangles:?}"
        );
        // 1e-4 apart on a relief whose slope is at most about 0.05 * 2 pi * 5
        // per uv over |P_u| = 2 pi: far below 1e-3 between neighbours.
        assert!(worst < 1e-4, "distance jumps by {worst:e} across the seam");
    }
}
