//! The asperity command line: a thin shell over the library.
//!
//! Exit codes: 0 success, 2 bad input (scene, flag, file), 1 internal failure.

use anyhow::Context as _;
use asperity::error::UserFault;
use asperity::gpu::{Context, ContextDesc};
use asperity::reference::truth::TruthOptions;
use asperity::shader::ShaderCompiler;
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Most timed frames of one command (`render --frames`, `accuracy --timed`).
const MAX_TIMED_FRAMES: i64 = asperity::limits::MAX_TIMED_FRAMES as i64;

use asperity::limits::MAX_CURVATURE_SAMPLES;

#[derive(Parser)]
#[command(
    name = "asperity",
    version,
    about = "Rough-surface techniques, rendered and measured"
)]
struct Cli {
    /// Pick the first Vulkan device whose name contains this (also ASPERITY_ADAPTER).
    #[arg(long, global = true)]
    adapter: Option<String>,
    /// Enable the Vulkan validation layer; any validation error fails the command.
    #[arg(long, global = true)]
    validation: bool,
    /// Neither read nor write the shader cache (compiled SPIR-V and the
    /// pipeline cache in ASPERITY_CACHE_DIR/shaders); also
    /// ASPERITY_NO_SHADER_CACHE=1.
    #[arg(long, global = true)]
    no_shader_cache: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Which device was chosen, why, and the features and limits that matter.
    Info {
        #[arg(long)]
        json: bool,
    },
    /// A window on a scene (X11): orbit, switch techniques, measure (README "Viewer").
    View {
        scene: PathBuf,
        /// Override every material's technique.
        #[arg(long)]
        technique: Option<String>,
        /// Window size, WxH (overrides image.size).
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Override a scene key: KEY=VALUE (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Replay timed input events from this file (one a line).
        #[arg(long)]
        script: Option<PathBuf>,
        /// Folder for screenshots.
        #[arg(long, default_value = "out/viewer")]
        out: PathBuf,
    },
    /// Render a scene to a PNG.
    Render {
        scene: PathBuf,
        #[arg(short, long, required_unless_present = "dry_run")]
        output: Option<PathBuf>,
        /// Override every material's technique.
        #[arg(long)]
        technique: Option<String>,
        /// Image size, WxH (overrides image.size).
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Override a scene key: KEY=VALUE (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Print the plan (objects, maps, derived maps, variants, passes, uploads,
        /// workarounds) and the render's report (costs, compiles, precompute sources).
        #[arg(long)]
        explain: bool,
        /// Print the plan only, without creating a Vulkan instance or device
        /// (lavapipe's limits are assumed) and without writing an image.
        #[arg(long)]
        dry_run: bool,
        /// Print the frame's pipeline statistics (patches, TES invocations, primitives,
        /// fragments), its passes and each pass's median timestamp interval.
        #[arg(long)]
        stats: bool,
        /// Timed frames after one warm-up (default with --stats: 9), at most
        /// 1000 (as `accuracy --timed`).
        #[arg(long, value_parser = clap::value_parser!(u32).range(0..=MAX_TIMED_FRAMES))]
        frames: Option<u32>,
        /// Overlay the edges of every drawn (tessellated) triangle.
        #[arg(long)]
        wireframe: bool,
        /// Cull nothing and paint back faces magenta (a hole in a closed surface shows).
        #[arg(long)]
        flag_back_faces: bool,
    },
    /// Every registered technique on every scene, plus a labelled contact sheet.
    Gallery {
        /// Output folder: <scene>__<technique>.png and contact-sheet.png.
        #[arg(short, long, default_value = "out/gallery")]
        output: PathBuf,
        /// Scene files (default: every *.toml in --scene-dir).
        scenes: Vec<PathBuf>,
        /// The folder whose *.toml files are the scenes when none is named
        /// (default: assets/scenes in the current folder, else in the
        /// source tree this binary was built from).
        #[arg(long, value_name = "DIR")]
        scene_dir: Option<PathBuf>,
    },
    /// The exact ground truth of a scene (CPU, f64), cached on disk.
    Reference {
        scene: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// Also write per-pixel buffers (hit, object, uv, distance, normal, shadow) here.
        #[arg(long)]
        gbuffer: Option<PathBuf>,
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Trace shadows toward each light.
        #[arg(long)]
        shadows: bool,
        /// Shade with the exact normal of the relief instead of the normal map.
        #[arg(long)]
        exact_normals: bool,
        /// Neither read nor write the cache.
        #[arg(long)]
        no_cache: bool,
    },
    /// Every error metric of a technique against the ground truth.
    Accuracy {
        scene: PathBuf,
        #[arg(long)]
        technique: Option<String>,
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        #[arg(long)]
        json: bool,
        #[arg(long)]
        shadows: bool,
        /// Shade the truth behind `flip`, PSNR and SSIM with the exact
        /// normals of the relief instead of the normal map (FLIP against
        /// both is reported either way).
        #[arg(long)]
        exact_normals: bool,
        #[arg(long)]
        no_cache: bool,
        /// Write the technique's image, the truth and the FLIP map to this folder.
        #[arg(long)]
        images: Option<PathBuf>,
        /// Time N frames after one warm-up and print the median GPU
        /// timestamp interval and wall time (0: untimed).
        #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=MAX_TIMED_FRAMES))]
        timed: u32,
    },
    /// Run a benchmark sweep: cost, error and bytes of every configuration,
    /// appended to DIR/results.csv and DIR/results.jsonl, then plots,
    /// frontier.md and claims.md. Validation is off unless --validation
    /// (then any validation error fails the sweep); DIR/meta.json records which.
    Bench {
        /// The sweep file (e.g. assets/sweeps/tradeoff.toml).
        sweep: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// The sweep's [quick] variant: at most 60 configurations.
        #[arg(long)]
        quick: bool,
        /// Skip configurations whose key DIR/results.jsonl already holds.
        #[arg(long)]
        resume: bool,
        /// Stop after measuring N configurations (finish later with --resume).
        #[arg(long, value_name = "N")]
        limit: Option<usize>,
        /// Print the configurations and exit without measuring.
        #[arg(long)]
        list: bool,
        /// Neither read nor write the ground-truth cache.
        #[arg(long)]
        no_cache: bool,
    },
    /// Fit the measured profile `technique = "auto"` chooses from: every
    /// main row of a sweep's results (cost and p99 screen error) with its
    /// view's features, and the choice margin fitted by
    /// leave-one-view-out.
    Profile {
        /// The sweep file the results were measured with (e.g. assets/sweeps/profile.toml).
        sweep: PathBuf,
        /// The sweep's results folder (`asperity bench SWEEP -o DIR`).
        results: PathBuf,
        /// The profile to write (JSON).
        #[arg(short, long)]
        output: PathBuf,
        /// The cost the profile predicts: process CPU time per frame
        /// (lavapipe's work, whatever else the machine runs) or the
        /// timestamp interval (a GPU's).
        #[arg(long, default_value = "cpu_ms", value_parser = ["cpu_ms", "gpu_ms"])]
        cost: String,
    },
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
    Selftest {
        #[arg(short, long)]
        output: PathBuf,
        /// Image size, WxH.
        #[arg(long, default_value = "256x256", value_parser = parse_size)]
        size: (u32, u32),
        /// Tessellation level (clamped to the device limit).
        #[arg(long, default_value_t = 8.0)]
        level: f32,
        #[arg(long)]
        wireframe: bool,
    },
}

#[derive(Subcommand)]
enum CacheCommand {
    /// Each cache's folder, files and bytes.
    Info,
    /// Remove every cached file (they are rebuilt when needed).
    Clean,
}

#[derive(Subcommand)]
enum VdmCommand {
    /// Precompute, compress and cache the 5D table of a height map, or of
    /// a scene's material as `render` builds it; prints an estimate of the
    /// time first, a progress bar on a terminal, then the time, sizes and
    /// reconstruction errors.
    Build {
        /// An 8- or 16-bit PNG height map.
        #[arg(required_unless_present = "scene", conflicts_with = "scene")]
        heightmap: Option<PathBuf>,
        /// Build the table `render` builds for a material of this scene
        /// drawn with vdm: its map, height scale, address mode, objects and
        /// `params.vdm` tunables (the renderer's defaults where unset), under
        /// the render's cache key. Change a tunable with
        /// `--set materials.M.params.vdm.KEY=VALUE`.
        #[arg(long, conflicts_with_all = [
            "size", "theta", "phi", "curvatures", "curvature_range", "k", "k_mvm",
            "height_scale", "texel_size", "address",
        ])]
        scene: Option<PathBuf>,
        /// With --scene: the material (needed only when several materials
        /// with a height map are drawn).
        #[arg(long, requires = "scene")]
        material: Option<String>,
        /// With --scene: override a scene key, KEY=VALUE (repeatable), as
        /// `render --set`.
        #[arg(long = "set", value_name = "KEY=VALUE", requires = "scene")]
        set: Vec<String>,
        /// Output table file (written atomically).
        #[arg(short, long)]
        output: PathBuf,
        /// Longest side of the table's texel grid (larger maps are
        /// box-filtered down by an integer factor), at most 256. The
        /// defaults of this and the sampling flags are the renderer's
        /// (the `vdm` technique's tunables).
        #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_TABLE_SIZE)]
        size: u32,
        /// Polar-angle samples.
        #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_THETA_SAMPLES)]
        theta: u32,
        /// Azimuth samples.
        #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_PHI_SAMPLES)]
        phi: u32,
        /// Curvature samples.
        #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_CURVATURES)]
        curvatures: u32,
        /// Curvature range MIN:MAX in texel units of the table (0 is always
        /// a sample); default ±min(2π/W, 1/(5S)): a sphere carrying one
        /// tile round its equator, with the shell at most a fifth of the
        /// radius of curvature.
        #[arg(long, value_name = "MIN:MAX")]
        curvature_range: Option<String>,
        /// Eigen-functions of the depth (1..=16).
        #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_K)]
        k: u32,
        /// Eigen-functions of the max-view-angle map (1..=16).
        #[arg(long, default_value_t = asperity::technique::vdm::DEFAULT_K_MVM)]
        k_mvm: u32,
        /// Height scale s, world units.
        #[arg(long, default_value_t = 0.04)]
        height_scale: f64,
        /// World size of one texel of the input map (default 1 / width: one
        /// world unit per tile, as on bricks-plane).
        #[arg(long)]
        texel_size: Option<f64>,
        /// repeat, clamp or mirror-repeat.
        #[arg(long, default_value = "repeat")]
        address: String,
        /// Neither read nor write the cache.
        #[arg(long)]
        no_cache: bool,
    },
}

