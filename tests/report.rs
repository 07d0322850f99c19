//! `report.html` and `asperity report`: shards of a sweep run as separate
//! processes merge to exactly the unsharded run's keys and frontier; a
//! report rebuilt in place is the sweep's own; merges of different
//! commits, of overlapping folders and of several devices; and the page
//! opened in headless Chromium (one plot per view with a point per row,
//! the claims table, images that load, no external URL). Validation on.

mod support;

use asperity::bench::claims;
use asperity::bench::groups::groups;
use asperity::bench::record::{Row, image_names, read_rows};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Four views (three plane elevations and the sphere) x three techniques
/// at 32x32: 12 configurations, a few seconds on lavapipe.
fn sweep_file(dir: &Path) -> PathBuf {
    support::bench::sweep_file(
        dir,
        "shards",
        2,
        32,
        &["pixel-lit", "normal", "pom"],
        &[("bricks-plane", &[60, 30, 15]), ("cobble-sphere", &[])],
    )
}

fn asperity(cache: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_asperity"));
    c.env("ASPERITY_CACHE_DIR", cache).arg("--validation");
    c
}

fn ok(what: &str, o: Output) -> Output {
    assert!(
        o.status.success(),
        "{what}: {}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn bench(cache: &Path, sweep: &Path, out: &Path, shard: Option<&str>) {
    let mut c = asperity(cache);
    c.arg("bench").arg(sweep).arg("-o").arg(out);
    if let Some(s) = shard {
        c.args(["--shard", s]);
    }
    ok(&format!("bench {shard:?}"), c.output().expect("runs"));
}

fn report(cache: &Path, dirs: &[&Path], out: &Path, extra: &[&str]) -> Output {
    let mut c = asperity(cache);
    c.arg("report").args(dirs).arg("-o").arg(out).args(extra);
    c.output().expect("runs")
}

fn keys(dir: &Path) -> Vec<String> {
    read_rows(dir).unwrap().into_iter().map(|r| r.key).collect()
}

fn text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Per view heading of `frontier.md`, its "N configurations, M on the frontier." line.
fn view_counts(md: &str) -> Vec<(String, String)> {
    md.split("\n## ")
        .skip(1)
        .filter_map(|s| {
            let (head, body) = s.split_once('\n')?;
            let counts = body.lines().find(|l| l.contains("configurations"))?;
            Some((head.to_string(), counts.to_string()))
        })
        .collect()
}

/// `whole`'s rows split by the keys of each shard folder, each written as
/// a results folder with `whole`'s meta marked as that shard.
fn resplit(whole: &Path, shards: &[PathBuf], into: &Path) -> Vec<PathBuf> {
    let lines = text(&whole.join("results.jsonl"));
    let meta: serde_json::Value = serde_json::from_str(&text(&whole.join("meta.json"))).unwrap();
    shards
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let mine: BTreeSet<String> = keys(s).into_iter().collect();
            let dir = into.join(format!("part-{}", i + 1));
            std::fs::create_dir_all(&dir).unwrap();
            let kept: String = lines
                .lines()
                .filter(|l| mine.contains(&serde_json::from_str::<Row>(l).unwrap().key))
                .map(|l| format!("{l}\n"))
                .collect();
            std::fs::write(dir.join("results.jsonl"), kept).unwrap();
            let mut m = meta.clone();
            m["shard"] = format!("{}/{}", i + 1, shards.len()).into();
            std::fs::write(dir.join("meta.json"), m.to_string()).unwrap();
            dir
        })
        .collect()
}

