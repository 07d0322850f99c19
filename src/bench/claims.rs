//! The survey's claims (`shared/seed/DIGEST.md`), each checked against the
//! sweep's rows: the number that confirms or refutes it, and the verdict.
//!
//! Each claim quotes the digest verbatim, names the techniques its
//! measurement needs, and states its threshold in [`CLAIMS`]. A claim whose
//! technique is not registered says so ("not measured: technique X not
//! implemented"); a claim no measurement can settle says that instead. The
//! figures compare techniques on the same scene view, as ratios measured in
//! one run, since absolute lavapipe times are not GPU numbers.

use super::config::Study;
use super::groups::{GroupKey, frontier_rows, groups};
use super::record::{Row, truth_key_of};
use super::sweep::Sweep;
use crate::technique;

/// A claim's outcome against the sweep's rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// The measured figures agree with the claim.
    Confirmed,
    /// The measured figures contradict the claim.
    Refuted,
    /// The numbers point both ways (stated why).
    Mixed,
    /// No row settles it: a technique it needs is not registered, the sweep lacks the axis, or no
    /// measurement can decide it.
    NotMeasured,
}

impl Verdict {
    /// The verdict as printed in `claims.md`: `confirmed`, `refuted`, `mixed` or `not measured`.
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Confirmed => "confirmed",
            Verdict::Refuted => "refuted",
            Verdict::Mixed => "mixed",
            Verdict::NotMeasured => "not measured",
        }
    }
}

/// A claim's verdict and the numbers behind it.
#[derive(Clone, Debug)]
pub struct Finding {
    /// What the rows say about the claim.
    pub verdict: Verdict,
    /// The measured figure(s), or why there is none.
    pub evidence: String,
}

/// One survey claim: the digest's words, the techniques it needs and how the rows decide it.
pub struct Claim {
    /// Short stable identifier (`bit-depth`, ...), the claim's heading in `claims.md`.
    pub id: &'static str,
    /// The survey method the claim is about (`normal mapping`, `VDM`, `maps`, ...).
    pub method: &'static str,
    /// Verbatim from the digest (whitespace aside).
    pub quote: &'static str,
    /// Techniques the measurement needs (all registered, else not measured).
    pub needs: &'static [&'static str],
    /// How it is measured and what decides the verdict.
    pub test: &'static str,
    eval: fn(&[Row]) -> Finding,
}

fn not_measured(why: impl Into<String>) -> Finding {
    Finding {
        verdict: Verdict::NotMeasured,
        evidence: why.into(),
    }
}

/// Main-study rows of `t` at its defaults (no preset, as authored, shadows off).
fn defaults<'a>(rows: &'a [Row], t: &str) -> Vec<&'a Row> {
    rows.iter()
        .filter(|r| {
            r.study == "main"
                && r.technique == t
                && r.params == "default"
                && r.preset.is_none()
                && r.height_scale_factor == 1.0
                && !r.shadows
        })
        .collect()
}

