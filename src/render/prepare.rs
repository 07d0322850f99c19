//! Prepare: the GPU resources a [`Plan`] names (pipelines, height and
//! albedo maps, derived maps, meshes, uniform blocks, descriptor sets),
//! built in the plan's upload order; what each cost goes into the
//! [`RenderReport`], and the uploads made are checked against the plan's.

use crate::render::error::input;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use glam::{DMat4, DVec3};

use crate::gpu::{
    Buffer, BufferUsage, Context, DescriptorPool, DescriptorSet, DescriptorWrite, FilterGpu,
    Format, GraphicsPipeline, Image, Sampler, SamplerDesc,
};
use crate::lighting::{self, LightSet};
use crate::render::color::linear_albedo;
use crate::render::derived::{self, BuildInput, BuiltMap};
use crate::render::error::RenderError;
use crate::render::host_mesh::{self, HostDraw, HostMaps, HostMesh, HostResources};
use crate::render::pipelines::{self, ALBEDO_BINDING, HEIGHT_BINDING, PipelineCache};
use crate::render::plan::{
    self, DrawMode, Plan, PlannedMaterial, PlannedObject, object_model_view,
};
use crate::render::quad_diagonal::QuadDiagonal;
use crate::render::report::{RenderReport, UploadKind};
use crate::render::tess;
use crate::render::uniforms::{Std140, view_lights_with};
pub use crate::render::upload::Uploader;
use crate::scene::camera::Camera;
use crate::scene::desc::{LightDesc, LoadedScene, MaterialDesc, ObjectDesc, Sampling};
use crate::scene::maps::material_height;
use crate::scene::mesh::{Mesh, Vertex};
use crate::shader::ShaderCompiler;
use crate::surface::{AddressMode, BitDepth, HeightMap};
use crate::technique::MapKind;

/// One material instance on the device: its block, its set, and the
/// textures the set points at (kept alive here).
struct InstanceGpu {
    _ubo: Buffer,
    _textures: Vec<Arc<Image>>,
    set: DescriptorSet,
}

/// An object's vertices: asperity's own buffers, or a host's
/// ([`crate::render::host_mesh`]) with asperity's frame buffer.
pub(crate) enum MeshGpu {
    Own { vertices: Buffer, indices: Buffer },
    Host(HostDraw),
}

/// One object on the device.
pub(crate) struct ObjectGpu {
    pub(crate) mesh: MeshGpu,
    pub(crate) index_count: u32,
    /// The culling pad and slope bounds of the object block.
    cull: [f32; 3],
    /// The slab's side walls (vertices, indices, index count).
    pub(crate) walls: Option<(Buffer, Buffer, u32)>,
}

/// One block and the set that binds it.
pub(crate) struct BlockGpu {
    ubo: Buffer,
    pub(crate) set: DescriptorSet,
}

/// The blocks that follow the camera (the frame block, and each object's
/// block per draw mode), one slot per frame in flight: a host writes slot
/// `frame % frames_in_flight` while the GPU may still read the others.
pub(crate) struct FrameSlot {
    frame: BlockGpu,
    /// Per object, per draw mode in the plan's draw order.
    objects: Vec<Vec<BlockGpu>>,
    /// The host's own descriptor set of the record under way (its raw
    /// handle; 0: none), bound at set 3 with every draw
    /// (`render::host_shading`); written under the host scene's lock.
    host_set: std::sync::atomic::AtomicU64,
}

impl FrameSlot {
    pub(crate) fn frame_set(&self) -> &DescriptorSet {
        &self.frame.set
    }

    /// The set of object `object`'s block for its `draw`-th draw mode.
    pub(crate) fn object_set(&self, object: usize, draw: usize) -> &DescriptorSet {
        &self.objects[object][draw].set
    }

    /// The host's set the next draws bind at set 3, if any.
    pub(crate) fn host_set(&self) -> Option<ash::vk::DescriptorSet> {
        use ash::vk::Handle;
        let raw = self.host_set.load(std::sync::atomic::Ordering::Acquire);
        (raw != 0).then(|| ash::vk::DescriptorSet::from_raw(raw))
    }

