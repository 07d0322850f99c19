#version 450
// Edge factors and culling, per patch (invocation 0 decides the levels).
//
// Crack-free by construction: outer level i depends only on the two
// endpoints of the edge opposite corner i (Vulkan's triangle domain), read
// in a canonical order (by uv), with the same `precise` arithmetic on both
// patches sharing it; the inner level is the largest outer level. Levels
// clamp to [1, the device's maxTessellationGenerationLevel] (frame.counts.z).
// The CPU twin is src/render/tess.rs (it counts the clamped patches).
// Error mode: each edge takes the smallest power of two whose precomputed
// bound projects within max_error_px and is within max_error_world (world
// units, when set; data both patches see: the two
// endpoints and the table texel of the edge's grid cell); the inner level
// is the largest of the three and the patch's own interior bound's.
//
// ASP_DOMAIN 1, quad patches (corners (0,0), (1,0), (1,1), (0,1) of the
// domain): outer 0..3 are the edges u = 0, v = 0, u = 1, v = 1 (corners
// 0-3, 0-1, 1-2, 3-2), inner 0 (along u) the largest of outer 1 and 3 and
// inner 1 (along v) of outer 0 and 2, in error mode each also at least the
// patch's interior level. The grid's inner lines lie on texel centres
// (src/surface/tess_bound.rs PatchGrid::aligned); a corner's grid vertex
// comes from its uv and the lines row of the bound texture.
//
// A quad patch at level 1 is two triangles along the diagonal the device
// picks (Vulkan leaves it open; src/render/quad_diagonal.rs probes it into
// frame.counts.w: 0 the domain's (0,0)-(1,1), 1 its (1,0)-(0,1), -1 not
// probed). In error mode with equal spacing, where every outer level is 1
// and the better diagonal's level-1 figure meets the target, the patch is
// drawn at level 1 along that diagonal: the TES turns the domain a quarter
// (t_rotate) where the device would draw the other one. Only the four
// corners are emitted at level 1, each at its own corner's uv, so the
// patch's edges are the same either way.
#ifndef ASP_DOMAIN
#define ASP_DOMAIN 0
#endif
#if ASP_DOMAIN == 1
#define ASP_CORNERS 4
#else
#define ASP_CORNERS 3
#endif
layout(vertices = ASP_CORNERS) out;

#include <common/bindings.glsl>
#include <common/height.glsl>
#include <common/surface.glsl>

#define ASP_MODE_FIXED 0
#define ASP_MODE_DISTANCE 1
#define ASP_MODE_SCREEN 2
#define ASP_MODE_TEXEL 3
#define ASP_MODE_ERROR 4

layout(constant_id = 0) const int MODE = ASP_MODE_SCREEN;
layout(constant_id = 1) const bool CULL = true;

layout(location = 0) in vec3 c_view[];
layout(location = 1) in vec3 c_normal[];
layout(location = 2) in vec2 c_jacobian[];
layout(location = 3) in vec2 c_uv[];

layout(location = 4) in vec3 c_base_p[];
layout(location = 5) in vec3 c_base_n[];
layout(location = 6) in vec3 c_base_pu[];
layout(location = 7) in vec3 c_base_pv[];
layout(location = 8) in vec4 c_base_shape_w[];

layout(location = 0) out vec2 t_uv[];
layout(location = 1) out vec3 t_base_p[];
layout(location = 2) out vec3 t_base_n[];
layout(location = 3) out vec3 t_base_pu[];
layout(location = 4) out vec3 t_base_pv[];
layout(location = 5) out vec4 t_base_shape_w[];
#if ASP_DOMAIN == 1
// 1: the TES turns the domain a quarter (a level-1 patch drawn along the
// diagonal the device would not draw).
layout(location = 6) patch out float t_rotate;
#endif
#ifndef ASP_SPACING
#define ASP_SPACING 0
#endif

// Tunable slots (src/technique/tess_displacement.rs).
#define ASP_LEVEL 0
#define ASP_NEAR 1
#define ASP_FAR 2
#define ASP_EDGE_PX 3
#define ASP_TEXELS_PER_SEGMENT 4
#define ASP_MAX_ERROR_PX 5
#define ASP_MAX_ERROR_WORLD 6

