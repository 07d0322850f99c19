//! Exact ray vs. bilinear height field over the base plane (see the module
//! docs of [`super`]): a min/max pyramid over the cells between texel
//! centres, a DDA over tiles (periods of the address mode) and a quadratic
//! per cell.

use glam::{DVec2, DVec3};

use super::Prepared;
use crate::scene::camera::Ray;
use crate::scene::desc::ReliefSides;
use crate::surface::sample::smallest_root;
use crate::surface::{AddressMode, HeightMap};

/// Padding of the cell-root window and the node height test, relative to the
/// object's size.
const PAD: f64 = 1e-12;

/// One texture axis in texel-centre coordinates (`X = u W - 0.5`): which
/// unwrapped cells form one period of the address mode.
///
/// Cell `i` (unwrapped, any integer) spans `[i, i + 1]` between the centres
/// of texels `resolve(i)` and `resolve(i + 1)`. A tile is one period of
/// `cells` consecutive cells; tile `k`, local cell `c` is unwrapped cell
/// `k cells + c`. Clamp has a single tile of `W + 1` cells, unwrapped
/// `-1 ..= W - 1`, whose first and last cells reach to infinity (beyond the
/// edge texel centres the clamped patch is flat along this axis).
#[derive(Clone, Copy, Debug)]
pub(super) struct Axis {
    mode: AddressMode,
    texels: u32,
    cells: i64,
}

impl Axis {
    fn new(mode: AddressMode, texels: u32) -> Axis {
        let n = i64::from(texels);
        let cells = match mode {
            AddressMode::Repeat => n,
            AddressMode::MirrorRepeat => 2 * n,
            AddressMode::Clamp => n + 1,
        };
        Axis {
            mode,
            texels,
            cells,
        }
    }

    fn periodic(self) -> bool {
        self.mode != AddressMode::Clamp
    }

    /// The tile containing coordinate `x` (saturating for huge `x`).
    fn tile_of(self, x: f64) -> i64 {
        if self.periodic() {
            (x / self.cells as f64).floor() as i64
        } else {
            0
        }
    }

    /// Unwrapped index of local cell `c` of tile `tile`.
    pub(super) fn index(self, tile: i64, c: i64) -> i64 {
        if self.periodic() {
            tile.saturating_mul(self.cells).saturating_add(c)
        } else {
            c - 1
        }
    }

    fn lo(self, tile: i64, c: i64) -> f64 {
        if !self.periodic() && c == 0 {
            f64::NEG_INFINITY
        } else {
            self.index(tile, c) as f64
        }
    }

    fn hi(self, tile: i64, c: i64) -> f64 {
        if !self.periodic() && c == self.cells - 1 {
            f64::INFINITY
        } else {
            self.index(tile, c) as f64 + 1.0
        }
    }

    /// The two texels whose centres bound unwrapped cell `i`.
    fn texels_of(self, i: i64) -> (u32, u32) {
        (
            self.mode.resolve(i, self.texels),
            self.mode.resolve(i.saturating_add(1), self.texels),
        )
    }
}

/// Min and max texel (raw UNORM integers) of every cell and node.
struct Level {
    nx: usize,
    ny: usize,
    bounds: Vec<[u16; 2]>,
}

/// Min/max pyramid over one period of cells between texel centres.
///
/// Level 0 holds, per cell, the min and max of its four corner texels (the
/// bilinear patch stays within them); node `(x, y)` of level `L` covers
/// level-0 cells `x 2^L .. (x + 1) 2^L` (cut at the edge), up to one root.
pub(crate) struct Pyramid {
    axes: [Axis; 2],
    levels: Vec<Level>,
}

