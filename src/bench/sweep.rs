//! The sweep: a sweep file ([`super::sweep_file`]) expanded into
//! configurations ([`super::config`]).
//!
//! A sweep file (`assets/sweeps/*.toml`) names scenes, the techniques to run
//! on them, parameter grids (`[grid.TECHNIQUE] param = [values]`), peers'
//! presets (both beside each technique's defaults, which always run), and
//! the axes every configuration crosses: view elevations (per
//! scene, for planes), image sizes, height scales (multipliers of each
//! scene's own) and shadows (on only for techniques a `[shadowing]` entry
//! says how to switch on). `[quick]` holds top-level keys that replace the
//! file's own under `--quick`.
//!
//! `techniques = "all"` means whatever [`crate::technique::REGISTRY`] holds,
//! so a new technique joins the sweep without a code change; grids and
//! presets for a technique not registered yet are skipped with a note. A
//! technique named explicitly in `techniques` that is not registered is an
//! error (under `--quick`, a note). Every configuration has a stable key
//! built from its resolved axes, which `--resume` matches.

pub use super::config::{Config, ErrorMetric, Params, Study, elevation_label, num, params_label};
pub use super::sweep_file::{
    ClaimsStudy, ClaimsVariant, Preset, SceneEntry, Selection, SizeStudy, SweepError, SweepFile,
};
use crate::limits::{MAX_IMAGE_SIDE, MAX_TIMED_FRAMES};
use crate::scene::desc::SceneDesc;
use crate::technique;
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

/// The most configurations `--quick` runs; beyond it grid points and the
/// size study are thinned (defaults and presets are kept first).
pub const QUICK_MAX_CONFIGS: usize = 60;

/// The most configurations a sweep may expand to, counted from its lists
/// before any is built (a full sweep of this many would run for days).
pub const MAX_SWEEP_CONFIGS: u64 = 20_000;

/// A loaded, expanded sweep.
#[derive(Debug)]
pub struct Sweep {
    /// The sweep file's path, as given.
    pub file: PathBuf,
    /// Sweep name: the file's `name`, else its stem (`sweep` without one).
    pub name: String,
    /// Whether `--quick` replacements and the [`QUICK_MAX_CONFIGS`] cap were applied.
    pub quick: bool,
    /// Timed frames per configuration (1..=1000,
    /// [`crate::limits::MAX_TIMED_FRAMES`]), after one warm-up frame.
    pub timed_frames: u32,
    /// The error figure the frontier trades against cost.
    pub error_metric: ErrorMetric,
    /// Every configuration, deduplicated by key and grouped by truth key so each ground truth is
    /// computed once.
    pub configs: Vec<Config>,
    /// What was skipped and why (unregistered techniques, thinning).
    pub notes: Vec<String>,
    /// The sweep's presets, in file order.
    pub presets: Vec<Preset>,
    /// The expanded `[crossover]` (`None`: the sweep has none, or
    /// `--quick` skipped it with a note).
    pub crossover: Option<super::crossover::CrossoverPlan>,
    /// The expanded `[auto_check]` (`None`: the sweep has none).
    pub auto_check: Option<super::auto_check::AutoCheckPlan>,
}

/// Largest sweep file, checked before it is read.
pub const MAX_SWEEP_BYTES: u64 = 1 << 20;

impl Sweep {
    /// Reads a sweep file: a regular file of at most [`MAX_SWEEP_BYTES`].
    pub fn load(path: &Path, quick: bool) -> Result<Sweep, SweepError> {
        let file = path.display().to_string();
        let err = |key: &str, message: String| SweepError {
            file: file.clone(),
            key: key.to_string(),
            message,
        };
        let text = crate::io::read_input_text(path, MAX_SWEEP_BYTES)
            .map_err(|e| err("(file)", format!("cannot read: {}", e.fault)))?;
        Sweep::load_str(&text, path, quick).map_err(|(key, message)| err(&key, message))
    }

    /// Parses sweep text; `path` names it and anchors relative scene paths.
    pub fn load_str(text: &str, path: &Path, quick: bool) -> Result<Sweep, (String, String)> {
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ("(syntax)".to_string(), one_line(&e.to_string())))?;
        if quick {
            if let Some(toml::Value::Table(q)) = table.get("quick").cloned() {
                for (k, v) in q {
                    if k == "quick" {
                        return Err(("quick.quick".into(), "cannot nest [quick]".into()));
                    }
                    table.insert(k, v);
                }
            }
        }
        let de = toml::Value::Table(table);
        let sweep: SweepFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            (
                if key == "." { "(top)".into() } else { key },
                one_line(&e.into_inner().to_string()),
            )
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        expand(&sweep, path, base, quick)
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn selected(
    sel: &Option<Selection>,
    exclude: &[String],
    key: &str,
    quick: bool,
    notes: &mut Vec<String>,
) -> Result<Vec<&'static str>, (String, String)> {
    let all = technique::names();
    let names: Vec<&'static str> = match sel {
        None => all.clone(),
        Some(Selection::Word(w)) if w == "all" => all.clone(),
        Some(Selection::Word(w)) => {
            return Err((
                key.into(),
                format!("'{w}': expected \"all\" or a list of technique names"),
            ));
        }
        Some(Selection::List(list)) => {
            let mut out = Vec::new();
            for n in list {
                match technique::find(n) {
                    Some(t) => out.push(t.name),
                    None if quick => notes.push(format!(
                        "{key}: '{n}' is not registered; skipped under --quick"
                    )),
                    None => {
                        return Err((
                            key.into(),
                            format!(
                                "'{n}' is not a registered technique; registered: {}",
                                all.join(", ")
                            ),
                        ));
                    }
                }
            }
            out
        }
    };
    for e in exclude {
        if technique::find(e).is_none() {
            notes.push(format!("exclude: '{e}' is not registered"));
        }
    }
    Ok(names
        .into_iter()
        .filter(|n| !exclude.iter().any(|e| e == n))
        .collect())
}

