//! The windowed kernel's windows (one axis's basis in every lane) and their contraction:
//! Σ w·c over one window's CVs for all eight lanes, the coefficients broadcast, portable (with
//! the derivative sums and the lander rule) and with AVX2 and FMA. Every lane sums in the same
//! fixed order whichever path runs.

use crate::ffd::basis::Real;
use crate::ffd::kernel::{LANES, Lane, fmadd, mul, splat};

/// One axis's basis in every lane: the window's first point (before the index clamp) and the
/// values and derivatives of its points.
pub(crate) struct AxisWindow<F, const TERMS: usize> {
    pub(super) start: [i32; LANES],
    pub(super) len: usize,
    pub(super) value: [Lane<F>; TERMS],
    pub(super) slope: [Lane<F>; TERMS],
}

impl<F: Real, const TERMS: usize> AxisWindow<F, TERMS> {
    #[inline(always)]
    pub(super) fn zero() -> Self {
        Self {
            start: [0; LANES],
            len: 0,
            value: [splat(F::ZERO); TERMS],
            slope: [splat(F::ZERO); TERMS],
        }
    }
}

/// The float types with a fused contraction of their own on x86-64: f32 ([`contract_avx2`])
/// and f64 ([`contract_avx2_f64`]).
pub(crate) trait Fused: Real {
    /// Σ w·c into `out` with the fused build where this type has one; false where it has none
    /// (the caller then sums portably).
    fn contract_fused<const PLANES: usize, const TERMS: usize>(
        coefficients: &[[Self; PLANES]],
        block: &WindowBlock<TERMS>,
        windows: &[AxisWindow<Self, TERMS>; 3],
        out: &mut [Lane<Self>; PLANES],
    ) -> bool;
}

impl Fused for f32 {
    #[inline(always)]
    fn contract_fused<const PLANES: usize, const TERMS: usize>(
        coefficients: &[[f32; PLANES]],
        block: &WindowBlock<TERMS>,
        windows: &[AxisWindow<f32, TERMS>; 3],
        out: &mut [Lane; PLANES],
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: callers ask for the fused sum only where they checked AVX2 and FMA.
            unsafe { contract_avx2(coefficients, block, windows, out) };
            true
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (coefficients, block, windows, out);
            false
        }
    }
}

impl Fused for f64 {
    #[inline(always)]
    fn contract_fused<const PLANES: usize, const TERMS: usize>(
        coefficients: &[[f64; PLANES]],
        block: &WindowBlock<TERMS>,
        windows: &[AxisWindow<f64, TERMS>; 3],
        out: &mut [Lane<f64>; PLANES],
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: callers ask for the fused sum only where they checked AVX2 and FMA.
            unsafe { contract_avx2_f64(coefficients, block, windows, out) };
            true
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (coefficients, block, windows, out);
            false
        }
    }
}

/// One batch's contraction: its coefficients, windows and how to sum.
pub(super) struct Contraction<'a, F, const PLANES: usize, const TERMS: usize> {
    pub(super) coefficients: &'a [[F; PLANES]],
    pub(super) dims: [usize; 3],
    pub(super) windows: &'a [AxisWindow<F, TERMS>; 3],
    /// AVX2 and FMA checked, no derivatives, no lander rule: [`Fused::contract_fused`].
    pub(super) fused: bool,
    pub(super) jacobian: bool,
    pub(super) skip_negative: bool,
}

impl<F: Fused, const PLANES: usize, const TERMS: usize> Contraction<'_, F, PLANES, TERMS> {
    /// Sums the window starting at `start` over every lane into `out`. A function, not a
    /// closure, so that inlined into the AVX2 build it keeps that build's target features.
    #[inline(always)]
    pub(super) fn run(&self, start: [i32; 3], out: &mut Sums<F, PLANES>) {
        let block = WindowBlock::new(self.dims, self.windows, start);
        let (coefficients, windows) = (self.coefficients, self.windows);
        if self.fused && F::contract_fused(coefficients, &block, windows, &mut out.acc) {
            return;
        }
        if self.jacobian {
            contract::<F, PLANES, TERMS, true>(
                coefficients,
                &block,
                windows,
                self.skip_negative,
                out,
            );
        } else {
            contract::<F, PLANES, TERMS, false>(
                coefficients,
                &block,
                windows,
                self.skip_negative,
                out,
            );
        }
    }
}

/// The CVs of one window, indices clamped to the lattice: the x index of each slot, and the
/// offsets of each y and z slot's rows, so row (j, k) starts at CV `rows_y[j] + rows_z[k]`.
pub(crate) struct WindowBlock<const TERMS: usize> {
    columns: [usize; TERMS],
    rows_y: [usize; TERMS],
    rows_z: [usize; TERMS],
    lens: [usize; 3],
}

