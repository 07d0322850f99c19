//! The per-point values the scene modules share: [`SurfacePoint`], a base
//! surface and its derivatives at one uv in f64, and [`Vertex`], the f32
//! form a mesh hands the GPU. A leaf: it names no other scene module.

use glam::DVec3;

/// The base surface and its first and second derivatives at one uv.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Position in object space.
    pub p: DVec3,
    /// Unit outward normal.
    pub n: DVec3,
    /// Unnormalised `dP/du`, world units per uv unit.
    pub pu: DVec3,
    /// Unnormalised `dP/dv`, world units per uv unit.
    pub pv: DVec3,
    /// Handedness: `B = w * cross(n, T)`.
    pub w: f64,
    /// Second fundamental form `(k_TT, k_TB, k_BB)` in the `(T, B)` basis,
    /// positive for convex (see the module docs).
    pub shape: [f64; 3],
}

impl SurfacePoint {
    /// `T = normalize(pu)`; undefined where `pu` vanishes (the sphere's poles).
    pub fn tangent(&self) -> DVec3 {
        self.pu.normalize()
    }

    /// `B = w * cross(n, T)`, the unit direction of +v orthogonal to `T`.
    pub fn bitangent(&self) -> DVec3 {
        self.w * self.n.cross(self.tangent())
    }

    /// The normal curvature along the unit tangent `a T + b B`
    /// (positive where the surface bends away from its outward normal).
    pub fn normal_curvature(&self, a: f64, b: f64) -> f64 {
        let [k_tt, k_tb, k_bb] = self.shape;
        a * a * k_tt + 2.0 * a * b * k_tb + b * b * k_bb
    }
}

/// One mesh vertex: everything the techniques read per vertex, all f32.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vertex {
    /// Object-space position.
    pub position: [f32; 3],
    /// Unit outward normal.
    pub normal: [f32; 3],
    /// Unnormalised `dP/du` (world units per uv unit).
    pub pu: [f32; 3],
    /// Unnormalised `dP/dv` (world units per uv unit).
    pub pv: [f32; 3],
    /// Handedness: `B = w * cross(n, normalize(pu))`.
    pub w: f32,
    /// Unwrapped uv (1.0 on the far side of a seam).
    pub uv: [f32; 2],
    /// Second fundamental form `(k_TT, k_TB, k_BB)`, positive for convex.
    pub shape: [f32; 3],
}

/// One vertex input attribute: `components` consecutive f32 at `offset`,
/// bound to shader `location` (so `gpu/` can build the Vulkan description).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VertexAttribute {
    /// Shader input location (0..=6 for [`Vertex::ATTRIBUTES`]).
    pub location: u32,
    /// Byte offset within a [`Vertex`].
    pub offset: u32,
    /// Number of f32 components, 1..=4.
    pub components: u32,
}

const fn attribute(location: u32, offset: usize, components: u32) -> VertexAttribute {
    VertexAttribute {
        location,
        offset: offset as u32,
        components,
    }
}

impl Vertex {
    /// Bytes between consecutive vertices.
    pub const STRIDE: u32 = size_of::<Vertex>() as u32;
    /// Shader locations 0..=6 in field order.
    pub const ATTRIBUTES: [VertexAttribute; 7] = [
        attribute(0, std::mem::offset_of!(Vertex, position), 3),
        attribute(1, std::mem::offset_of!(Vertex, normal), 3),
        attribute(2, std::mem::offset_of!(Vertex, pu), 3),
        attribute(3, std::mem::offset_of!(Vertex, pv), 3),
        attribute(4, std::mem::offset_of!(Vertex, w), 1),
        attribute(5, std::mem::offset_of!(Vertex, uv), 2),
        attribute(6, std::mem::offset_of!(Vertex, shape), 3),
    ];
}
