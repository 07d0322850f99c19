#version 450
// The skirt of a true-displacement plane (tess- and mesh-displacement, a
// plane whose relief_sides are walls): the slab's four side walls, drawn
// from outside (draw mode 4) from the relief's lowest level (h = 0) up to
// the shell. The wall facing the eye keeps the fragments below the
// surface at their boundary uv, the exact bilinear h there (so the skirt's
// top follows h along the boundary per pixel, not per tessellated vertex),
// shaded as the marchers' wall hits: the wall's outward normal, the albedo
// at the boundary uv, status wall, landed uv = the boundary uv, the
// fragment's own depth (common/relief.glsl, asp_relief_wall). Fragments
// above the surface are discarded: the displaced mesh draws the relief.
#include <common/relief.glsl>

void main() {
    AspRelief r = asp_relief_setup();
    if (!asp_relief_wall(r)) {
        discard;
    }
}
