#version 450
#include <common/bindings.glsl>
#include <common/varyings.glsl>
#include <common/outputs.glsl>

void main() {
    asp_write(v_gouraud, v_uv, length(v_position), ASP_STATUS_HIT, v_uv);
}
