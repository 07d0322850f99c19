//! A hostile user's paths and files, through the binary: outputs that are
//! devices, FIFOs, sockets, folders or symlinks; outputs that name an
//! input the scene reads indirectly (a glTF's buffers and images, a map a
//! viewer screenshot would replace); a sweep folder that holds other
//! files; unbounded or invalid auto profiles; a bad input-limit variable;
//! a corrupt truth cache. Each refusal is exit code 2 and one line naming
//! the path (or key) and what is allowed, with every input and previous
//! output left byte-identical. Device nodes, FIFOs and sockets are made in
//! a scratch folder only.

mod support;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;
use support::{PREVIOUS_OUTPUT as PREVIOUS, SMALL_SCENE as GOOD, scratch, split_mix};

const BIN: &str = env!("CARGO_BIN_EXE_asperity");

/// `asperity ARGS` with `envs` and its caches under `dir/cache`: exit
/// code, stdout, stderr.
fn asperity(dir: &Path, args: &[&OsStr], envs: &[(&str, &str)]) -> (i32, String, String) {
    let mut cmd = Command::new(BIN);
    cmd.env("LP_NUM_THREADS", "2")
        .env("ASPERITY_CACHE_DIR", dir.join("cache"))
        .env_remove("ASPERITY_MAX_INPUT_BYTES")
        .env_remove("DISPLAY")
        .args(args);
    for (k, v) in envs {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs `args`, which must be refused: exit code 2, one line on stderr
/// holding every one of `words`. Returns the line.
fn refused(dir: &Path, args: &[&OsStr], envs: &[(&str, &str)], words: &[&str]) -> String {
    let (code, _, stderr) = asperity(dir, args, envs);
    assert_eq!(code, 2, "{args:?}: {stderr}");
    let line = stderr.trim();
    assert_eq!(line.lines().count(), 1, "{args:?}: {stderr}");
    for w in words {
        assert!(line.contains(w), "{w:?} missing from: {line}");
    }
    line.to_string()
}

fn os<P: AsRef<OsStr> + ?Sized>(p: &P) -> &OsStr {
    p.as_ref()
}

/// A node made by `mknod NAME c MAJOR MINOR` (we run as root; skipped with
/// a note where the container forbids it).
fn char_device(dir: &Path, name: &str, major: u32, minor: u32) -> Option<PathBuf> {
    let p = dir.join(name);
    let ok = Command::new("mknod")
        .arg(&p)
        .args(["c", &major.to_string(), &minor.to_string()])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!("SKIP: mknod {} is not permitted here", p.display());
    }
    ok.then_some(p)
}

fn fifo(dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    assert!(Command::new("mkfifo").arg(&p).status().unwrap().success());
    p
}

fn file_type(p: &Path) -> std::fs::FileType {
    std::fs::symlink_metadata(p).unwrap().file_type()
}

#[test]
fn outputs_that_are_devices_fifos_sockets_or_folders_are_refused() {
    use std::os::unix::fs::FileTypeExt;
    let dir = scratch("harden_special_outputs");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let mut cases: Vec<(&str, PathBuf, &str)> = vec![
        (
            "render",
            fifo(&dir, "pipe.png"),
            "is a FIFO, not a regular file",
        ),
        (
            "reference",
            fifo(&dir, "pipe2.png"),
            "is a FIFO, not a regular file",
        ),
    ];
    let socket = dir.join("sock.png");
    let _listener = std::os::unix::net::UnixListener::bind(&socket).unwrap();
    cases.push(("render", socket.clone(), "is a socket, not a regular file"));
    // /dev/null's and /dev/full's numbers, in the scratch folder.
    if let Some(null) = char_device(&dir, "null", 1, 3) {
        cases.push(("render", null, "is a character device, not a regular file"));
    }
    if let Some(full) = char_device(&dir, "full", 1, 7) {
        cases.push((
            "reference",
            full,
            "is a character device, not a regular file",
        ));
    }
    for (command, out, reason) in &cases {
        let before = file_type(out);
        let line = refused(
            &dir,
            &[os(command), os(&scene), os("-o"), os(out)],
            &[],
            &[
                &out.display().to_string(),
                reason,
                "an output must be a regular file, a symlink to one, or a new name",
            ],
        );
        let after = file_type(out);
        assert!(
            before.is_fifo() == after.is_fifo()
                && before.is_socket() == after.is_socket()
                && before.is_char_device() == after.is_char_device(),
            "{line}: the node was replaced"
        );
    }
    // A symlink to a device is refused too, and stays a link to it.
    let link = dir.join("link.png");
    std::os::unix::fs::symlink(dir.join("pipe.png"), &link).unwrap();
    refused(
        &dir,
        &[os("render"), os(&scene), os("-o"), os(&link)],
        &[],
        &["link.png: is a symlink to", "which is a FIFO"],
    );
    assert!(file_type(&link).is_symlink());
    // A folder keeps its own message.
    let folder = dir.join("folder.png");
    std::fs::create_dir_all(&folder).unwrap();
    refused(
        &dir,
        &[os("render"), os(&scene), os("-o"), os(&folder)],
        &[],
        &["folder.png: is a folder; expected a file name"],
    );
    // An output folder that is a FIFO.
    refused(
        &dir,
        &[
            os("reference"),
            os(&scene),
            os("-o"),
            os(&dir.join("t.png")),
            os("--gbuffer"),
            os(&dir.join("pipe.png")),
        ],
        &[],
        &["pipe.png: is a FIFO; expected a folder"],
    );
    assert!(!dir.join("t.png").exists());
}

#[test]
fn a_symlink_output_is_written_through_to_its_target() {
    let dir = scratch("harden_symlink_output");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let target = dir.join("real.png");
    std::fs::write(&target, PREVIOUS).unwrap();
    let link = dir.join("link.png");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let (code, _, stderr) = asperity(&dir, &[os("render"), os(&scene), os("-o"), os(&link)], &[]);
    assert_eq!(code, 0, "{stderr}");
    assert!(file_type(&link).is_symlink(), "the link was replaced");
    let written = std::fs::read(&target).unwrap();
    assert!(written.starts_with(b"\x89PNG") && written != PREVIOUS);
    image::load_from_memory(&written).expect("a PNG");

    // A dangling link, and a link to an input: refused, nothing written.
    let dangling = dir.join("dangling.png");
    std::os::unix::fs::symlink(dir.join("absent.png"), &dangling).unwrap();
    refused(
        &dir,
        &[os("render"), os(&scene), os("-o"), os(&dangling)],
        &[],
        &["dangling.png: is a symlink to nothing (dangling)"],
    );
    assert!(!dir.join("absent.png").exists());
    let to_scene = dir.join("scene-link.png");
    std::os::unix::fs::symlink(&scene, &to_scene).unwrap();
    refused(
        &dir,
        &[os("render"), os(&scene), os("-o"), os(&to_scene)],
        &[],
        &["scene-link.png: is an input of this command"],
    );
    assert_eq!(std::fs::read_to_string(&scene).unwrap(), GOOD);
}

/// A one-configuration sweep of `scene`.
fn tiny_sweep(dir: &Path, scene: &Path) -> PathBuf {
    let p = dir.join("tiny.toml");
    let text = format!(
        "name = \"tiny\"\ntimed_frames = 1\nimage_sizes = [[16, 16]]\ntechniques = [\"normal\"]\n\n[[scenes]]\npath = \"{}\"\n",
        scene.display()
    );
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_sweep_never_writes_into_a_folder_of_other_files() {
    let dir = scratch("harden_sweep_dir");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let sweep = tiny_sweep(&dir, &scene);
    // A link to / (resolved, then found to hold other files).
    let root = dir.join("root-link");
    std::os::unix::fs::symlink("/", &root).unwrap();
    refused(
        &dir,
        &[os("bench"), os(&sweep), os("-o"), os(&root)],
        &[],
        &[
            "root-link: holds other files",
            "and no meta.json or results.jsonl or results.csv",
            "allowed: a new or empty folder, or one an earlier run of this command wrote",
        ],
    );
    assert!(!Path::new("/results.jsonl").exists() && !Path::new("/meta.json").exists());
    // A folder of the user's own files.
    let docs = dir.join("docs");
    std::fs::create_dir_all(&docs).unwrap();
    std::fs::write(docs.join("notes.txt"), PREVIOUS).unwrap();
    refused(
        &dir,
        &[os("bench"), os(&sweep), os("-o"), os(&docs)],
        &[],
        &["docs: holds other files (notes.txt, ...) and no meta.json"],
    );
    let names: Vec<_> = std::fs::read_dir(&docs).unwrap().flatten().collect();
    assert_eq!(names.len(), 1);
    assert_eq!(std::fs::read(docs.join("notes.txt")).unwrap(), PREVIOUS);
}

#[test]
fn gltf_buffers_and_images_are_inputs_no_output_replaces() {
    let dir = scratch("harden_gltf_inputs");
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf");
    for f in ["rounded-box.bin", "rounded-box-height.png"] {
        std::fs::copy(assets.join(f), dir.join(f)).unwrap();
    }
    // The box with one image the materials do not use: read or not, a
    // file the glTF names is the scene's.
    let mut gltf: serde_json::Value =
        serde_json::from_slice(&std::fs::read(assets.join("rounded-box.gltf")).unwrap()).unwrap();
    gltf["images"] = serde_json::json!([{ "uri": "extra.png" }]);
    std::fs::write(dir.join("box.gltf"), gltf.to_string()).unwrap();
    std::fs::write(dir.join("extra.png"), PREVIOUS).unwrap();
    let scene = dir.join("box.toml");
    std::fs::write(
        &scene,
        "[image]\nsize = [16, 16]\n[camera]\nkind = \"orbit\"\nelevation_deg = 25\ndistance = 4.5\n\
         [[lights]]\nkind = \"directional\"\ndirection = [0.0, 1.0, 0.0]\n\
         [materials.tiles]\ntechnique = \"normal\"\nheight_scale = 0.04\n\
         [[objects]]\nsurface = { kind = \"gltf\", path = \"box.gltf\", mesh = \"rounded-box\" }\nmaterial = \"tiles\"\n",
    )
    .unwrap();
    let bin = std::fs::read(dir.join("rounded-box.bin")).unwrap();
    let height = std::fs::read(dir.join("rounded-box-height.png")).unwrap();
    for (command, name) in [
        ("render", "rounded-box.bin"),
        ("reference", "rounded-box.bin"),
        ("render", "extra.png"),
        ("render", "rounded-box-height.png"),
    ] {
        refused(
            &dir,
            &[os(command), os(&scene), os("-o"), os(&dir.join(name))],
            &[],
            &[&format!("{name}: is an input of this command")],
        );
    }
    assert_eq!(std::fs::read(dir.join("rounded-box.bin")).unwrap(), bin);
    assert_eq!(
        std::fs::read(dir.join("rounded-box-height.png")).unwrap(),
        height
    );
    assert_eq!(std::fs::read(dir.join("extra.png")).unwrap(), PREVIOUS);
}

#[test]
fn a_screenshot_never_replaces_a_scene_input() {
    let dir = scratch("harden_screenshot_input");
    let map =
        image::GrayImage::from_fn(16, 16, |x, y| image::Luma([((x * 7 + y * 3) % 256) as u8]));
    map.save(dir.join("h.png")).unwrap();
    let height = std::fs::read(dir.join("h.png")).unwrap();
    let scene = dir.join("s.toml");
    std::fs::write(
        &scene,
        GOOD.replace(
            "height = { kind = \"bricks\", size = 64, columns = 4, rows = 8 }",
            "height_map = \"h.png\"",
        ),
    )
    .unwrap();
    let script = dir.join("script.txt");
    std::fs::write(&script, "0 screenshot ok.png\n1 screenshot h.png\n2 quit\n").unwrap();
    // Refused before any window opens (no display is set).
    refused(
        &dir,
        &[
            os("view"),
            os(&scene),
            os("--script"),
            os(&script),
            os("--out"),
            os(&dir),
        ],
        &[],
        &["script line 2:", "h.png: is an input of this command"],
    );
    assert_eq!(std::fs::read(dir.join("h.png")).unwrap(), height);
    assert!(!dir.join("ok.png").exists());
}

/// `s.toml`: the small scene drawn by `technique = "auto"` from `profile`.
fn auto_scene(dir: &Path, profile: &Path) -> PathBuf {
    let scene = dir.join("s.toml");
    let text = GOOD.replace(
        "technique = \"normal\"",
        &format!(
            "technique = \"auto\"\nauto = {{ profile = \"{}\" }}",
            profile.display()
        ),
    );
    std::fs::write(&scene, text).unwrap();
    scene
}

#[test]
fn a_profile_is_read_within_limits_and_checked_before_use() {
    let dir = scratch("harden_profile");
    let render = |profile: &Path, words: &[&str]| {
        let scene = auto_scene(&dir, profile);
        let start = std::time::Instant::now();
        refused(
            &dir,
            &[os("render"), os(&scene), os("--dry-run")],
            &[],
            &[&["materials.m.auto.profile"][..], words].concat(),
        );
        assert!(start.elapsed().as_secs() < 20, "{:?}", start.elapsed());
    };
    // Unbounded or blocking files: refused before a byte is read.
    render(
        &fifo(&dir, "pipe.json"),
        &["pipe.json: is a FIFO, not a regular file"],
    );
    render(
        Path::new("/dev/zero"),
        &["/dev/zero: is a character device, not a regular file"],
    );
    // A profile over the limit (sparse: no disk is used).
    let big = dir.join("big.json");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(asperity::render::auto::MAX_PROFILE_BYTES + 1)
        .unwrap();
    render(
        &big,
        &["big.json:", "this input is limited to 67108864 bytes"],
    );

    // Values: the shipped profile with one value broken at a time.
    let shipped: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/profiles/lavapipe.json"),
        )
        .unwrap(),
    )
    .unwrap();
    type Edit = fn(&mut serde_json::Value);
    let cases: [(Edit, &[&str]); 7] = [
        (
            |p| p["settings"][0]["points"][0]["cost_ms"] = 0.into(),
            &["settings[0].points[0].cost_ms: 0: allowed a finite number > 0"],
        ),
        (
            |p| p["settings"][1]["points"][3]["cost_ms"] = (-2.5).into(),
            &["settings[1].points[3].cost_ms: -2.5: allowed a finite number > 0"],
        ),
        (
            |p| p["settings"][2]["points"][0]["p99_px"] = (-1.0).into(),
            &["settings[2].points[0].p99_px: -1: allowed a finite number >= 0, or null"],
        ),
        (
            |p| p["settings"][0]["points"] = serde_json::json!([]),
            &["settings[0].points: empty; allowed: at least one measured view"],
        ),
        (
            |p| p["settings"] = serde_json::json!([]),
            &["settings: empty; allowed: at least one setting"],
        ),
        (
            |p| p["settings"][4]["technique"] = "warp-drive".into(),
            &[
                "settings[4].technique: unknown technique 'warp-drive'; allowed: ",
                "pom",
            ],
        ),
        (
            |p| p["settings"][0]["params"]["speed"] = 3.into(),
            &["settings[0].params.speed: 'cone-step' has no tunable 'speed'; allowed: "],
        ),
    ];
    for (i, (edit, words)) in cases.into_iter().enumerate() {
        let mut p = shipped.clone();
        edit(&mut p);
        let path = dir.join(format!("p{i}.json"));
        std::fs::write(&path, p.to_string()).unwrap();
        let name = format!("p{i}.json: ");
        render(&path, &[&[name.as_str()][..], words].concat());
    }
    // The shipped profile itself passes.
    let path = dir.join("good.json");
    std::fs::write(&path, shipped.to_string()).unwrap();
    let scene = auto_scene(&dir, &path);
    let (code, _, stderr) = asperity(&dir, &[os("render"), os(&scene), os("--dry-run")], &[]);
    assert_eq!(code, 0, "{stderr}");
}

