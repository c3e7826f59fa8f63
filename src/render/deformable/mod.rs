//! A mesh on the GPU together with its lattice: the per-mesh half of hardware vertex blending.
//!
//! Ownership: a [`DeformableMesh`] owns its vertex buffers, the palette, displacement and
//! lattice uniform buffers, the deformed-surface buffer (written by the CPU path, the compute
//! pre-pass or a capturing vertex shader, and read back for capture), an open mesh's
//! triangles with adjacency (its silhouette edges), the blend data of every
//! mode drawn so far (built on first use) and the descriptor sets that bind them (set 1).
//! The renderer waits for its fence before writing any of these, so nothing is written while
//! the GPU reads it.
//!
//! A skinned mesh (its lattice rides a bone, see [`crate::skeleton::layer`]) also owns its rig
//! and the skin attributes; its palette holds the CV (or inner-joint) block, then one
//! skinning matrix per bone.
//!
//! A mesh may be drawn as several instances (the objects of a scene that share a model, see
//! `instances`): one set of vertex, index and weight buffers, the first instance's, and per
//! instance a placement, a lattice frame, a palette (in storage buffers, one after another)
//! and its part of the deformed surface (vertex_count vertices each, in instance order).

use std::collections::HashMap;
use std::sync::Arc;

use ash::vk;

mod blend_buffers;
mod instance_colors;
mod instances;

pub use instances::MeshInstance;

use super::shader_interface::{ComputeKind, PaletteBinding, SkinStep, TopFormats, VertexBlend};
use super::uniforms::LatticeUniforms;
use crate::deformable::Deformable;
use crate::ffd::{BlendMode, FullPath, Lattice, NormalMode, Palette};
use crate::gpu::{self, Buffer, BufferDesc, Context, DescriptorPool, DescriptorSetLayout};
use crate::mesh::{Mesh, SurfaceVertex};
use crate::skeleton::MAX_INFLUENCES;
use crate::skeleton::layer::LayeredRig;
use crate::{Error, Result};

/// How many blend modes one mesh can hold descriptor sets for.
const MAX_BLEND_SETS: u32 = 24;

/// What each binding of set 1 holds, in binding order (`shaders/deform.glsl`): the one
/// description of the set that both its layout ([`mesh_set_bindings`]) and its writes follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum MeshBinding {
    /// The CV (and bone) matrices: uniform or storage, as the palette's size needs.
    Palette,
    /// The CVs' displacements (translation-only palettes): like the palette.
    Displacement,
    /// `LatticeBlock`: the box and dims.
    Lattice,
    /// The deformed surface the pre-pass writes (and capture reads).
    Deformed,
    /// The blend mode's storage words (top-K indices and weights, or all weights).
    Words,
    /// The rest surface the pre-pass reads.
    Rest,
    /// A skinned mesh's other-bone indices and weights, for its compute pre-pass.
    SkinBones,
    SkinWeights,
    /// Each instance's placement and lattice frame (read by instanced meshes only).
    Instances,
}

const MESH_SET: [MeshBinding; 9] = [
    MeshBinding::Palette,
    MeshBinding::Displacement,
    MeshBinding::Lattice,
    MeshBinding::Deformed,
    MeshBinding::Words,
    MeshBinding::Rest,
    MeshBinding::SkinBones,
    MeshBinding::SkinWeights,
    MeshBinding::Instances,
];

impl MeshBinding {
    fn descriptor_type(self, palette: PaletteBinding) -> vk::DescriptorType {
        match self {
            MeshBinding::Palette | MeshBinding::Displacement => palette.descriptor_type(),
            MeshBinding::Lattice => vk::DescriptorType::UNIFORM_BUFFER,
            _ => vk::DescriptorType::STORAGE_BUFFER,
        }
    }

    fn stages(self) -> vk::ShaderStageFlags {
        match self {
            MeshBinding::SkinBones | MeshBinding::SkinWeights => vk::ShaderStageFlags::COMPUTE,
            _ => vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::COMPUTE,
        }
    }
}

