// Fragment outputs: colour (linear RGBA32F target, encoded to sRGB8 on the CPU
// after readback, exactly as the ground truth encodes) and, in the analysis
// variant (ASP_ANALYSIS defined), the RGBA32F measurement targets:
//   location 1: landed uv (xy), ray distance in world units (z), status (w)
//   location 2: rasterised base uv (xy), object id + 1 (z), and (w) the
//     fragment's loop iterations asp_iterations: the per-pixel relief family
//     counts one per height sample its march, refinement and shadow loops
//     take (0 for a technique that does not count; the fade's saving shows
//     here)
//   location 3 (ASP_COST_COUNTERS, the analysis variant's fragment stage):
//     the cost model's counts, common/cost.glsl; location 4: the shading normal, common/analysis.glsl
// A cleared pixel (0, 0, 0, 0) is background: status 0, object 0. A discarded
// fragment writes nothing, so a pixel a technique discards (silhouette
// clipping) reads as background there: status 0 is its miss.
#ifndef ASP_OUTPUTS_GLSL
#define ASP_OUTPUTS_GLSL

#include <common/bindings.glsl>
#include <common/cost.glsl>
#ifdef ASP_ENCODE_SRGB
// A host's 8-bit UNORM target that is to hold display values: the exact
// sRGB encode an _SRGB format's hardware (or the CPU, offscreen) applies.
#include <common/lighting.glsl>
#define ASP_OUTPUT(rgb) asp_encode_srgb(rgb)
#else
#define ASP_OUTPUT(rgb) (rgb)
#endif

// Status codes of the analysis target (alpha of location 1).
#define ASP_STATUS_HIT 1.0
#define ASP_STATUS_MISS 2.0
#define ASP_STATUS_CLAMPED 3.0
#define ASP_STATUS_FADED 4.0
#define ASP_STATUS_FALLBACK 5.0
#define ASP_STATUS_NO_TANGENT 6.0
#define ASP_STATUS_WALL 7.0
// Hit, where a search ran out of its step budget before it found the first
// crossing (cone-step's cone_steps): it landed where the walk stopped, or on
// a crossing the bracket to the span's end held, maybe not the first.
#define ASP_STATUS_OUT_OF_STEPS 8.0

// Loop iterations of this fragment (written to o_base.w).
float asp_iterations = 0.0;

#ifdef ASP_HOST_HOOK
// A host's shading hook declares the outputs and writes them
// (common/hook.glsl); asp_write is then empty, and a fragment stage that
// ends in it rather than in the hook (one that never includes
// common/hook.glsl) is refused at prepare (src/render/host_shading.rs).
void asp_write(vec3 linear_rgb, vec2 landed_uv, float distance, float status, vec2 base_uv) {}
#else
// A depth-only variant (ASP_DEPTH_ONLY: a host's shadow map or depth
// prepass, src/render/host_depth.rs) has no colour attachment: no output,
// and asp_write writes nothing (the renderer never combines it with the
// analysis targets).
#ifndef ASP_DEPTH_ONLY
layout(location = 0) out vec4 o_color;
#endif
#ifdef ASP_ANALYSIS
// o_landed, o_base, o_normal (location 4) and the shading-normal recorder
#include <common/analysis.glsl>
#endif
#ifdef ASP_COST_COUNTERS
layout(location = 3) out vec4 o_cost;
#endif

// landed_uv: unwrapped uv of the surface point the pixel shows;
// distance: camera to that point, world units; status: ASP_STATUS_*.
//
// Renderer variants (RenderOptions): ASP_FLAG_BACK_FACES paints back faces
// in ASP_BACK_FACE_FLAG (the pipeline then culls nothing), so a hole that
// shows the inside of a closed surface is visible; ASP_WIREFRAME is the
// line overlay pass, which writes its colour and adds zero to the analysis
// targets (their blend is additive), leaving them as the fill pass wrote.
#define ASP_BACK_FACE_FLAG vec3(1.0, 0.0, 1.0)
#define ASP_WIREFRAME_COLOR vec3(0.0, 1.0, 0.25)

void asp_write(vec3 linear_rgb, vec2 landed_uv, float distance, float status, vec2 base_uv) {
#if defined(ASP_DEPTH_ONLY)
    return;
#elif defined(ASP_WIREFRAME)
    o_color = vec4(ASP_OUTPUT(ASP_WIREFRAME_COLOR), 1.0);
#ifdef ASP_ANALYSIS
    asp_analysis_write(vec4(0.0), vec4(0.0),
                       vec4(0.0));
#endif
#ifdef ASP_COST_COUNTERS
    o_cost = vec4(0.0);
#endif
    return;
#else
    vec3 rgb = linear_rgb;
#ifdef ASP_FLAG_BACK_FACES
    if (!gl_FrontFacing) {
        rgb = ASP_BACK_FACE_FLAG;
    }
#endif
    o_color = vec4(ASP_OUTPUT(rgb), 1.0);
#ifdef ASP_ANALYSIS
    asp_analysis_write(vec4(landed_uv, distance, status),
                       vec4(base_uv, float(object.surface.y + 1), asp_iterations), asp_analysis_normal());
#endif
#ifdef ASP_COST_COUNTERS
    o_cost = vec4(asp_cost_fetches, asp_cost_gathers, asp_cost_samples, asp_iterations);
#endif
#endif
}
#endif // ASP_HOST_HOOK

#endif
