//! The benchmark sweep: resume without loss or duplicates (after a stop and
//! after a lost device; the lines it drops reported and kept beside the
//! results, a binary results file refused untouched), the frontier on hand-made rows, claims.md complete
//! and quoting the digest, a row with nothing compared left out, timestamps
//! against wall time, bytes per configuration, the sweep file's rules, the
//! sweep folder's lock, and the crossover study's section and outputs
//! (validation on).

mod support;

use asperity::bench::groups::{frontier_rows, groups};
use asperity::bench::record::{Results, Row, read_rows};
use asperity::bench::report::frontier_markdown;
use asperity::bench::sweep::{QUICK_MAX_CONFIGS, Sweep};
use asperity::bench::{BenchOptions, claims, run};
use asperity::error::UserFault as _;
use asperity::render::renderer::{RenderOptions, Renderer};
use asperity::technique;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// A small sweep: two plane elevations and the sphere, two techniques.
fn small_sweep(dir: &Path) -> PathBuf {
    support::bench::sweep_file(
        dir,
        "small",
        3,
        32,
        &["pixel-lit", "normal"],
        &[("bricks-plane", &[60, 30]), ("cobble-sphere", &[])],
    )
}

fn keys(rows: &[Row]) -> Vec<String> {
    rows.iter().map(|r| r.key.clone()).collect()
}

#[test]
fn resumed_sweep_has_exactly_the_keys_of_an_uninterrupted_one() {
    let dir = support::scratch("bench-resume");
    let sweep = Sweep::load(&small_sweep(&dir), false).expect("sweep loads");
    assert_eq!(sweep.configs.len(), 6, "3 views x 2 techniques");
    let ctx = support::context();
    let renderer = Renderer::new(ctx.clone(), support::shaders());
    let options = |out: &str, resume: bool, limit: Option<usize>| BenchOptions {
        out: dir.join(out),
        resume,
        limit,
        truth_cache: Some(dir.join("cache")),
        progress: None,
        no_report: true,
        source_dir: None,
        shard: None,
    };

    let whole = run(&renderer, &sweep, &options("whole", false, None)).expect("runs");
    assert_eq!((whole.measured, whole.remaining), (6, 0));
    let expected: BTreeSet<String> = keys(&read_rows(&dir.join("whole")).unwrap())
        .into_iter()
        .collect();
    assert_eq!(expected.len(), 6);

    // Stopped after 2 rows, then killed mid-write of a third.
    let first = run(&renderer, &sweep, &options("parts", false, Some(2))).expect("runs");
    assert_eq!((first.measured, first.remaining), (2, 4));
    let jsonl = Results::jsonl_path(&dir.join("parts"));
    let mut text = std::fs::read_to_string(&jsonl).unwrap();
    text.push_str("{\"key\":\"torn");
    std::fs::write(&jsonl, text).unwrap();
    let csv = Results::csv_path(&dir.join("parts"));
    let mut ctext = std::fs::read_to_string(&csv).unwrap();
    ctext.push_str("torn,line\n");
    std::fs::write(&csv, ctext).unwrap();

    // Without --resume the folder is refused, untouched.
    let refused = run(&renderer, &sweep, &options("parts", false, None));
    assert!(matches!(refused, Err(e) if e.is_user_error()));

    let second = run(&renderer, &sweep, &options("parts", true, None)).expect("resumes");
    assert_eq!((second.skipped_present, second.measured), (2, 4));
    let rows = read_rows(&dir.join("parts")).unwrap();
    let got = keys(&rows);
    let unique: BTreeSet<String> = got.iter().cloned().collect();
    assert_eq!(got.len(), unique.len(), "no duplicate keys: {got:?}");
    assert_eq!(unique, expected);
    // The CSV was rebuilt from the JSONL: header plus one line per row.
    let csv_lines: Vec<String> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(csv_lines.len(), 1 + 6);
    assert!(csv_lines.iter().all(|l| !l.starts_with("torn")));
    // A resume with nothing left measures nothing.
    let third = run(&renderer, &sweep, &options("parts", true, None)).expect("resumes");
    assert_eq!((third.skipped_present, third.measured), (6, 0));

    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("parts/meta.json")).unwrap())
            .unwrap();
    assert_eq!(meta["validation"], serde_json::Value::Bool(true));
    // Two earlier runs wrote meta.json; the refused one left it untouched.
    assert_eq!(meta["previous_runs"].as_array().map(Vec::len), Some(2));
    assert_eq!(meta["commit"], asperity::bench::BUILD_COMMIT);
    assert!(meta["device"].as_str().is_some_and(|c| !c.is_empty()));

    // claims.md: an entry for every claim, each with a number or an honest
    // 'not measured'.
    let md = claims::markdown(&claims::evaluate(&rows), &sweep);
    for c in claims::CLAIMS {
        let head = format!("\n## {} (", c.id);
        let at = md
            .find(&head)
            .unwrap_or_else(|| panic!("no entry for {}", c.id));
        let body = &md[at + head.len()..];
        let body = &body[..body.find("\n## ").unwrap_or(body.len())];
        let verdict = body.split("**Verdict: ").nth(1).expect("a verdict");
        let has_number = verdict.chars().any(|ch| ch.is_ascii_digit());
        assert!(
            has_number || verdict.contains("not measured"),
            "{}: neither a number nor 'not measured': {verdict}",
            c.id
        );
        for t in c.needs {
            if technique::find(t).is_none() {
                assert!(
                    verdict.contains(&format!("not measured: technique {t}"))
                        || verdict.contains("not measured: technique"),
                    "{}: {verdict}",
                    c.id
                );
            }
        }
    }
    // With vertex-lit absent from these rows, its claims say so honestly.
    assert!(
        md.contains("not measured: no scene view of this sweep has both vertex-lit and pixel-lit")
    );
    // normal vs pixel-lit ran: its cost claim carries a ratio.
    let normal = claims::evaluate(&rows)
        .into_iter()
        .find(|e| e.claim.id == "normal-cheap")
        .unwrap();
    assert_ne!(
        normal.finding.verdict,
        claims::Verdict::NotMeasured,
        "{}",
        normal.finding.evidence
    );
    support::assert_clean(&ctx);
}

