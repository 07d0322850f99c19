//! Tessellation of a [`BaseSurface`] into an indexed triangle mesh, and the
//! chord error of that mesh against the analytic surface.
//!
//! # Layout
//! A density `(nu, nv)` is a grid of `nu x nv` uv quads over
//! [`BaseSurface::uv_bounds`], two triangles each, on `(nu + 1) x (nv + 1)`
//! vertices stored row by row (`index = j (nu + 1) + i`, `i` along u). Vertex
//! data is in **object space**; the renderer applies the transform.
//!
//! # Seams
//! Where the surface is closed in u (and the torus in v), the last column
//! (row) duplicates the first with the *unwrapped* uv (`u = 1`), so texture
//! lookups do not run backwards across the seam, but it is evaluated at the
//! canonical uv (`u = 0`): positions, normals, frames and shapes are
//! bit-identical on both sides and the seam cannot crack.
//!
//! # Sphere poles
//! The pole rows collapse to one point with `pu = 0`, so `T` has no value
//! there; those vertices carry the exact pole position and normal but the
//! frame (`pu`, `pv`, `w`, `shape`) of the same meridian a distance
//! [`POLE_FRAME_DV`] in v away, which is the limit of `T` along that meridian
//! and keeps every value finite and normalisable in f32. Half the pole quads'
//! triangles have zero area; they are kept because a tessellation stage,
//! evaluating `P` at interpolated uv, still covers real surface with them.
//! Shipped scenes keep the poles out of view.
//!
//! # Winding
//! Front faces are counter-clockwise seen from outside (looking against the
//! outward normal) in the right-handed, y-up object space. The pipeline
//! assumes a Vulkan projection that flips y exactly once (negative `[1][1]`
//! in the projection, or a negative-height viewport), so that view-space up
//! is framebuffer up: the picture is not mirrored and outside faces are
//! `VK_FRONT_FACE_COUNTER_CLOCKWISE`. With no y flip (a GL projection as is)
//! the image is mirrored and they would be `CLOCKWISE`. The mirrored plane
//! reverses its index order, so the rule holds whatever the handedness.

use glam::{DVec2, DVec3};
use thiserror::Error;

use super::gltf::MeshBase;
use super::point::SurfacePoint;
pub use super::point::{Vertex, VertexAttribute};
use super::surface::{BaseSurface, SurfaceError};
use crate::surface::tess_bound::PatchGrid;

/// Most quads along either side of the grid.
pub const MAX_QUADS_PER_SIDE: u32 = 4096;
/// Most triangles in one mesh (16 Mi), well past any shipped scene.
pub const MAX_TRIANGLES: u64 = 1 << 24;
/// The finest level [`Mesh::adaptive`] cuts a cell into (a power of two).
pub const ADAPTIVE_MAX_LEVEL: u32 = 64;
/// The v offset from a sphere pole at which the pole vertices' frame is taken.
pub const POLE_FRAME_DV: f64 = 1e-4;

/// Why a surface could not be tessellated at the asked density.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MeshError {
    /// The surface's parameters are invalid.
    #[error(transparent)]
    Surface(#[from] SurfaceError),
    /// Fewer quads than the surface needs to close into a solid.
    #[error("density {nu}x{nv} is too coarse for this surface: at least {min_u}x{min_v} quads")]
    TooCoarse {
        /// Quads asked for along u.
        nu: u32,
        /// Quads asked for along v.
        nv: u32,
        /// The fewest quads along u the surface needs.
        min_u: u32,
        /// The fewest quads along v the surface needs.
        min_v: u32,
    },
    /// [`Mesh::adaptive`]'s levels: one power of two up to
    /// [`ADAPTIVE_MAX_LEVEL`] per cell.
    #[error("{got} cell levels for {cells} cells; each must be a power of two up to 64")]
    BadLevels {
        /// Cells of the grid.
        cells: u64,
        /// Levels given.
        got: u64,
    },
    /// A glTF surface whose file has not been imported (a scene desc used
    /// without loading it).
    #[error("the glTF mesh has not been imported: load the scene through SceneDesc::load")]
    NotImported,
    /// More than [`MAX_QUADS_PER_SIDE`] or [`MAX_TRIANGLES`].
    #[error(
        "density {nu}x{nv} would make {triangles} triangles; the limits are \
         {side} quads per side and {limit} triangles",
        side = MAX_QUADS_PER_SIDE,
        limit = MAX_TRIANGLES
    )]
    TooDense {
        /// Quads asked for along u.
        nu: u32,
        /// Quads asked for along v.
        nv: u32,
        /// Triangles that density would make (`2 nu nv`).
        triangles: u64,
    },
}

/// An indexed triangle list (u32 indices, counter-clockwise seen from outside).
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Vertices, [`Vertex::STRIDE`] bytes each when uploaded.
    pub vertices: Vec<Vertex>,
    /// Triangle indices into `vertices`, three per triangle.
    pub indices: Vec<u32>,
}

/// The quad grid shared by [`Mesh::tessellate`] and [`chord_error`], so the
/// error is measured on exactly the topology that ships.
struct Grid<'a> {
    surface: &'a BaseSurface,
    nu: u32,
    nv: u32,
    lo: DVec2,
    hi: DVec2,
    /// Explicit grid lines (the quad domain's aligned grid); `None`: regular.
    lines: Option<PatchGrid>,
}

