#version 450
// The compute pre-pass: deform every vertex once into a buffer that the toon and outline
// passes then draw, with all threads (lavapipe runs vertex shaders on one). Same deformation
// code as the vertex shader; inputs come from storage buffers instead of vertex attributes.
//
// @variants PALETTE_UBO PALETTE_SSBO
// @variants RIGID SKINNED
//
// SKINNED (a mesh whose lattice rides a bone, full and exact kinds) adds the skin step after
// the lattice blend, from the same bone indices and weights the vertex shader reads as
// attributes.

layout(local_size_x = 64) in;

layout(constant_id = 9) const int BLEND_KIND = 0; // 0 copy, 1 top-K, 2 full, 3 exact

// Six floats per vertex (position, normal): SurfaceVertex on the CPU.
layout(set = 1, binding = 3, std430) buffer Deformed_ { float v[]; } deformed;
layout(set = 1, binding = 4, std430) readonly buffer BlendData { uint words[]; } blend_data;
layout(set = 1, binding = 5, std430) readonly buffer Rest { float v[]; } rest;

layout(push_constant) uniform Push {
    uint vertex_count;
} push;

// Dispatches are 2-D past maxComputeWorkGroupCount[0] groups: rows of gl_NumWorkGroups.x groups.
uint invocation_vertex() {
    return gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * (gl_NumWorkGroups.x * 64u);
}

#define FULL_WEIGHT(i) uintBitsToFloat(blend_data.words[invocation_vertex() * uint(FULL_STRIDE) + uint(i)])
#include "deform.glsl"

#ifdef SKINNED
// Per vertex: eight u8 palette indices packed in two words, and eight float weights.
layout(set = 1, binding = 6, std430) readonly buffer SkinBones { uint packed[]; } skin_bones;
layout(set = 1, binding = 7, std430) readonly buffer SkinWeights { vec4 w[]; } skin_weights;

uvec4 unpack_bones(uint word) {
    return uvec4(word & 0xffu, (word >> 8) & 0xffu, (word >> 16) & 0xffu, word >> 24);
}

Deformed skin(uint vertex, vec3 x, vec3 n, Deformed lattice_part) {
    return skin_step(x, n, lattice_part,
                     unpack_bones(skin_bones.packed[2u * vertex]), skin_weights.w[2u * vertex],
                     unpack_bones(skin_bones.packed[2u * vertex + 1u]), skin_weights.w[2u * vertex + 1u]);
}
#else
#define skin(vertex, x, n, lattice_part) (lattice_part)
#endif

void main() {
    uint vertex = invocation_vertex();
    if (vertex >= push.vertex_count) {
        return;
    }
    uint base = vertex * 6u;
    vec3 x = vec3(rest.v[base], rest.v[base + 1u], rest.v[base + 2u]);
    vec3 n = vec3(rest.v[base + 3u], rest.v[base + 4u], rest.v[base + 5u]);
    Deformed result = Deformed(x, n, mat3(1.0));
    if (BLEND_KIND == 1) {
        // TOP_K indices, then TOP_K weights (as float bits), per vertex.
        uint indices[8];
        float weights[8];
        uint first = vertex * uint(2 * TOP_K);
        for (int s = 0; s < TOP_K; ++s) {
            indices[s] = blend_data.words[first + uint(s)];
            weights[s] = uintBitsToFloat(blend_data.words[first + uint(TOP_K + s)]);
        }
        result = blend_pruned(x, n, indices, weights, TOP_K);
    } else if (BLEND_KIND == 2) {
        result = skin(vertex, x, n, blend_full(x, n));
    } else if (BLEND_KIND == 3) {
        result = skin(vertex, x, n, blend_exact(x, n));
    }
    deformed.v[base + 0u] = result.position.x;
    deformed.v[base + 1u] = result.position.y;
    deformed.v[base + 2u] = result.position.z;
    deformed.v[base + 3u] = result.normal.x;
    deformed.v[base + 4u] = result.normal.y;
    deformed.v[base + 5u] = result.normal.z;
}
