//! `technique = "auto"`: the cheapest technique that meets an error budget,
//! chosen per object from a measured profile.
//!
//! A *profile* ([`Profile`], `assets/profiles/*.json`, written by `asperity
//! profile` from a sweep's rows) holds, per candidate *setting* (a
//! registered technique and its tunables), the cost and the p99 screen
//! error it measured at a grid of views, each view described by its
//! [`ViewFeatures`]. A prediction for a new view looks at the setting's
//! [`NEIGHBOURS`] nearest measured views in the feature coordinates of
//! [`ViewFeatures::coords`]: its cost is their inverse-distance weighted
//! mean in log space, its p99 error the worst of theirs (a conservative
//! choice: the leave-one-view-out fit met the budget in 94 % of views with
//! the weighted mean even at a margin of 0.2, in 98-99 % with the worst at
//! 1.0; docs/techniques.md, "Automatic technique choice").
//!
//! [`resolve`] runs before the plan: for every object whose material says
//! `technique = "auto"` it computes the object's features from the scene's
//! camera, predicts every candidate, and picks the cheapest whose predicted
//! p99 meets `max_error_px` times the profile's fitted margin
//! ([`Profile::margin`]); when none does it picks the most accurate and
//! says so. The scene is rewritten with the chosen technique and tunables
//! (a material shared by objects that choose differently is split), so the
//! plan compiles and uploads only what was chosen. Nothing here names a
//! technique: the candidates are the profile's settings that the registry
//! holds and the material's maps feed.
//!
//! Where the prediction is [`uncertain`] and the caller gives a measurer
//! ([`resolve_measured`]: the accuracy layer's, which renders a candidate
//! against the exact truth), [`choose_measured`] measures at most
//! [`MEASURE_CAP`] candidates on the view ([`measure_choice`]) and takes
//! the first in ascending predicted cost that meets the budget.

use crate::render::tess;
use crate::scene::desc::{AUTO, AutoDesc, LoadedScene, MaterialDesc, ObjectDesc};
use crate::surface::HeightMap;
use crate::technique::{self, MapKind};
use glam::DVec2;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};

/// Measured views averaged per prediction.
pub const NEIGHBOURS: usize = 4;

/// The p99 screen error, pixels, a row stands for when its p99 is a
/// hit/miss disagreement (the row's `screen_p99_pixels` is `None`).
pub const DISAGREEMENT_PX: f64 = 1000.0;

/// The largest profile file read (the shipped one, of 216 views and 15
/// settings, is under 1 MiB).
pub const MAX_PROFILE_BYTES: u64 = 64 << 20;

/// The uv grid side the features sample an object's base on.
const SAMPLES: usize = 33;

/// The profile `asperity` ships, measured on lavapipe (docs/bench.md, "The auto
/// profile and its check"; its fit: docs/results/auto-refit-38c628a/README.md): used when a material names none.
const SHIPPED: &str = include_str!("../../assets/profiles/lavapipe.json");

/// What describes one object's view to the model, computed by
/// [`view_features`] from the scene's camera, the object's base and its
/// material's height map.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewFeatures {
    /// Incidence: the 10th percentile, over the base's visible samples, of
    /// the elevation of the eye above the base's tangent plane, degrees (90
    /// = face-on): the grazing end, where a p99 error sits.
    pub elevation_deg: f64,
    /// Footprint: the median of height-map texels per pixel (a texel's
    /// world size over a pixel's at the sample's depth, unforeshortened).
    pub texels_per_pixel: f64,
    /// The relief's height in pixels: the 90th percentile of the height
    /// scale `s` projected at the sample's depth (the near end).
    pub relief_px: f64,
    /// The map's sharpness ([`sharpness`]): the 95th percentile of the
    /// height map's gradient magnitude, heights (0..1) per texel.
    pub sharpness: f64,
    /// The base's curvature along the view: the median of `|k| s`, the
    /// normal curvature in the direction the view crosses the tangent plane
    /// times the height scale (0 on a plane).
    pub curvature: f64,
    /// Screen coverage: the long side, pixels, of the visible samples'
    /// bounding box in the frame.
    pub coverage_px: f64,
}

impl ViewFeatures {
    /// The model's coordinates, in which a unit is "one step of the grid":
    /// elevation in 10-degree units; footprint, relief height, sharpness
    /// and coverage in octaves (log2); curvature times 50 (the shipped
    /// sphere at its own height scale, `|k| s = 0.03`, is 1.5 units from a
    /// plane).
    pub fn coords(&self) -> [f64; 6] {
        [
            self.elevation_deg / 10.0,
            self.texels_per_pixel.max(1e-4).log2(),
            self.relief_px.max(1e-4).log2(),
            self.sharpness.max(1e-5).log2(),
            self.curvature * 50.0,
            self.coverage_px.max(1.0).log2(),
        ]
    }

    /// One line: every feature with its unit.
    pub fn describe(&self) -> String {
        format!(
            "elevation {:.1} deg, {:.3} texels/px, relief {:.2} px, sharpness {:.4}/texel, curvature |k|s {:.4}, coverage {:.0} px",
            self.elevation_deg,
            self.texels_per_pixel,
            self.relief_px,
            self.sharpness,
            self.curvature,
            self.coverage_px
        )
    }
}

/// Why auto could not choose: a bad profile or candidate list, one line.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct AutoError(pub String);

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i]
}

/// The height map's sharpness: the 95th percentile of `|grad h|`, central
/// differences with wrap-around, h in 0..1 per texel. Memoised per process
/// by `key` (a generator's description or a file's path, length and
/// modification time) when one is given.
pub fn sharpness(map: &HeightMap, key: Option<String>) -> f64 {
    static MEMO: OnceLock<Mutex<BTreeMap<String, f64>>> = OnceLock::new();
    let memo = MEMO.get_or_init(Default::default);
    if let Some(k) = &key
        && let Some(v) = memo.lock().ok().and_then(|m| m.get(k).copied())
    {
        return v;
    }
    let (w, h) = (map.width(), map.height());
    let at =
        |i: i64, j: i64| map.value(i.rem_euclid(w as i64) as u32, j.rem_euclid(h as i64) as u32);
    let mut g: Vec<f64> = (0..(w * h) as i64)
        .map(|k| {
            let (i, j) = (k % w as i64, k / w as i64);
            let gx = 0.5 * (at(i + 1, j) - at(i - 1, j));
            let gy = 0.5 * (at(i, j + 1) - at(i, j - 1));
            gx.hypot(gy)
        })
        .collect();
    let v = percentile(&mut g, 0.95);
    if let (Some(k), Ok(mut m)) = (key, memo.lock()) {
        m.insert(k, v);
    }
    v
}

/// The memo key of a material's height map ([`sharpness`]): its source
/// and its `height_range` (another range, other heights); `None` for a
/// map handed in as pixels.
fn map_key(scene: &LoadedScene, name: &str, m: &MaterialDesc) -> Option<String> {
    if scene.memory.heights.contains_key(name) {
        return None;
    }
    let range = format!("{:?}", m.height_range);
    if let Some(g) = &m.height {
        return serde_json::to_string(g)
            .ok()
            .map(|g| format!("{g}:{range}"));
    }
    let p = scene.resolve(m.height_map.as_ref()?);
    let meta = std::fs::metadata(&p).ok()?;
    Some(format!(
        "{}:{}:{:?}:{range}",
        p.display(),
        meta.len(),
        meta.modified().ok()
    ))
}

/// The features of object `index`'s view in `scene` (its camera and frame
/// size); `None` when no sample of its base is visible or its material has
/// no relief (no height map, or height scale 0).
pub fn view_features(scene: &LoadedScene, index: usize) -> Result<Option<ViewFeatures>, AutoError> {
    let desc = &scene.desc;
    let o = &desc.objects[index];
    let Some(m) = desc.materials.get(&o.material) else {
        return Err(AutoError(format!(
            "objects[{index}].material: no material '{}'",
            o.material
        )));
    };
    let s = m.height_scale;
    let map = crate::scene::maps::material_height(scene, &o.material, m)
        .map_err(|e| AutoError(e.to_string()))?;
    let Some(map) = map else { return Ok(None) };
    if s <= 0.0 {
        return Ok(None);
    }
    let cam = crate::scene::camera(desc);
    let [w, h] = desc.image.size.map(|v| v as f64);
    let focal = 0.5 * h / (0.5 * cam.fov_y_deg.to_radians()).tan();
    let to_world = crate::scene::object_to_world(&o.transform);
    let ([u0, v0], [u1, v1]) = o.surface.uv_bounds();
    let (mut elev, mut tpp, mut relief, mut curv) = (vec![], vec![], vec![], vec![]);
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    let t = |k: usize| (k as f64 + 0.5) / SAMPLES as f64;
    for k in 0..SAMPLES * SAMPLES {
        let uv = DVec2::new(
            u0 + (u1 - u0) * t(k % SAMPLES),
            v0 + (v1 - v0) * t(k / SAMPLES),
        );
        let sp = o.surface.eval(uv);
        let p = to_world.transform_point3(sp.p);
        let wt = to_world.transform_vector3(sp.tangent());
        let scale = wt.length().max(1e-30);
        let n = to_world.transform_vector3(sp.n).normalize();
        let to_eye = cam.eye - p;
        let dist = to_eye.length();
        let cos = n.dot(to_eye) / dist;
        let Some((px, depth)) = cam.project(p) else {
            continue;
        };
        if cos <= 0.0 || px.x < 0.0 || px.y < 0.0 || px.x > w || px.y > h {
            continue;
        }
        lo = lo.min(px);
        hi = hi.max(px);
        let pixel_world = depth / focal;
        let texel_world = 0.5
            * (to_world.transform_vector3(sp.pu).length() / map.width() as f64
                + to_world.transform_vector3(sp.pv).length() / map.height() as f64);
        elev.push(cos.clamp(-1.0, 1.0).asin().to_degrees());
        tpp.push(pixel_world / texel_world.max(1e-30));
        relief.push(s / pixel_world);
        // The view's direction across the tangent plane, in (T, B).
        let d = to_eye - n * n.dot(to_eye);
        let k_view = if d.length() > 1e-12 * dist {
            let d = d.normalize();
            let (tw, bw) = (wt / scale, to_world.transform_vector3(sp.bitangent()));
            let b = bw.normalize_or_zero();
            sp.normal_curvature(d.dot(tw), d.dot(b)) / scale
        } else {
            0.0
        };
        curv.push(k_view.abs() * s);
    }
    if elev.is_empty() {
        return Ok(None);
    }
    let key = map_key(scene, &o.material, m);
    Ok(Some(ViewFeatures {
        elevation_deg: percentile(&mut elev, 0.1),
        texels_per_pixel: percentile(&mut tpp, 0.5),
        relief_px: percentile(&mut relief, 0.9),
        sharpness: sharpness(&map, key),
        curvature: percentile(&mut curv, 0.5),
        coverage_px: (hi - lo).max_element().max(1.0),
    }))
}

