#version 450
// The displaced surface at the tessellated uv: all three gl_TessCoord
// weights (never 1 - u - v), exact where the corners that carry weight
// agree (so a point on a shared edge gets the uv its endpoints give it on
// either patch, and a seam's far side stays on the seam), then
// P' = P(uv) + s (h(uv) - z0) n(uv) (common/displaced.glsl). On an imported
// mesh the patch is a mesh triangle: P and n are its corners' position and
// normal weighed the same way (n renormalised), the frame handed on to the
// fragment stage's normal.
//
// ASP_DOMAIN 1, quad patches (an analytic base only): uv is the bilinear
// mix of the corners (0,0), (1,0), (1,1), (0,1) of the domain, exact on the
// patch's edges (a weight of 0 or 1 takes that corner's value), so both
// patches of an edge give its points one uv. A level-1 patch may come
// turned a quarter (t_rotate, main.tesc), which draws its other diagonal.
#ifndef ASP_DOMAIN
#define ASP_DOMAIN 0
#endif
#if ASP_DOMAIN == 1
#define ASP_PRIMITIVE quads
#else
#define ASP_PRIMITIVE triangles
#endif
#if ASP_SPACING == 1
layout(ASP_PRIMITIVE, fractional_even_spacing, cw) in;
#elif ASP_SPACING == 2
layout(ASP_PRIMITIVE, fractional_odd_spacing, cw) in;
#else
layout(ASP_PRIMITIVE, equal_spacing, cw) in;
#endif

#include <common/bindings.glsl>
#include <common/displaced.glsl>

layout(location = 0) in vec2 t_uv[];
layout(location = 1) in vec3 t_base_p[];
layout(location = 2) in vec3 t_base_n[];
layout(location = 3) in vec3 t_base_pu[];
layout(location = 4) in vec3 t_base_pv[];
layout(location = 5) in vec4 t_base_shape_w[];
#if ASP_DOMAIN == 1
layout(location = 6) patch in float t_rotate;
#endif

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

// a + (b - a) t, exactly a at t = 0 and b at t = 1.
float asp_lerp_exact(float a, float b, float t) {
    if (t == 0.0) {
        return a;
    }
    if (t == 1.0) {
        return b;
    }
    precise float r = a + (b - a) * t;
    return r;
}

vec2 asp_bilerp_uv(vec2 t) {
    float x0 = asp_lerp_exact(t_uv[0].x, t_uv[1].x, t.x);
    float x1 = asp_lerp_exact(t_uv[3].x, t_uv[2].x, t.x);
    float y0 = asp_lerp_exact(t_uv[0].y, t_uv[1].y, t.x);
    float y1 = asp_lerp_exact(t_uv[3].y, t_uv[2].y, t.x);
    return vec2(asp_lerp_exact(x0, x1, t.y), asp_lerp_exact(y0, y1, t.y));
}

#if ASP_DOMAIN == 1
void main() {
    vec2 t = gl_TessCoord.xy;
    // A level-1 patch the TCS turned (main.tesc: drawn along the other
    // diagonal than the device's); only corners reach here then, and the
    // turn maps each to a corner (exact 0 and 1).
    if (t_rotate > 0.5) {
        t = vec2(t.y, 1.0 - t.x);
    }
    precise vec2 uv = asp_bilerp_uv(t);
    precise vec3 p = asp_displaced_position(uv);
    e_base_n = vec3(0.0);
    vec4 w = vec4((1.0 - t.x) * (1.0 - t.y), t.x * (1.0 - t.y), t.x * t.y, (1.0 - t.x) * t.y);
    e_base_pu = w.x * t_base_pu[0] + w.y * t_base_pu[1] + w.z * t_base_pu[2] + w.w * t_base_pu[3];
    e_base_pv = w.x * t_base_pv[0] + w.y * t_base_pv[1] + w.z * t_base_pv[2] + w.w * t_base_pv[3];
    vec4 sw = w.x * t_base_shape_w[0] + w.y * t_base_shape_w[1] + w.z * t_base_shape_w[2] + w.w * t_base_shape_w[3];
    e_base_shape = sw.xyz;
    e_base_w = t_base_shape_w[0].w;
    precise vec4 view = object.model_view * vec4(p, 1.0);
    e_view = view.xyz;
    e_uv = uv;
    gl_Position = frame.proj * view;
}
#else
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
#endif
