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

/// One vertex's colour stream (binding 1): its material colour (RGBA8) and where it samples
/// the base-colour texture. Alpha 0 marks a textured vertex (colour = texel × colour × shade);
/// 255 a plain one.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ColorVertex {
    /// The material colour; alpha 0 when textured.
    pub rgba: [u8; 4],
    /// The texture coordinate.
    pub uv: [f32; 2],
}

/// The colour stream of `mesh`: each vertex's material colour (or `colors[v]`, plain, when
/// given: heatmaps) and its texture coordinate.
#[must_use]
pub fn color_stream(mesh: &Mesh, colors: Option<&[[u8; 4]]>) -> Vec<ColorVertex> {
    let material_colors = mesh.vertex_colors();
    (0..mesh.vertex_count())
        .map(|v| {
            let texture = mesh.texture.as_deref();
            let uv = texture
                .and_then(|t| t.texcoords.get(v))
                .copied()
                .unwrap_or_default();
            let rgba = match colors {
                Some(colors) => colors.get(v).copied().unwrap_or([255; 4]),
                None => {
                    let mut rgba = rgba8(material_colors[v]);
                    let textured = texture.is_some_and(|t| {
                        t.textured
                            .get(mesh.vertex_materials[v] as usize)
                            .copied()
                            .unwrap_or(false)
                    });
                    if textured {
                        rgba[3] = 0;
                    }
                    rgba
                }
            };
            ColorVertex { rgba, uv }
        })
        .collect()
}

/// A static mesh's vertex and index buffers on the GPU.
pub struct GpuMesh {
    /// Positions and normals (binding 0).
    pub surface: Buffer,
    /// Vertex colours and texture coordinates (binding 1, [`ColorVertex`]).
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
        let colors = color_stream(mesh, None);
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