/// The features of the first object of `scene` that has them (a sweep
/// scene's view: its object with relief).
pub fn first_view_features(scene: &LoadedScene) -> Result<Option<ViewFeatures>, AutoError> {
    for i in 0..scene.desc.objects.len() {
        if let Some(f) = view_features(scene, i)? {
            return Ok(Some(f));
        }
    }
    Ok(None)
}

/// One measured view of a setting.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProfilePoint {
    /// The sweep row's truth key (scene, view, size, height scale).
    pub view: String,
    /// The view's features.
    pub features: ViewFeatures,
    /// The measured cost, ms (the profile's [`Profile::cost`] figure).
    pub cost_ms: f64,
    /// The measured p99 screen error, pixels; `None`: a hit/miss
    /// disagreement (counted as [`DISAGREEMENT_PX`]).
    pub p99_px: Option<f64>,
}

/// A candidate: a registered technique with its tunables, and its measured
/// views.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Setting {
    /// Registered technique name.
    pub technique: String,
    /// Tunables set on top of the technique's defaults (empty: defaults).
    pub params: BTreeMap<String, serde_json::Value>,
    /// The sweep preset it ran as, if any.
    #[serde(default)]
    pub preset: Option<String>,
    /// Its measured views.
    pub points: Vec<ProfilePoint>,
}

impl Setting {
    /// `technique` or `technique(a=1, b=2)`.
    pub fn label(&self) -> String {
        if self.params.is_empty() {
            self.technique.clone()
        } else {
            let p: Vec<String> = self
                .params
                .iter()
                .map(|(k, v)| format!("{k}={v}"))
                .collect();
            format!("{}({})", self.technique, p.join(", "))
        }
    }

    /// The tunables as TOML values, as a material's `params` table holds them.
    pub fn toml_params(&self) -> BTreeMap<String, toml::Value> {
        self.params
            .iter()
            .filter_map(|(k, v)| Some((k.clone(), toml_value(v)?)))
            .collect()
    }

    /// Predicted cost (ms: the weighted mean of the nearest views') and p99
    /// screen error (pixels: the worst of theirs) at `f`, and the distance
    /// to the nearest measured view in [`ViewFeatures::coords`].
    pub fn predict(&self, f: &ViewFeatures) -> Prediction {
        self.predict_without(f, None)
    }

    /// [`Setting::predict`] leaving out the measured view `exclude` (the
    /// fit's leave-one-view-out check).
    pub fn predict_without(&self, f: &ViewFeatures, exclude: Option<&str>) -> Prediction {
        let x = f.coords();
        let mut near: Vec<(f64, &ProfilePoint)> = self
            .points
            .iter()
            .filter(|p| exclude != Some(p.view.as_str()))
            .map(|p| {
                let y = p.features.coords();
                let d2: f64 = x.iter().zip(y).map(|(a, b)| (a - b) * (a - b)).sum();
                (d2, p)
            })
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        near.truncate(NEIGHBOURS);
        let (mut sw, mut sc, mut worst, mut best) = (0.0, 0.0, 0.0f64, f64::INFINITY);
        for (d2, p) in &near {
            let wgt = 1.0 / (d2 + 0.05);
            sw += wgt;
            sc += wgt * p.cost_ms.max(1e-6).ln();
            let e = p.p99_px.unwrap_or(DISAGREEMENT_PX);
            worst = worst.max(e);
            best = best.min(e);
        }
        Prediction {
            cost_ms: (sc / sw).exp(),
            p99_px: worst,
            best_px: best,
            nearest: near.first().map_or(f64::INFINITY, |n| n.0.sqrt()),
        }
    }
}

/// A tunable's JSON value as TOML: a boolean, a string or a number (`None`
/// for anything else).
fn toml_value(v: &serde_json::Value) -> Option<toml::Value> {
    Some(match v {
        serde_json::Value::Bool(b) => toml::Value::Boolean(*b),
        serde_json::Value::String(s) => toml::Value::String(s.clone()),
        serde_json::Value::Number(n) => match n.as_i64() {
            Some(i) => toml::Value::Integer(i),
            None => toml::Value::Float(n.as_f64()?),
        },
        _ => return None,
    })
}

/// What the model predicts for one setting at one view.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Cost, ms.
    pub cost_ms: f64,
    /// p99 screen error, pixels.
    pub p99_px: f64,
    /// The best (smallest) p99 of the same nearest views, pixels: whether
    /// any of them met a budget ([`uncertain`]).
    #[serde(default)]
    pub best_px: f64,
    /// Distance to the nearest measured view, coordinate units.
    pub nearest: f64,
}

/// Where a profile came from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ProfileSource {
    /// The sweep file it was fitted on.
    pub sweep: String,
    /// The Vulkan device and driver the sweep ran on.
    pub device: String,
    /// `LP_NUM_THREADS` during the sweep.
    pub lp_num_threads: String,
    /// The commit the sweep measured.
    pub commit: String,
    /// Rows used.
    pub rows: usize,
    /// Distinct views.
    pub views: usize,
}

/// A measured profile: every candidate setting's measured views, and the
/// margin its choice applies.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// Always `asperity-auto-profile`.
    pub format: String,
    /// Format version, 1.
    pub version: u32,
    /// The row figure `cost_ms` holds: `cpu_ms` or `gpu_ms`.
    pub cost: String,
    /// A setting qualifies when its predicted p99 is at most `margin` times
    /// the budget (fitted by `asperity profile`: the largest margin whose
    /// leave-one-view-out choices meet the budget in at least 97 % of the
    /// fitting views).
    pub margin: f64,
    /// Where it came from.
    pub source: ProfileSource,
    /// The candidates.
    pub settings: Vec<Setting>,
    /// The fit's own figures (leave-one-view-out), as `asperity profile`
    /// printed them.
    #[serde(default)]
    pub fit: BTreeMap<String, f64>,
}

impl Profile {
    /// Parses a profile, checking its format.
    pub fn parse(text: &str, name: &str) -> Result<Profile, AutoError> {
        let p: Profile = serde_json::from_str(text)
            .map_err(|e| AutoError(format!("{name}: not an auto profile: {e}")))?;
        if p.format != "asperity-auto-profile" || p.version != 1 {
            return Err(AutoError(format!(
                "{name}: format '{}' version {}; expected asperity-auto-profile version 1",
                p.format, p.version
            )));
        }
        if !(p.margin.is_finite() && p.margin > 0.0) {
            return Err(AutoError(format!(
                "{name}: margin {}: must be > 0",
                p.margin
            )));
        }
        p.check()
            .map_err(|(key, why)| AutoError(format!("{name}: {key}: {why}")))?;
        Ok(p)
    }

    /// Every setting a registered technique with its own tunables at
    /// allowed values, and every measured view usable: at least one per
    /// setting, finite features, a finite cost above 0, a finite p99 of at
    /// least 0 (or none). `Err` is the key and what is allowed.
    fn check(&self) -> Result<(), (String, String)> {
        if self.settings.is_empty() {
            return Err((
                "settings".into(),
                "empty; allowed: at least one setting".into(),
            ));
        }
        for (i, s) in self.settings.iter().enumerate() {
            let key = |k: &str| format!("settings[{i}].{k}");
            if technique::find(&s.technique).is_none() {
                return Err((
                    key("technique"),
                    format!(
                        "unknown technique '{}'; allowed: {}",
                        s.technique,
                        technique::names().join(", ")
                    ),
                ));
            }
            for (k, v) in &s.params {
                let t = toml_value(v).ok_or_else(|| {
                    (
                        key(&format!("params.{k}")),
                        format!("{v}: expected a boolean, a string or a number"),
                    )
                })?;
                technique::check_param(&s.technique, k, &t)
                    .map_err(|why| (key(&format!("params.{k}")), why))?;
            }
            if s.points.is_empty() {
                return Err((
                    key("points"),
                    "empty; allowed: at least one measured view".into(),
                ));
            }
            for (j, pt) in s.points.iter().enumerate() {
                let key = |k: &str| key(&format!("points[{j}].{k}"));
                if !(pt.cost_ms.is_finite() && pt.cost_ms > 0.0) {
                    return Err((
                        key("cost_ms"),
                        format!("{}: allowed a finite number > 0", pt.cost_ms),
                    ));
                }
                if let Some(e) = pt.p99_px
                    && !(e.is_finite() && e >= 0.0)
                {
                    return Err((
                        key("p99_px"),
                        format!("{e}: allowed a finite number >= 0, or null"),
                    ));
                }
                if !raw_features(&pt.features).iter().all(|c| c.is_finite()) {
                    return Err((key("features"), "allowed: finite numbers only".into()));
                }
            }
        }
        Ok(())
    }

