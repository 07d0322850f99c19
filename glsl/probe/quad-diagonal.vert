#version 450
// The quad-diagonal probe (src/render/quad_diagonal.rs): one quad patch of
// four control points, no vertex buffer; the TES places the domain itself.
void main() {
    gl_Position = vec4(0.0, 0.0, 0.5, 1.0);
}
