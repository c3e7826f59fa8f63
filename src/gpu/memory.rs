//! Buffers and images with their memory, from gpu-allocator.
//!
//! Ownership: each [`Buffer`] and [`Image`] owns its Vulkan handle(s) and its allocation and
//! holds an `Arc<Context>`; `Drop` destroys the handle, then frees the memory. Callers must make
//! sure the GPU no longer uses a resource before dropping it (owners wait on their fence first).
//! Host-written buffers live in host-visible, coherent memory, so no flushes are needed.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};

use super::Context;
use crate::{Error, Result};

/// How to create a [`Buffer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BufferDesc {
    pub size: u64,
    pub usage: vk::BufferUsageFlags,
    pub location: MemoryLocation,
}

impl BufferDesc {
    /// A buffer the CPU writes and the GPU reads (vertex data, palettes, uniforms).
    #[must_use]
    pub fn new_cpu_to_gpu(size: u64, usage: vk::BufferUsageFlags) -> Self {
        Self {
            size,
            usage,
            location: MemoryLocation::CpuToGpu,
        }
    }

    /// A buffer the GPU writes and the CPU reads back.
    #[must_use]
    pub fn new_gpu_to_cpu(size: u64, usage: vk::BufferUsageFlags) -> Self {
        Self {
            size,
            usage,
            location: MemoryLocation::GpuToCpu,
        }
    }
}

/// A buffer and its memory.
pub struct Buffer {
    pub raw: vk::Buffer,
    pub desc: BufferDesc,
    allocation: Option<Allocation>,
    ctx: Arc<Context>,
}

impl Buffer {
    /// Creates a buffer; `name` labels it in allocator reports and errors.
    pub fn new(ctx: &Arc<Context>, name: &str, desc: BufferDesc) -> Result<Self> {
        if desc.size == 0 {
            return Err(Error::Invalid(format!("buffer `{name}` would be empty")));
        }
        let info = vk::BufferCreateInfo::default()
            .size(desc.size)
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: a valid create info on a live device.
        let raw = unsafe { ctx.device.create_buffer(&info, None) }
            .map_err(Error::vk("vkCreateBuffer"))?;
        // SAFETY: `raw` was just created on this device.
        let requirements = unsafe { ctx.device.get_buffer_memory_requirements(raw) };
        let allocation = ctx
            .allocate(&AllocationCreateDesc {
                name,
                requirements,
                location: desc.location,
                linear: true,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            })
            .map_err(|e| {
                // SAFETY: the buffer has no memory bound and is unused.
                unsafe { ctx.device.destroy_buffer(raw, None) };
                Error::Allocation {
                    what: format!("buffer `{name}` ({} bytes)", desc.size),
                    reason: e,
                }
            })?;
        let buffer = Self {
            raw,
            desc,
            allocation: Some(allocation),
            ctx: ctx.clone(),
        };
        let allocation = buffer
            .allocation
            .as_ref()
            // SAFETY: the memory handle is only bound to this buffer, never freed here; the
            // allocation outlives the binding because the buffer owns both.
            .map(|a| (unsafe { a.memory() }, a.offset()));
        if let Some((memory, offset)) = allocation {
            // SAFETY: the allocation satisfies the buffer's requirements; on failure `buffer`
            // drops, destroying the handle and freeing the memory.
            unsafe { ctx.device.bind_buffer_memory(raw, memory, offset) }
                .map_err(Error::vk("vkBindBufferMemory"))?;
        }
        Ok(buffer)
    }

    /// Creates a host-visible buffer holding `data`.
    pub fn with_data<T: bytemuck::Pod>(
        ctx: &Arc<Context>,
        name: &str,
        usage: vk::BufferUsageFlags,
        data: &[T],
    ) -> Result<Self> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        let mut buffer = Self::new(
            ctx,
            name,
            BufferDesc::new_cpu_to_gpu(bytes.len().max(4) as u64, usage),
        )?;
        buffer.write(0, bytes)?;
        Ok(buffer)
    }

    /// The mapped bytes of a host-visible buffer.
    pub fn mapped(&self) -> Result<&[u8]> {
        self.allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .map(|s| &s[..self.desc.size as usize])
            .ok_or_else(|| Error::Invalid("buffer is not host-visible".into()))
    }

    /// The mapped bytes of a host-visible buffer, writable.
    pub fn mapped_mut(&mut self) -> Result<&mut [u8]> {
        let size = self.desc.size as usize;
        self.allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .map(|s| &mut s[..size])
            .ok_or_else(|| Error::Invalid("buffer is not host-visible".into()))
    }

    /// Copies `bytes` into the buffer at `offset`.
    pub fn write(&mut self, offset: usize, bytes: &[u8]) -> Result<()> {
        let mapped = self.mapped_mut()?;
        let end = offset
            .checked_add(bytes.len())
            .filter(|&end| end <= mapped.len())
            .ok_or_else(|| Error::Invalid("write past the end of a buffer".into()))?;
        mapped[offset..end].copy_from_slice(bytes);
        Ok(())
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: owners make sure the GPU is done with the buffer before dropping it.
        unsafe { self.ctx.device.destroy_buffer(self.raw, None) };
        if let Some(allocation) = self.allocation.take()
            && let Err(e) = self.ctx.allocator().free(allocation)
        {
            log::error!("freeing a buffer's memory failed: {e}");
        }
    }
}

