//! `report.html`: one self-contained page per results folder (no network:
//! styles, the SVG plots and a few KB of script inline; images are files
//! beside it, linked relatively).
//!
//! Per scene view (and per device, when the rows come from several): a
//! Pareto plot of error against cost (log cost; FLIP mean or uv p99
//! selectable), every row a point, the frontier drawn; hovering or
//! clicking a point shows its technique, tunables, costs, error figures and
//! compared pixels, and clicking shows its render, the truth and its FLIP
//! map beside the plot (first: the view's most accurate frontier row). Then
//! the frontier table, the claims with their figures, the crossover and the
//! auto check where the sweep has them (their markdown as tables, their
//! plots), the other plots, and the rows with nothing compared, apart.
//! Every string from the rows or the sweep is escaped ([`escape`]); the
//! rows' data reaches the script as JSON with `<`, `>` and `&` escaped.

use super::claims;
use super::config::Study;
use super::frontier::{Point, frontier};
use super::groups::{GroupKey, groups};
use super::record::{Row, image_names, label};
use super::sweep::Sweep;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::Path;

/// What the page is built from.
pub struct Input<'a> {
    /// The sweep the rows were measured with.
    pub sweep: &'a Sweep,
    /// Every row, each with its device set.
    pub rows: &'a [Row],
    /// Facts for the page's head (commit, device, date, shards), in order.
    pub facts: Vec<(String, String)>,
    /// Notes of the report writers and the merge.
    pub notes: &'a [String],
    /// The folder the page is written to; images are looked up in it.
    pub dir: &'a Path,
    /// Per device, the folder (relative to `dir`, `""` or ending in `/`)
    /// holding that device's `frontier.md`, `claims.md`, crossover and
    /// auto check outputs and PNG plots.
    pub device_dirs: BTreeMap<String, String>,
}

/// `s` with `&`, `<`, `>`, `"` and `'` replaced by entities: safe in text
/// and in quoted attributes.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A row of the crossover or the auto check: those studies have their own
/// reports; the plots and the claims read the main and size studies.
fn side_study(r: &Row) -> bool {
    r.study == Study::Crossover.word() || r.study == Study::AutoCheck.word()
}

/// The row's device ("" where none is recorded).
fn device(r: &Row) -> &str {
    r.device.as_deref().unwrap_or("")
}

const PALETTE: [&str; 16] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf", "#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#3182bd",
];

const STYLE: &str = "body{font:14px/1.4 system-ui,sans-serif;margin:0 auto;max-width:1400px;padding:0 16px;color:#222}\
h1{font-size:24px}h2{font-size:19px;margin-top:28px;border-top:1px solid #ccc;padding-top:12px}h3{font-size:16px}\
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:2px 6px;vertical-align:top}\
th{background:#f2f2f2}td.n{text-align:right;font-variant-numeric:tabular-nums}\
.view{display:flex;flex-wrap:wrap;gap:12px;align-items:flex-start}\
svg.plot{background:#fff;border:1px solid #ccc}svg.plot circle.pt{cursor:pointer;stroke:#000;stroke-width:.5}\
svg.plot circle.sel{stroke-width:2.5}svg text{font:11px sans-serif}\
.info{min-width:260px;max-width:320px;font-size:13px}.info dt{font-weight:600;float:left;clear:left;margin-right:6px}\
.info dd{margin:0 0 2px 0}.imgs{display:flex;gap:8px}.imgs figure{margin:0;text-align:center;font-size:12px}\
.imgs img{width:180px;height:auto;image-rendering:pixelated;border:1px solid #ccc}\
.legend span{display:inline-block;margin-right:10px;font-size:12px}.legend i{display:inline-block;width:10px;height:10px;border-radius:5px;margin-right:3px}\
.v-confirmed{color:#1a7f37}.v-refuted{color:#cf222e}.v-mixed{color:#9a6700}.v-not{color:#777}\
.gallery img{width:300px;border:1px solid #ccc;margin:4px}pre{white-space:pre-wrap}.warn{color:#cf222e}";

