//! The renderer and its frame loop: per frame, write the inputs from the host (uniforms, shade
//! table, overlay, palette, the CPU path's surface), record one command buffer (deformation
//! passes, surface passes, what the target needs after them), submit, wait, and collect the
//! image, the captured surface and the timings.
//!
//! Ownership: the [`Renderer`]'s fields drop in declaration order: the command ring first
//! (waiting for the last submission), then the pipelines, the frame's resources and layouts
//! they used, the target, and the `Arc<Context>` last.

use std::sync::Arc;
use std::time::Instant;

use ash::vk;
use glam::Vec4;

use super::frame_set::{FrameResources, frame_set_bindings};
use super::pipelines::PipelineCache;
use super::shader_interface::PaletteBinding;
use super::target::{OffscreenTarget, RenderTarget, TargetDesc};
use super::uniforms::{ComputePush, FrameUniforms};
use super::{Frame, FrameOutput, FrameTimings, GpuMesh, MeshLayouts, Profiling, Readback};
use crate::gpu::{self, Access, Buffer, CommandRing, Context, DescriptorSetLayout, PipelineLayout};
use crate::view::{Style, View};
use crate::{Error, Result};

/// The descriptor set layouts and pipeline layouts every frame binds.
pub(super) struct Layouts {
    /// Set 0 and set 1 with the palette in a uniform buffer (the usual case)...
    pub uniform_palette: PipelineLayout,
    /// ...or in a storage buffer (palettes past `maxUniformBufferRange`).
    pub storage_palette: PipelineLayout,
    pub normals: PipelineLayout,
    pub frame_set: DescriptorSetLayout,
    pub mesh_set_uniform: DescriptorSetLayout,
    pub mesh_set_storage: DescriptorSetLayout,
    pub normals_set: DescriptorSetLayout,
}

impl Layouts {
    fn new(ctx: &Arc<Context>) -> Result<Self> {
        let frame_set =
            DescriptorSetLayout::new(ctx, &frame_set_bindings(ctx.info.features.geometry_shader))?;
        let mesh_set_uniform = DescriptorSetLayout::new(
            ctx,
            &super::deformable::mesh_set_bindings(PaletteBinding::Uniform),
        )?;
        let mesh_set_storage = DescriptorSetLayout::new(
            ctx,
            &super::deformable::mesh_set_bindings(PaletteBinding::Storage),
        )?;
        let normals_set =
            DescriptorSetLayout::new(ctx, &super::deformable::normals_set_bindings())?;
        let push = [vk::PushConstantRange {
            stage_flags: vk::ShaderStageFlags::COMPUTE,
            offset: 0,
            size: std::mem::size_of::<ComputePush>() as u32,
        }];
        Ok(Self {
            uniform_palette: PipelineLayout::new(ctx, &[&frame_set, &mesh_set_uniform], &push)?,
            storage_palette: PipelineLayout::new(ctx, &[&frame_set, &mesh_set_storage], &push)?,
            normals: PipelineLayout::new(ctx, &[&normals_set], &push)?,
            frame_set,
            mesh_set_uniform,
            mesh_set_storage,
            normals_set,
        })
    }

    /// The pipeline layout of a mesh whose palette is bound as `palette`.
    pub fn for_palette(&self, palette: PaletteBinding) -> &PipelineLayout {
        match palette {
            PaletteBinding::Storage => &self.storage_palette,
            PaletteBinding::Uniform => &self.uniform_palette,
        }
    }

    /// The layouts a [`DeformableMesh`] binds.
    pub fn mesh(&self) -> MeshLayouts<'_> {
        MeshLayouts {
            palette_uniform: &self.mesh_set_uniform,
            palette_storage: &self.mesh_set_storage,
            normals: &self.normals_set,
        }
    }
}

/// Draws meshes with the toon and outline passes and reads the image back.
pub struct Renderer {
    // Drop order matters: the ring waits for the GPU before anything below is destroyed.
    pub(super) commands: CommandRing,
    pub(super) pipelines: PipelineCache,
    pub(super) frame: FrameResources,
    pub(super) layouts: Layouts,
    pub(super) overlay_buffer: Option<Buffer>,
    pub(super) statistics: Option<gpu::QueryPool>,
    pub(super) timestamps: Option<gpu::QueryPool>,
    pub(super) target: OffscreenTarget,
    pub(super) ctx: Arc<Context>,
}

/// What the host wrote for a frame that the recording needs to know.
struct FrameInputs {
    /// The shade table changed and its staging buffer holds the new one.
    upload_shade: bool,
    /// The overlay's (first vertex, count) for triangles, lines and points, when it has any.
    overlay_ranges: Option<[(u32, u32); 3]>,
}

