// The tangent frame and the maps, in the conventions of ARCHITECTURE.md.
#ifndef ASP_FRAME_GLSL
#define ASP_FRAME_GLSL

#include <common/bindings.glsl>
#include <common/height.glsl>

// |x| without overflow or underflow in the square: P_u and P_v are world
// units per uv, and a uv triangle squeezed to near-zero area (a plane tiled
// 1e-30 times) gives |P_u| = 2e30, whose square overflows f32, so a plain
// length() is inf and normalising by it gives a zero tangent.
float asp_safe_length(vec3 x) {
    float m = max(abs(x.x), max(abs(x.y), abs(x.z)));
    if (!(m > 0.0) || isinf(m)) {
        return m;
    }
    return m * length(x / m);
}

// Unit T along P_u, B = w (n x T); false where P_u is degenerate (shorter
// than 1e-12 world units per uv, or not finite).
bool asp_tangent_frame(vec3 n, vec3 pu, float w, out vec3 t, out vec3 b) {
    vec3 tt = pu - n * dot(n, pu);
    float len = asp_safe_length(tt);
    if (!(len > 1e-12) || isinf(len)) {
        t = vec3(1.0, 0.0, 0.0);
        b = vec3(0.0, 1.0, 0.0);
        return false;
    }
    t = tt / len;
    b = w * cross(n, t);
    return true;
}

// Linear albedo at uv: the map (decoded from sRGB by the format) or the constant.
vec3 asp_albedo(vec2 uv) {
    if (material.maps.y == 0) {
        return material.brdf.albedo_ks.rgb;
    }
    if (frame.counts.y == 1) {
        return texture(albedo_map, uv).rgb;
    }
    return asp_bilinear(albedo_map, uv, material.maps.x).rgb;
}

// Height in [0, 1] at uv, by the sampling mode.
float asp_height(vec2 uv) {
    if (frame.counts.y == 1) {
        return texture(height_map, uv).r;
    }
    return asp_bilinear(height_map, uv, material.maps.x).r;
}

#endif
