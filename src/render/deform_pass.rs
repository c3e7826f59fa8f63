//! The deformation passes of a frame. [`BlendPlan`] decides once, from the settings and the
//! mesh, what the frame's deformation needs; `Renderer::record_deformation` then records the
//! compute pre-pass and the normal recomputation it asks for and returns what the surface
//! passes bind. The `cpu` mode's deformation runs on the host
//! (`DeformableMesh::deform_on_host`).
//!
//! Synchronisation: the pre-pass writes the deformed buffer, the normals pass reads and
//! rewrites it (a compute-to-compute barrier between them), and a compute-to-vertex-input
//! barrier precedes the surface passes. The previous frame, the last reader of every buffer
//! written here, has completed (the renderer waits for it first).

use ash::vk;

use super::pipelines::ComputeKey;
use super::renderer::Renderer;
use super::shader_interface::{
    DeformSpec, PREPASS_VERTICES_PER_INVOCATION, PaletteBinding, SkinStep, TopFormats, VertexBlend,
};
use super::uniforms::ComputePush;
use super::{BlendKey, DeformDraw};
use crate::ffd::{DeformSettings, NormalMode};
use crate::gpu::{self, Access, PipelineLayout};
use crate::{Error, Result};

/// What one frame's deformation needs, decided once from its settings and mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlendPlan {
    /// The mode's blend data.
    pub key: BlendKey,
    /// The surface passes draw the deformed buffer (written by the CPU or a compute pass)
    /// rather than deforming in the vertex shader.
    pub draws_deformed_buffer: bool,
    /// Run the compute pre-pass (never for `cpu`, whose buffer the host writes).
    pub prepass: bool,
    /// Recompute face-averaged normals on the deformed buffer.
    pub recompute_normals: bool,
    /// The palette holds matrices (rotating or scaling CVs, or any skinned mesh) rather than
    /// displacements.
    pub matrix_palette: bool,
    /// Read back the surface the GPU drew.
    pub capture: bool,
}

impl BlendPlan {
    /// The plan for drawing `draw` on a device that can (`vertex_stores`) or cannot write
    /// storage buffers from the vertex stage (`vertexPipelineStoresAndAtomics`). Capture
    /// writes the deformed surface from the vertex shader; without that feature it deforms in
    /// the pre-pass instead and reads back the pre-pass's output, which is what is drawn.
    #[must_use]
    pub fn of(draw: &DeformDraw, vertex_stores: bool) -> Self {
        let settings: DeformSettings = draw.settings;
        if draw.undeformed {
            // The rest surface as it is: no weights (the host mode's blend data is none), no
            // pass, and nothing written.
            return Self {
                key: BlendKey {
                    mode: crate::ffd::BlendMode::Cpu,
                    full_path: settings.full_path,
                },
                draws_deformed_buffer: false,
                prepass: false,
                recompute_normals: false,
                matrix_palette: false,
                capture: false,
            };
        }
        let capture_in_prepass = settings.capture && !vertex_stores;
        let draws_deformed_buffer = settings.draws_deformed_buffer() || capture_in_prepass;
        Self {
            key: BlendKey {
                mode: settings.blend,
                full_path: settings.full_path,
            },
            draws_deformed_buffer,
            prepass: draws_deformed_buffer && !settings.blend.deforms_on_host(),
            recompute_normals: settings.normals == NormalMode::Recompute,
            // Bones rotate: a skinned mesh always blends matrices.
            matrix_palette: draw.mesh.source.rig.is_some()
                || draw.palettes.iter().any(|p| !p.is_translation_only()),
            capture: settings.capture,
        }
    }
}

/// What the surface passes bind for the deformable mesh.
pub(super) struct PreparedDeform {
    pub set: vk::DescriptorSet,
    pub palette: PaletteBinding,
    pub spec: DeformSpec,
    pub blend: VertexBlend,
    pub top: Option<TopFormats>,
    pub skin: SkinStep,
    pub capture: bool,
    pub surface: vk::Buffer,
    pub colors: vk::Buffer,
    /// How many instances of the mesh to draw.
    pub instances: u32,
    /// Each instance's own colours, where they differ: the instances are then drawn one by one.
    pub colors_apart: Option<Vec<vk::Buffer>>,
    /// The mesh is open: see [`super::surface_pass`]'s sidedness.
    pub two_sided: bool,
    pub attributes: Vec<vk::Buffer>,
    pub indices: vk::Buffer,
    pub index_count: u32,
    /// The triangles with adjacency and their index count, for an open mesh's silhouette edges.
    pub silhouette: Option<(vk::Buffer, u32)>,
}

