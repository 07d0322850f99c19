//! The maximum-mipmap pyramid of a height map (Tevs, Ihrke & Seidel 2008),
//! over the **cells between texel centres**, as the ground truth's min/max
//! pyramid is (src/reference/plane.rs): technique `maxmip`'s precomputed map,
//! traversed by `glsl/maxmip/main.frag`.
//!
//! # Cells and address modes
//! In texel-centre coordinates `X = u W - 0.5` cell `i` spans `[i, i + 1]`
//! between the centres of texels `resolve(i)` and `resolve(i + 1)`, and the
//! bilinear patch over it stays within the max of those four texels. One
//! period of the address mode holds `P` cells per axis: repeat `W` (cell
//! `W - 1` wraps to texel 0), mirror-repeat `2 W` (the mirrored copy is its
//! own set of cells), clamp `W + 1` (cells `-1 ..= W - 1`, stored at local
//! index `c = i + 1`; beyond the edge centres the clamped patch is flat, so
//! the shader stretches the first and last cell to infinity). uv tiling
//! needs nothing here: the shader walks the unwrapped plane period by period
//! (tile `k` holds cells `k P ..`), so a tiled or mirrored material shares
//! one pyramid.
//!
//! # Layout
//! Level 0 is padded to a square of side `Q` (the next power of two of the
//! larger `P`; padding holds 0, below every height, so it never raises a
//! node); level `L` has side `Q >> L`, node `(x, y)` covering level-0 cells
//! `x 2^L .. (x + 1) 2^L`, up to the single root at `log2 Q`. The levels are
//! packed in one texture of `3 Q / 2 x Q` texels (one mip level, read with
//! `texelFetch`): level 0 at `(0, 0)`, level `L >= 1` at
//! `(Q, Q - (Q >> (L - 1)))`. Texels are the height map's raw UNORM integers
//! in its own format (R8 or R16), so a node's max reads exactly as the
//! texels it bounds.

use super::height_map::{BitDepth, HeightMap};
use super::sample::AddressMode;

/// A built pyramid: the atlas texels, row-major, `width() x height()`.
#[derive(Clone, Debug, PartialEq)]
pub struct MaxMip {
    /// Cells per period along u and v.
    pub cells: [u32; 2],
    /// Side of the padded level 0 (a power of two).
    pub side: u32,
    /// Bit depth of the source height map, and so of the atlas texels (R8 or R16 UNORM).
    pub bits: BitDepth,
    /// The atlas texels, row-major, [`MaxMip::size`] wide and high: raw UNORM integers in the map's
    /// own format (only the low 8 bits used for R8).
    pub texels: Vec<u16>,
}

/// Cells per period of `mode` on an axis of `texels` texels.
pub fn cells(mode: AddressMode, texels: u32) -> u32 {
    match mode {
        AddressMode::Repeat => texels,
        AddressMode::MirrorRepeat => 2 * texels,
        AddressMode::Clamp => texels + 1,
    }
}

/// The padded side of a pyramid for a `w x h` map in `mode`.
pub fn side(mode: AddressMode, w: u32, h: u32) -> u32 {
    cells(mode, w).max(cells(mode, h)).next_power_of_two()
}

/// The atlas size `[3 Q / 2, Q]` (at least 2 x 1).
pub fn atlas_size(side: u32) -> [u32; 2] {
    [side + (side / 2).max(1), side]
}

/// Levels of the pyramid, the root included: `log2 Q + 1`.
pub fn levels(side: u32) -> u32 {
    side.trailing_zeros() + 1
}

/// Atlas origin of level `level`.
pub fn level_origin(side: u32, level: u32) -> [u32; 2] {
    if level == 0 {
        [0, 0]
    } else {
        [side, side - (side >> (level - 1))]
    }
}

/// The first unwrapped cell index of local cell 0.
fn first_cell(mode: AddressMode) -> i64 {
    match mode {
        AddressMode::Clamp => -1,
        _ => 0,
    }
}

