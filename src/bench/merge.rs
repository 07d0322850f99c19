//! The reports of results that exist (`asperity report DIR [DIR…] -o
//! OUT`): one folder's rebuilt without rendering, or several folders (the
//! shards of one sweep, or the same sweep on several devices) merged into
//! one.
//!
//! A merge refuses folders of different sweeps (name, text, `--quick`) or
//! code versions (commit) unless told otherwise, and a key measured twice
//! on one device; rows of different devices stay apart: each device's
//! `frontier.md`, `claims.md`, crossover, auto check and PNG plots go to
//! `devices/DEVICE/`, and `report.html` has a device column and per-device
//! plots. The merged folder holds the rows (`results.jsonl`,
//! `results.csv`), their images and a `meta.json` naming its sources, so
//! it reports again like any results folder.

use super::html;
use super::record::{self, IMAGES_DIR, MAX_META_BYTES, MAX_RESULTS_BYTES, Row};
use super::report;
use super::sweep::{MAX_SWEEP_BYTES, Sweep};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Why a report could not be built.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// A folder, its `meta.json` or its sweep is not what a report reads,
    /// or the folders do not belong together (one line, naming the folder).
    #[error("{0}")]
    Input(String),
    /// Writing the merged results or the reports failed.
    #[error("{0}")]
    Output(String),
    /// Another run holds the output folder's lock.
    #[error(transparent)]
    Lock(#[from] crate::io::LockError),
}

impl crate::error::UserFault for MergeError {
    fn is_user_error(&self) -> bool {
        !matches!(self, MergeError::Output(_))
    }
}

/// Options of [`merge`].
#[derive(Clone, Debug, Default)]
pub struct MergeOptions {
    /// The results folders (`asperity bench … -o DIR`), at least one.
    pub dirs: Vec<PathBuf>,
    /// Where the reports go (the one input folder itself rebuilds it in place).
    pub out: PathBuf,
    /// The sweep file to report with, instead of the one `meta.json` recorded.
    pub sweep: Option<PathBuf>,
    /// Merge folders of different sweeps or commits.
    pub allow_mixed: bool,
    /// Which rows' images the merged folder keeps.
    pub images: ImageSet,
    /// Scale the kept images down to at most this many pixels a side.
    pub image_size: Option<u32>,
}

/// Which rows' images a merged report keeps (`asperity report --keep-images`).
///
/// A full sweep's images run to hundreds of megabytes; a report meant to
/// be committed keeps the images the page shows first (`chosen`: each
/// view's most accurate configuration on its FLIP frontier, with the
/// truth) or those of the frontier rows, and the rest of its rows keep
/// their figures and points without images.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ImageSet {
    /// Every image of every row (the default).
    #[default]
    All,
    /// The rows on the FLIP or uv frontier of their view.
    Frontier,
    /// The row each view shows first, and the view's truth.
    Chosen,
    /// No images.
    None,
}

impl ImageSet {
    /// Parses `all`, `frontier`, `chosen` or `none`.
    pub fn parse(s: &str) -> Result<ImageSet, String> {
        match s {
            "all" => Ok(ImageSet::All),
            "frontier" => Ok(ImageSet::Frontier),
            "chosen" => Ok(ImageSet::Chosen),
            "none" => Ok(ImageSet::None),
            _ => Err(format!(
                "--keep-images {s:?}: allowed values are all, frontier, chosen, none"
            )),
        }
    }
}

/// What a merge read and wrote.
#[derive(Clone, Debug)]
pub struct MergeSummary {
    /// Rows reported.
    pub rows: usize,
    /// Devices the rows were measured on.
    pub devices: Vec<String>,
    /// Notes of the merge and the report writers.
    pub notes: Vec<String>,
}

/// One input folder: its meta, its lines and rows.
struct Source {
    dir: PathBuf,
    meta: serde_json::Value,
    /// Each line of `results.jsonl` that is a row, with the row.
    lines: Vec<(serde_json::Value, Row)>,
}

