#version 450
layout(vertices = 3) out;
layout(location = 0) in vec3 v_color[];
layout(location = 0) out vec3 c_color[];

// Tessellation level as a specialization constant: one compile, any level.
layout(constant_id = 0) const float LEVEL = 4.0;

void main() {
    gl_out[gl_InvocationID].gl_Position = gl_in[gl_InvocationID].gl_Position;
    c_color[gl_InvocationID] = v_color[gl_InvocationID];
    if (gl_InvocationID == 0) {
        gl_TessLevelOuter[0] = LEVEL;
        gl_TessLevelOuter[1] = LEVEL;
        gl_TessLevelOuter[2] = LEVEL;
        gl_TessLevelInner[0] = LEVEL;
    }
}
