#version 450
// Outline pass: a flat colour. It declares the surface shader's outputs (unused) so the
// interface between the stages matches exactly.
#include "common.glsl"

layout(location = 0) in vec3 in_color;
layout(location = 1) in float in_shade;
layout(location = 2) in float in_shade_back;
layout(location = 3) in vec2 in_uv;
layout(location = 4) in float in_textured;

layout(location = 0) out vec4 out_color;

void main() {
    out_color = vec4(frame.outline_color.rgb, 1.0);
}
