//! The fast deformer's kernel: eight vertices at a time, one per SIMD lane.
//!
//! For a batch of eight rest vertices it evaluates (u, v, w), the three Bernstein bases (and
//! their derivatives when Jacobian normals are wanted) lane by lane, then walks the CVs once,
//! forming each CV's weight in all eight lanes and accumulating the blended coefficients:
//! x' = x + Σ w·b (translation-only palettes, 3 coefficients per CV) or
//! x' = x + (Σ w·(A − I))·x + Σ w·b (affine palettes, 12 coefficients per CV).
//! Every loop is over fixed-size `[f32; LANES]` arrays, so the compiler vectorises it; on x86-64
//! the same code is also compiled with AVX2 and FMA and chosen at run time, and the CV loop of
//! that build (without Jacobian normals) uses AVX2 intrinsics directly. Each lane's result
//! depends only on its vertex, in a fixed order, so output does not depend on batching or
//! thread count (FMA and non-FMA builds may differ in the last bit; one machine always uses one).

pub use super::basis::BEZIER_TERMS as GENERAL_TERMS;
use super::basis::{BEZIER_TERMS as MAX_TERMS, MAX_DEGREE, Real, binomial};
use super::lattice::OutsidePolicy;

pub const LANES: usize = 8;
/// One value per lane, in `F` (f32 unless said otherwise).
pub(super) type Lane<F = f32> = [F; LANES];

/// What the kernel needs to know about the lattice, in `F`.
#[derive(Debug, Clone)]
pub struct KernelLattice<F = f32> {
    pub dims: [usize; 3],
    /// Rows of the world-to-frame rotation (Rᵀ).
    pub inverse_rotation: [[F; 3]; 3],
    /// World gradient from (u, v, w) derivatives: columns of R·diag(1/extent).
    pub gradient: [[F; 3]; 3],
    pub min: [F; 3],
    pub inverse_extent: [F; 3],
    pub outside: OutsidePolicy,
    /// Binomial coefficients per axis for degree n and n − 1.
    binomials: [[F; MAX_TERMS]; 3],
    lower_binomials: [[F; MAX_TERMS]; 3],
}

impl<F: Real> KernelLattice<F> {
    #[must_use]
    pub fn new(lattice: &super::Lattice) -> Self {
        let r = lattice.axes();
        let inverse_extent = lattice.extent.recip();
        let mut binomials = [[F::ZERO; MAX_TERMS]; 3];
        let mut lower_binomials = [[F::ZERO; MAX_TERMS]; 3];
        for axis in 0..3 {
            let degree = (lattice.dims[axis] - 1).clamp(1, MAX_DEGREE);
            for i in 0..=degree {
                binomials[axis][i] = F::from_f64(binomial(degree, i));
                lower_binomials[axis][i] = F::from_f64(binomial(degree - 1, i));
            }
        }
        let f = F::from_f64;
        let column = |c: glam::DVec3, s: f64| [f(c.x * s), f(c.y * s), f(c.z * s)];
        Self {
            dims: lattice.dims,
            inverse_rotation: [r.x_axis, r.y_axis, r.z_axis].map(|c| [f(c.x), f(c.y), f(c.z)]),
            gradient: [
                column(r.x_axis, inverse_extent.x),
                column(r.y_axis, inverse_extent.y),
                column(r.z_axis, inverse_extent.z),
            ],
            min: lattice.min.to_array().map(f),
            inverse_extent: inverse_extent.to_array().map(f),
            outside: lattice.outside,
            binomials,
            lower_binomials,
        }
    }
}

/// Eight vertices in, eight out: positions and normals as lane arrays.
#[derive(Debug, Clone, Copy, Default)]
pub struct Batch<F = f32> {
    pub position: [Lane<F>; 3],
    pub normal: [Lane<F>; 3],
}

/// The normals the kernel computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelNormals {
    Keep,
    Blended,
    Jacobian,
}

#[inline(always)]
pub(super) fn splat<F: Copy>(v: F) -> Lane<F> {
    [v; LANES]
}

#[inline(always)]
pub(super) fn mul<F: Real>(a: Lane<F>, b: Lane<F>) -> Lane<F> {
    let mut out = [F::ZERO; LANES];
    for l in 0..LANES {
        out[l] = a[l] * b[l];
    }
    out
}

