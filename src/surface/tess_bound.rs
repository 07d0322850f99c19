//! The error bound of tess-displacement's `mode = "error"`: for every edge
//! and patch of the regular patch grid and every candidate level
//! `L = 1, 2, 4 .. 64`, how far the piecewise-linear tessellated height can
//! stray from the bilinear `h`, in height units (the renderer multiplies by
//! `s` and adds the base surface's chord error).
//!
//! # The bound
//! At level `L` a grid quad's tessellation is taken as the `L x L` grid of
//! sub-cells, each split along its diagonal like the quad, linear between
//! `h` at the sub-cell corners (the tessellated vertices lie on the true
//! surface). For each sub-cell the largest `|h - I h|` is found on the
//! points where it is reached: inside a cell between texel centres `h` is
//! bilinear, so on each triangle's piece `h - I h` is bilinear and its
//! extremes lie on the pieces' corners (the sub-cell's sides and cell
//! lines crossing, and the cell lines' crossings of the diagonal) or, on
//! the diagonal, where its quadratic turns (found from three samples
//! between consecutive crossings). Along an axis-aligned edge `h` is
//! linear between cell lines, so an edge's figure is exact there.
//!
//! A quad-domain patch at level 1 is two triangles along the diagonal the
//! tessellator picks; [`TessBound::level_one`] keeps the figure of each
//! split, so the renderer can draw the better one (turning the domain
//! where the device would draw the other).
//!
//! A patch's interior at level `L` takes the largest figure of its quad's
//! sub-cells; an edge the largest along it (of the sub-cells beside it in
//! both quads, which share it). The triangle domain's own pattern (rings,
//! and transition triangles where an edge's level is below the inner one)
//! differs from the sub-cell grid: the figure is the error of the
//! regular-grid interpolant at the same level, an estimate of the
//! tessellator's, checked against the truth in `tests/tessellation.rs`
//! (p99 screen error within the target). A linear or constant height
//! gives 0.
//!
//! Sub-cells larger than [`MAX_WINDOW_TEXELS`] cells take the map's whole
//! range: only reached on a pathologically tiled base whose patches span
//! thousands of texels.

use super::sample::{AddressMode, TexelSource};

/// Candidate levels `1 << k` for `k < LEVELS`: 1, 2, 4 .. 64.
pub const LEVELS: usize = 7;

/// The most cells a sub-cell spans before the map's range stands in.
pub const MAX_WINDOW_TEXELS: usize = 1 << 16;

/// The patch grid the bound is laid out on: `nu x nv` quads over the
/// unwrapped uv rectangle `lo..hi`. Grid line `k` of an axis sits at `lo`
/// for `k = 0`, at `hi` for `k = n`, and at `first + (k - 1) step` between
/// ([`PatchGrid::line`]): a regular grid ([`PatchGrid::regular`], vertex
/// `(i, j)` at `lo + (hi - lo) (i / nu, j / nv)`, `scene::mesh`'s grid) or
/// one whose inner lines lie on texel centres ([`PatchGrid::aligned`], the
/// quad domain's, so the bilinear height's kinks lie on patch edges).
/// A triangle-domain quad `(i, j)` is split along its `(i, j)-(i + 1, j + 1)`
/// diagonal; a quad-domain patch's sub-quads along either (the
/// implementation's choice), so its interior takes the worse of the two.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PatchGrid {
    /// Quads along u.
    pub nu: u32,
    /// Quads along v.
    pub nv: u32,
    /// Unwrapped uv of vertex `(0, 0)`.
    pub lo: [f64; 2],
    /// Unwrapped uv of vertex `(nu, nv)`.
    pub hi: [f64; 2],
    /// The surface closes in u: vertex column `nu` is column 0.
    pub closed_u: bool,
    /// The surface closes in v: vertex row `nv` is row 0.
    pub closed_v: bool,
    /// Unwrapped uv of grid line 1 along u and v.
    pub first: [f64; 2],
    /// Spacing of the inner grid lines along u and v (uv units).
    pub step: [f64; 2],
    /// Quad-domain patches (either diagonal in the interior), not two
    /// triangles along a fixed one.
    pub quads: bool,
    /// Texels between inner lines along u and v (the aligned grid's
    /// patch side; 0 for a regular grid).
    pub texels: [f64; 2],
}

impl PatchGrid {
    /// The regular `nu x nv` grid over `lo..hi` (two triangles a quad).
    pub fn regular(nu: u32, nv: u32, lo: [f64; 2], hi: [f64; 2], closed: [bool; 2]) -> PatchGrid {
        let (nu, nv) = (nu.max(1), nv.max(1));
        let step = [
            (hi[0] - lo[0]) / f64::from(nu),
            (hi[1] - lo[1]) / f64::from(nv),
        ];
        PatchGrid {
            nu,
            nv,
            lo,
            hi,
            closed_u: closed[0],
            closed_v: closed[1],
            first: [lo[0] + step[0], lo[1] + step[1]],
            step,
            quads: false,
            texels: [0.0; 2],
        }
    }

