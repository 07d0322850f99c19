#version 450
// The one vertex stage every emboss pass runs (the same SPIR-V, and the
// `precise` position of common/base_vertex.glsl, so the EQUAL depth test of
// passes 2-4 hits exactly pass 1's fragments), plus the first light's
// tangent-space direction per vertex.
#include <common/base_vertex.glsl>
#include <common/emboss.glsl>

void main() {
    asp_base_vertex();
    v_gouraud = asp_emboss_light_tangent(v_position, v_normal, v_pu, v_w);
}