fn meta_str<'a>(meta: &'a serde_json::Value, key: &str) -> &'a str {
    meta.get(key).and_then(|v| v.as_str()).unwrap_or("")
}

fn input(dir: &Path, what: impl std::fmt::Display) -> MergeError {
    MergeError::Input(format!("{}: {what}", dir.display()))
}

impl Source {
    fn read(dir: &Path) -> Result<Source, MergeError> {
        let meta_path = dir.join("meta.json");
        let text = crate::io::read_input_text(&meta_path, MAX_META_BYTES)
            .map_err(|e| input(dir, format!("not a sweep's results folder ({e})")))?;
        let meta: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| input(&meta_path, format!("not JSON: {e}")))?;
        let jsonl = record::Results::jsonl_path(dir);
        let text =
            crate::io::read_input_text(&jsonl, MAX_RESULTS_BYTES).map_err(|e| input(dir, e))?;
        let device = meta_str(&meta, "device").to_string();
        let mut lines = Vec::new();
        for l in text.lines() {
            let (Ok(mut v), Ok(mut row)) = (
                serde_json::from_str::<serde_json::Value>(l),
                serde_json::from_str::<Row>(l),
            ) else {
                continue;
            };
            if row.device.is_none() {
                row.device = Some(device.clone());
                v["device"] = serde_json::Value::String(device.clone());
            }
            lines.push((v, row));
        }
        Ok(Source {
            dir: dir.to_path_buf(),
            meta,
            lines,
        })
    }

    /// What must agree between merged folders: sweep name, text hash, quick, commit.
    fn identity(&self) -> [String; 3] {
        let text = meta_str(&self.meta, "sweep_text");
        [
            format!(
                "sweep '{}'{} (text {:016x})",
                meta_str(&self.meta, "sweep_name"),
                if self.meta["quick"] == true {
                    " --quick"
                } else {
                    ""
                },
                crate::io::key_of(&crate::io::sha256(text.as_bytes())).0
            ),
            format!("commit {}", meta_str(&self.meta, "commit")),
            format!("timed frames {}", self.meta["timed_frames"]),
        ]
    }
}

/// The sweep the rows were measured with: `file`, else the text and path
/// `meta.json` recorded, else the file it names.
fn load_sweep(
    meta: &serde_json::Value,
    file: Option<&Path>,
    dir: &Path,
) -> Result<Sweep, MergeError> {
    let quick = meta["quick"] == true;
    let from =
        |path: &Path| Sweep::load(path, quick).map_err(|e| input(dir, format!("its sweep: {e}")));
    if let Some(f) = file {
        return from(f);
    }
    let path = PathBuf::from(match meta_str(meta, "sweep_path") {
        "" => meta_str(meta, "sweep"),
        p => p,
    });
    match meta.get("sweep_text").and_then(|t| t.as_str()) {
        Some(text) if text.len() as u64 <= MAX_SWEEP_BYTES => Sweep::load_str(text, &path, quick)
            .map_err(|(key, message)| {
                input(
                    dir,
                    format!(
                        "its recorded sweep ({}): {key}: {message}; pass --sweep FILE",
                        path.display()
                    ),
                )
            }),
        _ if path.as_os_str().is_empty() => Err(input(
            dir,
            "meta.json names no sweep file; pass --sweep FILE",
        )),
        _ => from(&path),
    }
}

/// The file-name form of a device name.
fn slug(device: &str) -> String {
    let s: String = device
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '_' {
                c
            } else {
                '-'
            }
        })
        .collect();
    if s.is_empty() { "device".into() } else { s }
}

