//! Instance, physical-device choice, device, queue and allocator.

use super::validation::{ValidationCounters, ValidationReport, messenger_callback};
use super::{GpuError, GpuResult, vk_err};
use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use serde::Serialize;
use std::ffi::{CStr, c_char};
use std::mem::ManuallyDrop;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Device extensions asperity needs beyond Vulkan 1.3 core: none, so a host
/// engine has nothing extra to enable.
pub const REQUIRED_DEVICE_EXTENSIONS: &[&CStr] = &[];

/// How to create a context that asperity owns.
#[derive(Clone, Debug, Default)]
pub struct ContextDesc {
    /// Enable `VK_LAYER_KHRONOS_validation` and count its messages.
    pub validation: bool,
    /// Pick the first device whose name contains this (case-insensitive).
    /// Falls back to the `ASPERITY_ADAPTER` environment variable.
    pub adapter: Option<String>,
    /// The features to enable (`None`: every feature asperity can use,
    /// [`RequiredFeatures::ALL`]). [`RequiredFeatures::BASE`] is always
    /// enabled; a scene needing more is refused at prepare, by feature.
    pub features: Option<RequiredFeatures>,
    /// Instance extensions to enable besides asperity's own (a window's
    /// surface extensions, `ash_window::enumerate_required_extensions`).
    pub instance_extensions: Vec<&'static CStr>,
    /// Device extensions to enable besides [`REQUIRED_DEVICE_EXTENSIONS`]
    /// (`VK_KHR_swapchain` for a window).
    pub device_extensions: Vec<&'static CStr>,
}

/// Device features asperity can use. [`RequiredFeatures::BASE`] is needed
/// by every scene; the rest only by the scenes whose techniques or options
/// use them ([`crate::render::plan::Plan::required_features`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RequiredFeatures {
    /// `tessellationShader`: tessellation control/evaluation stages (the tessellation techniques).
    pub tessellation_shader: bool,
    /// `pipelineStatisticsQuery`: shader-invocation counters in the per-pass statistics.
    pub pipeline_statistics_query: bool,
    /// `fillModeNonSolid`: wireframe ([`crate::gpu::PolygonMode::Line`]) overlays.
    pub fill_mode_non_solid: bool,
    /// `samplerAnisotropy`: anisotropic hardware samplers (`SamplerDesc::anisotropy`).
    pub sampler_anisotropy: bool,
    /// `dynamicRendering` (Vulkan 1.3 core): rendering without render passes; the offscreen
    /// path and dynamic-rendering host targets need it, a render-pass host target does not.
    pub dynamic_rendering: bool,
    /// `synchronization2` (Vulkan 1.3 core): the barriers asperity records; always required.
    pub synchronization2: bool,
    /// Core in Vulkan 1.3 and always supported there; compute shaders compiled
    /// for Vulkan 1.3 (SPIR-V 1.6) declare their workgroup size with
    /// `LocalSizeId`, which needs it.
    pub maintenance4: bool,
}

impl RequiredFeatures {
    /// Every feature on: what asperity enables on a device it creates.
    pub const ALL: RequiredFeatures = RequiredFeatures {
        tessellation_shader: true,
        pipeline_statistics_query: true,
        fill_mode_non_solid: true,
        sampler_anisotropy: true,
        dynamic_rendering: true,
        synchronization2: true,
        maintenance4: true,
    };

    /// What every context needs: Vulkan 1.3's synchronization2 (the
    /// barriers of asperity's own uploads and precomputes) and maintenance4
    /// (its compute shaders). `dynamicRendering` is not among them: a host
    /// that records asperity into a `VkRenderPass` subpass may leave it off;
    /// the offscreen path and a dynamic-rendering host target need it, which
    /// the plan checks ([`crate::render::plan::Plan::feature_needs`]).
    pub const BASE: RequiredFeatures = RequiredFeatures {
        tessellation_shader: false,
        pipeline_statistics_query: false,
        fill_mode_non_solid: false,
        sampler_anisotropy: false,
        dynamic_rendering: false,
        synchronization2: true,
        maintenance4: true,
    };

    /// Every feature either set has.
    pub fn union(self, other: RequiredFeatures) -> RequiredFeatures {
        RequiredFeatures {
            tessellation_shader: self.tessellation_shader || other.tessellation_shader,
            pipeline_statistics_query: self.pipeline_statistics_query
                || other.pipeline_statistics_query,
            fill_mode_non_solid: self.fill_mode_non_solid || other.fill_mode_non_solid,
            sampler_anisotropy: self.sampler_anisotropy || other.sampler_anisotropy,
            dynamic_rendering: self.dynamic_rendering || other.dynamic_rendering,
            synchronization2: self.synchronization2 || other.synchronization2,
            maintenance4: self.maintenance4 || other.maintenance4,
        }
    }

