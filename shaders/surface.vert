#version 450
#extension GL_EXT_control_flow_attributes : require
// The surface vertex shader of every pass: reads the rest (or already deformed) vertex,
// deforms it with the blend mode of its variant, then either shades it for the toon pass or
// pushes it out for the outline pass. With CAPTURE it also stores the deformed vertex, so the
// GPU path actually drawn can be read back.
//
// @variants BLEND_NONE BLEND_TOP4 BLEND_TOP8 BLEND_FULL_ATTR BLEND_FULL_SSBO BLEND_EXACT BLEND_FULL_ATTR_SKIN BLEND_FULL_SSBO_SKIN BLEND_EXACT_SKIN BLEND_PLACED BLEND_INSTANCES
// @variants PALETTE_UBO PALETTE_SSBO
// @variants DRAW CAPTURE
//
// The _SKIN blends are the same deformations followed by the skin step of a skinned mesh
// (its lattice rides a bone): pruned modes need none, their weights already include bones.
//
// Instances of a shared mesh (INSTANCED, drawn with one instance per object): the blends
// place each rest vertex as its instance is before deforming it with the instance's palette;
// BLEND_PLACED only places it (the rest mode), and BLEND_INSTANCES draws each instance's part
// of the deformed surface (written by the CPU or the pre-pass). BLEND_NONE, which static
// meshes draw with, reads nothing of set 1.

#if defined(BLEND_FULL_ATTR_SKIN)
#define BLEND_FULL_ATTR
#define SKINNED
#elif defined(BLEND_FULL_SSBO_SKIN)
#define BLEND_FULL_SSBO
#define SKINNED
#elif defined(BLEND_EXACT_SKIN)
#define BLEND_EXACT
#define SKINNED
#endif

#include "common.glsl"

layout(constant_id = 10) const int PASS = 0; // 0 toon, 1 outline hull, 2 silhouette edges (edges.geom extrudes them)

#if !defined(BLEND_INSTANCES)
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
#endif
layout(location = 2) in vec4 in_color;

#if defined(BLEND_TOP4) || defined(BLEND_TOP8)
layout(location = 3) in uvec4 in_indices0;
layout(location = 4) in vec4 in_weights0;
#endif
#ifdef BLEND_TOP8
layout(location = 5) in uvec4 in_indices1;
layout(location = 6) in vec4 in_weights1;
#endif
#ifdef BLEND_FULL_ATTR
// 64 weights as 16 vec4 attributes (zero past the lattice's CV count).
layout(location = 3) in vec4 in_full_weights[16];
#define FULL_WEIGHT(i) in_full_weights[(i) >> 2][(i) & 3]
#endif
#ifdef BLEND_FULL_SSBO
layout(set = 1, binding = 4, std430) readonly buffer FullWeights { float w[]; } full_weights;
#define FULL_WEIGHT(i) full_weights.w[gl_VertexIndex * FULL_STRIDE + (i)]
#endif

#include "deform.glsl"

#ifdef SKINNED
// The bones other than the lattice's (palette indices CV_COUNT + bone) and their skin weights,
// up to eight in two sets of four; the lattice bone's share is the rest, 1 − Σ. After the 16 full-weight attributes when those
// are present, else straight after the colour.
#ifdef BLEND_FULL_ATTR
const int SKIN_LOCATION = 19;
#else
const int SKIN_LOCATION = 3;
#endif
layout(location = SKIN_LOCATION) in uvec4 in_bone_indices0;
layout(location = SKIN_LOCATION + 1) in vec4 in_bone_weights0;
layout(location = SKIN_LOCATION + 2) in uvec4 in_bone_indices1;
layout(location = SKIN_LOCATION + 3) in vec4 in_bone_weights1;

#define skin(x, n, lattice_part) skin_step(x, n, lattice_part, in_bone_indices0, in_bone_weights0, in_bone_indices1, in_bone_weights1)
#else
#define skin(x, n, lattice_part) (lattice_part)
#endif

// The texture coordinate, after every other attribute (`uv_location` in src/render/pipelines.rs).
#if defined(BLEND_TOP4)
const int UV_LOCATION = 5;
#elif defined(BLEND_TOP8)
const int UV_LOCATION = 7;
#elif defined(BLEND_FULL_ATTR) && defined(SKINNED)
const int UV_LOCATION = 23;
#elif defined(BLEND_FULL_ATTR)
const int UV_LOCATION = 19;
#elif defined(SKINNED)
const int UV_LOCATION = 7;
#else
const int UV_LOCATION = 3;
#endif
layout(location = UV_LOCATION) in vec2 in_uv;

#if defined(CAPTURE) && defined(BLEND_INSTANCES)
// (Never drawn: a surface drawn from the deformed buffer is not captured again.)
layout(set = 1, binding = 3, std430) buffer Captured { float v[]; } captured;
#define DEFORMED_SURFACE captured
#elif defined(CAPTURE)
// The deformed surface, six floats per vertex (position, normal): SurfaceVertex on the CPU.
layout(set = 1, binding = 3, std430) writeonly buffer Captured { float v[]; } captured;
#elif defined(BLEND_INSTANCES)
layout(set = 1, binding = 3, std430) readonly buffer DeformedSurface { float v[]; } deformed_surface;
#define DEFORMED_SURFACE deformed_surface
#endif

