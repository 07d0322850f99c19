//! The benchmark sweep: every technique on the same scenes, cost against
//! error, with the Pareto frontier and the survey's claims checked.
//!
//! [`run`] expands a sweep file ([`sweep`]), measures each configuration
//! and appends its row at once ([`record`]); then [`report`] writes the
//! plots, `frontier.md` and `claims.md` from every row in the folder.
//!
//! Per configuration: one render without analysis targets, one untimed
//! warm-up frame (the first submission of a pipeline pays llvmpipe's JIT)
//! then `timed_frames` frames, each between a top-of-pipe and a
//! bottom-of-pipe timestamp, with the submit-to-fence wall time beside it
//! and the pipeline statistics of the pass; then one render with analysis
//! targets measured against the ground truth, which is computed (or read
//! from the disk cache) once per resolved scene — every axis but technique
//! and tunables — and held while that scene's configurations run.
//!
//! The context the caller passes decides validation; the CLI has it off
//! unless `--validation` is given
//! and `meta.json` records what the context had.

pub mod auto_check;
pub mod claims;
pub mod config;
pub mod crossover;
pub mod frontier;
pub mod groups;
pub mod html;
pub mod merge;
pub mod profile;
pub mod record;
pub mod report;
pub mod shard;
pub mod sweep;
pub mod sweep_file;

use crate::accuracy::{AccuracyOptions, measure_against};
use crate::error::UserFault;
use crate::gpu::PIPELINE_STATISTICS_NAMES;
use crate::reference::truth::{GroundTruth, TruthOptions, ground_truth};
use crate::render::plan::UploadKind;
use crate::render::renderer::{RenderError, RenderOptions, Renderer};
use config::{Config, ErrorMetric};
use record::{FullRecord, RecordError, Results, Row};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use sweep::Sweep;
use sweep_file::SweepError;

