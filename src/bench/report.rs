//! What a results folder says: PNG plots, `frontier.md` and `claims.md`,
//! written from the rows alone (so a resumed or partial sweep reports on
//! everything it holds).
//!
//! Plots: error against cost with the Pareto frontier and the peers'
//! presets marked, one per scene view (`error-vs-cost__*.png`); cost
//! against image size (`cost-vs-size.png`, from the size study); error
//! against elevation per technique (`error-vs-elevation__SCENE.png`); and
//! cost against each gridded tunable (`cost-vs__TECHNIQUE.PARAM.png`, which
//! is cost against tessellation factor for a tessellation technique).
//! With a `[crossover]`, also `crossover.md`, `crossover__SCENE.png` and
//! the crossover's section of `claims.md` ([`super::crossover`]).

use super::claims;
use super::config::{Study, elevation_label};
use super::frontier::{Point, distance};
use super::groups::{GroupKey, frontier_rows, groups};
use super::record::Row;
pub use super::record::label;
use super::sweep::Sweep;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// The sweep's error as a plot coordinate: NaN (never drawn, never on the
/// frontier) where there is none.
fn error(r: &Row) -> f64 {
    r.error.unwrap_or(f64::NAN)
}

fn point(r: &Row) -> Point {
    Point {
        cost: r.gpu_ms,
        error: error(r),
        index: 0,
    }
}

/// Writes every report; returns notes on what could not be drawn.
pub fn write_all(dir: &Path, sweep: &Sweep, rows: &[Row]) -> Result<Vec<String>, String> {
    let mut notes = Vec::new();
    let all_rows = rows;
    // The crossover's own views (one per coverage) have their report; the
    // frontier, the plots and the claims read the main and size studies.
    let main_rows: Vec<Row> = rows
        .iter()
        .filter(|r| r.study != Study::Crossover.word() && r.study != Study::AutoCheck.word())
        .cloned()
        .collect();
    let rows = main_rows.as_slice();
    let metric = sweep.error_metric.name();
    let groups = groups(rows);
    for (g, rs) in &groups {
        let path = dir.join(format!("error-vs-cost__{}.png", g.file_stem()));
        plot_error_vs_cost(&path, g, rs, metric)?;
    }
    let size_rows: Vec<&Row> = rows.iter().filter(|r| r.study == "size").collect();
    if size_rows.is_empty() {
        notes.push("cost-vs-size.png not drawn: the sweep has no [size_study]".into());
    } else {
        plot_cost_vs_size(&dir.join("cost-vs-size.png"), rows)?;
    }
    let mut scenes_with_elevations: Vec<&str> = rows
        .iter()
        .filter(|r| r.study == "main" && r.elevation_deg.is_some())
        .map(|r| r.scene.as_str())
        .collect();
    scenes_with_elevations.sort();
    scenes_with_elevations.dedup();
    for s in scenes_with_elevations {
        plot_error_vs_elevation(
            &dir.join(format!("error-vs-elevation__{s}.png")),
            s,
            rows,
            metric,
        )?;
    }
    let params = gridded_params(rows);
    if params.is_empty() {
        notes.push("no cost-vs-parameter plot: no registered technique has a grid in this sweep (cost vs tessellation factor waits for a tessellation technique with a grid)".into());
    }
    for (t, p) in params {
        plot_cost_vs_param(&dir.join(format!("cost-vs__{t}.{p}.png")), &t, &p, rows)?;
    }
    let md = frontier_markdown(sweep, rows);
    crate::io::write_atomic(&dir.join("frontier.md"), md.as_bytes()).map_err(|e| e.to_string())?;
    let md = cost_model_markdown(&sweep.name, sweep.timed_frames, rows);
    crate::io::write_atomic(&dir.join("cost-model.md"), md.as_bytes())
        .map_err(|e| e.to_string())?;
    let mut claims_md = claims::markdown(&claims::evaluate(rows), sweep);
    if let Some(plan) = &sweep.auto_check {
        notes.extend(super::auto_check::write(
            dir,
            plan,
            &sweep.configs,
            &sweep.name,
            all_rows,
        )?);
    }
    if let Some(plan) = &sweep.crossover {
        notes.extend(super::crossover::write(dir, plan, all_rows, &sweep.name)?);
        claims_md.push_str(&super::crossover::claims_section(plan, all_rows));
    }
    crate::io::write_atomic(&dir.join("claims.md"), claims_md.as_bytes())
        .map_err(|e| e.to_string())?;
    Ok(notes)
}