    /// Reads a profile file: a regular file of at most [`MAX_PROFILE_BYTES`].
    pub fn load(path: &Path) -> Result<Profile, AutoError> {
        let text = crate::io::read_input_text(path, MAX_PROFILE_BYTES)
            .map_err(|e| AutoError(e.to_string()))?;
        Profile::parse(&text, &path.display().to_string())
    }

    /// The profile built into the library (`assets/profiles/lavapipe.json`).
    pub fn shipped() -> Arc<Profile> {
        static P: OnceLock<Arc<Profile>> = OnceLock::new();
        P.get_or_init(|| {
            Arc::new(
                Profile::parse(SHIPPED, "assets/profiles/lavapipe.json")
                    .expect("the shipped profile parses (tests/auto.rs checks it)"),
            )
        })
        .clone()
    }
}

/// The raw features' names, in [`ViewFeatures::coords`]' order.
const FEATURE_NAMES: [&str; 6] = [
    "elevation_deg",
    "texels_per_pixel",
    "relief_px",
    "sharpness",
    "curvature",
    "coverage_px",
];

fn raw_features(f: &ViewFeatures) -> [f64; 6] {
    [
        f.elevation_deg,
        f.texels_per_pixel,
        f.relief_px,
        f.sharpness,
        f.curvature,
        f.coverage_px,
    ]
}

fn coords_distance(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Which way each feature makes a technique's error grow ([`FEATURE_NAMES`]'
/// order): +1 larger is harder (relief, sharpness, curvature), -1 smaller is
/// harder (grazing elevation, magnified texels), 0 neither (coverage, a
/// frame-size fact). Past the measured range on the easy side the nearest
/// measured views are the conservative ones.
const HARDER: [f64; 6] = [-1.0, -1.0, 1.0, 1.0, 1.0, 0.0];
/// How far past the measured range, in [`ViewFeatures::coords`] units
/// (grid steps), a feature may lie on its hard side before the view is
/// outside the measured region.
pub const RANGE_SLACK: f64 = 0.25;
/// How far the nearest measured view may lie, in multiples of the
/// profile's own spacing ([`Region::spacing`]).
pub const NEAREST_SLACK: f64 = 2.0;

/// The part of feature space a profile measured for some of its settings:
/// each feature's smallest and largest measured coordinate, and the
/// profile's own spacing: the farthest any measured view lies from its
/// nearest other view, in [`ViewFeatures::coords`] units.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Region {
    /// Each coordinate's smallest measured value.
    pub lo: [f64; 6],
    /// Each coordinate's largest measured value.
    pub hi: [f64; 6],
    /// Each raw feature's smallest and largest measured value (messages).
    pub raw: [[f64; 2]; 6],
    /// The farthest nearest-neighbour distance between measured views.
    pub spacing: f64,
    /// The measured views' coordinates, one per distinct view.
    views: Vec<[f64; 6]>,
}

impl Region {
    /// The views `profile` measured for `settings` (indices into its
    /// settings), each distinct view once.
    pub fn of(profile: &Profile, settings: &[usize]) -> Region {
        let mut seen = std::collections::BTreeSet::new();
        let (mut lo, mut hi) = ([f64::INFINITY; 6], [f64::NEG_INFINITY; 6]);
        let mut raw = [[f64::INFINITY, f64::NEG_INFINITY]; 6];
        let mut views = Vec::new();
        for p in settings.iter().flat_map(|&i| &profile.settings[i].points) {
            if !seen.insert(p.view.as_str()) {
                continue;
            }
            let x = p.features.coords();
            for (k, v) in raw_features(&p.features).into_iter().enumerate() {
                lo[k] = lo[k].min(x[k]);
                hi[k] = hi[k].max(x[k]);
                raw[k] = [raw[k][0].min(v), raw[k][1].max(v)];
            }
            views.push(x);
        }
        let spacing = views
            .iter()
            .enumerate()
            .map(|(a, x)| {
                views
                    .iter()
                    .enumerate()
                    .filter(|(b, _)| *b != a)
                    .map(|(_, y)| coords_distance(x, y))
                    .fold(f64::INFINITY, f64::min)
            })
            .filter(|d| d.is_finite())
            .fold(0.0, f64::max);
        Region {
            lo,
            hi,
            raw,
            spacing,
            views,
        }
    }

    /// Why `f` lies outside the region (one phrase): a feature past the
    /// measured range on its hard side by over [`RANGE_SLACK`], or, with
    /// every coordinate clamped into the measured range, the nearest
    /// measured view over [`NEAREST_SLACK`] times the profile's spacing
    /// away; `None` inside.
    pub fn outside(&self, f: &ViewFeatures) -> Option<String> {
        if self.views.is_empty() {
            return None;
        }
        let x = f.coords();
        let raw = raw_features(f);
        for (k, &hard) in HARDER.iter().enumerate() {
            let edge = if hard > 0.0 { self.hi[k] } else { self.lo[k] };
            if hard * (x[k] - edge) > RANGE_SLACK {
                return Some(format!(
                    "{} {:.4} is past the measured {:.4}..{:.4}",
                    FEATURE_NAMES[k], raw[k], self.raw[k][0], self.raw[k][1]
                ));
            }
        }
        let y: [f64; 6] = std::array::from_fn(|k| x[k].clamp(self.lo[k], self.hi[k]));
        let nearest = self
            .views
            .iter()
            .map(|v| coords_distance(&y, v))
            .fold(f64::INFINITY, f64::min);
        (nearest > NEAREST_SLACK * self.spacing).then(|| {
            format!(
                "the nearest measured view is {nearest:.2} grid steps away, over {NEAREST_SLACK} times the profile's spacing of {:.2}",
                self.spacing
            )
        })
    }
}

/// [`choose`], guarded by the profile's measured region: where `f` lies
/// outside it ([`Region::outside`]), the cheapest predicted of the
/// candidates whose error is bounded within `budget_px`, when there is
/// one: by construction ([`technique::TechniqueInfo::bounds_error`]), or on
/// this view by what its levels imply (`implied`: a setting's
/// [`tess::ImpliedBound`] on the object's view, `None` where it has none;
/// every patch that reaches the viewport within the budget); and the
/// one-line reason (`object` names the object in it). Of two or more
/// bounded settings of one technique whose emitted triangles on the view
/// are known (`figures.triangles`), only those with the fewest stay in the
/// ranking ([`fewest_triangles`]).
pub fn choose_guarded(
    profile: &Profile,
    candidates: &[usize],
    f: &ViewFeatures,
    budget_px: f64,
    current: Option<usize>,
    object: &str,
    figures: &mut ViewFigures<'_>,
) -> Option<Guarded> {
    let implied = &mut *figures.implied;
    let choice = choose(profile, candidates, f, budget_px, current)?;
    let Some(why) = Region::of(profile, candidates).outside(f) else {
        return Some(Guarded {
            choice,
            warning: None,
            implied: BTreeMap::new(),
            measured: None,
        });
    };
    let mut on_view = BTreeMap::new();
    let bounded: Vec<usize> = candidates
        .iter()
        .copied()
        .filter(|&i| {
            let s = &profile.settings[i];
            if technique::find(&s.technique).is_some_and(|t| t.bounds_error(&s.params, budget_px)) {
                return true;
            }
            let b = implied(i);
            let within = b.is_some_and(|b| b.patches > 0 && b.max_px <= budget_px);
            if let Some(b) = b {
                on_view.insert(i, b);
            }
            within
        })
        .collect();
    let (bounded, triangles) = fewest_triangles(profile, &bounded, &mut *figures.triangles);
    let Some(b) = choose(profile, &bounded, f, budget_px, current) else {
        let label = profile.settings[choice.setting].label();
        return Some(Guarded {
            choice,
            warning: Some(format!(
                "auto: object {object}: its view lies outside the profile's measured region ({why}) and no candidate bounds its error by construction{}; {label}'s predicted error is an extrapolation",
                implied_over(profile, &on_view)
            )),
            implied: on_view,
            measured: None,
        });
    };
    let pick = b.ranked[0].setting;
    let label = profile.settings[pick].label();
    // Each is bounded within the budget, whatever the neighbours predict.
    let ranked = b
        .ranked
        .into_iter()
        .map(|r| Ranked {
            qualifies: true,
            ..r
        })
        .collect();
    let how = match on_view.get(&pick) {
        Some(v) => format!(
            "whose levels on this view imply an error bound of {:.3} px over its {} patches in view (the error mode's bound at the levels it emits), within p99 {budget_px} px",
            v.max_px, v.patches
        ),
        None => format!("whose error is bounded by construction within p99 {budget_px} px"),
    };
    let fewer = fewer_than(profile, pick, &triangles);
    Some(Guarded {
        choice: Choice {
            setting: pick,
            ranked,
            met: true,
        },
        warning: Some(format!(
            "auto: object {object}: its view lies outside the profile's measured region ({why}); took {label}, {how}{fewer}"
        )),
        implied: on_view,
        measured: None,
    })
}

