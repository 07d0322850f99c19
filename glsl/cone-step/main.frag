#version 450
// Relaxed cone stepping (Policarpo & Oliveira, GPU Gems 3 ch. 18, 2007),
// with the corrections of the robust cone step mapping work built into the
// map and the walk: the first intersection of the view ray with the
// bilinear relief, found by stepping the ray through relaxed cones
// (src/surface/cone_map.rs) and refining the one crossing a step may make
// with a short binary search. The ray is the family's (common/relief.glsl):
//     uv(lambda) = uv0 + lambda dir,  inside where lambda >= 1 - h(uv),
// written per unit t in [0, 1] of the draw mode's span in texel-centre
// coordinates X = uv W - 0.5 and relief height z = 1 - lambda (z <= h:
// inside), X(t) = x0 + t d, z(t) = z0 + t dz.
//
// Walk (asp_cone_trace). The ray stands over one cell [n, n + 1] of the
// unwrapped plane (the cells between texel centres, as the truth's and
// maxmip's); per step it reads the cell's four corner texels (its bilinear
// patch, its apex a = their max, and h at the ray) and the cell's cone
// ratio c (texels per unit height, texelFetch: one cone per cell, valid from
// anywhere over it, never interpolated). Then:
//   - z <= h: the ray is inside. The previous step made the one crossing
//     (the relaxed cone's guarantee), so binary_steps bisections of
//     [t_prev, t] and a final secant between the bracket's ends land on it.
//   - z > a: the cell's patch lies below the ray until it reaches a or
//     leaves the cell (t_box), and a descending ray may go on to the cone's
//     side: t_cone = t + c (z - a) / (|d| + c (-dz)) (descent c (z - a) /
//     (k + c) at k = |d| / -dz texels per unit height). It moves to the
//     farther of the two; leaving through the cell's side moves to the
//     neighbour across that face.
//   - a >= z > h (the ray inside the cell's bounding box, where no cone
//     applies: the relaxed definition's apex is above it): the cell's
//     bilinear patch is solved exactly over the ray's span in the cell (a
//     quadratic, the stable root as the truth's smallest_root); a root is
//     the hit, else the ray moves on to the next cell.
// The walk's loop only finds the bracket or the candidate cell (whose patch
// may meet the ray: asp_cone_may_root, no division); the bisections and
// the quadratic's solve run after it, once, since llvmpipe runs every branch
// of a loop body under the SIMD mask (inside the loop they cost every step
// of the block's slowest ray). A false candidate resumes the walk past its
// cell, not counted as a step. Where the renderer defines
// ASP_HEIGHT_GATHER a cell's four corners are one textureGather.
// A ray that does not descend (inside-the-shell draws looking up or
// sideways; the cones bound only descending rays) takes relief's search
// instead: cone_steps uniform samples over its span, then the same
// refinement (an exact cell walk cost a step per cell: 32 steps left 22 %
// of the pixels' hit/miss wrong on the extremes' inside view). Every step
// counts one iteration (asp_iterations, o_base.w), every bisection one
// more.
//
// Address modes and tiling: the cone map holds one period of cells (repeat
// W, mirror-repeat 2W, clamp W + 1 with local cell n + 1, its first and last
// standing for the flat strips beyond the edge centres); the walk runs on
// the unwrapped plane, so any uv tiling and a mirrored uv need nothing more.
// The corners are resolved by asp_address as asp_bilinear does.
//
// Budget: cone_steps (slot 0) steps, binary_steps (slot 1) bisections; with
// max_error_px (slot 2) > 0 the view ray's bisections are per pixel instead:
// they stop once the bracket may miss by at most that many screen pixels
// (asp_relief_bracket_px, by the pixel's own footprint), up to 32 (shadow
// rays keep
// binary_steps: their error is a penumbra's position, not a landing). A
// ray out of steps whose span ends inside the relief refines [t, 1] (a
// crossing, maybe not the first); otherwise it lands where it stands; either
// way the view ray's pixel reports ASP_STATUS_OUT_OF_STEPS (a hit), which the
// renderer counts and warns of (src/render/renderer.rs). Mode 0 and 1
// always hit (lambda = 1 is inside); from inside the shell looking up or
// sideways a ray meeting nothing is a miss (discarded), as in relief.
//
// Sampling: the walk reads heights with texelFetch in both sampling modes
// (the cones bound the measurement-mode patch); hardware mode filters the
// albedo and shading with textureGrad as the family does.
//
// Extras: common/relief.glsl's; hard shadows (shadows = 1) are found by the
// same walk (asp_relief_shadow_trace): the light ray from the shell down to
// the shaded point lifted by ASP_RELIEF_SHADOW_BIAS, descending as a view
// ray does, is blocked if it meets the relief on the way. Soft shadows keep
// the family's penumbra estimate.
#define ASP_RELIEF_EXTRAS
#define ASP_RELIEF_SHADOW_TRACE
#include <common/relief.glsl>

