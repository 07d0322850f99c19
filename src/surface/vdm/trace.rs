//! The exact depth of one VDM entry: a ray from the reference surface
//! against the bilinear relief, in texel units (see the conventions in
//! [`super`]).

use crate::surface::height_map::HeightMap;
use crate::surface::sample::{AddressMode, smallest_root};

/// Padding of the per-cell root window, in texels (roots on a cell boundary
/// are found by one of the two neighbours).
const PAD: f64 = 1e-12;
/// The walk gives up after this many cells (only reachable for rays within
/// about 1e-6 of grazing).
const MAX_CELLS: usize = 1 << 24;
/// Newton/bisection stops below this bracket width, in texels.
const ROOT_WIDTH: f64 = 1e-13;
/// A gap this small (texels) counts as touching: the depth of the lowest
/// texel, where the walk stops, is reached with rounding of this order.
const TOUCH: f64 = 1e-12;

/// One height map (decoded once), its address mode and its height scale in
/// texels, ready to answer [`Tracer::depth`] for any texel-centre position
/// and direction.
#[derive(Clone, Debug)]
pub struct Tracer {
    width: u32,
    height: u32,
    address: AddressMode,
    /// `S`: the height scale in texels.
    scale: f64,
    /// Decoded texels, row-major.
    texels: Vec<f64>,
    h_min: f64,
    h_max: f64,
}

/// The ray of one entry, precomputed per direction.
#[derive(Clone, Copy, Debug)]
pub(super) struct Dir {
    /// `sin θ`, `cos θ`.
    st: f64,
    ct: f64,
    /// `cos φ`, `sin φ`: the unit uv direction of travel.
    cp: f64,
    sp: f64,
}

impl Dir {
    pub(super) fn new(theta: f64, phi: f64) -> Dir {
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        Dir { st, ct, cp, sp }
    }
}

impl Tracer {
    /// `scale` is the height scale `S` in texels (`s / world_per_texel`).
    pub fn new(map: &HeightMap, address: AddressMode, scale: f64) -> Tracer {
        let texels: Vec<f64> = (0..map.height())
            .flat_map(|j| (0..map.width()).map(move |i| (i, j)))
            .map(|(i, j)| map.value(i, j))
            .collect();
        let h_min = texels.iter().copied().fold(f64::INFINITY, f64::min);
        let h_max = texels.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Tracer {
            width: map.width(),
            height: map.height(),
            address,
            scale,
            texels,
            h_min,
            h_max,
        }
    }