    /// Sets (or clears) the host's set for the next draws.
    pub(crate) fn set_host_set(&self, set: Option<ash::vk::DescriptorSet>) {
        use ash::vk::Handle;
        let raw = set.map_or(0, |s| s.as_raw());
        self.host_set
            .store(raw, std::sync::atomic::Ordering::Release);
    }
}

/// A scene's GPU resources, ready to be recorded.
pub struct Prepared {
    /// The plan the resources were built from.
    pub plan: Plan,
    /// The scene's camera (slot 0's blocks were written with it).
    pub camera: Camera,
    /// By [`Plan::variants`] index.
    pub(crate) pipelines: Vec<Arc<GraphicsPipeline>>,
    pub(crate) encode: Option<Arc<GraphicsPipeline>>,
    /// [`Plan::frames_in_flight`] slots; the offscreen path uses the first.
    pub(crate) slots: Vec<FrameSlot>,
    instances: Vec<InstanceGpu>,
    pub(crate) objects: Vec<ObjectGpu>,
    pub(crate) sampler: Sampler,
    pool: DescriptorPool,
    /// The scene's lights and objects, whose blocks are rewritten for each
    /// host frame's camera.
    lights: Vec<LightDesc>,
    pub(crate) object_descs: Vec<ObjectDesc>,
    _dummy: Image,
}

/// Where a frame's camera is: the scene's own (positions relative to the
/// eye in f64, as the offscreen path renders), or a host engine's view and
/// projection matrices (built once per frame on the stack: the size
/// difference between the variants costs nothing).
#[allow(clippy::large_enum_variant)]
pub(crate) enum FrameView<'a> {
    Scene(&'a Camera),
    Host {
        view: DMat4,
        projection: DMat4,
        viewport: [f32; 2],
    },
}

impl FrameView<'_> {
    /// World point to view space.
    fn point(&self, p: DVec3) -> DVec3 {
        match self {
            FrameView::Scene(c) => c.to_view(p),
            FrameView::Host { view, .. } => view.transform_point3(p),
        }
    }

    /// World direction to view space (normalised).
    fn direction(&self, d: DVec3) -> DVec3 {
        match self {
            FrameView::Scene(c) => c.dir_to_view(d),
            FrameView::Host { view, .. } => view.transform_vector3(d).normalize(),
        }
    }

    /// View space to world (a host shading hook's `view_to_world`).
    fn view_to_world(&self) -> DMat4 {
        match self {
            FrameView::Scene(c) => c.view_matrix().inverse(),
            FrameView::Host { view, .. } => view.inverse(),
        }
    }

    fn projection(&self) -> DMat4 {
        match self {
            FrameView::Scene(c) => c.projection(),
            FrameView::Host { projection, .. } => *projection,
        }
    }

    fn viewport(&self) -> [f32; 2] {
        match self {
            FrameView::Scene(c) => [c.width as f32, c.height as f32],
            FrameView::Host { viewport, .. } => *viewport,
        }
    }

    /// The object's model-view and normal matrices; on a host frame with
    /// `model` (object to world: a rotation and translation at the
    /// object's own scale, [`SlotWorld`]) where the host placed it, else
    /// (and always in the scene's own view) where the scene does.
    fn object(&self, o: &ObjectDesc, model: Option<DMat4>) -> (DMat4, DMat4) {
        let scale = o.transform.scale.unwrap_or(1.0);
        match self {
            FrameView::Scene(c) => (
                object_model_view(c, o),
                DMat4::from_mat3(c.view_rotation * crate::scene::rotation(&o.transform)),
            ),
            FrameView::Host { view, .. } => {
                let rotation = match model {
                    Some(m) => glam::DMat3::from_mat4(m) * (1.0 / scale),
                    None => crate::scene::rotation(&o.transform),
                };
                let model = model.unwrap_or_else(|| {
                    DMat4::from_translation(DVec3::from(o.transform.translation))
                        * DMat4::from_mat3(rotation)
                        * DMat4::from_scale(DVec3::splat(scale))
                });
                let mv = *view * model;
                // The inverse transpose keeps normals normal under any
                // view; for a rigid view it is the view's rotation times
                // the object's.
                let r = glam::DMat3::from_mat4(*view) * rotation;
                (mv, DMat4::from_mat3(r.inverse().transpose()))
            }
        }
    }
}

