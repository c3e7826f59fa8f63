//! A glTF file's morph targets and `weights` animations as crusher's [`MorphTargets`].
//!
//! Owns: the slot rules: every node that draws a mesh with targets gets one weight slot per
//! target (`node.weights`, else `mesh.weights`, else zero by default), shared by all its
//! primitives; each primitive's target k becomes a [`MorphTarget`] over the whole model (zero
//! outside the primitive), its offsets taken into scene space by the node's matrix (normals by
//! its inverse transpose). A `weights` channel becomes one [`Channel`] per slot. Invariants:
//! every primitive of a mesh has the same number of targets (glTF's rule, checked).

use glam::{DMat3, DMat4, DVec3, DVec4};
use gltf::animation::Property;

use super::GltfFile;
use super::accessor::read;
use crate::channel::{Channel, ChannelTarget, Interpolation};
use crate::mesh::morph::{MorphTarget, MorphTargets};
use crate::{Error, Result};

/// Morph targets as they are collected while the primitives are read.
#[derive(Debug, Default)]
pub(super) struct Collector {
    /// Per node with targets: (node, first slot, slot count).
    nodes: Vec<(usize, usize, usize)>,
    default_weights: Vec<f64>,
    /// (slot, first vertex, position offsets, normal offsets) of each primitive's targets.
    pieces: Vec<(usize, usize, Vec<DVec3>, Vec<DVec3>)>,
}

fn offsets(
    file: &GltfFile,
    accessor: Option<gltf::Accessor<'_>>,
    field: &str,
    count: usize,
) -> Result<Vec<DVec3>> {
    let Some(a) = accessor else {
        return Ok(vec![DVec3::ZERO; count]);
    };
    let e = read(file, a.index(), field)?;
    if e.width != 3 || e.count() != count {
        return Err(file.error(
            field,
            format!("needs a VEC3 per each of the {count} vertices"),
        ));
    }
    let v: Vec<DVec3> = e
        .values
        .chunks_exact(3)
        .map(|c| DVec3::new(c[0], c[1], c[2]))
        .collect();
    if v.iter().any(|d| !d.is_finite()) {
        return Err(file.error(field, "an offset is not finite"));
    }
    Ok(v)
}

impl Collector {
    /// Reads the targets of one drawn primitive (`count` vertices from `first`) of `node`.
    pub(super) fn primitive(
        &mut self,
        file: &GltfFile,
        node: &gltf::Node<'_>,
        global: DMat4,
        primitive: &gltf::Primitive<'_>,
        field: &str,
        (first, count): (usize, usize),
    ) -> Result<()> {
        let targets: Vec<_> = primitive.morph_targets().collect();
        let Some(mesh) = node.mesh() else {
            return Ok(());
        };
        let expected = mesh
            .primitives()
            .map(|p| p.morph_targets().count())
            .max()
            .unwrap_or(0);
        if targets.len() != expected {
            return Err(file.error(
                &format!("{field}.targets"),
                format!(
                    "{} targets, but another primitive of the mesh has {expected}",
                    targets.len()
                ),
            ));
        }
        if targets.is_empty() {
            return Ok(());
        }
        let base = match self.nodes.iter().find(|n| n.0 == node.index()) {
            Some(n) => n.1,
            None => {
                let base = self.default_weights.len();
                let defaults = node.weights().or_else(|| mesh.weights());
                for k in 0..targets.len() {
                    let w = defaults
                        .and_then(|d| d.get(k))
                        .copied()
                        .map_or(0.0, f64::from);
                    if !w.is_finite() {
                        return Err(file.error(
                            &format!("meshes[{}].weights", mesh.index()),
                            "a weight is not finite",
                        ));
                    }
                    self.default_weights.push(w);
                }
                self.nodes.push((node.index(), base, targets.len()));
                base
            }
        };
        let linear = DMat3::from_mat4(global);
        let normal_matrix = linear.inverse().transpose();
        for (k, target) in targets.iter().enumerate() {
            let f = format!("{field}.targets[{k}]");
            let p = offsets(file, target.positions(), &format!("{f}.POSITION"), count)?;
            let n = offsets(file, target.normals(), &format!("{f}.NORMAL"), count)?;
            self.pieces.push((
                base + k,
                first,
                p.iter().map(|d| linear * *d).collect(),
                n.iter().map(|d| normal_matrix * *d).collect(),
            ));
        }
        Ok(())
    }

    /// The model's morph targets over `vertex_count` vertices, with every animation's weight
    /// channels; `None` when nothing has targets.
    pub(super) fn finish(
        self,
        file: &GltfFile,
        vertex_count: usize,
    ) -> Result<Option<MorphTargets>> {
        if self.pieces.is_empty() {
            return Ok(None);
        }
        let targets = self
            .pieces
            .into_iter()
            .map(|(slot, first, p, n)| {
                let mut positions = vec![DVec3::ZERO; vertex_count];
                let mut normals = vec![DVec3::ZERO; vertex_count];
                positions[first..first + p.len()].copy_from_slice(&p);
                normals[first..first + n.len()].copy_from_slice(&n);
                MorphTarget {
                    slot,
                    positions,
                    normals,
                }
            })
            .collect();
        let mut clips = Vec::new();
        for animation in file.document.animations() {
            let mut channels = Vec::new();
            for channel in animation.channels() {
                if channel.target().property() != Property::MorphTargetWeights {
                    continue;
                }
                let node = channel.target().node().index();
                let Some(&(_, base, slots)) = self.nodes.iter().find(|n| n.0 == node) else {
                    continue;
                };
                let sampler = channel.sampler();
                let field = format!(
                    "animations[{}].samplers[{}]",
                    animation.index(),
                    sampler.index()
                );
                let times = read(file, sampler.input().index(), &format!("{field}.input"))?;
                let values = read(file, sampler.output().index(), &format!("{field}.output"))?;
                let interpolation = super::nodes::interpolation_of(&sampler);
                let per_key = if interpolation == Interpolation::CubicSpline {
                    3
                } else {
                    1
                };
                let keys = times.count();
                if times.width != 1 || values.width != 1 || values.count() != keys * per_key * slots
                {
                    return Err(file.error(
                        &format!("{field}.output"),
                        format!("a weights channel of {keys} keys for {slots} targets needs {} SCALAR values", keys * per_key * slots),
                    ));
                }
                for j in 0..slots {
                    let values = (0..keys * per_key)
                        .map(|i| {
                            let (key, part) = (i / per_key, i % per_key);
                            DVec4::new(
                                values.values[(key * per_key + part) * slots + j],
                                0.0,
                                0.0,
                                0.0,
                            )
                        })
                        .collect();
                    let c = Channel {
                        index: base + j,
                        target: ChannelTarget::MorphWeight,
                        interpolation,
                        times: times.values.clone(),
                        values,
                    };
                    c.validate(&field).map_err(|e| match e {
                        Error::Field { reason, .. } => file.error(&field, reason),
                        other => other,
                    })?;
                    channels.push(c);
                }
            }
            clips.push(channels);
        }
        Ok(Some(MorphTargets {
            targets,
            default_weights: self.default_weights,
            clips,
        }))
    }
}
