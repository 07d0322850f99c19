//! glTF 2.0 import: one named mesh of a `.gltf` (with its `.bin` files) or
//! `.glb` becomes a [`MeshBase`], the base surface of an imported object.
//!
//! # What is read
//! Every triangle-list primitive of the mesh (another primitive mode is
//! refused, and so is a primitive without uvs), placed by the world
//! transform of the node that instances it (see [placement](#placement)).
//! Per vertex: `POSITION`, `NORMAL`,
//! `TEXCOORD_0` (required: without uvs there is no relief), `TANGENT`
//! where the file has it, else MikkTSpace tangents (the
//! `bevy_mikktspace` crate) from the positions, normals and uvs; where
//! MikkTSpace's quadratic work would be past its bound (a fan of 32768
//! triangles on one apex, hundreds of primitives reusing one accessor:
//! [`MIKKTSPACE_PAIRS_PER_CORNER`]), the direction of each vertex's uv
//! Jacobian `P_u`, with a warning. A primitive without
//! `NORMAL` gets area-weighted face normals. The first primitive's material
//! names the textures: base colour, normal, and a height map named by the
//! material's `extras` (`{"asperity_height": "file.png"}`, a path relative
//! to the glTF file, or `{"asperity_height": 3}`, a texture index). Only
//! textures stored as files beside the glTF are read (`uri` without
//! `data:`, PNG or JPEG); an embedded one is skipped with a warning when
//! the scene would have used it (one line for all of a mesh's).
//!
//! # Extensions
//! asperity implements none: a file that lists one in
//! `extensionsRequired` is refused in one line naming it; one in
//! `extensionsUsed` is ignored with a warning naming it, and
//! `KHR_texture_transform` on the base colour or normal texture is named
//! with the texture it moves. The material's `doubleSided` is read
//! (`MeshTextures::double_sided`).
//!
//! # Conventions
//! glTF's texture coordinate `t` runs down the image; asperity's `v` runs
//! up it (ARCHITECTURE.md, map orientation), so `uv = (s, 1 - t)`. `T` is
//! the file's or MikkTSpace's tangent, orthogonalised against `n`;
//! MikkTSpace runs on the flipped uv, so its sign is asperity's
//! handedness `w` (`B = w (n x T)` along `+v`). A file's tangent sign is
//! relative to its own `t` and is not used: `w` is the sign of
//! `(n x T) . P_v` from the uv layout. `P_u`, `P_v` (world units per uv)
//! are each vertex's area-weighted mean of its triangles' uv Jacobians;
//! `P_u` is laid along `T` with that length, `P_v` projected on the
//! tangent plane.
//!
//! # Placement
//! The mesh is imported in the space of the node that instances it: the
//! node's matrix (or translation, rotation, scale) times its parents', up
//! to the root, in f64. The scene's `transform` then places that space in
//! the world. Which node: the surface's `node` key names it (by name, or
//! `#N` for node `N`), and it must instance the mesh; without the key the
//! one node that instances the mesh, or the mesh's own space when no node
//! does. Two or more nodes instancing it without a `node` key is refused
//! in one line listing them (each instance is an object of its own in the
//! scene file). Positions go through the matrix, normals through its
//! linear part's inverse transpose, file tangents through the linear part;
//! a negative determinant (a mirror) reverses each triangle's winding, so
//! the faces stay counter-clockwise from outside, and the handedness `w`,
//! read from the uv layout after the transform, flips with the mirror. An
//! identity world matrix leaves the mesh untouched, bit for bit.
//!
//! # Curvature
//! The shape operator `(k_TT, k_TB, k_BB)` at each vertex (positive for
//! convex, `dn = S dp`) is the least-squares fit of `S e = dn` over the
//! vertex's edges: `e` the edge to each neighbour and `dn` the difference
//! of the two normals, both projected on the vertex's `(T, B)` plane. On a
//! tessellated sphere of radius `r` (`n = p / r` at every vertex) every
//! edge gives `dn = e / r` exactly, so the fit is `1 / r` to rounding
//! (`tests::curvature_of_a_tessellated_sphere_is_one_over_r`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{DMat3, DMat4, DVec2, DVec3};
use serde::{Deserialize, Serialize};

/// The largest glTF, `.bin` or `.glb` read (256 MiB).
pub const MAX_GLTF_BYTES: u64 = 256 << 20;

/// Most vertices of an imported mesh (u32 indices, f32 on the GPU).
pub const MAX_VERTICES: usize = 1 << 24;

/// The import's peak bytes per vertex the accessors declare: the file's
/// bytes, the gathered f64 attributes, the frame's and the fit's
/// temporaries, MikkTSpace's or the bound's tables and the mesh it returns.
/// Slopes of peak RSS (`render --dry-run`, release, docs/limits.md): indexed
/// flat grids of 512² and 1024² quads (MikkTSpace) rose 1041 bytes a vertex
/// with two triangles each, non-indexed fans of 262144 and 524288
/// triangles (uv-layout tangents) 690 a vertex with a third of a triangle
/// each: 620 a vertex and 211 a triangle, rounded up.
pub const IMPORT_PEAK_BYTES_PER_VERTEX: u64 = 768;
/// The import's peak bytes per declared triangle (as above).
pub const IMPORT_PEAK_BYTES_PER_TRIANGLE: u64 = 256;

/// MikkTSpace (`bevy_mikktspace`, the C original's order) is quadratic in
/// the corners that share a vertex (its sub-groups), a position (its
/// weld) or an edge (its neighbour pairing). It runs while the sum of
/// those squares (`mikktspace_pairs`) is at most this many times the
/// mesh's corners, or [`MIKKTSPACE_MIN_PAIRS`]; past it the tangents are
/// the uv Jacobian's ([`TangentSource::UvJacobian`]).
pub const MIKKTSPACE_PAIRS_PER_CORNER: u64 = 64;
/// MikkTSpace always runs on a mesh of at most this many pairs (about
/// 0.2 s).
pub const MIKKTSPACE_MIN_PAIRS: u64 = 1 << 24;

/// The import's estimated peak for a mesh whose accessors declare
/// `vertices` and `triangles`.
pub fn import_peak_bytes(vertices: u64, triangles: u64) -> u64 {
    vertices
        .saturating_mul(IMPORT_PEAK_BYTES_PER_VERTEX)
        .saturating_add(triangles.saturating_mul(IMPORT_PEAK_BYTES_PER_TRIANGLE))
}

/// `objects.surface = { kind = "gltf", path = "...", mesh = "..." }`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GltfSurface {
    /// The `.gltf` or `.glb` file, relative to the scene file.
    pub path: PathBuf,
    /// The mesh's name in the file.
    pub mesh: String,
    /// The node whose world transform places the mesh (its name, or `#N`);
    /// without it, the one node instancing the mesh.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub node: Option<String>,
    /// The imported mesh (filled when the scene is loaded).
    #[serde(skip)]
    pub base: Option<Arc<MeshBase>>,
}

impl PartialEq for GltfSurface {
    /// The file, the mesh name and the node say what the import holds.
    fn eq(&self, other: &GltfSurface) -> bool {
        self.path == other.path && self.mesh == other.mesh && self.node == other.node
    }
}

/// Where a mesh's tangents came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TangentSource {
    /// The file's `TANGENT` attribute.
    File,
    /// Generated with MikkTSpace.
    Mikktspace,
    /// The direction of each vertex's uv Jacobian `P_u`: MikkTSpace's work
    /// on this mesh would be over its bound
    /// ([`MIKKTSPACE_PAIRS_PER_CORNER`]: many corners sharing one vertex,
    /// position or edge), so it was not run.
    UvJacobian,
}

/// One texture the glTF's material names, and where it came from (for
/// messages: "the glTF's baseColorTexture, image 3").
#[derive(Clone, Debug, PartialEq)]
pub struct GltfTexture {
    /// The material's property that names it: `baseColorTexture`,
    /// `normalTexture`, `extras.asperity_height`.
    pub role: &'static str,
    /// The glTF image index (`None` for a file the extras name directly).
    pub image: Option<usize>,
    /// The image file as written in the glTF, relative to the glTF file's
    /// folder; `None` for an image embedded in the file (a `data:` uri or
    /// a buffer view), which asperity does not read.
    pub file: Option<PathBuf>,
}

impl GltfTexture {
    /// "the glTF's baseColorTexture, image 3".
    pub fn origin(&self) -> String {
        match self.image {
            Some(i) => format!("the glTF's {}, image {i}", self.role),
            None => format!("the glTF's {}", self.role),
        }
    }
}

/// The textures the glTF's material names.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshTextures {
    /// Base colour (sRGB).
    pub base_color: Option<GltfTexture>,
    /// Tangent-space normal map.
    pub normal: Option<GltfTexture>,
    /// Height map named by the material's `extras`.
    pub height: Option<GltfTexture>,
    /// The material's `doubleSided`: both faces drawn, the back one
    /// shaded with the flipped normal and handedness.
    pub double_sided: bool,
}

