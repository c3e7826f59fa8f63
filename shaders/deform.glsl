// The lattice deformation shared by the vertex shader and the compute pre-pass: the GPU side
// of src/ffd/deform.rs, with the same formula x' = x + sum w_i (M_i x - x) and the same normal
// rules (cofactor of the blended linear part, or of the Jacobian). Mirrors: LatticeUniforms in
// src/render/uniforms.rs; the specialisation constant ids in src/render/pipelines.rs.
//
// Every loop has a trip count fixed by specialisation constants and is unrolled ([[unroll]];
// the loops over all CVs only up to 64 CVs, see UNROLL_CVS), and no branch on per-vertex data
// encloses a uniform read: llvmpipe (Mesa 22.3) turns every uniform-buffer read inside open
// control flow into a gather of eight lanes, and that cost more than the arithmetic
// (docs/PERFORMANCE.md, "Vertex-bound"). Weights that a rule drops are zeroed rather than
// skipped, which gives the same sums.

layout(constant_id = 0) const int NORMALS = 0;          // 0 rest, 1 blended, 2 jacobian
layout(constant_id = 1) const bool MATRIX_PALETTE = false; // false: vec4 displacements only
layout(constant_id = 2) const int CV_COUNT = 64;
layout(constant_id = 3) const int NX = 4;
layout(constant_id = 4) const int NY = 4;
layout(constant_id = 5) const int NZ = 4;
layout(constant_id = 6) const int OUTSIDE = 0;          // 0 clamp, 1 extrapolate, 2 lander, 3 fixed (never evaluated here)
layout(constant_id = 7) const bool IMPLICIT_LAST = true; // last top-K weight = 1 - sum of others
layout(constant_id = 8) const int TOP_K = 4;            // compute pre-pass: 4 or 8
// The largest of NX, NY, NZ: local arrays are sized by it, so a cubic lattice's basis lives in
// registers rather than in 16-entry scratch arrays.
layout(constant_id = 11) const int TERMS = 4;
// Skinned meshes: the bones' skinning matrices follow the CV (or inner-joint) block of the
// palette, at CV_COUNT + bone (see src/skeleton/layer.rs).
layout(constant_id = 13) const int BONE_COUNT = 0;
// The basis of each axis: 0 Bezier, 1 B-spline, 2 Catmull-Rom, 3 cardinal, 4 linear (Blender's).
layout(constant_id = 14) const int BASIS_U = 0;
layout(constant_id = 15) const int BASIS_V = 0;
layout(constant_id = 16) const int BASIS_W = 0;
layout(constant_id = 17) const float STRENGTH = 1.0;
// full64 stored sparse: 64 (index, weight) pairs per vertex instead of every CV's weight (local
// bases weight at most 4x4x4 CVs, so this is exact at any lattice size).
layout(constant_id = 18) const bool FULL_SPARSE = false;
const int FULL_STRIDE = FULL_SPARSE ? 128 : CV_COUNT;
const int PALETTE_SIZE = CV_COUNT + BONE_COUNT;
// Instances of one shared mesh (src/render/deformable): each instance places the shared rest
// surface with its own matrix and reads its own palette, displacements and lattice frame (set
// 1, binding 8), its palette in storage buffers, PALETTE_SIZE entries apart.
layout(constant_id = 20) const bool INSTANCED = false;

const int NORMALS_REST = 0;
const int NORMALS_BLENDED = 1;
const int NORMALS_JACOBIAN = 2;
const int OUTSIDE_CLAMP = 0;
const int OUTSIDE_LANDER = 2;
const int OUTSIDE_FIXED = 3;
const int BASIS_BEZIER = 0;
const int BASIS_BSPLINE = 1;
const int BASIS_CATMULL_ROM = 2;
const int BASIS_CARDINAL = 3;

// Set 1: per deformable mesh.
#ifdef PALETTE_SSBO
layout(set = 1, binding = 0, std430) readonly buffer PaletteBlock { mat4 cv[]; } palette;
layout(set = 1, binding = 1, std430) readonly buffer DisplacementBlock { vec4 d[]; } displacement;
#else
layout(set = 1, binding = 0, std140) uniform PaletteBlock { mat4 cv[PALETTE_SIZE]; } palette;
layout(set = 1, binding = 1, std140) uniform DisplacementBlock { vec4 d[CV_COUNT]; } displacement;
#endif