#[test]
fn three_shards_merge_to_the_unsharded_keys_and_frontier() {
    let dir = support::scratch("report-shards");
    let cache = dir.join("cache");
    let sweep = sweep_file(&dir);
    let whole = dir.join("whole");
    bench(&cache, &sweep, &whole, None);
    let shards: Vec<PathBuf> = (1..=3).map(|k| dir.join(format!("shard-{k}"))).collect();
    for (k, s) in shards.iter().enumerate() {
        bench(&cache, &sweep, s, Some(&format!("{}/3", k + 1)));
    }
    let expected: BTreeSet<String> = keys(&whole).into_iter().collect();
    assert_eq!(expected.len(), 12, "4 views x 3 techniques");
    // Each view whole within one shard; 4 views dealt to 3 shards: 2, 1, 1.
    let view_of = |k: &str| asperity::bench::record::truth_key_of(k).to_string();
    let mut shard_of_view: BTreeMap<String, usize> = BTreeMap::new();
    let mut sizes = Vec::new();
    for (i, s) in shards.iter().enumerate() {
        let ks = keys(s);
        sizes.push(ks.len());
        for k in ks {
            let prev = shard_of_view.insert(view_of(&k), i);
            assert!(
                prev.is_none_or(|p| p == i),
                "view of {k} split across shards"
            );
        }
    }
    assert_eq!(sizes, vec![6, 3, 3]);

    let merged = dir.join("merged");
    let refs: Vec<&Path> = shards.iter().map(PathBuf::as_path).collect();
    let o = ok("report", report(&cache, &refs, &merged, &[]));
    assert!(String::from_utf8_lossy(&o.stdout).contains("report: 12 rows from 3 folders"));
    let got = keys(&merged);
    let unique: BTreeSet<String> = got.iter().cloned().collect();
    assert_eq!(got.len(), unique.len(), "no duplicate key: {got:?}");
    assert_eq!(unique, expected, "none missing, none extra");
    // The merged frontier has every view, with the unsharded counts of rows.
    let whole_md = text(&whole.join("frontier.md"));
    let counts = |md: &str| -> Vec<(String, String)> {
        view_counts(md)
            .into_iter()
            .map(|(h, c)| (h, c.split(',').next().unwrap_or("").to_string()))
            .collect()
    };
    assert_eq!(
        counts(&text(&merged.join("frontier.md"))),
        counts(&whole_md)
    );
    assert_eq!(counts(&whole_md).len(), 4);

    // Rebuilt in place without rendering: the sweep's own frontier and claims.
    let claims_md = text(&whole.join("claims.md"));
    std::fs::remove_file(whole.join("report.html")).unwrap();
    ok("report in place", report(&cache, &[&whole], &whole, &[]));
    assert_eq!(text(&whole.join("frontier.md")), whole_md);
    assert_eq!(text(&whole.join("claims.md")), claims_md);
    assert!(whole.join("report.html").is_file());

    // The same measurements, split as the shards split them and merged:
    // exactly the unsharded frontier and claims.
    let parts = resplit(&whole, &shards, &dir.join("resplit"));
    let refs: Vec<&Path> = parts.iter().map(PathBuf::as_path).collect();
    let remerged = dir.join("remerged");
    ok(
        "report of the re-split rows",
        report(&cache, &refs, &remerged, &[]),
    );
    assert_eq!(text(&remerged.join("frontier.md")), whole_md);
    assert_eq!(text(&remerged.join("claims.md")), claims_md);

    trimmed_copy_keeps_each_views_chosen_images_scaled(&cache, &whole, &dir, &whole_md);
}

/// `report --images chosen --image-size 16`: the same rows and frontier,
/// and images only for the row each view shows first (render, FLIP map,
/// truth), scaled to 16 pixels a side; the page links no missing file.
fn trimmed_copy_keeps_each_views_chosen_images_scaled(
    cache: &Path,
    whole: &Path,
    dir: &Path,
    whole_md: &str,
) {
    let trimmed = dir.join("trimmed");
    let args = ["--keep-images", "chosen", "--image-size", "16"];
    ok("trimmed report", report(cache, &[whole], &trimmed, &args));
    assert_eq!(text(&trimmed.join("frontier.md")), whole_md);
    let html = text(&trimmed.join("report.html"));
    let rows = read_rows(&trimmed).unwrap();
    let chosen = asperity::bench::html::chosen_keys(&rows);
    assert_eq!(chosen.len(), 4, "one chosen row per view: {chosen:?}");
    let mut kept = 0;
    for r in &rows {
        let (render, flip, truth) = image_names(&r.key);
        let has = trimmed.join(&render).is_file();
        assert_eq!(has, chosen.contains(&r.key), "{}", r.key);
        assert_eq!(trimmed.join(&flip).is_file(), has, "{}", r.key);
        if has {
            kept += 1;
            for p in [&render, &flip, &truth] {
                let full = image::open(whole.join(p)).unwrap();
                let img = image::open(trimmed.join(p)).unwrap();
                assert_eq!(
                    (full.width(), img.width(), img.height()),
                    (32, 16, 16),
                    "{p}"
                );
            }
        }
    }
    assert_eq!(kept, 4);
    for l in links(&html) {
        assert!(l.starts_with('#') || trimmed.join(&l).is_file(), "link {l}");
    }
    let in_place = report(cache, &[whole], whole, &args);
    assert_eq!(in_place.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&in_place.stderr).contains("name another folder with -o"));
    let bad = report(
        cache,
        &[whole],
        &dir.join("bad"),
        &["--keep-images", "some"],
    );
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("all, frontier, chosen, none"));
}

