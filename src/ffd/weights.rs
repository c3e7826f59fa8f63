//! Per-vertex control weights: products of Bernstein values, Bᵢ(u)·Bⱼ(v)·Bₖ(w), with their
//! gradients with respect to world position.
//!
//! Invariants (tested): inside the box, and everywhere under the clamp and extrapolate
//! policies, the weights of a vertex sum to one (partition of unity) and Σ wᵢ·pᵢ reproduces the
//! vertex from the rest CVs (linear precision). Under the clamp policy the gradient along a
//! clamped axis is zero; under the lander policy negative weights (and their gradients) are
//! dropped without renormalising, as the demo does.

use glam::DVec3;

use super::basis::{self, AxisBasis, Real};
use super::lattice::{Lattice, OutsidePolicy};

/// The three per-axis bases of one vertex, after the outside policy.
#[derive(Debug, Clone, Copy)]
pub struct VertexBasis<T> {
    /// The basis along u, v and w.
    pub axes: [AxisBasis<T>; 3],
    /// Drop negative products (the lander policy).
    pub skip_negative: bool,
}

impl Lattice {
    /// The per-axis bases at local coordinates `uvw` (see [`Lattice::local`]).
    pub fn basis_at<T: Real>(&self, uvw: [T; 3]) -> VertexBasis<T> {
        let degrees = self.degrees();
        let outside = (0..3).any(|axis| !(T::ZERO..=T::ONE).contains(&uvw[axis]));
        let mut axes = [0, 1, 2].map(|axis| {
            let t = uvw[axis];
            if self.outside == OutsidePolicy::Fixed && outside {
                // PyGeM's rule: not moved at all, so no weight anywhere.
                return AxisBasis::zero(self.dims[axis]);
            }
            if self.bases[axis].is_local() {
                // The index clamp is the local bases' own outside behaviour.
                return basis::evaluate_local(self.bases[axis], self.dims[axis], t);
            }
            match self.outside {
                OutsidePolicy::Clamp => {
                    let clamped = if t < T::ZERO {
                        Some(T::ZERO)
                    } else if t > T::ONE {
                        Some(T::ONE)
                    } else {
                        None
                    };
                    match clamped {
                        Some(edge) => {
                            let mut b = basis::evaluate(degrees[axis], edge);
                            // The weights do not change as the vertex moves further out.
                            b.derivative = [T::ZERO; basis::BEZIER_TERMS];
                            b
                        }
                        None => basis::evaluate(degrees[axis], t),
                    }
                }
                OutsidePolicy::Extrapolate | OutsidePolicy::Lander | OutsidePolicy::Fixed => {
                    basis::evaluate(degrees[axis], t)
                }
            }
        });
        if self.strength != 1.0 {
            // Every displacement scales, so every weight (and gradient) does.
            let strength = T::from_f64(self.strength);
            let first = &mut axes[0];
            for i in 0..first.len {
                first.value[i] = first.value[i] * strength;
                first.derivative[i] = first.derivative[i] * strength;
            }
        }
        VertexBasis {
            axes,
            skip_negative: self.outside == OutsidePolicy::Lander,
        }
    }

    /// The per-axis bases of world point `p`, in f64.
    #[must_use]
    pub fn basis_of(&self, p: DVec3) -> VertexBasis<f64> {
        self.basis_at(self.local(p).to_array())
    }

    /// All weights of world point `p` in CV order, in f64.
    pub fn weights(&self, p: DVec3, out: &mut [f64]) {
        self.basis_of(p).weights(self, out);
    }

    /// Calls `visit(index, weight, world gradient)` for every CV that weights `p` (the
    /// windows of its per-axis bases, in CV index order; the lander policy's negative weights
    /// skipped), in f64. The same values [`Lattice::weights_and_gradients`] writes, without
    /// touching the CVs that do not weight `p`.
    pub fn visit_weights(&self, p: DVec3, mut visit: impl FnMut(usize, f64, DVec3)) {
        let basis = self.basis_of(p);
        let axes = self.axes();
        let inverse_extent = self.extent.recip();
        let [bu, bv, bw] = &basis.axes;
        for k in bw.window() {
            let (wk, dk) = (bw.value_at(k), bw.derivative_at(k));
            for j in bv.window() {
                let (wj, dj) = (bv.value_at(j), bv.derivative_at(j));
                for i in bu.window() {
                    let (wi, di) = (bu.value_at(i), bu.derivative_at(i));
                    let w = wi * wj * wk;
                    if basis.skip_negative && w < 0.0 {
                        continue;
                    }
                    let local_gradient =
                        DVec3::new(di * wj * wk, wi * dj * wk, wi * wj * dk) * inverse_extent;
                    visit(self.index(i, j, k), w, axes * local_gradient);
                }
            }
        }
    }

    /// All weights of `p` and their world-space gradients, in f64.
    pub fn weights_and_gradients(&self, p: DVec3, weights: &mut [f64], gradients: &mut [DVec3]) {
        // Only the windows carry weight; every other CV gets zero.
        weights[..self.cv_count()].fill(0.0);
        gradients[..self.cv_count()].fill(DVec3::ZERO);
        self.visit_weights(p, |index, w, gradient| {
            weights[index] = w;
            gradients[index] = gradient;
        });
    }
}

