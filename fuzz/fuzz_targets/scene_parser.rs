//! Arbitrary bytes into the scene parser: any result is fine, a panic is a bug.
#![no_main]

use asperity::scene::desc::SceneDesc;
use asperity::technique::Catalog;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = SceneDesc::parse_str(text, Path::new("fuzz.toml"), &[], &Catalog);
        // The override path too, with keys every scene can take.
        let overrides = [
            "height_scale=0.5".to_string(),
            "image.size=[8,8]".to_string(),
        ];
        let _ = SceneDesc::parse_str(text, Path::new("fuzz.toml"), &overrides, &Catalog);
    }
});
