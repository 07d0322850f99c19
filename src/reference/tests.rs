use std::f64::consts::{PI, TAU};
use std::sync::Arc;
use std::time::Instant;

use glam::{DMat4, DQuat, DVec2, DVec3};

use super::curved::{self, Shape};
use super::plane::{self, PlaneGeom, PlaneRay};
use super::*;
use crate::surface::generators::{Bricks, GeneratorDesc, Sine, SineWave};
use crate::surface::vdm::Tracer;
use crate::surface::{BitDepth, MapSize};

fn plane(size: f64, tile: [f64; 2], mirror_u: bool) -> BaseSurface {
    BaseSurface::Plane {
        size: [size, size],
        tile,
        mirror_u,
        mirror_v: false,
    }
}

fn object(surface: BaseSurface, map: Option<Arc<HeightMap>>, s: f64, z0: f64) -> RefObject {
    RefObject {
        surface,
        to_world: DMat4::IDENTITY,
        height: map,
        height_scale: s,
        z0,
        address: AddressMode::Repeat,
        id: 7,
        // The sheet tracer's own checks: no walls.
        sides: ReliefSides::Open,
    }
}

fn scene(camera: Camera, objects: Vec<RefObject>) -> RefScene {
    RefScene { camera, objects }
}

fn camera(el: f64, az: f64, dist: f64, fov: f64, side: u32) -> Camera {
    Camera::orbit(DVec3::ZERO, el, az, dist, fov, (side, side), (0.01, 100.0))
}

fn map(w: u32, h: u32, f: impl FnMut(u32, u32) -> f64) -> Arc<HeightMap> {
    Arc::new(HeightMap::from_fn(w, h, BitDepth::Sixteen, f).unwrap())
}

/// A ray from `from` through `to`.
fn ray_to(from: DVec3, to: DVec3) -> Ray {
    Ray {
        origin: from,
        dir: (to - from).normalize(),
    }
}

/// Object-space plane point to uv (the inverse of `BaseSurface::Plane`).
fn plane_uv(p: DVec3, size: f64, tile: [f64; 2], mirror_u: bool) -> DVec2 {
    let a = p.x / size + 0.5;
    let a = if mirror_u { 1.0 - a } else { a };
    DVec2::new(a * tile[0], (0.5 - p.z / size) * tile[1])
}

/// A small deterministic generator in [0, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    fn unit(&mut self) -> DVec3 {
        let z = 2.0 * self.next() - 1.0;
        let phi = TAU * self.next();
        let r = (1.0 - z * z).sqrt();
        DVec3::new(r * phi.cos(), z, r * phi.sin())
    }
}

/// Elevation-`el` directions looking at `target` from several azimuths.
fn rays_at(target: DVec3, elevations: &[f64]) -> Vec<Ray> {
    let mut rays = Vec::new();
    for &el in elevations {
        for az in [0.0, 37.0, 90.0, 151.0, 222.0, 300.0] {
            let (e, a) = (f64::to_radians(el), f64::to_radians(az));
            let back = DVec3::new(e.cos() * a.sin(), e.sin(), e.cos() * a.cos());
            rays.push(ray_to(target + back * 3.0, target));
        }
    }
    rays
}

#[test]
fn constant_map_plane_is_the_shifted_plane() {
    let c_map = map(8, 8, |_, _| 0.3);
    let c = c_map.value(0, 0);
    let (size, s, z0) = (2.0, 0.2, 1.0);
    let k = 1.5;
    let rot = DQuat::from_euler(glam::EulerRot::ZYX, 0.3, -0.7, 0.2);
    let to_world =
        DMat4::from_scale_rotation_translation(DVec3::splat(k), rot, DVec3::new(1.0, -2.0, 0.5));
    let mut worst = (0.0f64, 0.0f64);
    let mut count = 0;
    for (tile, mirror, mode) in [
        ([1.0, 1.0], false, AddressMode::Repeat),
        ([3.0, 2.0], true, AddressMode::MirrorRepeat),
        ([2.5, 0.5], false, AddressMode::Clamp),
    ] {
        let mut o = object(plane(size, tile, mirror), Some(c_map.clone()), s, z0);
        o.to_world = to_world;
        o.address = mode;
        let sc = scene(camera(30.0, 0.0, 4.0, 45.0, 8), vec![o]);
        // The world plane: s is in world units, along the world normal.
        let n = rot * DVec3::Y;
        let p0 = to_world.transform_point3(DVec3::ZERO) + n * (s * (c - z0));
        let inv = to_world.inverse();
        for target_obj in [DVec3::new(0.1, 0.0, -0.2), DVec3::new(-0.7, 0.0, 0.6)] {
            let target = to_world.transform_point3(target_obj) + n * (s * (c - z0));
            let local_rays = rays_at(DVec3::ZERO, &[90.0, 60.0, 30.0, 5.0]);
            for lr in local_rays {
                // Build the ray in the object's frame so elevations are
                // measured from the tilted plane.
                let dir = (rot * lr.dir).normalize();
                let ray = Ray {
                    origin: target - dir * 3.0,
                    dir,
                };
                let t = (p0 - ray.origin).dot(n) / ray.dir.dot(n);
                let want = ray.at(t);
                let want_uv = plane_uv(inv.transform_point3(want), size, tile, mirror);
                let hit = trace_ray(&sc, &ray).expect("constant plane hit");
                worst.0 = worst.0.max((hit.uv - want_uv).abs().max_element());
                worst.1 = worst.1.max((hit.distance - t).abs());
                assert!((hit.geometric_normal - n).length() < 1e-9);
                assert_eq!(hit.object, 7);
                count += 1;
            }
        }
    }
    println!(
        "constant map: {count} rays, worst uv error {:.2e}, distance {:.2e}",
        worst.0, worst.1
    );
    assert!(worst.0 < 1e-9 && worst.1 < 1e-9, "{worst:?}");
}