#[test]
fn every_claim_quotes_the_digest() {
    let digest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/seed/DIGEST.md");
    let squash = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    let ids: BTreeSet<&str> = claims::CLAIMS.iter().map(|c| c.id).collect();
    assert_eq!(ids.len(), claims::CLAIMS.len(), "claim ids are unique");
    // 25 claims: every method's cost, artifact and capability statement.
    assert_eq!(claims::CLAIMS.len(), 25);
    match std::fs::read_to_string(&digest) {
        Ok(text) => {
            let text = squash(&text);
            for c in claims::CLAIMS {
                assert!(
                    text.contains(&squash(c.quote)),
                    "{}: quote not in the digest: {}",
                    c.id,
                    c.quote
                );
            }
        }
        Err(_) => eprintln!("{} not present; quotes unchecked", digest.display()),
    }
}

fn row(scene: &str, technique: &str, preset: Option<&str>, cost: f64, error: f64) -> Row {
    Row {
        key: format!(
            "{scene}/{technique}/{}/{cost}/{error}",
            preset.unwrap_or("default")
        ),
        preset: preset.map(String::from),
        ..support::bench::hand_row(scene, technique, cost, error)
    }
}

#[test]
fn frontier_of_hand_made_rows_never_holds_a_dominated_row() {
    let rows = vec![
        row("s", "a", None, 1.0, 0.30),
        row("s", "b", None, 2.0, 0.10),
        row("s", "c", None, 4.0, 0.05),
        // Dominated in both cost and error by b.
        row("s", "d", None, 2.5, 0.20),
        // A preset dominated by b: 1.5x b's cost at a worse error.
        row("s", "pom", Some("pom-fixed-48"), 3.0, 0.12),
        // Same cost as a, worse error: dominated.
        row("s", "e", None, 1.0, 0.40),
        // Another scene view: its own frontier.
        row("t", "d", None, 2.5, 0.20),
    ];
    let g = groups(&rows);
    assert_eq!(g.len(), 2);
    let (_, s_rows) = g.iter().find(|(k, _)| k.scene == "s").unwrap();
    let f: Vec<&str> = frontier_rows(s_rows)
        .iter()
        .map(|r| r.technique.as_str())
        .collect();
    assert_eq!(f, vec!["a", "b", "c"]);
    let (_, t_rows) = g.iter().find(|(k, _)| k.scene == "t").unwrap();
    assert_eq!(frontier_rows(t_rows).len(), 1);

    let sweep = support::bench::hand_sweep();
    let md = frontier_markdown(&sweep, &rows);
    // The preset row: cost 3.0 against b's 2.0 at b's better error, and
    // 0.02 above the best error at its cost (b's 0.10).
    assert!(
        md.contains("| pom-fixed-48 | pom | 3.000 | 0.12000 | no | 1.50 | 0.02000 |"),
        "{md}"
    );
    let s_section = &md[md.find("## s,").unwrap()..md.find("## t,").unwrap()];
    assert!(
        !s_section.contains("| d | default"),
        "dominated row listed: {md}"
    );
    assert!(
        !s_section.contains("| e | default"),
        "dominated row listed: {md}"
    );
    assert!(s_section.contains("6 configurations, 3 on the frontier."));
}

/// A row that drew nothing the truth drew (0 compared pixels) has no error
/// to rank: the frontier, the plots' groups and the claims leave it out,
/// and `frontier.md` lists it as such. Here it is the cheapest row with a
/// perfect error, so counting it would put it alone on the frontier.
#[test]
fn a_row_with_nothing_compared_is_marked_and_left_out_of_frontier_and_claims() {
    let compared = |mut r: Row| {
        r.compared_pixels = Some(1000);
        r
    };
    let mut empty = row("s", "pom", None, 0.5, 0.0);
    empty.compared_pixels = Some(0);
    empty.uv_p99_texels = None;
    let rows = vec![
        compared(row("s", "normal", None, 1.0, 0.30)),
        compared(row("s", "parallax", None, 1.2, 0.20)),
        empty.clone(),
        // The same view again for the cost claim: a parallax row 100x
        // normal's cost would make the median ratio 50.6 if it counted.
        {
            let mut r = row("u", "parallax", None, 100.0, 0.0);
            r.compared_pixels = Some(0);
            r
        },
        compared(row("u", "normal", None, 1.0, 0.30)),
    ];
    assert!(empty.nothing_compared() && !rows[0].nothing_compared());
    let g = groups(&rows);
    let (_, s_rows) = g.iter().find(|(k, _)| k.scene == "s").unwrap();
    assert_eq!(s_rows.len(), 2, "the empty row is not in its view's group");
    let f: Vec<&str> = frontier_rows(s_rows)
        .iter()
        .map(|r| r.technique.as_str())
        .collect();
    assert_eq!(f, vec!["normal", "parallax"]);

    let sweep = support::bench::hand_sweep();
    let md = frontier_markdown(&sweep, &rows);
    let listed = &md[md
        .find("## Nothing compared")
        .expect("a nothing-compared section")..];
    assert!(listed.contains(&format!("- `{}`", empty.key)), "{md}");
    assert!(md.contains("2 configurations, 2 on the frontier."), "{md}");

    let found = claims::evaluate(&rows);
    let cheap = found
        .iter()
        .find(|e| e.claim.id == "parallax-cheap")
        .expect("the parallax-cheap claim");
    assert_eq!(
        cheap.finding.evidence,
        "cost parallax/normal = 1.200 (median of 1 scene views, range 1.200–1.200); threshold 1.5"
    );
}