impl Renderer {
    /// Records the compute passes `draw` needs and returns what the surface passes bind.
    pub(super) fn record_deformation(
        &mut self,
        cmd: vk::CommandBuffer,
        draw: &mut DeformDraw,
    ) -> Result<PreparedDeform> {
        let vertex_stores = self.ctx.info.features.vertex_pipeline_stores_and_atomics;
        let plan = BlendPlan::of(draw, vertex_stores);
        let layouts = self.layouts.mesh();
        let mesh = &mut *draw.mesh;
        let palette = mesh.palette_binding;
        let lattice = mesh.source.lattice;
        let vertex_count = mesh.vertex_count;
        let bone_count = mesh.source.rig.as_ref().map_or(0, |r| r.bone_count());
        let instances = mesh.instance_count() as u32;
        let instanced = instances > 1;
        let blend = mesh.blend(plan.key, &layouts)?;
        if plan.prepass && !blend.prepass_ready(vertex_count, lattice.cv_count()) {
            return Err(Error::Limit(format!(
                "the {} pre-pass would read more than maxStorageBufferRange ({} bytes) of weights; use the vertex-shader path",
                plan.key.mode, self.ctx.info.limits.max_storage_buffer_range
            )));
        }
        let mut spec = DeformSpec::new(&lattice, draw.settings.normals, plan.matrix_palette);
        spec.top_k = blend.top_k;
        spec.implicit_last = blend.implicit_last;
        spec.full_sparse = blend.full_sparse;
        spec.bone_count = bone_count;
        spec.instanced = instanced;
        let (kind, set, vertex_blend, top, skin) = (
            blend.compute_kind,
            blend.set,
            blend.blend,
            blend.top,
            blend.skin,
        );
        let mut attributes: Vec<vk::Buffer> =
            blend.attribute_buffers.iter().map(|b| b.raw).collect();
        if skin == SkinStep::Skinned {
            attributes.extend(mesh.skin_attributes.iter().map(|b| b.raw));
        }
        let normals_set = if plan.recompute_normals {
            Some(mesh.normals_set(&layouts)?)
        } else {
            None
        };
        let limits = &self.ctx.info.limits;
        let dispatch = Dispatch::over(vertex_count, 1, instances, limits)?;
        if plan.prepass {
            let prepass_dispatch = Dispatch::over(
                vertex_count,
                PREPASS_VERTICES_PER_INVOCATION,
                instances,
                limits,
            )?;
            let key = ComputeKey {
                kind,
                palette,
                skin,
                spec,
            };
            self.record_prepass(cmd, key, set, &prepass_dispatch)?;
        }
        if let Some(normals_set) = normals_set {
            self.record_normals_pass(cmd, plan.prepass, normals_set, &dispatch)?;
        }
        // Drawing the deformed buffer, the surface passes only pass it through.
        let passthrough = plan.draws_deformed_buffer;
        if passthrough {
            // Instances read their part of it as storage in the vertex shader.
            let to = if instanced {
                Access::VertexShaderRead
            } else {
                Access::VertexInput
            };
            gpu::sync::record(
                self.ctx.device(),
                cmd,
                &[gpu::sync::memory_barrier(Access::ComputeShaderWrite, to)],
                &[],
            );
        }
        // Instances of a shared mesh place their rest vertices (the rest mode too) or read
        // their own part of the deformed buffer.
        let blend = match (passthrough, instanced) {
            (true, false) => VertexBlend::None,
            (true, true) => VertexBlend::Instances,
            (false, true) if vertex_blend == VertexBlend::None => VertexBlend::Placed,
            (false, _) => vertex_blend,
        };
        Ok(PreparedDeform {
            set,
            palette,
            spec: if passthrough {
                DeformSpec {
                    instanced,
                    ..DeformSpec::passthrough()
                }
            } else {
                spec
            },
            blend,
            top,
            skin: if passthrough { SkinStep::Rigid } else { skin },
            capture: plan.capture && !passthrough,
            surface: if passthrough {
                mesh.deformed.raw
            } else {
                mesh.surface.raw
            },
            colors: mesh.colors.raw,
            instances,
            colors_apart: mesh.colors_apart(),
            two_sided: mesh.two_sided,
            attributes: if passthrough { Vec::new() } else { attributes },
            indices: mesh.index_buffer.raw,
            index_count: mesh.index_count,
            silhouette: mesh.silhouette.as_ref().map(|(b, count)| (b.raw, *count)),
        })
    }

    /// Records the pre-pass `key` over every vertex, writing the deformed buffer.
    fn record_prepass(
        &mut self,
        cmd: vk::CommandBuffer,
        key: ComputeKey,
        set: vk::DescriptorSet,
        dispatch: &Dispatch,
    ) -> Result<()> {
        let layout = self.layouts.for_palette(key.palette);
        let pipeline = self.pipelines.compute(key, layout)?;
        // The pre-pass binds set 1 only: it reads the mesh's buffers, no frame data.
        record_dispatch(self.ctx.device(), cmd, pipeline, layout, 1, set, dispatch);
        Ok(())
    }