    /// The Vulkan names of the features `wanted` has and this set lacks.
    pub fn lacks(&self, wanted: RequiredFeatures) -> Vec<String> {
        self.named()
            .iter()
            .zip(wanted.named())
            .filter(|((_, have), (_, want))| *want && !have)
            .map(|((n, _), _)| n.to_string())
            .collect()
    }

    fn named(&self) -> [(&'static str, bool); 7] {
        [
            ("tessellationShader", self.tessellation_shader),
            ("pipelineStatisticsQuery", self.pipeline_statistics_query),
            ("fillModeNonSolid", self.fill_mode_non_solid),
            ("samplerAnisotropy", self.sampler_anisotropy),
            ("dynamicRendering", self.dynamic_rendering),
            ("synchronization2", self.synchronization2),
            ("maintenance4", self.maintenance4),
        ]
    }

    /// Names of the required features this set lacks.
    pub fn missing(&self) -> Vec<String> {
        self.named()
            .iter()
            .filter(|(_, on)| !on)
            .map(|(n, _)| n.to_string())
            .collect()
    }
}

/// What was chosen, why, and the limits that matter to rough-surface work.
#[derive(Clone, Debug, Serialize)]
pub struct AdapterInfo {
    /// The device name as the driver reports it (`deviceName`).
    pub name: String,
    /// "discrete GPU", "integrated GPU", "virtual GPU", "CPU" or "other".
    pub device_type: String,
    /// The driver's name (`VkPhysicalDeviceDriverProperties::driverName`).
    pub driver_name: String,
    /// The driver's version string (`driverInfo`).
    pub driver_info: String,
    /// The device's Vulkan API version, `major.minor.patch`.
    pub api_version: String,
    /// What a `VkPipelineCache`'s data must carry in its header to be this
    /// device's, and what names its file on disk
    /// ([`crate::gpu::DevicePipelineCache`]).
    pub cache_identity: CacheIdentity,
    /// Whether the driver is Mesa's lavapipe (llvmpipe), the CPU rasteriser: timings there are not
    /// GPU timings.
    pub is_lavapipe: bool,
    /// Why this device was picked (adapter filter, only usable device, or preference order), or
    /// "handed in by the host engine".
    pub chosen_because: String,
    /// Every device the loader listed, with the verdict on it.
    pub candidates: Vec<String>,
    /// The features enabled on the device (asperity's own: those requested; external: what the host
    /// says it enabled).
    pub features: RequiredFeatures,
    /// Whether the device supports `shaderFloat64` (reported only, never required).
    pub shader_float64: bool,
    /// `maxTessellationGenerationLevel`: the largest tessellation factor the device accepts.
    pub max_tessellation_generation_level: u32,
    /// `maxTessellationPatchSize`: the most control points per patch.
    pub max_tessellation_patch_size: u32,
    /// `maxPushConstantsSize` in bytes (at least 128).
    pub max_push_constants_size: u32,
    /// `maxImageDimension2D`: the largest side of a 2D image, in texels.
    pub max_image_dimension_2d: u32,
    /// `maxMemoryAllocationSize` (Vulkan 1.1): the largest single allocation, in bytes.
    pub max_memory_allocation_size: u64,
    /// The largest device-local memory heap, in bytes.
    pub device_local_heap_bytes: u64,
    /// `timestampPeriod`: nanoseconds per timestamp tick.
    pub timestamp_period_ns: f32,
    /// Valid bits of a timestamp on the device's queue family: 0 means no timestamps (possible
    /// only on an external device; asperity picks a family with them).
    pub timestamp_valid_bits: u32,
    /// `timestampComputeAndGraphics`: timestamps are supported on all graphics and compute queues.
    pub timestamp_compute_and_graphics: bool,
    /// Whether the validation layer is on and its messages are counted.
    pub validation: bool,
    /// Whether asperity created (and will destroy) the instance and device; false for an
    /// [`ExternalDevice`].
    pub owns_device: bool,
}

/// The device's identity as pipeline caches see it: the fields of
/// `VkPhysicalDeviceProperties` a `VkPipelineCacheHeaderVersionOne` holds,
/// and the driver's id and version, which key the cache file.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct CacheIdentity {
    /// `vendorID`.
    pub vendor_id: u32,
    /// `deviceID`.
    pub device_id: u32,
    /// `pipelineCacheUUID`, as 32 hex digits.
    pub pipeline_cache_uuid: String,
    /// `driverVersion` (its encoding is the vendor's).
    pub driver_version: u32,
    /// `VkPhysicalDeviceDriverProperties::driverID` (e.g. 13, `MESA_LLVMPIPE`).
    pub driver_id: i32,
    #[serde(skip)]
    pub(crate) uuid: [u8; vk::UUID_SIZE],
}

