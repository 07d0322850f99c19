//! Arbitrary bytes into the PNG height-map loader (the code path of
//! `HeightMap::load`): any result is fine, a panic is a bug.
#![no_main]

use asperity::surface::HeightMap;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(map) = HeightMap::from_png_bytes(data, "fuzz.png") {
        assert_eq!(
            map.texels().len(),
            map.width() as usize * map.height() as usize
        );
    }
});
