//! Arbitrary bytes into the auto profile's parser and checks
//! (`Profile::parse`, the code path of `Profile::load`); a profile that
//! passes then predicts at every view it measured and builds its region.
//! Any result is fine, a panic is a bug.
#![no_main]

use asperity::render::auto::{Profile, Region};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(p) = Profile::parse(text, "fuzz.json") else {
        return;
    };
    for s in &p.settings {
        for point in &s.points {
            let guess = s.predict(&point.features);
            assert!(guess.cost_ms.is_finite(), "{guess:?}");
        }
    }
    let all: Vec<usize> = (0..p.settings.len()).collect();
    let region = Region::of(&p, &all);
    if let Some(point) = p.settings.first().and_then(|s| s.points.first()) {
        let _ = region.outside(&point.features);
    }
});