#[test]
fn sweep_file_rules_unknown_techniques_grids_presets_and_the_quick_cap() {
    let bricks = support::scene_path("bricks-plane");
    let scenes = format!(
        "[[scenes]]\npath = \"{}\"\nelevations = [45]\n",
        bricks.display()
    );
    // Top-level keys first, then tables (TOML's order).
    let load_with = |top: &str, tables: &str, quick: bool| {
        let size = if top.contains("image_sizes") {
            ""
        } else {
            "image_sizes = [[32, 32]]"
        };
        Sweep::load_str(
            &format!("{size}\n{top}\n{scenes}\n{tables}"),
            Path::new("t.toml"),
            quick,
        )
    };
    let load = |top: &str, quick: bool| load_with(top, "", quick);

    let e = load("techniques = [\"no-such-technique\"]", false).unwrap_err();
    assert_eq!(e.0, "techniques");
    assert!(
        e.1.contains("'no-such-technique' is not a registered technique"),
        "{}",
        e.1
    );
    let q = load("techniques = [\"no-such-technique\", \"normal\"]", true).expect("quick skips");
    assert_eq!(q.configs.len(), 1);
    assert!(q.notes.iter().any(|n| n.contains("no-such-technique")));

    // A grid and a preset for a technique not registered: noted, not run.
    let s = load_with(
        "techniques = [\"normal\"]",
        "[grid.not-yet]\nsteps = [1, 2]\n[[presets]]\nname = \"p\"\ntechnique = \"not-yet\"\n",
        false,
    )
    .expect("loads");
    assert_eq!(s.configs.len(), 1);
    assert!(
        s.notes
            .iter()
            .any(|n| n.contains("not measured: technique not-yet not implemented")),
        "{:?}",
        s.notes
    );

    // A tunable a registered technique does not have: an error naming it.
    if let Some(t) = technique::REGISTRY.iter().find(|t| t.params.is_empty()) {
        let e = load_with("", &format!("[grid.{}]\nbogus = [1]", t.name), false).unwrap_err();
        assert_eq!(e.0, format!("grid.{}.bogus", t.name));
    }
    assert_eq!(
        load("image_sizes = [[0, 5]]", false).unwrap_err().0,
        "image_sizes[0]"
    );
    assert_eq!(
        load("timed_frames = 0", false).unwrap_err().0,
        "timed_frames"
    );

    // The shipped sweep: keys unique, the quick variant within its cap and
    // at 256x256, every registered technique in the full one.
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sweeps/tradeoff.toml");
    let full = Sweep::load(&shipped, false).expect("tradeoff.toml loads");
    let quick = Sweep::load(&shipped, true).expect("tradeoff.toml --quick loads");
    use asperity::bench::sweep::Study;
    // The cap thins the main and size studies; the crossover's candidates
    // are never thinned and have a cap of their own; the claims study's few
    // configurations are never thinned either.
    let (crossing, rest): (Vec<_>, Vec<_>) = quick
        .configs
        .iter()
        .filter(|c| c.study != Study::Claims)
        .partition(|c| c.study == Study::Crossover);
    assert_eq!(
        quick
            .configs
            .iter()
            .filter(|c| c.study == Study::Claims)
            .count(),
        26
    );
    assert!(rest.len() <= QUICK_MAX_CONFIGS, "{}", rest.len());
    assert!(!crossing.is_empty() && crossing.len() <= QUICK_MAX_CONFIGS);
    assert!(
        rest.iter()
            .all(|c| c.study.eq(&Study::Size) || c.size == [256, 256])
    );
    // The full crossover: 3 scenes x 5 coverages, each with every candidate.
    let plan = full
        .crossover
        .as_ref()
        .expect("tradeoff.toml has [crossover]");
    assert_eq!(plan.scenes.len(), 3);
    assert!(plan.scenes.iter().all(|s| s.views.len() == 5));
    for s in &plan.scenes {
        for v in &s.views {
            // Each frame puts the object's long side within a pixel of the
            // coverage asked for.
            assert!(
                (v.extent_px - v.coverage as f64).abs() <= 1.0,
                "{} at {}: {:?}",
                s.name,
                v.coverage,
                v
            );
        }
    }
    let unique: BTreeSet<&str> = full.configs.iter().map(|c| c.key.as_str()).collect();
    assert_eq!(unique.len(), full.configs.len());
    for t in technique::REGISTRY {
        assert!(
            full.configs.iter().any(|c| c.technique == t.name),
            "{} missing",
            t.name
        );
    }
    // 14 scene views at 512x512 (6 + 6 elevations, the sphere and the
    // glTF box) per technique at its defaults.
    let normal_main = full
        .configs
        .iter()
        .filter(|c| {
            c.technique == "normal"
                && c.size == [512, 512]
                && c.study == asperity::bench::sweep::Study::Main
        })
        .count();
    assert_eq!(normal_main, 14);
    // The box skips the presets a mesh base refuses.
    assert!(full.configs.iter().any(|c| c.scene == "gltf-box"));
    assert!(
        !full
            .configs
            .iter()
            .any(|c| c.scene == "gltf-box"
                && c.preset.as_deref().is_some_and(|p| p.contains("error")))
    );
}