const SCRIPT: &str = r#"(function(){
var data=JSON.parse(document.getElementById('report-data').textContent);
var metric='f';var pinned={};
function num(v,d){return v===null||v===undefined?'n/a':Number(v).toFixed(d);}
function info(v,i){var r=data.views[v].rows[i];var el=document.getElementById('info-'+v);
while(el.firstChild)el.removeChild(el.firstChild);
var dl=document.createElement('dl');
var f=[['technique',r.technique],['tunables',r.tunables],['cost gpu ms',num(r.gpu,3)+' ('+num(r.gpu_min,3)+' to '+num(r.gpu_max,3)+')'],
['cost cpu ms',num(r.cpu,3)],['wall ms',num(r.wall,3)],['FLIP mean',num(r.flip,5)],['FLIP p99',num(r.flip99,5)],
['uv p99 texels',num(r.uv99,3)],['uv p99 px',num(r.uvpx,3)],['compared pixels',r.px===null?'n/a':String(r.px)],
['hit/miss',num(r.hm,4)],['PSNR dB',num(r.psnr,2)],['SSIM',num(r.ssim,4)],['bytes',String(r.bytes)],
['on frontier',(r.front_f?'FLIP':'')+(r.front_f&&r.front_u?', ':'')+(r.front_u?'uv':'')||'no'],['key',r.key]];
if(data.devices>1)f.splice(2,0,['device',r.device]);
f.forEach(function(p){var dt=document.createElement('dt');dt.textContent=p[0];var dd=document.createElement('dd');dd.textContent=p[1];dl.appendChild(dt);dl.appendChild(dd);});
el.appendChild(dl);}
function images(v,i){var r=data.views[v].rows[i];['render','flip','truth'].forEach(function(n){
var fig=document.getElementById('img-'+v+'-'+n);if(!fig)return;var src=r.img&&r.img[n];
if(src){fig.hidden=false;fig.querySelector('a').href=src;fig.querySelector('img').src=src;}else{fig.hidden=true;}});
var cap=document.getElementById('chosen-'+v);if(cap)cap.textContent=r.label+(r.img?'':' (no images recorded)');}
function pin(v,i){pinned[v]=i;document.querySelectorAll('#plot-'+v+' circle.pt').forEach(function(c){c.classList.toggle('sel',Number(c.dataset.i)===i);});info(v,i);images(v,i);}
document.querySelectorAll('svg.plot circle.pt').forEach(function(c){var v=Number(c.dataset.v),i=Number(c.dataset.i);
c.addEventListener('mouseenter',function(){info(v,i);});
c.addEventListener('mouseleave',function(){if(pinned[v]!==undefined)info(v,pinned[v]);});
c.addEventListener('click',function(){pin(v,i);});});
function setMetric(m){metric=m;document.querySelectorAll('svg.plot circle.pt').forEach(function(c){var y=m==='f'?c.dataset.yf:c.dataset.yu;
if(y===''){c.style.display='none';}else{c.style.display='';c.setAttribute('cy',y);}});
document.querySelectorAll('svg.plot [data-m]').forEach(function(g){g.style.display=g.dataset.m===m?'':'none';});}
var sel=document.getElementById('metric');if(sel)sel.addEventListener('change',function(){setMetric(sel.value);});
data.views.forEach(function(view,v){if(view.chosen!==null)pin(v,view.chosen);});
setMetric('f');
window.addEventListener('load',function(){var ok=0,bad=0;document.querySelectorAll('img').forEach(function(i){if(i.complete&&i.naturalWidth>0)ok++;else bad++;});
document.body.dataset.imagesLoaded=String(ok);document.body.dataset.imagesBroken=String(bad);
if(bad){var w=document.getElementById('img-warning');w.textContent=bad+' image(s) did not load';w.hidden=false;}});
})();"#;

/// One plotted view: its device, its key and its rows.
struct View<'a> {
    device: String,
    key: GroupKey,
    rows: Vec<&'a Row>,
}

/// The page's views: each device's rows by scene view, ordered by view,
/// then device, so a view's plots on several devices sit together.
fn views<'a>(rows: &'a [Row]) -> Vec<View<'a>> {
    let mut by: BTreeMap<(GroupKey, String), Vec<&'a Row>> = BTreeMap::new();
    let devices: BTreeSet<&str> = rows.iter().map(device).collect();
    for d in devices {
        let mine: Vec<Row> = rows.iter().filter(|r| device(r) == d).cloned().collect();
        for (g, rs) in groups(&mine) {
            let keys: BTreeSet<&str> = rs.iter().map(|r| r.key.as_str()).collect();
            let picked: Vec<&'a Row> = rows
                .iter()
                .filter(|r| device(r) == d && keys.contains(r.key.as_str()))
                .collect();
            by.insert((g, d.to_string()), picked);
        }
    }
    by.into_iter()
        .map(|((key, device), rows)| View { device, key, rows })
        .collect()
}

