//! `asperity view` under Xvfb: the shipped CI session (assets/viewer/ci.txt)
//! with the validation layer on, its screenshots against stored references
//! (tests/references/viewer/, same thresholds as tests/references.rs: FLIP
//! mean <= 0.01, p99 <= 0.1); the scene's camera through the viewer's
//! swapchain and through `asperity render` (FLIP mean <= 0.01); the error key
//! and the FLIP-map mode against `asperity accuracy`; bad scripts and scenes
//! refused in one line with exit code 2. Each test starts its own `Xvfb` on
//! a free display number (scripts/setup.sh installs it).
//! `ASPERITY_BLESS=1` writes the CI references instead (scripts/bless.sh).

mod support;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

const MAX_FLIP_MEAN: f64 = 0.01;
const MAX_FLIP_P99: f64 = 0.1;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// An Xvfb server on a display number nothing else holds; killed on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn xvfb() -> Option<Xvfb> {
    if Command::new("Xvfb")
        .arg("-help")
        .stderr(Stdio::null())
        .stdout(Stdio::null())
        .status()
        .is_err()
    {
        eprintln!("SKIP: Xvfb is not installed (scripts/setup.sh installs the xvfb package)");
        return None;
    }
    // The server picks a display number nothing holds and writes it on
    // its stdout (`-displayfd`): it takes the number's lock itself, so two
    // tests starting at once (nextest runs each in its own process) never
    // share a server, which a number chosen here and checked against the
    // lock files could (the second server exits, the test finds the first
    // one's socket, and loses it when the first test kills it).
    let mut child = Command::new("Xvfb")
        .args([
            "-displayfd",
            "1",
            "-screen",
            "0",
            "640x480x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("Xvfb starts");
    let mut line = String::new();
    let read = std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().expect("Xvfb's stdout is piped")),
        &mut line,
    );
    let n: u32 = match (read, line.trim().parse()) {
        (Ok(_), Ok(n)) => n,
        (read, _) => {
            let _ = child.kill();
            let _ = child.wait();
            panic!("Xvfb wrote no display number ({read:?}, {line:?})");
        }
    };
    Some(Xvfb {
        child,
        display: format!(":{n}"),
    })
}

