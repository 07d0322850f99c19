//! The relaxed cone map of a height map (Policarpo & Oliveira, GPU Gems 3
//! ch. 18, 2007): technique `cone-step`'s precomputed map, read by
//! `glsl/cone-step/main.frag`.
//!
//! # Cells, apex and cone
//! Like the max-mip pyramid ([`super::maxmip`]) the map is over the **cells
//! between texel centres**: in texel-centre coordinates `X = u W - 0.5` cell
//! `i` spans `[i, i + 1]`, its bilinear patch bounded by the max `a` of its
//! four corner texels. One period of the address mode holds `P` cells per
//! axis ([`super::maxmip::cells`]: repeat `W`, mirror-repeat `2 W`, clamp
//! `W + 1` with local index `c = i + 1`). Heights are in `[0, 1]`, distances
//! in texels, so a cone ratio is texels per unit of height and one map
//! serves any height scale, tiling and view.
//!
//! The cone of cell `C` with ratio `c` is the region
//! `K = { (x, z) : z >= a, dist(x, C) <= c (z - a) }` (`dist` the Euclidean
//! distance to the cell's square). A ray standing above `a` anywhere over
//! `C` and descending with `k` texels per unit of height stays in `K` for a
//! descent of `c (z - a) / (k + c)` (the cone step).
//!
//! # Relaxed, and robust
//! Dummer's conservative cone keeps `K` free of relief. Policarpo's relaxed
//! cone only asks that a ray entering `K` from above crosses the relief at
//! most once inside it, so the step may end below the surface and a short
//! binary search finds the one crossing. The published computation shoots a
//! finite set of rays (from the top of the source texel through each other
//! texel) and marches them with a fixed step; the later robustness work
//! lists what that misses: features thinner than the march step (the ray
//! crosses a thin wall twice between samples and the cone is left too wide),
//! cones read at a point that is not the apex (filtered or nearest lookups
//! between texels), and steps that start below the apex. This map is
//! computed so that none of these can happen, with its own sufficient
//! condition instead of sampled rays:
//!
//! - A descending ray that has crossed into the relief leaves it again only
//!   at a point `E` where the surface falls along the ray's horizontal
//!   direction `u` (`grad h . u < 0`: the ray rises relative to it). If no
//!   such point of a ray starting over `C` lies in `K`, every ray segment in
//!   `K` crosses at most once. So `c` is the largest ratio keeping out of
//!   `K` every cell `D` that (a) rises above `a` (its corner max `M > a`) and
//!   (b) can fall away from `C`: its patch's `dh/dx` (linear in y, so its
//!   corner differences bound it) takes the sign that falls along the x
//!   component of some direction from `C` to `D`, or the same for y. Then
//!   `c = min dist(C, D) / (M - a)` over those cells. Every cell is tested
//!   (no ray sampling: a one-texel spike or wall counts like any other), with
//!   bounds (the cell max, the box distance) that only make the cone
//!   narrower, never wider.
//! - The cone is per cell and valid from anywhere over it, so the shader
//!   reads it with `texelFetch` at the cell the ray stands over: no
//!   interpolated cone is ever wider than the cells'.
//! - A ray below its cell's apex takes no cone step: the shader solves that
//!   cell's bilinear patch exactly (the truth's cell test) and moves on to
//!   the next cell.
//!
//! The front faces of bumps (rising away from `C`) and flat cells do not
//! limit the cone, which is what makes it relaxed: on bricks a mortar cell's
//! cone reaches over the next brick's near wall to its far one.
//!
//! # Storage
//! One R16 UNORM texel per cell, `P` wide and high: `code = floor(65535
//! sqrt(min(c, C_MAX) / C_MAX))` (the square root spends the precision on
//! narrow cones, as the paper does; the floor keeps the decoded ratio at or
//! below the computed one), decoded as `C_MAX (code / 65535)^2`. Flat
//! regions and cells no relief rises above get [`C_MAX`].
//!
//! # Build and cache
//! Rows in parallel with rayon (feature `parallel`; sequential otherwise,
//! the same texels), with a ring search per cell around it that stops once
//! no farther cell can narrow the cone. Cached on disk by the map's content
//! and address mode ([`cache_key`], `<cache>/<key>.cone`) and per process in
//! memory ([`cone_map_for`]).

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

