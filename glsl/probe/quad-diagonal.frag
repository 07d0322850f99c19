#version 450
layout(location = 0) in float e_corner11;
layout(location = 0) out vec4 out_color;

void main() {
    out_color = vec4(e_corner11, 0.0, 0.0, 1.0);
}