fn asperity(display: Option<&str>, args: &[&str]) -> (i32, String, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_asperity"));
    cmd.args(args).env("ASPERITY_CACHE_DIR", cache_dir());
    match display {
        Some(d) => cmd.env("DISPLAY", d),
        None => cmd.env_remove("DISPLAY"),
    };
    let out = cmd.output().expect("asperity runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn cache_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("viewer-cache")
}

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("viewer-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A scripted session on bricks-plane: `script` written to
/// `OUT/NAME.txt`, then `asperity --validation view SCENE [--technique T]
/// --size SIZE --script FILE --out OUT` on display `x`. Returns the exit
/// code, stdout, stderr and `OUT`.
fn session(
    x: &Xvfb,
    name: &str,
    technique: Option<&str>,
    size: &str,
    script: &str,
) -> (i32, String, String, PathBuf) {
    let out = out_dir(name);
    std::fs::create_dir_all(&out).unwrap();
    let file = out.join(format!("{name}.txt"));
    std::fs::write(&file, script).unwrap();
    let scene = root().join("assets/scenes/bricks-plane.toml");
    let mut args = vec!["--validation", "view", scene.to_str().unwrap()];
    if let Some(t) = technique {
        args.extend(["--technique", t]);
    }
    args.extend([
        "--size",
        size,
        "--script",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let (code, stdout, stderr) = asperity(Some(&x.display), &args);
    (code, stdout, stderr, out)
}

fn screenshots(stdout: &str) -> Vec<PathBuf> {
    stdout
        .lines()
        .filter_map(|l| l.strip_prefix("screenshot: "))
        .map(PathBuf::from)
        .collect()
}

fn flip(
    reference: &image::RgbaImage,
    actual: &image::RgbaImage,
) -> asperity::metrics::ImageComparison {
    asperity::metrics::compare(reference, actual, None).expect("same sizes")
}

fn load(p: &Path) -> image::RgbaImage {
    image::open(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_rgba8()
}

#[test]
fn the_ci_session_runs_clean_under_xvfb_and_its_screenshots_match_the_references() {
    let Some(x) = xvfb() else { return };
    let out = out_dir("ci");
    let scene = root().join("assets/scenes/bricks-plane.toml");
    let script = root().join("assets/viewer/ci.txt");
    let (code, stdout, stderr) = asperity(
        Some(&x.display),
        &[
            "--validation",
            "view",
            scene.to_str().unwrap(),
            "--size",
            "160x120",
            "--script",
            script.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(!stderr.contains("validation"), "{stderr}");
    // Three techniques switched to, by name, in registry order.
    assert_eq!(stderr.matches("view: bricks: ").count(), 3, "{stderr}");
    let shots = screenshots(&stdout);
    let names: Vec<String> = shots
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        ["ci-start.png", "ci-wireframe.png", "ci-resized.png"],
        "{stdout}"
    );
    let sizes: Vec<(u32, u32)> = shots.iter().map(|p| load(p).dimensions()).collect();
    assert_eq!(sizes, [(160, 120), (160, 120), (200, 150)]);

    let refs = root().join("tests/references/viewer");
    let bless = std::env::var("ASPERITY_BLESS").is_ok_and(|v| v == "1");
    let mut failures = Vec::new();
    for (shot, name) in shots.iter().zip(&names) {
        let actual = load(shot);
        let path = refs.join(name);
        if bless {
            std::fs::create_dir_all(&refs).unwrap();
            asperity::io::write_atomic(&path, &support::png_bytes(&actual)).unwrap();
            println!("blessed {}", path.display());
            continue;
        }
        let c = flip(&load(&path), &actual);
        let f = c.metrics.flip;
        println!(
            "{name}: FLIP mean {:.2e} p99 {:.2e}, max {} LSB",
            f.mean, f.p99, c.metrics.max_abs_lsb
        );
        if f.mean > MAX_FLIP_MEAN || f.p99 > MAX_FLIP_P99 {
            let diff = out.join(format!("{name}.difference.png"));
            asperity::io::write_png_atomic(&diff, &c.flip_map).unwrap();
            failures.push(format!(
                "{name}: FLIP mean {:.4} p99 {:.4}; actual {}, difference {}",
                f.mean,
                f.p99,
                shot.display(),
                diff.display()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The wireframe overlay's green lines are in the frame, not in the first.
    let green = |img: &image::RgbaImage| {
        img.pixels()
            .filter(|p| p[1] > 200 && p[0] < 80 && p[2] < 140)
            .count()
    };
    let (start, wire) = (load(&shots[0]), load(&shots[1]));
    assert_eq!(green(&start), 0);
    assert!(green(&wire) > 100, "{} wireframe pixels", green(&wire));
}

#[test]
fn the_scene_camera_through_the_viewer_and_through_render_gives_the_same_image() {
    let Some(x) = xvfb() else { return };
    let (code, stdout, stderr, out) = session(
        &x,
        "same",
        Some("pom"),
        "128x96",
        "0 screenshot viewer.png\n1 quit\n",
    );
    let scene = root().join("assets/scenes/bricks-plane.toml");
    let rendered = out.join("render.png");
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    let (code, _, stderr) = asperity(
        None,
        &[
            "render",
            scene.to_str().unwrap(),
            "--technique",
            "pom",
            "--size",
            "128x96",
            "-o",
            rendered.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    let (viewer, render) = (load(&out.join("viewer.png")), load(&rendered));
    let c = flip(&render, &viewer);
    let differing = viewer
        .pixels()
        .zip(render.pixels())
        .filter(|(a, b)| a != b)
        .count();
    println!(
        "viewer (B8G8R8A8_SRGB swapchain) vs render (RGBA32F, CPU sRGB encode): FLIP mean {:.2e} p99 {:.2e}, max {} LSB, {differing} of {} pixels differ",
        c.metrics.flip.mean,
        c.metrics.flip.p99,
        c.metrics.max_abs_lsb,
        128 * 96
    );
    assert!(
        c.metrics.flip.mean <= MAX_FLIP_MEAN,
        "FLIP mean {}",
        c.metrics.flip.mean
    );
    // The same pixels covered: only the encode's rounding differs.
    assert!(
        c.metrics.max_abs_lsb <= 2,
        "max {} LSB",
        c.metrics.max_abs_lsb
    );
}

#[test]
fn the_error_key_reports_the_accuracy_figures_and_the_flip_mode_shows_their_map() {
    let Some(x) = xvfb() else { return };
    let (code, stdout, stderr, out) = session(
        &x,
        "error",
        Some("pom"),
        "96x64",
        "1 key e\n2 wait-error\n3 key f\n4 screenshot flip.png\n5 quit\n",
    );
    let scene = root().join("assets/scenes/bricks-plane.toml");
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    let line = stderr
        .lines()
        .find(|l| l.starts_with("view: vs truth 96x64: "))
        .unwrap_or_else(|| panic!("no measurement line:\n{stderr}"));
    let images = out.join("accuracy");
    let (code, json, err) = asperity(
        None,
        &[
            "accuracy",
            scene.to_str().unwrap(),
            "--technique",
            "pom",
            "--size",
            "96x64",
            "--json",
            "--images",
            images.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    let mean = report["flip"]["mean"].as_f64().unwrap();
    let p99 = |k: &str| {
        report[k]["p99"]
            .as_f64()
            .map_or("-".into(), |v| format!("{v:.2}"))
    };
    let want = format!(
        "view: vs truth 96x64: uv p99 {} texels {} px, hit/miss {:.2}%, FLIP mean {mean:.4}",
        p99("uv_error_texels"),
        p99("uv_error_pixels"),
        100.0 * report["hit_miss_disagreement"].as_f64().unwrap()
    );
    assert_eq!(line, want);
    // The FLIP mode draws the measurement's map: the screenshot is the
    // accuracy command's flip.png through the swapchain's sRGB encode.
    let c = flip(
        &load(&images.join("flip.png")),
        &load(&out.join("flip.png")),
    );
    println!(
        "FLIP-mode screenshot vs accuracy's flip.png: max {} LSB",
        c.metrics.max_abs_lsb
    );
    assert!(
        c.metrics.max_abs_lsb <= 1,
        "max {} LSB",
        c.metrics.max_abs_lsb
    );
}

#[test]
fn a_bad_script_line_and_a_bad_scene_are_refused_in_one_line_with_exit_2() {
    let out = out_dir("bad");
    std::fs::create_dir_all(&out).unwrap();
    let script = out.join("bad.txt");
    std::fs::write(&script, "0 key t\n# fine so far\n2 key nosuchkey\n").unwrap();
    let scene = root().join("assets/scenes/bricks-plane.toml");
    let (code, stdout, stderr) = asperity(
        None,
        &[
            "view",
            scene.to_str().unwrap(),
            "--script",
            script.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains(&format!(
            "{}:3: unknown key 'nosuchkey'; allowed: t, m, w",
            script.display()
        )),
        "{stderr}"
    );
    let bad_scene = out.join("bad.toml");
    std::fs::write(
        &bad_scene,
        std::fs::read_to_string(&scene)
            .unwrap()
            .replace("technique = \"normal\"", "technique = \"nope\""),
    )
    .unwrap();
    let (code, _, stderr) = asperity(None, &["view", bad_scene.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("bad.toml") && stderr.contains("nope"),
        "{stderr}"
    );
}

/// Reads the overlay's character cell `(col, row)` back from a screenshot:
/// the glyph whose 5 x 7 bits match the lit pixels (2 screen pixels a font
/// pixel, grid at (6, 6), cells 6 x 10; src/viewer/overlay.rs).
fn read_cell(img: &image::RgbaImage, font: &[u32], col: u32, row: u32) -> char {
    let mut bits = [0u32; 7];
    for (gy, b) in bits.iter_mut().enumerate() {
        for gx in 0..5u32 {
            let x = 6 + (col * 6 + gx) * 2;
            let y = 6 + (row * 10 + 1 + gy as u32) * 2;
            let lit = img.get_pixel(x, y)[0] > 200;
            *b = (*b << 1) | u32::from(lit);
        }
    }
    (32u8..127)
        .map(char::from)
        .filter(|c| !c.is_ascii_lowercase() || *c == 'x')
        .find(|&c| font[c as usize * 8..c as usize * 8 + 7] == bits)
        .unwrap_or('\u{fffd}')
}

#[test]
fn the_overlay_reads_back_the_technique_its_main_tunable_as_the_keys_step_it_and_the_size() {
    let Some(x) = xvfb() else { return };
    let (code, stdout, stderr, out) = session(
        &x,
        "overlay",
        Some("pom"),
        "320x160",
        "3 screenshot plain.png\n4 screenshot text.png overlay\n5 key plus\n6 screenshot raised.png overlay\n7 key minus\n7 key minus\n8 screenshot lowered.png overlay\n9 quit\n",
    );
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    let (plain, text) = (load(&out.join("plain.png")), load(&out.join("text.png")));
    let font = asperity::viewer::font::table();
    let line = |row: u32, n: u32| {
        (0..n)
            .map(|c| read_cell(&text, &font, c, row))
            .collect::<String>()
    };
    // The selected material, its technique and main tunable; then the size.
    // Lower case is drawn as upper case, but for its own small x.
    assert_eq!(line(0, 23), ">BRICKS: POM MAx_LAYERS");
    assert_eq!(line(1, 12), "320x160  GPU");
    // The main tunable's keys: pom's max_layers 48 doubled, then halved twice.
    let raised = load(&out.join("raised.png"));
    let lowered = load(&out.join("lowered.png"));
    let first = |img: &image::RgbaImage| {
        (0..26)
            .map(|c| read_cell(img, &font, c, 0))
            .collect::<String>()
    };
    assert_eq!(first(&text), ">BRICKS: POM MAx_LAYERS=48");
    assert_eq!(first(&raised), ">BRICKS: POM MAx_LAYERS=96");
    assert_eq!(first(&lowered), ">BRICKS: POM MAx_LAYERS=24");
    // Two lines of 20 pixels from y = 6: below them the frame is the scene's.
    let below = |img: &image::RgbaImage| img.view(0, 48, 320, 112).to_image();
    use image::GenericImageView;
    assert!(
        below(&plain) == below(&text),
        "the overlay drew below its two lines"
    );
    assert!(plain.view(0, 0, 120, 40).to_image() != text.view(0, 0, 120, 40).to_image());
}

#[test]
fn a_lost_device_is_named_in_one_line_and_exits_1() {
    let Some(x) = xvfb() else { return };
    let out = out_dir("lost");
    std::fs::create_dir_all(&out).unwrap();
    let script = out.join("long.txt");
    std::fs::write(&script, "200 quit\n").unwrap();
    let scene = root().join("assets/scenes/bricks-plane.toml");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_asperity"));
    cmd.args([
        "view",
        scene.to_str().unwrap(),
        "--size",
        "64x48",
        "--script",
        script.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .env("DISPLAY", &x.display)
    .env("ASPERITY_CACHE_DIR", cache_dir())
    // Past the preparation's uploads: one of the viewer's own frames.
    .env("ASPERITY_FAULT", "device_lost@pass=60");
    let o = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with(
            "error: the Vulkan device was lost (vkQueueSubmit2 (injected by ASPERITY_FAULT) returned VK_ERROR_DEVICE_LOST)"
        ),
        "{stderr}"
    );
}

#[test]
fn an_edited_scene_reloads_and_a_bad_edit_is_one_line_that_keeps_the_old_scene() {
    use std::io::BufRead;
    let Some(x) = xvfb() else { return };
    let out = out_dir("reload");
    std::fs::create_dir_all(&out).unwrap();
    let original = std::fs::read_to_string(root().join("assets/scenes/bricks-plane.toml")).unwrap();
    let scene = out.join("edited.toml");
    std::fs::write(&scene, &original).unwrap();
    let script = out.join("reload.txt");
    std::fs::write(
        &script,
        "1 screenshot before.png\n2 wait-reload\n3 screenshot kept.png\n4 wait-reload\n5 screenshot after.png\n6 quit\n",
    )
    .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_asperity"))
        .args([
            "--validation",
            "view",
            scene.to_str().unwrap(),
            "--size",
            "96x64",
        ])
        .args([
            "--script",
            script.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .env("DISPLAY", &x.display)
        .env("ASPERITY_CACHE_DIR", cache_dir())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<(bool, String)>();
    let pipes: Vec<(bool, Box<dyn std::io::Read + Send>)> = vec![
        (false, Box::new(child.stdout.take().unwrap())),
        (true, Box::new(child.stderr.take().unwrap())),
    ];
    for (is_err, pipe) in pipes {
        let tx = tx.clone();
        std::thread::spawn(move || {
            for l in std::io::BufReader::new(pipe).lines().map_while(Result::ok) {
                let _ = tx.send((is_err, l));
            }
        });
    }
    drop(tx);
    let mut seen = Vec::new();
    let mut wait_for = |what: &str| {
        loop {
            let (is_err, l) = rx
                .recv_timeout(std::time::Duration::from_secs(120))
                .unwrap_or_else(|_| panic!("no line with '{what}'; saw {seen:?}"));
            seen.push((is_err, l.clone()));
            if l.contains(what) {
                return l;
            }
        }
    };
    wait_for("before.png");
    // A bad edit: a technique that does not exist.
    std::fs::write(
        &scene,
        original.replace("technique = \"normal\"", "technique = \"nope\""),
    )
    .unwrap();
    let refused = wait_for("view: reload: ");
    assert!(
        refused.contains("edited.toml") && refused.contains("nope"),
        "{refused}"
    );
    wait_for("kept.png");
    std::fs::write(
        &scene,
        original.replace("technique = \"normal\"", "technique = \"pom\""),
    )
    .unwrap();
    wait_for("view: reloaded ");
    wait_for("after.png");
    let status = child.wait().unwrap();
    while let Ok(l) = rx.recv_timeout(std::time::Duration::from_secs(5)) {
        seen.push(l);
    }
    assert!(status.success(), "{seen:?}");
    assert!(
        !seen.iter().any(|(_, l)| l.contains("validation")),
        "{seen:?}"
    );
    let (before, kept, after) = (
        load(&out.join("before.png")),
        load(&out.join("kept.png")),
        load(&out.join("after.png")),
    );
    // The refused edit kept the old scene; the good one drew pom.
    assert!(before == kept, "the refused edit changed the frame");
    let c = flip(&before, &after);
    assert!(
        c.metrics.flip.mean > 0.01,
        "pom looks like normal: FLIP mean {}",
        c.metrics.flip.mean
    );
}

#[test]
fn cycling_skips_a_multi_pass_technique_with_a_note_and_a_multi_pass_start_is_refused() {
    let Some(x) = xvfb() else { return };
    let script = "1 key t\n2 screenshot next.png overlay\n3 quit\n";
    let (code, stdout, stderr, _) = session(&x, "skip", Some("cone-step"), "96x64", script);
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    // emboss follows cone-step in the registry and draws in passes.
    let notes: Vec<&str> = stderr.lines().filter(|l| l.starts_with("view: ")).collect();
    assert_eq!(notes.len(), 2, "{stderr}");
    assert!(
        notes[0].starts_with("view: skipped emboss: materials.bricks.technique: 'emboss' draws in"),
        "{stderr}"
    );
    assert_eq!(notes[1], "view: bricks: emboss-single-pass");
    let (code, _, stderr, _) = session(&x, "skip-emboss", Some("emboss"), "96x64", script);
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("a host frame records single-pass techniques only"),
        "{stderr}"
    );
}

/// `technique = "auto"` in the viewer: a choice at the start, chosen again
/// as the camera moves (every 10 frames), at most one change per camera
/// move (the hysteresis keeps a choice that still holds), validation clean.
#[test]
fn auto_chooses_again_as_the_camera_moves_and_does_not_flicker() {
    let Some(x) = xvfb() else { return };
    // 45 degrees, down to 3 (pom's 8 layers no longer hold 1 px there at
    // this size), then up to 57.
    let script = "2 drag left 0 -140\n40 drag left 0 180\n80 quit\n";
    let (code, stdout, stderr, _) = session(&x, "auto", Some("auto"), "160x120", script);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let choices: Vec<&str> = stdout
        .lines()
        .filter_map(|l| l.strip_prefix("auto: wall: "))
        .collect();
    let changes: usize = stdout
        .lines()
        .find_map(|l| {
            l.strip_prefix("auto: ")?
                .strip_suffix(" change(s) of choice as the camera moved")?
                .parse()
                .ok()
        })
        .unwrap_or_else(|| panic!("no change count: {stdout}"));
    eprintln!("choices: {choices:?}");
    assert_eq!(choices.len(), changes + 1, "{stdout}");
    assert!(changes >= 1, "the grazing view changed nothing: {stdout}");
    assert!(changes <= 2, "more changes than camera moves: {stdout}");
    for w in choices.windows(2) {
        assert_ne!(w[0], w[1], "a change to the same setting: {stdout}");
    }
}

/// The overlay's primitives count is `render --stats`'s
/// `clipping_primitives` on the same scene, technique, size and camera:
/// tess-displacement on bricks-plane, whose count is the tessellator's
/// output (both read the clipping-primitives pipeline statistic of the
/// scene's draws). 800 px wide: the line needs 53 of the font's 12-px
/// cells once the GPU time reaches 100 ms (a loaded machine), and a
/// 640-px window shows 52.
#[test]
fn the_overlay_primitives_equal_render_stats_clipping_primitives() {
    let Some(x) = xvfb() else { return };
    let (code, stdout, stderr, out) = session(
        &x,
        "primitives",
        Some("tess-displacement"),
        "800x120",
        "3 screenshot text.png overlay\n4 quit\n",
    );
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    let text = load(&out.join("text.png"));
    let font = asperity::viewer::font::table();
    let line: String = (0..66).map(|c| read_cell(&text, &font, c, 1)).collect();
    let shown: u64 = line
        .split("PRIMITIVES ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no primitives count in the overlay line {line:?}"));
    let scene = root().join("assets/scenes/bricks-plane.toml");
    let png = out.join("render.png");
    let (code, stdout, stderr) = asperity(
        None,
        &[
            "--validation",
            "render",
            scene.to_str().unwrap(),
            "--technique",
            "tess-displacement",
            "--size",
            "800x120",
            "--stats",
            "-o",
            png.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    let stats: u64 = stdout
        .lines()
        .find_map(|l| l.trim().strip_prefix("clipping_primitives"))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no clipping_primitives in:\n{stdout}"));
    assert!(stats > 1000, "{stats}");
    assert_eq!(shown, stats, "overlay line {line:?}");
}

/// Minimising does not spin. Xvfb has no window manager, so an iconify
/// request (`set_minimized`) is never acted on and X11 has no 0x0 window;
/// what Xvfb does report is occlusion (VisibilityNotify, winit's
/// `Occluded`), which takes the same path (nothing drawn, the event loop
/// waits instead of polling). Viewer A waits for it (`wait-hidden`); a
/// second viewer B, larger, mapped after A at the same place, covers it
/// for its 30 frames and quits; A shows again, draws and quits. While
/// covered A presented no frame and woke only for the window system's
/// events (a polling loop wakes thousands of times a second).
#[test]
fn an_occluded_window_draws_no_frame_and_the_loop_waits() {
    use std::io::BufRead;
    let Some(x) = xvfb() else { return };
    let out = out_dir("hidden");
    std::fs::create_dir_all(&out).unwrap();
    let scene = root().join("assets/scenes/bricks-plane.toml");
    let a_script = out.join("a.txt");
    std::fs::write(&a_script, "1 screenshot up.png\n2 wait-hidden\n3 quit\n").unwrap();
    let b_script = out.join("b.txt");
    std::fs::write(&b_script, "30 quit\n").unwrap();
    let viewer = |size: &str, script: &Path| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_asperity"));
        cmd.args([
            "--validation",
            "view",
            scene.to_str().unwrap(),
            "--size",
            size,
        ])
        .arg("--script")
        .arg(script)
        .arg("--out")
        .arg(&out)
        .env("ASPERITY_CACHE_DIR", cache_dir())
        .env("DISPLAY", &x.display)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
        cmd
    };
    let mut a = viewer("160x120", &a_script).spawn().unwrap();
    let mut a_out = std::io::BufReader::new(a.stdout.take().unwrap());
    // A's window is up and drawing once its first screenshot is written.
    let mut first = String::new();
    a_out.read_line(&mut first).unwrap();
    assert!(first.starts_with("screenshot: "), "{first:?}");
    let b = viewer("320x240", &b_script).output().unwrap();
    assert_eq!(
        b.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&b.stderr)
    );
    let a = {
        let mut rest = String::new();
        std::io::Read::read_to_string(&mut a_out, &mut rest).unwrap();
        let status = a.wait().unwrap();
        let mut err = String::new();
        std::io::Read::read_to_string(&mut a.stderr.take().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(0), "stdout:\n{rest}\nstderr:\n{err}");
        rest
    };
    let summary = a
        .lines()
        .find(|l| l.starts_with("view: "))
        .unwrap_or_else(|| panic!("no summary in {a:?}"));
    let hidden = summary
        .split("; while hidden: ")
        .nth(1)
        .unwrap_or_else(|| panic!("never hidden: {summary}"));
    let numbers: Vec<u64> = hidden
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|n| n.parse().ok())
        .collect();
    let (wakeups, frames) = (numbers[0], numbers[1]);
    eprintln!("{summary}");
    assert_eq!(frames, 0, "{summary}");
    assert!(wakeups <= 20, "{summary}");
}

#[test]
fn a_script_that_runs_out_without_quit_closes_the_viewer() {
    let Some(x) = xvfb() else { return };
    // Its last event still runs (the screenshot is written), then the
    // viewer closes as a `quit` there would, and says so; an empty script
    // closes it at once.
    for (name, script, shots) in [
        ("no-quit", "0 key w\n2 screenshot last.png\n", 1),
        ("empty", "# nothing to do\n", 0),
    ] {
        let start = std::time::Instant::now();
        let (code, stdout, stderr, _) = session(&x, name, None, "64x48", script);
        assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
        assert!(
            stderr.contains("view: the script ran out without quit; closing the viewer"),
            "{stderr}"
        );
        let written = screenshots(&stdout);
        assert_eq!(written.len(), shots, "{stdout}");
        assert!(written.iter().all(|p| p.is_file()), "{stdout}");
        assert!(start.elapsed().as_secs() < 60, "{:?}", start.elapsed());
    }
}