#[test]
fn ramp_map_is_the_tilted_plane() {
    // h_i = i / 15 is exact in 16 bits; between the first and last texel
    // centres the clamped bilinear map is h = X / 15, X = 16 u - 0.5.
    let ramp = map(16, 4, |i, _| f64::from(i) / 15.0);
    let (s, z0) = (0.25, 0.1);
    let mut o = object(plane(1.0, [1.0, 1.0], false), Some(ramp), s, z0);
    o.address = AddressMode::Clamp;
    let sc = scene(camera(30.0, 0.0, 4.0, 45.0, 8), vec![o]);
    let height = |x: f64| s * ((16.0 * (x + 0.5) - 0.5) / 15.0 - z0);
    let mut worst = 0.0f64;
    let mut count = 0;
    for (tx, tz) in [(-0.3, 0.1), (0.0, 0.0), (0.35, -0.4)] {
        let target = DVec3::new(tx, height(tx), tz);
        // Rays that face the slope (moving +x) or run across it (along z).
        for (el, az) in [
            (90.0, 0.0),
            (60.0, 270.0),
            (30.0, 250.0),
            (5.0, 270.0),
            (5.0, 0.0),
            (5.0, 180.0),
            (45.0, 300.0),
        ] {
            let (e, a) = (f64::to_radians(el), f64::to_radians(az));
            let back = DVec3::new(e.cos() * a.sin(), e.sin(), e.cos() * a.cos());
            let ray = ray_to(target + back * 2.0, target);
            let (o, d) = (ray.origin, ray.dir);
            let slope = 16.0 * s / 15.0;
            let t = (height(o.x) - o.y) / (d.y - slope * d.x);
            let want = plane_uv(ray.at(t), 1.0, [1.0, 1.0], false);
            let hit = trace_ray(&sc, &ray).expect("ramp hit");
            worst = worst.max((hit.uv - want).abs().max_element());
            let n = DVec3::new(-slope, 1.0, 0.0).normalize();
            assert!((hit.geometric_normal - n).length() < 1e-9, "{hit:?}");
            count += 1;
        }
    }
    println!("ramp map: {count} rays, worst uv error {worst:.2e}");
    assert!(worst < 1e-9, "{worst}");
}

/// The distance at which the ray meets the sphere, analytically.
fn ray_sphere(ray: &Ray, centre: DVec3, r: f64) -> Option<f64> {
    let oc = ray.origin - centre;
    let b = oc.dot(ray.dir);
    let disc = b * b - (oc.length_squared() - r * r);
    (disc >= 0.0).then(|| {
        let q = -b - disc.sqrt();
        if q >= 0.0 { q } else { -b + disc.sqrt() }
    })
}

