//! Barriers written as access intents, from one table (synchronization2).
//!
//! Each [`Access`] names one way a resource is used and maps to the pipeline stage, access mask
//! and image layout that use implies. A barrier is "from this access to that one"; every
//! barrier in crusher is built here, so the whole synchronisation story is this table.

use ash::vk;

/// One way a resource is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Not used before (contents may be discarded).
    Nothing,
    /// Contents discarded, after whatever copy out of it came before in the queue (a colour
    /// image the window copies from, or the last frame's readback).
    Overwritten,
    ColorAttachmentWrite,
    DepthAttachmentReadWrite,
    TransferRead,
    TransferWrite,
    /// Sampled or read as a uniform/storage buffer by the fragment shader.
    FragmentShaderRead,
    /// Written by the vertex shader (GPU capture of deformed vertices).
    VertexShaderWrite,
    /// Read as vertex or index data by the input assembler.
    VertexInput,
    /// Read as a storage buffer by the vertex shader (instances drawn from the deformed
    /// surface).
    VertexShaderRead,
    ComputeShaderWrite,
    /// A swapchain image just acquired: the acquire semaphore's wait happens at the transfer
    /// stages, so the transition out of it chains after the wait.
    #[cfg_attr(not(feature = "view"), allow(dead_code, reason = "windows only"))]
    Acquired,
    /// Handed to the presentation engine (the signalled semaphore orders the present).
    #[cfg_attr(not(feature = "view"), allow(dead_code, reason = "windows only"))]
    Present,
    /// Read by the host after the GPU wrote it. (Host writes need no barrier: submitting
    /// makes them visible.)
    HostRead,
}

/// The stage, access mask and layout of an [`Access`].
#[derive(Debug, Clone, Copy)]
pub struct AccessInfo {
    pub stage: vk::PipelineStageFlags2,
    pub access: vk::AccessFlags2,
    pub layout: vk::ImageLayout,
}

impl Access {
    #[must_use]
    pub fn info(self) -> AccessInfo {
        use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
        let (stage, access, layout) = match self {
            Access::Nothing => (S::NONE, A::NONE, L::UNDEFINED),
            Access::Overwritten => (S::ALL_TRANSFER, A::NONE, L::UNDEFINED),
            Access::ColorAttachmentWrite => (
                S::COLOR_ATTACHMENT_OUTPUT,
                A::COLOR_ATTACHMENT_WRITE | A::COLOR_ATTACHMENT_READ,
                L::COLOR_ATTACHMENT_OPTIMAL,
            ),
            Access::DepthAttachmentReadWrite => (
                S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS,
                A::DEPTH_STENCIL_ATTACHMENT_READ | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
                L::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
            ),
            Access::TransferRead => (S::ALL_TRANSFER, A::TRANSFER_READ, L::TRANSFER_SRC_OPTIMAL),
            Access::TransferWrite => (S::ALL_TRANSFER, A::TRANSFER_WRITE, L::TRANSFER_DST_OPTIMAL),
            Access::FragmentShaderRead => (
                S::FRAGMENT_SHADER,
                A::SHADER_SAMPLED_READ | A::SHADER_STORAGE_READ | A::UNIFORM_READ,
                L::SHADER_READ_ONLY_OPTIMAL,
            ),
            Access::VertexShaderWrite => (S::VERTEX_SHADER, A::SHADER_STORAGE_WRITE, L::GENERAL),
            Access::VertexInput => (
                S::VERTEX_ATTRIBUTE_INPUT | S::INDEX_INPUT,
                A::VERTEX_ATTRIBUTE_READ | A::INDEX_READ,
                L::UNDEFINED,
            ),
            Access::VertexShaderRead => (S::VERTEX_SHADER, A::SHADER_STORAGE_READ, L::GENERAL),
            Access::ComputeShaderWrite => (
                S::COMPUTE_SHADER,
                A::SHADER_STORAGE_WRITE | A::SHADER_STORAGE_READ,
                L::GENERAL,
            ),
            Access::Acquired => (S::ALL_TRANSFER, A::NONE, L::UNDEFINED),
            Access::Present => (S::NONE, A::NONE, L::PRESENT_SRC_KHR),
            Access::HostRead => (S::HOST, A::HOST_READ, L::GENERAL),
        };
        AccessInfo {
            stage,
            access,
            layout,
        }
    }
}

/// An image layout transition and memory dependency from `from` to `to`.
pub fn image_barrier<'a>(
    image: vk::Image,
    range: vk::ImageSubresourceRange,
    from: Access,
    to: Access,
) -> vk::ImageMemoryBarrier2<'a> {
    let (src, dst) = (from.info(), to.info());
    vk::ImageMemoryBarrier2::default()
        .src_stage_mask(src.stage)
        .src_access_mask(src.access)
        .old_layout(src.layout)
        .dst_stage_mask(dst.stage)
        .dst_access_mask(dst.access)
        .new_layout(dst.layout)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .image(image)
        .subresource_range(range)
}

/// A global memory dependency from `from` to `to` (buffers).
pub fn memory_barrier<'a>(from: Access, to: Access) -> vk::MemoryBarrier2<'a> {
    let (src, dst) = (from.info(), to.info());
    vk::MemoryBarrier2::default()
        .src_stage_mask(src.stage)
        .src_access_mask(src.access)
        .dst_stage_mask(dst.stage)
        .dst_access_mask(dst.access)
}

/// Records `image_barriers` and `memory_barriers` in one `vkCmdPipelineBarrier2`.
pub fn record(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    memory_barriers: &[vk::MemoryBarrier2],
    image_barriers: &[vk::ImageMemoryBarrier2],
) {
    let dependency = vk::DependencyInfo::default()
        .memory_barriers(memory_barriers)
        .image_memory_barriers(image_barriers);
    // SAFETY: `cmd` is in the recording state (callers only record between begin and end).
    unsafe { device.cmd_pipeline_barrier2(cmd, &dependency) };
}
