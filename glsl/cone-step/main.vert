#version 450
// The shared vertex stage (common/base_vertex.glsl).
#include <common/base_vertex.glsl>

void main() {
    asp_base_vertex();
}