    /// The quad-domain grid over `lo..hi` of a `map = [W, H]` texel map:
    /// inner lines on every `texels[a]`-th texel centre (`(m + 0.5) / W`),
    /// from the first centre past `lo`, so every patch but the first and
    /// last along an axis spans `texels[a]` texels and the bilinear
    /// height's kinks (its cell lines) lie on patch edges wherever a patch
    /// is cut at one segment per texel. `texels` is clamped to at least 1.
    pub fn aligned(
        lo: [f64; 2],
        hi: [f64; 2],
        closed: [bool; 2],
        map: [u32; 2],
        texels: [f64; 2],
    ) -> PatchGrid {
        let axis = |a: usize| {
            let w = f64::from(map[a].max(1));
            let t = texels[a].max(1.0).floor();
            let (l, h) = (lo[a].min(hi[a]), lo[a].max(hi[a]));
            // The first texel centre strictly inside, then every t-th one.
            let first = ((l * w - 0.5).floor() + 1.0 + 0.5) / w;
            let step = t / w;
            let inner = if first < h {
                ((h - first) / step).ceil().max(1.0) as u64
            } else {
                0
            };
            // Inner lines: first + m step < h, m = 0 .. inner - 1.
            let mut count = inner;
            while count > 0 && first + (count - 1) as f64 * step >= h {
                count -= 1;
            }
            (first, step, (count + 1).min(u64::from(u32::MAX)) as u32, t)
        };
        let (fu, su, nu, tu) = axis(0);
        let (fv, sv, nv, tv) = axis(1);
        PatchGrid {
            nu,
            nv,
            first: [fu, fv],
            step: [su, sv],
            quads: true,
            texels: [tu, tv],
            ..PatchGrid::regular(1, 1, lo, hi, closed)
        }
    }

    /// Unwrapped uv of grid line `k` along axis `a` (0: u, 1: v).
    pub fn line(&self, a: usize, k: u32) -> f64 {
        let n = if a == 0 { self.nu } else { self.nv };
        if k == 0 {
            self.lo[a]
        } else if k >= n {
            self.hi[a]
        } else {
            self.first[a] + f64::from(k - 1) * self.step[a]
        }
    }
}

/// Channel of an entry: the edge from vertex `(i, j)` to `(i + 1, j)`.
pub const ALONG_U: usize = 0;
/// Channel of an entry: the edge from vertex `(i, j)` to `(i, j + 1)`.
pub const ALONG_V: usize = 1;
/// Channel of an entry: the diagonal of quad `(i, j)`.
pub const DIAGONAL: usize = 2;
/// Channel of an entry: the interior of quad `(i, j)` (both its patches).
pub const INTERIOR: usize = 3;

/// The bound, height units, per level and grid vertex.
#[derive(Clone, Debug, PartialEq)]
pub struct TessBound {
    /// The grid it was built for.
    pub grid: PatchGrid,
    /// `LEVELS` layers of `(nu + 1) x (nv + 1)` entries, row-major,
    /// channels [`ALONG_U`], [`ALONG_V`], [`DIAGONAL`], [`INTERIOR`]
    /// (entries past the grid's last edge or quad are 0).
    pub values: Vec<[f64; 4]>,
    /// Quad-domain grids only (else empty): per quad (row-major, `j nu +
    /// i`), the interior's figure at levels `1 << ku` along u and `1 << kv`
    /// along v, `[ku][kv]` (the diagonal `[k][k]` is [`INTERIOR`]'s).
    pub anisotropic: Vec<[[f64; LEVELS]; LEVELS]>,
    /// Quad-domain grids only (else empty): per quad, the interior's figure
    /// at level 1 (the quad as two triangles) split along each diagonal:
    /// `[0]` along its `(i, j)-(i + 1, j + 1)` one ([`SPLIT_MAJOR`]), `[1]`
    /// along `(i + 1, j)-(i, j + 1)` ([`SPLIT_MINOR`]). `anisotropic[q][0][0]`
    /// is the larger of the two: the tessellator's choice of diagonal, where
    /// the renderer does not choose it (`glsl/tess-displacement/main.tesc`
    /// turns a level-1 patch so the smaller one is drawn).
    pub level_one: Vec<[f64; 2]>,
}

/// [`TessBound::level_one`]'s figure split along a quad's `(i, j)-(i + 1,
/// j + 1)` diagonal.
pub const SPLIT_MAJOR: usize = 0;
/// [`TessBound::level_one`]'s figure split along a quad's `(i + 1, j)-(i,
/// j + 1)` diagonal.
pub const SPLIT_MINOR: usize = 1;

impl TessBound {
    /// Index of vertex `(i, j)` in level `k`'s layer.
    pub fn index(&self, k: usize, i: u32, j: u32) -> usize {
        let (w, h) = (self.grid.nu as usize + 1, self.grid.nv as usize + 1);
        (k * h + j as usize) * w + i as usize
    }

