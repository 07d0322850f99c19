//! The GLSL BRDF (`glsl/common/lighting.glsl`, f32 on the GPU) agrees with its
//! f64 Rust twin (`lighting`) on deterministic random inputs, grazing
//! lights, a point light closer than `POINT_D_MIN` and exponents 1..512.

mod support;

use asperity::gpu::{
    BindingKind, Buffer, BufferUsage, ComputePipeline, ComputePipelineDesc, DescriptorPool,
    DescriptorWrite, MemoryKind, SetLayoutBinding, SetLayoutDesc, ShaderStage, ShaderStageDesc,
};
use asperity::lighting::{
    Light, LightSet, MAX_LIGHTS, Material, decode_srgb, encode_srgb, quantize_unorm8, shade,
    shade_visible,
};
use glam::DVec3;
use support::{assert_clean, context, shaders};

const CASES: usize = 512;
/// Bytes of one `TwinCase` in std430: material, light set, p, n, v_code,
/// visibility.
const CASE_SIZE: usize = Material::STD140_SIZE + LightSet::STD140_SIZE + 4 * 16;
/// Below this radiance the relative error is taken against this floor
/// instead (an absolute 1e-7, about 1/3000 of the darkest sRGB8 step).
const RELATIVE_FLOOR: f64 = 1e-3;

/// SplitMix64: deterministic and good enough to spread test inputs.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    fn direction(&mut self) -> DVec3 {
        loop {
            let d = DVec3::new(
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            );
            let len = d.length();
            if len > 0.1 && len <= 1.0 {
                return d / len;
            }
        }
    }
}

/// Inputs of one case, already rounded to what the GPU receives.
struct Case {
    material: Material,
    lights: LightSet,
    p: DVec3,
    n: DVec3,
    v: DVec3,
    code: f32,
    /// Per-light factors for `shade_visible` (exact in f32).
    visibility: [f64; MAX_LIGHTS],
}

fn f32x3(v: DVec3) -> DVec3 {
    v.as_vec3().as_dvec3()
}

fn make_case(rng: &mut Rng, i: usize) -> Case {
    let n = rng.direction();
    let p = f32x3(DVec3::new(
        rng.range(-2.0, 2.0),
        rng.range(-2.0, 2.0),
        rng.range(-2.0, 2.0),
    ));
    let mut v = rng.direction();
    if v.dot(n) < 0.0 && rng.unit() < 0.9 {
        v = -v;
    }
    let n_exp = match i % 16 {
        0 => 1.0,
        1 => 512.0,
        _ => 512f64.powf(rng.unit()),
    };
    let ambient = if i % 3 == 0 { 0.0 } else { rng.range(0.0, 0.2) };
    let albedo = DVec3::new(rng.unit(), rng.unit(), rng.unit());
    let material = Material::new(albedo, rng.unit(), n_exp, ambient).unwrap();
    let count = i % (MAX_LIGHTS + 1);
    let mut lights = Vec::new();
    for k in 0..count {
        let color = DVec3::new(rng.unit(), rng.unit(), rng.unit());
        let intensity = rng.range(0.0, 5.0);
        let mut dir = rng.direction();
        if dir.dot(n) < 0.0 && rng.unit() < 0.8 {
            dir = -dir;
        }
        let light = match (i % 4, k) {
            // Grazing: N·L within ±1e-4 of zero.
            (1, 0) => {
                let tangent = (dir - n * dir.dot(n)).normalize();
                Light::directional(tangent + n * rng.range(-1e-4, 1e-4), color, intensity)
            }
            // A point light at 1e-4 world units, ten times closer than d_min.
            (2, 0) => {
                let up = if dir.dot(n) > 0.0 { dir } else { -dir };
                Light::point(p + up * 1e-4, color, intensity)
            }
            _ if rng.unit() < 0.5 => Light::directional(dir, color, intensity),
            _ => Light::point(p + dir * 10f64.powf(rng.range(-2.0, 1.0)), color, intensity),
        };
        lights.push(light);
    }
    Case {
        material,
        lights: LightSet::new(&lights).unwrap(),
        p,
        // Unnormalised on purpose: both twins normalise.
        n: f32x3(n * rng.range(0.5, 2.0)),
        v: f32x3(v * rng.range(0.5, 2.0)),
        code: (i % 256) as f32 / 255.0,
        // Blocked, unoccluded, a penumbra value and out of range (clamped);
        // no draw from `rng`, so the cases are those the test always had.
        visibility: [
            0.0,
            1.0,
            ((i * 37 % 101) as f32 / 100.0) as f64,
            [1.5, -0.5][i % 2],
        ],
    }
}