impl Pyramid {
    pub(crate) fn build(map: &HeightMap, mode: AddressMode) -> Pyramid {
        let axes = [Axis::new(mode, map.width()), Axis::new(mode, map.height())];
        let (nx, ny) = (axes[0].cells as usize, axes[1].cells as usize);
        let columns: Vec<(u32, u32)> = (0..nx as i64)
            .map(|c| axes[0].texels_of(axes[0].index(0, c)))
            .collect();
        let mut bounds = Vec::with_capacity(nx * ny);
        for cy in 0..ny as i64 {
            let (ja, jb) = axes[1].texels_of(axes[1].index(0, cy));
            for &(ia, ib) in &columns {
                let v = [
                    map.raw(ia, ja),
                    map.raw(ib, ja),
                    map.raw(ia, jb),
                    map.raw(ib, jb),
                ];
                let lo = v.iter().copied().fold(u16::MAX, u16::min);
                let hi = v.iter().copied().fold(0, u16::max);
                bounds.push([lo, hi]);
            }
        }
        let mut levels = vec![Level { nx, ny, bounds }];
        while let Some(last) = levels.last().filter(|l| l.nx > 1 || l.ny > 1) {
            let (px, py) = (last.nx.div_ceil(2), last.ny.div_ceil(2));
            let mut bounds = Vec::with_capacity(px * py);
            for y in 0..py {
                for x in 0..px {
                    let mut b = [u16::MAX, 0];
                    for cy in (2 * y)..(2 * y + 2).min(last.ny) {
                        for cx in (2 * x)..(2 * x + 2).min(last.nx) {
                            let c = last.bounds[cy * last.nx + cx];
                            b = [b[0].min(c[0]), b[1].max(c[1])];
                        }
                    }
                    bounds.push(b);
                }
            }
            levels.push(Level {
                nx: px,
                ny: py,
                bounds,
            });
        }
        Pyramid { axes, levels }
    }
}

/// `o + t d`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Lin {
    o: f64,
    d: f64,
}

impl Lin {
    fn at(self, t: f64) -> f64 {
        self.o + t * self.d
    }

    /// The `t` interval where `lo <= o + t d <= hi` (empty: `lo > hi`).
    fn slab(self, lo: f64, hi: f64) -> (f64, f64) {
        if self.d == 0.0 {
            if lo <= self.o && self.o <= hi {
                (f64::NEG_INFINITY, f64::INFINITY)
            } else {
                (f64::INFINITY, f64::NEG_INFINITY)
            }
        } else {
            let (a, b) = ((lo - self.o) / self.d, (hi - self.o) / self.d);
            (a.min(b), a.max(b))
        }
    }
}

/// The affine map from object-space `x`, `z` to texel-centre coordinates.
pub(super) struct PlaneGeom {
    /// `X = kx x + cx`, `Y = kz z + cz`.
    kx: f64,
    cx: f64,
    kz: f64,
    cz: f64,
    /// `[0, tile]` in texel-centre coordinates.
    bounds: [[f64; 2]; 2],
}

impl PlaneGeom {
    pub(super) fn new(size: [f64; 2], tile: [f64; 2], mirror: [bool; 2], map: &HeightMap) -> Self {
        let (w, h) = (f64::from(map.width()), f64::from(map.height()));
        // u = tile_u (x / size_x + 1/2), mirrored tile_u (1/2 - x / size_x);
        // v = tile_v (1/2 - z / size_z), mirrored tile_v (z / size_z + 1/2).
        let au = if mirror[0] { -1.0 } else { 1.0 } * tile[0] / size[0];
        let av = if mirror[1] { 1.0 } else { -1.0 } * tile[1] / size[1];
        PlaneGeom {
            kx: au * w,
            cx: 0.5 * tile[0] * w - 0.5,
            kz: av * h,
            cz: 0.5 * tile[1] * h - 0.5,
            bounds: [[-0.5, tile[0] * w - 0.5], [-0.5, tile[1] * h - 0.5]],
        }
    }
}

/// How a plane's ray met the relief ([`PlaneRay::trace`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Landed {
    /// The relief surface.
    Relief,
    /// A side wall (`relief_sides = "walls"`), with its outward unit
    /// normal, object space.
    Wall(DVec3),
    /// `relief_sides = "open"`: the ray entered through a side below the
    /// surface there and met the sheet further on.
    EdgeEntry,
    /// The relief over an imported mesh's triangle, at these barycentric
    /// weights of its corners.
    Mesh(usize, [f64; 3]),
}

