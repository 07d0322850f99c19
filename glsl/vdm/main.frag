#version 450
// View-dependent displacement mapping (Wang et al. 2003) over the table of
// src/surface/vdm (layout: src/surface/vdm/layout.rs; uniforms:
// material.vdm_*, src/render/vdm.rs). The fragment lies on the reference
// surface (the relief's outer shell, rides_shell); the view ray -V goes into
// the table's texel space with the uv Jacobian:
//     x = W_t (X . grad u),  y = H_t (X . grad v),  z = (X . n) / w_t
// (W_t x H_t the table's grid, w_t the world size of its texel), so a
// straight ray stays straight and the plane's table is exact under any
// texel footprint. theta = acos(-z / |X|), phi = atan(y, x).
//
// Curvature along the view: the second fundamental form II(v, v) of the
// unit tangent-plane view direction v = aT + bB from the interpolated shape
// operator (k_TT, k_TB, k_BB) = v_shape: a^2 k_TT + 2ab k_TB + b^2 k_BB,
// equal to the survey's equation (6) by Euler's theorem and free of the sign
// of interpolated principal directions (src/technique/vdm.rs tests both);
// the mean curvature where 1 - (V.n)^2 < 1e-6. In table texel units along
// the view c = kappa / (w_t alpha^2), alpha = table texels per world unit
// along v (kappa w_t on square texels). CURVATURE = false forces c = 0.
//
// Lookup: d(x, y, theta, phi, c) = sum_g dot(weights_g(x, y), eigen_g(phi,
// theta, c)), weights bilinear over the table's texel centres (addressed as
// the height map), eigen-functions bilinear over the (phi, theta) samples
// (phi repeats, theta clamps) and linear between the two curvature layers
// around c; the max-view angle likewise. theta >= theta_max: the ray leaves
// the shell without meeting the relief, a miss: discarded (the silhouette;
// background status in the analysis target). c <= 0 always hits (the
// table's definition). d is clamped to [0, the ray's reach of the slab's
// bottom] (and the convex chord). A hit lands on uv0 + sigma(d) (cos phi,
// sin phi) / (W_t, H_t), sigma the arc length of the table's circle model
// (d sin theta on a plane); the landed point is p0 - V d / |X|.
//
// Grazing: V.n below ASP_RELIEF_MIN_COS = 1/64 is raised to it (status
// clamped), the marching family's clamp: the offset stays below 64 s.
// Degenerate frames: the family's fallback (no offset, status no-tangent).
//
// Shadows (constant 10): per light, the light ray through the landed point
// meets the reference surface at uv_e (planar: the point's table depth d cos
// theta climbed along L); a second lookup from uv_e toward -L (its own
// curvature) that hits more than b (1 + 0.1 t) table texels before the
// point (t the table distance to it, b = shadow_bias, slot 0: the
// reconstruction error grows with the distance) blocks the light. A light below the base (L.n <= 0) gives 0.
// Depth offset (constant 11): as the marching family (common/relief.glsl).
#define ASP_RELIEF_EXTRAS
#include <common/relief.glsl>

layout(constant_id = 0) const int SHADING = ASP_RELIEF_SHADE_TEXEL_NORMALS;
layout(constant_id = 1) const bool CURVATURE = true;

layout(set = 1, binding = 4) uniform sampler2DArray vdm_d_weights;
layout(set = 1, binding = 5) uniform sampler2DArray vdm_d_eigen;
layout(set = 1, binding = 6) uniform sampler2DArray vdm_mvm_weights;
layout(set = 1, binding = 7) uniform sampler2DArray vdm_mvm_eigen;

#define ASP_VDM_PI 3.14159265358979
#define ASP_VDM_MAX_GROUPS 4

// A direction in the table's space.
struct AspVdmDir {
    float theta;
    float phi;
    // curvature along it, table texel units
    float c;
    // table units per world unit along the world direction
    float scale;
};

vec2 asp_vdm_grid() {
    return vec2(material.vdm_size.xy);
}

