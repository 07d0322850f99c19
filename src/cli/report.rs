//! `asperity report`: a sweep's reports rebuilt from its results, or
//! several results folders (shards, devices) merged into one report.

use super::args::ReportArgs;
use super::common::user;

/// Runs `asperity report`.
pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    let summary = asperity::bench::merge::merge(&asperity::bench::merge::MergeOptions {
        dirs: args.dirs.clone(),
        out: args.output.clone(),
        sweep: args.sweep.clone(),
        allow_mixed: args.allow_mixed,
        images: args.keep_images,
        image_size: args.image_size,
    })
    .map_err(user)?;
    for n in &summary.notes {
        eprintln!("report: note: {n}");
    }
    println!(
        "report: {} rows from {} folder{} ({}); see {}/report.html, frontier.md and claims.md",
        summary.rows,
        args.dirs.len(),
        if args.dirs.len() == 1 { "" } else { "s" },
        summary.devices.join(", "),
        args.output.display()
    );
    Ok(())
}