/// Why a benchmark run stopped.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The sweep file is unreadable or invalid.
    #[error(transparent)]
    Sweep(#[from] SweepError),
    /// The results folder could not be opened or appended to.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// Rendering the configuration failed. Not `source`: the line already
    /// carries the error, once.
    #[error("{key}: {error}")]
    Render {
        /// The configuration's key.
        key: String,
        /// What the renderer reported.
        error: RenderError,
    },
    /// The configuration's scene (with its `--set` overrides) failed to load.
    #[error("{key}: {message}")]
    Scene {
        /// The configuration's key.
        key: String,
        /// The scene error, as text.
        message: String,
    },
    /// Writing `meta.json` or the reports (plots, `frontier.md`, `claims.md`) failed.
    #[error("{0}")]
    Output(String),
    /// Another run holds the output folder's lock.
    #[error(transparent)]
    Lock(#[from] crate::io::LockError),
}

/// A bad sweep file, scene or folder.
impl UserFault for BenchError {
    fn is_user_error(&self) -> bool {
        match self {
            BenchError::Sweep(_) | BenchError::Scene { .. } | BenchError::Lock(_) => true,
            BenchError::Record(RecordError::Exists(_) | RecordError::Unreadable(_)) => true,
            BenchError::Render { error, .. } => error.is_user_error(),
            _ => false,
        }
    }
}

/// Options of [`run`].
#[derive(Clone, Debug, Default)]
pub struct BenchOptions {
    /// Output folder for `results.csv`, `results.jsonl`, `meta.json` and the reports; created if
    /// missing.
    pub out: PathBuf,
    /// Continue the rows already in `out` (skipping their keys) instead of refusing a non-empty
    /// folder.
    pub resume: bool,
    /// Stop after measuring this many configurations (the rest stay for a
    /// `--resume`).
    pub limit: Option<usize>,
    /// Ground-truth disk cache (`None`: compute in memory only).
    pub truth_cache: Option<PathBuf>,
    /// Where the sweep reports its progress: the stage `bench`, counted in
    /// configurations, and one note per configuration measured and truth
    /// traced; `None` reports nothing.
    pub progress: crate::io::ProgressSink,
    /// Skip plots, `frontier.md` and `claims.md`.
    pub no_report: bool,
    /// The git checkout whose commit `meta.json` records (`None`: the
    /// commit the library was built from, [`BUILD_COMMIT`]).
    pub source_dir: Option<PathBuf>,
    /// Run only this part of the sweep ([`shard::Shard`]; `None`: all of it).
    pub shard: Option<shard::Shard>,
}

/// What a run did.
#[derive(Clone, Debug, Serialize)]
pub struct BenchSummary {
    /// Configurations the sweep expands to.
    pub configurations: usize,
    /// Configurations measured by this run.
    pub measured: usize,
    /// Configurations skipped because `--resume` found their key already recorded.
    pub skipped_present: usize,
    /// Left for a later `--resume` (a `limit` stopped the run).
    pub remaining: usize,
    /// Wall time of the whole run, reports included, seconds.
    pub seconds: f64,
    /// The sweep's notes (skipped techniques, thinning) followed by the report writer's.
    pub notes: Vec<String>,
}

/// Seconds one configuration is expected to take, before any is measured:
/// fitted on lavapipe with 2 threads (two renders, metrics at the frame's
/// size, one pipeline compile per technique).
fn estimate_seconds(c: &Config, frames: u32) -> f64 {
    let mpix = (c.size[0] as f64 * c.size[1] as f64) / 1e6;
    0.25 + mpix * (1.2 + 0.01 * frames as f64)
}

/// Ground-truth tracing, estimated the same way, per distinct truth.
fn estimate_truth_seconds(c: &Config) -> f64 {
    let mpix = (c.size[0] as f64 * c.size[1] as f64) / 1e6;
    1.0 + 25.0 * mpix
}

fn eta(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

fn summary_stats(v: &[f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let med = if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    };
    (med, s[0], s[n - 1])
}

/// The measurement of one configuration.
pub struct Measured {
    /// The row appended to the results files.
    pub row: Row,
    /// Every timed frame's GPU interval, ms.
    pub gpu_frames: Vec<f64>,
    /// Every timed frame's submit-to-fence wall time, ms.
    pub wall_frames: Vec<f64>,
    /// Every upload of the cost render, in upload order.
    pub uploads: Vec<crate::render::plan::Upload>,
    /// The analysis render's colour (what the truth was compared with).
    pub color: image::RgbaImage,
    /// Its FLIP map against the truth, in the magma colour map.
    pub flip_map: image::RgbaImage,
    /// The full accuracy report of the analysis render against the truth.
    pub accuracy: crate::accuracy::AccuracyReport,
}

/// Milliseconds to rebuild every precomputed map of `plan`'s materials
/// from their height maps with no cache
/// ([`crate::render::derived::rebuild_seconds`]).
fn rebuild_ms(
    scene: &crate::scene::desc::LoadedScene,
    plan: &crate::render::plan::Plan,
) -> Result<f64, RenderError> {
    let mut seconds = 0.0;
    for pm in &plan.materials {
        if pm.derived.is_empty() {
            continue;
        }
        let Some(m) = scene.desc.materials.get(&pm.name) else {
            continue;
        };
        let internal = |e: String| RenderError::Internal(format!("rebuild: {e}"));
        let height = match crate::scene::maps::material_height(scene, &pm.name, m)
            .map_err(|e| internal(e.to_string()))?
        {
            Some(h) => h,
            None => crate::surface::HeightMap::from_fn(
                1,
                1,
                crate::surface::BitDepth::Sixteen,
                |_, _| 0.0,
            )
            .map_err(|e| internal(e.to_string()))?,
        };
        for d in &pm.derived {
            seconds += crate::render::derived::rebuild_seconds(d, m, &height, &pm.derived_for)?;
        }
    }
    Ok(seconds * 1e3)
}

/// Measures one configuration against `truth` (which must be this
/// configuration's [`Config::truth_key`]'s).
pub fn measure_config(
    renderer: &Renderer,
    c: &Config,
    truth: &GroundTruth,
    frames: u32,
    metric: ErrorMetric,
) -> Result<Measured, BenchError> {
    let start = Instant::now();
    let scene = c.load().map_err(|e| BenchError::Scene {
        key: c.key.clone(),
        message: e.to_string(),
    })?;
    let render_err = |error| BenchError::Render {
        key: c.key.clone(),
        error,
    };
    let cost = renderer
        .render(
            &scene,
            &RenderOptions {
                analysis: false,
                timed_frames: frames,
                ..Default::default()
            },
        )
        .map_err(render_err)?;
    let (report, analysis, _, flip_map) = measure_against(
        renderer,
        &scene,
        truth,
        &AccuracyOptions {
            truth: TruthOptions::default(),
            timed_frames: 0,
        },
    )
    .map_err(render_err)?;
    let rebuild_ms = if c.study == config::Study::Claims {
        Some(rebuild_ms(&scene, &cost.plan).map_err(render_err)?)
    } else {
        None
    };
    let (gpu, gpu_min, gpu_max) = summary_stats(&cost.timing.gpu_ms);
    let (wall, wall_min, wall_max) = summary_stats(&cost.timing.wall_ms);
    let statistics: std::collections::BTreeMap<String, u64> = cost
        .statistics
        .iter()
        .map(|(k, v)| (k.to_string(), *v))
        .collect();
    let fragments = statistics
        .get(PIPELINE_STATISTICS_NAMES[7])
        .copied()
        .unwrap_or(0);
    let plan = &cost.plan;
    let bytes_textures = plan.bytes_of(|k| matches!(k, UploadKind::Texture { .. }));
    let bytes_geometry = plan.bytes_of(|k| matches!(k, UploadKind::Buffer));
    let bytes_uniforms = plan.bytes_of(|k| matches!(k, UploadKind::Uniform));
    let error = match metric {
        ErrorMetric::FlipMean => Some(report.flip.mean),
        ErrorMetric::FlipP99 => Some(report.flip.p99),
        ErrorMetric::UvP99Texels => report.uv_error_texels.p99,
    };
    let row = Row {
        key: c.key.clone(),
        study: c.study.word().into(),
        scene: c.scene.clone(),
        elevation_deg: c.elevation_deg,
        width: c.size[0],
        height: c.size[1],
        height_scale_factor: c.height_scale_factor,
        shadows: c.shadows,
        technique: c.technique.to_string(),
        params: c.params_label(),
        preset: c.preset.clone(),
        gpu_ms: gpu,
        gpu_ms_min: gpu_min,
        gpu_ms_max: gpu_max,
        wall_ms: wall,
        wall_ms_min: wall_min,
        wall_ms_max: wall_max,
        cpu_ms: cost.timing.median_cpu_ms(),
        timed_frames: frames,
        fragments,
        ns_per_fragment: (fragments > 0).then(|| gpu * 1e6 / fragments as f64),
        statistics,
        bytes_textures,
        bytes_geometry,
        bytes_uniforms,
        bytes_total: bytes_textures + bytes_geometry + bytes_uniforms,
        compared_pixels: Some(report.compared_pixels),
        uv_p50_texels: report.uv_error_texels.p50,
        uv_p95_texels: report.uv_error_texels.p95,
        uv_p99_texels: report.uv_error_texels.p99,
        uv_max_texels: report.uv_error_texels.max,
        uv_p99_pixels: report.uv_error_pixels.p99,
        screen_p99_pixels: report.screen_error_pixels.p99.filter(|e| e.is_finite()),
        hit_miss_disagreement: report.hit_miss_disagreement,
        distance_p99: report.distance_error.p99,
        flip_mean: report.flip.mean,
        flip_p95: report.flip.p95,
        flip_p99: report.flip.p99,
        flip_interior_mean: report.flip_interior.map(|f| f.mean),
        psnr: report.psnr,
        ssim: report.ssim,
        max_abs_lsb: report.max_abs_lsb,
        error,
        error_metric: metric.name().into(),
        truth_seconds: truth.seconds,
        seconds: start.elapsed().as_secs_f64(),
        device: Some(renderer.context().info().name.clone()),
        rebuild_ms,
        fetches_per_pixel: report.cost_model.map(|m| m.fetches_per_pixel),
        steps_mean: report.cost_model.map(|m| m.steps_mean),
        steps_max_block8: report.cost_model.map(|m| m.steps_max_block8),
        steps_max_block32: report.cost_model.map(|m| m.steps_max_block32),
    };
    Ok(Measured {
        row,
        gpu_frames: cost.timing.gpu_ms,
        wall_frames: cost.timing.wall_ms,
        uploads: cost.plan.uploads,
        accuracy: report,
        color: analysis.color,
        flip_map,
    })
}

/// The commit the library was built from (build.rs: `git rev-parse HEAD`
/// of its checkout, `-dirty` where the files the build reads differed from
/// it; the environment's `ASPERITY_BUILD_COMMIT` at build time where set;
/// else "unknown"), wherever the binary runs.
pub const BUILD_COMMIT: &str = env!("ASPERITY_BUILD_COMMIT");

/// The commit the git checkout at `dir` is at (`git rev-parse`, `-dirty`
/// with uncommitted changes to tracked files), or "unknown".
pub fn commit(dir: &Path) -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(dir)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "HEAD"]) {
        Some(c) if !c.is_empty() => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{c}-dirty") } else { c }
        }
        _ => "unknown".into(),
    }
}