/// A device created by someone else (a host engine), handed to asperity.
pub struct ExternalDevice {
    /// The host's loaded Vulkan entry points.
    pub entry: ash::Entry,
    /// The host's instance (created for Vulkan 1.3 or later).
    pub instance: ash::Instance,
    /// The `VkApplicationInfo::apiVersion` the host created its instance
    /// with (`vk::API_VERSION_1_3` or later): asperity's shaders are SPIR-V
    /// 1.6 and it calls Vulkan 1.3 commands, so an older one is refused.
    pub api_version: u32,
    /// The physical device the host's device was created on.
    pub physical_device: vk::PhysicalDevice,
    /// The host's logical device (Vulkan 1.3, `enabled_features` enabled); it must outlive the
    /// context and every resource made from it.
    pub device: ash::Device,
    /// The queue family of `queue`; asperity records graphics and compute work for it, and
    /// times it only if the family has timestamp bits.
    pub queue_family_index: u32,
    /// The queue asperity submits its own uploads and work on; the host must not use it from
    /// another thread while asperity submits.
    pub queue: vk::Queue,
    /// What the host enabled at device creation (asperity checks, never
    /// assumes): [`RequiredFeatures::BASE`] at least; a scene needing a
    /// feature the host did not enable is refused at prepare.
    pub enabled_features: RequiredFeatures,
    /// The host's allocator for this device, shared: asperity's buffers
    /// and images come from it. `None`: asperity makes its own.
    pub allocator: Option<Arc<Mutex<Allocator>>>,
}

pub(crate) struct DeviceShared {
    pub(crate) _entry: ash::Entry,
    pub(crate) instance: ash::Instance,
    pub(crate) physical: vk::PhysicalDevice,
    pub(crate) device: ash::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) queue_family: u32,
    /// Asperity's own, or the host's ([`ExternalDevice::allocator`]).
    pub(crate) allocator: ManuallyDrop<Arc<Mutex<Allocator>>>,
    pub(crate) command_pool: Mutex<vk::CommandPool>,
    pub(crate) queue_lock: Mutex<()>,
    /// Memory allocations asperity has asked its allocator for so far.
    pub(crate) allocations_made: std::sync::atomic::AtomicU64,
    /// Submissions so far through [`Context::submit_and_wait`] (1-based count).
    submissions: std::sync::atomic::AtomicU64,
    /// The injected fault: fail this submission (1-based) as a lost device.
    fault_at: Mutex<Option<u64>>,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    counters: Arc<ValidationCounters>,
    owns_instance: bool,
    owns_device: bool,
    pub(crate) info: AdapterInfo,
}

impl Drop for DeviceShared {
    fn drop(&mut self) {
        // SAFETY: every resource holding this record is gone (they hold Arcs).
        // On asperity's own device nothing created here is in use once the
        // device is idle; on a host's device asperity only submits
        // synchronously (its fences have signalled), and the host's frames
        // that recorded asperity's draws have completed by the contract of
        // `crate::render::host`, so it never waits on the host's device.
        unsafe {
            if self.owns_device {
                let _ = self.device.device_wait_idle();
            }
            if let Ok(pool) = self.command_pool.lock() {
                self.device.destroy_command_pool(*pool, None);
            }
            ManuallyDrop::drop(&mut self.allocator);
            if self.owns_device {
                self.device.destroy_device(None);
            }
            if let Some((loader, messenger)) = self.debug.take() {
                loader.destroy_debug_utils_messenger(messenger, None);
            }
            if self.owns_instance {
                self.instance.destroy_instance(None);
            }
        }
    }
}

/// The handle every asperity call takes. Clone it freely.
#[derive(Clone)]
pub struct Context {
    pub(crate) shared: Arc<DeviceShared>,
}

/// A handle that outlives the context and reads its validation counters, so
/// a test can check what the layer said during device destruction.
#[derive(Clone)]
pub struct ValidationHandle(Arc<ValidationCounters>);

impl ValidationHandle {
    pub fn report(&self) -> ValidationReport {
        self.0.report()
    }
}

struct Candidate {
    physical: vk::PhysicalDevice,
    name: String,
    device_type: vk::PhysicalDeviceType,
    props: vk::PhysicalDeviceProperties,
    features: RequiredFeatures,
    float64: bool,
    queue_family: Option<u32>,
    api_ok: bool,
}

fn device_type_name(t: vk::PhysicalDeviceType) -> &'static str {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => "discrete GPU",
        vk::PhysicalDeviceType::INTEGRATED_GPU => "integrated GPU",
        vk::PhysicalDeviceType::VIRTUAL_GPU => "virtual GPU",
        vk::PhysicalDeviceType::CPU => "CPU",
        _ => "other",
    }
}

/// Lower is preferred: real GPUs before lavapipe.
fn type_rank(t: vk::PhysicalDeviceType) -> u32 {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => 0,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 3,
        _ => 4,
    }
}

fn cstr_field(chars: &[c_char]) -> String {
    // SAFETY: Vulkan guarantees these fixed arrays are NUL-terminated.
    unsafe { CStr::from_ptr(chars.as_ptr()) }
        .to_string_lossy()
        .into_owned()
}