layout(constant_id = 0) const int SHADING = ASP_RELIEF_SHADE_TEXEL_NORMALS;

layout(set = 1, binding = 9) uniform sampler2D cone_map;

#define ASP_CONE_MAX_STEPS 256
#define ASP_CONE_MAX_BINARY 32
#define ASP_CONE_BIG 1e20
// The cone map's widest ratio (src/surface/cone_map.rs C_MAX), and the
// factor that keeps a decoded ratio at or below the encoded one in f32.
#define ASP_CONE_C_MAX 64.0
#define ASP_CONE_SHRINK (1.0 - 1.0 / 1048576.0)
#define ASP_CONE_ROOT_PAD 1e-6

#define ASP_CONE_MISS 0
#define ASP_CONE_HIT 1
#define ASP_CONE_OUT_OF_STEPS 2

struct AspCone {
    ivec2 texels;
    ivec2 cells;
    int mode;
};

AspCone asp_cone() {
    AspCone m;
    m.texels = textureSize(height_map, 0);
    m.cells = textureSize(cone_map, 0);
    m.mode = material.maps.x;
    return m;
}

// Cone ratio (texels per unit height) of unwrapped cell n.
float asp_cone_ratio(AspCone m, ivec2 n) {
    ivec2 c;
    if (m.mode == ASP_ADDRESS_CLAMP) {
        c = clamp(n + 1, ivec2(0), m.cells - 1);
    } else {
        c = ivec2(asp_wrap_texels(n.x, m.cells.x), asp_wrap_texels(n.y, m.cells.y));
    }
    float v = texelFetch(cone_map, c, 0).r;
    ASP_COUNT_FETCH(1);
    return ASP_CONE_C_MAX * v * v * ASP_CONE_SHRINK;
}

// The four corner heights of unwrapped cell n: h00, h10, h01, h11; one
// textureGather where the renderer defines ASP_HEIGHT_GATHER (repeat, a
// power of two a side, measurement sampling: the sampler's wrap picks the
// texels asp_address does), else four texelFetch.
vec4 asp_cone_corners(AspCone m, ivec2 n) {
#ifdef ASP_HEIGHT_GATHER
    vec4 g = asp_gather_quad(height_map, n, vec2(m.texels));
    return vec4(g.w, g.z, g.x, g.y);
#else
    int ia = asp_address(n.x, m.texels.x, m.mode);
    int ib = asp_address(n.x + 1, m.texels.x, m.mode);
    int ja = asp_address(n.y, m.texels.y, m.mode);
    int jb = asp_address(n.y + 1, m.texels.y, m.mode);
    ASP_COUNT_FETCH(4);
    return vec4(texelFetch(height_map, ivec2(ia, ja), 0).r,
                texelFetch(height_map, ivec2(ib, ja), 0).r,
                texelFetch(height_map, ivec2(ia, jb), 0).r,
                texelFetch(height_map, ivec2(ib, jb), 0).r);
#endif
}

// The patch at fractions p in its cell (asp_bilinear's order of operations).
float asp_cone_patch(vec4 h, vec2 p) {
    vec2 s = 1.0 - p;
    float top = h.x * s.x + h.y * p.x;
    float bottom = h.z * s.x + h.w * p.x;
    return top * s.y + bottom * p.y;
}

// Height gap z - h at t: > 0 above the relief.
float asp_cone_gap(AspCone m, vec2 x0, vec2 d, float z0, float dz, float t) {
    asp_iterations += 1.0;
    vec2 x = x0 + t * d;
    vec2 f = floor(x);
    return (z0 + t * dz) - asp_cone_patch(asp_cone_corners(m, ivec2(f)), x - f);
}