/// Default rows of `a` and `b` on the same scene view.
fn pairs<'a>(rows: &'a [Row], a: &str, b: &str) -> Vec<(&'a Row, &'a Row)> {
    let bs = defaults(rows, b);
    defaults(rows, a)
        .into_iter()
        .filter_map(|ra| {
            bs.iter()
                .find(|rb| GroupKey::of(rb) == GroupKey::of(ra))
                .map(|rb| (ra, *rb))
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 { a / b } else { f64::NAN }
}

/// Median over views of `f(a)/f(b)`, with the count and range.
fn ratio_summary(
    rows: &[Row],
    a: &str,
    b: &str,
    f: fn(&Row) -> f64,
) -> Option<(f64, usize, f64, f64)> {
    let rs: Vec<f64> = pairs(rows, a, b)
        .iter()
        .map(|(x, y)| ratio(f(x), f(y)))
        .filter(|r| r.is_finite())
        .collect();
    let lo = rs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = rs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    median(rs.clone()).map(|m| (m, rs.len(), lo, hi))
}

/// Rows with nothing compared never reach a claim ([`evaluate`] drops
/// them), so `None` here is a row written before `compared_pixels` was.
fn uv_p99(r: &Row) -> f64 {
    r.uv_p99_texels.unwrap_or(f64::NAN)
}

/// [`uv_p99`] as a denominator: at least 1e-3 texels, still NaN when absent.
fn uv_p99_floored(r: &Row) -> f64 {
    r.uv_p99_texels.map_or(f64::NAN, |v| v.max(1e-3))
}

fn cost(r: &Row) -> f64 {
    r.gpu_ms
}
fn flip(r: &Row) -> f64 {
    r.flip_mean
}

fn no_rows(a: &str, b: &str) -> Finding {
    not_measured(format!(
        "not measured: no scene view of this sweep has both {a} and {b} at their defaults"
    ))
}

/// A "cheaper than or about as cheap as" claim: median cost ratio against
/// `bound` (confirmed at or below it, refuted above `1.5 * bound`).
fn cost_claim(rows: &[Row], a: &str, b: &str, bound: f64) -> Finding {
    let Some((m, n, lo, hi)) = ratio_summary(rows, a, b, cost) else {
        return no_rows(a, b);
    };
    Finding {
        verdict: if m <= bound {
            Verdict::Confirmed
        } else if m > 1.5 * bound {
            Verdict::Refuted
        } else {
            Verdict::Mixed
        },
        evidence: format!(
            "cost {a}/{b} = {m:.3} (median of {n} scene views, range {lo:.3}–{hi:.3}); threshold {bound}"
        ),
    }
}

/// An "a is more wrong than b" claim on FLIP mean.
fn worse_claim(rows: &[Row], a: &str, b: &str, factor: f64) -> Finding {
    let Some((m, n, lo, hi)) = ratio_summary(rows, a, b, flip) else {
        return no_rows(a, b);
    };
    let worse = pairs(rows, a, b)
        .iter()
        .filter(|(x, y)| x.flip_mean > factor * y.flip_mean)
        .count();
    Finding {
        verdict: if worse * 2 > n && m > factor {
            Verdict::Confirmed
        } else if m < 1.0 {
            Verdict::Refuted
        } else {
            Verdict::Mixed
        },
        evidence: format!(
            "FLIP mean {a}/{b} = {m:.3} (median of {n} views, range {lo:.3}–{hi:.3}); {a} worse by more than {factor}x in {worse} of {n}"
        ),
    }
}

/// Rows of `t` on `scene` at the lowest and highest elevation measured.
fn elevation_extremes<'a>(rows: &'a [Row], t: &str, scene: &str) -> Option<(&'a Row, &'a Row)> {
    let mut rs: Vec<&Row> = defaults(rows, t)
        .into_iter()
        .filter(|r| r.scene == scene && r.elevation_deg.is_some())
        .collect();
    rs.sort_by(|a, b| {
        a.elevation_deg
            .partial_cmp(&b.elevation_deg)
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    match (rs.first(), rs.last()) {
        (Some(lo), Some(hi)) if lo.key != hi.key => Some((lo, hi)),
        _ => None,
    }
}

/// A "fails at grazing angles" claim: p99 uv error at the lowest elevation
/// over the highest, on the first plane scene with several elevations.
fn grazing_claim(rows: &[Row], t: &str, factor: f64) -> Finding {
    let mut scenes: Vec<&str> = defaults(rows, t)
        .iter()
        .filter(|r| r.elevation_deg.is_some())
        .map(|r| r.scene.as_str())
        .collect();
    scenes.sort();
    scenes.dedup();
    let mut parts = Vec::new();
    let mut grows = 0;
    for s in &scenes {
        if let Some((lo, hi)) = elevation_extremes(rows, t, s) {
            let r = ratio(uv_p99(lo), uv_p99_floored(hi));
            if r >= factor {
                grows += 1;
            }
            parts.push(format!(
                "{s}: uv p99 {:.3} texels at {}° vs {:.3} at {}° ({r:.1}x)",
                uv_p99(lo),
                lo.elevation_deg.unwrap_or(0.0),
                uv_p99(hi),
                hi.elevation_deg.unwrap_or(0.0)
            ));
        }
    }
    if parts.is_empty() {
        return not_measured(format!(
            "not measured: {t} has no plane scene with two or more elevations in this sweep"
        ));
    }
    Finding {
        verdict: if grows == parts.len() {
            Verdict::Confirmed
        } else if grows == 0 {
            Verdict::Refuted
        } else {
            Verdict::Mixed
        },
        evidence: format!("{}; threshold {factor}x", parts.join("; ")),
    }
}

fn gouraud_wrong(rows: &[Row]) -> Finding {
    let planes: Vec<Row> = rows
        .iter()
        .filter(|r| r.elevation_deg.is_some())
        .cloned()
        .collect();
    worse_claim(&planes, "vertex-lit", "pixel-lit", 1.1)
}

fn denser_helps(rows: &[Row]) -> Finding {
    // Planes are two triangles; the sphere is 128x64 quads.
    let split = |curved: bool| -> Vec<Row> {
        rows.iter()
            .filter(|r| r.elevation_deg.is_none() == curved)
            .cloned()
            .collect()
    };
    let (Some((dense, nd, ..)), Some((sparse, ns, ..))) = (
        ratio_summary(&split(true), "vertex-lit", "pixel-lit", flip),
        ratio_summary(&split(false), "vertex-lit", "pixel-lit", flip),
    ) else {
        return not_measured(
            "not measured: needs vertex-lit and pixel-lit on a dense curved scene and on a plane",
        );
    };
    Finding {
        verdict: if dense < sparse {
            Verdict::Confirmed
        } else {
            Verdict::Refuted
        },
        evidence: format!(
            "FLIP mean vertex-lit/pixel-lit = {dense:.3} on the dense curved views ({nd}) vs {sparse:.3} on the two-triangle planes ({ns})"
        ),
    }
}

fn bump_detail(rows: &[Row]) -> Finding {
    let Some((m, n, lo, hi)) = ratio_summary(rows, "bump", "pixel-lit", flip) else {
        return no_rows("bump", "pixel-lit");
    };
    Finding {
        verdict: if m < 0.9 {
            Verdict::Confirmed
        } else if m > 1.0 {
            Verdict::Refuted
        } else {
            Verdict::Mixed
        },
        evidence: format!(
            "FLIP mean bump/pixel-lit (flat, no relief) = {m:.3} (median of {n} views, range {lo:.3}–{hi:.3}); confirmed below 0.9"
        ),
    }
}

fn bump_steps(rows: &[Row]) -> Finding {
    let on = |scene: &str| -> Option<f64> {
        let sub: Vec<Row> = rows.iter().filter(|r| r.scene == scene).cloned().collect();
        ratio_summary(&sub, "bump", "normal", |r| r.flip_p99).map(|x| x.0)
    };
    let (Some(sharp), Some(smooth)) = (on("spikes-grazing"), on("cobble-sphere")) else {
        return not_measured(
            "not measured: needs bump and normal on spikes-grazing (one-texel steps) and cobble-sphere (smooth)",
        );
    };
    Finding {
        verdict: if sharp > 1.1 * smooth {
            Verdict::Confirmed
        } else if sharp < smooth {
            Verdict::Refuted
        } else {
            Verdict::Mixed
        },
        evidence: format!(
            "FLIP p99 bump/normal (same heights, in-shader gradient vs derived map) = {sharp:.3} on spikes-grazing vs {smooth:.3} on cobble-sphere; confirmed when the sharp scene's ratio exceeds the smooth one's by 10 %"
        ),
    }
}

/// The claims study's rebuild times (`rebuild_ms`: every precomputed map a
/// configuration's render used, built afresh from the height map), per
/// technique and tunables, as-authored rows only (no variant).
fn authoring(rows: &[Row]) -> Finding {
    let mut by: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    for r in rows.iter().filter(|r| r.study == Study::Claims.word()) {
        if param(r, "variant").is_some() {
            continue;
        }
        if let Some(ms) = r.rebuild_ms {
            by.entry(format!("{} ({})", r.technique, r.params))
                .or_default()
                .push(ms);
        }
    }
    let Some(tess) = by
        .get(&format!("{TESS} (default)"))
        .and_then(|v| median(v.clone()))
    else {
        return not_measured(format!(
            "not measured: no [[claims_study]] row of {TESS} at its defaults with a rebuild time"
        ));
    };
    let parts: Vec<String> = by
        .iter()
        .map(|(k, v)| {
            let m = median(v.clone()).unwrap_or(f64::NAN);
            format!("{k} {m:.2} ms")
        })
        .collect();
    let costly = by
        .iter()
        .filter(|(k, v)| !k.starts_with(TESS) && median((*v).clone()).is_some_and(|m| m > 0.0))
        .count();
    Finding {
        verdict: if tess == 0.0 && costly > 0 {
            Verdict::Refuted
        } else {
            Verdict::Mixed
        },
        evidence: format!(
            "rebuild after a height edit, median over the claims study's views: {}; {TESS} at its defaults rebuilds nothing ({tess:.2} ms), {costly} other configurations have maps to rebuild; the smooth surfaces, trees and plants of the statement are not a figure",
            parts.join(", ")
        ),
    }
}

/// Rows of the claims study (`[[claims_study]]`) of technique `t`.
fn study_rows<'a>(rows: &'a [Row], t: &str) -> Vec<&'a Row> {
    rows.iter()
        .filter(|r| r.study == Study::Claims.word() && r.technique == t)
        .collect()
}

/// The value of tunable `name` in a row's params label (`a=1;b=2`).
fn param<'a>(r: &'a Row, name: &str) -> Option<&'a str> {
    r.params
        .split(';')
        .find_map(|kv| kv.strip_prefix(name)?.strip_prefix('='))
}

