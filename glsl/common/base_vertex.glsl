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

// Multi-pass techniques depth-test EQUAL against their first pass, so every
// pipeline must compute the same position from the same inputs: `precise`
// on the position (SPIR-V NoContraction on every operation that feeds it)
// rules out the fused multiply-adds and reassociation that could differ
// between them. Not `invariant gl_Position`: glslang puts that Invariant on
// a member of the gl_PerVertex block, which Mesa's SPIR-V front end warns
// about ("Decoration not allowed on struct members").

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
    precise vec4 p = object.model_view * vec4(a_position + shell, 1.0);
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
    precise vec4 clip = frame.proj * p;
    gl_Position = clip;
}

#endif