// Error mode's bound (src/surface/tess_bound.rs, src/render/tess.rs): one
// texel per patch-grid vertex (i, j) and level 1 << k, row k (nv + 1) + j,
// and a last row whose first texel holds the grid lines (first, step along
// u, then v: line 0 at uv_bounds' low end, line n at the high end, line k
// between at first + (k - 1) step);
// x: edge (i, j)-(i + 1, j), y: edge (i, j)-(i, j + 1), z: quad (i, j)'s
// diagonal, w: its interior; object units. Indexed from the corners' uv,
// never gl_PrimitiveID, so both patches of an edge read one texel.
layout(set = 1, binding = 10) uniform sampler2D tess_bound;
#define ASP_BOUND_LEVELS 7
// A quad grid's table adds two layers per level along u after the levels:
// the interior at levels (1 << ku) x (1 << kv), layer 7 + 2 ku + kv / 4,
// channel kv % 4, at the quad's (i, j) entry; and at level 1 along each
// diagonal in the free channel w of layers 7 + 1 (the split along grid
// vertices (i, j)-(i + 1, j + 1)) and 7 + 3 (along (i + 1, j)-(i, j + 1))
// (src/render/tess.rs LEVEL_ONE_LAYERS).
#if ASP_DOMAIN == 1
#define ASP_BOUND_LAYERS (3 * ASP_BOUND_LEVELS)
#else
#define ASP_BOUND_LAYERS ASP_BOUND_LEVELS
#endif

ivec2 asp_grid_size() {
    ivec2 s = textureSize(tess_bound, 0);
    return ivec2(s.x - 1, s.y / ASP_BOUND_LAYERS - 1);
}

int asp_line_index(float x, float lo, float hi, float first, float step, int n) {
    if (x <= lo) {
        return 0;
    }
    if (x >= hi) {
        return n;
    }
    return clamp(int(floor((x - first) / step + 0.5)) + 1, 1, max(n, 2) - 1);
}

ivec2 asp_grid_vertex(vec2 uv, ivec2 n) {
    vec2 lo = object.uv_bounds.xy;
    vec2 hi = object.uv_bounds.zw;
#if ASP_DOMAIN == 1
    ivec2 size = textureSize(tess_bound, 0);
    vec4 lines = texelFetch(tess_bound, ivec2(0, size.y - 1), 0);
    return ivec2(asp_line_index(uv.x, lo.x, hi.x, lines.x, lines.y, n.x),
                 asp_line_index(uv.y, lo.y, hi.y, lines.z, lines.w, n.y));
#else
    return ivec2(floor((uv - lo) / (hi - lo) * vec2(n) + 0.5));
#endif
}

// Pixels a unit displacement (object units) at depth 1 moves at most:
// across the view axis max(fx W, fy H) / 2, and the depth component of an
// off-axis displacement adds at most the frustum's corner slope.
float asp_px_per_unit() {
    float fx = frame.proj[0][0];
    float fy = frame.proj[1][1];
    float k = max(abs(fx) * frame.viewport.x, abs(fy) * frame.viewport.y) * 0.5;
    return k * sqrt(1.0 + 1.0 / (fx * fx) + 1.0 / (fy * fy)) * object.scale.x;
}

// Error mode's target in object units at depth `d`: max_error_px
// projected back, and at most max_error_world (world units; 0: off).
float asp_error_target(float d) {
    float target = asp_tunable(ASP_MAX_ERROR_PX) * d / asp_px_per_unit();
    float world = asp_tunable(ASP_MAX_ERROR_WORLD);
    if (world > 0.0) {
        target = min(target, world / object.scale.x);
    }
    return target;
}

// The smallest level 1 << k whose bound (texel `cell`, channel `c`)
// projects within max_error_px at `depth` (the nearer endpoint, less the
// displacement's reach toward the eye) and is within max_error_world.
float asp_error_level(ivec2 cell, int c, float depth) {
    float pad = object.scale.x * abs(material.relief.x) * max(material.relief.y, 1.0 - material.relief.y);
    float d = depth - pad;
    if (d <= 0.0) {
        return 64.0;
    }
#ifdef ASP_DEPTH_ONLY
    // An orthographic depth pass (a directional light's shadow map): a
    // length projects to the same pixels at every depth.
    if (frame.proj[2][3] == 0.0) {
        d = 1.0;
    }
#endif
    ivec2 size = textureSize(tess_bound, 0);
    int rows = size.y / ASP_BOUND_LAYERS;
    ivec2 at = clamp(cell, ivec2(0), ivec2(size.x - 1, rows - 1));
    float target = asp_error_target(d);
    int k = 0;
    while (k < ASP_BOUND_LEVELS - 1 && texelFetch(tess_bound, ivec2(at.x, k * rows + at.y), 0)[c] > target) {
        k += 1;
    }
    return float(1 << k);
}