#[test]
fn flat_sphere_silhouette_matches_the_analytic_limb() {
    let sine = Arc::new(
        GeneratorDesc::Sine(Sine {
            size: MapSize::square(64),
            ..Sine::default()
        })
        .generate()
        .unwrap(),
    );
    let r = 1.0;
    let mut o = object(BaseSurface::Sphere { radius: r }, Some(sine), 0.0, 1.0);
    let centre = DVec3::new(0.05, -0.02, 0.0);
    o.to_world = DMat4::from_translation(centre);
    let cam = camera(20.0, 30.0, 3.2, 45.0, 128);
    let sc = scene(cam.clone(), vec![o]);
    let image = trace_image(&sc, None);
    let (mut hits, mut disagree, mut worst) = (0, 0, 0.0f64);
    let pixel_angle = 2.0 * (cam.fov_y_deg.to_radians() * 0.5).tan() / f64::from(cam.height);
    for y in 0..cam.height {
        for x in 0..cam.width {
            let ray = cam.pixel_ray(x, y);
            let got = image[(y * cam.width + x) as usize];
            let want = ray_sphere(&ray, centre, r);
            match (got, want) {
                (Some(h), Some(t)) => {
                    hits += 1;
                    worst = worst.max((h.distance - t).abs());
                }
                (None, None) => {}
                _ => {
                    // Allowed only within half a pixel of the limb: the
                    // ray's closest approach to the centre is within half a
                    // pixel's footprint (at that distance) of the radius.
                    let oc = centre - ray.origin;
                    let along = oc.dot(ray.dir);
                    let miss = (oc - ray.dir * along).length();
                    assert!(
                        (miss - r).abs() < 0.5 * pixel_angle * along,
                        "pixel ({x}, {y}) disagrees {:.3} px from the limb",
                        (miss - r) / (pixel_angle * along)
                    );
                    disagree += 1;
                }
            }
        }
    }
    println!(
        "sphere silhouette: {hits} hit pixels, {disagree} disagreements, worst distance error {worst:.2e}"
    );
    assert!(hits > 3000 && worst < 1e-9, "{hits} {worst}");
}

/// Every cell of the plane's unwrapped range, no pyramid, no DDA.
fn brute_force(obj: &Prepared, geom: &PlaneGeom, ray: &Ray, tile: [f64; 2]) -> Option<f64> {
    let pr = PlaneRay::new(geom, ray);
    let (t0, t1) = pr.clip(geom, obj, 0.0, f64::INFINITY)?;
    let axes = plane::axes(obj);
    let (w, h) = (f64::from(obj.map.width()), f64::from(obj.map.height()));
    let pad = 1e-12 * obj.size;
    let mut best: Option<f64> = None;
    for j in -1..=((tile[1] * h).ceil() as i64) {
        for i in -1..=((tile[0] * w).ceil() as i64) {
            let (a, b) = pr.cell_interval([i, j]);
            let (a, b) = (a.max(t0), b.min(t1));
            if a <= b {
                if let Some(t) = pr.solve_cell(obj, &axes, [i, j], a, b, pad) {
                    best = Some(best.map_or(t, |x: f64| x.min(t)));
                }
            }
        }
    }
    best
}

#[test]
fn pyramid_bounds_bilinear_cells_not_texel_squares() {
    // One raised texel; its bilinear cone reaches one texel beyond its
    // own texel square in every direction.
    let spike = map(16, 16, |i, j| if (i, j) == (7, 9) { 1.0 } else { 0.0 });
    let (s, z0) = (0.4, 0.5);
    let mut total = (0, 0, 0);
    for (tile, mode) in [
        ([1.0, 1.0], AddressMode::Repeat),
        ([2.0, 1.0], AddressMode::MirrorRepeat),
        ([1.5, 1.0], AddressMode::Clamp),
    ] {
        let mut o = object(plane(1.0, tile, false), Some(spike.clone()), s, z0);
        o.address = mode;
        let geom = PlaneGeom::new([1.0, 1.0], tile, [false, false], &spike);
        let prepared = Prepared::new(&o).unwrap();
        // Look at the spike at a grazing 8 degrees, across the texel grid.
        let u = 7.5 / 16.0;
        let target = DVec3::new(u / tile[0] - 0.5, 0.0, 0.5 - 9.5 / 16.0);
        let cam = Camera::orbit(target, 8.0, 65.0, 0.6, 14.0, (48, 48), (0.01, 10.0));
        let sc = scene(cam.clone(), vec![o]);
        let image = trace_image(&sc, None);
        for y in 0..cam.height {
            for x in 0..cam.width {
                let ray = cam.pixel_ray(x, y);
                let fast = image[(y * cam.width + x) as usize];
                let slow = brute_force(&prepared, &geom, &ray, tile);
                match (fast, slow) {
                    (Some(h), Some(t)) => {
                        assert!((h.distance - t).abs() < 1e-9, "({x}, {y}) {h:?} vs {t}");
                        let ground = s * (0.0 - z0);
                        if h.position.y > ground + 1e-6 {
                            total.0 += 1;
                            // On the cone but outside the texel's square.
                            let texel = (h.uv * 16.0).floor();
                            let wrapped =
                                DVec2::new(mode.resolve(texel.x as i64, 16) as f64, texel.y);
                            if wrapped != DVec2::new(7.0, 9.0) {
                                total.1 += 1;
                            }
                        }
                    }
                    (None, None) => {}
                    _ => panic!("({x}, {y}): pyramid {fast:?} vs brute force {slow:?}"),
                }
                total.2 += 1;
            }
        }
    }
    println!(
        "spike: {} pixels agree, {} on the spike, {} of them outside its texel square",
        total.2, total.0, total.1
    );
    assert!(
        total.1 > 20,
        "the test must see the cone beyond the texel square"
    );
}

