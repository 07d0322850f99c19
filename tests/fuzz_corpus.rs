//! The fuzz seed corpus, replayed, then mutated with a fixed-seed PRNG (bit
//! flips, truncations, insertions, splices) through every fuzz entry point,
//! as its target in fuzz/fuzz_targets calls it: `SceneDesc::parse_str`,
//! `HeightMap::from_png_bytes`, `MeshBase::import_bytes` (a glTF document
//! and its buffer), `Profile::parse` (then its predictions and region) and
//! `bench::record::parse_results` (then the rows' report consumers). Every
//! input must give `Ok` or `Err`, never a panic.
//!
//! `ASPERITY_FUZZ_ITERS` sets the mutations per corpus file (default 4000,
//! about a second in release); `scripts/fuzz.sh` raises it when cargo-fuzz
//! cannot run.

use asperity::bench::groups::{frontier_rows, groups};
use asperity::bench::record::{csv_line, label, parse_results};
use asperity::render::auto::{Profile, Region};
use asperity::scene::desc::SceneDesc;
use asperity::scene::gltf::MeshBase;
use asperity::surface::HeightMap;
use asperity::technique::Catalog;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

fn corpus(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    assert!(files.len() >= 5, "{}: too few seeds", dir.display());
    files
        .into_iter()
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect()
}

/// Overrides tried on the scene parser besides none.
fn overrides() -> Vec<String> {
    [
        "height_scale=0.5",
        "image.size=[8,8]",
        "objects.0.density=[2,2]",
    ]
    .map(String::from)
    .to_vec()
}

/// Runs the scene parser on `bytes`; `Some(ok)` unless it panicked.
fn parse_scene(bytes: &[u8], with_overrides: bool) -> Option<bool> {
    let text = String::from_utf8_lossy(bytes);
    let o = if with_overrides { overrides() } else { vec![] };
    catch_unwind(AssertUnwindSafe(|| {
        SceneDesc::parse_str(&text, Path::new("fuzz.toml"), &o, &Catalog).is_ok()
    }))
    .ok()
}

/// Runs the height-map decoder on `bytes`; `Some(ok)` unless it panicked.
fn decode_map(bytes: &[u8]) -> Option<bool> {
    catch_unwind(AssertUnwindSafe(|| {
        match HeightMap::from_png_bytes(bytes, "fuzz.png") {
            Ok(m) => {
                assert_eq!(m.texels().len(), m.width() as usize * m.height() as usize);
                true
            }
            Err(_) => false,
        }
    }))
    .ok()
}

/// Runs the glTF importer on `bytes` as the `gltf_import` target splits
/// them (two bytes of document length, the document, the buffer every uri
/// resolves to), for mesh `grid` and mesh `fan`; `Some(any imported)`
/// unless it panicked.
fn import_gltf(bytes: &[u8]) -> Option<bool> {
    catch_unwind(AssertUnwindSafe(|| {
        let Some((head, rest)) = bytes.split_first_chunk::<2>() else {
            return false;
        };
        let (doc, bin) = rest.split_at((u16::from_le_bytes(*head) as usize).min(rest.len()));
        let buffer = |_uri: &str| Ok(bin.to_vec());
        let mut any = false;
        for mesh in ["grid", "fan"] {
            if let Ok(b) = MeshBase::import_bytes(Path::new("fuzz.gltf"), doc, mesh, None, &buffer)
            {
                assert_eq!(b.positions.len(), b.pu.len());
                let n = b.positions.len();
                assert!(b.triangles.iter().flatten().all(|&i| (i as usize) < n));
                any = true;
            }
        }
        any
    }))
    .ok()
}

/// Runs the auto profile's parser on `bytes`, then, for a profile it
/// takes, every setting's prediction at each of its views and the region;
/// `Some(ok)` unless it panicked.
fn parse_profile(bytes: &[u8]) -> Option<bool> {
    catch_unwind(AssertUnwindSafe(|| {
        let Ok(p) = Profile::parse(&String::from_utf8_lossy(bytes), "fuzz.json") else {
            return false;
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
        true
    }))
    .ok()
}

/// Parses `bytes` as `results.jsonl` text, then feeds the rows kept to the
/// report's consumers; `Some(rows kept)` unless it panicked. Every
/// non-blank line is a row kept or a line dropped.
fn parse_results_lines(bytes: &[u8]) -> Option<usize> {
    catch_unwind(AssertUnwindSafe(|| {
        let text = String::from_utf8_lossy(bytes);
        let (rows, dropped) = parse_results(&text);
        let lines = text.lines().filter(|l| !l.trim().is_empty()).count();
        assert_eq!(rows.len() + dropped.counts.values().sum::<usize>(), lines);
        for r in &rows {
            let _ = (csv_line(r), label(r));
        }
        for members in groups(&rows).values() {
            let _ = frontier_rows(members);
        }
        rows.len()
    }))
    .ok()
}

/// xorshift64*: small, fixed, the same sequence on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One to four mutations of `seed`, some of them from `other`.
fn mutate(rng: &mut Rng, seed: &[u8], other: &[u8]) -> Vec<u8> {
    const TOKENS: &[&[u8]] = &[
        b"nan",
        b"inf",
        b"-1",
        b"1e309",
        b"[[objects]]\n",
        b"=",
        b"\"",
        b"{",
        b"]",
        b"\n",
        b"kind = \"sphere\"",
        b"0",
        b"4294967296",
        b"\xff\xff\xff\xff",
        b"\0",
        b"null",
        b"-0",
        b"1e400",
        b"[]",
        b"{}",
        b",",
        b":4294967295",
    ];
    let mut v = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        match rng.below(6) {
            0 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] ^= 1 << rng.below(8);
            }
            1 if !v.is_empty() => {
                v.truncate(rng.below(v.len()));
            }
            2 => {
                let i = rng.below(v.len() + 1);
                let t = TOKENS[rng.below(TOKENS.len())];
                v.splice(i..i, t.iter().copied());
            }
            3 if !v.is_empty() => {
                let i = rng.below(v.len());
                let n = rng.below(16).min(v.len() - i);
                v.drain(i..i + n);
            }
            4 if !other.is_empty() => {
                let a = rng.below(other.len());
                let b = a + rng.below(64).min(other.len() - a);
                let i = rng.below(v.len() + 1);
                v.splice(i..i, other[a..b].iter().copied());
            }
            _ if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] = rng.next() as u8;
            }
            _ => v.push(rng.next() as u8),
        }
    }
    v
}