impl<const TERMS: usize> WindowBlock<TERMS> {
    #[inline(always)]
    fn new<F>(dims: [usize; 3], windows: &[AxisWindow<F, TERMS>; 3], start: [i32; 3]) -> Self {
        let lens = [windows[0].len, windows[1].len, windows[2].len];
        let index = |axis: usize, slot: usize| {
            (start[axis] + slot as i32).clamp(0, dims[axis] as i32 - 1) as usize
        };
        let mut block = Self {
            columns: [0; TERMS],
            rows_y: [0; TERMS],
            rows_z: [0; TERMS],
            lens,
        };
        for slot in 0..lens[0] {
            block.columns[slot] = index(0, slot);
        }
        for slot in 0..lens[1] {
            block.rows_y[slot] = dims[0] * index(1, slot);
        }
        for slot in 0..lens[2] {
            block.rows_z[slot] = dims[0] * dims[1] * index(2, slot);
        }
        block
    }
}

/// What a contraction sums: Σ w·c, then its derivatives along u, v, w (Jacobian only).
pub(super) struct Sums<F, const PLANES: usize> {
    pub(super) acc: [Lane<F>; PLANES],
    pub(super) acc_u: [Lane<F>; PLANES],
    pub(super) acc_v: [Lane<F>; PLANES],
    pub(super) acc_w: [Lane<F>; PLANES],
}

impl<F: Real, const PLANES: usize> Sums<F, PLANES> {
    #[inline(always)]
    pub(super) fn zero() -> Self {
        let zero = [splat(F::ZERO); PLANES];
        Self {
            acc: zero,
            acc_u: zero,
            acc_v: zero,
            acc_w: zero,
        }
    }

    /// Lane `l` of `other`'s sums into this one's (the derivatives' only with `jacobian`).
    #[inline(always)]
    pub(super) fn take_lane(&mut self, other: &Self, l: usize, jacobian: bool) {
        for p in 0..PLANES {
            self.acc[p][l] = other.acc[p][l];
        }
        if jacobian {
            for p in 0..PLANES {
                self.acc_u[p][l] = other.acc_u[p][l];
                self.acc_v[p][l] = other.acc_v[p][l];
                self.acc_w[p][l] = other.acc_w[p][l];
            }
        }
    }
}

/// Σ w·c over a window's CVs, CV by CV (and the derivative weights' sums when `JACOBIAN`),
/// portable.
#[inline(always)]
fn contract<F: Real, const PLANES: usize, const TERMS: usize, const JACOBIAN: bool>(
    coefficients: &[[F; PLANES]],
    block: &WindowBlock<TERMS>,
    [bu, bv, bw]: &[AxisWindow<F, TERMS>; 3],
    skip_negative: bool,
    out: &mut Sums<F, PLANES>,
) {
    let Sums {
        acc,
        acc_u,
        acc_v,
        acc_w,
    } = out;
    *acc = [splat(F::ZERO); PLANES];
    if JACOBIAN {
        *acc_u = [splat(F::ZERO); PLANES];
        *acc_v = [splat(F::ZERO); PLANES];
        *acc_w = [splat(F::ZERO); PLANES];
    }
    let [nu, nv, nw] = block.lens;
    for k in 0..nw {
        for j in 0..nv {
            let row = block.rows_y[j] + block.rows_z[k];
            let vw = mul(bv.value[j], bw.value[k]);
            let (dvw, vdw) = if JACOBIAN {
                (mul(bv.slope[j], bw.value[k]), mul(bv.value[j], bw.slope[k]))
            } else {
                (vw, vw)
            };
            for i in 0..nu {
                let c = &coefficients[row + block.columns[i]];
                let mut w = mul(bu.value[i], vw);
                let mut alive = splat(F::ONE);
                if skip_negative {
                    for l in 0..LANES {
                        if w[l] < F::ZERO {
                            w[l] = F::ZERO;
                            alive[l] = F::ZERO;
                        }
                    }
                }
                for p in 0..PLANES {
                    acc[p] = fmadd(w, c[p], acc[p]);
                }
                if JACOBIAN {
                    let wu = mul(mul(bu.slope[i], vw), alive);
                    let wv = mul(mul(bu.value[i], dvw), alive);
                    let ww = mul(mul(bu.value[i], vdw), alive);
                    for p in 0..PLANES {
                        acc_u[p] = fmadd(wu, c[p], acc_u[p]);
                        acc_v[p] = fmadd(wv, c[p], acc_v[p]);
                        acc_w[p] = fmadd(ww, c[p], acc_w[p]);
                    }
                }
            }
        }
    }
}

