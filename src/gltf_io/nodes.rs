//! The default scene's node tree as the rest of `gltf_io` reads it: the nodes walked parents
//! first with their rest transforms, each node's place in that walk, the animations' names and
//! a sampler's interpolation. Below `model` (the mesh), `rig` (skeleton, skin, clips) and
//! `morph` (targets and weight channels), which all need it.

use glam::{DMat4, DQuat, DVec3};

use super::GltfFile;
use crate::Result;
use crate::channel::Interpolation;
use crate::skeleton::Trs;

pub(super) fn animation_names(file: &GltfFile) -> Vec<String> {
    file.document
        .animations()
        .map(|a| {
            a.name()
                .filter(|n| !n.is_empty())
                .map_or_else(|| format!("animations[{}]", a.index()), str::to_owned)
        })
        .collect()
}

/// One node met in the walk of the scene.
pub(super) struct Walked {
    pub(super) node: usize,
    pub(super) parent: Option<usize>,
    pub(super) global: DMat4,
    pub(super) rest: Trs,
}

fn trs_of(node: &gltf::Node<'_>) -> Trs {
    let (t, r, s) = node.transform().decomposed();
    Trs {
        translation: DVec3::from(t.map(f64::from)),
        rotation: DQuat::from_array(r.map(f64::from)).normalize(),
        scale: DVec3::from(s.map(f64::from)),
    }
}

/// The scene's nodes, parents first, each with its rest global matrix.
pub(super) fn walk_scene(file: &GltfFile) -> Result<Vec<Walked>> {
    let scene = file
        .document
        .default_scene()
        .or_else(|| file.document.scenes().next())
        .ok_or_else(|| file.error("scenes", "the file has no scene to draw"))?;
    let mut walked: Vec<Walked> = Vec::new();
    let mut seen = vec![false; file.document.nodes().count()];
    let mut stack: Vec<(gltf::Node<'_>, Option<usize>)> = scene
        .nodes()
        .map(|n| (n, None))
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    while let Some((node, parent)) = stack.pop() {
        if std::mem::replace(&mut seen[node.index()], true) {
            return Err(file.error(
                &format!("nodes[{}]", node.index()),
                "is reached twice in the scene (a node has one parent, and no cycles)",
            ));
        }
        let rest = trs_of(&node);
        if !(rest.translation.is_finite() && rest.rotation.is_finite() && rest.scale.is_finite()) {
            return Err(file.error(
                &format!("nodes[{}]", node.index()),
                "its transform is not finite",
            ));
        }
        let local = DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
        let global = parent.map_or(local, |p: usize| walked[p].global * local);
        let me = walked.len();
        walked.push(Walked {
            node: node.index(),
            parent,
            global,
            rest,
        });
        for child in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((child, Some(me)));
        }
    }
    Ok(walked)
}

/// Each node's index in the walk (`usize::MAX`: not in the scene).
pub(super) fn bone_index_of_nodes(file: &GltfFile, walked: &[Walked]) -> Vec<usize> {
    let mut map = vec![usize::MAX; file.document.nodes().count()];
    for (b, w) in walked.iter().enumerate() {
        map[w.node] = b;
    }
    map
}

/// A glTF sampler's interpolation as crusher's.
pub(super) fn interpolation_of(sampler: &gltf::animation::Sampler<'_>) -> Interpolation {
    match sampler.interpolation() {
        gltf::animation::Interpolation::Step => Interpolation::Step,
        gltf::animation::Interpolation::Linear => Interpolation::Linear,
        gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
    }
}
