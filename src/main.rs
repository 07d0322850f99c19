//! The asperity command line: a thin shell over the library.
//!
//! Exit codes: 0 success, 2 bad input (scene, flag, file), 1 internal failure.

use anyhow::Context as _;
use asperity::gpu::{Context, ContextDesc};
use asperity::reference::truth::TruthOptions;
use asperity::shader::{ShaderCompiler, default_glsl_root};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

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
    /// Render a scene to a PNG.
    Render {
        scene: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// Override every material's technique.
        #[arg(long)]
        technique: Option<String>,
        /// Image size, WxH (overrides image.size).
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Override a scene key: KEY=VALUE (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Print the plan: objects, maps derived, variants compiled, chord errors, costs.
        #[arg(long)]
        explain: bool,
        /// Print the frame's pipeline statistics (patches, TES invocations, primitives, fragments).
        #[arg(long)]
        stats: bool,
        /// Overlay the edges of every drawn (tessellated) triangle.
        #[arg(long)]
        wireframe: bool,
        /// Cull nothing and paint back faces magenta (a hole in a closed surface shows).
        #[arg(long)]
        flag_back_faces: bool,
        /// Timed frames after a warm-up; prints the median timestamp and wall time.
        #[arg(long, default_value_t = 0)]
        timed: u32,
    },
    /// Every registered technique on every scene, plus a labelled contact sheet.
    Gallery {
        /// Output folder: <scene>__<technique>.png and contact-sheet.png.
        #[arg(short, long, default_value = "out/gallery")]
        output: PathBuf,
        /// Scene files (default: every assets/scenes/*.toml).
        scenes: Vec<PathBuf>,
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
        #[arg(long)]
        exact_normals: bool,
        #[arg(long)]
        no_cache: bool,
        /// Write the technique's image, the truth and the FLIP map to this folder.
        #[arg(long)]
        images: Option<PathBuf>,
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

/// A user mistake: printed as one line, exit code 2.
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
    use asperity::scene::desc::MAX_IMAGE_SIDE;
    let mut overrides = Vec::new();
    if let Some(t) = technique {
        if asperity::technique::find(t).is_none() {
            return Err(UserError(format!(
                "{}: --technique {t}: unknown technique; allowed: {}",
                path.display(),
                asperity::technique::names().join(", ")
            ))
            .into());
        }
        overrides.push(format!("technique=\"{t}\""));
    }
    if let Some((w, h)) = size {
        if !(1..=MAX_IMAGE_SIDE).contains(w) || !(1..=MAX_IMAGE_SIDE).contains(h) {
            return Err(UserError(format!(
                "{}: --size {w}x{h}: each side must be in 1..={MAX_IMAGE_SIDE}",
                path.display()
            ))
            .into());
        }
        overrides.push(format!("image.size=[{w},{h}]"));
    }
    overrides.extend(set.iter().cloned());
    asperity::scene::desc::SceneDesc::load(path, &overrides, &asperity::technique::Catalog)
        .map_err(|e| UserError(e.to_string()).into())
}

fn truth_options(shadows: bool, exact_normals: bool, no_cache: bool) -> TruthOptions {
    TruthOptions {
        shadows,
        exact_normals,
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
        cache_dir: (!no_cache).then(asperity::reference::truth::default_cache_dir),
    }
}

fn user(e: asperity::render::renderer::RenderError) -> anyhow::Error {
    if e.is_user_error() {
        UserError(e.to_string()).into()
    } else {
        e.into()
    }
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    match &cli.command {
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
            let gt = asperity::reference::truth::ground_truth(
                &loaded,
                &truth_options(*shadows, *exact_normals, *no_cache),
            )
            .map_err(user)?;
            asperity::io::write_png_atomic(output, &gt.color)?;
            if let Some(dir) = gbuffer {
                asperity::reference::truth::write_gbuffer(&gt, dir)?;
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
        } => {
            let loaded = load_scene(scene, technique, size, set)?;
            let ctx = context(cli)?;
            let renderer = asperity::render::renderer::Renderer::new(
                ctx.clone(),
                ShaderCompiler::new(default_glsl_root())?,
            );
            let acc = asperity::accuracy::measure(
                &renderer,
                &loaded,
                &asperity::accuracy::AccuracyOptions {
                    truth: truth_options(*shadows, *exact_normals, *no_cache),
                    timed_frames: 0,
                },
            )
            .map_err(user)?;
            if let Some(dir) = images {
                asperity::io::write_png_atomic(&dir.join("technique.png"), &acc.render.color)?;
                asperity::io::write_png_atomic(&dir.join("truth.png"), &acc.truth.color)?;
                let flip = asperity::metrics::compare(&acc.truth.color, &acc.render.color, None)?;
                asperity::io::write_png_atomic(&dir.join("flip.png"), &flip.flip_map)?;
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
            stats,
            wireframe,
            flag_back_faces,
            timed,
        } => {
            let loaded = load_scene(scene, technique, size, set)?;
            let ctx = context(cli)?;
            let renderer = asperity::render::renderer::Renderer::new(
                ctx.clone(),
                ShaderCompiler::new(default_glsl_root())?,
            );
            let out = renderer
                .render(
                    &loaded,
                    &asperity::render::renderer::RenderOptions {
                        timed_frames: *timed,
                        wireframe: *wireframe,
                        flag_back_faces: *flag_back_faces,
                        ..Default::default()
                    },
                )
                .map_err(|e| -> anyhow::Error {
                    if e.is_user_error() {
                        UserError(e.to_string()).into()
                    } else {
                        e.into()
                    }
                })?;
            asperity::io::write_png_atomic(output, &out.color)?;
            if *explain {
                print!("{}", out.plan.explain());
            }
            if *stats {
                for (name, value) in &out.statistics {
                    println!("  {name:<44} {value}");
                }
            }
            if let (Some(g), Some(w)) = (out.timing.median_gpu_ms(), out.timing.median_wall_ms()) {
                println!("  median of {timed} frames: timestamps {g:.3} ms, wall {w:.3} ms");
            }
            println!("wrote {}", output.display());
            check_validation(&ctx)
        }
        Command::Gallery { output, scenes } => {
            let scenes = if scenes.is_empty() {
                asperity::gallery::scenes_in(&asperity::gallery::default_scene_dir())?
            } else {
                scenes.clone()
            };
            let ctx = context(cli)?;
            let renderer = asperity::render::renderer::Renderer::new(
                ctx.clone(),
                ShaderCompiler::new(default_glsl_root())?,
            );
            let report = asperity::gallery::render_gallery(&renderer, &scenes, output).map_err(
                |e| -> anyhow::Error {
                    if e.is_user_error() {
                        UserError(e.to_string()).into()
                    } else {
                        e.into()
                    }
                },
            )?;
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
                return Err(UserError(format!(
                    "selftest: --size {}x{}: width and height must be at least 1",
                    size.0, size.1
                ))
                .into());
            }
            let ctx = context(cli)?;
            let shaders = ShaderCompiler::new(default_glsl_root())?;
            let max = ctx.info().max_tessellation_generation_level as f32;
            if !level.is_finite() || *level < 1.0 {
                return Err(UserError(format!("--level {level}: allowed 1..={max}")).into());
            }
            let clamped = level.min(max);
            if clamped < *level {
                eprintln!("--level {level} clamped to the device limit {max}");
            }
            let max_dim = ctx.info().max_image_dimension_2d;
            if size.0 > max_dim || size.1 > max_dim {
                return Err(UserError(format!(
                    "--size {}x{}: the device allows at most {max_dim} on a side",
                    size.0, size.1
                ))
                .into());
            }
            // Warm up once: the first submission pays llvmpipe's JIT.
            asperity::selftest::render_triangle(
                &ctx, &shaders, size.0, size.1, clamped, *wireframe,
            )?;
            let r = asperity::selftest::render_triangle(
                &ctx, &shaders, size.0, size.1, clamped, *wireframe,
            )?;
            asperity::io::write_png_atomic(output, &r.image)?;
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

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if e.downcast_ref::<UserError>().is_some() {
                // One line, whatever a library message holds.
                let text = e.to_string();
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
