#version 460
// Test twin: evaluates asp_surface_eval at each query and stores every field,
// for tests/glsl_twins.rs to compare with BaseSurface::eval (f64).

#include <common/surface.glsl>

layout(local_size_x = 64) in;

struct Query {
    vec4 params;
    vec2 uv;
    int kind;
    int pad;
};

layout(std430, set = 0, binding = 0) readonly buffer Queries {
    Query queries[];
};

// 16 floats per query: p, n, pu, pv (3 each), w, shape (3).
layout(std430, set = 0, binding = 1) writeonly buffer Results {
    float results[];
};

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= uint(queries.length())) {
        return;
    }
    Query q = queries[i];
    AspSurfacePoint s = asp_surface_eval(q.kind, q.params, q.uv);
    float f[16] = float[16](s.p.x, s.p.y, s.p.z, s.n.x, s.n.y, s.n.z, s.pu.x, s.pu.y, s.pu.z,
                            s.pv.x, s.pv.y, s.pv.z, s.w, s.shape.x, s.shape.y, s.shape.z);
    for (int k = 0; k < 16; ++k) {
        results[16 * i + uint(k)] = f[k];
    }
}