float asp_error_edge(vec3 pa, vec3 pb, vec2 ua, vec2 ub) {
    ivec2 n = asp_grid_size();
    ivec2 ca = asp_grid_vertex(ua, n);
    ivec2 cb = asp_grid_vertex(ub, n);
    ivec2 cell = min(ca, cb);
    int c = ca.y == cb.y ? 0 : (ca.x == cb.x ? 1 : 2);
    return asp_error_level(cell, c, min(-pa.z, -pb.z));
}

// The quad patch's inner levels (src/render/tess.rs anisotropic_inner):
// each at least `outer` (its two parallel outer levels' largest), the pair
// whose anisotropic interior bound meets the target with the fewest
// triangles the tessellator emits (equal spacing, outer levels summing to
// `outer_sum`, all 1 where `outer_ones`: asp_quad_triangles); of equal
// cost the one with the smaller bound, then the first in (ku, kv) order;
// 64 x 64 where none does. Then the level-1 split (level_one_split there):
// with every outer level 1, level 1 wherever the better diagonal meets the
// target; z: 1 where the TES turns the domain to draw it.
float asp_quad_triangles(float lu, float lv, float outer_sum, bool outer_ones) {
    if (outer_ones && lu <= 1.0 && lv <= 1.0) {
        return 2.0;
    }
    return outer_sum + 2.0 * ((max(lu, 2.0) - 1.0) * (max(lv, 2.0) - 1.0) - 1.0);
}

// 1 where the domain must turn for a level-1 patch to be drawn along the
// diagonal of the smaller figure (`major`: along grid vertices (i, j)-(i + 1,
// j + 1), `minor`: the other), given the device's diagonal (frame.counts.w)
// and the patch's corners 0 and 2 (the domain's (0,0) and (1,1)).
float asp_turn(float major, float minor) {
    if (major == minor) {
        return 0.0;
    }
    ivec2 n = asp_grid_size();
    ivec2 d = asp_grid_vertex(c_uv[2], n) - asp_grid_vertex(c_uv[0], n);
    bool corners02_major = d.x * d.y > 0;
    bool drawn_major = (frame.counts.w == 0) == corners02_major;
    return drawn_major == (major < minor) ? 0.0 : 1.0;
}

vec3 asp_error_inner_quad(vec2 outer, float outer_sum, bool outer_ones) {
    ivec2 n = asp_grid_size();
    ivec2 q = asp_grid_vertex(c_uv[0], n);
    float depth = -c_view[0].z;
    for (int i = 1; i < ASP_CORNERS; ++i) {
        q = min(q, asp_grid_vertex(c_uv[i], n));
        depth = min(depth, -c_view[i].z);
    }
    float pad = object.scale.x * abs(material.relief.x) * max(material.relief.y, 1.0 - material.relief.y);
    float d = depth - pad;
    if (d <= 0.0) {
        return vec3(64.0, 64.0, 0.0);
    }
#ifdef ASP_DEPTH_ONLY
    if (frame.proj[2][3] == 0.0) {
        d = 1.0;
    }
#endif
    ivec2 size = textureSize(tess_bound, 0);
    int rows = size.y / ASP_BOUND_LAYERS;
    ivec2 at = clamp(q, ivec2(0), ivec2(size.x - 1, rows - 1));
    float target = asp_error_target(d);
#if ASP_SPACING == 0
    if (outer_ones && frame.counts.w >= 0) {
        float major = texelFetch(tess_bound, ivec2(at.x, (ASP_BOUND_LEVELS + 1) * rows + at.y), 0).w;
        float minor = texelFetch(tess_bound, ivec2(at.x, (ASP_BOUND_LEVELS + 3) * rows + at.y), 0).w;
        if (min(major, minor) <= target) {
            return vec3(1.0, 1.0, asp_turn(major, minor));
        }
    }
#endif
    vec2 best = vec2(64.0);
    float best_cost = 1e30;
    float best_bound = 1e30;
    for (int ku = 0; ku < ASP_BOUND_LEVELS; ++ku) {
        float lu = max(float(1 << ku), outer.x);
        for (int kv = 0; kv < ASP_BOUND_LEVELS; ++kv) {
            int layer = ASP_BOUND_LEVELS + 2 * ku + kv / 4;
            float b = texelFetch(tess_bound, ivec2(at.x, layer * rows + at.y), 0)[kv % 4];
            if (b <= target) {
                float lv = max(float(1 << kv), outer.y);
                float cost = asp_quad_triangles(lu, lv, outer_sum, outer_ones);
                if (cost < best_cost || (cost == best_cost && b < best_bound)) {
                    best = vec2(lu, lv);
                    best_cost = cost;
                    best_bound = b;
                }
            }
        }
    }
    return vec3(best, 0.0);
}

