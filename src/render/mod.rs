//! Rendering: the deformation passes (CPU, compute pre-pass, recomputed normals), the toon and
//! outline passes into an offscreen target, capture of the deformed surface, and readback.
//!
//! Ownership: a [`Renderer`] owns its target, layouts, pipeline cache, frame uniforms, shade
//! texture and command ring; its fields are declared so that the command ring drops first
//! (waiting for the last submission), then everything it used, then its `Arc<Context>`.
//! [`GpuMesh`] and [`DeformableMesh`] own their own buffers; keep them alive while drawn.
//!
//! Synchronisation: [`Renderer::render`] waits for the previous frame's fence, then writes the
//! uniforms, palette and (for the CPU path) the deformed surface from the host, records one
//! command buffer (shade-table upload when it changed, deformation compute passes, both surface
//! passes, the copy into the readback buffer), submits it and waits. Barriers between the
//! passes come from the access table in [`crate::gpu::sync`].

pub mod deformable;
pub mod pipelines;
pub mod target;
pub mod uniforms;

/// SPIR-V of every shader, compiled by build.rs.
pub mod shaders {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
}

use std::sync::Arc;
use std::time::{Duration, Instant};

use ash::vk;
use glam::Vec4;

use crate::ffd::{BlendMode, DeformSettings, NormalMode, Palette};
use crate::gpu::{
    self, Access, Buffer, BufferDesc, CommandRing, Context, DescriptorPool, DescriptorSetLayout,
    Image, ImageDesc, PipelineLayout, Sampler,
};
use crate::mesh::{Mesh, SurfaceVertex};
use crate::overlay::Overlay;
use crate::shade::{SHADE_TEXELS, ShadeTable};
use crate::view::{Camera, Light, Style, View, rgba8};
use crate::{Error, Result};
pub use deformable::{BlendKey, DeformableMesh, MeshLayouts};
use pipelines::{ComputeKey, DeformSpec, Pass, PipelineCache, SurfaceKey, VertexBlend};
pub use target::{OffscreenTarget, TargetDesc};
use uniforms::{ComputePush, FrameUniforms};

/// A static mesh's vertex and index buffers on the GPU.
pub struct GpuMesh {
    pub surface: Buffer,
    pub colors: Buffer,
    pub indices: Buffer,
    pub index_count: u32,
    pub vertex_count: u32,
    /// Drawn with both sides visible: the mesh is not closed (see [`Mesh::is_closed`]).
    pub two_sided: bool,
}

impl GpuMesh {
    /// Uploads the rest surface, colours and indices of `mesh`.
    pub fn upload(ctx: &Arc<Context>, mesh: &Mesh) -> Result<Self> {
        check_index_range(mesh, &ctx.info.limits)?;
        let surface = mesh.surface();
        let colors: Vec<[u8; 4]> = mesh.vertex_colors().into_iter().map(rgba8).collect();
        Ok(Self {
            surface: Buffer::with_data(
                ctx,
                "surface vertices",
                vk::BufferUsageFlags::VERTEX_BUFFER,
                &surface,
            )?,
            colors: Buffer::with_data(
                ctx,
                "vertex colours",
                vk::BufferUsageFlags::VERTEX_BUFFER,
                &colors,
            )?,
            indices: Buffer::with_data(
                ctx,
                "indices",
                vk::BufferUsageFlags::INDEX_BUFFER,
                &mesh.indices,
            )?,
            index_count: mesh.indices.len() as u32,
            vertex_count: mesh.vertex_count() as u32,
            two_sided: !mesh.is_closed(),
        })
    }

    /// Rewrites the surface (moving objects). The GPU must not be using it.
    pub fn write_surface(&mut self, surface: &[SurfaceVertex]) -> Result<()> {
        if surface.len() != self.vertex_count as usize {
            return Err(Error::Invalid(format!(
                "{} vertices for a mesh of {}",
                surface.len(),
                self.vertex_count
            )));
        }
        self.surface.write(0, bytemuck::cast_slice(surface))
    }
}

/// The deformable mesh of a frame and how to deform it.
pub struct DeformDraw<'a> {
    pub mesh: &'a mut DeformableMesh,
    pub palette: &'a Palette,
    /// One skinning matrix per bone of a skinned mesh's skeleton (empty for a plain mesh).
    pub skinning: &'a [glam::DMat4],
    pub settings: DeformSettings,
}

/// What to draw in one frame.
#[derive(Default)]
pub struct Frame<'a> {
    pub deform: Option<DeformDraw<'a>>,
    pub statics: &'a [&'a GpuMesh],
    /// Unlit lines, points and triangles drawn after the surfaces.
    pub overlay: Option<&'a Overlay>,
    /// Skip the readback (profiling the draw alone); the returned image is then empty.
    pub skip_readback: bool,
}

/// CPU time spent in each phase of a frame, and what the GPU counted.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameTimings {
    /// Palette, uniform and overlay writes.
    pub upload: Duration,
    /// The CPU deformation of the `cpu` mode, written into the mapped vertex buffer.
    pub cpu_deform: Duration,
    pub record: Duration,
    /// The `vkQueueSubmit2` call itself.
    pub submit: Duration,
    /// Waiting on the fence: the GPU's (for lavapipe, the CPU threads') work.
    pub wait: Duration,
    pub readback: Duration,
    /// Vertex-shader invocations of all surface passes (when profiling). One query brackets
    /// the whole rendering scope: lavapipe 22.3 crashes on statistics queries begun inside a
    /// dynamic-rendering instance.
    pub vertex_invocations: Option<u64>,
    /// Surface passes drawn (toon, plus outline when on).
    pub surface_passes: u32,
    /// Vertices of the meshes each surface pass draws (deformable and static).
    pub surface_vertices: u64,
    /// Overlay vertices drawn (each invokes the vertex shader once: non-indexed).
    pub overlay_vertices: u64,
    /// GPU time of the compute passes and of the surface passes in ms, where the device's
    /// timestamps bracket work (not on lavapipe).
    pub gpu_ms: Option<[f64; 2]>,
}

