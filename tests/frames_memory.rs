//! Memory over many frames (`render --frames N` was seen keeping about
//! 0.13 MB a frame): the offscreen path's per-frame loop (a command buffer
//! and a fence from `Context::submit_and_wait`, `record`, the timestamp
//! readback), run for 1000 frames of a small scene: asperity's own heap (every Rust allocation,
//! counted by this test's global allocator) must not grow after the first
//! 50 frames, and neither may the resident memory of the same loop without
//! draws. With draws, resident memory must grow less than 5 MB, except on
//! lavapipe: Mesa 22.3's lavapipe keeps about 0.13 MB a frame on its queue
//! thread (heaptrack: every growing allocation comes from
//! `libvulkan_lvp.so`), whatever the mesh, which this test reports.

mod support;

use asperity::gpu::{
    ClearValue, Format, Image, ImageDesc, ImageUsage, RenderTarget, RenderingDesc, TimestampPool,
};
use asperity::render::record::{FrameQueries, FrameTargets, record};
use asperity::render::renderer::{RenderOptions, Renderer};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicI64, Ordering};
use support::{assert_clean, context, inline, shaders};

/// The system allocator, counting the bytes live.
struct Counting;

static LIVE: AtomicI64 = AtomicI64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as i64, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as i64, Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as i64, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_add(new_size as i64 - layout.size() as i64, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn rss_kb() -> i64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS in /proc/self/status")
}

const SCENE: &str = r#"
[image]
size = [32, 32]
[camera]
kind = "orbit"
elevation_deg = 45
distance = 2.6
[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]
[materials.m]
technique = "pom"
height = { kind = "bricks", size = 64, columns = 4, rows = 8 }
height_scale = 0.04
[[objects]]
surface = { kind = "plane", size = [2.0, 2.0] }
material = "m"
"#;

const FRAMES: usize = 1000;
const SETTLED: usize = 50;

/// Runs `frame` FRAMES times; the growth of (asperity's heap bytes, resident
/// kB) from frame SETTLED to the end.
fn growth(mut frame: impl FnMut()) -> (i64, i64) {
    let mut at_settled = (0, 0);
    for i in 0..FRAMES {
        frame();
        if i + 1 == SETTLED {
            at_settled = (LIVE.load(Ordering::Relaxed), rss_kb());
        }
    }
    (
        LIVE.load(Ordering::Relaxed) - at_settled.0,
        rss_kb() - at_settled.1,
    )
}

#[test]
fn a_thousand_timed_frames_keep_asperitys_memory_flat() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let scene = inline("frames", SCENE, &[], std::path::Path::new("."));
    let plan = renderer.plan(&scene, &RenderOptions::default()).unwrap();
    let mut report = asperity::render::report::RenderReport::default();
    let prepared = renderer.prepare(&scene, plan, &mut report).unwrap();
    let target = |format, usage, name: &str| {
        Image::new(
            &ctx,
            &ImageDesc::new_2d(format, 32, 32).usage(usage).name(name),
        )
        .unwrap()
    };
    let color = target(
        Format::Rgba32Float,
        ImageUsage::COLOR_ATTACHMENT | ImageUsage::TRANSFER_SRC,
        "color",
    );
    let depth = target(Format::D32Float, ImageUsage::DEPTH_ATTACHMENT, "depth");
    let passes = prepared.plan.passes.len() as u32;
    let timestamps = TimestampPool::new(&ctx, 1 + passes).unwrap();
    let queries = FrameQueries {
        timestamps: &timestamps,
        statistics: None,
    };
    let targets = FrameTargets {
        color: &color,
        analysis: None,
        depth: &depth,
        accumulation: None,
        width: 32,
        height: 32,
    };

    // The offscreen loop of `render --frames`, frame for frame.
    let (heap, rss) = growth(|| {
        let mut cmds = ctx.commands().unwrap();
        record(&prepared, &mut cmds, &targets, Some(&queries));
        ctx.submit_and_wait(cmds).unwrap();
        timestamps.interval_ns(0, passes).unwrap();
    });
    // The same submissions (a command buffer, a fence, a cleared frame,
    // timestamps), without draws.
    let (heap_clear, rss_clear) = growth(|| {
        let mut cmds = ctx.commands().unwrap();
        cmds.reset_timestamps(&timestamps);
        cmds.write_timestamp(&timestamps, 0, false);
        cmds.begin_rendering(&RenderingDesc {
            color: vec![RenderTarget {
                image: &color,
                clear: ClearValue::Color([0.0; 4]),
            }],
            depth: Some(RenderTarget {
                image: &depth,
                clear: ClearValue::Depth(1.0),
            }),
            width: 32,
            height: 32,
        });
        cmds.end_rendering();
        for i in 1..=passes {
            cmds.write_timestamp(&timestamps, i, true);
        }
        ctx.submit_and_wait(cmds).unwrap();
        timestamps.interval_ns(0, passes).unwrap();
    });
    let lavapipe = ctx.info().is_lavapipe;
    eprintln!(
        "{} frames after {SETTLED}: with draws heap {heap} B, resident {rss} kB; \
         without draws heap {heap_clear} B, resident {rss_clear} kB ({})",
        FRAMES - SETTLED,
        ctx.info().driver_info
    );
    assert_eq!((heap, heap_clear), (0, 0), "asperity's heap grew");
    assert!(rss_clear < 1024, "{rss_clear} kB without draws");
    if !lavapipe {
        assert!(rss < 5 * 1024, "{rss} kB over {FRAMES} frames");
    }
    assert_clean(&ctx);
}
