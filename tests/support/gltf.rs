//! Small glTF files written by the tests: a flat grid in memory, as a
//! `.gltf` with its `.bin` or as a `.glb`.

use serde_json::json;
use std::path::{Path, PathBuf};

/// A glTF document and its one buffer.
pub struct MeshFile {
    pub json: serde_json::Value,
    pub bin: Vec<u8>,
}

/// Mesh `grid`: an `n x n` quad grid `size` wide in the `y = 0` plane,
/// normals `+y`, laid out as the analytic plane of that size (`u` along
/// `+x`, asperity's `v` along `-z`), counter-clockwise from above, with
/// `primitives` primitives all reusing the one set of accessors (one node,
/// no transform).
pub fn flat_grid(n: usize, size: f64, primitives: usize) -> MeshFile {
    let mut bin = Vec::new();
    let side = n + 1;
    for j in 0..side {
        for i in 0..side {
            let (s, t) = (i as f64 / n as f64, j as f64 / n as f64);
            // uv = (s, 1 - t) = (x / size + 0.5, -z / size + 0.5).
            for c in [(s - 0.5) * size, 0.0, (t - 0.5) * size] {
                bin.extend((c as f32).to_le_bytes());
            }
        }
    }
    for _ in 0..side * side {
        for c in [0.0_f32, 1.0, 0.0] {
            bin.extend(c.to_le_bytes());
        }
    }
    for j in 0..side {
        for i in 0..side {
            for c in [i as f32 / n as f32, j as f32 / n as f32] {
                bin.extend(c.to_le_bytes());
            }
        }
    }
    let mut indices = 0;
    for j in 0..n {
        for i in 0..n {
            let at = |i: usize, j: usize| (j * side + i) as u32;
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            // (d - a) x (c - a) is +y: counter-clockwise from above.
            for k in [a, d, c, a, c, b] {
                bin.extend(k.to_le_bytes());
                indices += 1;
            }
        }
    }
    let vertices = side * side;
    let (p, nn, uv) = (12 * vertices, 12 * vertices, 8 * vertices);
    let half = (size / 2.0) as f32;
    let primitive = json!({
        "attributes": { "POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2 },
        "indices": 3, "mode": 4
    });
    let json = json!({
        "asset": { "version": "2.0" },
        "scene": 0, "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "grid" }],
        "meshes": [{ "name": "grid", "primitives": vec![primitive; primitives] }],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": vertices, "type": "VEC3",
              "min": [-half, 0.0, -half], "max": [half, 0.0, half] },
            { "bufferView": 1, "componentType": 5126, "count": vertices, "type": "VEC3" },
            { "bufferView": 2, "componentType": 5126, "count": vertices, "type": "VEC2" },
            { "bufferView": 3, "componentType": 5125, "count": indices, "type": "SCALAR" }
        ],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": p },
            { "buffer": 0, "byteOffset": p, "byteLength": nn },
            { "buffer": 0, "byteOffset": p + nn, "byteLength": uv },
            { "buffer": 0, "byteOffset": p + nn + uv, "byteLength": 4 * indices }
        ],
        "buffers": [{ "uri": "grid.bin", "byteLength": bin.len() }]
    });
    MeshFile { json, bin }
}

/// Mesh `fan`: a unit disc in the `y = 0` plane as a non-indexed triangle
/// fan of `segments` triangles, as exporters write one: every triangle has
/// its own three vertices, so the apex (uv `(0.5, 0.5)`, normal `+y`)
/// repeats once a triangle and each rim vertex twice. Counter-clockwise
/// from above; uv `(0.5 + x / 2, 0.5 - z / 2)` (glTF's `t` down).
pub fn fan(segments: usize) -> MeshFile {
    let rim = |k: usize| {
        let a = std::f64::consts::TAU * (k % segments) as f64 / segments as f64;
        [a.cos(), 0.0, a.sin()]
    };
    let mut corners = Vec::with_capacity(3 * segments);
    for k in 0..segments {
        // (r_{k+1} - 0) x (r_k - 0) points up.
        corners.extend([[0.0, 0.0, 0.0], rim(k + 1), rim(k)]);
    }
    let mut bin = Vec::new();
    for p in &corners {
        for c in p {
            bin.extend((*c as f32).to_le_bytes());
        }
    }
    for _ in &corners {
        for c in [0.0_f32, 1.0, 0.0] {
            bin.extend(c.to_le_bytes());
        }
    }
    for p in &corners {
        for c in [0.5 + p[0] / 2.0, 0.5 + p[2] / 2.0] {
            bin.extend((c as f32).to_le_bytes());
        }
    }
    let n = corners.len();
    let (p, nn, uv) = (12 * n, 12 * n, 8 * n);
    let json = json!({
        "asset": { "version": "2.0" },
        "scene": 0, "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "fan" }],
        "meshes": [{ "name": "fan", "primitives": [{
            "attributes": { "POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2 }, "mode": 4
        }] }],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3",
              "min": [-1.0, 0.0, -1.0], "max": [1.0, 0.0, 1.0] },
            { "bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3" },
            { "bufferView": 2, "componentType": 5126, "count": n, "type": "VEC2" }
        ],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": p },
            { "buffer": 0, "byteOffset": p, "byteLength": nn },
            { "buffer": 0, "byteOffset": p + nn, "byteLength": uv }
        ],
        "buffers": [{ "uri": "fan.bin", "byteLength": bin.len() }]
    });
    MeshFile { json, bin }
}