/// What the device can measure for profiles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Profiling {
    pub vertex_invocations: bool,
    pub timestamps: bool,
}

/// What a frame produced.
pub struct FrameOutput {
    pub image: image::RgbaImage,
    /// The deformed surface the GPU drew, when capture was asked for.
    pub captured: Option<Vec<SurfaceVertex>>,
    pub timings: FrameTimings,
}

/// Draws meshes with the toon and outline passes and reads the image back.
pub struct Renderer {
    // Drop order matters: the ring waits for the GPU before anything below is destroyed.
    commands: CommandRing,
    pipelines: PipelineCache,
    layout_uniform_palette: PipelineLayout,
    layout_storage_palette: PipelineLayout,
    layout_normals: PipelineLayout,
    frame_set: vk::DescriptorSet,
    _frame_pool: DescriptorPool,
    _frame_set_layout: DescriptorSetLayout,
    mesh_set_layout_uniform: DescriptorSetLayout,
    mesh_set_layout_storage: DescriptorSetLayout,
    normals_set_layout: DescriptorSetLayout,
    frame_uniforms: Buffer,
    shade_staging: Buffer,
    shade_image: Image,
    _sampler: Sampler,
    uploaded_shade: Option<ShadeTable>,
    overlay_buffer: Option<Buffer>,
    statistics: Option<gpu::QueryPool>,
    timestamps: Option<gpu::QueryPool>,
    target: OffscreenTarget,
    ctx: Arc<Context>,
}

fn binding(
    index: u32,
    ty: vk::DescriptorType,
    stages: vk::ShaderStageFlags,
) -> vk::DescriptorSetLayoutBinding<'static> {
    vk::DescriptorSetLayoutBinding::default()
        .binding(index)
        .descriptor_type(ty)
        .descriptor_count(1)
        .stage_flags(stages)
}

