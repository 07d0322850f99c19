//! `--host-mesh`: a pom material drawn on the engine's own cube vertex and
//! index buffers (position, normal and uv interleaved, 32 bytes a vertex,
//! u16 indices), with the engine's own `R8_UNORM` `VkImage` as its height
//! map: the engine creates and uploads both itself and hands them to
//! asperity in a `HostResources`, with the CPU copy asperity derives the
//! tangent frame and the plan from.
//!
//! Shared by the example's `main.rs` and asperity's `tests/host_mesh.rs`.

use crate::engine::*;

/// The cube's half-size, world units.
pub const HALF: f32 = 0.5;

/// Texels a side of the height map.
pub const MAP_SIDE: u32 = 64;

/// Bytes a vertex: position, normal, uv.
pub const STRIDE: u32 = 32;

/// The cube as the engine keeps it on the CPU: 24 vertices (four a face,
/// each face's uv 0..1) and 36 u16 indices, counter-clockwise from outside.
pub struct CubeArrays {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub uvs: Vec<[f32; 2]>,
    pub indices: Vec<u16>,
}

pub fn cube_arrays() -> CubeArrays {
    let mut c = CubeArrays {
        positions: Vec::new(),
        normals: Vec::new(),
        uvs: Vec::new(),
        indices: Vec::new(),
    };
    // (normal, u axis, v axis) with u x v = normal: counter-clockwise.
    let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
        ([1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]),
        ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
        ([0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    ];
    for (n, a, b) in faces {
        let (n, a, b) = (Vec3::from(n), Vec3::from(a), Vec3::from(b));
        let first = c.positions.len() as u16;
        for (s, t) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
            let p = (n + a * (2.0 * s - 1.0) + b * (2.0 * t - 1.0)) * HALF;
            c.positions.push(p.to_array());
            c.normals.push(n.to_array());
            c.uvs.push([s, t]);
        }
        c.indices.extend([0, 1, 2, 0, 2, 3].map(|k: u16| first + k));
    }
    c
}

impl CubeArrays {
    /// The interleaved vertex bytes (position, normal, uv).
    pub fn vertex_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        let vertices = self.positions.iter().zip(&self.normals).zip(&self.uvs);
        for ((p, n), uv) in vertices {
            for f in p.iter().chain(n).chain(uv) {
                out.extend_from_slice(&f.to_le_bytes());
            }
        }
        out
    }

    /// The CPU copy asperity derives the frame and the plan from.
    pub fn mesh_base(&self) -> Result<MeshBase, Error> {
        let indices: Vec<u32> = self.indices.iter().map(|&i| u32::from(i)).collect();
        Ok(MeshBase::from_arrays(
            "cube",
            &self.positions,
            &self.normals,
            &self.uvs,
            None,
            &indices,
        )?)
    }
}

/// The engine's height map: raised square tiles with bevelled edges, 8 bits,
/// row `j` at `v = (j + 0.5) / side`.
pub fn height_texels() -> Vec<u8> {
    let side = MAP_SIDE as i32;
    let tile = side / 4;
    (0..side * side)
        .map(|k| {
            let (i, j) = (k % side, k / side);
            let edge = |x: i32| (x % tile).min(tile - 1 - x % tile);
            let d = edge(i).min(edge(j));
            (d.min(4) * 255 / 4) as u8
        })
        .collect()
}

/// The scene asperity draws: the cube, pom with its depth offset on the
/// height map's CPU copy.
pub fn scene() -> Result<LoadedScene, Error> {
    scene_for("pom")
}

/// The cube drawn with `technique` (pom with its depth offset).
pub fn scene_for(technique: &str) -> Result<LoadedScene, Error> {
    scene_with(technique, None)
}

