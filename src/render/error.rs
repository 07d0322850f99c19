//! Why a render failed: [`RenderError`], the one error of every phase
//! (a leaf: every module of the renderer may return it).

use crate::gpu::GpuError;
use crate::shader::ShaderError;

/// Why a plan, a preparation or a frame failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A bad input file or value the scene points at (exit code 2).
    #[error("{0}")]
    Input(String),
    /// A Vulkan call, an allocation or a lost device.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// A GLSL source that did not read or compile.
    #[error(transparent)]
    Shader(#[from] ShaderError),
    /// A broken invariant of the renderer itself (exit code 1).
    #[error("internal: {0}")]
    Internal(String),
}

impl crate::error::UserFault for RenderError {
    fn is_user_error(&self) -> bool {
        matches!(self, RenderError::Input(_))
    }
}

/// A [`RenderError::Input`] saying `e`.
pub(crate) fn input(e: impl std::fmt::Display) -> RenderError {
    RenderError::Input(e.to_string())
}