impl Renderer {
    pub fn new(ctx: &Arc<Context>, target: TargetDesc) -> Result<Self> {
        let target = OffscreenTarget::new(ctx, target)?;
        let all = vk::ShaderStageFlags::VERTEX
            | vk::ShaderStageFlags::FRAGMENT
            | vk::ShaderStageFlags::COMPUTE;
        let deforming = vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::COMPUTE;
        let frame_set_layout = DescriptorSetLayout::new(
            ctx,
            &[
                binding(0, vk::DescriptorType::UNIFORM_BUFFER, all),
                binding(
                    1,
                    vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                    vk::ShaderStageFlags::FRAGMENT,
                ),
            ],
        )?;
        let mesh_layout = |palette: vk::DescriptorType| {
            DescriptorSetLayout::new(
                ctx,
                &[
                    binding(0, palette, deforming),
                    binding(1, palette, deforming),
                    binding(2, vk::DescriptorType::UNIFORM_BUFFER, deforming),
                    binding(3, vk::DescriptorType::STORAGE_BUFFER, deforming),
                    binding(4, vk::DescriptorType::STORAGE_BUFFER, deforming),
                    binding(5, vk::DescriptorType::STORAGE_BUFFER, deforming),
                    // A skinned mesh's bone indices and weights, for its compute pre-pass.
                    binding(
                        6,
                        vk::DescriptorType::STORAGE_BUFFER,
                        vk::ShaderStageFlags::COMPUTE,
                    ),
                    binding(
                        7,
                        vk::DescriptorType::STORAGE_BUFFER,
                        vk::ShaderStageFlags::COMPUTE,
                    ),
                ],
            )
        };
        let mesh_set_layout_uniform = mesh_layout(vk::DescriptorType::UNIFORM_BUFFER)?;
        let mesh_set_layout_storage = mesh_layout(vk::DescriptorType::STORAGE_BUFFER)?;
        let normals_bindings: Vec<_> = (0..5)
            .map(|i| {
                binding(
                    i,
                    vk::DescriptorType::STORAGE_BUFFER,
                    vk::ShaderStageFlags::COMPUTE,
                )
            })
            .collect();
        let normals_set_layout = DescriptorSetLayout::new(ctx, &normals_bindings)?;
        let push = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::COMPUTE,
            offset: 0,
            size: std::mem::size_of::<ComputePush>() as u32,
        }];
        let layout_uniform_palette =
            PipelineLayout::new(ctx, &[&frame_set_layout, &mesh_set_layout_uniform], &push)?;
        let layout_storage_palette =
            PipelineLayout::new(ctx, &[&frame_set_layout, &mesh_set_layout_storage], &push)?;
        let layout_normals = PipelineLayout::new(ctx, &[&normals_set_layout], &push)?;

        let frame_pool = DescriptorPool::new(
            ctx,
            1,
            &[
                vk::DescriptorPoolSize {
                    ty: vk::DescriptorType::UNIFORM_BUFFER,
                    descriptor_count: 1,
                },
                vk::DescriptorPoolSize {
                    ty: vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                    descriptor_count: 1,
                },
            ],
        )?;
        let frame_set = frame_pool.allocate(&frame_set_layout)?;
        let frame_uniforms = Buffer::new(
            ctx,
            "frame uniforms",
            BufferDesc::new_cpu_to_gpu(
                std::mem::size_of::<FrameUniforms>() as u64,
                vk::BufferUsageFlags::UNIFORM_BUFFER,
            ),
        )?;
        let shade_image = Image::new(
            ctx,
            "shade table",
            ImageDesc::new_1d(
                SHADE_TEXELS as u32,
                vk::Format::R32_SFLOAT,
                vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
            ),
        )?;
        let shade_staging = Buffer::new(
            ctx,
            "shade table staging",
            BufferDesc::new_cpu_to_gpu(
                (SHADE_TEXELS * std::mem::size_of::<f32>()) as u64,
                vk::BufferUsageFlags::TRANSFER_SRC,
            ),
        )?;
        let sampler = Sampler::nearest_clamped(ctx)?;
        write_frame_descriptors(ctx, frame_set, &frame_uniforms, &shade_image, &sampler);
        let pipelines =
            PipelineCache::new(ctx, target.depth_format, target.draw_image().desc.samples);
        Ok(Self {
            commands: CommandRing::new(ctx)?,
            pipelines,
            layout_uniform_palette,
            layout_storage_palette,
            layout_normals,
            frame_set,
            _frame_pool: frame_pool,
            _frame_set_layout: frame_set_layout,
            mesh_set_layout_uniform,
            mesh_set_layout_storage,
            normals_set_layout,
            frame_uniforms,
            shade_staging,
            shade_image,
            _sampler: sampler,
            uploaded_shade: None,
            overlay_buffer: None,
            statistics: None,
            timestamps: None,
            target,
            ctx: ctx.clone(),
        })
    }

    /// Turns on per-frame vertex-shader invocation counts and, where timestamps bracket GPU
    /// work, pass timings. lavapipe writes timestamps from its rasteriser threads, so they do
    /// not bracket a draw there: CPU devices get no timestamps.
    pub fn enable_profiling(&mut self) -> Result<Profiling> {
        if self.ctx.info.features.pipeline_statistics_query && self.statistics.is_none() {
            self.statistics = Some(gpu::QueryPool::vertex_invocations(&self.ctx, 1)?);
        }
        let info = &self.ctx.info;
        let timestamps_meaningful = info.device_type != vk::PhysicalDeviceType::CPU
            && info.limits.timestamp_compute_and_graphics
            && info.limits.timestamp_period_ns > 0.0;
        if timestamps_meaningful && self.timestamps.is_none() {
            self.timestamps = Some(gpu::QueryPool::timestamps(&self.ctx, 3)?);
        }
        Ok(Profiling {
            vertex_invocations: self.statistics.is_some(),
            timestamps: self.timestamps.is_some(),
        })
    }

    pub fn target(&self) -> TargetDesc {
        self.target.desc
    }

    /// The context this renderer draws with.
    pub fn context(&self) -> &Arc<Context> {
        &self.ctx
    }

    /// The layouts a [`DeformableMesh`] binds.
    pub fn mesh_layouts(&self) -> MeshLayouts<'_> {
        MeshLayouts {
            palette_uniform: &self.mesh_set_layout_uniform,
            palette_storage: &self.mesh_set_layout_storage,
            normals: &self.normals_set_layout,
        }
    }

    /// Renders `meshes` (undeformed) as seen by `view` in `style`.
    pub fn render(
        &mut self,
        meshes: &[&GpuMesh],
        view: &View,
        style: &Style,
    ) -> Result<image::RgbaImage> {
        Ok(self
            .render_frame(
                Frame {
                    deform: None,
                    statics: meshes,
                    overlay: None,
                    skip_readback: false,
                },
                view,
                style,
            )?
            .image)
    }

    /// Renders one frame: the deformable mesh (if any), deformed as its settings say, and the
    /// static meshes.
    pub fn render_frame(
        &mut self,
        mut frame: Frame,
        view: &View,
        style: &Style,
    ) -> Result<FrameOutput> {
        // `frame.deform`'s settings were checked where they entered (DeformSettings::check).
        let mut timings = FrameTimings::default();
        let TargetDesc { width, height, .. } = self.target.desc;
        let aspect = width as f32 / height as f32;
        let upload_started = Instant::now();
        // The previous frame is complete before anything it read is overwritten.
        self.commands.wait()?;
        let uniforms = FrameUniforms {
            view: view.camera.view,
            proj: view.camera.projection(aspect),
            light_eye: view.light.direction_eye.extend(0.0),
            viewport: Vec4::new(width as f32, height as f32, style.outline_width_px, 0.0),
            outline_color: glam::Vec3::from(style.outline_color).extend(1.0),
        };
        self.frame_uniforms
            .write(0, bytemuck::bytes_of(&uniforms))?;
        let upload_shade = self.uploaded_shade != Some(style.shade);
        if upload_shade {
            self.shade_staging
                .write(0, bytemuck::cast_slice(&style.shade.texels))?;
        }
        let overlay_ranges = match frame.overlay {
            Some(overlay) if !overlay.is_empty() => Some(self.upload_overlay(overlay)?),
            _ => None,
        };
        if let Some(draw) = frame.deform.as_mut() {
            draw.mesh
                .write_palette(draw.palette, draw.skinning, draw.settings.blend)?;
            if draw.settings.blend == BlendMode::Cpu {
                let started = Instant::now();
                cpu_deform(draw)?;
                timings.cpu_deform = started.elapsed();
            }
        }
        timings.upload = upload_started.elapsed() - timings.cpu_deform;

        let record_started = Instant::now();
        let cmd = self.commands.begin()?;
        if let Some(pool) = &self.statistics {
            pool.reset(cmd);
        }
        if let Some(pool) = &self.timestamps {
            pool.reset(cmd);
            // SAFETY: recording; the pool was reset above.
            unsafe {
                self.ctx.device().cmd_write_timestamp2(
                    cmd,
                    vk::PipelineStageFlags2::TOP_OF_PIPE,
                    pool.raw,
                    0,
                )
            };
        }
        if upload_shade {
            let from = if self.uploaded_shade.is_some() {
                Access::FragmentShaderRead
            } else {
                Access::Nothing
            };
            self.record_shade_upload(cmd, from);
            self.uploaded_shade = Some(style.shade);
        }
        let prepared = match frame.deform.as_mut() {
            Some(draw) => Some(self.record_deformation(cmd, draw)?),
            None => None,
        };
        if let Some(pool) = &self.timestamps {
            // SAFETY: recording; query 1 marks the end of the compute passes.
            unsafe {
                self.ctx.device().cmd_write_timestamp2(
                    cmd,
                    vk::PipelineStageFlags2::ALL_COMMANDS,
                    pool.raw,
                    1,
                )
            };
        }
        self.record_passes(cmd, &frame, prepared.as_ref(), overlay_ranges, style)?;
        let device = self.ctx.device();
        if let Some(pool) = &self.timestamps {
            // SAFETY: recording; query 2 marks the end of the surface passes.
            unsafe {
                device.cmd_write_timestamp2(cmd, vk::PipelineStageFlags2::ALL_COMMANDS, pool.raw, 2)
            };
        }
        if !frame.skip_readback {
            let color = &self.target.color;
            gpu::sync::record(
                device,
                cmd,
                &[],
                &[gpu::sync::image_barrier(
                    color.raw,
                    color.desc.full_range(),
                    Access::ColorAttachmentWrite,
                    Access::TransferRead,
                )],
            );
            let region = [self.target.readback_region()];
            // SAFETY: recording; the image is in TRANSFER_SRC layout and the buffer is large enough.
            unsafe {
                device.cmd_copy_image_to_buffer(
                    cmd,
                    color.raw,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    self.target.readback.raw,
                    &region,
                )
            };
        }
        let captured_by_gpu = frame.deform.as_ref().is_some_and(|d| d.settings.capture);
        gpu::sync::record(
            device,
            cmd,
            &[
                gpu::sync::memory_barrier(Access::TransferWrite, Access::HostRead),
                gpu::sync::memory_barrier(Access::VertexShaderWrite, Access::HostRead),
                gpu::sync::memory_barrier(Access::ComputeShaderWrite, Access::HostRead),
            ][..if captured_by_gpu { 3 } else { 1 }],
            &[],
        );
        timings.record = record_started.elapsed();
        let submit_started = Instant::now();
        self.commands.submit()?;
        timings.submit = submit_started.elapsed();
        let wait_started = Instant::now();
        self.commands.wait()?;
        timings.wait = wait_started.elapsed();

        let readback_started = Instant::now();
        let image = if frame.skip_readback {
            image::RgbaImage::new(0, 0)
        } else {
            let pixels = self.target.read_pixels()?;
            image::RgbaImage::from_raw(width, height, pixels)
                .ok_or_else(|| Error::Invalid("read-back image has the wrong size".into()))?
        };
        let captured = match &frame.deform {
            Some(draw) if draw.settings.capture => Some(draw.mesh.read_deformed()?),
            _ => None,
        };
        timings.readback = readback_started.elapsed();
        timings.surface_passes = if style.outline_width_px > 0.0 { 2 } else { 1 };
        timings.surface_vertices = frame
            .statics
            .iter()
            .map(|m| m.vertex_count as u64)
            .sum::<u64>()
            + frame
                .deform
                .as_ref()
                .map_or(0, |d| d.mesh.vertex_count as u64);
        timings.overlay_vertices =
            overlay_ranges.map_or(0, |r| r.iter().map(|(_, count)| *count as u64).sum());
        if let Some(pool) = &self.statistics {
            timings.vertex_invocations = Some(pool.results()?[0]);
        }
        if let Some(pool) = &self.timestamps {
            let stamps = pool.results()?;
            let period = self.ctx.info.limits.timestamp_period_ns as f64 * 1e-6;
            timings.gpu_ms = Some([
                stamps[1].saturating_sub(stamps[0]) as f64 * period,
                stamps[2].saturating_sub(stamps[1]) as f64 * period,
            ]);
        }
        Ok(FrameOutput {
            image,
            captured,
            timings,
        })
    }

    /// Records the compute passes a deformable draw needs and returns what the surface passes
    /// bind.
    fn record_deformation(
        &mut self,
        cmd: vk::CommandBuffer,
        draw: &mut DeformDraw,
    ) -> Result<PreparedDeform> {
        let settings = draw.settings;
        let key = BlendKey {
            mode: settings.blend,
            full_path: settings.full_path,
        };
        let layouts = MeshLayouts {
            palette_uniform: &self.mesh_set_layout_uniform,
            palette_storage: &self.mesh_set_layout_storage,
            normals: &self.normals_set_layout,
        };
        let mesh = &mut *draw.mesh;
        // Bones rotate: a skinned mesh always blends matrices.
        let skinned_mesh = mesh.source.rig.is_some();
        let matrix_palette = skinned_mesh || !draw.palette.is_translation_only();
        let bone_count = mesh.source.rig.as_ref().map_or(0, |r| r.bone_count());
        let palette_storage = mesh.palette_storage;
        let layout = if palette_storage {
            &self.layout_storage_palette
        } else {
            &self.layout_uniform_palette
        };
        let lattice = mesh.source.lattice;
        let mesh_vertices = mesh.vertex_count;
        let blend = mesh.blend(key, &layouts)?;
        if settings.draws_deformed_buffer()
            && settings.blend != BlendMode::Cpu
            && !blend.prepass_ready(mesh_vertices, lattice.cv_count())
        {
            return Err(Error::Limit(format!(
                "the {} pre-pass would read more than maxStorageBufferRange ({} bytes) of weights; use the vertex-shader path",
                settings.blend, self.ctx.info.limits.max_storage_buffer_range
            )));
        }
        let mut spec = DeformSpec::new(&lattice, settings.normals, matrix_palette);
        spec.top_k = blend.top_k;
        spec.implicit_last = blend.implicit_last;
        spec.bone_count = bone_count;
        let (blend_kind, set, vertex_blend, top, skinned) = (
            blend.compute_kind,
            blend.set,
            blend.blend,
            blend.top,
            blend.skinned,
        );
        let mut attribute_buffers: Vec<vk::Buffer> =
            blend.attribute_buffers.iter().map(|b| b.raw).collect();
        if skinned {
            attribute_buffers.extend(mesh.skin_attributes.iter().map(|b| b.raw));
        }
        let vertex_count = mesh.vertex_count;
        let push = ComputePush { vertex_count };
        let limits = &self.ctx.info.limits;
        let groups = dispatch_grid(
            vertex_count,
            [
                limits.max_compute_work_group_count_x,
                limits.max_compute_work_group_count_y,
            ],
        )?;
        let device = self.ctx.device().clone();
        let uses_buffer = settings.draws_deformed_buffer();
        if uses_buffer && settings.blend != BlendMode::Cpu {
            let pipeline = self.pipelines.compute(
                ComputeKey {
                    kind: blend_kind,
                    palette_storage,
                    skinned,
                    spec,
                },
                layout,
            )?;
            // SAFETY: recording; the set and pipeline match `layout`, and the previous frame
            // (the last reader of the deformed buffer) has completed.
            unsafe {
                device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline);
                device.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    layout.raw,
                    1,
                    &[set],
                    &[],
                );
                device.cmd_push_constants(
                    cmd,
                    layout.raw,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    bytemuck::bytes_of(&push),
                );
                device.cmd_dispatch(cmd, groups[0], groups[1], 1);
            }
        }
        if settings.normals == NormalMode::Recompute {
            if settings.blend != BlendMode::Cpu {
                gpu::sync::record(
                    &device,
                    cmd,
                    &[gpu::sync::memory_barrier(
                        Access::ComputeShaderWrite,
                        Access::ComputeShaderWrite,
                    )],
                    &[],
                );
            }
            let normals_set = mesh.normals_set(&layouts)?;
            let pipeline = self.pipelines.normals(&self.layout_normals)?;
            // SAFETY: as above; the barrier orders the pre-pass writes before these reads.
            unsafe {
                device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline);
                device.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    self.layout_normals.raw,
                    0,
                    &[normals_set],
                    &[],
                );
                device.cmd_push_constants(
                    cmd,
                    self.layout_normals.raw,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    bytemuck::bytes_of(&push),
                );
                device.cmd_dispatch(cmd, groups[0], groups[1], 1);
            }
        }
        if uses_buffer {
            gpu::sync::record(
                &device,
                cmd,
                &[gpu::sync::memory_barrier(
                    Access::ComputeShaderWrite,
                    Access::VertexInput,
                )],
                &[],
            );
        }
        Ok(PreparedDeform {
            set,
            palette_storage,
            spec: if uses_buffer {
                DeformSpec::passthrough()
            } else {
                spec
            },
            blend: if uses_buffer {
                VertexBlend::None
            } else {
                vertex_blend
            },
            top,
            skinned: skinned && !uses_buffer,
            capture: settings.capture && !uses_buffer,
            surface: if uses_buffer {
                mesh.deformed.raw
            } else {
                mesh.surface.raw
            },
            colors: mesh.colors.raw,
            two_sided: mesh.two_sided,
            attributes: if uses_buffer {
                Vec::new()
            } else {
                attribute_buffers
            },
            indices: mesh.index_buffer.raw,
            index_count: mesh.index_count,
        })
    }

    fn record_shade_upload(&self, cmd: vk::CommandBuffer, from: Access) {
        let device = self.ctx.device();
        let image = &self.shade_image;
        gpu::sync::record(
            device,
            cmd,
            &[],
            &[gpu::sync::image_barrier(
                image.raw,
                image.desc.full_range(),
                from,
                Access::TransferWrite,
            )],
        );
        let region = [vk::BufferImageCopy {
            image_subresource: vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            },
            image_extent: image.desc.extent,
            ..Default::default()
        }];
        // SAFETY: recording; the image is in TRANSFER_DST layout after the barrier above.
        unsafe {
            device.cmd_copy_buffer_to_image(
                cmd,
                self.shade_staging.raw,
                image.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &region,
            )
        };
        gpu::sync::record(
            device,
            cmd,
            &[],
            &[gpu::sync::image_barrier(
                image.raw,
                image.desc.full_range(),
                Access::TransferWrite,
                Access::FragmentShaderRead,
            )],
        );
    }

    /// Writes `overlay` into the (grown as needed) overlay buffer; returns the vertex ranges of
    /// its triangles, lines and points.
    fn upload_overlay(&mut self, overlay: &Overlay) -> Result<[(u32, u32); 3]> {
        let mut vertices = Vec::with_capacity(
            overlay.triangles.len() + overlay.lines.len() + overlay.points.len(),
        );
        let mut ranges = [(0u32, 0u32); 3];
        for (slot, part) in [&overlay.triangles, &overlay.lines, &overlay.points]
            .into_iter()
            .enumerate()
        {
            ranges[slot] = (vertices.len() as u32, part.len() as u32);
            vertices.extend_from_slice(part);
        }
        let bytes: &[u8] = bytemuck::cast_slice(&vertices);
        let too_small = self
            .overlay_buffer
            .as_ref()
            .is_none_or(|b| (b.desc.size as usize) < bytes.len());
        if too_small {
            let size = (bytes.len() as u64).next_power_of_two().max(4096);
            self.overlay_buffer = Some(Buffer::new(
                &self.ctx,
                "overlay",
                BufferDesc::new_cpu_to_gpu(size, vk::BufferUsageFlags::VERTEX_BUFFER),
            )?);
        }
        if let Some(buffer) = self.overlay_buffer.as_mut() {
            buffer.write(0, bytes)?;
        }
        Ok(ranges)
    }

    fn record_passes(
        &mut self,
        cmd: vk::CommandBuffer,
        frame: &Frame,
        deform: Option<&PreparedDeform>,
        overlay: Option<[(u32, u32); 3]>,
        style: &Style,
    ) -> Result<()> {
        let device = self.ctx.device().clone();
        let TargetDesc { width, height, .. } = self.target.desc;
        // Pipelines first: building one must not happen inside the rendering scope's borrows.
        let passes: &[Pass] = if style.outline_width_px > 0.0 {
            &[Pass::Toon, Pass::Outline]
        } else {
            &[Pass::Toon]
        };
        let mut static_pipelines = Vec::new();
        let mut deform_pipelines = Vec::new();
        for &pass in passes {
            let static_key = SurfaceKey {
                blend: VertexBlend::None,
                palette_storage: false,
                capture: false,
                pass,
                view: style.view_mode,
                spec: DeformSpec::passthrough(),
                top: None,
                skinned: false,
            };
            static_pipelines.push(
                self.pipelines
                    .surface(static_key, &self.layout_uniform_palette)?,
            );
            if let Some(d) = deform {
                let key = SurfaceKey {
                    blend: d.blend,
                    palette_storage: d.palette_storage,
                    capture: d.capture && pass == Pass::Toon,
                    pass,
                    view: style.view_mode,
                    spec: d.spec,
                    top: d.top,
                    skinned: d.skinned,
                };
                let layout = if d.palette_storage {
                    &self.layout_storage_palette
                } else {
                    &self.layout_uniform_palette
                };
                deform_pipelines.push((self.pipelines.surface(key, layout)?, layout.raw));
            }
        }
        let topologies = [
            vk::PrimitiveTopology::TRIANGLE_LIST,
            vk::PrimitiveTopology::LINE_LIST,
            vk::PrimitiveTopology::POINT_LIST,
        ];
        let mut overlay_draws = Vec::new();
        if let (Some(ranges), Some(buffer)) = (overlay, self.overlay_buffer.as_ref()) {
            let buffer = buffer.raw;
            for (topology, (first, count)) in topologies.into_iter().zip(ranges) {
                if count > 0 {
                    let pipeline = self
                        .pipelines
                        .overlay(topology, &self.layout_uniform_palette)?;
                    overlay_draws.push((pipeline, buffer, first, count));
                }
            }
        }

        let statistics = self.statistics.as_ref().map(|p| p.raw);
        let target = &self.target;
        let draw = target.draw_image();
        let mut barriers = vec![
            gpu::sync::image_barrier(
                draw.raw,
                draw.desc.full_range(),
                Access::Nothing,
                Access::ColorAttachmentWrite,
            ),
            gpu::sync::image_barrier(
                target.depth.raw,
                target.depth.desc.full_range(),
                Access::Nothing,
                Access::DepthAttachmentReadWrite,
            ),
        ];
        if target.color_msaa.is_some() {
            barriers.push(gpu::sync::image_barrier(
                target.color.raw,
                target.color.desc.full_range(),
                Access::Nothing,
                Access::ColorAttachmentWrite,
            ));
        }
        gpu::sync::record(&device, cmd, &[], &barriers);

        let [r, g, b] = style.background;
        let mut color_attachment = vk::RenderingAttachmentInfo::default()
            .image_view(draw.view)
            .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .clear_value(vk::ClearValue {
                color: vk::ClearColorValue {
                    float32: [r, g, b, 1.0],
                },
            });
        if target.color_msaa.is_some() {
            color_attachment = color_attachment
                .store_op(vk::AttachmentStoreOp::DONT_CARE)
                .resolve_mode(vk::ResolveModeFlags::AVERAGE)
                .resolve_image_view(target.color.view)
                .resolve_image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL);
        }
        let color_attachments = [color_attachment];
        let depth_attachment = vk::RenderingAttachmentInfo::default()
            .image_view(target.depth.view)
            .image_layout(vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::DONT_CARE)
            .clear_value(vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: 1.0,
                    stencil: 0,
                },
            });
        let area = vk::Rect2D {
            offset: vk::Offset2D::default(),
            extent: vk::Extent2D { width, height },
        };
        let rendering = vk::RenderingInfo::default()
            .render_area(area)
            .layer_count(1)
            .color_attachments(&color_attachments)
            .depth_attachment(&depth_attachment);
        let viewport = vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: width as f32,
            height: height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        };
        // SAFETY: recording; every handle is owned by this renderer or by the meshes of
        // `frame`, which outlive the submission because `render_frame` waits for it.
        unsafe {
            if let Some(pool) = statistics {
                device.cmd_begin_query(cmd, pool, 0, vk::QueryControlFlags::empty());
            }
            device.cmd_begin_rendering(cmd, &rendering);
            device.cmd_set_viewport(cmd, 0, &[viewport]);
            device.cmd_set_scissor(cmd, 0, &[area]);
            device.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::GRAPHICS,
                self.layout_uniform_palette.raw,
                0,
                &[self.frame_set],
                &[],
            );
            for (pass_index, &pass) in passes.iter().enumerate() {
                device.cmd_bind_pipeline(
                    cmd,
                    vk::PipelineBindPoint::GRAPHICS,
                    static_pipelines[pass_index],
                );
                for mesh in frame.statics {
                    set_sidedness(&device, cmd, pass, mesh.two_sided, style.outline_width_px);
                    device.cmd_bind_vertex_buffers(
                        cmd,
                        0,
                        &[mesh.surface.raw, mesh.colors.raw],
                        &[0, 0],
                    );
                    device.cmd_bind_index_buffer(cmd, mesh.indices.raw, 0, vk::IndexType::UINT32);
                    device.cmd_draw_indexed(cmd, mesh.index_count, 1, 0, 0, 0);
                }
                if let Some(d) = deform {
                    let (pipeline, layout) = deform_pipelines[pass_index];
                    device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipeline);
                    set_sidedness(&device, cmd, pass, d.two_sided, style.outline_width_px);
                    // Set 0 stays bound: both layouts share it (compatible up to set 0).
                    device.cmd_bind_descriptor_sets(
                        cmd,
                        vk::PipelineBindPoint::GRAPHICS,
                        layout,
                        1,
                        &[d.set],
                        &[],
                    );
                    let mut buffers = vec![d.surface, d.colors];
                    buffers.extend_from_slice(&d.attributes);
                    let offsets = vec![0u64; buffers.len()];
                    device.cmd_bind_vertex_buffers(cmd, 0, &buffers, &offsets);
                    device.cmd_bind_index_buffer(cmd, d.indices, 0, vk::IndexType::UINT32);
                    device.cmd_draw_indexed(cmd, d.index_count, 1, 0, 0, 0);
                }
            }
            for &(pipeline, buffer, first, count) in &overlay_draws {
                device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipeline);
                device.cmd_bind_vertex_buffers(cmd, 0, &[buffer], &[0]);
                device.cmd_draw(cmd, count, 1, first, 0);
            }
            device.cmd_end_rendering(cmd);
            if let Some(pool) = statistics {
                device.cmd_end_query(cmd, pool, 0);
            }
        }
        Ok(())
    }
}

