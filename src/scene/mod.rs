//! Scene geometry: the analytic base surfaces every technique approximates,
//! and their tessellation into meshes.

pub mod camera;
pub mod mesh;
pub mod surface;
