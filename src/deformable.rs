//! What every deformer starts from, on the CPU or the GPU: a mesh's rest surface, its triangles,
//! the vertices that share a position (for recomputed normals), its lattice and, for a skinned
//! mesh, its rig. The CPU deformations of every blend mode live here, with the semantics the GPU
//! paths implement, so the article's `cpu` path, the GPU-against-CPU checks, `compare` and
//! `deform` all compute the same thing. No Vulkan here.
//!
//! Invariants: `rest`, the rig's skin and every pruned weight set have one entry per vertex, in
//! the mesh's vertex order; pruned weights are packed exactly as the GPU stores them (so CPU and
//! GPU top-K agree to the bit in their weights).

use std::collections::HashMap;

use glam::{DMat4, DVec3};

use crate::ffd::blend::Weights;
use crate::ffd::deform::recompute_normals;
use crate::ffd::prune::PackedWeights;
use crate::ffd::{
    BlendMode, DeformSettings, FastDeformer, FastPalette, Lattice, NormalMode, Palette,
    PrunedWeights, deform_pruned, deform_reference,
};
use crate::mesh::{Mesh, PositionGroups, SurfaceVertex};
use crate::skeleton::layer::{LatticeTarget, LayeredRig};
use crate::{Error, Result};

/// A mesh ready to deform by its lattice (and rig).
#[derive(Debug, Clone)]
pub struct Deformable {
    /// The lattice the weights are computed in.
    pub lattice: Lattice,
    /// The rest surface (the CPU deformers' input).
    pub rest: Vec<SurfaceVertex>,
    /// Triangle list, three indices per triangle (empty for a point cloud).
    pub indices: Vec<u32>,
    /// Vertices grouped by rest position, for recomputed normals.
    pub groups: PositionGroups,
    /// The skeleton, skin and lattice bone of a skinned mesh.
    pub rig: Option<LayeredRig>,
    /// Pruned weights by mode, packed as the GPU stores them (and the packed bytes), built on
    /// first use.
    pruned: HashMap<BlendMode, (PrunedWeights, PackedWeights)>,
    /// For an instance of a shared mesh: the first instance's lattice and rest points, which
    /// its pruned weights are made from (the GPU draws every instance with the first one's),
    /// so that near-equal weights are pruned alike on both.
    pruned_from: Option<Box<(Lattice, Vec<DVec3>)>>,
}

/// How close an instance's rest positions must lie to the first instance's, placed, in
/// lattice diagonals: f32 rounding of placed coordinates, with room to spare.
const INSTANCE_TOLERANCE: f64 = 1e-5;

impl Deformable {
    /// `mesh` in `lattice`, skinned by `rig` when it has one.
    pub fn new(mesh: &Mesh, lattice: &Lattice, rig: Option<&LayeredRig>) -> Result<Self> {
        if let Some(rig) = rig
            && rig.skin.vertices.len() != mesh.vertex_count()
        {
            return Err(Error::Invalid(format!(
                "{}: skin weights for {} vertices, but the mesh has {}",
                mesh.name,
                rig.skin.vertices.len(),
                mesh.vertex_count()
            )));
        }
        Ok(Self {
            lattice: *lattice,
            rest: mesh.surface(),
            indices: mesh.indices.clone(),
            groups: PositionGroups::new(&mesh.positions, &mesh.indices),
            rig: rig.cloned(),
            pruned: HashMap::new(),
            pruned_from: None,
        })
    }

    /// A point cloud (no triangles) in `lattice`: what `crusher deform` deforms.
    #[must_use]
    pub fn points(rest: Vec<SurfaceVertex>, lattice: &Lattice) -> Self {
        let positions: Vec<glam::Vec3> = rest.iter().map(|v| v.position.into()).collect();
        Self {
            lattice: *lattice,
            groups: PositionGroups::new(&positions, &[]),
            rest,
            indices: Vec::new(),
            rig: None,
            pruned: HashMap::new(),
            pruned_from: None,
        }
    }