fn iterations() -> usize {
    std::env::var("ASPERITY_FUZZ_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(4000)
}

#[test]
fn corpus_replays_without_panics_through_both_entry_points() {
    let mut scene_ok = Vec::new();
    for (name, bytes) in corpus("scene_parser") {
        let plain = parse_scene(&bytes, false).unwrap_or_else(|| panic!("{name} panicked"));
        parse_scene(&bytes, true).unwrap_or_else(|| panic!("{name} with --set panicked"));
        decode_map(&bytes).unwrap_or_else(|| panic!("{name} as a PNG panicked"));
        if plain {
            scene_ok.push(name);
        }
    }
    // The shipped scenes and the minimal one are good; the bad-* seeds not.
    for good in ["bricks-plane.toml", "cobble-sphere.toml", "minimal.toml"] {
        assert!(scene_ok.iter().any(|n| n == good), "{good}: {scene_ok:?}");
    }
    assert!(
        scene_ok.iter().all(|n| !n.starts_with("bad-")),
        "{scene_ok:?}"
    );

    let mut map_ok = Vec::new();
    for (name, bytes) in corpus("height_map") {
        let ok = decode_map(&bytes).unwrap_or_else(|| panic!("{name} panicked"));
        parse_scene(&bytes, false).unwrap_or_else(|| panic!("{name} as a scene panicked"));
        if ok {
            map_ok.push(name);
        }
    }
    // Every depth the loader takes decodes; the broken seeds do not.
    assert_eq!(
        map_ok,
        [
            "grey1-9x2.png",
            "grey16-3x2.png",
            "grey8-2x2.png",
            "greyalpha8-1x2.png",
            "palette2-3x1.png",
            "rgb16-2x1.png",
            "rgba8-1x1.png",
        ]
    );
}

#[test]
fn the_gltf_profile_and_results_seeds_replay_as_expected() {
    let imported: Vec<String> = corpus("gltf_import")
        .into_iter()
        .filter(|(name, bytes)| import_gltf(bytes).unwrap_or_else(|| panic!("{name} panicked")))
        .map(|(name, _)| name)
        .collect();
    assert_eq!(
        imported,
        [
            "fan6.gltf",
            "grid1-3prims.gltf",
            "grid2-u16.gltf",
            "grid2-u32.gltf",
            "grid2.glb"
        ]
    );
    let parsed: Vec<String> = corpus("profile")
        .into_iter()
        .filter(|(name, bytes)| parse_profile(bytes).unwrap_or_else(|| panic!("{name} panicked")))
        .map(|(name, _)| name)
        .collect();
    assert_eq!(parsed, ["one-point.json", "two-settings.json"]);
    let rows: Vec<(String, usize)> = corpus("results_line")
        .into_iter()
        .map(|(name, bytes)| {
            let n = parse_results_lines(&bytes).unwrap_or_else(|| panic!("{name} panicked"));
            (name, n)
        })
        .collect();
    let expected = [
        // Its 1e308 row's 1.5e308 wall time was written as `Infinity`,
        // which is no JSON: that line is no row.
        ("extreme-numbers.jsonl", 2),
        ("garbage.jsonl", 0),
        ("nothing-compared.jsonl", 2),
        ("one-row.jsonl", 1),
        ("three-rows.jsonl", 3),
        // The first of two equal keys, and the row after a torn line.
        ("torn-and-duplicate.jsonl", 2),
    ];
    assert_eq!(rows, expected.map(|(n, k)| (n.to_string(), k)).to_vec());
}

#[test]
fn seeds_decode_to_the_expected_texels() {
    let seeds: std::collections::HashMap<_, _> = corpus("height_map").into_iter().collect();
    let map = |n: &str| HeightMap::from_png_bytes(&seeds[n], n).unwrap();
    let m = map("grey16-3x2.png");
    assert_eq!((m.width(), m.height()), (3, 2));
    // The file's top row [0, 65535, 1234] lands at v near 1: the last row.
    assert_eq!(m.texels(), &[40000, 2, 3, 0, 65535, 1234]);
    // 1-bit grey arrives as 0 or 255.
    let m = map("grey1-9x2.png");
    // (Its top row, the map's last.)
    assert_eq!(&m.texels()[9..], &[255, 0, 255, 0, 255, 0, 255, 0, 255]);
    // Rec.709 luma of pure red and pure green at 16 bits.
    let m = map("rgb16-2x1.png");
    assert_eq!(m.texels(), &[13933, 46871]);
    let err = HeightMap::from_png_bytes(&seeds["huge-header.png"], "huge.png").unwrap_err();
    assert!(err.to_string().contains("20000x2"), "{err}");
}

#[test]
fn mutated_corpus_never_panics() {
    let n = iterations();
    let start = std::time::Instant::now();
    let mut rng = Rng(0x5eed_a5be_71c1_7e57);
    let scenes = corpus("scene_parser");
    let maps = corpus("height_map");
    let (mut scene_runs, mut map_runs, mut ok) = (0usize, 0usize, 0usize);
    for (name, seed) in &scenes {
        for i in 0..n {
            let other = &scenes[rng.below(scenes.len())].1;
            let input = mutate(&mut rng, seed, other);
            match parse_scene(&input, i % 8 == 0) {
                Some(good) => ok += good as usize,
                None => panic!(
                    "scene seed {name}, iteration {i}: panicked on {:?}",
                    String::from_utf8_lossy(&input)
                ),
            }
            scene_runs += 1;
        }
    }
    for (name, seed) in &maps {
        for i in 0..n {
            let other = &maps[rng.below(maps.len())].1;
            let input = mutate(&mut rng, seed, other);
            match decode_map(&input) {
                Some(good) => ok += good as usize,
                None => panic!("map seed {name}, iteration {i}: panicked on {input:?}"),
            }
            map_runs += 1;
        }
    }
    eprintln!(
        "{scene_runs} scene and {map_runs} map mutations ({ok} still valid) in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    assert_eq!(scene_runs + map_runs, n * (scenes.len() + maps.len()));
}

/// The glTF, profile and results entry points, mutated: a glTF import
/// costs more than a parse, so it gets an eighth of the iterations, the
/// two JSON parsers a quarter.
#[test]
fn mutated_gltf_profile_and_results_seeds_never_panic() {
    let n = iterations();
    let start = std::time::Instant::now();
    let mut rng = Rng(0x6c7f_0a5e_ed5e_ed01);
    type Entry = fn(&[u8]) -> Option<bool>;
    let targets: [(&str, usize, Entry); 3] = [
        ("gltf_import", n / 8, import_gltf),
        ("profile", n / 4, parse_profile),
        ("results_line", n / 4, |b| {
            parse_results_lines(b).map(|k| k > 0)
        }),
    ];
    let mut summary = Vec::new();
    for (target, iters, entry) in targets {
        let seeds = corpus(target);
        let (mut runs, mut ok) = (0usize, 0usize);
        for (name, seed) in &seeds {
            for i in 0..iters {
                let other = &seeds[rng.below(seeds.len())].1;
                let input = mutate(&mut rng, seed, other);
                match entry(&input) {
                    Some(good) => ok += good as usize,
                    None => panic!(
                        "{target} seed {name}, iteration {i}: panicked on {:?}",
                        String::from_utf8_lossy(&input)
                    ),
                }
                runs += 1;
            }
        }
        assert_eq!(runs, iters * seeds.len());
        summary.push(format!("{target} {runs} ({ok} still taken)"));
    }
    eprintln!(
        "mutations: {} in {:.1} s",
        summary.join(", "),
        start.elapsed().as_secs_f64()
    );
}

#[test]
fn absurd_object_counts_are_refused_before_parsing() {
    // 300 000 headers fit in 4 MiB; counting them must not build a table each.
    let text = format!(
        "{}{}",
        String::from_utf8(
            corpus("scene_parser")
                .into_iter()
                .find(|(n, _)| n == "minimal.toml")
                .unwrap()
                .1
        )
        .unwrap(),
        "[[objects]]\n".repeat(300_000)
    );
    let start = std::time::Instant::now();
    let err = SceneDesc::parse_str(&text, Path::new("many.toml"), &[], &Catalog).unwrap_err();
    assert!(start.elapsed().as_millis() < 500, "{:?}", start.elapsed());
    let msg = err.to_string();
    assert!(
        msg.contains("300001 [[objects]] tables: at most 1024"),
        "{msg}"
    );
    assert!(msg.starts_with("many.toml:"), "{msg}");
    // Past 4 MiB the text is refused by size alone.
    let big = "#".repeat((4 << 20) + 1);
    let err = SceneDesc::parse_str(&big, Path::new("big.toml"), &[], &Catalog).unwrap_err();
    assert!(err.to_string().contains("4194305 bytes"), "{err}");
}
