//! `asperity profile`: a sweep's rows turned into the measured profile
//! `technique = "auto"` chooses from ([`crate::render::auto::Profile`]).
//!
//! Every main-study row of the sweep becomes one measured point of its
//! setting (technique, tunables or preset): the view's features
//! ([`crate::render::auto::view_features`] of the configuration's scene,
//! its first object with relief), the row's cost (`cpu_ms` or `gpu_ms`)
//! and its p99 screen error. Rows that compared nothing are left out.
//!
//! The margin is fitted by leave-one-view-out: for each measured view,
//! every setting is predicted from the other views only, auto chooses at
//! budgets of 1 and 0.5 px, and the choice's measured p99 at that view is
//! checked. The profile keeps the largest margin in
//! [`MARGINS`] whose choices meet both budgets in at least
//! [`FIT_TARGET`] of the views.

use super::config::Study;
use super::crossover::CostFigure;
use super::record::{Row, read_meta, read_rows};
use super::sweep::Sweep;
use crate::render::auto::{
    DISAGREEMENT_PX, Profile, ProfilePoint, ProfileSource, Setting, ViewFeatures, choose_with,
    measure_choice, uncertain,
};
use std::collections::BTreeMap;
use std::path::Path;

/// The margins the fit tries, largest first.
pub const MARGINS: [f64; 9] = [1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2];

/// The share of fitting views whose leave-one-out choice must meet the budget.
pub const FIT_TARGET: f64 = 0.97;

/// The budgets the fit checks, pixels.
pub const FIT_BUDGETS: [f64; 2] = [1.0, 0.5];

/// The features of each measured view, by truth key: the scene loaded as
/// the configuration resolves it.
pub fn features_by_view(
    sweep: &Sweep,
    study: Study,
) -> Result<BTreeMap<String, Option<ViewFeatures>>, String> {
    let mut out = BTreeMap::new();
    for c in sweep.configs.iter().filter(|c| c.study == study) {
        let k = c.truth_key();
        if out.contains_key(&k) {
            continue;
        }
        let scene = c.load().map_err(|e| format!("{}: {e}", c.key))?;
        let f = crate::render::auto::first_view_features(&scene).map_err(|e| e.to_string())?;
        out.insert(k, f);
    }
    Ok(out)
}

/// The setting key of a configuration: technique, then preset or tunables.
fn setting_key(technique: &str, preset: &Option<String>, params: &str) -> String {
    match preset {
        Some(p) => format!("{technique}/preset={p}"),
        None => format!("{technique}/{params}"),
    }
}

fn json_value(v: &toml::Value) -> serde_json::Value {
    match v {
        toml::Value::Integer(i) => serde_json::json!(i),
        toml::Value::Float(f) => serde_json::json!(f),
        toml::Value::Boolean(b) => serde_json::json!(b),
        toml::Value::String(s) => serde_json::json!(s),
        other => serde_json::json!(other.to_string()),
    }
}

/// Leave-one-view-out figures at one margin: per budget, the share of
/// views whose choice met it, and the median and largest cost over the
/// oracle's (the cheapest setting that measured within budget there).
#[derive(Clone, Debug, Default)]
pub struct LooFigures {
    /// `(budget, met share, median cost ratio, max cost ratio, views)`.
    pub per_budget: Vec<(f64, f64, f64, f64, usize)>,
    /// Per budget, measuring where uncertain: `(views measured, candidates
    /// measured, most on one view)`; empty without measuring.
    pub measured: Vec<(usize, usize, usize)>,
}

/// Runs the leave-one-view-out check of `profile` at `margin`.
pub fn leave_one_out(profile: &Profile, margin: f64) -> LooFigures {
    loo(profile, margin, false)
}

/// [`leave_one_out`] with auto measuring where the prediction from the
/// other views is [`uncertain`] ([`measure_choice`]), each measurement the
/// setting's own measured p99 at the left-out view. The region guard is
/// left out here, as in [`leave_one_out`].
pub fn leave_one_out_measured(profile: &Profile, margin: f64) -> LooFigures {
    loo(profile, margin, true)
}

fn loo(profile: &Profile, margin: f64, measuring: bool) -> LooFigures {
    let all: Vec<usize> = (0..profile.settings.len()).collect();
    let mut views: BTreeMap<&str, &ViewFeatures> = BTreeMap::new();
    for s in &profile.settings {
        for p in &s.points {
            views.insert(&p.view, &p.features);
        }
    }
    let measured = |i: usize, view: &str| {
        profile.settings[i]
            .points
            .iter()
            .find(|p| p.view == view)
            .map(|p| (p.cost_ms, p.p99_px.unwrap_or(DISAGREEMENT_PX)))
    };
    let mut out = LooFigures::default();
    for budget in FIT_BUDGETS {
        let (mut met, mut n, mut ratios, mut tried) = (0usize, 0usize, vec![], vec![]);
        for (view, f) in &views {
            // Candidates measured at this view (the check needs their truth).
            let here: Vec<usize> = all
                .iter()
                .copied()
                .filter(|&i| measured(i, view).is_some())
                .collect();
            let Some(c) = choose_with(profile, &here, f, budget, margin, None, Some(view)) else {
                continue;
            };
            let mut pick = c.setting;
            let why = measuring
                .then(|| uncertain(profile, &c, f, budget, None))
                .flatten();
            if let Some(why) = why {
                let m = measure_choice(profile, &c, budget, why, &mut |k| {
                    Ok(measured(k, view)
                        .map(|m| m.1)
                        .filter(|&e| e < DISAGREEMENT_PX))
                });
                pick = m.setting;
                tried.push(m.trials.len());
            }
            let (cost, err) = measured(pick, view).expect("measured here");
            n += 1;
            if err <= budget {
                met += 1;
            }
            let oracle = here
                .iter()
                .filter_map(|&i| measured(i, view))
                .filter(|m| m.1 <= budget)
                .map(|m| m.0)
                .min_by(f64::total_cmp);
            if let Some(o) = oracle
                && err <= budget
            {
                ratios.push(cost / o);
            }
        }
        ratios.sort_by(f64::total_cmp);
        let med = ratios.get(ratios.len() / 2).copied().unwrap_or(f64::NAN);
        let max = ratios.last().copied().unwrap_or(f64::NAN);
        out.per_budget
            .push((budget, met as f64 / n.max(1) as f64, med, max, n));
        if measuring {
            let most = tried.iter().copied().max().unwrap_or(0);
            out.measured
                .push((tried.len(), tried.iter().sum::<usize>(), most));
        }
    }
    out
}