/// Competition ranks of `values` (1 = smallest; equal values share a rank).
fn ranks(values: &[f64]) -> Vec<usize> {
    values
        .iter()
        .map(|v| 1 + values.iter().filter(|w| *w < v).count())
        .collect()
}

/// Pearson's correlation of two rank lists (Spearman's rho with ties
/// ranked low); `None` where either is constant.
fn rank_correlation(a: &[usize], b: &[usize]) -> Option<f64> {
    let n = a.len() as f64;
    let mean = |x: &[usize]| x.iter().sum::<usize>() as f64 / n;
    let (ma, mb) = (mean(a), mean(b));
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (dx, dy) = (*x as f64 - ma, *y as f64 - mb);
        ab += dx * dy;
        aa += dx * dx;
        bb += dy * dy;
    }
    (aa > 0.0 && bb > 0.0).then(|| ab / (aa * bb).sqrt())
}

/// `cost-model.md`: per scene view, every row with cost-model figures
/// (the analysis render's counts, [`crate::metrics::cost`]) beside the
/// device's cost (process CPU ms, else the timestamp interval), each with
/// its rank among the view's rows (1 = cheapest), sorted by the device's
/// cost; then each figure's rank correlation with the device's cost.
/// `name` and `timed_frames` are the sweep's.
pub fn cost_model_markdown(name: &str, timed_frames: u32, rows: &[Row]) -> String {
    let mut s = format!(
        "# Cost model: {}

Per view, the device's cost (median process CPU ms per frame over {} timed frames, the timestamp interval where the row has none) beside the device-independent counts of the analysis render: texture instructions per covered pixel, search steps per covered pixel, and the mean over 4x2 and 8x4 pixel blocks of the block's largest step count (what SIMD8 and SIMD32 pay). `(n)`: the rank among the view's rows, 1 the cheapest.\n",
        name, timed_frames
    );
    for (g, rs) in groups(rows) {
        let mut rs: Vec<&Row> = rs
            .into_iter()
            .filter(|r| r.fetches_per_pixel.is_some() && !r.nothing_compared())
            .collect();
        if rs.is_empty() {
            continue;
        }
        let device = |r: &Row| r.cpu_ms.unwrap_or(r.gpu_ms);
        rs.sort_by(|a, b| device(a).total_cmp(&device(b)));
        let figures: [(&str, Vec<f64>); 5] = [
            ("device ms", rs.iter().map(|r| device(r)).collect()),
            (
                "fetches_per_pixel",
                rs.iter()
                    .map(|r| r.fetches_per_pixel.unwrap_or(0.0))
                    .collect(),
            ),
            (
                "steps_mean",
                rs.iter().map(|r| r.steps_mean.unwrap_or(0.0)).collect(),
            ),
            (
                "steps_max_block8",
                rs.iter()
                    .map(|r| r.steps_max_block8.unwrap_or(0.0))
                    .collect(),
            ),
            (
                "steps_max_block32",
                rs.iter()
                    .map(|r| r.steps_max_block32.unwrap_or(0.0))
                    .collect(),
            ),
        ];
        let ranked: Vec<Vec<usize>> = figures.iter().map(|(_, v)| ranks(v)).collect();
        s.push_str(&format!(
            "\n## {}\n\n| configuration | uv p99 texels | device ms | fetches_per_pixel | steps_mean | steps_max_block8 | steps_max_block32 |\n|---|---:|---:|---:|---:|---:|---:|\n",
            g.label()
        ));
        for (i, r) in rs.iter().enumerate() {
            let cells: Vec<String> = figures
                .iter()
                .zip(&ranked)
                .map(|((_, v), k)| format!("{:.2} ({})", v[i], k[i]))
                .collect();
            s.push_str(&format!(
                "| {} | {} | {} |\n",
                label(r),
                r.uv_p99_texels.map_or("n/a".into(), |v| format!("{v:.4}")),
                cells.join(" | ")
            ));
        }
        let agreement: Vec<String> = figures[1..]
            .iter()
            .zip(&ranked[1..])
            .map(|((name, _), k)| {
                let rho = rank_correlation(&ranked[0], k);
                format!("{name} {}", rho.map_or("n/a".into(), |r| format!("{r:.2}")))
            })
            .collect();
        s.push_str(&format!(
            "\nRank correlation with the device's cost: {}.\n",
            agreement.join(", ")
        ));
    }
    s
}