layout(set = 1, binding = 2, std140) uniform LatticeBlock {
    mat4 to_local;      // world -> (u, v, w), 0..1 inside the box
    mat4 to_world_gradient; // upper 3x3: d/d(u,v,w) -> d/dx, the frame rotation times 1/extent
} lattice;

// One record per instance (InstanceRecord in src/render/uniforms.rs); read only when INSTANCED.
struct Instance {
    mat4 to_instance;       // the shared rest surface to this instance: rotation, uniform scale, translation
    mat4 to_local;          // as LatticeBlock's, for this instance's lattice
    mat4 to_world_gradient;
    uvec4 first_vertex;     // x: where this instance's vertices start in the deformed surface
};
layout(set = 1, binding = 8, std430) readonly buffer InstanceBlock { Instance i[]; } instances;

// The instance being deformed and where its palette and displacements start: all 0 unless
// INSTANCED (select_instance sets them before anything reads the palette).
int instance_index = 0;
int palette_base = 0;
int displacement_base = 0;

void select_instance(int instance) {
    instance_index = INSTANCED ? instance : 0;
    palette_base = instance_index * PALETTE_SIZE;
    displacement_base = instance_index * CV_COUNT;
}

// The instance's first vertex in the deformed surface (0 for a mesh of one).
uint instance_first_vertex() {
    return INSTANCED ? instances.i[instance_index].first_vertex.x : 0u;
}

// A rest vertex of the shared surface placed as the instance is (unchanged for a mesh of one).
void place_instance(inout vec3 x, inout vec3 n) {
    if (INSTANCED) {
        mat4 m = instances.i[instance_index].to_instance;
        x = (m * vec4(x, 1.0)).xyz;
        vec3 turned = mat3(m) * n;
        float len = length(turned);
        n = len > 1e-30 ? turned / len : n;
    }
}

// The lattice frame and, where every palette index is a compile-time constant (dense Bezier
// bases, displacements only, at most 64 CVs), the displacements: the compute pre-pass loads
// them once per invocation (load_palette_cache) for all the vertices it deforms; the vertex
// shader reads the buffers.
//
// Loops over every CV unroll up to this many CVs (a 4x4x4 lattice); past it, unrolling made
// its pipelines compile for minutes (an 8x8x8 lattice: 294 s), so larger ones keep the loops.
const bool UNROLL_CVS = CV_COUNT <= 64;
const bool CACHED_PALETTE = UNROLL_CVS && !MATRIX_PALETTE && !FULL_SPARSE;
const int CACHE_SIZE = CACHED_PALETTE ? CV_COUNT : 1;
#ifdef PALETTE_CACHE
vec3 palette_cache[CACHE_SIZE];
mat4 to_local_cache;
mat4 to_world_gradient_cache;
void load_palette_cache() {
    to_local_cache = INSTANCED ? instances.i[instance_index].to_local : lattice.to_local;
    to_world_gradient_cache =
        INSTANCED ? instances.i[instance_index].to_world_gradient : lattice.to_world_gradient;
    if (CACHED_PALETTE) {
        [[unroll]] for (int i = 0; i < CACHE_SIZE; ++i) {
            palette_cache[i] = displacement.d[displacement_base + i].xyz;
        }
    }
}
#define LATTICE_TO_LOCAL to_local_cache
#define LATTICE_TO_WORLD_GRADIENT to_world_gradient_cache
#else
#define LATTICE_TO_LOCAL (INSTANCED ? instances.i[instance_index].to_local : lattice.to_local)
#define LATTICE_TO_WORLD_GRADIENT \
    (INSTANCED ? instances.i[instance_index].to_world_gradient : lattice.to_world_gradient)
#endif

struct Deformed {
    vec3 position;
    vec3 normal;
    // The map's linear part the normal came from: I + Σ w(A − I) for blended normals, the
    // Jacobian for Jacobian normals, I for rest normals (the skin step blends it with bones').
    mat3 linear;
};

vec3 cv_displacement(int i, vec3 x) {
    if (MATRIX_PALETTE) {
        return (palette.cv[palette_base + i] * vec4(x, 1.0)).xyz - x;
    }
    return displacement.d[displacement_base + i].xyz;
}