fn case_bytes(c: &Case, out: &mut Vec<u8>) {
    out.extend_from_slice(&c.material.std140_bytes());
    out.extend_from_slice(&c.lights.std140_bytes());
    for (v, w) in [(c.p, 1.0), (c.n, 0.0), (c.v, c.code)] {
        for x in [v.x as f32, v.y as f32, v.z as f32, w] {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    for x in c.visibility {
        out.extend_from_slice(&(x as f32).to_le_bytes());
    }
}

fn floats(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect()
}

#[test]
fn glsl_shade_and_srgb_match_f64_twin() {
    let ctx = context();
    let sc = shaders();
    let comp = sc
        .compile("lighting-twin", "tests/lighting_twin.comp", &[])
        .unwrap();
    let storage = |binding| SetLayoutBinding {
        binding,
        kind: BindingKind::StorageBuffer,
        stages: vec![ShaderStage::Compute],
    };
    let pipeline = ComputePipeline::new(
        &ctx,
        &ComputePipelineDesc {
            name: "lighting-twin".into(),
            stage: ShaderStageDesc {
                stage: comp.stage,
                spirv: comp.spirv,
                specialization: vec![],
            },
            set_layouts: vec![SetLayoutDesc {
                bindings: vec![storage(0), storage(1)],
            }],
            push_constants: None,
        },
    )
    .unwrap();

    let mut rng = Rng(0x11_6417);
    let cases: Vec<Case> = (0..CASES).map(|i| make_case(&mut rng, i)).collect();
    let mut bytes = Vec::with_capacity(CASES * CASE_SIZE);
    for c in &cases {
        case_bytes(c, &mut bytes);
    }
    assert_eq!(bytes.len(), CASES * CASE_SIZE);
    let input = Buffer::with_data(&ctx, &bytes, BufferUsage::STORAGE, "twin-cases").unwrap();
    let output = Buffer::new(
        &ctx,
        (CASES * 3 * 16) as u64,
        BufferUsage::STORAGE,
        MemoryKind::Readback,
        "twin-results",
    )
    .unwrap();
    let pool = DescriptorPool::new(&ctx, 1).unwrap();
    let set = pool
        .allocate_for_compute(
            &pipeline,
            0,
            &[
                DescriptorWrite::Storage(0, &input),
                DescriptorWrite::Storage(1, &output),
            ],
        )
        .unwrap();
    let mut cmds = ctx.commands().unwrap();
    cmds.bind_compute_pipeline(&pipeline);
    cmds.bind_compute_set(&pipeline, 0, &set);
    cmds.dispatch(CASES.div_ceil(64) as u32, 1, 1);
    cmds.memory_barrier();
    ctx.submit_and_wait(cmds).unwrap();
    let out = floats(output.read().unwrap());

    let mut max_rel = 0.0f64;
    let mut max_rel_visible = 0.0f64;
    let mut max_lsb = 0i32;
    let mut max_decode_rel = 0.0f64;
    let mut grazing_checked = 0;
    let mut near_point_checked = 0;
    for (i, c) in cases.iter().enumerate() {
        let want = shade(&c.material, &c.lights, c.p, c.n, c.v);
        assert!(want.is_finite(), "case {i}: {want}");
        let got = &out[12 * i..12 * i + 12];
        for ch in 0..3 {
            let (g, w) = (got[ch] as f64, want[ch]);
            let rel = (g - w).abs() / w.abs().max(RELATIVE_FLOOR);
            assert!(rel < 1e-4, "case {i} channel {ch}: gpu {g} vs f64 {w}");
            max_rel = max_rel.max(rel);
            let lsb =
                quantize_unorm8(got[4 + ch] as f64) as i32 - quantize_unorm8(encode_srgb(w)) as i32;
            assert!(lsb.abs() <= 1, "case {i} channel {ch}: {lsb} LSB");
            max_lsb = max_lsb.max(lsb.abs());
        }
        let want_v = shade_visible(&c.material, &c.lights, c.p, c.n, c.v, c.visibility);
        for ch in 0..3 {
            let (g, w) = (got[8 + ch] as f64, want_v[ch]);
            let rel = (g - w).abs() / w.abs().max(RELATIVE_FLOOR);
            assert!(
                rel < 1e-4,
                "case {i} channel {ch} (visible): gpu {g} vs f64 {w}"
            );
            max_rel_visible = max_rel_visible.max(rel);
        }
        let decoded = decode_srgb(c.code as f64);
        max_decode_rel =
            max_decode_rel.max((got[3] as f64 - decoded).abs() / decoded.max(RELATIVE_FLOOR));
        if c.lights.count > 0 && i % 4 == 1 {
            grazing_checked += 1;
        }
        if c.lights.count > 0 && i % 4 == 2 {
            near_point_checked += 1;
        }
    }
    eprintln!(
        "lighting twin over {CASES} cases: max relative error {max_rel:.3e}, \
         max sRGB8 difference {max_lsb} LSB, max decode relative error {max_decode_rel:.3e}, \
         shade_visible max relative error {max_rel_visible:.3e}"
    );
    assert!(max_decode_rel < 1e-5, "{max_decode_rel}");
    assert!(grazing_checked >= 64 && near_point_checked >= 64);
    assert_clean(&ctx);
}