/// A user mistake: printed as one line, exit code 2. Made only by [`user`]
/// (a library error that says it is the user's) and [`bad`] (the CLI's own
/// checks); anything else leaves `run` as an internal failure, exit code 1.
#[derive(Debug)]
struct UserError(String);

impl std::fmt::Display for UserError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UserError {}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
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

fn context(cli: &Cli) -> anyhow::Result<Context> {
    Context::new(&ContextDesc {
        validation: cli.validation,
        adapter: cli.adapter.clone(),
        ..Default::default()
    })
    .context("creating the Vulkan context")
}

fn check_validation(ctx: &Context) -> anyhow::Result<()> {
    let report = ctx.validation_report();
    if report.errors > 0 {
        anyhow::bail!(
            "{} validation error(s):\n{}",
            report.errors,
            report.messages.join("\n")
        );
    }
    Ok(())
}

/// Parses a scene with the CLI's overrides; errors are user errors.
fn load_scene(
    path: &std::path::Path,
    technique: &Option<String>,
    size: &Option<(u32, u32)>,
    set: &[String],
) -> anyhow::Result<asperity::scene::desc::LoadedScene> {
    let overrides = cli_overrides(path, technique, size, set)?;
    asperity::scene::desc::SceneDesc::load(path, &overrides, &asperity::technique::Catalog)
        .map_err(user)
}

/// The overrides `--technique`, `--size` and `--set` make, checked.
fn cli_overrides(
    path: &std::path::Path,
    technique: &Option<String>,
    size: &Option<(u32, u32)>,
    set: &[String],
) -> anyhow::Result<Vec<String>> {
    use asperity::scene::desc::MAX_IMAGE_SIDE;
    let mut overrides = Vec::new();
    if let Some(t) = technique {
        if t != asperity::scene::desc::AUTO && asperity::technique::find(t).is_none() {
            return Err(bad(format!(
                "{}: --technique {t}: unknown technique; allowed: {}, {}",
                path.display(),
                asperity::scene::desc::AUTO,
                asperity::technique::names().join(", ")
            )));
        }
        overrides.push(format!("technique=\"{t}\""));
    }
    if let Some((w, h)) = size {
        if !(1..=MAX_IMAGE_SIDE).contains(w) || !(1..=MAX_IMAGE_SIDE).contains(h) {
            return Err(bad(format!(
                "{}: --size {w}x{h}: each side must be in 1..={MAX_IMAGE_SIDE}",
                path.display()
            )));
        }
        overrides.push(format!("image.size=[{w},{h}]"));
    }
    overrides.extend(set.iter().cloned());
    Ok(overrides)
}