    /// Records the normal recomputation over the deformed buffer (after the pre-pass, when
    /// there is one, with a barrier between them).
    fn record_normals_pass(
        &mut self,
        cmd: vk::CommandBuffer,
        after_prepass: bool,
        set: vk::DescriptorSet,
        dispatch: &Dispatch,
    ) -> Result<()> {
        let device = self.ctx.device();
        if after_prepass {
            gpu::sync::record(
                device,
                cmd,
                &[gpu::sync::memory_barrier(
                    Access::ComputeShaderWrite,
                    Access::ComputeShaderWrite,
                )],
                &[],
            );
        }
        let pipeline = self.pipelines.normals(&self.layouts.normals)?;
        record_dispatch(
            device,
            cmd,
            pipeline,
            &self.layouts.normals,
            0,
            set,
            dispatch,
        );
        Ok(())
    }
}

/// A grid of 64-invocation groups over every vertex of every instance (the third dimension):
/// the push constants and the group grid.
struct Dispatch {
    push: ComputePush,
    groups: [u32; 3],
}

impl Dispatch {
    /// Each invocation deforms `per_invocation` vertices of one of `instances` instances (their
    /// count is checked against the limit where the mesh is made).
    fn over(
        vertex_count: u32,
        per_invocation: u32,
        instances: u32,
        limits: &gpu::Limits,
    ) -> Result<Self> {
        let [x, y] = dispatch_grid(
            vertex_count.div_ceil(per_invocation),
            [
                limits.max_compute_work_group_count_x,
                limits.max_compute_work_group_count_y,
            ],
        )?;
        Ok(Self {
            push: ComputePush { vertex_count },
            groups: [x, y, instances],
        })
    }
}

/// Binds `pipeline` and `set` (as set `set_index` of `layout`), pushes the vertex count and
/// dispatches the grid.
fn record_dispatch(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    pipeline: vk::Pipeline,
    layout: &PipelineLayout,
    set_index: u32,
    set: vk::DescriptorSet,
    dispatch: &Dispatch,
) {
    // SAFETY: recording; the set and pipeline match `layout`, and the previous frame (the
    // last reader of the deformed buffer) has completed.
    unsafe {
        device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline);
        device.cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::COMPUTE,
            layout.raw,
            set_index,
            &[set],
            &[],
        );
        device.cmd_push_constants(
            cmd,
            layout.raw,
            vk::ShaderStageFlags::COMPUTE,
            0,
            bytemuck::bytes_of(&dispatch.push),
        );
        let [x, y, z] = dispatch.groups;
        device.cmd_dispatch(cmd, x, y, z);
    }
}

/// The compute grid for `invocations` in groups of 64: a row of up to
/// `maxComputeWorkGroupCount[0]` groups, and as many rows as needed (the shaders index
/// `x + y · row`), so meshes past 4 million vertices stay within the limit.
fn dispatch_grid(invocations: u32, max_groups: [u32; 2]) -> Result<[u32; 2]> {
    let groups = invocations.div_ceil(64).max(1);
    let row = max_groups[0].max(1);
    let rows = groups.div_ceil(row);
    if rows > max_groups[1] {
        return Err(Error::Limit(format!(
            "{invocations} compute invocations need {rows} rows of {row} groups, more than the \
             device's maxComputeWorkGroupCount[1] of {}",
            max_groups[1]
        )));
    }
    Ok([groups.min(row), rows])
}

#[cfg(test)]
mod tests {
    use super::dispatch_grid;

    #[test]
    fn dispatch_grid_covers_every_vertex_within_the_limits() {
        assert_eq!(dispatch_grid(1, [65535, 65535]).unwrap(), [1, 1]);
        assert_eq!(
            dispatch_grid(64 * 65535, [65535, 65535]).unwrap(),
            [65535, 1]
        );
        // One more vertex than one row holds needs a second row.
        assert_eq!(
            dispatch_grid(64 * 65535 + 1, [65535, 65535]).unwrap(),
            [65535, 2]
        );
        for vertices in [5_000_000u32, 16_000_000, u32::MAX] {
            let [x, y] = dispatch_grid(vertices, [65535, 65535]).unwrap();
            assert!(x <= 65535 && y <= 65535);
            assert!(u64::from(x) * u64::from(y) * 64 >= u64::from(vertices));
        }
        assert!(dispatch_grid(u32::MAX, [1024, 1024]).is_err());
    }
}