/// The keys of the rows on their view's FLIP or uv frontier.
pub fn frontier_keys(rows: &[Row]) -> BTreeSet<String> {
    let mut keys = BTreeSet::new();
    for v in views(rows) {
        for i in frontier_of(&v.rows, flip).union(&frontier_of(&v.rows, uv)) {
            keys.insert(v.rows[*i].key.clone());
        }
    }
    keys
}

/// The keys of the row each view shows first (see [`page`]).
pub fn chosen_keys(rows: &[Row]) -> BTreeSet<String> {
    views(rows)
        .iter()
        .filter_map(|v| chosen(&v.rows).map(|i| v.rows[i].key.clone()))
        .collect()
}

/// The row a view shows first: the most accurate on its FLIP frontier.
fn chosen(rows: &[&Row]) -> Option<usize> {
    frontier_of(rows, flip)
        .into_iter()
        .min_by(|&a, &b| rows[a].flip_mean.total_cmp(&rows[b].flip_mean))
}

/// The frontier of `rows` under `error` (indices into `rows`).
fn frontier_of(rows: &[&Row], error: impl Fn(&Row) -> Option<f64>) -> BTreeSet<usize> {
    let pts: Vec<Point> = rows
        .iter()
        .enumerate()
        .map(|(index, r)| Point {
            cost: r.gpu_ms,
            error: error(r).unwrap_or(f64::NAN),
            index,
        })
        .collect();
    frontier(&pts).into_iter().collect()
}

fn uv(r: &Row) -> Option<f64> {
    r.uv_p99_texels.filter(|v| v.is_finite())
}

fn flip(r: &Row) -> Option<f64> {
    Some(r.flip_mean).filter(|v| v.is_finite())
}

/// A number for the script's data: `null` where it is not finite.
fn json_num(v: Option<f64>) -> serde_json::Value {
    v.filter(|v| v.is_finite())
        .and_then(serde_json::Number::from_f64)
        .map_or(serde_json::Value::Null, serde_json::Value::Number)
}

/// The row's images that exist in `dir`, as links relative to it.
fn row_images(dir: &Path, r: &Row) -> Option<serde_json::Value> {
    let (render, flip, truth) = image_names(&r.key);
    [&render, &flip, &truth]
        .iter()
        .all(|p| dir.join(p).is_file())
        .then(|| serde_json::json!({"render": render, "flip": flip, "truth": truth}))
}

/// The script's data for one view, and the index of the row shown first
/// (the most accurate on the FLIP frontier).
fn view_data(dir: &Path, v: &View) -> (serde_json::Value, Option<usize>) {
    let ff = frontier_of(&v.rows, flip);
    let fu = frontier_of(&v.rows, uv);
    let rows: Vec<serde_json::Value> = v
        .rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            serde_json::json!({
                "key": r.key, "label": label(r), "device": device(r), "technique": r.technique,
                "tunables": r.preset.as_ref().map_or(r.params.clone(), |p| format!("preset {p} ({})", r.params)),
                "gpu": json_num(Some(r.gpu_ms)), "gpu_min": json_num(Some(r.gpu_ms_min)),
                "gpu_max": json_num(Some(r.gpu_ms_max)), "cpu": json_num(r.cpu_ms),
                "wall": json_num(Some(r.wall_ms)), "flip": json_num(Some(r.flip_mean)),
                "flip99": json_num(Some(r.flip_p99)), "uv99": json_num(r.uv_p99_texels),
                "uvpx": json_num(r.uv_p99_pixels), "px": r.compared_pixels,
                "hm": json_num(Some(r.hit_miss_disagreement)), "psnr": json_num(r.psnr),
                "ssim": json_num(Some(r.ssim)), "bytes": r.bytes_total,
                "front_f": ff.contains(&i), "front_u": fu.contains(&i),
                "img": row_images(dir, r),
            })
        })
        .collect();
    let chosen = chosen(&v.rows);
    (
        serde_json::json!({"label": v.key.label(), "device": v.device, "rows": rows, "chosen": chosen}),
        chosen,
    )
}

