#version 450
// The layout of glsl/tess-displacement/main.tese's quad domain with equal
// spacing (the diagonal it draws at level 1 is the one probed). The domain
// covers the target, domain (u, v) at pixel (u W, v H), carrying u v: 1 at
// the domain's corner (1, 1), 0 at the other three, so between the
// corners it interpolates to the barycentric weight of (1, 1) in whichever
// triangle a pixel lies.
layout(quads, equal_spacing, cw) in;

layout(location = 0) out float e_corner11;

void main() {
    vec2 t = gl_TessCoord.xy;
    e_corner11 = t.x * t.y;
    gl_Position = vec4(2.0 * t - 1.0, 0.5, 1.0);
}
