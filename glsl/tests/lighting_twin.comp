#version 460
// Evaluates asp_shade, asp_shade_visible and the sRGB transfer functions for a list of cases, so
// tests/lighting_twin.rs can compare them with the f64 twin in Rust.

#include <common/lighting.glsl>

layout(local_size_x = 64) in;

struct TwinCase {
    AspMaterial material;
    AspLightSet lights;
    vec4 p;
    vec4 n;
    // xyz: view direction; w: an encoded value in [0, 1] to decode.
    vec4 v_code;
    // per-light visibility factors for asp_shade_visible
    vec4 visibility;
};

layout(std430, set = 0, binding = 0) readonly buffer Cases {
    TwinCase cases[];
};

// Per case: [0] linear radiance (w = decoded v_code.w), [1] encoded radiance,
// [2] asp_shade_visible's linear radiance.
layout(std430, set = 0, binding = 1) writeonly buffer Results {
    vec4 results[];
};

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= uint(cases.length())) {
        return;
    }
    TwinCase c = cases[i];
    vec3 lo = asp_shade(c.material, c.lights, c.p.xyz, c.n.xyz, c.v_code.xyz);
    results[3u * i] = vec4(lo, asp_decode_srgb(c.v_code.w));
    results[3u * i + 1u] = vec4(asp_encode_srgb(lo), 0.0);
    vec3 lv = asp_shade_visible(c.material, c.lights, c.p.xyz, c.n.xyz, c.v_code.xyz, c.visibility);
    results[3u * i + 2u] = vec4(lv, 0.0);
}
