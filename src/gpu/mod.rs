//! The GPU layer: every Vulkan object crusher creates is owned here.
//!
//! Ownership: the [`Context`] (instance, device, queue, allocator) is shared by `Arc`. Every
//! other wrapper (`Buffer`, `Image`, `Pipeline`, `CommandRing`, ...) owns exactly one
//! handle (plus its memory) and a clone of that `Arc`, and destroys the handle in `Drop`. So
//! teardown is explicit and ordered: an owner drops its children in field order after waiting
//! for its fence, and the context goes last, destroying the allocator before the device.
//!
//! Synchronisation: work is recorded into a `CommandRing` and submitted to the single queue;
//! the CPU waits on the ring's fence before reusing anything the GPU touched. Barriers inside a
//! command buffer are built from the access table in `sync`.
//!
//! Failure: every Vulkan error becomes an [`crate::Error`] naming the call; [`fault`] can inject
//! an allocation failure or a device loss to test those paths without leaving work in flight.
//!
//! The render layer records commands with these objects; the domain modules never see Vulkan.

// The context and fault injection are the public face of this layer (a caller opens a
// device, reads what it is, and may inject faults); the wrappers below are the renderer's
// tools and stay inside the crate.
pub(crate) mod commands;
pub mod context;
pub mod device_info;
pub mod fault;
pub(crate) mod memory;
pub(crate) mod pipeline;
pub(crate) mod query;
#[cfg(feature = "view")]
pub(crate) mod swapchain;
pub(crate) mod sync;

pub(crate) use commands::CommandRing;
pub use context::{Context, ContextDesc, ValidationReport, loader_version};
pub use device_info::{DeviceInfo, Limits, OptionalFeatures};
pub use fault::{FaultPlan, FaultPoint};
pub(crate) use memory::{Buffer, BufferDesc, Image, ImageDesc};
pub(crate) use pipeline::{
    DescriptorPool, DescriptorSetLayout, GraphicsPipelineDesc, Pipeline, PipelineLayout, Sampler,
    ShaderModule, pool_sizes, write_buffer_descriptors,
};
pub(crate) use query::QueryPool;
pub(crate) use sync::Access;