/// The most candidates auto measures on one object's view ([`measure_choice`]).
pub const MEASURE_CAP: usize = 4;
/// The longest side, pixels, of the frame a candidate is measured at
/// ([`candidate_scene`]): a larger frame is scaled down to it and the
/// measured p99 scaled back up by the same factor.
pub const MEASURE_MAX_SIDE: u32 = 256;
/// A prediction within this factor of the budget is in doubt
/// ([`uncertain`]): the neighbours' p99 of one setting differ by more than
/// that between the grid views around a held-out view
/// (docs/results/auto-refit-38c628a).
pub const NEAR_BUDGET: f64 = 1.25;

/// Measures setting `k` (index into the profile's settings) on the view:
/// its p99 screen error against the exact truth, pixels (`None`: a hit/miss
/// disagreement), or why it could not be measured.
pub type MeasureSetting<'a> = dyn FnMut(usize) -> Result<Option<f64>, String> + 'a;

/// One candidate measured on the view.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Trial {
    /// Index into the profile's settings.
    pub setting: usize,
    /// Its label.
    pub label: String,
    /// The measured p99 screen error, pixels (`None`: a hit/miss disagreement).
    pub p99_px: Option<f64>,
}

/// What measuring decided on one object's view ([`measure_choice`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Measured {
    /// Why the view was measured ([`uncertain`]).
    pub why: String,
    /// The candidates measured, in order.
    pub trials: Vec<Trial>,
    /// The pick after measuring.
    pub setting: usize,
    /// Whether the pick measured within the budget.
    pub met: bool,
    /// Wall time the measuring took, ms.
    pub ms: f64,
    /// A measurement that failed (measuring stopped there; the model's pick
    /// kept).
    pub error: Option<String>,
}

impl Measured {
    /// The one `log` line: `auto: object O: measured N candidates (why):
    /// A 1.2 px, B 0.8 px; took B, within p99 1 px; 840 ms`.
    pub fn line(&self, profile: &Profile, object: &str, budget_px: f64) -> String {
        let label = profile.settings[self.setting].label();
        let how = match (&self.error, self.met) {
            (Some(e), _) => format!("measuring failed ({e}); kept {label}"),
            (None, true) => format!("took {label}, within p99 {budget_px} px"),
            (None, false) => {
                format!(
                    "none within p99 {budget_px} px; took {label}, the most accurate predicted of the rest"
                )
            }
        };
        format!(
            "auto: object {object}: measured {} candidates ({}): {}; {how}; {:.0} ms",
            self.trials.len(),
            self.why,
            self.tried(),
            self.ms
        )
    }

    /// `A 1.2 px, B hit/miss disagreement`: each candidate measured.
    pub fn tried(&self) -> String {
        let v: Vec<String> = self
            .trials
            .iter()
            .map(|t| match t.p99_px {
                Some(e) => format!("{} {e:.3} px", t.label),
                None => format!("{} hit/miss disagreement", t.label),
            })
            .collect();
        v.join(", ")
    }
}

/// Whether ranked candidate `r`, its prediction scaled by `scale`, is in
/// doubt against `budget_px` (margin x budget `limit`): one of its nearest
/// measured views met the budget within [`NEAR_BUDGET`], or its predicted
/// p99 lies within [`NEAR_BUDGET`] of the limit.
fn in_doubt(r: &Ranked, scale: f64, budget_px: f64, limit: f64) -> bool {
    r.predicted.best_px * scale <= NEAR_BUDGET * budget_px
        || r.predicted.p99_px * scale <= NEAR_BUDGET * limit
}

/// Why the profile's prediction for `choice` at `f` is uncertain (one
/// phrase), `None` where it is not: the view lies outside the measured
/// region (`outside`: [`Region::outside`]'s phrase), on a curved base
/// (where the error also depends on where the uv layout's poles and seam
/// sit in the view, which no feature carries), the pick's predicted p99
/// within [`NEAR_BUDGET`] of the limit, or a candidate ranked cheaper in
/// doubt (one of its nearest measured views met the budget, or its
/// predicted p99 is near the limit).
pub fn uncertain(
    profile: &Profile,
    choice: &Choice,
    f: &ViewFeatures,
    budget_px: f64,
    outside: Option<&str>,
) -> Option<String> {
    if let Some(w) = outside {
        return Some(format!("outside the measured region: {w}"));
    }
    if f.curvature > 0.0 {
        return Some(format!("a curved base, curvature {:.4}", f.curvature));
    }
    let limit = profile.margin * budget_px;
    let pos = choice
        .ranked
        .iter()
        .position(|r| r.setting == choice.setting)?;
    let pick = &choice.ranked[pos];
    if pick.predicted.p99_px * NEAR_BUDGET > limit {
        return Some(format!(
            "{}'s predicted p99 {:.3} px is within {NEAR_BUDGET}x of the limit {limit:.3} px or over",
            pick.label, pick.predicted.p99_px
        ));
    }
    let r = choice.ranked[..pos]
        .iter()
        .find(|r| in_doubt(r, 1.0, budget_px, limit))?;
    Some(format!(
        "{}, ranked cheaper, is in doubt: its nearest measured views' p99 {:.3}-{:.3} px",
        r.label,
        r.predicted.best_px,
        r.predicted.p99_px.min(DISAGREEMENT_PX)
    ))
}

/// Measures the candidates of `choice` on the view (`measure`), in
/// ascending predicted cost, and takes the first whose measured p99 meets
/// `budget_px`: those ranked cheaper than the pick that are in doubt, the
/// pick, then, where the pick measured over the budget, dearer ones whose
/// predicted p99 scaled by the worst measured-over-predicted ratio seen at
/// or after the pick still qualifies; at most [`MEASURE_CAP`]. Where none
/// meets it and the pick was measured over, the most accurate predicted of
/// the rest; otherwise the model's pick. `why` is [`uncertain`]'s phrase.
pub fn measure_choice(
    profile: &Profile,
    choice: &Choice,
    budget_px: f64,
    why: String,
    measure: &mut MeasureSetting<'_>,
) -> Measured {
    let start = std::time::Instant::now();
    let limit = profile.margin * budget_px;
    let pos = choice
        .ranked
        .iter()
        .position(|r| r.setting == choice.setting)
        .unwrap_or(0);
    let (mut scale, mut trials, mut error) = (1.0f64, Vec::new(), None);
    let mut met = None;
    for (k, r) in choice.ranked.iter().enumerate() {
        if trials.len() >= MEASURE_CAP {
            break;
        }
        let worth = match k.cmp(&pos) {
            std::cmp::Ordering::Less => in_doubt(r, scale, budget_px, limit),
            std::cmp::Ordering::Equal => true,
            std::cmp::Ordering::Greater => r.predicted.p99_px * scale <= limit,
        };
        if !worth {
            continue;
        }
        let e = match measure(r.setting) {
            Ok(e) => e,
            Err(why) => {
                error = Some(why);
                break;
            }
        };
        trials.push(Trial {
            setting: r.setting,
            label: r.label.clone(),
            p99_px: e,
        });
        if e.is_some_and(|e| e <= budget_px) {
            met = Some(r.setting);
            break;
        }
        if k >= pos && r.predicted.p99_px < DISAGREEMENT_PX {
            let e = e.unwrap_or(DISAGREEMENT_PX);
            scale = scale.max(e / r.predicted.p99_px.max(1e-9));
        }
    }
    let tried = |s: usize| trials.iter().any(|t: &Trial| t.setting == s);
    let setting = match met {
        Some(s) => s,
        None if error.is_none() && tried(choice.setting) => choice
            .ranked
            .iter()
            .filter(|r| !tried(r.setting))
            .min_by(|a, b| a.predicted.p99_px.total_cmp(&b.predicted.p99_px))
            .map_or(choice.setting, |r| r.setting),
        None => choice.setting,
    };
    Measured {
        why,
        trials,
        setting,
        met: met.is_some(),
        ms: start.elapsed().as_secs_f64() * 1e3,
        error,
    }
}

/// [`choose_guarded`], then, where `figures.measure` is given and the
/// prediction is [`uncertain`], [`measure_choice`] over the unguarded
/// ranking: a candidate measured within the budget is taken (and
/// [`Guarded::warning`] is then the measuring's line where nothing met
/// the budget, none otherwise); outside the measured region with nothing
/// measured within it, the guard's pick stands.
pub fn choose_measured(
    profile: &Profile,
    candidates: &[usize],
    f: &ViewFeatures,
    budget_px: f64,
    current: Option<usize>,
    object: &str,
    figures: &mut ViewFigures<'_>,
) -> Option<Guarded> {
    let outside = Region::of(profile, candidates).outside(f);
    let mut g = choose_guarded(profile, candidates, f, budget_px, current, object, figures)?;
    let Some(measure) = figures.measure.as_mut() else {
        return Some(g);
    };
    let model = choose(profile, candidates, f, budget_px, current)?;
    let Some(why) = uncertain(profile, &model, f, budget_px, outside.as_deref()) else {
        return Some(g);
    };
    let m = measure_choice(profile, &model, budget_px, why, &mut **measure);
    let line = m.line(profile, object, budget_px);
    log::info!("{line}");
    if m.met || outside.is_none() {
        g.warning = (!m.met).then_some(line);
        g.choice = Choice {
            setting: m.setting,
            met: m.met,
            ranked: model.ranked,
        };
    }
    g.measured = Some(m);
    Some(g)
}

