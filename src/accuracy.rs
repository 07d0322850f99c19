//! How far a technique is from the truth, on the same scene, camera and maps.
//!
//! [`measure`] renders the scene with the analysis targets on, computes (or
//! loads) the ground truth, and reports every metric: image error (FLIP,
//! PSNR, SSIM over the whole frame and over the interior, away from
//! silhouettes) and geometric error (uv landing error in texels and pixels,
//! hit/miss disagreement, ray-distance error, shading-normal error), overall and binned by
//! incidence angle. The JSON keys of [`AccuracyReport`] are stable.

use crate::metrics::cost::{CostModel, cost_model};
use crate::metrics::geometry::{
    CrossChart, GeometryMetrics, HitClass, IncidenceBin, Percentiles, decode_analysis,
    decode_normals, edge_entry_mask, geometry_metrics, interior_mask, masked_geometry_metrics,
    normal_error_deg,
};
use crate::metrics::{FlipStats, compare};
use crate::reference::ReferenceError;
use crate::reference::truth::{
    GroundTruth, TruthGeometry, TruthOptions, ground_truth, truth_objects,
};
use crate::render::renderer::{RenderError, RenderOptions, RenderOutput, Renderer};
use crate::scene::desc::LoadedScene;
use image::RgbaImage;
use serde::{Deserialize, Serialize};

/// Pixels a ground-truth silhouette must be away for the interior mask.
pub const INTERIOR_MARGIN_PX: u32 = 2;

/// Options of [`measure`].
#[derive(Clone, Debug, Default)]
pub struct AccuracyOptions {
    /// How the ground truth is traced (shadows, exact normals) and where it is cached.
    pub truth: TruthOptions,
    /// Timed frames for the cost figure (0: untimed).
    pub timed_frames: u32,
}

/// Every figure `asperity accuracy --json` prints. Keys are stable.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct AccuracyReport {
    /// The scene file, as given.
    pub scene: String,
    /// Technique of each material, `material=technique`.
    pub techniques: Vec<String>,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// uv landing error, height-map texels, over the compared pixels where
    /// both landed on the same uv chart (the others: `cross_chart`).
    pub uv_error_texels: Percentiles,
    /// Landing error reprojected to the screen, pixels.
    pub uv_error_pixels: Percentiles,
    /// The compared pixels landed on another uv chart than the truth's (an
    /// imported mesh's uv seams): their count, fraction of the compared
    /// pixels and ray-distance error (world units), outside
    /// `uv_error_texels`.
    #[serde(default)]
    pub cross_chart: CrossChart,
    /// Fraction of covered pixels where technique and truth disagree on hit, miss or object.
    pub hit_miss_disagreement: f64,
    /// Screen error over every covered pixel, a hit/miss or object
    /// disagreement counting as infinite
    /// ([`crate::metrics::geometry::GeometryMetrics::screen_error_pixels`]):
    /// the figure a pixel budget is checked against. In JSON an infinite
    /// percentile is `null`.
    #[serde(default)]
    pub screen_error_pixels: Percentiles,
    /// Ray-distance error `|d_gpu - d_gt|`, world units.
    pub distance_error: Percentiles,
    /// Shading-normal error, degrees: the angle between the normal the
    /// technique lit with (the analysis variant's normal target) and the
    /// truth's shading normal at its landed point (the derived normal map
    /// there by default; the relief's exact normal with `exact_normals`),
    /// over the pixels where both hit the same object and the technique
    /// lit with a normal (none for vertex-lit and emboss: `count` 0).
    #[serde(default)]
    pub normal_error_deg: Percentiles,
    /// Pixels where both hit the same object (the sample of the three error figures).
    pub compared_pixels: u64,
    /// Against the truth the options asked for: shaded with the derived
    /// normal map by default, with the exact normals of the displaced
    /// surface with `exact_normals`.
    pub flip: FlipStats,
    /// Whole-frame FLIP against the truth shaded with the exact normals of
    /// the displaced surface (the real surface) and against the truth
    /// shaded with the derived normal map (what the normal-mapped
    /// techniques aim at); one of the two is `flip`. `null` unless asked
    /// for ([`Accuracy::add_both_truths`]; `asperity accuracy` always asks).
    pub flip_exact_normals: Option<FlipStats>,
    /// Whole-frame FLIP against the truth shaded with the derived normal map (see
    /// `flip_exact_normals`).
    pub flip_derived_normal_map: Option<FlipStats>,
    /// FLIP over the interior pixels (at least [`INTERIOR_MARGIN_PX`] from a silhouette); `null`
    /// when there are none.
    pub flip_interior: Option<FlipStats>,
    /// dB; `null` when the images are identical.
    pub psnr: Option<f64>,
    /// PSNR over the interior pixels, dB; `null` when identical or there are no interior pixels.
    pub psnr_interior: Option<f64>,
    /// Whole-frame SSIM (the minimum over R, G, B; ranks images, not comparable across tools).
    pub ssim: f64,
    /// Largest whole-frame difference of any RGB channel, 8-bit steps.
    pub max_abs_lsb: u8,
    /// Pixels in the interior mask.
    pub interior_pixels: u64,
    /// The pixels whose truth ray entered through a plane's side.
    #[serde(default)]
    pub edge_entry: EdgeEntryGroup,
    /// uv and pixel errors (and mean FLIP) per 10° bin of the truth's incidence angle.
    pub by_incidence: Vec<IncidenceBin>,
    /// Whether the ground truth came from the cache.
    pub truth_cache_hit: bool,
    /// Seconds spent getting the truth: the trace, or the cache read on a hit.
    pub truth_seconds: f64,
    /// Median GPU time of a timed frame, ms (`null` when untimed).
    pub gpu_ms_median: Option<f64>,
    /// Median wall-clock time of a timed frame, ms (`null` when untimed).
    pub wall_ms_median: Option<f64>,
    /// Median process CPU ms per timed frame ([`crate::render::renderer::FrameTiming::cpu_ms`]).
    pub cpu_ms_median: Option<f64>,
    /// The device-independent cost of the analysis render, counted in its
    /// fragment stage ([`crate::metrics::cost`]): texture instructions and
    /// search steps per covered pixel, and the steps' block maxima (the
    /// divergence SIMD8 and SIMD32 pay). `null` in reports written before
    /// it was recorded.
    #[serde(default)]
    pub cost_model: Option<CostModel>,
}

