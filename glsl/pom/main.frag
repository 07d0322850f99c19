#version 450
// Parallax occlusion mapping (Brawley & Tatarchuk 2004; Tatarchuk 2006): a
// linear search through n layers from the outer shell, then one secant
// (line-segment) step between the last sample outside and the first inside:
// with signed gaps g = lambda - (1 - h) (g >= 0: inside),
//   lambda* = lambda_a + (lambda_b - lambda_a) (-g_a) / (g_b - g_a).
// The layer count per pixel (LAYER_MODE):
//   0 view angle (the SDK's): n = mix(max_layers, min_layers, V . n);
//   1 texels crossed: n = ceil(steps_per_texel * texels the ray crosses over
//     the whole slab), clamped to [min_layers, max_layers], so the step stays
//     below 1/steps_per_texel texel wherever max_layers allows;
//   2 screen pixels crossed: n = ceil(the slab's span in screen pixels,
//     tangential and along n, by the pixel's own footprint
//     (asp_relief_pixel_scale) / max_error_px), clamped likewise, so a
//     layer's bracket, where the secant lands, spans at most max_error_px
//     pixels: far and grazing pixels take fewer layers and near ones more.
// Tunables: min_layers (slot 0), max_layers (slot 1), steps_per_texel
// (slot 2), max_error_px (slot 3); every loop is bounded by
// ASP_RELIEF_MAX_STEPS. The march always
// hits (lambda = 1 is inside) except from inside the shell looking up, where
// a ray meeting nothing is a miss (common/relief.glsl); status clamped where
// the grazing clamp acted.
// Tatarchuk's LOD fade to normal mapping: the `fade` extra (common/relief.glsl).
// Extras (self-shadowing, depth offset, silhouettes, fade): common/relief.glsl.
#define ASP_RELIEF_EXTRAS
#include <common/relief.glsl>

layout(constant_id = 0) const int SHADING = ASP_RELIEF_SHADE_TEXEL_NORMALS;
layout(constant_id = 1) const int LAYER_MODE = 0;

void main() {
    AspRelief r = asp_relief_setup();
    // A wall hit (mode 4, below the surface at its boundary) takes no
    // sample and lands in the one finish as the wall
    // (asp_relief_extras_finish_wall).
    bool wall = asp_relief_wall_below(r);
    float fade_w = asp_relief_fade_weight(r);
    if (fade_w >= 1.0) {
        asp_relief_extras_faded(r, SHADING);
        return;
    }
    bool clamped;
    vec2 dir = asp_relief_march_dir(r, clamped);
    int lo = clamp(int(asp_tunable(0)), 1, ASP_RELIEF_MAX_STEPS);
    int hi = clamp(int(asp_tunable(1)), 1, ASP_RELIEF_MAX_STEPS);
    int n_min = min(lo, hi);
    int n_max = max(lo, hi);
    int n;
    if (LAYER_MODE == 1) {
        float want = ceil(asp_tunable(2) * asp_relief_texels_crossed(dir));
        n = int(clamp(want, float(n_min), float(n_max)));
    } else if (LAYER_MODE == 2) {
        // A layer's bracket with a gap no larger than the layer (the secant
        // lands inside it): its length in screen pixels, tangential and
        // along n.
        AspPixelScale k = asp_relief_pixel_scale(r, dir);
        float px = (k.per_lambda + k.per_height) * abs(r.lambda_to - r.lambda_from);
        float want = ceil(px / max(asp_tunable(3), 1e-3));
        n = int(clamp(want, float(n_min), float(n_max)));
    } else {
        n = int(mix(float(n_max), float(n_min), clamp(r.cos_v, 0.0, 1.0)));
    }
    n = clamp(n, n_min, n_max);
    float lambda = r.lambda_to;
    bool hit = wall;
    float prev_l = r.lambda_from;
    float prev_g = -1.0;
#ifdef ASP_UV_FRAMES
    // The mesh's uv followed from layer to layer (asp_relief_follow); the
    // secant's point interpolated linearly between the two layers' uvs.
    vec2 follow = dir;
    float chart = -1.0;
    vec2 uv_l = r.uv0 + r.lambda_from * dir;
    vec2 uv_prev = uv_l;
    vec2 uv_land = r.uv0 + r.lambda_to * dir;
#endif
    for (int i = 0; i <= ASP_RELIEF_MAX_STEPS; ++i) {
        if (i > n || wall) {
            break;
        }
        float l = asp_relief_lambda(r, float(i) / float(n));
#ifdef ASP_UV_FRAMES
        uv_l = asp_relief_follow(r, uv_l, prev_l, l, follow, chart);
        uv_land = uv_l;
        float g = l - (1.0 - asp_relief_height(r, uv_l));
#else
        float g = l - (1.0 - asp_relief_height(r, r.uv0 + l * dir));
#endif
        if (g >= 0.0) {
            if (i == 0) {
                lambda = l;
            } else {
                lambda = prev_l + (l - prev_l) * (-prev_g) / (g - prev_g);
#ifdef ASP_UV_FRAMES
                uv_land = mix(uv_prev, uv_l, (-prev_g) / (g - prev_g));
#endif
            }
            hit = true;
            break;
        }
        prev_l = l;
        prev_g = g;
#ifdef ASP_UV_FRAMES
        uv_prev = uv_l;
#endif
    }
    // The last layer (i = n) is lambda_to itself: no hit there is a miss
    // (only from behind the shell; below, lambda = 1 is always inside).
    if (!hit) {
        asp_relief_miss(r);
    }
#ifdef ASP_UV_FRAMES
    vec2 uv = uv_land;
#else
    vec2 uv = r.uv0 + lambda * dir;
#endif
    asp_relief_extras_finish_wall(r, uv, lambda, clamped ? ASP_STATUS_CLAMPED : ASP_STATUS_HIT,
                                  SHADING, fade_w, wall);
}
