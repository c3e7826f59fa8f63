//! The windowed kernel's windows (one axis's basis in every lane) and their contraction:
//! Σ w·c over one window's CVs for all eight lanes, the coefficients broadcast, portable (with
//! the derivative sums and the lander rule) and with AVX2 and FMA.
//!
//! A window that runs past an end of the lattice has slots on the same (clamped) point. The
//! coefficient grid repeats each local axis's end points ([`super::SupportLattice::grid`]), so
//! such a window reads the end point's coefficient in every slot beyond it and is contracted
//! whole, like any other: the reference's index clamp ([`crate::ffd::basis::evaluate_local`]
//! adds those slots' weights first instead, the same sum rounded otherwise). Every contraction
//! walks consecutive coefficients: row (j, k) of a window is `len[0]` entries in a row of the
//! grid. Every lane sums in the same fixed order whichever path runs.

use crate::ffd::basis::Real;
use crate::ffd::kernel::{LANES, Lane, fmadd, mul, splat};

/// One axis's basis in every lane: the window's first point (before the index clamp) and the
/// values and derivatives of its points.
#[derive(Clone, Copy)]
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

/// Where a window's coefficients are in the grid ([`super::SupportLattice::grid`]): its first
/// point on each axis and its points per axis.
pub(crate) struct WindowBlock {
    first: [usize; 3],
    lens: [usize; 3],
    /// Grid entries between consecutive points along y and z.
    strides: [usize; 2],
}

impl WindowBlock {
    /// The grid index of the window's point (0, j, k).
    #[inline(always)]
    fn row(&self, j: usize, k: usize) -> usize {
        self.first[0]
            + self.strides[0] * (self.first[1] + j)
            + self.strides[1] * (self.first[2] + k)
    }
}

/// The float types with a fused contraction of their own on x86-64: f32 ([`contract_avx2`])
/// and f64 ([`contract_avx2_f64`]).
pub(crate) trait Fused: Real {
    /// Σ w·c into `out` with the fused build where this type has one; false where it has none
    /// (the caller then sums portably).
    fn contract_fused<const PLANES: usize, const TERMS: usize>(
        coefficients: &[[Self; PLANES]],
        block: &WindowBlock,
        windows: &[AxisWindow<Self, TERMS>; 3],
        out: &mut [Lane<Self>; PLANES],
    ) -> bool;
}

impl Fused for f32 {
    #[inline(always)]
    fn contract_fused<const PLANES: usize, const TERMS: usize>(
        coefficients: &[[f32; PLANES]],
        block: &WindowBlock,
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
        block: &WindowBlock,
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
    /// The coefficient grid ([`super::SupportLattice::grid`]).
    pub(super) coefficients: &'a [[F; PLANES]],
    /// The lattice's CVs per axis, and the points the grid repeats beyond each end.
    pub(super) dims: [usize; 3],
    pub(super) pads: [usize; 3],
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
        let (dims, pads) = (self.dims, self.pads);
        let grid = [0, 1, 2].map(|axis| dims[axis] + 2 * pads[axis]);
        let mut block = WindowBlock {
            first: [0; 3],
            lens: [0; 3],
            strides: [grid[0], grid[0] * grid[1]],
        };
        for axis in 0..3 {
            // The grid repeats a local axis's end points: its window is read whole, as it
            // stands (its start is at least −pad, its end at most the last point + pad). A
            // Bézier or one-point axis has no pad and its window starts at 0.
            block.first[axis] = (start[axis] + pads[axis] as i32) as usize;
            block.lens[axis] = self.windows[axis].len;
        }
        let windows = self.windows;
        if self.fused && F::contract_fused(self.coefficients, &block, windows, &mut out.acc) {
            return;
        }
        if self.jacobian {
            contract::<F, PLANES, TERMS, true>(
                self.coefficients,
                &block,
                windows,
                self.skip_negative,
                out,
            );
        } else {
            contract::<F, PLANES, TERMS, false>(
                self.coefficients,
                &block,
                windows,
                self.skip_negative,
                out,
            );
        }
    }
}