/// The edge-entry group of [`AccuracyReport`]: the pixels whose truth ray
/// entered the relief through a plane's side (a wall hit with
/// `relief_sides = "walls"`, a ray under an open sheet's edge with
/// `"open"`), beside the whole frame and the interior. With no such pixel
/// every percentile is `null` (JSON) and `n/a` (text).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct EdgeEntryGroup {
    /// Truth pixels in the group.
    pub pixels: u64,
    /// Of them, wall hits.
    pub wall_pixels: u64,
    /// Of them, open side entries.
    pub open_entry_pixels: u64,
    /// Of the group's pixels, where the technique draws the same object.
    pub compared_pixels: u64,
    /// Fraction of the group's pixels the technique misses or gives another
    /// object (`null` with no pixels).
    pub hit_miss_disagreement: Option<f64>,
    /// uv landing error, texels, over the compared pixels.
    pub uv_error_texels: Percentiles,
    /// Landing error reprojected to the screen, pixels.
    pub uv_error_pixels: Percentiles,
    /// Ray-distance error, world units.
    pub distance_error: Percentiles,
    /// FLIP over the group's pixels (`null` with none).
    pub flip: Option<FlipStats>,
}

/// One measurement: the report and what it was computed from.
pub struct Accuracy {
    /// The figures.
    pub report: AccuracyReport,
    /// The technique's render, with its analysis targets.
    pub render: RenderOutput,
    /// The ground truth it was compared with.
    pub truth: GroundTruth,
    /// The full geometric metrics (the report holds a copy of the summary).
    pub geometry: GeometryMetrics,
}

impl Accuracy {
    /// Fills [`AccuracyReport::flip_exact_normals`] and
    /// [`AccuracyReport::flip_derived_normal_map`]: traces (or loads) the
    /// truth with the other shading normals than `truth`, the options this
    /// measurement's truth came from, and compares the same render with it.
    pub fn add_both_truths(
        &mut self,
        scene: &LoadedScene,
        truth: &TruthOptions,
    ) -> Result<(), RenderError> {
        let mut other = truth.clone();
        other.exact_normals = !truth.exact_normals;
        let other_truth = ground_truth(scene, &other).map_err(truth_input)?;
        let flip_other = compare(&other_truth.color, &self.render.color, None)
            .map_err(|e| RenderError::Input(e.to_string()))?
            .metrics
            .flip;
        let (exact, derived) = if truth.exact_normals {
            (self.report.flip, flip_other)
        } else {
            (flip_other, self.report.flip)
        };
        self.report.flip_exact_normals = Some(exact);
        self.report.flip_derived_normal_map = Some(derived);
        Ok(())
    }
}