impl<'a> Grid<'a> {
    fn new(surface: &'a BaseSurface, nu: u32, nv: u32) -> Result<Self, MeshError> {
        surface.validate()?;
        let min_u = if surface.closed_u() { 3 } else { 1 };
        let min_v = match surface {
            BaseSurface::Torus { .. } => 3,
            BaseSurface::Sphere { .. } => 2,
            _ => 1,
        };
        if nu < min_u || nv < min_v {
            return Err(MeshError::TooCoarse {
                nu,
                nv,
                min_u,
                min_v,
            });
        }
        let triangles = 2 * u64::from(nu) * u64::from(nv);
        if nu > MAX_QUADS_PER_SIDE || nv > MAX_QUADS_PER_SIDE || triangles > MAX_TRIANGLES {
            return Err(MeshError::TooDense { nu, nv, triangles });
        }
        let (lo, hi) = surface.uv_bounds();
        Ok(Grid {
            surface,
            nu,
            nv,
            lo: DVec2::from(lo),
            hi: DVec2::from(hi),
            lines: None,
        })
    }

    /// The unwrapped uv of grid vertex `(i, j)`.
    fn uv(&self, i: u32, j: u32) -> DVec2 {
        if let Some(g) = &self.lines {
            return DVec2::new(g.line(0, i), g.line(1, j));
        }
        let f = DVec2::new(
            f64::from(i) / f64::from(self.nu),
            f64::from(j) / f64::from(self.nv),
        );
        self.lo + (self.hi - self.lo) * f
    }

    /// The uv the surface is evaluated at for vertex `(i, j)`: the seam's far
    /// side folds back onto the canonical first column (row).
    fn eval_uv(&self, i: u32, j: u32) -> DVec2 {
        let mut uv = self.uv(i, j);
        if i == self.nu && self.surface.closed_u() {
            uv.x = self.lo.x;
        }
        if j == self.nv && self.surface.closed_v() {
            uv.y = self.lo.y;
        }
        uv
    }

    /// Grid corners of the two triangles of quad `(i, j)`, each listed
    /// counter-clockwise seen from outside: with `w = +1`, (pu, pv, n) is
    /// right-handed so uv order is CCW; with `w = -1` the order reverses.
    fn quad_triangles(&self, i: u32, j: u32) -> [[(u32, u32); 3]; 2] {
        let (a, b, c, d) = ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1));
        if self.surface.handedness() > 0.0 {
            [[a, b, c], [a, c, d]]
        } else {
            [[a, c, b], [a, d, c]]
        }
    }
}

fn f32x3(v: DVec3) -> [f32; 3] {
    v.as_vec3().to_array()
}

/// A vertex at `p` with normal `n`, the frame (P_u, P_v, w, shape) of
/// `frame` and unwrapped `uv`.
fn vertex(p: DVec3, n: DVec3, frame: &SurfacePoint, uv: DVec2) -> Vertex {
    Vertex {
        position: f32x3(p),
        normal: f32x3(n),
        pu: f32x3(frame.pu),
        pv: f32x3(frame.pv),
        w: frame.w as f32,
        uv: uv.as_vec2().to_array(),
        shape: frame.shape.map(|k| k as f32),
    }
}

/// One [`Mesh::adaptive`] build: the grid and its cells' levels, and the
/// mesh so far, whose lattice vertices are keyed by their integer point on
/// the finest lattice ([`ADAPTIVE_MAX_LEVEL`] points per cell side).
struct Adaptive<'a> {
    grid: Grid<'a>,
    levels: &'a [u32],
    /// Points of the finest lattice along u and along v.
    fine: (u64, u64),
    index: std::collections::HashMap<(u32, u32), u32>,
    mesh: Mesh,
}

/// One cell of an adaptive grid: its corner on the finest lattice, its
/// level, and each side's cut (the finer of its and the neighbour's level).
struct AdaptiveCell {
    x0: u32,
    y0: u32,
    level: u32,
    bottom: u32,
    top: u32,
    left: u32,
    right: u32,
}

impl AdaptiveCell {
    /// The lattice points along edge `p`-`q`: its side's cut where it lies
    /// on a side of the cell, the cell's own level inside.
    fn cut(&self, p: (u32, u32), q: (u32, u32)) -> u32 {
        const F: u32 = ADAPTIVE_MAX_LEVEL;
        if p.1 == q.1 && p.1 == self.y0 {
            self.bottom
        } else if p.1 == q.1 && p.1 == self.y0 + F {
            self.top
        } else if p.0 == q.0 && p.0 == self.x0 {
            self.left
        } else if p.0 == q.0 && p.0 == self.x0 + F {
            self.right
        } else {
            self.level
        }
    }
}

impl<'a> Adaptive<'a> {
    /// Checks the grid, the levels (one power of two up to
    /// [`ADAPTIVE_MAX_LEVEL`] per cell) and the worst-case triangle count.
    fn new(
        surface: &'a BaseSurface,
        nu: u32,
        nv: u32,
        levels: &'a [u32],
    ) -> Result<Self, MeshError> {
        let grid = Grid::new(surface, nu, nv)?;
        const F: u32 = ADAPTIVE_MAX_LEVEL;
        let n = nu as usize * nv as usize;
        if levels.len() != n
            || levels
                .iter()
                .any(|l| !l.is_power_of_two() || *l > ADAPTIVE_MAX_LEVEL)
        {
            return Err(MeshError::BadLevels {
                cells: n as u64,
                got: levels.len() as u64,
            });
        }
        let build = Adaptive {
            grid,
            levels,
            fine: (u64::from(nu) * u64::from(F), u64::from(nv) * u64::from(F)),
            index: std::collections::HashMap::new(),
            mesh: Mesh {
                vertices: Vec::new(),
                indices: Vec::new(),
            },
        };
        let mut triangles = 0u64;
        for j in 0..nv as i64 {
            for i in 0..nu as i64 {
                let l = u64::from(build.level(i, j).unwrap_or(1));
                triangles += 2 * l * l + 8 * u64::from(F);
            }
        }
        if triangles > MAX_TRIANGLES {
            return Err(MeshError::TooDense {
                nu: nu * F,
                nv: nv * F,
                triangles,
            });
        }
        Ok(build)
    }