impl<T: Real> VertexBasis<T> {
    /// Writes the weight of every CV (index order) into `out` (length ≥ CV count).
    pub fn weights(&self, lattice: &Lattice, out: &mut [T]) {
        let [bu, bv, bw] = &self.axes;
        out[..lattice.cv_count()].fill(T::ZERO);
        for k in bw.window() {
            for j in bv.window() {
                let vw = bv.value_at(j) * bw.value_at(k);
                for i in bu.window() {
                    let w = bu.value_at(i) * vw;
                    if !(self.skip_negative && w < T::ZERO) {
                        out[lattice.index(i, j, k)] = w;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffd::lattice::{BoxFit, LatticeBox};
    use proptest::prelude::*;

    fn lattice(dims: [usize; 3], outside: OutsidePolicy) -> Lattice {
        Lattice::new(
            dims,
            LatticeBox::aligned(DVec3::new(-1.0, 0.5, -2.0), DVec3::new(2.0, 1.5, 3.0)),
            outside,
        )
        .unwrap()
    }

    proptest! {
        #[test]
        fn partition_of_unity_and_linear_precision(
            nx in 2usize..=16, ny in 2usize..=16, nz in 2usize..=16,
            u in -0.5f64..1.5, v in -0.5f64..1.5, w in -0.5f64..1.5,
            extrapolate in any::<bool>(),
        ) {
            let policy = if extrapolate { OutsidePolicy::Extrapolate } else { OutsidePolicy::Clamp };
            let lattice = lattice([nx, ny, nz], policy);
            let p = lattice.min + lattice.extent * DVec3::new(u, v, w);
            let mut weights = vec![0.0; lattice.cv_count()];
            lattice.weights(p, &mut weights);
            let sum: f64 = weights.iter().sum();
            // Far outside, high-degree extrapolation sums large terms of both signs: the
            // rounding error grows with Σ|w|.
            let magnitude: f64 = weights.iter().map(|w| w.abs()).sum::<f64>().max(1.0);
            prop_assert!((sum - 1.0).abs() < 1e-12 * magnitude * 1e3, "sum {}", sum);
            let reproduced = weights
                .iter()
                .enumerate()
                .fold(DVec3::ZERO, |s, (i, &w)| s + lattice.rest_position(i) * w);
            // Clamping moves an outside point onto the box: it reproduces the clamped point.
            let expected = if extrapolate {
                p
            } else {
                lattice.min + lattice.extent * DVec3::new(u, v, w).clamp(DVec3::ZERO, DVec3::ONE)
            };
            prop_assert!((reproduced - expected).length() < 1e-12 * magnitude * 1e3 * lattice.diagonal().max(4.0));
        }

        #[test]
        fn gradients_sum_to_zero_and_match_finite_differences(
            u in 0.02f64..0.98, v in 0.02f64..0.98, w in 0.02f64..0.98,
        ) {
            let lattice = lattice([4, 3, 5], OutsidePolicy::Clamp);
            let p = lattice.min + lattice.extent * DVec3::new(u, v, w);
            let n = lattice.cv_count();
            let (mut weights, mut gradients) = (vec![0.0; n], vec![DVec3::ZERO; n]);
            lattice.weights_and_gradients(p, &mut weights, &mut gradients);
            let total = gradients.iter().fold(DVec3::ZERO, |s, &g| s + g);
            prop_assert!(total.length() < 1e-9);
            let h = 1e-6;
            for axis in 0..3 {
                let mut offset = DVec3::ZERO;
                offset[axis] = h;
                let (mut lo, mut hi) = (vec![0.0; n], vec![0.0; n]);
                lattice.weights(p - offset, &mut lo);
                lattice.weights(p + offset, &mut hi);
                for i in 0..n {
                    let numeric = (hi[i] - lo[i]) / (2.0 * h);
                    prop_assert!((numeric - gradients[i][axis]).abs() < 1e-5);
                }
            }
        }
    }

    #[test]
    fn lander_policy_skips_negative_weights_above_the_box() {
        let lattice = Lattice::lander();
        // A roof vertex above the demo lattice's top (v > 1).
        let p = DVec3::new(0.1, 4.287, 0.3);
        let mut weights = vec![0.0; 64];
        lattice.weights(p, &mut weights);
        assert!(weights.iter().all(|&w| w >= 0.0));
        let sum: f64 = weights.iter().sum();
        // Dropping the negative terms leaves a sum above one, and the demo does not renormalise.
        assert!(sum > 1.001, "skipped weights are not renormalised: {sum}");
        let mut extrapolated = lattice;
        extrapolated.outside = OutsidePolicy::Extrapolate;
        extrapolated.weights(p, &mut weights);
        assert!(weights.iter().any(|&w| w < 0.0));
    }

    #[test]
    fn clamped_axes_have_no_gradient() {
        let lattice = Lattice::around(
            &[DVec3::ZERO, DVec3::ONE],
            [4, 4, 4],
            BoxFit::default(),
            OutsidePolicy::Clamp,
        )
        .unwrap();
        let (mut w, mut g) = (vec![0.0; 64], vec![DVec3::ZERO; 64]);
        lattice.weights_and_gradients(DVec3::new(0.5, 2.0, 0.5), &mut w, &mut g);
        assert!(g.iter().all(|g| g.y == 0.0));
    }
}