/// An imported mesh: the base surface is its triangles with normals, uvs
/// and the tangent frame interpolated linearly (barycentric) across each.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshBase {
    /// The glTF file as the scene resolved it.
    pub file: PathBuf,
    /// The mesh's name.
    pub mesh: String,
    /// The node that placed it (its name, or `#N`), and its world matrix;
    /// `None` for a mesh no node instances (its own space).
    pub node: Option<(String, DMat4)>,
    /// Positions in the placing node's space.
    pub positions: Vec<DVec3>,
    /// Unit normals.
    pub normals: Vec<DVec3>,
    /// asperity uv: `(s, 1 - t)` of the file's `TEXCOORD_0`.
    pub uvs: Vec<DVec2>,
    /// Unnormalised `P_u`, along the tangent `T`.
    pub pu: Vec<DVec3>,
    /// Unnormalised `P_v`, in the tangent plane.
    pub pv: Vec<DVec3>,
    /// Handedness per vertex.
    pub w: Vec<f64>,
    /// `(k_TT, k_TB, k_BB)` per vertex, fitted from the normals.
    pub shape: Vec<[f64; 3]>,
    /// Counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// Where `T` came from.
    pub tangents: TangentSource,
    /// What the material names.
    pub textures: MeshTextures,
    /// The triangles by uv cell.
    pub uv_grid: UvGrid,
    /// The files beside the glTF it refers to (its `.bin` buffers and
    /// image files), resolved as the scene resolved the glTF: inputs an
    /// output must not replace.
    pub files: Vec<PathBuf>,
}

/// Why a glTF was not imported: one line, naming the file and the mesh.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {message}", file.display())]
pub struct GltfError {
    /// The glTF file.
    pub file: PathBuf,
    /// What is wrong (names the mesh where there is one).
    pub message: String,
}

impl crate::error::UserFault for GltfError {
    fn is_user_error(&self) -> bool {
        true
    }
}

/// The names of `doc`'s meshes, unnamed ones as `#index`.
fn mesh_names(doc: &gltf::Document) -> Vec<String> {
    doc.meshes()
        .map(|m| {
            m.name()
                .map_or_else(|| format!("#{}", m.index()), str::to_string)
        })
        .collect()
}

/// Texture `texture` as material property `role` names it: its image and
/// the image's file (relative to the glTF's folder; `None` when embedded).
fn texture_file(doc: &gltf::Document, texture: usize, role: &'static str) -> Option<GltfTexture> {
    let json = doc.as_json();
    let source = json.textures.get(texture)?.source.value();
    let image = json.images.get(source)?;
    let file = match &image.uri {
        Some(uri) if !uri.starts_with("data:") => Some(PathBuf::from(uri)),
        _ => None,
    };
    Some(GltfTexture {
        role,
        image: Some(source),
        file,
    })
}

/// The glTF's JSON as written (the JSON chunk of a `.glb`), for what the
/// `gltf` crate does not keep: extension objects on texture references.
fn raw_json(bytes: &[u8]) -> Option<serde_json::Value> {
    serde_json::from_slice(json_text(bytes)).ok()
}

/// The JSON of a `.gltf` (the whole file) or a `.glb` (its first chunk,
/// which check_glb has held within the file).
fn json_text(bytes: &[u8]) -> &[u8] {
    if !bytes.starts_with(b"glTF") {
        return bytes;
    }
    let len = bytes
        .get(12..16)
        .map_or(0, |w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]) as usize);
    bytes.get(20..20 + len).unwrap_or_default()
}

/// glTF's JSON is UTF-8 text: the `gltf` crate skips the bytes of keys it
/// ignores unchecked, so a document the checks here could not read as JSON
/// would reach its validation (and its unchecked indexing) unchecked.
fn check_utf8(bytes: &[u8]) -> Result<(), String> {
    std::str::from_utf8(json_text(bytes)).map(|_| ()).map_err(|e| {
        format!(
            "its JSON is not UTF-8 text (byte {} of the JSON is not); glTF's JSON must be UTF-8",
            e.valid_up_to()
        )
    })
}