// The smallest root of a t^2 + b t + c in [lo, hi] (twin of
// surface::sample::smallest_root).
bool asp_cone_root(float a, float b, float c, float lo, float hi, out float t) {
    if (a == 0.0) {
        if (b == 0.0) {
            t = max(lo, 0.0);
            return c == 0.0 && t <= hi;
        }
        t = -c / b;
        return t >= lo && t <= hi;
    }
    float disc = b * b - 4.0 * a * c;
    if (!(disc >= 0.0)) {
        return false;
    }
    float q = -0.5 * (b + (b < 0.0 ? -sqrt(disc) : sqrt(disc)));
    float r1 = q / a;
    float r2 = q != 0.0 ? c / q : r1;
    float near = min(r1, r2);
    float far = max(r1, r2);
    t = near;
    if (near >= lo && near <= hi) {
        return true;
    }
    t = far;
    return far >= lo && far <= hi;
}

// Whether q(tau) = qa tau^2 + qb tau + qc may have a root in [lo, hi]:
// true wherever asp_cone_root finds one, as q at an end or at an interior
// minimum lies within ASP_CONE_MAYBE_ROOT of zero (and rarely elsewhere),
// with no division or square root, so the walk's loop tests its cells with
// it and solves only a candidate, after the loop.
#define ASP_CONE_MAYBE_ROOT 1e-5

bool asp_cone_may_root(float qa, float qb, float qc, float lo, float hi) {
    float f_lo = (qa * lo + qb) * lo + qc;
    float f_hi = (qa * hi + qb) * hi + qc;
    float two_a = 2.0 * qa;
    bool dip = qa > 0.0 && -qb >= two_a * lo && -qb <= two_a * hi &&
               4.0 * qa * qc - qb * qb <= 4.0 * qa * ASP_CONE_MAYBE_ROOT;
    return min(f_lo, f_hi) <= ASP_CONE_MAYBE_ROOT || dip;
}

// The view ray's pixel budget (max_error_px), its pixel scale and lambda
// per unit t of the trace; budget 0 (shadow rays, or the budget off):
// binary_steps.
float asp_cone_budget_px = 0.0;
// Set where a trace ran out of steps (or cell visits) before its first
// crossing: the view ray's status then says so (ASP_STATUS_OUT_OF_STEPS).
bool asp_cone_out_of_steps = false;
AspPixelScale asp_cone_scale;
float asp_cone_span = 1.0;

// binary bisections of a bracket [a, b] (gap ga > 0 >= gb), or, with the
// pixel budget, until the bracket may miss by at most that many pixels
// (asp_relief_bracket_px), then the secant between its ends.
float asp_cone_refine(AspCone m, vec2 x0, vec2 d, float z0, float dz, float a, float ga,
                      float b, float gb, int binary) {
    bool budgeted = asp_cone_budget_px > 0.0;
    for (int j = 0; j < ASP_CONE_MAX_BINARY; ++j) {
        if (budgeted ? asp_relief_bracket_px(asp_cone_scale, (b - a) * asp_cone_span, -gb) <=
                           asp_cone_budget_px
                     : j >= binary) {
            break;
        }
        float mid = 0.5 * (a + b);
        float g = asp_cone_gap(m, x0, d, z0, dz, mid);
        if (g <= 0.0) {
            b = mid;
            gb = g;
        } else {
            a = mid;
            ga = g;
        }
    }
    return ga > gb ? a + (b - a) * ga / (ga - gb) : b;
}