// cv_displacement for an index that is a compile-time constant once the loops are unrolled:
// from the invocation's cached palette where there is one.
vec3 cv_displacement_fixed(int i, vec3 x) {
#ifdef PALETTE_CACHE
    if (CACHED_PALETTE) {
        return palette_cache[min(i, CACHE_SIZE - 1)];
    }
#endif
    return cv_displacement(i, x);
}

mat3 cv_linear_minus_identity(int i) {
    return mat3(palette.cv[palette_base + i]) - mat3(1.0);
}

// cof(m) * n: the transformed normal without a division, finite when m is singular.
vec3 cofactor_times(mat3 m, vec3 n) {
    return cross(m[1], m[2]) * n.x + cross(m[2], m[0]) * n.y + cross(m[0], m[1]) * n.z;
}

vec3 unit_or(vec3 v, vec3 fallback) {
    float len = length(v);
    return len > 1e-30 ? v / len : fallback;
}

// Pruned blend over `count` (index, weight) pairs.
Deformed blend_pruned(vec3 x, vec3 n, uint indices[8], float weights[8], int count) {
    bool blend_linear = MATRIX_PALETTE && NORMALS == NORMALS_BLENDED;
    vec3 p = x;
    mat3 b = mat3(0.0);
    [[unroll]] for (int s = 0; s < count; ++s) {
        int i = int(indices[s]);
        p += weights[s] * cv_displacement(i, x);
        if (blend_linear) {
            b += weights[s] * cv_linear_minus_identity(i);
        }
    }
    vec3 normal = blend_linear ? unit_or(cofactor_times(mat3(1.0) + b, n), n) : n;
    return Deformed(p, normal, mat3(1.0) + b);
}

// The degree-`degree` Bernstein basis and its derivative at t (power form, as on the CPU).
void bernstein(int degree, float t, out float value[TERMS], out float slope[TERMS]) {
    float s = 1.0 - t;
    float tp[TERMS];
    float sp[TERMS];
    tp[0] = 1.0;
    sp[0] = 1.0;
    [[unroll]] for (int i = 1; i <= degree; ++i) {
        tp[i] = tp[i - 1] * t;
        sp[i] = sp[i - 1] * s;
    }
    // Binomials by C(n, i+1) = C(n, i) (n - i) / (i + 1): exact in f32 for n <= 15.
    float c = 1.0;
    float c_lower = 1.0;
    int lower = degree - 1;
    float previous_lower = 0.0;
    [[unroll]] for (int i = 0; i <= degree; ++i) {
        value[i] = c * tp[i] * sp[degree - i];
        c = c * float(degree - i) / float(i + 1);
        float lower_i = i <= lower ? c_lower * tp[i] * sp[lower - i] : 0.0;
        slope[i] = float(degree) * (previous_lower - lower_i);
        previous_lower = lower_i;
        if (i <= lower) {
            c_lower = c_lower * float(lower - i) / float(i + 1);
        }
    }
}

// Blender's key_curve_position/tangent_weights for points i-1..i+2 of the cell at t.
void local_weights(int basis, float t, out vec4 w, out vec4 dw) {
    float t2 = t * t;
    float t3 = t2 * t;
    if (basis == BASIS_BSPLINE) {
        float s = 1.0 - t;
        w = vec4(s * s * s, 3.0 * t3 - 6.0 * t2 + 4.0, -3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0, t3) / 6.0;
        dw = vec4(-0.5 * s * s, 1.5 * t2 - 2.0 * t, -1.5 * t2 + t + 0.5, 0.5 * t2);
    } else if (basis == BASIS_CATMULL_ROM || basis == BASIS_CARDINAL) {
        float fc = basis == BASIS_CATMULL_ROM ? 0.5 : 0.71;
        w = vec4(-fc * t3 + 2.0 * fc * t2 - fc * t,
                 (2.0 - fc) * t3 + (fc - 3.0) * t2 + 1.0,
                 (fc - 2.0) * t3 + (3.0 - 2.0 * fc) * t2 + fc * t,
                 fc * t3 - fc * t2);
        dw = vec4(-3.0 * fc * t2 + 4.0 * fc * t - fc,
                  3.0 * (2.0 - fc) * t2 + 2.0 * (fc - 3.0) * t,
                  3.0 * (fc - 2.0) * t2 + 2.0 * (3.0 - 2.0 * fc) * t + fc,
                  3.0 * fc * t2 - 2.0 * fc * t);
    } else {
        w = vec4(0.0, 1.0 - t, t, 0.0);
        dw = vec4(0.0, -1.0, 1.0, 0.0);
    }
}

