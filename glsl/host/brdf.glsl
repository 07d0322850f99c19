// asperity's own lighting as a host shading hook (common/hook.glsl): the
// BRDF every technique shades with, into colour attachment 0, sRGB-encoded
// in the shader where the target asks for it (ASP_ENCODE_SRGB), as the
// techniques write it without a hook. render::host_shading::HostHook::brdf()
// hands this file over; a host's own hook may start from it.
#ifndef ASP_HOST_BRDF_GLSL
#define ASP_HOST_BRDF_GLSL

#include <common/hook.glsl>

layout(location = 0) out vec4 o_color;

void asp_host_shade(AspSurface s) {
    vec3 c = asp_default_color(s);
#ifdef ASP_ENCODE_SRGB
    c = asp_encode_srgb(c);
#endif
    o_color = vec4(c, 1.0);
}

#endif
