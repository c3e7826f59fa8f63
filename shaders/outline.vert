#version 450
// Outline pass: the inverted hull. Back faces are pushed out along the screen-space direction
// of the vertex normal by a fixed number of pixels, so the visible rim has a constant width
// and follows whatever surface the vertex stream holds.
#include "common.glsl"

layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;

void main() {
    vec4 clip = frame.proj * (frame.view * vec4(in_position, 1.0));
    vec3 normal_eye = mat3(frame.view) * in_normal;
    vec2 direction = (frame.proj * vec4(normal_eye, 0.0)).xy;
    float len = length(direction);
    direction = len > 1e-12 ? direction / len : vec2(0.0);
    // Pixels to clip units: 2 / size per pixel, times w to undo the perspective divide.
    clip.xy += direction * frame.viewport.z * 2.0 / frame.viewport.xy * clip.w;
    gl_Position = clip;
}
