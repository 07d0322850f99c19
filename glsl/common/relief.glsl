// The per-pixel relief family's shared geometry (parallax, offset limiting,
// steep parallax, POM, relief mapping): the same surface as every other
// technique, P'(u,v) = P + s (h - z0) n (ARCHITECTURE.md).
//
// Frame. At the fragment: unit base normal n, the unnormalised P_u, P_v
// (world units per uv, view space) and the unit vector V from the surface to
// the eye. A world-space tangent vector X maps to uv with the inverse
// Jacobian [P_u P_v n]^-1, whose first two rows are
//     grad u = (P_v x n) / det,  grad v = (n x P_u) / det,  det = n . (P_u x P_v),
// never the transpose of a unit frame: world-unit heights keep their meaning
// under tiling and non-square texel footprints. The handedness w is the sign
// of det (negative on a mirrored uv), so the inverse carries it and a
// mirrored uv moves the right way with no special case; the shading frame
// uses B = w (n x T) like every other technique.
//
// View angle. cos = V . n and V_perp = V - cos n, the view vector's tangent
// part in world units (|V_perp| = sin). A ray through the fragment descends
// by depth zeta (world units along -n) while moving zeta * V_perp / cos
// tangentially (away from the eye), i.e. by -zeta * J^-1 V_perp / cos in uv.
//
// Marching techniques (rides_shell) start at the rasterised outer shell
// (the base pushed out by s (1 - z0) in the shared vertex stage) and
// measure normalised depth lambda in [0, 1] below it (world depth lambda s):
// the surface there lies at depth s (1 - h), so the ray is inside the relief
// where  lambda >= 1 - h(uv(lambda)),  uv(lambda) = uv0 + lambda * dir,
//     dir = -s * J^-1 V_perp / max(cos, ASP_RELIEF_MIN_COS).
// Since h >= 0, lambda = 1 is always inside: a march over the slab always
// ends in a hit and never reports a miss (the flat slab has no exit; a curved
// base's silhouette is the rasterised shell's).
//
// Eye inside the shell (object.surface.w, set by the renderer when the eye
// lies between the relief's lowest level and its outer shell of a plane:
// eye_inside_shell in src/render/renderer.rs). The outer
// shell then faces away and the ray may never cross it, so the object is
// drawn three more times, both faces rasterised:
//   mode 1: the lowest level (the base pushed by -s z0) facing the eye. The
//     fragment is at lambda = 1; uv0 and p0 become the ray's virtual entry at
//     lambda = 0 (one slab back along the march), and the march runs from
//     the eye's own depth lambda_e = (p0 . n) / s (eye at the view origin)
//     down to 1, still always ending in a hit.
//   mode 2: the outer shell from behind (V . n < 0), the fragment at
//     lambda = 0 where the ray leaves the slab upwards; the march runs from
//     lambda_e up to 0, and a ray that meets no relief on the way is a miss
//     (discarded: the sky). The clamp mirrors: |V . n| >= 1/64.
//   mode 3: the slab's four side walls (a plane's edges, both faces), where
//     a ray leaves it sideways; the fragment is at its own depth
//     lambda_w = (s (1 - z0) - (p - o) . n) / s below the shell (o the
//     object's origin, on the base plane), uv0 and p0 the virtual entry
//     lambda_w slabs back, the march from lambda_e to lambda_w either way
//     (the clamp keeps V . n's sign), a ray meeting nothing a miss.
//   mode 4: the slab's side walls seen from outside (a plane whose
//     relief_sides are walls, eye anywhere outside the shell): the wall
//     facing the eye (its outward normal, +-P_u or +-P_v by the uv bound
//     the fragment lies on, towards V; the other side discarded). The
//     fragment is at its own depth lambda_w as in mode 3. Where the wall
//     point is below the surface at the boundary (lambda_w >= 1 - h(uv_b),
//     uv_b the fragment's boundary uv) it is the hit: asp_relief_wall
//     shades it with the wall's normal and the albedo at uv_b and writes
//     ASP_STATUS_WALL, landed uv = uv_b, at the fragment's own depth.
//     Above it the ray enters the slab over the relief and marches inward
//     from lambda_w: down to 1 (always a hit) when V . n >= 0, up to 0 (a
//     ray meeting nothing a miss) from an eye below the shell.
// Every march samples lambda(t) = mix(lambda_from, lambda_to, t), t in
// [0, 1], which is t itself outside (mode 0: 0 to 1, bit for bit as before).
// The landed point then lies nearer than the rasterised fragment, so a pixel
// depth offset (depth_greater) keeps the fragment's own depth there.
//
// Clamp. ASP_RELIEF_MIN_COS = 1/64 (the view within 0.9 degrees of grazing,
// or a back-facing interpolated normal): the denominator is clamped there,
// which bounds the tangent offset by s * sin / (1/64) <= 64 s world units,
// keeps every value finite, and marks the pixel ASP_STATUS_CLAMPED.
//
// Degenerate frames: where |det| <= 1e-6 |P_u| |P_v| (P_u and P_v nearly
// parallel; tested on the unit vectors, so the product of the lengths never
// overflows f32), P_u's tangent part is shorter than 1e-12 world units per
// uv (a vanishing P_u, e.g. a sphere's pole) or the frame is not finite
// (asp_tangent_frame), no offset is
// applied: the fragment lands on its rasterised uv, is shaded with the base
// normal n, and reports ASP_STATUS_NO_TANGENT (asp_relief_fallback).
//
// Sampling. Measurement mode reconstructs heights and albedo from four
// texelFetch at mip 0 (asp_bilinear). Hardware mode samples with textureGrad
// and the *rasterised* uv's derivatives (taken once, in uniform control
// flow), so a shifted uv never picks a wrong mip at a relief discontinuity.
//
// Shading normal at the landed uv (the shading constant):
//   ASP_RELIEF_SHADE_GRADIENT (0): the bilinear height patch's own normal,
//     n - grad F with F = s (h - z0) and grad F = s (h_u grad u + h_v grad v)
//     (the exact normal of P' on a plane; Blinn's equation 4 in J^-1 form);
//   ASP_RELIEF_SHADE_TEXEL_NORMALS (1): the derived normal map's filter
//     computed from the heights: central differences at the four texel
//     centres around uv, each a unit normal (-s h_u/|P_u|, -s h_v/|P_v|, 1),
//     x and y interpolated bilinearly, z rebuilt, in (T, B, n). This is what
//     the ground truth shades with (its normal map at its landed uv), so at a
//     matched s the image error measures where the technique lands, not a
//     different derivative filter. 12 extra texel fetches per pixel.
#ifndef ASP_RELIEF_GLSL
#define ASP_RELIEF_GLSL