// The table coordinates of a world (view-space) vector.
vec3 asp_vdm_table_vec(AspRelief r, vec3 x) {
    vec2 uv = asp_relief_to_uv(r, x - dot(x, r.n) * r.n);
    return vec3(uv * asp_vdm_grid(), dot(x, r.n) / material.vdm_scale.y);
}

// Curvature (table texel units) along the unit tangent direction t of
// world direction dir; normal_view: use the mean curvature.
float asp_vdm_curvature(AspRelief r, vec3 t, bool normal_view) {
    if (!CURVATURE) {
        return 0.0;
    }
    vec3 k = v_shape;
    float kappa;
    float alpha2;
    if (normal_view) {
        kappa = 0.5 * (k.x + k.z);
        vec2 at = asp_vdm_table_vec(r, r.t).xy;
        vec2 ab = asp_vdm_table_vec(r, r.b).xy;
        alpha2 = 0.5 * (dot(at, at) + dot(ab, ab));
    } else {
        float a = dot(t, r.t);
        float b = dot(t, r.b);
        kappa = a * a * k.x + 2.0 * a * b * k.y + b * b * k.z;
        vec2 at = asp_vdm_table_vec(r, t).xy;
        alpha2 = dot(at, at);
    }
    if (!(alpha2 > 0.0)) {
        return 0.0;
    }
    float c = kappa / (material.vdm_scale.y * alpha2);
    return (isnan(c) || isinf(c)) ? 0.0 : c;
}

// The direction of a ray travelling along world unit vector dir (into the
// relief: dir . n < 0), with the curvature along its tangent part.
AspVdmDir asp_vdm_dir(AspRelief r, vec3 dir) {
    AspVdmDir o;
    vec3 x = asp_vdm_table_vec(r, dir);
    float len = length(x);
    o.scale = len;
    o.theta = acos(clamp(-x.z / len, -1.0, 1.0));
    float phi = atan(x.y, x.x);
    o.phi = phi < 0.0 ? phi + 2.0 * ASP_VDM_PI : phi;
    float dn = dot(dir, r.n);
    vec3 tangent = dir - dn * r.n;
    bool normal_view = 1.0 - dn * dn < 1e-6;
    o.c = asp_vdm_curvature(r, normal_view ? vec3(0.0) : normalize(tangent), normal_view);
    return o;
}

// The two curvature layers around c and the weight of the second
// (CurvatureRange::locate).
void asp_vdm_locate(float c, out int c0, out int c1, out float fc) {
    int count = material.vdm_layers.x;
    float step = material.vdm_scale.x;
    if (count <= 1 || !(step > 0.0)) {
        c0 = 0;
        c1 = 0;
        fc = 0.0;
        return;
    }
    float x = clamp(c / step + float(material.vdm_layers.y), 0.0, float(count - 1));
    c0 = min(int(floor(x)), count - 2);
    c1 = c0 + 1;
    fc = x - float(c0);
}

// Bilinear weights of group g at table texel position p (texel centres at
// integers), addressed as the height map.
vec4 asp_vdm_weights(sampler2DArray tex, vec2 p, int g) {
    ivec2 size = material.vdm_size.xy;
    int mode = material.maps.x;
    vec2 f = floor(p);
    vec2 t = p - f;
    ivec2 i0 = ivec2(f);
    int x0 = asp_address(i0.x, size.x, mode);
    int x1 = asp_address(i0.x + 1, size.x, mode);
    int y0 = asp_address(i0.y, size.y, mode);
    int y1 = asp_address(i0.y + 1, size.y, mode);
    vec4 a = texelFetch(tex, ivec3(x0, y0, g), 0);
    vec4 b = texelFetch(tex, ivec3(x1, y0, g), 0);
    vec4 c = texelFetch(tex, ivec3(x0, y1, g), 0);
    vec4 d = texelFetch(tex, ivec3(x1, y1, g), 0);
    ASP_COUNT_FETCH(4);
    return mix(mix(a, b, t.x), mix(c, d, t.x), t.y);
}