/// [`scene_for`] with an albedo map's CPU copy (sRGB RGBA8, image order:
/// top row first).
pub fn scene_with(
    technique: &str,
    albedo: Option<asperity::image::RgbaImage>,
) -> Result<LoadedScene, Error> {
    let texels: Vec<u16> = height_texels().iter().map(|&t| u16::from(t)).collect();
    let map = asperity::surface::HeightMap::from_texels(
        MAP_SIDE,
        MAP_SIDE,
        asperity::surface::BitDepth::Eight,
        texels,
    )?;
    let material = Material::new(technique)
        .height_pixels(map)
        .height_scale(0.06)
        .albedo([0.75, 0.62, 0.45]);
    let material = match albedo {
        Some(image) => material.albedo_pixels(image),
        None => material,
    };
    Ok(SceneBuilder::new()
        .image_size(256, 192)
        .orbit(28.0, 35.0, 2.8)
        .material(
            "tiles",
            if technique == "pom" {
                material.param("pom", "depth_offset", true)
            } else {
                material
            },
        )
        .object(
            Object::mesh(cube_arrays().mesh_base()?)
                .name("cube")
                .material("tiles"),
        )
        .build(&Catalog)?)
}

struct Owned {
    buffer: vk::Buffer,
    allocation: Option<Allocation>,
}

/// One of the engine's sampled images, `side x side`, uploaded once and
/// left in `SHADER_READ_ONLY_OPTIMAL`.
pub struct HostImage {
    image: vk::Image,
    view: vk::ImageView,
    allocation: Option<Allocation>,
    pub format: vk::Format,
    pub side: u32,
}

impl HostImage {
    /// A `format` image of `side x side` texels holding `texels` (rows in
    /// `v` order, as that format stores them).
    pub fn new(
        engine: &Engine,
        format: vk::Format,
        side: u32,
        texels: &[u8],
    ) -> Result<HostImage, Error> {
        let staging = buffer(engine, texels, vk::BufferUsageFlags::TRANSFER_SRC)?;
        let d = engine.device();
        let range = vk::ImageSubresourceRange {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            base_mip_level: 0,
            level_count: 1,
            base_array_layer: 0,
            layer_count: 1,
        };
        let extent = vk::Extent3D {
            width: side,
            height: side,
            depth: 1,
        };
        // SAFETY: the engine's own image, uploaded once and waited for.
        let made = unsafe {
            let image = d.create_image(
                &vk::ImageCreateInfo::default()
                    .image_type(vk::ImageType::TYPE_2D)
                    .format(format)
                    .extent(extent)
                    .mip_levels(1)
                    .array_layers(1)
                    .samples(vk::SampleCountFlags::TYPE_1)
                    .tiling(vk::ImageTiling::OPTIMAL)
                    .usage(vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST),
                None,
            )?;
            let allocation = engine.allocate(
                "engine sampled image",
                d.get_image_memory_requirements(image),
                MemoryLocation::GpuOnly,
                false,
            )?;
            d.bind_image_memory(image, allocation.memory(), allocation.offset())?;
            engine.submit_once(|cmd| {
                let barrier =
                    |old,
                     new,
                     src: (vk::PipelineStageFlags2, vk::AccessFlags2),
                     dst: (vk::PipelineStageFlags2, vk::AccessFlags2)| {
                        [vk::ImageMemoryBarrier2::default()
                            .src_stage_mask(src.0)
                            .src_access_mask(src.1)
                            .dst_stage_mask(dst.0)
                            .dst_access_mask(dst.1)
                            .old_layout(old)
                            .new_layout(new)
                            .image(image)
                            .subresource_range(range)]
                    };
                let copy = (
                    vk::PipelineStageFlags2::COPY,
                    vk::AccessFlags2::TRANSFER_WRITE,
                );
                let before = barrier(
                    vk::ImageLayout::UNDEFINED,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    (vk::PipelineStageFlags2::NONE, vk::AccessFlags2::NONE),
                    copy,
                );
                d.cmd_pipeline_barrier2(
                    cmd,
                    &vk::DependencyInfo::default().image_memory_barriers(&before),
                );
                let region = color_copy(extent);
                d.cmd_copy_buffer_to_image(
                    cmd,
                    staging.buffer,
                    image,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &[region],
                );
                // asperity samples it in every stage that reads maps.
                let after = barrier(
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                    copy,
                    (
                        vk::PipelineStageFlags2::ALL_GRAPHICS,
                        vk::AccessFlags2::SHADER_SAMPLED_READ,
                    ),
                );
                d.cmd_pipeline_barrier2(
                    cmd,
                    &vk::DependencyInfo::default().image_memory_barriers(&after),
                );
            })?;
            let view = d.create_image_view(
                &vk::ImageViewCreateInfo::default()
                    .image(image)
                    .view_type(vk::ImageViewType::TYPE_2D)
                    .format(format)
                    .subresource_range(range),
                None,
            )?;
            HostImage {
                image,
                view,
                allocation: Some(allocation),
                format,
                side,
            }
        };
        free(engine, staging);
        Ok(made)
    }