#include <common/bindings.glsl>
#include <common/frame.glsl>
#include <common/varyings.glsl>
#include <common/outputs.glsl>
#include <common/surface.glsl>
#ifdef ASP_HOST_HOOK
#include <common/hook.glsl>
#endif

// The compile-time bound of every loop in the family (also the tunables' max).
#define ASP_RELIEF_MAX_STEPS 256
#define ASP_RELIEF_MIN_COS (1.0 / 64.0)

#define ASP_RELIEF_SHADE_GRADIENT 0
#define ASP_RELIEF_SHADE_TEXEL_NORMALS 1

struct AspRelief {
    // unit base normal and unit direction to the eye (view space)
    vec3 n;
    vec3 v;
    // rasterised point (view space) and its uv
    vec3 p0;
    vec2 uv0;
    // J^-1 rows for tangent vectors: uv = (dot(X, grad_u), dot(X, grad_v))
    vec3 grad_u;
    vec3 grad_v;
    // unit T, B (B = w n x T) for the texel-normal shading
    vec3 t;
    vec3 b;
    // V . n (unclamped) and V's tangent part
    float cos_v;
    vec3 v_perp;
    // false: degenerate frame (see asp_relief_fallback)
    bool ok;
    // derivatives of the rasterised uv (hardware sampling)
    vec2 duv_dx;
    vec2 duv_dy;
    // draw mode (object.surface.w) and the march's span in lambda
    int mode;
    float lambda_from;
    float lambda_to;
    // mode 4: the wall's outward unit normal (view space)
    vec3 wall_n;
};

// The draw mode: object.surface.w in the pipelines that draw the other
// modes (the renderer's inside and skirt variants define ASP_DRAW_MODES),
// the constant 0 in the outside pipeline, whose fragments then carry none
// of the inside-the-shell and wall code (llvmpipe runs both sides of a
// branch under its execution mask, even on a uniform condition).
#ifdef ASP_DRAW_MODES
#define ASP_RELIEF_MODE object.surface.w
#else
#define ASP_RELIEF_MODE 0
#endif

#define ASP_DRAW_INSIDE_BASE 1
#define ASP_DRAW_INSIDE_SHELL 2
#define ASP_DRAW_INSIDE_WALL 3
#define ASP_DRAW_OUTSIDE_WALL 4

float asp_relief_cos(AspRelief r);

vec2 asp_relief_to_uv_rows(vec3 grad_u, vec3 grad_v, vec3 x) {
    return vec2(dot(x, grad_u), dot(x, grad_v));
}

// The outward unit normal (view space) of the plane's side wall through
// the fragment: -P_u at u = u_lo, +P_u at u_hi, -P_v at v_lo, +P_v at v_hi,
// by the uv bound nearest v_uv.
vec3 asp_relief_wall_normal() {
    vec4 b = object.uv_bounds;
    vec2 span = max(b.zw - b.xy, vec2(1e-30));
    vec4 d = abs(vec4(v_uv - b.xy, b.zw - v_uv)) / vec4(span, span);
    vec3 pu = v_pu / max(asp_safe_length(v_pu), 1e-30);
    vec3 pv = v_pv / max(asp_safe_length(v_pv), 1e-30);
    float m = min(min(d.x, d.y), min(d.z, d.w));
    if (m == d.x) {
        return -pu;
    }
    if (m == d.z) {
        return pu;
    }
    return m == d.y ? -pv : pv;
}

#ifdef ASP_DEPTH_ONLY
// Towards the eye from the view-space point p, for a projection whose last
// row is (0, 0, a, b): a perspective's eye at the origin (a = -1, b = 0:
// -p) or an orthographic projection's one direction (a = 0, b = 1: +z), a
// directional light's shadow camera (src/render/host_depth.rs). The colour
// variants keep normalize(-p): their SPIR-V, and every stored image, as
// they were.
vec3 asp_view_dir(vec3 p) {
    float a = frame.proj[2][3];
    float b = frame.proj[3][3];
    return normalize(vec3(a * p.xy, a * p.z + b));
}
#endif

