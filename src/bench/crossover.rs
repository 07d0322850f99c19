//! The crossover study (`[crossover]` in a sweep file): at each screen
//! coverage of an object and each error budget in pixels, the cheapest true
//! displacement configuration and the cheapest per-pixel one that meet the
//! budget, and the coverage where the cheaper family changes.
//!
//! - *Coverage* is the object's long side on screen, in pixels: the scene's
//!   relief (its base sampled over its uv rectangle, pushed to both ends of
//!   the displacement) projected through the scene's camera, its bounding
//!   box clipped to the frame ([`screen_extent`]). The frame is scaled so that
//!   side has the asked length; the camera, and so the view, stays.
//! - *Meeting a budget* is the p99 of the screen error over every covered
//!   pixel ([`crate::metrics::geometry::GeometryMetrics::screen_error_pixels`]:
//!   landed point against the truth's, a hit/miss disagreement counting as
//!   infinitely wrong) at or under the budget. Over the compared pixels alone
//!   a technique that drops the silhouette would pass.
//! - *Families* come from the registry, never from names: a technique that
//!   moves vertices by a displacement map (per-vertex processing with
//!   `MapKind::Displacement`) is `displacement`; a per-pixel technique is
//!   `per-pixel`. A grid of
//!   any other technique is refused.
//! - *Cost* is the row's median timestamp interval (`gpu_ms`), or the
//!   process CPU time per frame (`cpu_ms`, lavapipe's work whatever else the
//!   machine runs) with `cost = "cpu_ms"`.
//!
//! The search runs over every row measured at a crossover view, whichever
//! part of the sweep measured it (a main configuration at the same view
//! shares the key and is measured once).

use super::record::Row;
use crate::scene::desc::LoadedScene;
use crate::technique::{self, MapKind, Processing, TechniqueInfo};
use glam::DVec2;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// `[crossover]` as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossoverSection {
    /// The scenes, each at one view.
    pub scenes: Vec<CrossoverScene>,
    /// The object's long side on screen, pixels (each in 8..=4096).
    pub coverages: Vec<u32>,
    /// p99 screen-error budgets, pixels (each in (0, 100]).
    pub budgets_px: Vec<f64>,
    /// The cost figure the search minimises.
    #[serde(default)]
    pub cost: CostFigure,
    /// `[crossover.grid.TECHNIQUE] param = [values]`: the candidates.
    #[serde(default)]
    pub grid: BTreeMap<String, BTreeMap<String, Vec<toml::Value>>>,
    /// Names of the sweep's `[[presets]]` that join the candidates.
    #[serde(default)]
    pub presets: Vec<String>,
}

/// One scene of the crossover.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossoverScene {
    /// Relative to the sweep file.
    pub path: PathBuf,
    /// Defaults to the file stem (the same name a `[[scenes]]` entry of the
    /// same file gets, so their views share rows).
    pub name: Option<String>,
    /// Orbit-camera elevation, degrees (`None`: the scene's own view).
    pub elevation: Option<f64>,
}

/// What "cheapest" means.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CostFigure {
    /// Median timestamp interval, ms.
    #[default]
    GpuMs,
    /// Median process CPU time per frame, ms.
    CpuMs,
}

impl CostFigure {
    /// The row column it reads.
    pub fn name(self) -> &'static str {
        match self {
            CostFigure::GpuMs => "gpu_ms",
            CostFigure::CpuMs => "cpu_ms",
        }
    }

    /// The figure the table shows beside it.
    pub fn other(self) -> CostFigure {
        match self {
            CostFigure::GpuMs => CostFigure::CpuMs,
            CostFigure::CpuMs => CostFigure::GpuMs,
        }
    }

    /// The row's figure, `None` where it is missing or not a finite, non-negative number.
    pub fn of(self, r: &Row) -> Option<f64> {
        match self {
            CostFigure::GpuMs => Some(r.gpu_ms),
            CostFigure::CpuMs => r.cpu_ms,
        }
        .filter(|c| c.is_finite() && *c >= 0.0)
    }
}

/// The two families the study compares.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Family {
    /// Real geometry moved by a displacement map (tessellation, dense mesh).
    Displacement,
    /// A fragment-shader technique on the base mesh.
    PerPixel,
}

impl Family {
    /// The family's name in reports.
    pub fn word(self) -> &'static str {
        match self {
            Family::Displacement => "displacement",
            Family::PerPixel => "per-pixel",
        }
    }

    /// Both, in report order.
    pub const ALL: [Family; 2] = [Family::Displacement, Family::PerPixel];
}

