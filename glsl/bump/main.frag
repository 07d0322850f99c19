#version 450
// Blinn's bump mapping, the survey's equation (4):
//   N' = N + F_u (n x P_v) + F_v (P_u x n),  F = s (h - z0),
// with N = |P_u x P_v| n (outward) and the unnormalised P_u, P_v of the
// surface in world units. On a mirrored parameterisation (w = -1) P_u x P_v
// points inward, so the perturbation terms take the handedness sign w.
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
    float s = material.relief.x;
    // dh/du, dh/dv of the measurement-mode bilinear patch (per uv unit).
    vec2 dh = asp_height_gradient(height_map, v_uv, material.maps.x);
    vec2 dF = s * dh;
    vec3 N = asp_safe_length(cross(v_pu, v_pv)) * n;
    vec3 perturb = dF.x * cross(n, v_pv) + dF.y * cross(v_pu, n);
    vec3 bumped = N + v_w * perturb;
    // Where |N'|^2 over- or underflows f32 (a uv tile of 1e-30 makes P_u
    // 2e30), N' is divided by its largest component first, so it still has
    // a direction. A degenerate frame (P_u or P_v vanishing in f32, as at a
    // uv tile of 1e30) leaves no normal to perturb (normalize(0) is NaN):
    // shade with n and report the no-tangent fallback, as the relief family
    // does.
    float b2 = dot(bumped, bumped);
    vec3 big = abs(bumped);
    vec3 unit = b2 > 1e-30 && b2 < 1e30
        ? normalize(bumped)
        : normalize(bumped / max(big.x, max(big.y, big.z)));
    bool framed = !any(isnan(unit)) && !any(isinf(unit));
    vec3 shading_n = framed ? unit : n;
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_albedo(v_uv);
#ifdef ASP_HOST_HOOK
    // The base itself is shaded: s (1 - z0) below the shell.
    vec3 t;
    vec3 b;
    asp_tangent_frame(n, v_pu, v_w, t, b);
    asp_host_shade(asp_surface(v_uv, v_uv, v_position, v, shading_n, t, b, n, m.albedo_ks.rgb,
                               vec4(1.0), framed ? ASP_STATUS_HIT : ASP_STATUS_NO_TANGENT,
                               material.relief.x * (1.0 - material.relief.y), 0.0));
#else
    vec3 c = asp_shade(m, frame.lights, v_position, shading_n, v);
    asp_write(c, v_uv, length(v_position), framed ? ASP_STATUS_HIT : ASP_STATUS_NO_TANGENT, v_uv);
#endif
}
