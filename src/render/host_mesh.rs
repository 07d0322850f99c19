//! A host engine's own meshes and textures, drawn and sampled where they
//! are: the host's vertex and index buffers with a described layout
//! ([`HostMesh`]), and its image views for a material's height and albedo
//! maps ([`HostMaps`]), handed to
//! [`crate::render::renderer::Renderer::prepare_for_host_resources`] in a
//! [`HostResources`].
//!
//! What asperity reads from where:
//! - The GPU fetches position, normal and uv from the host's buffers
//!   (bindings `0..`, the host's strides and offsets) and the index buffer
//!   as it is (`u16` or `u32`): nothing is copied per frame.
//! - The tangent frame the techniques need beyond that (`P_u`, `P_v` in
//!   world units per uv: the uv Jacobian the relief family scales its rays
//!   by; the handedness; the fitted curvature VDM reads) is a small per-mesh
//!   precompute at prepare on the CPU copy the scene's object holds
//!   ([`crate::scene::gltf::MeshBase::from_arrays`], positions, normals,
//!   uvs, optional tangents, indices: the same derivation as an imported
//!   glTF), uploaded once into asperity's own per-vertex buffer (40 bytes a
//!   vertex, the binding after the host's).
//! - A host height map is sampled from the host's view; the derived maps
//!   (max-mip pyramid, cone map, normal from height, VDM table) and every
//!   decision of the plan (sizes, the power-of-two addressing) come from
//!   the CPU copy the scene's material holds
//!   ([`crate::scene::build::Material::height_pixels`]), which must have
//!   the view's size. The same goes for an albedo map
//!   ([`crate::scene::build::Material::albedo_pixels`]).
//!
//! The host's side of the contract: the buffers were created with
//! `VERTEX_BUFFER` (and `INDEX_BUFFER`) usage, the images with `SAMPLED`,
//! each view is a 2D view of mip 0 onwards in `SHADER_READ_ONLY_OPTIMAL`
//! layout whenever a frame that records the scene runs, and all of them
//! outlive the [`crate::render::host::HostScene`]. asperity never destroys
//! them.

use ash::vk;

use crate::gpu::{Buffer, Commands, VertexAttribute, VertexLayout};
use crate::render::error::RenderError;
use crate::render::options::{HostVertexInput, VertexInput};
use crate::render::plan::{PipelineSet, Plan, PlannedMaterial};
use crate::render::report::{Upload, UploadKind};
use crate::scene::desc::LoadedScene;
use crate::scene::gltf::{MeshBase, TangentSource};
use crate::scene::surface::BaseSurface;

/// The most vertex buffers one host mesh may read from.
pub const MAX_HOST_VERTEX_BUFFERS: usize = 4;

/// The largest stride accepted (Vulkan's guaranteed
/// `maxVertexInputBindingStride`).
pub const MAX_HOST_STRIDE: u32 = 2048;

/// Bytes a vertex of asperity's frame buffer: `P_u` (3 x f32), `P_v` (3),
/// the handedness (1), the shape (3).
pub const FRAME_VERTEX_BYTES: u32 = 40;

/// One of the host's vertex buffers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HostVertexBuffer {
    /// The buffer (`VERTEX_BUFFER` usage).
    pub buffer: vk::Buffer,
    /// The byte offset it is bound at (`vkCmdBindVertexBuffers`).
    pub offset: u64,
    /// Bytes from one vertex to the next.
    pub stride: u32,
}

/// Where one attribute lies in the host's vertex buffers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HostAttribute {
    /// Index into [`HostMesh::vertex_buffers`].
    pub buffer: u32,
    /// Byte offset within a vertex (a multiple of 4).
    pub offset: u32,
    /// `R32G32B32_SFLOAT` for position and normal, `R32G32_SFLOAT` for uv,
    /// `R32G32B32A32_SFLOAT` for the tangent (xyz, handedness w).
    pub format: vk::Format,
}

impl HostAttribute {
    /// `format` at `offset` in vertex buffer `buffer`.
    pub fn new(buffer: u32, offset: u32, format: vk::Format) -> HostAttribute {
        HostAttribute {
            buffer,
            offset,
            format,
        }
    }
}

