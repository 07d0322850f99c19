#version 460
// Test twin: asp_bilinear and asp_height_gradient at each query's uv and
// address mode, for tests/glsl_twins.rs to compare with the f32 Rust twins.

#include <common/height.glsl>

layout(local_size_x = 64) in;

struct Query {
    vec2 uv;
    int address_mode;
    int pad;
};

layout(std430, set = 0, binding = 0) readonly buffer Queries {
    Query queries[];
};

// Per query: (bilinear red, dh/du, dh/dv, 0).
layout(std430, set = 0, binding = 1) writeonly buffer Results {
    vec4 results[];
};

layout(set = 0, binding = 2) uniform sampler2D height_map;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= uint(queries.length())) {
        return;
    }
    Query q = queries[i];
    float h = asp_bilinear(height_map, q.uv, q.address_mode).r;
    vec2 g = asp_height_gradient(height_map, q.uv, q.address_mode);
    results[i] = vec4(h, g, 0.0);
}