/// How to create an [`Image`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImageDesc {
    pub image_type: vk::ImageType,
    pub extent: vk::Extent3D,
    pub format: vk::Format,
    pub usage: vk::ImageUsageFlags,
    pub samples: vk::SampleCountFlags,
    pub aspect: vk::ImageAspectFlags,
}

impl ImageDesc {
    /// A 2-D single-mip image.
    #[must_use]
    pub fn new_2d(
        width: u32,
        height: u32,
        format: vk::Format,
        usage: vk::ImageUsageFlags,
        aspect: vk::ImageAspectFlags,
    ) -> Self {
        Self {
            image_type: vk::ImageType::TYPE_2D,
            extent: vk::Extent3D {
                width,
                height,
                depth: 1,
            },
            format,
            usage,
            samples: vk::SampleCountFlags::TYPE_1,
            aspect,
        }
    }

    /// A 1-D single-mip image (shade tables).
    #[must_use]
    pub fn new_1d(width: u32, format: vk::Format, usage: vk::ImageUsageFlags) -> Self {
        Self {
            image_type: vk::ImageType::TYPE_1D,
            extent: vk::Extent3D {
                width,
                height: 1,
                depth: 1,
            },
            format,
            usage,
            samples: vk::SampleCountFlags::TYPE_1,
            aspect: vk::ImageAspectFlags::COLOR,
        }
    }

    #[must_use]
    pub fn with_samples(mut self, samples: vk::SampleCountFlags) -> Self {
        self.samples = samples;
        self
    }

    fn view_type(&self) -> vk::ImageViewType {
        if self.image_type == vk::ImageType::TYPE_1D {
            vk::ImageViewType::TYPE_1D
        } else {
            vk::ImageViewType::TYPE_2D
        }
    }

    /// The subresource range of the whole image.
    pub fn full_range(&self) -> vk::ImageSubresourceRange {
        vk::ImageSubresourceRange {
            aspect_mask: self.aspect,
            base_mip_level: 0,
            level_count: 1,
            base_array_layer: 0,
            layer_count: 1,
        }
    }
}

/// A device-local image, its memory and one view of all of it.
pub struct Image {
    pub raw: vk::Image,
    pub view: vk::ImageView,
    pub desc: ImageDesc,
    allocation: Option<Allocation>,
    ctx: Arc<Context>,
}

impl Image {
    pub fn new(ctx: &Arc<Context>, name: &str, desc: ImageDesc) -> Result<Self> {
        let info = vk::ImageCreateInfo::default()
            .image_type(desc.image_type)
            .extent(desc.extent)
            .format(desc.format)
            .mip_levels(1)
            .array_layers(1)
            .samples(desc.samples)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: a valid create info on a live device.
        let raw =
            unsafe { ctx.device.create_image(&info, None) }.map_err(Error::vk("vkCreateImage"))?;
        // SAFETY: `raw` was just created on this device.
        let requirements = unsafe { ctx.device.get_image_memory_requirements(raw) };
        let allocation = ctx
            .allocate(&AllocationCreateDesc {
                name,
                requirements,
                location: MemoryLocation::GpuOnly,
                linear: false,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            })
            .map_err(|e| {
                // SAFETY: the image has no memory bound and is unused.
                unsafe { ctx.device.destroy_image(raw, None) };
                Error::Allocation {
                    what: format!(
                        "image `{name}` ({}x{})",
                        desc.extent.width, desc.extent.height
                    ),
                    reason: e,
                }
            })?;
        let mut image = Self {
            raw,
            view: vk::ImageView::null(),
            desc,
            allocation: Some(allocation),
            ctx: ctx.clone(),
        };
        if let Some(allocation) = image.allocation.as_ref() {
            // SAFETY: the allocation satisfies the image's requirements; on failure `image`
            // drops and cleans up.
            unsafe {
                ctx.device
                    .bind_image_memory(raw, allocation.memory(), allocation.offset())
            }
            .map_err(Error::vk("vkBindImageMemory"))?;
        }
        let view_info = vk::ImageViewCreateInfo::default()
            .image(raw)
            .view_type(desc.view_type())
            .format(desc.format)
            .subresource_range(desc.full_range());
        // SAFETY: the image is bound to memory and the view matches its type and format.
        image.view = unsafe { ctx.device.create_image_view(&view_info, None) }
            .map_err(Error::vk("vkCreateImageView"))?;
        Ok(image)
    }
}

impl Drop for Image {
    fn drop(&mut self) {
        // SAFETY: owners make sure the GPU is done with the image; destroying a null view is a
        // no-op.
        unsafe {
            self.ctx.device.destroy_image_view(self.view, None);
            self.ctx.device.destroy_image(self.raw, None);
        }
        if let Some(allocation) = self.allocation.take()
            && let Err(e) = self.ctx.allocator().free(allocation)
        {
            log::error!("freeing an image's memory failed: {e}");
        }
    }
}
