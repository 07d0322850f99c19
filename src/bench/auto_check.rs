//! The proof of `technique = "auto"` (`[auto_check]` in a sweep file):
//! held-out random views, seeded, on which every candidate of a profile is
//! measured, so that auto's choice can be compared with the oracle's.
//!
//! - *Views* are drawn from the section's ranges (elevation and azimuth
//!   uniform, camera distance and height scale log-uniform, as multiples of
//!   each scene's own), with a SplitMix64 generator seeded by `seed`: the
//!   same file gives the same views. They vary the camera distance and
//!   azimuth, which the profile's grid never does, and none can be one of
//!   the profile's measured views (their keys differ; the report checks).
//! - *Auto's choice* at a view is [`choose_measured`] on the view's
//!   features, as the `render` and `accuracy` commands make it: the
//!   profile's prediction and its guard, and where the prediction is
//!   uncertain the candidates measured on the view, each measurement the
//!   setting's own row there (the check's frame is at most
//!   [`crate::render::auto::MEASURE_MAX_SIDE`] and its scenes have one
//!   object, so the row is what auto's measurer computes). Its measured
//!   figures are the chosen configuration's row. The prediction alone
//!   ([`choose`], the plan's choice without a measurer: a test renders
//!   `technique = "auto"` and the chosen configuration and finds them
//!   byte-identical) is scored beside it from the same rows.
//! - *The oracle* is the cheapest candidate whose measured p99 screen error
//!   meets the budget at that view.
//!
//! `auto-views.jsonl` keeps each view's features and every setting's
//! measured cost and p99, for studies of the chooser without the scenes.
//! `auto.md` and `auto.png` (auto's cost against the oracle's) report: the
//! share of views whose choice met the budget, auto's cost over the
//! oracle's (median and largest), how often auto chose the oracle's
//! setting, and the model's prediction error on these views.

use super::config::Config;
use super::crossover::CostFigure;
use super::record::Row;
use crate::render::auto::{DISAGREEMENT_PX, Profile, ViewFigures, choose, choose_measured};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

/// `[auto_check]` as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AutoCheckSection {
    /// The profile under test, relative to the sweep file.
    pub profile: PathBuf,
    /// How many views, 1..=2000.
    pub views: usize,
    /// The generator's seed.
    #[serde(default)]
    pub seed: u64,
    /// p99 screen-error budgets, pixels, each in 0.01..=1000.
    pub budgets_px: Vec<f64>,
    /// Camera elevation range, degrees, within 1..=90.
    pub elevation_deg: [f64; 2],
    /// Camera azimuth range, degrees.
    #[serde(default = "full_turn")]
    pub azimuth_deg: [f64; 2],
    /// Camera distance range, multiples of each scene's own (log-uniform), > 0.
    #[serde(default = "unit")]
    pub distance: [f64; 2],
    /// Height-scale range, multiples of each scene's own (log-uniform), > 0.
    #[serde(default = "unit")]
    pub height_scale: [f64; 2],
}

fn full_turn() -> [f64; 2] {
    [0.0, 360.0]
}
fn unit() -> [f64; 2] {
    [1.0, 1.0]
}

/// One held-out view.
#[derive(Clone, Debug)]
pub struct CheckView {
    /// `SCENE~vNNN`, the rows' scene name.
    pub name: String,
    /// The sweep scene it was drawn from.
    pub scene: String,
    /// Camera elevation, degrees.
    pub elevation_deg: f64,
    /// Camera azimuth, degrees.
    pub azimuth_deg: f64,
    /// Camera distance, world units.
    pub distance: f64,
    /// Height-scale multiplier.
    pub height_scale: f64,
    /// Per profile setting: the key of its configuration at this view.
    pub keys: Vec<String>,
}

/// `[auto_check]` expanded.
#[derive(Clone, Debug)]
pub struct AutoCheckPlan {
    /// The profile under test.
    pub profile: Arc<Profile>,
    /// Its path, as resolved.
    pub profile_path: PathBuf,
    /// The budgets, pixels.
    pub budgets_px: Vec<f64>,
    /// The seed.
    pub seed: u64,
    /// The views.
    pub views: Vec<CheckView>,
}