/// The host's vertex layout: which attributes it has and where.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HostVertexLayout {
    /// Object-space position.
    pub position: HostAttribute,
    /// Unit normal: every technique's vertex stage reads it.
    pub normal: Option<HostAttribute>,
    /// Texture coordinates: every technique reads them (its maps and the
    /// tangent frame).
    pub uv: Option<HostAttribute>,
    /// Tangent with handedness in w. Not fetched by the GPU: the frame is
    /// the CPU copy's, built from the tangents the copy holds (so a layout
    /// with a tangent needs a copy with tangents, and one without needs a
    /// copy without: MikkTSpace then builds them).
    pub tangent: Option<HostAttribute>,
}

/// The host's index type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HostIndexType {
    /// `VK_INDEX_TYPE_UINT16`.
    U16,
    /// `VK_INDEX_TYPE_UINT32`.
    U32,
}

/// A mesh in the host's own buffers, drawn as an indexed triangle list.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostMesh {
    /// 1 to [`MAX_HOST_VERTEX_BUFFERS`] vertex buffers, bound in this order.
    pub vertex_buffers: Vec<HostVertexBuffer>,
    /// Where each attribute lies.
    pub layout: HostVertexLayout,
    /// The index buffer (`INDEX_BUFFER` usage).
    pub index_buffer: vk::Buffer,
    /// The byte offset it is bound at.
    pub index_offset: u64,
    /// `u16` or `u32` indices.
    pub index_type: HostIndexType,
    /// Indices drawn (three a triangle, counter-clockwise seen from outside).
    pub index_count: u32,
    /// Vertices the indices address.
    pub vertex_count: u32,
}

/// One of the host's textures: an image view, its format and size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HostTexture {
    /// A 2D view (`SAMPLED` usage, `SHADER_READ_ONLY_OPTIMAL` while drawn).
    pub view: vk::ImageView,
    /// The view's format.
    pub format: vk::Format,
    /// Width of mip 0, texels.
    pub width: u32,
    /// Height of mip 0, texels.
    pub height: u32,
}

/// A material's maps in the host's images.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HostMaps {
    /// The height map: `R8_UNORM`, `R16_UNORM`, `R16_SFLOAT` or
    /// `R32_SFLOAT`, heights in 0..1, texel row `j` at `v = (j + 0.5) /
    /// height` (asperity's map orientation).
    pub height: Option<HostTexture>,
    /// The albedo map: `R8G8B8A8_SRGB`, `B8G8R8A8_SRGB` (decoded by the
    /// sampler), `R16G16B16A16_SFLOAT` or `R32G32B32A32_SFLOAT` (linear).
    pub albedo: Option<HostTexture>,
}

/// The host's resources a scene draws with: meshes by object name, maps by
/// material name.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct HostResources {
    /// `(object name, its mesh in the host's buffers)`.
    pub meshes: Vec<(String, HostMesh)>,
    /// `(material name, its maps in the host's images)`.
    pub maps: Vec<(String, HostMaps)>,
}

impl HostResources {
    /// None yet.
    pub fn new() -> HostResources {
        HostResources::default()
    }

    /// Object `object` is drawn from `mesh`.
    pub fn mesh(mut self, object: impl Into<String>, mesh: HostMesh) -> HostResources {
        self.meshes.push((object.into(), mesh));
        self
    }

    /// Material `material` samples `maps`.
    pub fn maps(mut self, material: impl Into<String>, maps: HostMaps) -> HostResources {
        self.maps.push((material.into(), maps));
        self
    }

    /// The mesh of object `name`, if the host gave one.
    pub(crate) fn mesh_of(&self, name: &str) -> Option<&HostMesh> {
        self.meshes.iter().find(|(n, _)| n == name).map(|(_, m)| m)
    }

    /// The maps of material `name`, if the host gave any.
    pub(crate) fn maps_of(&self, name: &str) -> Option<&HostMaps> {
        self.maps.iter().find(|(n, _)| n == name).map(|(_, m)| m)
    }
}

fn refuse(message: String) -> RenderError {
    RenderError::Input(message)
}

/// The attribute a `HostVertexLayout::field` path names: `field`.
fn attribute_word(field: &str) -> &str {
    field.rsplit("::").next().unwrap_or(field)
}

/// Bytes of one f32 attribute of `format`, if it is one asperity reads.
fn format_bytes(format: vk::Format) -> Option<u32> {
    match format {
        vk::Format::R32G32_SFLOAT => Some(8),
        vk::Format::R32G32B32_SFLOAT => Some(12),
        vk::Format::R32G32B32A32_SFLOAT => Some(16),
        _ => None,
    }
}