/// What the surface passes bind for the deformable mesh.
struct PreparedDeform {
    set: vk::DescriptorSet,
    palette_storage: bool,
    spec: DeformSpec,
    blend: VertexBlend,
    top: Option<pipelines::TopFormats>,
    skinned: bool,
    capture: bool,
    surface: vk::Buffer,
    colors: vk::Buffer,
    /// The mesh is open: see [`set_sidedness`].
    two_sided: bool,
    attributes: Vec<vk::Buffer>,
    indices: vk::Buffer,
    index_count: u32,
}

/// Sets the culling (and outline depth bias) of one mesh's draw in `pass`. A closed mesh culls
/// its back faces in the toon pass and its front faces in the outline pass (the inverted
/// hull). An open mesh shows both sides in the toon pass (the fragment shader shades a back
/// face by its flipped normal); its outline hull is pushed behind the surface by more than the
/// outline's screen-space offset can bring it forward, so it never covers a back face that is
/// visible through a hole or from behind.
///
/// # Safety
/// `cmd` must be recording inside a rendering scope with a surface pipeline bound.
unsafe fn set_sidedness(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    pass: Pass,
    two_sided: bool,
    outline_width_px: f32,
) {
    let (cull, bias) = match (pass, two_sided) {
        (Pass::Toon, false) => (vk::CullModeFlags::BACK, false),
        (Pass::Toon, true) => (vk::CullModeFlags::NONE, false),
        (Pass::Outline, two_sided) => (vk::CullModeFlags::FRONT, two_sided),
    };
    // SAFETY: dynamic states of the bound pipeline, set while recording (caller's contract).
    unsafe {
        device.cmd_set_cull_mode(cmd, cull);
        device.cmd_set_depth_bias_enable(cmd, bias);
        if bias {
            device.cmd_set_depth_bias(cmd, 4.0, 0.0, outline_width_px + 2.0);
        }
    }
}

