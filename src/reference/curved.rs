//! Rays against the relief over the sphere, cylinder and torus: a march with
//! Lipschitz-bounded steps on the signed height `f`, then bisection (see
//! the module docs of [`super`] for the derivation).

use std::f64::consts::{PI, TAU};

use glam::{DVec2, DVec3};

use super::Prepared;
use crate::scene::camera::Ray;
use crate::scene::surface::BaseSurface;

/// Smallest march step, relative to the object's size.
const MIN_STEP: f64 = 1e-7;
/// Bisection stops below this bracket width, relative to the size.
const BISECT_WIDTH: f64 = 1e-13;
/// Largest `|f|` accepted at a bisected root, relative to the size (or four
/// times the local Lipschitz bound times the bracket, if larger).
const ACCEPT: f64 = 1e-10;
/// Padding of the outer bounding shell, relative to the size.
const PAD: f64 = 1e-12;
/// The march gives up (a miss) after this many steps.
const MAX_STEPS: u32 = 1 << 22;

/// A curved base surface.
#[derive(Clone, Copy, Debug)]
pub(super) enum Shape {
    Sphere { r: f64 },
    Cylinder { r: f64, height: f64 },
    Torus { major: f64, minor: f64 },
}

impl Shape {
    pub(super) fn new(surface: &BaseSurface) -> Option<Shape> {
        match *surface {
            BaseSurface::Plane { .. } => None,
            BaseSurface::Sphere { radius } => Some(Shape::Sphere { r: radius }),
            BaseSurface::Cylinder { radius, height } => Some(Shape::Cylinder { r: radius, height }),
            BaseSurface::Torus {
                major_radius,
                minor_radius,
            } => Some(Shape::Torus {
                major: major_radius,
                minor: minor_radius,
            }),
            BaseSurface::Gltf(_) => None,
        }
    }
}

/// The closest point of the base to `x`, and the Lipschitz data there.
#[derive(Clone, Copy, Debug)]
pub(super) struct Projection {
    /// Signed distance to the base along its normal.
    pub(super) offset: f64,
    pub(super) uv: DVec2,
    /// Radius of the ball about `x` in which `grad` holds.
    radius: f64,
    /// Upper bounds of `|∇u|`, `|∇v|` in that ball.
    grad: DVec2,
}

/// `a * b`, with `0 * inf = 0` (a flat map has no slope anywhere).
fn times(a: f64, b: f64) -> f64 {
    if a == 0.0 { 0.0 } else { a * b }
}

/// `x` in `[0, 1)`, for a turn fraction in `[-0.5, 0.5]`.
fn wrap(x: f64) -> f64 {
    let w = if x < 0.0 { x + 1.0 } else { x };
    if w >= 1.0 { 0.0 } else { w }
}

pub(super) fn project(shape: Shape, x: DVec3) -> Projection {
    let rho_axis = x.x.hypot(x.z);
    let u = wrap(x.x.atan2(x.z) / TAU);
    let grad_u = 1.0 / (PI * rho_axis);
    match shape {
        Shape::Sphere { r } => {
            let rho = x.length();
            let lat = if rho > 0.0 {
                (x.y / rho).clamp(-1.0, 1.0).asin()
            } else {
                0.0
            };
            Projection {
                offset: rho - r,
                uv: DVec2::new(u, lat / PI + 0.5),
                radius: 0.5 * rho_axis.min(rho),
                grad: DVec2::new(grad_u, 2.0 / (PI * rho)),
            }
        }
        Shape::Cylinder { r, height } => Projection {
            offset: rho_axis - r,
            uv: DVec2::new(u, x.y / height + 0.5),
            radius: 0.5 * rho_axis,
            grad: DVec2::new(grad_u, 1.0 / height),
        },
        Shape::Torus { major, minor } => {
            let radial = rho_axis - major;
            let rho_tube = radial.hypot(x.y);
            Projection {
                offset: rho_tube - minor,
                uv: DVec2::new(u, wrap(x.y.atan2(radial) / TAU)),
                radius: 0.5 * rho_axis.min(rho_tube),
                grad: DVec2::new(grad_u, 1.0 / (PI * rho_tube)),
            }
        }
    }
}

/// The signed height of `x` above `P'`, with its projection.
pub(super) fn signed_height(shape: Shape, obj: &Prepared, x: DVec3) -> (f64, Projection) {
    let p = project(shape, x);
    (p.offset - obj.height_at(p.uv), p)
}

/// `L`: the bound on `|df/dt|` within the projection's ball.
fn lipschitz(obj: &Prepared, p: &Projection) -> f64 {
    let g = obj.data.slope;
    let slope = times(g.x, p.grad.x) + times(g.y, p.grad.y);
    1.0 + times(obj.s.abs(), slope)
}