/// SplitMix64: a small, well-mixed generator, enough to draw views.
pub struct SplitMix(pub u64);

impl SplitMix {
    /// The next value in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[a, b]`.
    pub fn uniform(&mut self, [a, b]: [f64; 2]) -> f64 {
        a + (b - a) * self.next_f64()
    }

    /// Log-uniform in `[a, b]` (both > 0).
    pub fn log_uniform(&mut self, [a, b]: [f64; 2]) -> f64 {
        (a.ln() + (b.ln() - a.ln()) * self.next_f64()).exp()
    }
}

/// The checks `[auto_check]` must pass, as `(key, message)`.
pub fn check_section(c: &AutoCheckSection) -> Result<(), (String, String)> {
    let k = |s: &str| format!("auto_check.{s}");
    if !(1..=2000).contains(&c.views) {
        return Err((k("views"), format!("{}: allowed 1..=2000", c.views)));
    }
    if c.budgets_px.is_empty() {
        return Err((k("budgets_px"), "empty; give at least one budget".into()));
    }
    for (i, b) in c.budgets_px.iter().enumerate() {
        if !(b.is_finite() && (0.01..=1000.0).contains(b)) {
            return Err((
                format!("auto_check.budgets_px[{i}]"),
                format!("{b}: allowed 0.01..=1000 pixels"),
            ));
        }
    }
    let [e0, e1] = c.elevation_deg;
    if !(e0.is_finite() && e1.is_finite() && 1.0 <= e0 && e0 <= e1 && e1 <= 90.0) {
        return Err((
            k("elevation_deg"),
            format!("[{e0}, {e1}]: a range [low, high] within 1..=90 degrees"),
        ));
    }
    for (name, [a, b]) in [("distance", c.distance), ("height_scale", c.height_scale)] {
        if !(a.is_finite() && b.is_finite() && 0.0 < a && a <= b && b <= 100.0) {
            return Err((
                k(name),
                format!("[{a}, {b}]: a range [low, high] of multiples in (0, 100]"),
            ));
        }
    }
    let [a0, a1] = c.azimuth_deg;
    if !(a0.is_finite() && a1.is_finite() && a0 <= a1) {
        return Err((
            k("azimuth_deg"),
            format!("[{a0}, {a1}]: a range [low, high]"),
        ));
    }
    Ok(())
}

/// One budget's figures.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BudgetFigures {
    /// The budget, pixels.
    pub budget_px: f64,
    /// Views with every candidate measured.
    pub views: usize,
    /// Of them, where auto's choice measured within the budget.
    pub met: usize,
    /// Views where some candidate measured within the budget.
    pub oracle_views: usize,
    /// Of those, where auto chose the oracle's setting.
    pub oracle_match: usize,
    /// Auto's cost over the oracle's, where both met the budget, sorted.
    pub ratios: Vec<f64>,
}

impl BudgetFigures {
    /// The share of views that met the budget.
    pub fn met_share(&self) -> f64 {
        self.met as f64 / self.views.max(1) as f64
    }

    /// The median cost ratio (NaN without any).
    pub fn median_ratio(&self) -> f64 {
        if self.ratios.is_empty() {
            return f64::NAN;
        }
        let n = self.ratios.len();
        if n % 2 == 1 {
            self.ratios[n / 2]
        } else {
            0.5 * (self.ratios[n / 2 - 1] + self.ratios[n / 2])
        }
    }

    /// The largest cost ratio (NaN without any).
    pub fn max_ratio(&self) -> f64 {
        self.ratios.last().copied().unwrap_or(f64::NAN)
    }
}