/// Checks `technique.param = value` against the registry.
fn check(t: &str, param: &str, v: &toml::Value) -> Result<(), String> {
    technique::check_param(t, param, v).map(|_| ())
}

fn grid_points(
    t: &str,
    grid: &BTreeMap<String, Vec<toml::Value>>,
) -> Result<Vec<Params>, (String, String)> {
    // Counted before it is built: the product of the lists.
    let mut count = 1u64;
    for values in grid.values() {
        count = count.saturating_mul(values.len() as u64);
    }
    if count > MAX_SWEEP_CONFIGS {
        let lists = grid
            .iter()
            .map(|(p, v)| format!("{p}: {}", v.len()))
            .collect::<Vec<_>>()
            .join(" x ");
        return Err((
            format!("grid.{t}"),
            format!(
                "{lists} = {count} grid points, over the sweep's limit of {MAX_SWEEP_CONFIGS} configurations; use fewer values"
            ),
        ));
    }
    let mut points: Vec<Params> = vec![vec![]];
    for (param, values) in grid {
        let key = format!("grid.{t}.{param}");
        if values.is_empty() {
            return Err((key, "empty list; give at least one value".into()));
        }
        for v in values {
            check(t, param, v).map_err(|m| (key.clone(), m))?;
        }
        let mut next = Vec::new();
        for p in &points {
            for v in values {
                let mut q = p.clone();
                q.push((param.clone(), v.clone()));
                next.push(q);
            }
        }
        points = next;
    }
    Ok(points)
}

/// A sweep scene as the expansion uses it.
struct SceneInfo {
    name: String,
    path: PathBuf,
    elevations: Vec<Option<f64>>,
    scales: Vec<(String, f64)>,
    skip_presets: Vec<String>,
    /// The orbit camera's distance (`None`: a look-at camera).
    distance: Option<f64>,
}

/// One view a configuration is measured at: a scene at an elevation, a
/// frame size, a height-scale multiplier and a shadow setting.
#[derive(Clone, Copy)]
struct View<'a> {
    scene: &'a SceneInfo,
    elevation: Option<f64>,
    size: [u32; 2],
    height_scale: f64,
    shadows: bool,
}

/// The configuration of `technique` with `params` (or `preset`) at `view`,
/// part of `study`, thinned by `priority`: its `--set` overrides and its
/// key, built from the resolved axes.
fn make(
    view: View,
    technique: &'static str,
    params: Params,
    preset: Option<String>,
    study: Study,
    priority: u8,
) -> Config {
    let View {
        scene: s,
        elevation,
        size,
        height_scale: hs,
        shadows,
    } = view;
    let t = technique;
    let mut params = params;
    params.sort_by(|a, b| a.0.cmp(&b.0));
    let mut overrides = vec![
        format!("technique=\"{t}\""),
        format!("image.size=[{},{}]", size[0], size[1]),
    ];
    if let Some(e) = elevation {
        overrides.push(format!("camera.elevation_deg={}", num(e)));
    }
    if hs != 1.0 {
        for (m, scale) in &s.scales {
            overrides.push(format!("materials.{m}.height_scale={}", scale * hs));
        }
    }
    for (k, v) in &params {
        overrides.push(format!("{t}.{k}={v}"));
    }
    let mut c = Config {
        key: String::new(),
        scene: s.name.clone(),
        scene_path: s.path.clone(),
        elevation_deg: elevation,
        size,
        height_scale_factor: hs,
        shadows,
        technique: t,
        params,
        preset,
        study,
        overrides,
        variant: None,
        priority,
    };
    c.key = format!(
        "{}/{t}/{}",
        c.truth_key(),
        match &c.preset {
            Some(p) => format!("preset={p}"),
            None => c.params_label(),
        }
    );
    c
}

