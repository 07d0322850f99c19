//! Result rows: one per finished configuration, appended and flushed to
//! `results.csv` and `results.jsonl` at once, so a sweep stopped at any
//! point loses at most the configuration it was measuring.
//!
//! `results.jsonl` is the record `--resume` trusts: on resume every complete
//! line is read back, and both files are rewritten atomically from the rows
//! that survived before appending resumes. A line that is no row (a torn
//! last line, a damaged one) or repeats an earlier row's key is dropped,
//! counted by reason ([`Dropped`]) and kept in a side file beside it
//! (`results.dropped-N.jsonl`, a new N each time), so no line is lost; a
//! `results.jsonl` that is not UTF-8 text is refused and left as it is. The CSV's columns are [`CSV_COLUMNS`] followed
//! by the pipeline statistics in flag-bit order.

use crate::accuracy::AccuracyReport;
use crate::gpu::PIPELINE_STATISTICS_NAMES;
use crate::io::{InputError, InputFault, read_input_text, write_atomic};
use crate::render::plan::Upload;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// One configuration's figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Stable configuration key, `TRUTH_KEY/TECHNIQUE/PARAMS` (see [`super::config::Config::key`]);
    /// unique within a results folder and what `--resume` matches.
    pub key: String,
    /// Study the configuration belongs to: `main`, `size` or `crossover`.
    pub study: String,
    /// Scene name (the `[[scenes]]` entry's `name`, default the file stem).
    pub scene: String,
    /// None: the scene's own view.
    pub elevation_deg: Option<f64>,
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Multiplier applied to each material's own `height_scale` (1 = the scene as written).
    pub height_scale_factor: f64,
    /// Whether the technique's self-shadowing was switched on (via the sweep's `[shadowing]`
    /// entry); the truth is traced with shadows to match.
    pub shadows: bool,
    /// Registered technique name (e.g. `pom`, `relief`).
    pub technique: String,
    /// `a=1;b=2`, or `default`.
    pub params: String,
    /// Name of the peer preset this row ran (`None`: the technique's defaults or a grid point).
    pub preset: Option<String>,
    /// Median timestamp interval of the measured pass, ms.
    pub gpu_ms: f64,
    /// Fastest timed frame's GPU interval, ms.
    pub gpu_ms_min: f64,
    /// Slowest timed frame's GPU interval, ms.
    pub gpu_ms_max: f64,
    /// Median submit-to-fence wall time, ms.
    pub wall_ms: f64,
    /// Fastest timed frame's submit-to-fence wall time, ms.
    pub wall_ms_min: f64,
    /// Slowest timed frame's submit-to-fence wall time, ms.
    pub wall_ms_max: f64,
    /// Median process CPU time per timed frame, ms
    /// ([`crate::render::renderer::FrameTiming::cpu_ms`]: on lavapipe the
    /// frame's work, which other processes do not inflate); `None` where the
    /// clock is unavailable or in rows written before it was recorded.
    #[serde(default)]
    pub cpu_ms: Option<f64>,
    /// Frames timed after the untimed warm-up (the sweep's `timed_frames`).
    pub timed_frames: u32,
    /// Fragment-shader invocations of one frame (shaded fragments).
    pub fragments: u64,
    /// `gpu_ms` per shaded fragment, in nanoseconds.
    pub ns_per_fragment: Option<f64>,
    /// Pipeline statistics of one frame, by name.
    pub statistics: BTreeMap<String, u64>,
    /// Bytes uploaded as textures (height, normal, albedo and derived maps).
    pub bytes_textures: u64,
    /// Vertex and index bytes.
    pub bytes_geometry: u64,
    /// Bytes of the std140 uniform blocks (material and object blocks).
    pub bytes_uniforms: u64,
    /// `bytes_textures + bytes_geometry + bytes_uniforms`.
    pub bytes_total: u64,
    /// Pixels where the render and the truth hit the same object; the uv and
    /// distance figures are over these (`None` in rows written before it was
    /// recorded). A row with 0 is marked "nothing compared" and the frontier
    /// and the claims ignore it.
    #[serde(default)]
    pub compared_pixels: Option<u64>,
    /// `None`: nothing compared.
    pub uv_p50_texels: Option<f64>,
    /// p95 uv landing error over the compared pixels, height-map texels (`None`: nothing compared).
    pub uv_p95_texels: Option<f64>,
    /// p99 uv landing error over the compared pixels, height-map texels (`None`: nothing compared).
    pub uv_p99_texels: Option<f64>,
    /// Largest uv landing error over the compared pixels, height-map texels (`None`: nothing
    /// compared).
    pub uv_max_texels: Option<f64>,
    /// p99 uv landing error reprojected to the screen, pixels (`None`: nothing compared).
    pub uv_p99_pixels: Option<f64>,
    /// p99 screen error over every covered pixel, a hit/miss disagreement
    /// counting as infinite
    /// ([`crate::accuracy::AccuracyReport::screen_error_pixels`]), pixels:
    /// what the crossover's budgets are checked against. `None`: that p99
    /// is a disagreement (more than 1 % of the covered pixels disagree),
    /// nothing is covered, or the row was written before it was recorded.
    #[serde(default)]
    pub screen_p99_pixels: Option<f64>,
    /// Fraction in [0, 1] of covered pixels where render and truth disagree on hit, miss or object.
    pub hit_miss_disagreement: f64,
    /// p99 ray-distance error `|d_gpu - d_gt|` over the compared pixels, world units (`None`:
    /// nothing compared).
    pub distance_p99: Option<f64>,
    /// Mean FLIP over the whole frame, in [0, 1] (0 = identical).
    pub flip_mean: f64,
    /// p95 FLIP over the whole frame, in [0, 1].
    pub flip_p95: f64,
    /// p99 FLIP over the whole frame, in [0, 1].
    pub flip_p99: f64,
    /// Mean FLIP over interior pixels (at least [`crate::accuracy::INTERIOR_MARGIN_PX`] from a
    /// silhouette); `None` when there are none.
    pub flip_interior_mean: Option<f64>,
    /// Whole-frame PSNR against the truth, dB; `None` when the images are identical.
    pub psnr: Option<f64>,
    /// Whole-frame SSIM, the minimum over R, G, B (ranks images; not comparable across tools).
    pub ssim: f64,
    /// Largest whole-frame difference of any RGB channel, 8-bit steps (0..=255).
    pub max_abs_lsb: u8,
    /// The sweep's error metric, named in `error_metric` (`None`: a uv
    /// metric with nothing compared).
    pub error: Option<f64>,
    /// Name of the metric in `error`: `flip_mean`, `flip_p99` or `uv_p99_texels`
    /// ([`super::config::ErrorMetric::name`]).
    pub error_metric: String,
    /// Seconds spent getting this row's ground truth (the trace, or the cache read on a hit);
    /// shared by every row of the same truth key.
    pub truth_seconds: f64,
    /// Seconds this configuration took to measure, everything included.
    pub seconds: f64,
    /// The Vulkan device that measured the row (`None` in rows written
    /// before it was recorded: the folder's `meta.json` names it).
    #[serde(default)]
    pub device: Option<String>,
    /// Claims-study rows: milliseconds to rebuild every precomputed map the
    /// render used from its height map, with no cache, as a height edit
    /// requires before the next correct frame (0: nothing to rebuild).
    /// `None` in other studies' rows and in rows written before it was recorded.
    #[serde(default)]
    pub rebuild_ms: Option<f64>,
    /// The analysis render's texture instructions (texel fetches, gathers,
    /// filtered samples) per covered pixel, counted in its fragment stage
    /// ([`crate::metrics::cost::CostModel`]); `None` in rows written before
    /// it was recorded.
    #[serde(default)]
    pub fetches_per_pixel: Option<f64>,
    /// Search steps per covered pixel (the cost model's `steps_mean`).
    #[serde(default)]
    pub steps_mean: Option<f64>,
    /// Mean over 4 x 2 pixel blocks of the block's largest step count: the
    /// divergence a SIMD8 machine pays.
    #[serde(default)]
    pub steps_max_block8: Option<f64>,
    /// Mean over 8 x 4 pixel blocks of the block's largest step count: the
    /// divergence a 32-wide wave pays.
    #[serde(default)]
    pub steps_max_block32: Option<f64>,
}

