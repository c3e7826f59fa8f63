//! A glTF file's skeleton, animations and skin as crusher's [`Skeleton`] and [`SkinWeights`].
//!
//! Owns: the node-to-bone mapping rules of [`super::model`] (every node of the scene is a bone,
//! parents first; a joint's inverse bind is the file's times the skinned node's inverse), every
//! animation as a clip of [`Channel`]s, and skin weights normalised and pruned to
//! [`MAX_INFLUENCES`]. Invariants: a clip's channels pass [`Channel::validate`]; every vertex's
//! weights sum to one.

use glam::{DMat4, DVec3, DVec4};
use gltf::animation::Property;

use super::GltfFile;
use super::accessor::read;
use super::nodes::{Walked, animation_names, bone_index_of_nodes, interpolation_of};
use crate::channel::{Channel, ChannelTarget};
use crate::skeleton::{Bone, Influences, MAX_BONES, MAX_INFLUENCES, Skeleton, SkinWeights};
use crate::{Error, Result};

/// The skeleton of the scene's nodes, with the skin's inverse binds.
pub(super) fn skeleton_of(
    file: &GltfFile,
    walked: &[Walked],
    skin: Option<(usize, DMat4)>,
) -> Result<Skeleton> {
    if walked.len() > MAX_BONES {
        return Err(file.error(
            "nodes",
            format!(
                "the scene has {} nodes; crusher's palette takes at most {MAX_BONES} bones",
                walked.len()
            ),
        ));
    }
    let bone_of_node = bone_index_of_nodes(file, walked);
    let mut inverse_binds: Vec<DMat4> = walked.iter().map(|w| w.global.inverse()).collect();
    if let Some((index, skinned)) = skin {
        let skin = file
            .document
            .skins()
            .nth(index)
            .ok_or_else(|| file.error("skins", "missing"))?;
        let field = format!("skins[{index}]");
        let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
        if joints.len() > MAX_BONES {
            return Err(file.error(
                &format!("{field}.joints"),
                format!(
                    "{} joints; crusher's palette takes at most {MAX_BONES}",
                    joints.len()
                ),
            ));
        }
        let binds = match skin.inverse_bind_matrices() {
            Some(a) => {
                let f = format!("{field}.inverseBindMatrices");
                let e = read(file, a.index(), &f)?;
                if e.width != 16 || e.count() < joints.len() {
                    return Err(
                        file.error(&f, format!("needs a MAT4 per joint ({})", joints.len()))
                    );
                }
                (0..joints.len())
                    .map(|j| {
                        let m = DMat4::from_cols_slice(e.element(j));
                        if m.is_finite() {
                            Ok(m)
                        } else {
                            Err(file.error(&f, format!("matrix {j} is not finite")))
                        }
                    })
                    .collect::<Result<Vec<_>>>()?
            }
            None => vec![DMat4::IDENTITY; joints.len()],
        };
        let unskin = skinned.inverse();
        for (&node, bind) in joints.iter().zip(&binds) {
            let bone = bone_of_node[node];
            if bone == usize::MAX {
                return Err(file.error(
                    &format!("{field}.joints"),
                    format!("joint node {node} is not in the scene"),
                ));
            }
            inverse_binds[bone] = *bind * unskin;
        }
    }
    let heads: Vec<DVec3> = walked.iter().map(|w| w.global.w_axis.truncate()).collect();
    let diagonal = {
        let (lo, hi) = heads
            .iter()
            .fold((heads[0], heads[0]), |(lo, hi), h| (lo.min(*h), hi.max(*h)));
        (hi - lo).length().max(1e-3)
    };
    let bones = walked
        .iter()
        .enumerate()
        .map(|(b, w)| {
            let head = heads[b];
            let children: Vec<DVec3> = walked
                .iter()
                .enumerate()
                .filter(|(_, c)| c.parent == Some(b))
                .map(|(c, _)| heads[c])
                .filter(|h| (*h - head).length() > 1e-9 * diagonal)
                .collect();
            let tail = if children.is_empty() {
                let along = w
                    .parent
                    .map(|p| (head - heads[p]) * 0.5)
                    .filter(|d| d.length() > 1e-9 * diagonal)
                    .unwrap_or(DVec3::Y * diagonal * 0.05);
                head + along
            } else {
                children.iter().copied().sum::<DVec3>() / children.len() as f64
            };
            let tail = if (tail - head).length() > 1e-9 {
                tail
            } else {
                head + DVec3::Y * diagonal * 0.05
            };
            Bone {
                name: file.node_name(w.node),
                parent: w.parent,
                head,
                tail,
            }
        })
        .collect::<Vec<_>>();
    let mut bones = bones;
    for b in 0..bones.len() {
        if bones[..b].iter().any(|o| o.name == bones[b].name) {
            bones[b].name = format!("{}#{}", bones[b].name, walked[b].node);
        }
    }
    let rest = walked.iter().map(|w| w.rest).collect();
    let mut skeleton = Skeleton::with_rest(bones, rest, inverse_binds)?;
    skeleton.looping = true;
    Ok(skeleton)
}