use super::height_map::{BitDepth, HeightMap};
use super::maxmip;
use super::sample::AddressMode;
use crate::io::ContentHash;

/// The widest cone stored, texels per unit of height.
pub const C_MAX: f64 = 64.0;

/// Bumped whenever the map's meaning or layout changes (retires old cache
/// files).
const VERSION: u32 = 1;

/// A cache file: this magic, the SHA-256 of the payload, then the payload
/// (key, cells, texels). Format 2 added the checksum; format 1 is a miss.
const MAGIC: &[u8; 8] = b"ASPCONE2";

/// A built cone map: `cells[0] x cells[1]` R16 UNORM codes, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct ConeMap {
    /// Cells per period along u and v (the texture's size).
    pub cells: [u32; 2],
    /// Encoded cone ratios, row-major.
    pub texels: Vec<u16>,
    /// The cache key it was built for.
    pub key: u64,
}

/// Where a cone map came from, and what it took.
#[derive(Clone, Debug)]
pub struct ConeBuilt {
    /// "built", "memory cache" or "disk cache".
    pub source: &'static str,
    /// Seconds spent building (or loading) it in this call.
    pub seconds: f64,
    /// Threads the build ran on (1 when it came from a cache or without
    /// the `parallel` feature).
    pub threads: usize,
}

/// Encodes a cone ratio (texels per unit height) as its R16 UNORM code.
pub fn encode(c: f64) -> u16 {
    let v = (c.clamp(0.0, C_MAX) / C_MAX).sqrt() * 65535.0;
    v.floor().clamp(0.0, 65535.0) as u16
}

/// Decodes a code to its cone ratio (at most the ratio encoded).
pub fn decode(code: u16) -> f64 {
    let v = f64::from(code) / 65535.0;
    C_MAX * v * v
}

/// The first unwrapped cell index of local cell 0.
fn first_cell(mode: AddressMode) -> i64 {
    match mode {
        AddressMode::Clamp => -1,
        _ => 0,
    }
}

/// A cell's corner max and where its patch can fall: bit 0 `dh/dx < 0`
/// somewhere, 1 `dh/dx > 0`, 2 `dh/dy < 0`, 3 `dh/dy > 0`.
#[derive(Clone, Copy)]
struct Cell {
    max: u16,
    falls: u8,
    /// The patch's steepest slope (raw units per texel): at a corner, as
    /// `|grad h|` is convex over the cell.
    slope: f64,
}

fn cell_table(map: &HeightMap, mode: AddressMode) -> (Vec<Cell>, [u32; 2]) {
    let (w, h) = (map.width(), map.height());
    let p = [maxmip::cells(mode, w), maxmip::cells(mode, h)];
    let mut cells = Vec::with_capacity(p[0] as usize * p[1] as usize);
    for cy in 0..p[1] {
        let j = first_cell(mode) + i64::from(cy);
        let (ja, jb) = (mode.resolve(j, h), mode.resolve(j + 1, h));
        for cx in 0..p[0] {
            let i = first_cell(mode) + i64::from(cx);
            let (ia, ib) = (mode.resolve(i, w), mode.resolve(i + 1, w));
            let h00 = i32::from(map.raw(ia, ja));
            let h10 = i32::from(map.raw(ib, ja));
            let h01 = i32::from(map.raw(ia, jb));
            let h11 = i32::from(map.raw(ib, jb));
            // dh/dx is h10 - h00 at the cell's first row, h11 - h01 at its
            // last and linear between; dh/dy likewise.
            let (dx0, dx1) = (h10 - h00, h11 - h01);
            let (dy0, dy1) = (h01 - h00, h11 - h10);
            let mut falls = 0u8;
            if dx0 < 0 || dx1 < 0 {
                falls |= 1;
            }
            if dx0 > 0 || dx1 > 0 {
                falls |= 2;
            }
            if dy0 < 0 || dy1 < 0 {
                falls |= 4;
            }
            if dy0 > 0 || dy1 > 0 {
                falls |= 8;
            }
            let corner = |a: i32, b: i32| f64::from(a).hypot(f64::from(b));
            let slope = corner(dx0, dy0)
                .max(corner(dx0, dy1))
                .max(corner(dx1, dy0))
                .max(corner(dx1, dy1));
            cells.push(Cell {
                max: h00.max(h10).max(h01).max(h11) as u16,
                falls,
                slope,
            });
        }
    }
    (cells, p)
}

