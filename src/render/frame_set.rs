//! Descriptor set 0, the frame's: the frame uniforms, the shade table and the model's
//! base-colour texture, with their upload staging. [`FRAME_SET`] describes its bindings once;
//! the layout, the pool's sizes and the writes all follow it.

use std::sync::Arc;

use ash::vk;

use super::uniforms::FrameUniforms;
use crate::Result;
use crate::gpu::{
    self, Buffer, BufferDesc, Context, DescriptorPool, DescriptorSetLayout, Image, ImageDesc,
    Sampler,
};
use crate::shade::{SHADE_TEXELS, ShadeTable};

/// What each binding of set 0 holds, in binding order (`shaders/common.glsl`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FrameBinding {
    /// `FrameBlock`: matrices, light, outline, view mode.
    Uniforms = 0,
    /// The 1-D shade table the toon pass samples.
    ShadeTable = 1,
    /// The model's base-colour texture.
    BaseColour = 2,
}

const FRAME_SET: [FrameBinding; 3] = [
    FrameBinding::Uniforms,
    FrameBinding::ShadeTable,
    FrameBinding::BaseColour,
];

impl FrameBinding {
    /// Its binding number: its place in [`FRAME_SET`].
    fn index(self) -> u32 {
        self as u32
    }

    fn descriptor_type(self) -> vk::DescriptorType {
        match self {
            FrameBinding::Uniforms => vk::DescriptorType::UNIFORM_BUFFER,
            FrameBinding::ShadeTable | FrameBinding::BaseColour => {
                vk::DescriptorType::COMBINED_IMAGE_SAMPLER
            }
        }
    }

    /// The stages that read it; `geometry`: the device has geometry shaders (the silhouette
    /// edges read the viewport and outline width).
    fn stages(self, geometry: bool) -> vk::ShaderStageFlags {
        match self {
            FrameBinding::Uniforms if geometry => {
                vk::ShaderStageFlags::VERTEX
                    | vk::ShaderStageFlags::GEOMETRY
                    | vk::ShaderStageFlags::FRAGMENT
                    | vk::ShaderStageFlags::COMPUTE
            }
            FrameBinding::Uniforms => {
                vk::ShaderStageFlags::VERTEX
                    | vk::ShaderStageFlags::FRAGMENT
                    | vk::ShaderStageFlags::COMPUTE
            }
            FrameBinding::ShadeTable | FrameBinding::BaseColour => vk::ShaderStageFlags::FRAGMENT,
        }
    }
}

/// Set 0's layout bindings; `geometry`: the device has geometry shaders.
#[must_use]
pub(super) fn frame_set_bindings(geometry: bool) -> Vec<vk::DescriptorSetLayoutBinding<'static>> {
    FRAME_SET
        .iter()
        .map(|&role| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(role.index())
                .descriptor_type(role.descriptor_type())
                .descriptor_count(1)
                .stage_flags(role.stages(geometry))
        })
        .collect()
}

/// Set 0: the frame uniforms, the shade table and the model's base-colour texture, with their
/// upload staging.
pub(super) struct FrameResources {
    pub set: vk::DescriptorSet,
    _pool: DescriptorPool,
    pub uniforms: Buffer,
    pub shade_staging: Buffer,
    pub shade_image: Image,
    sampler: Sampler,
    /// The table in `shade_image`, once uploaded.
    pub uploaded_shade: Option<ShadeTable>,
    pub base_staging: Buffer,
    pub base_image: Image,
    base_sampler: Sampler,
    /// Whether `base_image` holds `base_staging`'s texels yet.
    pub base_uploaded: bool,
}

/// The base-colour texture's image and staging buffer holding `rgba` (`width`×`height`).
fn base_texture(
    ctx: &Arc<Context>,
    width: u32,
    height: u32,
    rgba: &[u8],
) -> Result<(Image, Buffer)> {
    let image = Image::new(
        ctx,
        "base-colour texture",
        ImageDesc::new_2d(
            width,
            height,
            vk::Format::R8G8B8A8_UNORM,
            vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
            vk::ImageAspectFlags::COLOR,
        ),
    )?;
    let staging = Buffer::with_data(
        ctx,
        "base-colour texture staging",
        vk::BufferUsageFlags::TRANSFER_SRC,
        rgba,
    )?;
    Ok((image, staging))
}

impl FrameResources {
    pub(super) fn new(ctx: &Arc<Context>, layout: &DescriptorSetLayout) -> Result<Self> {
        // The pool counts descriptors by type; the stages that read them do not matter.
        let pool =
            DescriptorPool::new(ctx, 1, &gpu::pool_sizes(&[(&frame_set_bindings(false), 1)]))?;
        let set = pool.allocate(layout)?;
        let uniforms = Buffer::new(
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
        // No texture: one white texel.
        let (base_image, base_staging) = base_texture(ctx, 1, 1, &[255; 4])?;
        let base_sampler = Sampler::linear_repeat(ctx)?;
        let resources = Self {
            set,
            _pool: pool,
            uniforms,
            shade_staging,
            shade_image,
            sampler,
            uploaded_shade: None,
            base_staging,
            base_image,
            base_sampler,
            base_uploaded: false,
        };
        resources.write_descriptors(ctx);
        Ok(resources)
    }

    /// Replaces the base-colour texture with `rgba` (`width`×`height`, checked by the caller),
    /// uploaded with the next frame. The device must be idle: the set changes.
    pub(super) fn replace_base_texture(
        &mut self,
        ctx: &Arc<Context>,
        width: u32,
        height: u32,
        rgba: &[u8],
    ) -> Result<()> {
        let (image, staging) = base_texture(ctx, width, height, rgba)?;
        self.base_image = image;
        self.base_staging = staging;
        self.base_uploaded = false;
        self.write_descriptors(ctx);
        Ok(())
    }

    fn write_descriptors(&self, ctx: &Context) {
        write_frame_descriptors(
            ctx,
            self.set,
            &self.uniforms,
            (&self.shade_image, &self.sampler),
            (&self.base_image, &self.base_sampler),
        );
    }
}

fn write_frame_descriptors(
    ctx: &Context,
    set: vk::DescriptorSet,
    uniforms: &Buffer,
    (shade, sampler): (&Image, &Sampler),
    (base, base_sampler): (&Image, &Sampler),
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
    let base_info = [vk::DescriptorImageInfo {
        sampler: base_sampler.raw,
        image_view: base.view,
        image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
    }];
    let writes = FRAME_SET.map(|role| {
        let write = vk::WriteDescriptorSet::default()
            .dst_set(set)
            .dst_binding(role.index())
            .descriptor_type(role.descriptor_type());
        match role {
            FrameBinding::Uniforms => write.buffer_info(&buffer_info),
            FrameBinding::ShadeTable => write.image_info(&image_info),
            FrameBinding::BaseColour => write.image_info(&base_info),
        }
    });
    // SAFETY: the set is not in use by any pending command buffer (none exist yet, or the
    // caller waited for the device to go idle).
    unsafe { ctx.device().update_descriptor_sets(&writes, &[]) };
}

#[cfg(test)]
mod tests {
    use super::FRAME_SET;

    #[test]
    fn each_binding_number_is_its_place_in_the_set() {
        for (place, role) in FRAME_SET.iter().enumerate() {
            assert_eq!(role.index() as usize, place, "{role:?}");
        }
    }
}