/// A truth error is a bad input the scene points at (the renderer's input
/// error here), or a non-finite value the truth produced (internal).
fn truth_input(e: ReferenceError) -> RenderError {
    match e {
        ReferenceError::Internal(m) => RenderError::Internal(format!("ground truth: {m}")),
        e => RenderError::Input(e.to_string()),
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// `technique = "auto"`'s measurer ([`crate::render::auto::MeasureFn`]): a
/// candidate scene rendered with the analysis targets by `renderer` against
/// its exact truth (traced with `truth`), its p99 screen error in pixels
/// (`None`: a hit/miss disagreement), as a sweep's row counts it.
pub fn auto_measurer<'a>(
    renderer: &'a Renderer,
    truth: &'a TruthOptions,
) -> impl FnMut(&LoadedScene) -> Result<Option<f64>, String> + 'a {
    move |scene| {
        let opts = AccuracyOptions {
            truth: truth.clone(),
            timed_frames: 0,
        };
        let a = measure(renderer, scene, &opts).map_err(|e| e.to_string())?;
        Ok(a.report.screen_error_pixels.p99.filter(|e| e.is_finite()))
    }
}

/// `scene` with every `technique = "auto"` material resolved, auto
/// measuring where its prediction is uncertain ([`auto_measurer`]); the
/// scene as given when it has none.
pub fn resolve_auto(
    renderer: &Renderer,
    scene: &LoadedScene,
    truth: &TruthOptions,
) -> Result<crate::render::auto::Resolved, RenderError> {
    let mut m = auto_measurer(renderer, truth);
    crate::render::auto::resolve_measured(scene, &Default::default(), Some(&mut m))
        .map_err(|e| RenderError::Input(e.0))
}

/// Renders `scene` with analysis, traces the truth, and compares them.
pub fn measure(
    renderer: &Renderer,
    scene: &LoadedScene,
    options: &AccuracyOptions,
) -> Result<Accuracy, RenderError> {
    let truth = ground_truth(scene, &options.truth).map_err(truth_input)?;
    let (report, render, geometry, _) = measure_against(renderer, scene, &truth, options)?;
    Ok(Accuracy {
        report,
        render,
        truth,
        geometry,
    })
}