/// `frontier.md`: per scene view, the frontier rows, then every preset with
/// how far it lies off the frontier.
pub fn frontier_markdown(sweep: &Sweep, rows: &[Row]) -> String {
    let metric = sweep.error_metric.name();
    let mut s = format!(
        "# Pareto frontier: {}\n\nCost: median timestamp interval of the measured pass (ms) over {} timed frames after a warm-up; wall time beside it. Error: `{metric}` against the CPU ground truth. A row is on the frontier when no other row of its scene view is at most as costly and at most as wrong.\n",
        sweep.name, sweep.timed_frames
    );
    for p in &sweep.presets {
        s.push_str(&format!(
            "\n- preset `{}` ({}): {}",
            p.name, p.technique, p.doc
        ));
    }
    if !sweep.presets.is_empty() {
        s.push('\n');
    }
    for (g, rs) in groups(rows) {
        let f = frontier_rows(&rs);
        s.push_str(&format!(
            "\n## {}\n\n{} configurations, {} on the frontier.\n\n| technique | tunables | cost ms | wall ms | {metric} | uv p99 texels | bytes |\n|---|---|---:|---:|---:|---:|---:|\n",
            g.label(),
            rs.len(),
            f.len()
        ));
        for r in &f {
            s.push_str(&format!(
                "| {} | {} | {:.3} | {:.3} | {:.5} | {} | {} |\n",
                r.technique,
                r.preset
                    .clone()
                    .map_or(r.params.clone(), |p| format!("preset {p}")),
                r.gpu_ms,
                r.wall_ms,
                error(r),
                r.uv_p99_texels.map_or("n/a".into(), |v| format!("{v:.3}")),
                r.bytes_total
            ));
        }
        let fp: Vec<Point> = f.iter().map(|r| point(r)).collect();
        let presets: Vec<&&Row> = rs.iter().filter(|r| r.preset.is_some()).collect();
        if !presets.is_empty() {
            s.push_str(&format!(
                "\nPresets against the frontier (cost ratio: the preset's cost over the cheapest frontier cost reaching its error; error excess: its {metric} minus the best frontier error at its cost or less):\n\n| preset | technique | cost ms | {metric} | on frontier | cost ratio | error excess |\n|---|---|---:|---:|---|---:|---:|\n"
            ));
            for r in presets {
                let d = distance(&point(r), &fp);
                let on = f.iter().any(|x| x.key == r.key);
                s.push_str(&format!(
                    "| {} | {} | {:.3} | {:.5} | {} | {:.2} | {} |\n",
                    r.preset.as_deref().unwrap_or(""),
                    r.technique,
                    r.gpu_ms,
                    error(r),
                    if on { "yes" } else { "no" },
                    d.cost_ratio,
                    d.error_excess.map_or("-".into(), |e| format!("{e:.5}"))
                ));
            }
        }
    }
    let empty: Vec<&Row> = rows
        .iter()
        .filter(|r| r.study == "main" && r.nothing_compared())
        .collect();
    if !empty.is_empty() {
        s.push_str("\n## Nothing compared (left out of every frontier and claim)\n\nNo pixel where the render and the truth hit the same object, so these rows have no uv or distance error to rank.\n\n");
        for r in empty {
            s.push_str(&format!("- `{}`\n", r.key));
        }
    }
    let absent: Vec<&String> = sweep
        .notes
        .iter()
        .filter(|n| n.contains("not measured"))
        .collect();
    if !absent.is_empty() {
        s.push_str("\n## Not measured\n\n");
        for n in absent {
            s.push_str(&format!("- {n}\n"));
        }
    }
    s
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn technique_color(names: &[String], t: &str) -> RGBColor {
    let i = names.iter().position(|n| n == t).unwrap_or(0);
    let c = Palette99::pick(i).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

fn padded(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    if log {
        let (a, b) = (lo.max(1e-6), hi.max(lo.max(1e-6)));
        if b / a < 1.5 {
            (a / 1.3, b * 1.3)
        } else {
            (a / 1.1, b * 1.1)
        }
    } else if hi - lo < 1e-12 {
        (lo - 0.5 * lo.abs().max(1e-3), hi + 0.5 * hi.abs().max(1e-3))
    } else {
        let m = 0.06 * (hi - lo);
        (lo - m, hi + m)
    }
}

fn plot_error_vs_cost(
    path: &Path,
    g: &GroupKey,
    rows: &[&Row],
    metric: &str,
) -> Result<(), String> {
    let finite: Vec<&Row> = rows
        .iter()
        .copied()
        .filter(|r| r.gpu_ms.is_finite() && r.gpu_ms > 0.0 && error(r).is_finite())
        .collect();
    if finite.is_empty() {
        return Ok(());
    }
    let mut names: Vec<String> = finite.iter().map(|r| r.technique.clone()).collect();
    names.sort();
    names.dedup();
    let (xlo, xhi) = finite.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
        (a.min(r.gpu_ms), b.max(r.gpu_ms))
    });
    let yhi = finite.iter().map(|r| error(r)).fold(0.0f64, f64::max);
    // Log cost only where it spans a decade (plotters labels decades).
    let log = xhi / xlo > 10.0;
    let (xlo, xhi) = padded(xlo, xhi, log);
    let root = BitMapBackend::new(path, (1000, 680)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(
            format!("{metric} vs cost: {}", g.label()),
            ("sans-serif", 20),
        )
        .margin(14)
        .x_label_area_size(46)
        .y_label_area_size(70);
    let y = 0.0..(yhi * 1.12).max(1e-6);
    if log {
        let chart = builder
            .build_cartesian_2d((xlo..xhi).log_scale(), y)
            .map_err(err)?;
        draw_error_vs_cost(
            chart,
            &root,
            &finite,
            &names,
            metric,
            "cost: median timestamp interval (ms, log)",
        )
    } else {
        let chart = builder
            .build_cartesian_2d(xlo.max(0.0)..xhi, y)
            .map_err(err)?;
        draw_error_vs_cost(
            chart,
            &root,
            &finite,
            &names,
            metric,
            "cost: median timestamp interval (ms)",
        )
    }
}

fn draw_error_vs_cost<'a, X>(
    mut chart: ChartContext<
        'a,
        BitMapBackend<'a>,
        Cartesian2d<X, plotters::coord::types::RangedCoordf64>,
    >,
    root: &DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>,
    finite: &[&Row],
    names: &[String],
    metric: &str,
    x_desc: &str,
) -> Result<(), String>
where
    X: Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(metric)
        .draw()
        .map_err(err)?;
    for n in names {
        let color = technique_color(names, n);
        let pts: Vec<(f64, f64)> = finite
            .iter()
            .filter(|r| &r.technique == n && r.preset.is_none())
            .map(|r| (r.gpu_ms, error(r)))
            .collect();
        if pts.is_empty() {
            continue;
        }
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 5, color.filled())))
            .map_err(err)?
            .label(n.clone())
            .legend(move |(x, y)| Circle::new((x, y), 5, color.filled()));
    }
    let f: Vec<(f64, f64)> = frontier_rows(finite)
        .iter()
        .map(|r| (r.gpu_ms, error(r)))
        .collect();
    chart
        .draw_series(LineSeries::new(f.clone(), BLACK.stroke_width(2)))
        .map_err(err)?
        .label("Pareto frontier")
        .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], BLACK.stroke_width(2)));
    chart
        .draw_series(f.iter().map(|&p| Circle::new(p, 8, BLACK.stroke_width(1))))
        .map_err(err)?;
    let presets: Vec<&Row> = finite
        .iter()
        .copied()
        .filter(|r| r.preset.is_some())
        .collect();
    if !presets.is_empty() {
        chart
            .draw_series(
                presets
                    .iter()
                    .map(|r| TriangleMarker::new((r.gpu_ms, error(r)), 8, RED.filled())),
            )
            .map_err(err)?
            .label("peer preset")
            .legend(|(x, y)| TriangleMarker::new((x, y), 6, RED.filled()));
        chart
            .draw_series(presets.iter().map(|r| {
                Text::new(
                    format!(" {}", r.preset.as_deref().unwrap_or("")),
                    (r.gpu_ms, error(r)),
                    ("sans-serif", 13).into_font().color(&RED),
                )
            }))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// Draws one line per series (x sorted) with markers.
fn plot_lines(
    path: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &BTreeMap<String, Vec<(f64, f64)>>,
    log_y: bool,
) -> Result<(), String> {
    let all: Vec<(f64, f64)> = series
        .values()
        .flatten()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if all.is_empty() {
        return Ok(());
    }
    let (xlo, xhi) = padded(
        all.iter().map(|p| p.0).fold(f64::INFINITY, f64::min),
        all.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max),
        false,
    );
    let ylo = all.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let yhi = all.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let names: Vec<String> = series.keys().cloned().collect();
    let root = BitMapBackend::new(path, (1000, 680)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(title, ("sans-serif", 20))
        .margin(14)
        .x_label_area_size(46)
        .y_label_area_size(70);
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(x_desc)
                .y_desc(y_desc)
                .draw()
                .map_err(err)?;
            for n in &names {
                let color = technique_color(&names, n);
                let mut pts = series[n].clone();
                pts.retain(|(x, y)| x.is_finite() && y.is_finite() && (!log_y || *y > 0.0));
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                chart
                    .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                    .map_err(err)?
                    .label(n.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x - 8, y), (x + 8, y)], color.stroke_width(2))
                    });
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                    .map_err(err)?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(err)?;
        }};
    }
    if log_y && ylo > 0.0 {
        let (a, b) = padded(ylo, yhi, true);
        draw!(
            builder
                .build_cartesian_2d(xlo..xhi, (a..b).log_scale())
                .map_err(err)?
        );
    } else {
        draw!(
            builder
                .build_cartesian_2d(xlo..xhi, 0.0..(yhi * 1.12).max(1e-6))
                .map_err(err)?
        );
    }
    root.present().map_err(err)
}

