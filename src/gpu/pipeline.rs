//! Shader modules, descriptor layouts and pools, pipeline layouts and pipelines.
//!
//! Ownership: each wrapper owns one Vulkan handle and an `Arc<Context>`, and destroys the
//! handle on `Drop`. Pipelines do not keep their shader modules alive (Vulkan does not need
//! them after creation). Descriptor sets belong to their pool and die with it.
//! All graphics pipelines use dynamic rendering (no render passes) and dynamic viewport and
//! scissor, so one pipeline serves any target size.

use std::ffi::CStr;
use std::sync::Arc;

use ash::vk;

use super::Context;
use crate::{Error, Result};

const ENTRY_POINT: &CStr = c"main";

/// A compiled SPIR-V shader module.
pub struct ShaderModule {
    pub raw: vk::ShaderModule,
    ctx: Arc<Context>,
}

impl ShaderModule {
    /// Decodes SPIR-V with `ash::util::read_spv` (which handles alignment and endianness).
    pub fn new(ctx: &Arc<Context>, name: &str, spirv: &[u8]) -> Result<Self> {
        let words = ash::util::read_spv(&mut std::io::Cursor::new(spirv))
            .map_err(|e| Error::Invalid(format!("shader {name}: invalid SPIR-V: {e}")))?;
        let info = vk::ShaderModuleCreateInfo::default().code(&words);
        // SAFETY: `words` is a complete SPIR-V module compiled by build.rs.
        let raw = unsafe { ctx.device.create_shader_module(&info, None) }
            .map_err(Error::vk("vkCreateShaderModule"))?;
        Ok(Self {
            raw,
            ctx: ctx.clone(),
        })
    }
}

impl Drop for ShaderModule {
    fn drop(&mut self) {
        // SAFETY: modules are only used during pipeline creation, which has finished.
        unsafe { self.ctx.device.destroy_shader_module(self.raw, None) };
    }
}

/// A descriptor set layout.
pub struct DescriptorSetLayout {
    pub raw: vk::DescriptorSetLayout,
    ctx: Arc<Context>,
}

impl DescriptorSetLayout {
    pub fn new(ctx: &Arc<Context>, bindings: &[vk::DescriptorSetLayoutBinding]) -> Result<Self> {
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(bindings);
        // SAFETY: a valid create info on a live device.
        let raw = unsafe { ctx.device.create_descriptor_set_layout(&info, None) }
            .map_err(Error::vk("vkCreateDescriptorSetLayout"))?;
        Ok(Self {
            raw,
            ctx: ctx.clone(),
        })
    }
}

impl Drop for DescriptorSetLayout {
    fn drop(&mut self) {
        // SAFETY: pipelines and sets created from the layout do not need it to stay alive.
        unsafe {
            self.ctx
                .device
                .destroy_descriptor_set_layout(self.raw, None)
        };
    }
}

/// A descriptor pool; its sets are freed with it.
pub struct DescriptorPool {
    pub raw: vk::DescriptorPool,
    ctx: Arc<Context>,
}

impl DescriptorPool {
    pub fn new(
        ctx: &Arc<Context>,
        max_sets: u32,
        sizes: &[vk::DescriptorPoolSize],
    ) -> Result<Self> {
        let info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(max_sets)
            .pool_sizes(sizes);
        // SAFETY: a valid create info on a live device.
        let raw = unsafe { ctx.device.create_descriptor_pool(&info, None) }
            .map_err(Error::vk("vkCreateDescriptorPool"))?;
        Ok(Self {
            raw,
            ctx: ctx.clone(),
        })
    }

    /// Allocates one set of `layout`.
    /// Frees every set allocated from the pool. No pending command buffer may use them.
    pub fn reset(&self) -> Result<()> {
        // SAFETY: the caller guarantees no set of this pool is in use by the GPU.
        unsafe {
            self.ctx
                .device
                .reset_descriptor_pool(self.raw, vk::DescriptorPoolResetFlags::empty())
        }
        .map_err(Error::vk("vkResetDescriptorPool"))
    }

