//! The command line's arguments: [`Cli`], its [`Command`]s and their
//! arguments, as clap parses them.

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// Most timed frames of one command (`render --frames`, `accuracy --timed`).
const MAX_TIMED_FRAMES: i64 = asperity::limits::MAX_TIMED_FRAMES as i64;

#[derive(Parser)]
#[command(
    name = "asperity",
    version,
    about = "Rough-surface techniques, rendered and measured"
)]
pub struct Cli {
    /// Pick the first Vulkan device whose name contains this (also ASPERITY_ADAPTER).
    #[arg(long, global = true)]
    pub adapter: Option<String>,
    /// Enable the Vulkan validation layer; any validation error fails the command.
    #[arg(long, global = true)]
    pub validation: bool,
    /// Neither read nor write the shader cache (compiled SPIR-V and the
    /// pipeline cache in ASPERITY_CACHE_DIR/shaders); also
    /// ASPERITY_NO_SHADER_CACHE=1.
    #[arg(long, global = true)]
    pub no_shader_cache: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Which device was chosen, why, and the features and limits that matter.
    Info {
        #[arg(long)]
        json: bool,
    },
    /// A window on a scene (X11): orbit, switch techniques, measure (docs/viewer.md).
    View(ViewArgs),
    /// Render a scene to a PNG.
    Render(RenderArgs),
    /// Every registered technique on every scene, plus a labelled contact sheet.
    Gallery(GalleryArgs),
    /// The exact ground truth of a scene (CPU, f64), cached on disk.
    Reference(ReferenceArgs),
    /// Every error metric of a technique against the ground truth.
    Accuracy(AccuracyArgs),
    /// Run a benchmark sweep: cost, error and bytes of every configuration,
    /// appended to DIR/results.csv and DIR/results.jsonl, then plots,
    /// frontier.md and claims.md. Validation is off unless --validation
    /// (then any validation error fails the sweep); DIR/meta.json records which.
    Bench(BenchArgs),
    /// Rebuild a sweep's reports (report.html, frontier.md, claims.md,
    /// plots) from its results without rendering, or merge several
    /// results folders (shards, devices) into one report.
    Report(ReportArgs),
    /// Fit the measured profile `technique = "auto"` chooses from: every
    /// main row of a sweep's results (cost and p99 screen error) with its
    /// view's features, and the choice margin fitted by
    /// leave-one-view-out.
    Profile(ProfileArgs),
    /// View-dependent displacement tables (VDM, Wang et al. 2003).
    Vdm {
        #[command(subcommand)]
        command: VdmCommand,
    },
    /// The on-disk caches (ground truth, VDM tables, compiled shaders and
    /// pipeline caches): list or empty them.
    Cache {
        #[command(subcommand)]
        command: CacheCommand,
    },
    /// The technique registry as the survey classifies it (its Figure 1).
    Techniques {
        #[arg(long)]
        json: bool,
    },
    /// Render the engine self-test (a tessellated triangle) to a PNG.
    Selftest(SelftestArgs),
}

#[derive(Subcommand)]
pub enum CacheCommand {
    /// Each cache's folder, files and bytes.
    Info,
    /// Remove every cached file (they are rebuilt when needed).
    Clean,
}

#[derive(Subcommand)]
pub enum VdmCommand {
    /// Precompute, compress and cache the 5D table of a height map, or of
    /// a scene's material as `render` builds it; prints an estimate of the
    /// time first, a progress bar on a terminal, then the time, sizes and
    /// reconstruction errors.
    Build(VdmBuildArgs),
}

/// `asperity view`'s arguments.
#[derive(Args)]
pub struct ViewArgs {
    pub scene: PathBuf,
    /// Override every material's technique.
    #[arg(long)]
    pub technique: Option<String>,
    /// Window size, WxH (overrides image.size).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Override a scene key: KEY=VALUE (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Replay timed input events from this file (one a line).
    #[arg(long)]
    pub script: Option<PathBuf>,
    /// Folder for screenshots.
    #[arg(long, default_value = "out/viewer")]
    pub out: PathBuf,
}