    /// The level of cell `(i, j)`, wrapped where the surface is closed;
    /// `None` off an open edge.
    fn level(&self, i: i64, j: i64) -> Option<u32> {
        let (surface, nu, nv) = (self.grid.surface, self.grid.nu, self.grid.nv);
        let i = if surface.closed_u() {
            i.rem_euclid(nu as i64)
        } else {
            i
        };
        let j = if surface.closed_v() {
            j.rem_euclid(nv as i64)
        } else {
            j
        };
        (i >= 0 && j >= 0 && i < nu as i64 && j < nv as i64)
            .then(|| self.levels[j as usize * nu as usize + i as usize])
    }

    /// The unwrapped uv of finest-lattice point `(x, y)`.
    fn lattice_uv(&self, x: u32, y: u32) -> DVec2 {
        let f = DVec2::new(x as f64 / self.fine.0 as f64, y as f64 / self.fine.1 as f64);
        self.grid.lo + (self.grid.hi - self.grid.lo) * f
    }

    /// The index of the vertex at lattice point `(x, y)`, added on first
    /// use: evaluated at the canonical uv across a seam, with the pole frame
    /// on a sphere's pole rows.
    fn lattice_vertex(&mut self, x: u32, y: u32) -> u32 {
        if let Some(&k) = self.index.get(&(x, y)) {
            return k;
        }
        let surface = self.grid.surface;
        let uv = self.lattice_uv(x, y);
        let mut canonical = uv;
        if u64::from(x) == self.fine.0 && surface.closed_u() {
            canonical.x = self.grid.lo.x;
        }
        if u64::from(y) == self.fine.1 && surface.closed_v() {
            canonical.y = self.grid.lo.y;
        }
        let p = surface.eval(canonical);
        let pole = matches!(surface, BaseSurface::Sphere { .. })
            && (y == 0 || u64::from(y) == self.fine.1);
        let frame = if pole {
            let v = canonical.y.clamp(POLE_FRAME_DV, 1.0 - POLE_FRAME_DV);
            surface.eval(DVec2::new(canonical.x, v))
        } else {
            p
        };
        let vertices = &mut self.mesh.vertices;
        vertices.push(vertex(p.p, p.n, &frame, uv));
        let k = (vertices.len() - 1) as u32;
        self.index.insert((x, y), k);
        k
    }

    /// Cell `(i, j)`'s corner, level and side cuts.
    fn cell(&self, i: i64, j: i64) -> AdaptiveCell {
        const F: u32 = ADAPTIVE_MAX_LEVEL;
        let l = self.level(i, j).unwrap_or(1);
        // Each side's cut: the finer of this cell's and the neighbour's.
        let side = |di: i64, dj: i64| self.level(i + di, j + dj).map_or(l, |o| o.max(l));
        AdaptiveCell {
            x0: i as u32 * F,
            y0: j as u32 * F,
            level: l,
            bottom: side(0, -1),
            top: side(0, 1),
            left: side(-1, 0),
            right: side(1, 0),
        }
    }

    /// Cell `(i, j)`'s `level x level` quads, two triangles each, wound
    /// counter-clockwise seen from outside (`ccw`: the surface's handedness
    /// is positive).
    fn emit_cell(&mut self, i: i64, j: i64, ccw: bool) {
        let cell = self.cell(i, j);
        let (l, step) = (cell.level, ADAPTIVE_MAX_LEVEL / cell.level);
        for b in 0..l {
            for a in 0..l {
                let c = |da: u32, db: u32| (cell.x0 + (a + da) * step, cell.y0 + (b + db) * step);
                let (p00, p10, p11, p01) = (c(0, 0), c(1, 0), c(1, 1), c(0, 1));
                let tris = if ccw {
                    [[p00, p10, p11], [p00, p11, p01]]
                } else {
                    [[p00, p11, p10], [p00, p01, p11]]
                };
                for t in tris {
                    self.emit_triangle(t, &cell);
                }
            }
        }
    }

    /// Triangle `t` of `cell`: as is where no edge lies on a side cut
    /// finer, else a fan from its centroid (a vertex of its own) over its
    /// corners and the extra lattice points along those edges.
    fn emit_triangle(&mut self, t: [(u32, u32); 3], cell: &AdaptiveCell) {
        let l = cell.level;
        let mut ring: Vec<(u32, u32)> = Vec::with_capacity(3);
        let mut split = false;
        for e in 0..3 {
            let (p, q) = (t[e], t[(e + 1) % 3]);
            ring.push(p);
            let k = cell.cut(p, q) / l;
            if k > 1 {
                split = true;
                for s in 1..k {
                    let lerp = |a: u32, b: u32| {
                        (a as i64 + (b as i64 - a as i64) * s as i64 / k as i64) as u32
                    };
                    ring.push((lerp(p.0, q.0), lerp(p.1, q.1)));
                }
            }
        }
        let ids: Vec<u32> = ring
            .iter()
            .map(|&(x, y)| self.lattice_vertex(x, y))
            .collect();
        if !split {
            self.mesh.indices.extend(ids);
            return;
        }
        let uv = (self.lattice_uv(t[0].0, t[0].1)
            + self.lattice_uv(t[1].0, t[1].1)
            + self.lattice_uv(t[2].0, t[2].1))
            / 3.0;
        let p = self.grid.surface.eval(uv);
        let Mesh { vertices, indices } = &mut self.mesh;
        vertices.push(vertex(p.p, p.n, &p, uv));
        let centre = (vertices.len() - 1) as u32;
        for e in 0..ids.len() {
            indices.extend([ids[e], ids[(e + 1) % ids.len()], centre]);
        }
    }
}