fn version_string(v: u32) -> String {
    format!(
        "{}.{}.{}",
        vk::api_version_major(v),
        vk::api_version_minor(v),
        vk::api_version_patch(v)
    )
}

/// # Safety
/// `physical` must belong to `instance`.
unsafe fn query_features(
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
) -> (RequiredFeatures, bool) {
    let mut f13 = vk::PhysicalDeviceVulkan13Features::default();
    let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut f13);
    unsafe { instance.get_physical_device_features2(physical, &mut f2) };
    let core = f2.features;
    (
        RequiredFeatures {
            tessellation_shader: core.tessellation_shader == vk::TRUE,
            pipeline_statistics_query: core.pipeline_statistics_query == vk::TRUE,
            fill_mode_non_solid: core.fill_mode_non_solid == vk::TRUE,
            sampler_anisotropy: core.sampler_anisotropy == vk::TRUE,
            dynamic_rendering: f13.dynamic_rendering == vk::TRUE,
            synchronization2: f13.synchronization2 == vk::TRUE,
            maintenance4: f13.maintenance4 == vk::TRUE,
        },
        core.shader_float64 == vk::TRUE,
    )
}

/// # Safety
/// `physical` must belong to `instance`.
unsafe fn describe(instance: &ash::Instance, physical: vk::PhysicalDevice) -> Candidate {
    let props = unsafe { instance.get_physical_device_properties(physical) };
    let (features, float64) = unsafe { query_features(instance, physical) };
    let families = unsafe { instance.get_physical_device_queue_family_properties(physical) };
    let queue_family = families
        .iter()
        .position(|f| {
            f.queue_flags
                .contains(vk::QueueFlags::GRAPHICS | vk::QueueFlags::COMPUTE)
                && f.timestamp_valid_bits > 0
        })
        .map(|i| i as u32);
    Candidate {
        physical,
        name: cstr_field(&props.device_name),
        device_type: props.device_type,
        props,
        features,
        float64,
        queue_family,
        api_ok: props.api_version >= vk::API_VERSION_1_3,
    }
}

/// # Safety
/// `physical` must belong to `instance`; `queue_family` must be valid for it.
#[allow(clippy::too_many_arguments)]
unsafe fn adapter_info(
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
    queue_family: u32,
    features: RequiredFeatures,
    chosen_because: String,
    candidates: Vec<String>,
    validation: bool,
    owns_device: bool,
) -> AdapterInfo {
    let c = unsafe { describe(instance, physical) };
    let mut driver = vk::PhysicalDeviceDriverProperties::default();
    let mut maintenance3 = vk::PhysicalDeviceMaintenance3Properties::default();
    let mut p2 = vk::PhysicalDeviceProperties2::default()
        .push_next(&mut driver)
        .push_next(&mut maintenance3);
    unsafe { instance.get_physical_device_properties2(physical, &mut p2) };
    let memory = unsafe { instance.get_physical_device_memory_properties(physical) };
    let device_local_heap_bytes = memory
        .memory_heaps_as_slice()
        .iter()
        .filter(|h| h.flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL))
        .map(|h| h.size)
        .max()
        .unwrap_or(0);
    let families = unsafe { instance.get_physical_device_queue_family_properties(physical) };
    let limits = c.props.limits;
    AdapterInfo {
        is_lavapipe: driver.driver_id == vk::DriverId::MESA_LLVMPIPE,
        driver_name: cstr_field(&driver.driver_name),
        driver_info: cstr_field(&driver.driver_info),
        name: c.name,
        device_type: device_type_name(c.device_type).to_string(),
        api_version: version_string(c.props.api_version),
        cache_identity: CacheIdentity {
            vendor_id: c.props.vendor_id,
            device_id: c.props.device_id,
            pipeline_cache_uuid: c
                .props
                .pipeline_cache_uuid
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect(),
            driver_version: c.props.driver_version,
            driver_id: driver.driver_id.as_raw(),
            uuid: c.props.pipeline_cache_uuid,
        },
        chosen_because,
        candidates,
        features,
        shader_float64: c.float64,
        max_tessellation_generation_level: limits.max_tessellation_generation_level,
        max_tessellation_patch_size: limits.max_tessellation_patch_size,
        max_push_constants_size: limits.max_push_constants_size,
        max_image_dimension_2d: limits.max_image_dimension2_d,
        max_memory_allocation_size: maintenance3.max_memory_allocation_size,
        device_local_heap_bytes,
        timestamp_period_ns: limits.timestamp_period,
        timestamp_valid_bits: families
            .get(queue_family as usize)
            .map_or(0, |f| f.timestamp_valid_bits),
        timestamp_compute_and_graphics: limits.timestamp_compute_and_graphics == vk::TRUE,
        validation,
        owns_device,
    }
}