/// A required extension refused in one line: asperity implements none.
fn check_required(json: &serde_json::Value) -> Result<(), String> {
    let required = json["extensionsRequired"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    match required.first() {
        None => Ok(()),
        Some(ext) => Err(format!(
            "requires extension {ext} (extensionsRequired), which asperity does not implement; it reads core glTF 2.0 only"
        )),
    }
}

/// The extensions the file uses that asperity ignores, in one warning
/// each: `KHR_texture_transform` on a texture the mesh's material hands
/// over (its uv offset, rotation and scale are not applied), any other
/// extension in `extensionsUsed` once, all named in one line.
fn warn_ignored_extensions(json: &serde_json::Value, material: Option<usize>, file: &Path) {
    let used: Vec<&str> = json["extensionsUsed"]
        .as_array()
        .map(|a| a.iter().filter_map(|e| e.as_str()).collect())
        .unwrap_or_default();
    const TRANSFORM: &str = "KHR_texture_transform";
    if let Some(m) = material.map(|m| &json["materials"][m]) {
        let infos = [
            (
                "baseColorTexture",
                &m["pbrMetallicRoughness"]["baseColorTexture"],
            ),
            ("normalTexture", &m["normalTexture"]),
        ];
        let transformed: Vec<&str> = infos
            .iter()
            .filter(|(_, info)| !info["extensions"][TRANSFORM].is_null())
            .map(|(role, _)| *role)
            .collect();
        if !transformed.is_empty() {
            log::warn!(
                "{}: the material's {} uses {TRANSFORM}, which asperity ignores: the texture is read with the mesh's own uv, without its offset, rotation or scale",
                file.display(),
                transformed.join(" and ")
            );
        }
    }
    let others: Vec<&str> = used.into_iter().filter(|e| *e != TRANSFORM).collect();
    if !others.is_empty() {
        log::warn!(
            "{}: uses extension{} {}, which asperity ignores",
            file.display(),
            if others.len() == 1 { "" } else { "s" },
            others.join(", ")
        );
    }
}

/// A node's name as messages and the `node` key spell it: its name, or
/// `#N` for an unnamed one.
fn node_label(n: &gltf::Node) -> String {
    n.name()
        .map_or_else(|| format!("#{}", n.index()), str::to_string)
}

fn quoted(names: &[String]) -> String {
    names
        .iter()
        .map(|n| format!("'{n}'"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A node's own matrix, f64 (a decomposed transform composed as
/// `T R S`, the rotation renormalised).
fn local_matrix(n: &gltf::Node) -> DMat4 {
    match n.transform() {
        gltf::scene::Transform::Matrix { matrix } => {
            DMat4::from_cols_array_2d(&matrix.map(|c| c.map(f64::from)))
        }
        gltf::scene::Transform::Decomposed {
            translation,
            rotation,
            scale,
        } => {
            let q = glam::DQuat::from_array(rotation.map(f64::from));
            let q = if q.length_squared() > 0.0 {
                q.normalize()
            } else {
                glam::DQuat::IDENTITY
            };
            DMat4::from_scale_rotation_translation(
                DVec3::from(scale.map(f64::from)),
                q,
                DVec3::from(translation.map(f64::from)),
            )
        }
    }
}

/// The node that places mesh `m` and its world matrix (module docs,
/// placement); `Ok(None)` when no node instances it and none is named.
fn placement(
    doc: &gltf::Document,
    m: &gltf::Mesh,
    node: Option<&str>,
) -> Result<Option<(String, DMat4)>, String> {
    let nodes: Vec<gltf::Node> = doc.nodes().collect();
    let mut parent: Vec<Option<usize>> = vec![None; nodes.len()];
    for n in &nodes {
        for c in n.children() {
            if let Some(p) = parent[c.index()] {
                return Err(format!(
                    "node {} is a child of nodes {p} and {}; a glTF node has one parent",
                    c.index(),
                    n.index()
                ));
            }
            parent[c.index()] = Some(n.index());
        }
    }
    let mesh_name = m
        .name()
        .map_or_else(|| format!("#{}", m.index()), str::to_string);
    let instancing: Vec<&gltf::Node> = nodes
        .iter()
        .filter(|n| n.mesh().is_some_and(|x| x.index() == m.index()))
        .collect();
    let labels: Vec<String> = instancing.iter().map(|n| node_label(n)).collect();
    let chosen = match node {
        Some(want) => {
            // By name; `#N` (where no node has that name) is node N.
            let mut named: Vec<&gltf::Node> =
                nodes.iter().filter(|n| n.name() == Some(want)).collect();
            if named.is_empty() {
                let index = want.strip_prefix('#').and_then(|i| i.parse::<usize>().ok());
                named.extend(index.and_then(|i| nodes.get(i)));
            }
            let listing = if labels.is_empty() {
                format!("no node instances mesh '{mesh_name}'")
            } else {
                format!(
                    "the nodes instancing mesh '{mesh_name}': {}",
                    quoted(&labels)
                )
            };
            match named.as_slice() {
                [] => return Err(format!("has no node '{want}'; {listing}")),
                [one] if one.mesh().is_some_and(|x| x.index() == m.index()) => *one,
                [_] => {
                    return Err(format!(
                        "node '{want}' does not instance mesh '{mesh_name}'; {listing}"
                    ));
                }
                _ => {
                    return Err(format!(
                        "{} nodes are named '{want}'; name one as #N (its index): {}",
                        named.len(),
                        quoted(
                            &named
                                .iter()
                                .map(|n| format!("#{}", n.index()))
                                .collect::<Vec<_>>()
                        )
                    ));
                }
            }
        }
        None => match instancing.as_slice() {
            [] => return Ok(None),
            [one] => *one,
            _ => {
                return Err(format!(
                    "mesh '{mesh_name}' is instanced by {} nodes ({}); name one with the surface's node key (node = \"{}\"), one object per instance",
                    labels.len(),
                    quoted(&labels),
                    labels[0]
                ));
            }
        },
    };
    let mut world = local_matrix(chosen);
    let mut at = chosen.index();
    let mut steps = 0;
    while let Some(p) = parent[at] {
        steps += 1;
        if steps > nodes.len() {
            return Err(format!(
                "node {} is its own ancestor (a cycle of children)",
                chosen.index()
            ));
        }
        world = local_matrix(&nodes[p]) * world;
        at = p;
    }
    let label = node_label(chosen);
    let linear = DMat3::from_mat4(world);
    let det = linear.determinant();
    if !world.is_finite() || det.abs() < 1e-300 || !det.is_finite() {
        return Err(format!(
            "node '{label}' places mesh '{mesh_name}' by a singular or non-finite transform (determinant {det:e})"
        ));
    }
    Ok(Some((label, world)))
}

/// The mesh named `mesh`, or an error listing the file's meshes.
fn find_mesh<'a>(doc: &'a gltf::Document, mesh: &str) -> Result<gltf::Mesh<'a>, String> {
    let Some(m) = doc.meshes().find(|m| m.name() == Some(mesh)) else {
        let names = mesh_names(doc);
        return Err(if names.is_empty() {
            format!("has no mesh '{mesh}': the file has no meshes")
        } else {
            format!(
                "has no mesh '{mesh}'; its meshes: {}",
                names
                    .iter()
                    .map(|n| format!("'{n}'"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        });
    };
    Ok(m)
}

/// Every buffer's bytes: a .glb's BIN chunk or `buffer(uri)` (a .bin file
/// beside the glTF), each at least as long as the file declares.
fn read_buffers(
    gltf: &gltf::Gltf,
    buffer: &dyn Fn(&str) -> Result<Vec<u8>, String>,
) -> Result<Vec<Vec<u8>>, String> {
    let mut buffers = Vec::new();
    for b in gltf.document.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => gltf.blob.clone().ok_or_else(|| {
                format!(
                    "buffer {} refers to a .glb BIN chunk this file lacks",
                    b.index()
                )
            })?,
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                return Err(format!(
                    "buffer {} is a data: URI; asperity reads buffers from .bin files beside the glTF or a .glb",
                    b.index()
                ));
            }
            gltf::buffer::Source::Uri(uri) => {
                buffer(uri).map_err(|e| format!("buffer {}: {e}", b.index()))?
            }
        };
        if (data.len() as u64) < b.length() as u64 {
            return Err(format!(
                "buffer {} holds {} bytes, the file declares {}",
                b.index(),
                data.len(),
                b.length()
            ));
        }
        buffers.push(data);
    }
    Ok(buffers)
}

/// The files beside the glTF that it refers to: its `.bin` buffers and its
/// image files (`data:` URIs and a .glb's chunk are not files).
fn source_files(doc: &gltf::Document, dir: &Path) -> Vec<PathBuf> {
    let images = doc.images().filter_map(|i| match i.source() {
        gltf::image::Source::Uri { uri, .. } => Some(uri),
        gltf::image::Source::View { .. } => None,
    });
    let buffers = doc.buffers().filter_map(|b| match b.source() {
        gltf::buffer::Source::Uri(uri) => Some(uri),
        gltf::buffer::Source::Bin => None,
    });
    images
        .chain(buffers)
        .filter(|uri| !uri.starts_with("data:"))
        .map(|uri| dir.join(uri))
        .collect()
}

/// The reader trusts accessors to fit their views and views their buffers,
/// and strides to hold an element (glTF validation checks neither, and the
/// `gltf` crate panics on a short stride): checked here, with sparse and
/// view-less accessors refused.
fn check_extents(doc: &gltf::Document) -> Result<(), String> {
    for v in doc.views() {
        if v.offset() as u64 + v.length() as u64 > v.buffer().length() as u64 {
            return Err(format!(
                "buffer view {} runs past the end of buffer {}",
                v.index(),
                v.buffer().index()
            ));
        }
    }
    for a in doc.accessors() {
        let i = a.index();
        if a.sparse().is_some() {
            return Err(format!(
                "accessor {i} is sparse; asperity reads dense accessors only"
            ));
        }
        let Some(v) = a.view() else {
            return Err(format!(
                "accessor {i} has no bufferView; asperity reads accessors stored in a buffer view"
            ));
        };
        let size = a.size() as u64;
        let component = a.data_type().size() as u64;
        let count = a.count() as u64;
        if count == 0 {
            return Err(format!("accessor {i} has count 0; it must be at least 1"));
        }
        let stride = match v.stride() {
            Some(s) => {
                let s = s as u64;
                if s < size || s % 4 != 0 {
                    return Err(format!(
                        "buffer view {} byteStride {s} for accessor {i} ({}, {size}-byte elements): a stride must be at least the element size and a multiple of 4",
                        v.index(),
                        element_name(&a)
                    ));
                }
                s
            }
            None => size,
        };
        if (a.offset() as u64 + v.offset() as u64) % component != 0 {
            return Err(format!(
                "accessor {i} byteOffset {} in buffer view {} (byteOffset {}) is not a multiple of its {component}-byte component size",
                a.offset(),
                v.index(),
                v.offset()
            ));
        }
        let need = a.offset() as u64 + stride * (count - 1) + size;
        if need > v.length() as u64 {
            return Err(format!(
                "accessor {i} ({count} elements) runs past the end of buffer view {} ({stride}-byte stride, {} bytes)",
                v.index(),
                v.length()
            ));
        }
    }
    Ok(())
}

/// An accessor's element as messages name it: `VEC3 float`, `SCALAR u16
/// normalized`.
fn element_name(a: &gltf::Accessor) -> String {
    use gltf::accessor::{DataType as D, Dimensions as M};
    let dims = match a.dimensions() {
        M::Scalar => "SCALAR",
        M::Vec2 => "VEC2",
        M::Vec3 => "VEC3",
        M::Vec4 => "VEC4",
        M::Mat2 => "MAT2",
        M::Mat3 => "MAT3",
        M::Mat4 => "MAT4",
    };
    let kind = match a.data_type() {
        D::I8 => "i8",
        D::U8 => "u8",
        D::I16 => "i16",
        D::U16 => "u16",
        D::U32 => "u32",
        D::F32 => "float",
    };
    let norm = if a.normalized() { " normalized" } else { "" };
    format!("{dims} {kind}{norm}")
}

/// Primitive `p`'s accessors against what asperity reads them as: the
/// reader reinterprets a mismatched accessor (a `VEC2 u8` position read as
/// `VEC3 float`), so a mismatch is refused. `Err` is the message.
fn check_semantics(p: &gltf::Primitive) -> Result<(), String> {
    use gltf::accessor::{DataType as D, Dimensions as M};
    use gltf::mesh::Semantic as S;
    for (semantic, a) in p.attributes() {
        let (name, ok, allowed) = match semantic {
            S::Positions => (
                "POSITION",
                a.dimensions() == M::Vec3 && a.data_type() == D::F32,
                "VEC3 float",
            ),
            S::Normals => (
                "NORMAL",
                a.dimensions() == M::Vec3 && a.data_type() == D::F32,
                "VEC3 float",
            ),
            S::Tangents => (
                "TANGENT",
                a.dimensions() == M::Vec4 && a.data_type() == D::F32,
                "VEC4 float",
            ),
            S::TexCoords(0) => (
                "TEXCOORD_0",
                a.dimensions() == M::Vec2
                    && match a.data_type() {
                        D::F32 => !a.normalized(),
                        D::U8 | D::U16 => a.normalized(),
                        _ => false,
                    },
                "VEC2 float, or VEC2 u8 or u16 normalized",
            ),
            _ => continue,
        };
        if !ok {
            return Err(format!(
                "attribute {name} is accessor {}, {}; it must be {allowed}",
                a.index(),
                element_name(&a)
            ));
        }
    }
    if let Some(a) = p.indices() {
        let ok = a.dimensions() == M::Scalar
            && matches!(a.data_type(), D::U8 | D::U16 | D::U32)
            && !a.normalized();
        if !ok {
            return Err(format!(
                "indices are accessor {}, {}; they must be SCALAR u8, u16 or u32",
                a.index(),
                element_name(&a)
            ));
        }
    }
    Ok(())
}

/// Every primitive's `POSITION` index against the file's accessors: the
/// `gltf` crate's validation indexes the accessors with it unchecked (and
/// panics past the end). Text that does not parse is left to its reader.
fn check_position_indices(bytes: &[u8]) -> Result<(), String> {
    let Ok(doc) = serde_json::from_slice::<serde_json::Value>(json_text(bytes)) else {
        return Ok(());
    };
    let accessors = doc["accessors"].as_array().map_or(0, Vec::len);
    let meshes = doc["meshes"].as_array().map_or(&[][..], Vec::as_slice);
    for (m, mesh) in meshes.iter().enumerate() {
        let primitives = mesh["primitives"].as_array().map_or(&[][..], Vec::as_slice);
        for (k, p) in primitives.iter().enumerate() {
            let position = &p["attributes"]["POSITION"];
            if !position.is_null() && position.as_u64().is_none_or(|i| i >= accessors as u64) {
                return Err(format!(
                    "meshes[{m}].primitives[{k}].attributes.POSITION = {position}: it must be an accessor index below {accessors}"
                ));
            }
        }
    }
    Ok(())
}

/// A `.glb`'s header and chunk lengths against the file (the `gltf` crate
/// reads within the header's length and ignores the rest): the total
/// length must be the file's size and every chunk must lie within it.
/// Bytes that do not start with the GLB magic are left to the JSON reader.
fn check_glb(bytes: &[u8]) -> Result<(), String> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    let word = |at: usize| {
        bytes
            .get(at..at + 4)
            .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]) as u64)
    };
    let (Some(version), Some(length)) = (word(4), word(8)) else {
        return Err(format!(
            "GLB header is {} bytes; a .glb starts with a 12-byte header",
            bytes.len()
        ));
    };
    if version != 2 {
        return Err(format!(
            "GLB header version {version}; asperity reads glTF 2"
        ));
    }
    let size = bytes.len() as u64;
    if length != size {
        return Err(format!(
            "GLB header length {length} but the file holds {size} bytes; they must be equal"
        ));
    }
    let mut at = 12_u64;
    let mut k = 0;
    while at < size {
        let (Some(len), Some(_kind)) = (word(at as usize), word(at as usize + 4)) else {
            return Err(format!(
                "GLB chunk {k} header at byte {at} runs past the end of the file ({size} bytes)"
            ));
        };
        let end = at + 8 + len;
        if end > size {
            return Err(format!(
                "GLB chunk {k} length {len} at byte {at} runs past the end of the file ({size} bytes)"
            ));
        }
        at = end;
        k += 1;
    }
    if k == 0 {
        return Err("GLB has no chunks; it must hold a JSON chunk".into());
    }
    Ok(())
}