/// The claims-study row of `t` at `r`'s view with params `params`.
fn twin<'a>(rows: &'a [Row], r: &Row, t: &str, params: &str) -> Option<&'a Row> {
    study_rows(rows, t)
        .into_iter()
        .find(|o| truth_key_of(&o.key) == truth_key_of(&r.key) && o.params == params)
}

/// The same wall under three lighting models (assets/scenes): Blinn-Phong
/// as authored, Lambert alone, and a glossy lobe with a point light.
const LIGHTING_SCENES: &[&str] = &[
    "bricks-plane",
    "bricks-plane-lambert",
    "bricks-plane-glossy",
];

/// Bump against normal mapping (the same heights, its normals from a map)
/// at the claims study's views of several lighting models: bump hands its
/// perturbed normal to the shading every technique uses, so if the claim
/// held its error would part from normal mapping's under some model.
fn bump_lighting(rows: &[Row]) -> Finding {
    let mut parts = Vec::new();
    let mut ratios = Vec::new();
    for b in study_rows(rows, "bump") {
        if b.params != "default" || !LIGHTING_SCENES.contains(&b.scene.as_str()) {
            continue;
        }
        if let Some(n) = twin(rows, b, "normal", "default") {
            let q = ratio(b.flip_mean, n.flip_mean);
            ratios.push(q);
            parts.push(format!(
                "{}: FLIP mean bump {:.4}, normal {:.4} ({q:.3})",
                truth_key_of(&b.key),
                b.flip_mean,
                n.flip_mean
            ));
        }
    }
    let mut scenes: Vec<&str> = study_rows(rows, "bump")
        .iter()
        .map(|r| r.scene.as_str())
        .filter(|s| LIGHTING_SCENES.contains(s))
        .collect();
    scenes.sort();
    scenes.dedup();
    if ratios.len() < 2 || scenes.len() < 2 {
        return not_measured(format!(
            "not measured: needs bump and normal at their defaults in [[claims_study]] views of two or more of {}",
            LIGHTING_SCENES.join(", ")
        ));
    }
    let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ratios.iter().copied().fold(0.0, f64::max);
    let spread = ratio(hi, lo);
    Finding {
        verdict: if spread <= 1.25 {
            Verdict::Refuted
        } else if spread > 1.5 {
            Verdict::Confirmed
        } else {
            Verdict::Mixed
        },
        evidence: format!(
            "{}; the ratio bump/normal moves {spread:.2}x between lighting models; refuted (bump takes the lighting model normal mapping does) at or below 1.25x, confirmed above 1.5x",
            parts.join("; ")
        ),
    }
}

