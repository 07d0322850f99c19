//! CPU replays of per-pixel searches on a plane seen from outside
//! (draw mode 0, no extras), counting what the shader's cost counters count
//! (glsl/common/cost.glsl): texel fetches, gathers and search steps
//! (`asp_iterations`). They follow `glsl/pom/main.frag` (layer mode 0, the
//! view angle's layer count) and `glsl/maxmip/main.frag`'s
//! `asp_maxmip_trace` (its start level bounded by the start cell's relief,
//! its candidate cells read by `asp_maxmip_cell`) operation for operation in f32, from the pixel's
//! rasterised uv (the analysis target's, bit for bit the shader's) and the
//! march direction computed on the CPU in f64 from the camera (the
//! shader's comes from interpolated view vectors, so it differs in its last
//! bits). Every decision the search takes records how far its operands
//! were from the other outcome relative to their scale (`margin`, see
//! [`relative`]): a pixel whose smallest margin is below the caller's
//! tolerance may legitimately take the other branch on the GPU, every other
//! pixel must count the same.

use asperity::surface::maxmip::MaxMip;
use asperity::surface::sample::{AddressMode, gradient_bilinear_f32, sample_bilinear_f32};
use asperity::surface::{BitDepth, HeightMap};
use glam::{DVec2, DVec3, IVec2, Vec2};

/// What one fragment's search read and how many steps it took.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Counts {
    /// `texelFetch`es.
    pub fetches: u32,
    /// `textureGather`s.
    pub gathers: u32,
    /// Search steps (`asp_iterations`).
    pub steps: u32,
}

/// How the fragment stage reads a height cell and shades: with
/// `ASP_HEIGHT_GATHER` a bilinear height is one gather and the texel-normal
/// shading four, otherwise four and twelve fetches; an albedo map adds one
/// bilinear (four fetches).
#[derive(Clone, Copy, Debug)]
pub struct Reads {
    /// `ASP_HEIGHT_GATHER` is defined.
    pub gather: bool,
    /// The material has an albedo map (`ASP_ALBEDO_MAP`).
    pub albedo_map: bool,
}

impl Reads {
    fn height(&self, c: &mut Counts) {
        if self.gather {
            c.gathers += 1;
        } else {
            c.fetches += 4;
        }
    }

    /// The finish: the texel-normal shading (the default `shading`) and
    /// the albedo.
    fn finish(&self, c: &mut Counts) {
        if self.gather {
            c.gathers += 4;
        } else {
            c.fetches += 12;
        }
        if self.albedo_map {
            c.fetches += 4;
        }
    }
}

/// One pixel's ray as the shell-riding family marches it (mode 0): the
/// rasterised uv, the march direction in uv per unit of normalised depth
/// and `V . n`.
#[derive(Clone, Copy, Debug)]
pub struct PlaneRay {
    pub uv0: Vec2,
    pub dir: Vec2,
    pub cos: f32,
}

/// The ray through the plane point at `uv0` (the shell is the base: z0 = 1)
/// from `eye`, for a plane with world-space `p` (at uv0), `n`, `pu`, `pv`
/// and height scale `s`: dir = -s J^-1 V_perp / max(cos, 1/64)
/// (glsl/common/relief.glsl, asp_relief_march_dir).
pub fn plane_ray(
    uv0: Vec2,
    p: DVec3,
    n: DVec3,
    pu: DVec3,
    pv: DVec3,
    eye: DVec3,
    s: f64,
) -> PlaneRay {
    let v = (eye - p).normalize();
    let cos = v.dot(n);
    let v_perp = v - cos * n;
    let det = n.dot(pu.cross(pv));
    let grad_u = pv.cross(n) / det;
    let grad_v = n.cross(pu) / det;
    let dir = -s * DVec2::new(v_perp.dot(grad_u), v_perp.dot(grad_v)) / cos.max(1.0 / 64.0);
    PlaneRay {
        uv0,
        dir: dir.as_vec2(),
        cos: cos as f32,
    }
}