/// Mesh `m`'s vertices and triangles as its accessors declare them (before
/// any buffer is read): the `POSITION` counts, and the index counts over 3
/// (the vertex counts where a primitive has no indices).
fn declared_size(m: &gltf::Mesh) -> (u64, u64) {
    m.primitives().fold((0, 0), |(v, t), p| {
        let n = p
            .get(&gltf::mesh::Semantic::Positions)
            .map_or(0, |a| a.count() as u64);
        let i = p.indices().map_or(n, |a| a.count() as u64);
        (v.saturating_add(n), t.saturating_add(i / 3))
    })
}

/// Refuses an import whose estimated peak ([`import_peak_bytes`]) is over
/// the memory budget on its own, before any buffer is read.
fn check_import_budget(m: &gltf::Mesh, mesh: &str) -> Result<(), String> {
    let (v, t) = declared_size(m);
    let budget = crate::resources::Budget::from_env().map_err(|e| e.to_string())?;
    budget
        .check_step(
            &format!("importing mesh '{mesh}' ({v} vertices, {t} triangles)"),
            import_peak_bytes(v, t),
        )
        .map_err(|e| e.to_string())
}

/// Mesh `m`'s triangle-list primitives gathered into one [`Builder`],
/// each checked for positions, uvs, matching attribute counts and whole
/// triangles; the first primitive's material is the mesh's.
fn read_primitives<'a>(
    m: &gltf::Mesh<'a>,
    mesh: &str,
    buffers: &[Vec<u8>],
) -> Result<Builder<'a>, String> {
    let mut out = Builder::default();
    for (k, p) in m.primitives().enumerate() {
        let at = |what: &str| format!("mesh '{mesh}' primitive {k}: {what}");
        if p.mode() != gltf::mesh::Mode::Triangles {
            return Err(at(&format!(
                "mode {:?} is not supported; only triangle lists (mode 4, Triangles) are",
                p.mode()
            )));
        }
        check_semantics(&p).map_err(|e| at(&e))?;
        let reader = p.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
        let positions: Vec<[f32; 3]> = reader
            .read_positions()
            .ok_or_else(|| at("has no POSITION"))?
            .collect();
        let uvs: Vec<[f32; 2]> = reader
            .read_tex_coords(0)
            .ok_or_else(|| {
                at("has no uvs (TEXCOORD_0); a relief needs a uv per vertex to read its maps")
            })?
            .into_f32()
            .collect();
        let normals: Option<Vec<[f32; 3]>> = reader.read_normals().map(|n| n.collect());
        let tangents: Option<Vec<[f32; 4]>> = reader.read_tangents().map(|t| t.collect());
        let count = positions.len();
        let indices: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..count as u32).collect(),
        };
        if uvs.len() != count
            || normals.as_ref().is_some_and(|n| n.len() != count)
            || tangents.as_ref().is_some_and(|t| t.len() != count)
        {
            return Err(at("its attributes have different vertex counts"));
        }
        if indices.len() % 3 != 0 || indices.iter().any(|&i| i as usize >= count) {
            return Err(at(
                "its indices are not whole triangles within the vertex count",
            ));
        }
        if out.positions.len() + count > MAX_VERTICES {
            return Err(at(&format!("more than {MAX_VERTICES} vertices")));
        }
        out.add(&positions, &uvs, normals, tangents, &indices);
        if k == 0 {
            out.material = Some(p.material());
        }
    }
    Ok(out)
}

impl MeshBase {
    /// Imports mesh `mesh` of `file` (`file` as the scene resolved it;
    /// buffers are read beside it, texture paths come back as the glTF
    /// writes them), placed by the one node that instances it.
    pub fn import(file: &Path, mesh: &str) -> Result<MeshBase, GltfError> {
        MeshBase::import_at(file, mesh, None)
    }

    /// Imports mesh `mesh` of `file` placed by node `node` (by name or
    /// `#N`; `None`: the one node that instances it, module docs).
    pub fn import_at(file: &Path, mesh: &str, node: Option<&str>) -> Result<MeshBase, GltfError> {
        let bytes = crate::io::read_input(file, MAX_GLTF_BYTES).map_err(|e| GltfError {
            file: file.to_path_buf(),
            message: format!("cannot read the glTF ({})", e.fault),
        })?;
        let dir = file.parent().unwrap_or(Path::new("")).to_path_buf();
        let buffer = |uri: &str| {
            let path = dir.join(uri);
            crate::io::read_input(&path, MAX_GLTF_BYTES)
                .map_err(|e| format!("{}: {}", path.display(), e.fault))
        };
        MeshBase::import_bytes(file, &bytes, mesh, node, &buffer)
    }

    /// [`MeshBase::import_at`] of a glTF already in memory: `bytes` is the
    /// `.gltf` or `.glb` (`file` names it in messages; its folder resolves
    /// texture paths as the glTF writes them), and `buffer(uri)` gives the
    /// bytes of each buffer the file names by uri (`Err`: why not). The
    /// entry point of the importer's fuzz target.
    pub fn import_bytes(
        file: &Path,
        bytes: &[u8],
        mesh: &str,
        node: Option<&str>,
        buffer: &dyn Fn(&str) -> Result<Vec<u8>, String>,
    ) -> Result<MeshBase, GltfError> {
        let fail = |message: String| GltfError {
            file: file.to_path_buf(),
            message,
        };
        check_glb(bytes).map_err(&fail)?;
        check_utf8(bytes).map_err(&fail)?;
        check_position_indices(bytes).map_err(&fail)?;
        let raw = raw_json(bytes);
        if let Some(json) = &raw {
            check_required(json).map_err(&fail)?;
        }
        let gltf = gltf::Gltf::from_slice(bytes).map_err(|e| {
            fail(format!(
                "not a valid glTF 2.0 file ({}); expected a .gltf (JSON) or .glb",
                one_line(&e.to_string())
            ))
        })?;
        let doc = &gltf.document;
        let m = find_mesh(doc, mesh).map_err(&fail)?;
        let placed = placement(doc, &m, node).map_err(&fail)?;
        check_extents(doc).map_err(&fail)?;
        check_import_budget(&m, mesh).map_err(&fail)?;
        let buffers = read_buffers(&gltf, buffer).map_err(&fail)?;
        let files = source_files(doc, file.parent().unwrap_or(Path::new("")));
        let mut out = read_primitives(&m, mesh, &buffers).map_err(&fail)?;
        if let Some((_, world)) = &placed {
            out.place(world);
        }
        if let Some(json) = &raw {
            let material = out.material.as_ref().and_then(|m| m.index());
            warn_ignored_extensions(json, material, file);
        }
        let textures = out
            .material
            .take()
            .map(|mat| material_textures(doc, &mat))
            .transpose()
            .map_err(|e| fail(format!("mesh '{mesh}': {e}")))?
            .unwrap_or_default();
        let mut base = out
            .finish(file, mesh)
            .map_err(|e| fail(format!("mesh '{mesh}': {e}")))?;
        base.textures = textures;
        base.node = placed;
        base.files = files;
        Ok(base)
    }

    /// A mesh given as arrays, in code: a host engine's CPU copy of the
    /// vertex and index buffers it draws (`name` names it in messages).
    /// `uvs` are taken as the GPU samples them (no flip, unlike a glTF's
    /// `TEXCOORD_0`); `tangents` (xyz, the w is recomputed from the uv
    /// Jacobian) set `T` where given, else MikkTSpace does; `indices`
    /// hold counter-clockwise triangles. The frame (`P_u`, `P_v`,
    /// handedness) and the fitted curvature are derived as for an imported
    /// glTF (module docs). One line on a refusal: lengths that differ, an
    /// index out of range, a count that is not a multiple of 3.
    pub fn from_arrays(
        name: &str,
        positions: &[[f32; 3]],
        normals: &[[f32; 3]],
        uvs: &[[f32; 2]],
        tangents: Option<&[[f32; 4]]>,
        indices: &[u32],
    ) -> Result<MeshBase, String> {
        let n = positions.len();
        let lengths = [("normals", normals.len()), ("uvs", uvs.len())]
            .into_iter()
            .chain(tangents.map(|t| ("tangents", t.len())));
        for (what, len) in lengths {
            if len != n {
                return Err(format!(
                    "mesh '{name}': {len} {what} for {n} positions; expected one per vertex"
                ));
            }
        }
        if n > MAX_VERTICES {
            return Err(format!(
                "mesh '{name}': {n} vertices; at most {MAX_VERTICES}"
            ));
        }
        if indices.len() % 3 != 0 {
            return Err(format!(
                "mesh '{name}': {} indices is not a whole number of triangles",
                indices.len()
            ));
        }
        if let Some((k, i)) = indices.iter().enumerate().find(|(_, i)| **i as usize >= n) {
            return Err(format!(
                "mesh '{name}': index {k} is {i}, past the {n} vertices"
            ));
        }
        let d3 = |v: [f32; 3]| DVec3::from(v.map(f64::from));
        let b = Builder {
            positions: positions.iter().map(|&p| d3(p)).collect(),
            normals: normals.iter().map(|&v| Some(d3(v))).collect(),
            uvs: uvs
                .iter()
                .map(|&[u, v]| DVec2::new(u.into(), v.into()))
                .collect(),
            tangents: match tangents {
                Some(t) => t.iter().map(|t| Some(d3([t[0], t[1], t[2]]))).collect(),
                None => vec![None; n],
            },
            triangles: indices
                .chunks_exact(3)
                .map(|t| [t[0], t[1], t[2]])
                .collect(),
            material: None,
        };
        let file = PathBuf::from(format!("<mesh {name} given in code>"));
        b.finish(&file, name)
            .map_err(|e| format!("mesh '{name}': {e}"))
    }