fn emboss_colour(rows: &[Row]) -> Finding {
    let sub: Vec<Row> = rows
        .iter()
        .filter(|r| r.scene == "cobble-sphere")
        .cloned()
        .collect();
    let c = ratio_summary(rows, "emboss", "bump", cost);
    let e = ratio_summary(&sub, "emboss", "bump", flip);
    match (c, e) {
        (Some((c, n, ..)), Some((e, ..))) => Finding {
            verdict: if e > 1.1 && c > 1.0 {
                Verdict::Confirmed
            } else if e <= 1.0 {
                Verdict::Refuted
            } else {
                Verdict::Mixed
            },
            evidence: format!(
                "cost emboss/bump = {c:.3} (median of {n} views); FLIP mean emboss/bump = {e:.3} on cobble-sphere (a coloured point light)"
            ),
        },
        _ => no_rows("emboss", "bump"),
    }
}

fn emboss_specular(rows: &[Row]) -> Finding {
    worse_claim(rows, "emboss", "bump", 1.1)
}

/// Emboss at its default one-texel shift (the first-order match of bump's
/// relief term, src/technique/emboss.rs) against deliberately wrong shifts,
/// at the claims study's views.
fn emboss_shift(rows: &[Row]) -> Finding {
    let mut parts = Vec::new();
    let (mut worse, mut total) = (0, 0);
    for right in study_rows(rows, "emboss") {
        if right.params != "default" {
            continue;
        }
        let mut wrong: Vec<String> = Vec::new();
        for w in study_rows(rows, "emboss") {
            let Some(shift) = param(w, "shift_texels") else {
                continue;
            };
            if truth_key_of(&w.key) != truth_key_of(&right.key)
                || w.params != format!("shift_texels={shift}")
                || shift == "1"
            {
                continue;
            }
            let q = ratio(w.flip_mean, right.flip_mean);
            total += 1;
            if q >= 1.1 {
                worse += 1;
            }
            wrong.push(format!("{shift} texels {:.4} ({q:.2}x)", w.flip_mean));
        }
        if !wrong.is_empty() {
            parts.push(format!(
                "{}: FLIP mean {:.4} at the right (one-texel) shift; {}",
                truth_key_of(&right.key),
                right.flip_mean,
                wrong.join(", ")
            ));
        }
    }
    if total == 0 {
        return not_measured(
            "not measured: no [[claims_study]] view has emboss at its default shift and at other shift_texels",
        );
    }
    Finding {
        verdict: if worse == total {
            Verdict::Confirmed
        } else if worse == 0 {
            Verdict::Refuted
        } else {
            Verdict::Mixed
        },
        evidence: format!(
            "{}; a wrong shift is worse by 10 % or more in {worse} of {total}; confirmed when every wrong shift is",
            parts.join("; ")
        ),
    }
}

fn normal_cheap(rows: &[Row]) -> Finding {
    let mut f = cost_claim(rows, "normal", "pixel-lit", 1.5);
    if let Some((m, n, ..)) = ratio_summary(rows, "normal", "bump", flip) {
        f.evidence.push_str(&format!(
            "; expressiveness: FLIP mean normal/bump = {m:.3} (median of {n} views)"
        ));
    }
    f
}

fn normal_silhouette(rows: &[Row]) -> Finding {
    let ps = pairs(rows, "normal", "pixel-lit");
    if ps.is_empty() {
        return no_rows("normal", "pixel-lit");
    }
    let key = crate::gpu::PIPELINE_STATISTICS_NAMES[6];
    let same_prims = ps
        .iter()
        .filter(|(a, b)| a.statistics.get(key) == b.statistics.get(key))
        .count();
    let worst = ps
        .iter()
        .map(|(a, _)| (a.hit_miss_disagreement, a.key.clone()))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    let (hm, at) = worst.unwrap_or((0.0, String::new()));
    Finding {
        verdict: if same_prims == ps.len() && hm > 0.0 {
            Verdict::Confirmed
        } else if same_prims < ps.len() {
            Verdict::Refuted
        } else {
            Verdict::Mixed
        },
        evidence: format!(
            "clipping primitives equal to pixel-lit's in {same_prims} of {} views; largest hit/miss disagreement with the truth's silhouette {hm:.5} ({at})",
            ps.len()
        ),
    }
}

fn normal_large(rows: &[Row]) -> Finding {
    grazing_claim(rows, "normal", 2.0)
}

fn normal_textures(rows: &[Row]) -> Finding {
    let Some((m, n, ..)) = ratio_summary(rows, "normal", "bump", |r| r.bytes_textures as f64)
    else {
        return no_rows("normal", "bump");
    };
    let example = pairs(rows, "normal", "bump")
        .first()
        .map(|(a, b)| format!(" (e.g. {} vs {} bytes)", a.bytes_textures, b.bytes_textures))
        .unwrap_or_default();
    Finding {
        verdict: if m > 1.0 {
            Verdict::Confirmed
        } else {
            Verdict::Refuted
        },
        evidence: format!(
            "texture bytes normal/bump (height map) = {m:.2} (median of {n} views){example}"
        ),
    }
}

const TESS: &str = "tess-displacement";