/// One view's outcome at one budget.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The view's name.
    pub view: String,
    /// The budget.
    pub budget_px: f64,
    /// Auto's choice.
    pub chosen: String,
    /// Its measured cost and p99.
    pub cost: f64,
    /// Its measured p99 screen error (`DISAGREEMENT_PX` for a disagreement).
    pub p99: f64,
    /// Whether auto predicted it within budget.
    pub predicted_met: bool,
    /// Candidates auto measured on the view (0: the prediction was certain).
    pub measured: usize,
    /// The oracle's setting, cost (`None`: nothing met the budget).
    pub oracle: Option<(String, f64)>,
}

/// Everything the report shows.
#[derive(Clone, Debug, Default)]
pub struct Evaluation {
    /// Per budget: auto as [`crate::render::auto::resolve_measured`]
    /// decides with a measurer ([`choose_measured`]: the guard, and where
    /// the prediction is uncertain the candidates measured, each
    /// measurement the setting's own row at the view).
    pub budgets: Vec<BudgetFigures>,
    /// Per budget: the profile's prediction alone ([`choose`]).
    pub model: Vec<BudgetFigures>,
    /// Per view and budget.
    pub outcomes: Vec<Outcome>,
    /// Views left out: some candidate not measured yet, or no features.
    pub incomplete: usize,
    /// `|log2(predicted / measured)|` of every candidate's cost, sorted.
    pub cost_log_errors: Vec<f64>,
    /// Of every candidate with a finite measured and predicted p99: the
    /// share whose measured p99 was at most the predicted.
    pub p99_within_prediction: f64,
    /// Every complete view: its features and each setting's measured figures.
    pub views: Vec<ViewRecord>,
}

/// One complete held-out view as `auto-views.jsonl` holds it: what a study
/// of the chooser needs without the scenes (the features auto saw and every
/// setting's measured cost and p99).
#[derive(Clone, Debug, serde::Serialize)]
pub struct ViewRecord {
    /// The view's name (`SCENE~vNNN`).
    pub view: String,
    /// The features auto's choice was made on.
    pub features: crate::render::auto::ViewFeatures,
    /// Per profile setting, in the profile's order: label, measured cost
    /// and p99 screen error (`None`: a hit/miss disagreement).
    pub settings: Vec<(String, f64, Option<f64>)>,
}

