#version 450
// Emboss pass 3 of mode float (MAX, depth EQUAL): max(D, 0), so a slope
// facing away from the light gets no direct light (bump's max(N'.L, 0))
// rather than a negative one.
layout(location = 0) out vec4 o_color;

void main() {
    o_color = vec4(0.0, 0.0, 0.0, 1.0);
}
