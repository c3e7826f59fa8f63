//! The model a glTF file holds, as crusher's domain objects.
//!
//! Owns: [`GltfModel`] and [`load`]. The default scene (or the first) is walked depth first in
//! the order its nodes list their children; every mesh primitive of every node with a mesh
//! becomes part of one [`Mesh`], concatenated in node, mesh and primitive order (glTF order, the
//! order `deform` writes OBJ vertices in). Invariants:
//! - rest positions are in scene space: a vertex v of a node with global matrix M sits at M·v
//!   (for a skinned node too: in a well-formed file, and in all the samples, the bind pose
//!   places the skin where its node does);
//! - with a skin or an animation, every node of the scene is a bone (parents first). A joint's
//!   inverse bind is the file's matrix times M⁻¹ of the skinned node, so its skinning matrix
//!   takes scene-space rest positions to the posed ones; another node's inverse bind is its
//!   rest global inverse, so a mesh that hangs under an animated node moves with it rigidly;
//! - skin weights are normalised (the file's may not sum to one: CesiumMan has 210 such
//!   vertices), and at most [`crate::skeleton::MAX_INFLUENCES`] are kept (the largest, renormalised), each with
//!   one warning naming how many vertices it changed.

use glam::{DMat4, DVec3, Vec3};
use gltf::mesh::{Mode, Semantic};

use super::accessor::{Elements, read};
use super::nodes::{bone_index_of_nodes, walk_scene};
use super::{GltfFile, morph, rig, texture};
use crate::channel::Channel;
use crate::mesh::morph::MorphTargets;
use crate::mesh::{Material, Mesh, MeshTexture, smooth_normals};
use crate::skeleton::{Skeleton, SkinWeights};
use crate::{Error, Result};

/// glTF's default material colour (a primitive without a material is white).
pub const DEFAULT_BASE_COLOR: [f32; 3] = [1.0, 1.0, 1.0];

/// Where one drawn primitive's vertices are in the model.
#[derive(Debug, Clone, PartialEq)]
pub struct PrimitiveInstance {
    /// The node that draws it.
    pub node: usize,
    /// Its mesh.
    pub mesh: usize,
    /// Its index in the mesh.
    pub primitive: usize,
    /// Its first vertex in the model's vertex order.
    pub first_vertex: usize,
    /// Its vertex count.
    pub vertex_count: usize,
    /// The node's global matrix at rest (scene space = this × the file's positions).
    pub node_matrix: DMat4,
    /// Its POSITION accessor.
    pub position_accessor: usize,
    /// Its NORMAL accessor, if it has one.
    pub normal_accessor: Option<usize>,
}

/// A loaded glTF model.
#[derive(Debug, Clone)]
pub struct GltfModel {
    /// The file's name in messages.
    pub name: String,
    /// The rest positions in f64 (the file's values through the node matrices).
    pub points: Vec<DVec3>,
    /// The primitives in the order their vertices are concatenated.
    pub primitives: Vec<PrimitiveInstance>,
    /// Every node as a bone, at rest, without channels (when the file has a skin or an
    /// animation); see [`GltfModel::skeleton_playing`].
    pub skeleton: Option<Skeleton>,
    /// Each vertex's bones (with [`GltfModel::skeleton`]).
    pub skin: Option<SkinWeights>,
    /// Every animation: its name (or `animations[i]`) and channels, in file order.
    pub clips: Vec<(String, Vec<Channel>)>,
    /// The morph targets (applied before the skin), if any primitive has some.
    pub morph: Option<MorphTargets>,
}

/// What [`load`] gives: the triangles (in scene space at rest), the rest of the model, and the
/// warnings raised, for the caller to report.
pub type Loaded = (Mesh, GltfModel, Vec<String>);

