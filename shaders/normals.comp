#version 450
// Recomputed normals (the article's suggested fix): each vertex's normal becomes the sum of
// the area-weighted face normals around its position, normalised. Vertices at the same rest
// position share one neighbourhood (as at load time), listed on the CPU, so there are no
// atomics and the sum order is fixed. Instances of a shared mesh lie one after another in the
// surface, vertex_count apart: the grid's third dimension is the instance.

layout(local_size_x = 64) in;

layout(set = 0, binding = 0, std430) buffer Surface { float v[]; } surface; // six floats per vertex
layout(set = 0, binding = 1, std430) readonly buffer Indices { uint i[]; } indices;
layout(set = 0, binding = 2, std430) readonly buffer Group { uint g[]; } group_of_vertex;
layout(set = 0, binding = 3, std430) readonly buffer GroupStart { uint s[]; } group_start; // groups + 1
layout(set = 0, binding = 4, std430) readonly buffer GroupTriangles { uint t[]; } group_triangles;

layout(push_constant) uniform Push {
    uint vertex_count;
} push;

// The first vertex of the instance this invocation works on.
uint first = 0u;

vec3 position(uint vertex) {
    uint base = (first + vertex) * 6u;
    return vec3(surface.v[base], surface.v[base + 1u], surface.v[base + 2u]);
}

void main() {
    // Dispatches are 2-D past maxComputeWorkGroupCount[0] groups: rows of gl_NumWorkGroups.x.
    uint vertex = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * (gl_NumWorkGroups.x * 64u);
    if (vertex >= push.vertex_count) {
        return;
    }
    first = gl_WorkGroupID.z * push.vertex_count;
    uint group = group_of_vertex.g[vertex];
    vec3 sum = vec3(0.0);
    for (uint k = group_start.s[group]; k < group_start.s[group + 1u]; ++k) {
        uint triangle = group_triangles.t[k] * 3u;
        vec3 a = position(indices.i[triangle]);
        vec3 b = position(indices.i[triangle + 1u]);
        vec3 c = position(indices.i[triangle + 2u]);
        sum += cross(b - a, c - a);
    }
    float len = length(sum);
    vec3 normal = len > 1e-30 ? sum / len : vec3(0.0, 1.0, 0.0);
    uint base = (first + vertex) * 6u;
    surface.v[base + 3u] = normal.x;
    surface.v[base + 4u] = normal.y;
    surface.v[base + 5u] = normal.z;
}
