#version 450
// Maximum-mipmap traversal (Tevs, Ihrke & Seidel 2008; Drobot 2009): the
// exact first intersection of the view ray with the bilinear relief, found
// by walking a max pyramid of the height map over the cells between texel
// centres (src/surface/maxmip.rs, the ground truth's cells), in the local
// frame [P_u P_v n] of common/relief.glsl: the ray is the march's
//     uv(lambda) = uv0 + lambda dir,  inside where lambda >= 1 - h(uv),
// written per unit t in [0, 1] of the draw mode's span (lambda = mix(
// lambda_from, lambda_to, t)) in texel-centre coordinates X = uv W - 0.5 and
// relief height z = 1 - lambda (z <= h: inside).
//
// Traversal (asp_maxmip_trace). State: level L, tile k (the address mode's
// period, P cells per axis), node n of that tile's level L, and the ray's
// entry t into it. Per step: the node's extent in unwrapped cells gives the
// exit te; if the ray's lowest z over [t, te] is above the node's max, the
// node is skipped (t = te, the neighbour across the exit face, then up one
// level where the neighbour has a new parent, not yet tested: one level per
// step, as a loop of ascents cost llvmpipe a third of the frame; crossing
// into the next tile restarts at its root); otherwise it descends to the
// child holding the ray
// at t; a level-0 node (a cell) below the ray's span ends the inner loop,
// and the outer loop solves the ray against that cell's bilinear patch
// exactly (its four corners, a quadratic in t, the stable root as the
// truth's smallest_root), the first root in [t, te] being the hit; a cell
// with no root resumes the walk past it. The patch and its solve lie
// outside the walk's loop because llvmpipe runs every branch of a loop body
// under the SIMD mask: inside, the corner fetches, square root and
// divisions cost every step of the block's slowest ray. Every node test
// counts one iteration (asp_iterations: the analysis target's o_base.w); a
// resumption does not.
//
// The fixed-level skip walk (WALK = 1, asp_maxmip_trace_skip) reaches the
// same first root by another order: every step stands in one cell and tests
// both that cell and its node at one level (skip_level), skipping the node
// whole or the cell alone; no descent or ascent, so every step of the loop
// is the same short body (see its comment for why it stays exact).
//
// Address modes and tiling. The pyramid covers one period of cells: repeat W
// (the last cell wraps to texel 0), mirror-repeat 2W (the mirrored copy),
// clamp W + 1 with local cell c the unwrapped cell c - 1, whose first and
// last cells reach to infinity (beyond the edge centres the clamped patch is
// flat). A periodic axis walks the unwrapped plane tile by tile, so any uv
// tiling (uv beyond [0, 1]) and a mirrored uv need nothing more; a clamp axis
// has one tile. The leaf's four texels are resolved by asp_address as the
// truth's texels_of does.
//
// Sampling. The traversal and its leaf test read the height map with
// texelFetch in both sampling modes (the pyramid bounds the measurement-mode
// patch; a filtered mip has no exact intersection); hardware mode samples the
// albedo and shading with textureGrad as the family does.
//
// Budget. max_iterations (slot 0, loop bound ASP_MAXMIP_MAX_ITERATIONS) caps
// the steps; a ray that runs out lands where it stands (still above the
// relief), which no plane in the tests reaches at the default. A march with
// no root lands on lambda_to (mode 0 and 1: lambda = 1 is inside, so only
// rounding gets there) or, from inside the shell looking up or sideways,
// is a miss (discarded), as in relief.
//
// Extras: common/relief.glsl's, with hard shadows (shadows = 1) traced by the
// same traversal toward each light (asp_relief_shadow_trace): from the
// surface at the landed uv, lifted by ASP_RELIEF_SHADOW_BIAS, up to the
// shell; soft shadows (2) keep the family's penumbra estimate.
#define ASP_RELIEF_EXTRAS
#define ASP_RELIEF_SHADOW_TRACE
#include <common/relief.glsl>

layout(constant_id = 0) const int SHADING = ASP_RELIEF_SHADE_TEXEL_NORMALS;
// The walk: 0 the pyramid's descent (asp_maxmip_trace), 1 the fixed-level
// skip walk (asp_maxmip_trace_skip, its level the tunable skip_level).
layout(constant_id = 1) const int WALK = 0;

layout(set = 1, binding = 8) uniform sampler2D maxmip_map;