fn truth_options(shadows: bool, exact_normals: bool, no_cache: bool) -> TruthOptions {
    TruthOptions {
        shadows,
        exact_normals,
        progress: cli_progress(),
        cache_dir: (!no_cache).then(asperity::io::default_cache_dir),
    }
}

/// A library error as the CLI reports it: the user's ([`UserFault`]) as a
/// [`UserError`], anything else as itself. Add where it happened with
/// anyhow's `.context(...)`, which both kinds print.
fn user<E>(e: E) -> anyhow::Error
where
    E: UserFault + std::error::Error + Send + Sync + 'static,
{
    if e.is_user_error() {
        UserError(e.to_string()).into()
    } else {
        e.into()
    }
}

/// Refuses a command whose estimated memory or map precompute exceeds the
/// budget (`asperity::budget`), before anything large is read or built.
fn check_budget(
    loaded: &asperity::scene::desc::LoadedScene,
    work: asperity::budget::Work,
) -> anyhow::Result<asperity::budget::Estimate> {
    let budget = asperity::budget::Budget::from_env().map_err(user)?;
    let estimate = asperity::budget::Estimate::for_scene(loaded, work).map_err(user)?;
    estimate.check(&budget, &loaded.file).map_err(user)?;
    Ok(estimate)
}

/// A mistake the CLI's own checks found (a flag out of range).
fn bad(message: impl Into<String>) -> anyhow::Error {
    UserError(message.into()).into()
}

/// Checks every output file of a command against its inputs and the file
/// system before the first is written (see `io::check_output`).
fn check_outputs(files: &[&std::path::Path], inputs: &[PathBuf]) -> anyhow::Result<()> {
    for f in files {
        asperity::io::check_output(f, inputs).map_err(user)?;
    }
    Ok(())
}

/// [`check_outputs`] for an output folder and the files a command writes
/// in it.
fn check_output_dir(
    dir: &std::path::Path,
    names: &[&str],
    inputs: &[PathBuf],
) -> anyhow::Result<()> {
    asperity::io::check_output_dir(dir, inputs).map_err(user)?;
    let files: Vec<PathBuf> = names.iter().map(|n| dir.join(n)).collect();
    check_outputs(
        &files.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
        inputs,
    )
}

/// The variable that turns the shader cache off as `--no-shader-cache` does
/// (any value but empty or `0`).
const NO_SHADER_CACHE_VAR: &str = "ASPERITY_NO_SHADER_CACHE";

/// Whether the shader cache is on: neither `--no-shader-cache` nor
/// `ASPERITY_NO_SHADER_CACHE` says otherwise.
fn shader_cache_on(cli: &Cli) -> bool {
    let env_off = std::env::var_os(NO_SHADER_CACHE_VAR).is_some_and(|v| !v.is_empty() && v != "0");
    !cli.no_shader_cache && !env_off
}

/// The renderer every command uses: the embedded shaders (or
/// `ASPERITY_GLSL_DIR`'s), VDM tables and cone maps cached on disk, and compiled shaders
/// and the pipeline cache too unless the shader cache is off.
fn cli_renderer(cli: &Cli, ctx: &Context) -> anyhow::Result<asperity::render::renderer::Renderer> {
    Ok(
        asperity::render::renderer::Renderer::new(ctx.clone(), ShaderCompiler::from_env()?)
            .with_vdm_cache(Some(asperity::surface::vdm::default_cache_dir()))
            .with_cone_cache(Some(asperity::surface::cone_map::default_cache_dir()))
            .with_shader_cache(shader_cache_on(cli).then(asperity::shader::default_cache_dir)),
    )
}