fn tess_geometry(rows: &[Row]) -> Finding {
    let ps = pairs(rows, TESS, "normal");
    let low: Vec<&(&Row, &Row)> = ps
        .iter()
        .filter(|(a, _)| a.elevation_deg.is_some_and(|e| e <= 15.0))
        .collect();
    if low.is_empty() {
        return not_measured(format!(
            "not measured: no grazing (<= 15°) plane view has both {TESS} and normal"
        ));
    }
    let t = median(low.iter().map(|(a, _)| uv_p99(a)).collect()).unwrap_or(f64::NAN);
    let n = median(low.iter().map(|(_, b)| uv_p99(b)).collect()).unwrap_or(f64::NAN);
    Finding {
        verdict: if t < n {
            Verdict::Confirmed
        } else {
            Verdict::Refuted
        },
        evidence: format!(
            "median uv p99 at <= 15°: {TESS} {t:.3} texels vs normal {n:.3} ({} views)",
            low.len()
        ),
    }
}

fn tess_compression(rows: &[Row]) -> Finding {
    // Any tessellated row: the texture and patch grid against the indexed
    // mesh of the triangles it drew.
    let rs: Vec<&Row> = rows
        .iter()
        .filter(|r| r.technique == TESS && !r.shadows)
        .collect();
    let key = crate::gpu::PIPELINE_STATISTICS_NAMES[6];
    let Some(r) = rs
        .iter()
        .max_by_key(|r| r.statistics.get(key).copied().unwrap_or(0))
    else {
        return not_measured(format!("not measured: no {TESS} rows"));
    };
    let prims = r.statistics.get(key).copied().unwrap_or(0) as f64;
    // An indexed regular grid carrying the same triangles: about one vertex
    // per two triangles, three 32-bit indices per triangle.
    let stride = crate::scene::mesh::Vertex::STRIDE as f64;
    let mesh = prims / 2.0 * stride + prims * 12.0;
    let used = r.bytes_total as f64;
    Finding {
        verdict: if mesh > used {
            Verdict::Confirmed
        } else {
            Verdict::Refuted
        },
        evidence: format!(
            "{}: {prims:.0} triangles drawn from {used:.0} bytes uploaded; the equivalent indexed mesh would be {mesh:.0} bytes ({:.1}x)",
            r.key,
            ratio(mesh, used)
        ),
    }
}

/// Tessellated displacement at the claims study's fixed levels: the uv
/// error at the fewest triangles over the most, the triangles of one
/// segment per height-map texel (`mode=texel`) beside them, and the fewest
/// triangles whose error comes within 25 % of the least of all of them.
fn tess_enough(rows: &[Row]) -> Finding {
    let key = crate::gpu::PIPELINE_STATISTICS_NAMES[6];
    let tris = |r: &Row| r.statistics.get(key).copied().unwrap_or(0);
    let rs = study_rows(rows, TESS);
    let mut views: Vec<&str> = rs.iter().map(|r| truth_key_of(&r.key)).collect();
    views.sort();
    views.dedup();
    let mut best: Option<(f64, String)> = None;
    for v in views {
        let mut fixed: Vec<&Row> = rs
            .iter()
            .copied()
            .filter(|r| truth_key_of(&r.key) == v && param(r, "mode") == Some("fixed"))
            .collect();
        if fixed.len() < 2 {
            continue;
        }
        fixed.sort_by_key(|r| tris(r));
        let (few, many) = (fixed[0], fixed[fixed.len() - 1]);
        let r = ratio(uv_p99(few), uv_p99_floored(many));
        let texel = rs
            .iter()
            .copied()
            .find(|x| truth_key_of(&x.key) == v && param(x, "mode") == Some("texel"));
        let mut all: Vec<&Row> = fixed.iter().copied().chain(texel).collect();
        all.sort_by_key(|x| tris(x));
        let least = all.iter().map(|x| uv_p99(x)).fold(f64::INFINITY, f64::min);
        let enough = all.iter().find(|x| uv_p99(x) <= 1.25 * least);
        let levels: Vec<String> = fixed
            .iter()
            .map(|x| {
                format!(
                    "level {}: {} triangles, uv p99 {:.3} texels, FLIP mean {:.4}",
                    param(x, "level").unwrap_or("?"),
                    tris(x),
                    uv_p99(x),
                    x.flip_mean
                )
            })
            .collect();
        let mut s = format!("{v}: {}", levels.join("; "));
        if let Some(t) = texel {
            s.push_str(&format!(
                "; one segment per height-map texel (mode=texel): {} triangles, uv p99 {:.3}",
                tris(t),
                uv_p99(t)
            ));
        }
        if let Some(e) = enough {
            s.push_str(&format!(
                "; within 25 % of the least error ({least:.3}) from {} triangles ({})",
                tris(e),
                param(e, "level").map_or("one segment per texel".to_string(), |l| format!(
                    "level {l}"
                ))
            ));
        }
        s.push_str(&format!(" ({r:.1}x from fewest to most)"));
        if best.as_ref().is_none_or(|b| r > b.0) {
            best = Some((r, s));
        }
    }
    match best {
        None => not_measured(format!(
            "not measured: no [[claims_study]] view has {TESS} at two or more fixed levels"
        )),
        Some((r, s)) => Finding {
            verdict: if r >= 2.0 {
                Verdict::Confirmed
            } else {
                Verdict::Refuted
            },
            evidence: format!("{s}; confirmed when error falls 2x or more"),
        },
    }
}

const VDM: &str = "vdm";

fn vdm_silhouettes(rows: &[Row]) -> Finding {
    // Silhouettes are the limbs of curved bases: on a plane both draw to
    // the same edge.
    let curved: Vec<Row> = rows
        .iter()
        .filter(|r| r.elevation_deg.is_none())
        .cloned()
        .collect();
    let Some((m, n, ..)) = ratio_summary(&curved, VDM, "normal", |r| {
        r.hit_miss_disagreement.max(1e-6)
    }) else {
        return not_measured(format!(
            "not measured: no curved scene view has both {VDM} and normal at their defaults"
        ));
    };
    Finding {
        verdict: if m < 0.5 {
            Verdict::Confirmed
        } else {
            Verdict::Refuted
        },
        evidence: format!(
            "hit/miss disagreement vdm/normal on curved bases = {m:.3} (median of {n} views); confirmed below 0.5"
        ),
    }
}

