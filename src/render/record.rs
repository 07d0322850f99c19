//! Record: the draws of a [`Prepared`] scene into a given command buffer,
//! for given targets. It never submits or waits.
//!
//! The frame: `main` (every single-pass object, with the inside-the-shell
//! draws and the wireframe overlay, into the colour and analysis targets),
//! then pass k of every multi-pass material that runs one (into the
//! accumulation target, depth-tested against `main`), then `encode` (the
//! accumulation target into the colour target).

use crate::gpu::{
    ClearValue, Commands, DescriptorSet, GraphicsPipeline, Image, ImageLayout,
    PipelineStatisticsPool, RenderTarget, RenderingDesc, TimestampPool,
};
use crate::render::plan::{DrawMode, PassKind, PipelineSet};
use crate::render::prepare::{FrameSlot, MeshGpu, ObjectGpu, Prepared};

/// The images a frame draws into, in the formats the pipelines were built
/// for ([`crate::render::color::COLOR_FORMAT`], RGBA32F analysis, D32F
/// depth, the accumulation target in the plan's format), all `width x height`.
pub struct FrameTargets<'a> {
    /// The colour target ([`crate::render::color::COLOR_FORMAT`]).
    pub color: &'a Image,
    /// With the analysis variants: landed uv/distance/status, base uv,
    /// the cost model's counts, the shading normal.
    pub analysis: Option<[&'a Image; 4]>,
    /// The D32F depth target, cleared to 1.0 by the main pass.
    pub depth: &'a Image,
    /// Multi-pass plans: the accumulation target and the encode pass's set
    /// sampling it ([`Prepared::encode_set`]).
    pub accumulation: Option<(&'a Image, &'a DescriptorSet)>,
    /// Width of every target, pixels.
    pub width: u32,
    /// Height of every target, pixels.
    pub height: u32,
}

/// Optional queries: timestamps (one before the frame and one after each
/// pass of [`crate::render::plan::Plan::passes`]) and pipeline statistics.
pub struct FrameQueries<'a> {
    /// Timestamp pool with at least one more query than the plan has passes.
    pub timestamps: &'a TimestampPool,
    /// None where the device lacks `pipelineStatisticsQuery`.
    pub statistics: Option<&'a PipelineStatisticsPool>,
}

/// Binds and draws object `object` with `pipeline`, its `draw`-th draw
/// mode's block from frame slot `slot`.
fn draw(
    p: &Prepared,
    cmds: &mut Commands,
    pipeline: &GraphicsPipeline,
    (object, draw): (usize, usize),
    slot: &FrameSlot,
) {
    let o = &p.objects[object];
    bind_sets(
        p,
        cmds,
        pipeline,
        object,
        slot.object_set(object, draw),
        slot,
    );
    match &o.mesh {
        MeshGpu::Own { vertices, indices } => {
            cmds.bind_vertex_buffer(vertices);
            cmds.bind_index_buffer_u32(indices);
        }
        MeshGpu::Host(h) => h.bind(cmds),
    }
    let po = &p.plan.objects[object];
    let points = if po.quad_grid.is_some() { 4 } else { 3 };
    draw_indexed(cmds, o, po.patches_per_draw, points);
}

fn bind_sets(
    p: &Prepared,
    cmds: &mut Commands,
    pipeline: &GraphicsPipeline,
    object: usize,
    set: &DescriptorSet,
    slot: &FrameSlot,
) {
    cmds.bind_graphics_pipeline(pipeline);
    cmds.bind_graphics_set(pipeline, 0, slot.frame_set());
    cmds.bind_graphics_set(pipeline, 1, p.material_set(object));
    cmds.bind_graphics_set(pipeline, 2, set);
    if let Some(host) = slot.host_set() {
        cmds.bind_graphics_raw_set(pipeline, HOST_SET, host);
    }
}

/// The descriptor set index a host's own set takes (glsl/common/hook.glsl
/// `ASP_HOST_SET`), after asperity's frame, material and object sets.
pub const HOST_SET: u32 = 3;

fn draw_indexed(cmds: &mut Commands, o: &ObjectGpu, patches_per_draw: u32, points: u32) {
    if patches_per_draw == 0 {
        cmds.draw_indexed(o.index_count);
        return;
    }
    let chunk = points * patches_per_draw;
    let mut first = 0;
    while first < o.index_count {
        let count = chunk.min(o.index_count - first);
        cmds.draw_indexed_range(first, count);
        first += count;
    }
}

/// The single-pass objects of the main pass, with frame slot `slot`'s
/// blocks: each from outside, then its inside-the-shell draws, then its
/// wireframe overlay.
pub(crate) fn main_pass_draws(p: &Prepared, cmds: &mut Commands, slot: &FrameSlot) {
    main_pass_draws_with(p, cmds, slot, |k| Some(&*p.pipelines[k]));
}

