//! `technique = "auto"`: the cheapest technique that meets an
//! error budget, chosen per object from the shipped profile, verified
//! against the exact truth with validation on.

mod support;

use asperity::accuracy::{AccuracyOptions, auto_measurer, measure};
use asperity::render::auto::{
    DISAGREEMENT_PX, MEASURE_CAP, Profile, choose, measure_choice, resolve_measured, view_features,
};
use asperity::render::plan::{DeviceLimits, Plan};
use asperity::render::renderer::{RenderOptions, Renderer};
use support::{assert_clean, context, inline, scratch, shaders, shipped, truth_options};

const SIZE: u32 = 160;

fn plan(scene: &asperity::scene::desc::LoadedScene) -> Plan {
    Plan::new(
        scene,
        &DeviceLimits::assumed_lavapipe(),
        &RenderOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// Shipped scene `name` drawn with setting `s` by name, with `extra` overrides.
fn named(
    name: &str,
    s: &asperity::render::auto::Setting,
    extra: &[&str],
) -> asperity::scene::desc::LoadedScene {
    let mut sets = vec![format!("technique=\"{}\"", s.technique)];
    sets.extend(extra.iter().map(|e| e.to_string()));
    for (k, v) in s.toml_params() {
        sets.push(format!("{}.{k}={v}", s.technique));
    }
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    shipped(name, &sets)
}

/// The measured p99 screen error (pixels; a disagreement counts as
/// [`DISAGREEMENT_PX`]) of `scene` against the truth.
fn p99(r: &Renderer, scene: &asperity::scene::desc::LoadedScene, cache: &std::path::Path) -> f64 {
    let opts = AccuracyOptions {
        timed_frames: 0,
        ..truth_options(cache)
    };
    let a = measure(r, scene, &opts).unwrap_or_else(|e| panic!("{e}"));
    a.report
        .screen_error_pixels
        .p99
        .filter(|p| p.is_finite())
        .unwrap_or(DISAGREEMENT_PX)
}

/// On bricks-plane at 60, 30 and 15 degrees with `max_error_px = 1`:
/// auto's render meets the budget against the truth, and auto does not take
/// the candidate the profile predicts most expensive there while a cheaper
/// one measures within budget. Every candidate is measured to know.
#[test]
fn auto_meets_one_pixel_on_bricks_and_is_not_the_most_expensive() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("auto-bricks");
    let profile = Profile::shipped();
    let size = format!("image.size=[{SIZE},{SIZE}]");
    for elevation in [60, 30, 15] {
        let view = format!("camera.elevation_deg={elevation}");
        let scene = shipped(
            "bricks-plane",
            &["technique=\"auto\"", size.as_str(), view.as_str()],
        );
        let p = plan(&scene);
        let d = &p.auto[0];
        let chosen_p99 = p99(&r, &scene, &cache);
        assert!(
            chosen_p99 <= 1.0,
            "{elevation} deg: auto chose {}, measured p99 {chosen_p99} px > 1",
            d.chosen
        );
        // Every candidate, measured: (label, predicted cost, measured p99).
        let f = d.features.expect("the plane is visible");
        let mut all = vec![];
        for s in &profile.settings {
            let e = p99(&r, &named("bricks-plane", s, &[&size, &view]), &cache);
            all.push((s.label(), s.predict(&f).cost_ms, e));
        }
        let most = all
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .expect("candidates");
        let cheaper_within = all.iter().filter(|c| c.1 < most.1 && c.2 <= 1.0).count();
        eprintln!(
            "{elevation} deg: auto chose {} (p99 {chosen_p99:.3} px); most expensive predicted {} ({:.2} ms); {cheaper_within} cheaper candidates measure within 1 px",
            d.chosen, most.0, most.1
        );
        assert!(
            !(d.chosen == most.0 && cheaper_within > 0),
            "{elevation} deg: auto chose the most expensive candidate {} while {cheaper_within} cheaper ones measure within budget: {all:?}",
            d.chosen
        );
        // The chosen candidate's own measurement is the auto render's.
        let mine = all
            .iter()
            .find(|c| c.0 == d.chosen)
            .expect("chosen is a candidate");
        assert_eq!(
            mine.2, chosen_p99,
            "{elevation} deg: auto renders its choice"
        );
    }
    assert_clean(&ctx);
}

const TWO: &str = r#"
[image]
size = [160, 120]

[camera]
kind = "orbit"
elevation_deg = 8
azimuth_deg = 0
distance = 2.0
target = [0.0, 0.0, 0.0]
fov_deg = 50

[[lights]]
kind = "directional"
direction = [0.3, 0.8, 0.5]
intensity = 2.0

[materials.bricks]
technique = "auto"
height = { kind = "bricks", size = 128, columns = 4, rows = 8, mortar = 0.12, bevel = 0.15 }
height_scale = 0.08
z0 = 1.0

[materials.bricks.auto]
max_error_px = 0.5

[[objects]]
name = "near-grazing"
surface = { kind = "plane", size = [2.0, 2.0], tile = [2.0, 2.0] }
material = "bricks"

[[objects]]
name = "far-facing"
surface = { kind = "plane", size = [0.6, 0.6] }
material = "bricks"
transform = { translation = [0.0, 0.6, -6.0], rotation_deg = [90.0, 0.0, 0.0] }
"#;

/// Two objects sharing one auto material, one near and grazing, one far
/// and face-on, get two different techniques (the material is split per
/// object), and only those two are compiled. The height scale, 0.08, puts
/// about 8 px of relief on the near object: measured alone at 0.5 px
/// (docs/results/auto-refit-38c628a/README.md), pom at its defaults is over
/// budget there (p99 0.70 px) and relief within (0.06 px), while on the far
/// one pom 4-16 measures 0.00004 px; at 0.05 the refitted profile takes pom
/// for both.
#[test]
fn a_near_grazing_and_a_far_facing_object_get_two_techniques_and_only_they_compile() {
    let base = scratch("auto-two");
    let scene = inline("two", TWO, &[], &base);
    let p = plan(&scene);
    assert_eq!(p.auto.len(), 2);
    let (near, far) = (&p.auto[0], &p.auto[1]);
    let (fn_, ff) = (near.features.unwrap(), far.features.unwrap());
    eprintln!(
        "near: {} -> {}\nfar: {} -> {}",
        fn_.describe(),
        near.chosen,
        ff.describe(),
        far.chosen
    );
    assert!(
        fn_.elevation_deg < 20.0 && ff.elevation_deg > 60.0,
        "{fn_:?} {ff:?}"
    );
    assert!(fn_.relief_px > 4.0 * ff.relief_px, "{fn_:?} {ff:?}");
    assert_ne!(near.technique, far.technique, "{near:?}\n{far:?}");
    let mut compiled: Vec<&str> = p.variants.iter().map(|v| v.technique).collect();
    compiled.sort();
    compiled.dedup();
    let mut chosen = vec![near.technique.as_str(), far.technique.as_str()];
    chosen.sort();
    assert_eq!(compiled, chosen, "only the chosen techniques are compiled");
    assert_ne!(near.drawn_as, far.drawn_as, "the shared material is split");
    // And it renders, validation on.
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let out = r.render(&scene, &RenderOptions::default()).unwrap();
    let techniques: Vec<&str> = out.plan.materials.iter().map(|m| m.technique).collect();
    assert_eq!(techniques.len(), 2, "{techniques:?}");
    assert_clean(&ctx);
}

/// A candidate list of one is that technique; a budget nothing meets (0.01
/// px among the approximate searches) gives the most accurate candidate
/// predicted and a one-line warning.
#[test]
fn one_candidate_is_that_technique_and_an_impossible_budget_takes_the_most_accurate() {
    let one = shipped(
        "bricks-plane",
        &["technique=\"auto\"", "auto.candidates=[\"relief\"]"],
    );
    let p = plan(&one);
    assert_eq!(p.auto[0].technique, "relief");
    assert!(
        p.auto[0]
            .ranked
            .iter()
            .all(|r| r.label.starts_with("relief"))
    );
    assert_eq!(p.materials[0].technique, "relief");

    let none = shipped(
        "bricks-plane",
        &[
            "technique=\"auto\"",
            "auto.max_error_px=0.01",
            "auto.candidates=[\"normal\", \"steep-parallax\", \"parallax-offset-limited\"]",
            "camera.elevation_deg=10",
        ],
    );
    let p = plan(&none);
    let d = &p.auto[0];
    assert!(!d.met);
    let best = d
        .ranked
        .iter()
        .min_by(|a, b| a.predicted.p99_px.total_cmp(&b.predicted.p99_px))
        .unwrap();
    assert_eq!(d.chosen, best.label);
    let warnings: Vec<&String> = p
        .warnings
        .iter()
        .filter(|w| w.starts_with("auto:"))
        .collect();
    assert_eq!(warnings.len(), 1, "{:?}", p.warnings);
    assert!(!warnings[0].contains('\n'));
    assert!(warnings[0].contains(&d.chosen), "{}", warnings[0]);
    // --explain shows the features, the candidates and the choice.
    let text = p.explain();
    assert!(text.contains("features: elevation"), "{text}");
    assert!(text.contains("chosen: "), "{text}");
}

/// The plan's choice is `choose` on the view's features (what the auto
/// check evaluates), and rendering `auto` is byte-identical to rendering
/// its choice by name.
#[test]
fn auto_renders_exactly_its_choice() {
    let scene = shipped(
        "spikes-grazing",
        &[
            "technique=\"auto\"",
            "image.size=[128,128]",
            "camera.elevation_deg=25",
        ],
    );
    let p = plan(&scene);
    let d = &p.auto[0];
    let profile = Profile::shipped();
    let f = view_features(&scene, 0).unwrap().unwrap();
    let all: Vec<usize> = (0..profile.settings.len()).collect();
    let c = choose(&profile, &all, &f, 1.0, None).unwrap();
    assert_eq!(profile.settings[c.setting].label(), d.chosen);
    let named = named(
        "spikes-grazing",
        &profile.settings[c.setting],
        &["image.size=[128,128]", "camera.elevation_deg=25"],
    );
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let a = r.render(&scene, &RenderOptions::default()).unwrap();
    let b = r.render(&named, &RenderOptions::default()).unwrap();
    assert_eq!(
        a.color.as_raw(),
        b.color.as_raw(),
        "auto draws {}",
        d.chosen
    );
    assert_clean(&ctx);
}

/// The shipped profile parses, names registered techniques only, and its
/// own leave-one-view-out check at its margin meets both budgets in at
/// least 97 % of its views (what `asperity profile` fitted it for).
#[test]
fn the_shipped_profile_holds_its_fit() {
    let p = Profile::shipped();
    assert!(p.settings.len() >= 10, "{}", p.settings.len());
    for s in &p.settings {
        assert!(
            asperity::technique::find(&s.technique).is_some(),
            "{}",
            s.technique
        );
        assert!(s.points.len() >= 50, "{}: {}", s.label(), s.points.len());
    }
    let loo = asperity::bench::profile::leave_one_out(&p, p.margin);
    for (b, met, med, _, n) in loo.per_budget {
        eprintln!(
            "{b} px: {:.1} % of {n} views, median cost / oracle {med:.3}",
            100.0 * met
        );
        assert!(met >= 0.97, "{b} px: {met}");
    }
}

/// Bad auto settings are refused in one line naming the key.
#[test]
fn bad_auto_settings_are_refused_naming_the_key() {
    use asperity::scene::desc::SceneDesc;
    let path = support::scene_path("bricks-plane");
    for (set, key) in [
        ("auto.max_error_px=0", "materials.bricks.auto.max_error_px"),
        (
            "auto.candidates=[\"nope\"]",
            "materials.bricks.auto.candidates[0]",
        ),
        ("auto.candidates=[]", "materials.bricks.auto.candidates"),
        ("auto.bogus=1", "bogus"),
    ] {
        let sets = vec!["technique=\"auto\"".to_string(), set.to_string()];
        let e = SceneDesc::load(&path, &sets, &asperity::technique::Catalog)
            .err()
            .unwrap_or_else(|| panic!("{set} accepted"))
            .to_string();
        assert!(e.contains(key), "{set}: {e}");
        assert!(!e.contains('\n'), "{set}: {e}");
    }
    // A profile that is not one: one line at plan time.
    let dir = scratch("auto-bad-profile");
    std::fs::write(dir.join("p.json"), "{\"format\": 3}").unwrap();
    let p = dir.join("p.json");
    let sets = vec![
        "technique=\"auto\"".to_string(),
        format!("auto.profile=\"{}\"", p.display()),
    ];
    let scene = SceneDesc::load(&path, &sets, &asperity::technique::Catalog).unwrap();
    let e = Plan::new(
        &scene,
        &DeviceLimits::assumed_lavapipe(),
        &RenderOptions::default(),
    )
    .expect_err("refused")
    .to_string();
    assert!(
        e.contains("materials.bricks.auto.profile") && e.contains("p.json"),
        "{e}"
    );
    assert!(!e.contains('\n'), "{e}");
}

/// The whole proof on a small scale: a fit sweep measured, `profile::fit`
/// on its rows (every row a point, the margin from leave-one-view-out),
/// then an `[auto_check]` over seeded views with that profile. The
/// check's figures in `auto.md` equal an independent count over the
/// check's rows: auto's choice (`choose` at each view's features, its row
/// found by key) against the cheapest row within budget.
#[test]
fn a_fitted_profile_is_checked_on_held_out_views_against_the_oracle() {
    use asperity::bench::record::read_rows;
    use asperity::bench::sweep::Sweep;
    use asperity::bench::{BenchOptions, run};
    let dir = scratch("auto-fit-check");
    let bricks = support::scene_path("bricks-plane");
    let options = |out: &str| BenchOptions {
        out: dir.join(out),
        resume: false,
        limit: None,
        truth_cache: Some(dir.join("cache")),
        progress: None,
        no_report: false,
        source_dir: None,
        shard: None,
    };
    let fit_file = dir.join("fit.toml");
    std::fs::write(
        &fit_file,
        format!(
            "timed_frames = 1\nimage_sizes = [[48, 48]]\nheight_scales = [1.0]\ntechniques = [\"normal\", \"pom\"]\n\
             [[scenes]]\npath = \"{}\"\nelevations = [15, 40, 70]\n[grid.pom]\nmin_layers = [4]\nmax_layers = [8]\n",
            bricks.display()
        ),
    )
    .unwrap();
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let fit = Sweep::load(&fit_file, false).unwrap();
    run(&r, &fit, &options("fit")).expect("the fit sweep runs");
    let profile = asperity::bench::profile::fit(
        &fit,
        &dir.join("fit"),
        asperity::bench::crossover::CostFigure::CpuMs,
    )
    .unwrap();
    // normal, pom at its defaults, pom 4-8: three views each.
    assert_eq!(profile.settings.len(), 3);
    assert!(profile.settings.iter().all(|s| s.points.len() == 3));
    assert_eq!(profile.source.views, 3);
    assert!(asperity::bench::profile::MARGINS.contains(&profile.margin));
    let ppath = dir.join("p.json");
    std::fs::write(&ppath, serde_json::to_string(&profile).unwrap()).unwrap();

    let check_file = dir.join("check.toml");
    std::fs::write(
        &check_file,
        format!(
            "timed_frames = 1\nimage_sizes = [[48, 48]]\ntechniques = []\n[[scenes]]\npath = \"{}\"\n\
             [auto_check]\nprofile = \"{}\"\nviews = 3\nseed = 5\nbudgets_px = [1.0]\nelevation_deg = [12, 75]\n\
             distance = [0.8, 1.25]\n",
            bricks.display(),
            ppath.display()
        ),
    )
    .unwrap();
    let check = Sweep::load(&check_file, false).unwrap();
    let plan = check.auto_check.clone().expect("expanded");
    assert_eq!(plan.views.len(), 3);
    // Seeded: the same file gives the same views.
    let again = Sweep::load(&check_file, false).unwrap().auto_check.unwrap();
    assert_eq!(
        plan.views
            .iter()
            .map(|v| v.elevation_deg)
            .collect::<Vec<_>>(),
        again
            .views
            .iter()
            .map(|v| v.elevation_deg)
            .collect::<Vec<_>>()
    );
    let summary = run(&r, &check, &options("check")).expect("the check runs");
    assert_eq!(summary.measured, 9, "3 views x 3 settings");
    assert_clean(&ctx);
    let rows = read_rows(&dir.join("check")).unwrap();
    let md = std::fs::read_to_string(dir.join("check/auto.md")).expect("auto.md");
    assert!(dir.join("check/auto.png").exists());
    // auto-views.jsonl: one line per view, the features auto saw and each
    // setting's measured row.
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(dir.join("check/auto-views.jsonl"))
        .expect("auto-views.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    // The independent count.
    let (mut met, mut ratios) = (0, vec![]);
    for v in &plan.views {
        let row = |k: &str| rows.iter().find(|r| r.key == k).expect("measured");
        let err = |k: &str| row(k).screen_p99_pixels.unwrap_or(DISAGREEMENT_PX);
        let cost = |k: &str| row(k).cpu_ms.unwrap();
        let cfg = check.configs.iter().find(|c| c.key == v.keys[0]).unwrap();
        let f = view_features(&cfg.load().unwrap(), 0).unwrap().unwrap();
        let line = lines.iter().find(|l| l["view"] == v.name.as_str()).unwrap();
        // JSON numbers read back within a few ulps.
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
        let g: asperity::render::auto::ViewFeatures =
            serde_json::from_value(line["features"].clone()).unwrap();
        assert!(
            g.coords().iter().zip(f.coords()).all(|(a, b)| near(*a, b)),
            "{g:?} vs {f:?}"
        );
        for (i, k) in v.keys.iter().enumerate() {
            let s = &line["settings"][i];
            assert_eq!(s[0], profile.settings[i].label().as_str());
            assert!(near(s[1].as_f64().unwrap(), cost(k)), "{k}: {s}");
            match row(k).screen_p99_pixels {
                Some(e) => assert!(near(s[2].as_f64().unwrap(), e), "{k}: {s}"),
                None => assert!(s[2].is_null(), "{k}: {s}"),
            }
        }
        let all: Vec<usize> = (0..profile.settings.len()).collect();
        let c = choose(&plan.profile, &all, &f, 1.0, None).unwrap();
        let k = &v.keys[c.setting];
        if err(k) <= 1.0 {
            met += 1;
            if let Some(o) = v
                .keys
                .iter()
                .filter(|k| err(k) <= 1.0)
                .map(|k| cost(k))
                .min_by(f64::total_cmp)
            {
                ratios.push(cost(k) / o);
            }
        }
    }
    ratios.sort_by(f64::total_cmp);
    // The prediction alone's row (the measuring chooser's row beside it
    // scores the same views).
    assert!(
        md.lines()
            .any(|l| l.starts_with("| measuring where uncertain | 1 px | 3 |")),
        "{md}"
    );
    let line = md
        .lines()
        .find(|l| l.starts_with("| the prediction alone | 1 px |"))
        .unwrap_or_else(|| panic!("{md}"));
    let expect_met = format!("| 3 | {met} (");
    assert!(line.contains(&expect_met), "{line} vs {expect_met}");
    if let Some(max) = ratios.last() {
        assert!(
            line.ends_with(&format!("| {max:.3} |")),
            "{line} vs {max:.3}"
        );
    }
}

/// Where the profile's prediction is uncertain, auto measures: on the
/// cobblestone sphere (a curved base, so uncertain) at 128x128, height
/// scale 0.015, 55 deg, the prediction alone takes parallax-offset-limited
/// (normal mapping, predicted cheaper, is predicted over the 1 px budget:
/// the worst of its nearest measured views); measured against the exact
/// truth normal mapping is within it (0.966 px on lavapipe), so auto takes
/// it, and its render is the measured candidate: the same p99. The scene
/// key `auto.measure = false` keeps the prediction's pick.
#[test]
fn measuring_takes_the_cheaper_candidate_the_truth_finds_within_budget() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("auto-measure");
    let base = [
        "technique=\"auto\"",
        "image.size=[128,128]",
        "camera.elevation_deg=55",
        "materials.cobble.height_scale=0.015",
    ];
    let scene = shipped("cobble-sphere", &base);
    let model = &plan(&scene).auto[0];
    let truth = truth_options(&cache).truth;
    let mut m = auto_measurer(&r, &truth);
    let res = resolve_measured(&scene, &Default::default(), Some(&mut m))
        .unwrap_or_else(|e| panic!("{e}"));
    let d = &res.decisions[0];
    let measured = d.measured.as_ref().expect("a curved base is uncertain");
    assert!(measured.why.contains("curved base"), "{}", measured.why);
    assert!(measured.met && measured.error.is_none(), "{measured:?}");
    assert!(measured.trials.len() <= MEASURE_CAP);
    let pick = measured.trials.last().expect("measured one at least");
    assert_eq!(pick.label, d.chosen);
    let e = pick
        .p99_px
        .expect("normal mapping hits where the truth does");
    assert!(e <= 1.0, "{e}");
    // The model's pick differs, and for the stated reason: the chosen one is
    // ranked cheaper and predicted over the budget.
    assert_ne!(d.chosen, model.chosen);
    let rank = |label: &str| {
        model
            .ranked
            .iter()
            .position(|x| x.label == label)
            .expect("ranked")
    };
    assert!(rank(&d.chosen) < rank(&model.chosen));
    assert!(model.ranked[rank(&d.chosen)].predicted.p99_px > 1.0);
    // The render of the resolved scene is the measured candidate.
    assert_eq!(p99(&r, &res.scene, &cache), e);
    // Opted out, the prediction's pick stands and nothing is measured.
    let mut off = base.to_vec();
    off.push("auto.measure=false");
    let mut m = auto_measurer(&r, &truth);
    let res = resolve_measured(
        &shipped("cobble-sphere", &off),
        &Default::default(),
        Some(&mut m),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(res.decisions[0].measured.is_none());
    assert_eq!(res.decisions[0].chosen, model.chosen);
    assert_clean(&ctx);
}

/// `measure_choice` on a ranking, with measurements given: the cheaper
/// candidates in doubt first, then the pick, then, where the pick measured
/// over, the dearer ones whose prediction scaled by the pick's measured
/// over predicted still qualifies; at most `MEASURE_CAP`; a failed
/// measurement keeps the model's pick.
#[test]
fn measuring_walks_the_ranking_in_predicted_cost_and_stops_at_the_cap() {
    let p = Profile::shipped();
    let f = asperity::render::auto::ViewFeatures {
        elevation_deg: 30.0,
        texels_per_pixel: 0.5,
        relief_px: 6.0,
        sharpness: 0.05,
        curvature: 0.0,
        coverage_px: 128.0,
    };
    let all: Vec<usize> = (0..p.settings.len()).collect();
    let c = choose(&p, &all, &f, 1.0, None).expect("settings");
    let pos = c
        .ranked
        .iter()
        .position(|r| r.setting == c.setting)
        .expect("the pick is ranked");
    // Every candidate measures 1.1 px, over the budget: the pick and the
    // others worth it are tried in ascending predicted cost up to the cap
    // (this view's ranking has more than MEASURE_CAP worth it).
    let mut asked = vec![];
    let m = measure_choice(&p, &c, 1.0, "test".into(), &mut |k| {
        asked.push(k);
        Ok(Some(1.1))
    });
    assert!(!m.met);
    assert!(
        asked.len() == MEASURE_CAP && asked.contains(&c.setting),
        "{asked:?}"
    );
    let order: Vec<usize> = asked
        .iter()
        .map(|k| c.ranked.iter().position(|r| r.setting == *k).unwrap())
        .collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "{order:?}");
    // Measured over at the pick: only dearer candidates whose prediction
    // scaled by the pick's measured over predicted qualifies are measured.
    for &i in order.iter().filter(|&&i| i > pos) {
        let ratio = 1.1 / c.ranked[pos].predicted.p99_px;
        assert!(c.ranked[i].predicted.p99_px * ratio <= p.margin, "{i}");
    }
    // Nothing met: the most accurate predicted of the rest is taken.
    assert!(!asked.contains(&m.setting));
    // The pick measures within: it is kept and nothing dearer is measured.
    let m = measure_choice(&p, &c, 1.0, "test".into(), &mut |k| {
        Ok(Some(if k == c.setting { 0.5 } else { 5.0 }))
    });
    assert!(m.met);
    assert_eq!(m.setting, c.setting);
    assert_eq!(m.trials.last().map(|t| t.setting), Some(c.setting));
    // A measurement that fails stops measuring and keeps the pick.
    let m = measure_choice(&p, &c, 1.0, "test".into(), &mut |_| Err("no device".into()));
    assert_eq!((m.setting, m.met, m.trials.len()), (c.setting, false, 0));
    assert_eq!(m.error.as_deref(), Some("no device"));
}