/// Whether a cell with `falls` at offset `(dx, dy)` from the source cell can
/// fall away from it (see the module documentation).
fn falls_away(falls: u8, dx: i64, dy: i64) -> bool {
    let along = |d: i64, neg: u8, pos: u8| match d.signum() {
        1 => falls & neg != 0,
        -1 => falls & pos != 0,
        _ => falls & (neg | pos) != 0,
    };
    along(dx, 1, 2) || along(dy, 4, 8)
}

struct Search<'a> {
    cells: &'a [Cell],
    p: [u32; 2],
    periodic: bool,
    /// The highest max of any cell that can fall at all.
    falling_max: u16,
    full: f64,
    /// `1 / G` texels per unit height, `G` the field's steepest slope: no
    /// point rises above `a` faster than that from the cell (below).
    floor: f64,
}

impl Search<'_> {
    fn local(&self, c: i64, axis: usize) -> usize {
        let n = i64::from(self.p[axis]);
        if self.periodic {
            c.rem_euclid(n) as usize
        } else {
            c.clamp(0, n - 1) as usize
        }
    }

    /// The cone ratio of local cell `(cx, cy)`, texels per unit height.
    fn cone(&self, cx: u32, cy: u32) -> f64 {
        let a = self.cells[cy as usize * self.p[0] as usize + cx as usize].max;
        if self.falling_max <= a {
            return C_MAX;
        }
        let headroom = f64::from(self.falling_max - a) / self.full;
        let mut best = C_MAX;
        if self.floor >= best {
            return best;
        }
        let (cx, cy) = (i64::from(cx), i64::from(cy));
        let mut r: i64 = 1;
        // A cell on ring r (Chebyshev radius) lies at least r - 1 texels
        // away and rises at most `headroom` above a.
        while ((r - 1) as f64) < best * headroom && best > self.floor {
            for dy in -r..=r {
                let step = if dy.abs() == r { 1 } else { 2 * r as usize };
                for dx in (-r..=r).step_by(step) {
                    let ly = self.local(cy + dy, 1);
                    let lx = self.local(cx + dx, 0);
                    let d = self.cells[ly * self.p[0] as usize + lx];
                    if d.max <= a || !falls_away(d.falls, dx, dy) {
                        continue;
                    }
                    let gx = (dx.abs() - 1).max(0) as f64;
                    let gy = (dy.abs() - 1).max(0) as f64;
                    // A point E of the cell at box distance delta >= the
                    // cell's from C rises at most M - a above a, and at most
                    // G delta (h is G-Lipschitz and C's nearest point lies
                    // at or below a): delta / (h(E) - a) is at least both.
                    let ratio = ((gx * gx + gy * gy).sqrt() * self.full / f64::from(d.max - a))
                        .max(self.floor);
                    if ratio < best {
                        best = ratio;
                    }
                }
            }
            r += 1;
        }
        best
    }
}

impl ConeMap {
    /// Builds the cone map of `map` in `mode` (rows in parallel with the
    /// `parallel` feature).
    pub fn build(map: &HeightMap, mode: AddressMode) -> ConeMap {
        Self::build_with(map, mode, true)
    }

    /// [`ConeMap::build`], on one thread when `parallel` is false (the same
    /// texels either way).
    pub fn build_with(map: &HeightMap, mode: AddressMode, parallel: bool) -> ConeMap {
        let (cells, p) = cell_table(map, mode);
        let falling_max = cells
            .iter()
            .filter(|c| c.falls != 0)
            .map(|c| c.max)
            .max()
            .unwrap_or(0);
        let steepest = cells.iter().map(|c| c.slope).fold(0.0, f64::max);
        let full = match map.bits() {
            BitDepth::Eight => 255.0,
            BitDepth::Sixteen => 65535.0,
        };
        let search = Search {
            floor: if steepest > 0.0 {
                full / steepest
            } else {
                C_MAX
            },
            cells: &cells,
            p,
            periodic: mode != AddressMode::Clamp,
            falling_max,
            full,
        };
        let row = |cy: u32| -> Vec<u16> {
            (0..p[0])
                .map(|cx| encode(search.cone(cx, cy)))
                .collect::<Vec<u16>>()
        };
        let rows: Vec<Vec<u16>> = rows_of(p[1], parallel, &row);
        ConeMap {
            cells: p,
            texels: rows.into_iter().flatten().collect(),
            key: cache_key(map, mode),
        }
    }

