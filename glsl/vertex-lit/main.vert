#version 450
// Gouraud: the BRDF per vertex, interpolated; the fragment stage only writes.
#include <common/base_vertex.glsl>
#include <common/frame.glsl>

void main() {
    asp_base_vertex();
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_albedo(a_uv);
    v_gouraud = asp_shade(m, frame.lights, v_position, v_normal, normalize(-v_position));
}
