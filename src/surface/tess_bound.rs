//! The error bound of tess-displacement's `mode = "error"`: for every edge
//! and patch of the regular patch grid and every candidate level
//! `L = 1, 2, 4 .. 64`, how far the piecewise-linear tessellated height can
//! stray from the bilinear `h`, in height units (the renderer multiplies by
//! `s` and adds the base surface's chord error).
//!
//! # The bound
//! Split a grid quad into `L x L` sub-cells. For a sub-cell, its *window*
//! is the sub-cell grown by one sub-cell on every side, clipped to the
//! quad. The cell lines between texel centres cut the window into
//! rectangles on each of which `h - a` is bilinear for any affine `a`, so
//! `max |h - a|` over the window is reached on the grid of the window's
//! sides and the cell lines inside it: fit `a` there (least squares) and
//! let `E` be its largest residual there, `max |h - a|` over the window
//! exactly (sub-texel windows included, so the bound keeps falling past one
//! segment per texel). Any triangle with its vertices on `h` and inside the window has
//! a linear interpolant `I h` with `|h - I h| <= |h - a| + |I (a - h)| <=
//! 2 E` (`I a = a`, and `I` is a convex mix of vertex values), so `2 E` is
//! the sub-cell's bound. A linear (or constant) height gives `E = 0`.
//!
//! A patch's interior at level `L` takes the largest bound of its quad's
//! sub-cells; an edge takes the largest bound of the sub-cells along it in
//! both quads beside it (the strip that the triangles touching the edge
//! lie in at that level, the transition triangles to a finer inner ring
//! included). The windows at level `2 L` lie inside those at level `L`.
//!
//! Windows larger than [`MAX_WINDOW_TEXELS`] take the map's whole range
//! (`h - (min + max) / 2` is at most half of it): sound, and only reached
//! on a pathologically tiled base whose patches span thousands of texels.

use super::sample::{AddressMode, TexelSource};

/// Candidate levels `1 << k` for `k < LEVELS`: 1, 2, 4 .. 64.
pub const LEVELS: usize = 7;

/// The most cells a window spans before the map's range stands in.
pub const MAX_WINDOW_TEXELS: usize = 1 << 16;

