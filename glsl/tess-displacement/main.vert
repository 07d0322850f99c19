#version 450
// Control points for the tessellation stages: view-space base position,
// view-space normal, world |P_u|, |P_v| and the unwrapped uv.
#include <common/bindings.glsl>

layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec3 a_pu;
layout(location = 3) in vec3 a_pv;
layout(location = 4) in float a_w;
layout(location = 5) in vec2 a_uv;
layout(location = 6) in vec3 a_shape;

layout(location = 0) out vec3 c_view;
layout(location = 1) out vec3 c_normal;
layout(location = 2) out vec2 c_jacobian;
layout(location = 3) out vec2 c_uv;
// The mesh base's corner, object space (read by the TES on an imported mesh).
layout(location = 4) out vec3 c_base_p;
layout(location = 5) out vec3 c_base_n;
layout(location = 6) out vec3 c_base_pu;
layout(location = 7) out vec3 c_base_pv;
layout(location = 8) out vec4 c_base_shape_w;

void main() {
    float scale = object.scale.x;
    c_view = (object.model_view * vec4(a_position, 1.0)).xyz;
    c_normal = normalize(mat3(object.normal_view) * a_normal);
    c_jacobian = vec2(length(a_pu), length(a_pv)) * scale;
    c_uv = a_uv;
    c_base_p = a_position;
    c_base_n = a_normal;
    c_base_pu = a_pu;
    c_base_pv = a_pv;
    c_base_shape_w = vec4(a_shape, a_w);
    gl_Position = frame.proj * vec4(c_view, 1.0);
}
