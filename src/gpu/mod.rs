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
mod query;
mod validation;

pub use commands::{ClearValue, Commands, RenderTarget, RenderingDesc};
pub use context::{
    AdapterInfo, Context, ContextDesc, ExternalDevice, FAULT_ENV, REQUIRED_DEVICE_EXTENSIONS,
    RequiredFeatures, parse_fault,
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
pub use query::{PIPELINE_STATISTICS_NAMES, PipelineStatisticsPool, TimestampPool};
pub use validation::ValidationReport;

use ash::vk;

/// Errors of the GPU layer. Every Vulkan failure names the call that failed.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("Vulkan loader not found ({0}); run scripts/setup.sh to install libvulkan1")]
    Loader(#[from] ash::LoadingError),
    #[error("{call} failed: {result}")]
    Vk {
        call: &'static str,
        result: vk::Result,
    },
    #[error(
        "validation layer VK_LAYER_KHRONOS_validation is not installed; run scripts/setup.sh (package vulkan-validationlayers)"
    )]
    ValidationLayerMissing,
    #[error("no suitable Vulkan device: {0}")]
    NoAdapter(String),
    #[error("device '{device}' lacks required features: {}", missing.join(", "))]
    MissingFeatures {
        device: String,
        missing: Vec<String>,
    },
    #[error("memory allocation '{name}' failed: {source}")]
    Allocation {
        name: String,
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
        call: &'static str,
        submission: u64,
        injected: bool,
        last_pass: Option<String>,
        passes: Vec<String>,
    },
    #[error("{0}")]
    Invalid(String),
}

pub type GpuResult<T> = Result<T, GpuError>;

/// Maps a `vk::Result` from the named call into a [`GpuError`].
pub(crate) fn vk_err(call: &'static str) -> impl Fn(vk::Result) -> GpuError {
    move |result| GpuError::Vk { call, result }
}
