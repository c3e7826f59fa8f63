//! Pruning each vertex's weights to its K largest, as fixed-function indexed vertex blending
//! needs (K = 4 on DX7/DX8 hardware), and packing them compactly for the GPU.
//!
//! Selection is deterministic: larger weight first, then lower CV index (at a cubic cell centre
//! eight CVs tie exactly). Two ways to re-weight the kept set, both scaled so the kept weights
//! sum to what all weights sum to (one, except under the demo's lander policy, whose dropped
//! negative weights leave a different total), so K = all CVs reproduces the exact FFD:
//! - *renormalised*: wᵢ · T / Σ kept. Exact for the rest pose and rigid translations, but it
//!   jumps where the kept set changes, so fine meshes tear there;
//! - *continuous*: (wᵢ − w₍K+1₎) · T / Σ (w − w₍K+1₎). The CV that enters or leaves the set does
//!   so with weight zero, which removes the jumps. Where that denominator vanishes (K or more CVs
//!   tie with the (K+1)-th, a set of measure zero) the vertex falls back to renormalised weights.
//!
//! Packing (see [`PackedWeights`]): indices as u8 when the lattice has at most 256 CVs, else
//! u16; weights in 0..=1 as UNORM16 with the last weight implicit (1 − Σ others), as DX8's
//! blend weights were (when some vertex's weights do not sum to one, all K are stored). Quantising moves each stored weight by at most 0.5/65535 ≈ 7.6e-6 and the
//! implicit one by at most (K − 1) times that, so a vertex moves by at most
//! 2·(K − 1)·7.6e-6 times the largest CV displacement; the rest pose and rigid translations stay
//! exact because the weights still sum to one. Weights outside 0..=1 (extrapolation) are stored
//! as f32 instead.

use glam::DVec3;

use super::lattice::Lattice;
use crate::{Error, Result};

/// How kept weights are re-weighted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PruneMode {
    /// The kept weights rescaled to sum to one (exact for rigid motions, not continuous).
    Renormalized,
    /// The kept weights faded out as the next one catches up (continuous, not renormalised).
    Continuous,
}

/// The K most influential CVs of one vertex and their re-weighted weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// The CVs kept, largest weight first.
    pub indices: Vec<u16>,
    /// Their weights.
    pub weights: Vec<f64>,
    /// Σ of the kept weights before re-weighting: the share of the full weight captured.
    pub captured: f64,
}

/// Selects the `k` largest of `weights` (CV order) and re-weights them.
#[must_use]
pub fn select(weights: &[f64], k: usize, mode: PruneMode) -> Selection {
    let k = k.clamp(1, weights.len());
    let mut order: Vec<u16> = (0..weights.len() as u16).collect();
    order.sort_by(|&a, &b| {
        weights[b as usize]
            .total_cmp(&weights[a as usize])
            .then(a.cmp(&b))
    });
    order.truncate(k + 1);
    let next = order.get(k).map(|&i| weights[i as usize]);
    order.truncate(k);
    let kept: Vec<f64> = order.iter().map(|&i| weights[i as usize]).collect();
    let captured: f64 = kept.iter().sum();
    let total: f64 = weights.iter().sum();
    let renormalized = || -> Vec<f64> {
        if captured.abs() > 1e-300 {
            kept.iter().map(|w| w * (total / captured)).collect()
        } else {
            // Nothing to renormalise (all kept weights zero): follow the first CV.
            let mut w = vec![0.0; kept.len()];
            w[0] = total;
            w
        }
    };
    let weights = match (mode, next) {
        (PruneMode::Continuous, Some(floor)) => {
            let shifted: Vec<f64> = kept.iter().map(|w| w - floor).collect();
            let sum: f64 = shifted.iter().sum();
            if sum > 1e-9 * captured.abs().max(1e-300) {
                shifted.iter().map(|w| w * (total / sum)).collect()
            } else {
                renormalized()
            }
        }
        _ => renormalized(),
    };
    Selection {
        indices: order,
        weights,
        captured,
    }
}

/// Top-K weights of every vertex, flat: vertex v's entries are `[v·k .. v·k + k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct PrunedWeights {
    /// Weights kept per vertex.
    pub k: usize,
    /// How they were made to sum.
    pub mode: PruneMode,
    /// `k` CV indices per vertex.
    pub indices: Vec<u16>,
    /// The weights as the blend uses them (already through quantisation when packed).
    pub weights: Vec<f32>,
}

impl PrunedWeights {
    /// Prunes the weights of `points` in `lattice` to `k` per vertex. Deterministic.
    pub fn new(lattice: &Lattice, points: &[DVec3], k: usize, mode: PruneMode) -> Result<Self> {
        let n = lattice.cv_count();
        if k == 0 || k > n.min(64) {
            return Err(Error::Invalid(format!(
                "top-{k}: K must be between 1 and {} for a lattice of {n} CVs",
                n.min(64)
            )));
        }
        let mut indices = Vec::with_capacity(points.len() * k);
        let mut weights = Vec::with_capacity(points.len() * k);
        let mut full = vec![0.0; n];
        for &p in points {
            lattice.weights(p, &mut full);
            let selection = select(&full, k, mode);
            indices.extend_from_slice(&selection.indices);
            weights.extend(selection.weights.iter().map(|&w| w as f32));
        }
        Ok(Self {
            k,
            mode,
            indices,
            weights,
        })
    }

