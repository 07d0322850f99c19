//! `asperity bench`: a benchmark sweep, or with `--list` its
//! configurations.

use super::args::{BenchArgs, Cli};
use super::common::{check_output_dir, check_validation, cli_renderer, context, user};
use super::progress::cli_progress;

/// Runs `asperity bench`.
pub fn run(cli: &Cli, args: &BenchArgs) -> anyhow::Result<()> {
    let BenchArgs {
        sweep,
        output,
        quick,
        resume,
        limit,
        list,
        no_cache,
        shard,
    } = args;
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
    let mine: Vec<&asperity::bench::config::Config> = match shard {
        Some(s) => s.select(&sweep.configs),
        None => sweep.configs.iter().collect(),
    };
    if *list {
        for c in &mine {
            println!("{}", c.key);
        }
        for n in &sweep.notes {
            println!("note: {n}");
        }
        println!(
            "{} configurations{}",
            mine.len(),
            shard.map_or(String::new(), |s| format!(
                " (shard {s} of the sweep's {})",
                sweep.configs.len()
            ))
        );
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
            // The commit this binary was built from, recorded at build
            // time (`bench::BUILD_COMMIT`): right wherever it runs.
            source_dir: None,
            shard: *shard,
        },
    )
    .map_err(user)?;
    println!(
        "bench: {} configurations, {} measured, {} already present, {} left, {:.1} s; see {}/report.html, frontier.md and claims.md",
        summary.configurations,
        summary.measured,
        summary.skipped_present,
        summary.remaining,
        summary.seconds,
        output.display()
    );
    check_validation(&ctx)
}