/// [`main_pass_draws`] with the pipeline of each [`Prepared::pipelines`]
/// index from `pipeline` (a host's depth-only pipelines,
/// `render::host_depth`); a draw whose pipeline is `None` is skipped.
pub(crate) fn main_pass_draws_with<'a>(
    p: &'a Prepared,
    cmds: &mut Commands,
    slot: &FrameSlot,
    pipeline: impl Fn(usize) -> Option<&'a GraphicsPipeline>,
) {
    for (i, po) in p.plan.objects.iter().enumerate() {
        let pm = &p.plan.materials[po.material_index];
        let PipelineSet::Single(fill) = pm.pipelines else {
            continue;
        };
        if let Some(fill) = pipeline(fill) {
            draw(p, cmds, fill, (i, 0), slot);
        }
        for (d, mode) in po.draws.iter().enumerate().skip(1) {
            let which = if *mode == DrawMode::OutsideWall {
                pm.walls
            } else {
                pm.inside
            };
            if let Some(extra) = which.and_then(&pipeline) {
                match mode {
                    m if m.is_wall() => {
                        if let Some((wv, wi, count)) = &p.objects[i].walls {
                            bind_sets(p, cmds, extra, i, slot.object_set(i, d), slot);
                            cmds.bind_vertex_buffer(wv);
                            cmds.bind_index_buffer_u32(wi);
                            cmds.draw_indexed(*count);
                        }
                    }
                    _ => draw(p, cmds, extra, (i, d), slot),
                }
            }
        }
        if let Some(overlay) = pm.overlay.and_then(&pipeline) {
            draw(p, cmds, overlay, (i, 0), slot);
        }
    }
}

fn background(p: &Prepared, alpha: f32) -> ClearValue {
    let bg = p.plan.background;
    ClearValue::Color([bg[0] as f32, bg[1] as f32, bg[2] as f32, alpha])
}

/// Records one offscreen frame of `p` into `cmds`, with frame slot 0's
/// blocks (targets in any layout; they end in `ColorAttachment`, the
/// accumulation target in `ShaderRead`).
pub fn record(p: &Prepared, cmds: &mut Commands, t: &FrameTargets, queries: Option<&FrameQueries>) {
    if let Some(q) = queries {
        cmds.reset_timestamps(q.timestamps);
        if let Some(s) = q.statistics {
            cmds.reset_statistics(s);
        }
    }
    let analysis: Vec<&Image> = t.analysis.iter().flatten().copied().collect();
    for img in std::iter::once(t.color)
        .chain(analysis.iter().copied())
        .chain(t.accumulation.map(|(a, _)| a))
    {
        cmds.transition(img, ImageLayout::Undefined, ImageLayout::ColorAttachment);
    }
    cmds.transition(
        t.depth,
        ImageLayout::Undefined,
        ImageLayout::DepthAttachment,
    );
    if let Some(q) = queries {
        cmds.write_timestamp(q.timestamps, 0, false);
        if let Some(s) = q.statistics {
            cmds.begin_statistics(s, 0);
        }
    }
    let mut color = vec![RenderTarget {
        image: t.color,
        clear: background(p, 1.0),
    }];
    for img in &analysis {
        color.push(RenderTarget {
            image: img,
            clear: ClearValue::Color([0.0; 4]),
        });
    }
    let slot = &p.slots[0];
    cmds.mark("main");
    cmds.begin_rendering(&RenderingDesc {
        color,
        depth: Some(RenderTarget {
            image: t.depth,
            clear: ClearValue::Depth(1.0),
        }),
        width: t.width,
        height: t.height,
    });
    main_pass_draws(p, cmds, slot);
    cmds.end_rendering();
    if let Some(q) = queries {
        cmds.write_timestamp(q.timestamps, 1, true);
    }
    if let (Some((acc, encode_set)), Some(encode)) = (t.accumulation, p.encode.as_ref()) {
        material_passes(p, cmds, t, acc, &analysis, queries);
        cmds.transition(acc, ImageLayout::ColorAttachment, ImageLayout::ShaderRead);
        cmds.mark("encode");
        cmds.begin_rendering(&RenderingDesc {
            color: vec![RenderTarget {
                image: t.color,
                clear: ClearValue::Load,
            }],
            depth: None,
            width: t.width,
            height: t.height,
        });
        cmds.bind_graphics_pipeline(encode);
        cmds.bind_graphics_set(encode, 0, encode_set);
        cmds.draw(3);
        cmds.end_rendering();
        if let Some(q) = queries {
            cmds.write_timestamp(q.timestamps, p.plan.passes.len() as u32, true);
        }
    }
    if let Some(s) = queries.and_then(|q| q.statistics) {
        cmds.end_statistics(s, 0);
    }
}

/// Pass k of every multi-pass material, each blending with (and
/// depth-testing against) what the previous one wrote.
fn material_passes(
    p: &Prepared,
    cmds: &mut Commands,
    t: &FrameTargets,
    acc: &Image,
    analysis: &[&Image],
    queries: Option<&FrameQueries>,
) {
    let passes = p
        .plan
        .passes
        .iter()
        .enumerate()
        .filter_map(|(n, pass)| match pass.kind {
            PassKind::Material(k) => Some((n, k, &pass.name)),
            _ => None,
        });
    for (first, (n, k, name)) in passes.enumerate() {
        cmds.memory_barrier();
        cmds.mark(name.clone());
        let mut color = vec![RenderTarget {
            image: acc,
            clear: if first == 0 {
                background(p, 0.0)
            } else {
                ClearValue::Load
            },
        }];
        if k == 0 {
            for img in analysis {
                color.push(RenderTarget {
                    image: img,
                    clear: ClearValue::Load,
                });
            }
        }
        cmds.begin_rendering(&RenderingDesc {
            color,
            depth: Some(RenderTarget {
                image: t.depth,
                clear: ClearValue::Load,
            }),
            width: t.width,
            height: t.height,
        });
        for (i, po) in p.plan.objects.iter().enumerate() {
            if let PipelineSet::Passes(v) = &p.plan.materials[po.material_index].pipelines
                && let Some((_, variant)) = v.iter().find(|(pass, _)| *pass == k)
            {
                draw(p, cmds, &p.pipelines[*variant], (i, 0), &p.slots[0]);
            }
        }
        cmds.end_rendering();
        if let Some(q) = queries {
            cmds.write_timestamp(q.timestamps, 1 + n as u32, true);
        }
    }
}
