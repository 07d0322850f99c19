//! Deterministic procedural height maps, described as data.
//!
//! Every generator except [`Ramp`] is periodic over the map: the value of
//! texel `W - 1` continues into texel 0 (and row `H - 1` into row 0) exactly
//! as interior neighbours continue into each other, so a map tiles seamlessly
//! under [`AddressMode::Repeat`](super::AddressMode) on closed meshes (sphere,
//! torus, cylinder). Periodicity comes from integer counts across the map:
//! bricks per row, Voronoi cells, sine periods and noise lattice cells are
//! all integers, and random features are hashed from *wrapped* indices.
//!
//! Generators are evaluated at texel centres `((i + 0.5) / W, (j + 0.5) / H)`
//! and always produce 16-bit maps. Random ones depend on `seed` only, through
//! a fixed integer hash: the same description gives the same bytes on every
//! machine and every run.
//!
//! In scene files a generator is a table tagged by `kind`:
//!
//! ```toml
//! kind = "bricks"
//! size = [1024, 512]   # or one integer for a square map
//! columns = 4
//! ```
//!
//! Omitted keys take the defaults listed on each struct; unknown keys are
//! errors. [`GeneratorDesc::validate`] checks ranges (every message names the
//! key and what is allowed) and [`GeneratorDesc::generate`] runs it first.

use std::collections::HashSet;
use std::f64::consts::TAU;
use std::fmt;

use serde::de::{self, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::height_map::{BitDepth, HeightMap, MapError};

/// Largest generated side, in texels.
pub const MAX_GENERATED_SIDE: u32 = 8192;

/// Memory a generator may use (output plus scratch), checked before any
/// allocation.
pub const MAX_GENERATOR_BYTES: u64 = 512 << 20;

/// Size of a generated map. Written either as one integer (a square map) or
/// as `[width, height]`; always serialised as `[width, height]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MapSize {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
}

impl MapSize {
    /// A `side x side` map.
    pub fn square(side: u32) -> Self {
        MapSize {
            width: side,
            height: side,
        }
    }

    /// Width times height.
    pub fn texels(self) -> u64 {
        u64::from(self.width) * u64::from(self.height)
    }
}

impl Default for MapSize {
    /// 512 x 512.
    fn default() -> Self {
        MapSize::square(512)
    }
}

impl Serialize for MapSize {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        [self.width, self.height].serialize(s)
    }
}

impl<'de> Deserialize<'de> for MapSize {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct SizeVisitor;

        impl<'de> Visitor<'de> for SizeVisitor {
            type Value = MapSize;

            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(
                    f,
                    "`size`: one side length or [width, height], each in 1..={MAX_GENERATED_SIDE}"
                )
            }

            fn visit_u64<E: de::Error>(self, v: u64) -> Result<MapSize, E> {
                let side = u32::try_from(v)
                    .map_err(|_| E::invalid_value(de::Unexpected::Unsigned(v), &self))?;
                Ok(MapSize::square(side))
            }

            fn visit_i64<E: de::Error>(self, v: i64) -> Result<MapSize, E> {
                let side = u32::try_from(v)
                    .map_err(|_| E::invalid_value(de::Unexpected::Signed(v), &self))?;
                Ok(MapSize::square(side))
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<MapSize, A::Error> {
                let width = seq
                    .next_element::<u32>()?
                    .ok_or_else(|| de::Error::invalid_length(0, &self))?;
                let height = seq
                    .next_element::<u32>()?
                    .ok_or_else(|| de::Error::invalid_length(1, &self))?;
                if seq.next_element::<de::IgnoredAny>()?.is_some() {
                    return Err(de::Error::invalid_length(3, &self));
                }
                Ok(MapSize { width, height })
            }
        }

        d.deserialize_any(SizeVisitor)
    }
}

/// One procedural height map. See each variant's struct for its keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum GeneratorDesc {
    /// `kind = "bricks"`: running-bond bricks with mortar grooves.
    Bricks(Bricks),
    /// `kind = "cobblestones"`: rounded stones on a jittered grid.
    Cobblestones(Cobblestones),
    /// `kind = "sine"`: a sum of sine waves.
    Sine(Sine),
    /// `kind = "fbm"`: fractal value noise.
    Fbm(Fbm),
    /// `kind = "spikes"`: isolated texels raised to one value (thin features).
    Spikes(Spikes),
    /// `kind = "constant"`: one height everywhere.
    Constant(Constant),
    /// `kind = "ramp"`: a linear ramp.
    Ramp(Ramp),
}

/// Running bond: rectangular bricks, every other row shifted by half a
/// brick, mortar grooves at height 0, brick tops at 1, joined by a linear
/// bevel (a mitred chamfer at the corners). Widths are fractions of the
/// brick height so bricks keep their look at any map size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Bricks {
    /// Default 512.
    pub size: MapSize,
    /// Bricks per row across the map; default 4.
    pub columns: u32,
    /// Rows across the map, even so the half-brick shift tiles; default 8.
    pub rows: u32,
    /// Full groove width / brick height, in 0..=0.5; default 0.1.
    pub mortar: f64,
    /// Bevel width / brick height, in 0..=0.5 (0: vertical sides); default 0.1.
    pub bevel: f64,
}

impl Default for Bricks {
    fn default() -> Self {
        Bricks {
            size: MapSize::default(),
            columns: 4,
            rows: 8,
            mortar: 0.1,
            bevel: 0.1,
        }
    }
}

