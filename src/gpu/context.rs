//! The Vulkan context: instance, validation messenger, physical and logical device, the one
//! queue, and the memory allocator.
//!
//! Ownership: a [`Context`] is shared through `Arc`; every GPU resource holds a clone, so the
//! context is torn down only after the last resource. Its `Drop` waits for the device to go
//! idle, checks the allocator for leaked allocations, then destroys in order: allocator,
//! device, debug messenger, instance. Validation and synchronisation-validation messages are
//! routed to the log and counted in [`ValidationReport`], which outlives the context so a test
//! can assert that teardown itself was clean.
//!
//! Synchronisation: one queue (graphics + compute + transfer) guarded by a mutex; crusher
//! submits from one thread at a time and waits on fences (see `commands`).

use std::ffi::{CStr, c_void};
use std::mem::ManuallyDrop;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};

use super::device_info::{DeviceInfo, Limits, OptionalFeatures};
use super::fault::{FaultInjector, FaultPlan};
use crate::{Error, Result};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// How to create a [`Context`].
#[derive(Debug, Clone, Default)]
pub struct ContextDesc {
    /// Enable the Khronos validation layer with synchronisation validation and a messenger.
    pub validation: bool,
    /// Pick the first device whose name contains this (case-insensitive).
    pub device_filter: Option<String>,
    /// A fault to inject, for testing error paths (see [`super::fault`]).
    pub fault: Option<FaultPlan>,
    /// Instance extensions a window's surface needs (`VK_KHR_surface` and the platform's);
    /// when not empty, the device must also offer `VK_KHR_swapchain`, which is enabled.
    pub window_extensions: Vec<&'static CStr>,
}

impl ContextDesc {
    /// Validation on when `validation` is set or `CRUSHER_VALIDATE=1` is in the environment;
    /// a fault injected when `CRUSHER_INJECT_FAULT` asks for one.
    pub fn from_env(validation: bool, device_filter: Option<String>) -> Result<Self> {
        let env = std::env::var("CRUSHER_VALIDATE").is_ok_and(|v| v == "1");
        Ok(Self {
            validation: validation || env,
            device_filter,
            fault: FaultPlan::from_env()?,
            window_extensions: Vec::new(),
        })
    }
}

/// Counts of validation messages and of leaks found at teardown.
#[derive(Debug, Default)]
pub struct ValidationReport {
    /// Validation errors seen.
    pub errors: AtomicUsize,
    /// Validation warnings seen.
    pub warnings: AtomicUsize,
    /// Allocations still live when the allocator was dropped.
    pub leaked_allocations: AtomicUsize,
}

impl ValidationReport {
    /// Total messages of warning severity or worse, plus leaks.
    pub fn problems(&self) -> usize {
        self.errors.load(Ordering::SeqCst)
            + self.warnings.load(Ordering::SeqCst)
            + self.leaked_allocations.load(Ordering::SeqCst)
    }
}

struct DebugMessenger {
    loader: ash::ext::debug_utils::Instance,
    raw: vk::DebugUtilsMessengerEXT,
}

/// The Vulkan instance, device, queue and allocator. See the module docs for teardown order.
pub struct Context {
    allocator: ManuallyDrop<Mutex<Allocator>>,
    pub(crate) device: ash::Device,
    queue: Mutex<vk::Queue>,
    pub(crate) queue_family: u32,
    pub(crate) physical_device: vk::PhysicalDevice,
    /// What the device is.
    pub info: DeviceInfo,
    debug: Option<DebugMessenger>,
    /// The messenger's user data points into this Arc, which outlives the messenger.
    report: Arc<ValidationReport>,
    pub(crate) faults: FaultInjector,
    pub(crate) instance: ash::Instance,
    #[cfg_attr(
        not(feature = "view"),
        allow(dead_code, reason = "a window's surface needs it")
    )]
    pub(crate) entry: ash::Entry,
}

/// The Vulkan loader's instance version as `MAJOR.MINOR.PATCH` (what `crusher --version`
/// reports), loading and unloading the loader; creates no instance.
pub fn loader_version() -> Result<String> {
    // SAFETY: loading the system Vulkan loader runs its initialisers; nothing else is loaded
    // concurrently (this runs before any command).
    let entry = unsafe { ash::Entry::load() }.map_err(|e| Error::NoLoader {
        reason: e.to_string(),
    })?;
    // SAFETY: a plain query on a loaded entry.
    let version = unsafe { entry.try_enumerate_instance_version() }
        .map_err(Error::vk("vkEnumerateInstanceVersion"))?
        .unwrap_or(vk::API_VERSION_1_0);
    Ok(format!(
        "{}.{}.{}",
        vk::api_version_major(version),
        vk::api_version_minor(version),
        vk::api_version_patch(version)
    ))
}

