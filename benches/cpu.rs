//! Criterion benches of the CPU side: a ground-truth frame, the height
//! pyramid (max-mip) build the exact tracer prepares per map, and normal-map
//! derivation. `cargo bench --bench cpu`.

use asperity::reference::truth::{TruthOptions, ground_truth, truth_objects};
use asperity::reference::{RefObject, RefScene};
use asperity::scene::desc::{LoadedScene, SceneDesc};
use asperity::scene::maps::{material_height, reference_jacobian};
use asperity::surface::{NormalMap, NormalParams};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::sync::Arc;

fn scene(size: u32) -> LoadedScene {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/bricks-plane.toml");
    SceneDesc::load(
        &path,
        &[format!("image.size=[{size},{size}]")],
        &asperity::technique::Catalog,
    )
    .expect("the shipped scene loads")
}

fn truth_frame(c: &mut Criterion) {
    let s = scene(64);
    let options = TruthOptions {
        cache_dir: None,
        ..Default::default()
    };
    c.bench_function("ground truth frame, bricks-plane 64x64", |b| {
        b.iter(|| black_box(ground_truth(&s, &options).expect("traces")))
    });
}

fn pyramid(c: &mut Criterion) {
    let s = scene(8);
    let (objects, _) = truth_objects(&s).expect("resolves");
    let object: RefObject = objects[0].reference.clone();
    let map = object.height.clone().expect("bricks have a height map");
    let camera = asperity::scene::camera(&s.desc);
    c.bench_function(
        &format!("height pyramid build, {}x{} map", map.width(), map.height()),
        |b| {
            b.iter(|| {
                // A fresh map each time: the tracer caches pyramids per map.
                let fresh = RefObject {
                    height: Some(Arc::new((*map).clone())),
                    ..object.clone()
                };
                let scene = RefScene {
                    camera: camera.clone(),
                    objects: vec![fresh],
                };
                black_box(scene.prepare());
            })
        },
    );
}

fn normal_map(c: &mut Criterion) {
    let s = scene(8);
    let (name, m) = s.desc.materials.iter().next().expect("a material");
    let h = material_height(&s, name, m)
        .expect("generates")
        .expect("has heights");
    let params = NormalParams {
        height_scale: m.height_scale,
        world_per_uv: glam::DVec2::from(reference_jacobian(&s.desc.objects[0])),
        address: m.address,
    };
    c.bench_function(
        &format!("normal map derivation, {}x{}", h.width(), h.height()),
        |b| b.iter(|| black_box(NormalMap::from_height(&h, &params).expect("derives"))),
    );
}

criterion_group!(benches, truth_frame, pyramid, normal_map);
criterion_main!(benches);