/// Plot geometry: the SVG's size and the plotting rectangle.
const W: f64 = 520.0;
const H: f64 = 340.0;
const LEFT: f64 = 62.0;
const RIGHT: f64 = 12.0;
const TOP: f64 = 12.0;
const BOTTOM: f64 = 40.0;

/// A log axis over the positive `values`, padded; `(lo, hi)` in log10.
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v.log10()), b.max(v.log10()))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06).max(0.05);
    (lo - pad, hi + pad)
}

/// Tick values of a log axis over `[lo, hi]` (log10): 1, 2 and 5 times the
/// powers of ten inside it.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for e in (lo.floor() as i32)..=(hi.ceil() as i32) {
        for m in [1.0, 2.0, 5.0] {
            let v = m * 10f64.powi(e);
            if (lo..=hi).contains(&v.log10()) {
                out.push(v);
            }
        }
    }
    out
}

/// Five tick values of a linear axis from 0 to `hi`, at a 1-2-5 step.
fn lin_ticks(hi: f64) -> Vec<f64> {
    let raw = hi / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(raw);
    (0..=5)
        .map(|i| i as f64 * step)
        .filter(|v| *v <= hi * 1.0001)
        .collect()
}

fn tick_label(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// The y axis of one metric: the top of its range and the pixel of a value.
struct YAxis {
    hi: f64,
}

impl YAxis {
    fn of(values: impl Iterator<Item = Option<f64>>) -> YAxis {
        let hi = values.flatten().fold(0.0f64, f64::max);
        YAxis {
            hi: if hi > 0.0 { hi * 1.08 } else { 1.0 },
        }
    }
    fn px(&self, v: f64) -> f64 {
        TOP + (H - TOP - BOTTOM) * (1.0 - (v / self.hi).clamp(0.0, 1.0))
    }
}

/// The SVG plot of view `vi`: every row a point (hidden under uv p99 where
/// the row has none), both metrics' axes and frontiers, one shown at a time.
fn plot(vi: usize, v: &View, colors: &BTreeMap<String, &str>) -> String {
    let (lo, hi) = log_range(v.rows.iter().map(|r| r.gpu_ms));
    let x = |c: f64| {
        let l = if c.is_finite() && c > 0.0 {
            c.log10()
        } else {
            lo
        };
        LEFT + (W - LEFT - RIGHT) * ((l - lo) / (hi - lo)).clamp(0.0, 1.0)
    };
    let yf = YAxis::of(v.rows.iter().map(|r| flip(r)));
    let yu = YAxis::of(v.rows.iter().map(|r| uv(r)));
    let mut s = format!(
        "<svg class=\"plot\" id=\"plot-{vi}\" data-points=\"{}\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\" role=\"img\">",
        v.rows.len()
    );
    let (x0, x1, y0, y1) = (LEFT, W - RIGHT, TOP, H - BOTTOM);
    let _ = write!(
        s,
        "<rect x=\"{x0}\" y=\"{y0}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#999\"/>",
        x1 - x0,
        y1 - y0
    );
    for t in log_ticks(lo, hi) {
        let px = x(t);
        let _ = write!(
            s,
            "<line x1=\"{px:.1}\" y1=\"{y1}\" x2=\"{px:.1}\" y2=\"{y0}\" stroke=\"#eee\"/><text x=\"{px:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            y1 + 14.0,
            tick_label(t)
        );
    }
    let _ = write!(
        s,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">cost: median GPU timestamp interval, ms (log)</text>",
        (x0 + x1) / 2.0,
        H - 6.0
    );
    for (m, axis, name) in [("f", &yf, "FLIP mean"), ("u", &yu, "uv p99, texels")] {
        let _ = write!(s, "<g data-m=\"{m}\">");
        for t in lin_ticks(axis.hi) {
            let py = axis.px(t);
            let _ = write!(
                s,
                "<line x1=\"{x0}\" y1=\"{py:.1}\" x2=\"{x1}\" y2=\"{py:.1}\" stroke=\"#eee\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
                x0 - 4.0,
                py + 4.0,
                tick_label(t)
            );
        }
        let _ = write!(
            s,
            "<text transform=\"translate(14 {}) rotate(-90)\" text-anchor=\"middle\">{name}</text>",
            (y0 + y1) / 2.0
        );
        let metric: fn(&Row) -> Option<f64> = if m == "f" { flip } else { uv };
        let mut front: Vec<&Row> = frontier_of(&v.rows, metric)
            .into_iter()
            .map(|i| v.rows[i])
            .collect();
        front.sort_by(|a, b| a.gpu_ms.total_cmp(&b.gpu_ms));
        let pts: Vec<String> = front
            .iter()
            .filter_map(|r| metric(r).map(|e| format!("{:.1},{:.1}", x(r.gpu_ms), axis.px(e))))
            .collect();
        let _ = write!(
            s,
            "<polyline class=\"fr\" points=\"{}\" fill=\"none\" stroke=\"#000\" stroke-width=\"1.5\"/></g>",
            pts.join(" ")
        );
    }
    for (i, r) in v.rows.iter().enumerate() {
        let cy_f = flip(r).map_or(String::new(), |e| format!("{:.1}", yf.px(e)));
        let cy_u = uv(r).map_or(String::new(), |e| format!("{:.1}", yu.px(e)));
        let color = colors.get(&r.technique).copied().unwrap_or("#000");
        let _ = write!(
            s,
            "<circle class=\"pt\" data-v=\"{vi}\" data-i=\"{i}\" data-yf=\"{cy_f}\" data-yu=\"{cy_u}\" cx=\"{:.1}\" cy=\"{}\" r=\"{}\" fill=\"{color}\"><title>{}</title></circle>",
            x(r.gpu_ms),
            if cy_f.is_empty() { "0" } else { &cy_f },
            if r.preset.is_some() { 5.5 } else { 4.0 },
            escape(&label(r))
        );
    }
    s.push_str("</svg>");
    s
}

/// `text` as HTML, where `markdown` written by the report modules uses
/// only headings, tables, quotes, list items and paragraphs, with `code`
/// and **bold** inline.
pub fn markdown_html(text: &str) -> String {
    fn inline(s: &str) -> String {
        let mut out = String::new();
        let mut code = false;
        for (i, part) in escape(s).split('`').enumerate() {
            if i > 0 {
                out.push_str(if code { "</code>" } else { "<code>" });
                code = !code;
            }
            let mut bold = false;
            for (j, b) in part.split("**").enumerate() {
                if j > 0 {
                    out.push_str(if bold { "</b>" } else { "<b>" });
                    bold = !bold;
                }
                out.push_str(b);
            }
            if bold {
                out.push_str("</b>");
            }
        }
        if code {
            out.push_str("</code>");
        }
        out
    }
    let mut out = String::new();
    let mut table = false;
    let mut header = false;
    for line in text.lines() {
        let t = line.trim();
        if table && !t.starts_with('|') {
            out.push_str("</table>\n");
            table = false;
        }
        if let Some(cells) = t.strip_prefix('|') {
            if !table {
                out.push_str("<table>");
                table = true;
                header = true;
            }
            let cells: Vec<&str> = cells.trim_end_matches('|').split('|').collect();
            if cells
                .iter()
                .all(|c| c.trim().trim_matches(':').chars().all(|ch| ch == '-'))
            {
                continue;
            }
            let tag = if header { "th" } else { "td" };
            header = false;
            out.push_str("<tr>");
            for c in cells {
                let _ = write!(out, "<{tag}>{}</{tag}>", inline(c.trim()));
            }
            out.push_str("</tr>\n");
        } else if let Some(h) = t.strip_prefix('#') {
            let level = 3 + h.chars().take_while(|c| *c == '#').count().min(2);
            let _ = writeln!(
                out,
                "<h{level}>{}</h{level}>",
                inline(h.trim_start_matches('#').trim())
            );
        } else if let Some(q) = t.strip_prefix('>') {
            let _ = writeln!(out, "<blockquote>{}</blockquote>", inline(q.trim()));
        } else if let Some(li) = t.strip_prefix("- ") {
            let _ = writeln!(out, "<p>&bull; {}</p>", inline(li));
        } else if !t.is_empty() {
            let _ = writeln!(out, "<p>{}</p>", inline(t));
        }
    }
    if table {
        out.push_str("</table>\n");
    }
    out
}

/// The frontier table of one view: its FLIP frontier rows by cost.
fn frontier_table(v: &View, devices: usize) -> String {
    let mut front: Vec<&Row> = frontier_of(&v.rows, flip)
        .into_iter()
        .map(|i| v.rows[i])
        .collect();
    front.sort_by(|a, b| a.gpu_ms.total_cmp(&b.gpu_ms));
    let dev_head = if devices > 1 { "<th>device</th>" } else { "" };
    let mut s = format!(
        "<table class=\"frontier\"><tr>{dev_head}<th>technique</th><th>tunables</th><th>gpu ms</th><th>cpu ms</th><th>FLIP mean</th><th>uv p99 texels</th><th>compared pixels</th><th>bytes</th></tr>"
    );
    let opt = |v: Option<f64>, d: usize| v.map_or("n/a".into(), |v| format!("{v:.d$}"));
    for r in front {
        let dev = if devices > 1 {
            format!("<td>{}</td>", escape(device(r)))
        } else {
            String::new()
        };
        let _ = write!(
            s,
            "<tr>{dev}<td>{}</td><td>{}</td><td class=\"n\">{:.3}</td><td class=\"n\">{}</td><td class=\"n\">{:.5}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td></tr>",
            escape(&r.technique),
            escape(
                &r.preset
                    .as_ref()
                    .map_or(r.params.clone(), |p| format!("preset {p}"))
            ),
            r.gpu_ms,
            opt(r.cpu_ms, 3),
            r.flip_mean,
            opt(r.uv_p99_texels, 3),
            r.compared_pixels.map_or("n/a".into(), |p| p.to_string()),
            r.bytes_total
        );
    }
    s.push_str("</table>");
    s
}

/// One view's section: heading, legend, plot, the point's details, the
/// chosen row's images and the frontier table.
fn view_section(
    vi: usize,
    v: &View,
    chosen: Option<&Row>,
    input: &Input,
    colors: &BTreeMap<String, &str>,
    devices: usize,
) -> String {
    let title = if devices > 1 {
        format!("{} — {}", v.key.label(), v.device)
    } else {
        v.key.label()
    };
    let mut s = format!(
        "<section class=\"view-section\" id=\"view-{vi}\" data-view=\"{}\" data-device=\"{}\" data-rows=\"{}\"><h2>{}</h2>",
        escape(&v.key.label()),
        escape(&v.device),
        v.rows.len(),
        escape(&title)
    );
    let techniques: BTreeSet<&str> = v.rows.iter().map(|r| r.technique.as_str()).collect();
    s.push_str("<div class=\"legend\">");
    for t in techniques {
        let _ = write!(
            s,
            "<span><i style=\"background:{}\"></i>{}</span>",
            colors.get(t).copied().unwrap_or("#000"),
            escape(t)
        );
    }
    let _ = write!(
        s,
        "<span>{} configurations; larger points: peer presets; line: Pareto frontier</span></div><div class=\"view\">{}<div class=\"info\" id=\"info-{vi}\"><p>Hover or click a point.</p></div>",
        v.rows.len(),
        plot(vi, v, colors)
    );
    let images = chosen.and_then(|r| row_images(input.dir, r).map(|_| r));
    let _ = write!(
        s,
        "<div><div>Images of: <b id=\"chosen-{vi}\">{}</b></div><div class=\"imgs\">",
        chosen.map_or("no row".into(), |r| escape(&label(r)))
    );
    match images {
        Some(r) => {
            let (render, flip_map, truth) = image_names(&r.key);
            for (n, path, caption) in [
                ("render", render, "render"),
                ("truth", truth, "truth"),
                ("flip", flip_map, "FLIP error map"),
            ] {
                let p = escape(&path);
                let _ = write!(
                    s,
                    "<figure id=\"img-{vi}-{n}\"><a href=\"{p}\"><img src=\"{p}\" alt=\"{caption}\"></a><figcaption>{caption}</figcaption></figure>"
                );
            }
        }
        None => s.push_str("<p>No images recorded for this view's rows (results written before the sweep kept them).</p>"),
    }
    s.push_str("</div></div></div><h3>Frontier (FLIP mean)</h3>");
    s.push_str(&frontier_table(v, devices));
    s.push_str("</section>\n");
    s
}

/// The claims of each device's rows: verdict and figures.
fn claims_section(input: &Input, devices: &[String]) -> String {
    let many = devices.len() > 1;
    let mut s = format!(
        "<section id=\"claims\"><h2>The survey's claims</h2><table class=\"claims\"><tr>{}<th>claim</th><th>method</th><th>verdict</th><th>figures</th></tr>",
        if many { "<th>device</th>" } else { "" }
    );
    for d in devices {
        let rows: Vec<Row> = input
            .rows
            .iter()
            .filter(|r| device(r) == d && !side_study(r))
            .cloned()
            .collect();
        for e in claims::evaluate(&rows) {
            let word = e.finding.verdict.word();
            let _ = write!(
                s,
                "<tr>{}<td>{}</td><td>{}</td><td class=\"v-{}\">{}</td><td>{}</td></tr>",
                if many {
                    format!("<td>{}</td>", escape(d))
                } else {
                    String::new()
                },
                escape(e.claim.id),
                escape(e.claim.method),
                word.split(' ').next().unwrap_or(word),
                escape(word),
                escape(&e.finding.evidence)
            );
        }
    }
    s.push_str("</table>");
    for d in devices {
        let dir = input.device_dirs.get(d).map_or("", String::as_str);
        if let Some(cross) = read_text(&input.dir.join(dir).join("claims.md"))
            .and_then(|t| t.find("\n## Crossover").map(|at| t[at..].to_string()))
        {
            s.push_str(&markdown_html(&cross));
        }
    }
    s.push_str("</section>\n");
    s
}

/// A report file written beside the page (`None`: not written).
fn read_text(path: &Path) -> Option<String> {
    crate::io::read_input_text(path, super::record::MAX_META_BYTES).ok()
}

/// The PNG files of `dir` (relative to `base`) whose names start with
/// `prefix`, sorted.
fn pngs(base: &Path, dir: &str, prefix: &str, except: &[&str]) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(base.join(dir)) else {
        return Vec::new();
    };
    let mut out: Vec<String> = entries
        .flatten()
        .filter_map(|e| e.file_name().to_str().map(String::from))
        .filter(|n| n.starts_with(prefix) && n.ends_with(".png") && !n.starts_with('.'))
        .filter(|n| !except.iter().any(|x| n.starts_with(x)))
        .map(|n| format!("{dir}{n}"))
        .collect();
    out.sort();
    out
}