impl Context {
    /// Creates the instance and picks and opens a device.
    pub fn new(desc: &ContextDesc) -> Result<Arc<Self>> {
        // SAFETY: loading the system Vulkan loader runs its initialisers; nothing else is
        // loaded concurrently.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| Error::NoLoader {
            reason: e.to_string(),
        })?;
        // SAFETY: a plain query on a loaded entry.
        let instance_version = unsafe { entry.try_enumerate_instance_version() }
            .map_err(Error::vk("vkEnumerateInstanceVersion"))?
            .unwrap_or(vk::API_VERSION_1_0);
        if instance_version < vk::API_VERSION_1_3 {
            return Err(Error::NoDevice {
                rejected: vec![format!(
                    "the Vulkan loader is version {}.{}, crusher needs 1.3",
                    vk::api_version_major(instance_version),
                    vk::api_version_minor(instance_version)
                )],
            });
        }

        let mut layers = Vec::new();
        let mut extensions = Vec::new();
        if desc.validation {
            // SAFETY: a plain query on a loaded entry.
            let available = unsafe { entry.enumerate_instance_layer_properties() }
                .map_err(Error::vk("vkEnumerateInstanceLayerProperties"))?;
            let found = available
                .iter()
                .any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == VALIDATION_LAYER));
            if !found {
                return Err(Error::NoValidationLayer);
            }
            layers.push(VALIDATION_LAYER.as_ptr());
            extensions.push(ash::ext::debug_utils::NAME.as_ptr());
        }
        extensions.extend(desc.window_extensions.iter().map(|e| e.as_ptr()));
        let presents = !desc.window_extensions.is_empty();

        let report = Arc::new(ValidationReport::default());
        let application = vk::ApplicationInfo::default()
            .application_name(c"crusher")
            .engine_name(c"crusher")
            .api_version(vk::API_VERSION_1_3);
        let enabled_validation = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut validation_features =
            vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled_validation);
        let user_data = Arc::as_ptr(&report) as *mut c_void;
        let mut messenger_info = messenger_create_info(user_data);
        let mut instance_info = vk::InstanceCreateInfo::default()
            .application_info(&application)
            .enabled_layer_names(&layers)
            .enabled_extension_names(&extensions);
        if desc.validation {
            instance_info = instance_info
                .push_next(&mut validation_features)
                .push_next(&mut messenger_info);
        }
        // SAFETY: every pointer in `instance_info` refers to locals that outlive the call.
        let instance = unsafe { entry.create_instance(&instance_info, None) }.map_err(|e| {
            if e == vk::Result::ERROR_INCOMPATIBLE_DRIVER {
                // The loader found no installable client driver at all.
                Error::NoDevice {
                    rejected: Vec::new(),
                }
            } else {
                Error::vk("vkCreateInstance")(e)
            }
        })?;

        let debug = if desc.validation {
            let loader = ash::ext::debug_utils::Instance::new(&entry, &instance);
            let info = messenger_create_info(user_data);
            // SAFETY: the user data points into `report`, which the context holds until after
            // it destroys the messenger.
            match unsafe { loader.create_debug_utils_messenger(&info, None) } {
                Ok(raw) => Some(DebugMessenger { loader, raw }),
                Err(e) => {
                    // SAFETY: nothing else was created from this instance.
                    unsafe { instance.destroy_instance(None) };
                    return Err(Error::vk("vkCreateDebugUtilsMessengerEXT")(e));
                }
            }
        } else {
            None
        };

        // From here on, failures must tear down what exists: build a partial guard.
        let partial = PartialInstance {
            armed: true,
            instance,
            debug,
            entry,
        };
        let chosen = partial.choose_device(desc.device_filter.as_deref(), presents)?;
        partial.open(chosen, report, FaultInjector::new(desc.fault), presents)
    }

    /// The device-level function table.
    pub fn device(&self) -> &ash::Device {
        &self.device
    }

    /// Locks the memory allocator.
    pub(crate) fn allocator(&self) -> MutexGuard<'_, Allocator> {
        self.allocator
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Allocates memory, or says why not (an injected fault counts as the allocator's answer).
    pub(crate) fn allocate(
        &self,
        desc: &gpu_allocator::vulkan::AllocationCreateDesc<'_>,
    ) -> std::result::Result<gpu_allocator::vulkan::Allocation, String> {
        if let Some(reason) = self.faults.allocation() {
            return Err(reason);
        }
        self.allocator().allocate(desc).map_err(|e| e.to_string())
    }

    /// Locks the queue for a submission.
    pub(crate) fn queue(&self) -> MutexGuard<'_, vk::Queue> {
        self.queue
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Whether validation is on.
    pub fn validation_enabled(&self) -> bool {
        self.debug.is_some()
    }

    /// The message and leak counters; they stay readable after the context is gone.
    pub fn validation_report(&self) -> Arc<ValidationReport> {
        self.report.clone()
    }

    /// The optimal-tiling features of `format` on this device.
    pub fn format_features(&self, format: ash::vk::Format) -> vk::FormatFeatureFlags {
        // SAFETY: a plain query on the device's own physical device.
        unsafe {
            self.instance
                .get_physical_device_format_properties(self.physical_device, format)
        }
        .optimal_tiling_features
    }

    /// Waits until the device has finished all work.
    pub fn wait_idle(&self) -> Result<()> {
        let _queue = self.queue();
        // SAFETY: the queue lock keeps other submissions out while waiting.
        unsafe { self.device.device_wait_idle() }.map_err(Error::vk("vkDeviceWaitIdle"))
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        // SAFETY: every resource holds an Arc to this context, so none is alive now; waiting
        // makes sure the device has finished with them before the allocator frees memory.
        unsafe {
            let _ = self.device.device_wait_idle();
        }
        let leaks = self.allocator().generate_report().allocations.len();
        if leaks > 0 {
            log::error!("gpu-allocator reports {leaks} leaked allocation(s) at teardown");
            self.report
                .leaked_allocations
                .fetch_add(leaks, Ordering::SeqCst);
        }
        // SAFETY: the allocator is dropped exactly once, here, before the device it uses.
        unsafe { ManuallyDrop::drop(&mut self.allocator) };
        // SAFETY: the device is idle and all its children are gone; the messenger and instance
        // are destroyed after it, in that order.
        unsafe {
            self.device.destroy_device(None);
            if let Some(debug) = self.debug.take() {
                debug.loader.destroy_debug_utils_messenger(debug.raw, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}

/// An instance (with its messenger) before a device exists: destroys itself on failure.
struct PartialInstance {
    /// Whether dropping this destroys the instance (until a context takes it over).
    armed: bool,
    instance: ash::Instance,
    debug: Option<DebugMessenger>,
    entry: ash::Entry,
}

struct ChosenDevice {
    physical: vk::PhysicalDevice,
    queue_family: u32,
    info: DeviceInfo,
}

impl PartialInstance {
    fn choose_device(&self, filter: Option<&str>, presents: bool) -> Result<ChosenDevice> {
        // SAFETY: a plain query on a live instance.
        let physical_devices = unsafe { self.instance.enumerate_physical_devices() }
            .map_err(Error::vk("vkEnumeratePhysicalDevices"))?;
        let mut rejected = Vec::new();
        let mut candidates = Vec::new();
        for physical in physical_devices {
            match self.inspect(physical, filter, presents) {
                Ok(candidate) => candidates.push(candidate),
                Err(reason) => rejected.push(reason),
            }
        }
        // Prefer discrete, then integrated, then virtual, then CPU devices; keep enumeration
        // order within a kind so the choice is stable.
        candidates.sort_by_key(|c| device_type_rank(c.info.device_type));
        candidates
            .into_iter()
            .next()
            .ok_or(Error::NoDevice { rejected })
    }

    fn inspect(
        &self,
        physical: vk::PhysicalDevice,
        filter: Option<&str>,
        presents: bool,
    ) -> Result<ChosenDevice, String> {
        let mut driver = vk::PhysicalDeviceDriverProperties::default();
        let mut properties2 = vk::PhysicalDeviceProperties2::default().push_next(&mut driver);
        // SAFETY: `physical` came from this instance; the chained struct outlives the call.
        unsafe {
            self.instance
                .get_physical_device_properties2(physical, &mut properties2)
        };
        let properties = properties2.properties;
        let name = properties
            .device_name_as_c_str()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|_| "unnamed device".into());
        if let Some(filter) = filter
            && !name.to_lowercase().contains(&filter.to_lowercase())
        {
            return Err(format!(
                "{name}: name does not contain `{filter}` (--device)"
            ));
        }
        if properties.api_version < vk::API_VERSION_1_3 {
            return Err(format!(
                "{name}: supports Vulkan {}.{}, crusher needs 1.3",
                vk::api_version_major(properties.api_version),
                vk::api_version_minor(properties.api_version)
            ));
        }
        let mut features13 = vk::PhysicalDeviceVulkan13Features::default();
        let mut features2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut features13);
        // SAFETY: as above.
        unsafe {
            self.instance
                .get_physical_device_features2(physical, &mut features2)
        };
        let core = features2.features;
        if features13.dynamic_rendering == vk::FALSE {
            return Err(format!("{name}: lacks dynamicRendering"));
        }
        if features13.synchronization2 == vk::FALSE {
            return Err(format!("{name}: lacks synchronization2"));
        }
        if presents {
            // SAFETY: as above.
            let extensions = unsafe {
                self.instance
                    .enumerate_device_extension_properties(physical)
            }
            .unwrap_or_default();
            let swapchain = extensions
                .iter()
                .any(|e| e.extension_name_as_c_str() == Ok(ash::khr::swapchain::NAME));
            if !swapchain {
                return Err(format!(
                    "{name}: lacks VK_KHR_swapchain (needed for a window)"
                ));
            }
        }
        // SAFETY: as above.
        let families = unsafe {
            self.instance
                .get_physical_device_queue_family_properties(physical)
        };
        let wanted = vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE;
        let Some(queue_family) = families
            .iter()
            .position(|f| f.queue_flags.contains(wanted) && f.queue_count > 0)
        else {
            return Err(format!("{name}: no queue family with graphics and compute"));
        };
        let l = &properties.limits;
        let limits = Limits {
            max_image_dimension_2d: l.max_image_dimension2_d,
            max_uniform_buffer_range: l.max_uniform_buffer_range,
            max_storage_buffer_range: l.max_storage_buffer_range,
            max_vertex_input_attributes: l.max_vertex_input_attributes,
            max_compute_work_group_count_x: l.max_compute_work_group_count[0],
            max_compute_work_group_count_y: l.max_compute_work_group_count[1],
            max_compute_work_group_count_z: l.max_compute_work_group_count[2],
            optimal_buffer_copy_row_pitch_alignment: l.optimal_buffer_copy_row_pitch_alignment,
            color_sample_counts: l.framebuffer_color_sample_counts,
            depth_sample_counts: l.framebuffer_depth_sample_counts,
            timestamp_period_ns: l.timestamp_period,
            timestamp_compute_and_graphics: l.timestamp_compute_and_graphics == vk::TRUE,
            max_draw_indexed_index_value: l.max_draw_indexed_index_value,
        };
        let features = OptionalFeatures {
            pipeline_statistics_query: core.pipeline_statistics_query == vk::TRUE,
            vertex_pipeline_stores_and_atomics: core.vertex_pipeline_stores_and_atomics == vk::TRUE,
            large_points: core.large_points == vk::TRUE,
            maintenance4: features13.maintenance4 == vk::TRUE,
            geometry_shader: core.geometry_shader == vk::TRUE,
        };
        let c_string = |bytes: Result<&CStr, _>| {
            bytes
                .map(|s: &CStr| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        Ok(ChosenDevice {
            physical,
            queue_family: queue_family as u32,
            info: DeviceInfo {
                name,
                device_type: properties.device_type,
                api_version: properties.api_version,
                driver_name: c_string(driver.driver_name_as_c_str()),
                driver_info: c_string(driver.driver_info_as_c_str()),
                limits,
                features,
            },
        })
    }

    fn open(
        mut self,
        chosen: ChosenDevice,
        report: Arc<ValidationReport>,
        faults: FaultInjector,
        presents: bool,
    ) -> Result<Arc<Context>> {
        let priorities = [1.0f32];
        let queue_infos = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(chosen.queue_family)
            .queue_priorities(&priorities)];
        let optional = chosen.info.features;
        let core = vk::PhysicalDeviceFeatures::default()
            .pipeline_statistics_query(optional.pipeline_statistics_query)
            .vertex_pipeline_stores_and_atomics(optional.vertex_pipeline_stores_and_atomics)
            // Control vertices are drawn as points wider than one pixel.
            .large_points(optional.large_points)
            // Open meshes' silhouette edges are extruded by a geometry shader.
            .geometry_shader(optional.geometry_shader);
        let mut features13 = vk::PhysicalDeviceVulkan13Features::default()
            .dynamic_rendering(true)
            .synchronization2(true)
            // Relaxed stage interfaces: the outline pass ignores the surface shader's outputs.
            .maintenance4(optional.maintenance4);
        let mut features2 = vk::PhysicalDeviceFeatures2::default()
            .features(core)
            .push_next(&mut features13);
        let device_extensions = if presents {
            vec![ash::khr::swapchain::NAME.as_ptr()]
        } else {
            Vec::new()
        };
        let device_info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queue_infos)
            .enabled_extension_names(&device_extensions)
            .push_next(&mut features2);
        // SAFETY: all pointers refer to locals that outlive the call; the physical device came
        // from this instance and supports every feature enabled.
        let device = unsafe {
            self.instance
                .create_device(chosen.physical, &device_info, None)
        }
        .map_err(Error::vk("vkCreateDevice"))?;
        // SAFETY: the family was created with one queue.
        let queue = unsafe { device.get_device_queue(chosen.queue_family, 0) };
        // Leaks are counted in `Context::drop` instead of logged by the allocator.
        let mut debug_settings = gpu_allocator::AllocatorDebugSettings::default();
        debug_settings.log_leaks_on_shutdown = false;
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: self.instance.clone(),
            device: device.clone(),
            physical_device: chosen.physical,
            debug_settings,
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        });
        let allocator = match allocator {
            Ok(allocator) => allocator,
            Err(e) => {
                // SAFETY: nothing was created from the device.
                unsafe { device.destroy_device(None) };
                return Err(Error::Allocation {
                    what: "the allocator".into(),
                    reason: e.to_string(),
                });
            }
        };
        log::debug!("device: {}", chosen.info.summary());
        // The context owns the instance from here on: disarm the partial guard.
        let debug = self.debug.take();
        let instance = self.instance.clone();
        let entry = self.entry.clone();
        self.armed = false;
        Ok(Arc::new(Context {
            allocator: ManuallyDrop::new(Mutex::new(allocator)),
            device,
            queue: Mutex::new(queue),
            queue_family: chosen.queue_family,
            physical_device: chosen.physical,
            info: chosen.info,
            debug,
            report,
            faults,
            instance,
            entry,
        }))
    }
}