float asp_error_inner() {
    ivec2 n = asp_grid_size();
    ivec2 q = asp_grid_vertex(c_uv[0], n);
    float depth = -c_view[0].z;
    for (int i = 1; i < ASP_CORNERS; ++i) {
        q = min(q, asp_grid_vertex(c_uv[i], n));
        depth = min(depth, -c_view[i].z);
    }
    return asp_error_level(q, 3, depth);
}

float asp_edge_factor(vec3 pa, vec3 pb, vec2 ua, vec2 ub) {
    // Canonical endpoint order, so both patches run the same operations.
    if (ub.x < ua.x || (ub.x == ua.x && ub.y < ua.y)) {
        vec3 tp = pa;
        pa = pb;
        pb = tp;
        vec2 tu = ua;
        ua = ub;
        ub = tu;
    }
    float max_level = float(frame.counts.z);
    precise float f;
    if (MODE == ASP_MODE_FIXED) {
        f = asp_tunable(ASP_LEVEL);
    } else if (MODE == ASP_MODE_DISTANCE) {
        precise vec3 mid = 0.5 * (pa + pb);
        precise float d = length(mid);
        float near = asp_tunable(ASP_NEAR);
        float far = asp_tunable(ASP_FAR);
        precise float t = clamp((d - near) / max(far - near, 1e-6), 0.0, 1.0);
        f = asp_tunable(ASP_LEVEL) + (1.0 - asp_tunable(ASP_LEVEL)) * t;
    } else if (MODE == ASP_MODE_SCREEN) {
        // The projected sphere with the edge as diameter (papers.md 3.9).
        precise vec3 mid = 0.5 * (pa + pb);
        precise float r = 0.5 * length(pb - pa);
        if (-mid.z <= r) {
            f = max_level + 1.0;
        } else {
            precise vec4 c0 = frame.proj * vec4(mid.x - r, mid.y, mid.z, 1.0);
            precise vec4 c1 = frame.proj * vec4(mid.x + r, mid.y, mid.z, 1.0);
            precise vec2 d = (c1.xy / c1.w - c0.xy / c0.w) * (0.5 * frame.viewport.xy);
            f = length(d) / asp_tunable(ASP_EDGE_PX);
        }
    } else if (MODE == ASP_MODE_ERROR) {
        f = asp_error_edge(pa, pb, ua, ub);
    } else {
        precise vec2 texels = (ub - ua) * vec2(material.maps.zw);
        f = length(texels) / asp_tunable(ASP_TEXELS_PER_SEGMENT);
    }
    return clamp(f, 1.0, max_level);
}

float asp_angle(vec3 a, vec3 b) {
    return acos(clamp(dot(a, b), -1.0, 1.0));
}