fn plot_cost_vs_size(path: &Path, rows: &[Row]) -> Result<(), String> {
    let size_rows: Vec<&Row> = rows.iter().filter(|r| r.study == "size").collect();
    let Some(first) = size_rows.first() else {
        return Ok(());
    };
    let view = (first.scene.clone(), first.elevation_deg);
    let mut series: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for r in rows.iter().filter(|r| {
        (r.scene.clone(), r.elevation_deg) == view
            && r.preset.is_none()
            && r.params == "default"
            && r.height_scale_factor == 1.0
            && !r.shadows
            && !r.nothing_compared()
    }) {
        let mpix = r.width as f64 * r.height as f64 / 1e6;
        let s = series.entry(r.technique.clone()).or_default();
        if !s.iter().any(|p| p.0 == mpix) {
            s.push((mpix, r.gpu_ms));
        }
    }
    plot_lines(
        path,
        &format!(
            "cost vs image size: {}, {}",
            view.0,
            elevation_label(view.1)
        ),
        "image size (megapixels)",
        "cost: median timestamp interval (ms, log)",
        &series,
        true,
    )
}

fn plot_error_vs_elevation(
    path: &Path,
    scene: &str,
    rows: &[Row],
    metric: &str,
) -> Result<(), String> {
    let mut series: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for r in rows.iter().filter(|r| {
        r.study == "main"
            && r.scene == scene
            && (r.params == "default" || r.preset.is_some())
            && r.height_scale_factor == 1.0
            && !r.shadows
            && !r.nothing_compared()
    }) {
        if let (Some(e), Some(v)) = (r.elevation_deg, r.error) {
            series.entry(label(r)).or_default().push((e, v));
        }
    }
    plot_lines(
        path,
        &format!("{metric} vs view elevation: {scene} (defaults and presets)"),
        "view elevation above the plane (degrees)",
        metric,
        &series,
        false,
    )
}

