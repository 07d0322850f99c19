#version 450
#include <common/bindings.glsl>
#include <common/frame.glsl>
#include <common/varyings.glsl>
#include <common/outputs.glsl>

layout(location = 8) in vec3 v_vertex_specular;
#ifdef ASP_DOUBLE_SIDED
layout(location = 9) in vec3 v_gouraud_back;
layout(location = 10) in vec3 v_vertex_specular_back;
#endif

void main() {
    vec3 gouraud = v_gouraud;
    vec3 spec = v_vertex_specular;
#ifdef ASP_DOUBLE_SIDED
    if (!gl_FrontFacing) {
        gouraud = v_gouraud_back;
        spec = v_vertex_specular_back;
    }
#endif
    // Without a map v_gouraud is the whole colour (see main.vert).
    vec3 c = gouraud;
    if (material.maps.y != 0) {
        c = asp_albedo(v_uv) * gouraud + spec;
    }
    asp_write(c, v_uv, length(v_position), ASP_STATUS_HIT, v_uv);
}