/// Evaluates the check over `rows`, with each view's features computed
/// from its scene as the sweep's configuration (one of `configs`, the
/// sweep's) loads it.
pub fn evaluate(
    plan: &AutoCheckPlan,
    configs: &[Config],
    rows: &[Row],
    cost: CostFigure,
) -> Result<Evaluation, String> {
    let by_key: BTreeMap<&str, &Row> = rows.iter().map(|r| (r.key.as_str(), r)).collect();
    let configs: BTreeMap<&str, &Config> = configs.iter().map(|c| (c.key.as_str(), c)).collect();
    let p = &plan.profile;
    let mut ev = Evaluation::default();
    let mut figures: Vec<BudgetFigures> = plan
        .budgets_px
        .iter()
        .map(|&b| BudgetFigures {
            budget_px: b,
            ..Default::default()
        })
        .collect();
    let mut models = figures.clone();
    let (mut within, mut compared) = (0usize, 0usize);
    for v in &plan.views {
        let measured: Vec<Option<(f64, f64)>> = v
            .keys
            .iter()
            .map(|k| {
                by_key.get(k.as_str()).and_then(|r| {
                    Some((cost.of(r)?, r.screen_p99_pixels.unwrap_or(DISAGREEMENT_PX)))
                })
            })
            .collect();
        let Some(cfg) = v.keys.first().and_then(|k| configs.get(k.as_str())) else {
            ev.incomplete += 1;
            continue;
        };
        if measured.iter().any(Option::is_none) {
            ev.incomplete += 1;
            continue;
        }
        let scene = cfg.load().map_err(|e| format!("{}: {e}", cfg.key))?;
        let f = crate::render::auto::first_view_features(&scene).map_err(|e| e.to_string())?;
        let Some(f) = f else {
            ev.incomplete += 1;
            continue;
        };
        let m: Vec<(f64, f64)> = measured.into_iter().flatten().collect();
        ev.views.push(ViewRecord {
            view: v.name.clone(),
            features: f,
            settings: p
                .settings
                .iter()
                .zip(&m)
                .map(|(s, &(c, e))| (s.label(), c, (e < DISAGREEMENT_PX).then_some(e)))
                .collect(),
        });
        let all: Vec<usize> = (0..p.settings.len()).collect();
        for (i, s) in p.settings.iter().enumerate() {
            let pr = s.predict(&f);
            ev.cost_log_errors.push((pr.cost_ms / m[i].0).log2().abs());
            if m[i].1 < DISAGREEMENT_PX && pr.p99_px < DISAGREEMENT_PX {
                compared += 1;
                if m[i].1 <= pr.p99_px {
                    within += 1;
                }
            }
        }
        for (fig, model) in figures.iter_mut().zip(&mut models) {
            let b = fig.budget_px;
            let c = choose(p, &all, &f, b, None).ok_or("the profile has no settings")?;
            score(model, &m, c.setting);
            // Measuring the setting on this view: its row's p99 (the
            // check's frame is at most MEASURE_MAX_SIDE, the object alone).
            let mut from_rows = |k: usize| Ok((m[k].1 < DISAGREEMENT_PX).then_some(m[k].1));
            let g = choose_measured(
                p,
                &all,
                &f,
                b,
                None,
                &v.name,
                &mut ViewFigures {
                    implied: &mut |k| {
                        crate::render::auto::implied_bound(&scene, 0, &p.settings[k], b)
                    },
                    triangles: &mut |k| {
                        crate::render::auto::emitted_triangles(&scene, 0, &p.settings[k])
                    },
                    measure: Some(&mut from_rows),
                },
            )
            .ok_or("the profile has no settings")?;
            let pick = g.choice.setting;
            let oracle = score(fig, &m, pick);
            ev.outcomes.push(Outcome {
                view: v.name.clone(),
                budget_px: b,
                chosen: p.settings[pick].label(),
                cost: m[pick].0,
                p99: m[pick].1,
                predicted_met: g.choice.met,
                measured: g.measured.map_or(0, |x| x.trials.len()),
                oracle: oracle.map(|o| (p.settings[o].label(), m[o].0)),
            });
        }
    }
    for f in figures.iter_mut().chain(&mut models) {
        f.ratios.sort_by(f64::total_cmp);
    }
    ev.cost_log_errors.sort_by(f64::total_cmp);
    ev.p99_within_prediction = within as f64 / compared.max(1) as f64;
    ev.budgets = figures;
    ev.model = models;
    Ok(ev)
}

/// Counts setting `pick`'s measured figures `m[pick]` (cost, p99) into
/// `fig`; returns the oracle (the cheapest setting within the budget).
fn score(fig: &mut BudgetFigures, m: &[(f64, f64)], pick: usize) -> Option<usize> {
    let b = fig.budget_px;
    let (cost_c, err_c) = m[pick];
    fig.views += 1;
    if err_c <= b {
        fig.met += 1;
    }
    let oracle = (0..m.len())
        .filter(|&i| m[i].1 <= b)
        .min_by(|&i, &j| m[i].0.total_cmp(&m[j].0));
    if let Some(o) = oracle {
        fig.oracle_views += 1;
        if o == pick {
            fig.oracle_match += 1;
        }
        if err_c <= b {
            fig.ratios.push(cost_c / m[o].0);
        }
    }
    oracle
}

fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// `auto.md`.
pub fn markdown(
    plan: &AutoCheckPlan,
    ev: &Evaluation,
    sweep_name: &str,
    cost: CostFigure,
) -> String {
    let p = &plan.profile;
    let mut s = format!(
        "# technique = \"auto\" against the oracle: {sweep_name}\n\n\
         Profile `{}` ({} settings, {} views, margin {}, cost {}; fitted on {} with {} at commit {}, \
         `LP_NUM_THREADS={}`). {} held-out views (seed {}), each measured with every setting; \
         {} incomplete (not every setting measured yet). Cost here: `{}`.\n\n",
        plan.profile_path.display(),
        p.settings.len(),
        p.source.views,
        p.margin,
        p.cost,
        p.source.sweep,
        p.source.device,
        p.source.commit,
        p.source.lp_num_threads,
        plan.views.len(),
        plan.seed,
        ev.incomplete,
        cost.name(),
    );
    s.push_str("| chooser | budget | views | auto met the budget | oracle exists | auto = oracle | cost / oracle, median | largest |\n|---|---|---|---|---|---|---|---|\n");
    let rows = ev
        .budgets
        .iter()
        .map(|f| ("measuring where uncertain", f))
        .chain(ev.model.iter().map(|f| ("the prediction alone", f)));
    for (chooser, f) in rows {
        s.push_str(&format!(
            "| {chooser} | {} px | {} | {} ({:.1} %) | {} | {} ({:.1} %) | {:.3} | {:.3} |\n",
            f.budget_px,
            f.views,
            f.met,
            100.0 * f.met_share(),
            f.oracle_views,
            f.oracle_match,
            100.0 * f.oracle_match as f64 / f.oracle_views.max(1) as f64,
            f.median_ratio(),
            f.max_ratio()
        ));
    }
    for b in &plan.budgets_px {
        let n: Vec<usize> = ev
            .outcomes
            .iter()
            .filter(|o| o.budget_px == *b)
            .map(|o| o.measured)
            .collect();
        s.push_str(&format!(
            "\nAt {b} px auto measured {} of {} views, {} candidates in all, at most {} on one view; each measurement is the setting's own row at the view (the check's frame is the measured frame, the object alone).\n",
            n.iter().filter(|&&k| k > 0).count(),
            n.len(),
            n.iter().sum::<usize>(),
            n.iter().max().copied().unwrap_or(0)
        ));
    }
    s.push_str(&format!(
        "\nGoals (of the auto choice): met in >= 95 % of views; median cost within 1.15x of the oracle's; never above 2x where the oracle meets the budget.\n\n\
         The model on these views: cost predicted within a factor of 2^{:.3} (median) and 2^{:.3} (p90) of the measured; \
         the measured p99 error was at most the predicted (the worst of the nearest measured views) for {:.1} % of the settings x views with both finite.\n\n",
        quantile(&ev.cost_log_errors, 0.5),
        quantile(&ev.cost_log_errors, 0.9),
        100.0 * ev.p99_within_prediction
    ));
    s.push_str("## Every view\n\n| view | budget | auto's choice | measured | its p99 px | its cost | oracle | oracle's cost | ratio |\n|---|---|---|---|---|---|---|---|---|\n");
    for o in &ev.outcomes {
        let (oname, ocost, ratio) = match &o.oracle {
            Some((n, c)) => (n.clone(), format!("{c:.2}"), format!("{:.3}", o.cost / c)),
            None => ("(none within budget)".into(), "-".into(), "-".into()),
        };
        s.push_str(&format!(
            "| {} | {} | {}{} | {} | {} | {:.2} | {} | {} | {} |\n",
            o.view,
            o.budget_px,
            o.chosen,
            if o.predicted_met {
                ""
            } else {
                " (nothing predicted within)"
            },
            o.measured,
            if o.p99 >= DISAGREEMENT_PX {
                "disagreement".into()
            } else {
                format!("{:.3}", o.p99)
            },
            o.cost,
            oname,
            ocost,
            ratio
        ));
    }
    s
}