/// The compute grid for one invocation per vertex in groups of 64: a row of up to
/// `maxComputeWorkGroupCount[0]` groups, and as many rows as needed (the shaders index
/// `x + y · row`), so meshes past 4 million vertices stay within the limit.
fn dispatch_grid(vertex_count: u32, max_groups: [u32; 2]) -> Result<[u32; 2]> {
    let groups = vertex_count.div_ceil(64).max(1);
    let row = max_groups[0].max(1);
    let rows = groups.div_ceil(row);
    if rows > max_groups[1] {
        return Err(Error::Limit(format!(
            "{vertex_count} vertices need {rows} rows of {row} compute groups, more than the \
             device's maxComputeWorkGroupCount[1] of {}",
            max_groups[1]
        )));
    }
    Ok([groups.min(row), rows])
}

/// Refuses a mesh whose vertex indices the device cannot draw (maxDrawIndexedIndexValue).
pub(crate) fn check_index_range(mesh: &Mesh, limits: &gpu::Limits) -> Result<()> {
    if mesh.vertex_count() as u64 > limits.max_draw_indexed_index_value as u64 {
        return Err(Error::Limit(format!(
            "{}: {} vertices exceed the device's maxDrawIndexedIndexValue of {}",
            mesh.name,
            mesh.vertex_count(),
            limits.max_draw_indexed_index_value
        )));
    }
    Ok(())
}