/// Nonzero scales below this count as this (an absolute margin of float
/// rounding beside the relative one).
const FLOOR: f32 = 1e-3;

/// How far `diff` (a decision's operands' difference) is from flipping,
/// relative to `scale`, how much the difference moves per unit of relative
/// error in the ray's direction: a t along the ray by itself, a height gap
/// by the height's gradient along the ray's offset, a layer count by its
/// dependence on V . n. A decision whose operands do not depend on the
/// direction (scale 0: the rasterised uv, a flat cell) is exact.
fn relative(diff: f32, scale: f32) -> f32 {
    if scale == 0.0 {
        return f32::INFINITY;
    }
    diff.abs() / scale.abs().max(FLOOR)
}

/// The smallest margin of a fragment's decisions, and which decision.
#[derive(Clone, Copy, Debug)]
pub struct Margin {
    pub value: f32,
    pub decision: &'static str,
}

impl Margin {
    fn new() -> Margin {
        Margin {
            value: f32::INFINITY,
            decision: "none",
        }
    }

    /// Records `decision`, `diff` from flipping at `scale` ([`relative`]).
    fn note(&mut self, decision: &'static str, diff: f32, scale: f32) {
        let m = relative(diff, scale);
        if m < self.value {
            *self = Margin { value: m, decision };
        }
    }
}

/// A replayed fragment: its counts and the smallest margin of its decisions.
#[derive(Clone, Copy, Debug)]
pub struct Replayed {
    pub counts: Counts,
    pub margin: Margin,
}

/// pom with the view angle's layer count (layer mode 0) between `n_min`
/// and `n_max` layers, measurement sampling.
pub fn pom(
    map: &HeightMap,
    mode: AddressMode,
    ray: &PlaneRay,
    n_min: i32,
    n_max: i32,
    reads: Reads,
) -> Replayed {
    let mut c = Counts::default();
    let cv = ray.cos.clamp(0.0, 1.0);
    let nf = n_max as f32 * (1.0 - cv) + n_min as f32 * cv;
    // int() truncates: a count near an integer may round either way.
    let mut margin = Margin::new();
    margin.note("layer count", nf - nf.round(), (n_max - n_min) as f32 * cv);
    let n = (nf as i32).clamp(n_min, n_max);
    for i in 0..=n {
        let l = i as f32 / n as f32;
        let uv = ray.uv0 + l * ray.dir;
        let h = sample_bilinear_f32(map, uv, mode);
        c.steps += 1;
        reads.height(&mut c);
        let g = l - (1.0 - h);
        // The gap moves with the sample's offset l dir (at i = 0 the uv is
        // the rasterised one, exact on both sides).
        let slope = gradient_bilinear_f32(map, uv, mode).dot(ray.dir) * l;
        margin.note("layer gap", g, slope);
        if g >= 0.0 {
            break;
        }
    }
    reads.finish(&mut c);
    Replayed { counts: c, margin }
}

/// The max pyramid's node value as the shader's `texelFetch` decodes it.
fn node(mip: &MaxMip, level: i32, n: IVec2) -> f32 {
    let max = match mip.bits {
        BitDepth::Eight => 255.0,
        BitDepth::Sixteen => 65535.0,
    };
    (f64::from(mip.node(level as u32, n.x as u32, n.y as u32)) / max) as f32
}

const BIG: f32 = 1e20;
const NODE_PAD: f32 = 1e-6;
const ROOT_PAD: f32 = 1e-6;

/// How a leaf's root window moves with the ray's direction: the entry
/// `t0`, the exit's scale (0 where the exit is the slab's end, t = 1),
/// and whether the patch is flat (its hit height, so its hit t, is then
/// the same for any direction).
struct Window {
    t0: f32,
    exit_scale: f32,
    flat: bool,
}

