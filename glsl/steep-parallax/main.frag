#version 450
// Steep parallax mapping (McGuire & McGuire 2005): n equal layers from the
// outer shell down, lambda_i = i / n for i = 0..n, and the first sample
// inside the relief (lambda_i >= 1 - h(uv(lambda_i)), common/relief.glsl)
// is the answer (from inside the shell the layers span the eye's depth to
// the base, or up to the shell, where a ray meeting nothing is a miss), with no refinement: the landed depth is late by less than
// one layer, 1/n of the slab. n = tunable slot 0 (`layers`, 1..256); the
// loop runs at most ASP_RELIEF_MAX_STEPS + 1 times. lambda = 1 is always
// inside, so the march always hits; status clamped where the grazing clamp
// acted (offset <= 64 s world units).
// Extras (self-shadowing, depth offset, silhouettes, fade): common/relief.glsl.
#define ASP_RELIEF_EXTRAS
#include <common/relief.glsl>

layout(constant_id = 0) const int SHADING = ASP_RELIEF_SHADE_TEXEL_NORMALS;

void main() {
    AspRelief r = asp_relief_setup();
    if (asp_relief_wall(r)) {
        return;
    }
    float fade_w = asp_relief_fade_weight(r);
    if (fade_w >= 1.0) {
        asp_relief_extras_faded(r, SHADING);
        return;
    }
    bool clamped;
    vec2 dir = asp_relief_march_dir(r, clamped);
    int n = clamp(int(asp_tunable(0)), 1, ASP_RELIEF_MAX_STEPS);
    float lambda = r.lambda_to;
    bool hit = false;
#ifdef ASP_UV_FRAMES
    // The mesh's uv followed from step to step (asp_relief_follow).
    vec2 follow = dir;
    float chart = -1.0;
    float at = r.lambda_from;
    vec2 uv_at = r.uv0 + r.lambda_from * dir;
#endif
    for (int i = 0; i <= ASP_RELIEF_MAX_STEPS; ++i) {
        if (i >= n) {
            break;
        }
        float l = asp_relief_lambda(r, float(i) / float(n));
#ifdef ASP_UV_FRAMES
        uv_at = asp_relief_follow(r, uv_at, at, l, follow, chart);
        at = l;
        if (l >= 1.0 - asp_relief_height(r, uv_at)) {
#else
        if (l >= 1.0 - asp_relief_height(r, r.uv0 + l * dir)) {
#endif
            lambda = l;
            hit = true;
            break;
        }
    }
#ifdef ASP_UV_FRAMES
    if (!hit) {
        uv_at = asp_relief_follow(r, uv_at, at, lambda, follow, chart);
    }
    if (!hit && !asp_relief_end_inside(r, asp_relief_height(r, uv_at))) {
        asp_relief_miss(r);
    }
    vec2 uv = uv_at;
#else
    if (!hit && !asp_relief_end_inside(r, asp_relief_height(r, r.uv0 + lambda * dir))) {
        asp_relief_miss(r);
    }
    vec2 uv = r.uv0 + lambda * dir;
#endif
    asp_relief_extras_finish(r, uv, lambda,
                             clamped ? ASP_STATUS_CLAMPED : ASP_STATUS_HIT, SHADING, fade_w);
}
