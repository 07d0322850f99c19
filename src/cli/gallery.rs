//! `asperity gallery`: every technique on every scene, and the contact
//! sheet.

use std::path::{Path, PathBuf};

use super::args::{Cli, GalleryArgs};
use super::common::{
    check_budget, check_output_dir, check_validation, cli_renderer, context, user,
};

/// Runs `asperity gallery`.
pub fn run(cli: &Cli, args: &GalleryArgs) -> anyhow::Result<()> {
    let GalleryArgs {
        output,
        scenes,
        scene_dir,
    } = args;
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
    let report = asperity::gallery::render_gallery(&renderer, &scenes, output).map_err(user)?;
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