/// A technique's family, from its registry entry: per-vertex with a
/// displacement map is `displacement` (vdm reads a displacement map per
/// pixel and is `per-pixel`); per-pixel is `per-pixel`; per-vertex lighting
/// is neither.
pub fn family(t: &TechniqueInfo) -> Option<Family> {
    if t.processing == Processing::PerVertex && t.maps.contains(&MapKind::Displacement) {
        Some(Family::Displacement)
    } else if t.processing == Processing::PerPixel {
        Some(Family::PerPixel)
    } else {
        None
    }
}

/// One crossover view: a scene at a coverage.
#[derive(Clone, Debug, PartialEq)]
pub struct CoverageView {
    /// Asked long side, pixels.
    pub coverage: u32,
    /// The frame that gives it.
    pub size: [u32; 2],
    /// The object's long side at that frame, pixels, as [`screen_extent`] finds it.
    pub extent_px: f64,
}

/// One scene of the expanded crossover.
#[derive(Clone, Debug, PartialEq)]
pub struct CrossoverPlanScene {
    /// Scene name (rows' `scene`).
    pub name: String,
    /// Orbit elevation the rows carry.
    pub elevation: Option<f64>,
    /// Whether any of its bases is curved (not a plane): the survey's
    /// "smooth surfaces" claim is read on these.
    pub curved: bool,
    /// Its views, by coverage.
    pub views: Vec<CoverageView>,
}

/// The expanded `[crossover]`: what the report searches.
#[derive(Clone, Debug, PartialEq)]
pub struct CrossoverPlan {
    /// Scenes in file order.
    pub scenes: Vec<CrossoverPlanScene>,
    /// Budgets in file order.
    pub budgets_px: Vec<f64>,
    /// The cost figure.
    pub cost: CostFigure,
    /// Candidates per technique (grid points, then presets as `preset=NAME`).
    pub candidates: Vec<(&'static str, String)>,
}

/// Samples per side of a base's uv rectangle for [`screen_extent`].
const EXTENT_SAMPLES: usize = 49;

/// The long side, in pixels, of the bounding box of every object's relief
/// (each analytic base sampled on a 49x49 uv grid, an imported mesh at its
/// vertices, pushed to both ends of its
/// displacement, `s (0 - z0)` and `s (1 - z0)` along `n`) projected
/// through the scene's camera and clipped to the frame; `None` when nothing
/// projects in front of the camera.
pub fn screen_extent(scene: &LoadedScene) -> Option<f64> {
    let cam = crate::scene::camera(&scene.desc);
    let (w, h) = (
        scene.desc.image.size[0] as f64,
        scene.desc.image.size[1] as f64,
    );
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    for o in &scene.desc.objects {
        let (s, z0) = scene
            .desc
            .materials
            .get(&o.material)
            .map_or((0.0, 0.0), |m| (m.height_scale, m.z0));
        let to_world = crate::scene::object_to_world(&o.transform);
        // An imported mesh's vertices; an analytic base sampled over its uv.
        let points: Vec<(glam::DVec3, glam::DVec3)> = match o.surface.mesh_base() {
            Some(b) => b
                .positions
                .iter()
                .copied()
                .zip(b.normals.iter().copied())
                .collect(),
            None => {
                let ([u0, v0], [u1, v1]) = o.surface.uv_bounds();
                let t = |k: usize| k as f64 / (EXTENT_SAMPLES - 1) as f64;
                (0..EXTENT_SAMPLES * EXTENT_SAMPLES)
                    .map(|k| {
                        let (i, j) = (k % EXTENT_SAMPLES, k / EXTENT_SAMPLES);
                        let uv = DVec2::new(u0 + (u1 - u0) * t(i), v0 + (v1 - v0) * t(j));
                        let sp = o.surface.eval(uv);
                        (sp.p, sp.n)
                    })
                    .collect()
            }
        };
        for (p, n) in points {
            for d in [-s * z0, s * (1.0 - z0)] {
                if let Some((px, _)) = cam.project(to_world.transform_point3(p + n * d)) {
                    lo = lo.min(px);
                    hi = hi.max(px);
                }
            }
        }
    }
    if !lo.x.is_finite() {
        return None;
    }
    let lo = lo.clamp(DVec2::ZERO, DVec2::new(w, h));
    let hi = hi.clamp(DVec2::ZERO, DVec2::new(w, h));
    let side = (hi - lo).max_element();
    (side > 0.0).then_some(side)
}

/// The frame `[W, H]` at which an object `extent_px` long in a `size` frame
/// is `coverage` long, the aspect kept (each side at least 1).
pub fn size_for(size: [u32; 2], extent_px: f64, coverage: u32) -> [u32; 2] {
    let k = coverage as f64 / extent_px;
    size.map(|s| ((s as f64 * k).round() as u32).max(1))
}

/// The checks `[crossover]` must pass before it is expanded, as `(key, message)`.
pub fn check_section(c: &CrossoverSection) -> Result<(), (String, String)> {
    if c.scenes.is_empty() {
        return Err((
            "crossover.scenes".into(),
            "empty; add { path = ... }".into(),
        ));
    }
    if c.coverages.is_empty() {
        return Err((
            "crossover.coverages".into(),
            "empty; e.g. [64, 256, 1024]".into(),
        ));
    }
    for (i, v) in c.coverages.iter().enumerate() {
        if !(8..=4096).contains(v) {
            return Err((
                format!("crossover.coverages[{i}]"),
                format!("{v}: allowed 8..=4096 pixels"),
            ));
        }
    }
    if c.budgets_px.is_empty() {
        return Err((
            "crossover.budgets_px".into(),
            "empty; e.g. [1.0, 0.5]".into(),
        ));
    }
    for (i, b) in c.budgets_px.iter().enumerate() {
        if !(b.is_finite() && *b > 0.0 && *b <= 100.0) {
            return Err((
                format!("crossover.budgets_px[{i}]"),
                format!("{b}: allowed (0, 100] pixels"),
            ));
        }
    }
    for (i, s) in c.scenes.iter().enumerate() {
        if let Some(e) = s.elevation
            && !(e.is_finite() && (-90.0..=90.0).contains(&e))
        {
            return Err((
                format!("crossover.scenes[{i}].elevation"),
                format!("{e}: allowed -90..=90"),
            ));
        }
    }
    for t in c.grid.keys() {
        if let Some(info) = technique::find(t)
            && family(info).is_none()
        {
            return Err((
                format!("crossover.grid.{t}"),
                format!(
                    "{t} is neither a displacement technique (a displacement map) nor a per-pixel one; the crossover compares those two families"
                ),
            ));
        }
    }
    if c.grid.is_empty() && c.presets.is_empty() {
        return Err((
            "crossover".into(),
            "no candidates; add [crossover.grid.TECHNIQUE] or presets = [...]".into(),
        ));
    }
    Ok(())
}

/// One family's cheapest row meeting a budget at one view.
#[derive(Clone, Debug)]
pub struct Cheapest<'a> {
    /// The row.
    pub row: &'a Row,
    /// Its cost in the plan's figure, ms.
    pub cost: f64,
}

