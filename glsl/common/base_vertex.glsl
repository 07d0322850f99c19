// stage: vert
// The shared vertex stage: object space to camera-relative view space.
#ifndef ASP_BASE_VERTEX_GLSL
#define ASP_BASE_VERTEX_GLSL

#define ASP_VERTEX_STAGE
#include <common/bindings.glsl>
#include <common/varyings.glsl>

layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec3 a_pu;
layout(location = 3) in vec3 a_pv;
layout(location = 4) in float a_w;
layout(location = 5) in vec2 a_uv;
layout(location = 6) in vec3 a_shape;

// invariant: multi-pass techniques depth-test EQUAL against their first pass.
invariant gl_Position;

void asp_base_vertex() {
    float scale = object.scale.x;
    // The outer shell of the relief, in object units (s is in world units);
    // with the eye inside the shell (draw modes, common/relief.glsl) the
    // relief's lowest level, s z0 below the base (mode 1), or nothing for
    // the slab's side walls, whose vertices stand at their heights (modes 3
    // and 4).
    int mode = object.surface.w;
    float push = mode >= 3 ? 0.0 : material.relief.w - (mode == 1 ? material.relief.x : 0.0);
    vec3 shell = a_normal * (push / scale);
    vec4 p = object.model_view * vec4(a_position + shell, 1.0);
    mat3 r = mat3(object.normal_view);
    v_position = p.xyz;
    v_normal = normalize(r * a_normal);
    // P_u, P_v scale with the object: world units per uv.
    v_pu = r * a_pu * scale;
    v_pv = r * a_pv * scale;
    v_uv = a_uv;
    v_w = a_w;
    // Curvatures scale inversely with size.
    v_shape = a_shape / scale;
    v_gouraud = vec3(0.0);
    gl_Position = frame.proj * p;
}

#endif
