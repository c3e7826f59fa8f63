//! A [`DeformableMesh`]'s colours per instance: shared while every instance's are the same,
//! each instance's own buffer while they differ (see `instances`).

use ash::vk;

use super::super::gpu_mesh::ColorVertex;
use super::DeformableMesh;
use crate::gpu::Buffer;
use crate::{Error, Result};

impl DeformableMesh {
    /// Replaces instance `instance`'s colour stream (heatmap views, or its mesh's own again;
    /// see [`super::super::gpu_mesh::color_stream`]). While every instance's are the same they
    /// share one buffer; the GPU must not be using them.
    pub fn set_colors(&mut self, instance: usize, colors: &[ColorVertex]) -> Result<()> {
        if colors.len() != self.vertex_count as usize {
            return Err(Error::Invalid(format!(
                "{} colours for {} vertices",
                colors.len(),
                self.vertex_count
            )));
        }
        let count = self.instance_count();
        if instance >= count {
            return Err(Error::Invalid(format!(
                "colours for instance {instance} of a mesh of {count}"
            )));
        }
        if count == 1 {
            return self.colors.write(0, bytemuck::cast_slice(colors));
        }
        let apart = &mut self.colors_apart;
        if apart.streams.is_empty() {
            let shared: Vec<ColorVertex> = bytemuck::pod_collect_to_vec(self.colors.mapped()?);
            apart.streams = vec![shared; count];
        }
        apart.streams[instance] = colors.to_vec();
        if apart.streams.iter().all(|s| *s == apart.streams[0]) {
            // The same again: one shared buffer, one draw.
            self.colors
                .write(0, bytemuck::cast_slice(&apart.streams[0]))?;
            apart.buffers.clear();
            return Ok(());
        }
        if apart.buffers.is_empty() {
            apart.buffers = apart
                .streams
                .iter()
                .map(|s| {
                    Buffer::with_data(
                        &self.ctx,
                        "instance colours",
                        vk::BufferUsageFlags::VERTEX_BUFFER,
                        s,
                    )
                })
                .collect::<Result<_>>()?;
        } else {
            apart.buffers[instance].write(0, bytemuck::cast_slice(colors))?;
        }
        Ok(())
    }

    /// How many draws each surface pass makes of this mesh: one, or one per instance while
    /// their colours differ.
    #[must_use]
    pub fn draws_per_pass(&self) -> u32 {
        match self.colors_apart.buffers.len() {
            0 => 1,
            n => n as u32,
        }
    }

    /// Each instance's colour buffer where their colours differ (each instance is then drawn
    /// alone); `None` while they share [`Self::colors`].
    #[must_use]
    pub fn colors_apart(&self) -> Option<Vec<vk::Buffer>> {
        let buffers = &self.colors_apart.buffers;
        (!buffers.is_empty()).then(|| buffers.iter().map(|b| b.raw).collect())
    }
}