/// Rounded stones on a periodic Voronoi (Worley) diagram: one jittered
/// feature point per cell of a `cells x cells'` grid, where
/// `cells' = max(1, round(cells * H / W))` keeps stones round on oblong maps.
/// Height rises from 0 in the gap to a quarter-circle shoulder and a flat
/// top whose level varies per stone in 0.7..=1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Cobblestones {
    /// Default 512.
    pub size: MapSize,
    /// Default 0.
    pub seed: u64,
    /// Cells across u, each at least 4 texels wide; default 8.
    pub cells: u32,
    /// Full gap between stones / cell size, in 0..=0.5; default 0.06.
    pub gap: f64,
    /// Shoulder width / cell size, in 0..=1 (0: vertical sides); default
    /// 0.25. The profile is exact while `gap / 2 + rounding <= 0.41`; wider
    /// shoulders may be cut short in the middle of very large stones.
    pub rounding: f64,
}

impl Default for Cobblestones {
    fn default() -> Self {
        Cobblestones {
            size: MapSize::default(),
            seed: 0,
            cells: 8,
            gap: 0.06,
            rounding: 0.25,
        }
    }
}

/// `h = 0.5 + 0.5 * sum(a_k sin(2 pi (u_k u + v_k v) + phase_k)) / sum(a_k)`:
/// integer periods across the map, normalised so the range stays in [0, 1].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Sine {
    /// Default 512.
    pub size: MapSize,
    /// 1..=64 waves; default `[{u = 4}, {v = 4}]` (an egg crate).
    pub waves: Vec<SineWave>,
}

impl Default for Sine {
    fn default() -> Self {
        Sine {
            size: MapSize::default(),
            waves: vec![
                SineWave {
                    u: 4,
                    v: 0,
                    ..SineWave::default()
                },
                SineWave {
                    u: 0,
                    v: 4,
                    ..SineWave::default()
                },
            ],
        }
    }
}

/// One term of [`Sine`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SineWave {
    /// Whole periods across u, |u| <= W / 2 (Nyquist); default 1.
    pub u: i32,
    /// Whole periods across v, |v| <= H / 2; default 0.
    pub v: i32,
    /// Weight, >= 0 (the weights must not all be 0); default 1.
    pub amplitude: f64,
    /// Phase in radians; default 0.
    pub phase: f64,
}

impl Default for SineWave {
    fn default() -> Self {
        SineWave {
            u: 1,
            v: 0,
            amplitude: 1.0,
            phase: 0.0,
        }
    }
}

/// Fractal sum of periodic value noise: octave `k` has
/// `frequency * 2^k` lattice cells across u (and `max(1, round(frequency *
/// H / W)) * 2^k` across v), random lattice values hashed from wrapped
/// indices, quintic interpolation, weight `gain^k`. The sum is stretched to
/// span exactly [0, 1].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Fbm {
    /// Default 512.
    pub size: MapSize,
    /// Default 0.
    pub seed: u64,
    /// Lattice cells across u in the first octave, >= 1; default 4.
    pub frequency: u32,
    /// 1..=16, and the finest octave may not have more cells than texels;
    /// default 5.
    pub octaves: u32,
    /// Weight ratio between octaves, in (0, 1]; default 0.5.
    pub gain: f64,
}

impl Default for Fbm {
    fn default() -> Self {
        Fbm {
            size: MapSize::default(),
            seed: 0,
            frequency: 4,
            octaves: 5,
            gain: 0.5,
        }
    }
}

/// Zero everywhere except `count` distinct texels at seeded positions set to
/// `value`: the worst case for techniques that step over thin features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Spikes {
    /// Default 512.
    pub size: MapSize,
    /// Default 0.
    pub seed: u64,
    /// Number of spikes, at most half the texels; default 16.
    pub count: u32,
    /// Spike height, in 0..=1; default 1.
    pub value: f64,
}

impl Default for Spikes {
    fn default() -> Self {
        Spikes {
            size: MapSize::default(),
            seed: 0,
            count: 16,
            value: 1.0,
        }
    }
}

/// The same height everywhere (a flat surface at that level).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Constant {
    /// Default 512.
    pub size: MapSize,
    /// In 0..=1; default 0.5.
    pub value: f64,
}

impl Default for Constant {
    fn default() -> Self {
        Constant {
            size: MapSize::default(),
            value: 0.5,
        }
    }
}

/// `h = from + (to - from) * u` at texel centres, constant along v, so the
/// bilinear reconstruction is exactly linear between the first and last
/// texel centres: a known slope for tests on planes.
///
/// A ramp cannot tile (it jumps from `to` back to `from` at u = 0); use it
/// on planes or with clamp addressing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ramp {
    /// Default 512.
    pub size: MapSize,
    /// Height at u = 0, in 0..=1; default 0.
    pub from: f64,
    /// Height at u = 1, in 0..=1; default 1.
    pub to: f64,
}

impl Default for Ramp {
    fn default() -> Self {
        Ramp {
            size: MapSize::default(),
            from: 0.0,
            to: 1.0,
        }
    }
}

/// Refuses NaN, infinities and values outside `lo..=hi`.
fn check_range(key: &str, value: f64, lo: f64, hi: f64) -> Result<(), MapError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(MapError::invalid(
            key,
            value,
            &format!("a number in {lo}..={hi}"),
        ))
    }
}

/// Refuses integers outside `lo..=hi`.
fn check_count(key: &str, value: u64, lo: u64, hi: u64) -> Result<(), MapError> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(MapError::invalid(
            key,
            value,
            &format!("an integer in {lo}..={hi}"),
        ))
    }
}

