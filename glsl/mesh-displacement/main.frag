#version 450
// Shading with the displaced surface's own normal (common/displaced_shade.glsl).
#include <common/displaced_shade.glsl>

layout(location = 0) in vec3 e_view;
layout(location = 1) in vec2 e_uv;

void main() {
    asp_displaced_shade(e_view, e_uv);
}