// The first t in [0, 1] where X(t) = x0 + t d, z(t) = z0 + t dz meets the
// relief (z <= h), walking from air; t_hit is the hit (or, out of steps,
// where the walk stopped).
int asp_cone_trace(AspCone m, vec2 x0, vec2 d, float z0, float dz, int budget, int binary,
                   out float t_hit) {
    if (!(dz < 0.0)) {
        // A ray that does not descend (from inside the shell looking up or
        // sideways): no cone applies. budget uniform samples t = i / budget
        // (t = 0 included), then the refinement of the first bracket.
        float a = 0.0;
        float ga = asp_cone_gap(m, x0, d, z0, dz, 0.0);
        t_hit = 0.0;
        if (ga <= 0.0) {
            return ASP_CONE_HIT;
        }
        for (int i = 1; i <= ASP_CONE_MAX_STEPS; ++i) {
            if (i > budget) {
                break;
            }
            float b = float(i) / float(budget);
            float gb = asp_cone_gap(m, x0, d, z0, dz, b);
            if (gb <= 0.0) {
                t_hit = asp_cone_refine(m, x0, d, z0, dz, a, ga, b, gb, binary);
                return ASP_CONE_HIT;
            }
            a = b;
            ga = gb;
        }
        t_hit = 1.0;
        return ASP_CONE_MISS;
    }
    ivec2 dir = ivec2(sign(d));
    bvec2 moving = notEqual(d, vec2(0.0));
    bvec2 ahead = greaterThan(d, vec2(0.0));
    vec2 inv_d = mix(vec2(0.0), 1.0 / d, moving);
    float len_d = length(d);
    bool descending = dz < 0.0;
    ivec2 n = ivec2(floor(x0));
    float t = 0.0;
    float t_prev = 0.0;
    float gap_prev = 1.0;
    t_hit = 0.0;
    int steps = 0;
    // Move on from the current cell untested: its patch was a false
    // candidate (asp_cone_may_root) and is solved already.
    bool resume = false;
    bool out_of_steps = false;
    for (int visit = 0; visit < ASP_CONE_MAX_STEPS; ++visit) {
        // Found by the walk: a bracket [t_prev, t] a step crossed (gap at
        // t), or a cell whose patch may hold a root, its quadratic in
        // tau = t' - t and its span. The refinement and the solve run
        // after the walk's loop, once (llvmpipe runs a loop body's every
        // branch under the SIMD mask: inside, they cost every step).
        bool bracket = false;
        bool candidate = false;
        float gap_at = 0.0;
        float qa = 0.0;
        float qb = 0.0;
        float qc = 0.0;
        float span = 0.0;
        for (int it = 0; it < ASP_CONE_MAX_STEPS; ++it) {
            if (!resume) {
                if (steps >= budget) {
                    out_of_steps = true;
                    break;
                }
                steps += 1;
                asp_iterations += 1.0;
            }
            vec2 x = x0 + t * d;
            float z = z0 + t * dz;
            vec4 h = asp_cone_corners(m, n);
            vec2 p = x - vec2(n);
            float gap = z - asp_cone_patch(h, clamp(p, 0.0, 1.0));
            if (!resume && gap <= 0.0) {
                if (steps == 1) {
                    t_hit = 0.0;
                    return ASP_CONE_HIT;
                }
                // The one crossing lies in [t_prev, t].
                bracket = true;
                gap_at = gap;
                break;
            }
            if (!resume && t >= 1.0) {
                // The span's end, above the relief.
                t_hit = 1.0;
                return ASP_CONE_MISS;
            }
            // Where the ray leaves the cell (or the span ends).
            vec2 lo = vec2(n);
            vec2 exits = mix(vec2(ASP_CONE_BIG), (mix(lo, lo + 1.0, ahead) - x0) * inv_d, moving);
            float t_exit = clamp(min(exits.x, exits.y), t, 1.0);
            if (!resume) {
                float apex = max(max(h.x, h.y), max(h.z, h.w));
                float t_cone = t;
                if (descending && z > apex) {
                    float c = asp_cone_ratio(m, n);
                    t_cone = t + c * (z - apex) / (len_d + c * -dz);
                }
                t_prev = t;
                gap_prev = gap;
                if (t_cone > t_exit) {
                    // A relaxed step past the cell: at most one crossing on the way.
                    t = min(t_cone, 1.0);
                    n = ivec2(floor(x0 + t * d));
                    continue;
                }
                if (min(z, z0 + t_exit * dz) <= apex) {
                    // The ray meets the cell's bounding box: a candidate if
                    // its patch may hold a root.
                    float ca = h.x;
                    float cb = h.y - h.x;
                    float cc = h.z - h.x;
                    float ce = h.x - h.y - h.z + h.w;
                    qa = -ce * d.x * d.y;
                    qb = dz - (cb * d.x + cc * d.y + ce * (p.x * d.y + p.y * d.x));
                    qc = z - (ca + cb * p.x + cc * p.y + ce * p.x * p.y);
                    span = t_exit - t;
                    if (asp_cone_may_root(qa, qb, qc, -ASP_CONE_ROOT_PAD,
                                            span + ASP_CONE_ROOT_PAD)) {
                        candidate = true;
                        break;
                    }
                }
            }
            resume = false;
            // On to the neighbour across the exit face(s), or to the span's end.
            t = t_exit;
            if (t_exit < 1.0) {
                n += mix(ivec2(0), dir, lessThanEqual(exits, vec2(t_exit)));
            } else {
                n = ivec2(floor(x0 + d));
            }
        }
        if (bracket) {
            t_hit = asp_cone_refine(m, x0, d, z0, dz, t_prev, gap_prev, t, gap_at, binary);
            return ASP_CONE_HIT;
        }
        if (!candidate || out_of_steps) {
            break;
        }
        // The candidate cell's patch, exactly.
        float tau;
        if (asp_cone_root(qa, qb, qc, -ASP_CONE_ROOT_PAD, span + ASP_CONE_ROOT_PAD, tau)) {
            t_hit = clamp(t + tau, 0.0, 1.0);
            return ASP_CONE_HIT;
        }
        resume = true;
    }
    // Out of steps: if the span's end is inside, the bracket [t, 1] is
    // refined (it holds a crossing, not necessarily the first: a guard, as
    // the paper's search always ends in its binary search); else the ray
    // lands where it stands.
    t_hit = t;
    asp_cone_out_of_steps = true;
    float g_end = asp_cone_gap(m, x0, d, z0, dz, 1.0);
    if (g_end <= 0.0) {
        float g_t = asp_cone_gap(m, x0, d, z0, dz, t);
        if (g_t > 0.0) {
            t_hit = asp_cone_refine(m, x0, d, z0, dz, t, g_t, 1.0, g_end, binary);
        }
        return ASP_CONE_HIT;
    }
    return ASP_CONE_OUT_OF_STEPS;
}

