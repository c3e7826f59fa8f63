//! The surface passes of a frame: the toon pass (and the outline pass when outlines are on)
//! over the static meshes and the deformable one, then the unlit overlay, inside one
//! dynamic-rendering scope on the target's attachments; and the shade table's upload.
//!
//! Culling is dynamic state set per mesh (`set_sidedness`): closed meshes cull back
//! faces, open ones are drawn two-sided. An open deformable mesh has no inside for the
//! inverted hull to outline, so with outlines on a third pass draws its silhouette edges
//! (boundary and fold edges, `edges.geom`) where the device has geometry shaders. One
//! pipeline-statistics query brackets the whole rendering scope (lavapipe 22.3 crashes on
//! queries begun inside one).

use ash::vk;

use super::deform_pass::PreparedDeform;
use super::pipelines::{Pass, SurfaceKey};
use super::renderer::Renderer;
use super::shader_interface::{DeformSpec, PaletteBinding, SkinStep, SurfaceOutput, VertexBlend};
use super::target::RenderTarget;
use super::{Frame, GpuMesh};
use crate::Result;
use crate::gpu::{self, Access, Buffer, BufferDesc};
use crate::overlay::Overlay;
use crate::view::Style;

/// The pipelines of one surface pass: the static meshes' and each deformable mesh's (with its
/// pipeline layout), in the frame's order; `None` where the pass draws nothing of it (the
/// silhouette edges draw only open deformable meshes).
struct PassPipelines {
    pass: Pass,
    statics: Option<vk::Pipeline>,
    deforms: Vec<Option<(vk::Pipeline, vk::PipelineLayout)>>,
}

/// One overlay draw: pipeline, vertex buffer, first vertex and count.
type OverlayDraw = (vk::Pipeline, vk::Buffer, u32, u32);

