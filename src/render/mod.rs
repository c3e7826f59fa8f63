//! Rendering: the deformation passes (CPU, compute pre-pass, recomputed normals), the toon and
//! outline passes into a render target, capture of the deformed surface, and readback. A frame
//! is described in domain terms ([`Frame`], [`crate::view`], [`crate::overlay`]); this module
//! turns it into Vulkan work.
//!
//! - [`renderer`]: the [`Renderer`] and its frame loop (inputs, recording, submission, output);
//! - `deform_pass`: what a frame's deformation needs (`deform_pass::BlendPlan`) and its
//!   compute passes;
//! - `surface_pass`: the toon and outline passes, the overlay, the shade-table upload;
//! - [`gpu_mesh`] and [`deformable`]: static and deformable meshes on the GPU;
//! - [`target`]: where a frame draws ([`RenderTarget`]; the offscreen image and its readback);
//! - [`capture`]: the deformed surface the GPU drew, read back;
//! - `shader_interface`: what the shaders expect, named once (blend kinds, specialisation
//!   constants and their ids, attribute locations);
//! - `pipelines`, `shaders`, `uniforms`: pipeline variants, SPIR-V, GPU layouts.
//!
//! Ownership: a [`Renderer`] owns its target, layouts, pipeline cache, frame uniforms, shade
//! texture and command ring; its fields are declared so that the command ring drops first
//! (waiting for the last submission), then everything it used, then its `Arc<Context>`.
//! [`GpuMesh`] and [`DeformableMesh`] own their own buffers; keep them alive while drawn.
//!
//! Synchronisation: [`Renderer::render_frame`] waits for the previous frame's fence, then writes
//! the uniforms, palette and (for the CPU path) the deformed surface from the host, records one
//! command buffer (shade-table upload when it changed, deformation compute passes, both surface
//! passes, what the target records after them), submits it and waits. Barriers between the
//! passes come from the access table in `crate::gpu::sync`.

pub mod capture;
pub(crate) mod deform_pass;
pub mod deformable;
mod frame_set;
pub mod gpu_mesh;
pub(crate) mod pipelines;
pub mod renderer;
pub(crate) mod shader_interface;
pub(crate) mod shaders;
pub(crate) mod surface_pass;
pub mod target;
pub(crate) mod uniforms;

use std::time::Duration;

use crate::ffd::{DeformSettings, Palette};
use crate::mesh::SurfaceVertex;
use crate::overlay::Overlay;
pub use capture::{capture_deformed, capture_with};
pub use deformable::{BlendKey, DeformableMesh, MeshInstance, MeshLayouts};
pub use gpu_mesh::{ColorVertex, GpuMesh, color_stream};
pub use renderer::Renderer;
pub use target::{OffscreenTarget, RenderTarget, TargetDesc};

/// Whether a frame's image is read back to the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Readback {
    /// Copied into the readback buffer and returned.
    #[default]
    Image,
    /// Left in the colour image.
    Skip,
}

/// The deformable mesh of a frame and how to deform it.
pub struct DeformDraw<'a> {
    /// The mesh to deform.
    pub mesh: &'a mut DeformableMesh,
    /// The lattice's pose this frame: one palette per instance of the mesh, in its order.
    pub palettes: Vec<&'a Palette>,
    /// One skinning matrix per bone of a skinned mesh's skeleton (empty for a plain mesh).
    pub skinning: &'a [glam::DMat4],
    /// How it is deformed and drawn.
    pub settings: DeformSettings,
    /// Draw the rest surface undeformed instead (each instance placed): the pass-through
    /// baseline of profiles, drawn as the deformed meshes are.
    pub undeformed: bool,
}

/// What to draw in one frame.
#[derive(Default)]
pub struct Frame<'a> {
    /// The deformable meshes (a scene's objects, in its order), each with its own palette.
    pub deforms: Vec<DeformDraw<'a>>,
    /// Meshes drawn as they are.
    pub statics: &'a [&'a GpuMesh],
    /// Unlit lines, points and triangles drawn after the surfaces.
    pub overlay: Option<&'a Overlay>,
    /// Read the image back, or skip that (profiling the draw alone; the window, which copies
    /// the colour image itself); a skipped frame's returned image is empty.
    pub readback: Readback,
}

/// CPU time spent in each phase of a frame, and what the GPU counted.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameTimings {
    /// Palette, uniform and overlay writes.
    pub upload: Duration,
    /// The CPU deformation of the `cpu` mode, written into the mapped vertex buffer.
    pub cpu_deform: Duration,
    /// Recording the command buffer.
    pub record: Duration,
    /// The `vkQueueSubmit2` call itself.
    pub submit: Duration,
    /// Waiting on the fence: the GPU's (for lavapipe, the CPU threads') work.
    pub wait: Duration,
    /// Reading the image (and any captured surface) back.
    pub readback: Duration,
    /// Vertex-shader invocations of all surface passes (when profiling). One query brackets
    /// the whole rendering scope: lavapipe 22.3 crashes on statistics queries begun inside a
    /// dynamic-rendering instance.
    pub vertex_invocations: Option<u64>,
    /// Surface passes drawn (toon, plus outline when on).
    pub surface_passes: u32,
    /// Vertices of the meshes each surface pass draws (deformable, every instance, and
    /// static).
    pub surface_vertices: u64,
    /// Draws of deformable meshes in each surface pass: one per mesh, however many instances
    /// it has (one per instance while their colours differ).
    pub deform_draws: u32,
    /// Overlay vertices drawn (each invokes the vertex shader once: non-indexed).
    pub overlay_vertices: u64,
    /// GPU time of the compute passes and of the surface passes in ms, where the device's
    /// timestamps bracket work (not on lavapipe).
    pub gpu_ms: Option<[f64; 2]>,
}

/// What the device can measure for profiles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Profiling {
    /// Vertex-shader invocation counts (pipeline statistics).
    pub vertex_invocations: bool,
    /// GPU timestamps that bracket work (not on lavapipe).
    pub timestamps: bool,
}

/// What a frame produced.
pub struct FrameOutput {
    /// The image (empty when readback was skipped).
    pub image: image::RgbaImage,
    /// The deformed surfaces the GPU drew, when capture was asked for: every deformable
    /// mesh's in the frame's order (each mesh's instances in its order), one after another.
    pub captured: Option<Vec<SurfaceVertex>>,
    /// Where the frame's time went.
    pub timings: FrameTimings,
}