/// A screen-error p99 meets `budget` (`None`, an infinite p99 or nothing
/// covered, never does).
pub fn meets(r: &Row, budget: f64) -> bool {
    r.screen_p99_pixels.is_some_and(|e| e <= budget)
}

fn family_of_row(r: &Row) -> Option<Family> {
    technique::find(&r.technique).and_then(family)
}

/// The rows of one crossover view: its scene, elevation and frame, at the
/// scene's own height scale, shadows off, something compared.
fn view_rows<'a>(rows: &'a [Row], s: &CrossoverPlanScene, v: &CoverageView) -> Vec<&'a Row> {
    rows.iter()
        .filter(|r| {
            r.scene == s.name
                && r.elevation_deg == s.elevation
                && [r.width, r.height] == v.size
                && r.height_scale_factor == 1.0
                && !r.shadows
                && !r.nothing_compared()
        })
        .collect()
}

/// The cheapest row of `family` meeting `budget` among `rows`.
pub fn cheapest<'a>(
    rows: &[&'a Row],
    family: Family,
    budget: f64,
    cost: CostFigure,
) -> Option<Cheapest<'a>> {
    rows.iter()
        .filter(|r| family_of_row(r) == Some(family) && meets(r, budget))
        .filter_map(|r| cost.of(r).map(|c| Cheapest { row: r, cost: c }))
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
}

/// The most accurate row of `family` (smallest screen p99) at a view, for
/// the report's "nothing met it" cells.
fn most_accurate<'a>(rows: &[&'a Row], family: Family) -> Option<&'a Row> {
    rows.iter()
        .copied()
        .filter(|r| family_of_row(r) == Some(family))
        .min_by(|a, b| {
            let e = |r: &Row| r.screen_p99_pixels.unwrap_or(f64::INFINITY);
            e(a).total_cmp(&e(b))
        })
}

/// One (scene, budget) line of the study: per coverage, each family's
/// cheapest cost meeting the budget.
#[derive(Clone, Debug)]
pub struct Line<'a> {
    /// Scene name.
    pub scene: String,
    /// Budget, pixels.
    pub budget: f64,
    /// Per coverage, in plan order.
    pub points: Vec<LinePoint<'a>>,
}