impl Context {
    /// Creates an instance and device owned by asperity.
    pub fn new(desc: &ContextDesc) -> GpuResult<Context> {
        fault_from_env()?;
        // SAFETY: loading the system Vulkan loader; failure is reported.
        let entry = unsafe { ash::Entry::load()? };
        let counters = Arc::new(ValidationCounters::default());

        let mut layers: Vec<*const c_char> = Vec::new();
        let mut extensions: Vec<*const c_char> = Vec::new();
        if desc.validation {
            // SAFETY: plain enumeration calls on a loaded entry.
            let available = unsafe { entry.enumerate_instance_layer_properties() }
                .map_err(vk_err("vkEnumerateInstanceLayerProperties"))?;
            let has = available
                .iter()
                .any(|l| l.layer_name_as_c_str().ok() == Some(VALIDATION_LAYER));
            if !has {
                return Err(GpuError::ValidationLayerMissing);
            }
            layers.push(VALIDATION_LAYER.as_ptr());
            extensions.push(ash::ext::debug_utils::NAME.as_ptr());
        }
        extensions.extend(desc.instance_extensions.iter().map(|e| e.as_ptr()));
        let app = vk::ApplicationInfo::default()
            .application_name(c"asperity")
            .engine_name(c"asperity")
            .api_version(vk::API_VERSION_1_3);
        let mut messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
            .message_severity(
                vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                    | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
            )
            .message_type(
                vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                    | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                    | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
            )
            .pfn_user_callback(Some(messenger_callback))
            .user_data(Arc::as_ptr(&counters) as *mut std::ffi::c_void);
        let mut instance_info = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layers)
            .enabled_extension_names(&extensions);
        if desc.validation {
            // Also catch messages from instance creation and destruction.
            instance_info = instance_info.push_next(&mut messenger_info);
        }
        // SAFETY: the create info and everything it points at live across the call.
        let instance = unsafe { entry.create_instance(&instance_info, None) }
            .map_err(vk_err("vkCreateInstance"))?;

        let debug = if desc.validation {
            let loader = ash::ext::debug_utils::Instance::new(&entry, &instance);
            // SAFETY: the counters outlive the messenger (both owned by DeviceShared,
            // and the messenger is destroyed first).
            match unsafe { loader.create_debug_utils_messenger(&messenger_info, None) } {
                Ok(m) => Some((loader, m)),
                Err(e) => {
                    unsafe { instance.destroy_instance(None) };
                    return Err(vk_err("vkCreateDebugUtilsMessengerEXT")(e));
                }
            }
        } else {
            None
        };

        // From here on a failure must destroy what was made: wrap in a guard.
        let guard = InstanceGuard {
            instance: Some(instance),
            debug,
        };
        let adapter = desc
            .adapter
            .clone()
            .or_else(|| std::env::var("ASPERITY_ADAPTER").ok())
            .filter(|s| !s.is_empty());
        let instance_ref = guard
            .instance
            .as_ref()
            .expect("instance present until taken");
        let wanted = desc
            .features
            .unwrap_or(RequiredFeatures::ALL)
            .union(RequiredFeatures::BASE);
        let (chosen, reason, verdicts) = choose_device(instance_ref, adapter.as_deref(), wanted)?;
        let queue_family = chosen.queue_family.unwrap_or(0);