    pub fn allocate(&self, layout: &DescriptorSetLayout) -> Result<vk::DescriptorSet> {
        let layouts = [layout.raw];
        let info = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(self.raw)
            .set_layouts(&layouts);
        // SAFETY: the pool and layout are live.
        let sets = unsafe { self.ctx.device.allocate_descriptor_sets(&info) }
            .map_err(Error::vk("vkAllocateDescriptorSets"))?;
        Ok(sets[0])
    }
}

/// The pool sizes that hold `sets` sets of each `(bindings, sets)` layout: every descriptor
/// type's count, summed, in order of first appearance.
#[must_use]
pub fn pool_sizes(
    layouts: &[(&[vk::DescriptorSetLayoutBinding<'_>], u32)],
) -> Vec<vk::DescriptorPoolSize> {
    let mut sizes: Vec<vk::DescriptorPoolSize> = Vec::new();
    for (bindings, sets) in layouts {
        for binding in *bindings {
            let count = binding.descriptor_count * sets;
            match sizes.iter_mut().find(|s| s.ty == binding.descriptor_type) {
                Some(size) => size.descriptor_count += count,
                None => sizes.push(vk::DescriptorPoolSize {
                    ty: binding.descriptor_type,
                    descriptor_count: count,
                }),
            }
        }
    }
    sizes
}

/// Points each `(binding, type, buffer)` of `set` at the whole buffer. The set must not be in
/// use by a pending command buffer (sets are written once, right after allocation).
pub fn write_buffer_descriptors(
    ctx: &Context,
    set: vk::DescriptorSet,
    bindings: &[(u32, vk::DescriptorType, &super::Buffer)],
) {
    let infos: Vec<[vk::DescriptorBufferInfo; 1]> = bindings
        .iter()
        .map(|(_, _, buffer)| {
            [vk::DescriptorBufferInfo {
                buffer: buffer.raw,
                offset: 0,
                range: vk::WHOLE_SIZE,
            }]
        })
        .collect();
    let writes: Vec<vk::WriteDescriptorSet> = bindings
        .iter()
        .zip(&infos)
        .map(|((binding, ty, _), info)| {
            vk::WriteDescriptorSet::default()
                .dst_set(set)
                .dst_binding(*binding)
                .descriptor_type(*ty)
                .buffer_info(info)
        })
        .collect();
    // SAFETY: the buffers and set are live and no pending command buffer uses the set (the
    // caller's contract); `infos` outlives the call.
    unsafe { ctx.device.update_descriptor_sets(&writes, &[]) };
}

impl Drop for DescriptorPool {
    fn drop(&mut self) {
        // SAFETY: owners drop the pool only after the GPU is done with its sets.
        unsafe { self.ctx.device.destroy_descriptor_pool(self.raw, None) };
    }
}

/// A pipeline layout.
pub struct PipelineLayout {
    pub raw: vk::PipelineLayout,
    ctx: Arc<Context>,
}

impl PipelineLayout {
    pub fn new(
        ctx: &Arc<Context>,
        set_layouts: &[&DescriptorSetLayout],
        push_constants: &[vk::PushConstantRange],
    ) -> Result<Self> {
        let raw_layouts: Vec<vk::DescriptorSetLayout> = set_layouts.iter().map(|l| l.raw).collect();
        let info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&raw_layouts)
            .push_constant_ranges(push_constants);
        // SAFETY: a valid create info on a live device.
        let raw = unsafe { ctx.device.create_pipeline_layout(&info, None) }
            .map_err(Error::vk("vkCreatePipelineLayout"))?;
        Ok(Self {
            raw,
            ctx: ctx.clone(),
        })
    }
}

impl Drop for PipelineLayout {
    fn drop(&mut self) {
        // SAFETY: owners drop layouts after the pipelines and command buffers using them.
        unsafe { self.ctx.device.destroy_pipeline_layout(self.raw, None) };
    }
}

/// Everything a graphics pipeline needs besides its shaders.
#[derive(Clone)]
pub struct GraphicsPipelineDesc<'a> {
    pub vertex_bindings: &'a [vk::VertexInputBindingDescription],
    pub vertex_attributes: &'a [vk::VertexInputAttributeDescription],
    pub topology: vk::PrimitiveTopology,
    pub polygon_mode: vk::PolygonMode,
    pub cull_mode: vk::CullModeFlags,
    /// Cull mode, depth-bias enable and depth bias are dynamic (Vulkan 1.3 core), set per draw;
    /// `cull_mode` and `depth_bias` are then ignored.
    pub dynamic_sidedness: bool,
    pub front_face: vk::FrontFace,
    pub depth_test: bool,
    pub depth_write: bool,
    pub depth_compare: vk::CompareOp,
    /// Constant depth bias (in depth units), e.g. to draw lines over surfaces.
    pub depth_bias: Option<(f32, f32)>,
    pub alpha_blend: bool,
    pub color_format: vk::Format,
    pub depth_format: vk::Format,
    pub samples: vk::SampleCountFlags,
    /// Specialisation constants of the vertex stage.
    pub vertex_specialization: Option<&'a vk::SpecializationInfo<'a>>,
    /// Discard primitives after the vertex stage (capture-only draws).
    pub rasterizer_discard: bool,
    /// A geometry stage between the vertex and fragment stages (the device must have enabled
    /// the `geometryShader` feature: [`crate::gpu::OptionalFeatures::geometry_shader`]).
    pub geometry: Option<&'a ShaderModule>,
}

/// A graphics or compute pipeline.
pub struct Pipeline {
    pub raw: vk::Pipeline,
    ctx: Arc<Context>,
}

impl Pipeline {
    /// Creates a graphics pipeline for dynamic rendering.
    pub fn graphics(
        ctx: &Arc<Context>,
        name: &str,
        vertex: &ShaderModule,
        fragment: &ShaderModule,
        layout: &PipelineLayout,
        desc: &GraphicsPipelineDesc,
    ) -> Result<Self> {
        let mut vertex_stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::VERTEX)
            .module(vertex.raw)
            .name(ENTRY_POINT);
        if let Some(specialization) = desc.vertex_specialization {
            vertex_stage = vertex_stage.specialization_info(specialization);
        }
        let mut stages = vec![vertex_stage];
        if let Some(geometry) = desc.geometry {
            stages.push(
                vk::PipelineShaderStageCreateInfo::default()
                    .stage(vk::ShaderStageFlags::GEOMETRY)
                    .module(geometry.raw)
                    .name(ENTRY_POINT),
            );
        }
        stages.push(
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::FRAGMENT)
                .module(fragment.raw)
                .name(ENTRY_POINT),
        );
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(desc.vertex_bindings)
            .vertex_attribute_descriptions(desc.vertex_attributes);
        let input_assembly =
            vk::PipelineInputAssemblyStateCreateInfo::default().topology(desc.topology);
        let viewport = vk::PipelineViewportStateCreateInfo::default()
            .viewport_count(1)
            .scissor_count(1);
        let mut rasterization = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(desc.polygon_mode)
            .cull_mode(desc.cull_mode)
            .front_face(desc.front_face)
            .rasterizer_discard_enable(desc.rasterizer_discard)
            .line_width(1.0);
        if let Some((constant, slope)) = desc.depth_bias {
            rasterization = rasterization
                .depth_bias_enable(true)
                .depth_bias_constant_factor(constant)
                .depth_bias_slope_factor(slope);
        }
        let multisample =
            vk::PipelineMultisampleStateCreateInfo::default().rasterization_samples(desc.samples);
        let depth_stencil = vk::PipelineDepthStencilStateCreateInfo::default()
            .depth_test_enable(desc.depth_test)
            .depth_write_enable(desc.depth_write)
            .depth_compare_op(desc.depth_compare);
        let blend_attachment = [if desc.alpha_blend {
            vk::PipelineColorBlendAttachmentState::default()
                .blend_enable(true)
                .src_color_blend_factor(vk::BlendFactor::SRC_ALPHA)
                .dst_color_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
                .color_blend_op(vk::BlendOp::ADD)
                .src_alpha_blend_factor(vk::BlendFactor::ONE)
                .dst_alpha_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
                .alpha_blend_op(vk::BlendOp::ADD)
                .color_write_mask(vk::ColorComponentFlags::RGBA)
        } else {
            vk::PipelineColorBlendAttachmentState::default()
                .color_write_mask(vk::ColorComponentFlags::RGBA)
        }];
        let color_blend =
            vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachment);
        let mut dynamic_states = vec![vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        if desc.dynamic_sidedness {
            dynamic_states.extend([
                vk::DynamicState::CULL_MODE,
                vk::DynamicState::DEPTH_BIAS_ENABLE,
                vk::DynamicState::DEPTH_BIAS,
            ]);
        }
        let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
        let color_formats = [desc.color_format];
        let mut rendering = vk::PipelineRenderingCreateInfo::default()
            .color_attachment_formats(&color_formats)
            .depth_attachment_format(desc.depth_format);
        let info = vk::GraphicsPipelineCreateInfo::default()
            .stages(&stages)
            .vertex_input_state(&vertex_input)
            .input_assembly_state(&input_assembly)
            .viewport_state(&viewport)
            .rasterization_state(&rasterization)
            .multisample_state(&multisample)
            .depth_stencil_state(&depth_stencil)
            .color_blend_state(&color_blend)
            .dynamic_state(&dynamic)
            .layout(layout.raw)
            .push_next(&mut rendering);
        // SAFETY: every pointer in `info` refers to locals that outlive the call.
        let result = unsafe {
            ctx.device
                .create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
        };
        let raw = match result {
            Ok(pipelines) => pipelines[0],
            Err((_, e)) => {
                log::error!("creating pipeline `{name}` failed");
                return Err(Error::vk("vkCreateGraphicsPipelines")(e));
            }
        };
        Ok(Self {
            raw,
            ctx: ctx.clone(),
        })
    }

    /// Creates a compute pipeline.
    pub fn compute(
        ctx: &Arc<Context>,
        name: &str,
        shader: &ShaderModule,
        layout: &PipelineLayout,
        specialization: Option<&vk::SpecializationInfo>,
    ) -> Result<Self> {
        let mut stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(shader.raw)
            .name(ENTRY_POINT);
        if let Some(specialization) = specialization {
            stage = stage.specialization_info(specialization);
        }
        let info = vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(layout.raw);
        // SAFETY: every pointer in `info` refers to locals that outlive the call.
        let result = unsafe {
            ctx.device
                .create_compute_pipelines(vk::PipelineCache::null(), &[info], None)
        };
        let raw = match result {
            Ok(pipelines) => pipelines[0],
            Err((_, e)) => {
                log::error!("creating compute pipeline `{name}` failed");
                return Err(Error::vk("vkCreateComputePipelines")(e));
            }
        };
        Ok(Self {
            raw,
            ctx: ctx.clone(),
        })
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        // SAFETY: owners drop pipelines after the GPU is done with command buffers using them.
        unsafe { self.ctx.device.destroy_pipeline(self.raw, None) };
    }
}