#[test]
fn a_bad_input_limit_variable_is_refused() {
    let dir = scratch("harden_input_limit");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let out = dir.join("out.png");
    std::fs::write(&out, PREVIOUS).unwrap();
    for value in ["-1", "0", "1G", "", "12.5"] {
        refused(
            &dir,
            &[os("render"), os(&scene), os("-o"), os(&out)],
            &[("ASPERITY_MAX_INPUT_BYTES", value)],
            &[&format!(
                "ASPERITY_MAX_INPUT_BYTES={value}: expected a positive whole number of bytes"
            )],
        );
    }
    assert_eq!(std::fs::read(&out).unwrap(), PREVIOUS);
    let (code, _, stderr) = asperity(
        &dir,
        &[os("render"), os(&scene), os("-o"), os(&out)],
        &[("ASPERITY_MAX_INPUT_BYTES", "100000000")],
    );
    assert_eq!(code, 0, "{stderr}");
}

#[test]
fn a_flipped_bit_in_the_truth_cache_is_never_a_hit() {
    use asperity::reference::truth::{TruthOptions, ground_truth};
    let dir = scratch("harden_truth_cache");
    let scene_text = GOOD.replace("size = [32, 32]", "size = [64, 64]");
    let scene = support::inline("tiny", &scene_text, &[], &dir);
    let cold = ground_truth(&scene, &TruthOptions::default()).unwrap();
    // Apart from the binary's cache (dir/cache) below.
    let cache = dir.join("lib-cache");
    let options = TruthOptions {
        cache_dir: Some(cache.clone()),
        ..Default::default()
    };
    let first = ground_truth(&scene, &options).unwrap();
    assert!(!first.cache_hit);
    assert!(ground_truth(&scene, &options).unwrap().cache_hit);
    let file = cache.join(format!("{}.truth", first.key));
    let good = std::fs::read(&file).unwrap();
    // The audit's offset, 1000 bytes from the end, and 63 seeded others.
    let mut state = 0x5eed;
    let mut offsets = vec![good.len() - 1000];
    offsets.extend((0..63).map(|_| (split_mix(&mut state) % good.len() as u64) as usize));
    for (i, at) in offsets.into_iter().enumerate() {
        let mut bad = good.clone();
        bad[at] ^= 1 << (i % 8);
        std::fs::write(&file, &bad).unwrap();
        let gt = ground_truth(&scene, &options).unwrap();
        assert!(
            !gt.cache_hit,
            "a bit flipped at byte {at} of {} was a hit",
            good.len()
        );
        assert_eq!(gt.color, cold.color, "byte {at}");
        // The miss rewrote the entry.
        assert_eq!(std::fs::read(&file).unwrap(), good);
    }

    // Through the binary: the rebuild says why in one warning, the image
    // equals the cold run's.
    let scene_file = dir.join("tiny.toml");
    std::fs::write(&scene_file, &scene_text).unwrap();
    let out = dir.join("cold.png");
    let (code, stdout, stderr) = asperity(
        &dir,
        &[os("reference"), os(&scene_file), os("-o"), os(&out)],
        &[],
    );
    assert_eq!(code, 0, "{stderr}");
    let cold_png = std::fs::read(&out).unwrap();
    let entry = std::fs::read_dir(dir.join("cache"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension() == Some(OsStr::new("truth")))
        .expect("a truth cache entry");
    let mut bad = std::fs::read(&entry).unwrap();
    let at = bad.len() - 1000;
    bad[at] ^= 1;
    std::fs::write(&entry, &bad).unwrap();
    let again = dir.join("again.png");
    let (code, stdout2, stderr) = asperity(
        &dir,
        &[os("reference"), os(&scene_file), os("-o"), os(&again)],
        &[],
    );
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("traced") && stdout2.contains("traced"),
        "{stdout2}"
    );
    assert!(!stdout2.contains("cache hit"), "{stdout2}");
    assert!(
        stderr.contains("the cached truth's checksum does not match (corrupt); tracing it again"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&again).unwrap(), cold_png);
}