/// The cache folders: the ground truth's, the VDM tables', the shaders', the
/// cone maps'.
fn cache_dirs() -> [PathBuf; 4] {
    [
        asperity::io::default_cache_dir(),
        asperity::surface::vdm::default_cache_dir(),
        asperity::shader::default_cache_dir(),
        asperity::surface::cone_map::default_cache_dir(),
    ]
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    if matches!(
        cli.command,
        Command::Render { .. }
            | Command::Reference { .. }
            | Command::Accuracy { .. }
            | Command::Bench { .. }
            | Command::Gallery { .. }
            | Command::Vdm { .. }
    ) {
        // Temporary files of runs killed during a cache write.
        for dir in cache_dirs() {
            asperity::io::remove_stale_temps(&dir, asperity::io::STALE_TEMP_AGE);
        }
    }
    match &cli.command {
        Command::View {
            scene,
            technique,
            size,
            set,
            script,
            out,
        } => {
            let overrides = cli_overrides(scene, technique, size, set)?;
            let script = match script {
                Some(p) => Some(asperity::viewer::script::Script::load(p).map_err(user)?),
                None => None,
            };
            let shaders = shader_cache_on(cli).then(asperity::shader::default_cache_dir);
            let mut auto_seen = false;
            let summary = asperity::viewer::run(
                asperity::viewer::ViewerOptions {
                    scene: scene.clone(),
                    overrides,
                    script,
                    out_dir: out.clone(),
                    validation: cli.validation,
                    adapter: cli.adapter.clone(),
                    shader_cache: shaders,
                    vdm_cache: Some(asperity::surface::vdm::default_cache_dir()),
                    cone_cache: Some(asperity::surface::cone_map::default_cache_dir()),
                    truth_cache: Some(asperity::io::default_cache_dir()),
                },
                &mut |e| match e {
                    asperity::viewer::ViewerEvent::Screenshot(p) => {
                        println!("screenshot: {}", p.display())
                    }
                    asperity::viewer::ViewerEvent::Note(n) => eprintln!("view: {n}"),
                    asperity::viewer::ViewerEvent::Auto(a) => {
                        auto_seen = true;
                        println!("auto: {a}")
                    }
                },
            )
            .map_err(user)?;
            if auto_seen {
                println!(
                    "auto: {} change(s) of choice as the camera moved",
                    summary.auto_changes
                );
            }
            println!(
                "view: {} frames, median GPU {} ms over the last 30{}",
                summary.frames,
                summary
                    .median_gpu_ms
                    .map_or("-".to_string(), |m| format!("{m:.3}")),
                if summary.hidden_wakeups > 0 {
                    format!(
                        "; while hidden: {} wake-ups, {} frames",
                        summary.hidden_wakeups, summary.hidden_frames
                    )
                } else {
                    String::new()
                }
            );
            if summary.validation.errors > 0 {
                anyhow::bail!(
                    "{} validation error(s):\n{}",
                    summary.validation.errors,
                    summary.validation.messages.join("\n")
                );
            }
            Ok(())
        }
        Command::Cache { command } => {
            for dir in cache_dirs() {
                let u = match command {
                    CacheCommand::Info => asperity::io::cache_usage(&dir),
                    CacheCommand::Clean => asperity::io::clean_cache(&dir).map_err(user)?,
                };
                let verb = if matches!(command, CacheCommand::Clean) {
                    "removed "
                } else {
                    ""
                };
                println!(
                    "{}: {verb}{} files, {} bytes",
                    u.dir.display(),
                    u.files,
                    u.bytes
                );
            }
            Ok(())
        }
        Command::Reference {
            scene,
            output,
            gbuffer,
            size,
            set,
            shadows,
            exact_normals,
            no_cache,
        } => {
            let loaded = load_scene(scene, &None, size, set)?;
            let inputs = loaded.input_files();
            check_outputs(&[output], &inputs)?;
            check_budget(&loaded, asperity::budget::Work::TRUTH)?;
            if let Some(dir) = gbuffer {
                check_output_dir(
                    dir,
                    &[
                        "hit.png",
                        "object.png",
                        "uv.png",
                        "distance.png",
                        "normal.png",
                        "shadow.png",
                    ],
                    &inputs,
                )?;
            }
            let gt = asperity::reference::truth::ground_truth(
                &loaded,
                &truth_options(*shadows, *exact_normals, *no_cache),
            )
            // A bad input the scene points at (exit 2), or a non-finite
            // value the truth produced (exit 1).
            .map_err(user)?;
            asperity::io::write_png_atomic(output, &gt.color).map_err(user)?;
            if let Some(dir) = gbuffer {
                asperity::reference::truth::write_gbuffer(&gt, dir).map_err(user)?;
            }
            println!(
                "wrote {} ({}, key {}, {:.2} s)",
                output.display(),
                if gt.cache_hit { "cache hit" } else { "traced" },
                gt.key,
                gt.seconds
            );
            Ok(())
        }
        Command::Accuracy {
            scene,
            technique,
            size,
            set,
            json,
            shadows,
            exact_normals,
            no_cache,
            images,
            timed,
        } => {
            let loaded = load_scene(scene, technique, size, set)?;
            if let Some(dir) = images {
                check_output_dir(
                    dir,
                    &["technique.png", "truth.png", "flip.png"],
                    &loaded.input_files(),
                )?;
            }
            check_budget(&loaded, asperity::budget::Work::MEASURE)?;
            let ctx = context(cli)?;
            let renderer = cli_renderer(cli, &ctx)?;
            let truth = truth_options(*shadows, *exact_normals, *no_cache);
            let mut acc = asperity::accuracy::measure(
                &renderer,
                &loaded,
                &asperity::accuracy::AccuracyOptions {
                    truth: truth.clone(),
                    timed_frames: *timed,
                },
            )
            .map_err(user)?;
            acc.add_both_truths(&loaded, &truth).map_err(user)?;
            for w in acc
                .render
                .plan
                .warnings
                .iter()
                .chain(&acc.render.coverage_warnings())
            {
                eprintln!("warning: {w}");
            }
            if let Some(dir) = images {
                asperity::io::write_png_atomic(&dir.join("technique.png"), &acc.render.color)
                    .map_err(user)?;
                asperity::io::write_png_atomic(&dir.join("truth.png"), &acc.truth.color)
                    .map_err(user)?;
                let flip = asperity::metrics::compare(&acc.truth.color, &acc.render.color, None)?;
                asperity::io::write_png_atomic(&dir.join("flip.png"), &flip.flip_map)
                    .map_err(user)?;
            }
            if *json {
                println!("{}", serde_json::to_string_pretty(&acc.report)?);
            } else {
                print!("{}", acc.report.text());
            }
            check_validation(&ctx)
        }
        Command::Render {
            scene,
            output,
            technique,
            size,
            set,
            explain,
            dry_run,
            stats,
            frames,
            wireframe,
            flag_back_faces,
        } => {
            let loaded = load_scene(scene, technique, size, set)?;
            let timed_frames = frames.unwrap_or(if *stats { 9 } else { 0 });
            let options = asperity::render::renderer::RenderOptions {
                timed_frames,
                wireframe: *wireframe,
                flag_back_faces: *flag_back_faces,
                // The analysis targets count each object's pixels (the
                // "drew no pixels" warning); a timed render leaves them
                // out, so its timings are of the colour frame alone.
                analysis: timed_frames == 0,
                ..Default::default()
            };
            let work = asperity::budget::Work {
                analysis: options.analysis,
                ..asperity::budget::Work::RENDER
            };
            if *dry_run {
                let limits = asperity::render::plan::DeviceLimits::assumed_lavapipe();
                let plan =
                    asperity::render::plan::Plan::new(&loaded, &limits, &options).map_err(user)?;
                for w in &plan.warnings {
                    eprintln!("warning: {w}");
                }
                print!("{}", plan.explain());
                let budget = asperity::budget::Budget::from_env().map_err(user)?;
                let estimate =
                    asperity::budget::Estimate::for_scene(&loaded, work).map_err(user)?;
                print!("{}", estimate.explain(Some(&budget)));
                return Ok(());
            }
            let Some(output) = output else {
                return Err(bad("render: -o OUT.png is required without --dry-run"));
            };
            check_outputs(&[output], &loaded.input_files())?;
            let estimate = check_budget(&loaded, work)?;
            let ctx = context(cli)?;
            let renderer = cli_renderer(cli, &ctx)?;
            let out = renderer.render(&loaded, &options).map_err(user)?;
            for w in out.plan.warnings.iter().chain(&out.coverage_warnings()) {
                eprintln!("warning: {w}");
            }
            asperity::io::write_png_atomic(output, &out.color).map_err(user)?;
            if *explain {
                print!("{}", out.plan.explain());
                for w in out.coverage_warnings() {
                    println!("  warning: {w}");
                }
                print!("{}", estimate.explain(None));
                print!("{}", out.report.explain());
            }
            if *stats {
                for (name, value) in &out.statistics {
                    println!("  {name:<44} {value}");
                }
                print!("{}", out.pass_report());
            }
            if let (Some(g), Some(w)) = (out.timing.median_gpu_ms(), out.timing.median_wall_ms()) {
                println!(
                    "  median of {} frames: timestamps {g:.3} ms, wall {w:.3} ms{}",
                    out.timing.gpu_ms.len(),
                    out.timing
                        .median_cpu_ms()
                        .map_or(String::new(), |c| format!(", process CPU {c:.3} ms"))
                );
            }
            println!("wrote {}", output.display());
            check_validation(&ctx)
        }
        Command::Gallery {
            output,
            scenes,
            scene_dir,
        } => {
            let scenes = if scenes.is_empty() {
                let dir = scene_dir.clone().unwrap_or_else(default_scene_dir);
                asperity::gallery::scenes_in(&dir).map_err(user)?
            } else {
                scenes.clone()
            };
            let mut inputs = Vec::new();
            let mut names = vec!["contact-sheet.png".to_string()];
            for path in &scenes {
                // A scene that does not load is render_gallery's to report.
                if let Ok(loaded) =
                    asperity::scene::desc::SceneDesc::load(path, &[], &asperity::technique::Catalog)
                {
                    inputs.extend(loaded.input_files());
                    check_budget(&loaded, asperity::budget::Work::RENDER)?;
                }
                let scene = asperity::gallery::scene_name(path);
                for t in asperity::technique::names() {
                    names.push(format!("{scene}__{t}.png"));
                }
            }
            check_output_dir(
                output,
                &names.iter().map(String::as_str).collect::<Vec<_>>(),
                &inputs,
            )?;
            let ctx = context(cli)?;
            let renderer = cli_renderer(cli, &ctx)?;
            let report =
                asperity::gallery::render_gallery(&renderer, &scenes, output).map_err(user)?;
            println!(
                "wrote {} images ({} scenes x {} techniques) to {}",
                report.entries.len(),
                report.scenes.len(),
                report.techniques.len(),
                output.display()
            );
            println!("contact sheet: {}", report.contact_sheet.display());
            check_validation(&ctx)
        }
        Command::Profile {
            sweep,
            results,
            output,
            cost,
        } => {
            let sweep_file = sweep.clone();
            let sweep = asperity::bench::sweep::Sweep::load(sweep, false).map_err(user)?;
            check_outputs(&[output], &[sweep_file])?;
            let cost = if cost == "gpu_ms" {
                asperity::bench::crossover::CostFigure::GpuMs
            } else {
                asperity::bench::crossover::CostFigure::CpuMs
            };
            let profile = asperity::bench::profile::fit(&sweep, results, cost).map_err(bad)?;
            let text = serde_json::to_string(&profile)? + "\n";
            asperity::io::write_atomic(output, text.as_bytes())?;
            for line in asperity::bench::profile::summary(&profile) {
                println!("{line}");
            }
            println!("wrote {}", output.display());
            Ok(())
        }
        Command::Bench {
            sweep,
            output,
            quick,
            resume,
            limit,
            list,
            no_cache,
        } => {
            let sweep_file = sweep.clone();
            let sweep = asperity::bench::sweep::Sweep::load(sweep, *quick).map_err(user)?;
            let mut inputs = vec![sweep_file];
            for c in &sweep.configs {
                if !inputs.contains(&c.scene_path) {
                    inputs.push(c.scene_path.clone());
                }
            }
            check_output_dir(
                output,
                &[
                    "results.csv",
                    "results.jsonl",
                    "meta.json",
                    "frontier.md",
                    "claims.md",
                ],
                &inputs,
            )?;
            if *list {
                for c in &sweep.configs {
                    println!("{}", c.key);
                }
                for n in &sweep.notes {
                    println!("note: {n}");
                }
                println!("{} configurations", sweep.configs.len());
                return Ok(());
            }
            asperity::io::check_own_dir(output, &["meta.json", "results.jsonl", "results.csv"])
                .map_err(user)?;
            // Off unless asked for: the layer's cost would be in every
            // timing. meta.json records which it was.
            let ctx = context(cli)?;
            let renderer = cli_renderer(cli, &ctx)?;
            let summary = asperity::bench::run(
                &renderer,
                &sweep,
                &asperity::bench::BenchOptions {
                    out: output.clone(),
                    resume: *resume,
                    limit: *limit,
                    truth_cache: (!no_cache).then(asperity::io::default_cache_dir),
                    progress: cli_progress(),
                    no_report: false,
                    // The checkout this binary was built from ("unknown"
                    // once it has moved away).
                    source_dir: Some(PathBuf::from(env!("CARGO_MANIFEST_DIR"))),
                },
            )
            .map_err(user)?;
            println!(
                "bench: {} configurations, {} measured, {} already present, {} left, {:.1} s; see {}/frontier.md and claims.md",
                summary.configurations,
                summary.measured,
                summary.skipped_present,
                summary.remaining,
                summary.seconds,
                output.display()
            );
            check_validation(&ctx)
        }
        Command::Vdm { command } => match command {
            VdmCommand::Build {
                heightmap: None,
                scene: Some(scene),
                material,
                set,
                output,
                no_cache,
                ..
            } => vdm_build_scene(scene, material.as_deref(), set, output, *no_cache),
            VdmCommand::Build {
                heightmap: None, ..
            } => Err(bad("vdm build: give HEIGHTMAP.png or --scene SCENE.toml")),
            VdmCommand::Build {
                heightmap: Some(heightmap),
                output,
                size,
                theta,
                phi,
                curvatures,
                curvature_range,
                k,
                k_mvm,
                height_scale,
                texel_size,
                address,
                no_cache,
                ..
            } => vdm_build(&VdmBuildArgs {
                heightmap,
                output,
                size: *size,
                theta: *theta,
                phi: *phi,
                curvatures: *curvatures,
                curvature_range: curvature_range.as_deref(),
                k: *k,
                k_mvm: *k_mvm,
                height_scale: *height_scale,
                texel_size: *texel_size,
                address,
                no_cache: *no_cache,
            }),
        },
        Command::Techniques { json } => {
            if *json {
                let list: Vec<serde_json::Value> = asperity::technique::REGISTRY
                    .iter()
                    .map(serde_json::to_value)
                    .collect::<Result<_, _>>()?;
                println!("{}", serde_json::to_string_pretty(&list)?);
            } else {
                print!("{}", asperity::technique::classification_table());
            }
            Ok(())
        }
        Command::Info { json } => {
            let ctx = context(cli)?;
            let info = ctx.info();
            if *json {
                println!("{}", serde_json::to_string_pretty(info)?);
            } else {
                println!("device:        {} ({})", info.name, info.device_type);
                println!("driver:        {} {}", info.driver_name, info.driver_info);
                println!("Vulkan:        {}", info.api_version);
                println!("chosen:        {}", info.chosen_because);
                for c in &info.candidates {
                    println!("  candidate:   {c}");
                }
                let missing = info.features.missing();
                println!(
                    "features:      {}",
                    if missing.is_empty() {
                        "tessellation, pipeline statistics, wireframe, anisotropy, dynamic rendering, synchronization2, maintenance4".to_string()
                    } else {
                        format!("MISSING {}", missing.join(", "))
                    }
                );
                println!(
                    "max tess level:{:>6}",
                    info.max_tessellation_generation_level
                );
                println!("max patch size:{:>6}", info.max_tessellation_patch_size);
                println!("push constants:{:>6} bytes", info.max_push_constants_size);
                println!(
                    "timestamps:    {} ns period, {} valid bits",
                    info.timestamp_period_ns, info.timestamp_valid_bits
                );
            }
            check_validation(&ctx)
        }
        Command::Selftest {
            output,
            size,
            level,
            wireframe,
        } => {
            if size.0 == 0 || size.1 == 0 {
                return Err(bad(format!(
                    "selftest: --size {}x{}: width and height must be at least 1",
                    size.0, size.1
                )));
            }
            check_outputs(&[output], &[])?;
            let ctx = context(cli)?;
            let shaders = ShaderCompiler::from_env()?;
            let max = ctx.info().max_tessellation_generation_level as f32;
            if !level.is_finite() || *level < 1.0 {
                return Err(bad(format!("--level {level}: allowed 1..={max}")));
            }
            let clamped = level.min(max);
            if clamped < *level {
                eprintln!("--level {level} clamped to the device limit {max}");
            }
            let max_dim = ctx.info().max_image_dimension_2d;
            if size.0 > max_dim || size.1 > max_dim {
                return Err(bad(format!(
                    "--size {}x{}: the device allows at most {max_dim} on a side",
                    size.0, size.1
                )));
            }
            // Warm up once: the first submission pays llvmpipe's JIT.
            asperity::selftest::render_triangle(
                &ctx, &shaders, size.0, size.1, clamped, *wireframe,
            )?;
            let r = asperity::selftest::render_triangle(
                &ctx, &shaders, size.0, size.1, clamped, *wireframe,
            )?;
            asperity::io::write_png_atomic(output, &r.image).map_err(user)?;
            println!(
                "wrote {} ({}x{}, level {clamped}): GPU {:.3} ms, wall {:.3} ms",
                output.display(),
                size.0,
                size.1,
                r.gpu_time.as_secs_f64() * 1e3,
                r.wall_time.as_secs_f64() * 1e3
            );
            for (name, value) in &r.statistics {
                println!("  {name:<44} {value}");
            }
            check_validation(&ctx)
        }
    }
}

