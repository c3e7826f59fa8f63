//! Query pools: pipeline statistics (vertex-shader invocations) and timestamps.
//!
//! Ownership: a [`QueryPool`] owns its handle. Synchronisation: queries are reset in the
//! command buffer that uses them, before use, and their results are read only after that
//! command buffer's fence has signalled (the renderer waits for every frame), with the `WAIT`
//! flag as a guard.

use std::sync::Arc;

use ash::vk;

use super::Context;
use crate::{Error, Result};

/// A pool of queries of one type.
pub struct QueryPool {
    pub raw: vk::QueryPool,
    pub count: u32,
    ctx: Arc<Context>,
}

impl QueryPool {
    /// `count` pipeline-statistics queries counting vertex-shader invocations.
    pub fn vertex_invocations(ctx: &Arc<Context>, count: u32) -> Result<Self> {
        if !ctx.info.features.pipeline_statistics_query {
            return Err(Error::Limit(format!(
                "{} has no pipelineStatisticsQuery: vertex-shader invocations cannot be counted",
                ctx.info.name
            )));
        }
        Self::new(
            ctx,
            vk::QueryType::PIPELINE_STATISTICS,
            count,
            vk::QueryPipelineStatisticFlags::VERTEX_SHADER_INVOCATIONS,
        )
    }

    /// `count` timestamp queries.
    pub fn timestamps(ctx: &Arc<Context>, count: u32) -> Result<Self> {
        Self::new(
            ctx,
            vk::QueryType::TIMESTAMP,
            count,
            vk::QueryPipelineStatisticFlags::empty(),
        )
    }

    fn new(
        ctx: &Arc<Context>,
        kind: vk::QueryType,
        count: u32,
        statistics: vk::QueryPipelineStatisticFlags,
    ) -> Result<Self> {
        let info = vk::QueryPoolCreateInfo::default()
            .query_type(kind)
            .query_count(count)
            .pipeline_statistics(statistics);
        // SAFETY: a valid create info on a live device (the statistics feature was checked).
        let raw = unsafe { ctx.device.create_query_pool(&info, None) }
            .map_err(Error::vk("vkCreateQueryPool"))?;
        Ok(Self {
            raw,
            count,
            ctx: ctx.clone(),
        })
    }

    /// Records a reset of every query (outside any rendering scope).
    pub fn reset(&self, cmd: vk::CommandBuffer) {
        // SAFETY: recording, outside a render pass instance.
        unsafe {
            self.ctx
                .device
                .cmd_reset_query_pool(cmd, self.raw, 0, self.count)
        };
    }

    /// The 64-bit results, after the command buffer that wrote them has completed.
    pub fn results(&self) -> Result<Vec<u64>> {
        let mut data = vec![0u64; self.count as usize];
        // SAFETY: the pool is live; the caller waited for the submission that wrote it.
        unsafe {
            self.ctx.device.get_query_pool_results(
                self.raw,
                0,
                &mut data,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .map_err(Error::vk("vkGetQueryPoolResults"))?;
        Ok(data)
    }
}

impl Drop for QueryPool {
    fn drop(&mut self) {
        // SAFETY: owners drop pools after the GPU is done with command buffers using them.
        unsafe { self.ctx.device.destroy_query_pool(self.raw, None) };
    }
}