/// A sampler.
pub struct Sampler {
    pub raw: vk::Sampler,
    ctx: Arc<Context>,
}

impl Sampler {
    /// Nearest filtering, clamped to edge: the shade-table lookup.
    pub fn nearest_clamped(ctx: &Arc<Context>) -> Result<Self> {
        Self::new(
            ctx,
            vk::Filter::NEAREST,
            vk::SamplerAddressMode::CLAMP_TO_EDGE,
        )
    }

    /// Linear filtering, repeating in u and v (glTF's default sampler), one mip level.
    pub fn linear_repeat(ctx: &Arc<Context>) -> Result<Self> {
        Self::new(ctx, vk::Filter::LINEAR, vk::SamplerAddressMode::REPEAT)
    }

    fn new(
        ctx: &Arc<Context>,
        filter: vk::Filter,
        address: vk::SamplerAddressMode,
    ) -> Result<Self> {
        let info = vk::SamplerCreateInfo::default()
            .mag_filter(filter)
            .min_filter(filter)
            .mipmap_mode(vk::SamplerMipmapMode::NEAREST)
            .address_mode_u(address)
            .address_mode_v(address)
            .address_mode_w(address)
            .max_lod(0.0);
        // SAFETY: a valid create info on a live device.
        let raw = unsafe { ctx.device.create_sampler(&info, None) }
            .map_err(Error::vk("vkCreateSampler"))?;
        Ok(Self {
            raw,
            ctx: ctx.clone(),
        })
    }
}

impl Drop for Sampler {
    fn drop(&mut self) {
        // SAFETY: owners drop samplers after the GPU is done with descriptor sets using them.
        unsafe { self.ctx.device.destroy_sampler(self.raw, None) };
    }
}
