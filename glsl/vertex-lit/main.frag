#version 450
#include <common/bindings.glsl>
#include <common/frame.glsl>
#include <common/varyings.glsl>
#include <common/outputs.glsl>

layout(location = 8) in vec3 v_vertex_specular;

void main() {
    // Without a map v_gouraud is the whole colour (see main.vert).
    vec3 c = v_gouraud;
    if (material.maps.y != 0) {
        c = asp_albedo(v_uv) * v_gouraud + v_vertex_specular;
    }
    asp_write(c, v_uv, length(v_position), ASP_STATUS_HIT, v_uv);
}