// Call first in main(), in uniform control flow (it takes derivatives).
AspRelief asp_relief_setup() {
    AspRelief r;
    r.duv_dx = dFdx(v_uv);
    r.duv_dy = dFdy(v_uv);
    r.n = normalize(v_normal);
#ifdef ASP_DEPTH_ONLY
    r.v = asp_view_dir(v_position);
#else
    r.v = normalize(-v_position);
#endif
    r.p0 = v_position;
    r.uv0 = v_uv;
    vec3 pu = v_pu;
    vec3 pv = v_pv;
    float det = dot(r.n, cross(pu, pv));
    bool frame_ok = asp_tangent_frame(r.n, pu, v_w, r.t, r.b);
    // |det| against |P_u| |P_v| on the unit directions: the product of the
    // lengths overflows f32 on an extreme (but valid) parameterisation.
    float lu = asp_safe_length(pu);
    float lv = asp_safe_length(pv);
    float det_unit = (lu > 0.0 && lv > 0.0) ? dot(r.n, cross(pu / lu, pv / lv)) : 0.0;
    r.ok = frame_ok && abs(det_unit) > 1e-6 && !isinf(det) && !isnan(det) && det != 0.0;
    float inv = r.ok ? 1.0 / det : 0.0;
    r.grad_u = cross(pv, r.n) * inv;
    r.grad_v = cross(r.n, pu) * inv;
    r.cos_v = dot(r.v, r.n);
    r.v_perp = r.v - r.cos_v * r.n;
    r.mode = ASP_RELIEF_MODE;
    r.lambda_from = 0.0;
    r.lambda_to = 1.0;
    r.wall_n = r.n;
    if (r.mode == ASP_DRAW_OUTSIDE_WALL) {
        r.wall_n = asp_relief_wall_normal();
        if (!(dot(r.wall_n, r.v) > 0.0)) {
            discard;
        }
    }
    if (r.mode != 0) {
        // The base and the shell keep one side each; walls both.
        if ((r.mode == ASP_DRAW_INSIDE_BASE && !gl_FrontFacing) ||
            (r.mode == ASP_DRAW_INSIDE_SHELL && gl_FrontFacing)) {
            discard;
        }
        float s = material.relief.x;
        float lambda_frag = r.mode == ASP_DRAW_INSIDE_BASE ? 1.0 : 0.0;
        bool wall = r.mode == ASP_DRAW_INSIDE_WALL || r.mode == ASP_DRAW_OUTSIDE_WALL;
        if (wall && s > 0.0) {
            vec3 origin = (object.model_view * vec4(0.0, 0.0, 0.0, 1.0)).xyz;
            // The shell offset s (1 - z0) (relief.w for the riders; the
            // skirt of a displacement technique has relief.w = 0).
            float shell = s * (1.0 - material.relief.y);
            lambda_frag = clamp((shell - dot(v_position - origin, r.n)) / s, 0.0, 1.0);
        }
        if (r.ok && lambda_frag > 0.0) {
            float c = asp_relief_cos(r);
            r.p0 = v_position + lambda_frag * s * (r.v_perp / c + r.n);
            r.uv0 = v_uv + lambda_frag * s * asp_relief_to_uv_rows(r.grad_u, r.grad_v, r.v_perp) / c;
        }
        r.lambda_to = lambda_frag;
        r.lambda_from = s > 0.0 ? clamp(dot(r.p0, r.n) / s, 0.0, 1.0) : 0.0;
        if (r.mode == ASP_DRAW_OUTSIDE_WALL) {
            // From the wall point inward: down to the lowest level, or up
            // to the shell from an eye below it.
            r.lambda_from = lambda_frag;
            r.lambda_to = r.cos_v >= 0.0 ? 1.0 : 0.0;
        }
    }
    return r;
}

// The march's normalised depth at t in [0, 1] of its span.
float asp_relief_lambda(AspRelief r, float t) {
    // The span's end exactly (lambda = 1 must test inside for any h >= 0).
    return t >= 1.0 ? r.lambda_to : mix(r.lambda_from, r.lambda_to, t);
}

// V . n as the march divides by it: at least 1/64 (from behind the shell,
// at most -1/64).
float asp_relief_cos(AspRelief r) {
    bool below = r.mode == ASP_DRAW_INSIDE_SHELL ||
                 ((r.mode == ASP_DRAW_INSIDE_WALL || r.mode == ASP_DRAW_OUTSIDE_WALL) &&
                  r.cos_v < 0.0);
    return below ? min(r.cos_v, -ASP_RELIEF_MIN_COS) : max(r.cos_v, ASP_RELIEF_MIN_COS);
}

// A march that met no relief: lambda_to is inside unless the ray leaves the
// slab upwards (mode 2), where the relief must reach the top there.
bool asp_relief_end_inside(AspRelief r, float h_end) {
    return r.lambda_to >= 1.0 || r.lambda_to >= 1.0 - h_end;
}

// uv change of a world-space tangent vector x.
vec2 asp_relief_to_uv(AspRelief r, vec3 x) {
    return asp_relief_to_uv_rows(r.grad_u, r.grad_v, x);
}

// uv change per unit of normalised depth lambda below the shell; clamped:
// the denominator clamp ASP_RELIEF_MIN_COS acted. Zero on a degenerate
// frame: its march stays on the rasterised uv (and the finish shades it as
// the fallback, asp_relief_finish).
vec2 asp_relief_march_dir(AspRelief r, out bool clamped) {
    clamped = abs(r.cos_v) < ASP_RELIEF_MIN_COS ||
              (r.mode <= ASP_DRAW_INSIDE_BASE && r.cos_v < ASP_RELIEF_MIN_COS);
    vec2 dir = -material.relief.x * asp_relief_to_uv(r, r.v_perp) / asp_relief_cos(r);
    return r.ok ? dir : vec2(0.0);
}

#ifdef ASP_UV_FRAMES
// Following the mesh's uv (ASP_UV_FRAMES: an imported mesh whose texel
// density varies from triangle to triangle, src/render/uv_frames.rs).
// The ray's travel per unit lambda is the view-space vector
// D = -s (V_perp / c + n) (c the clamped V . n); the uv travel it makes over
// the mesh is D's tangent part through the inverse Jacobian of the triangle
// under the current uv, d uv / d lambda = (D . grad u(uv), D . grad v(uv)),
// an ODE whose right side is constant over each cell of the map: it is
// integrated cell by cell, exactly inside a cell, to at most
// ASP_UV_FOLLOW_CELLS cells a call (the rest at the last cell's frame). What
// it keeps: the cells' resolution (a triangle edge is placed to the cell
// holding the cell centre's triangle, half a cell at most), the flat slab
// (depth lambda along the fragment's normal, not the interpolated normal
// under the ray: the curvature of the rounded parts), and the secant's
// linear uv between two layers. A ray that leaves its uv chart (onto the
// next face of a box) keeps the uv where it entered the chart's last cell
// from there (within a cell of the border).
#define ASP_UV_FOLLOW_CELLS 64

// uv per unit lambda over cell c (D through its frame); `last` where the
// cell holds none before the march has met its chart. Where the march has
// left its uv chart `chart` (the first cell's with a frame; -1 until then)
// `chart` becomes ASP_UV_LEFT_CHART: the mesh continues there on another
// chart, whose place in the atlas says nothing of where, and a uv off every
// triangle has no surface point.
#define ASP_UV_LEFT_CHART -2.0
vec2 asp_relief_cell_dir(AspRelief r, ivec2 c, vec2 last, inout float chart) {
    ASP_COUNT_FETCH(2);
    vec4 gu = texelFetch(uv_frames_map, ivec2(2 * c.x, c.y), 0);
    vec4 gv = texelFetch(uv_frames_map, ivec2(2 * c.x + 1, c.y), 0);
    if (chart >= 0.0 && (gu.w == 0.0 || gv.w != chart)) {
        chart = ASP_UV_LEFT_CHART;
        return last;
    }
    if (gu.w == 0.0) {
        return last;
    }
    chart = gv.w;
    mat3 rot = mat3(object.normal_view);
    vec3 d = -material.relief.x * (r.v_perp / asp_relief_cos(r) + r.n) / object.scale.x;
    return vec2(dot(d, rot * gu.xyz), dot(d, rot * gv.xyz));
}

