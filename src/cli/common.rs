//! What the commands share: the Vulkan context and renderer they make,
//! a scene loaded with the command line's overrides, the checks before
//! anything is written, and [`UserError`], the one-line mistakes of exit
//! code 2.

use anyhow::Context as _;
use asperity::error::UserFault;
use asperity::gpu::{Context, ContextDesc};
use asperity::reference::truth::TruthOptions;
use asperity::shader::ShaderCompiler;
use std::path::PathBuf;

use super::args::Cli;
use super::progress::cli_progress;

/// A user mistake: printed as one line, exit code 2. Made only by [`user`]
/// (a library error that says it is the user's) and [`bad`] (the CLI's own
/// checks); anything else leaves a command as an internal failure, exit code 1.
#[derive(Debug)]
pub struct UserError(String);

impl std::fmt::Display for UserError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UserError {}

/// The Vulkan context of a command: `--adapter`'s device, the validation
/// layer with `--validation`.
pub fn context(cli: &Cli) -> anyhow::Result<Context> {
    Context::new(&ContextDesc {
        validation: cli.validation,
        adapter: cli.adapter.clone(),
        ..Default::default()
    })
    .context("creating the Vulkan context")
}

/// Fails a command that raised a validation error, with every message.
pub fn check_validation(ctx: &Context) -> anyhow::Result<()> {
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
pub fn load_scene(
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
pub fn cli_overrides(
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

/// The ground truth's options: shadows, exact normals, progress bars, and
/// the disk cache unless `--no-cache`.
pub fn truth_options(shadows: bool, exact_normals: bool, no_cache: bool) -> TruthOptions {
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
pub fn user<E>(e: E) -> anyhow::Error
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
pub fn check_budget(
    loaded: &asperity::scene::desc::LoadedScene,
    work: asperity::budget::Work,
) -> anyhow::Result<asperity::budget::Estimate> {
    let budget = asperity::budget::Budget::from_env().map_err(user)?;
    let estimate = asperity::budget::Estimate::for_scene(loaded, work).map_err(user)?;
    estimate.check(&budget, &loaded.file).map_err(user)?;
    Ok(estimate)
}

/// A mistake the CLI's own checks found (a flag out of range).
pub fn bad(message: impl Into<String>) -> anyhow::Error {
    UserError(message.into()).into()
}

/// Checks every output file of a command against its inputs and the file
/// system before the first is written (see `io::check_output`).
pub fn check_outputs(files: &[&std::path::Path], inputs: &[PathBuf]) -> anyhow::Result<()> {
    for f in files {
        asperity::io::check_output(f, inputs).map_err(user)?;
    }
    Ok(())
}

/// [`check_outputs`] for an output folder and the files a command writes
/// in it.
pub fn check_output_dir(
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
pub const NO_SHADER_CACHE_VAR: &str = "ASPERITY_NO_SHADER_CACHE";

/// Whether the shader cache is on: neither `--no-shader-cache` nor
/// `ASPERITY_NO_SHADER_CACHE` says otherwise.
pub fn shader_cache_on(cli: &Cli) -> bool {
    let env_off = std::env::var_os(NO_SHADER_CACHE_VAR).is_some_and(|v| !v.is_empty() && v != "0");
    !cli.no_shader_cache && !env_off
}

/// The renderer every command uses: the embedded shaders (or
/// `ASPERITY_GLSL_DIR`'s), the precomputed maps cached on disk under the cache root, and
/// compiled shaders and the pipeline cache too unless the shader cache is off.
pub fn cli_renderer(
    cli: &Cli,
    ctx: &Context,
) -> anyhow::Result<asperity::render::renderer::Renderer> {
    Ok(
        asperity::render::renderer::Renderer::new(ctx.clone(), ShaderCompiler::from_env()?)
            .with_cache_dir(Some(asperity::io::default_cache_dir()))
            .with_shader_cache(shader_cache_on(cli).then(asperity::shader::default_cache_dir)),
    )
}