/// A distance along any direction within which `f` has no root.
fn no_root_radius(obj: &Prepared, f: f64, p: &Projection) -> f64 {
    let [lo, hi] = obj.shell;
    let gap = if p.offset > hi {
        p.offset - hi
    } else if p.offset < lo {
        lo - p.offset
    } else {
        0.0
    };
    gap.max((f.abs() / lipschitz(obj, p)).min(p.radius))
}

/// `t` interval of the ray inside the sphere of `radius` about the origin.
fn ball(ray: &Ray, radius: f64) -> Option<(f64, f64)> {
    let b = ray.origin.dot(ray.dir);
    let c = ray.origin.length_squared() - radius * radius;
    let disc = b * b - c;
    (disc >= 0.0).then(|| (-b - disc.sqrt(), -b + disc.sqrt()))
}

/// `t` interval of the ray inside the infinite y-axis cylinder of `radius`.
fn tube(ray: &Ray, radius: f64) -> Option<(f64, f64)> {
    let (o, d) = (ray.origin, ray.dir);
    let a = d.x * d.x + d.z * d.z;
    let b = o.x * d.x + o.z * d.z;
    let c = o.x * o.x + o.z * o.z - radius * radius;
    if a == 0.0 {
        return (c <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let disc = b * b - a * c;
    (disc >= 0.0).then(|| ((-b - disc.sqrt()) / a, (-b + disc.sqrt()) / a))
}

/// `t` interval of the ray with `|y| <= half`.
fn slab_y(ray: &Ray, half: f64) -> Option<(f64, f64)> {
    let (o, d) = (ray.origin.y, ray.dir.y);
    if d == 0.0 {
        return (o.abs() <= half).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let (a, b) = ((-half - o) / d, (half - o) / d);
    Some((a.min(b), a.max(b)))
}

fn meet(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0.max(b.0), a.1.min(b.1))
}

/// The part of the ray that can meet the relief: inside the outer shell.
pub(super) fn bounds(shape: Shape, obj: &Prepared, ray: &Ray) -> Option<(f64, f64)> {
    let out = obj.shell[1] + PAD * obj.size;
    let (t0, t1) = match shape {
        Shape::Sphere { r } => ball(ray, (r + out).max(0.0))?,
        Shape::Cylinder { r, height } => {
            meet(tube(ray, (r + out).max(0.0))?, slab_y(ray, 0.5 * height)?)
        }
        Shape::Torus { major, minor } => {
            let tube_out = (minor + out).max(0.0);
            meet(ball(ray, major + tube_out)?, slab_y(ray, tube_out)?)
        }
    };
    (t0 <= t1).then_some((t0, t1))
}

/// The first root of `f` with `t` in `[t_min, t_max]`, as (t, uv).
pub(super) fn trace(
    shape: Shape,
    obj: &Prepared,
    ray: &Ray,
    t_min: f64,
    t_max: f64,
) -> Option<(f64, DVec2)> {
    let (a, b) = bounds(shape, obj, ray)?;
    let (t0, t1) = (a.max(t_min), b.min(t_max));
    // NaN compares as unordered: no interval.
    if t0.partial_cmp(&t1).is_none_or(|o| o.is_gt()) {
        return None;
    }
    let eval = |t: f64| signed_height(shape, obj, ray.at(t));
    let min_step = MIN_STEP * obj.size;
    let (mut t, (mut f, mut p)) = (t0, eval(t0));
    if f == 0.0 {
        return Some((t, p.uv));
    }
    for _ in 0..MAX_STEPS {
        if t >= t1 {
            return None;
        }
        let tn = (t + no_root_radius(obj, f, &p).max(min_step)).min(t1);
        let (fn_, pn) = eval(tn);
        if fn_ == 0.0 {
            return Some((tn, pn.uv));
        }
        if (fn_ < 0.0) != (f < 0.0) {
            if let Some(hit) = refine(obj, &eval, (t, f), tn) {
                return Some(hit);
            }
        }
        (t, f, p) = (tn, fn_, pn);
    }
    None
}

/// Bisects a sign change of `f` on `[a, b]`; `None` when the bracket closes
/// on a jump of `h` (a seam crack) rather than a root.
fn refine(
    obj: &Prepared,
    eval: &impl Fn(f64) -> (f64, Projection),
    (mut a, mut fa): (f64, f64),
    mut b: f64,
) -> Option<(f64, DVec2)> {
    let width = BISECT_WIDTH * obj.size;
    while b - a > width {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        let (fm, pm) = eval(m);
        if fm == 0.0 {
            return Some((m, pm.uv));
        }
        if (fm < 0.0) == (fa < 0.0) {
            (a, fa) = (m, fm);
        } else {
            b = m;
        }
    }
    let m = 0.5 * (a + b);
    let (fm, pm) = eval(m);
    let tolerance = (ACCEPT * obj.size).max(4.0 * lipschitz(obj, &pm) * (b - a));
    (fm.abs() <= tolerance).then_some((m, pm.uv))
}
