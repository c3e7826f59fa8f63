//! The way back from crusher's scene space to a glTF file's own: undo a vertex's skinning
//! (its blend of bone matrices at the posed time), its morph offsets and its node's matrix,
//! for positions and normals, so a deformed model is written as the file would play it.

use glam::{DMat3, DMat4, DVec3};

use super::model::GltfModel;
use crate::{Error, Result};

/// The file's own positions and normals (in its vertex order, primitive by primitive) for the
/// scene-space `positions` and `normals` of `model`, posed per vertex by `blends` (the
/// skinning matrices blended by each vertex's weights, where it is skinned) and morphed by
/// `morph_weights` (where it has morph targets). A blend that cannot be undone is an error.
pub fn unpose(
    model: &GltfModel,
    positions: &[DVec3],
    normals: &[DVec3],
    blends: Option<&[DMat4]>,
    morph_weights: Option<&[f64]>,
) -> Result<(Vec<DVec3>, Vec<DVec3>)> {
    let mut file_positions = Vec::with_capacity(positions.len());
    let mut file_normals = Vec::with_capacity(positions.len());
    for primitive in &model.primitives {
        let unplace = primitive.node_matrix.inverse();
        let range = primitive.first_vertex..primitive.first_vertex + primitive.vertex_count;
        for v in range {
            let unpose = match blends {
                Some(b) => b[v].inverse(),
                None => DMat4::IDENTITY,
            };
            if !unpose.is_finite() {
                return Err(Error::Invalid(format!(
                    "vertex {v}'s skinning at --time cannot be undone (a singular blend of its bones); nothing was written"
                )));
            }
            let back = unplace * unpose;
            // The file adds its morph offsets again when it plays: take them off.
            let offset = match (&model.morph, morph_weights) {
                (Some(morph), Some(w)) => morph
                    .targets
                    .iter()
                    .map(|t| t.positions[v] * w.get(t.slot).copied().unwrap_or(0.0))
                    .sum(),
                _ => DVec3::ZERO,
            };
            let unposed = unpose.transform_point3(positions[v]) - offset;
            file_positions.push(unplace.transform_point3(unposed));
            let linear = DMat3::from_mat4(back);
            file_normals.push((linear.inverse().transpose() * normals[v]).normalize_or(DVec3::Z));
        }
    }
    Ok((file_positions, file_normals))
}
