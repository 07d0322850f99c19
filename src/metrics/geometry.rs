//! Geometric error of a technique against the ground truth, read from the
//! analysis targets (never from the 8-bit colour).
//!
//! - uv landing error in texels: `|(uv_gpu - uv_gt) * (W, H)|`, over pixels
//!   where both hit the same object on the same uv chart (an imported
//!   mesh's charts, [`ObjectGeometry::chart`]: a point landed on the
//!   neighbouring face of a box has a far-away uv, whatever its distance);
//!   the others are the `cross_chart` figure, with their ray-distance error
//!   (their landed uv names a point on another chart, which reprojected
//!   says nothing: the atlas's neighbour is not the surface's);
//! - uv landing error in screen pixels: both landed points (the exact relief
//!   point `P'(uv)` at each landed uv; a technique's wall hit, status
//!   [`status::WALL`], at its distance along the pixel's ray) reprojected by
//!   the camera, distance in pixels;
//! - hit/miss disagreement: pixels where exactly one of the two hits, over the
//!   pixels where either hits;
//! - ray-distance error: `|d_gpu - d_gt|` in world units, same pixels as uv;
//! - shading-normal error ([`normal_error_deg`]): the angle between the
//!   normal the technique lit with (the analysis variant's normal target)
//!   and the truth's shading normal, degrees, where both hit the same object;
//! - everything also binned by the ground truth's incidence angle
//!   `acos(V·n)` in 10° bins, since one curved frame holds every angle.

use crate::scene::camera::Camera;
use glam::{DMat4, DVec2, DVec3};
use serde::{Deserialize, Serialize};

/// p50, p95, p99 and max of a sample (nearest rank). With no samples every
/// percentile is `None` (JSON `null`): an empty comparison has no error to
/// report, and a 0 would read as a perfect score.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median (nearest rank), `None` with no samples.
    pub p50: Option<f64>,
    /// 95th percentile (nearest rank).
    pub p95: Option<f64>,
    /// 99th percentile (nearest rank).
    pub p99: Option<f64>,
    /// Largest sample.
    pub max: Option<f64>,
    /// Number of samples.
    pub count: u64,
}

impl Percentiles {
    /// The percentiles of `v` (sorted in place by [`f64::total_cmp`], which orders NaN too).
    pub fn of(mut v: Vec<f64>) -> Percentiles {
        if v.is_empty() {
            return Percentiles::default();
        }
        v.sort_by(f64::total_cmp);
        let rank = |p: f64| {
            let i = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
            Some(v[i])
        };
        Percentiles {
            p50: rank(0.5),
            p95: rank(0.95),
            p99: rank(0.99),
            max: v.last().copied(),
            count: v.len() as u64,
        }
    }
}

/// How the ground truth's ray met the relief.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum HitClass {
    /// The relief surface `P'`, reached from above the slab (or from inside
    /// it: an eye in the shell).
    #[default]
    Relief,
    /// A plane's side wall (`relief_sides = "walls"`): the ray reached the
    /// uv boundary below the surface there; landed uv is the boundary uv.
    Wall,
    /// `relief_sides = "open"`: the ray entered through a side below the
    /// surface and met the sheet from beneath (or further in).
    EdgeEntry,
}

impl HitClass {
    /// The ray entered the relief through a side: the edge-entry group.
    pub fn is_edge_entry(self) -> bool {
        self != HitClass::Relief
    }
}

/// What the ground truth saw at one pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthSample {
    /// Index of the scene object hit (0-based, the analysis target's id minus 1).
    pub object: u32,
    /// Unwrapped uv of the exact relief point the view ray hit.
    pub uv: DVec2,
    /// Distance from the camera to that point, world units.
    pub distance: f64,
    /// The hit point in world space.
    pub position: DVec3,
    /// Incidence angle `acos(V·n)` at the hit, degrees (what
    /// [`IncidenceBin`]s are keyed by; on a wall, of the wall's normal).
    pub incidence_deg: f64,
    /// Relief, wall or edge entry.
    pub class: HitClass,
}

