#version 450
// Relief mapping (Policarpo, Oliveira & Comba 2005): a linear search from
// the outer shell, lambda_i = i / n_lin for i = 0..n_lin, to the first
// sample inside the relief (lambda >= 1 - h, common/relief.glsl), then
// binary_steps bisections of the bracket [lambda_{i-1}, lambda_i]; it lands
// on the bracket's inner end, as the paper's shader does (late by at most
// 1 / (n_lin 2^binary_steps) of the slab). The search samples lambda = 0
// (the shell itself) as pom and steep do: relief that reaches the shell
// (h = 1 with z0 = 1, the brick tops of bricks-plane) is found there even
// where an edge lies closer than one step (starting at 1 / n_lin skipped it:
// 24 + 6 steps at 15 degrees gave p99 12.5 texels). Tunables: linear_steps (slot 0,
// 1..256), binary_steps (slot 1, 0..32), max_error_px (slot 2); loops bounded
// by ASP_RELIEF_MAX_STEPS and 32. With max_error_px > 0 the bisections are
// per pixel instead: they stop once landing on the bracket's inner end may
// miss by at most that many screen pixels (asp_relief_bracket_px: the
// bracket's length and the gap at its inner end, by the pixel's own
// footprint), up to 32, so far and grazing pixels bisect less and near ones
// more; binary_steps is then unused. The march always hits (lambda = 1 is
// inside); status clamped where the grazing clamp acted.
// Extras (self-shadowing, depth offset, silhouettes, fade): common/relief.glsl.
#define ASP_RELIEF_EXTRAS
#include <common/relief.glsl>

layout(constant_id = 0) const int SHADING = ASP_RELIEF_SHADE_TEXEL_NORMALS;

#define ASP_RELIEF_MAX_BINARY 32

bool asp_inside(AspRelief r, vec2 dir, float l) {
    return l >= 1.0 - asp_relief_height(r, r.uv0 + l * dir);
}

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
    int nb = clamp(int(asp_tunable(1)), 0, ASP_RELIEF_MAX_BINARY);
    float a = r.lambda_from;
    float b = r.lambda_to;
    bool hit = false;
    // The gap lambda - (1 - h) at b (>= 0: inside).
    float gap_b = 0.0;
#ifdef ASP_UV_FRAMES
    // The mesh's uv followed from layer to layer (asp_relief_follow); the
    // binary search's points interpolated linearly between the bracket's
    // two layers' uvs.
    vec2 follow = dir;
    float chart = -1.0;
    vec2 uv_a = r.uv0 + r.lambda_from * dir;
    vec2 uv_b = r.uv0 + r.lambda_to * dir;
#endif
    for (int i = 0; i <= ASP_RELIEF_MAX_STEPS; ++i) {
        if (i > n) {
            break;
        }
        float l = asp_relief_lambda(r, float(i) / float(n));
#ifdef ASP_UV_FRAMES
        uv_b = asp_relief_follow(r, uv_a, a, l, follow, chart);
        float g = l - (1.0 - asp_relief_height(r, uv_b));
#else
        float g = l - (1.0 - asp_relief_height(r, r.uv0 + l * dir));
#endif
        if (g >= 0.0) {
            b = l;
            gap_b = g;
            hit = true;
            break;
        }
        a = l;
#ifdef ASP_UV_FRAMES
        uv_a = uv_b;
#endif
    }
    // From behind the shell a ray meeting nothing is a miss; below it the
    // last step, lambda = 1, is always inside.
    if (!hit) {
        asp_relief_miss(r);
    }
    float budget = asp_tunable(2);
    if (budget > 0.0) {
        // Bisect until landing on b may miss by at most budget pixels.
        AspPixelScale k = asp_relief_pixel_scale(r, dir);
        for (int j = 0; j < ASP_RELIEF_MAX_BINARY; ++j) {
            if (asp_relief_bracket_px(k, b - a, gap_b) <= budget) {
                break;
            }
            float m = 0.5 * (a + b);
#ifdef ASP_UV_FRAMES
            vec2 uv_m = mix(uv_a, uv_b, 0.5);
            float g = m - (1.0 - asp_relief_height(r, uv_m));
            if (g >= 0.0) {
                b = m;
                gap_b = g;
                uv_b = uv_m;
            } else {
                a = m;
                uv_a = uv_m;
            }
#else
            float g = m - (1.0 - asp_relief_height(r, r.uv0 + m * dir));
            if (g >= 0.0) {
                b = m;
                gap_b = g;
            } else {
                a = m;
            }
#endif
        }
    } else {
        for (int j = 0; j < ASP_RELIEF_MAX_BINARY; ++j) {
            if (j >= nb) {
                break;
            }
            float m = 0.5 * (a + b);
#ifdef ASP_UV_FRAMES
            vec2 uv_m = mix(uv_a, uv_b, 0.5);
            if (m >= 1.0 - asp_relief_height(r, uv_m)) {
                b = m;
                uv_b = uv_m;
            } else {
                a = m;
                uv_a = uv_m;
            }
#else
            if (asp_inside(r, dir, m)) {
                b = m;
            } else {
                a = m;
            }
#endif
        }
    }
#ifdef ASP_UV_FRAMES
    vec2 uv = uv_b;
#else
    vec2 uv = r.uv0 + b * dir;
#endif
    asp_relief_extras_finish(r, uv, b,
                             clamped ? ASP_STATUS_CLAMPED : ASP_STATUS_HIT, SHADING, fade_w);
}
