//! `asperity vdm build` end to end: the printed report, the table file,
//! the cache flag and one-line errors for bad input.

mod support;

use asperity::surface::generators::Bricks;
use asperity::surface::vdm::VdmTable;
use asperity::surface::{GeneratorDesc, MapSize};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_asperity");

fn run(dir: &std::path::Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(BIN)
        .args(["vdm", "build"])
        .args(args)
        .env("ASPERITY_CACHE_DIR", dir.join("cache"))
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn builds_reports_caches_and_refuses_bad_input() {
    let dir = support::scratch("vdm_cli");
    let png = dir.join("bricks.png");
    GeneratorDesc::Bricks(Bricks {
        size: MapSize::square(64),
        ..Bricks::default()
    })
    .generate()
    .unwrap()
    .save(&png)
    .unwrap();
    let out = dir.join("t.vdm");
    let args = [
        png.to_str().unwrap(),
        "--size",
        "32",
        "--theta",
        "4",
        "--phi",
        "16",
        "--curvatures",
        "4",
        "-o",
        out.to_str().unwrap(),
    ];
    let (code, stdout, stderr) = run(&dir, &args);
    assert_eq!(code, 0, "{stdout}{stderr}");
    for needle in [
        "downsampled 64x64 to 32x32 (box filter, factor 2)",
        "time: ",
        "raw: 262144 entries = 262144 bytes",
        "compressed: ",
        "|dd| RMSE ",
        "hit/miss disagreement ",
    ] {
        assert!(stdout.contains(needle), "missing {needle:?} in\n{stdout}");
    }
    assert!(!stdout.contains("loaded from the cache"), "{stdout}");
    let table = VdmTable::load(&out).unwrap();
    assert_eq!((table.width, table.params.theta_samples), (32, 4));
    // texel size 1/64 doubled by the downsampling: S = 0.04 * 32.
    assert!((table.params.scale_texels() - 1.28).abs() < 1e-12);
    let (code, stdout, _) = run(&dir, &args);
    assert_eq!(code, 0);
    assert!(stdout.contains("loaded from the cache"), "{stdout}");

    let bad: [(&[&str], &str); 5] = [
        (&["--k", "17"], "`k` = 17"),
        // Not silently one layer.
        (&["--curvatures", "0"], "--curvatures 0: allowed 1..=64"),
        (&["--size", "0"], "--size 0"),
        (&["--curvature-range", "1:x"], "--curvature-range 1:x"),
        (&["--address", "wrap"], "--address wrap"),
    ];
    for (extra, message) in bad {
        // Refused before any entry is computed.
        let mut a = vec![png.to_str().unwrap(), "-o", out.to_str().unwrap()];
        a.extend_from_slice(extra);
        let (code, _, stderr) = run(&dir, &a);
        assert_eq!(code, 2, "{extra:?}: {stderr}");
        assert!(stderr.contains(message), "{extra:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    }
    let missing = dir.join("none.png");
    let (code, _, stderr) = run(&dir, &[missing.to_str().unwrap(), "-o", "x.vdm"]);
    assert_eq!(code, 2, "{stderr}");
}

#[test]
fn plain_vdm_build_makes_the_renderers_table() {
    // No sampling flags: the table's grid, angles, curvatures and factors
    // are the `vdm` technique's defaults, as a render would build it.
    let dir = support::scratch("vdm_cli_defaults");
    let png = dir.join("bricks.png");
    GeneratorDesc::Bricks(Bricks {
        size: MapSize::square(16),
        ..Bricks::default()
    })
    .generate()
    .unwrap()
    .save(&png)
    .unwrap();
    let out = dir.join("t.vdm");
    let (code, stdout, stderr) = run(&dir, &[png.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let t = asperity::technique::find("vdm").unwrap();
    let default = |name: &str| t.param(name).unwrap().default as u32;
    let table = VdmTable::load(&out).unwrap();
    let p = &table.params;
    assert_eq!(
        (
            p.theta_samples,
            p.phi_samples,
            p.curvatures.count,
            p.k,
            p.k_mvm
        ),
        (
            default("theta_samples"),
            default("phi_samples"),
            default("curvatures"),
            default("k"),
            default("k_mvm")
        ),
        "{stdout}"
    );
    assert!(table.width <= default("table_size"));
}
