#version 450
// Parallax mapping (Kaneko et al. 2001, the survey's equations 7-8) on the
// shared surface: one height sample at the rasterised base uv, then
//   uv' = uv + J^-1 s (h - z0) V_perp / max(V . n, eps)
// (J^-1 and V_perp as in common/relief.glsl): the point where the view ray
// crosses the height s (h - z0) above the base, if the relief were flat
// there. eps = tunable slot 0 (`min_cos`, default 0.05, about 87 degrees
// from the normal): V . n < eps (grazing, or a back-facing interpolated
// normal) is clamped to eps and reported ASP_STATUS_CLAMPED, so the offset is
// finite for every view and bounded by s max(z0, 1 - z0) / eps world units
// (s |h - z0| tan(theta) where no clamp acts). Rasterises the base (not the
// shell): the landed point P + s (h - z0) (V_perp / max(cos, eps) + n) is on
// the view ray unless clamped.
#include <common/relief.glsl>

layout(constant_id = 0) const int SHADING = ASP_RELIEF_SHADE_TEXEL_NORMALS;

void main() {
    AspRelief r = asp_relief_setup();
    float eps = asp_tunable(0);
    float s = material.relief.x;
    float z0 = material.relief.y;
    float h = asp_relief_height(r, r.uv0);
    float c = max(r.cos_v, eps);
    float k = s * (h - z0);
    vec3 offset = k * r.v_perp / c;
    vec2 uv = r.uv0 + asp_relief_to_uv(r, offset);
    vec3 point = r.p0 + offset + k * r.n;
    float status = r.cos_v < eps ? ASP_STATUS_CLAMPED : ASP_STATUS_HIT;
    asp_relief_finish(r, uv, point, status, SHADING);
}