#[test]
fn merges_refuse_other_commits_and_overlaps_and_keep_devices_apart() {
    let dir = support::scratch("report-refusals");
    let cache = dir.join("cache");
    let sweep = sweep_file(&dir);
    let a = dir.join("a");
    bench(&cache, &sweep, &a, Some("1/3"));
    let b = dir.join("b");
    bench(&cache, &sweep, &b, Some("2/3"));

    // A shard of another commit: refused in one line naming the flag.
    let b2 = dir.join("b-other-commit");
    std::fs::create_dir_all(&b2).unwrap();
    std::fs::copy(b.join("results.jsonl"), b2.join("results.jsonl")).unwrap();
    let mut meta: serde_json::Value = serde_json::from_str(&text(&b.join("meta.json"))).unwrap();
    meta["commit"] = "0000000000000000000000000000000000000000".into();
    std::fs::write(b2.join("meta.json"), meta.to_string()).unwrap();
    let out = dir.join("mixed");
    let o = report(&cache, &[&a, &b2], &out, &[]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("commit 0000000000000000000000000000000000000000")
            && err.contains("--allow-mixed"),
        "{err}"
    );
    let o = ok(
        "allow mixed",
        report(&cache, &[&a, &b2], &out, &["--allow-mixed"]),
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("merged despite"));
    // The note names the missing shard.
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("shard(s) 3/3 not among the merged folders")
    );

    // The same folder twice: a key measured twice on one device.
    let o = report(&cache, &[&a, &a], &dir.join("twice"), &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("(same device)"));
    // Merging into an input folder is refused.
    let o = report(&cache, &[&a, &b], &a, &[]);
    assert_eq!(o.status.code(), Some(2));

    // The same shard "on another device": both kept, a device column, per-device reports.
    let other = dir.join("other-device");
    std::fs::create_dir_all(&other).unwrap();
    let lines: String = text(&a.join("results.jsonl"))
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["device"] = "Other <GPU> & co".into();
            format!("{v}\n")
        })
        .collect();
    std::fs::write(other.join("results.jsonl"), lines).unwrap();
    let mut meta: serde_json::Value = serde_json::from_str(&text(&a.join("meta.json"))).unwrap();
    meta["device"] = "Other <GPU> & co".into();
    std::fs::write(other.join("meta.json"), meta.to_string()).unwrap();
    let both = dir.join("both");
    ok("two devices", report(&cache, &[&a, &other], &both, &[]));
    let html = text(&both.join("report.html"));
    let views = groups(&read_rows(&a).unwrap()).len();
    assert_eq!(views, 2, "shard 1/3 holds two views");
    assert_eq!(html.matches("<svg class=\"plot\"").count(), 2 * views);
    assert_eq!(
        html.matches("data-device=\"Other &lt;GPU&gt; &amp; co\"")
            .count(),
        views
    );
    assert!(!html.contains("Other <GPU>"), "every string escaped");
    assert!(html.contains("<th>device</th>"));
    let devices: Vec<String> = std::fs::read_dir(both.join("devices"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(devices.len(), 2, "{devices:?}");
    for d in devices {
        assert!(both.join("devices").join(d).join("frontier.md").is_file());
    }
}

/// The `src` and `href` values of `html`, in order.
fn links(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for attr in ["src=\"", "href=\""] {
        for part in html.split(attr).skip(1) {
            out.push(part.split('"').next().unwrap_or("").to_string());
        }
    }
    out
}

fn chromium() -> Option<PathBuf> {
    ["chromium", "chromium-browser"].iter().find_map(|n| {
        std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|p| p.join(n))
                .find(|p| p.is_file())
        })
    })
}

