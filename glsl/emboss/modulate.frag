#version 450
// Emboss pass 3 (DST * SRC * 2, depth EQUAL): base colour times the base
// surface's diffuse term.
#include <common/emboss.glsl>

layout(location = 0) out vec4 o_color;

void main() {
    o_color = vec4(asp_emboss_diffuse_term(), 1.0);
}
