#version 450
// Toon pass: the demo's per-vertex shade coordinate max(0, n.l) in eye space.
#include "common.glsl"

layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec4 in_color;

layout(location = 0) out vec3 out_color;
layout(location = 1) out float out_shade;

void main() {
    vec4 eye = frame.view * vec4(in_position, 1.0);
    vec3 normal_eye = mat3(frame.view) * in_normal;
    float len = length(normal_eye);
    normal_eye = len > 0.0 ? normal_eye / len : vec3(0.0);
    out_shade = max(0.0, dot(normal_eye, frame.light_eye.xyz));
    out_color = in_color.rgb;
    gl_Position = frame.proj * eye;
}