        let priorities = [1.0f32];
        let queue_info = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        let core = vk::PhysicalDeviceFeatures::default()
            .tessellation_shader(wanted.tessellation_shader)
            .pipeline_statistics_query(wanted.pipeline_statistics_query)
            .fill_mode_non_solid(wanted.fill_mode_non_solid)
            .sampler_anisotropy(wanted.sampler_anisotropy)
            .shader_float64(chosen.float64);
        let mut f13 = vk::PhysicalDeviceVulkan13Features::default()
            .dynamic_rendering(true)
            .synchronization2(true)
            .maintenance4(true);
        let ext_names: Vec<*const c_char> = REQUIRED_DEVICE_EXTENSIONS
            .iter()
            .chain(&desc.device_extensions)
            .map(|e| e.as_ptr())
            .collect();
        let device_info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queue_info)
            .enabled_features(&core)
            .enabled_extension_names(&ext_names)
            .push_next(&mut f13);
        // SAFETY: the physical device came from this instance.
        let device = unsafe { instance_ref.create_device(chosen.physical, &device_info, None) }
            .map_err(vk_err("vkCreateDevice"))?;
        // SAFETY: queue 0 of the family we created.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        let (instance, debug) = guard.release();
        // SAFETY: all handles are fresh and owned by us.
        let info = unsafe {
            adapter_info(
                &instance,
                chosen.physical,
                queue_family,
                wanted,
                reason,
                verdicts,
                desc.validation,
                true,
            )
        };
        Self::assemble(
            entry,
            instance,
            chosen.physical,
            device,
            queue_family,
            queue,
            debug,
            counters,
            true,
            info,
            None,
        )
    }

    /// Wraps a device created by a host engine.
    ///
    /// # Safety
    /// - `external.device` was created from `external.physical_device`, which
    ///   belongs to `external.instance`, with `enabled_features` enabled and
    ///   Vulkan 1.3 as the API version;
    /// - `external.queue` is a queue of `queue_family_index` on that device, and
    ///   the host does not use it from another thread while asperity submits;
    /// - the instance and device stay alive until the returned [`Context`] and
    ///   every resource made from it are dropped. asperity never destroys them.
    pub unsafe fn from_external(external: ExternalDevice) -> GpuResult<Context> {
        fault_from_env()?;
        let (features, _) = unsafe { query_features(&external.instance, external.physical_device) };
        let enabled = external.enabled_features;
        let props = unsafe {
            external
                .instance
                .get_physical_device_properties(external.physical_device)
        };
        let name = cstr_field(&props.device_name);
        // The version first: the features below are Vulkan 1.3's.
        for (version, whose) in [
            (props.api_version, "the device supports"),
            (external.api_version, "the host's instance was created for"),
        ] {
            if version < vk::API_VERSION_1_3 {
                return Err(GpuError::Invalid(format!(
                    "device '{name}': {whose} Vulkan {}, asperity needs 1.3 or later (SPIR-V 1.6 shaders, synchronization2, maintenance4)",
                    version_string(version)
                )));
            }
        }
        for missing in [
            enabled.lacks(RequiredFeatures::BASE),
            features.lacks(enabled),
        ] {
            if !missing.is_empty() {
                return Err(GpuError::MissingFeatures {
                    device: name,
                    missing,
                });
            }
        }
        let info = unsafe {
            adapter_info(
                &external.instance,
                external.physical_device,
                external.queue_family_index,
                enabled,
                "handed in by the host engine".to_string(),
                vec![format!("{name}: external")],
                false,
                false,
            )
        };
        Self::assemble(
            external.entry,
            external.instance,
            external.physical_device,
            external.device,
            external.queue_family_index,
            external.queue,
            None,
            Arc::new(ValidationCounters::default()),
            false,
            info,
            external.allocator,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble(
        entry: ash::Entry,
        instance: ash::Instance,
        physical: vk::PhysicalDevice,
        device: ash::Device,
        queue_family: u32,
        queue: vk::Queue,
        debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
        counters: Arc<ValidationCounters>,
        owned: bool,
        info: AdapterInfo,
        host_allocator: Option<Arc<Mutex<Allocator>>>,
    ) -> GpuResult<Context> {
        let cleanup = |device: &ash::Device, instance: &ash::Instance| unsafe {
            if owned {
                device.destroy_device(None);
                if let Some((loader, m)) = &debug {
                    loader.destroy_debug_utils_messenger(*m, None);
                }
                instance.destroy_instance(None);
            }
        };
        let allocator = match host_allocator {
            Some(a) => Ok(a),
            None => Allocator::new(&AllocatorCreateDesc {
                instance: instance.clone(),
                device: device.clone(),
                physical_device: physical,
                debug_settings: Default::default(),
                buffer_device_address: false,
                allocation_sizes: Default::default(),
            })
            .map(|a| Arc::new(Mutex::new(a))),
        };
        let allocator = match allocator {
            Ok(a) => a,
            Err(source) => {
                cleanup(&device, &instance);
                return Err(GpuError::Allocation {
                    name: "allocator".into(),
                    source,
                });
            }
        };
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: valid device and family.
        let command_pool = match unsafe { device.create_command_pool(&pool_info, None) } {
            Ok(p) => p,
            Err(e) => {
                drop(allocator);
                cleanup(&device, &instance);
                return Err(vk_err("vkCreateCommandPool")(e));
            }
        };
        // Checked by the public constructors before anything was created.
        let fault_at = fault_from_env().ok().flatten();
        Ok(Context {
            shared: Arc::new(DeviceShared {
                _entry: entry,
                instance,
                physical,
                device,
                queue,
                queue_family,
                allocator: ManuallyDrop::new(allocator),
                command_pool: Mutex::new(command_pool),
                queue_lock: Mutex::new(()),
                submissions: std::sync::atomic::AtomicU64::new(0),
                allocations_made: std::sync::atomic::AtomicU64::new(0),
                fault_at: Mutex::new(fault_at),
                debug,
                counters,
                owns_instance: owned,
                owns_device: owned,
                info,
            }),
        })
    }

    /// The allocator asperity's buffers and images come from (the host's
    /// when it handed one in). Drop every clone before the context.
    pub fn allocator(&self) -> Arc<Mutex<Allocator>> {
        Arc::clone(&self.shared.allocator)
    }

    /// Memory allocations asperity has made through its allocator since
    /// the context was created (buffers and images; freed ones included).
    pub fn allocations_made(&self) -> u64 {
        self.shared
            .allocations_made
            .load(std::sync::atomic::Ordering::Relaxed)
    }

    /// What was chosen and why, with the limits that matter.
    pub fn info(&self) -> &AdapterInfo {
        &self.shared.info
    }

    /// The validation messages seen so far on this context's instance.
    pub fn validation_report(&self) -> ValidationReport {
        self.shared.counters.report()
    }

    /// A handle that keeps reading the counters after the context is gone.
    pub fn validation_handle(&self) -> ValidationHandle {
        ValidationHandle(self.shared.counters.clone())
    }

    /// The physical device in use, for hosts.
    pub fn raw_physical_device(&self) -> vk::PhysicalDevice {
        self.shared.physical
    }

    /// The queue family asperity submits to.
    pub fn queue_family_index(&self) -> u32 {
        self.shared.queue_family
    }

    /// The raw ash device, for hosts that record asperity's work themselves.
    pub fn raw_device(&self) -> &ash::Device {
        &self.shared.device
    }

    pub(crate) fn device(&self) -> &ash::Device {
        &self.shared.device
    }

    /// Blocks until the device is idle.
    pub fn wait_idle(&self) -> GpuResult<()> {
        let _q = self.shared.queue_lock.lock();
        // SAFETY: the queue is externally synchronised by queue_lock.
        unsafe { self.shared.device.device_wait_idle() }.map_err(vk_err("vkDeviceWaitIdle"))
    }

    /// Begins a one-shot primary command buffer.
    pub fn commands(&self) -> GpuResult<super::Commands> {
        super::Commands::begin(self)
    }

    /// Submissions made through [`Context::submit_and_wait`] so far,
    /// including ones that failed or were failed by an injected fault.
    pub fn submissions(&self) -> u64 {
        self.shared
            .submissions
            .load(std::sync::atomic::Ordering::SeqCst)
    }

    /// Fails submission number `at` (1-based, counted from the context's
    /// creation, as [`Context::submissions`] counts) as if the device were
    /// lost; `None` clears it. `ASPERITY_FAULT=device_lost@pass=N` sets it
    /// when the context is created.
    pub fn inject_device_lost(&self, at: Option<u64>) {
        if let Ok(mut f) = self.shared.fault_at.lock() {
            *f = at;
        }
    }

    /// Counts a submission (1-based, as [`Context::submissions`]) and says
    /// whether the injected fault fails it: for submitters besides
    /// [`Context::submit_and_wait`] (the viewer's frames).
    pub(crate) fn next_submission(&self) -> (u64, bool) {
        let submission = self
            .shared
            .submissions
            .fetch_add(1, std::sync::atomic::Ordering::SeqCst)
            + 1;
        let injected = self
            .shared
            .fault_at
            .lock()
            .map(|f| *f == Some(submission))
            .unwrap_or(false);
        (submission, injected)
    }

    /// Submits `cmds`, waits on a fence, and returns the submit-to-fence wall time.
    ///
    /// A lost device (`VK_ERROR_DEVICE_LOST`, real or injected with
    /// [`Context::inject_device_lost`] / `ASPERITY_FAULT`) is reported as
    /// [`GpuError::DeviceLost`] naming the last pass marker recorded into the
    /// submission ([`super::Commands::mark`]). An injected fault never reaches
    /// the queue: the command buffer is freed unsubmitted and the device
    /// stays usable.
    pub fn submit_and_wait(&self, cmds: super::Commands) -> GpuResult<Duration> {
        let device = &self.shared.device;
        let (submission, injected) = self.next_submission();
        let marks = cmds.marks().to_vec();
        let lost = |call: &'static str, injected: bool| GpuError::DeviceLost {
            call,
            submission,
            injected,
            last_pass: marks.last().cloned(),
            passes: marks.clone(),
        };
        if injected {
            drop(cmds);
            return Err(lost("vkQueueSubmit", true));
        }
        let raw = cmds.finish()?;
        let fence_info = vk::FenceCreateInfo::default();
        // SAFETY: plain object creation on a live device.
        let fence =
            unsafe { device.create_fence(&fence_info, None) }.map_err(vk_err("vkCreateFence"))?;
        let buffers = [raw];
        let submit = vk::SubmitInfo::default().command_buffers(&buffers);
        let result = {
            let _q = self.shared.queue_lock.lock();
            let start = Instant::now();
            // SAFETY: the command buffer is finished; the queue is locked.
            unsafe {
                device
                    .queue_submit(self.shared.queue, &[submit], fence)
                    .map_err(vk_err("vkQueueSubmit"))
                    .and_then(|_| {
                        device
                            .wait_for_fences(&[fence], true, u64::MAX)
                            .map_err(vk_err("vkWaitForFences"))
                    })
                    .map(|_| start.elapsed())
            }
        };
        let result = result.map_err(|e| match e {
            GpuError::Vk {
                call,
                result: vk::Result::ERROR_DEVICE_LOST,
            } => lost(call, false),
            other => other,
        });
        // SAFETY: the fence has signalled (or the submit failed); nothing uses them now.
        unsafe {
            device.destroy_fence(fence, None);
            if let Ok(pool) = self.shared.command_pool.lock() {
                device.free_command_buffers(*pool, &buffers);
            }
        }
        result
    }
}

