//! Embedding asperity in an engine that owns the Vulkan device.
//!
//! The "engine" here creates its own instance, device and queue, enabling
//! what `asperity::gpu::RequiredFeatures::ALL` lists; it hands them to
//! asperity, renders a shipped scene through the library, drops asperity,
//! and destroys its own device. asperity never destroys what it did not
//! create.
//!
//! Run: `cargo run --release --example embed -- assets/scenes/bricks-plane.toml out/embed.png`

use ash::vk;
use asperity::gpu::{Context, ExternalDevice, RequiredFeatures};
use asperity::render::renderer::{RenderOptions, Renderer};
use asperity::scene::desc::SceneDesc;
use asperity::shader::ShaderCompiler;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let scene_path = args
        .next()
        .unwrap_or_else(|| "assets/scenes/bricks-plane.toml".into());
    let out = args.next().unwrap_or_else(|| "out/embed.png".into());
    let scene = SceneDesc::load(scene_path.as_ref(), &[], &asperity::technique::Catalog)?;

    // SAFETY: a minimal engine: every handle is created here and destroyed
    // below, after asperity (and everything it made) is gone.
    unsafe {
        let entry = ash::Entry::load()?;
        let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_3);
        let instance = entry.create_instance(
            &vk::InstanceCreateInfo::default().application_info(&app),
            None,
        )?;
        let physical = instance
            .enumerate_physical_devices()?
            .into_iter()
            .next()
            .ok_or_else(|| anyhow::anyhow!("no Vulkan device"))?;
        let family = instance
            .get_physical_device_queue_family_properties(physical)
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
            .ok_or_else(|| anyhow::anyhow!("no graphics queue"))? as u32;
        let priorities = [1.0];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(family)
            .queue_priorities(&priorities)];
        let core = vk::PhysicalDeviceFeatures::default()
            .tessellation_shader(true)
            .pipeline_statistics_query(true)
            .fill_mode_non_solid(true)
            .sampler_anisotropy(true);
        let mut f13 = vk::PhysicalDeviceVulkan13Features::default()
            .dynamic_rendering(true)
            .synchronization2(true)
            .maintenance4(true);
        let device = instance.create_device(
            physical,
            &vk::DeviceCreateInfo::default()
                .queue_create_infos(&queues)
                .enabled_features(&core)
                .push_next(&mut f13),
            None,
        )?;
        let queue = device.get_device_queue(family, 0);

        {
            let ctx = Context::from_external(ExternalDevice {
                entry: entry.clone(),
                instance: instance.clone(),
                physical_device: physical,
                device: device.clone(),
                queue_family_index: family,
                queue,
                enabled_features: RequiredFeatures::ALL,
                allocator: None,
            })?;
            let renderer = Renderer::new(ctx, ShaderCompiler::from_env()?);
            let frame = renderer.render(&scene, &RenderOptions::default())?;
            asperity::io::write_png_atomic(out.as_ref(), &frame.color)?;
            println!(
                "rendered {} through the engine's device into {out}",
                scene.file.display()
            );
        }

        device.device_wait_idle()?;
        device.destroy_device(None);
        instance.destroy_instance(None);
    }
    Ok(())
}