/// What a host frame changes of the prepared world (`render::host_world`
/// checks it): per object index an object-to-world matrix (a rotation and
/// translation at the object's prepared scale) or `None` (where the scene
/// put it), and the lights in world space (`None`: the scene's).
pub(crate) struct SlotWorld<'a> {
    pub(crate) model: &'a dyn Fn(usize) -> Option<DMat4>,
    pub(crate) lights: Option<&'a [LightDesc]>,
}

impl Prepared {
    /// Rewrites slot `slot`'s frame and object blocks for `view` and
    /// `world` (host frames).
    ///
    /// # Safety
    /// The slot's previous frame has completed on the GPU, and no other
    /// thread writes the same slot meanwhile (`HostScene::record` holds its
    /// lock).
    pub(crate) unsafe fn write_slot(
        &self,
        slot: usize,
        view: &FrameView,
        world: &SlotWorld,
    ) -> Result<(), RenderError> {
        let frame = frame_bytes(world.lights.unwrap_or(&self.lights), view, &self.plan)?;
        let FrameSlot {
            frame: f, objects, ..
        } = &self.slots[slot];
        // SAFETY: the caller's contract: nothing else touches the slot.
        unsafe { f.ubo.write_shared(0, &frame) }?;
        for (i, (o, po)) in self.object_descs.iter().zip(&self.plan.objects).enumerate() {
            let model = (world.model)(i);
            for (block, mode) in objects[i].iter().zip(&po.draws) {
                let bytes = object_block(view, (o, model), i as i32, self.objects[i].cull, *mode);
                // SAFETY: as above.
                unsafe { block.ubo.write_shared(0, &bytes) }?;
            }
        }
        Ok(())
    }

    /// The material set of object `i`.
    pub(crate) fn material_set(&self, object: usize) -> &DescriptorSet {
        &self.instances[self.plan.objects[object].instance].set
    }

    /// A descriptor set for the encode pass sampling `accumulation`.
    pub fn encode_set(&self, accumulation: &Image) -> Result<Option<DescriptorSet>, RenderError> {
        match &self.encode {
            Some(p) => Ok(Some(self.pool.allocate_for_graphics(
                p,
                0,
                &[DescriptorWrite::Sampled(0, accumulation, &self.sampler)],
            )?)),
            None => Ok(None),
        }
    }
}

/// What [`prepare`] needs of the renderer.
pub struct PrepareContext<'a> {
    /// The device the resources are made on.
    pub ctx: &'a Context,
    /// Compiles each variant's stages (cached per process).
    pub shaders: &'a ShaderCompiler,
    /// Pipelines already built, by variant.
    pub pipelines: &'a PipelineCache,
    /// The root of the precomputed maps' disk caches, each kind in its
    /// own subfolder (`None`: memory only; [`derived::cache_subdir`]).
    pub cache_dir: Option<PathBuf>,
    /// A host's meshes and maps, drawn and sampled where they are (the
    /// plan went through [`host_mesh`]'s `apply` with them).
    pub host: Option<&'a HostResources>,
    /// The device's level-1 quad diagonal (the renderer's cached probe),
    /// asked only by a plan that draws quad patches in error mode.
    pub quad_diagonal: &'a dyn Fn() -> Result<QuadDiagonal, RenderError>,
}

/// Whether `plan` draws quad patches in error mode with equal spacing (a
/// material with the bound on a quad grid), whose TCS draws a level-1
/// patch along its better diagonal and so reads the device's
/// (`frame.counts.w`).
fn splits_level_one(plan: &Plan) -> bool {
    plan.materials.iter().any(|m| {
        let equal = !m.tunables.has("spacing") || m.tunables.get("spacing") == 0.0;
        equal
            && m.derived
                .iter()
                .any(|d| matches!(d, derived::PlannedDerived::TessBound { grid, .. } if grid.quads))
    })
}