impl Renderer {
    /// Copies `staging` into the whole of `image` (last accessed as `from`) and makes it
    /// readable by fragment shaders: the shade table's and the base texture's upload.
    pub(super) fn record_image_upload(
        &self,
        cmd: vk::CommandBuffer,
        image: &gpu::Image,
        staging: &Buffer,
        from: Access,
    ) {
        let device = self.ctx.device();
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
                staging.raw,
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
    pub(super) fn upload_overlay(&mut self, overlay: &Overlay) -> Result<[(u32, u32); 3]> {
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

    /// Records the surface passes and the overlay into `cmd`.
    pub(super) fn record_passes(
        &mut self,
        cmd: vk::CommandBuffer,
        frame: &Frame,
        deforms: &[PreparedDeform],
        overlay: Option<[(u32, u32); 3]>,
        style: &Style,
    ) -> Result<()> {
        // Pipelines first: building one must not happen inside the rendering scope.
        let passes = self.surface_pipelines(deforms, style)?;
        let overlay_draws = self.overlay_draws(overlay)?;
        let device = self.ctx.device();
        let statistics = self.statistics.as_ref().map(|p| p.raw);
        if let Some(pool) = statistics {
            // SAFETY: recording; the query pool was reset at the start of this command buffer.
            unsafe { device.cmd_begin_query(cmd, pool, 0, vk::QueryControlFlags::empty()) };
        }
        begin_rendering(device, cmd, &self.target, style.background);
        // SAFETY: recording inside the rendering scope; set 0 matches both palette layouts
        // (they are compatible up to set 0).
        unsafe {
            device.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::GRAPHICS,
                self.layouts.uniform_palette.raw,
                0,
                &[self.frame.set],
                &[],
            );
        }
        for pass in &passes {
            draw_pass(device, cmd, pass, frame.statics, deforms, style);
        }
        // SAFETY: recording inside the rendering scope; every handle is owned by this renderer
        // or by the meshes of `frame`, which outlive the submission (`render_frame` waits).
        unsafe {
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

    /// The toon pass, and when outlines are on the outline pass (the inverted hull) and, where
    /// a deformable mesh is open, the silhouette-edge pass, with their pipelines.
    fn surface_pipelines(
        &mut self,
        deforms: &[PreparedDeform],
        style: &Style,
    ) -> Result<Vec<PassPipelines>> {
        let open_meshes = deforms.iter().any(|d| d.silhouette.is_some());
        let passes: &[Pass] = match (style.outline_width_px > 0.0, open_meshes) {
            (false, _) => &[Pass::Toon],
            (true, false) => &[Pass::Toon, Pass::Outline],
            (true, true) => &[Pass::Toon, Pass::Outline, Pass::Edges],
        };
        let mut out = Vec::with_capacity(passes.len());
        for &pass in passes {
            let static_key = SurfaceKey {
                blend: VertexBlend::None,
                palette: PaletteBinding::Uniform,
                output: SurfaceOutput::Draw,
                pass,
                view: style.view_mode,
                spec: DeformSpec::passthrough(),
                top: None,
                skin: SkinStep::Rigid,
            };
            let statics = match pass {
                Pass::Edges => None,
                Pass::Toon | Pass::Outline => Some(
                    self.pipelines
                        .surface(static_key, &self.layouts.uniform_palette)?,
                ),
            };
            let mut deform_pipelines = Vec::with_capacity(deforms.len());
            for d in deforms {
                if pass == Pass::Edges && d.silhouette.is_none() {
                    deform_pipelines.push(None);
                } else {
                    let key = SurfaceKey {
                        blend: d.blend,
                        palette: d.palette,
                        output: if d.capture && pass == Pass::Toon {
                            SurfaceOutput::Capture
                        } else {
                            SurfaceOutput::Draw
                        },
                        pass,
                        view: style.view_mode,
                        spec: d.spec,
                        top: d.top,
                        skin: d.skin,
                    };
                    let layout = self.layouts.for_palette(d.palette);
                    deform_pipelines.push(Some((self.pipelines.surface(key, layout)?, layout.raw)));
                }
            }
            out.push(PassPipelines {
                pass,
                statics,
                deforms: deform_pipelines,
            });
        }
        Ok(out)
    }

    /// The overlay's triangle, line and point draws that have vertices.
    fn overlay_draws(&mut self, overlay: Option<[(u32, u32); 3]>) -> Result<Vec<OverlayDraw>> {
        let topologies = [
            vk::PrimitiveTopology::TRIANGLE_LIST,
            vk::PrimitiveTopology::LINE_LIST,
            vk::PrimitiveTopology::POINT_LIST,
        ];
        let mut draws = Vec::new();
        if let (Some(ranges), Some(buffer)) = (overlay, self.overlay_buffer.as_ref()) {
            let buffer = buffer.raw;
            for (topology, (first, count)) in topologies.into_iter().zip(ranges) {
                if count > 0 {
                    let pipeline = self
                        .pipelines
                        .overlay(topology, &self.layouts.uniform_palette)?;
                    draws.push((pipeline, buffer, first, count));
                }
            }
        }
        Ok(draws)
    }
}

/// Moves the target's attachments into attachment layouts and begins the rendering scope:
/// colour cleared to `background` (resolved into the single-sample image when multisampled),
/// depth cleared to 1, viewport and scissor the whole target.
fn begin_rendering(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    target: &dyn RenderTarget,
    background: [f32; 3],
) {
    let (draw, resolve, depth) = (
        target.draw_attachment(),
        target.resolve_attachment(),
        target.depth_attachment(),
    );
    let mut barriers = vec![
        gpu::sync::image_barrier(
            draw.raw,
            draw.desc.full_range(),
            Access::Overwritten,
            Access::ColorAttachmentWrite,
        ),
        gpu::sync::image_barrier(
            depth.raw,
            depth.desc.full_range(),
            Access::Nothing,
            Access::DepthAttachmentReadWrite,
        ),
    ];
    if let Some(resolve) = resolve {
        barriers.push(gpu::sync::image_barrier(
            resolve.raw,
            resolve.desc.full_range(),
            Access::Overwritten,
            Access::ColorAttachmentWrite,
        ));
    }
    gpu::sync::record(device, cmd, &[], &barriers);

    let [r, g, b] = background;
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
    if let Some(resolve) = resolve {
        color_attachment = color_attachment
            .store_op(vk::AttachmentStoreOp::DONT_CARE)
            .resolve_mode(vk::ResolveModeFlags::AVERAGE)
            .resolve_image_view(resolve.view)
            .resolve_image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL);
    }
    let color_attachments = [color_attachment];
    let depth_attachment = vk::RenderingAttachmentInfo::default()
        .image_view(depth.view)
        .image_layout(vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL)
        .load_op(vk::AttachmentLoadOp::CLEAR)
        .store_op(vk::AttachmentStoreOp::DONT_CARE)
        .clear_value(vk::ClearValue {
            depth_stencil: vk::ClearDepthStencilValue {
                depth: 1.0,
                stencil: 0,
            },
        });
    let extent = target.extent();
    let area = vk::Rect2D {
        offset: vk::Offset2D::default(),
        extent,
    };
    let rendering = vk::RenderingInfo::default()
        .render_area(area)
        .layer_count(1)
        .color_attachments(&color_attachments)
        .depth_attachment(&depth_attachment);
    let viewport = vk::Viewport {
        x: 0.0,
        y: 0.0,
        width: extent.width as f32,
        height: extent.height as f32,
        min_depth: 0.0,
        max_depth: 1.0,
    };
    // SAFETY: recording outside any rendering scope; the attachments are in the layouts the
    // barriers above moved them to.
    unsafe {
        device.cmd_begin_rendering(cmd, &rendering);
        device.cmd_set_viewport(cmd, 0, &[viewport]);
        device.cmd_set_scissor(cmd, 0, &[area]);
    }
}

/// Draws one surface pass: every static mesh, then each deformable one with all its
/// instances.
fn draw_pass(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    pipelines: &PassPipelines,
    statics: &[&GpuMesh],
    deforms: &[PreparedDeform],
    style: &Style,
) {
    let pass = pipelines.pass;
    // SAFETY: recording inside the rendering scope with set 0 bound; the meshes outlive the
    // submission (`render_frame` waits for it).
    unsafe {
        if let Some(pipeline) = pipelines.statics {
            device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipeline);
            for mesh in statics {
                set_sidedness(device, cmd, pass, mesh.two_sided, style.outline_width_px);
                device.cmd_bind_vertex_buffers(
                    cmd,
                    0,
                    &[mesh.surface.raw, mesh.colors.raw],
                    &[0, 0],
                );
                device.cmd_bind_index_buffer(cmd, mesh.indices.raw, 0, vk::IndexType::UINT32);
                device.cmd_draw_indexed(cmd, mesh.index_count, 1, 0, 0, 0);
            }
        }
        for (d, pipeline) in deforms.iter().zip(&pipelines.deforms) {
            let Some((pipeline, layout)) = *pipeline else {
                continue;
            };
            let (indices, index_count) = match (pass, d.silhouette) {
                (Pass::Edges, Some(silhouette)) => silhouette,
                (Pass::Edges, None) => continue,
                (Pass::Toon | Pass::Outline, _) => (d.indices, d.index_count),
            };
            device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipeline);
            set_sidedness(device, cmd, pass, d.two_sided, style.outline_width_px);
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
            device.cmd_bind_index_buffer(cmd, indices, 0, vk::IndexType::UINT32);
            match &d.colors_apart {
                // Every instance in one draw, each reading its own palette (gl_InstanceIndex).
                None => device.cmd_draw_indexed(cmd, index_count, d.instances, 0, 0, 0),
                Some(colors) => {
                    for (colors, instance) in colors.iter().zip(0u32..) {
                        device.cmd_bind_vertex_buffers(cmd, 1, &[*colors], &[0]);
                        device.cmd_draw_indexed(cmd, index_count, 1, 0, 0, instance);
                    }
                }
            }
        }
    }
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
        // The edges' quads face either way; they lie at their edge's depth.
        (Pass::Edges, _) => (vk::CullModeFlags::NONE, false),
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