    /// The image as asperity is told of it (its format as created, or
    /// `format` to see a wrong one refused).
    pub fn texture(&self, format: vk::Format) -> HostTexture {
        HostTexture {
            view: self.view,
            format,
            width: self.side,
            height: self.side,
        }
    }

    /// Destroys it (after every frame that sampled it).
    pub fn destroy(mut self, engine: &Engine) -> Result<(), Error> {
        engine.wait_idle()?;
        let d = engine.device();
        // SAFETY: no frame uses it any more (waited above).
        unsafe {
            d.destroy_image_view(self.view, None);
            d.destroy_image(self.image, None);
        }
        if let Some(a) = self.allocation.take() {
            engine
                .allocator()
                .lock()
                .map_err(|_| "allocator poisoned")?
                .free(a)?;
        }
        Ok(())
    }
}

/// The engine's own cube buffers and height image, created and uploaded by
/// the engine; destroyed by [`HostAssets::destroy`] after asperity's scene
/// is gone.
pub struct HostAssets {
    vertices: Owned,
    indices: Owned,
    height: HostImage,
    pub vertex_count: u32,
    pub index_count: u32,
}

fn buffer(engine: &Engine, bytes: &[u8], usage: vk::BufferUsageFlags) -> Result<Owned, Error> {
    let d = engine.device();
    // SAFETY: plain creation on the engine's device; host-visible memory.
    unsafe {
        let buffer = d.create_buffer(
            &vk::BufferCreateInfo::default()
                .size(bytes.len() as u64)
                .usage(usage),
            None,
        )?;
        let mut allocation = engine.allocate(
            "engine host-mesh buffer",
            d.get_buffer_memory_requirements(buffer),
            MemoryLocation::CpuToGpu,
            true,
        )?;
        d.bind_buffer_memory(buffer, allocation.memory(), allocation.offset())?;
        allocation
            .mapped_slice_mut()
            .ok_or("host-mesh buffer not mapped")?[..bytes.len()]
            .copy_from_slice(bytes);
        Ok(Owned {
            buffer,
            allocation: Some(allocation),
        })
    }
}

impl HostAssets {
    /// The cube's buffers and the `format` height image (`texels`, its
    /// bytes as that format stores them), uploaded by the engine.
    pub fn new(
        engine: &Engine,
        cube: &CubeArrays,
        format: vk::Format,
        texels: &[u8],
    ) -> Result<HostAssets, Error> {
        let vertices = buffer(
            engine,
            &cube.vertex_bytes(),
            vk::BufferUsageFlags::VERTEX_BUFFER,
        )?;
        let index_bytes: Vec<u8> = cube.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let indices = buffer(engine, &index_bytes, vk::BufferUsageFlags::INDEX_BUFFER)?;
        let height = HostImage::new(engine, format, MAP_SIDE, texels)?;
        Ok(HostAssets {
            vertices,
            indices,
            height,
            vertex_count: cube.positions.len() as u32,
            index_count: cube.indices.len() as u32,
        })
    }

    /// The cube in the engine's buffers, as asperity is told of it.
    pub fn mesh(&self) -> HostMesh {
        let f3 = vk::Format::R32G32B32_SFLOAT;
        HostMesh {
            vertex_buffers: vec![HostVertexBuffer {
                buffer: self.vertices.buffer,
                offset: 0,
                stride: STRIDE,
            }],
            layout: HostVertexLayout {
                position: HostAttribute::new(0, 0, f3),
                normal: Some(HostAttribute::new(0, 12, f3)),
                uv: Some(HostAttribute::new(0, 24, vk::Format::R32G32_SFLOAT)),
                tangent: None,
            },
            index_buffer: self.indices.buffer,
            index_offset: 0,
            index_type: HostIndexType::U16,
            index_count: self.index_count,
            vertex_count: self.vertex_count,
        }
    }