/// One coverage of a [`Line`].
#[derive(Clone, Debug)]
pub struct LinePoint<'a> {
    /// The view.
    pub view: CoverageView,
    /// Each family's cheapest row meeting the budget ([`Family::ALL`] order).
    pub best: [Option<Cheapest<'a>>; 2],
    /// Each family's most accurate row, whatever it costs.
    pub closest: [Option<&'a Row>; 2],
}

impl Line<'_> {
    /// Coverages where the cheaper family changes, interpolated in log
    /// coverage on the log of the two costs' ratio, with the family that
    /// wins above the crossing.
    pub fn crossings(&self) -> Vec<(f64, Family)> {
        let ratio = |p: &[Option<Cheapest>; 2]| match (&p[0], &p[1]) {
            (Some(d), Some(q)) if d.cost > 0.0 && q.cost > 0.0 => Some((d.cost / q.cost).ln()),
            _ => None,
        };
        let mut out = Vec::new();
        for w in self.points.windows(2) {
            let (Some(a), Some(b)) = (ratio(&w[0].best), ratio(&w[1].best)) else {
                continue;
            };
            if (a < 0.0) == (b < 0.0) || a == b {
                continue;
            }
            let (ca, cb) = (
                (w[0].view.coverage as f64).ln(),
                (w[1].view.coverage as f64).ln(),
            );
            let c = (ca + (cb - ca) * a / (a - b)).exp();
            // The ratio displacement/per-pixel falls through 1: displacement wins above.
            let above = if b < 0.0 {
                Family::Displacement
            } else {
                Family::PerPixel
            };
            out.push((c, above));
        }
        out
    }

    /// The family cheaper at each coverage where both met the budget, the
    /// only family that met it, or `None`.
    pub fn winners(&self) -> Vec<Option<Family>> {
        self.points
            .iter()
            .map(|q| match (&q.best[0], &q.best[1]) {
                (Some(d), Some(q)) => Some(if d.cost <= q.cost {
                    Family::Displacement
                } else {
                    Family::PerPixel
                }),
                (Some(_), None) => Some(Family::Displacement),
                (None, Some(_)) => Some(Family::PerPixel),
                (None, None) => None,
            })
            .collect()
    }
}

/// Every (scene, budget) line, in plan order.
pub fn lines<'a>(plan: &CrossoverPlan, rows: &'a [Row]) -> Vec<Line<'a>> {
    let mut out = Vec::new();
    for s in &plan.scenes {
        for &budget in &plan.budgets_px {
            let points = s
                .views
                .iter()
                .map(|v| {
                    let rs = view_rows(rows, s, v);
                    LinePoint {
                        view: v.clone(),
                        best: Family::ALL.map(|f| cheapest(&rs, f, budget, plan.cost)),
                        closest: Family::ALL.map(|f| most_accurate(&rs, f)),
                    }
                })
                .collect();
            out.push(Line {
                scene: s.name.clone(),
                budget,
                points,
            });
        }
    }
    out
}

fn label(r: &Row) -> String {
    super::record::label(r)
}

fn px(e: Option<f64>) -> String {
    e.map_or("inf".into(), |e| format!("{e:.3}"))
}

