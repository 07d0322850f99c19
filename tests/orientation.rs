//! Map orientation: seen from above at azimuth 0, a map (height, albedo,
//! normal) reads as in an image viewer, its top row at the far edge. An
//! asymmetric glyph ("F") as both height and albedo map, on every technique
//! and the ground truth, from the zenith and at 45°.

mod support;

use asperity::reference::truth::{TruthOptions, ground_truth};
use asperity::render::renderer::{RenderOptions, Renderer};
use support::{assert_clean, context, inline, scratch, shaders};

/// An "F" in a 32 x 32 image, image order (row 0 at the top): a bar down
/// the left, an arm along the top, a shorter arm at mid-height.
fn glyph() -> image::GrayImage {
    image::GrayImage::from_fn(32, 32, |x, y| {
        let bar = (6..11).contains(&x) && (4..28).contains(&y);
        let top = (6..26).contains(&x) && (4..9).contains(&y);
        let mid = (6..20).contains(&x) && (14..19).contains(&y);
        image::Luma([if bar || top || mid { 255 } else { 20 }])
    })
}

/// The glyph's ink (pixels brighter than half the frame's brightest: not
/// the dark plane or the background): its x centroid relative to the
/// image centre (pixels, right positive), and its pixels in the upper and
/// lower thirds of its own vertical extent. An upright "F" has its ink left
/// of centre and its wide arm in the upper third.
fn ink(img: &image::RgbaImage) -> (f64, usize, usize) {
    let lum: Vec<f64> = img
        .pixels()
        .map(|p| p.0[..3].iter().map(|c| f64::from(*c)).sum::<f64>())
        .collect();
    let threshold = 0.5 * lum.iter().cloned().fold(0.0, f64::max);
    let w = img.width();
    let dots: Vec<(u32, u32)> = lum
        .iter()
        .enumerate()
        .filter(|(_, l)| **l > threshold)
        .map(|(i, _)| (i as u32 % w, i as u32 / w))
        .collect();
    let cx = dots.iter().map(|d| f64::from(d.0)).sum::<f64>() / dots.len() as f64;
    let (y0, y1) = (
        dots.iter().map(|d| d.1).min().unwrap_or(0),
        dots.iter().map(|d| d.1).max().unwrap_or(0),
    );
    let third = (y1 - y0 + 1) as f64 / 3.0;
    let upper = dots.iter().filter(|d| f64::from(d.1 - y0) < third).count();
    let lower = dots
        .iter()
        .filter(|d| f64::from(d.1 - y0) >= 2.0 * third)
        .count();
    (cx - 0.5 * w as f64 + 0.5, upper, lower)
}

const SCENE: &str = r#"
[image]
size = [64, 64]
background = [0.0, 0.0, 0.0]

[camera]
kind = "orbit"
elevation_deg = ELEVATION
azimuth_deg = 0
distance = 2.7
fov_deg = 45

[[lights]]
kind = "directional"
direction = [0.0, 1.0, 0.2]
intensity = 2.0

[materials.glyph]
technique = "pixel-lit"
albedo_map = "f.png"
height_map = "f.png"
height_scale = 0.02
ambient = 0.3
specular = 0.0

[[objects]]
surface = { kind = "plane", size = [2.0, 2.0] }
material = "glyph"
"#;

#[test]
fn a_glyph_map_reads_as_in_an_image_viewer_on_every_technique_and_the_truth() {
    let dir = scratch("orientation");
    let path = dir.join("f.png");
    glyph().save(&path).unwrap();
    // The glyph itself, as an image viewer shows the file.
    let g = image::DynamicImage::ImageLuma8(glyph()).to_rgba8();
    let (gx, gu, gl) = ink(&g);
    assert!(
        gx < -2.0 && gu > 2 * gl,
        "the file's F: {gx:.1}, {gu} over {gl}"
    );
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let mut seen = Vec::new();
    for elevation in ["89.5", "45"] {
        let text = SCENE.replace("ELEVATION", elevation);
        let truth_scene = inline("glyph", &text, &[], &dir);
        let truth = ground_truth(
            &truth_scene,
            &TruthOptions {
                cache_dir: None,
                ..Default::default()
            },
        )
        .unwrap();
        truth
            .color
            .save(dir.join(format!("truth-{elevation}.png")))
            .unwrap();
        let mut centroids = vec![("truth".to_string(), ink(&truth.color))];
        for technique in asperity::technique::names() {
            let set = format!("technique=\"{technique}\"");
            let scene = inline("glyph", &text, &[&set], &dir);
            let out = renderer
                .render(&scene, &RenderOptions::default())
                .unwrap_or_else(|e| panic!("{technique}: {e}"));
            out.color
                .save(dir.join(format!("{technique}-{elevation}.png")))
                .unwrap();
            centroids.push((technique.to_string(), ink(&out.color)));
        }
        for (name, (x, upper, lower)) in &centroids {
            seen.push(format!(
                "{elevation}° {name}: ink x {x:+.1} px, upper third {upper}, lower third {lower}"
            ));
            // Unmirrored (the bar on the left) and upright (the wide arm at
            // the top): a map flipped top to bottom puts the arm below.
            assert!(
                *x < -1.0 && *upper > 3 * *lower / 2,
                "{elevation}° {name}: ink x {x:.1}, upper {upper}, lower {lower}"
            );
        }
    }
    println!("{}", seen.join("\n"));
    assert_clean(&ctx);
}