/// What a contraction sums: Σ w·c, and for Jacobian normals its derivatives along u, v, w
/// (`None` otherwise, so a batch without them neither zeroes nor copies them).
pub(super) struct Sums<F, const PLANES: usize> {
    pub(super) acc: [Lane<F>; PLANES],
    pub(super) derivatives: Option<[[Lane<F>; PLANES]; 3]>,
}

impl<F: Real, const PLANES: usize> Sums<F, PLANES> {
    #[inline(always)]
    pub(super) fn zero(jacobian: bool) -> Self {
        let zero = [splat(F::ZERO); PLANES];
        Self {
            acc: zero,
            derivatives: jacobian.then_some([zero; 3]),
        }
    }

    /// Lane `l` of `other`'s sums into this one's (the derivatives' where both have them).
    #[inline(always)]
    pub(super) fn take_lane(&mut self, other: &Self, l: usize) {
        for p in 0..PLANES {
            self.acc[p][l] = other.acc[p][l];
        }
        if let (Some(mine), Some(theirs)) = (&mut self.derivatives, &other.derivatives) {
            for (mine, theirs) in mine.iter_mut().zip(theirs) {
                for p in 0..PLANES {
                    mine[p][l] = theirs[p][l];
                }
            }
        }
    }
}

/// Σ w·c over a window's CVs, CV by CV (and the derivative weights' sums when `JACOBIAN`),
/// portable.
#[inline(always)]
fn contract<F: Real, const PLANES: usize, const TERMS: usize, const JACOBIAN: bool>(
    coefficients: &[[F; PLANES]],
    block: &WindowBlock,
    [bu, bv, bw]: &[AxisWindow<F, TERMS>; 3],
    skip_negative: bool,
    out: &mut Sums<F, PLANES>,
) {
    let Sums { acc, derivatives } = out;
    let zero = [splat(F::ZERO); PLANES];
    *acc = zero;
    let mut derivatives = JACOBIAN.then(|| derivatives.insert([zero; 3]));
    let [nu, nv, nw] = block.lens;
    for k in 0..nw {
        for j in 0..nv {
            let first = block.row(j, k);
            let Some(row) = coefficients.get(first..first + nu) else {
                continue;
            };
            let vw = mul(bv.value[j], bw.value[k]);
            let (dvw, vdw) = if JACOBIAN {
                (mul(bv.slope[j], bw.value[k]), mul(bv.value[j], bw.slope[k]))
            } else {
                (vw, vw)
            };
            for (i, c) in row.iter().enumerate() {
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
                if let Some([acc_u, acc_v, acc_w]) = derivatives.as_deref_mut() {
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
/// accumulator). Not a `#[target_feature]` function but always inlined into one: a target
/// feature function stays a call, which cost the windowed kernel about 8%.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn contract_avx2<const PLANES: usize, const TERMS: usize>(
    coefficients: &[[f32; PLANES]],
    block: &WindowBlock,
    [bu, bv, bw]: &[AxisWindow<f32, TERMS>; 3],
    out: &mut [Lane; PLANES],
) {
    // SAFETY: inlined only into the AVX2 + FMA build (`Fused::contract_fused` where `wide` was
    // checked), where every intrinsic here exists; a Lane is 8 contiguous f32s, what an
    // unaligned 256-bit load or store reads or writes.
    unsafe {
        use std::arch::x86_64::*;
        let load = |lane: &Lane| _mm256_loadu_ps(lane.as_ptr());
        let zero = _mm256_setzero_ps();
        let [nu, nv, nw] = block.lens;
        let mut u = [zero; TERMS];
        for (slot, lane) in u.iter_mut().zip(&bu.value).take(nu) {
            *slot = load(lane);
        }
        let acc = if block.lens == [TERMS; 3] {
            // The common cubic case: constant trip counts, so the contraction unrolls into
            // broadcasts and fused multiply-adds. The same arithmetic either way.
            rows_avx2::<PLANES, TERMS>(coefficients, block, &u, bv, bw, [TERMS; 3])
        } else {
            rows_avx2::<PLANES, TERMS>(coefficients, block, &u, bv, bw, [nu, nv, nw])
        };
        for p in 0..PLANES {
            _mm256_storeu_ps(out[p].as_mut_ptr(), acc[p]);
        }
    }
}

/// [`contract_avx2`]'s sums over the window's rows, `lens` points per axis. A function, not a
/// closure: a closure does not take its caller's target features, and its intrinsics would
/// stay calls.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn rows_avx2<const PLANES: usize, const TERMS: usize>(
    coefficients: &[[f32; PLANES]],
    block: &WindowBlock,
    u: &[std::arch::x86_64::__m256; TERMS],
    bv: &AxisWindow<f32, TERMS>,
    bw: &AxisWindow<f32, TERMS>,
    [nu, nv, nw]: [usize; 3],
) -> [std::arch::x86_64::__m256; PLANES] {
    // SAFETY: as for `contract_avx2`, its one caller.
    unsafe {
        use std::arch::x86_64::*;
        let load = |lane: &Lane| _mm256_loadu_ps(lane.as_ptr());
        let zero = _mm256_setzero_ps();
        let mut acc = [zero; PLANES];
        for k in 0..nw {
            let w_k = load(&bw.value[k]);
            for j in 0..nv {
                let first = block.row(j, k);
                let Some(row) = coefficients.get(first..first + nu) else {
                    continue;
                };
                let vw = _mm256_mul_ps(load(&bv.value[j]), w_k);
                let mut inner = [zero; PLANES];
                for (u_i, c) in u.iter().zip(row) {
                    for p in 0..PLANES {
                        inner[p] = _mm256_fmadd_ps(*u_i, _mm256_set1_ps(c[p]), inner[p]);
                    }
                }
                for p in 0..PLANES {
                    acc[p] = _mm256_fmadd_ps(vw, inner[p], acc[p]);
                }
            }
        }
        acc
    }
}

/// [`contract_avx2`] in f64: a lane's eight values are two registers of four, each CV's
/// coefficient broadcast once for both.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn contract_avx2_f64<const PLANES: usize, const TERMS: usize>(
    coefficients: &[[f64; PLANES]],
    block: &WindowBlock,
    [bu, bv, bw]: &[AxisWindow<f64, TERMS>; 3],
    out: &mut [Lane<f64>; PLANES],
) {
    // SAFETY: inlined only into the AVX2 + FMA build (`Fused::contract_fused` where `wide` was
    // checked), where every intrinsic here exists; a Lane<f64> is 8 contiguous f64s, two
    // unaligned 256-bit loads or stores.
    unsafe {
        use std::arch::x86_64::*;
        let load = |lane: &Lane<f64>| {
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
                let first = block.row(j, k);
                let Some(row) = coefficients.get(first..first + nu) else {
                    continue;
                };
                let v_j = load(&bv.value[j]);
                let vw = [_mm256_mul_pd(v_j[0], w_k[0]), _mm256_mul_pd(v_j[1], w_k[1])];
                let mut inner = [zero; PLANES];
                for (u_i, c) in u.iter().zip(row) {
                    for p in 0..PLANES {
                        let c = _mm256_set1_pd(c[p]);
                        inner[p] = [
                            _mm256_fmadd_pd(u_i[0], c, inner[p][0]),
                            _mm256_fmadd_pd(u_i[1], c, inner[p][1]),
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
            _mm256_storeu_pd(out[p].as_mut_ptr(), acc[p][0]);
            _mm256_storeu_pd(out[p].as_mut_ptr().add(4), acc[p][1]);
        }
    }
}