/// The facts `report.html` opens with, from the sources' metas.
fn facts(metas: &[&serde_json::Value], rows: usize) -> Vec<(String, String)> {
    let join = |key: &str| {
        let v: BTreeSet<String> = metas
            .iter()
            .map(|m| match &m[key] {
                serde_json::Value::String(s) => s.clone(),
                serde_json::Value::Null => "unknown".into(),
                other => other.to_string(),
            })
            .collect();
        v.into_iter().collect::<Vec<_>>().join(", ")
    };
    let mut out = vec![
        ("sweep".to_string(), join("sweep_name")),
        ("commit".into(), join("commit")),
        ("device".into(), join("device")),
        ("driver".into(), join("driver_info")),
        ("LP_NUM_THREADS".into(), join("lp_num_threads")),
        ("validation".into(), join("validation")),
        ("date".into(), join("date")),
        ("timed frames".into(), join("timed_frames")),
        ("rows".into(), rows.to_string()),
    ];
    let shards: Vec<String> = metas
        .iter()
        .filter_map(|m| m["shard"].as_str().map(String::from))
        .collect();
    if !shards.is_empty() {
        out.push(("shards".into(), shards.join(", ")));
    }
    out
}

/// The reports of one device's rows into `out/sub`.
fn reports_of(out: &Path, sub: &str, sweep: &Sweep, rows: &[Row]) -> Result<Vec<String>, String> {
    let dir = out.join(sub);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    report::write_all(&dir, sweep, rows)
}

/// Writes every report of `rows` into `out`: `frontier.md`, `claims.md`
/// and the plots (per device under `devices/` when there are several),
/// then `report.html`; returns the writers' notes.
pub fn write_reports(
    out: &Path,
    sweep: &Sweep,
    rows: &[Row],
    metas: &[&serde_json::Value],
    mut notes: Vec<String>,
) -> Result<Vec<String>, String> {
    let devices: BTreeSet<String> = rows
        .iter()
        .map(|r| r.device.clone().unwrap_or_default())
        .collect();
    let mut device_dirs = BTreeMap::new();
    if devices.len() <= 1 {
        notes.extend(reports_of(out, "", sweep, rows)?);
        for d in devices {
            device_dirs.insert(d, String::new());
        }
    } else {
        for d in devices {
            let sub = format!("devices/{}/", slug(&d));
            let mine: Vec<Row> = rows
                .iter()
                .filter(|r| r.device.as_deref().unwrap_or_default() == d)
                .cloned()
                .collect();
            notes.extend(
                reports_of(out, &sub, sweep, &mine)?
                    .into_iter()
                    .map(|n| format!("{d}: {n}")),
            );
            device_dirs.insert(d, sub);
        }
    }
    html::write(&html::Input {
        sweep,
        rows,
        facts: facts(metas, rows.len()),
        notes: &notes,
        dir: out,
        device_dirs,
    })?;
    Ok(notes)
}

/// The reports a sweep writes at its end, over `rows` (its folder's).
pub fn report_one(out: &Path, sweep: &Sweep, mut rows: Vec<Row>) -> Result<Vec<String>, String> {
    let meta = record::read_meta(out).unwrap_or_default();
    let device = meta_str(&meta, "device").to_string();
    for r in rows.iter_mut().filter(|r| r.device.is_none()) {
        r.device = Some(device.clone());
    }
    write_reports(out, sweep, &rows, &[&meta], Vec::new())
}

/// Refuses sources that do not belong together; returns notes on shards.
fn check_sources(sources: &[Source], allow_mixed: bool) -> Result<Vec<String>, MergeError> {
    let mut notes = Vec::new();
    let first = &sources[0];
    for s in &sources[1..] {
        let (a, b) = (first.identity(), s.identity());
        for (x, y) in a.iter().zip(&b) {
            if x != y {
                if !allow_mixed {
                    return Err(input(
                        &s.dir,
                        format!(
                            "{y}, but {} has {x}; pass --allow-mixed to merge them anyway",
                            first.dir.display()
                        ),
                    ));
                }
                notes.push(format!(
                    "merged despite: {} has {x}, {} has {y}",
                    first.dir.display(),
                    s.dir.display()
                ));
            }
        }
    }
    let mut seen: BTreeMap<(String, String), &Path> = BTreeMap::new();
    for s in sources {
        for (_, r) in &s.lines {
            let k = (r.device.clone().unwrap_or_default(), r.key.clone());
            if let Some(other) = seen.insert(k, &s.dir) {
                return Err(input(
                    &s.dir,
                    format!(
                        "key {} is also in {} (same device); a merge takes each configuration once per device",
                        r.key,
                        other.display()
                    ),
                ));
            }
        }
    }
    let mut shards: BTreeMap<(String, usize), BTreeSet<usize>> = BTreeMap::new();
    for s in sources {
        if let Some(Ok(sh)) = s.meta["shard"].as_str().map(super::shard::Shard::parse) {
            shards
                .entry((meta_str(&s.meta, "device").to_string(), sh.count))
                .or_default()
                .insert(sh.index);
        }
    }
    for ((device, n), ks) in shards {
        let missing: Vec<String> = (1..=n)
            .filter(|k| !ks.contains(k))
            .map(|k| format!("{k}/{n}"))
            .collect();
        if !missing.is_empty() {
            notes.push(format!(
                "{device}: shard(s) {} not among the merged folders",
                missing.join(", ")
            ));
        }
    }
    Ok(notes)
}