impl MeshFile {
    /// Writes `dir/NAME.gltf` and its buffer (`dir/` + the buffer's uri);
    /// returns the `.gltf`'s path.
    pub fn write_gltf(&self, dir: &Path, name: &str) -> PathBuf {
        let uri = self.json["buffers"][0]["uri"].as_str().unwrap();
        std::fs::write(dir.join(uri), &self.bin).unwrap();
        let path = dir.join(format!("{name}.gltf"));
        std::fs::write(&path, self.json.to_string()).unwrap();
        path
    }

    /// The same document as a `.glb`: the buffer in its BIN chunk.
    pub fn glb(&self) -> Vec<u8> {
        let mut json = self.json.clone();
        json["buffers"][0].as_object_mut().unwrap().remove("uri");
        let mut text = json.to_string().into_bytes();
        while text.len() % 4 != 0 {
            text.push(b' ');
        }
        let mut bin = self.bin.clone();
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        let total = 12 + 8 + text.len() + 8 + bin.len();
        let mut out = Vec::with_capacity(total);
        out.extend(b"glTF");
        out.extend(2_u32.to_le_bytes());
        out.extend((total as u32).to_le_bytes());
        for (kind, data) in [(b"JSON", &text), (b"BIN\0", &bin)] {
            out.extend((data.len() as u32).to_le_bytes());
            out.extend(kind);
            out.extend(data);
        }
        out
    }
}

/// A 64x64 scene of one object, mesh `mesh` of `gltf` (a path relative
/// to the scene), seen from above at 40 degrees, drawn with `technique` on
/// a small cobblestone relief.
pub fn mesh_scene(gltf: &str, mesh: &str, technique: &str) -> String {
    format!(
        r#"[image]
size = [64, 64]

[camera]
kind = "orbit"
elevation_deg = 40
azimuth_deg = 30
distance = 3.0
fov_deg = 45

[[lights]]
kind = "directional"
direction = [-0.4, 0.8, 0.4]

[materials.m]
technique = "{technique}"
albedo = [0.55, 0.52, 0.48]
height = {{ kind = "cobblestones", size = 128, seed = 7, cells = 8 }}
height_scale = 0.05
z0 = 1.0

[[objects]]
name = "mesh"
surface = {{ kind = "gltf", path = "{gltf}", mesh = "{mesh}" }}
material = "m"
"#
    )
}

impl MeshFile {
    /// The same mesh with one material on every primitive: base colour
    /// `base_color` and normal texture `normal` (file names beside the
    /// glTF), each its own texture and image, and `double_sided` as given.
    pub fn textured(mut self, base_color: &str, normal: &str, double_sided: bool) -> MeshFile {
        self.json["images"] = json!([{ "uri": base_color }, { "uri": normal }]);
        self.json["textures"] = json!([{ "source": 0 }, { "source": 1 }]);
        self.json["materials"] = json!([{
            "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 } },
            "normalTexture": { "index": 1 },
            "doubleSided": double_sided
        }]);
        for p in self.json["meshes"][0]["primitives"].as_array_mut().unwrap() {
            p["material"] = json!(0);
        }
        self
    }
}

/// A `size x size` RGB base colour: a four-colour checker of 8 texels a
/// square under a diagonal ramp, asymmetric so a mirror shows.
pub fn base_color_texture(size: u32) -> image::RgbImage {
    image::RgbImage::from_fn(size, size, |x, y| {
        let check = ((x / 8) + 2 * (y / 8)) % 4;
        let ramp = (x + 2 * y) as f64 / (3 * size) as f64;
        let [r, g, b] = [[200, 60, 40], [40, 160, 60], [50, 70, 200], [220, 200, 60]]
            [check as usize]
            .map(|c: u8| (f64::from(c) * (0.5 + 0.5 * ramp)) as u8);
        image::Rgb([r, g, b])
    })
}

/// A `size x size` tangent-space normal map (OpenGL convention): round
/// bumps, 4 a side, encoded `(n + 1) / 2`.
pub fn normal_texture(size: u32) -> image::RgbImage {
    image::RgbImage::from_fn(size, size, |x, y| {
        let f = std::f64::consts::TAU * 4.0 / f64::from(size);
        let (dx, dy) = (
            0.6 * (f * f64::from(x)).cos(),
            0.6 * (f * f64::from(y)).cos(),
        );
        let len = (dx * dx + dy * dy + 1.0).sqrt();
        let enc = |c: f64| ((c / len + 1.0) * 0.5 * 255.0).round() as u8;
        image::Rgb([enc(-dx), enc(dy), enc(1.0)])
    })
}