impl GltfModel {
    /// The skeleton playing animation `choice` (a name or an index; `None`: the first, if
    /// any), looping; `None` without a skeleton.
    pub fn skeleton_playing(&self, choice: Option<&str>) -> Result<Option<Skeleton>> {
        let Some(skeleton) = &self.skeleton else {
            return match choice {
                Some(c) => Err(Error::field(
                    &self.name,
                    "animations",
                    format!("no animation `{c}`: the file has no skin and no animation"),
                )),
                None => Ok(None),
            };
        };
        let mut skeleton = skeleton.clone();
        if let Some(i) = self.pick_animation(choice)? {
            skeleton.channels = self.clips[i].1.clone();
        }
        Ok(Some(skeleton))
    }

    /// Which animation plays: by name or by index (`None`: the first).
    pub fn pick_animation(&self, choice: Option<&str>) -> Result<Option<usize>> {
        let names: Vec<&str> = self.clips.iter().map(|c| c.0.as_str()).collect();
        let Some(choice) = choice else {
            return Ok((!names.is_empty()).then_some(0));
        };
        if let Some(i) = names.iter().position(|n| *n == choice) {
            return Ok(Some(i));
        }
        if let Ok(i) = choice.parse::<usize>()
            && i < names.len()
        {
            return Ok(Some(i));
        }
        Err(Error::field(
            &self.name,
            "animations",
            format!(
                "no animation `{choice}`: the file has {}",
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names
                        .iter()
                        .enumerate()
                        .map(|(i, n)| format!("{i} `{n}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                }
            ),
        ))
    }

    /// Turns the model by `rotation` about the origin (`--fit rotate`): its points, node
    /// matrices, morph offsets and skeleton, as [`GltfModel::place`] moves them.
    pub fn rotate(&mut self, rotation: glam::DMat3) {
        if let Some(morph) = &mut self.morph {
            morph.rotate(rotation);
        }
        // `place` scales the offsets by the matrix's (unit) scale, which leaves them as turned.
        self.place(DMat4::from_mat3(rotation));
    }

    /// Moves the model by `placement` (a uniform scale, a rotation and a translation), its
    /// skeleton too (the caller moves the mesh).
    pub fn place(&mut self, placement: DMat4) {
        for p in &mut self.points {
            *p = placement.transform_point3(*p);
        }
        if let Some(morph) = &mut self.morph {
            // A uniform scale (and a translation, which offsets do not see).
            morph.scale(placement.x_axis.length());
        }
        for primitive in &mut self.primitives {
            primitive.node_matrix = placement * primitive.node_matrix;
        }
        if let Some(skeleton) = &mut self.skeleton {
            for (_, channels) in &mut self.clips {
                skeleton.place_root_channels(channels, placement);
            }
            skeleton.place(placement);
        }
    }
}

/// Triangle indices of a primitive with `count` vertices, strips and fans converted.
fn triangles(
    file: &GltfFile,
    primitive: &gltf::Primitive<'_>,
    field: &str,
    count: usize,
) -> Result<Vec<u32>> {
    let order: Vec<u32> = match primitive.indices() {
        Some(a) => {
            let elements = read(file, a.index(), &format!("{field}.indices"))?;
            let mut order = Vec::with_capacity(elements.values.len());
            for &i in &elements.values {
                if i < 0.0 || i as usize >= count {
                    return Err(file.error(
                        &format!("{field}.indices"),
                        format!("index {i} is past the primitive's {count} vertices"),
                    ));
                }
                order.push(i as u32);
            }
            order
        }
        None => (0..count as u32).collect(),
    };
    let mut out = Vec::with_capacity(order.len());
    match primitive.mode() {
        Mode::Triangles => {
            if !order.len().is_multiple_of(3) {
                return Err(file.error(
                    &format!("{field}.indices"),
                    format!("{} indices do not make whole triangles", order.len()),
                ));
            }
            out = order;
        }
        Mode::TriangleStrip => {
            for k in 2..order.len() {
                let (a, b, c) = if k % 2 == 0 {
                    (order[k - 2], order[k - 1], order[k])
                } else {
                    (order[k - 1], order[k - 2], order[k])
                };
                out.extend([a, b, c]);
            }
        }
        Mode::TriangleFan => {
            for k in 2..order.len() {
                out.extend([order[0], order[k - 1], order[k]]);
            }
        }
        other => {
            return Err(file.error(
                &format!("{field}.mode"),
                format!(
                    "{other:?} primitives have no surface: crusher draws triangles, strips and fans"
                ),
            ));
        }
    }
    Ok(out)
}

fn vec3s(elements: &Elements, file: &GltfFile, field: &str) -> Result<Vec<DVec3>> {
    if elements.width != 3 {
        return Err(file.error(field, "must be a VEC3 accessor"));
    }
    let points: Vec<DVec3> = elements
        .values
        .chunks_exact(3)
        .map(|c| DVec3::new(c[0], c[1], c[2]))
        .collect();
    if let Some(i) = points.iter().position(|p| !p.is_finite()) {
        return Err(file.error(field, format!("element {i} is not finite")));
    }
    Ok(points)
}

/// Loads the default scene of `file`, with every animation as a clip.
pub fn load(file: &GltfFile) -> Result<Loaded> {
    let walked = walk_scene(file)?;
    let bone_of_node = bone_index_of_nodes(file, &walked);
    let nodes: Vec<gltf::Node<'_>> = file.document.nodes().collect();
    let mut warnings = Vec::new();
    let mut positions: Vec<DVec3> = Vec::new();
    let mut normals: Vec<Option<DVec3>> = Vec::new();
    let mut indices: Vec<u32> = Vec::new();
    let mut vertex_materials: Vec<u32> = Vec::new();
    let mut materials: Vec<Material> = Vec::new();
    let mut material_slots: Vec<(Option<usize>, u32)> = Vec::new();
    // The one base-colour texture (the first textured material's image), which materials use
    // it, and every vertex's coordinate in it.
    let mut texture: Option<(usize, texture::Decoded)> = None;
    let mut textured: Vec<bool> = Vec::new();
    let mut texcoords: Vec<[f32; 2]> = Vec::new();
    let mut morphs = morph::Collector::default();
    let mut primitives = Vec::new();
    // Per vertex: (bone, weight) pairs as the file gives them, in bone indices.
    let mut influences: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut skin_index: Option<(usize, DMat4)> = None;
    for (b, w) in walked.iter().enumerate() {
        let node = &nodes[w.node];
        let Some(mesh) = node.mesh() else { continue };
        let skin = node.skin();
        if let Some(skin) = &skin {
            match skin_index {
                Some((s, m)) if s != skin.index() || !m.abs_diff_eq(w.global, 1e-9) => {
                    return Err(file.error(
                        &format!("nodes[{}].skin", w.node),
                        "crusher draws one skin, on nodes with one transform; this scene has more",
                    ));
                }
                _ => skin_index = Some((skin.index(), w.global)),
            }
        }
        for primitive in mesh.primitives() {
            let field = format!("meshes[{}].primitives[{}]", mesh.index(), primitive.index());
            let attributes = format!("{field}.attributes");
            let position = primitive.get(&Semantic::Positions).ok_or_else(|| {
                file.error(
                    &format!("{attributes}.POSITION"),
                    "every primitive needs positions",
                )
            })?;
            let local = vec3s(
                &read(file, position.index(), &format!("{attributes}.POSITION"))?,
                file,
                &format!("{attributes}.POSITION"),
            )?;
            let count = local.len();
            let first = positions.len();
            let tris = triangles(file, &primitive, &field, count)?;
            indices.extend(tris.iter().map(|i| i + first as u32));
            let normal_accessor = primitive.get(&Semantic::Normals);
            let normal_matrix = glam::DMat3::from_mat4(w.global).inverse().transpose();
            match &normal_accessor {
                Some(a) => {
                    let n = vec3s(
                        &read(file, a.index(), &format!("{attributes}.NORMAL"))?,
                        file,
                        &format!("{attributes}.NORMAL"),
                    )?;
                    if n.len() != count {
                        return Err(file.error(
                            &format!("{attributes}.NORMAL"),
                            format!("{} normals for {count} positions", n.len()),
                        ));
                    }
                    normals.extend(n.iter().map(|n| {
                        let m = normal_matrix * *n;
                        (m.length() > 1e-12).then(|| m.normalize())
                    }));
                }
                None => normals.extend(std::iter::repeat_n(None, count)),
            }
            positions.extend(local.iter().map(|p| w.global.transform_point3(*p)));
            let material_index = primitive.material().index();
            let slot = match material_slots.iter().find(|(m, _)| *m == material_index) {
                Some((_, slot)) => *slot,
                None => {
                    let material = primitive.material();
                    let [r, g, b, _] = material.pbr_metallic_roughness().base_color_factor();
                    let slot = materials.len() as u32;
                    materials.push(Material {
                        name: material.name().map_or_else(
                            || format!("materials[{}]", material_index.map_or(-1, |m| m as i64)),
                            str::to_owned,
                        ),
                        color: if material_index.is_some() {
                            [r, g, b]
                        } else {
                            DEFAULT_BASE_COLOR
                        },
                    });
                    material_slots.push((material_index, slot));
                    let image = material
                        .pbr_metallic_roughness()
                        .base_color_texture()
                        .map(|t| t.texture().source().index());
                    let uses = match (image, &texture) {
                        (None, _) => false,
                        (Some(i), Some((chosen, _))) => {
                            if i != *chosen {
                                warnings.push(format!(
                                    "{}: materials[{}] has its own texture; crusher draws one texture per model, so it keeps its base colour",
                                    file.path.display(),
                                    material_index.unwrap_or(0)
                                ));
                            }
                            i == *chosen
                        }
                        (Some(i), None) => match texture::decode(file, &material)? {
                            Some(decoded) => {
                                texture = Some((i, decoded));
                                true
                            }
                            None => false,
                        },
                    };
                    textured.push(uses);
                    slot
                }
            };
            vertex_materials.extend(std::iter::repeat_n(slot, count));
            let set = primitive
                .material()
                .pbr_metallic_roughness()
                .base_color_texture()
                .map_or(0, |t| t.tex_coord());
            match primitive.get(&Semantic::TexCoords(set)) {
                Some(a) => {
                    let f = format!("{attributes}.TEXCOORD_{set}");
                    let uv = read(file, a.index(), &f)?;
                    if uv.width != 2 || uv.count() != count {
                        return Err(file
                            .error(&f, format!("needs a VEC2 per each of the {count} vertices")));
                    }
                    if uv.values.iter().any(|v| !v.is_finite()) {
                        return Err(file.error(&f, "a coordinate is not finite"));
                    }
                    texcoords.extend(
                        uv.values
                            .chunks_exact(2)
                            .map(|c| [c[0] as f32, c[1] as f32]),
                    );
                }
                None => texcoords.extend(std::iter::repeat_n([0.0, 0.0], count)),
            }
            let mut vertex_bones = vec![Vec::new(); count];
            match &skin {
                Some(skin) => {
                    let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
                    for set in 0..2 {
                        let (Some(j), Some(wt)) = (
                            primitive.get(&Semantic::Joints(set)),
                            primitive.get(&Semantic::Weights(set)),
                        ) else {
                            continue;
                        };
                        let jf = format!("{attributes}.JOINTS_{set}");
                        let wf = format!("{attributes}.WEIGHTS_{set}");
                        let (j, wt) = (read(file, j.index(), &jf)?, read(file, wt.index(), &wf)?);
                        if j.count() != count
                            || wt.count() != count
                            || j.width != 4
                            || wt.width != 4
                        {
                            return Err(file.error(&jf, format!("JOINTS and WEIGHTS must be VEC4s, one per each of the {count} vertices")));
                        }
                        for (v, bones) in vertex_bones.iter_mut().enumerate() {
                            for (&joint, &weight) in j.element(v).iter().zip(wt.element(v)) {
                                if !(weight.is_finite() && weight >= 0.0) {
                                    return Err(
                                        file.error(&wf, format!("vertex {v} has weight {weight}"))
                                    );
                                }
                                if weight == 0.0 {
                                    continue;
                                }
                                let node = joints.get(joint as usize).ok_or_else(|| {
                                    file.error(
                                        &jf,
                                        format!(
                                            "vertex {v} names joint {joint}; the skin has {}",
                                            joints.len()
                                        ),
                                    )
                                })?;
                                let bone = bone_of_node[*node];
                                if bone == usize::MAX {
                                    return Err(file.error(
                                        &format!("skins[{}].joints", skin.index()),
                                        format!("joint node {node} is not in the scene"),
                                    ));
                                }
                                bones.push((bone, weight));
                            }
                        }
                    }
                }
                None => {
                    for bones in &mut vertex_bones {
                        bones.push((b, 1.0));
                    }
                }
            }
            influences.extend(vertex_bones);
            morphs.primitive(file, node, w.global, &primitive, &field, (first, count))?;
            primitives.push(PrimitiveInstance {
                node: w.node,
                mesh: mesh.index(),
                primitive: primitive.index(),
                first_vertex: first,
                vertex_count: count,
                node_matrix: w.global,
                position_accessor: position.index(),
                normal_accessor: normal_accessor.map(|a| a.index()),
            });
        }
    }
    if positions.is_empty() || indices.is_empty() {
        return Err(file.error("meshes", "the scene draws no triangles"));
    }
    let texture = texture.map(|(_, (width, height, rgba))| {
        Box::new(MeshTexture {
            width,
            height,
            rgba,
            texcoords,
            textured,
        })
    });
    let mut mesh = build_mesh(
        file,
        &positions,
        &normals,
        indices,
        vertex_materials,
        materials,
    )?;
    mesh.texture = texture;
    let morph = morphs.finish(file, positions.len())?;
    let animated = file.document.animations().next().is_some();
    let (skeleton, clips) = if skin_index.is_some() || animated {
        let skeleton = rig::skeleton_of(file, &walked, skin_index)?;
        let clips = rig::clips_of(file, &bone_of_node, &mut warnings)?;
        (Some(skeleton), clips)
    } else {
        (None, Vec::new())
    };
    let skin = match &skeleton {
        Some(_) => Some(rig::skin_weights(
            file,
            influences,
            skin_index.is_some(),
            &mut warnings,
        )?),
        None => None,
    };
    let model = GltfModel {
        name: file.path.display().to_string(),
        points: positions,
        primitives,
        skeleton,
        skin,
        clips,
        morph,
    };
    Ok((mesh, model, warnings))
}

fn build_mesh(
    file: &GltfFile,
    positions: &[DVec3],
    normals: &[Option<DVec3>],
    indices: Vec<u32>,
    vertex_materials: Vec<u32>,
    materials: Vec<Material>,
) -> Result<Mesh> {
    let points: Vec<Vec3> = positions.iter().map(|p| p.as_vec3()).collect();
    if let Some(i) = points.iter().position(|p| !p.is_finite()) {
        return Err(file.error("meshes", format!("vertex {i} is outside f32's range")));
    }
    let computed = if normals.iter().any(Option::is_none) {
        smooth_normals(&points, &indices)
    } else {
        Vec::new()
    };
    let normals = normals
        .iter()
        .enumerate()
        .map(|(i, n)| match n {
            Some(n) => n.as_vec3(),
            None => computed[i].normalize_or(Vec3::Y),
        })
        .collect();
    Ok(Mesh {
        name: file.path.display().to_string(),
        positions: points,
        normals,
        vertex_materials,
        indices,
        materials,
        texture: None,
    })
}