/// The normal-recomputation pass's set (`shaders/normals.comp`): the deformed surface, the
/// indices, and each vertex's position group, the groups' starts and their triangles, all
/// storage buffers, in that binding order.
#[must_use]
pub fn normals_set_bindings() -> Vec<vk::DescriptorSetLayoutBinding<'static>> {
    (0..5)
        .map(|binding| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(binding)
                .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::COMPUTE)
        })
        .collect()
}

/// Set 1's layout bindings with the palette in `palette` buffers.
#[must_use]
pub fn mesh_set_bindings(palette: PaletteBinding) -> Vec<vk::DescriptorSetLayoutBinding<'static>> {
    MESH_SET
        .iter()
        .zip(0u32..)
        .map(|(role, binding)| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(binding)
                .descriptor_type(role.descriptor_type(palette))
                .descriptor_count(1)
                .stage_flags(role.stages())
        })
        .collect()
}

/// One instance's palette size in bytes and how the palettes are bound (a storage buffer past
/// `maxUniformBufferRange`, or for several instances), after checking every instance's
/// palette and deformed surface against the limits.
fn palette_size(
    ctx: &Context,
    mesh: &Mesh,
    cv_count: usize,
    rig: Option<&LayeredRig>,
    instances: usize,
) -> Result<(u64, PaletteBinding)> {
    let limits = &ctx.info.limits;
    if let Some(rig) = rig
        && (cv_count + rig.bone_count() > 255 || rig.joints.len() > cv_count)
    {
        return Err(Error::Limit(format!(
            "a skinned palette holds at most 255 entries with room for the joints: {cv_count} CVs, {} bones, {} joints",
            rig.bone_count(),
            rig.joints.len()
        )));
    }
    let entries = cv_count + rig.map_or(0, LayeredRig::bone_count);
    let palette_bytes = (entries * 64) as u64;
    let all_bytes = palette_bytes * instances as u64;
    let palette = if instances > 1 || palette_bytes > limits.max_uniform_buffer_range as u64 {
        PaletteBinding::Storage
    } else {
        PaletteBinding::Uniform
    };
    if all_bytes > limits.max_storage_buffer_range as u64 {
        let what = match instances {
            1 => format!("a {cv_count}-CV palette needs"),
            n => format!("{n} instances' {cv_count}-CV palettes need"),
        };
        return Err(Error::Limit(format!(
            "{what} {all_bytes} bytes, more than the device's uniform ({}) and storage ({}) buffer ranges",
            limits.max_uniform_buffer_range, limits.max_storage_buffer_range
        )));
    }
    if palette == PaletteBinding::Storage && instances == 1 {
        log::info!(
            "the {cv_count}-CV palette ({palette_bytes} bytes) exceeds maxUniformBufferRange {}: using storage buffers",
            limits.max_uniform_buffer_range
        );
    }
    let surface_bytes =
        (mesh.vertex_count() * instances) as u64 * std::mem::size_of::<SurfaceVertex>() as u64;
    if surface_bytes > limits.max_storage_buffer_range as u64 {
        return Err(Error::Limit(format!(
            "{}: {} instances of {} vertices need {surface_bytes} bytes of deformed surface, more than maxStorageBufferRange {}",
            mesh.name,
            instances,
            mesh.vertex_count(),
            limits.max_storage_buffer_range
        )));
    }
    Ok((palette_bytes, palette))
}

/// A skinned mesh's other-bone indices (u8 × 4) and weights (f32 × 4) per vertex: vertex
/// attributes for the vertex shader, storage for the compute pre-pass.
fn skin_attribute_buffers(
    ctx: &Arc<Context>,
    rig: &LayeredRig,
    vertex_count: usize,
    cv_count: usize,
) -> Result<Vec<Buffer>> {
    let (indices, weights): (Vec<[u8; MAX_INFLUENCES]>, Vec<[f32; MAX_INFLUENCES]>) = (0
        ..vertex_count)
        .map(|v| {
            let (i, w) = rig.other_bones(v, cv_count);
            (i.map(|i| i as u8), w)
        })
        .unzip();
    let usage = vk::BufferUsageFlags::VERTEX_BUFFER | vk::BufferUsageFlags::STORAGE_BUFFER;
    Ok(vec![
        Buffer::with_data(ctx, "skin bones", usage, &indices)?,
        Buffer::with_data(ctx, "skin weights", usage, &weights)?,
    ])
}

