// The lattice deformation shared by the vertex shader and the compute pre-pass: the GPU side
// of src/ffd/deform.rs, with the same formula x' = x + sum w_i (M_i x - x) and the same normal
// rules (cofactor of the blended linear part, or of the Jacobian). Mirrors: LatticeUniforms in
// src/render/uniforms.rs; the specialisation constant ids in src/render/pipelines.rs.

layout(constant_id = 0) const int NORMALS = 0;          // 0 rest, 1 blended, 2 jacobian
layout(constant_id = 1) const bool MATRIX_PALETTE = false; // false: vec4 displacements only
layout(constant_id = 2) const int CV_COUNT = 64;
layout(constant_id = 3) const int NX = 4;
layout(constant_id = 4) const int NY = 4;
layout(constant_id = 5) const int NZ = 4;
layout(constant_id = 6) const int OUTSIDE = 0;          // 0 clamp, 1 extrapolate, 2 lander
layout(constant_id = 7) const bool IMPLICIT_LAST = true; // last top-K weight = 1 - sum of others
layout(constant_id = 8) const int TOP_K = 4;            // compute pre-pass: 4 or 8
// The largest of NX, NY, NZ: local arrays are sized by it, so a cubic lattice's basis lives in
// registers rather than in 16-entry scratch arrays.
layout(constant_id = 11) const int TERMS = 4;
// Skinned meshes: the bones' skinning matrices follow the CV (or inner-joint) block of the
// palette, at CV_COUNT + bone (see src/skeleton/layer.rs).
layout(constant_id = 13) const int BONE_COUNT = 0;
const int PALETTE_SIZE = CV_COUNT + BONE_COUNT;

const int NORMALS_REST = 0;
const int NORMALS_BLENDED = 1;
const int NORMALS_JACOBIAN = 2;
const int OUTSIDE_CLAMP = 0;
const int OUTSIDE_LANDER = 2;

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

struct Deformed {
    vec3 position;
    vec3 normal;
    // The map's linear part the normal came from: I + Σ w(A − I) for blended normals, the
    // Jacobian for Jacobian normals, I for rest normals (the skin step blends it with bones').
    mat3 linear;
};

vec3 cv_displacement(int i, vec3 x) {
    if (MATRIX_PALETTE) {
        return (palette.cv[i] * vec4(x, 1.0)).xyz - x;
    }
    return displacement.d[i].xyz;
}