/// The environment variable that injects a fault into the submit wrapper.
pub const FAULT_ENV: &str = "ASPERITY_FAULT";

/// Parses `ASPERITY_FAULT`: unset or empty is no fault; `device_lost@pass=N`
/// (N >= 1) fails the N-th submission as `VK_ERROR_DEVICE_LOST`; anything
/// else is an error naming the variable and what is allowed.
pub fn parse_fault(value: &str) -> GpuResult<Option<u64>> {
    let value = value.trim();
    if value.is_empty() {
        return Ok(None);
    }
    value
        .strip_prefix("device_lost@pass=")
        .and_then(|n| n.parse::<u64>().ok())
        .filter(|&n| n >= 1)
        .map(Some)
        .ok_or_else(|| {
            GpuError::Invalid(format!(
                "{FAULT_ENV}={value:?}: expected device_lost@pass=N with N >= 1 (the N-th submission)"
            ))
        })
}

fn fault_from_env() -> GpuResult<Option<u64>> {
    match std::env::var(FAULT_ENV) {
        Ok(v) => parse_fault(&v),
        Err(std::env::VarError::NotPresent) => Ok(None),
        Err(std::env::VarError::NotUnicode(_)) => Err(GpuError::Invalid(format!(
            "{FAULT_ENV} is not UTF-8; expected device_lost@pass=N"
        ))),
    }
}