/// The article's path: deform on the CPU straight into the mapped vertex buffer.
fn cpu_deform(draw: &mut DeformDraw) -> Result<()> {
    let mesh = &mut *draw.mesh;
    let out = mesh.deformed.mapped_mut()?;
    let out: &mut [SurfaceVertex] = bytemuck::try_cast_slice_mut(out)
        .map_err(|e| Error::Invalid(format!("deformed buffer is misaligned: {e}")))?;
    mesh.source
        .deform_into(draw.palette, draw.skinning, draw.settings.normals, out)
}

fn write_frame_descriptors(
    ctx: &Context,
    set: vk::DescriptorSet,
    uniforms: &Buffer,
    shade: &Image,
    sampler: &Sampler,
) {
    let buffer_info = [vk::DescriptorBufferInfo {
        buffer: uniforms.raw,
        offset: 0,
        range: vk::WHOLE_SIZE,
    }];
    let image_info = [vk::DescriptorImageInfo {
        sampler: sampler.raw,
        image_view: shade.view,
        image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
    }];
    let writes = [
        vk::WriteDescriptorSet::default()
            .dst_set(set)
            .dst_binding(0)
            .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
            .buffer_info(&buffer_info),
        vk::WriteDescriptorSet::default()
            .dst_set(set)
            .dst_binding(1)
            .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
            .image_info(&image_info),
    ];
    // SAFETY: the set is not in use by any pending command buffer (none exist yet).
    unsafe { ctx.device().update_descriptor_sets(&writes, &[]) };
}

