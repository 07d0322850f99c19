#version 450
// Emboss pass 4 (DST * SRC, depth EQUAL), only for a coloured light: the
// light colour over its largest component (which pass 3 folded in).
#include <common/emboss.glsl>

layout(location = 0) out vec4 o_color;

void main() {
    o_color = vec4(asp_emboss_color_term(), 1.0);
}
