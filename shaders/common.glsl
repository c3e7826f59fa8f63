// Layouts shared by every shader. The Rust mirror is src/render/uniforms.rs, whose
// compile-time size asserts keep the two in step.

// Set 0: per frame (std140).
layout(set = 0, binding = 0, std140) uniform Frame {
    mat4 view;          // world to eye
    mat4 proj;          // eye to Vulkan clip space
    vec4 light_eye;     // xyz: unit direction towards the light, in eye space
    vec4 viewport;      // xy: target size in pixels; z: outline width in pixels; w: unused
    vec4 outline_color; // rgb: outline colour
} frame;

// The 32-texel toon shade table: R32_SFLOAT, nearest, clamped to edge.
layout(set = 0, binding = 1) uniform sampler1D shade_table;

// The model's base-colour texture (RGBA8, linear filtering, repeating; 1x1 white when it has
// none), sampled where a vertex's colour alpha is 0.
layout(set = 0, binding = 2) uniform sampler2D base_color;

// What the surface shows. A specialisation constant, not a uniform: lavapipe (Mesa 22.3)
// inlines uniforms that steer control flow and recompiles such a shader on every descriptor
// bind, which cost a full LLVM compile (or a shader-cache load) per draw.
layout(constant_id = 12) const int VIEW_MODE = 0;
const int VIEW_TOON = 0;    // material colour times the shade table
const int VIEW_NORMALS = 1; // eye-space normal as colour, unshaded
const int VIEW_COLOR = 2;   // the colour stream as is, unshaded (influence heatmaps)