// One axis of (u, v, w) after the outside policy: the Bernstein basis of `points` - 1, or a
// local basis as Blender forms it (four weights on points i-1..i+2 with the index clamped,
// weights on one index summed; src/ffd/basis.rs has the same).
void axis_basis(int basis, int points, float t, out float value[TERMS], out float slope[TERMS]) {
    if (basis != BASIS_BEZIER) {
        [[unroll]] for (int i = 0; i < TERMS; ++i) {
            value[i] = 0.0;
            slope[i] = 0.0;
        }
        float scale = float(points - 1);
        float u = t * scale;
        float cell = floor(u);
        vec4 w, dw;
        local_weights(basis, u - cell, w, dw);
        [[unroll]] for (int a = 0; a < 4; ++a) {
            int index = clamp(int(cell) - 1 + a, 0, points - 1);
            value[index] += w[a];
            slope[index] += dw[a] * scale;
        }
        return;
    }
    int degree = points - 1;
    bool clamped = (OUTSIDE == OUTSIDE_CLAMP || OUTSIDE == OUTSIDE_FIXED) && (t < 0.0 || t > 1.0);
    bernstein(degree, clamped ? clamp(t, 0.0, 1.0) : t, value, slope);
    if (clamped) {
        [[unroll]] for (int i = 0; i <= degree; ++i) {
            slope[i] = 0.0;
        }
    }
}

// The deformed vertex from its position p, the blended linear part minus the identity b and the
// gradient term g = sum of displacement (x) d(w)/d(u,v,w): the normal as the normal mode says.
Deformed with_normal(vec3 p, vec3 n, mat3 b, mat3 g) {
    vec3 normal = n;
    mat3 linear = mat3(1.0) + b;
    if (NORMALS == NORMALS_BLENDED && MATRIX_PALETTE) {
        normal = unit_or(cofactor_times(linear, n), n);
    } else if (NORMALS == NORMALS_JACOBIAN) {
        linear += g * transpose(mat3(LATTICE_TO_WORLD_GRADIENT));
        normal = unit_or(cofactor_times(linear, n), n);
    }
    return Deformed(p, normal, linear);
}

// One local axis at t: the four weights of the cell's points, their t-derivatives times the
// axis's scale (d/ds), and the points' indices, clamped to the axis (repeats add up below).
void local_axis(int basis, int points, float t, out vec4 w, out vec4 dw, out ivec4 index) {
    float scale = float(points - 1);
    float u = t * scale;
    float cell = floor(u);
    local_weights(basis, u - cell, w, dw);
    dw *= scale;
    index = clamp(ivec4(int(cell)) + ivec4(-1, 0, 1, 2), ivec4(0), ivec4(points - 1));
}

// The exact FFD of a lattice with local bases on every axis: only the 4x4x4 points around the
// vertex's cell weigh it, so walk those instead of every CV (the same sums as the dense walk).
Deformed blend_local(vec3 x, vec3 n, vec3 uvw) {
    vec4 wu, dwu, wv, dwv, ww, dww;
    ivec4 iu, iv, iw;
    local_axis(BASIS_U, NX, uvw.x, wu, dwu, iu);
    local_axis(BASIS_V, NY, uvw.y, wv, dwv, iv);
    local_axis(BASIS_W, NZ, uvw.z, ww, dww, iw);
    wu *= STRENGTH;
    dwu *= STRENGTH;
    bool blend_linear = MATRIX_PALETTE && NORMALS != NORMALS_REST;
    vec3 p = x;
    mat3 b = mat3(0.0);
    mat3 g = mat3(0.0);
    [[unroll]] for (int c = 0; c < 4; ++c) {
        [[unroll]] for (int bb = 0; bb < 4; ++bb) {
            float vw = wv[bb] * ww[c];
            [[unroll]] for (int a = 0; a < 4; ++a) {
                float w = wu[a] * vw;
                int index = iu[a] + NX * (iv[bb] + NY * iw[c]);
                vec3 d = cv_displacement(index, x);
                p += w * d;
                if (blend_linear) {
                    b += w * cv_linear_minus_identity(index);
                }
                if (NORMALS == NORMALS_JACOBIAN) {
                    vec3 gradient = vec3(dwu[a] * vw, wu[a] * dwv[bb] * ww[c], wu[a] * wv[bb] * dww[c]);
                    g += outerProduct(d, gradient);
                }
            }
        }
    }
    return with_normal(p, n, b, g);
}

