//! The f64 deformer's path for the commonest lattice: 4×4×4, Bézier on every axis, a
//! translation-only palette and any outside rule but the lander's (PyGeM's FFD at its default
//! size, the article's lattice). Four points at a time, one per lane of an AVX2 register, so
//! that the three axes' bases, the sums and the rows' partial sums all stay in the sixteen
//! registers (the general kernel's eight lanes are two registers each in f64, and spill); each
//! CV's translation is stored already broadcast to four lanes, so every multiply-add of the
//! contraction reads its coefficient straight from memory.
//!
//! Invariants: the same semantics as [`crate::ffd::deform::deform_reference`]'s positions, to
//! a few ulps of f64 (the strength and the `fixed` rule scale the first axis's weights, as
//! there); each point is computed alone in a fixed order, so output does not depend on batching
//! or thread count.

use std::mem::MaybeUninit;

use crate::ffd::basis::Basis;
use crate::ffd::lattice::{Lattice, OutsidePolicy};

/// CVs per axis on this path, and in all.
const POINTS: usize = 4;
const CVS: usize = POINTS * POINTS * POINTS;

/// One value in every lane of a 256-bit register, aligned as one.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(32))]
struct Broadcast([f64; 4]);

/// A 4×4×4 Bézier lattice's frame, outside rule and broadcast CV translations.
#[derive(Debug, Clone)]
pub(super) struct CubicBezier {
    /// Rows of the world-to-frame rotation (Rᵀ).
    inverse_rotation: [[f64; 3]; 3],
    min: [f64; 3],
    inverse_extent: [f64; 3],
    outside: OutsidePolicy,
    strength: f64,
    /// Per CV in index order (i fastest), its translation's x, y and z, each in four lanes.
    translations: Box<[[Broadcast; 3]; CVS]>,
}

impl CubicBezier {
    /// This path for `lattice` posed by per-CV `translations`, where it applies: 4×4×4, every
    /// axis Bézier, not the lander rule. The caller has checked the palette translation-only.
    pub(super) fn new(lattice: &Lattice, translations: &[[f64; 3]]) -> Option<Self> {
        let applies = lattice.dims == [POINTS; 3]
            && lattice.bases == [Basis::Bezier; 3]
            && lattice.outside != OutsidePolicy::Lander;
        if !applies {
            return None;
        }
        let broadcast: Box<[[Broadcast; 3]]> = translations
            .iter()
            .map(|t| t.map(|c| Broadcast([c; 4])))
            .collect();
        let r = lattice.axes();
        Some(Self {
            inverse_rotation: [r.x_axis, r.y_axis, r.z_axis].map(|c| c.to_array()),
            min: lattice.min.to_array(),
            inverse_extent: lattice.extent.recip().to_array(),
            outside: lattice.outside,
            strength: lattice.strength,
            // Not one translation per CV: not this path.
            translations: broadcast.try_into().ok()?,
        })
    }

    /// Deforms `points` into `out` (the same length), writing every element; the offset of the
    /// first result that is not finite.
    ///
    /// # Safety
    /// Only where the CPU has AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn deform_chunk(
        &self,
        points: &[[f64; 3]],
        out: &mut [MaybeUninit<[f64; 3]>],
    ) -> Option<usize> {
        use std::arch::x86_64::*;
        let translations = &*self.translations;
        let splat = _mm256_set1_pd;
        let (zero, one, three) = (splat(0.0), splat(1.0), splat(3.0));
        // SAFETY: a Broadcast is four aligned f64s, what an aligned 256-bit load reads.
        let load = |b: &Broadcast| unsafe { _mm256_load_pd(b.0.as_ptr()) };
        let mut first_bad = None;
        for (group, (points, out)) in points.chunks(4).zip(out.chunks_mut(4)).enumerate() {
            // A short last group repeats its final point; the extra lanes are dropped.
            let lane = |l: usize| points[l.min(points.len() - 1)];
            let (p0, p1, p2, p3) = (lane(0), lane(1), lane(2), lane(3));
            let x = [0, 1, 2].map(|axis| _mm256_setr_pd(p0[axis], p1[axis], p2[axis], p3[axis]));
            let mut inside = _mm256_cmp_pd::<_CMP_EQ_OQ>(zero, zero);
            let mut basis = [[zero; POINTS]; 3];
            for (axis, values) in basis.iter_mut().enumerate() {
                let [r0, r1, r2] = self.inverse_rotation[axis];
                let frame = _mm256_add_pd(
                    _mm256_add_pd(
                        _mm256_mul_pd(splat(r0), x[0]),
                        _mm256_mul_pd(splat(r1), x[1]),
                    ),
                    _mm256_mul_pd(splat(r2), x[2]),
                );
                let mut t = _mm256_mul_pd(
                    _mm256_sub_pd(frame, splat(self.min[axis])),
                    splat(self.inverse_extent[axis]),
                );
                match self.outside {
                    // max then min: a NaN t (a NaN point, refused after) becomes 0.
                    OutsidePolicy::Clamp => t = _mm256_min_pd(_mm256_max_pd(t, zero), one),
                    OutsidePolicy::Fixed => {
                        let within = _mm256_and_pd(
                            _mm256_cmp_pd::<_CMP_GE_OQ>(t, zero),
                            _mm256_cmp_pd::<_CMP_LE_OQ>(t, one),
                        );
                        inside = _mm256_and_pd(inside, within);
                    }
                    OutsidePolicy::Extrapolate | OutsidePolicy::Lander => {}
                }
                let s = _mm256_sub_pd(one, t);
                let (t2, s2) = (_mm256_mul_pd(t, t), _mm256_mul_pd(s, s));
                // c·tⁱ·s³⁻ⁱ in the reference kernel's order.
                *values = [
                    _mm256_mul_pd(s2, s),
                    _mm256_mul_pd(_mm256_mul_pd(three, t), s2),
                    _mm256_mul_pd(_mm256_mul_pd(three, t2), s),
                    _mm256_mul_pd(t2, t),
                ];
            }
            // The strength, and the fixed rule's all-or-nothing, scale the first axis's weights.
            let mut scale = splat(self.strength);
            if self.outside == OutsidePolicy::Fixed {
                scale = _mm256_and_pd(scale, inside);
            }
            let [u, v, w] = basis;
            let u = u.map(|value| _mm256_mul_pd(value, scale));
            let mut acc = [zero; 3];
            for (k, w_k) in w.iter().enumerate() {
                for (j, v_j) in v.iter().enumerate() {
                    let row = &translations[POINTS * (j + POINTS * k)..][..POINTS];
                    let mut inner = [zero; 3];
                    for (u_i, c) in u.iter().zip(row) {
                        for p in 0..3 {
                            inner[p] = _mm256_fmadd_pd(*u_i, load(&c[p]), inner[p]);
                        }
                    }
                    let vw = _mm256_mul_pd(*v_j, *w_k);
                    for p in 0..3 {
                        acc[p] = _mm256_fmadd_pd(vw, inner[p], acc[p]);
                    }
                }
            }
            let mut moved = [[0.0; 4]; 3];
            for p in 0..3 {
                // SAFETY: `moved[p]` is four f64s.
                unsafe { _mm256_storeu_pd(moved[p].as_mut_ptr(), _mm256_add_pd(x[p], acc[p])) };
            }
            for (l, o) in out.iter_mut().enumerate() {
                let point = [moved[0][l], moved[1][l], moved[2][l]];
                o.write(point);
                if first_bad.is_none() && !point.iter().all(|c| c.is_finite()) {
                    first_bad = Some(group * 4 + l);
                }
            }
        }
        first_bad
    }
}