impl Window {
    /// Notes root `t` (from t0) against the window [lo, hi].
    fn note(&self, m: &mut Margin, t: f32, lo: f32, hi: f32) {
        let hit = if self.flat { 0.0 } else { self.t0 + t.abs() };
        m.note("root window", t - lo, hit.max(self.t0));
        m.note("root window", hi - t, hit.max(self.exit_scale));
    }
}

/// `asp_maxmip_root`: the smallest root of a t^2 + b t + c in [lo, hi]
/// (t counted from the node's entry), noting the margin of each root it
/// tests to the window in `m`.
fn root(a: f32, b: f32, c: f32, lo: f32, hi: f32, w: &Window, m: &mut Margin) -> bool {
    let mut edge = |t: f32| w.note(m, t, lo, hi);
    if a == 0.0 {
        if b == 0.0 {
            return c == 0.0 && lo.max(0.0) <= hi;
        }
        let t = -c / b;
        edge(t);
        return t >= lo && t <= hi;
    }
    let disc = b * b - 4.0 * a * c;
    m.note("root discriminant", disc, b * b);
    if disc.is_nan() || disc < 0.0 {
        return false;
    }
    let q = -0.5 * (b + if b < 0.0 { -disc.sqrt() } else { disc.sqrt() });
    let r1 = q / a;
    let r2 = if q != 0.0 { c / q } else { r1 };
    let (near, far) = (r1.min(r2), r1.max(r2));
    let mut edge = |t: f32| w.note(m, t, lo, hi);
    edge(near);
    if near >= lo && near <= hi {
        return true;
    }
    edge(far);
    far >= lo && far <= hi
}

/// What both maxmip replays set up from the ray, as the shader's traces do:
/// the map's texels and the pyramid's cells (one period), its top level,
/// the ray in texel-centre coordinates (x0 + t d, z0 + t dz), its axes'
/// signs and inverse, and the tile k holding its start (base: the tile's
/// first cell).
struct Walk {
    texels: IVec2,
    cells: IVec2,
    top: i32,
    x0: Vec2,
    d: Vec2,
    z0: f32,
    dz: f32,
    p: Vec2,
    dir: IVec2,
    moving: [bool; 2],
    ahead: [bool; 2],
    inv_d: Vec2,
    k: IVec2,
    base: Vec2,
}

impl Walk {
    fn new(map: &HeightMap, mip: &MaxMip, mode: AddressMode, ray: &PlaneRay) -> Walk {
        assert_ne!(
            mode,
            AddressMode::Clamp,
            "the replay walks periodic maps only"
        );
        let texels = IVec2::new(map.width() as i32, map.height() as i32);
        let cells = IVec2::new(mip.cells[0] as i32, mip.cells[1] as i32);
        let size = texels.as_vec2();
        let x0 = ray.uv0 * size - 0.5;
        let d = ray.dir * size;
        let p = cells.as_vec2();
        let sign = |x: f32| (x > 0.0) as i32 - (x < 0.0) as i32;
        let moving = [d.x != 0.0, d.y != 0.0];
        let k = IVec2::new((x0.x / p.x).floor() as i32, (x0.y / p.y).floor() as i32);
        Walk {
            texels,
            cells,
            top: mip.side.trailing_zeros() as i32,
            x0,
            d,
            z0: 1.0,
            dz: -1.0,
            p,
            dir: IVec2::new(sign(d.x), sign(d.y)),
            moving,
            ahead: [d.x > 0.0, d.y > 0.0],
            inv_d: Vec2::new(
                if moving[0] { 1.0 / d.x } else { 0.0 },
                if moving[1] { 1.0 / d.y } else { 0.0 },
            ),
            k,
            base: k.as_vec2() * p,
        }
    }
}