/// The descriptor set layouts a deformable mesh binds (owned by the renderer).
pub struct MeshLayouts<'a> {
    /// Set 1 with the palette in uniform buffers.
    pub palette_uniform: &'a DescriptorSetLayout,
    /// Set 1 with the palette in storage buffers.
    pub palette_storage: &'a DescriptorSetLayout,
    /// The normal-recomputation pass's set.
    pub normals: &'a DescriptorSetLayout,
}

/// What a blend mode stores on the GPU.
pub struct BlendData {
    /// The vertex-shader variant and the attribute formats.
    pub blend: VertexBlend,
    /// The formats of the packed top-K attributes (top-K modes).
    pub top: Option<TopFormats>,
    /// Vertex bindings 2 and 3 (top-K indices and weights, or all 64 weights in binding 2).
    pub attribute_buffers: Vec<Buffer>,
    /// Storage words for the compute pre-pass and the storage full path.
    pub words: Buffer,
    /// Set 1 with these buffers bound.
    pub set: vk::DescriptorSet,
    /// What the compute pre-pass runs for this mode.
    pub compute_kind: ComputeKind,
    /// Weights per vertex of the top-K modes.
    pub top_k: usize,
    /// full64 keeps 64 (index, weight) pairs per vertex (see `full_buffers`).
    pub full_sparse: bool,
    /// The last top-K weight is 1 − Σ others (UNORM16 weights).
    pub implicit_last: bool,
    /// Whether the vertex shader runs the skin step (full and exact blends of skinned meshes;
    /// pruned weights of skinned meshes already include the bones).
    pub skin: SkinStep,
}

impl BlendData {
    /// Whether the compute pre-pass has the storage words it reads.
    #[must_use]
    pub fn prepass_ready(&self, vertices: u32, cv_count: usize) -> bool {
        let needed = match self.compute_kind {
            ComputeKind::TopK => vertices as u64 * 2 * self.top_k as u64 * 4,
            ComputeKind::Full if self.full_sparse => vertices as u64 * 128 * 4,
            ComputeKind::Full => vertices as u64 * cv_count as u64 * 4,
            ComputeKind::Copy | ComputeKind::Exact => 0,
        };
        self.words.desc.size >= needed
    }
}

/// The key of one mode's blend data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BlendKey {
    /// The blend mode.
    pub mode: BlendMode,
    /// Where `full64` keeps its weights.
    pub full_path: FullPath,
}