/// Builds everything `plan` names for `scene`.
pub fn prepare(
    c: &PrepareContext,
    scene: &LoadedScene,
    plan: Plan,
    report: &mut RenderReport,
) -> Result<Prepared, RenderError> {
    // The scene as drawn: auto's choices applied.
    let resolved = plan.resolved.clone();
    let scene = resolved.as_deref().unwrap_or(scene);
    // A feature the device lacks stops before anything is built.
    plan.check_features(c.ctx.info().features)?;
    let mut plan = plan;
    if splits_level_one(&plan) {
        plan.device.quad_diagonal = Some((c.quad_diagonal)()?);
    }
    // Pipelines first: a shader error stops before any map is built.
    let pipelines: Vec<Arc<GraphicsPipeline>> = plan
        .variants
        .iter()
        .map(|v| c.pipelines.get(c.ctx, c.shaders, v, report))
        .collect::<Result<_, _>>()?;
    let encode = if plan.multi_pass() {
        Some(c.pipelines.encode(c.ctx, c.shaders, report)?)
    } else {
        None
    };
    let layout = pipelines
        .first()
        .cloned()
        .ok_or_else(|| input("the scene's objects name no usable material"))?;
    let hardware = plan.sampling == Sampling::Hardware;
    let camera = crate::scene::camera(&scene.desc);
    let mut up = Uploader {
        ctx: c.ctx,
        report,
        hardware,
    };
    let dummy = up.texture("dummy", Format::Rgba8Unorm, 1, 1, &[0, 0, 0, 0], false)?;
    let sampler = Sampler::new(
        c.ctx,
        &SamplerDesc {
            filter: if hardware {
                FilterGpu::Linear
            } else {
                FilterGpu::Nearest
            },
            mipmaps: hardware,
            address: crate::gpu::AddressModeGpu::Repeat,
            anisotropy: hardware.then_some(16.0),
        },
    )?;
    let draws: usize = plan.objects.iter().map(|o| o.draws.len()).sum();
    let per_slot = 1 + draws;
    let sets = 1 + plan.instances.len() + per_slot * plan.frames_in_flight as usize;
    let pool = DescriptorPool::new(c.ctx, sets as u32)?;
    let mut instances = Vec::new();
    let mut slopes = Vec::new();
    for pm in &plan.materials {
        let (mut made, slope) = prepare_material(
            scene,
            (pm, c.host.and_then(|h| h.maps_of(&pm.name))),
            c.cache_dir.as_deref(),
            &mut up,
            &pool,
            &layout,
            &dummy,
            &sampler,
        )?;
        instances.append(&mut made);
        slopes.push(slope);
    }
    let slot_count = plan.frames_in_flight as usize;
    let mut objects = Vec::new();
    let mut object_blocks: Vec<Vec<Vec<BlockGpu>>> = (0..slot_count).map(|_| Vec::new()).collect();
    let view = FrameView::Scene(&camera);
    for (i, (o, po)) in scene.desc.objects.iter().zip(&plan.objects).enumerate() {
        let slope = slopes[po.material_index];
        let m = &scene.desc.materials[&o.material];
        let (object, blocks) = prepare_object(
            &view,
            &plan,
            (o, m),
            (po, c.host.and_then(|h| h.mesh_of(&po.name))),
            i,
            slope,
            &mut up,
            (&pool, &layout),
        )?;
        objects.push(object);
        for (slot, b) in object_blocks.iter_mut().zip(blocks) {
            slot.push(b);
        }
    }
    let lights = scene.desc.lights.clone();
    let frame = frame_bytes(&lights, &view, &plan)?;
    let mut slots = Vec::new();
    for (k, objects) in object_blocks.into_iter().enumerate() {
        let item = format!("frame{}", plan::slot_suffix(k as u32));
        let ubo = up.buffer(&item, UploadKind::Uniform, &frame, BufferUsage::UNIFORM)?;
        let set = pool.allocate_for_graphics(&layout, 0, &[DescriptorWrite::Uniform(0, &ubo)])?;
        slots.push(FrameSlot {
            frame: BlockGpu { ubo, set },
            objects,
            host_set: Default::default(),
        });
    }
    check_uploads(&plan, up.report)?;
    Ok(Prepared {
        plan,
        camera,
        pipelines,
        encode,
        slots,
        instances,
        objects,
        sampler,
        pool,
        lights,
        object_descs: scene.desc.objects.clone(),
        _dummy: dummy,
    })
}

