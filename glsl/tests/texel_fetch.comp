#version 460
// Test twin: the raw texelFetch of every texel at mip 0, row-major, so
// tests/glsl_twins.rs can check the driver's UNORM conversion (v / max).

layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 1) writeonly buffer Results {
    float results[];
};

layout(set = 0, binding = 2) uniform sampler2D height_map;

void main() {
    ivec2 n = textureSize(height_map, 0);
    uint i = gl_GlobalInvocationID.x;
    if (i >= uint(n.x * n.y)) {
        return;
    }
    ivec2 ij = ivec2(int(i) % n.x, int(i) / n.x);
    results[i] = texelFetch(height_map, ij, 0).r;
}