/// maxmip's traversal of the whole slab (mode 0: from the shell at t = 0 to
/// the lowest level at t = 1) with its default budget, measurement sampling,
/// on a `repeat` or `mirror-repeat` map; then the finish.
pub fn maxmip(
    map: &HeightMap,
    mip: &MaxMip,
    mode: AddressMode,
    ray: &PlaneRay,
    budget: i32,
    reads: Reads,
) -> Replayed {
    let Walk {
        texels,
        cells,
        top,
        x0,
        d,
        z0,
        dz,
        p,
        dir,
        moving,
        ahead,
        inv_d,
        mut k,
        mut base,
    } = Walk::new(map, mip, mode, ray);
    let mut c = Counts::default();
    let mut margin = Margin::new();
    let reach = d.x.abs().max(d.y.abs());
    let msb = |v: i32| {
        if v <= 0 {
            -1
        } else {
            31 - v.leading_zeros() as i32
        }
    };
    let mut level = (msb(reach.min(1e9) as i32) + 1).clamp(0, top);
    // The start level steps where int(reach) crosses a power of two.
    let floor = reach.floor();
    if (floor as i32).count_ones() == 1 {
        margin.note("start level", reach - floor, reach);
    }
    if (floor as i32 + 1).count_ones() == 1 {
        margin.note("start level", floor + 1.0 - reach, reach);
    }
    // `asp_maxmip_cell`: a cell's four corner heights, one gather or four
    // fetches.
    let cell = |n: IVec2, c: &mut Counts| {
        let ta = corner(mode, texels, cells, n);
        let tb = corner(mode, texels, cells, n + 1);
        let f = |i: i32, j: i32| map.value(i as u32, j as u32) as f32;
        reads.height(c);
        (f(ta.x, ta.y), f(tb.x, ta.y), f(ta.x, tb.y), f(tb.x, tb.y))
    };
    let start = (x0 - base).floor();
    let c0 = IVec2::new(start.x as i32, start.y as i32).clamp(IVec2::ZERO, cells - 1);
    // A descending ray (every ray here: dz = -1) starts no higher than the
    // level whose nodes span the cells it crosses falling to the relief
    // under its start.
    let (h00, h10, h01, h11) = cell(c0, &mut c);
    let f = (x0 - (base + c0.as_vec2())).clamp(Vec2::ZERO, Vec2::ONE);
    let mix = |a: f32, b: f32, t: f32| a * (1.0 - t) + b * t;
    let h0 = mix(mix(h00, h10, f.x), mix(h01, h11, f.x), f.y);
    let fall = (z0 - h0).max(0.0) * reach / -dz;
    // The bound steps where int(fall) crosses a power of two.
    let floor = fall.floor();
    if (floor as i32).count_ones() == 1 {
        margin.note("start cell", fall - floor, fall.max(1.0));
    }
    if (floor as i32 + 1).count_ones() == 1 {
        margin.note("start cell", floor + 1.0 - fall, fall.max(1.0));
    }
    level = level.min(msb(fall.min(1e9) as i32) + 1);
    let mut n = c0 >> level;
    let mut t = 0.0f32;
    // The traversal ran off the slab (ASP_MAXMIP_MISS): only then does the
    // shader sample the end's height (a hit or a spent budget does not).
    let mut missed = false;
    for it in 0..1024 {
        if it >= budget {
            break;
        }
        c.steps += 1;
        let first = n << level;
        let last = ((n + 1) << level).min(cells);
        let lo = base + first.as_vec2();
        let hi = base + last.as_vec2();
        let exit = |a: usize| {
            if moving[a] {
                ((if ahead[a] { hi[a] } else { lo[a] }) - x0[a]) * inv_d[a]
            } else {
                BIG
            }
        };
        let exits = Vec2::new(exit(0), exit(1));
        let te = exits.x.min(exits.y).min(1.0).max(t);
        let zmin = (z0 + t * dz).min(z0 + te * dz);
        let h = node(mip, level, n);
        c.fetches += 1;
        // At the slab's end (te = 1, not an exit) zmin is the end's z.
        let end = exits.min_element() >= 1.0;
        margin.note(
            "node test",
            zmin - (h + NODE_PAD),
            if end { 0.0 } else { te * dz },
        );
        let below = zmin <= h + NODE_PAD;
        if below && level > 0 {
            level -= 1;
            let ch = 2 * n;
            let upper_first = (ch + 1) << level;
            let mid = base + upper_first.as_vec2();
            let t_mid = (mid - x0) * inv_d;
            let mut upper = [false; 2];
            for a in 0..2 {
                upper[a] = if moving[a] {
                    margin.note("child", t - t_mid[a], t.abs().max(t_mid[a].abs()));
                    (t >= t_mid[a]) == ahead[a]
                } else {
                    x0[a] >= mid[a]
                } && upper_first[a] < cells[a];
            }
            n = ch + IVec2::new(upper[0] as i32, upper[1] as i32);
            continue;
        }
        if below {
            // The candidate cell, solved after the walk found it; where it
            // holds no root the shader resumes past it without a step.
            let (h00, h10, h01, h11) = cell(n, &mut c);
            let (ca, cb, cc, ce) = (h00, h10 - h00, h01 - h00, h00 - h10 - h01 + h11);
            let pxy = (x0 - (base + n.as_vec2())) + t * d;
            let z = z0 + t * dz;
            let qa = -ce * d.x * d.y;
            let qb = dz - (cb * d.x + cc * d.y + ce * (pxy.x * d.y + pxy.y * d.x));
            let qc = z - (ca + cb * pxy.x + cc * pxy.y + ce * pxy.x * pxy.y);
            let window = Window {
                t0: t,
                exit_scale: if end { 0.0 } else { te },
                flat: cb == 0.0 && cc == 0.0 && ce == 0.0,
            };
            if root(
                qa,
                qb,
                qc,
                -ROOT_PAD,
                te - t + ROOT_PAD,
                &window,
                &mut margin,
            ) {
                break;
            }
        }
        margin.note("slab end", exits.min_element() - 1.0, 1.0);
        if te >= 1.0 {
            missed = true;
            break;
        }
        let old = n;
        for a in 0..2 {
            // The axis whose exit is te crosses exactly; the other is a
            // decision (a ray through a node's corner crosses both).
            if exits[a] != te {
                margin.note("exit face", exits[a] - te, exits[a].abs().max(te.abs()));
            }
            if exits[a] <= te {
                n[a] += dir[a];
            }
        }
        t = te;
        let count = (cells - 1) >> level;
        let below_tile = n.cmplt(IVec2::ZERO);
        let above_tile = n.cmpgt(count);
        if below_tile.any() || above_tile.any() {
            k += IVec2::new(above_tile.x as i32, above_tile.y as i32)
                - IVec2::new(below_tile.x as i32, below_tile.y as i32);
            base = k.as_vec2() * p;
            level = top;
            n = IVec2::ZERO;
            continue;
        }
        if level < top && ((n >> 1) != (old >> 1)) {
            level += 1;
            n = n >> 1;
        }
    }
    if missed {
        // Only rounding gets here on the whole slab (lambda = 1 is inside):
        // the end's inside test samples the height once more.
        c.steps += 1;
        reads.height(&mut c);
    }
    reads.finish(&mut c);
    Replayed { counts: c, margin }
}

