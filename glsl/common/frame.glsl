// The tangent frame and the maps, in the conventions of ARCHITECTURE.md.
#ifndef ASP_FRAME_GLSL
#define ASP_FRAME_GLSL

#include <common/bindings.glsl>
#include <common/height.glsl>
#include <common/tangent.glsl>

// Linear albedo at uv: the map (decoded from sRGB by the format) or the constant.
// Without an albedo map (no ASP_ALBEDO_MAP, bindings.glsl) the map's path
// is not compiled: under llvmpipe's mask it ran for every fragment.
vec3 asp_albedo(vec2 uv) {
#ifndef ASP_ALBEDO_MAP
    return material.brdf.albedo_ks.rgb;
#else
    if (material.maps.y == 0) {
        return material.brdf.albedo_ks.rgb;
    }
    if (ASP_HARDWARE) {
        ASP_COUNT_SAMPLE(1);
        return texture(albedo_map, uv).rgb;
    }
    return asp_bilinear(albedo_map, uv, material.maps.x).rgb;
#endif
}

// Height in [0, 1] at uv, by the sampling mode.
float asp_height(vec2 uv) {
    if (ASP_HARDWARE) {
        ASP_COUNT_SAMPLE(1);
        return texture(height_map, uv).r;
    }
    return asp_bilinear(height_map, uv, material.maps.x).r;
}

#endif
