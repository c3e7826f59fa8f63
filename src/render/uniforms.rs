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
    /// xy: target size in pixels; z: outline width in pixels.
    pub viewport: Vec4,
    /// rgb: outline colour.
    pub outline_color: Vec4,
}
const _: () = assert!(std::mem::size_of::<FrameUniforms>() == 2 * 64 + 3 * 16);

/// Binding 0 of the mesh: where each vertex is and which way it faces. The CPU deformers
/// write this layout straight into a mapped vertex buffer.
pub use crate::mesh::SurfaceVertex;
const _: () = assert!(std::mem::size_of::<SurfaceVertex>() == 24);

/// Binding 1 of the mesh: material colour as `R8G8B8A8_UNORM`. Quantising a colour to 8 bits
/// moves it by at most 0.5/255 per channel, below what the 8-bit target can show.
pub type ColorVertex = [u8; 4];

/// A colour in 0..=1 as `R8G8B8A8_UNORM` texel bytes (alpha 255).
pub fn color_to_unorm8(color: [f32; 3]) -> ColorVertex {
    let q = |c: f32| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
    [q(color[0]), q(color[1]), q(color[2]), 255]
}
