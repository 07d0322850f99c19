//! `asperity reference`: a scene's ground truth to a PNG (and, with
//! `--gbuffer`, its per-pixel buffers).

use super::args::ReferenceArgs;
use super::common::{
    check_budget, check_output_dir, check_outputs, load_scene, truth_options, user,
};

/// Runs `asperity reference`.
pub fn run(args: &ReferenceArgs) -> anyhow::Result<()> {
    let ReferenceArgs {
        scene,
        output,
        gbuffer,
        size,
        set,
        shadows,
        exact_normals,
        no_cache,
    } = args;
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
