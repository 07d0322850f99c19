#version 450
// The displaced surface at the tessellated uv: all three gl_TessCoord
// weights (never 1 - u - v), exact where the corners that carry weight
// agree (so a point on a shared edge gets the uv its endpoints give it on
// either patch, and a seam's far side stays on the seam), then
// P' = P(uv) + s (h(uv) - z0) n(uv) (common/displaced.glsl). On an imported
// mesh the patch is a mesh triangle: P and n are its corners' position and
// normal weighed the same way (n renormalised), the frame handed on to the
// fragment stage's normal.
#if ASP_SPACING == 1
layout(triangles, fractional_even_spacing, cw) in;
#elif ASP_SPACING == 2
layout(triangles, fractional_odd_spacing, cw) in;
#else
layout(triangles, equal_spacing, cw) in;
#endif

#include <common/bindings.glsl>
#include <common/displaced.glsl>

layout(location = 0) in vec2 t_uv[];
layout(location = 1) in vec3 t_base_p[];
layout(location = 2) in vec3 t_base_n[];
layout(location = 3) in vec3 t_base_pu[];
layout(location = 4) in vec3 t_base_pv[];
layout(location = 5) in vec4 t_base_shape_w[];

layout(location = 0) out vec3 e_view;
layout(location = 1) out vec2 e_uv;
ASP_MESH_FRAME_VARYINGS(out)

float asp_weigh(vec3 b, float a0, float a1, float a2) {
    if (b.x == 0.0 && a1 == a2) {
        return a1;
    }
    if (b.y == 0.0 && a0 == a2) {
        return a0;
    }
    if (b.z == 0.0 && a0 == a1) {
        return a0;
    }
    precise float r = b.x * a0 + b.y * a1 + b.z * a2;
    return r;
}

void main() {
    vec3 b = gl_TessCoord;
    precise vec2 uv = vec2(asp_weigh(b, t_uv[0].x, t_uv[1].x, t_uv[2].x),
                           asp_weigh(b, t_uv[0].y, t_uv[1].y, t_uv[2].y));
    precise vec3 p;
    if (object.surface.x == ASP_SURFACE_MESH) {
        vec3 n = vec3(asp_weigh(b, t_base_n[0].x, t_base_n[1].x, t_base_n[2].x),
                      asp_weigh(b, t_base_n[0].y, t_base_n[1].y, t_base_n[2].y),
                      asp_weigh(b, t_base_n[0].z, t_base_n[1].z, t_base_n[2].z));
        precise vec3 base = vec3(asp_weigh(b, t_base_p[0].x, t_base_p[1].x, t_base_p[2].x),
                                 asp_weigh(b, t_base_p[0].y, t_base_p[1].y, t_base_p[2].y),
                                 asp_weigh(b, t_base_p[0].z, t_base_p[1].z, t_base_p[2].z));
        p = asp_displaced_mesh_position(base, normalize(n), uv);
        e_base_n = n;
    } else {
        p = asp_displaced_position(uv);
        e_base_n = vec3(0.0);
    }
    e_base_pu = b.x * t_base_pu[0] + b.y * t_base_pu[1] + b.z * t_base_pu[2];
    e_base_pv = b.x * t_base_pv[0] + b.y * t_base_pv[1] + b.z * t_base_pv[2];
    vec4 sw = b.x * t_base_shape_w[0] + b.y * t_base_shape_w[1] + b.z * t_base_shape_w[2];
    e_base_shape = sw.xyz;
    e_base_w = t_base_shape_w[0].w;
    precise vec4 view = object.model_view * vec4(p, 1.0);
    e_view = view.xyz;
    e_uv = uv;
    gl_Position = frame.proj * view;
}
