// The fragment stage both displacement techniques share: the BRDF with the
// exact normal of the displaced surface at the landed uv (lighting follows
// the displacement), the albedo at the same uv, and the analysis outputs
// (landed uv = the interpolated vertex uv, distance = camera distance of the
// displaced point, base uv = the same uv: the vertex sits over it).
#ifndef ASP_DISPLACED_SHADE_GLSL
#define ASP_DISPLACED_SHADE_GLSL

#include <common/bindings.glsl>
#include <common/frame.glsl>
#include <common/displaced.glsl>
#include <common/outputs.glsl>

ASP_MESH_FRAME_VARYINGS(in)

void asp_displaced_shade(vec3 p_view, vec2 uv) {
    vec3 n;
    if (object.surface.x == ASP_SURFACE_MESH) {
        AspSurfacePoint sp;
        sp.p = vec3(0.0);
        sp.n = normalize(e_base_n);
        sp.pu = e_base_pu;
        sp.pv = e_base_pv;
        sp.w = e_base_w;
        sp.shape = e_base_shape;
        n = asp_displaced_normal_at(sp, uv, uv);
    } else {
        n = asp_displaced_normal(uv);
    }
#ifdef ASP_DOUBLE_SIDED
    // A double-sided material's back face: the displaced sheet seen from
    // its other side (common/varyings.glsl).
    if (!gl_FrontFacing) {
        n = -n;
    }
#endif
    vec3 v = normalize(-p_view);
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_albedo(uv);
    vec3 c = asp_shade(m, frame.lights, p_view, n, v);
    asp_write(c, uv, length(p_view), ASP_STATUS_HIT, uv);
}

#endif
