//! Submit: the offscreen path the CLI, the tests and the benchmark use. It
//! owns the frame's targets, records each frame with [`super::record`],
//! submits, waits on the fence, reads the targets back and encodes the
//! colour target to sRGB8, and times the frames ([`FrameTiming`] and
//! each pass's [`PassStats`]).

use crate::gpu::{
    Context, Format, Image, ImageDesc, ImageLayout, ImageUsage, PipelineStatisticsPool,
    TimestampPool,
};
use crate::render::color::{COLOR_FORMAT, encode_color};
use crate::render::error::RenderError;
use crate::render::options::RenderOptions;
use crate::render::pipelines::accumulation_format;
use crate::render::prepare::Prepared;
use crate::render::record::{FrameQueries, FrameTargets, record};

/// Timestamps and wall times of the timed frames.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct FrameTiming {
    /// Timestamp interval of each timed frame, first pass to last, in ms.
    pub gpu_ms: Vec<f64>,
    /// Submit-to-fence wall time of each timed frame, in ms.
    pub wall_ms: Vec<f64>,
    /// CPU time the whole process spent over each timed frame (record,
    /// submit, fence), in ms: every thread's, from
    /// `clock_gettime(CLOCK_PROCESS_CPUTIME_ID)`, so on a CPU rasteriser
    /// (lavapipe) the work the frame took, which neither other processes on
    /// the machine nor waiting for a core inflate, as they do the
    /// timestamps and the wall time. Empty where the clock is unavailable.
    /// On a GPU it is the driver's CPU cost, not the frame's.
    pub cpu_ms: Vec<f64>,
}

fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    })
}

impl FrameTiming {
    /// Median of [`FrameTiming::gpu_ms`]; `None` without timed frames.
    pub fn median_gpu_ms(&self) -> Option<f64> {
        median(&self.gpu_ms)
    }
    /// Median of [`FrameTiming::cpu_ms`]; `None` without timed frames or
    /// the clock.
    pub fn median_cpu_ms(&self) -> Option<f64> {
        median(&self.cpu_ms)
    }

    /// Median of [`FrameTiming::wall_ms`]; `None` without timed frames.
    pub fn median_wall_ms(&self) -> Option<f64> {
        median(&self.wall_ms)
    }
}

/// One pass of the frame: `main` (every single-pass object, and the clears),
/// each pass of the multi-pass techniques, and `encode` (the linear
/// accumulation target into the sRGB colour target).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct PassStats {
    /// `main`, the pass's name (`pass 1 (emboss shift)`), or `encode`.
    pub name: String,
    /// The techniques that drew in this pass (empty for `encode`).
    pub techniques: Vec<&'static str>,
    /// Timestamp interval of this pass in each timed frame.
    pub gpu_ms: Vec<f64>,
}

impl PassStats {
    /// Median of [`PassStats::gpu_ms`]; `None` without timed frames.
    pub fn median_gpu_ms(&self) -> Option<f64> {
        median(&self.gpu_ms)
    }
}

/// The offscreen targets of one frame.
struct Targets {
    color: Image,
    analysis: Option<[Image; 4]>,
    depth: Image,
    accumulation: Option<Image>,
}

impl Targets {
    fn new(ctx: &Context, p: &Prepared, analysis: bool) -> Result<Targets, RenderError> {
        let [width, height] = p.plan.image;
        let target = |format, name: &str, usage| {
            Image::new(
                ctx,
                &ImageDesc::new_2d(format, width, height)
                    .usage(usage)
                    .name(name),
            )
        };
        let attach = ImageUsage::COLOR_ATTACHMENT | ImageUsage::TRANSFER_SRC;
        Ok(Targets {
            color: target(COLOR_FORMAT, "color", attach)?,
            analysis: if analysis {
                Some([
                    target(Format::Rgba32Float, "landed", attach)?,
                    target(Format::Rgba32Float, "base-uv", attach)?,
                    target(Format::Rgba32Float, "cost", attach)?,
                    target(Format::Rgba32Float, "shading-normal", attach)?,
                ])
            } else {
                None
            },
            depth: target(Format::D32Float, "depth", ImageUsage::DEPTH_ATTACHMENT)?,
            // Multi-pass techniques blend into a linear target in the
            // format the plan chose (an sRGB attachment would blend after
            // decoding); the encode pass writes it into the colour target
            // where a pass drew.
            accumulation: if let Some(f) = p.plan.accumulation {
                Some(target(
                    accumulation_format(f),
                    "accumulation",
                    attach | ImageUsage::SAMPLED,
                )?)
            } else {
                None
            },
        })
    }
}

