#version 450
// Emboss pass 2 (Add, depth EQUAL): the inverted height at uv shifted
// toward the light, 128/255 - g/2 * H(uv + shift * L_t.xy / size) (mode
// survey-8bit) or 1/2 - g/2 * (H(...) - 1/2) (mode float).
#include <common/emboss.glsl>

layout(location = 0) out vec4 o_color;

void main() {
    o_color = vec4(vec3(asp_emboss_shifted_term()), 1.0);
}