/// What [`choose_guarded`] asks of the object's view, per candidate (index
/// into the profile's settings): the bound its levels imply
/// ([`implied_bound`]) and the triangles they emit ([`emitted_triangles`]),
/// `None` where it has none.
pub struct ViewFigures<'a> {
    /// The bound a setting's levels imply on the view.
    pub implied: &'a mut dyn FnMut(usize) -> Option<tess::ImpliedBound>,
    /// The triangles a setting's levels emit on the view.
    pub triangles: &'a mut dyn FnMut(usize) -> Option<u64>,
    /// Measures a setting on the view against the exact truth
    /// ([`choose_measured`]); `None`: the profile's prediction alone.
    pub measure: Option<&'a mut MeasureSetting<'a>>,
}

/// `bounded` less, within each technique with two or more settings there
/// whose emitted triangles on the view `triangles` knows, those that emit
/// more than the fewest: the same technique over the same coverage runs
/// the same fragment work, so the one that emits fewer triangles costs no
/// more, an exact comparison where the profile's cost would extrapolate.
/// Also the counts asked for (setting, triangles). Asked only outside the
/// measured region.
pub fn fewest_triangles(
    profile: &Profile,
    bounded: &[usize],
    triangles: &mut dyn FnMut(usize) -> Option<u64>,
) -> (Vec<usize>, BTreeMap<usize, u64>) {
    let mut counts = BTreeMap::new();
    for &i in bounded {
        let t = &profile.settings[i].technique;
        let peers = bounded
            .iter()
            .filter(|&&k| &profile.settings[k].technique == t)
            .count();
        if peers > 1 {
            if let Some(n) = triangles(i) {
                counts.insert(i, n);
            }
        }
    }
    let kept = bounded
        .iter()
        .copied()
        .filter(|&i| {
            let Some(&n) = counts.get(&i) else {
                return true;
            };
            let t = &profile.settings[i].technique;
            counts
                .iter()
                .all(|(&k, &m)| &profile.settings[k].technique != t || m >= n)
        })
        .collect();
    (kept, counts)
}

/// `"; of its technique's bounded settings it emits the fewest triangles on
/// this view (N; B: M)"` where [`fewest_triangles`] counted `pick`'s
/// against others; empty otherwise.
fn fewer_than(profile: &Profile, pick: usize, counts: &BTreeMap<usize, u64>) -> String {
    let Some(n) = counts.get(&pick) else {
        return String::new();
    };
    let others: Vec<String> = counts
        .iter()
        .filter(|&(&k, _)| {
            k != pick && profile.settings[k].technique == profile.settings[pick].technique
        })
        .map(|(&k, m)| format!("{}: {m}", profile.settings[k].label()))
        .collect();
    if others.is_empty() {
        return String::new();
    }
    format!(
        "; of its technique's bounded settings it emits the fewest triangles on this view ({n}; {})",
        others.join(", ")
    )
}

/// What [`choose_guarded`] decided.
#[derive(Clone, Debug, PartialEq)]
pub struct Guarded {
    /// The choice.
    pub choice: Choice,
    /// The one-line warning where the view lies outside the measured region.
    pub warning: Option<String>,
    /// Outside it, the bound each candidate's levels imply on the view
    /// (index into the profile's settings), where it has one.
    pub implied: BTreeMap<usize, tess::ImpliedBound>,
    /// What measuring found, where the view was measured ([`choose_measured`]).
    pub measured: Option<Measured>,
}

/// `" or on this view (A's levels imply 2.1 px, ...)"`: the candidates
/// whose levels imply a bound on this view over the budget; empty where
/// none has one.
fn implied_over(profile: &Profile, on_view: &BTreeMap<usize, tess::ImpliedBound>) -> String {
    if on_view.is_empty() {
        return String::new();
    }
    let v: Vec<String> = on_view
        .iter()
        .map(|(&i, b)| {
            format!(
                "{}'s levels imply {:.3} px",
                profile.settings[i].label(),
                b.max_px
            )
        })
        .collect();
    format!(" or on this view ({})", v.join(", "))
}

/// What setting `s`'s levels imply on object `index`'s view of `scene`
/// ([`tess::implied_bound`]) against `budget_px`: `None` for a setting
/// without tessellation stages, in a mode or on a base that has no such
/// bound, or whose material has no height map. Factors clamp at 64, the
/// least `maxTessellationGenerationLevel` Vulkan allows.
pub fn implied_bound(
    scene: &LoadedScene,
    index: usize,
    s: &Setting,
    budget_px: f64,
) -> Option<tess::ImpliedBound> {
    let v = TessOnView::of(scene, index, s)?;
    tess::implied_bound(
        &v.params,
        &v.object.surface,
        v.density,
        &v.map,
        &v.material,
        &tess::object_model_view(&v.camera, v.object),
        &v.camera,
        v.object.transform.scale.unwrap_or(1.0),
        MAX_LEVEL,
        budget_px,
    )
    .ok()?
}

/// The triangles setting `s`'s levels emit on object `index`'s view of
/// `scene` over the patches that reach the viewport
/// ([`tess::triangles_in_view`]: the error mode's levels at its
/// `max_error_px`, another factor mode's as [`implied_bound`] lays them
/// out), clamped at 64; `None` where [`implied_bound`] has no view or the
/// spacing is fractional.
pub fn emitted_triangles(scene: &LoadedScene, index: usize, s: &Setting) -> Option<u64> {
    let v = TessOnView::of(scene, index, s)?;
    let o = v.object;
    let error = if technique::tess_modes().get(v.params.mode) == Some(&"error") {
        Some(tess::error_table_for(&o.surface, v.density, &v.map, &v.material).ok()?)
    } else {
        None
    };
    let view = tess::ErrorView::of(&v.camera, o, &v.material, v.params.max_error_world);
    tess::triangles_in_view(
        &v.params,
        error.as_ref().map(|t| (t, view)),
        &o.surface,
        v.density,
        &v.material,
        &tess::object_model_view(&v.camera, o),
        &v.camera,
        MAX_LEVEL,
    )
    .ok()?
}

/// The level factors clamp at in [`implied_bound`] and
/// [`emitted_triangles`]: 64, the least `maxTessellationGenerationLevel`
/// Vulkan allows.
const MAX_LEVEL: u32 = 64;

/// A tessellated setting on triangle patches on one object's view: what
/// the CPU twin reads.
struct TessOnView<'a> {
    object: &'a ObjectDesc,
    material: MaterialDesc,
    params: tess::FactorParams,
    map: HeightMap,
    density: [u32; 2],
    camera: crate::scene::camera::Camera,
}

impl<'a> TessOnView<'a> {
    /// Setting `s` on object `index` of `scene`; `None` for a setting
    /// without tessellation stages or on quad patches, or a material
    /// without a height map.
    fn of(scene: &'a LoadedScene, index: usize, s: &Setting) -> Option<TessOnView<'a>> {
        let t = technique::find(&s.technique)?;
        t.stages.tess_control?;
        let object = &scene.desc.objects[index];
        let material = with_setting(scene.desc.materials.get(&object.material)?, s);
        let tunables = technique::ResolvedTunables::resolve(t, &object.material, &material).ok()?;
        if t.quad_patches(&tunables) {
            return None;
        }
        let map =
            crate::scene::maps::material_height(scene, &object.material, &material).ok()??;
        let size = (map.width(), map.height());
        Some(TessOnView {
            object,
            params: tess::FactorParams::of(&tunables, size),
            density: tess::base_density(t, &tunables, object, Some(size)),
            camera: crate::scene::camera(&scene.desc),
            material,
            map,
        })
    }
}

/// Material `m` drawn with setting `s`: its technique, and its tunables
/// over the material's own for that technique.
fn with_setting(m: &MaterialDesc, s: &Setting) -> MaterialDesc {
    let mut m = m.clone();
    m.technique = s.technique.clone();
    let p = m.params.entry(s.technique.clone()).or_default();
    for (k, v) in s.toml_params() {
        p.insert(k, v);
    }
    m.auto = None;
    m
}

/// One candidate as ranked for a view.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Ranked {
    /// [`Setting::label`].
    pub label: String,
    /// Index into the profile's settings.
    pub setting: usize,
    /// The prediction.
    pub predicted: Prediction,
    /// Whether it qualifies (predicted p99 within margin x budget; outside
    /// the measured region, [`choose_guarded`]'s candidates are each
    /// bounded within the budget and qualify).
    pub qualifies: bool,
}

/// The choice for one view.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Choice {
    /// The chosen setting's index into the profile's settings.
    pub setting: usize,
    /// Every candidate, cheapest predicted first.
    pub ranked: Vec<Ranked>,
    /// Whether the chosen one qualifies (false: nothing did, the most
    /// accurate was taken).
    pub met: bool,
}

/// Picks among `candidates` (indices into `profile.settings`) at `f` for a
/// p99 budget of `budget_px`: the cheapest predicted whose predicted p99 is
/// within `profile.margin * budget_px`, else the most accurate predicted.
/// `current` (a viewer's last choice) keeps its place unless it stops
/// qualifying or another qualifying candidate is predicted at least 15 %
/// cheaper: the hysteresis that stops a moving camera's choice flickering.
pub fn choose(
    profile: &Profile,
    candidates: &[usize],
    f: &ViewFeatures,
    budget_px: f64,
    current: Option<usize>,
) -> Option<Choice> {
    choose_with(
        profile,
        candidates,
        f,
        budget_px,
        profile.margin,
        current,
        None,
    )
}