// The uv the march reaches at lambda b from uv at lambda a, following the
// mesh's frames; `last` (in: the uv per lambda so far, the fragment's
// `dir` at first) becomes the last cell's, `chart` the march's uv chart
// (-1 at first). A degenerate frame (r.ok false) stays where it is, as the
// linear march does.
vec2 asp_relief_follow(AspRelief r, vec2 uv, float a, float b, inout vec2 last,
                       inout float chart) {
    if (!r.ok || chart == ASP_UV_LEFT_CHART) {
        return uv;
    }
    vec4 bounds = object.uv_bounds;
    ivec2 size = textureSize(uv_frames_map, 0);
    vec2 cells = vec2(float(size.x / 2), float(size.y));
    vec2 per_uv = cells / max(bounds.zw - bounds.xy, vec2(1e-30));
    float left = abs(b - a);
    float sgn = b >= a ? 1.0 : -1.0;
    vec2 entry = uv;
    for (int k = 0; k < ASP_UV_FOLLOW_CELLS; ++k) {
        if (!(left > 0.0)) {
            break;
        }
        vec2 f = (uv - bounds.xy) * per_uv;
        ivec2 c = clamp(ivec2(floor(f)), ivec2(0), ivec2(cells) - 1);
        last = asp_relief_cell_dir(r, c, last, chart);
        if (chart == ASP_UV_LEFT_CHART) {
            // Back to where the march entered its chart's last cell (its
            // side towards the chart, so on a triangle), and stay there.
            return entry;
        }
        entry = uv;
        // cells per unit of |lambda|, and the |lambda| to the cell's far
        // side along it (a thousandth of a cell past, into the next)
        vec2 v = sgn * last * per_uv;
        vec2 far = vec2(c) + step(vec2(0.0), v);
        vec2 t = vec2(abs(v.x) > 1e-30 ? (far.x - f.x) / v.x : 1e30,
                      abs(v.y) > 1e-30 ? (far.y - f.y) / v.y : 1e30);
        float reach = max(min(t.x, t.y), 0.0) + 1e-3 / max(max(abs(v.x), abs(v.y)), 1e-30);
        bool outside = any(lessThan(f, vec2(0.0))) || any(greaterThanEqual(f, cells));
        float take = outside ? left : min(left, reach);
        uv += sgn * take * last;
        left -= take;
    }
    return uv + sgn * max(left, 0.0) * last;
}
#endif

// A march that met no relief (a ray leaving the slab): discarded, the sky;
// a degenerate frame's fragment is kept for the fallback shading.
void asp_relief_miss(AspRelief r) {
    if (r.ok) {
        discard;
    }
}

// The point at normalised depth lambda below the shell along the march,
// view space (on the view ray unless the clamp acted).
vec3 asp_relief_march_point(AspRelief r, float lambda) {
    float c = asp_relief_cos(r);
    float depth = lambda * material.relief.x;
    return r.p0 - depth * (r.v_perp / c + r.n);
}

// Texels of the height map a march over the whole slab crosses.
float asp_relief_texels_crossed(vec2 dir) {
    return length(dir * vec2(material.maps.zw));
}

// Height in [0, 1] at a (shifted) uv, by the sampling mode.
// Each call counts one loop iteration (asp_iterations, analysis o_base.w).
float asp_relief_height(AspRelief r, vec2 uv) {
    asp_iterations += 1.0;
    if (ASP_HARDWARE) {
        ASP_COUNT_SAMPLE(1);
        return textureGrad(height_map, uv, r.duv_dx, r.duv_dy).r;
    }
    return asp_bilinear_red(height_map, uv, material.maps.x);
}

// As asp_albedo: the map's path only with ASP_ALBEDO_MAP.
vec3 asp_relief_albedo(AspRelief r, vec2 uv) {
#ifndef ASP_ALBEDO_MAP
    return material.brdf.albedo_ks.rgb;
#else
    if (material.maps.y == 0) {
        return material.brdf.albedo_ks.rgb;
    }
    if (ASP_HARDWARE) {
        ASP_COUNT_SAMPLE(1);
        return textureGrad(albedo_map, uv, r.duv_dx, r.duv_dy).rgb;
    }
    return asp_bilinear(albedo_map, uv, material.maps.x).rgb;
#endif
}

// The derived normal map's (x, y) at a texel from its central differences
// (h(i + 1) - h(i - 1), h(j + 1) - h(j - 1)), as the ground truth's normal map.
vec2 asp_relief_texel_normal_xy(vec2 size, float du, float dv) {
    float s = material.relief.x;
    float dhdu = du * size.x / 2.0;
    float dhdv = dv * size.y / 2.0;
    vec3 nn = normalize(vec3(-s * dhdu / asp_safe_length(v_pu), -s * dhdv / asp_safe_length(v_pv), 1.0));
    return nn.xy;
}

