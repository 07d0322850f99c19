#version 450
// Emboss's last pass in mode float (Add, depth EQUAL): the ambient term,
// albedo * ambient, outside the emboss factor, so no slope multiplies it
// away (the survey's 8-bit passes fold it into pass 3 instead).
#include <common/emboss.glsl>

layout(location = 0) out vec4 o_color;

void main() {
    o_color = vec4(asp_emboss_ambient_term(), 1.0);
}
