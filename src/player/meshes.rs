//! Which deformable mesh draws each object of a scene: objects that are placed copies of an
//! earlier object's mesh and lattice become its instances (when instancing is on), every
//! other object a mesh of its own; and the captured surface put back in object order.
//!
//! Invariants: the first object is mesh 0's instance 0; a mesh's instances are in object
//! order; an instance's own CPU copy prunes as its first instance does.

use std::sync::Arc;

use crate::Result;
use crate::deformable::Deformable;
use crate::gpu::Context;
use crate::mesh::{Mesh, SurfaceVertex};
use crate::render::{DeformableMesh, MeshInstance};
use crate::scene::Scene;
use crate::skeleton::layer::LayeredRig;

/// Whether the objects of a scene that share a model are drawn as instances of one mesh (one
/// draw per model and pass, each instance's palette found by `gl_InstanceIndex`) or each as a
/// mesh of its own (one draw per object and pass, its palette bound alone).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Instancing {
    /// Instanced on a GPU; one mesh per object on a CPU device (lavapipe), whose shaders read a
    /// palette indexed by the instance as eight-lane gathers where a mesh of its own reads it
    /// by constant index (docs/PERFORMANCE.md, "Many objects").
    #[default]
    Auto,
    /// Always instanced.
    On,
    /// Always one mesh per object.
    Off,
}

impl Instancing {
    /// Whether objects are drawn as instances on `ctx`'s device.
    #[must_use]
    pub fn instanced(self, ctx: &Context) -> bool {
        match self {
            Self::On => true,
            Self::Off => false,
            Self::Auto => ctx.info.device_type != ash::vk::PhysicalDeviceType::CPU,
        }
    }
}

/// Where an object is drawn: which deformable mesh, and which of its instances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct DrawnAs {
    pub(super) mesh: usize,
    pub(super) instance: usize,
}

/// Uploads the scene's objects: when `instanced`, each object that is a placed copy of an
/// earlier one's mesh ([`Deformable::placement_from`]) becomes an instance of that mesh; every
/// other object is a mesh of its own (the first object's skinned when `rig` is given). Each
/// object's CPU copy is made once: the first of a mesh's goes into it, the others into its
/// instances. Returns the meshes and where each object is drawn.
pub(super) fn upload_objects(
    ctx: &Arc<Context>,
    scene: &Scene,
    rig: Option<&LayeredRig>,
    instanced: bool,
) -> Result<(Vec<DeformableMesh>, Vec<DrawnAs>)> {
    let objects = std::iter::once((&scene.mesh, &scene.lattice))
        .chain(scene.others.iter().map(|o| (&o.mesh, &o.lattice)));
    // Each mesh's model, its first object's CPU copy (which later ones are matched against)
    // and its instances.
    let mut firsts: Vec<(&Mesh, Deformable, Vec<MeshInstance>)> = Vec::new();
    let mut drawn_as = Vec::new();
    for (object, (mesh, lattice)) in objects.enumerate() {
        let mut own = Deformable::new(mesh, lattice, if object == 0 { rig } else { None })?;
        let shared = firsts
            .iter_mut()
            .enumerate()
            .filter(|_| instanced)
            .find_map(|(index, first)| own.placement_from(&first.1).map(|to| (index, first, to)));
        match shared {
            Some((index, (_, first, instances), to_instance)) => {
                own.prune_as(first);
                instances.push(MeshInstance {
                    source: own,
                    to_instance,
                });
                drawn_as.push(DrawnAs {
                    mesh: index,
                    instance: instances.len(),
                });
            }
            None => {
                drawn_as.push(DrawnAs {
                    mesh: firsts.len(),
                    instance: 0,
                });
                firsts.push((mesh, own, Vec::new()));
            }
        }
    }
    let meshes = firsts
        .into_iter()
        .map(|(mesh, first, instances)| DeformableMesh::instanced(ctx, mesh, first, instances))
        .collect::<Result<Vec<_>>>()?;
    Ok((meshes, drawn_as))
}

/// A surface listed as the renderer captures it (each of `meshes`' instances in turn) in the
/// scene's object order, each object drawn as `drawn_as` says.
pub(super) fn in_object_order(
    meshes: &[DeformableMesh],
    drawn_as: &[DrawnAs],
    captured: &[SurfaceVertex],
) -> Result<Vec<SurfaceVertex>> {
    let mut starts = Vec::with_capacity(meshes.len());
    let mut at = 0;
    for mesh in meshes {
        starts.push(at);
        at += mesh.vertex_count as usize * mesh.instance_count();
    }
    if at != captured.len() {
        return Err(crate::Error::Invalid(format!(
            "{} vertices captured for a scene of {at}",
            captured.len()
        )));
    }
    let mut out = Vec::with_capacity(captured.len());
    for drawn in drawn_as {
        let vertices = meshes[drawn.mesh].vertex_count as usize;
        let first = starts[drawn.mesh] + drawn.instance * vertices;
        out.extend_from_slice(&captured[first..first + vertices]);
    }
    Ok(out)
}
