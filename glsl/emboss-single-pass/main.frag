#version 450
// Emboss bump mapping in one fragment stage, in either mode of `emboss`.
// survey-8bit: each pass's term quantised to UNORM8 as the attachment
// stores it, and each blend done in the blender's 8-bit arithmetic
// (products rounded to the nearest 1/255, sums saturated), so the result
// matches the multi-pass `emboss` pixel for pixel. float: the same sums and
// products in f32, with the clamp at 0 and the ambient term after, where
// `emboss` blends in RGBA16F.
#include <common/emboss.glsl>
#include <common/outputs.glsl>

float q8(float x) {
    return round(clamp(x, 0.0, 1.0) * 255.0);
}

vec3 q8(vec3 x) {
    return round(clamp(x, 0.0, 1.0) * 255.0);
}

void main() {
    vec3 c;
    if (asp_emboss_survey_8bit()) {
        float a = q8(asp_emboss_height_term());
        float d = min(a + q8(asp_emboss_shifted_term()), 255.0);
        vec3 r = min(2.0 * round(q8(asp_emboss_diffuse_term()) * d / 255.0), vec3(255.0));
        if (asp_emboss_colored_pass()) {
            r = round(r * q8(asp_emboss_color_term()) / 255.0);
        }
        c = r / 255.0;
    } else {
        float d = max(asp_emboss_height_term() + asp_emboss_shifted_term(), 0.0);
        c = 2.0 * d * asp_emboss_diffuse_term();
        if (asp_emboss_colored_pass()) {
            c *= asp_emboss_color_term();
        }
        c += asp_emboss_ambient_term();
    }
    asp_write(c, v_uv, length(v_position), ASP_STATUS_HIT, v_uv);
}
