#version 450
// A dense CPU mesh displaced per vertex: the same P' the tessellation path
// evaluates (common/displaced.glsl), at the vertex's unwrapped uv. On an
// imported mesh the vertices are points of the mesh base (Mesh::subdivided)
// and carry its frame, which the fragment stage's normal needs.
#include <common/bindings.glsl>
#include <common/displaced.glsl>

layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec3 a_pu;
layout(location = 3) in vec3 a_pv;
layout(location = 4) in float a_w;
layout(location = 5) in vec2 a_uv;
layout(location = 6) in vec3 a_shape;

layout(location = 0) out vec3 e_view;
layout(location = 1) out vec2 e_uv;
ASP_MESH_FRAME_VARYINGS(out)

void main() {
    precise vec3 p;
    if (object.surface.x == ASP_SURFACE_MESH) {
        p = asp_displaced_mesh_position(a_position, a_normal, a_uv);
    } else {
        p = asp_displaced_position(a_uv);
    }
    e_base_n = a_normal;
    e_base_pu = a_pu;
    e_base_pv = a_pv;
    e_base_shape = a_shape;
    e_base_w = a_w;
    precise vec4 view = object.model_view * vec4(p, 1.0);
    e_view = view.xyz;
    e_uv = a_uv;
    gl_Position = frame.proj * view;
}