/// a·b + c per lane (b a scalar). A multiply and an add, not a fused multiply-add: Rust does
/// not contract them, so every build computes the same result.
#[inline(always)]
pub(super) fn fmadd<F: Real>(a: Lane<F>, b: F, c: Lane<F>) -> Lane<F> {
    let mut out = [F::ZERO; LANES];
    for l in 0..LANES {
        out[l] = a[l] * b + c[l];
    }
    out
}

/// (u, v, w) = (Rᵀ·x − min) / extent of every lane's position `x`.
#[inline(always)]
pub(super) fn box_coordinates<F: Real>(
    lattice: &KernelLattice<F>,
    x: &[Lane<F>; 3],
) -> [Lane<F>; 3] {
    let mut uvw = [splat(F::ZERO); 3];
    for (axis, out) in uvw.iter_mut().enumerate() {
        let row = lattice.inverse_rotation[axis];
        for l in 0..LANES {
            let frame = row[0] * x[0][l] + row[1] * x[1][l] + row[2] * x[2][l];
            out[l] = (frame - lattice.min[axis]) * lattice.inverse_extent[axis];
        }
    }
    uvw
}

/// One axis's basis values (and derivatives) in every lane. `TERMS` bounds the degree + 1.
#[inline(always)]
pub(super) fn axis_basis<F: Real, const TERMS: usize>(
    lattice: &KernelLattice<F>,
    axis: usize,
    t: &Lane<F>,
    derivatives: bool,
    value: &mut [Lane<F>; TERMS],
    slope: &mut [Lane<F>; TERMS],
) {
    let degree = lattice.dims[axis] - 1;
    let mut t = *t;
    let mut keep = splat(F::ONE);
    if lattice.outside == OutsidePolicy::Clamp {
        for l in 0..LANES {
            // Outside 0..=1 exactly where the clamp moves t: selects, not branches, so the
            // loop stays vectorised (a NaN t, which a checked mesh never has, becomes 0).
            let clamped = t[l].max(F::ZERO).min(F::ONE);
            if clamped != t[l] {
                keep[l] = F::ZERO;
            }
            t[l] = clamped;
        }
    }
    let mut s = splat(F::ZERO);
    for l in 0..LANES {
        s[l] = F::ONE - t[l];
    }
    // The cubic case with the degree a constant: the same arithmetic, fully unrolled in
    // registers instead of loops over a run-time degree through stack arrays.
    if degree == 3 && TERMS >= 4 {
        bernstein_lanes(lattice, axis, 3, &t, &s, &keep, derivatives, value, slope);
    } else {
        bernstein_lanes(
            lattice,
            axis,
            degree,
            &t,
            &s,
            &keep,
            derivatives,
            value,
            slope,
        );
    }
}

/// The degree-`degree` Bernstein values (and derivatives) at t = 1 − s, lane by lane.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn bernstein_lanes<F: Real, const TERMS: usize>(
    lattice: &KernelLattice<F>,
    axis: usize,
    degree: usize,
    t: &Lane<F>,
    s: &Lane<F>,
    keep: &Lane<F>,
    derivatives: bool,
    value: &mut [Lane<F>; TERMS],
    slope: &mut [Lane<F>; TERMS],
) {
    let mut tp = [splat(F::ONE); TERMS];
    let mut sp = [splat(F::ONE); TERMS];
    for k in 1..=degree {
        for l in 0..LANES {
            tp[k][l] = tp[k - 1][l] * t[l];
            sp[k][l] = sp[k - 1][l] * s[l];
        }
    }
    for i in 0..=degree {
        let c = lattice.binomials[axis][i];
        for l in 0..LANES {
            value[i][l] = c * tp[i][l] * sp[degree - i][l];
        }
    }
    if derivatives {
        let n = F::from_f64(degree as f64);
        let lower = degree - 1;
        let mut previous = splat(F::ZERO);
        for i in 0..=degree {
            let mut current = splat(F::ZERO);
            if i <= lower {
                let c = lattice.lower_binomials[axis][i];
                for l in 0..LANES {
                    current[l] = c * tp[i][l] * sp[lower - i][l];
                }
            }
            for l in 0..LANES {
                slope[i][l] = n * (previous[l] - current[l]) * keep[l];
            }
            previous = current;
        }
    }
}