fn gallery(paths: &[String]) -> String {
    let mut s = String::from("<div class=\"gallery\">");
    for p in paths {
        let p = escape(p);
        let _ = write!(s, "<a href=\"{p}\"><img src=\"{p}\" alt=\"{p}\"></a>");
    }
    s.push_str("</div>");
    s
}

/// The crossover, the auto check and the other plots, per device, where
/// their outputs exist.
fn studies_sections(input: &Input, devices: &[String]) -> String {
    let mut s = String::new();
    let many = devices.len() > 1;
    for d in devices {
        let dir = input.device_dirs.get(d).map_or("", String::as_str);
        let on = if many {
            format!(" — {}", escape(d))
        } else {
            String::new()
        };
        if let Some(md) = read_text(&input.dir.join(dir).join("crossover.md")) {
            let _ = write!(s, "<section id=\"crossover\"><h2>Crossover{on}</h2>");
            s.push_str(&gallery(&pngs(input.dir, dir, "crossover__", &[])));
            s.push_str(&markdown_html(&md));
            s.push_str("</section>\n");
        }
        if let Some(md) = read_text(&input.dir.join(dir).join("auto.md")) {
            let _ = write!(s, "<section id=\"auto-check\"><h2>Auto check{on}</h2>");
            s.push_str(&gallery(&pngs(input.dir, dir, "auto", &[])));
            s.push_str(&markdown_html(&md));
            s.push_str("</section>\n");
        }
        let other = pngs(
            input.dir,
            dir,
            "",
            &["error-vs-cost__", "crossover__", "auto"],
        );
        if !other.is_empty() {
            let _ = write!(s, "<section id=\"plots\"><h2>Other plots{on}</h2>");
            s.push_str(&gallery(&other));
            s.push_str("</section>\n");
        }
    }
    s
}