#[test]
fn random_map_tiled_and_mirrored_matches_brute_force() {
    let mut rng = Lcg(99);
    let noise = map(32, 24, |_, _| rng.next());
    let (tile, s, z0) = ([1.7, 2.3], 0.15, 0.7);
    let mut checked = (0, 0);
    for mode in [
        AddressMode::Repeat,
        AddressMode::MirrorRepeat,
        AddressMode::Clamp,
    ] {
        let mut o = object(plane(1.0, tile, true), Some(noise.clone()), s, z0);
        o.address = mode;
        let geom = PlaneGeom::new([1.0, 1.0], tile, [true, false], &noise);
        let prepared = Prepared::new(&o).unwrap();
        for (el, az) in [(12.0, 30.0), (50.0, 200.0)] {
            let cam = camera(el, az, 1.1, 40.0, 32);
            let image = trace_image(&scene(cam.clone(), vec![o.clone()]), None);
            for y in 0..cam.height {
                for x in 0..cam.width {
                    let ray = cam.pixel_ray(x, y);
                    let fast = image[(y * cam.width + x) as usize].map(|h| h.distance);
                    let slow = brute_force(&prepared, &geom, &ray, tile);
                    match (fast, slow) {
                        (Some(a), Some(b)) => {
                            assert!((a - b).abs() < 1e-9, "{mode:?} ({x}, {y}) {a} vs {b}");
                            checked.0 += 1;
                        }
                        (None, None) => checked.1 += 1,
                        _ => {
                            panic!("{mode:?} ({x}, {y}): pyramid {fast:?} vs brute force {slow:?}")
                        }
                    }
                }
            }
        }
    }
    println!(
        "random 32x24 map, tile {tile:?}, mirrored u: {} hits and {} misses agree with brute force",
        checked.0, checked.1
    );
    assert!(checked.0 > 4000 && checked.1 > 50);
}

/// The test's own signed height above the relief on a sphere.
fn sphere_height(map: &HeightMap, r: f64, s: f64, z0: f64, x: DVec3) -> f64 {
    let rho = x.length();
    let mut u = x.x.atan2(x.z) / TAU;
    if u < 0.0 {
        u += 1.0;
    }
    let v = (x.y / rho).asin() / PI + 0.5;
    let h = sample_bilinear(map, DVec2::new(u, v), AddressMode::Repeat);
    rho - r - s * (h - z0)
}

