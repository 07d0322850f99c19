//! `asperity view`: a window on a scene ([`asperity::viewer`]), its
//! screenshots and choices on stdout, its notes on stderr, and a summary
//! line when it closes.

use super::args::{Cli, ViewArgs};
use super::common::{cli_overrides, shader_cache_on, user};

/// Runs `asperity view`.
pub fn run(cli: &Cli, args: &ViewArgs) -> anyhow::Result<()> {
    let ViewArgs {
        scene,
        technique,
        size,
        set,
        script,
        out,
    } = args;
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
            cache_dir: Some(asperity::io::default_cache_dir()),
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