    /// The entry of vertex `(i, j)` at level `1 << k`.
    pub fn get(&self, k: usize, i: u32, j: u32) -> [f64; 4] {
        self.values[self.index(k, i, j)]
    }

    /// Builds the bound of `map` (sampled with `address`) on `grid`.
    pub fn build<M: TexelSource + ?Sized>(
        map: &M,
        address: AddressMode,
        grid: &PatchGrid,
    ) -> TessBound {
        let (nu, nv) = (grid.nu.max(1), grid.nv.max(1));
        let grid = PatchGrid { nu, nv, ..*grid };
        let (w, h) = (map.width(), map.height());
        let texels = Texels::of(map);
        let sampler = texels.window(address);
        let mut out = TessBound {
            grid,
            values: vec![[0.0; 4]; LEVELS * (nu as usize + 1) * (nv as usize + 1)],
            anisotropic: Vec::new(),
            level_one: Vec::new(),
        };
        // Each quad's deviations at every level, in parallel where the
        // `parallel` feature is on (quads are independent; collected in
        // order, then raised into the shared vertices one after another, so
        // the table is the same either way).
        use crate::surface::vdm::par::*;
        type Aniso = [[f64; LEVELS]; LEVELS];
        let quads: Vec<([Deviation; LEVELS], Aniso, [f64; 2])> = (0..nu * nv)
            .into_par_iter()
            .map(|q| {
                let (qi, qj) = (q % nu, q / nu);
                // The quad in texel coordinates (x = u W - 0.5).
                let x0 = grid.line(0, qi) * f64::from(w) - 0.5;
                let y0 = grid.line(1, qj) * f64::from(h) - 0.5;
                let du = grid.line(0, qi + 1) - grid.line(0, qi);
                let dv = grid.line(1, qj + 1) - grid.line(1, qj);
                let mut per_level = [Deviation::default(); LEVELS];
                let mut aniso: Aniso = [[0.0; LEVELS]; LEVELS];
                let mut level_one = [0.0; 2];
                // A quad-domain patch's interior at every pair of levels
                // (the isotropic pairs below give the edges too), and at
                // level 1 along each diagonal.
                if grid.quads {
                    let x = [x0, x0 + du * f64::from(w)];
                    let y = [y0, y0 + dv * f64::from(h)];
                    level_one = [
                        sampler.split_cell(x, y).interior,
                        sampler.split_cell([x[1], x[0]], y).interior,
                    ];
                    for (ku, row) in aniso.iter_mut().enumerate() {
                        for (kv, slot) in row.iter_mut().enumerate() {
                            if ku == kv {
                                continue;
                            }
                            let (lu, lv) = (1u32 << ku, 1u32 << kv);
                            let sx = du * f64::from(w) / f64::from(lu);
                            let sy = dv * f64::from(h) / f64::from(lv);
                            for b in 0..lv {
                                for a in 0..lu {
                                    let x = [x0 + sx * f64::from(a), x0 + sx * f64::from(a + 1)];
                                    let y = [y0 + sy * f64::from(b), y0 + sy * f64::from(b + 1)];
                                    *slot = f64::max(*slot, sampler.sub_cell(x, y, true).interior);
                                }
                            }
                        }
                    }
                }
                for (k, d) in per_level.iter_mut().enumerate() {
                    *d = sampler.quad(&grid, qi, qj, 1 << k);
                    aniso[k][k] = d.interior;
                }
                (per_level, aniso, level_one)
            })
            .collect();
        if grid.quads {
            out.anisotropic = quads.iter().map(|(_, a, _)| *a).collect();
            out.level_one = quads.iter().map(|(_, _, l)| *l).collect();
        }
        for (q, (per_level, _, _)) in quads.iter().enumerate() {
            let (qi, qj) = (q as u32 % nu, q as u32 / nu);
            for (k, d) in per_level.iter().enumerate() {
                let mut raise = |i: u32, j: u32, c: usize, v: f64| {
                    let n = out.index(k, i, j);
                    out.values[n][c] = out.values[n][c].max(v);
                };
                raise(qi, qj, INTERIOR, d.interior);
                raise(qi, qj, DIAGONAL, d.diagonal);
                raise(qi, qj, ALONG_U, d.bottom);
                raise(qi, qj + 1, ALONG_U, d.top);
                raise(qi, qj, ALONG_V, d.left);
                raise(qi + 1, qj, ALONG_V, d.right);
            }
        }
        for k in 0..LEVELS {
            // A closed surface's last vertex column (row) is its first: both
            // sides of the seam read the larger value.
            if grid.closed_u {
                for j in 0..=nv {
                    let (a, b) = (out.index(k, 0, j), out.index(k, nu, j));
                    let v = out.values[a][ALONG_V].max(out.values[b][ALONG_V]);
                    out.values[a][ALONG_V] = v;
                    out.values[b][ALONG_V] = v;
                }
            }
            if grid.closed_v {
                for i in 0..=nu {
                    let (a, b) = (out.index(k, i, 0), out.index(k, i, nv));
                    let v = out.values[a][ALONG_U].max(out.values[b][ALONG_U]);
                    out.values[a][ALONG_U] = v;
                    out.values[b][ALONG_U] = v;
                }
            }
        }
        out
    }
}