/// [`choose`] at a given margin, leaving out the measured view `exclude`.
pub fn choose_with(
    profile: &Profile,
    candidates: &[usize],
    f: &ViewFeatures,
    budget_px: f64,
    margin: f64,
    current: Option<usize>,
    exclude: Option<&str>,
) -> Option<Choice> {
    let limit = margin * budget_px;
    let mut ranked: Vec<Ranked> = candidates
        .iter()
        .map(|&i| {
            let s = &profile.settings[i];
            let predicted = s.predict_without(f, exclude);
            Ranked {
                label: s.label(),
                setting: i,
                predicted,
                qualifies: predicted.p99_px <= limit,
            }
        })
        .collect();
    ranked.sort_by(|a, b| {
        a.predicted
            .cost_ms
            .total_cmp(&b.predicted.cost_ms)
            .then(a.label.cmp(&b.label))
    });
    let best = ranked.iter().find(|r| r.qualifies);
    let pick = match best {
        Some(b) => {
            let keep = current.and_then(|c| ranked.iter().find(|r| r.setting == c));
            match keep {
                Some(k) if k.qualifies && b.predicted.cost_ms > 0.85 * k.predicted.cost_ms => {
                    k.setting
                }
                _ => b.setting,
            }
        }
        None => {
            ranked
                .iter()
                .min_by(|a, b| a.predicted.p99_px.total_cmp(&b.predicted.p99_px))?
                .setting
        }
    };
    Some(Choice {
        setting: pick,
        met: best.is_some(),
        ranked,
    })
}

/// What auto decided for one object, for `--explain` and the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Decision {
    /// The object's index in the scene.
    pub index: usize,
    /// The object's name (or `objects[i]`).
    pub object: String,
    /// Its material as written.
    pub material: String,
    /// The material it draws with after the choice (the same, or
    /// `MATERIAL@OBJECT` when objects sharing it chose differently).
    pub drawn_as: String,
    /// The budget, pixels.
    pub budget_px: f64,
    /// The profile's margin.
    pub margin: f64,
    /// Where the profile came from (`shipped` or its path).
    pub profile: String,
    /// The features (`None`: nothing of the object is visible, or it has
    /// no relief; the cheapest candidate is taken).
    pub features: Option<ViewFeatures>,
    /// The choice's label.
    pub chosen: String,
    /// The choice's index into the profile's settings (what
    /// [`resolve`]'s `current` takes back, for hysteresis).
    pub setting: usize,
    /// The chosen technique.
    pub technique: String,
    /// Whether it was predicted to meet the budget.
    pub met: bool,
    /// The candidates, cheapest predicted first (empty without features).
    pub ranked: Vec<Ranked>,
    /// Candidates the profile has no data for, or whose maps the material
    /// lacks.
    pub skipped: Vec<String>,
    /// Where the view lies outside the profile's measured region: the
    /// one-line warning saying so and what was taken ([`choose_guarded`]).
    pub guard: Option<String>,
    /// Outside the measured region, the error bound each tessellated
    /// candidate's levels imply on the view (its label), where it has one
    /// ([`tess::implied_bound`]).
    pub implied: Vec<(String, tess::ImpliedBound)>,
    /// Where the prediction was uncertain and a measurer was given: the
    /// candidates measured against the exact truth ([`choose_measured`]).
    pub measured: Option<Measured>,
}

impl Decision {
    /// `--explain`'s lines for this object.
    pub fn explain(&self, top: usize) -> Vec<String> {
        let mut v = vec![format!(
            "auto {} (material {}): budget p99 {} px x margin {:.2}, profile {}",
            self.object, self.material, self.budget_px, self.margin, self.profile
        )];
        match &self.features {
            Some(f) => v.push(format!("  features: {}", f.describe())),
            None => v.push("  features: none (nothing visible or no relief)".into()),
        }
        for r in self.ranked.iter().take(top) {
            let p99 = if r.predicted.p99_px >= DISAGREEMENT_PX {
                "hit/miss disagreement".to_string()
            } else {
                format!("{:.3} px", r.predicted.p99_px)
            };
            v.push(format!(
                "  {} {:<44} predicted {:>8.3} ms  p99 {p99}{}",
                if r.label == self.chosen { "*" } else { " " },
                r.label,
                r.predicted.cost_ms,
                if r.qualifies { "" } else { "  (over budget)" }
            ));
        }
        if self.ranked.len() > top {
            v.push(format!(
                "    ... {} more candidates",
                self.ranked.len() - top
            ));
        }
        if !self.skipped.is_empty() {
            v.push(format!("  not candidates: {}", self.skipped.join(", ")));
        }
        for (label, b) in &self.implied {
            v.push(format!(
                "  implied on this view: {label}: {:.3} px at most over {} patches in view ({} over the budget)",
                b.max_px, b.patches, b.over
            ));
        }
        if let Some(g) = &self.guard {
            v.push(format!("  guard: {g}"));
        }
        if let Some(m) = &self.measured {
            v.push(format!(
                "  measured ({}): {}; {:.0} ms",
                m.why,
                m.tried(),
                m.ms
            ));
        }
        v.push(format!(
            "  chosen: {}{}",
            self.chosen,
            if self.met {
                String::new()
            } else {
                " (no candidate is predicted within budget: the most accurate)".into()
            }
        ));
        v
    }

    /// The one-line warning: the view outside the profile's measured
    /// region ([`Decision::guard`]), or nothing predicted within budget.
    pub fn warning(&self) -> Option<String> {
        if let Some(g) = &self.guard {
            return Some(g.clone());
        }
        (!self.met && self.features.is_some()).then(|| {
            format!(
                "auto: object {}: no candidate is predicted within p99 {} px; using the most accurate, {}",
                self.object, self.budget_px, self.chosen
            )
        })
    }
}

/// Whether any material of `scene` that an object draws says `technique = "auto"`.
pub fn has_auto(scene: &LoadedScene) -> bool {
    scene.desc.objects.iter().any(|o| {
        scene
            .desc
            .materials
            .get(&o.material)
            .is_some_and(|m| m.technique == AUTO)
    })
}

/// Whether technique `t` can draw material `m`: every map it consumes has a
/// source (a height map or generator for height and displacement; a
/// normal map or a height map to derive one from).
fn fits(t: &technique::TechniqueInfo, m: &MaterialDesc, has_height: bool) -> bool {
    t.maps.iter().all(|k| match k {
        MapKind::Height | MapKind::Displacement => has_height,
        MapKind::Normal => has_height || m.normal_map.is_some(),
    })
}

/// The settings of `profile` that may draw material `m`: registered,
/// fitting its maps, in its `candidates` list when it has one; and the
/// labels skipped, with why.
pub fn candidates(
    profile: &Profile,
    auto: &AutoDesc,
    m: &MaterialDesc,
    has_height: bool,
) -> (Vec<usize>, Vec<String>) {
    let mut ok = vec![];
    let mut skipped = vec![];
    for (i, s) in profile.settings.iter().enumerate() {
        if let Some(list) = &auto.candidates
            && !list.contains(&s.technique)
        {
            continue;
        }
        match technique::find(&s.technique) {
            None => skipped.push(format!("{} (not registered)", s.label())),
            Some(t) if !fits(t, m, has_height) => {
                skipped.push(format!("{} (needs a map the material lacks)", s.label()))
            }
            Some(_) => ok.push(i),
        }
    }
    if let Some(list) = &auto.candidates {
        for t in list {
            if !profile.settings.iter().any(|s| &s.technique == t) {
                skipped.push(format!("{t} (not in the profile)"));
            }
        }
    }
    (ok, skipped)
}

/// A scene with every auto material resolved, and what was decided.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The scene as drawn: no material says `auto`.
    pub scene: LoadedScene,
    /// One decision per object drawn with an auto material.
    pub decisions: Vec<Decision>,
}

/// The profile a material's auto settings name, or the shipped one.
fn profile_of(scene: &LoadedScene, auto: &AutoDesc) -> Result<(Arc<Profile>, String), AutoError> {
    match &auto.profile {
        None => Ok((
            Profile::shipped(),
            "shipped (assets/profiles/lavapipe.json)".into(),
        )),
        Some(p) => {
            let path = scene.resolve(p);
            Ok((Arc::new(Profile::load(&path)?), path.display().to_string()))
        }
    }
}

