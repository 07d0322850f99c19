#version 450
// Parallax mapping with offset limiting (Welsh 2004): Kaneko's offset
// without the division by V . n,
//   uv' = uv + J^-1 s (h - z0) V_perp,
// so the tangent offset never exceeds the height: |offset| <= s |h - z0| sin
// <= s max(z0, 1 - z0) world units for every view, with no clamp (status is
// always hit, or no-tangent on a degenerate frame). The price is the
// flattening Tatarchuk names: the true offset is s |h - z0| tan, so the
// surface lands too shallow by the factor cos(theta). Rasterises the base;
// the landed 3D point is P + s (h - z0) (V_perp + n).
#include <common/relief.glsl>

layout(constant_id = 0) const int SHADING = ASP_RELIEF_SHADE_TEXEL_NORMALS;

void main() {
    AspRelief r = asp_relief_setup();
    float s = material.relief.x;
    float z0 = material.relief.y;
    float h = asp_relief_height(r, r.uv0);
    float k = s * (h - z0);
    vec3 offset = k * r.v_perp;
    vec2 uv = r.uv0 + asp_relief_to_uv(r, offset);
    vec3 point = r.p0 + offset + k * r.n;
    asp_relief_finish(r, uv, point, ASP_STATUS_HIT, SHADING);
}