    /// The uv rectangle the vertices span.
    pub fn uv_bounds(&self) -> ([f64; 2], [f64; 2]) {
        let lo = self.uvs.iter().fold(DVec2::INFINITY, |a, &b| a.min(b));
        let hi = self.uvs.iter().fold(DVec2::NEG_INFINITY, |a, &b| a.max(b));
        (lo.to_array(), hi.to_array())
    }

    /// Radius of a sphere about the object origin holding every vertex.
    pub fn bounding_radius(&self) -> f64 {
        self.positions
            .iter()
            .map(|p| p.length())
            .fold(0.0, f64::max)
    }

    /// The shortest side of the vertices' bounding box that is not zero: a
    /// flat mesh (a quad at `y = 0`) has a zero side and is a normal
    /// surface as long as it has area; one without area (a line, a point)
    /// has length 0.
    pub fn smallest_length(&self) -> f64 {
        let lo = self
            .positions
            .iter()
            .fold(DVec3::INFINITY, |a, &b| a.min(b));
        let hi = self
            .positions
            .iter()
            .fold(DVec3::NEG_INFINITY, |a, &b| a.max(b));
        let sides = (hi - lo).to_array();
        if self.area() <= 0.0 {
            return 0.0;
        }
        sides
            .into_iter()
            .filter(|&d| d > 0.0)
            .fold(f64::INFINITY, f64::min)
    }

    /// The mean `|P_u|`, `|P_v|` over the vertices (world units per uv):
    /// the reference Jacobian a derived normal map is built for.
    pub fn mean_jacobian(&self) -> [f64; 2] {
        let n = self.pu.len().max(1) as f64;
        let u = self.pu.iter().map(|p| p.length()).sum::<f64>() / n;
        let v = self.pv.iter().map(|p| p.length()).sum::<f64>() / n;
        [u, v]
    }

    /// The surface area of the triangles.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize]);
                0.5 * (b - a).cross(c - a).length()
            })
            .sum()
    }

    /// The most negative and most positive principal curvature over the
    /// vertices (eigenvalues of each fitted shape operator).
    pub fn curvature_range(&self) -> (f64, f64) {
        self.shape
            .iter()
            .fold((0.0_f64, 0.0_f64), |(lo, hi), &[a, b, c]| {
                let mean = 0.5 * (a + c);
                let r = (0.25 * (a - c) * (a - c) + b * b).sqrt();
                (lo.min(mean - r), hi.max(mean + r))
            })
    }

    /// Vertex `i` in the renderer's layout.
    pub fn vertex(&self, i: usize) -> crate::scene::point::Vertex {
        let f = |v: DVec3| v.as_vec3().to_array();
        crate::scene::point::Vertex {
            position: f(self.positions[i]),
            normal: f(self.normals[i]),
            pu: f(self.pu[i]),
            pv: f(self.pv[i]),
            w: self.w[i] as f32,
            uv: self.uvs[i].as_vec2().to_array(),
            shape: self.shape[i].map(|k| k as f32),
        }
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The material property a height texture comes from.
const HEIGHT_ROLE: &str = "extras.asperity_height";

/// The material's base colour, normal and height textures.
fn material_textures(doc: &gltf::Document, m: &gltf::Material) -> Result<MeshTextures, String> {
    let base_color = m
        .pbr_metallic_roughness()
        .base_color_texture()
        .and_then(|t| texture_file(doc, t.texture().index(), "baseColorTexture"));
    let normal = m
        .normal_texture()
        .and_then(|t| texture_file(doc, t.texture().index(), "normalTexture"));
    let height = match m.extras() {
        Some(raw) => {
            let extras: BTreeMap<String, serde_json::Value> = serde_json::from_str(raw.get())
                .map_err(|_| "material extras are not a JSON object".to_string())?;
            match extras.get("asperity_height") {
                None => None,
                Some(serde_json::Value::String(s)) => Some(GltfTexture {
                    role: HEIGHT_ROLE,
                    image: None,
                    file: Some(PathBuf::from(s)),
                }),
                Some(serde_json::Value::Number(n)) => {
                    let i = n.as_u64().filter(|&i| (i as usize) < doc.textures().len());
                    let Some(i) = i else {
                        return Err(format!(
                            "material extras asperity_height = {n}: must be a texture index below {} or a file name",
                            doc.textures().len()
                        ));
                    };
                    texture_file(doc, i as usize, HEIGHT_ROLE)
                }
                Some(other) => {
                    return Err(format!(
                        "material extras asperity_height = {other}: must be a file name (string) or a texture index"
                    ));
                }
            }
        }
        None => None,
    };
    Ok(MeshTextures {
        base_color,
        normal,
        height,
        double_sided: m.double_sided(),
    })
}

/// The primitives gathered, before the frame is derived.
#[derive(Default)]
struct Builder<'a> {
    positions: Vec<DVec3>,
    normals: Vec<Option<DVec3>>,
    uvs: Vec<DVec2>,
    tangents: Vec<Option<DVec3>>,
    triangles: Vec<[u32; 3]>,
    material: Option<gltf::Material<'a>>,
}

impl<'a> Builder<'a> {
    fn add(
        &mut self,
        positions: &[[f32; 3]],
        uvs: &[[f32; 2]],
        normals: Option<Vec<[f32; 3]>>,
        tangents: Option<Vec<[f32; 4]>>,
        indices: &[u32],
    ) {
        let first = self.positions.len() as u32;
        let d3 = |v: [f32; 3]| DVec3::from(v.map(f64::from));
        self.positions.extend(positions.iter().map(|&p| d3(p)));
        self.uvs.extend(
            uvs.iter()
                .map(|&[s, t]| DVec2::new(f64::from(s), 1.0 - f64::from(t))),
        );
        match normals {
            Some(n) => self.normals.extend(n.into_iter().map(|n| Some(d3(n)))),
            None => self
                .normals
                .extend(std::iter::repeat_n(None, positions.len())),
        }
        match tangents {
            Some(t) => self
                .tangents
                .extend(t.into_iter().map(|t| Some(d3([t[0], t[1], t[2]])))),
            None => self
                .tangents
                .extend(std::iter::repeat_n(None, positions.len())),
        }
        self.triangles.extend(
            indices
                .chunks_exact(3)
                .map(|t| [first + t[0], first + t[1], first + t[2]]),
        );
    }

    /// Moves the gathered primitives into the space `world` maps to
    /// (module docs, placement): an identity leaves them as they are.
    fn place(&mut self, world: &DMat4) {
        if *world == DMat4::IDENTITY {
            return;
        }
        let linear = DMat3::from_mat4(*world);
        let normal = linear.inverse().transpose();
        for p in &mut self.positions {
            *p = world.transform_point3(*p);
        }
        for n in self.normals.iter_mut().flatten() {
            *n = normal * *n;
        }
        for t in self.tangents.iter_mut().flatten() {
            *t = linear * *t;
        }
        if linear.determinant() < 0.0 {
            for t in &mut self.triangles {
                t.swap(1, 2);
            }
        }
    }

    /// Each vertex's tangent direction and where it came from: the file's
    /// `TANGENT` where every vertex has one, else MikkTSpace's, or zero
    /// (each vertex's pooled uv Jacobian stands in) where MikkTSpace's work
    /// would be past its bound.
    fn tangents(
        &self,
        normals: &[DVec3],
        file: &Path,
        mesh: &str,
    ) -> Result<(TangentSource, Vec<DVec3>), String> {
        let n = self.positions.len();
        if self.tangents.iter().all(Option::is_some) {
            let t = self.tangents.iter().map(|t| t.unwrap_or(DVec3::X));
            Ok((TangentSource::File, t.collect()))
        } else {
            let mut g = Mikk {
                positions: &self.positions,
                normals,
                uvs: &self.uvs,
                triangles: &self.triangles,
                out: vec![DVec3::ZERO; n],
            };
            let (pairs, allowed) = (mikktspace_pairs(&g), mikktspace_allowed(&g));
            if pairs <= allowed {
                bevy_mikktspace::generate_tangents(&mut g)
                    .map_err(|e| format!("MikkTSpace could not build tangents for it ({e:?})"))?;
                Ok((TangentSource::Mikktspace, g.out))
            } else {
                // Zero: each vertex's pooled uv Jacobian stands in below.
                log::warn!(
                    "{}: mesh '{mesh}': MikkTSpace would compare {pairs} pairs of corners sharing a vertex, a position or an edge, over its bound of {allowed} for this mesh; the tangents follow the uv layout (P_u) instead",
                    file.display()
                );
                Ok((TangentSource::UvJacobian, g.out))
            }
        }
    }

