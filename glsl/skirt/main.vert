#version 450
// The side walls of a true-displacement plane (glsl/skirt/main.frag): the
// shared vertex stage, the walls' vertices at their own heights (mode 4).
#include <common/base_vertex.glsl>

void main() {
    asp_base_vertex();
}