impl Mesh {
    /// The four side walls of a plane's relief slab: quads standing on the
    /// plane's edges from `lo` to `hi` (`lo < hi`) object units along its
    /// normal, each vertex carrying the plane's frame and its edge's uv (a
    /// wall point lies over the edge). Wound counter-clockwise seen from
    /// outside the slab, as the module's front faces (reversed where the
    /// frame is left-handed, whose uv corners run the other way round), so a
    /// pipeline that culls back faces rasterises only the walls facing the
    /// eye. `None` for curved bases, which have no edge.
    pub fn slab_walls(surface: &BaseSurface, lo: f64, hi: f64) -> Option<Mesh> {
        if !matches!(surface, BaseSurface::Plane { .. }) {
            return None;
        }
        let (a, b) = surface.uv_bounds();
        let corners = [[a[0], a[1]], [b[0], a[1]], [b[0], b[1]], [a[0], b[1]]];
        let mut vertices = Vec::with_capacity(16);
        let mut indices = Vec::with_capacity(24);
        for k in 0..4 {
            let base = vertices.len() as u32;
            for (corner, h) in [(k, lo), ((k + 1) % 4, lo), ((k + 1) % 4, hi), (k, hi)] {
                let uv = DVec2::from(corners[corner]);
                let at = surface.eval(uv);
                vertices.push(vertex(at.p + h * at.n, at.n, &at, uv));
            }
            let order = if surface.handedness() > 0.0 {
                [0, 1, 2, 0, 2, 3]
            } else {
                [0, 2, 1, 0, 3, 2]
            };
            indices.extend(order.map(|i| base + i));
        }
        Some(Mesh { vertices, indices })
    }

    /// Tessellates `surface` into `nu x nv` quads (see the module docs for
    /// layout, seams, poles and winding).
    pub fn tessellate(surface: &BaseSurface, nu: u32, nv: u32) -> Result<Mesh, MeshError> {
        if let BaseSurface::Gltf(g) = surface {
            return Mesh::subdivided(g.base.as_deref().ok_or(MeshError::NotImported)?, nu);
        }
        let grid = Grid::new(surface, nu, nv)?;
        let mut mesh = Mesh::grid_vertices(&grid);
        let row = nu + 1;
        mesh.indices.reserve(6 * nu as usize * nv as usize);
        for j in 0..nv {
            for i in 0..nu {
                for tri in grid.quad_triangles(i, j) {
                    mesh.indices.extend(tri.map(|(ci, cj)| cj * row + ci));
                }
            }
        }
        Ok(mesh)
    }