/// `dir/NAME.toml`: the flat grid scene on `gltf` (a file in `dir`).
fn grid_scene(dir: &Path, name: &str, gltf: &str) -> PathBuf {
    let scene = dir.join(format!("{name}.toml"));
    std::fs::write(&scene, support::gltf::mesh_scene(gltf, "grid", "pom")).unwrap();
    scene
}

/// A `render --dry-run` of `scene` that must be refused naming `file` and
/// `words`.
fn gltf_refused(dir: &Path, scene: &Path, file: &str, words: &[&str]) -> String {
    let mut all = vec![file];
    all.extend(words);
    refused(dir, &[os("render"), os(scene), os("--dry-run")], &[], &all)
}

#[test]
fn a_gltf_accessor_that_does_not_fit_its_attribute_or_stride_is_refused() {
    let dir = scratch("harden_gltf_accessors");
    let grid = support::gltf::flat_grid(4, 2.0, 1);
    type Edit = fn(&mut serde_json::Value);
    let cases: [(&str, Edit, &[&str]); 7] = [
        // The gltf crate's own assertion (exit 101) before this check.
        (
            "short_stride",
            |d| d["bufferViews"][0]["byteStride"] = 4.into(),
            &[
                "buffer view 0 byteStride 4",
                "accessor 0 (VEC3 float, 12-byte elements)",
                "at least the element size and a multiple of 4",
            ],
        ),
        (
            "odd_stride",
            |d| d["bufferViews"][2]["byteStride"] = 10.into(),
            &["buffer view 2 byteStride 10", "multiple of 4"],
        ),
        (
            "position_vec2",
            |d| d["accessors"][0]["type"] = "VEC2".into(),
            &[
                "primitive 0",
                "attribute POSITION is accessor 0, VEC2 float",
                "must be VEC3 float",
            ],
        ),
        (
            "position_u8",
            |d| d["accessors"][0]["componentType"] = 5121.into(),
            &[
                "attribute POSITION is accessor 0, VEC3 u8",
                "must be VEC3 float",
            ],
        ),
        (
            "uv_i16",
            |d| d["accessors"][2]["componentType"] = 5122.into(),
            &[
                "TEXCOORD_0 is accessor 2, VEC2 i16",
                "VEC2 u8 or u16 normalized",
            ],
        ),
        (
            "indices_float",
            |d| d["accessors"][3]["componentType"] = 5126.into(),
            &[
                "indices are accessor 3, SCALAR float",
                "SCALAR u8, u16 or u32",
            ],
        ),
        (
            "stride_past_view",
            |d| d["bufferViews"][0]["byteStride"] = 16.into(),
            &["accessor 0 (25 elements) runs past the end of buffer view 0"],
        ),
    ];
    for (name, edit, words) in cases {
        let mut g = support::gltf::MeshFile {
            json: grid.json.clone(),
            bin: grid.bin.clone(),
        };
        edit(&mut g.json);
        g.write_gltf(&dir, name);
        let scene = grid_scene(&dir, name, &format!("{name}.gltf"));
        gltf_refused(&dir, &scene, &format!("{name}.gltf"), words);
    }
    // The grid itself is read.
    grid.write_gltf(&dir, "good");
    let scene = grid_scene(&dir, "good", "good.gltf");
    let (code, _, stderr) = asperity(&dir, &[os("render"), os(&scene), os("--dry-run")], &[]);
    assert_eq!(code, 0, "{stderr}");
}