// Bilinear eigen-functions of layer `layer` at (phi, theta) sample
// coordinates (phi repeats over nphi, theta clamps over rows).
vec4 asp_vdm_eigen(sampler2DArray tex, float phi, float theta, int rows, int layer) {
    int nphi = material.vdm_size.w;
    float u = phi / (2.0 * ASP_VDM_PI) * float(nphi) - 0.5;
    float v = clamp(theta / (0.5 * ASP_VDM_PI) * float(rows) - 0.5, 0.0, float(rows - 1));
    float fu = floor(u);
    float tu = u - fu;
    int j0 = asp_wrap(int(fu), nphi);
    int j1 = asp_wrap(int(fu) + 1, nphi);
    int i0 = min(int(floor(v)), rows - 1);
    int i1 = min(i0 + 1, rows - 1);
    float tv = v - float(i0);
    vec4 a = texelFetch(tex, ivec3(j0, i0, layer), 0);
    vec4 b = texelFetch(tex, ivec3(j1, i0, layer), 0);
    vec4 c = texelFetch(tex, ivec3(j0, i1, layer), 0);
    vec4 d = texelFetch(tex, ivec3(j1, i1, layer), 0);
    ASP_COUNT_FETCH(4);
    return mix(mix(a, b, tu), mix(c, d, tu), tv);
}

// One reconstruction (depth or max-view angle) at table position p.
float asp_vdm_reconstruct(sampler2DArray weights, sampler2DArray eigen, int groups, int rows,
                          vec2 p, AspVdmDir dir) {
    int c0;
    int c1;
    float fc;
    asp_vdm_locate(dir.c, c0, c1, fc);
    float sum = 0.0;
    for (int g = 0; g < ASP_VDM_MAX_GROUPS; ++g) {
        if (g >= groups) {
            break;
        }
        vec4 e = asp_vdm_eigen(eigen, dir.phi, dir.theta, rows, c0 * groups + g);
        if (fc > 0.0) {
            e = mix(e, asp_vdm_eigen(eigen, dir.phi, dir.theta, rows, c1 * groups + g), fc);
        }
        sum += dot(asp_vdm_weights(weights, p, g), e);
    }
    return sum;
}

// The ray parameter (table units) where a ray at polar angle theta over a
// reference circle of curvature c reaches depth D: the reach of the slab's
// bottom; the convex chord 2 cos(theta) / c where it leaves first.
float asp_vdm_reach(float theta, float c, float depth) {
    float ct = cos(theta);
    float chord = c > 0.0 ? 2.0 * ct / c : 1e30;
    float k = 2.0 * depth - c * depth * depth;
    float disc = ct * ct - c * k;
    if (disc < 0.0) {
        return chord;
    }
    float den = ct + sqrt(disc);
    return den > 0.0 ? min(k / den, chord) : chord;
}

// Arc length on the reference circle below the ray point at t.
float asp_vdm_sigma(float t, float theta, float c) {
    float st = sin(theta);
    if (abs(c * t) < 1e-6) {
        return t * st;
    }
    return atan(c * t * st, 1.0 - c * t * cos(theta)) / c;
}

// The table's distance from table position p along dir to the relief, or a
// negative number for a miss.
float asp_vdm_lookup(vec2 p, AspVdmDir dir) {
    asp_iterations += 1.0;
    if (dir.c > 0.0) {
        float theta_max = asp_vdm_reconstruct(vdm_mvm_weights, vdm_mvm_eigen,
                                              material.vdm_layers.w, 1, p, dir);
        if (!(dir.theta < theta_max)) {
            return -1.0;
        }
    }
    float d = asp_vdm_reconstruct(vdm_d_weights, vdm_d_eigen, material.vdm_layers.z,
                                  material.vdm_size.z, p, dir);
    float dmax = asp_vdm_reach(dir.theta, dir.c, material.vdm_scale.z);
    return clamp(d, 0.0, dmax);
}