/// The face where a ray's clipped interval starts.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Face {
    /// At `t_min` (the ray starts inside the slab) or on its top or bottom.
    Slab,
    /// On the uv boundary of axis 0 (u) or 1 (v).
    Side(usize),
}

/// An object-space ray in texel-centre coordinates.
pub(super) struct PlaneRay {
    /// Column coordinate `X(t)`, row coordinate `Y(t)`.
    cr: [Lin; 2],
    /// Object-space height `y(t)`.
    up: Lin,
}

/// The object's relief and the padding, shared by the descent.
struct Ctx<'a> {
    obj: &'a Prepared,
    pyramid: &'a Pyramid,
    pad: f64,
    /// `1 / max_value`: raw texels to heights.
    unorm: f64,
}

impl PlaneRay {
    pub(super) fn new(g: &PlaneGeom, ray: &Ray) -> PlaneRay {
        let (o, d) = (ray.origin, ray.dir);
        PlaneRay {
            cr: [
                Lin {
                    o: g.kx * o.x + g.cx,
                    d: g.kx * d.x,
                },
                Lin {
                    o: g.kz * o.z + g.cz,
                    d: g.kz * d.z,
                },
            ],
            up: Lin { o: o.y, d: d.y },
        }
    }

    /// The first hit with `t` in `[t_min, t_max]`, as (t, unwrapped uv, how
    /// it landed). A ray whose clipped interval starts on the plane's uv
    /// boundary below the surface there (`s (h - z0)` at the boundary uv)
    /// hits the wall at that point with `walls`; with `open` it is traced on
    /// as a sheet, and its hit is an edge entry.
    pub(super) fn trace(
        &self,
        g: &PlaneGeom,
        obj: &Prepared,
        t_min: f64,
        t_max: f64,
    ) -> Option<(f64, DVec2, Landed)> {
        let (t0, t1, face) = self.clip_face(g, obj, t_min, t_max)?;
        let mut landed = Landed::Relief;
        if let Face::Side(a) = face {
            let mut c = [self.cr[0].at(t0), self.cr[1].at(t0)];
            // Exactly on the bound it entered through.
            c[a] = if self.cr[a].d > 0.0 {
                g.bounds[a][0]
            } else {
                g.bounds[a][1]
            };
            let texels = DVec2::new(f64::from(obj.map.width()), f64::from(obj.map.height()));
            let uv = (DVec2::from(c) + 0.5) / texels;
            if self.up.at(t0) < obj.height_at(uv) {
                match obj.sides {
                    ReliefSides::Walls => {
                        let e = obj.surface.eval(uv);
                        let tangent = if a == 0 { e.pu } else { e.pv };
                        let n = -tangent.normalize_or_zero() * self.cr[a].d.signum();
                        return Some((t0, uv, Landed::Wall(n)));
                    }
                    ReliefSides::Open => landed = Landed::EdgeEntry,
                }
            }
        }
        self.march(obj, t0, t1).map(|(t, uv)| (t, uv, landed))
    }

