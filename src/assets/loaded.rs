//! A loaded model of either format, as the one model lookup returns it.

use glam::DVec3;

use crate::gltf_io::model::GltfModel;
use crate::mesh::obj_text::ObjScan;
use crate::mesh::{LoadedMesh, Mesh};

/// A model as crusher loaded it, from either format: the mesh with the file's scan and the
/// warnings its loading raised and, for a glTF model, everything else the file holds. It lives
/// here, where both formats are known, so that `mesh` knows nothing of glTF.
#[derive(Debug, Clone)]
pub struct LoadedModel {
    /// The validated mesh.
    pub mesh: Mesh,
    /// The file's positions in file order (an OBJ's `v` and `vn` lines; a glTF model's rest
    /// positions in glTF order).
    pub scan: ObjScan,
    /// Every warning raised.
    pub warnings: Vec<String>,
    /// For a glTF model: its primitives, skeleton, skin and animations.
    pub gltf: Option<Box<GltfModel>>,
}

impl LoadedModel {
    /// The file's positions in f64, in file order: what a lattice box is fitted around, for
    /// rendering and `deform` alike.
    #[must_use]
    pub fn lattice_points(&self) -> Vec<DVec3> {
        self.scan
            .positions
            .iter()
            .map(|&p| DVec3::from(p))
            .collect()
    }
}

impl From<LoadedMesh> for LoadedModel {
    fn from(obj: LoadedMesh) -> Self {
        Self {
            mesh: obj.mesh,
            scan: obj.scan,
            warnings: obj.warnings,
            gltf: None,
        }
    }
}