impl Row {
    /// No pixel where the render and the truth hit the same object: its uv
    /// and distance figures are `None` and its FLIP compares a frame against
    /// nothing drawn, so the frontier and the claims leave it out.
    pub fn nothing_compared(&self) -> bool {
        self.compared_pixels == Some(0)
    }
}

/// A row's label: technique, then preset or tunables.
pub fn label(r: &Row) -> String {
    match (&r.preset, r.params.as_str()) {
        (Some(p), _) => format!("{} [{p}]", r.technique),
        (None, "default") => r.technique.clone(),
        (None, p) => format!("{} {p}", r.technique),
    }
}

/// The folder of a results folder's images: each main-study row's render
/// and FLIP map and each view's truth, named by [`image_names`].
pub const IMAGES_DIR: &str = "images";

/// The truth key a configuration key starts with: the key less its last
/// two segments, technique and tunables (see
/// [`super::config::Config::key`]).
pub fn truth_key_of(key: &str) -> &str {
    key.rsplitn(3, '/').nth(2).unwrap_or(key)
}

/// The images of the row keyed `key`, relative to its results folder:
/// `(render, FLIP map, truth)`, each `images/HASH….png` with `HASH` 16 hex
/// digits of the content hash of the key (the truth's: of its truth key),
/// so every key maps to a plain file name.
pub fn image_names(key: &str) -> (String, String, String) {
    let hash = |s: &str| {
        format!(
            "{:016x}",
            crate::io::key_of(&crate::io::sha256(s.as_bytes())).0
        )
    };
    let k = hash(key);
    (
        format!("{IMAGES_DIR}/{k}.png"),
        format!("{IMAGES_DIR}/{k}.flip.png"),
        format!("{IMAGES_DIR}/truth-{}.png", hash(truth_key_of(key))),
    )
}