    /// Already-selected (indices, weights) of `k` entries per vertex (a skinned mesh's bones and
    /// pruned lattice part, see [`crate::skeleton::layer::LayeredRig::pruned_rows`]).
    pub fn from_selections(
        selections: Vec<(Vec<u16>, Vec<f64>)>,
        k: usize,
        mode: PruneMode,
    ) -> Result<Self> {
        if selections
            .iter()
            .any(|(i, w)| i.len() != k || w.len() != k || w.iter().any(|w| !w.is_finite()))
        {
            return Err(Error::Invalid(format!(
                "every vertex needs {k} finite (index, weight) pairs"
            )));
        }
        let mut indices = Vec::with_capacity(selections.len() * k);
        let mut weights = Vec::with_capacity(selections.len() * k);
        for (i, w) in selections {
            indices.extend_from_slice(&i);
            weights.extend(w.iter().map(|&w| w as f32));
        }
        Ok(Self {
            k,
            mode,
            indices,
            weights,
        })
    }

    /// Vertex `v`'s (indices, weights).
    #[must_use]
    pub fn vertex(&self, v: usize) -> (&[u16], &[f32]) {
        let range = v * self.k..(v + 1) * self.k;
        (&self.indices[range.clone()], &self.weights[range])
    }

    /// The number of vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.weights.len() / self.k.max(1)
    }

    /// Packs for the GPU; `self.weights` become exactly what the GPU will blend with.
    pub fn pack(&mut self, cv_count: usize) -> PackedWeights {
        let index_format = if cv_count <= 256 {
            IndexFormat::U8
        } else {
            IndexFormat::U16
        };
        let unit = self.weights.iter().all(|w| (0.0..=1.0).contains(w));
        let weight_format = if unit {
            WeightFormat::Unorm16
        } else {
            WeightFormat::F32
        };
        let k = self.k;
        let implicit_last = k > 1
            && self
                .weights
                .chunks_exact(k)
                .all(|w| (w.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        let mut index_bytes = Vec::new();
        let mut weight_bytes = Vec::new();
        for v in 0..self.vertex_count() {
            let range = v * k..(v + 1) * k;
            for &i in &self.indices[range.clone()] {
                match index_format {
                    IndexFormat::U8 => index_bytes.push(i as u8),
                    IndexFormat::U16 => index_bytes.extend_from_slice(&i.to_le_bytes()),
                }
            }
            let weights = &mut self.weights[range];
            match weight_format {
                WeightFormat::Unorm16 => {
                    let quantized = quantize_unorm16(weights);
                    for (slot, q) in weights.iter_mut().zip(&quantized) {
                        weight_bytes.extend_from_slice(&q.to_le_bytes());
                        *slot = *q as f32 / 65535.0;
                    }
                    if implicit_last {
                        // The last weight is implicit: whatever makes the sum one.
                        let others: f32 = weights[..k - 1].iter().sum();
                        weights[k - 1] = 1.0 - others;
                    }
                }
                WeightFormat::F32 => {
                    for w in weights.iter() {
                        weight_bytes.extend_from_slice(&w.to_le_bytes());
                    }
                }
            }
        }
        PackedWeights {
            k,
            index_format,
            weight_format,
            implicit_last: implicit_last && weight_format == WeightFormat::Unorm16,
            index_bytes,
            weight_bytes,
        }
    }
}

fn quantize_unorm16(weights: &[f32]) -> Vec<u16> {
    weights
        .iter()
        .map(|w| (w.clamp(0.0, 1.0) * 65535.0).round() as u16)
        .collect()
}

/// How packed CV indices are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IndexFormat {
    /// One byte per index (up to 256 palette entries).
    U8,
    /// Two bytes per index.
    U16,
}

/// How packed weights are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WeightFormat {
    /// UNORM16 (the last weight implicit when [`PackedWeights::implicit_last`]).
    Unorm16,
    /// Full-precision weights.
    F32,
}

