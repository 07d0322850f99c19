#version 460
// Test twin: the gathered red cell (ASP_HEIGHT_GATHER, asp_red_cell) against
// the texelFetch cell in repeat addressing, for tests/glsl_twins.rs. Compiled
// with ASP_POW2_MAPS and ASP_HEIGHT_GATHER, as the renderer compiles a
// shell-riding technique's fragment stage for a power-of-two repeat map.

#include <common/height.glsl>

layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 0) readonly buffer Queries {
    vec2 uvs[];
};

// Per query four vec4: the texelFetch path (asp_bilinear red, dh/du,
// dh/dv, 0), the gathered path (asp_bilinear_red, asp_red_gradient, 0),
// the raw textureGather and asp_gather_quad of the quad one texel below
// and left of the cell (the texel-normal stencil's first quad).
layout(std430, set = 0, binding = 1) writeonly buffer Results {
    vec4 results[];
};

layout(set = 0, binding = 2) uniform sampler2D height_map;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= uint(uvs.length())) {
        return;
    }
    vec2 uv = uvs[i];
    float h = asp_bilinear(height_map, uv, ASP_ADDRESS_REPEAT).r;
    vec2 g = asp_height_gradient(height_map, uv, ASP_ADDRESS_REPEAT);
    results[4 * i] = vec4(h, g, 0.0);
    float hg = asp_bilinear_red(height_map, uv, ASP_ADDRESS_REPEAT);
    vec2 gg = asp_red_gradient(height_map, uv, ASP_ADDRESS_REPEAT);
    results[4 * i + 1] = vec4(hg, gg, 0.0);
    results[4 * i + 2] = textureGather(height_map, uv, 0);
    vec2 size = vec2(textureSize(height_map, 0));
    precise vec2 x = uv * size - 0.5;
    results[4 * i + 3] = asp_gather_quad(height_map, ivec2(floor(x)) - 1, size);
}
