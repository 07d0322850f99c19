//! `asperity render`: a scene to a PNG, or with `--dry-run` its plan
//! only; `--explain` and `--stats` print what the render did.

use super::args::{Cli, RenderArgs};
use super::common::{
    bad, check_budget, check_outputs, check_validation, cli_renderer, context, load_scene, user,
};

/// Runs `asperity render`.
pub fn run(cli: &Cli, args: &RenderArgs) -> anyhow::Result<()> {
    let RenderArgs {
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
    } = args;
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
        let plan = asperity::render::plan::Plan::new(&loaded, &limits, &options).map_err(user)?;
        for w in &plan.warnings {
            eprintln!("warning: {w}");
        }
        print!("{}", plan.explain());
        let budget = asperity::budget::Budget::from_env().map_err(user)?;
        let estimate = asperity::budget::Estimate::for_scene(&loaded, work).map_err(user)?;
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
    // technique = "auto" measures its candidates against the exact truth
    // where its prediction is uncertain (a material's `auto.measure = false`
    // opts out); the dry run plans from the prediction alone.
    let out = if asperity::render::auto::has_auto(&loaded) {
        let truth = super::common::truth_options(false, false, false);
        let mut measure = asperity::accuracy::auto_measurer(&renderer, &truth);
        renderer.render_measured(&loaded, &options, &mut measure)
    } else {
        renderer.render(&loaded, &options)
    }
    .map_err(user)?;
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
        for (c, _) in &out.view_checks {
            println!("  {}", c.line());
        }
        for line in &out.unchecked_views {
            println!("  {line}");
        }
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