// The shading normal at the landed uv (mode: ASP_RELIEF_SHADE_*).
vec3 asp_relief_normal(AspRelief r, vec2 uv, int mode) {
    float s = material.relief.x;
    if (mode == ASP_RELIEF_SHADE_TEXEL_NORMALS) {
        vec2 size = vec2(textureSize(height_map, 0));
        vec2 x = uv * size - 0.5;
        vec2 f = floor(x);
        ivec2 i0 = ivec2(f);
        vec2 t = x - f;
        // The four texel normals' central differences read the 4x4 stencil
        // around the cell without its corners: 12 distinct texels. With
        // ASP_HEIGHT_GATHER (a power-of-two map addressed repeat) four
        // gathers read the stencil's four 2x2 quads (asp_gather_quad: the
        // same texels, corners unused); otherwise 12 fetches, their columns
        // and rows addressed once each (8 address calls; one fetch and two
        // address calls per difference term were 16 fetches and 32 calls
        // for the same texels and the same arithmetic).
#ifdef ASP_HEIGHT_GATHER
        // h<column><row>, columns i0 - 1 .. i0 + 2, rows j0 - 1 .. j0 + 2.
        vec4 q0 = asp_gather_quad(height_map, i0 - 1, size);
        vec4 q1 = asp_gather_quad(height_map, i0 + ivec2(1, -1), size);
        vec4 q2 = asp_gather_quad(height_map, i0 + ivec2(-1, 1), size);
        vec4 q3 = asp_gather_quad(height_map, i0 + 1, size);
        float h01 = q0.x;
        float h11 = q0.y;
        float h10 = q0.z;
        float h21 = q1.x;
        float h31 = q1.y;
        float h20 = q1.w;
        float h02 = q2.w;
        float h12 = q2.z;
        float h13 = q2.y;
        float h22 = q3.w;
        float h32 = q3.z;
        float h23 = q3.x;
#else
        ivec2 isize = textureSize(height_map, 0);
        int mode = material.maps.x;
        int cx0 = asp_address(i0.x - 1, isize.x, mode);
        int cx1 = asp_address(i0.x, isize.x, mode);
        int cx2 = asp_address(i0.x + 1, isize.x, mode);
        int cx3 = asp_address(i0.x + 2, isize.x, mode);
        int cy0 = asp_address(i0.y - 1, isize.y, mode);
        int cy1 = asp_address(i0.y, isize.y, mode);
        int cy2 = asp_address(i0.y + 1, isize.y, mode);
        int cy3 = asp_address(i0.y + 2, isize.y, mode);
        // Rows j0 and j0 + 1, every column; columns i0 and i0 + 1 of the
        // rows above and below.
        float h01 = texelFetch(height_map, ivec2(cx0, cy1), 0).r;
        float h11 = texelFetch(height_map, ivec2(cx1, cy1), 0).r;
        float h21 = texelFetch(height_map, ivec2(cx2, cy1), 0).r;
        float h31 = texelFetch(height_map, ivec2(cx3, cy1), 0).r;
        float h02 = texelFetch(height_map, ivec2(cx0, cy2), 0).r;
        float h12 = texelFetch(height_map, ivec2(cx1, cy2), 0).r;
        float h22 = texelFetch(height_map, ivec2(cx2, cy2), 0).r;
        float h32 = texelFetch(height_map, ivec2(cx3, cy2), 0).r;
        float h10 = texelFetch(height_map, ivec2(cx1, cy0), 0).r;
        float h20 = texelFetch(height_map, ivec2(cx2, cy0), 0).r;
        float h13 = texelFetch(height_map, ivec2(cx1, cy3), 0).r;
        float h23 = texelFetch(height_map, ivec2(cx2, cy3), 0).r;
        ASP_COUNT_FETCH(12);
#endif
        vec2 n00 = asp_relief_texel_normal_xy(size, h21 - h01, h12 - h10);
        vec2 n10 = asp_relief_texel_normal_xy(size, h31 - h11, h22 - h20);
        vec2 n01 = asp_relief_texel_normal_xy(size, h22 - h02, h13 - h11);
        vec2 n11 = asp_relief_texel_normal_xy(size, h32 - h12, h23 - h21);
        vec2 xy = mix(mix(n00, n10, t.x), mix(n01, n11, t.x), t.y);
        float z = sqrt(max(0.0, 1.0 - dot(xy, xy)));
        vec2 slope = xy / max(z, 1e-6);
        return normalize(slope.x * r.t + slope.y * r.b + r.n);
    }
    vec2 dh = asp_red_gradient(height_map, uv, material.maps.x);
    vec3 grad_f = s * (dh.x * r.grad_u + dh.y * r.grad_v);
    return normalize(r.n - grad_f);
}

#ifdef ASP_HOST_HOOK
// A host shading hook's surface (common/hook.glsl) at the landed uv and
// point (view space): its depth below the shell is the march's, plus the
// shell's height over the rasterised base for a technique that does not
// ride the shell (relief.w = 0: parallax, offset limiting).
void asp_relief_hook(AspRelief r, vec2 uv, vec3 point, vec3 shading_n, vec3 albedo, vec4 vis,
                     float status, float depth_offset) {
    float s = material.relief.x;
    float below = dot(r.p0 - point, r.n) + (s * (1.0 - material.relief.y) - material.relief.w);
    asp_host_shade(asp_surface(uv, v_uv, point, r.v, shading_n, r.t, r.b, r.n, albedo, vis,
                               status, below, depth_offset));
}
#endif

// Shades the landed uv and writes colour and analysis outputs. `point` is
// the landed 3D point (view space); its length is the ray distance.
//
// A degenerate frame (!r.ok) is not a separate exit before the search:
// its fragment runs the search (on the rasterised uv, asp_relief_march_dir)
// and lands here, where it takes the fallback's inputs (no offset, the base
// normal, status no-tangent; the same values asp_relief_fallback shades).
// llvmpipe runs a branch's both sides under its execution mask, and an
// early return only masks the lanes that take it: an exit of its own made
// every fragment pay a second albedo sample, shading and write.
void asp_relief_finish(AspRelief r, vec2 uv, vec3 point, float status, int shading) {
    bool ok = r.ok;
    vec2 at = ok ? uv : r.uv0;
    vec3 p = ok ? point : r.p0;
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_relief_albedo(r, at);
    vec3 shading_n = ok ? asp_relief_normal(r, at, shading) : r.n;
#ifdef ASP_HOST_HOOK
    asp_relief_hook(r, at, p, shading_n, m.albedo_ks.rgb, vec4(1.0),
                    ok ? status : ASP_STATUS_NO_TANGENT, 0.0);
#else
    vec3 c = asp_shade(m, frame.lights, p, shading_n, r.v);
    asp_write(c, at, length(p), ok ? status : ASP_STATUS_NO_TANGENT, v_uv);
#endif
}