/// UTC now as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86400), secs.rem_euclid(86400));
    // Civil from days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

fn write_meta(
    renderer: &Renderer,
    sweep: &Sweep,
    options: &BenchOptions,
    configurations: usize,
) -> Result<(), BenchError> {
    let out = options.out.as_path();
    let source_dir = options.source_dir.as_deref();
    // The sweep as it was run, so `asperity report` rebuilds the reports
    // (and checks merged shards ran the same sweep) without it.
    let sweep_text = crate::io::read_input_text(&sweep.file, sweep::MAX_SWEEP_BYTES).ok();
    let sweep_path = std::fs::canonicalize(&sweep.file).unwrap_or_else(|_| sweep.file.clone());
    let info = renderer.context().info();
    let path = out.join("meta.json");
    let previous: Vec<serde_json::Value> = record::read_meta(out)
        .map(|mut v| {
            let mut runs = v
                .get_mut("previous_runs")
                .and_then(|r| r.as_array_mut())
                .map(std::mem::take)
                .unwrap_or_default();
            if let Some(o) = v.as_object_mut() {
                o.remove("previous_runs");
            }
            runs.push(v);
            runs
        })
        .unwrap_or_default();
    let meta = serde_json::json!({
        "sweep": sweep.file.display().to_string(),
        "sweep_name": sweep.name,
        "quick": sweep.quick,
        "validation": info.validation,
        "device": info.name,
        "device_type": info.device_type,
        "driver": info.driver_name,
        "driver_info": info.driver_info,
        "api_version": info.api_version,
        "timestamp_period_ns": info.timestamp_period_ns,
        "lp_num_threads": std::env::var("LP_NUM_THREADS").ok(),
        "commit": source_dir.map_or_else(|| BUILD_COMMIT.into(), commit),
        "date": utc_now(),
        "asperity_version": env!("CARGO_PKG_VERSION"),
        "timed_frames": sweep.timed_frames,
        "warmup_frames": 1,
        "error_metric": sweep.error_metric.name(),
        "configurations": configurations,
        "sweep_configurations": sweep.configs.len(),
        "shard": options.shard.map(|s| s.to_string()),
        "sweep_path": sweep_path.display().to_string(),
        "sweep_text": sweep_text,
        "notes": sweep.notes,
        "previous_runs": previous,
    });
    let text =
        serde_json::to_string_pretty(&meta).map_err(|e| BenchError::Output(e.to_string()))?;
    crate::io::write_atomic(&path, text.as_bytes()).map_err(|e| BenchError::Output(e.to_string()))
}