/// The largest `|h - I h|`, height units, of one sub-cell (or quad) at one
/// level: over its two triangles, along each of its sides and its diagonal.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Deviation {
    /// Over the interior (both triangles).
    pub interior: f64,
    /// Along the side at the quad's lower v line (vertex `(i, j)` to `(i + 1, j)`).
    pub bottom: f64,
    /// Along the side at its upper v line.
    pub top: f64,
    /// Along the side at its lower u line (vertex `(i, j)` to `(i, j + 1)`).
    pub left: f64,
    /// Along the side at its upper u line.
    pub right: f64,
    /// Along its `(i, j)-(i + 1, j + 1)` diagonal.
    pub diagonal: f64,
}

/// A map's texels as the bound reads them, and their range (what a
/// sub-cell too large to walk takes).
struct Texels {
    values: Vec<f64>,
    w: u32,
    h: u32,
    range: f64,
}

impl Texels {
    fn of<M: TexelSource + ?Sized>(map: &M) -> Texels {
        let (w, h) = (map.width(), map.height());
        let values: Vec<f64> = (0..h)
            .flat_map(|j| (0..w).map(move |i| (i, j)))
            .map(|(i, j)| map.fetch(i, j))
            .collect();
        let (lo, hi) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        Texels {
            values,
            w,
            h,
            range: (hi - lo).max(0.0),
        }
    }

    fn window(&self, address: AddressMode) -> Window<'_> {
        Window {
            texels: &self.values,
            w: self.w,
            h: self.h,
            address,
            range: self.range,
        }
    }
}

/// The bound's figure at any integer level, not only the table's powers of
/// two: what a rule that emits other levels (tess-displacement's screen
/// mode) implies on a grid ([`LevelProbe::quad`]).
pub struct LevelProbe {
    texels: Texels,
    address: AddressMode,
    grid: PatchGrid,
}

impl LevelProbe {
    /// The probe of `map` (sampled with `address`) on `grid`.
    pub fn new<M: TexelSource + ?Sized>(
        map: &M,
        address: AddressMode,
        grid: &PatchGrid,
    ) -> LevelProbe {
        LevelProbe {
            texels: Texels::of(map),
            address,
            grid: PatchGrid {
                nu: grid.nu.max(1),
                nv: grid.nv.max(1),
                ..*grid
            },
        }
    }

    /// The grid it probes.
    pub fn grid(&self) -> &PatchGrid {
        &self.grid
    }

    /// Quad `(i, j)`'s figure at level `level` (at least 1): its `level x
    /// level` sub-cells, as [`TessBound::build`] takes them at the powers
    /// of two (the same figure there).
    pub fn quad(&self, i: u32, j: u32, level: u32) -> Deviation {
        self.texels
            .window(self.address)
            .quad(&self.grid, i, j, level.max(1))
    }
}

/// The texels of one map, read as the sampler does.
struct Window<'a> {
    texels: &'a [f64],
    w: u32,
    h: u32,
    address: AddressMode,
    range: f64,
}