/// What a technique wrote at one pixel (decoded analysis targets).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TechniqueSample {
    /// Index of the scene object the fragment belongs to (0-based).
    pub object: u32,
    /// The uv the technique landed on (unwrapped).
    pub uv: DVec2,
    /// Distance from the camera to the landed point, world units.
    pub distance: f64,
    /// The pixel's [`status`] code (a hit code; background and miss pixels decode to `None`).
    pub status: u32,
}

/// Status codes of the analysis target (`glsl/common/outputs.glsl`).
pub mod status {
    /// Nothing was drawn (a cleared or discarded pixel).
    pub const BACKGROUND: u32 = 0;
    /// The technique found the relief.
    pub const HIT: u32 = 1;
    /// The ray left the relief without a hit.
    pub const MISS: u32 = 2;
    /// Hit, with the view within ~0.9° of grazing: the tangent-offset denominator was clamped
    /// (offset bounded).
    pub const CLAMPED: u32 = 3;
    /// Hit, shaded partly or wholly by the distance fade's flat path instead of the march.
    pub const FADED: u32 = 4;
    /// A fallback path drew the pixel (reserved: no shipped shader writes it today).
    pub const FALLBACK: u32 = 5;
    /// The tangent frame was degenerate: no offset, shaded at the rasterised uv with the base
    /// normal.
    pub const NO_TANGENT: u32 = 6;
    /// Hit on a plane's side wall (`relief_sides = "walls"`): the view ray reached the uv
    /// boundary below the surface; landed uv is the boundary uv, shaded with the wall's normal.
    pub const WALL: u32 = 7;
    /// Hit, where the search ran out of its step budget before the first crossing (cone-step's
    /// `cone_steps`): landed where the walk stopped, or on a crossing that may not be the first.
    pub const OUT_OF_STEPS: u32 = 8;

    /// Statuses that put a surface point in the pixel.
    pub fn is_hit(s: u32) -> bool {
        !matches!(s, BACKGROUND | MISS)
    }
}

/// Decodes the two analysis targets into per-pixel samples (None: no surface).
pub fn decode_analysis(landed: &[[f32; 4]], base: &[[f32; 4]]) -> Vec<Option<TechniqueSample>> {
    landed
        .iter()
        .zip(base)
        .map(|(l, b)| {
            let st = l[3].round().max(0.0) as u32;
            let object = b[2].round() as i64 - 1;
            (status::is_hit(st) && object >= 0).then(|| TechniqueSample {
                object: object as u32,
                uv: DVec2::new(l[0] as f64, l[1] as f64),
                distance: l[2] as f64,
                status: st,
            })
        })
        .collect()
}

/// The errors of the pixels whose ground-truth incidence falls in one 10° bin.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IncidenceBin {
    /// Lower edge of the bin, degrees (inclusive).
    pub from_deg: f64,
    /// Upper edge, degrees (exclusive; the last bin, 80..90, also takes 90).
    pub to_deg: f64,
    /// uv landing error in height-map texels over the bin's compared pixels.
    pub uv_error_texels: Percentiles,
    /// Landing error reprojected to screen pixels over the bin's compared pixels (infinite where either
    /// point is behind the camera).
    pub uv_error_pixels: Percentiles,
    /// FLIP mean over the bin's compared pixels (filled by the caller that has FLIP values).
    pub flip_mean: Option<f64>,
}

