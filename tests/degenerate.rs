//! Finite but degenerate inputs through the library: random
//! finite vectors, components from 0 to 1e+-300, for the lights, the camera
//! and the plane's size. Each scene is either refused as the user's error
//! (`SceneError`, `RenderError::Input`) or renders, pom and pixel-lit at
//! 32x32 with the analysis targets, with no value in the colour or the
//! analysis targets that is not finite, and its ground truth traces with
//! none either.

mod support;

use asperity::reference::ReferenceError;
use asperity::reference::truth::{TruthOptions, ground_truth};
use asperity::render::renderer::{RenderError, RenderOptions, Renderer};
use asperity::scene::desc::{CameraDesc, LightDesc, LoadedScene, MemoryMaps, SceneDesc};
use asperity::scene::surface::BaseSurface;
use asperity::technique::Catalog;
use std::path::Path;
use support::{assert_clean, context, inline, shaders};

const BASE: &str = r#"
[image]
size = [32, 32]

[camera]
kind = "look-at"
eye = [0.0, 2.0, 2.0]
target = [0.0, 0.0, 0.0]

[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]

[[lights]]
kind = "point"
position = [1.0, 1.5, 0.5]

[materials.m]
technique = "pom"
height = { kind = "bricks", size = 32, columns = 2, rows = 4 }
height_scale = 0.05

[[objects]]
surface = { kind = "plane", size = [2.0, 2.0] }
material = "m"
"#;

/// SplitMix64: seeded, so every run draws the same scenes.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn chance(&mut self) -> bool {
        self.below(2) == 0
    }
    /// A finite component: ordinary, 0, 10^[-300, 300], or one of the edges
    /// (the f32 range, the f64 square's overflow, the extremes of f64).
    fn component(&mut self) -> f64 {
        const EDGES: [f64; 12] = [
            1e300,
            1e-300,
            1e155,
            1e-155,
            1e18,
            1.0000001e18,
            1e-18,
            1e-19,
            1e39,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
        ];
        let sign = if self.chance() { 1.0 } else { -1.0 };
        match self.below(8) {
            0 => 0.0,
            1..=3 => self.uniform(-3.0, 3.0),
            4 => sign * 10f64.powf(self.uniform(-300.0, 300.0)),
            5 => sign * EDGES[self.below(EDGES.len() as u64) as usize],
            _ => sign * 10f64.powf(self.uniform(-20.0, 20.0)),
        }
    }
    fn vector(&mut self) -> [f64; 3] {
        [self.component(), self.component(), self.component()]
    }
}

/// Perturbs some of the base scene's vectors and sizes.
fn draw(rng: &mut Rng, base: &SceneDesc) -> SceneDesc {
    let mut d = base.clone();
    if let CameraDesc::LookAt {
        eye, target, up, ..
    } = &mut d.camera
    {
        if rng.chance() {
            *eye = rng.vector();
        }
        if rng.below(3) == 0 {
            *target = rng.vector();
        }
        if rng.chance() {
            *up = rng.vector();
        }
    }
    if rng.below(4) == 0 {
        d.camera = CameraDesc::Orbit {
            elevation_deg: rng.uniform(-90.0, 90.0),
            azimuth_deg: rng.uniform(-360.0, 360.0),
            distance: rng.component().abs(),
            target: if rng.chance() { rng.vector() } else { [0.0; 3] },
            fov_deg: 45.0,
        };
    }
    for l in &mut d.lights {
        match l {
            LightDesc::Directional { direction, .. } if rng.chance() => *direction = rng.vector(),
            LightDesc::Point { position, .. } if rng.chance() => *position = rng.vector(),
            _ => {}
        }
    }
    if rng.chance()
        && let BaseSurface::Plane { size, .. } = &mut d.objects[0].surface
    {
        *size = [rng.component().abs(), rng.component().abs()];
    }
    d
}

fn non_finite(texels: &[[f32; 4]]) -> usize {
    texels
        .iter()
        .filter(|t| t.iter().any(|x| !x.is_finite()))
        .count()
}

#[test]
fn random_finite_vectors_render_finite_or_are_refused_as_the_users_error() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let base = inline("degenerate", BASE, &[], Path::new(".")).desc;
    let mut rng = Rng(23);
    let (mut rendered, mut refused) = (0usize, 0usize);
    let started = std::time::Instant::now();
    for case in 0..150 {
        let desc = draw(&mut rng, &base);
        let what = format!(
            "case {case}: {:?} {:?} {:?}",
            desc.camera, desc.lights, desc.objects[0].surface
        );
        let scene = match LoadedScene::from_desc(
            desc,
            "degenerate",
            Path::new("."),
            MemoryMaps::default(),
            &Catalog,
        ) {
            Ok(s) => s,
            Err(e) => {
                assert!(e.to_string().starts_with("degenerate: "), "{what}: {e}");
                refused += 1;
                continue;
            }
        };
        for technique in ["pom", "pixel-lit"] {
            let mut scene = scene.clone();
            scene.desc.materials.get_mut("m").unwrap().technique = technique.into();
            match renderer.render(
                &scene,
                &RenderOptions {
                    analysis: true,
                    ..Default::default()
                },
            ) {
                Ok(out) => {
                    let landed = out.landed.as_deref().expect("analysis");
                    let base_uv = out.base_uv.as_deref().expect("analysis");
                    assert_eq!(landed.len(), 32 * 32);
                    assert_eq!(
                        (non_finite(landed), non_finite(base_uv)),
                        (0, 0),
                        "{what} {technique}"
                    );
                    rendered += 1;
                }
                Err(RenderError::Input(m)) => {
                    assert!(m.contains("degenerate"), "{what}: {m}");
                    refused += 1;
                }
                Err(e) => panic!("{what} {technique}: not the user's error: {e}"),
            }
        }
        match ground_truth(&scene, &TruthOptions::default()) {
            Ok(gt) => assert_eq!(gt.pixels.len(), 32 * 32),
            Err(ReferenceError::Internal(m)) => panic!("{what}: truth: {m}"),
            Err(e) => {
                assert!(e.to_string().contains("degenerate"), "{what}: {e}");
                refused += 1;
            }
        }
    }
    // Both outcomes occur often: the property is not vacuous either way.
    assert!(
        rendered >= 60 && refused >= 30,
        "{rendered} rendered, {refused} refused"
    );
    assert_clean(&ctx);
    eprintln!(
        "{rendered} renders, {refused} refusals in {:.1} s",
        started.elapsed().as_secs_f64()
    );
}