/// Deforms one batch. `coefficients` holds `PLANES` values per CV: the translation (3) or the
/// nine entries of A − I (column-major) then the translation (12). `TERMS` is at least every
/// axis's CV count: 4 for the common cubic lattices, [`MAX_TERMS`] otherwise.
#[inline(always)]
#[must_use]
pub fn deform_batch<const PLANES: usize, const TERMS: usize>(
    lattice: &KernelLattice,
    coefficients: &[[f32; PLANES]],
    normals: KernelNormals,
    batch: &Batch,
    wide: bool,
) -> Batch {
    let jacobian = normals == KernelNormals::Jacobian;
    let uvw = box_coordinates(lattice, &batch.position);
    let mut bu = [splat(0.0); TERMS];
    let mut bv = [splat(0.0); TERMS];
    let mut bw = [splat(0.0); TERMS];
    let mut du = [splat(0.0); TERMS];
    let mut dv = [splat(0.0); TERMS];
    let mut dw = [splat(0.0); TERMS];
    axis_basis(lattice, 0, &uvw[0], jacobian, &mut bu, &mut du);
    axis_basis(lattice, 1, &uvw[1], jacobian, &mut bv, &mut dv);
    axis_basis(lattice, 2, &uvw[2], jacobian, &mut bw, &mut dw);
    let skip_negative = lattice.outside == OutsidePolicy::Lander;

    // Blended coefficients, and their derivatives along u, v, w for the Jacobian.
    let (acc, acc_u, acc_v, acc_w) = if jacobian {
        accumulate::<PLANES, TERMS, true>(
            lattice.dims,
            coefficients,
            skip_negative,
            [&bu, &bv, &bw],
            [&du, &dv, &dw],
        )
    } else {
        #[cfg(target_arch = "x86_64")]
        if wide {
            // SAFETY: `wide` is passed only by callers that checked AVX2 and FMA.
            let acc = unsafe {
                accumulate_avx2::<PLANES, TERMS>(
                    lattice.dims,
                    coefficients,
                    skip_negative,
                    &bu,
                    &bv,
                    &bw,
                )
            };
            let zero = [splat(0.0); PLANES];
            return finish(lattice, normals, batch, &acc, &zero, &zero, &zero);
        }
        accumulate::<PLANES, TERMS, false>(
            lattice.dims,
            coefficients,
            skip_negative,
            [&bu, &bv, &bw],
            [&du, &dv, &dw],
        )
    };
    finish(lattice, normals, batch, &acc, &acc_u, &acc_v, &acc_w)
}

/// Σ w·c over the CVs (and the derivative weights' sums when `JACOBIAN`), portable.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn accumulate<const PLANES: usize, const TERMS: usize, const JACOBIAN: bool>(
    dims: [usize; 3],
    coefficients: &[[f32; PLANES]],
    skip_negative: bool,
    [bu, bv, bw]: [&[Lane; TERMS]; 3],
    [du, dv, dw]: [&[Lane; TERMS]; 3],
) -> (
    [Lane; PLANES],
    [Lane; PLANES],
    [Lane; PLANES],
    [Lane; PLANES],
) {
    let [nx, ny, nz] = dims;
    let mut acc = [splat(0.0); PLANES];
    let mut acc_u = [splat(0.0); PLANES];
    let mut acc_v = [splat(0.0); PLANES];
    let mut acc_w = [splat(0.0); PLANES];
    // One row of nx CVs per (j, k), in index order; iterators keep bounds checks out.
    let mut rows = coefficients.chunks_exact(nx);
    for k in 0..nz {
        for j in 0..ny {
            let Some(row) = rows.next() else { break };
            let vw = mul(bv[j], bw[k]);
            let (dvw, vdw) = if JACOBIAN {
                (mul(dv[j], bw[k]), mul(bv[j], dw[k]))
            } else {
                (vw, vw)
            };
            for (i, (c, b)) in row.iter().zip(bu).enumerate() {
                let mut w = mul(*b, vw);
                let mut alive = splat(1.0);
                if skip_negative {
                    for l in 0..LANES {
                        if w[l] < 0.0 {
                            w[l] = 0.0;
                            alive[l] = 0.0;
                        }
                    }
                }
                for p in 0..PLANES {
                    acc[p] = fmadd(w, c[p], acc[p]);
                }
                if JACOBIAN {
                    let wu = mul(mul(du[i], vw), alive);
                    let wv = mul(mul(*b, dvw), alive);
                    let ww = mul(mul(*b, vdw), alive);
                    for p in 0..PLANES {
                        acc_u[p] = fmadd(wu, c[p], acc_u[p]);
                        acc_v[p] = fmadd(wv, c[p], acc_v[p]);
                        acc_w[p] = fmadd(ww, c[p], acc_w[p]);
                    }
                }
            }
        }
    }
    (acc, acc_u, acc_v, acc_w)
}