/// (technique, param) pairs with more than one value among the rows.
pub fn gridded_params(rows: &[Row]) -> Vec<(String, String)> {
    let mut values: BTreeMap<(String, String), Vec<String>> = BTreeMap::new();
    for r in rows
        .iter()
        .filter(|r| r.preset.is_none() && r.params != "default")
    {
        for kv in r.params.split(';') {
            if let Some((k, v)) = kv.split_once('=') {
                let e = values
                    .entry((r.technique.clone(), k.to_string()))
                    .or_default();
                if !e.iter().any(|x| x == v) {
                    e.push(v.to_string());
                }
            }
        }
    }
    values
        .into_iter()
        .filter(|(_, v)| v.len() > 1)
        .map(|(k, _)| k)
        .collect()
}

fn plot_cost_vs_param(path: &Path, t: &str, p: &str, rows: &[Row]) -> Result<(), String> {
    let mut series: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for r in rows
        .iter()
        .filter(|r| r.technique == t && r.preset.is_none() && r.study == "main")
    {
        let mut x = None;
        let mut others = Vec::new();
        for kv in r.params.split(';') {
            match kv.split_once('=') {
                Some((k, v)) if k == p => x = v.parse::<f64>().ok(),
                Some(_) => others.push(kv),
                None => {}
            }
        }
        let Some(x) = x else { continue };
        let mut name = GroupKey::of(r).label();
        if !others.is_empty() {
            name = format!("{name} {}", others.join(";"));
        }
        series.entry(name).or_default().push((x, r.gpu_ms));
    }
    plot_lines(
        path,
        &format!("cost vs {t}.{p}"),
        &format!("{t}.{p}"),
        "cost: median timestamp interval (ms, log)",
        &series,
        true,
    )
}