// Row (j, k) of the displacement-only contraction: the row's u-sum of displacements times its
// v-w weight. The demo's rule (skip negative weights) keeps the u terms whose sign matches the
// row's v-w weight.
vec3 contracted_row(int j, int k, vec3 x, float bu[TERMS], float pos[TERMS], float neg[TERMS],
                    float bv[TERMS], float bw[TERMS]) {
    float vw = bv[j] * bw[k];
    vec3 row = vec3(0.0);
    int base = NX * (j + NY * k);
    [[unroll]] for (int i = 0; i < NX; ++i) {
        float u = OUTSIDE == OUTSIDE_LANDER ? (vw > 0.0 ? pos[i] : neg[i]) : bu[i];
        row += u * cv_displacement_fixed(base + i, x);
    }
    return vw * row;
}

// Row (j, k) of the per-CV sums: position, blended linear part and Jacobian gradient term.
void add_exact_row(int j, int k, vec3 x, float bu[TERMS], float dbu[TERMS], float bv[TERMS],
                   float dbv[TERMS], float bw[TERMS], float dbw[TERMS],
                   inout vec3 p, inout mat3 b, inout mat3 g) {
    bool blend_linear = MATRIX_PALETTE && NORMALS != NORMALS_REST;
    float vw = bv[j] * bw[k];
    [[unroll]] for (int i = 0; i < NX; ++i) {
        float w = bu[i] * vw;
        // The demo's rule drops negative weights (and their gradient terms).
        float keep = OUTSIDE == OUTSIDE_LANDER && w < 0.0 ? 0.0 : 1.0;
        w *= keep;
        int index = i + NX * (j + NY * k);
        vec3 d = cv_displacement_fixed(index, x);
        p += w * d;
        if (blend_linear) {
            b += w * cv_linear_minus_identity(index);
        }
        if (NORMALS == NORMALS_JACOBIAN) {
            vec3 gradient = keep * vec3(dbu[i] * vw, bu[i] * dbv[j] * bw[k], bu[i] * bv[j] * dbw[k]);
            g += outerProduct(d, gradient);
        }
    }
}

