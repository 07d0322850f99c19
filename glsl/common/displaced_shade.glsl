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
#ifdef ASP_HOST_HOOK
#include <common/hook.glsl>
#endif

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
#ifdef ASP_HOST_HOOK
    // The hook's tangent frame is the base's at the vertex (the mesh's
    // interpolated one, or the analytic surface's at uv), its depth the
    // displaced point's below the shell: s (1 - h).
    AspSurfacePoint base;
    if (object.surface.x == ASP_SURFACE_MESH) {
        base = AspSurfacePoint(vec3(0.0), normalize(e_base_n), e_base_pu, e_base_pv, e_base_w,
                               e_base_shape);
    } else {
        base = asp_surface_eval(object.surface.x, object.surface_params, asp_canonical_uv(uv));
    }
    vec3 bn = normalize(mat3(object.normal_view) * base.n);
    vec3 bt;
    vec3 bb;
    asp_tangent_frame(bn, mat3(object.normal_view) * base.pu, base.w, bt, bb);
#ifdef ASP_DOUBLE_SIDED
    if (!gl_FrontFacing) {
        bn = -bn;
        bb = -bb;
    }
#endif
    float below = material.relief.x * (1.0 - asp_height(uv));
    asp_host_shade(asp_surface(uv, uv, p_view, v, n, bt, bb, bn, m.albedo_ks.rgb, vec4(1.0),
                               ASP_STATUS_HIT, below, 0.0));
#else
    vec3 c = asp_shade(m, frame.lights, p_view, n, v);
    asp_write(c, uv, length(p_view), ASP_STATUS_HIT, uv);
#endif
}

#endif