/// Sends `line` to the progress sink as a note, if there is one.
fn say(progress: Option<&dyn crate::io::Progress>, line: String) {
    if let Some(p) = progress {
        p.note(&line);
    }
}

/// The ground truth `c` is measured against: its scene loaded as `c`
/// resolves it and traced (or read from `cache`).
fn truth_for(c: &Config, cache: Option<&Path>) -> Result<GroundTruth, BenchError> {
    let scene = c.load_truth().map_err(|e| BenchError::Scene {
        key: c.key.clone(),
        message: e.to_string(),
    })?;
    ground_truth(
        &scene,
        &TruthOptions {
            shadows: c.shadows,
            exact_normals: false,
            progress: None,
            cache_dir: cache.map(Path::to_path_buf),
        },
    )
    // A bad input the scene points at, or a non-finite value the
    // truth produced (internal).
    .map_err(|e| match e {
        crate::reference::ReferenceError::Internal(m) => BenchError::Render {
            key: c.key.clone(),
            error: RenderError::Internal(format!("ground truth: {m}")),
        },
        e => BenchError::Scene {
            key: c.key.clone(),
            message: e.to_string(),
        },
    })
}

/// The run's opening line: the counts, the ground truths the measured
/// configurations need and the time they are expected to take.
fn opening_line(
    sweep: &Sweep,
    configurations: usize,
    todo: &[&Config],
    run: &[&Config],
    skipped_present: usize,
) -> String {
    let frames = sweep.timed_frames;
    let mut truths: Vec<String> = Vec::new();
    let mut estimate = 0.0;
    for c in run {
        let k = c.truth_key();
        if !truths.contains(&k) {
            truths.push(k);
            estimate += estimate_truth_seconds(c);
        }
        estimate += estimate_seconds(c, frames);
    }
    format!(
        "bench: {} configurations in {} ({} already present, {} to measure{}), {} ground truths; ETA {}",
        configurations,
        sweep.name,
        skipped_present,
        run.len(),
        if run.len() < todo.len() {
            format!(", {} left for --resume", todo.len() - run.len())
        } else {
            String::new()
        },
        truths.len(),
        eta(estimate)
    )
}