impl MaxMip {
    /// Builds the pyramid of `map` addressed with `mode`: level 0 holds each cell's max over its
    /// four corner texels, each level above the max of four children; padding cells are 0.
    pub fn build(map: &HeightMap, mode: AddressMode) -> MaxMip {
        let (w, h) = (map.width(), map.height());
        let p = [cells(mode, w), cells(mode, h)];
        let q = side(mode, w, h);
        let [aw, ah] = atlas_size(q);
        let mut texels = vec![0u16; aw as usize * ah as usize];
        let at = |x: u32, y: u32| y as usize * aw as usize + x as usize;
        let texel = |i: i64, n: u32| mode.resolve(i, n);
        for cy in 0..p[1] {
            let j = first_cell(mode) + i64::from(cy);
            let (ja, jb) = (texel(j, h), texel(j + 1, h));
            for cx in 0..p[0] {
                let i = first_cell(mode) + i64::from(cx);
                let (ia, ib) = (texel(i, w), texel(i + 1, w));
                let m = map
                    .raw(ia, ja)
                    .max(map.raw(ib, ja))
                    .max(map.raw(ia, jb))
                    .max(map.raw(ib, jb));
                texels[at(cx, cy)] = m;
            }
        }
        for level in 1..levels(q) {
            let [ox, oy] = level_origin(q, level);
            let [px, py] = level_origin(q, level - 1);
            let n = q >> level;
            for y in 0..n {
                for x in 0..n {
                    let child = |dx: u32, dy: u32| texels[at(px + 2 * x + dx, py + 2 * y + dy)];
                    let m = child(0, 0)
                        .max(child(1, 0))
                        .max(child(0, 1))
                        .max(child(1, 1));
                    texels[at(ox + x, oy + y)] = m;
                }
            }
        }
        MaxMip {
            cells: p,
            side: q,
            bits: map.bits(),
            texels,
        }
    }

    /// `[width, height]` of the atlas.
    pub fn size(&self) -> [u32; 2] {
        atlas_size(self.side)
    }

    /// The max of level `level`'s node `(x, y)`.
    pub fn node(&self, level: u32, x: u32, y: u32) -> u16 {
        let [ox, oy] = level_origin(self.side, level);
        self.texels[(oy + y) as usize * self.size()[0] as usize + (ox + x) as usize]
    }

    /// Texel bytes as the height map uploads them (R8 or R16 UNORM, LE).
    pub fn bytes(&self) -> Vec<u8> {
        match self.bits {
            BitDepth::Eight => self.texels.iter().map(|v| *v as u8).collect(),
            BitDepth::Sixteen => self.texels.iter().flat_map(|v| v.to_le_bytes()).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn odd_map() -> HeightMap {
        HeightMap::from_fn(5, 3, BitDepth::Sixteen, |i, j| {
            f64::from((i * 7919 + j * 104729 + i * j * 31) % 65536) / 65535.0
        })
        .unwrap()
    }

    #[test]
    fn every_node_is_the_max_of_the_cells_it_covers() {
        let map = odd_map();
        for mode in [
            AddressMode::Repeat,
            AddressMode::MirrorRepeat,
            AddressMode::Clamp,
        ] {
            let m = MaxMip::build(&map, mode);
            assert_eq!(m.cells, [cells(mode, 5), cells(mode, 3)]);
            assert_eq!(m.side, cells(mode, 5).next_power_of_two());
            let cell_max = |cx: u32, cy: u32| {
                let (i, j) = (
                    first_cell(mode) + i64::from(cx),
                    first_cell(mode) + i64::from(cy),
                );
                [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)]
                    .map(|(a, b)| map.raw(mode.resolve(a, 5), mode.resolve(b, 3)))
                    .into_iter()
                    .max()
                    .unwrap()
            };
            for level in 0..levels(m.side) {
                let n = m.side >> level;
                for y in 0..n {
                    for x in 0..n {
                        let mut want = 0;
                        for cy in (y << level)..((y + 1) << level).min(m.cells[1]) {
                            for cx in (x << level)..((x + 1) << level).min(m.cells[0]) {
                                want = want.max(cell_max(cx, cy));
                            }
                        }
                        assert_eq!(m.node(level, x, y), want, "{mode:?} L{level} ({x}, {y})");
                    }
                }
            }
            let root = m.node(levels(m.side) - 1, 0, 0);
            assert_eq!(root, *map.texels().iter().max().unwrap());
        }
    }

    #[test]
    fn levels_pack_without_overlap() {
        for q in [1u32, 2, 8, 256] {
            let [w, h] = atlas_size(q);
            let mut used = vec![false; (w * h) as usize];
            for level in 0..levels(q) {
                let [ox, oy] = level_origin(q, level);
                let n = q >> level;
                for y in 0..n {
                    for x in 0..n {
                        let k = ((oy + y) * w + ox + x) as usize;
                        assert!(!used[k], "q {q} level {level} overlaps");
                        used[k] = true;
                    }
                }
            }
        }
    }
}