/// [`measure`] against a truth the caller already holds (a benchmark
/// computes it once per resolved scene and measures every technique
/// against it); `truth` must come from [`ground_truth`] on this scene, with
/// only techniques and tunables changed since. `options.truth` is unused.
/// Also returns the whole frame's FLIP map in the magma colour map (what a
/// sweep's report shows beside the render and the truth).
pub fn measure_against(
    renderer: &Renderer,
    scene: &LoadedScene,
    truth: &GroundTruth,
    options: &AccuracyOptions,
) -> Result<(AccuracyReport, RenderOutput, GeometryMetrics, RgbaImage), RenderError> {
    let render = renderer.render(
        scene,
        &RenderOptions {
            analysis: true,
            timed_frames: options.timed_frames,
            ..Default::default()
        },
    )?;
    if (render.color.width(), render.color.height()) != (truth.width, truth.height) {
        return Err(RenderError::Input(format!(
            "the truth is {}x{} but the render is {}x{}",
            truth.width,
            truth.height,
            render.color.width(),
            render.color.height()
        )));
    }
    let (objects, _) = truth_objects(scene).map_err(truth_input)?;
    let (w, h) = (truth.width, truth.height);
    let samples = truth.samples();
    let technique = match (&render.landed, &render.base_uv) {
        (Some(l), Some(b)) => decode_analysis(l, b),
        _ => {
            return Err(RenderError::Input(
                "the render produced no analysis targets".into(),
            ));
        }
    };
    let normal_error = match &render.normal {
        Some(n) => {
            let truth_normals: Vec<Option<(u32, glam::DVec3)>> = truth
                .pixels
                .iter()
                .map(|p| p.map(|p| (p.sample.object, p.normal)))
                .collect();
            normal_error_deg(
                render.camera.view_matrix().inverse(),
                &truth_normals,
                &decode_normals(&technique, n),
            )
        }
        None => Percentiles::default(),
    };
    let metrics_err = |e: crate::metrics::MetricsError| RenderError::Input(e.to_string());
    let whole = compare(&truth.color, &render.color, None).map_err(metrics_err)?;
    let mask = interior_mask(&samples, w, h, INTERIOR_MARGIN_PX);
    let interior_pixels = mask.iter().filter(|m| **m).count() as u64;
    let interior = if interior_pixels > 0 {
        Some(compare(&truth.color, &render.color, Some(&mask)).map_err(metrics_err)?)
    } else {
        None
    };
    let geometry = geometry_metrics(
        &render.camera,
        &samples,
        &technique,
        &TruthGeometry(&objects),
        Some(&whole.flip_values),
    );
    let edge_mask = edge_entry_mask(&samples);
    let edge = masked_geometry_metrics(
        &render.camera,
        &samples,
        &technique,
        &TruthGeometry(&objects),
        &edge_mask,
    );
    let count = |c: HitClass| samples.iter().flatten().filter(|s| s.class == c).count() as u64;
    let edge_pixels = edge_mask.iter().filter(|m| **m).count() as u64;
    let edge_entry = EdgeEntryGroup {
        pixels: edge_pixels,
        wall_pixels: count(HitClass::Wall),
        open_entry_pixels: count(HitClass::EdgeEntry),
        compared_pixels: edge.compared_pixels,
        hit_miss_disagreement: (edge_pixels > 0).then_some(edge.hit_miss_disagreement),
        uv_error_texels: edge.uv_error_texels,
        uv_error_pixels: edge.uv_error_pixels,
        distance_error: edge.distance_error,
        flip: if edge_pixels > 0 {
            Some(
                compare(&truth.color, &render.color, Some(&edge_mask))
                    .map_err(metrics_err)?
                    .metrics
                    .flip,
            )
        } else {
            None
        },
    };
    let report = AccuracyReport {
        scene: scene.file.display().to_string(),
        techniques: render
            .plan
            .materials
            .iter()
            .map(|m| format!("{}={}", m.name, m.technique))
            .collect(),
        width: w,
        height: h,
        uv_error_texels: geometry.uv_error_texels,
        uv_error_pixels: geometry.uv_error_pixels,
        cross_chart: geometry.cross_chart.clone(),
        hit_miss_disagreement: geometry.hit_miss_disagreement,
        screen_error_pixels: geometry.screen_error_pixels,
        distance_error: geometry.distance_error,
        normal_error_deg: normal_error,
        compared_pixels: geometry.compared_pixels,
        flip: whole.metrics.flip,
        flip_exact_normals: None,
        flip_derived_normal_map: None,
        flip_interior: interior.as_ref().map(|c| c.metrics.flip),
        psnr: finite(whole.metrics.psnr),
        psnr_interior: interior.as_ref().and_then(|c| finite(c.metrics.psnr)),
        ssim: whole.metrics.ssim,
        max_abs_lsb: whole.metrics.max_abs_lsb,
        interior_pixels,
        edge_entry,
        by_incidence: geometry.by_incidence.clone(),
        truth_cache_hit: truth.cache_hit,
        truth_seconds: truth.seconds,
        gpu_ms_median: render.timing.median_gpu_ms(),
        wall_ms_median: render.timing.median_wall_ms(),
        cpu_ms_median: render.timing.median_cpu_ms(),
        cost_model: match (&render.cost, &render.base_uv) {
            (Some(c), Some(b)) => cost_model(c, b, w, h),
            _ => None,
        },
    };
    Ok((report, render, geometry, whole.flip_map))
}