fn vdm_fast(rows: &[Row]) -> Finding {
    cost_claim(rows, VDM, "normal", 2.0)
}

fn vdm_bases(rows: &[Row]) -> Finding {
    let split = |curved: bool| -> Vec<Row> {
        rows.iter()
            .filter(|r| r.elevation_deg.is_none() == curved)
            .cloned()
            .collect()
    };
    match (
        ratio_summary(&split(true), VDM, "normal", uv_p99_floored),
        ratio_summary(&split(false), VDM, "normal", uv_p99_floored),
    ) {
        (Some((c, ..)), Some((p, ..))) => Finding {
            verdict: if c < 1.0 && p < 1.0 {
                Verdict::Confirmed
            } else {
                Verdict::Mixed
            },
            evidence: format!(
                "uv p99 vdm/normal = {c:.3} on curved bases, {p:.3} on planes; confirmed when below 1 on both"
            ),
        },
        _ => no_rows(VDM, "normal"),
    }
}

fn parallax_cheap(rows: &[Row]) -> Finding {
    cost_claim(rows, "parallax", "normal", 1.5)
}

fn parallax_steep(rows: &[Row]) -> Finding {
    grazing_claim(rows, "parallax", 3.0)
}

fn modified_methods(rows: &[Row]) -> Finding {
    let mut parts = Vec::new();
    let mut better = 0;
    let mut total = 0;
    for m in ["steep-parallax", "pom", "relief"] {
        if technique::find(m).is_none() {
            continue;
        }
        let ps: Vec<(&Row, &Row)> = pairs(rows, m, "parallax")
            .into_iter()
            .filter(|(a, _)| a.elevation_deg.is_some_and(|e| e <= 15.0))
            .collect();
        if ps.is_empty() {
            continue;
        }
        let r = median(
            ps.iter()
                .map(|(a, b)| ratio(uv_p99(a), uv_p99_floored(b)))
                .collect(),
        )
        .unwrap_or(f64::NAN);
        total += 1;
        if r < 0.5 {
            better += 1;
        }
        parts.push(format!(
            "uv p99 {m}/parallax at <= 15° = {r:.3} ({} views)",
            ps.len()
        ));
    }
    if parts.is_empty() {
        return not_measured(
            "not measured: technique pom or relief not implemented (or no grazing plane view)",
        );
    }
    Finding {
        verdict: if better == total {
            Verdict::Confirmed
        } else if better == 0 {
            Verdict::Refuted
        } else {
            Verdict::Mixed
        },
        evidence: format!("{}; confirmed below 0.5", parts.join("; ")),
    }
}

fn conclusion(rows: &[Row]) -> Finding {
    let gs = groups(rows);
    let mut on = 0;
    let mut views = 0;
    for rs in gs.values() {
        if !rs.iter().any(|r| r.technique == "parallax") {
            continue;
        }
        views += 1;
        if frontier_rows(rs)
            .iter()
            .any(|r| r.technique == "parallax" || r.technique == VDM)
        {
            on += 1;
        }
    }
    if views == 0 {
        return not_measured("not measured: technique parallax not implemented");
    }
    let vdm = if technique::find(VDM).is_some() {
        ""
    } else {
        " (VDM not implemented: parallax alone)"
    };
    Finding {
        verdict: by_majority(on, views),
        evidence: format!(
            "parallax or VDM on the cost/error frontier in {on} of {views} scene views{vdm}; confirmed in a majority"
        ),
    }
}

/// Confirmed when `hits` is a majority of `total`, refuted when none,
/// mixed otherwise.
fn by_majority(hits: usize, total: usize) -> Verdict {
    if hits * 2 > total {
        Verdict::Confirmed
    } else if hits == 0 {
        Verdict::Refuted
    } else {
        Verdict::Mixed
    }
}

/// Each technique's render from the 8-bit map (the claims study's `8bit`
/// variant) against its render from the 16-bit map, both measured against
/// the 16-bit relief's truth.
fn bit_depth(rows: &[Row]) -> Finding {
    let mut parts = Vec::new();
    let (mut worse, mut total) = (0, 0);
    for r8 in rows.iter().filter(|r| r.study == Study::Claims.word()) {
        let Some(base) = r8
            .params
            .strip_suffix("variant=8bit")
            .map(|p| p.strip_suffix(';').unwrap_or(p))
        else {
            continue;
        };
        let base = if base.is_empty() { "default" } else { base };
        let Some(r16) = twin(rows, r8, &r8.technique, base) else {
            continue;
        };
        let q = ratio(r8.flip_mean, r16.flip_mean);
        total += 1;
        if q >= 1.1 {
            worse += 1;
        }
        parts.push(format!(
            "{} ({base}): FLIP mean {:.4} from 16 bits, {:.4} from 8 ({q:.2}x); uv p99 {:.3} vs {:.3} texels",
            r8.technique,
            r16.flip_mean,
            r8.flip_mean,
            uv_p99(r16),
            uv_p99(r8)
        ));
    }
    if total == 0 {
        return not_measured(
            "not measured: no [[claims_study]] view has an `8bit` variant (the same relief as an 8-bit map) beside its 16-bit rows",
        );
    }
    let view = rows
        .iter()
        .find(|r| r.params.ends_with("variant=8bit"))
        .map(|r| truth_key_of(&r.key).to_string())
        .unwrap_or_default();
    Finding {
        verdict: by_majority(worse, total),
        evidence: format!(
            "{view}, against the 16-bit relief's truth: {}; the 8-bit map worse by 10 % or more for {worse} of {total} techniques",
            parts.join("; ")
        ),
    }
}