    /// Whether this mesh is `first` placed by a rotation, a uniform scale and a translation
    /// (the same triangles, a lattice of the same kind moved with it, every rest vertex where
    /// the placement takes `first`'s, within f32 rounding), and if so that placement: it can
    /// then be drawn as an instance of `first`, with `first`'s vertex and weight buffers.
    #[must_use]
    pub fn placement_from(&self, first: &Deformable) -> Option<DMat4> {
        let (a, b) = (&first.lattice, &self.lattice);
        let same_kind = a.dims == b.dims
            && a.bases == b.bases
            && a.outside == b.outside
            && a.strength == b.strength;
        if !same_kind
            || self.rig.is_some()
            || first.rig.is_some()
            || self.indices != first.indices
            || self.rest.len() != first.rest.len()
        {
            return None;
        }
        let scale = b.extent / a.extent;
        if (scale - DVec3::splat(scale.x)).abs().max_element() > 1e-9 * scale.x {
            return None;
        }
        // x ↦ world_b(local_a(x)): R_b (min_b + s (R_a⁻¹ x − min_a)).
        let turn = (b.rotation * a.rotation.inverse()).normalize();
        let shift = b.rotation * (b.min - a.min * scale.x);
        let placement = DMat4::from_scale_rotation_translation(DVec3::splat(scale.x), turn, shift);
        let tolerance = INSTANCE_TOLERANCE * b.diagonal();
        let fits = first.rest.iter().zip(&self.rest).all(|(from, to)| {
            let placed = placement.transform_point3(glam::Vec3::from(from.position).as_dvec3());
            let turned = turn * glam::Vec3::from(from.normal).as_dvec3();
            placed.distance(glam::Vec3::from(to.position).as_dvec3()) <= tolerance
                && turned.distance(glam::Vec3::from(to.normal).as_dvec3()) <= 1e-4
        });
        fits.then_some(placement)
    }

    /// Makes this mesh prune its weights from `first`'s rest points in `first`'s lattice, as
    /// the GPU does when it draws this mesh as an instance of `first`.
    pub fn prune_as(&mut self, first: &Deformable) {
        self.pruned_from = Some(Box::new((first.lattice, first.rest_points())));
        self.pruned.clear();
    }

