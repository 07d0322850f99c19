#version 450
// Tangent-space normal mapping. The map stores (x, y) of a unit normal in
// (T, B, n); z is rebuilt. A derived map was baked for a reference Jacobian
// (|P_u|, |P_v|) = material.normal_ref.xy, the object's own at its uv centre
// (the renderer derives one map per distinct Jacobian, plan::reference_jacobian);
// its slopes x/z, y/z are rescaled by the pixel's own |P_u|, |P_v|, so
// world-unit heights hold on curved bases, where the Jacobian varies.
// A loaded map (normal_ref = 0) is used as authored.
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
    vec3 t;
    vec3 b;
    bool ok = asp_tangent_frame(n, v_pu, v_w, t, b);
    vec2 xy;
    if (ASP_HARDWARE) {
        ASP_COUNT_SAMPLE(1);
        xy = texture(normal_map, v_uv).rg;
    } else {
        xy = asp_bilinear(normal_map, v_uv, material.maps.x).rg;
    }
    vec3 ts = vec3(xy, sqrt(max(0.0, 1.0 - dot(xy, xy))));
    vec3 shading_n;
    if (material.normal_ref.x > 0.0) {
        vec2 slope = ts.xy / max(ts.z, 1e-6);
        slope *= material.normal_ref.xy / vec2(max(asp_safe_length(v_pu), 1e-20), max(asp_safe_length(v_pv), 1e-20));
        shading_n = normalize(slope.x * t + slope.y * b + n);
    } else {
        shading_n = normalize(ts.x * t + ts.y * b + ts.z * n);
    }
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_albedo(v_uv);
#ifdef ASP_HOST_HOOK
    // The base itself is shaded: s (1 - z0) below the shell.
    asp_host_shade(asp_surface(v_uv, v_uv, v_position, v, shading_n, t, b, n, m.albedo_ks.rgb,
                               vec4(1.0), ok ? ASP_STATUS_HIT : ASP_STATUS_NO_TANGENT,
                               material.relief.x * (1.0 - material.relief.y), 0.0));
#else
    vec3 c = asp_shade(m, frame.lights, v_position, shading_n, v);
    asp_write(c, v_uv, length(v_position), ok ? ASP_STATUS_HIT : ASP_STATUS_NO_TANGENT, v_uv);
#endif
}
