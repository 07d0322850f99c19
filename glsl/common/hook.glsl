// The host shading hook (docs/embedding.md, "Using your own lighting"): the
// technique finds the surface, the hook shades it. A host's hook is GLSL
// that asperity compiles into every technique's fragment stage when the
// host hands it over at prepare (render::host_shading::HostHook); the
// renderer defines ASP_HOST_HOOK (its value the hook's content hash, so the
// SPIR-V and pipeline caches key on it) and `#include <host/hook.glsl>`
// below is the host's text, its lines numbered as in the host's file.
//
// The hook defines
//     void asp_host_shade(AspSurface s)
// and declares the fragment outputs it writes itself
// (layout(location = N) out ...), one per colour attachment of the
// HostTarget (attachment 0 and HostTarget::color_attachments). Its own
// resources are set ASP_HOST_SET (3): the host creates the set's layout,
// hands it over at prepare and the set at record. It may read asperity's
// blocks too (frame.lights, material.brdf: common/bindings.glsl).
//
// Without a host's hook (no ASP_HOST_HOOK) no technique includes this file:
// each shades with asperity's BRDF inline, the SPIR-V it always compiled.
// `host/hook.glsl` then names glsl/host/brdf.glsl, the same BRDF as a hook
// (asp_default_color), which is what a host hands over to light with
// asperity's own lighting while it writes attachments of its own.
#ifndef ASP_HOOK_GLSL
#define ASP_HOOK_GLSL

#include <common/bindings.glsl>
#include <common/lighting.glsl>

// The descriptor set index reserved for the host's own resources.
#define ASP_HOST_SET 3

// AspSurface.hit: what the pixel's ray met. A miss is discarded by the
// technique (the host's background shows) and never reaches the hook; the
// constant is there to name it.
#define ASP_SURFACE_HIT 1
#define ASP_SURFACE_MISS 2
#define ASP_SURFACE_WALL 3

// One shaded surface point. "View" is the host's view space (right-handed,
// looking down -z, world units: FrameInputs::view), "world" the host's world
// (FrameInputs::view inverted). Vectors are unit length; positions are in
// world units.
struct AspSurface {
    // uv where the technique's ray landed on the relief (unwrapped: a tiled
    // plane's uv runs past 1); the albedo and shading normal were read there.
    vec2 landed_uv;
    // uv of the rasterised fragment on the base surface (or the outer shell
    // the marchers ride), before any parallax offset.
    vec2 base_uv;
    // Shading normal (normal-mapped, or the displaced surface's own) in the
    // base's tangent frame (x along T = P_u, y along B = w n x T, z along
    // the base normal n), in view space and in world space.
    vec3 normal_tangent;
    vec3 normal_view;
    vec3 normal_world;
    // Unit vector from the shaded point to the eye, view space (what
    // asperity's BRDF takes as V; the marchers use the rasterised point's).
    vec3 to_eye_view;
    // The landed point: view space and world space.
    vec3 position_view;
    vec3 position_world;
    // Depth of the landed point below the relief's outer shell (the top of
    // the height range, s (1 - z0) above the base), along the base normal,
    // world units: s (1 - h) on the relief; s (1 - z0) for the techniques
    // that shade the base itself (normal, bump, pixel-lit).
    float relief_depth;
    // The pixel depth offset written (gl_FragDepth - gl_FragCoord.z, in
    // the depth attachment's 0..1 units; >= 0, the landed point is never
    // nearer); 0 where the technique writes the rasterised depth.
    float depth_offset;
    // The albedo sample at landed_uv: linear RGB (the map decoded, or the
    // material's constant).
    vec3 albedo;
    // Per light of frame.lights, asperity's self-shadow factor in [0, 1]
    // (0 blocked, 1 lit); 1.0 where the technique traces none.
    vec4 visibility;
    // ASP_SURFACE_HIT or ASP_SURFACE_WALL (a plane's side wall).
    int hit;
    // The technique's status code (common/outputs.glsl ASP_STATUS_*: hit,
    // clamped, faded, no tangent, wall).
    float status;
};

// asperity's own BRDF at s (common/lighting.glsl), exactly as the
// techniques shade without a hook: linear radiance.
vec3 asp_default_color(AspSurface s) {
    AspMaterial m = material.brdf;
    m.albedo_ks.rgb = s.albedo;
    return asp_shade_visible(m, frame.lights, s.position_view, s.normal_view, s.to_eye_view,
                             s.visibility);
}

// The AspSurface of a shaded point: landed and base uv, the landed point
// and the unit eye direction (view space), the unit shading normal
// n_shade, the base frame t, b, n (view space, unit), the albedo, the
// lights' visibility, the status and the depths.
AspSurface asp_surface(vec2 landed_uv, vec2 base_uv, vec3 p_view, vec3 to_eye, vec3 n_shade,
                       vec3 t, vec3 b, vec3 n, vec3 albedo, vec4 visibility, float status,
                       float relief_depth, float depth_offset) {
    AspSurface s;
    s.landed_uv = landed_uv;
    s.base_uv = base_uv;
    // As the technique computed them (unit already): asp_default_color
    // then shades bit for bit as the technique does without a hook.
    s.normal_view = n_shade;
    s.normal_tangent = vec3(dot(n_shade, t), dot(n_shade, b), dot(n_shade, n));
    s.normal_world = normalize(mat3(frame.view_to_world) * n_shade);
    s.to_eye_view = to_eye;
    s.position_view = p_view;
    s.position_world = (frame.view_to_world * vec4(p_view, 1.0)).xyz;
    s.relief_depth = relief_depth;
    s.depth_offset = depth_offset;
    s.albedo = albedo;
    s.visibility = visibility;
    s.status = status;
    // ASP_STATUS_WALL (common/outputs.glsl)
    s.hit = status == 7.0 ? ASP_SURFACE_WALL : ASP_SURFACE_HIT;
    return s;
}

// The host's hook (or, with none, glsl/host/brdf.glsl).
#include <host/hook.glsl>

#endif