/// `asp_maxmip_may_root` (`ASP_MAXMIP_MAYBE_ROOT`): whether the quadratic
/// in tau from the cell's entry t may have a root in [lo, hi], noting each
/// comparison's margin. The quadratic is the ray's gap over the patch, so
/// its value at a window end moves with the ray's direction through the
/// patch under that point (`slope`: the patch's height change per unit
/// t of the ray, an upper bound) and, where that end is an entry or exit
/// face (not the shell's t = 0 or the slab's t = 1), through the end's t.
fn may_root(
    (qa, qb, qc): (f32, f32, f32),
    lo: f32,
    hi: f32,
    t: f32,
    slope: f32,
    exit_moves: bool,
    m: &mut Margin,
) -> bool {
    const MAYBE: f32 = 1e-5;
    let f_lo = (qa * lo + qb) * lo + qc;
    let f_hi = (qa * hi + qb) * hi + qc;
    let two_a = 2.0 * qa;
    let scale = |x: f32, moves: bool| {
        let at = t + x;
        let face = if moves {
            ((two_a * x + qb) * at).abs()
        } else {
            0.0
        };
        slope * at.abs() + face
    };
    let (low, s) = if f_lo <= f_hi {
        (f_lo, scale(lo, t > 0.0))
    } else {
        (f_hi, scale(hi, exit_moves))
    };
    m.note("may root", low - MAYBE, s);
    let inner = qa > 0.0 && -qb >= two_a * lo && -qb <= two_a * hi;
    if qa > 0.0 {
        m.note("may root", -qb - two_a * lo, qb.abs().max(two_a.abs()));
        m.note("may root", two_a * hi - -qb, qb.abs().max(two_a.abs()));
    }
    let v = 4.0 * qa * qc - qb * qb;
    if inner {
        m.note(
            "may root",
            v - 4.0 * qa * MAYBE,
            (qb * qb).max((4.0 * qa * qc).abs()),
        );
    }
    let dip = inner && v <= 4.0 * qa * MAYBE;
    f_lo.min(f_hi) <= MAYBE || dip
}