layout(location = 0) out vec3 out_color;
layout(location = 1) out float out_shade;
// The shade of the back side (the flipped normal), for open meshes drawn two-sided.
layout(location = 2) out float out_shade_back;
// Where the vertex samples the base-colour texture, and whether it does (1) or not (0).
layout(location = 3) out vec2 out_uv;
layout(location = 4) out float out_textured;

Deformed deform(vec3 x, vec3 n) {
#if defined(BLEND_TOP4) || defined(BLEND_TOP8)
    uint indices[8];
    float weights[8];
    int count = 4;
    for (int s = 0; s < 4; ++s) {
        indices[s] = in_indices0[s];
        weights[s] = in_weights0[s];
    }
#ifdef BLEND_TOP8
    count = 8;
    for (int s = 0; s < 4; ++s) {
        indices[4 + s] = in_indices1[s];
        weights[4 + s] = in_weights1[s];
    }
#endif
    if (IMPLICIT_LAST) {
        float others = 0.0;
        for (int s = 0; s < count - 1; ++s) {
            others += weights[s];
        }
        weights[count - 1] = 1.0 - others;
    }
    return blend_pruned(x, n, indices, weights, count);
#elif defined(BLEND_FULL_ATTR) || defined(BLEND_FULL_SSBO)
    return skin(x, n, blend_full(x, n));
#elif defined(BLEND_EXACT)
    return skin(x, n, blend_exact(x, n));
#else
    return Deformed(x, n, mat3(1.0));
#endif
}

void main() {
#if defined(BLEND_INSTANCES)
    select_instance(gl_InstanceIndex);
    uint source = (instance_first_vertex() + uint(gl_VertexIndex)) * 6u;
    vec3 rest_position = vec3(DEFORMED_SURFACE.v[source], DEFORMED_SURFACE.v[source + 1u],
                              DEFORMED_SURFACE.v[source + 2u]);
    vec3 rest_normal = vec3(DEFORMED_SURFACE.v[source + 3u], DEFORMED_SURFACE.v[source + 4u],
                            DEFORMED_SURFACE.v[source + 5u]);
#else
    vec3 rest_position = in_position;
    vec3 rest_normal = in_normal;
#if !defined(BLEND_NONE)
    select_instance(gl_InstanceIndex);
    place_instance(rest_position, rest_normal);
#endif
#endif
    Deformed v = deform(rest_position, rest_normal);
#ifdef CAPTURE
#if defined(BLEND_NONE)
    int base = gl_VertexIndex * 6;
#else
    int base = (int(instance_first_vertex()) + gl_VertexIndex) * 6;
#endif
    captured.v[base + 0] = v.position.x;
    captured.v[base + 1] = v.position.y;
    captured.v[base + 2] = v.position.z;
    captured.v[base + 3] = v.normal.x;
    captured.v[base + 4] = v.normal.y;
    captured.v[base + 5] = v.normal.z;
#endif
    vec4 eye = frame.view * vec4(v.position, 1.0);
    if (PASS == 2) {
        // Silhouette edges: only the position; edges.geom writes what the fragments get, and
        // with the normal unused the compiler may drop its blend.
        out_color = vec3(0.0);
        out_shade = 0.0;
        out_shade_back = 0.0;
        out_uv = vec2(0.0);
        out_textured = 0.0;
        gl_Position = frame.proj * eye;
        return;
    }
    vec3 normal_eye = unit_or(mat3(frame.view) * v.normal, vec3(0.0));
    vec4 clip = frame.proj * eye;
    if (PASS == 1) {
        // The inverted hull: push back faces out along the screen-space normal by a fixed
        // number of pixels (2 / size per pixel in clip units, times w to undo the divide).
        vec2 direction = (frame.proj * vec4(normal_eye, 0.0)).xy;
        float len = length(direction);
        direction = len > 1e-12 ? direction / len : vec2(0.0);
        clip.xy += direction * frame.viewport.z * 2.0 / frame.viewport.xy * clip.w;
    }
    out_uv = in_uv;
    out_textured = (VIEW_MODE == VIEW_TOON && in_color.a < 0.5) ? 1.0 : 0.0;
    if (VIEW_MODE == VIEW_NORMALS) {
        out_color = normal_eye * 0.5 + 0.5;
        out_shade = -1.0;
        out_shade_back = -1.0;
    } else if (VIEW_MODE == VIEW_COLOR) {
        out_color = in_color.rgb;
        out_shade = -1.0;
        out_shade_back = -1.0;
    } else {
        out_color = in_color.rgb;
        float facing = dot(normal_eye, frame.light_eye.xyz);
        out_shade = max(0.0, facing);
        out_shade_back = max(0.0, -facing);
    }
    gl_Position = clip;
}