// True when no point of the displaced patch can be visible: outside the
// frustum widened by the object's bound (object.scale.y: the base surface's
// bulge beyond the flat triangle plus the largest |s (h - z0)|), or with its
// whole normal cone facing away from every eye ray into that bound.
bool asp_patch_culled_by_object() {
    vec3 c = c_view[0];
    for (int i = 1; i < ASP_CORNERS; ++i) {
        c += c_view[i];
    }
    c /= float(ASP_CORNERS);
    float r = distance(c, c_view[0]);
    for (int i = 1; i < ASP_CORNERS; ++i) {
        r = max(r, distance(c, c_view[i]));
    }
    r += object.scale.y;
    mat4 m = frame.proj;
    vec4 row0 = vec4(m[0][0], m[1][0], m[2][0], m[3][0]);
    vec4 row1 = vec4(m[0][1], m[1][1], m[2][1], m[3][1]);
    vec4 row2 = vec4(m[0][2], m[1][2], m[2][2], m[3][2]);
    vec4 row3 = vec4(m[0][3], m[1][3], m[2][3], m[3][3]);
    vec4 planes[6] = vec4[6](row3 + row0, row3 - row0, row3 + row1, row3 - row1, row2, row3 - row2);
    for (int i = 0; i < 6; ++i) {
        vec4 pl = planes[i];
        if (dot(pl, vec4(c, 1.0)) < -r * length(pl.xyz)) {
            return true;
        }
    }
    // Back-face: the cone of base normals (axis, half angle: the widest
    // corner plus a quarter of the widest corner pair, for normals bending inside
    // the patch), widened by atan of the steepest world slope of s h over
    // the patch (object.scale.zw: s max|dh/du|, s max|dh/dv| per uv, over
    // 0.9 of the smallest corner |P_u|, |P_v|).
    float len_c = length(c);
#ifdef ASP_DOUBLE_SIDED
    // Both faces are drawn: nothing faces away.
    len_c = 0.0;
#endif
    if (len_c <= r) {
        return false;
    }
#ifdef ASP_DEPTH_ONLY
    // A depth-only pass (src/render/host_depth.rs) with an orthographic
    // projection (a directional light's shadow map) has no eye point to
    // test the normal cone against: no back-face culling there.
    if (frame.proj[2][3] == 0.0) {
        return false;
    }
#endif
    vec3 sum = c_normal[0];
    for (int i = 1; i < ASP_CORNERS; ++i) {
        sum += c_normal[i];
    }
    if (length(sum) < 1e-6) {
        return false;
    }
    vec3 axis = normalize(sum);
    float spread = 0.0;
    float pair = 0.0;
    vec2 min_j = c_jacobian[0];
    for (int i = 0; i < ASP_CORNERS; ++i) {
        spread = max(spread, asp_angle(axis, c_normal[i]));
        for (int k = i + 1; k < ASP_CORNERS; ++k) {
            pair = max(pair, asp_angle(c_normal[i], c_normal[k]));
        }
        min_j = min(min_j, c_jacobian[i]);
    }
    float min_pu = 0.9 * min_j.x;
    float min_pv = 0.9 * min_j.y;
    if (!(min_pu > 1e-20 && min_pv > 1e-20)) {
        return false;
    }
    vec2 slope = object.scale.zw / vec2(min_pu, min_pv);
    float widen = atan(length(slope));
    float sigma = asin(clamp(r / len_c, 0.0, 1.0));
    float theta = asp_angle(axis, c / len_c);
    return theta + spread + 0.25 * pair + widen + sigma < 0.5 * 3.14159265 - 1e-3;
}