    /// The first root of the relief in `[t0, t1]` (the clipped interval).
    fn march(&self, obj: &Prepared, t0: f64, t1: f64) -> Option<(f64, DVec2)> {
        let pad = PAD * obj.size;
        let ctx = Ctx {
            obj,
            pyramid: &obj.data.pyramid,
            pad,
            unorm: 1.0 / f64::from(obj.map.bits().max_value()),
        };
        let axes = ctx.pyramid.axes;
        let mut k = [0, 1].map(|a| axes[a].tile_of(self.cr[a].at(t0)));
        let end = [0, 1].map(|a| axes[a].tile_of(self.cr[a].at(t1)));
        let step = [0, 1].map(|a| if self.cr[a].d < 0.0 { -1 } else { 1 });
        let budget = k[0].abs_diff(end[0]) + k[1].abs_diff(end[1]) + 4;
        let top = ctx.pyramid.levels.len() - 1;
        let mut t = t0;
        for _ in 0..budget {
            let exit = [0, 1].map(|a| {
                let (axis, lin) = (axes[a], self.cr[a]);
                if lin.d > 0.0 {
                    (axis.hi(k[a], axis.cells - 1) - lin.o) / lin.d
                } else if lin.d < 0.0 {
                    (axis.lo(k[a], 0) - lin.o) / lin.d
                } else {
                    f64::INFINITY
                }
            });
            let te = exit[0].min(exit[1]).min(t1);
            if let Some(hit) = self.descend(&ctx, top, [0, 0], k, t, te) {
                return Some(hit);
            }
            if te >= t1 {
                break;
            }
            for a in 0..2 {
                if exit[a] <= exit[1 - a] {
                    k[a] = k[a].saturating_add(step[a]);
                }
            }
            t = te;
        }
        None
    }

    /// The ray's interval inside the plane's uv bounds and the relief slab.
    #[cfg(test)]
    pub(super) fn clip(
        &self,
        g: &PlaneGeom,
        obj: &Prepared,
        t_min: f64,
        t_max: f64,
    ) -> Option<(f64, f64)> {
        self.clip_face(g, obj, t_min, t_max).map(|(a, b, _)| (a, b))
    }

    /// [`Self::clip`] and the face its interval starts on: a side where
    /// the uv bound's entry is the latest of the entries and after `t_min`.
    fn clip_face(
        &self,
        g: &PlaneGeom,
        obj: &Prepared,
        t_min: f64,
        t_max: f64,
    ) -> Option<(f64, f64, Face)> {
        let pad = PAD * obj.size;
        // Walls stand on the slab's bottom as the renderer draws it, the
        // level h = 0 (`-s z0`), even where the map's lowest texel is higher.
        let bottom = match obj.sides {
            ReliefSides::Walls => obj.shell[0].min(-obj.s * obj.z0),
            ReliefSides::Open => obj.shell[0],
        };
        let slabs = [
            self.cr[0].slab(g.bounds[0][0], g.bounds[0][1]),
            self.cr[1].slab(g.bounds[1][0], g.bounds[1][1]),
            self.up.slab(bottom - pad, obj.shell[1] + pad),
        ];
        let (t0, t1) = slabs
            .iter()
            .fold((t_min, t_max), |(a, b), s| (a.max(s.0), b.min(s.1)));
        let face = (0..2)
            .find(|&a| slabs[a].0 == t0 && t0 > t_min && t0.is_finite())
            .map_or(Face::Slab, Face::Side);
        (t0 <= t1).then_some((t0, t1, face))
    }