/// A JSONL line: the row plus everything behind it.
#[derive(Debug, Serialize)]
pub struct FullRecord<'a> {
    /// The row; its fields are flattened into the JSON object.
    #[serde(flatten)]
    pub row: &'a Row,
    /// The `--set` overrides that resolve the configuration from its scene file.
    pub overrides: &'a [String],
    /// Every timed frame's GPU interval, ms, in frame order.
    pub gpu_ms_frames: &'a [f64],
    /// Every timed frame's submit-to-fence wall time, ms, in frame order.
    pub wall_ms_frames: &'a [f64],
    /// Every texture and buffer the renderer uploaded, in upload order, with its bytes.
    pub uploads: &'a [Upload],
    /// The full accuracy report the row's error figures come from.
    pub accuracy: &'a AccuracyReport,
}

/// The CSV's leading columns, in order (statistics follow).
pub const CSV_COLUMNS: &[&str] = &[
    "key",
    "study",
    "scene",
    "elevation_deg",
    "width",
    "height",
    "height_scale_factor",
    "shadows",
    "technique",
    "params",
    "preset",
    "gpu_ms",
    "gpu_ms_min",
    "gpu_ms_max",
    "wall_ms",
    "wall_ms_min",
    "wall_ms_max",
    "cpu_ms",
    "timed_frames",
    "fragments",
    "ns_per_fragment",
    "bytes_textures",
    "bytes_geometry",
    "bytes_uniforms",
    "bytes_total",
    "compared_pixels",
    "uv_p50_texels",
    "uv_p95_texels",
    "uv_p99_texels",
    "uv_max_texels",
    "uv_p99_pixels",
    "screen_p99_pixels",
    "hit_miss_disagreement",
    "distance_p99",
    "flip_mean",
    "flip_p95",
    "flip_p99",
    "flip_interior_mean",
    "psnr",
    "ssim",
    "max_abs_lsb",
    "error",
    "error_metric",
    "truth_seconds",
    "seconds",
    "device",
    "rebuild_ms",
    "fetches_per_pixel",
    "steps_mean",
    "steps_max_block8",
    "steps_max_block32",
];

