//! The survey's claims (`shared/seed/DIGEST.md`), each checked against the
//! sweep's rows: the number that confirms or refutes it, and the verdict.
//!
//! Each claim quotes the digest verbatim, names the techniques its
//! measurement needs, and states its threshold in [`CLAIMS`]. A claim whose
//! technique is not registered says so ("not measured: technique X not
//! implemented"); a claim no measurement can settle says that instead. The
//! figures compare techniques on the same scene view, as ratios measured in
//! one run, since absolute lavapipe times are not GPU numbers.

use super::groups::{GroupKey, frontier_rows, groups};
use super::record::Row;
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

fn qualitative(_: &[Row]) -> Finding {
    not_measured(
        "not measured: a statement about authoring or design that no cost or error figure settles",
    )
}

fn bump_lighting(_: &[Row]) -> Finding {
    not_measured(
        "not measured: a design statement; asperity's bump shades with the same BRDF (glsl/common/lighting.glsl) as every technique, so nothing here restricts its lighting model",
    )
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

fn emboss_shift(rows: &[Row]) -> Finding {
    let grid: Vec<&Row> = rows
        .iter()
        .filter(|r| r.technique == "emboss" && r.params != "default" && r.preset.is_none())
        .collect();
    if grid.len() < 2 {
        return not_measured(
            "not measured: the sweep has no [grid.emboss] over its shift to show how error follows it",
        );
    }
    let lo = grid
        .iter()
        .map(|r| r.flip_mean)
        .fold(f64::INFINITY, f64::min);
    let hi = grid.iter().map(|r| r.flip_mean).fold(0.0, f64::max);
    Finding {
        verdict: if hi > 1.5 * lo {
            Verdict::Confirmed
        } else {
            Verdict::Refuted
        },
        evidence: format!(
            "FLIP mean over the emboss grid ({} configurations): {lo:.4}–{hi:.4} ({:.2}x); confirmed above 1.5x",
            grid.len(),
            ratio(hi, lo)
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

fn tess_enough(rows: &[Row]) -> Finding {
    let key = crate::gpu::PIPELINE_STATISTICS_NAMES[6];
    let mut best: Option<(f64, String)> = None;
    for (g, rs) in groups(rows) {
        let mut t: Vec<&&Row> = rs
            .iter()
            .filter(|r| r.technique == TESS && r.preset.is_none())
            .collect();
        if t.len() < 2 {
            continue;
        }
        t.sort_by_key(|r| r.statistics.get(key).copied().unwrap_or(0));
        let (few, many) = (t[0], t[t.len() - 1]);
        let r = ratio(uv_p99(few), uv_p99_floored(many));
        let s = format!(
            "{}: uv p99 {:.3} texels at {} triangles vs {:.3} at {} ({r:.1}x)",
            g.label(),
            uv_p99(few),
            few.statistics.get(key).copied().unwrap_or(0),
            uv_p99(many),
            many.statistics.get(key).copied().unwrap_or(0)
        );
        if best.as_ref().is_none_or(|b| r > b.0) {
            best = Some((r, s));
        }
    }
    match best {
        None => not_measured(format!(
            "not measured: no scene view has {TESS} at two or more factors (add [grid.{TESS}])"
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
        verdict: if on * 2 > views {
            Verdict::Confirmed
        } else if on == 0 {
            Verdict::Refuted
        } else {
            Verdict::Mixed
        },
        evidence: format!(
            "parallax or VDM on the cost/error frontier in {on} of {views} scene views{vdm}; confirmed in a majority"
        ),
    }
}

fn bit_depth(_: &[Row]) -> Finding {
    not_measured(
        "not measured: the sweep's procedural height maps are all 16-bit and it has no bit-depth axis yet (the 8 vs 16-bit stair-step test belongs to tess-displacement)",
    )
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
        needs: &["bump"],
        test: "design statement",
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
        test: "FLIP spread over an emboss shift grid; confirmed above 1.5x",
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
        test: "uv p99 at the fewest against the most triangles of a factor grid; confirmed at 2x or more",
        eval: tess_enough,
    },
    Claim {
        id: "displacement-authoring",
        method: "displacement mapping",
        quote: "poor for smooth surfaces, trees, plants; maps are hard to author",
        needs: &[],
        test: "authoring statement",
        eval: qualitative,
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
        test: "an 8/16-bit axis",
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
