//! Rendering: the toon and outline passes into an offscreen target, and readback to an image.
//!
//! Ownership: a [`Renderer`] owns its target, pipelines, descriptors, uniform buffer, shade
//! texture and command ring. Its fields are declared so that the command ring drops first
//! (waiting for the last submission), then the resources it used, then its `Arc<Context>`.
//! A [`GpuMesh`] owns its vertex and index buffers; keep it alive while a renderer draws it.
//!
//! Synchronisation: [`Renderer::render`] records one command buffer (shade-table upload when the
//! table changed, both passes, the copy into the readback buffer), submits it and waits, so the
//! uniform buffer and readback buffer are never written while the GPU uses them.

pub mod target;
pub mod uniforms;

/// SPIR-V of every shader, compiled by build.rs.
pub mod shaders {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
}

use std::sync::Arc;

use ash::vk;
use glam::Vec4;

use crate::gpu::{
    self, Access, Buffer, BufferDesc, CommandRing, Context, DescriptorPool, DescriptorSetLayout,
    GraphicsPipelineDesc, Image, ImageDesc, Pipeline, PipelineLayout, Sampler, ShaderModule,
};
use crate::mesh::Mesh;
use crate::scene::{Camera, Light};
use crate::shade::{SHADE_TEXELS, ShadeTable};
use crate::{Error, Result};
pub use target::{OffscreenTarget, TargetDesc};
use uniforms::{FrameUniforms, SurfaceVertex, color_to_unorm8};

/// How the frame looks: shade table, background and outline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Style {
    pub shade: ShadeTable,
    pub background: [f32; 3],
    /// Outline width in pixels; 0 turns outlines off.
    pub outline_width_px: f32,
    pub outline_color: [f32; 3],
}

impl Default for Style {
    fn default() -> Self {
        Self {
            shade: ShadeTable::twoshad(),
            background: DEFAULT_BACKGROUND,
            outline_width_px: 2.0,
            outline_color: [0.0, 0.0, 0.0],
        }
    }
}

/// A soft sky blue: black outlines and yellow bodies both read against it.
pub const DEFAULT_BACKGROUND: [f32; 3] = [0.62, 0.76, 0.88];

/// Where the frame is seen from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub camera: Camera,
    pub light: Light,
}

/// A mesh's vertex and index buffers on the GPU.
pub struct GpuMesh {
    pub surface: Buffer,
    pub colors: Buffer,
    pub indices: Buffer,
    pub index_count: u32,
    pub vertex_count: u32,
}

impl GpuMesh {
    /// Uploads the rest surface, colours and indices of `mesh`.
    pub fn upload(ctx: &Arc<Context>, mesh: &Mesh) -> Result<Self> {
        let limits = &ctx.info.limits;
        if mesh.vertex_count() as u64 > limits.max_draw_indexed_index_value as u64 {
            return Err(Error::Limit(format!(
                "{}: {} vertices exceed the device's maxDrawIndexedIndexValue of {}",
                mesh.name,
                mesh.vertex_count(),
                limits.max_draw_indexed_index_value
            )));
        }
        let surface = mesh.surface();
        let colors: Vec<[u8; 4]> = mesh
            .vertex_colors()
            .into_iter()
            .map(color_to_unorm8)
            .collect();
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
        })
    }
}

/// Draws meshes with the toon and outline passes and reads the image back.
pub struct Renderer {
    // Drop order matters: the ring waits for the GPU before anything below is destroyed.
    commands: CommandRing,
    toon: Pipeline,
    outline: Pipeline,
    pipeline_layout: PipelineLayout,
    descriptor_set: vk::DescriptorSet,
    _descriptor_pool: DescriptorPool,
    _set_layout: DescriptorSetLayout,
    frame_uniforms: Buffer,
    shade_staging: Buffer,
    shade_image: Image,
    _sampler: Sampler,
    uploaded_shade: Option<ShadeTable>,
    target: OffscreenTarget,
    ctx: Arc<Context>,
}

