//! What the chosen device is and can do: its name, type and driver ([`DeviceInfo`]), the
//! limits crusher checks before relying on them ([`Limits`]) and the optional features it
//! enabled ([`OptionalFeatures`]). Filled in once when a [`super::Context`] picks the device;
//! read-only after.

use ash::vk;

/// The device limits crusher checks before relying on them.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// `maxImageDimension2D`.
    pub max_image_dimension_2d: u32,
    /// `maxUniformBufferRange`.
    pub max_uniform_buffer_range: u32,
    /// `maxStorageBufferRange`.
    pub max_storage_buffer_range: u32,
    /// `maxVertexInputAttributes`.
    pub max_vertex_input_attributes: u32,
    /// `maxComputeWorkGroupCount[0]`.
    pub max_compute_work_group_count_x: u32,
    /// `maxComputeWorkGroupCount[1]`.
    pub max_compute_work_group_count_y: u32,
    /// `maxComputeWorkGroupCount[2]`: the instances of one mesh (the pre-pass's third
    /// dimension).
    pub max_compute_work_group_count_z: u32,
    /// `optimalBufferCopyRowPitchAlignment`.
    pub optimal_buffer_copy_row_pitch_alignment: u64,
    /// `framebufferColorSampleCounts`.
    pub color_sample_counts: vk::SampleCountFlags,
    /// `framebufferDepthSampleCounts`.
    pub depth_sample_counts: vk::SampleCountFlags,
    /// `timestampPeriod`, in nanoseconds per tick.
    pub timestamp_period_ns: f32,
    /// `timestampComputeAndGraphics`.
    pub timestamp_compute_and_graphics: bool,
    /// `maxDrawIndexedIndexValue`.
    pub max_draw_indexed_index_value: u32,
}

/// Optional features, enabled when the device has them.
#[derive(Debug, Clone, Copy, Default)]
pub struct OptionalFeatures {
    /// Vertex-shader invocation counts for profiles.
    pub pipeline_statistics_query: bool,
    /// Storage writes from the vertex stage (capture).
    pub vertex_pipeline_stores_and_atomics: bool,
    /// Points wider than a pixel (the CVs).
    pub large_points: bool,
    /// Relaxed stage interfaces (the outline pass ignores the surface shader's outputs).
    pub maintenance4: bool,
    /// Geometry shaders (the silhouette edges of open meshes).
    pub geometry_shader: bool,
}

/// What the chosen device is.
#[derive(Debug, Clone)]
pub struct DeviceInfo {
    /// The device's name.
    pub name: String,
    /// Discrete, integrated, CPU, ...
    pub device_type: vk::PhysicalDeviceType,
    /// The Vulkan version it supports.
    pub api_version: u32,
    /// The driver's name.
    pub driver_name: String,
    /// The driver's version text.
    pub driver_info: String,
    /// The limits crusher checks.
    pub limits: Limits,
    /// The optional features it has (and crusher enabled).
    pub features: OptionalFeatures,
}

impl DeviceInfo {
    /// One line: name, type, API and driver.
    #[must_use]
    pub fn summary(&self) -> String {
        format!(
            "{} ({:?}, Vulkan {}.{}.{}, driver {} {})",
            self.name,
            self.device_type,
            vk::api_version_major(self.api_version),
            vk::api_version_minor(self.api_version),
            vk::api_version_patch(self.api_version),
            self.driver_name,
            self.driver_info
        )
    }
}