#[test]
fn timestamps_lie_inside_the_wall_time_and_bytes_are_reported() {
    let ctx = support::context();
    let renderer = Renderer::new(ctx.clone(), support::shaders());
    let mut checked = Vec::new();
    for t in ["normal", "tess-displacement"] {
        if technique::find(t).is_none() {
            continue;
        }
        let scene = asperity::scene::desc::SceneDesc::load(
            &support::scene_path("bricks-plane"),
            &[format!("technique=\"{t}\""), "image.size=[512,512]".into()],
            &technique::Catalog,
        )
        .unwrap();
        let out = renderer
            .render(
                &scene,
                &RenderOptions {
                    analysis: false,
                    timed_frames: 9,
                    ..Default::default()
                },
            )
            .unwrap();
        let gpu = out.timing.median_gpu_ms().unwrap();
        let wall = out.timing.median_wall_ms().unwrap();
        eprintln!("{t}: timestamps {gpu:.3} ms, wall {wall:.3} ms");
        // Not a timing threshold: the timestamp interval of a frame lies
        // inside the submit-to-fence interval of the same frame, however
        // busy the machine is (load only widens the gap between them). The
        // slack covers the two clocks' resolution.
        assert_eq!(out.timing.gpu_ms.len(), 9, "{t}");
        assert_eq!(out.timing.wall_ms.len(), 9, "{t}");
        for (i, (g, w)) in out
            .timing
            .gpu_ms
            .iter()
            .zip(&out.timing.wall_ms)
            .enumerate()
        {
            assert!(
                *g > 0.0 && *g <= w + 0.05,
                "{t} frame {i}: timestamps {g:.3} ms outside the submit-to-fence {w:.3} ms"
            );
        }
        // The process's CPU time per frame: one per timed frame, each
        // positive; on lavapipe at most every rasteriser thread plus the
        // recording thread busy for the whole wall time.
        let cpu = out.timing.median_cpu_ms().expect("process CPU clock");
        assert_eq!(out.timing.cpu_ms.len(), 9, "{t}");
        assert!(
            out.timing.cpu_ms.iter().all(|c| *c > 0.0),
            "{t}: {:?}",
            out.timing.cpu_ms
        );
        if ctx.info().is_lavapipe {
            let threads: f64 = std::env::var("LP_NUM_THREADS")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(16.0);
            assert!(
                cpu <= (threads + 1.0) * wall * 1.1 + 1.0,
                "{t}: process CPU {cpu:.3} ms in {wall:.3} ms of wall with {threads} threads"
            );
        }
        eprintln!("{t}: process CPU {cpu:.3} ms");
        checked.push(t);
        if t == "normal" {
            // RG16 normal map derived at 256x256: 4 bytes a texel; the
            // height map stays on the CPU (only the normal map samples it).
            let n = out
                .plan
                .uploads
                .iter()
                .find(|u| u.item == "bricks-normal")
                .expect("normal map upload");
            assert_eq!(n.bytes, 256 * 256 * 4);
            assert!(!out.plan.uploads.iter().any(|u| u.item == "bricks-height"));
            let geometry: u64 = out
                .plan
                .uploads
                .iter()
                .filter(|u| u.item.ends_with("-vertices") || u.item.ends_with("-indices"))
                .map(|u| u.bytes)
                .sum();
            // One plane quad: 4 vertices, 6 indices.
            assert_eq!(
                geometry,
                4 * asperity::scene::mesh::Vertex::STRIDE as u64 + 6 * 4
            );
        }
    }
    assert!(checked.contains(&"normal"));
    support::assert_clean(&ctx);
}

/// A lost device mid-sweep: `ASPERITY_FAULT=device_lost@pass=N` kills a CLI
/// sweep mid-way with one line naming the configuration and the last pass;
/// the rows measured before it stay, and `--resume` (a fresh process, as
/// after a real loss) measures exactly the rest.
#[test]
fn a_sweep_killed_by_device_loss_resumes_to_the_uninterrupted_keys() {
    let dir = support::scratch("bench-device-lost");
    let sweep_path = small_sweep(&dir);
    let sweep = Sweep::load(&sweep_path, false).expect("sweep loads");
    let total = sweep.configs.len();
    // Submissions per configuration, counted on an uninterrupted run.
    let ctx = support::context();
    let renderer = Renderer::new(ctx.clone(), support::shaders());
    let before = ctx.submissions();
    let options = |out: &str, resume: bool| BenchOptions {
        out: dir.join(out),
        resume,
        limit: None,
        truth_cache: Some(dir.join("cache")),
        progress: None,
        no_report: true,
        source_dir: None,
        shard: None,
    };
    let whole = run(&renderer, &sweep, &options("whole", false)).expect("runs");
    assert_eq!(whole.measured, total);
    let per_config = (ctx.submissions() - before) / total as u64;
    assert!(per_config >= 2, "{per_config} submissions a configuration");
    let expected: BTreeSet<String> = keys(&read_rows(&dir.join("whole")).unwrap())
        .into_iter()
        .collect();
    support::assert_clean(&ctx);

    // The fault lands inside the third configuration (the CLI's context
    // makes the same submissions: validation does not change them).
    let at = 2 * per_config + per_config / 2 + 1;
    let out = dir.join("lost");
    let cli = |fault: Option<u64>, resume: bool| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_asperity"));
        c.arg("bench")
            .arg(&sweep_path)
            .arg("--output")
            .arg(&out)
            .arg("--validation");
        if resume {
            c.arg("--resume");
        }
        match fault {
            Some(n) => c.env("ASPERITY_FAULT", format!("device_lost@pass={n}")),
            None => c.env_remove("ASPERITY_FAULT"),
        };
        c.output().expect("runs asperity")
    };
    let lost = cli(Some(at), false);
    let stderr = String::from_utf8_lossy(&lost.stderr);
    assert!(!lost.status.success(), "the sweep survived the fault");
    assert!(
        stderr.contains("ERROR_DEVICE_LOST") && stderr.contains("injected by ASPERITY_FAULT"),
        "{stderr}"
    );
    assert!(
        stderr.contains("last pass recorded: '"),
        "no pass named: {stderr}"
    );
    // One line, the cause not repeated.
    assert_eq!(stderr.matches("ERROR_DEVICE_LOST").count(), 1, "{stderr}");
    let kept = read_rows(&out).unwrap();
    assert_eq!(kept.len(), 2, "rows before the fault: {:?}", keys(&kept));
    // The killed configuration is named, and is not among the kept rows.
    let line = stderr
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("no error line: {stderr}"));
    let killed: Vec<&String> = expected
        .iter()
        .filter(|k| line.starts_with(&format!("error: {k}: ")))
        .collect();
    assert_eq!(killed.len(), 1, "{line}");
    assert!(!keys(&kept).contains(killed[0]));

    let resumed = cli(None, true);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let rows = read_rows(&out).unwrap();
    let got = keys(&rows);
    let unique: BTreeSet<String> = got.iter().cloned().collect();
    assert_eq!(got.len(), unique.len(), "no duplicate keys: {got:?}");
    assert_eq!(unique, expected);
}