/// A mesh to deform (see [`Deformable`]) and everything needed to draw it deformed.
pub struct DeformableMesh {
    /// The rest surface, lattice and rig the GPU buffers were made from; the CPU path and
    /// the CPU references deform it. The first instance's.
    pub source: Deformable,
    /// The instances after the first (none: a mesh drawn once).
    pub instances: Vec<MeshInstance>,
    /// The number of vertices.
    pub vertex_count: u32,
    /// The number of indices.
    pub index_count: u32,
    /// The palette is in storage buffers (past `maxUniformBufferRange`).
    pub palette_binding: PaletteBinding,
    /// Drawn with both sides visible: the mesh is not closed (see [`Mesh::is_closed`]).
    pub two_sided: bool,
    /// Skin attributes: the other bones' palette indices (u8 × 8) and weights (f32 × 8).
    pub skin_attributes: Vec<Buffer>,
    blends: HashMap<BlendKey, BlendData>,
    normals_set: Option<(vk::DescriptorSet, Vec<Buffer>)>,
    // GPU buffers; the pool goes last so sets never outlive it in any drop order.
    /// The rest surface (binding 0 of the vertex-shader paths).
    pub surface: Buffer,
    /// Vertex colours and texture coordinates (binding 1, [`super::ColorVertex`]), shared by
    /// every instance while their colours are the same.
    pub colors: Buffer,
    /// Each instance's colours, where they differ (one object's heatmap, the others' none).
    colors_apart: instances::ColorsApart,
    /// Each instance's placement and lattice frame (`InstanceRecord`).
    pub instance_records: Buffer,
    /// The triangle indices (also read by the normals pass).
    pub index_buffer: Buffer,
    /// An open mesh's triangles with adjacency (`Mesh::adjacency_indices`) and their index
    /// count, for its silhouette edges; `None` for a closed mesh or a device without geometry
    /// shaders.
    pub silhouette: Option<(Buffer, u32)>,
    /// The deformed surface: CPU-written, pre-pass output, or capture target; every
    /// instance's, one after another.
    pub deformed: Buffer,
    /// The CV (and bone) matrices, every instance's one after another.
    pub palette: Buffer,
    /// The CVs' displacements (translation-only palettes), every instance's.
    pub displacement: Buffer,
    /// The lattice's box and dims.
    pub lattice_uniforms: Buffer,
    pool: DescriptorPool,
    ctx: Arc<Context>,
}

impl DeformableMesh {
    /// Uploads `mesh` for deformation by `lattice`. Checks the palette and storage sizes
    /// against the device limits first.
    pub fn new(ctx: &Arc<Context>, mesh: &Mesh, lattice: &Lattice) -> Result<Self> {
        Self::instanced(ctx, mesh, Deformable::new(mesh, lattice, None)?, Vec::new())
    }

    /// [`Self::new`] for a mesh skinned by `rig`, whose lattice rides one of its bones.
    pub fn layered(
        ctx: &Arc<Context>,
        mesh: &Mesh,
        lattice: &Lattice,
        rig: &LayeredRig,
    ) -> Result<Self> {
        Self::instanced(
            ctx,
            mesh,
            Deformable::new(mesh, lattice, Some(rig))?,
            Vec::new(),
        )
    }

