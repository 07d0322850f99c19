//! `asperity info`: the chosen Vulkan device, why, and what it supports.

use super::args::Cli;
use super::common::{check_validation, context};

/// Runs `asperity info`.
pub fn run(cli: &Cli, json: bool) -> anyhow::Result<()> {
    let ctx = context(cli)?;
    let info = ctx.info();
    if json {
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
