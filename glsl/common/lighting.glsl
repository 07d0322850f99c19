// The one BRDF every technique and the CPU ground truth shade with: the float
// twin of src/lighting.rs (same formula, same operation order, so the
// GPU agrees with the f64 Rust evaluation to float precision).
//
// Normalised Blinn-Phong, everything in linear radiometric units:
//   f   = albedo / pi + ks * (n_exp + 8) / (8 pi) * max(N.H, 0)^n_exp
//   L_o = ambient * albedo + sum_i f * E_i * max(N.L_i, 0)
// with H = normalize(L + V) and the specular term only where N.L > 0.
//   - N is the *shading* normal (normal map or bump-perturbed) for both N.L
//     and N.H: the geometric normal is not known to every technique, and the
//     ground truth shades with the same normal map at its landed uv.
//   - N and V are normalised here, so interpolated inputs are fine.
//   - Directional light (w = 0): xyz points from the surface *towards* the
//     light (normalised here); E = colour * intensity.
//   - Point light (w = 1): xyz is its world position;
//     E = colour * intensity / max(d^2, ASP_POINT_D_MIN^2) with
//     ASP_POINT_D_MIN = 1e-3 world units, so a light touching the surface
//     stays finite. At d = 0 exactly L is undefined and the light adds nothing.
//   - If L + V = 0 (the viewer exactly opposite the light) H is undefined and
//     the specular term is zero.
//   - n_exp must be > 0 (pow(0, n_exp) is then 0 by GLSL's rules).
// Output is linear; asp_encode_srgb applies the exact piecewise sRGB OETF
// and asp_decode_srgb the EOTF, both clamping their input to [0, 1] (as a
// UNORM store and a UNORM fetch do).
//
// Layouts (std140 and std430 agree: every member is vec4-aligned):
//   AspLight      32 bytes: position_or_direction @0, color_intensity @16
//   AspLightSet  144 bytes: lights[4] @0 (stride 32), count @128,
//                           _pad0 @132, _pad1 @136, _pad2 @140
//   AspMaterial   32 bytes: albedo_ks @0, exponent_ambient_pad @16

#ifndef ASP_LIGHTING_GLSL
#define ASP_LIGHTING_GLSL

#ifndef ASP_PI
#define ASP_PI 3.14159265358979323846
#endif

#define ASP_MAX_LIGHTS 4
#define ASP_POINT_D_MIN 1e-3

struct AspLight {
    // xyz: direction towards the light (w = 0) or world position (w = 1).
    vec4 position_or_direction;
    // rgb: linear colour; a: intensity (irradiance, or intensity for a point).
    vec4 color_intensity;
};

struct AspLightSet {
    AspLight lights[ASP_MAX_LIGHTS];
    // Lights used, from the front; larger values are clamped to ASP_MAX_LIGHTS.
    uint count;
    // Padding: std140 rounds the struct up to a multiple of 16 bytes.
    uint _pad0;
    uint _pad1;
    uint _pad2;
};

struct AspMaterial {
    // rgb: linear albedo (decode sRGB texels before use); a: ks.
    vec4 albedo_ks;
    // x: Blinn-Phong exponent n_exp (> 0); y: ambient factor;
    // zw: padding to keep the struct vec4-aligned.
    vec4 exponent_ambient_pad;
};

float asp_encode_srgb(float linear) {
    float x = clamp(linear, 0.0, 1.0);
    return x <= 0.0031308 ? 12.92 * x : 1.055 * pow(x, 1.0 / 2.4) - 0.055;
}

vec3 asp_encode_srgb(vec3 linear) {
    return vec3(asp_encode_srgb(linear.r), asp_encode_srgb(linear.g), asp_encode_srgb(linear.b));
}

float asp_decode_srgb(float encoded) {
    float x = clamp(encoded, 0.0, 1.0);
    return x <= 0.04045 ? x / 12.92 : pow((x + 0.055) / 1.055, 2.4);
}

vec3 asp_decode_srgb(vec3 encoded) {
    return vec3(asp_decode_srgb(encoded.r), asp_decode_srgb(encoded.g), asp_decode_srgb(encoded.b));
}

// Outgoing linear radiance at world point p with shading normal n towards the
// viewer direction v (from the surface to the eye), light i's contribution
// scaled by visibility[i] in [0, 1] (self-shadowing: 0 blocked, 1 unoccluded;
// the ambient term is never scaled). A factor of exactly 1 leaves the light's
// term bit for bit as asp_shade computes it, and exactly 0 adds nothing, the
// same as leaving the light out of the set.
vec3 asp_shade_visible(AspMaterial m, AspLightSet ls, vec3 p, vec3 n_in, vec3 v_in, vec4 visibility) {
    vec3 n = normalize(n_in);
    vec3 v = normalize(v_in);
    vec3 albedo = m.albedo_ks.rgb;
    float ks = m.albedo_ks.a;
    float n_exp = m.exponent_ambient_pad.x;
    float ambient = m.exponent_ambient_pad.y;
    vec3 diffuse = albedo / ASP_PI;
    float spec_norm = (n_exp + 8.0) / (8.0 * ASP_PI);
    vec3 lo = ambient * albedo;
    uint count = min(ls.count, uint(ASP_MAX_LIGHTS));
    for (uint i = 0u; i < count; ++i) {
        vec4 pd = ls.lights[i].position_or_direction;
        vec3 e = ls.lights[i].color_intensity.rgb * ls.lights[i].color_intensity.a;
        vec3 l;
        if (pd.w == 0.0) {
            l = normalize(pd.xyz);
        } else {
            vec3 to_light = pd.xyz - p;
            float d2 = dot(to_light, to_light);
            float d = sqrt(d2);
            l = d > 0.0 ? to_light / d : vec3(0.0);
            e = e / max(d2, ASP_POINT_D_MIN * ASP_POINT_D_MIN);
        }
        float n_dot_l = dot(n, l);
        if (n_dot_l <= 0.0) {
            continue;
        }
        vec3 h_sum = l + v;
        float h_len = length(h_sum);
        float n_dot_h = h_len > 0.0 ? max(dot(n, h_sum / h_len), 0.0) : 0.0;
        float spec = ks * spec_norm * pow(n_dot_h, n_exp);
        vec3 f = diffuse + vec3(spec);
        lo += f * e * n_dot_l * clamp(visibility[i], 0.0, 1.0);
    }
    return lo;
}

// Outgoing linear radiance at world point p with shading normal n towards the
// viewer direction v (from the surface to the eye); every light unoccluded.
vec3 asp_shade(AspMaterial m, AspLightSet ls, vec3 p, vec3 n_in, vec3 v_in) {
    return asp_shade_visible(m, ls, p, n_in, v_in, vec4(1.0));
}

#endif