/// maxmip's fixed-level skip walk (`walk = 1`, `asp_maxmip_trace_skip`) of
/// the whole slab at `skip_level` `level`, as [`maxmip`] replays the
/// descent: every step reads the node over its cell (one fetch) and the
/// cell's corners, and skips the node, passes the cell or stops at a
/// candidate, solved after the loop.
pub fn maxmip_skip(
    map: &HeightMap,
    mip: &MaxMip,
    mode: AddressMode,
    ray: &PlaneRay,
    budget: i32,
    level: i32,
    reads: Reads,
) -> Replayed {
    let Walk {
        texels,
        cells,
        top,
        x0,
        d,
        z0,
        dz,
        p,
        dir,
        moving,
        ahead,
        inv_d,
        mut k,
        mut base,
    } = Walk::new(map, mip, mode, ray);
    let mut c = Counts::default();
    let mut margin = Margin::new();
    let level = level.clamp(0, top);
    let start = (x0 - base).floor();
    let mut cell = IVec2::new(start.x as i32, start.y as i32).clamp(IVec2::ZERO, cells - 1);
    let exits_of = |lo: Vec2, hi: Vec2| {
        let e = |a: usize| {
            if moving[a] {
                ((if ahead[a] { hi[a] } else { lo[a] }) - x0[a]) * inv_d[a]
            } else {
                BIG
            }
        };
        Vec2::new(e(0), e(1))
    };
    let mut t = 0.0f32;
    let mut missed = false;
    for it in 0..1024 {
        if it >= budget {
            break;
        }
        c.steps += 1;
        let z = z0 + t * dz;
        let node_n = cell >> level;
        let first = node_n << level;
        let last = (first + (1 << level)).min(cells);
        let lo = base + first.as_vec2();
        let clo = base + cell.as_vec2();
        let exits_n = exits_of(lo, base + last.as_vec2());
        let te_n = exits_n.min_element().min(1.0).max(t);
        let exits_c = exits_of(clo, clo + 1.0);
        let te_c = exits_c.min_element().min(1.0).max(t);
        let h = node(mip, level, node_n);
        c.fetches += 1;
        let end_n = exits_n.min_element() >= 1.0;
        let zn = z.min(z0 + te_n * dz);
        margin.note(
            "node test",
            zn - (h + NODE_PAD),
            if end_n { 0.0 } else { te_n * dz },
        );
        let node_clear = zn > h + NODE_PAD;
        let ta = corner(mode, texels, cells, cell);
        let tb = corner(mode, texels, cells, cell + 1);
        let f = |i: i32, j: i32| map.value(i as u32, j as u32) as f32;
        reads.height(&mut c);
        let (h00, h10, h01, h11) = (f(ta.x, ta.y), f(tb.x, ta.y), f(ta.x, tb.y), f(tb.x, tb.y));
        let apex = h00.max(h10).max(h01.max(h11));
        let end_c = exits_c.min_element() >= 1.0;
        let zc = z.min(z0 + te_c * dz);
        margin.note(
            "cell test",
            zc - (apex + NODE_PAD),
            if end_c { 0.0 } else { te_c * dz },
        );
        let cell_clear = zc > apex + NODE_PAD;
        let pxy = (x0 - (base + cell.as_vec2())) + t * d;
        let (cb, cc, ce) = (h10 - h00, h01 - h00, h00 - h10 - h01 + h11);
        let qa = -ce * d.x * d.y;
        let qb = dz - (cb * d.x + cc * d.y + ce * (pxy.x * d.y + pxy.y * d.x));
        let qc = z - (h00 + cb * pxy.x + cc * pxy.y + ce * pxy.x * pxy.y);
        let span = te_c - t;
        let slope = (cb.abs() + ce.abs()) * d.x.abs() + (cc.abs() + ce.abs()) * d.y.abs();
        let may = !cell_clear
            && may_root(
                (qa, qb, qc),
                -ROOT_PAD,
                span + ROOT_PAD,
                t,
                slope,
                !end_c,
                &mut margin,
            );
        if !node_clear && may {
            let window = Window {
                t0: t,
                exit_scale: if end_c { 0.0 } else { te_c },
                flat: cb == 0.0 && cc == 0.0 && ce == 0.0,
            };
            if root(qa, qb, qc, -ROOT_PAD, span + ROOT_PAD, &window, &mut margin) {
                break;
            }
            // No root: on past the candidate cell, not a step (the
            // shader's outer loop), then the walk's next step.
        }
        let skip_node = node_clear;
        let (te, exits) = if skip_node {
            (te_n, exits_n)
        } else {
            (te_c, exits_c)
        };
        margin.note("slab end", exits.min_element() - 1.0, 1.0);
        if te >= 1.0 {
            missed = true;
            break;
        }
        for a in 0..2 {
            if exits[a] != te {
                margin.note("exit face", exits[a] - te, exits[a].abs().max(te.abs()));
            }
            let crossing = exits[a] <= te;
            cell[a] = if !skip_node {
                cell[a] + if crossing { dir[a] } else { 0 }
            } else if crossing {
                if ahead[a] { last[a] } else { first[a] - 1 }
            } else {
                let x = x0[a] + te * d[a] - base[a];
                let frac = x - x.floor();
                margin.note("along", frac.min(1.0 - frac), (te * d[a]).abs());
                (x.floor() as i32).clamp(first[a], last[a] - 1)
            };
        }
        t = te;
        for a in 0..2 {
            let shift = (cell[a] >= cells[a]) as i32 - (cell[a] < 0) as i32;
            k[a] += shift;
            cell[a] -= shift * cells[a];
        }
        base = k.as_vec2() * p;
    }
    if missed {
        c.steps += 1;
        reads.height(&mut c);
    }
    reads.finish(&mut c);
    Replayed { counts: c, margin }
}

/// `asp_maxmip_corner`: the texel of local cell corner `c` on a periodic map.
fn corner(mode: AddressMode, texels: IVec2, cells: IVec2, c: IVec2) -> IVec2 {
    let mut c = IVec2::new(
        if c.x == cells.x { 0 } else { c.x },
        if c.y == cells.y { 0 } else { c.y },
    );
    if mode == AddressMode::MirrorRepeat {
        for a in 0..2 {
            if c[a] >= texels[a] {
                c[a] = 2 * texels[a] - 1 - c[a];
            }
        }
    }
    c
}