/// Fits a profile on `sweep`'s main rows in `results` (see the module
/// docs); `meta` is the results folder's `meta.json`, for the source.
pub fn fit(sweep: &Sweep, results: &Path, cost: CostFigure) -> Result<Profile, String> {
    let rows = read_rows(results).map_err(|e| e.to_string())?;
    let by_key: BTreeMap<&str, &Row> = rows.iter().map(|r| (r.key.as_str(), r)).collect();
    let features = features_by_view(sweep, Study::Main)?;
    let mut settings: BTreeMap<String, Setting> = BTreeMap::new();
    let mut used = 0;
    for c in sweep.configs.iter().filter(|c| c.study == Study::Main) {
        let Some(row) = by_key.get(c.key.as_str()) else {
            continue;
        };
        let Some(Some(f)) = features.get(&c.truth_key()) else {
            continue;
        };
        if row.nothing_compared()
            && row.screen_p99_pixels.is_none()
            && row.hit_miss_disagreement == 0.0
        {
            continue;
        }
        let Some(cost_ms) = cost.of(row) else {
            continue;
        };
        let params: Vec<(String, toml::Value)> = match &c.preset {
            Some(p) => sweep
                .presets
                .iter()
                .find(|x| &x.name == p)
                .map(|x| {
                    x.params
                        .iter()
                        .map(|(k, v)| (k.clone(), v.clone()))
                        .collect()
                })
                .unwrap_or_default(),
            None => c.params.clone(),
        };
        let key = setting_key(c.technique, &c.preset, &c.params_label());
        let s = settings.entry(key).or_insert_with(|| Setting {
            technique: c.technique.to_string(),
            params: params
                .iter()
                .map(|(k, v)| (k.clone(), json_value(v)))
                .collect(),
            preset: c.preset.clone(),
            points: vec![],
        });
        s.points.push(ProfilePoint {
            view: c.truth_key(),
            features: *f,
            cost_ms,
            p99_px: row.screen_p99_pixels,
        });
        used += 1;
    }
    if settings.is_empty() {
        return Err(format!(
            "{}: no row of {} matches a configuration of the sweep (run `asperity bench` on it first)",
            results.display(),
            sweep.file.display()
        ));
    }
    let meta = read_meta(results).unwrap_or_default();
    let text = |k: &str| {
        meta.get(k)
            .and_then(|v| v.as_str())
            .unwrap_or("unknown")
            .to_string()
    };
    let views = features.values().filter(|f| f.is_some()).count();
    let mut profile = Profile {
        format: "asperity-auto-profile".into(),
        version: 1,
        cost: cost.name().into(),
        margin: 1.0,
        source: ProfileSource {
            sweep: sweep.file.display().to_string(),
            device: format!("{} ({})", text("device"), text("driver_info")),
            lp_num_threads: text("lp_num_threads"),
            commit: text("commit"),
            rows: used,
            views,
        },
        settings: settings.into_values().collect(),
        fit: BTreeMap::new(),
    };
    // The largest margin whose leave-one-out choices meet both budgets.
    let mut chosen = None;
    for m in MARGINS {
        let loo = leave_one_out(&profile, m);
        for (b, met, med, max, _) in &loo.per_budget {
            profile.fit.insert(format!("margin {m}: {b} px met"), *met);
            profile
                .fit
                .insert(format!("margin {m}: {b} px median cost / oracle"), *med);
            profile
                .fit
                .insert(format!("margin {m}: {b} px max cost / oracle"), *max);
        }
        if chosen.is_none() && loo.per_budget.iter().all(|x| x.1 >= FIT_TARGET) {
            chosen = Some(m);
        }
    }
    profile.margin = chosen.unwrap_or(MARGINS[MARGINS.len() - 1]);
    Ok(profile)
}

/// The fit's figures at the profile's margin, one line per budget.
pub fn summary(profile: &Profile) -> Vec<String> {
    let loo = leave_one_out(profile, profile.margin);
    let mut v = vec![format!(
        "profile: {} settings over {} views ({} rows), cost = {}, margin {}",
        profile.settings.len(),
        profile.source.views,
        profile.source.rows,
        profile.cost,
        profile.margin
    )];
    for (b, met, med, max, n) in loo.per_budget {
        v.push(format!(
            "  leave-one-view-out at {b} px: budget met in {:.1} % of {n} views; cost / oracle median {med:.3}, max {max:.3}",
            100.0 * met
        ));
    }
    let m = leave_one_out_measured(profile, profile.margin);
    for ((b, met, med, max, n), (views, tried, most)) in m.per_budget.into_iter().zip(m.measured) {
        v.push(format!(
            "  leave-one-view-out at {b} px, measuring where uncertain: budget met in {:.1} % of {n} views; cost / oracle median {med:.3}, max {max:.3}; measured {views} views, {tried} candidates, at most {most} on one",
            100.0 * met
        ));
    }
    v
}
