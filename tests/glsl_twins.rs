//! The GLSL twins agree with their Rust originals when run on the device.
//!
//! Each test runs a small compute shader from `glsl/tests/` over many inputs,
//! reads every result back and compares it with the Rust function the GLSL
//! claims to repeat:
//!
//! - `asp_surface_eval` (`glsl/common/surface.glsl`) against the f64
//!   `BaseSurface::eval`, to f32 precision relative to the object's scale;
//! - the raw UNORM `texelFetch` against `v / 255` and `v / 65535`: within
//!   1 ulp, and either the correctly rounded quotient or `v * fl(1 / max)`
//!   (lavapipe multiplies by the reciprocal, so some fetches are 1 ulp off);
//! - `asp_bilinear` and `asp_height_gradient` (`glsl/common/height.glsl`)
//!   against the f32 twins `sample_bilinear_f32` and `gradient_bilinear_f32`,
//!   in ulps, both on the texels the GPU fetched (the arithmetic alone) and
//!   on the `HeightMap` (end to end, the driver's UNORM rounding included).
//!
//! Validation is on in every test and any error it reports fails the test.

mod support;

use asperity::gpu::{
    AddressModeGpu, BindingKind, Buffer, BufferUsage, ComputePipeline, ComputePipelineDesc,
    Context, DescriptorPool, DescriptorWrite, FilterGpu, Format, Image, ImageDesc, ImageUsage,
    MemoryKind, Sampler, SamplerDesc, SetLayoutBinding, SetLayoutDesc, ShaderStage,
    ShaderStageDesc,
};
use asperity::scene::surface::{BaseSurface, SurfacePoint};
use asperity::surface::sample::{gradient_bilinear_f32, sample_bilinear_f32};
use asperity::surface::{AddressMode, BitDepth, HeightMap, TexelSource};
use glam::Vec2;
use support::{assert_clean, context, shaders};

/// `local_size_x` of every shader in `glsl/tests/`.
const LOCAL_SIZE: u32 = 64;