impl HostMesh {
    /// The layout checked against itself and against what every technique
    /// reads, refused in one line naming the mesh and the attribute: a
    /// missing normal or uv, a format other than the attribute's, an
    /// attribute past its buffer's stride, a bad buffer index, offset or
    /// count. Returns the pipeline's view of it.
    pub fn check(&self, name: &str) -> Result<HostVertexInput, RenderError> {
        let n = self.vertex_buffers.len();
        if n == 0 || n > MAX_HOST_VERTEX_BUFFERS {
            return Err(refuse(format!(
                "host mesh '{name}': {n} vertex buffers; expected 1..={MAX_HOST_VERTEX_BUFFERS}"
            )));
        }
        for (k, b) in self.vertex_buffers.iter().enumerate() {
            if b.buffer == vk::Buffer::null() || b.stride == 0 || b.stride > MAX_HOST_STRIDE {
                return Err(refuse(format!(
                    "host mesh '{name}': vertex buffer {k} is null or has stride {} (expected a buffer and a stride 1..={MAX_HOST_STRIDE})",
                    b.stride
                )));
            }
        }
        let index_bytes = match self.index_type {
            HostIndexType::U16 => 2,
            HostIndexType::U32 => 4,
        };
        if self.index_buffer == vk::Buffer::null() || self.index_offset % index_bytes != 0 {
            return Err(refuse(format!(
                "host mesh '{name}': the index buffer is null or its offset {} is not a multiple of {index_bytes} (the index size)",
                self.index_offset
            )));
        }
        if self.index_count == 0 || self.index_count % 3 != 0 || self.vertex_count == 0 {
            return Err(refuse(format!(
                "host mesh '{name}': {} indices over {} vertices; expected whole triangles (a positive multiple of 3) over at least one vertex",
                self.index_count, self.vertex_count
            )));
        }
        if self.index_type == HostIndexType::U16 && self.vertex_count > 1 << 16 {
            return Err(refuse(format!(
                "host mesh '{name}': {} vertices cannot all be addressed by u16 indices",
                self.vertex_count
            )));
        }
        let l = &self.layout;
        // Each attribute by its field (its word in messages is the field's
        // name: "HostVertexLayout::uv" says "uv").
        let needed = |a: Option<HostAttribute>, field: &str| {
            a.ok_or_else(|| {
                refuse(format!(
                    "host mesh '{name}': no {} in its vertex layout ({field}); every technique reads it (the shared vertex stage: the frame and the maps' coordinates)",
                    attribute_word(field)
                ))
            })
        };
        let normal = needed(l.normal, "HostVertexLayout::normal")?;
        let uv = needed(l.uv, "HostVertexLayout::uv")?;
        let f3 = vk::Format::R32G32B32_SFLOAT;
        let attributes = [
            ("HostVertexLayout::position", Some(l.position), f3),
            ("HostVertexLayout::normal", Some(normal), f3),
            ("HostVertexLayout::uv", Some(uv), vk::Format::R32G32_SFLOAT),
            (
                "HostVertexLayout::tangent",
                l.tangent,
                vk::Format::R32G32B32A32_SFLOAT,
            ),
        ];
        for (field, a, format) in attributes {
            let Some(a) = a else { continue };
            self.check_attribute(name, attribute_word(field), a, format)?;
        }
        let strides = self.vertex_buffers.iter().map(|b| b.stride).collect();
        let at = |a: HostAttribute| [a.buffer, a.offset];
        Ok(HostVertexInput {
            strides,
            position: at(l.position),
            normal: at(normal),
            uv: at(uv),
        })
    }

    fn check_attribute(
        &self,
        name: &str,
        what: &str,
        a: HostAttribute,
        expected: vk::Format,
    ) -> Result<(), RenderError> {
        if a.format != expected {
            return Err(refuse(format!(
                "host mesh '{name}': vertex attribute {what} has format {:?}; expected {expected:?}",
                a.format
            )));
        }
        let Some(b) = self.vertex_buffers.get(a.buffer as usize) else {
            return Err(refuse(format!(
                "host mesh '{name}': vertex attribute {what} reads vertex buffer {}, but the mesh has {}",
                a.buffer,
                self.vertex_buffers.len()
            )));
        };
        let size = format_bytes(a.format).unwrap_or(16);
        if a.offset % 4 != 0 {
            return Err(refuse(format!(
                "host mesh '{name}': vertex attribute {what} at offset {}: expected a multiple of 4",
                a.offset
            )));
        }
        let end = u64::from(a.offset) + u64::from(size);
        if end > u64::from(b.stride) {
            return Err(refuse(format!(
                "host mesh '{name}': vertex attribute {what} ({:?}, {size} bytes at offset {}) ends at byte {end}, past the stride {} of vertex buffer {}",
                a.format, a.offset, b.stride, a.buffer
            )));
        }
        Ok(())
    }