#[test]
fn a_glb_whose_lengths_disagree_with_the_file_is_refused() {
    let dir = scratch("harden_glb_lengths");
    let glb = support::gltf::flat_grid(4, 2.0, 1).glb();
    let total = glb.len() as u32;
    let set = |at: usize, v: u32| {
        let mut b = glb.clone();
        b[at..at + 4].copy_from_slice(&v.to_le_bytes());
        b
    };
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap());
    let bin_at = 20 + json_len as usize;
    let mut longer = glb.clone();
    longer.extend([0; 8]);
    let cases: [(&str, Vec<u8>, String); 5] = [
        (
            "short_header",
            set(8, total - 8),
            format!(
                "GLB header length {} but the file holds {total} bytes",
                total - 8
            ),
        ),
        (
            "long_header",
            set(8, total + 8),
            format!(
                "GLB header length {} but the file holds {total} bytes",
                total + 8
            ),
        ),
        (
            "trailing_bytes",
            longer,
            format!(
                "GLB header length {total} but the file holds {} bytes",
                total + 8
            ),
        ),
        (
            "long_bin_chunk",
            set(bin_at, 1 << 20),
            format!(
                "GLB chunk 1 length {} at byte {bin_at} runs past the end of the file",
                1 << 20
            ),
        ),
        (
            "cut_file",
            glb[..glb.len() - 4].to_vec(),
            "GLB header length".to_string(),
        ),
    ];
    for (name, bytes, words) in cases {
        std::fs::write(dir.join(format!("{name}.glb")), bytes).unwrap();
        let scene = grid_scene(&dir, name, &format!("{name}.glb"));
        gltf_refused(&dir, &scene, &format!("{name}.glb"), &[&words]);
    }
    std::fs::write(dir.join("good.glb"), &glb).unwrap();
    let scene = grid_scene(&dir, "good", "good.glb");
    let (code, _, stderr) = asperity(&dir, &[os("render"), os(&scene), os("--dry-run")], &[]);
    assert_eq!(code, 0, "{stderr}");
}

