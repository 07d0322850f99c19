// What the shared vertex stage hands every per-pixel fragment stage. All
// vectors are in view space, world units (the view is rigid).
#ifndef ASP_VARYINGS_GLSL
#define ASP_VARYINGS_GLSL

#ifdef ASP_VERTEX_STAGE
#define ASP_VARYING out
#else
#define ASP_VARYING in
#endif

layout(location = 0) ASP_VARYING vec3 v_position;
layout(location = 1) ASP_VARYING vec3 v_normal;
layout(location = 2) ASP_VARYING vec3 v_pu;
layout(location = 3) ASP_VARYING vec3 v_pv;
layout(location = 4) ASP_VARYING vec2 v_uv;
layout(location = 5) ASP_VARYING float v_w;
layout(location = 6) ASP_VARYING vec3 v_shape;
layout(location = 7) ASP_VARYING vec3 v_gouraud;

#endif