    /// The number of vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.rest.len()
    }

    /// Replaces the shape being deformed (a morphed one, same vertices): weights are made from
    /// it again on next use, so every mode deforms the shape it is given.
    pub fn set_shape(&mut self, rest: Vec<SurfaceVertex>) -> Result<()> {
        if rest.len() != self.rest.len() {
            return Err(Error::Invalid(format!(
                "a shape of {} vertices for a mesh of {}",
                rest.len(),
                self.rest.len()
            )));
        }
        self.rest = rest;
        self.pruned.clear();
        Ok(())
    }

    /// The rest positions in f64 (what weights are computed from).
    #[must_use]
    pub fn rest_points(&self) -> Vec<DVec3> {
        self.rest
            .iter()
            .map(|v| glam::Vec3::from(v.position).as_dvec3())
            .collect()
    }

    fn rest_normals(&self) -> Vec<DVec3> {
        self.rest
            .iter()
            .map(|v| glam::Vec3::from(v.normal).as_dvec3())
            .collect()
    }

    /// Palette entries: the CVs, then the bones of a skinned mesh.
    pub fn palette_entries(&self) -> usize {
        self.lattice.cv_count() + self.rig.as_ref().map_or(0, LayeredRig::bone_count)
    }

    /// The pruned weights of `mode` (top-K, or joints for a skinned mesh), unpacked: a plain
    /// mesh's K largest FFD weights, a skinned one's K largest combined CV and bone weights.
    pub fn prune(&self, mode: BlendMode) -> Result<PrunedWeights> {
        // An instance prunes where its first instance's weights come from.
        let own;
        let (lattice, points) = match &self.pruned_from {
            Some(first) => (&first.0, first.1.as_slice()),
            None => {
                own = self.rest_points();
                (&self.lattice, own.as_slice())
            }
        };
        let cv_count = self.lattice.cv_count();
        let (k, prune) = mode
            .pruning()
            .ok_or_else(|| Error::Invalid(format!("{mode} does not prune its weights")))?;
        match &self.rig {
            None if mode.deforms_joints() => Err(joints_need_a_skeleton()),
            None => PrunedWeights::new(lattice, points, k, prune),
            Some(rig) => {
                let target = if mode.deforms_joints() {
                    LatticeTarget::Joints {
                        count: rig.joints.len(),
                    }
                } else {
                    LatticeTarget::Vertices
                };
                let rows = rig.pruned_rows(lattice, points, target, cv_count, k, prune)?;
                PrunedWeights::from_selections(rows, k, prune)
            }
        }
    }

    /// The pruned weights of `mode` packed as the GPU stores them, and the packed bytes;
    /// built on first use.
    pub fn packed(&mut self, mode: BlendMode) -> Result<&(PrunedWeights, PackedWeights)> {
        if !self.pruned.contains_key(&mode) {
            let mut pruned = self.prune(mode)?;
            let packed = pruned.pack(self.palette_entries());
            self.pruned.insert(mode, (pruned, packed));
        }
        Ok(&self.pruned[&mode])
    }

    /// The matrices a skinned mesh's palette holds in `mode`: the CVs carried by the lattice
    /// bone and the other bones (vertex modes), or the joints the lattice deforms and the bones
    /// (`joints`). Refuses a plain mesh.
    pub fn rig_palette(
        &self,
        palette: &Palette,
        skinning: &[DMat4],
        mode: BlendMode,
    ) -> Result<Vec<DMat4>> {
        let rig = self
            .rig
            .as_ref()
            .ok_or_else(|| Error::Invalid("the mesh has no skeleton".into()))?;
        if mode.deforms_joints() {
            rig.joint_palette(&self.lattice, palette, skinning, self.lattice.cv_count())
        } else {
            rig.vertex_palette(&self.lattice, palette, skinning)
        }
    }

    /// The exact deformation in f64, with all weights: the lattice's (on its bone, then the
    /// skin, for a skinned mesh) with `normals` (rest normals for `recompute`, which is done on
    /// the deformed surface afterwards).
    pub fn reference_surface(
        &self,
        palette: &Palette,
        skinning: &[DMat4],
        normals: NormalMode,
    ) -> Result<Vec<SurfaceVertex>> {
        let points = self.rest_points();
        let rest_normals = self.rest_normals();
        let (positions, normals) = match &self.rig {
            Some(rig) => {
                let composed = self.rig_palette(palette, skinning, BlendMode::Exact)?;
                rig.deform_reference(&self.lattice, &composed, &points, &rest_normals, normals)?
            }
            None => deform_reference(&self.lattice, palette, &points, &rest_normals, normals)?,
        };
        Ok(SurfaceVertex::from_f64(&positions, &normals))
    }

    /// The article's path, every frame: all weights, into `out` (the mapped vertex buffer).
    /// A plain mesh goes through the fast f32 deformer; a skinned one through its exact
    /// layered deformation. `recompute` normals are left to the caller (rest normals here).
    pub fn deform_into(
        &self,
        palette: &Palette,
        skinning: &[DMat4],
        normals: NormalMode,
        out: &mut [SurfaceVertex],
    ) -> Result<()> {
        let normals = without_recompute(normals);
        if self.rig.is_some() {
            let surface = self.reference_surface(palette, skinning, normals)?;
            out.copy_from_slice(&surface);
            return Ok(());
        }
        FastDeformer::new(&self.lattice, palette)?.deform_into(&self.rest, normals, out)
    }

    /// The deformed surface with the semantics of the GPU's `settings.blend` (pruned weights
    /// packed the GPU's way for top-K and joints, all weights otherwise) and normals
    /// (recomputed face normals included): what the GPU draws, computed on the CPU.
    pub fn surface(
        &self,
        palette: &Palette,
        skinning: &[DMat4],
        settings: &DeformSettings,
    ) -> Result<Vec<SurfaceVertex>> {
        let mut out = vec![SurfaceVertex::default(); self.rest.len()];
        let normals = without_recompute(settings.normals);
        match settings.blend.weights() {
            Weights::Pruned { .. } => {
                let built;
                let pruned = match self.pruned.get(&settings.blend) {
                    Some((p, _)) => p,
                    None => {
                        let mut p = self.prune(settings.blend)?;
                        p.pack(self.palette_entries());
                        built = p;
                        &built
                    }
                };
                let fast = match &self.rig {
                    Some(_) => FastPalette::from_matrices(&self.rig_palette(
                        palette,
                        skinning,
                        settings.blend,
                    )?)?,
                    None => FastPalette::new(&self.lattice, palette)?,
                };
                deform_pruned(&fast, pruned, &self.rest, normals, &mut out)?;
            }
            Weights::All | Weights::Evaluated | Weights::Host => {
                self.deform_into(palette, skinning, normals, &mut out)?;
            }
        }
        if settings.normals == NormalMode::Recompute {
            recompute_normals(&mut out, &self.indices, &self.groups);
        }
        Ok(out)
    }
}

/// Recomputed normals are made from the deformed positions afterwards: deform with rest ones.
fn without_recompute(normals: NormalMode) -> NormalMode {
    match normals {
        NormalMode::Recompute => NormalMode::Rest,
        other => other,
    }
}

/// The error for `joints` on a mesh without a skeleton.
#[must_use]
pub fn joints_need_a_skeleton() -> Error {
    Error::Invalid(
        "the joints mode needs a skeleton: its lattice deforms the joints of the bone it rides (a scene with [skeleton])"
            .into(),
    )
}
