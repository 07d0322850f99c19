//! The host's light on asperity's relief: a host shading hook
//! ([`HostHook`]) compiled into every technique's fragment stage, the
//! host's own descriptor set at set [`HOST_SET`], and the G-buffer a hook
//! may write ([`HostTarget::color_attachments`]).
//!
//! The technique finds the surface; the hook shades it. The hook is GLSL
//! that defines `void asp_host_shade(AspSurface s)` and declares its own
//! fragment outputs (`glsl/common/hook.glsl` documents `AspSurface`, field
//! by field). [`Renderer::prepare_for_host_shaded`] registers it with the
//! renderer's shader compiler and plans every pipeline with it: the
//! fragment stages compile with `ASP_HOST_HOOK` set to the hook's content
//! hash, so the SPIR-V caches (memory and disk) and the pipeline cache
//! (the [`crate::render::plan::Variant`] carries the hash in its target)
//! key on the hook's text; the other stages are the default's. A hook
//! that does not compile is refused at prepare in one line naming the
//! host's file and the line in it. A technique whose fragment stage shades
//! without the hook (vertex-lit, the emboss family) is refused by name.
//!
//! Without a hook nothing changes: no technique includes
//! `common/hook.glsl`, and the default path compiles the SPIR-V it always
//! compiled. [`HostHook::brdf`] is asperity's own BRDF as a hook
//! (`glsl/host/brdf.glsl`), for a host that keeps asperity's lighting.
//!
//! The host's set: the host creates a `VkDescriptorSetLayout`, hands it
//! over in [`HostShading::set_layout`] (every pipeline layout then has it
//! as set 3, after asperity's frame, material and object sets; it must
//! outlive the scene), and hands the set to
//! [`HostScene::record_shaded`], which binds it with every draw.

use ash::vk;

use crate::render::error::RenderError;
use crate::render::host::{FrameInputs, HostScene, HostTarget};
use crate::render::host_mesh::HostResources;
use crate::render::host_world::FrameWorld;
use crate::render::options::RenderOptions;
use crate::render::renderer::Renderer;
use crate::render::report::RenderReport;
use crate::scene::desc::LoadedScene;
use crate::shader::HookSource;
use crate::shader::hook::DEFAULT_HOOK;

pub use crate::render::record::HOST_SET;

/// A host shading hook: GLSL text and the file name messages name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostHook {
    /// The host's file name, for messages (nothing is read from it).
    pub file: String,
    /// The GLSL: `void asp_host_shade(AspSurface s)` and the outputs it
    /// writes.
    pub source: String,
}

impl HostHook {
    /// A hook from its file name and text.
    pub fn new(file: impl Into<String>, source: impl Into<String>) -> HostHook {
        HostHook {
            file: file.into(),
            source: source.into(),
        }
    }

    /// asperity's own BRDF as a hook (`glsl/host/brdf.glsl`): colour
    /// attachment 0, as the techniques shade without one.
    pub fn brdf() -> HostHook {
        HostHook::new(
            format!("glsl/{DEFAULT_HOOK}"),
            crate::shader::embedded_source(DEFAULT_HOOK).unwrap_or_default(),
        )
    }
}

/// What a host hands over at prepare to shade asperity's relief itself.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostShading {
    /// The hook every fragment stage ends in.
    pub hook: HostHook,
    /// The host's own set layout, set [`HOST_SET`] of every pipeline
    /// layout (its lights, shadow maps, environment); it must outlive the
    /// scene. `None`: the hook reads no set of the host's.
    pub set_layout: Option<vk::DescriptorSetLayout>,
}

impl HostShading {
    /// `hook` with no set of the host's.
    pub fn new(hook: HostHook) -> HostShading {
        HostShading {
            hook,
            set_layout: None,
        }
    }

    /// With the host's set layout at set [`HOST_SET`].
    pub fn set_layout(self, layout: vk::DescriptorSetLayout) -> HostShading {
        HostShading {
            set_layout: Some(layout),
            ..self
        }
    }
}

impl Renderer {
    /// [`Renderer::prepare_for_host`] with the host's shading: every
    /// fragment stage ends in `shading.hook`, which writes colour
    /// attachment 0 and the target's [`HostTarget::color_attachments`];
    /// every pipeline layout has `shading.set_layout` at set [`HOST_SET`].
    /// Refused in one line: a hook that does not compile (the host's file
    /// and line), a technique that takes no hook, and what
    /// [`Renderer::prepare_for_host`] refuses.
    pub fn prepare_for_host_shaded(
        &self,
        scene: &LoadedScene,
        target: &HostTarget,
        shading: &HostShading,
    ) -> Result<(HostScene, RenderReport), RenderError> {
        let hook = HookSource {
            file: shading.hook.file.clone(),
            text: shading.hook.source.clone(),
        };
        if shading.set_layout == Some(vk::DescriptorSetLayout::null()) {
            return Err(RenderError::Input(
                "HostShading::set_layout is a null VkDescriptorSetLayout".into(),
            ));
        }
        let mut formats = target.formats()?;
        formats.hook = Some(hook.key());
        formats.host_set_layout = shading.set_layout.map(|l| {
            use ash::vk::Handle;
            l.as_raw()
        });
        self.shaders().register_hook(hook);
        let options = RenderOptions {
            target: formats,
            frames_in_flight: target.slots()?,
            ..RenderOptions::default()
        };
        self.prepare_host_scene(scene, target, options, &HostResources::new())
    }
}

impl HostScene {
    /// [`HostScene::record_world`] for a scene prepared with a host set
    /// layout ([`HostShading::set_layout`]): `host_set` is bound at set
    /// [`HOST_SET`] with every draw. Refused in one line where the scene
    /// has no host set layout, and as [`HostScene::record_world`] refuses.
    ///
    /// # Safety
    /// As [`HostScene::record`]; `host_set` was allocated with the layout
    /// handed over at prepare, its descriptors are written, and it stays
    /// valid until the frame completes on the GPU.
    pub unsafe fn record_shaded(
        &self,
        cmd: vk::CommandBuffer,
        inputs: &FrameInputs,
        world: &FrameWorld,
        host_set: vk::DescriptorSet,
    ) -> Result<(), RenderError> {
        // SAFETY: the same contract.
        unsafe { self.record_frame(cmd, inputs, world, false, Some(host_set)) }
    }
}
