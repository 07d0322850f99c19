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

void main() {
    vec3 n = normalize(v_normal);
    vec3 v = normalize(-v_position);
    float s = material.relief.x;
    // dh/du, dh/dv of the measurement-mode bilinear patch (per uv unit).
    vec2 dh = asp_height_gradient(height_map, v_uv, material.maps.x);
    vec2 dF = s * dh;
    vec3 N = asp_safe_length(cross(v_pu, v_pv)) * n;
    vec3 perturb = dF.x * cross(n, v_pv) + dF.y * cross(v_pu, n);
    vec3 shading_n = normalize(N + v_w * perturb);
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_albedo(v_uv);
    vec3 c = asp_shade(m, frame.lights, v_position, shading_n, v);
    asp_write(c, v_uv, length(v_position), ASP_STATUS_HIT, v_uv);
}