    /// The height image, as asperity is told of it (`format`: see
    /// [`HostImage::texture`]).
    pub fn height(&self, format: vk::Format) -> HostTexture {
        self.height.texture(format)
    }

    /// Everything the scene draws from the engine: the cube, the height map.
    pub fn resources(&self) -> HostResources {
        HostResources::new().mesh("cube", self.mesh()).maps(
            "tiles",
            HostMaps {
                height: Some(self.height(self.height.format)),
                albedo: None,
            },
        )
    }

    /// Destroys the engine's objects (after every frame that used them,
    /// and after asperity's scene is dropped).
    pub fn destroy(self, engine: &Engine) -> Result<(), Error> {
        self.height.destroy(engine)?;
        free(engine, self.vertices);
        free(engine, self.indices);
        Ok(())
    }
}

fn free(engine: &Engine, mut owned: Owned) {
    // SAFETY: the engine's own buffer, no longer in use.
    unsafe { engine.device().destroy_buffer(owned.buffer, None) };
    if let (Some(a), Ok(mut alloc)) = (owned.allocation.take(), engine.allocator().lock()) {
        let _ = alloc.free(a);
    }
}

/// `--host-mesh`: `frames` frames of the scene drawn from the engine's
/// cube and height image; returns the last frame (RGBA8, sRGB-encoded).
pub fn run(engine: &mut Engine, frames: u32) -> Result<Vec<u8>, Error> {
    let scene = scene()?;
    let cube = cube_arrays();
    let format = vk::Format::R8_UNORM;
    let assets = HostAssets::new(engine, &cube, format, &height_texels())?;
    let rgba = {
        let renderer = Renderer::new(engine.asperity_context()?, ShaderCompiler::from_env()?);
        let (prepared, _) = renderer.prepare_for_host_resources(
            &scene,
            &engine.host_target(),
            HostDiagnostics::default(),
            &assets.resources(),
        )?;
        let rgba = draw_frames(engine, &prepared, &scene, frames)?;
        drop(prepared);
        rgba
    };
    assets.destroy(engine)?;
    Ok(rgba)
}

/// The scene camera's view and projection, as the engine's `Mat4`s.
pub fn camera_matrices(scene: &LoadedScene) -> (Mat4, Mat4) {
    let camera = asperity::scene::camera(&scene.desc);
    (
        camera.view_matrix().as_mat4(),
        camera.projection().as_mat4(),
    )
}

/// `frames` frames of `prepared`, the camera swinging towards the scene's
/// own view (which the last frame shows), then the engine's image.
pub fn draw_frames(
    engine: &mut Engine,
    prepared: &HostScene,
    scene: &LoadedScene,
    frames: u32,
) -> Result<Vec<u8>, Error> {
    let (view, projection) = camera_matrices(scene);
    for f in 0..frames {
        let turn = Mat4::from_axis_angle(Vec3::Y, (frames - 1 - f) as f32 * 4f32.to_radians());
        engine.frame(prepared, view * turn, projection)?;
    }
    engine.read_back()
}

/// The example's `--host-mesh` mode: its own engine, [`run`], the image
/// written to `out`, the summary line; an error on any validation message.
pub fn main(frames: u32, out: &str) -> Result<(), Error> {
    let [width, height] = scene()?.desc.image.size;
    let mut engine = Engine::new(EngineDesc {
        width,
        height,
        ..EngineDesc::default()
    })?;
    let rgba = run(&mut engine, frames)?;
    drop(engine);
    let image = asperity::image::RgbaImage::from_raw(width, height, rgba).ok_or("readback size")?;
    asperity::io::write_png_atomic(out.as_ref(), &image)?;
    let errors = VALIDATION_ERRORS.load(std::sync::atomic::Ordering::SeqCst)
        + VALIDATION_WARNINGS.load(std::sync::atomic::Ordering::SeqCst);
    println!(
        "host-engine: host mesh: pom on the engine's cube vertex buffer (24 vertices, u16 indices) and its R8_UNORM {MAP_SIDE}x{MAP_SIDE} height image, {frames} frames, 2 in flight, {width}x{height}; wrote {out}; validation messages {errors}"
    );
    if errors > 0 {
        return Err(format!("{errors} validation messages").into());
    }
    Ok(())
}