/// Every claim of the digest, in its order.
pub static CLAIMS: &[Claim] = &[
    Claim {
        id: "gouraud-cheap",
        method: "per-vertex lighting",
        quote: "Per-vertex (Gouraud) lighting is cheap",
        needs: &["vertex-lit", "pixel-lit"],
        test: "median cost ratio vertex-lit/pixel-lit over scene views; confirmed at or below 1.0",
        eval: |r| cost_claim(r, "vertex-lit", "pixel-lit", 1.0),
    },
    Claim {
        id: "gouraud-wrong",
        method: "per-vertex lighting",
        quote: "on low-poly geometry, a pixel inside a triangle can never be brighter than its vertices: highlights and nearby lights are wrong",
        needs: &["vertex-lit", "pixel-lit"],
        test: "FLIP mean vertex-lit/pixel-lit on the two-triangle planes; confirmed when above 1.1 in most views",
        eval: gouraud_wrong,
    },
    Claim {
        id: "denser-helps",
        method: "per-vertex lighting",
        quote: "Denser geometry helps; per-pixel lighting is the proper fix",
        needs: &["vertex-lit", "pixel-lit"],
        test: "the vertex-lit/pixel-lit FLIP ratio on the dense sphere against the planes; confirmed when lower on the sphere",
        eval: denser_helps,
    },
    Claim {
        id: "bump-detail",
        method: "bump mapping",
        quote: "Good for fine detail and moving lights",
        needs: &["bump", "pixel-lit"],
        test: "FLIP mean bump/pixel-lit; confirmed below 0.9",
        eval: bump_detail,
    },
    Claim {
        id: "bump-steps",
        method: "bump mapping",
        quote: "sharp height steps give artifacts",
        needs: &["bump", "normal"],
        test: "FLIP p99 bump/normal on the sharp scene against the smooth one",
        eval: bump_steps,
    },
    Claim {
        id: "bump-lighting",
        method: "bump mapping",
        quote: "it does not allow an arbitrary lighting model",
        needs: &["bump", "normal"],
        test: "FLIP mean bump/normal (bump's normal into the shared shading, normal's from its map) at the claims study's views of the same relief under different lighting models (Blinn-Phong as authored, Lambert, glossy Blinn-Phong under a point light); refuted when the ratio moves 1.25x or less between them",
        eval: bump_lighting,
    },
    Claim {
        id: "emboss-colour",
        method: "emboss bump mapping",
        quote: "Monochrome light only; a coloured light needs a fourth pass, which slows it",
        needs: &["emboss", "bump"],
        test: "cost emboss/bump and FLIP emboss/bump under a coloured light",
        eval: emboss_colour,
    },
    Claim {
        id: "emboss-shift",
        method: "emboss bump mapping",
        quote: "the shift amount must be tracked precisely or the result degrades",
        needs: &["emboss"],
        test: "FLIP mean at deliberately wrong shifts over the one-texel shift (the first-order match of bump's relief term) at the claims study's view; confirmed when every wrong shift is worse by 10 % or more",
        eval: emboss_shift,
    },
    Claim {
        id: "emboss-specular",
        method: "emboss bump mapping",
        quote: "Cannot do specular reflection directly",
        needs: &["emboss", "bump"],
        test: "FLIP mean emboss/bump (the scenes have specular materials); confirmed above 1.1 in most views",
        eval: emboss_specular,
    },
    Claim {
        id: "normal-cheap",
        method: "normal mapping",
        quote: "Cheap, more expressive than a height map",
        needs: &["normal", "pixel-lit"],
        test: "median cost ratio normal/pixel-lit; confirmed at or below 1.5",
        eval: normal_cheap,
    },
    Claim {
        id: "normal-silhouette",
        method: "normal mapping",
        quote: "adds no polygons and cannot change the silhouette",
        needs: &["normal", "pixel-lit"],
        test: "clipping primitives against pixel-lit's, and hit/miss disagreement with the truth",
        eval: normal_silhouette,
    },
    Claim {
        id: "normal-large",
        method: "normal mapping",
        quote: "large details fail",
        needs: &["normal"],
        test: "uv p99 at the lowest elevation over the highest; confirmed at 2x or more on every plane",
        eval: normal_large,
    },
    Claim {
        id: "normal-textures",
        method: "normal mapping",
        quote: "textures grow",
        needs: &["normal", "bump"],
        test: "texture bytes normal/bump",
        eval: normal_textures,
    },
    Claim {
        id: "displacement-real",
        method: "displacement mapping",
        quote: "Real geometry, no per-pixel limits",
        needs: &[TESS, "normal"],
        test: "uv p99 against normal's at grazing views",
        eval: tess_geometry,
    },
    Claim {
        id: "displacement-compression",
        method: "displacement mapping",
        quote: "A geometry-compression method: a 2D texture replaces heavy mesh data",
        needs: &[TESS],
        test: "bytes uploaded against the indexed mesh of the same triangles",
        eval: tess_compression,
    },
    Claim {
        id: "displacement-triangles",
        method: "displacement mapping",
        quote: "Needs enough triangles to carry the map's detail",
        needs: &[TESS],
        test: "uv p99 against the triangle count at the claims study's fixed levels, beside one segment per height-map texel; confirmed when the fewest triangles' error is 2x or more the most's",
        eval: tess_enough,
    },
    Claim {
        id: "displacement-authoring",
        method: "displacement mapping",
        quote: "poor for smooth surfaces, trees, plants; maps are hard to author",
        needs: &[],
        test: "the rebuild cost from a height edit to the next correct frame per technique (every precomputed map its render used, built afresh with no cache: the normal map, max-mip pyramid, cone map, VDM table, error-mode bound) at the claims study's views; refuted (an edited map costs true displacement nothing to rebuild) when tess at its defaults rebuilds nothing while other techniques have maps to rebuild",
        eval: authoring,
    },
    Claim {
        id: "vdm-silhouettes",
        method: "VDM",
        quote: "It gives silhouettes and self-shadowing without more geometry",
        needs: &[VDM, "normal"],
        test: "hit/miss disagreement vdm/normal on curved bases; confirmed below 0.5",
        eval: vdm_silhouettes,
    },
    Claim {
        id: "vdm-bases",
        method: "VDM",
        quote: "Works on low- and high-poly bases",
        needs: &[VDM, "normal"],
        test: "uv p99 vdm/normal on curved and plane bases",
        eval: vdm_bases,
    },
    Claim {
        id: "vdm-fast",
        method: "VDM",
        quote: "the paper credits it with a high frame rate",
        needs: &[VDM, "normal"],
        test: "median cost ratio vdm/normal; confirmed at or below 2",
        eval: vdm_fast,
    },
    Claim {
        id: "parallax-cheap",
        method: "parallax mapping",
        quote: "About as cheap as plain texturing",
        needs: &["parallax", "normal"],
        test: "median cost ratio parallax/normal (one texture fetch, plain texturing); confirmed at or below 1.5",
        eval: parallax_cheap,
    },
    Claim {
        id: "parallax-steep",
        method: "parallax mapping",
        quote: "works only for smoothly varying heights with small offsets; steep relief gives artifacts and blur",
        needs: &["parallax"],
        test: "uv p99 at the lowest elevation over the highest; confirmed at 3x or more on every plane",
        eval: parallax_steep,
    },
    Claim {
        id: "parallax-modified",
        method: "parallax mapping",
        quote: "which is why modified methods exist",
        needs: &["parallax"],
        test: "uv p99 of steep-parallax, pom and relief over parallax's at grazing views; confirmed below 0.5",
        eval: modified_methods,
    },
    Claim {
        id: "conclusion",
        method: "conclusion",
        quote: "Parallax mapping and VDM are the most widespread because they are cheap, look more real than the rest, and account for the observer's position",
        needs: &["parallax"],
        test: "how often parallax or VDM is on the cost/error frontier",
        eval: conclusion,
    },
    Claim {
        id: "bit-depth",
        method: "maps",
        quote: "8 vs 16 bit",
        needs: &[],
        test: "FLIP mean of each technique's render from the same relief stored as an 8-bit map over its render from the 16-bit map, both against the 16-bit map's truth (the claims study's `8bit` variant); confirmed (the depth matters) when worse by 10 % or more for most techniques",
        eval: bit_depth,
    },
];