/// The plan predicted every upload: a difference is a bug in the plan.
fn check_uploads(plan: &Plan, report: &RenderReport) -> Result<(), RenderError> {
    if plan.uploads == report.uploads {
        return Ok(());
    }
    let first = plan
        .uploads
        .iter()
        .zip(&report.uploads)
        .find(|(a, b)| a != b)
        .map(|(a, b)| format!("planned {a:?}, made {b:?}"))
        .unwrap_or_else(|| {
            format!(
                "planned {} uploads, made {}",
                plan.uploads.len(),
                report.uploads.len()
            )
        });
    Err(RenderError::Internal(format!(
        "the uploads differ from the plan's: {first}"
    )))
}

fn height_texels(map: &HeightMap) -> (Format, Vec<u8>) {
    match map.bits() {
        BitDepth::Eight => (
            Format::R8Unorm,
            map.texels().iter().map(|v| *v as u8).collect(),
        ),
        BitDepth::Sixteen => (
            Format::R16Unorm,
            map.texels().iter().flat_map(|v| v.to_le_bytes()).collect(),
        ),
    }
}

/// One material's maps and instances; returns them with the relief's
/// slope bounds (displacement techniques' culling).
#[allow(clippy::too_many_arguments)]
fn prepare_material(
    scene: &LoadedScene,
    (pm, host): (&PlannedMaterial, Option<&HostMaps>),
    cache_root: Option<&Path>,
    up: &mut Uploader,
    pool: &DescriptorPool,
    layout: &GraphicsPipeline,
    dummy: &Image,
    sampler: &Sampler,
) -> Result<(Vec<InstanceGpu>, [f64; 2]), RenderError> {
    let m = &scene.desc.materials[&pm.name];
    let t = pm.tunables.technique();
    let mut height_map = None;
    if pm.height {
        let start = Instant::now();
        height_map = material_height(scene, &pm.name, m).map_err(input)?;
        up.cost(format!("height map {}", pm.name), start);
    }
    let slope = match &height_map {
        Some(h) if t.uses(MapKind::Displacement) => tess::slope_bounds(h, m.height_scale),
        _ => [0.0; 2],
    };
    let flat;
    let h_ref = match &height_map {
        Some(h) => h,
        None => {
            flat = HeightMap::from_fn(1, 1, BitDepth::Sixteen, |_, _| 0.0).map_err(input)?;
            &flat
        }
    };
    let mut shared: Vec<(u32, Arc<Image>)> = Vec::new();
    // The host's own views, sampled where they are (its layout and life).
    let mut host_views: Vec<(u32, ash::vk::ImageView)> = Vec::new();
    let host_height = host.and_then(|h| h.height);
    let host_albedo = host.and_then(|h| h.albedo);
    if let Some(t) = host_height.filter(|_| pm.height_sampled) {
        host_views.push((HEIGHT_BINDING, t.view));
    }
    if let Some(t) = host_albedo.filter(|_| pm.albedo_map) {
        host_views.push((ALBEDO_BINDING, t.view));
    }
    // Uploaded only where the shaders sample it: a height map that only
    // feeds a derived normal map stays on the CPU.
    if pm.height_sampled && host_height.is_none() {
        let start = Instant::now();
        let (fmt, bytes) = height_texels(h_ref);
        let image = up.texture(
            &format!("{}-height", pm.name),
            fmt,
            h_ref.width(),
            h_ref.height(),
            &bytes,
            up.hardware(),
        )?;
        up.cost(format!("upload height map {}", pm.name), start);
        shared.push((HEIGHT_BINDING, Arc::new(image)));
    }
    if pm.albedo_map
        && host_albedo.is_none()
        && let Some(img) = crate::scene::maps::material_albedo(scene, &pm.name, m).map_err(input)?
    {
        let start = Instant::now();
        up.cost(format!("albedo map {}", pm.name), start);
        let image = up.texture(
            &format!("{}-albedo", pm.name),
            Format::Rgba32Float,
            img.width(),
            img.height(),
            &linear_albedo(&img),
            up.hardware(),
        )?;
        shared.push((ALBEDO_BINDING, Arc::new(image)));
    }
    let mut first: Vec<Option<BuiltMap>> = vec![None; pm.derived.len()];
    let mut out = Vec::new();
    for jacobian in pm.instances() {
        let input = BuildInput {
            scene,
            material: &pm.name,
            desc: m,
            height: h_ref,
            jacobian,
            cache_root,
        };
        let mut textures = shared.clone();
        let mut slots: Vec<(usize, [u32; 4])> = Vec::new();
        for (d, done) in pm.derived.iter().zip(first.iter_mut()) {
            let built = derived::build(d, &input, done.as_ref(), up)?;
            textures.extend(built.textures.iter().cloned());
            slots.extend(built.uniforms.iter().copied());
            done.get_or_insert(built);
        }
        let has_albedo = textures
            .iter()
            .map(|(b, _)| b)
            .chain(host_views.iter().map(|(b, _)| b))
            .any(|b| *b == ALBEDO_BINDING);
        let bytes = material_block(pm, m, height_map.as_ref(), has_albedo, &slots)?;
        let ubo = up.buffer(
            &format!("{}-material", pm.name),
            UploadKind::Uniform,
            &bytes,
            BufferUsage::UNIFORM,
        )?;
        let mut writes = vec![DescriptorWrite::Uniform(0, &ubo)];
        // lavapipe crashes binding a set with unwritten image descriptors:
        // the 1x1 dummy fills every slot this material does not use (no
        // shader reads a slot its technique does not declare).
        for b in pipelines::material_texture_bindings() {
            if let Some((_, view)) = host_views.iter().find(|(slot, _)| *slot == b) {
                writes.push(DescriptorWrite::SampledView(b, *view, sampler));
                continue;
            }
            let image = textures
                .iter()
                .find(|(slot, _)| *slot == b)
                .map_or(dummy, |(_, i)| i.as_ref());
            writes.push(DescriptorWrite::Sampled(b, image, sampler));
        }
        let set = pool.allocate_for_graphics(layout, 1, &writes)?;
        out.push(InstanceGpu {
            _ubo: ubo,
            _textures: textures.into_iter().map(|(_, i)| i).collect(),
            set,
        });
    }
    Ok((out, slope))
}

