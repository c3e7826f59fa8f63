#version 450
// The silhouette edges of an open mesh, the outline its inverted hull cannot give (a sheet has
// no inside). Each triangle comes with the far vertex of its neighbour across each edge
// (src/mesh/edges.rs); an edge is outlined where it is on the boundary (the neighbour slot
// repeats the edge's first vertex, so their clip positions are bitwise equal) or where the
// surface folds over it on screen (the triangle and its neighbour lie on the same side of
// the edge: one faces the viewer, the other away). Each such edge becomes a quad of the
// outline's width in pixels, on the side away from the triangle, at the edge's depth, its
// ends stretched by half the width so neighbouring edges' quads meet at corners. Both
// triangles of a fold emit the same quad: the pixels are the same either way.
#include "common.glsl"

layout(triangles_adjacency) in;
layout(triangle_strip, max_vertices = 12) out;

// The surface shader's outputs the outline fragment shader declares (unused by it).
layout(location = 0) out vec3 out_color;
layout(location = 1) out float out_shade;
layout(location = 2) out float out_shade_back;
layout(location = 3) out vec2 out_uv;
layout(location = 4) out float out_textured;

// Pixels from the centre of the target (w > 0).
vec2 to_pixels(vec4 clip) {
    return clip.xy / clip.w * frame.viewport.xy * 0.5;
}

// Twice the signed area of the triangle a b c on screen.
float signed_area(vec2 a, vec2 b, vec2 c) {
    return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

void emit(vec4 clip, vec2 offset_px) {
    gl_Position = vec4(clip.xy + offset_px * 2.0 / frame.viewport.xy * clip.w, clip.zw);
    out_color = vec3(0.0);
    out_shade = 0.0;
    out_shade_back = 0.0;
    out_uv = vec2(0.0);
    out_textured = 0.0;
    EmitVertex();
}

void main() {
    vec2 corner[3];
    for (int k = 0; k < 3; ++k) {
        if (gl_in[2 * k].gl_Position.w <= 0.0) {
            return; // crosses the eye's plane: not an edge on screen
        }
        corner[k] = to_pixels(gl_in[2 * k].gl_Position);
    }
    float own = signed_area(corner[0], corner[1], corner[2]);
    if (own == 0.0) {
        return; // edge-on
    }
    float width = frame.viewport.z;
    for (int k = 0; k < 3; ++k) {
        vec4 a = gl_in[2 * k].gl_Position;
        vec4 b = gl_in[(2 * k + 2) % 6].gl_Position;
        vec4 opposite = gl_in[2 * k + 1].gl_Position;
        vec2 sa = corner[k];
        vec2 sb = corner[(k + 1) % 3];
        vec2 sc = corner[(k + 2) % 3];
        bool boundary = all(equal(opposite, a));
        if (!boundary) {
            if (opposite.w <= 0.0) {
                continue;
            }
            // The neighbour wound against this triangle along the edge (b a opposite): the signs
            // differ when both lie on the same side of the edge, whatever either's winding.
            float neighbour = signed_area(sb, sa, to_pixels(opposite));
            if (sign(neighbour) == sign(own)) {
                continue;
            }
        }
        vec2 along = sb - sa;
        float len = length(along);
        if (len < 1e-6) {
            continue;
        }
        along /= len;
        vec2 out_dir = vec2(-along.y, along.x);
        if (dot(sc - sa, out_dir) > 0.0) {
            out_dir = -out_dir;
        }
        emit(a, -along * width * 0.5);
        emit(a, (out_dir - along * 0.5) * width);
        emit(b, along * width * 0.5);
        emit(b, (out_dir + along * 0.5) * width);
        EndPrimitive();
    }
}