#[test]
fn curved_hits_are_roots_and_first() {
    let sine = Arc::new(
        GeneratorDesc::Sine(Sine {
            size: MapSize::square(128),
            waves: vec![
                SineWave {
                    u: 8,
                    v: 0,
                    ..SineWave::default()
                },
                SineWave {
                    u: 3,
                    v: 5,
                    ..SineWave::default()
                },
            ],
        })
        .generate()
        .unwrap(),
    );
    let (r, k, s, z0) = (1.3, 0.8, 0.05, 0.5);
    let centre = DVec3::new(0.3, 0.1, -0.2);
    let mut o = object(BaseSurface::Sphere { radius: r }, Some(sine.clone()), s, z0);
    o.to_world = DMat4::from_translation(centre) * DMat4::from_scale(DVec3::splat(k));
    let sc = scene(camera(0.0, 0.0, 5.0, 45.0, 8), vec![o]);
    let s_obj = s / k;
    let mut rng = Lcg(12345);
    let (mut hits, mut misses, mut worst, mut dense) = (0, 0, 0.0f64, 0u64);
    let to_obj = |p: DVec3| (p - centre) / k;
    let outer = r + s_obj * (1.0 - z0);
    let step = 2e-5 * r;
    let rays = 200;
    for n in 0..rays {
        let origin = centre + rng.unit() * 4.0;
        // Half the rays aim inside the sphere, half graze the limb: their
        // closest approach to the centre lies within the relief's shell.
        let ray = if n % 2 == 0 {
            ray_to(origin, centre + rng.unit() * (0.9 * r * k * rng.next()))
        } else {
            let oc = centre - origin;
            let to_c = oc.normalize();
            let e = rng.unit();
            let perp = (e - to_c * e.dot(to_c)).normalize();
            let closest = k * (r + s_obj * (0.5 - z0) + 1.1 * s_obj * (rng.next() - 0.5));
            let sin = closest / oc.length();
            Ray {
                origin,
                dir: to_c * (1.0 - sin * sin).sqrt() + perp * sin,
            }
        };
        let local = Ray {
            origin: to_obj(ray.origin),
            dir: ray.dir,
        };
        let hit = trace_ray(&sc, &ray);
        let Some(t_start) = ray_sphere(&local, DVec3::ZERO, outer) else {
            assert!(hit.is_none());
            continue;
        };
        // Dense march in object space from the outer shell to the hit, or
        // through the whole shell chord for a miss.
        let t_end = match hit {
            Some(hit) => {
                hits += 1;
                let f = sphere_height(&sine, r, s_obj, z0, to_obj(hit.position));
                worst = worst.max(f.abs() / r);
                assert!(
                    hit.geometric_normal
                        .dot((hit.position - centre).normalize())
                        > 0.5
                );
                hit.distance / k - step
            }
            None => {
                misses += 1;
                let b = local.origin.dot(local.dir);
                -b + (b * b - local.origin.length_squared() + outer * outer).sqrt()
            }
        };
        let mut t = t_start;
        while t < t_end {
            let f = sphere_height(&sine, r, s_obj, z0, local.at(t));
            assert!(
                f > 0.0,
                "ray {n}: root near t = {t} before {t_end} ({hit:?})"
            );
            t += step;
            dense += 1;
        }
    }
    println!(
        "sphere + sine: {hits}/{rays} rays hit, worst |f| / r = {worst:.2e}; {misses} misses cross the shell; {dense} dense-march samples (step 2e-5 r) found no earlier root and no missed one"
    );
    assert!(
        hits >= 100 && misses >= 10 && worst < 1e-9,
        "{hits} {misses} {worst}"
    );

    // Cylinder and torus: the landed points are roots of the same f.
    for surface in [
        BaseSurface::Cylinder {
            radius: 0.8,
            height: 2.0,
        },
        BaseSurface::Torus {
            major_radius: 1.5,
            minor_radius: 0.5,
        },
    ] {
        let o = object(surface.clone(), Some(sine.clone()), 0.08, 1.0);
        let prepared = Prepared::new(&o).unwrap();
        let shape = Shape::new(&surface).unwrap();
        let sc = scene(camera(0.0, 0.0, 5.0, 45.0, 8), vec![o]);
        let (mut n, mut samples) = (0, 0u64);
        for _ in 0..30 {
            let ray = ray_to(rng.unit() * 5.0, rng.unit() * 0.7);
            let hit = trace_ray(&sc, &ray);
            if let Some(hit) = hit {
                let (f, p) = curved::signed_height(shape, &prepared, hit.position);
                assert!(f.abs() < 1e-9 * prepared.size, "{surface:?} {f}");
                assert!((p.uv - hit.uv).abs().max_element() < 1e-12);
                n += 1;
            }
            // No sign change of f before the hit (or anywhere, for a miss)
            // within the outer bounds.
            let Some((t0, t1)) = curved::bounds(shape, &prepared, &ray) else {
                assert!(hit.is_none());
                continue;
            };
            let step = 2e-5 * prepared.size;
            let end = hit.map_or(t1, |h| h.distance - step);
            let first = curved::signed_height(shape, &prepared, ray.at(t0.max(0.0))).0;
            let mut t = t0.max(0.0);
            while t < end {
                let f = curved::signed_height(shape, &prepared, ray.at(t)).0;
                assert!((f > 0.0) == (first > 0.0), "{surface:?}: root near {t}");
                t += step;
                samples += 1;
            }
        }
        println!("{surface:?}: {n}/30 rays hit, all roots; {samples} dense samples agree");
        assert!(n > 5);
    }
}

#[test]
fn occluded_by_a_spike() {
    let spike = map(16, 16, |i, j| if (i, j) == (8, 8) { 1.0 } else { 0.0 });
    let mut o = object(plane(1.0, [1.0, 1.0], false), Some(spike), 0.5, 0.0);
    o.address = AddressMode::Clamp;
    let sc = scene(camera(30.0, 0.0, 4.0, 45.0, 8), vec![o]);
    // A ground point 1.5 texels from the spike's centre (-x side).
    let (u, v) = (7.0 / 16.0, 8.5 / 16.0);
    let above = DVec3::new(u - 0.5, 1.0, 0.5 - v);
    let hit = trace_ray(&sc, &ray_to(above, above - DVec3::Y)).unwrap();
    assert!(hit.position.y.abs() < 1e-12, "{hit:?}");
    let low = DVec3::new(10f64.to_radians().cos(), 10f64.to_radians().sin(), 0.0);
    assert!(occluded(&sc, hit.position, low, f64::INFINITY));
    assert!(!occluded(&sc, hit.position, DVec3::Y, f64::INFINITY));
    assert!(!occluded(
        &sc,
        hit.position,
        low * DVec3::new(-1.0, 1.0, 1.0),
        10.0
    ));
    // The spike lies 0.03 to 0.16 away: a shorter segment is not blocked.
    assert!(!occluded(&sc, hit.position, low, 0.02));
    // A point on the spike's own slope, light away from it: lit.
    let slope = trace_ray(
        &sc,
        &ray_to(
            DVec3::new(8.6 / 16.0 - 0.5, 1.0, 0.0),
            DVec3::new(8.6 / 16.0 - 0.5, 0.0, 0.0),
        ),
    )
    .unwrap();
    assert!(slope.position.y > 0.1);
    assert!(!occluded(&sc, slope.position, slope.geometric_normal, 5.0));
}

