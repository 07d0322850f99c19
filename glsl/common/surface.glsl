// Analytic base surfaces P(u, v): the float twin of src/scene/surface.rs.
//
// Same formulas in the same order as BaseSurface::eval, so the GPU agrees with
// the f64 Rust evaluation to float precision. Conventions (see the Rust module
// docs): object space right-handed, y-up; pu, pv unnormalised dP/du, dP/dv in
// world units per uv; T = normalize(pu), B = w * cross(n, T) points along +v;
// n unit and outward; shape = (k_TT, k_TB, k_BB), the second fundamental form
// in the (T, B) basis, positive for convex. At the sphere's poles (v = 0 or 1)
// pu vanishes and T is undefined: use the mesh's baked limit frame there.
//
// Parameter packing (BaseSurface::gpu_params):
//   ASP_SURFACE_PLANE     (size_x, size_z, tile_u, tile_v); tile_u < 0 means
//                         mirror_u (u -> 1 - u / |tile_u|), tile_v < 0
//                         mirror_v (v -> 1 - v / |tile_v|); w = -1 with one
//   ASP_SURFACE_SPHERE    (radius, 0, 0, 0)
//   ASP_SURFACE_CYLINDER  (radius, height, 0, 0)
//   ASP_SURFACE_TORUS     (major_radius, minor_radius, 0, 0)
//   ASP_SURFACE_MESH      an imported mesh (src/scene/gltf.rs): no formula;
//                         the frame is the vertices' interpolated one
// An unknown kind returns all zeros (w = 0), which no valid surface produces.

#ifndef ASP_SURFACE_GLSL
#define ASP_SURFACE_GLSL

#define ASP_SURFACE_PLANE 0
#define ASP_SURFACE_SPHERE 1
#define ASP_SURFACE_CYLINDER 2
#define ASP_SURFACE_TORUS 3
#define ASP_SURFACE_MESH 4

#define ASP_PI 3.14159265358979323846
#define ASP_TAU 6.28318530717958647692

struct AspSurfacePoint {
    vec3 p;
    vec3 n;
    vec3 pu;
    vec3 pv;
    float w;
    vec3 shape;
};

AspSurfacePoint asp_surface_eval(int kind, vec4 params, vec2 uv) {
    float u = uv.x;
    float v = uv.y;
    AspSurfacePoint s;
    if (kind == ASP_SURFACE_PLANE) {
        bool mirror_u = params.z < 0.0;
        bool mirror_v = params.w < 0.0;
        float tile_u = abs(params.z);
        float tile_v = abs(params.w);
        float a = mirror_u ? 1.0 - u / tile_u : u / tile_u;
        float b = mirror_v ? 1.0 - v / tile_v : v / tile_v;
        float su = mirror_u ? -1.0 : 1.0;
        float sv = mirror_v ? -1.0 : 1.0;
        s.p = vec3((a - 0.5) * params.x, 0.0, -(b - 0.5) * params.y);
        s.n = vec3(0.0, 1.0, 0.0);
        s.pu = vec3(su * params.x / tile_u, 0.0, 0.0);
        s.pv = vec3(0.0, 0.0, -sv * params.y / tile_v);
        s.w = su * sv;
        s.shape = vec3(0.0);
    } else if (kind == ASP_SURFACE_SPHERE) {
        float radius = params.x;
        float phi = ASP_TAU * u;
        float theta = ASP_PI * (v - 0.5);
        float sp = sin(phi);
        float cp = cos(phi);
        float st = sin(theta);
        float ct = cos(theta);
        vec3 n = vec3(ct * sp, st, ct * cp);
        float k = 1.0 / radius;
        s.p = radius * n;
        s.n = n;
        s.pu = (ASP_TAU * radius * ct) * vec3(cp, 0.0, -sp);
        s.pv = (ASP_PI * radius) * vec3(-st * sp, ct, -st * cp);
        s.w = 1.0;
        s.shape = vec3(k, 0.0, k);
    } else if (kind == ASP_SURFACE_CYLINDER) {
        float radius = params.x;
        float height = params.y;
        float phi = ASP_TAU * u;
        float sp = sin(phi);
        float cp = cos(phi);
        s.p = vec3(radius * sp, (v - 0.5) * height, radius * cp);
        s.n = vec3(sp, 0.0, cp);
        s.pu = (ASP_TAU * radius) * vec3(cp, 0.0, -sp);
        s.pv = vec3(0.0, height, 0.0);
        s.w = 1.0;
        s.shape = vec3(1.0 / radius, 0.0, 0.0);
    } else if (kind == ASP_SURFACE_TORUS) {
        float major_radius = params.x;
        float minor_radius = params.y;
        float phi = ASP_TAU * u;
        float psi = ASP_TAU * v;
        float sp = sin(phi);
        float cp = cos(phi);
        float ss = sin(psi);
        float cs = cos(psi);
        float rho = major_radius + minor_radius * cs;
        s.p = vec3(rho * sp, minor_radius * ss, rho * cp);
        s.n = vec3(cs * sp, ss, cs * cp);
        s.pu = (ASP_TAU * rho) * vec3(cp, 0.0, -sp);
        s.pv = (ASP_TAU * minor_radius) * vec3(-ss * sp, cs, -ss * cp);
        s.w = 1.0;
        s.shape = vec3(cs / rho, 0.0, 1.0 / minor_radius);
    } else {
        s.p = vec3(0.0);
        s.n = vec3(0.0);
        s.pu = vec3(0.0);
        s.pv = vec3(0.0);
        s.w = 0.0;
        s.shape = vec3(0.0);
    }
    return s;
}

#endif