/// Writes the merged rows, their images and a `meta.json` naming the sources into `out`.
fn write_merged(out: &Path, sources: &[Source], options: &MergeOptions) -> Result<(), MergeError> {
    let o = |e: crate::io::OutputError| MergeError::Output(e.to_string());
    let wanted = (options.images != ImageSet::All).then(|| {
        let rows: Vec<Row> = sources
            .iter()
            .flat_map(|s| s.lines.iter().map(|(_, r)| r.clone()))
            .collect();
        wanted_images(&rows, options.images)
    });
    let mut jsonl = String::new();
    let mut csv = record::csv_header();
    csv.push('\n');
    for s in sources {
        for (v, r) in &s.lines {
            jsonl.push_str(&v.to_string());
            jsonl.push('\n');
            csv.push_str(&record::csv_line(r));
            csv.push('\n');
        }
        copy_images(out, s, wanted.as_ref(), options.image_size)?;
    }
    crate::io::write_atomic(&record::Results::jsonl_path(out), jsonl.as_bytes()).map_err(o)?;
    crate::io::write_atomic(&record::Results::csv_path(out), csv.as_bytes()).map_err(o)?;
    let first = &sources[0].meta;
    let mut meta = serde_json::json!({
        "merged_from": sources.iter().map(|s| {
            let mut m = s.meta.clone();
            if let Some(o) = m.as_object_mut() {
                o.remove("sweep_text");
                o.remove("previous_runs");
                o.insert("dir".into(), s.dir.display().to_string().into());
                o.insert("rows".into(), s.lines.len().into());
            }
            m
        }).collect::<Vec<_>>(),
    });
    for k in [
        "sweep",
        "sweep_name",
        "quick",
        "sweep_path",
        "sweep_text",
        "commit",
        "timed_frames",
        "error_metric",
        "validation",
        "lp_num_threads",
    ] {
        meta[k] = first[k].clone();
    }
    let devices: BTreeSet<&str> = sources
        .iter()
        .map(|s| meta_str(&s.meta, "device"))
        .collect();
    meta["device"] = devices.into_iter().collect::<Vec<_>>().join(", ").into();
    let dates: BTreeSet<&str> = sources.iter().map(|s| meta_str(&s.meta, "date")).collect();
    meta["date"] = dates.into_iter().collect::<Vec<_>>().join(", ").into();
    let text =
        serde_json::to_string_pretty(&meta).map_err(|e| MergeError::Output(e.to_string()))?;
    crate::io::write_atomic(&out.join("meta.json"), text.as_bytes()).map_err(o)
}

/// The image files (relative to a results folder) of the rows `set` keeps.
fn wanted_images(rows: &[Row], set: ImageSet) -> BTreeSet<String> {
    let keys = match set {
        ImageSet::All => rows.iter().map(|r| r.key.clone()).collect(),
        ImageSet::None => BTreeSet::new(),
        ImageSet::Frontier => html::frontier_keys(rows),
        ImageSet::Chosen => html::chosen_keys(rows),
    };
    let mut files = BTreeSet::new();
    for k in keys {
        let (render, flip, truth) = record::image_names(&k);
        files.extend([render, flip, truth]);
    }
    files
}