/// Destroys a half-built instance on early return.
struct InstanceGuard {
    instance: Option<ash::Instance>,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
}

impl InstanceGuard {
    fn release(
        mut self,
    ) -> (
        ash::Instance,
        Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    ) {
        let instance = self.instance.take().expect("released once");
        (instance, self.debug.take())
    }
}

impl Drop for InstanceGuard {
    fn drop(&mut self) {
        // SAFETY: only reached on an early return, before any device exists.
        unsafe {
            if let Some((loader, m)) = self.debug.take() {
                loader.destroy_debug_utils_messenger(m, None);
            }
            if let Some(instance) = self.instance.take() {
                instance.destroy_instance(None);
            }
        }
    }
}

fn choose_device(
    instance: &ash::Instance,
    adapter: Option<&str>,
    wanted: RequiredFeatures,
) -> GpuResult<(Candidate, String, Vec<String>)> {
    // SAFETY: enumeration on a live instance.
    let physicals = unsafe { instance.enumerate_physical_devices() }
        .map_err(vk_err("vkEnumeratePhysicalDevices"))?;
    let mut candidates: Vec<Candidate> = physicals
        .into_iter()
        .map(|p| unsafe { describe(instance, p) })
        .collect();
    if candidates.is_empty() {
        return Err(GpuError::NoAdapter(
            "the Vulkan loader lists no device; run scripts/setup.sh (installs lavapipe, package mesa-vulkan-drivers)"
                .into(),
        ));
    }
    let mut verdicts = Vec::new();
    let mut usable = Vec::new();
    for (i, c) in candidates.iter().enumerate() {
        let kind = device_type_name(c.device_type);
        let verdict = if let Some(want) = adapter
            && !c.name.to_lowercase().contains(&want.to_lowercase())
        {
            format!("name does not contain '{want}'")
        } else if !c.api_ok {
            format!("Vulkan {} < 1.3", version_string(c.props.api_version))
        } else if c.queue_family.is_none() {
            "no graphics+compute queue with timestamps".to_string()
        } else if !c.features.lacks(wanted).is_empty() {
            format!("lacks {}", c.features.lacks(wanted).join(", "))
        } else {
            usable.push(i);
            "usable".to_string()
        };
        verdicts.push(format!("{} ({kind}): {verdict}", c.name));
    }
    let Some(&best) = usable
        .iter()
        .min_by_key(|&&i| (type_rank(candidates[i].device_type), i))
    else {
        // Prefer the precise message when a device was filtered only by features.
        if let Some(c) = candidates.iter().find(|c| {
            c.api_ok
                && !c.features.lacks(wanted).is_empty()
                && adapter.is_none_or(|w| c.name.to_lowercase().contains(&w.to_lowercase()))
        }) {
            return Err(GpuError::MissingFeatures {
                device: c.name.clone(),
                missing: c.features.lacks(wanted),
            });
        }
        return Err(GpuError::NoAdapter(verdicts.join("; ")));
    };
    let kind = device_type_name(candidates[best].device_type);
    let reason = match adapter {
        Some(want) => format!("first usable device whose name contains '{want}' ({kind})"),
        None if usable.len() == 1 => {
            format!("the only device with every required feature ({kind})")
        }
        None => format!(
            "preferred {kind} among {} usable devices (real GPUs before CPU)",
            usable.len()
        ),
    };
    let chosen = candidates.swap_remove(best);
    Ok((chosen, reason, verdicts))
}
