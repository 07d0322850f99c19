// The tangent frame convention of ARCHITECTURE.md: T along P_u, B = w (n x T).
#ifndef ASP_TANGENT_GLSL
#define ASP_TANGENT_GLSL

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

#endif
