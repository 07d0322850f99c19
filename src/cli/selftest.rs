//! `asperity selftest`: the engine self-test triangle to a PNG.

use asperity::shader::ShaderCompiler;

use super::args::{Cli, SelftestArgs};
use super::common::{bad, check_outputs, check_validation, context, user};

/// Runs `asperity selftest`.
pub fn run(cli: &Cli, args: &SelftestArgs) -> anyhow::Result<()> {
    let SelftestArgs {
        output,
        size,
        level,
        wireframe,
    } = args;
    if size.0 == 0 || size.1 == 0 {
        return Err(bad(format!(
            "selftest: --size {}x{}: width and height must be at least 1",
            size.0, size.1
        )));
    }
    check_outputs(&[output], &[])?;
    let ctx = context(cli)?;
    let shaders = ShaderCompiler::from_env()?;
    let max = ctx.info().max_tessellation_generation_level as f32;
    if !level.is_finite() || *level < 1.0 {
        return Err(bad(format!("--level {level}: allowed 1..={max}")));
    }
    let clamped = level.min(max);
    if clamped < *level {
        eprintln!("--level {level} clamped to the device limit {max}");
    }
    let max_dim = ctx.info().max_image_dimension_2d;
    if size.0 > max_dim || size.1 > max_dim {
        return Err(bad(format!(
            "--size {}x{}: the device allows at most {max_dim} on a side",
            size.0, size.1
        )));
    }
    // Warm up once: the first submission pays llvmpipe's JIT.
    asperity::selftest::render_triangle(&ctx, &shaders, size.0, size.1, clamped, *wireframe)?;
    let r =
        asperity::selftest::render_triangle(&ctx, &shaders, size.0, size.1, clamped, *wireframe)?;
    asperity::io::write_png_atomic(output, &r.image).map_err(user)?;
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