    /// `mesh` uploaded from `source`, its CPU copy (`Deformable::new` of it, with its lattice
    /// and any rig), drawn as the first of `1 + instances.len()` instances: `instances` are
    /// the others, each a copy of `mesh` placed ([`Deformable::placement_from`]).
    pub fn instanced(
        ctx: &Arc<Context>,
        mesh: &Mesh,
        source: Deformable,
        instances: Vec<MeshInstance>,
    ) -> Result<Self> {
        let limits = &ctx.info.limits;
        let lattice = source.lattice;
        let cv_count = lattice.cv_count();
        let rig = source.rig.as_ref();
        let instance_count = 1 + instances.len();
        instances::check(&source, &instances, limits)?;
        let (palette_bytes, palette_binding) =
            palette_size(ctx, mesh, cv_count, rig, instance_count)?;
        super::gpu_mesh::check_index_range(mesh, limits)?;
        let rest = &source.rest;
        let storage_vertex =
            vk::BufferUsageFlags::VERTEX_BUFFER | vk::BufferUsageFlags::STORAGE_BUFFER;
        let palette_usage = match palette_binding {
            PaletteBinding::Storage => vk::BufferUsageFlags::STORAGE_BUFFER,
            PaletteBinding::Uniform => vk::BufferUsageFlags::UNIFORM_BUFFER,
        };
        let colors = super::gpu_mesh::color_stream(mesh, None);
        let surface = Buffer::with_data(ctx, "rest surface", storage_vertex, rest)?;
        let skin_attributes = match rig {
            Some(rig) => skin_attribute_buffers(ctx, rig, mesh.vertex_count(), cv_count)?,
            None => Vec::new(),
        };
        let deformed = Buffer::with_data(
            ctx,
            "deformed surface",
            storage_vertex,
            &instances::every_rest(&source, &instances),
        )?;
        let instance_records = Buffer::with_data(
            ctx,
            "instances",
            vk::BufferUsageFlags::STORAGE_BUFFER,
            &instances::records(&source, &instances),
        )?;
        // A set per blend mode drawn, and the normal-recomputation set.
        let pool = DescriptorPool::new(
            ctx,
            MAX_BLEND_SETS + 1,
            &gpu::pool_sizes(&[
                (&mesh_set_bindings(palette_binding), MAX_BLEND_SETS),
                (&normals_set_bindings(), 1),
            ]),
        )?;
        let two_sided = !mesh.is_closed();
        let mut this = Self {
            source,
            instances,
            vertex_count: mesh.vertex_count() as u32,
            index_count: mesh.indices.len() as u32,
            palette_binding,
            two_sided,
            skin_attributes,
            blends: HashMap::new(),
            normals_set: None,
            colors: Buffer::with_data(
                ctx,
                "vertex colours",
                vk::BufferUsageFlags::VERTEX_BUFFER,
                &colors,
            )?,
            colors_apart: instances::ColorsApart::default(),
            instance_records,
            index_buffer: Buffer::with_data(
                ctx,
                "indices",
                vk::BufferUsageFlags::INDEX_BUFFER | vk::BufferUsageFlags::STORAGE_BUFFER,
                &mesh.indices,
            )?,
            silhouette: silhouette_indices(ctx, mesh, two_sided)?,
            surface,
            deformed,
            palette: Buffer::new(
                ctx,
                "palette",
                BufferDesc::new_cpu_to_gpu(palette_bytes * instance_count as u64, palette_usage),
            )?,
            displacement: Buffer::new(
                ctx,
                "displacement palette",
                BufferDesc::new_cpu_to_gpu((cv_count * 16 * instance_count) as u64, palette_usage),
            )?,
            lattice_uniforms: Buffer::with_data(
                ctx,
                "lattice",
                vk::BufferUsageFlags::UNIFORM_BUFFER,
                std::slice::from_ref(&LatticeUniforms::new(&lattice)),
            )?,
            pool,
            ctx: ctx.clone(),
        };
        let bones = this.source.rig.as_ref().map_or(0, LayeredRig::bone_count);
        let rest_bones = vec![glam::DMat4::IDENTITY; bones];
        let identities: Vec<Palette> = instances::sources(&this.source, &this.instances)
            .map(|s| Palette::identity(&s.lattice))
            .collect();
        let identities: Vec<&Palette> = identities.iter().collect();
        this.write_palette(&identities, &rest_bones, BlendMode::TOP4)?;
        Ok(this)
    }

    /// How many instances it is drawn as.
    #[must_use]
    pub fn instance_count(&self) -> usize {
        1 + self.instances.len()
    }

    /// Writes the palette and displacement buffers for drawing in `mode`: `palettes` holds
    /// one palette per instance, in order; `skinning` one skinning matrix per bone of a
    /// skinned mesh (none for a plain one). The GPU must not be using the buffers.
    pub fn write_palette(
        &mut self,
        palettes: &[&Palette],
        skinning: &[glam::DMat4],
        mode: BlendMode,
    ) -> Result<()> {
        if palettes.len() != self.instance_count() {
            return Err(Error::Invalid(format!(
                "{} palettes for a mesh of {} instances",
                palettes.len(),
                self.instance_count()
            )));
        }
        if self.source.rig.is_some() {
            // A skinned mesh is drawn once (`instances::check`).
            let palette = palettes[0];
            palette.check_fits(&self.source.lattice)?;
            palette.validate()?;
            let composed = self.source.rig_palette(palette, skinning, mode)?;
            let matrices: Vec<glam::Mat4> = composed.iter().map(|m| m.as_mat4()).collect();
            return self.palette.write(0, bytemuck::cast_slice(&matrices));
        }
        if !skinning.is_empty() {
            return Err(Error::Invalid(
                "skinning matrices for a mesh without a skeleton".into(),
            ));
        }
        if mode.deforms_joints() {
            return Err(crate::deformable::joints_need_a_skeleton());
        }
        // Instance k's palette k palettes in, each checked against its own lattice.
        let palette_bytes = self.source.palette_entries() * 64;
        let displacement_bytes = self.source.lattice.cv_count() * 16;
        let sources = instances::sources(&self.source, &self.instances);
        for ((source, palette), k) in sources.zip(palettes).zip(0usize..) {
            palette.check_fits(&source.lattice)?;
            palette.validate()?;
            self.palette.write(
                k * palette_bytes,
                bytemuck::cast_slice(&palette.matrices_f32(&source.lattice)),
            )?;
            self.displacement.write(
                k * displacement_bytes,
                bytemuck::cast_slice(&palette.displacements_f32()),
            )?;
        }
        Ok(())
    }