#[cfg(test)]
mod cost_model_tests {
    use super::*;

    fn row(technique: &str, cpu: f64, fetches: f64, steps: f64, block8: f64) -> Row {
        Row {
            key: format!("bricks-plane/e30/512x512/hs1/shadows-off/{technique}/default"),
            study: "main".into(),
            scene: "bricks-plane".into(),
            elevation_deg: Some(30.0),
            width: 512,
            height: 512,
            height_scale_factor: 1.0,
            technique: technique.into(),
            params: "default".into(),
            cpu_ms: Some(cpu),
            compared_pixels: Some(100),
            fetches_per_pixel: Some(fetches),
            steps_mean: Some(steps),
            steps_max_block8: Some(block8),
            steps_max_block32: Some(block8 + 1.0),
            ..Default::default()
        }
    }

    #[test]
    fn ranks_share_ties_and_rank_correlation_is_one_for_the_same_order() {
        assert_eq!(ranks(&[3.0, 1.0, 3.0, 2.0]), vec![3, 1, 3, 2]);
        assert_eq!(rank_correlation(&[1, 2, 3], &[1, 2, 3]), Some(1.0));
        assert_eq!(rank_correlation(&[1, 2, 3], &[3, 2, 1]), Some(-1.0));
        assert_eq!(rank_correlation(&[1, 2, 3], &[1, 1, 1]), None);
    }

    #[test]
    fn the_table_sorts_by_device_cost_and_ranks_each_figure() {
        // maxmip costs most on the device but fetches least: its fetches
        // rank 1, its device cost 3; block8 orders as the device does.
        let rows = [
            row("maxmip", 9.0, 10.0, 40.0, 60.0),
            row("normal", 1.0, 12.0, 0.0, 0.0),
            row("pom", 3.0, 30.0, 20.0, 30.0),
        ];
        let md = cost_model_markdown("t", 5, &rows);
        let normal = md.find("| normal |").unwrap();
        let pom = md.find("| pom |").unwrap();
        let maxmip = md.find("| maxmip |").unwrap();
        assert!(normal < pom && pom < maxmip, "{md}");
        assert!(
            md.contains(
                "| maxmip | n/a | 9.00 (3) | 10.00 (1) | 40.00 (3) | 60.00 (3) | 61.00 (3) |"
            ),
            "{md}"
        );
        assert!(md.contains("steps_max_block8 1.00"), "{md}");
        assert!(md.contains("fetches_per_pixel -0.50"), "{md}");
    }
}
