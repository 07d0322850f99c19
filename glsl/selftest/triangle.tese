#version 450
layout(triangles, equal_spacing, ccw) in;
layout(location = 0) in vec3 c_color[];
layout(location = 0) out vec3 e_color;

void main() {
    // All three barycentric weights as given: never 1 - u - v.
    vec3 b = gl_TessCoord;
    precise vec4 p = b.x * gl_in[0].gl_Position + b.y * gl_in[1].gl_Position + b.z * gl_in[2].gl_Position;
    gl_Position = p;
    e_color = b.x * c_color[0] + b.y * c_color[1] + b.z * c_color[2];
}