/// Copies the images of `source` that `wanted` names (all where `None`)
/// into `out`, scaled down to `size` pixels a side where given.
fn copy_images(
    out: &Path,
    source: &Source,
    wanted: Option<&BTreeSet<String>>,
    size: Option<u32>,
) -> Result<(), MergeError> {
    let Ok(entries) = std::fs::read_dir(source.dir.join(IMAGES_DIR)) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        let from = e.path();
        let rel = format!("{IMAGES_DIR}/{name}");
        if !from.is_file() || name.starts_with('.') || wanted.is_some_and(|w| !w.contains(&rel)) {
            continue;
        }
        let mut bytes = crate::io::read_binary_input(&from).map_err(|e| input(&source.dir, e))?;
        if let Some(px) = size {
            bytes =
                scaled_png(&bytes, px).map_err(|e| input(&source.dir, format!("{rel}: {e}")))?;
        }
        crate::io::write_atomic(&out.join(&rel), &bytes)
            .map_err(|e| MergeError::Output(e.to_string()))?;
    }
    Ok(())
}

/// `png` scaled down (triangle filter) so its longer side is at most `px`;
/// unchanged where it already is.
fn scaled_png(png: &[u8], px: u32) -> Result<Vec<u8>, String> {
    let img = image::load_from_memory_with_format(png, image::ImageFormat::Png)
        .map_err(|e| format!("not a readable PNG ({e})"))?;
    if img.width().max(img.height()) <= px {
        return Ok(png.to_vec());
    }
    let small = img.resize(px, px, image::imageops::FilterType::Triangle);
    let mut out = std::io::Cursor::new(Vec::new());
    small
        .write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(out.into_inner())
}

/// Rebuilds the reports of `options.dirs` into `options.out` (see the module doc).
pub fn merge(options: &MergeOptions) -> Result<MergeSummary, MergeError> {
    let Some(first_dir) = options.dirs.first() else {
        return Err(MergeError::Input("report: no results folder given".into()));
    };
    let same = |a: &Path, b: &Path| match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    };
    let in_place = options.dirs.len() == 1 && same(first_dir, &options.out);
    if in_place && (options.images != ImageSet::All || options.image_size.is_some()) {
        return Err(input(
            first_dir,
            "--keep-images and --image-size write a trimmed copy: name another folder with -o",
        ));
    }
    if !in_place && let Some(d) = options.dirs.iter().find(|d| same(d, &options.out)) {
        return Err(input(
            d,
            "is an input of this merge; write the merged report to another folder (-o)",
        ));
    }
    let sources: Vec<Source> = options
        .dirs
        .iter()
        .map(|d| Source::read(d))
        .collect::<Result<_, _>>()?;
    let mut notes = check_sources(&sources, options.allow_mixed)?;
    let sweep = load_sweep(&sources[0].meta, options.sweep.as_deref(), first_dir)?;
    if !in_place {
        crate::io::check_own_dir(&options.out, &["meta.json", "results.jsonl", "report.html"])
            .map_err(|e| MergeError::Input(e.to_string()))?;
        std::fs::create_dir_all(&options.out)
            .map_err(|e| MergeError::Output(format!("{}: {e}", options.out.display())))?;
    }
    let _lock = crate::io::DirLock::acquire(&options.out)?;
    if !in_place {
        write_merged(&options.out, &sources, options)?;
    }
    let rows: Vec<Row> = sources
        .iter()
        .flat_map(|s| s.lines.iter().map(|(_, r)| r.clone()))
        .collect();
    let metas: Vec<&serde_json::Value> = sources.iter().map(|s| &s.meta).collect();
    notes =
        write_reports(&options.out, &sweep, &rows, &metas, notes).map_err(MergeError::Output)?;
    let devices: BTreeSet<String> = rows.iter().filter_map(|r| r.device.clone()).collect();
    Ok(MergeSummary {
        rows: rows.len(),
        devices: devices.into_iter().collect(),
        notes,
    })
}