    /// The counts and the tangents checked against the scene object's CPU
    /// copy `base`.
    fn check_copy(&self, name: &str, base: &MeshBase) -> Result<(), RenderError> {
        let (nv, ni) = (base.positions.len(), 3 * base.triangles.len());
        if self.vertex_count as usize != nv || self.index_count as usize != ni {
            return Err(refuse(format!(
                "host mesh '{name}': {} vertices and {} indices, but the scene's CPU copy of it has {nv} and {ni}",
                self.vertex_count, self.index_count
            )));
        }
        let copy_tangents = base.tangents == TangentSource::File;
        if self.layout.tangent.is_some() != copy_tangents {
            return Err(refuse(format!(
                "host mesh '{name}': the vertex layout {} a tangent but the scene's CPU copy was given {} (MeshBase::from_arrays's tangents): the frame is built from the copy",
                if copy_tangents { "has no" } else { "has" },
                if copy_tangents { "tangents" } else { "none" }
            )));
        }
        Ok(())
    }
}

/// The pipeline's vertex input of a host mesh: its attributes at their
/// bindings and offsets, the frame from asperity's buffer after them.
pub(crate) fn vertex_layout(h: &HostVertexInput) -> VertexLayout {
    let host = |location, [binding, offset]: [u32; 2], components| VertexAttribute {
        location,
        binding,
        offset,
        components,
    };
    let frame = h.strides.len() as u32;
    let own = |location, offset, components| VertexAttribute {
        location,
        binding: frame,
        offset,
        components,
    };
    let mut more: Vec<u32> = h.strides[1..].to_vec();
    more.push(FRAME_VERTEX_BYTES);
    VertexLayout {
        stride: h.strides[0],
        attributes: vec![
            host(0, h.position, 3),
            host(1, h.normal, 3),
            own(2, 0, 3),
            own(3, 12, 3),
            own(4, 24, 1),
            host(5, h.uv, 2),
            own(6, 28, 3),
        ],
        more_bindings: more,
    }
}

/// asperity's per-vertex frame of `base` (`P_u`, `P_v`, handedness, shape
/// as f32, [`FRAME_VERTEX_BYTES`] a vertex): what the shaders read beside
/// the host's attributes, the same values an asperity-built mesh of `base`
/// carries.
pub(crate) fn frame_bytes(base: &MeshBase) -> Vec<u8> {
    let mut out = Vec::with_capacity(base.positions.len() * FRAME_VERTEX_BYTES as usize);
    for i in 0..base.positions.len() {
        let v = base.vertex(i);
        let floats =
            v.pu.iter()
                .chain(&v.pv)
                .chain(std::iter::once(&v.w))
                .chain(&v.shape);
        for f in floats {
            out.extend_from_slice(&f.to_le_bytes());
        }
    }
    out
}

/// A host mesh as recorded: the host's buffers and asperity's frame
/// buffer, bound in one call each.
pub(crate) struct HostDraw {
    buffers: Vec<vk::Buffer>,
    offsets: Vec<u64>,
    index: (vk::Buffer, u64, bool),
    _frame: Buffer,
}

impl HostDraw {
    /// `mesh`'s buffers (checked) with `frame`, asperity's buffer of
    /// [`frame_bytes`].
    pub(crate) fn new(mesh: &HostMesh, frame: Buffer) -> HostDraw {
        let mut buffers: Vec<vk::Buffer> = mesh.vertex_buffers.iter().map(|b| b.buffer).collect();
        let mut offsets: Vec<u64> = mesh.vertex_buffers.iter().map(|b| b.offset).collect();
        buffers.push(frame.raw);
        offsets.push(0);
        HostDraw {
            buffers,
            offsets,
            index: (
                mesh.index_buffer,
                mesh.index_offset,
                mesh.index_type == HostIndexType::U16,
            ),
            _frame: frame,
        }
    }