// Culling from the patch's own texels (issue 39, item 3): on a plane base,
// what the patch's own heights allow, where asp_patch_culled_by_object
// takes the whole map's bound. Only for patches whose texel window is at
// most ASP_OWN_WINDOW texels a side (texel mode's large patches keep the
// object's tests alone).
//
// Why it culls nothing visible. On a plane every vertex the TES emits is
// B(uv) + s (h(uv) - z0) n: B affine in uv, n the plane's one unit normal
// (c_normal, view space; the object's uniform scale is in model_view), h
// asp_bilinear's mix of the map's texels through asp_address, uv a convex
// mix of the corners' (main.tese). The window holds every texel such a uv
// reads, one more each side for rounding.
// - Frustum: every emitted vertex, so every triangle, lies in the convex
//   prism of the corners moved along n by [dlo, dhi] (the range of
//   s (h - z0) over the window's texels). A prism whose corners all lie
//   outside one clip plane is clipped away whole. Any domain, any levels.
// - Back faces: the pipeline culls them (all variants but double-sided
//   materials and the back-face flag, which draw them, and so get no test
//   here). Each emitted triangle projects along n onto a triangle of the
//   flat patch's own triangulation of the domain, so its front side is the
//   flat patch's, +n (its normal's n component is that projection's
//   area). It is culled when the eye (the view-space origin; an
//   orthographic projection, a depth-only pass's, has none and gets no
//   test) lies behind its plane. A triangle's plane is not the surface's
//   tangent plane: a thin triangle across a kink can tilt past every
//   gradient under it, so no bound from the gradients alone holds for an
//   unknown triangulation. The test therefore runs only where the
//   triangles are known: quads at equal spacing whose inner levels round
//   to at most 2 (main()'s rule, checked by asp_own_low_levels; the outer
//   levels are at most the inner ones). The tessellator then emits
//   either the two halves of the patch cut along a diagonal (all six
//   levels 1; either diagonal, the implementation's or a turned domain's)
//   or, the inner ring being the one centre vertex, one triangle per outer
//   segment and the centre (the ring rule's triangles, two vertices on one
//   ring and one on the other; lavapipe's), a side being whole (level 1)
//   or halved (level 2). Their
//   vertices are the corners, the sides' midpoints and the centre, whose
//   heights the TCS reads as the TES does: the test takes every such
//   triangle (the four corner triples, each side whole and halved with the
//   centre), so whichever of them the levels pick, each is behind the eye.
//   A rule that only lowers levels (a level-1 diagonal) keeps this true.
// - Margins: 1e-4 of the view-space extent for the frustum (the VS's mesh
//   corners against the TES's surface formula), and for the back faces the
//   eye at least 1e-3 of the vertices' distance behind each plane (height
//   rounding, and the rasteriser's snapped facing of a nearly edge-on
//   triangle).
#define ASP_OWN_WINDOW 16

// The range of s (h - z0) over the window's texels, false where the window
// is wider than ASP_OWN_WINDOW texels.
bool asp_own_relief(out vec2 range) {
    vec2 lo = c_uv[0];
    vec2 hi = c_uv[0];
    for (int i = 1; i < ASP_CORNERS; ++i) {
        lo = min(lo, c_uv[i]);
        hi = max(hi, c_uv[i]);
    }
    ivec2 size = textureSize(height_map, 0);
    // asp_bilinear_cell reads texels floor(uv size - 0.5) and one more.
    ivec2 a = ivec2(floor(lo * vec2(size) - 0.5)) - 1;
    ivec2 b = ivec2(floor(hi * vec2(size) - 0.5)) + 2;
    range = vec2(0.0);
    if (any(greaterThan(b - a, ivec2(ASP_OWN_WINDOW)))) {
        return false;
    }
    int mode = material.maps.x;
    float hmin = 1e30;
    float hmax = -1e30;
    for (int j = a.y; j <= b.y; ++j) {
        int tj = asp_address(j, size.y, mode);
        for (int i = a.x; i <= b.x; ++i) {
            float h = texelFetch(height_map, ivec2(asp_address(i, size.x, mode), tj), 0).r;
            hmin = min(hmin, h);
            hmax = max(hmax, h);
        }
    }
    float s = material.relief.x;
    float z0 = material.relief.y;
    // A hair for the bilinear mix's rounding past its texels.
    float hair = 1e-5 * abs(s);
    range = vec2(min(s * (hmin - z0), s * (hmax - z0)) - hair, max(s * (hmin - z0), s * (hmax - z0)) + hair);
    return true;
}

// Every corner of the prism (the corners moved by range.x and range.y
// along n) outside one clip plane.
bool asp_own_outside_frustum(vec2 range) {
    mat4 m = frame.proj;
    vec4 row0 = vec4(m[0][0], m[1][0], m[2][0], m[3][0]);
    vec4 row1 = vec4(m[0][1], m[1][1], m[2][1], m[3][1]);
    vec4 row2 = vec4(m[0][2], m[1][2], m[2][2], m[3][2]);
    vec4 row3 = vec4(m[0][3], m[1][3], m[2][3], m[3][3]);
    vec4 planes[6] = vec4[6](row3 + row0, row3 - row0, row3 + row1, row3 - row1, row2, row3 - row2);
    float reach = max(abs(range.x), abs(range.y));
    float extent = 0.0;
    for (int i = 0; i < ASP_CORNERS; ++i) {
        extent = max(extent, length(c_view[i]) + reach);
    }
    float tol = 1e-4 * extent;
    for (int k = 0; k < 6; ++k) {
        vec4 pl = planes[k];
        float margin = -tol * length(pl.xyz);
        bool out_all = true;
        for (int i = 0; i < ASP_CORNERS; ++i) {
            vec3 n = c_normal[i];
            if (dot(pl, vec4(c_view[i] + range.x * n, 1.0)) >= margin ||
                dot(pl, vec4(c_view[i] + range.y * n, 1.0)) >= margin) {
                out_all = false;
            }
        }
        if (out_all) {
            return true;
        }
    }
    return false;
}

