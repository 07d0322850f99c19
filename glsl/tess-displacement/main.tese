#version 450
// The displaced surface at the tessellated uv: all three gl_TessCoord
// weights (never 1 - u - v), exact where the corners that carry weight
// agree (so a point on a shared edge gets the uv its endpoints give it on
// either patch, and a seam's far side stays on the seam), then
// P' = P(uv) + s (h(uv) - z0) n(uv) (common/displaced.glsl).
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

layout(location = 0) out vec3 e_view;
layout(location = 1) out vec2 e_uv;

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
    precise vec3 p = asp_displaced_position(uv);
    precise vec4 view = object.model_view * vec4(p, 1.0);
    e_view = view.xyz;
    e_uv = uv;
    gl_Position = frame.proj * view;
}