    /// Binds the vertex and index buffers (no allocation).
    pub(crate) fn bind(&self, cmds: &mut Commands) {
        cmds.bind_vertex_buffers_at(&self.buffers, &self.offsets);
        let (buffer, offset, u16_indices) = self.index;
        cmds.bind_index_buffer_at(buffer, offset, u16_indices);
    }
}

/// Every variant index `pm` draws with.
fn variant_refs(pm: &mut PlannedMaterial) -> Vec<&mut usize> {
    let mut refs: Vec<&mut usize> = match &mut pm.pipelines {
        PipelineSet::Single(i) => vec![i],
        PipelineSet::Passes(v) => v.iter_mut().map(|(_, i)| i).collect(),
    };
    refs.extend(
        [&mut pm.inside, &mut pm.walls, &mut pm.overlay]
            .into_iter()
            .flatten(),
    );
    refs
}

/// The plan with the host's resources in it: each host mesh object's
/// pipelines read the host's layout, its vertex and index uploads become
/// the frame buffer's, and each host map's upload goes; refused in one
/// line where a technique, a layout, a CPU copy or a format does not fit.
/// Variants no material draws with any more are dropped (nothing unused
/// is built).
pub(crate) fn apply(
    plan: &mut Plan,
    scene: &LoadedScene,
    host: &HostResources,
) -> Result<(), RenderError> {
    // The scene as drawn: auto's choices applied.
    let resolved = plan.resolved.clone();
    let scene = resolved.as_deref().unwrap_or(scene);
    for (name, mesh) in &host.meshes {
        apply_mesh(plan, scene, host, (name, mesh))?;
    }
    for (material, maps) in &host.maps {
        apply_maps(plan, material, maps)?;
    }
    compact_variants(plan);
    Ok(())
}

fn apply_mesh(
    plan: &mut Plan,
    scene: &LoadedScene,
    host: &HostResources,
    (name, mesh): (&str, &HostMesh),
) -> Result<(), RenderError> {
    let input = mesh.check(name)?;
    let Some(i) = plan.objects.iter().position(|o| o.name == name) else {
        return Err(refuse(format!(
            "host mesh '{name}': the scene has no object '{name}'"
        )));
    };
    let base = match &scene.desc.objects[i].surface {
        BaseSurface::Gltf(g) => g.base.clone(),
        _ => None,
    };
    let Some(base) = base else {
        return Err(refuse(format!(
            "host mesh '{name}': object '{name}' is not on a mesh given in code (Object::mesh with MeshBase::from_arrays, the host's CPU copy of the mesh)"
        )));
    };
    mesh.check_copy(name, &base)?;
    let po = &plan.objects[i];
    let mi = po.material_index;
    let pm = &plan.materials[mi];
    let t = pm.tunables.technique();
    if po.tessellated || po.triangles != base.triangles.len() as u64 {
        return Err(refuse(format!(
            "host mesh '{name}': technique '{}' draws asperity's own {} ({} triangles); a host mesh is drawn as the host's {} triangles: pick a per-pixel technique (pom, relief, cone-step, ...)",
            t.name,
            if po.tessellated {
                "tessellated patches"
            } else {
                "subdivided mesh"
            },
            po.triangles,
            base.triangles.len()
        )));
    }
    if let Some(other) = plan.objects.iter().find(|o| {
        o.material_index == mi
            && o.name != name
            && host.mesh_of(&o.name).and_then(|m| m.check(&o.name).ok()) != Some(input.clone())
    }) {
        return Err(refuse(format!(
            "host mesh '{name}': material '{}' also draws object '{}' from other vertex buffers (asperity's, or another layout); a material's pipelines read one layout: give the host mesh a material of its own",
            pm.name, other.name
        )));
    }
    let frame = Upload {
        item: format!("{name}-frame"),
        kind: UploadKind::Buffer,
        bytes: u64::from(mesh.vertex_count) * u64::from(FRAME_VERTEX_BYTES),
    };
    let (vertices, indices) = (format!("{name}-vertices"), format!("{name}-indices"));
    plan.uploads.retain(|u| u.item != indices);
    for u in plan.uploads.iter_mut().filter(|u| u.item == vertices) {
        *u = frame.clone();
    }
    let Plan {
        materials,
        variants,
        ..
    } = plan;
    for r in variant_refs(&mut materials[mi]) {
        let mut v = variants[*r].clone();
        v.vertex = VertexInput::Host(input.clone());
        *r = match variants.iter().position(|x| *x == v) {
            Some(k) => k,
            None => {
                variants.push(v);
                variants.len() - 1
            }
        };
    }
    Ok(())
}