#[test]
fn map_cache_never_confuses_a_new_map_with_a_dropped_one() {
    let ray = ray_to(DVec3::new(0.1, 2.0, 0.0), DVec3::new(0.1, 0.0, 0.0));
    for value in [0.2, 0.8, 0.2, 0.6] {
        let flat = map(4, 4, |_, _| value);
        let want = 2.0 - 0.5 * (flat.value(0, 0) - 0.0);
        let sc = scene(
            camera(30.0, 0.0, 4.0, 45.0, 4),
            vec![object(plane(1.0, [1.0, 1.0], false), Some(flat), 0.5, 0.0)],
        );
        let hit = trace_ray(&sc, &ray).unwrap();
        assert!((hit.distance - want).abs() < 1e-12, "{value}: {hit:?}");
    }
}

#[test]
fn degenerate_inputs_do_not_panic() {
    let one = map(1, 1, |_, _| 0.7);
    let sine = Arc::new(
        GeneratorDesc::Sine(Sine {
            size: MapSize::square(8),
            ..Sine::default()
        })
        .generate()
        .unwrap(),
    );
    let surfaces = [
        plane(1.0, [1.0, 1.0], false),
        plane(2.0, [3.0, 0.5], true),
        BaseSurface::Sphere { radius: 1.0 },
        BaseSurface::Cylinder {
            radius: 0.5,
            height: 1.0,
        },
        BaseSurface::Torus {
            major_radius: 1.0,
            minor_radius: 0.3,
        },
        BaseSurface::Sphere { radius: -1.0 },
    ];
    let rays = [
        Ray {
            origin: DVec3::new(0.0, 3.0, 0.1),
            dir: DVec3::ZERO,
        },
        Ray {
            origin: DVec3::NAN,
            dir: DVec3::Y,
        },
        Ray {
            origin: DVec3::new(0.1, 3.0, 0.2),
            dir: DVec3::NEG_Y,
        },
        ray_to(DVec3::new(-3.0, 0.0, 0.0), DVec3::new(3.0, 0.0, 0.0)),
        Ray {
            origin: DVec3::new(0.0, 3.0, 0.0),
            dir: DVec3::new(f64::INFINITY, -1.0, 0.0),
        },
    ];
    let mut hits = 0;
    for surface in &surfaces {
        for m in [None, Some(one.clone()), Some(sine.clone())] {
            for s in [0.0, 0.1, -0.2, 1e300, f64::NAN] {
                for mode in [
                    AddressMode::Repeat,
                    AddressMode::Clamp,
                    AddressMode::MirrorRepeat,
                ] {
                    let mut o = object(surface.clone(), m.clone(), s, 1.0);
                    o.address = mode;
                    let sc = scene(camera(30.0, 0.0, 4.0, 45.0, 4), vec![o]);
                    for ray in &rays {
                        hits += usize::from(trace_ray(&sc, ray).is_some());
                        let _ = occluded(&sc, ray.origin, ray.dir, 1.0);
                    }
                }
            }
        }
    }
    // A singular transform is skipped.
    let mut o = object(BaseSurface::Sphere { radius: 1.0 }, None, 0.1, 1.0);
    o.to_world = DMat4::ZERO;
    let sc = scene(camera(30.0, 0.0, 4.0, 45.0, 4), vec![o]);
    assert!(trace_image(&sc, None).iter().all(Option::is_none));
    println!("degenerate inputs: {hits} hits, no panic");
}

#[test]
fn timing_note() {
    let bricks = Arc::new(GeneratorDesc::Bricks(Bricks::default()).generate().unwrap());
    let plane_at = |el: f64| {
        scene(
            camera(el, 20.0, 2.2, 45.0, 256),
            vec![object(
                plane(2.0, [1.0, 1.0], false),
                Some(bricks.clone()),
                0.05,
                1.0,
            )],
        )
    };
    let sphere = |el: f64| {
        scene(
            camera(el, 20.0, 3.0, 45.0, 256),
            vec![object(
                BaseSurface::Sphere { radius: 1.0 },
                Some(bricks.clone()),
                0.03,
                1.0,
            )],
        )
    };
    let threads = rayon::current_num_threads();
    for (name, sc) in [
        ("plane 512² bricks, 35° elevation", plane_at(35.0)),
        ("plane 512² bricks, 8° elevation", plane_at(8.0)),
        ("sphere 512² bricks, s = 0.03 r", sphere(20.0)),
        ("sphere 512² bricks, pole in view", sphere(90.0)),
    ] {
        let prepared = sc.prepare();
        let start = Instant::now();
        let image = prepared.trace_image(None);
        let took = start.elapsed();
        let hits = image.iter().filter(|h| h.is_some()).count();
        println!(
            "timing: {name}, 256x256: {:.3} s on {threads} threads ({hits} hits)",
            took.as_secs_f64()
        );
    }
}