/// The CSV header line (no newline): [`CSV_COLUMNS`] then [`PIPELINE_STATISTICS_NAMES`].
pub fn csv_header() -> String {
    let mut cols: Vec<&str> = CSV_COLUMNS.to_vec();
    cols.extend(PIPELINE_STATISTICS_NAMES);
    cols.join(",")
}

fn csv_cell(v: &serde_json::Value) -> String {
    let s = match v {
        serde_json::Value::Null => String::new(),
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s
    }
}

/// One CSV line for `row` (no newline), in [`csv_header`]'s column order: `None` cells empty, cells
/// with `,`, `"` or line breaks quoted.
pub fn csv_line(row: &Row) -> String {
    let v = serde_json::to_value(row).unwrap_or_default();
    let mut cells: Vec<String> = CSV_COLUMNS
        .iter()
        .map(|c| csv_cell(v.get(*c).unwrap_or(&serde_json::Value::Null)))
        .collect();
    for s in PIPELINE_STATISTICS_NAMES {
        cells.push(
            row.statistics
                .get(s)
                .map(u64::to_string)
                .unwrap_or_default(),
        );
    }
    cells.join(",")
}

/// Why a results folder could not be opened, read or appended to.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Reading, writing or syncing `path` failed; `message` is the I/O error.
    #[error("{path}: {message}")]
    Io {
        /// The file or folder the operation was on.
        path: PathBuf,
        /// The underlying I/O (or JSON encoding) error, as text.
        message: String,
    },
    /// The folder already holds result rows and `--resume` was not given.
    #[error("{0}: results already exist; pass --resume to continue them or choose an empty folder")]
    Exists(PathBuf),
    /// `results.jsonl` (or `meta.json`) is no text this command reads (not
    /// UTF-8, too large, not a regular file): refused, and left as it is.
    #[error("{0}; left as it is: move it away or choose another folder")]
    Unreadable(InputError),
}

/// The largest `results.jsonl` read: 1 GiB, hundreds of thousands of rows
/// (a row is a few KiB), far more than any sweep's configurations.
pub const MAX_RESULTS_BYTES: u64 = 1 << 30;

/// The largest `meta.json` read: 64 MiB (it grows by one run's entry, about
/// a KiB, each time a sweep continues).
pub const MAX_META_BYTES: u64 = 64 << 20;

/// A results folder's `meta.json` as JSON, or `None` where it is missing,
/// unreadable or no JSON (it is rewritten by the next run).
pub fn read_meta(dir: &Path) -> Option<serde_json::Value> {
    let text = read_input_text(&dir.join("meta.json"), MAX_META_BYTES)
        .inspect_err(|e| {
            if !matches!(e.fault, InputFault::NotFound) {
                log::warn!("{e}");
            }
        })
        .ok()?;
    serde_json::from_str(&text).ok()
}

/// The text of `results.jsonl` at `path` ("" where there is none), read
/// through the checked input layer.
fn read_jsonl(path: &Path) -> Result<String, RecordError> {
    match read_input_text(path, MAX_RESULTS_BYTES) {
        Ok(text) => Ok(text),
        Err(e) if matches!(e.fault, InputFault::NotFound) => Ok(String::new()),
        Err(e) => Err(RecordError::Unreadable(e)),
    }
}

/// Why a resume left a line of `results.jsonl` out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DropReason {
    /// The line is no row: torn by a kill mid-write, or damaged.
    NotARow,
    /// An earlier line holds a row of the same key.
    DuplicateKey,
}

