#version 450
// Per-pixel lighting of the base surface: the interpolated normal, renormalised.
#include <common/bindings.glsl>
#include <common/frame.glsl>
#include <common/varyings.glsl>
#include <common/outputs.glsl>
#ifdef ASP_HOST_HOOK
#include <common/hook.glsl>
#endif

void main() {
    vec3 n = normalize(v_normal);
    vec3 v = normalize(-v_position);
    vec3 albedo = asp_albedo(v_uv);
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = albedo;
#ifdef ASP_HOST_HOOK
    // The base itself is shaded: s (1 - z0) below the shell.
    vec3 t;
    vec3 b;
    asp_tangent_frame(n, v_pu, v_w, t, b);
    asp_host_shade(asp_surface(v_uv, v_uv, v_position, v, n, t, b, n, m.albedo_ks.rgb,
                               vec4(1.0), ASP_STATUS_HIT,
                               material.relief.x * (1.0 - material.relief.y), 0.0));
#else
    vec3 c = asp_shade(m, frame.lights, v_position, n, v);
    asp_write(c, v_uv, length(v_position), ASP_STATUS_HIT, v_uv);
#endif
}