/// A technique's geometric error against the ground truth (see the module docs for each measure).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GeometryMetrics {
    /// uv landing error `|(uv_gpu - uv_gt) * (W, H)|`, height-map texels.
    pub uv_error_texels: Percentiles,
    /// Distance between the reprojected landed points, screen pixels (infinite where either falls
    /// behind the camera).
    pub uv_error_pixels: Percentiles,
    /// Fraction of covered pixels where exactly one side hits or they hit different objects (0 when
    /// none is covered).
    pub hit_miss_disagreement: f64,
    /// `|d_gpu - d_gt|`, world units.
    pub distance_error: Percentiles,
    /// Pixels where both hit the same object.
    pub compared_pixels: u64,
    /// Pixels where either hits.
    pub covered_pixels: u64,
    /// The screen error of every covered pixel: the distance between the
    /// reprojected landed points where both hit the same object, infinite
    /// where they disagree on hit, miss or object. Its p99 is the one pixel
    /// figure a budget can be held to ("99 % of the object's pixels land
    /// within p99 pixels of the truth"), which `uv_error_pixels` over the
    /// compared pixels alone is not when silhouettes or misses differ.
    #[serde(default)]
    pub screen_error_pixels: Percentiles,
    /// The same errors per 10° incidence bin (9 bins, 0..90°).
    pub by_incidence: Vec<IncidenceBin>,
    /// The compared pixels where the technique landed on another uv chart
    /// than the truth: left out of `uv_error_texels`, in both pixel figures.
    #[serde(default)]
    pub cross_chart: CrossChart,
}

/// The compared pixels whose landed point and the truth's lie on
/// different uv charts of the object (an imported mesh: a uv seam between
/// them), where a uv difference in texels means nothing.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CrossChart {
    /// How many.
    pub pixels: u64,
    /// Of the compared pixels (0 when none is compared).
    pub fraction: f64,
    /// Their ray-distance error `|d_gpu - d_gt|`, world units: how far
    /// along the pixel's ray the technique's point lies from the truth's.
    pub distance_error: Percentiles,
}

/// Per-object facts the metrics need.
pub trait ObjectGeometry {
    /// Height-map texels per uv unit (W, H) of the object's material.
    fn texels_per_uv(&self, object: u32) -> DVec2;
    /// The exact relief point P'(uv) in world space.
    fn relief_point(&self, object: u32, uv: DVec2) -> DVec3;
    /// The uv chart of the object under `uv` (`None`: no surface there, as
    /// in a mesh's uv gaps); an analytic base is one chart.
    fn chart(&self, _object: u32, _uv: DVec2) -> Option<u32> {
        Some(0)
    }
}

