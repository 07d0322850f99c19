#version 450
// Per-pixel lighting of the base surface: the interpolated normal, renormalised.
#include <common/bindings.glsl>
#include <common/frame.glsl>
#include <common/varyings.glsl>
#include <common/outputs.glsl>

void main() {
    vec3 n = normalize(v_normal);
    vec3 v = normalize(-v_position);
    vec3 albedo = asp_albedo(v_uv);
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = albedo;
    vec3 c = asp_shade(m, frame.lights, v_position, n, v);
    asp_write(c, v_uv, length(v_position), ASP_STATUS_HIT, v_uv);
}
