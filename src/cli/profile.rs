//! `asperity profile`: the measured profile `technique = "auto"` chooses
//! from, fitted from a sweep's results.

use super::args::ProfileArgs;
use super::common::{bad, check_outputs, user};

/// Runs `asperity profile`.
pub fn run(args: &ProfileArgs) -> anyhow::Result<()> {
    let ProfileArgs {
        sweep,
        results,
        output,
        cost,
    } = args;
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