/// Σ w·c over the CVs with AVX2 and FMA, eight lanes per register. Row by row, as
/// Σ_jk v_j·w_k·(Σ_i u_i·c_ijk): a row's inner sums are independent of the running total, so
/// the fused multiply-adds overlap instead of waiting on one accumulator per coefficient (a
/// single chain of 64 dependent FMAs per coefficient was latency-bound). Fused and grouped
/// differently, so it may differ from the portable path in the last bits; it is fixed per
/// machine. The lander policy clips each CV's weight at zero, so it sums CV by CV.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn accumulate_avx2<const PLANES: usize, const TERMS: usize>(
    dims: [usize; 3],
    coefficients: &[[f32; PLANES]],
    skip_negative: bool,
    bu: &[Lane; TERMS],
    bv: &[Lane; TERMS],
    bw: &[Lane; TERMS],
) -> [Lane; PLANES] {
    use std::arch::x86_64::*;
    let [nx, ny, nz] = dims;
    // SAFETY: a Lane is 8 contiguous f32s, exactly what an unaligned 256-bit load reads, and
    // this function only runs where AVX2 is present (its target_feature).
    let load = |lane: &Lane| unsafe { _mm256_loadu_ps(lane.as_ptr()) };
    let zero = _mm256_setzero_ps();
    let mut acc = [zero; PLANES];
    let mut u = [zero; TERMS];
    for (slot, lane) in u.iter_mut().zip(bu) {
        *slot = load(lane);
    }
    let mut rows = coefficients.chunks_exact(nx);
    for w_k in bw.iter().take(nz) {
        let w_k = load(w_k);
        for v_j in bv.iter().take(ny) {
            let Some(row) = rows.next() else { break };
            let vw = _mm256_mul_ps(load(v_j), w_k);
            if skip_negative {
                for (c, u_i) in row.iter().zip(&u[..nx]) {
                    let w = _mm256_max_ps(_mm256_mul_ps(*u_i, vw), zero);
                    for p in 0..PLANES {
                        acc[p] = _mm256_fmadd_ps(w, _mm256_set1_ps(c[p]), acc[p]);
                    }
                }
                continue;
            }
            let mut inner = [zero; PLANES];
            for (c, u_i) in row.iter().zip(&u[..nx]) {
                for p in 0..PLANES {
                    inner[p] = _mm256_fmadd_ps(*u_i, _mm256_set1_ps(c[p]), inner[p]);
                }
            }
            for p in 0..PLANES {
                acc[p] = _mm256_fmadd_ps(vw, inner[p], acc[p]);
            }
        }
    }
    let mut out = [splat(0.0); PLANES];
    for p in 0..PLANES {
        // SAFETY: `out[p]` is eight f32s.
        unsafe { _mm256_storeu_ps(out[p].as_mut_ptr(), acc[p]) };
    }
    out
}