/// The VDM tests' bricks: bricks-plane's at 32 texels.
const VDM_N: u32 = 32;

fn vdm_bricks() -> HeightMap {
    crate::surface::generators::fixtures::bricks(VDM_N)
}

/// The truth's distance along `ray`. Kept out of line: rustc 1.95's loop
/// vectorizer crashed (SIGSEGV) compiling the test below with the trace
/// inlined into its loops.
#[inline(never)]
fn truth_distance(prepared: &PreparedScene<'_>, ray: &Ray) -> f64 {
    prepared.trace_ray(ray).expect("the plane is hit").distance
}

/// The VDM precompute's entries at c = 0 against the plane tracer: a plane of
/// 8 x 8 tiles with 1/32 world units per texel, each entry's ray started
/// half a unit above its reference point.
#[test]
fn flat_entries_match_the_ground_truth() {
    let map = Arc::new(vdm_bricks());
    let wpt = 1.0 / 32.0;
    let s_world = 0.06;
    let s = s_world / wpt;
    let tracer = Tracer::new(&map, AddressMode::Repeat, s);
    let scene = RefScene {
        camera: Camera::look_at(DVec3::Y, DVec3::ZERO, DVec3::Z, 45.0, (4, 4), (0.1, 10.0)),
        objects: vec![RefObject {
            surface: BaseSurface::Plane {
                size: [8.0, 8.0],
                tile: [8.0, 8.0],
                mirror_u: false,
                mirror_v: false,
            },
            to_world: DMat4::IDENTITY,
            height: Some(map.clone()),
            height_scale: s_world,
            z0: 1.0,
            address: AddressMode::Repeat,
            id: 0,
            sides: ReliefSides::Open,
        }],
    };
    let prepared = scene.prepare();
    let mut worst = 0.0f64;
    let mut count = 0;
    for y in 0..VDM_N {
        for x in 0..VDM_N {
            // Tile (3, 4) of the plane: uv = tile + texel centre.
            let u = 3.0 + (f64::from(x) + 0.5) / f64::from(VDM_N);
            let v = 4.0 + (f64::from(y) + 0.5) / f64::from(VDM_N);
            let p = DVec3::new(u - 4.0, 0.0, -(v - 4.0));
            for ti in 0..4 {
                let theta = (f64::from(ti) + 0.5) * std::f64::consts::FRAC_PI_2 / 4.0;
                for pj in 0..16 {
                    let phi = (f64::from(pj) + 0.5) * std::f64::consts::TAU / 16.0;
                    // T = +x, B = -z, N = +y.
                    let (st, ct) = theta.sin_cos();
                    let dir = DVec3::new(st * phi.cos(), -ct, -st * phi.sin());
                    let ray = Ray {
                        origin: p - 0.5 * dir,
                        dir,
                    };
                    let want = (truth_distance(&prepared, &ray) - 0.5) / wpt;
                    let got = tracer
                        .depth(f64::from(x), f64::from(y), theta, phi, 0.0)
                        .unwrap();
                    worst = worst.max((got - want).abs());
                    count += 1;
                }
            }
        }
    }
    let _ = trace_ray; // the free function is the same tracer, prepared per call
    assert_eq!(count, 32 * 32 * 64);
    // Measured 6.3e-13 texels (the world-space trace works in other units).
    assert!(worst < 1e-8, "worst {worst} texels");
}

/// A 2 x 2 plane (clamp) under a ramp along u, h = 0 at u = 0 up to 1 at
/// u = 1, s = 1, z0 = 0: the slab spans y in [0, 1].
fn ramp_block(sides: ReliefSides) -> RefScene {
    let ramp = HeightMap::from_fn(6, 4, BitDepth::Sixteen, |i, _| f64::from(i) / 5.0).unwrap();
    let mut o = object(
        BaseSurface::Plane {
            size: [2.0, 2.0],
            tile: [1.0, 1.0],
            mirror_u: false,
            mirror_v: false,
        },
        Some(Arc::new(ramp)),
        1.0,
        0.0,
    );
    o.address = AddressMode::Clamp;
    o.sides = sides;
    let camera = Camera::look_at(
        DVec3::new(3.0, 0.25, 0.0),
        DVec3::ZERO,
        DVec3::Y,
        45.0,
        (4, 4),
        (0.01, 100.0),
    );
    scene(camera, vec![o])
}