fn address_id(a: AddressMode) -> i32 {
    a.shader_id()
}

/// The material block (glsl/common/bindings.glsl): BRDF, relief, maps,
/// tunables, then the derived maps' slots.
fn material_block(
    pm: &PlannedMaterial,
    m: &MaterialDesc,
    height: Option<&HeightMap>,
    has_albedo_map: bool,
    derived_slots: &[(usize, [u32; 4])],
) -> Result<Vec<u8>, RenderError> {
    let albedo = DVec3::from(m.albedo.map(lighting::decode_srgb));
    let brdf = lighting::Material::new(albedo, m.specular, m.shininess, m.ambient)
        .map_err(|e| input(format!("materials.{}: {e}", pm.name)))?;
    let t = pm.tunables.technique();
    let mut slots = [[0u32; 4]; 12];
    let b = brdf.std140_bytes();
    for (k, chunk) in b.chunks(16).enumerate() {
        slots[k] = std::array::from_fn(|c| {
            u32::from_le_bytes(chunk[4 * c..4 * c + 4].try_into().unwrap())
        });
    }
    let shell = if t.rides_shell {
        m.height_scale * (1.0 - m.z0)
    } else {
        0.0
    };
    slots[2] = [m.height_scale, m.z0, m.normal_strength, shell].map(|v| (v as f32).to_bits());
    let (hw, hh) = height.map_or((1, 1), |h| (h.width() as i32, h.height() as i32));
    slots[3] = [address_id(m.address), has_albedo_map as i32, hw, hh].map(|v| v as u32);
    let tunables = pm.tunables.uniforms();
    for (k, chunk) in tunables.chunks(4).enumerate() {
        slots[5 + k] = std::array::from_fn(|c| chunk[c].to_bits());
    }
    for (slot, value) in derived_slots {
        slots[*slot] = *value;
    }
    Ok(slots
        .iter()
        .flat_map(|s| s.iter().flat_map(|v| v.to_le_bytes()))
        .collect())
}

fn vertex_bytes(v: &Vertex) -> Vec<u8> {
    let mut out = Vec::with_capacity(Vertex::STRIDE as usize);
    let floats = v
        .position
        .iter()
        .chain(&v.normal)
        .chain(&v.pu)
        .chain(&v.pv)
        .chain(std::iter::once(&v.w))
        .chain(&v.uv)
        .chain(&v.shape);
    for f in floats {
        out.extend_from_slice(&f.to_le_bytes());
    }
    out
}

