//! What a plan asks of the device: the offscreen targets' memory, the
//! check that targets and uploads fit the device, and the device features
//! the plan uses.

use crate::gpu::RequiredFeatures;
use crate::render::error::{RenderError, input};
use crate::render::plan::types::Plan;
use crate::scene::desc::{LoadedScene, Sampling};

impl Plan {
    /// The offscreen frame's targets, `(name, bytes)`: the RGBA32F colour
    /// target, depth, the four RGBA32F analysis targets where asked for, the
    /// RGBA8 accumulation target of multi-pass techniques. A host frame's
    /// targets are the host's.
    pub fn targets(&self, analysis: bool) -> Vec<(&'static str, u64)> {
        if self.target.is_host() {
            return Vec::new();
        }
        let px = u64::from(self.image[0]) * u64::from(self.image[1]);
        let mut t = vec![
            ("colour target (RGBA32F)", px * 16),
            ("depth target (D32)", px * 4),
        ];
        if analysis {
            t.push(("landed target (RGBA32F)", px * 16));
            t.push(("base-uv target (RGBA32F)", px * 16));
            t.push(("cost target (RGBA32F)", px * 16));
            t.push(("normal target (RGBA32F)", px * 16));
        }
        if self.multi_pass() {
            t.push(("accumulation target (RGBA8)", px * 4));
        }
        t
    }

    /// Refuses a plan whose device memory exceeds the device: any one image
    /// or buffer over `maxMemoryAllocationSize`, or the sum over the
    /// largest device-local heap. The analysis targets are counted (the
    /// worst case of the offscreen path).
    pub(super) fn check_device_memory(&self, scene: &LoadedScene) -> Result<(), RenderError> {
        use crate::io::show_bytes;
        let d = &self.device;
        let [w, h] = self.image;
        let targets = self.targets(true);
        let items = targets
            .iter()
            .map(|(n, b)| (n.to_string(), *b))
            .chain(self.uploads.iter().map(|u| (u.item.clone(), u.bytes)));
        let mut total = 0u64;
        for (item, bytes) in items {
            total = total.saturating_add(bytes);
            if bytes > d.max_memory_allocation_size {
                let key = if targets.iter().any(|(n, _)| *n == item) {
                    "image.size"
                } else {
                    "materials"
                };
                let fit = if key == "image.size" {
                    let side = ((d.max_memory_allocation_size / 16) as f64).sqrt().floor();
                    format!("; at most about {side}x{side} pixels fit")
                } else {
                    String::new()
                };
                return Err(input(scene.error(
                    key,
                    format!(
                        "{w}x{h}: the {item} needs {}, over this device's largest allocation of {} (maxMemoryAllocationSize){fit}",
                        show_bytes(bytes),
                        show_bytes(d.max_memory_allocation_size)
                    ),
                )));
            }
        }
        if total > d.device_memory_bytes {
            return Err(input(scene.error(
                "image.size",
                format!(
                    "{w}x{h}: the frame's targets and uploads need {} of device memory, over this device's {} (its largest device-local heap)",
                    show_bytes(total),
                    show_bytes(d.device_memory_bytes)
                ),
            )));
        }
        Ok(())
    }

    /// The device features beyond [`RequiredFeatures::BASE`] the plan uses,
    /// each with what uses it (one line, naming the material and technique,
    /// the option or the target): `dynamicRendering` unless a host target
    /// is a render pass's subpass.
    pub fn feature_needs(&self) -> Vec<(RequiredFeatures, String)> {
        let none = RequiredFeatures {
            dynamic_rendering: false,
            synchronization2: false,
            maintenance4: false,
            ..RequiredFeatures::BASE
        };
        let mut out = Vec::new();
        if self.target.subpass.is_none() {
            out.push((
                RequiredFeatures {
                    dynamic_rendering: true,
                    ..none
                },
                if self.target.is_host() {
                    "the host target's dynamic rendering (HostTarget::render_pass records into a VkRenderPass subpass instead)"
                } else {
                    "the offscreen targets (dynamic rendering)"
                }
                .to_string(),
            ));
        }
        for m in &self.materials {
            let t = m.tunables.technique();
            if t.stages.tess_control.is_some() {
                out.push((
                    RequiredFeatures {
                        tessellation_shader: true,
                        ..none
                    },
                    format!(
                        "materials.{}: technique '{}' (tessellation shaders)",
                        m.name, t.name
                    ),
                ));
            }
        }
        if self.variants.iter().any(|v| v.wireframe) {
            out.push((
                RequiredFeatures {
                    fill_mode_non_solid: true,
                    ..none
                },
                "the wireframe overlay (line polygons)".to_string(),
            ));
        }
        if self.sampling == Sampling::Hardware {
            out.push((
                RequiredFeatures {
                    sampler_anisotropy: true,
                    ..none
                },
                "image.sampling = \"hardware\" (16x anisotropic filtering)".to_string(),
            ));
        }
        out
    }

    /// Every device feature the plan needs: [`RequiredFeatures::BASE`] and
    /// [`Plan::feature_needs`].
    pub fn required_features(&self) -> RequiredFeatures {
        self.feature_needs()
            .into_iter()
            .fold(RequiredFeatures::BASE, |a, (f, _)| a.union(f))
    }

    /// Refuses the plan on a device with `enabled` features when it needs one
    /// more: one line naming the feature and what needs it.
    pub fn check_features(&self, enabled: RequiredFeatures) -> Result<(), RenderError> {
        for (need, why) in self.feature_needs() {
            if let Some(missing) = enabled.lacks(need).first() {
                return Err(input(format!(
                    "{why} needs the device feature {missing}, which {} was created without",
                    self.device.device
                )));
            }
        }
        Ok(())
    }
}