// Degenerate frame: no offset, the base normal, status no-tangent.
void asp_relief_fallback(AspRelief r) {
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_relief_albedo(r, r.uv0);
#ifdef ASP_HOST_HOOK
    asp_relief_hook(r, r.uv0, r.p0, r.n, m.albedo_ks.rgb, vec4(1.0), ASP_STATUS_NO_TANGENT, 0.0);
#else
    vec3 c = asp_shade(m, frame.lights, r.p0, r.n, r.v);
    asp_write(c, r.uv0, length(r.p0), ASP_STATUS_NO_TANGENT, v_uv);
#endif
}


#ifdef ASP_RELIEF_EXTRAS
// ---------------------------------------------------------------------------
// The extras of the marching techniques (steep-parallax, pom, relief; a
// technique opts in by defining ASP_RELIEF_EXTRAS before the include). Each
// feature is a specialization constant whose off value (the default) folds
// its code away; the numbers are tunable slots 8..11
// (src/technique/relief_extras.rs).
//
// Self-shadowing (ASP_SHADOWS, 1 hard, 2 soft), per light. The shadow ray
// starts on the surface above (or below) the landed uv, at normalised depth
// lambda = 1 - h(uv): a march's landed depth may lie inside the relief (by
// up to a layer, and by much more on a steep wall for steep parallax), and a
// start inside would shadow the point by its own error. Toward light L,
// with cos_l = L . n and L_perp = L - cos_l n, the ray is at depth lambda - t
// after rising t (t in [0, lambda]), at
//     uv(t) = uv + t * s J^-1 L_perp / max(cos_l, ASP_RELIEF_MIN_COS),
// and the relief blocks it where it is inside by more than the bias:
// gap(t) = (lambda - t) - (1 - h(uv(t))) - ASP_RELIEF_SHADOW_BIAS > 0.
// Samples t_k = lambda k / (N + 1), k = 1..N.
//   hard: visibility 0 if any sample is blocked, else 1 (N = shadow_steps);
//   soft: the penumbra estimate over its own budget N = soft_shadow_steps:
//     visibility = 1 - clamp(max_k gap_k cos_l / t_k / softness, 0, 1),
//     the occluder's rise over the light ray per unit of distance along it
//     (world units: gap s over t s / cos_l), full shadow at
//     shadow_softness; a light whose ray clears every sample keeps 1.
// A vertical light is never blocked (gap = -t - bias: a height field does
// not overhang).
// A light below the base plane (cos_l <= 0) shines through the slab: 0.
// Each light's factor scales only its own term (asp_shade_visible), so an
// unoccluded light is never darkened; the ground truth traces the same light
// rays against the exact surface (TruthOptions::shadows).
//
// Pixel depth offset (ASP_DEPTH_OFFSET): gl_FragDepth is the clip depth of
// the landed point through frame.proj, min(max(d, gl_FragCoord.z), 1). The
// march only descends from the rasterised shell along the view ray, so the
// landed point is never nearer than the fragment: depth_greater is declared,
// and the max keeps that true where the grazing clamp bends the march off
// the ray (and for float rounding). With the option off every path writes
// gl_FragCoord.z (the shader still declares the depth output, the offset's
// arithmetic compiles out); faded and no-tangent fragments keep their
// rasterised depth.
//
// Silhouette clipping (ASP_SILHOUETTE): a landed uv outside the object's
// uv_bounds in a direction where the surface has an edge (the plane's u and
// v, the cylinder's v) is discarded. A discarded fragment writes nothing: the
// analysis targets read background there (status 0), which is its miss.
//
// Distance fade (ASP_FADE): footprint f = the height-map texels per pixel of
// the rasterised uv (the larger of |duv/dx| and |duv/dy| in texels). With F =
// fade_footprint, w = clamp((f - F) / F, 0, 1): w = 0 marches as without the
// fade; 0 < w < 1 marches and mixes the colour towards the flat shading by w;
// w = 1 (f >= 2F) skips the march: the normal-map-style shading at the
// rasterised uv (the texel-normal filter there, no offset, no shadows, the
// rasterised depth). Both fading cases report ASP_STATUS_FADED; the saved
// height samples show in asp_iterations.

layout(constant_id = 10) const int ASP_SHADOWS = 0;
layout(constant_id = 11) const bool ASP_DEPTH_OFFSET = false;
layout(constant_id = 12) const bool ASP_SILHOUETTE = false;
layout(constant_id = 13) const bool ASP_FADE = false;

#define ASP_SHADOWS_HARD 1
#define ASP_SHADOWS_SOFT 2

layout(depth_greater) out float gl_FragDepth;

// Height-map texels per pixel of the rasterised uv.
float asp_relief_footprint(AspRelief r) {
    vec2 size = vec2(material.maps.zw);
    return max(length(r.duv_dx * size), length(r.duv_dy * size));
}

// The pixel error budget (max_error_px, issue 19). A search that has
// bracketed the hit between lambda_a (outside) and lambda_b (inside) may
// land anywhere in it; the landed relief point P'(uv) then misses the true
// one by a tangential part, the bracket's uv length, and a normal part, the
// height difference, which is at most max(g_b, (lambda_b - lambda_a) - g_b)
// in units of s with g_b = lambda_b - (1 - h(uv_b)) >= 0 the gap at the inner
// end (the true hit's height lies in [1 - lambda_b, 1 - lambda_a]). Both are
// measured in screen pixels by the pixel's own footprint (the uv derivatives
// the fragment already has): on an obliquely seen base the footprint is an
// ellipse whose long axis is stretched by 1 / sin(elevation); its short
// axis (the smaller singular value of the texels-per-pixel Jacobian) is a
// pixel's size across the view at that depth, the scale of a world-space
// error. (With the long axis, asp_relief_footprint, the budget was 2x too
// loose at 30 degrees and 4x at 15 on bricks-plane; without the normal part,
// landings on the brick bevels missed by 2x the bracket.)
struct AspPixelScale {
    // screen pixels per unit of lambda along the march (tangential)
    float per_lambda;
    // screen pixels per unit of height h (s world units, along n)
    float per_height;
};