/// `assets/scenes` in the current folder if there is one, else the source
/// tree's this binary was built from (if it is still there).
fn default_scene_dir() -> PathBuf {
    let here = PathBuf::from("assets/scenes");
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes");
    if !here.is_dir() && built.is_dir() {
        built
    } else {
        here
    }
}

/// The CLI's logger: the library's `log` records on stderr. `ASPERITY_LOG`
/// (off, error, warn, info, debug, trace; default warn) sets the level.
struct StderrLogger {
    level: log::LevelFilter,
}

impl log::Log for StderrLogger {
    fn enabled(&self, meta: &log::Metadata<'_>) -> bool {
        meta.level() <= self.level
    }

    fn log(&self, record: &log::Record<'_>) {
        use std::io::Write as _;
        if !self.enabled(record.metadata()) {
            return;
        }
        // Best effort: a closed stderr is no error.
        let mut err = std::io::stderr().lock();
        let level = match record.level() {
            log::Level::Error => "error",
            log::Level::Warn => "warning",
            log::Level::Info => "info",
            log::Level::Debug => "debug",
            log::Level::Trace => "trace",
        };
        let _ = writeln!(err, "{level}: {}", record.args());
    }

    fn flush(&self) {}
}

/// `ASPERITY_LOG=off`: no progress bars or progress notes either.
static PROGRESS_OFF: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// The CLI's [`asperity::io::Progress`]: one indicatif bar per stage on
/// stderr, with the steps done, elapsed time and ETA, drawn only when
/// stderr is a terminal (indicatif's `ProgressDrawTarget::stderr()` hides
/// itself otherwise, so tests and CI logs get no bar); notes are lines on
/// stderr either way.
struct BarProgress {
    bar: std::sync::Mutex<Option<indicatif::ProgressBar>>,
}

