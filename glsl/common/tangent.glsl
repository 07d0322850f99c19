// The tangent frame convention of ARCHITECTURE.md: T along P_u, B = w (n x T).
#ifndef ASP_TANGENT_GLSL
#define ASP_TANGENT_GLSL

// Unit T along P_u, B = w (n x T); false where P_u is degenerate.
bool asp_tangent_frame(vec3 n, vec3 pu, float w, out vec3 t, out vec3 b) {
    vec3 tt = pu - n * dot(n, pu);
    float len = length(tt);
    if (!(len > 1e-12)) {
        t = vec3(1.0, 0.0, 0.0);
        b = vec3(0.0, 1.0, 0.0);
        return false;
    }
    t = tt / len;
    b = w * cross(n, t);
    return true;
}

#endif
