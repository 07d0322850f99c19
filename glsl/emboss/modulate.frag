#version 450
// Emboss pass 3 of survey-8bit, 4 of float (DST * SRC * 2, depth EQUAL):
// base colour times the base surface's diffuse term (with the ambient term
// in survey-8bit only).
#include <common/emboss.glsl>

layout(location = 0) out vec4 o_color;

void main() {
    o_color = vec4(asp_emboss_diffuse_term(), 1.0);
}