    /// Replaces the shape being deformed (a morphed one: same vertices, new rest positions and
    /// normals). Every blend's weights are rebuilt from it on next use, so each mode deforms
    /// the new shape as it would have from the start. The GPU must not be using the mesh.
    pub fn set_shape(&mut self, rest: &[SurfaceVertex]) -> Result<()> {
        if !self.instances.is_empty() {
            return Err(Error::Invalid(
                "a mesh drawn as several instances keeps its shape".into(),
            ));
        }
        self.source.set_shape(rest.to_vec())?;
        self.surface.write(0, bytemuck::cast_slice(rest))?;
        self.blends.clear();
        self.normals_set = None;
        self.pool.reset()
    }

    /// The blend data for `key`, built on first use; `layouts` give set 1's layout.
    pub fn blend(&mut self, key: BlendKey, layouts: &MeshLayouts) -> Result<&BlendData> {
        if !self.blends.contains_key(&key) {
            let data = self.build_blend(key, layouts)?;
            self.blends.insert(key, data);
        }
        Ok(&self.blends[&key])
    }

    fn build_blend(&mut self, key: BlendKey, layouts: &MeshLayouts) -> Result<BlendData> {
        let buffers = self.blend_buffers(key)?;
        let layout = match self.palette_binding {
            PaletteBinding::Storage => layouts.palette_storage,
            PaletteBinding::Uniform => layouts.palette_uniform,
        };
        let set = self.pool.allocate(layout)?;
        self.write_set(set, &buffers.words);
        // Pruned weights of a skinned mesh already include its bones: only the full and exact
        // vertex blends run the skin step.
        let skin = if self.source.rig.is_some()
            && matches!(
                buffers.blend,
                VertexBlend::FullAttributes | VertexBlend::FullStorage | VertexBlend::Exact
            ) {
            SkinStep::Skinned
        } else {
            SkinStep::Rigid
        };
        Ok(BlendData {
            blend: buffers.blend,
            top: buffers.top,
            attribute_buffers: buffers.attribute_buffers,
            words: buffers.words,
            set,
            compute_kind: buffers.compute_kind,
            top_k: buffers.top_k,
            implicit_last: buffers.implicit_last,
            full_sparse: buffers.full_sparse,
            skin,
        })
    }

    fn write_set(&self, set: vk::DescriptorSet, words: &Buffer) {
        let palette = self.palette_binding;
        let bindings: Vec<(u32, vk::DescriptorType, &Buffer)> = MESH_SET
            .iter()
            .zip(0u32..)
            .filter_map(|(role, binding)| {
                let buffer = match role {
                    MeshBinding::Palette => &self.palette,
                    MeshBinding::Displacement => &self.displacement,
                    MeshBinding::Lattice => &self.lattice_uniforms,
                    MeshBinding::Deformed => &self.deformed,
                    MeshBinding::Words => words,
                    MeshBinding::Rest => &self.surface,
                    // Only a skinned mesh has them; only its SKINNED pre-pass reads them.
                    MeshBinding::SkinBones => self.skin_attributes.first()?,
                    MeshBinding::SkinWeights => self.skin_attributes.get(1)?,
                    MeshBinding::Instances => &self.instance_records,
                };
                Some((binding, role.descriptor_type(palette), buffer))
            })
            .collect();
        gpu::write_buffer_descriptors(&self.ctx, set, &bindings);
    }