/// Compares a technique's analysis samples with the ground truth.
/// `flip` (optional, row-major) fills each incidence bin's FLIP mean.
pub fn geometry_metrics(
    camera: &Camera,
    truth: &[Option<TruthSample>],
    technique: &[Option<TechniqueSample>],
    objects: &dyn ObjectGeometry,
    flip: Option<&[f32]>,
) -> GeometryMetrics {
    let mut texels = Vec::new();
    let mut pixels = Vec::new();
    let mut screen = Vec::new();
    let mut dist = Vec::new();
    let mut covered = 0u64;
    let mut disagree = 0u64;
    const BINS: usize = 9;
    let mut bin_texels: Vec<Vec<f64>> = vec![Vec::new(); BINS];
    let mut bin_pixels: Vec<Vec<f64>> = vec![Vec::new(); BINS];
    let mut bin_flip: Vec<(f64, u64)> = vec![(0.0, 0); BINS];
    let mut cross = Vec::new();
    for (i, (gt, tq)) in truth.iter().zip(technique).enumerate() {
        match (gt, tq) {
            (None, None) => continue,
            (Some(_), None) | (None, Some(_)) => {
                covered += 1;
                disagree += 1;
                screen.push(f64::INFINITY);
                continue;
            }
            (Some(g), Some(t)) => {
                covered += 1;
                if g.object != t.object {
                    disagree += 1;
                    screen.push(f64::INFINITY);
                    continue;
                }
                let scale = objects.texels_per_uv(g.object);
                let e_tex = ((t.uv - g.uv) * scale).length();
                let p_gt = camera.project(g.position).map(|(p, _)| p);
                // A wall hit's point is on the wall, not on P' at the
                // boundary uv: its distance along the pixel's ray.
                let landed = if t.status == status::WALL {
                    camera.eye + (g.position - camera.eye).normalize_or_zero() * t.distance
                } else {
                    objects.relief_point(t.object, t.uv)
                };
                let p_t = camera.project(landed).map(|(p, _)| p);
                let e_px = match (p_gt, p_t) {
                    (Some(a), Some(b)) => (a - b).length(),
                    _ => f64::INFINITY,
                };
                let e_dist = (t.distance - g.distance).abs();
                pixels.push(e_px);
                screen.push(e_px);
                dist.push(e_dist);
                let bin = ((g.incidence_deg / 10.0).floor() as usize).min(BINS - 1);
                bin_pixels[bin].push(e_px);
                let same_chart = t.status == status::WALL || {
                    let chart = objects.chart(g.object, g.uv);
                    chart.is_some() && chart == objects.chart(t.object, t.uv)
                };
                if same_chart {
                    texels.push(e_tex);
                    bin_texels[bin].push(e_tex);
                } else {
                    cross.push(e_dist);
                }
                if let Some(f) = flip {
                    bin_flip[bin].0 += f[i] as f64;
                    bin_flip[bin].1 += 1;
                }
            }
        }
    }
    let by_incidence = (0..BINS)
        .map(|b| IncidenceBin {
            from_deg: 10.0 * b as f64,
            to_deg: 10.0 * (b + 1) as f64,
            uv_error_texels: Percentiles::of(std::mem::take(&mut bin_texels[b])),
            uv_error_pixels: Percentiles::of(std::mem::take(&mut bin_pixels[b])),
            flip_mean: (bin_flip[b].1 > 0).then(|| bin_flip[b].0 / bin_flip[b].1 as f64),
        })
        .collect();
    let compared = pixels.len() as u64;
    GeometryMetrics {
        compared_pixels: compared,
        cross_chart: CrossChart {
            pixels: cross.len() as u64,
            fraction: if compared == 0 {
                0.0
            } else {
                cross.len() as f64 / compared as f64
            },
            distance_error: Percentiles::of(cross),
        },
        uv_error_texels: Percentiles::of(texels),
        uv_error_pixels: Percentiles::of(pixels),
        hit_miss_disagreement: if covered == 0 {
            0.0
        } else {
            disagree as f64 / covered as f64
        },
        distance_error: Percentiles::of(dist),
        covered_pixels: covered,
        screen_error_pixels: Percentiles::of(screen),
        by_incidence,
    }
}

/// The edge-entry group: pixels whose ground-truth ray entered the relief
/// through a plane's side ([`HitClass::is_edge_entry`]: a wall hit with
/// walls, a ray that passed under an open sheet's edge).
pub fn edge_entry_mask(truth: &[Option<TruthSample>]) -> Vec<bool> {
    truth
        .iter()
        .map(|t| t.is_some_and(|t| t.class.is_edge_entry()))
        .collect()
}

/// [`geometry_metrics`] over the pixels of `mask` only (both sides set to
/// nothing elsewhere).
pub fn masked_geometry_metrics(
    camera: &Camera,
    truth: &[Option<TruthSample>],
    technique: &[Option<TechniqueSample>],
    objects: &dyn ObjectGeometry,
    mask: &[bool],
) -> GeometryMetrics {
    let keep = |on: &bool| *on;
    let t: Vec<Option<TruthSample>> = truth
        .iter()
        .zip(mask)
        .map(|(s, m)| s.filter(|_| keep(m)))
        .collect();
    let q: Vec<Option<TechniqueSample>> = technique
        .iter()
        .zip(mask)
        .map(|(s, m)| s.filter(|_| keep(m)))
        .collect();
    geometry_metrics(camera, &t, &q, objects, None)
}

/// The angle between two directions, degrees (0 where either is zero).
pub fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    let (a, b) = (a.normalize_or_zero(), b.normalize_or_zero());
    if a == DVec3::ZERO || b == DVec3::ZERO {
        return 0.0;
    }
    a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The shading-normal error, degrees: over the pixels where the truth and
