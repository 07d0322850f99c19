// The analysis variant's measurement targets (ASP_ANALYSIS; included by
// common/outputs.glsl, never in a timed variant):
//   location 1 o_landed: landed uv (xy), ray distance in world units (z),
//     status (w);
//   location 2 o_base: rasterised base uv (xy), object id + 1 (z), loop
//     iterations (w);
//   location 4 o_normal: the unit shading normal the fragment was lit with
//     (view space, xyz) and 1 (w); 0 where it lit nothing (vertex-lit's
//     colour comes from the vertex stage, emboss's from its passes) and on
//     background.
// (Location 3 is the cost target, common/cost.glsl.)
//
// The normal is the first one the fragment hands asperity's BRDF
// (asp_shade or asp_shade_visible, wrapped below for this variant): the
// landed point's, also where a partly faded fragment then mixes in the
// flat colour.
#ifndef ASP_ANALYSIS_GLSL
#define ASP_ANALYSIS_GLSL

#include <common/lighting.glsl>

layout(location = 1) out vec4 o_landed;
layout(location = 2) out vec4 o_base;
layout(location = 4) out vec4 o_normal;

// The shading normal of the first asp_shade / asp_shade_visible call
// (view space, unit), and whether there was one.
vec3 asp_lit_normal = vec3(0.0);
bool asp_lit = false;

vec3 asp_shade_recorded(AspMaterial m, AspLightSet ls, vec3 p, vec3 n, vec3 v, vec4 visibility) {
    if (!asp_lit) {
        asp_lit_normal = normalize(n);
        asp_lit = true;
    }
    return asp_shade_visible(m, ls, p, n, v, visibility);
}

// Every later call in the fragment stage goes through the recorder (the
// same radiance: asp_shade is asp_shade_visible with visibility 1).
#define asp_shade_visible(m, ls, p, n, v, vis) asp_shade_recorded(m, ls, p, n, v, vis)
#define asp_shade(m, ls, p, n, v) asp_shade_recorded(m, ls, p, n, v, vec4(1.0))

// Writes the three measurement targets.
void asp_analysis_write(vec4 landed, vec4 base, vec4 normal) {
    o_landed = landed;
    o_base = base;
    o_normal = normal;
}

// The recorded shading normal as o_normal holds it.
vec4 asp_analysis_normal() {
    return asp_lit ? vec4(asp_lit_normal, 1.0) : vec4(0.0);
}

#endif