impl Renderer {
    /// A renderer drawing into a new offscreen target of `target`'s size and samples.
    pub fn new(ctx: &Arc<Context>, target: TargetDesc) -> Result<Self> {
        let target = OffscreenTarget::new(ctx, target)?;
        let layouts = Layouts::new(ctx)?;
        let frame = FrameResources::new(ctx, &layouts.frame_set)?;
        let pipelines = PipelineCache::new(
            ctx,
            target.color_format,
            target.depth_format,
            target.draw_image().desc.samples,
        );
        Ok(Self {
            commands: CommandRing::new(ctx)?,
            pipelines,
            frame,
            layouts,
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

    /// Sets the base-colour texture that textured vertices sample (`rgba`, `width`×`height`
    /// RGBA8 texels), uploaded with the next frame. Waits for the device first: the frame's
    /// descriptor set changes.
    pub fn set_base_texture(&mut self, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
        let limit = self.ctx.info.limits.max_image_dimension_2d;
        if width == 0 || height == 0 || width > limit || height > limit {
            return Err(Error::Limit(format!(
                "a {width}x{height} texture: the device takes 1 to {limit} texels a side (maxImageDimension2D)"
            )));
        }
        if rgba.len() != width as usize * height as usize * 4 {
            return Err(Error::Invalid(format!(
                "{} bytes for a {width}x{height} RGBA8 texture",
                rgba.len()
            )));
        }
        self.ctx.wait_idle()?;
        self.frame
            .replace_base_texture(&self.ctx, width, height, rgba)
    }

    /// The target's size and samples.
    #[must_use]
    pub fn target(&self) -> TargetDesc {
        self.target.desc
    }

    /// Draws at `width` x `height` (same samples) from the next frame on: a new target; the
    /// pipelines stay, since they depend on formats and samples only.
    pub fn resize(&mut self, width: u32, height: u32) -> Result<()> {
        if [width, height] == [self.target.desc.width, self.target.desc.height] {
            return Ok(());
        }
        self.commands.wait()?;
        self.target = OffscreenTarget::with_format(
            &self.ctx,
            TargetDesc {
                width,
                height,
                ..self.target.desc
            },
            self.target.color_format,
        )?;
        Ok(())
    }

    /// Draws blue first (`blue_first`, a window's byte order) or red first from the next
    /// frame on: a new target and new pipelines. The pixels read back are RGBA either way,
    /// and the same values.
    pub fn set_blue_first(&mut self, blue_first: bool) -> Result<()> {
        let format = if blue_first {
            super::target::BLUE_FIRST_FORMAT
        } else {
            super::target::COLOR_FORMAT
        };
        if format == self.target.color_format {
            return Ok(());
        }
        self.commands.wait()?;
        self.target = OffscreenTarget::with_format(&self.ctx, self.target.desc, format)?;
        self.pipelines = PipelineCache::new(
            &self.ctx,
            format,
            self.target.depth_format,
            self.target.draw_image().desc.samples,
        );
        Ok(())
    }

    /// The last frame's finished single-sample colour image and how it was last used: copied
    /// to the readback buffer, or still a colour attachment when readback was skipped.
    #[cfg(feature = "view")]
    pub(crate) fn finished_image(&self, readback: Readback) -> (&gpu::Image, Access) {
        let access = match readback {
            Readback::Image => Access::TransferRead,
            Readback::Skip => Access::ColorAttachmentWrite,
        };
        (&self.target.color, access)
    }

    /// The context this renderer draws with.
    #[must_use]
    pub fn context(&self) -> &Arc<Context> {
        &self.ctx
    }

    /// The layouts a [`super::DeformableMesh`] binds.
    #[must_use]
    pub fn mesh_layouts(&self) -> MeshLayouts<'_> {
        self.layouts.mesh()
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
                    deforms: Vec::new(),
                    statics: meshes,
                    overlay: None,
                    readback: Readback::Image,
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
        // `frame.deforms`' settings were checked where they entered (DeformSettings::check).
        let mut timings = FrameTimings::default();
        let inputs = self.write_inputs(&mut frame, view, style, &mut timings)?;
        let record_started = Instant::now();
        let cmd = self.commands.begin()?;
        self.record_frame(cmd, &mut frame, style, &inputs)?;
        timings.record = record_started.elapsed();
        let submit_started = Instant::now();
        self.commands.submit()?;
        timings.submit = submit_started.elapsed();
        let wait_started = Instant::now();
        self.commands.wait()?;
        timings.wait = wait_started.elapsed();
        self.collect_output(&frame, style, &inputs, timings)
    }

    /// Waits for the previous frame, then writes what this one reads from the host: uniforms,
    /// shade table, overlay, palette and, for the `cpu` mode, the deformed surface.
    fn write_inputs(
        &mut self,
        frame: &mut Frame,
        view: &View,
        style: &Style,
        timings: &mut FrameTimings,
    ) -> Result<FrameInputs> {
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
        self.frame
            .uniforms
            .write(0, bytemuck::bytes_of(&uniforms))?;
        let upload_shade = self.frame.uploaded_shade != Some(style.shade);
        if upload_shade {
            self.frame
                .shade_staging
                .write(0, bytemuck::cast_slice(&style.shade.texels))?;
        }
        let overlay_ranges = match frame.overlay {
            Some(overlay) if !overlay.is_empty() => Some(self.upload_overlay(overlay)?),
            _ => None,
        };
        for draw in &mut frame.deforms {
            draw.mesh
                .write_palette(&draw.palettes, draw.skinning, draw.settings.blend)?;
            if draw.settings.blend.deforms_on_host() && !draw.undeformed {
                let started = Instant::now();
                draw.mesh
                    .deform_on_host(&draw.palettes, draw.skinning, draw.settings.normals)?;
                timings.cpu_deform += started.elapsed();
            }
        }
        timings.upload = upload_started.elapsed() - timings.cpu_deform;
        Ok(FrameInputs {
            upload_shade,
            overlay_ranges,
        })
    }

    /// Records the frame into `cmd`: query resets and timestamps, the shade-table upload, the
    /// deformation passes, the surface passes, what the target needs after them, and the
    /// barriers that make the results visible to the host.
    fn record_frame(
        &mut self,
        cmd: vk::CommandBuffer,
        frame: &mut Frame,
        style: &Style,
        inputs: &FrameInputs,
    ) -> Result<()> {
        if let Some(pool) = &self.statistics {
            pool.reset(cmd);
        }
        if let Some(pool) = &self.timestamps {
            pool.reset(cmd);
        }
        self.write_timestamp(cmd, vk::PipelineStageFlags2::TOP_OF_PIPE, 0);
        if inputs.upload_shade {
            let from = if self.frame.uploaded_shade.is_some() {
                Access::FragmentShaderRead
            } else {
                Access::Nothing
            };
            let (image, staging) = (&self.frame.shade_image, &self.frame.shade_staging);
            self.record_image_upload(cmd, image, staging, from);
            self.frame.uploaded_shade = Some(style.shade);
        }
        if !self.frame.base_uploaded {
            let (image, staging) = (&self.frame.base_image, &self.frame.base_staging);
            self.record_image_upload(cmd, image, staging, Access::Nothing);
            self.frame.base_uploaded = true;
        }
        let mut prepared = Vec::with_capacity(frame.deforms.len());
        for draw in &mut frame.deforms {
            prepared.push(self.record_deformation(cmd, draw)?);
        }
        // Query 1 marks the end of the compute passes, query 2 that of the surface passes.
        self.write_timestamp(cmd, vk::PipelineStageFlags2::ALL_COMMANDS, 1);
        self.record_passes(cmd, frame, &prepared, inputs.overlay_ranges, style)?;
        self.write_timestamp(cmd, vk::PipelineStageFlags2::ALL_COMMANDS, 2);
        let device = self.ctx.device();
        self.target.record_after_passes(device, cmd, frame.readback);
        let captured_by_gpu = frame
            .deforms
            .iter()
            .any(|d| d.settings.capture && !d.undeformed);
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
        Ok(())
    }

    /// Writes timestamp `query` at `stage` when this renderer measures GPU time.
    fn write_timestamp(&self, cmd: vk::CommandBuffer, stage: vk::PipelineStageFlags2, query: u32) {
        if let Some(pool) = &self.timestamps {
            // SAFETY: recording; the pool was reset at the start of this command buffer.
            unsafe {
                self.ctx
                    .device()
                    .cmd_write_timestamp2(cmd, stage, pool.raw, query)
            };
        }
    }

    /// After the wait: the image, the captured surface, and the counts and GPU times.
    fn collect_output(
        &self,
        frame: &Frame,
        style: &Style,
        inputs: &FrameInputs,
        mut timings: FrameTimings,
    ) -> Result<FrameOutput> {
        let TargetDesc { width, height, .. } = self.target.desc;
        let readback_started = Instant::now();
        let image = if frame.readback == Readback::Skip {
            image::RgbaImage::new(0, 0)
        } else {
            let pixels = self.target.read_pixels()?;
            image::RgbaImage::from_raw(width, height, pixels)
                .ok_or_else(|| Error::Invalid("read-back image has the wrong size".into()))?
        };
        let mut captured: Option<Vec<_>> = None;
        for draw in frame
            .deforms
            .iter()
            .filter(|d| d.settings.capture && !d.undeformed)
        {
            captured
                .get_or_insert_with(Vec::new)
                .extend(draw.mesh.read_deformed()?);
        }
        timings.readback = readback_started.elapsed();
        timings.surface_passes = if style.outline_width_px > 0.0 { 2 } else { 1 };
        timings.surface_vertices = frame
            .statics
            .iter()
            .map(|m| m.vertex_count as u64)
            .sum::<u64>()
            + frame
                .deforms
                .iter()
                .map(|d| d.mesh.vertex_count as u64 * d.mesh.instance_count() as u64)
                .sum::<u64>();
        timings.deform_draws = frame.deforms.iter().map(|d| d.mesh.draws_per_pass()).sum();
        timings.overlay_vertices = inputs
            .overlay_ranges
            .map_or(0, |r| r.iter().map(|(_, count)| *count as u64).sum());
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
}