#[test]
fn report_html_opens_in_headless_chromium_with_a_plot_per_view_and_images_that_load() {
    let Some(browser) = chromium() else {
        let line = "chromium is not installed: scripts/setup.sh installs Debian's chromium, which this test runs headless";
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{line}");
        }
        eprintln!("SKIPPED outside CI: {line}");
        return;
    };
    let dir = support::scratch("report-chromium");
    let cache = dir.join("cache");
    let sweep = sweep_file(&dir);
    let out = dir.join("sweep");
    bench(&cache, &sweep, &out, None);
    let page = out.join("report.html");
    let html = text(&page);
    let rows = read_rows(&out).unwrap();

    // No external URL: every link is an anchor or a file beside the page.
    assert!(!html.contains("http:") && !html.contains("https:") && !html.contains("//"));
    for l in links(&html) {
        assert!(l.starts_with('#') || out.join(&l).is_file(), "link {l}");
        if l.ends_with(".png") {
            let img = image::open(out.join(&l)).unwrap_or_else(|e| panic!("{l}: {e}"));
            assert!(img.width() > 0 && img.height() > 0);
        }
    }
    // Each view's chosen row's render, truth and FLIP map.
    for r in &rows {
        let (render, flip, truth) = image_names(&r.key);
        for p in [render, flip, truth] {
            assert!(out.join(&p).is_file(), "{}: {p}", r.key);
        }
    }

    let url = format!("file://{}", page.display());
    let run = |extra: &[&str]| {
        Command::new(&browser)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--virtual-time-budget=5000",
            ])
            .arg(format!(
                "--user-data-dir={}",
                dir.join("chromium-profile").display()
            ))
            .args(extra)
            .arg(&url)
            .output()
            .expect("chromium runs")
    };
    let dom = ok("chromium --dump-dom", run(&["--dump-dom"]));
    let dom = String::from_utf8_lossy(&dom.stdout).into_owned();

    // One plot per view, with as many points as the view has rows.
    let views = groups(&rows);
    assert_eq!(views.len(), 4);
    assert_eq!(dom.matches("<svg class=\"plot\"").count(), views.len());
    for (g, rs) in &views {
        let head = format!(
            "data-view=\"{}\"",
            asperity::bench::html::escape(&g.label())
        );
        let at = dom
            .find(&head)
            .unwrap_or_else(|| panic!("no section for {}", g.label()));
        let section = &dom[at..];
        let section = &section[..section.find("</section>").unwrap()];
        assert_eq!(
            section.matches("<circle class=\"pt").count(),
            rs.len(),
            "{}",
            g.label()
        );
        // The script ran: the chosen point's details are shown.
        assert!(section.contains("<dt>technique</dt>"), "{}", g.label());
    }
    // The claims table: a row per claim.
    let claims_at = dom.find("<table class=\"claims\">").expect("claims table");
    let table = &dom[claims_at..];
    let table = &table[..table.find("</table>").unwrap()];
    assert_eq!(table.matches("<tr>").count(), 1 + claims::CLAIMS.len());
    // Every image decoded in the browser (naturalWidth > 0), none broken.
    let imgs = dom.matches("<img ").count();
    assert_eq!(imgs, html.matches("<img ").count());
    assert!(
        imgs >= 3 * views.len(),
        "render, truth and FLIP map per view: {imgs}"
    );
    assert!(
        dom.contains(&format!("data-images-loaded=\"{imgs}\"")),
        "images loaded"
    );
    assert!(dom.contains("data-images-broken=\"0\""));

    let shot = dir.join("report.png");
    ok(
        "chromium --screenshot",
        run(&[
            &format!("--screenshot={}", shot.display()),
            "--window-size=1400,1600",
        ]),
    );
    let png = image::open(&shot).expect("the screenshot decodes");
    assert_eq!((png.width(), png.height()), (1400, 1600));
}

