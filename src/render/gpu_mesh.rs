//! Static meshes on the GPU: vertex, colour and index buffers uploaded once (meteors, the
//! anvil, undeformed models), and the device-limit check every mesh upload shares.
//!
//! Ownership: a [`GpuMesh`] owns its buffers; it must outlive every frame that draws it.

use std::sync::Arc;

use ash::vk;

use crate::gpu::{self, Buffer, Context};
use crate::mesh::{Mesh, SurfaceVertex};
use crate::view::rgba8;
use crate::{Error, Result};

/// A static mesh's vertex and index buffers on the GPU.
pub struct GpuMesh {
    /// Positions and normals (binding 0).
    pub surface: Buffer,
    /// Vertex colours (binding 1).
    pub colors: Buffer,
    /// Triangle indices.
    pub indices: Buffer,
    /// The number of indices.
    pub index_count: u32,
    /// The number of vertices.
    pub vertex_count: u32,
    /// Drawn with both sides visible: the mesh is not closed (see [`Mesh::is_closed`]).
    pub two_sided: bool,
}

impl GpuMesh {
    /// Uploads the rest surface, colours and indices of `mesh`.
    pub fn upload(ctx: &Arc<Context>, mesh: &Mesh) -> Result<Self> {
        check_index_range(mesh, &ctx.info.limits)?;
        let surface = mesh.surface();
        let colors: Vec<[u8; 4]> = mesh.vertex_colors().into_iter().map(rgba8).collect();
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
            two_sided: !mesh.is_closed(),
        })
    }

    /// Rewrites the surface (moving objects). The GPU must not be using it.
    pub fn write_surface(&mut self, surface: &[SurfaceVertex]) -> Result<()> {
        if surface.len() != self.vertex_count as usize {
            return Err(Error::Invalid(format!(
                "{} vertices for a mesh of {}",
                surface.len(),
                self.vertex_count
            )));
        }
        self.surface.write(0, bytemuck::cast_slice(surface))
    }
}

/// Refuses a mesh whose vertex indices the device cannot draw (maxDrawIndexedIndexValue).
pub fn check_index_range(mesh: &Mesh, limits: &gpu::Limits) -> Result<()> {
    if mesh.vertex_count() as u64 > limits.max_draw_indexed_index_value as u64 {
        return Err(Error::Limit(format!(
            "{}: {} vertices exceed the device's maxDrawIndexedIndexValue of {}",
            mesh.name,
            mesh.vertex_count(),
            limits.max_draw_indexed_index_value
        )));
    }
    Ok(())
}