/// Every animation's name and channels (driving `skeleton`'s bones).
pub(super) fn clips_of(
    file: &GltfFile,
    bone_of_node: &[usize],
    warnings: &mut Vec<String>,
) -> Result<Vec<(String, Vec<Channel>)>> {
    let names = animation_names(file);
    let mut clips = Vec::new();
    for a in file.document.animations() {
        let mut channels = Vec::new();
        for channel in a.channels() {
            let field = format!("animations[{}].channels[{}]", a.index(), channel.index());
            let node = channel.target().node().index();
            let bone = bone_of_node[node];
            if bone == usize::MAX {
                warnings.push(format!(
                    "{}: {field} drives node {node}, which is not in the scene; ignored",
                    file.path.display()
                ));
                continue;
            }
            let target = match channel.target().property() {
                Property::Translation => ChannelTarget::Translation,
                Property::Rotation => ChannelTarget::Rotation,
                Property::Scale => ChannelTarget::Scale,
                // Morph weights are the morph layer's (`super::morph`).
                Property::MorphTargetWeights => continue,
            };
            let sampler = channel.sampler();
            let sampler_field = format!("animations[{}].samplers[{}]", a.index(), sampler.index());
            let times = read(
                file,
                sampler.input().index(),
                &format!("{sampler_field}.input"),
            )?;
            let values = read(
                file,
                sampler.output().index(),
                &format!("{sampler_field}.output"),
            )?;
            let interpolation = interpolation_of(&sampler);
            let expected_width = if target == ChannelTarget::Rotation {
                4
            } else {
                3
            };
            if values.width != expected_width || times.width != 1 {
                return Err(file.error(
                    &format!("{sampler_field}.output"),
                    format!("needs VEC{expected_width} values and SCALAR times"),
                ));
            }
            let values = (0..values.count())
                .map(|i| {
                    let e = values.element(i);
                    if expected_width == 4 {
                        DVec4::new(e[0], e[1], e[2], e[3])
                    } else {
                        DVec4::new(e[0], e[1], e[2], 0.0)
                    }
                })
                .collect();
            // `bone` came from the walk of the scene, so only the keys need checking.
            let channel = Channel {
                index: bone,
                target,
                interpolation,
                times: times.values,
                values,
            };
            channel.validate(&sampler_field).map_err(|e| match e {
                Error::Field { reason, .. } => file.error(&sampler_field, reason),
                other => other,
            })?;
            channels.push(channel);
        }
        clips.push((names[a.index()].clone(), channels));
    }
    Ok(clips)
}

/// Each vertex's influences: normalised, the [`MAX_INFLUENCES`] largest kept.
pub(super) fn skin_weights(
    file: &GltfFile,
    influences: Vec<Vec<(usize, f64)>>,
    skinned: bool,
    warnings: &mut Vec<String>,
) -> Result<SkinWeights> {
    let (mut renormalised, mut pruned, mut lowest) = (0usize, 0usize, f64::INFINITY);
    let mut vertices = Vec::with_capacity(influences.len());
    for (v, mut pairs) in influences.into_iter().enumerate() {
        // One bone named twice counts once, with its weights added.
        pairs.sort_by_key(|p| p.0);
        pairs.dedup_by(|b, a| {
            let same = a.0 == b.0;
            if same {
                a.1 += b.1;
            }
            same
        });
        let sum: f64 = pairs.iter().map(|p| p.1).sum();
        if sum.is_nan() || sum <= 0.0 {
            return Err(file.error(
                "meshes",
                format!("vertex {v} (glTF order) has no skin weight"),
            ));
        }
        if (sum - 1.0).abs() > 1e-6 {
            renormalised += 1;
            lowest = lowest.min(sum);
        }
        pairs.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        if pairs.len() > MAX_INFLUENCES {
            pruned += 1;
            pairs.truncate(MAX_INFLUENCES);
        }
        let total: f64 = pairs.iter().map(|p| p.1).sum();
        let mut inf = Influences::default();
        for (slot, (bone, w)) in pairs.iter().enumerate() {
            inf.bones[slot] = *bone as u16;
            inf.weights[slot] = w / total;
        }
        vertices.push(inf);
    }
    if skinned && renormalised > 0 {
        warnings.push(format!(
            "{}: {renormalised} vertices have skin weights that do not sum to 1 (lowest sum {lowest:.4}); normalised, as three.js and Blender do",
            file.path.display()
        ));
    }
    if pruned > 0 {
        warnings.push(format!(
            "{}: {pruned} vertices have more than {MAX_INFLUENCES} bones; the {MAX_INFLUENCES} largest weights are kept, renormalised",
            file.path.display()
        ));
    }
    Ok(SkinWeights { vertices })
}
