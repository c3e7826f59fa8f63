//! Morph targets, the article's first layer: per-vertex offsets blended by weights, applied
//! before the skin and the lattice ("the vertex morphing layer can provide the input to the
//! skeletal animation layer").
//!
//! Owns: [`MorphTargets`] (each target's position and normal offsets over the whole mesh, the
//! weight slot that scales it, the slots' default weights, and per animation the channels that
//! drive the slots) and [`MorphTargets::apply`]. Invariants: every target has one offset per mesh
//! vertex (zero where it does not reach); slots index `default_weights`; every channel is a
//! [`ChannelTarget::MorphWeight`] one whose `bone` is a slot. Normals are re-normalised after the
//! offsets (glTF adds normal offsets and leaves the normalisation to the renderer).

use glam::DVec3;

use crate::channel::{Channel, ChannelTarget};

/// One morph target over the whole mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct MorphTarget {
    /// The weight slot that scales it.
    pub slot: usize,
    /// Per vertex, the position offset at weight 1 (scene space).
    pub positions: Vec<DVec3>,
    /// Per vertex, the normal offset at weight 1 (scene space).
    pub normals: Vec<DVec3>,
}

/// A mesh's morph targets and what weighs them.
#[derive(Debug, Clone, PartialEq)]
pub struct MorphTargets {
    /// Every target.
    pub targets: Vec<MorphTarget>,
    /// Each slot's weight when no animation drives it.
    pub default_weights: Vec<f64>,
    /// Per animation (in file order), the channels that drive the slots.
    pub clips: Vec<Vec<Channel>>,
}

impl MorphTargets {
    /// Every slot's weight at time `t` (seconds, already wrapped into the clip) of animation
    /// `clip` (`None`: the defaults).
    #[must_use]
    pub fn weights(&self, clip: Option<usize>, t: f64) -> Vec<f64> {
        let mut weights = self.default_weights.clone();
        for channel in clip.and_then(|c| self.clips.get(c)).into_iter().flatten() {
            if channel.target == ChannelTarget::MorphWeight
                && let Some(w) = weights.get_mut(channel.index)
            {
                *w = channel.sample(t).x;
            }
        }
        weights
    }

    /// `points` and `normals` with every target added at its slot's weight in `weights`.
    #[must_use]
    pub fn apply(
        &self,
        weights: &[f64],
        points: &[DVec3],
        normals: &[DVec3],
    ) -> (Vec<DVec3>, Vec<DVec3>) {
        let mut p = points.to_vec();
        let mut n = normals.to_vec();
        for target in &self.targets {
            let w = weights.get(target.slot).copied().unwrap_or(0.0);
            if w == 0.0 {
                continue;
            }
            for (x, d) in p.iter_mut().zip(&target.positions) {
                *x += *d * w;
            }
            for (x, d) in n.iter_mut().zip(&target.normals) {
                *x += *d * w;
            }
        }
        for (x, rest) in n.iter_mut().zip(normals) {
            *x = x.normalize_or(*rest);
        }
        (p, n)
    }

    /// Renumbers the vertices (old index -> new, as [`super::Mesh::optimize_vertex_order`]
    /// gives).
    pub fn permute(&mut self, remap: &[u32]) {
        for target in &mut self.targets {
            target.positions = super::permute(&target.positions, remap);
            target.normals = super::permute(&target.normals, remap);
        }
    }

    /// Turns every position and normal offset by `rotation` (a model turned to fit a box).
    pub fn rotate(&mut self, rotation: glam::DMat3) {
        for target in &mut self.targets {
            for d in target.positions.iter_mut().chain(&mut target.normals) {
                *d = rotation * *d;
            }
        }
    }

    /// Scales every offset by `scale` (a model fitted into another's place).
    pub fn scale(&mut self, scale: f64) {
        for target in &mut self.targets {
            for d in &mut target.positions {
                *d *= scale;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::channel::Interpolation;
    use glam::DVec4;

    #[test]
    fn weights_blend_offsets_and_animate() {
        let morph = MorphTargets {
            targets: vec![
                MorphTarget {
                    slot: 0,
                    positions: vec![DVec3::X, DVec3::ZERO],
                    normals: vec![DVec3::ZERO; 2],
                },
                MorphTarget {
                    slot: 1,
                    positions: vec![DVec3::ZERO, DVec3::Y * 2.0],
                    normals: vec![DVec3::ZERO, DVec3::X * 10.0],
                },
            ],
            default_weights: vec![0.5, 0.0],
            clips: vec![vec![Channel {
                index: 1,
                target: ChannelTarget::MorphWeight,
                interpolation: Interpolation::Linear,
                times: vec![0.0, 1.0],
                values: vec![DVec4::ZERO, DVec4::X],
            }]],
        };
        assert_eq!(morph.weights(None, 0.5), vec![0.5, 0.0]);
        assert_eq!(morph.weights(Some(0), 0.25), vec![0.5, 0.25]);
        let (p, n) = morph.apply(&[0.5, 0.25], &[DVec3::ZERO; 2], &[DVec3::Z; 2]);
        assert_eq!(p, vec![DVec3::X * 0.5, DVec3::Y * 0.5]);
        assert!((n[1] - DVec3::new(2.5, 0.0, 1.0).normalize()).length() < 1e-15);
        assert_eq!(n[0], DVec3::Z);
    }
}
