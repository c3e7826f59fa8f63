#version 450
#include "common.glsl"

layout(location = 0) out vec4 out_color;

void main() {
    out_color = vec4(frame.outline_color.rgb, 1.0);
}