    /// The decoded cone ratio of local cell `(x, y)`.
    pub fn cone(&self, x: u32, y: u32) -> f64 {
        decode(self.texels[y as usize * self.cells[0] as usize + x as usize])
    }

    /// Texture bytes (R16 UNORM, little-endian).
    pub fn bytes(&self) -> Vec<u8> {
        self.texels.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    fn to_file(&self) -> Vec<u8> {
        let mut payload = Vec::with_capacity(16 + 2 * self.texels.len());
        payload.extend_from_slice(&self.key.to_le_bytes());
        payload.extend_from_slice(&self.cells[0].to_le_bytes());
        payload.extend_from_slice(&self.cells[1].to_le_bytes());
        payload.extend_from_slice(&self.bytes());
        let mut out = Vec::with_capacity(40 + payload.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&crate::io::sha256(&payload));
        out.extend_from_slice(&payload);
        out
    }

    /// A map in [`ConeMap::to_file`]'s bytes; `None` for another format,
    /// a bad size or a payload whose checksum does not match.
    fn from_file(bytes: &[u8]) -> Option<ConeMap> {
        let (digest, rest) = bytes.strip_prefix(MAGIC)?.split_at_checked(32)?;
        if crate::io::sha256(rest)[..] != digest[..] {
            log::warn!("a cached cone map's checksum does not match (corrupt); building it again");
            return None;
        }
        let word = |at: usize, n: usize| rest.get(at..at + n);
        let key = u64::from_le_bytes(word(0, 8)?.try_into().ok()?);
        let w = u32::from_le_bytes(word(8, 4)?.try_into().ok()?);
        let h = u32::from_le_bytes(word(12, 4)?.try_into().ok()?);
        let body = rest.get(16..)?;
        if body.len() as u64 != 2 * u64::from(w) * u64::from(h) {
            return None;
        }
        let texels = body
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]))
            .collect();
        Some(ConeMap {
            cells: [w, h],
            texels,
            key,
        })
    }
}

#[cfg(feature = "parallel")]
fn rows_of(n: u32, parallel: bool, row: &(dyn Fn(u32) -> Vec<u16> + Sync)) -> Vec<Vec<u16>> {
    use rayon::prelude::*;
    if parallel {
        (0..n).into_par_iter().map(row).collect()
    } else {
        (0..n).map(row).collect()
    }
}

#[cfg(not(feature = "parallel"))]
fn rows_of(n: u32, _parallel: bool, row: &(dyn Fn(u32) -> Vec<u16> + Sync)) -> Vec<Vec<u16>> {
    (0..n).map(row).collect()
}

fn build_threads() -> usize {
    #[cfg(feature = "parallel")]
    {
        rayon::current_num_threads()
    }
    #[cfg(not(feature = "parallel"))]
    {
        1
    }
}

/// The cache key of `map`'s cone map in `mode`.
pub fn cache_key(map: &HeightMap, mode: AddressMode) -> u64 {
    let mut h = ContentHash::new();
    h.write(b"cone-map");
    h.write(&VERSION.to_le_bytes());
    h.write(&C_MAX.to_bits().to_le_bytes());
    h.write(&map.width().to_le_bytes());
    h.write(&map.height().to_le_bytes());
    h.write(&[u8::from(map.bits() == BitDepth::Sixteen)]);
    h.write(&mode.shader_id().to_le_bytes());
    for v in map.texels() {
        h.write(&v.to_le_bytes());
    }
    h.finish().0
}

/// The cone maps built in this process, by key (a few at most).
fn memory() -> &'static Mutex<HashMap<u64, Arc<ConeMap>>> {
    static CACHE: OnceLock<Mutex<HashMap<u64, Arc<ConeMap>>>> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

const MEMORY_CACHE: usize = 8;

