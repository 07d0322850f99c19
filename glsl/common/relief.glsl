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
};

// Call first in main(), in uniform control flow (it takes derivatives).
AspRelief asp_relief_setup() {
    AspRelief r;
    r.duv_dx = dFdx(v_uv);
    r.duv_dy = dFdy(v_uv);
    r.n = normalize(v_normal);
    r.v = normalize(-v_position);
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
    return r;
}

// uv change of a world-space tangent vector x.
vec2 asp_relief_to_uv(AspRelief r, vec3 x) {
    return vec2(dot(x, r.grad_u), dot(x, r.grad_v));
}

// uv change per unit of normalised depth lambda below the shell; clamped:
// the denominator clamp ASP_RELIEF_MIN_COS acted.
vec2 asp_relief_march_dir(AspRelief r, out bool clamped) {
    clamped = r.cos_v < ASP_RELIEF_MIN_COS;
    float c = max(r.cos_v, ASP_RELIEF_MIN_COS);
    return -material.relief.x * asp_relief_to_uv(r, r.v_perp) / c;
}

// The point at normalised depth lambda below the shell along the march,
// view space (on the view ray unless the clamp acted).
vec3 asp_relief_march_point(AspRelief r, float lambda) {
    float c = max(r.cos_v, ASP_RELIEF_MIN_COS);
    float depth = lambda * material.relief.x;
    return r.p0 - depth * (r.v_perp / c + r.n);
}

// Texels of the height map a march over the whole slab crosses.
float asp_relief_texels_crossed(vec2 dir) {
    return length(dir * vec2(material.maps.zw));
}

// Height in [0, 1] at a (shifted) uv, by the sampling mode.
float asp_relief_height(AspRelief r, vec2 uv) {
    if (frame.counts.y == 1) {
        return textureGrad(height_map, uv, r.duv_dx, r.duv_dy).r;
    }
    return asp_bilinear(height_map, uv, material.maps.x).r;
}

vec3 asp_relief_albedo(AspRelief r, vec2 uv) {
    if (material.maps.y == 0) {
        return material.brdf.albedo_ks.rgb;
    }
    if (frame.counts.y == 1) {
        return textureGrad(albedo_map, uv, r.duv_dx, r.duv_dy).rgb;
    }
    return asp_bilinear(albedo_map, uv, material.maps.x).rgb;
}

float asp_relief_texel(ivec2 ij) {
    ivec2 size = textureSize(height_map, 0);
    int mode = material.maps.x;
    return texelFetch(height_map,
                      ivec2(asp_address(ij.x, size.x, mode), asp_address(ij.y, size.y, mode)), 0)
        .r;
}

// The derived normal map's (x, y) at texel (i, j): central differences.
vec2 asp_relief_texel_normal_xy(AspRelief r, ivec2 ij) {
    vec2 size = vec2(textureSize(height_map, 0));
    float s = material.relief.x;
    float dhdu = (asp_relief_texel(ij + ivec2(1, 0)) - asp_relief_texel(ij - ivec2(1, 0))) * size.x / 2.0;
    float dhdv = (asp_relief_texel(ij + ivec2(0, 1)) - asp_relief_texel(ij - ivec2(0, 1))) * size.y / 2.0;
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
        vec2 n00 = asp_relief_texel_normal_xy(r, i0);
        vec2 n10 = asp_relief_texel_normal_xy(r, i0 + ivec2(1, 0));
        vec2 n01 = asp_relief_texel_normal_xy(r, i0 + ivec2(0, 1));
        vec2 n11 = asp_relief_texel_normal_xy(r, i0 + ivec2(1, 1));
        vec2 xy = mix(mix(n00, n10, t.x), mix(n01, n11, t.x), t.y);
        float z = sqrt(max(0.0, 1.0 - dot(xy, xy)));
        vec2 slope = xy / max(z, 1e-6);
        return normalize(slope.x * r.t + slope.y * r.b + r.n);
    }
    vec2 dh = asp_height_gradient(height_map, uv, material.maps.x);
    vec3 grad_f = s * (dh.x * r.grad_u + dh.y * r.grad_v);
    return normalize(r.n - grad_f);
}

// Shades the landed uv and writes colour and analysis outputs. `point` is
// the landed 3D point (view space); its length is the ray distance.
void asp_relief_finish(AspRelief r, vec2 uv, vec3 point, float status, int shading) {
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_relief_albedo(r, uv);
    vec3 shading_n = asp_relief_normal(r, uv, shading);
    vec3 c = asp_shade(m, frame.lights, point, shading_n, r.v);
    asp_write(c, uv, length(point), status, v_uv);
}

// Degenerate frame: no offset, the base normal, status no-tangent.
void asp_relief_fallback(AspRelief r) {
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_relief_albedo(r, r.uv0);
    vec3 c = asp_shade(m, frame.lights, r.p0, r.n, r.v);
    asp_write(c, r.uv0, length(r.p0), ASP_STATUS_NO_TANGENT, v_uv);
}

#endif // ASP_RELIEF_GLSL