/// Top-K indices and weights as vertex-attribute bytes, k entries per vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct PackedWeights {
    /// Entries per vertex.
    pub k: usize,
    /// How indices are stored.
    pub index_format: IndexFormat,
    /// How weights are stored.
    pub weight_format: WeightFormat,
    /// The last UNORM16 weight is ignored and taken as 1 − Σ others.
    pub implicit_last: bool,
    /// `k` indices per vertex in `index_format`.
    pub index_bytes: Vec<u8>,
    /// `k` weights per vertex in `weight_format`.
    pub weight_bytes: Vec<u8>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffd::lattice::{LatticeBox, OutsidePolicy};

    #[test]
    fn ties_break_towards_lower_indices() {
        let weights = [0.1, 0.3, 0.3, 0.3];
        let s = select(&weights, 2, PruneMode::Renormalized);
        assert_eq!(s.indices, vec![1, 2]);
        assert_eq!(s.weights, vec![0.5, 0.5]);
        assert!((s.captured - 0.6).abs() < 1e-12);
    }

    #[test]
    fn continuous_weights_subtract_the_next_largest() {
        let weights = [0.4, 0.3, 0.2, 0.1];
        let s = select(&weights, 2, PruneMode::Continuous);
        assert_eq!(s.indices, vec![0, 1]);
        // (0.4 - 0.2, 0.3 - 0.2) / 0.3
        assert!(
            (s.weights[0] - 2.0 / 3.0).abs() < 1e-12 && (s.weights[1] - 1.0 / 3.0).abs() < 1e-12
        );
        // An exact tie with the (K+1)-th falls back to renormalised weights.
        let tied = select(&[0.25, 0.25, 0.25, 0.25], 2, PruneMode::Continuous);
        assert_eq!(tied.weights, vec![0.5, 0.5]);
    }

    #[test]
    fn cell_centre_tie_is_deterministic() {
        let lattice = Lattice::new(
            [4, 4, 4],
            LatticeBox::aligned(glam::DVec3::ZERO, glam::DVec3::ONE),
            OutsidePolicy::Clamp,
        )
        .unwrap();
        let centre = [glam::DVec3::splat(0.5)];
        let a = PrunedWeights::new(&lattice, &centre, 4, PruneMode::Renormalized).unwrap();
        let b = PrunedWeights::new(&lattice, &centre, 4, PruneMode::Renormalized).unwrap();
        assert_eq!(a, b);
        // The eight inner CVs tie; the four lowest indices win.
        assert_eq!(a.indices, vec![21, 22, 25, 26]);
    }

    #[test]
    fn packing_keeps_weights_summing_to_one_within_the_documented_bound() {
        let lattice = Lattice::lander();
        let points: Vec<glam::DVec3> = (0..50)
            .map(|i| {
                glam::DVec3::new(
                    (i as f64 * 0.37).sin() * 2.9,
                    2.1 + 2.3 * (i as f64).cos(),
                    (i as f64 * 0.11).cos() * 5.0,
                )
            })
            .collect();
        for k in [4, 8] {
            let mut pruned =
                PrunedWeights::new(&lattice, &points, k, PruneMode::Renormalized).unwrap();
            let before = pruned.weights.clone();
            let packed = pruned.pack(64);
            assert_eq!(packed.index_format, IndexFormat::U8);
            assert_eq!(packed.weight_format, WeightFormat::Unorm16);
            // The lander policy drops negative weights above the box: totals differ from one
            // there, so every weight is stored.
            assert!(!packed.implicit_last);
            assert_eq!(packed.index_bytes.len(), points.len() * k);
            assert_eq!(packed.weight_bytes.len(), points.len() * k * 2);
            for v in 0..points.len() {
                let (_, w) = pruned.vertex(v);
                for (&q, &orig) in w.iter().zip(&before[v * k..(v + 1) * k]) {
                    assert!((q - orig).abs() <= 7.7e-6, "k {k}: {q} vs {orig}");
                }
            }
            // Inside a clamp lattice every total is one and the last weight becomes implicit.
            let clamp = Lattice::new(
                [4, 4, 4],
                LatticeBox::aligned(glam::DVec3::splat(-3.0), glam::DVec3::splat(6.0)),
                OutsidePolicy::Clamp,
            )
            .unwrap();
            let mut pruned =
                PrunedWeights::new(&clamp, &points, k, PruneMode::Renormalized).unwrap();
            let before = pruned.weights.clone();
            let packed = pruned.pack(64);
            assert!(packed.implicit_last);
            for v in 0..points.len() {
                let (_, w) = pruned.vertex(v);
                let sum: f32 = w.iter().sum();
                assert!((sum - 1.0).abs() < 1e-6);
                for (j, (&q, &orig)) in w.iter().zip(&before[v * k..(v + 1) * k]).enumerate() {
                    let bound = if j + 1 == k {
                        (k - 1) as f32 * 7.7e-6 + 1e-7
                    } else {
                        7.7e-6
                    };
                    assert!((q - orig).abs() <= bound, "k {k} weight {j}: {q} vs {orig}");
                }
            }
        }
    }

    #[test]
    fn k_out_of_range_is_an_error() {
        let lattice = Lattice::lander();
        assert!(PrunedWeights::new(&lattice, &[], 0, PruneMode::Renormalized).is_err());
        assert!(PrunedWeights::new(&lattice, &[], 65, PruneMode::Renormalized).is_err());
    }
}
