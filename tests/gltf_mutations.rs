//! Seeded mutations of a small glTF (JSON fields, offsets, strides,
//! counts, types, truncated buffers, GLB headers), each imported through
//! the library: none panics, and each refusal is one line naming the file.
//! No GPU.

mod support;

use asperity::scene::gltf::MeshBase;
use serde_json::{Value, json};
use support::{gltf::flat_grid, scratch, split_mix};

/// A pick among `n` choices.
fn pick(state: &mut u64, n: usize) -> usize {
    (split_mix(state) % n as u64) as usize
}

/// One JSON edit: a field of an accessor, a buffer view, a buffer or the
/// primitive set to a value from the edges of what is allowed (and past).
fn mutate_json(doc: &mut Value, state: &mut u64) {
    let numbers = [
        json!(0),
        json!(1),
        json!(2),
        json!(3),
        json!(4),
        json!(7),
        json!(12),
        json!(16),
        json!(252),
        json!(256),
        json!(1 << 20),
        json!(u32::MAX),
        json!(-1),
        json!(1.5),
        json!("4"),
        json!(null),
    ];
    let value = numbers[pick(state, numbers.len())].clone();
    let a = pick(state, 4);
    let v = pick(state, 4);
    match pick(state, 12) {
        0 => doc["accessors"][a]["count"] = value,
        1 => doc["accessors"][a]["byteOffset"] = value,
        2 => doc["accessors"][a]["bufferView"] = value,
        3 => {
            let types = [5120, 5121, 5122, 5123, 5125, 5126, 5124, 0];
            doc["accessors"][a]["componentType"] = json!(types[pick(state, types.len())]);
        }
        4 => {
            let types = [
                "SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4", "vec3",
            ];
            doc["accessors"][a]["type"] = json!(types[pick(state, types.len())]);
        }
        5 => doc["accessors"][a]["normalized"] = json!(pick(state, 2) == 0),
        6 => doc["bufferViews"][v]["byteStride"] = value,
        7 => doc["bufferViews"][v]["byteOffset"] = value,
        8 => doc["bufferViews"][v]["byteLength"] = value,
        9 => doc["buffers"][0]["byteLength"] = value,
        10 => {
            let keys = ["POSITION", "NORMAL", "TEXCOORD_0", "TANGENT", "TEXCOORD_1"];
            doc["meshes"][0]["primitives"][0]["attributes"][keys[pick(state, keys.len())]] = value;
        }
        _ => {
            let p = &mut doc["meshes"][0]["primitives"][0];
            match pick(state, 3) {
                0 => p["indices"] = value,
                1 => p["mode"] = value,
                _ => {
                    p.as_object_mut().unwrap().remove("indices");
                }
            }
        }
    }
}

/// Bytes changed: cut short, grown, one byte set, or a little-endian word
/// within the first 32 bytes (a GLB's header and chunk headers) set.
fn mutate_bytes(bytes: &mut Vec<u8>, state: &mut u64) {
    let n = bytes.len().max(1);
    match pick(state, 4) {
        0 => bytes.truncate(pick(state, n)),
        1 => bytes.extend(std::iter::repeat_n(0, 1 + pick(state, 16))),
        2 => {
            let at = pick(state, n);
            if let Some(b) = bytes.get_mut(at) {
                *b = split_mix(state) as u8;
            }
        }
        _ => {
            let at = 4 * pick(state, 8);
            let words = [0, 1, 8, 12, n as u32 - 4, n as u32, n as u32 + 4, u32::MAX];
            let w = words[pick(state, words.len())].to_le_bytes();
            if at + 4 <= bytes.len() {
                bytes[at..at + 4].copy_from_slice(&w);
            }
        }
    }
}

#[test]
fn no_mutation_of_a_small_gltf_panics_and_every_refusal_is_one_line() {
    let dir = scratch("gltf_mutations");
    let grid = flat_grid(3, 2.0, 1);
    let glb = grid.glb();
    let mut state = 0x5eed_u64;
    let (mut panics, mut refused, mut imported) = (Vec::new(), 0, 0);
    for k in 0..600 {
        let (file, what) = match k % 3 {
            // JSON and its .bin.
            0 | 1 => {
                let mut json = grid.json.clone();
                let mut bin = grid.bin.clone();
                for _ in 0..1 + pick(&mut state, 2) {
                    mutate_json(&mut json, &mut state);
                }
                if k % 3 == 1 {
                    mutate_bytes(&mut bin, &mut state);
                }
                let file = dir.join(format!("m{k}.gltf"));
                std::fs::write(dir.join("grid.bin"), &bin).unwrap();
                std::fs::write(&file, json.to_string()).unwrap();
                (file, json.to_string())
            }
            // A .glb with its bytes changed.
            _ => {
                let mut bytes = glb.clone();
                mutate_bytes(&mut bytes, &mut state);
                let file = dir.join(format!("m{k}.glb"));
                std::fs::write(&file, &bytes).unwrap();
                (file, format!("glb mutation {k}"))
            }
        };
        match std::panic::catch_unwind(|| MeshBase::import(&file, "grid")) {
            Err(_) => panics.push(what),
            Ok(Ok(_)) => imported += 1,
            Ok(Err(e)) => {
                let line = e.to_string();
                assert_eq!(line.lines().count(), 1, "{k}: not one line: {line:?}");
                assert!(line.contains(&format!("m{k}.gl")), "{k}: no file: {line}");
                refused += 1;
            }
        }
        let _ = std::fs::remove_file(&file);
    }
    assert!(
        panics.is_empty(),
        "{} panics, the first: {}",
        panics.len(),
        panics[0]
    );
    // Both kinds occur: the mutations are not all fatal, nor all harmless.
    assert!(
        imported > 20 && refused > 200,
        "{imported} imported, {refused} refused"
    );
}