fn hand_row(scene: &str, technique: &str, cost: f64, flip: f64, compared: u64) -> Row {
    Row {
        compared_pixels: Some(compared),
        uv_p99_texels: (compared > 0).then_some(flip * 10.0),
        device: Some("dev".into()),
        ..support::bench::hand_row(scene, technique, cost, flip)
    }
}

#[test]
fn every_string_is_escaped_and_rows_with_nothing_compared_are_listed_apart() {
    let dir = support::scratch("report-escape");
    let sweep = support::bench::hand_sweep();
    let evil = "<script>alert('x')</script>";
    let rows = vec![
        hand_row(evil, "normal", 1.0, 0.2, 100),
        hand_row(evil, "pom", 3.0, 0.05, 120),
        hand_row(evil, "relief", 4.0, 0.07, 120),
        hand_row("plain", "pom", 2.0, 0.3, 0),
    ];
    let page = asperity::bench::html::page(&asperity::bench::html::Input {
        sweep: &sweep,
        rows: &rows,
        facts: vec![("commit".into(), "\"&<>".into())],
        notes: &["a <b>note</b>".to_string()],
        dir: &dir,
        device_dirs: BTreeMap::new(),
    });
    // The only scripts are the page's own two; the names arrive escaped.
    assert_eq!(page.matches("<script").count(), 2, "{page}");
    assert!(page.contains("&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt;"));
    assert!(page.contains("&quot;&amp;&lt;&gt;") && page.contains("a &lt;b&gt;note&lt;/b&gt;"));
    // In the script's data, `<` is \u003c: no `</script>` can close it early.
    let data = page.split("id=\"report-data\">").nth(1).unwrap();
    let data = &data[..data.find("</script>").unwrap()];
    assert!(data.contains("\\u003cscript\\u003ealert('x')\\u003c/script\\u003e"));
    // One plot, its three rows; pom and relief dominated by nothing but
    // relief by pom: the frontier table holds normal and pom.
    assert_eq!(page.matches("<svg class=\"plot\"").count(), 1);
    assert_eq!(page.matches("<circle class=\"pt\"").count(), 3);
    let table = page.split("<table class=\"frontier\">").nth(1).unwrap();
    let table = &table[..table.find("</table>").unwrap()];
    assert_eq!(table.matches("<tr>").count(), 3, "{table}");
    assert!(table.contains("<td>pom</td>") && !table.contains("<td>relief</td>"));
    // The row with nothing compared: in its own list, on no plot.
    let apart = page
        .split("id=\"nothing-compared\"")
        .nth(1)
        .expect("listed apart");
    assert!(apart.contains("<code>plain/e30/64x64/hs1/shadows-off/pom/default</code>"));
    assert!(!page.contains("data-view=\"plain"));
    // No images recorded: no img element, a sentence instead.
    assert_eq!(page.matches("<img ").count(), 0);
    assert!(page.contains("No images recorded"));

    // A folder of auto check rows alone (no main view): its auto.md still
    // reported, as a table.
    std::fs::write(
        dir.join("auto.md"),
        "# Auto check\n\n| view | choice |\n|---|---|\n| v1 | <pom> |\n",
    )
    .unwrap();
    let mut check = hand_row("held-out", "pom", 1.0, 0.1, 50);
    check.study = "auto_check".into();
    let page = asperity::bench::html::page(&asperity::bench::html::Input {
        sweep: &sweep,
        rows: &[check],
        facts: Vec::new(),
        notes: &[],
        dir: &dir,
        device_dirs: BTreeMap::from([("dev".to_string(), String::new())]),
    });
    let auto = page
        .split("id=\"auto-check\"")
        .nth(1)
        .expect("the auto check section");
    assert!(
        auto.contains("<tr><td>v1</td><td>&lt;pom&gt;</td></tr>"),
        "{auto}"
    );
    assert_eq!(page.matches("<svg class=\"plot\"").count(), 0);
}
