#version 450
#extension GL_EXT_control_flow_attributes : require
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
//
// Laid out for llvmpipe (Mesa 22.3), which runs eight invocations as one SIMD batch and loads a
// uniform-buffer value cheaply (one scalar load, broadcast) only where no control flow is open:
// inside any loop, any branch, or anywhere after an early return, every such load is a
// bounds-checked gather of eight lanes. So this shader has no early return and no loop left
// after unrolling: each invocation deforms VERTICES_PER_INVOCATION vertices, 64 apart, from
// one copy of the displacement palette and the lattice frame loaded at the top, reads past the
// last vertex clamped to it and writes under the only branch, around the stores.
//
// Instances of a shared mesh (INSTANCED): the grid's third dimension is the instance; each
// places the shared rest surface and writes its own part of the deformed surface.

layout(local_size_x = 64) in;

layout(constant_id = 9) const int BLEND_KIND = 0; // 0 copy, 1 top-K, 2 full, 3 exact
// Mirrors PREPASS_VERTICES_PER_INVOCATION in src/render/deform_pass.rs.
layout(constant_id = 19) const int VERTICES_PER_INVOCATION = 4;

// Six floats per vertex (position, normal): SurfaceVertex on the CPU, read and written as
// three vec2s (one load or store per pair rather than per float).
layout(set = 1, binding = 3, std430) buffer Deformed_ { vec2 v[]; } deformed;
layout(set = 1, binding = 4, std430) readonly buffer BlendData { uint words[]; } blend_data;
layout(set = 1, binding = 5, std430) readonly buffer Rest { vec2 v[]; } rest;

layout(push_constant) uniform Push {
    uint vertex_count;
} push;

// The vertex whose stored weights FULL_WEIGHT reads (set per vertex in main).
uint full_vertex;
#define FULL_WEIGHT(i) uintBitsToFloat(blend_data.words[full_vertex * uint(FULL_STRIDE) + uint(i)])
#define PALETTE_CACHE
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

Deformed deform_vertex(uint vertex, vec3 x, vec3 n) {
    if (BLEND_KIND == 1) {
        // TOP_K indices, then TOP_K weights (as float bits), per vertex.
        uint indices[8];
        float weights[8];
        uint first = vertex * uint(2 * TOP_K);
        [[unroll]] for (int s = 0; s < TOP_K; ++s) {
            indices[s] = blend_data.words[first + uint(s)];
            weights[s] = uintBitsToFloat(blend_data.words[first + uint(TOP_K + s)]);
        }
        return blend_pruned(x, n, indices, weights, TOP_K);
    } else if (BLEND_KIND == 2) {
        full_vertex = vertex;
        return skin(vertex, x, n, blend_full(x, n));
    } else if (BLEND_KIND == 3) {
        return skin(vertex, x, n, blend_exact(x, n));
    }
    return Deformed(x, n, mat3(1.0));
}

void main() {
    select_instance(int(gl_WorkGroupID.z));
    load_palette_cache();
    uint out_first = instance_first_vertex();
    // Dispatches are 2-D past maxComputeWorkGroupCount[0] groups: rows of gl_NumWorkGroups.x.
    uint group = gl_WorkGroupID.x + gl_WorkGroupID.y * gl_NumWorkGroups.x;
    uint first = group * uint(64 * VERTICES_PER_INVOCATION) + gl_LocalInvocationID.x;
    // A validated mesh is never empty, so `last` is a vertex.
    uint last = push.vertex_count - 1u;
    [[unroll]] for (int k = 0; k < VERTICES_PER_INVOCATION; ++k) {
        uint vertex = first + uint(k) * 64u;
        uint source = min(vertex, last);
        uint base = source * 3u;
        vec2 r0 = rest.v[base];
        vec2 r1 = rest.v[base + 1u];
        vec2 r2 = rest.v[base + 2u];
        vec3 x = vec3(r0, r1.x);
        vec3 n = vec3(r1.y, r2);
        place_instance(x, n);
        Deformed result = deform_vertex(source, x, n);
        if (vertex <= last) {
            uint out_base = (out_first + vertex) * 3u;
            deformed.v[out_base] = result.position.xy;
            deformed.v[out_base + 1u] = vec2(result.position.z, result.normal.x);
            deformed.v[out_base + 2u] = result.normal.yz;
        }
    }
}