/// The page's head: title, facts, notes and the metric selector.
fn head(input: &Input) -> String {
    let mut s = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>asperity sweep {}</title><style>{STYLE}</style></head><body><h1>asperity sweep: {}</h1><table class=\"facts\">",
        escape(&input.sweep.name),
        escape(&input.sweep.name)
    );
    for (k, v) in &input.facts {
        let _ = write!(s, "<tr><th>{}</th><td>{}</td></tr>", escape(k), escape(v));
    }
    s.push_str("</table>");
    for n in input.notes {
        let _ = write!(s, "<p class=\"note\">Note: {}</p>", escape(n));
    }
    s.push_str("<p class=\"warn\" id=\"img-warning\" hidden></p><p><label>Error axis: <select id=\"metric\"><option value=\"f\">FLIP mean (whole frame)</option><option value=\"u\">uv p99 landing error (texels)</option></select></label> Cost: the median GPU timestamp interval of the measured pass, log scale.</p>");
    s
}

/// The whole page.
pub fn page(input: &Input) -> String {
    let rows: Vec<Row> = input
        .rows
        .iter()
        .filter(|r| !side_study(r))
        .cloned()
        .collect();
    // Every row's device: the crossover and the auto check report on
    // devices whose rows have no main view.
    let devices: Vec<String> = input
        .rows
        .iter()
        .map(|r| device(r).to_string())
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let names: BTreeSet<&str> = rows.iter().map(|r| r.technique.as_str()).collect();
    let colors: BTreeMap<String, &str> = names
        .iter()
        .enumerate()
        .map(|(i, n)| (n.to_string(), PALETTE[i % PALETTE.len()]))
        .collect();
    let views = views(&rows);
    let mut s = head(input);
    s.push_str("<nav><b>Views:</b> ");
    for (vi, v) in views.iter().enumerate() {
        let name = if devices.len() > 1 {
            format!("{} ({})", v.key.label(), v.device)
        } else {
            v.key.label()
        };
        let _ = write!(s, "<a href=\"#view-{vi}\">{}</a> · ", escape(&name));
    }
    s.push_str("<a href=\"#claims\">claims</a></nav>\n");
    let mut data = Vec::new();
    for (vi, v) in views.iter().enumerate() {
        let (d, chosen) = view_data(input.dir, v);
        data.push(d);
        s.push_str(&view_section(
            vi,
            v,
            chosen.map(|i| v.rows[i]),
            input,
            &colors,
            devices.len(),
        ));
    }
    s.push_str(&claims_section(input, &devices));
    s.push_str(&studies_sections(input, &devices));
    let empty: Vec<&Row> = rows
        .iter()
        .filter(|r| r.study == "main" && r.nothing_compared())
        .collect();
    if !empty.is_empty() {
        s.push_str("<section id=\"nothing-compared\"><h2>Nothing compared (left out of every plot, frontier and claim)</h2><p>No pixel where the render and the truth hit the same object.</p><ul>");
        for r in empty {
            let _ = write!(
                s,
                "<li><code>{}</code> {}</li>",
                escape(&r.key),
                escape(device(r))
            );
        }
        s.push_str("</ul></section>\n");
    }
    let json = serde_json::json!({"views": data, "devices": devices.len()}).to_string();
    let json = json
        .replace('&', "\\u0026")
        .replace('<', "\\u003c")
        .replace('>', "\\u003e");
    let _ = writeln!(
        s,
        "<script type=\"application/json\" id=\"report-data\">{json}</script><script>{SCRIPT}</script></body></html>"
    );
    s
}