impl DropReason {
    /// The reason in words, for the resume's report.
    pub fn describe(self) -> &'static str {
        match self {
            DropReason::NotARow => "not a result row (torn or damaged)",
            DropReason::DuplicateKey => "a duplicate key of an earlier row",
        }
    }
}

/// What a resume left out of `results.jsonl`: how many lines for each
/// reason, and the side file that keeps them (`None` when none were
/// dropped), so no line is lost.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Dropped {
    /// Lines dropped, by reason.
    pub counts: BTreeMap<DropReason, usize>,
    /// The side file holding them, in their order, each line as it was.
    pub file: Option<PathBuf>,
}

impl Dropped {
    /// One line per reason: `N lines of PATH dropped (REASON); kept in SIDE`.
    pub fn report(&self, jsonl: &Path) -> Vec<String> {
        let side = self
            .file
            .as_ref()
            .map_or_else(String::new, |f| format!("; kept in {}", f.display()));
        self.counts
            .iter()
            .map(|(reason, n)| {
                format!(
                    "{n} line{} of {} dropped ({}){side}",
                    if *n == 1 { "" } else { "s" },
                    jsonl.display(),
                    reason.describe()
                )
            })
            .collect()
    }
}

/// The first `results.dropped-N.jsonl` (N = 1, 2, ...) in `dir` that does
/// not exist yet, so an earlier side file is never overwritten.
fn side_file(dir: &Path) -> PathBuf {
    (1u64..)
        .map(|n| dir.join(format!("results.dropped-{n}.jsonl")))
        .find(|p| std::fs::symlink_metadata(p).is_err())
        .expect("a free side-file name")
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> RecordError + '_ {
    move |e| RecordError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// `results.jsonl` read back for a resume: the lines kept (the first row
/// of each key) with their rows, and the lines dropped, counted by reason
/// and kept, each as it was, for the side file.
#[derive(Default)]
struct ReadBack {
    lines: Vec<String>,
    rows: Vec<Row>,
    keys: HashSet<String>,
    dropped: Dropped,
    /// The dropped lines, each ending in a line break.
    aside: String,
}

impl ReadBack {
    /// Sorts the lines of `text`; blank lines hold nothing and are skipped.
    fn of(text: &str) -> ReadBack {
        let mut back = ReadBack::default();
        for raw in text.split_inclusive('\n') {
            let line = raw.trim_end_matches('\n').trim_end_matches('\r');
            if line.trim().is_empty() {
                continue;
            }
            let reason = match serde_json::from_str::<Row>(line) {
                Ok(row) if back.keys.insert(row.key.clone()) => {
                    back.lines.push(line.to_string());
                    back.rows.push(row);
                    continue;
                }
                Ok(_) => DropReason::DuplicateKey,
                // A torn line (killed mid-write), or a damaged one.
                Err(_) => DropReason::NotARow,
            };
            *back.dropped.counts.entry(reason).or_default() += 1;
            back.aside.push_str(raw);
            if !raw.ends_with('\n') {
                back.aside.push('\n');
            }
        }
        back
    }
}

/// The rows of `results.jsonl` text as a resume keeps them (the first row
/// of each key; blank lines skipped) and the lines it would drop, counted
/// by reason (`Dropped::file` is `None`: nothing is written). The entry
/// point of the results lines' fuzz target.
pub fn parse_results(text: &str) -> (Vec<Row>, Dropped) {
    let back = ReadBack::of(text);
    (back.rows, back.dropped)
}

/// The two result files of one output folder, open for appending.
pub struct Results {
    /// The output folder holding `results.csv` and `results.jsonl`.
    pub dir: PathBuf,
    csv: File,
    jsonl: File,
    /// Rows already present (from a resumed run) and appended since.
    pub rows: Vec<Row>,
    keys: HashSet<String>,
    /// The lines a resume left out of `results.jsonl`, and where they went.
    pub dropped: Dropped,
}

impl Results {
    /// `DIR/results.csv`.
    pub fn csv_path(dir: &Path) -> PathBuf {
        dir.join("results.csv")
    }
    /// `DIR/results.jsonl`, the record `--resume` trusts.
    pub fn jsonl_path(dir: &Path) -> PathBuf {
        dir.join("results.jsonl")
    }

    /// Opens `dir` for a sweep. Without `resume`, existing results are an
    /// error; with it they are read back and cleaned (see the module doc).
    pub fn open(dir: &Path, resume: bool) -> Result<Results, RecordError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let jsonl_path = Self::jsonl_path(dir);
        let csv_path = Self::csv_path(dir);
        let write = |path: &Path, text: &str| {
            write_atomic(path, text.as_bytes()).map_err(|e| RecordError::Io {
                path: path.to_path_buf(),
                message: e.to_string(),
            })
        };
        let mut back = ReadBack::default();
        if jsonl_path.exists() || csv_path.exists() {
            let text = read_jsonl(&jsonl_path)?;
            if !resume && text.lines().any(|l| !l.trim().is_empty()) {
                return Err(RecordError::Exists(dir.to_path_buf()));
            }
            back = ReadBack::of(&text);
            if !back.aside.is_empty() {
                // Before results.jsonl is rewritten: a failure here leaves it whole.
                let side = side_file(dir);
                write(&side, &back.aside)?;
                back.dropped.file = Some(side);
            }
        }
        let mut jsonl_text = String::new();
        for l in &back.lines {
            jsonl_text.push_str(l);
            jsonl_text.push('\n');
        }
        let mut csv_text = csv_header();
        csv_text.push('\n');
        for r in &back.rows {
            csv_text.push_str(&csv_line(r));
            csv_text.push('\n');
        }
        write(&jsonl_path, &jsonl_text)?;
        write(&csv_path, &csv_text)?;
        let open = |p: &Path| OpenOptions::new().append(true).open(p).map_err(io(p));
        Ok(Results {
            dir: dir.to_path_buf(),
            csv: open(&csv_path)?,
            jsonl: open(&jsonl_path)?,
            rows: back.rows,
            keys: back.keys,
            dropped: back.dropped,
        })
    }

    /// Whether a row with configuration key `key` is already recorded (resumed or appended).
    pub fn contains(&self, key: &str) -> bool {
        self.keys.contains(key)
    }

    /// Appends one finished configuration to both files and syncs them.
    pub fn append(&mut self, record: &FullRecord) -> Result<(), RecordError> {
        let json = serde_json::to_string(record).map_err(|e| RecordError::Io {
            path: Self::jsonl_path(&self.dir),
            message: e.to_string(),
        })?;
        let jp = Self::jsonl_path(&self.dir);
        let cp = Self::csv_path(&self.dir);
        // JSONL first: it is what a resume trusts; the CSV is rebuilt from it.
        writeln!(self.jsonl, "{json}").map_err(io(&jp))?;
        self.jsonl.flush().map_err(io(&jp))?;
        self.jsonl.sync_data().map_err(io(&jp))?;
        writeln!(self.csv, "{}", csv_line(record.row)).map_err(io(&cp))?;
        self.csv.flush().map_err(io(&cp))?;
        self.csv.sync_data().map_err(io(&cp))?;
        self.keys.insert(record.row.key.clone());
        self.rows.push(record.row.clone());
        Ok(())
    }
}

/// Every row of a results folder's JSONL (complete lines only).
pub fn read_rows(dir: &Path) -> Result<Vec<Row>, RecordError> {
    let p = Results::jsonl_path(dir);
    let text = read_input_text(&p, MAX_RESULTS_BYTES).map_err(RecordError::Unreadable)?;
    Ok(text
        .lines()
        .filter_map(|l| serde_json::from_str::<Row>(l).ok())
        .collect())
}