    /// Quad patches for the tessellator's quad domain on `lines` (its
    /// vertices at the grid's lines, seams, poles and winding as
    /// [`Mesh::tessellate`]): four indices a patch, corners
    /// `(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)` (counter-clockwise in
    /// uv), reversed to `(i, j), (i, j + 1), (i + 1, j + 1), (i + 1, j)` where
    /// the surface's frame is left-handed, so the domain's `(u, v)` order
    /// is counter-clockwise seen from outside either way.
    pub fn quad_patches(surface: &BaseSurface, lines: &PatchGrid) -> Result<Mesh, MeshError> {
        if let BaseSurface::Gltf(_) = surface {
            return Err(MeshError::NotImported);
        }
        let mut grid = Grid::new(surface, lines.nu, lines.nv)?;
        grid.lines = Some(*lines);
        let mut mesh = Mesh::grid_vertices(&grid);
        let (nu, nv) = (lines.nu, lines.nv);
        let row = nu + 1;
        let at = |(i, j): (u32, u32)| j * row + i;
        mesh.indices.reserve(4 * nu as usize * nv as usize);
        for j in 0..nv {
            for i in 0..nu {
                let (a, b, c, d) = ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1));
                let corners = if surface.handedness() > 0.0 {
                    [a, b, c, d]
                } else {
                    [a, d, c, b]
                };
                mesh.indices.extend(corners.map(at));
            }
        }
        Ok(mesh)
    }

    /// The `(nu + 1) x (nv + 1)` vertices of `grid`, no indices.
    fn grid_vertices(grid: &Grid) -> Mesh {
        let (surface, nu, nv) = (grid.surface, grid.nu, grid.nv);
        let row = nu + 1;
        let mut vertices = Vec::with_capacity(row as usize * (nv as usize + 1));
        for j in 0..=nv {
            for i in 0..=nu {
                let uv = grid.uv(i, j);
                let canonical = grid.eval_uv(i, j);
                let at = surface.eval(canonical);
                let frame = match surface {
                    BaseSurface::Sphere { .. } if j == 0 || j == nv => {
                        let v = canonical.y.clamp(POLE_FRAME_DV, 1.0 - POLE_FRAME_DV);
                        surface.eval(DVec2::new(canonical.x, v))
                    }
                    _ => at,
                };
                vertices.push(vertex(at.p, at.n, &frame, uv));
            }
        }
        Mesh {
            vertices,
            indices: Vec::new(),
        }
    }

    /// The `nu x nv` grid with cell `(i, j)` cut into `levels[j nu + i]`
    /// quads a side (each a power of two up to [`ADAPTIVE_MAX_LEVEL`]),
    /// crack-free where neighbours differ: a shared edge is cut at the finer
    /// of its two cells' levels, and a triangle of the coarser cell lying on
    /// that edge is replaced by a fan from its centroid over its corners and
    /// the edge's extra points, so no vertex sits on another triangle's edge
    /// (no T-junction). Every lattice point is one vertex, found from its
    /// integer position on the finest lattice (`ADAPTIVE_MAX_LEVEL` points
    /// per cell side), so both sides of an edge index the same vertex.
    /// Seams, poles and winding as [`Mesh::tessellate`].
    pub fn adaptive(
        surface: &BaseSurface,
        nu: u32,
        nv: u32,
        levels: &[u32],
    ) -> Result<Mesh, MeshError> {
        let mut build = Adaptive::new(surface, nu, nv, levels)?;
        let ccw = surface.handedness() > 0.0;
        for j in 0..nv as i64 {
            for i in 0..nu as i64 {
                build.emit_cell(i, j, ccw);
            }
        }
        Ok(build.mesh)
    }

    /// An imported mesh with each triangle cut into `level²` (level 1: the
    /// mesh as imported), the new vertices linear in the corners' position,
    /// uv and frame with the normal renormalised: points of the mesh base
    /// itself. A vertex on an edge is computed from the edge's two corners
    /// in the order of their indices, so both triangles of an edge make it
    /// bit for bit (the displaced mesh cannot crack).
    pub fn subdivided(base: &MeshBase, level: u32) -> Result<Mesh, MeshError> {
        let l = level.max(1);
        let triangles = base.triangles.len() as u64 * u64::from(l) * u64::from(l);
        if l > MAX_QUADS_PER_SIDE || triangles > MAX_TRIANGLES {
            return Err(MeshError::TooDense {
                nu: l,
                nv: l,
                triangles,
            });
        }
        if l == 1 {
            return Ok(Mesh {
                vertices: (0..base.positions.len()).map(|i| base.vertex(i)).collect(),
                indices: base.triangles.iter().flatten().copied().collect(),
            });
        }
        let per = ((l + 1) * (l + 2) / 2) as usize;
        let mut vertices = Vec::with_capacity(base.triangles.len() * per);
        let mut indices = Vec::with_capacity(3 * triangles as usize);
        let lf = f64::from(l);
        for t in &base.triangles {
            let first = vertices.len() as u32;
            // Row a (0..=l) from corner 0, b along it: weights
            // ((l - a - b), a... ) as integers over l.
            let at = |i: u32, j: u32| -> u32 {
                // Index of the vertex with weights (l - i - j, i, j) / l.
                let row_start: u32 = (0..j).map(|r| l + 1 - r).sum();
                first + row_start + i
            };
            for j in 0..=l {
                for i in 0..=(l - j) {
                    let w = [
                        f64::from(l - i - j) / lf,
                        f64::from(i) / lf,
                        f64::from(j) / lf,
                    ];
                    vertices.push(blend(base, *t, w));
                }
            }
            for j in 0..l {
                for i in 0..(l - j) {
                    indices.extend([at(i, j), at(i + 1, j), at(i, j + 1)]);
                    if i + j + 1 < l {
                        indices.extend([at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]);
                    }
                }
            }
        }
        Ok(Mesh { vertices, indices })
    }

    /// Number of triangles (`indices.len() / 3`), degenerate pole ones included.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }
}

/// The vertices and triangles [`Mesh::tessellate`] builds for `surface`
/// at density `[nu, nv]` (for an imported mesh, `nu` is the level of
/// [`Mesh::subdivided`]), computed without building it.
pub fn planned_size(surface: &BaseSurface, [nu, nv]: [u32; 2]) -> (u64, u64) {
    match surface.mesh_base() {
        Some(b) => {
            let (t, l) = (b.triangles.len() as u64, u64::from(nu.max(1)));
            if l == 1 {
                (b.positions.len() as u64, t)
            } else {
                (t * (l + 1) * (l + 2) / 2, t * l * l)
            }
        }
        None => {
            let (nu, nv) = (u64::from(nu), u64::from(nv));
            ((nu + 1) * (nv + 1), 2 * nu * nv)
        }
    }
}

/// The mesh base at barycentric `w` of triangle `t`, summed in the order of
/// the corners' indices (zero weights add nothing), in f64.
fn blend(base: &MeshBase, t: [u32; 3], w: [f64; 3]) -> Vertex {
    let mut order = [(t[0], w[0]), (t[1], w[1]), (t[2], w[2])];
    order.sort_by_key(|&(i, _)| i);
    let sum3 = |f: &dyn Fn(usize) -> DVec3| {
        order
            .iter()
            .fold(DVec3::ZERO, |acc, &(i, x)| acc + x * f(i as usize))
    };
    let uv = order
        .iter()
        .fold(DVec2::ZERO, |acc, &(i, x)| acc + x * base.uvs[i as usize]);
    let n = sum3(&|i| base.normals[i]);
    let n = n
        .try_normalize()
        .unwrap_or(base.normals[order[0].0 as usize]);
    Vertex {
        position: f32x3(sum3(&|i| base.positions[i])),
        normal: f32x3(n),
        pu: f32x3(sum3(&|i| base.pu[i])),
        pv: f32x3(sum3(&|i| base.pv[i])),
        w: base.w[t[0] as usize] as f32,
        uv: uv.as_vec2().to_array(),
        shape: sum3(&|i| DVec3::from(base.shape[i])).as_vec3().to_array(),
    }
}

/// Chord error of a tessellation, in object-space world units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChordError {
    /// Largest distance over all samples.
    pub max: f64,
    /// Root mean square over all samples, every triangle weighing the same
    /// (the same as weighing by uv area, since every triangle has equal uv area).
    pub rms: f64,
}