    fn finish(self, file: &Path, mesh: &str) -> Result<MeshBase, String> {
        let n = self.positions.len();
        if self.triangles.is_empty() {
            return Err("has no triangles".into());
        }
        let finite = self.positions.iter().all(|p| p.is_finite())
            && self.uvs.iter().all(|p| p.is_finite())
            && self.normals.iter().flatten().all(|p| p.is_finite());
        if !finite {
            return Err("a position, normal or uv is not finite".into());
        }
        // Face normals where the file has none; per-triangle uv Jacobians.
        let mut face_n = vec![DVec3::ZERO; n];
        let mut jac_u = vec![DVec3::ZERO; n];
        let mut jac_v = vec![DVec3::ZERO; n];
        let mut jac_weight = vec![0.0_f64; n];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| i as usize);
            let (e1, e2) = (
                self.positions[b] - self.positions[a],
                self.positions[c] - self.positions[a],
            );
            let area2 = e1.cross(e2);
            let (d1, d2) = (self.uvs[b] - self.uvs[a], self.uvs[c] - self.uvs[a]);
            let det = d1.x * d2.y - d1.y * d2.x;
            for &i in &[a, b, c] {
                face_n[i] += area2;
            }
            if det.abs() > 1e-300 {
                let pu = (e1 * d2.y - e2 * d1.y) / det;
                let pv = (e2 * d1.x - e1 * d2.x) / det;
                let weight = area2.length();
                for &i in &[a, b, c] {
                    jac_u[i] += weight * pu;
                    jac_v[i] += weight * pv;
                    jac_weight[i] += weight;
                }
            }
        }
        let normals: Vec<DVec3> = (0..n)
            .map(|i| {
                self.normals[i]
                    .and_then(DVec3::try_normalize)
                    .or_else(|| face_n[i].try_normalize())
                    .unwrap_or(DVec3::Y)
            })
            .collect();
        let (source, tangent_dirs) = self.tangents(&normals, file, mesh)?;
        // A uv seam splits one surface point into vertices with the same
        // position and normal and uv charts that differ by a shift: each
        // sees only its own side's triangles. Where the sides' Jacobians
        // agree in direction (not a mirrored chart) they are pooled, and
        // so are the tangents, so both sides get the frame of the whole
        // neighbourhood.
        let group = weld_groups(&self.positions, &normals);
        let agrees = |i: usize| {
            let r = group[i];
            jac_u[i].dot(jac_u[r]) > 0.0 && jac_v[i].dot(jac_v[r]) > 0.0
        };
        let mut pooled = vec![(DVec3::ZERO, DVec3::ZERO, 0.0, DVec3::ZERO); n];
        for i in (0..n).filter(|&i| agrees(i)) {
            let p = &mut pooled[group[i]];
            p.0 += jac_u[i];
            p.1 += jac_v[i];
            p.2 += jac_weight[i];
            p.3 += tangent_dirs[i].normalize_or_zero();
        }
        let (jac_u, jac_v, jac_weight, tangent_dirs): (Vec<_>, Vec<_>, Vec<_>, Vec<_>) = (0..n)
            .map(|i| {
                if agrees(i) {
                    pooled[group[i]]
                } else {
                    (jac_u[i], jac_v[i], jac_weight[i], tangent_dirs[i])
                }
            })
            .fold(
                (Vec::new(), Vec::new(), Vec::new(), Vec::new()),
                |mut acc, (a, b, c, d)| {
                    acc.0.push(a);
                    acc.1.push(b);
                    acc.2.push(c);
                    acc.3.push(d);
                    acc
                },
            );
        let mut pu = Vec::with_capacity(n);
        let mut pv = Vec::with_capacity(n);
        let mut w = Vec::with_capacity(n);
        for i in 0..n {
            let nn = normals[i];
            let ju = jac_u[i] - nn * nn.dot(jac_u[i]);
            let jv = jac_v[i] - nn * nn.dot(jac_v[i]);
            let weight = jac_weight[i].max(f64::MIN_POSITIVE);
            let (ju, jv) = (ju / weight, jv / weight);
            let t = (tangent_dirs[i] - nn * nn.dot(tangent_dirs[i]))
                .try_normalize()
                .or_else(|| ju.try_normalize())
                .or_else(|| nn.any_orthonormal_vector().try_normalize())
                .unwrap_or(DVec3::X);
            let hand = if nn.cross(t).dot(jv) < 0.0 { -1.0 } else { 1.0 };
            pu.push(t * ju.length());
            pv.push(jv);
            w.push(hand);
        }
        let shape = fit_shapes(&self.positions, &normals, &pu, &w, &self.triangles);
        let uv_grid = UvGrid::build(&self.uvs, &self.triangles);
        Ok(MeshBase {
            file: file.to_path_buf(),
            mesh: mesh.to_string(),
            node: None,
            positions: self.positions,
            normals,
            uvs: self.uvs,
            pu,
            pv,
            w,
            shape,
            triangles: self.triangles,
            tangents: source,
            textures: MeshTextures::default(),
            uv_grid,
            files: Vec::new(),
        })
    }
}

/// Least-squares shape operators from the normals' differences along each
/// vertex's edges (module docs). Vertices that share a position (a uv
/// seam) pool their edges, so both sides get one fit.
fn fit_shapes(
    positions: &[DVec3],
    normals: &[DVec3],
    pu: &[DVec3],
    w: &[f64],
    triangles: &[[u32; 3]],
) -> Vec<[f64; 3]> {
    let n = positions.len();
    let (group, edges) = group_edges(positions, normals, triangles);
    // Vertices of one group share the position, the normal and the edges:
    // those with the same `P_u` and handedness (every pooled side of a
    // seam, every primitive reusing one accessor) get one fit, so a group
    // of `k` copies costs its edges once, not `k` times. A group of more
    // than `EXACT_FRAMES` frames (a pole or fan apex whose copies differ
    // in uv) sums its edges' second moments once and fits each frame from
    // them: the same least squares, linear in its edges and frames.
    const EXACT_FRAMES: usize = 8;
    let frame = |i: usize| [pu[i].x, pu[i].y, pu[i].z, w[i]].map(f64::to_bits);
    let mut frames: std::collections::HashSet<(usize, [u64; 4])> = Default::default();
    let mut frame_count = vec![0_usize; n];
    for i in 0..n {
        if frames.insert((group[i], frame(i))) {
            frame_count[group[i]] += 1;
        }
    }
    let mut moments: std::collections::HashMap<usize, (DMat3, DMat3)> = Default::default();
    let mut fits: std::collections::HashMap<(usize, [u64; 4]), [f64; 3]> = Default::default();
    (0..n)
        .map(|i| {
            let g = group[i];
            *fits.entry((g, frame(i))).or_insert_with(|| {
                if frame_count[g] <= EXACT_FRAMES {
                    return fit_shape(i, g, positions, normals, pu, w, &edges);
                }
                let (e, c) = *moments
                    .entry(g)
                    .or_insert_with(|| edge_moments(i, positions, normals, &edges[g]));
                fit_from_moments(normals[i], pu[i], w[i], &e, &c)
            })
        })
        .collect()
}

/// Over vertex `i`'s edges to `ends`: `(sum e e^T, sum e dn^T)`, `e` each
/// edge and `dn` its normals' difference (see [`fit_from_moments`]).
fn edge_moments(
    i: usize,
    positions: &[DVec3],
    normals: &[DVec3],
    ends: &[usize],
) -> (DMat3, DMat3) {
    let outer = |a: DVec3, b: DVec3| DMat3::from_cols(a * b.x, a * b.y, a * b.z);
    ends.iter().fold((DMat3::ZERO, DMat3::ZERO), |(e, c), &j| {
        let d = positions[j] - positions[i];
        let dn = normals[j] - normals[i];
        (e + outer(d, d), c + outer(d, dn))
    })
}

/// [`fit_shape`]'s normal equations from the edges' moments `e` and `c`
/// ([`edge_moments`]): each sum over the edges is a bilinear form of the
/// frame, `sum (e.t)(e.b) = t . (E b)`, `sum (e.t)(dn.b) = t . (C b)`.
fn fit_from_moments(nn: DVec3, pu: DVec3, w: f64, e: &DMat3, c: &DMat3) -> [f64; 3] {
    let Some(t) = (pu - nn * nn.dot(pu)).try_normalize() else {
        return [0.0; 3];
    };
    let b = w * nn.cross(t);
    let (aa, ab, bb) = (t.dot(*e * t), t.dot(*e * b), b.dot(*e * b));
    let m = [[aa, ab, 0.0], [ab, aa + bb, ab], [0.0, ab, bb]];
    let r = [t.dot(*c * t), b.dot(*c * t) + t.dot(*c * b), b.dot(*c * b)];
    solve3(m, r).unwrap_or([0.0; 3])
}

/// Each vertex's weld group ([`weld_groups`]) and, at each group's
/// representative, the far ends of every edge of the group's vertices.
fn group_edges(
    positions: &[DVec3],
    normals: &[DVec3],
    triangles: &[[u32; 3]],
) -> (Vec<usize>, Vec<Vec<usize>>) {
    let group = weld_groups(positions, normals);
    let mut edges: Vec<Vec<usize>> = vec![Vec::new(); positions.len()];
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
            edges[group[a]].push(b);
            edges[group[b]].push(a);
        }
    }
    (group, edges)
}

/// Vertex `i`'s shape operator from the edges of its group `g`.
fn fit_shape(
    i: usize,
    g: usize,
    positions: &[DVec3],
    normals: &[DVec3],
    pu: &[DVec3],
    w: &[f64],
    edges: &[Vec<usize>],
) -> [f64; 3] {
    let nn = normals[i];
    let Some(t) = (pu[i] - nn * nn.dot(pu[i])).try_normalize() else {
        return [0.0; 3];
    };
    let b = w[i] * nn.cross(t);
    // Normal equations of k1 a + k2 b = c, k2 a + k3 b = d.
    let mut m = [[0.0_f64; 3]; 3];
    let mut r = [0.0_f64; 3];
    for &j in &edges[g] {
        let e = positions[j] - positions[i];
        let dn = normals[j] - nn;
        let (ea, eb) = (e.dot(t), e.dot(b));
        let (c, d) = (dn.dot(t), dn.dot(b));
        for (row, rhs) in [([ea, eb, 0.0], c), ([0.0, ea, eb], d)] {
            for p in 0..3 {
                for q in 0..3 {
                    m[p][q] += row[p] * row[q];
                }
                r[p] += row[p] * rhs;
            }
        }
    }
    solve3(m, r).unwrap_or([0.0; 3])
}