/// The progress line after the `i`-th (from 0) of `run` was measured as
/// `m`, with `left` the seconds the rest are expected to take.
fn measured_line(sweep: &Sweep, run: &[&Config], i: usize, left: f64, m: &Measured) -> String {
    format!(
        "{}/{} ETA {} | {}: {:.3} ms (wall {:.3}), {} {}",
        i + 1,
        run.len(),
        eta(left),
        run[i].key,
        m.row.gpu_ms,
        m.row.wall_ms,
        sweep.error_metric.name(),
        if m.row.nothing_compared() {
            "n/a (nothing compared)".to_string()
        } else {
            m.row.error.map_or("n/a".into(), |e| format!("{e:.4}"))
        }
    )
}

/// Measures every configuration of `run` in order, appending each row to
/// `results` at once; one ground truth is held at a time (the configurations
/// are grouped by truth key).
fn measure_all(
    renderer: &Renderer,
    sweep: &Sweep,
    run: &[&Config],
    options: &BenchOptions,
    results: &mut Results,
) -> Result<(), BenchError> {
    let frames = sweep.timed_frames;
    let progress = options.progress.as_deref();
    let mut truth: Option<(String, GroundTruth)> = None;
    let mut done_seconds = 0.0;
    let mut done_estimate = 0.0;
    for (i, c) in run.iter().enumerate() {
        let t0 = Instant::now();
        let tk = c.truth_key();
        if truth.as_ref().is_none_or(|(k, _)| *k != tk) {
            // The previous truth is no longer needed: free it first.
            truth.take();
            let gt = truth_for(c, options.truth_cache.as_deref())?;
            say(
                progress,
                format!(
                    "bench: truth {tk}: {} in {:.1} s",
                    if gt.cache_hit { "cache hit" } else { "traced" },
                    gt.seconds
                ),
            );
            truth = Some((tk, gt));
        }
        let Some((_, gt)) = truth.as_ref() else {
            continue;
        };
        let m = measure_config(renderer, c, gt, frames, sweep.error_metric)?;
        write_images(&options.out, c, &m, gt)?;
        results.append(&FullRecord {
            row: &m.row,
            overrides: &c.overrides,
            gpu_ms_frames: &m.gpu_frames,
            wall_ms_frames: &m.wall_frames,
            uploads: &m.uploads,
            accuracy: &m.accuracy,
        })?;
        done_seconds += t0.elapsed().as_secs_f64();
        done_estimate += estimate_seconds(c, frames);
        // The estimate, rescaled by how the measured ones compared.
        let left: f64 = run
            .iter()
            .skip(i + 1)
            .map(|c| estimate_seconds(c, frames))
            .sum::<f64>()
            * (done_seconds / done_estimate.max(1e-9));
        if let Some(p) = progress {
            p.advance(i as u64 + 1);
        }
        say(progress, measured_line(sweep, run, i, left, &m));
    }
    Ok(())
}

