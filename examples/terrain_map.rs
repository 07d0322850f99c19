//! Writes `assets/maps/terrain-16.png`, the 16-bit height map of
//! `assets/scenes/terrain.toml`, from the fBm generator with
//! [`HeightMap::save`]. `tests/tessellation.rs` checks that the stored file
//! is exactly what [`terrain_generator`] gives, so the map can be rebuilt.
//!
//! Run: `cargo run --release --example terrain_map`

use asperity::surface::GeneratorDesc;

/// The generator behind the stored map (kept in step with the test's copy).
fn terrain_generator() -> GeneratorDesc {
    toml::from_str(TERRAIN).expect("a valid generator")
}

/// fBm, 128x128, 16-bit: small enough to ship, smooth enough that 8 bits
/// would show steps.
pub const TERRAIN: &str = r#"
kind = "fbm"
size = 128
seed = 11
frequency = 3
octaves = 5
gain = 0.45
"#;

fn main() -> anyhow::Result<()> {
    let map = terrain_generator().generate()?;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/maps/terrain-16.png");
    map.save(&path)?;
    println!(
        "wrote {} ({}x{}, {:?})",
        path.display(),
        map.width(),
        map.height(),
        map.bits()
    );
    Ok(())
}