/// The decision for auto object `index` of `scene` and the setting it
/// draws with ([`resolve_measured`]).
fn decide(
    scene: &LoadedScene,
    i: usize,
    current: Option<usize>,
    measure: Option<&mut MeasureFn<'_>>,
) -> Result<(Decision, Setting), AutoError> {
    let o = &scene.desc.objects[i];
    let m = &scene.desc.materials[&o.material];
    let auto = m.auto.clone().unwrap_or_default();
    let key = |k: &str| format!("materials.{}.auto.{k}", o.material);
    let (profile, profile_name) =
        profile_of(scene, &auto).map_err(|e| AutoError(format!("{}: {e}", key("profile"))))?;
    let has_height = crate::scene::maps::material_height_shape(scene, &o.material, m)
        .map_err(|e| AutoError(e.to_string()))?
        .is_some();
    let (cands, skipped) = candidates(&profile, &auto, m, has_height);
    if cands.is_empty() {
        return Err(AutoError(format!(
            "{}: no candidate the profile {} measured can draw this material{}",
            key("candidates"),
            profile_name,
            if skipped.is_empty() {
                String::new()
            } else {
                format!(" ({})", skipped.join("; "))
            }
        )));
    }
    let budget = auto.max_error_px.unwrap_or(1.0);
    let features = view_features(scene, i)?;
    let object = o.name.clone().unwrap_or_else(|| format!("objects[{i}]"));
    let settings = &profile.settings;
    let mut by_setting = measure.map(|f| {
        move |k: usize| {
            let (c, factor) = candidate_scene(scene, i, &settings[k]);
            f(&c).map(|e| e.map(|e| e * factor))
        }
    });
    let (setting, met, ranked, guard, implied, measured) = match &features {
        Some(f) => {
            let g = choose_measured(
                &profile,
                &cands,
                f,
                budget,
                current,
                &object,
                &mut ViewFigures {
                    implied: &mut |k| implied_bound(scene, i, &profile.settings[k], budget),
                    triangles: &mut |k| emitted_triangles(scene, i, &profile.settings[k]),
                    measure: by_setting.as_mut().map(|f| f as &mut MeasureSetting<'_>),
                },
            )
            .expect("candidates is not empty");
            let implied = g
                .implied
                .iter()
                .map(|(&k, b)| (profile.settings[k].label(), *b))
                .collect();
            let c = g.choice;
            (c.setting, c.met, c.ranked, g.warning, implied, g.measured)
        }
        // Nothing to get wrong: the cheapest candidate anywhere.
        None => {
            let cheapest = cands
                .iter()
                .copied()
                .min_by(|&a, &b| {
                    let mean = |s: &Setting| {
                        s.points.iter().map(|p| p.cost_ms.ln()).sum::<f64>()
                            / s.points.len().max(1) as f64
                    };
                    mean(&profile.settings[a]).total_cmp(&mean(&profile.settings[b]))
                })
                .expect("candidates is not empty");
            (cheapest, true, vec![], None, vec![], None)
        }
    };
    let s = profile.settings[setting].clone();
    let d = Decision {
        index: i,
        object,
        material: o.material.clone(),
        drawn_as: o.material.clone(),
        budget_px: budget,
        margin: profile.margin,
        profile: profile_name,
        features,
        chosen: s.label(),
        setting,
        technique: s.technique.clone(),
        met,
        ranked,
        skipped,
        guard,
        implied,
        measured,
    };
    Ok((d, s))
}

/// Measures a candidate scene ([`candidate_scene`]: one object drawn with
/// one setting, the frame at most [`MEASURE_MAX_SIDE`]) against the exact
/// truth: its p99 screen error, pixels, at that frame (`None`: a hit/miss
/// disagreement), or why it could not. The accuracy layer supplies it
/// (`accuracy::auto_measurer`): this layer has no truth tracer.
pub type MeasureFn<'a> = dyn FnMut(&LoadedScene) -> Result<Option<f64>, String> + 'a;

/// Object `index` of `scene` alone, drawn with setting `s`, at a frame
/// whose longest side is at most [`MEASURE_MAX_SIDE`]; and the factor from
/// that frame's pixels to the scene's (1 or more).
pub fn candidate_scene(scene: &LoadedScene, index: usize, s: &Setting) -> (LoadedScene, f64) {
    let mut c = scene.clone();
    let object = c.desc.objects[index].clone();
    let name = object.material.clone();
    c.desc.objects = vec![object];
    c.desc.materials.retain(|k, _| *k == name);
    if let Some(m) = c.desc.materials.get_mut(&name) {
        *m = with_setting(m, s);
    }
    let [w, h] = c.desc.image.size;
    let long = w.max(h).max(1);
    if long <= MEASURE_MAX_SIDE {
        return (c, 1.0);
    }
    let k = MEASURE_MAX_SIDE as f64 / long as f64;
    let side = |v: u32| ((v as f64 * k).round() as u32).max(1);
    c.desc.image.size = [side(w), side(h)];
    let now = c.desc.image.size[0].max(c.desc.image.size[1]);
    (c, long as f64 / now as f64)
}

/// Resolves every auto material of `scene` (see the module docs); `current`
/// holds a viewer's previous choice per object index, for hysteresis.
pub fn resolve(
    scene: &LoadedScene,
    current: &BTreeMap<usize, usize>,
) -> Result<Resolved, AutoError> {
    resolve_measured(scene, current, None)
}

/// [`resolve`], measuring where the prediction is uncertain
/// ([`choose_measured`]) with `measure` on each candidate's scene
/// ([`candidate_scene`]), unless the material says `auto.measure = false`.
pub fn resolve_measured(
    scene: &LoadedScene,
    current: &BTreeMap<usize, usize>,
    mut measure: Option<&mut MeasureFn<'_>>,
) -> Result<Resolved, AutoError> {
    let mut out = scene.clone();
    let mut decisions = vec![];
    // Per auto material: the (technique, params) each of its objects chose.
    let mut chosen: BTreeMap<String, Vec<(usize, Setting)>> = BTreeMap::new();
    for (i, o) in scene.desc.objects.iter().enumerate() {
        let Some(m) = scene.desc.materials.get(&o.material) else {
            continue;
        };
        if m.technique != AUTO {
            continue;
        }
        let measure = match &mut measure {
            Some(f) if m.auto.as_ref().and_then(|a| a.measure) != Some(false) => Some(&mut **f),
            _ => None,
        };
        let d = decide(scene, i, current.get(&i).copied(), measure)?;
        let s = d.1;
        decisions.push(d.0);
        chosen.entry(o.material.clone()).or_default().push((i, s));
    }
    for (name, picks) in &chosen {
        let base = scene.desc.materials[name].clone();
        let apply = |m: &mut MaterialDesc, s: &Setting| *m = with_setting(m, s);
        let all_same = picks
            .iter()
            .all(|(_, s)| s.technique == picks[0].1.technique && s.params == picks[0].1.params);
        if all_same {
            let m = out
                .desc
                .materials
                .get_mut(name)
                .expect("the material exists");
            apply(m, &picks[0].1);
            continue;
        }
        // Objects sharing the material chose differently: one copy each.
        out.desc.materials.remove(name);
        for (i, s) in picks {
            let o = &mut out.desc.objects[*i];
            let copy = format!("{name}@{}", o.name.clone().unwrap_or_else(|| i.to_string()));
            let mut m = base.clone();
            apply(&mut m, s);
            o.material = copy.clone();
            out.memory.copy_material(name, &copy);
            out.desc.materials.insert(copy.clone(), m);
            for dec in decisions.iter_mut().filter(|x| x.index == *i) {
                dec.drawn_as = copy.clone();
            }
        }
    }
    Ok(Resolved {
        scene: out,
        decisions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(elevation: f64) -> ViewFeatures {
        ViewFeatures {
            elevation_deg: elevation,
            texels_per_pixel: 1.0,
            relief_px: 4.0,
            sharpness: 0.1,
            curvature: 0.0,
            coverage_px: 200.0,
        }
    }

    /// A setting measured at 20 and 60 degrees: (cost, p99) at each.
    fn setting(name: &str, at20: (f64, f64), at60: (f64, f64)) -> Setting {
        Setting {
            technique: name.into(),
            params: BTreeMap::new(),
            preset: None,
            points: vec![
                ProfilePoint {
                    view: "v20".into(),
                    features: f(20.0),
                    cost_ms: at20.0,
                    p99_px: Some(at20.1),
                },
                ProfilePoint {
                    view: "v60".into(),
                    features: f(60.0),
                    cost_ms: at60.0,
                    p99_px: Some(at60.1),
                },
            ],
        }
    }

    fn profile() -> Profile {
        Profile {
            format: "asperity-auto-profile".into(),
            version: 1,
            cost: "cpu_ms".into(),
            margin: 1.0,
            source: ProfileSource::default(),
            settings: vec![
                setting("cheap", (1.0, 5.0), (1.0, 0.4)),
                setting("middle", (2.0, 0.8), (2.0, 0.1)),
                setting("dear", (4.0, 0.1), (4.0, 0.01)),
            ],
            fit: BTreeMap::new(),
        }
    }

    #[test]
    fn the_cheapest_within_budget_else_the_most_accurate() {
        let p = profile();
        let all = [0, 1, 2];
        // Both views are among the nearest: the worst of them decides.
        let c = choose(&p, &all, &f(60.0), 1.0, None).unwrap();
        assert_eq!(p.settings[c.setting].technique, "middle");
        assert!(c.met);
        let c = choose(&p, &all, &f(60.0), 0.2, None).unwrap();
        assert_eq!(p.settings[c.setting].technique, "dear");
        let c = choose(&p, &all, &f(60.0), 0.05, None).unwrap();
        assert!(!c.met);
        assert_eq!(p.settings[c.setting].technique, "dear", "the most accurate");
        // Cost is the weighted mean in log space: 2 ms at either view.
        let pr = p.settings[1].predict(&f(40.0));
        assert!((pr.cost_ms - 2.0).abs() < 1e-9, "{pr:?}");
        assert_eq!(pr.p99_px, 0.8, "the worst of the nearest views");
        // Leaving a view out predicts from the others alone.
        let pr = p.settings[1].predict_without(&f(60.0), Some("v20"));
        assert_eq!(pr.p99_px, 0.1);
    }

    #[test]
    fn hysteresis_keeps_a_qualifying_choice_unless_another_is_15_percent_cheaper() {
        let mut p = profile();
        // "middle2" qualifies too, 10 % cheaper than "middle".
        p.settings.push(setting("middle2", (1.8, 0.5), (1.8, 0.05)));
        let all = [0, 1, 2, 3];
        let fresh = choose(&p, &all, &f(60.0), 1.0, None).unwrap();
        assert_eq!(p.settings[fresh.setting].technique, "middle2");
        let kept = choose(&p, &all, &f(60.0), 1.0, Some(1)).unwrap();
        assert_eq!(
            p.settings[kept.setting].technique, "middle",
            "within 15 %: kept"
        );
        // A current choice that no longer qualifies is dropped.
        let dropped = choose(&p, &all, &f(60.0), 0.2, Some(1)).unwrap();
        assert_ne!(p.settings[dropped.setting].technique, "middle");
        // "dear" is 2.2x "middle2": a current "dear" gives way.
        let moved = choose(&p, &all, &f(60.0), 1.0, Some(2)).unwrap();
        assert_eq!(p.settings[moved.setting].technique, "middle2");
    }

    /// A registered technique's name found by what the guard reads of it
    /// (src/render/ names no technique: `tests/plan.rs`).
    fn named(pred: impl Fn(&crate::technique::TechniqueInfo) -> bool) -> &'static str {
        let t = crate::technique::REGISTRY.iter().find(|t| pred(t));
        t.expect("a registered technique").name
    }

    /// The exact search (bounded by construction at its default cap).
    fn exact() -> &'static str {
        named(|t| matches!(t.error_bound, crate::technique::ErrorBound::Exact { .. }))
    }

    /// The tessellated technique whose error mode is bounded.
    fn tessellated() -> &'static str {
        named(|t| {
            t.stages.tess_control.is_some()
                && matches!(
                    t.error_bound,
                    crate::technique::ErrorBound::Within {
                        choice: Some(_),
                        ..
                    }
                )
        })
    }

    /// A fragment march with no error bound.
    fn unbounded() -> &'static str {
        named(|t| {
            t.stages.tess_control.is_none()
                && t.view_dependent
                && matches!(t.error_bound, crate::technique::ErrorBound::None)
        })
    }

    /// Outside the profile's measured views the guard takes the cheapest
    /// candidate whose error is bounded within the budget: by construction
    /// (maxmip), or on this view by the bound its levels imply (the closure
    /// stands for [`implied_bound`]). Within the budget the cheaper
    /// tessellation qualifies and the line gives its figure; over it, or
    /// without one, it does not. Inside the region no bound is asked for.
    #[test]
    fn outside_the_profile_a_candidate_whose_levels_imply_a_bound_within_budget_qualifies() {
        let mut p = profile();
        p.settings = vec![
            setting(unbounded(), (1.0, 0.5), (1.0, 0.5)),
            setting(tessellated(), (2.0, 0.5), (2.0, 0.5)),
            setting(exact(), (4.0, 0.0), (4.0, 0.0)),
        ];
        let all = [0, 1, 2];
        // Four times sharper than any measured view: outside.
        let outside = ViewFeatures {
            sharpness: 0.4,
            ..f(40.0)
        };
        let bound = |max_px: f64| tess::ImpliedBound {
            max_px,
            patches: 12,
            over: u64::from(max_px > 1.0),
        };
        let mut asked = vec![];
        let g = guarded(&p, &all, &outside, &mut |i| {
            asked.push(i);
            (i == 1).then(|| bound(0.5))
        });
        assert_eq!(asked, [0, 1], "maxmip is bounded by construction");
        assert_eq!(g.choice.setting, 1, "{g:?}");
        // Ranked: the bounded ones, each qualifying whatever the neighbours say.
        let ranked: Vec<(usize, bool)> = g
            .choice
            .ranked
            .iter()
            .map(|r| (r.setting, r.qualifies))
            .collect();
        assert_eq!(ranked, [(1, true), (2, true)]);
        let w = g.warning.unwrap();
        assert!(
            w.contains("took tess-displacement, whose levels on this view imply an error bound of 0.500 px over its 12 patches in view"),
            "{w}"
        );
        assert_eq!(g.implied.get(&1), Some(&bound(0.5)));
        for b in [Some(bound(1.5)), None] {
            let g = guarded(&p, &all, &outside, &mut |i| b.filter(|_| i == 1));
            assert_eq!(g.choice.setting, 2, "{b:?}: {g:?}");
            let w = g.warning.unwrap();
            assert!(
                w.contains("took maxmip, whose error is bounded by construction"),
                "{w}"
            );
        }
        let mut asked = 0;
        let g = guarded(&p, &all, &f(40.0), &mut |_| {
            asked += 1;
            None
        });
        assert_eq!((g.choice.setting, g.warning, asked), (0, None, 0));
    }

    /// [`choose_guarded`] at budget 1 px with `implied` and no triangle counts.
    fn guarded(
        p: &Profile,
        all: &[usize],
        f: &ViewFeatures,
        implied: &mut dyn FnMut(usize) -> Option<tess::ImpliedBound>,
    ) -> Guarded {
        let figures = &mut ViewFigures {
            implied,
            triangles: &mut |_| None,
            measure: None,
        };
        choose_guarded(p, all, f, 1.0, None, "o", figures).unwrap()
    }

    /// Outside the measured views, of two bounded settings of one
    /// technique (the screen mode, bounded by its implied bound, and the
    /// error mode, by construction) the one whose levels emit fewer
    /// triangles on the view stays, whichever the profile predicts the
    /// cheaper; other techniques are ranked by the profile as before, and
    /// the counts are asked only of the technique with two bounded settings.
    #[test]
    fn outside_the_profile_the_tess_setting_that_emits_fewer_triangles_wins() {
        let mut p = profile();
        let error = {
            let mut s = setting(tessellated(), (3.0, 0.5), (3.0, 0.5));
            s.params.insert("mode".into(), "error".into());
            s.params.insert("max_error_px".into(), 1.0.into());
            s
        };
        p.settings = vec![
            setting(unbounded(), (1.0, 0.5), (1.0, 0.5)),
            // Predicted the cheaper of the two.
            setting(tessellated(), (2.0, 0.5), (2.0, 0.5)),
            error,
            setting(exact(), (4.0, 0.0), (4.0, 0.0)),
        ];
        let all = [0, 1, 2, 3];
        let outside = ViewFeatures {
            sharpness: 0.4,
            ..f(40.0)
        };
        let within = tess::ImpliedBound {
            max_px: 0.8,
            patches: 12,
            over: 0,
        };
        let pick = |screen: u64, error: u64| {
            let mut asked = vec![];
            let g = choose_guarded(
                &p,
                &all,
                &outside,
                1.0,
                None,
                "o",
                &mut ViewFigures {
                    implied: &mut |i| (i == 1).then_some(within),
                    triangles: &mut |i| {
                        asked.push(i);
                        [None, Some(screen), Some(error), None][i]
                    },
                    measure: None,
                },
            )
            .unwrap();
            let ranked: Vec<usize> = g.choice.ranked.iter().map(|r| r.setting).collect();
            (g.choice.setting, ranked, asked, g.warning.unwrap())
        };
        let (s, ranked, asked, w) = pick(4000, 900);
        assert_eq!((s, ranked, asked), (2, vec![2, 3], vec![1, 2]));
        assert!(
            w.contains("took tess-displacement(max_error_px=1.0, mode=\"error\"), whose error is bounded by construction within p99 1 px; of its technique's bounded settings it emits the fewest triangles on this view (900; tess-displacement: 4000)"),
            "{w}"
        );
        let (s, ranked, _, w) = pick(600, 900);
        assert_eq!((s, ranked), (1, vec![1, 3]));
        assert!(
            w.contains("emits the fewest triangles on this view (600; tess-displacement(max_error_px=1.0, mode=\"error\"): 900)"),
            "{w}"
        );
        // A tie keeps both, ranked by the profile.
        let (s, ranked, _, _) = pick(900, 900);
        assert_eq!((s, ranked), (1, vec![1, 2, 3]));
    }

    #[test]
    fn a_plane_seen_straight_down_has_the_closed_form_features() {
        let text = r#"
[image]
size = [200, 200]
[camera]
kind = "orbit"
elevation_deg = 90
distance = 4.0
fov_deg = 40
[materials.m]
technique = "auto"
height = { kind = "bricks", size = 64, columns = 4, rows = 8, mortar = 0.12, bevel = 0.15 }
height_scale = 0.1
[[objects]]
surface = { kind = "plane", size = [1.0, 1.0] }
material = "m"
"#;
        let scene = crate::scene::desc::SceneDesc::load_str(
            text.to_string(),
            std::path::Path::new("t.toml"),
            std::path::Path::new("."),
            &[],
            &crate::technique::Catalog,
        )
        .unwrap();
        let v = view_features(&scene, 0).unwrap().unwrap();
        // Face-on: 90 degrees less the half-angle the plane subtends.
        let half = (0.5f64 * 2f64.sqrt()).atan2(4.0).to_degrees();
        assert!(
            v.elevation_deg > 90.0 - half && v.elevation_deg < 90.0,
            "{v:?}"
        );
        // A pixel at depth 4: 4 / focal; a texel: 1 / 64.
        let focal = 100.0 / (20f64.to_radians()).tan();
        let tpp = (4.0 / focal) / (1.0 / 64.0);
        assert!((v.texels_per_pixel / tpp - 1.0).abs() < 0.01, "{v:?} {tpp}");
        assert!(
            (v.relief_px / (0.1 * focal / 4.0) - 1.0).abs() < 0.02,
            "{v:?}"
        );
        assert_eq!(v.curvature, 0.0);
        // The plane's side on screen: focal / 4 pixels per world unit.
        assert!((v.coverage_px / (focal / 4.0) - 1.0).abs() < 0.05, "{v:?}");
        assert!(v.sharpness > 0.0);
    }
}