/// The warning of an import that left MikkTSpace out (its quadratic work
/// past the bound).
const UV_TANGENTS: &str = "the tangents follow the uv layout (P_u) instead";

/// Vertices that share a position are pooled (uv seams) by hashing, and
/// MikkTSpace runs only within its bound: 400 primitives reusing one
/// accessor put 400 vertices at every position (pooled pairwise, that took
/// minutes). Under a 400 MiB budget a 16x16 grid so copied imports, with
/// the dry run's plan, in seconds and bounded memory; a 64x64 one (1.7
/// million vertices) is refused by the budget before a buffer is read.
#[test]
fn four_hundred_primitives_sharing_one_accessor_import_in_seconds_or_are_refused_at_once() {
    let dir = scratch("harden_gltf_shared_accessor");
    let limit = [("ASPERITY_MEMORY_LIMIT", "400M")];
    support::gltf::flat_grid(16, 2.0, 400).write_gltf(&dir, "many");
    let scene = grid_scene(&dir, "many", "many.gltf");
    let r = support::child::run(&[os("render"), os(&scene), os("--dry-run")], &limit);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(r.seconds < 5.0, "{} s", r.seconds);
    assert!(r.max_rss_kib < 500 << 10, "peak RSS {} KiB", r.max_rss_kib);
    assert!(r.stderr.contains(UV_TANGENTS), "{}", r.stderr);

    support::gltf::flat_grid(64, 2.0, 400).write_gltf(&dir, "more");
    let scene = grid_scene(&dir, "more", "more.gltf");
    let r = support::child::run(&[os("render"), os(&scene), os("--dry-run")], &limit);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    let line = r.stderr.trim();
    assert_eq!(line.lines().count(), 1, "{line}");
    for w in [
        "more.gltf: importing mesh 'grid' (1690000 vertices, 3276800 triangles) needs about",
        "at its peak, over the budget of 400 MiB (ASPERITY_MEMORY_LIMIT=400M)",
    ] {
        assert!(line.contains(w), "{w:?} missing from: {line}");
    }
    assert!(r.seconds < 1.0, "{} s", r.seconds);
    assert!(r.max_rss_kib < 100 << 10, "peak RSS {} KiB", r.max_rss_kib);
}

