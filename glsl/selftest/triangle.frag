#version 450
layout(location = 0) in vec3 e_color;
layout(location = 0) out vec4 o_color;

void main() {
    o_color = vec4(e_color, 1.0);
}