/// Each vertex's representative: the first vertex with exactly its
/// position and normal.
fn weld_groups(positions: &[DVec3], normals: &[DVec3]) -> Vec<usize> {
    let mut weld: std::collections::HashMap<[u64; 6], usize> = std::collections::HashMap::new();
    let key = |i: usize| {
        let (p, q) = (positions[i], normals[i]);
        [p.x, p.y, p.z, q.x, q.y, q.z].map(f64::to_bits)
    };
    (0..positions.len())
        .map(|i| *weld.entry(key(i)).or_insert(i))
        .collect()
}

/// An upper bound on MikkTSpace's quadratic work on `g`, in the C
/// original's terms: over the corners as MikkTSpace sees them (f32
/// position, normal and uv; `-0` is `0`), the squared count of corners at
/// each welded vertex (its sub-groups compare every pair of a vertex's
/// triangles), each position's corners times its distinct vertices (its
/// weld compares a corner with those before it at the same position), and
/// the squared count of triangles on each welded edge (its pairing scans
/// them). A mesh of ordinary valence gives about ten a corner.
fn mikktspace_pairs(g: &Mikk) -> u64 {
    use std::collections::HashMap;
    let bits = |x: f32| (x + 0.0).to_bits();
    let mut welded: HashMap<[u32; 8], u32> = HashMap::new();
    let mut corners: Vec<u64> = Vec::new();
    let mut at_position: HashMap<[u32; 3], (u64, u64)> = HashMap::new();
    let mut edges: HashMap<(u32, u32), u64> = HashMap::new();
    for t in g.triangles {
        let ids = t.map(|i| {
            let i = i as usize;
            let p = g.positions[i].as_vec3().to_array().map(bits);
            let [nx, ny, nz] = g.normals[i].as_vec3().to_array().map(bits);
            let [u, v] = g.uvs[i].as_vec2().to_array().map(bits);
            let key = [p[0], p[1], p[2], nx, ny, nz, u, v];
            let next = welded.len() as u32;
            let id = *welded.entry(key).or_insert(next);
            let here = at_position.entry(p).or_default();
            here.0 += 1;
            if id == next {
                corners.push(0);
                here.1 += 1;
            }
            corners[id as usize] += 1;
            id
        });
        for k in 0..3 {
            let (a, b) = (ids[k], ids[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let square = |k: &u64| k.saturating_mul(*k);
    let vertices: u64 = corners.iter().map(square).sum();
    let weld: u64 = at_position
        .values()
        .map(|(c, d)| c.saturating_mul(*d))
        .sum();
    let pairing: u64 = edges.values().map(square).sum();
    vertices.saturating_add(weld).saturating_add(pairing)
}

/// The most [`mikktspace_pairs`] MikkTSpace is run on for `g`:
/// [`MIKKTSPACE_PAIRS_PER_CORNER`] a corner, at least
/// [`MIKKTSPACE_MIN_PAIRS`].
fn mikktspace_allowed(g: &Mikk) -> u64 {
    (3 * g.triangles.len() as u64)
        .saturating_mul(MIKKTSPACE_PAIRS_PER_CORNER)
        .max(MIKKTSPACE_MIN_PAIRS)
}

/// `m x = r` by Cramer's rule; `None` when `m` is singular.
fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |a: [[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    let scale = m.iter().flatten().map(|x| x.abs()).fold(0.0, f64::max);
    if d.is_nan() || d.abs() <= 1e-12 * scale * scale * scale {
        return None;
    }
    let mut out = [0.0; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let mut a = m;
        for row in 0..3 {
            a[row][c] = r[row];
        }
        *o = det(a) / d;
    }
    Some(out)
}

/// The mesh as MikkTSpace sees it.
struct Mikk<'a> {
    positions: &'a [DVec3],
    normals: &'a [DVec3],
    uvs: &'a [DVec2],
    triangles: &'a [[u32; 3]],
    out: Vec<DVec3>,
}

impl Mikk<'_> {
    fn index(&self, face: usize, vert: usize) -> usize {
        self.triangles[face][vert] as usize
    }
}

impl bevy_mikktspace::Geometry for Mikk<'_> {
    fn num_faces(&self) -> usize {
        self.triangles.len()
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.positions[self.index(face, vert)].as_vec3().to_array()
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.normals[self.index(face, vert)].as_vec3().to_array()
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        self.uvs[self.index(face, vert)].as_vec2().to_array()
    }
    fn set_tangent(
        &mut self,
        tangent: Option<bevy_mikktspace::TangentSpace>,
        face: usize,
        vert: usize,
    ) {
        // A vertex MikkTSpace leaves out keeps zero: its uv Jacobian stands in.
        if let Some(t) = tangent {
            let i = self.index(face, vert);
            self.out[i] = DVec3::from(t.tangent().map(f64::from));
        }
    }
}

/// Triangles by uv cell, to find the triangle under a uv (`MeshBase::locate`),
/// and each triangle's uv chart (`MeshBase::chart_at`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UvGrid {
    lo: DVec2,
    /// Cells per uv unit along u and v.
    per_uv: DVec2,
    size: [usize; 2],
    cells: Vec<Vec<u32>>,
    /// Per triangle, its uv chart: triangles joined by an edge whose two
    /// ends have the same uvs on both sides share one (a uv seam splits
    /// them), numbered by their lowest triangle.
    charts: Vec<u32>,
}

/// The uv chart of each triangle (see [`UvGrid::charts`]): a union-find
/// over the edges keyed by their endpoints' uv bits.
fn uv_charts(uvs: &[DVec2], triangles: &[[u32; 3]]) -> Vec<u32> {
    fn root(parent: &mut [u32], mut k: u32) -> u32 {
        while parent[k as usize] != k {
            let up = parent[parent[k as usize] as usize];
            parent[k as usize] = up;
            k = up;
        }
        k
    }
    let mut parent: Vec<u32> = (0..triangles.len() as u32).collect();
    let mut edges: std::collections::HashMap<[u64; 4], u32> = Default::default();
    for (k, t) in triangles.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (uvs[t[e] as usize], uvs[t[(e + 1) % 3] as usize]);
            let (a, b) = (
                [a.x.to_bits(), a.y.to_bits()],
                [b.x.to_bits(), b.y.to_bits()],
            );
            let key = if a <= b {
                [a[0], a[1], b[0], b[1]]
            } else {
                [b[0], b[1], a[0], a[1]]
            };
            match edges.get(&key) {
                Some(&other) => {
                    let (x, y) = (root(&mut parent, other), root(&mut parent, k as u32));
                    parent[x.max(y) as usize] = x.min(y);
                }
                None => {
                    edges.insert(key, k as u32);
                }
            }
        }
    }
    (0..triangles.len() as u32)
        .map(|k| root(&mut parent, k))
        .collect()
}

impl UvGrid {
    /// About `sqrt(triangles)` cells a side; halved while the cells would
    /// hold more than [`UvGrid::MAX_ENTRIES_PER_TRIANGLE`] entries a
    /// triangle, which only overlapping uv charts reach (400 primitives
    /// reusing one accessor put every triangle's uv box over 400 times the
    /// cells a chart's share would be).
    fn build(uvs: &[DVec2], triangles: &[[u32; 3]]) -> UvGrid {
        let lo = uvs.iter().fold(DVec2::INFINITY, |a, &b| a.min(b));
        let hi = uvs.iter().fold(DVec2::NEG_INFINITY, |a, &b| a.max(b));
        let span = (hi - lo).max(DVec2::splat(1e-300));
        // Each triangle's cell ranges at `side` cells a side.
        let ranges = |side: usize| {
            let per_uv = DVec2::splat(side as f64) / span;
            let cell = move |x: f64| (x.max(0.0) as usize).min(side - 1);
            triangles.iter().map(move |t| {
                let [a, b, c] = t.map(|i| uvs[i as usize]);
                let (tl, th) = (
                    (a.min(b).min(c) - lo) * per_uv,
                    (a.max(b).max(c) - lo) * per_uv,
                );
                (cell(tl.x)..=cell(th.x), cell(tl.y)..=cell(th.y))
            })
        };
        let mut side = ((triangles.len() as f64).sqrt().ceil() as usize).clamp(1, 1024);
        let limit = (triangles.len() as u64).saturating_mul(Self::MAX_ENTRIES_PER_TRIANGLE);
        while side > 1
            && ranges(side)
                .map(|(i, j)| i.count() as u64 * j.count() as u64)
                .sum::<u64>()
                > limit
        {
            side /= 2;
        }
        let mut cells = vec![Vec::new(); side * side];
        for (k, (is, js)) in ranges(side).enumerate() {
            for j in js {
                for i in is.clone() {
                    cells[j * side + i].push(k as u32);
                }
            }
        }
        UvGrid {
            lo,
            per_uv: DVec2::splat(side as f64) / span,
            size: [side, side],
            cells,
            charts: uv_charts(uvs, triangles),
        }
    }

    /// The most cell entries a triangle averages (a chart's triangles
    /// average about 4).
    const MAX_ENTRIES_PER_TRIANGLE: u64 = 32;
}