// The exact FFD: all weights from the Bernstein basis, normals from its gradient.
Deformed blend_exact(vec3 x, vec3 n) {
    vec3 uvw = (LATTICE_TO_LOCAL * vec4(x, 1.0)).xyz;
    if (OUTSIDE == OUTSIDE_FIXED && (any(lessThan(uvw, vec3(0.0))) || any(greaterThan(uvw, vec3(1.0))))) {
        // PyGeM's rule: outside the box nothing moves.
        return Deformed(x, n, mat3(1.0));
    }
    if (BASIS_U != BASIS_BEZIER && BASIS_V != BASIS_BEZIER && BASIS_W != BASIS_BEZIER) {
        return blend_local(x, n, uvw);
    }
    float bu[TERMS], dbu[TERMS], bv[TERMS], dbv[TERMS], bw[TERMS], dbw[TERMS];
    axis_basis(BASIS_U, NX, uvw.x, bu, dbu);
    axis_basis(BASIS_V, NY, uvw.y, bv, dbv);
    axis_basis(BASIS_W, NZ, uvw.z, bw, dbw);
    if (STRENGTH != 1.0) {
        // Every displacement scales, so every weight and gradient does.
        [[unroll]] for (int i = 0; i < NX; ++i) {
            bu[i] *= STRENGTH;
            dbu[i] *= STRENGTH;
        }
    }
    vec3 p = x;
    if (!MATRIX_PALETTE && NORMALS != NORMALS_JACOBIAN) {
        // Displacements only and no gradient: contract the tensor product axis by axis, as the
        // CPU kernel does, p = x + sum_k sum_j bv[j] bw[k] sum_i bu[i] d[i,j,k]. Measured on
        // lavapipe: half the cost of the per-CV sums below.
        float pos[TERMS], neg[TERMS];
        [[unroll]] for (int i = 0; i < NX; ++i) {
            pos[i] = max(bu[i], 0.0);
            neg[i] = min(bu[i], 0.0);
        }
        if (UNROLL_CVS) {
            [[unroll]] for (int k = 0; k < NZ; ++k) {
                [[unroll]] for (int j = 0; j < NY; ++j) {
                    p += contracted_row(j, k, x, bu, pos, neg, bv, bw);
                }
            }
        } else {
            for (int k = 0; k < NZ; ++k) {
                for (int j = 0; j < NY; ++j) {
                    p += contracted_row(j, k, x, bu, pos, neg, bv, bw);
                }
            }
        }
        return Deformed(p, n, mat3(1.0));
    }
    mat3 b = mat3(0.0);
    mat3 g = mat3(0.0); // sum of displacement (x) d(w)/d(u,v,w)
    if (UNROLL_CVS) {
        [[unroll]] for (int k = 0; k < NZ; ++k) {
            [[unroll]] for (int j = 0; j < NY; ++j) {
                add_exact_row(j, k, x, bu, dbu, bv, dbv, bw, dbw, p, b, g);
            }
        }
    } else {
        for (int k = 0; k < NZ; ++k) {
            for (int j = 0; j < NY; ++j) {
                add_exact_row(j, k, x, bu, dbu, bv, dbv, bw, dbw, p, b, g);
            }
        }
    }
    return with_normal(p, n, b, g);
}

#ifdef FULL_WEIGHT
// All stored weights (FULL_WEIGHT(i) is defined by the including shader).
Deformed blend_full(vec3 x, vec3 n) {
    bool blend_linear = MATRIX_PALETTE && NORMALS == NORMALS_BLENDED;
    vec3 p = x;
    mat3 b = mat3(0.0);
    int count = FULL_SPARSE ? 64 : CV_COUNT;
    [[unroll]] for (int s = 0; s < count; ++s) {
        int i = FULL_SPARSE ? int(floatBitsToUint(FULL_WEIGHT(2 * s))) : s;
        float w = FULL_SPARSE ? FULL_WEIGHT(2 * s + 1) : FULL_WEIGHT(s);
        p += w * (FULL_SPARSE ? cv_displacement(i, x) : cv_displacement_fixed(i, x));
        if (blend_linear) {
            b += w * cv_linear_minus_identity(i);
        }
    }
    vec3 normal = blend_linear ? unit_or(cofactor_times(mat3(1.0) + b, n), n) : n;
    return Deformed(p, normal, mat3(1.0) + b);
}
#endif

// The skin step of a skinned mesh (its lattice rides a bone): the lattice part, already carried
// by its bone through the composed CV matrices, scaled by the lattice bone's share 1 − Σ, plus
// the other bones' linear-blend skinning (palette entries CV_COUNT + bone, see
// src/skeleton/layer.rs). Pruned modes need none: their weights already include the bones.
Deformed skin_step(vec3 x, vec3 n, Deformed lattice_part, uvec4 bones0, vec4 weights0,
                   uvec4 bones1, vec4 weights1) {
    float share = 1.0 - dot(weights0, vec4(1.0)) - dot(weights1, vec4(1.0));
    vec3 p = x + share * (lattice_part.position - x);
    mat3 m = share * lattice_part.linear;
    [[unroll]] for (int s = 0; s < 8; ++s) {
        float w = s < 4 ? weights0[s] : weights1[s - 4];
        if (w > 0.0) {
            mat4 bone = palette.cv[palette_base + int(s < 4 ? bones0[s] : bones1[s - 4])];
            p += w * ((bone * vec4(x, 1.0)).xyz - x);
            m += w * mat3(bone);
        }
    }
    vec3 normal = NORMALS == NORMALS_REST ? n : unit_or(cofactor_times(m, n), n);
    return Deformed(p, normal, m);
}