impl BarProgress {
    fn finish(&self) {
        if let Ok(mut b) = self.bar.lock()
            && let Some(bar) = b.take()
        {
            bar.finish_and_clear();
        }
    }
}

impl asperity::io::Progress for BarProgress {
    fn stage(&self, name: &str, total: u64, unit: &str) {
        use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
        self.finish();
        let bar = if total > 0 {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            // Short enough for an 80-column terminal.
            let template = format!("{{msg}} [{{bar:20}}] {{pos}}/{{len}} {unit}, ETA {{eta}}");
            if let Ok(style) = ProgressStyle::with_template(&template) {
                bar.set_style(style.progress_chars("#>."));
            }
            bar
        } else {
            let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
            if let Ok(style) = ProgressStyle::with_template("{spinner} {msg}, {elapsed} elapsed") {
                bar.set_style(style);
            }
            bar.enable_steady_tick(std::time::Duration::from_millis(200));
            bar
        };
        bar.set_message(name.to_string());
        if let Ok(mut b) = self.bar.lock() {
            *b = Some(bar);
        }
    }

    fn advance(&self, done: u64) {
        if let Ok(b) = self.bar.lock()
            && let Some(bar) = b.as_ref()
            && done > bar.position()
        {
            bar.set_position(done);
        }
    }

