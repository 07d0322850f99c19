#version 450
// Gouraud: the BRDF per vertex, interpolated; the fragment stage only writes.
// With an albedo map, as fixed-function hardware did (modulate, separate
// specular): the vertex lights a white surface (ambient and diffuse in
// v_gouraud, specular in v_vertex_specular) and the fragment stage
// multiplies the diffuse part by the map sampled per pixel. The BRDF is
// linear in the albedo, so at a vertex this is the per-vertex BRDF of the
// map's colour there.
#include <common/base_vertex.glsl>
#include <common/frame.glsl>

layout(location = 8) out vec3 v_vertex_specular;
#ifdef ASP_DOUBLE_SIDED
// A double-sided material: the back face's lighting, with the flipped
// normal (common/varyings.glsl), beside the front's.
layout(location = 9) out vec3 v_gouraud_back;
layout(location = 10) out vec3 v_vertex_specular_back;
#endif

// The Gouraud colour and specular at this vertex with normal n.
void asp_vertex_light(vec3 n, out vec3 gouraud, out vec3 spec) {
    AspMaterial m = material.brdf;
    vec3 v = normalize(-v_position);
    if (material.maps.y == 0) {
        gouraud = asp_shade(m, frame.lights, v_position, n, v);
        spec = vec3(0.0);
        return;
    }
    AspMaterial diffuse = m;
    diffuse.albedo_ks = vec4(1.0, 1.0, 1.0, 0.0);
    AspMaterial specular = m;
    specular.albedo_ks.rgb = vec3(0.0);
    gouraud = asp_shade(diffuse, frame.lights, v_position, n, v);
    spec = asp_shade(specular, frame.lights, v_position, n, v);
}

void main() {
    asp_base_vertex();
    asp_vertex_light(v_normal, v_gouraud, v_vertex_specular);
#ifdef ASP_DOUBLE_SIDED
    asp_vertex_light(-v_normal, v_gouraud_back, v_vertex_specular_back);
#endif
}