/// A line's verdict in words: who wins where, and the crossings.
pub fn summary(line: &Line) -> String {
    let winners = line.winners();
    let cov: Vec<u32> = line.points.iter().map(|p| p.view.coverage).collect();
    let mut parts = Vec::new();
    for f in Family::ALL {
        let at: Vec<String> = cov
            .iter()
            .zip(&winners)
            .filter(|(_, w)| **w == Some(f))
            .map(|(c, _)| c.to_string())
            .collect();
        if !at.is_empty() {
            parts.push(format!("{} wins at {} px", f.word(), at.join(", ")));
        }
    }
    let none: Vec<String> = cov
        .iter()
        .zip(&winners)
        .filter(|(_, w)| w.is_none())
        .map(|(c, _)| c.to_string())
        .collect();
    if !none.is_empty() {
        parts.push(format!("nothing meets it at {} px", none.join(", ")));
    }
    let mut s = parts.join("; ");
    let measured = winners.iter().filter(|w| w.is_some()).count();
    if measured > 0 && winners.iter().flatten().all(|w| Some(*w) == winners[0]) && none.is_empty() {
        s = format!(
            "{} wins at every coverage ({})",
            winners[0].map_or("", Family::word),
            cov.iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let crossings: Vec<String> = line
        .crossings()
        .iter()
        .map(|(c, f)| format!("about {c:.0} px ({} cheaper above)", f.word()))
        .collect();
    if !crossings.is_empty() {
        s.push_str(&format!(
            "; the cheaper family changes at {}",
            crossings.join(" and ")
        ));
    }
    let ties: Vec<String> = line
        .points
        .iter()
        .filter(|q| match (&q.best[0], &q.best[1]) {
            (Some(d), Some(p)) if p.cost > 0.0 => (d.cost / p.cost - 1.0).abs() <= TIE,
            _ => false,
        })
        .map(|q| q.view.coverage.to_string())
        .collect();
    if !ties.is_empty() {
        s.push_str(&format!(
            "; within {:.0} % of each other (a tie on a shared machine) at {} px",
            TIE * 100.0,
            ties.join(", ")
        ));
    }
    s
}

/// Costs this close (relative) are reported as a tie beside the winner.
pub const TIE: f64 = 0.1;

/// `crossover.md`: per scene and budget, the table of each family's
/// cheapest configuration meeting the budget at each coverage, the
/// crossings, and what the study cannot say.
pub fn markdown(plan: &CrossoverPlan, rows: &[Row], sweep_name: &str) -> String {
    let cost = plan.cost.name();
    let other = plan.cost.other().name();
    let mut s = format!(
        "# Crossover: true displacement against per-pixel techniques ({sweep_name})\n\n\
At each coverage (the object's long side on screen) and each budget, the cheapest configuration of each family whose p99 screen error over every covered pixel (landed point against the truth's; a hit/miss disagreement counts as infinite) is within the budget. Cost: `{cost}`, ms, median of the timed frames (`{other}` in brackets). Families from the registry: `displacement` (a displacement map moves geometry: {}), `per-pixel` (the rest of the per-pixel techniques). Candidates: {}.\n\n\
On lavapipe every figure is a CPU rasteriser's: triangles and fragments are both paid in CPU time, so the crossover found here would move on a GPU (run the same sweep with `--adapter`).\n",
        technique::REGISTRY
            .iter()
            .filter(|t| family(t) == Some(Family::Displacement))
            .map(|t| t.name)
            .collect::<Vec<_>>()
            .join(", "),
        plan.candidates
            .iter()
            .map(|(t, p)| format!("`{t} {p}`"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for line in lines(plan, rows) {
        s.push_str(&format!(
            "\n## {}, budget {} px\n\n**{}.**\n\n| coverage | frame | displacement: cheapest meeting | {cost} ({other}) | screen p99 px | per-pixel: cheapest meeting | {cost} ({other}) | screen p99 px | cheaper |\n|---|---|---|---|---|---|---|---|---|\n",
            line.scene,
            super::config::num(line.budget),
            summary(&line)
        ));
        for (q, w) in line.points.iter().zip(line.winners()) {
            let (v, best) = (&q.view, &q.best);
            let cell = |i: usize| match (&best[i], q.closest[i]) {
                (Some(c), _) => format!(
                    "{} | {:.3} ({}) | {}",
                    label(c.row),
                    c.cost,
                    plan.cost
                        .other()
                        .of(c.row)
                        .map_or("n/a".into(), |o| format!("{o:.3}")),
                    px(c.row.screen_p99_pixels)
                ),
                (None, Some(r)) => format!(
                    "none (closest: {}) | | {}",
                    label(r),
                    px(r.screen_p99_pixels)
                ),
                (None, None) => "not measured | | ".into(),
            };
            let ratio = match (&best[0], &best[1]) {
                (Some(d), Some(p)) if p.cost > 0.0 => {
                    format!(" ({:.2}x)", d.cost / p.cost)
                }
                _ => String::new(),
            };
            s.push_str(&format!(
                "| {} px ({:.0}) | {}x{} | {} | {} | {}{ratio} |\n",
                v.coverage,
                v.extent_px,
                v.size[0],
                v.size[1],
                cell(0),
                cell(1),
                w.map_or("neither", Family::word)
            ));
        }
    }
    s.push_str("\nThe ratio in the last column is displacement's cost over per-pixel's. A coverage's measured extent is in brackets (the relief's projected bounding box, clipped to the frame).\n");
    s
}

/// The crossover's part of `claims.md`: what the study says about the
/// survey's claims on displacement for smooth surfaces and on per-pixel
/// cost, with the cells behind each figure.
pub fn claims_section(plan: &CrossoverPlan, rows: &[Row]) -> String {
    let mut s = String::from(
        "\n## Crossover (displacement against per-pixel, at equal screen error)\n\n\
> Displacement mapping: \"Needs enough triangles to carry the map's detail; poor for smooth surfaces\". Parallax mapping: \"About as cheap as plain texturing\".\n\n\
Measured by the `[crossover]` study (crossover.md): per scene, budget and coverage, the cheapest configuration of each family within a p99 screen-error budget.\n\n",
    );
    let all = lines(plan, rows);
    for line in &all {
        s.push_str(&format!(
            "- {} at {} px: {}.\n",
            line.scene,
            super::config::num(line.budget),
            summary(line)
        ));
    }
    let curved: Vec<&str> = plan
        .scenes
        .iter()
        .filter(|s| s.curved)
        .map(|s| s.name.as_str())
        .collect();
    // (displacement wins, cells where some family met the budget, cells
    // where per-pixel met it).
    let share = |on_curved: bool| {
        let (mut d, mut n, mut p) = (0, 0, 0);
        for l in all
            .iter()
            .filter(|l| curved.contains(&l.scene.as_str()) == on_curved)
        {
            for w in l.winners().into_iter().flatten() {
                n += 1;
                d += usize::from(w == Family::Displacement);
            }
            p += l.points.iter().filter(|q| q.best[1].is_some()).count();
        }
        (d, n, p)
    };
    let ((dc, nc, pc), (dp, np, _)) = (share(true), share(false));
    let smooth = if nc == 0 || np == 0 {
        format!("not measured: needs cells met on a curved base ({nc}) and on a plane ({np})")
    } else {
        let (fc, fp) = (dc as f64 / nc as f64, dp as f64 / np as f64);
        format!(
            "**{}.** Displacement is the cheaper way to meet the budget in {dc} of {nc} cells on the curved bases ({}) against {dp} of {np} on the planes{}; confirmed when displacement's share on the curved bases is the smaller",
            if fc < fp {
                "Confirmed"
            } else if fc > fp {
                "Refuted"
            } else {
                "Mixed"
            },
            curved.join(", "),
            if pc == 0 {
                " (per-pixel met the budget in none of the curved bases' cells: a per-pixel technique keeps the base's silhouette, so more than 1 % of the covered pixels disagree with the truth on hit or miss)".to_string()
            } else {
                format!(" (per-pixel met the budget in {pc} of the curved bases' cells)")
            }
        )
    };
    s.push_str(&format!("\n*Poor for smooth surfaces.* {smooth}.\n"));
    let mut ratios: Vec<f64> = all
        .iter()
        .flat_map(|l| l.points.iter())
        .filter_map(|q| match (&q.best[0], &q.best[1]) {
            (Some(d), Some(p)) if d.cost > 0.0 => Some(p.cost / d.cost),
            _ => None,
        })
        .collect();
    ratios.sort_by(f64::total_cmp);
    let only = |f: Family| {
        all.iter()
            .flat_map(|l| l.points.iter())
            .filter(|q| match f {
                Family::Displacement => q.best[0].is_some() && q.best[1].is_none(),
                Family::PerPixel => q.best[1].is_some() && q.best[0].is_none(),
            })
            .count()
    };
    let cheap = if ratios.is_empty() {
        format!(
            "not measured: no cell where both families met the budget (displacement alone met it in {}, per-pixel alone in {})",
            only(Family::Displacement),
            only(Family::PerPixel)
        )
    } else {
        let med = ratios[ratios.len() / 2];
        format!(
            "Where both families meet the budget ({} cells), per-pixel's cheapest costs {med:.2}x displacement's cheapest at the median (range {:.2}x to {:.2}x); per-pixel alone met the budget in {} cells, displacement alone in {}",
            ratios.len(),
            ratios[0],
            ratios[ratios.len() - 1],
            only(Family::PerPixel),
            only(Family::Displacement)
        )
    };
    s.push_str(&format!(
        "\n*Per-pixel techniques are cheap, at equal error.* {cheap}. On lavapipe triangles and fragments are both paid on the CPU; a GPU moves these figures.\n"
    ));
    s
}

/// `crossover__SCENE.png`: cost against coverage (both log), one line per
/// family and budget (solid for the first budget, dashed-looking thinner
/// for the others), each crossing marked with a vertical line and labelled.
pub fn plot(path: &std::path::Path, scene: &str, lines: &[&Line]) -> Result<(), String> {
    use plotters::prelude::*;
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for l in lines {
        for q in &l.points {
            for c in q.best.iter().flatten() {
                if c.cost > 0.0 {
                    pts.push((q.view.coverage as f64, c.cost));
                }
            }
        }
    }
    if pts.is_empty() {
        return Ok(());
    }
    let (xlo, xhi) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.0), b.max(p.0))
    });
    let (ylo, yhi) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.1), b.max(p.1))
    });
    let (xlo, xhi) = (xlo / 1.25, xhi * 1.25);
    let (ylo, yhi) = (ylo / 1.5, yhi * 1.5);
    let root = BitMapBackend::new(path, (1000, 680)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("crossover: {scene}, cheapest configuration within the budget"),
            ("sans-serif", 20),
        )
        .margin(14)
        .x_label_area_size(46)
        .y_label_area_size(70)
        .build_cartesian_2d((xlo..xhi).log_scale(), (ylo..yhi).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("coverage: the object's long side on screen (px, log)")
        .y_desc("cost (ms, log)")
        .draw()
        .map_err(|e| err(&e))?;
    let colors = [RGBColor(200, 60, 40), RGBColor(40, 90, 200)];
    for (k, l) in lines.iter().enumerate() {
        let width = if k == 0 { 3 } else { 1 };
        for (fi, f) in Family::ALL.iter().enumerate() {
            let series: Vec<(f64, f64)> = l
                .points
                .iter()
                .filter_map(|q| {
                    q.best[fi]
                        .as_ref()
                        .map(|c| (q.view.coverage as f64, c.cost))
                })
                .filter(|p| p.1 > 0.0)
                .collect();
            if series.is_empty() {
                continue;
            }
            let color = colors[fi];
            chart
                .draw_series(LineSeries::new(series.clone(), color.stroke_width(width)))
                .map_err(|e| err(&e))?
                .label(format!("{}, {} px", f.word(), super::config::num(l.budget)))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x - 8, y), (x + 8, y)], color.stroke_width(width))
                });
            chart
                .draw_series(series.iter().map(|&p| {
                    if k == 0 {
                        Circle::new(p, 4, color.filled()).into_dyn()
                    } else {
                        Circle::new(p, 4, color.stroke_width(1)).into_dyn()
                    }
                }))
                .map_err(|e| err(&e))?;
        }
        for (c, f) in l.crossings() {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(c, ylo), (c, yhi)],
                    BLACK.mix(0.6).stroke_width(width),
                )))
                .map_err(|e| err(&e))?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!(
                        "{} px: {} cheaper above ({} px budget)",
                        c.round(),
                        f.word(),
                        super::config::num(l.budget)
                    ),
                    (c * 1.03, yhi / (1.3 + 0.5 * k as f64)),
                    ("sans-serif", 15),
                )))
                .map_err(|e| err(&e))?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// Writes `crossover.md` and one `crossover__SCENE.png` per scene into
