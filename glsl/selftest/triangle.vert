#version 450
// A fixed triangle from the vertex index: no vertex buffer, so the self-test
// depends on nothing but the pipeline.
layout(location = 0) out vec3 v_color;

const vec2 POSITIONS[3] = vec2[](vec2(-0.8, 0.8), vec2(0.8, 0.8), vec2(0.0, -0.8));
const vec3 COLORS[3] = vec3[](vec3(1.0, 0.0, 0.0), vec3(0.0, 1.0, 0.0), vec3(0.0, 0.0, 1.0));

void main() {
    v_color = COLORS[gl_VertexIndex];
    gl_Position = vec4(POSITIONS[gl_VertexIndex], 0.5, 1.0);
}
