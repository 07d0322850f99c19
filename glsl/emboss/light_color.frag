#version 450
// Emboss's light-colour pass (DST * SRC, depth EQUAL; pass 4 of
// survey-8bit, 5 of float), only for a coloured light: the light colour
// over its largest component (which the diffuse pass folded in).
#include <common/emboss.glsl>

layout(location = 0) out vec4 o_color;

void main() {
    o_color = vec4(asp_emboss_color_term(), 1.0);
}
