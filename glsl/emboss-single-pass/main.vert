#version 450
// The vertex stage of emboss (common/emboss.glsl): the base vertex plus
// the first light's tangent-space direction per vertex.
#include <common/base_vertex.glsl>
#include <common/emboss.glsl>

void main() {
    asp_base_vertex();
    v_gouraud = asp_emboss_light_tangent(v_position, v_normal, v_pu, v_w);
}