/// A mesh's vertex and index bytes.
fn mesh_bytes(mesh: &Mesh) -> (Vec<u8>, Vec<u8>) {
    (
        mesh.vertices.iter().flat_map(vertex_bytes).collect(),
        mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect(),
    )
}

/// One object's mesh and walls, and its blocks per frame slot and draw mode.
#[allow(clippy::too_many_arguments)]
fn prepare_object(
    view: &FrameView,
    plan: &Plan,
    (o, m): (&ObjectDesc, &MaterialDesc),
    (po, host): (&PlannedObject, Option<&HostMesh>),
    index: usize,
    slope: [f64; 2],
    up: &mut Uploader,
    (pool, layout): (&DescriptorPool, &GraphicsPipeline),
) -> Result<(ObjectGpu, Vec<Vec<BlockGpu>>), RenderError> {
    let name = &po.name;
    let md = &o.surface;
    let (mesh, index_count) = match host {
        Some(h) => (host_object_mesh(name, md, h, up)?, h.index_count),
        None => own_mesh(po, md, up)?,
    };
    let s = o.transform.scale.unwrap_or(1.0);
    let cull = if po.tessellated {
        let chord = plan
            .chord_errors
            .iter()
            .find(|(n, _, _)| n == name)
            .map_or(0.0, |(_, max, _)| *max);
        let pad = tess::cull_pad(chord, m, md.bounding_radius() * s);
        [pad as f32, slope[0] as f32, slope[1] as f32]
    } else {
        [0.0; 3]
    };
    let mut slots = Vec::new();
    for slot in 0..plan.frames_in_flight {
        let mut blocks = Vec::new();
        for mode in &po.draws {
            let item = plan::object_block_item(name, *mode, slot);
            let bytes = object_block(view, (o, None), index as i32, cull, *mode);
            let ubo = up.buffer(&item, UploadKind::Uniform, &bytes, BufferUsage::UNIFORM)?;
            let set =
                pool.allocate_for_graphics(layout, 2, &[DescriptorWrite::Uniform(0, &ubo)])?;
            blocks.push(BlockGpu { ubo, set });
        }
        slots.push(blocks);
    }
    let mut walls = None;
    if po.walls {
        let lo = -m.height_scale * m.z0 / s;
        let hi = m.height_scale * (1.0 - m.z0) / s;
        if let Some(w) = Mesh::slab_walls(md, lo, hi) {
            let (vb, ib) = mesh_bytes(&w);
            up.report.record_upload(
                format!("{name}-walls"),
                UploadKind::Buffer,
                (vb.len() + ib.len()) as u64,
            );
            let wv = Buffer::with_data(
                up.ctx,
                &vb,
                BufferUsage::VERTEX,
                &format!("{name}-walls-vertices"),
            )?;
            let wi = Buffer::with_data(
                up.ctx,
                &ib,
                BufferUsage::INDEX,
                &format!("{name}-walls-indices"),
            )?;
            walls = Some((wv, wi, w.indices.len() as u32));
        }
    }
    let object = ObjectGpu {
        mesh,
        index_count,
        cull,
        walls,
    };
    Ok((object, slots))
}

/// An object's mesh built and uploaded (the plan's density, patch grid or
/// adaptive cells), and its index count.
fn own_mesh(
    po: &PlannedObject,
    md: &crate::scene::surface::BaseSurface,
    up: &mut Uploader,
) -> Result<(MeshGpu, u32), RenderError> {
    let name = &po.name;
    let [nu, nv] = po.density;
    let start = Instant::now();
    let mesh_error = |e| input(format!("{name}: {e}"));
    let mesh = match (&po.cell_levels, &po.quad_grid) {
        (Some(c), _) => Mesh::adaptive(md, c.grid[0], c.grid[1], &c.levels),
        (None, Some(g)) => Mesh::quad_patches(md, g),
        (None, None) => Mesh::tessellate(md, nu, nv),
    }
    .map_err(mesh_error)?;
    up.cost(format!("mesh {name}"), start);
    let (vb, ib) = mesh_bytes(&mesh);
    let vertices = up.buffer(
        &format!("{name}-vertices"),
        UploadKind::Buffer,
        &vb,
        BufferUsage::VERTEX,
    )?;
    let indices = up.buffer(
        &format!("{name}-indices"),
        UploadKind::Buffer,
        &ib,
        BufferUsage::INDEX,
    )?;
    Ok((
        MeshGpu::Own { vertices, indices },
        mesh.indices.len() as u32,
    ))
}