impl Drop for PartialInstance {
    fn drop(&mut self) {
        if !self.armed {
            return;
        }
        // SAFETY: no device exists; the messenger is destroyed before its instance.
        unsafe {
            if let Some(debug) = self.debug.take() {
                debug.loader.destroy_debug_utils_messenger(debug.raw, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}

fn device_type_rank(kind: vk::PhysicalDeviceType) -> u8 {
    match kind {
        vk::PhysicalDeviceType::DISCRETE_GPU => 0,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 3,
        _ => 4,
    }
}

fn messenger_create_info<'a>(user_data: *mut c_void) -> vk::DebugUtilsMessengerCreateInfoEXT<'a> {
    vk::DebugUtilsMessengerCreateInfoEXT::default()
        .message_severity(
            vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                | vk::DebugUtilsMessageSeverityFlagsEXT::INFO
                | vk::DebugUtilsMessageSeverityFlagsEXT::VERBOSE,
        )
        .message_type(
            vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
        )
        .pfn_user_callback(Some(debug_callback))
        .user_data(user_data)
}

/// Routes every layer message to the log and counts warnings and errors.
unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    kind: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user_data: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: the layer passes valid callback data for the duration of the call.
    let message = unsafe { data.as_ref() }
        .and_then(|d| unsafe { d.message_as_c_str() })
        .map(|m| m.to_string_lossy().into_owned())
        .unwrap_or_default();
    // SAFETY: `user_data` points into the context's `Arc<ValidationReport>`, alive until the
    // messenger is gone.
    let report = unsafe { (user_data as *const ValidationReport).as_ref() };
    let is_loader_chatter = kind == vk::DebugUtilsMessageTypeFlagsEXT::GENERAL;
    if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        log::error!("vulkan [{kind:?}]: {message}");
        if let Some(report) = report {
            report.errors.fetch_add(1, Ordering::SeqCst);
        }
    } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::WARNING) {
        log::warn!("vulkan [{kind:?}]: {message}");
        if let (Some(report), false) = (report, is_loader_chatter) {
            report.warnings.fetch_add(1, Ordering::SeqCst);
        }
    } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::INFO) {
        log::debug!("vulkan [{kind:?}]: {message}");
    } else {
        log::trace!("vulkan [{kind:?}]: {message}");
    }
    vk::FALSE
}