impl MeshBase {
    /// The triangle whose uv triangle holds `uv`, with `uv`'s barycentric
    /// weights of its three corners; `None` outside every triangle (the uv
    /// layout's gaps). Where uv charts overlap (a mirrored layout) the
    /// first triangle found wins.
    pub fn locate(&self, uv: DVec2) -> Option<(usize, [f64; 3])> {
        let g = &self.uv_grid;
        let c = (uv - g.lo) * g.per_uv;
        if !(c.x >= -1e-9 && c.y >= -1e-9) {
            return None;
        }
        let (i, j) = (c.x as usize, c.y as usize);
        let (i, j) = (i.min(g.size[0] - 1), j.min(g.size[1] - 1));
        if c.x > g.size[0] as f64 + 1e-9 || c.y > g.size[1] as f64 + 1e-9 {
            return None;
        }
        let mut best: Option<(usize, [f64; 3], f64)> = None;
        for &k in &g.cells[j * g.size[0] + i] {
            let t = self.triangles[k as usize];
            let [a, b, cc] = t.map(|i| self.uvs[i as usize]);
            let (d1, d2, d) = (b - a, cc - a, uv - a);
            let det = d1.x * d2.y - d1.y * d2.x;
            if det == 0.0 {
                continue;
            }
            let b1 = (d.x * d2.y - d.y * d2.x) / det;
            let b2 = (d1.x * d.y - d1.y * d.x) / det;
            let w = [1.0 - b1 - b2, b1, b2];
            let worst = w.iter().fold(0.0_f64, |m, &x| m.min(x));
            if best.is_none_or(|(_, _, m)| worst > m) {
                best = Some((k as usize, w, worst));
            }
        }
        best.filter(|b| b.2 >= -1e-9).map(|(k, w, _)| (k, w))
    }

    /// The uv chart under `uv` (the uv grid's chart of the triangle
    /// [`MeshBase::locate`] finds); `None` outside every triangle.
    pub fn chart_at(&self, uv: DVec2) -> Option<u32> {
        self.locate(uv).map(|(k, _)| self.uv_grid.charts[k])
    }

    /// The number of uv charts.
    pub fn chart_count(&self) -> usize {
        let mut roots: Vec<u32> = self.uv_grid.charts.clone();
        roots.sort_unstable();
        roots.dedup();
        roots.len()
    }

    /// The base surface at barycentric `w` of triangle `k`: position, unit
    /// normal, `P_u`, `P_v` and shape interpolated, the handedness of its
    /// first corner.
    pub fn point(&self, k: usize, w: [f64; 3]) -> crate::scene::point::SurfacePoint {
        let t = self.triangles[k].map(|i| i as usize);
        let mix = |f: &dyn Fn(usize) -> DVec3| w[0] * f(t[0]) + w[1] * f(t[1]) + w[2] * f(t[2]);
        let n = mix(&|i| self.normals[i]);
        let shape = mix(&|i| DVec3::from(self.shape[i]));
        crate::scene::point::SurfacePoint {
            p: mix(&|i| self.positions[i]),
            n: n.try_normalize().unwrap_or(self.normals[t[0]]),
            pu: mix(&|i| self.pu[i]),
            pv: mix(&|i| self.pv[i]),
            w: self.w[t[0]],
            shape: shape.to_array(),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The exported unit sphere (`assets/gltf/sphere.gltf`).
    pub(crate) fn sphere() -> MeshBase {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf/sphere.gltf");
        MeshBase::import(&file, "sphere").unwrap()
    }

    /// Vertices off the poles: |latitude| below 60 degrees.
    pub(crate) fn mid_latitudes(b: &MeshBase) -> Vec<usize> {
        (0..b.positions.len())
            .filter(|&i| b.positions[i].y.abs() < 60f64.to_radians().sin())
            .collect()
    }

    #[test]
    fn curvature_of_a_tessellated_sphere_is_one_over_r() {
        let b = sphere();
        let mut worst = 0.0_f64;
        for i in mid_latitudes(&b) {
            let [k_tt, k_tb, k_bb] = b.shape[i];
            worst = worst
                .max((k_tt - 1.0).abs())
                .max(k_tb.abs())
                .max((k_bb - 1.0).abs());
        }
        assert!(worst < 1e-4, "shape off 1/r by {worst:e}");
        // The range covers 0, as the analytic bases' does.
        let (lo, hi) = b.curvature_range();
        assert!(lo == 0.0 && (hi - 1.0).abs() < 0.01, "{lo} {hi}");
    }

    #[test]
    fn the_box_names_its_height_map_in_its_extras() {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf/rounded-box.gltf");
        let b = MeshBase::import(&file, "rounded-box").unwrap();
        // Six faces, each its own uv chart (the atlas splits at the edges).
        assert_eq!(b.chart_count(), 6);
        let height = b.textures.height.as_ref().unwrap();
        assert_eq!(
            height.file.as_deref(),
            Some(Path::new("rounded-box-height.png"))
        );
        assert_eq!(height.origin(), "the glTF's extras.asperity_height");
        assert_eq!(b.triangles.len(), 6 * 16 * 16 * 2);
        // Its one node has no transform: the world matrix is the identity
        // exactly, so the placement leaves the mesh bit for bit.
        assert_eq!(b.node, Some(("rounded-box".to_string(), DMat4::IDENTITY)));
        // Every uv lies under a triangle the locator finds.
        for (i, &uv) in b.uvs.iter().enumerate() {
            let (k, w) = b.locate(uv).unwrap_or_else(|| panic!("vertex {i}"));
            let p = b.point(k, w).p;
            assert!((p - b.positions[i]).length() < 1e-9, "vertex {i}");
        }
    }

    /// A unit disc at `y = 0` as a non-indexed fan of `segments` triangles
    /// (the apex repeats once a triangle), uv `(0.5 + x / 2, 0.5 - z / 2)`.
    fn fan(segments: usize) -> Result<MeshBase, String> {
        let rim = |k: usize| {
            let a = std::f64::consts::TAU * (k % segments) as f64 / segments as f64;
            [a.cos() as f32, 0.0, a.sin() as f32]
        };
        let mut positions = Vec::new();
        for k in 0..segments {
            positions.extend([[0.0; 3], rim(k + 1), rim(k)]);
        }
        let uvs: Vec<[f32; 2]> = positions
            .iter()
            .map(|p| [0.5 + p[0] / 2.0, 0.5 + p[2] / 2.0])
            .collect();
        let normals = vec![[0.0, 1.0, 0.0]; positions.len()];
        let indices: Vec<u32> = (0..positions.len() as u32).collect();
        let mut b = Builder::default();
        b.add(&positions, &uvs, Some(normals), None, &indices);
        b.finish(Path::new("fan.gltf"), "fan")
    }

    #[test]
    fn a_fan_too_deep_for_mikktspace_gets_the_uv_jacobians_frame_in_linear_time() {
        let small = fan(64).unwrap();
        assert_eq!(small.tangents, TangentSource::Mikktspace);
        let start = std::time::Instant::now();
        let big = fan(32768).unwrap();
        let seconds = start.elapsed().as_secs_f64();
        assert_eq!(big.tangents, TangentSource::UvJacobian);
        // uv = (0.5 + x / 2, 0.5 - z / 2): P_u = (2, 0, 0), P_v = (0, 0, -2)
        // at every vertex, flat, right-handed, whichever frame source; to
        // the f32 rounding of the uvs, which on the big fan's thin triangles
        // (a rim chord of 2e-4) is a part in 1e4.
        for (b, tolerance) in [(&small, 1e-5), (&big, 1e-2)] {
            let mut worst = 0.0_f64;
            for i in 0..b.positions.len() {
                worst = worst
                    .max((b.pu[i] - DVec3::new(2.0, 0.0, 0.0)).length())
                    .max((b.pv[i] - DVec3::new(0.0, 0.0, -2.0)).length());
                assert_eq!(b.w[i], 1.0);
                assert_eq!(b.shape[i], [0.0; 3], "{i}");
            }
            assert!(
                worst < tolerance,
                "{} vertices: off by {worst:e}",
                b.positions.len()
            );
        }
        eprintln!("fan of 32768 segments finished in {seconds:.2} s");
    }

    #[test]
    fn the_moment_fit_equals_the_per_edge_fit() {
        let b = sphere();
        let (group, edges) = group_edges(&b.positions, &b.normals, &b.triangles);
        let mut worst = 0.0_f64;
        for (i, &g) in group.iter().enumerate() {
            let exact = fit_shape(i, g, &b.positions, &b.normals, &b.pu, &b.w, &edges);
            let (e, c) = edge_moments(i, &b.positions, &b.normals, &edges[g]);
            let fit = fit_from_moments(b.normals[i], b.pu[i], b.w[i], &e, &c);
            for k in 0..3 {
                worst = worst.max((fit[k] - exact[k]).abs());
            }
        }
        assert!(worst < 1e-9, "{worst:e}");
    }

    #[test]
    fn ordinary_meshes_are_well_inside_mikktspaces_bound() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf");
        let rounded_box = MeshBase::import(&dir.join("rounded-box.gltf"), "rounded-box").unwrap();
        let pairs = |b: &MeshBase| {
            let g = Mikk {
                positions: &b.positions,
                normals: &b.normals,
                uvs: &b.uvs,
                triangles: &b.triangles,
                out: Vec::new(),
            };
            (mikktspace_pairs(&g), 3 * b.triangles.len() as u64)
        };
        // Shipped meshes: a few pairs a corner, far under the 64 allowed.
        for b in [sphere(), rounded_box] {
            let (pairs, corners) = pairs(&b);
            assert!(
                pairs < 16 * corners,
                "{}: {pairs} pairs, {corners} corners",
                b.mesh
            );
            assert_eq!(b.tangents, TangentSource::Mikktspace, "{}", b.mesh);
        }
        // A small hub is over 64 a corner but under the floor.
        let (hub, corners) = pairs(&fan(64).unwrap());
        assert!(hub > 16 * corners && hub < MIKKTSPACE_MIN_PAIRS, "{hub}");
    }
}
