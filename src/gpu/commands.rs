//! Command recording and submission: one pool, one primary command buffer, one fence.
//!
//! Ownership and synchronisation: a [`CommandRing`] is used by one thread. [`CommandRing::begin`]
//! waits for the previous submission's fence, so the buffer and every resource it referenced
//! are free again when recording starts; [`CommandRing::submit`] signals the fence and
//! [`CommandRing::wait`] blocks on it. Dropping the ring waits for the fence before destroying
//! the pool, so in-flight work never outlives it.

use std::sync::Arc;

use ash::vk;

use super::Context;
use crate::{Error, Result};

/// A reusable command buffer with its pool and completion fence.
pub struct CommandRing {
    pool: vk::CommandPool,
    cmd: vk::CommandBuffer,
    fence: vk::Fence,
    in_flight: bool,
    ctx: Arc<Context>,
}

impl CommandRing {
    pub fn new(ctx: &Arc<Context>) -> Result<Self> {
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(ctx.queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: a valid create info on a live device.
        let pool = unsafe { ctx.device.create_command_pool(&pool_info, None) }
            .map_err(Error::vk("vkCreateCommandPool"))?;
        let mut ring = Self {
            pool,
            cmd: vk::CommandBuffer::null(),
            fence: vk::Fence::null(),
            in_flight: false,
            ctx: ctx.clone(),
        };
        let allocate = vk::CommandBufferAllocateInfo::default()
            .command_pool(pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is live; on error `ring` drops and destroys it.
        ring.cmd = unsafe { ctx.device.allocate_command_buffers(&allocate) }
            .map_err(Error::vk("vkAllocateCommandBuffers"))?[0];
        // SAFETY: as above.
        ring.fence = unsafe {
            ctx.device
                .create_fence(&vk::FenceCreateInfo::default(), None)
        }
        .map_err(Error::vk("vkCreateFence"))?;
        Ok(ring)
    }

    /// Waits for the previous submission, then starts recording; returns the command buffer.
    pub fn begin(&mut self) -> Result<vk::CommandBuffer> {
        self.wait()?;
        let device = &self.ctx.device;
        // SAFETY: the fence wait above guarantees the buffer is not pending.
        unsafe {
            device
                .reset_command_buffer(self.cmd, vk::CommandBufferResetFlags::empty())
                .map_err(Error::vk("vkResetCommandBuffer"))?;
            device
                .begin_command_buffer(
                    self.cmd,
                    &vk::CommandBufferBeginInfo::default()
                        .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
                )
                .map_err(Error::vk("vkBeginCommandBuffer"))?;
        }
        Ok(self.cmd)
    }

    /// Ends recording and submits; the fence signals when the GPU is done.
    pub fn submit(&mut self) -> Result<()> {
        self.submit_with(&[], &[])
    }

    /// As [`CommandRing::submit`], waiting on `waits` before the work and signalling
    /// `signals` after it (a swapchain image's acquire and present semaphores).
    pub fn submit_with(
        &mut self,
        waits: &[vk::SemaphoreSubmitInfo<'_>],
        signals: &[vk::SemaphoreSubmitInfo<'_>],
    ) -> Result<()> {
        let device = &self.ctx.device;
        // SAFETY: the buffer is recording (begin was called).
        unsafe { device.end_command_buffer(self.cmd) }.map_err(Error::vk("vkEndCommandBuffer"))?;
        let buffers = [vk::CommandBufferSubmitInfo::default().command_buffer(self.cmd)];
        let submit = [vk::SubmitInfo2::default()
            .wait_semaphore_infos(waits)
            .command_buffer_infos(&buffers)
            .signal_semaphore_infos(signals)];
        // SAFETY: the fence is unsignalled (reset after the last wait) and the queue is locked.
        unsafe {
            device
                .reset_fences(&[self.fence])
                .map_err(Error::vk("vkResetFences"))?;
            // An injected device loss replaces the submission, so nothing is left queued.
            self.ctx
                .faults
                .submit()
                .map_err(Error::vk("vkQueueSubmit2"))?;
            let queue = self.ctx.queue();
            device
                .queue_submit2(*queue, &submit, self.fence)
                .map_err(Error::vk("vkQueueSubmit2"))?;
        }
        self.in_flight = true;
        Ok(())
    }

    /// Blocks until the last submission has finished (no-op when none is pending).
    pub fn wait(&mut self) -> Result<()> {
        if !self.in_flight {
            return Ok(());
        }
        // SAFETY: the fence belongs to this device and was submitted.
        unsafe {
            self.ctx
                .device
                .wait_for_fences(&[self.fence], true, u64::MAX)
        }
        .map_err(Error::vk("vkWaitForFences"))?;
        self.in_flight = false;
        // An injected device loss comes after the real wait: the GPU really is idle.
        self.ctx.faults.wait().map_err(Error::vk("vkWaitForFences"))
    }
}

impl Drop for CommandRing {
    fn drop(&mut self) {
        if self.wait().is_err() {
            // The device is lost; nothing can still be executing.
            log::warn!("waiting for the last submission failed while tearing down");
        }
        // SAFETY: nothing is pending; destroying the pool frees its command buffer. Null
        // handles (from a failed construction) are ignored by Vulkan.
        unsafe {
            self.ctx.device.destroy_fence(self.fence, None);
            self.ctx.device.destroy_command_pool(self.pool, None);
        }
    }
}
