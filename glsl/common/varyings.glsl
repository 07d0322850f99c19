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
layout(location = 2) ASP_VARYING vec3 v_pu;
layout(location = 3) ASP_VARYING vec3 v_pv;
layout(location = 4) ASP_VARYING vec2 v_uv;
#if defined(ASP_DOUBLE_SIDED) && !defined(ASP_VERTEX_STAGE)
// A double-sided material (render::plan, DOUBLE_SIDED_DEFINE; the pipeline
// culls nothing): a back face is the same surface seen from its other side,
// its normal flipped and with it the handedness, so B = w (n x T) still
// runs along +v. P_u and P_v are the uv's derivatives and do not change
// sides: a relief is carved into the back face as into the front, and a
// back face seen in a mirror of its front's view shows the front's picture.
layout(location = 1) in vec3 v_normal_front;
layout(location = 5) in float v_w_front;
#define v_normal (gl_FrontFacing ? v_normal_front : -v_normal_front)
#define v_w (gl_FrontFacing ? v_w_front : -v_w_front)
#else
layout(location = 1) ASP_VARYING vec3 v_normal;
layout(location = 5) ASP_VARYING float v_w;
#endif
layout(location = 6) ASP_VARYING vec3 v_shape;
layout(location = 7) ASP_VARYING vec3 v_gouraud;

#endif