impl Renderer {
    pub fn new(ctx: &Arc<Context>, target: TargetDesc) -> Result<Self> {
        let target = OffscreenTarget::new(ctx, target)?;
        let set_layout = DescriptorSetLayout::new(
            ctx,
            &[
                vk::DescriptorSetLayoutBinding::default()
                    .binding(0)
                    .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT),
                vk::DescriptorSetLayoutBinding::default()
                    .binding(1)
                    .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::FRAGMENT),
            ],
        )?;
        let descriptor_pool = DescriptorPool::new(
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
        let descriptor_set = descriptor_pool.allocate(&set_layout)?;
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
        write_descriptors(ctx, descriptor_set, &frame_uniforms, &shade_image, &sampler);

        let pipeline_layout = PipelineLayout::new(ctx, &[&set_layout], &[])?;
        let toon_vert = ShaderModule::new(ctx, "toon.vert", shaders::TOON_VERT)?;
        let toon_frag = ShaderModule::new(ctx, "toon.frag", shaders::TOON_FRAG)?;
        let outline_vert = ShaderModule::new(ctx, "outline.vert", shaders::OUTLINE_VERT)?;
        let outline_frag = ShaderModule::new(ctx, "outline.frag", shaders::OUTLINE_FRAG)?;
        let bindings = mesh_bindings();
        let attributes = mesh_attributes();
        let samples = target.draw_image().desc.samples;
        let surface_desc = GraphicsPipelineDesc {
            vertex_bindings: &bindings,
            vertex_attributes: &attributes,
            topology: vk::PrimitiveTopology::TRIANGLE_LIST,
            polygon_mode: vk::PolygonMode::FILL,
            cull_mode: vk::CullModeFlags::BACK,
            front_face: vk::FrontFace::COUNTER_CLOCKWISE,
            depth_test: true,
            depth_write: true,
            depth_compare: vk::CompareOp::LESS_OR_EQUAL,
            depth_bias: None,
            alpha_blend: false,
            color_format: target::COLOR_FORMAT,
            depth_format: target.depth_format,
            samples,
        };
        let toon = Pipeline::graphics(
            ctx,
            "toon",
            &toon_vert,
            &toon_frag,
            &pipeline_layout,
            &surface_desc,
        )?;
        let outline_attributes = &attributes[..2];
        let outline_desc = GraphicsPipelineDesc {
            vertex_bindings: &bindings[..1],
            vertex_attributes: outline_attributes,
            // The inverted hull: only back faces, pushed outwards, show around the silhouette.
            cull_mode: vk::CullModeFlags::FRONT,
            ..surface_desc.clone()
        };
        let outline = Pipeline::graphics(
            ctx,
            "outline",
            &outline_vert,
            &outline_frag,
            &pipeline_layout,
            &outline_desc,
        )?;
        Ok(Self {
            commands: CommandRing::new(ctx)?,
            toon,
            outline,
            pipeline_layout,
            descriptor_set,
            _descriptor_pool: descriptor_pool,
            _set_layout: set_layout,
            frame_uniforms,
            shade_staging,
            shade_image,
            _sampler: sampler,
            uploaded_shade: None,
            target,
            ctx: ctx.clone(),
        })
    }

    pub fn target(&self) -> TargetDesc {
        self.target.desc
    }

    /// Renders `meshes` as seen by `view` in `style` and returns the RGBA image.
    pub fn render(
        &mut self,
        meshes: &[&GpuMesh],
        view: &View,
        style: &Style,
    ) -> Result<image::RgbaImage> {
        let TargetDesc { width, height, .. } = self.target.desc;
        let aspect = width as f32 / height as f32;
        // The previous frame is complete before its uniforms are overwritten.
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

        let cmd = self.commands.begin()?;
        let device = self.ctx.device();
        if upload_shade {
            let from = if self.uploaded_shade.is_some() {
                Access::FragmentShaderRead
            } else {
                Access::Nothing
            };
            self.record_shade_upload(cmd, from);
            self.uploaded_shade = Some(style.shade);
        }
        self.record_passes(cmd, meshes, style);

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
        gpu::sync::record(
            device,
            cmd,
            &[gpu::sync::memory_barrier(
                Access::TransferWrite,
                Access::HostRead,
            )],
            &[],
        );
        self.commands.submit_and_wait()?;
        let pixels = self.target.read_pixels()?;
        image::RgbaImage::from_raw(width, height, pixels)
            .ok_or_else(|| Error::Invalid("read-back image has the wrong size".into()))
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

    fn record_passes(&self, cmd: vk::CommandBuffer, meshes: &[&GpuMesh], style: &Style) {
        let device = self.ctx.device();
        let target = &self.target;
        let TargetDesc { width, height, .. } = target.desc;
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
        gpu::sync::record(device, cmd, &[], &barriers);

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
        // SAFETY: recording; every handle below is owned by this renderer or by `meshes`, which
        // the caller keeps alive until `render` returns (it waits for the GPU).
        unsafe {
            device.cmd_begin_rendering(cmd, &rendering);
            device.cmd_set_viewport(cmd, 0, &[viewport]);
            device.cmd_set_scissor(cmd, 0, &[area]);
            device.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::GRAPHICS,
                self.pipeline_layout.raw,
                0,
                &[self.descriptor_set],
                &[],
            );
            device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, self.toon.raw);
            for mesh in meshes {
                device.cmd_bind_vertex_buffers(
                    cmd,
                    0,
                    &[mesh.surface.raw, mesh.colors.raw],
                    &[0, 0],
                );
                device.cmd_bind_index_buffer(cmd, mesh.indices.raw, 0, vk::IndexType::UINT32);
                device.cmd_draw_indexed(cmd, mesh.index_count, 1, 0, 0, 0);
            }
            if style.outline_width_px > 0.0 {
                device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, self.outline.raw);
                for mesh in meshes {
                    device.cmd_bind_vertex_buffers(cmd, 0, &[mesh.surface.raw], &[0]);
                    device.cmd_bind_index_buffer(cmd, mesh.indices.raw, 0, vk::IndexType::UINT32);
                    device.cmd_draw_indexed(cmd, mesh.index_count, 1, 0, 0, 0);
                }
            }
            device.cmd_end_rendering(cmd);
        }
    }
}

fn mesh_bindings() -> [vk::VertexInputBindingDescription; 2] {
    [
        vk::VertexInputBindingDescription {
            binding: 0,
            stride: std::mem::size_of::<SurfaceVertex>() as u32,
            input_rate: vk::VertexInputRate::VERTEX,
        },
        vk::VertexInputBindingDescription {
            binding: 1,
            stride: 4,
            input_rate: vk::VertexInputRate::VERTEX,
        },
    ]
}

fn mesh_attributes() -> [vk::VertexInputAttributeDescription; 3] {
    [
        vk::VertexInputAttributeDescription {
            location: 0,
            binding: 0,
            format: vk::Format::R32G32B32_SFLOAT,
            offset: 0,
        },
        vk::VertexInputAttributeDescription {
            location: 1,
            binding: 0,
            format: vk::Format::R32G32B32_SFLOAT,
            offset: 12,
        },
        vk::VertexInputAttributeDescription {
            location: 2,
            binding: 1,
            format: vk::Format::R8G8B8A8_UNORM,
            offset: 0,
        },
    ]
}

fn write_descriptors(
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