#[test]
fn walls_are_hit_exactly_where_a_ray_reaches_a_side_below_the_surface() {
    // From +x at y = 0.25: the u = 1 side stands up to h = 1 there.
    let from_right = Ray {
        origin: DVec3::new(3.0, 0.25, 0.0),
        dir: DVec3::NEG_X,
    };
    let sc = ramp_block(ReliefSides::Walls);
    let hit = trace_ray(&sc, &from_right).expect("the wall");
    assert_eq!(hit.class, HitClass::Wall);
    assert!((hit.distance - 2.0).abs() < 1e-12, "{hit:?}");
    assert!((hit.uv - DVec2::new(1.0, 0.5)).length() < 1e-12, "{hit:?}");
    assert!(
        (hit.geometric_normal - DVec3::X).length() < 1e-12,
        "{hit:?}"
    );
    assert!(hit.incidence_deg.abs() < 1e-6, "{hit:?}");
    // The ramp reaches 0.25 at u = (0.25 * 5 + 0.5) / 6, x = 2 u - 1.
    let x = 2.0 * (1.75 / 6.0) - 1.0;
    // Open: the ray passes under the sheet and meets it from beneath there.
    let open = ramp_block(ReliefSides::Open);
    let hit = trace_ray(&open, &from_right).expect("the sheet from beneath");
    assert_eq!(hit.class, HitClass::EdgeEntry);
    assert!((hit.distance - (3.0 - x)).abs() < 1e-9, "{hit:?}");
    // From -x at the same height the u = 0 side is at h = 0, below the
    // ray: no wall, the ray lands on the ramp from above, either way.
    let from_left = Ray {
        origin: DVec3::new(-3.0, 0.25, 0.0),
        dir: DVec3::X,
    };
    for sc in [&sc, &open] {
        let hit = trace_ray(sc, &from_left).expect("the ramp");
        assert_eq!(hit.class, HitClass::Relief);
        assert!((hit.distance - (3.0 + x)).abs() < 1e-9, "{hit:?}");
    }
    // Above the wall's top (y = 1.2 > the slab) nothing is hit; from above
    // onto the top, the relief as before.
    let over = Ray {
        origin: DVec3::new(3.0, 1.2, 0.0),
        dir: DVec3::NEG_X,
    };
    assert!(trace_ray(&sc, &over).is_none());
    let down = Ray {
        origin: DVec3::new(0.5, 3.0, 0.0),
        dir: DVec3::NEG_Y,
    };
    let hit = trace_ray(&sc, &down).expect("the top");
    assert_eq!(hit.class, HitClass::Relief);
}

#[test]
fn a_wall_is_a_wall_along_v_and_under_a_mirrored_or_tiled_uv() {
    // The v = 0 side (world +z, v = 0.5 - z / size): rays along -z at
    // y = 0.25 under a map that rises along v; tiled twice and mirrored in
    // v the boundary is still the plane's uv bounds.
    let rise = HeightMap::from_fn(4, 6, BitDepth::Sixteen, |_, j| f64::from(j) / 5.0).unwrap();
    let mut walls = 0;
    for (tile, mirror_v) in [(1.0, false), (2.0, false), (1.0, true)] {
        let mut o = object(
            BaseSurface::Plane {
                size: [2.0, 2.0],
                tile: [1.0, tile],
                mirror_u: false,
                mirror_v,
            },
            Some(Arc::new(rise.clone())),
            1.0,
            0.0,
        );
        o.address = AddressMode::MirrorRepeat;
        o.sides = ReliefSides::Walls;
        let sc = scene(
            Camera::look_at(DVec3::Z, DVec3::ZERO, DVec3::Y, 45.0, (2, 2), (0.01, 9.0)),
            vec![o],
        );
        for (origin, dir) in [
            (DVec3::new(0.2, 0.1, 3.0), DVec3::NEG_Z),
            (DVec3::new(0.2, 0.1, -3.0), DVec3::Z),
        ] {
            let v_edge = if (dir.z < 0.0) != mirror_v { 0.0 } else { tile };
            let edge = DVec2::new(0.6, v_edge);
            let wall = sample_bilinear(&rise, edge, AddressMode::MirrorRepeat) > 0.1;
            let hit = trace_ray(&sc, &Ray { origin, dir });
            if !wall {
                assert!(hit.is_none_or(|h| h.class == HitClass::Relief), "{hit:?}");
                continue;
            }
            walls += 1;
            let hit = hit.expect("the wall");
            assert_eq!(hit.class, HitClass::Wall);
            assert!(
                (hit.distance - 2.0).abs() < 1e-12,
                "{tile} {mirror_v} {hit:?}"
            );
            assert!((hit.geometric_normal + dir).length() < 1e-12, "{hit:?}");
            assert!(
                (hit.uv - edge).length() < 1e-12,
                "{tile} {mirror_v} {hit:?}"
            );
        }
    }
    assert!(walls >= 2, "{walls}");
}