/// the technique hit the same object (`(object, normal)` each, `None`
/// elsewhere or, for the technique, where it lit with no normal), the
/// angle between the technique's normal (view space, taken to world space
/// by `world_from_view`) and the truth's (world space).
pub fn normal_error_deg(
    world_from_view: DMat4,
    truth: &[Option<(u32, DVec3)>],
    technique: &[Option<(u32, DVec3)>],
) -> Percentiles {
    Percentiles::of(
        truth
            .iter()
            .zip(technique)
            .filter_map(|(t, q)| match (t, q) {
                (Some((a, nt)), Some((b, nq))) if a == b => {
                    Some(angle_deg(world_from_view.transform_vector3(*nq), *nt))
                }
                _ => None,
            })
            .collect(),
    )
}

/// The analysis variant's normal target decoded with `technique`'s
/// objects: `(object, view-space normal)` where the pixel shows a surface
/// the technique lit with a normal (w = 1; glsl/common/analysis.glsl).
pub fn decode_normals(
    technique: &[Option<TechniqueSample>],
    normals: &[[f32; 4]],
) -> Vec<Option<(u32, DVec3)>> {
    technique
        .iter()
        .zip(normals)
        .map(|(t, n)| {
            t.filter(|_| n[3] == 1.0).map(|t| {
                (
                    t.object,
                    DVec3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2])),
                )
            })
        })
        .collect()
}