AspPixelScale asp_relief_pixel_scale(AspRelief r, vec2 dir) {
    vec2 size = vec2(material.maps.zw);
    vec2 jx = r.duv_dx * size;
    vec2 jy = r.duv_dy * size;
    float frob = dot(jx, jx) + dot(jy, jy);
    float det = abs(jx.x * jy.y - jx.y * jy.x);
    float big = sqrt(0.5 * (frob + sqrt(max(frob * frob - 4.0 * det * det, 0.0))));
    float small = max(det / max(big, 1e-30), 1e-12);
    // Texels per world unit, the mean of the two axes (J^-1's rows).
    float texels_per_world = 0.5 * (length(r.grad_u) * size.x + length(r.grad_v) * size.y);
    AspPixelScale k;
    k.per_lambda = asp_relief_texels_crossed(dir) / small;
    k.per_height = material.relief.x * texels_per_world / small;
    return k;
}

// Screen pixels by which a landing in the bracket [a, b] (lambda, or any
// parameter proportional to it with `span` lambda per unit) may miss, with
// gap g_b >= 0 (height units) at its inner end.
float asp_relief_bracket_px(AspPixelScale k, float len, float gap_b) {
    return len * k.per_lambda + k.per_height * max(gap_b, len - gap_b);
}

// 0: march as without the fade; 1: skip the march (see above).// 0: march as without the fade; 1: skip the march (see above).
float asp_relief_fade_weight(AspRelief r) {
    if (!ASP_FADE || r.mode == ASP_DRAW_OUTSIDE_WALL || !r.ok) {
        return 0.0;
    }
    float f0 = max(asp_tunable(11), 1e-6);
    return clamp((asp_relief_footprint(r) - f0) / f0, 0.0, 1.0);
}

void asp_relief_depth(vec3 point, bool offset) {
    if (ASP_DEPTH_OFFSET && offset) {
        vec4 c = frame.proj * vec4(point, 1.0);
        gl_FragDepth = min(max(c.z / c.w, gl_FragCoord.z), 1.0);
    } else {
        gl_FragDepth = gl_FragCoord.z;
    }
}

// A plane's closed block (relief_sides = "walls"): a march that lands
// outside the uv bounds left the block through a wall above the surface
// there, a miss (discarded, as the silhouette extra does).
bool asp_relief_closed() {
    return object.sides.x > 0.5 && object.surface.x == ASP_SURFACE_PLANE;
}

bool asp_relief_outside_bounds(vec2 uv) {
    vec4 b = object.uv_bounds;
    int kind = object.surface.x;
    bool clip_u = kind == ASP_SURFACE_PLANE;
    bool clip_v = kind == ASP_SURFACE_PLANE || kind == ASP_SURFACE_CYLINDER;
    return (clip_u && (uv.x < b.x || uv.x > b.z)) || (clip_v && (uv.y < b.y || uv.y > b.w));
}

// Normalised depth a shadow ray must be inside the relief to count blocked.
#define ASP_RELIEF_SHADOW_BIAS (1.0 / 1024.0)

#ifdef ASP_RELIEF_SHADOW_TRACE
// A technique with an exact search of its own (maxmip) defines
// ASP_RELIEF_SHADOW_TRACE and this function: hard shadows (shadows = 1) then
// ask it whether the relief blocks the ray from the surface at uv, depth
// lambda, rising toward the light along uv(t) = uv + t dir_l, t in
// [0, lambda], instead of sampling shadow_steps points along it.
bool asp_relief_shadow_trace(AspRelief r, vec2 uv, float lambda, vec2 dir_l);
#endif

// Visibility in [0, 1] of one light from the surface at uv, normalised depth
// lambda (see above); point: the shaded point (view space).
float asp_relief_light_visibility(AspRelief r, vec2 uv, float lambda, vec3 point, vec4 pd) {
    vec3 l;
    if (pd.w == 0.0) {
        l = normalize(pd.xyz);
    } else {
        vec3 to_light = pd.xyz - point;
        float d = length(to_light);
        if (!(d > 0.0)) {
            return 1.0;
        }
        l = to_light / d;
    }
    float cos_l = dot(l, r.n);
    if (!(cos_l > 0.0)) {
        return 0.0;
    }
    float c = max(cos_l, ASP_RELIEF_MIN_COS);
    vec2 dir_l = material.relief.x * asp_relief_to_uv(r, l - cos_l * r.n) / c;
    bool soft = ASP_SHADOWS == ASP_SHADOWS_SOFT;
#ifdef ASP_RELIEF_SHADOW_TRACE
    if (!soft) {
        return asp_relief_shadow_trace(r, uv, lambda, dir_l) ? 0.0 : 1.0;
    }
#endif
    int n = clamp(int(asp_tunable(soft ? 9 : 8)), 1, ASP_RELIEF_MAX_STEPS);
    float worst = 0.0;
    for (int k = 1; k <= ASP_RELIEF_MAX_STEPS; ++k) {
        if (k > n) {
            break;
        }
        float t = lambda * float(k) / float(n + 1);
        float gap = (lambda - t) - (1.0 - asp_relief_height(r, uv + t * dir_l)) -
                    ASP_RELIEF_SHADOW_BIAS;
        if (gap > 0.0) {
            if (!soft) {
                return 0.0;
            }
            worst = max(worst, gap * c / t);
        }
    }
    if (!soft) {
        return 1.0;
    }
    return 1.0 - clamp(worst / max(asp_tunable(10), 1e-6), 0.0, 1.0);
}

vec4 asp_relief_visibility(AspRelief r, vec2 uv, vec3 point) {
    vec4 vis = vec4(1.0);
    float lambda = 1.0 - asp_relief_height(r, uv);
    uint count = min(frame.lights.count, uint(ASP_MAX_LIGHTS));
    for (uint i = 0u; i < uint(ASP_MAX_LIGHTS); ++i) {
        if (i >= count) {
            break;
        }
        vis[i] = asp_relief_light_visibility(r, uv, lambda, point,
                                             frame.lights.lights[i].position_or_direction);
    }
    return vis;
}

// The flat (normal-map-style) colour at the rasterised uv.
vec3 asp_relief_flat_color(AspRelief r, int shading) {
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_relief_albedo(r, r.uv0);
    return asp_shade(m, frame.lights, r.p0, asp_relief_normal(r, r.uv0, shading), r.v);
}

