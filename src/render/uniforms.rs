//! GPU layouts: `#[repr(C)]` + bytemuck mirrors of the GLSL blocks in `shaders/common.glsl`,
//! with compile-time size checks so the two cannot drift apart silently.

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec4};

/// `Frame` in `shaders/common.glsl` (std140).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct FrameUniforms {
    pub view: Mat4,
    pub proj: Mat4,
    /// xyz: unit direction towards the light in eye space.
    pub light_eye: Vec4,
    /// xy: target size in pixels; z: outline width in pixels; w: unused (the view mode is a
    /// specialisation constant: see [`crate::view::ViewMode`]).
    pub viewport: Vec4,
    /// rgb: outline colour.
    pub outline_color: Vec4,
}
const _: () = assert!(std::mem::size_of::<FrameUniforms>() == 2 * 64 + 3 * 16);

/// Binding 0 of the mesh: where each vertex is and which way it faces. The CPU deformers
/// write this layout straight into a mapped vertex buffer.
pub use crate::mesh::SurfaceVertex;
const _: () = assert!(std::mem::size_of::<SurfaceVertex>() == 24);

/// `LatticeBlock` in `shaders/deform.glsl` (std140).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct LatticeUniforms {
    /// World to (u, v, w).
    pub to_local: Mat4,
    /// Upper 3x3: derivatives by (u, v, w) to derivatives by world position.
    pub to_world_gradient: Mat4,
}
const _: () = assert!(std::mem::size_of::<LatticeUniforms>() == 128);

impl LatticeUniforms {
    #[must_use]
    pub fn new(lattice: &crate::ffd::Lattice) -> Self {
        use glam::{DMat3, DMat4};
        let rotation = lattice.axes();
        let inverse_extent = lattice.extent.recip();
        // uvw = (Rᵀ·x − min) / extent
        let to_local = DMat4::from_scale(inverse_extent)
            * DMat4::from_translation(-lattice.min)
            * DMat4::from_mat3(rotation.transpose());
        let gradient = rotation * DMat3::from_diagonal(inverse_extent);
        Self {
            to_local: to_local.as_mat4(),
            to_world_gradient: DMat4::from_mat3(gradient).as_mat4(),
        }
    }
}

/// One instance of a shared mesh (`Instance` in `shaders/deform.glsl`, std430): where it is
/// placed and its lattice's frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct InstanceRecord {
    /// The shared rest surface (the first instance's) to this instance's.
    pub to_instance: Mat4,
    /// This instance's lattice, as [`LatticeUniforms`].
    pub lattice: LatticeUniforms,
    /// x: the instance's first vertex in the deformed surface.
    pub first_vertex: [u32; 4],
}
const _: () = assert!(std::mem::size_of::<InstanceRecord>() == 3 * 64 + 16);

/// Push constants of the compute passes.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct ComputePush {
    pub vertex_count: u32,
}