/// Writes `input.dir/report.html`.
pub fn write(input: &Input) -> Result<(), String> {
    crate::io::write_atomic(&input.dir.join("report.html"), page(input).as_bytes())
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_leaves_no_markup() {
        assert_eq!(
            escape("<a href=\"x\">'&'</a>"),
            "&lt;a href=&quot;x&quot;&gt;&#39;&amp;&#39;&lt;/a&gt;"
        );
    }

    #[test]
    fn markdown_tables_headings_and_inline_marks_become_escaped_html() {
        let h = markdown_html("## T <x>\n\n| a | `b` |\n|---|---:|\n| **1** | 2 |\ntext & more");
        assert_eq!(
            h,
            "<h4>T &lt;x&gt;</h4>\n<table><tr><th>a</th><th><code>b</code></th></tr>\n<tr><td><b>1</b></td><td>2</td></tr>\n</table>\n<p>text &amp; more</p>\n"
        );
    }

    #[test]
    fn ticks_fall_inside_their_ranges() {
        assert_eq!(log_ticks(-0.1, 1.1), vec![1.0, 2.0, 5.0, 10.0]);
        let t = lin_ticks(0.11);
        assert_eq!(t.len(), 3, "{t:?}");
        assert!(
            (t[1] - 0.05).abs() < 1e-12 && (t[2] - 0.1).abs() < 1e-12,
            "{t:?}"
        );
    }
}