/// Positions and normals from the blended coefficients.
#[inline(always)]
pub(super) fn finish<F: Real, const PLANES: usize>(
    lattice: &KernelLattice<F>,
    normals: KernelNormals,
    batch: &Batch<F>,
    acc: &[Lane<F>; PLANES],
    acc_u: &[Lane<F>; PLANES],
    acc_v: &[Lane<F>; PLANES],
    acc_w: &[Lane<F>; PLANES],
) -> Batch<F> {
    let x = &batch.position;
    let affine = PLANES == 12;
    if normals == KernelNormals::Keep && !affine {
        // The article's case: positions move by Σ w·b, normals stay as stored.
        let mut out = *batch;
        for axis in 0..3 {
            for l in 0..LANES {
                out.position[axis][l] = x[axis][l] + acc[axis][l];
            }
        }
        return out;
    }
    let mut out = Batch::default();
    // Applies blended coefficients g to the rest position: the displacement Σ w·(M·x − x).
    let displacement = |g: &[Lane<F>; PLANES], l: usize| -> [F; 3] {
        if affine {
            let (px, py, pz) = (x[0][l], x[1][l], x[2][l]);
            [
                g[0][l] * px + g[3][l] * py + g[6][l] * pz + g[9][l],
                g[1][l] * px + g[4][l] * py + g[7][l] * pz + g[10][l],
                g[2][l] * px + g[5][l] * py + g[8][l] * pz + g[11][l],
            ]
        } else {
            [g[0][l], g[1][l], g[2][l]]
        }
    };
    for l in 0..LANES {
        let d = displacement(acc, l);
        for axis in 0..3 {
            out.position[axis][l] = x[axis][l] + d[axis];
        }
        let n = [batch.normal[0][l], batch.normal[1][l], batch.normal[2][l]];
        // The matrix whose cofactor maps the normal: B = I + Σ w(A − I), plus, for the
        // Jacobian, the displacement gradients K·Gᵀ (K's columns: ∂d/∂u, ∂d/∂v, ∂d/∂w).
        if normals == KernelNormals::Keep {
            // As stored, like the reference deformer: not renormalised.
            for (axis, value) in n.into_iter().enumerate() {
                out.normal[axis][l] = value;
            }
            continue;
        }
        let (zero, one) = (F::ZERO, F::ONE);
        let mut m = [[one, zero, zero], [zero, one, zero], [zero, zero, one]]; // columns
        if affine {
            for (c, column) in m.iter_mut().enumerate() {
                for (r, entry) in column.iter_mut().enumerate() {
                    *entry += acc[c * 3 + r][l];
                }
            }
        }
        let transformed = match normals {
            KernelNormals::Keep => n,
            KernelNormals::Blended if !affine => n,
            KernelNormals::Blended => cofactor_times(&m, n),
            KernelNormals::Jacobian => {
                let k = [
                    displacement(acc_u, l),
                    displacement(acc_v, l),
                    displacement(acc_w, l),
                ];
                // m += Σ_a k[a] ⊗ gradient[a]: column c gets k[a] · gradient[a][c].
                for (c, m_column) in m.iter_mut().enumerate() {
                    for (a, column) in k.iter().enumerate() {
                        let g = lattice.gradient[a][c];
                        for (entry, k_entry) in m_column.iter_mut().zip(column) {
                            *entry += *k_entry * g;
                        }
                    }
                }
                cofactor_times(&m, n)
            }
        };
        let length = (transformed[0] * transformed[0]
            + transformed[1] * transformed[1]
            + transformed[2] * transformed[2])
            .sqrt();
        let unit = if length > F::from_f64(1e-30) && length.is_finite() {
            [
                transformed[0] / length,
                transformed[1] / length,
                transformed[2] / length,
            ]
        } else {
            n
        };
        for (axis, value) in unit.into_iter().enumerate() {
            out.normal[axis][l] = value;
        }
    }
    out
}

#[inline(always)]
fn cross<F: Real>(a: [F; 3], b: [F; 3]) -> [F; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// cof(m)·n for a column-major m.
#[inline(always)]
fn cofactor_times<F: Real>(m: &[[F; 3]; 3], n: [F; 3]) -> [F; 3] {
    let (a, b, c) = (m[0], m[1], m[2]);
    let bc = cross(b, c);
    let ca = cross(c, a);
    let ab = cross(a, b);
    [
        bc[0] * n[0] + ca[0] * n[1] + ab[0] * n[2],
        bc[1] * n[0] + ca[1] * n[1] + ab[1] * n[2],
        bc[2] * n[0] + ca[2] * n[1] + ab[2] * n[2],
    ]
}
