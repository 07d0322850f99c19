#version 450
// Emboss pass 1 (Replace, depth LESS): the height term g/2 * H(uv), less
// g/4 in mode float. Alpha 1 marks the pixel for the encode pass; the
// analysis targets are written here.
#include <common/emboss.glsl>
#include <common/outputs.glsl>

void main() {
    float a = asp_emboss_height_term();
    asp_write(vec3(a), v_uv, length(v_position), ASP_STATUS_HIT, v_uv);
}