/// Pixels where the ground truth hits and every pixel within `margin`
/// (Chebyshev distance) hits the same object: away from silhouettes.
pub fn interior_mask(
    truth: &[Option<TruthSample>],
    width: u32,
    height: u32,
    margin: u32,
) -> Vec<bool> {
    let (w, h, m) = (width as i64, height as i64, margin as i64);
    let id = |x: i64, y: i64| -> Option<u32> {
        if x < 0 || y < 0 || x >= w || y >= h {
            return None;
        }
        truth[(y * w + x) as usize].map(|s| s.object)
    };
    let mut mask = vec![false; truth.len()];
    for y in 0..h {
        for x in 0..w {
            let Some(me) = id(x, y) else { continue };
            let mut ok = true;
            'n: for dy in -m..=m {
                for dx in -m..=m {
                    if id(x + dx, y + dy) != Some(me) {
                        ok = false;
                        break 'n;
                    }
                }
            }
            mask[(y * w + x) as usize] = ok;
        }
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Flat;
    impl ObjectGeometry for Flat {
        fn texels_per_uv(&self, _: u32) -> DVec2 {
            DVec2::new(100.0, 50.0)
        }
        fn relief_point(&self, _: u32, uv: DVec2) -> DVec3 {
            DVec3::new(uv.x, 0.0, -uv.y)
        }
    }

    #[test]
    fn percentiles_use_nearest_rank() {
        let p = Percentiles::of((1..=100).map(|i| i as f64).collect());
        assert_eq!(
            (p.p50, p.p95, p.p99, p.max, p.count),
            (Some(50.0), Some(95.0), Some(99.0), Some(100.0), 100)
        );
    }

    #[test]
    fn no_samples_have_no_percentiles_not_zero() {
        let p = Percentiles::of(vec![]);
        assert_eq!(
            (p.p50, p.p95, p.p99, p.max, p.count),
            (None, None, None, None, 0)
        );
        let json = serde_json::to_value(p).unwrap();
        for k in ["p50", "p95", "p99", "max"] {
            assert!(json[k].is_null(), "{k}: {json}");
        }
        assert_eq!(json["count"], 0);
    }

    #[test]
    fn uv_error_is_in_texels_and_disagreement_counts_one_sided_hits() {
        let cam = Camera::look_at(
            DVec3::new(0.5, 2.0, -0.5),
            DVec3::new(0.5, 0.0, -0.5),
            DVec3::NEG_Z,
            45.0,
            (4, 1),
            (0.1, 10.0),
        );
        let g = |u: f64| {
            Some(TruthSample {
                object: 0,
                uv: DVec2::new(u, 0.5),
                distance: 2.0,
                position: DVec3::new(u, 0.0, -0.5),
                incidence_deg: 5.0,
                class: HitClass::Relief,
            })
        };
        let t = |u: f64| {
            Some(TechniqueSample {
                object: 0,
                uv: DVec2::new(u, 0.5),
                distance: 2.5,
                status: status::HIT,
            })
        };
        let truth = vec![g(0.5), g(0.5), None, g(0.5)];
        let tech = vec![t(0.5), t(0.52), t(0.5), None];
        let m = geometry_metrics(&cam, &truth, &tech, &Flat, None);
        assert_eq!(m.compared_pixels, 2);
        assert_eq!(m.covered_pixels, 4);
        assert!((m.hit_miss_disagreement - 0.5).abs() < 1e-12);
        assert!(
            (m.uv_error_texels.max.unwrap() - 2.0).abs() < 1e-9,
            "{:?}",
            m.uv_error_texels
        );
        assert!((m.distance_error.max.unwrap() - 0.5).abs() < 1e-12);
        assert!(m.uv_error_pixels.max.unwrap() > 0.0);
        assert_eq!(m.by_incidence[0].uv_error_texels.count, 2);
        // Every covered pixel, the two disagreements infinitely wrong: the
        // compared ones are the two smallest.
        let s = &m.screen_error_pixels;
        assert_eq!(s.count, 4);
        assert_eq!(s.p50, Some(m.uv_error_pixels.max.unwrap()));
        assert_eq!(s.p99, Some(f64::INFINITY));
    }

    #[test]
    fn the_edge_entry_group_holds_the_side_entries_only() {
        let cam = Camera::look_at(
            DVec3::new(0.5, 2.0, -0.5),
            DVec3::new(0.5, 0.0, -0.5),
            DVec3::NEG_Z,
            45.0,
            (3, 1),
            (0.1, 10.0),
        );
        let g = |class| {
            Some(TruthSample {
                object: 0,
                uv: DVec2::new(0.5, 0.5),
                distance: 2.0,
                position: DVec3::new(0.5, 0.0, -0.5),
                incidence_deg: 5.0,
                class,
            })
        };
        let truth = vec![
            g(HitClass::Relief),
            g(HitClass::Wall),
            g(HitClass::EdgeEntry),
        ];
        let mask = edge_entry_mask(&truth);
        assert_eq!(mask, vec![false, true, true]);
        let t = Some(TechniqueSample {
            object: 0,
            uv: DVec2::new(0.5, 0.5),
            distance: 2.0,
            status: status::WALL,
        });
        // The technique misses the relief pixel and the open entry.
        let m = masked_geometry_metrics(&cam, &truth, &[None, t, None], &Flat, &mask);
        assert_eq!((m.covered_pixels, m.compared_pixels), (2, 1));
        assert!((m.hit_miss_disagreement - 0.5).abs() < 1e-12);
        let none = masked_geometry_metrics(&cam, &truth, &[t, t, t], &Flat, &[false; 3]);
        assert_eq!((none.covered_pixels, none.uv_error_texels.p99), (0, None));
    }

    #[test]
    fn interior_mask_drops_pixels_near_silhouettes() {
        let s = Some(TruthSample {
            object: 0,
            uv: DVec2::ZERO,
            distance: 1.0,
            position: DVec3::ZERO,
            incidence_deg: 0.0,
            class: HitClass::Relief,
        });
        let mut truth = vec![s; 7 * 7];
        truth[0] = None;
        let mask = interior_mask(&truth, 7, 7, 2);
        assert!(!mask[0] && !mask[1] && !mask[2 * 7 + 2]);
        assert!(mask[3 * 7 + 3] && mask[4 * 7 + 4]);
        assert!(!mask[6], "the frame edge counts as a silhouette");
    }
}