/// Runs the compute shader `path` (relative to `glsl/`) over `invocations`
/// threads with `input` as the storage buffer at binding 0, a readback
/// storage buffer of `out_floats` floats at binding 1 and, when given, `map`
/// (in `ShaderRead`) at binding 2. Returns binding 1 as f32.
fn run_twin(
    ctx: &Context,
    path: &str,
    defines: &[(&str, &str)],
    input: &[u8],
    map: Option<&Image>,
    invocations: u32,
    out_floats: usize,
) -> Vec<f32> {
    let compiled = shaders()
        .compile("glsl-twins", path, defines)
        .unwrap_or_else(|e| panic!("{e}"));
    let compute = [ShaderStage::Compute];
    let mut bindings = vec![
        SetLayoutBinding {
            binding: 0,
            kind: BindingKind::StorageBuffer,
            stages: compute.to_vec(),
        },
        SetLayoutBinding {
            binding: 1,
            kind: BindingKind::StorageBuffer,
            stages: compute.to_vec(),
        },
    ];
    if map.is_some() {
        bindings.push(SetLayoutBinding {
            binding: 2,
            kind: BindingKind::CombinedImageSampler,
            stages: compute.to_vec(),
        });
    }
    let pipeline = ComputePipeline::new(
        ctx,
        &ComputePipelineDesc {
            name: path.to_string(),
            stage: ShaderStageDesc {
                stage: compiled.stage,
                spirv: compiled.spirv,
                specialization: Vec::new(),
            },
            set_layouts: vec![SetLayoutDesc { bindings }],
            push_constants: None,
        },
    )
    .unwrap();
    // A storage buffer may not be empty; the fetch shader reads no queries.
    let input = if input.is_empty() {
        &[0u8; 16][..]
    } else {
        input
    };
    let queries = Buffer::with_data(ctx, input, BufferUsage::STORAGE, "twin-queries").unwrap();
    let results = Buffer::new(
        ctx,
        out_floats as u64 * 4,
        BufferUsage::STORAGE,
        MemoryKind::Readback,
        "twin-results",
    )
    .unwrap();
    // The renderer's measurement-mode sampler (nearest, no mips, repeat):
    // texelFetch ignores it; textureGather (gather_twin.comp) wraps by it
    // as in the renderer.
    let sampler = Sampler::new(
        ctx,
        &SamplerDesc {
            filter: FilterGpu::Nearest,
            mipmaps: false,
            address: AddressModeGpu::Repeat,
            anisotropy: None,
        },
    )
    .unwrap();
    let mut writes = vec![
        DescriptorWrite::Storage(0, &queries),
        DescriptorWrite::Storage(1, &results),
    ];
    if let Some(image) = map {
        writes.push(DescriptorWrite::Sampled(2, image, &sampler));
    }
    let pool = DescriptorPool::new(ctx, 1).unwrap();
    let set = pool.allocate_for_compute(&pipeline, 0, &writes).unwrap();
    let mut cmds = ctx.commands().unwrap();
    cmds.bind_compute_pipeline(&pipeline);
    cmds.bind_compute_set(&pipeline, 0, &set);
    cmds.dispatch(invocations.div_ceil(LOCAL_SIZE), 1, 1);
    cmds.host_read_barrier();
    ctx.submit_and_wait(cmds).unwrap();
    results
        .read()
        .unwrap()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// splitmix64: a deterministic stream of uniform numbers in [0, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// Distance between two finite f32 in units in the last place, counted on
/// the ordered bit patterns (so +0 and -0 are 0 apart, and crossing zero
/// counts the denormals between).
fn ulps(a: f32, b: f32) -> u64 {
    assert!(a.is_finite() && b.is_finite(), "{a} vs {b}");
    let ordered = |x: f32| {
        let bits = x.to_bits() as i32;
        if bits < 0 {
            -i64::from(bits & 0x7fff_ffff)
        } else {
            i64::from(bits)
        }
    };
    (ordered(a) - ordered(b)).unsigned_abs()
}

// ---------------------------------------------------------------------------
// Base surfaces
// ---------------------------------------------------------------------------

/// Bytes of one `Query` of `surface_twin.comp` (std430: vec4, vec2, int, int).
const SURFACE_QUERY_BYTES: usize = 32;
/// Floats per result of `surface_twin.comp`: p, n, pu, pv, w, shape.
const SURFACE_RESULT_FLOATS: usize = 16;
/// The agreement demanded of every field: `|gpu - rust| <= REL * max(1, scale)`,
/// where `scale` is the largest magnitude that field reaches on that object
/// over all samples (its world size for p, 2π × size for pu and pv, 1 for n,
/// the largest curvature for shape). 4e-6 is about 32 f32 ulps at the
/// object's scale: room for the f32 rounding of 2π u (≤ 1 ulp of the angle,
/// amplified by the radius) and the driver's sin/cos; a wrong formula,
/// sign or packing is off by order one.
const SURFACE_REL: f64 = 4e-6;

/// Every kind of base surface, with parameters that are exact in f32 so the
/// Rust side evaluates the very surface the GPU receives.
fn twin_surfaces() -> Vec<(&'static str, BaseSurface)> {
    vec![
        (
            "plane",
            BaseSurface::Plane {
                size: [4.0, 3.0],
                tile: [1.0, 1.0],
                mirror_u: false,
                mirror_v: false,
            },
        ),
        (
            "plane-tiled",
            BaseSurface::Plane {
                size: [5.0, 2.5],
                tile: [3.0, 0.75],
                mirror_u: false,
                mirror_v: false,
            },
        ),
        (
            "plane-mirrored",
            BaseSurface::Plane {
                size: [4.0, 3.0],
                tile: [2.0, 0.5],
                mirror_u: true,
                mirror_v: false,
            },
        ),
        (
            "plane-mirrored-v",
            BaseSurface::Plane {
                size: [4.0, 3.0],
                tile: [2.0, 0.5],
                mirror_u: false,
                mirror_v: true,
            },
        ),
        (
            "plane-mirrored-uv",
            BaseSurface::Plane {
                size: [4.0, 3.0],
                tile: [1.0, 1.5],
                mirror_u: true,
                mirror_v: true,
            },
        ),
        ("sphere", BaseSurface::Sphere { radius: 1.5 }),
        (
            "cylinder",
            BaseSurface::Cylinder {
                radius: 0.75,
                height: 2.5,
            },
        ),
        (
            "torus",
            BaseSurface::Torus {
                major_radius: 2.0,
                minor_radius: 0.625,
            },
        ),
    ]
}

/// A 33 x 33 grid over the surface's uv bounds plus 1500 pseudo-random
/// points over the bounds widened by a quarter on each side (the formulas are
/// periodic or affine beyond them). On the sphere v stays inside (0, 1): the
/// grid skips the pole rows and the random points keep 1e-3 away.
fn surface_uvs(surface: &BaseSurface, rng: &mut Rng) -> Vec<Vec2> {
    let (lo, hi) = surface.uv_bounds();
    let sphere = matches!(surface, BaseSurface::Sphere { .. });
    let mut out = Vec::new();
    for j in 0..=32 {
        if sphere && (j == 0 || j == 32) {
            continue;
        }
        for i in 0..=32 {
            let u = lo[0] + (hi[0] - lo[0]) * f64::from(i) / 32.0;
            let v = lo[1] + (hi[1] - lo[1]) * f64::from(j) / 32.0;
            out.push(Vec2::new(u as f32, v as f32));
        }
    }
    for _ in 0..1500 {
        let du = 0.25 * (hi[0] - lo[0]);
        let dv = 0.25 * (hi[1] - lo[1]);
        let u = rng.range(lo[0] - du, hi[0] + du);
        let v = if sphere {
            rng.range(1e-3, 1.0 - 1e-3)
        } else {
            rng.range(lo[1] - dv, hi[1] + dv)
        };
        out.push(Vec2::new(u as f32, v as f32));
    }
    out
}

fn surface_fields(e: &SurfacePoint) -> [f64; SURFACE_RESULT_FLOATS] {
    [
        e.p.x, e.p.y, e.p.z, e.n.x, e.n.y, e.n.z, e.pu.x, e.pu.y, e.pu.z, e.pv.x, e.pv.y, e.pv.z,
        e.w, e.shape[0], e.shape[1], e.shape[2],
    ]
}

/// Field groups of a result: name and float range (w is checked exactly).
const SURFACE_GROUPS: [(&str, std::ops::Range<usize>); 5] = [
    ("p", 0..3),
    ("n", 3..6),
    ("pu", 6..9),
    ("pv", 9..12),
    ("shape", 13..16),
];

#[test]
fn surface_eval_glsl_matches_rust_f64_within_4e_6_of_object_scale() {
    let ctx = context();
    let mut rng = Rng(0x5EED_0001);
    let mut bytes = Vec::new();
    let mut expected: Vec<(usize, Vec<[f64; SURFACE_RESULT_FLOATS]>)> = Vec::new();
    let surfaces = twin_surfaces();
    for (index, (_, surface)) in surfaces.iter().enumerate() {
        let (kind, params) = surface.gpu_params();
        let mut rows = Vec::new();
        for uv in surface_uvs(surface, &mut rng) {
            for p in params {
                bytes.extend_from_slice(&p.to_le_bytes());
            }
            bytes.extend_from_slice(&uv.x.to_le_bytes());
            bytes.extend_from_slice(&uv.y.to_le_bytes());
            bytes.extend_from_slice(&kind.to_le_bytes());
            bytes.extend_from_slice(&0i32.to_le_bytes());
            rows.push(surface_fields(&surface.eval(uv.as_dvec2())));
        }
        expected.push((index, rows));
    }
    let count = bytes.len() / SURFACE_QUERY_BYTES;
    let gpu = run_twin(
        &ctx,
        "tests/surface_twin.comp",
        &[],
        &bytes,
        None,
        count as u32,
        count * SURFACE_RESULT_FLOATS,
    );

    let mut worst = 0.0f64;
    let mut offset = 0;
    for (index, rows) in &expected {
        let name = surfaces[*index].0;
        // The object's scale per field group: the largest magnitude it reaches.
        let scales: Vec<f64> = SURFACE_GROUPS
            .iter()
            .map(|(_, r)| {
                rows.iter()
                    .flat_map(|row| row[r.clone()].iter())
                    .fold(1.0f64, |m, x| m.max(x.abs()))
            })
            .collect();
        let mut errors = vec![0.0f64; SURFACE_GROUPS.len()];
        for (k, row) in rows.iter().enumerate() {
            let got = &gpu[(offset + k) * SURFACE_RESULT_FLOATS..][..SURFACE_RESULT_FLOATS];
            assert_eq!(f64::from(got[12]), row[12], "{name} #{k}: handedness w");
            for (g, (_, r)) in SURFACE_GROUPS.iter().enumerate() {
                for c in r.clone() {
                    let e = (f64::from(got[c]) - row[c]).abs() / scales[g];
                    errors[g] = errors[g].max(e);
                }
            }
        }
        offset += rows.len();
        let line: Vec<String> = SURFACE_GROUPS
            .iter()
            .zip(&errors)
            .map(|((f, _), e)| format!("{f} {e:.2e}"))
            .collect();
        println!(
            "surface {name:<15} {} uvs, max |gpu - rust| / max(1, scale): {}",
            rows.len(),
            line.join(", ")
        );
        worst = errors.iter().fold(worst, |m, &e| m.max(e));
    }
    println!("surface twins: worst relative error {worst:.3e} (bound {SURFACE_REL:e})");
    assert!(
        worst <= SURFACE_REL,
        "worst relative error {worst:e} > {SURFACE_REL:e}"
    );
    assert_clean(&ctx);
}

// ---------------------------------------------------------------------------
// Height maps
// ---------------------------------------------------------------------------

/// Uploads `map` as R8Unorm or R16Unorm (its own depth), ready to sample.
fn upload(ctx: &Context, map: &HeightMap) -> Image {
    let (format, bytes): (Format, Vec<u8>) = match map.bits() {
        BitDepth::Eight => (
            Format::R8Unorm,
            map.texels().iter().map(|&v| v as u8).collect(),
        ),
        BitDepth::Sixteen => (
            Format::R16Unorm,
            map.texels().iter().flat_map(|v| v.to_le_bytes()).collect(),
        ),
    };
    let image = Image::new(
        ctx,
        &ImageDesc::new_2d(format, map.width(), map.height())
            .usage(ImageUsage::SAMPLED | ImageUsage::TRANSFER_DST)
            .name("twin-height"),
    )
    .unwrap();
    ctx.upload_image(&image, &bytes).unwrap();
    image
}

/// Irregular texel integers covering the whole range, 0 and max included.
fn irregular_map(width: u32, height: u32, bits: BitDepth) -> HeightMap {
    let max = u64::from(bits.max_value());
    HeightMap::from_fn(width, height, bits, |i, j| {
        let k = match (i, j) {
            (0, 0) => 0,
            (1, 0) | (0, 1) => max,
            _ => (u64::from(i) * 7919 + u64::from(j) * 104_729 + u64::from(i * j) * 31) % (max + 1),
        };
        k as f64 / max as f64
    })
    .unwrap()
}

fn twin_maps() -> Vec<(String, HeightMap)> {
    let mut maps = Vec::new();
    for bits in [BitDepth::Eight, BitDepth::Sixteen] {
        for (w, h) in [(37, 23), (16, 8), (1, 1), (2, 2)] {
            let depth = if bits == BitDepth::Eight { 8 } else { 16 };
            maps.push((format!("{w}x{h} {depth}-bit"), irregular_map(w, h, bits)));
        }
    }
    // A 1x1 map cannot hold both 0 and max: give it a value from mid-range.
    for (_, map) in &mut maps {
        if map.width() == 1 {
            let max = f64::from(map.bits().max_value());
            *map = HeightMap::from_fn(1, 1, map.bits(), |_, _| (0.37 * max).round() / max).unwrap();
        }
    }
    maps
}

const MODES: [AddressMode; 3] = [
    AddressMode::Repeat,
    AddressMode::Clamp,
    AddressMode::MirrorRepeat,
];

/// Sample points for a `w x h` map, in f32 as the shader receives them:
/// every texel centre `(i + 0.5) / n` and every texel edge `i / n` for
/// `i` over three periods (`-n ..= 2n`, so outside [0, 1] on both sides),
/// crossed in u and v; 3000 pseudo-random points in [-2.5, 3.5]²; and a few
/// far and boundary values (±0, 1, the f32 neighbours of 0 and 1, ±several
/// hundred periods).
fn map_uvs(w: u32, h: u32, rng: &mut Rng) -> Vec<Vec2> {
    let lines = |n: u32| {
        let n = n as i32;
        let nf = n as f32;
        let mut out = Vec::new();
        for i in -n..=2 * n {
            out.push(i as f32 / nf);
            if i < 2 * n {
                out.push((i as f32 + 0.5) / nf);
            }
        }
        out.extend([
            -0.0,
            f32::EPSILON,
            -f32::EPSILON,
            1.0 - f32::EPSILON / 2.0,
            1.0 + f32::EPSILON,
            512.25,
            -731.8,
        ]);
        out
    };
    let (us, vs) = (lines(w), lines(h));
    let mut out = Vec::new();
    for &v in &vs {
        for &u in &us {
            out.push(Vec2::new(u, v));
        }
    }
    for _ in 0..3000 {
        out.push(Vec2::new(
            rng.range(-2.5, 3.5) as f32,
            rng.range(-2.5, 3.5) as f32,
        ));
    }
    out
}

/// The texels exactly as the device's `texelFetch` returned them, as a
/// [`TexelSource`]: the f32 twins fed with these see the GPU's own inputs,
/// so comparing against them isolates the reconstruction arithmetic from the
/// driver's UNORM conversion. (f32 -> f64 -> f32 is exact.)
struct FetchedMap {
    width: u32,
    height: u32,
    values: Vec<f32>,
}

impl TexelSource for FetchedMap {
    fn width(&self) -> u32 {
        self.width
    }
    fn height(&self) -> u32 {
        self.height
    }
    fn fetch(&self, i: u32, j: u32) -> f64 {
        f64::from(self.values[(j * self.width + i) as usize])
    }
}

/// Reads every texel of `image` back through `texel_fetch.comp`.
fn fetch_on_gpu(ctx: &Context, image: &Image) -> FetchedMap {
    let n = (image.width() * image.height()) as usize;
    let values = run_twin(
        ctx,
        "tests/texel_fetch.comp",
        &[],
        &[],
        Some(image),
        n as u32,
        n,
    );
    FetchedMap {
        width: image.width(),
        height: image.height(),
        values,
    }
}

/// One map's GPU results, each with its query, and the texels the GPU saw.
struct MapSamples {
    queries: Vec<(Vec2, AddressMode)>,
    /// Per query: (bilinear red, dh/du, dh/dv, 0).
    gpu: Vec<[f32; 4]>,
    fetched: FetchedMap,
}

/// Runs `bilinear_twin.comp` over `map_uvs` in every address mode.
fn sample_on_gpu(ctx: &Context, map: &HeightMap, rng: &mut Rng) -> MapSamples {
    let image = upload(ctx, map);
    let fetched = fetch_on_gpu(ctx, &image);
    let uvs = map_uvs(map.width(), map.height(), rng);
    let mut queries = Vec::new();
    let mut bytes = Vec::new();
    for mode in MODES {
        for &uv in &uvs {
            queries.push((uv, mode));
            bytes.extend_from_slice(&uv.x.to_le_bytes());
            bytes.extend_from_slice(&uv.y.to_le_bytes());
            bytes.extend_from_slice(&mode.shader_id().to_le_bytes());
            bytes.extend_from_slice(&0i32.to_le_bytes());
        }
    }
    let n = queries.len();
    // A power-of-two map takes the renderer's mask addressing
    // (ASP_POW2_MAPS, glsl/common/height.glsl); others the general wrap.
    let pow2 = map.width().is_power_of_two() && map.height().is_power_of_two();
    let defines: &[(&str, &str)] = if pow2 { &[("ASP_POW2_MAPS", "1")] } else { &[] };
    let out = run_twin(
        ctx,
        "tests/bilinear_twin.comp",
        defines,
        &bytes,
        Some(&image),
        n as u32,
        n * 4,
    );
    let gpu = out
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect();
    MapSamples {
        queries,
        gpu,
        fetched,
    }
}

/// Vulkan defines a UNORM texel as `v / max`. The f32 twins assume the
/// correctly rounded quotient; a driver may instead multiply by the f32
/// reciprocal `fl(1 / max)` (lavapipe does, for both depths), which is off
/// by one ulp for some `v`. This test proves every fetch is one of those two
/// and within 1 ulp of `v / max`, and counts the bit-exact ones.
#[test]
fn unorm_texel_fetch_is_v_over_max_within_1_ulp_for_every_8_and_16_bit_value() {
    let ctx = context();
    // Every 8-bit value once (16 x 16) and every 16-bit value once (256 x 256).
    let maps = [(16, BitDepth::Eight), (256, BitDepth::Sixteen)].map(|(side, bits)| {
        let max = f64::from(bits.max_value());
        HeightMap::from_fn(side, side, bits, |i, j| f64::from(j * side + i) / max).unwrap()
    });
    for map in &maps {
        let max = f32::from(map.bits().max_value());
        let got = fetch_on_gpu(&ctx, &upload(&ctx, map)).values;
        let n = got.len();
        assert_eq!(n, map.texels().len());
        let (mut exact, mut reciprocal, mut worst) = (0usize, 0usize, 0u64);
        let mut first_off = None;
        for (k, (&v, &g)) in map.texels().iter().zip(&got).enumerate() {
            assert_eq!(usize::from(v), k, "texel {k} holds its own index");
            let quotient = f32::from(v) / max;
            let product = f32::from(v) * (1.0 / max);
            assert!(
                g.to_bits() == quotient.to_bits() || g.to_bits() == product.to_bits(),
                "UNORM {max}: v = {v} fetched as {g:e}, neither v / max = {quotient:e} nor v * fl(1/max) = {product:e}"
            );
            if g.to_bits() == quotient.to_bits() {
                exact += 1;
            } else if first_off.is_none() {
                first_off = Some((v, g, quotient));
            }
            if g.to_bits() == product.to_bits() {
                reciprocal += 1;
            }
            worst = worst.max(ulps(g, quotient));
        }
        println!(
            "texelFetch UNORM {max}: {exact}/{n} equal v / max bit for bit, {reciprocal}/{n} equal \
             v * fl(1/max), max {worst} ulp from v / max; first difference {first_off:?}"
        );
        assert!(worst <= 1, "UNORM {max}: {worst} ulp from v / max");
        assert_eq!(got[0], 0.0, "UNORM {max}: 0 reads 0");
        assert_eq!(got[n - 1], 1.0, "UNORM {max}: max reads 1");
    }
    assert_clean(&ctx);
}

/// Bilinear agreement, in two parts:
/// - **arithmetic**: GPU vs `sample_bilinear_f32` fed the texels the GPU
///   fetched. Same operations, same order, no contraction: at most
///   `BILINEAR_MAX_ULPS` (1) apart; a wrong weight, index or address mode is
///   off by far more.
/// - **end to end**: GPU vs `sample_bilinear_f32` on the `HeightMap` itself
///   (what a CPU ground truth compares against). The inputs may differ by the
///   driver's UNORM rounding (at most 1 ulp of a value below 1, so 2^-24; see
///   the fetch test), and each side then rounds its own four products and
///   sums of values below ~1 (at most 2^-25 each), so the two are within
///   2^-24 + 2 * 4 * 2^-25 = 5 * 2^-24 (3.0e-7) absolute; the bound is
///   `BILINEAR_END_TO_END_ABS` = 4 f32::EPSILON = 8 * 2^-24 (4.8e-7).
const BILINEAR_MAX_ULPS: u64 = 1;
const BILINEAR_END_TO_END_ABS: f32 = 4.0 * f32::EPSILON;

#[test]
fn bilinear_glsl_matches_sample_bilinear_f32_within_1_ulp_on_the_fetched_texels() {
    let ctx = context();
    let mut rng = Rng(0x5EED_0002);
    let (mut total, mut exact_total, mut worst_total) = (0usize, 0usize, 0u64);
    let (mut e2e_exact, mut e2e_ulps, mut e2e_abs) = (0usize, 0u64, 0.0f32);
    for (name, map) in twin_maps() {
        let samples = sample_on_gpu(&ctx, &map, &mut rng);
        for mode in MODES {
            let (mut n, mut exact, mut worst) = (0usize, 0usize, 0u64);
            let (mut m_exact, mut m_ulps, mut m_abs) = (0usize, 0u64, 0.0f32);
            let mut worst_at = None;
            for (&(uv, m), g) in samples.queries.iter().zip(&samples.gpu) {
                if m != mode {
                    continue;
                }
                n += 1;
                let want = sample_bilinear_f32(&samples.fetched, uv, mode);
                let d = ulps(g[0], want);
                exact += usize::from(d == 0);
                if d > worst {
                    worst = d;
                    worst_at = Some((uv, g[0], want));
                }
                let cpu = sample_bilinear_f32(&map, uv, mode);
                let d = ulps(g[0], cpu);
                m_exact += usize::from(d == 0);
                m_ulps = m_ulps.max(d);
                m_abs = m_abs.max((g[0] - cpu).abs());
            }
            println!(
                "bilinear {name:<13} {mode:<12?} fetched-texel twin: {exact}/{n} bit-exact, max {worst} ulp; \
                 height-map twin: {m_exact}/{n} bit-exact, max {m_ulps} ulp, max |d| {m_abs:.2e}"
            );
            assert!(
                worst <= BILINEAR_MAX_ULPS,
                "{name} {mode:?}: {worst} ulp at {worst_at:?}"
            );
            assert!(
                m_abs <= BILINEAR_END_TO_END_ABS,
                "{name} {mode:?}: end to end |gpu - cpu| = {m_abs:e}"
            );
            total += n;
            exact_total += exact;
            worst_total = worst_total.max(worst);
            e2e_exact += m_exact;
            e2e_ulps = e2e_ulps.max(m_ulps);
            e2e_abs = e2e_abs.max(m_abs);
        }
    }
    let pct = |k: usize| 100.0 * k as f64 / total as f64;
    println!(
        "bilinear twins over {total} samples: fetched-texel twin {exact_total} bit-exact ({:.3}%), \
         max {worst_total} ulp; height-map twin {e2e_exact} bit-exact ({:.3}%), max {e2e_ulps} ulp, \
         max |d| {e2e_abs:.2e} (bound {BILINEAR_END_TO_END_ABS:e})",
        pct(exact_total),
        pct(e2e_exact)
    );
    assert!(worst_total <= BILINEAR_MAX_ULPS);
    assert!(e2e_abs <= BILINEAR_END_TO_END_ABS);
    assert_clean(&ctx);
}

/// The gradient bound per component: `|gpu - cpu| <= 4 ε max(|g|, n)`, with
/// `n` the map's size along that axis. The gradient is `n` times texel
/// differences of at most 1, so `n ε` is one rounding at its natural scale;
/// a near-zero gradient comes from cancellation and is judged at that scale,
/// not in its own ulps. The bound holds both against the fetched-texel twin
/// (where it is in fact bit-exact) and end to end against the height map
/// (where each texel difference may carry the driver's UNORM ulp).
const GRADIENT_EPS: f64 = 4.0;

#[test]
fn height_gradient_glsl_matches_gradient_bilinear_f32_within_4_eps_of_map_scale() {
    let ctx = context();
    let mut rng = Rng(0x5EED_0003);
    let mut total = 0usize;
    // [fetched-texel twin, height-map twin]: bit-exact count, max eps, max ulps.
    let mut exact = [0usize; 2];
    let mut rel = [0.0f64; 2];
    let mut max_ulps = [0u64; 2];
    for (name, map) in twin_maps() {
        let samples = sample_on_gpu(&ctx, &map, &mut rng);
        let size = Vec2::new(map.width() as f32, map.height() as f32);
        let mut m_exact = [0usize; 2];
        let mut m_rel = [0.0f64; 2];
        let mut m_ulps = [0u64; 2];
        for (&(uv, mode), g) in samples.queries.iter().zip(&samples.gpu) {
            let wants = [
                gradient_bilinear_f32(&samples.fetched, uv, mode),
                gradient_bilinear_f32(&map, uv, mode),
            ];
            for (t, want) in wants.into_iter().enumerate() {
                let pairs = [(g[1], want.x, size.x), (g[2], want.y, size.y)];
                if pairs.iter().all(|(a, b, _)| a.to_bits() == b.to_bits()) {
                    m_exact[t] += 1;
                }
                for (a, b, axis) in pairs {
                    let scale = f64::from(b.abs().max(axis)) * f64::from(f32::EPSILON);
                    let e = f64::from((a - b).abs()) / scale;
                    assert!(
                        e <= GRADIENT_EPS,
                        "{name} {mode:?} at {uv} (twin {t}): gpu {a} vs cpu {b} ({e:.2} eps)"
                    );
                    m_rel[t] = m_rel[t].max(e);
                    m_ulps[t] = m_ulps[t].max(ulps(a, b));
                }
            }
        }
        let n = samples.queries.len();
        println!(
            "gradient {name:<13} fetched-texel twin: {}/{n} bit-exact, max {:.2} eps, max {} ulp; \
             height-map twin: {}/{n} bit-exact, max {:.2} eps, max {} ulp",
            m_exact[0], m_rel[0], m_ulps[0], m_exact[1], m_rel[1], m_ulps[1]
        );
        total += n;
        for t in 0..2 {
            exact[t] += m_exact[t];
            rel[t] = rel[t].max(m_rel[t]);
            max_ulps[t] = max_ulps[t].max(m_ulps[t]);
        }
    }
    let pct = |k: usize| 100.0 * k as f64 / total as f64;
    println!(
        "gradient twins over {total} samples: fetched-texel twin {} bit-exact ({:.3}%), max {:.2} eps, \
         max {} ulp; height-map twin {} bit-exact ({:.3}%), max {:.2} eps, max {} ulp (bound {GRADIENT_EPS} eps)",
        exact[0],
        pct(exact[0]),
        rel[0],
        max_ulps[0],
        exact[1],
        pct(exact[1]),
        rel[1],
        max_ulps[1]
    );
    assert!(rel[0] <= GRADIENT_EPS && rel[1] <= GRADIENT_EPS);
    assert_clean(&ctx);
}

/// The gathered height cell (`ASP_HEIGHT_GATHER`, one `textureGather`
/// instead of four `texelFetch`, glsl/common/height.glsl) is the texelFetch
/// cell bit for bit on power-of-two maps in repeat addressing, the only
/// case the renderer gathers in: over every query of `map_uvs` (texel
/// centres and cell edges on three tiles each way, signed zeros, values an
/// ulp either side of the tile seam, far tiles, random uvs), the bilinear
/// height and both gradient components are equal bit for bit, and the raw
/// gather holds the four texels the CPU's own addressing of that uv picks
/// (`floor(uv * n - 0.5)` and its +1 neighbour, masked by `n - 1`, in f32
/// as the shader computes it) from the texels `texelFetch` returned: a
/// gather that picked another cell fails here even where the two paths
/// agreed by chance. `asp_gather_quad` (the texel-normal shading's four
/// gathers) holds the quad one texel left of and below each uv's cell.
#[test]
fn gathered_height_cells_equal_the_texel_fetch_cells_bit_for_bit_on_power_of_two_repeat_maps() {
    let ctx = context();
    let mut rng = Rng(0x5EED_0019);
    let maps = [
        (32, 32, BitDepth::Sixteen),
        (64, 16, BitDepth::Eight),
        (2, 32, BitDepth::Sixteen),
        (1, 4, BitDepth::Eight),
    ];
    let mut total = 0usize;
    for (w, h, bits) in maps {
        let map = irregular_map(w, h, bits);
        let image = upload(&ctx, &map);
        let fetched = fetch_on_gpu(&ctx, &image);
        let uvs = map_uvs(w, h, &mut rng);
        let bytes: Vec<u8> = uvs
            .iter()
            .flat_map(|uv| [uv.x.to_le_bytes(), uv.y.to_le_bytes()].concat())
            .collect();
        let n = uvs.len();
        let out = run_twin(
            &ctx,
            "tests/gather_twin.comp",
            &[("ASP_POW2_MAPS", "1"), ("ASP_HEIGHT_GATHER", "1")],
            &bytes,
            Some(&image),
            n as u32,
            n * 16,
        );
        let size = Vec2::new(w as f32, h as f32);
        for (k, uv) in uvs.iter().enumerate() {
            let r = &out[16 * k..16 * k + 16];
            for c in 0..3 {
                assert_eq!(
                    r[c].to_bits(),
                    r[4 + c].to_bits(),
                    "{w}x{h} at {uv}: component {c}, texelFetch {} vs gathered {}",
                    r[c],
                    r[4 + c]
                );
            }
            let x = *uv * size - Vec2::splat(0.5);
            let (i0, j0) = (x.x.floor() as i32, x.y.floor() as i32);
            let wrap = |i: i32, n: u32| (i & (n as i32 - 1)) as u32;
            let (ia, ib) = (wrap(i0, w), wrap(i0 + 1, w));
            let (ja, jb) = (wrap(j0, h), wrap(j0 + 1, h));
            let want = [
                fetched.fetch(ia, jb),
                fetched.fetch(ib, jb),
                fetched.fetch(ib, ja),
                fetched.fetch(ia, ja),
            ];
            for (c, want) in want.iter().enumerate() {
                assert_eq!(
                    f64::from(r[8 + c]),
                    *want,
                    "{w}x{h} at {uv}: gather component {c} picked another texel"
                );
            }
            let (qa, qb) = (wrap(i0 - 1, w), wrap(i0, w));
            let (ra, rb) = (wrap(j0 - 1, h), wrap(j0, h));
            let quad = [
                fetched.fetch(qa, rb),
                fetched.fetch(qb, rb),
                fetched.fetch(qb, ra),
                fetched.fetch(qa, ra),
            ];
            for (c, want) in quad.iter().enumerate() {
                assert_eq!(
                    f64::from(r[12 + c]),
                    *want,
                    "{w}x{h} at {uv}: quad component {c} picked another texel"
                );
            }
        }
        println!(
            "gather {w}x{h}: {n} uvs, height and gradient bit-exact, every gather and quad its texels"
        );
        total += n;
    }
    assert!(total > 10_000, "{total} queries");
    assert_clean(&ctx);
}