// Fully faded (fade weight 1): no march.
void asp_relief_extras_faded(AspRelief r, int shading) {
    gl_FragDepth = gl_FragCoord.z;
#ifdef ASP_DEPTH_ONLY
    return;
#endif
#ifdef ASP_HOST_HOOK
    asp_relief_hook(r, r.uv0, r.p0, asp_relief_normal(r, r.uv0, shading),
                    asp_relief_albedo(r, r.uv0), vec4(1.0), ASP_STATUS_FADED, 0.0);
#else
    asp_write(asp_relief_flat_color(r, shading), r.uv0, length(r.p0), ASP_STATUS_FADED, v_uv);
#endif
}

void asp_relief_extras_fallback(AspRelief r) {
    gl_FragDepth = gl_FragCoord.z;
    asp_relief_fallback(r);
}

// asp_relief_finish with the extras: the march landed at normalised depth
// lambda, uv; fade_w from asp_relief_fade_weight. A degenerate frame takes
// the fallback's inputs here, as in asp_relief_finish (no silhouette
// clipping, shadows, fade or depth offset: the rasterised depth).
//
// wall (asp_relief_wall_below true: a mode-4 fragment below the surface at
// its boundary uv) takes the wall's inputs here instead, the values
// asp_relief_wall shades and writes: the boundary uv v_uv, the fragment's
// own point and depth, the wall's normal, no clipping, shadows or fade,
// status wall. A technique whose march skips its samples for such a
// fragment (pom) then pays one albedo, shading and write for it, not the
// wall's own and then the finish's under llvmpipe's execution mask (an
// early return only masks the lanes that take it).
void asp_relief_extras_finish_wall(AspRelief r, vec2 uv, float lambda, float status, int shading,
                                   float fade_w, bool wall) {
    bool ok = r.ok && !wall;
    if (ok && (ASP_SILHOUETTE || asp_relief_closed()) && asp_relief_outside_bounds(uv)) {
        discard;
    }
    vec2 at = wall ? v_uv : (ok ? uv : r.uv0);
    vec3 point = wall ? v_position : (ok ? asp_relief_march_point(r, lambda) : r.p0);
#ifdef ASP_DEPTH_ONLY
    // Depth only: the landed point's depth (the depth offset is on in
    // every depth-only variant of a marcher), no shading.
    asp_relief_depth(point, ok);
    return;
#endif
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_relief_albedo(r, at);
    vec3 shading_n = r.n;
    if (wall) {
        shading_n = r.wall_n;
    } else if (ok) {
        shading_n = asp_relief_normal(r, at, shading);
    }
    float landed = ok ? status : ASP_STATUS_NO_TANGENT;
    if (wall) {
        landed = ASP_STATUS_WALL;
    }
#ifdef ASP_HOST_HOOK
    // With a hook a partly faded fragment is its landed surface (status
    // faded): the hook has no colour to mix with the flat one.
    vec4 vis = ASP_SHADOWS != 0 && ok ? asp_relief_visibility(r, at, point) : vec4(1.0);
    asp_relief_depth(point, ok);
    bool faded = ASP_FADE && fade_w > 0.0;
    asp_relief_hook(r, at, point, shading_n, m.albedo_ks.rgb, vis,
                    ok && faded ? ASP_STATUS_FADED : landed, gl_FragDepth - gl_FragCoord.z);
    return;
#endif
    vec3 c;
    if (ASP_SHADOWS != 0 && ok) {
        vec4 vis = asp_relief_visibility(r, at, point);
        c = asp_shade_visible(m, frame.lights, point, shading_n, r.v, vis);
    } else {
        c = asp_shade(m, frame.lights, point, shading_n, r.v);
    }
    if (ASP_FADE && fade_w > 0.0) {
        c = mix(c, asp_relief_flat_color(r, shading), fade_w);
        status = ASP_STATUS_FADED;
        landed = ok ? status : landed;
    }
    asp_relief_depth(point, ok);
    asp_write(c, at, length(point), landed, v_uv);
}

void asp_relief_extras_finish(AspRelief r, vec2 uv, float lambda, float status, int shading,
                              float fade_w) {
    asp_relief_extras_finish_wall(r, uv, lambda, status, shading, fade_w, false);
}
#endif // ASP_RELIEF_EXTRAS

// Mode 4 (a wall seen from outside): true where the wall point lies below
// the surface at its boundary uv, after shading it as the wall (its own
// normal, the albedo at the boundary uv, the fragment's own depth) and
// writing ASP_STATUS_WALL with landed uv = the boundary uv; false where
// the march goes on inward (and in every other mode). Call right after
// asp_relief_setup and return when it is true.
//
// asp_relief_wall_below is its test alone (no shading, no output), for a
// technique that lands such a fragment in its one finish
// (asp_relief_extras_finish_wall).
bool asp_relief_wall_below(AspRelief r) {
    if (r.mode != ASP_DRAW_OUTSIDE_WALL) {
        return false;
    }
    // The wall's top is the exact bilinear h at the boundary in either
    // sampling mode (a geometric decision, as the truth's).
    asp_iterations += 1.0;
    return !(r.lambda_from < 1.0 - asp_bilinear_red(height_map, v_uv, material.maps.x));
}

bool asp_relief_wall(AspRelief r) {
    if (!asp_relief_wall_below(r)) {
        return false;
    }
#ifdef ASP_RELIEF_EXTRAS
    gl_FragDepth = gl_FragCoord.z;
#endif
#ifdef ASP_DEPTH_ONLY
    return true;
#endif
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_relief_albedo(r, v_uv);
#ifndef ASP_HOST_HOOK
    vec3 c = asp_shade(m, frame.lights, v_position, r.wall_n, r.v);
#endif
#ifdef ASP_HOST_HOOK
    asp_relief_hook(r, v_uv, v_position, r.wall_n, m.albedo_ks.rgb, vec4(1.0), ASP_STATUS_WALL, 0.0);
#else
    asp_write(c, v_uv, length(v_position), ASP_STATUS_WALL, v_uv);
#endif
    return true;
}

#endif // ASP_RELIEF_GLSL
