//! Scenes built in code (src/scene/build.rs): the same checks and messages
//! as a scene file, maps handed in as pixels, and the same images.

mod support;

use std::path::Path;

use asperity::render::renderer::{RenderOptions, Renderer};
use asperity::scene::build::{Material, Object, SceneBuilder};
use asperity::surface::generators::{Bricks, GeneratorDesc, MapSize};
use asperity::surface::{BitDepth, HeightMap};
use asperity::technique::Catalog;
use support::{assert_clean, context, inline, shaders};

fn bricks() -> GeneratorDesc {
    GeneratorDesc::Bricks(Bricks {
        size: MapSize::square(64),
        ..Default::default()
    })
}

const TEXT: &str = r#"
[image]
size = [96, 96]

[camera]
kind = "orbit"
elevation_deg = 30
azimuth_deg = 20
distance = 2.6

[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]
intensity = 2.5

[materials.wall]
technique = "pom"
height = { kind = "bricks", size = 64 }
height_scale = 0.05

[[objects]]
surface = { kind = "plane", size = [2.0, 2.0] }
material = "wall"
"#;

fn built(material: Material) -> SceneBuilder {
    SceneBuilder::new()
        .image_size(96, 96)
        .orbit(30.0, 20.0, 2.6)
        .light(asperity::scene::desc::LightDesc::Directional {
            direction: [0.5, 0.8, 0.3],
            color: [1.0; 3],
            intensity: 2.5,
        })
        .material("wall", material)
        .object(Object::plane(2.0, 2.0).material("wall"))
}

#[test]
fn a_scene_built_in_code_equals_its_file_and_its_maps_may_be_pixels() {
    let file = inline("wall", TEXT, &[], Path::new("."));
    let code = built(Material::new("pom").generated(bricks()).height_scale(0.05))
        .build(&Catalog)
        .unwrap();
    assert_eq!(
        code.desc, file.desc,
        "the builder's defaults are the file's"
    );

    // The generator's texels handed in as pixels.
    let map = bricks().generate().unwrap();
    // from_texels takes image order (the top row first, as a PNG stores
    // it); a map's texels are in v order (row j at v = (j + 0.5) / 64).
    let image_order: Vec<u16> = map.texels().chunks(64).rev().flatten().copied().collect();
    let pixels = HeightMap::from_texels(64, 64, BitDepth::Sixteen, image_order).unwrap();
    assert_eq!(pixels.texels(), map.texels());
    let in_memory = built(
        Material::new("pom")
            .height_pixels(pixels)
            .height_scale(0.05),
    )
    .build(&Catalog)
    .unwrap();
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let a = renderer.render(&file, &RenderOptions::default()).unwrap();
    let b = renderer
        .render(&in_memory, &RenderOptions::default())
        .unwrap();
    let differing = a
        .color
        .pixels()
        .zip(b.color.pixels())
        .filter(|(x, y)| x != y)
        .count();
    assert_eq!(
        differing, 0,
        "pixels differing between the file's map and the same pixels"
    );
    // An albedo map in memory is uploaded as a file's is.
    let albedo = image::RgbaImage::from_pixel(8, 8, image::Rgba([200, 100, 50, 255]));
    let tinted = built(
        Material::new("pom")
            .generated(bricks())
            .height_scale(0.05)
            .albedo_pixels(albedo),
    )
    .build(&Catalog)
    .unwrap();
    // A normal map as a file and as the same pixels: the same image.
    let normals = image::RgbaImage::from_fn(16, 16, |x, y| {
        image::Rgba([(128 + 6 * x) as u8, (200 - 5 * y) as u8, 230, 255])
    });
    let dir = support::scratch("code-scene-normals");
    let png = dir.join("n.png");
    normals.save(&png).unwrap();
    let as_file = built(Material::new("normal").normal_file(&png))
        .build(&Catalog)
        .unwrap();
    let as_pixels = built(Material::new("normal").normal_pixels(normals))
        .build(&Catalog)
        .unwrap();
    let nf = renderer
        .render(&as_file, &RenderOptions::default())
        .unwrap();
    let np = renderer
        .render(&as_pixels, &RenderOptions::default())
        .unwrap();
    let flat = renderer
        .render(
            &built(Material::new("normal")).build(&Catalog).unwrap(),
            &RenderOptions::default(),
        )
        .unwrap();
    let same = nf
        .color
        .pixels()
        .zip(np.color.pixels())
        .filter(|(x, y)| x != y)
        .count();
    let bent = nf
        .color
        .pixels()
        .zip(flat.color.pixels())
        .filter(|(x, y)| x != y)
        .count();
    assert_eq!(
        same, 0,
        "pixels differing between the normal map file and its pixels"
    );
    assert!(
        bent > 1000,
        "the normal map bends the shading: {bent} pixels differ from flat"
    );
    let plan = renderer.plan(&tinted, &RenderOptions::default()).unwrap();
    assert_eq!(plan.materials[0].albedo_size, Some([8, 8]));
    let c = renderer.render(&tinted, &RenderOptions::default()).unwrap();
    let centre = c.color.get_pixel(48, 60).0;
    assert!(
        centre[0] > centre[1] && centre[1] > centre[2],
        "tinted by the albedo map: {centre:?}"
    );
    assert_clean(&ctx);
}

#[test]
fn a_bad_value_in_code_gets_the_scene_files_message() {
    let cases: [(Material, &str, &str); 3] = [
        (
            Material::new("pom")
                .generated(bricks())
                .param("pom", "max_layers", -3),
            "[materials.wall.params.pom]\nmax_layers = -3\n",
            "materials.wall.params.pom.max_layers",
        ),
        (
            Material::new("no-such-technique"),
            "",
            "materials.wall.technique",
        ),
        (
            Material::new("pom").generated(bricks()).z0(1.5),
            "",
            "materials.wall.z0",
        ),
    ];
    for (material, extra, key) in cases {
        let code = built(material.clone())
            .build(&Catalog)
            .expect_err("refused");
        let mut text = TEXT.to_string();
        if key.ends_with("technique") {
            text = text.replace("technique = \"pom\"", "technique = \"no-such-technique\"");
        } else if key.ends_with("z0") {
            text = text.replace("height_scale = 0.05", "height_scale = 0.05\nz0 = 1.5");
        }
        text = text.replace("\n[[objects]]", &format!("{extra}\n[[objects]]"));
        let file = asperity::scene::desc::SceneDesc::load_str(
            text,
            Path::new("wall.toml"),
            Path::new("."),
            &[],
            &Catalog,
        )
        .expect_err("refused");
        println!("code: {code}\nfile: {file}");
        assert_eq!(code.key, key);
        assert_eq!(file.key, key);
        assert_eq!(code.message, file.message);
    }
    // Pixels and a file for the same map are refused, naming the key.
    let both = SceneBuilder::new()
        .material("wall", {
            let mut m = Material::new("pom")
                .height_pixels(HeightMap::from_fn(4, 4, BitDepth::Eight, |_, _| 0.5).unwrap());
            m.desc_mut().height_map = Some("x.png".into());
            m
        })
        .object(Object::plane(1.0, 1.0).material("wall"))
        .build(&Catalog)
        .expect_err("refused");
    assert_eq!(both.key, "materials.wall.height", "{both}");
    let bad =
        HeightMap::from_texels(2, 2, BitDepth::Eight, vec![0, 1, 300, 3]).expect_err("300 > 255");
    assert!(bad.to_string().contains("0..=255"), "{bad}");
}