mat3 cv_linear_minus_identity(int i) {
    return mat3(palette.cv[i]) - mat3(1.0);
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
    for (int s = 0; s < count; ++s) {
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
    for (int i = 1; i <= degree; ++i) {
        tp[i] = tp[i - 1] * t;
        sp[i] = sp[i - 1] * s;
    }
    // Binomials by C(n, i+1) = C(n, i) (n - i) / (i + 1): exact in f32 for n <= 15.
    float c = 1.0;
    float c_lower = 1.0;
    int lower = degree - 1;
    float previous_lower = 0.0;
    for (int i = 0; i <= degree; ++i) {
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

// One axis of (u, v, w) after the outside policy.
void axis_basis(int degree, float t, out float value[TERMS], out float slope[TERMS]) {
    bool clamped = OUTSIDE == OUTSIDE_CLAMP && (t < 0.0 || t > 1.0);
    bernstein(degree, clamped ? clamp(t, 0.0, 1.0) : t, value, slope);
    if (clamped) {
        for (int i = 0; i <= degree; ++i) {
            slope[i] = 0.0;
        }
    }
}

// The exact FFD: all weights from the Bernstein basis, normals from its gradient.
Deformed blend_exact(vec3 x, vec3 n) {
    vec3 uvw = (lattice.to_local * vec4(x, 1.0)).xyz;
    float bu[TERMS], dbu[TERMS], bv[TERMS], dbv[TERMS], bw[TERMS], dbw[TERMS];
    axis_basis(NX - 1, uvw.x, bu, dbu);
    axis_basis(NY - 1, uvw.y, bv, dbv);
    axis_basis(NZ - 1, uvw.z, bw, dbw);
    bool blend_linear = MATRIX_PALETTE && NORMALS != NORMALS_REST;
    vec3 p = x;
    if (!MATRIX_PALETTE && NORMALS != NORMALS_JACOBIAN) {
        // Displacements only and no gradient: contract the tensor product axis by axis, as the
        // CPU kernel does, p = x + sum_k sum_j bv[j] bw[k] sum_i bu[i] d[i,j,k]. The demo's rule
        // (skip negative weights) keeps, in each row, the u terms whose sign matches the row's
        // v-w weight. Measured on lavapipe: half the cost of the per-CV loop below.
        float pos[TERMS], neg[TERMS];
        for (int i = 0; i < NX; ++i) {
            pos[i] = max(bu[i], 0.0);
            neg[i] = min(bu[i], 0.0);
        }
        for (int k = 0; k < NZ; ++k) {
            for (int j = 0; j < NY; ++j) {
                float vw = bv[j] * bw[k];
                vec3 row = vec3(0.0);
                int base = NX * (j + NY * k);
                for (int i = 0; i < NX; ++i) {
                    float u = OUTSIDE == OUTSIDE_LANDER ? (vw > 0.0 ? pos[i] : neg[i]) : bu[i];
                    row += u * displacement.d[base + i].xyz;
                }
                p += vw * row;
            }
        }
        return Deformed(p, n, mat3(1.0));
    }
    mat3 b = mat3(0.0);
    mat3 g = mat3(0.0); // sum of displacement (x) d(w)/d(u,v,w)
    for (int k = 0; k < NZ; ++k) {
        for (int j = 0; j < NY; ++j) {
            float vw = bv[j] * bw[k];
            for (int i = 0; i < NX; ++i) {
                float w = bu[i] * vw;
                if (OUTSIDE == OUTSIDE_LANDER && w < 0.0) {
                    continue;
                }
                int index = i + NX * (j + NY * k);
                vec3 d = cv_displacement(index, x);
                p += w * d;
                if (blend_linear) {
                    b += w * cv_linear_minus_identity(index);
                }
                if (NORMALS == NORMALS_JACOBIAN) {
                    vec3 gradient = vec3(dbu[i] * vw, bu[i] * dbv[j] * bw[k], bu[i] * bv[j] * dbw[k]);
                    g += outerProduct(d, gradient);
                }
            }
        }
    }
    vec3 normal = n;
    mat3 linear = mat3(1.0) + b;
    if (NORMALS == NORMALS_BLENDED && MATRIX_PALETTE) {
        normal = unit_or(cofactor_times(linear, n), n);
    } else if (NORMALS == NORMALS_JACOBIAN) {
        linear += g * transpose(mat3(lattice.to_world_gradient));
        normal = unit_or(cofactor_times(linear, n), n);
    }
    return Deformed(p, normal, linear);
}

#ifdef FULL_WEIGHT
// All stored weights (FULL_WEIGHT(i) is defined by the including shader).
Deformed blend_full(vec3 x, vec3 n) {
    bool blend_linear = MATRIX_PALETTE && NORMALS == NORMALS_BLENDED;
    vec3 p = x;
    mat3 b = mat3(0.0);
    for (int i = 0; i < CV_COUNT; ++i) {
        float w = FULL_WEIGHT(i);
        if (w == 0.0) {
            continue;
        }
        p += w * cv_displacement(i, x);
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
Deformed skin_step(vec3 x, vec3 n, Deformed lattice_part, uvec4 bones, vec4 bone_weights) {
    float share = 1.0 - (bone_weights.x + bone_weights.y + bone_weights.z + bone_weights.w);
    vec3 p = x + share * (lattice_part.position - x);
    mat3 m = share * lattice_part.linear;
    for (int s = 0; s < 4; ++s) {
        float w = bone_weights[s];
        if (w > 0.0) {
            mat4 bone = palette.cv[bones[s]];
            p += w * ((bone * vec4(x, 1.0)).xyz - x);
            m += w * mat3(bone);
        }
    }
    vec3 normal = NORMALS == NORMALS_REST ? n : unit_or(cofactor_times(m, n), n);
    return Deformed(p, normal, m);
}