/// What the offscreen frames produced.
pub struct Readback {
    /// Every pass of the frame, with its timestamp interval per timed frame.
    pub passes: Vec<PassStats>,
    /// The colour target encoded to sRGB8 on the CPU.
    pub color: image::RgbaImage,
    /// Per pixel: landed uv (xy), ray distance (z), status (w); with analysis.
    pub landed: Option<Vec<[f32; 4]>>,
    /// Per pixel: rasterised base uv; with analysis.
    pub base_uv: Option<Vec<[f32; 4]>>,
    /// Per pixel: the cost model's counts (texel fetches, gathers, filtered
    /// samples, search steps; glsl/common/cost.glsl); with analysis.
    pub cost: Option<Vec<[f32; 4]>>,
    /// Per pixel: the unit shading normal the fragment was lit with (view
    /// space, xyz; w 1, 0 where it lit none: glsl/common/analysis.glsl);
    /// with analysis.
    pub normal: Option<Vec<[f32; 4]>>,
    /// Timestamps and wall times of the timed frames.
    pub timing: FrameTiming,
    /// Pipeline statistics of the last frame (empty without the feature).
    pub statistics: Vec<(&'static str, u64)>,
}

/// Renders `1 + options.timed_frames` frames of `p` (the first a warm-up),
/// timing the rest, and reads the last back.
pub fn offscreen(
    ctx: &Context,
    p: &Prepared,
    options: &RenderOptions,
) -> Result<Readback, RenderError> {
    let targets = Targets::new(ctx, p, options.analysis)?;
    let encode_set = match &targets.accumulation {
        Some(acc) => p.encode_set(acc)?,
        None => None,
    };
    let mut passes: Vec<PassStats> = p
        .plan
        .passes
        .iter()
        .map(|pass| PassStats {
            name: pass.name.clone(),
            techniques: pass.techniques.clone(),
            gpu_ms: vec![],
        })
        .collect();
    let timestamps = TimestampPool::new(ctx, 1 + passes.len() as u32)?;
    // Pipeline statistics where the device has them (a host's device
    // created without `pipelineStatisticsQuery` renders without).
    let statistics = if ctx.info().features.pipeline_statistics_query {
        Some(PipelineStatisticsPool::new(ctx, 1)?)
    } else {
        None
    };
    let [width, height] = p.plan.image;
    let frame = FrameTargets {
        color: &targets.color,
        analysis: targets.analysis.as_ref().map(|[a, b, c, n]| [a, b, c, n]),
        depth: &targets.depth,
        accumulation: targets.accumulation.as_ref().zip(encode_set.as_ref()),
        width,
        height,
    };
    let queries = FrameQueries {
        timestamps: &timestamps,
        statistics: statistics.as_ref(),
    };
    let mut timing = FrameTiming::default();
    for n in 0..1 + options.timed_frames {
        let cpu_before = process_cpu_time();
        let mut cmds = ctx.commands()?;
        record(p, &mut cmds, &frame, Some(&queries));
        let wall = ctx.submit_and_wait(cmds)?;
        if n > 0 {
            if let (Some(a), Some(b)) = (cpu_before, process_cpu_time()) {
                timing.cpu_ms.push(b.saturating_sub(a).as_secs_f64() * 1e3);
            }
            let t = timestamps.read_ns()?;
            timing
                .gpu_ms
                .push(timestamps.interval_ns(0, passes.len() as u32)? * 1e-6);
            timing.wall_ms.push(wall.as_secs_f64() * 1e3);
            for (i, pass) in passes.iter_mut().enumerate() {
                pass.gpu_ms.push((t[i + 1] - t[i]).max(0.0) * 1e-6);
            }
        }
    }
    let statistics = match &statistics {
        Some(s) => s.read(0)?,
        None => Vec::new(),
    };
    let pass_names: Vec<&str> = p.plan.passes.iter().map(|x| x.name.as_str()).collect();
    let linear = ctx.read_rgba32f(&targets.color, ImageLayout::ColorAttachment)?;
    check_finite("colour", &pass_names, width, &linear)?;
    let color = encode_color(width, height, &linear);
    let (landed, base_uv, cost, normal) = match &targets.analysis {
        Some([a, b, c, n]) => {
            let landed = ctx.read_rgba32f(a, ImageLayout::ColorAttachment)?;
            check_finite("landed", &pass_names, width, &landed)?;
            let base_uv = ctx.read_rgba32f(b, ImageLayout::ColorAttachment)?;
            check_finite("base-uv", &pass_names, width, &base_uv)?;
            let cost = ctx.read_rgba32f(c, ImageLayout::ColorAttachment)?;
            check_finite("cost", &pass_names, width, &cost)?;
            let normal = ctx.read_rgba32f(n, ImageLayout::ColorAttachment)?;
            check_finite("shading-normal", &pass_names, width, &normal)?;
            (Some(landed), Some(base_uv), Some(cost), Some(normal))
        }
        None => (None, None, None, None),
    };
    Ok(Readback {
        passes,
        color,
        landed,
        base_uv,
        cost,
        normal,
        timing,
        statistics,
    })
}

/// Fails when the `target` read back (RGBA32F, row-major, `width` wide)
/// holds a NaN or an infinity, naming the frame's passes, the count and the
/// first such pixel: the sRGB encode would turn them into black, written
/// with exit 0. One pass over the floats.
pub fn check_finite(
    target: &str,
    passes: &[&str],
    width: u32,
    texels: &[[f32; 4]],
) -> Result<(), RenderError> {
    let mut count = 0usize;
    let mut first = None;
    for (i, t) in texels.iter().enumerate() {
        if !(t[0].is_finite() && t[1].is_finite() && t[2].is_finite() && t[3].is_finite()) {
            count += 1;
            first.get_or_insert(i);
        }
    }
    match first {
        None => Ok(()),
        Some(i) => {
            let w = width.max(1) as usize;
            Err(RenderError::Internal(format!(
                "the {target} target holds {count} of {} texels that are not finite (NaN or inf) after pass {}; the first at pixel ({}, {}) = {:?}",
                texels.len(),
                passes.join(", "),
                i % w,
                i / w,
                texels[i]
            )))
        }
    }
}

/// CPU time of the whole process so far (every thread's, live and exited),
/// where the platform has the clock.
fn process_cpu_time() -> Option<std::time::Duration> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec for the call.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
        (rc == 0).then(|| std::time::Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_finite_counts_and_names_the_first_pixel() {
        let mut t = vec![[0.5f32, 0.25, 0.0, 1.0]; 12];
        assert!(check_finite("colour", &["main"], 4, &t).is_ok());
        t[6][1] = f32::NAN;
        t[11][3] = f32::INFINITY;
        let e = check_finite("landed", &["main", "encode"], 4, &t).unwrap_err();
        assert!(matches!(e, RenderError::Internal(_)));
        let m = e.to_string();
        assert!(m.contains("landed target holds 2 of 12 texels"), "{m}");
        assert!(m.contains("after pass main, encode"), "{m}");
        assert!(m.contains("pixel (2, 1)"), "{m}");
    }
}