/// splitmix64's finaliser: a bijective, well-mixing 64-bit hash.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Hash of a seed and up to three integer coordinates.
fn hash(seed: u64, a: u64, b: u64, c: u64) -> u64 {
    let mut h = mix(seed ^ 0x9e37_79b9_7f4a_7c15);
    for x in [a, b, c] {
        h = mix(h ^ x.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    }
    h
}

/// The top 53 bits of a hash as a uniform number in [0, 1).
fn unit(h: u64) -> f64 {
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// A cell count along v that keeps cells about square on a `w x h` map.
fn matched_count(count: u32, size: MapSize) -> u32 {
    let v = (f64::from(count) * f64::from(size.height) / f64::from(size.width)).round();
    (v as u32).max(1)
}

/// Texel centre of index `i` on an `n`-texel side, in uv.
fn centre(i: u32, n: u32) -> f64 {
    (f64::from(i) + 0.5) / f64::from(n)
}

/// A 16-bit map from `f(u, v)` at texel centres.
fn at_centres(size: MapSize, mut f: impl FnMut(f64, f64) -> f64) -> HeightMap {
    let mut data = Vec::with_capacity(size.texels() as usize);
    for j in 0..size.height {
        let v = centre(j, size.height);
        for i in 0..size.width {
            data.push(BitDepth::Sixteen.quantize(f(centre(i, size.width), v)));
        }
    }
    HeightMap::from_parts(size.width, size.height, BitDepth::Sixteen, data)
}

impl GeneratorDesc {
    /// The variant's `kind` name, used as the prefix of error keys.
    fn kind(&self) -> &'static str {
        match self {
            GeneratorDesc::Bricks(_) => "bricks",
            GeneratorDesc::Cobblestones(_) => "cobblestones",
            GeneratorDesc::Sine(_) => "sine",
            GeneratorDesc::Fbm(_) => "fbm",
            GeneratorDesc::Spikes(_) => "spikes",
            GeneratorDesc::Constant(_) => "constant",
            GeneratorDesc::Ramp(_) => "ramp",
        }
    }

    /// The map size of any variant.
    pub fn size(&self) -> MapSize {
        match self {
            GeneratorDesc::Bricks(g) => g.size,
            GeneratorDesc::Cobblestones(g) => g.size,
            GeneratorDesc::Sine(g) => g.size,
            GeneratorDesc::Fbm(g) => g.size,
            GeneratorDesc::Spikes(g) => g.size,
            GeneratorDesc::Constant(g) => g.size,
            GeneratorDesc::Ramp(g) => g.size,
        }
    }

    /// Peak memory of [`GeneratorDesc::generate`]: the 16-bit output plus
    /// scratch (f32 per texel for fbm's stretch, the spike position set).
    pub fn estimated_bytes(&self) -> u64 {
        let texels = self.size().texels();
        let scratch = match self {
            GeneratorDesc::Fbm(_) => texels.saturating_mul(4),
            GeneratorDesc::Spikes(g) => u64::from(g.count) * 16,
            _ => 0,
        };
        texels.saturating_mul(2).saturating_add(scratch)
    }

    /// Checks every parameter; errors name the key (`kind.key`), the value
    /// and the allowed range. Nothing is allocated.
    pub fn validate(&self) -> Result<(), MapError> {
        let kind = self.kind();
        let key = |name: &str| format!("{kind}.{name}");
        let size = self.size();
        let side = u64::from(MAX_GENERATED_SIDE);
        // Out-of-range sides quote what they would have cost.
        let estimate = format!(
            "an integer in 1..={side} ({}x{} texels would need about {} bytes, {} MiB; \
             the limit is {} MiB)",
            size.width,
            size.height,
            self.estimated_bytes(),
            self.estimated_bytes() >> 20,
            MAX_GENERATOR_BYTES >> 20
        );
        for (name, value) in [
            ("size[0] (width)", size.width),
            ("size[1] (height)", size.height),
        ] {
            if !(1..=side).contains(&u64::from(value)) {
                return Err(MapError::invalid(&key(name), value, &estimate));
            }
        }
        let (w, h) = (u64::from(size.width), u64::from(size.height));
        match self {
            GeneratorDesc::Bricks(g) => {
                check_count(&key("columns"), g.columns.into(), 1, w / 2)?;
                if g.rows < 2 || g.rows % 2 != 0 || u64::from(g.rows) > h / 2 {
                    return Err(MapError::invalid(
                        &key("rows"),
                        g.rows,
                        &format!(
                            "an even integer in 2..={} (rows of at least 2 texels)",
                            h / 2
                        ),
                    ));
                }
                check_range(&key("mortar"), g.mortar, 0.0, 0.5)?;
                check_range(&key("bevel"), g.bevel, 0.0, 0.5)?;
            }
            GeneratorDesc::Cobblestones(g) => {
                check_count(&key("cells"), g.cells.into(), 1, (w / 4).max(1))?;
                check_range(&key("gap"), g.gap, 0.0, 0.5)?;
                check_range(&key("rounding"), g.rounding, 0.0, 1.0)?;
            }
            GeneratorDesc::Sine(g) => {
                check_count(&key("waves (count)"), g.waves.len() as u64, 1, 64)?;
                // Sides are at most 8192, so the casts are exact.
                let (nyquist_u, nyquist_v) = ((w / 2) as i64, (h / 2) as i64);
                for (k, wave) in g.waves.iter().enumerate() {
                    for (name, periods, limit) in
                        [("u", wave.u, nyquist_u), ("v", wave.v, nyquist_v)]
                    {
                        if i64::from(periods).abs() > limit {
                            return Err(MapError::invalid(
                                &key(&format!("waves[{k}].{name}")),
                                periods,
                                &format!("whole periods in -{limit}..={limit} (half the texels)"),
                            ));
                        }
                    }
                    check_range(
                        &key(&format!("waves[{k}].amplitude")),
                        wave.amplitude,
                        0.0,
                        1e6,
                    )?;
                    check_range(&key(&format!("waves[{k}].phase")), wave.phase, -1e6, 1e6)?;
                }
                if g.waves.iter().all(|wave| wave.amplitude == 0.0) {
                    return Err(MapError::invalid(
                        &key("waves[..].amplitude"),
                        0,
                        "at least one amplitude above 0",
                    ));
                }
            }
            GeneratorDesc::Fbm(g) => {
                check_count(&key("frequency"), g.frequency.into(), 1, w)?;
                check_count(&key("octaves"), g.octaves.into(), 1, 16)?;
                let finest = 1u64 << (g.octaves - 1);
                let cells_u = u64::from(g.frequency) * finest;
                let cells_v = u64::from(matched_count(g.frequency, size)) * finest;
                if cells_u > w || cells_v > h {
                    return Err(MapError::invalid(
                        &key("octaves"),
                        g.octaves,
                        &format!(
                            "at most as many lattice cells as texels in the finest octave \
                             ({cells_u}x{cells_v} cells for {w}x{h} texels)"
                        ),
                    ));
                }
                if !(g.gain.is_finite() && g.gain > 0.0 && g.gain <= 1.0) {
                    return Err(MapError::invalid(
                        &key("gain"),
                        g.gain,
                        "a number in (0, 1]",
                    ));
                }
            }
            GeneratorDesc::Spikes(g) => {
                check_count(&key("count"), g.count.into(), 0, w * h / 2)?;
                check_range(&key("value"), g.value, 0.0, 1.0)?;
            }
            GeneratorDesc::Constant(g) => check_range(&key("value"), g.value, 0.0, 1.0)?,
            GeneratorDesc::Ramp(g) => {
                check_range(&key("from"), g.from, 0.0, 1.0)?;
                check_range(&key("to"), g.to, 0.0, 1.0)?;
            }
        }
        let bytes = self.estimated_bytes();
        if bytes > MAX_GENERATOR_BYTES {
            return Err(MapError::invalid(
                &key("size"),
                format!("{}x{} (about {} MiB)", size.width, size.height, bytes >> 20),
                &format!(
                    "at most {} MiB of generator memory",
                    MAX_GENERATOR_BYTES >> 20
                ),
            ));
        }
        Ok(())
    }

    /// Validates, then renders the 16-bit map.
    pub fn generate(&self) -> Result<HeightMap, MapError> {
        self.validate()?;
        Ok(match self {
            GeneratorDesc::Bricks(g) => bricks(g),
            GeneratorDesc::Cobblestones(g) => cobblestones(g),
            GeneratorDesc::Sine(g) => sine(g),
            GeneratorDesc::Fbm(g) => fbm(g),
            GeneratorDesc::Spikes(g) => spikes(g),
            GeneratorDesc::Constant(g) => at_centres(g.size, |_, _| g.value),
            GeneratorDesc::Ramp(g) => at_centres(g.size, |u, _| g.from + (g.to - g.from) * u),
        })
    }
}

/// Height of a profile at distance `d` from the outline: 0 inside the
/// groove half-width `groove`, then a ramp of width `ramp` shaped by
/// `shape`, then 1. `ramp = 0` gives a step.
fn shoulder(d: f64, groove: f64, ramp: f64, shape: impl Fn(f64) -> f64) -> f64 {
    if ramp > 0.0 {
        shape(((d - groove) / ramp).clamp(0.0, 1.0))
    } else if d > groove {
        1.0
    } else {
        0.0
    }
}

fn bricks(g: &Bricks) -> HeightMap {
    // Work in texels so bricks are not squashed on oblong maps.
    let bw = f64::from(g.size.width) / f64::from(g.columns);
    let bh = f64::from(g.size.height) / f64::from(g.rows);
    let groove = 0.5 * g.mortar * bh;
    let ramp = g.bevel * bh;
    let mut data = Vec::with_capacity(g.size.texels() as usize);
    for j in 0..g.size.height {
        let y = f64::from(j) + 0.5;
        let row = (y / bh).floor();
        let fy = y - row * bh;
        let shift = if row as u64 % 2 == 1 { 0.5 * bw } else { 0.0 };
        for i in 0..g.size.width {
            let fx = (f64::from(i) + 0.5 + shift).rem_euclid(bw);
            let d = fx.min(bw - fx).min(fy).min(bh - fy);
            data.push(BitDepth::Sixteen.quantize(shoulder(d, groove, ramp, |t| t)));
        }
    }
    HeightMap::from_parts(g.size.width, g.size.height, BitDepth::Sixteen, data)
}

fn cobblestones(g: &Cobblestones) -> HeightMap {
    let nu = g.cells;
    let nv = matched_count(g.cells, g.size);
    // Feature points stay in the middle 80 % of their cell, so the nearest
    // site lies in the 5 x 5 block of cells searched. A site outside the
    // block has its bisector at least (2.1 - 1.27) / 2 = 0.41 cell away, so
    // the outline distance is exact wherever the profile is still rising
    // (gap / 2 + rounding <= 0.41; the defaults give 0.28) and at worst
    // overestimated on a flat top.
    const JITTER: f64 = 0.8;
    let site = |gx: i64, gy: i64| {
        let (wx, wy) = (
            gx.rem_euclid(nu.into()) as u64,
            gy.rem_euclid(nv.into()) as u64,
        );
        let h = hash(g.seed, wx, wy, 0);
        let jx = unit(h) - 0.5;
        let jy = unit(mix(h)) - 0.5;
        let px = gx as f64 + 0.5 + JITTER * jx;
        let py = gy as f64 + 0.5 + JITTER * jy;
        (px, py, hash(g.seed, wx, wy, 1))
    };
    at_centres(g.size, |u, v| {
        let (x, y) = (u * f64::from(nu), v * f64::from(nv));
        let (cx, cy) = (x.floor() as i64, y.floor() as i64);
        let mut sites = [(0.0, 0.0, 0u64); 25];
        let mut k = 0;
        for dy in -2..=2 {
            for dx in -2..=2 {
                sites[k] = site(cx + dx, cy + dy);
                k += 1;
            }
        }
        let dist2 = |s: &(f64, f64, u64)| (s.0 - x).powi(2) + (s.1 - y).powi(2);
        let nearest = (0..25)
            .min_by(|&a, &b| dist2(&sites[a]).total_cmp(&dist2(&sites[b])))
            .unwrap_or(0);
        let (n, d_n) = (sites[nearest], dist2(&sites[nearest]));
        // Exact distance to the cell outline: the nearest bisector between
        // the nearest site and any other.
        let edge = (0..25)
            .filter(|&k| k != nearest)
            .map(|k| {
                let s = sites[k];
                let sep = ((s.0 - n.0).powi(2) + (s.1 - n.1).powi(2)).sqrt();
                (dist2(&s) - d_n) / (2.0 * sep)
            })
            .fold(f64::INFINITY, f64::min);
        let top = 0.7 + 0.3 * unit(n.2);
        let quarter_circle = |t: f64| (1.0 - (1.0 - t) * (1.0 - t)).sqrt();
        top * shoulder(edge, 0.5 * g.gap, g.rounding, quarter_circle)
    })
}

fn sine(g: &Sine) -> HeightMap {
    let total: f64 = g.waves.iter().map(|w| w.amplitude).sum();
    let size = g.size;
    // Separable: with whole periods, a wave's angle at (u, v) is
    // A(u) + B(v), A = 2 pi frac(k_u u) + phase, B = 2 pi frac(k_v v)
    // (each reduced to one period before scaling, so many periods lose no
    // precision), and sin(A + B) = sin A cos B + cos A sin B: one table
    // per column and per row, two products per wave and texel.
    let angle = |k: i32, t: f64| TAU * (f64::from(k) * t).rem_euclid(1.0);
    let n = g.waves.len();
    let mut columns = Vec::with_capacity(size.width as usize * n);
    for i in 0..size.width {
        let u = centre(i, size.width);
        for w in &g.waves {
            let (s, c) = (angle(w.u, u) + w.phase).sin_cos();
            columns.push([s, c]);
        }
    }
    let mut row = vec![[0.0f64; 2]; n];
    let mut data = Vec::with_capacity(size.texels() as usize);
    for j in 0..size.height {
        let v = centre(j, size.height);
        for (r, w) in row.iter_mut().zip(&g.waves) {
            let (s, c) = angle(w.v, v).sin_cos();
            *r = [w.amplitude * c, w.amplitude * s];
        }
        for column in columns.chunks_exact(n) {
            let sum: f64 = column
                .iter()
                .zip(&row)
                .map(|(a, b)| a[0] * b[0] + a[1] * b[1])
                .sum();
            data.push(BitDepth::Sixteen.quantize(0.5 + 0.5 * sum / total));
        }
    }
    HeightMap::from_parts(size.width, size.height, BitDepth::Sixteen, data)
}

fn fbm(g: &Fbm) -> HeightMap {
    let size = g.size;
    let base_v = matched_count(g.frequency, size);
    let fade = |t: f64| t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
    let mut raw = Vec::with_capacity(size.texels() as usize);
    for j in 0..size.height {
        let v = centre(j, size.height);
        for i in 0..size.width {
            let u = centre(i, size.width);
            let mut sum = 0.0;
            let mut weight = 1.0;
            for octave in 0..g.octaves {
                let (pu, pv) = (g.frequency << octave, base_v << octave);
                let (x, y) = (u * f64::from(pu), v * f64::from(pv));
                let (x0, y0) = (x.floor(), y.floor());
                let (tx, ty) = (fade(x - x0), fade(y - y0));
                let corner = |dx: u32, dy: u32| {
                    let a = (x0 as u32 + dx) % pu;
                    let b = (y0 as u32 + dy) % pv;
                    unit(hash(g.seed, octave.into(), a.into(), b.into()))
                };
                let top = corner(0, 0) + (corner(1, 0) - corner(0, 0)) * tx;
                let bottom = corner(0, 1) + (corner(1, 1) - corner(0, 1)) * tx;
                sum += weight * (top + (bottom - top) * ty);
                weight *= g.gain;
            }
            raw.push(sum as f32);
        }
    }
    let (lo, hi) = raw
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
    let span = f64::from(hi - lo);
    let data = raw
        .iter()
        .map(|&x| {
            let t = if span > 0.0 {
                f64::from(x - lo) / span
            } else {
                0.5
            };
            BitDepth::Sixteen.quantize(t)
        })
        .collect();
    HeightMap::from_parts(size.width, size.height, BitDepth::Sixteen, data)
}

fn spikes(g: &Spikes) -> HeightMap {
    let (w, h) = (g.size.width, g.size.height);
    let mut data = vec![0u16; g.size.texels() as usize];
    let mut taken = HashSet::with_capacity(g.count as usize);
    let top = BitDepth::Sixteen.quantize(g.value);
    let mut k = 0u64;
    // count <= texels / 2, so each draw lands on a free texel with
    // probability >= 1/2 and the loop ends after about 2 * count draws.
    while taken.len() < g.count as usize {
        let r = hash(g.seed, k, 0, 0);
        let (i, j) = ((r % u64::from(w)) as u32, ((r >> 32) % u64::from(h)) as u32);
        if taken.insert((i, j)) {
            data[j as usize * w as usize + i as usize] = top;
        }
        k += 1;
    }
    HeightMap::from_parts(w, h, BitDepth::Sixteen, data)
}

/// The small maps several modules' tests share (bricks-plane's bricks and a
/// cobblestone field, `n` texels a side).
#[cfg(test)]
pub(crate) mod fixtures {
    use crate::surface::generators::{Bricks, Cobblestones, GeneratorDesc, MapSize};
    use crate::surface::height_map::HeightMap;

    pub(crate) fn bricks(n: u32) -> HeightMap {
        GeneratorDesc::Bricks(Bricks {
            size: MapSize::square(n),
            columns: 4,
            rows: 8,
            mortar: 0.12,
            bevel: 0.15,
        })
        .generate()
        .unwrap()
    }

    pub(crate) fn cobbles(n: u32) -> HeightMap {
        GeneratorDesc::Cobblestones(Cobblestones {
            size: MapSize::square(n),
            seed: 7,
            cells: 8,
            ..Cobblestones::default()
        })
        .generate()
        .unwrap()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all_kinds(size: MapSize, seed: u64) -> Vec<GeneratorDesc> {
        vec![
            GeneratorDesc::Bricks(Bricks {
                size,
                ..Bricks::default()
            }),
            GeneratorDesc::Cobblestones(Cobblestones {
                size,
                seed,
                ..Cobblestones::default()
            }),
            GeneratorDesc::Sine(Sine {
                size,
                waves: vec![
                    SineWave {
                        u: 3,
                        v: 2,
                        amplitude: 1.0,
                        phase: 0.3,
                    },
                    SineWave {
                        u: -5,
                        v: 1,
                        amplitude: 0.5,
                        phase: 1.0,
                    },
                ],
            }),
            GeneratorDesc::Fbm(Fbm {
                size,
                seed,
                ..Fbm::default()
            }),
            GeneratorDesc::Spikes(Spikes {
                size,
                seed,
                count: 40,
                ..Spikes::default()
            }),
            GeneratorDesc::Constant(Constant { size, value: 0.25 }),
        ]
    }

    /// Largest |h[a] - h[b]| over interior neighbours and over the wrap pairs,
    /// along u and along v.
    fn neighbour_steps(map: &HeightMap) -> [(u16, u16); 2] {
        let (w, h) = (map.width(), map.height());
        let d = |a: u16, b: u16| a.abs_diff(b);
        let mut along_u = (0, 0);
        let mut along_v = (0, 0);
        for j in 0..h {
            for i in 0..w - 1 {
                along_u.0 = along_u.0.max(d(map.raw(i, j), map.raw(i + 1, j)));
            }
            along_u.1 = along_u.1.max(d(map.raw(w - 1, j), map.raw(0, j)));
        }
        for i in 0..w {
            for j in 0..h - 1 {
                along_v.0 = along_v.0.max(d(map.raw(i, j), map.raw(i, j + 1)));
            }
            along_v.1 = along_v.1.max(d(map.raw(i, h - 1), map.raw(i, 0)));
        }
        [along_u, along_v]
    }

    #[test]
    fn every_tiling_generator_is_periodic() {
        // Oblong, non-power-of-two maps to catch any hidden square assumption.
        for size in [
            MapSize {
                width: 96,
                height: 64,
            },
            MapSize {
                width: 64,
                height: 100,
            },
        ] {
            for desc in all_kinds(size, 7) {
                let map = desc.generate().unwrap();
                for (axis, (interior, wrap)) in neighbour_steps(&map).into_iter().enumerate() {
                    assert!(
                        wrap <= interior,
                        "{desc:?} axis {axis}: wrap step {wrap} > interior step {interior}"
                    );
                }
            }
        }
    }

    #[test]
    fn separable_sine_matches_the_direct_sum_to_the_16_bit_rounding() {
        let g = Sine {
            size: MapSize {
                width: 192,
                height: 160,
            },
            waves: (0..24)
                .map(|k| SineWave {
                    u: k * 3 - 30,
                    v: (k * 7) % 41 - 20,
                    amplitude: 0.1 + f64::from(k) * 0.05,
                    phase: f64::from(k) * 0.7 - 5.0,
                })
                .collect(),
        };
        let map = GeneratorDesc::Sine(g.clone()).generate().unwrap();
        let total: f64 = g.waves.iter().map(|w| w.amplitude).sum();
        let mut differ = 0;
        for j in 0..160 {
            for i in 0..192 {
                let (u, v) = (centre(i, 192), centre(j, 160));
                let sum: f64 = g
                    .waves
                    .iter()
                    .map(|w| {
                        let turns = (f64::from(w.u) * u + f64::from(w.v) * v).rem_euclid(1.0);
                        w.amplitude * (TAU * turns + w.phase).sin()
                    })
                    .sum();
                let direct = BitDepth::Sixteen.quantize(0.5 + 0.5 * sum / total);
                let got = map.raw(i, j);
                assert!(got.abs_diff(direct) <= 1, "({i}, {j}): {got} vs {direct}");
                differ += usize::from(got != direct);
            }
        }
        // A last-bit difference flips the rounding only next to a half step.
        assert!(differ <= 3, "{differ} of 30720 texels differ by one step");
    }

    #[test]
    fn sine_wrap_pair_mirrors_an_interior_pair() {
        // The default egg crate is odd about u = 0 and u = 0.5 in its u term,
        // so the wrap pair (79, 0) and the interior pair (39, 40) straddle
        // equivalent points: their sums agree to the 16-bit rounding.
        let map = GeneratorDesc::Sine(Sine {
            size: MapSize {
                width: 80,
                height: 48,
            },
            ..Sine::default()
        })
        .generate()
        .unwrap();
        for j in [0, 10, 47] {
            let pair = |a: u32, b: u32| i32::from(map.raw(a, j)) + i32::from(map.raw(b, j));
            let (wrap, interior) = (pair(79, 0), pair(39, 40));
            assert!(
                (wrap - interior).abs() <= 1,
                "row {j}: {wrap} vs {interior}"
            );
            // And the pair is not trivially flat: the u term moves 0.05 turns.
            assert!(map.raw(0, j).abs_diff(map.raw(79, j)) > 1000);
        }
    }

    #[test]
    fn generators_are_deterministic_and_seeded() {
        let size = MapSize::square(64);
        let a: Vec<_> = all_kinds(size, 1)
            .iter()
            .map(|d| d.generate().unwrap())
            .collect();
        let b: Vec<_> = all_kinds(size, 1)
            .iter()
            .map(|d| d.generate().unwrap())
            .collect();
        let c: Vec<_> = all_kinds(size, 2)
            .iter()
            .map(|d| d.generate().unwrap())
            .collect();
        for ((a, b), (c, desc)) in a.iter().zip(&b).zip(c.iter().zip(all_kinds(size, 1))) {
            assert_eq!(a.texels(), b.texels(), "{desc:?} not deterministic");
            let seeded = matches!(
                desc,
                GeneratorDesc::Cobblestones(_) | GeneratorDesc::Fbm(_) | GeneratorDesc::Spikes(_)
            );
            let differing = a
                .texels()
                .iter()
                .zip(c.texels())
                .filter(|(x, y)| x != y)
                .count();
            if seeded {
                assert!(differing > 0, "{desc:?}: seeds 1 and 2 agree");
            } else {
                assert_eq!(differing, 0, "{desc:?} depends on a seed it lacks");
            }
        }
    }

    #[test]
    fn outputs_stay_in_range_and_use_it() {
        for desc in all_kinds(MapSize::square(64), 3) {
            let map = desc.generate().unwrap();
            assert_eq!(map.bits(), BitDepth::Sixteen);
            let lo = *map.texels().iter().min().unwrap();
            let hi = *map.texels().iter().max().unwrap();
            match desc {
                GeneratorDesc::Constant(_) => assert_eq!((lo, hi), (16384, 16384)),
                GeneratorDesc::Fbm(_) | GeneratorDesc::Spikes(_) => {
                    assert_eq!((lo, hi), (0, 65535), "{desc:?}")
                }
                // 8-texel bricks: the groove half-width 0.4 texel misses every
                // texel centre, the nearest sits 0.1 texel into the 0.8-texel
                // bevel: 0.125 * 65535 = 8191.9.
                GeneratorDesc::Bricks(_) => assert_eq!((lo, hi), (8192, 65535)),
                GeneratorDesc::Cobblestones(_) => {
                    assert_eq!(lo, 0);
                    assert!(hi > 45875, "{hi}"); // some stone top above 0.7
                }
                _ => assert!(hi > lo),
            }
        }
    }

    #[test]
    fn spikes_are_single_texels_on_zero() {
        let map = GeneratorDesc::Spikes(Spikes {
            size: MapSize::square(32),
            seed: 9,
            count: 25,
            value: 0.5,
        })
        .generate()
        .unwrap();
        let lit: Vec<_> = map.texels().iter().filter(|&&v| v != 0).collect();
        assert_eq!(lit.len(), 25);
        assert!(lit.iter().all(|&&v| v == 32768));
    }

    #[test]
    fn bricks_rows_are_shifted_by_half_a_brick() {
        let map = GeneratorDesc::Bricks(Bricks {
            size: MapSize {
                width: 64,
                height: 32,
            },
            columns: 4,
            rows: 4,
            mortar: 0.25,
            bevel: 0.0,
        })
        .generate()
        .unwrap();
        // Bricks 16 x 8 texels, groove half-width 1 texel: in row 0 the
        // vertical joints sit at x = 0, 16, ...; in row 1 at 8, 24, ...
        let row0: Vec<u16> = (0..20).map(|i| map.raw(i, 4)).collect();
        let row1: Vec<u16> = (0..20).map(|i| map.raw(i, 12)).collect();
        let mortar = |row: &[u16]| {
            row.iter()
                .enumerate()
                .filter(|(_, v)| **v == 0)
                .map(|(i, _)| i)
                .collect::<Vec<_>>()
        };
        assert_eq!(mortar(&row0), [0, 15, 16]);
        assert_eq!(mortar(&row1), [7, 8]);
    }

    #[test]
    fn ramp_is_linear_in_u_at_texel_centres() {
        let map = GeneratorDesc::Ramp(Ramp {
            size: MapSize {
                width: 4,
                height: 2,
            },
            from: 0.0,
            to: 1.0,
        })
        .generate()
        .unwrap();
        // (i + 0.5) / 4 * 65535 rounded: 8191.875, 24575.625, 40959.375, 57343.125.
        assert_eq!(&map.texels()[..4], &[8192, 24576, 40959, 57343]);
        assert_eq!(&map.texels()[4..], &map.texels()[..4]);
    }

    #[test]
    fn toml_descriptions_parse_with_defaults() {
        let desc: GeneratorDesc = toml::from_str("kind = \"bricks\"\ncolumns = 6").unwrap();
        assert_eq!(
            desc,
            GeneratorDesc::Bricks(Bricks {
                columns: 6,
                ..Bricks::default()
            })
        );
        let desc: GeneratorDesc = toml::from_str("kind = \"fbm\"\nsize = [300, 200]").unwrap();
        assert_eq!(
            desc.size(),
            MapSize {
                width: 300,
                height: 200
            }
        );
        let desc: GeneratorDesc =
            toml::from_str("kind = \"sine\"\nsize = 128\nwaves = [{ u = 2, amplitude = 0.5 }]")
                .unwrap();
        let GeneratorDesc::Sine(sine) = &desc else {
            panic!("{desc:?}")
        };
        assert_eq!(
            sine.waves[0],
            SineWave {
                u: 2,
                v: 0,
                amplitude: 0.5,
                phase: 0.0
            }
        );
        assert_eq!(desc.size(), MapSize::square(128));
        // Round trip through JSON keeps everything.
        let json = serde_json::to_string(&desc).unwrap();
        assert_eq!(serde_json::from_str::<GeneratorDesc>(&json).unwrap(), desc);
    }

    #[test]
    fn toml_mistakes_are_parse_errors() {
        for (text, needle) in [
            ("kind = \"bricks\"\ncolums = 6", "colums"),
            ("kind = \"marble\"", "marble"),
            ("kind = \"constant\"\nsize = -4", "-4"),
            ("kind = \"constant\"\nsize = [1, 2, 3]", "size"),
        ] {
            let err = toml::from_str::<GeneratorDesc>(text)
                .unwrap_err()
                .to_string();
            assert!(err.contains(needle), "{text}: {err}");
        }
    }

    #[test]
    fn validate_names_key_and_range() {
        let cases: Vec<(GeneratorDesc, &str)> = vec![
            (
                GeneratorDesc::Constant(Constant {
                    size: MapSize::square(0),
                    value: 0.5,
                }),
                "constant.size[0] (width)` = 0: allowed an integer in 1..=8192",
            ),
            (
                GeneratorDesc::Ramp(Ramp {
                    size: MapSize {
                        width: 8,
                        height: 9000,
                    },
                    ..Ramp::default()
                }),
                "ramp.size[1] (height)` = 9000: allowed an integer in 1..=8192",
            ),
            (
                GeneratorDesc::Constant(Constant {
                    value: f64::NAN,
                    ..Constant::default()
                }),
                "constant.value` = NaN: allowed a number in 0..=1",
            ),
            (
                GeneratorDesc::Bricks(Bricks {
                    mortar: -0.1,
                    ..Bricks::default()
                }),
                "bricks.mortar` = -0.1",
            ),
            (
                GeneratorDesc::Bricks(Bricks {
                    rows: 7,
                    ..Bricks::default()
                }),
                "bricks.rows` = 7: allowed an even integer in 2..=256",
            ),
            (
                GeneratorDesc::Fbm(Fbm {
                    octaves: 9,
                    ..Fbm::default()
                }),
                "fbm.octaves` = 9: allowed at most as many lattice cells as texels",
            ),
            (
                GeneratorDesc::Fbm(Fbm {
                    gain: f64::INFINITY,
                    ..Fbm::default()
                }),
                "fbm.gain` = inf",
            ),
            (
                GeneratorDesc::Sine(Sine {
                    waves: vec![SineWave {
                        u: 300,
                        ..SineWave::default()
                    }],
                    ..Sine::default()
                }),
                "sine.waves[0].u` = 300: allowed whole periods in -256..=256",
            ),
            (
                GeneratorDesc::Sine(Sine {
                    waves: vec![],
                    ..Sine::default()
                }),
                "sine.waves (count)` = 0",
            ),
            (
                GeneratorDesc::Spikes(Spikes {
                    size: MapSize::square(4),
                    count: 9,
                    ..Spikes::default()
                }),
                "spikes.count` = 9: allowed an integer in 0..=8",
            ),
        ];
        for (desc, want) in cases {
            let err = desc.generate().unwrap_err().to_string();
            assert!(err.contains(want), "{desc:?}: {err}");
        }
    }

    #[test]
    fn memory_estimate_refuses_before_allocating() {
        let desc = GeneratorDesc::Spikes(Spikes {
            size: MapSize::square(8192),
            count: 30_000_000,
            ..Spikes::default()
        });
        // 8192^2 * 2 + 3e7 * 16 bytes = 585 MiB > 512 MiB.
        let err = desc.validate().unwrap_err().to_string();
        assert!(err.contains("about 585 MiB"), "{err}");
        assert!(err.contains("at most 512 MiB"), "{err}");
        // The largest fbm fits: 8192^2 * 6 bytes = 384 MiB.
        let fbm = GeneratorDesc::Fbm(Fbm {
            size: MapSize::square(8192),
            ..Fbm::default()
        });
        assert!(fbm.validate().is_ok());
    }
}