    fn note(&self, line: &str) {
        match self.bar.lock().ok().as_deref().and_then(Option::as_ref) {
            Some(bar) if !bar.is_hidden() => bar.println(line),
            _ => eprintln!("{line}"),
        }
    }
}

impl Drop for BarProgress {
    fn drop(&mut self) {
        self.finish();
    }
}

/// The progress sink of a command: bars on stderr (see [`BarProgress`]),
/// none with `ASPERITY_LOG=off`.
fn cli_progress() -> asperity::io::ProgressSink {
    if PROGRESS_OFF.load(std::sync::atomic::Ordering::Relaxed) {
        return None;
    }
    Some(std::sync::Arc::new(BarProgress {
        bar: std::sync::Mutex::new(None),
    }))
}

/// Installs [`StderrLogger`] at `ASPERITY_LOG`'s level.
fn install_logger() {
    let text = std::env::var("ASPERITY_LOG").unwrap_or_default();
    let level = match text.trim().parse::<log::LevelFilter>() {
        Ok(level) => level,
        Err(_) if text.trim().is_empty() => log::LevelFilter::Warn,
        Err(_) => {
            eprintln!(
                "warning: ASPERITY_LOG={text}: not a level (off, error, warn, info, debug, trace); using warn"
            );
            log::LevelFilter::Warn
        }
    };
    PROGRESS_OFF.store(
        level == log::LevelFilter::Off,
        std::sync::atomic::Ordering::Relaxed,
    );
    if log::set_logger(Box::leak(Box::new(StderrLogger { level }))).is_ok() {
        log::set_max_level(level);
    }
}

/// Rust starts a binary with SIGPIPE ignored, so a write to a closed pipe
/// (`asperity cache info | head -1`) returns EPIPE and `println!` panics
/// with "Broken pipe". A command-line tool ends quietly there instead, as
/// the shell's own tools do: the default action, which ends the process.
/// Files are written atomically (temporary file, then rename), so ending
/// mid-write never leaves a partial output.
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first in main, before any thread starts; SIG_DFL is
    // a valid disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    restore_sigpipe();
    install_logger();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => {
            // --help and --version print in full.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // One line, as every other bad input: clap's first line (the
            // error itself), without its usage and tips.
            let text = e.to_string();
            let line = text
                .lines()
                .map(str::trim)
                .find(|l| !l.is_empty())
                .unwrap_or("error: bad arguments");
            if line.starts_with("error:") {
                eprintln!("{line}");
            } else {
                eprintln!("error: {line}");
            }
            return ExitCode::from(2);
        }
    };
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if e.downcast_ref::<UserError>().is_some() {
                // One line, whatever a library message holds (with the
                // context added on the way out, if any).
                let text = format!("{e:#}");
                let parts: Vec<&str> = text
                    .lines()
                    .map(str::trim)
                    .filter(|l| !l.is_empty())
                    .collect();
                eprintln!("error: {}", parts.join("; "));
                ExitCode::from(2)
            } else {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        }
    }
}

struct VdmBuildArgs<'a> {
    heightmap: &'a std::path::Path,
    output: &'a std::path::Path,
    size: u32,
    theta: u32,
    phi: u32,
    curvatures: u32,
    curvature_range: Option<&'a str>,
    k: u32,
    k_mvm: u32,
    height_scale: f64,
    texel_size: Option<f64>,
    address: &'a str,
    no_cache: bool,
}

fn vdm_build(a: &VdmBuildArgs) -> anyhow::Result<()> {
    use asperity::scene::vdm_params::{CurvatureSpan, TexelSize, VdmRequest};
    use asperity::surface::vdm::{self, BuildOptions, VdmParams};
    let map = asperity::surface::HeightMap::load(a.heightmap).map_err(|e| bad(e.to_string()))?;
    check_outputs(&[a.output], &[a.heightmap.to_path_buf()])?;
    if !(1..=256).contains(&a.size) {
        return Err(bad(format!("--size {}: allowed 1..=256", a.size)));
    }
    if !(1..=MAX_CURVATURE_SAMPLES).contains(&a.curvatures) {
        return Err(bad(format!(
            "--curvatures {}: allowed 1..={MAX_CURVATURE_SAMPLES}",
            a.curvatures
        )));
    }
    let address: asperity::surface::AddressMode =
        serde_json::from_value(serde_json::Value::String(a.address.to_string())).map_err(|_| {
            bad(format!(
                "--address {}: allowed repeat, clamp, mirror-repeat",
                a.address
            ))
        })?;
    let curvatures = match a.curvature_range {
        None => CurvatureSpan::OneTile,
        Some(text) => {
            let parsed = text
                .split_once(':')
                .and_then(|(l, h)| {
                    Some((l.trim().parse::<f64>().ok()?, h.trim().parse::<f64>().ok()?))
                })
                .filter(|(l, h)| l.is_finite() && h.is_finite() && l <= h);
            let (lo, hi) = parsed.ok_or_else(|| {
                bad(format!(
                    "--curvature-range {text}: expected MIN:MAX, two finite numbers with MIN <= MAX"
                ))
            })?;
            CurvatureSpan::Range(lo, hi)
        }
    };
    let fit = VdmParams::for_map(
        &map,
        &VdmRequest {
            height_scale: a.height_scale,
            address,
            texel: TexelSize::Input(a.texel_size.unwrap_or(1.0 / f64::from(map.width()))),
            max_side: a.size,
            max_scale_texels: None,
            theta_samples: a.theta,
            phi_samples: a.phi,
            curvature_samples: a.curvatures,
            curvatures,
            max_bend: None,
            k: a.k,
            k_mvm: a.k_mvm,
            fit_rank: false,
        },
    );
    let params = fit.params;
    if fit.factor > 1 {
        println!(
            "downsampled {}x{} to {}x{} (box filter, factor {}); a texel is now {} world units",
            map.width(),
            map.height(),
            fit.map.width(),
            fit.map.height(),
            fit.factor,
            params.world_per_texel
        );
    }
    let options = BuildOptions {
        cache_dir: (!a.no_cache).then(vdm::default_cache_dir),
        progress: cli_progress(),
    };
    // Refused before the estimate: a table that cannot be built.
    params
        .validate(fit.map.width(), fit.map.height())
        .and_then(|()| params.check_scale_texels())
        .map_err(user)
        .with_context(|| a.heightmap.display().to_string())?;
    print_estimate(&fit.map, &params, &options);
    let table = vdm::build(&fit.map, &params, &options)
        .map_err(user)
        .with_context(|| a.heightmap.display().to_string())?;
    drop(options);
    table.save(a.output).map_err(user)?;
    print_table_report(&table, a.output);
    Ok(())
}

