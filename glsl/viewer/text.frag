// The viewer's text overlay: a grid of cols x rows characters at `origin`
// (framebuffer pixels), each cell 6 x 10 font pixels of `scale` screen
// pixels, the 5 x 7 glyph at cell pixels (0..4, 1..7). A glyph row is 5 bits,
// bit 4 the leftmost pixel (src/viewer/font.rs). Outside the grid nothing is
// written; inside, text is light on an opaque dark panel.
#version 450

layout(set = 0, binding = 0) readonly buffer Font { uint rows[]; } font;
layout(set = 0, binding = 1) readonly buffer Text { uint chars[]; } text;

layout(push_constant) uniform Grid {
    vec2 origin;
    float scale;
    uint cols;
    uint rows;
} grid;

layout(location = 0) out vec4 o_color;

void main() {
    vec2 p = (gl_FragCoord.xy - grid.origin) / grid.scale;
    if (p.x < 0.0 || p.y < 0.0) {
        discard;
    }
    uvec2 q = uvec2(p);
    uvec2 cell = q / uvec2(6u, 10u);
    if (cell.x >= grid.cols || cell.y >= grid.rows) {
        discard;
    }
    uint ch = text.chars[cell.y * grid.cols + cell.x] & 127u;
    uvec2 g = q - cell * uvec2(6u, 10u);
    bool on = false;
    if (g.x < 5u && g.y >= 1u && g.y < 8u) {
        uint row = font.rows[ch * 8u + (g.y - 1u)];
        on = ((row >> (4u - g.x)) & 1u) != 0u;
    }
    o_color = on ? vec4(1.0, 0.95, 0.7, 1.0) : vec4(0.0, 0.0, 0.0, 1.0);
}
