//! Rendering: shading shared by every technique and the CPU reference.

pub mod lighting;
