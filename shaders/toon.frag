#version 450
// Toon pass: material colour (times the base-colour texture where the vertex is textured)
// modulated by the nearest shade-table texel. The coordinate is
// interpolated per fragment and looked up with nearest filtering, as the demo's 1-D texture is;
// the demo's GL_REPEAT would wrap n.l == 1 to texel 0, clamping does not. A shade coordinate
// of -1 marks the unshaded debug views. A back face (seen only on an open mesh, drawn
// two-sided) is shaded by its flipped normal.
#include "common.glsl"

layout(location = 0) in vec3 in_color;
layout(location = 1) in float in_shade;
layout(location = 2) in float in_shade_back;
layout(location = 3) in vec2 in_uv;
layout(location = 4) in float in_textured;

layout(location = 0) out vec4 out_color;

void main() {
    float coordinate = gl_FrontFacing ? in_shade : in_shade_back;
    // The debug views mark "unshaded" with -1. A shaded coordinate is >= 0 at the vertices,
    // but multisampling evaluates it at the pixel centre, which may lie outside the triangle
    // and extrapolate a little below 0: that is the darkest texel (clamped), not "unshaded".
    float shade = coordinate < -0.5 ? 1.0 : texture(shade_table, coordinate).r;
    // colour = texel × material colour × shade (glTF's baseColorTexture × baseColorFactor).
    vec3 texel = in_textured > 0.5 ? texture(base_color, in_uv).rgb : vec3(1.0);
    out_color = vec4(in_color * texel * shade, 1.0);
}
