//! Arbitrary bytes into the glTF importer (the code path of
//! `MeshBase::import_at`, from memory): the first two bytes (little-endian)
//! are the document's length, the document follows (a `.gltf`'s JSON or a
//! `.glb`), and the rest is the bytes every buffer uri resolves to. Any
//! result is fine, a panic is a bug.
#![no_main]

use asperity::scene::gltf::MeshBase;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some((head, rest)) = data.split_first_chunk::<2>() else {
        return;
    };
    let (doc, bin) = rest.split_at((u16::from_le_bytes(*head) as usize).min(rest.len()));
    let buffer = |_uri: &str| Ok(bin.to_vec());
    for mesh in ["grid", "fan"] {
        if let Ok(b) = MeshBase::import_bytes(Path::new("fuzz.gltf"), doc, mesh, None, &buffer) {
            assert_eq!(b.positions.len(), b.pu.len());
            assert!(b.triangles.iter().flatten().all(|&i| (i as usize) < b.positions.len()));
        }
    }
});