/// `auto.png`: auto's cost against the oracle's, per budget, log-log.
pub fn plot(path: &std::path::Path, ev: &Evaluation) -> Result<(), String> {
    use plotters::prelude::*;
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let pts: Vec<(f64, f64, f64, bool)> = ev
        .outcomes
        .iter()
        .filter_map(|o| {
            o.oracle
                .as_ref()
                .map(|(_, c)| (*c, o.cost, o.budget_px, o.p99 <= o.budget_px))
        })
        .filter(|p| p.0 > 0.0 && p.1 > 0.0)
        .collect();
    if pts.is_empty() {
        return Ok(());
    }
    let lo = pts.iter().fold(f64::INFINITY, |a, p| a.min(p.0).min(p.1)) / 1.3;
    let hi = pts.iter().fold(0.0f64, |a, p| a.max(p.0).max(p.1)) * 1.3;
    let root = BitMapBackend::new(path, (820, 760)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("auto's cost against the oracle's", ("sans-serif", 20))
        .margin(14)
        .x_label_area_size(46)
        .y_label_area_size(70)
        .build_cartesian_2d((lo..hi).log_scale(), (lo..hi).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("oracle: the cheapest setting within budget (ms, log)")
        .y_desc("auto's choice (ms, log)")
        .draw()
        .map_err(|e| err(&e))?;
    for (k, line) in [(1.0, BLACK.mix(0.7)), (2.0, RED.mix(0.5))] {
        chart
            .draw_series(LineSeries::new(
                vec![(lo, lo * k), (hi / k, hi)],
                line.stroke_width(1),
            ))
            .map_err(|e| err(&e))?
            .label(if k == 1.0 {
                "equal cost"
            } else {
                "2x the oracle"
            })
            .legend(move |(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], line));
    }
    let colors = [
        RGBColor(200, 60, 40),
        RGBColor(40, 90, 200),
        RGBColor(40, 150, 60),
    ];
    let mut budgets: Vec<f64> = pts.iter().map(|p| p.2).collect();
    budgets.sort_by(f64::total_cmp);
    budgets.dedup();
    for (bi, b) in budgets.iter().enumerate() {
        let c = colors[bi % colors.len()];
        let mine: Vec<&(f64, f64, f64, bool)> = pts.iter().filter(|p| p.2 == *b).collect();
        chart
            .draw_series(mine.iter().map(|p| {
                if p.3 {
                    Circle::new((p.0, p.1), 4, c.filled()).into_dyn()
                } else {
                    Cross::new((p.0, p.1), 5, c.stroke_width(2)).into_dyn()
                }
            }))
            .map_err(|e| err(&e))?
            .label(format!("{b} px (x: over budget)"))
            .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// Writes `auto.md`, `auto.png` and `auto-views.jsonl` (one [`ViewRecord`]
/// a line) into `dir` for the sweep named
/// `sweep_name` with configurations `configs`; returns the headline lines.
pub fn write(
    dir: &std::path::Path,
    plan: &AutoCheckPlan,
    configs: &[Config],
    sweep_name: &str,
    rows: &[Row],
) -> Result<Vec<String>, String> {
    let cost = if plan.profile.cost == "gpu_ms" {
        CostFigure::GpuMs
    } else {
        CostFigure::CpuMs
    };
    let ev = evaluate(plan, configs, rows, cost)?;
    let md = markdown(plan, &ev, sweep_name, cost);
    crate::io::write_atomic(&dir.join("auto.md"), md.as_bytes()).map_err(|e| e.to_string())?;
    let mut lines = String::new();
    for v in &ev.views {
        lines.push_str(&serde_json::to_string(v).map_err(|e| e.to_string())?);
        lines.push('\n');
    }
    crate::io::write_atomic(&dir.join("auto-views.jsonl"), lines.as_bytes())
        .map_err(|e| e.to_string())?;
    let tmp = dir.join(".auto.png.tmp.png");
    plot(&tmp, &ev)?;
    if tmp.exists() {
        std::fs::rename(&tmp, dir.join("auto.png")).map_err(|e| e.to_string())?;
    }
    Ok(ev
        .budgets
        .iter()
        .map(|f| {
            format!(
                "auto at {} px: met in {}/{} views ({:.1} %), cost / oracle median {:.3}, max {:.3}",
                f.budget_px,
                f.met,
                f.views,
                100.0 * f.met_share(),
                f.median_ratio(),
                f.max_ratio()
            )
        })
        .collect())
}
