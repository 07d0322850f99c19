// The fixed binding model every technique shares (ARCHITECTURE.md "Bindings"):
//   set 0: per-frame uniforms (projection, lights in view space)
//   set 1: per-material uniforms and maps
//   set 2: per-object uniforms (camera-relative model-view, base surface)
// Blocks are std140. Their Rust side, the descriptor set layouts and the
// code that writes each block member by member, lives in src/render/.
#ifndef ASP_BINDINGS_GLSL
#define ASP_BINDINGS_GLSL

#include <common/lighting.glsl>

layout(std140, set = 0, binding = 0) uniform AspFrame {
    mat4 proj;
    // rgb: linear background; a: unused
    vec4 background;
    // x, y: unused (the sampling mode is ASP_HARDWARE below), z: the
    // device's maximum tessellation level, w: unused
    ivec4 counts;
    // width, height, 1/width, 1/height
    vec4 viewport;
    // positions and directions in view space
    AspLightSet lights;
#if defined(ASP_HOST_HOOK) || defined(ASP_HOOK_GLSL)
    // A host shading hook's frames only (common/hook.glsl): the host's view
    // space to its world (FrameInputs::view inverted).
    mat4 view_to_world;
#endif
} frame;

layout(std140, set = 1, binding = 0) uniform AspMaterialBlock {
    AspMaterial brdf;
    // x: height scale s (world units), y: z0, z: normal_strength,
    // w: shell offset along n (world units) for techniques that ride the
    // relief's outer shell, s (1 - z0); 0 otherwise
    vec4 relief;
    // x: address mode, y: has albedo map, z: height map width, w: height map height
    ivec4 maps;
    // xy: reference |P_u|, |P_v| of a derived normal map (0: loaded map, no
    // rescale); zw: normal map size
    vec4 normal_ref;
    // technique tunables (ParamBinding::Uniform slots 0..15)
    vec4 tunables[4];
    // The VDM table (technique vdm; zero otherwise; src/render/vdm.rs):
    // table width, height, theta samples, phi samples
    ivec4 vdm_size;
    // curvature samples, index of c = 0, depth groups ceil(k/4), MVM groups
    ivec4 vdm_layers;
    // curvature step (table texel units), world units per table texel,
    // S = s / that (table texels), unused
    vec4 vdm_scale;
} material;

layout(set = 1, binding = 1) uniform sampler2D height_map;
layout(set = 1, binding = 2) uniform sampler2D normal_map;
layout(set = 1, binding = 3) uniform sampler2D albedo_map;

layout(std140, set = 2, binding = 0) uniform AspObject {
    mat4 model_view;
    // rotation (and uniform scale, normalised away) of model_view
    mat4 normal_view;
    // x: surface kind (ASP_SURFACE_*), y: object id, z: handedness,
    // w: draw mode of a shell-riding object (0 outside; eye inside the
    // shell: 1 the relief's lowest level, 2 the shell from behind, 3 the
    // side walls; 4 the side walls from outside; common/relief.glsl)
    ivec4 surface;
    vec4 surface_params;
    // u_min, v_min, u_max, v_max
    vec4 uv_bounds;
    // x: uniform scale of the object, yzw: unused
    vec4 scale;
    // x: 1 where a plane's relief is a closed block (relief_sides = "walls":
    // a ray leaving the uv bounds above the surface leaves it), else 0
    vec4 sides;
} object;

#ifdef ASP_UV_FRAMES
// The mesh's uv frames (src/render/uv_frames.rs; a material whose imported
// mesh's texel density varies, render::derived::UV_FRAMES_DEFINE): one cell
// per height-map texel over object.uv_bounds, texel (2 i, j) holding
// (grad u, 1) and (2 i + 1, j) (grad v, 0) of cell (i, j), object units;
// w = 0 where no triangle lies under the cell.
layout(set = 1, binding = 11) uniform sampler2D uv_frames_map;
#endif

// The sampling mode (image.sampling): hardware (texture, textureGrad) or
// measurement (four texelFetch, the truth's bilinear). A define of the plan
// (ASP_HARDWARE_SAMPLING), not a uniform: llvmpipe runs both sides of a
// branch under its execution mask even where the condition is uniform, so
// a uniform test made every fragment pay for both paths.
#ifdef ASP_HARDWARE_SAMPLING
const bool ASP_HARDWARE = true;
#else
const bool ASP_HARDWARE = false;
#endif

// ASP_ALBEDO_MAP: the plan's define for a material with an albedo map
// (asp_albedo, asp_relief_albedo); without it the constant albedo is all
// they read, for the same reason.

float asp_tunable(int slot) {
    return material.tunables[slot / 4][slot % 4];
}

#endif