/// Σ w·c over a window's CVs with AVX2 and FMA, row by row as Σ_jk v_j·w_k·(Σ_i u_i·c_ijk), as
/// the Bézier kernel's `accumulate_avx2` does (rows' inner sums overlap instead of waiting on one
/// accumulator).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn contract_avx2<const PLANES: usize, const TERMS: usize>(
    coefficients: &[[f32; PLANES]],
    block: &WindowBlock<TERMS>,
    [bu, bv, bw]: &[AxisWindow<f32, TERMS>; 3],
    out: &mut [Lane; PLANES],
) {
    use std::arch::x86_64::*;
    // SAFETY: a Lane is 8 contiguous f32s, exactly what an unaligned 256-bit load reads, and
    // this function only runs where AVX2 is present (its target_feature).
    let load = |lane: &Lane| unsafe { _mm256_loadu_ps(lane.as_ptr()) };
    let zero = _mm256_setzero_ps();
    let [nu, nv, nw] = block.lens;
    let mut u = [zero; TERMS];
    for (slot, lane) in u.iter_mut().zip(&bu.value).take(nu) {
        *slot = load(lane);
    }
    let mut acc = [zero; PLANES];
    let full = block.lens == [TERMS; 3];
    let first_column = block.columns[0];
    // A window clear of the lattice's x ends reads each row's CVs as one slice.
    let contiguous = block.columns[nu - 1] == first_column + nu - 1;
    if full && contiguous {
        // The common cubic case: constant trip counts and one bounds check a row, so the
        // whole contraction unrolls into broadcasts and fused multiply-adds.
        for k in 0..TERMS {
            let w_k = load(&bw.value[k]);
            for j in 0..TERMS {
                let first = block.rows_y[j] + block.rows_z[k] + first_column;
                let Some(row) = coefficients.get(first..first + TERMS) else {
                    continue;
                };
                let vw = _mm256_mul_ps(load(&bv.value[j]), w_k);
                let mut inner = [zero; PLANES];
                for i in 0..TERMS {
                    for p in 0..PLANES {
                        inner[p] = _mm256_fmadd_ps(u[i], _mm256_set1_ps(row[i][p]), inner[p]);
                    }
                }
                for p in 0..PLANES {
                    acc[p] = _mm256_fmadd_ps(vw, inner[p], acc[p]);
                }
            }
        }
    } else {
        for k in 0..nw {
            let w_k = load(&bw.value[k]);
            for j in 0..nv {
                let row = &coefficients[block.rows_y[j] + block.rows_z[k]..];
                let vw = _mm256_mul_ps(load(&bv.value[j]), w_k);
                let mut inner = [zero; PLANES];
                for i in 0..nu {
                    let c = &row[block.columns[i]];
                    for p in 0..PLANES {
                        inner[p] = _mm256_fmadd_ps(u[i], _mm256_set1_ps(c[p]), inner[p]);
                    }
                }
                for p in 0..PLANES {
                    acc[p] = _mm256_fmadd_ps(vw, inner[p], acc[p]);
                }
            }
        }
    }
    for p in 0..PLANES {
        // SAFETY: `out[p]` is eight f32s.
        unsafe { _mm256_storeu_ps(out[p].as_mut_ptr(), acc[p]) };
    }
}

/// [`contract_avx2`] in f64: a lane's eight values are two registers of four, each CV's
/// coefficient broadcast once for both.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn contract_avx2_f64<const PLANES: usize, const TERMS: usize>(
    coefficients: &[[f64; PLANES]],
    block: &WindowBlock<TERMS>,
    [bu, bv, bw]: &[AxisWindow<f64, TERMS>; 3],
    out: &mut [Lane<f64>; PLANES],
) {
    use std::arch::x86_64::*;
    // SAFETY: a Lane<f64> is 8 contiguous f64s, two unaligned 256-bit loads, and this function
    // only runs where AVX2 is present (its target_feature).
    let load = |lane: &Lane<f64>| unsafe {
        [
            _mm256_loadu_pd(lane.as_ptr()),
            _mm256_loadu_pd(lane.as_ptr().add(4)),
        ]
    };
    let zero = [_mm256_setzero_pd(); 2];
    let [nu, nv, nw] = block.lens;
    let mut u = [zero; TERMS];
    for (slot, lane) in u.iter_mut().zip(&bu.value).take(nu) {
        *slot = load(lane);
    }
    let mut acc = [zero; PLANES];
    for k in 0..nw {
        let w_k = load(&bw.value[k]);
        for j in 0..nv {
            let row = &coefficients[block.rows_y[j] + block.rows_z[k]..];
            let v_j = load(&bv.value[j]);
            let vw = [_mm256_mul_pd(v_j[0], w_k[0]), _mm256_mul_pd(v_j[1], w_k[1])];
            let mut inner = [zero; PLANES];
            for i in 0..nu {
                let c = &row[block.columns[i]];
                for p in 0..PLANES {
                    let c = _mm256_set1_pd(c[p]);
                    inner[p] = [
                        _mm256_fmadd_pd(u[i][0], c, inner[p][0]),
                        _mm256_fmadd_pd(u[i][1], c, inner[p][1]),
                    ];
                }
            }
            for p in 0..PLANES {
                acc[p] = [
                    _mm256_fmadd_pd(vw[0], inner[p][0], acc[p][0]),
                    _mm256_fmadd_pd(vw[1], inner[p][1], acc[p][1]),
                ];
            }
        }
    }
    for p in 0..PLANES {
        // SAFETY: `out[p]` is eight f64s.
        unsafe {
            _mm256_storeu_pd(out[p].as_mut_ptr(), acc[p][0]);
            _mm256_storeu_pd(out[p].as_mut_ptr().add(4), acc[p][1]);
        }
    }
}