impl AccuracyReport {
    /// The human-readable report.
    pub fn text(&self) -> String {
        let v = |x: Option<f64>| x.map_or("n/a".into(), |v| format!("{v:.4}"));
        let p = |x: &Percentiles| {
            format!(
                "p50 {}  p95 {}  p99 {}  max {}",
                v(x.p50),
                v(x.p95),
                v(x.p99),
                v(x.max)
            )
        };
        let mut s = format!(
            "{} ({}x{}): {}\n",
            self.scene,
            self.width,
            self.height,
            self.techniques.join(", ")
        );
        s.push_str(&format!(
            "  uv error, texels:   {}\n",
            p(&self.uv_error_texels)
        ));
        s.push_str(&format!(
            "  uv error, pixels:   {}\n",
            p(&self.uv_error_pixels)
        ));
        let c = &self.cross_chart;
        if c.pixels > 0 {
            s.push_str(&format!(
                "  cross-chart:        {} px ({:.4} of compared) landed on another uv chart than the truth, outside the texel figure; their distance error: {}\n",
                c.pixels,
                c.fraction,
                p(&c.distance_error)
            ));
        }
        s.push_str(&format!(
            "  screen error, px:   {} (every covered pixel; a hit/miss disagreement is inf)\n",
            p(&self.screen_error_pixels)
        ));
        s.push_str(&format!(
            "  distance error:     {}\n",
            p(&self.distance_error)
        ));
        s.push_str(&format!(
            "  normal error, deg:  {} ({} px lit with a normal)\n",
            p(&self.normal_error_deg),
            self.normal_error_deg.count
        ));
        s.push_str(&format!(
            "  hit/miss disagreement: {:.5} ({} pixels compared)\n",
            self.hit_miss_disagreement, self.compared_pixels
        ));
        if self.compared_pixels == 0 {
            s.push_str(
                "  nothing compared: no pixel where the render and the truth hit the same object, so every uv and distance figure is n/a\n",
            );
        }
        s.push_str(&format!(
            "  FLIP mean {:.5} p95 {:.5} p99 {:.5}\n",
            self.flip.mean, self.flip.p95, self.flip.p99
        ));
        if let (Some(e), Some(d)) = (&self.flip_exact_normals, &self.flip_derived_normal_map) {
            s.push_str(&format!(
                "  FLIP mean by truth: exact surface normals {:.5}, derived normal map {:.5}\n",
                e.mean, d.mean
            ));
        }
        if let Some(f) = &self.flip_interior {
            s.push_str(&format!(
                "  FLIP interior ({} px) mean {:.5} p95 {:.5} p99 {:.5}\n",
                self.interior_pixels, f.mean, f.p95, f.p99
            ));
        }
        let e = &self.edge_entry;
        s.push_str(&format!(
            "  edge entry ({} px: {} wall, {} open side): hit/miss disagreement {}, uv error, texels: {}, FLIP mean {}\n",
            e.pixels,
            e.wall_pixels,
            e.open_entry_pixels,
            e.hit_miss_disagreement.map_or("n/a".into(), |d| format!("{d:.5}")),
            p(&e.uv_error_texels),
            e.flip.map_or("n/a".into(), |f| format!("{:.5}", f.mean)),
        ));
        s.push_str(&format!(
            "  PSNR {} dB  SSIM {:.5}  max {} LSB\n",
            self.psnr.map_or("inf".into(), |v| format!("{v:.2}")),
            self.ssim,
            self.max_abs_lsb
        ));
        s.push_str("  by incidence (deg: pixels, uv p95 texels, FLIP mean):\n");
        for b in &self.by_incidence {
            if b.uv_error_texels.count == 0 {
                continue;
            }
            s.push_str(&format!(
                "    {:>2}-{:<2}: {:>7}  {}  {}\n",
                b.from_deg,
                b.to_deg,
                b.uv_error_texels.count,
                v(b.uv_error_texels.p95),
                b.flip_mean.map_or("-".into(), |f| format!("{f:.5}"))
            ));
        }
        s.push_str(&format!(
            "  truth: {} in {:.2} s\n",
            if self.truth_cache_hit {
                "cache hit"
            } else {
                "traced"
            },
            self.truth_seconds
        ));
        if let Some(m) = &self.cost_model {
            s.push_str(&format!(
                "  cost model ({} px): {:.2} texture instructions a pixel ({:.2} gathers), steps mean {:.2}, max {}, block max mean 4x2 {:.2}, 8x4 {:.2}\n",
                m.covered_pixels,
                m.fetches_per_pixel,
                m.gathers_per_pixel,
                m.steps_mean,
                m.steps_max,
                m.steps_max_block8,
                m.steps_max_block32
            ));
        }
        if let (Some(g), Some(wl)) = (self.gpu_ms_median, self.wall_ms_median) {
            s.push_str(&format!(
                "  cost: GPU median {g:.3} ms, wall median {wl:.3} ms{}\n",
                self.cpu_ms_median
                    .map_or(String::new(), |c| format!(", process CPU median {c:.3} ms"))
            ));
        }
        s
    }
}