/// The regular patch grid the bound is laid out on: `nu x nv` quads over
/// the unwrapped uv rectangle `lo..hi`; vertex `(i, j)` sits at
/// `lo + (hi - lo) (i / nu, j / nv)` (`scene::mesh`'s grid), quad `(i, j)`
/// is split along its `(i, j)-(i + 1, j + 1)` diagonal.
#[derive(Clone, Copy, Debug, PartialEq)]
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
}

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
        let texels: Vec<f64> = (0..h)
            .flat_map(|j| (0..w).map(move |i| (i, j)))
            .map(|(i, j)| map.fetch(i, j))
            .collect();
        let (lo_h, hi_h) = texels
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let range = (hi_h - lo_h).max(0.0);
        let sampler = Window {
            texels: &texels,
            w,
            h,
            address,
            range,
        };
        let mut out = TessBound {
            grid,
            values: vec![[0.0; 4]; LEVELS * (nu as usize + 1) * (nv as usize + 1)],
        };
        let du = (grid.hi[0] - grid.lo[0]) / f64::from(nu);
        let dv = (grid.hi[1] - grid.lo[1]) / f64::from(nv);
        for qj in 0..nv {
            for qi in 0..nu {
                // The quad in texel coordinates (x = u W - 0.5).
                let x0 = (grid.lo[0] + du * f64::from(qi)) * f64::from(w) - 0.5;
                let y0 = (grid.lo[1] + dv * f64::from(qj)) * f64::from(h) - 0.5;
                let mut parent: Vec<f64> = Vec::new();
                for k in 0..LEVELS {
                    let l = 1u32 << k;
                    let sx = du * f64::from(w) / f64::from(l);
                    let sy = dv * f64::from(h) / f64::from(l);
                    let mut level = Vec::with_capacity((l * l) as usize);
                    let mut interior = 0.0_f64;
                    let (mut bottom, mut top, mut left, mut right, mut diag) =
                        (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
                    for b in 0..l {
                        for a in 0..l {
                            let (a0, a1) = (a.saturating_sub(1), (a + 2).min(l));
                            let (b0, b1) = (b.saturating_sub(1), (b + 2).min(l));
                            // The window lies inside its parent's at level
                            // l / 2, whose bound holds here too (and a
                            // parent bound of 0, a flat or linear window,
                            // needs no fit).
                            let up = if k > 0 {
                                parent[((b / 2) * (l / 2) + a / 2) as usize]
                            } else {
                                f64::INFINITY
                            };
                            let e = if up == 0.0 {
                                0.0
                            } else {
                                sampler
                                    .bound(
                                        [x0 + sx * f64::from(a0), x0 + sx * f64::from(a1)],
                                        [y0 + sy * f64::from(b0), y0 + sy * f64::from(b1)],
                                    )
                                    .min(up)
                            };
                            level.push(e);
                            interior = interior.max(e);
                            if b == 0 {
                                bottom = bottom.max(e);
                            }
                            if b == l - 1 {
                                top = top.max(e);
                            }
                            if a == 0 {
                                left = left.max(e);
                            }
                            if a == l - 1 {
                                right = right.max(e);
                            }
                            if a == b {
                                diag = diag.max(e);
                            }
                        }
                    }
                    parent = level;
                    let mut raise = |i: u32, j: u32, c: usize, v: f64| {
                        let n = out.index(k, i, j);
                        out.values[n][c] = out.values[n][c].max(v);
                    };
                    raise(qi, qj, INTERIOR, interior);
                    raise(qi, qj, DIAGONAL, diag);
                    raise(qi, qj, ALONG_U, bottom);
                    raise(qi, qj + 1, ALONG_U, top);
                    raise(qi, qj, ALONG_V, left);
                    raise(qi + 1, qj, ALONG_V, right);
                }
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

/// The texels of one map, read as the sampler does.
struct Window<'a> {
    texels: &'a [f64],
    w: u32,
    h: u32,
    address: AddressMode,
    range: f64,
}

impl Window<'_> {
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

    /// `2 E` over the window `x` x `y` (texel coordinates).
    ///
    /// The cell lines `x, y` integer cut the window into rectangles on each
    /// of which `h - a` is bilinear for any affine `a`, so its extremes over
    /// the window lie on the grid of the window's sides and the cell lines
    /// inside it: `a` is fitted there by least squares and `E` is its
    /// largest residual there, which is `max |h - a|` over the window
    /// exactly.
    fn bound(&self, x: [f64; 2], y: [f64; 2]) -> f64 {
        if !(x[0].is_finite() && x[1].is_finite() && y[0].is_finite() && y[1].is_finite()) {
            return self.range;
        }
        let (nx, ny) = ((x[1] - x[0]).abs() + 3.0, (y[1] - y[0]).abs() + 3.0);
        if nx * ny > MAX_WINDOW_TEXELS as f64 {
            return self.range;
        }
        let lines = |a: f64, b: f64| {
            let mut v = vec![a];
            let mut k = a.floor() + 1.0;
            while k < b {
                v.push(k);
                k += 1.0;
            }
            if b > a {
                v.push(b);
            }
            v
        };
        let (xs, ys) = (lines(x[0], x[1]), lines(y[0], y[1]));
        let (cx, cy) = (0.5 * (x[0] + x[1]), 0.5 * (y[0] + y[1]));
        let mut values = Vec::with_capacity(xs.len() * ys.len());
        // Normal equations of h ~ c0 + c1 dx + c2 dy.
        let (mut n, mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut sh, mut sxh, mut syh) = (0.0, 0.0, 0.0);
        for &py in &ys {
            for &px in &xs {
                let v = self.h(px, py);
                let (dx, dy) = (px - cx, py - cy);
                values.push(v);
                n += 1.0;
                sx += dx;
                sy += dy;
                sxx += dx * dx;
                sxy += dx * dy;
                syy += dy * dy;
                sh += v;
                sxh += dx * v;
                syh += dy * v;
            }
        }
        let c = solve3(
            [[n, sx, sy], [sx, sxx, sxy], [sy, sxy, syy]],
            [sh, sxh, syh],
        )
        .unwrap_or([sh / n, 0.0, 0.0]);
        let mut e = 0.0_f64;
        let mut at = 0;
        for &py in &ys {
            for &px in &xs {
                let fit = c[0] + c[1] * (px - cx) + c[2] * (py - cy);
                e = e.max((values[at] - fit).abs());
                at += 1;
            }
        }
        // A hair over 2 E for the rounding of the sums; a residual within
        // the rounding of the values themselves is a linear window.
        if e <= 1e-12 {
            return 0.0;
        }
        (2.0 * e * (1.0 + 1e-9)).min(self.range)
    }
}

/// Solves the symmetric 3x3 system `m c = r` (Cramer's rule); `None` when
/// it is singular (a window one point wide), where the mean stands in.
fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(m);
    let scale = m[0][0] * m[1][1] * m[2][2];
    if d.is_nan() || d.abs() <= 1e-12 * scale.abs() || d == 0.0 {
        return None;
    }
    let mut out = [0.0; 3];
    for (k, slot) in out.iter_mut().enumerate() {
        let mut mk = m;
        for row in 0..3 {
            mk[row][k] = r[row];
        }
        *slot = det(mk) / d;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::sample::sample_bilinear;
    use crate::surface::{BitDepth, HeightMap};
    use glam::DVec2;

    fn grid(nu: u32, nv: u32) -> PatchGrid {
        PatchGrid {
            nu,
            nv,
            lo: [0.0, 0.0],
            hi: [1.0, 1.0],
            closed_u: false,
            closed_v: false,
        }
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

    #[test]
    fn the_bound_covers_the_interpolant_and_shrinks_with_the_level() {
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
            assert!(worst <= e, "level {l}: {worst} > {e}");
            assert!(b.get(k, 0, 0)[INTERIOR] >= e);
            if k > 0 {
                assert!(
                    b.get(k, 0, 0)[INTERIOR] <= b.get(k - 1, 0, 0)[INTERIOR] + 1e-12,
                    "level {l}"
                );
            }
        }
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
