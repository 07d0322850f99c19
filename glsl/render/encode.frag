#version 450
// The renderer's resolve pass: the linear accumulation target of the
// multi-pass techniques (RGBA8 UNORM or RGBA16F, as the plan chose) into the
// linear colour target, which the CPU encodes to sRGB8 after readback.
// Alpha 0 (never drawn by a pass) keeps what is there.
layout(set = 0, binding = 0) uniform sampler2D accumulation;
layout(location = 0) out vec4 o_color;

void main() {
    vec4 c = texelFetch(accumulation, ivec2(gl_FragCoord.xy), 0);
    if (c.a == 0.0) {
        discard;
    }
    o_color = vec4(c.rgb, 1.0);
}