/// A non-indexed fan whose apex repeats per triangle, as exporters write
/// one: 32768 triangles on one apex took 42 s, then 11 s, in MikkTSpace's
/// per-vertex sub-groups. Past MikkTSpace's bound its tangents follow the
/// uv layout, and the import takes seconds; a fan of 64 stays in
/// MikkTSpace, without the warning.
#[test]
fn a_fan_of_32768_triangles_on_one_apex_imports_in_seconds() {
    let dir = scratch("harden_gltf_fan");
    let scene = dir.join("fan.toml");
    std::fs::write(&scene, support::gltf::mesh_scene("fan.gltf", "fan", "pom")).unwrap();
    support::gltf::fan(32768).write_gltf(&dir, "fan");
    let r = support::child::run(&[os("render"), os(&scene), os("--dry-run")], &[]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(r.seconds < 5.0, "{} s", r.seconds);
    assert!(r.max_rss_kib < 500 << 10, "peak RSS {} KiB", r.max_rss_kib);
    assert!(r.stderr.contains(UV_TANGENTS), "{}", r.stderr);
    support::gltf::fan(64).write_gltf(&dir, "fan");
    let r = support::child::run(&[os("render"), os(&scene), os("--dry-run")], &[]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(!r.stderr.contains(UV_TANGENTS), "{}", r.stderr);
}
