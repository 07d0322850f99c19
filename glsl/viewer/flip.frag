// The viewer's difference-image mode: the last measurement's FLIP map
// (sRGB8, sampled as linear and encoded again by the sRGB swapchain, so its
// bytes reach the screen unchanged), stretched over the frame.
#version 450

layout(set = 0, binding = 0) uniform sampler2D flip_map;

layout(push_constant) uniform Frame {
    vec2 size;
} frame;

layout(location = 0) out vec4 o_color;

void main() {
    o_color = vec4(texture(flip_map, gl_FragCoord.xy / frame.size).rgb, 1.0);
}