/// The host height map's formats.
const HEIGHT_FORMATS: [vk::Format; 4] = [
    vk::Format::R8_UNORM,
    vk::Format::R16_UNORM,
    vk::Format::R16_SFLOAT,
    vk::Format::R32_SFLOAT,
];

/// The host albedo map's formats.
const ALBEDO_FORMATS: [vk::Format; 4] = [
    vk::Format::R8G8B8A8_SRGB,
    vk::Format::B8G8R8A8_SRGB,
    vk::Format::R16G16B16A16_SFLOAT,
    vk::Format::R32G32B32A32_SFLOAT,
];

/// `texture` checked: a view, one of `formats`, the CPU copy's `size`.
fn check_texture(
    what: &str,
    material: &str,
    texture: &HostTexture,
    formats: &[vk::Format],
    size: Option<[u32; 2]>,
    copy: &str,
) -> Result<(), RenderError> {
    let head = format!("materials.{material}: the host's {what} map");
    if texture.view == vk::ImageView::null() {
        return Err(refuse(format!("{head} has a null image view")));
    }
    if !formats.contains(&texture.format) {
        let names: Vec<String> = formats.iter().map(|f| format!("{f:?}")).collect();
        return Err(refuse(format!(
            "{head} has format {:?}; expected one of {}",
            texture.format,
            names.join(", ")
        )));
    }
    let Some([w, h]) = size else {
        return Err(refuse(format!(
            "{head} needs the material's CPU copy of it ({copy}): the plan, the derived maps and the ground truth read that"
        )));
    };
    if [texture.width, texture.height] != [w, h] {
        return Err(refuse(format!(
            "{head} is {}x{}, but the material's CPU copy ({copy}) is {w}x{h}",
            texture.width, texture.height
        )));
    }
    Ok(())
}

fn apply_maps(plan: &mut Plan, material: &str, maps: &HostMaps) -> Result<(), RenderError> {
    let Some(pm) = plan.materials.iter().find(|m| m.name == material) else {
        return Err(refuse(format!(
            "host maps of material '{material}': no object of the scene draws with it"
        )));
    };
    let mut dropped = Vec::new();
    if let Some(t) = &maps.height {
        let size = pm.height_map.map(|s| [s.width, s.height]);
        check_texture(
            "height",
            material,
            t,
            &HEIGHT_FORMATS,
            size,
            "Material::height_pixels",
        )?;
        if let Some(rule) = pm.height_rule
            && (rule.lo != 0 || u32::from(rule.hi) != (1u32 << rule.bits) - 1)
        {
            return Err(refuse(format!(
                "materials.{material}.height_range: maps stored {}..{} to heights 0..1, but the host's height map is sampled as it is stored: bake the range into the host's texture and its CPU copy",
                rule.lo, rule.hi
            )));
        }
        if pm.height_sampled {
            dropped.push(format!("{material}-height"));
        }
    }
    if let Some(t) = &maps.albedo {
        let size = pm.albedo_size;
        check_texture(
            "albedo",
            material,
            t,
            &ALBEDO_FORMATS,
            size,
            "Material::albedo_pixels",
        )?;
        dropped.push(format!("{material}-albedo"));
    }
    plan.uploads.retain(|u| !dropped.contains(&u.item));
    Ok(())
}

/// Drops the variants no material draws with and renumbers the rest.
fn compact_variants(plan: &mut Plan) {
    let mut used = vec![false; plan.variants.len()];
    for pm in &mut plan.materials {
        for r in variant_refs(pm) {
            used[*r] = true;
        }
    }
    let mut index = vec![0; used.len()];
    let mut kept = Vec::new();
    for (k, v) in std::mem::take(&mut plan.variants).into_iter().enumerate() {
        if used[k] {
            index[k] = kept.len();
            kept.push(v);
        }
    }
    plan.variants = kept;
    for pm in &mut plan.materials {
        for r in variant_refs(pm) {
            *r = index[*r];
        }
    }
}