vec2 asp_cone_x(AspCone m, vec2 uv) {
    return uv * vec2(m.texels) - 0.5;
}

bool asp_relief_shadow_trace(AspRelief r, vec2 uv, float lambda, vec2 dir_l) {
    AspCone m = asp_cone();
    vec2 scale = vec2(m.texels);
    // From the shell (depth 0, above uv + lambda dir_l) down to the shaded
    // point lifted by the bias.
    float t;
    int res = asp_cone_trace(m, asp_cone_x(m, uv + lambda * dir_l), -lambda * dir_l * scale,
                             1.0 + ASP_RELIEF_SHADOW_BIAS, -lambda,
                             clamp(int(asp_tunable(0)), 1, ASP_CONE_MAX_STEPS),
                             clamp(int(asp_tunable(1)), 0, ASP_CONE_MAX_BINARY), t);
    return res == ASP_CONE_HIT;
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
    AspCone m = asp_cone();
    float from = r.lambda_from;
    float span = r.lambda_to - r.lambda_from;
    vec2 scale = vec2(m.texels);
    float t;
    asp_cone_budget_px = asp_tunable(2);
    asp_cone_scale = asp_relief_pixel_scale(r, dir);
    asp_cone_span = abs(span);
    int res = asp_cone_trace(m, asp_cone_x(m, r.uv0 + from * dir), span * dir * scale,
                             1.0 - from, -span,
                             clamp(int(asp_tunable(0)), 1, ASP_CONE_MAX_STEPS),
                             clamp(int(asp_tunable(1)), 0, ASP_CONE_MAX_BINARY), t);
    asp_cone_budget_px = 0.0;
    bool out_of_steps = asp_cone_out_of_steps;
    if (res == ASP_CONE_MISS && !asp_relief_end_inside(r, asp_relief_height(r, r.uv0 +
                                                                            r.lambda_to * dir))) {
        asp_relief_miss(r);
    }
    float lambda = res == ASP_CONE_MISS ? r.lambda_to : mix(r.lambda_from, r.lambda_to, t);
    vec2 uv = r.uv0 + lambda * dir;
    float status = out_of_steps ? ASP_STATUS_OUT_OF_STEPS
                                : (clamped ? ASP_STATUS_CLAMPED : ASP_STATUS_HIT);
    asp_relief_extras_finish(r, uv, lambda, status, SHADING, fade_w);
}
