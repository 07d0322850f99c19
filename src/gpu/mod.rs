//! The only module that talks to Vulkan (ash).
//!
//! # Ownership and lifetimes
//! A [`Context`] is a cheap handle around one shared device record
//! (`Arc<DeviceShared>`). Every resource made from it (buffers, images,
//! pipelines, query pools, descriptor pools) holds a clone of that `Arc`, so the
//! device outlives everything created on it and teardown happens exactly once,
//! in reverse creation order, when the last handle goes: allocator first, then
//! the device (only if asperity created it), then the debug messenger, then the
//! instance (only if asperity created it).
//!
//! # Synchronisation
//! Work is recorded into a [`Commands`] and submitted once with a fence
//! ([`Context::submit_and_wait`]); the call returns when the GPU is done. Image
//! layout transitions are explicit ([`Commands::transition`]) and conservative
//! (all commands to all commands), which is correct for a measurement lab whose
//! timings bracket whole passes with timestamps.
//!
//! # Embedding
//! [`Context::from_external`] wraps an instance and device created by a host
//! engine; asperity then never destroys them.

mod commands;
mod context;
mod map;
mod memory;
mod pipeline;
mod pipeline_cache;
mod query;
mod validation;

pub use commands::{ClearValue, Commands, RenderTarget, RenderingDesc, begin_rendering_raw};
pub use context::{
    AdapterInfo, CacheIdentity, Context, ContextDesc, ExternalDevice, FAULT_ENV,
    REQUIRED_DEVICE_EXTENSIONS, RequiredFeatures, parse_fault,
};
pub use map::{Format, ImageLayout};
pub use memory::{
    AddressModeGpu, Buffer, BufferUsage, FilterGpu, Image, ImageDesc, ImageUsage, MemoryKind,
    Sampler, SamplerDesc,
};
pub use pipeline::{
    BindingKind, BlendMode, CompareOp, ComputePipeline, ComputePipelineDesc, CullMode, DepthBias,
    DepthDesc, DescriptorPool, DescriptorSet, DescriptorWrite, FrontFace, GraphicsPipeline,
    GraphicsPipelineDesc, PolygonMode, PushConstantRange, SetLayoutBinding, SetLayoutDesc,
    ShaderStage, ShaderStageDesc, SpecConstant, Topology, VertexAttribute, VertexLayout,
};
pub use pipeline_cache::{
    CacheStart, DevicePipelineCache, VK_HEADER_BYTES, check_header,
    decode_file as decode_pipeline_cache_file, encode_file as encode_pipeline_cache_file,
    file_name as pipeline_cache_file_name,
};
pub use query::{PIPELINE_STATISTICS_NAMES, PipelineStatisticsPool, TimestampPool};
pub use validation::ValidationReport;

use ash::vk;

/// Errors of the GPU layer. Every Vulkan failure names the call that failed.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// The Vulkan loader (`libvulkan`) could not be loaded.
    #[error("Vulkan loader not found ({0}); run scripts/setup.sh to install libvulkan1")]
    Loader(#[from] ash::LoadingError),
    /// A Vulkan call returned an error code.
    #[error("{call} failed: {result}")]
    Vk {
        /// The Vulkan function that failed, e.g. `"vkCreateImage"`.
        call: &'static str,
        /// The error code it returned.
        result: vk::Result,
    },
    #[error(
        "validation layer VK_LAYER_KHRONOS_validation is not installed; run scripts/setup.sh (package vulkan-validationlayers)"
    )]
    /// Validation was requested but `VK_LAYER_KHRONOS_validation` is not installed.
    ValidationLayerMissing,
    /// No device is usable; the message lists each device's verdict.
    #[error("no suitable Vulkan device: {0}")]
    NoAdapter(String),
    /// The device lacks features the context needs, or (an external device) the host claims
    /// features the device does not support or left out [`RequiredFeatures::BASE`].
    #[error("device '{device}' lacks required features: {}", missing.join(", "))]
    MissingFeatures {
        /// The device's name.
        device: String,
        /// Vulkan names of the missing features, e.g. `"tessellationShader"`.
        missing: Vec<String>,
    },
    /// gpu-allocator could not allocate memory for a resource.
    #[error("memory allocation '{name}' failed: {source}")]
    Allocation {
        /// The debug name of the buffer or image being allocated.
        name: String,
        /// The allocator's error.
        source: gpu_allocator::AllocationError,
    },
    /// `VK_ERROR_DEVICE_LOST` from a submission (or injected by
    /// `ASPERITY_FAULT=device_lost@pass=N`), with the pass markers it held.
    #[error(
        "{call} failed: ERROR_DEVICE_LOST at submission {submission}{}; last pass recorded: {}{}",
        if *injected { " (injected by ASPERITY_FAULT)" } else { "" },
        last_pass.as_deref().map(|p| format!("'{p}'")).unwrap_or_else(|| "none (no pass marker)".into()),
        if passes.len() > 1 { format!(" (passes in it: {})", passes.join(" > ")) } else { String::new() }
    )]
    DeviceLost {
        /// The Vulkan call that reported the loss.
        call: &'static str,
        /// Which submission through `Context::submit_and_wait` it was (1-based).
        submission: u64,
        /// Whether `ASPERITY_FAULT` injected the loss rather than the driver.
        injected: bool,
        /// The last pass marker recorded in the lost submission, if any.
        last_pass: Option<String>,
        /// Every pass marker the lost submission held, in recording order.
        passes: Vec<String>,
    },
    /// A request asperity refuses before calling Vulkan (bad size, format, layout, count...); the
    /// message says what and why.
    #[error("{0}")]
    Invalid(String),
}

/// Result of the GPU layer's fallible calls.
pub type GpuResult<T> = Result<T, GpuError>;

/// Maps a `vk::Result` from the named call into a [`GpuError`].
pub(crate) fn vk_err(call: &'static str) -> impl Fn(vk::Result) -> GpuError {
    move |result| GpuError::Vk { call, result }
}