// Visibility of one light from the landed point (uv, table depth below the
// reference surface `depth`); see the header.
float asp_vdm_light_visibility(AspRelief r, vec2 uv, float depth, vec3 point, vec4 pd) {
    vec3 l;
    if (pd.w == 0.0) {
        l = normalize(pd.xyz);
    } else {
        vec3 to_light = pd.xyz - point;
        float dl = length(to_light);
        if (!(dl > 0.0)) {
            return 1.0;
        }
        l = to_light / dl;
    }
    float cos_l = dot(l, r.n);
    if (!(cos_l > 0.0)) {
        return 0.0;
    }
    if (cos_l < ASP_RELIEF_MIN_COS) {
        vec3 lt = l - cos_l * r.n;
        float sl = length(lt);
        l = sl > 0.0 ? lt / sl * sqrt(1.0 - ASP_RELIEF_MIN_COS * ASP_RELIEF_MIN_COS) +
                           ASP_RELIEF_MIN_COS * r.n
                     : r.n;
    }
    vec3 x = asp_vdm_table_vec(r, l);
    if (!(x.z > 0.0)) {
        return 1.0;
    }
    float tau = depth / x.z;
    vec2 entry = uv * asp_vdm_grid() - 0.5 + tau * x.xy;
    float to_point = tau * length(x);
    AspVdmDir dir = asp_vdm_dir(r, -l);
    float d = asp_vdm_lookup(entry, dir);
    float bias = max(asp_tunable(0), 0.0) * (1.0 + 0.1 * to_point);
    return (d >= 0.0 && d < to_point - bias) ? 0.0 : 1.0;
}

void main() {
    AspRelief r = asp_relief_setup();
    if (asp_relief_wall(r)) {
        return;
    }
    if (r.mode == ASP_DRAW_OUTSIDE_WALL) {
        // No march from a wall: only its own hits.
        discard;
    }
    if (!r.ok) {
        asp_relief_extras_fallback(r);
        return;
    }
    bool clamped = r.cos_v < ASP_RELIEF_MIN_COS;
    vec3 ray = -r.v;
    if (clamped) {
        float sl = length(r.v_perp);
        vec3 vt = sl > 0.0 ? r.v_perp / sl : r.t;
        ray = -(vt * sqrt(1.0 - ASP_RELIEF_MIN_COS * ASP_RELIEF_MIN_COS) +
                ASP_RELIEF_MIN_COS * r.n);
    }
    AspVdmDir dir = asp_vdm_dir(r, ray);
    vec2 p = r.uv0 * asp_vdm_grid() - 0.5;
    float d = asp_vdm_lookup(p, dir);
    if (d < 0.0) {
        discard;
    }
    float sigma = asp_vdm_sigma(d, dir.theta, dir.c);
    vec2 uv = r.uv0 + sigma * vec2(cos(dir.phi), sin(dir.phi)) / asp_vdm_grid();
    if (asp_relief_closed() && asp_relief_outside_bounds(uv)) {
        discard;
    }
    vec3 point = r.p0 + ray * (d / dir.scale);
#ifdef ASP_DEPTH_ONLY
    asp_relief_depth(point, true);
    return;
#endif
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = asp_relief_albedo(r, uv);
    vec3 shading_n = asp_relief_normal(r, uv, SHADING);
    vec3 c;
#ifdef ASP_HOST_HOOK
    vec4 hook_vis = vec4(1.0);
#endif
    if (ASP_SHADOWS != 0) {
        float depth = d * cos(dir.theta);
        vec4 vis = vec4(1.0);
        uint count = min(frame.lights.count, uint(ASP_MAX_LIGHTS));
        for (uint i = 0u; i < uint(ASP_MAX_LIGHTS); ++i) {
            if (i >= count) {
                break;
            }
            vis[i] = asp_vdm_light_visibility(r, uv, depth, point,
                                              frame.lights.lights[i].position_or_direction);
        }
        c = asp_shade_visible(m, frame.lights, point, shading_n, r.v, vis);
#ifdef ASP_HOST_HOOK
        hook_vis = vis;
#endif
    } else {
        c = asp_shade(m, frame.lights, point, shading_n, r.v);
    }
    asp_relief_depth(point, true);
#ifdef ASP_HOST_HOOK
    asp_relief_hook(r, uv, point, shading_n, m.albedo_ks.rgb, hook_vis,
                    clamped ? ASP_STATUS_CLAMPED : ASP_STATUS_HIT, gl_FragDepth - gl_FragCoord.z);
#else
    asp_write(c, uv, length(point), clamped ? ASP_STATUS_CLAMPED : ASP_STATUS_HIT, v_uv);
#endif
}