/// A claim with its finding, as [`evaluate`] returns it.
pub struct Evaluated {
    /// The claim from [`CLAIMS`].
    pub claim: &'static Claim,
    /// Its verdict and evidence against the rows.
    pub finding: Finding,
}

/// Every claim against the rows, leaving out rows with nothing compared
/// (a technique that drew nothing has no error to rank).
pub fn evaluate(rows: &[Row]) -> Vec<Evaluated> {
    let compared: Vec<Row> = rows
        .iter()
        .filter(|r| !r.nothing_compared())
        .cloned()
        .collect();
    let rows = compared.as_slice();
    CLAIMS
        .iter()
        .map(|c| {
            let missing: Vec<&str> = c
                .needs
                .iter()
                .copied()
                .filter(|t| technique::find(t).is_none())
                .collect();
            let finding = if missing.is_empty() {
                (c.eval)(rows)
            } else {
                not_measured(format!(
                    "not measured: technique {} not implemented",
                    missing.join(", ")
                ))
            };
            Evaluated { claim: c, finding }
        })
        .collect()
}

/// `claims.md`: a summary table (claim, method, verdict), then per claim its quote, how it was
/// measured, the verdict and the evidence; titled with the sweep's name.
pub fn markdown(found: &[Evaluated], sweep: &Sweep) -> String {
    let mut s = format!(
        "# The survey's claims, measured ({})\n\nEach claim is quoted from the digest of the seed survey. Figures are ratios between techniques on the same scene view, measured in one run (costs: median timestamp interval; errors against the CPU ground truth).\n\n| claim | method | verdict |\n|---|---|---|\n",
        sweep.name
    );
    for e in found {
        s.push_str(&format!(
            "| {} | {} | {} |\n",
            e.claim.id,
            e.claim.method,
            e.finding.verdict.word()
        ));
    }
    for e in found {
        s.push_str(&format!(
            "\n## {} ({})\n\n> {}\n\nMeasured by: {}.\n\n**Verdict: {}.** {}\n",
            e.claim.id,
            e.claim.method,
            e.claim.quote,
            e.claim.test,
            e.finding.verdict.word(),
            e.finding.evidence
        ));
    }
    s
}