    /// The height scale `S` in texels.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    fn texel(&self, i: i64, j: i64) -> f64 {
        let x = self.address.resolve(i, self.width) as usize;
        let y = self.address.resolve(j, self.height) as usize;
        self.texels[y * self.width as usize + x]
    }

    /// `(a, b, c, e)` of the bilinear patch of cell `[i, i+1] x [j, j+1]`
    /// (texel-centre coordinates): `h = a + b fx + c fy + e fx fy`.
    fn patch(&self, i: i64, j: i64) -> [f64; 4] {
        let h00 = self.texel(i, j);
        let h10 = self.texel(i.saturating_add(1), j);
        let h01 = self.texel(i, j.saturating_add(1));
        let h11 = self.texel(i.saturating_add(1), j.saturating_add(1));
        [h00, h10 - h00, h01 - h00, h00 - h10 - h01 + h11]
    }

    /// The reconstructed height at texel-centre coordinates `(x, y)`: the
    /// same number [`crate::surface::sample::sample_bilinear`] gives at
    /// `uv = ((x + 0.5) / W, (y + 0.5) / H)`.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let (fi, fj) = (x.floor(), y.floor());
        let [a, b, c, e] = self.patch(fi as i64, fj as i64);
        let (fx, fy) = (x - fi, y - fj);
        a + b * fx + c * fy + e * fx * fy
    }

    /// The distance `d` (texels) along the ray that starts on the reference
    /// surface at texel-centre coordinates `(x, y)` and travels at polar
    /// angle `theta` from the inward normal towards uv azimuth `phi`, over a
    /// reference surface of curvature `c` (texel units, positive convex)
    /// along the ray's plane, to the first point of the relief; `None` when
    /// it leaves the shell first (or `theta >= π/2` finds nothing at the
    /// start point).
    pub fn depth(&self, x: f64, y: f64, theta: f64, phi: f64, c: f64) -> Option<f64> {
        self.depth_dir(x, y, Dir::new(theta, phi), c)
    }

    /// [`Tracer::depth`] over a flat reference surface (`c = 0`) from ray
    /// parameter `t_min` on (texels along the ray): the first point of the
    /// relief at or past it. A ray that enters a bounded relief through its
    /// side at `t_min` meets nothing before it.
    pub fn depth_from(&self, x: f64, y: f64, theta: f64, phi: f64, t_min: f64) -> Option<f64> {
        if !(x.is_finite() && y.is_finite() && t_min.is_finite()) {
            return None;
        }
        if self.scale <= 0.0 {
            return Some(t_min.max(0.0));
        }
        self.depth_line_from(x, y, Dir::new(theta, phi), t_min.max(0.0))
    }

    pub(super) fn depth_dir(&self, x: f64, y: f64, dir: Dir, c: f64) -> Option<f64> {
        if !(x.is_finite() && y.is_finite() && c.is_finite() && dir.ct.is_finite()) {
            return None;
        }
        if self.scale <= 0.0 {
            // No relief: the reference surface itself is hit at once.
            return Some(0.0);
        }
        if c == 0.0 {
            self.depth_line(x, y, dir)
        } else {
            self.depth_curved(x, y, dir, c)
        }
    }

    /// The ray parameter where the ray first reaches depth `D` below the
    /// reference surface (`η = -D`), or `None` if it never does.
    fn reach(dir: Dir, c: f64, depth: f64) -> Option<f64> {
        if depth <= 0.0 {
            return Some(0.0);
        }
        // c t² - 2 t cosθ + (2D - c D²) = 0, smaller root, stable form.
        let k = 2.0 * depth - c * depth * depth;
        let disc = dir.ct * dir.ct - c * k;
        if disc < 0.0 {
            return None;
        }
        let den = dir.ct + disc.sqrt();
        (den > 0.0).then(|| k / den)
    }

    /// `c = 0`: the uv path is a straight line, the relief along it a
    /// quadratic per cell between texel centres (as in the plane tracer of
    /// the ground truth).
    fn depth_line(&self, x0: f64, y0: f64, dir: Dir) -> Option<f64> {
        self.depth_line_from(x0, y0, dir, 0.0)
    }

    fn depth_line_from(&self, x0: f64, y0: f64, dir: Dir, t_min: f64) -> Option<f64> {
        let s = self.scale;
        let start = Self::reach(dir, 0.0, s * (1.0 - self.h_max))?.max(t_min);
        let stop = Self::reach(dir, 0.0, s * (1.0 - self.h_min))?;
        let (dx, dy, dz) = (dir.st * dir.cp, dir.st * dir.sp, -dir.ct);
        let at = |t: f64| (x0 + t * dx, y0 + t * dy);
        let (xs, ys) = at(start);
        let (mut i, mut j) = (xs.floor() as i64, ys.floor() as i64);
        let mut t = start;
        for _ in 0..MAX_CELLS {
            let tx = boundary(i, x0, dx);
            let ty = boundary(j, y0, dy);
            let te = tx.min(ty).min(stop).max(t);
            let [a, b, c, e] = self.patch(i, j);
            let (px, py) = at(t);
            let (px, py) = (px - i as f64, py - j as f64);
            let z = s + t * dz;
            // g(τ) = z + τ dz - s (a + b fx + c fy + e fx fy), fx = px + τ dx.
            let qa = -s * e * dx * dy;
            let qb = dz - s * (b * dx + c * dy + e * (px * dy + py * dx));
            let qc = z - s * (a + b * px + c * py + e * px * py);
            if let Some(tau) = smallest_root(qa, qb, qc, -PAD, te - t + PAD) {
                return Some((t + tau).max(0.0));
            }
            if te >= stop {
                // Below the lowest texel: the relief was crossed within the
                // padding of a boundary; the deepest point is the answer.
                return Some(stop);
            }
            if tx <= ty {
                i += if dx < 0.0 { -1 } else { 1 };
            }
            if ty <= tx {
                j += if dy < 0.0 { -1 } else { 1 };
            }
            t = te;
        }
        None
    }

    /// `c ≠ 0`: the ray is straight in space, the reference surface a circle
    /// of curvature `c` in the ray's plane; its uv path is the line
    /// `(x0, y0) + σ(t) (cos φ, sin φ)` with `σ` the arc length on the
    /// reference surface. Cells are crossed at known `σ`; inside each the
    /// gap `f(t) = η(t) + S (1 - h)` is bracketed (endpoints and its
    /// interior minimum) and the first root refined by safeguarded Newton.
    fn depth_curved(&self, x0: f64, y0: f64, dir: Dir, c: f64) -> Option<f64> {
        let s = self.scale;
        let curve = Curve { dir, c };
        let start = Self::reach(dir, c, s * (1.0 - self.h_max))?;
        // Convex: the ray comes back up through the reference surface after
        // the chord 2 cosθ / c (the shell's exit).
        let exit = if c > 0.0 {
            2.0 * dir.ct / c
        } else {
            f64::INFINITY
        };
        let stop = Self::reach(dir, c, s * (1.0 - self.h_min)).map_or(exit, |t| t.min(exit));
        if start > stop {
            return None;
        }
        let (ux, uy) = (dir.cp, dir.sp);
        let sigma_stop = curve.sigma(stop);
        let s_start = curve.sigma(start);
        let (mut i, mut j) = (
            (x0 + s_start * ux).floor() as i64,
            (y0 + s_start * uy).floor() as i64,
        );
        let mut t = start;
        for _ in 0..MAX_CELLS {
            let sx = boundary(i, x0, ux);
            let sy = boundary(j, y0, uy);
            let sb = sx.min(sy);
            let te = if sb >= sigma_stop {
                stop
            } else {
                curve.t_of_sigma(sb).clamp(t, stop)
            };
            // The gap on this cell's own patch (extended past its edges by
            // rounding), so that f' is continuous over [t, te].
            let [a, b, cc, e] = self.patch(i, j);
            let (fi, fj) = (i as f64, j as f64);
            let gap = |t: f64| -> (f64, f64) {
                let sg = curve.sigma(t);
                let (fx, fy) = (x0 + sg * ux - fi, y0 + sg * uy - fj);
                let h = a + b * fx + cc * fy + e * fx * fy;
                let (hx, hy) = (b + e * fy, cc + e * fx);
                let (eta, deta) = curve.eta(t);
                (
                    eta + s * (1.0 - h),
                    deta - s * (hx * ux + hy * uy) * curve.dsigma(t),
                )
            };
            if let Some(root) = first_root(&gap, t, te) {
                return Some(root.max(0.0));
            }
            if te >= stop {
                return None;
            }
            if sx <= sy {
                i += if ux < 0.0 { -1 } else { 1 };
            }
            if sy <= sx {
                j += if uy < 0.0 { -1 } else { 1 };
            }
            t = te;
        }
        None
    }

    /// The polar angle where the ray from `(x, y)` towards `phi` stops
    /// hitting, by `iterations` halvings of `[lo, hi]` (`lo` a hit, `hi` a
    /// miss).
    pub(super) fn max_view_angle(
        &self,
        (x, y): (f64, f64),
        phi: f64,
        c: f64,
        (lo, hi): (f64, f64),
        iterations: u32,
    ) -> f64 {
        let (mut lo, mut hi) = (lo, hi);
        for _ in 0..iterations {
            let mid = 0.5 * (lo + hi);
            if self.depth(x, y, mid, phi, c).is_some() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

/// The ray parameter at which `o + t d` crosses the far side of unit cell
/// `i` (infinite when `d = 0`).
fn boundary(i: i64, o: f64, d: f64) -> f64 {
    if d > 0.0 {
        ((i + 1) as f64 - o) / d
    } else if d < 0.0 {
        (i as f64 - o) / d
    } else {
        f64::INFINITY
    }
}

/// The ray `t (sinθ, -cosθ)` in the plane of the view, against the circle of
/// curvature `c` through the origin with its centre at `(0, -1/c)`.
#[derive(Clone, Copy)]
struct Curve {
    dir: Dir,
    c: f64,
}

impl Curve {
    /// `η`, the signed height above the reference surface, and `dη/dt`.
    fn eta(&self, t: f64) -> (f64, f64) {
        let (st, ct, c) = (self.dir.st, self.dir.ct, self.c);
        // K = c (ρ² + Z²) + 2 Z = t (c t - 2 cosθ); η = K / (sqrt(1 + c K) + 1).
        let k = t * (c * t - 2.0 * ct);
        let a = (1.0 - c * t * ct).powi(2) + (c * t * st).powi(2);
        let r = a.sqrt();
        let eta = k / (r + 1.0);
        let deta = (-(1.0 - c * t * ct) * ct + c * t * st * st) / r;
        (eta, deta)
    }

    /// Arc length on the reference surface below the ray point at `t`.
    fn sigma(&self, t: f64) -> f64 {
        let (st, ct, c) = (self.dir.st, self.dir.ct, self.c);
        (c * t * st).atan2(1.0 - c * t * ct) / c
    }

    fn dsigma(&self, t: f64) -> f64 {
        let (st, ct, c) = (self.dir.st, self.dir.ct, self.c);
        let a = (1.0 - c * t * ct).powi(2) + (c * t * st).powi(2);
        ((1.0 - c * t * ct) * st + c * t * st * ct) / a
    }

    /// The inverse of [`Curve::sigma`]: `t = sin(cσ) / (c sin(θ + cσ))`.
    fn t_of_sigma(&self, sigma: f64) -> f64 {
        let (st, ct, c) = (self.dir.st, self.dir.ct, self.c);
        let (sa, ca) = (c * sigma).sin_cos();
        // sin(θ + α) = sinθ cosα + cosθ sinα > 0 while the ray has not
        // turned past the centre's direction (α < 0 on a concave surface).
        let s = st * ca + ct * sa;
        if s > 0.0 { sa / (c * s) } else { f64::INFINITY }
    }
}

/// The first root of `f` in `[a, b]` (`f` returns value and derivative),
/// where `f` is smooth and `f'` is monotone: the endpoints and, when `f'`
/// changes sign from - to +, the interior minimum bracket it.
fn first_root(f: &impl Fn(f64) -> (f64, f64), a: f64, b: f64) -> Option<f64> {
    let (fa, da) = f(a);
    if fa <= TOUCH {
        return Some(a);
    }
    if b <= a {
        return None;
    }
    let (fb, db) = f(b);
    let fb = if fb <= TOUCH { fb.min(0.0) } else { fb };
    if da < 0.0 && db > 0.0 {
        // The gap has an interior minimum: find it by regula falsi on f'.
        let (mut lo, mut hi, mut dlo, mut dhi) = (a, b, da, db);
        for _ in 0..8 {
            let mut m = (lo * dhi - hi * dlo) / (dhi - dlo);
            if !(m > lo && m < hi) {
                m = 0.5 * (lo + hi);
            }
            let (fm, dm) = f(m);
            if fm <= 0.0 {
                return Some(refine(f, a, m));
            }
            if dm < 0.0 {
                lo = m;
                dlo = dm;
            } else {
                hi = m;
                dhi = dm;
            }
            if hi - lo < ROOT_WIDTH {
                break;
            }
        }
        if fb <= 0.0 {
            return Some(refine(f, lo, b));
        }
        return None;
    }
    (fb <= 0.0).then(|| refine(f, a, b))
}

/// The root of `f` in `[lo, hi]` with `f(lo) > 0 >= f(hi)`, by Newton steps
/// kept inside the bracket (bisection when a step leaves it).
fn refine(f: &impl Fn(f64) -> (f64, f64), lo: f64, hi: f64) -> f64 {
    let (mut lo, mut hi) = (lo, hi);
    let mut x = 0.5 * (lo + hi);
    for _ in 0..100 {
        let (fx, dx) = f(x);
        if fx > 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        if hi - lo < ROOT_WIDTH || fx == 0.0 {
            break;
        }
        let newton = x - fx / dx;
        if (newton - x).abs() < ROOT_WIDTH && newton >= lo && newton <= hi {
            return newton;
        }
        x = if newton > lo && newton < hi && dx != 0.0 {
            newton
        } else {
            0.5 * (lo + hi)
        };
    }
    // The bracket's upper end is on or below the relief.
    if hi - lo < ROOT_WIDTH { hi } else { x }
}