#define ASP_MAXMIP_MAX_ITERATIONS 1024
#define ASP_MAXMIP_BIG 1e20
// Slack of the node test (heights) and of the root window (t units).
#define ASP_MAXMIP_NODE_PAD 1e-6
#define ASP_MAXMIP_ROOT_PAD 1e-6

struct AspMaxMip {
    ivec2 texels;
    ivec2 cells;
    int mode;
    int side;
    int top;
};

AspMaxMip asp_maxmip() {
    AspMaxMip m;
    m.texels = textureSize(height_map, 0);
    m.mode = material.maps.x;
    m.cells = m.mode == ASP_ADDRESS_CLAMP ? m.texels + 1
              : m.mode == ASP_ADDRESS_MIRROR_REPEAT ? 2 * m.texels : m.texels;
    m.side = textureSize(maxmip_map, 0).y;
    m.top = findMSB(m.side);
    return m;
}

float asp_maxmip_node(AspMaxMip m, int level, ivec2 n) {
    ivec2 o = level == 0 ? ivec2(0) : ivec2(m.side, m.side - (m.side >> (level - 1)));
    ASP_COUNT_FETCH(1);
    return texelFetch(maxmip_map, o + n, 0).r;
}

// The smallest root of a t^2 + b t + c in [lo, hi] (twin of
// surface::sample::smallest_root).
bool asp_maxmip_root(float a, float b, float c, float lo, float hi, out float t) {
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

#define ASP_MAXMIP_MISS 0
#define ASP_MAXMIP_HIT 1
#define ASP_MAXMIP_OUT_OF_STEPS 2

// Texel index of local cell c's first corner (c in 0..P-1) and of its
// second (c + 1), by the address mode: selects, no division (the same texels
// as the truth's texels_of and asp_address).
ivec2 asp_maxmip_corner(AspMaxMip m, ivec2 c) {
    if (m.mode == ASP_ADDRESS_CLAMP) {
        return clamp(c - 1, ivec2(0), m.texels - 1);
    }
    c = mix(c, ivec2(0), equal(c, m.cells));
    if (m.mode == ASP_ADDRESS_MIRROR_REPEAT) {
        return mix(c, 2 * m.texels - 1 - c, greaterThanEqual(c, m.texels));
    }
    return c;
}

// The four corner heights (h00, h10, h01, h11) of local cell n: one
// textureGather where the renderer defines ASP_HEIGHT_GATHER (repeat, a
// power of two a side, measurement sampling: the sampler's wrap picks the
// texels asp_maxmip_corner does), else four texelFetch.
vec4 asp_maxmip_cell(AspMaxMip m, ivec2 n) {
#ifdef ASP_HEIGHT_GATHER
    vec4 g = asp_gather_quad(height_map, n, vec2(m.texels));
    return vec4(g.w, g.z, g.x, g.y);
#else
    ivec2 ta = asp_maxmip_corner(m, n);
    ivec2 tb = asp_maxmip_corner(m, n + 1);
    ASP_COUNT_FETCH(4);
    return vec4(texelFetch(height_map, ivec2(ta.x, ta.y), 0).r,
                texelFetch(height_map, ivec2(tb.x, ta.y), 0).r,
                texelFetch(height_map, ivec2(ta.x, tb.y), 0).r,
                texelFetch(height_map, ivec2(tb.x, tb.y), 0).r);
#endif
}

// The first t in [0, 1] where X(t) = x0 + t d, z(t) = z0 + t dz meets the
// relief (z <= h), walking from air; t_hit is the hit (or, out of steps,
// where the walk stopped). The walk starts at the level whose nodes span
// about the ray's length in cells (a short ray skips the descent from the
// root) or, for a descending ray, no higher than the level whose nodes span
// the cells it crosses while falling to the relief under its start; at the
// node holding x0. The inner loop walks to the next cell below the ray; the
// outer one solves it and, where it holds no root, resumes the walk by
// skipping that cell (not a step).
int asp_maxmip_trace(AspMaxMip m, vec2 x0, vec2 d, float z0, float dz, int budget,
                     out float t_hit) {
    bool periodic = m.mode != ASP_ADDRESS_CLAMP;
    vec2 p = vec2(m.cells);
    ivec2 dir = ivec2(sign(d));
    bvec2 moving = notEqual(d, vec2(0.0));
    bvec2 ahead = greaterThan(d, vec2(0.0));
    vec2 inv_d = mix(vec2(0.0), 1.0 / d, moving);
    ivec2 k = periodic ? ivec2(floor(x0 / p)) : ivec2(0);
    // Unwrapped cell index of local cell 0 of tile k.
    vec2 base = periodic ? vec2(k) * p : vec2(-1.0);
    float reach = max(abs(d.x), abs(d.y));
    int level = clamp(findMSB(int(min(reach, 1e9))) + 1, 0, m.top);
    ivec2 c0 = clamp(ivec2(floor(x0 - base)), ivec2(0), m.cells - 1);
    if (dz < 0.0) {
        // A descending ray starts no higher than the level whose nodes span
        // the cells it crosses before it falls by its gap g0 to the relief
        // under its start (a flat relief's hit): a ray starting on the
        // relief begins at its first cell (the start level changes the
        // order of the walk, never its result).
        vec4 h = asp_maxmip_cell(m, c0);
        vec2 f = clamp(x0 - (base + vec2(c0)), 0.0, 1.0);
        float h0 = mix(mix(h.x, h.y, f.x), mix(h.z, h.w, f.x), f.y);
        float cells = max(z0 - h0, 0.0) * reach / -dz;
        level = min(level, findMSB(int(min(cells, 1e9))) + 1);
    }
    ivec2 n = c0 >> level;
    float t = 0.0;
    t_hit = 0.0;
    int steps = 0;
    // Skip the current node untested: its cell held no root.
    bool resume = false;
    for (int visit = 0; visit < ASP_MAXMIP_MAX_ITERATIONS; ++visit) {
        // The candidate cell's span in t.
        float span = 0.0;
        bool candidate = false;
        for (int it = 0; it < ASP_MAXMIP_MAX_ITERATIONS; ++it) {
            if (!resume) {
                if (steps >= budget) {
                    t_hit = t;
                    return ASP_MAXMIP_OUT_OF_STEPS;
                }
                steps += 1;
                asp_iterations += 1.0;
            }
            // The node's extent in unwrapped cells; a clamp axis's first and
            // last cells reach to infinity.
            ivec2 first = n << level;
            ivec2 last = min((n + 1) << level, m.cells);
            vec2 lo = base + vec2(first);
            vec2 hi = base + vec2(last);
            if (!periodic) {
                lo = mix(lo, vec2(-ASP_MAXMIP_BIG), equal(first, ivec2(0)));
                hi = mix(hi, vec2(ASP_MAXMIP_BIG), equal(last, m.cells));
            }
            vec2 exits = mix(vec2(ASP_MAXMIP_BIG), (mix(lo, hi, ahead) - x0) * inv_d, moving);
            float te = max(min(min(exits.x, exits.y), 1.0), t);
            float zmin = min(z0 + t * dz, z0 + te * dz);
            bool below = !resume && zmin <= asp_maxmip_node(m, level, n) + ASP_MAXMIP_NODE_PAD;
            resume = false;
            if (below && level > 0) {
                // Descend to the child holding the ray at t: the upper child
                // where the ray is past the children's common face (ahead) or
                // not yet back across it (moving down), or lies above it.
                level -= 1;
                ivec2 c = 2 * n;
                ivec2 upper_first = (c + 1) << level;
                vec2 mid = base + vec2(upper_first);
                vec2 t_mid = (mid - x0) * inv_d;
                bvec2 past = greaterThanEqual(vec2(t), t_mid);
                bvec2 upper = mix(greaterThanEqual(x0, mid), equal(past, ahead), moving);
                upper = bvec2(uvec2(upper) & uvec2(lessThan(upper_first, m.cells)));
                n = c + ivec2(upper);
                continue;
            }
            if (below) {
                span = te - t;
                candidate = true;
                break;
            }
            // Skip the node: across its exit face(s) to the neighbour.
            if (te >= 1.0) {
                t_hit = 1.0;
                return ASP_MAXMIP_MISS;
            }
            ivec2 old = n;
            n += mix(ivec2(0), dir, lessThanEqual(exits, vec2(te)));
            t = te;
            ivec2 count = (m.cells - 1) >> level;
            bvec2 below_tile = lessThan(n, ivec2(0));
            bvec2 above_tile = greaterThan(n, count);
            if (any(below_tile) || any(above_tile)) {
                if (!periodic) {
                    n = clamp(n, ivec2(0), count);
                } else {
                    // The next period: restart at its root.
                    k += ivec2(above_tile) - ivec2(below_tile);
                    base = vec2(k) * p;
                    level = m.top;
                    n = ivec2(0);
                    continue;
                }
            }
            // Up one level where the neighbour's parent is a node not yet tested.
            if (level < m.top && any(notEqual(n >> 1, old >> 1))) {
                level += 1;
                n >>= 1;
            }
        }
        if (!candidate) {
            break;
        }
        // The candidate cell, exactly.
        vec4 h = asp_maxmip_cell(m, n);
        float ca = h.x;
        float cb = h.y - h.x;
        float cc = h.z - h.x;
        float ce = h.x - h.y - h.z + h.w;
        vec2 pxy = (x0 - (base + vec2(n))) + t * d;
        float z = z0 + t * dz;
        float qa = -ce * d.x * d.y;
        float qb = dz - (cb * d.x + cc * d.y + ce * (pxy.x * d.y + pxy.y * d.x));
        float qc = z - (ca + cb * pxy.x + cc * pxy.y + ce * pxy.x * pxy.y);
        float tau;
        if (asp_maxmip_root(qa, qb, qc, -ASP_MAXMIP_ROOT_PAD, span + ASP_MAXMIP_ROOT_PAD, tau)) {
            t_hit = clamp(t + tau, 0.0, 1.0);
            return ASP_MAXMIP_HIT;
        }
        resume = true;
    }
    t_hit = t;
    return ASP_MAXMIP_OUT_OF_STEPS;
}

// The fixed-level skip walk (WALK = 1, issue 39): one loop whose every
// step does the same work, for llvmpipe's 8-wide blocks, where a block pays
// its slowest ray and every branch of a loop body runs under the mask. A
// step stands in one cell c (local to tile k, as in asp_maxmip_trace) and
// reads both the pyramid's node over c at level `level` (one fetch) and
// c's four corners (one gather or four fetches). Then, in this order:
//   - the ray's lowest z over its span in the node is above the node's max:
//     the whole node is empty; the walk moves past its exit face(s) to the
//     cell beyond (several cells in one step);
//   - its lowest z over the cell's span is above the cell's apex (the
//     largest corner), or the cell's quadratic has no root in the span as
//     asp_cone_may_root's test (no division) shows it: the cell is empty,
//     the walk moves to its neighbour across the exit face(s);
//   - otherwise the cell is a candidate: the loop ends and its patch is
//     solved exactly after the loop (the truth's smallest_root); a cell with
//     no root resumes the walk past it (not a step).
// Exactness: a node's max bounds every bilinear patch in its cells (the
// pyramid holds each cell's largest corner, and a patch lies between its
// corners' extremes), a cell's apex bounds its patch, and z is linear in t,
// so its lowest value over a span is at an end: every cell or node passed
// is proven to hold no relief above the ray, with the pad
// ASP_MAXMIP_NODE_PAD on the safe side; the may-root test is true wherever
// the solve finds a root (it rejects only a quadratic positive over the
// whole span, within ASP_MAXMIP_MAYBE_ROOT). So the first candidate with a
// root is the first intersection, as the descent's.
#define ASP_MAXMIP_MAYBE_ROOT 1e-5

bool asp_maxmip_may_root(float qa, float qb, float qc, float lo, float hi) {
    float f_lo = (qa * lo + qb) * lo + qc;
    float f_hi = (qa * hi + qb) * hi + qc;
    float two_a = 2.0 * qa;
    bool dip = qa > 0.0 && -qb >= two_a * lo && -qb <= two_a * hi &&
               4.0 * qa * qc - qb * qb <= 4.0 * qa * ASP_MAXMIP_MAYBE_ROOT;
    return min(f_lo, f_hi) <= ASP_MAXMIP_MAYBE_ROOT || dip;
}

// Exits (in t) of the ray from the box [lo, hi) of unwrapped cells, per axis.
vec2 asp_maxmip_exits(vec2 lo, vec2 hi, vec2 x0, vec2 inv_d, bvec2 ahead, bvec2 moving) {
    return mix(vec2(ASP_MAXMIP_BIG), (mix(lo, hi, ahead) - x0) * inv_d, moving);
}

int asp_maxmip_trace_skip(AspMaxMip m, vec2 x0, vec2 d, float z0, float dz, int budget,
                          int level, out float t_hit) {
#ifdef ASP_HEIGHT_GATHER
    // The renderer defines the gather for repeat maps only: a constant
    // folds the clamp axis's selects out of the loop body (llvmpipe runs
    // them under the mask on every step otherwise; measured in
    // docs/techniques.md).
    const bool periodic = true;
#else
    bool periodic = m.mode != ASP_ADDRESS_CLAMP;
#endif
    vec2 p = vec2(m.cells);
    ivec2 dir = ivec2(sign(d));
    bvec2 moving = notEqual(d, vec2(0.0));
    bvec2 ahead = greaterThan(d, vec2(0.0));
    vec2 inv_d = mix(vec2(0.0), 1.0 / d, moving);
    ivec2 k = periodic ? ivec2(floor(x0 / p)) : ivec2(0);
    vec2 base = periodic ? vec2(k) * p : vec2(-1.0);
    ivec2 c = clamp(ivec2(floor(x0 - base)), ivec2(0), m.cells - 1);
    level = clamp(level, 0, m.top);
    // The skip level's origin in the pyramid's atlas (asp_maxmip_node's),
    // once per walk.
    ivec2 node_o = level == 0 ? ivec2(0) : ivec2(m.side, m.side - (m.side >> (level - 1)));
    float t = 0.0;
    t_hit = 0.0;
    int steps = 0;
    for (int visit = 0; visit < ASP_MAXMIP_MAX_ITERATIONS; ++visit) {
        bool candidate = false;
        float qa = 0.0;
        float qb = 0.0;
        float qc = 0.0;
        float span = 0.0;
        float te_c = t;
        vec2 exits_c = vec2(ASP_MAXMIP_BIG);
        for (int it = 0; it < ASP_MAXMIP_MAX_ITERATIONS; ++it) {
            if (steps >= budget) {
                t_hit = t;
                return ASP_MAXMIP_OUT_OF_STEPS;
            }
            steps += 1;
            asp_iterations += 1.0;
            float z = z0 + t * dz;
            // The node over c at the skip level, in unwrapped cells; a clamp
            // axis's first and last cells reach to infinity.
            ivec2 node = c >> level;
            ivec2 first = node << level;
            ivec2 last = min(first + (1 << level), m.cells);
            vec2 lo = base + vec2(first);
            vec2 hi = base + vec2(last);
            vec2 clo = base + vec2(c);
            vec2 chi = clo + 1.0;
            if (!periodic) {
                lo = mix(lo, vec2(-ASP_MAXMIP_BIG), equal(first, ivec2(0)));
                hi = mix(hi, vec2(ASP_MAXMIP_BIG), equal(last, m.cells));
                clo = mix(clo, vec2(-ASP_MAXMIP_BIG), equal(c, ivec2(0)));
                chi = mix(chi, vec2(ASP_MAXMIP_BIG), equal(c, m.cells - 1));
            }
            vec2 exits_n = asp_maxmip_exits(lo, hi, x0, inv_d, ahead, moving);
            float te_n = max(min(min(exits_n.x, exits_n.y), 1.0), t);
            exits_c = asp_maxmip_exits(clo, chi, x0, inv_d, ahead, moving);
            te_c = max(min(min(exits_c.x, exits_c.y), 1.0), t);
            bool node_clear =
                min(z, z0 + te_n * dz) > texelFetch(maxmip_map, node_o + node, 0).r + ASP_MAXMIP_NODE_PAD;
            ASP_COUNT_FETCH(1); // the node
            vec4 h = asp_maxmip_cell(m, c);
            float apex = max(max(h.x, h.y), max(h.z, h.w));
            bool cell_clear = min(z, z0 + te_c * dz) > apex + ASP_MAXMIP_NODE_PAD;
            // The cell's quadratic in tau = t' - t over its span.
            vec2 pxy = (x0 - (base + vec2(c))) + t * d;
            float cb = h.y - h.x;
            float cc = h.z - h.x;
            float ce = h.x - h.y - h.z + h.w;
            qa = -ce * d.x * d.y;
            qb = dz - (cb * d.x + cc * d.y + ce * (pxy.x * d.y + pxy.y * d.x));
            qc = z - (h.x + cb * pxy.x + cc * pxy.y + ce * pxy.x * pxy.y);
            span = te_c - t;
            bool may = !cell_clear &&
                       asp_maxmip_may_root(qa, qb, qc, -ASP_MAXMIP_ROOT_PAD, span + ASP_MAXMIP_ROOT_PAD);
            if (!node_clear && may) {
                candidate = true;
                break;
            }
            float te = node_clear ? te_n : te_c;
            if (te >= 1.0) {
                t_hit = 1.0;
                return ASP_MAXMIP_MISS;
            }
            // Past the node's or the cell's exit face(s): the node's far
            // side on those axes, the cell under the ray on the others.
            vec2 exits = node_clear ? exits_n : exits_c;
            bvec2 crossing = lessThanEqual(exits, vec2(te));
            ivec2 beyond = mix(first - 1, last, ahead);
            ivec2 along = clamp(ivec2(floor(x0 + te * d - base)), first, last - 1);
            ivec2 next_node = mix(along, beyond, crossing);
            ivec2 next_cell = c + mix(ivec2(0), dir, crossing);
            c = node_clear ? next_node : next_cell;
            t = te;
            // Into the neighbouring tile (periodic) or kept on the clamp's one.
            bvec2 below_tile = lessThan(c, ivec2(0));
            bvec2 above_tile = greaterThanEqual(c, m.cells);
            if (periodic) {
                ivec2 shift = ivec2(above_tile) - ivec2(below_tile);
                k += shift;
                c -= shift * m.cells;
                base = vec2(k) * p;
            } else {
                c = clamp(c, ivec2(0), m.cells - 1);
            }
        }
        if (!candidate) {
            break;
        }
        float tau;
        if (asp_maxmip_root(qa, qb, qc, -ASP_MAXMIP_ROOT_PAD, span + ASP_MAXMIP_ROOT_PAD, tau)) {
            t_hit = clamp(t + tau, 0.0, 1.0);
            return ASP_MAXMIP_HIT;
        }
        // No root: on past the candidate cell (not a step).
        if (te_c >= 1.0) {
            t_hit = 1.0;
            return ASP_MAXMIP_MISS;
        }
        c += mix(ivec2(0), dir, lessThanEqual(exits_c, vec2(te_c)));
        t = te_c;
        bvec2 below_tile = lessThan(c, ivec2(0));
        bvec2 above_tile = greaterThanEqual(c, m.cells);
        if (periodic) {
            ivec2 shift = ivec2(above_tile) - ivec2(below_tile);
            k += shift;
            c -= shift * m.cells;
            base = vec2(k) * p;
        } else {
            c = clamp(c, ivec2(0), m.cells - 1);
        }
    }
    t_hit = t;
    return ASP_MAXMIP_OUT_OF_STEPS;
}

// The walk the WALK constant picks (the other is compiled out).
int asp_maxmip_search(AspMaxMip m, vec2 x0, vec2 d, float z0, float dz, int budget,
                      out float t_hit) {
    if (WALK == 1) {
        return asp_maxmip_trace_skip(m, x0, d, z0, dz, budget, int(asp_tunable(1)), t_hit);
    }
    return asp_maxmip_trace(m, x0, d, z0, dz, budget, t_hit);
}

// Texel-centre coordinates of uv.
vec2 asp_maxmip_x(AspMaxMip m, vec2 uv) {
    return uv * vec2(m.texels) - 0.5;
}

bool asp_relief_shadow_trace(AspRelief r, vec2 uv, float lambda, vec2 dir_l) {
    AspMaxMip m = asp_maxmip();
    vec2 scale = vec2(m.texels);
    float t;
    int res = asp_maxmip_search(m, asp_maxmip_x(m, uv), lambda * dir_l * scale,
                               1.0 - lambda + ASP_RELIEF_SHADOW_BIAS, lambda,
                               clamp(int(asp_tunable(0)), 1, ASP_MAXMIP_MAX_ITERATIONS), t);
    return res == ASP_MAXMIP_HIT;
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
    AspMaxMip m = asp_maxmip();
    float from = r.lambda_from;
    float span = r.lambda_to - r.lambda_from;
    vec2 scale = vec2(m.texels);
    float t;
    int res = asp_maxmip_search(m, asp_maxmip_x(m, r.uv0 + from * dir), span * dir * scale,
                               1.0 - from, -span,
                               clamp(int(asp_tunable(0)), 1, ASP_MAXMIP_MAX_ITERATIONS), t);
    if (res == ASP_MAXMIP_MISS && !asp_relief_end_inside(r, asp_relief_height(r, r.uv0 +
                                                                              r.lambda_to * dir))) {
        asp_relief_miss(r);
    }
    float lambda = res == ASP_MAXMIP_MISS ? r.lambda_to : mix(r.lambda_from, r.lambda_to, t);
    vec2 uv = r.uv0 + lambda * dir;
    asp_relief_extras_finish(r, uv, lambda,
                             clamped ? ASP_STATUS_CLAMPED : ASP_STATUS_HIT, SHADING, fade_w);
}