/// The cost model's estimate ([`asperity::surface::vdm::estimate`]), one
/// line before the build starts (or that the cache holds the table).
fn print_estimate(
    map: &asperity::surface::HeightMap,
    params: &asperity::surface::vdm::VdmParams,
    options: &asperity::surface::vdm::BuildOptions,
) {
    use asperity::surface::vdm;
    if vdm::is_cached(map, params, options) {
        println!("estimate: in the cache, no build");
        return;
    }
    let e = vdm::estimate(map, params);
    println!(
        "estimate: {:.1} s on {} threads (cost model, per thread: {} rays x {:.1e} s + {:.2} cells a ray x ({} flat rays x {:.1e} s + {} curved rays x {:.1e} s) + {:.2e} factor multiply-adds x {:.1e} s)",
        e.seconds,
        e.threads,
        e.flat_rays + e.curved_rays,
        vdm::SECONDS_PER_RAY,
        e.cells_per_ray,
        e.flat_rays,
        vdm::SECONDS_PER_FLAT_CELL,
        e.curved_rays,
        vdm::SECONDS_PER_CURVED_CELL,
        e.factor_flops,
        vdm::SECONDS_PER_FACTOR_FLOP
    );
}

/// `vdm build --scene`: the table `render` builds for a material of the
/// scene (`render::vdm::scene_table`, then `render::vdm::table_for`, as
/// the render's derived map does), so its cache key is the render's.
fn vdm_build_scene(
    scene: &Path,
    material: Option<&str>,
    set: &[String],
    output: &Path,
    no_cache: bool,
) -> anyhow::Result<()> {
    use asperity::surface::vdm::{self, BuildOptions};
    let loaded = load_scene(scene, &None, &None, set)?;
    check_outputs(&[output], &loaded.input_files())?;
    let names = asperity::render::vdm::scene_materials(&loaded);
    let allowed = if names.is_empty() {
        "none (no object draws a material with a height map)".to_string()
    } else {
        names.join(", ")
    };
    let name = match (material, names.as_slice()) {
        (Some(m), _) if names.iter().any(|n| n == m) => m.to_string(),
        (Some(m), _) => {
            return Err(bad(format!(
                "{}: --material {m}: not a material with a height map that an object draws; allowed: {allowed}",
                scene.display()
            )));
        }
        (None, [one]) => one.clone(),
        (None, []) => {
            return Err(bad(format!(
                "{}: materials: no object draws a material with a height map; a vdm table needs one",
                scene.display()
            )));
        }
        (None, _) => {
            return Err(bad(format!(
                "{}: --material: the scene draws several materials with a height map; choose one of: {allowed}",
                scene.display()
            )));
        }
    };
    let (plan, map) = asperity::render::vdm::scene_table(&loaded, &name).map_err(user)?;
    println!("{}", plan.line(&name));
    let (table_map, _) = vdm::downsample(&map, plan.max_side);
    let cache_dir = (!no_cache).then(vdm::default_cache_dir);
    plan.params
        .validate(table_map.width(), table_map.height())
        .map_err(user)
        .with_context(|| format!("{}: materials.{name}.params.vdm", scene.display()))?;
    print_estimate(
        &table_map,
        &plan.params,
        &BuildOptions {
            cache_dir: cache_dir.clone(),
            progress: None,
        },
    );
    let (table, _) =
        asperity::render::vdm::table_for(&plan, &name, &map, cache_dir, cli_progress())
            .map_err(user)
            .with_context(|| format!("{}: materials.{name}.params.vdm", scene.display()))?;
    table.save(output).map_err(user)?;
    print_table_report(&table, output);
    Ok(())
}

/// The table's grid, time, sizes and errors, and where it was written.
fn print_table_report(table: &asperity::surface::vdm::VdmTable, output: &Path) {
    let params = &table.params;
    let st = &table.stats;
    let mb = |b: u64| b as f64 / (1024.0 * 1024.0);
    println!(
        "table: {}x{} texels x {} theta x {} phi x {} curvatures {:?} (texel units), S = {:.4} texels",
        table.width,
        table.height,
        params.theta_samples,
        params.phi_samples,
        params.curvatures.count,
        params
            .curvatures
            .values()
            .iter()
            .map(|c| (c * 1e4).round() / 1e4)
            .collect::<Vec<_>>(),
        params.scale_texels()
    );
    println!(
        "time: {:.2} s ({} threads){}",
        st.seconds,
        st.threads,
        if table.cache_hit {
            ", loaded from the cache"
        } else {
            ""
        }
    );
    println!(
        "raw: {} entries = {} bytes ({:.2} MB at one byte an entry) + max-view map {} bytes ({:.2} MB); {:.2} MB as f32",
        st.entries,
        st.raw_bytes,
        mb(st.raw_bytes),
        st.raw_mvm_bytes,
        mb(st.raw_mvm_bytes),
        mb(st.raw_f32_bytes)
    );
    println!(
        "compressed: {} bytes ({:.3} MB) in RGBA16F: k = {}, k_mvm = {}; ratio {:.1}:1 against the raw bytes",
        st.compressed_bytes,
        mb(st.compressed_bytes),
        table.compressed.k,
        table.compressed.k_mvm,
        (st.raw_bytes + st.raw_mvm_bytes) as f64 / st.compressed_bytes.max(1) as f64
    );
    println!("misses: {:.2} % of entries", 100.0 * st.miss_fraction);
    for (name, r) in [("f32 factors", &st.f32), ("f16 textures", &st.f16)] {
        // In world units and as a share of the slab too: a texel halves
        // with each doubling of the grid, so texels alone do not compare
        // tables of different sizes (README, "Depth error and table size").
        println!(
            "error ({name}): |dd| RMSE {:.4} texels ({:.3e} world units, {:.1} % of S), p95 {:.4}, max {:.3}; hit/miss disagreement {:.3} %; max-view RMSE {:.3} deg",
            r.depth.rmse,
            r.depth.rmse * params.world_per_texel,
            100.0 * r.depth.rmse / params.scale_texels().max(f64::MIN_POSITIVE),
            r.depth.p95,
            r.depth.max,
            100.0 * r.hit_miss_disagreement,
            r.mvm_rmse_deg
        );
    }
    println!("wrote {} (key {:016x})", output.display(), table.key);
}