/// Writes a main-study row's render and FLIP map, and its view's truth
/// (once), under [`record::IMAGES_DIR`] ([`record::image_names`]): what
/// `report.html` shows beside each view's plot. Rows of the other studies
/// have none (their views are not plotted).
fn write_images(
    out: &Path,
    c: &Config,
    m: &Measured,
    truth: &GroundTruth,
) -> Result<(), BenchError> {
    if m.row.study != config::Study::Main.word() {
        return Ok(());
    }
    let (render, flip, truth_name) = record::image_names(&c.key);
    let write = |name: &str, image: &image::RgbaImage| {
        crate::io::write_png_atomic(&out.join(name), image)
            .map_err(|e| BenchError::Output(e.to_string()))
    };
    write(&render, &m.color)?;
    write(&flip, &m.flip_map)?;
    if !out.join(&truth_name).is_file() {
        write(&truth_name, &truth.color)?;
    }
    Ok(())
}

/// Runs `sweep` into `options.out`, then writes the reports.
pub fn run(
    renderer: &Renderer,
    sweep: &Sweep,
    options: &BenchOptions,
) -> Result<BenchSummary, BenchError> {
    let start = Instant::now();
    // One writer per folder: a second sweep here would append every key
    // again. Held until the report is written.
    let _lock = crate::io::DirLock::acquire(&options.out)?;
    let mut results = Results::open(&options.out, options.resume)?;
    for line in results.dropped.report(&Results::jsonl_path(&options.out)) {
        say(
            options.progress.as_deref(),
            format!("bench: resume: {line}"),
        );
    }
    let mine: Vec<&Config> = match options.shard {
        Some(s) => s.select(&sweep.configs),
        None => sweep.configs.iter().collect(),
    };
    write_meta(renderer, sweep, options, mine.len())?;
    let todo: Vec<&Config> = mine
        .iter()
        .copied()
        .filter(|c| !results.contains(&c.key))
        .collect();
    let skipped_present = mine.len() - todo.len();
    let run_count = options.limit.map_or(todo.len(), |l| l.min(todo.len()));
    let progress = options.progress.as_deref();
    say(
        progress,
        opening_line(
            sweep,
            mine.len(),
            &todo,
            &todo[..run_count],
            skipped_present,
        ),
    );
    for n in &sweep.notes {
        say(progress, format!("bench: note: {n}"));
    }
    if let Some(p) = progress {
        p.stage("bench", run_count as u64, "configurations");
    }
    measure_all(renderer, sweep, &todo[..run_count], options, &mut results)?;
    let measured = run_count;
    let mut notes = sweep.notes.clone();
    if !options.no_report {
        let rows = record::read_rows(&options.out)?;
        notes.extend(merge::report_one(&options.out, sweep, rows).map_err(BenchError::Output)?);
    }
    let summary = BenchSummary {
        configurations: mine.len(),
        measured,
        skipped_present,
        remaining: todo.len() - run_count,
        seconds: start.elapsed().as_secs_f64(),
        notes,
    };
    say(
        progress,
        format!(
            "bench: measured {} configurations in {:.1} s ({} present before, {} left); results in {}",
            summary.measured,
            summary.seconds,
            summary.skipped_present,
            summary.remaining,
            options.out.display()
        ),
    );
    Ok(summary)
}