/// A one-configuration sweep (16x16, one technique), fast through the binary.
fn tiny_sweep(dir: &Path) -> PathBuf {
    support::bench::sweep_file(dir, "tiny", 1, 16, &["normal"], &[("bricks-plane", &[60])])
}

fn bench_cmd(sweep: &Path, out: &Path, cache: &Path) -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_asperity"));
    c.env("LP_NUM_THREADS", "2")
        .env("ASPERITY_CACHE_DIR", cache)
        .arg("bench")
        .arg(sweep)
        .arg("-o")
        .arg(out);
    c
}

/// A sweep refused because process `pid` holds its folder's lock: exit
/// code 2 and one line naming the holder.
fn refused_as_held(run: &std::process::Output, pid: u32) {
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains(&format!("held by process {pid}")),
        "{stderr}"
    );
}

/// The keys of results.jsonl, and the data rows of results.csv.
fn result_files(out: &Path) -> (Vec<String>, usize) {
    let jsonl = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    let keys = jsonl
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str::<Row>(l).expect("a row").key)
        .collect();
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    (keys, csv.lines().count() - 1)
}

#[test]
fn second_concurrent_sweep_in_one_folder_refuses_naming_the_holder() {
    let dir = support::scratch("bench-lock");
    let sweep = tiny_sweep(&dir);
    let out = dir.join("out");
    let cache = dir.join("cache");
    let lock = out.join(asperity::io::LOCK_FILE);
    let mut first = bench_cmd(&sweep, &out, &cache)
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let waited = std::time::Instant::now();
    while !lock.exists() {
        assert!(waited.elapsed().as_secs() < 10, "no lock file");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let start = std::time::Instant::now();
    let second = bench_cmd(&sweep, &out, &cache).output().unwrap();
    refused_as_held(&second, first.id());
    assert!(start.elapsed().as_secs() < 5, "{:?}", start.elapsed());
    assert!(first.wait().unwrap().success());
    assert!(!lock.exists(), "the lock outlives its sweep");
    let resumed = bench_cmd(&sweep, &out, &cache)
        .arg("--resume")
        .output()
        .unwrap();
    assert!(resumed.status.success(), "{resumed:?}");
    let (keys, csv_rows) = result_files(&out);
    let mut unique = keys.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(keys.len(), 1, "{keys:?}");
    assert_eq!(unique.len(), keys.len(), "duplicate keys: {keys:?}");
    assert_eq!(csv_rows, keys.len());
}

/// What build.rs records for this checkout: HEAD, `-dirty` where the files
/// the build reads (its `BUILD_INPUTS`) differ from it; `None` outside a
/// git checkout.
fn checkout_commit() -> Option<String> {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let head = git(&["rev-parse", "HEAD"])?;
    let status = git(&[
        "status",
        "--porcelain",
        "--untracked-files=no",
        "--",
        "src",
        "glsl",
        "build.rs",
        "Cargo.toml",
        "Cargo.lock",
    ])?;
    Some(if status.is_empty() {
        head
    } else {
        format!("{head}-dirty")
    })
}

/// A binary run where no git and no checkout can be found (no `PATH`, a
/// scratch folder as its working directory) still records the commit it
/// was built from: build.rs's, which is this checkout's.
#[test]
fn a_sweep_run_away_from_its_checkout_records_the_commit_it_was_built_from() {
    let built = asperity::bench::BUILD_COMMIT;
    match checkout_commit() {
        Some(expected) => assert_eq!(built, expected),
        None => assert!(!built.is_empty(), "an empty build commit"),
    }
    let dir = support::scratch("bench-commit");
    let sweep = tiny_sweep(&dir);
    let out = dir.join("out");
    let run = bench_cmd(&sweep, &out, &dir.join("cache"))
        .env("PATH", "")
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(run.status.success(), "{run:?}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["commit"], built);
}

#[test]
fn stale_sweep_lock_of_a_dead_process_is_taken_over() {
    let dir = support::scratch("bench-stale-lock");
    let sweep = tiny_sweep(&dir);
    let out = dir.join("out");
    let cache = dir.join("cache");
    std::fs::create_dir_all(&out).unwrap();
    let lock = out.join(asperity::io::LOCK_FILE);
    // A live holder first: refused, and its lock is left alone.
    let mut holder = std::process::Command::new("sleep")
        .arg("30")
        .spawn()
        .unwrap();
    std::fs::write(&lock, format!("{}\n", holder.id())).unwrap();
    let refused = bench_cmd(&sweep, &out, &cache).output().unwrap();
    refused_as_held(&refused, holder.id());
    assert_eq!(
        std::fs::read_to_string(&lock).unwrap(),
        format!("{}\n", holder.id())
    );
    assert!(!out.join("results.jsonl").exists());
    // Then the holder dies: its lock is stale and the sweep runs.
    holder.kill().unwrap();
    holder.wait().unwrap();
    let run = bench_cmd(&sweep, &out, &cache).output().unwrap();
    assert!(run.status.success(), "{run:?}");
    assert!(!lock.exists());
    let (keys, csv_rows) = result_files(&out);
    assert_eq!((keys.len(), csv_rows), (1, 1));
}

#[test]
fn resume_reports_the_lines_it_drops_and_keeps_them_beside_the_results() {
    let dir = support::scratch("bench-dropped");
    let sweep = tiny_sweep(&dir);
    let out = dir.join("out");
    let cache = dir.join("cache");
    let first = bench_cmd(&sweep, &out, &cache).output().unwrap();
    assert!(first.status.success(), "{first:?}");
    let jsonl = out.join("results.jsonl");
    let good = std::fs::read_to_string(&jsonl).unwrap();
    assert_eq!(good.lines().count(), 1, "{good}");
    // A damaged line, a duplicate of the row, and a torn last line.
    let damaged = "not a row\n";
    let torn = "{\"key\":\"torn";
    std::fs::write(&jsonl, format!("{good}{damaged}{good}{torn}")).unwrap();
    let resume = || {
        bench_cmd(&sweep, &out, &cache)
            .arg("--resume")
            .output()
            .unwrap()
    };
    let resumed = resume();
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{stderr}");
    let side = out.join("results.dropped-1.jsonl");
    let said = |n: &str, reason: &str| {
        format!(
            "bench: resume: {n} of {} dropped ({reason}); kept in {}",
            jsonl.display(),
            side.display()
        )
    };
    let lines: Vec<&str> = stderr.lines().collect();
    for expected in [
        said("2 lines", "not a result row (torn or damaged)"),
        said("1 line", "a duplicate key of an earlier row"),
    ] {
        assert!(lines.contains(&expected.as_str()), "{expected}\n{stderr}");
    }
    assert_eq!(
        std::fs::read_to_string(&side).unwrap(),
        format!("{damaged}{good}{torn}\n")
    );
    assert_eq!(std::fs::read_to_string(&jsonl).unwrap(), good);
    assert_eq!(result_files(&out), (keys_of(&good), 1));
    // Damaged again: a new side file, the earlier one untouched.
    std::fs::write(&jsonl, format!("{good}{damaged}")).unwrap();
    let again = resume();
    assert!(again.status.success(), "{again:?}");
    assert_eq!(
        std::fs::read_to_string(out.join("results.dropped-2.jsonl")).unwrap(),
        damaged
    );
    assert_eq!(
        std::fs::read_to_string(&side).unwrap(),
        format!("{damaged}{good}{torn}\n")
    );
    // Nothing dropped: nothing said, no side file.
    let clean = resume();
    assert!(clean.status.success(), "{clean:?}");
    assert!(!String::from_utf8_lossy(&clean.stderr).contains("bench: resume:"));
    assert!(!out.join("results.dropped-3.jsonl").exists());
}

/// The keys of JSONL text.
fn keys_of(jsonl: &str) -> Vec<String> {
    jsonl
        .lines()
        .map(|l| serde_json::from_str::<Row>(l).expect("a row").key)
        .collect()
}

#[test]
fn a_binary_results_file_is_refused_in_one_line_and_left_as_it_is() {
    let dir = support::scratch("bench-binary");
    let sweep = tiny_sweep(&dir);
    let out = dir.join("out");
    let cache = dir.join("cache");
    std::fs::create_dir_all(&out).unwrap();
    let jsonl = out.join("results.jsonl");
    let bytes: Vec<u8> = (0..=255u8).cycle().take(4096).collect();
    std::fs::write(&jsonl, &bytes).unwrap();
    for resume in [true, false] {
        let mut c = bench_cmd(&sweep, &out, &cache);
        if resume {
            c.arg("--resume");
        }
        let refused = c.output().unwrap();
        let stderr = String::from_utf8_lossy(&refused.stderr);
        assert_eq!(refused.status.code(), Some(2), "{stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert!(stderr.contains("not UTF-8 text"), "{stderr}");
        assert!(stderr.contains("left as it is"), "{stderr}");
        assert_eq!(std::fs::read(&jsonl).unwrap(), bytes, "resume {resume}");
        assert!(!out.join("results.dropped-1.jsonl").exists());
    }
}

fn crossover_sweep(crossover: &str) -> String {
    format!(
        r#"
name = "xo"
timed_frames = 3
image_sizes = [[16, 16]]
techniques = ["normal"]

[[scenes]]
path = "{bricks}"
elevations = [60]

[[presets]]
name = "pom-fixed-48"
technique = "pom"
params = {{ min_layers = 48, max_layers = 48 }}

[crossover]
{crossover}
"#,
        bricks = support::scene_path("bricks-plane").display()
    )
    .replace(
        "BRICKS",
        &support::scene_path("bricks-plane").display().to_string(),
    )
}

#[test]
fn a_crossover_section_is_checked_in_one_line_naming_its_key() {
    let dir = support::scratch("bench-crossover-rules");
    let load = |body: &str| {
        let text = crossover_sweep(body);
        Sweep::load_str(&text, &dir.join("xo.toml"), false).map(|_| ())
    };
    let good = "scenes = [{ path = \"BRICKS\", elevation = 30 }]\ncoverages = [32]\nbudgets_px = [1.0]\npresets = [\"pom-fixed-48\"]";
    load(good).expect("a good section loads");
    // A scene's skip_presets must name presets.
    let text = crossover_sweep(good).replace(
        "elevations = [60]",
        "elevations = [60]\nskip_presets = [\"nope\"]",
    );
    let (k, _) = Sweep::load_str(&text, &dir.join("xo.toml"), false).unwrap_err();
    assert_eq!(k, "scenes[0].skip_presets[0]");
    // An imported mesh's extent comes from its vertices: the frame puts the
    // box's long side at the coverage asked for.
    let gltf = good.replace(
        "{ path = \"BRICKS\", elevation = 30 }",
        &format!(
            "{{ path = \"{}\" }}",
            support::scene_path("gltf-box").display()
        ),
    );
    let sweep = Sweep::load_str(&crossover_sweep(&gltf), &dir.join("xo.toml"), false)
        .expect("a glTF crossover loads");
    let v = &sweep.crossover.unwrap().scenes[0].views[0];
    assert!((v.extent_px - 32.0).abs() <= 1.0, "{v:?}");
    assert!(v.size[0] > 32, "the box does not fill its frame: {v:?}");
    let cases = [
        (good.replace("[32]", "[4]"), "crossover.coverages[0]"),
        (good.replace("[1.0]", "[0.0]"), "crossover.budgets_px[0]"),
        (good.replace("[1.0]", "[]"), "crossover.budgets_px"),
        (
            good.replace("pom-fixed-48", "no-such-preset"),
            "crossover.presets[0]",
        ),
        (
            format!("{good}\n[crossover.grid.vertex-lit]\n"),
            "crossover.grid.vertex-lit",
        ),
        (
            good.replace("elevation = 30", "elevation = 95"),
            "crossover.scenes[0].elevation",
        ),
        (
            format!("{good}\n[crossover.grid.pom]\nmax_layers = [0]"),
            "crossover.grid.pom.max_layers",
        ),
        (good.replace("presets", "no_such_key"), "crossover"),
    ];
    for (body, key) in cases {
        let (k, message) = load(&body).expect_err(&body);
        assert!(
            k.starts_with(key),
            "{body}: key {k} (expected {key}): {message}"
        );
        assert!(!message.contains('\n'), "{message}");
    }
}

/// The family of a registered technique, restated by name for this test:
/// the search must agree with an independent brute force.
fn family_by_name(t: &str) -> &'static str {
    match t {
        "tess-displacement" | "mesh-displacement" => "displacement",
        _ => "per-pixel",
    }
}

#[test]
fn crossover_finds_each_familys_cheapest_within_budget_and_writes_both_outputs() {
    let dir = support::scratch("bench-crossover");
    let body = "scenes = [{ path = \"BRICKS\", elevation = 30 }]\ncoverages = [24, 48]\nbudgets_px = [1.0, 0.5]\ncost = \"cpu_ms\"\npresets = [\"pom-fixed-48\"]\n[crossover.grid.tess-displacement]\nmode = [\"error\"]\nmax_error_px = [1.0, 0.5]\npatch_texels = [16.0]\n[crossover.grid.relief]\nlinear_steps = [10]\nmax_error_px = [0.5]";
    let path = dir.join("xo.toml");
    std::fs::write(&path, crossover_sweep(body)).unwrap();
    let sweep = Sweep::load(&path, false).expect("sweep loads");
    let plan = sweep.crossover.clone().expect("crossover expanded");
    let sizes: Vec<[u32; 2]> = plan.scenes[0].views.iter().map(|v| v.size).collect();
    // The plane at 30 degrees is wider than the frame: clipped to it, its
    // long side is the frame's.
    assert_eq!(sizes, vec![[24, 24], [48, 48]]);
    let ctx = support::context();
    let renderer = Renderer::new(ctx.clone(), support::shaders());
    let out = dir.join("out");
    let summary = run(
        &renderer,
        &sweep,
        &BenchOptions {
            out: out.clone(),
            resume: false,
            limit: None,
            truth_cache: Some(dir.join("cache")),
            progress: None,
            no_report: false,
            source_dir: None,
            shard: None,
        },
    )
    .expect("runs");
    // 1 main configuration, 2 coverages x 4 candidates.
    assert_eq!(summary.measured, 9);
    support::assert_clean(&ctx);
    let rows = read_rows(&out).unwrap();
    for r in &rows {
        // Every covered pixel is a superset of the compared ones.
        if let (Some(s), Some(u)) = (r.screen_p99_pixels, r.uv_p99_pixels) {
            assert!(s >= u, "{}: screen p99 {s} < compared p99 {u}", r.key);
        }
    }
    let md = std::fs::read_to_string(out.join("crossover.md")).expect("crossover.md");
    for budget in [1.0, 0.5] {
        for size in &sizes {
            for family in ["displacement", "per-pixel"] {
                let best = rows
                    .iter()
                    .filter(|r| {
                        r.study == "crossover"
                            && [r.width, r.height] == *size
                            && family_by_name(&r.technique) == family
                            && r.screen_p99_pixels.is_some_and(|e| e <= budget)
                    })
                    .min_by(|a, b| a.cpu_ms.unwrap().total_cmp(&b.cpu_ms.unwrap()));
                if let Some(b) = best {
                    let label = asperity::bench::report::label(b);
                    let heading = format!("## bricks-plane, budget {budget} px");
                    let section = md
                        .split("\n## ")
                        .find(|s| heading.ends_with(s.lines().next().unwrap()))
                        .unwrap_or_else(|| panic!("{heading} in crossover.md:\n{md}"));
                    let line = section
                        .lines()
                        .find(|l| l.starts_with(&format!("| {} px", size[0])))
                        .expect("a row per coverage");
                    assert!(
                        line.contains(&format!("{label} | {:.3}", b.cpu_ms.unwrap())),
                        "{family} at {size:?}, {budget} px: expected {label}; {line}"
                    );
                }
            }
        }
    }
    let png = std::fs::read(out.join("crossover__bricks-plane.png")).expect("the plot");
    assert_eq!(&png[1..4], b"PNG");
    let claims = std::fs::read_to_string(out.join("claims.md")).unwrap();
    assert!(claims.contains("## Crossover"), "{claims}");
    // The crossover's views stay out of the frontier.
    let frontier = std::fs::read_to_string(out.join("frontier.md")).unwrap();
    assert!(!frontier.contains("24x24"), "{frontier}");
}

/// The shipped sweep's `[[claims_study]]` views (assets/sweeps/tradeoff.toml),
/// their paths made absolute and their frames shrunk to `side`.
fn shipped_claims_study(side: u32) -> String {
    let sweeps = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sweeps");
    let text = std::fs::read_to_string(sweeps.join("tradeoff.toml")).unwrap();
    let table: toml::Table = text.parse().unwrap();
    let mut views = table["claims_study"].as_array().unwrap().clone();
    for v in &mut views {
        let t = v.as_table_mut().unwrap();
        let path = sweeps.join(t["path"].as_str().unwrap());
        t.insert("path".into(), path.display().to_string().into());
        t.insert(
            "size".into(),
            toml::Value::Array(vec![(side as i64).into(), (side as i64).into()]),
        );
    }
    let mut out = toml::Table::new();
    out.insert("claims_study".into(), toml::Value::Array(views));
    toml::to_string(&out).unwrap()
}

/// The claims the main grid cannot settle under the quick cap are measured
/// by the claims study (bump-lighting, emboss-shift, displacement-triangles,
/// displacement-authoring, bit-depth): each has a verdict and its figures,
/// claims rows record their rebuild time, an 8-bit variant
/// is measured against the 16-bit map's truth, and a claims view repeating a
/// main configuration is refused naming it.
#[test]
fn the_claims_study_gives_the_five_unmeasured_claims_their_figures() {
    let dir = support::scratch("bench-claims-study");
    let head = support::bench::sweep_text("claims", 2, 16, &["normal"], &[("bricks-plane", &[60])]);
    let path = dir.join("claims.toml");
    std::fs::write(&path, format!("{head}\n{}", shipped_claims_study(40))).unwrap();
    let sweep = Sweep::load(&path, true).expect("sweep loads");
    let study: Vec<_> = sweep
        .configs
        .iter()
        .filter(|c| c.study.word() == "claims")
        .collect();
    // bricks: emboss 3, bump, normal, tess 4 + texel, maxmip, cone-step,
    // vdm, tess in error mode; lambert and glossy: bump, normal; terrain: 4
    // techniques, each as authored and 8-bit.
    assert_eq!(study.len(), 10 + 4 + 2 + 2 + 8, "{:?}", sweep.notes);
    let ctx = support::context();
    let renderer = Renderer::new(ctx.clone(), support::shaders());
    let out = dir.join("out");
    run(
        &renderer,
        &sweep,
        &BenchOptions {
            out: out.clone(),
            resume: false,
            limit: None,
            truth_cache: None,
            progress: None,
            no_report: false,
            source_dir: None,
            shard: None,
        },
    )
    .expect("runs");
    support::assert_clean(&ctx);
    let rows = read_rows(&out).unwrap();
    let eight: Vec<&Row> = rows
        .iter()
        .filter(|r| r.params.ends_with("variant=8bit"))
        .collect();
    assert_eq!(eight.len(), 4);
    for r in &eight {
        // The 8-bit render's truth is the as-authored (16-bit) one: the same
        // truth key, a different render.
        let twin = rows
            .iter()
            .find(|o| {
                o.technique == r.technique
                    && o.params == "default"
                    && asperity::bench::record::truth_key_of(&o.key)
                        == asperity::bench::record::truth_key_of(&r.key)
            })
            .unwrap_or_else(|| panic!("a 16-bit twin of {}", r.key));
        assert_eq!(r.study, "claims");
        assert_ne!(r.key, twin.key);
    }
    // pom reads the relief it marches: its 8-bit render differs.
    let pom8 = eight.iter().find(|r| r.technique == "pom").unwrap();
    let pom16 = rows
        .iter()
        .find(|o| o.technique == "pom" && o.params == "default" && o.scene == "terrain")
        .unwrap();
    assert_ne!(pom8.flip_mean, pom16.flip_mean);

    let found = claims::evaluate(&rows);
    let md = std::fs::read_to_string(out.join("claims.md")).unwrap();
    for (id, figure) in [
        ("bump-lighting", "bricks-plane-glossy/"),
        ("emboss-shift", "2 texels "),
        ("displacement-triangles", "level 32: "),
        ("bit-depth", "from 8 ("),
        ("displacement-authoring", "vdm (default) "),
    ] {
        let e = found.iter().find(|e| e.claim.id == id).unwrap();
        assert_ne!(
            e.finding.verdict,
            claims::Verdict::NotMeasured,
            "{id}: {}",
            e.finding.evidence
        );
        assert!(
            e.finding.evidence.contains(figure),
            "{id}: {}",
            e.finding.evidence
        );
        assert!(
            e.finding.evidence.chars().any(|c| c.is_ascii_digit()),
            "{id}: {}",
            e.finding.evidence
        );
        assert!(md.contains(&e.finding.evidence), "{id} in claims.md");
    }
    // Every claims row times its rebuild: nothing for tess at its defaults,
    // a build for the cone map and the VDM table; no other study's row.
    for r in &rows {
        assert_eq!(r.rebuild_ms.is_some(), r.study == "claims", "{}", r.key);
    }
    let rebuild = |t: &str| {
        rows.iter()
            .find(|r| r.technique == t && r.params == "default" && r.scene == "bricks-plane")
            .and_then(|r| r.rebuild_ms)
            .unwrap()
    };
    assert_eq!(rebuild("tess-displacement"), 0.0);
    assert!(rebuild("cone-step") > 0.0 && rebuild("vdm") > 0.0);
    // The claims study's rows stay out of the frontier.
    let frontier = std::fs::read_to_string(out.join("frontier.md")).unwrap();
    assert!(!frontier.contains("40x40"), "{frontier}");

    // A claims view that repeats a main configuration is refused.
    let clash = format!(
        "{head}[[claims_study]]\npath = \"{}\"\nelevation = 60\nsize = [16, 16]\ngrid = {{ normal = {{}} }}\n",
        support::scene_path("bricks-plane").display()
    );
    let e = Sweep::load_str(&clash, Path::new("t.toml"), false).unwrap_err();
    assert_eq!(e.0, "claims_study[0].grid.normal");
    assert!(
        e.1.contains("also a main or size-study configuration"),
        "{}",
        e.1
    );
}