/// `dir`; returns notes on what could not be drawn.
pub fn write(
    dir: &std::path::Path,
    plan: &CrossoverPlan,
    rows: &[Row],
    sweep_name: &str,
) -> Result<Vec<String>, String> {
    let mut notes = Vec::new();
    let md = markdown(plan, rows, sweep_name);
    crate::io::write_atomic(&dir.join("crossover.md"), md.as_bytes()).map_err(|e| e.to_string())?;
    let all = lines(plan, rows);
    for s in &plan.scenes {
        let mine: Vec<&Line> = all.iter().filter(|l| l.scene == s.name).collect();
        let any = mine
            .iter()
            .any(|l| l.points.iter().any(|p| p.best.iter().any(Option::is_some)));
        if !any {
            notes.push(format!(
                "crossover__{}.png not drawn: no configuration met a budget there",
                s.name
            ));
            continue;
        }
        let stem: String = s
            .name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        // plotters writes in place: draw to a temporary name, then rename.
        let tmp = dir.join(format!(".crossover__{stem}.png.tmp.png"));
        plot(&tmp, &s.name, &mine)?;
        std::fs::rename(&tmp, dir.join(format!("crossover__{stem}.png")))
            .map_err(|e| e.to_string())?;
    }
    Ok(notes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn families_come_from_the_registry() {
        let of = |n: &str| family(technique::find(n).unwrap());
        assert_eq!(of("tess-displacement"), Some(Family::Displacement));
        assert_eq!(of("mesh-displacement"), Some(Family::Displacement));
        // vdm reads a displacement map, per pixel.
        assert_eq!(of("vdm"), Some(Family::PerPixel));
        assert_eq!(of("pom"), Some(Family::PerPixel));
        assert_eq!(of("vertex-lit"), None);
    }

    fn row(t: &str, size: u32, cpu: f64, screen: Option<f64>) -> Row {
        Row {
            key: format!("{t}/{size}/{cpu}"),
            study: "crossover".into(),
            scene: "s".into(),
            elevation_deg: Some(30.0),
            width: size,
            height: size,
            height_scale_factor: 1.0,
            technique: t.into(),
            params: "default".into(),
            gpu_ms: 1000.0 - cpu,
            cpu_ms: Some(cpu),
            compared_pixels: Some(100),
            screen_p99_pixels: screen,
            ..Default::default()
        }
    }

    #[test]
    fn the_search_takes_each_familys_cheapest_within_budget_and_finds_the_crossing() {
        let view = |c: u32| CoverageView {
            coverage: c,
            size: [c, c],
            extent_px: c as f64,
        };
        let plan = CrossoverPlan {
            scenes: vec![CrossoverPlanScene {
                name: "s".into(),
                elevation: Some(30.0),
                curved: false,
                views: vec![view(64), view(256), view(1024)],
            }],
            budgets_px: vec![1.0],
            cost: CostFigure::CpuMs,
            candidates: vec![],
        };
        let rows = vec![
            // 64: per-pixel 1 ms, displacement 4 ms; a cheaper tess row
            // misses the budget and one has an infinite p99.
            row("pom", 64, 1.0, Some(0.5)),
            row("tess-displacement", 64, 4.0, Some(0.9)),
            row("tess-displacement", 64, 2.0, Some(1.5)),
            row("mesh-displacement", 64, 0.5, None),
            // 256: equal cost ratio 1 is not a crossing by itself.
            row("pom", 256, 8.0, Some(0.5)),
            row("tess-displacement", 256, 4.0, Some(0.9)),
            // 1024: only displacement meets it.
            row("pom", 1024, 64.0, Some(1.2)),
            row("tess-displacement", 1024, 8.0, Some(1.0)),
        ];
        let l = &lines(&plan, &rows)[0];
        let best: Vec<[Option<f64>; 2]> = l
            .points
            .iter()
            .map(|p| p.best.clone().map(|c| c.map(|c| c.cost)))
            .collect();
        assert_eq!(
            best,
            vec![
                [Some(4.0), Some(1.0)],
                [Some(4.0), Some(8.0)],
                [Some(8.0), None]
            ]
        );
        assert_eq!(
            l.winners(),
            vec![
                Some(Family::PerPixel),
                Some(Family::Displacement),
                Some(Family::Displacement)
            ]
        );
        // ln(4/1) at ln 64 and ln(4/8) at ln 256: zero at 64 * 4^(ln4/ln8).
        let x = l.crossings();
        assert_eq!(x.len(), 1);
        let expect = (64f64.ln() + 4f64.ln() * 4f64.ln() / (4f64.ln() + 2f64.ln())).exp();
        assert!((x[0].0 - expect).abs() < 1e-9, "{x:?} vs {expect}");
        assert_eq!(x[0].1, Family::Displacement);
        // Cost by timestamps instead reverses every comparison here.
        let gpu = CrossoverPlan {
            cost: CostFigure::GpuMs,
            ..plan.clone()
        };
        assert_eq!(
            lines(&gpu, &rows)[0].winners()[0],
            Some(Family::Displacement)
        );
    }

    #[test]
    fn the_extent_is_the_projected_relief_and_scales_with_the_frame() {
        let text = r#"
[image]
size = [256, 256]
[camera]
kind = "orbit"
elevation_deg = 90
azimuth_deg = 0
distance = 2.6
target = [0.0, 0.0, 0.0]
fov_deg = 45
[[lights]]
kind = "directional"
direction = [0.0, 1.0, 0.0]
[materials.m]
technique = "normal"
height = { kind = "bricks", size = 64 }
height_scale = 0.04
z0 = 1.0
[[objects]]
surface = { kind = "plane", size = [2.0, 2.0] }
material = "m"
"#;
        let scene = crate::scene::desc::SceneDesc::load_str(
            text.to_string(),
            std::path::Path::new("x.toml"),
            std::path::Path::new("."),
            &[],
            &technique::Catalog,
        )
        .expect("scene");
        // Seen straight down, the top (z0 = 1: the base itself) spans 2
        // units at depth 2.6 of a 2 * 2.6 * tan(22.5 deg) view.
        let e = screen_extent(&scene).unwrap();
        let expect = 256.0 * 2.0 / (2.0 * 2.6 * 22.5f64.to_radians().tan());
        assert!((e - expect).abs() < 1e-6, "{e} vs {expect}");
        let size = size_for(scene.desc.image.size, e, 100);
        let mut at = scene.clone();
        at.desc.image.size = size;
        assert!((screen_extent(&at).unwrap() - 100.0).abs() < 0.5);
    }
}