/// Barycentric sample points per triangle: the three edge midpoints, the
/// centroid and the three points halfway between the centroid and a vertex
/// side (`(4, 1, 1) / 6`). The vertices themselves lie on the surface.
const CHORD_SAMPLES: [[f64; 3]; 7] = [
    [0.5, 0.5, 0.0],
    [0.0, 0.5, 0.5],
    [0.5, 0.0, 0.5],
    [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
    [4.0 / 6.0, 1.0 / 6.0, 1.0 / 6.0],
    [1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0],
    [1.0 / 6.0, 1.0 / 6.0, 4.0 / 6.0],
];

/// How far the `(nu, nv)` mesh strays from the analytic surface.
///
/// At each sample, the distance between the triangle's linear interpolation
/// of its vertex positions and `P` evaluated at the same linearly
/// interpolated (unwrapped) uv, i.e. the error a per-pixel technique riding
/// the polygon makes against a tessellated or analytic base at the uv it
/// sees. Vertex positions are the f64 analytic ones, so the figure is the
/// geometric chord error alone, without the f32 rounding of [`Vertex`]. This
/// is not the distance to the nearest surface point: uv also slides along
/// the surface, so on a sphere it is of the order of the sagitta
/// `r (1 - cos(dtheta / 2))` of the quad's diagonal.
pub fn chord_error(surface: &BaseSurface, nu: u32, nv: u32) -> Result<ChordError, MeshError> {
    // An imported mesh is its own base: its subdivision is exact.
    if matches!(surface, BaseSurface::Gltf(_)) {
        return Ok(ChordError { max: 0.0, rms: 0.0 });
    }
    let grid = Grid::new(surface, nu, nv)?;
    let row_positions = |j: u32| -> Vec<DVec3> {
        (0..=nu)
            .map(|i| surface.eval(grid.eval_uv(i, j)).p)
            .collect()
    };
    let mut max = 0.0_f64;
    let mut sum_sq = 0.0;
    let mut count = 0_u64;
    let mut lower = row_positions(0);
    for j in 0..nv {
        let upper = row_positions(j + 1);
        for i in 0..nu {
            for tri in grid.quad_triangles(i, j) {
                let corner = tri.map(|(ci, cj)| {
                    let p = if cj == j {
                        lower[ci as usize]
                    } else {
                        upper[ci as usize]
                    };
                    (grid.uv(ci, cj), p)
                });
                for bary in CHORD_SAMPLES {
                    let mut uv = DVec2::ZERO;
                    let mut linear = DVec3::ZERO;
                    for (weight, (cuv, cp)) in bary.iter().zip(corner) {
                        uv += *weight * cuv;
                        linear += *weight * cp;
                    }
                    let d = (linear - surface.eval(uv).p).length();
                    max = max.max(d);
                    sum_sq += d * d;
                    count += 1;
                }
            }
        }
        lower = upper;
    }
    Ok(ChordError {
        max,
        rms: (sum_sq / count as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    /// Every edge of an adaptive mesh with mixed levels is shared by exactly
    /// two triangles in opposite directions (by bit-identical positions, so
    /// a closed surface's seam counts as shared), except the plane's outer
    /// boundary: no T-junction, no crack.
    #[test]
    fn adaptive_meshes_have_no_t_junctions() {
        let cases = [
            (
                BaseSurface::Plane {
                    size: [2.0, 2.0],
                    tile: [1.0, 1.0],
                    mirror_u: false,
                    mirror_v: true,
                },
                5u32,
                4u32,
            ),
            (
                BaseSurface::Torus {
                    major_radius: 0.9,
                    minor_radius: 0.35,
                },
                6,
                4,
            ),
        ];
        for (surface, nu, nv) in cases.clone() {
            let levels: Vec<u32> = (0..nu * nv).map(|c| 1 << ((c * 7 + c / 3) % 6)).collect();
            let m = Mesh::adaptive(&surface, nu, nv, &levels).unwrap();
            let key = |i: u32| m.vertices[i as usize].position.map(f32::to_bits);
            let mut edges: std::collections::HashMap<_, i32> = Default::default();
            for t in m.indices.chunks_exact(3) {
                for e in 0..3 {
                    let (a, b) = (key(t[e]), key(t[(e + 1) % 3]));
                    assert_ne!(a, b, "degenerate edge");
                    // +1 one way, -1 the other: a shared edge sums to 0.
                    let (k, d) = if a < b { ((a, b), 1) } else { ((b, a), -1) };
                    *edges.entry(k).or_default() += d;
                }
            }
            let open: Vec<_> = edges.iter().filter(|(_, d)| **d != 0).collect();
            let on_rim = |p: [u32; 3]| {
                let [x, _, z] = p.map(f32::from_bits);
                (x.abs() - 1.0).abs() < 1e-6 || (z.abs() - 1.0).abs() < 1e-6
            };
            match surface {
                BaseSurface::Plane { .. } => assert!(
                    open.iter()
                        .all(|((a, b), d)| d.abs() == 1 && on_rim(*a) && on_rim(*b)),
                    "an open edge inside the plane"
                ),
                _ => assert!(open.is_empty(), "{} open edges on the torus", open.len()),
            }
            // Finer cells hold more triangles than a uniform grid of the coarsest.
            assert!(m.triangle_count() > 2 * (nu * nv) as usize);
        }
        assert!(matches!(
            Mesh::adaptive(&cases[0].0, 5, 4, &[3; 20]),
            Err(MeshError::BadLevels { .. })
        ));
    }

    use super::*;

    fn surfaces() -> Vec<BaseSurface> {
        vec![
            BaseSurface::Plane {
                size: [4.0, 3.0],
                tile: [2.0, 3.0],
                mirror_u: false,
                mirror_v: false,
            },
            BaseSurface::Plane {
                size: [4.0, 3.0],
                tile: [1.0, 1.0],
                mirror_u: true,
                mirror_v: false,
            },
            BaseSurface::Sphere { radius: 1.5 },
            BaseSurface::Cylinder {
                radius: 0.7,
                height: 2.5,
            },
            BaseSurface::Torus {
                major_radius: 2.0,
                minor_radius: 0.6,
            },
        ]
    }

    fn pos(v: &Vertex) -> DVec3 {
        DVec3::from(v.position.map(f64::from))
    }

    #[test]
    fn slab_walls_stand_on_the_plane_s_edges_from_lo_to_hi() {
        let plane = BaseSurface::Plane {
            size: [4.0, 2.0],
            tile: [2.0, 1.0],
            mirror_u: false,
            mirror_v: false,
        };
        let w = Mesh::slab_walls(&plane, -0.1, 0.3).expect("a plane has walls");
        assert_eq!((w.vertices.len(), w.indices.len()), (16, 24));
        for v in &w.vertices {
            let [x, y, z] = v.position;
            // On the rectangle's boundary, between the two levels.
            assert!((x.abs() - 2.0).abs() < 1e-6 || (z.abs() - 1.0).abs() < 1e-6);
            assert!(y == -0.1 || y == 0.3, "height {y}");
            // uv on the uv rectangle's boundary: a wall lies over its edge.
            let [u, t] = v.uv;
            assert!(u == 0.0 || u == 2.0 || t == 0.0 || t == 1.0, "uv {u} {t}");
            assert_eq!(v.normal, [0.0, 1.0, 0.0]);
        }
        assert!(Mesh::slab_walls(&BaseSurface::Sphere { radius: 1.0 }, 0.0, 0.1).is_none());
    }

    #[test]
    fn slab_walls_face_out_of_the_slab_under_any_mirror() {
        // Each triangle's counter-clockwise normal points away from the
        // plane's centre (the front face seen from outside), so culling
        // back faces keeps the walls facing the eye.
        for (mirror_u, mirror_v) in [(false, false), (true, false), (false, true), (true, true)] {
            let plane = BaseSurface::Plane {
                size: [4.0, 2.0],
                tile: [2.0, 1.0],
                mirror_u,
                mirror_v,
            };
            let w = Mesh::slab_walls(&plane, -0.1, 0.3).expect("a plane has walls");
            for t in w.indices.chunks(3) {
                let [a, b, c] = [0, 1, 2].map(|k| pos(&w.vertices[t[k] as usize]));
                let normal = (b - a).cross(c - a);
                let centre = (a + b + c) / 3.0;
                let outward = DVec3::new(centre.x, 0.0, centre.z);
                assert!(
                    normal.dot(outward) > 0.0,
                    "mirror ({mirror_u}, {mirror_v}): triangle {t:?} faces into the slab"
                );
            }
        }
    }

    #[test]
    fn vertex_layout_is_packed_f32() {
        assert_eq!(Vertex::STRIDE, 72);
        let offsets: Vec<_> = Vertex::ATTRIBUTES.iter().map(|a| a.offset).collect();
        assert_eq!(offsets, [0, 12, 24, 36, 48, 52, 60]);
        let floats: u32 = Vertex::ATTRIBUTES.iter().map(|a| a.components).sum();
        assert_eq!(floats * 4, Vertex::STRIDE);
        for (k, a) in Vertex::ATTRIBUTES.iter().enumerate() {
            assert_eq!(a.location, k as u32);
        }
    }

    #[test]
    fn counts_and_index_range() {
        for s in surfaces() {
            let m = Mesh::tessellate(&s, 12, 7).unwrap();
            assert_eq!(m.vertices.len(), 13 * 8);
            assert_eq!(m.triangle_count(), 2 * 12 * 7);
            assert!(m.indices.iter().all(|&k| (k as usize) < m.vertices.len()));
        }
    }

    /// Every triangle with area faces outward: its geometric normal agrees
    /// with the surface normal, for both handednesses.
    #[test]
    fn triangles_are_counter_clockwise_seen_from_outside() {
        for s in surfaces() {
            let m = Mesh::tessellate(&s, 16, 9).unwrap();
            let mut faced = 0;
            for t in m.indices.chunks_exact(3) {
                let [a, b, c] = [0, 1, 2].map(|k| &m.vertices[t[k] as usize]);
                let face = (pos(b) - pos(a)).cross(pos(c) - pos(a));
                if face.length() < 1e-9 {
                    continue;
                }
                let n: DVec3 = [a, b, c]
                    .iter()
                    .map(|v| DVec3::from(v.normal.map(f64::from)))
                    .sum();
                assert!(face.dot(n) > 0.0, "{s:?}: triangle {t:?} faces inward");
                faced += 1;
            }
            let degenerate = if matches!(s, BaseSurface::Sphere { .. }) {
                2 * 16
            } else {
                0
            };
            assert_eq!(faced, m.triangle_count() - degenerate, "{s:?}");
        }
    }

    #[test]
    fn seams_are_bit_identical_with_unwrapped_uv() {
        for s in surfaces().into_iter().filter(BaseSurface::closed_u) {
            let (nu, nv) = (10, 6);
            let m = Mesh::tessellate(&s, nu, nv).unwrap();
            let row = nu as usize + 1;
            for j in 0..=nv as usize {
                let (first, last) = (&m.vertices[j * row], &m.vertices[j * row + nu as usize]);
                assert_eq!((first.uv[0], last.uv[0]), (0.0, 1.0));
                let strip = |v: &Vertex| Vertex { uv: [0.0; 2], ..*v };
                assert_eq!(strip(first), strip(last), "{s:?} row {j}");
            }
            if s.closed_v() {
                for i in 0..row {
                    let (first, last) = (&m.vertices[i], &m.vertices[nv as usize * row + i]);
                    assert_eq!((first.uv[1], last.uv[1]), (0.0, 1.0));
                    assert_eq!(first.position, last.position);
                    assert_eq!(
                        (first.normal, first.pu, first.pv),
                        (last.normal, last.pu, last.pv)
                    );
                    assert_eq!(first.shape, last.shape);
                }
            }
        }
    }

    #[test]
    fn sphere_pole_frames_are_finite_limits() {
        let s = BaseSurface::Sphere { radius: 1.5 };
        let (nu, nv) = (8, 4);
        let m = Mesh::tessellate(&s, nu, nv).unwrap();
        let row = nu as usize + 1;
        for (j, y) in [(0, -1.5_f32), (nv as usize, 1.5)] {
            for i in 0..row {
                let v = &m.vertices[j * row + i];
                assert_eq!(v.position[1], y);
                let pu = glam::Vec3::from(v.pu);
                assert!(pu.length() > 1e-4 && pu.is_finite(), "{pu}");
                // T is the meridian's limit direction (cos phi, 0, -sin phi).
                let phi = std::f32::consts::TAU * v.uv[0];
                let expected = glam::Vec3::new(phi.cos(), 0.0, -phi.sin());
                assert!((pu.normalize() - expected).length() < 1e-5, "{i}: {pu}");
                assert!(glam::Vec3::from(v.normal).dot(pu).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn mirrored_plane_has_negative_handedness_everywhere() {
        let s = BaseSurface::Plane {
            size: [2.0, 2.0],
            tile: [3.0, 1.0],
            mirror_u: true,
            mirror_v: false,
        };
        let m = Mesh::tessellate(&s, 9, 5).unwrap();
        assert_eq!(m.vertices.len(), 60);
        assert!(m.vertices.iter().all(|v| v.w == -1.0));
        assert!(m.vertices.iter().all(|v| v.pu == [-2.0 / 3.0, 0.0, 0.0]));
        let plain = BaseSurface::Plane {
            size: [2.0, 2.0],
            tile: [3.0, 1.0],
            mirror_u: false,
            mirror_v: false,
        };
        let plain = Mesh::tessellate(&plain, 9, 5).unwrap();
        assert!(plain.vertices.iter().all(|v| v.w == 1.0));
    }

    #[test]
    fn absurd_densities_are_refused_with_the_estimate() {
        let s = BaseSurface::Sphere { radius: 1.0 };
        let err = Mesh::tessellate(&s, 4097, 2).unwrap_err();
        assert_eq!(
            err,
            MeshError::TooDense {
                nu: 4097,
                nv: 2,
                triangles: 16388
            }
        );
        let err = Mesh::tessellate(&s, 4096, 4096).unwrap_err();
        assert_eq!(
            err.to_string(),
            "density 4096x4096 would make 33554432 triangles; the limits are 4096 quads per \
             side and 16777216 triangles"
        );
        assert_eq!(
            Mesh::tessellate(&s, 2, 2).unwrap_err(),
            MeshError::TooCoarse {
                nu: 2,
                nv: 2,
                min_u: 3,
                min_v: 2
            }
        );
        let bad = BaseSurface::Sphere { radius: -1.0 };
        assert!(matches!(
            chord_error(&bad, 8, 8),
            Err(MeshError::Surface(SurfaceError::OutOfRange {
                key: "sphere.radius",
                ..
            }))
        ));
    }

    #[test]
    fn plane_chord_error_vanishes() {
        for s in &surfaces()[..2] {
            let e = chord_error(s, 7, 5).unwrap();
            assert!(e.max < 1e-12, "{e:?}");
        }
    }

    #[test]
    fn sphere_chord_error_follows_the_sagitta() {
        let r = 1.5;
        let s = BaseSurface::Sphere { radius: r };
        let coarse = chord_error(&s, 32, 16).unwrap();
        let fine = chord_error(&s, 64, 32).unwrap();
        // Quads span 2 pi / 32 in azimuth and pi / 16 in latitude: equal
        // angles d, the diagonal sqrt(2) d at the equator.
        let d = std::f64::consts::TAU / 32.0;
        let sagitta = r * (1.0 - (std::f64::consts::SQRT_2 * d / 2.0).cos());
        let ratio = coarse.max / sagitta;
        assert!(
            (0.5..2.0).contains(&ratio),
            "max {} vs sagitta {sagitta}: {ratio}",
            coarse.max
        );
        let shrink = coarse.max / fine.max;
        assert!((3.6..4.4).contains(&shrink), "max shrinks {shrink}x");
        let shrink_rms = coarse.rms / fine.rms;
        assert!(
            (3.6..4.4).contains(&shrink_rms),
            "rms shrinks {shrink_rms}x"
        );
        assert!(coarse.rms < coarse.max);
    }

    #[test]
    fn curved_chord_errors_shrink_quadratically() {
        for s in &surfaces()[3..] {
            let coarse = chord_error(s, 24, 12).unwrap();
            let fine = chord_error(s, 48, 24).unwrap();
            let shrink = coarse.max / fine.max;
            assert!((3.6..4.4).contains(&shrink), "{s:?}: {shrink}");
        }
    }
}