#if ASP_DOMAIN == 1
// Whether main()'s levels of a quad patch are all at most 2: its outer
// levels (asp_edge_factor, each edge's endpoints in canonical order) and
// its inner ones (the largest parallel outer level and, in error mode,
// asp_error_inner_quad's pick, the level-1 split included), computed by
// the same functions main() calls.
bool asp_own_low_levels() {
    float o0 = asp_edge_factor(c_view[0], c_view[3], c_uv[0], c_uv[3]);
    float o1 = asp_edge_factor(c_view[0], c_view[1], c_uv[0], c_uv[1]);
    float o2 = asp_edge_factor(c_view[1], c_view[2], c_uv[1], c_uv[2]);
    float o3 = asp_edge_factor(c_view[3], c_view[2], c_uv[3], c_uv[2]);
    float outer = max(max(o0, o1), max(o2, o3));
    if (outer > 2.0) {
        return false;
    }
    if (MODE != ASP_MODE_ERROR) {
        return true;
    }
    vec3 e = asp_error_inner_quad(vec2(max(o1, o3), max(o0, o2)), o0 + o1 + o2 + o3, outer <= 1.0);
    return max(e.x, e.y) <= 2.0;
}

// a + (b - a) t, exactly a at t = 0 and b at t = 1 (main.tese's mix).
vec2 asp_own_lerp(vec2 a, vec2 b, float t) {
    return t == 0.0 ? a : (t == 1.0 ? b : a + (b - a) * t);
}

// The displaced point at domain t (0, 1/2 or 1 each way), view space.
vec3 asp_own_point(vec2 t) {
    vec2 uv = asp_own_lerp(asp_own_lerp(c_uv[0], c_uv[1], t.x), asp_own_lerp(c_uv[3], c_uv[2], t.x), t.y);
    vec3 b0 = mix(c_view[0], c_view[1], t.x);
    vec3 b1 = mix(c_view[3], c_view[2], t.x);
    float h = asp_bilinear(height_map, uv, material.maps.x).r;
    return mix(b0, b1, t.y) + material.relief.x * (h - material.relief.y) * c_normal[0];
}

// The eye at least the margin behind the plane of (a, b, c), front +n.
bool asp_own_behind(vec3 a, vec3 b, vec3 c) {
    vec3 nt = cross(b - a, c - a);
    if (dot(nt, c_normal[0]) < 0.0) {
        nt = -nt;
    }
    float len = length(nt);
    if (!(len > 0.0)) {
        return false;
    }
    float dist = max(length(a), max(length(b), length(c)));
    return dot(nt / len, a) > 1e-3 * dist;
}

// Every triangle a quad patch at levels of at most 2 can emit (the
// corners, the sides' midpoints, the centre) behind the eye.
bool asp_own_faces_away() {
#if !defined(ASP_SPACING) || ASP_SPACING == 0
    if (!asp_own_low_levels()) {
        return false;
    }
    vec3 p[9];
    for (int j = 0; j < 3; ++j) {
        for (int i = 0; i < 3; ++i) {
            p[3 * j + i] = asp_own_point(vec2(float(i), float(j)) * 0.5);
        }
    }
    // Corners 0, 2, 8, 6 (domain (0,0), (1,0), (1,1), (0,1)), centre 4.
    if (!asp_own_behind(p[0], p[2], p[8]) || !asp_own_behind(p[0], p[8], p[6]) ||
        !asp_own_behind(p[0], p[2], p[6]) || !asp_own_behind(p[2], p[8], p[6])) {
        return false;
    }
    int corner[4] = int[4](0, 2, 8, 6);
    int middle[4] = int[4](1, 5, 7, 3);
    for (int k = 0; k < 4; ++k) {
        vec3 a = p[corner[k]];
        vec3 b = p[corner[(k + 1) % 4]];
        vec3 m = p[middle[k]];
        if (!asp_own_behind(a, b, p[4]) || !asp_own_behind(a, m, p[4]) || !asp_own_behind(m, b, p[4])) {
            return false;
        }
    }
    return true;
#else
    return false;
#endif
}
#endif