    /// The descriptor set of the normal-recomputation pass, built on first use.
    pub fn normals_set(&mut self, layouts: &MeshLayouts) -> Result<vk::DescriptorSet> {
        if let Some((set, _)) = &self.normals_set {
            return Ok(*set);
        }
        let groups = &self.source.groups;
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let buffers = vec![
            Buffer::with_data(&self.ctx, "vertex groups", storage, &groups.group_of_vertex)?,
            Buffer::with_data(&self.ctx, "group starts", storage, &groups.group_start)?,
            Buffer::with_data(
                &self.ctx,
                "group triangles",
                storage,
                &groups.group_triangles,
            )?,
        ];
        let set = self.pool.allocate(layouts.normals)?;
        let sources = [
            &self.deformed,
            &self.index_buffer,
            &buffers[0],
            &buffers[1],
            &buffers[2],
        ];
        let writes: Vec<(u32, vk::DescriptorType, &Buffer)> = normals_set_bindings()
            .iter()
            .zip(sources)
            .map(|(binding, buffer)| (binding.binding, binding.descriptor_type, buffer))
            .collect();
        gpu::write_buffer_descriptors(&self.ctx, set, &writes);
        self.normals_set = Some((set, buffers));
        Ok(set)
    }

    /// The article's path: deforms on the host with `palettes` (one per instance, and
    /// `skinning`) straight into the mapped deformed-surface buffer, which the surface passes
    /// then draw; each instance its own copy of the mesh, into its own part.
    pub fn deform_on_host(
        &mut self,
        palettes: &[&Palette],
        skinning: &[glam::DMat4],
        normals: NormalMode,
    ) -> Result<()> {
        let vertices = self.vertex_count as usize;
        let out = self.deformed.mapped_mut()?;
        let out: &mut [SurfaceVertex] = bytemuck::try_cast_slice_mut(out)
            .map_err(|e| Error::Invalid(format!("deformed buffer is misaligned: {e}")))?;
        let sources = instances::sources(&self.source, &self.instances);
        for ((source, palette), part) in sources.zip(palettes).zip(out.chunks_exact_mut(vertices)) {
            source.deform_into(palette, skinning, normals, part)?;
        }
        Ok(())
    }

    /// The deformed surface as last written (by the CPU, the pre-pass or a capture): every
    /// instance's, one after another.
    pub fn read_deformed(&self) -> Result<Vec<SurfaceVertex>> {
        let bytes = self.deformed.mapped()?;
        Ok(bytemuck::pod_collect_to_vec(bytes))
    }
}

/// The silhouette index buffer of an open mesh (`two_sided`) where the device can draw it
/// (geometry shaders), with its index count; `None` otherwise. A mesh whose every triangle is
/// degenerate has none either.
fn silhouette_indices(
    ctx: &Arc<Context>,
    mesh: &Mesh,
    two_sided: bool,
) -> Result<Option<(Buffer, u32)>> {
    if !two_sided {
        return Ok(None);
    }
    if !ctx.info.features.geometry_shader {
        static SAID: std::sync::Once = std::sync::Once::new();
        SAID.call_once(|| {
            log::info!(
                "{} has no geometry shaders: open meshes are outlined by their hull alone, without silhouette edges",
                ctx.info.name
            );
        });
        return Ok(None);
    }
    let indices = mesh.adjacency_indices();
    if indices.is_empty() {
        return Ok(None);
    }
    let buffer = Buffer::with_data(
        ctx,
        "silhouette indices",
        vk::BufferUsageFlags::INDEX_BUFFER,
        &indices,
    )?;
    Ok(Some((buffer, indices.len() as u32)))
}
