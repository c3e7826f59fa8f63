//! The instances of a `DeformableMesh`: objects of a scene that share a model, drawn from the
//! first one's vertex, index and weight buffers in one instanced draw per pass, each with its
//! own palette (DX8's matrix palette, one per object).
//!
//! Invariants: instance 0 is the mesh's own `source`; every other is a copy of it placed by a
//! rotation, a uniform scale and a translation (`Deformable::placement_from`), with its own
//! CPU copy (its rest surface where the scene put it, its lattice, pruned as the first is) for
//! the `cpu` path and the CPU references. Instance `k`'s palette starts at `k` palettes into
//! the palette buffers and its deformed surface at `k · vertex_count` vertices. Colours are
//! shared until an instance's differ; then each instance has its own buffer and is drawn
//! alone (`ColorsApart`, written by `instance_colors`).

use glam::DMat4;

use super::super::gpu_mesh::ColorVertex;
use super::super::uniforms::{InstanceRecord, LatticeUniforms};
use crate::deformable::Deformable;
use crate::gpu::{self, Buffer};
use crate::mesh::SurfaceVertex;
use crate::{Error, Result};

/// An instance after the first: its own CPU copy of the mesh and where the first instance's
/// rest surface goes to become its own.
#[derive(Debug, Clone)]
pub struct MeshInstance {
    /// The instance's mesh where the scene put it, in its own lattice.
    pub source: Deformable,
    /// The first instance's rest surface to this one's: rotation, uniform scale, translation.
    pub to_instance: DMat4,
}

/// Refuses instances that the shaders cannot draw: skinned meshes (their palette holds bones
/// too) and more instances than one pre-pass grid holds.
pub(super) fn check(
    first: &Deformable,
    instances: &[MeshInstance],
    limits: &gpu::Limits,
) -> Result<()> {
    if instances.is_empty() {
        return Ok(());
    }
    if first.rig.is_some() || instances.iter().any(|i| i.source.rig.is_some()) {
        return Err(Error::Invalid(
            "a skinned mesh is drawn once, not as instances".into(),
        ));
    }
    let count = 1 + instances.len() as u64;
    if count > u64::from(limits.max_compute_work_group_count_z) {
        return Err(Error::Limit(format!(
            "{count} instances of one mesh, more than the device's maxComputeWorkGroupCount[2] of {}",
            limits.max_compute_work_group_count_z
        )));
    }
    Ok(())
}

/// Every instance's CPU copy, in instance order: `first`, then `instances`' own.
pub(super) fn sources<'a>(
    first: &'a Deformable,
    instances: &'a [MeshInstance],
) -> impl Iterator<Item = &'a Deformable> {
    std::iter::once(first).chain(instances.iter().map(|i| &i.source))
}

/// Every instance's rest surface, one after another: the deformed surface before any frame.
pub(super) fn every_rest(first: &Deformable, instances: &[MeshInstance]) -> Vec<SurfaceVertex> {
    sources(first, instances)
        .flat_map(|s| s.rest.iter().copied())
        .collect()
}

/// The instances' records, the first's (the identity placement) first.
pub(super) fn records(first: &Deformable, instances: &[MeshInstance]) -> Vec<InstanceRecord> {
    let vertices = first.rest.len() as u32;
    let placements =
        std::iter::once(DMat4::IDENTITY).chain(instances.iter().map(|i| i.to_instance));
    sources(first, instances)
        .zip(placements)
        .zip(0u32..)
        .map(|((source, to_instance), k)| InstanceRecord {
            to_instance: to_instance.as_mat4(),
            lattice: LatticeUniforms::new(&source.lattice),
            first_vertex: [k * vertices, 0, 0, 0],
        })
        .collect()
}

/// The instances' own colour streams, once one differs from the others.
#[derive(Default)]
pub(super) struct ColorsApart {
    /// Each instance's colours, as last set (empty while every instance has the mesh's).
    pub(super) streams: Vec<Vec<ColorVertex>>,
    /// Their buffers, while they differ.
    pub(super) buffers: Vec<Buffer>,
}
