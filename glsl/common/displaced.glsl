// True displacement of the analytic base surface (ARCHITECTURE.md):
//   P'(u, v) = P(u, v) + s (h(u, v) - z0) n(u, v)
// with h the measurement-mode bilinear reconstruction (asp_bilinear), s in
// world units (object-space offset s / object scale). Shared by the
// tessellation evaluation stage of tess-displacement and the vertex stage
// of mesh-displacement, so both describe the same P'.
#ifndef ASP_DISPLACED_GLSL
#define ASP_DISPLACED_GLSL

#include <common/bindings.glsl>
#include <common/height.glsl>
#include <common/surface.glsl>
#include <common/tangent.glsl>

// The uv the surface and the map are evaluated at: the far side of a seam
// (u = u_max on a closed surface, v = v_max on the torus) folds onto the
// canonical u_min (v_min), and a sphere pole takes u = u_min, so every
// vertex that is one point of the surface computes one position, bit for bit.
vec2 asp_canonical_uv(vec2 uv) {
    int kind = object.surface.x;
    vec4 b = object.uv_bounds;
    vec2 c = uv;
    if (kind != ASP_SURFACE_PLANE && c.x >= b.z) {
        c.x = b.x;
    }
    if (kind == ASP_SURFACE_TORUS && c.y >= b.w) {
        c.y = b.y;
    }
    if (kind == ASP_SURFACE_SPHERE && (c.y <= b.y || c.y >= b.w)) {
        c.x = b.x;
    }
    return c;
}

// An imported mesh's displaced object-space position: the interpolated
// base point p and unit normal n (the mesh base, src/scene/gltf.rs), h at
// the interpolated uv as it is (a mesh has no canonical seam fold).
vec3 asp_displaced_mesh_position(vec3 p, vec3 n, vec2 uv) {
    float h = asp_bilinear(height_map, uv, material.maps.x).r;
    precise float f = material.relief.x * (h - material.relief.y);
    precise vec3 q = p + n * (f / object.scale.x);
    return q;
}

// Displaced object-space position at (unwrapped) uv.
vec3 asp_displaced_position(vec2 uv) {
    precise vec2 c = asp_canonical_uv(uv);
    AspSurfacePoint sp = asp_surface_eval(object.surface.x, object.surface_params, c);
    float h = asp_bilinear(height_map, c, material.maps.x).r;
    precise float f = material.relief.x * (h - material.relief.y);
    precise vec3 p = sp.p + sp.n * (f / object.scale.x);
    return p;
}

// Unit normal of P' at uv in view space: w (P'_u x P'_v) with
//   P'_u = P_u + F_u n + F n_u,  n_u = S(P_u)
// (S the shape operator from the surface's (k_TT, k_TB, k_BB)), everything
// in world units per uv. Falls back to the base normal where P' is
// degenerate (a sphere pole).
vec3 asp_displaced_normal_at(AspSurfacePoint sp, vec2 c, vec2 uv) {
    float scale = object.scale.x;
    float s = material.relief.x;
    float f = s * (asp_bilinear(height_map, c, material.maps.x).r - material.relief.y);
    vec2 df = s * asp_height_gradient(height_map, uv, material.maps.x);
    vec3 t = vec3(1.0, 0.0, 0.0);
    vec3 b = vec3(0.0, 0.0, 1.0);
    vec3 nu = vec3(0.0);
    vec3 nv = vec3(0.0);
    if (asp_tangent_frame(sp.n, sp.pu, sp.w, t, b)) {
        vec2 pu_tb = vec2(dot(sp.pu, t), dot(sp.pu, b));
        vec2 pv_tb = vec2(dot(sp.pv, t), dot(sp.pv, b));
        vec3 k = sp.shape;
        nu = (k.x * pu_tb.x + k.y * pu_tb.y) * t + (k.y * pu_tb.x + k.z * pu_tb.y) * b;
        nv = (k.x * pv_tb.x + k.y * pv_tb.y) * t + (k.y * pv_tb.x + k.z * pv_tb.y) * b;
    }
    vec3 dpu = sp.pu * scale + df.x * sp.n + f * nu;
    vec3 dpv = sp.pv * scale + df.y * sp.n + f * nv;
    vec3 n = sp.w * cross(dpu, dpv);
    float len = length(n);
    vec3 obj = len > 1e-12 * dot(dpu, dpu) + 1e-30 ? n / len : sp.n;
    return normalize(mat3(object.normal_view) * obj);
}

vec3 asp_displaced_normal(vec2 uv) {
    precise vec2 c = asp_canonical_uv(uv);
    AspSurfacePoint sp = asp_surface_eval(object.surface.x, object.surface_params, c);
    return asp_displaced_normal_at(sp, c, uv);
}

// The mesh base's frame, object space, interpolated by the stage before the
// fragment stage (locations 2..6 after e_view and e_uv; written by both
// displacement techniques, zero and unread on analytic bases).
#define ASP_MESH_FRAME_VARYINGS(dir)                  \
    layout(location = 2) dir vec3 e_base_n;           \
    layout(location = 3) dir vec3 e_base_pu;          \
    layout(location = 4) dir vec3 e_base_pv;          \
    layout(location = 5) dir vec3 e_base_shape;       \
    layout(location = 6) flat dir float e_base_w;

#endif