/// `asperity render`'s arguments.
#[derive(Args)]
pub struct RenderArgs {
    pub scene: PathBuf,
    #[arg(short, long, required_unless_present = "dry_run")]
    pub output: Option<PathBuf>,
    /// Override every material's technique.
    #[arg(long)]
    pub technique: Option<String>,
    /// Image size, WxH (overrides image.size).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Override a scene key: KEY=VALUE (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print the plan (objects, maps, derived maps, variants, passes, uploads,
    /// workarounds) and the render's report (costs, compiles, precompute sources).
    #[arg(long)]
    pub explain: bool,
    /// Print the plan only, without creating a Vulkan instance or device
    /// (lavapipe's limits are assumed) and without writing an image.
    #[arg(long)]
    pub dry_run: bool,
    /// Print the frame's pipeline statistics (patches, TES invocations, primitives,
    /// fragments), its passes and each pass's median timestamp interval.
    #[arg(long)]
    pub stats: bool,
    /// Timed frames after one warm-up (default with --stats: 9), at most
    /// 1000 (as `accuracy --timed`).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=MAX_TIMED_FRAMES))]
    pub frames: Option<u32>,
    /// Overlay the edges of every drawn (tessellated) triangle.
    #[arg(long)]
    pub wireframe: bool,
    /// Cull nothing and paint back faces magenta (a hole in a closed surface shows).
    #[arg(long)]
    pub flag_back_faces: bool,
}

/// `asperity gallery`'s arguments.
#[derive(Args)]
pub struct GalleryArgs {
    /// Output folder: <scene>__<technique>.png and contact-sheet.png.
    #[arg(short, long, default_value = "out/gallery")]
    pub output: PathBuf,
    /// Scene files (default: every *.toml in --scene-dir).
    pub scenes: Vec<PathBuf>,
    /// The folder whose *.toml files are the scenes when none is named
    /// (default: assets/scenes in the current folder, else in the
    /// source tree this binary was built from).
    #[arg(long, value_name = "DIR")]
    pub scene_dir: Option<PathBuf>,
}

/// `asperity reference`'s arguments.
#[derive(Args)]
pub struct ReferenceArgs {
    pub scene: PathBuf,
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write per-pixel buffers (hit, object, uv, distance, normal, shadow) here.
    #[arg(long)]
    pub gbuffer: Option<PathBuf>,
    #[arg(long, value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Trace shadows toward each light.
    #[arg(long)]
    pub shadows: bool,
    /// Shade with the exact normal of the relief instead of the normal map.
    #[arg(long)]
    pub exact_normals: bool,
    /// Neither read nor write the cache.
    #[arg(long)]
    pub no_cache: bool,
}

/// `asperity accuracy`'s arguments.
#[derive(Args)]
pub struct AccuracyArgs {
    pub scene: PathBuf,
    #[arg(long)]
    pub technique: Option<String>,
    #[arg(long, value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[arg(long)]
    pub json: bool,
    #[arg(long)]
    pub shadows: bool,
    /// Shade the truth behind `flip`, PSNR and SSIM with the exact
    /// normals of the relief instead of the normal map (FLIP against
    /// both is reported either way).
    #[arg(long)]
    pub exact_normals: bool,
    #[arg(long)]
    pub no_cache: bool,
    /// Write the technique's image, the truth and the FLIP map to this folder.
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// Time N frames after one warm-up and print the median GPU
    /// timestamp interval and wall time (0: untimed).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=MAX_TIMED_FRAMES))]
    pub timed: u32,
}

/// `asperity bench`'s arguments.
#[derive(Args)]
pub struct BenchArgs {
    /// The sweep file (e.g. assets/sweeps/tradeoff.toml).
    pub sweep: PathBuf,
    #[arg(short, long)]
    pub output: PathBuf,
    /// The sweep's [quick] variant: at most 60 configurations.
    #[arg(long)]
    pub quick: bool,
    /// Skip configurations whose key DIR/results.jsonl already holds.
    #[arg(long)]
    pub resume: bool,
    /// Stop after measuring N configurations (finish later with --resume).
    #[arg(long, value_name = "N")]
    pub limit: Option<usize>,
    /// Print the configurations and exit without measuring.
    #[arg(long)]
    pub list: bool,
    /// Neither read nor write the ground-truth cache.
    #[arg(long)]
    pub no_cache: bool,
    /// Run only part K of N of the sweep (views dealt in turn, each whole
    /// within one part); merge the parts with `asperity report`.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<asperity::bench::shard::Shard>,
}

fn parse_shard(s: &str) -> Result<asperity::bench::shard::Shard, String> {
    asperity::bench::shard::Shard::parse(s)
}

/// `asperity report`'s arguments.
#[derive(Args)]
pub struct ReportArgs {
    /// Results folders (`asperity bench SWEEP -o DIR`), e.g. a sweep's shards.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// The folder the reports go to (the one input folder rebuilds in place).
    #[arg(short, long)]
    pub output: PathBuf,
    /// The sweep file to report with, instead of the one the results recorded.
    #[arg(long)]
    pub sweep: Option<PathBuf>,
    /// Merge folders of different sweeps or commits (refused otherwise).
    #[arg(long)]
    pub allow_mixed: bool,
    /// Which rows' images the report keeps: all, frontier (the rows on a
    /// view's FLIP or uv frontier), chosen (the row each view shows first,
    /// with its truth) or none; the others keep their figures.
    #[arg(long, default_value = "all", value_parser = asperity::bench::merge::ImageSet::parse)]
    pub keep_images: asperity::bench::merge::ImageSet,
    /// Scale the kept images down to at most this many pixels a side.
    #[arg(long, value_parser = clap::value_parser!(u32).range(16..=8192))]
    pub image_size: Option<u32>,
}