    fn descend(
        &self,
        ctx: &Ctx,
        level: usize,
        node: [i64; 2],
        tile: [i64; 2],
        ta: f64,
        tb: f64,
    ) -> Option<(f64, DVec2)> {
        let axes = ctx.pyramid.axes;
        let (mut t_in, mut t_out) = (ta, tb);
        for a in 0..2 {
            let first = node[a] << level;
            let last = ((node[a] + 1) << level).min(axes[a].cells) - 1;
            let (lo, hi) = self.cr[a].slab(axes[a].lo(tile[a], first), axes[a].hi(tile[a], last));
            t_in = t_in.max(lo);
            t_out = t_out.min(hi);
        }
        if t_in.partial_cmp(&t_out).is_none_or(|o| o.is_gt()) {
            return None;
        }
        let lvl = &ctx.pyramid.levels[level];
        let [lo, hi] = lvl.bounds[node[1] as usize * lvl.nx + node[0] as usize];
        let s = ctx.obj.s;
        let (a, b) = (
            s * (f64::from(lo) * ctx.unorm - ctx.obj.z0),
            s * (f64::from(hi) * ctx.unorm - ctx.obj.z0),
        );
        let (za, zb) = (self.up.at(t_in), self.up.at(t_out));
        if za.max(zb) < a.min(b) - ctx.pad || za.min(zb) > a.max(b) + ctx.pad {
            return None;
        }
        if level == 0 {
            let (i, j) = (
                axes[0].index(tile[0], node[0]),
                axes[1].index(tile[1], node[1]),
            );
            let t = self.solve_cell(ctx.obj, &axes, [i, j], t_in, t_out, ctx.pad)?;
            return Some((t, self.uv(ctx.obj, t)));
        }
        let child = &ctx.pyramid.levels[level - 1];
        let order = |a: usize, n: usize| {
            let (near, far) = (2 * node[a], 2 * node[a] + 1);
            let pair = if self.cr[a].d < 0.0 {
                [far, near]
            } else {
                [near, far]
            };
            pair.into_iter().filter(move |&c| (c as usize) < n)
        };
        // Near-near first, far-far last; a line meets at most one of the
        // two mixed children, so their order does not matter.
        for cy in order(1, child.ny) {
            for cx in order(0, child.nx) {
                if let Some(hit) = self.descend(ctx, level - 1, [cx, cy], tile, t_in, t_out) {
                    return Some(hit);
                }
            }
        }
        None
    }

    /// The unwrapped uv of the ray at `t`.
    fn uv(&self, obj: &Prepared, t: f64) -> DVec2 {
        let texels = DVec2::new(f64::from(obj.map.width()), f64::from(obj.map.height()));
        (DVec2::new(self.cr[0].at(t), self.cr[1].at(t)) + 0.5) / texels
    }

    /// The first root of the ray against the bilinear patch of unwrapped
    /// cell `[i, j]`, for `t` in `[t_in - pad, t_out + pad]`.
    pub(super) fn solve_cell(
        &self,
        obj: &Prepared,
        axes: &[Axis; 2],
        [i, j]: [i64; 2],
        t_in: f64,
        t_out: f64,
        pad: f64,
    ) -> Option<f64> {
        let (ia, ib) = axes[0].texels_of(i);
        let (ja, jb) = axes[1].texels_of(j);
        let (h00, h10, h01, h11) = (
            obj.texel(ia, ja),
            obj.texel(ib, ja),
            obj.texel(ia, jb),
            obj.texel(ib, jb),
        );
        let (a, b, c, e) = (h00, h10 - h00, h01 - h00, h00 - h10 - h01 + h11);
        // Local parameter tau = t - t_in: fx = px + tau qx, fy = py + tau qy.
        let px = self.cr[0].at(t_in) - i as f64;
        let py = self.cr[1].at(t_in) - j as f64;
        let (qx, qy) = (self.cr[0].d, self.cr[1].d);
        let (z, dz) = (self.up.at(t_in), self.up.d);
        let s = obj.s;
        // g(tau) = z + tau dz - s (a + b fx + c fy + e fx fy - z0).
        let qa = -s * e * qx * qy;
        let qb = dz - s * (b * qx + c * qy + e * (px * qy + py * qx));
        let qc = z - s * (a + b * px + c * py + e * px * py - obj.z0);
        let len = t_out - t_in;
        let first = smallest_root(qa, qb, qc, -pad, len + pad)?;
        Some(t_in + first)
    }

    /// `t` interval of the ray inside unwrapped cell `[i, j]` (unit cells).
    #[cfg(test)]
    pub(super) fn cell_interval(&self, [i, j]: [i64; 2]) -> (f64, f64) {
        let (a0, b0) = self.cr[0].slab(i as f64, i as f64 + 1.0);
        let (a1, b1) = self.cr[1].slab(j as f64, j as f64 + 1.0);
        (a0.max(a1), b0.min(b1))
    }
}

/// The per-axis view of the pyramid, for the brute-force test.
#[cfg(test)]
pub(super) fn axes(obj: &Prepared) -> [Axis; 2] {
    obj.data.pyramid.axes
}