impl Window<'_> {
    /// Quad `(qi, qj)` of `grid` at level `l`: the largest figure of its
    /// `l x l` sub-cells (split along the quad's diagonal, or either on a
    /// quad-domain grid), its sides' from the sub-cells beside them.
    fn quad(&self, grid: &PatchGrid, qi: u32, qj: u32, l: u32) -> Deviation {
        let (w, h) = (f64::from(self.w), f64::from(self.h));
        // The quad in texel coordinates (x = u W - 0.5).
        let x0 = grid.line(0, qi) * w - 0.5;
        let y0 = grid.line(1, qj) * h - 0.5;
        let sx = (grid.line(0, qi + 1) - grid.line(0, qi)) * w / f64::from(l);
        let sy = (grid.line(1, qj + 1) - grid.line(1, qj)) * h / f64::from(l);
        let mut d = Deviation::default();
        for b in 0..l {
            for a in 0..l {
                let x = [x0 + sx * f64::from(a), x0 + sx * f64::from(a + 1)];
                let y = [y0 + sy * f64::from(b), y0 + sy * f64::from(b + 1)];
                let e = self.sub_cell(x, y, grid.quads);
                d.interior = d.interior.max(e.interior);
                if b == 0 {
                    d.bottom = d.bottom.max(e.bottom);
                }
                if b == l - 1 {
                    d.top = d.top.max(e.top);
                }
                if a == 0 {
                    d.left = d.left.max(e.left);
                }
                if a == l - 1 {
                    d.right = d.right.max(e.right);
                }
                if a == b {
                    d.diagonal = d.diagonal.max(e.diagonal);
                }
            }
        }
        d
    }

    /// The texel at unwrapped column `i`, row `j`.
    fn texel(&self, i: i64, j: i64) -> f64 {
        let (i, j) = (
            self.address.resolve(i, self.w),
            self.address.resolve(j, self.h),
        );
        self.texels[j as usize * self.w as usize + i as usize]
    }

    /// The bilinear height at texel coordinates `(x, y)` (`x = u W - 0.5`).
    fn h(&self, x: f64, y: f64) -> f64 {
        let (fx, fy) = (x.floor(), y.floor());
        let (i, j) = (fx as i64, fy as i64);
        let (tx, ty) = (x - fx, y - fy);
        let top = self.texel(i, j) * (1.0 - tx) + self.texel(i + 1, j) * tx;
        let bottom = self.texel(i, j + 1) * (1.0 - tx) + self.texel(i + 1, j + 1) * tx;
        top * (1.0 - ty) + bottom * ty
    }

    /// The deviation of `h` from the level's interpolant over the sub-cell
    /// `x` x `y` (texel coordinates): the two triangles split along its
    /// `(x0, y0)-(x1, y1)` diagonal, linear between `h` at the corners.
    ///
    /// Inside a cell between texel centres `h - I h` is bilinear on each
    /// triangle's piece, so on the sides and the rectangle's pieces its
    /// extremes lie on the grid of the sides and the cell lines; along the
    /// diagonal `h` is quadratic between cell-line crossings, taken at the
    /// crossings and at each quadratic's turning point between them, so
    /// the figure is the largest deviation itself (to rounding).
    ///
    /// With `both_diagonals` (a quad-domain sub-quad, split along either
    /// diagonal by the implementation) the interior and sides take the
    /// worse of the two splits.
    fn sub_cell(&self, x: [f64; 2], y: [f64; 2], both_diagonals: bool) -> Deviation {
        if both_diagonals {
            // Within one cell between texel centres h is bilinear: either
            // split's interpolant is exact on the sides and strays by a
            // quarter of the corners' twist at the diagonal's middle.
            let inside = |a: f64, b: f64| a.min(b).floor() + 1.0 >= a.max(b);
            if inside(x[0], x[1]) && inside(y[0], y[1]) {
                let twist = (self.h(x[0], y[0]) - self.h(x[1], y[0]) - self.h(x[0], y[1])
                    + self.h(x[1], y[1]))
                .abs()
                    * 0.25;
                let e = if twist <= 1e-12 {
                    0.0
                } else {
                    twist * (1.0 + 1e-9)
                };
                return Deviation {
                    interior: e,
                    diagonal: e,
                    ..Deviation::default()
                };
            }
        }
        let d = self.split_cell(x, y);
        if !both_diagonals {
            return d;
        }
        // The other diagonal: the sub-cell mirrored in x.
        let m = self.split_cell([x[1], x[0]], y);
        Deviation {
            interior: d.interior.max(m.interior),
            bottom: d.bottom.max(m.bottom),
            top: d.top.max(m.top),
            left: d.left.max(m.right),
            right: d.right.max(m.left),
            diagonal: d.diagonal.max(m.diagonal),
        }
    }

    /// [`Window::sub_cell`] for the `(x0, y0)-(x1, y1)` split.
    fn split_cell(&self, x: [f64; 2], y: [f64; 2]) -> Deviation {
        let cells = ((x[1] - x[0]).abs() + 2.0) * ((y[1] - y[0]).abs() + 2.0);
        if cells.is_nan() || cells > MAX_WINDOW_TEXELS as f64 {
            let r = self.range;
            return Deviation {
                interior: r,
                bottom: r,
                top: r,
                left: r,
                right: r,
                diagonal: r,
            };
        }
        // The cell lines crossed between a and b (either order), as
        // fractions of the way from a, ascending, with both ends.
        let lines = |a: f64, b: f64| {
            let (l, h) = (a.min(b), a.max(b));
            let mut v = vec![0.0];
            let mut k = l.floor() + 1.0;
            while k < h {
                v.push((k - a) / (b - a));
                k += 1.0;
            }
            v.push(1.0);
            v.sort_by(f64::total_cmp);
            v
        };
        let (sx, sy) = (x[1] - x[0], y[1] - y[0]);
        let at = |tx: f64, ty: f64| self.h(x[0] + tx * sx, y[0] + ty * sy);
        let (h00, h10, h01, h11) = (at(0.0, 0.0), at(1.0, 0.0), at(0.0, 1.0), at(1.0, 1.0));
        let interp = |tx: f64, ty: f64| {
            if ty <= tx {
                h00 + (h10 - h00) * tx + (h11 - h10) * ty
            } else {
                h00 + (h11 - h01) * tx + (h01 - h00) * ty
            }
        };
        let (tu, tv) = (lines(x[0], x[1]), lines(y[0], y[1]));
        let mut d = Deviation::default();
        for &ty in &tv {
            for &tx in &tu {
                let e = (at(tx, ty) - interp(tx, ty)).abs();
                d.interior = d.interior.max(e);
                if ty == 0.0 {
                    d.bottom = d.bottom.max(e);
                }
                if ty == 1.0 {
                    d.top = d.top.max(e);
                }
                if tx == 0.0 {
                    d.left = d.left.max(e);
                }
                if tx == 1.0 {
                    d.right = d.right.max(e);
                }
            }
        }
        // The diagonal: crossings of both families of cell lines, and
        // between consecutive crossings (one cell, where `h - I h` along it
        // is a quadratic in t) the quadratic's turning point where it lies
        // inside, found from the ends and the middle.
        let mut ts: Vec<f64> = tu.iter().chain(tv.iter()).copied().collect();
        ts.sort_by(f64::total_cmp);
        ts.dedup();
        let e_at = |t: f64| at(t, t) - (h00 + (h11 - h00) * t);
        let mut extremes: Vec<f64> = ts.iter().map(|&t| e_at(t)).collect();
        for p in ts.windows(2) {
            let (e0, em, e1) = (e_at(p[0]), e_at(0.5 * (p[0] + p[1])), e_at(p[1]));
            // e(s) = e0 + b s + a s^2 on s in 0..1.
            let a = 2.0 * e0 - 4.0 * em + 2.0 * e1;
            let b = -3.0 * e0 + 4.0 * em - e1;
            extremes.push(em);
            if a.abs() > 1e-300 {
                let s = -b / (2.0 * a);
                if s > 0.0 && s < 1.0 {
                    extremes.push(e_at(p[0] + s * (p[1] - p[0])));
                }
            }
        }
        for e in extremes {
            d.diagonal = d.diagonal.max(e.abs());
            d.interior = d.interior.max(e.abs());
        }
        // Off the rectangle's grid the triangle pieces' extremes lie on the
        // diagonal's crossings too (sampled above); values within rounding
        // are a linear patch.
        for v in [
            &mut d.interior,
            &mut d.bottom,
            &mut d.top,
            &mut d.left,
            &mut d.right,
            &mut d.diagonal,
        ] {
            *v = if *v <= 1e-12 { 0.0 } else { *v * (1.0 + 1e-9) };
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::height_map::{BitDepth, HeightMap};
    use crate::surface::sample::sample_bilinear;
    use glam::DVec2;

    fn grid(nu: u32, nv: u32) -> PatchGrid {
        PatchGrid::regular(nu, nv, [0.0, 0.0], [1.0, 1.0], [false, false])
    }

    #[test]
    fn linear_and_constant_maps_bound_to_zero() {
        let constant = HeightMap::from_fn(32, 32, BitDepth::Sixteen, |_, _| 0.4).unwrap();
        let b = TessBound::build(&constant, AddressMode::Clamp, &grid(4, 4));
        assert!(b.values.iter().flatten().all(|v| *v == 0.0));
        // A ramp is linear between the texel centres; clamping flattens
        // the outer half texel, so only the inner quads see a plane.
        let ramp = HeightMap::from_fn(32, 32, BitDepth::Sixteen, |i, j| {
            0.01 * i as f64 + 0.005 * j as f64
        })
        .unwrap();
        let b = TessBound::build(&ramp, AddressMode::Clamp, &grid(4, 4));
        for k in 0..LEVELS {
            for (i, j) in [(1, 1), (1, 2), (2, 1), (2, 2)] {
                let e = b.get(k, i, j)[INTERIOR];
                // The 16-bit quantisation of a ramp leaves at most an LSB.
                assert!(e <= 2.5 / 65535.0, "level {k} quad ({i}, {j}): {e}");
            }
        }
        let corner = b.get(0, 0, 0)[INTERIOR];
        assert!(corner > 1e-3, "the clamped border bends the ramp: {corner}");
    }

    /// The probe's figure at a power of two is the table's (each quad's
    /// interior and diagonal are raised from that quad alone); between
    /// the powers it is the figure of the level's own sub-cells, 0 on a
    /// linear map's inner quads at any level.
    #[test]
    fn the_probe_at_a_power_of_two_is_the_tables_figure() {
        let map = HeightMap::from_fn(24, 24, BitDepth::Sixteen, |i, j| {
            ((i as f64 * 0.7).sin() * (j as f64 * 0.45).cos()) * 0.5 + 0.5
        })
        .unwrap();
        let g = grid(3, 3);
        let b = TessBound::build(&map, AddressMode::Repeat, &g);
        let probe = LevelProbe::new(&map, AddressMode::Repeat, &g);
        for k in 0..LEVELS {
            for (i, j) in [(0, 0), (1, 2), (2, 1)] {
                let d = probe.quad(i, j, 1 << k);
                let t = b.get(k, i, j);
                assert_eq!(
                    [d.interior, d.diagonal],
                    [t[INTERIOR], t[DIAGONAL]],
                    "level {k}"
                );
                assert!(d.bottom <= t[ALONG_U] && d.left <= t[ALONG_V], "level {k}");
            }
        }
        let three = probe.quad(1, 1, 3);
        assert!(three.interior > 0.0 && three.interior < probe.quad(1, 1, 1).interior);
        let ramp = HeightMap::from_fn(32, 32, BitDepth::Sixteen, |i, j| {
            0.01 * i as f64 + 0.005 * j as f64
        })
        .unwrap();
        let probe = LevelProbe::new(&ramp, AddressMode::Clamp, &grid(4, 4));
        for level in [1, 3, 5, 7] {
            let e = probe.quad(1, 2, level).interior;
            assert!(e <= 2.5 / 65535.0, "level {level}: {e}");
        }
    }

    #[test]
    fn the_edge_figure_is_the_interpolants_and_falls_with_the_level() {
        let map = HeightMap::from_fn(16, 16, BitDepth::Sixteen, |i, j| {
            ((i as f64 * 0.7).sin() * (j as f64 * 0.45).cos()) * 0.5 + 0.5
        })
        .unwrap();
        let g = grid(2, 2);
        let b = TessBound::build(&map, AddressMode::Repeat, &g);
        let h = |uv: DVec2| sample_bilinear(&map, uv, AddressMode::Repeat);
        for k in 0..LEVELS {
            let l = 1u32 << k;
            // Along the bottom edge of quad (0, 0) at level l: the linear
            // interpolant between the l + 1 edge vertices against h.
            let mut worst = 0.0_f64;
            for s in 0..l {
                let (ua, ub) = (0.5 * s as f64 / l as f64, 0.5 * (s + 1) as f64 / l as f64);
                for t in 0..=64 {
                    let f = t as f64 / 64.0;
                    let u = ua + (ub - ua) * f;
                    let lin = h(DVec2::new(ua, 0.0)) * (1.0 - f) + h(DVec2::new(ub, 0.0)) * f;
                    worst = worst.max((h(DVec2::new(u, 0.0)) - lin).abs());
                }
            }
            let e = b.get(k, 0, 0)[ALONG_U];
            assert!(worst <= e + 1e-12, "level {l}: {worst} > {e}");
            assert!(
                e <= worst + 1e-9,
                "level {l}: {e} > {worst}: exact along an edge"
            );
            assert!(b.get(k, 0, 0)[INTERIOR] >= e);
            // One segment per texel and finer: far below the coarsest.
            if l >= 16 {
                assert!(b.get(k, 0, 0)[INTERIOR] < 0.25 * b.get(0, 0, 0)[INTERIOR]);
            }
        }
    }

    #[test]
    fn an_aligned_quad_grid_puts_the_kinks_on_its_segments_and_bounds_each_direction() {
        // Varies along v only, with a kink at every texel centre.
        let map = HeightMap::from_fn(32, 32, BitDepth::Sixteen, |_, j| ((j * 7) % 5) as f64 / 4.0)
            .unwrap();
        let aligned = PatchGrid::aligned([0.0; 2], [1.0; 2], [false; 2], [32, 32], [8.0, 8.0]);
        assert_eq!((aligned.nu, aligned.nv), (5, 5));
        assert!((aligned.line(0, 1) - 0.5 / 32.0).abs() < 1e-15);
        assert!((aligned.line(0, 2) - 8.5 / 32.0).abs() < 1e-15);
        let b = TessBound::build(&map, AddressMode::Repeat, &aligned);
        assert_eq!(b.anisotropic.len(), 25);
        for (q, a) in b.anisotropic.iter().enumerate() {
            for (ku, row) in a.iter().enumerate() {
                for (kv, x) in row.iter().enumerate() {
                    // Nothing varies along u: its level changes nothing.
                    assert!((x - a[0][kv]).abs() < 1e-12, "quad {q} ({ku}, {kv})");
                }
            }
            // The inner quads span 8 texels: one segment per texel along v
            // puts a vertex on every kink, exactly.
            let (i, j) = (q % 5, q / 5);
            if (1..4).contains(&i) && (1..4).contains(&j) {
                assert_eq!(a[0][3], 0.0, "quad {q}");
                assert!(a[0][2] > 0.05, "quad {q}: {}", a[0][2]);
                assert_eq!(b.get(3, i as u32, j as u32)[INTERIOR], a[3][3]);
            }
        }
        // The regular grid of the same map (lines on texel edges) cuts
        // every kink at one segment per texel.
        let regular = PatchGrid {
            quads: true,
            ..grid(4, 4)
        };
        let r = TessBound::build(&map, AddressMode::Repeat, &regular);
        assert!(r.anisotropic.iter().all(|a| a[0][3] > 0.05));
    }

    #[test]
    fn a_sub_cell_inside_one_cell_is_the_split_cells_worst_diagonal() {
        let map = HeightMap::from_fn(8, 8, BitDepth::Sixteen, |i, j| {
            ((i as f64 * 1.3).sin() * (j as f64 * 0.9).cos()) * 0.5 + 0.5
        })
        .unwrap();
        let texels: Vec<f64> = (0..8)
            .flat_map(|j| (0..8).map(move |i| (i, j)))
            .map(|(i, j)| map.fetch(i, j))
            .collect();
        let w = Window {
            texels: &texels,
            w: 8,
            h: 8,
            address: AddressMode::Repeat,
            range: 1.0,
        };
        for (x, y) in [
            ([2.0, 3.0], [4.0, 5.0]),
            ([2.25, 2.5], [4.5, 4.625]),
            ([5.0, 5.125], [1.875, 2.0]),
        ] {
            let fast = w.sub_cell(x, y, true);
            let a = w.split_cell(x, y);
            let m = w.split_cell([x[1], x[0]], y);
            let general = a.interior.max(m.interior);
            assert!(
                (fast.interior - general).abs() <= 1e-9 * general.max(1e-12),
                "{x:?} {y:?}: {} against {general}",
                fast.interior
            );
            assert_eq!(
                (fast.bottom, fast.top, fast.left, fast.right),
                (0.0, 0.0, 0.0, 0.0)
            );
        }
    }

    /// The level-1 figure of each diagonal is the largest deviation of
    /// `h` from that split's two triangles (dense samples never exceed it
    /// and come within a hair of it), the worse one is the table's level-1
    /// interior, and on a bumpy map the two differ.
    #[test]
    fn the_level_one_figures_are_each_splits_largest_deviation() {
        let map = HeightMap::from_fn(16, 16, BitDepth::Sixteen, |i, j| {
            ((i as f64 * 1.7).sin() * (j as f64 * 1.1 + 0.3).cos()) * 0.5 + 0.5
        })
        .unwrap();
        let g = PatchGrid::aligned([0.0; 2], [1.0; 2], [false; 2], [16, 16], [2.0, 2.0]);
        let b = TessBound::build(&map, AddressMode::Repeat, &g);
        assert_eq!(b.level_one.len(), (g.nu * g.nv) as usize);
        let h = |x: f64, y: f64| {
            sample_bilinear(
                &map,
                DVec2::new((x + 0.5) / 16.0, (y + 0.5) / 16.0),
                AddressMode::Repeat,
            )
        };
        let mut differ = 0;
        for qj in 1..g.nv - 1 {
            for qi in 1..g.nu - 1 {
                let x0 = g.line(0, qi) * 16.0 - 0.5;
                let y0 = g.line(1, qj) * 16.0 - 0.5;
                let (c00, c10, c01, c11) = (
                    h(x0, y0),
                    h(x0 + 2.0, y0),
                    h(x0, y0 + 2.0),
                    h(x0 + 2.0, y0 + 2.0),
                );
                let (mut major, mut minor) = (0.0f64, 0.0f64);
                let n = 256;
                for b_ in 0..=n {
                    for a_ in 0..=n {
                        let (s, t) = (a_ as f64 / n as f64, b_ as f64 / n as f64);
                        let v = h(x0 + 2.0 * s, y0 + 2.0 * t);
                        let along_major = if t <= s {
                            c00 + (c10 - c00) * s + (c11 - c10) * t
                        } else {
                            c00 + (c11 - c01) * s + (c01 - c00) * t
                        };
                        let along_minor = if s + t <= 1.0 {
                            c00 + (c10 - c00) * s + (c01 - c00) * t
                        } else {
                            c11 + (c01 - c11) * (1.0 - s) + (c10 - c11) * (1.0 - t)
                        };
                        major = major.max((v - along_major).abs());
                        minor = minor.max((v - along_minor).abs());
                    }
                }
                let q = (qj * g.nu + qi) as usize;
                let [fa, fb] = b.level_one[q];
                for (sampled, figure) in [(major, fa), (minor, fb)] {
                    assert!(
                        sampled <= figure + 1e-12,
                        "quad {q}: sampled {sampled} > {figure}"
                    );
                    assert!(
                        figure <= sampled * 1.001 + 1e-9,
                        "quad {q}: {figure} far above {sampled}"
                    );
                }
                let worse = b.anisotropic[q][0][0];
                assert!(
                    (worse - fa.max(fb)).abs() <= 1e-9 * worse.max(1e-12),
                    "quad {q}"
                );
                differ += usize::from(fa.min(fb) < 0.75 * fa.max(fb));
            }
        }
        assert!(
            differ >= 5,
            "{differ} quads whose better split is under 3/4 of the worse"
        );
    }

    #[test]
    fn closed_seams_read_one_value_on_both_sides() {
        let map = HeightMap::from_fn(16, 8, BitDepth::Eight, |i, j| {
            ((i * 7 + j * 3) % 5) as f64 / 4.0
        })
        .unwrap();
        let g = PatchGrid {
            closed_u: true,
            closed_v: true,
            ..grid(4, 2)
        };
        let b = TessBound::build(&map, AddressMode::Repeat, &g);
        for k in 0..LEVELS {
            for j in 0..=2 {
                assert_eq!(b.get(k, 0, j)[ALONG_V], b.get(k, 4, j)[ALONG_V]);
            }
            for i in 0..=4 {
                assert_eq!(b.get(k, i, 0)[ALONG_U], b.get(k, i, 2)[ALONG_U]);
            }
        }
    }
}