/// A host mesh's frame, from the scene object's CPU copy, uploaded once.
fn host_object_mesh(
    name: &str,
    md: &crate::scene::surface::BaseSurface,
    mesh: &HostMesh,
    up: &mut Uploader,
) -> Result<MeshGpu, RenderError> {
    let crate::scene::surface::BaseSurface::Gltf(g) = md else {
        return Err(RenderError::Internal(format!(
            "host mesh '{name}' passed the plan on a base that is not a mesh"
        )));
    };
    let base = g
        .base
        .as_ref()
        .ok_or_else(|| RenderError::Internal(format!("host mesh '{name}' has no CPU copy")))?;
    let start = Instant::now();
    let bytes = host_mesh::frame_bytes(base);
    up.cost(format!("host mesh frame {name}"), start);
    let frame = up.buffer(
        &format!("{name}-frame"),
        UploadKind::Buffer,
        &bytes,
        BufferUsage::VERTEX,
    )?;
    Ok(MeshGpu::Host(HostDraw::new(mesh, frame)))
}

/// A plane whose relief is a closed block (`relief_sides = "walls"`).
fn closed_block(o: &ObjectDesc) -> bool {
    matches!(o.surface, crate::scene::surface::BaseSurface::Plane { .. })
        && o.relief_sides == crate::scene::desc::ReliefSides::Walls
}

/// The object block (glsl/common/bindings.glsl) for draw mode `mode`,
/// with the object where `model` puts it (else where the scene does).
fn object_block(
    view: &FrameView,
    (o, model): (&ObjectDesc, Option<DMat4>),
    id: i32,
    cull: [f32; 3],
    mode: DrawMode,
) -> Vec<u8> {
    let scale = o.transform.scale.unwrap_or(1.0);
    let (model_view, normal_view) = view.object(o, model);
    let (kind, params) = o.surface.gpu_params();
    let (lo, hi) = o.surface.uv_bounds();
    let mut w = Std140::default();
    w.dmat4(model_view)
        .dmat4(normal_view)
        .ivec4([kind, id, o.surface.handedness() as i32, mode.shader_id()])
        .vec4(params)
        .vec4([lo[0] as f32, lo[1] as f32, hi[0] as f32, hi[1] as f32])
        .vec4([scale as f32, cull[0], cull[1], cull[2]])
        .vec4([f32::from(u8::from(closed_block(o))), 0.0, 0.0, 0.0]);
    w.bytes().to_vec()
}

/// The frame block: projection, background, sampling, viewport, lights.
fn frame_bytes(
    lights: &[LightDesc],
    view: &FrameView,
    plan: &Plan,
) -> Result<Vec<u8>, RenderError> {
    let lights = view_lights_with(lights, |p| view.point(p), |d| view.direction(d));
    let set = LightSet::new(&lights).map_err(input)?;
    let bg = plan.background;
    let [w, h] = view.viewport();
    let mut b = Std140::default();
    b.dmat4(view.projection())
        .vec4([bg[0] as f32, bg[1] as f32, bg[2] as f32, 1.0])
        .ivec4([
            0,
            0,
            plan.device.max_tessellation_level as i32,
            plan.device
                .quad_diagonal
                .map_or(-1, QuadDiagonal::shader_value),
        ])
        .vec4([w, h, 1.0 / w, 1.0 / h]);
    let mut bytes = b.bytes().to_vec();
    bytes.extend_from_slice(&set.std140_bytes());
    if plan.target.hook.is_some() {
        // A host shading hook's view_to_world (glsl/common/bindings.glsl).
        let mut w = Std140::default();
        w.dmat4(view.view_to_world());
        bytes.extend_from_slice(w.bytes());
    }
    Ok(bytes)
}