/// A crossover candidate: technique, tunables, and the preset they come from.
type Candidate = (&'static str, Params, Option<String>);

/// `[crossover]` expanded: the plan its report searches, and its configurations.
type ExpandedCrossover = (super::crossover::CrossoverPlan, Vec<Config>);

/// A frame size's error: each side in `1..=MAX_IMAGE_SIDE`.
fn check_frame_size(key: String, size: [u32; 2]) -> Result<(), (String, String)> {
    if size[0] == 0 || size[1] == 0 || size[0] > MAX_IMAGE_SIDE || size[1] > MAX_IMAGE_SIDE {
        return Err((
            key,
            format!(
                "{}x{}: each side must be in 1..={MAX_IMAGE_SIDE}",
                size[0], size[1]
            ),
        ));
    }
    Ok(())
}

/// The crossover's candidates: its grids' points, then its presets by name
/// (each a displacement or a per-pixel technique).
fn crossover_candidates(
    section: &super::crossover::CrossoverSection,
    presets: &[Preset],
    notes: &mut Vec<String>,
) -> Result<Vec<Candidate>, (String, String)> {
    let mut candidates: Vec<Candidate> = Vec::new();
    for (t, grid) in &section.grid {
        let Some(info) = technique::find(t) else {
            notes.push(format!(
                "crossover.grid.{t}: not measured: technique {t} not implemented (not registered)"
            ));
            continue;
        };
        let points =
            grid_points(info.name, grid).map_err(|(k, m)| (format!("crossover.{k}"), m))?;
        candidates.extend(points.into_iter().map(|p| (info.name, p, None)));
    }
    for (i, name) in section.presets.iter().enumerate() {
        let Some(p) = presets.iter().find(|p| &p.name == name) else {
            return Err((
                format!("crossover.presets[{i}]"),
                format!(
                    "'{name}' is not a [[presets]] name; names: {}",
                    presets
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        };
        let Some(info) = technique::find(&p.technique) else {
            continue;
        };
        if super::crossover::family(info).is_none() {
            return Err((
                format!("crossover.presets[{i}]"),
                format!(
                    "preset '{name}' runs {}, neither a displacement nor a per-pixel technique",
                    info.name
                ),
            ));
        }
        let params = p
            .params
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        candidates.push((info.name, params, Some(p.name.clone())));
    }
    Ok(candidates)
}

/// What every crossover scene is expanded against.
struct CrossoverInputs<'a> {
    /// The sweep file's folder, which scene paths are relative to.
    base: &'a Path,
    budget: &'a crate::budget::Budget,
    coverages: &'a [u32],
    candidates: &'a [Candidate],
}

/// One `[crossover]` scene (`crossover.scenes[i]`) expanded: its frame per
/// coverage, each checked against the budget, and every candidate's
/// configuration there (appended to `configs`). `taken` holds the scenes
/// before it, whose names it must not repeat.
fn crossover_scene(
    inputs: &CrossoverInputs,
    i: usize,
    entry: &super::crossover::CrossoverScene,
    taken: &[super::crossover::CrossoverPlanScene],
    configs: &mut Vec<Config>,
) -> Result<super::crossover::CrossoverPlanScene, (String, String)> {
    use super::crossover::{CoverageView, CrossoverPlanScene, screen_extent, size_for};
    let key = format!("crossover.scenes[{i}]");
    let full = inputs.base.join(&entry.path);
    let overrides: Vec<String> = entry
        .elevation
        .map(|e| format!("camera.elevation_deg={}", num(e)))
        .into_iter()
        .collect();
    let loaded = SceneDesc::load(&full, &overrides, &technique::Catalog)
        .map_err(|e| (format!("{key}.path"), e.to_string()))?;
    let name = entry.name.clone().unwrap_or_else(|| {
        full.file_stem()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| format!("crossover{i}"))
    });
    if taken.iter().any(|s| s.name == name) {
        return Err((
            format!("{key}.name"),
            format!("duplicate crossover scene name '{name}'"),
        ));
    }
    let Some(extent) = screen_extent(&loaded) else {
        return Err((
            format!("{key}.path"),
            "no object projects in front of the camera: nothing to cover".into(),
        ));
    };
    let info = SceneInfo {
        name: name.clone(),
        path: full.clone(),
        elevations: vec![entry.elevation],
        scales: Vec::new(),
        skip_presets: Vec::new(),
        distance: None,
    };
    let mut views = Vec::new();
    for &coverage in inputs.coverages {
        let size = size_for(loaded.desc.image.size, extent, coverage);
        if size[0] > MAX_IMAGE_SIDE || size[1] > MAX_IMAGE_SIDE {
            return Err((
                key.clone(),
                format!(
                    "coverage {coverage} px needs a {}x{} frame (the object is {extent:.0} px long in the scene's {}x{}); each side must be at most {MAX_IMAGE_SIDE}",
                    size[0], size[1], loaded.desc.image.size[0], loaded.desc.image.size[1]
                ),
            ));
        }
        let mut at = loaded.clone();
        at.desc.image.size = size;
        crate::budget::Estimate::for_scene(&at, crate::budget::Work::MEASURE)
            .map_err(|e| e.to_string())
            .and_then(|e| e.check(inputs.budget, &full).map_err(|e| e.to_string()))
            .map_err(|m| (format!("{key} at coverage {coverage}"), m))?;
        views.push(CoverageView {
            coverage,
            size,
            extent_px: screen_extent(&at).unwrap_or(f64::NAN),
        });
        let view = View {
            scene: &info,
            elevation: entry.elevation,
            size,
            height_scale: 1.0,
            shadows: false,
        };
        for (t, params, preset) in inputs.candidates {
            configs.push(make(
                view,
                t,
                params.clone(),
                preset.clone(),
                Study::Crossover,
                4,
            ));
        }
    }
    Ok(CrossoverPlanScene {
        name,
        elevation: entry.elevation,
        curved: loaded
            .desc
            .objects
            .iter()
            .any(|o| !matches!(o.surface, crate::scene::surface::BaseSurface::Plane { .. })),
        views,
    })
}

/// Expands `[crossover]`: the candidates, each scene's frame per coverage,
/// and their configurations. `None` when `--quick` skips it (a note says
/// why).
fn expand_crossover(
    section: &super::crossover::CrossoverSection,
    base: &Path,
    presets: &[Preset],
    budget: &crate::budget::Budget,
    notes: &mut Vec<String>,
    quick: bool,
) -> Result<Option<ExpandedCrossover>, (String, String)> {
    use super::crossover::{CrossoverPlan, check_section};
    check_section(section)?;
    let candidates = crossover_candidates(section, presets, notes)?;
    let count = (section.scenes.len() * section.coverages.len()) as u64 * candidates.len() as u64;
    let cap = if quick {
        QUICK_MAX_CONFIGS as u64
    } else {
        MAX_SWEEP_CONFIGS
    };
    if count > cap {
        let m = format!(
            "{} scenes x {} coverages x {} candidates = {count} configurations, over the limit of {cap}",
            section.scenes.len(),
            section.coverages.len(),
            candidates.len()
        );
        if quick {
            notes.push(format!(
                "crossover: {m} under --quick; skipped (give [quick] a smaller crossover)"
            ));
            return Ok(None);
        }
        return Err(("crossover".into(), format!("{m}; use fewer values")));
    }
    let mut plan = CrossoverPlan {
        scenes: Vec::new(),
        budgets_px: section.budgets_px.clone(),
        cost: section.cost,
        candidates: candidates
            .iter()
            .map(|(t, p, preset)| {
                (
                    *t,
                    preset
                        .as_ref()
                        .map_or_else(|| params_label(p), |n| format!("[{n}]")),
                )
            })
            .collect(),
    };
    let inputs = CrossoverInputs {
        base,
        budget,
        coverages: &section.coverages,
        candidates: &candidates,
    };
    let mut configs = Vec::new();
    for (i, entry) in section.scenes.iter().enumerate() {
        let scene = crossover_scene(&inputs, i, entry, &plan.scenes, &mut configs)?;
        plan.scenes.push(scene);
    }
    Ok(Some((plan, configs)))
}

/// The top-level axes' checks: scenes, image sizes, timed frames, height
/// scales and shadows.
fn check_axes(sweep: &SweepFile) -> Result<(), (String, String)> {
    if sweep.scenes.is_empty() {
        return Err((
            "scenes".into(),
            "no scenes; add [[scenes]] path = ...".into(),
        ));
    }
    if sweep.image_sizes.is_empty() {
        return Err(("image_sizes".into(), "empty; e.g. [[512, 512]]".into()));
    }
    for (i, s) in sweep.image_sizes.iter().enumerate() {
        check_frame_size(format!("image_sizes[{i}]"), *s)?;
    }
    if sweep.timed_frames == 0 || sweep.timed_frames > MAX_TIMED_FRAMES {
        return Err((
            "timed_frames".into(),
            format!("{}: allowed 1..={MAX_TIMED_FRAMES}", sweep.timed_frames),
        ));
    }
    for (i, h) in sweep.height_scales.iter().enumerate() {
        if !h.is_finite() || *h < 0.0 || *h > 100.0 {
            return Err((
                format!("height_scales[{i}]"),
                format!("{h}: allowed 0..=100"),
            ));
        }
    }
    if sweep.shadows.is_empty() {
        return Err(("shadows".into(), "empty; e.g. [false]".into()));
    }
    Ok(())
}

/// The grids' points per selected technique. Registered techniques are
/// checked; others wait with a note.
fn checked_grids(
    sweep: &SweepFile,
    techniques: &[&'static str],
    quick: bool,
    notes: &mut Vec<String>,
) -> Result<BTreeMap<&'static str, Vec<Params>>, (String, String)> {
    let mut grids: BTreeMap<&'static str, Vec<Params>> = BTreeMap::new();
    for (t, grid) in &sweep.grid {
        match technique::find(t) {
            None => notes.push(format!(
                "grid.{t}: not measured: technique {t} not implemented (not registered)"
            )),
            Some(info) if !techniques.contains(&info.name) => {
                notes.push(format!("grid.{t}: technique not selected; grid unused"))
            }
            Some(info) => match grid_points(info.name, grid) {
                Ok(p) => {
                    grids.insert(info.name, p);
                }
                Err((key, m)) if quick => {
                    notes.push(format!("{key}: {m}; grid skipped under --quick"))
                }
                Err(e) => return Err(e),
            },
        }
    }
    Ok(grids)
}

/// The presets that run: unique, well-named, their technique registered
/// and their tunables valid (under `--quick` an invalid one is skipped with
/// a note).
fn checked_presets(
    sweep: &SweepFile,
    quick: bool,
    notes: &mut Vec<String>,
) -> Result<Vec<Preset>, (String, String)> {
    let mut presets = Vec::new();
    let mut names = HashSet::new();
    for (i, p) in sweep.presets.iter().enumerate() {
        let key = format!("presets[{i}]");
        if !names.insert(p.name.clone()) {
            return Err((key, format!("duplicate preset name '{}'", p.name)));
        }
        if p.name.is_empty() || p.name.contains(['/', ';', ',', '"', '\n']) {
            return Err((
                format!("{key}.name"),
                format!("'{}': use letters, digits and dashes", p.name),
            ));
        }
        let Some(info) = technique::find(&p.technique) else {
            notes.push(format!(
                "preset {}: not measured: technique {} not implemented (not registered)",
                p.name, p.technique
            ));
            continue;
        };
        let mut bad = None;
        for (param, v) in &p.params {
            if let Err(m) = check(info.name, param, v) {
                bad = Some((format!("{key}.params.{param}"), m));
                break;
            }
        }
        match bad {
            Some((k, m)) if quick => notes.push(format!("{k}: {m}; preset skipped under --quick")),
            Some(e) => return Err(e),
            None => presets.push(p.clone()),
        }
    }
    Ok(presets)
}

/// The tunables that switch each registered technique's self-shadowing on.
fn checked_shadowing(
    sweep: &SweepFile,
    notes: &mut Vec<String>,
) -> Result<BTreeMap<&'static str, Params>, (String, String)> {
    let mut shadowing: BTreeMap<&'static str, Params> = BTreeMap::new();
    for (t, params) in &sweep.shadowing {
        let Some(info) = technique::find(t) else {
            notes.push(format!(
                "shadowing.{t}: not measured: technique {t} not implemented (not registered)"
            ));
            continue;
        };
        for (param, v) in params {
            check(info.name, param, v).map_err(|m| (format!("shadowing.{t}.{param}"), m))?;
        }
        shadowing.insert(
            info.name,
            params.iter().map(|(k, v)| (k.clone(), v.clone())).collect(),
        );
    }
    if sweep.shadows.contains(&true) && shadowing.is_empty() {
        notes.push(
            "shadows = true: no registered technique has a [shadowing] entry; no shadows-on configurations"
                .into(),
        );
    }
    Ok(shadowing)
}

/// `scenes[i]` loaded once to validate it (its elevations, its frame at
/// every size it runs at against the budget, its skipped presets) and read
/// its materials and camera. `taken` holds the scenes before it, whose
/// names it must not repeat.
fn scene_info(
    sweep: &SweepFile,
    i: usize,
    base: &Path,
    budget: &crate::budget::Budget,
    taken: &[SceneInfo],
) -> Result<SceneInfo, (String, String)> {
    let s = &sweep.scenes[i];
    let key = format!("scenes[{i}]");
    let full = base.join(&s.path);
    let loaded = SceneDesc::load(&full, &[], &technique::Catalog)
        .map_err(|e| (format!("{key}.path"), e.to_string()))?;
    let name = s.name.clone().unwrap_or_else(|| {
        full.file_stem()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| format!("scene{i}"))
    });
    if taken.iter().any(|x: &SceneInfo| x.name == name) {
        return Err((
            format!("{key}.name"),
            format!("duplicate scene name '{name}'"),
        ));
    }
    for (j, e) in s.elevations.iter().enumerate() {
        if !e.is_finite() || !(-90.0..=90.0).contains(e) {
            return Err((
                format!("{key}.elevations[{j}]"),
                format!("{e}: allowed -90..=90"),
            ));
        }
    }
    let elevations = if s.elevations.is_empty() {
        vec![None]
    } else {
        s.elevations.iter().map(|e| Some(*e)).collect()
    };
    let sizes = sweep.image_sizes.iter().chain(
        sweep
            .size_study
            .iter()
            .filter(|st| st.scene == name)
            .flat_map(|st| st.sizes.iter()),
    );
    for size in sizes {
        let mut at = loaded.clone();
        at.desc.image.size = *size;
        crate::budget::Estimate::for_scene(&at, crate::budget::Work::MEASURE)
            .map_err(|e| e.to_string())
            .and_then(|e| e.check(budget, &full).map_err(|e| e.to_string()))
            .map_err(|m| (format!("{key} at {}x{}", size[0], size[1]), m))?;
    }
    let scales = loaded
        .desc
        .materials
        .iter()
        .map(|(n, m)| (n.clone(), m.height_scale))
        .collect();
    for (j, p) in s.skip_presets.iter().enumerate() {
        if !sweep.presets.iter().any(|q| &q.name == p) {
            return Err((
                format!("{key}.skip_presets[{j}]"),
                format!(
                    "'{p}' is not a [[presets]] name; names: {}",
                    sweep
                        .presets
                        .iter()
                        .map(|q| q.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
    }
    let distance = match &loaded.desc.camera {
        crate::scene::desc::CameraDesc::Orbit { distance, .. } => Some(*distance),
        _ => None,
    };
    Ok(SceneInfo {
        name,
        path: full,
        elevations,
        scales,
        skip_presets: s.skip_presets.clone(),
        distance,
    })
}

/// What the main sweep runs at every view: the selected techniques, their
/// grids, the presets and the shadowing tunables.
struct MainAxes<'a> {
    techniques: &'a [&'static str],
    grids: &'a BTreeMap<&'static str, Vec<Params>>,
    presets: &'a [Preset],
    shadowing: &'a BTreeMap<&'static str, Params>,
}

/// The main sweep's size, counted before any configuration is built:
/// refused over [`MAX_SWEEP_CONFIGS`].
fn check_count(
    sweep: &SweepFile,
    scenes: &[SceneInfo],
    axes: &MainAxes,
) -> Result<(), (String, String)> {
    let per_view: u64 = axes
        .techniques
        .iter()
        .map(|t| 1 + axes.grids.get(t).map_or(0, |g| g.len() as u64))
        .sum::<u64>()
        + axes.presets.len() as u64;
    let views: u64 = scenes
        .iter()
        .map(|s| s.elevations.len() as u64)
        .sum::<u64>()
        * (sweep.image_sizes.len() * sweep.height_scales.len() * sweep.shadows.len()) as u64;
    let total = views.saturating_mul(per_view);
    if total > MAX_SWEEP_CONFIGS {
        return Err((
            "(sweep)".into(),
            format!(
                "{views} views (scenes x elevations x image_sizes x height_scales x shadows) x {per_view} configurations each (techniques, grid points, presets) = {total}, over the limit of {MAX_SWEEP_CONFIGS}; use fewer values"
            ),
        ));
    }
    Ok(())
}

/// The main sweep's configurations at one view, appended to `configs`:
/// each technique's defaults and grid points, then the presets (with
/// shadows on, only techniques with a shadowing entry).
fn view_configs(view: View, axes: &MainAxes, configs: &mut Vec<Config>) {
    let shadows = view.shadows;
    for &t in axes.techniques {
        let extra: Params = if shadows {
            match axes.shadowing.get(t) {
                Some(p) => p.clone(),
                None => continue,
            }
        } else {
            vec![]
        };
        // The defaults always run: every claim compares
        // techniques as users get them; a grid adds to them.
        configs.push(make(view, t, extra.clone(), None, Study::Main, 0));
        for p in axes.grids.get(t).into_iter().flatten() {
            let mut all = p.clone();
            all.extend(extra.iter().cloned());
            configs.push(make(view, t, all, None, Study::Main, 2));
        }
    }
    for p in axes.presets {
        let Some(info) = technique::find(&p.technique) else {
            continue;
        };
        if view.scene.skip_presets.contains(&p.name) {
            continue;
        }
        if !axes.techniques.contains(&info.name) {
            continue;
        }
        let mut all: Params = p
            .params
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        if shadows {
            match axes.shadowing.get(info.name) {
                Some(extra) => all.extend(extra.iter().cloned()),
                None => continue,
            }
        }
        configs.push(make(
            view,
            info.name,
            all,
            Some(p.name.clone()),
            Study::Main,
            1,
        ));
    }
}

/// The main sweep: every scene, elevation, image size, height scale and
/// shadow setting crossed, [`view_configs`] at each.
fn main_configs(sweep: &SweepFile, scenes: &[SceneInfo], axes: &MainAxes) -> Vec<Config> {
    let mut configs: Vec<Config> = Vec::new();
    for s in scenes {
        for &elevation in &s.elevations {
            for &size in &sweep.image_sizes {
                for &height_scale in &sweep.height_scales {
                    for &shadows in &sweep.shadows {
                        let view = View {
                            scene: s,
                            elevation,
                            size,
                            height_scale,
                            shadows,
                        };
                        view_configs(view, axes, &mut configs);
                    }
                }
            }
        }
    }
    configs
}

/// The size study's configurations: its techniques (default: the sweep's)
/// at their defaults, at its one view, at each of its sizes.
fn size_study_configs(
    study: &SizeStudy,
    sweep: &SweepFile,
    scenes: &[SceneInfo],
    techniques: &[&'static str],
    quick: bool,
    notes: &mut Vec<String>,
) -> Result<Vec<Config>, (String, String)> {
    let Some(s) = scenes.iter().find(|s| s.name == study.scene) else {
        return Err((
            "size_study.scene".into(),
            format!(
                "'{}' is not a [[scenes]] name; names: {}",
                study.scene,
                scenes
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    };
    let ts = match &study.techniques {
        None => techniques.to_vec(),
        some => selected(some, &sweep.exclude, "size_study.techniques", quick, notes)?,
    };
    let mut configs = Vec::new();
    for (i, size) in study.sizes.iter().enumerate() {
        check_frame_size(format!("size_study.sizes[{i}]"), *size)?;
        let view = View {
            scene: s,
            elevation: study.elevation,
            size: *size,
            height_scale: 1.0,
            shadows: false,
        };
        for &t in &ts {
            configs.push(make(view, t, vec![], None, Study::Size, 3));
        }
    }
    Ok(configs)
}

/// The claims study's view `i` as the expansion uses it: its scene
/// loaded, named by its file stem, checked against the budget at its size.
fn claims_view(
    st: &ClaimsStudy,
    i: usize,
    base: &Path,
    budget: &crate::budget::Budget,
) -> Result<SceneInfo, (String, String)> {
    let key = format!("claims_study[{i}]");
    let full = base.join(&st.path);
    let mut loaded = SceneDesc::load(&full, &[], &technique::Catalog)
        .map_err(|e| (format!("{key}.path"), e.to_string()))?;
    check_frame_size(format!("{key}.size"), st.size)?;
    if let Some(e) = st.elevation
        && (!e.is_finite() || !(-90.0..=90.0).contains(&e))
    {
        return Err((format!("{key}.elevation"), format!("{e}: allowed -90..=90")));
    }
    loaded.desc.image.size = st.size;
    crate::budget::Estimate::for_scene(&loaded, crate::budget::Work::MEASURE)
        .map_err(|e| e.to_string())
        .and_then(|e| e.check(budget, &full).map_err(|e| e.to_string()))
        .map_err(|m| (key.clone(), m))?;
    let distance = match &loaded.desc.camera {
        crate::scene::desc::CameraDesc::Orbit { distance, .. } => Some(*distance),
        _ => None,
    };
    Ok(SceneInfo {
        name: full
            .file_stem()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| format!("claims{i}")),
        path: full,
        elevations: vec![st.elevation],
        scales: Vec::new(),
        skip_presets: Vec::new(),
        distance,
    })
}

/// The claims study's configurations: at each of its views, each of its
/// techniques at its defaults and at each grid point. A technique not
/// registered is left out with a note. None may repeat a main or size-study
/// configuration (its row would be that study's).
fn claims_study_configs(
    sweep: &SweepFile,
    base: &Path,
    budget: &crate::budget::Budget,
    others: &[Config],
    notes: &mut Vec<String>,
) -> Result<Vec<Config>, (String, String)> {
    let mut configs = Vec::new();
    for (i, st) in sweep.claims_study.iter().enumerate() {
        let s = claims_view(st, i, base, budget)?;
        for (j, v) in st.variants.iter().enumerate() {
            let ok = !v.name.is_empty()
                && v.name
                    .chars()
                    .all(|ch| ch.is_ascii_alphanumeric() || ch == '-');
            if !ok {
                return Err((
                    format!("claims_study[{i}].variants[{j}].name"),
                    format!("'{}': allowed letters, digits and '-'", v.name),
                ));
            }
            SceneDesc::load(&s.path, &v.set, &technique::Catalog).map_err(|e| {
                (
                    format!("claims_study[{i}].variants[{j}].set"),
                    e.to_string(),
                )
            })?;
        }
        let view = View {
            scene: &s,
            elevation: st.elevation,
            size: st.size,
            height_scale: 1.0,
            shadows: false,
        };
        for (t, grid) in &st.grid {
            let key = format!("claims_study[{i}].grid.{t}");
            let Some(info) = technique::find(t) else {
                notes.push(format!(
                    "{key}: not measured: technique {t} not implemented (not registered)"
                ));
                continue;
            };
            let points = grid_points(info.name, grid).map_err(|(_, m)| (key.clone(), m))?;
            let variants = std::iter::once(None).chain(st.variants.iter().map(Some));
            let runs = variants.flat_map(|v| {
                std::iter::once(vec![])
                    .chain(points.iter().cloned())
                    .map(move |p| (v, p))
            });
            for (v, p) in runs {
                let mut c = make(view, info.name, p, None, Study::Claims, 0);
                if let Some(v) = v {
                    c.variant = Some((v.name.clone(), v.set.clone()));
                    c.key = format!("{}/{}/{}", c.truth_key(), c.technique, c.params_label());
                }
                if others.iter().any(|o| o.key == c.key) {
                    return Err((
                        key,
                        format!(
                            "{} is also a main or size-study configuration; give this view another elevation or size",
                            c.key
                        ),
                    ));
                }
                configs.push(c);
            }
        }
    }
    Ok(configs)
}

/// Expands `[auto_check]`: its seeded held-out views, drawn over the
/// sweep's scenes at frame `size`, and at each every setting of the
/// profile (its configurations appended to `configs`).
fn expand_auto_check(
    section: &super::auto_check::AutoCheckSection,
    base: &Path,
    scenes: &[SceneInfo],
    size: [u32; 2],
    configs: &mut Vec<Config>,
) -> Result<super::auto_check::AutoCheckPlan, (String, String)> {
    super::auto_check::check_section(section)?;
    let path = base.join(&section.profile);
    let profile = crate::render::auto::Profile::load(&path)
        .map_err(|e| ("auto_check.profile".to_string(), e.to_string()))?;
    let mut rng = super::auto_check::SplitMix(section.seed);
    let round = |x: f64| (x * 100.0).round() / 100.0;
    let mut views = Vec::new();
    for v in 0..section.views {
        let k = (rng.next_f64() * scenes.len() as f64) as usize;
        let s = &scenes[k.min(scenes.len() - 1)];
        let elevation = round(rng.uniform(section.elevation_deg));
        let azimuth = round(rng.uniform(section.azimuth_deg));
        let d = rng.log_uniform(section.distance);
        let hs = round(rng.log_uniform(section.height_scale));
        let Some(base_distance) = s.distance else {
            return Err((
                "auto_check".into(),
                format!(
                    "scene '{}' has a look-at camera; the check moves an orbit camera",
                    s.name
                ),
            ));
        };
        let distance = round(base_distance * d);
        let scene = SceneInfo {
            name: format!("{}~v{v:03}", s.name),
            path: s.path.clone(),
            elevations: vec![Some(elevation)],
            scales: s.scales.clone(),
            skip_presets: vec![],
            distance: Some(distance),
        };
        let view = View {
            scene: &scene,
            elevation: Some(elevation),
            size,
            height_scale: hs,
            shadows: false,
        };
        let mut keys = Vec::new();
        for st in &profile.settings {
            let Some(info) = technique::find(&st.technique) else {
                return Err((
                    "auto_check.profile".into(),
                    format!(
                        "{}: setting {} names an unregistered technique",
                        path.display(),
                        st.label()
                    ),
                ));
            };
            let mut c = make(
                view,
                info.name,
                st.toml_params().into_iter().collect(),
                st.preset.clone(),
                Study::AutoCheck,
                5,
            );
            c.overrides
                .push(format!("camera.azimuth_deg={}", num(azimuth)));
            c.overrides
                .push(format!("camera.distance={}", num(distance)));
            keys.push(c.key.clone());
            configs.push(c);
        }
        views.push(super::auto_check::CheckView {
            name: scene.name.clone(),
            scene: s.name.clone(),
            elevation_deg: elevation,
            azimuth_deg: azimuth,
            distance,
            height_scale: hs,
            keys,
        });
    }
    Ok(super::auto_check::AutoCheckPlan {
        profile: std::sync::Arc::new(profile),
        profile_path: path,
        budgets_px: section.budgets_px.clone(),
        seed: section.seed,
        views,
    })
}

/// `configs` without repeated keys (the size study repeats main
/// configurations where sizes overlap), grouped by truth key in first-seen
/// order, so each ground truth is computed (or read) once.
fn grouped_by_truth(mut configs: Vec<Config>) -> Vec<Config> {
    let mut seen = HashSet::new();
    configs.retain(|c| seen.insert(c.key.clone()));
    let mut order: Vec<String> = Vec::new();
    for c in &configs {
        let k = c.truth_key();
        if !order.contains(&k) {
            order.push(k);
        }
    }
    configs.sort_by_key(|c| order.iter().position(|k| *k == c.truth_key()));
    configs
}

/// `configs` thinned to `cap` (if any) by priority, with a note; the
/// crossover's and the auto check's configurations are never thinned and
/// go last.
fn thinned(configs: Vec<Config>, cap: Option<usize>, notes: &mut Vec<String>) -> Vec<Config> {
    // The crossover's candidates are the points its search runs over:
    // never thinned (its own count is checked in expand_crossover); the
    // claims study is a few configurations that exist to be measured.
    let (mut crossing, mut rest): (Vec<Config>, Vec<Config>) = configs
        .into_iter()
        .partition(|c| matches!(c.study, Study::Crossover | Study::AutoCheck | Study::Claims));
    let mut configs = std::mem::take(&mut rest);
    if let Some(cap) = cap
        && configs.len() > cap
    {
        let total = configs.len();
        let mut ranked: Vec<usize> = (0..total).collect();
        // Stable: within a priority class, spread the kept ones evenly.
        ranked.sort_by_key(|&i| (configs[i].priority, spread_rank(i, total)));
        let keep: HashSet<usize> = ranked.into_iter().take(cap).collect();
        let mut i = 0;
        configs.retain(|_| {
            let k = keep.contains(&i);
            i += 1;
            k
        });
        notes.push(format!(
            "{total} configurations over the cap of {cap}: {} dropped (grid points and the size study go first)",
            total - cap
        ));
    }
    configs.append(&mut crossing);
    configs
}

/// Expands a parsed sweep file: its checks, its main grid, then each study
/// it has (size study, crossover, auto check), deduplicated, grouped by
/// truth and thinned to its cap (`--quick`'s or `max_configs`).
fn expand(
    sweep: &SweepFile,
    path: &Path,
    base: &Path,
    quick: bool,
) -> Result<Sweep, (String, String)> {
    let mut notes = Vec::new();
    check_axes(sweep)?;
    let techniques = selected(
        &sweep.techniques,
        &sweep.exclude,
        "techniques",
        quick,
        &mut notes,
    )?;
    let grids = checked_grids(sweep, &techniques, quick, &mut notes)?;
    let presets = checked_presets(sweep, quick, &mut notes)?;
    let shadowing = checked_shadowing(sweep, &mut notes)?;

    // Scenes: each is loaded once to validate it and read its materials.
    let budget =
        crate::budget::Budget::from_env().map_err(|e| ("(budget)".into(), e.to_string()))?;
    let mut scenes = Vec::new();
    for i in 0..sweep.scenes.len() {
        let scene = scene_info(sweep, i, base, &budget, &scenes)?;
        scenes.push(scene);
    }

    let axes = MainAxes {
        techniques: &techniques,
        grids: &grids,
        presets: &presets,
        shadowing: &shadowing,
    };
    check_count(sweep, &scenes, &axes)?;
    let mut configs = main_configs(sweep, &scenes, &axes);
    if let Some(study) = &sweep.size_study {
        configs.extend(size_study_configs(
            study,
            sweep,
            &scenes,
            &techniques,
            quick,
            &mut notes,
        )?);
    }
    let more = claims_study_configs(sweep, base, &budget, &configs, &mut notes)?;
    configs.extend(more);
    let crossover = match &sweep.crossover {
        None => None,
        Some(section) => {
            match expand_crossover(section, base, &presets, &budget, &mut notes, quick)? {
                Some((plan, mut more)) => {
                    configs.append(&mut more);
                    Some(plan)
                }
                None => None,
            }
        }
    };
    let auto_check = match &sweep.auto_check {
        None => None,
        Some(section) => Some(expand_auto_check(
            section,
            base,
            &scenes,
            sweep.image_sizes[0],
            &mut configs,
        )?),
    };
    let configs = grouped_by_truth(configs);
    let cap = match (quick, sweep.max_configs) {
        (_, Some(m)) => Some(m.min(if quick { QUICK_MAX_CONFIGS } else { usize::MAX })),
        (true, None) => Some(QUICK_MAX_CONFIGS),
        (false, None) => None,
    };
    let configs = thinned(configs, cap, &mut notes);
    Ok(Sweep {
        file: path.to_path_buf(),
        name: sweep.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "sweep".into())
        }),
        quick,
        timed_frames: sweep.timed_frames,
        error_metric: sweep.error_metric,
        configs,
        notes,
        presets,
        crossover,
        auto_check,
    })
}

/// Bit-reversed index: taking the first n of a class by this rank keeps
/// points spread over the class instead of its first n.
fn spread_rank(i: usize, total: usize) -> usize {
    let bits = usize::BITS - total.max(1).leading_zeros();
    (i.reverse_bits() >> (usize::BITS - bits)) & ((1usize << bits) - 1)
}