/// Deforms `mesh` on the GPU as `settings` say (capture forced on) and returns the deformed
/// surface the GPU drew, read back from the compute output or the capturing vertex shader.
pub fn capture_deformed(
    ctx: &Arc<Context>,
    mesh: &Mesh,
    lattice: &crate::ffd::Lattice,
    palette: &Palette,
    settings: DeformSettings,
) -> Result<Vec<SurfaceVertex>> {
    let mut renderer = Renderer::new(
        ctx,
        TargetDesc {
            width: 1,
            height: 1,
            samples: 1,
        },
    )?;
    let mut deformable = DeformableMesh::new(ctx, mesh, lattice)?;
    capture_with(&mut renderer, &mut deformable, palette, &[], settings)
}

/// [`capture_deformed`] with an existing renderer and mesh (so blend data is built once);
/// `skinning` as in [`DeformDraw`].
pub fn capture_with(
    renderer: &mut Renderer,
    mesh: &mut DeformableMesh,
    palette: &Palette,
    skinning: &[glam::DMat4],
    settings: DeformSettings,
) -> Result<Vec<SurfaceVertex>> {
    let settings = DeformSettings {
        capture: true,
        ..settings
    };
    let camera = Camera::look_at(glam::Vec3::Z, glam::Vec3::ZERO, glam::Vec3::Y, 60.0);
    let view = View {
        camera,
        light: Light::demo(),
    };
    let style = Style {
        outline_width_px: 0.0,
        ..Style::default()
    };
    let output = renderer.render_frame(
        Frame {
            deform: Some(DeformDraw {
                mesh,
                palette,
                skinning,
                settings,
            }),
            statics: &[],
            overlay: None,
            skip_readback: true,
        },
        &view,
        &style,
    )?;
    output
        .captured
        .ok_or_else(|| Error::Invalid("the frame captured nothing".into()))
}

/// A point cloud as a "mesh" of degenerate triangles, one per vertex, so that the vertex
/// stage (and its capture) runs once for each point.
pub fn point_mesh(vertices: &[SurfaceVertex]) -> Mesh {
    Mesh {
        name: "points".into(),
        positions: vertices
            .iter()
            .map(|v| glam::Vec3::from(v.position))
            .collect(),
        normals: vertices
            .iter()
            .map(|v| glam::Vec3::from(v.normal))
            .collect(),
        vertex_materials: vec![0; vertices.len()],
        indices: (0..vertices.len() as u32).flat_map(|i| [i, i, i]).collect(),
        materials: vec![crate::mesh::Material {
            name: "default".into(),
            color: crate::mesh::DEFAULT_COLOR,
        }],
    }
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
