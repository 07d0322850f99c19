// Emboss bump mapping's terms, shared by `emboss` (one term per pass, summed
// and multiplied by the fixed-function blender into a linear accumulation
// target: RGBA16F in mode `float`, RGBA8 UNORM in mode `survey-8bit`) and
// `emboss-single-pass` (the same terms, and in `survey-8bit` the blender's
// 8-bit arithmetic, in one shader). See src/technique/emboss.rs.
//
// v_gouraud carries the first light's direction in the vertex's tangent
// frame (T, B, n), unit in 3D, computed per vertex and interpolated: its xy
// is the shift direction in uv (T along +u, B along +v) and shrinks to 0
// with the light overhead.
#ifndef ASP_EMBOSS_GLSL
#define ASP_EMBOSS_GLSL

#include <common/bindings.glsl>
#include <common/frame.glsl>
#include <common/varyings.glsl>

// The constant pass 2 adds, on the UNORM8 grid, so that with H' = H the two
// quantised terms sum to exactly 128 (the flat result, whatever the height).
#define ASP_EMBOSS_HALF (128.0 / 255.0)

float asp_emboss_shift_texels() {
    return asp_tunable(0);
}

bool asp_emboss_colored_light_forced() {
    return asp_tunable(1) != 0.0;
}

// Tunable `mode`: 0 float (the default), 1 survey-8bit.
bool asp_emboss_survey_8bit() {
    return asp_tunable(2) == 1.0;
}

// The first light's direction towards the light at view-space point p, in
// the tangent frame of (n, pu, w); straight up (no shift) without a light.
vec3 asp_emboss_light_tangent(vec3 p, vec3 n, vec3 pu, float w) {
    if (frame.lights.count == 0u) {
        return vec3(0.0, 0.0, 1.0);
    }
    vec4 pd = frame.lights.lights[0].position_or_direction;
    vec3 l = pd.w == 0.0 ? pd.xyz : pd.xyz - p;
    float len = length(l);
    l = len > 0.0 ? l / len : n;
    vec3 t;
    vec3 b;
    asp_tangent_frame(n, pu, w, t, b);
    return vec3(dot(l, t), dot(l, b), dot(l, n));
}

#ifndef ASP_VERTEX_STAGE
// g = s / t with t the texel's world size (geometric mean of |P_u| / W and
// |P_v| / H). survey-8bit clamps it to [0, 1]: pass 2's term
// 128/255 - g/2 H' must stay >= 0 for H' = 1 in a UNORM target. float
// keeps it (RGBA16F holds any sign and size).
float asp_emboss_gain() {
    vec2 size = vec2(material.maps.zw);
    float t = sqrt((asp_safe_length(v_pu) / size.x) * (asp_safe_length(v_pv) / size.y));
    float g = t > 0.0 ? material.relief.x / t : 0.0;
    // A degenerate frame (t 0 or g not finite) shows no relief.
    g = isinf(g) || isnan(g) ? 0.0 : max(g, 0.0);
    return asp_emboss_survey_8bit() ? min(g, 1.0) : g;
}

// The height term's offset: 0 in survey-8bit (the survey's g/2 H); 1/2 in
// float, centring both terms on 0 so that their magnitudes, and RGBA16F's
// rounding of them before they cancel, stay at g/4 (the sum is the same).
float asp_emboss_centre() {
    return asp_emboss_survey_8bit() ? 0.0 : 0.5;
}

// Pass 1: the height term.
float asp_emboss_height_term() {
    return 0.5 * asp_emboss_gain() * (asp_height(v_uv) - asp_emboss_centre());
}

// Pass 2: the inverted height at uv shifted by shift_texels * L_t.xy / size,
// around 128/255 in survey-8bit (the flat result on the UNORM8 grid), 1/2 in
// float.
float asp_emboss_shifted_term() {
    vec2 size = vec2(material.maps.zw);
    vec2 uv = v_uv + asp_emboss_shift_texels() * v_gouraud.xy / size;
    float half_ = asp_emboss_survey_8bit() ? ASP_EMBOSS_HALF : 0.5;
    return half_ - 0.5 * asp_emboss_gain() * (asp_height(uv) - asp_emboss_centre());
}

// The first light's colour (rgb) and its largest component (a).
vec4 asp_emboss_light_color() {
    if (frame.lights.count == 0u) {
        return vec4(0.0);
    }
    vec3 c = frame.lights.lights[0].color_intensity.rgb;
    return vec4(c, max(c.r, max(c.g, c.b)));
}

// Pass 3 (float's pass 4): base colour times the base surface's diffuse
// term, Lambert with the first light (its colour's largest component folds
// into the intensity, so a grey light needs no colour pass), plus the
// ambient term in survey-8bit only: float adds it after the emboss factor
// (asp_emboss_ambient_term), as every other technique's lighting does.
vec3 asp_emboss_diffuse_term() {
    vec3 albedo = asp_albedo(v_uv);
    float ambient = asp_emboss_survey_8bit() ? material.brdf.exponent_ambient_pad.y : 0.0;
    float e = 0.0;
    float n_dot_l = 0.0;
    if (frame.lights.count > 0u) {
        vec4 pd = frame.lights.lights[0].position_or_direction;
        e = frame.lights.lights[0].color_intensity.a * asp_emboss_light_color().a;
        vec3 n = normalize(v_normal);
        vec3 l;
        if (pd.w == 0.0) {
            l = normalize(pd.xyz);
        } else {
            vec3 to_light = pd.xyz - v_position;
            float d2 = dot(to_light, to_light);
            float d = sqrt(d2);
            l = d > 0.0 ? to_light / d : vec3(0.0);
            e = e / max(d2, ASP_POINT_D_MIN * ASP_POINT_D_MIN);
        }
        n_dot_l = max(dot(n, l), 0.0);
    }
    return albedo * (ambient + e * n_dot_l / ASP_PI);
}

// float's last pass: the ambient term, albedo * ambient.
vec3 asp_emboss_ambient_term() {
    return asp_albedo(v_uv) * material.brdf.exponent_ambient_pad.y;
}

// Pass 4: the light colour over its largest component.
vec3 asp_emboss_color_term() {
    vec4 c = asp_emboss_light_color();
    return c.a > 0.0 ? c.rgb / c.a : vec3(0.0);
}

// Whether the fourth pass runs: the first light is not grey, or forced.
bool asp_emboss_colored_pass() {
    vec3 c = asp_emboss_light_color().rgb;
    bool grey = c.r == c.g && c.g == c.b;
    return frame.lights.count > 0u && (!grey || asp_emboss_colored_light_forced());
}
#endif

#endif
