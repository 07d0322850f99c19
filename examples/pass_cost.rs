//! Cost of techniques relative to the first, in one process: every
//! configuration is rendered in turn, round after round (interleaved, so a
//! noisy shared machine slows them alike), each render with `frames` timed
//! frames after its warm-up; the medians over all rounds are reported with
//! each pass's median timestamp, the frame's, and the wall time beside.
//! Validation is off.
//!
//! Run: `LP_NUM_THREADS=2 cargo run --release --example pass_cost -- SCENE SIZE ROUNDS FRAMES
//! 'bump' 'emboss;lights.0.color=[1,1,1]' 'emboss' ...` (each configuration is a technique
//! and `;`-separated `--set` overrides).

use asperity::gpu::{Context, ContextDesc};
use asperity::render::renderer::{RenderOptions, Renderer};
use asperity::scene::desc::SceneDesc;
use asperity::shader::ShaderCompiler;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    anyhow::ensure!(
        args.len() >= 5,
        "usage: pass_cost SCENE WxH ROUNDS FRAMES CONFIG... (CONFIG: technique;key=value;...)"
    );
    let (w, h) = args[1]
        .split_once('x')
        .ok_or_else(|| anyhow::anyhow!("size is WxH"))?;
    let rounds: usize = args[2].parse()?;
    let frames: u32 = args[3].parse()?;
    let ctx = Context::new(&ContextDesc {
        validation: false,
        adapter: None,
        ..Default::default()
    })?;
    let renderer = Renderer::new(ctx, ShaderCompiler::from_env()?);
    let mut scenes = Vec::new();
    for config in &args[4..] {
        let mut parts = config.split(';');
        let technique = parts.next().unwrap_or_default();
        let mut overrides: Vec<String> = parts.map(str::to_string).collect();
        overrides.push(format!("image.size=[{w},{h}]"));
        let mut scene =
            SceneDesc::load(args[0].as_ref(), &overrides, &asperity::technique::Catalog)?;
        for m in scene.desc.materials.values_mut() {
            m.technique = technique.to_string();
        }
        scenes.push((config.clone(), scene));
    }
    // Per configuration: frame timestamps, wall times, per-pass timestamps.
    let mut gpu: Vec<Vec<f64>> = vec![vec![]; scenes.len()];
    let mut wall: Vec<Vec<f64>> = vec![vec![]; scenes.len()];
    let mut passes: Vec<Vec<(String, Vec<f64>)>> = vec![vec![]; scenes.len()];
    for _ in 0..rounds {
        for (i, (_, scene)) in scenes.iter().enumerate() {
            let out = renderer.render(
                scene,
                &RenderOptions {
                    analysis: false,
                    timed_frames: frames,
                    ..Default::default()
                },
            )?;
            gpu[i].extend(&out.timing.gpu_ms);
            wall[i].extend(&out.timing.wall_ms);
            if passes[i].is_empty() {
                passes[i] = out
                    .passes
                    .iter()
                    .map(|p| (p.name.clone(), vec![]))
                    .collect();
            }
            for (slot, p) in passes[i].iter_mut().zip(&out.passes) {
                slot.1.extend(&p.gpu_ms);
            }
        }
    }
    println!(
        "{} at {w}x{h}, {rounds} rounds x {frames} timed frames, LP_NUM_THREADS={}",
        args[0],
        std::env::var("LP_NUM_THREADS").unwrap_or_else(|_| "unset".into())
    );
    let base_gpu = median(&mut gpu[0].clone());
    let base_wall = median(&mut wall[0].clone());
    for (i, (config, _)) in scenes.iter().enumerate() {
        let g = median(&mut gpu[i]);
        let wl = median(&mut wall[i]);
        println!(
            "{config:<48} frame passes {}  timestamps {g:8.3} ms ({:.2}x)  wall {wl:8.3} ms ({:.2}x)",
            passes[i].len(),
            g / base_gpu,
            wl / base_wall
        );
        for (name, v) in passes[i].iter_mut() {
            println!("    {name:<44} {:8.3} ms", median(v));
        }
    }
    Ok(())
}