/// `asperity profile`'s arguments.
#[derive(Args)]
pub struct ProfileArgs {
    /// The sweep file the results were measured with (e.g. assets/sweeps/profile.toml).
    pub sweep: PathBuf,
    /// The sweep's results folder (`asperity bench SWEEP -o DIR`).
    pub results: PathBuf,
    /// The profile to write (JSON).
    #[arg(short, long)]
    pub output: PathBuf,
    /// The cost the profile predicts: process CPU time per frame
    /// (lavapipe's work, whatever else the machine runs) or the
    /// timestamp interval (a GPU's).
    #[arg(long, default_value = "cpu_ms", value_parser = ["cpu_ms", "gpu_ms"])]
    pub cost: String,
}

/// `asperity selftest`'s arguments.
#[derive(Args)]
pub struct SelftestArgs {
    #[arg(short, long)]
    pub output: PathBuf,
    /// Image size, WxH.
    #[arg(long, default_value = "256x256", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Tessellation level (clamped to the device limit).
    #[arg(long, default_value_t = 8.0)]
    pub level: f32,
    #[arg(long)]
    pub wireframe: bool,
}

/// `asperity vdm build`'s arguments.
#[derive(Args)]
pub struct VdmBuildArgs {
    /// An 8- or 16-bit PNG height map.
    #[arg(required_unless_present = "scene", conflicts_with = "scene")]
    pub heightmap: Option<PathBuf>,
    /// Build the table `render` builds for a material of this scene
    /// drawn with vdm: its map, height scale, address mode, objects and
    /// `params.vdm` tunables (the renderer's defaults where unset), under
    /// the render's cache key. Change a tunable with
    /// `--set materials.M.params.vdm.KEY=VALUE`.
    #[arg(long, conflicts_with_all = [
        "size", "theta", "phi", "curvatures", "curvature_range", "k", "k_mvm",
        "height_scale", "texel_size", "address",
    ])]
    pub scene: Option<PathBuf>,
    /// With --scene: the material (needed only when several materials
    /// with a height map are drawn).
    #[arg(long, requires = "scene")]
    pub material: Option<String>,
    /// With --scene: override a scene key, KEY=VALUE (repeatable), as
    /// `render --set`.
    #[arg(long = "set", value_name = "KEY=VALUE", requires = "scene")]
    pub set: Vec<String>,
    /// Output table file (written atomically).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Longest side of the table's texel grid (larger maps are
    /// box-filtered down by an integer factor), at most 256. The
    /// defaults of this and the sampling flags are the renderer's
    /// (the `vdm` technique's tunables).
    #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_TABLE_SIZE)]
    pub size: u32,
    /// Polar-angle samples.
    #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_THETA_SAMPLES)]
    pub theta: u32,
    /// Azimuth samples.
    #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_PHI_SAMPLES)]
    pub phi: u32,
    /// Curvature samples.
    #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_CURVATURES)]
    pub curvatures: u32,
    /// Curvature range MIN:MAX in texel units of the table (0 is always
    /// a sample); default ±min(2π/W, 1/(5S)): a sphere carrying one
    /// tile round its equator, with the shell at most a fifth of the
    /// radius of curvature.
    #[arg(long, value_name = "MIN:MAX")]
    pub curvature_range: Option<String>,
    /// Eigen-functions of the depth (1..=16).
    #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_K)]
    pub k: u32,
    /// Eigen-functions of the max-view-angle map (1..=16).
    #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_K_MVM)]
    pub k_mvm: u32,
    /// Height scale s, world units.
    #[arg(long, default_value_t = 0.04)]
    pub height_scale: f64,
    /// World size of one texel of the input map (default 1 / width: one
    /// world unit per tile, as on bricks-plane).
    #[arg(long)]
    pub texel_size: Option<f64>,
    /// repeat, clamp or mirror-repeat.
    #[arg(long, default_value = "repeat")]
    pub address: String,
    /// Neither read nor write the cache.
    #[arg(long)]
    pub no_cache: bool,
}

/// `WxH`, e.g. `256x256` (either side may be out of range: see its users).
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("'{s}': expected WxH, e.g. 256x256"))?;
    let w: u32 = w
        .trim()
        .parse()
        .map_err(|_| format!("'{s}': width is not a whole number"))?;
    let h: u32 = h
        .trim()
        .parse()
        .map_err(|_| format!("'{s}': height is not a whole number"))?;
    // The range is checked where the error can name the scene (or command).
    Ok((w, h))
}