fn load(path: &Path, key: u64, cells: [u32; 2]) -> Option<ConeMap> {
    let bytes = crate::io::read_binary_input(path).ok()?;
    ConeMap::from_file(&bytes).filter(|m| m.key == key && m.cells == cells)
}

/// The cone map of `map` in `mode`: from this process's memory cache, from
/// `cache_dir` on disk (`<key>.cone`), or built (and then written there; a
/// cache that cannot be written is only slower next time).
pub fn cone_map_for(
    map: &HeightMap,
    mode: AddressMode,
    cache_dir: Option<&Path>,
) -> (Arc<ConeMap>, ConeBuilt) {
    let start = Instant::now();
    let key = cache_key(map, mode);
    let cells = [
        maxmip::cells(mode, map.width()),
        maxmip::cells(mode, map.height()),
    ];
    let done = |m: Arc<ConeMap>, source, threads| {
        (
            m,
            ConeBuilt {
                source,
                seconds: start.elapsed().as_secs_f64(),
                threads,
            },
        )
    };
    if let Some(m) = memory().lock().ok().and_then(|c| c.get(&key).cloned()) {
        return done(m, "memory cache", 1);
    }
    let path = cache_dir.map(|d| d.join(format!("{key:016x}.cone")));
    let (m, source, threads) = match path.as_deref().and_then(|p| load(p, key, cells)) {
        Some(m) => (Arc::new(m), "disk cache", 1),
        None => {
            let m = Arc::new(ConeMap::build(map, mode));
            if let Some(p) = &path {
                if let Some(dir) = p.parent() {
                    let _ = std::fs::create_dir_all(dir);
                }
                let _ = crate::io::write_atomic(p, &m.to_file());
            }
            (m, "built", build_threads())
        }
    };
    if let Ok(mut c) = memory().lock() {
        if c.len() >= MEMORY_CACHE {
            c.clear();
        }
        c.insert(key, m.clone());
    }
    done(m, source, threads)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small map with a block, a one-texel spike, a thin ridge, a band
    /// across the map and a noisy strip on a flat ground.
    fn features() -> HeightMap {
        HeightMap::from_fn(24, 16, BitDepth::Sixteen, |i, j| {
            let hash = ((i * 7919 + j * 104729 + i * j * 31) % 97) as f64 / 97.0;
            if i == 3 && j == 2 {
                1.0
            } else if j == 9 && (4..10).contains(&i) {
                0.8
            } else if (12..14).contains(&j) {
                0.7
            } else if (12..17).contains(&i) && (3..7).contains(&j) {
                0.6
            } else if i < 2 {
                0.1 * hash
            } else {
                0.05
            }
        })
        .unwrap()
    }

    /// A depth-map-like map: a sloped ground, a plateau and a pillar behind
    /// one-texel cliffs, and "no data" zeros (a square hole, a row and
    /// scattered dropouts), as a stereo depth map has.
    fn cliffs() -> HeightMap {
        HeightMap::from_fn(24, 16, BitDepth::Sixteen, |i, j| {
            let dropout = (i * 13 + j * 7) % 17 == 0;
            if dropout || (16..20).contains(&i) && (2..6).contains(&j) || j == 11 {
                0.0
            } else if (3..5).contains(&i) && (3..5).contains(&j) {
                1.0
            } else if (6..13).contains(&i) && (2..9).contains(&j) {
                0.7 + 0.02 * i as f64
            } else {
                0.3 + 0.01 * j as f64
            }
        })
        .unwrap()
    }

    fn bilinear(map: &HeightMap, mode: AddressMode, x: f64, y: f64) -> f64 {
        let (fx, fy) = (x.floor(), y.floor());
        let (tx, ty) = (x - fx, y - fy);
        let (i, j) = (fx as i64, fy as i64);
        let t = |a: i64, b: i64| {
            f64::from(map.raw(mode.resolve(a, map.width()), mode.resolve(b, map.height())))
                / 65535.0
        };
        let top = t(i, j) * (1.0 - tx) + t(i + 1, j) * tx;
        let bottom = t(i, j + 1) * (1.0 - tx) + t(i + 1, j + 1) * tx;
        top * (1.0 - ty) + bottom * ty
    }

    /// Every cone step from anywhere over a cell, above its apex, in many
    /// directions and slopes, crosses the relief at most once (sampled
    /// densely along the step): the relaxed property, thin features
    /// included, and on cliffs and "no data" zeros.
    #[test]
    fn every_cone_step_crosses_the_relief_at_most_once() {
        every_step_crosses_at_most_once(&features(), true);
        // On cliffs the cones are narrow: the property is checked, no step
        // need cross.
        every_step_crosses_at_most_once(&cliffs(), false);
    }

    /// With `relaxed`, some steps must end inside the relief.
    fn every_step_crosses_at_most_once(map: &HeightMap, relaxed: bool) {
        for mode in [
            AddressMode::Repeat,
            AddressMode::MirrorRepeat,
            AddressMode::Clamp,
        ] {
            let m = ConeMap::build(map, mode);
            let mut steps = 0u64;
            let mut crossed = 0u64;
            for cy in 0..m.cells[1] {
                for cx in 0..m.cells[0] {
                    let c = m.cone(cx, cy);
                    let (ux, uy) = (
                        first_cell(mode) + i64::from(cx),
                        first_cell(mode) + i64::from(cy),
                    );
                    let a = [(0, 0), (1, 0), (0, 1), (1, 1)]
                        .map(|(dx, dy)| bilinear(map, mode, (ux + dx) as f64, (uy + dy) as f64))
                        .into_iter()
                        .fold(0.0, f64::max);
                    for s in 0..16 {
                        let f = f64::from(s);
                        let (px, py) = (
                            ux as f64 + 0.1 + 0.8 * (f * 0.37).fract(),
                            uy as f64 + 0.1 + 0.8 * (f * 0.61).fract(),
                        );
                        let z = a + (1.0 - a) * (0.05 + 0.9 * (f * 0.23).fract()) + 1e-9;
                        let angle = f * 0.7;
                        let k = [0.5, 4.0, 30.0, 200.0][s as usize % 4];
                        let descent = c * (z - a) / (k + c);
                        let (dx, dy) = (angle.cos() * k, angle.sin() * k);
                        let mut inside = false;
                        let mut crossings = 0;
                        let n = 1500;
                        for q in 0..=n {
                            let t = descent * f64::from(q) / f64::from(n);
                            let now = z - t <= bilinear(map, mode, px + t * dx, py + t * dy);
                            if now != inside {
                                crossings += 1;
                                inside = now;
                            }
                        }
                        steps += 1;
                        crossed += u64::from(crossings > 0);
                        assert!(
                            crossings <= 1,
                            "{mode:?} cell ({cx}, {cy}) cone {c}: {crossings} crossings"
                        );
                    }
                }
            }
            // The cones are relaxed: some steps do end inside the relief.
            assert!(
                crossed > 0 || !relaxed,
                "{mode:?}: no step crossed ({steps} steps)"
            );
        }
    }

    #[test]
    fn codes_never_widen_a_cone_and_builds_agree() {
        for c in [0.0, 1e-4, 0.3, 1.0, 7.5, 63.9, 64.0, 1e9] {
            assert!(decode(encode(c)) <= c.min(C_MAX), "{c}");
        }
        let map = features();
        for mode in [AddressMode::Repeat, AddressMode::Clamp] {
            assert_eq!(
                ConeMap::build_with(&map, mode, true),
                ConeMap::build_with(&map, mode, false)
            );
        }
    }

    #[test]
    fn the_disk_cache_returns_what_was_built() {
        let dir = std::env::temp_dir().join(format!("asperity-cone-{}", std::process::id()));
        let map = features();
        let m = ConeMap::build(&map, AddressMode::MirrorRepeat);
        let path = dir.join("x.cone");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(&path, m.to_file()).unwrap();
        assert_eq!(load(&path, m.key, m.cells), Some(m.clone()));
        assert_eq!(load(&path, m.key ^ 1, m.cells), None);
        std::fs::write(&path, &m.to_file()[..20]).unwrap();
        assert_eq!(load(&path, m.key, m.cells), None);
        // One bit flipped anywhere past the magic: a miss, never a hit.
        let good = m.to_file();
        for at in [8, 39, 40, 50, good.len() - 1] {
            let mut bad = good.clone();
            bad[at] ^= 0x10;
            std::fs::write(&path, &bad).unwrap();
            assert_eq!(load(&path, m.key, m.cells), None, "bit flipped at {at}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
