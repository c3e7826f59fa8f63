#version 450
// Unlit coloured geometry drawn over the scene: lattice lines and CVs, floors, world boxes.
#include "common.glsl"

layout(location = 0) in vec3 in_position;
layout(location = 1) in vec4 in_color;

layout(location = 0) out vec4 out_color;

void main() {
    gl_Position = frame.proj * (frame.view * vec4(in_position, 1.0));
    // The demo's 8-pixel points at its 428-pixel-high view, scaled with the image.
    gl_PointSize = max(1.0, 8.0 * frame.viewport.y / 428.0);
    out_color = in_color;
}
