#version 450
// A dense CPU mesh displaced per vertex: the same P' the tessellation path
// evaluates (common/displaced.glsl), at the vertex's unwrapped uv.
#include <common/bindings.glsl>
#include <common/displaced.glsl>

layout(location = 5) in vec2 a_uv;

layout(location = 0) out vec3 e_view;
layout(location = 1) out vec2 e_uv;

void main() {
    precise vec3 p = asp_displaced_position(a_uv);
    precise vec4 view = object.model_view * vec4(p, 1.0);
    e_view = view.xyz;
    e_uv = a_uv;
    gl_Position = frame.proj * view;
}