bool asp_own_culled() {
    if (object.surface.x != ASP_SURFACE_PLANE) {
        return false;
    }
    vec2 range;
    if (!asp_own_relief(range)) {
        return false;
    }
    if (asp_own_outside_frustum(range)) {
        return true;
    }
#if ASP_DOMAIN == 1 && !defined(ASP_DOUBLE_SIDED) && !defined(ASP_FLAG_BACK_FACES)
    // An orthographic projection (a depth-only pass's) has no eye point.
    if (frame.proj[2][3] == 0.0) {
        return false;
    }
    return asp_own_faces_away();
#else
    return false;
#endif
}

bool asp_patch_culled() {
    return asp_patch_culled_by_object() || asp_own_culled();
}

void main() {
    t_uv[gl_InvocationID] = c_uv[gl_InvocationID];
    t_base_p[gl_InvocationID] = c_base_p[gl_InvocationID];
    t_base_n[gl_InvocationID] = c_base_n[gl_InvocationID];
    t_base_pu[gl_InvocationID] = c_base_pu[gl_InvocationID];
    t_base_pv[gl_InvocationID] = c_base_pv[gl_InvocationID];
    t_base_shape_w[gl_InvocationID] = c_base_shape_w[gl_InvocationID];
    if (gl_InvocationID == 0) {
#if ASP_DOMAIN == 1
        t_rotate = 0.0;
#endif
        if (CULL && asp_patch_culled()) {
            gl_TessLevelOuter[0] = 0.0;
            gl_TessLevelOuter[1] = 0.0;
            gl_TessLevelOuter[2] = 0.0;
            gl_TessLevelOuter[3] = 0.0;
            gl_TessLevelInner[0] = 0.0;
            gl_TessLevelInner[1] = 0.0;
        } else {
#if ASP_DOMAIN == 1
            float o0 = asp_edge_factor(c_view[0], c_view[3], c_uv[0], c_uv[3]);
            float o1 = asp_edge_factor(c_view[0], c_view[1], c_uv[0], c_uv[1]);
            float o2 = asp_edge_factor(c_view[1], c_view[2], c_uv[1], c_uv[2]);
            float o3 = asp_edge_factor(c_view[3], c_view[2], c_uv[3], c_uv[2]);
            gl_TessLevelOuter[0] = o0;
            gl_TessLevelOuter[1] = o1;
            gl_TessLevelOuter[2] = o2;
            gl_TessLevelOuter[3] = o3;
            float inner_u = max(o1, o3);
            float inner_v = max(o0, o2);
            if (MODE == ASP_MODE_ERROR) {
                vec3 e = asp_error_inner_quad(vec2(inner_u, inner_v), o0 + o1 + o2 + o3, max(max(o0, o1), max(o2, o3)) <= 1.0);
                vec2 l = min(e.xy, vec2(float(frame.counts.z)));
                inner_u = max(inner_u, l.x);
                inner_v = max(inner_v, l.y);
                t_rotate = e.z;
            }
            gl_TessLevelInner[0] = inner_u;
            gl_TessLevelInner[1] = inner_v;
#else
            float o0 = asp_edge_factor(c_view[1], c_view[2], c_uv[1], c_uv[2]);
            float o1 = asp_edge_factor(c_view[2], c_view[0], c_uv[2], c_uv[0]);
            float o2 = asp_edge_factor(c_view[0], c_view[1], c_uv[0], c_uv[1]);
            gl_TessLevelOuter[0] = o0;
            gl_TessLevelOuter[1] = o1;
            gl_TessLevelOuter[2] = o2;
            float inner = max(max(o0, o1), o2);
            if (MODE == ASP_MODE_ERROR) {
                inner = max(inner, min(asp_error_inner(), float(frame.counts.z)));
            }
            gl_TessLevelInner[0] = inner;
#endif
        }
    }
}
